"""scripts/run-node starts each package's node executable, which logs and exits on SIGINT/SIGTERM: 0, or 6 for the
plant (the run it was waiting for ends aborted)."""

from __future__ import annotations

import signal
import subprocess
import time

import pytest

from conftest import ROOT

NODES = [('table_plant', 'table_plant'), ('numerical_structure', 'numerical_structure'),
         ('nsbc_controller', 'nsbc_controller'), ('metrics', 'scorer'), ('metrics', 'recorder')]


@pytest.mark.graph
@pytest.mark.parametrize('pkg,exe', NODES, ids=[f'{p}-{e}' for p, e in NODES])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_node_starts_logs_and_exits_cleanly(pkg, exe, sig, tmp_path):
    proc = subprocess.Popen([str(ROOT / 'scripts' / 'run-node'), pkg, exe, '--ros-args', '-p',
                             f'bag_path:={tmp_path / "bag"}'], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 60.0
    lines = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if 'ready' in line:
            break
    assert any('ready' in line for line in lines), ''.join(lines)
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=30)
    if exe == 'table_plant':            # the run it was waiting to start ends ABORTED: exit 6, like during a run
        assert proc.returncode == 6, ''.join(lines) + out
        assert f'{signal.Signals(sig).name} received before the run started' in out
    else:
        assert proc.returncode == 0, ''.join(lines) + out
    assert 'shutting down' in out


@pytest.mark.graph
def test_unknown_executable_is_a_clear_error():
    proc = subprocess.run([str(ROOT / 'scripts' / 'run-node'), 'metrics', 'nope'], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    assert "no executable 'nope' in package 'metrics'" in proc.stderr


@pytest.mark.graph
def test_paper_parameter_file_is_accepted():
    cfg = ROOT / 'src' / 'shake_table_bringup' / 'config' / 'nde_paper.yaml'
    proc = subprocess.Popen([str(ROOT / 'scripts' / 'run-node'), 'numerical_structure', 'numerical_structure',
                             '--ros-args', '--params-file', str(cfg)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    line = ''
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and 'ready' not in line:
        line = proc.stdout.readline()
        if not line:
            break
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0
    assert 'nonlinear SDOF, m1=200 kg' in line, line + out
