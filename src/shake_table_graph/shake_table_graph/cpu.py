"""Where a thread runs: the CPU it is on, pinning it to one, and which running machine this is.

Why the graph pins threads at all (docs/performance.md, "A controller of the user's at 1 kHz"): on a VM the
hypervisor pauses a vCPU 1-26 times a second for 1.7-3.8 ms (``bench/platform_probe.py``). A pause of the CPU the
plant's clock runs on is the plant's own stall - caught up, never counted against its peers - but a pause of the
CPU an answering thread or process runs on makes its answers late while the plant ticks on. Run on the plant's
CPU, a pause holds both at once. The plant pins its clock thread (``clock_cpu``); a controller on a thread of the
plant's process (``nsbc_controller.controller_thread``) and an external controller node on the same machine
(``controller_context.json`` ``cpu``, docs/controllers.md) run beside it.

Linux only (``sched_setaffinity``, ``sched_getcpu``); elsewhere every function says it could not.
"""

from __future__ import annotations

import os
from pathlib import Path

#: The kernel's identity of this boot: equal on two processes of one running machine, different across machines
#: (and across reboots), unlike a host name, which containers and cloned VMs share.
BOOT_ID = Path('/proc/sys/kernel/random/boot_id')


def current_cpu() -> int | None:
    """The CPU the calling thread runs on now, or None where that cannot be known."""
    try:
        import ctypes
        cpu = int(ctypes.CDLL(None).sched_getcpu())
    except (OSError, AttributeError):
        return None
    return cpu if cpu >= 0 else None


def pin_thread(cpu: int) -> set[int] | None:
    """Pin the calling thread (only it: threads it starts later inherit it) to ``cpu``; its affinity before, or
    None where that cannot be done (``cpu`` not among this thread's allowed CPUs, a platform without affinity)."""
    try:
        before = os.sched_getaffinity(0)
        if cpu not in before:
            return None
        os.sched_setaffinity(0, {cpu})
    except (OSError, AttributeError):
        return None
    return before


def pin_here() -> tuple[int | None, set[int] | None]:
    """Pin the calling thread to the CPU it is on: (that CPU, its affinity before), or (None, None)."""
    cpu = current_cpu()
    before = pin_thread(cpu) if cpu is not None else None
    return (cpu, before) if before is not None else (None, None)


def machine_id() -> str:
    """This running machine's identity (:data:`BOOT_ID`), or "" where the kernel does not give one."""
    try:
        return BOOT_ID.read_text().strip()
    except OSError:
        return ''


def shared_cpu() -> int | None:
    """The CPU the launcher names for the plant's clock and an external controller node of this machine: the last
    of this process's allowed CPUs (the first takes more of a PC's interrupts), or None with only one allowed
    (nothing to choose: both run there anyway) or where affinity cannot be set."""
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except (OSError, AttributeError):
        return None
    return cpus[-1] if len(cpus) > 1 else None
