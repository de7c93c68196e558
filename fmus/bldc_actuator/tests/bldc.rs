//! bldc_actuator against closed forms.
use bldc_actuator::{commutation, sector_commutation, shapes, trapezoid, Bldc};
use fmu_builder::Runner;
use std::f64::consts::PI;

const P: f64 = 3.0;
const LAMBDA: f64 = 0.00733;
const RE: f64 = 0.045;
const RS: f64 = 0.0675;
const LS: f64 = 1e-4;

fn runner() -> Runner<Bldc> {
    let mut r = Runner::<Bldc>::new();
    r.init(0.0).unwrap();
    r
}

/// travel at which the electrical angle is theta_e
fn travel_at(theta_e: f64) -> f64 {
    theta_e / P * RE
}

#[test]
fn back_emf_is_trapezoidal_with_amplitude_lambda_p_omega() {
    let mut r = runner();
    let v = 0.05; // m/s
    let omega = v / RE;
    let amp = LAMBDA * P * omega;
    let h = 1e-3;
    let mut worst: f64 = 0.0;
    let (mut n_flat, mut n) = (0, 0);
    let mut peak: f64 = 0.0;
    let steps = (3.0 * 2.0 * PI * RE / (P * v) / h).round() as usize; // three electrical periods
    for k in 0..steps {
        let t = k as f64 * h;
        r.set("travel", v * t).unwrap();
        r.set("travel_dot", v).unwrap();
        let e = r.get("emf_a").unwrap();
        let expect = amp * trapezoid(P * v * t / RE);
        worst = worst.max((e - expect).abs());
        peak = peak.max(e.abs());
        if (e.abs() - amp).abs() < 1e-12 * amp.max(1.0) + 1e-12 {
            n_flat += 1;
        }
        n += 1;
        // b lags a by 120 degrees
        let eb = r.get("emf_b").unwrap();
        assert!((eb - amp * trapezoid(P * v * t / RE - 2.0 * PI / 3.0)).abs() < 1e-12);
        r.step(h).unwrap();
        assert!(r.get("i_a").unwrap().abs() < 1e-9, "open phases carry no current");
    }
    let flat = n_flat as f64 / n as f64;
    println!("back-EMF amplitude {peak:.6} V (lambda p omega = {amp:.6} V), fraction of time on the flats {flat:.3} (2/3 for 120-degree flats), worst deviation {worst:.2e} V");
    assert!((peak - amp).abs() < 1e-9);
    assert!((flat - 2.0 / 3.0).abs() < 0.01);
    // the shape itself
    assert!(
        (trapezoid(PI / 2.0) - 1.0).abs() < 1e-15
            && trapezoid(PI).abs() < 1e-12
            && (trapezoid(1.5 * PI) + 1.0).abs() < 1e-15
    );
}

#[test]
fn locked_rotor_constant_current_gives_the_torque_constant() {
    let kt = 2.0 * P * LAMBDA;
    for &theta_e in &[PI / 2.0 - 0.3, PI / 2.0, 2.0, 4.0, 5.5] {
        let mut r = runner();
        r.set("travel", travel_at(theta_e)).unwrap();
        r.set_bool("motoring", true).unwrap();
        let f = 40.0;
        r.set("f_cmd", f).unwrap();
        for _ in 0..50 {
            r.step(1e-3).unwrap();
        }
        let (ia, ib, ic) = (r.get("i_a").unwrap(), r.get("i_b").unwrap(), r.get("i_c").unwrap());
        let i = ia.abs().max(ib.abs()).max(ic.abs());
        let te = r.get("t_e").unwrap();
        println!("theta_e {theta_e:.3}: i = ({ia:.4}, {ib:.4}, {ic:.4}) A, t_e = {te:.6} N.m, t_e/I = {:.6} (2 p lambda = {kt:.6}), f_act = {:.4} N", te / i, r.get("f_act").unwrap());
        assert!((te / i / kt - 1.0).abs() < 1e-6);
        assert!((r.get("f_act").unwrap() / f - 1.0).abs() < 1e-6);
        assert!((r.get("k_f").unwrap() - kt / RE).abs() < 1e-12);
    }
}

/// Quasi-static braking force (inductance neglected) with the phases shorted through a star of r.
fn braking_closed_form(theta_e: f64, v: f64, r: f64) -> f64 {
    // The ramping phase's shape rho; F = -(p lambda / r_e)^2 (2 + 2 rho^2 / 3) v / (r_s + r).
    let phi = bldc_actuator::shapes(theta_e);
    let rho = phi.iter().copied().min_by(|a, b| a.abs().partial_cmp(&b.abs()).unwrap()).unwrap();
    let a = P * LAMBDA / RE;
    -a * a * (2.0 + 2.0 * rho * rho / 3.0) * v / (RS + r)
}

