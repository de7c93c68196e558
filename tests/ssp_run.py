"""Run an SSP archive, or one FMU, in libcosim, Ecos or fmpy; record variables.

Used by tests/test_ssp.py and tests/test_modes.py in a subprocess (libcosim
and Ecos abort the process on some model errors, and each loads its own copy
of FMI Library):

    python ssp_run.py TOOL TARGET STEP STOP JSON OUT_NPZ

TOOL is `libcosim`, `ecos` or `fmpy` (an `.ssp` TARGET), `fmpy-bindings` (an
`.ssp` of another tool, its bindings passed as fmpy's `parameter_set`), or `ecos-fmu` (one
FMU, JSON {"set": {var: value}, "record": [var...]}). For an SSP, JSON is the
list of `component.variable` to record. OUT_NPZ gets `time` and one array
per variable, sampled after each communication step (time = end of the step),
plus the value after initialization at t = start where the tool shows it.

Each tool is called as its own documentation calls it; none is handed the
parameter values, which the archive's component FMUs carry as their start
values (docs/ssp.md):
- libcosim (libcosimpy 0.0.6): `CosimExecution.from_ssp_file(archive, step)`;
  it also reads the first parameter set of each component. Fixed-step
  Jacobi: every unit steps from the outputs of the last communication point
  (no input extrapolation).
- Ecos (ecospy 0.7.2): `EcosSimulation(ssp_path=..., step_size=...)`, then
  `init()` with no parameter set named; the same fixed-step Jacobi.
- fmpy 0.3.32: `fmpy.ssp.simulation.simulate_ssp(archive, stop_time=...,
  step_size=...)`; it reads the ParameterBindings but does not apply them.
  Jacobi as well; its connectors start at 0.0, so the first step sees zero
  inputs rather than the outputs after initialization, and its rows carry
  the outputs after the step under the time at its start (shifted here by
  one step).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile

import numpy as np


def libcosim(ssp: str, step: float, stop: float, record: list[str]) -> dict[str, np.ndarray]:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from libcosim_run import NS, _samples

    log_output_level(CosimLogLevel.ERROR)
    step_ns = round(step * NS)
    n = round(stop / step)
    ex = CosimExecution.from_ssp_file(ssp, step_ns)
    index = {i.name.decode(): i.index for i in ex.slave_infos()}
    series = CosimObserver.create_time_series(buffer_size=n + 1)
    ex.add_observer(series)
    plan = []
    for name in record:
        inst, var = name.split(".", 1)
        v = {x.name.decode(): x for x in ex.slave_variables(index[inst])}[var]
        kind = CosimVariableType(v.type)
        if kind not in (CosimVariableType.REAL, CosimVariableType.INTEGER):
            raise ValueError(f"{name}: libcosim's time series hold Reals and Integers only")
        series.start_time_series(index[inst], v.reference, kind)
        plan.append((name, index[inst], v.reference, kind == CosimVariableType.INTEGER))
    for k in range(n):
        if not ex.step():
            raise RuntimeError(f"libcosim step {k + 1} failed")
    out = {}
    for name, slave, vr, integer in plan:
        times, _, values = _samples(series, slave, vr, n + 1, integer)
        out["time"] = times / NS
        out[name] = values
    return out


def ecos_sim(sim, step: float, stop: float, record: list[str], parameter_set: str | None) -> dict[str, np.ndarray]:
    from ecospy import SimulationListener

    ids = [r.replace(".", "::", 1) for r in record]
    rows, times = [], []

    def sample():
        times.append(sim.get_time())
        rows.append([sim.get_real(i) for i in ids])

    class Recorder(SimulationListener):
        def post(self, info):
            sample()

    sim.add_listener("recorder", Recorder())
    ok = sim.init() if parameter_set is None else sim.init(parameter_set=parameter_set)
    if not ok:
        raise RuntimeError("Ecos: init failed")
    sample()
    # step(n), not step_until: Ecos adds the step to its time, and
    # step_until(stop) stops one step short when the sum rounds below stop.
    sim.step(round(stop / step))
    sim.terminate()
    data = np.array(rows)
    out = {"time": np.array(times)}
    for k, name in enumerate(record):
        out[name] = data[:, k]
    return out


def ecos(ssp: str, step: float, stop: float, record: list[str]) -> dict[str, np.ndarray]:
    from ecospy import EcosLib, EcosSimulation

    EcosLib.set_log_level("err")
    with EcosSimulation(ssp_path=ssp, step_size=step) as sim:
        # No parameter set named: the component FMUs carry the values as
        # their start values (docs/ssp.md).
        return ecos_sim(sim, step, stop, record, None)


def ecos_fmu(fmu: str, step: float, stop: float, spec: dict) -> dict[str, np.ndarray]:
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level("err")
    with EcosSimulationStructure() as s:
        s.add_model("unit", fmu)
        s.add_parameter_set("start", {f"unit::{k}": v for k, v in spec["set"].items()})
        with EcosSimulation(structure=s, step_size=step) as sim:
            return ecos_sim(sim, step, stop, [f"unit.{r}" for r in spec["record"]], "start")


def fmpy(ssp: str, step: float, stop: float, record: list[str]) -> dict[str, np.ndarray]:
    # As fmpy's documentation calls it: the archive, the stop time, the step.
    return _fmpy(ssp, step, stop, record, None)


def fmpy_bindings(ssp: str, step: float, stop: float, record: list[str]) -> dict[str, np.ndarray]:
    """An archive of another tool, whose FMUs do not carry its values: the
    components' ParameterBindings handed to simulate_ssp as its
    `parameter_set` argument, with their types converted (fmpy's `set_value`
    would set a Boolean "false" to true)."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

    ssd = read_ssd(ssp)  # validates SystemStructure.ssd against the SSP 1.0 schema
    ps = ParameterSet(name="initialValues")
    convert = {"Real": float, "Integer": int, "Boolean": lambda v: 1.0 if v in ("true", "1") else 0.0}
    for c in find_components(ssd.system):
        for b in c.parameterBindings:
            for s in b.parameterValues:
                for p in s.parameters:
                    q = Parameter(name=f"{c.name}.{p.name}")
                    q.type, q.value = p.type, convert.get(p.type, str)(p.value)
                    ps.parameters.append(q)
    return _fmpy(ssp, step, stop, record, ps)


