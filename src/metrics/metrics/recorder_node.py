"""The recorder node: writes every topic of the run to a rosbag2 bag with rosbags.

Messages are taken as serialized CDR (``raw=True`` subscriptions) and written as they are, so recording costs
no deserialisation. Storage is MCAP, written in chunks, where sqlite3 through rosbags keeps nothing until it is
closed (docs/architecture.md, "Processes and the executor"). Flush policy: a chunk is closed and flushed to the
file every ``flush_interval`` (and at 1 MiB), so a recorder killed hard loses at most the last interval; ``metrics.recovery`` rebuilds the bag
from the complete chunks (``shake-table recover``).
The run's reference goes into the bag first (``/experiment/reference``, built from the same parameters as the
scorer's: ``ground_motion``), so that ``analyze`` scores the bag against it and never against a value a controller
sent. The bag is finalised (metadata.yaml written) at the end of the run and on SIGINT/SIGTERM. At the end, the node
waits until every per-step topic holds every step of the run and the score has arrived, or ``drain_timeout``.

A write that fails (a full disk: ``ENOSPC``) ends the recording, never the recorder: it stops writing, keeps the
chunks already in the file and tells the plant (``/experiment/fault``: ``no space left on device``), which trips the
interlock and ramps the table; the bag is recovered from those chunks once space is free (``shake-table
recover``).

Only the messages of the recorder's own run are written (the ``run`` tag every project message carries first,
read from the raw bytes), so another experiment on the same ROS domain never gets into the bag. Every 20 ms the
recorder reports on ``/experiment/progress`` how many steps it holds of every per-step topic: the plant paces a
lockstep run by it, and aborts a run whose recorder falls silent. It reports every ``PROGRESS_EVERY`` states too:
a recorder catching up a backlog handles its messages before its timer, and is busy, not silent.
"""

from __future__ import annotations

import errno
import os
import sys
import time
from pathlib import Path

import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import StoragePlugin, Writer

from ground_motion.parameters import declare_reference
from metrics.bag import MSG_PACKAGE, flush_chunk, project_typestore
from shake_table_graph.parameters import declare, declare_run
from shake_table_graph.qos import latched_qos, step_qos
from shake_table_graph.runtime import run_node
from shake_table_graph.topics import (DIAGNOSTICS_TOPIC, FAULT_TOPIC, PROGRESS_EVERY, PROGRESS_TOPIC,
                                      REFERENCE_TOPIC, SCORE_TOPIC, SIGNALS_TOPIC, STATE_TOPIC, STATUS_TOPIC,
                                      STEP_TOPICS, STOREYS_TOPIC, raw_run_tag)
from shake_table_msgs.msg import (ControllerCommand, ControllerSignals, ExperimentStatus, NodeFault, RunProgress,
                                  Score, StoreyResponse, StructureDisturbance, TableState)

_CLASSES = {'TableState': TableState, 'ControllerCommand': ControllerCommand,
            'StructureDisturbance': StructureDisturbance}


#: The recorders of this process (the grouped launch's metrics process has one).
_IN_PROCESS: list = []


def in_process_recorder():
    """The recorder node of this process, or None."""
    return _IN_PROCESS[-1] if _IN_PROCESS else None


