//! The master's algorithms against small C FMUs written for the purpose
//! (tests/c_fmus: gain, lag, osc, damper), in scenarios built in temporary
//! directories: algebraic loops solved by fixed-point iteration (or refused),
//! fmi2Discard retried from saved states, and the energy-driven adaptive step.

mod common;

use harness_host::fmu::{FmiError, StepResult};
use harness_master::{Master, RunResult};
use harness_system::scenario::{Overrides, Scenario};
use std::path::{Path, PathBuf};

/// A scenario file in `dir` with this text, loaded.
fn scenario(dir: &Path, name: &str, text: &str) -> Scenario {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    Scenario::load(&path, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn run(s: &Scenario) -> Result<RunResult, String> {
    let mut m = Master::new(s).map_err(|e| e.to_string())?;
    m.run(|_| {}).map_err(|e| e.to_string())
}

/// The C unit `name` as an FMU in `dir`, its model description edited by `edit`.
fn fmu_in(name: &str, dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let xml = std::fs::read_to_string(common::c_fmus().join(format!("{name}.xml"))).unwrap();
    common::c_fmu(name, dir, &[], Some(&edit(xml)))
}

fn without_state(xml: String) -> String {
    let out = xml.replace("canGetAndSetFMUstate=\"true\"", "canGetAndSetFMUstate=\"false\"");
    assert_ne!(out, xml);
    out
}

// --- algebraic loops ------------------------------------------------------

const K1: f64 = 0.5;
const K2: f64 = -0.8;
const C1: f64 = 1.0;
const C2: f64 = 2.0;
const R1: f64 = 0.3;
const R2: f64 = -0.1;

fn gain_loop(dir: &Path, algorithm: &str, g2_fmu: &str, k2: f64) -> Scenario {
    fmu_in("gain", dir, |x| x);
    scenario(
        dir,
        &format!("loop_{}", algorithm.replace('-', "_")),
        &format!(
            r#"
description = "two gains in an algebraic loop"
connections = ["g1.y -> g2.u", "g2.y -> g1.u"]
record = ["g1.y", "g2.y"]
[experiment]
stop = 1.0
step = 0.1
algorithm = "{algorithm}"
[instances.g1]
fmu = "gain.fmu"
parameters = {{ k = {K1}, c = {C1}, r = {R1} }}
[instances.g2]
fmu = "{g2_fmu}"
parameters = {{ k = {k2}, c = {C2}, r = {R2} }}
"#
        ),
    )
}

#[test]
fn algebraic_loop_of_two_gains_is_solved_at_every_point() {
    let dir = tempfile::tempdir().unwrap();
    for algorithm in ["jacobi", "gauss-seidel"] {
        let s = gain_loop(dir.path(), algorithm, "gain.fmu", K2);
        let r = run(&s).unwrap();
        assert_eq!(r.loops.len(), 1, "{:?}", r.loops);
        let name = &r.loops[0];
        for v in ["g1.u", "g1.y", "g2.u", "g2.y"] {
            assert!(name.contains(v), "{name}");
        }
        let (y1, y2) = (r.column("g1.y").unwrap(), r.column("g2.y").unwrap());
        assert_eq!(r.times.len(), 11);
        let mut worst: f64 = 0.0;
        for (k, &t) in r.times.iter().enumerate() {
            let e1 = (K1 * (C2 + R2 * t) + C1 + R1 * t) / (1.0 - K1 * K2);
            let e2 = K2 * e1 + C2 + R2 * t;
            worst = worst.max((y1[k] - e1).abs()).max((y2[k] - e2).abs());
            assert!(
                (y1[k] - e1).abs() < 1e-9 && (y2[k] - e2).abs() < 1e-9,
                "{algorithm} t = {t}: y1 {} vs {e1}, y2 {} vs {e2}",
                y1[k],
                y2[k]
            );
        }
        // Solved at initialization and at every communication point (Gauss-Seidel:
        // also after the last member stepped).
        let per_point = if algorithm == "jacobi" { 1 } else { 2 };
        assert_eq!(r.loop_solves, 1 + 1 + per_point * r.steps, "{algorithm}");
        assert!(r.loop_max_iterations >= 2 && r.loop_max_iterations < 100);
        println!(
            "{algorithm}: loop {name}: {} solves, {} sweeps in all, at most {}; largest error {worst:e}",
            r.loop_solves, r.loop_iterations, r.loop_max_iterations
        );
    }
}

/// y = k u + c + r t in Rust, as gain.c computes it: a slave the master
/// couples without FMI (the `Slave` trait), to hold the master's loop
/// solving against the closed form with no FMU code involved.
#[derive(Clone)]
struct RustGain {
    name: String,
    /// u, y (unused: y is computed), k, c, r by value reference; then t.
    v: [f64; 5],
    t: f64,
}

impl RustGain {
    fn y(&self) -> f64 {
        self.v[2] * self.v[0] + self.v[3] + self.v[4] * self.t
    }
}

impl harness_master::Slave for RustGain {
    type State = RustGain;
    fn name(&self) -> &str {
        &self.name
    }
    fn setup_experiment(&mut self, _: Option<f64>, start: f64, _: Option<f64>) -> Result<(), FmiError> {
        self.t = start;
        Ok(())
    }
    fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        Ok(())
    }
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        Ok(())
    }
    fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> Result<(), FmiError> {
        for (o, &r) in out.iter_mut().zip(vr) {
            *o = if r == 1 { self.y() } else { self.v[r as usize] };
        }
        Ok(())
    }
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<(), FmiError> {
        for (&r, &x) in vr.iter().zip(values) {
            assert_ne!(r, 1, "the master sets the output y");
            self.v[r as usize] = x;
        }
        Ok(())
    }
    fn get_integer(&mut self, _: &[u32], _: &mut [i32]) -> Result<(), FmiError> {
        unreachable!("the gain has no Integer")
    }
    fn set_integer(&mut self, _: &[u32], _: &[i32]) -> Result<(), FmiError> {
        unreachable!("the gain has no Integer")
    }
    fn get_boolean(&mut self, _: &[u32], _: &mut [bool]) -> Result<(), FmiError> {
        unreachable!("the gain has no Boolean")
    }
    fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> Result<(), FmiError> {
        unreachable!("the gain has no Boolean")
    }
    fn set_string(&mut self, _: &[u32], _: &[&str]) -> Result<(), FmiError> {
        unreachable!("the gain has no String")
    }
    fn set_real_input_derivatives(&mut self, _: &[u32], _: &[i32], _: &[f64]) -> Result<(), FmiError> {
        unreachable!("canInterpolateInputs is false")
    }
    fn do_step(&mut self, t: f64, h: f64, _: bool) -> Result<StepResult, FmiError> {
        assert!((t - self.t).abs() < 1e-12, "stepped from {t}, the slave is at {}", self.t);
        self.t = t + h;
        Ok(StepResult::Ok)
    }
    fn get_state(&mut self) -> Result<RustGain, FmiError> {
        Ok(self.clone())
    }
    fn update_state(&mut self, state: &mut RustGain) -> Result<(), FmiError> {
        *state = self.clone();
        Ok(())
    }
    fn set_state(&mut self, state: &RustGain) -> Result<(), FmiError> {
        *self = state.clone();
        Ok(())
    }
    fn terminate(&mut self) -> Result<(), FmiError> {
        Ok(())
    }
}