def _fmpy(ssp: str, step: float, stop: float, record: list[str], parameter_set) -> dict[str, np.ndarray]:
    from fmpy.ssp.simulation import simulate_ssp

    # It extracts the archive into a temporary folder: main's scratch folder.
    if parameter_set is None:
        r = simulate_ssp(ssp, stop_time=stop, step_size=step)
    else:
        r = simulate_ssp(ssp, stop_time=stop, step_size=step, parameter_set=parameter_set)
    # Its rows carry the outputs after each step under the time at the
    # step's start: shift them to the step's end. `while time < stop_time`
    # with time += step may take one step past the stop when the sum rounds
    # below it: keep the steps up to the stop.
    t = np.asarray(r["time"], dtype=float) + step
    keep = t <= stop + step / 2
    out = {"time": t[keep]}
    for name in record:
        out[name] = np.asarray(r[name], dtype=float)[keep]
    return out


def main(argv: list[str]) -> int:
    tool, target, step, stop, spec, out = argv[1:7]
    step, stop, spec = float(step), float(stop), json.loads(spec)
    run = {"libcosim": libcosim, "ecos": ecos, "fmpy": fmpy, "fmpy-bindings": fmpy_bindings, "ecos-fmu": ecos_fmu}[
        tool
    ]
    # The tools unpack archives into the temporary folder. Ecos 0.7.2 leaves
    # its ecos_ssp_<uuid> folder there (43 MB for pothole_front_right), from
    # std::filesystem::temp_directory_path, which reads TMPDIR; libcosim and
    # fmpy removed theirs after a run here, but not necessarily after a
    # failure. So one scratch folder beside OUT is the temporary folder of
    # this process (TMPDIR and Python's tempfile), removed after the run.
    with tempfile.TemporaryDirectory(prefix="scratch_", dir=os.path.dirname(os.path.abspath(out))) as scratch:
        os.environ["TMPDIR"] = scratch
        tempfile.tempdir = scratch
        result = run(target, step, stop, spec)
    np.savez(out, **result)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
