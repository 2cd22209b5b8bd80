"""Structures beyond the paper's SDOF: shear buildings, hysteresis laws, model files, OpenSeesPy models, the
controller's first-mode model (docs/structures.md)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from scipy import signal

from conftest import ROOT
from nsbc_controller.linear_model import PhysicalModel, first_mode_model
from numerical_structure.errors import StructureModelError, StructureParameterError
from numerical_structure.model_file import read_structure_model
from numerical_structure.sdof import SDOFStructure, StructureParameters
from numerical_structure.shear_building import ShearBuilding, ShearBuildingParameters, Storey
from numerical_structure.springs import BoucWenSpring, TrilinearParameters, bilinear_spring, trilinear_spring


DT = 0.001
EXAMPLES = ROOT / 'examples' / 'structures'


def base_motion(n: int, amp: float, f: float = 1.7) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(1, n + 1) * DT
    y0 = amp * np.minimum(1.0, t / 2.0) ** 2 * np.sin(2 * np.pi * f * t)
    return y0, np.gradient(y0, DT)


def shear3() -> ShearBuildingParameters:
    return read_structure_model(EXAMPLES / 'shear3.yaml').building


# -- the shear building ---------------------------------------------------------------------------------------
@pytest.mark.unit
@pytest.mark.parametrize('nonlinear', [False, True], ids=['linear', 'trilinear'])
def test_one_storey_building_is_the_paper_sdof(nonlinear):
    p = StructureParameters(nonlinear=nonlinear)
    t = p.trilinear
    one = ShearBuildingParameters((Storey(p.m1, p.k1, 'trilinear' if nonlinear else 'linear', p.c1,
                                          delta11=t.delta11, delta12=t.delta12, r11=t.r11, r12=t.r12),))
    sdof, building = SDOFStructure(p, DT), ShearBuilding(one, DT)
    y0, v0 = base_motion(8000, 0.15, 1.5)
    a = np.array([(r.force, r.drift) for r in (sdof.step(d, v) for d, v in zip(y0, v0))])
    b = np.array([(r.force, r.drift) for r in (building.step(d, v) for d, v in zip(y0, v0))])
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.max(np.abs(a)))
    assert building.yielded_steps == sdof.yielded_steps


@pytest.mark.unit
def test_linear_building_matches_scipy_state_space():
    """Elastic 3 storeys against scipy.signal.lsim of r'' = -M^-1 (C r' + K r) - 1 y0'' (relative coordinates)."""
    params = replace(shear3(), storeys=tuple(replace(s, law='linear') for s in shear3().storeys))
    m, c, k = params.matrices()
    n = params.n
    minv = np.linalg.inv(m)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ c]])
    b = np.concatenate([np.zeros(n), -np.ones(n)]).reshape(-1, 1)
    t = np.arange(0, 6001) * DT
    y0 = 0.02 * np.sin(2 * np.pi * 2.0 * t) * np.minimum(1.0, t)
    acc = np.gradient(np.gradient(y0, DT), DT)
    out_c = np.hstack([np.eye(n) - np.eye(n, k=-1), np.zeros((n, n))])     # the drifts T^T r
    _, drifts_ref, _ = signal.lsim((a, b, out_c, np.zeros((n, 1))), acc, t)
    building = ShearBuilding(params, DT)
    v0 = np.gradient(y0, DT)
    drifts = np.array([building.step(d, v).drifts for d, v in zip(y0[1:], v0[1:])])
    scale = np.max(np.abs(drifts_ref))
    np.testing.assert_allclose(drifts, drifts_ref[1:], atol=5e-3 * scale)


@pytest.mark.unit
def test_building_shears_and_accelerations_are_consistent():
    """V_1 is the force on the table, V_i = -sum_{j>=i} m_j a_j, and the modes of shear3 are those documented."""
    params = shear3()
    building = ShearBuilding(params, DT)
    y0, v0 = base_motion(5000, 0.08, 2.0)
    for d, v in zip(y0, v0):
        r = building.step(d, v)
    masses = np.array([s.mass for s in params.storeys])
    expected = -np.cumsum((masses * np.array(r.floor_accelerations))[::-1])[::-1]
    np.testing.assert_allclose(r.storey_shears, expected, rtol=1e-9)
    assert r.force == r.storey_shears[0]
    f, _ = params.modes()
    np.testing.assert_allclose(f, [2.4537, 6.2643, 9.0119], atol=1e-3)
    assert params.modal_damping_ratios()[0] == pytest.approx(0.0208, abs=5e-4)


