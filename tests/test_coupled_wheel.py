"""road (bump) -> suspension <-> piezo_beam (internal load), stepped from Python with fmpy's FMU2Slave.

Connections: road.y, road.y_dot -> suspension.y_road, y_road_dot; suspension.a_u ->
piezo_beam.a_base; piezo_beam.f_base -> suspension.f_unsprung; piezo_beam.m_rigid ->
suspension.m_attached (parameter, at initialization).

Checks the wheel's ledger (suspension e_road + e_ext = stored + dissipated) and the
bond between wheel and beam (suspension e_ext = -(beam e_in)), each within a
tolerance derived from the communication step (see the comments below).
"""
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from conftest import extracted
from fmpy.fmi2 import FMU2Slave

DIST = Path(__file__).resolve().parent.parent / 'dist'


class Unit:
    def __init__(self, name, params=None, instance=None):
        path = DIST / f'{name}.fmu'
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=extracted(path),
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance or name)
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        for k, v in (params or {}).items():
            if self.types[k] in ('Integer', 'Enumeration'):
                self.s.setInteger([self.vr[k]], [int(v)])
            elif self.types[k] == 'Boolean':
                self.s.setBoolean([self.vr[k]], [bool(v)])
            else:
                self.s.setReal([self.vr[k]], [float(v)])
        self.s.enterInitializationMode()
        self.s.exitInitializationMode()

    def get(self, *names):
        return self.s.getReal([self.vr[n] for n in names])

    def set(self, **kw):
        self.s.setReal([self.vr[k] for k in kw], list(kw.values()))

    def slope(self, **kw):
        self.s.setRealInputDerivatives([self.vr[k] for k in kw], [1] * len(kw), list(kw.values()))

    def free(self):
        self.s.terminate()
        self.s.freeInstance()


def run(h, t_end=1.2):
    road = Unit('road', {'profile': 2})   # bump: 5 cm, 1.67 m, at 30 km/h, from t = 0.24 s
    beam = Unit('piezo_beam', {'m_tip': 0.01, 'zeta': 0.08, 'r_load': 122e3})   # Lafarge 4.1
    m_rigid, = beam.get('m_rigid')
    susp = Unit('suspension', {'m_attached': m_rigid})
    n = int(round(t_end / h))
    rec = {k: np.zeros(n + 1) for k in ['t', 'e_road', 'e_ext', 'stored', 'e_in', 'v', 'p', 'jump_bound', 'a_u']}
    jump_bound = 0.0
    y_pred = None
    f_prev, a_prev = 0.0, 0.0
    for k in range(n + 1):
        t = k * h
        y, yd, ydd = road.get('y', 'y_dot', 'y_ddot')
        f_base, = beam.get('f_base')
        # the road the tire saw over the last step was y_k + y_dot_k * tau; the
        # new sample jumps by (y - y_pred): the tire energy that jump moves, not
        # counted by e_road, is at most |f_tire| * |jump| (O(h^2) per step)
        f_tire, = susp.get('f_tire')
        if y_pred is not None:
            jump_bound += abs(f_tire) * abs(y - y_pred)
        susp.set(y_road=y, y_road_dot=yd, f_unsprung=f_base)
        susp.slope(y_road=yd, f_unsprung=(f_base - f_prev) / h if k else 0.0)
        a_u, = susp.get('a_u')
        beam.set(a_base=a_u)
        beam.slope(a_base=(a_u - a_prev) / h if k else 0.0)
        e_road, e_ext, ek, ep, ed, f_tire = susp.get('e_road', 'e_ext', 'e_kinetic', 'e_potential', 'e_dissipated', 'f_tire')
        e_in, v = beam.get('e_in', 'v')
        rec['t'][k], rec['e_road'][k], rec['e_ext'][k], rec['stored'][k] = t, e_road, e_ext, ek + ep + ed
        rec['e_in'][k], rec['v'][k], rec['p'][k], rec['jump_bound'][k], rec['a_u'][k] = e_in, v, v * v / 122e3, jump_bound, a_u
        if k == n:
            break
        y_pred = y + yd * h
        f_prev, a_prev = f_base, a_u
        for u in (road, susp, beam):
            u.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    for u in (road, susp, beam):
        u.free()
    return rec


def test_coupled_wheel_energy_balance():
    r1 = run(1e-4)
    r2 = run(2e-4)
    for h, r in [(1e-4, r1), (2e-4, r2)]:
        print(f"h = {h:g} s: e_road {r['e_road'][-1]:.4f} J, e_ext {r['e_ext'][-1]:.4e} J, beam e_in {r['e_in'][-1]:.4e} J, "
              f"peak v {np.max(np.abs(r['v'])):.3f} V, peak v^2/R {np.max(r['p'])*1e3:.4f} mW, peak a_u {np.max(np.abs(r['a_u'])):.1f} m/s2")
    r = r1
    # 1) the wheel's own ledger: exact inside the unit, up to the road samples' jumps (bound computed above)
    resid = r['e_road'] + r['e_ext'] - r['stored']
    tol = r['jump_bound'] + 1e-6 * np.max(np.abs(r['e_road']))
    print(f"wheel ledger: max |residual| {np.max(np.abs(resid)):.3e} J, step-size bound {r['jump_bound'][-1]:.3e} J, injected {np.max(r['e_road']):.3f} J")
    assert np.all(np.abs(resid) <= tol)
    # 2) the bond wheel <-> beam: e_ext (wheel, f_unsprung linearly extrapolated from the
    #    last sample) against -e_in (beam, continuous f_base times its own integral of the
    #    extrapolated a_u). Both couplings are first-order holds: the mismatch is the
    #    coupling's discretisation error, which must shrink with the step (at least 1.7x
    #    for a halved step) and stay a small fraction of the work exchanged.
    mis1 = np.max(np.abs(r1['e_ext'] + r1['e_in']))
    mis2 = np.max(np.abs(r2['e_ext'] + r2['e_in']))
    scale = max(np.max(np.abs(r1['e_in'])), np.max(np.abs(r1['e_ext'])))
    print(f"bond: max |e_ext + e_in| = {mis1:.3e} J at h = 1e-4, {mis2:.3e} J at h = 2e-4 (ratio {mis2/mis1:.2f}); work scale {scale:.3e} J, "
          f"end: e_ext {r1['e_ext'][-1]:.4e}, -e_in {-r1['e_in'][-1]:.4e}")
    assert mis1 < 0.02 * scale
    assert mis2 / mis1 > 1.7
    # Lafarge 4.1 (10 g tip mass, 122 kOhm, speed bump at 30 km/h): about 2 V and 0.02 W peak
    print(f"Lafarge 4.1 bump: ~2 V, ~20 mW peak; ours (road's default 5 cm x 1.67 m bump): "
          f"{np.max(np.abs(r['v'])):.2f} V, {np.max(r['p'])*1e3:.3f} mW; beam energy absorbed {r['e_in'][-1]*1e3:.4f} mJ "
          f"(Lafarge: 0.065 mJ injected into the beam, road 812 J into the suspension; ours {r['e_road'][-1]:.1f} J)")
    # the beam harvests something
    assert np.max(np.abs(r['v'])) > 0.05
