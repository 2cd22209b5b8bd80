"""Figures of one run, drawn from its bag (the paper's Figs. 8, 10, 12 and what a lab wants next to them).

Every figure has axis labels with units, a legend and the case and scores in its title; ``write_figures``
returns the paths of the PNG files it wrote.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from metrics.scores import PAPER_BAND_HZ, fourier_amplitude  # noqa: E402


def strong_window(reference: np.ndarray, dt: float, fraction: tuple[float, float] = (0.05, 0.95)) -> tuple[int, int]:
    """Sample range of the strong motion: the 5-95 % Arias-intensity window of the reference."""
    energy = np.cumsum(reference**2)
    if energy[-1] <= 0.0:
        return 0, reference.size
    lo = int(np.searchsorted(energy, fraction[0] * energy[-1]))
    hi = int(np.searchsorted(energy, fraction[1] * energy[-1]))
    return lo, max(hi, lo + 1)


def _label(ax, xlabel: str, ylabel: str, title: str | None = None, legend: str | None = 'upper right') -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(loc=legend)
    if title:
        ax.set_title(title, fontsize=10)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_figures(signals: dict[str, np.ndarray], dt: float, title: str, out_dir: Path,
                  timing: dict[str, np.ndarray] | None = None) -> list[Path]:
    """Draw the run's figures into ``out_dir``.

    Parameters
    ----------
    signals : dict
        Aligned per-step arrays: ``reference``, ``acceleration`` (required); ``command``, ``feedforward``,
        ``feedback``, ``nonlinear_signal``, ``drift``, ``restoring_force`` (drawn when present).
    dt : float
        Step [s].
    title : str
        Case and scores, shown on every figure.
    timing : dict, optional
        ``periods`` [s] and ``late_answers`` per step for the loop-timing figure.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    ref, acc = signals['reference'], signals['acceleration']
    t = np.arange(ref.size) * dt
    paths = []

    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5))
    for ax, (i0, i1) in zip(axes, [(0, ref.size), strong_window(ref, dt)]):
        ax.plot(t[i0:i1], ref[i0:i1], color='0.2', lw=1.0, label='reference r\'\'')
        ax.plot(t[i0:i1], acc[i0:i1], color='tab:red', lw=0.8, alpha=0.8, label='table y0\'\'')
        _label(ax, 'time [s]', 'acceleration [m/s$^2$]')
    axes[1].set_title('strong motion (5-95 % Arias intensity)', fontsize=9)
    axes[0].set_title(title, fontsize=10)
    paths.append(_save(fig, out_dir / 'acceleration.png'))

    f, a_r = fourier_amplitude(ref, dt)
    _, a_y = fourier_amplitude(acc, dt)
    band = f <= PAPER_BAND_HZ[1]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    ax.plot(f[band], a_r[band], color='0.2', lw=1.0, label='reference')
    ax.plot(f[band], a_y[band], color='tab:red', lw=0.8, alpha=0.8, label='table')
    ax.set_xlim(0.0, PAPER_BAND_HZ[1])
    _label(ax, 'frequency [Hz]', 'Fourier amplitude [m/s]', title, legend='best')
    paths.append(_save(fig, out_dir / 'spectrum.png'))

    if 'drift' in signals and 'restoring_force' in signals and np.any(signals['drift']):
        fig, ax = plt.subplots(figsize=(6.5, 5.5))
        ax.plot(signals['drift'] * 1e3, signals['restoring_force'] * 1e-3, color='tab:blue', lw=0.6)
        _label(ax, 'drift y1 - y0 [mm]', 'restoring force f$_k$ [kN]', legend=None)
        ax.set_title('hysteresis\n' + title, fontsize=9)
        paths.append(_save(fig, out_dir / 'hysteresis.png'))

    if 'command' in signals:
        fig, ax = plt.subplots(figsize=(10, 4.5))
        ax.plot(t, signals['command'] * 1e3, color='0.2', lw=1.0, label='command u')
        if 'feedforward' in signals:
            ax.plot(t, signals['feedforward'] * 1e3, color='tab:green', lw=0.8, label='feed-forward K$_r$ r\'\'')
        if 'feedback' in signals:
            ax.plot(t, signals['feedback'] * 1e3, color='tab:purple', lw=0.8,
                    label='feedback K$_\\sigma$ $\\sigma$\'\'')
        _label(ax, 'time [s]', 'command [mm]', title)
        paths.append(_save(fig, out_dir / 'command.png'))

    if 'nonlinear_signal' in signals:
        fig, ax = plt.subplots(figsize=(10, 4.0))
        ax.plot(t, signals['nonlinear_signal'], color='tab:orange', lw=0.7, label='$\\sigma$\'\' = y0\'\' - ybar0\'\'')
        _label(ax, 'time [s]', 'nonlinear signal [m/s$^2$]', title)
        paths.append(_save(fig, out_dir / 'nonlinear_signal.png'))

    periods = None if timing is None or timing.get('periods') is None else timing['periods'] * 1e3
    if periods is not None:
        periods = periods[np.isfinite(periods)]     # a lost state leaves no period on either side
    if periods is not None and periods.size:
        late = timing['late_answers']
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.0))
        axes[0].hist(np.clip(periods, 0, 5), bins=np.linspace(0.0, 5.0, 101), color='tab:blue')   # 50 us bins
        axes[0].set_yscale('log')
        axes[0].set_xlabel('loop period [ms] (clipped at 5)')
        axes[0].set_ylabel('steps')
        axes[0].set_title(f"p50 {timing['p50_ms']:.3f} ms, p99 {timing['p99_ms']:.3f} ms, "
                          f'max {periods.max():.1f} ms', fontsize=9)
        per_second = late.size // 1000
        counts = ((late[:per_second * 1000] > 0).reshape(per_second, 1000).sum(axis=1) if per_second
                  else np.zeros(0))
        if counts.any():
            axes[1].bar(np.arange(per_second), counts, width=1.0, color='tab:red', label='steps with late answers')
            axes[1].legend()
        else:                           # say so, rather than draw an empty panel
            axes[1].text(0.5, 0.5, f'no step with a late answer\nin {late.size} steps', ha='center', va='center',
                         transform=axes[1].transAxes, fontsize=12, color='0.3')
            axes[1].set_xlim(0, max(1, per_second))
            axes[1].set_ylim(0, 1)
        axes[1].set_xlabel('time [s]')
        axes[1].set_ylabel('late steps per second')
        fig.suptitle(title, fontsize=10)
        paths.append(_save(fig, out_dir / 'timing.png'))
    return paths


