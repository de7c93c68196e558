"""The harness on the FMU kinds it used to refuse, against fmpy running the
same FMU as the same kind: FMI 2.0 Model Exchange (the harness integrates
with its own Dormand-Prince 5(4) and event location; fmpy with CVode and
its root finding) and FMI 3.0 Co-Simulation (both masters call fmi3DoStep).

The FMUs are the hand-written C units of harness/cli/tests/c_fmus (the
harness's Rust tests check them against closed forms), compiled here with
`cc` and zipped as another tool would ship them:
- ball.fmu: a bouncing ball, FMI 2.0 ME with one event indicator;
- dahlquist_me.fmu: x' = -k x + u with a time event (a kick at t_kick);
- dahlquist3.fmu: the Dahlquist unit in FMI 3.0 CS, Euler inside fmi3DoStep.

And our units from $FMU_DIST: the quarter car's Model Exchange kinds (FMI
2.0 and 3.0) against its Co-Simulation kinds in a coupled run, and FMI 3.0
Co-Simulation against fmpy's.

Tolerances, and why:
- ME: both runs are compared with the closed form too. The harness runs at
  tolerance 1e-10 (`tolerance` in the scenario); fmpy's CVode at relative
  tolerance 1e-10. Away from the bounces (more than 2 ms from one), a height
  differs by the error of the bounce times located by each (CVode's root
  finding is within about 1e-10 s here, so |dh| <= |v| dt, v < 5 m/s) plus
  CVode's BDF error over 2 s: 1e-6 m covers both with margin (measured:
  5.6e-10 m; the harness against the closed form 1.3e-15 m, DOPRI5 being
  exact on parabolas) and is far below what a missed or doubled bounce
  gives (> 0.1 m).
- ME with the time event, the harness at its default tolerance (1e-6
  relative, DOPRI5's error per step): the exact solution is smooth between
  events and both integrators handle the event at t_kick itself (fmpy at
  nextEventTime, the harness stops there): 1e-5 absolute (measured: 4.1e-9
  against fmpy, 2.1e-9 against the exact solution).
- FMI 3.0 CS: the same binary, called with the same step sizes, repeats
  the same Euler recurrence: the results must be equal to the last bit.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"
C_FMUS = ROOT / "harness" / "cli" / "tests" / "c_fmus"


def harness(*args):
    if not HARNESS.exists():
        pytest.fail(f"{HARNESS} is missing: run `make fmus` (it builds the harness too)")
    r = subprocess.run([str(HARNESS), *map(str, args)], capture_output=True, text=True)
    if r.returncode != 0:
        raise AssertionError(f"harness {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def compile_unit(name: str, out: Path) -> Path:
    # LAX_TIME_EVENTS (me2.h): fmpy's CVode evaluates the right-hand side a
    # little past a time event before it handles it, which the strict build
    # of the Rust tests refuses.
    if shutil.which("cc") is None:
        pytest.fail("cc is needed to build the C test FMUs (make setup installs gcc)")
    lib = out / f"{name}.so"
    subprocess.run(
        ["cc", "-shared", "-fPIC", "-O1", "-std=c99", "-Wall", "-Werror", "-ffp-contract=off", "-DLAX_TIME_EVENTS",
         "-I", str(C_FMUS / "include"), "-o", str(lib), str(C_FMUS / f"{name}.c"), "-lm"],
        check=True,
    )
    return lib


def package(name: str, out: Path, platform: str) -> Path:
    lib = compile_unit(name, out)
    fmu = out / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(C_FMUS / f"{name}.xml", "modelDescription.xml")
        z.write(lib, f"binaries/{platform}/{name}.so")
    return fmu


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("kinds")
    return {
        "ball": package("ball", d, "linux64"),
        "dahlquist_me": package("dahlquist_me", d, "linux64"),
        "dahlquist3": package("dahlquist3", d, "x86_64-linux"),
    }


def read_results(path: Path):
    data = np.genfromtxt(path, delimiter=",", names=True, deletechars="")
    return data


def ball_closed_form(t, g=9.81, e=0.7, h0=1.0):
    t1 = np.sqrt(2 * h0 / g)
    bounces = [t1]
    if t < t1:
        return h0 - 0.5 * g * t * t, bounces
    tb, vb = t1, e * np.sqrt(2 * g * h0)
    while True:
        flight = 2 * vb / g
        if t < tb + flight:
            tau = t - tb
            return vb * tau - 0.5 * g * tau * tau, bounces
        tb += flight
        vb *= e
        bounces.append(tb)


def test_model_exchange_ball_harness_against_fmpy_cvode(fmus, tmp_path):
    scenario = tmp_path / "ball.toml"
    scenario.write_text(
        f'record = ["ball.h", "ball.v", "ball.bounces"]\n[experiment]\nstop = 2.0\nstep = 0.01\n'
        f'[instances.ball]\nfmu = "{fmus["ball"]}"\ninterface = "model-exchange"\ntolerance = 1e-10\n'
    )
    harness("run", scenario, "--out", tmp_path / "out")
    ours = read_results(tmp_path / "out" / "results.csv")
    theirs = simulate_fmu(
        str(fmus["ball"]), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
        stop_time=2.0, output_interval=0.01, output=["h", "v", "bounces"],
    )
    _, bounces = ball_closed_form(2.0)
    assert len(bounces) == 4
    t = ours["time"]
    away = np.array([min(abs(x - b) for b in bounces) > 2e-3 for x in t])
    fmpy_h = np.interp(t, theirs["time"], theirs["h"])
    exact = np.array([ball_closed_form(x)[0] for x in t])
    d_fmpy = np.max(np.abs(ours["ball.h"][away] - fmpy_h[away]))
    d_exact = np.max(np.abs(ours["ball.h"] - exact))
    print(f"ball: harness vs fmpy CVode {d_fmpy:.3e} m, harness vs closed form {d_exact:.3e} m")
    assert d_exact < 1e-9
    assert d_fmpy < 1e-6
    # Both count the same bounces at the end.
    assert ours["ball.bounces"][-1] == theirs["bounces"][-1] == 4


def test_model_exchange_time_event_harness_against_fmpy(fmus, tmp_path):
    starts = {"k": 2.0, "x0": 1.5, "u": 0.5, "t_kick": 0.55, "kick": 1.0}
    sets = [a for k, v in starts.items() for a in ("--set", f"{k}={v}")]
    harness("run", fmus["dahlquist_me"], *sets, "--stop", 2, "--step", 0.05, "--out", tmp_path / "out")
    ours = read_results(tmp_path / "out" / "results.csv")
    theirs = simulate_fmu(
        str(fmus["dahlquist_me"]), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
        stop_time=2.0, output_interval=0.05, start_values=starts, output=["x"],
    )
    t = ours["time"]

    def exact(t):
        free = lambda x0, t: 0.25 + (x0 - 0.25) * np.exp(-2 * t)
        return free(1.5, t) if t < 0.55 else free(free(1.5, 0.55) + 1.0, t - 0.55)

    keep = np.abs(t - 0.55) > 1e-9
    fmpy_x = np.interp(t, theirs["time"], theirs["x"])
    d_fmpy = np.max(np.abs(ours["x"][keep] - fmpy_x[keep]))
    d_exact = np.max(np.abs(ours["x"] - np.array([exact(x) for x in t])))
    print(f"time event: harness (default tolerance 1e-6) vs fmpy {d_fmpy:.3e}, vs exact {d_exact:.3e}")
    # The harness at its default tolerance (1e-6 relative): DOPRI5's global
    # error stays near it.
    assert d_exact < 1e-5
    assert d_fmpy < 1e-5
    assert abs(ours["x"][-1] - exact(2.0)) < 1e-5


def test_fmi3_co_simulation_harness_equals_fmpy(fmus, tmp_path):
    starts = {"k": 2.0, "x0": 1.5}
    harness("run", fmus["dahlquist3"], "--set", "k=2", "--set", "x0=1.5", "--out", tmp_path / "out")
    ours = read_results(tmp_path / "out" / "results.csv")
    theirs = simulate_fmu(
        str(fmus["dahlquist3"]), fmi_type="CoSimulation", stop_time=1.0, output_interval=0.1,
        start_values=starts, output=["x", "steps", "substeps", "halved"],
    )
    assert len(ours) == len(theirs) == 11
    np.testing.assert_array_equal(ours["time"], theirs["time"])
    # Bit for bit: the same binary, the same steps.
    assert ours["x"].tobytes() == theirs["x"].astype(float).tobytes(), (ours["x"], theirs["x"])
    np.testing.assert_array_equal(ours["steps"], theirs["steps"])
    np.testing.assert_array_equal(ours["substeps"], theirs["substeps"])
    np.testing.assert_array_equal(ours["halved"], theirs["halved"].astype(float))
    # And the closed form of the recurrence: x0 (1 - k h_int)^(10 m).
    assert abs(ours["x"][-1] - 1.5 * 0.98**100) < 1e-12


# ---------------------------------------------------------------- our units

DIST = Path(__import__("os").environ.get("FMU_DIST", ROOT / "dist")).resolve()


def dist_file(rel: str) -> Path:
    p = DIST / rel
    if not p.is_file():
        pytest.fail(f"{p} is missing: package the units (`cargo run --release -p fmu-pack -- --out dist`)", pytrace=False)
    return p


def bump_scenario(path: Path, suspension: Path, extra: str = "") -> Path:
    path.write_text(
        'connections = ["road.y -> suspension.y_road", "road.y_dot -> suspension.y_road_dot"]\n'
        'record = ["suspension.z_s", "suspension.z_u"]\n'
        "[experiment]\nstop = 1.0\nstep = 1e-3\nextrapolate_inputs = false\n"
        f'[instances.road]\nfmu = "{dist_file("road.fmu")}"\n'
        'parameters = { profile = "bump", speed = 8.3333333333 }\n'
        f'[instances.suspension]\nfmu = "{suspension}"\n{extra}'
    )
    return path


def test_our_suspension_model_exchange_against_its_co_simulation(tmp_path):
    """The quarter car over a speed bump: its Model Exchange kind, integrated
    by the harness at relative tolerance 1e-9, against its Co-Simulation kind
    (stepped exactly by the unit, matrix exponentials), both holding the
    road's inputs over each 1 ms step (extrapolate_inputs = false), so that
    only the integrators differ: 1e-7 of the signal's range (measured
    1.9e-10). The FMI 3.0 archive's kinds, the same model and the same
    integrators, must give the FMI 2.0 ones' numbers (measured: equal)."""
    me = "interface = \"model-exchange\"\ntolerance = 1e-9\n"
    runs = {}
    for name, fmu, extra in [
        ("cs", dist_file("suspension.fmu"), ""),
        ("me", dist_file("suspension.fmu"), me),
        ("me3", dist_file("fmi3/suspension.fmu"), me),
        ("cs3", dist_file("fmi3/suspension.fmu"), ""),
    ]:
        harness("run", bump_scenario(tmp_path / f"{name}.toml", fmu, extra), "--out", tmp_path / name)
        runs[name] = read_results(tmp_path / name / "results.csv")
    for n in ["suspension.z_s", "suspension.z_u"]:
        scale = np.max(np.abs(runs["cs"][n]))
        assert scale > 1e-3, f"{n} moved: {scale}"
        d_me = np.max(np.abs(runs["me"][n] - runs["cs"][n])) / scale
        d_me3 = np.max(np.abs(runs["me3"][n] - runs["me"][n])) / scale
        d_cs3 = np.max(np.abs(runs["cs3"][n] - runs["cs"][n])) / scale
        print(f"{n}: ME vs CS {d_me:.3e}, FMI 3.0 ME vs FMI 2.0 ME {d_me3:.3e}, FMI 3.0 CS vs FMI 2.0 CS {d_cs3:.3e} (of {scale:.4f} m)")
        assert d_me < 1e-7
        assert d_me3 < 1e-12
        assert d_cs3 < 1e-12


