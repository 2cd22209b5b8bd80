"""Two test hosts on one machine: two network namespaces joined by a veth pair (the project's own "lab network").

Each namespace has its own interfaces, addresses and loopback, so DDS sees two hosts: Fast DDS derives a
participant's host id from its interfaces' IPv4 addresses (its ``Host``), so the two sides never take the
shared-memory transport to each other and every message between them crosses the link as UDP, as between two PCs.
The file system, the clock and /dev/shm stay shared, which is what lets the tests compare the two sides' time stamps
directly (two real machines would need their clocks synchronised: docs/network.md).

Making namespaces needs root (CAP_SYS_ADMIN and CAP_NET_ADMIN); :func:`unavailable` says why they cannot be made
here, for a test's skip reason.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=10, check=check)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def unavailable() -> str | None:
    """Why two namespaces cannot be made on this machine (None: they can)."""
    if shutil.which('ip') is None:
        return 'two test hosts need the ip command (iproute2)'
    if os.geteuid() != 0:
        return 'two test hosts (network namespaces joined by a veth pair) need root'
    name = f'stprobe{os.getpid()}'
    probe = _ip('netns', 'add', name, check=False)
    if probe.returncode != 0:
        return f'cannot make a network namespace here: {probe.stderr.strip()}'
    _ip('netns', 'del', name, check=False)
    return None


@dataclass
class TwoHosts:
    """Namespaces ``a`` and ``b`` joined by a veth pair, addresses ``10.77.N.1`` (a) and ``10.77.N.2`` (b) on a
    /24, nothing else (no default route): DDS discovery finds the other host by multicast on the link
    (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``) or by its address (``ROS_STATIC_PEERS``).

    A context manager: made on entry, removed on exit (with every process still running in them killed).
    """

    tag: str = field(default_factory=lambda: str(os.getpid()))
    subnet: int = 77

    def __post_init__(self) -> None:
        self.names = {'a': f'st{self.tag}a', 'b': f'st{self.tag}b'}
        self.links = {'a': f'st{self.tag}a0', 'b': f'st{self.tag}b0'}
        self.addresses = {'a': f'10.77.{self.subnet}.1', 'b': f'10.77.{self.subnet}.2'}

    def __enter__(self) -> TwoHosts:
        try:
            for host in 'ab':
                _ip('netns', 'add', self.names[host])
            _ip('link', 'add', self.links['a'], 'type', 'veth', 'peer', 'name', self.links['b'])
            for host in 'ab':
                ns, link = self.names[host], self.links[host]
                _ip('link', 'set', link, 'netns', ns)
                _ip('-n', ns, 'addr', 'add', f'{self.addresses[host]}/24', 'dev', link)
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
                _ip('-n', ns, 'link', 'set', link, 'up')
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop what runs in the namespaces - SIGINT, SIGKILL after 3 s: a participant that is killed leaves its
        shared-memory ports behind for the tests after - and remove them (the veth pair goes with them)."""
        import signal
        import time
        pids = {int(pid) for ns in self.names.values()
                for pid in _ip('netns', 'pids', ns, check=False).stdout.split() if pid.isdigit()}
        for sig in (signal.SIGINT, signal.SIGKILL):
            for pid in list(pids):
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pids.discard(pid)
            deadline = time.monotonic() + 3.0
            while pids and time.monotonic() < deadline:
                pids = {pid for pid in pids if _alive(pid)}
                time.sleep(0.05)
        for ns in self.names.values():
            _ip('netns', 'del', ns, check=False)

    def command(self, host: str, argv: Sequence[str], env: Mapping[str, str] | None = None) -> list[str]:
        """``argv`` run on ``host`` ('a' or 'b') with ``env`` added to the environment."""
        extra = [f'{k}={v}' for k, v in (env or {}).items()]
        return ['ip', 'netns', 'exec', self.names[host], 'env', *extra, *argv]

    def set_link(self, host: str, up: bool) -> None:
        """Take ``host``'s end of the link down (or up again): nothing passes between the two hosts."""
        _ip('-n', self.names[host], 'link', 'set', self.links[host], 'up' if up else 'down')

    def bytes_received(self, host: str) -> int:
        """Bytes ``host``'s end of the link has received so far."""
        import json
        out = _ip('-n', self.names[host], '-s', '-j', 'link', 'show', 'dev', self.links[host]).stdout
        return int(json.loads(out)[0]['stats64']['rx']['bytes'])
