"""Table backends: what the table_plant node drives. The node does not know which one it has.

``simulated``
    The table model of ``table_plant.models`` in the node's own process.
``udp``
    A real-time target (dSPACE, Speedgoat, NI, an MTS controller's external command input, or the stand-in of
    ``table_plant.target``) reached over UDP with the packet format of ``table_plant.udp_protocol``: per step,
    one command packet out and one measurement packet back for the same step.

Both offer ``step(command, disturbance, interlocked) -> TableOutput | None`` (None: no measurement in time, the
node holds the last one and its watchdog counts it), ``ready()`` (the table answers: checked while waiting for
peers), ``statistics()`` (for /diagnostics) and ``close()``.
"""

from __future__ import annotations

import math
import select
import socket
import time
from typing import Protocol

from table_plant.errors import TableParameterError, TargetFaultError, TargetProtocolError
from table_plant.models import TableOutput, TablePlant
from table_plant.udp_protocol import (FLAG_END, FLAG_INTERLOCKED, PING_STEP, STATUS_FAULTS, STATUS_INTERLOCK,
                                      STATUS_STROKE, STATUS_WATCHDOG, CommandPacket, MalformedPacketError,
                                      decode_measurement, encode_command)

BACKENDS = ('simulated', 'udp')


class TableBackend(Protocol):
    """The interface of a table behind the table_plant node."""

    hardware_id: str

    def ready(self) -> bool:
        """True when the table can run (a target has answered the handshake)."""

    def step(self, command: float, disturbance: float, interlocked: bool = False) -> TableOutput | None:
        """Apply ``command`` + ``disturbance`` for one period; the measurement at its end, or None if late."""

    def statistics(self) -> dict[str, str]:
        """Backend timing and error counters for the diagnostics."""

    def close(self) -> None:
        """End the run (tell the target) and release resources."""


class SimulatedTable:
    """The simulated table: :class:`~table_plant.models.TablePlant` behind the backend interface."""

    hardware_id = 'simulated table'

    def __init__(self, plant: TablePlant) -> None:
        self.plant = plant

    def ready(self) -> bool:
        """Always ready."""
        return True

    def step(self, command: float, disturbance: float, interlocked: bool = False) -> TableOutput:
        """One period of the model (raises StrokeLimitError beyond the stroke)."""
        return self.plant.step(command, disturbance)

    def statistics(self) -> dict[str, str]:
        """Nothing beyond the node's own timing."""
        return {}

    def close(self) -> None:
        """Release what the table model carries (an OpenSees structure)."""
        self.plant.close()


def _measured(displacement: float, acceleration: float) -> TableOutput:
    return TableOutput(displacement=displacement, acceleration=acceleration, true_displacement=displacement,
                       true_acceleration=acceleration, velocity=math.nan, structure_force=0.0, drift=0.0,
                       restoring_force=0.0)


class UDPTable:
    """A real-time target over UDP (``table_plant.udp_protocol``).

    Parameters
    ----------
    host, port : str, int
        The target's address.
    timeout : float
        Longest wait for the measurement of a step [s]; a later one counts as a timeout (the node holds the last
        measurement and its watchdog counts the step).

    Notes
    -----
    Sequence rules: a measurement for an *earlier* step than the one awaited is a late packet - counted and
    dropped (its step was already held); one for a *later* step, a malformed datagram, or a status with a fault
    bit raises (the node aborts): a target that breaks the protocol cannot be trusted with the table.
    """

    def __init__(self, host: str, port: int, timeout: float) -> None:
        self.address = (host, port)
        self.hardware_id = f'udp target {host}:{port}'
        self.timeout = timeout
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.connect(self.address)
        except OSError as err:          # an unknown host: a parameter error, named
            self.sock.close()
            raise TableParameterError(f'target {host}:{port}: cannot reach the host ({err})') from err
        self.sock.setblocking(False)
        self.k = 0
        self.timeouts = 0
        self.late_packets = 0
        self.refused = 0
        self._rtt: list[float] = []
        self._ready = False

    def _send(self, step: int, command: float, disturbance: float, flags: int = 0) -> None:
        packet = encode_command(CommandPacket(step=step, host_time_ns=time.time_ns(), command=command,
                                              disturbance=disturbance, flags=flags))
        try:
            self.sock.send(packet)
        except ConnectionRefusedError:       # ICMP port unreachable from an earlier datagram: nobody listens
            self.refused += 1

    def _receive(self, deadline: float, step: int):
        """The next valid measurement packet before ``deadline`` (perf_counter), or None."""
        while True:
            # Past the deadline, still take what has arrived: this process may have been descheduled while the
            # answer came in time.
            wait = max(0.0, deadline - time.perf_counter())
            readable, _, _ = select.select([self.sock], [], [], wait)
            if not readable:
                return None
            try:
                data = self.sock.recv(256)
            except ConnectionRefusedError:
                self.refused += 1
                continue
            except BlockingIOError:
                continue
            try:
                return decode_measurement(data)
            except MalformedPacketError as err:
                raise TargetProtocolError(f'{self.hardware_id} sent a malformed packet at step {step}: {err}') \
                    from err

    def ready(self) -> bool:
        """Send the handshake and take its answer if it has come (called repeatedly while waiting)."""
        if self._ready:
            return True
        self._send(PING_STEP, 0.0, 0.0)
        reply = self._receive(time.perf_counter() + 0.02, PING_STEP)
        self._ready = reply is not None and reply.step == PING_STEP
        return self._ready

    def step(self, command: float, disturbance: float, interlocked: bool = False) -> TableOutput | None:
        """Send the command of this step and wait up to ``timeout`` for its measurement."""
        k = self.k
        self.k = k + 1
        t0 = time.perf_counter()
        self._send(k, command, disturbance, FLAG_INTERLOCKED if interlocked else 0)
        deadline = t0 + self.timeout
        while True:
            reply = self._receive(deadline, k)
            if reply is None:
                self.timeouts += 1
                return None
            if reply.step == k:
                break
            if reply.step < k or reply.step == PING_STEP:
                self.late_packets += 1
                continue
            raise TargetProtocolError(f'{self.hardware_id} answered step {reply.step} while step {k} was awaited '
                                      '(out of sequence)')
        self._rtt.append(time.perf_counter() - t0)
        if reply.status & STATUS_FAULTS:
            names = [n for bit, n in ((STATUS_INTERLOCK, 'interlock'), (STATUS_STROKE, 'stroke limit'),
                                      (STATUS_WATCHDOG, 'watchdog')) if reply.status & bit]
            raise TargetFaultError(f'{self.hardware_id} reports {", ".join(names)} at step {k}')
        return _measured(reply.displacement, reply.acceleration)

    def statistics(self) -> dict[str, str]:
        """Round-trip times since the last call, timeouts and late packets so far."""
        rtt = sorted(self._rtt)
        self._rtt = []
        out = {'udp_timeouts': str(self.timeouts), 'udp_late_packets': str(self.late_packets)}
        if rtt:
            out['udp_rtt_p50_ms'] = f'{rtt[len(rtt) // 2] * 1e3:.3f}'
            out['udp_rtt_p99_ms'] = f'{rtt[min(len(rtt) - 1, int(0.99 * len(rtt)))] * 1e3:.3f}'
            out['udp_rtt_max_ms'] = f'{rtt[-1] * 1e3:.3f}'
        return out

    def close(self) -> None:
        """Tell the target the run is over, then close the socket."""
        if self.sock.fileno() >= 0:
            self._send(self.k, 0.0, 0.0, FLAG_END)
            self.sock.close()
