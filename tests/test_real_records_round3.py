"""The measured-data loop (`harness diagnose`) on records no code of this
project made, round 3: four cases that the first two rounds
(tests/test_real_records.py) did not reach.

1. A double well driven at twice its answer: the in-well orbit of the
   magnet-bistable beam period-doubles (drive 16 Hz, answer 8 Hz), a
   sub-harmonic no linear model makes, sampled at 64 Hz through an
   anti-alias filter flat to 25 Hz.
2. A magnet-stiffened beam moving a little in one well, whose stiffness
   about the well (2 k1) is 5.2 times what the scenario's box of f_n allows.
3. A lightly damped two-mass chain (read as the quarter car on a rig) in
   steady state under a 4 Hz sine dwell, 50 Hz DAQ, the base
   accelerometer carrying 15 % noise, five parameters uncertain.
4. The seat of scenarios/seat_passive.toml with friction mu_s = 0.04 under a
   broadband floor, 1 kHz, 1 % noise; the scenario diagnosed has no friction.

Each test asserts what the loop should do (the target), not what it does
today; the module's own numbers are printed (`pytest -s`). The truths are
tests/truth.py's (their own parameterization; tests/test_truth.py checks
each against a closed form, an energy balance or a bifurcation), sampled by
its DAQ. The beam's parameters are mapped by hand as in
tests/test_real_records.py: the truth's -k1 x + k3 x^3 is the lumped beam's
(k_tip - k_magnet) w + k_cubic w^3 with k_tip = m (2 pi f_n)^2.

Every diagnosis runs with --threads 1 (the machines that run them are
shared)."""

import json
import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import truth
from conftest import DIST
from test_real_records import BEAM_F_N, BEAM_K, BISTABLE, BISTABLE_C, beam_scenario

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"
TWO_PI = 2 * math.pi


def diagnose(scenario: Path, record: Path, out: Path, *extra) -> dict:
    """`harness diagnose` on one thread; the report, with the wall time in
    report["_seconds"]."""
    if not HARNESS.exists():
        pytest.fail(f"{HARNESS} is missing: run `make fmus`")
    t0 = time.monotonic()
    r = subprocess.run(
        [str(HARNESS), "diagnose", str(scenario), "--measured", str(record), "--out", str(out), "--threads", "1", *map(str, extra)],
        capture_output=True,
        text=True,
    )
    seconds = time.monotonic() - t0
    assert r.returncode == 0, f"diagnose failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    report = json.loads((out / "report.json").read_text())
    report["_seconds"] = seconds
    print((out / "report.md").read_text()[:20000])
    return report


def summary(r: dict, truth_values: dict | None = None) -> str:
    """One paragraph: verdict, errors, floor, what was selected, against the truth."""
    sel = "; ".join(f"{c['effect']} {c['parameters']}" for c in r["selected"]) or "nothing"
    cal = (r.get("calibration") or {}).get("parameters")
    text = (
        f"verdict {r['verdict']}; held-out error {r['error_before']['held_out']:.4f} -> {r['error_after']['held_out']:.4f} "
        f"(floor {r['noise_floor_held_out']:.4f}: measured {r['noise_floor_measured'][1]:.4f}, drive {r['noise_floor_drive'][1]:.4f}); "
        f"skip {r['conditioning']['skip']:.3f} s; selected: {sel}; calibration: {cal}; {r['_seconds']:.1f} s"
    )
    if truth_values:
        text += f"; truth: {truth_values}"
    print(text)
    return text


def phasor_on_grid(y: np.ndarray, fs: float, f: float) -> complex:
    """Least squares y ~ p sin + q cos + c on the uniform grid k / fs (not
    the printed, rounded times): p + i q."""
    t = np.arange(y.size) / fs
    w = TWO_PI * f
    M = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    (p, q, _), *_ = np.linalg.lstsq(M, y, rcond=None)
    return complex(p, q)


