"""The physical table model (table_plant.physical): each effect against its analytic or scipy reference, the model
with every effect off against the inner-loop level, invariants, and the model file's reading and errors."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from conftest import ROOT
from table_plant.errors import StrokeLimitError, TableModelError
from table_plant.models import TableParameters, TablePlant
from table_plant.noise import SensorNoise
from table_plant.physical import (Accelerometer, ControllerPath, DisturbancePath, PhysicalTable, TableModel,
                                  read_table_model, write_table_model)

pytestmark = pytest.mark.unit

EXAMPLE = ROOT / 'examples' / 'tables' / 'paper_electrodynamic.yaml'
DT = 1e-3


def _sweep(n: int = 4000, amplitude: float = 0.01, seed: int = 3) -> np.ndarray:
    """Band-limited random commands (0-30 Hz) [m]."""
    rng = np.random.default_rng(seed)
    sos = signal.butter(4, 30.0, fs=1000.0, output='sos')
    u = signal.sosfilt(sos, rng.standard_normal(n))
    return amplitude * u / np.max(np.abs(u))


def _run(plant, commands) -> dict[str, np.ndarray]:
    out = {k: [] for k in ('displacement', 'acceleration', 'true_displacement', 'true_acceleration', 'velocity')}
    for u in commands:
        y = plant.step(float(u))
        for k in out:
            out[k].append(getattr(y, k))
    return {k: np.array(v) for k, v in out.items()}


def test_every_effect_off_is_the_inner_loop_level():
    """Switched off, the physical table is the inner-loop level of table_plant.models: the ideal force source held
    over each sub-step against the loop integrated exactly, an error of first order in the sub-step (a quarter
    with four times the sub-steps), under 1 % of the peak displacement with the default 10."""
    u = _sweep()
    reference = _run(TablePlant(TableParameters(fidelity='inner-loop'), DT, noise=SensorNoise()), u)
    peak = np.max(np.abs(reference['true_displacement']))
    errors = []
    for substeps in (10, 40):
        model = replace(TableModel().only(), substeps=substeps)
        ours = _run(PhysicalTable(model, DT), u)
        np.testing.assert_array_equal(ours['displacement'], ours['true_displacement'])   # no sensor: exact
        errors.append(np.max(np.abs(ours['true_displacement'] - reference['true_displacement'])) / peak)
    assert errors[0] < 0.01, errors
    assert 3.5 < errors[0] / errors[1] < 4.5, errors


def test_a_fast_current_amplifier_is_the_ideal_force_source():
    """Current mode with a stiff current loop and no limits in reach: within 1 % of the ideal actuator."""
    u = _sweep()
    ideal = _run(PhysicalTable(TableModel().only(), DT), u)
    fast = TableModel().only('actuator')
    # K h / L = 200 * 2e-5 / 5e-3 = 0.8: a current loop of ~6 kHz, its gain error (K + R) / K compensated
    fast = replace(fast, substeps=50, actuator=replace(fast.actuator, current_loop_gain=200.0, resistance=0.1,
                                                        amplifier_gain=14888.66 / 60.0 * 200.1 / 200.0))
    ours = _run(PhysicalTable(fast, DT), u)
    peak = np.max(np.abs(ideal['true_displacement']))
    assert np.max(np.abs(ours['true_displacement'] - ideal['true_displacement'])) / peak < 0.01


def test_the_current_limit_caps_the_actuator_force():
    model = TableModel().only('actuator')
    model = replace(model, actuator=replace(model.actuator, current_limit=5.0))
    plant = PhysicalTable(model, DT)
    currents = []
    for u in _sweep(amplitude=0.05):
        plant.step(float(u))
        currents.append(plant.last_current)
    assert np.max(np.abs(currents)) <= 5.0 * 1.02       # the loop's overshoot of a sub-step at most
    assert plant.saturated_steps > 100


def test_friction_only_takes_energy_out():
    """The friction force never does positive work on the table (dissipation >= 0, step by step)."""
    model = TableModel().only('friction')
    model = replace(model, friction=replace(model.friction, coulomb=40.0, static=60.0, viscous=50.0))
    plant = PhysicalTable(model, DT)
    for u in _sweep(amplitude=0.02):
        v0 = plant.z[plant._idx['v']]
        assert plant._friction(v0) * v0 <= 0.0
        plant.step(float(u))


def test_friction_makes_small_motions_lag():
    """Coulomb friction hurts a 0.5 mm motion relatively more than a 20 mm one (the amplitude dependence)."""
    def error(amplitude: float, friction: bool) -> float:
        model = TableModel().only('friction') if friction else TableModel().only()
        model = replace(model, friction=replace(model.friction, coulomb=30.0, static=40.0))
        u = _sweep(amplitude=amplitude)
        linear = _run(PhysicalTable(TableModel().only(), DT), u)['true_displacement']
        ours = _run(PhysicalTable(model, DT), u)['true_displacement']
        return float(np.sqrt(np.mean((ours - linear) ** 2)) / np.sqrt(np.mean(linear ** 2)))
    assert error(0.0005, True) > 3 * error(0.02, True) > 0.0


def test_the_accelerometer_is_a_second_order_low_pass():
    """The measured acceleration is the true one through the band of Accelerometer (scipy's zero-order-hold
    discretisation of the same filter as the reference)."""
    acc = Accelerometer(bandwidth_hz=60.0, damping=0.6, noise_rms=0.0)
    model = replace(TableModel().only('accelerometer'), accelerometer=acc)
    out = _run(PhysicalTable(model, DT), _sweep())
    wn = 2 * np.pi * acc.bandwidth_hz
    a, b, c, d = signal.tf2ss([wn * wn], [1.0, 2 * acc.damping * wn, wn * wn])
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), DT, method='zoh')
    expected = signal.dlsim((ad, bd, cd, dd, DT), out['true_acceleration'])[1][:, 0]
    # dlsim's output at k uses the state before input k; ours after it: one step apart
    np.testing.assert_allclose(out['acceleration'][:-1], expected[1:], rtol=0, atol=1e-9)


def test_the_accelerometer_sensitivity_scales_and_the_hum_is_a_sine_of_its_rms_and_frequency():
    base = Accelerometer(bandwidth_hz=60.0, damping=0.6, noise_rms=0.0)
    commands = _sweep()
    plain = _run(PhysicalTable(replace(TableModel().only('accelerometer'), accelerometer=base), DT), commands)
    scaled = _run(PhysicalTable(replace(TableModel().only('accelerometer'),
                                        accelerometer=replace(base, sensitivity=1.05)), DT), commands)
    np.testing.assert_allclose(scaled['acceleration'], 1.05 * plain['acceleration'], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(scaled['true_acceleration'], plain['true_acceleration'])
    hum = _run(PhysicalTable(replace(TableModel().only('accelerometer'),
                                     accelerometer=replace(base, hum_rms=0.03, hum_hz=50.0)), DT), np.zeros(10000))
    a = hum['acceleration']
    assert np.sqrt(np.mean(a ** 2)) == pytest.approx(0.03, rel=1e-3)
    f, p = signal.periodogram(a, fs=1000.0)
    assert f[np.argmax(p)] == pytest.approx(50.0, abs=0.1)
    assert TableModel(accelerometer=replace(base, hum_rms=0.03)).silent().accelerometer.hum_rms == 0.0


def test_sensor_noise_has_its_rms_and_is_seeded():
    model = TableModel().only('accelerometer', 'displacement_sensor')
    model = replace(model, accelerometer=replace(model.accelerometer, noise_rms=0.05, bandwidth_hz=5000.0),
                    displacement_sensor=replace(model.displacement_sensor, resolution=0.0, noise_rms=1e-5))
    zeros = np.zeros(8000)       # the std of 8000 samples is within 1 % of the rms (1/sqrt(2 n))
    a = _run(PhysicalTable(model, DT), zeros)
    b = _run(PhysicalTable(model, DT), zeros)
    np.testing.assert_array_equal(a['acceleration'], b['acceleration'])
    assert np.std(a['acceleration']) == pytest.approx(0.05, rel=0.03)
    assert np.std(a['displacement']) == pytest.approx(1e-5, rel=0.03)
    c = _run(PhysicalTable(replace(model, seed=7), DT), zeros[:1000])
    assert not np.array_equal(a['acceleration'][:1000], c['acceleration'])


def test_the_displacement_transducer_holds_each_measurement_for_its_cycle_and_quantises():
    model = TableModel().only('displacement_sensor')
    model = replace(model, displacement_sensor=replace(model.displacement_sensor, cycle=3e-3, resolution=1e-5,
                                                       noise_rms=0.0))
    out = _run(PhysicalTable(model, DT), _sweep(n=3999, amplitude=0.01))
    d = out['displacement']
    assert np.all(d[0::3] == d[1::3]) and np.all(d[0::3] == d[2::3])
    np.testing.assert_allclose(d[0::3], np.round(out['true_displacement'][0::3] / 1e-5) * 1e-5, atol=1e-15)


def test_the_converter_delays_by_its_latency():
    base = TableModel().only()
    model = TableModel().only('converter')
    model = replace(model, converter=replace(model.converter, latency_steps=3, acceleration_resolution=0.0,
                                             displacement_resolution=0.0))
    u = _sweep()
    plain = _run(PhysicalTable(base, DT), u)
    late = _run(PhysicalTable(model, DT), u)
    np.testing.assert_array_equal(late['displacement'][3:], plain['displacement'][:-3])
    np.testing.assert_array_equal(late['acceleration'][3:], plain['acceleration'][:-3])
    assert np.all(late['displacement'][:3] == 0.0)


def test_the_table_mode_rings_at_its_frequency():
    """An abrupt command excites the mode: the measured acceleration minus the rigid body's peaks at the
    mode's frequency."""
    model = TableModel().only('vibration')
    model = replace(model, vibration=replace(model.vibration, frequency_hz=120.0, damping=0.01, participation=0.3))
    u = np.zeros(2048)
    u[10:] = 0.002
    out = _run(PhysicalTable(model, DT), u)
    ring = out['acceleration'] - out['true_acceleration']
    f = np.fft.rfftfreq(ring.size, DT)
    spectrum = np.abs(np.fft.rfft(ring))
    assert abs(f[np.argmax(spectrum)] - 120.0) < 2.0


