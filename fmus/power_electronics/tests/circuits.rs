//! power_electronics against closed forms it does not compute: the RC node,
//! the standard rectifier (SEH) and the parallel SSHI under a sinusoidal
//! source current, and the LTC3588's switching and energy ledger.

use fmu_builder::Runner;
use power_electronics::PowerElectronics;
use std::f64::consts::PI;

const C_P: f64 = 20e-9;
const FREQ: f64 = 100.0;
const I0: f64 = 100e-6;

fn omega() -> f64 {
    2.0 * PI * FREQ
}

/// A runner with the source current I0 sin(wt), fed as value + secant slope
/// each step (a piecewise-linear current through the sine's samples).
struct Drive {
    r: Runner<PowerElectronics>,
    h: f64,
}

impl Drive {
    fn new(topology: &str, params: &[(&str, f64)], h: f64) -> Self {
        let mut r = Runner::<PowerElectronics>::new();
        r.set_enum("topology", topology).unwrap();
        r.set("c_p", C_P).unwrap();
        for (n, v) in params {
            r.set(n, *v).unwrap();
        }
        r.init(0.0).unwrap();
        Drive { r, h }
    }
    fn i(t: f64) -> f64 {
        I0 * (omega() * t).sin()
    }
    fn step(&mut self) {
        let t = self.r.time();
        self.r.set("i_p", Self::i(t)).unwrap();
        self.r.set_input_derivative("i_p", (Self::i(t + self.h) - Self::i(t)) / self.h).unwrap();
        self.r.step(self.h).unwrap();
    }
    fn run_until(&mut self, t_end: f64) {
        while self.r.time() < t_end - 0.5 * self.h {
            self.step();
        }
    }
    /// Mean load power and mean v_rect over `cycles` whole periods.
    fn measure(&mut self, cycles: usize) -> (f64, f64) {
        let t0 = self.r.time();
        let e0 = self.r.get("e_load").unwrap();
        let mut sum_v = 0.0;
        let mut n = 0;
        let t_end = t0 + cycles as f64 / FREQ;
        while self.r.time() < t_end - 0.5 * self.h {
            self.step();
            sum_v += self.r.get("v_rect").unwrap();
            n += 1;
        }
        let dt = self.r.time() - t0;
        ((self.r.get("e_load").unwrap() - e0) / dt, sum_v / n as f64)
    }
    fn ledger(&mut self) -> (f64, f64) {
        let eh = self.r.get("e_harvested").unwrap();
        let bal =
            eh - self.r.get("e_stored").unwrap() - self.r.get("e_load").unwrap() - self.r.get("e_dissipated").unwrap();
        (eh, bal)
    }
}

