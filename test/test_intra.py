"""shake_table_graph.intra: the loop's nodes composed in one process deliver the per-step messages to each other
in the process, and through the middleware to everyone else."""

from __future__ import annotations

import time

import pytest
from rclpy.node import Node

from shake_table_graph import intra
from shake_table_graph.qos import step_qos
from shake_table_graph.runtime import make_executor
from shake_table_graph.topics import COMMAND_TOPIC, STATE_TOPIC
from shake_table_graph.wire import TABLE_STATE
from shake_table_msgs.msg import ControllerCommand, TableState

pytestmark = pytest.mark.graph


@pytest.fixture
def context(rclpy_context):
    """The project's runtime context (conftest.py): the graph's Fast DDS profile, as every node has it."""
    return rclpy_context


def _state(step: int) -> bytes:
    return TABLE_STATE.writer('table').write(7, step, 0.001 * step, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0, False,
                                             stamp_ns=1)


def test_composed_loop_nodes_deliver_in_the_call_and_through_the_middleware_to_others(context) -> None:
    with intra.composed(['table_plant', 'nsbc_controller', 'recorder']):
        plant = Node('table_plant', context=context)
        controller = Node('nsbc_controller', context=context)
        outsider = Node('recorder', context=context)          # not a loop node: the middleware
        pub = intra.StepPublisher(plant, TableState, STATE_TOPIC, step_qos())
        got_local: list[bytes] = []
        got_dds: list[bytes] = []
        local = intra.subscribe_step(controller, TableState, STATE_TOPIC, got_local.append, step_qos())
        remote = intra.subscribe_step(outsider, TableState, STATE_TOPIC, got_dds.append, step_qos())
        assert intra.in_process(local) and not intra.in_process(remote)
        executor = make_executor(context)
        executor.add_node(outsider)
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 2 and time.monotonic() < deadline:   # the middleware's match
            executor.spin_once(timeout_sec=0.05)
        assert pub.get_subscription_count() == 2            # one in the process, one through the middleware
        assert local.get_publisher_count() == 1
        pub.publish(_state(5))
        assert got_local == [_state(5)]                      # inside the publish, the same bytes
        while not got_dds and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert got_dds == [_state(5)] and got_local == [_state(5)]     # once each, nothing twice
        # a topic whose publisher is not composed here (the controller's answer, to a plant alone) stays outside
        assert not intra.in_process(intra.subscribe_step(outsider, ControllerCommand, COMMAND_TOPIC, print,
                                                         step_qos()))
        for node in (plant, controller, outsider):
            node.destroy_node()
    assert intra.local_subscriptions(STATE_TOPIC) == 0       # nothing is left for the next composition


def test_one_loop_node_alone_in_a_process_uses_the_middleware(context) -> None:
    with intra.composed(['nsbc_controller', 'recorder', 'scorer']):
        controller = Node('nsbc_controller', context=context)
        sub = intra.subscribe_step(controller, TableState, STATE_TOPIC, print, step_qos())
        assert not intra.in_process(sub)
        controller.destroy_node()


def test_compositions_do_not_nest() -> None:
    with intra.composed(['table_plant', 'nsbc_controller']):
        with pytest.raises(RuntimeError, match='already set up'):
            with intra.composed(['table_plant', 'numerical_structure']):
                pass


def test_only_a_process_of_loop_nodes_alone_has_a_quiet_executor() -> None:
    with intra.composed(['table_plant', 'nsbc_controller', 'numerical_structure']):
        assert intra.loop_only()
    with intra.composed(['table_plant', 'nsbc_controller', 'numerical_structure', 'recorder', 'scorer']):
        assert not intra.loop_only()           # the recorder's deliveries go through the executor
    assert not intra.loop_only()