#[test]
fn braking_force_matches_the_closed_form() {
    for &res in &[0.0f64, 0.05, 0.2, 0.6] {
        for &v in &[0.005f64, -0.01] {
            let mut r = runner();
            r.set("r_set", res).unwrap();
            let h = 1e-3;
            let (mut worst, mut sum_f, mut sum_c, mut n): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
            // one full electrical period after 20 ms of settling
            let t_period = 2.0 * PI * RE / (P * v.abs());
            let steps = (t_period / h).round() as usize;
            for k in 0..(20 + steps) {
                let t = k as f64 * h;
                r.set("travel", v * t).unwrap();
                r.set("travel_dot", v).unwrap();
                r.set_input_derivative("travel", v).unwrap();
                r.step(h).unwrap();
                if k >= 20 {
                    r.set("travel", v * (t + h)).unwrap();
                    let f = r.get("f_act").unwrap();
                    let c = braking_closed_form(P * v * (t + h) / RE, v, res);
                    worst = worst.max((f - c).abs() / c.abs().max(1e-12));
                    sum_f += f;
                    sum_c += c;
                    n += 1.0;
                }
            }
            let mean_closed = -r.get("c_short").unwrap() * RS / (RS + res) * v;
            println!("r_set {res} Ohm, v {v} m/s: mean force {:.6} N, closed form (20/9)(p lambda/r_e)^2 v/(r_s+R) {:.6} N, worst instantaneous deviation {:.2e}", sum_f / n, mean_closed, worst);
            assert!(worst < 5e-3, "instantaneous braking force off by {worst}");
            assert!(((sum_f / n) / mean_closed - 1.0).abs() < 5e-3);
            let _ = sum_c;
            assert!(r.get("p_regen").unwrap() >= 0.0);
            assert_eq!(r.get("p_elec").unwrap(), 0.0);
        }
    }
}

fn run_balance(motoring_pattern: impl Fn(f64) -> (bool, f64, f64)) -> (f64, f64) {
    let mut r = runner();
    let h = 1e-3;
    let mut scale: f64 = 0.0;
    for k in 0..3000 {
        let t = k as f64 * h;
        let w = 2.0 * PI * 1.7;
        let (x, xd) = (0.02 * (w * t).sin(), 0.02 * w * (w * t).cos());
        let (m, f, rs) = motoring_pattern(t);
        r.set("travel", x).unwrap();
        r.set("travel_dot", xd).unwrap();
        r.set_input_derivative("travel", xd).unwrap();
        r.set_input_derivative("travel_dot", -0.02 * w * w * (w * t).sin()).unwrap();
        r.set_bool("motoring", m).unwrap();
        r.set("f_cmd", f).unwrap();
        r.set("r_set", rs).unwrap();
        r.step(h).unwrap();
        scale = scale.max(
            r.get("e_copper").unwrap()
                + r.get("e_regen").unwrap()
                + r.get("e_mech").unwrap().abs()
                + r.get("e_consumed").unwrap().abs(),
        );
    }
    let bal = r.get("e_balance").unwrap();
    println!(
        "e_mech {:.6} J, e_consumed {:.6} J, e_copper {:.6} J, e_regen {:.6} J, e_magnetic {:.3e} J, balance {bal:.3e} J ({:.2e} of the throughput)",
        r.get("e_mech").unwrap(), r.get("e_consumed").unwrap(), r.get("e_copper").unwrap(), r.get("e_regen").unwrap(), r.get("e_magnetic").unwrap(), bal.abs() / scale
    );
    (bal, scale)
}

#[test]
fn power_balance_closes_motoring_braking_and_switching() {
    // braking only
    let (b, s) = run_balance(|_| (false, 0.0, 0.1));
    assert!(b.abs() < 1e-4 * s);
    // motoring with a force command
    let (b, s) = run_balance(|t| (true, 50.0 * (2.0 * PI * 2.3 * t).sin(), 0.0));
    assert!(b.abs() < 1e-4 * s);
    // switching between motoring and braking every 50 ms (the regenerative mode's pattern)
    let (b, s) = run_balance(|t| if (t / 0.05) as i64 % 2 == 0 { (true, 30.0, 0.0) } else { (false, 0.0, 0.02) });
    assert!(b.abs() < 1e-4 * s);
}

