"""Independent "truth" for the measured-data loop (`harness diagnose`).

Small numpy/scipy models with their OWN parameterization (physical masses,
stiffnesses and damping coefficients), none of them the project's FMUs,
simulated finely with `scipy.integrate.solve_ivp` (DOP853, rtol 1e-9, the
solver's continuous extension evaluated on a uniform fine grid), then sampled
like a real data-acquisition system by `daq()` and written by
`write_record()` in the record format of `harness/studies/src/diagnose/record.rs`
(header `time,<col>,...`, `time` first and strictly increasing).

Every model returns `(t, signals)` (the bistable one also its well positions):

- `t`: the uniform fine grid [s], `fs_fine` samples per second, from
  `-history` to `duration + history`. The model has run a lead-in of `lead_in`
  seconds before t = 0 from rest (the transient decays there, so the part
  t >= 0 is in steady state); the last `history` seconds of that lead-in are
  kept (t < 0), and the run goes on `history` seconds past `duration`, so that
  `daq()`'s anti-alias filter (half length 0.5 s at 64 Hz, 0.16 s at 200 Hz)
  has data on both sides of every sample of [0, duration].
- `signals`: named arrays on that grid.

`daq()` then filters and decimates (zero phase), drops t < 0 and the
filter's edges, restarts the time at 0 at the first kept sample, and applies a
gain, a sign, an offset and Gaussian noise per channel.

Typical use:

    t, s = quarter_car_rig(effect="coulomb", duration=20.0)
    d = Daq(fs=200.0, noise={"suspension.z_s": 0.02, "suspension.a_s": 0.02}, seed=3)
    cols = {QUARTER_CAR_COLUMNS[k]: s[k] for k in ("y", "z_s", "z_u", "a_s")}
    times, rec = daq(t, cols, d, duration=20.0)      # 0 .. 20 s, 4001 samples
    write_record("record.csv", times, rec, time_digits=d.time_digits)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
from scipy.integrate import solve_ivp
from scipy.signal import firwin, kaiserord, resample_poly

RTOL = 1e-9
TWO_PI = 2.0 * math.pi

# Record column names of the quarter car's signals, after fmus/suspension/README.md
# (positions + up, about static equilibrium) and the road unit (`road.y`).
QUARTER_CAR_COLUMNS = {
    "y": "road.y",
    "y_dot": "road.y_dot",
    "z_s": "suspension.z_s",
    "z_u": "suspension.z_u",
    "v_s": "suspension.v_s",
    "v_u": "suspension.v_u",
    "a_s": "suspension.a_s",
    "a_u": "suspension.a_u",
    "defl": "suspension.defl",
    "defl_dot": "suspension.defl_dot",
    "f_sd": "suspension.f_spring_damper",
    "f_tire": "suspension.f_tire",
}


# ============================================================== base motions
#
# Each motion gives the displacement w, velocity w' and acceleration w'' of the
# base / rig EXACTLY (analytic derivatives of one displacement function), for a
# scalar or an array of times, so that the velocity is the true integral of
# the acceleration and has zero mean.


class Multisine:
    """w(t) = sum_i D_i sin(omega_i t + phi_i): w, w', w'' exactly.

    `band_random` builds a band-limited Gaussian random process from it
    (Shinozuka's spectral representation, one component per frequency bin at a
    random frequency inside the bin, so the sum does not repeat)."""

    breakpoints: tuple[float, ...] = ()

    def __init__(self, disp_amp, omega, phase):
        self.d = np.atleast_1d(np.asarray(disp_amp, dtype=float))
        self.w = np.atleast_1d(np.asarray(omega, dtype=float))
        self.p = np.atleast_1d(np.asarray(phase, dtype=float))

        self._dv = self.d * self.w
        self._da = -self.d * self.w**2
        self._one = self.d.size == 1

    def acc(self, t: float) -> float:
        """w''(t) at a scalar t (the fast path for right-hand sides)."""
        if self._one:
            return float(self._da[0]) * math.sin(float(self.w[0]) * t + float(self.p[0]))
        return float(np.sin(self.w * t + self.p) @ self._da)

    def disp_vel(self, t: float) -> tuple[float, float]:
        """(w, w') at a scalar t."""
        if self._one:
            arg = float(self.w[0]) * t + float(self.p[0])
            return float(self.d[0]) * math.sin(arg), float(self._dv[0]) * math.cos(arg)
        arg = self.w * t + self.p
        return float(np.sin(arg) @ self.d), float(np.cos(arg) @ self._dv)

    def __call__(self, t):
        """(w, w', w'') at t (scalar or 1-D array)."""
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            arg = self.w * float(t) + self.p
            s, c = np.sin(arg), np.cos(arg)
            return float(self.d @ s), float((self.d * self.w) @ c), float(-(self.d * self.w**2) @ s)
        out = np.empty((3, t.size))
        for i in range(0, t.size, 4096):  # chunks: (n_t x n_components) at a time
            arg = np.outer(t[i : i + 4096], self.w) + self.p
            s, c = np.sin(arg), np.cos(arg)
            out[0, i : i + 4096] = s @ self.d
            out[1, i : i + 4096] = c @ (self.d * self.w)
            out[2, i : i + 4096] = -(s @ (self.d * self.w**2))
        return out[0], out[1], out[2]


def sine_motion(frequency: float, amplitude: float, of: str = "acceleration") -> Multisine:
    """A sine of the given amplitude in acceleration (a = A sin wt, w = -A/w^2 sin wt,
    v = -A/w cos wt) or in displacement (w = D sin wt)."""
    om = TWO_PI * frequency
    d = amplitude / om**2 if of == "acceleration" else amplitude
    sign = -1.0 if of == "acceleration" else 1.0
    return Multisine([sign * d], [om], [0.0])


def band_random(
    f_lo: float, f_hi: float, rms: float, of: str = "acceleration", exponent: float = 0.0, n: int = 64, seed: int = 1, spacing: str = "linear"
) -> Multisine:
    """Band-limited Gaussian random motion over [f_lo, f_hi] Hz.

    The one-sided PSD of the quantity `of` ('acceleration' or 'displacement') is
    proportional to f**-exponent inside the band and zero outside, scaled so that
    its rms is `rms` (over a long record). n components, one per bin (bins of
    equal width, spacing='linear', or equal ratio, 'log'), each at a uniformly
    random frequency inside its bin with amplitude sqrt(2 S(f) width) and a
    uniformly random phase (numpy default_rng(seed)). Excess kurtosis of the
    sum: -1.5 sum(A^4)/sum(A^2)^2 (-0.023 flat with 64 components; use 'log'
    for steep spectra: f^-2 over 0.5-15 Hz gives -0.04 with 'log', -0.23 'linear')."""
    rng = np.random.default_rng(seed)
    if spacing == "linear":
        edges = np.linspace(f_lo, f_hi, n + 1)
    elif spacing == "log":
        edges = np.geomspace(f_lo, f_hi, n + 1)
    else:
        raise ValueError(f"spacing must be 'linear' or 'log', not {spacing!r}")
    width = np.diff(edges)
    f = edges[:-1] + rng.uniform(0.0, 1.0, n) * width
    phase = rng.uniform(0.0, TWO_PI, n)
    amp = np.sqrt(2.0 * f**-exponent * width)
    amp *= rms / math.sqrt(0.5 * np.sum(amp**2))
    om = TWO_PI * f
    d = amp / om**2 if of == "acceleration" else amp
    return Multisine(d, om, phase)


class Chirp:
    """Linear sweep f0 -> f1 over [0, T]: a sine at f0 before t = 0 (the lead-in),
    at f1 after T. Phase phi(t) = w0 t + beta t^2 / 2 on [0, T], beta = 2 pi (f1 - f0) / T.

    of='acceleration': w = -A w(t)^-2 sin phi, so that
        w'' = A sin phi + 3 A beta w^-2 cos phi - 6 A beta^2 w^-4 sin phi
    (acceleration amplitude A within a few 1e-3 for slow sweeps);
    of='displacement': w = D sin phi, w'' = D (beta cos phi - w^2 sin phi).
    The acceleration jumps at t = 0 and T by the beta terms: the integration is
    split there (`breakpoints`)."""

    def __init__(self, f0: float, f1: float, sweep_time: float, amplitude: float, of: str = "acceleration"):
        self.w0, self.w1, self.T = TWO_PI * f0, TWO_PI * f1, sweep_time
        self.beta = (self.w1 - self.w0) / sweep_time
        self.A, self.of = amplitude, of
        self.breakpoints = (0.0, sweep_time)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, 0.0, self.T)
        om = self.w0 + self.beta * tc
        phi = self.w0 * tc + 0.5 * self.beta * tc**2 + np.where(t < 0, self.w0 * t, 0.0) + np.where(t > self.T, self.w1 * (t - self.T), 0.0)
        b = np.where((t >= 0) & (t <= self.T), self.beta, 0.0)
        s, c = np.sin(phi), np.cos(phi)
        A = self.A
        if self.of == "acceleration":
            w = -A * s / om**2
            v = 2 * A * b * s / om**3 - A * c / om
            a = A * s + 3 * A * b * c / om**2 - 6 * A * b**2 * s / om**4
        else:
            w = A * s
            v = A * om * c
            a = A * (b * c - om**2 * s)
        if t.ndim == 0:
            return float(w), float(v), float(a)
        return w, v, a

    def acc(self, t: float) -> float:
        return self(t)[2]

    def disp_vel(self, t: float) -> tuple[float, float]:
        w, v, _ = self(t)
        return w, v


