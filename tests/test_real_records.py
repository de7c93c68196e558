"""The measured-data loop (`harness diagnose`) on records no code of this
project made: `truth.py` simulates small scipy models with their own
parameterization (physical k, c, m, theta; not the project's FMUs) and
samples them like a DAQ (anti-aliased, 64 Hz or 200 Hz, noise, a DC offset,
a reversed polarity, time printed to 5 digits, the record starting in steady
state). The loop is told only the scenario and, where the test says so,
which parameters are uncertain and their boxes.

The truth's parameters are converted to the lumped beam's by hand here:
f_n = sqrt(k/m)/(2 pi), zeta = c/(2 sqrt(k m)), m_modal = m, coupling =
theta, c_electrode = C_p, r_load = R (the same equations, docs in
fmus/piezo_beam/README.md, "lumped")."""

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

import truth
from conftest import DIST

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"

# The shaker harvester of truth.linear_harvester with a load near its optimum
# (R = 1/(omega C_p) at 9 Hz is 177 kOhm).
TRUE = dict(m=0.05, k=0.05 * (2 * math.pi * 9.0) ** 2, c=2 * 0.02 * 0.05 * 2 * math.pi * 9.0, theta=1e-3, C_p=100e-9, R=1.5e5)
LUMPED_TRUE = {"f_n": 9.0, "zeta": 0.02, "m_modal": 0.05, "coupling": 1e-3, "c_electrode": 100e-9}
# What a datasheet or a first guess would say: the modal mass, the coupling
# and the capacitance 30 to 50 times off, the frequency and the damping 2.2
# and 2.5 times.
LUMPED_NOMINAL = {"f_n": 20.0, "zeta": 0.05, "m_modal": 1e-3, "coupling": 5e-2, "c_electrode": 3e-9}
BOXES = {"f_n": (1.0, 300.0), "zeta": (0.002, 0.3), "m_modal": (1e-4, 1.0), "coupling": (1e-5, 0.1), "c_electrode": (1e-10, 1e-5)}


def diagnose(scenario: Path, record: Path, out: Path, *extra) -> dict:
    if not HARNESS.exists():
        pytest.fail(f"{HARNESS} is missing: run `make fmus`")
    r = subprocess.run([str(HARNESS), "diagnose", str(scenario), "--measured", str(record), "--out", str(out), *map(str, extra)], capture_output=True, text=True)
    assert r.returncode == 0, f"diagnose failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    report = json.loads((out / "report.json").read_text())
    print((out / "report.md").read_text())
    return report


def beam_scenario(path: Path, values: dict, stop: float, uncertain: bool, *, amplitude: float = 1.0,
                  frequency: float = 9.0, step: str = "4e-3", r_load: float = TRUE["R"]) -> Path:
    """The lumped beam on the road's harmonic base acceleration (replaced by
    the record's column when diagnosed), with `values` and, if `uncertain`,
    the boxes BOXES."""
    params = ", ".join(f"{k} = {v!r}" for k, v in values.items())
    text = f'''
connections = ["road.y_ddot -> piezo_beam.a_base"]
record = ["road.y_ddot", "piezo_beam.v", "piezo_beam.w_tip_abs_dot"]

[experiment]
start = 0.0
stop = {stop}
step = {step}
algorithm = "gauss-seidel"

[instances.road]
fmu = "{DIST / 'road.fmu'}"
parameters = {{ profile = "harmonic", amplitude = {amplitude!r}, frequency = {frequency!r} }}

[instances.piezo_beam]
fmu = "{DIST / 'piezo_beam.fmu'}"
parameters = {{ parameterization = "lumped", load = "internal", r_load = {r_load!r}, {params} }}
'''
    if uncertain:
        text += "\n[uncertain]\n" + "".join(f'"piezo_beam.{k}" = [{lo!r}, {hi!r}]\n' for k, (lo, hi) in BOXES.items())
    path.write_text(text)
    return path


