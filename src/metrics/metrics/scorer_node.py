"""The scorer node: S_t and S_f (Eq. 12) online, published as /metrics/score at the end of the run.

The score is the experiment's, not the controller's: the table acceleration of each ``/table/state`` against the
run's own reference, which the scorer builds from the same parameters as every other node
(``ground_motion.parameters``) - nothing a controller sends enters it, so a controller of the user's (an external
node that fills the command message as it likes) is scored as the built-ins are. Samples are stored by step, so
arrival order does not matter. The same numbers are recomputed from the bag's state topic afterwards
(``metrics.analysis``) and must agree. Only its own run's messages count (their ``run`` tag); every 20 ms it reports
on ``/experiment/progress`` how many commands it holds, so the plant paces a lockstep run by it and aborts a run
whose scorer falls silent.
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node

from ground_motion.parameters import declare_reference
from metrics.errors import MetricsError
from metrics.scores import RunningScore
from shake_table_graph.parameters import declare, declare_run
from shake_table_graph.qos import latched_qos, step_qos
from shake_table_graph.runtime import finish_when_acked, run_node
from shake_table_graph.topics import PROGRESS_EVERY, PROGRESS_TOPIC, SCORE_TOPIC, STATE_TOPIC, STATUS_TOPIC
from shake_table_msgs.msg import ExperimentStatus, RunProgress, Score, TableState


class ScorerNode(Node):
    """Subscribes the state and status topics; publishes /metrics/score."""

    def __init__(self, **kwargs) -> None:
        super().__init__('scorer', **kwargs)
        rate = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 10.0, 10000.0)
        self.controller_name = declare(self, 'controller', 'nsbc', 'controller name written into the score')
        self.dt = 1.0 / rate
        spec = declare_reference(self, self.dt)
        scored = declare(self, 'scored', True, 'score the run against its reference (false: an identification, '
                         'which plays a command back, has none)')
        self.reference = spec.prepare().acceleration if scored else None
        self.run = declare_run(self)
        self.received = 0                   # states of this run
        self.ignored = 0                    # messages of other runs
        self.done = False
        self.exit_code = 0
        self.score: RunningScore | None = None
        self._pending: list[tuple[int, float]] = []
        self.drain_timeout = declare(self, 'drain_timeout', 3.0, 'wait for the last messages after the end [s]',
                                     0.0, 600.0)
        self._drain_timer = None
        self._steps_run = 0
        self._deadline = 0.0
        self.pub = self.create_publisher(Score, SCORE_TOPIC, latched_qos())
        self.create_subscription(ExperimentStatus, STATUS_TOPIC, self._on_status, latched_qos())
        self.create_subscription(TableState, STATE_TOPIC, self._on_state, step_qos())
        self._progress = RunProgress(node=self.get_name())
        self._progress_pub = self.create_publisher(RunProgress, PROGRESS_TOPIC, 100)
        self.create_timer(0.02, self._report_progress)
        self.get_logger().info(f'scorer ready: {self.reference.size} steps of reference' if scored else
                               'scorer ready: no reference, the run is not scored')

    def _report_progress(self) -> None:
        if self.run.bound:
            msg = self._progress
            msg.run = self.run.tag
            msg.steps = self.received
            msg.ignored = self.ignored
            self._progress_pub.publish(msg)

    def _add(self, step: int, value: float) -> None:
        if self.score is None:                      # before the plant's status told the run length
            self._pending.append((step, value))
        else:
            self.score.add_response(step, value)

    def _on_state(self, msg: TableState) -> None:
        if msg.run != self.run.tag:
            if msg.run != self.run.warmup_tag:          # the run's own warm-up is not another run's
                self.ignored += 1
            return
        self.received += 1
        if self.received % PROGRESS_EVERY == 0:
            self._report_progress()          # busy catching up is not silent (see the recorder)
        self._add(msg.step, msg.acceleration)

    def _on_status(self, msg: ExperimentStatus) -> None:
        if not self.run.accepts_status(msg.run, msg.run_id, msg.state):
            return
        if self.score is None and msg.total_steps > 0:
            self.score = RunningScore(int(msg.total_steps), self.dt)
            if self.reference is not None:
                self.score.set_reference(self.reference)     # zero beyond its end: the ramp to neutral
            for item in self._pending:
                self._add(*item)
            self._pending.clear()
        if msg.state in (ExperimentStatus.FINISHED, ExperimentStatus.ABORTED) and self._drain_timer is None:
            # The last state and its answer may still be on their way: wait for them, within drain_timeout.
            self._steps_run = int(msg.step)
            self._deadline = time.monotonic() + self.drain_timeout
            self._drain_timer = self.create_timer(0.02, self._drain)

    def _drain(self) -> None:
        present = self.score.present_steps(self._steps_run) if self.score is not None else 0
        if self.reference is None or present >= self._steps_run or time.monotonic() > self._deadline:
            self._drain_timer.cancel()
            self._publish()
            finish_when_acked(self, [self.pub])

    def _publish(self) -> None:
        out = Score()
        out.run = self.run.tag or 0
        out.header.stamp = self.get_clock().now().to_msg()
        out.controller = self.controller_name
        result = None
        if self.reference is None:
            self.get_logger().info('not scored: the run has no reference (an identification)')
        elif self.score is not None and self.score.present_steps(self._steps_run) > 0:
            try:
                result = self.score.result(self._steps_run)
            except MetricsError as err:          # e.g. a run too short for S_f
                self.get_logger().warning(f'cannot score this run: {err}')
        if result is not None:
            out.s_t, out.s_f, out.samples = result.s_t, result.s_f, result.samples
            self.get_logger().info(f'S_f = {result.s_f:.2f} %, S_t = {result.s_t:.2f} % over {result.samples} '
                                   'steps')
        else:
            out.s_t = out.s_f = float('nan')
            if self.reference is not None and (self.score is None or self.score.present_steps(self._steps_run) == 0):
                self.get_logger().warning('no complete step to score')
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    """Run the node until the experiment ends or SIGINT/SIGTERM."""
    return run_node(ScorerNode, args)


if __name__ == '__main__':
    sys.exit(main())