@pytest.mark.unit
def test_rayleigh_damping_gives_its_two_modal_ratios():
    params = replace(shear3(), damping='rayleigh', rayleigh_modes=(1, 3), rayleigh_ratios=(0.02, 0.05))
    ratios = params.modal_damping_ratios()
    assert ratios[0] == pytest.approx(0.02, rel=1e-9)
    assert ratios[2] == pytest.approx(0.05, rel=1e-9)


# -- the hysteresis laws --------------------------------------------------------------------------------------
LAWS = {
    'bilinear': lambda: bilinear_spring(1e5, 0.1, 0.01),
    'trilinear': lambda: trilinear_spring(TrilinearParameters(k1=1e5, delta11=0.01, delta12=0.015)),
    'bouc_wen': lambda: BoucWenSpring(1e5, 0.1, 0.01, n=2.0),
    'bouc_wen_soft': lambda: BoucWenSpring(1e5, 0.0, 0.01, n=1.0, beta=0.9, gamma=0.1),
}


@pytest.mark.unit
@pytest.mark.parametrize('law', LAWS, ids=list(LAWS))
def test_hysteresis_dissipates_energy_in_every_cycle(law):
    """W = closed integral of f d delta >= 0 over each cycle, and > 0 once the law yields."""
    spring = LAWS[law]()
    cycles = []
    for amp in (0.005, 0.02, 0.04, 0.03):
        path = amp * np.sin(np.linspace(0.0, 2 * np.pi, 2001))
        forces = np.array([spring.update(d) for d in path])
        cycles.append(np.trapezoid(forces, path))
    assert all(w >= -1e-9 for w in cycles), cycles
    assert cycles[2] > 0.01 * 1e5 * 0.04 ** 2


@pytest.mark.unit
def test_bouc_wen_saturates_at_its_yield_force():
    spring = BoucWenSpring(1e5, 0.0, 0.01, n=4.0)
    for d in np.linspace(0.0, 0.1, 2001):
        f = spring.update(d)
    assert f == pytest.approx(1e5 * 0.01, rel=1e-3)
    assert spring.hysteretic_displacement == pytest.approx(0.01, rel=1e-3)


@pytest.mark.unit
@pytest.mark.parametrize('kwargs,match', [
    ({'alpha': 1.2}, 'alpha'), ({'yield_drift': 0.0}, 'yield drift'), ({'beta': 0.2, 'gamma': 0.8}, 'beta'),
], ids=['alpha', 'yield', 'dissipation'])
def test_bouc_wen_refuses_non_physical_parameters(kwargs, match):
    args = {'k1': 1e5, 'alpha': 0.1, 'yield_drift': 0.01} | kwargs
    with pytest.raises(StructureParameterError, match=match):
        BoucWenSpring(**args)


# -- model files ----------------------------------------------------------------------------------------------
@pytest.mark.unit
def test_paper_yaml_files_are_the_paper_sdof():
    lin = read_structure_model(EXAMPLES / 'paper_linear.yaml')
    non = read_structure_model(EXAMPLES / 'paper_nonlinear.yaml')
    assert lin.kind == non.kind == 'sdof'
    assert lin.sdof == StructureParameters(nonlinear=False)
    assert non.sdof == StructureParameters(nonlinear=True)


@pytest.mark.unit
@pytest.mark.parametrize('text,match', [
    ('kind: tower\n', 'kind must be sdof or shear_building'),
    ('kind: sdof\nm1: -3\n', 'm1 must be > 0'),
    ('kind: sdof\nmass: 3\n', r'unknown field\(s\) mass'),
    ('kind: shear_building\nstoreys: []\n', 'storeys must be a non-empty list'),
    ('kind: shear_building\nstoreys:\n  - {stiffness: 1.0e5}\n', r'storeys\[1\] has no mass'),
    ('kind: shear_building\nstoreys:\n  - {mass: 10, stiffness: 1.0e5, law: elastic}\n', 'law must be one of'),
    ('kind: shear_building\nstoreys:\n  - {mass: 10, stiffness: 1.0e5, law: bilinear}\n', 'needs yield_drift'),
    ('kind: shear_building\nstoreys:\n  - {mass: 10, stiffness: -1.0}\n', r'storey 1: stiffness must be > 0'),
    ('kind: shear_building\nstoreys:\n  - {mass: 10, stiffness: 1.0e5, damping: x}\n',
     'damping must be a finite number'),
    ('kind: shear_building\ndamping: rayleigh\nrayleigh: {modes: [1, 1]}\nstoreys:\n'
     '  - {mass: 10, stiffness: 1.0e5}\n  - {mass: 10, stiffness: 1.0e5}\n', 'two Rayleigh modes must differ'),
    ('[1, 2', 'not valid YAML'),
], ids=['kind', 'negative-mass', 'unknown-field', 'no-storeys', 'storey-without-mass', 'unknown-law',
        'bilinear-without-yield', 'negative-stiffness', 'non-number', 'rayleigh-modes', 'yaml-syntax'])