def harvester_record(path: Path, seed: int, duration: float = 12.0, **model) -> None:
    """A shaker record at 64 Hz (6 samples per period at the dominant 10.7 Hz):
    base acceleration, the voltage across the load with its polarity reversed
    and a 0.3 V offset, and a vibrometer's absolute tip velocity; 2 % noise on
    the responses, 0.5 % on the acceleration; time printed to 5 digits; steady
    state from the first sample."""
    t, s = truth.linear_harvester(drive="random", duration=duration, **{**TRUE, **model})
    d = truth.Daq(
        fs=64.0,
        noise={"piezo_beam.v": 0.02, "piezo_beam.w_tip_abs_dot": 0.02, "road.y_ddot": 0.005},
        offset={"piezo_beam.v": 0.3},
        sign={"piezo_beam.v": -1},
        time_digits=5,
        seed=seed,
    )
    cols = {"road.y_ddot": s["a"], "piezo_beam.v": s["V"], "piezo_beam.w_tip_abs_dot": s["u"]}
    times, rec = truth.daq(t, cols, d, duration=duration)
    truth.write_record(path, times, rec, time_digits=5)


def test_noise_alone_at_64_hz_is_none(tmp_path):
    """The model with the truth's values: only noise is left. The floor must be
    the noise (2 %), not the signal that 4th differences see at 6 samples per
    period; the reversed polarity and the offset are found and reported."""
    rec = tmp_path / "record.csv"
    harvester_record(rec, seed=4)
    scen = beam_scenario(tmp_path / "beam.toml", LUMPED_TRUE, 12.0, uncertain=False)
    r = diagnose(scen, rec, tmp_path / "out")
    assert r["verdict"] == "none", r["notes"]
    c = r["conditioning"]
    assert c["timestamps"]["regularized"] and 1e-3 < c["timestamps"]["jitter"] < 0.5
    assert abs(c["timestamps"]["sample_rate"] / 64.0 - 1) < 1e-6
    assert 5.0 < c["samples_per_period"] < 8.0
    # The replay keeps the acceleration's amplitude at 6 samples per period
    # (0.9995 of it; integrating twice by the trapezoidal rule and letting the
    # road's spline differentiate that gave 0.997). What is left of the
    # mismatch is mostly the 0.5 % noise on the recorded acceleration.
    assert abs(c["replay"][0]["amplitude_ratio"] - 1) < 0.002, c["replay"]
    assert c["replay"][0]["nrmse"] < 0.006, c["replay"]
    # The replay's step is halved: the input interpolation loses 0.15 % of
    # the amplitude at 2 ms, within a tenth of the 2 % floor (0.6 % at 4 ms).
    assert c["step_scenario"] == 4e-3 and c["step"] == 2e-3, c
    # The noise estimate is the noise added: 2 % of each response's rms.
    for ch in ("piezo_beam.v", "piezo_beam.w_tip_abs_dot"):
        assert 0.016 < r["noise_sigma"][ch] / np.std(np.genfromtxt(rec, delimiter=",", names=True, deletechars="")[ch]) < 0.025, (ch, r["noise_sigma"])
    assert r["layer_before"]["piezo_beam.v"]["sign"] == -1.0
    assert abs(r["layer_before"]["piezo_beam.v"]["offset"] - 0.3) < 0.15
    assert r["layer_before"]["piezo_beam.w_tip_abs_dot"]["sign"] == 1.0
    # The record starts in steady state: a start-up window is skipped.
    assert c["skip"] > 0.3 and c["skip_source"] == "the model's decay"


