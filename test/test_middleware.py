"""shake_table_graph.middleware: the graph's Fast DDS profile - chosen unless the user has one, read by Fast DDS
without an error, and in effect (the writers' NACK suppression: no wake-up of the event thread per sample)."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from shake_table_graph.middleware import PROFILE, PROFILE_VARIABLES, use_graph_profile

HERE = Path(__file__).resolve().parent
NS = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


@pytest.mark.unit
def test_the_graph_profile_is_chosen_when_none_is_set() -> None:
    env: dict[str, str] = {}
    assert use_graph_profile(env) == str(PROFILE)
    assert env == {'FASTRTPS_DEFAULT_PROFILES_FILE': str(PROFILE)}


@pytest.mark.unit
@pytest.mark.parametrize('variable', PROFILE_VARIABLES)
def test_a_profile_of_the_user_is_left_as_it_is(variable: str) -> None:
    env = {variable: '/lab/fastdds.xml'}
    assert use_graph_profile(env) == '/lab/fastdds.xml'
    assert env == {variable: '/lab/fastdds.xml'}


@pytest.mark.unit
def test_the_profile_sets_a_10_ms_nack_suppression_on_the_default_writer() -> None:
    writer = ET.parse(PROFILE).getroot().find('f:profiles/f:data_writer', NS)
    assert writer.get('is_default_profile') == 'true'
    duration = writer.find('f:times/f:nackSupressionDuration', NS)
    assert (int(duration.find('f:sec', NS).text), int(duration.find('f:nanosec', NS).text)) == (0, 10_000_000)


def _run(role: str, amount: str, profile: Path | str) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k not in PROFILE_VARIABLES}
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    return subprocess.Popen([sys.executable, str(HERE / 'middleware' / 'wakeups.py'), role, amount], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wakeups_per_sample(profile: Path | str) -> tuple[float, str]:
    """Publish 1000 samples at ~1 kHz to a reader of another process; the publisher's event-thread wake-ups per
    sample, and what both processes wrote (Fast DDS logs to stdout)."""
    procs = [_run('sub', '1000', profile)]
    try:
        procs.append(_run('pub', '1000', profile))
        sub, pub = procs
        out, pub_err = pub.communicate(timeout=60)
        sub_out, sub_err = sub.communicate(timeout=60)
    finally:
        for p in procs:                            # a timeout above: neither outlives the test
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    assert pub.returncode == 0, out + pub_err
    assert int(sub_out.split()[-1]) == 1000, sub_out + sub_err      # reliable: every sample arrived
    return float(out.split()[-1]), out + pub_err + sub_out + sub_err


@pytest.mark.graph
def test_fast_dds_reads_the_profile_and_its_event_thread_no_longer_wakes_per_sample(tmp_path: Path) -> None:
    ours, err = _wakeups_per_sample(PROFILE)
    assert 'XMLPARSER' not in err
    zero = tmp_path / 'zero.xml'                   # Fast DDS's default suppression: a timer armed per sample sent
    zero.write_text(PROFILE.read_text().replace('<nanosec>10000000</nanosec>', '<nanosec>0</nanosec>'))
    default, err = _wakeups_per_sample(zero)
    assert 'XMLPARSER' not in err
    # One armed timer per 10 ms instead of one per sample: a tenth of the wake-ups (measured: 0.23-0.31 against
    # 2.5 per sample, at ~1.1 ms a sample); both measured here, side by side
    assert default > 1.0, default
    assert ours < 0.25 * default, (ours, default)
    broken = tmp_path / 'broken.xml'
    broken.write_text(PROFILE.read_text().replace('<times>', '<times><bogus>1</bogus>'))
    _, err = _wakeups_per_sample(broken)
    assert 'XMLPARSER' in err                      # what the first check would see of a profile Fast DDS rejects
