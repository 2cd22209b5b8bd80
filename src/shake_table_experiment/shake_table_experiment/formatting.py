"""The readable summaries ``shake-table`` prints."""

from __future__ import annotations

import math
import sys
from typing import TextIO

from nsbc_controller.registry import display_name
from shake_table_experiment.choices import DT, MODE_HELP


def format_scores(s: dict) -> str:
    """``S_f = 99.87 %   S_t = 99.52 %``, or why a score is not defined."""
    def one(name: str) -> str:
        v = s.get(name)
        if isinstance(v, (int, float)) and math.isfinite(v):
            return f'{name} = {v:.2f} %'
        if s.get('score_error'):
            why = s['score_error']
        elif not s.get('steps'):
            why = 'no step ran'
        elif name == 'S_f' and isinstance(s.get('S_t'), (int, float)):
            why = 'steps are missing, and a spectrum needs every one'
        else:
            why = 'no reference to score against'
        return f'{name} not defined ({why})'
    return f"{one('S_f')}   {one('S_t')}"


def _case_line(st: dict) -> str:
    mode = st['mode']
    return (f"case      {mode} ({MODE_HELP.get(mode, '')}): {st['structure']} structure, "
            f"{display_name(st['controller'])}, amplitude {100 * st['amplitude']:g} %, record {st['record']}"
            + _window_text(st))


def _window_text(st: dict) -> str:
    """What a window of the record is and what was done at its ends (ground_motion.records.prepare_reference)."""
    window = st.get('window')
    if not window:
        return ''
    taper = st.get('window_taper', 0.0)
    ends = [name for name, cut in (('start', window[0] > 0.0), ('end', True)) if cut]
    how = (f'tapered and brought {" and ".join({"start": "in from rest", "end": "out to rest"}[e] for e in ends)} '
           f'over {taper:g} s where it cuts the record, the whole record\'s baseline removed' if taper else 'cut plainly (--window-taper 0)')
    return f', window {window[0]:g}-{window[1]:g} s ({how})'


def format_run_summary(s: dict, out: str) -> str:
    """Readable summary of a graph run."""
    st = s['settings']
    fmt = (lambda v, spec: format(v, spec) if isinstance(v, (int, float)) else 'n/a')
    lines = [
        f"{_case_line(st)} ({s['clock']} clock, {s['launch']})",
        f"scores    {format_scores(s)}   ({s.get('steps')} steps, {(s.get('steps') or 0) * DT:g} s)",
        f"timing    rate {fmt(s.get('mean_rate_hz'), '.2f')} Hz, period p50 {fmt(s.get('period_p50_ms'), '.3f')} ms"
        f" p99 {fmt(s.get('period_p99_ms'), '.3f')} ms, late steps {s.get('late_steps')}, "
        f"lost messages {s.get('lost_messages')}"
        + (f", the clock pinned to CPU {s['clock_cpu']}" if s.get('clock_cpu') is not None
           else ''),
        f"status    {s.get('status')}{(': ' + s['reason']) if s.get('reason') else ''}; exit codes "
        f"{s.get('exit_codes')}",
    ]
    if s.get('warmup'):
        lines.append('warm-up   ' + ', '.join(f"{name} {w['late']} late (best {w['best_in_a_row']} in a row)"
                                             for name, w in s['warmup'].items())
                     + ' before step 0, the table at neutral')
    if s.get('external_nodes'):
        lines.append(f"external  {', '.join(s['external_nodes'])}: started by hand (their processes' exit statuses are "
                     "their own; the plant's watchdog and peer checks covered them as any node)")
    if s.get('foreign_messages'):
        lines.append(f"ignored   {s['foreign_messages']} messages of another run on this ROS domain (another run "
                     "tag): another experiment, or a node left running from an earlier one")
    lines += [
        f"written   {out}/summary.json" + (f" (no bag: {s['bag_removed']})" if s.get('bag_removed')
                                             else f", {out}/bag"),
    ]
    return '\n'.join(lines)


def json_default(obj):
    """JSON of the values ``json`` cannot write itself (NaN as null, arrays as lists)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if hasattr(obj, 'tolist'):
        return obj.tolist()
    return str(obj)


def _factor(value: float) -> str:
    """A speed factor with the digits that say it: 83, 2.4, 0.19."""
    return f'{value:.0f}' if value >= 10 else f'{value:.2g}'


def format_summary(s: dict) -> str:
    """Readable summary of a run."""
    st = s['settings']
    lines = [
        _case_line(st),
        f"scores    {format_scores(s)}   ({s['steps']} steps, {s['duration_s']:.1f} s)",
        f"peaks     table {s['peak_table_displacement'] * 1e3:.1f} mm, command {s['peak_command'] * 1e3:.1f} mm, "
        f"drift {s['peak_drift'] * 1e3:.1f} mm, reference {s['peak_reference_acceleration']:.2f} m/s2",
        f"status    {s['status']}{(': ' + s['reason']) if s['reason'] else ''}",
    ]
    if s.get('wall_time_s'):
        factor = s['real_time_factor']
        lines.append(f"speed     {s['wall_time_s']:.2f} s wall, {_factor(factor)}x real time"
                     + (' (slower than real time)' if factor < 1.0 else ''))
    if s.get('controller_update_us_per_step') is not None:
        lines.append(f"controller {s['controller_update_us_per_step']:.1f} us a step in its update")
    return '\n'.join(lines)


class ProgressLine:
    """The progress of a long command on one line of ``stream`` (stderr): rewritten in place on a terminal; where
    the stream is a file or a pipe, one line per update that changes the text when ``lines`` is True (a log holds
    each value once), else nothing."""

    def __init__(self, stream: TextIO | None = None, lines: bool = True) -> None:
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.lines = lines
        self._width = 0
        self._last = None

    def __call__(self, text: str) -> None:
        """Show ``text`` as the current progress (the same text again changes nothing)."""
        if text == self._last:
            return
        self._last = text
        if self.tty:
            print('\r' + text.ljust(self._width), end='', file=self.stream, flush=True)
            self._width = len(text)
        elif self.lines:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        """End the line on a terminal (the next output starts on a line of its own)."""
        if self.tty and self._width:
            print(file=self.stream, flush=True)
            self._width = 0
