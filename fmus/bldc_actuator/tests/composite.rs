//! bldc_actuator inside the in-process composite (the harness's reference
//! and, through the FMI, the one-ODE master: Model Exchange), where the
//! outputs are computed at every evaluation, at the same (t, x) as the event
//! indicators, and the travel changes continuously. The drive's latched
//! commutation sector must follow the electrical angle as it does in
//! Co-Simulation: the force tracks the command, and the sector is the
//! angle's, against the sine's own sector crossings, which the unit does not
//! compute.

use bldc_actuator::Bldc;
use fmu_builder::composite::{Composed, Composite, Link, Unit};
use fmu_builder::{Declarations, Method, Model, ModelError, ModelInfo, Real, Runner, Values, Var};
use model_description::BaseType;
use std::f64::consts::PI;

const P: f64 = 3.0;
const RE: f64 = 0.045;
/// Travel amplitude and frequency: the electrical angle swings
/// +-P A / RE = +-76 degrees, across the sector bounds at +-30 degrees.
const A: f64 = 0.02;
const FREQ: f64 = 1.7;
const F_CMD: f64 = 30.0;

fn omega() -> f64 {
    2.0 * PI * FREQ
}

/// The travel A sin(wt) and its rate, as a unit without states.
#[derive(Clone)]
struct Lever {
    x: Real,
    xd: Real,
}

impl Model for Lever {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "lever",
            description: "Test source: travel = A sin(2 pi 1.7 t)",
            version: "1",
            documentation: "# lever\nA test source.",
            method: Method::DormandPrince,
            rel_tol: 1e-8,
            abs_tol: 1e-12,
            stop_time: 1.0,
            step_size: 1e-3,
            max_output_derivative_order: 0,
        }
    }
    fn declare(d: &mut Declarations) -> Self {
        let x = d.add(Var::output("x", "m", "Travel"));
        let xd = d.add(Var::output("xd", "m/s", "Travel rate"));
        Lever { x, xd }
    }
    fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
        Ok(())
    }
    fn outputs(&self, t: f64, _x: &[f64], v: &mut Values) {
        v[self.x] = A * (omega() * t).sin();
        v[self.xd] = A * omega() * (omega() * t).cos();
    }
}

fn vr(u: &dyn Unit, name: &str) -> u32 {
    u.variable(name).unwrap_or_else(|| panic!("no variable {name}")).1
}

/// The sector that holds the electrical angle P travel / RE.
fn sector_of(travel: f64) -> i32 {
    ((P * travel / RE - PI / 6.0) / (PI / 3.0)).floor() as i32
}

/// Motoring at F_CMD for one period of the travel in the composite:
/// (mean f_act, samples whose sector is not the angle's, samples, sector
/// changes seen, bound crossings of the sine).
fn composite_run() -> (f64, usize, usize, usize, usize) {
    let mut src: Box<dyn Unit> = Box::new(Composed::<Lever>::new());
    let mut m: Box<dyn Unit> = Box::new(Composed::<Bldc>::new());
    m.set_boolean(vr(m.as_ref(), "motoring"), true).unwrap();
    m.set_real(vr(m.as_ref(), "f_cmd"), F_CMD).unwrap();
    src.initialize(0.0).unwrap();
    m.initialize(0.0).unwrap();
    let links = vec![
        Link { from: 0, to: 1, ty: BaseType::Real, from_vr: vr(src.as_ref(), "x"), to_vr: vr(m.as_ref(), "travel") },
        Link {
            from: 0,
            to: 1,
            ty: BaseType::Real,
            from_vr: vr(src.as_ref(), "xd"),
            to_vr: vr(m.as_ref(), "travel_dot"),
        },
    ];
    let mut c = Composite::new(vec![src, m], links, &[0, 1]);
    let mut x = c.initial_state();
    let mut integrator = c.integrator();
    let mut t = 0.0;
    c.evaluate(0.0, &x);
    let (f_act, sector) = (vr(c.units[1].as_ref(), "f_act"), vr(c.units[1].as_ref(), "sector"));
    let h = 1e-3;
    let n = (1.0 / FREQ / h).round() as usize;
    let (mut sum, mut wrong, mut changes, mut crossings) = (0.0, 0, 0, 0);
    let mut last = c.units[1].integer(sector);
    for k in 1..=n {
        c.advance(&mut integrator, &mut t, &mut x, k as f64 * h).unwrap();
        let travel = A * (omega() * t).sin();
        let s = c.units[1].integer(sector);
        if s != sector_of(travel) {
            wrong += 1;
        }
        if s != last {
            changes += 1;
            last = s;
        }
        let before = A * (omega() * (t - h)).sin();
        crossings += (sector_of(travel) - sector_of(before)).unsigned_abs() as usize;
        sum += c.units[1].real(f_act);
    }
    (sum / n as f64, wrong, n, changes, crossings)
}

/// The same in Co-Simulation, the travel interpolated over each step.
fn cosim_mean() -> f64 {
    let mut r = Runner::<Bldc>::new();
    r.init(0.0).unwrap();
    r.set_bool("motoring", true).unwrap();
    r.set("f_cmd", F_CMD).unwrap();
    let h = 1e-3;
    let n = (1.0 / FREQ / h).round() as usize;
    let mut sum = 0.0;
    for k in 0..n {
        let t = k as f64 * h;
        let w = omega();
        r.set("travel", A * (w * t).sin()).unwrap();
        r.set("travel_dot", A * w * (w * t).cos()).unwrap();
        r.set_input_derivative("travel", A * w * (w * t).cos()).unwrap();
        r.set_input_derivative("travel_dot", -A * w * w * (w * t).sin()).unwrap();
        r.step(h).unwrap();
        sum += r.get("f_act").unwrap();
    }
    sum / n as f64
}

/// Before the fix `outputs` wrote t_comm = t at every evaluation: the
/// sector indicator, `t_comm + 1e-12 - t` once the angle has left the
/// sector, sat at +1e-12 and never crossed. The sector stayed the initial
/// one; out of it the block commutation fed the wrong phases.
#[test]
fn the_commutation_follows_the_angle_in_the_composite() {
    let (mean, wrong, n, changes, crossings) = composite_run();
    let cs = cosim_mean();
    println!(
        "composite: mean f_act {mean:.5} N (command {F_CMD} N, Co-Simulation {cs:.5} N), sector not the angle's at {wrong} of {n} points, {changes} sector changes for {crossings} bound crossings"
    );
    assert!(crossings >= 4, "the travel crosses the sector bounds");
    assert_eq!(changes, crossings, "a sector change for each crossing of a bound");
    assert_eq!(wrong, 0, "the latched sector is the angle's");
    // The force tracks the command but for the short dips at each commutation.
    assert!((mean / F_CMD - 1.0).abs() < 0.01, "mean force {mean} N for {F_CMD} N");
    assert!((mean / cs - 1.0).abs() < 1e-3, "composite {mean} N, Co-Simulation {cs} N");
}
