"""Probe (not a test): what a controller in a process of its own costs a step, apart from its update.

    scripts/bench bench/probes/controller_process/wakeup_cost.py [--steps 5000]

The loop's side is played by this process on a 1 kHz schedule (absolute deadlines, a sleep to each), as the
plant's clock loop does: it hands each state to an ``nsbc_controller.controller_process.ControllerProcess`` and
takes the answer at the next deadline (``late``) or as it comes, waking for it (``early``). Printed: this process's
CPU per step and the child's (``/proc/PID/stat``), for a controller that answers 0.0 and for
``examples/controllers/nsbc_plugin.py``, beside a loop with no controller process at all, and the update's own
cost in this process. On the 2-vCPU VM (2026-12-24) the wake-ups were the cost: 21 us a step for the bare loop,
65-73 with a child taking the answer at the deadline (80-97 waking for it), the child 64-88 us, against an update
of 8-15 us.
"""

from __future__ import annotations

import argparse
import os
import select
import tempfile
import time
from pathlib import Path

import numpy as np

from nsbc_controller import registry
from nsbc_controller.contract import ControllerModel, make_context
from nsbc_controller.controller_process import ControllerProcess
from nsbc_controller.controller_thread import ControllerThread
from nsbc_controller.linear_model import DiscreteAccelerationModel, PhysicalModel

DT = 1e-3
PLUGIN = Path(__file__).resolve().parents[3] / 'examples' / 'controllers' / 'nsbc_plugin.py'
TRIVIAL = 'def make_controller(context):\n    class Zero:\n        def update(self, step, state):\n' \
          '            return 0.0\n    return Zero()\n'


def _cpu(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def one(spec: str | None, args: tuple, steps: int, early: bool, cls=ControllerProcess) -> tuple[float, float]:
    """CPU per step of this process (a thread's included) and of the child [us]."""
    process = cls(spec, args) if spec else None
    child = getattr(process, '_proc', None)
    child0 = _cpu(child.pid) if child else 0.0
    cpu0, t0 = time.process_time(), time.perf_counter()
    for k in range(steps):
        deadline = t0 + (k + 1) * DT
        if process:
            process.send(k, 0.1, 0.001, 0.0, 0.0)
        got = False
        while (now := time.perf_counter()) < deadline:
            if process and early and not got:
                readable, _, _ = select.select([process.fileno()], [], [], deadline - now)
                got = bool(readable) and bool(process.poll(readable=True))
            else:
                time.sleep(deadline - now)
        if process and not early:
            process.poll()
    mine = (time.process_time() - cpu0) / steps * 1e6
    theirs = (_cpu(child.pid) - child0) / steps * 1e6 if child else 0.0
    if process:
        process.close()
    return mine, theirs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--steps', type=int, default=5000)
    a = parser.parse_args()
    lin = DiscreteAccelerationModel.from_physical(PhysicalModel(), DT)
    reference = np.sin(2 * np.pi * 2.0 * DT * np.arange(a.steps + 10))
    model = ControllerModel(tuple(float(v) for v in lin.num_s), tuple(float(v) for v in lin.den_s), 0.0)
    args = (reference, DT, model, 'nde', {}, None)
    with tempfile.TemporaryDirectory() as tmp:
        trivial = Path(tmp) / 'zero.py'
        trivial.write_text(TRIVIAL)
        print(f'{os.cpu_count()} CPUs; {a.steps} steps at 1 kHz; CPU us per step (this process, the child)')
        print(f'  no controller process           {one(None, args, a.steps, False)[0]:6.0f}')
        for cls in (ControllerProcess, ControllerThread):
            for spec in (str(trivial), str(PLUGIN)):
                for early in (False, True):
                    mine, child = one(spec, args, a.steps, early, cls)
                    print(f'  {cls.__name__[10:]:7s} {Path(spec).name:15s} {"early" if early else "late ":5s}  '
                          f'{mine:6.0f} {child:6.0f}')
        local = registry.make(str(PLUGIN), make_context(*args))
        t = time.process_time()
        for k in range(a.steps):
            local.update(k, 0.1, 0.001, 0.0, 0.0)
        print(f'  nsbc_plugin.py update in this process: {(time.process_time() - t) / a.steps * 1e6:.1f} us')


if __name__ == '__main__':
    main()
