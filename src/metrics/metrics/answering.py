"""The life cycle shared by the nodes that answer every table state (controller, numerical structure).

1. Publish the answers; subscribe to ``/experiment/status``.
2. Subscribe to ``/table/state`` only once the answer publisher is matched with every expected subscriber: the
   plant waits for that subscription, so no answer of the run is published before all its receivers listen.
3. At FINISHED, STOPPING (an interlock tripped) or ABORTED, stop answering and end once every answer has been
   acknowledged (the recorder may lag). States the interlock drives (``interlocked``) are never answered.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node
from rclpy.publisher import Publisher

from metrics.graph import STATE_TOPIC, STATUS_TOPIC, latched_qos, step_qos
from metrics.node_main import finish_when_acked
from metrics.parameters import declare
from shake_table_msgs.msg import ExperimentStatus, TableState


def answer_table_states(node: Node, publisher: Publisher, on_state: Callable[[TableState], None],
                        subscribers: int, receivers: str) -> None:
    """Set up steps 1-3 on ``node`` (which gets ``done`` and ``exit_code`` attributes).

    Parameters
    ----------
    node : Node
        The answering node.
    publisher : Publisher
        Its per-step answer publisher.
    on_state : callable
        Callback for each ``TableState``.
    subscribers : int
        Default of the ``answer_subscribers`` parameter: how many subscribers the answers need.
    receivers : str
        Who they are, for the parameter's description.
    """
    node.done = False
    node.exit_code = 0
    required = declare(node, 'answer_subscribers', subscribers, 'subscribers of the answers to wait for before '
                       f'answering ({receivers})', 0, 100)

    ended = []

    def on_status(msg: ExperimentStatus) -> None:
        if msg.state in (ExperimentStatus.FINISHED, ExperimentStatus.STOPPING, ExperimentStatus.ABORTED) \
                and not node.done:
            ended.append(msg.state)
            finish_when_acked(node, [publisher])

    def guarded(msg: TableState) -> None:
        if not msg.interlocked and not ended:
            on_state(msg)

    def subscribe_when_matched() -> None:
        if publisher.get_subscription_count() >= required:
            timer.cancel()
            node.create_subscription(TableState, STATE_TOPIC, guarded, step_qos())
            node.get_logger().info('answer subscribers matched: answering the table states')

    node.create_subscription(ExperimentStatus, STATUS_TOPIC, on_status, latched_qos())
    timer = node.create_timer(0.02, subscribe_when_matched)
