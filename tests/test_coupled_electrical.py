"""The current-source partition, proven: road (harmonic) -> piezo_beam
(load = external) <-> power_electronics (topology resistive), stepped from
Python with fmpy's FMU2Slave, reproduces piezo_beam's own internal-load result
(load = internal, same r_load) within 1 %.

The beam with the external load is a current source i_p into the electrode
node; the node's capacitance c_p (the beam's calculatedParameter, handed to
power_electronics.c_p as a scenario does) and the resistor live in
power_electronics, whose electrode voltage v_p goes back to the beam. The
reference keeps c_p and r_load inside the beam. Same road, same step.
"""
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from conftest import extracted
from fmpy.fmi2 import FMU2Slave
from modes import mode_items

DIST = Path(__file__).resolve().parent.parent / 'dist'
ROAD = DIST / 'road.fmu'
BEAM = DIST / 'piezo_beam.fmu'
PE = DIST / 'power_electronics.fmu'

H = 1e-5        # communication step [s], about 1000 per period at the beam's resonance
T_END = 0.3     # s: about 12 time constants of the beam's mode (zeta = 0.039)
R_LOAD = 122e3  # Ohm, Lafarge's optimum, the beam's default


class Unit:
    def __init__(self, path: Path, name: str):
        assert path.is_file(), f'{path} is missing: build it with `cargo run --release -p fmu-pack -- {path.stem} --out dist`'
        self.path = path
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extracted(path),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()

    def enum(self, name: str, item: str) -> int:
        return mode_items(self.path, name)[item]

    def set(self, **values):
        for k, v in values.items():
            if self.vars[k].type in ('Integer', 'Enumeration'):
                self.fmu.setInteger([self.vr[k]], [int(v)])
            else:
                self.fmu.setReal([self.vr[k]], [float(v)])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def start(self, **values):
        self.fmu.setupExperiment(startTime=0.0)
        self.set(**values)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def test_external_load_through_power_electronics_equals_internal_load():
    road, beam_ext, beam_int, pe = Unit(ROAD, 'road'), Unit(BEAM, 'piezo_beam'), Unit(BEAM, 'piezo_beam_ref'), Unit(PE, 'power_electronics')
    try:
        # The beam's first short-circuit frequency, from a probe initialisation.
        beam_int.start(load=beam_int.enum('load', 'internal'), r_load=R_LOAD)
        f_sc, c_p_int = beam_int.get('f_sc', 'c_p')
        road.start(profile=road.enum('profile', 'harmonic'), amplitude=1.0, frequency=f_sc)
        beam_ext.start(load=beam_ext.enum('load', 'external'))
        (c_p,) = beam_ext.get('c_p')
        assert c_p == c_p_int
        pe.start(topology=pe.enum('topology', 'resistive'), c_p=c_p, r_load=R_LOAD)

        n = int(round(T_END / H))
        v_ext = np.empty(n)
        v_int = np.empty(n)
        t = 0.0
        for k in range(n):
            (a,) = road.get('y_ddot')
            (v_p,) = pe.get('v_p')
            beam_ext.set(a_base=a, v_p=v_p)
            (i_p,) = beam_ext.get('i_p')
            pe.set(i_p=i_p)
            beam_int.set(a_base=a)
            for u in (road, beam_ext, pe, beam_int):
                u.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=H)
            t += H
            v_ext[k] = pe.get('v_p')[0]
            v_int[k] = beam_int.get('v')[0]
        e_ext = pe.get('e_load')[0]
        e_int = beam_int.get('e_load')[0]
    finally:
        for u in (road, beam_ext, beam_int, pe):
            u.close()

    peak = np.max(np.abs(v_int))
    worst = np.max(np.abs(v_ext - v_int))
    last = slice(n - int(0.05 / H), n)   # last 50 ms, in steady state
    amp_int = np.max(np.abs(v_int[last]))
    amp_ext = np.max(np.abs(v_ext[last]))
    print(f'f_sc = {f_sc:.3f} Hz, c_p = {c_p:.4e} F: internal |v| = {amp_int:.4f} V, external {amp_ext:.4f} V '
          f'({100 * (amp_ext / amp_int - 1):+.3f} %); worst |dv| = {worst:.3e} V ({100 * worst / peak:.3f} % of peak); '
          f'e_load internal {e_int:.5e} J, external {e_ext:.5e} J ({100 * (e_ext / e_int - 1):+.3f} %)')
    assert peak > 0.5, 'the beam must be excited near resonance'
    assert worst < 0.01 * peak
    assert abs(amp_ext / amp_int - 1) < 0.01
    assert abs(e_ext / e_int - 1) < 0.01