@pytest.mark.long
def test_far_off_parameters_are_calibrated_and_the_polarity_found(tmp_path):
    """Nominal values 30-50 times off the truth (m_modal, coupling,
    c_electrode; f_n and zeta 2-2.5 times), a reversed voltage: the verdict
    is `parameter` with the polarity reported as such, the held-out error within
    1.5 x the floor, every parameter within 10 % of the truth. (The modal
    mass and the mechanical damping trade along a shallow valley: at the
    scenario's 4 ms step the input interpolation's 0.6 % amplitude loss
    alone pulled them to -14 %; the replay's step is refined until that loss
    is a tenth of the floor, docs/measured_data.md.)"""
    rec = tmp_path / "record.csv"
    harvester_record(rec, seed=4)
    scen = beam_scenario(tmp_path / "beam.toml", LUMPED_NOMINAL, 12.0, uncertain=True)
    r = diagnose(scen, rec, tmp_path / "out")
    assert r["error_before"]["total"] > 0.9, "the nominal model is far off"
    assert r["verdict"] == "parameter", r["notes"]
    assert r["layer_after"]["piezo_beam.v"]["sign"] == -1.0
    assert any("polarity is reversed" in n for n in r["notes"])
    assert not any(c["effect"] == "sensor_delay" for c in r["selected"])
    assert r["error_after"]["held_out"] <= 1.5 * r["noise_floor_held_out"]
    assert r["error_after"]["total"] <= 1.5 * r["noise_floor"]
    p = r["calibration"]["parameters"]
    for name in LUMPED_TRUE:
        assert abs(p[f"piezo_beam.{name}"] / LUMPED_TRUE[name] - 1) < 0.10, (name, p)
    c = r["conditioning"]
    assert c["step_scenario"] == 4e-3 and c["step"] == 2e-3, c
    assert c["input_interpolation_loss"] <= 0.1 * r["noise_floor"] * 1.1, c
    assert r["calibration"]["at_bound"] == []
    assert r["error_before"]["total"] > 20 * r["error_after"]["total"]


@pytest.mark.long
def test_a_long_record_is_calibrated_on_a_window_then_on_all_of_it(tmp_path):
    """The far-off harvester on a 64 s record (`make bench-diagnose`'s real
    record): the global search scores a window of 48 dominant periods (its
    driving table cut after it), least squares finishes on the whole fit
    part. The verdict, the polarity and the floor as on 12 s; every
    parameter within 5 % of the truth (the modal mass and the damping end
    about 3 % low, the share of the replay's interpolation loss left, as on
    12 s), and fewer simulations than the 2,494 of the search over the whole
    record."""
    rec = tmp_path / "record.csv"
    harvester_record(rec, seed=4, duration=64.0)
    scen = beam_scenario(tmp_path / "beam.toml", LUMPED_NOMINAL, 64.0, uncertain=True)
    r = diagnose(scen, rec, tmp_path / "out")
    assert r["error_before"]["total"] > 0.9, "the nominal model is far off"
    assert r["verdict"] == "parameter", r["notes"]
    assert r["layer_after"]["piezo_beam.v"]["sign"] == -1.0
    assert r["error_after"]["held_out"] <= 1.5 * r["noise_floor_held_out"]
    assert r["error_after"]["total"] <= 1.5 * r["noise_floor"]
    p = r["calibration"]["parameters"]
    for name in LUMPED_TRUE:
        assert abs(p[f"piezo_beam.{name}"] / LUMPED_TRUE[name] - 1) < 0.05, (name, p)
    assert r["calibration"]["at_bound"] == []
    assert any("scored a window of the fit part" in n for n in r["notes"]), r["notes"]
    table = np.genfromtxt(tmp_path / "out" / "driving_road_window.csv", delimiter=",", names=True)
    assert 3.0 < table["time"][-1] < 10.0, table["time"][-1]
    assert r["calibration"]["simulations"] < 2000, r["calibration"]


def test_an_effect_outside_the_vocabulary_is_unexplained(tmp_path):
    """A quarter car on a rig whose strut has a Maxwell element (a spring in
    series with a damper): no effect of the vocabulary is that. At 200 Hz,
    2 % noise, starting in motion: `unexplained`, no fix proposed."""
    rec = tmp_path / "record.csv"
    quarter_car_record(rec, effect="maxwell")
    r = diagnose(quarter_car_scenario(tmp_path / "qc.toml"), rec, tmp_path / "out")
    assert r["error_before"]["total"] > 3 * r["noise_floor"]
    assert r["verdict"] == "unexplained", r["selected"]
    assert r["selected"] == []


def quarter_car_scenario(path: Path) -> Path:
    path.write_text(f'''
connections = ["road.y -> suspension.y_road", "road.y_dot -> suspension.y_road_dot"]
record = ["road.y", "suspension.z_s", "suspension.z_u"]

[experiment]
start = 0.0
stop = 12.0
step = 1e-3
algorithm = "gauss-seidel"

[instances.road]
fmu = "{DIST / 'road.fmu'}"

[instances.suspension]
fmu = "{DIST / 'suspension.fmu'}"
''')
    return path


