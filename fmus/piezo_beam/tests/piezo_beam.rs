//! piezo_beam against what it did not compute: an independent modal analysis
//! (own root finder and quadrature) and the closed-form single-mode FRF of
//! Erturk & Inman (2009), the energy ledger, and Lafarge's lab figures.

use fmu_builder::{Model, Runner};
use nalgebra::Complex;
use piezo_beam::PiezoBeam;
use std::f64::consts::PI;

type C = Complex<f64>;

mod common;
use common::*;

/// The test's own modal model of mode r (0-based): (omega, sigma, theta, c_p).
#[derive(Debug, Clone, Copy)]
struct RefMode {
    omega: f64,
    sigma: f64,
    theta: f64,
    c_p: f64,
    /// Mass-normalised shape at the tip, phi(L).
    phi_tip: f64,
}

fn eps33s() -> f64 {
    // Ferroperm Pz27: eps33T/eps0 = 1800; plane-stress clamped value.
    1800.0 * EPS0 - D31 * D31 * YP
}

/// Roots of the clamped-free characteristic equation with tip mass ratio mu,
/// found by the Illinois (modified regula falsi) method on the function
/// multiplied by exp(-lambda), brackets from a coarse scan.
fn ref_roots(mu: f64, n: usize) -> Vec<f64> {
    let f = |l: f64| ((1.0 + l.cos() * l.cosh()) + l * mu * (l.cos() * l.sinh() - l.sin() * l.cosh())) * (-l).exp();
    let mut out = vec![];
    let mut a = 0.05;
    while out.len() < n {
        let b = a + 0.05;
        let (mut x0, mut x1, mut f0, mut f1) = (a, b, f(a), f(b));
        if f0 * f1 < 0.0 {
            let mut side = 0;
            for _ in 0..200 {
                let x2 = (x0 * f1 - x1 * f0) / (f1 - f0);
                let f2 = f(x2);
                if f2 * f1 > 0.0 {
                    x1 = x2;
                    f1 = f2;
                    if side == -1 {
                        f0 *= 0.5;
                    }
                    side = -1;
                } else {
                    x0 = x2;
                    f0 = f2;
                    if side == 1 {
                        f1 *= 0.5;
                    }
                    side = 1;
                }
                if (x1 - x0).abs() < 1e-14 || f2 == 0.0 {
                    break;
                }
            }
            out.push(0.5 * (x0 + x1));
        }
        a = b;
    }
    out
}

/// Gauss-Legendre 5-point on 200 panels.
fn integrate(g: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let xs = [0.0, 0.538_469_310_105_683, -0.538_469_310_105_683, 0.906_179_845_938_664, -0.906_179_845_938_664];
    let ws = [
        0.568_888_888_888_889,
        0.478_628_670_499_366,
        0.478_628_670_499_366,
        0.236_926_885_056_189,
        0.236_926_885_056_189,
    ];
    let n = 200;
    let h = (b - a) / n as f64;
    let mut s = 0.0;
    for k in 0..n {
        let c = a + (k as f64 + 0.5) * h;
        for (x, w) in xs.iter().zip(&ws) {
            s += w * g(c + 0.5 * h * x);
        }
    }
    0.5 * h * s
}

fn ref_modes(m_tip: f64, series: bool) -> Vec<RefMode> {
    let m = B * (RHO_S * HS + 2.0 * RHO_P * HP);
    let yi = B / 12.0 * YS * HS.powi(3) + 2.0 * B * YP * (HP.powi(3) / 12.0 + HP * ((HP + HS) / 2.0).powi(2));
    let mu = m_tip / (m * L);
    let e31 = D31 * YP;
    let (c_p, vt) = if series {
        (eps33s() * B * L / (2.0 * HP), e31 * B * (HP + HS) / 2.0)
    } else {
        (2.0 * eps33s() * B * L / HP, e31 * B * (HP + HS))
    };
    ref_roots(mu, 4)
        .into_iter()
        .map(|lam| {
            let k = lam / L;
            let num = lam.sin() - lam.sinh() + lam * mu * (lam.cos() - lam.cosh());
            let den = lam.cos() + lam.cosh() - lam * mu * (lam.sin() - lam.sinh());
            let s = num / den;
            let phi = |x: f64| (k * x).cos() - (k * x).cosh() + s * ((k * x).sin() - (k * x).sinh());
            let dphi = |x: f64| k * (-(k * x).sin() - (k * x).sinh() + s * ((k * x).cos() - (k * x).cosh()));
            let norm = m * integrate(|x| phi(x) * phi(x), 0.0, L) + m_tip * phi(L).powi(2);
            let a = 1.0 / norm.sqrt();
            RefMode {
                omega: lam * lam * (yi / (m * L.powi(4))).sqrt(),
                sigma: a * (m * integrate(phi, 0.0, L) + m_tip * phi(L)),
                theta: vt * a * dphi(L),
                c_p,
                phi_tip: a * phi(L),
            }
        })
        .collect()
}

/// Erturk-Inman single-mode voltage per base acceleration, v/a.
fn frf(md: &RefMode, zeta: f64, r: f64, f: f64) -> C {
    let w = 2.0 * PI * f;
    let j = C::new(0.0, 1.0);
    let z = C::new(md.omega * md.omega - w * w, 2.0 * zeta * md.omega * w);
    -j * w * md.theta * r * md.sigma / (z * (1.0 + j * w * r * md.c_p) + j * w * r * md.theta * md.theta)
}

/// Least-squares amplitude of a sinusoid of angular frequency w (with offset).
fn amplitude(ts: &[f64], ys: &[f64], w: f64) -> f64 {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut rr = nalgebra::Vector3::<f64>::zeros();
    for (&t, &y) in ts.iter().zip(ys) {
        let p = nalgebra::Vector3::new((w * t).sin(), (w * t).cos(), 1.0);
        m += p * p.transpose();
        rr += p * y;
    }
    let c = m.lu().solve(&rr).expect("regular");
    c[0].hypot(c[1])
}

/// Steady-state amplitude of `out` under a_base = acc sin(2 pi f t).
fn harmonic(setup: impl Fn(&mut Runner<PiezoBeam>), f: f64, acc: f64, out: &str) -> f64 {
    let mut r: Runner<PiezoBeam> = Runner::new();
    setup(&mut r);
    r.init(0.0).unwrap();
    let w = 2.0 * PI * f;
    let h = 1.0 / (f * 100.0);
    let t_settle = 0.6; // slowest decay e^{-25 t} (mode 1) and RC <= 0.02 s
    let n_per = (0.1 * f).ceil().max(5.0);
    let n_steps = ((t_settle + n_per / f) / h).round() as usize;
    let (mut ts, mut ys) = (vec![], vec![]);
    for k in 0..n_steps {
        let t = k as f64 * h;
        let a0 = acc * (w * t).sin();
        let a1 = acc * (w * (t + h)).sin();
        r.set("a_base", a0).unwrap();
        r.set_input_derivative("a_base", (a1 - a0) / h).unwrap();
        r.step(h).unwrap();
        if r.time() > t_settle {
            ts.push(r.time());
            ys.push(r.get(out).unwrap());
        }
    }
    amplitude(&ts, &ys, w)
}

