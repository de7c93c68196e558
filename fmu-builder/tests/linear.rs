//! `Model::linear` through an instance: a damped oscillator under a force
//! held on lines by the master, with the energy its damper dissipates.
//!
//! - Declared linear, its steps are exact: the displacement under a constant
//!   force from rest against the closed form, and the dissipated energy
//!   against the ledger (work of the force minus the energy stored).
//! - The same unit with the claim switched off (a parameter) is stepped by
//!   Dormand-Prince, and agrees to its tolerance.
//! - A unit that claims linearity with a cubic spring is caught at
//!   initialization and stepped by the integrator, exactly as the honest one.
//! - A saved FMU state continues bit for bit.

use fmu_builder::instance::serial;
use fmu_builder::{Bool, Declarations, Method, Model, ModelError, ModelInfo, Real, Runner, State, Values, Var};

const OMEGA: f64 = 40.0;
const ZETA: f64 = 0.05;

macro_rules! oscillator {
    ($name:ident, $cubic:expr) => {
        #[derive(Clone)]
        pub struct $name {
            exact: Bool,
            force: Real,
            x: State,
            v: State,
            e_damper: State,
            e_force: State,
        }

        impl Model for $name {
            fn info() -> ModelInfo {
                ModelInfo {
                    name: "oscillator",
                    description: "Test unit: x'' + 2 zeta omega x' + omega^2 x (+ cubic) = force",
                    version: "1",
                    documentation: "# oscillator\nA test unit.",
                    method: Method::DormandPrince,
                    rel_tol: 1e-10,
                    abs_tol: 1e-14,
                    stop_time: 1.0,
                    step_size: 1e-3,
                    max_output_derivative_order: 0,
                }
            }
            fn declare(d: &mut Declarations) -> Self {
                let exact = d.add(Var::bool_parameter("exact", true, "Claim linearity"));
                let force = d.add(Var::input("force", "m/s2", 0.0, "Force per unit mass"));
                let x = d.state(Var::output("x", "m", "Displacement").nominal(0.01));
                let v = d.state(Var::output("v", "m/s", "Velocity").nominal(0.1));
                let e_damper = d.state(Var::output("e_damper", "J", "Dissipated energy (unit mass)").nominal(0.01));
                let e_force = d.state(Var::output("e_force", "J", "Work of the force (unit mass)").nominal(0.01));
                $name { exact, force, x, v, e_damper, e_force }
            }
            fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
                Ok(())
            }
            fn derivatives(&self, _t: f64, x: &[f64], v: &Values, dx: &mut [f64]) {
                let (pos, vel) = (x[self.x.index], x[self.v.index]);
                let damping = 2.0 * ZETA * OMEGA * vel;
                dx[self.x.index] = vel;
                dx[self.v.index] = v[self.force] - damping - OMEGA * OMEGA * pos - $cubic * pos.powi(3);
                dx[self.e_damper.index] = damping * vel;
                dx[self.e_force.index] = v[self.force] * vel;
            }
            fn outputs(&self, _t: f64, _x: &[f64], _v: &mut Values) {}
            fn linear(&self, v: &Values) -> bool {
                v[self.exact]
            }
        }
    };
}

oscillator!(Oscillator, 0.0);
oscillator!(Stiffening, 1e5);
oscillator!(StiffeningHonest, 1e5);

fn run<M: Model>(exact: bool, steps: usize, h: f64, force: impl Fn(f64) -> f64) -> (Runner<M>, Vec<[f64; 4]>) {
    let mut r: Runner<M> = Runner::new();
    r.set_bool("exact", exact).expect("exact");
    r.init(0.0).expect("init");
    let mut rows = Vec::new();
    for k in 0..steps {
        let t = k as f64 * h;
        r.set("force", force(t)).expect("force");
        r.set_input_derivative("force", (force(t + h) - force(t)) / h).expect("slope");
        r.step(h).expect("step");
        rows.push(["x", "v", "e_damper", "e_force"].map(|n| r.get(n).expect(n)));
    }
    (r, rows)
}