#[test]
fn force_tracks_a_step_within_the_current_loop_bandwidth() {
    let mut r = runner();
    let theta_e = PI / 2.0; // middle of a flat: a and c conduct... no commutation during the step
    r.set("travel", travel_at(theta_e)).unwrap();
    r.set_bool("motoring", true).unwrap();
    r.step(1e-3).unwrap();
    let f = 20.0;
    r.set("f_cmd", f).unwrap();
    let rate = 2.0 * PI * 500.0 + RS / LS;
    let h = 1e-4;
    let mut worst: f64 = 0.0;
    for k in 1..=30 {
        r.step(h).unwrap();
        let t = k as f64 * h;
        let expect = f * (1.0 - (-rate * t).exp());
        let got = r.get("f_act").unwrap();
        worst = worst.max((got - expect).abs() / f);
    }
    println!("step 0 -> {f} N: first-order response at rate 2 pi f_bw + r_s/l_s = {rate:.1} 1/s, worst deviation {worst:.2e} of the step");
    assert!(worst < 1e-3);
    assert!((r.get("f_act").unwrap() / f - 1.0).abs() < 1e-3);
}

#[test]
fn cogging_torque_when_switched_on() {
    let mut r = Runner::<Bldc>::new();
    r.set("t_cog", 0.01).unwrap();
    r.init(0.0).unwrap();
    let theta = 0.3;
    r.set("travel", theta * RE).unwrap();
    let f = r.get("f_act").unwrap();
    let expect = -0.01 * (18.0 * theta).sin() / RE;
    assert!((f - expect).abs() < 1e-12, "{f} vs {expect}");
}

#[test]
fn bad_parameters_are_refused() {
    let mut r = Runner::<Bldc>::new();
    assert!(r.set("r_s", 0.0).is_err());
    // a negative play is refused; a positive one is accepted (the effect)
    let mut r = Runner::<Bldc>::new();
    assert!(r.set("backlash", -1e-3).is_err());
    let mut r = Runner::<Bldc>::new();
    r.set("backlash", 1e-3).unwrap();
    assert!(r.init(0.0).is_ok());
}

// ---------------------------------------------------------------- lever play

/// Sets a harmonic travel A sin(w t) at time t: held over the step (as the
/// seat scenarios do), or with its slopes (an interpolating master).
fn set_harmonic(r: &mut Runner<Bldc>, a: f64, w: f64, t: f64, held: bool) -> (f64, f64) {
    let (x, xd) = (a * (w * t).sin(), a * w * (w * t).cos());
    r.set("travel", x).unwrap();
    r.set("travel_dot", xd).unwrap();
    if !held {
        r.set_input_derivative("travel", xd).unwrap();
        r.set_input_derivative("travel_dot", -a * w * w * (w * t).sin()).unwrap();
    }
    (x, xd)
}

/// One communication point of a braking run, read after the inputs at t are set.
#[derive(Clone, Copy)]
struct Sample {
    t: f64,
    x: f64,
    xd: f64,
    f: f64,
    t_e: f64,
    gap: f64,
    engaged: bool,
}

/// Braking through r_set with a harmonic travel and the play b.
fn braking_run(a: f64, w: f64, b: f64, h: f64, periods: f64, held: bool) -> (Runner<Bldc>, Vec<Sample>) {
    let mut r = Runner::<Bldc>::new();
    r.set("backlash", b).unwrap();
    r.init(0.0).unwrap();
    r.set("r_set", 0.1).unwrap();
    let n = (periods * 2.0 * PI / w / h).round() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..=n {
        let t = k as f64 * h;
        let (x, xd) = set_harmonic(&mut r, a, w, t, held);
        out.push(Sample {
            t,
            x,
            xd,
            f: r.get("f_act").unwrap(),
            t_e: r.get("t_e").unwrap(),
            gap: r.get("gap").unwrap(),
            engaged: r.get_bool("engaged").unwrap(),
        });
        if k < n {
            r.step(h).unwrap();
        }
    }
    (r, out)
}

/// The pattern of `run_balance`, 1.5 s, motoring and braking switched every
/// 50 ms or braking only, inputs held or interpolated: the traces of f_act,
/// i_a, i_b, e_mech, e_regen, e_consumed, e_balance after each step. `exact`:
/// the unit's closed-form electrical step, else Dormand-Prince at `rel_tol`
/// (abs_tol 1e-4 of it).
fn zero_backlash_run(set_zero: bool, held: bool, switching: bool, exact: bool, rel_tol: f64) -> Vec<f64> {
    switched_run(set_zero, held, switching, exact, rel_tol, 30.0)
}