def test_the_stroke_is_enforced():
    plant = PhysicalTable(TableModel().only(), DT, stroke=0.001)
    with pytest.raises(StrokeLimitError, match='exceeds the stroke'):
        for _ in range(2000):
            plant.step(0.01)


def test_the_example_file_reads_and_round_trips(tmp_path):
    model = read_table_model(EXAMPLE)
    paths = ('controller_path', 'disturbance_path')     # the paper's table: the controller reads the sensors
    assert model.enabled_effects() == tuple(e for e in TableModel.EFFECTS if e not in paths)
    copy = tmp_path / 'copy.yaml'
    write_table_model(model, copy)
    assert read_table_model(copy) == model


@pytest.mark.parametrize('text,message', [
    ('format: other/1\n', 'a table model file is a mapping with format: shake-table-table-model/1'),
    ('format: shake-table-table-model/1\nmass: -1\n', 'mass = -1 kg is outside [1, 1e+06] kg'),
    ('format: shake-table-table-model/1\nactuator: {force_constnt: 3}\n', 'actuator: unknown field(s) force_constnt'),
    ('format: shake-table-table-model/1\nactuator: {mode: hydraulic}\n',
     'actuator.mode must be one of current, voltage'),
    ('format: shake-table-table-model/1\nfriction: {coulomb: 20, static: 10}\n', 'friction.static (10 N) must be >='),
    ('format: shake-table-table-model/1\nfriction: {enabled: 1}\n', 'friction.enabled must be true or false'),
    ('format: shake-table-table-model/1\nconverter: {latency_steps: 1.5}\n', 'converter.latency_steps must be a whole'),
    ('format: shake-table-table-model/1\ndisplacement_sensor: {cycle: 0.0015}\n', 'is not a whole number of'),
    ('format: shake-table-table-model/1\nactuator: {current_loop_gain: 500}\n', 'raise substeps'),
    ('format: shake-table-table-model/1\nmass: [1\n', 'not valid YAML'),
], ids=['format', 'range', 'unknown', 'choice', 'stribeck', 'bool', 'whole', 'cycle', 'current-loop', 'yaml'])
def test_a_bad_model_file_is_refused_naming_file_and_field(tmp_path, text, message):
    path = tmp_path / 'table.yaml'
    path.write_text(text)
    with pytest.raises(TableModelError, match=str(path)) as err:
        read_table_model(path)
    assert message in str(err.value)


