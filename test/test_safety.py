"""Unit tests of the interlock core (table_plant.safety): limits, watchdog, growth detector, ramp."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from nsbc_controller.settings import ControllerSettings
from shake_table_experiment.case import Case
from shake_table_experiment.simulation import simulate
from table_plant.errors import TableParameterError
from table_plant.safety import (DEFAULT_LIMITS, GrowthDetector, NeutralRamp, SafetyMonitor, SafetySettings,
                                Watchdog, watchdog_reason)

pytestmark = pytest.mark.unit

DT = 0.001


def _monitor(**changes) -> SafetyMonitor:
    settings = SafetySettings()
    for name, (bound, action) in changes.items():
        settings = settings.with_limit(name, bound, action)
    return SafetyMonitor(settings, DT)


@pytest.mark.parametrize('signal,value', [('command', 0.29), ('disturbance', -0.11), ('feedback', 0.051),
                                          ('nonlinear_signal', -8.5)],
                         ids=['command', 'disturbance', 'feedback', 'sigma'])
def test_input_beyond_its_limit_aborts_with_limit_value_and_step(signal, value):
    mon = _monitor()
    kwargs = {'command': 0.0, 'disturbance': 0.0, 'feedback': 0.0, 'nonlinear_signal': 0.0}
    kwargs[signal] = value
    if signal == 'command':        # reach it slowly, so that the rate limit is not what trips
        for i in range(1, 300):
            assert mon.check_inputs(i, 0.27 * i / 300) is None
    trip = mon.check_inputs(1234, **kwargs)
    assert trip is not None and trip.limit == signal and trip.value == value and trip.step == 1234
    assert signal in trip.reason and 'step 1234' in trip.reason and f'{DEFAULT_LIMITS[signal].bound:g}' in trip.reason


def test_command_rate_limit_catches_a_jump_inside_the_amplitude_limit():
    mon = _monitor()
    assert mon.check_inputs(0, 0.001) is None                 # 1 m/s
    trip = mon.check_inputs(1, 0.005)                          # 4 mm in 1 ms = 4 m/s > 2.5 m/s
    assert trip is not None and trip.limit == 'command_rate'
    assert trip.value == pytest.approx(4.0)


def test_a_tripping_command_does_not_count_as_applied():
    mon = _monitor()
    assert mon.check_inputs(0, 0.0) is None
    assert mon.check_inputs(1, 0.01) is not None               # 10 m/s: never applied
    assert mon.check_inputs(2, 0.001) is None                  # 1 m/s from the last applied command (0)


@pytest.mark.parametrize('value', [float('nan'), float('inf'), -float('inf')], ids=['nan', 'inf', '-inf'])
def test_non_finite_values_abort_even_when_the_limit_only_indicates(value):
    mon = _monitor(disturbance=(0.1, 'indicate'), displacement=(0.28, 'indicate'))
    trip = mon.check_inputs(7, 0.0, disturbance=value)
    assert trip is not None and trip.limit == 'disturbance' and 'not finite' in trip.reason
    trip = mon.check_outputs(8, value, 0.0)
    assert trip is not None and trip.limit == 'displacement'


def test_indicate_counts_and_reports_without_aborting():
    mon = _monitor(acceleration=(5.0, 'indicate'))
    for k, a in enumerate([1.0, 6.0, 7.5, 2.0, 5.5]):
        assert mon.check_outputs(k, 0.0, a) is None
    ind = mon.indications['acceleration']
    assert (ind.count, ind.first_step, ind.peak) == (3, 1, 7.5)
    assert mon.indication_summary() == 'acceleration x3 (peak 7.5 m/s^2, first at step 1)'


def test_velocity_is_estimated_from_displacement_and_acceleration():
    mon = _monitor(velocity=(1.0, 'abort'), displacement=(10.0, 'abort'))
    v = 0.8                                                     # constant velocity: tracked without bias
    trip = None
    for k in range(3000):
        trip = mon.check_outputs(k, v * k * DT, 0.0)
        assert trip is None
    assert mon.velocity == pytest.approx(v, rel=1e-3)
    for k in range(3000, 6000):                                 # 1.2 m/s trips
        trip = mon.check_outputs(k, 2.4 + 1.2 * (k - 3000) * DT, 0.0)
        if trip is not None:
            break
    assert trip is not None and trip.limit == 'velocity'


@pytest.mark.parametrize('change,match', [
    ({'ramp_time': 0.0}, 'abort_ramp_time'),
    ({'watchdog_steps': 0}, 'watchdog_steps'),
    ({'growth_factor': 0.5}, 'growth_factor'),
], ids=['ramp', 'watchdog', 'growth'])
def test_settings_outside_their_range_are_named(change, match):
    from dataclasses import replace
    with pytest.raises(TableParameterError, match=match):
        replace(SafetySettings(), **change).validate(DT)


@pytest.mark.parametrize('bound,action,match', [(0.0, 'abort', 'limit_velocity must be a finite bound > 0'),
                                                (1.0, 'hold', 'limit_velocity_action must be one of')],
                         ids=['bound', 'action'])
def test_limits_outside_their_range_are_named(bound, action, match):
    with pytest.raises(TableParameterError, match=match):
        SafetySettings().with_limit('velocity', bound, action).validate(DT)


def test_watchdog_holds_within_its_limit_then_trips():
    dog = Watchdog('numerical_structure', 3)
    assert [dog.update(late) for late in (True, True, True, False, True, True, True, True)] == \
        [False, False, False, False, False, False, False, True]
    assert dog.total == 7 and dog.consecutive == 4
    assert 'numerical_structure for 4 consecutive steps (4 ms > 3 ms)' in dog.reason(99, DT)


def test_peers_silent_together_are_all_named_longest_silence_first():
    controller, structure = Watchdog('nsbc_controller', 3), Watchdog('numerical_structure', 3)
    for late_c, late_s in ((False, True), (True, True), (True, True), (True, True)):
        controller.update(late_c), structure.update(late_s)
    assert [controller.update(True), structure.update(True)] == [True, True]
    assert watchdog_reason([controller, structure], 104, DT) == (
        'watchdog: no answer from numerical_structure for 5 consecutive steps (5 ms > 3 ms) and from '
        'nsbc_controller for 4 consecutive steps (4 ms > 3 ms) at step 104')


def test_growth_detector_trips_on_sustained_growth_only():
    growing = GrowthDetector(window_steps=100, factor=1.5, windows=3, floor=0.01)
    t = np.arange(2000) * DT
    trips = [growing.update(v) for v in 1e-3 * np.exp(t / 0.15) * np.sin(2 * np.pi * 5 * t)]
    first = next(i for i, p in enumerate(trips) if p is not None)
    assert 300 <= first < 1000
    steady = GrowthDetector(window_steps=100, factor=1.5, windows=3, floor=0.0)
    assert all(steady.update(v) is None for v in 0.05 * np.sin(2 * np.pi * 5 * t))


def test_neutral_ramp_is_smooth_and_ends_at_neutral():
    ramp = NeutralRamp(0.12, 1000)
    values = np.array([0.12] + [ramp.next() for _ in range(1000)])
    assert ramp.done and values[-1] == 0.0
    assert np.all(np.diff(values) <= 0.0)
    steps = np.abs(np.diff(values))
    assert steps.max() == pytest.approx(0.12 * math.pi / 2 / 1000, rel=1e-3)      # peak rate pi/2 * start / T
    assert steps[0] < 1e-6 and steps[-1] < 1e-6                                    # zero slope at both ends
    assert NeutralRamp(float('nan'), 10).start == 0.0


def _monitor_history(result, settings: SafetySettings = SafetySettings()):
    """Feed an offline run through the monitor the way the plant node does; the first trip or None."""
    mon = SafetyMonitor(settings, DT)
    for k in range(result.steps):
        sigma = result.nonlinear_signal[k - 1] if k else 0.0
        trip = (mon.check_inputs(k, result.command[k], result.disturbance[k], result.feedback[k], sigma)
                or mon.check_outputs(k, result.displacement[k], result.acceleration[k]))
        if trip is not None:
            return trip
    return None


@pytest.mark.parametrize('structure,controller', [('linear', 'ibc'), ('nonlinear', 'ibc'), ('nonlinear', 'nsbc')],
                         ids=['linear-ibc', 'nonlinear-ibc', 'nonlinear-nsbc'])
def test_the_papers_cases_stay_inside_the_default_limits(kobe_ns, structure, controller):
    """The defaults must not abort the paper's experiments: JMA Kobe NS 0-40 s at 100 %, NDE, with noise."""
    result = simulate(Case(record=str(kobe_ns), window=(0.0, 40.0), amplitude=1.0, structure=structure,
                           controller=controller, mode='nde'))
    assert result.status == 'finished'
    assert _monitor_history(result) is None


