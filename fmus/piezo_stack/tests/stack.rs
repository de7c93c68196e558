//! piezo_stack against Chater's Eq. (4) and Table 1, the charge it must
//! deliver per macro step, and the closed form of a harmonic force into a
//! resistor (an RC node solved exactly in the test, in place of power_electronics).

use fmu_builder::{Model, Runner};
use piezo_stack::PiezoStack;
use std::f64::consts::PI;

// Chater Table 1, written out here so that the test does not use the unit's constants.
const N: f64 = 250.0;
const AREA: f64 = 1e-4;
const T: f64 = 7e-5;
const K33: f64 = 0.772;
const S33E: f64 = 2.18e-11;
const EPS_R: f64 = 2900.0;
const EPS0: f64 = 8.854_187_812_8e-12;

fn d33() -> f64 {
    K33 * (S33E * EPS_R * EPS0).sqrt()
}
fn c_free() -> f64 {
    N * EPS_R * EPS0 * AREA / T
}

fn runner(mount: &str) -> Runner<PiezoStack> {
    let mut r = Runner::<PiezoStack>::new();
    r.set_enum("mount", mount).unwrap();
    r
}

#[test]
fn static_deflection_follows_eq_4() {
    let mut r = runner("series");
    r.init(0.0).unwrap();
    // Force alone: dz = s33E n t / A F (shortening under compression).
    r.set("f_load", 150.0).unwrap();
    let x_f = r.get("x_stack").unwrap();
    let eq4_f = S33E * N * T / AREA * 150.0;
    // Voltage alone: dz = n d33 U.
    r.set("f_load", 0.0).unwrap();
    r.set("v_p", 100.0).unwrap();
    let x_v = r.get("x_stack").unwrap();
    let eq4_v = N * d33() * 100.0;
    println!(
        "Eq. 4, 150 N: |x| = {:.4} um (hand: {:.4} um); 100 V: x = {:.4} um (hand: {:.4} um)",
        -x_f * 1e6,
        eq4_f * 1e6,
        x_v * 1e6,
        eq4_v * 1e6
    );
    assert!((-x_f / eq4_f - 1.0).abs() < 1e-12);
    assert!((x_v / eq4_v - 1.0).abs() < 1e-12);
    // Open circuit (no charge leaves): v = n d33 F / c_free, and the stack
    // stiffens by 1/(1 - k33^2).
    let v_oc = N * d33() * 150.0 / c_free();
    r.set("f_load", 150.0).unwrap();
    r.set("v_p", v_oc).unwrap();
    let x_oc = r.get("x_stack").unwrap();
    assert!((-x_oc / (eq4_f * (1.0 - K33 * K33)) - 1.0).abs() < 1e-9);
    // Chater Fig. 9 reports about 35 um at 150 N.
    let fig9 = 35e-6;
    println!(
        "Chater Fig. 9: 35 um at 150 N; ours {:.3} um short-circuit, {:.3} um open-circuit (v = {:.2} V): Fig. 9 is {:.0} times ours",
        -x_f * 1e6,
        -x_oc * 1e6,
        v_oc,
        fig9 / -x_f
    );
    // The distance is reported, not hidden: Table 1 cannot give 35 um at 150 N.
    assert!(fig9 / -x_f > 10.0);
}

#[test]
fn calculated_parameters_match_table_1_to_3() {
    let mut r = runner("series");
    r.init(0.0).unwrap();
    let d = r.get("d33").unwrap();
    let k = r.get("k_stack").unwrap();
    let c = r.get("c_p").unwrap();
    // k33^2 = d33^2 / (s33E eps33T)
    assert!((d * d / (S33E * EPS_R * EPS0) - K33 * K33).abs() < 1e-12);
    assert!((k - AREA / (S33E * N * T)).abs() < 1e-6 * k);
    assert!((c - c_free()).abs() < 1e-12 * c);
    // Table 2: Young's modulus 4.4e10 Pa vs 1/s33E; Table 3: 6500 nF vs c_p.
    println!(
        "d33 = {:.0} pC/N; 1/s33E = {:.3e} Pa vs Table 2 Young's modulus 4.4e10 Pa ({:+.1} %); c_p free {:.2} uF, clamped {:.2} uF vs Table 3 6500 nF; k_stack {:.3e} N/m; stack height n t = {:.1} mm vs Table 2 18 mm",
        d * 1e12,
        1.0 / S33E,
        100.0 * (1.0 / S33E / 4.4e10 - 1.0),
        c * 1e6,
        c * (1.0 - K33 * K33) * 1e6,
        k,
        N * T * 1e3
    );
    let mut p = runner("parallel");
    p.init(0.0).unwrap();
    assert!((p.get("c_p").unwrap() - c_free() * (1.0 - K33 * K33)).abs() < 1e-12 * c);
}

