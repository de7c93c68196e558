"""The FMI 3.0 archives (dist/fmi3/<unit>.fmu) against the FMI 2.0 ones.

For every unit:
- fmpy's validation of the FMI 3.0 archive finds no problem;
- fmpy runs FMI 3.0 Co-Simulation and FMI 3.0 Model Exchange (its CVode) on
  the default experiment, with every Real input driven by a signal, and both
  agree with fmpy's run of the FMI 2.0 Co-Simulation archive (dist/<unit>.fmu);
- the Terminals name variables of the FMI 3.0 description, one per power bond.

The inputs are staircases that change on communication points only (every
HOLD steps). fmpy applies a Co-Simulation input at the start of each step
and holds it; for Model Exchange a step change of the table is an input event
(fmpy stops there and applies the new value). So the three runs see the very
same inputs, and what differs is only the integration:

- FMI 3.0 CS against FMI 2.0 CS: the same binary, the same state machine and
  integrator, called through another API. They must agree to round-off:
  CS_TOL = 1e-12 relative to each output's range.
- FMI 3.0 ME against FMI 2.0 CS: CVode (fmpy's, relative tolerance
  ME_RTOL) against the unit's own integrator (its `rel_tol`, 1e-8 or 1e-7).
  Both control the local error per step to ~1e-8 of the state; over a run of
  10^3-10^4 steps the global errors add to at most ~1e-5 of the range. The
  bound ME_TOL = 1e-4 of each output's range (plus an absolute floor for
  outputs that stay at zero) leaves room for event instants located by two
  different root finders (a switching output jumps at slightly different
  times, and the comparison samples the grid around it).
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import DIST

UNITS = [
    "bldc_actuator",
    "controller",
    "full_vehicle",
    "piezo_beam",
    "piezo_stack",
    "power_electronics",
    "road",
    "seat",
    "suspension",
]

HOLD = 10  # communication steps per stair of the input signal
CS_TOL = 1e-12
ME_RTOL = 1e-9
ME_TOL = 1e-4

# Start values by item name. piezo_stack's series mount differentiates its
# force over each communication step and refuses Model Exchange
# (Model::model_exchange_refusal): its parallel mount is compared instead.
STARTS = {"piezo_stack": {"mount": "parallel"}}

# Amplitude of the staircase by unit of the input, about its start value
# (inputs with a non-zero start swing by half of it instead).
AMPLITUDE = {"m": 0.003, "m/s": 0.03, "m/s2": 2.0, "N": 40.0, "V": 1.0, "A": 2e-6}
# Inputs driven about another centre: (centre, amplitude). The actuator's
# braking resistance at its start (1 MOhm, open) would leave its currents at
# zero; 0.1 +- 0.05 Ohm brakes.
CENTRE = {"r_set": (0.1, 0.05)}


def fmi2_file(unit: str):
    path = DIST / f"{unit}.fmu"
    if not path.is_file():
        pytest.fail(f"{path} is missing: `cargo run --release -p fmu-pack -- --out dist {unit}`", pytrace=False)
    return path


def fmi3_file(unit: str):
    path = DIST / "fmi3" / f"{unit}.fmu"
    if not path.is_file():
        pytest.fail(f"{path} is missing: `cargo run --release -p fmu-pack -- --out dist {unit}`", pytrace=False)
    return path


def unit_of(variable) -> str | None:
    if variable.unit:
        return variable.unit
    if variable.declaredType is not None:
        return variable.declaredType.unit
    return None


def input_signal(md):
    """A staircase for every Real input (None for a unit without one), and the stair times."""
    de = md.defaultExperiment
    stop, h = float(de.stopTime), float(de.stepSize)
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type in ("Real", "Float64")]
    if not inputs:
        return None, []
    n_steps = int(round(stop / h))
    stairs = np.arange(0, n_steps, HOLD) * h
    # Each stair twice: the value before and after the step, at the same time.
    times = np.repeat(stairs, 2)[1:]
    times = np.append(times, stop)
    rows = [("time", np.float64)] + [(v.name, np.float64) for v in inputs]
    signal = np.zeros(len(times), dtype=rows)
    signal["time"] = times
    for k, v in enumerate(inputs):
        start = float(v.start or 0.0)
        amplitude = 0.5 * abs(start) if start != 0.0 else AMPLITUDE[unit_of(v)]
        start, amplitude = CENTRE.get(v.name, (start, amplitude))
        f = (2.0 + 0.37 * k) / stop
        values = start + amplitude * np.sin(2 * np.pi * f * stairs + 0.7 * k)
        # stair i holds values[i] from stairs[i] to stairs[i+1]
        held = np.repeat(values, 2)[:-1]
        held = np.append(held, values[-1])
        signal[v.name] = held
    return signal, stairs


def start_values(unit, md3) -> dict:
    """STARTS[unit] with item names as the items' numbers (the same in the
    FMI 2.0 Integer and the FMI 3.0 Enumeration)."""
    out = {}
    for name, item in STARTS.get(unit, {}).items():
        var = next(v for v in md3.modelVariables if v.name == name)
        items = var.declaredType.items
        out[name] = next(int(i.value) for i in items if i.name == item)
    return out


def run(path, fmi_type, md, signal, starts):
    from fmpy import simulate_fmu

    de = md.defaultExperiment
    h = float(de.stepSize)
    kwargs = dict(
        fmi_type=fmi_type,
        input=signal,
        output_interval=h,
        stop_time=float(de.stopTime),
        start_values=starts,
    )
    if fmi_type == "ModelExchange":
        kwargs.update(solver="CVode", relative_tolerance=ME_RTOL)
    else:
        kwargs.update(step_size=h)
    return simulate_fmu(str(path), **kwargs)


def real_outputs(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "output" and v.type in ("Real", "Float64")]


def on_grid(result, times, name):
    """The result's values at `times`; where the result has two rows at one
    time (an event), the first (the left limit, as a CS step ends)."""
    t = result["time"]
    idx = np.searchsorted(t, times - 1e-12, side="left")
    idx = np.clip(idx, 0, len(t) - 1)
    if not np.allclose(t[idx], times, rtol=0, atol=1e-9):
        bad = np.flatnonzero(~np.isclose(t[idx], times, rtol=0, atol=1e-9))[:3]
        raise AssertionError(f"{name}: no sample at t = {times[bad]} (have {t[idx][bad]})")
    return result[name][idx]


@pytest.fixture(scope="module")
def runs():
    """unit -> (md2, md3, cs2, cs3, me3, stairs): each unit simulated once for all tests."""
    from fmpy import read_model_description

    cache = {}

    def get(unit):
        if unit not in cache:
            p2, p3 = fmi2_file(unit), fmi3_file(unit)
            md2, md3 = read_model_description(str(p2)), read_model_description(str(p3))
            signal, stairs = input_signal(md2)
            starts = start_values(unit, md3)
            cs2 = run(p2, "CoSimulation", md2, signal, starts)
            cs3 = run(p3, "CoSimulation", md3, signal, starts)
            me3 = run(p3, "ModelExchange", md3, signal, starts)
            cache[unit] = (md2, md3, cs2, cs3, me3, stairs)
        return cache[unit]

    return get


@pytest.mark.parametrize("unit", UNITS)
def test_fmpy_validates_the_fmi3_archive(unit):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(fmi3_file(unit)))
    assert problems == [], "\n".join(problems)


@pytest.mark.parametrize("unit", UNITS)
def test_fmi3_describes_the_fmi2_variables(unit):
    """Same variables, same order, Enumerations where 2.0 has mode Integers,
    unique value references, both interfaces, the three platforms."""
    from fmpy import read_model_description

    md2 = read_model_description(str(fmi2_file(unit)))
    md3 = read_model_description(str(fmi3_file(unit)))
    assert md3.fmiVersion == "3.0"
    assert md3.instantiationToken == md2.guid
    assert md3.coSimulation is not None and md3.modelExchange is not None
    v2 = [v.name for v in md2.modelVariables]
    v3 = [v.name for v in md3.modelVariables]
    assert v3[0] == "time" and v3[1 : 1 + len(v2)] == v2
    assert len({v.valueReference for v in md3.modelVariables}) == len(md3.modelVariables)
    assert len(md3.derivatives) == len(md2.derivatives)
    with zipfile.ZipFile(fmi3_file(unit)) as z:
        names = set(z.namelist())
    ident = md3.coSimulation.modelIdentifier
    for platform, ext in (("x86_64-linux", "so"), ("x86_64-windows", "dll"), ("aarch64-linux", "so")):
        assert f"binaries/{platform}/{ident}.{ext}" in names, sorted(names)


@pytest.mark.parametrize("unit", UNITS)
def test_fmi3_cosimulation_equals_fmi2(unit, runs):
    md2, md3, cs2, cs3, _, _ = runs(unit)
    outs = real_outputs(md2)
    assert outs
    assert len(cs2) == len(cs3)
    np.testing.assert_array_equal(cs2["time"], cs3["time"])
    moved = 0
    for name in outs:
        a, b = cs2[name], cs3[name]
        scale = max(np.ptp(a), np.max(np.abs(a)), 1e-300)
        err = np.max(np.abs(a - b)) / scale
        assert err <= CS_TOL, f"{unit}.{name}: FMI 3.0 CS differs from FMI 2.0 CS by {err:.3g} of its range"
        moved += np.ptp(a) > 0
    # The inputs drive the unit: its outputs are not all constant.
    assert moved > 0, f"{unit}: no output moved"


@pytest.mark.parametrize("unit", UNITS)
def test_fmi3_model_exchange_agrees_with_fmi2_cosimulation(unit, runs):
    md2, md3, cs2, _, me3, stairs = runs(unit)
    t = cs2["time"]
    # Leave out the stair instants (an output with feedthrough jumps there)
    # and the start.
    keep = np.ones(len(t), bool)
    keep[0] = False
    if len(stairs):
        keep &= np.min(np.abs(t[:, None] - stairs[None, :]), axis=1) > 1e-9
    worst = (0.0, "")
    for name in real_outputs(md2):
        a = cs2[name][keep]
        b = on_grid(me3, t[keep], name)
        scale = max(np.ptp(cs2[name]), np.max(np.abs(cs2[name])), 1e-300)
        err = np.max(np.abs(a - b)) / scale
        worst = max(worst, (err, name))
        assert err <= ME_TOL, f"{unit}.{name}: FMI 3.0 ME (CVode) differs from FMI 2.0 CS by {err:.3g} of its range"
    print(f"{unit}: largest ME-CS difference {worst[0]:.3g} of the range ({worst[1]})")


@pytest.mark.parametrize("unit", UNITS)
def test_terminals_are_the_power_bonds(unit):
    """Each Terminal's members are variables of the description, named by
    quantity; a unit with a power bond has one, the controller (signals
    only) none."""
    from fmpy import read_model_description

    path = fmi3_file(unit)
    md3 = read_model_description(str(path))
    names = {v.name: v for v in md3.modelVariables}
    with zipfile.ZipFile(path) as z:
        have = "terminalsAndIcons/terminalsAndIcons.xml" in z.namelist()
        if unit == "controller":
            assert not have
            return
        assert have
        root = ET.fromstring(z.read("terminalsAndIcons/terminalsAndIcons.xml"))
    assert root.tag == "fmiTerminalsAndIcons" and root.get("fmiVersion") == "3.0"
    terminals = root.findall("Terminals/Terminal")
    assert terminals
    quantities = {"force", "velocity", "acceleration", "displacement", "voltage", "current"}
    for t in terminals:
        members = t.findall("TerminalMemberVariable")
        assert members, t.get("name")
        for m in members:
            v = names.get(m.get("variableName"))
            assert v is not None, f"{t.get('name')}: {m.get('variableName')} is no variable"
            assert v.causality in ("input", "output"), (t.get("name"), v.name, v.causality)
            assert m.get("memberName") in quantities and m.get("variableKind") == "signal"
        # A power bond carries an effort and a flow (or a motion source its motion).
        kinds = {m.get("memberName") for m in members}
        assert kinds & {"force", "voltage", "velocity", "displacement"}, t.get("name")


@pytest.mark.parametrize("kind", ["fmi2", "fmi3"])
def test_a_relative_table_file_is_read_from_the_fmus_resources(kind, tmp_path):
    """The road with a table packed into its resources/ and table_file the
    bare name: fmpy hands the FMU its resources folder (fmuResourceLocation,
    resourcePath), where the road opens it; y follows the table's rows. A
    name the folder lacks fails initialization naming the file and the folder."""
    from fmpy import extract, simulate_fmu

    # Unpacked here (simulate_fmu takes the folder): the run's cwd is not it.
    unzipped = Path(extract(str(DIST / "fmi3" / "road.fmu" if kind == "fmi3" else DIST / "road.fmu"),
                            unzipdir=str(tmp_path / "road")))
    (unzipped / "resources").mkdir(exist_ok=True)
    (unzipped / "resources" / "steps.csv").write_text("time,y\n0,0\n1,0.02\n2,0.02\n")
    r = simulate_fmu(str(unzipped), start_values={"profile": 7, "table_file": "steps.csv"}, stop_time=2.0,
                     output_interval=1.0, output=["y"])
    # The clamped spline passes through its rows.
    np.testing.assert_allclose(r["y"], [0.0, 0.02, 0.02], rtol=0, atol=1e-15)
    # The failing run reads the log through a logger of its own, so it runs in
    # a process of its own: in this one, fmpy's logger proxy would keep the
    # callback after simulate_fmu returns, and the next FMU that logs would
    # jump into a freed Python callback (conftest's LogCapture explains).
    out = subprocess.run([sys.executable, "-c", _MISSING_TABLE_RUN, str(unzipped)], capture_output=True, text=True,
                         timeout=300)
    raised = [line for line in out.stdout.splitlines() if line.startswith("simulate_fmu raised:")]
    assert raised and "failed" in raised[0], (out.stdout, out.stderr)
    assert "table_file 'missing.csv', looked for in this FMU's resources folder" in out.stdout, out.stdout


_MISSING_TABLE_RUN = """
import os, sys
from fmpy import simulate_fmu
messages = []
def logger(*args):
    messages.append(" ".join(a.decode() if isinstance(a, bytes) else str(a) for a in args))
try:
    simulate_fmu(sys.argv[1], start_values={"profile": 7, "table_file": "missing.csv"}, stop_time=1.0, logger=logger)
    print("simulate_fmu returned")
except Exception as e:
    print("simulate_fmu raised:", e)
print("\\n".join(messages))
sys.stdout.flush()
os._exit(0)
"""