def test_a_missing_model_file_is_named():
    with pytest.raises(TableModelError, match='no such table model file'):
        read_table_model(Path('/nonexistent/table.yaml'))


def test_simulate_takes_a_table_model_and_says_so(capsys):
    """The command line: --table-model runs the case on the physical table (the Python loop), its sensors instead
    of the added noise; --no-noise silences them."""
    import json

    from shake_table_bringup.cli import main
    assert main(['simulate', '--mode', 'nde', '--duration', '1', '--table-model', str(EXAMPLE), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    settings = doc['settings']
    assert settings['noise'] is None and settings['table_model']['name'] == read_table_model(EXAMPLE).name
    assert main(['simulate', '--mode', 'nde', '--duration', '1', '--table-model', str(EXAMPLE), '--no-noise',
                 '--json']) == 0
    silent = json.loads(capsys.readouterr().out)['settings']['table_model']
    assert silent['accelerometer']['noise_rms'] == 0.0 and silent['displacement_sensor']['noise_rms'] == 0.0


def test_a_bad_table_model_on_the_command_line_is_refused_before_anything_runs(tmp_path, capsys):
    from shake_table_bringup.cli import main
    bad = tmp_path / 'bad.yaml'
    bad.write_text('format: shake-table-table-model/1\nvibration: {frequency_hz: 5}\n')
    assert main(['simulate', '--table-model', str(bad)]) == 2
    err = capsys.readouterr().err
    assert f'--table-model {bad}: vibration.frequency_hz = 5 Hz is outside [20, 2000] Hz' in err
    out = tmp_path / 'sysid'
    assert main(['sysid', '--table-model', str(EXAMPLE), '--friction', '5', '--out', str(out)]) == 2
    assert "--friction is the equivalent table's" in capsys.readouterr().err
    assert not out.exists()


def test_a_case_on_a_physical_table_reads_back_from_its_case_file(tmp_path):
    """A campaign's case.json holds the table model whole: read back, it is the same case."""
    import json

    from shake_table_experiment.case import Case, case_to_json, read_case
    case = replace(Case(mode='nde', amplitude=0.5), table_model=read_table_model(EXAMPLE).only('friction'),
                   noise=None)
    path = tmp_path / 'case.json'
    path.write_text(json.dumps(case_to_json(case)))
    assert read_case(path) == case


def test_a_physical_table_carries_a_structure_as_the_inner_loop_level_does():
    """The mounted mode on a physical table: the structure carried by partitioning, its drift within 1 % of its
    peak of the inner-loop level's carrying the same structure the same way (every effect off)."""
    from numerical_structure.sdof import SDOFStructure, StructureParameters
    u = _sweep(amplitude=0.02)
    params = StructureParameters()

    def drifts(plant) -> np.ndarray:
        return np.array([plant.step(float(v)).drift for v in u])
    ours = drifts(PhysicalTable(replace(TableModel().only(), substeps=40), DT,
                                structure=SDOFStructure(params, DT)))
    reference = drifts(TablePlant(TableParameters(fidelity='inner-loop'), DT, structure=SDOFStructure(params, DT),
                                  noise=SensorNoise()))
    assert np.max(np.abs(reference)) > 1e-3            # the structure moves
    assert np.max(np.abs(ours - reference)) < 0.01 * np.max(np.abs(reference))


def _paths(controller: ControllerPath | None = None, disturbance: DisturbancePath | None = None) -> TableModel:
    model = TableModel().only('accelerometer', 'converter')
    return replace(model, controller_path=controller or ControllerPath(),
                   disturbance_path=disturbance or DisturbancePath())


def test_the_controllers_path_delays_and_filters_what_it_reads_and_leaves_the_sensors_alone():
    """Issue 39, item 4: latency in steps and a first-order low-pass (held over each step, scipy's lfilter of
    ``b = [1 - a]``, ``a = [1, -a]``, ``a = exp(-2 pi fc dt)``) between the sensors and the controller only."""
    u = _sweep()
    path = ControllerPath(enabled=True, acceleration_latency_steps=10, acceleration_lowpass_hz=12.0,
                          displacement_latency_steps=3)
    plain, through = PhysicalTable(_paths(), DT), PhysicalTable(_paths(path), DT)
    sensors, read = [], []
    for command in u:
        y0, y1 = plain.step(float(command)), through.step(float(command))
        assert (y1.acceleration, y1.displacement) == (y0.acceleration, y0.displacement)   # the scored sensors
        assert y0.controller_acceleration is None
        sensors.append((y0.acceleration, y0.displacement))
        read.append((y1.controller_acceleration, y1.controller_displacement))
    acc, disp = np.array(sensors).T
    acc_read, disp_read = np.array(read).T
    pole = np.exp(-2.0 * np.pi * 12.0 * DT)
    filtered = signal.lfilter([1.0 - pole], [1.0, -pole], acc)
    np.testing.assert_allclose(acc_read[10:], filtered[:-10], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(acc_read[:10], 0.0)
    np.testing.assert_array_equal(disp_read[3:], disp[:-3])


def test_a_controller_path_switched_on_with_nothing_in_it_reads_the_sensors():
    y = PhysicalTable(_paths(ControllerPath(enabled=True)), DT).step(0.001)
    assert y.controller_acceleration is None


def test_the_disturbance_path_delays_the_disturbance_and_not_the_command():
    u, d = _sweep(seed=4), _sweep(seed=5)
    late = PhysicalTable(_paths(disturbance=DisturbancePath(enabled=True, latency_steps=7)), DT)
    plain = PhysicalTable(_paths(), DT)
    delayed = np.concatenate([np.zeros(7), d[:-7]])
    for command, now, then in zip(u, d, delayed):
        assert late.step(float(command), float(now)) == plain.step(float(command), float(then))


def test_the_paths_read_from_a_model_file_and_are_refused_outside_their_ranges(tmp_path):
    path = tmp_path / 'table.yaml'
    path.write_text('format: shake-table-table-model/1\ncontroller_path:\n  enabled: true\n'
                    '  acceleration_latency_steps: 10\ndisturbance_path:\n  enabled: true\n  latency_steps: 2\n')
    model = read_table_model(path)
    assert model.controller_path.acceleration_latency_steps == 10 and model.disturbance_path.latency_steps == 2
    path.write_text('format: shake-table-table-model/1\ncontroller_path:\n  acceleration_lowpass_hz: -1\n')
    with pytest.raises(TableModelError, match=r'controller_path.acceleration_lowpass_hz = -1 Hz is outside'):
        read_table_model(path)


def test_nsbc_reads_through_the_controllers_path_and_ibc_which_reads_nothing_is_unchanged():
    """The probe of issue 39: a lag on the acceleration NSBC receives moves NSBC, not IBC (a feed-forward)."""
    from shake_table_experiment.case import Case
    from shake_table_experiment.simulation import simulate
    lag = ControllerPath(enabled=True, acceleration_latency_steps=10)
    scores = {}
    for controller in ('ibc', 'nsbc'):
        for name, path in (('sensors', ControllerPath()), ('lag', lag)):
            model = replace(TableModel(), controller_path=path)
            case = Case(mode='nde', amplitude=0.5, window=(0.0, 4.0), controller=controller, table_model=model,
                        noise=None)
            scores[controller, name] = simulate(case).summary()['S_t']
    assert scores['ibc', 'lag'] == scores['ibc', 'sensors']
    assert abs(scores['nsbc', 'lag'] - scores['nsbc', 'sensors']) > 0.01, scores


def test_the_graph_refuses_a_controller_path(tmp_path):
    """On the graph the controller reads the TableState the scorer scores: refused before anything is written."""
    from shake_table_experiment.case import Case
    from shake_table_experiment.errors import CaseError
    from shake_table_launch.launch import run_graph
    model = replace(TableModel(), controller_path=ControllerPath(enabled=True, acceleration_latency_steps=2))
    with pytest.raises(CaseError, match='controller_path is offline only'):
        run_graph(Case(mode='nde', table_model=model, noise=None), tmp_path / 'run', clock='lockstep')
    assert not (tmp_path / 'run').exists()