/// The same loop, the gains Rust slaves instead of the C FMU's instances:
/// the master solves it to the closed form, and gives what it gives with
/// the FMUs.
#[test]
fn the_master_couples_slaves_that_are_not_fmus() {
    let dir = tempfile::tempdir().unwrap();
    for algorithm in ["jacobi", "gauss-seidel"] {
        let s = gain_loop(dir.path(), algorithm, "gain.fmu", K2);
        let slaves = ["g1", "g2"].map(|n| RustGain { name: n.into(), v: [0.0, 0.0, 1.0, 0.0, 0.0], t: 0.0 }).to_vec();
        let r = Master::with_slaves(&s, slaves).unwrap().run(|_| {}).unwrap();
        let (y1, y2) = (r.column("g1.y").unwrap(), r.column("g2.y").unwrap());
        assert_eq!(r.times.len(), 11, "{algorithm}");
        for (k, &t) in r.times.iter().enumerate() {
            let e1 = loop_y1(t);
            let e2 = K2 * e1 + C2 + R2 * t;
            assert!((y1[k] - e1).abs() < 1e-9 && (y2[k] - e2).abs() < 1e-9, "{algorithm} t = {t}: {} {}", y1[k], y2[k]);
        }
        let with_fmus = run(&s).unwrap();
        assert_eq!(r.loop_solves, with_fmus.loop_solves, "{algorithm}");
        for (a, b) in r.rows.iter().flatten().zip(with_fmus.rows.iter().flatten()) {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{algorithm}: {a} (Rust slaves) vs {b} (FMUs)");
        }
    }
}