def lumped_values(m: float, c: float, f_n: float, theta: float = 1e-3, C_p: float = 100e-9) -> dict:
    """The lumped beam's parameters for a truth of mass m and damping
    coefficient c whose beam is declared at f_n (zeta = c / (2 m omega_n))."""
    return {"f_n": f_n, "zeta": c / (2 * m * TWO_PI * f_n), "m_modal": m, "coupling": theta, "c_electrode": C_p}


# ====================================================================== 1. period doubling

# The double-well beam of tests/test_real_records.py (m 20 g, k1 20 N/m,
# k3 8e5 N/m^3: wells at +-5 mm, in-well frequency 7.12 Hz; zeta 0.02 in the
# well; theta 1e-3 N/V, 100 nF, 1 MOhm) driven at 16 Hz, 5.5 m/s^2: an
# in-well orbit (3.4 to 6.7 mm in the right well) that repeats every two
# drive periods, its voltage's line at 8 Hz (12.6 V) above the one at
# 16 Hz (7.4 V). At 2 m/s^2 it is period one. The window was scanned at
# 16 Hz: 4.5-7 m/s^2 gave this orbit from all 15 starts tried (either
# well, the centre, +-0.1 m/s); at 5.5 m/s^2 also with k1 +-10 %, k3
# +-15 % and c -20/+25 % from three starts each (135 runs, all period 2):
# not chaotic. From rest at the centre (where the beam unit starts) it
# settles to 1e-4 of the well distance in 5.4 s; the loop's lead-in on a
# sine is 100 drive periods, 6.25 s. (At 14 Hz and 3.5-4 m/s^2 the
# period-1 orbit at the bottom of the well coexists with it, and at 13-14 Hz
# above 5 m/s^2, or 15 Hz at 8 m/s^2, starts end on no period of 1-8 drive
# periods; at 16 Hz the line at 3f, 24 Hz, is inside the DAQ's flat band.)
# The beam with the truth's own k_magnet and k_cubic, started at rest at the
# centre on the loop's lead-in, settles on the mirror orbit in the other
# well (its 8 Hz line 90 degrees off the record's, the 16 Hz line the same
# up to the reversed polarity): held-out error 1.28 (harness of 24 Dec). A
# period-2 orbit in a symmetric double well has four versions (two wells,
# two phases); the fit must find the record's, not only the parameters.
PD_FREQ = 16.0
PD_DRIVE = 5.5
PD_DURATION = 16.0


def _period(x: np.ndarray, n: int, periods: int) -> int:
    """1, 2 or 0 (neither) for a signal sampled n times a drive period."""
    span = np.ptp(x)
    for q in (1, 2):
        if max(np.max(np.abs(x[(k + q) * n : (k + q + 1) * n] - x[k * n : (k + 1) * n])) for k in range(periods - q)) < 1e-5 * span:
            return q
    return 0