fn with_load(r_load: f64, n: i32) -> impl Fn(&mut Runner<PiezoBeam>) {
    move |r: &mut Runner<PiezoBeam>| {
        r.set("r_load", r_load).unwrap();
        r.set_int("n_modes", n).unwrap();
    }
}

#[test]
fn calculated_frequencies_match_an_independent_modal_analysis() {
    for m_tip in [0.0, 0.01] {
        let refm = ref_modes(m_tip, true);
        let mut r: Runner<PiezoBeam> = Runner::new();
        r.set("m_tip", m_tip).unwrap();
        r.init(0.0).unwrap();
        for (k, md) in refm.iter().enumerate() {
            let f_ref = md.omega / (2.0 * PI);
            let f_unit = r.get(&format!("f_mode_{}", k + 1)).unwrap();
            let err = (f_unit - f_ref) / f_ref;
            println!(
                "m_tip {m_tip} kg, mode {}: unit {f_unit:.4} Hz, independent {f_ref:.4} Hz, error {:.2e}",
                k + 1,
                err
            );
            assert!(err.abs() < 0.005);
        }
        assert!((r.get("f_sc").unwrap() - refm[0].omega / (2.0 * PI)).abs() < 1e-6 * refm[0].omega);
        // m_rigid with one mode = total - sigma_1^2
        let m_total = B * (RHO_S * HS + 2.0 * RHO_P * HP) * L + m_tip;
        let m_rigid = r.get("m_rigid").unwrap();
        assert!((m_rigid - (m_total - refm[0].sigma.powi(2))).abs() < 1e-9, "m_rigid {m_rigid}");
        // closed-form single-mode open-circuit frequency
        let f_oc_ref = (refm[0].omega.powi(2) + refm[0].theta.powi(2) / refm[0].c_p).sqrt() / (2.0 * PI);
        assert!((r.get("f_oc").unwrap() - f_oc_ref).abs() < 1e-6 * f_oc_ref);
        assert!((r.get("c_p").unwrap() - refm[0].c_p).abs() < 1e-12 * refm[0].c_p);
    }
}

/// DFT magnitude of samples at frequency f.
fn dft(ys: &[f64], dt: f64, f: f64) -> f64 {
    let w = 2.0 * PI * f * dt;
    let (mut re, mut im) = (0.0, 0.0);
    for (k, y) in ys.iter().enumerate() {
        let (s, c) = (w * k as f64).sin_cos();
        re += y * c;
        im -= y * s;
    }
    re.hypot(im)
}

#[test]
fn simulated_resonances_match_the_characteristic_equation() {
    // Impulse of the clamp, short-circuited electrodes (load external, v_p = 0),
    // light damping; the peaks of the spectrum of w_tip_dot are the damped
    // natural frequencies, sqrt(1 - zeta^2) below the short-circuit ones.
    let zeta = 0.005;
    for m_tip in [0.0, 0.01] {
        let refm = ref_modes(m_tip, true);
        let mut r: Runner<PiezoBeam> = Runner::new();
        r.set("m_tip", m_tip).unwrap();
        r.set("zeta", zeta).unwrap();
        r.set_int("n_modes", 4).unwrap();
        r.set_enum("load", "external").unwrap();
        r.init(0.0).unwrap();
        let dt = 2e-5;
        let mut ys = vec![];
        for k in 0..50_000 {
            r.set("a_base", if k == 0 { 100.0 } else { 0.0 }).unwrap();
            r.step(dt).unwrap();
            ys.push(r.get("w_tip_dot").unwrap());
        }
        for (k, md) in refm.iter().enumerate() {
            let f_ref = md.omega / (2.0 * PI);
            // fine grid +-3 % around the reference, then a parabola through the top three
            let grid: Vec<f64> = (0..=600).map(|i| f_ref * (0.97 + 0.0001 * i as f64)).collect();
            let mags: Vec<f64> = grid.iter().map(|&f| dft(&ys, dt, f)).collect();
            let i = (1..grid.len() - 1).max_by(|&a, &b| mags[a].partial_cmp(&mags[b]).unwrap()).unwrap();
            let (y0, y1, y2) = (mags[i - 1], mags[i], mags[i + 1]);
            let frac = 0.5 * (y0 - y2) / (y0 - 2.0 * y1 + y2);
            let f_peak = grid[i] + frac * (grid[1] - grid[0]);
            let f_sc = f_peak / (1.0 - zeta * zeta).sqrt();
            let err = (f_sc - f_ref) / f_ref;
            println!("m_tip {m_tip} kg, mode {}: simulated {f_sc:.3} Hz, characteristic equation {f_ref:.3} Hz, error {:+.3} %", k + 1, err * 100.0);
            assert!(err.abs() < 0.005, "mode {} off by {} %", k + 1, err * 100.0);
        }
    }
}

#[test]
fn single_mode_voltage_and_power_match_the_closed_form_frf() {
    let md = ref_modes(0.0, true)[0];
    let zeta = 0.039;
    let freqs = [20.0, 50.0, 80.0, 95.0, 100.0, 103.0, 106.0, 110.0, 120.0, 150.0, 200.0];
    let mut worst: f64 = 0.0;
    for r_load in [22e3, 122e3, 222e3, 1e6] {
        println!(
            "R = {:.0} kOhm:   f [Hz]   |v| sim [V]   closed [V]   err %   P=|v|^2/(2R) sim [mW]   closed [mW]",
            r_load / 1e3
        );
        for &f in &freqs {
            let v_sim = harmonic(with_load(r_load, 1), f, 1.0, "v");
            let v_cf = frf(&md, zeta, r_load, f).norm();
            let err = (v_sim - v_cf) / v_cf;
            let err_p = (v_sim * v_sim - v_cf * v_cf) / (v_cf * v_cf);
            worst = worst.max(err.abs()).max(err_p.abs());
            println!(
                "                 {f:6.1}   {v_sim:11.5}   {v_cf:10.5}   {:+.3}   {:12.5}   {:12.5}",
                err * 100.0,
                v_sim * v_sim / (2.0 * r_load) * 1e3,
                v_cf * v_cf / (2.0 * r_load) * 1e3
            );
        }
    }
    println!("worst voltage/power error {:.3} %", worst * 100.0);
    assert!(worst < 0.02);
}