/// The system layer reads descriptions only, and `with_slaves` loads no
/// binary: a scenario of an FMU archive with no binary in it at all runs
/// with Rust slaves, while `Master::new` on it names the missing binary.
#[test]
fn a_scenario_of_descriptions_runs_with_slaves_and_no_binary() {
    let dir = tempfile::tempdir().unwrap();
    let xml = std::fs::read_to_string(common::c_fmus().join("gain.xml")).unwrap();
    common::zip(&dir.path().join("gain.fmu"), &[("modelDescription.xml", xml.into_bytes())]);
    let s = scenario(
        dir.path(),
        "described",
        &format!(
            r#"
connections = ["g1.y -> g2.u", "g2.y -> g1.u"]
record = ["g1.y"]
[experiment]
stop = 0.5
step = 0.1
[instances.g1]
fmu = "gain.fmu"
parameters = {{ k = {K1}, c = {C1}, r = {R1} }}
[instances.g2]
fmu = "gain.fmu"
parameters = {{ k = {K2}, c = {C2}, r = {R2} }}
"#
        ),
    );
    let slaves = ["g1", "g2"].map(|n| RustGain { name: n.into(), v: [0.0, 0.0, 1.0, 0.0, 0.0], t: 0.0 }).to_vec();
    let r = Master::with_slaves(&s, slaves).unwrap().run(|_| {}).unwrap();
    let y1 = r.column("g1.y").unwrap();
    for (k, &t) in r.times.iter().enumerate() {
        assert!((y1[k] - loop_y1(t)).abs() < 1e-9, "t = {t}: {} vs {}", y1[k], loop_y1(t));
    }
    let e = Master::new(&s).err().expect("no binary to load").to_string();
    assert!(e.contains("instances.g1.fmu") && e.contains("no binaries/linux64/gain.so"), "{e}");
}

/// The loop's y1 in closed form.
fn loop_y1(t: f64) -> f64 {
    (K1 * (C2 + R2 * t) + C1 + R1 * t) / (1.0 - K1 * K2)
}

