"""FMI 2.0 Model Exchange against Co-Simulation, for every unit.

Each archive offers both kinds from the same declarations (docs/standards.md,
"FMI 2.0 Model Exchange"). Here fmpy integrates the Model Exchange kind with
CVode (its own integrator, root finding on the event indicators, time events
from fmi2NewDiscreteStates) and the same archive's Co-Simulation kind runs
with the unit's own integrator inside fmi2DoStep; the two must agree to the
integrators' tolerances.

The inputs are staircases: smooth signals sampled every `HOLD` communication
steps and held in between. The Co-Simulation run holds each input over the
step it is set at, as fmpy does; fmpy's Model Exchange master sees the jumps
in the table as input events (fmi2EnterEventMode, the new value,
fmi2NewDiscreteStates) and holds the value in between. So both kinds
integrate the same ODE, with the same piecewise-constant inputs. (fmpy
0.3.32's CVode right-hand side does not apply the inputs at the solver's own
times, only at its steps' ends and in the root function, so inputs that
vary between the table's points would be seen differently by the two.)

Tolerance: CVode runs at rtol 1e-8 with atol = rtol x each state's nominal
(fmpy's rule); the units' integrators at their `rel_tol` (1e-6 to 1e-7) and
`abs_tol`. Their global errors, a few times the per-step tolerance over the
run, bound the difference: `RTOL` of the output's largest magnitude, plus,
for a state, `NOMINALS` x CVode's absolute tolerance (an energy of nominal
0.01 J that stays near 1e-7 J is integrated to CVode's 1e-10 J, not to its
own size). A unit whose outputs stay 0 in both kinds compares nothing, so each
case first asserts its outputs move.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import LogCapture, extracted, fmu_file, model_description, unique_instance_name

# Relative to the output's largest magnitude over the run (see the docstring).
RTOL = 1e-4
ME_RTOL = 1e-8
NOMINALS = 100

# The signals: {input: (amplitude, frequency [Hz], the input that is its derivative or None)}.
DEFAULT = {
    "road": {},
    "controller": {"v1": (0.3, 2.0, None), "travel": (0.02, 1.7, "travel_dot")},
    "suspension": {"y_road": (0.02, 1.5, "y_road_dot")},
    "power_electronics": {"i_p": (20e-6, 50.0, None)},
    "bldc_actuator": {"travel": (0.02, 1.7, "travel_dot")},
    "seat": {"x_floor": (0.01, 2.0, "v_floor")},
    "piezo_beam": {"a_base": (1.0, 50.0, None)},
    # The parallel mount (mount = 2); the series mount refuses Model Exchange (below).
    "piezo_stack": {"defl": (20e-6, 5.0, "defl_dot"), "v_p": (5.0, 3.0, None)},
    "full_vehicle": {"y_road_fl": (0.02, 1.5, "y_road_dot_fl"), "y_road_rr": (0.01, 2.5, "y_road_dot_rr")},
}
DEFAULT_STARTS = {"bldc_actuator": {"r_set": 0.1}, "piezo_stack": {"mount": 2}}


# Communication steps per stair of the inputs.
HOLD = 10


def signals(spec: dict, stop: float, h: float) -> np.ndarray | None:
    """fmpy's input table: each input a sine sampled every HOLD*h and held (a
    staircase: two rows at each jump), its `_dot` partner the sampled derivative."""
    if not spec:
        return None
    n = round(stop / h)
    stairs = np.arange(0, n + 1, HOLD) * h
    t = np.repeat(stairs, 2)[1:]
    t = np.append(t, n * h) if t[-1] < n * h else t
    # Row 2j-1 and 2j are the jump at stairs[j]: the left value, then the right.
    sample = np.floor(np.round(t / h, 6) / HOLD) * HOLD * h
    sample[1::2] = np.maximum(sample[1::2] - HOLD * h, 0.0)
    cols = {}
    for name, (a, f, dname) in spec.items():
        w = 2 * np.pi * f
        cols[name] = a * np.sin(w * sample)
        if dname:
            cols[dname] = a * w * np.cos(w * sample)
    sig = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in cols])
    sig["time"] = t
    for n, c in cols.items():
        sig[n] = c
    return sig


def held(sig: np.ndarray, name: str, t: float, h: float) -> float:
    """The staircase's value over the step [t, t + h)."""
    k = int(np.searchsorted(sig["time"], t + 0.5 * h, side="right")) - 1
    return float(sig[name][k])


def run_me(path, starts: dict, sig, stop: float, h: float, names: list[str]) -> np.ndarray:
    from fmpy import simulate_fmu

    return simulate_fmu(
        str(path),
        fmi_type="ModelExchange",
        solver="CVode",
        relative_tolerance=ME_RTOL,
        stop_time=stop,
        output_interval=h,
        start_values=starts,
        input=sig,
        output=names,
        record_events=False,
    )


