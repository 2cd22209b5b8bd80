"""Campaigns (resumable, parallel, paper tables) and the side-by-side report."""

from __future__ import annotations

import json

import pytest

from shake_table_studies.campaign import file_matrix, paper_matrix, run_campaign
from shake_table_experiment.case import Case
from shake_table_bringup.cli import main
from shake_table_experiment.errors import CaseError
from shake_table_experiment.simulation import simulate
from shake_table_paper.results import TABLE1


@pytest.mark.graph
def test_table1_campaign_equals_simulate_case_by_case(tmp_path, kobe_ns):
    items = paper_matrix('table1', str(kobe_ns))
    rows = run_campaign(items, tmp_path / 'c', jobs=2, paper=TABLE1)
    assert len(rows) == 9
    for item, row in zip(items, rows):
        direct = simulate(item.case).scores
        assert row['S_t'] == direct.s_t and row['S_f'] == direct.s_f, item.case_id
    table = (tmp_path / 'c' / 'table.md').read_text()
    assert '| 80 % | nonlinear | IBC | mounted | simulate |' in table and '71.78 / 73.90' in table
    assert (tmp_path / 'c' / 'table.png').stat().st_size > 10_000


@pytest.mark.graph
def test_campaign_resumes_finished_cases(tmp_path):
    spec = tmp_path / 'm.yaml'
    spec.write_text('window: [0, 3]\ncases:\n  - {amplitude: 0.5, structure: linear, controller: ibc}\n'
                    '  - {amplitude: 0.5, structure: nonlinear, controller: nsbc, noise: false}\n')
    items = file_matrix(spec)
    first = run_campaign(items, tmp_path / 'c')
    marker = tmp_path / 'c' / 'cases' / items[0].case_id / 'result.json'
    data = json.loads(marker.read_text())
    data['S_t'] = -1.0                       # a kept result is not recomputed
    marker.write_text(json.dumps(data))
    second = run_campaign(items, tmp_path / 'c')
    assert second[0]['S_t'] == -1.0
    assert second[1] == first[1]


@pytest.mark.parametrize('text,match', [
    ('cases: []\n', 'non-empty list "cases"'),
    ('cases:\n  - {amplitude: 0.5, colour: red}\n', r"unknown field\(s\) \['colour'\]"),
    ('cases:\n  - {amplitude: 0.5, runner: fast}\n', 'runner must be one of'),
    ('cases:\n  - {amplitude: 20}\n', 'case 1: amplitude must be in'),
    ('cases: [\n', 'cannot read the campaign file'),
], ids=['empty', 'unknown-field', 'runner', 'amplitude', 'yaml'])
@pytest.mark.unit
def test_bad_campaign_files(tmp_path, text, match):
    spec = tmp_path / 'bad.yaml'
    spec.write_text(text)
    with pytest.raises(CaseError, match=match):
        file_matrix(spec)


@pytest.mark.graph
def test_lockstep_graph_case_in_a_campaign_matches_simulate(tmp_path):
    pytest.importorskip('rclpy')
    spec = tmp_path / 'g.yaml'
    spec.write_text('window: [0, 3]\ncases:\n  - {amplitude: 0.5, structure: nonlinear, controller: nsbc, '
                    'mode: nde, runner: lockstep}\n')
    row = run_campaign(file_matrix(spec), tmp_path / 'c')[0]
    offline = simulate(Case(amplitude=0.5, mode='nde', window=(0.0, 3.0)))
    direct = offline.scores
    assert row['S_t'] == pytest.approx(direct.s_t, abs=0.05)
    assert row['lost_messages'] == 0
    # J1-J3 and the peaks from the bag, as a simulated case has them (they were left out: '-' in the scorecard)
    from shake_table_studies.campaign import tracking
    for key, value in tracking(offline).items():
        assert row[key] == pytest.approx(value, rel=1e-3, abs=0.05), key


@pytest.mark.graph
def test_report_of_two_runs(tmp_path, capfd):
    pytest.importorskip('rclpy')
    for name, controller in (('ibc', 'ibc'), ('nsbc', 'nsbc')):
        assert main(['run', '--clock', 'lockstep', '--launch', 'composed', '--window', '0', '3', '--amplitude',
                     '0.5', '--controller', controller, '--out', str(tmp_path / name)]) == 0
    assert main(['report', str(tmp_path / 'ibc'), str(tmp_path / 'nsbc'), '--out', str(tmp_path / 'rep')]) == 0
    html_text = (tmp_path / 'rep' / 'report.html').read_text()
    assert html_text.count('data:image/png;base64,') >= 10       # figures embedded, self-contained
    md = (tmp_path / 'rep' / 'report.md').read_text()
    assert '| ibc |' in md and '| nsbc |' in md
    capfd.readouterr()