def test_bad_model_files_name_the_file_and_the_field(tmp_path, text, match):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(StructureModelError, match=match) as info:
        read_structure_model(path)
    assert str(path) in str(info.value)


@pytest.mark.unit
def test_a_model_file_must_exist_and_have_a_known_suffix(tmp_path):
    with pytest.raises(StructureModelError, match='no such structure model file'):
        read_structure_model(tmp_path / 'missing.yaml')
    (tmp_path / 'model.json').write_text('{}')
    with pytest.raises(StructureModelError, match=r'\.yaml file .* or a \.py OpenSeesPy file'):
        read_structure_model(tmp_path / 'model.json')


# -- the controller's model -----------------------------------------------------------------------------------
@pytest.mark.unit
def test_first_mode_model_of_one_storey_is_the_storey():
    p = PhysicalModel()
    one = ShearBuildingParameters((Storey(p.m1, p.k1, damping=p.c1),))
    got = first_mode_model(p.m0, p.c0, p.k0, *one.linearization())
    for name in ('m0', 'c0', 'k0', 'm1', 'c1', 'k1'):
        assert getattr(got, name) == pytest.approx(getattr(p, name), rel=1e-12), name


@pytest.mark.unit
def test_first_mode_model_keeps_the_mass_and_the_first_mode():
    params = shear3()
    got = first_mode_model(200.0, 19800.0, 313380.0, *params.linearization())
    assert got.m0 + got.m1 == pytest.approx(200.0 + params.mass, rel=1e-12)
    f, _ = params.modes()
    assert np.sqrt(got.k1 / got.m1) / (2 * np.pi) == pytest.approx(f[0], rel=1e-12)
    assert got.m1 / params.mass == pytest.approx(0.886, abs=0.001)     # the first mode's effective mass share


# -- OpenSeesPy -----------------------------------------------------------------------------------------------
def _opensees(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter: OpenSees keeps one model per process, so each test gets its own."""
    env = {k: v for k, v in os.environ.items() if k != 'LD_LIBRARY_PATH'}
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, env=env, timeout=120,
                          cwd=ROOT)


@pytest.mark.graph
def test_openseespy_imports_without_ld_library_path():
    proc = _opensees('from numerical_structure.opensees_model import import_opensees\n'
                     'ops = import_opensees(); print(ops.version())')
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().startswith('3.')


@pytest.mark.graph
def test_opensees_paper_sdof_matches_the_built_in_sdof():
    """The paper's linear SDOF in OpenSeesPy (Newmark) and the built-in (exact hold): base shear within 0.1 %."""
    code = f'''
import numpy as np
from numerical_structure.opensees_model import OpenSeesStructure
from numerical_structure.sdof import SDOFStructure, StructureParameters
dt = {DT}
t = np.arange(1, 20001) * dt
y0 = 0.05 * np.minimum(1, t / 2) ** 2 * np.sin(2 * np.pi * 1.7 * t)
y0 += 1e-5 * np.random.default_rng(0).standard_normal(t.size)        # a measured displacement has noise
v0 = np.gradient(y0, dt)
ref = SDOFStructure(StructureParameters(), dt)
os_ = OpenSeesStructure('{EXAMPLES / 'paper_linear_opensees.py'}', dt)
a = np.array([ref.step(d, v).force for d, v in zip(y0, v0)])
b = np.array([os_.step(d, v).force for d, v in zip(y0, v0)])
print(np.sqrt(np.mean((a - b) ** 2) / np.mean(a ** 2)))
'''
    proc = _opensees(code)
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout.split()[-1]) < 1e-3


@pytest.mark.graph
def test_opensees_shear3_linearization_is_the_yaml_one():
    code = f'''
import numpy as np
from numerical_structure.model_file import read_structure_model
a = read_structure_model('{EXAMPLES / 'shear3.yaml'}').linearization()
b = read_structure_model('{EXAMPLES / 'shear3_opensees.py'}').linearization()
print(max(float(np.max(np.abs(x - y)) / np.max(np.abs(x))) for x, y in zip(a, b)))
'''
    proc = _opensees(code)
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout.split()[-1]) < 1e-12


