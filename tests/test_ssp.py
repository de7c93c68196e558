"""SSP 1.0 out of the harness and into it (docs/ssp.md).

`harness export-ssp` writes three bundled scenarios as SSP archives; libcosim,
Ecos and fmpy run them (tests/ssp_run.py, a child process each) and chosen
outputs are compared with the harness's run of the scenario at the same
step. The harness runs the scenario's algorithm (Gauss-Seidel, inputs
extrapolated, and interpolated from instances stepped before); the three tools run fixed-step Jacobi with inputs held
over the step (zero-order hold), a first-order coupling whose error against
the harness is O(h) and largest where a coupled signal moves fastest: each
tolerance below is about three times the distance measured here, per signal
(docs/ssp.md gives the table). `harness run` reads each archive back with the
same results as the scenario, and reads an SSP written by hand
(tests/data/ssp/shaker: another file layout, an .ssv file, no annotation of
ours) as a hand-written scenario of the same system.
"""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import DIST, TESTS
from test_harness import ROOT, harness

HAND = TESTS / "data" / "ssp" / "shaker"


def read_results(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.reader(f))
    data = np.array([[float(x) for x in row] for row in rows[1:]])
    return {h: data[:, i] for i, h in enumerate(rows[0])}


def run_tool(
    tool: str, ssp: Path, step: float, stop: float, record: list[str], out: Path, cwd: Path = TESTS
) -> dict[str, np.ndarray]:
    r = subprocess.run(
        [sys.executable, str(TESTS / "ssp_run.py"), tool, str(ssp), repr(step), repr(stop), json.dumps(record), str(out)],
        capture_output=True,
        text=True,
        cwd=cwd,
    )
    assert r.returncode == 0, f"{tool} run of {ssp.name} failed (exit {r.returncode}):\n{r.stderr[-4000:]}"
    with np.load(out) as d:
        return {k: d[k] for k in d.files}


def scenario_step(name: str) -> float:
    import tomllib

    return tomllib.loads((ROOT / "scenarios" / f"{name}.toml").read_text())["experiment"]["step"]


def rel_rms(tool: dict, ours: dict, v: str) -> float:
    """RMS of the tool's signal minus the harness's (at the tool's sample times) over the harness's RMS."""
    t = tool["time"]
    ref = np.interp(t, ours["time"], ours[v])
    return float(np.sqrt(np.mean((tool[v] - ref) ** 2)) / np.sqrt(np.mean(ref**2)))


def rel_final(tool: dict, ours: dict, v: str) -> float:
    return float(abs(tool[v][-1] - ours[v][-1]) / abs(ours[v][-1]))


def rel_stat(tool: dict, ours: dict, v: str, after: float) -> float:
    """The RMS after `after` seconds, relative: for a system whose trajectory
    the coupling reshuffles (the seat's stick-slip), what a design reads."""
    a = np.sqrt(np.mean(tool[v][tool["time"] > after] ** 2))
    b = np.sqrt(np.mean(ours[v][ours["time"] > after] ** 2))
    return float(abs(a - b) / b)