@pytest.mark.long
def test_a_period_doubled_double_well_is_the_bistable_stiffness(tmp_path):
    """The beam answers at f to a drive at 2f; the scenario knows no magnet.
    64 Hz (8 samples per period of the answer, 4 of the drive), anti-alias
    filter flat to 25 Hz, voltage reversed with a 0.2 V offset, 2 % noise on
    the responses, 0.5 % on the acceleration, 16 s in steady state:
    verdict `effect`, bistable_stiffness alone, k_magnet and k_cubic within
    15 % of the truth's, the held-out error at least 5 times lower than
    before, and a floor whose parts are the record's: the responses' own
    2 % noise, and the drive's 0.5 % noise as the truth itself answers it
    (the 8 Hz answer lies near the 7.1 Hz in-well resonance, which
    amplifies that noise several times)."""
    m, k1, k3 = BISTABLE["m"], BISTABLE["k1"], BISTABLE["k3"]
    # The orbit is period 2 and stays so for neighbouring parameters.
    n = 40
    for dk1, dk3, dc in ((1, 1, 1), (0.95, 1, 1), (1.05, 1, 1), (1, 0.9, 1), (1, 1.1, 1), (1, 1, 0.8), (1, 1, 1.25)):
        _, s, _ = truth.bistable_harvester(
            **{**BISTABLE, "k1": k1 * dk1, "k3": k3 * dk3}, c=BISTABLE_C * dc, freq=PD_FREQ, amplitude=PD_DRIVE, duration=8 / PD_FREQ, fs_fine=n * PD_FREQ, history=0.0
        )
        assert _period(s["x"], n, 8) == 2, (dk1, dk3, dc)
    t, s, wells = truth.bistable_harvester(duration=PD_DURATION, c=BISTABLE_C, freq=PD_FREQ, amplitude=PD_DRIVE, **BISTABLE)
    assert np.min(s["x"]) > 0 and np.max(s["x"]) < 2 * wells[1], "in the right well"
    d = truth.Daq(
        fs=64.0,
        passband=25.0 / 64.0,
        noise={"piezo_beam.v": 0.02, "piezo_beam.w_tip_abs_dot": 0.02, "road.y_ddot": 0.005},
        offset={"piezo_beam.v": 0.2},
        sign={"piezo_beam.v": -1},
        time_digits=5,
        seed=13,
    )
    times, rec = truth.daq(t, {"road.y_ddot": s["a"], "piezo_beam.v": s["V"], "piezo_beam.w_tip_abs_dot": s["u"]}, d, duration=PD_DURATION)
    # The record answers at f: the voltage's line at half the acceleration's.
    a_f, a_2f = (abs(phasor_on_grid(rec["road.y_ddot"], 64.0, f)) for f in (PD_FREQ / 2, PD_FREQ))
    v_f, v_2f = (abs(phasor_on_grid(rec["piezo_beam.v"], 64.0, f)) for f in (PD_FREQ / 2, PD_FREQ))
    assert a_f < 0.01 * a_2f and v_f > 1.3 * v_2f, (a_f, a_2f, v_f, v_2f)
    record = truth.write_record(tmp_path / "record.csv", times, rec, time_digits=5)
    scen = beam_scenario(
        tmp_path / "beam.toml", lumped_values(m, BISTABLE_C, BEAM_F_N), PD_DURATION, uncertain=False, amplitude=PD_DRIVE, frequency=PD_FREQ, step="1e-3", r_load=BISTABLE["R"]
    )
    r = diagnose(scen, record, tmp_path / "out")
    true_k = {"k_magnet": BEAM_K + k1, "k_cubic": k3}
    summary(r, true_k)
    assert r["verdict"] == "effect", r["notes"]
    assert [c["effect"] for c in r["selected"]] == ["bistable_stiffness"], r["selected"]
    p = r["selected"][0]["parameters"]
    assert abs(p["k_magnet"] / true_k["k_magnet"] - 1) < 0.15, p
    assert abs(p["k_cubic"] / true_k["k_cubic"] - 1) < 0.15, p
    assert r["error_before"]["held_out"] >= 5 * r["error_after"]["held_out"], (r["error_before"], r["error_after"])
    measured, drive = r["noise_floor_measured"], r["noise_floor_drive"]
    assert all(abs(x / 0.02 - 1) < 0.15 for x in measured), measured
    # The truth on the same orbit, its drive with a band-random acceleration
    # of the DAQ's drive noise (0.5 % of the drive's rms, flat to the
    # Nyquist frequency) added over the record, against the sine alone.
    expected = _truth_drive_floor(np.std(s["a"]))
    assert 0.5 < np.mean(drive) / expected < 2.0, (drive, expected)


class _NoiseOverTheRecord:
    """A sine drive with a band-random acceleration added from t = 0 on."""

    breakpoints = (0.0,)

    def __init__(self, sine, noise):
        self.sine, self.noise = sine, noise

    def acc(self, t):
        return self.sine.acc(t) + (self.noise.acc(t) if t >= 0 else 0.0)

    def disp_vel(self, t):
        w, v = self.sine.disp_vel(t)
        if t >= 0:
            dw, dv = self.noise.disp_vel(t)
            w, v = w + dw, v + dv
        return w, v

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        return np.asarray(self.sine(t)) + (t >= 0) * np.asarray(self.noise(t))


