"""bldc_actuator.fmu in fmpy: validation, a default run, a refused parameter, locked-rotor force, lever play."""
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

FMU = Path(__file__).resolve().parent.parent / 'dist' / 'bldc_actuator.fmu'


def test_validates():
    assert validate_fmu(str(FMU)) == []


def test_runs_alone_with_defaults():
    res = simulate_fmu(str(FMU), fmi_type='CoSimulation', stop_time=1.0, output_interval=1e-3)
    assert np.all(res['f_act'] == 0.0) and np.all(res['i_a'] == 0.0)


def test_locked_rotor_force_follows_the_command():
    res = simulate_fmu(str(FMU), fmi_type='CoSimulation', stop_time=0.1, output_interval=1e-3,
                       start_values={'motoring': True, 'f_cmd': 50.0, 'travel': 0.0236},
                       output=['f_act', 'i_a', 'p_elec', 'e_balance', 'e_consumed'])
    assert abs(res['f_act'][-1] - 50.0) < 1e-6
    # the supply feeds only the copper at standstill: p = 2 r_s I^2, I = 50 / k_f
    i = 50.0 / (2 * 3 * 0.00733 / 0.045)
    assert abs(res['p_elec'][-1] - 2 * 0.0675 * i * i) < 1e-6 * res['p_elec'][-1]
    assert abs(res['e_balance'][-1]) < 1e-6 * res['e_consumed'][-1]


@pytest.mark.parametrize('name,value', [('r_s', 0.0), ('l_s', -1e-4), ('backlash', -1e-3), ('v_bus', -48.0)])
def test_bad_parameter_is_refused(name, value):
    with pytest.raises(Exception):
        simulate_fmu(str(FMU), fmi_type='CoSimulation', stop_time=0.1, start_values={name: value})


def test_lever_play_stops_the_braking_force_for_the_closed_form_fraction():
    """Braking (phases shorted through 0.1 Ohm) on a sine of travel, amplitude
    A = 20 mm, with a play b = 2 mm: after each reversal the lever crosses the
    play before the rotor moves again, so the force is zero for
    arccos(1 - b/A) / pi of the time (0.1436), and exactly zero there."""
    a, b, f = 0.02, 0.002, 1.7
    w = 2 * np.pi * f
    t = np.arange(0.0, 2.0 + 1e-9, 1e-4)
    drive = np.array(list(zip(t, a * np.cos(w * t), -a * w * np.sin(w * t))), dtype=[('time', float), ('travel', float), ('travel_dot', float)])
    run = lambda play: simulate_fmu(str(FMU), fmi_type='CoSimulation', stop_time=2.0, output_interval=1e-4, input=drive,
                                    start_values={'motoring': False, 'r_set': 0.1, 'backlash': play, 'travel': a},
                                    output=['f_act', 'engaged', 'e_balance', 'e_regen'])
    res, free = run(b), run(0.0)
    # Two whole cycles after the first (the rotor starts centred).
    late = (res['time'] > 1.0 / f) & (res['time'] <= 3.0 / f)
    assert np.all(res['f_act'][~res['engaged']] == 0.0)
    fraction = np.mean(~res['engaged'][late])
    assert abs(fraction / (np.arccos(1 - b / a) / np.pi) - 1) < 0.01, fraction
    assert np.all(free['engaged']) and np.mean(free['f_act'][late] == 0.0) < 0.01
    assert 0 < res['e_regen'][-1] < free['e_regen'][-1]
    assert abs(res['e_balance'][-1]) < 1e-6 * res['e_regen'][-1] + 1e-12