#[test]
fn optimal_load_from_a_sweep_matches_the_closed_form() {
    let md = ref_modes(0.0, true)[0];
    let zeta = 0.039;
    let f = md.omega / (2.0 * PI);
    let w = md.omega;
    let z = C::new(md.omega * md.omega - w * w, 2.0 * zeta * md.omega * w);
    let r_cf = z.norm() / (w * (z * md.c_p + md.theta * md.theta).norm());
    let grid: Vec<f64> = (-8..=8).map(|k| r_cf * 10f64.powf(k as f64 / 16.0)).collect();
    let p: Vec<f64> = grid
        .iter()
        .map(|&r| {
            let v = harmonic(with_load(r, 1), f, 1.0, "v");
            v * v / (2.0 * r)
        })
        .collect();
    let i = (1..grid.len() - 1).max_by(|&a, &b| p[a].partial_cmp(&p[b]).unwrap()).unwrap();
    let (x0, x1) = (grid[i - 1].ln(), grid[i].ln());
    let (y0, y1, y2) = (p[i - 1].ln(), p[i].ln(), p[i + 1].ln());
    let d = x1 - x0;
    let x_opt = x1 + 0.5 * d * (y0 - y2) / (y0 - 2.0 * y1 + y2);
    let r_sim = x_opt.exp();
    let mut r: Runner<PiezoBeam> = Runner::new();
    r.init(0.0).unwrap();
    let r_unit = r.get("r_opt").unwrap();
    println!(
        "excitation at f_sc = {f:.2} Hz: swept optimum {:.2} kOhm, closed form |Z|/(w|Z C_p + theta^2|) {:.2} kOhm (unit's r_opt {:.2} kOhm), 1/(w C_p) = {:.2} kOhm, error {:+.2} %",
        r_sim / 1e3,
        r_cf / 1e3,
        r_unit / 1e3,
        1.0 / (w * md.c_p) / 1e3,
        (r_sim - r_cf) / r_cf * 100.0
    );
    assert!(((r_sim - r_cf) / r_cf).abs() < 0.02);
}

#[test]
fn response_converges_as_modes_are_added() {
    let f1 = ref_modes(0.0, true)[0].omega / (2.0 * PI);
    for f in [f1, 300.0, 800.0] {
        let vs: Vec<f64> = (1..=4).map(|n| harmonic(with_load(122e3, n), f, 1.0, "v")).collect();
        let ws: Vec<f64> = (1..=4).map(|n| harmonic(with_load(122e3, n), f, 1.0, "w_tip")).collect();
        let dv: Vec<f64> = (1..4).map(|k| ((vs[k] - vs[k - 1]) / vs[3]).abs()).collect();
        let dw: Vec<f64> = (1..4).map(|k| ((ws[k] - ws[k - 1]) / ws[3]).abs()).collect();
        let fmt = |x: &[f64]| x.iter().map(|v| format!("{v:.4e}")).collect::<Vec<_>>().join(", ");
        println!(
            "f = {f:.2} Hz: |v| for 1..4 modes [{}] V, successive relative changes [{}]; |w_tip| [{}] m, changes [{}]",
            fmt(&vs),
            fmt(&dv),
            fmt(&ws),
            fmt(&dw)
        );
        if f == f1 {
            let rel: Vec<String> = (1..4).map(|k| format!("{:+.2} %", (vs[k] - vs[0]) / vs[0] * 100.0)).collect();
            println!("   at f_sc, voltage with 2, 3, 4 modes vs 1 mode: {} (Lafarge reports +0.3, +0.45, +0.6 % on the first mode)", rel.join(", "));
        }
        assert!(dv[2] < dv[1] && dv[1] < dv[0], "voltage does not converge at {f} Hz");
        assert!(dw[2] < dw[1] && dw[1] < dw[0], "tip deflection does not converge at {f} Hz");
        if f < 400.0 {
            assert!(dv[2] < 0.01 && dw[2] < 0.01, "the 4th mode still changes the response by more than 1 % at {f} Hz");
        }
    }
}

fn ledger(setup: impl Fn(&mut Runner<PiezoBeam>), external: bool) -> (f64, f64, f64) {
    let mut r: Runner<PiezoBeam> = Runner::new();
    setup(&mut r);
    r.init(0.0).unwrap();
    let h = 2e-5;
    let (mut worst, mut worst_el, mut e_max): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for k in 0..25_000 {
        let t = k as f64 * h;
        // chirp 30 -> 530 Hz through the first two modes, 8 m/s2
        let ph = |t: f64| 2.0 * PI * (30.0 * t + 500.0 * t * t);
        let (a0, a1) = (8.0 * ph(t).sin(), 8.0 * ph(t + h).sin());
        r.set("a_base", a0).unwrap();
        r.set_input_derivative("a_base", (a1 - a0) / h).unwrap();
        if external {
            let v0 = 3.0 * (2.0 * PI * 90.0 * t).sin();
            let v1 = 3.0 * (2.0 * PI * 90.0 * (t + h)).sin();
            r.set("v_p", v0).unwrap();
            r.set_input_derivative("v_p", (v1 - v0) / h).unwrap();
        }
        r.step(h).unwrap();
        let e_in = r.get("e_in").unwrap();
        let stored = r.get("e_kinetic").unwrap()
            + r.get("e_strain").unwrap()
            + r.get("e_damping").unwrap()
            + r.get("e_elec").unwrap();
        e_max = e_max.max(e_in.abs()).max(r.get("e_damping").unwrap());
        worst = worst.max((e_in - stored).abs());
        if !external {
            let el = r.get("e_cap").unwrap() + r.get("e_load").unwrap() + r.get("e_leak").unwrap();
            worst_el = worst_el.max((r.get("e_elec").unwrap() - el).abs());
        }
    }
    (worst / e_max, worst_el / e_max, e_max)
}