def _truth_drive_floor(drive_rms: float) -> float:
    """The truth's answer to 0.5 % drive noise over the record, as the
    floor's drive part reads it: per channel (V, u) the rms difference from
    the clean answer over the clean answer's deviation, mean of the two."""
    sine = truth.sine_motion(PD_FREQ, PD_DRIVE)
    noise = truth.band_random(0.05, 32.0, 0.005 * drive_rms, n=1024, seed=5)
    common = dict(duration=PD_DURATION, c=BISTABLE_C, freq=PD_FREQ, amplitude=PD_DRIVE, fs_fine=640.0, **BISTABLE)
    t, clean, _ = truth.bistable_harvester(**common)
    _, noisy, _ = truth.bistable_harvester(**common, drive=_NoiseOverTheRecord(sine, noise))
    on = t >= 0
    return float(np.mean([np.std(noisy[k][on] - clean[k][on]) / np.std(clean[k][on]) for k in ("V", "u")]))


# ====================================================================== 2. a stiff well outside the box

# Magnets make a stiff double well: -k1 x + k3 x^3 with k1 = 165.9 N/m and
# k3 = 1.037e7 N/m^3 (wells at +-4 mm), m 20 g, c 0.103 N s/m (zeta 0.02 in
# the well), the harvester's electrics. About the well the stiffness is
# 2 k1 = 331.8 N/m, the in-well frequency 20.5 Hz. A band-random base
# acceleration (5-40 Hz, 0.5 m/s^2 rms) moves the tip 0.13 mm rms about the
# right well (3.6 to 4.4 mm): it never leaves it. The scenario believes the
# beam's f_n is 7 Hz, somewhere in 5-9 Hz: k_tip = m (2 pi f_n)^2 at most
# 63.95 N/m, 5.2 times less than the well's. The lumped beam reaches the
# well only with its magnets (bistable_stiffness: k_magnet - k_tip = k1, at
# f_n = 9 Hz k_magnet = 229.9 N/m = 3.6 k_tip, inside the effect's 0.5-4
# k_tip).
WELL_M = 0.02
WELL_F = 20.5
WELL_X = 4e-3
WELL_K1 = WELL_M * (TWO_PI * WELL_F) ** 2 / 2
WELL_K3 = WELL_K1 / WELL_X**2
WELL_C = 2 * 0.02 * WELL_M * TWO_PI * WELL_F
WELL_BOX = (5.0, 9.0)
WELL_DURATION = 12.0


def _well_stiffness(k_tip: float, p: dict) -> list[float]:
    """The restoring force's slope at each stable equilibrium w != 0 of the
    lumped beam's (k_tip - k_magnet) w + k_quad w^2 + k_cubic w^3."""
    a, b, c = p.get("k_cubic", 0.0), p.get("k_quad", 0.0), k_tip - p.get("k_magnet", 0.0)
    roots = np.roots([a, b, c]) if a else ([-c / b] if b else [])
    out = []
    for w in np.real_if_close(roots):
        if np.isreal(w) and w != 0:
            w = float(np.real(w))
            slope = c + 2 * b * w + 3 * a * w * w
            if slope > 0:
                out.append(slope)
    return out