BAD_OPENSEES = {
    'raises': ("def build_model(ops):\n    raise ValueError('no such section')\n", 'build_model\\(ops\\) raised: '
               'ValueError: no such section'),
    'no-function': ('X = 1\n', 'defines no function build_model'),
    'no-base-nodes': ("def build_model(ops):\n    ops.model('basic', '-ndm', 1, '-ndf', 1)\n    ops.node(1, 0.0)\n"
                      "    return {'dof': 1}\n", 'returned no base_nodes'),
    'unknown-node': ("def build_model(ops):\n    ops.model('basic', '-ndm', 1, '-ndf', 1)\n    ops.node(1, 0.0)\n"
                     "    return {'base_nodes': [7], 'dof': 1}\n", r'base_nodes \[7\] are not nodes'),
    'no-mass': ("def build_model(ops):\n    ops.model('basic', '-ndm', 1, '-ndf', 1)\n    ops.node(1, 0.0)\n"
                "    ops.node(2, 0.0)\n    ops.fix(1, 1)\n    ops.uniaxialMaterial('Elastic', 1, 1e4)\n"
                "    ops.element('zeroLength', 1, 1, 2, '-mat', 1, '-dir', 1)\n"
                "    return {'base_nodes': [1], 'dof': 1}\n", 'has no mass'),
}


@pytest.mark.graph
@pytest.mark.parametrize('name', BAD_OPENSEES, ids=list(BAD_OPENSEES))
def test_bad_opensees_files_are_clear_errors(tmp_path, name):
    text, match = BAD_OPENSEES[name]
    path = tmp_path / f'{name}.py'
    path.write_text(text)
    code = f'''
from numerical_structure.errors import StructureModelError
from numerical_structure.opensees_model import OpenSeesStructure
try:
    OpenSeesStructure('{path}', 0.001)
except StructureModelError as err:
    print('ERROR', err)
'''
    proc = _opensees(code)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert 'ERROR' in out and str(path) in out, out
    assert re.search(match, out), out


#: The paper's SDOF whose analysis fails from step 1500 on, as a model that stops converging does: analyze()
#: returns a negative flag (a real divergence depends on the material and the motion; the handling does not).
FAILING = open(EXAMPLES / 'paper_linear_opensees.py').read() + '''

_build = build_model


def build_model(ops):
    info = _build(ops)
    real, calls = ops.analyze, [0]

    def analyze(n, dt):
        calls[0] += 1
        return -3 if calls[0] > 1500 else real(n, dt)
    ops.analyze = analyze
    return info
'''


@pytest.mark.graph
def test_an_opensees_model_that_fails_mid_run_aborts_the_offline_run_with_the_ramp(tmp_path):
    path = tmp_path / 'failing.py'
    path.write_text(FAILING)
    code = f'''
import json
from shake_table_experiment.case import Case
from shake_table_experiment.simulation import simulate
r = simulate(Case(mode='nde', window=(0.0, 3.0), amplitude=0.5, structure_file='{path}',
                  model=Case().controller_model))
print(json.dumps({{'status': r.status, 'reason': r.reason, 'exit': r.exit_code, 'steps': r.steps,
                  'ramp': int(r.ramp_displacement.size)}}))
'''
    proc = _opensees(code)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out['status'] == 'aborted' and out['exit'] == 5, out
    assert str(path) in out['reason'] and 'did not converge at step 1500' in out['reason'], out
    assert out['ramp'] > 0 and out['steps'] == 1501, out      # the table's states up to the fault's


# -- the command line -----------------------------------------------------------------------------------------
def _cli(capfd, *args: str) -> subprocess.CompletedProcess:
    """``shake-table ARGS`` in this process (the command as a script: test_cli.py), with its exit code and output."""
    from shake_table_bringup.cli import main
    capfd.readouterr()
    code = main(list(args))
    out = capfd.readouterr()
    return subprocess.CompletedProcess(['shake-table', *args], code, out.out, out.err)


@pytest.mark.unit
@pytest.mark.parametrize('mode', ['mounted', 'nde'])
def test_paper_nonlinear_yaml_reproduces_structure_nonlinear_exactly(mode, capfd):
    common = ('simulate', '--json', '--mode', mode, '--window', '0', '8', '--amplitude', '0.8')
    a = json.loads(_cli(capfd, *common, '--structure', 'nonlinear').stdout)
    b = json.loads(_cli(capfd, *common, '--structure-model', str(EXAMPLES / 'paper_nonlinear.yaml')).stdout)
    assert (a['S_t'], a['S_f'], a['peak_drift']) == (b['S_t'], b['S_f'], b['peak_drift'])


