//! What the master asks of each instance per macro step, counted on Rust
//! slaves that log every call (the `Slave` trait; the scenario's
//! descriptions are those of tests/c_fmus/gain.xml, with
//! canInterpolateInputs): one get per instance for its outputs and observed
//! values together, an output read after the step only where someone reads
//! it before the feedthrough propagation publishes it again, a Real input
//! the propagation already set not set again before its slopes; and, at
//! every step, the values each slave holds against the chain's closed form.

mod common;

use harness_host::fmu::{FmiError, StepResult};
use harness_master::{Master, RunResult};
use harness_system::scenario::{Overrides, Scenario};
use std::path::Path;
use std::sync::{Arc, Mutex};

/// y = k u + c + r t for each gain; g1 -> g2 -> g3, g1's u unconnected (0).
const K: [f64; 3] = [1.0, -0.8, 1.5];
const C: [f64; 3] = [0.25, 2.0, -1.0];
const R: [f64; 3] = [0.3, -0.1, 0.7];
const STEP: f64 = 0.1;

/// The chain's outputs at t in closed form.
fn y(t: f64) -> [f64; 3] {
    let y1 = C[0] + R[0] * t;
    let y2 = K[1] * y1 + C[1] + R[1] * t;
    [y1, y2, K[2] * y2 + C[2] + R[2] * t]
}