/// The resistor with a leak across it, at 1e-5 s communication steps and at
/// the default step (1e-4 s): v against the RC node's closed form under the
/// sinusoidal current, the mean load power against the steady state's, and
/// the leak's share of the energy against the ratio of the conductances.
#[test]
fn resistive_matches_the_rc_closed_form() {
    // The matched load (omega tau = 1 without the leak), and a leak 40 times
    // the load: it takes 1/40 of the load's energy.
    let r_load = 1.0 / (omega() * C_P);
    let r_leak = 40.0 * r_load;
    let r_total = r_load * r_leak / (r_load + r_leak);
    let tau = r_total * C_P;
    let wt = omega() * tau;
    let amp = I0 * r_total / (1.0 + wt * wt);
    let peak = I0 * r_total / (1.0 + wt * wt).sqrt();
    // Mean power into the load in the steady state, and two whole periods
    // from t = 0.03 s (18 time constants in).
    let p_load = peak * peak / (2.0 * r_load);
    let (t_from, t_to) = (0.03, 0.05);
    for h in [1e-5, <PowerElectronics as fmu_builder::Model>::info().step_size] {
        let mut d = Drive::new("resistive", &[("r_load", r_load), ("r_leak", r_leak)], h);
        let mut worst: f64 = 0.0;
        let mut e_from = 0.0;
        while d.r.time() < t_to - 0.5 * h {
            d.step();
            let t = d.r.time();
            let exact = amp * ((omega() * t).sin() - wt * (omega() * t).cos() + wt * (-t / tau).exp());
            worst = worst.max((d.r.get("v_p").unwrap() - exact).abs());
            if (t - t_from).abs() < 0.5 * h {
                e_from = d.r.get("e_load").unwrap();
            }
        }
        let e_load = d.r.get("e_load").unwrap();
        let mean = (e_load - e_from) / (t_to - t_from);
        let leak_share = d.r.get("e_dissipated").unwrap() / e_load;
        let (eh, bal) = d.ledger();
        println!(
            "resistive at h = {h} s: R = {r_load:.0} Ohm, peak {peak:.4} V, worst |v - closed form| = {worst:.3e} V ({:.2e} of peak); mean load power {:+.2e} off the closed form; leak/load {leak_share:.6}; ledger {:.1e} relative",
            worst / peak,
            mean / p_load - 1.0,
            bal / eh
        );
        assert!(worst < 1e-3 * peak, "h = {h} s: worst error {worst} V against a peak of {peak} V");
        assert!((mean / p_load - 1.0).abs() < 2e-3, "h = {h} s: mean load power {mean} W, closed form {p_load} W");
        assert!((leak_share - 1.0 / 40.0).abs() < 1e-12, "h = {h} s: leak/load energy {leak_share}");
        assert!(bal.abs() < 1e-5 * eh, "h = {h} s: ledger: {bal} J of {eh} J");
    }
}

/// The standard rectifier with ideal diodes and a large c_rect (Shu & Lien
/// 2006, Guyomar et al. 2005): per half period the source charge 2 I0/w first
/// swings c_p from -V to +V, the rest reaches the output:
/// P(V) = (2/pi) V (I0 - w c_p V), optimum at V_oc/2 = I0/(2 w c_p),
/// P_max = I0^2 / (2 pi w c_p).
fn p_seh(v: f64) -> f64 {
    2.0 / PI * v * (I0 - omega() * C_P * v)
}

/// Parallel SSHI (Guyomar et al. 2005; Lefeuvre et al. 2006): after each
/// inversion c_p starts a half period at gamma V, so only (1 - gamma) C_p V of
/// charge is spent swinging it: P(V) = (2/pi) V (I0 - w c_p V (1-gamma)/2),
/// P_max = I0^2 / (pi w c_p (1-gamma)) = 2/(1-gamma) times the SEH optimum.
fn p_sshi(v: f64, gamma: f64) -> f64 {
    2.0 / PI * v * (I0 - omega() * C_P * v * (1.0 - gamma) / 2.0)
}

#[test]
fn seh_steady_state_matches_the_standard_rectifier() {
    let r_opt = PI / (2.0 * omega() * C_P);
    let v_oc = I0 / (omega() * C_P);
    let p_max = I0 * I0 / (2.0 * PI * omega() * C_P);
    let mut best = (0.0, 0.0, 0.0);
    for ratio in [0.5, 0.8, 1.0, 1.25, 2.0] {
        let r_load = ratio * r_opt;
        let mut d = Drive::new("seh", &[("r_load", r_load), ("c_rect", 2e-6)], 5e-5);
        d.run_until(6.0 * r_load * 2e-6 + 0.05);
        let (p, v) = d.measure(20);
        let expect = p_seh(v);
        println!(
            "seh: R = {:.3} R_opt, V_rect = {v:.4} V ({:.3} V_oc), P = {:.4e} W, closed form at that V {expect:.4e} W, diff {:+.2} %",
            ratio,
            v / v_oc,
            p,
            100.0 * (p / expect - 1.0)
        );
        assert!((p / expect - 1.0).abs() < 0.03, "R = {r_load}: P = {p} W, closed form {expect} W");
        let (eh, bal) = d.ledger();
        assert!(bal.abs() < 1e-4 * eh, "ledger: {bal} J of {eh} J");
        if p > best.1 {
            best = (ratio, p, v);
        }
    }
    println!(
        "seh optimum: R = {} R_opt, V = {:.3} V_oc, P = {:.4e} W vs P_max = {p_max:.4e} W ({:+.2} %)",
        best.0,
        best.2 / v_oc,
        best.1,
        100.0 * (best.1 / p_max - 1.0)
    );
    assert_eq!(best.0, 1.0, "the best of the sweep is the predicted optimum");
    assert!((best.2 / v_oc - 0.5).abs() < 0.03, "optimum near V_oc/2");
    assert!((best.1 / p_max - 1.0).abs() < 0.03);
}

