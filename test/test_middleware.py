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


def _run(role: str, topic: str, profile: Path | str) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k not in PROFILE_VARIABLES}
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    return subprocess.Popen([sys.executable, str(HERE / 'middleware' / 'wakeups.py'), role, '1000', topic], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wakeups_per_sample(*profiles: Path | str) -> list[tuple[float, str]]:
    """Per profile, a publisher of 1000 samples at ~1 kHz to a reader of another process, every pair on a topic of
    its own and all of them at once, so that each sees the same machine: the publisher's event-thread wake-ups per
    sample, and what both processes wrote (Fast DDS logs to stdout). Measured one after the other, a pair could
    meet a machine twice as busy as the pair it is compared with (0.46 against 1.05 wake-ups a sample, once)."""
    procs: list[subprocess.Popen] = []
    try:
        subs = [_run('sub', f'/wakeups_{i}', profile) for i, profile in enumerate(profiles)]
        procs += subs
        pubs = [_run('pub', f'/wakeups_{i}', profile) for i, profile in enumerate(profiles)]
        procs += pubs
        results = []
        for pub, sub in zip(pubs, subs):
            out, pub_err = pub.communicate(timeout=60)
            sub_out, sub_err = sub.communicate(timeout=60)
            assert pub.returncode == 0, (pub.args, out + pub_err)
            assert int(sub_out.split()[-1]) == 1000, (sub.args, sub_out + sub_err)   # reliable: every sample came
            results.append((float(out.split()[-1]), out + pub_err + sub_out + sub_err))
        return results
    finally:
        for p in procs:                            # a timeout above: none outlives the test
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)


@pytest.mark.graph
def test_fast_dds_reads_the_profile_and_its_event_thread_no_longer_wakes_per_sample(tmp_path: Path) -> None:
    zero, long = tmp_path / 'zero.xml', tmp_path / 'long.xml'
    # Fast DDS's default suppression (a timer armed per sample sent), and one of 1 s (the timer armed once a second)
    zero.write_text(PROFILE.read_text().replace('<nanosec>10000000</nanosec>', '<nanosec>0</nanosec>'))
    long.write_text(PROFILE.read_text().replace('<nanosec>10000000</nanosec>', '<nanosec>999999999</nanosec>'))
    (ours, err), (default, zero_err), (floor, long_err) = _wakeups_per_sample(PROFILE, zero, long)
    assert 'XMLPARSER' not in err + zero_err + long_err
    # Measured side by side (2026-12-25, 2 vCPUs), wake-ups per sample: quiet 0.23-0.25 (ours), 1.18-1.33 (0 s),
    # 0.008-0.037 (1 s); beside 2 busy processes 0.30-0.47, 2.2-3.4, 0.006-0.031. The duration is read and acts (the
    # 1 s profile's thread all but idle against one wake-up a sample), and ours is a fraction of the default's: the
    # fraction is the machine's (0.18-0.21 quiet, 0.11-0.15 busy), so the bound is half, not the tenth a busy machine
    # gives
    assert default > 1.0, default
    assert floor < 0.1 * default, (floor, default)
    assert ours < 0.5 * default, (ours, default)
    broken = tmp_path / 'broken.xml'
    broken.write_text(PROFILE.read_text().replace('<times>', '<times><bogus>1</bogus>'))
    [(_, err)] = _wakeups_per_sample(broken)
    assert 'XMLPARSER' in err                      # what the first check would see of a profile Fast DDS rejects