/// Their rates (the chain is linear in t).
fn y_dot() -> [f64; 3] {
    let d1 = R[0];
    let d2 = K[1] * d1 + R[1];
    [d1, d2, K[2] * d2 + R[2]]
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Call {
    Get,
    Set,
    Slopes,
    /// fmi2DoStep from t, with the input's value and slope the slave holds.
    Step {
        t: f64,
        u: f64,
        slope: f64,
    },
}

#[derive(Clone)]
struct Held {
    /// u, y (computed), k, c, r by value reference.
    v: [f64; 5],
    /// u's slope, from `t_u`, the time u was set: over a step the probe
    /// interpolates its input, as an FMU that can interpolate inputs.
    slope: f64,
    t_u: f64,
    t: f64,
}

/// A gain that logs its calls; discards the first attempt of the step from
/// `discard_from`, if given.
struct Probe {
    name: String,
    s: Held,
    log: Arc<Mutex<Vec<Call>>>,
    discard_from: Option<f64>,
}

impl harness_master::Slave for Probe {
    type State = Held;
    fn name(&self) -> &str {
        &self.name
    }
    fn setup_experiment(&mut self, _: Option<f64>, start: f64, _: Option<f64>) -> Result<(), FmiError> {
        self.s.t = start;
        Ok(())
    }
    fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        Ok(())
    }
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        Ok(())
    }
    fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> Result<(), FmiError> {
        self.log.lock().unwrap().push(Call::Get);
        let (v, t) = (&self.s.v, self.s.t);
        let u = v[0] + self.s.slope * (t - self.s.t_u);
        for (o, &r) in out.iter_mut().zip(vr) {
            *o = if r == 1 { v[2] * u + v[3] + v[4] * t } else { v[r as usize] };
        }
        Ok(())
    }
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<(), FmiError> {
        self.log.lock().unwrap().push(Call::Set);
        for (&r, &x) in vr.iter().zip(values) {
            assert_ne!(r, 1, "the master sets the output y");
            self.s.v[r as usize] = x;
            if r == 0 {
                // A set input holds its value: its slope is 0 until one is given.
                self.s.slope = 0.0;
                self.s.t_u = self.s.t;
            }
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
    fn set_real_input_derivatives(&mut self, vr: &[u32], order: &[i32], values: &[f64]) -> Result<(), FmiError> {
        self.log.lock().unwrap().push(Call::Slopes);
        assert_eq!((vr, order), (&[0][..], &[1][..]), "{}: the slope of u, first order", self.name);
        self.s.slope = values[0];
        self.s.t_u = self.s.t;
        Ok(())
    }
    fn do_step(&mut self, t: f64, h: f64, _: bool) -> Result<StepResult, FmiError> {
        assert!((t - self.s.t).abs() < 1e-12, "stepped from {t}, the slave is at {}", self.s.t);
        self.log.lock().unwrap().push(Call::Step { t, u: self.s.v[0], slope: self.s.slope });
        if self.discard_from.is_some_and(|d| (t - d).abs() < 1e-9) {
            self.discard_from = None;
            return Ok(StepResult::Discard);
        }
        self.s.t = t + h;
        Ok(StepResult::Ok)
    }
    fn get_state(&mut self) -> Result<Held, FmiError> {
        Ok(self.s.clone())
    }
    fn update_state(&mut self, state: &mut Held) -> Result<(), FmiError> {
        *state = self.s.clone();
        Ok(())
    }
    fn set_state(&mut self, state: &Held) -> Result<(), FmiError> {
        self.s = state.clone();
        Ok(())
    }
    fn terminate(&mut self) -> Result<(), FmiError> {
        Ok(())
    }
}

/// The chain's scenario with `algorithm`, the gain's description able to
/// interpolate inputs (no binary: the slaves are Rust).
fn chain(dir: &Path, algorithm: &str) -> Scenario {
    let xml = std::fs::read_to_string(common::c_fmus().join("gain.xml")).unwrap();
    let xml_interpolating = xml.replace("canInterpolateInputs=\"false\"", "canInterpolateInputs=\"true\"");
    assert_ne!(xml, xml_interpolating);
    common::zip(&dir.join("gain.fmu"), &[("modelDescription.xml", xml_interpolating.into_bytes())]);
    let instances: String = (0..3)
        .map(|i| {
            format!(
                "[instances.g{}]\nfmu = \"gain.fmu\"\nparameters = {{ k = {}, c = {}, r = {} }}\n",
                i + 1,
                K[i],
                C[i],
                R[i]
            )
        })
        .collect();
    let text = format!(
        "connections = [\"g1.y -> g2.u\", \"g2.y -> g3.u\"]\nrecord = [\"g1.y\", \"g2.y\", \"g3.y\"]\n\
         [experiment]\nstop = 1.0\nstep = {STEP}\nalgorithm = \"{algorithm}\"\n{instances}"
    );
    let path = dir.join(format!("chain_{}.toml", algorithm.replace('-', "_")));
    std::fs::write(&path, text).unwrap();
    Scenario::load(&path, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs the chain on probes (g3 discarding the step from `discard_from`);
/// the result and each probe's calls.
fn run_chain(s: &Scenario, discard_from: Option<f64>) -> (RunResult, Vec<Vec<Call>>) {
    let logs: Vec<Arc<Mutex<Vec<Call>>>> = (0..3).map(|_| Arc::default()).collect();
    let slaves = (0..3)
        .map(|i| Probe {
            name: format!("g{}", i + 1),
            s: Held { v: [0.0, 0.0, 1.0, 0.0, 0.0], slope: 0.0, t_u: 0.0, t: 0.0 },
            log: logs[i].clone(),
            discard_from: if i == 2 { discard_from } else { None },
        })
        .collect();
    let r = Master::with_slaves(s, slaves).unwrap().run(|_| {}).unwrap();
    (r, logs.iter().map(|l| l.lock().unwrap().clone()).collect())
}

/// Every recorded row, and what each probe held at each of its steps,
/// against the closed form: the inputs at the step's start, and the slopes
/// (from the step before in Jacobi, from its source's new value in
/// Gauss-Seidel) the rates of their sources.
fn check_values(what: &str, r: &RunResult, logs: &[Vec<Call>], jacobi: bool) {
    for (row, &t) in r.rows.iter().zip(&r.times) {
        let e = y(t);
        for j in 0..3 {
            assert!((row[j] - e[j]).abs() < 1e-12, "{what} t = {t}: g{}.y {} vs {}", j + 1, row[j], e[j]);
        }
    }
    for (i, log) in logs.iter().enumerate().skip(1) {
        let steps: Vec<(f64, f64, f64)> = log
            .iter()
            .filter_map(|c| if let Call::Step { t, u, slope } = *c { Some((t, u, slope)) } else { None })
            .collect();
        assert!(steps.len() >= r.steps as usize, "{what}: g{} took {} steps", i + 1, steps.len());
        for &(t, u, slope) in &steps {
            let (source, rate) = (y(t)[i - 1], y_dot()[i - 1]);
            assert!((u - source).abs() < 1e-12, "{what}: g{} stepped from t = {t} with u = {u}, not {source}", i + 1);
            let expected = if jacobi && t < 1e-9 { 0.0 } else { rate };
            assert!((slope - expected).abs() < 1e-9, "{what}: g{} at t = {t}: slope {slope}, not {expected}", i + 1);
        }
    }
}

/// Gets, sets and slopes a probe was asked between its steps, per step,
/// after the first two steps and before the last (initialization, the first
/// step without a slope, the end apart).
fn calls_per_step(log: &[Call]) -> Vec<(usize, usize, usize)> {
    let mut segments = Vec::new();
    let mut now = (0, 0, 0);
    for c in log {
        match c {
            Call::Get => now.0 += 1,
            Call::Set => now.1 += 1,
            Call::Slopes => now.2 += 1,
            Call::Step { .. } => segments.push(std::mem::take(&mut now)),
        }
    }
    segments[2..].to_vec()
}

#[test]
fn each_instance_is_read_once_a_step_and_set_once_where_its_inputs_changed() {
    let dir = tempfile::tempdir().unwrap();
    // (gets, sets, slopes) per step of g1, g2, g3.
    for (algorithm, expected) in [
        // g2's outputs after its step are read by no one before the
        // propagation publishes them again: not read then.
        ("jacobi", [(1, 0, 0), (1, 1, 1), (1, 1, 1)]),
        // g3 steps after g2 and takes g2's new output: read after the step.
        ("gauss-seidel", [(1, 0, 0), (2, 1, 1), (1, 1, 1)]),
    ] {
        let s = chain(dir.path(), algorithm);
        let (r, logs) = run_chain(&s, None);
        assert_eq!(r.steps, 10, "{algorithm}");
        check_values(algorithm, &r, &logs, algorithm == "jacobi");
        for (i, log) in logs.iter().enumerate() {
            let per_step = calls_per_step(log);
            assert_eq!(per_step.len(), 8, "{algorithm} g{}", i + 1);
            for (k, &calls) in per_step.iter().enumerate() {
                assert_eq!(
                    calls,
                    expected[i],
                    "{algorithm}: g{} between steps {} and {} (gets, sets, slopes)",
                    i + 1,
                    k + 2,
                    k + 3
                );
            }
        }
    }
}

/// A discarded step restores every probe to the checkpoint and repeats the
/// steps since: the restored probes hold the checkpoint's inputs, which the
/// master sets again (it does not take them for the ones it set last), so
/// that every repeated and halved step starts from the closed form.
#[test]
fn inputs_are_set_again_after_a_rollback() {
    let dir = tempfile::tempdir().unwrap();
    for algorithm in ["jacobi", "gauss-seidel"] {
        let s = chain(dir.path(), algorithm);
        let (r, logs) = run_chain(&s, Some(0.5));
        assert_eq!(r.retried, 1, "{algorithm}");
        assert_eq!(r.steps, 5 + 10, "{algorithm}: five steps of 0.1 s, then ten of 0.05 s");
        check_values(&format!("{algorithm}, rolled back"), &r, &logs, algorithm == "jacobi");
        let restarted = logs[2].iter().filter(|c| matches!(c, Call::Step { t, .. } if t.abs() < 1e-12)).count();
        assert_eq!(restarted, 2, "{algorithm}: g3 stepped from t = 0 at the start and after the restore");
    }
}