def _acc_of(motion) -> Callable[[float], float]:
    return motion.acc if hasattr(motion, "acc") else (lambda t: float(motion(t)[2]))


def _disp_vel_of(motion) -> Callable[[float], tuple[float, float]]:
    if hasattr(motion, "disp_vel"):
        return motion.disp_vel
    return lambda t: tuple(float(v) for v in motion(t)[:2])


# ============================================================== integration


def _grid(duration: float, history: float, fs_fine: float) -> np.ndarray:
    """-history .. duration + history: the filter of daq() needs data both sides."""
    n_h, n_r = round(history * fs_fine), round(duration * fs_fine)
    return np.arange(-n_h, n_r + n_h + 1) / fs_fine


def _integrate_segments(rhs, y0, t0, t_grid, breakpoints=(), atol=1e-12, method="DOP853"):
    """States on t_grid (from the solver's continuous extension, t_eval), integrating
    from t0 <= t_grid[0] to t_grid[-1] and restarting at each breakpoint inside."""
    t_end = float(t_grid[-1])
    edges = [t0] + sorted(b for b in breakpoints if t0 < b < t_end) + [t_end]
    y = np.asarray(y0, dtype=float)
    out = np.empty((y.size, t_grid.size))
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        last = k == len(edges) - 2
        mask = (t_grid >= a) & ((t_grid <= b) if last else (t_grid < b))
        t_eval = np.append(t_grid[mask], b) if not last else t_grid[mask]
        sol = solve_ivp(rhs, (a, b), y, method=method, rtol=RTOL, atol=atol, t_eval=t_eval)
        if sol.status != 0:
            raise RuntimeError(f"solve_ivp failed on [{a}, {b}]: {sol.message}")
        n = int(mask.sum())
        out[:, mask] = sol.y[:, :n]
        y = sol.y[:, -1]
    return out


def _slowest_decay(A: np.ndarray) -> float:
    """The smallest decay rate -Re(lambda) of a stable linear system matrix."""
    rate = float(np.min(-np.linalg.eigvals(A).real))
    if rate <= 0:
        raise ValueError(f"the linear system is not asymptotically stable (slowest rate {rate})")
    return rate


