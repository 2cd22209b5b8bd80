"""The stand-in real-time target: the simulated table behind the UDP protocol, in a process of its own.

    shake-table target [--listen HOST:PORT] [--runs N] [--fault KIND:STEP[:MS]]

For tests and for labs to try the hardware path before connecting their own target. It answers every command
packet (``table_plant.udp_protocol``) by applying it to the table model for one period and sending the
measurement of that step, so it runs at the host's 1 kHz. Like a real target it guards itself: when commands stop
arriving during a run for ``idle_timeout`` (0.5 s) it ramps the table input to neutral on its own 1 kHz clock and
reports the watchdog bit; at the end-of-run flag it starts afresh for the next run.

Faults it can inject (``--fault``), from step STEP on: ``silent`` (stops answering), ``delay:STEP:MS`` (answers MS
milliseconds late), ``sequence`` (answers with a wrong step number), ``garbage`` (answers with random bytes).
"""

from __future__ import annotations

import math
import os
import select
import signal
import socket
import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from shake_table_graph.registry import BY_NAME
from table_plant.errors import StrokeLimitError, TablePlantError
from table_plant.noise import PAPER_NOISE, SensorNoise
from table_plant.safety import NeutralRamp
from table_plant.udp_protocol import (FLAG_END, PING_STEP, STATUS_RUNNING, STATUS_STROKE, STATUS_WATCHDOG,
                                      MalformedPacketError, MeasurementPacket, decode_command, encode_measurement,
                                      parse_address)

# The table model (numpy) is imported when a target is created, so that ``shake-table target --help`` answers at once.
if TYPE_CHECKING:
    from table_plant.models import TableParameters

FAULTS = ('silent', 'delay', 'sequence', 'garbage')
DEFAULT_ADDRESS = '127.0.0.1:9870'
#: Nice value of the stand-in where permitted: that of the plant (shake_table_graph.registry.NODES), so it is
#: not starved by the graph on 2 cores (stalls of 10 ms at normal priority tripped the host's watchdog).
TARGET_NICE = BY_NAME['table_plant'].nice


@dataclass(frozen=True)
class Fault:
    """A fault the stand-in injects from ``step`` on."""

    kind: str
    step: int
    delay_ms: float = 0.0

    @classmethod
    def parse(cls, text: str) -> Fault:
        """``KIND:STEP[:MS]`` -> Fault; raise TablePlantError naming the allowed forms."""
        parts = text.split(':')
        try:
            kind, step = parts[0], int(parts[1])
            delay = float(parts[2]) if len(parts) > 2 else 0.0
        except (IndexError, ValueError):
            raise TablePlantError(f'--fault {text!r}: expected KIND:STEP[:MS] with KIND one of {FAULTS}') from None
        if kind not in FAULTS or step < 0 or (kind == 'delay') != (len(parts) == 3) or delay < 0.0:
            raise TablePlantError(f'--fault {text!r}: expected KIND:STEP with KIND one of {FAULTS}, or '
                                  'delay:STEP:MS')
        return cls(kind, step, delay)