/// `zero_backlash_run` with the motoring command `f_motor` [N].
fn switched_run(set_zero: bool, held: bool, switching: bool, exact: bool, rel_tol: f64, f_motor: f64) -> Vec<f64> {
    let mut r = Runner::<Bldc>::new();
    r.set_exact_steps(exact);
    if set_zero {
        r.set("backlash", 0.0).unwrap();
    }
    if rel_tol != 1e-8 {
        r.set("rel_tol", rel_tol).unwrap();
        r.set("abs_tol", 1e-4 * rel_tol).unwrap();
    }
    r.init(0.0).unwrap();
    let h = 1e-3;
    let w = 2.0 * PI * 1.7;
    let mut trace = Vec::new();
    for k in 0..1500 {
        let t = k as f64 * h;
        set_harmonic(&mut r, 0.02, w, t, held);
        let (m, f, rs) = if !switching {
            (false, 0.0, 0.1)
        } else if (t / 0.05) as i64 % 2 == 0 {
            (true, f_motor, 0.0)
        } else {
            (false, 0.0, 0.02)
        };
        r.set_bool("motoring", m).unwrap();
        r.set("f_cmd", f).unwrap();
        r.set("r_set", rs).unwrap();
        r.step(h).unwrap();
        for name in ["f_act", "i_a", "i_b", "e_mech", "e_regen", "e_consumed", "e_balance"] {
            trace.push(r.get(name).unwrap());
        }
    }
    trace
}

/// The same traces, bit for bit, as the unit before the play existed, and the
/// same as backlash = 0 set explicitly. The reference numbers are that unit's
/// (commit 153dc1f) on the run of `run_balance`'s pattern, 1.5 s; a different
/// libm may move them in the last digits, hence 1e-12 and not equality. That
/// unit stepped with Dormand-Prince, which the unit still does where its
/// closed-form electrical step declines: these runs step with it throughout.
#[test]
fn zero_backlash_is_identical_to_the_unit_without_play() {
    let run = |set_zero: bool, held: bool, switching: bool| zero_backlash_run(set_zero, held, switching, false, 1e-8);
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    // held inputs, braking: f_act, e_mech, e_regen at 1.5 s
    let a = run(false, true, false);
    let z = run(true, true, false);
    assert!(a.iter().zip(&z).all(|(p, q)| p.to_bits() == q.to_bits()), "backlash = 0 set explicitly changes the run");
    let last = &a[a.len() - 7..];
    let (f, e_mech, e_regen) = (last[0], last[3], last[4]);
    println!("held, braking: f_act {f:.17e} N, e_mech {e_mech:.17e} J, e_regen {e_regen:.17e} J");
    assert!(
        rel(f, 0.6931214866203271) < 1e-12
            && rel(e_mech, 0.10945847500397865) < 1e-12
            && rel(e_regen, 0.0653231741293006) < 1e-12
    );
    // interpolated inputs, motoring and braking switched every 50 ms. Since
    // the commutation is latched per sector (events where the angle leaves
    // it, README "Commutation sectors"), these are that unit's numbers: the
    // unit before integrated across the switches, with e_mech 0.04755806177710272
    // and e_consumed 95.8564304887189. Run at rel_tol 1e-11 (which the unit
    // before could not: its step size fell below the minimum at a switch),
    // e_mech is 0.04755806142593515 and e_consumed 95.85643048229569: this
    // run is 7.0e-8 J and 6.3e-8 J from it, within rel_tol 1e-8 of the
    // energies' nominal 100 J (1e-6 J).
    let a = run(false, false, true);
    let last = &a[a.len() - 7..];
    let (f, e_mech, e_regen, e_consumed) = (last[0], last[3], last[4], last[5]);
    println!("interpolated, switching: f_act {f:.17e} N, e_mech {e_mech:.17e} J, e_regen {e_regen:.17e} J, e_consumed {e_consumed:.17e} J");
    assert!(rel(f, 1.3343038796638431) < 1e-12 && rel(e_mech, 0.04755813127282523) < 1e-12);
    assert!(rel(e_regen, 0.3458050925795306) < 1e-12 && rel(e_consumed, 95.8564304191581) < 1e-12);
}

