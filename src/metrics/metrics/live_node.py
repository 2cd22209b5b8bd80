"""The live node: serves the running graph to Foxglove / Lichtblick over the Foxglove WebSocket protocol.

It runs in the metrics process (``shake-table run --live``), never in the loop's, or alone against any running
graph (``scripts/run-node metrics live``). Beside a recorder it takes the raw CDR of every message from the
recorder's callbacks (``RecorderNode.taps``): subscribing a second time cost the metrics process ~250 us a step
more (a second delivery and an rclpy callback for each of 3000 messages a second). Alone it subscribes itself. It
passes every message through (the per-step topics every ``decimation``-th step) and derives the running S_t / S_f
and the hysteresis pair (:mod:`metrics.live`). It is no progress peer of the plant: nothing waits for it, and a slow
or vanished WebSocket client only loses its own queued messages.

Given a ``run_id`` (the launcher's) it serves that run's messages and ends a few seconds after the run ends;
started alone it serves whatever runs on the ROS domain until SIGINT.
"""

from __future__ import annotations

import sys
import time
from operator import attrgetter

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from ground_motion.parameters import declare_reference
from metrics.errors import MetricsError
from metrics.live import DEFAULT_PORT, LiveView, message_type
from shake_table_graph.parameters import declare, declare_run
from shake_table_graph.qos import latched_qos, step_qos
from shake_table_graph.runtime import run_node
from shake_table_graph.topics import (COMMAND_TOPIC, DIAGNOSTICS_TOPIC, DISTURBANCE_TOPIC, SCORE_TOPIC,
                                      SIGNALS_TOPIC, STATE_TOPIC, STATUS_TOPIC, STOREYS_TOPIC, raw_run_tag)
from shake_table_graph.wire import CONTROLLER_COMMAND, STRUCTURE_DISTURBANCE, TABLE_STATE
from shake_table_msgs.msg import (ControllerCommand, ControllerSignals, ExperimentStatus, Score, StoreyResponse,
                                  StructureDisturbance, TableState)

#: The per-step topics (decimated) and the others (every message), with their classes.
STEP = {STATE_TOPIC: TableState, COMMAND_TOPIC: ControllerCommand, DISTURBANCE_TOPIC: StructureDisturbance}
OTHER = {STATUS_TOPIC: ExperimentStatus, SCORE_TOPIC: Score, STOREYS_TOPIC: StoreyResponse,
         SIGNALS_TOPIC: ControllerSignals}


