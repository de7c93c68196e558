//! suspension against what it did not compute: the 2-DOF transfer functions,
//! the energy ledger, and the stated behaviour of each effect.

use fmu_builder::Runner;
use nalgebra::{Complex, Matrix2, Vector2};
use std::f64::consts::PI;
use suspension::Suspension;

type C = Complex<f64>;

const M_S: f64 = 300.0;
const M_U: f64 = 30.0;
const K_S: f64 = 15000.0;
const C_S: f64 = 1000.0;
const K_T: f64 = 180000.0;
const C_T: f64 = 100.0;

/// (Z_s/Y, Z_u/Y) of the linear quarter car from Newton's law in the
/// frequency domain: [m_s s^2 + c s + k, -(c s + k); -(c s + k), m_u s^2 + c s + k + c_t s + k_t] Z = [0; (c_t s + k_t) Y].
fn transfer(f: f64) -> (C, C) {
    let s = C::new(0.0, 2.0 * PI * f);
    let susp = s * C_S + K_S;
    let tire = s * C_T + K_T;
    let a = Matrix2::new(s * s * M_S + susp, -susp, -susp, s * s * M_U + susp + tire);
    let b = Vector2::new(C::new(0.0, 0.0), tire);
    let z = a.lu().solve(&b).expect("regular");
    (z[0], z[1])
}

/// Least-squares amplitude of y = a sin(wt) + b cos(wt) + c.
fn amplitude(ts: &[f64], ys: &[f64], w: f64) -> f64 {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for (&t, &y) in ts.iter().zip(ys) {
        let phi = nalgebra::Vector3::new((w * t).sin(), (w * t).cos(), 1.0);
        m += phi * phi.transpose();
        r += phi * y;
    }
    let c = m.lu().solve(&r).expect("regular");
    c[0].hypot(c[1])
}

/// Drives the road as a piecewise-linear y_road between the samples at t and
/// t + h (its slope given as input derivative), with y_road_dot = that slope:
/// the tire sees exactly the road whose work e_road integrates.
fn set_road(r: &mut Runner<Suspension>, y: f64, y_next: f64, h: f64) {
    let slope = (y_next - y) / h;
    r.set("y_road", y).unwrap();
    r.set_input_derivative("y_road", slope).unwrap();
    r.set("y_road_dot", slope).unwrap();
}

#[test]
fn harmonic_response_matches_the_transfer_function() {
    let y0 = 0.01;
    let n_f = 20;
    let mut worst: f64 = 0.0;
    println!("  f [Hz]   |Zs/Y| sim   closed     err%   |Zu/Y| sim   closed     err%   |D/Y| sim   closed     err%");
    for k in 0..n_f {
        let f = 0.5 * (100.0f64).powf(k as f64 / (n_f - 1) as f64); // 0.5 .. 50 Hz
        let w = 2.0 * PI * f;
        let period = 1.0 / f;
        let h = (period / 200.0).min(1e-3);
        let t_settle = 10.0; // slowest decay e^{-1.6 t}: transient below 1e-7
        let n_periods = (2.0f64).max((2.0 * f).ceil());
        let t_end = t_settle + n_periods * period;
        let mut r: Runner<Suspension> = Runner::new();
        r.init(0.0).unwrap();
        let (mut ts, mut zs, mut zu, mut dd) = (vec![], vec![], vec![], vec![]);
        let mut t = 0.0;
        while t < t_end - 0.5 * h {
            set_road(&mut r, y0 * (w * t).sin(), y0 * (w * (t + h)).sin(), h);
            r.step(h).unwrap();
            t = r.time();
            if t > t_settle - 1e-12 {
                ts.push(t);
                zs.push(r.get("z_s").unwrap());
                zu.push(r.get("z_u").unwrap());
                dd.push(r.get("defl").unwrap());
            }
        }
        let (hs, hu) = transfer(f);
        let hd = hs - hu;
        let sim = [amplitude(&ts, &zs, w) / y0, amplitude(&ts, &zu, w) / y0, amplitude(&ts, &dd, w) / y0];
        let cf = [hs.norm(), hu.norm(), hd.norm()];
        let err: Vec<f64> = sim.iter().zip(&cf).map(|(s, c)| (s - c) / c * 100.0).collect();
        println!(
            "{f:8.3}   {:10.5} {:10.5} {:7.3}   {:10.5} {:10.5} {:7.3}   {:10.5} {:10.5} {:7.3}",
            sim[0], cf[0], err[0], sim[1], cf[1], err[1], sim[2], cf[2], err[2]
        );
        for e in &err {
            worst = worst.max(e.abs());
        }
    }
    println!("worst error {worst:.4} %");
    assert!(worst < 1.0, "worst FRF error {worst} % exceeds 1 %");
}