def _auto_lead_in(A: np.ndarray, history: float, factor: float = 18.0) -> float:
    """factor / slowest decay rate (transient down to e^-18 = 1.5e-8), at least history."""
    return max(history, factor / _slowest_decay(A))


# ============================================================== a) linear harvester


def _harvester_drive(drive, *, a_rms, band, freq, amplitude, chirp, seed):
    if drive == "random":
        return band_random(band[0], band[1], a_rms, of="acceleration", seed=seed)
    if drive == "sine":
        return sine_motion(freq, amplitude, of="acceleration")
    if drive == "chirp":
        f0, f1, T = chirp
        return Chirp(f0, f1, T, amplitude, of="acceleration")
    if callable(drive):
        return drive
    raise ValueError(f"drive must be 'random', 'sine', 'chirp' or a motion callable; got {drive!r}")


def linear_harvester(
    *,
    m: float = 0.05,
    k: float = 0.05 * (TWO_PI * 9.0) ** 2,
    c: float = 2 * 0.02 * 0.05 * TWO_PI * 9.0,
    theta: float = 1e-3,
    C_p: float = 100e-9,
    R: float = 1e6,
    drive="random",
    a_rms: float = 1.0,
    band: tuple[float, float] = (4.0, 16.0),
    freq: float = 9.0,
    amplitude: float = 1.0,
    chirp: tuple[float, float, float] = (4.0, 16.0, 20.0),
    seed: int = 1,
    duration: float = 30.0,
    fs_fine: float = 6400.0,
    history: float = 1.0,
    lead_in: float | None = None,
):
    """Base-excited single-degree-of-freedom piezoelectric harvester, physical terms.

        m x'' + c x' + k x + theta V = -m a(t)
        C_p V' + V / R = theta x'

    x [m] tip deflection relative to the base, V [V] voltage on the load R,
    a(t) [m/s^2] base acceleration, v_base = integral of a (zero mean: the base
    motion is defined from its displacement w, v_base = w', a = w'').

    Defaults, a small lab beam (not the project's piezo_beam): m = 0.05 kg,
    f_n = 9 Hz -> k = m (2 pi 9)^2 = 159.89 N/m, zeta = 0.02 -> c = 2 zeta m
    omega_n = 0.11310 N s/m, theta = 1e-3 N/V, C_p = 100 nF, R = 1 MOhm
    (R C_p = 0.1 s, omega_n R C_p = 5.7: near open circuit; coupling
    theta^2/(k C_p) = 0.0625, open-circuit frequency 9.28 Hz).

    drive: 'random' (band-limited Gaussian acceleration over `band` Hz, flat
    PSD, rms `a_rms`, seed `seed`), 'sine' (a = amplitude sin(2 pi freq t)),
    'chirp' (acceleration amplitude `amplitude`, chirp = (f0, f1, sweep_time),
    sweep starting at t = 0), or a callable t -> (w, v, a).

    lead_in: seconds simulated from rest before t = 0; None = 18 / (slowest
    decay rate of the coupled system), 12.7 s for the defaults (poles -1.42 +-
    58.2j and -9.42 1/s; |V/A| peaks at 9.27 Hz, 59.7 V per m/s^2).

    Returns t and signals 'a', 'w_base', 'v_base', 'x', 'x_dot',
    'u' = v_base + x_dot (absolute tip velocity), 'V', 'P' = V^2 / R.
    """
    A = np.array([[0.0, 1.0, 0.0], [-k / m, -c / m, -theta / m], [0.0, theta / C_p, -1.0 / (R * C_p)]])
    lead = _auto_lead_in(A, history) if lead_in is None else max(lead_in, history)
    motion = _harvester_drive(drive, a_rms=a_rms, band=band, freq=freq, amplitude=amplitude, chirp=chirp, seed=seed)

    acc = _acc_of(motion)

    def rhs(t, y):
        x, xd, V = y.tolist()
        return [xd, (-c * xd - k * x - theta * V) / m - acc(t), (theta * xd - V / R) / C_p]

    t = _grid(duration, history, fs_fine)
    scale = np.array([1e-3, 1e-1, 1.0])
    y = _integrate_segments(rhs, [0.0, 0.0, 0.0], -lead, t, getattr(motion, "breakpoints", ()), atol=RTOL * scale * 1e-3)
    w, v, a = motion(t)
    x, xd, V = y
    return t, {"a": a, "w_base": w, "v_base": v, "x": x, "x_dot": xd, "u": v + xd, "V": V, "P": V**2 / R}


def linear_harvester_frf(f, *, m=0.05, k=0.05 * (TWO_PI * 9.0) ** 2, c=2 * 0.02 * 0.05 * TWO_PI * 9.0, theta=1e-3, C_p=100e-9, R=1e6):
    """Closed form V/A and X/A (complex, per unit base acceleration) at f [Hz]."""
    s = 1j * TWO_PI * np.asarray(f, dtype=float)
    Y = C_p * s + 1.0 / R
    X = -m / (m * s**2 + c * s + k + theta**2 * s / Y)
    return theta * s * X / Y, X


# ============================================================== b) bistable harvester


def bistable_wells(k1: float, k3: float, k2: float = 0.0) -> np.ndarray:
    """The stable equilibria (outer roots) of -k1 x + k2 x^2 + k3 x^3 = 0, ascending:
    x = (-k2 -/+ sqrt(k2^2 + 4 k1 k3)) / (2 k3); the third root x = 0 is the saddle."""
    r = math.sqrt(k2**2 + 4 * k1 * k3)
    return np.array([(-k2 - r) / (2 * k3), (-k2 + r) / (2 * k3)])