@pytest.mark.unit
def test_simulate_with_a_shear_building_reports_every_storey(capfd):
    proc = _cli(capfd, 'simulate', '--json', '--mode', 'nde', '--window', '0', '8', '--structure-model',
                str(EXAMPLES / 'shear3.yaml'))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out['status'] == 'finished' and len(out['peak_storey_drifts']) == 3
    assert out['settings']['structure_model']['storeys'] == 3


@pytest.mark.unit
@pytest.mark.parametrize('args,match', [
    (('--structure-model', 'nowhere.yaml'), 'nowhere.yaml: no such structure model file'),
    (('--structure-model', str(ROOT / 'README.md')), 'a structure model is a .yaml file'),
], ids=['missing-file', 'unknown-suffix'])
def test_structure_model_errors_exit_2_with_one_line(args, match, capfd):
    proc = _cli(capfd, 'simulate', *args)
    assert proc.returncode == 2, proc.stderr
    assert match in proc.stderr and 'Traceback' not in proc.stderr, proc.stderr


# -- the mounted mode: the table carries the structure ----------------------------------------------------------
@pytest.mark.unit
def test_mounted_one_storey_building_by_partitioning_is_the_exact_mounted_sdof(tmp_path):
    """The partitioned coupling (the table under the base shear of the step before) against the paper's SDOF in
    the plant's state space: scores within 0.005 points, drifts within 1 % (measured: 0.52 % at the peak, the lag of
    one step in the coupling force)."""
    from shake_table_experiment.case import Case, with_structure_model
    from shake_table_experiment.simulation import simulate
    p = StructureParameters()
    path = tmp_path / 'one.yaml'
    path.write_text(f'kind: shear_building\nstoreys:\n  - {{mass: {p.m1}, stiffness: {p.k1}, damping: {p.c1}}}\n')
    base = Case(window=(0.0, 10.0), amplitude=0.8, controller='ibc', structure='linear')
    exact = simulate(base)
    parted = simulate(with_structure_model(base, path))
    assert parted.status == 'finished' and parted.case.structure_file == str(path)
    assert abs(parted.scores.s_t - exact.scores.s_t) < 0.005
    assert abs(parted.scores.s_f - exact.scores.s_f) < 0.005
    np.testing.assert_allclose(parted.drift, exact.drift, atol=1e-2 * np.max(np.abs(exact.drift)))


@pytest.mark.graph
def test_mounted_opensees_paper_sdof_gives_the_table1_linear_ibc_scores(kobe_ns):
    """Table 1's linear IBC cases (Kobe 0-40 s, 50/80/100 %) with paper_linear_opensees.py carried by the table:
    within 0.05 points of --structure linear."""
    code = f'''
import json
from shake_table_experiment.case import Case, with_structure_model
from shake_table_experiment.simulation import simulate
out = []
for a in (0.5, 0.8, 1.0):
    base = Case(record='{kobe_ns}', amplitude=a, window=(0.0, 40.0), controller='ibc', structure='linear')
    r0 = simulate(base)
    r = simulate(with_structure_model(base, '{EXAMPLES / 'paper_linear_opensees.py'}'))
    out.append([r0.scores.s_t, r0.scores.s_f, r.scores.s_t, r.scores.s_f, r.status])
print(json.dumps(out))
'''
    proc = _opensees(code)
    assert proc.returncode == 0, proc.stderr
    for s_t0, s_f0, s_t, s_f, status in json.loads(proc.stdout.strip().splitlines()[-1]):
        assert status == 'finished'
        assert abs(s_t - s_t0) < 0.05 and abs(s_f - s_f0) < 0.05, (s_t0, s_t, s_f0, s_f)


@pytest.mark.graph
def test_a_carried_structure_that_fails_aborts_the_mounted_run_with_the_ramp(tmp_path):
    path = tmp_path / 'failing.py'
    path.write_text(FAILING)
    code = f'''
import json
from shake_table_experiment.case import Case
from shake_table_experiment.simulation import simulate
r = simulate(Case(mode='mounted', window=(0.0, 3.0), amplitude=0.5, structure_file='{path}',
                  model=Case().controller_model))
print(json.dumps({{'status': r.status, 'reason': r.reason, 'exit': r.exit_code, 'ramp': int(r.ramp_displacement.size)}}))
'''
    proc = _opensees(code)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out['status'] == 'aborted' and out['exit'] == 5, out
    assert 'the carried structure failed at step' in out['reason'] and str(path) in out['reason'], out
    assert out['ramp'] > 0, out