#[test]
fn an_instance_after_a_loop_reads_the_solved_loop() {
    // A lag fed by the loop: Jacobi holds y1(t) over each step, Gauss-Seidel
    // the solved y1(t+h) (the loop members publish only once solved).
    let dir = tempfile::tempdir().unwrap();
    fmu_in("gain", dir.path(), |x| x);
    fmu_in("lag", dir.path(), |x| x);
    for algorithm in ["jacobi", "gauss-seidel"] {
        let s = scenario(
            dir.path(),
            &format!("after_{}", algorithm.replace('-', "_")),
            &format!(
                r#"
connections = ["g1.y -> g2.u", "g2.y -> g1.u", "g1.y -> lag.u"]
record = ["lag.x", "g1.y"]
[experiment]
stop = 1.0
step = 0.1
algorithm = "{algorithm}"
[instances.g1]
fmu = "gain.fmu"
parameters = {{ k = {K1}, c = {C1}, r = {R1} }}
[instances.g2]
fmu = "gain.fmu"
parameters = {{ k = {K2}, c = {C2}, r = {R2} }}
[instances.lag]
fmu = "lag.fmu"
parameters = {{ tau = 0.3, x0 = 0.0, h_int = 0.01 }}
"#
            ),
        );
        let r = run(&s).unwrap();
        assert_eq!(r.order, ["g1", "g2", "lag"]);
        let x = r.column("lag.x").unwrap();
        let mut expected = 0.0;
        for (k, &t) in r.times.iter().enumerate() {
            assert!((x[k] - expected).abs() < 1e-9, "{algorithm} t = {t}: lag.x {} vs {expected}", x[k]);
            let u = if algorithm == "jacobi" { loop_y1(t) } else { loop_y1(t + 0.1) };
            for _ in 0..10 {
                expected += 0.01 * (u - expected) / 0.3;
            }
        }
    }
}

#[test]
fn algebraic_loop_with_a_stateless_fmu_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    fmu_in("gain", &dir.path().join("nostate"), without_state);
    let s = gain_loop(dir.path(), "jacobi", "nostate/gain.fmu", K2);
    let err = run(&s).unwrap_err();
    println!("{err}");
    assert!(err.contains("algebraic loop: g1."), "{err}");
    assert!(err.contains("and g2 (") && err.contains("canGetAndSetFMUstate"), "{err}");
    assert!(!err.contains("and g1 ("), "{err}");
}

#[test]
fn algebraic_loop_that_diverges_stops_naming_it_and_the_change() {
    let dir = tempfile::tempdir().unwrap();
    // Loop gain k1 k2 = -1.5: the fixed point exists but iteration diverges.
    let s = gain_loop(dir.path(), "gauss-seidel", "gain.fmu", -3.0);
    let err = run(&s).unwrap_err();
    println!("{err}");
    assert!(err.contains("algebraic loop g1.") && err.contains("did not converge at t = 0 s in 100"), "{err}");
    assert!(err.contains(".y changed by"), "{err}");
}

#[test]
fn no_loop_no_loop_work() {
    let dir = tempfile::tempdir().unwrap();
    fmu_in("gain", dir.path(), |x| x);
    fmu_in("lag", dir.path(), |x| x);
    let s = scenario(
        dir.path(),
        "chain",
        r#"
connections = ["a.y -> b.u"]
record = ["b.x"]
[experiment]
stop = 0.5
step = 0.1
[instances.a]
fmu = "gain.fmu"
parameters = { k = 0.0, c = 1.0 }
[instances.b]
fmu = "lag.fmu"
"#,
    );
    assert!(harness_master::find_algebraic_loop(&s).is_none());
    let r = run(&s).unwrap();
    assert!(r.loops.is_empty());
    assert_eq!((r.loop_solves, r.loop_iterations), (0, 0));
}

// --- fmi2Discard ----------------------------------------------------------

const TAU: f64 = 0.5;
const H_INT: f64 = 0.005;
const H_MAX: f64 = 0.03;

fn lag_scenario(dir: &Path, name: &str, lag_fmu: &str, step: f64, algorithm: &str) -> Scenario {
    lag_scenario_with(dir, name, lag_fmu, step, algorithm, &format!("h_int = {H_INT}, h_max = {H_MAX}"))
}