def quarter_car_record(path: Path, **model) -> None:
    t, s = truth.quarter_car_rig(duration=12.0, **model)
    d = truth.Daq(fs=200.0, noise={"suspension.z_s": 0.02, "suspension.z_u": 0.02}, offset={"suspension.z_s": 0.004}, time_digits=5, seed=3)
    cols = {"road.y": s["y"], "suspension.z_s": s["z_s"], "suspension.z_u": s["z_u"]}
    times, rec = truth.daq(t, cols, d, duration=12.0)
    truth.write_record(path, times, rec, time_digits=5)


# The double-well harvester of truth.bistable_harvester (m 20 g, -k1 x + k3 x^3
# with k1 = 20 N/m, k3 = 8e5 N/m^3: wells at +-5 mm; c 0.0358 N s/m; theta
# 1e-3 N/V, C_p 100 nF, R 1 MOhm) driven at 4 Hz, 3.4 m/s^2: a large
# period-1 orbit between the wells. The scenario knows the beam as it was
# before the magnets were fitted: its natural frequency 10 Hz (so k = m (2 pi
# 10)^2 = 78.96 N/m, and zeta = c / (2 m omega_n)), and no magnet. In the
# lumped beam the magnets are k_magnet (a negative stiffness) and k_cubic:
# -k1 = k - k_magnet, so k_magnet = k + k1.
BISTABLE = dict(m=0.02, k1=20.0, k3=8.0e5, theta=1e-3, C_p=100e-9, R=1e6)
BISTABLE_C = 2 * 0.02 * 0.02 * math.sqrt(2 * 20.0 / 0.02)
BEAM_F_N = 10.0
BEAM_K = 0.02 * (2 * math.pi * BEAM_F_N) ** 2


def bistable_scenario(path: Path, stop: float) -> Path:
    zeta = BISTABLE_C / (2 * BISTABLE["m"] * 2 * math.pi * BEAM_F_N)
    values = {"f_n": BEAM_F_N, "zeta": zeta, "m_modal": BISTABLE["m"], "coupling": BISTABLE["theta"], "c_electrode": BISTABLE["C_p"]}
    return beam_scenario(path, values, stop, uncertain=False, amplitude=3.4, frequency=4.0, step="1e-3", r_load=BISTABLE["R"])


def double_well_diagnosis(tmp_path: Path, seed: int, **model) -> tuple[dict, np.ndarray]:
    """A 16 s, 1 kHz record of the double-well truth (BISTABLE with `model`)
    in interwell motion, the voltage reversed with a 0.2 V offset, 2 % noise
    on the responses, diagnosed on the beam that knows no magnet: (report,
    the truth's wells)."""
    duration = 16.0
    t, s, wells = truth.bistable_harvester(duration=duration, c=BISTABLE_C, **{**BISTABLE, **model})
    assert np.min(s["x"]) < wells[0] and np.max(s["x"]) > wells[1], "interwell motion"
    d = truth.Daq(fs=1000.0, noise={"piezo_beam.v": 0.02, "piezo_beam.w_tip_abs_dot": 0.02, "road.y_ddot": 0.005},
                  offset={"piezo_beam.v": 0.2}, sign={"piezo_beam.v": -1}, time_digits=5, seed=seed)
    times, rec = truth.daq(t, {"road.y_ddot": s["a"], "piezo_beam.v": s["V"], "piezo_beam.w_tip_abs_dot": s["u"]}, d, duration=duration)
    record = truth.write_record(tmp_path / "record.csv", times, rec, time_digits=5)
    return diagnose(bistable_scenario(tmp_path / "beam.toml", duration), record, tmp_path / "out"), wells