def run_cs(path, starts: dict, sig, stop: float, h: float, names: list[str]) -> dict[str, np.ndarray]:
    """The Co-Simulation kind stepped at h, each input held over a step at its stair's value."""
    from fmpy.fmi2 import FMU2Slave

    md = model_description(path)
    by_name = {v.name: v for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extracted(path),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="cs",
    )
    slave.instantiate()
    for name, value in starts.items():
        v = by_name[name]
        if v.type == "Real":
            slave.setReal([v.valueReference], [float(value)])
        elif v.type in ("Integer", "Enumeration"):
            slave.setInteger([v.valueReference], [int(value)])
        else:
            slave.setBoolean([v.valueReference], [bool(value)])
    slave.setupExperiment(startTime=0.0)
    inputs = [n for n in (sig.dtype.names[1:] if sig is not None else ())]
    in_vrs = [by_name[n].valueReference for n in inputs]
    out_vrs = [by_name[n].valueReference for n in names]
    if inputs:
        slave.setReal(in_vrs, [held(sig, n, 0.0, h) for n in inputs])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    n_steps = round(stop / h)
    rows = []
    for k in range(n_steps + 1):
        if inputs:
            slave.setReal(in_vrs, [held(sig, n, k * h, h) for n in inputs])
        # After the input of the step is set: at a stair's jump, the outputs
        # that feed through are those after the jump, as fmpy records the
        # Model Exchange run after the input event there (the last point too).
        rows.append(slave.getReal(out_vrs))
        if k < n_steps:
            slave.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    slave.terminate()
    slave.freeInstance()
    values = np.array(rows)
    result = {"time": np.arange(n_steps + 1) * h}
    for i, n in enumerate(names):
        result[n] = values[:, i]
    return result


def real_outputs(path) -> list[str]:
    return [v.name for v in model_description(path).modelVariables if v.causality == "output" and v.type == "Real"]


# Variables compared between the inputs' jumps only (see SWITCHING).
BETWEEN_JUMPS = {"i_bridge"}


def compare(path, starts: dict, spec: dict, names: list[str] | None = None, stop: float | None = None):
    """Runs both kinds. Returns ({name: largest |ME - CS|}, {name: largest |CS|},
    {name: the allowed difference}, ME, CS)."""
    md = model_description(path)
    h = float(md.defaultExperiment.stepSize)
    stop = stop or float(md.defaultExperiment.stopTime)
    names = names or real_outputs(path)
    sig = signals(spec, stop, h)
    me = run_me(path, starts, sig, stop, h, names)
    cs = run_cs(path, starts, sig, stop, h, names)
    nominal = {v.name: float(v.nominal) for v in md.modelVariables if v.nominal is not None}
    diff, peak, allowed = {}, {}, {}
    for n in names:
        # fmpy records the ME run on the same grid; interpolation only guards against an extra row.
        a = np.interp(cs["time"], me["time"], me[n].astype(float))
        keep = np.ones(a.size, bool)
        if n in BETWEEN_JUMPS and sig is not None:
            keep[::HOLD] = False
        diff[n] = float(np.max(np.abs(a - cs[n])[keep]))
        peak[n] = float(np.max(np.abs(cs[n])))
        allowed[n] = RTOL * peak[n] + NOMINALS * ME_RTOL * nominal.get(n, 0.0)
    return diff, peak, allowed, me, cs


def assert_agree(diff: dict, peak: dict, allowed: dict):
    """Every compared variable within its allowed difference."""
    bad = [n for n in diff if not diff[n] <= allowed[n]]
    assert not bad, "ME and CS differ beyond the tolerance: " + ", ".join(
        f"{n}: {diff[n]:.3e} (allowed {allowed[n]:.3e}, max|CS| {peak[n]:.3e})" for n in bad
    )


@pytest.mark.parametrize("unit", sorted(DEFAULT))
def test_model_exchange_agrees_with_co_simulation(unit):
    path = fmu_file(unit)
    diff, peak, allowed, _, _ = compare(path, DEFAULT_STARTS.get(unit, {}), DEFAULT[unit])
    moving = [n for n, p in peak.items() if p > 0]
    assert len(moving) >= len(peak) // 2, f"{unit}: only {moving} move; the comparison would compare zeros"
    assert_agree(diff, peak, allowed)


# ---------------------------------------------------------------- switching

