"""Names and QoS of the NDE graph's topics, shared by every node and by the analysis."""

from __future__ import annotations

import time

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STATE_TOPIC = '/table/state'
COMMAND_TOPIC = '/controller/command'
DISTURBANCE_TOPIC = '/structure/disturbance'
STATUS_TOPIC = '/experiment/status'
SCORE_TOPIC = '/metrics/score'
DIAGNOSTICS_TOPIC = '/diagnostics'

#: Per-step topics and their message types (``shake_table_msgs/msg/...``).
STEP_TOPICS = {
    STATE_TOPIC: 'TableState',
    COMMAND_TOPIC: 'ControllerCommand',
    DISTURBANCE_TOPIC: 'StructureDisturbance',
}

#: Depth of the per-step topics: reliable delivery with room for seconds of backlog, so a briefly slow
#: subscriber (the recorder while it flushes) loses nothing.
STEP_DEPTH = 1000


def stamp_now(header) -> None:
    """Set ``header.stamp`` to the wall time now (cheaper in the 1 kHz path than going through a ROS clock)."""
    now = time.time_ns()
    header.stamp.sec = now // 1_000_000_000
    header.stamp.nanosec = now % 1_000_000_000


def step_qos() -> QoSProfile:
    """QoS of the per-step topics: reliable, volatile, deep history."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STEP_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos() -> QoSProfile:
    """QoS of status and score: reliable and transient-local, so a late subscriber gets the latest."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
