"""QoS of the NDE graph's topics."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from shake_table_graph.topics import STEP_DEPTH


def step_qos() -> QoSProfile:
    """QoS of the per-step topics: reliable, volatile, deep history."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STEP_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos() -> QoSProfile:
    """QoS of status and score: reliable and transient-local, so a late subscriber gets the latest."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
