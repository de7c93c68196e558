"""`harness run` with the options fmusim users type: --input-file (a CSV
input table by fmusim's rules), --output-interval, --output-variable; and
out-of-range values answered by the harness's own messages.

The independent comparison is fmpy's simulate_fmu(input=...) on the same
FMU with the same table: fmpy sets each input at the step's start time and
holds it over the step, as the harness does, so where the table has no jump
and no discrete change the two agree to rounding. At a jump or a discrete
change the rules differ (docs/interfaces.md, "Input tables"), which the
second test checks against hand-computed expectations instead."""

import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import fmu_file, simulate_fmpy
from test_harness import read_results

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"


def harness(*args):
    if not HARNESS.exists():
        pytest.fail(f"{HARNESS} is missing: run `make fmus` (it builds the harness too)")
    return subprocess.run([str(HARNESS), *map(str, args)], capture_output=True, text=True)


def read_csv(path):
    """A results.csv as a structured array, a field per column (test_harness.read_results)."""
    return read_results(path)


# Continuous inputs only, kinks between communication points (0.0305,
# 0.1205): linear interpolation, no jump, no discrete change.
RAMP = """time,f_cmd,travel_dot
0,0,0.02
0.0305,12,0.02
0.1205,-8,-0.03
0.2,4,0.05
"""


def test_input_file_output_interval_and_variables_match_fmpy(tmp_path):
    fmu = fmu_file("bldc_actuator")
    table = tmp_path / "ramp.csv"
    table.write_text(RAMP)
    wanted = ["f_act", "i_b", "e_consumed"]
    r = harness(
        "run", fmu, "--input-file", table, "--set", "motoring=true", "--stop", 0.25, "--step", 0.001,
        "--output-interval", 0.01, "--output-variable", "f_act,i_b", "--output-variable", "e_consumed",
        "--out", tmp_path / "h",
    )
    assert r.returncode == 0, r.stderr
    ours = read_csv(tmp_path / "h" / "results.csv")
    # --output-variable: exactly these columns, in the order given.
    assert list(ours.dtype.names) == ["time", *wanted]
    # --output-interval 0.01 at a step of 0.001: every 10th communication point, start and stop included.
    np.testing.assert_allclose(ours["time"], np.linspace(0, 0.25, 26), rtol=0, atol=1e-12)

    signals = np.genfromtxt(table, delimiter=",", names=True, dtype=float)
    ref = simulate_fmpy(fmu, step=0.001, stop_time=0.25, start_values={"motoring": True}, output=wanted, input=signals)
    ref = ref[::10]
    np.testing.assert_allclose(ref["time"], ours["time"], rtol=0, atol=1e-12)
    for name in wanted:
        scale = np.max(np.abs(ref[name]))
        assert scale > 1e-3, f"{name} stays at zero: the inputs did not reach the FMU"
        err = np.max(np.abs(ours[name] - ref[name])) / scale
        assert err <= 1e-9, f"{name}: harness and fmpy differ by {err:.3e} of its largest value"


def test_discrete_inputs_step_at_their_row_and_jumps_take_the_later_row(tmp_path):
    """motoring (a Boolean) switches on at 0.1 (a communication point) and
    the braking resistance is open before: f_act is exactly 0 up to and
    including the row at 0.1 (the step to 0.1 ran with motoring off), and
    not 0 at 0.101 (the step from 0.1 ran with it on: the row at 0.1 holds
    from 0.1, fmusim's rule). f_cmd jumps from 30 N to -30 N at 0.2 (two
    rows at 0.2): the step from 0.2 already sees -30 N, so the force
    falls from there, while a table without the jump row (30 N held to
    0.2, then -30 N from 0.201 on) lags it by a step."""
    fmu = fmu_file("bldc_actuator")
    table = tmp_path / "steps.csv"
    table.write_text("time,motoring,f_cmd\n0,0,30\n0.1,1,30\n0.2,1,30\n0.2,1,-30\n0.3,1,-30\n")
    r = harness("run", fmu, "--input-file", table, "--stop", 0.3, "--step", 0.001, "--out", tmp_path / "a")
    assert r.returncode == 0, r.stderr
    a = read_csv(tmp_path / "a" / "results.csv")
    t, f = a["time"], a["f_act"]
    at = lambda x: int(np.argmin(np.abs(t - x)))  # noqa: E731
    assert np.all(f[: at(0.1) + 1] == 0.0), "f_act moved before motoring was on"
    assert f[at(0.101)] != 0.0, "the step from 0.1 did not see motoring = 1"
    assert f[at(0.2)] > 20.0, "the force had not settled near +30 N before the jump"
    # The same table with the jump one step later (30 N to 0.201): equal up to 0.2, different after.
    late = tmp_path / "late.csv"
    late.write_text("time,motoring,f_cmd\n0,0,30\n0.1,1,30\n0.2005,1,30\n0.2005,1,-30\n0.3,1,-30\n")
    r = harness("run", fmu, "--input-file", late, "--stop", 0.3, "--step", 0.001, "--out", tmp_path / "b")
    assert r.returncode == 0, r.stderr
    b = read_csv(tmp_path / "b" / "results.csv")["f_act"]
    np.testing.assert_array_equal(f[: at(0.2) + 1], b[: at(0.2) + 1])
    assert f[at(0.201)] < b[at(0.201)], "the jump at 0.2 did not act on the step from 0.2"