def test_a_wrong_sign_feedback_trips_the_interlock_before_the_stroke(kobe_ns):
    """Offline, through the experiment loop: with the default limits the instability aborts on the feedback or
    the nonlinear signal; with those limits only indicating, the table runs into its stroke seconds later."""
    case = Case(record=str(kobe_ns), window=(0.0, 40.0), amplitude=0.5, mode='nde',
                settings=ControllerSettings(feedback_gain=-1.0))
    guarded = simulate(case)
    assert guarded.status == 'aborted' and guarded.exit_code == 3
    assert guarded.reason.startswith(('feedback limit', 'nonlinear_signal limit')), guarded.reason
    trip_step = guarded.steps
    assert np.max(np.abs(guarded.displacement)) < DEFAULT_LIMITS['displacement'].bound
    assert np.max(np.abs(guarded.ramp_displacement)) < DEFAULT_LIMITS['displacement'].bound
    unguarded = case.safety
    for name in ('feedback', 'nonlinear_signal', 'displacement', 'velocity', 'acceleration', 'command',
                 'command_rate', 'disturbance'):
        unguarded = unguarded.with_limit(name, action='indicate')
    free = simulate(replace(case, safety=unguarded))
    assert free.status == 'aborted' and 'stroke' in free.reason        # unprotected, it reaches the stroke
    assert trip_step < free.steps - 2000                                # the interlock trips seconds before
    np.testing.assert_array_equal(free.acceleration[:trip_step - 1], guarded.acceleration[:trip_step - 1])


