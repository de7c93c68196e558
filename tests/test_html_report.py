"""report.html, the page `harness run`, `compare`, `sweep` and `diagnose`
each write beside their other files: loaded in a real browser (Debian's
headless Chromium, installed by `make setup`), with no console error and its
plots drawn (pixels of the series' colours in a screenshot); self-contained
(nothing loaded from outside the file); and holding what the files beside it
hold, read back here independently of the harness: the signals' extremes
against results.csv (through the min/max thinning), the figures and the
ledger against summary.json, the sweep's Pareto front recomputed from
table.csv, the diagnosis's measured trace against the record."""

import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from conftest import DIST

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"
SCENARIOS = ROOT / "scenarios"
CHROMIUM = shutil.which("chromium")
PACKAGE = ROOT / "harness" / "results" / "report" / "package.json"


def harness(*args):
    if not HARNESS.exists():
        pytest.fail(f"{HARNESS} is missing: run `make fmus` (it builds the harness too)")
    r = subprocess.run([str(HARNESS), *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, f"harness {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    return r


def scenario(tmp: Path, name: str, stop: float | None = None) -> Path:
    """scenarios/NAME.toml with its FMUs taken from DIST, and its stop time changed."""
    text = (SCENARIOS / f"{name}.toml").read_text().replace("../dist/", f"{DIST}/")
    if stop is not None:
        text, n = re.subn(r"(?m)^stop = .*$", f"stop = {stop}", text, count=1)
        assert n == 1, name
    path = tmp / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """The four kinds of report, each as short as shows it: kind -> folder."""
    tmp = tmp_path_factory.mktemp("reports")
    out = {}
    # 3 s of the demo: 30,001 rows, over the page's 20,000 points, so thinned.
    out["run"] = tmp / "run"
    r = harness("run", scenario(tmp, "speed_bump_storage"), "--out", out["run"])
    assert f"report in {out['run'] / 'report.html'}" in r.stdout, r.stdout
    out["compare"] = tmp / "compare"
    r = harness("compare", scenario(tmp, "speed_bump", stop=0.6), "--variant", "soft:suspension.k_s=10000",
                "--variant", "heavy:piezo_beam.m_tip=0.02", "--out", out["compare"])
    assert f"comparison in {out['compare'] / 'report.html'}" in r.stdout, r.stdout
    out["sweep"] = tmp / "sweep"
    r = harness("sweep", scenario(tmp, "shaker_100hz"), "--vary", "power_electronics.r_load=1e4..1e6:2:log",
                "--levels", "piezo_beam.m_tip=0,0.005", "--stop", "0.05", "--jobs", "2",
                "--pareto", "max:peak voltage,min:peak tip deflection", "--out", out["sweep"], "--quiet")
    assert f"report in {out['sweep'] / 'report.html'}" in r.stdout, r.stdout
    # A record with strut friction the scenario does not declare (as make
    # demo-diagnose, 0.4 s): the loop finds it among the candidates.
    out["diagnose"] = tmp / "diagnose"
    out["diagnose"].mkdir()
    record = out["diagnose"] / "record.csv"
    bump = scenario(tmp, "speed_bump")
    subprocess.run([sys.executable, str(ROOT / "scripts" / "make_record.py"), "--scenario", str(bump), "--set",
                    "suspension.f_coulomb=150", "--stop", "0.4", "--noise", "0.02", "--drive", "road.y",
                    "--measure", "suspension.z_s", "suspension.z_u", "--out", str(record)],
                   check=True, capture_output=True, text=True)
    r = harness("diagnose", bump, "--measured", record, "--out", out["diagnose"])
    assert f"{out['diagnose'] / 'report.html'}" in r.stdout, r.stdout
    return out


def model(page: Path) -> dict:
    """The page's model: the JSON in its #model script."""
    html = page.read_text()
    m = re.search(r'<script type="application/json" id="model">(.*?)</script>', html, re.S)
    assert m, f"{page}: no model"
    return json.loads(m.group(1))


def blocks(m: dict, kind: str):
    for s in m["sections"]:
        for b in s["blocks"]:
            if b["kind"] == kind:
                yield s["title"], b
            if b["kind"] == "grid" and kind == "plot":
                for p in b["plots"]:
                    yield s["title"], p


def plots(m: dict) -> list[dict]:
    return [p for _, p in blocks(m, "plot")]


def table_in(m: dict, section: str) -> dict:
    found = [b for s, b in blocks(m, "table") if s == section]
    assert found, f"no table in section {section!r}: {[s['title'] for s in m['sections']]}"
    return found[0]


def chromium(args: list[str]) -> subprocess.CompletedProcess:
    """Headless Chromium as root, offline, in a fresh profile removed after."""
    with tempfile.TemporaryDirectory(prefix="html-report-chromium-") as profile:
        return subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", *args],
            capture_output=True, text=True, timeout=120)


KINDS = ["run", "compare", "sweep", "diagnose"]
# The fewest plots of a kind: the sweep's front and 2 figures against each of
# 2 inputs; the diagnosis's 2 channels whole (0.4 s is too short for
# windows) and 2 spectra each.
EXPECTED_PLOTS = {"sweep": 5, "diagnose": 6}


@pytest.mark.parametrize("kind", KINDS)
def test_each_report_draws_in_chromium_without_a_console_error(reports, kind, tmp_path):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (make setup installs it: apt-get install chromium)")
    from PIL import Image

    page = reports[kind] / "report.html"
    m = model(page)
    shot = tmp_path / f"{kind}.png"
    # One load: the DOM after the page's script has run, and a screenshot.
    r = chromium(["--hide-scrollbars", "--window-size=1400,2400", f"--screenshot={shot}", "--dump-dom", page.as_uri()])
    body = re.search(r"<body([^>]*)>", r.stdout)
    assert body, f"no <body> in the DOM Chromium dumped:\n{r.stdout[:2000]}\n{r.stderr[-3000:]}"
    status = re.search(r'data-status="([^"]*)"', body.group(1))
    assert status and status.group(1) == "drawn", (body.group(0), r.stderr[-3000:])
    drawn = int(re.search(r'data-plots="(\d+)"', body.group(1)).group(1))
    assert drawn == len(plots(m)) >= EXPECTED_PLOTS.get(kind, 1), (drawn, len(plots(m)))
    console = [line for line in r.stderr.splitlines() if "CONSOLE" in line or "Uncaught" in line]
    assert not console, "\n".join(console)
    # The screenshot: the series' own colours on the page, in quantity.
    assert shot.is_file(), r.stderr[-3000:]
    pixels = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    # Pixels of each series colour, less what the legends' swatches take
    # when no series is drawn (a page with every series' path switched
    # off, measured once: about 85 pixels a swatch; 100 allowed here). The
    # measured's grey is left out: the page's anti-aliased text has it too.
    series = [s["colour"] for p in plots(m) for s in p["series"] if s["colour"] != "#808080"]
    excess = {}
    for c in set(series):
        rgb = np.array([int(c[k:k + 2], 16) for k in (1, 3, 5)])
        excess[c] = int((np.abs(pixels - rgb).sum(axis=2) < 60).sum()) - 100 * series.count(c)
    # Drawn, the sweep's few points and its front's line make 1800; blank, none is over 0.
    assert sum(excess.values()) > 1000, excess


def test_a_zoom_in_one_time_plot_zooms_every_one(reports, tmp_path):
    """The run page's time plots zoom together: a zoom set on the first
    (as a drag across it does) is every plot's x range."""
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (make setup installs it: apt-get install chromium)")
    html = (reports["run"] / "report.html").read_text()
    probe = """<script>
setTimeout(() => {
  const ps = window.harnessReport.plots;
  ps[0].setScale("x", { min: 0.1, max: 0.2 });
  setTimeout(() => {
    document.body.dataset.zoom = ps.map((u) => u.scales.x.min + "," + u.scales.x.max).join(";");
  }, 50);
}, 50);
</script>
</body>"""
    page = tmp_path / "report.html"
    page.write_text(html.replace("</body>", probe))
    r = chromium(["--virtual-time-budget=5000", "--dump-dom", page.as_uri()])
    zoom = re.search(r'data-zoom="([^"]*)"', r.stdout)
    assert zoom, r.stderr[-3000:]
    ranges = [tuple(map(float, z.split(","))) for z in zoom.group(1).split(";")]
    assert len(ranges) == len(plots(model(reports["run"] / "report.html"))) > 1
    assert all(lo == pytest.approx(0.1) and hi == pytest.approx(0.2) for lo, hi in ranges), ranges


@pytest.mark.parametrize("kind", KINDS)
def test_the_page_is_self_contained(reports, kind):
    html = (reports[kind] / "report.html").read_text()
    # Nothing loaded: no src or href to any address, no stylesheet link, no import.
    assert not re.findall(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//""", html, re.I)
    assert "<link" not in html and "@import" not in html
    assert not re.findall(r"<script[^>]*\bsrc\s*=", html, re.I)
    # The pinned uPlot, its licence kept.
    pinned = json.loads(PACKAGE.read_text())["dependencies"]["uplot"]
    assert f"uPlot {pinned}" in html and "Copyright (c) 2022 Leon Sorokin" in html
    assert (reports[kind] / "report.html").stat().st_size < 4e6


def csv_columns(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.reader(f))
    head, data = rows[0], np.array(rows[1:], dtype=float)
    return {h: data[:, k] for k, h in enumerate(head)}


def values(series):
    return np.array([v for v in series["values"] if v is not None], dtype=float)


def test_the_run_page_holds_the_signals_figures_and_ledger(reports):
    out = reports["run"]
    m = model(out / "report.html")
    cols = csv_columns(out / "results.csv")
    units = {row["column"]: row["unit"] for row in csv.DictReader((out / "results.units.csv").open())}
    drawn = set()
    for p in plots(m):
        assert p["x"]["unit"] == "s" and p["xs"][0] == 0.0 and p["xs"][-1] == pytest.approx(cols["time"][-1])
        # 30,001 rows: thinned, and said so.
        assert len(p["xs"]) <= 20000 and "30001 samples" in p["note"], (len(p["xs"]), p["note"])
        for s in p["series"]:
            y = cols[s["name"]]
            v = values(s)
            assert s["unit"] == units[s["name"]] == p["y"]["unit"]
            # The envelope keeps each column's extremes (to the page's 6 digits).
            assert v.max() == pytest.approx(y.max(), rel=1e-5, abs=1e-12 * np.abs(y).max())
            assert v.min() == pytest.approx(y.min(), rel=1e-5, abs=1e-12 * np.abs(y).max())
            drawn.add(s["name"])
    assert drawn == set(cols) - {"time"}
    summary = json.loads((out / "summary.json").read_text())
    figures = table_in(m, "Figures beside the paper's")
    assert [r[0] for r in figures["rows"]] == [f["name"] for f in summary["figures"]]
    for row, f in zip(figures["rows"], summary["figures"]):
        assert row[1] == f["value"] and row[3] == f["paper"]
        if f["class"] is not None:
            assert row[5]["text"] == f["class"].replace("_", " ")
    energy = [b for s, b in blocks(m, "table") if s == "Energy"]
    ledger, bonds = energy
    assert [(r[0], r[1], r[2], r[3]) for r in ledger["rows"]] == [
        (x["instance"], x["injected"], x["stored"], x["dissipated"]) for x in summary["ledger"]]
    assert [(r[0], r[1], r[2], r[4]) for r in bonds["rows"]] == [
        (b["bond"], b["energy_a"], b["energy_b"], b["carried"]) for b in summary["bonds"]]


def test_the_compare_page_overlays_each_run(reports):
    out = reports["compare"]
    m = model(out / "report.html")
    runs = ["base", "soft", "heavy"]
    figures = table_in(m, "Figures side by side")
    assert [c["name"] for c in figures["columns"]][3:] == runs
    side = json.loads((out / "compare.json").read_text())
    for row in figures["rows"]:
        for k, run in enumerate(runs):
            assert row[3 + k] == next(f["value"] for f in side[run] if f["name"] == row[0])
    cols = {run: csv_columns(out / run / "results.csv") for run in runs}
    overlays = plots(m)
    assert {p["title"] for p in overlays} == set(cols["base"]) - {"time"}
    for p in overlays:
        assert [s["name"] for s in p["series"]] == runs
        xs = np.array(p["xs"])
        for s in p["series"]:
            c = cols[s["name"]]
            at = np.array([v is not None for v in s["values"]])
            # Every value drawn is the run's own at its own time (not thinned: 6,001 rows).
            expect = np.interp(xs[at], c["time"], c[p["title"]])
            scale = np.abs(c[p["title"]]).max() or 1.0
            assert np.abs(values(s) - expect).max() <= 1e-5 * scale, (p["title"], s["name"])
    # The runs differ (the variants change the response).
    assert any(values(p["series"][0]).max() != values(p["series"][2]).max() for p in overlays)


def test_the_sweep_page_marks_the_pareto_front_of_its_table(reports):
    out = reports["sweep"]
    m = model(out / "report.html")
    rows = list(csv.DictReader((out / "table.csv").open()))
    t = table_in(m, "Table")
    assert [c["name"] for c in t["columns"]] == list(rows[0])
    assert [r[0] for r in t["rows"]] == [float(r["index"]) for r in rows]
    # The front recomputed here: max peak voltage, min peak tip deflection.
    pts = [(float(r["peak voltage"]), float(r["peak tip deflection"])) for r in rows]
    front = [k for k, (v, d) in enumerate(pts)
             if not any(v2 >= v and d2 <= d and (v2 > v or d2 < d) for v2, d2 in pts)]
    assert sorted(t["marked"]) == front and 0 < len(front) < len(rows)
    pareto = next(p for s, p in blocks(m, "plot") if s == "Pareto front")
    variants, line = pareto["series"]
    got = sorted((x, y) for x, y in zip(pareto["xs"], line["values"]) if y is not None)
    assert np.array(got) == pytest.approx(np.array(sorted(pts[k] for k in front)), rel=1e-12)
    assert len(values(variants)) == len(rows)


def test_the_sweep_inputs_carry_their_units(reports):
    """Each swept parameter's unit, as its FMU's model description gives it
    (read here with fmpy), in table.units.csv, in the page's table and on the
    x axis of the figures drawn against it."""
    from fmpy import read_model_description

    out = reports["sweep"]
    want = {}
    for inst, var in (("power_electronics", "r_load"), ("piezo_beam", "m_tip")):
        md = read_model_description(str(DIST / f"{inst}.fmu"))
        v = next(v for v in md.modelVariables if v.name == var)
        want[f"{inst}.{var}"] = v.unit or (v.declaredType.unit if v.declaredType else None)
    assert want == {"power_electronics.r_load": "Ohm", "piezo_beam.m_tip": "kg"}
    units = {row["column"]: row["unit"] for row in csv.DictReader((out / "table.units.csv").open())}
    m = model(out / "report.html")
    page = {c["name"]: c["unit"] for c in table_in(m, "Table")["columns"]}
    for column, unit in want.items():
        assert units[column] == page[column] == unit, (column, units[column], page[column])
        against = [p for s, p in blocks(m, "plot") if s == f"Figures against {column}"]
        assert against and all(p["x"]["unit"] == unit for p in against), column


def test_the_diagnosis_page_holds_the_verdict_candidates_and_record(reports):
    out = reports["diagnose"]
    m = model(out / "report.html")
    report = json.loads((out / "report.json").read_text())
    verdict = next(b for s, b in blocks(m, "callout") if s == "Verdict")
    assert verdict["text"].startswith(f"Verdict: {report['verdict']} ")
    assert report["verdict"] == "effect" and verdict["tone"] == "warn"
    cands = table_in(m, "Candidates")
    assert [(r[0], r[1]) for r in cands["rows"]] == [(c["effect"], c["instance"]) for c in report["candidates"]]
    assert [cands["rows"][k][0] for k in cands["marked"]] == [s["effect"] for s in report["selected"]] == ["strut_friction"]
    # The measured trace of the whole record is the record's column.
    record = csv_columns(out / "record.csv")
    whole = [p for s, p in blocks(m, "plot") if s == "Measured and simulated, the whole record"]
    assert [p["title"] for p in whole] == report["channels"]
    for p in whole:
        measured = next(s for s in p["series"] if s["name"] == "measured")
        y = np.interp(p["xs"], record["time"], record[p["title"]])
        assert np.abs(values(measured) - y).max() <= 1e-5 * np.abs(y).max()
        assert p["mark"][0] == pytest.approx(p["xs"][report["samples_fit"]])
    spectra = [p for s, p in blocks(m, "plot") if s == "Spectra"]
    assert len(spectra) == 2 * len(report["channels"]) and all(p["y"]["log"] for p in spectra)
    # The dashed line at the dominant frequency.
    assert all(p["mark"][0] == pytest.approx(report["conditioning"]["dominant_frequency"]) for p in spectra)
    # Every spectrum a finite, positive value at every frequency of the axis
    # (no gap, no NaN, no zero on the log axis), and each line wider than
    # those drawn over it: above a few tens of Hz the residual spectra before
    # and after are the record's noise alike, and a "model before" line of
    # the same width vanished under "model after" there.
    for p in spectra:
        assert len(p["xs"]) > 10 and p["xs"] == sorted(p["xs"])
        for s in p["series"]:
            v = values(s)
            assert len(v) == len(p["xs"]) and np.all(np.isfinite(v)) and np.all(v > 0), (p["title"], s["name"])
        widths = [s["width"] for s in p["series"]]
        assert widths == sorted(widths, reverse=True) and len(set(widths)) == len(widths), (p["title"], widths)
    residual = next(p for p in spectra if "residual" in p["title"])
    before, after = (values(s) for s in residual["series"])
    high = np.array(residual["xs"]) > 100.0
    assert np.median(np.abs(before[high] / after[high] - 1)) < 0.05  # they coincide up there
