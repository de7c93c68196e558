//! Scenario files (TOML): instances, connections, bonds, experiment, what to
//! record and which figures to report. Reading resolves every name against
//! the FMUs' model descriptions, so that a mistake is reported with the file
//! and the entry before anything runs.

use harness_host::fmu::Fmu;
use model_description::{BaseType, Causality, ScalarVariable, VariableKind};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A scenario error: the file, the entry, what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {entry}: {message}")]
pub struct ScenarioError {
    pub file: String,
    pub entry: String,
    pub message: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    GaussSeidel,
    Jacobi,
    Adaptive,
}

impl Algorithm {
    /// The names a scenario file and the command line give them.
    pub const NAMES: [&str; 3] = ["gauss-seidel", "jacobi", "adaptive"];
}

impl std::str::FromStr for Algorithm {
    type Err = String;
    fn from_str(s: &str) -> Result<Algorithm, String> {
        match s {
            "gauss-seidel" => Ok(Algorithm::GaussSeidel),
            "jacobi" => Ok(Algorithm::Jacobi),
            "adaptive" => Ok(Algorithm::Adaptive),
            _ => Err(format!("'{s}' is not an algorithm (one of {})", Algorithm::NAMES.join(", "))),
        }
    }
}

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    #[serde(default)]
    pub description: String,
    pub experiment: ExperimentFile,
    pub instances: BTreeMap<String, InstanceFile>,
    #[serde(default)]
    pub connections: Vec<String>,
    #[serde(default)]
    pub parameter_connections: Vec<String>,
    #[serde(default)]
    pub bonds: Vec<BondFile>,
    #[serde(default)]
    pub record: Vec<String>,
    #[serde(default)]
    pub record_all: bool,
    #[serde(default)]
    pub figures: Vec<FigureFile>,
    /// Parameters the measured-data loop may re-identify: "inst.param" = [lo, hi].
    #[serde(default)]
    pub uncertain: BTreeMap<String, [f64; 2]>,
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

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceFile {
    /// Path of the FMU, relative to the scenario file.
    pub fmu: String,
    /// Start values: numbers, booleans, strings; enumeration items by name.
    #[serde(default)]
    pub parameters: BTreeMap<String, toml::Value>,
    /// Which of the instance's energy outputs are injected, stored, dissipated.
    #[serde(default)]
    pub ledger: Option<LedgerFile>,
}

/// The ledger roles an FMU declares in its harvesting annotations, if any.
pub fn declared_ledger(fmu: &Fmu) -> Option<LedgerFile> {
    let tool = fmu.description.harvest_annotations()?;
    if tool.ledger.is_empty() {
        return None;
    }
    let of = |role: &str| tool.ledger.iter().filter(|l| l.role == role).map(|l| l.variable.clone()).collect();
    Some(LedgerFile { injected: of("injected"), stored: of("stored"), dissipated: of("dissipated") })
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LedgerFile {
    #[serde(default)]
    pub injected: Vec<String>,
    #[serde(default)]
    pub stored: Vec<String>,
    #[serde(default)]
    pub dissipated: Vec<String>,
}

/// A power bond across a unit boundary: effort and flow as each side sees them.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondFile {
    pub name: String,
    pub a: BondSideFile,
    pub b: BondSideFile,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondSideFile {
    pub effort: String,
    pub flow: String,
    /// +1 if effort*flow is power into this side's unit, -1 if out of it.
    #[serde(default = "one")]
    pub sign: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FigureKind {
    Peak,
    Min,
    Max,
    Mean,
    Rms,
    Final,
    /// Time integral of the signal.
    Integral,
    /// Peak-to-peak.
    Range,
    /// SEAT: the Wd-weighted (ISO 2631-1) RMS of `variable` over that of
    /// `reference` (the floor acceleration).
    Seat,
    /// The time of the largest absolute value (times `scale`: on a linear
    /// chirp from 0 Hz, scale = f_stop / sweep_time gives the frequency).
    TimeOfPeak,
}

/// What the distance between a figure and the paper's is (docs/paper_figures.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PaperClass {
    /// Within the spread that the paper's own inputs allow.
    Reproduced,
    /// The paper's numbers contradict each other or physics.
    PaperInconsistent,
    /// The figure depends on an input the paper does not state.
    InputNotGiven,
}

impl std::fmt::Display for PaperClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PaperClass::Reproduced => "reproduced",
            PaperClass::PaperInconsistent => "paper inconsistent",
            PaperClass::InputNotGiven => "input not given",
        })
    }
}

