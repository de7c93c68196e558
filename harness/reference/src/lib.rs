//! The in-process reference: the scenario's units composed into one ODE with
//! the same Rust models as the FMUs, without the FMI boundary. Its difference
//! to a co-simulation is the coupling error; its speed is the limit a master
//! is measured against. Only this project's units have an in-process model.

use fmu_builder::composite::{Composed, Composite, CompositeError, Link, Unit};
use fmu_builder::instance::InstanceError;
use harness_master::RunResult;
use harness_system::scenario::{Port, Scenario, StartValue};
use model_description::BaseType;
use std::path::PathBuf;
use std::time::Instant;

/// Why the reference cannot run a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    #[error(
        "{scenario}: instance {instance} ({model}) is not a unit of this project: the reference composes this project's units only"
    )]
    NotOurUnit { scenario: PathBuf, instance: String, model: String },
    #[error("{scenario}: the in-process model of {instance} has no variable '{variable}'")]
    NoVariable { scenario: PathBuf, instance: String, variable: String },
    #[error("{connection}: String parameter connections are not supported")]
    StringParameterConnection { connection: String },
    #[error("{connection}: the reference copies connections as they are; a factor or offset on one is run by the co-simulation only")]
    LinearConnection { connection: String },
    #[error("{scenario}: the parameter connections form a cycle")]
    ParameterCycle { scenario: PathBuf },
    #[error("the units' direct feedthrough forms an algebraic loop")]
    AlgebraicLoop,
    /// A unit refused a value or its initialization.
    #[error("{instance}: {source}")]
    Unit { instance: String, source: InstanceError },
    /// A start value the unit refused (the message names the variable).
    #[error(transparent)]
    Start(#[from] InstanceError),
    /// The composed ODE could not advance.
    #[error(transparent)]
    Advance(#[from] CompositeError),
    /// A file an instance's FMU carries in its resources could not be read.
    #[error("{instance}: {source}")]
    Resource { instance: String, source: harness_host::fmu::LoadError },
    #[error("a temporary folder for the FMUs' resource files: {0}")]
    Temp(#[source] std::io::Error),
}

// `fn unit(model_identifier) -> Option<Box<dyn Unit>>`: a unit of this
// project by its model identifier, one arm per unit crate this crate
// depends on (build.rs writes it from Cargo.toml).
include!(concat!(env!("OUT_DIR"), "/units.rs"));

fn var_name(p: &Port) -> &str {
    p.name.split_once('.').map_or(p.name.as_str(), |(_, v)| v)
}

fn lookup(units: &[Box<dyn Unit>], s: &Scenario, p: &Port) -> Result<u32, ReferenceError> {
    let name = var_name(p);
    units[p.instance].variable(name).map(|(_, vr)| vr).ok_or_else(|| ReferenceError::NoVariable {
        scenario: s.path.clone(),
        instance: s.instances[p.instance].name.clone(),
        variable: name.to_string(),
    })
}

/// The file `resources/<name>` of the instance's FMU, copied into a folder of
/// `dir` (made at the first relative name); None for any other String.
fn carried_file(
    inst: &harness_system::scenario::Instance,
    name: &str,
    dir: &mut Option<tempfile::TempDir>,
) -> Result<Option<PathBuf>, ReferenceError> {
    if name.is_empty() || std::path::Path::new(name).is_absolute() {
        return Ok(None);
    }
    if dir.is_none() {
        *dir = Some(tempfile::Builder::new().prefix("harness-reference-").tempdir().map_err(ReferenceError::Temp)?);
    }
    let folder = dir.as_ref().expect("made above").path().join(&inst.name);
    std::fs::create_dir_all(&folder).map_err(ReferenceError::Temp)?;
    harness_host::archive::extract_resource(&inst.fmu_path, name, &folder)
        .map_err(|source| ReferenceError::Resource { instance: inst.name.clone(), source })
}

/// Runs the scenario as one ODE on the scenario's communication grid.
pub fn run(s: &Scenario) -> Result<RunResult, ReferenceError> {
    let started = Instant::now();
    let mut units = Vec::new();
    for inst in &s.instances {
        let id = inst.fmu.model_identifier();
        units.push(unit(id).ok_or_else(|| ReferenceError::NotOurUnit {
            scenario: s.path.clone(),
            instance: inst.name.clone(),
            model: id.to_string(),
        })?);
    }
    // A relative file name that an instance's FMU carries in its resources
    // (an SSP archive's road and its table) is opened where the FMU's unit
    // would open it: the file is copied out of the FMU for the run.
    let mut resources: Option<tempfile::TempDir> = None;
    for (i, inst) in s.instances.iter().enumerate() {
        for (p, v) in &inst.starts {
            let vr = lookup(&units, s, p)?;
            let u = &mut units[i];
            match v {
                StartValue::Real(x) => u.set_real(vr, *x)?,
                StartValue::Integer(x) => u.set_integer(vr, *x)?,
                StartValue::Boolean(x) => u.set_boolean(vr, *x)?,
                StartValue::String(x) => match carried_file(inst, x, &mut resources)? {
                    Some(file) => u.set_string(vr, &file.display().to_string())?,
                    None => u.set_string(vr, x)?,
                },
            }
        }
    }
    // Initialize in the order the parameter connections need: a unit whose
    // calculated parameter another reads comes first.
    let n = units.len();
    let mut initialized = vec![false; n];
    for _ in 0..n {
        for i in 0..n {
            if initialized[i] {
                continue;
            }
            let waits = s.parameter_connections.iter().any(|c| c.to.instance == i && !initialized[c.from.instance]);
            if waits {
                continue;
            }
            for c in s.parameter_connections.iter().filter(|c| c.to.instance == i) {
                let (fvr, tvr) = (lookup(&units, s, &c.from)?, lookup(&units, s, &c.to)?);
                match c.from.ty {
                    BaseType::Real => {
                        let v = units[c.from.instance].real(fvr);
                        units[i].set_real(tvr, v)?;
                    }
                    BaseType::Integer => {
                        let v = units[c.from.instance].integer(fvr);
                        units[i].set_integer(tvr, v)?;
                    }
                    BaseType::Boolean => {
                        let v = units[c.from.instance].boolean(fvr);
                        units[i].set_boolean(tvr, v)?;
                    }
                    BaseType::String => {
                        return Err(ReferenceError::StringParameterConnection { connection: c.text.clone() })
                    }
                }
            }
            // The connected inputs from the units already initialized, as the
            // co-simulation master sets them before leaving initialization
            // mode: a unit whose initial state follows its inputs (the seat
            // starts at rest at x_floor, v_floor) starts where it does there.
            // Without this, seat_passive's seat started at 0 with the floor at
            // -49 mm, and its travel's peak to peak was 65 mm, not 34 mm.
            for c in s.connections.iter().filter(|c| c.to.instance == i && initialized[c.from.instance]) {
                let f = c.from.instance;
                let (fvr, tvr) = (lookup(&units, s, &c.from)?, lookup(&units, s, &c.to)?);
                let x = units[f].states().to_vec();
                units[f].outputs(s.experiment.start, &x);
                match c.from.ty {
                    BaseType::Real => {
                        let v = units[f].real(fvr);
                        units[i].set_real(tvr, v)?;
                    }
                    BaseType::Integer => {
                        let v = units[f].integer(fvr);
                        units[i].set_integer(tvr, v)?;
                    }
                    BaseType::Boolean => {
                        let v = units[f].boolean(fvr);
                        units[i].set_boolean(tvr, v)?;
                    }
                    BaseType::String => {}
                }
            }
            units[i]
                .initialize(s.experiment.start)
                .map_err(|source| ReferenceError::Unit { instance: s.instances[i].name.clone(), source })?;
            initialized[i] = true;
        }
    }
    if initialized.iter().any(|x| !x) {
        return Err(ReferenceError::ParameterCycle { scenario: s.path.clone() });
    }
    let mut links = Vec::new();
    for c in &s.connections {
        if c.linear.is_some() {
            return Err(ReferenceError::LinearConnection { connection: c.text.clone() });
        }
        links.push(Link {
            from: c.from.instance,
            to: c.to.instance,
            ty: c.from.ty,
            from_vr: lookup(&units, s, &c.from)?,
            to_vr: lookup(&units, s, &c.to)?,
        });
    }
    let order = evaluation_order(&units, &links)?;
    let mut composite = Composite::new(units, links, &order);
    let mut x = composite.initial_state();
    let mut integrator = composite.integrator();
    let mut t = s.experiment.start;
    composite.evaluate(t, &x);

    let record: Vec<(usize, BaseType, u32)> = s
        .record
        .iter()
        .map(|p| Ok((p.instance, p.ty, lookup(&composite.units, s, p)?)))
        .collect::<Result<_, ReferenceError>>()?;
    let sample = |c: &Composite| -> Vec<f64> {
        record
            .iter()
            .map(|&(u, ty, vr)| match ty {
                BaseType::Real => c.units[u].real(vr),
                BaseType::Integer => c.units[u].integer(vr) as f64,
                BaseType::Boolean => c.units[u].boolean(vr) as u8 as f64,
                BaseType::String => f64::NAN,
            })
            .collect()
    };
    let mut result = RunResult { columns: s.record.iter().map(|p| p.name.clone()).collect(), ..Default::default() };
    result.times.push(t);
    result.rows.push(sample(&composite));
    let e = &s.experiment;
    let steps = ((e.stop - e.start) / e.step).round().max(1.0) as u64;
    for k in 1..=steps {
        let t_next = if k == steps { e.stop } else { e.start + k as f64 * e.step };
        composite.advance(&mut integrator, &mut t, &mut x, t_next)?;
        result.times.push(t);
        result.rows.push(sample(&composite));
    }
    result.steps = steps;
    result.wall_seconds = started.elapsed().as_secs_f64();
    result.order = order.iter().map(|&i| s.instances[i].name.clone()).collect();
    Ok(result)
}

/// Kahn's topological order over the links into feedthrough outputs.
fn evaluation_order(units: &[Box<dyn Unit>], links: &[Link]) -> Result<Vec<usize>, ReferenceError> {
    let n = units.len();
    let mut indegree = vec![0usize; n];
    let mut edges = vec![Vec::new(); n];
    for l in links {
        // The consumer's outputs need this input now if any depends on it.
        let consumer_outputs: Vec<u32> = links.iter().filter(|m| m.from == l.to).map(|m| m.from_vr).collect();
        if consumer_outputs.iter().any(|&o| units[l.to].feedthrough(o, l.to_vr)) && !edges[l.from].contains(&l.to) {
            edges[l.from].push(l.to);
            indegree[l.to] += 1;
        }
    }
    let mut ready: Vec<usize> = (0..n).filter(|&i| indegree[i] == 0).collect();
    let mut order = Vec::new();
    while let Some(u) = ready.first().copied() {
        ready.remove(0);
        order.push(u);
        for &v in &edges[u] {
            indegree[v] -= 1;
            if indegree[v] == 0 {
                ready.push(v);
            }
        }
    }
    if order.len() != n {
        return Err(ReferenceError::AlgebraicLoop);
    }
    Ok(order)
}