/// The closed-form electrical step (README, "The electrical step") against
/// Dormand-Prince at rel_tol 1e-12 on the runs above: braking (held inputs)
/// and motoring and braking switched every 50 ms (interpolated, the sector
/// events located by the step itself). Every point of the traces, relative to
/// each signal's largest magnitude; and it is closer to that tight run than
/// Dormand-Prince at the unit's rel_tol 1e-8 is.
///
/// At 150 N the drive reaches its bus voltage after each switch to motoring
/// (154 A from about 0: l_s w_c 154 A = 48 V against v_bus/2 = 24 V): there
/// the step declines and Dormand-Prince takes that part, then the closed
/// form again; the run is as close to the tight one as Dormand-Prince's own
/// (measured 4.1e-7 of the force's range, as Dormand-Prince alone; the
/// ledger 2.3e-7 J of 2,384 J).
#[test]
fn the_electrical_step_matches_a_tight_integration() {
    for (held, switching, f_motor) in
        [(true, false, 30.0), (false, true, 30.0), (true, true, 30.0), (false, true, 150.0)]
    {
        let exact = switched_run(false, held, switching, true, 1e-8, f_motor);
        let tight = switched_run(false, held, switching, false, 1e-12, f_motor);
        let loose = switched_run(false, held, switching, false, 1e-8, f_motor);
        let names = ["f_act", "i_a", "i_b", "e_mech", "e_regen", "e_consumed", "e_balance"];
        for (j, name) in names.iter().enumerate().take(6) {
            let col = |tr: &[f64]| tr.iter().skip(j).step_by(7).copied().collect::<Vec<f64>>();
            let (e, t, l) = (col(&exact), col(&tight), col(&loose));
            let scale = t.iter().map(|v| v.abs()).fold(0.0, f64::max);
            if scale == 0.0 {
                // braking only: nothing from the supply
                assert!(e.iter().all(|&v| v == 0.0), "{name} not 0");
                continue;
            }
            let dev = |a: &[f64]| a.iter().zip(&t).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max) / scale;
            let (de, dl) = (dev(&e), dev(&l));
            println!(
                "{} {} {f_motor} N: {name}: closed form {de:.1e}, Dormand-Prince rel_tol 1e-8 {dl:.1e} of {scale:.4e}",
                if held { "held" } else { "interpolated" },
                if switching { "switched" } else { "braking" }
            );
            if f_motor < 100.0 {
                assert!(de < 1e-8, "{name}: {de:e} of its range from the tight run");
                assert!(de <= dl.max(1e-12), "{name}: {de:e} farther than the loose run's {dl:e}");
            } else {
                // the declined parts are Dormand-Prince's at rel_tol 1e-8
                assert!(de < 1e-6 && de <= 2.0 * dl + 1e-12, "{name}: {de:e}, the loose run {dl:e}");
            }
        }
        let ledger = exact.iter().skip(6).step_by(7).map(|v| v.abs()).fold(0.0, f64::max);
        println!("  ledger: largest |e_balance| {ledger:.1e} J");
        let throughput = exact.iter().skip(5).step_by(7).map(|v| v.abs()).fold(0.0, f64::max) + 1.0;
        assert!(ledger < if f_motor < 100.0 { 1e-12 } else { 1e-9 } * throughput);
    }
}