/// Over macro steps the charge handed to the circuit (i_p held over each
/// step, as the circuit sees it) adds up to n d33 times the force change.
#[test]
fn charge_follows_the_force_held_inputs() {
    let mut r = runner("series");
    r.set("f_load", 20.0).unwrap();
    r.init(0.0).unwrap();
    let nd = N * d33();
    // A pseudo-random force sequence and pseudo-random step lengths.
    let mut seed: u64 = 12345;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut sent = 0.0;
    let f0 = 20.0;
    let mut f = f0;
    for k in 0..400 {
        let h = if k < 300 { 1e-3 * (0.5 + rnd()) } else { 1e-3 };
        if k < 300 {
            f = 500.0 * (rnd() - 0.5);
        }
        r.set("f_load", f).unwrap();
        let i = r.get("i_p").unwrap();
        sent += i * h;
        r.step(h).unwrap();
    }
    let expected = nd * (f - f0);
    println!("held inputs: charge sent {sent:.6e} C, n d33 (F_end - F_0) = {expected:.6e} C");
    assert!((sent - expected).abs() < 1e-9 * nd * 500.0, "sent {sent}, expected {expected}");
}

#[test]
fn charge_follows_the_force_with_input_derivatives() {
    let mut r = runner("series");
    r.init(0.0).unwrap();
    let nd = N * d33();
    let (f0, w, h) = (300.0, 2.0 * PI * 10.0, 1e-3);
    let f = |t: f64| f0 * (w * t).sin();
    let mut sent = 0.0;
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        let t = r.time();
        r.set("f_load", f(t)).unwrap();
        let i = r.get("i_p").unwrap();
        r.set_input_derivative("f_load", f0 * w * (w * t).cos()).unwrap();
        sent += i * h;
        // with the slope known, the current published at t is the secant of
        // the coming step (no lag), to second order in w h
        if t > 0.01 {
            worst = worst.max((i - nd * (f(t + h) - f(t)) / h).abs());
        }
        r.step(h).unwrap();
    }
    let t = r.time();
    r.set("f_load", f(t)).unwrap();
    let residual = nd * f(t) - r.get("q_src").unwrap();
    let i_amp = nd * f0 * w;
    println!("input derivatives: charge sent {sent:.6e} C vs n d33 F(t_end) = {:.6e} C, undelivered {residual:.2e} C; |i_p - n d33 (F(t+h)-F(t))/h| <= {:.2e} of the amplitude", nd * f(t), worst / i_amp);
    assert!((sent + residual - nd * f(t)).abs() < 1e-9 * nd * f0);
    assert!(residual.abs() < 0.01 * nd * f0);
    assert!(worst < 0.01 * i_amp);
}