# Per scenario: the stop time of the comparison and, per (measure, signal),
# the tolerance for libcosim, Ecos and fmpy. None: not compared, with the
# reason in docs/ssp.md (Ecos and the stack's electrode current).
CASES = {
    "speed_bump_storage": (
        0.6,
        {
            ("rms", "suspension.z_u"): (3e-3, 3e-3, 3e-3),
            ("rms", "suspension.e_road"): (1e-3, 1e-3, 1e-3),
            ("rms", "piezo_beam.w_tip"): (2e-2, 2e-2, 2e-2),
            ("rms", "power_electronics.v_p"): (5e-2, 5e-2, 5e-2),
            ("final", "power_electronics.e_harvested"): (6e-3, 6e-3, 6e-3),
            ("final", "power_electronics.e_load"): (1.5e-2, 1.5e-2, 1.5e-2),
        },
    ),
    # fmpy's first step sees zero inputs (its connectors start at 0.0), which
    # the seat's friction and controller carry on: a wider band for it.
    "seat_regenerative": (
        2.0,
        {
            # The scenario steps 1.25e-4 s (its regenerated energy converges
            # there, tests/test_convergence.py), and at that step the tools'
            # held inputs come close to the harness's interpolated ones:
            # libcosim and Ecos 8.0e-4 / 9.1e-4, 2.3e-3, 3.1e-3 (at the old
            # 1 ms: 1.1e-2 / 2.4e-3, 5.2e-3 / 5.5e-3, 8.7e-3); fmpy 3.8e-2,
            # 1.5e-2, 5.6e-2 (its zero first inputs).
            ("stat", "seat.travel"): (3e-3, 3e-3, 0.12),
            ("stat", "bldc_actuator.f_act"): (7e-3, 7e-3, 3e-2),
            ("final", "bldc_actuator.e_consumed"): (1e-2, 1e-2, 0.12),
        },
    ),
    # The rear wheels reach the road's start 0.56 s in (delay = wheelbase /
    # speed): their circuits have harvested for 40 ms, a small number whose
    # relative distance is the larger.
    "full_vehicle_stack": (
        0.6,
        {
            ("rms", "full_vehicle.z_s"): (3e-3, 3e-3, 3e-3),
            ("rms", "full_vehicle.theta"): (3e-3, 3e-3, 3e-3),
            ("rms", "full_vehicle.phi"): (3e-3, 3e-3, 3e-3),
            ("rms", "full_vehicle.defl_fl"): (1.2e-2, 1.2e-2, 1.2e-2),
            ("final", "power_electronics_fl.e_harvested"): (6e-2, None, 6e-2),
            ("final", "power_electronics_rr.e_harvested"): (0.2, None, 0.2),
        },
    ),
}
TOOLS = ("libcosim", "ecos", "fmpy")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Per scenario: the archive, the harness's run of the scenario and of the
    archive, and each tool's run of the archive."""
    tmp = tmp_path_factory.mktemp("ssp")
    out = {}
    for name, (stop, checks) in CASES.items():
        record = sorted({v for _, v in checks})
        ssp = tmp / f"{name}.ssp"
        harness("export-ssp", ROOT / "scenarios" / f"{name}.toml", "--out", ssp)
        common = ["--stop", stop, "--record", ",".join(record)]
        harness("run", ROOT / "scenarios" / f"{name}.toml", "--out", tmp / f"{name}_toml", *common)
        harness("run", ssp, "--out", tmp / f"{name}_ssp", *common)
        step = scenario_step(name)
        tools = {t: run_tool(t, ssp, step, stop, record, tmp / f"{name}_{t}.npz") for t in TOOLS}
        out[name] = (ssp, tmp / f"{name}_toml" / "results.csv", tmp / f"{name}_ssp" / "results.csv", tools)
    return out