def bistable_harvester(
    *,
    m: float = 0.02,
    k1: float = 20.0,
    k3: float = 8.0e5,
    k2: float = 0.0,
    c: float = 2 * 0.02 * 0.02 * math.sqrt(2 * 20.0 / 0.02),
    theta: float = 1e-3,
    C_p: float = 100e-9,
    R: float = 1e6,
    freq: float = 4.0,
    amplitude: float = 3.4,
    drive=None,
    x0: float | None = None,
    v0: float = 0.0,
    duration: float = 20.0,
    fs_fine: float = 6400.0,
    history: float = 1.0,
    lead_in: float = 40.0,
):
    """Bistable (double-well) piezoelectric harvester under harmonic base excitation.

        m x'' + c x' - k1 x + k2 x^2 + k3 x^3 + theta V = -m a(t),   a(t) = amplitude sin(2 pi freq t)
        C_p V' + V / R = theta x'

    Wells at the outer roots of -k1 x + k2 x^2 + k3 x^3 = 0 (`bistable_wells`);
    k2 = 0: symmetric, x = +-sqrt(k1/k3); k2 != 0: asymmetric double well.

    Defaults: m = 0.02 kg, k1 = 20 N/m, k3 = 8e5 N/m^3 (wells at +-5 mm,
    barrier k1^2/(4 k3) = 0.125 mJ), k2 = 0, c = 2 zeta m omega_w with the
    in-well frequency omega_w = sqrt(2 k1/m) = 44.7 rad/s (7.12 Hz) and
    zeta = 0.02 -> c = 0.035777 N s/m; theta = 1e-3 N/V, C_p = 100 nF,
    R = 1 MOhm; drive 3.4 m/s^2 at 4 Hz: a period-1, symmetric, large
    interwell orbit (x crosses zero twice a period, amplitude 7.9 mm = 1.58
    well distances), which repeats period to period after the 40 s lead-in to
    ~1e-10 of the well distance (tests/test_truth.py checks 1e-6). The same
    orbit is reached from either well or from x = 0. A scan at 4 Hz found this
    from all three starts at 3.2-3.6 and 4.0-4.2 m/s^2; at 3.0 an in-well orbit
    coexists, at 3.8 and 4.4-4.8 chaotic motion, below 2.8 in-well orbits: a
    drive not in those windows may be chaotic. (At 3.2 Hz most amplitudes
    are chaotic.)
    `drive` (a callable t -> (w, v, a)) replaces the sine; amplitude = 0 gives
    a free decay from (x0, v0) (x0 default: the right well, i.e. rest there).

    Returns (t, signals, wells): signals 'a', 'w_base', 'v_base', 'x', 'x_dot',
    'u', 'V', 'P'; wells = bistable_wells(k1, k3, k2) [m].
    """
    wells = bistable_wells(k1, k3, k2)
    motion = drive if drive is not None else sine_motion(freq, amplitude, of="acceleration")
    lead = max(lead_in, history)

    acc = _acc_of(motion)

    def rhs(t, y):
        x, xd, V = y.tolist()
        return [xd, (-c * xd + k1 * x - k2 * x * x - k3 * x * x * x - theta * V) / m - acc(t), (theta * xd - V / R) / C_p]

    t = _grid(duration, history, fs_fine)
    xs = wells[1] if x0 is None else x0
    y = _integrate_segments(rhs, [xs, v0, 0.0], -lead, t, getattr(motion, "breakpoints", ()), atol=RTOL * np.array([1e-6, 1e-4, 1e-3]))
    w, v, a = motion(t)
    x, xd, V = y
    return t, {"a": a, "w_base": w, "v_base": v, "x": x, "x_dot": xd, "u": v + xd, "V": V, "P": V**2 / R}, wells


# ============================================================== c) quarter car on a rig