/// A figure to report, with the paper's value beside it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureFile {
    pub name: String,
    pub kind: FigureKind,
    pub variable: String,
    /// seat: the input acceleration the seat's is compared with.
    pub reference: Option<String>,
    #[serde(default)]
    pub unit: String,
    /// Only the part of the run after this time [s].
    pub after: Option<f64>,
    /// Multiply the result (e.g. 1000 for mW).
    #[serde(default = "one")]
    pub scale: f64,
    /// The paper's figure, where it comes from, and the class of the distance
    /// (required with `paper`).
    pub paper: Option<f64>,
    #[serde(default)]
    pub source: String,
    pub class: Option<PaperClass>,
}

/// A variable of an instance.
#[derive(Debug, Clone, PartialEq)]
pub struct Port {
    pub instance: usize,
    pub name: String,
    pub vr: u32,
    pub ty: BaseType,
    pub causality: Causality,
}

#[derive(Debug, Clone)]
pub struct Connection {
    pub from: Port,
    pub to: Port,
    pub text: String,
}

#[derive(Debug, Clone)]
pub enum StartValue {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

pub struct Instance {
    pub name: String,
    pub fmu_path: PathBuf,
    pub fmu: Fmu,
    pub starts: Vec<(Port, StartValue)>,
    pub ledger: Option<Ledger>,
}

#[derive(Debug, Clone)]
pub struct Ledger {
    pub injected: Vec<Port>,
    pub stored: Vec<Port>,
    pub dissipated: Vec<Port>,
}

#[derive(Debug, Clone)]
pub struct BondSide {
    pub effort: Port,
    pub flow: Port,
    pub sign: f64,
}

#[derive(Debug, Clone)]
pub struct Bond {
    pub name: String,
    pub a: BondSide,
    pub b: BondSide,
}

#[derive(Debug, Clone)]
pub struct Figure {
    pub spec: FigureFile,
    pub port: Port,
    pub reference: Option<Port>,
}

/// A scenario with every name resolved and every FMU loaded.
pub struct Scenario {
    pub path: PathBuf,
    pub name: String,
    pub description: String,
    pub experiment: ExperimentFile,
    pub instances: Vec<Instance>,
    pub connections: Vec<Connection>,
    pub parameter_connections: Vec<Connection>,
    pub bonds: Vec<Bond>,
    pub record: Vec<Port>,
    pub figures: Vec<Figure>,
    pub uncertain: Vec<(Port, f64, f64)>,
    /// The folder an SSP archive's FMUs were extracted to (`harness run
    /// SYSTEM.ssp`), removed when the last holder drops it.
    pub extracted: Option<crate::ssp::Extracted>,
    /// Inputs from a table (`harness run --input-file`).
    pub inputs: Option<crate::input_table::InputTable>,
}

/// Changes asked for on the command line, applied before resolution.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `inst.var=value`
    pub set: Vec<String>,
    /// `inst=FILE.fmu`
    pub swap: Vec<String>,
    /// The experiment's start (the measured-data loop's lead-in starts the
    /// model before a record's first sample).
    pub start: Option<f64>,
    pub stop: Option<f64>,
    pub step: Option<f64>,
    pub algorithm: Option<Algorithm>,
    /// `inst.var` to record instead of the file's list.
    pub record: Option<Vec<String>>,
    pub record_all: bool,
    /// The step limit (`--max-steps`).
    pub max_steps: Option<u64>,
    /// `--output-interval` [s] (experiment.output_interval).
    pub output_interval: Option<f64>,
    /// `--input-file`: a CSV table of inputs (see [`crate::input_table`]).
    pub input_file: Option<PathBuf>,
}

pub(crate) fn err(file: &Path, entry: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError { file: file.display().to_string(), entry: entry.into(), message: message.into() }
}