/// A constant source into the lag, whose parameters besides tau and x0 are
/// `lag_parameters` (TOML keys).
fn lag_scenario_with(
    dir: &Path,
    name: &str,
    lag_fmu: &str,
    step: f64,
    algorithm: &str,
    lag_parameters: &str,
) -> Scenario {
    fmu_in("gain", dir, |x| x);
    scenario(
        dir,
        name,
        &format!(
            r#"
description = "a constant source into a lag that discards steps above h_max"
connections = ["src.y -> lag.u"]
record = ["lag.x"]
[experiment]
stop = 1.2
step = {step}
algorithm = "{algorithm}"
[instances.src]
fmu = "gain.fmu"
parameters = {{ k = 0.0, c = 1.0 }}
[instances.lag]
fmu = "{lag_fmu}"
parameters = {{ tau = {TAU}, x0 = 0.0, {lag_parameters} }}
"#
        ),
    )
}

/// Explicit Euler of x' = (1 - x) / tau from 0 with steps of h_int, at t.
fn lag_closed_form(t: f64) -> f64 {
    let m = (t / H_INT).round() as i32;
    1.0 - (1.0 - H_INT / TAU).powi(m)
}

#[test]
fn discarded_steps_are_retried_from_saved_states() {
    let dir = tempfile::tempdir().unwrap();
    fmu_in("lag", dir.path(), |x| x);
    for algorithm in ["gauss-seidel", "jacobi"] {
        let s = lag_scenario(dir.path(), &format!("big_{}", algorithm.replace('-', "_")), "lag.fmu", 0.1, algorithm);
        let big = run(&s).unwrap();
        let s =
            lag_scenario(dir.path(), &format!("direct_{}", algorithm.replace('-', "_")), "lag.fmu", H_MAX, algorithm);
        let direct = run(&s).unwrap();
        // 0.1 and 0.05 are refused, 0.025 is taken from then on.
        assert_eq!(big.retried, 2, "{algorithm}");
        assert_eq!(direct.retried, 0);
        assert_eq!(big.steps, 48);
        assert_eq!(direct.steps, 40);
        let (xb, xd) = (big.column("lag.x").unwrap(), direct.column("lag.x").unwrap());
        let mut common_points = 0;
        for (k, &t) in big.times.iter().enumerate() {
            let closed = lag_closed_form(t);
            assert!((xb[k] - closed).abs() < 1e-12, "{algorithm} t = {t}: {} vs closed form {closed}", xb[k]);
            if let Some(j) = direct.times.iter().position(|&u| (u - t).abs() < 1e-9) {
                assert!(
                    (xb[k] - xd[j]).abs() < 1e-13,
                    "{algorithm} t = {t}: {} (retried) vs {} (at h_max)",
                    xb[k],
                    xd[j]
                );
                common_points += 1;
            }
        }
        for (j, &t) in direct.times.iter().enumerate() {
            assert!((xd[j] - lag_closed_form(t)).abs() < 1e-12, "t = {t}");
        }
        assert_eq!(common_points, 9, "t = 0, 0.15, ..., 1.2");
        println!(
            "{algorithm}: {} steps, {} retried; x(1.2) = {} (closed form {})",
            big.steps,
            big.retried,
            xb[xb.len() - 1],
            lag_closed_form(1.2)
        );
    }
}