def test_an_offline_run_tripped_in_its_first_steps_ends_unscored_not_with_an_error():
    """Too short for S_f (no FFT bin in the band): the result says aborted, with its reason, and NaN scores - as
    the graph's summary gives no score for it - rather than the scoring's exception."""
    case = Case(mode='nde', window=(0.0, 2.0), amplitude=0.5)
    result = simulate(replace(case, safety=case.safety.with_limit('nonlinear_signal', 0.001)))
    assert result.status == 'aborted' and 'nonlinear_signal limit' in result.reason, result.reason
    assert math.isnan(result.scores.s_t) and math.isnan(result.scores.s_f)


def test_a_limit_on_a_controllers_diagnostic_checks_it_by_name():
    """``diagnostic.NAME`` is bound to the place of NAME among the controller's diagnostics once it names them:
    it aborts (or indicates) beyond its bound, and a NaN of it aborts as any non-finite value."""
    from table_plant.safety import diagnostic_limit
    settings = SafetySettings().with_limit('diagnostic.gain', 2.0).with_limit('diagnostic.error', 0.5, 'indicate')
    monitor = SafetyMonitor(settings, 0.001)
    assert not monitor.checks_diagnostics and monitor.kernel_state() is None     # not compiled
    assert monitor.check_diagnostics(1, (9.0, 9.0)) is None                       # not named yet: nothing checked
    monitor.set_diagnostic_names(['other', 'error', 'gain'])
    assert monitor.check_diagnostics(2, (99.0, 0.1, 1.9)) is None                  # 'other' has no limit
    assert monitor.check_diagnostics(3, (0.0, 0.7, 1.0)) is None                   # indicated
    assert monitor.indications['diagnostic.error'].count == 1
    trip = monitor.check_diagnostics(4, (0.0, 0.0, -2.5))
    assert trip.reason == 'diagnostic.gain limit: |-2.5| > 2 at step 4'
    assert monitor.check_diagnostics(5, (0.0, 0.0, math.nan)).reason == 'diagnostic.gain is nan (not finite) at step 5'
    assert diagnostic_limit('gain', 2.0) == settings.limits['diagnostic.gain']


@pytest.mark.parametrize('text, message', [('gain', 'expected NAME=BOUND'), ('2x=1', 'expected NAME=BOUND'),
                                           ('gain=abc', 'BOUND must be a number'), ('gain=-1', 'finite bound > 0'),
                                           ('gain=1:stop', 'action must be one of')],
                         ids=['no-bound', 'not-an-identifier', 'not-a-number', 'negative', 'unknown-action'])
def test_a_malformed_diagnostic_limit_is_refused(text, message):
    from table_plant.safety import parse_diagnostic_limit
    with pytest.raises(TableParameterError, match=message):
        parse_diagnostic_limit(text)


def test_a_limit_on_a_diagnostic_stops_an_offline_run_of_a_plugin(growing_gain_case):
    """A controller of the contract that reports a growing ``gain``: ``--limit diagnostic.gain=...`` ends the
    offline run at the step it passes the bound, with the interlock's reason and exit status (3)."""
    result = simulate(growing_gain_case)
    assert result.status == 'aborted' and result.exit_code == 3
    assert result.reason.startswith('diagnostic.gain limit: |+1.501| > 1.5 at step 1502'), result.reason