@pytest.mark.long
def test_a_well_stiffer_than_the_box_of_f_n_is_the_bistable_stiffness(tmp_path):
    """A small motion in one stiff well; the scenario declares f_n uncertain
    in a box that cannot reach the well's frequency (and zeta in
    0.005-0.3). 200 Hz, voltage reversed with an offset, 2 % noise on the
    responses: the calibration alone ends at the box's bound, and the loop
    goes on to the stiffness effect: verdict `effect`, bistable_stiffness
    (or an effect of the beam that makes the same well), the stiffness about
    the well within 15 % of the truth's 2 k1, and a note that says the box
    did not reach (names the parameter at its bound, or the box)."""
    motion = truth.band_random(5.0, 40.0, 0.5, of="acceleration", seed=3)
    t, s, wells = truth.bistable_harvester(
        m=WELL_M, k1=WELL_K1, k3=WELL_K3, c=WELL_C, theta=1e-3, C_p=100e-9, R=1e6, drive=motion, duration=WELL_DURATION, lead_in=20.0
    )
    assert np.min(s["x"]) > 0.5 * wells[1] and np.max(s["x"]) < 1.5 * wells[1], "one well, small motion"
    k_box = WELL_M * (TWO_PI * WELL_BOX[1]) ** 2
    assert 5 <= 2 * WELL_K1 / k_box <= 10, 2 * WELL_K1 / k_box
    d = truth.Daq(
        fs=200.0,
        noise={"piezo_beam.v": 0.02, "piezo_beam.w_tip_abs_dot": 0.02, "road.y_ddot": 0.005},
        offset={"piezo_beam.v": 0.2},
        sign={"piezo_beam.v": -1},
        time_digits=5,
        seed=17,
    )
    times, rec = truth.daq(t, {"road.y_ddot": s["a"], "piezo_beam.v": s["V"], "piezo_beam.w_tip_abs_dot": s["u"]}, d, duration=WELL_DURATION)
    record = truth.write_record(tmp_path / "record.csv", times, rec, time_digits=5)
    values = {"f_n": 7.0, "zeta": 0.03, "m_modal": WELL_M, "coupling": 1e-3, "c_electrode": 100e-9}
    scen = beam_scenario(tmp_path / "beam.toml", values, WELL_DURATION, uncertain=False, amplitude=0.5, frequency=20.0, step="1e-3", r_load=1e6)
    scen.write_text(scen.read_text() + f'\n[uncertain]\n"piezo_beam.f_n" = [{WELL_BOX[0]!r}, {WELL_BOX[1]!r}]\n"piezo_beam.zeta" = [0.005, 0.3]\n')
    r = diagnose(scen, record, tmp_path / "out")
    summary(r, {"k1": WELL_K1, "k3": WELL_K3, "well stiffness 2 k1": 2 * WELL_K1, "c": WELL_C})
    assert r["verdict"] == "effect", r["notes"]
    effects = [c["effect"] for c in r["selected"]]
    assert "bistable_stiffness" in effects or "asymmetric_well" in effects, r["selected"]
    p = {k: v for c in r["selected"] for k, v in c["parameters"].items()}
    f_n = p.get("piezo_beam.f_n", (r.get("calibration") or {}).get("parameters", {}).get("piezo_beam.f_n", values["f_n"]))
    k_tip = WELL_M * (TWO_PI * f_n) ** 2
    stiffness = _well_stiffness(k_tip, p)
    print(f"f_n {f_n:.4g} Hz, k_tip {k_tip:.4g} N/m, well stiffness {stiffness} N/m against 2 k1 = {2 * WELL_K1:.4g}")
    assert any(abs(k / (2 * WELL_K1) - 1) < 0.15 for k in stiffness), (stiffness, 2 * WELL_K1, p)
    assert any("box" in n or ("bound" in n and "f_n" in n) for n in r["notes"]), r["notes"]


# ====================================================================== 3. a noisy drive

# A lab two-mass chain on a shaker, read as the quarter car (the suspension
# unit on the road): body 40 kg on 20 kN/m and 60 N s/m, "wheel" 8 kg on
# 250 kN/m and 1 N s/m (the damping near its physical limit 0). Modes at
# 3.42 Hz (zeta 0.030) and 29.2 Hz (zeta 0.021, above the record's 25 Hz
# Nyquist frequency): lightly damped. A 4 Hz sine dwell of 5 mm (3.16 m/s^2),
# in steady state from the first sample (the truth's lead-in), 29 s at
# 50 Hz; both masses' accelerations with 2 % noise, the base accelerometer
# with 15 %. A model driven by that recorded acceleration answers its noise,
# which the chain never felt: a perfect model's nrmse is 0.12 on a_s and
# 0.29 on a_u (the wheel follows the base), 0.21 in the mean, against 0.02
# for the sensors alone.
CHAIN = dict(m_s=40.0, m_u=8.0, k_s=20000.0, c_s=60.0, k_t=250000.0, c_t=1.0)
CHAIN_NOMINAL = dict(m_s=50.0, m_u=8.0, k_s=15000.0, c_s=200.0, k_t=200000.0, c_t=50.0)
CHAIN_BOXES = {"k_s": (5000.0, 80000.0), "c_s": (5.0, 2000.0), "m_s": (20.0, 80.0), "k_t": (50000.0, 1e6), "c_t": (0.01, 500.0)}
CHAIN_DURATION = 29.0
CHAIN_FS = 50.0