#[test]
fn sshi_gains_two_over_one_minus_gamma() {
    let gamma = 0.7;
    let r_seh = PI / (2.0 * omega() * C_P);
    let r_sshi = PI / (omega() * C_P * (1.0 - gamma));
    let mut seh = Drive::new("seh", &[("r_load", r_seh), ("c_rect", 1e-6)], 5e-5);
    seh.run_until(6.0 * r_seh * 1e-6 + 0.05);
    let (p_a, v_a) = seh.measure(20);
    let mut sshi = Drive::new("sshi", &[("r_load", r_sshi), ("c_rect", 1e-6), ("gamma_sshi", gamma)], 5e-5);
    sshi.run_until(6.0 * r_sshi * 1e-6 + 0.05);
    let (p_b, v_b) = sshi.measure(20);
    let gain = p_b / p_a;
    let predicted = 2.0 / (1.0 - gamma);
    println!(
        "sshi gamma = {gamma}: P_sshi = {p_b:.4e} W at {v_b:.3} V (closed form {:.4e}), P_seh = {p_a:.4e} W at {v_a:.3} V; gain {gain:.3} vs 2/(1-gamma) = {predicted:.3} ({:+.2} %)",
        p_sshi(v_b, gamma),
        100.0 * (gain / predicted - 1.0)
    );
    assert!((p_b / p_sshi(v_b, gamma) - 1.0).abs() < 0.03);
    assert!((gain / predicted - 1.0).abs() < 0.03, "gain {gain}, predicted {predicted}");
    let inv = sshi.r.get_int("inversions").unwrap();
    let expected = (2.0 * FREQ * sshi.r.time()) as i32;
    assert!((inv - expected).abs() <= 2, "{inv} inversions, {expected} zero crossings");
    let (eh, bal) = sshi.ledger();
    assert!(bal.abs() < 1e-4 * eh, "ledger: {bal} J of {eh} J");
}

#[test]
fn diode_drop_lowers_the_rectified_voltage() {
    // With v_f the bridge needs v_rect + 2 v_f: the open-circuit rectified
    // voltage falls by 2 v_f (no load: r_load huge).
    let v_f = 0.3;
    let mut a = Drive::new("seh", &[("r_load", 1e12), ("c_rect", 1e-6), ("v_f", v_f)], 5e-5);
    a.run_until(1.0);
    let v = a.r.get("v_rect").unwrap();
    let v_oc = I0 / (omega() * C_P);
    println!("seh open circuit with v_f = {v_f} V: v_rect = {v:.4} V, ideal V_oc - 2 v_f = {:.4} V", v_oc - 2.0 * v_f);
    assert!((v - (v_oc - 2.0 * v_f)).abs() < 0.02 * v_oc);
    let (eh, bal) = a.ledger();
    assert!(bal.abs() < 1e-4 * eh);
}