# One case per unit that switches, started so that the switch happens.
# (inputs, start values, the Reals compared, stop time [s]).
SWITCHING = {
    # A diode of the SEH bridge conducts on each half wave and blocks between.
    # (i_bridge is compared between the stairs: at a jump of i_p that stops the
    # conduction, the Co-Simulation point is the instant before its event, located
    # 1e-12 s later, where the bridge still carries -i_p; Model Exchange's event is
    # the jump's own, and its point is after it.)
    "power_electronics_seh": (
        "power_electronics",
        {"i_p": (100e-6, 50.0, None)},
        {"topology": 2},
        ["v_p", "v_rect", "i_bridge", "e_harvested", "e_load", "e_dissipated"],
        0.1,
    ),
    # The bump stops (10 mm of free travel) are hit in compression and rebound.
    "suspension_bump_stop": (
        "suspension",
        {"y_road": (0.05, 1.5, "y_road_dot")},
        {"k_bump": 1e5, "bump_gap": 0.01},
        ["z_s", "z_u", "v_s", "v_u", "defl", "f_bump", "f_spring_damper", "e_dissipated"],
        2.0,
    ),
    # The lever's play (2 mm) is crossed at each reversal of the travel.
    "bldc_actuator_backlash": (
        "bldc_actuator",
        {"travel": (0.02, 1.7, "travel_dot")},
        {"r_set": 0.1, "backlash": 2e-3},
        ["i_a", "i_b", "f_act", "gap", "e_regen", "e_copper", "e_mech"],
        1.0,
    ),
    # Every sample is a time event (1 ms); mode = active (2): the command follows the inputs.
    "controller_sampling": (
        "controller",
        {"v1": (0.3, 2.0, None), "travel": (0.02, 1.7, "travel_dot")},
        {"mode": 2},
        ["f_cmd", "r_set"],
        0.2,
    ),
}


def switched(case: str, cs: dict) -> str | None:
    """Why the run did not switch, or None when it did (read off the CS run,
    which the ME run is then compared with)."""
    if case == "power_electronics_seh":
        on = cs["i_bridge"] > 0
        return None if on.any() and (~on).any() else f"the bridge conducted at {on.sum()} of {on.size} points"
    if case == "suspension_bump_stop":
        hit = cs["f_bump"] != 0
        both = (cs["f_bump"] > 0).any() and (cs["f_bump"] < 0).any()
        return None if both and (~hit).any() else "the bump stop was not hit on both sides and left again"
    if case == "bldc_actuator_backlash":
        wall = np.abs(np.abs(cs["gap"]) - 1e-3) < 1e-9
        return None if wall.any() and (~wall).any() else "the lever did not both rest on a wall and cross the play"
    if case == "controller_sampling":
        # The inputs change at each stair, and so, one sample later, the command.
        changes = np.count_nonzero(np.diff(cs["f_cmd"]))
        stairs = (cs["f_cmd"].size - 1) // HOLD
        return None if changes >= 0.9 * stairs else f"f_cmd changed {changes} times in {stairs} stairs"
    raise KeyError(case)


@pytest.mark.parametrize("case", sorted(SWITCHING))
def test_model_exchange_switches_as_co_simulation(case):
    unit, spec, starts, names, stop = SWITCHING[case]
    diff, peak, allowed, me, cs = compare(fmu_file(unit), starts, spec, names=names, stop=stop)
    why = switched(case, cs)
    assert why is None, f"{case}: {why}"
    # The same switch in the ME run, at the same points.
    me_cs = {n: np.interp(cs["time"], me["time"], me[n].astype(float)) for n in names}
    assert switched(case, me_cs) is None, f"{case}, Model Exchange: {switched(case, me_cs)}"
    assert_agree(diff, peak, allowed)


def test_the_series_stack_refuses_model_exchange():
    """piezo_stack's series mount has no meaning without communication steps
    (its README): Model Exchange refuses it at fmi2ExitInitializationMode.
    The log is read through conftest's one process-wide logger: a callback
    of the test's own, left to fmpy's logger proxy, crashed a later test's
    FMU message once it was garbage collected."""
    from fmpy.fmi2 import FMU2Model

    path = fmu_file("piezo_stack")
    md = model_description(path)
    cap = LogCapture(unique_instance_name("series-me"))
    fmu = FMU2Model(
        guid=md.guid,
        unzipDirectory=extracted(path),
        modelIdentifier=md.modelExchange.modelIdentifier,
        instanceName=cap.instance_name,
    )
    fmu.instantiate(callbacks=cap.callbacks)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        with pytest.raises(Exception):
            fmu.exitInitializationMode()
    finally:
        fmu.freeInstance()
    text = cap.text()
    assert "fmi2ExitInitializationMode: these parameters cannot run as Model Exchange: mount = series" in text, text


# The event indicators each unit declares (its README, "Model Exchange").
INDICATORS = {"power_electronics": 6, "suspension": 4, "bldc_actuator": 7}


def test_the_archive_offers_both_kinds_and_validates(dist_fmu):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(dist_fmu)) == []
    md = read_model_description(str(dist_fmu))
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == dist_fmu.stem
    assert md.numberOfEventIndicators == INDICATORS.get(dist_fmu.stem, 0)
    assert md.modelExchange.canGetAndSetFMUstate and md.modelExchange.canSerializeFMUstate
    # fmi2CompletedIntegratorStep moves the indicators' reference signs: a master must call it.
    assert md.modelExchange.needsCompletedIntegratorStep