/// Runs with a force pulse on the wheel, then free decay; returns the worst
/// ledger residual relative to the injected energy.
fn ledger_free_decay(setup: impl Fn(&mut Runner<Suspension>)) -> (f64, f64) {
    let mut r: Runner<Suspension> = Runner::new();
    setup(&mut r);
    r.init(0.0).unwrap();
    let h = 1e-3;
    let mut worst: f64 = 0.0;
    let mut e_inj: f64 = 0.0;
    for k in 0..3000 {
        let t = k as f64 * h;
        let f = if t < 0.05 { 3000.0 } else { 0.0 };
        let fs = if t < 0.03 { -1500.0 } else { 0.0 };
        r.set("f_unsprung", f).unwrap();
        r.set("f_strut", fs).unwrap();
        r.step(h).unwrap();
        let e_in = r.get("e_road").unwrap() + r.get("e_ext").unwrap();
        let stored = r.get("e_kinetic").unwrap() + r.get("e_potential").unwrap() + r.get("e_dissipated").unwrap();
        e_inj = e_inj.max(e_in.abs());
        worst = worst.max((e_in - stored).abs());
    }
    (worst / e_inj, e_inj)
}

#[test]
fn free_decay_ledger_closes() {
    let (rel, e) = ledger_free_decay(|_| {});
    println!("free decay: injected {e:.4} J, worst |residual|/injected = {rel:.3e}");
    assert!(rel < 1e-6, "ledger residual {rel:e} of the injected energy");
    let (rel, e) = ledger_free_decay(|r| {
        r.set("f_coulomb", 50.0).unwrap();
        r.set("damper_asymmetry", 3.0).unwrap();
        r.set("k_bump", 2e5).unwrap();
        r.set("bump_gap", 0.005).unwrap();
    });
    println!("free decay, friction+asymmetry+bump stop: injected {e:.4} J, worst |residual|/injected = {rel:.3e}");
    assert!(rel < 1e-6, "ledger residual {rel:e} of the injected energy (effects on)");
}

/// Haversine bump of height hb over length lb at speed u, as (y, y_dot).
fn bump(t: f64, hb: f64, duration: f64) -> f64 {
    if t <= 0.0 || t >= duration {
        0.0
    } else {
        0.5 * hb * (1.0 - (2.0 * PI * t / duration).cos())
    }
}

/// Drives a road bump as a piecewise-linear y_road (slope given as input
/// derivative, y_road_dot = that slope): the road the tire sees is exactly
/// the one whose work e_road integrates.
fn run_bump(
    setup: impl Fn(&mut Runner<Suspension>),
    hb: f64,
    mut each: impl FnMut(&mut Runner<Suspension>),
) -> (f64, f64) {
    let mut r: Runner<Suspension> = Runner::new();
    setup(&mut r);
    r.init(0.0).unwrap();
    let h = 5e-4;
    let dur = 0.2; // Lafarge: up 0-0.1 s, down 0.1-0.2 s at 30 km/h
    let mut worst: f64 = 0.0;
    let mut e_inj: f64 = 0.0;
    for k in 0..6000 {
        let t = k as f64 * h;
        set_road(&mut r, bump(t - 0.05, hb, dur), bump(t + h - 0.05, hb, dur), h);
        r.step(h).unwrap();
        each(&mut r);
        let e_in = r.get("e_road").unwrap() + r.get("e_ext").unwrap();
        let stored = r.get("e_kinetic").unwrap() + r.get("e_potential").unwrap() + r.get("e_dissipated").unwrap();
        e_inj = e_inj.max(e_in.abs());
        worst = worst.max((e_in - stored).abs());
    }
    (worst / e_inj, e_inj)
}