def quarter_car_rig(
    *,
    m_s: float = 300.0,
    m_u: float = 30.0,
    k_s: float = 15000.0,
    c_s: float = 1000.0,
    k_t: float = 180000.0,
    c_t: float = 100.0,
    effect: str | None = None,
    f_c: float = 100.0,
    v_eps: float = 1e-3,
    k_m: float = 6000.0,
    c_m: float = 200.0,
    bw_force: float = 100.0,
    bw_dy: float = 0.005,
    bw_beta: float = 0.5,
    bw_gamma: float = 0.5,
    bw_n: float = 1.0,
    drive="random",
    y_rms: float = 0.02,
    band: tuple[float, float] = (0.5, 15.0),
    exponent: float = 2.0,
    freq: float = 1.0,
    amplitude: float = 0.01,
    chirp: tuple[float, float, float] = (0.5, 15.0, 30.0),
    seed: int = 1,
    duration: float = 30.0,
    fs_fine: float = 6400.0,
    history: float = 1.0,
    lead_in: float | None = None,
):
    """Quarter car (2 DOF) on a hydraulic rig, about static equilibrium (no gravity),
    positions + up, sign conventions of fmus/suspension/README.md:

        defl = z_s - z_u                            (+ in extension)
        F_sd = -k_s defl - c_s defl' + F_nl         (strut force on the body)
        f_tire = k_t (y - z_u) + c_t (y' - z_u')
        m_s z_s'' = F_sd
        m_u z_u'' = f_tire - F_sd

    y(t) [m] is the rig displacement under the tire (record column `road.y`).
    One effect, `effect`:
      None        F_nl = 0
      'coulomb'   strut friction F_nl = -f_c tanh(defl' / v_eps)   (f_c = 100 N, v_eps = 1 mm/s)
      'maxwell'   a spring k_m in series with a damper c_m, in parallel with the strut
                  (a top mount / gas-spring hysteresis): damper stroke q,
                  c_m q' = k_m (defl - q),  F_nl = -k_m (defl - q)
                  (k_m = 6000 N/m, c_m = 200 N s/m: corner k_m/(2 pi c_m) = 4.8 Hz)
      'bouc_wen'  Bouc-Wen hysteresis F_nl = -bw_force z, dimensionless z with
                  d_y z' = defl' - beta |defl'| |z|^(n-1) z - gamma defl' |z|^n
                  (bw_force = 100 N, d_y = 5 mm, beta = gamma = 0.5, n = 1: |z| <= 1)
    Defaults (fmus/suspension/README.md, Chater Table 4): m_s 300 kg, m_u 30 kg,
    k_s 15000 N/m, c_s 1000 N s/m, k_t 180000 N/m, c_t 100 N s/m.

    drive: 'random' (band-limited Gaussian rig displacement over `band` Hz,
    displacement PSD ~ f^-exponent, exponent 2 = flat velocity as ISO 8608's
    w = 2, rms `y_rms` = 2 cm (then about 0.35 m/s and 19 m/s^2 rms), 64
    log-spaced components, seed `seed`), 'sine' (y = amplitude
    sin(2 pi freq t)), 'chirp' (displacement amplitude `amplitude`, chirp =
    (f0, f1, sweep_time)), or a callable t -> (y, y', y'').
    lead_in: None = 18 / slowest decay rate of the linear part (12.5 s nominal).

    Returns t and signals 'y', 'y_dot', 'z_s', 'z_u', 'v_s', 'v_u', 'a_s', 'a_u',
    'defl', 'defl_dot', 'f_sd', 'f_tire', 'f_nl' (QUARTER_CAR_COLUMNS maps them to
    record column names).
    """
    if effect not in (None, "coulomb", "maxwell", "bouc_wen"):
        raise ValueError(f"effect must be None, 'coulomb', 'maxwell' or 'bouc_wen'; got {effect!r}")
    if drive == "random":
        motion = band_random(band[0], band[1], y_rms, of="displacement", exponent=exponent, seed=seed, spacing="log")
    elif drive == "sine":
        motion = sine_motion(freq, amplitude, of="displacement")
    elif drive == "chirp":
        motion = Chirp(chirp[0], chirp[1], chirp[2], amplitude, of="displacement")
    elif callable(drive):
        motion = drive
    else:
        raise ValueError(f"drive must be 'random', 'sine', 'chirp' or a callable; got {drive!r}")

    def forces(t, st):
        zs, vs, zu, vu = st[0], st[1], st[2], st[3]
        y, yd, _ = motion(t)
        d, dd = zs - zu, vs - vu
        extra = None
        if effect == "coulomb":
            fnl = -f_c * np.tanh(dd / v_eps)
        elif effect == "maxwell":
            q = st[4]
            fnl = -k_m * (d - q)
            extra = k_m * (d - q) / c_m
        elif effect == "bouc_wen":
            z = st[4]
            az = np.abs(z)
            fnl = -bw_force * z
            extra = (dd - bw_beta * np.abs(dd) * az ** (bw_n - 1) * z - bw_gamma * dd * az**bw_n) / bw_dy
        else:
            fnl = 0.0 * d
        fsd = -k_s * d - c_s * dd + fnl
        ft = k_t * (y - zu) + c_t * (yd - vu)
        return y, yd, d, dd, fsd, ft, fnl, extra

    disp_vel = _disp_vel_of(motion)
    tanh = math.tanh

    def rhs(t, st):  # the scalar twin of forces(), for speed
        zs, vs, zu, vu = st[:4].tolist()
        y, yd = disp_vel(t)
        d, dd = zs - zu, vs - vu
        fsd = -k_s * d - c_s * dd
        out = None
        if effect == "coulomb":
            fsd -= f_c * tanh(dd / v_eps)
        elif effect == "maxwell":
            q = float(st[4])
            fsd -= k_m * (d - q)
            out = k_m * (d - q) / c_m
        elif effect == "bouc_wen":
            z = float(st[4])
            az = abs(z)
            fsd -= bw_force * z
            zn1 = z if bw_n == 1.0 else az ** (bw_n - 1) * z
            out = (dd - bw_beta * abs(dd) * zn1 - bw_gamma * dd * az**bw_n) / bw_dy
        ft = k_t * (y - zu) + c_t * (yd - vu)
        r = [vs, fsd / m_s, vu, (ft - fsd) / m_u]
        if out is not None:
            r.append(out)
        return r

    A = np.array(
        [
            [0, 1, 0, 0],
            [-k_s / m_s, -c_s / m_s, k_s / m_s, c_s / m_s],
            [0, 0, 0, 1],
            [k_s / m_u, c_s / m_u, -(k_s + k_t) / m_u, -(c_s + c_t) / m_u],
        ],
        dtype=float,
    )
    if effect == "maxwell":
        A = np.pad(A, ((0, 1), (0, 1)))
        A[1, [0, 2, 4]] += np.array([-k_m, k_m, k_m]) / m_s
        A[3, [0, 2, 4]] -= np.array([-k_m, k_m, k_m]) / m_u
        A[4, [0, 2, 4]] = np.array([k_m, -k_m, -k_m]) / c_m
    lead = _auto_lead_in(A, history) if lead_in is None else max(lead_in, history)
    t = _grid(duration, history, fs_fine)
    n_st = 4 if effect in (None, "coulomb") else 5
    scale = np.array([1e-3, 1e-2, 1e-3, 1e-2, 1e-3 if effect == "maxwell" else 1e-2])[:n_st]
    # coulomb: tanh(v/v_eps) is stiff while sticking; bouc_wen: |defl_dot| has a kink at 0
    method = "LSODA" if effect in ("coulomb", "bouc_wen") else "DOP853"
    st = _integrate_segments(rhs, np.zeros(n_st), -lead, t, getattr(motion, "breakpoints", ()), atol=RTOL * scale, method=method)
    y, yd, d, dd, fsd, ft, fnl, _ = forces(t, st)
    return t, {
        "y": y,
        "y_dot": yd,
        "z_s": st[0],
        "z_u": st[2],
        "v_s": st[1],
        "v_u": st[3],
        "a_s": fsd / m_s,
        "a_u": (ft - fsd) / m_u,
        "defl": d,
        "defl_dot": dd,
        "f_sd": fsd,
        "f_tire": ft,
        "f_nl": np.broadcast_to(fnl, t.shape).copy(),
    }


