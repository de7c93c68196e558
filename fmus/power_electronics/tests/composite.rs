//! power_electronics inside the in-process composite (the harness's reference
//! and, through the FMI, the one-ODE master: Model Exchange), where the
//! outputs are computed at every evaluation, at the same (t, x) as the event
//! indicators, and the source current changes continuously instead of being
//! held over a communication step. The bridge must leave conduction when its
//! current falls to 0, as it does in Co-Simulation (tests/circuits.rs): the
//! standard rectifier's and the parallel SSHI's steady-state powers against
//! their closed forms, which the unit does not compute.

use fmu_builder::composite::{Composed, Composite, Link, Unit};
use fmu_builder::{Declarations, Method, Model, ModelError, ModelInfo, Real, Values, Var};
use model_description::BaseType;
use power_electronics::PowerElectronics;
use std::f64::consts::PI;

const C_P: f64 = 20e-9;
const FREQ: f64 = 100.0;
const I0: f64 = 100e-6;

fn omega() -> f64 {
    2.0 * PI * FREQ
}

/// The source current I0 sin(wt) as a unit without states: an output of t.
#[derive(Clone)]
struct Sine {
    i: Real,
}

impl Model for Sine {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "sine",
            description: "Test source: i = I0 sin(2 pi 100 t)",
            version: "1",
            documentation: "# sine\nA test source.",
            method: Method::DormandPrince,
            rel_tol: 1e-8,
            abs_tol: 1e-12,
            stop_time: 1.0,
            step_size: 1e-4,
            max_output_derivative_order: 0,
        }
    }
    fn declare(d: &mut Declarations) -> Self {
        Sine { i: d.add(Var::output("i", "A", "Source current")) }
    }
    fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
        Ok(())
    }
    fn outputs(&self, t: f64, _x: &[f64], v: &mut Values) {
        v[self.i] = I0 * (omega() * t).sin();
    }
}

fn vr(u: &dyn Unit, name: &str) -> u32 {
    u.variable(name).unwrap_or_else(|| panic!("no variable {name}")).1
}

/// The sine into power_electronics' i_p, composed into one ODE.
struct Coupled {
    c: Composite,
    x: Vec<f64>,
    t: f64,
    integrator: fmu_builder::solver::Integrator,
}

impl Coupled {
    fn new(topology: &str, params: &[(&str, f64)]) -> Self {
        let mut src: Box<dyn Unit> = Box::new(Composed::<Sine>::new());
        let mut pe: Box<dyn Unit> = Box::new(Composed::<PowerElectronics>::new());
        let top = vr(pe.as_ref(), "topology");
        let index = ["resistive", "seh", "ltc3588", "sshi"].iter().position(|&n| n == topology).unwrap();
        pe.set_integer(top, index as i32 + 1).unwrap();
        pe.set_real(vr(pe.as_ref(), "c_p"), C_P).unwrap();
        for (n, v) in params {
            let r = vr(pe.as_ref(), n);
            pe.set_real(r, *v).unwrap();
        }
        src.initialize(0.0).unwrap();
        pe.initialize(0.0).unwrap();
        let link =
            Link { from: 0, to: 1, ty: BaseType::Real, from_vr: vr(src.as_ref(), "i"), to_vr: vr(pe.as_ref(), "i_p") };
        let c = Composite::new(vec![src, pe], vec![link], &[0, 1]);
        let x = c.initial_state();
        let integrator = c.integrator();
        let mut s = Coupled { c, x, t: 0.0, integrator };
        s.c.evaluate(0.0, &s.x);
        s
    }
    fn get(&self, name: &str) -> f64 {
        let u = self.c.units[1].as_ref();
        u.real(vr(u, name))
    }
    fn int(&self, name: &str) -> i32 {
        let u = self.c.units[1].as_ref();
        u.integer(vr(u, name))
    }
    fn step(&mut self, h: f64) {
        let t_end = self.t + h;
        self.c.advance(&mut self.integrator, &mut self.t, &mut self.x, t_end).unwrap();
    }
    /// Mean load power and mean v_rect over `cycles` periods after `settle` s,
    /// v_rect sampled every 1e-4 s; and the ledger's defect over its harvest.
    fn measure(&mut self, settle: f64, cycles: usize) -> (f64, f64, f64) {
        let h = 1e-4;
        while self.t < settle - 0.5 * h {
            self.step(h);
        }
        let (t0, e0) = (self.t, self.get("e_load"));
        let (mut sum_v, mut n) = (0.0, 0);
        while self.t < t0 + cycles as f64 / FREQ - 0.5 * h {
            self.step(h);
            sum_v += self.get("v_rect");
            n += 1;
        }
        let p = (self.get("e_load") - e0) / (self.t - t0);
        let eh = self.get("e_harvested");
        let bal = eh - self.get("e_stored") - self.get("e_load") - self.get("e_dissipated");
        (p, sum_v / n as f64, bal / eh)
    }
}

