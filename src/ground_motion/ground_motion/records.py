"""Ground-motion records: reading, unit conversion, resampling to the control rate, scaling, windowing.

Formats
-------
PEER AT2
    Four header lines, the fourth ``NPTS = n, DT = dt SEC``, then values (in g unless ``units`` says otherwise).
Two-column text / CSV
    ``time, acceleration`` per line, separated by commas, semicolons or white space; ``#`` starts a comment; an
    optional non-numeric header line. Time must increase uniformly. Units of the acceleration named in the header
    or the comments before the data (``acc [g]``, ``acceleration (cm/s^2)``, ``units: gal``) are read; without
    them the values are m/s^2. ``--units`` that contradicts them is refused.

Every record is checked for a peak that is implausible for its units (beyond 5 g: a gal file read as g), which
is named as a units mistake with the units that would make it plausible.

Resampling is ``scipy.signal.resample_poly``'s (``discrete_time.resampling``: polyphase FIR with a Kaiser window): an anti-aliased (and
anti-imaging) rational-rate conversion, so a 50 Hz record becomes a 1 kHz reference without the staircase of a
hold or the kinks of linear interpolation.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from fractions import Fraction
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from discrete_time.butterworth import butter
from discrete_time.filtering import bilinear, lfilter, sosfiltfilt
from discrete_time.resampling import resample_poly
from discrete_time.baseline import PADDING_S, zero_phase_highpass
from ground_motion.defaults import BASELINE_HZ, WINDOW_TAPER_S
from ground_motion.errors import RecordError

G = 9.80665
UNITS = {'g': G, 'gal': 0.01, 'm/s2': 1.0}


@dataclass(frozen=True)
class GroundMotion:
    """A reference acceleration sampled uniformly, in m/s^2."""

    acceleration: NDArray[np.float64]
    dt: float
    name: str
    source: str
    warnings: tuple[str, ...] = ()     # what the user should know (units that contradict the file's header)
    units: str = 'm/s2'                # the units the file's values were read in

    @property
    def duration(self) -> float:
        """Length [s]."""
        return self.acceleration.size * self.dt

    @property
    def pga(self) -> float:
        """Peak absolute acceleration [m/s^2]."""
        return float(np.max(np.abs(self.acceleration))) if self.acceleration.size else 0.0


def _units_factor(units: str, path: str) -> float:
    try:
        return UNITS[units]
    except KeyError:
        raise RecordError(f'{path}: unknown units {units!r}; allowed: {", ".join(UNITS)}') from None


#: Units named by AT2 headers ("ACCELERATION TIME SERIES IN UNITS OF G"), as the ``units`` they mean.
_AT2_UNITS = {'G': 'g', 'CM/S/S': 'gal', 'CM/SEC/SEC': 'gal', 'CM/S^2': 'gal', 'CM/S2': 'gal', 'GAL': 'gal',
              'M/S/S': 'm/s2', 'M/SEC/SEC': 'm/s2', 'M/S^2': 'm/s2', 'M/S2': 'm/s2'}


def at2_header_units(line: str) -> str | None:
    """The units an AT2 header line declares (``g``, ``gal``, ``m/s2``), or None when it names none we know."""
    m = re.search(r'UNITS\s+OF\s+([A-Z0-9/^*.]+)', line.upper())
    return _AT2_UNITS.get(m.group(1).rstrip('.')) if m else None


def read_at2(path: str | Path, units: str | None = None) -> GroundMotion:
    """Read a PEER AT2 file: values in the units its header declares (``UNITS OF G``; g when it declares none), or
    in ``units`` where it declares none (``units`` that contradict the header are refused: RecordError)."""
    p = Path(path)
    lines = _read_lines(p)
    if len(lines) < 5:
        raise RecordError(f'{p}: an AT2 file needs 4 header lines and data, found {len(lines)} lines')
    declared = at2_header_units(lines[2])
    warnings: tuple[str, ...] = ()
    if units is None:
        units = declared or 'g'
    elif declared is not None and units != declared:
        # refused, as a contradicting text header is: read as gal, a file in g ran to an S_t of 0.05 %
        raise RecordError(f'{p}: --units {units} contradicts the header, which declares {declared} '
                          f'(line 3: {lines[2].strip()!r}); leave --units out to read it as {declared}, or '
                          'correct the header')
    factor = _units_factor(units, str(p))
    header = lines[3]
    m = re.search(r'NPTS\s*=\s*(\d+)\s*,?\s*DT\s*=\s*([0-9.Ee+-]+)', header, re.IGNORECASE)
    if m is None:
        raise RecordError(f'{p}:4: expected "NPTS = n, DT = dt SEC", got {header.strip()!r}')
    npts, dt = int(m.group(1)), float(m.group(2))
    if not dt > 0.0:
        raise RecordError(f'{p}:4: DT must be > 0 s, got {dt}')
    values: list[float] = []
    for number, line in enumerate(lines[4:], start=5):
        for token in line.split():
            try:
                v = float(token)
            except ValueError:
                raise RecordError(f'{p}:{number}: not a number: {token!r}') from None
            if not math.isfinite(v):
                raise RecordError(f'{p}:{number}: non-finite value {token!r}')
            values.append(v)
    if len(values) != npts:
        raise RecordError(f'{p}: header says NPTS = {npts} but the file holds {len(values)} values')
    if npts == 0:
        raise RecordError(f'{p}: the record is empty (NPTS = 0)')
    return GroundMotion(np.asarray(values) * factor, dt, p.stem, str(p), warnings, units)


#: Units a text record's header may name, as the ``units`` they mean (lower case, spaces removed).
_TEXT_UNITS = {'g': 'g', 'gal': 'gal', 'cm/s2': 'gal', 'cm/s^2': 'gal', 'cm/s/s': 'gal', 'cm/sec2': 'gal',
               'cm/sec^2': 'gal', 'cm/sec/sec': 'gal', 'cm/s²': 'gal', 'm/s2': 'm/s2', 'm/s^2': 'm/s2',
               'm/s/s': 'm/s2', 'm/sec2': 'm/s2', 'm/sec^2': 'm/s2', 'm/sec/sec': 'm/s2', 'm/s²': 'm/s2',
               'mps2': 'm/s2'}
#: Units of time a header names beside the acceleration's (not a contradiction).
_TIME_UNITS = {'s', 'sec', 'second', 'seconds', 'ms'}
_UNIT_PATTERNS = (re.compile(r'[\[(]\s*([^\])]+?)\s*[\])]'),                 # acc [g], acceleration (cm/s^2)
                  re.compile(r'units?\s*(?:of|in|[:=])\s*([a-z0-9/^*.²]+)', re.IGNORECASE),   # units: gal
                  re.compile(r'\bin\s+(g|gal|[cm]?m/s(?:\^?2|/s|²)|cm/sec(?:\^?2|/sec))\b', re.IGNORECASE))


def text_header_units(header: list[tuple[int, str]], path: str = '') -> tuple[str, str] | None:
    """The acceleration units that a text record's header lines and comments name, as ``(units, line)``.

    Parameters
    ----------
    header : list of (int, str)
        ``(line number, text)`` of the comments and the non-numeric header line before the first sample.
    path : str
        The file, for the message.

    Returns
    -------
    (str, str) or None
        ``g``, ``gal`` or ``m/s2`` and the line that names them; None when the header names no units.

    Raises
    ------
    RecordError
        The header names two different acceleration units.
    """
    found: list[tuple[str, int, str]] = []
    for number, text in header:
        for pattern in _UNIT_PATTERNS:
            for m in pattern.finditer(text):
                token = m.group(1).replace(' ', '').lower().rstrip('.,;')
                if token in _TIME_UNITS:
                    continue
                units = _TEXT_UNITS.get(token)
                if units is not None and (units, number) not in {(u, n) for u, n, _t in found}:
                    found.append((units, number, text.strip()))
    kinds = dict.fromkeys(f[0] for f in found)
    if len(kinds) > 1:
        raise RecordError(f'{path}: the header names two different units of acceleration: '
                          + ', '.join(f'{u} (line {n}: {t!r})' for u, n, t in found))
    return (found[0][0], f'line {found[0][1]}: {found[0][2]!r}') if found else None


def read_two_column(path: str | Path, units: str | None = None) -> GroundMotion:
    """Read ``time, acceleration`` rows (text or CSV, ``#`` comments, optional header line).

    The acceleration is in the units the header names (:func:`text_header_units`), else in ``units``, else
    m/s^2; ``units`` that contradict the header are refused (RecordError naming both)."""
    p = Path(path)
    times: list[float] = []
    values: list[float] = []
    header: list[tuple[int, str]] = []
    lines = _read_lines(p)
    for number, raw in enumerate(lines, start=1):
        head, _, comment = raw.partition('#')
        if not times and not values and comment.strip():
            header.append((number, comment))
        line = head.strip()
        if not line:
            continue
        tokens = [t for t in re.split(r'[,;\s]+', line) if t]
        if not times and not values and not _is_number(tokens[0]):
            header.append((number, line))      # a header line such as "time,acc[g]" or "t (s); a (g)"
            continue
        if len(tokens) != 2:
            raise RecordError(f'{p}:{number}: expected 2 columns (time, acceleration), got {len(tokens)}')
        try:
            t, v = float(tokens[0]), float(tokens[1])
        except ValueError:
            raise RecordError(f'{p}:{number}: not a number in {line!r}') from None
        if not (math.isfinite(t) and math.isfinite(v)):
            raise RecordError(f'{p}:{number}: non-finite value in {line!r}')
        if times and t <= times[-1]:
            raise RecordError(f'{p}:{number}: time {t} does not increase (previous {times[-1]})')
        times.append(t)
        values.append(v)
    if len(values) < 2:
        raise RecordError(f'{p}: needs at least 2 samples, found {len(values)}')
    steps = np.diff(times)
    dt = float(np.median(steps))
    bad = np.flatnonzero(np.abs(steps - dt) > 1e-6 * max(dt, 1e-12) + 1e-9)
    if bad.size:
        raise RecordError(f'{p}: time step is not uniform (sample {bad[0] + 2} steps by {steps[bad[0]]:g} s, '
                          f'the record by {dt:g} s)')
    declared = text_header_units(header, str(p))
    if declared is not None and units is not None and units != declared[0]:
        raise RecordError(f'{p}: --units {units} contradicts the header, which names {declared[0]} '
                          f'({declared[1]}): give --units {declared[0]} or none')
    units = declared[0] if declared is not None else (units or 'm/s2')
    factor = _units_factor(units, str(p))
    return GroundMotion(np.asarray(values) * factor, dt, p.stem, str(p), units=units)


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _read_lines(p: Path) -> list[str]:
    try:
        text = p.read_text(encoding='utf-8', errors='replace')
    except FileNotFoundError:
        raise RecordError(f'{p}: record file not found') from None
    except IsADirectoryError:
        raise RecordError(f'{p}: is a directory, not a record file') from None
    except OSError as err:
        raise RecordError(f'{p}: cannot read: {err}') from err
    lines = text.splitlines()
    if not any(line.strip() for line in lines):
        raise RecordError(f'{p}: the file is empty')
    return lines


def read_record(path: str | Path, units: str | None = None) -> GroundMotion:
    """Read a record by its extension: ``.at2`` as PEER AT2 (the units of its header, else g), anything else as
    two columns (m/s^2 unless ``units`` says otherwise)."""
    p = Path(path)
    motion = read_at2(p, units) if p.suffix.lower() == '.at2' else read_two_column(p, units)
    return check_plausible_pga(motion)


#: The largest peak ground acceleration a record may have [m/s^2]: 5 g, beyond the largest ever recorded (~4 g).
PGA_PLAUSIBLE_MAX = 5.0 * G
#: Below this peak [m/s^2] (5 gal) a record is far below any shaking a table test is made for.
PGA_PLAUSIBLE_MIN = 0.05


def check_plausible_pga(motion: GroundMotion) -> GroundMotion:
    """``motion``, refused when its peak is implausible for an earthquake in the units it was read in.

    A peak beyond :data:`PGA_PLAUSIBLE_MAX` is a units mistake (a gal file read as g is 981 times too strong):
    RecordError names the units that would make it plausible. A peak below :data:`PGA_PLAUSIBLE_MIN` (a g file
    read as gal) is added to the motion's warnings.
    """
    pga = motion.pga
    if not PGA_PLAUSIBLE_MIN <= pga <= PGA_PLAUSIBLE_MAX:
        raw = pga / UNITS[motion.units]
        fits = [u for u, f in UNITS.items() if u != motion.units and PGA_PLAUSIBLE_MIN <= raw * f <= PGA_PLAUSIBLE_MAX
                and raw * f >= 0.1]
        hint = ('; if the values are in ' + ' or '.join(f'{u} (PGA {raw * UNITS[u]:.3g} m/s^2)' for u in fits)
                + ', give --units ' + fits[0]) if fits else ''
        what = (f'{motion.source}: PGA {pga:.4g} m/s^2 ({pga / G:.3g} g) with the values read as {motion.units} '
                f'(peak value {raw:.4g})')
        if pga > PGA_PLAUSIBLE_MAX:
            raise RecordError(f'{what} is implausible for an earthquake record (beyond 5 g): a units mistake'
                              f'{hint}')
        return replace(motion, warnings=(*motion.warnings, f'{what} is implausibly small for a shake-table '
                                                          f'record (below 5 gal): a units mistake?{hint}'))
    return motion


def resample(motion: GroundMotion, dt: float) -> GroundMotion:
    """Resample to ``dt`` with an anti-aliased polyphase filter (no-op when already at ``dt``)."""
    ratio = Fraction(motion.dt / dt).limit_denominator(1000)
    if abs(float(ratio) - motion.dt / dt) > 1e-9 * motion.dt / dt:
        raise RecordError(f'{motion.source}: sampling interval {motion.dt} s is not a simple ratio of {dt} s')
    if ratio == 1:
        return replace(motion, dt=dt)
    up, down = ratio.numerator, ratio.denominator
    acc = resample_poly(motion.acceleration, up, down)
    return replace(motion, acceleration=np.asarray(acc, dtype=float), dt=dt)




def prepare_reference(motion: GroundMotion, dt: float = 0.001, amplitude: float = 1.0,
                      window: tuple[float, float] | None = None, taper: float = WINDOW_TAPER_S) -> GroundMotion:
    """The reference a controller realises: resampled to ``dt``, scaled by ``amplitude``, cut to ``window``.

    Parameters
    ----------
    motion : GroundMotion
        The record as read.
    dt : float
        Control period [s].
    amplitude : float
        Scale factor (1.0 = 100 %), in (0, 10].
    window : (float, float), optional
        Start and end time [s] inside the record.
    taper : float
        Length [s] of the half-cosine taper applied where the window cuts into the record, so a window that
        ends in strong shaking does not ask the table for a step in velocity, and of the zones in which the
        window is brought in and out as an operator would (:func:`_to_rest`): from rest to the record's own
        velocity and displacement, and back to rest at the end. With a taper the window is cut from the whole
        record with its baseline removed (``discrete_time.baseline``, the feed-forward's high-pass at
        ``BASELINE_HZ``), so it asks the table for the displacement the whole record's run realises. 0 = none of
        these: the plain cut. The result is the reference that is realised and scored.
    """
    if not 0.0 < amplitude <= 10.0:
        raise RecordError(f'{motion.source}: amplitude must be in (0, 10] (1.0 = 100 %), got {amplitude}')
    out = resample(motion, dt)
    acc = out.acceleration * amplitude
    if window is not None:
        t0, t1 = window
        if not 0.0 <= t0 < t1:
            raise RecordError(f'{motion.source}: window must satisfy 0 <= T0 < T1, got {window}')
        if t0 >= out.duration:
            raise RecordError(f'{motion.source}: window starts at {t0} s but the record lasts {out.duration:.3f} s')
        if t1 > out.duration + 0.5 * dt:
            raise RecordError(f'{motion.source}: window {t0:g}-{t1:g} s ends after the record, which lasts '
                              f'{out.duration:.3f} s: use T1 <= {out.duration:.3f}')
        i0, i1 = int(round(t0 / dt)), min(int(round(t1 / dt)), acc.size)
        m = min(int(round(taper / dt)), (i1 - i0) // 2)
        if m > 0:
            # The whole record's baseline, not the window's: a window integrated alone keeps the drift the whole
            # record's feed-forward removes (0-12 s of Kobe 80 % reached 171 mm, the whole record 162).
            acc = zero_phase_highpass(acc, dt, BASELINE_HZ, PADDING_S)
        record = acc
        acc = acc[i0:i1].copy()
        if m > 0:
            ramp = taper_ramp(m)
            if i0 > 0:
                acc[:m] *= ramp
            if i1 < record.size:
                acc[-m:] *= ramp[::-1]
            _to_rest(acc, record, i0, i1, m, dt)
    return replace(out, acceleration=np.ascontiguousarray(acc))


def _to_rest(acc: np.ndarray, record: np.ndarray, i0: int, i1: int, m: int, dt: float) -> None:
    """Bring a window of ``record`` (``acc = record[i0:i1]``, tapered over ``m`` steps at a cut end) in from rest
    and out to rest, in place.

    A window cut from a record keeps the record's velocity where it starts and where it ends: integrated from rest,
    it drifts (a window starting at 5 s of Kobe drove the table 196 mm against the whole record's 162) or ends
    away from neutral, which the feed-forward's baseline high-pass then moves the whole test to centre (0-10 s:
    250 mm). Where the window starts inside the record, two smooth pulses (``sin(pi s)``, ``sin(2 pi s)`` over the
    first ``m`` steps, zero at both ends of the zone: no step in acceleration) take the table from rest to the
    record's own velocity and displacement at the zone's end, so that after it the window is the record itself,
    displacement included; where it ends inside the record, two more over the last ``m`` steps bring velocity and
    displacement to zero. Integrated as the steps are (``v[k] = dt sum a[:k+1]``, ``d[k] = dt sum v[:k+1]``).
    """
    n = acc.size
    if i0 > 0:
        v_rec = np.cumsum(record[:i0 + m]) * dt         # the record's own state at the zone's end, from its start
        _pulses(acc, 0, m, v_rec[-1], float(np.sum(v_rec) * dt), dt)
    if i1 < record.size:
        _pulses(acc, n - m, m, 0.0, 0.0, dt)


def _pulses(acc: np.ndarray, lo: int, m: int, v_target: float, d_target: float, dt: float) -> None:
    """Add ``c1 sin(pi s) + c2 sin(2 pi s)`` to ``acc[lo:lo+m]`` so that, integrated from rest at step 0, the
    velocity and displacement at step ``lo + m - 1`` are ``v_target`` and ``d_target``."""
    s = (np.arange(m) + 0.5) / m
    basis = (np.sin(np.pi * s), np.sin(2.0 * np.pi * s))
    end = lo + m
    lever = (end - np.arange(lo, end)) * dt * dt       # what a unit acceleration at a step adds to d[end - 1]
    v_now = float(np.sum(acc[:end]) * dt)
    d_now = float(np.sum(acc[:end] * (end - np.arange(end))) * dt * dt)
    gains = np.linalg.solve([[float(np.sum(b) * dt) for b in basis], [float(np.sum(b * lever)) for b in basis]],
                            [v_target - v_now, d_target - d_now])
    acc[lo:end] += gains[0] * basis[0] + gains[1] * basis[1]


def taper_ramp(m: int) -> np.ndarray:
    """The ``m`` samples of a half-cosine ramp from 0 to 1, ``0.5 (1 - cos(pi (k + 1/2) / m))``.

    Sampled at the middle of each step, so it is symmetric (``ramp + ramp[::-1] == 1``) and never exactly 0:
    scipy.signal.windows.tukey samples the same curve at the step edges (its first sample is 0), which would change
    every windowed reference and the scores measured on them.
    """
    return 0.5 * (1.0 - np.cos(np.pi * (np.arange(m) + 0.5) / m))


def synthetic_motion(duration: float = 40.0, dt: float = 0.001, pga: float = 8.18, seed: int = 1995,
                     dominant_hz: float = 2.0, damping: float = 0.6, corner_hz: float = 0.7) -> GroundMotion:
    """Built-in seeded synthetic ground motion, the default when no record is given.

    White noise through a Clough-Penzien ground filter (Kanai-Tajimi ``dominant_hz``, ``damping``, with a
    second-order high-pass at ``corner_hz`` so the displacement stays within a table's stroke), shaped by a
    Jennings-type envelope (2 s rise, strong phase from 2 to 10 s, exponential decay), high-passed at 0.1 Hz
    (zero phase) so velocity and displacement return to zero, and scaled to ``pga`` (default: the 8.18 m/s^2
    of JMA Kobe NS). The table displacement it asks for is of the order of Kobe's (~0.2 m at 100 %).
    """
    if not (duration > 1.0 and dt > 0.0 and pga > 0.0):
        raise RecordError('synthetic motion needs duration > 1 s, dt > 0 and pga > 0')
    rng = np.random.default_rng(seed)
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    wg = 2.0 * math.pi * dominant_hz
    wf = 2.0 * math.pi * corner_hz
    b, a = bilinear(np.polymul([2.0 * damping * wg, wg**2], [1.0, 0.0, 0.0]),
                    np.polymul([1.0, 2.0 * damping * wg, wg**2], [1.0, 2.0 * 0.7 * wf, wf**2]), fs=1.0 / dt)
    acc = lfilter(b, a, rng.standard_normal(n))[0]
    envelope = np.where(t < 2.0, (t / 2.0) ** 2, np.where(t < 10.0, 1.0, np.exp(-0.25 * (t - 10.0))))
    acc = acc * envelope
    acc = sosfiltfilt(np.concatenate(butter(2, 0.1, 'highpass', fs=1.0 / dt))[np.newaxis, :], acc)
    acc *= pga / np.max(np.abs(acc))
    return GroundMotion(acc, dt, f'synthetic-seed{seed}', f'built-in synthetic motion (seed {seed})')
