"""``shake-table report``: runs side by side, as one self-contained HTML page and a markdown summary."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

from metrics.analysis import analyze_bag
from nsbc_controller.registry import display_name, is_external
from shake_table_experiment.errors import CaseError
from shake_table_paper.results import TABLE1, TABLE2

FIGURES = ('acceleration.png', 'spectrum.png', 'hysteresis.png', 'command.png', 'nonlinear_signal.png',
           'diagnostics.png', 'ramp.png', 'timing.png', 'storeys.png')


#: The paper's cases: JMA Kobe NS, 0-40 s, scored over all of it.
PAPER_WINDOW, PAPER_STEPS = [0.0, 40.0], 40000


def _paper_value(summary: dict):
    """The paper's (S_f, S_t) for a run that is one of its cases - the record, the 0-40 s window, every step of
    it run - and the table's name; (None, None) for any other run (a 5 s run is not the paper's 40 s case)."""
    settings = summary.get('settings', {})
    if 'KJM000' not in str(settings.get('record', '')):
        return None, None
    window = [float(v) for v in settings.get('window') or []]
    if window != PAPER_WINDOW or summary.get('steps') != PAPER_STEPS:
        return None, None
    table, name = (TABLE2, 'Table 2') if settings.get('mode') == 'nde' else (TABLE1, 'Table 1')
    return table.get((settings.get('amplitude'), settings.get('structure'), settings.get('controller'))), name


def load_run(run_dir: Path) -> dict:
    """Summary and analysis of one run directory (analysing its bag when not done yet)."""
    summary_path = run_dir / 'summary.json'
    if not summary_path.is_file():
        raise CaseError(f'{run_dir}: no summary.json (is this the --out of shake-table run?)')
    summary = json.loads(summary_path.read_text())
    analysis_dir = run_dir / 'analysis'
    analysis_path = analysis_dir / 'analysis.json'
    if not analysis_path.is_file() or (not json.loads(analysis_path.read_text()).get('figures')
                                       and (run_dir / 'bag').is_dir()):
        # not analysed yet, or analysed without figures (analyze_bag(figures=False)): analysed now, with them
        analyze_bag(run_dir / 'bag', analysis_dir)
    analysis = json.loads((analysis_dir / 'analysis.json').read_text())
    paper, table = _paper_value(summary)
    return {'dir': run_dir, 'summary': summary, 'analysis': analysis, 'paper': paper, 'paper_table': table}


def _controller(summary: dict) -> str:
    """The run's controller by its name: NSBC, my_controller, or an external node by its own node name."""
    spec = str(summary.get('settings', {}).get('controller'))
    if is_external(spec):
        named = [n for n in summary.get('external_nodes', []) if n.startswith('controller ')]
        return named[0] if named else 'an external controller'
    return display_name(spec)


def _row(run: dict) -> list[str]:
    s, a, st = run['summary'], run['analysis'], run['summary'].get('settings', {})
    fmt = (lambda v: f'{v:.2f}' if isinstance(v, (int, float)) else 'n/a')
    paper = run['paper']
    return [run['dir'].name, f"{st.get('mode')} {st.get('structure')} {_controller(run['summary'])} "
            f"{100 * float(st.get('amplitude', 1)):g} %", f"{(s.get('steps') or 0) * 0.001:g}",
            f"{fmt(a.get('S_f'))} / {fmt(a.get('S_t'))}",
            f'{paper[0]:.2f} / {paper[1]:.2f} ({run["paper_table"]})' if paper else '-',
            # the benchmark's J1 and J2 (metrics.tracking), at the scorecard's resolution; an analysis of an
            # earlier version has only the whole-step delay
            fmt(a.get('J1_delay_ms', a['tracking']['delay_estimate_ms'])),
            fmt(a.get('J2_rms_error_pct', a['tracking']['normalized_rms_error_pct'])),
            f"{s.get('clock', '?')}/{s.get('launch', '?')}", str(s.get('late_steps')), str(s.get('lost_messages')),
            str(s.get('status'))]


HEAD = ['run', 'case', 'duration [s]', 'S_f / S_t [%]', 'paper S_f / S_t (the 40 s case)', 'J1 delay [ms]',
        'J2 RMS error [%]', 'clock/launch',
        'late steps', 'lost', 'status']


def is_campaign_dir(path: Path) -> bool:
    """Whether ``path`` is the ``--out`` of ``shake-table campaign`` (its table.csv and cases/) or of ``shake-table
    benchmark`` (its scorecard.md)."""
    return ((path / 'table.csv').is_file() and (path / 'cases').is_dir()) or (path / 'scorecard.md').is_file()