# road: the source whose outputs move when run alone (the other units sit at
# rest without inputs; their FMI 3.0 Co-Simulation is checked coupled, in
# the test above).
@pytest.mark.parametrize("unit", ["road"])
def test_our_fmi3_units_harness_equals_fmpy(unit, tmp_path):
    """dist/fmi3/<unit>.fmu alone with its DefaultExperiment (at most 0.5 s):
    the harness and fmpy call the same binary's fmi3DoStep with the same
    steps and start values, so the outputs are equal to rounding of the
    same arithmetic: 1e-12 of each signal's range (measured: equal)."""
    fmu = dist_file(f"fmi3/{unit}.fmu")
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    de = md.defaultExperiment
    stop = min(float(de.stopTime), 0.5)
    step = float(de.stepSize)
    harness("run", fmu, "--stop", stop, "--out", tmp_path / "out")
    ours = read_results(tmp_path / "out" / "results.csv")
    outputs = [n for n in ours.dtype.names if n != "time"]
    theirs = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=stop, output_interval=step, output=outputs)
    assert len(ours) == len(theirs)
    worst = 0.0
    for n in outputs:
        scale = max(np.max(np.abs(ours[n])), 1e-300)
        worst = max(worst, np.max(np.abs(ours[n] - theirs[n].astype(float))) / scale)
    print(f"{unit}: harness FMI 3.0 CS vs fmpy FMI 3.0 CS {worst:.3e} over {len(outputs)} outputs")
    assert worst <= 1e-12