#[test]
fn ltc3588_uvlo_hysteresis_pgood_and_ledger() {
    // A strong source so that the input capacitor charges in a fraction of a
    // second; a consumer that switches on every 0.4 s for 0.1 s.
    let (rise, fall, vset) = (5.05, 4.04, 3.3);
    let h = 5e-5;
    let mut d = Drive::new(
        "ltc3588",
        &[
            ("c_rect", 1e-6),
            ("c_store", 10e-6),
            ("load_power", 0.01),
            ("load_on_time", 0.1),
            ("load_period", 0.4),
            ("i_buck_max", 0.1),
        ],
        h,
    );
    // I0 = 100 uA on 20 nF: V_oc = 8 V, so v_rect can pass 5.05 V.
    let mut was_on = false;
    let (mut n_on, mut n_off) = (0, 0);
    let mut v_prev: f64 = 0.0;
    let mut worst_pgood: f64 = 0.0;
    let mut saw_pgood = false;
    let mut hysteresis_seen = (false, false);
    while d.r.time() < 2.0 {
        d.step();
        let on = d.r.get_bool("buck_on").unwrap();
        let v = d.r.get("v_rect").unwrap();
        let vo = d.r.get("v_out").unwrap();
        let pg = d.r.get_bool("pgood").unwrap();
        if on && !was_on {
            n_on += 1;
            // switched on between the previous sample and this one: the threshold lies in between
            assert!(
                v_prev.min(v) <= rise + 0.02 && v_prev.max(v) >= rise - 0.05,
                "on at {v_prev}..{v} V, uvlo_rise {rise}"
            );
        }
        if !on && was_on {
            n_off += 1;
            assert!(
                v_prev.min(v) <= fall + 0.05 && v_prev.max(v) >= fall - 0.05,
                "off at {v_prev}..{v} V, uvlo_fall {fall}"
            );
        }
        if v > fall + 0.2 && v < rise - 0.2 {
            if on {
                hysteresis_seen.0 = true;
            } else {
                hysteresis_seen.1 = true;
            }
        }
        if pg {
            saw_pgood = true;
            assert!(on, "PGOOD without the buck on");
            worst_pgood = worst_pgood.max(0.90 * vset - vo);
        }
        if on && vo >= 0.93 * vset {
            assert!(pg, "v_out = {vo} V in regulation without PGOOD at t = {}", d.r.time());
        }
        was_on = on;
        v_prev = v;
    }
    let (eh, bal) = d.ledger();
    println!(
        "ltc3588: {n_on} turn-ons at {rise} V, {n_off} turn-offs at {fall} V, hysteresis band seen on/off {:?}, PGOOD seen {saw_pgood}, v_out {:.4} V, e_harvested {eh:.4e} J, e_load {:.4e} J, ledger {bal:.2e} J ({:.1e} relative)",
        hysteresis_seen,
        d.r.get("v_out").unwrap(),
        d.r.get("e_load").unwrap(),
        bal / eh
    );
    assert!(n_on >= 1 && n_off >= 1, "the buck must switch both ways");
    assert!(saw_pgood);
    assert!(worst_pgood <= 1e-3, "PGOOD below its falling threshold by {worst_pgood} V");
    assert!(hysteresis_seen.0 && hysteresis_seen.1, "inside the hysteresis band both states occur");
    assert!(d.r.get("e_load").unwrap() > 0.0, "the consumer ran");
    assert!(bal.abs() < 1e-4 * eh, "ledger: {bal} J of {eh} J");
}

#[test]
fn ltc3588_always_enabled_consumer_draws_its_power_whenever_pgood_is_high() {
    // load_on_time = load_period: no duty window, PGOOD alone gates the
    // consumer. Its energy must be load_power times the time PGOOD is high
    // (counted here from the samples), and nothing while PGOOD is low.
    let (p_load, h) = (2e-3, 5e-5);
    let mut d = Drive::new(
        "ltc3588",
        &[("c_rect", 1e-6), ("c_store", 10e-6), ("load_power", p_load), ("load_on_time", 0.5), ("load_period", 0.5)],
        h,
    );
    let (mut t_pgood, mut e_prev, mut pg_prev, mut edges) = (0.0, 0.0, false, 0);
    let mut drawn_without_pgood: f64 = 0.0;
    while d.r.time() < 1.5 {
        d.step();
        let pg = d.r.get_bool("pgood").unwrap();
        let e = d.r.get("e_load").unwrap();
        // A step that starts and ends without PGOOD draws at most a pulse
        // inside it (PGOOD also falls with the buck at UVLO): under one step.
        if !pg && !pg_prev {
            drawn_without_pgood = drawn_without_pgood.max(e - e_prev);
        }
        if pg {
            t_pgood += h;
        }
        if pg != pg_prev {
            edges += 1;
        }
        e_prev = e;
        pg_prev = pg;
    }
    let e_load = d.r.get("e_load").unwrap();
    println!(
        "always enabled: PGOOD high {t_pgood:.4} s ({edges} edges), e_load {e_load:.4e} J, load_power x time {:.4e} J",
        p_load * t_pgood
    );
    assert!(t_pgood > 0.02 && edges >= 2, "PGOOD must rise and fall under a 100 uA source: {t_pgood} s, {edges} edges");
    assert!(drawn_without_pgood <= p_load * h, "drew {drawn_without_pgood} J in a step without PGOOD");
    // The edges fall inside steps: at most one step per PGOOD edge is miscounted.
    let edges_err = (edges + 1) as f64 * h * p_load;
    assert!((e_load - p_load * t_pgood).abs() < edges_err, "{e_load} J against {} J", p_load * t_pgood);
}

