"""Every bundled scenario's figures are converged in the communication step.

Each scenario of scenarios/*.toml is run by the harness at its own step h and
at h/4 (`--step`), and every figure of summary.json must agree within 0.5 %
between the two: a figure that moves with the step is a property of the step,
not of the model. The run at h/4 is the comparison the figure does not
compute itself.

`make test-long` (`-m long`) runs every scenario to its own stop. `make test`
runs the cheap version: the short scenarios whole, and the others to the stop
in CHEAP_STOP, past the start of every figure's window (the full-vehicle
figures start at 1 s), so the same figures are computed over a shorter span.
full_vehicle_stack_parallel is left to the long run: its h/4 is 1e-5 s, about
a minute for even its first 1.05 s.

One figure is held to something else, for a stated reason:
- NOISE: a figure that is zero up to rounding at both steps (seat_passive's
  drive holds zero current with its phases open: energy consumed 4e-17 J at h,
  7e-20 J at h/4) is held below its bound instead; a relative change of
  rounding noise means nothing.

seat_regenerative's energy regenerated (1.7 mJ against 37.7 kJ consumed) is
held to the same 0.5 % as every other figure since the scenario steps
1.25e-4 s (0.047 % against h/4 over 60 s). It is a sensitive figure, not an
unconverged one: the brake dissipates in its resistors only while
|F_des| < k_max c_short |travel_dot| (7.9 N.s/m), a sliver around the zero
crossings of F_des, and a change of the floor level by 1e-4 moves it by
-0.5 % and -2.6 % at h and at h/4 alike
(test_regenerated_energy_is_sensitive_to_the_floor). At 1 ms it moved by
7.2 % against h/4 (1.735 mJ, then 1.619 at 0.25 ms and 1.668 at 62.5 us).

Uses target/release/harness and dist/*.fmu (`make fmus`); missing is a failure.
"""

from __future__ import annotations

import json
import subprocess
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"
SCEN = ROOT / "scenarios"
SCENARIOS = sorted(p.stem for p in SCEN.glob("*.toml"))

TOLERANCE = 0.005
NOISE = {("seat_passive", "energy consumed"): 1e-9}  # J

# make test: stop times [s] for the scenarios whose run at h/4 takes more than a
# few seconds; the others run whole.
CHEAP_STOP = {
    "full_vehicle_beam": 1.5,
    "full_vehicle_stack": 1.5,
    "lab_shaker": 1.5,
    "lab_shaker_calibrated": 1.5,
    "lab_shaker_calibrated_10g": 1.5,
    "quarter_car_stack": 2.0,
    "road_10kmh": 2.0,
    "road_30kmh": 2.0,
    "seat_active": 5.0,
    "seat_passive": 5.0,
    "seat_regenerative": 5.0,
}
LONG_ONLY = {"full_vehicle_stack_parallel"}


def step_of(name: str) -> float:
    return tomllib.loads((SCEN / f"{name}.toml").read_text())["experiment"]["step"]


def figures(name: str, step: float, out: Path, stop: float | None = None, sets=()) -> dict[str, float]:
    if not HARNESS.exists():
        pytest.fail(f"{HARNESS} is missing: run `make fmus`", pytrace=False)
    args = [str(HARNESS), "run", str(SCEN / f"{name}.toml"), "--step", repr(step), "--out", str(out)]
    if stop is not None:
        args += ["--stop", repr(stop)]
    for s in sets:
        args += ["--set", s]
    # From the repository root: pothole_front_right's road table is relative to it.
    r = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert r.returncode == 0, f"{' '.join(args)} failed ({r.returncode}):\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    summary = json.loads((out / "summary.json").read_text())
    return {f["name"]: f["value"] for f in summary["figures"]}


def check(name: str, tmp_path: Path, stop: float | None):
    h = step_of(name)
    a = figures(name, h, tmp_path / "h", stop)
    b = figures(name, h / 4, tmp_path / "h4", stop)
    assert a, f"{name} has no figures"
    assert a.keys() == b.keys()
    bad = []
    for fig, x in a.items():
        y = b[fig]
        print(f"{name:28s} {fig:50s} h {x:.10g}  h/4 {y:.10g}")
        if (name, fig) in NOISE:
            bound = NOISE[(name, fig)]
            if not (abs(x) < bound and abs(y) < bound):
                bad.append(f"{fig}: {x:.6g} at h, {y:.6g} at h/4, not both below {bound:g}")
            continue
        if x == y:
            continue
        change = abs(x - y) / abs(y) if y != 0 else float("inf")
        if not change <= TOLERANCE:
            bad.append(f"{fig}: {x:.8g} at h = {h:g} s, {y:.8g} at h/4 ({100 * change:.3f} % > {100 * TOLERANCE:g} %)")
    assert not bad, f"{name}: figures not converged in the step:\n  " + "\n  ".join(bad)


@pytest.mark.parametrize("name", [n for n in SCENARIOS if n not in LONG_ONLY])
def test_figures_converged_in_the_step_cheap(name, tmp_path):
    check(name, tmp_path, CHEAP_STOP.get(name))


@pytest.mark.long
@pytest.mark.parametrize("name", SCENARIOS)
def test_figures_converged_in_the_step(name, tmp_path):
    check(name, tmp_path, None)


@pytest.mark.long
def test_regenerated_energy_is_sensitive_to_the_floor(tmp_path):
    """Why the regenerated energy is the figure to watch: a change of the
    floor level by 1e-4 moves it by more than the 0.5 % the figures are held
    to, while the SEAT moves by less than 1e-4; and it does so alike at h and
    at h/4 (the sensitivity is the model's, not the step's: the two steps'
    changes agree within 0.2 % of the figure)."""
    changes = {}
    for h in (step_of("seat_regenerative"), step_of("seat_regenerative") / 4):
        base = figures("seat_regenerative", h, tmp_path / f"base{h}")
        moved = [figures("seat_regenerative", h, tmp_path / f"rms{k}_{h}", sets=[f"road.band_rms={v}"])
                 for k, v in enumerate(("2.0002", "1.9998"))]
        e0 = base["energy regenerated"]
        changes[h] = [m["energy regenerated"] / e0 - 1 for m in moved]
        print("step", h, "energy regenerated", e0, [m["energy regenerated"] for m in moved], changes[h])
        assert max(abs(c) for c in changes[h]) > TOLERANCE
        for m in moved:
            assert abs(m["SEAT (Wd)"] / base["SEAT (Wd)"] - 1) < 1e-4
    at_h, at_h4 = changes.values()
    for a, b in zip(at_h, at_h4):
        assert abs(a - b) < 2e-3
