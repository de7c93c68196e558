"""piezo_stack.fmu in fmpy: validation, a default run, the charge that follows
the force, the parallel mount's warning, refused parameters naming the variable."""
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from conftest import LogCapture, extracted, instantiate_slave

FMU = Path(__file__).resolve().parent.parent / 'dist' / 'piezo_stack.fmu'

# Chater Table 1, written out (not read from the unit)
N, AREA, T, K33, S33E, EPS_R, EPS0 = 250, 1e-4, 7e-5, 0.772, 2.18e-11, 2900.0, 8.8541878128e-12
D33 = K33 * np.sqrt(S33E * EPS_R * EPS0)


def test_validates():
    assert validate_fmu(str(FMU)) == []


def test_runs_alone_with_defaults():
    res = simulate_fmu(str(FMU), fmi_type='CoSimulation', stop_time=0.1, output_interval=1e-3,
                       output=['i_p', 'x_stack', 'f_total', 'e_elec', 'c_p', 'k_stack', 'd33'])
    assert np.all(res['i_p'] == 0.0) and np.all(res['x_stack'] == 0.0)
    assert abs(res['d33'][-1] / D33 - 1) < 1e-12
    assert abs(res['k_stack'][-1] / (AREA / (S33E * N * T)) - 1) < 1e-12
    assert abs(res['c_p'][-1] / (N * EPS_R * EPS0 * AREA / T) - 1) < 1e-12


def test_i_p_follows_the_force_in_fmpy():
    # f_load = 200 sin(2 pi 5 t) from an input table: i_p ~ n d33 dF/dt, and
    # the source charge handed on (q_src) follows n d33 F within two steps.
    h = 1e-3
    t = np.arange(0.0, 0.4 + 1e-9, h)
    f = 200.0 * np.sin(2 * np.pi * 5 * t)
    sig = np.array(list(zip(t, f)), dtype=[('time', float), ('f_load', float)])
    res = simulate_fmu(str(FMU), fmi_type='CoSimulation', stop_time=0.4, output_interval=h, input=sig,
                       output=['i_p', 'f_total', 'x_stack', 'q_src'])
    i_amp = N * D33 * 200.0 * 2 * np.pi * 5
    assert 0.97 * i_amp < np.max(np.abs(res['i_p'])) < 1.03 * i_amp
    lag = np.abs(res['q_src'] - N * D33 * np.interp(res['time'], t, f))
    assert np.max(lag) < N * D33 * 200.0 * 2 * np.pi * 5 * 2.5 * h
    # x_stack: Eq. 4 with the force (v_p = 0)
    assert np.allclose(res['x_stack'], -res['f_total'] * S33E * N * T / AREA, rtol=1e-9, atol=1e-15)


def test_parallel_mount_logs_the_locking_warning():
    slave, md, cap = instantiate_slave(FMU, instance_name='stack')
    vr = {v.name: v.valueReference for v in md.modelVariables}
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setInteger([vr['mount']], [2])
        slave.exitInitializationMode()
        text = cap.text()
        assert 'locks the suspension' in text and '2.621e8 N/m' in text, text
        slave.terminate()
    finally:
        slave.freeInstance()


@pytest.mark.parametrize('name,value', [('area', 0.0), ('area', -1e-4), ('t_wafer', 0.0), ('s33e', -1.0),
                                        ('eps33t_rel', 0.0), ('k33', 1.5), ('k33', 1.0), ('n_wafers', 0)])
def test_bad_parameter_is_refused(name, value):
    with pytest.raises(Exception):
        simulate_fmu(str(FMU), fmi_type='CoSimulation', stop_time=0.01, output_interval=1e-3, start_values={name: value})


def test_refusal_names_the_variable():
    slave, md, cap = instantiate_slave(FMU, instance_name='stack')
    vr = {v.name: v.valueReference for v in md.modelVariables}
    try:
        with pytest.raises(Exception):
            slave.setReal([vr['area']], [-1.0])
        assert "'area'" in cap.text(), cap.text()
        with pytest.raises(Exception):
            slave.setReal([vr['k33']], [1.0])
        assert "'k33'" in cap.text() and 'must be below 1' in cap.text(), cap.text()
    finally:
        slave.freeInstance()


def test_stack_into_power_electronics_resistor_matches_closed_form():
    # piezo_stack (series) -> power_electronics (resistive, c_p from the stack):
    # a current source n d33 w F0 into R || c_p gives I0^2 / (4 w c_p) at R = 1/(w c_p).
    from fmpy.fmi2 import FMU2Slave

    pe_path = FMU.parent / 'power_electronics.fmu'
    assert pe_path.is_file(), f'{pe_path} is missing'

    def slave(path, name):
        md = read_model_description(str(path))
        s = FMU2Slave(guid=md.guid, unzipDirectory=extracted(path),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate()
        return s, {v.name: v.valueReference for v in md.modelVariables}

    stack, sv = slave(FMU, 'piezo_stack')
    pe, pv = slave(pe_path, 'power_electronics')
    f0, w, h, t_end = 100.0, 2 * np.pi * 10.0, 1e-4, 1.0
    try:
        stack.setupExperiment(startTime=0.0)
        stack.enterInitializationMode()
        stack.exitInitializationMode()
        c_p = stack.getReal([sv['c_p']])[0]
        r_opt = 1.0 / (w * c_p)
        pe.setupExperiment(startTime=0.0)
        pe.setInteger([pv['topology']], [1])
        pe.setReal([pv['c_p'], pv['r_load']], [c_p, r_opt])
        pe.enterInitializationMode()
        pe.exitInitializationMode()
        t, e_start = 0.0, None
        n = int(round(t_end / h))
        for k in range(n):
            if e_start is None and t >= t_end - 0.5 - 1e-12:
                e_start = pe.getReal([pv['e_load']])[0]
            stack.setReal([sv['f_load'], sv['v_p']], [f0 * np.sin(w * t), pe.getReal([pv['v_p']])[0]])
            pe.setReal([pv['i_p']], [stack.getReal([sv['i_p']])[0]])
            stack.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            pe.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            t = (k + 1) * h
        p = (pe.getReal([pv['e_load']])[0] - e_start) / 0.5
    finally:
        for s in (stack, pe):
            s.terminate()
            s.freeInstance()
    i0 = N * D33 * w * f0
    p_max = i0 ** 2 / (4 * w * c_p)
    print(f'stack -> power_electronics at R = 1/(w c_p) = {r_opt:.1f} Ohm: P = {p:.5e} W, closed form {p_max:.5e} W ({100 * (p / p_max - 1):+.3f} %)')
    assert abs(p / p_max - 1) < 0.02