/// Braking, A = 20 mm > b/2 with b = 2 mm, 1.7 Hz: no force while the lever
/// crosses the play after each reversal; the lever travels b from the peak
/// before it engages again, which for a sine takes arccos(1 - b/A)/w; the
/// fraction of the cycle without force is arccos(1 - b/A)/pi.
#[test]
fn braking_play_dead_band_and_dead_time_match_the_sine() {
    let (a, b, w, h): (f64, f64, f64, f64) = (0.02, 0.002, 2.0 * PI * 1.7, 1e-4);
    let tau = (1.0 - b / a).acos() / w;
    for held in [true, false] {
        let (_, s) = braking_run(a, w, b, h, 3.0, held);
        let f_max = s.iter().map(|p| p.f.abs()).fold(0.0, f64::max);
        let t_e_max = s.iter().map(|p| p.t_e.abs()).fold(0.0, f64::max);
        let mut worst_gap: f64 = 0.0;
        // the torque the currents still give when the lever leaves the wall
        let mut t_e_release: f64 = 0.0;
        for (i, p) in s.iter().enumerate() {
            if i > 0 && s[i - 1].engaged && !p.engaged {
                t_e_release = t_e_release.max(p.t_e.abs());
            }
            worst_gap = worst_gap.max(p.gap.abs() - 0.5 * b);
            if !p.engaged {
                assert_eq!(p.f, 0.0, "force in the play at t = {}", p.t);
            } else if p.f.abs() > 1e-3 * f_max {
                // a compressive contact: the rotor resists the lever
                assert!(p.f * p.xd < 0.0, "contact pulls at t = {}", p.t);
            }
        }
        assert!(worst_gap <= 1e-6 * b, "gap beyond the play by {worst_gap}");
        // each reversal: peak at w t = pi/2 + k pi; engagement in the first step
        // whose end is engaged
        let (mut worst_band, mut worst_time): (f64, f64) = (0.0, 0.0);
        let mut n_rev = 0;
        let mut t_e_left: f64 = 0.0;
        for k in 0.. {
            let t_peak = (0.5 + k as f64) * PI / w;
            let Some(i0) = s.iter().position(|p| p.t > t_peak) else { break };
            let Some(di) = s[i0..].iter().position(|p| p.engaged) else { break };
            let i = i0 + di;
            if i == i0 {
                continue; // would mean the play was never crossed
            }
            assert!(!s[i - 1].engaged);
            t_e_left = t_e_left.max(s[i - 1].t_e.abs());
            // the engagement inside step i-1 -> i: where the lever, moving at
            // travel_dot from its position there, closes the gap to the wall
            let x_peak = a * (w * t_peak).sin();
            let wall = -x_peak.signum() * 0.5 * b;
            let p = s[i - 1];
            let t_eng = p.t + (wall - p.gap) / p.xd;
            assert!(t_eng > p.t && t_eng <= s[i].t + 1e-12, "engagement outside its step");
            let band = (x_peak - a * (w * t_eng).sin()).abs();
            let dead = t_eng - t_peak;
            worst_band = worst_band.max((band / b - 1.0).abs());
            worst_time = worst_time.max((dead / tau - 1.0).abs());
            n_rev += 1;
            println!("  {} reversal at {t_peak:.4} s: dead band {:.4} mm (b = {:.1} mm), dead time {:.3} ms (arccos(1 - b/A)/w = {:.3} ms)", if held { "held" } else { "interpolated" }, band * 1e3, b * 1e3, dead * 1e3, tau * 1e3);
        }
        // time without force (at the communication points) over whole periods after the first engagement
        let i_first = s.iter().position(|p| p.engaged).unwrap();
        let t_period = 2.0 * PI / w;
        let n_per = ((s.last().unwrap().t - s[i_first].t) / t_period).floor() as usize;
        let n_steps = (n_per as f64 * t_period / h).round() as usize;
        let free = s[i_first..i_first + n_steps].iter().filter(|p| !p.engaged).count() as f64 / n_steps as f64;
        let free_closed = (1.0 - b / a).acos() / PI;
        println!(
            "{}: {n_rev} reversals, dead band worst {:.2e} of b, dead time worst {:.2e}, fraction without force {free:.5} (arccos(1 - b/A)/pi = {free_closed:.5}), |t_e| at release {t_e_release:.2e} and left at engagement {t_e_left:.1e} N.m of {t_e_max:.3e}, gap beyond the play {worst_gap:.1e} m",
            if held { "held inputs" } else { "interpolated inputs" },
            worst_band,
            worst_time
        );
        assert!(n_rev >= 5);
        assert!(worst_band < 1e-3, "dead band off b by {worst_band}");
        assert!(worst_time < 1e-3, "dead time off by {worst_time}");
        assert!((free / free_closed - 1.0).abs() < 0.005);
        // the currents have decayed in the play: the free rotor carries no torque when it is hit
        assert!(t_e_left < 1e-9 * t_e_max);
        // released at the reversals only, where the braking torque (~ travel_dot) is small
        assert!(t_e_release < 0.05 * t_e_max);
    }
}

/// A = 0.8 mm < b/2 = 1 mm, centred at the start: the lever never reaches a
/// wall, the rotor stays at rest, no force, no current, nothing regenerated.
#[test]
fn braking_inside_the_play_gives_no_force_and_no_energy() {
    let (a, b, w) = (0.0008, 0.002, 2.0 * PI * 1.7);
    for held in [true, false] {
        let (mut r, s) = braking_run(a, w, b, 1e-3, 3.0, held);
        let worst_gap = s.iter().map(|p| (p.gap - p.x).abs()).fold(0.0, f64::max);
        assert!(s.iter().all(|p| !p.engaged && p.f == 0.0));
        let (e_regen, e_mech, i_a) = (r.get("e_regen").unwrap(), r.get("e_mech").unwrap(), r.get("i_a").unwrap());
        println!(
            "{}: e_regen {e_regen} J, e_mech {e_mech} J, i_a {i_a} A, |gap - travel| {worst_gap:.1e} m",
            if held { "held" } else { "interpolated" }
        );
        assert_eq!(e_regen, 0.0);
        assert_eq!(e_mech, 0.0);
        assert_eq!(i_a, 0.0);
        // the rotor stays at its initial position 0: gap = travel
        assert!(worst_gap < 1e-12);
        assert_eq!(r.get("theta").unwrap(), 0.0);
    }
}