def test_archive_layout_and_schema(runs, tmp_path):
    """SystemStructure.ssd at the root, valid against the SSP 1.0 schema
    (fmpy's copy, read with lxml); a component per instance with its FMU under
    resources/; the parameter connections resolved into parameter values."""
    from lxml import etree
    import fmpy.ssp

    schema = etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema" / "SystemStructureDescription.xsd"))
    ssp = runs["speed_bump_storage"][0]
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
    assert schema.validate(ssd), schema.error_log
    assert {"SystemStructure.ssd", "resources/org.vehicle-harvesting/scenario.toml"} <= names
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription", "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    comps = {c.get("name"): c for c in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", ns)}
    assert set(comps) == {"road", "suspension", "piezo_beam", "power_electronics"}
    for name, c in comps.items():
        assert c.get("source") == f"resources/{name}.fmu" and c.get("source") in names
    # power_electronics.c_p <- piezo_beam.c_p (a calculated parameter): the
    # value the beam computes, read here from the beam FMU through fmpy.
    from fmpy import extract, instantiate_fmu, read_model_description

    beam = DIST / "piezo_beam.fmu"
    md = read_model_description(str(beam))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    # Unpacked into the test's own folder: fmpy's default, a tempfile folder, is never removed.
    fmu = instantiate_fmu(extract(str(beam), unzipdir=str(tmp_path / "piezo_beam")), md)
    fmu.setupExperiment(startTime=0.0)
    fmu.setInteger([vr["load"]], [2])
    fmu.setReal([vr["m_tip"], vr["zeta"]], [0.01, 0.08])
    fmu.enterInitializationMode()
    c_p, m_rigid = fmu.getReal([vr["c_p"], vr["m_rigid"]])
    fmu.exitInitializationMode()
    fmu.terminate()
    fmu.freeInstance()
    values = {
        (c.get("name"), p.get("name")): p[0].get("value")
        for c in comps.values()
        for p in c.iterfind(".//ssv:Parameter", ns)
    }
    assert float(values[("power_electronics", "c_p")]) == c_p
    assert float(values[("suspension", "m_attached")]) == m_rigid
    # The mode switches as their numbers (topology ltc3588 = 3, load external = 2).
    assert values[("power_electronics", "topology")] == "3" and values[("piezo_beam", "load")] == "2"


def _component_descriptions(ssp: Path, tmp: Path) -> dict:
    """Each component FMU of the archive, read by fmpy: name -> description."""
    from fmpy import read_model_description

    out = {}
    with zipfile.ZipFile(ssp) as z:
        for name in z.namelist():
            if name.startswith("resources/") and name.endswith(".fmu"):
                path = tmp / Path(name).name
                path.write_bytes(z.read(name))
                out[Path(name).stem] = read_model_description(str(path))
    return out


def test_component_fmus_carry_the_bindings_as_start_values(runs, tmp_path):
    """What a tool that skips the ParameterBindings (fmpy) sees: each
    component FMU's own start values are the binding's values, and its GUID is
    not the plain unit's (the binary accepts it: the tools ran it above)."""
    from lxml import etree
    from fmpy import read_model_description

    ssp = runs["speed_bump_storage"][0]
    with zipfile.ZipFile(ssp) as z:
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription", "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    descriptions = _component_descriptions(ssp, tmp_path)
    checked = 0
    for c in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", ns):
        md = descriptions[c.get("name")]
        starts = {v.name: v.start for v in md.modelVariables}
        for p in c.iterfind(".//ssv:Parameter", ns):
            given, start = p[0].get("value"), starts[p.get("name")]
            if etree.QName(p[0]).localname == "Real":
                assert float(start) == float(given), (c.get("name"), p.get("name"), start, given)
            else:
                assert str(start).lower() == given.lower(), (c.get("name"), p.get("name"), start, given)
            checked += 1
        plain = read_model_description(str(DIST / f"{c.get('name')}.fmu"))
        assert md.guid != plain.guid
    assert checked >= 10


def test_connectors_carry_units_defined_in_the_ssd(runs):
    """Each Real connector names its FMU variable's unit, and <ssd:Units>
    defines it with the SI exponents of the FMU's UnitDefinitions."""
    from lxml import etree
    from fmpy import read_model_description

    ssp = runs["speed_bump_storage"][0]
    with zipfile.ZipFile(ssp) as z:
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription", "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    defined = {u.get("name"): dict(u.find("ssc:BaseUnit", ns).attrib) for u in ssd.iterfind("ssd:Units/ssc:Unit", ns)}
    seen = 0
    for c in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", ns):
        md = read_model_description(str(DIST / f"{c.get('name')}.fmu"))
        units = {u.name: u.baseUnit for u in md.unitDefinitions}
        by_name = {v.name: v for v in md.modelVariables}
        for con in c.iterfind("ssd:Connectors/ssd:Connector", ns):
            real = con.find("ssc:Real", ns)
            if real is None:
                continue
            want = by_name[con.get("name")].unit
            assert real.get("unit") == want, (c.get("name"), con.get("name"))
            if want:
                base = units[want]
                exps = {k: int(v) for k, v in defined[want].items() if k not in ("factor", "offset")}
                for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
                    assert exps.get(k, 0) == getattr(base, k), (want, k)
                seen += 1
    assert seen >= 20 and {"m", "V", "A", "J", "N"} <= set(defined)


def test_export_ssp_set_and_stop(tmp_path):
    """`export-ssp --set/--stop/--step`: the value in the binding and in the
    component FMU, the times in the DefaultExperiment and the OSP step."""
    from lxml import etree

    ssp = tmp_path / "sb.ssp"
    harness(
        "export-ssp", ROOT / "scenarios" / "speed_bump_storage.toml", "--out", ssp,
        "--set", "piezo_beam.m_tip=0.02", "--stop", "0.5", "--step", "2e-4",
    )
    with zipfile.ZipFile(ssp) as z:
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription", "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues", "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
    beam = ssd.find("ssd:System/ssd:Elements/ssd:Component[@name='piezo_beam']", ns)
    m_tip = beam.find(".//ssv:Parameter[@name='m_tip']", ns)
    assert float(m_tip[0].get("value")) == 0.02
    assert float(ssd.find("ssd:DefaultExperiment", ns).get("stopTime")) == 0.5
    assert float(ssd.find(".//osp:FixedStepAlgorithm", ns).get("baseStepSize")) == 2e-4
    md = _component_descriptions(ssp, tmp_path)["piezo_beam"]
    assert float({v.name: v.start for v in md.modelVariables}["m_tip"]) == 0.02


@pytest.mark.parametrize("name", list(CASES))
def test_harness_reads_its_export_back(runs, name):
    """`harness run SYSTEM.ssp` on the export: the same results as the scenario
    (the side file carries the record list, the algorithm and the bonds)."""
    _, toml_csv, ssp_csv, _ = runs[name]
    assert toml_csv.read_text() == ssp_csv.read_text()


@pytest.mark.parametrize("name", list(CASES))
def test_tools_run_the_export_with_the_harness_results(runs, name):
    _, toml_csv, _, tools = runs[name]
    ours = read_results(toml_csv)
    _, checks = CASES[name]
    bad = []
    for (measure, v), tols in checks.items():
        for tool, tol in zip(TOOLS, tols):
            if tol is None:
                continue
            got = {"rms": rel_rms, "final": rel_final, "stat": lambda a, b, v: rel_stat(a, b, v, 0.5)}[measure](tools[tool], ours, v)
            print(f"{name}: {tool}: {measure} of {v}: {got:.2e} (tolerance {tol:.0e})")
            if not got <= tol:
                bad.append(f"{name}: {tool}: {measure} of {v} is {got:.2e} from the harness's (tolerance {tol:.0e})")
    assert not bad, "\n".join(bad)


def test_ecos_reads_the_stack_current_before_its_input_moves(runs):
    """The one comparison left out above, held as measured (docs/ssp.md):
    Ecos transfers a connection right after the step and sets the new inputs
    afterwards, without a second transfer; the stack's electrode current
    depends directly on its force input (the charge still to deliver), so the
    circuit receives the current before the force moved: about nothing."""
    _, toml_csv, _, tools = runs["full_vehicle_stack"]
    ours = read_results(toml_csv)
    v = "power_electronics_fl.e_harvested"
    assert tools["ecos"][v][-1] < 1e-3 * ours[v][-1] < tools["libcosim"][v][-1]


# pothole_front_right: its road table travels in the archive. Per signal, the
# tolerance for every tool. road_fr.y is a pure function of time, the table's
# spline: equal but for the rounding of the tools' summed times (measured
# 5.3e-17 libcosim, 2.7e-14 Ecos and fmpy); the others are the Jacobi
# coupling's O(h) distance (measured 1.93e-3, 4.57e-3, 5.9e-4 in all three).
POTHOLE = "pothole_front_right"
POTHOLE_STOP = 0.35  # the table's 20 mm drop is at 0.2-0.29 s
POTHOLE_CHECKS = {
    "road_fr.y": 1e-12,
    "full_vehicle.defl_fr": 6e-3,
    "full_vehicle.f_spring_damper_fr": 1.5e-2,
    "full_vehicle.z_s": 2e-3,
}


def test_a_table_file_travels_in_the_archive(tmp_path):
    """`road.table_file` (scenarios/data/pothole_front_right.csv, named
    relative to the scenario): export-ssp copies the file into the road
    components' FMUs' resources/ and binds table_file to its bare name, which
    the road opens in its FMU's resources folder. The archive, copied to a
    folder of its own and run from there (where no data/ is), runs in the
    harness with the scenario's results, and in fmpy, libcosim and Ecos as
    each is called, against the harness's run of the scenario."""
    from lxml import etree

    exported = tmp_path / "export" / f"{POTHOLE}.ssp"
    harness("export-ssp", ROOT / "scenarios" / f"{POTHOLE}.toml", "--stop", POTHOLE_STOP, "--out", exported)
    here = tmp_path / "elsewhere"
    here.mkdir()
    ssp = here / exported.name
    ssp.write_bytes(exported.read_bytes())
    table = ROOT / "scenarios" / "data" / f"{POTHOLE}.csv"
    with zipfile.ZipFile(ssp) as z:
        text = z.read("SystemStructure.ssd").decode()
    # No path of the exporting machine in the SSD: the value is the file's name.
    assert str(ROOT) not in text
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription", "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    ssd = etree.fromstring(text.encode())
    bound = {
        c.get("name"): p[0].get("value")
        for c in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", ns)
        for p in c.iterfind(".//ssv:Parameter[@name='table_file']", ns)
    }
    assert bound == {"road_fr": table.name, "road_rr": table.name}
    descriptions = _component_descriptions(ssp, tmp_path)
    with zipfile.ZipFile(ssp) as z:
        for road in bound:
            starts = {v.name: v.start for v in descriptions[road].modelVariables}
            assert starts["table_file"] == table.name
            with zipfile.ZipFile(z.open(f"resources/{road}.fmu")) as fmu:
                assert fmu.read(f"resources/{table.name}") == table.read_bytes()
    record = sorted(POTHOLE_CHECKS)
    common = ["--stop", POTHOLE_STOP, "--record", ",".join(record)]
    harness("run", ROOT / "scenarios" / f"{POTHOLE}.toml", "--out", tmp_path / "toml", *common)
    r = subprocess.run([str(ROOT / "target" / "release" / "harness"), "run", ssp.name, "--out", "ssp", *map(str, common)],
                       capture_output=True, text=True, cwd=here)
    assert r.returncode == 0, r.stderr
    assert (here / "ssp" / "results.csv").read_text() == (tmp_path / "toml" / "results.csv").read_text()
    # The in-process reference on the archive opens the table the road's FMU
    # carries, as the FMU would: the scenario's reference run, row for row.
    harness("run", ROOT / "scenarios" / f"{POTHOLE}.toml", "--reference", "--out", tmp_path / "toml_reference", *common)
    r = subprocess.run([str(ROOT / "target" / "release" / "harness"), "run", ssp.name, "--reference", "--out", "ssp_reference",
                        *map(str, common)], capture_output=True, text=True, cwd=here)
    assert r.returncode == 0, r.stderr
    assert (here / "ssp_reference" / "results.csv").read_text() == (tmp_path / "toml_reference" / "results.csv").read_text()
    ours = read_results(tmp_path / "toml" / "results.csv")
    # The table's 20 mm drop is in the run: the spline's minimum.
    assert -0.0201 < ours["road_fr.y"].min() < -0.0199
    bad = []
    for tool in TOOLS:
        got = run_tool(tool, ssp, scenario_step(POTHOLE), POTHOLE_STOP, record, tmp_path / f"{tool}.npz", cwd=here)
        assert abs(got["road_fr.y"].min() - ours["road_fr.y"].min()) < 1e-12, tool
        for v, tol in POTHOLE_CHECKS.items():
            d = rel_rms(got, ours, v)
            print(f"{POTHOLE}: {tool}: rms of {v}: {d:.2e} (tolerance {tol:.0e})")
            if not d <= tol:
                bad.append(f"{tool}: rms of {v} is {d:.2e} from the harness's (tolerance {tol:.0e})")
    assert not bad, "\n".join(bad)
    assert sorted(p.name for p in here.iterdir()) == [ssp.name, "ssp", "ssp_reference"]


def test_a_table_file_the_archive_lacks_is_named(tmp_path):
    """A binding that names a table the component's FMU does not carry: the
    run fails naming the component, the file and the resources folder it was
    looked for in."""
    ssp = tmp_path / "p.ssp"
    harness("export-ssp", ROOT / "scenarios" / f"{POTHOLE}.toml", "--stop", 0.01, "--out", ssp)
    with zipfile.ZipFile(ssp) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    ssd = entries["SystemStructure.ssd"].decode()
    bound = '<ssv:String value="pothole_front_right.csv"/>'
    assert ssd.count(bound) == 2
    entries["SystemStructure.ssd"] = ssd.replace(bound, '<ssv:String value="missing.csv"/>', 1).encode()
    bad = tmp_path / "bad.ssp"
    with zipfile.ZipFile(bad, "w") as z:
        for n, data in entries.items():
            z.writestr(n, data)
    r = harness("run", bad, "--out", tmp_path / "out", check=False)
    assert r.returncode != 0
    assert re.search(r"road_fr: .*table_file 'missing\.csv', looked for in this FMU's resources folder \S+/resources: No such file", r.stderr), r.stderr


def test_a_table_file_named_on_the_command_line_is_taken_in_the_working_directory(tmp_path):
    """`harness run road.fmu --set table_file=steps.csv`: a file named on the
    command line and not beside the scenario (here the FMU) is taken in the
    working directory, as --swap's FMU, and reaches the unit as an absolute
    path (the unit itself would look for a relative name in its resources)."""
    (tmp_path / "steps.csv").write_text("time,y\n0,0\n1,0.02\n2,0.02\n")
    r = subprocess.run(
        [str(ROOT / "target" / "release" / "harness"), "run", str(DIST / "road.fmu"), "--set", "profile=table",
         "--set", "table_file=steps.csv", "--stop", "2", "--step", "1", "--out", "out"],
        capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    got = read_results(tmp_path / "out" / "results.csv")
    np.testing.assert_allclose(got["y"], [0.0, 0.02, 0.02], rtol=0, atol=1e-15)


def _hand_archive(tmp: Path, ssd_text: str | None = None, drop: str | None = None) -> Path:
    """tests/data/ssp/shaker zipped with dist's FMUs (optionally another SSD text, an entry left out)."""
    out = tmp / "hand.ssp"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd_text if ssd_text is not None else (HAND / "SystemStructure.ssd").read_text())
        z.write(HAND / "parameters" / "shaker.ssv", "parameters/shaker.ssv")
        for unit in ("road", "piezo_beam"):
            if f"resources/{unit}.fmu" != drop:
                z.write(DIST / f"{unit}.fmu", f"resources/{unit}.fmu")
    return out


def test_harness_runs_a_hand_written_ssp(tmp_path):
    """The hand-written system against a hand-written scenario of the same
    system (not our export): identical results, every output recorded; and
    the beam's voltage as fmpy steps the same archive. (libcosim and Ecos
    look elements up by the literal prefixes `ssd:`, `ssc:`, `ssv:`, not by
    namespace, so they cannot read this file, whose SSD namespace is the
    default one: docs/ssp.md.)"""
    from lxml import etree
    import fmpy.ssp

    schema = etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema" / "SystemStructureDescription.xsd"))
    assert schema.validate(etree.parse(str(HAND / "SystemStructure.ssd"))), schema.error_log
    ssp = _hand_archive(tmp_path)
    harness("run", ssp, "--out", tmp_path / "ssp")
    scenario = tmp_path / "shaker.toml"
    scenario.write_text(
        f"""connections = ["shaker.y_ddot -> beam.a_base"]
record_all = true
[experiment]
stop = 0.2
step = 1e-4
[instances.shaker]
fmu = "{DIST / 'road.fmu'}"
parameters = {{ profile = "harmonic", amplitude = 2.5, frequency = 40.0 }}
[instances.beam]
fmu = "{DIST / 'piezo_beam.fmu'}"
parameters = {{ m_tip = 0.005, load = "internal", r_load = 122e3 }}
"""
    )
    harness("run", scenario, "--out", tmp_path / "toml")
    a, b = read_results(tmp_path / "ssp" / "results.csv"), read_results(tmp_path / "toml" / "results.csv")
    assert sorted(a) == sorted(b) and "beam.v" in a and "shaker.y_ddot" in a
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    # The beam rings up at 40 Hz: a voltage of volts, not zero.
    assert np.max(np.abs(a["beam.v"])) > 0.1
    # Its FMUs are the plain units: fmpy is handed the bindings (ssp_run.py).
    got = run_tool("fmpy-bindings", ssp, 1e-4, 0.2, ["beam.v", "beam.w_tip"], tmp_path / "fmpy.npz")
    # fmpy holds the base acceleration over each step, the harness
    # extrapolates it: fmpy's beam lags by half a step, phi = 2 pi f h / 2 at
    # f = 40 Hz, and a sinusoid shifted by phi is |1 - exp(i phi)| ~ phi off
    # in relative RMS. Measured 1.28e-2 (v) and 1.257e-2 (w_tip) for 1.257e-2.
    phi = 2 * np.pi * 40.0 * 1e-4 / 2
    for v in ("beam.v", "beam.w_tip"):
        assert abs(rel_rms(got, a, v) / phi - 1) < 0.05, (v, rel_rms(got, a, v), phi)


@pytest.mark.parametrize(
    "edit,message",
    [
        (
            lambda s: s.replace(
                'endConnector="a_base"/>',
                'endConnector="a_base"><c:BooleanMappingTransformation/></Connection>',
            ),
            "SystemStructure.ssd line 47: Connection shaker.y_ddot -> beam.a_base: a BooleanMappingTransformation is not supported (LinearTransformation is)",
        ),
        (
            lambda s: s.replace(
                'endConnector="a_base"/>',
                'endConnector="a_base"><c:LinearTransformation factor="two"/></Connection>',
            ),
            'SystemStructure.ssd line 47: Connection shaker.y_ddot -> beam.a_base: LinearTransformation factor="two" is not a finite number',
        ),
        (lambda s: s.replace('endConnector="a_base"', 'endConnector="a_bas"'), "has no variable 'a_bas'"),
        (lambda s: s.replace('baseStepSize="1e-4"', ""), "give --step SECONDS"),
        (lambda s: s.replace('<v:Integer value="1"/>', '<v:Integer value="one"/>'), '"one" is not an Integer'),
        (lambda s: s.replace("resources/road.fmu", "resources/rod.fmu"), 'source "resources/rod.fmu" is not in the archive'),
    ],
    ids=["transformation", "bad-factor", "unknown-connector", "no-step", "bad-integer", "missing-fmu"],
)
def test_bad_ssp_is_refused_naming_the_place(tmp_path, edit, message):
    text = (HAND / "SystemStructure.ssd").read_text()
    changed = edit(text)
    assert changed != text
    r = harness("run", _hand_archive(tmp_path, changed), "--out", tmp_path / "out", check=False)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "hand.ssp" in r.stderr, r.stderr


def test_every_experiment_key_survives_the_export(tmp_path):
    """The side file carries the scenario's [experiment] beyond start, stop
    and step, read back by the scenario's own experiment type: a run of the
    archive records at the scenario's output interval with its algorithm,
    row for row the same as the TOML's (an interval of 5 steps: 21 rows
    over 100 steps, not 101)."""
    scenario = tmp_path / "shaker.toml"
    scenario.write_text(f'''
connections = ["road.y_ddot -> piezo_beam.a_base"]
record = ["piezo_beam.v"]

[experiment]
stop = 0.1
step = 1e-3
algorithm = "jacobi"
max_steps = 1000
output_interval = 5e-3

[instances.road]
fmu = "{DIST / 'road.fmu'}"
parameters = {{ profile = "harmonic", amplitude = 1.0, frequency = 40.0 }}

[instances.piezo_beam]
fmu = "{DIST / 'piezo_beam.fmu'}"
''')
    ssp = tmp_path / "shaker.ssp"
    harness("export-ssp", scenario, "--out", ssp)
    harness("run", scenario, "--out", tmp_path / "toml")
    harness("run", ssp, "--out", tmp_path / "ssp")
    toml_csv = (tmp_path / "toml" / "results.csv").read_text()
    assert len(toml_csv.splitlines()) == 1 + 21
    assert (tmp_path / "ssp" / "results.csv").read_text() == toml_csv
    with zipfile.ZipFile(ssp) as z:
        side = tomllib.loads(z.read("resources/org.vehicle-harvesting/scenario.toml").decode())
    assert side["experiment"] == {"algorithm": "jacobi", "max_steps": 1000, "output_interval": 5e-3}


def _shaker_scenario(tmp: Path, connection: str, amplitude: float) -> Path:
    scenario = tmp / "shaker_linear.toml"
    scenario.write_text(
        f"""connections = ["{connection}"]
record = ["shaker.y_ddot", "beam.a_base", "beam.v"]
[experiment]
stop = 0.05
step = 1e-4
[instances.shaker]
fmu = "{DIST / 'road.fmu'}"
parameters = {{ profile = "harmonic", amplitude = {amplitude!r}, frequency = 40.0 }}
[instances.beam]
fmu = "{DIST / 'piezo_beam.fmu'}"
"""
    )
    return scenario


def test_a_connection_with_a_linear_map(tmp_path):
    """`a.x * F + O -> b.y`: the input the beam reports is F times the
    shaker's output plus O at every sample; exported as an SSP
    LinearTransformation, which libcosim applies too (one step behind: its
    Jacobi sets the outputs of the last communication point) and the
    harness reads back with the same results."""
    scenario = _shaker_scenario(tmp_path, "shaker.y_ddot * -0.5 + 0.25 -> beam.a_base", 2.5)
    harness("run", scenario, "--out", tmp_path / "toml")
    r = read_results(tmp_path / "toml" / "results.csv")
    assert np.max(np.abs(r["shaker.y_ddot"])) > 1.0  # the shaker moves
    np.testing.assert_allclose(r["beam.a_base"], -0.5 * r["shaker.y_ddot"] + 0.25, rtol=0, atol=1e-15)
    ssp = tmp_path / "linear.ssp"
    harness("export-ssp", scenario, "--out", ssp)
    with zipfile.ZipFile(ssp) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    assert '<ssc:LinearTransformation factor="-0.5" offset="0.25"/>' in ssd
    harness("run", ssp, "--out", tmp_path / "ssp")
    assert (tmp_path / "ssp" / "results.csv").read_text() == (tmp_path / "toml" / "results.csv").read_text()
    got = run_tool("libcosim", ssp, 1e-4, 0.05, ["shaker.y_ddot", "beam.a_base"], tmp_path / "libcosim.npz")
    np.testing.assert_allclose(got["beam.a_base"][1:], -0.5 * got["shaker.y_ddot"][:-1] + 0.25, rtol=0, atol=1e-15)


@pytest.mark.parametrize("where", ["inline", "ssm file"])
def test_a_parameter_mapping_is_applied(tmp_path, where):
    """A binding whose set names the shaker's amplitude in mm/s2 (`amp_mm`),
    mapped to `amplitude` (m/s2) with factor 1e-3, inline or in an .ssm
    file: the same run as the scenario that gives the amplitude in metres."""
    scenario = _shaker_scenario(tmp_path, "shaker.y_ddot -> beam.a_base", 2.5)
    harness("run", scenario, "--out", tmp_path / "toml")
    ssp = tmp_path / "plain.ssp"
    harness("export-ssp", scenario, "--out", ssp)
    with zipfile.ZipFile(ssp) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    ssd = entries["SystemStructure.ssd"].decode()
    ssm_ns = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    amplitude = '<ssv:Parameter name="amplitude">\n                    <ssv:Real value="2.5"/>'
    assert amplitude in ssd
    ssd = ssd.replace(amplitude, '<ssv:Parameter name="amp_mm">\n                    <ssv:Real value="2500.0"/>')
    entry = '<ssm:MappingEntry source="amp_mm" target="amplitude"><ssc:LinearTransformation factor="0.001"/></ssm:MappingEntry>'
    if where == "inline":
        mapping = f'<ssd:ParameterMapping><ssm:ParameterMapping xmlns:ssm="{ssm_ns}">{entry}</ssm:ParameterMapping></ssd:ParameterMapping>'
    else:
        mapping = '<ssd:ParameterMapping source="resources/shaker.ssm"/>'
        entries["resources/shaker.ssm"] = (
            f'<?xml version="1.0" encoding="UTF-8"?>\n<ssm:ParameterMapping xmlns:ssm="{ssm_ns}" '
            f'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">{entry}</ssm:ParameterMapping>\n'
        ).encode()
    shaker = ssd.index('<ssd:Component name="shaker"')
    end = ssd.index("</ssd:ParameterValues>", shaker) + len("</ssd:ParameterValues>")
    entries["SystemStructure.ssd"] = (ssd[:end] + mapping + ssd[end:]).encode()
    mapped = tmp_path / "mapped.ssp"
    with zipfile.ZipFile(mapped, "w") as z:
        for n, data in entries.items():
            z.writestr(n, data)
    harness("run", mapped, "--out", tmp_path / "mapped")
    a, b = read_results(tmp_path / "mapped" / "results.csv"), read_results(tmp_path / "toml" / "results.csv")
    assert np.max(np.abs(b["shaker.y_ddot"])) > 1.0
    for k in b:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.parametrize(
    "connection,message",
    [
        ("shaker.y_ddot * two -> beam.a_base", "'two' is not a finite number"),
        ("shaker.y_ddot * 2 + -> beam.a_base", 'expected "inst.var * FACTOR + OFFSET -> inst.var"'),
        ("shaker.y_ddot / 2 -> beam.a_base", 'expected "inst.var * FACTOR + OFFSET -> inst.var"'),
    ],
)
def test_a_bad_linear_map_is_refused_naming_the_connection(tmp_path, connection, message):
    scenario = _shaker_scenario(tmp_path, connection, 2.5)
    r = harness("run", scenario, "--out", tmp_path / "out", check=False)
    assert r.returncode == 2, r.stderr
    assert "connections[0]" in r.stderr and message in r.stderr and "shaker_linear.toml" in r.stderr, r.stderr