#[test]
fn bump_ledger_closes_with_and_without_effects() {
    let (rel, e) = run_bump(|_| {}, 0.08, |_| {});
    println!("bump 8 cm: max injected {e:.3} J, worst residual/injected = {rel:.3e}");
    assert!(rel < 1e-6);
    let mut max_bump: f64 = 0.0;
    let (rel, e) = run_bump(
        |r| {
            r.set("k_bump", 3e5).unwrap();
            r.set("bump_gap", 0.02).unwrap();
            r.set_bool("tire_liftoff", true).unwrap();
        },
        0.12,
        |r| max_bump = max_bump.max(r.get("f_bump").unwrap().abs()),
    );
    println!("bump 12 cm, bump stop + lift-off: max injected {e:.3} J, worst residual/injected = {rel:.3e}, max |f_bump| {max_bump:.1} N");
    assert!(max_bump > 0.0, "the bump stop should have engaged");
    assert!(rel < 1e-6);
}

#[test]
fn bump_stop_engages_at_the_gap_both_ways() {
    for sign in [1.0, -1.0] {
        let mut r: Runner<Suspension> = Runner::new();
        r.set("k_bump", 1e5).unwrap();
        r.set("bump_gap", 0.03).unwrap();
        r.init(0.0).unwrap();
        // slow ramp of the strut force: quasi-static, defl ~ f_strut / k_s
        let h = 1e-3;
        let (mut last_free, mut first_on) = (None, None);
        for k in 0..6000 {
            let t = k as f64 * h;
            r.set("f_strut", sign * 200.0 * t).unwrap();
            r.step(h).unwrap();
            let d = r.get("defl").unwrap();
            let fb = r.get("f_bump").unwrap();
            if d.abs() <= 0.03 {
                assert_eq!(fb, 0.0, "bump force before the gap at defl = {d}");
                last_free = Some(d);
            } else {
                let expect = -d.signum() * 1e5 * (d.abs() - 0.03);
                assert!((fb - expect).abs() < 1e-9 * 1e5, "f_bump {fb} vs {expect}");
                first_on.get_or_insert((d, fb));
            }
        }
        let (d_on, f_on) = first_on.expect("the stop engaged");
        println!(
            "direction {sign:+}: last free defl {:.5} m, first engaged defl {d_on:.5} m with f_bump {f_on:.3} N",
            last_free.unwrap()
        );
        assert!(sign * d_on > 0.0, "rebound (+) and compression (-) both engage");
    }
}

#[test]
fn lift_off_keeps_the_tire_from_pulling() {
    // A 10 cm drop of the road: without lift-off the linear tire pulls the wheel down.
    let drop = |liftoff: bool| -> (f64, f64) {
        let mut r: Runner<Suspension> = Runner::new();
        r.set_bool("tire_liftoff", liftoff).unwrap();
        r.init(0.0).unwrap();
        let f0 = r.get("f_static").unwrap();
        let h = 2e-4;
        let mut min_ft = f64::INFINITY;
        for k in 0..5000 {
            let t = k as f64 * h;
            // ramp down 10 cm in 10 ms
            let y = -0.1 * ((t - 0.01) / 0.01).clamp(0.0, 1.0);
            let y1 = -0.1 * ((t + h - 0.01) / 0.01).clamp(0.0, 1.0);
            set_road(&mut r, y, y1, h);
            r.step(h).unwrap();
            min_ft = min_ft.min(r.get("f_tire").unwrap());
        }
        (min_ft, f0)
    };
    let (min_lin, f0) = drop(false);
    let (min_lift, _) = drop(true);
    println!("static load {f0:.1} N; min f_tire: linear {min_lin:.1} N, with lift-off {min_lift:.1} N");
    assert!(min_lin < -f0 - 100.0, "the drop should make the linear tire pull");
    assert!(min_lift >= -f0 - 1e-9, "lift-off: f_tire {min_lift} below -static load {}", -f0);
}