def chain_scenario(path: Path) -> Path:
    params = ", ".join(f"{k} = {v!r}" for k, v in CHAIN_NOMINAL.items())
    boxes = "".join(f'"suspension.{k}" = [{lo!r}, {hi!r}]\n' for k, (lo, hi) in CHAIN_BOXES.items())
    path.write_text(f'''
connections = ["road.y -> suspension.y_road", "road.y_dot -> suspension.y_road_dot"]
record = ["road.y_ddot", "suspension.a_s", "suspension.a_u"]

[experiment]
start = 0.0
stop = {CHAIN_DURATION}
step = 1e-3
algorithm = "gauss-seidel"

[instances.road]
fmu = "{DIST / 'road.fmu'}"

[instances.suspension]
fmu = "{DIST / 'suspension.fmu'}"
parameters = {{ {params} }}

[uncertain]
{boxes}''')
    return path


def perfect_model_error(drive: np.ndarray, clean_drive: np.ndarray, measured: dict, part: slice) -> dict:
    """The nrmse a perfect model has on `part`: the sensors' noise (measured
    minus the truth's clean channel) and the truth's own answer to the drive's
    noise, by its closed-form transfer functions (truth.quarter_car_frf:
    accelerations answer the base acceleration as the displacements answer
    its displacement), applied to the recorded drive's noise."""
    noise = drive - clean_drive
    f = np.fft.rfftfreq(noise.size, 1 / CHAIN_FS)
    Hs, Hu = truth.quarter_car_frf(np.maximum(f, 1e-9), **CHAIN)
    N = np.fft.rfft(noise - noise.mean())
    out = {}
    for name, H in (("suspension.a_s", Hs), ("suspension.a_u", Hu)):
        answer = np.fft.irfft(N * H, noise.size)
        meas, clean = measured[name]
        e = (meas - clean) + answer
        out[name] = float(np.sqrt(np.mean(e[part] ** 2)) / np.std(meas[part]))
    return out


