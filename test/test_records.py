"""Ground-motion readers, resampling and the synthetic default; bad files give clear messages."""

from __future__ import annotations

import numpy as np
import pytest

from discrete_time.baseline import highpass_weight, zero_phase_highpass
from ground_motion.defaults import BASELINE_HZ
from ground_motion.errors import RecordError
from ground_motion.records import (G, prepare_reference, read_at2, read_record, read_two_column, resample,
                                     synthetic_motion, GroundMotion)

pytestmark = pytest.mark.unit

AT2_HEADER = 'PEER NGA STRONG MOTION DATABASE RECORD\nTest, 1/1/2000\nACCELERATION TIME SERIES IN UNITS OF G\n'


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_kobe_record_reads_with_documented_pga(kobe_ns):
    m = read_at2(kobe_ns)
    assert m.acceleration.size == 7500
    assert m.dt == pytest.approx(0.02)
    assert m.pga == pytest.approx(8.181, abs=0.01)
    assert int(np.argmax(np.abs(m.acceleration))) * m.dt == pytest.approx(8.52, abs=0.03)


def test_small_at2_in_gal(tmp_path):
    """--units for a header that declares none (one that declares others is refused: test_cli)."""
    p = write(tmp_path, 'x.at2', AT2_HEADER.replace(' IN UNITS OF G', '') + 'NPTS=    4, DT=   .0100 SEC\n 1.0 2.0 3.0\n 4.0\n')
    m = read_record(p, 'gal')
    np.testing.assert_allclose(m.acceleration, [0.01, 0.02, 0.03, 0.04])
    assert m.dt == pytest.approx(0.01)


def test_two_column_with_comments_and_header(tmp_path):
    p = write(tmp_path, 'x.csv', '# my record\ntime,acc\n0.0, 0.1\n0.005, 0.2 # peak\n\n0.010, -0.1\n')
    m = read_two_column(p, 'g')
    np.testing.assert_allclose(m.acceleration, np.array([0.1, 0.2, -0.1]) * G)
    assert m.dt == pytest.approx(0.005)


@pytest.mark.parametrize('name,text,match', [
    ('missing.at2', None, 'not found'),
    ('empty.at2', '', 'empty'),
    ('npts.at2', AT2_HEADER + 'NPTS= 5, DT= .01 SEC\n1 2 3\n', 'NPTS = 5 but the file holds 3'),
    ('header.at2', AT2_HEADER + 'no npts here\n1 2 3\n', r':4: expected "NPTS'),
    ('nan.at2', AT2_HEADER + 'NPTS= 3, DT= .01 SEC\n1 nan 3\n', ':5: non-finite'),
    ('word.at2', AT2_HEADER + 'NPTS= 3, DT= .01 SEC\n1 x 3\n', ":5: not a number: 'x'"),
    ('dt0.at2', AT2_HEADER + 'NPTS= 1, DT= 0 SEC\n1\n', 'DT must be > 0'),
    ('back.csv', '0 1\n0.01 2\n0.005 3\n', ':3: time 0.005 does not increase'),
    ('uneven.csv', '0 1\n0.01 2\n0.03 3\n0.04 1\n', 'not uniform'),
    ('cols.csv', '0 1 2\n', ':1: expected 2 columns'),
    ('nancsv.csv', '0 1\n0.01 nan\n', ':2: non-finite'),
    ('one.csv', '0 1\n', 'at least 2 samples'),
], ids=lambda v: v if isinstance(v, str) and '.' in v and '\n' not in v else None)
def test_bad_records_name_file_and_line(tmp_path, name, text, match):
    p = tmp_path / name
    if text is not None:
        p.write_text(text)
    with pytest.raises(RecordError, match=match) as info:
        read_record(p)
    assert name in str(info.value)


def test_unknown_units(tmp_path):
    p = write(tmp_path, 'u.csv', '0 1\n0.01 2\n')
    with pytest.raises(RecordError, match="unknown units 'furlongs'"):
        read_record(p, 'furlongs')