/// A ledger case: its name, what it sets, and whether the load is external.
type LedgerCase = (&'static str, Box<dyn Fn(&mut Runner<PiezoBeam>)>, bool);

#[test]
fn energy_ledger_closes() {
    let cases: Vec<LedgerCase> = vec![
        ("defaults (1 mode, 122 kOhm)", Box::new(|_r: &mut Runner<PiezoBeam>| {}), false),
        (
            "4 modes, tip mass, c_quad, k_cubic, r_leak",
            Box::new(|r: &mut Runner<PiezoBeam>| {
                r.set_int("n_modes", 4).unwrap();
                r.set("m_tip", 0.005).unwrap();
                r.set("c_quad", 2.0).unwrap();
                r.set("k_cubic", 2e10).unwrap();
                r.set("r_leak", 300e3).unwrap();
            }),
            false,
        ),
        (
            "parallel, 3 modes, external v_p",
            Box::new(|r: &mut Runner<PiezoBeam>| {
                r.set_int("n_modes", 3).unwrap();
                r.set_enum("connection", "parallel").unwrap();
                r.set_enum("load", "external").unwrap();
            }),
            true,
        ),
    ];
    for (name, setup, external) in cases {
        let (rel, rel_el, e) = ledger(setup, external);
        println!("{name}: largest energy {e:.4e} J, ledger residual {rel:.2e}, electrical split residual {rel_el:.2e} (relative)");
        assert!(rel < 1e-6 && rel_el < 1e-6);
    }
}

#[test]
fn reaction_force_does_not_feed_through_the_base_acceleration() {
    let mut r: Runner<PiezoBeam> = Runner::new();
    r.set_int("n_modes", 2).unwrap();
    r.init(0.0).unwrap();
    for k in 0..200 {
        r.set("a_base", 5.0 * (k as f64 * 0.05).sin()).unwrap();
        r.step(1e-4).unwrap();
    }
    let f0 = r.get("f_base").unwrap();
    let i0 = r.get("i_p").unwrap();
    let u0 = r.get("w_tip_abs_dot").unwrap();
    assert!(u0 != 0.0);
    r.set("a_base", 1e3).unwrap();
    assert_eq!(r.get("f_base").unwrap(), f0);
    assert_eq!(r.get("i_p").unwrap(), i0);
    assert_eq!(r.get("w_tip_abs_dot").unwrap(), u0);
}

#[test]
fn bad_parameters_are_refused_naming_the_variable() {
    for (name, value) in [
        ("length", 0.0),
        ("length", -0.065),
        ("width", 0.0),
        ("t_p", -1e-4),
        ("t_s", 0.0),
        ("zeta", 0.0),
        ("zeta", 1.5),
        ("zeta", -0.1),
        ("m_tip", -0.01),
        ("r_load", 0.0),
    ] {
        let mut r: Runner<PiezoBeam> = Runner::new();
        let err = r.set(name, value).expect_err("refused").to_string();
        println!("{name} = {value}: {err}");
        assert!(err.contains(name));
    }
    let mut r: Runner<PiezoBeam> = Runner::new();
    // Declared below 1, and 1 itself refused, by the framework at the set.
    let err = r.set("zeta", 1.0).expect_err("zeta = 1 refused").to_string();
    println!("zeta = 1: {err}");
    assert!(err.contains("zeta") && err.contains("must be below 1"), "{err}");
    for n in [0, 5, -1] {
        let mut r: Runner<PiezoBeam> = Runner::new();
        let err = r.set_int("n_modes", n).expect_err("refused").to_string();
        println!("n_modes = {n}: {err}");
        assert!(err.contains("n_modes"));
    }
}

/// Peak over frequency of the closed-form single-mode response.
fn peak(md: &RefMode, zeta: f64, r: f64, acc: f64) -> (f64, f64) {
    let f0 = md.omega / (2.0 * PI);
    let mut best = (0.0, 0.0);
    for i in 0..=20000 {
        let f = f0 * (0.8 + 0.4 * i as f64 / 20000.0);
        let v = frf(md, zeta, r, f).norm() * acc;
        if v > best.1 {
            best = (f, v);
        }
    }
    best
}

#[test]
fn lab_figures_of_lafarge_beside_ours() {
    println!(
        "Lafarge 2018 section 3 (measured) beside this unit at its defaults (Table 1 as docs/interfaces.md reads it):"
    );
    println!("{:<38} {:>12} {:>12} {:>10}", "quantity", "Lafarge", "ours", "distance");
    let row = |q: &str, theirs: f64, ours: f64| {
        println!("{q:<38} {theirs:>12.4} {ours:>12.4} {:>+9.1}%", (ours - theirs) / theirs * 100.0)
    };
    for (m_tip, zeta, acc, f_lab, v_lab, p_lab) in
        [(0.0, 0.039, 1.0, 91.0, 13.0, 1.4e-3), (0.01, 0.08, 0.6, 43.5, 12.0, 1.1e-3)]
    {
        let md = ref_modes(m_tip, true)[0];
        let r_l = 122e3;
        let (f_pk, _) = peak(&md, zeta, r_l, acc);
        let setup = move |r: &mut Runner<PiezoBeam>| {
            r.set("m_tip", m_tip).unwrap();
            r.set("zeta", zeta).unwrap();
        };
        let v = harmonic(setup, f_pk, acc, "v");
        let p = v * v / r_l; // Lafarge's "power amplitude": |v|^2 / R (= 13 V, 1.4 mW at 122 kOhm)
                             // optimal load for the peak power over frequency, closed form on a grid
        let mut best = (0.0, 0.0);
        for k in 0..=400 {
            let rr = 1e4 * 10f64.powf(k as f64 / 200.0);
            let (_, vp) = peak(&md, zeta, rr, acc);
            if vp * vp / rr > best.1 {
                best = (rr, vp * vp / rr);
            }
        }
        println!("-- m_tip = {} g, zeta = {zeta}, {acc} m/s2, R = 122 kOhm", m_tip * 1e3);
        row("first resonance [Hz]", f_lab, md.omega / (2.0 * PI));
        row("voltage amplitude at resonance [V]", v_lab, v);
        row("power amplitude |v|^2/R [mW]", p_lab * 1e3, p * 1e3);
        row("optimal load (peak power) [kOhm]", 122.0, best.0 / 1e3);
        // If the lab amplitude was 1 g (resp. 0.6 g) rather than 1 m/s2 (see README):
        let g = 9.81;
        row("  voltage if the excitation was in g [V]", v_lab, v * g);
        row("  power if the excitation was in g [mW]", p_lab * 1e3, p * g * g * 1e3);
        // The ceiling of a resonant harvester limited by its mechanical
        // damping (electrical damping equal to it, at resonance): mean power
        // m_eff a^2 / (16 zeta omega); the amplitude of v^2/R is twice that.
        let p_ceiling = md.sigma.powi(2) * acc * acc / (8.0 * zeta * md.omega);
        row("  ceiling of |v|^2/R at this accel. [mW]", p_lab * 1e3, p_ceiling * 1e3);
        assert!(p <= 1.001 * p_ceiling, "{p} W above the damping-limited ceiling {p_ceiling} W");
        assert!(best.1 <= 1.001 * p_ceiling, "the best load's {} W above the ceiling {p_ceiling} W", best.1);
    }
}

// ---------------------------------------------------------------------------
// Lumped parameterization, absolute tip velocity, bistable and asymmetric wells
// ---------------------------------------------------------------------------

/// Least-squares fit of y = c_s sin(w t) + c_c cos(w t) + c_0: the phasor
/// c_s + j c_c (y = Im(Y e^{jwt})).
fn phasor(ts: &[f64], ys: &[f64], w: f64) -> C {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut rr = nalgebra::Vector3::<f64>::zeros();
    for (&t, &y) in ts.iter().zip(ys) {
        let p = nalgebra::Vector3::new((w * t).sin(), (w * t).cos(), 1.0);
        m += p * p.transpose();
        rr += p * y;
    }
    let c = m.lu().solve(&rr).expect("regular");
    C::new(c[0], c[1])
}

/// Drives a_base = acc sin(2 pi f t) (piecewise linear, `per_period` samples a
/// period), lets it settle for `t_settle`, and returns the steady-state
/// phasors of the outputs `outs` over the next `n_per` periods.
fn harmonic_phasors(
    setup: &dyn Fn(&mut Runner<PiezoBeam>),
    f: f64,
    acc: f64,
    t_settle: f64,
    n_per: f64,
    per_period: f64,
    outs: &[&str],
) -> Vec<C> {
    let mut r: Runner<PiezoBeam> = Runner::new();
    setup(&mut r);
    r.init(0.0).unwrap();
    let w = 2.0 * PI * f;
    let h = 1.0 / (f * per_period);
    let n_steps = ((t_settle + n_per / f) / h).round() as usize;
    let mut ts = vec![];
    let mut ys: Vec<Vec<f64>> = vec![vec![]; outs.len()];
    for k in 0..n_steps {
        let t = k as f64 * h;
        let a0 = acc * (w * t).sin();
        let a1 = acc * (w * (t + h)).sin();
        r.set("a_base", a0).unwrap();
        r.set_input_derivative("a_base", (a1 - a0) / h).unwrap();
        r.step(h).unwrap();
        if r.time() > t_settle {
            ts.push(r.time());
            for (y, o) in ys.iter_mut().zip(outs) {
                y.push(r.get(o).unwrap());
            }
        }
    }
    ys.iter().map(|y| phasor(&ts, y, w)).collect()
}

/// A lumped beam (not the defaults) for the closed-form checks.
#[derive(Clone, Copy)]
struct Lumped {
    f_n: f64,
    m: f64,
    theta: f64,
    c: f64,
    zeta: f64,
}

impl Lumped {
    fn set(&self, r: &mut Runner<PiezoBeam>) {
        r.set_enum("parameterization", "lumped").unwrap();
        r.set("f_n", self.f_n).unwrap();
        r.set("m_modal", self.m).unwrap();
        r.set("coupling", self.theta).unwrap();
        r.set("c_electrode", self.c).unwrap();
        r.set("zeta", self.zeta).unwrap();
    }
    fn k(&self) -> f64 {
        self.m * (2.0 * PI * self.f_n).powi(2)
    }
}

/// The SDOF electromechanical FRF written out from the lumped equations
///   m x'' + 2 zeta w_n m x' + m w_n^2 x + Theta v = -m a,  C v' + v/R = Theta x'
/// with a = A e^{jwt}: (m Z) X + Theta V = -m A, (jwC + 1/R) V = jw Theta X,
/// Z = w_n^2 - w^2 + 2j zeta w_n w, so
///   V/A = -jw Theta R m / (m Z (1 + jwRC) + jw R Theta^2),  X = V (1 + jwRC)/(jw R Theta).
fn lumped_frf(l: &Lumped, r: f64, f: f64) -> (C, C) {
    let w = 2.0 * PI * f;
    let wn = 2.0 * PI * l.f_n;
    let j = C::new(0.0, 1.0);
    let z = C::new(wn * wn - w * w, 2.0 * l.zeta * wn * w);
    let v = -j * w * l.theta * r * l.m / (l.m * z * (1.0 + j * w * r * l.c) + j * w * r * l.theta * l.theta);
    let x = v * (1.0 + j * w * r * l.c) / (j * w * r * l.theta);
    (v, x)
}

#[test]
fn lumped_voltage_matches_the_closed_form_sdof_frf() {
    // Not the defaults: 60 Hz, 4 g, k^2 = Theta^2/(k C) about 6 %.
    let lb = Lumped { f_n: 60.0, m: 4e-3, theta: 1.5e-3, c: 40e-9, zeta: 0.05 };
    println!(
        "lumped beam f_n {} Hz, m_modal {} kg, coupling {} N/V, c_electrode {} F, zeta {}: k^2 = {:.4}",
        lb.f_n,
        lb.m,
        lb.theta,
        lb.c,
        lb.zeta,
        lb.theta.powi(2) / (lb.k() * lb.c)
    );
    let mut worst: f64 = 0.0;
    let mut worst_phase: f64 = 0.0;
    let mut worst_fed: f64 = 0.0;
    for r_load in [20e3, 122e3, 1e6] {
        for f in [20.0, 50.0, 58.0, 60.0, 62.0, 70.0, 120.0] {
            let setup = move |r: &mut Runner<PiezoBeam>| {
                lb.set(r);
                r.set("r_load", r_load).unwrap();
            };
            let got = harmonic_phasors(&setup, f, 2.0, 0.8, 10.0, 200.0, &["v", "w_tip"]);
            let (v_cf, x_cf) = lumped_frf(&lb, r_load, f);
            let (v_cf, x_cf) = (v_cf * 2.0, x_cf * 2.0); // per unit acceleration, driven at 2 m/s2
            let err = (got[0] - v_cf).norm() / v_cf.norm();
            let err_x = (got[1] - x_cf).norm() / x_cf.norm();
            // The input is the sine sampled 200 times a period and joined by
            // lines: its fundamental is sinc^2(w h/2) times the sine's, in phase.
            let half = PI / 200.0;
            let sinc2 = (half.sin() / half).powi(2);
            let err_fed = (got[0] - v_cf * sinc2).norm() / v_cf.norm();
            worst_fed = worst_fed.max(err_fed).max((got[1] - x_cf * sinc2).norm() / x_cf.norm());
            let err_amp = (got[0].norm() - v_cf.norm()) / v_cf.norm();
            let err_ph = got[0].arg() - v_cf.arg();
            worst = worst.max(err).max(err_x);
            worst_phase = worst_phase.max(err_ph.abs());
            println!(
                "R {:7.0} Ohm, f {f:5.1} Hz: |v| {:.6e} V (closed {:.6e}, {:+.2e}), phase {:+.5} rad (closed {:+.5}, {:+.2e}); |phasor error| v {err:.2e}, w_tip {err_x:.2e}",
                r_load,
                got[0].norm(),
                v_cf.norm(),
                err_amp,
                got[0].arg(),
                v_cf.arg(),
                err_ph
            );
        }
    }
    println!(
        "worst relative phasor error (amplitude and phase) {worst:.2e}, worst phase error {worst_phase:.2e} rad; against the fundamental of the input as fed (sinc^2 = {:.3e} below 1) {worst_fed:.2e}",
        1.0 - (PI / 200.0 / (PI / 200.0).sin()).powi(-2)
    );
    assert!(worst < 1e-3, "lumped FRF off by {worst}");
    assert!(worst_fed < 1e-5, "lumped FRF off by {worst_fed} after the input's sinc^2");
}

/// Runs `setup` with a_base = `scale` * (a 40-160 Hz chirp plus a bump), records outputs.
fn record(setup: &dyn Fn(&mut Runner<PiezoBeam>), scale: f64, outs: &[&str]) -> Vec<Vec<f64>> {
    let mut r: Runner<PiezoBeam> = Runner::new();
    setup(&mut r);
    r.init(0.0).unwrap();
    let h = 5e-5;
    let a = |t: f64| {
        6.0 * (2.0 * PI * (40.0 * t + 200.0 * t * t)).sin()
            + if t < 0.01 { 20.0 * (PI * t / 0.01).sin().powi(2) } else { 0.0 }
    };
    let mut ys: Vec<Vec<f64>> = vec![vec![]; outs.len()];
    for k in 0..6000 {
        let t = k as f64 * h;
        let (a0, a1) = (scale * a(t), scale * a(t + h));
        r.set("a_base", a0).unwrap();
        r.set_input_derivative("a_base", (a1 - a0) / h).unwrap();
        r.step(h).unwrap();
        for (y, o) in ys.iter_mut().zip(outs) {
            y.push(r.get(o).unwrap());
        }
    }
    ys
}

fn max_abs(y: &[f64]) -> f64 {
    y.iter().fold(0.0, |m, v| m.max(v.abs()))
}

#[test]
fn lumped_model_from_a_geometry_run_reproduces_mode_1() {
    // Geometry beam with one mode, a 4 g tip mass, air drag and cubic stiffness on.
    let m_tip = 0.004;
    let geo = move |r: &mut Runner<PiezoBeam>| {
        r.set("m_tip", m_tip).unwrap();
        r.set("c_quad", 0.5).unwrap();
        r.set("k_cubic", 5e9).unwrap();
    };
    let mut g: Runner<PiezoBeam> = Runner::new();
    geo(&mut g);
    g.init(0.0).unwrap();
    let (f_sc, m_modal, theta_1, c_p, forcing) = (
        g.get("f_sc").unwrap(),
        g.get("m_modal_1").unwrap(),
        g.get("theta_1").unwrap(),
        g.get("c_p").unwrap(),
        g.get("forcing_1").unwrap(),
    );
    // The unit's tip-referred modal mass and forcing factor against the test's own modal analysis.
    let md = ref_modes(m_tip, true)[0];
    let (m_ref, gamma_ref) = (1.0 / md.phi_tip.powi(2), md.phi_tip * md.sigma);
    println!("m_tip {m_tip} kg: m_modal_1 {m_modal:.10e} kg (independent {m_ref:.10e}), forcing_1 {forcing:.10} (independent {gamma_ref:.10}), theta_1 {theta_1:.6e} N/V, f_sc {f_sc:.6} Hz");
    assert!(((m_modal - m_ref) / m_ref).abs() < 1e-6 && ((forcing - gamma_ref) / gamma_ref).abs() < 1e-6);
    assert!(((theta_1 - md.theta / md.phi_tip) / theta_1).abs() < 1e-6);
    assert!(((g.get("m_eff_1").unwrap() - forcing * forcing * m_modal) / (forcing * forcing * m_modal)).abs() < 1e-12);

    let outs = ["w_tip", "w_tip_dot", "v", "i_p", "f_base"];
    let y_geo = record(&geo, 1.0, &outs);
    let lum = move |r: &mut Runner<PiezoBeam>| {
        r.set_enum("parameterization", "lumped").unwrap();
        r.set("f_n", f_sc).unwrap();
        r.set("m_modal", m_modal).unwrap();
        r.set("coupling", theta_1).unwrap();
        r.set("c_electrode", c_p).unwrap();
        r.set("c_quad", 0.5).unwrap();
        r.set("k_cubic", 5e9).unwrap();
    };
    let y_lum = record(&lum, forcing, &outs);
    // Forcing factor 1 on the same a_base: a different (smaller) response.
    let y_uncorrected = record(&lum, 1.0, &outs);
    for (k, o) in outs.iter().enumerate() {
        // The reaction of mode 1 on the clamp is forcing_1 times the lumped one.
        let s = if *o == "f_base" { forcing } else { 1.0 };
        let peak = max_abs(&y_geo[k]);
        let dev = y_geo[k].iter().zip(&y_lum[k]).fold(0.0_f64, |m, (a, b)| m.max((a - s * b).abs())) / peak;
        let dev_unc = y_geo[k].iter().zip(&y_uncorrected[k]).fold(0.0_f64, |m, (a, b)| m.max((a - s * b).abs())) / peak;
        println!("{o:>9}: peak {peak:.4e}; lumped driven by forcing_1*a_base deviates by {dev:.2e} of the peak (driven by a_base alone: {dev_unc:.2e})");
        assert!(dev < 1e-6, "{o}: {dev}");
        assert!(dev_unc > 0.05);
    }
}

#[test]
fn shipped_lumped_defaults_are_the_geometry_beam() {
    let mut g: Runner<PiezoBeam> = Runner::new();
    g.init(0.0).unwrap();
    let mut l: Runner<PiezoBeam> = Runner::new();
    l.set_enum("parameterization", "lumped").unwrap();
    l.init(0.0).unwrap();
    for name in ["f_sc", "f_oc", "c_p", "theta_1", "m_modal_1", "k_tip", "r_opt"] {
        let (a, b) = (g.get(name).unwrap(), l.get(name).unwrap());
        let err = (b - a) / a;
        println!("{name:>9}: geometry {a:.12e}, lumped defaults {b:.12e}, relative difference {err:.1e}");
        assert!(err.abs() < 1e-6, "{name}");
    }
    // m_eff_1 is sigma_1^2 = forcing_1^2 m_modal_1 with the geometry, m_modal in the lumped model.
    let (gamma, m_modal) = (g.get("forcing_1").unwrap(), g.get("m_modal_1").unwrap());
    assert!(((g.get("m_eff_1").unwrap() - gamma * gamma * m_modal) / m_modal).abs() < 1e-12);
    assert_eq!(l.get("m_eff_1").unwrap(), l.get("m_modal").unwrap());
    // The lumped model's definitions.
    assert_eq!(l.get("forcing_1").unwrap(), 1.0);
    assert_eq!(l.get("m_rigid").unwrap(), 0.0);
    assert_eq!(l.get("f_sc").unwrap(), l.get("f_n").unwrap());
    assert_eq!(l.get("c_p").unwrap(), l.get("c_electrode").unwrap());
    assert_eq!(l.get("theta_1").unwrap(), l.get("coupling").unwrap());
    for name in ["lambda_1", "f_mode_2", "f_mode_3", "f_mode_4", "m_beam"] {
        assert_eq!(l.get(name).unwrap(), 0.0, "{name}");
    }
    // Closed forms for the uniform cantilever without tip mass: phi_r(L)^2 = 4/(m L),
    // so m_modal_1 = m L/4 and the one-mode tip stiffness is lambda_1^4 YI/(4 L^3);
    // the forcing factor against the test's own modal analysis (Erturk's 1.566).
    let m = B * (RHO_S * HS + 2.0 * RHO_P * HP);
    let yi = B / 12.0 * YS * HS.powi(3) + 2.0 * B * YP * (HP.powi(3) / 12.0 + HP * ((HP + HS) / 2.0).powi(2));
    let lam = ref_roots(0.0, 1)[0];
    let k_cf = lam.powi(4) * yi / (4.0 * L.powi(3));
    let md = ref_modes(0.0, true)[0];
    println!(
        "m_modal_1 {m_modal:.12e} kg vs m L/4 {:.12e}; k_tip {:.6} N/m vs lambda_1^4 YI/(4 L^3) {k_cf:.6} (3 YI/L^3 = {:.6}); forcing_1 {gamma:.10} vs {:.10}",
        m * L / 4.0,
        g.get("k_tip").unwrap(),
        3.0 * yi / L.powi(3),
        md.phi_tip * md.sigma
    );
    assert!(((m_modal - m * L / 4.0) / m_modal).abs() < 1e-9);
    assert!(((g.get("k_tip").unwrap() - k_cf) / k_cf).abs() < 1e-9);
    assert!(((gamma - md.phi_tip * md.sigma) / gamma).abs() < 1e-9 && (gamma - 1.566).abs() < 5e-4);
    // The lumped warning about n_modes, and none with the geometry.
    let mut l3: Runner<PiezoBeam> = Runner::new();
    l3.set_enum("parameterization", "lumped").unwrap();
    l3.set_int("n_modes", 3).unwrap();
    l3.init(0.0).unwrap();
    let inst = l3.instance();
    let w = inst.sim.model.warnings(&inst.sim.values);
    println!("warnings, lumped with n_modes = 3: {w:?}");
    assert!(w.iter().any(|m| m.contains("n_modes")));
    let mut g3: Runner<PiezoBeam> = Runner::new();
    g3.set_int("n_modes", 3).unwrap();
    g3.init(0.0).unwrap();
    let inst = g3.instance();
    assert!(inst.sim.model.warnings(&inst.sim.values).is_empty());
}

/// Free decay after a short nudge of the clamp (a_base = -nudge for 0.1 ms
/// pushes the tip by sign(nudge)), then 1.5 s at rest; the final w_tip.
fn settle(setup: &dyn Fn(&mut Runner<PiezoBeam>), nudge: f64) -> (f64, f64) {
    let mut r: Runner<PiezoBeam> = Runner::new();
    setup(&mut r);
    r.init(0.0).unwrap();
    r.set("a_base", -nudge).unwrap();
    r.step(1e-4).unwrap();
    r.set("a_base", 0.0).unwrap();
    for _ in 0..1500 {
        r.step(1e-3).unwrap();
    }
    (r.get("w_tip").unwrap(), r.get("w_tip_dot").unwrap())
}

#[test]
fn bistable_beam_settles_in_the_wells_of_the_closed_form() {
    let lb = Lumped { f_n: 103.155_890_617_305_45, m: 1.057_471_025e-3, theta: -8.8e-4, c: 2e-8, zeta: 0.039 };
    let k = lb.k();
    let k3 = 1e9;
    for (k_magnet, k_quad) in [(2.0 * k, 0.0), (1.5 * k, 0.0), (2.0 * k, 3e5), (2.0 * k, -3e5)] {
        let setup = move |r: &mut Runner<PiezoBeam>| {
            lb.set(r);
            r.set("k_cubic", k3).unwrap();
            r.set("k_magnet", k_magnet).unwrap();
            r.set("k_quad", k_quad).unwrap();
        };
        // Equilibria: w (k3 w^2 + k_quad w + (k - k_magnet)) = 0.
        let d = (k_quad * k_quad - 4.0 * k3 * (k - k_magnet)).sqrt();
        let (w_plus, w_minus) = ((-k_quad + d) / (2.0 * k3), (-k_quad - d) / (2.0 * k3));
        if k_quad == 0.0 {
            assert!((w_plus - ((k_magnet - k) / k3).sqrt()).abs() < 1e-15);
        }
        for (nudge, w_eq) in [(0.5, w_plus), (-0.5, w_minus)] {
            let (w, w_dot) = settle(&setup, nudge);
            let err = (w - w_eq) / w_eq;
            println!("k_magnet {:.3} k, k_quad {k_quad:+.1e} N/m2, nudge {nudge:+}: settles at {w:+.8e} m (closed form {w_eq:+.8e}, error {err:+.1e}), w_tip_dot {w_dot:.1e} m/s", k_magnet / k);
            assert!(err.abs() < 1e-4);
        }
    }
    // Geometry with 3 modes: the static tip stiffness k_tip (1/sum phi_r(L)^2/omega_r^2) sets the wells.
    let mut r0: Runner<PiezoBeam> = Runner::new();
    r0.set_int("n_modes", 3).unwrap();
    r0.init(0.0).unwrap();
    let k_tip = r0.get("k_tip").unwrap();
    let geo = move |r: &mut Runner<PiezoBeam>| {
        r.set_int("n_modes", 3).unwrap();
        r.set("k_cubic", k3).unwrap();
        r.set("k_magnet", 2.0 * k_tip).unwrap();
        r.set("k_quad", 3e5).unwrap();
    };
    let d = (9e10 + 4.0 * k3 * k_tip).sqrt();
    for (nudge, w_eq) in [(0.5, (-3e5 + d) / (2.0 * k3)), (-0.5, (-3e5 - d) / (2.0 * k3))] {
        let (w, _) = settle(&geo, nudge);
        let err = (w - w_eq) / w_eq;
        println!("geometry, 3 modes, k_tip {k_tip:.4} N/m, k_magnet 2 k_tip, k_quad 3e5 N/m2, nudge {nudge:+}: settles at {w:+.8e} m (closed form {w_eq:+.8e}, error {err:+.1e})");
        assert!(err.abs() < 1e-4);
    }
    // Below the beam's stiffness the origin stays the only equilibrium.
    let mono = move |r: &mut Runner<PiezoBeam>| {
        lb.set(r);
        r.set("k_cubic", k3).unwrap();
        r.set("k_magnet", 0.5 * k).unwrap();
    };
    let (w, _) = settle(&mono, 0.5);
    println!("k_magnet 0.5 k: settles at {w:.2e} m");
    assert!(w.abs() < 1e-9);
    // k_magnet above k_tip without k_cubic: warned.
    let mut r: Runner<PiezoBeam> = Runner::new();
    r.set("k_magnet", 2.0 * lb.k()).unwrap();
    r.init(0.0).unwrap();
    let inst = r.instance();
    let w = inst.sim.model.warnings(&inst.sim.values);
    println!("warnings, k_magnet > k_tip, k_cubic = 0: {w:?}");
    assert!(w.iter().any(|m| m.contains("k_magnet")));
}

#[test]
fn ledger_closes_with_the_double_well_and_the_absolute_tip_velocity_is_v_clamp_plus_w_tip_dot() {
    // A shallow double well (k_magnet 1.3 k_tip) driven at 40 Hz, 30 m/s2: it snaps through.
    let (f, acc) = (40.0, 30.0);
    let w = 2.0 * PI * f;
    let (k3, ratio) = (1e9, 1.3);
    let cases: Vec<(&str, bool, f64, f64)> =
        vec![("geometry, 2 modes, c_quad", false, 1e5, 0.5), ("lumped", true, -1e5, 0.0)];
    for (name, lumped, k_quad, c_quad) in cases {
        let base = move |r: &mut Runner<PiezoBeam>| {
            if lumped {
                r.set_enum("parameterization", "lumped").unwrap();
            } else {
                r.set_int("n_modes", 2).unwrap();
            }
        };
        let mut r0: Runner<PiezoBeam> = Runner::new();
        base(&mut r0);
        r0.init(0.0).unwrap();
        let k_tip = r0.get("k_tip").unwrap();
        let k_magnet = ratio * k_tip;
        let mut r: Runner<PiezoBeam> = Runner::new();
        base(&mut r);
        r.set("k_magnet", k_magnet).unwrap();
        r.set("k_cubic", k3).unwrap();
        r.set("k_quad", k_quad).unwrap();
        r.set("c_quad", c_quad).unwrap();
        r.init(0.0).unwrap();
        // Well bottoms: roots of k3 w^2 + k_quad w + (k_tip - k_magnet) = 0.
        let d = (k_quad * k_quad - 4.0 * k3 * (k_tip - k_magnet)).sqrt();
        let (w_plus, w_minus) = ((-k_quad + d) / (2.0 * k3), (-k_quad - d) / (2.0 * k3));
        let h = 2e-5;
        let (mut worst, mut e_max, mut worst_u, mut worst_sine): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
        let (mut w_lo, mut w_hi): (f64, f64) = (0.0, 0.0);
        let mut v_trap = 0.0;
        for k in 0..30_000 {
            let t = k as f64 * h;
            let (a0, a1) = (acc * (w * t).sin(), acc * (w * (t + h)).sin());
            r.set("a_base", a0).unwrap();
            r.set_input_derivative("a_base", (a1 - a0) / h).unwrap();
            r.step(h).unwrap();
            let t1 = r.time();
            e_max = e_max.max(r.get("e_in").unwrap().abs()).max(r.get("e_damping").unwrap());
            worst = worst.max(r.get("e_balance").unwrap().abs());
            let u = r.get("w_tip_abs_dot").unwrap() - r.get("w_tip_dot").unwrap();
            // The clamp at rest at t = 0 under the input as fed (linear between
            // the samples): the trapezoid sum, exactly; and the sine's closed
            // form acc/w (1 - cos w t), which it approaches to (w h)^2/6 acc/w.
            v_trap += 0.5 * h * (a0 + a1);
            worst_u = worst_u.max((u - v_trap).abs());
            worst_sine = worst_sine.max((u - acc / w * (1.0 - (w * t1).cos())).abs());
            let wt = r.get("w_tip").unwrap();
            w_lo = w_lo.min(wt);
            w_hi = w_hi.max(wt);
        }
        let rel = worst / e_max;
        let (rel_u, rel_sine, bound) = (worst_u / (acc / w), worst_sine / (acc / w), (w * h).powi(2) / 6.0);
        println!(
            "{name}: k_tip {k_tip:.3} N/m, wells {w_minus:.3e} / {w_plus:.3e} m, w_tip in [{w_lo:.3e}, {w_hi:.3e}] m; throughput {e_max:.4e} J, |e_balance| {rel:.2e} of it; \
             w_tip_abs_dot - w_tip_dot vs the integral of the input {rel_u:.2e}, vs acc/w (1 - cos wt) {rel_sine:.2e} of acc/w (interpolation bound {bound:.2e})",
        );
        // Both wells visited (beyond each bottom), ledger closed, velocity right.
        assert!(w_lo < w_minus && w_hi > w_plus);
        assert!(rel < 1e-6);
        assert!(rel_u < 1e-9 && rel_sine < 1.05 * bound);
    }
}

#[test]
fn bad_lumped_and_well_parameters_are_refused_naming_the_variable() {
    for (name, value) in [
        ("k_magnet", -1.0),
        ("k_quad", f64::INFINITY),
        ("k_quad", f64::NAN),
        ("f_n", 0.0),
        ("m_modal", -1e-3),
        ("c_electrode", 0.0),
        ("coupling", f64::INFINITY),
    ] {
        let mut r: Runner<PiezoBeam> = Runner::new();
        let err = r.set(name, value).expect_err("refused").to_string();
        println!("{name} = {value}: {err}");
        assert!(err.contains(name));
    }
    let mut r: Runner<PiezoBeam> = Runner::new();
    r.set_enum("parameterization", "lumped").unwrap();
    r.set("coupling", 0.0).unwrap();
    let err = r.init(0.0).expect_err("coupling = 0 refused").to_string();
    println!("coupling = 0 (lumped): {err}");
    assert!(err.contains("coupling"));
    // The geometry ignores the lumped parameters.
    let mut r: Runner<PiezoBeam> = Runner::new();
    r.set("coupling", 0.0).unwrap();
    r.init(0.0).unwrap();
}

/// The shipped defaults are linear, so the framework steps them exactly (the
/// closed forms above test that stepper); the tip's nonlinear forces hand the
/// steps back to Dormand-Prince, the magnets' negative stiffness does not.
#[test]
fn the_defaults_are_stepped_exactly_and_the_nonlinear_tip_by_the_integrator() {
    let exact = |name: &str, value: f64| {
        let mut r: Runner<PiezoBeam> = Runner::new();
        if !name.is_empty() {
            r.set(name, value).unwrap();
        }
        r.init(0.0).unwrap();
        r.instance().sim.linear.is_some()
    };
    assert!(exact("", 0.0), "the defaults");
    assert!(exact("k_magnet", 10.0), "bistable_stiffness's magnets alone are linear");
    assert!(!exact("c_quad", 1e-3), "quadratic_damping");
    assert!(!exact("k_cubic", 1e6), "cubic_stiffness");
    assert!(!exact("k_quad", 1e3), "asymmetric_well");
}