@pytest.mark.long
def test_a_lightly_damped_chain_under_a_noisy_drive_is_calibrated(tmp_path):
    """Five parameters uncertain (k_s, c_s, m_s, k_t, c_t; c_t's box down to
    0.01 N s/m, near its physical limit), nominal values 20-25 % off (c_s
    3.3 times, c_t 50 times): verdict `parameter`, the held-out error within 1.5 times the
    held-out floor, a floor that counts the drive's noise, and a start-up
    skipped of at most a tenth of the record (it starts in steady state, and
    the drive is a sine whose past the loop knows). The drive's noise is
    counted by taking it out: the loop replays the sine's periodic part, so
    a perfect model's error is the sensors' noise alone (computed here from
    the truth), and the floor must be at least 0.75 of that. Driven by the
    noisy column itself, a perfect model's error would be 0.2, and a
    calibration fitted the noise's filtering (c_t and m_s to their bounds)."""
    t, s = truth.quarter_car_rig(drive="sine", freq=4.0, amplitude=0.005, duration=CHAIN_DURATION, **CHAIN)
    a_base = -((TWO_PI * 4.0) ** 2) * s["y"]  # the sine's exact acceleration
    d = truth.Daq(fs=CHAIN_FS, noise={"road.y_ddot": 0.15, "suspension.a_s": 0.02, "suspension.a_u": 0.02}, time_digits=5, seed=23)
    cols = {"road.y_ddot": a_base, "suspension.a_s": s["a_s"], "suspension.a_u": s["a_u"]}
    times, rec = truth.daq(t, cols, d, duration=CHAIN_DURATION)
    _, clean = truth.daq(t, cols, truth.Daq(fs=CHAIN_FS), duration=CHAIN_DURATION)
    # steady state from the first sample: the first period's amplitude is the last's
    per = round(CHAIN_FS / 4.0 * 2)  # two periods (25 samples)
    for ch in ("suspension.a_s", "suspension.a_u"):
        first, last = (abs(phasor_on_grid(clean[ch][sl], CHAIN_FS, 4.0)) for sl in (slice(0, per), slice(-per, None)))
        assert abs(first / last - 1) < 1e-3, (ch, first, last)
    record = truth.write_record(tmp_path / "record.csv", times, rec, time_digits=5)
    held = slice(times.size - round(0.3 * times.size), None)
    perfect = perfect_model_error(rec["road.y_ddot"], clean["road.y_ddot"], {k: (rec[k], clean[k]) for k in ("suspension.a_s", "suspension.a_u")}, held)
    perfect_mean = float(np.mean(list(perfect.values())))
    print(f"a perfect model's held-out nrmse: {perfect} (mean {perfect_mean:.4f})")
    r = diagnose(chain_scenario(tmp_path / "chain.toml"), record, tmp_path / "out")
    summary(r, CHAIN)
    assert r["verdict"] in ("parameter", "none"), r["notes"]
    assert r["error_after"]["held_out"] <= 1.5 * r["noise_floor_held_out"], (r["error_after"], r["noise_floor_held_out"])
    assert r["conditioning"]["drive_denoised"], r["notes"]
    sensors = perfect_model_error(clean["road.y_ddot"], clean["road.y_ddot"], {k: (rec[k], clean[k]) for k in ("suspension.a_s", "suspension.a_u")}, held)
    sensors_mean = float(np.mean(list(sensors.values())))
    print(f"a perfect model's held-out nrmse on the clean drive: {sensors} (mean {sensors_mean:.4f})")
    assert r["noise_floor_held_out"] >= 0.75 * sensors_mean, (r["noise_floor_held_out"], sensors_mean, r["noise_floor_drive"])
    assert r["error_after"]["held_out"] < 0.5 * perfect_mean, (r["error_after"], perfect_mean)
    assert r["conditioning"]["skip"] <= 0.1 * CHAIN_DURATION, r["conditioning"]


# ====================================================================== 4. the seat's friction

# The seat unit of scenarios/seat_passive.toml (fmus/seat/README.md: the
# mechanism and a three-mass seated person, Appendix A) with friction
# mu_s = 0.04 (F_max = 31.4 N; smoothed over 1 mm/s, as the unit's law),
# written independently in truth.seat_suspension (coordinates relative to the
# floor, driven by its acceleration), checked against the unit without
# friction below. Floor: 0.5-12.5 Hz band-random acceleration, 2 m/s^2 rms,
# as the scenario's; 30 s at 1 kHz, 1 % noise on every channel. It sticks
# 17 % of the time (|travel rate| < 2 mm/s).
SEAT_MU = 0.04
SEAT_DURATION = 30.0


def seat_scenario(path: Path, stop: float) -> Path:
    """scenarios/seat_passive.toml as it is, but for its friction (left at
    the unit's default, 0), the FMUs' folder and the stop."""
    text = (ROOT / "scenarios" / "seat_passive.toml").read_text()
    assert "parameters = { mu_s = 0.05 }\n" in text and 'fmu = "../dist/' in text and "stop = 60.0" in text
    text = text.replace("parameters = { mu_s = 0.05 }\n", "").replace('fmu = "../dist/', f'fmu = "{DIST}/').replace("stop = 60.0", f"stop = {stop!r}")
    path.write_text(text)
    return path


