//! The experiment of a scenario: the algorithm, the times and their checks.

use super::{err, ScenarioError};
use serde::Deserialize;
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    GaussSeidel,
    Jacobi,
    Adaptive,
    /// Every instance as Model Exchange, their continuous states in one ODE
    /// integrated by the master (harness-master's `one_ode.rs`): no
    /// communication step inside, the step is the recording grid.
    OneOde,
}

impl Algorithm {
    /// The names a scenario file and the command line give them.
    pub const NAMES: [&str; 4] = ["gauss-seidel", "jacobi", "adaptive", "one-ode"];
}

/// A name that is none of [`Algorithm::NAMES`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("'{0}' is not an algorithm (one of {names})", names = Algorithm::NAMES.join(", "))]
pub struct UnknownAlgorithm(pub String);

impl std::str::FromStr for Algorithm {
    type Err = UnknownAlgorithm;
    fn from_str(s: &str) -> Result<Algorithm, UnknownAlgorithm> {
        match s {
            "gauss-seidel" => Ok(Algorithm::GaussSeidel),
            "jacobi" => Ok(Algorithm::Jacobi),
            "adaptive" => Ok(Algorithm::Adaptive),
            "one-ode" => Ok(Algorithm::OneOde),
            _ => Err(UnknownAlgorithm(s.to_string())),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    #[serde(default)]
    pub start: f64,
    pub stop: f64,
    /// Communication step [s] (the initial one for `adaptive`).
    pub step: f64,
    #[serde(default = "default_algorithm")]
    pub algorithm: Algorithm,
    /// Jacobi: step the instances on several threads.
    #[serde(default)]
    pub parallel: bool,
    /// Extrapolate inputs linearly within a step (fmi2SetRealInputDerivatives)
    /// where the FMU can interpolate inputs.
    #[serde(default = "yes")]
    pub extrapolate_inputs: bool,
    /// adaptive: relative tolerance on each bond's energy defect per step.
    #[serde(default = "default_energy_tolerance")]
    pub energy_tolerance: f64,
    /// adaptive: step bounds [s].
    pub min_step: Option<f64>,
    pub max_step: Option<f64>,
    /// The coupling error this scenario accepts against the in-process
    /// reference, as a relative RMS on the recorded signals.
    pub reference_tolerance: Option<f64>,
    /// The most communication steps a run may take (default
    /// [`DEFAULT_MAX_STEPS`]; `harness run --max-steps N` sets it).
    #[serde(default)]
    pub max_steps: Option<u64>,
    /// Record a row every this many seconds of simulated time instead of at
    /// every communication point (`harness run --output-interval`): a
    /// whole multiple of `step` for the fixed-step algorithms; with
    /// `adaptive`, the first communication point at or after each multiple.
    /// The start and the stop are always recorded.
    #[serde(default)]
    pub output_interval: Option<f64>,
}

/// The most communication steps a run takes unless told otherwise
/// (`experiment.max_steps`, `--max-steps`): five times the longest bundled
/// scenario. A fixed-step run beyond it is refused before it starts; an
/// adaptive one stops when it reaches it.
pub const DEFAULT_MAX_STEPS: u64 = 2_000_000;

impl ExperimentFile {
    /// A fixed-step experiment with every other key at its default (an SSP's
    /// DefaultExperiment).
    pub fn fixed(start: f64, stop: f64, step: f64) -> ExperimentFile {
        ExperimentFile {
            start,
            stop,
            step,
            algorithm: default_algorithm(),
            parallel: false,
            extrapolate_inputs: yes(),
            energy_tolerance: default_energy_tolerance(),
            min_step: None,
            max_step: None,
            reference_tolerance: None,
            max_steps: None,
            output_interval: None,
        }
    }

    /// The step limit in force.
    pub fn max_steps(&self) -> u64 {
        self.max_steps.unwrap_or(DEFAULT_MAX_STEPS)
    }
}

fn default_algorithm() -> Algorithm {
    Algorithm::GaussSeidel
}
fn yes() -> bool {
    true
}
fn default_energy_tolerance() -> f64 {
    1e-2
}

/// A number of seconds as people write it: plain between 1e-4 and 1e7,
/// else in exponent form with at most 7 significant digits (`1e300`, not
/// three hundred digits; `1e291`, not `1.0000000000000001e291`).
pub fn secs(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e7).contains(&v.abs()) {
        format!("{v}")
    } else {
        let text = format!("{v:.6e}");
        let (mantissa, exponent) = text.split_once('e').expect("exponent form");
        let mantissa =
            if mantissa.contains('.') { mantissa.trim_end_matches('0').trim_end_matches('.') } else { mantissa };
        format!("{mantissa}e{exponent}")
    }
}

/// The experiment's times: finite, in order, a step the times can resolve,
/// and no more steps than the limit.
pub(super) fn check_times(path: &Path, e: &ExperimentFile) -> Result<(), ScenarioError> {
    for (entry, v) in [("experiment.start", e.start), ("experiment.stop", e.stop)] {
        if !v.is_finite() {
            return Err(err(path, entry, format!("{} is not a finite number of seconds", secs(v))));
        }
    }
    if !(e.step > 0.0 && e.step.is_finite()) {
        return Err(err(path, "experiment.step", format!("{} must be a positive number of seconds", secs(e.step))));
    }
    if !(e.stop > e.start) {
        return Err(err(
            path,
            "experiment.stop",
            format!("stop = {} s is not after start = {} s", secs(e.stop), secs(e.start)),
        ));
    }
    // Times near t carry about 16 digits: a step below 1e-9 of them is lost
    // in rounding (t + step == t, or a step of a few ulps).
    let scale = e.start.abs().max(e.stop.abs());
    let resolvable = |h: f64| e.start + h > e.start && h >= 1e-9 * scale;
    if !resolvable(e.step) {
        return Err(err(
            path,
            "experiment.step",
            format!(
                "step = {} s is below the resolution of the times from {} s to {} s (at least {} s)",
                secs(e.step),
                secs(e.start),
                secs(e.stop),
                secs(1e-9 * scale)
            ),
        ));
    }
    if let Some(h) = e.min_step {
        if !(h > 0.0 && h.is_finite() && resolvable(h)) {
            return Err(err(
                path,
                "experiment.min_step",
                format!("{} s is not a positive step the times can resolve", secs(h)),
            ));
        }
    }
    if let Some(dt) = e.output_interval {
        let entry = "experiment.output_interval";
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(err(path, entry, format!("{} must be a positive number of seconds", secs(dt))));
        }
        if dt < e.step * (1.0 - 1e-9) {
            return Err(err(
                path,
                entry,
                format!(
                    "{} s is shorter than the communication step of {} s; rows are recorded at communication points",
                    secs(dt),
                    secs(e.step)
                ),
            ));
        }
        let n = dt / e.step;
        if e.algorithm != Algorithm::Adaptive && (n - n.round()).abs() > 1e-9 * n {
            return Err(err(
                path,
                entry,
                format!(
                    "{} s is not a whole multiple of the communication step of {} s (rows are recorded at communication points)",
                    secs(dt),
                    secs(e.step)
                ),
            ));
        }
    }
    let max = e.max_steps();
    if max == 0 {
        return Err(err(path, "experiment.max_steps", "must be at least 1"));
    }
    let steps = ((e.stop - e.start) / e.step).ceil();
    if e.algorithm != Algorithm::Adaptive && steps > max as f64 {
        return Err(err(
            path,
            "experiment.step",
            format!(
                "{} s to {} s at {} s is {} steps, more than the limit of {max} (raise it with --max-steps N or experiment.max_steps)",
                secs(e.start),
                secs(e.stop),
                secs(e.step),
                if steps < 1e15 { format!("{steps:.0}") } else { format!("{steps:e}") }
            ),
        ));
    }
    Ok(())
}
