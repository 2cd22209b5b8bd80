"""A minimal Foxglove WebSocket client (subprotocol ``foxglove.sdk.v1``) for checking a live view: what a
Foxglove or Lichtblick app would receive, recorded in a thread. Used by the tests and ``bench/live_cost.py``.

Protocol (foxglove/ws-protocol): the server sends a ``serverInfo`` and an ``advertise`` of its channels as JSON text
frames; the client sends ``subscribe``; the server then sends binary ``messageData`` frames: opcode 0x01, the
subscription id (uint32 LE), the log time (uint64 LE, ns) and the payload (raw CDR for a ``cdr`` channel).
"""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
from dataclasses import dataclass, field

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 0x01


def serving(port: int, host: str = '127.0.0.1', timeout: float = 0.5) -> bool:
    """Whether a live view answers a WebSocket handshake at ``ws://host:port`` now (the connection is closed at
    once)."""
    import websocket
    try:
        websocket.create_connection(f'ws://{host}:{port}', subprotocols=[SUBPROTOCOL], timeout=timeout).close()
    except (OSError, websocket.WebSocketException):
        return False
    return True


@dataclass
class Received:
    """What a client got."""

    server_info: dict | None = None
    channels: dict[int, dict] = field(default_factory=dict)            # channel id -> the advertised channel
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)   # topic -> [(log time, payload)]

    def by_topic(self) -> dict[str, dict]:
        """Advertised channels by topic."""
        return {c['topic']: c for c in self.channels.values()}


class LiveClient:
    """Connect to ``ws://host:port`` (retrying until ``connect_timeout``), subscribe to every channel and record
    in a thread until the server closes or :meth:`stop`. With ``pause_after`` and ``pause_s`` it stops reading for
    ``pause_s`` seconds once it has read ``pause_after`` messages (a client that falls behind); ``receive_buffer``
    shrinks its socket's receive buffer (bytes), so that the kernel does not absorb what it leaves unread (on
    loopback it takes megabytes: a 10 s pause of the default run's 3 kHz was absorbed whole)."""

    def __init__(self, port: int, host: str = '127.0.0.1', connect_timeout: float = 60.0,
                 pause_after: int | None = None, pause_s: float = 0.0, receive_buffer: int | None = None) -> None:
        self.url = f'ws://{host}:{port}'
        self.connect_timeout = connect_timeout
        self.pause_after = pause_after
        self.pause_s = pause_s
        self.receive_buffer = receive_buffer
        self.received = Received()
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _connect(self):
        import websocket
        deadline = time.monotonic() + self.connect_timeout
        while not self._stop.is_set():
            try:
                options = [] if self.receive_buffer is None else [(socket.SOL_SOCKET, socket.SO_RCVBUF,
                                                                    self.receive_buffer)]
                return websocket.create_connection(self.url, subprotocols=[SUBPROTOCOL], timeout=1.0,
                                                   sockopt=options)
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        return None

    def _run(self) -> None:
        import websocket
        try:
            ws = self._connect()
            if ws is None:
                return
            count = 0
            got = self.received
            while not self._stop.is_set():
                try:
                    frame = ws.recv()
                except websocket.WebSocketTimeoutException:
                    continue
                except (websocket.WebSocketConnectionClosedException, OSError):
                    break
                if frame in ('', b''):
                    break
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg['op'] == 'serverInfo':
                        got.server_info = msg
                    elif msg['op'] == 'advertise':
                        new = [c for c in msg['channels'] if c['id'] not in got.channels]
                        got.channels.update({c['id']: c for c in new})
                        ws.send(json.dumps({'op': 'subscribe',
                                            'subscriptions': [{'id': c['id'], 'channelId': c['id']} for c in new]}))
                    continue
                if frame[0] != MESSAGE_DATA:
                    continue
                sub, log_time = struct.unpack_from('<IQ', frame, 1)
                topic = got.channels[sub]['topic']         # subscription id = channel id (as subscribed)
                got.messages.setdefault(topic, []).append((log_time, bytes(frame[13:])))
                count += 1
                if self.pause_after is not None and count == self.pause_after:
                    time.sleep(self.pause_s)               # read nothing: the server's queue for us fills
            ws.close()
        except BaseException as err:     # reported to the caller by stop()
            self.error = err

    def stop(self, timeout: float = 10.0) -> Received:
        """Stop recording (after the server closed, at once) and return what was received."""
        self._stop.set()
        self._thread.join(timeout)
        if self.error is not None:
            raise self.error
        return self.received

    def wait_closed(self, timeout: float) -> Received:
        """Wait up to ``timeout`` for the server to close the connection, then stop."""
        self._thread.join(timeout)
        return self.stop()