def _campaign_section(path: Path) -> tuple[str, list[str]]:
    """A campaign's markdown (a benchmark's scorecard.md, a study's summary.md, or table.md) and its figures as
    HTML parts."""
    kind = 'benchmark' if (path / 'scorecard.md').is_file() else 'campaign'
    md_file = next((path / name for name in ('scorecard.md', 'summary.md', 'table.md') if (path / name).is_file()),
                   path / 'table.md')
    md = md_file.read_text() if md_file.is_file() else ''
    parts = [f'<h2>{kind} {html.escape(path.name)}</h2>', _markdown_tables_html(md)]
    for fig in sorted(path.glob('*.png')):
        data = base64.b64encode(fig.read_bytes()).decode()
        parts.append(f'<h3>{html.escape(fig.stem.replace("_", " "))}</h3><img style="max-width:1200px" '
                     f'src="data:image/png;base64,{data}">')
    return f'## {kind} {path.name}\n\n' + '\n'.join(l for l in md.splitlines() if not l.startswith('# ')).strip() \
        + '\n', parts


def _markdown_tables_html(md: str) -> str:
    """Each ``###`` heading of ``md`` and the table under it (a scorecard: one table per group) as HTML."""
    html_parts, block = [], []
    for line in md.splitlines() + ['### ']:
        if line.startswith('### '):
            if block:
                html_parts.append(_markdown_table_html('\n'.join(block)))
                block = []
            if line[4:].strip():
                html_parts.append(f'<h3>{html.escape(line[4:].strip())}</h3>')
        else:
            block.append(line)
    return '\n'.join(part for part in html_parts if part)


def _markdown_table_html(md: str) -> str:
    rows = [line.strip('|').split('|') for line in md.splitlines() if line.startswith('|') and '---' not in line]
    if not rows:
        return ''
    head, body = rows[0], rows[1:]
    return ('<table><tr>' + ''.join(f'<th>{html.escape(c.strip())}</th>' for c in head) + '</tr>'
            + ''.join('<tr>' + ''.join(f'<td>{html.escape(c.strip())}</td>' for c in r) + '</tr>' for r in body)
            + '</table>')


def write_report(run_dirs: list[Path], out: Path) -> tuple[Path, Path]:
    """Write ``out/report.html`` (figures embedded) and ``out/report.md``; return both paths.

    A directory may be a run (``shake-table run --out``) or a campaign (``shake-table campaign --out``): the runs
    are compared side by side, each campaign gets its summary table and figures.
    """
    campaigns = [Path(d) for d in run_dirs if is_campaign_dir(Path(d))]
    runs = [load_run(Path(d)) for d in run_dirs if not is_campaign_dir(Path(d))]
    out.mkdir(parents=True, exist_ok=True)
    sections = [_campaign_section(c) for c in campaigns]
    md_path = out / 'report.md'
    if not runs:
        md_path.write_text('# Shake-table campaigns\n\n' + '\n'.join(m for m, _ in sections))
        html_path = out / 'report.html'
        html_path.write_text('\n'.join(['<!doctype html><html><head><meta charset="utf-8"><title>Shake-table '
                                        'campaigns</title><style>body{font-family:sans-serif;margin:2em} '
                                        'table{border-collapse:collapse} td,th{border:1px solid #999;padding:4px '
                                        '8px}</style></head><body><h1>Shake-table campaigns</h1>',
                                        *[p for _, ps in sections for p in ps], '</body></html>']))
        return html_path, md_path
    md = ['| ' + ' | '.join(HEAD) + ' |', '|' + '---|' * len(HEAD)]
    md += ['| ' + ' | '.join(_row(r)) + ' |' for r in runs]
    md_path.write_text('# Shake-table NDE runs\n\n' + '\n'.join(md) + '\n'
                       + ''.join('\n' + m for m, _ in sections))
    parts = ['<!doctype html><html><head><meta charset="utf-8"><title>Shake-table NDE runs</title><style>',
             'body{font-family:sans-serif;margin:2em} table{border-collapse:collapse} td,th{border:1px solid #999;'
             'padding:4px 8px} .grid{display:grid;grid-template-columns:repeat(%d,1fr);gap:8px} img{width:100%%}'
             % len(runs), '</style></head><body><h1>Shake-table NDE runs</h1><table><tr>']
    parts += [f'<th>{html.escape(h)}</th>' for h in HEAD]
    parts.append('</tr>')
    for r in runs:
        parts.append('<tr>' + ''.join(f'<td>{html.escape(c)}</td>' for c in _row(r)) + '</tr>')
    parts.append('</table>')
    for fig in FIGURES:
        if not any((r['dir'] / 'analysis' / fig).is_file() for r in runs):
            continue                    # storeys.png: only runs of a structure file have it
        parts.append(f'<h2>{html.escape(fig[:-4].replace("_", " "))}</h2><div class="grid">')
        for r in runs:
            path = r['dir'] / 'analysis' / fig
            if path.is_file():
                data = base64.b64encode(path.read_bytes()).decode()
                parts.append(f'<div><b>{html.escape(r["dir"].name)}</b><img src="data:image/png;base64,{data}">'
                             '</div>')
            else:
                parts.append('<div>-</div>')
        parts.append('</div>')
    parts += [p for _, ps in sections for p in ps]
    parts.append('</body></html>')
    html_path = out / 'report.html'
    html_path.write_text('\n'.join(parts))
    return html_path, md_path
