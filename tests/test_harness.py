"""The harness against a second master: a Python Jacobi master stepping the
same FMUs with fmpy, with the algorithm the harness documents (master.rs):
same numbers in, same numbers out. Also: the energy ledger closes, the
co-simulation stays near the in-process reference, a swap changes only the
swapped instance, and bad scenarios are refused with the file and entry.
And the calibrated FMUs: re-packaged by `harness repack` or by `harness
diagnose`, they carry their start values into fmpy."""

import csv
import json
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import simulate_fmpy
from pymaster import python_jacobi

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"
SCENARIOS = ROOT / "scenarios"


def harness(*args, check=True):
    if not HARNESS.exists():
        pytest.fail(f"{HARNESS} is missing: run `make fmus` (it builds the harness too)")
    r = subprocess.run([str(HARNESS), *map(str, args)], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"harness {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def column_names(path):
    """The header of a results.csv: `time`, then the variables' names
    (docs/architecture.md), no units."""
    with open(path) as f:
        return f.readline().rstrip("\n").split(",")


def read_results(path):
    """results.csv as a structured array with a field per variable name."""
    return np.genfromtxt(path, delimiter=",", names=column_names(path), skip_header=1, deletechars="", dtype=float)


def declared_units(names):
    """The unit fmpy reads from dist/<instance>.fmu for each `instance.variable`
    (None where the variable has none); `time` in s."""
    from fmpy import read_model_description

    mds = {}
    units = {}
    for name in names:
        if name == "time":
            units[name] = "s"
            continue
        inst, var = name.split(".", 1)
        if inst not in mds:
            mds[inst] = {v.name: v for v in read_model_description(ROOT / "dist" / f"{inst}.fmu").modelVariables}
        v = mds[inst][var]
        units[name] = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
    return units


@pytest.mark.parametrize("scenario,stop", [("speed_bump", 0.4), ("speed_bump_storage", 0.5), ("seat_passive", 1.0)])
def test_harness_jacobi_matches_a_python_master(tmp_path, scenario, stop):
    path = SCENARIOS / f"{scenario}.toml"
    step = tomllib.loads(path.read_text())["experiment"]["step"]
    harness("run", path, "--algorithm", "jacobi", "--stop", stop, "--out", tmp_path)
    order = json.loads((tmp_path / "summary.json").read_text())["order"]
    columns, times, rows = python_jacobi(path, stop, step, order)
    ours = read_results(tmp_path / "results.csv")
    assert len(ours) == len(times), f"{len(ours)} rows vs {len(times)}"
    np.testing.assert_allclose(ours["time"], times, rtol=0, atol=1e-12)
    # A passive seat's actuator has its phases open and carries no current:
    # its force and energies are exactly 0 in both runs (bldc_actuator's
    # closed-form electrical step; they moved by rounding only, about 1e-10 N,
    # while Dormand-Prince stepped the open phases). The other signals move.
    zero = [c for c in columns if scenario == "seat_passive" and c.startswith("bldc_actuator.")]
    moving = 0
    for k, c in enumerate(columns):
        a, b = ours[c], rows[:, k]
        scale = max(np.max(np.abs(b)), 1e-300)
        err = np.max(np.abs(a - b)) / scale
        assert err <= 1e-9, f"{scenario}: {c} differs by {err:.3e} (relative to its largest value)"
        if c in zero:
            assert np.all(a == 0) and np.all(b == 0), f"{scenario}: {c} is not 0 with the phases open"
        else:
            moving += np.ptp(b) > 0
    # Most signals must move, or agreeing would prove nothing (a passive seat
    # regenerates nothing: such a column may stay at zero).
    others = len(columns) - len(zero)
    assert moving >= 0.75 * others, f"only {moving} of {others} columns change over the run"


def test_energy_ledger_closes_and_bonds_balance(tmp_path):
    harness("run", SCENARIOS / "speed_bump.toml", "--out", tmp_path)
    s = json.loads((tmp_path / "summary.json").read_text())
    injected_total = sum(l["injected"] for l in s["ledger"])
    assert injected_total > 0
    for l in s["ledger"]:
        assert abs(l["defect"]) <= 1e-3 * max(abs(l["injected"]), 1e-12) + 1e-9, l
    # The bonds: what one side gave, the other received, up to the coupling defect.
    for b in s["bonds"]:
        assert b["carried"] > 0, b
        assert abs(b["defect"]) <= 0.05 * b["carried"], b


def test_results_csv_has_plain_names_and_its_units_beside_it(tmp_path):
    """The header is `time`, then `instance.variable` (no unit: fmpy's
    read_csv then names the fields so, and r['suspension.z_u'] reads the
    column); the units are those fmpy reads from each FMU's
    modelDescription.xml (none for a variable without one), in
    results.units.csv (`column,unit`, a row per column in the CSV's order,
    empty where none) and in summary.json's `units` (same order, null where
    none). fmpy.util.read_csv reads the file to the same numbers; every
    number is written as short as Python's repr of the same float, or
    shorter (the exponent form where it is the shorter one), and reads back
    to it."""
    from fmpy.util import read_csv

    for reference in [False, True]:
        out = tmp_path / ("ref" if reference else "cosim")
        harness("run", SCENARIOS / "speed_bump_storage.toml", "--stop", 0.3, *(["--reference"] if reference else []), "--out", out)
        path = out / "results.csv"
        with open(path) as f:
            header = f.readline().rstrip("\n").split(",")
            cells = [line.rstrip("\n").split(",") for line in f]
        assert header[0] == "time"
        for h in header[1:]:
            assert re.fullmatch(r"[a-z_0-9]+\.[A-Za-z_0-9.()\[\]]+", h) and " " not in h, f"header cell {h!r}"
        declared = declared_units(header)
        with open(out / "results.units.csv", newline="") as f:
            sidecar = list(csv.reader(f))
        assert sidecar[0] == ["column", "unit"]
        assert [r[0] for r in sidecar[1:]] == header, "results.units.csv: not the columns of results.csv in order"
        for name, unit in sidecar[1:]:
            assert unit == (declared[name] or ""), f"results.units.csv: {name} in {unit!r}; the model description says {declared[name]!r}"
        summary = json.loads((out / "summary.json").read_text(), object_pairs_hook=list)
        units = dict(summary)["units"]
        assert [k for k, _ in units] == header, "summary.json units: not the columns of results.csv in order"
        assert dict(units) == declared
        # The bundled units give every Real a unit; Booleans have none.
        with_unit = sum(u is not None for u in declared.values())
        assert with_unit >= 8, f"units missing: {declared}"
        assert any(u is None for u in declared.values()), "no column without a unit: the empty case is not tested"
        fm = read_csv(path)
        ours = read_results(path)
        assert list(fm.dtype.names) == header
        assert np.ptp(fm["suspension.z_u"]) > 0
        for h in header:
            np.testing.assert_array_equal(fm[h], ours[h])
        for row in cells:
            for c in row:
                x = float(c)
                assert len(c) <= len(repr(x)), f"{c!r} is longer than {x!r}"
                assert float(repr(x)) == x


def test_results_parquet_holds_the_csv_columns_with_their_units(tmp_path):
    """`--format csv,parquet`: results.parquet, read by pyarrow, has the
    columns of results.csv in its order, the same values to the bit (the CSV
    read by numpy), and each field's metadata `unit` is the unit fmpy reads
    from the model description (no key where there is none; time in s).
    `--format parquet` alone: the same file, and no results.csv left. One
    FMU alone: the plain variable names, and a run of 70,001 rows in row
    groups of 65,536."""
    import pyarrow.parquet as pq
    from fmpy import read_model_description

    def check(out, declared_of):
        table = pq.read_table(out / "results.parquet")
        header = column_names(out / "results.csv")
        assert table.column_names == header
        ours = read_results(out / "results.csv")
        declared = declared_of(header)
        for name in header:
            field = table.schema.field(name)
            assert str(field.type) == "double", f"{name}: {field.type}"
            values = table.column(name).to_numpy()
            np.testing.assert_array_equal(values, ours[name], err_msg=name)
            meta = field.metadata or {}
            unit = meta.get(b"unit", b"").decode() or None
            assert unit == declared[name], f"results.parquet: {name} in {unit!r}; the model description says {declared[name]!r}"
        assert sum(u is not None for u in declared.values()) >= 2
        return table

    both, alone = tmp_path / "both", tmp_path / "alone"
    harness("run", SCENARIOS / "speed_bump_storage.toml", "--stop", 0.3, "--format", "csv,parquet", "--out", both)
    table = check(both, declared_units)
    assert np.ptp(table.column("suspension.z_u").to_numpy()) > 0
    harness("run", SCENARIOS / "speed_bump_storage.toml", "--stop", 0.3, "--format", "parquet", "--out", alone)
    assert not (alone / "results.csv").exists()
    assert pq.read_table(alone / "results.parquet").equals(table)

    road = ROOT / "dist" / "road.fmu"
    md = {v.name: v for v in read_model_description(road).modelVariables}

    def road_units(names):
        return {n: "s" if n == "time" else md[n].unit or (md[n].declaredType.unit if md[n].declaredType else None) for n in names}

    single = tmp_path / "road"
    harness("run", road, "--stop", 7, "--step", 1e-4, "--format", "csv,parquet", "--out", single)
    table = check(single, road_units)
    assert table.num_rows == 70_001
    assert pq.ParquetFile(single / "results.parquet").metadata.num_row_groups == 2


def test_cosimulation_stays_near_the_in_process_reference(tmp_path):
    path = SCENARIOS / "speed_bump.toml"
    tol = tomllib.loads(path.read_text())["experiment"]["reference_tolerance"]
    harness("run", path, "--stop", 1.0, "--out", tmp_path / "cosim")
    harness("run", path, "--stop", 1.0, "--reference", "--out", tmp_path / "ref")
    a = read_results(tmp_path / "cosim" / "results.csv")
    b = read_results(tmp_path / "ref" / "results.csv")
    np.testing.assert_allclose(a["time"], b["time"], atol=1e-12)
    for c in ["suspension.z_s", "suspension.z_u", "power_electronics.v_p"]:
        err = np.sqrt(np.mean((a[c] - b[c]) ** 2)) / np.sqrt(np.mean(b[c] ** 2))
        assert err < tol, f"{c}: co-simulation vs reference relative RMS {err:.3e} > {tol}"


def test_the_reference_starts_the_seat_from_its_connected_inputs(tmp_path):
    """The seat starts at rest relative to the floor, springs relaxed
    (fmus/seat/README.md): every mass at the floor's x_floor and v_floor as
    connected at the start. seat_passive's band-random floor starts at
    y = -49 mm, 0.146 m/s: the reference must start there (travel 0, v1 =
    road.y_dot) as the co-simulation does. Before, it initialized the seat
    with its inputs at their defaults (0): travel 49 mm at t = 0, decaying
    over about 1 s, and a travel peak to peak of 65 mm against 34 mm over 60 s."""
    path = SCENARIOS / "seat_passive.toml"
    record = "road.y,road.y_dot,seat.v1,seat.travel"
    harness("run", path, "--stop", 2.0, "--record", record, "--out", tmp_path / "cosim")
    harness("run", path, "--stop", 2.0, "--reference", "--record", record, "--out", tmp_path / "ref")
    a = read_results(tmp_path / "cosim" / "results.csv")
    b = read_results(tmp_path / "ref" / "results.csv")
    assert abs(b["road.y"][0]) > 0.01, "the floor must start away from 0, or this proves nothing"
    assert abs(b["seat.travel"][0]) < 1e-12, f"reference travel at t = 0: {b['seat.travel'][0]} m"
    assert abs(b["seat.v1"][0] - b["road.y_dot"][0]) < 1e-12
    for c in ["seat.travel", "seat.v1"]:
        err = np.sqrt(np.mean((a[c] - b[c]) ** 2)) / np.sqrt(np.mean(b[c] ** 2))
        assert err < 1e-2, f"{c}: co-simulation vs reference relative RMS {err:.3e}"


def test_the_reference_runs_the_full_vehicle_with_series_stacks(tmp_path):
    """full_vehicle_stack's series stacks compute their current per
    communication step (piezo_stack refuses Model Exchange for it); the
    reference holds their outputs between its communication points. Before,
    it evaluated them at every stage, and did not reach 0.0005 s in a minute.
    Now it runs, and the car agrees with the co-simulation to its coupling
    error: the body and the struts within 1e-3 relative RMS over 0.2 s
    (measured 3e-5 to 1.5e-4), the circuits within 0.1 (0.008 to 0.043)."""
    path = SCENARIOS / "full_vehicle_stack.toml"
    record = "full_vehicle.z_s,full_vehicle.defl_fl,full_vehicle.defl_rr,power_electronics_fl.v_p,power_electronics_rr.v_p,power_electronics_fl.e_harvested"
    harness("run", path, "--stop", 0.2, "--algorithm", "jacobi", "--record", record, "--out", tmp_path / "cosim")
    harness("run", path, "--stop", 0.2, "--reference", "--record", record, "--out", tmp_path / "ref")
    a = read_results(tmp_path / "cosim" / "results.csv")
    b = read_results(tmp_path / "ref" / "results.csv")
    np.testing.assert_allclose(a["time"], b["time"], atol=1e-12)
    for c in record.split(","):
        err = np.sqrt(np.mean((a[c] - b[c]) ** 2)) / np.sqrt(np.mean(b[c] ** 2))
        bound = 1e-3 if c.startswith("full_vehicle.") else 0.1
        assert err < bound, f"{c}: co-simulation vs reference relative RMS {err:.3e} > {bound}"


def test_a_swap_changes_only_the_swapped_instance(tmp_path):
    path = SCENARIOS / "speed_bump.toml"
    copy = tmp_path / "pe_copy.fmu"
    shutil.copy(ROOT / "dist" / "power_electronics.fmu", copy)
    harness("run", path, "--stop", 0.3, "--out", tmp_path / "a")
    harness("run", path, "--stop", 0.3, "--swap", f"power_electronics={copy}", "--out", tmp_path / "b")
    a = (tmp_path / "a" / "results.csv").read_bytes()
    b = (tmp_path / "b" / "results.csv").read_bytes()
    assert a == b, "swapping an instance for an identical FMU changed the results"
    harness("run", path, "--stop", 0.3, "--set", "power_electronics.r_load=22000", "--out", tmp_path / "c")
    c = read_results(tmp_path / "c" / "results.csv")
    base = read_results(tmp_path / "a" / "results.csv")
    assert not np.allclose(c["power_electronics.v_p"], base["power_electronics.v_p"]), "a different load changed nothing"


BAD = {
    "unknown instance": ('"road.y -> nowhere.y_road"', "no instance 'nowhere'"),
    "unknown variable": ('"road.y -> suspension.nothing"', "has no variable 'nothing'"),
    "output to output": ('"road.y -> suspension.z_s"', "a connection goes from an output to an input"),
    "type mismatch": ('"controller.motoring -> suspension.y_road"', "is Boolean but"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_connections_name_the_file_and_entry(tmp_path, case):
    text, message = BAD[case]
    scenario = (SCENARIOS / "speed_bump.toml").read_text().replace('"road.y -> suspension.y_road"', text)
    scenario = scenario.replace('../dist/', str(ROOT / "dist") + "/")
    if "controller" in text:
        scenario = scenario.replace("[instances.suspension]", f'[instances.controller]\nfmu = "{ROOT}/dist/controller.fmu"\n\n[instances.suspension]')
    p = tmp_path / "bad.toml"
    p.write_text(scenario)
    r = harness("run", p, "--out", tmp_path / "out", check=False)
    assert r.returncode == 2, r.stderr
    assert str(p) in r.stderr and "connections[0]" in r.stderr and message in r.stderr, r.stderr


def test_an_input_with_two_sources_is_refused(tmp_path):
    scenario = (SCENARIOS / "speed_bump.toml").read_text().replace('../dist/', str(ROOT / "dist") + "/")
    scenario = scenario.replace('"road.y_dot -> suspension.y_road_dot",', '"road.y_dot -> suspension.y_road_dot",\n    "road.y_ddot -> suspension.y_road_dot",')
    p = tmp_path / "two.toml"
    p.write_text(scenario)
    r = harness("run", p, check=False)
    assert r.returncode == 2 and "already has a source" in r.stderr and "connections[2]" in r.stderr, r.stderr


def test_missing_and_corrupt_fmus_and_syntax_errors(tmp_path):
    scenario = (SCENARIOS / "speed_bump.toml").read_text()
    p = tmp_path / "missing.toml"
    p.write_text(scenario)  # ../dist relative to tmp_path does not exist
    r = harness("run", p, check=False)
    assert r.returncode == 2 and "instances.piezo_beam.fmu" in r.stderr, r.stderr
    corrupt = tmp_path / "corrupt.fmu"
    corrupt.write_bytes(b"not a zip")
    q = tmp_path / "corrupt.toml"
    q.write_text(scenario.replace("../dist/road.fmu", str(corrupt)).replace("../dist/", str(ROOT / "dist") + "/"))
    r = harness("run", q, check=False)
    assert r.returncode == 2 and "instances.road.fmu" in r.stderr and "corrupt.fmu" in r.stderr, r.stderr
    s = tmp_path / "syntax.toml"
    s.write_text("[experiment\nstop = 1\n")
    r = harness("run", s, check=False)
    assert r.returncode == 2 and "line 1" in r.stderr, r.stderr


def test_unknown_enumeration_item_lists_the_items(tmp_path):
    r = harness("run", SCENARIOS / "speed_bump.toml", "--set", "road.profile=cobblestones", check=False)
    assert r.returncode == 2 and "cobblestones" in r.stderr and "iso8608" in r.stderr, r.stderr


def test_compare_sets_designs_side_by_side(tmp_path):
    """harness compare with scenario variants: the stack in series (base), in
    parallel, and a beam per wheel instead. A parallel stack of 2.6e8 N/m locks
    the strut, so its deflection is far below the series mount's."""
    out = tmp_path / "cmp"
    r = harness("compare", SCENARIOS / "full_vehicle_stack.toml",
                "--variant", f"parallel:scenario={SCENARIOS / 'full_vehicle_stack_parallel.toml'}",
                "--variant", f"beam:scenario={SCENARIOS / 'full_vehicle_beam.toml'}", "--out", out)
    data = json.loads((out / "compare.json").read_text())
    assert set(data) == {"base", "parallel", "beam"}
    fig = {k: {f["name"]: f["value"] for f in v} for k, v in data.items()}
    name = "RMS strut deflection fl"
    assert fig["parallel"][name] < 0.01 * fig["base"][name], (fig["parallel"][name], fig["base"][name])
    assert abs(fig["beam"][name] - fig["base"][name]) < 0.05 * fig["base"][name], "a beam barely changes the ride"
    # The beam car has no stack: its column shows no stack force.
    assert "peak stack force fl" not in fig["beam"] and "peak stack force fl" in fig["base"]
    assert "peak stack force fl" in r.stdout


def test_the_seat_transmission_variant_lets_the_brake_regenerate(tmp_path):
    """The documented variant of seat_regenerative (fmus/seat/README.md): the
    motor behind a 10:1 transmission brakes at 786 N.s/m instead of 7.9, so
    the energy it regenerates rises by orders of magnitude and the supply's
    energy falls; the ride (SEAT) does not get worse."""
    out = tmp_path / "cmp"
    harness("compare", SCENARIOS / "seat_regenerative.toml",
            "--variant", "transmission_10_1:bldc_actuator.r_e=0.0045,controller.c_short=786.2", "--out", out)
    data = json.loads((out / "compare.json").read_text())
    fig = {k: {f["name"]: f["value"] for f in v} for k, v in data.items()}
    base, gear = fig["base"], fig["transmission_10_1"]
    assert gear["energy regenerated"] > 100 * base["energy regenerated"], (base, gear)
    assert gear["energy consumed"] < 0.1 * base["energy consumed"], (base, gear)
    assert gear["SEAT (Wd)"] <= base["SEAT (Wd)"], (base, gear)


def test_a_calibrated_fmu_carries_its_start_values_into_fmpy(tmp_path):
    """harness repack: the road re-packaged to start as an ISO 8608 class C
    road runs in fmpy with no start value given, validates, and its
    acceleration has the class's RMS (193 m/s2 at 30 km/h, road README);
    the original starts as the bump (zero acceleration away from it)."""
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu
    out = tmp_path / "road_iso.fmu"
    harness("repack", ROOT / "dist" / "road.fmu", "--set", "profile=iso8608", "--out", out)
    assert validate_fmu(str(out)) == []
    r = simulate_fmu(str(out), stop_time=2.0, output_interval=1e-3)
    rms = float(np.sqrt(np.mean(r["y_ddot"] ** 2)))
    assert 150 < rms < 240, rms
    base = simulate_fmu(str(ROOT / "dist" / "road.fmu"), stop_time=2.0, output_interval=1e-3)
    assert np.max(np.abs(base["y_ddot"][base["time"] > 0.3])) == 0.0
    r = harness("repack", ROOT / "dist" / "road.fmu", "--set", "nonexistent=1", "--out", tmp_path / "x.fmu", check=False)
    assert r.returncode == 2 and "nonexistent" in r.stderr


def test_a_repacked_table_file_travels_in_the_fmu(tmp_path, monkeypatch):
    """harness repack --set table_file=FILE copies FILE into the FMU's
    resources/ and starts the parameter at its bare name: with the file
    removed and fmpy run from another folder, the road still follows the
    table (its clamped cubic spline passes through every row)."""
    from fmpy import simulate_fmu
    made = tmp_path / "made"
    made.mkdir()
    table = made / "ramp.csv"
    rows = [(0.0, 0.0), (0.5, 0.01), (1.0, -0.004), (2.0, 0.0)]
    table.write_text("time,y\n" + "".join(f"{t},{y}\n" for t, y in rows))
    out = tmp_path / "road_table.fmu"
    harness("repack", ROOT / "dist" / "road.fmu", "--set", "profile=table", "--set", f"table_file={table}", "--out", out)
    shutil.rmtree(made)
    with zipfile.ZipFile(out) as z:
        assert z.read("resources/ramp.csv").decode().startswith("time,y")
        assert '<String start="ramp.csv"/>' in z.read("modelDescription.xml").decode()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    r = simulate_fmu(str(out), stop_time=2.0, output_interval=0.25)
    for t, y in rows:
        k = int(np.argmin(np.abs(r["time"] - t)))
        assert abs(r["time"][k] - t) < 1e-12 and abs(r["y"][k] - y) < 1e-12, (t, r["y"][k], y)


@pytest.mark.long
def test_a_diagnosed_effect_travels_to_fmpy_in_the_calibrated_fmu(tmp_path):
    """harness diagnose on a record with a cubic stiffness the scenario does
    not declare writes piezo_beam_calibrated.fmu. In fmpy, with no start value
    given, it behaves as the original FMU with k_cubic set to the fitted
    value, and not as the original without it."""
    from fmpy import read_model_description
    scenario = tmp_path / "beam.toml"
    scenario.write_text((SCENARIOS / "shaker_100hz.toml").read_text().replace("../dist", str(ROOT / "dist")))
    record = tmp_path / "record.csv"
    subprocess.run([sys.executable, str(ROOT / "scripts" / "make_record.py"), "--scenario", str(scenario), "--set", "piezo_beam.k_cubic=1e9",
                    "--stop", "0.3", "--noise", "0.02", "--drive", "road.y_ddot", "--measure", "piezo_beam.w_tip", "power_electronics.v_p",
                    "--out", str(record)], check=True, capture_output=True, text=True)
    out = tmp_path / "diagnosis"
    harness("diagnose", scenario, "--measured", record, "--out", out)
    report = json.loads((out / "report.json").read_text())
    assert report["verdict"] == "effect" and [s["effect"] for s in report["selected"]] == ["cubic_stiffness"], report["notes"]
    k_cubic = report["selected"][0]["parameters"]["k_cubic"]
    assert abs(k_cubic / 1e9 - 1) < 0.1, k_cubic
    # `harness run` on the calibrated scenario reproduces error_after: the
    # nrmse per channel (fit part: the first 70 % of the samples), averaged.
    rerun = tmp_path / "rerun"
    harness("run", report["calibrated_scenario"], "--out", rerun)
    sim = read_results(rerun / "results.csv")
    meas = np.genfromtxt(record, delimiter=",", names=True, deletechars="", dtype=float)
    n_fit = report["samples_fit"]
    errors = []
    for c in report["channels"]:
        y = meas[c][:n_fit]
        s = np.interp(meas["time"][:n_fit], sim["time"], sim[c])
        errors.append(np.sqrt(np.mean((y - s) ** 2)) / np.sqrt(np.mean((y - y.mean()) ** 2)))
    assert abs(np.mean(errors) / report["error_after"]["total"] - 1) < 1e-6, (np.mean(errors), report["error_after"])
    calibrated = Path(report["calibrated_fmus"]["piezo_beam"])
    assert calibrated.parent == out.resolve() and calibrated.is_file()
    start = {v.name: v.start for v in read_model_description(str(calibrated)).modelVariables}
    assert float(start["k_cubic"]) == k_cubic
    # The beam alone in fmpy, internal load, on the same 100 Hz base acceleration.
    t = np.arange(0.0, 0.2 + 1e-9, 1e-5)
    drive = np.array(list(zip(t, 10.0 * np.sin(2 * np.pi * 100.0 * t))), dtype=[("time", float), ("a_base", float)])
    run = lambda path, starts: simulate_fmpy(path, step=1e-4, stop_time=0.2, start_values=starts, input=drive, output=["w_tip"])["w_tip"]
    fitted = run(calibrated, {})
    same = run(ROOT / "dist" / "piezo_beam.fmu", {"k_cubic": k_cubic})
    nominal = run(ROOT / "dist" / "piezo_beam.fmu", {})
    assert np.max(np.abs(fitted - same)) <= 1e-12 * np.max(np.abs(same))
    assert np.max(np.abs(fitted - nominal)) > 0.05 * np.max(np.abs(nominal))