#[test]
fn friction_sticks_at_small_forcing_and_slips_at_large() {
    let run = |f_c: f64, amp: f64| -> f64 {
        let mut r: Runner<Suspension> = Runner::new();
        r.set("f_coulomb", f_c).unwrap();
        r.init(0.0).unwrap();
        let h = 1e-3;
        let mut vmax: f64 = 0.0;
        for k in 0..4000 {
            let t = k as f64 * h;
            r.set("f_strut", amp * (2.0 * PI * 1.0 * t).sin()).unwrap();
            r.step(h).unwrap();
            if t > 1.0 {
                vmax = vmax.max(r.get("defl_dot").unwrap().abs());
            }
        }
        vmax
    };
    let free = run(0.0, 200.0);
    let stuck = run(500.0, 200.0);
    let slipping = run(500.0, 3000.0);
    println!("max |defl_dot|: no friction {free:.4e} m/s; f_coulomb 500 N at 200 N forcing {stuck:.4e}; at 3000 N {slipping:.4e}");
    assert!(stuck < 0.02 * free, "stick: {stuck} vs {free}");
    assert!(slipping > 10.0 * stuck, "slip at large forcing");
}

#[test]
fn asymmetric_damper_differs_in_rebound_and_compression() {
    let mut r: Runner<Suspension> = Runner::new();
    r.set("damper_asymmetry", 3.0).unwrap();
    r.init(0.0).unwrap();
    let h = 1e-3;
    let (mut c_reb, mut c_comp) = (vec![], vec![]);
    for k in 0..3000 {
        let t = k as f64 * h;
        r.set("f_strut", 2000.0 * (2.0 * PI * 2.0 * t).sin()).unwrap();
        r.step(h).unwrap();
        let (d, dd, f) = (r.get("defl").unwrap(), r.get("defl_dot").unwrap(), r.get("f_spring_damper").unwrap());
        let damper = f + K_S * d; // the spring part removed: f = -k d + damper
        if dd.abs() > 0.01 {
            if dd > 0.0 {
                c_reb.push(-damper / dd)
            } else {
                c_comp.push(-damper / dd)
            }
        }
    }
    let mean = |v: &Vec<f64>| v.iter().sum::<f64>() / v.len() as f64;
    let (cr, cc) = (mean(&c_reb), mean(&c_comp));
    println!("rebound {cr:.3} N.s/m, compression {cc:.3} N.s/m, ratio {:.6}, mean {:.3}", cr / cc, 0.5 * (cr + cc));
    assert!((cr / cc - 3.0).abs() < 1e-9);
    assert!((0.5 * (cr + cc) - C_S).abs() < 1e-6);
}

#[test]
fn strut_force_derivative_matches_finite_difference() {
    let mut r: Runner<Suspension> = Runner::new();
    r.set("f_coulomb", 30.0).unwrap();
    r.init(0.0).unwrap();
    let h = 1e-3;
    r.set("f_unsprung", 1000.0).unwrap();
    for _ in 0..20 {
        r.step(h).unwrap();
    }
    let f0 = r.get("f_spring_damper").unwrap();
    let d0 = r.get_output_derivative("f_spring_damper").unwrap();
    let dt = 1e-6;
    r.step(dt).unwrap();
    let f1 = r.get("f_spring_damper").unwrap();
    let d1 = r.get_output_derivative("f_spring_damper").unwrap();
    let fd = (f1 - f0) / dt;
    println!("d/dt f_spring_damper: reported {:.6} N/s, finite difference {fd:.6} N/s", 0.5 * (d0 + d1));
    assert!((0.5 * (d0 + d1) - fd).abs() < 1e-4 * fd.abs().max(1.0));
}