impl Scenario {
    /// Reads, overrides, resolves and checks a scenario file, or an SSP
    /// archive (`.ssp`: [`crate::ssp::load`]).
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Scenario, ScenarioError> {
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("ssp")) {
            return crate::ssp::load(path, overrides);
        }
        let text = std::fs::read_to_string(path).map_err(|e| err(path, "file", format!("cannot read: {e}")))?;
        let mut file: ScenarioFile = toml::from_str(&text).map_err(|e| {
            let entry = match e.span() {
                Some(span) => format!("line {}", text[..span.start].matches('\n').count() + 1),
                None => "syntax".into(),
            };
            err(path, entry, e.message().to_string())
        })?;
        apply_overrides(path, &mut file, overrides)?;
        let mut s = resolve(path, file)?;
        s.inputs = input_table(&s, overrides, "")?;
        Ok(s)
    }
}

/// Splits `value` text from `--set inst.var=value` into a TOML value.
fn parse_value(text: &str) -> toml::Value {
    if let Ok(v) = text.parse::<i64>() {
        return toml::Value::Integer(v);
    }
    if let Ok(v) = text.parse::<f64>() {
        return toml::Value::Float(v);
    }
    match text {
        "true" => toml::Value::Boolean(true),
        "false" => toml::Value::Boolean(false),
        _ => toml::Value::String(text.trim_matches('"').to_string()),
    }
}

fn apply_overrides(path: &Path, file: &mut ScenarioFile, o: &Overrides) -> Result<(), ScenarioError> {
    for s in &o.set {
        let entry = format!("--set {s}");
        let (lhs, value) = s.split_once('=').ok_or_else(|| err(path, &entry, "expected inst.var=value"))?;
        let (inst, var) = lhs.trim().split_once('.').ok_or_else(|| err(path, &entry, "expected inst.var=value"))?;
        let known = names(&file.instances);
        let instance = file
            .instances
            .get_mut(inst)
            .ok_or_else(|| err(path, &entry, format!("no instance '{inst}' (instances: {known})")))?;
        instance.parameters.insert(var.to_string(), parse_value(value.trim()));
    }
    for s in &o.swap {
        let entry = format!("--swap {s}");
        let (inst, fmu) = s.split_once('=').ok_or_else(|| err(path, &entry, "expected inst=FILE.fmu"))?;
        let known = names(&file.instances);
        let instance = file
            .instances
            .get_mut(inst.trim())
            .ok_or_else(|| err(path, &entry, format!("no instance '{inst}' (instances: {known})")))?;
        // A swapped FMU is named relative to the working directory.
        let abs = std::fs::canonicalize(fmu.trim()).map_err(|e| err(path, &entry, format!("{fmu}: {e}")))?;
        instance.fmu = abs.display().to_string();
    }
    if let Some(start) = o.start {
        file.experiment.start = start;
    }
    if let Some(stop) = o.stop {
        file.experiment.stop = stop;
    }
    if let Some(step) = o.step {
        file.experiment.step = step;
    }
    if let Some(n) = o.max_steps {
        file.experiment.max_steps = Some(n);
    }
    if let Some(dt) = o.output_interval {
        file.experiment.output_interval = Some(dt);
    }
    if let Some(a) = o.algorithm {
        file.experiment.algorithm = a;
    }
    if let Some(r) = &o.record {
        file.record = r.clone();
    }
    if o.record_all {
        file.record_all = true;
    }
    Ok(())
}

/// The `--input-file` table, bound to the scenario's inputs.
fn input_table(
    s: &Scenario,
    o: &Overrides,
    prefix: &str,
) -> Result<Option<crate::input_table::InputTable>, ScenarioError> {
    let Some(file) = &o.input_file else { return Ok(None) };
    crate::input_table::InputTable::read(file, s, prefix).map(Some).map_err(|m| err(&s.path, "--input-file", m))
}

fn names<V>(m: &BTreeMap<String, V>) -> String {
    m.keys().cloned().collect::<Vec<_>>().join(", ")
}

fn base_type(v: &ScalarVariable) -> BaseType {
    v.kind.base_type()
}