/// A discard long after the last checkpoint (the master saves the states
/// every 32 fixed steps, not before each): the steps since the checkpoint
/// are repeated from the restored states, then the refused one is retried.
/// Steps of 0.01 s are accepted up to t_strict = 0.5 s (the 51st step is the
/// first refused, 18 steps after the checkpoint at 0.32 s); from there 0.01
/// and 0.005 are refused and 0.0025 is taken. With the internal Euler step
/// h_int = 0.0025 the lag is the same explicit Euler throughout, so x at
/// every point is its closed form: a checkpoint restored without the
/// repeated steps would leave x 18 steps behind.
#[test]
fn a_step_discarded_after_a_checkpoint_is_retried_after_repeating_the_steps_since() {
    const H_INT: f64 = 0.0025;
    let dir = tempfile::tempdir().unwrap();
    fmu_in("lag", dir.path(), |x| x);
    for algorithm in ["gauss-seidel", "jacobi"] {
        let s = lag_scenario_with(
            dir.path(),
            &format!("late_{}", algorithm.replace('-', "_")),
            "lag.fmu",
            0.01,
            algorithm,
            &format!("h_int = {H_INT}, h_max = 0.003, t_strict = 0.5"),
        );
        let r = run(&s).unwrap();
        assert_eq!(r.retried, 2, "{algorithm}");
        assert_eq!(r.steps, 50 + 280, "{algorithm}: 50 steps of 0.01 s, then 280 of 0.0025 s");
        let x = r.column("lag.x").unwrap();
        assert!(r.times.windows(2).all(|w| w[1] > w[0]), "{algorithm}: every time once, in order");
        for (k, &t) in r.times.iter().enumerate() {
            let closed = 1.0 - (1.0 - H_INT / TAU).powi((t / H_INT).round() as i32);
            assert!((x[k] - closed).abs() < 1e-12, "{algorithm} t = {t}: {} vs closed form {closed}", x[k]);
        }
    }
}

#[test]
fn discarded_step_without_state_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    fmu_in("lag", &dir.path().join("nostate"), without_state);
    let s = lag_scenario(dir.path(), "nostate", "nostate/lag.fmu", 0.1, "gauss-seidel");
    let err = run(&s).unwrap_err();
    println!("{err}");
    assert!(err.contains("lag returned fmi2Discard for the step from t = 0 s of 0.1 s"), "{err}");
    assert!(err.contains("lag cannot restore its state (canGetAndSetFMUstate"), "{err}");
    assert!(!err.contains("src"), "src can restore its state: {err}");
}

// --- adaptive macro step --------------------------------------------------

const STIFFNESS: f64 = 39.478_417_604_357_43; // (2 pi)^2: 1 Hz with m = 1
const X0: f64 = 1.0;

fn oscillator(dir: &Path, name: &str, algorithm: &str, step: f64) -> Scenario {
    oscillator_tol(dir, name, algorithm, step, 1e-2)
}

fn oscillator_tol(dir: &Path, name: &str, algorithm: &str, step: f64, tol: f64) -> Scenario {
    fmu_in("osc", dir, |x| x);
    fmu_in("damper", dir, |x| x);
    scenario(
        dir,
        name,
        &format!(
            r#"
description = "a mass-spring oscillator and a Maxwell damper across a power bond"
connections = ["osc.v -> damper.v", "damper.F -> osc.F"]
record = ["osc.x", "osc.v", "damper.F"]
[experiment]
stop = 5.0
step = {step}
algorithm = "{algorithm}"
energy_tolerance = {tol}
max_step = 0.1
[instances.osc]
fmu = "osc.fmu"
parameters = {{ m = 1.0, k = {STIFFNESS}, x0 = {X0}, h_int = 1e-4 }}
ledger = {{ injected = ["E_in"], stored = ["E_st"] }}
[instances.damper]
fmu = "damper.fmu"
parameters = {{ d = 1.0, kd = 50.0, h_int = 1e-4 }}
ledger = {{ injected = ["E_in"], stored = ["E_st"], dissipated = ["E_dis"] }}
[[bonds]]
name = "mount"
a = {{ effort = "osc.F", flow = "osc.v" }}
b = {{ effort = "damper.F", flow = "damper.v", sign = -1.0 }}
"#
        ),
    )
}

fn defect(r: &RunResult) -> (f64, f64) {
    let (_, a, b, carried) = &r.bond_energy[0];
    (a + b, *carried)
}

fn assert_ledgers_close(r: &RunResult, what: &str) {
    let stored0 = 0.5 * STIFFNESS * X0 * X0;
    for (name, injected, stored, dissipated) in &r.ledger {
        let s0 = if name == "osc" { stored0 } else { 0.0 };
        let residual = injected - (stored - s0) - dissipated;
        println!("{what}: ledger {name}: injected {injected:.9}, stored {stored:.9} (from {s0:.6}), dissipated {dissipated:.9}, residual {residual:e}");
        assert!(residual.abs() < 1e-9 * stored0, "{what}: ledger of {name} does not close: {residual:e}");
    }
    assert_eq!(r.ledger.len(), 2);
}