def _results(path: Path) -> dict:
    data = np.genfromtxt(path, delimiter=",", names=True, deletechars="")
    return {name: data[name] for name in data.dtype.names}


def test_the_seat_truth_is_the_seat_unit_without_friction(tmp_path):
    """The same physics: scenarios/seat_passive.toml run by the harness
    without friction on a 3 Hz harmonic floor (road.fmu), at communication
    steps of 1e-4 and 1e-5 s, against truth.seat_suspension on the same
    floor from the same start (at rest relative to the floor): at 1e-5 s
    a1, a3 and the travel agree within 1e-3 of their range over the whole
    run, start-up included, and the difference falls with the step (the
    scenario holds its inputs over a step: first order)."""
    if not HARNESS.exists():
        pytest.fail(f"{HARNESS} is missing: run `make fmus`")
    scen = seat_scenario(tmp_path / "seat.toml", 3.0)
    worst = {}
    for step in (1e-4, 1e-5):
        out = tmp_path / f"run_{step:g}"
        r = subprocess.run(
            [str(HARNESS), "run", str(scen), "--set", "seat.mu_s=0", "--set", "road.profile=harmonic", "--set", "road.amplitude=1.0",
             "--set", "road.frequency=3.0", "--step", repr(step), "--record", "seat.a1,seat.a3,seat.travel,road.y_ddot", "--out", str(out)],
            capture_output=True, text=True,
        )
        assert r.returncode == 0, r.stderr
        fmu = _results(out / "results.csv")
        t, s = truth.seat_suspension(drive="sine", freq=3.0, amplitude=1.0, duration=3.0, fs_fine=1 / step, history=0.0, lead_in=0.0)
        assert np.allclose(fmu["time"], t, rtol=0, atol=1e-9)
        assert np.max(np.abs(fmu["road.y_ddot"] - s["a_floor"])) < 1e-9
        worst[step] = {k: float(np.max(np.abs(fmu[f"seat.{k}"] - s[k])) / np.ptp(s[k])) for k in ("a1", "a3", "travel")}
    print(worst)
    assert all(v < 1e-3 for v in worst[1e-5].values()), worst
    assert all(worst[1e-4][k] > 5 * worst[1e-5][k] for k in worst[1e-5]), worst


@pytest.mark.long
def test_seat_friction_is_found_on_a_broadband_floor(tmp_path):
    """The seat of seat_passive with friction 0.04; the scenario diagnosed
    has none. 1 kHz, 1 % noise, 30 s in steady state: seat_friction found,
    mu_s within 5 % of 0.04, the held-out error within 1.5 times its floor."""
    t, s = truth.seat_suspension(mu=SEAT_MU, drive="random", a_rms=2.0, band=(0.5, 12.5), duration=SEAT_DURATION, fs_fine=8000.0)
    stick = float(np.mean(np.abs(s["travel_dot"]) < 2e-3))
    assert 0.05 < stick < 0.5, stick  # it sticks, and it slips
    d = truth.Daq(fs=1000.0, noise=0.01, time_digits=6, seed=5)
    times, rec = truth.daq(t, {"road.y_ddot": s["a_floor"], "seat.a1": s["a1"], "seat.travel": s["travel"]}, d, duration=SEAT_DURATION)
    record = truth.write_record(tmp_path / "record.csv", times, rec, time_digits=6)
    r = diagnose(seat_scenario(tmp_path / "seat.toml", SEAT_DURATION), record, tmp_path / "out")
    summary(r, {"mu_s": SEAT_MU})
    assert r["verdict"] == "effect", r["notes"][-5:]
    assert "seat_friction" in [c["effect"] for c in r["selected"]], r["selected"]
    mu = next(c["parameters"]["mu_s"] for c in r["selected"] if c["effect"] == "seat_friction")
    assert abs(mu / SEAT_MU - 1) < 0.05, mu
    assert r["error_after"]["held_out"] <= 1.5 * r["noise_floor_held_out"], (r["error_after"], r["noise_floor_held_out"])
