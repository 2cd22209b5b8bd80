"""The life cycle shared by the nodes that answer every table state (controller, numerical structure).

1. Publish the answers; subscribe to ``/experiment/status``.
2. Subscribe to ``/table/state`` only once the node knows its run (``run_id``, or the first plant it sees
   waiting) and the answer publisher is matched with every expected subscriber: the plant waits for that
   subscription, so no answer of the run is published before all its receivers listen. Only the states of its own
   run are answered (their ``run`` tag), so another experiment on the same ROS domain cannot drive this node.
3. At FINISHED, STOPPING (an interlock tripped) or ABORTED at step ``n``, answer the states before ``n`` that are
   still on their way (the status may overtake them), then end once every answer has been acknowledged (the
   recorder may lag), within ``END_WAIT_S``. States the interlock drives (``interlocked``) are never answered.

The warm-up's states (wall clock, before step 0: ``table_plant.loop``) carry the run's warm-up tag
(``shake_table_graph.topics.warmup_tag``) and go to ``on_warmup``, which answers each by the same path as a step
(the same publisher, the same process) without stepping the node's model or controller, so that the run itself
starts from the state it would have had without them.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.node import Node
from rclpy.publisher import Publisher

from shake_table_graph.intra import StepPublisher, subscribe_step
from shake_table_graph.parameters import declare, declare_run
from shake_table_graph.qos import latched_qos, step_qos
from shake_table_graph.runtime import finish_when_acked
from shake_table_graph.topics import STATE_TOPIC, STATUS_TOPIC, RunBinding
from shake_table_graph.wire import TABLE_STATE
from shake_table_msgs.msg import ExperimentStatus, TableState

#: After the end of the run, how long a node waits for the states before the end that have not arrived yet [s].
END_WAIT_S = 1.0


def answer_table_states(node: Node, publisher: Publisher | StepPublisher, on_state: Callable[[object], None],
                        subscribers: int, receivers: str, answered: Callable[[], int] | None = None,
                        on_warmup: Callable[[object, int], None] | None = None, last: bool = False) -> RunBinding:
    """Set up steps 1-3 on ``node`` (which gets ``done`` and ``exit_code`` attributes).

    Parameters
    ----------
    node : Node
        The answering node.
    publisher : Publisher
        Its per-step answer publisher.
    on_state : callable
        Callback for each ``TableState`` of the run, as a :data:`~shake_table_graph.wire.TABLE_STATE` view (its
        fields read in place from the CDR bytes: ``step``, ``displacement``, ``acceleration``, ...).
    subscribers : int
        Default of the ``answer_subscribers`` parameter: how many subscribers the answers need.
    receivers : str
        Who they are, for the parameter's description.
    answered : callable, optional
        The newest step whose answer has been published, where that is not the newest state ``on_state`` took (a
        controller answering from a process of its own): the end waits for it.
    on_warmup : callable, optional
        Called with each warm-up state (the same view) and the warm-up tag: answer it with that tag and the
        state's step, without stepping. Without it the warm-up goes unanswered and the plant refuses the run.
    last : bool
        In the plant's process: take each state after the other nodes there (``on_state`` runs the user's code in
        the plant's thread, which may hold the call: the others have had the state).

    Returns
    -------
    RunBinding
        The node's run: its ``tag`` goes into every answer.
    """
    node.done = False
    node.exit_code = 0
    required = declare(node, 'answer_subscribers', subscribers, 'subscribers of the answers to wait for before '
                       f'answering ({receivers})', 0, 100)

    run = declare_run(node)
    end = {'step': None, 'answered': -1, 'deadline': 0.0, 'timer': None}

    def finish_when_answered() -> None:
        last = end['answered'] if answered is None else answered()
        if last + 1 >= end['step'] or time.monotonic() > end['deadline']:
            end['timer'].cancel()
            finish_when_acked(node, [publisher])

    def on_status(msg: ExperimentStatus) -> None:
        if not run.accepts_status(msg.run, msg.run_id, msg.state):
            return
        if msg.state in (ExperimentStatus.FINISHED, ExperimentStatus.STOPPING, ExperimentStatus.ABORTED) \
                and end['step'] is None:
            end['step'] = int(msg.step)
            end['deadline'] = time.monotonic() + END_WAIT_S
            end['timer'] = node.create_timer(0.01, finish_when_answered)

    read = TABLE_STATE.read
    warm = {'tag': None}

    def guarded(raw: bytes) -> None:
        msg = read(raw)                  # the fields in place, not rclpy's message object (shake_table_graph.wire)
        if msg.run != run.tag:
            if msg.run == warm['tag'] and on_warmup is not None and end['step'] is None:
                on_warmup(msg, msg.run)
            return
        if msg.interlocked or (end['step'] is not None and msg.step >= end['step']):
            return
        on_state(msg)
        end['answered'] = max(end['answered'], int(msg.step))

    def subscribe_when_matched() -> None:
        if run.bound and publisher.get_subscription_count() >= required:
            timer.cancel()
            warm['tag'] = run.warmup_tag
            subscribe_step(node, TableState, STATE_TOPIC, guarded, step_qos(), last)   # in the process when composed
            node.get_logger().info('answer subscribers matched: answering the table states')

    node.create_subscription(ExperimentStatus, STATUS_TOPIC, on_status, latched_qos())
    timer = node.create_timer(0.02, subscribe_when_matched)
    return run
