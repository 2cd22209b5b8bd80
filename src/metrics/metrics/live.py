"""The live view: a Foxglove WebSocket server for the running graph (no rclpy; ``metrics.live_node`` feeds it).

Every recorded topic is served as a ``cdr`` channel with its ``ros2msg`` schema - the message definitions the bag
carries, from the project's ``.msg`` files (:func:`metrics.bag.project_typestore`) - and the raw CDR of each
message is passed through, so Foxglove (or Lichtblick) decodes it as it decodes the bag. Three derived JSON
channels are worth watching live: ``/live/scores`` (S_t and S_f, Eq. 12, over the last ``window_s`` seconds),
``/live/tracking`` (the run's reference beside the table's acceleration: the reference is the experiment's, in no
message of the graph) and ``/live/hysteresis`` (the structure's drift and restoring force, the first storey's for a
structure model).

The server is foxglove-sdk's (Rust, its own I/O threads): :meth:`LiveView.forward` only queues a message, and a
client that reads slowly loses the oldest queued messages (``backlog`` per client), it never slows the caller.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from metrics.bag import MSG_PACKAGE, project_typestore
from metrics.errors import MetricsError
from metrics.scores import score

#: The WebSocket port of ``shake-table run --live`` (Foxglove's default).
DEFAULT_PORT = 8765
SCORES_TOPIC = '/live/scores'
HYSTERESIS_TOPIC = '/live/hysteresis'
TRACKING_TOPIC = '/live/tracking'

_SCORES_SCHEMA = {'type': 'object', 'title': 'shake_table_live/Scores', 'properties': {
    'step': {'type': 'integer', 'description': 'last step of the window'},
    'window_s': {'type': 'number', 'description': 'length of the window [s]'},
    'S_t': {'type': 'number', 'description': 'time-domain similarity over the window [%] (Eq. 12)'},
    'S_f': {'type': 'number', 'description': 'frequency-domain similarity over the window [%] (Eq. 12)'}}}
_HYSTERESIS_SCHEMA = {'type': 'object', 'title': 'shake_table_live/Hysteresis', 'properties': {
    'step': {'type': 'integer'},
    'drift': {'type': 'number', 'description': 'first-storey drift [m]'},
    'restoring_force': {'type': 'number', 'description': 'first-storey restoring force [N]'}}}
_TRACKING_SCHEMA = {'type': 'object', 'title': 'shake_table_live/Tracking', 'properties': {
    'step': {'type': 'integer'},
    'reference': {'type': 'number', 'description': 'the run\'s reference acceleration [m/s^2]'},
    'acceleration': {'type': 'number', 'description': 'the table\'s measured acceleration [m/s^2]'}}}


def ros2msg_schema(typename: str, store=None) -> bytes:
    """The ``ros2msg`` schema of ``typename`` (``shake_table_msgs/msg/TableState``): its definition followed by
    those of the types it uses, as in an MCAP bag."""
    store = store or project_typestore()
    text, _ = store.generate_msgdef(typename, ros_version=2)
    return text.encode()


class LiveView:
    """The Foxglove server of one process, its channels and the derived signals.

    Parameters
    ----------
    topics : dict
        Topic -> message type (``shake_table_msgs/msg/TableState``, ``diagnostic_msgs/msg/DiagnosticArray``).
    host, port : str, int
        Where the server listens (``0.0.0.0`` for other machines).
    window_s : float
        Length of the running S_t / S_f window [s].
    dt : float
        Control period [s].
    backlog : int
        Messages queued per client before its oldest are dropped: 4096 is about 1.3 s of the run at 1 kHz (about
        3.1 messages a step), 0.6 s of a lockstep run at its ~2 kHz. (1024, 0.15 s of a lockstep run, dropped a
        message for a client that was reading, in one of the test suite's runs.)

    Raises
    ------
    MetricsError
        The server cannot listen there (the port is taken).
    """

    def __init__(self, topics: dict[str, str], host: str = '127.0.0.1', port: int = DEFAULT_PORT,
                 window_s: float = 5.0, dt: float = 0.001, backlog: int = 4096) -> None:
        import foxglove
        store = project_typestore()
        try:
            self.server = foxglove.start_server(name='shake-table NDE', host=host, port=port,
                                                message_backlog_size=backlog)
        except Exception as err:           # foxglove raises a bare RuntimeError for a taken port
            raise MetricsError(f'the live view cannot listen on {host}:{port}: {err}') from err
        self.port = self.server.port
        self.channels = {topic: foxglove.Channel(topic, message_encoding='cdr', schema=foxglove.Schema(
            name=typename, encoding='ros2msg', data=ros2msg_schema(typename, store)))
            for topic, typename in topics.items()}
        self.scores_channel = foxglove.Channel(SCORES_TOPIC, schema=_SCORES_SCHEMA)
        self.hysteresis_channel = foxglove.Channel(HYSTERESIS_TOPIC, schema=_HYSTERESIS_SCHEMA)
        self.tracking_channel = foxglove.Channel(TRACKING_TOPIC, schema=_TRACKING_SCHEMA)
        self.dt = dt
        n = max(2, int(round(window_s / dt)))
        self.window_s = n * dt
        self._reference: deque[float] = deque(maxlen=n)
        self._response: deque[float] = deque(maxlen=n)
        self._last_step = -1

    def forward(self, topic: str, raw: bytes, log_time_ns: int) -> None:
        """Queue the raw CDR of one message of ``topic`` for every subscribed client."""
        self.channels[topic].log(raw, log_time=log_time_ns)

    def add_tracking(self, step: int, reference: float, response: float) -> None:
        """One step of the run's reference and the table's acceleration (of its state)."""
        self._reference.append(reference)
        self._response.append(response)
        self._last_step = step

    def publish_scores(self, log_time_ns: int) -> dict | None:
        """S_t and S_f over the window now (on ``/live/scores``); None before a second of data."""
        if len(self._reference) < int(1.0 / self.dt):
            return None
        ref = np.fromiter(self._reference, float)
        if not np.any(ref):
            return None
        s = score(ref, np.fromiter(self._response, float), self.dt)
        msg = {'step': self._last_step, 'window_s': len(ref) * self.dt, 'S_t': float(s.s_t), 'S_f': float(s.s_f)}
        self.scores_channel.log(msg, log_time=log_time_ns)
        return msg

    def publish_hysteresis(self, step: int, drift: float, restoring_force: float, log_time_ns: int) -> None:
        """One point of the structure's hysteresis loop (on ``/live/hysteresis``)."""
        self.hysteresis_channel.log({'step': step, 'drift': drift, 'restoring_force': restoring_force},
                                    log_time=log_time_ns)

    def publish_tracking(self, step: int, reference: float, acceleration: float, log_time_ns: int) -> None:
        """One point of the reference beside the table's acceleration (on ``/live/tracking``)."""
        self.tracking_channel.log({'step': step, 'reference': reference, 'acceleration': acceleration},
                                  log_time=log_time_ns)

    def close(self) -> None:
        """Stop the server (its clients are disconnected)."""
        for ch in (*self.channels.values(), self.scores_channel, self.hysteresis_channel, self.tracking_channel):
            ch.close()
        self.server.stop()


def message_type(name: str) -> str:
    """``TableState`` -> ``shake_table_msgs/msg/TableState``."""
    return f'{MSG_PACKAGE}/msg/{name}'