/// The standard rectifier at its optimal load: P(V) = (2/pi) V (I0 - w c_p V)
/// at V = V_oc / 2. Before the fix the bridge entered conduction once and
/// never left it (its indicator sat at +1e-12 instead of going negative):
/// c_rect followed c_p both ways: V_rect 1.2e-4 V, P 2.5e-8 W against 1.27e-4 W
/// (the SSHI: 0 inversions for 1050 zero crossings).
#[test]
fn seh_in_the_composite_matches_the_standard_rectifier() {
    let r_opt = PI / (2.0 * omega() * C_P);
    let v_oc = I0 / (omega() * C_P);
    let mut c = Coupled::new("seh", &[("r_load", r_opt), ("c_rect", 2e-6)]);
    let (p, v, defect) = c.measure(6.0 * r_opt * 2e-6 + 0.05, 20);
    let expect = 2.0 / PI * v * (I0 - omega() * C_P * v);
    println!(
        "seh in the composite: V_rect = {v:.4} V ({:.3} V_oc), P = {p:.4e} W, closed form at that V {expect:.4e} W ({:+.2} %), ledger {defect:.1e}",
        v / v_oc,
        100.0 * (p / expect - 1.0)
    );
    assert!((v / v_oc - 0.5).abs() < 0.03, "V_rect = {v} V, V_oc / 2 = {} V", 0.5 * v_oc);
    assert!((p / expect - 1.0).abs() < 0.03, "P = {p} W, closed form {expect} W");
    assert!(defect.abs() < 1e-4, "ledger defect {defect} of the harvest");
}

/// The parallel SSHI: the same closed form with (1 - gamma)/2 of the swing,
/// and one inversion per zero crossing of i_p.
#[test]
fn sshi_in_the_composite_matches_its_closed_form() {
    let gamma = 0.7;
    let r = PI / (omega() * C_P * (1.0 - gamma));
    let mut c = Coupled::new("sshi", &[("r_load", r), ("c_rect", 1e-6), ("gamma_sshi", gamma)]);
    let (p, v, defect) = c.measure(6.0 * r * 1e-6 + 0.05, 20);
    let expect = 2.0 / PI * v * (I0 - omega() * C_P * v * (1.0 - gamma) / 2.0);
    let inv = c.int("inversions");
    let crossings = (2.0 * FREQ * c.t) as i32;
    println!(
        "sshi in the composite: V_rect = {v:.4} V, P = {p:.4e} W, closed form at that V {expect:.4e} W ({:+.2} %), {inv} inversions for {crossings} zero crossings, ledger {defect:.1e}",
        100.0 * (p / expect - 1.0)
    );
    assert!((p / expect - 1.0).abs() < 0.03, "P = {p} W, closed form {expect} W");
    assert!((inv - crossings).abs() <= 2, "{inv} inversions, {crossings} zero crossings");
    assert!(defect.abs() < 1e-4, "ledger defect {defect} of the harvest");
}
