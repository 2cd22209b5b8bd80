"""Names of the NDE graph's topics and the run's identity, shared by every node and the launcher.

No rclpy here: the launcher's pre-flight and the tests import it without a ROS context. The QoS are in
:mod:`shake_table_graph.qos`.
"""

from __future__ import annotations

import os
import time
import zlib

STATE_TOPIC = '/table/state'
COMMAND_TOPIC = '/controller/command'
DISTURBANCE_TOPIC = '/structure/disturbance'
STATUS_TOPIC = '/experiment/status'
SCORE_TOPIC = '/metrics/score'
DIAGNOSTICS_TOPIC = '/diagnostics'
PROGRESS_TOPIC = '/experiment/progress'
STOREYS_TOPIC = '/structure/storeys'
FAULT_TOPIC = '/experiment/fault'
#: The names of the controller's diagnostics (``ControllerSignals``, latched, once per run).
SIGNALS_TOPIC = '/controller/signals'
#: The run's reference in its bag (``ExperimentReference``, written once by the recorder; no node publishes it).
REFERENCE_TOPIC = '/experiment/reference'
#: The recorder and the scorer report their progress every 20 ms and every PROGRESS_EVERY steps they take.
PROGRESS_EVERY = 200

#: Per-step topics and their message types (``shake_table_msgs/msg/...``).
STEP_TOPICS = {
    STATE_TOPIC: 'TableState',
    COMMAND_TOPIC: 'ControllerCommand',
    DISTURBANCE_TOPIC: 'StructureDisturbance',
}

#: Depth of the per-step topics: reliable delivery with room for seconds of backlog, so a briefly slow
#: subscriber (the recorder while it flushes) loses nothing.
STEP_DEPTH = 1000


def new_run_id() -> str:
    """A fresh run identity: the local time to the second and a random suffix (``20261216-165301-4f2a9c``)."""
    return time.strftime('%Y%m%d-%H%M%S') + '-' + os.urandom(3).hex()


def run_tag(run_id: str) -> int:
    """The run tag every per-step message of the run carries: the CRC-32 of ``run_id``."""
    return zlib.crc32(run_id.encode())


def warmup_tag(run_id: str) -> int:
    """The tag of the run's warm-up (``table_plant.loop``): states of the neutral table before step 0, answered
    like the run's and recorded, scored and shown nowhere (every node that is not answering ignores a tag not its
    run's). The CRC-32 of ``run_id`` + ``#warm-up``."""
    return zlib.crc32((run_id + '#warm-up').encode())


def raw_run_tag(raw: bytes) -> int:
    """The run tag of a serialized message whose first field is ``uint32 run`` (after the 4-byte CDR header).

    Read without deserialising: the recorder takes every message as raw CDR.
    """
    return int.from_bytes(raw[4:8], 'little' if raw[1] & 1 else 'big')


class RunBinding:
    """Which run a node takes part in: the run of its ``run_id`` parameter, or - left empty, as when the nodes are
    started by hand - the first run whose plant it sees WAITING.

    A node never joins a run that is already under way, so another experiment started on the same ROS domain
    cannot take over its nodes, nor they its.
    """

    def __init__(self, run_id: str = '') -> None:
        self.run_id = run_id
        self.tag: int | None = run_tag(run_id) if run_id else None

    @property
    def warmup_tag(self) -> int | None:
        """The tag of the run's warm-up states (:func:`warmup_tag`), once the node knows its run."""
        return warmup_tag(self.run_id) if self.tag is not None else None

    @property
    def bound(self) -> bool:
        """True once the node knows its run."""
        return self.tag is not None

    def accepts_status(self, run: int, run_id: str, state: int) -> bool:
        """True when an ExperimentStatus (its ``run``, ``run_id`` and ``state``) belongs to this node's run."""
        if self.tag is None:
            if state != 0:                   # WAITING: a run that has not started yet
                return False
            self.run_id, self.tag = run_id, run
        return run == self.tag