@pytest.mark.parametrize(
    "text,words",
    [
        ("time,nope\n0,1\n", "column 'nope': bldc_actuator has no variable 'nope'"),
        ("time,f_act\n0,1\n", "column 'f_act': 'f_act' is not an input of bldc_actuator"),
        ("time,f_cmd\n0,1\n0.2,2\n0.1,3\n", "line 4: time 0.1 s is before the previous row's 0.2 s"),
        ("time,f_cmd,motoring\n0,1,0\n0.1,x,1\n", "line 3, column 'f_cmd': 'x' is not a finite number"),
        ("time,f_cmd,motoring\n0,1,0\n0.1,2,2\n", "line 3, column 'motoring': '2' is not a Boolean"),
        ("time,f_cmd\n0,1,5\n", "line 2"),
        ("time,f_cmd\n", "no rows after the header"),
    ],
)
def test_bad_input_tables_are_refused_with_file_line_and_column(tmp_path, text, words):
    table = tmp_path / "bad.csv"
    table.write_text(text)
    r = harness("run", fmu_file("bldc_actuator"), "--input-file", table, "--out", tmp_path / "o")
    assert r.returncode == 2, r.stderr
    assert str(table) in r.stderr and words in r.stderr, r.stderr
    assert not (tmp_path / "o" / "results.csv").exists()


def test_a_connected_input_is_refused_in_a_scenario(tmp_path):
    table = tmp_path / "in.csv"
    table.write_text("time,suspension.y_road\n0,0\n1,0.01\n")
    r = harness("run", ROOT / "scenarios" / "speed_bump.toml", "--input-file", table, "--out", tmp_path / "o")
    assert r.returncode == 2, r.stderr
    assert "column 'suspension.y_road': suspension.y_road is fed by the connection" in r.stderr, r.stderr


@pytest.mark.parametrize(
    "args,words",
    [
        (["--stop", "-1"], "stop = -1 s is not after start = 0 s"),
        (["--step", "-0.1"], "experiment.step: -0.1 must be a positive number of seconds"),
        (["--step", "0"], "experiment.step: 0 must be a positive number of seconds"),
        (["--stop", "nan"], "NaN is not a finite number of seconds"),
        (["--stop", "1e300"], "from 0 s to 1e300 s"),
        (["--output-interval", "-0.01"], "experiment.output_interval: -0.01 must be a positive number of seconds"),
        (["--output-interval", "0.0015"], "0.0015 s is not a whole multiple of the communication step of 0.001 s"),
        (["--output-interval", "0.0001"], "0.0001 s is shorter than the communication step of 0.001 s"),
        (["--max-steps", "-1"], "-1 steps: must be at least 1"),
        (["--max-steps", "0"], "0 steps: must be at least 1"),
    ],
)
def test_out_of_range_values_get_the_harness_messages(tmp_path, args, words):
    r = harness("run", fmu_file("bldc_actuator"), *args, "--out", tmp_path / "o")
    assert r.returncode == 2, r.stderr
    assert words in r.stderr, r.stderr
    assert "unexpected argument" not in r.stderr


@pytest.mark.parametrize(
    "args,words",
    [
        (["diagnose", "SCEN", "--measured", "none.csv", "--skip", "-1"], "--skip -1: must be a finite number of seconds"),
        (["diagnose", "SCEN", "--measured", "none.csv", "--max-delay", "-0.5"], "--max-delay -0.5: must be a finite"),
        (["diagnose", "SCEN", "--measured", "none.csv", "--threads", "0"], "must be at least 1"),
        (["sweep", "SCEN", "--vary", "suspension.c_s=1000..2000:2", "--stop", "-1", "--plan-only"],
         "experiment.stop: stop = -1 s is not after start = 0 s"),
    ],
)
def test_other_subcommands_answer_negative_values_with_their_range(tmp_path, args, words):
    args = [str(ROOT / "scenarios" / "speed_bump.toml") if a == "SCEN" else a for a in args]
    r = harness(*args, "--out", tmp_path / "o")
    assert r.returncode == 2, r.stderr
    assert words in r.stderr, r.stderr
    assert "unexpected argument" not in r.stderr
