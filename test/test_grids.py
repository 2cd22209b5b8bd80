"""A controller with a parameter grid in a campaign or a study file (issue 40, point 2): each combination is a
controller of its own in the table and the scorecard, labelled by its values (``tvc kp=2``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from shake_table_experiment.errors import CaseError
from shake_table_studies.campaign import ControllerVariant, controller_key, expand_controller, file_matrix

ROOT = Path(__file__).resolve().parents[1]
TVC = str(ROOT / 'examples' / 'controllers' / 'tvc.py')


@pytest.mark.unit
def test_a_grid_is_the_product_of_its_values_each_labelled_by_them() -> None:
    got = expand_controller({'name': TVC, 'params': {'kv_scale': 1.0}, 'grid': {'kp': [1, 2.5], 'ka': [0, 0.1]}},
                            'campaign.yaml: case 1')
    assert [v.key for v in got] == ['tvc kp=1 ka=0', 'tvc kp=1 ka=0.1', 'tvc kp=2.5 ka=0', 'tvc kp=2.5 ka=0.1']
    assert dict(got[3].params) == {'kv_scale': 1.0, 'kp': 2.5, 'ka': 0.1}
    assert len({v.slug for v in got}) == 4 and all('/' not in v.slug and ' ' not in v.slug for v in got)
    assert expand_controller('nsbc', 'x') == [ControllerVariant('nsbc')]
    assert expand_controller({'name': TVC, 'params': {'kp': 2}}, 'x') == [ControllerVariant(TVC, (('kp', 2),))]


@pytest.mark.unit
@pytest.mark.parametrize('entry,match', [
    ({'name': TVC, 'grid': {'kp': []}}, 'grid.kp must be a non-empty list'),
    ({'name': TVC, 'grid': {'kp': 2}}, 'grid.kp must be a non-empty list'),
    ({'name': TVC, 'params': {'kp': 1}, 'grid': {'kp': [1, 2]}}, 'both in params and in grid'),
    ({'name': 'nsbc', 'grid': {'kp': [1, 2]}}, 'is a built-in'),
    ({'file': TVC}, 'has name \\(required\\)'),
    (3, 'a controller is a name'),
], ids=['empty', 'not-a-list', 'fixed-and-grid', 'built-in', 'no-name', 'a-number'])
def test_a_bad_grid_is_refused_naming_the_file_and_the_field(entry, match: str) -> None:
    with pytest.raises(CaseError, match=f'campaign.yaml: case 2: .*{match}'):
        expand_controller(entry, 'campaign.yaml: case 2')


@pytest.mark.unit
def test_a_campaign_file_case_with_a_grid_is_a_case_per_combination(tmp_path: Path) -> None:
    spec = tmp_path / 'campaign.yaml'
    spec.write_text(f'''
window: [0, 4]
cases:
  - {{amplitude: 0.5, controller: nsbc, mode: nde}}
  - amplitude: 0.5
    mode: nde
    controller: {{name: {TVC}, grid: {{kp: [1, 2]}}}}
''')
    items = file_matrix(spec)
    assert [controller_key({'controller': i.case.controller, 'variant': i.variant}) for i in items] == [
        'nsbc', 'tvc kp=1', 'tvc kp=2']
    assert [dict(i.case.controller_params) for i in items] == [{}, {'kp': 1}, {'kp': 2}]
    assert len({i.case_id for i in items}) == 3


@pytest.mark.unit
def test_a_study_files_controllers_take_a_grid(tmp_path: Path) -> None:
    from shake_table_studies.studies import read_study, study_matrix
    spec = tmp_path / 'study.yaml'
    spec.write_text(f'''
study: robustness
samples: 2
mode: nde
controllers: [nsbc, {{name: {TVC}, grid: {{kp: [1, 3]}}}}]
''')
    items = study_matrix(read_study(spec))
    keys = [controller_key({'controller': i.case.controller, 'variant': i.variant}) for i in items]
    assert keys == ['nsbc', 'tvc kp=1', 'tvc kp=3'] * 2
    assert len({i.case_id for i in items}) == 6


@pytest.mark.unit
def test_the_scorecard_and_a_studys_summary_have_a_row_per_combination() -> None:
    from shake_table_studies.benchmark import scorecard, scorecard_markdown
    from shake_table_studies.studies import summarize
    rows = [{'id': f'robustness-s0000{i}-x', 'controller': c, 'variant': v, 'status': 'finished', 'S_t': s,
             'S_f': 99.0, 'amplitude': 0.8}
            for i, (c, v, s) in enumerate([('nsbc', '', 99.0), (TVC, 'kp=1', 97.0), (TVC, 'kp=3', 98.0)])]
    card = scorecard(rows)
    assert list(card) == ['nsbc', 'tvc kp=1', 'tvc kp=3']
    assert card['tvc kp=3']['robustness']['S_t mean'] == 98.0
    text = scorecard_markdown(card)
    assert '| tvc kp=1 |' in text and '| tvc kp=3 |' in text
    assert list(summarize(rows)) == ['nsbc', 'tvc kp=1', 'tvc kp=3']


@pytest.mark.graph
def test_a_campaign_with_a_grid_tabulates_each_combination(tmp_path: Path, kobe_ns) -> None:
    from shake_table_studies.campaign import run_campaign
    spec = tmp_path / 'campaign.yaml'
    spec.write_text(f'''
record: {kobe_ns}
window: [0, 4]
cases:
  - amplitude: 0.5
    mode: nde
    controller: {{name: {TVC}, grid: {{kp: [1, 3]}}}}
''')
    rows = run_campaign(file_matrix(spec), tmp_path / 'c', jobs=1)
    assert [r['variant'] for r in rows] == ['kp=1', 'kp=3'] and all(r['status'] == 'finished' for r in rows)
    assert rows[0]['S_t'] != rows[1]['S_t']
    table = (tmp_path / 'c' / 'table.md').read_text()
    assert '| tvc kp=1 |' in table and '| tvc kp=3 |' in table