#[test]
fn ltc3588_input_shunt_holds_v_rect_near_20_v() {
    // 400 uA on 20 nF: a 32 V open-circuit peak. No consumer, so once c_store
    // is charged the buck draws nothing and only the shunt holds the input.
    let run = |v_shunt: f64| -> (f64, f64, f64) {
        let mut r = Runner::<PowerElectronics>::new();
        r.set_enum("topology", "ltc3588").unwrap();
        for (n, v) in [("c_p", C_P), ("c_rect", 1e-6), ("c_store", 10e-6), ("load_power", 0.0), ("v_shunt", v_shunt)] {
            r.set(n, v).unwrap();
        }
        r.init(0.0).unwrap();
        let h = 5e-5;
        let i = |t: f64| 400e-6 * (omega() * t).sin();
        let mut v_max: f64 = 0.0;
        while r.time() < 1.0 {
            let t = r.time();
            r.set("i_p", i(t)).unwrap();
            r.set_input_derivative("i_p", (i(t + h) - i(t)) / h).unwrap();
            r.step(h).unwrap();
            v_max = v_max.max(r.get("v_rect").unwrap());
        }
        let eh = r.get("e_harvested").unwrap();
        let bal = eh - r.get("e_stored").unwrap() - r.get("e_load").unwrap() - r.get("e_dissipated").unwrap();
        (v_max, eh, bal)
    };
    let (clamped, eh, bal) = run(20.0);
    let (free, _, _) = run(1e3);
    println!("ltc3588 input: {clamped:.4} V with the 20 V shunt, {free:.2} V without; ledger {bal:.2e} of {eh:.3e} J");
    // At most the whole bridge current (400 uA) through 20 Ohm above 20 V.
    assert!(clamped > 19.9 && clamped < 20.0 + 400e-6 * 20.0 + 1e-3, "{clamped} V");
    assert!(free > 25.0, "without the shunt the input climbs towards the source's 32 V: {free} V");
    assert!(bal.abs() < 1e-4 * eh, "ledger: {bal} J of {eh} J");
}

#[test]
fn bad_parameters_are_refused() {
    let mut r = Runner::<PowerElectronics>::new();
    let e = r.set("c_p", -1e-9).unwrap_err().to_string();
    assert!(e.contains("c_p"), "{e}");
    let e = r.set("gamma_sshi", 1.5).unwrap_err().to_string();
    assert!(e.contains("gamma_sshi"), "{e}");
    let mut r = Runner::<PowerElectronics>::new();
    r.set_enum("topology", "ltc3588").unwrap();
    r.set("v_out_set", 3.0).unwrap();
    let e = r.init(0.0).unwrap_err().to_string();
    assert!(e.contains("v_out_set"), "{e}");
    let mut r = Runner::<PowerElectronics>::new();
    r.set_enum("topology", "ltc3588").unwrap();
    r.set("uvlo_fall", 6.0).unwrap();
    let e = r.init(0.0).unwrap_err().to_string();
    assert!(e.contains("uvlo_fall"), "{e}");
    let mut r = Runner::<PowerElectronics>::new();
    r.set_enum("topology", "ltc3588").unwrap();
    r.set("v_shunt", 5.0).unwrap();
    let e = r.init(0.0).unwrap_err().to_string();
    assert!(e.contains("v_shunt") && e.contains("uvlo_rise"), "{e}");
}

