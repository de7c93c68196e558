"""Every item of every mode switch takes effect in fmpy, libcosim and Ecos as
in the harness (docs/interfaces.md, "Mode switches").

A switch is an Integer parameter (its items in a `<Mode>` annotation): each
unit runs alone, its inputs held at values that exercise it, once per item of
one switch (the others at their defaults), in four masters: the harness
(`harness run UNIT.fmu --set switch=ITEM`, the item by name), fmpy
(`simulate_fmu`, start value by number), libcosim (libcosimpy's initial
value by name; it could not set the Enumeration these switches were) and Ecos
(a parameter set; it warned and left an Enumeration at its default). For one
FMU alone with held inputs the four call the same FMI functions at the same
times, so every Real output's series agrees to 1e-9 of its scale (plus
1e-12 in its SI unit); and every
item but the default changes at least one output by more than 1e-3 of its
scale in the harness, so agreeing also means the switch was honoured.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import TESTS, fmu_file, simulate_fmpy, simulate_libcosim, variables
from modes import all_modes

ROOT = TESTS.parent
HARNESS = ROOT / "target" / "release" / "harness"

# Per unit: step, stop and the inputs held (start values) that make every
# item of its switches show in an output. The road's step puts no grid point
# on the bump's end (0.2 s) or the table's ramp: Ecos adds up its time
# (0.2 arrives as 0.20000000000000015, past the bump), the others do not.
UNITS = {
    "road": (7e-4, 0.7, {}),
    "piezo_beam": (1e-4, 0.03, {"a_base": 5.0}),
    "piezo_stack": (1e-4, 0.01, {"f_load": 50.0, "defl": 1e-5, "defl_dot": 0.01, "f_static": 100.0}),
    "power_electronics": (1e-5, 0.003, {"i_p": 1e-4}),
    "controller": (1e-3, 0.05, {"v1": 0.1, "travel": 0.01, "travel_dot": 0.05}),
}


def _cases():
    out = []
    for unit in UNITS:
        path = fmu_file(unit)
        for switch, items in all_modes(path).items():
            for item in items:
                out.append(pytest.param(unit, switch, item, id=f"{unit}.{switch}={item}"))
    return out


def _real_outputs(path: Path) -> list[str]:
    return [v.name for v in variables(path, "output") if v.type == "Real"]


@pytest.fixture(scope="module")
def table(tmp_path_factory) -> Path:
    """A road table (profile = table): a 2 cm step at 0.1 s, ramped over 10 ms."""
    p = tmp_path_factory.mktemp("modes") / "table.csv"
    p.write_text("time,y\n0,0\n0.1,0\n0.11,0.02\n1,0.02\n")
    return p


def _starts(unit: str, switch: str, value, table: Path) -> dict:
    starts = dict(UNITS[unit][2])
    starts[switch] = value
    if unit == "road" and switch == "profile" and value in ("table", all_modes(fmu_file("road"))["profile"]["table"]):
        starts["table_file"] = str(table)
    return starts


def _on_grid(time: np.ndarray, values: np.ndarray, step: float, n: int) -> np.ndarray:
    """Values at steps 1..n (the step index from the time), NaN where missing."""
    out = np.full(n, np.nan)
    k = np.rint(np.asarray(time) / step).astype(int)
    ok = (k >= 1) & (k <= n)
    out[k[ok] - 1] = np.asarray(values, dtype=float)[ok]
    return out


_HARNESS_RUNS: dict = {}


def _harness(unit: str, switch: str, item: str, table: Path, tmp: Path) -> dict[str, np.ndarray]:
    key = (unit, switch, item)
    if key in _HARNESS_RUNS:
        return _HARNESS_RUNS[key]
    step, stop, _ = UNITS[unit]
    n = round(stop / step)
    out = tmp / f"h_{unit}_{switch}_{item}"
    sets = [f"{k}={v}" for k, v in _starts(unit, switch, item, table).items()]
    args = [str(HARNESS), "run", str(fmu_file(unit)), "--out", str(out), "--stop", repr(stop), "--step", repr(step)]
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(args)}\n{r.stdout}\n{r.stderr}"
    with open(out / "results.csv") as f:
        rows = list(csv.reader(f))
    # One FMU alone: the columns are its variables' names, as fmusim writes them.
    header = rows[0]
    data = np.array([[float(x) for x in row] for row in rows[1:]])
    result = {name: _on_grid(data[:, 0], data[:, i], step, n) for i, name in enumerate(header) if i}
    _HARNESS_RUNS[key] = result
    return result


def _ecos(unit: str, starts: dict, step: float, stop: float, record: list[str], tmp: Path) -> dict[str, np.ndarray]:
    out = tmp / "ecos.npz"
    spec = json.dumps({"set": starts, "record": record})
    r = subprocess.run(
        [sys.executable, str(TESTS / "ssp_run.py"), "ecos-fmu", str(fmu_file(unit)), repr(step), repr(stop), spec, str(out)],
        capture_output=True,
        text=True,
        cwd=TESTS,
    )
    assert r.returncode == 0, f"Ecos run of {unit} {starts} failed:\n{r.stderr[-3000:]}"
    with np.load(out) as d:
        return {k: d[k] for k in d.files}


@pytest.mark.parametrize("unit,switch,item", _cases())
def test_each_mode_takes_effect_in_every_master(unit, switch, item, table, tmp_path):
    path = fmu_file(unit)
    step, stop, _ = UNITS[unit]
    n = round(stop / step)
    items = all_modes(path)[switch]
    value = items[item]
    record = _real_outputs(path)
    ours = _harness(unit, switch, item, table, tmp_path)

    # The switch matters: an item other than the default moves an output.
    default = next(name for name, v in items.items() if v == int(next(
        x.start for x in variables(path) if x.name == switch)))
    if item != default:
        base = _harness(unit, switch, default, table, tmp_path)
        moved = max(
            np.nanmax(np.abs(ours[v] - base[v])) / max(np.nanmax(np.abs(base[v])), np.nanmax(np.abs(ours[v])), 1e-300)
            for v in record
        )
        assert moved > 1e-3, f"{unit}.{switch}={item} changes no output against {default} in the harness"

    starts = _starts(unit, switch, value, table)
    fm = simulate_fmpy(path, step=step, stop_time=stop, start_values=starts, output=record)
    lc = simulate_libcosim(path, step=step, stop_time=stop, start_values=starts)
    ec = _ecos(unit, starts, step, stop, record, tmp_path)
    for master, time, get in [
        ("fmpy", fm["time"], lambda v: fm[v]),
        ("libcosim", lc["time"], lambda v: lc[v]),
        ("Ecos", ec["time"], lambda v: ec[f"unit.{v}"]),
    ]:
        for v in record:
            theirs = _on_grid(time, get(v), step, n)
            assert not np.isnan(theirs).any(), f"{master}: {v} is missing at some steps"
            # Plus 1e-12 in the output's SI unit: a current that is zero
            # analytically (the stack's i_p under a held force) is rounding,
            # 1e-17 to 1e-15 A, in one master and 0 in another.
            scale = np.nanmax(np.abs(ours[v]))
            worst = np.max(np.abs(theirs - ours[v]))
            assert worst <= 1e-9 * scale + 1e-12, (
                f"{master}: {unit}.{switch}={item} ({value}): {v} differs from the harness by {worst:.3e} (its scale {scale:.3e})"
            )
