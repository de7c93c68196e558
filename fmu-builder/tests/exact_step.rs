//! `Model::exact_step` through an instance: a first-order lag
//! x' = a (u - x) under an input on a line u = u0 + s t, with a counter of
//! the crossings of x through a threshold (an event indicator).
//!
//! - The unit's own closed-form step is taken: the states against the
//!   closed form, and the events it reports are handled where it reports
//!   them (`on_event` there, then the rest of the step asked again).
//! - With `Runner::set_exact_steps(false)` Dormand-Prince takes every step
//!   and agrees to its tolerance, with the same events.
//! - A step the unit declines (a parameter) is the integrator's.

use fmu_builder::{
    Bool, Declarations, ExactStep, InputLines, Int, Method, Model, ModelError, ModelInfo, Real, Runner, State, Values,
    Var,
};

const A: f64 = 50.0;
const LEVEL: f64 = 0.5;

#[derive(Clone)]
pub struct Lag {
    decline: Bool,
    u: Real,
    x: State,
    crossings: Int,
    above: Bool,
    t_cross: Real,
}

/// x(t0 + tau) for u on the line u0 + s tau.
fn closed_form(x0: f64, u0: f64, s: f64, tau: f64) -> f64 {
    // particular solution u - s/a, plus the decay of the rest
    let p = |tau: f64| u0 + s * tau - s / A;
    p(tau) + (x0 - p(0.0)) * (-A * tau).exp()
}

impl Model for Lag {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "lag",
            description: "Test unit: x' = a (u - x), crossings of x through a level",
            version: "1",
            documentation: "# lag\nA test unit.",
            method: Method::DormandPrince,
            rel_tol: 1e-10,
            abs_tol: 1e-14,
            stop_time: 1.0,
            step_size: 1e-2,
            max_output_derivative_order: 0,
        }
    }
    fn declare(d: &mut Declarations) -> Self {
        let decline = d.add(Var::bool_parameter("decline", false, "Leave every step to the integrator"));
        let u = d.add(Var::input("u", "1", 0.0, "Input"));
        let x = d.state(Var::output("x", "1", "The lag").nominal(1.0));
        let crossings = d.add(Var::int_local("crossings", 0, "Crossings of x through the level"));
        let above = d.add(Var::bool_local("above", false, "x above the level, at the last event"));
        let t_cross = d.add(Var::local("t_cross", "s", "Time of the last crossing").discrete());
        d.event_indicators(1);
        Lag { decline, u, x, crossings, above, t_cross }
    }
    fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
        Ok(())
    }
    fn derivatives(&self, _t: f64, x: &[f64], v: &Values, dx: &mut [f64]) {
        dx[self.x.index] = A * (v[self.u] - x[self.x.index]);
    }
    fn outputs(&self, _t: f64, _x: &[f64], _v: &mut Values) {}
    fn event_indicators(&self, _t: f64, x: &[f64], _v: &Values, z: &mut [f64]) {
        z[0] = x[self.x.index] - LEVEL;
    }
    fn on_event(&self, t: f64, _x: &mut [f64], v: &mut Values) -> Result<(), ModelError> {
        // one indicator: every event is a crossing (at the far side, where
        // x may be the level itself)
        v[self.above] = !v[self.above];
        v[self.crossings] += 1;
        v[self.t_cross] = t;
        Ok(())
    }
    fn exact_step(&self, t0: f64, t_end: f64, x: &mut [f64], v: &Values, lines: &InputLines) -> ExactStep {
        if v[self.decline] {
            return ExactStep::Declined;
        }
        let (x0, u0, s) = (x[self.x.index], lines.at(self.u, t0), lines.slope(self.u));
        let z = |t: f64| closed_form(x0, u0, s, t - t0) - LEVEL;
        let crossed = |t: f64| (z(t0) < 0.0 && z(t) >= 0.0) || (z(t0) > 0.0 && z(t) <= 0.0);
        if crossed(t_end) {
            // bisection to the neighbouring floats, the far side reported
            let (mut a, mut b) = (t0, t_end);
            loop {
                let m = 0.5 * (a + b);
                if m <= a || m >= b {
                    break;
                }
                if crossed(m) {
                    b = m;
                } else {
                    a = m;
                }
            }
            x[self.x.index] = closed_form(x0, u0, s, b - t0);
            return ExactStep::Event { t: b, indicator: 0 };
        }
        x[self.x.index] = closed_form(x0, u0, s, t_end - t0);
        ExactStep::Reached
    }
}

/// u = 1 - 2 t on lines over steps of 0.01 s, from x = 0: x rises through
/// the level, then falls back through it as u falls. (x at each point,
/// crossings, time of the last crossing.)
fn run(exact: bool, decline: bool) -> (Vec<f64>, i32, f64) {
    let mut r = Runner::<Lag>::new();
    r.set_exact_steps(exact);
    r.set_bool("decline", decline).unwrap();
    r.init(0.0).unwrap();
    let h = 0.01;
    let mut xs = Vec::new();
    for k in 0..60 {
        let t = k as f64 * h;
        r.set("u", 1.0 - 2.0 * t).unwrap();
        r.set_input_derivative("u", -2.0).unwrap();
        r.step(h).unwrap();
        xs.push(r.get("x").unwrap());
    }
    (xs, r.get_int("crossings").unwrap(), r.get("t_cross").unwrap())
}

#[test]
fn the_units_own_step_is_taken_and_its_events_handled() {
    let (exact, n_exact, t_exact) = run(true, false);
    // the closed form over the whole run (u is one line throughout)
    let worst = exact
        .iter()
        .enumerate()
        .map(|(k, x)| (x - closed_form(0.0, 1.0, -2.0, (k + 1) as f64 * 0.01)).abs())
        .fold(0.0, f64::max);
    // where the closed form falls back through the level
    let (mut a, mut b) = (0.1, 0.6);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if closed_form(0.0, 1.0, -2.0, m) > LEVEL {
            a = m;
        } else {
            b = m;
        }
    }
    println!("own step: worst {worst:.1e} from the closed form, {n_exact} crossings, the last at {t_exact:.15} s (closed form {b:.15} s)");
    assert!(worst < 1e-14);
    assert_eq!(n_exact, 2);
    assert!((t_exact - b).abs() < 1e-12);

    let (dopri, n_dopri, t_dopri) = run(false, false);
    let (declined, n_declined, t_declined) = run(true, true);
    let dev = exact.iter().zip(&dopri).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
    println!("Dormand-Prince: {dev:.1e} from the own step, {n_dopri} crossings, the last at {t_dopri:.15} s");
    assert!(dev < 1e-8);
    assert_eq!(n_dopri, 2);
    assert!((t_dopri - t_exact).abs() < 1e-9);
    // declined: the integrator's steps, bit for bit
    assert!(declined.iter().zip(&dopri).all(|(p, q)| p.to_bits() == q.to_bits()));
    assert_eq!((n_declined, t_declined.to_bits()), (n_dopri, t_dopri.to_bits()));
}