#[test]
fn a_linear_unit_is_stepped_exactly() {
    let (mut r, rows) = run::<Oscillator>(true, 200, 1e-3, |_| 2.0);
    assert!(r.instance().sim.linear.is_some(), "the claim holds, so the exact stepper is used");
    let wd = OMEGA * (1.0 - ZETA * ZETA).sqrt();
    let mut worst: f64 = 0.0;
    for (k, row) in rows.iter().enumerate() {
        let t = (k + 1) as f64 * 1e-3;
        let decay = (-ZETA * OMEGA * t).exp();
        let x = 2.0 / (OMEGA * OMEGA) * (1.0 - decay * ((wd * t).cos() + ZETA * OMEGA / wd * (wd * t).sin()));
        worst = worst.max((row[0] - x).abs() / (2.0 / (OMEGA * OMEGA)));
        // Work of the force = dissipated + stored (kinetic and spring).
        let stored = 0.5 * row[1] * row[1] + 0.5 * OMEGA * OMEGA * row[0] * row[0];
        let ledger = (row[3] - row[2] - stored).abs() / row[3].abs().max(1e-300);
        assert!(ledger < 1e-12, "t = {t}: ledger off by {ledger:e}");
    }
    eprintln!("against the closed form: worst {worst:.1e} of the static deflection");
    assert!(worst < 1e-12, "worst {worst:e}");
}

#[test]
fn the_exact_steps_agree_with_dormand_prince() {
    let force = |t: f64| 3.0 * (25.0 * t).sin() + t;
    let (_, exact) = run::<Oscillator>(true, 300, 1e-3, force);
    let (mut r, dopri) = run::<Oscillator>(false, 300, 1e-3, force);
    assert!(r.instance().sim.linear.is_none());
    let mut worst: f64 = 0.0;
    for (a, b) in exact.iter().zip(&dopri) {
        for j in 0..4 {
            let scale = dopri.iter().map(|row| row[j].abs()).fold(0.0, f64::max);
            worst = worst.max((a[j] - b[j]).abs() / scale);
        }
    }
    eprintln!("exact against Dormand-Prince (rel 1e-10): worst {worst:.1e} of each signal's peak");
    assert!(worst < 1e-7, "worst {worst:e}");
}

#[test]
fn a_false_claim_is_caught_and_the_integrator_takes_the_steps() {
    let force = |t: f64| 50.0 * (30.0 * t).sin();
    let (mut r, claimed) = run::<Stiffening>(true, 100, 1e-3, force);
    assert!(r.instance().sim.linear.is_none(), "the cubic spring fails the check");
    let (_, honest) = run::<StiffeningHonest>(false, 100, 1e-3, force);
    assert_eq!(claimed, honest, "stepped by the integrator, exactly as the unit that claims nothing");
}

#[test]
fn a_saved_state_continues_bit_for_bit() {
    let (mut r, _) = run::<Oscillator>(true, 10, 1e-3, |t| 1.0 + t);
    let saved = r.instance().sim.clone();
    let bytes = serial::serialize(r.instance(), &saved);
    let go = |r: &mut Runner<Oscillator>| {
        for k in 0..20 {
            r.set("force", 1.0 - k as f64 * 0.1).expect("force");
            r.step(1e-3).expect("step");
        }
        ["x", "v", "e_damper", "e_force"].map(|n| r.get(n).expect(n))
    };
    let first = go(&mut r);
    r.instance().sim.clone_from(&saved);
    assert_eq!(go(&mut r), first, "restored from a copy (fmi2SetFMUstate)");
    let restored = serial::deserialize(r.instance(), &bytes).expect("deserialize");
    assert!(restored.linear.is_some(), "a deserialized state gets its exact stepper back");
    r.instance().sim = restored;
    assert_eq!(go(&mut r), first, "restored from bytes (fmi2DeSerializeFMUstate)");
}