/// The play changes the force, not the bookkeeping: the ledger closes with
/// backlash on, braking, motoring and switched, held and interpolated inputs.
#[test]
fn ledger_closes_with_backlash() {
    type Pattern = fn(f64) -> (bool, f64, f64);
    let patterns: [(&str, Pattern); 3] = [
        ("braking", |_| (false, 0.0, 0.1)),
        ("motoring", |t| (true, 50.0 * (2.0 * PI * 2.3 * t).sin(), 0.0)),
        ("switched", |t| if (t / 0.05) as i64 % 2 == 0 { (true, 30.0, 0.0) } else { (false, 0.0, 0.02) }),
    ];
    for held in [true, false] {
        for (name, pattern) in patterns {
            let mut r = Runner::<Bldc>::new();
            r.set("backlash", 0.002).unwrap();
            r.init(0.0).unwrap();
            let h = 1e-3;
            let w = 2.0 * PI * 1.7;
            let mut scale: f64 = 0.0;
            let mut n_free = 0;
            for k in 0..3000 {
                let t = k as f64 * h;
                set_harmonic(&mut r, 0.02, w, t, held);
                let (m, f, rs) = pattern(t);
                r.set_bool("motoring", m).unwrap();
                r.set("f_cmd", f).unwrap();
                r.set("r_set", rs).unwrap();
                if !r.get_bool("engaged").unwrap() {
                    n_free += 1;
                }
                r.step(h).unwrap();
                scale = scale.max(
                    r.get("e_copper").unwrap()
                        + r.get("e_regen").unwrap()
                        + r.get("e_mech").unwrap().abs()
                        + r.get("e_consumed").unwrap().abs(),
                );
            }
            let bal = r.get("e_balance").unwrap();
            println!("{} {name}: balance {bal:.2e} J, {:.2e} of the throughput {scale:.4} J; {n_free} of 3000 points in the play", if held { "held" } else { "interpolated" }, bal.abs() / scale);
            assert!(bal.abs() < 1e-8 * scale);
            if name == "braking" {
                assert!(n_free > 300, "the play was crossed");
            }
        }
    }
}

/// Motoring: the torque presses the massless rotor against one wall, so the
/// force follows f_cmd as without play; the rotor angle is offset by -+b/2.
#[test]
fn motoring_with_backlash_follows_the_command() {
    let b = 0.002;
    // locked lever, both signs of the command
    for &f in &[40.0, -40.0] {
        let mut r = Runner::<Bldc>::new();
        r.set("backlash", b).unwrap();
        r.init(0.0).unwrap();
        let x = travel_at(2.0);
        r.set("travel", x).unwrap();
        r.set_bool("motoring", true).unwrap();
        r.set("f_cmd", f).unwrap();
        for _ in 0..50 {
            r.step(1e-3).unwrap();
        }
        let (fa, gap, theta) = (r.get("f_act").unwrap(), r.get("gap").unwrap(), r.get("theta").unwrap());
        println!(
            "locked, f_cmd {f} N: f_act {fa:.6} N, gap {:.3} mm, theta {theta:.6} rad ((travel - gap)/r_e = {:.6})",
            gap * 1e3,
            (x - gap) / RE
        );
        assert!((fa / f - 1.0).abs() < 1e-6);
        assert!((gap + f.signum() * 0.5 * b).abs() < 1e-15);
        assert!((theta - (x + f.signum() * 0.5 * b) / RE).abs() < 1e-12);
        assert!(r.get_bool("engaged").unwrap());
    }
    // moving lever, the command reversed at 0.5 s: mean force against the same run without play
    let run = |b: f64| {
        let mut r = Runner::<Bldc>::new();
        r.set("backlash", b).unwrap();
        r.init(0.0).unwrap();
        r.set_bool("motoring", true).unwrap();
        let (h, w) = (1e-3, 2.0 * PI * 1.7);
        let (mut sum, mut n) = ([0.0; 2], [0.0; 2]);
        for k in 0..1000 {
            let t = k as f64 * h;
            set_harmonic(&mut r, 0.02, w, t, true);
            let half = usize::from(t >= 0.5);
            let f = if half == 0 { 30.0 } else { -30.0 };
            r.set("f_cmd", f).unwrap();
            r.step(h).unwrap();
            if (t - 0.5 * half as f64) > 0.05 {
                sum[half] += r.get("f_act").unwrap();
                n[half] += 1.0;
                assert!(r.get_bool("engaged").unwrap());
                assert!((r.get("gap").unwrap() + f.signum() * 0.5 * b).abs() < 1e-15);
            }
        }
        [sum[0] / n[0], sum[1] / n[1]]
    };
    let with = run(b);
    let without = run(0.0);
    println!(
        "moving, f_cmd +-30 N: mean force {:.4} / {:.4} N with the play, {:.4} / {:.4} N without",
        with[0], with[1], without[0], without[1]
    );
    for k in 0..2 {
        assert!((with[k] / without[k] - 1.0).abs() < 0.01);
        assert!((with[k].abs() / 30.0 - 1.0).abs() < 0.03);
    }
}