/// The same rectifier with the source current held over each step (no input
/// derivatives, as most masters do): the bridge must still switch off when a
/// held i_p changes sign at a communication point.
#[test]
fn seh_with_held_inputs_switches_at_communication_points() {
    let r_opt = PI / (2.0 * omega() * C_P);
    let h = 2e-5;
    let mut r = Runner::<PowerElectronics>::new();
    r.set_enum("topology", "seh").unwrap();
    r.set("c_p", C_P).unwrap();
    r.set("r_load", r_opt).unwrap();
    r.set("c_rect", 2e-6).unwrap();
    r.init(0.0).unwrap();
    let mid = |r: &mut Runner<PowerElectronics>| {
        // the held value is the current at the middle of the step
        let t = r.time();
        r.set("i_p", Drive::i(t + 0.5 * h)).unwrap();
        r.step(h).unwrap();
    };
    while r.time() < 6.0 * r_opt * 2e-6 + 0.05 {
        mid(&mut r);
    }
    let t0 = r.time();
    let e0 = r.get("e_load").unwrap();
    let mut sum_v = 0.0;
    let mut n = 0;
    while r.time() < t0 + 0.2 - 0.5 * h {
        mid(&mut r);
        sum_v += r.get("v_rect").unwrap();
        n += 1;
    }
    let p = (r.get("e_load").unwrap() - e0) / (r.time() - t0);
    let v = sum_v / n as f64;
    println!(
        "seh, held inputs: V = {v:.4} V, P = {p:.4e} W, closed form at that V {:.4e} W ({:+.2} %)",
        p_seh(v),
        100.0 * (p / p_seh(v) - 1.0)
    );
    assert!((p / p_seh(v) - 1.0).abs() < 0.03);
}

/// The ledger at the unit's default communication step (1e-4 s, as the
/// bundled scenarios run it), under the 100 Hz, 8 V open-circuit drive of the
/// closed-form tests: within the 1e-4 the README states for every topology
/// with switching (measured 1.9e-5, 2.5e-6, 2.9e-5). Without the internal
/// step cap the LTC3588's was 3.7e-4 over 2 s at this step.
#[test]
fn ledger_holds_at_the_default_communication_step() {
    let h = <PowerElectronics as fmu_builder::Model>::info().step_size;
    let r_opt = PI / (2.0 * omega() * C_P);
    let cases: [(&str, &[(&str, f64)]); 4] = [
        ("resistive", &[("r_load", r_opt)]),
        ("seh", &[("r_load", r_opt), ("c_rect", 2e-6)]),
        ("sshi", &[("r_load", r_opt), ("c_rect", 1e-6)]),
        (
            "ltc3588",
            &[("c_rect", 1e-6), ("c_store", 10e-6), ("load_power", 0.01), ("load_on_time", 0.1), ("load_period", 0.4)],
        ),
    ];
    for (topology, params) in cases {
        let mut d = Drive::new(topology, params, h);
        d.run_until(1.0);
        let (eh, bal) = d.ledger();
        println!("{topology} at h = {h} s: ledger {bal:.2e} J of {eh:.3e} J ({:.1e} relative)", bal / eh);
        assert!(bal.abs() < 1e-4 * eh, "{topology}: ledger {bal} J of {eh} J");
    }
}

/// The resistor is linear, so the framework steps it exactly (the RC closed
/// form above tests that stepper); the bridges switch, and TR-BDF2 takes them.
#[test]
fn the_resistor_is_stepped_exactly_and_the_bridges_by_the_integrator() {
    for (topology, exact) in [("resistive", true), ("seh", false), ("sshi", false), ("ltc3588", false)] {
        let mut r: Runner<PowerElectronics> = Runner::new();
        r.set_enum("topology", topology).unwrap();
        r.init(0.0).unwrap();
        assert_eq!(r.instance().sim.linear.is_some(), exact, "{topology}");
    }
}