def test_resampling_is_anti_aliased_and_keeps_a_sine():
    t = np.arange(0, 10, 0.02)
    m = GroundMotion(np.sin(2 * np.pi * 1.0 * t), 0.02, 's', 's')
    r = resample(m, 0.001)
    assert r.acceleration.size == 10000
    tt = np.arange(r.acceleration.size) * 0.001
    inner = slice(1000, 9000)
    np.testing.assert_allclose(r.acceleration[inner], np.sin(2 * np.pi * tt[inner]), atol=2e-3)


def test_prepare_reference_scales_and_windows():
    m = synthetic_motion(duration=10.0, dt=0.005)
    r = prepare_reference(m, 0.001, amplitude=0.5, window=(1.0, 3.0))
    assert r.acceleration.size == 2000
    assert r.dt == 0.001


def _integrals(acc, dt):
    v = np.cumsum(acc) * dt                 # as the steps are integrated (records._to_rest)
    return v, np.cumsum(v) * dt


@pytest.mark.parametrize('window', [(3.0, 7.0), (0.0, 6.0), (4.0, 10.0)], ids=['inside', 'from-the-start',
                                                                                 'to-the-end'])
def test_a_window_is_brought_in_from_rest_and_out_to_rest_and_is_the_record_between(window):
    """A window cut from a record kept the record's velocity at its ends: integrated from rest it drifted, or
    ended away from neutral (Kobe 80 %, 0-10 s, drove the table 250 mm against the whole record's 162)."""
    dt, taper = 0.001, 1.0
    m = synthetic_motion(duration=10.0, dt=dt)
    raw = m.acceleration * 0.8
    record = zero_phase_highpass(raw, dt, BASELINE_HZ)     # the whole record's baseline removed, then cut
    acc = prepare_reference(m, dt, amplitude=0.8, window=window).acceleration
    i0, i1, k = int(window[0] / dt), int(window[1] / dt), int(taper / dt)
    v, d = _integrals(acc, dt)
    v_rec, d_rec = _integrals(record, dt)
    if i1 < record.size:                    # out to rest where it cuts the record
        assert abs(v[-1]) < 1e-12 and abs(d[-1]) < 1e-12
    if i0 > 0:                              # in from rest to the record's own motion: then it is the record
        np.testing.assert_allclose(v[k - 1], v_rec[i0 + k - 1], atol=1e-12)
        np.testing.assert_allclose(d[k - 1], d_rec[i0 + k - 1], atol=1e-12)
    middle = slice(k if i0 > 0 else 0, acc.size - k if i1 < record.size else acc.size)
    np.testing.assert_array_equal(acc[middle], record[i0:i1][middle])
    assert acc[0] == record[0] if i0 == 0 else abs(acc[0]) < 1e-2 * np.max(np.abs(record))   # no step at the start
    plain = prepare_reference(m, dt, amplitude=0.8, window=window, taper=0.0).acceleration
    np.testing.assert_array_equal(plain, raw[i0:i1])                                      # --window-taper 0


def test_the_baseline_keeps_the_shaking_and_removes_the_drift():
    """``W(f)`` exactly on a sine the transform holds whole; a constant (the drift of a record's displacement
    integrated twice) is removed."""
    dt, n = 0.001, 1 << 14
    t = np.arange(n) * dt
    for f_hz in (1000 / n * 32, 1000 / n * 2):              # 1.95 Hz (the shaking), 0.12 Hz (near the corner)
        out = zero_phase_highpass(np.sin(2 * np.pi * f_hz * t), dt, 0.05, padding=0.0)
        np.testing.assert_allclose(out, highpass_weight(f_hz, 0.05) * np.sin(2 * np.pi * f_hz * t), atol=1e-9)
    assert abs(np.mean(zero_phase_highpass(np.full(n, 0.3), dt, 0.05, padding=0.0))) < 1e-12


def test_the_windows_of_kobe_the_issue_measured_stay_within_the_whole_records_stroke(kobe_ns):
    """Kobe 80 %, nonlinear, NSBC, NDE: 0-10 s drove the table 250 mm and 5-15 s 196 mm, against 162 mm for the
    whole record; brought in and out alone, 0-12 s and 2-12 s still reached 171 (the window's own drift, the
    whole record's baseline removed 7 mm of it). Every window within 5 % of the whole record."""
    from shake_table_experiment.case import Case
    from shake_table_experiment.simulation import simulate

    def peak(window):
        return simulate(Case(record=str(kobe_ns), amplitude=0.8, mode='nde', structure='nonlinear',
                             window=window)).summary()['peak_table_displacement']

    whole = peak(None)
    windows = [(0.0, 10.0), (5.0, 15.0), (0.0, 12.0), (2.0, 12.0), (4.0, 12.0), (3.0, 11.0), (6.0, 11.0)]
    peaks = {w: peak(w) for w in windows}
    assert max(peaks.values()) <= 1.05 * whole, (whole, peaks)