@pytest.mark.long
def test_a_symmetric_double_well_is_the_bistable_stiffness(tmp_path):
    """Magnets make the beam bistable; the scenario does not know. A 1 kHz
    record, 16 s in steady interwell motion, voltage reversed with an offset,
    2 % noise: verdict `effect`, bistable_stiffness with k_magnet and k_cubic
    within 15 % of the truth's, the held-out error at least 5x lower than
    before."""
    r, _ = double_well_diagnosis(tmp_path, seed=7)
    assert r["verdict"] == "effect", r["notes"]
    assert [c["effect"] for c in r["selected"]] == ["bistable_stiffness"], r["selected"]
    p = r["selected"][0]["parameters"]
    assert abs(p["k_magnet"] / (BEAM_K + BISTABLE["k1"]) - 1) < 0.15, p
    assert abs(p["k_cubic"] / BISTABLE["k3"] - 1) < 0.15, p
    assert r["error_before"]["held_out"] >= 5 * r["error_after"]["held_out"], (r["error_before"], r["error_after"])
    assert r["layer_after"]["piezo_beam.v"]["sign"] == -1.0


def test_strut_friction_on_a_rig_record_is_found(tmp_path):
    """The wheel side: the quarter car on a hydraulic rig whose strut has
    Coulomb friction (100 N, smoothed over 1 mm/s), random rig motion, 200 Hz,
    2 % noise, an offset on the body channel, starting in motion: verdict
    `effect`, strut_friction within 15 %, the held-out error at least 3x
    lower than before."""
    rec = tmp_path / "record.csv"
    quarter_car_record(rec, effect="coulomb", f_c=100.0)
    r = diagnose(quarter_car_scenario(tmp_path / "qc.toml"), rec, tmp_path / "out")
    assert r["verdict"] == "effect", r["notes"]
    assert [c["effect"] for c in r["selected"]] == ["strut_friction"], r["selected"]
    f = r["selected"][0]["parameters"]["f_coulomb"]
    assert abs(f / 100.0 - 1) < 0.15, f
    assert r["error_before"]["held_out"] >= 3 * r["error_after"]["held_out"], (r["error_before"], r["error_after"])


# The same beam with its magnets tilted: +k2 x^2 in the restoring force
# (the lumped beam's k_quad w^2, the same sign), wells at -6.1 and +4.1 mm.
# Driven at 4 Hz, 10 m/s^2: a period-1 orbit from -12 to +8 mm. Started from
# rest at the centre (as the beam unit starts) or in the right well it is the
# same orbit within 1e-3 of its spread after 8 s; from the left well the
# beam finds another. From rest it settles within 3-7 s, and so do beams
# with k2 0-2000 N/m^2, k1 18-22 N/m, k3 7e5-9e5 N/m^3 (a fit's
# neighbourhood). At 4 m/s^2 it did not: the transient from rest is chaotic
# for 14 s, and neighbouring parameters end on other orbits, which leaves a
# fit nothing smooth to descend.
ASYMMETRIC_K2 = 1600.0
ASYMMETRIC_DRIVE = 10.0


@pytest.mark.long
def test_an_asymmetric_double_well_is_the_bistable_stiffness_with_a_tilt(tmp_path):
    """Tilted magnets: the double well is asymmetric. A 1 kHz record, 16 s of
    interwell motion under a sine (the loop starts the model 8 s early on
    it), voltage reversed with an offset, 2 % noise: verdict
    `effect`, bistable_stiffness and asymmetric_well (traced on top of it,
    then refined together), k_magnet, k_cubic and k_quad within 15 % of the
    truth's, the held-out error at least 5x lower than before."""
    r, wells = double_well_diagnosis(tmp_path, seed=11, k2=ASYMMETRIC_K2, amplitude=ASYMMETRIC_DRIVE)
    assert wells[1] < 0.7 * -wells[0], "unequal wells"
    assert r["verdict"] == "effect", r["notes"]
    assert [c["effect"] for c in r["selected"]] == ["bistable_stiffness", "asymmetric_well"], r["selected"]
    p = {k: v for c in r["selected"] for k, v in c["parameters"].items()}
    assert abs(p["k_magnet"] / (BEAM_K + BISTABLE["k1"]) - 1) < 0.15, p
    assert abs(p["k_cubic"] / BISTABLE["k3"] - 1) < 0.15, p
    assert abs(p["k_quad"] / ASYMMETRIC_K2 - 1) < 0.15, p
    assert r["error_before"]["held_out"] >= 5 * r["error_after"]["held_out"], (r["error_before"], r["error_after"])
    assert r["layer_after"]["piezo_beam.v"]["sign"] == -1.0
