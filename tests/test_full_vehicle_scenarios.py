"""The full-vehicle scenarios (Chater et al. 2025, section 3.2) run by the harness.

scenarios/full_vehicle_stack.toml          four stacks, series mount, ISO 8608 class C, 5 m/s
scenarios/full_vehicle_stack_parallel.toml the same car with the stacks in parallel mount
scenarios/full_vehicle_beam.toml           the same car with a Lafarge beam on each wheel
scenarios/pothole_front_right.toml         Chater Fig. 18: a pothole under the right front wheel

Uses target/release/harness and dist/*.fmu (`make fmus`); both missing is a failure,
not a skip. The harness runs from the repository root: the pothole's road `table`
reads scenarios/data/pothole_front_right.csv relative to the working directory.

`harness compare` can only change parameters and swap FMUs, not connections, and the
parallel mount is wired differently (defl, defl_dot in; f_strut out). So series,
parallel and beam are three scenario files, set side by side here from their
summary.json; `harness compare` is used for the symmetric-road variant (same wiring,
other seeds).
"""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"
SCEN = ROOT / "scenarios"
CORNERS = ("fl", "fr", "rl", "rr")
UNITS = 9  # full_vehicle, four transducers, four circuits


def harness(*args):
    if not HARNESS.exists():
        pytest.fail(f"{HARNESS} is missing: run `make fmus` (or `cargo build --release -p harness`)", pytrace=False)
    for unit in ("road", "full_vehicle", "piezo_stack", "piezo_beam", "power_electronics"):
        if not (ROOT / "dist" / f"{unit}.fmu").is_file():
            pytest.fail(f"dist/{unit}.fmu is missing: run `cargo run --release -p fmu-pack -- --out dist`", pytrace=False)
    r = subprocess.run([str(HARNESS), *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, f"harness {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


def read_csv(path: Path) -> dict[str, list[float]]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    # Header cells are the variables' names.
    return {h: [float(r[k]) for r in body] for k, h in enumerate(head)}


class Run:
    def __init__(self, out: Path):
        self.out = out
        self.summary = json.loads((out / "summary.json").read_text())
        self.results = read_csv(out / "results.csv")
        self.fig = {f["name"]: f for f in self.summary["figures"]}

    def value(self, name: str) -> float:
        return self.fig[name]["value"]

    def total_power(self) -> float:
        return sum(self.value(f"mean harvested power {c}") for c in CORNERS)


_RUNS: dict[str, Run] = {}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each scenario once (about 20 s on 2 cores, most of it the parallel mount's small steps)."""

    def get(name: str) -> Run:
        if name not in _RUNS:
            out = tmp_path_factory.mktemp(name)
            harness("run", SCEN / f"{name}.toml", "--out", out)
            _RUNS[name] = Run(out)
        return _RUNS[name]

    return get


ROAD_SCENARIOS = ["full_vehicle_stack", "full_vehicle_stack_parallel", "full_vehicle_beam"]
ALL = ROAD_SCENARIOS + ["pothole_front_right"]


@pytest.mark.parametrize("name", ALL)
def test_scenario_runs_and_its_figures_are_finite(runs, name):
    r = runs(name)
    assert r.summary["figures"], name
    for f in r.summary["figures"]:
        assert f["value"] == f["value"] and abs(f["value"]) < 1e12, f"{name}: {f['name']} = {f['value']}"


@pytest.mark.parametrize("name", ALL)
def test_ledger_of_all_nine_units_closes(runs, name):
    """|defect| <= 1e-3 of what the unit took in, for each of the nine units.

    The harness's defect is injected - stored - dissipated at the end, which assumes
    nothing is stored at t = 0. On the ISO roads the rear wheels start on the road
    0.5628 s before the front wheels' start point (the road unit evaluates a delayed
    profile at negative distance), so the rear tires start compressed by the road
    there: full_vehicle.e_potential(0) = 32 J. The ledger over the run counts that
    initial store: defect + stored(0)."""
    r = runs(name)
    ledger = {e["instance"]: e for e in r.summary["ledger"]}
    assert len(ledger) == UNITS, sorted(ledger)
    initial = {"full_vehicle": r.results["full_vehicle.e_kinetic"][0] + r.results["full_vehicle.e_potential"][0]}
    for inst, e in ledger.items():
        defect = e["defect"] + initial.get(inst, 0.0)
        scale = max(abs(e["injected"]), abs(e["stored"]) + abs(e["dissipated"]), 1e-300)
        print(f"{name:32s} {inst:22s} injected {e['injected']:.6e} J  defect {defect:+.3e} ({defect / scale:+.2e})")
        assert abs(defect) <= 1e-3 * scale, f"{name}: {inst} ledger defect {defect:.3e} J of {scale:.3e} J"
        assert e["injected"] != 0.0, f"{name}: {inst} took in no energy: is it connected?"


def test_symmetric_road_gives_no_roll(tmp_path):
    """All four tracks on one realisation (right seeds = left seeds) through `harness
    compare`: the body must not roll (max |phi| < 1e-9 rad). The base run, with
    independent tracks, must roll, or the check would be empty."""
    out = tmp_path / "compare"
    harness("compare", SCEN / "full_vehicle_stack.toml", "--variant", "symmetric:road_fr.seed=1,road_rr.seed=1", "--out", out)
    base = read_csv(out / "base" / "results.csv")["full_vehicle.phi"]
    sym = read_csv(out / "symmetric" / "results.csv")["full_vehicle.phi"]
    print(f"max |phi|: independent tracks {max(map(abs, base)):.3e} rad, identical tracks {max(map(abs, sym)):.3e} rad")
    assert max(map(abs, sym)) < 1e-9
    assert max(map(abs, base)) > 1e-4
    table = json.loads((out / "compare.json").read_text())
    fig = {f["name"]: f["value"] for f in table["symmetric"]}
    assert fig["RMS body roll acceleration"] < 1e-9
    # left and right corners harvest exactly the same on identical tracks
    assert fig["mean harvested power fl"] == pytest.approx(fig["mean harvested power fr"], rel=1e-9)


def test_series_parallel_and_beam_side_by_side(runs):
    """The three configurations on the same road, and what separates them physically."""
    s, p, b = runs("full_vehicle_stack"), runs("full_vehicle_stack_parallel"), runs("full_vehicle_beam")
    names = [f["name"] for f in s.summary["figures"]]
    print(f"\n{'figure':44s} {'series':>14s} {'parallel':>14s} {'beam':>14s}")
    for n in names + [n for n in b.fig if n not in names]:
        cells = [f"{r.fig[n]['value']:14.5g}" if n in r.fig else f"{'-':>14s}" for r in (s, p, b)]
        unit = (s.fig.get(n) or b.fig[n])["unit"]
        print(f"{n + ' [' + unit + ']':44s} {' '.join(cells)}")
    print(f"{'total mean harvested power [mW]':44s} {s.total_power():14.5g} {p.total_power():14.5g} {b.total_power():14.5g}")

    for c in CORNERS:
        ds, dp = s.value(f"RMS strut deflection {c}"), p.value(f"RMS strut deflection {c}")
        # 2.6e8 N/m beside 21 kN/m: the parallel stack locks the strut.
        assert dp < 0.01 * ds, f"{c}: parallel RMS deflection {dp} mm is not far below series {ds} mm"
    # A locked suspension passes the tire's input to the body: ride gets much worse.
    assert p.value("RMS body heave acceleration") > 3.0 * s.value("RMS body heave acceleration")
    # The series stack is not fed back and the beams are light: the ride is that of the passive car.
    assert b.value("RMS body heave acceleration") == pytest.approx(s.value("RMS body heave acceleration"), rel=0.05)
    # Every corner harvests something, in each configuration.
    for r in (s, p, b):
        for c in CORNERS:
            assert r.value(f"mean harvested power {c}") > 0.0


def test_series_stack_force_is_the_static_load_plus_the_strut_force(runs):
    s = runs("full_vehicle_stack")
    f_static = {"fl": 4588.42, "fr": 4588.42, "rl": 2572.88, "rr": 2572.88}  # m_b g b/(2L), m_b g a/(2L)
    for c in CORNERS:
        f0 = s.results[f"piezo_stack_{c}.f_total"][0]
        assert f0 == pytest.approx(f_static[c], rel=1e-5), c
        assert s.value(f"peak stack force {c}") > f_static[c]


def test_pothole_front_right_beside_chater_fig18(runs):
    """Chater Fig. 18: the right front strut force drops (3.85 -> 3.35 kN) and the voltage
    has its negative peak (-16 V) during the decompression. Signs and timing are asserted;
    the magnitudes are printed beside Chater's (the paper's pothole and car are not given)."""
    r = runs("pothole_front_right")
    for f in r.summary["figures"]:
        seed = "" if f["paper"] is None else f"  Chater {f['paper']:g}  distance {100 * f['relative_distance']:+.1f} %"
        print(f"{f['name']:48s} {f['value']:12.5g} {f['unit']:6s}{seed}")
    t = r.results["time"]
    v = r.results["power_electronics_fr.v_p"]
    f = r.results["piezo_stack_fr.f_total"]
    k_vmin = min(range(len(v)), key=v.__getitem__)
    k_vmax = max(range(len(v)), key=v.__getitem__)
    k_fmin = min(range(len(f)), key=f.__getitem__)
    print(f"negative voltage peak at t = {t[k_vmin]:.4f} s, force minimum at {t[k_fmin]:.4f} s, positive peak at {t[k_vmax]:.4f} s")
    # Before the pothole (t < 0.2 s) the stack carries the static front load and makes no
    # voltage (up to the road table's cubic spline, which rings by micrometres ahead of the
    # pothole's edge: 0.1 N of strut force).
    before = [k for k, tk in enumerate(t) if tk < 0.199]
    assert max(abs(f[k] - f[0]) for k in before) < 1e-4 * f[0]
    assert max(abs(v[k]) for k in before) < 1e-2
    # Decompression first: the negative peak comes during the drop, before the force minimum
    # (V follows -dF/dt), and the positive one when the wheel climbs out.
    assert 0.2 < t[k_vmin] < t[k_fmin] < t[k_vmax]
    assert r.value("fr stack force minimum") < r.value("fr stack force before the drop (static preload)")
    assert r.value("fr voltage negative peak") < 0.0
    # Only the right front corner is hit: the left front sees the body's roll and pitch only.
    assert r.value("fl voltage peak (other front corner)") < 0.05 * abs(r.value("fr voltage negative peak"))