/// A unit whose rate reads an output it keeps in the values (computed in
/// `outputs`), which the probes cannot move: the claim is refused.
#[derive(Clone)]
pub struct ReadsItsOutput {
    x: State,
    y: Real,
}

impl Model for ReadsItsOutput {
    fn info() -> ModelInfo {
        ModelInfo { name: "reads_its_output", description: "Test unit: x' = -y, y = 2 x", ..Oscillator::info() }
    }
    fn declare(d: &mut Declarations) -> Self {
        let x = d.state(Var::output("x", "m", "Displacement").nominal(1.0));
        let y = d.add(Var::output("y", "m", "Twice x"));
        ReadsItsOutput { x, y }
    }
    fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
        Ok(())
    }
    fn initial_state(&self, _v: &Values, x: &mut [f64]) {
        x[self.x.index] = 1.0;
    }
    fn derivatives(&self, _t: f64, _x: &[f64], v: &Values, dx: &mut [f64]) {
        dx[self.x.index] = -v[self.y];
    }
    fn outputs(&self, _t: f64, x: &[f64], v: &mut Values) {
        v[self.y] = 2.0 * x[self.x.index];
    }
    fn linear(&self, _v: &Values) -> bool {
        true
    }
}

#[test]
fn a_rate_that_reads_an_output_is_not_taken_for_linear() {
    let mut r: Runner<ReadsItsOutput> = Runner::new();
    r.init(0.0).expect("init");
    assert!(r.instance().sim.linear.is_none(), "the output is NaN in the probes, so the rate is");
    r.step(0.1).expect("the integrator steps it");
    assert!(r.get("x").expect("x") < 1.0);
}

/// The same unit with `y` declared held over the step
/// (`Declarations::held`): the exact stepper takes it as a constant of each
/// step, as the integrator sees it, so each step is x -> x - h y = (1 - 2 h) x:
/// after n steps (1 - 2h)^n, against that closed form. `EXACT = false`: the
/// same unit not claiming linearity, stepped by Dormand-Prince.
#[derive(Clone)]
pub struct HoldsItsOutput<const EXACT: bool>(ReadsItsOutput);

impl<const EXACT: bool> Model for HoldsItsOutput<EXACT> {
    fn info() -> ModelInfo {
        ModelInfo { name: "holds_its_output", ..ReadsItsOutput::info() }
    }
    fn declare(d: &mut Declarations) -> Self {
        let inner = ReadsItsOutput::declare(d);
        d.held(inner.y);
        HoldsItsOutput(inner)
    }
    fn initialize(&mut self, v: &mut Values) -> Result<(), ModelError> {
        self.0.initialize(v)
    }
    fn initial_state(&self, v: &Values, x: &mut [f64]) {
        self.0.initial_state(v, x)
    }
    fn derivatives(&self, t: f64, x: &[f64], v: &Values, dx: &mut [f64]) {
        self.0.derivatives(t, x, v, dx)
    }
    fn outputs(&self, t: f64, x: &[f64], v: &mut Values) {
        self.0.outputs(t, x, v)
    }
    fn linear(&self, _v: &Values) -> bool {
        EXACT
    }
}

#[test]
fn a_rate_that_reads_a_held_output_is_stepped_exactly() {
    let h = 0.01;
    let mut r: Runner<HoldsItsOutput<true>> = Runner::new();
    r.init(0.0).expect("init");
    assert!(r.instance().sim.linear.is_some(), "y is a coordinate of the step");
    let mut integrated: Runner<HoldsItsOutput<false>> = Runner::new();
    integrated.init(0.0).expect("init");
    assert!(integrated.instance().sim.linear.is_none());
    for n in 1..=50 {
        r.step(h).expect("step");
        integrated.step(h).expect("step");
        let x = r.get("x").expect("x");
        let closed = (1.0 - 2.0 * h).powi(n);
        assert!((x - closed).abs() <= 1e-14, "step {n}: x = {x}, (1 - 2h)^n = {closed}");
        // Dormand-Prince sees the same constant rate over each step (its
        // cached rate of the step before is dropped when y changes).
        let by_integrator = integrated.get("x").expect("x");
        assert!((x - by_integrator).abs() <= 1e-14, "step {n}: {x} exact, {by_integrator} integrated");
    }
}