/// Resolves `inst.var` to a port.
fn port(path: &Path, entry: &str, instances: &[Instance], text: &str) -> Result<Port, ScenarioError> {
    let (inst, var) = text
        .trim()
        .split_once('.')
        .ok_or_else(|| err(path, entry, format!("'{text}' is not of the form instance.variable")))?;
    let i = instances.iter().position(|x| x.name == inst).ok_or_else(|| {
        err(
            path,
            entry,
            format!(
                "no instance '{inst}' (instances: {})",
                instances.iter().map(|x| x.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        )
    })?;
    let v = instances[i].fmu.variable(var).ok_or_else(|| {
        err(path, entry, format!("{inst} ({}) has no variable '{var}'", instances[i].fmu_path.display()))
    })?;
    Ok(Port {
        instance: i,
        name: text.trim().to_string(),
        vr: v.value_reference,
        ty: base_type(v),
        causality: v.causality,
    })
}

fn connection(
    path: &Path,
    entry: &str,
    instances: &[Instance],
    text: &str,
    parameters: bool,
) -> Result<Connection, ScenarioError> {
    let (a, b) = text
        .split_once("->")
        .ok_or_else(|| err(path, entry, format!("'{text}' is not of the form \"from.var -> to.var\"")))?;
    let from = port(path, entry, instances, a)?;
    let to = port(path, entry, instances, b)?;
    let (from_ok, to_ok, what) = if parameters {
        (
            matches!(from.causality, Causality::CalculatedParameter | Causality::Parameter | Causality::Output),
            to.causality == Causality::Parameter,
            "a parameter connection goes from a calculatedParameter (or parameter/output) to a parameter",
        )
    } else {
        (
            from.causality == Causality::Output,
            to.causality == Causality::Input,
            "a connection goes from an output to an input",
        )
    };
    if !from_ok {
        return Err(err(path, entry, format!("{} is a {:?} variable: {what}", from.name, from.causality)));
    }
    if !to_ok {
        return Err(err(path, entry, format!("{} is a {:?} variable: {what}", to.name, to.causality)));
    }
    if from.ty != to.ty {
        return Err(err(path, entry, format!("{} is {:?} but {} is {:?}", from.name, from.ty, to.name, to.ty)));
    }
    if from.instance == to.instance && !parameters {
        return Err(err(path, entry, "connects an instance to itself"));
    }
    Ok(Connection { from, to, text: text.trim().to_string() })
}

fn start_value(
    path: &Path,
    entry: &str,
    fmu: &Fmu,
    v: &ScalarVariable,
    value: &toml::Value,
) -> Result<StartValue, ScenarioError> {
    let bad = |want: &str| err(path, entry, format!("'{}' is {want}; got {value}", v.name));
    Ok(match (&v.kind, value) {
        (VariableKind::Real(_), toml::Value::Float(x)) => StartValue::Real(*x),
        (VariableKind::Real(_), toml::Value::Integer(x)) => StartValue::Real(*x as f64),
        (VariableKind::Real(_), _) => return Err(bad("a Real")),
        (VariableKind::Integer(_), toml::Value::Integer(x)) => {
            StartValue::Integer(i32::try_from(*x).map_err(|_| bad("a 32-bit Integer"))?)
        }
        // A mode switch (docs/annotations.md, `Mode`) takes its items by name.
        (VariableKind::Integer(_), toml::Value::String(item)) if fmu.description.mode_items(v).is_some() => {
            StartValue::Integer(mode_value(path, entry, fmu, v, item)?)
        }
        (VariableKind::Integer(_), _) => return Err(bad("an Integer")),
        (VariableKind::Boolean(_), toml::Value::Boolean(b)) => StartValue::Boolean(*b),
        (VariableKind::Boolean(_), _) => return Err(bad("a Boolean")),
        (VariableKind::String(_), toml::Value::String(s)) => StartValue::String(s.clone()),
        (VariableKind::String(_), _) => return Err(bad("a String")),
        (VariableKind::Enumeration(e), toml::Value::String(item)) => {
            if fmu.description.enumeration(&e.declared_type).is_none() {
                return Err(err(path, entry, format!("enumeration type '{}' is not defined", e.declared_type)));
            }
            StartValue::Integer(mode_value(path, entry, fmu, v, item)?)
        }
        (VariableKind::Enumeration(_), toml::Value::Integer(x)) => StartValue::Integer(*x as i32),
        (VariableKind::Enumeration(_), _) => return Err(bad("an enumeration item name")),
    })
}

/// The value of item `item` of an Enumeration or of an Integer mode switch.
pub fn mode_value(path: &Path, entry: &str, fmu: &Fmu, v: &ScalarVariable, item: &str) -> Result<i32, ScenarioError> {
    let items = fmu
        .description
        .mode_items(v)
        .ok_or_else(|| err(path, entry, format!("'{}' has no named items (it is not a mode switch)", v.name)))?;
    let found = items.iter().find(|i| i.name == item).ok_or_else(|| {
        err(
            path,
            entry,
            format!(
                "'{item}' is not an item of {} (items: {})",
                v.name,
                items.iter().map(|i| i.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        )
    })?;
    Ok(found.value)
}

fn resolve(path: &Path, file: ScenarioFile) -> Result<Scenario, ScenarioError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut instances = Vec::new();
    for (name, spec) in &file.instances {
        let entry = format!("instances.{name}.fmu");
        let fmu_path = dir.join(&spec.fmu);
        let fmu = Fmu::load(&fmu_path).map_err(|e| err(path, &entry, e.to_string()))?;
        warn_rule_errors(&fmu_path, &fmu.warnings);
        let mut starts = Vec::new();
        for (var, value) in &spec.parameters {
            let entry = format!("instances.{name}.parameters.{var}");
            let v = fmu
                .variable(var)
                .ok_or_else(|| err(path, &entry, format!("{name} ({}) has no variable '{var}'", fmu_path.display())))?;
            if !matches!(v.causality, Causality::Parameter | Causality::Input) {
                return Err(err(
                    path,
                    &entry,
                    format!("'{var}' is a {:?} variable; only parameters and inputs take start values", v.causality),
                ));
            }
            let mut sv = start_value(path, &entry, &fmu, v, value)?;
            // A file named relative to the scenario (a road table, say) reaches
            // the FMU as an absolute path, whatever the working directory.
            if let StartValue::String(text) = &sv {
                let candidate = dir.join(text);
                if !text.is_empty() && Path::new(text).is_relative() && candidate.is_file() {
                    let abs = std::fs::canonicalize(&candidate)
                        .map_err(|e| err(path, &entry, format!("{}: {e}", candidate.display())))?;
                    sv = StartValue::String(abs.display().to_string());
                }
            }
            let p = Port {
                instance: instances.len(),
                name: format!("{name}.{var}"),
                vr: v.value_reference,
                ty: base_type(v),
                causality: v.causality,
            };
            starts.push((p, sv));
        }
        instances.push(Instance { name: name.clone(), fmu_path, fmu, starts, ledger: None });
    }
    if instances.is_empty() {
        return Err(err(path, "instances", "the scenario has no instances"));
    }
    // Ledgers name variables of their own instance: the scenario's, else the
    // roles the unit declares (docs/annotations.md).
    for (i, (name, spec)) in file.instances.iter().enumerate() {
        let declared = declared_ledger(&instances[i].fmu);
        let (entry, l) = match (&spec.ledger, &declared) {
            (Some(l), _) => (format!("instances.{name}.ledger"), l),
            (None, Some(l)) => {
                (format!("instances.{name} (ledger declared by {})", instances[i].fmu_path.display()), l)
            }
            (None, None) => continue,
        };
        let ports = |list: &[String]| -> Result<Vec<Port>, ScenarioError> {
            list.iter().map(|v| port(path, &entry, &instances, &format!("{name}.{v}"))).collect()
        };
        let ledger =
            Ledger { injected: ports(&l.injected)?, stored: ports(&l.stored)?, dissipated: ports(&l.dissipated)? };
        instances[i].ledger = Some(ledger);
    }
    let mut connections = Vec::new();
    for (k, c) in file.connections.iter().enumerate() {
        connections.push(connection(path, &format!("connections[{k}]"), &instances, c, false)?);
    }
    for (k, c) in connections.iter().enumerate() {
        if let Some(j) = connections[..k].iter().position(|d| d.to == c.to) {
            return Err(err(
                path,
                format!("connections[{k}]"),
                format!("input {} already has a source: connections[{j}] '{}'", c.to.name, connections[j].text),
            ));
        }
    }
    let mut parameter_connections = Vec::new();
    for (k, c) in file.parameter_connections.iter().enumerate() {
        parameter_connections.push(connection(path, &format!("parameter_connections[{k}]"), &instances, c, true)?);
    }
    let mut bonds = Vec::new();
    for (k, b) in file.bonds.iter().enumerate() {
        let entry = format!("bonds[{k}] ({})", b.name);
        let side = |s: &BondSideFile| -> Result<BondSide, ScenarioError> {
            let effort = port(path, &entry, &instances, &s.effort)?;
            let flow = port(path, &entry, &instances, &s.flow)?;
            for p in [&effort, &flow] {
                if p.ty != BaseType::Real {
                    return Err(err(path, &entry, format!("{} is not Real", p.name)));
                }
            }
            Ok(BondSide { effort, flow, sign: s.sign })
        };
        bonds.push(Bond { name: b.name.clone(), a: side(&b.a)?, b: side(&b.b)? });
    }
    let mut record = Vec::new();
    if file.record_all {
        for (i, inst) in instances.iter().enumerate() {
            for v in &inst.fmu.description.model_variables.variables {
                if matches!(v.causality, Causality::Output) && v.kind.base_type() != BaseType::String {
                    record.push(Port {
                        instance: i,
                        name: format!("{}.{}", inst.name, v.name),
                        vr: v.value_reference,
                        ty: base_type(v),
                        causality: v.causality,
                    });
                }
            }
        }
    } else {
        for (k, r) in file.record.iter().enumerate() {
            let p = port(path, &format!("record[{k}]"), &instances, r)?;
            if p.ty == BaseType::String {
                return Err(err(
                    path,
                    format!("record[{k}]"),
                    format!("{} is a String; only numbers and booleans are recorded", p.name),
                ));
            }
            record.push(p);
        }
    }
    let mut figures = Vec::new();
    for (k, f) in file.figures.iter().enumerate() {
        let p = port(path, &format!("figures[{k}] ({})", f.name), &instances, &f.variable)?;
        // A Boolean counts as 0/1: its integral is the time it is true.
        if p.ty == BaseType::String {
            return Err(err(path, format!("figures[{k}]"), format!("{} is a String, not a number", p.name)));
        }
        match (f.paper, f.class) {
            (Some(_), None) => return Err(err(
                path,
                format!("figures[{k}] ({})", f.name),
                "a paper value needs its class: class = \"reproduced\", \"paper_inconsistent\" or \"input_not_given\"",
            )),
            (None, Some(_)) => {
                return Err(err(path, format!("figures[{k}] ({})", f.name), "class is for a figure with a paper value"))
            }
            _ => {}
        }
        if !record.contains(&p) {
            record.push(p.clone());
        }
        let reference = match (&f.reference, f.kind) {
            (Some(r), FigureKind::Seat) => {
                let rp = port(path, &format!("figures[{k}] ({}).reference", f.name), &instances, r)?;
                if !record.contains(&rp) {
                    record.push(rp.clone());
                }
                Some(rp)
            }
            (None, FigureKind::Seat) => {
                return Err(err(
                    path,
                    format!("figures[{k}] ({})", f.name),
                    "kind = \"seat\" needs reference = \"inst.var\" (the floor acceleration)",
                ))
            }
            (Some(_), _) => {
                return Err(err(path, format!("figures[{k}] ({})", f.name), "reference is for kind = \"seat\" only"))
            }
            (None, _) => None,
        };
        figures.push(Figure { spec: f.clone(), port: p, reference });
    }
    let mut uncertain = Vec::new();
    for (name, [lo, hi]) in &file.uncertain {
        let entry = format!("uncertain.{name}");
        let p = port(path, &entry, &instances, name)?;
        if p.causality != Causality::Parameter || p.ty != BaseType::Real {
            return Err(err(path, &entry, format!("{name} is not a Real parameter")));
        }
        if !(lo < hi) {
            return Err(err(path, &entry, format!("bounds [{lo}, {hi}] are not increasing")));
        }
        uncertain.push((p, *lo, *hi));
    }
    check_times(path, &file.experiment)?;
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    Ok(Scenario {
        path: path.to_path_buf(),
        name,
        description: file.description,
        experiment: file.experiment,
        instances,
        connections,
        parameter_connections,
        bonds,
        record,
        figures,
        uncertain,
        extracted: None,
        inputs: None,
    })
}

/// A scenario built in memory (an SSP archive's), with the command line's
/// overrides, resolved as a file's is.
pub(crate) fn resolve_file(path: &Path, mut file: ScenarioFile, o: &Overrides) -> Result<Scenario, ScenarioError> {
    apply_overrides(path, &mut file, o)?;
    let mut s = resolve(path, file)?;
    s.inputs = input_table(&s, o, "")?;
    Ok(s)
}

/// Prints the errors of the FMI 2.0 rule check that the harness can run
/// despite (duplicate value references, NaN start values, a bad enumeration
/// start...), in the words `harness validate` reports them, which calls such
/// an FMU not valid.
fn warn_rule_errors(fmu_path: &Path, violations: &[model_description::Violation]) {
    let errors: Vec<_> = violations.iter().filter(|v| v.severity == model_description::Severity::Error).collect();
    if errors.is_empty() {
        return;
    }
    log::warn!(
        target: "harness",
        "{}: not valid FMI 2.0 ({} rule error(s); `harness validate` gives the full check), run anyway:",
        fmu_path.display(),
        errors.len()
    );
    for v in errors {
        log::warn!(target: "harness", "{}: [rules] {}: {}", fmu_path.display(), v.subject, v.message);
    }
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
fn check_times(path: &Path, e: &ExperimentFile) -> Result<(), ScenarioError> {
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

impl Scenario {
    /// One FMU alone, as fmusim runs it: its DefaultExperiment (overridable),
    /// every output recorded; `--set var=value` names its variables directly.
    pub fn single_fmu(path: &Path, overrides: &Overrides) -> Result<Scenario, ScenarioError> {
        let abs = std::fs::canonicalize(path).map_err(|e| err(path, "file", format!("cannot read: {e}")))?;
        // The description alone (resolve loads the FMU).
        let fmu = harness_host::fmu::Described::read(&abs).map_err(|e| err(path, "fmu", e.to_string()))?;
        let name = fmu
            .description
            .co_simulation
            .as_ref()
            .map_or(fmu.description.model_name.clone(), |c| c.model_identifier.clone());
        let de = fmu.description.default_experiment.clone().unwrap_or_default();
        let start = de.start_time.unwrap_or(0.0);
        let stop = de.stop_time.unwrap_or(start + 1.0);
        let step = de.step_size.unwrap_or((stop - start) / 500.0);
        drop(fmu);
        let file = ScenarioFile {
            description: format!("{} alone", abs.display()),
            experiment: ExperimentFile { extrapolate_inputs: false, ..ExperimentFile::fixed(start, stop, step) },
            instances: BTreeMap::from([(
                name.clone(),
                InstanceFile { fmu: abs.display().to_string(), parameters: BTreeMap::new(), ledger: None },
            )]),
            connections: Vec::new(),
            parameter_connections: Vec::new(),
            bonds: Vec::new(),
            record: Vec::new(),
            record_all: true,
            figures: Vec::new(),
            uncertain: BTreeMap::new(),
        };
        let mut o = overrides.clone();
        o.set = o.set.iter().map(|s| format!("{name}.{s}")).collect();
        if !o.swap.is_empty() {
            return Err(err(path, "--swap", "swaps are for scenarios; this is a single FMU"));
        }
        if let Some(r) = &o.record {
            o.record = Some(r.iter().map(|v| format!("{name}.{v}")).collect());
            o.record_all = false;
        }
        let mut file = file;
        if o.record.is_some() {
            file.record_all = false;
        }
        apply_overrides(path, &mut file, &o)?;
        let mut s = resolve(&abs, file)?;
        s.path = path.to_path_buf();
        s.inputs = input_table(&s, overrides, &format!("{name}."))?;
        Ok(s)
    }
}