/// Every output with a derivative, asked in one fmi2GetRealOutputDerivatives
/// (the forces evaluated once: `output_derivatives`), equals each asked
/// alone, bit for bit, and is the slope of its output over a short step.
#[test]
fn all_output_derivatives_in_one_call_match_each_alone_and_the_finite_differences() {
    let names = ["z_s", "z_u", "v_s", "v_u", "defl", "defl_dot", "f_spring_damper"];
    let mut r: Runner<Suspension> = Runner::new();
    r.set("f_coulomb", 30.0).unwrap();
    r.init(0.0).unwrap();
    r.set("f_unsprung", 1000.0).unwrap();
    for _ in 0..20 {
        r.step(1e-3).unwrap();
    }
    let values = |r: &mut Runner<Suspension>| -> Vec<f64> { names.iter().map(|n| r.get(n).unwrap()).collect() };
    let (f0, d0) = (values(&mut r), r.get_output_derivatives(&names).unwrap());
    for (name, d) in names.iter().zip(&d0) {
        assert_eq!(r.get_output_derivative(name).unwrap().to_bits(), d.to_bits(), "{name}");
    }
    let dt = 1e-6;
    r.step(dt).unwrap();
    let (f1, d1) = (values(&mut r), r.get_output_derivatives(&names).unwrap());
    for (k, name) in names.iter().enumerate() {
        let (fd, mean) = ((f1[k] - f0[k]) / dt, 0.5 * (d0[k] + d1[k]));
        assert!(mean != 0.0, "{name}: the forcing moves it");
        assert!(
            (fd - mean).abs() < 1e-4 * (d0[k].abs() + d1[k].abs()),
            "{name}: finite difference {fd}, derivative {mean}"
        );
    }
    let err = r.get_output_derivatives(&["z_s", "a_s"]).unwrap_err().to_string();
    assert_eq!(err, "the derivative of 'a_s' is not available");
}

#[test]
fn bad_parameters_are_refused_naming_the_variable() {
    for (name, value) in [
        ("m_s", 0.0),
        ("m_s", -300.0),
        ("m_u", 0.0),
        ("m_u", -1.0),
        ("m_attached", -0.1),
        ("k_t", 0.0),
        ("damper_asymmetry", 0.0),
    ] {
        let mut r: Runner<Suspension> = Runner::new();
        let err = r.set(name, value).expect_err("refused").to_string();
        println!("{name} = {value}: {err}");
        assert!(err.contains(name), "message '{err}' should name {name}");
    }
}

#[test]
fn static_load_and_attached_mass() {
    let mut r: Runner<Suspension> = Runner::new();
    r.set("m_attached", 0.5).unwrap();
    r.init(0.0).unwrap();
    assert!((r.get("m_wheel").unwrap() - 30.5).abs() < 1e-12);
    assert!((r.get("f_static").unwrap() - 330.5 * 9.81).abs() < 1e-9);
}

/// The shipped defaults are linear, so the framework steps them exactly (the
/// closed forms above test that stepper); each effect of the diagnosis makes
/// the strut or the tire nonlinear and hands the steps back to Dormand-Prince.
#[test]
fn the_defaults_are_stepped_exactly_and_every_effect_by_the_integrator() {
    let exact = |set: &[(&str, f64)], liftoff: bool| {
        let mut r: Runner<Suspension> = Runner::new();
        for (name, value) in set {
            r.set(name, *value).unwrap();
        }
        r.set_bool("tire_liftoff", liftoff).unwrap();
        r.init(0.0).unwrap();
        r.instance().sim.linear.is_some()
    };
    assert!(exact(&[], false), "the defaults");
    assert!(!exact(&[("f_coulomb", 50.0)], false), "strut_friction");
    assert!(!exact(&[("k_bump", 1e5)], false), "bump_stop");
    assert!(!exact(&[("damper_asymmetry", 2.0)], false), "asymmetric_damping");
    assert!(!exact(&[], true), "tire_liftoff");
}