#[test]
#[should_panic(expected = "held: 'force' is not a Real output or local")]
fn only_a_computed_real_is_held() {
    let mut d = Declarations::default();
    let force = d.add(Var::input("force", "N", 0.0, "An input"));
    d.held(force);
}

#[test]
#[should_panic(expected = "held: 'x' is a state")]
fn a_state_is_not_held() {
    let mut d = Declarations::default();
    let x = d.state(Var::output("x", "m", "A state").nominal(1.0));
    d.held(x.var);
}

/// The oscillator under a constant force, whose claim follows a Boolean
/// input and which has a time event early on (a step the integrator takes,
/// leaving its caches at that time).
#[derive(Clone)]
pub struct Switched {
    exact: Bool,
    x: State,
    v: State,
}

impl Model for Switched {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "switched",
            description: "Test unit: x'' + 2 zeta omega x' + omega^2 x = 2",
            ..Oscillator::info()
        }
    }
    fn declare(d: &mut Declarations) -> Self {
        let exact = d.add(Var::bool_input("exact", true, "Claim linearity"));
        let x = d.state(Var::output("x", "m", "Displacement").nominal(0.01));
        let v = d.state(Var::output("v", "m/s", "Velocity").nominal(0.1));
        Switched { exact, x, v }
    }
    fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
        Ok(())
    }
    fn derivatives(&self, _t: f64, x: &[f64], _v: &Values, dx: &mut [f64]) {
        let (pos, vel) = (x[self.x.index], x[self.v.index]);
        dx[self.x.index] = vel;
        dx[self.v.index] = 2.0 - 2.0 * ZETA * OMEGA * vel - OMEGA * OMEGA * pos;
    }
    fn outputs(&self, _t: f64, _x: &[f64], _v: &mut Values) {}
    fn next_time_event(&self, t: f64, _v: &Values) -> Option<f64> {
        (t < 0.0105).then_some(0.0105)
    }
    fn linear(&self, v: &Values) -> bool {
        v[self.exact]
    }
}

/// Integrator, then exact steps, then (the input switched) the integrator
/// again: it starts over from the states the exact steps left, against the
/// closed form all along.
#[test]
fn switching_between_the_stepper_and_the_integrator_keeps_the_closed_form() {
    let mut r: Runner<Switched> = Runner::new();
    r.init(0.0).expect("init");
    let wd = OMEGA * (1.0 - ZETA * ZETA).sqrt();
    let mut worst: f64 = 0.0;
    for k in 1..=150 {
        if k == 50 {
            assert!(r.instance().sim.linear.is_some(), "exact steps between the event and the switch");
        }
        if k == 80 {
            r.set_bool("exact", false).expect("exact");
            assert!(r.instance().sim.linear.is_none());
        }
        r.step(1e-3).expect("step");
        let t = k as f64 * 1e-3;
        let decay = (-ZETA * OMEGA * t).exp();
        let x = 2.0 / (OMEGA * OMEGA) * (1.0 - decay * ((wd * t).cos() + ZETA * OMEGA / wd * (wd * t).sin()));
        worst = worst.max((r.get("x").expect("x") - x).abs() / (2.0 / (OMEGA * OMEGA)));
    }
    let (accepted, rejected) = r.instance().sim.integrator.as_ref().expect("integrator").counts();
    eprintln!("integrator, exact steps, integrator: worst {worst:.1e} of the static deflection; {accepted} steps, {rejected} rejected");
    assert!(worst < 1e-8, "worst {worst:e}");
    // A stale f(t, x) from before the exact steps would be rejected until
    // the step is tiny: the integrator starts over instead.
    assert_eq!(rejected, 0, "the integrator rejected {rejected} steps");
}