def quarter_car_frf(f, *, m_s=300.0, m_u=30.0, k_s=15000.0, c_s=1000.0, k_t=180000.0, c_t=100.0):
    """Closed form (z_s/y, z_u/y) of the linear quarter car (complex) at f [Hz]."""
    s = 1j * TWO_PI * np.asarray(f, dtype=float)
    ks, kt = k_s + c_s * s, k_t + c_t * s
    # [m_s s^2 + ks, -ks; -ks, m_u s^2 + ks + kt] [Zs; Zu] = [0; kt Y]
    det = (m_s * s**2 + ks) * (m_u * s**2 + ks + kt) - ks**2
    return ks * kt / det, (m_s * s**2 + ks) * kt / det


# ============================================================== d) the DAQ


@dataclass
class Daq:
    """Data-acquisition settings.

    fs: sample rate [Hz]. noise, offset, gain, sign: one value for every channel
    or a dict {channel: value} (unlisted channels: noise 0, offset 0, gain 1,
    sign +1). Measured = sign * gain * clean + offset + e, with e Gaussian,
    std = noise * |gain| * rms(clean) (noise relative to the channel's rms,
    e.g. 0.02 = 2 %). time_digits: significant digits of the printed time
    (None = full precision, repr); daq() returns the times rounded to them.
    seed: numpy default_rng seed of the noise. Anti-alias filter: linear phase
    FIR (Kaiser), flat to 1e-5 up to passband * fs, at least stop_db down from
    fs / 2 on; applied zero phase by resample_poly.
    """

    fs: float = 100.0
    noise: float | Mapping[str, float] = 0.0
    offset: float | Mapping[str, float] = 0.0
    gain: float | Mapping[str, float] = 1.0
    sign: int | Mapping[str, int] = 1
    time_digits: int | None = None
    seed: int = 0
    passband: float = 0.4
    stop_db: float = 100.0

    def of(self, what: str, channel: str) -> float:
        """The setting `what` ('noise', 'offset', 'gain', 'sign') of `channel`."""
        v = getattr(self, what)
        if isinstance(v, Mapping):
            return float(v.get(channel, _NEUTRAL[what]))
        return float(v)


_NEUTRAL = {"noise": 0.0, "offset": 0.0, "gain": 1.0, "sign": 1.0}


def _round_sig(x: np.ndarray, digits: int | None) -> np.ndarray:
    if digits is None:
        return np.asarray(x, dtype=float)
    return np.array([float(f"{v:.{digits}g}") for v in x])


def anti_alias_filter(fs_fine: float, fs: float, passband: float = 0.4, stop_db: float = 100.0):
    """(h, up, down): the FIR used by daq() at the rate fs_fine * up."""
    ratio = Fraction(fs / fs_fine).limit_denominator(10000)
    if abs(float(ratio) * fs_fine - fs) > 1e-9 * fs:
        raise ValueError(f"fs {fs} Hz is not a simple rational fraction of the fine rate {fs_fine} Hz")
    up, down = ratio.numerator, ratio.denominator
    if up > down:
        raise ValueError(f"fs {fs} Hz exceeds the fine rate {fs_fine} Hz")
    rate = fs_fine * up
    width = (0.5 - passband) * fs
    numtaps, beta = kaiserord(stop_db, width / (0.5 * rate))
    numtaps |= 1  # odd: symmetric about a sample, zero phase in resample_poly
    h = firwin(numtaps, 0.5 * (passband + 0.5) * fs, window=("kaiser", beta), fs=rate)
    return h, up, down