class RecorderNode(Node):
    """Subscribes every topic of the graph and writes it to ``bag_path``."""

    def __init__(self, **kwargs) -> None:
        super().__init__('recorder', **kwargs)
        self.bag_path = Path(declare(self, 'bag_path', 'bag', 'output bag directory (must not exist)'))
        mode = declare(self, 'mode', 'nde', 'topics to expect', choices=('nde', 'mounted'))
        self.wait_for_score = declare(self, 'wait_for_score', True, 'wait for /metrics/score at the end')
        self.drain_timeout = declare(self, 'drain_timeout', 5.0, 'wait for the last messages after the end [s]',
                                     0.0, 600.0)
        flush = declare(self, 'flush_interval', 0.5, 'close and flush an MCAP chunk this often: the most a '
                        'killed recorder can lose [s]', 0.01, 60.0)
        rate = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 10.0, 10000.0)
        spec = declare_reference(self, 1.0 / rate)
        scored = declare(self, 'scored', True, 'write the run\'s reference into the bag (false: an identification, '
                         'which plays a command back, has none)')
        reference = spec.prepare() if scored else None        # a record that cannot be read leaves no bag behind
        self.run = declare_run(self)
        if self.bag_path.exists():
            raise ValueError(f'bag_path {self.bag_path} exists already: refusing to overwrite a recording')
        self.bag_path.parent.mkdir(parents=True, exist_ok=True)
        store = project_typestore()
        self.writer = Writer(self.bag_path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self._store = store
        # written once the run is known (its tag in the message), before the run's first status
        self._reference = (store, reference, spec) if reference is not None else None
        self.done = False
        self.exit_code = 0
        self.counts: dict[str, int] = {}
        self.ignored = 0                    # messages of other runs
        self._steps_run: int | None = None
        self._score_seen = False
        self._deadline = 0.0
        self._drain_timer = None
        self.storage_error: OSError | None = None   # the write that failed: nothing more is written
        self.flushed_steps = 0              # steps of every per-step topic in the file at the last flush
        self._fault_pub = self.create_publisher(NodeFault, FAULT_TOPIC, latched_qos())
        topics = dict(STEP_TOPICS)
        if mode == 'mounted':
            topics.pop('/structure/disturbance')
        self.step_topics = tuple(topics)
        self._subs = []
        #: ``tap(topic, raw, log_time_ns)`` for every message recorded: the live node of the same process takes the
        #: messages from here rather than subscribing to them a second time (docs/live.md)
        self.taps: list = []
        _IN_PROCESS.append(self)
        for topic, name in topics.items():
            self._record(topic, _CLASSES[name], f'{MSG_PACKAGE}/msg/{name}', step_qos(), store)
        self._record(SCORE_TOPIC, Score, f'{MSG_PACKAGE}/msg/Score', latched_qos(), store)
        from diagnostic_msgs.msg import DiagnosticArray
        self._diagnostics_connection = self._record(DIAGNOSTICS_TOPIC, DiagnosticArray,
                                                    'diagnostic_msgs/msg/DiagnosticArray', 100, store, tagged=False)
        # a structure model's storeys, decimated (structure node or mounted plant); not counted as a per-step topic
        self._record(STOREYS_TOPIC, StoreyResponse, f'{MSG_PACKAGE}/msg/StoreyResponse', step_qos(), store)
        self._record(FAULT_TOPIC, NodeFault, f'{MSG_PACKAGE}/msg/NodeFault', latched_qos(), store)
        self._record(SIGNALS_TOPIC, ControllerSignals, f'{MSG_PACKAGE}/msg/ControllerSignals', latched_qos(), store)
        # Status last: its subscription being matched tells the plant the recorder is fully up.
        self._record(STATUS_TOPIC, ExperimentStatus, f'{MSG_PACKAGE}/msg/ExperimentStatus', latched_qos(), store)
        self.create_timer(flush, self.flush)
        self._progress = RunProgress(node=self.get_name())
        self._progress_pub = self.create_publisher(RunProgress, PROGRESS_TOPIC, 100)
        self.create_timer(0.02, self._report_progress)
        self.get_logger().info(f'recorder ready: writing {self.bag_path} (mcap, flushed every {flush:g} s)')

    def _write_reference(self) -> None:
        """Write the run's reference into the bag, once (``/experiment/reference``, ``ExperimentReference``)."""
        store, reference, spec = self._reference
        self._reference = None
        typename = f'{MSG_PACKAGE}/msg/ExperimentReference'
        window = f', window {spec.window[0]:g}-{spec.window[1]:g} s' if spec.window else ''
        msg = store.types[typename](run=self.run.tag, source=f'{reference.name}, amplitude {spec.amplitude:g}{window}',
                                    dt=spec.dt, acceleration=np.asarray(reference.acceleration, dtype=np.float64))
        try:
            conn = self.writer.add_connection(REFERENCE_TOPIC, typename, typestore=store)
            self.writer.write(conn, time.time_ns(), bytes(store.serialize_cdr(msg, typename)))
        except OSError as err:
            self._storage_failed(err)

    def flush(self) -> None:
        """Close the pending MCAP chunk and push it to the file, so a hard kill cannot lose it."""
        if self.writer is not None:
            steps = min(self.counts[t] for t in self.step_topics)
            try:
                flush_chunk(self.writer)
            except OSError as err:
                self._storage_failed(err)
            else:
                self.flushed_steps = steps

    def _storage_failed(self, err: OSError) -> None:
        """A write to the bag failed: stop writing (the file keeps its complete chunks) and tell the plant."""
        if self.storage_error is not None:
            return
        self.storage_error = err
        self.writer = None               # closing it would write again; the chunks in the file are what is kept
        steps = min(self.counts[t] for t in self.step_topics)
        what = 'no space left on device' if err.errno == errno.ENOSPC else (os.strerror(err.errno or 0) or str(err))
        reason = (f'{what} writing {self.bag_path} (the file keeps at least the {self.flushed_steps} steps of its '
                  f'last flush; free space, then shake-table recover {self.bag_path})')
        self.get_logger().error(f'recording stopped at step {steps}: {reason}')
        if self.run.bound:
            self._fault_pub.publish(NodeFault(run=self.run.tag, node=self.get_name(), step=steps, reason=reason))

    def _report_progress(self) -> None:
        if self.run.bound:
            msg = self._progress
            msg.run = self.run.tag
            msg.steps = min(self.counts[t] for t in self.step_topics)
            msg.ignored = self.ignored
            self._progress_pub.publish(msg)

    def _record(self, topic: str, cls, typename: str, qos, store, tagged: bool = True):
        conn = self.writer.add_connection(topic, typename, typestore=store)
        self.counts[topic] = 0
        write = self.writer.write
        counts = self.counts
        run = self.run
        is_status = topic == STATUS_TOPIC
        is_state = topic == STATE_TOPIC

        taps = self.taps

        def callback(raw: bytes) -> None:
            if is_status:
                status = deserialize_message(raw, ExperimentStatus)     # a few messages a second: bind, drain
                if not run.accepts_status(status.run, status.run_id, status.state):
                    self.ignored += 1
                    return
                self._on_status(status)
            elif tagged and raw_run_tag(raw) != run.tag:
                if raw_run_tag(raw) != run.warmup_tag:      # the run's own warm-up is not another run's
                    self.ignored += 1
                return
            if self.storage_error is not None:
                return                       # the recording has ended (module docstring)
            now = time.time_ns()
            try:
                write(conn, now, raw)
            except OSError as err:
                self._storage_failed(err)
                return
            counts[topic] += 1
            for tap in taps:                 # the live view in this process (metrics.live_node)
                tap(topic, raw, now)
            if topic == SCORE_TOPIC:
                self._score_seen = True
            elif is_state and counts[topic] % PROGRESS_EVERY == 0:
                self._report_progress()      # while it catches up a backlog, its timer waits behind the messages
        self._subs.append(self.create_subscription(cls, topic, callback, qos, raw=True))
        return conn

    def _on_status(self, msg: ExperimentStatus) -> None:
        if self._reference is not None and self.writer is not None:
            self._write_reference()
        if msg.state in (ExperimentStatus.FINISHED, ExperimentStatus.ABORTED) and self._drain_timer is None:
            self._steps_run = int(msg.step)
            self._deadline = time.monotonic() + self.drain_timeout
            self._drain_timer = self.create_timer(0.02, self._drain)

    def _drain(self) -> None:
        complete = all(self.counts[t] >= self._steps_run for t in self.step_topics)
        if (complete and (self._score_seen or not self.wait_for_score)) or time.monotonic() > self._deadline \
                or self.storage_error is not None:
            self._drain_timer.cancel()
            if not complete and self.storage_error is None:
                self.get_logger().warning(f'bag incomplete after {self.drain_timeout:g} s: {self.counts}')
            self.done = True

    def _write_foreign_count(self, writer) -> None:
        """The messages of other runs this recorder ignored, into the bag last (``/diagnostics``, a status
        ``recorder: foreign messages`` with the run id): the summary says how many (metrics.analysis)."""
        store = self._store
        T = store.types
        typename = 'diagnostic_msgs/msg/DiagnosticArray'
        now = time.time_ns()
        stamp = T['builtin_interfaces/msg/Time'](sec=now // 1_000_000_000, nanosec=now % 1_000_000_000)
        kv = T['diagnostic_msgs/msg/KeyValue']
        status = T['diagnostic_msgs/msg/DiagnosticStatus'](
            level=0 if not self.ignored else 1, name='recorder: foreign messages',
            message=f'{self.ignored} messages of other runs ignored', hardware_id='',
            values=[kv(key='run_id', value=self.run.run_id or ''), kv(key='foreign_messages', value=str(self.ignored))])
        msg = T[typename](header=T['std_msgs/msg/Header'](stamp=stamp, frame_id=''), status=[status])
        writer.write(self._diagnostics_connection, now, bytes(store.serialize_cdr(msg, typename)))

    def close(self) -> None:
        """Finalise the bag (idempotent)."""
        if self.writer is not None:
            writer, self.writer = self.writer, None
            try:
                self._write_foreign_count(writer)
                writer.close()
            except OSError as err:       # the disk filled at the very end: the flushed chunks are kept
                self._storage_failed(err)
                return
            self.get_logger().info(f'bag finalised: {self.bag_path} ({sum(self.counts.values())} messages)')

    def destroy_node(self) -> None:
        self.close()
        if self in _IN_PROCESS:
            _IN_PROCESS.remove(self)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the node until the experiment ends or SIGINT/SIGTERM."""
    return run_node(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