/// Both mounts are stepped exactly (`Model::linear`, the series current
/// declared held over the step): over steps of 2.5e-4 s with the force and
/// the voltage on lines (input derivatives), the charge, the force integral
/// and the electrical energy against the closed forms of what the test
/// handed in and read out: q_src + h i_p, w_force + h F0 + s h^2/2 and
/// e_elec + i_p (h v0 + s_v h^2/2) (series); -theta defl_dot h and
/// -theta (h v0 + s_v h^2/2) defl_dot (parallel, defl_dot held).
#[test]
fn both_mounts_are_stepped_exactly() {
    let h = 2.5e-4;
    let (w, f0, v0) = (2.0 * PI * 15.0, 400.0, 3.0);
    for mount in ["series", "parallel"] {
        let mut r = runner(mount);
        r.init(0.0).unwrap();
        assert!(r.instance().sim.linear.is_some(), "{mount}: the exact stepper takes the steps");
        let theta = r.get("theta").unwrap();
        let (mut q, mut wf, mut e) = (r.get("q_src").unwrap(), r.get("w_force").unwrap(), r.get("e_elec").unwrap());
        let mut worst: f64 = 0.0;
        for _ in 0..400 {
            let t = r.time();
            let (f, sf) = (f0 * (w * t).sin(), f0 * w * (w * t).cos());
            let (v, sv) = (v0 * (w * t).cos(), -v0 * w * (w * t).sin());
            let d_dot = 1e-3 * (w * t).cos();
            r.set("f_load", f).unwrap();
            r.set("v_p", v).unwrap();
            r.set("defl_dot", d_dot).unwrap();
            r.set_input_derivative("f_load", sf).unwrap();
            r.set_input_derivative("v_p", sv).unwrap();
            let i = if mount == "series" { r.get("i_p").unwrap() } else { -theta * d_dot };
            r.step(h).unwrap();
            q += h * i;
            wf += h * f + 0.5 * sf * h * h;
            e += i * (h * v + 0.5 * sv * h * h);
            let got = [r.get("q_src").unwrap(), r.get("w_force").unwrap(), r.get("e_elec").unwrap()];
            for (g, want, scale) in
                [(got[0], q, q.abs().max(1e-6)), (got[1], wf, wf.abs().max(1.0)), (got[2], e, e.abs().max(1e-6))]
            {
                worst = worst.max((g - want).abs() / scale);
            }
        }
        println!("{mount}: q_src, w_force, e_elec against their closed forms over 400 exact steps: {worst:.1e}");
        assert!(r.instance().sim.linear.is_some(), "{mount}: still the exact stepper");
        assert!(worst < 1e-12, "{mount}: {worst:e}");
    }
}

/// The stack driven by F0 sin(wt) into a resistor R in parallel with its
/// capacitance c_p: a current source I0 = n d33 w F0 into R || C gives
/// P = I0^2 R / (2 (1 + (w R C)^2)), largest at R = 1/(w C): I0^2 / (4 w C).
#[test]
fn harmonic_force_into_a_resistor() {
    let (f0, freq) = (100.0, 10.0);
    let w = 2.0 * PI * freq;
    let c = c_free();
    let r_opt = 1.0 / (w * c);
    let i0 = N * d33() * w * f0;
    let p_max = i0 * i0 / (4.0 * w * c);
    let mut best = (0.0, 0.0);
    for ratio in [0.5, 0.8, 1.0, 1.25, 2.0] {
        let rl = ratio * r_opt;
        let p = run_resistor(f0, w, rl, 1e-4);
        let closed = i0 * i0 * rl / (2.0 * (1.0 + (w * rl * c).powi(2)));
        println!(
            "R = {ratio:.2} R_opt = {rl:.1} Ohm: P = {p:.5e} W, closed form {closed:.5e} W ({:+.2} %)",
            100.0 * (p / closed - 1.0)
        );
        assert!((p / closed - 1.0).abs() < 0.02);
        if p > best.1 {
            best = (ratio, p);
        }
    }
    println!(
        "optimum R = {} x 1/(w c_p) = {r_opt:.1} Ohm, P = {:.5e} W vs I0^2/(4 w c_p) = {p_max:.5e} W ({:+.2} %)",
        best.0,
        best.1,
        100.0 * (best.1 / p_max - 1.0)
    );
    assert_eq!(best.0, 1.0);
    assert!((best.1 / p_max - 1.0).abs() < 0.02);
}