class LiveNode(Node):
    """Subscribes the graph's topics; serves them and the derived channels on a Foxglove WebSocket server."""

    def __init__(self, **kwargs) -> None:
        super().__init__('live', **kwargs)
        port = declare(self, 'port', DEFAULT_PORT, 'WebSocket port of the Foxglove server', 1, 65535)
        host = declare(self, 'host', '127.0.0.1', 'address the server listens on (0.0.0.0: every interface)')
        self.decimation = declare(self, 'decimation', 1, 'serve every this many steps of the per-step topics (a '
                                  'slow link); the status, score, diagnostics and storeys always', 1, 1000)
        self.hysteresis_every = declare(self, 'hysteresis_every', 10, 'a point of /live/hysteresis and of '
                                        '/live/tracking every this many steps', 1, 1000)
        window = declare(self, 'window_s', 5.0, 'window of the running S_t / S_f [s]', 1.0, 600.0)
        self.scores_every = declare(self, 'scores_every_s', 0.5, 'how often the running S_t / S_f are published '
                                    '[s]', 0.05, 60.0)
        self.linger = declare(self, 'linger_s', 2.0, 'keep serving this long after the run ended [s]', 0.0, 600.0)
        rate = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 10.0, 10000.0)
        # the running scores are the table's acceleration against the run's reference (the scorer's)
        self.reference = declare_reference(self, 1.0 / rate).prepare().acceleration.tolist()
        self.run = declare_run(self)
        self.follow_any = not self.run.run_id
        self.done = False
        self.exit_code = 0
        topics = {t: message_type(c.__name__) for t, c in {**STEP, **OTHER}.items()}
        topics[DIAGNOSTICS_TOPIC] = 'diagnostic_msgs/msg/DiagnosticArray'
        try:
            self.view = LiveView(topics, host, port, window, 1.0 / rate)
        except MetricsError as err:
            raise ValueError(str(err)) from err
        self.forwarded = 0
        self.ignored = 0
        self._end_at: float | None = None
        self._handlers = {topic: self._step_handler(topic, cls) for topic, cls in STEP.items()}
        self._handlers.update({topic: self._other_handler(topic, cls) for topic, cls in OTHER.items()})
        self._handlers[DIAGNOSTICS_TOPIC] = self._other_handler(DIAGNOSTICS_TOPIC, None)
        share = declare(self, 'share_recorder', True, 'take the messages from the recorder of this process (one '
                        'delivery for both) instead of subscribing a second time')
        from metrics.recorder_node import in_process_recorder
        recorder = in_process_recorder() if share else None
        self._subscribed = True             # False while own subscriptions wait for the run to start
        if recorder is not None:
            recorder.taps.append(self._tap)            # the recorder filters this run's messages already
            source = 'the recorder of this process'
        else:
            # The status first; the rest once a run is running: the plant starts when its state topic has as many
            # subscribers as it has peers, and an early live view would count as one of them (a run started
            # before its controller listened: no answer to step 0).
            self._subscribed = False
            self.create_subscription(ExperimentStatus, STATUS_TOPIC, self._subscriber(STATUS_TOPIC), latched_qos(),
                                     raw=True)
            source = 'its own subscriptions, from the start of the run'
        self.create_timer(self.scores_every, self._scores)
        self.create_timer(0.1, self._check_end)
        self.get_logger().info(f'live view: ws://{host}:{self.view.port} (Foxglove or Lichtblick: open connection), '
                               f'per-step topics every {self.decimation} step(s), from {source}')

    def _subscribe_all(self) -> None:
        """The per-step and the other topics (own subscriptions; once a run is RUNNING)."""
        self._subscribed = True
        for topic, cls in {**STEP, **OTHER}.items():
            if topic != STATUS_TOPIC:
                qos = latched_qos() if topic in (SCORE_TOPIC, SIGNALS_TOPIC) else step_qos()
                self.create_subscription(cls, topic, self._subscriber(topic), qos, raw=True)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._subscriber(DIAGNOSTICS_TOPIC), 100,
                                 raw=True)

    def _tap(self, topic: str, raw: bytes, log_time_ns: int) -> None:
        handler = self._handlers.get(topic)
        if handler is not None:
            handler(raw, log_time_ns)

    def _subscriber(self, topic: str):
        handler = self._handlers[topic]
        tagged = topic not in (STATUS_TOPIC, DIAGNOSTICS_TOPIC)

        def callback(raw: bytes) -> None:
            if tagged and not self._ours(raw):
                return
            handler(raw, time.time_ns())
        return callback

    def _ours(self, raw: bytes) -> bool:
        tag = raw_run_tag(raw)
        if tag == self.run.tag or (self.follow_any and tag != self.run.warmup_tag):
            return True
        if tag != self.run.warmup_tag:             # the run's own warm-up is not another run's
            self.ignored += 1
        return False

    def _step_handler(self, topic: str, cls):
        """The per-step topics are read in place (shake_table_graph.wire: ~2 us), never deserialised (29 us)."""
        view = self.view
        decimation, every = self.decimation, self.hysteresis_every
        if cls is ControllerCommand:
            read = CONTROLLER_COMMAND.read

            def derive(m, now: int) -> None:
                pass
        else:
            if cls is StructureDisturbance:
                read, pair = STRUCTURE_DISTURBANCE.read, ('drift', 'restoring_force')
            else:
                read, pair = TABLE_STATE.read, ('structure_drift', 'structure_restoring_force')
            drift, force = (attrgetter(name) for name in pair)
            reference = self.reference if cls is TableState else None
            size = len(self.reference)

            def derive(m, now: int) -> None:
                k = m.step
                if reference is not None:
                    r = reference[k] if k < size else 0.0
                    view.add_tracking(k, r, m.acceleration)
                    if k % every == 0:
                        view.publish_tracking(k, r, m.acceleration, now)
                if k % every == 0 and (drift(m) or force(m)):     # NDE: the state carries none
                    view.publish_hysteresis(k, drift(m), force(m), now)

        def handle(raw: bytes, now: int) -> None:
            m = read(raw)
            if m.step % decimation == 0:
                view.forward(topic, raw, now)
                self.forwarded += 1
            derive(m, now)
        return handle

    def _other_handler(self, topic: str, cls):
        view = self.view

        def handle(raw: bytes, now: int) -> None:
            if cls is ExperimentStatus:
                status = deserialize_message(raw, ExperimentStatus)
                if not self.follow_any and not self.run.accepts_status(status.run, status.run_id, status.state):
                    self.ignored += 1
                    return
                if status.state in (ExperimentStatus.FINISHED, ExperimentStatus.ABORTED) and not self.follow_any:
                    self._end_at = self._end_at or time.monotonic() + self.linger
                if status.state != ExperimentStatus.WAITING and not self._subscribed:
                    self._subscribe_all()
            view.forward(topic, raw, now)
            self.forwarded += 1
        return handle

    def _scores(self) -> None:
        self.view.publish_scores(time.time_ns())

    def _check_end(self) -> None:
        if self._end_at is not None and time.monotonic() >= self._end_at and not self.done:
            self._scores()
            self.done = True

    def destroy_node(self) -> None:
        self.view.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the live view until its run ends (with a run_id) or SIGINT/SIGTERM."""
    return run_node(LiveNode, args)


if __name__ == '__main__':
    sys.exit(main())