def daq(t: np.ndarray, signals: Mapping[str, np.ndarray], daq: Daq, duration: float | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Sample fine-grid signals like a DAQ.

    t must be uniform (the models' grid). Each signal is anti-alias filtered and
    resampled to daq.fs (scipy.signal.resample_poly, zero phase); output sample n
    is at t[0] + n / fs. Samples before max(0, t[0] + edge) and after t[-1] - edge
    (edge = the filter's half length) are dropped: the record starts at the
    first sample at t >= 0 (models: the end of the lead-in) whose filter window
    lies inside the data, and its time restarts at 0 there; with `duration`,
    it ends at the last sample at or before that (record) time. Then gain, sign,
    offset and noise per channel (see Daq; the noise rms is taken over the kept
    samples). Returns (times, channels)."""
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    fs_fine = 1.0 / float(np.mean(dt))
    if np.max(np.abs(dt * fs_fine - 1.0)) > 1e-6:
        raise ValueError("t is not a uniform grid")
    h, up, down = anti_alias_filter(fs_fine, daq.fs, daq.passband, daq.stop_db)
    edge = (len(h) - 1) / 2 / (fs_fine * up)
    first = None
    rng = np.random.default_rng(daq.seed)
    out: dict[str, np.ndarray] = {}
    for name, x in signals.items():
        x = np.asarray(x, dtype=float)
        if x.shape != t.shape:
            raise ValueError(f"signal {name!r} has shape {x.shape}, t has {t.shape}")
        yr = resample_poly(x, up, down, window=h)
        tr = t[0] + np.arange(yr.size) / daq.fs
        keep = (tr >= max(0.0, t[0] + edge) - 1e-9 / daq.fs) & (tr <= t[-1] - edge + 1e-9 / daq.fs)
        if duration is not None:
            keep &= np.cumsum(keep) <= math.floor(duration * daq.fs + 1e-9) + 1
        if first is None:
            first = keep
        clean = yr[keep]
        g, sg = daq.of("gain", name), daq.of("sign", name)
        if sg not in (1.0, -1.0):
            raise ValueError(f"sign of {name!r} must be +1 or -1, not {sg}")
        rms = math.sqrt(float(np.mean(clean**2)))
        e = daq.of("noise", name) * abs(g) * rms * rng.standard_normal(clean.size)
        out[name] = sg * g * clean + daq.of("offset", name) + e
    if first is None:
        raise ValueError("no signal")
    n = int(first.sum())
    if n < 2:
        raise ValueError(f"the fine record ({t[0]} .. {t[-1]} s) is too short for the anti-alias filter (edge {edge:.3g} s)")
    times = _round_sig(np.arange(n) / daq.fs, daq.time_digits)
    return times, out


def write_record(path, times, columns: Mapping[str, np.ndarray], time_digits: int | None = None) -> Path:
    """CSV `time,<col1>,<col2>,...`: every value printed with repr (shortest exact
    round trip), the time with `time_digits` significant digits ('%.{d}g') when
    set. Raises ValueError when the printed times are not strictly increasing
    (too few digits) or a value is not finite."""
    path = Path(path)
    times = np.asarray(times, dtype=float)
    cols = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
    for k, v in cols.items():
        if v.shape != times.shape:
            raise ValueError(f"column {k!r} has shape {v.shape}, times {times.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"column {k!r} has a non-finite value")
    tcell = [repr(float(x)) if time_digits is None else f"{x:.{time_digits}g}" for x in times]
    tparsed = np.array([float(s) for s in tcell])
    if np.any(np.diff(tparsed) <= 0):
        i = int(np.argmax(np.diff(tparsed) <= 0))
        raise ValueError(f"printed times not strictly increasing at rows {i + 1}, {i + 2}: {tcell[i]}, {tcell[i + 1]} (time_digits {time_digits})")
    names = list(cols)
    lines = ["time," + ",".join(names)]
    data = [cols[n] for n in names]
    for i, tc in enumerate(tcell):
        lines.append(tc + "," + ",".join(repr(float(d[i])) for d in data))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def write_daq_record(path, t, signals: Mapping[str, np.ndarray], settings: Daq, duration: float | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """daq() then write_record(); returns what daq() returned."""
    times, out = daq(t, signals, settings, duration=duration)
    write_record(path, times, out, time_digits=settings.time_digits)
    return times, out


# ============================================================== e) seat on a moving floor

# Record column names of the seat's signals (fmus/seat/README.md: absolute
# fore-aft positions, travel = x1 - x_floor) and of the floor (the road unit).
SEAT_COLUMNS = {
    "a_floor": "road.y_ddot",
    "w_floor": "road.y",
    "v_floor": "road.y_dot",
    "a1": "seat.a1",
    "a2": "seat.a2",
    "a3": "seat.a3",
    "travel": "seat.travel",
    "travel_dot": "seat.travel_dot",
}


def _seat_matrices(masses, k_mech, c_mech, k_pelvis, c_pelvis, k_neck, c_neck, k_back, c_back):
    """M, C, K of the three masses in coordinates RELATIVE TO THE FLOOR,
    q = (x1 - x_f, x2 - x_f, x3 - x_f): every spring and damper joins two
    masses or a mass and the floor, so M q'' + C q' + K q = -M 1 a_floor + f
    holds exactly (the floor's motion enters through its acceleration alone)."""
    M = np.diag(np.asarray(masses, dtype=float))

    def chain(to_floor_1, between_12, between_23, to_floor_2):
        return np.array(
            [
                [to_floor_1 + between_12, -between_12, 0.0],
                [-between_12, between_12 + between_23 + to_floor_2, -between_23],
                [0.0, -between_23, between_23],
            ]
        )

    K = chain(k_mech, k_pelvis, k_neck, k_back)
    C = chain(c_mech, c_pelvis, c_neck, c_back)
    return M, C, K


def seat_suspension(
    *,
    masses: tuple[float, float, float] = (25.18, 46.77, 8.04),
    k_mech: float = 10000.0,
    c_mech: float = 1000.0,
    k_pelvis: float = 15815.0,
    c_pelvis: float = 582.0,
    k_neck: float = 5809.0,
    c_neck: float = 59.0,
    k_back: float = 50.0,
    c_back: float = 5.0,
    mu: float = 0.0,
    v_slip: float = 1e-3,
    gravity: float = 9.81,
    drive="random",
    a_rms: float = 2.0,
    band: tuple[float, float] = (0.5, 12.5),
    freq: float = 1.5,
    amplitude: float = 1.0,
    seed: int = 1,
    duration: float = 30.0,
    fs_fine: float = 8000.0,
    history: float = 0.5,
    lead_in: float | None = None,
    at_rest: str = "floor",
):
    """A seat suspension on a floor moving fore-aft, carrying a seated person
    of three masses (the seat frame with the pelvis, the torso, the head), in
    physical terms and in coordinates relative to the floor.

    q_i = x_i - x_floor (q_1 is the suspension travel); masses m_1..m_3:

        m_1 q_1'' = -k_mech q_1 - c_mech q_1' + k_pelvis (q_2 - q_1) + c_pelvis (q_2' - q_1') - F_fric - m_1 a
        m_2 q_2'' = -k_pelvis (q_2 - q_1) - c_pelvis (q_2' - q_1') + k_neck (q_3 - q_2) + c_neck (q_3' - q_2')
                    - k_back q_2 - c_back q_2' - m_2 a
        m_3 q_3'' = -k_neck (q_3 - q_2) - c_neck (q_3' - q_2') - m_3 a
        F_fric    = mu (m_1 + m_2 + m_3) g tanh(q_1' / v_slip)

    a(t) the floor's acceleration; absolute accelerations x_i'' = q_i'' + a.
    k_mech, c_mech: the suspension mechanism between the floor and m_1;
    k_pelvis, c_pelvis: m_1-m_2 (the buttocks and the trunk); k_neck, c_neck:
    m_2-m_3; k_back, c_back: the backrest between the floor and m_2. The
    friction of the mechanism (guides, bearings) is Coulomb's, smoothed over a
    slip speed v_slip (1 mm/s: it sticks in effect, creeping at v_slip
    atanh(F/F_max)). Defaults: Maciejewski et al.'s seated 80 kg person and
    seat (their Appendix A; their c are our k, their d our c).

    drive: 'random' (band-limited Gaussian floor ACCELERATION, flat PSD over
    `band` Hz, rms `a_rms`, 64 components, seed `seed`: truth.band_random),
    'sine' (a = amplitude sin(2 pi freq t)), or a callable t -> (w, v, a).
    lead_in: None = 18 / the slowest decay rate of the linear system (mu = 0).
    With lead_in = 0 and history = 0 the run starts at t = 0: at_rest =
    'floor', the masses at rest relative to the floor (q = q' = 0; the
    project's seat unit starts so, its velocities at the floor's);
    'absolute', at rest at x_i = 0 (q = -w, q' = -w' at the start).

    Returns t and signals 'a_floor', 'w_floor', 'v_floor', 'q1', 'q2', 'q3',
    'q1_dot', 'q2_dot', 'q3_dot', 'a1', 'a2', 'a3' (absolute), 'travel' = q1,
    'travel_dot' = q1', 'f_fric' (on m_1, + along x), and the powers
    'p_floor' (what the floor's acceleration does on the masses in the
    floor's frame, -a sum m_i q_i'), 'p_damp' (the dampers and the friction
    together, >= 0) for an energy balance.
    """
    M, C, K = _seat_matrices(masses, k_mech, c_mech, k_pelvis, c_pelvis, k_neck, c_neck, k_back, c_back)
    m = np.diag(M).copy()
    Minv = 1.0 / m
    f_max = mu * float(np.sum(m)) * gravity
    if drive == "random":
        motion = band_random(band[0], band[1], a_rms, of="acceleration", seed=seed)
    elif drive == "sine":
        motion = sine_motion(freq, amplitude, of="acceleration")
    elif callable(drive):
        motion = drive
    else:
        raise ValueError(f"drive must be 'random', 'sine' or a callable; got {drive!r}")
    acc = _acc_of(motion)

    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = -K * Minv[:, None]
    A[3:, 3:] = -C * Minv[:, None]
    lead = _auto_lead_in(A, history) if lead_in is None else max(lead_in, history)

    def rhs(t, y):
        q, qd = y[:3], y[3:]
        f = -(K @ q) - (C @ qd) - m * acc(t)
        if f_max:
            f[0] -= f_max * math.tanh(qd[0] / v_slip)
        return np.concatenate([qd, f * Minv])

    t = _grid(duration, history, fs_fine)
    scale = np.array([1e-3, 1e-3, 1e-3, 1e-2, 1e-2, 1e-2])
    if at_rest == "floor":
        y0 = np.zeros(6)
    elif at_rest == "absolute":
        w0, v0, _ = motion(-lead)
        y0 = np.array([-w0, -w0, -w0, -v0, -v0, -v0], dtype=float)
    else:
        raise ValueError(f"at_rest must be 'floor' or 'absolute', not {at_rest!r}")
    # friction: tanh(v / v_slip) is stiff while sticking (F_max / v_slip / m_1 ~ 1e3 1/s)
    method = "LSODA" if f_max else "DOP853"
    y = _integrate_segments(rhs, y0, -lead, t, getattr(motion, "breakpoints", ()), atol=RTOL * scale, method=method)
    w, v, a = motion(t)
    q, qd = y[:3], y[3:]
    f_fric = -f_max * np.tanh(qd[0] / v_slip) if f_max else np.zeros_like(t)
    qdd = (-(K @ q) - (C @ qd) - np.outer(m, a)) * Minv[:, None]
    qdd[0] += f_fric / m[0]
    p_damp = np.einsum("it,ij,jt->t", qd, C, qd) - f_fric * qd[0]
    return t, {
        "a_floor": a,
        "w_floor": w,
        "v_floor": v,
        "q1": q[0],
        "q2": q[1],
        "q3": q[2],
        "q1_dot": qd[0],
        "q2_dot": qd[1],
        "q3_dot": qd[2],
        "a1": qdd[0] + a,
        "a2": qdd[1] + a,
        "a3": qdd[2] + a,
        "travel": q[0],
        "travel_dot": qd[0],
        "f_fric": f_fric,
        "p_floor": -a * (m @ qd),
        "p_damp": p_damp,
    }


def seat_frf(f, **params):
    """Closed form (X1/A, X3/A) absolute-acceleration transmissibilities of
    the linear seat (mu = 0) per unit floor acceleration, and Q1/A (the travel),
    complex at f [Hz]: (-w^2 M + i w C + K) Q = -M 1 A, X_i'' = Q_i'' + A."""
    keys = ("masses", "k_mech", "c_mech", "k_pelvis", "c_pelvis", "k_neck", "c_neck", "k_back", "c_back")
    defaults = dict(masses=(25.18, 46.77, 8.04), k_mech=10000.0, c_mech=1000.0, k_pelvis=15815.0, c_pelvis=582.0, k_neck=5809.0, c_neck=59.0, k_back=50.0, c_back=5.0)
    p = {**defaults, **{k: v for k, v in params.items() if k in keys}}
    M, C, K = _seat_matrices(p["masses"], p["k_mech"], p["c_mech"], p["k_pelvis"], p["c_pelvis"], p["k_neck"], p["c_neck"], p["k_back"], p["c_back"])
    out = []
    for fi in np.atleast_1d(np.asarray(f, dtype=float)):
        w = TWO_PI * fi
        Q = np.linalg.solve(-(w**2) * M + 1j * w * C + K, -np.diag(M))
        X = -(w**2) * Q + 1.0
        out.append((X[0], X[2], Q[0]))
    arr = np.array(out)
    return arr[:, 0], arr[:, 1], arr[:, 2]