/// Co-simulation of the stack with an RC node solved exactly over each step
/// (the stack's i_p held, as a master hands it on); mean power in R over the
/// last five periods.
fn run_resistor(f0: f64, w: f64, rl: f64, h: f64) -> f64 {
    let mut r = runner("series");
    r.init(0.0).unwrap();
    let c = r.get("c_p").unwrap();
    let tau = rl * c;
    let a = (-h / tau).exp();
    let period = 2.0 * PI / w;
    let t_end = 1.0;
    let t_meas = t_end - 5.0 * period;
    let mut v = 0.0;
    let mut e = 0.0;
    while r.time() < t_end - 0.5 * h {
        let t = r.time();
        r.set("f_load", f0 * (w * t).sin()).unwrap();
        r.set("v_p", v).unwrap();
        let i = r.get("i_p").unwrap();
        let vi = i * rl;
        let d0 = v - vi;
        if t >= t_meas - 0.5 * h {
            // exact integral of v^2 / R over the step
            e += (vi * vi * h + 2.0 * vi * d0 * tau * (1.0 - a) + d0 * d0 * tau / 2.0 * (1.0 - a * a)) / rl;
        }
        v = vi + d0 * a;
        r.step(h).unwrap();
    }
    e / (5.0 * period)
}

#[test]
fn parallel_mount_warns_and_closes_its_ledger() {
    let mut r = runner("parallel");
    r.init(0.0).unwrap();
    let inst = r.instance();
    let warnings = inst.sim.model.warnings(&inst.sim.values);
    println!("{}", warnings.join("\n"));
    assert_eq!(warnings.len(), 1);
    assert!(warnings[0].contains("2.621e8 N/m") && warnings[0].contains("locks"), "{}", warnings[0]);
    let k = r.get("k_stack").unwrap();
    let theta = r.get("theta").unwrap();
    // Sinusoidal deflection with its derivatives given, a voltage ramp.
    let (a, w, h) = (1e-6, 2.0 * PI * 10.0, 1e-4);
    let (mut worst, mut peak): (f64, f64) = (0.0, 0.0);
    for _ in 0..2000 {
        let t = r.time();
        r.set("defl", a * (w * t).sin()).unwrap();
        r.set("defl_dot", a * w * (w * t).cos()).unwrap();
        r.set("v_p", 5.0 * (w * t).sin()).unwrap();
        r.set_input_derivative("defl", a * w * (w * t).cos()).unwrap();
        r.set_input_derivative("defl_dot", -a * w * w * (w * t).sin()).unwrap();
        r.set_input_derivative("v_p", 5.0 * w * (w * t).cos()).unwrap();
        let f = r.get("f_strut").unwrap();
        assert!((f - (-k * a * (w * t).sin() + theta * 5.0 * (w * t).sin())).abs() < 1e-9 * k * a);
        let i = r.get("i_p").unwrap();
        assert!((i + theta * a * w * (w * t).cos()).abs() < 1e-12 + 1e-9 * theta * a * w);
        r.step(h).unwrap();
        let gap = r.get("e_in").unwrap() - r.get("e_strain").unwrap() - r.get("e_elec").unwrap();
        worst = worst.max(gap.abs());
        peak = peak.max(r.get("e_strain").unwrap());
    }
    println!("parallel ledger: peak e_strain {peak:.4e} J (k a^2/2 = {:.4e} J), worst |e_in - e_strain - e_elec| = {worst:.2e} J", 0.5 * k * a * a);
    assert!((peak / (0.5 * k * a * a) - 1.0).abs() < 1e-3);
    assert!(worst < 1e-4 * peak, "the ledger closes to the sampling of defl");
}

#[test]
fn bad_parameters_are_refused() {
    let mut r = runner("series");
    let e = r.set("area", -1e-4).unwrap_err().to_string();
    assert!(e.contains("area"), "{e}");
    let e = r.set("t_wafer", 0.0).unwrap_err().to_string();
    assert!(e.contains("t_wafer"), "{e}");
    let e = r.set_int("n_wafers", 0).unwrap_err().to_string();
    assert!(e.contains("n_wafers"), "{e}");
    // k33 < 1 (k33^2 is the fraction of energy converted): 1 itself is refused.
    let e = r.set("k33", 1.0).unwrap_err().to_string();
    assert!(e.contains("k33") && e.contains("must be below 1"), "{e}");
    r.set("k33", 0.999).unwrap();
    r.init(0.0).unwrap();
}
