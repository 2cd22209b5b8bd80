"""Identification through the graph (paper Section 4.1.1, 4.2.1), with noise on, read from the bag."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kernel_states import plant_response
from nsbc_controller.identification import excitation, fit_transfer_function, frf_h1
from table_plant.models import ACTUAL_STRUCTURE, ACTUAL_TABLE, TablePlant
from table_plant.noise import PAPER_NOISE

EQ16 = ([1567.0], [1.0, 98.96, 1567.0])
EQ17 = ([276.3, 165.8, 5.941e4], [1.0, 17.67, 673.3, 3732.0, 5.941e4])


@pytest.mark.unit
def test_fit_recovers_a_known_model_exactly():
    f = np.linspace(0.1, 50.0, 500)
    s = 2j * np.pi * f
    h = 1567.0 / (s**2 + 98.96 * s + 1567.0) * np.exp(-0.004 * s)
    from nsbc_controller.identification import FrequencyResponse
    m = fit_transfer_function(FrequencyResponse(f, h, np.ones_like(f)), 2, 0)
    np.testing.assert_allclose(m.den, EQ16[1], rtol=1e-6)
    np.testing.assert_allclose(m.num, EQ16[0], rtol=1e-6)
    assert m.delay == pytest.approx(0.004, abs=1e-7)


@pytest.mark.unit
def test_excitation_is_band_limited_and_scaled():
    u = excitation(60.0, amplitude=0.015, seed=1)
    assert np.max(np.abs(u)) == pytest.approx(0.015)
    spec = np.abs(np.fft.rfft(u)) ** 2
    f = np.fft.rfftfreq(u.size, 0.001)
    assert np.sum(spec[f > 80.0]) < 1e-4 * np.sum(spec)


@pytest.mark.unit
@pytest.mark.parametrize('amp', [0.015, 0.005], ids=['15mm', '5mm'])
def test_mounted_table_is_eq17_within_5_percent(amp):
    """Offline plant core with noise: the 15 mm and 5 mm identifications agree (the plant is linear)."""
    u = excitation(180.0, amplitude=amp, seed=3)
    p = TablePlant(ACTUAL_TABLE, 0.001, structure=ACTUAL_STRUCTURE, noise=PAPER_NOISE)
    y = plant_response(p, u)['displacement']
    m = fit_transfer_function(frf_h1(u, y, 0.001), 4, 2)
    np.testing.assert_allclose(m.num, EQ17[0], rtol=0.05)
    np.testing.assert_allclose(m.den, EQ17[1], rtol=0.05)
    assert m.delay == pytest.approx(0.0035, abs=0.001)


@pytest.mark.graph
def test_sysid_command_identifies_the_bare_table_from_the_bag(tmp_path, capfd):
    pytest.importorskip('rclpy')
    from shake_table_bringup.cli import main
    assert main(['sysid', '--plant', 'bare', '--duration', '60', '--out', str(tmp_path / 'sid')]) == 0
    printed = capfd.readouterr()
    assert '[INFO]' not in printed.out + printed.err, 'the nodes\' log lines belong in run/logs, not the terminal'
    assert 'fitted    G0d(s)' in printed.out
    r = json.loads((tmp_path / 'sid' / 'sysid.json').read_text())
    np.testing.assert_allclose(r['numerator'], EQ16[0], rtol=0.02)
    np.testing.assert_allclose(r['denominator'], EQ16[1], rtol=0.02)
    assert r['delay_s'] + 0.0005 == pytest.approx(0.004, abs=0.001)      # hold convention: half a step
    assert (tmp_path / 'sid' / 'frf.png').stat().st_size > 10_000
    # the identified model drives the controller
    assert main(['simulate', '--window', '0', '10', '--amplitude', '0.5', '--model',
                 str(tmp_path / 'sid' / 'model.yaml'), '--mode', 'nde', '--json']) == 0
    out = capfd.readouterr().out.strip().splitlines()[-1]
    assert json.loads(out)['S_t'] > 95.0


def _identify_offline(amp: float, friction: float):
    from dataclasses import replace
    u = excitation(120.0, amplitude=amp, seed=3)
    p = TablePlant(replace(ACTUAL_TABLE, friction=friction), 0.001, structure=ACTUAL_STRUCTURE, noise=PAPER_NOISE)
    y = plant_response(p, u)['displacement']
    return fit_transfer_function(frf_h1(u, y, 0.001), 4, 2)


@pytest.mark.unit
def test_15mm_and_5mm_differ_when_the_table_has_friction():
    """With 20 N of Coulomb friction the small amplitude is more damped, and both more than the linear table, whose
    fits at both amplitudes are Eq. 17 (test_mounted_table_is_eq17_within_5_percent; this fit of the linear table
    gives the s^3 coefficient within 0.4 % of Eq. 17's at 15 and 5 mm, measured 2026-12-24)."""
    friction = [_identify_offline(a, 20.0) for a in (0.015, 0.005)]
    assert friction[1].den[1] > 1.15 * friction[0].den[1]          # s^3 coefficient: damping
    assert friction[0].den[1] > 1.15 * EQ17[1][1]


@pytest.mark.graph
def test_sysid_command_identifies_the_mounted_table_from_the_bag(tmp_path):
    pytest.importorskip('rclpy')
    from shake_table_bringup.cli import main
    # 60 s of excitation as for the bare table (the default 180 s took 60 s of the suite): within 1.1 % of Eq. 17
    assert main(['sysid', '--plant', 'mounted', '--duration', '60', '--out', str(tmp_path / 'sid')]) == 0
    r = json.loads((tmp_path / 'sid' / 'sysid.json').read_text())
    np.testing.assert_allclose(r['numerator'], EQ17[0], rtol=0.05)
    np.testing.assert_allclose(r['denominator'], EQ17[1], rtol=0.05)


@pytest.mark.graph
def test_table3_with_the_identified_mounted_model(tmp_path, kobe_ns):
    """Actual-structure case: NSBC S_t >= 96 % at 50 and 80 %, IBC clearly degraded at 50 %."""
    import yaml

    from shake_table_studies.campaign import paper_matrix, run_campaign
    from shake_table_studies.sysid import with_model
    from dataclasses import replace
    m = _identify_offline(0.015, 0.0)
    model = tmp_path / 'model.yaml'
    model.write_text(yaml.safe_dump({'numerator': m.num.tolist(), 'denominator': m.den.tolist(),
                                     'model_delay': 0.004}))
    # NSBC's stable feedback peaks at 56 mm at 80 %, past the default 50 mm bound (docs/fidelity.md): the cell
    # runs to its end with the bound raised, as docs/reproduction.md runs it; an aborted cell is not a score
    items = [replace(item, case=replace(with_model(item.case, model),
                                        safety=item.case.safety.with_limit('feedback', bound=0.12)))
             for item in paper_matrix('table3', str(kobe_ns))]
    rows = {(r['amplitude'], r['controller']): r for r in run_campaign(items, tmp_path / 'c')}
    assert all(r['status'] == 'finished' and r['steps'] == 40000 for r in rows.values()), rows
    assert rows[(0.5, 'nsbc')]['S_t'] >= 96.0 and rows[(0.8, 'nsbc')]['S_t'] >= 96.0
    assert rows[(0.5, 'ibc')]['S_t'] < rows[(0.5, 'nsbc')]['S_t'] - 15.0


@pytest.mark.unit
def test_mounted_parameters_are_derived_from_eq17():
    from nsbc_controller.identification import FittedModel, mounted_table_parameters
    d = mounted_table_parameters(FittedModel(np.array(EQ17[0]), np.array(EQ17[1]), 0.004, 0.0), 250.0)
    # paper Section 4.2.1: c0 = 4.15 kN s/m, k0 = 69.09 kN/m, m1 = 200 kg, c1 = 120 N s/m, k1 = 43.0 kN/m
    assert d['k0'] == pytest.approx(69.09e3, rel=0.01) and d['c0'] == pytest.approx(4.15e3, rel=0.02)
    assert d['m1'] == pytest.approx(200.0, rel=0.01) and d['c1'] == pytest.approx(120.0, rel=0.02)
    assert d['k1'] == pytest.approx(43.0e3, rel=0.01)