#[test]
fn adaptive_step_reduces_the_energy_defect_of_the_bond() {
    let dir = tempfile::tempdir().unwrap();
    let adaptive = run(&oscillator(dir.path(), "adaptive", "adaptive", 0.1)).unwrap();
    assert!(adaptive.rejected > 0, "the first step of 0.1 s is too large: {} rejected", adaptive.rejected);
    assert!(adaptive.steps > 10);
    assert_eq!(adaptive.times.len() as u64, adaptive.steps + 1, "a rejected step is not recorded");
    // The step sizes vary.
    let hs: Vec<f64> = adaptive.times.windows(2).map(|w| w[1] - w[0]).collect();
    let (h_lo, h_hi) = hs.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &h| (lo.min(h), hi.max(h)));
    assert!((adaptive.times.last().unwrap() - 5.0).abs() < 1e-9);
    assert_ledgers_close(&adaptive, "adaptive");

    // The fixed step with as many steps.
    let n = adaptive.steps;
    let fixed = run(&oscillator(dir.path(), "fixed", "gauss-seidel", 5.0 / n as f64)).unwrap();
    assert_eq!(fixed.steps, n);
    assert_eq!((fixed.rejected, fixed.retried), (0, 0));
    assert_ledgers_close(&fixed, "fixed");

    // The defect the adaptive step bounds: the sum of each step's |defect|.
    // (The signed total cancels: with Gauss-Seidel and held inputs a step's
    // defect is h/2 (P(t) - P(t+h)), which telescopes at a fixed step.)
    let ((da, ca), (df, cf)) = (defect(&adaptive), defect(&fixed));
    let (aa, af) = (adaptive.bond_defect_abs[0], fixed.bond_defect_abs[0]);
    println!(
        "adaptive: {} steps ({} rejected), h in [{h_lo:.5}, {h_hi:.5}] s: sum of |step defects| {aa:e} J ({:e} of {ca:.6} J carried), signed total {da:e} J",
        adaptive.steps,
        adaptive.rejected,
        aa / ca
    );
    println!(
        "fixed h = {:.5} s, {} steps: sum of |step defects| {af:e} J ({:e} of {cf:.6} J carried), signed total {df:e} J",
        5.0 / n as f64,
        fixed.steps,
        af / cf
    );
    assert!(aa < 0.9 * af, "adaptive defect {aa:e} J is not clearly below the fixed step's {af:e} J");
    assert!(h_hi > 5.0 * h_lo, "the step did not adapt: [{h_lo}, {h_hi}]");
}

/// The defects at several tolerances (run with --ignored --nocapture).
#[test]
#[ignore]
fn adaptive_defects_table() {
    let dir = tempfile::tempdir().unwrap();
    for tol in [3e-2, 1e-2, 3e-3, 1e-3] {
        let a = run(&oscillator_tol(dir.path(), "a", "adaptive", 0.1, tol)).unwrap();
        let f = run(&oscillator_tol(dir.path(), "f", "gauss-seidel", 5.0 / a.steps as f64, tol)).unwrap();
        let j = run(&oscillator_tol(dir.path(), "j", "jacobi", 5.0 / a.steps as f64, tol)).unwrap();
        println!("tol {tol:e}: adaptive {} steps {} rejected: signed {:e} abs {:e} | fixed GS signed {:e} abs {:e} | fixed Jacobi signed {:e} abs {:e}",
            a.steps, a.rejected, defect(&a).0, a.bond_defect_abs[0], defect(&f).0, f.bond_defect_abs[0], defect(&j).0, j.bond_defect_abs[0]);
    }
}