/// The play tends to no play: b = 1 nm gives the results of b = 0 to the
/// integrator's tolerance (the path through the play logic, with its events).
#[test]
fn a_vanishing_play_tends_to_no_play() {
    let (a, w) = (0.02, 2.0 * PI * 1.7);
    let (mut r0, s0) = braking_run(a, w, 0.0, 1e-3, 2.0, true);
    let (mut r1, s1) = braking_run(a, w, 1e-9, 1e-3, 2.0, true);
    let f_max = s0.iter().map(|p| p.f.abs()).fold(0.0, f64::max);
    // At the communication point just after a reversal the lever has left
    // the wall (no force) while without play the lagging current still
    // brakes: compare where the play is closed, and count the others.
    let worst =
        s0.iter().zip(&s1).filter(|(_, q)| q.engaged).map(|(p, q)| (p.f - q.f).abs()).fold(0.0, f64::max) / f_max;
    let n_free = s1.iter().filter(|q| !q.engaged).count();
    let (e0, e1) = (r0.get("e_regen").unwrap(), r1.get("e_regen").unwrap());
    let (m0, m1) = (r0.get("e_mech").unwrap(), r1.get("e_mech").unwrap());
    println!("b = 1 nm vs 0: force worst {worst:.2e} of the peak where engaged ({n_free} points in the play, 4 reversals), e_regen {e1:.10} vs {e0:.10} J, e_mech {m1:.10} vs {m0:.10} J");
    assert!(worst < 1e-4);
    assert!(n_free <= 5);
    assert!((e1 / e0 - 1.0).abs() < 1e-6 && (m1 / m0 - 1.0).abs() < 1e-6);
}

/// The sector table is the block commutation of each sector's middle angle,
/// 60 (k + 1) degrees electrical, over several periods both ways.
#[test]
fn sector_table_is_the_commutation_of_the_middle() {
    for k in -18..18 {
        let middle = (k + 1) as f64 * PI / 3.0;
        assert_eq!(sector_commutation(k), commutation(&shapes(middle)), "sector {k}");
    }
}

/// `trapezoid` reduces small angles without fmod: bit for bit the remainder
/// std's `rem_euclid` gives, over 40 periods both ways and at the edges.
#[test]
fn trapezoid_reduces_as_rem_euclid() {
    let direct = |theta: f64| {
        let t = theta.rem_euclid(2.0 * PI);
        let s = PI / 6.0;
        if t < s {
            t / s
        } else if t < 5.0 * s {
            1.0
        } else if t < 7.0 * s {
            1.0 - (t - 5.0 * s) / s
        } else if t < 11.0 * s {
            -1.0
        } else {
            -1.0 + (t - 11.0 * s) / s
        }
    };
    let n = 200_001;
    let edges = [0.0, -0.0, 2.0 * PI, -2.0 * PI, 2.0 * PI - 1e-15, -2.0 * PI + 1e-15, 1e-300, -1e-300];
    let grid = (0..n).map(|i| -40.0 * PI + 80.0 * PI * i as f64 / (n - 1) as f64);
    for theta in grid.chain(edges) {
        assert_eq!(trapezoid(theta).to_bits(), direct(theta).to_bits(), "theta = {theta:e}");
    }
}