@pytest.mark.parametrize('kw,match', [
    ({'amplitude': 0.0}, 'amplitude must be in'),
    ({'window': (5.0, 2.0)}, 'window must satisfy'),
    ({'window': (50.0, 60.0)}, 'window starts at 50'),
], ids=['amplitude', 'window-order', 'window-outside'])
def test_bad_reference_options(kw, match):
    with pytest.raises(RecordError, match=match):
        prepare_reference(synthetic_motion(duration=10.0), **kw)


def test_synthetic_motion_is_seeded_and_kobe_like():
    a = synthetic_motion()
    b = synthetic_motion()
    np.testing.assert_array_equal(a.acceleration, b.acceleration)
    assert a.pga == pytest.approx(8.18)
    assert a.duration == pytest.approx(40.0)
    assert not np.array_equal(a.acceleration, synthetic_motion(seed=2).acceleration)


@pytest.mark.parametrize('header,units', [
    ('# time [s], acceleration [g]\n', 'g'),
    ('time,acc[gal]\n', 'gal'),
    ('# units: cm/s^2\n', 'gal'),
    ('# acceleration in g\n', 'g'),
    ('t (s); a (m/s^2)\n', 'm/s2'),
], ids=['comment-brackets-g', 'header-line-gal', 'units-colon-cm/s^2', 'in-g', 'parentheses-m/s^2'])
def test_a_text_header_names_the_units_of_its_values(tmp_path, header, units):
    values = {'g': 0.84, 'gal': 818.0, 'm/s2': 8.18}[units]
    p = write(tmp_path, 'r.txt', f'{header}0 0.0\n0.01 {values}\n0.02 0.0\n')
    m = read_record(p)
    assert m.units == units
    assert m.pga == pytest.approx(8.2, rel=0.01)


def test_units_that_contradict_a_text_header_are_refused(tmp_path):
    p = write(tmp_path, 'r.txt', '# time [s], acceleration [g]\n0 0.1\n0.01 0.84\n')
    with pytest.raises(RecordError, match=r'r.txt: --units gal contradicts the header, which names g \(line 1'):
        read_record(p, 'gal')
    assert read_record(p, 'g').units == 'g'


def test_a_text_header_with_two_units_is_refused(tmp_path):
    p = write(tmp_path, 'r.txt', '# acceleration [g]\n# units: gal\n0 0.1\n0.01 0.84\n')
    with pytest.raises(RecordError, match='two different units of acceleration'):
        read_record(p)


@pytest.mark.parametrize('name,text,units,match', [
    ('gal-as-g.txt', '0 0\n0.01 818\n', 'g', r'implausible .* a units mistake; if the values are in gal \(PGA 8.18'),
    ('gal-as-m.txt', '0 0\n0.01 818\n', None, r'read as m/s2 .* give --units gal'),
    ('gal-as-g.at2', AT2_HEADER + 'NPTS=    2, DT=   .0100 SEC\n 0.0 818.0\n', None, r'read as g .*--units gal'),
], ids=['text-gal-read-as-g', 'text-gal-read-as-m/s2', 'at2-gal-read-as-g'])
def test_a_peak_implausible_for_its_units_is_named_a_units_mistake(tmp_path, name, text, units, match):
    with pytest.raises(RecordError, match=match) as info:
        read_record(write(tmp_path, name, text), units)
    assert name in str(info.value)


def test_a_g_record_read_as_gal_is_warned_about(tmp_path):
    m = read_record(write(tmp_path, 'g-as-gal.txt', '0 0\n0.01 0.84\n'), 'gal')
    assert m.pga == pytest.approx(0.0084)
    assert len(m.warnings) == 1 and 'implausibly small' in m.warnings[0] and '--units g' in m.warnings[0]