class StandInTarget:
    """The simulated table answering the UDP protocol.

    Parameters
    ----------
    address : tuple
        (host, port) to listen on.
    table, noise, stroke : TableParameters, SensorNoise, float
        The table it simulates (defaults: the paper's bare table with the paper's noise).
    fault : Fault, optional
        A fault to inject.
    idle_timeout, ramp_time : float
        The target's own watchdog: ramp to neutral when no command came for ``idle_timeout`` [s].
    """

    def __init__(self, address: tuple[str, int], table: TableParameters | None = None,
                 noise: SensorNoise = PAPER_NOISE, stroke: float = 0.3, fault: Fault | None = None,
                 idle_timeout: float = 0.5, ramp_time: float = 1.0, dt: float = 0.001) -> None:
        from table_plant.models import TableParameters
        self.table = table if table is not None else TableParameters()
        self.noise, self.stroke, self.dt = noise, stroke, dt
        self.fault = fault
        self.idle_timeout, self.ramp_time = idle_timeout, ramp_time
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(address)
        self.address = self.sock.getsockname()
        self.runs_done = 0
        self.malformed = 0
        self._reset()

    def _reset(self) -> None:
        from table_plant.models import TablePlant
        self.plant = TablePlant(self.table, self.dt, noise=self.noise, stroke=self.stroke)
        self.expected = 0
        self.status = STATUS_RUNNING
        self.last_input = 0.0
        self.last_reply: bytes | None = None
        self.last_command_time: float | None = None
        self.y, self.a = 0.0, 0.0

    def _reply(self, peer, step: int) -> None:
        data = encode_measurement(MeasurementPacket(step=step, target_time_ns=time.time_ns(), displacement=self.y,
                                                    acceleration=self.a, status=self.status))
        f = self.fault
        if f is not None and step != PING_STEP and step >= f.step:
            if f.kind == 'silent':
                return
            if f.kind == 'delay':
                time.sleep(f.delay_ms * 1e-3)
            elif f.kind == 'sequence':
                data = encode_measurement(MeasurementPacket(step=step + 3, target_time_ns=time.time_ns(),
                                                            displacement=self.y, acceleration=self.a,
                                                            status=self.status))
            elif f.kind == 'garbage':
                data = os.urandom(len(data))
        self.last_reply = data
        self.sock.sendto(data, peer)

    def _apply(self, command: float, disturbance: float) -> None:
        if self.status & STATUS_STROKE:
            return                                    # at the end stop: hold
        try:
            out = self.plant.step(command, disturbance)
        except StrokeLimitError:
            self.status |= STATUS_STROKE
            return
        self.last_input = command + disturbance
        self.y, self.a = out.displacement, out.acceleration

    def _watchdog_ramp(self) -> None:
        """Commands stopped mid-run: ramp to neutral on the target's own clock, then wait for a new run."""
        print(f'target: no command for {self.idle_timeout * 1e3:.0f} ms at step {self.expected}: ramping '
              f'{self.last_input * 1e3:+.1f} mm to neutral', file=sys.stderr, flush=True)
        self.status |= STATUS_WATCHDOG
        ramp = NeutralRamp(self.last_input, max(1, round(self.ramp_time / self.dt)))
        t = time.perf_counter()
        while not ramp.done:
            self._apply(ramp.next(), 0.0)
            t += self.dt
            time.sleep(max(0.0, t - time.perf_counter()))
        self.runs_done += 1
        self._reset()

    def serve(self, runs: int = 0, stop=lambda: False) -> None:
        """Answer commands until ``runs`` runs have ended (0 = forever) or ``stop()`` is true."""
        print(f'target: listening on {self.address[0]}:{self.address[1]} (stand-in table, '
              f'{self.table.natural_frequency_hz:.2f} Hz, noise seed {self.noise.seed})', file=sys.stderr, flush=True)
        while not stop() and not (runs and self.runs_done >= runs):
            readable, _, _ = select.select([self.sock], [], [], 0.01)
            now = time.monotonic()
            if not readable:
                if self.last_command_time is not None and now - self.last_command_time > self.idle_timeout:
                    self._watchdog_ramp()
                continue
            data, peer = self.sock.recvfrom(256)
            try:
                cmd = decode_command(data)
            except MalformedPacketError as err:
                self.malformed += 1
                print(f'target: dropped a malformed packet ({err})', file=sys.stderr, flush=True)
                continue
            if cmd.step == PING_STEP:
                self._reply(peer, PING_STEP)
                continue
            if cmd.flags & FLAG_END:
                self.runs_done += 1
                self._reset()
                continue
            if cmd.step < self.expected:              # a duplicate: answer it again
                if self.last_reply is not None and cmd.step == self.expected - 1:
                    self.sock.sendto(self.last_reply, peer)
                continue
            self.last_command_time = now
            if not (math.isfinite(cmd.command) and math.isfinite(cmd.disturbance)):
                cmd_u, cmd_ud = self.last_input, 0.0   # never apply a non-finite input: hold
            else:
                cmd_u, cmd_ud = cmd.command, cmd.disturbance
            self._apply(cmd_u, cmd_ud)
            self.expected = cmd.step + 1
            self._reply(peer, cmd.step)

    def close(self) -> None:
        """Release the socket."""
        self.sock.close()


def main(argv: list[str] | None = None) -> int:
    """``shake-table target``: serve until SIGINT/SIGTERM or ``--runs`` runs."""
    import argparse
    parser = argparse.ArgumentParser(prog='shake-table target', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--listen', default=DEFAULT_ADDRESS, metavar='HOST:PORT',
                        help=f'address to listen on (default {DEFAULT_ADDRESS})')
    parser.add_argument('--runs', type=int, default=0, metavar='N', help='exit after N runs (default: serve forever)')
    parser.add_argument('--fault', metavar='KIND:STEP[:MS]', help=f'inject a fault: one of {", ".join(FAULTS)}')
    parser.add_argument('--noise-seed', type=int, default=PAPER_NOISE.seed, metavar='N',
                        help=f'seed of the measurement noise (default {PAPER_NOISE.seed})')
    parser.add_argument('--no-noise', action='store_true', help='no measurement noise')
    parser.add_argument('--idle-timeout', type=float, default=0.5, metavar='S',
                        help='ramp to neutral when no command came for S seconds during a run (default 0.5: the '
                             'Python host loop stalls up to ~0.1 s on a busy 2-core machine; a host in --clock '
                             'lockstep may pause longer: give it 10)')
    args = parser.parse_args(argv)
    try:
        address = parse_address(args.listen, listen=True)
        fault = Fault.parse(args.fault) if args.fault else None
        noise = SensorNoise() if args.no_noise else SensorNoise(PAPER_NOISE.displacement_std,
                                                                 PAPER_NOISE.acceleration_std, args.noise_seed)
        if not args.idle_timeout > 0.0:
            raise TablePlantError(f'--idle-timeout must be > 0 s, got {args.idle_timeout}')
        target = StandInTarget(address, noise=noise, fault=fault, idle_timeout=args.idle_timeout)
    except (TablePlantError, OSError) as err:
        print(f'shake-table target: error: {err}', file=sys.stderr)
        return 2
    try:        # a real-time target would run at real-time priority; here the loop nodes' nice level
        os.setpriority(os.PRIO_PROCESS, 0, TARGET_NICE)
    except OSError as err:
        print(f'target: cannot raise its priority ({err}); running at normal priority', file=sys.stderr)
    stopped = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _f: stopped.append(signum))
    try:
        target.serve(args.runs, stop=lambda: bool(stopped))
    finally:
        target.close()
    print(f'target: stopped after {target.runs_done} run(s), {target.malformed} malformed packets', file=sys.stderr)
    return 0