def write_diagnostics_figure(diagnostics: dict[str, np.ndarray], dt: float, title: str, out_dir: Path) -> list[Path]:
    """The controller's own diagnostics (``ControllerSignals``), one panel each, against time: ``diagnostics.png``
    (nothing when the controller reports none).

    Parameters
    ----------
    diagnostics : dict
        Name -> per-step values, as the controller reported them (units are the controller's).
    dt : float
        Step [s].
    title : str
        Case and scores.
    out_dir : Path
        Where ``diagnostics.png`` goes.
    """
    if not diagnostics:
        return []
    n = len(diagnostics)
    fig, axes = plt.subplots(n, 1, figsize=(10, 2.2 * n + 0.8), sharex=True, squeeze=False)
    for ax, (name, values) in zip(axes[:, 0], diagnostics.items()):
        ax.plot(np.arange(values.size) * dt, values, lw=0.7, color='tab:brown', label=name)
        _label(ax, '', name, legend='upper right')
    axes[-1, 0].set_xlabel('time [s]')
    fig.suptitle(f'controller diagnostics - {title}', fontsize=10)
    return [_save(fig, out_dir / 'diagnostics.png')]


def write_ramp_figure(displacement: np.ndarray, command: np.ndarray, trip: int, dt: float, title: str,
                      out_dir: Path) -> list[Path]:
    """An aborted run's last second before the trip and the ramp to neutral after it: the table displacement and
    the table input (during the ramp the interlock's raised cosine), ``ramp.png``.

    Parameters
    ----------
    displacement, command : ndarray
        Per step of the whole run, the ramp included (the states' ``displacement`` and ``command + disturbance``).
    trip : int
        The step the interlock tripped at (the first of the ramp).
    dt : float
        Step [s].
    title, out_dir
        Case and scores; where ``ramp.png`` goes.
    """
    start = max(0, trip - int(round(1.0 / dt)))
    t = np.arange(start, displacement.size) * dt
    fig, ax = plt.subplots(figsize=(10, 3.6))
    ax.plot(t, 1e3 * displacement[start:], lw=0.8, color='tab:blue', label='table displacement')
    ax.plot(t, 1e3 * command[start:], lw=0.8, color='tab:orange', label='table input (the ramp after the trip)')
    ax.axvline(trip * dt, color='tab:red', lw=0.8, ls='--', label=f'interlock trip, step {trip}')
    ax.axvspan(trip * dt, displacement.size * dt, color='tab:red', alpha=0.07)
    _label(ax, 'time [s]', 'displacement [mm]', legend='upper right')
    fig.suptitle(f'the ramp to neutral - {title}', fontsize=10)
    return [_save(fig, out_dir / 'ramp.png')]


def write_storey_figures(steps: np.ndarray, drift: np.ndarray, shear: np.ndarray, title: str,
                         out_dir: Path, heights: np.ndarray | None = None) -> list[Path]:
    """Each storey's hysteresis (drift against storey shear) and the peak inter-storey drift profile.

    Parameters
    ----------
    steps : ndarray, (k,)
        The steps of the samples (decimated in a bag: ``StoreyResponse`` every ``storey_every`` steps).
    drift, shear : ndarray, (k, storeys)
        Storey drifts [m] and shears [N], bottom up.
    title : str
        Case and scores.
    out_dir : Path
        Where ``storeys.png`` goes.
    heights : ndarray, optional
        Storey heights [m]: the profile is then the drift ratio; without them, the drift [mm].
    """
    n = drift.shape[1]
    fig, axes = plt.subplots(1, n + 1, figsize=(3.2 * (n + 1), 3.6))
    for i in range(n):
        ax = axes[i]
        ax.plot(drift[:, i] * 1e3, shear[:, i] / 1e3, lw=0.6, color='tab:blue')
        _label(ax, 'drift [mm]', 'storey shear [kN]', f'storey {i + 1}', legend=None)
    peak = np.max(np.abs(drift), axis=0)
    ax = axes[n]
    levels = np.arange(1, n + 1)
    values, unit = (peak / heights * 100.0, 'peak drift ratio [%]') if heights is not None else (peak * 1e3,
                                                                                               'peak drift [mm]')
    ax.plot(np.repeat(values, 2), np.column_stack([levels - 1, levels]).ravel(), color='tab:red', lw=1.5)
    ax.set_yticks(levels - 0.5, [f'{i}' for i in levels])
    _label(ax, unit, 'storey', 'peak inter-storey drift', legend=None)
    fig.suptitle(title, fontsize=9)
    return [_save(fig, out_dir / 'storeys.png')]
