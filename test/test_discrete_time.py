"""discrete_time (numpy alone) against scipy, the library whose algorithms it follows."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import linalg, signal

from discrete_time.butterworth import butter
from discrete_time.filtering import bilinear, lfilter, lfilter_zi, sosfiltfilt
from discrete_time.hold import expm, ss2tf, tf2ss, zoh
from discrete_time.resampling import resample_poly

pytestmark = pytest.mark.unit

# the table and the table carrying the paper's SDOF (Eq. 1, 13), as transfer functions G0d(s)
TABLE = ([313380.0], [200.0, 19800.0, 313380.0])
MOUNTED = ([313380.0 * 200.0, 313380.0 * 54.54, 313380.0 * 37180.0],
           np.polysub(np.polymul([200.0, 19800.0 + 54.54, 313380.0 + 37180.0], [200.0, 54.54, 37180.0]),
                      np.polymul([54.54, 37180.0], [54.54, 37180.0])))


@pytest.mark.parametrize('n,scale', [(1, 0.1), (2, 1.0), (4, 3.0), (7, 10.0), (5, 300.0)],
                         ids=lambda v: str(v))
def test_expm_equals_scipy(n: int, scale: float) -> None:
    """Normwise, within 1e-12 per unit of ||A||_1: the forward error of scaling and squaring grows with the norm
    (Higham 2005), so two implementations that round differently differ by that much - up to 535 eps ||A||_1 over
    1000 draws of each case. Elementwise at 1e-12 the scale-300 case failed 123 draws of 300, and which draw a run
    got depended on the tests a worker had run before (one shared generator): each case has its own draw now."""
    a = np.random.default_rng([20, n]).standard_normal((n, n)) * scale / np.sqrt(n)
    reference = linalg.expm(a)
    difference = np.linalg.norm(expm(a) - reference, 1) / np.linalg.norm(reference, 1)
    assert difference <= 1e-12 * max(1.0, np.linalg.norm(a, 1)), difference


def test_expm_of_a_rotation_and_of_zero() -> None:
    t = 2.5
    np.testing.assert_allclose(expm([[0.0, -t], [t, 0.0]]), [[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]],
                               atol=1e-15)
    np.testing.assert_array_equal(expm(np.zeros((3, 3))), np.eye(3))


@pytest.mark.parametrize('system', [TABLE, MOUNTED], ids=['table', 'mounted'])
@pytest.mark.parametrize('dt', [1e-3, 1e-4])
def test_zoh_equals_cont2discrete(system, dt: float) -> None:
    a, b, c, d = signal.tf2ss(*system)
    ad, bd, *_ = signal.cont2discrete((a, b, c, d), dt, method='zoh')
    mine = zoh(a, b, dt)
    np.testing.assert_allclose(mine[0], ad, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(mine[1], bd, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize('system', [TABLE, MOUNTED, ([1.0, 2.0, 3.0], [1.0, 4.0, 5.0])],
                         ids=['table', 'mounted', 'biproper'])
def test_tf2ss_and_ss2tf_equal_scipy(system) -> None:
    for mine, theirs in zip(tf2ss(*system), signal.tf2ss(*system)):
        np.testing.assert_array_equal(mine, theirs)
    a, b, c, d = signal.tf2ss(*system)
    num, den = ss2tf(a, b, c, d)
    ref_num, ref_den = signal.ss2tf(a, b, c, d)
    np.testing.assert_array_equal(num, ref_num[0])
    np.testing.assert_array_equal(den, ref_den)


def test_tf2ss_refuses_an_improper_transfer_function() -> None:
    with pytest.raises(ValueError, match='improper'):
        tf2ss([1.0, 0.0, 0.0], [1.0, 1.0])


@pytest.mark.parametrize('order,cutoff,btype', [
    (2, (0.2, 20.0), 'bandpass'), (3, (1.0, 50.0), 'bandpass'), (2, 0.05, 'highpass'), (1, 10.0, 'highpass'),
    (4, 30.0, 'lowpass'), (5, 100.0, 'lowpass')], ids=lambda v: str(v))
def test_butter_equals_scipy(order: int, cutoff, btype: str) -> None:
    b, a = butter(order, cutoff, btype, fs=1000.0)
    ref_b, ref_a = signal.butter(order, cutoff, btype=btype, fs=1000.0)
    np.testing.assert_allclose(b, ref_b, rtol=1e-13, atol=1e-13 * np.max(np.abs(ref_b)))
    np.testing.assert_allclose(a, ref_a, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize('args,match', [
    ((2, (20.0, 0.2), 'bandpass'), 'band edges increasing'), ((2, 600.0, 'lowpass'), 'fs / 2'),
    ((2, 10.0, 'bandstop'), 'btype'), ((0, 10.0, 'lowpass'), 'order'), ((2, 10.0, 'bandpass'), 'two band edges')],
    ids=['reversed-band', 'above-nyquist', 'unknown-type', 'order-0', 'band-needs-two'])
def test_butter_refuses_bad_designs(args, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        butter(*args, fs=1000.0)


@pytest.mark.parametrize('n', [17, 4000, 4001])
@pytest.mark.parametrize('up,down', [(10, 1), (5, 1), (20, 1), (1, 2), (3, 2), (2, 3), (4, 4)],
                         ids=lambda v: str(v))
def test_resample_poly_equals_scipy(n: int, up: int, down: int) -> None:
    x = np.random.default_rng(20).standard_normal(n)
    mine, theirs = resample_poly(x, up, down), signal.resample_poly(x, up, down)
    assert mine.shape == theirs.shape
    np.testing.assert_allclose(mine, theirs, rtol=0.0, atol=1e-14 * np.max(np.abs(theirs)))


def test_resample_poly_keeps_a_slow_sine() -> None:
    t = np.arange(1000) * 0.01
    y = resample_poly(np.sin(2 * np.pi * 0.5 * t), 10, 1)
    t_fine = np.arange(y.size) * 0.001
    inner = slice(500, -500)        # away from the ends, where the signal outside is taken as zero
    np.testing.assert_allclose(y[inner], np.sin(2 * np.pi * 0.5 * t_fine)[inner], atol=1e-3)


def test_resample_poly_refuses_bad_factors() -> None:
    with pytest.raises(ValueError, match='integers >= 1'):
        resample_poly(np.zeros(10), 0, 1)
    with pytest.raises(ValueError, match='1-D'):
        resample_poly(np.zeros((2, 10)), 2, 1)


# the built-in motion's ground filter (Clough-Penzien) at 1 kHz
GROUND = (np.polymul([2.0 * 0.6 * 4 * np.pi, (4 * np.pi) ** 2], [1.0, 0.0, 0.0]),
          np.polymul([1.0, 2.0 * 0.6 * 4 * np.pi, (4 * np.pi) ** 2], [1.0, 2.0 * 0.7 * 1.4 * np.pi, (1.4 * np.pi) ** 2]))


def test_bilinear_equals_scipy() -> None:
    for mine, theirs in zip(bilinear(*GROUND, fs=1000.0), signal.bilinear(*GROUND, fs=1000.0)):
        np.testing.assert_allclose(mine, theirs, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize('design', ['ground', 'butter-bandpass'])
def test_lfilter_and_its_steady_state_equal_scipy(design: str) -> None:
    b, a = signal.bilinear(*GROUND, fs=1000.0) if design == 'ground' else signal.butter(2, (1.0, 20.0), 'bandpass',
                                                                                         fs=1000.0)
    x = np.random.default_rng(20).standard_normal(5000)
    np.testing.assert_allclose(lfilter(b, a, x)[0], signal.lfilter(b, a, x), rtol=1e-12, atol=1e-14)
    zi = signal.lfilter_zi(b, a)
    np.testing.assert_allclose(lfilter_zi(b, a), zi, rtol=1e-12, atol=1e-14)
    y, zf = lfilter(b, a, x, zi * x[0])
    y_ref, zf_ref = signal.lfilter(b, a, x, zi=zi * x[0])
    np.testing.assert_allclose(y, y_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(zf, zf_ref, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize('order,band,btype', [(2, 0.1, 'highpass'), (4, (1.0, 30.0), 'bandpass')],
                         ids=['highpass-1-section', 'bandpass-4-sections'])
def test_sosfiltfilt_equals_scipy(order: int, band, btype: str) -> None:
    sos = signal.butter(order, band, btype, fs=1000.0, output='sos')
    x = np.cumsum(np.random.default_rng(20).standard_normal(8000)) * 1e-3
    np.testing.assert_allclose(sosfiltfilt(sos, x), signal.sosfiltfilt(sos, x), rtol=0.0,
                               atol=1e-13 * np.max(np.abs(x)))


def test_sosfiltfilt_of_one_butter_section_is_zero_phase() -> None:
    b, a = butter(2, 5.0, 'lowpass', fs=1000.0)
    t = np.arange(4000) * 1e-3
    x = np.sin(2 * np.pi * 0.5 * t)
    y = sosfiltfilt(np.concatenate((b, a))[np.newaxis, :], x)
    np.testing.assert_allclose(y[500:-500], x[500:-500], atol=1e-4)     # 0.5 Hz passes, without delay


def test_sosfiltfilt_refuses_a_short_signal() -> None:
    with pytest.raises(ValueError, match='longer than 9 samples'):
        sosfiltfilt(signal.butter(2, 0.1, 'highpass', fs=1000.0, output='sos'), np.zeros(9))