@pytest.mark.unit
def test_the_report_shows_a_structure_files_storeys(tmp_path):
    """A run of a structure file has storeys.png in its analysis: the report embeds it (it left it out)."""
    import base64
    from shake_table_studies.report import write_report
    png = base64.b64decode('iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg==')
    run = tmp_path / 'shear3'
    (run / 'analysis').mkdir(parents=True)
    (run / 'summary.json').write_text(json.dumps({'status': 'finished', 'steps': 1000, 'settings': {
        'mode': 'nde', 'structure': 'shear_building', 'controller': 'nsbc', 'amplitude': 0.8}}))
    (run / 'analysis' / 'analysis.json').write_text(json.dumps({'S_t': 99.0, 'S_f': 99.5, 'tracking': {
        'delay_estimate_ms': 0.0, 'normalized_rms_error_pct': 1.0}}))
    (run / 'analysis' / 'storeys.png').write_bytes(png)
    html_path, _md = write_report([run], tmp_path / 'rep')
    text = html_path.read_text()
    assert '<h2>storeys</h2>' in text and text.count('data:image/png;base64,') == 1
    assert '<h2>timing</h2>' not in text, 'no section for a figure no run has'


@pytest.mark.unit
def test_the_report_draws_every_figure_of_a_run_and_gives_j1_as_the_scorecard_does(tmp_path):
    """A run analysed without figures showed none, diagnostics.png was never shown, and the delay was in whole
    milliseconds where the benchmark's J1 is finer."""
    from test_analysis import write_bag

    from metrics.analysis import analyze_bag
    from shake_table_studies.report import write_report
    run = tmp_path / 'run'
    write_bag(run / 'bag', 1500, 3000, finished=False, ramp=200)
    (run / 'summary.json').write_text(json.dumps({'status': 'aborted', 'steps': 1500, 'settings': {
        'mode': 'nde', 'structure': 'nonlinear', 'controller': 'nsbc', 'amplitude': 0.5}}))
    analysis = analyze_bag(run / 'bag', run / 'analysis', figures=False)
    html_path, md_path = write_report([run], tmp_path / 'rep')
    text = html_path.read_text()
    for section in ('acceleration', 'diagnostics', 'ramp'):
        assert f'<h2>{section}</h2>' in text, section
    assert f"| {analysis['J1_delay_ms']:.2f} |" in md_path.read_text() and '| J1 delay [ms] |' in md_path.read_text()


@pytest.mark.unit
def test_the_progress_line_and_the_table_count_aborted_cases_apart(tmp_path):
    """A campaign whose 80 % cell aborted through an interlock said '3/3 done, 0 failed' and gave the cell's 8.7 s
    of 40 as a score like the others."""
    import io

    from shake_table_studies.campaign import CampaignProgress, progress_printer, write_tables
    rows = [{'id': f'c{i}', 'amplitude': a, 'label': 'nonlinear', 'controller': 'nsbc', 'mode': 'nde',
             'runner': 'simulate', 'status': status, 'S_f': sf, 'S_t': st, 'steps': steps, 'error': 'x'}
            for i, (a, status, sf, st, steps) in enumerate([(0.5, 'finished', 99.8, 98.9, 40000),
                                                             (0.8, 'aborted', 99.8, 98.9, 8717),
                                                             (1.0, 'failed', None, None, 0)])]
    stream = io.StringIO()
    show, progress = progress_printer(stream), CampaignProgress(total=3, kept=0, todo=3)
    for row in rows:
        progress.record(row)
        show(progress)
    assert '3/3 done, 1 aborted, 1 failed' in stream.getvalue()
    write_tables(rows, tmp_path, None)
    md = (tmp_path / 'table.md').read_text()
    assert '99.80 / 98.90 (aborted at step 8717: scored up to it)' in md
    csv_rows = (tmp_path / 'table.csv').read_text().splitlines()
    assert csv_rows[0].endswith(',status,steps') and csv_rows[2].endswith(',aborted,8717')