def test_our_fmi3_model_exchange_harness_against_fmpy_cvode(tmp_path):
    """dist/fmi3/suspension.fmu as FMI 3.0 Model Exchange in both masters:
    `harness run --interface model-exchange` (its Dormand-Prince 5(4) at the
    FMU's DefaultExperiment tolerance, 1e-8, event location on the dense
    output) and fmpy.simulate_fmu(fmi_type="ModelExchange") (CVode at 1e-10,
    its root finding), the same constant wheel force (an input's start
    value) kicking the quarter car out of its rest into its bump and
    rebound stops (k_bump 1e5 N/m beyond 10 mm: four event indicators in
    play). Two integrators with their own error control and root finders:
    1e-6 of each output's range (measured: 7.4e-8, v_u)."""
    fmu = dist_file("fmi3/suspension.fmu")
    starts = {"f_unsprung": 3000.0, "k_bump": 1e5, "bump_gap": 0.01}
    stop, step = 1.0, 1e-3
    sets = [a for k, v in starts.items() for a in ("--set", f"{k}={v}")]
    outputs = ["z_s", "z_u", "v_s", "v_u", "defl", "f_bump", "f_spring_damper", "a_u"]
    harness("run", fmu, "--interface", "model-exchange", "--stop", stop, "--step", step, *sets,
            "--output-variable", ",".join(outputs), "--out", tmp_path / "h")
    ours = read_results(tmp_path / "h" / "results.csv")
    theirs = simulate_fmu(
        str(fmu), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10, stop_time=stop,
        output_interval=step, start_values=starts, output=outputs,
    )
    # fmpy records an event's instant twice (before and after) beside the
    # grid; compare on the harness's grid.
    grid = ours["time"]
    hit = ours["f_bump"] != 0
    assert (ours["f_bump"] > 0).any() and (ours["f_bump"] < 0).any() and (~hit).any(), "both stops hit and left"
    worst, which = 0.0, ""
    for n in outputs:
        # the right limit at each time (the last row of a repeated time)
        last = np.concatenate([np.diff(theirs["time"]) > 0, [True]])
        t_f, v_f = theirs["time"][last], theirs[n][last].astype(float)
        f = np.interp(grid, t_f, v_f)
        scale = np.ptp(ours[n])
        d = np.max(np.abs(ours[n] - f)) / scale
        if d > worst:
            worst, which = d, n
    print(f"suspension FMI 3.0 ME, harness vs fmpy CVode: largest difference {worst:.3e} of the range ({which})")
    assert worst < 1e-6, f"{which}: {worst:e}"
