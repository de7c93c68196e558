//! Resolution: every name of a scenario file looked up in the FMUs' model
//! descriptions, a step per part of the file (instances and their start
//! values, ledgers, connections, bonds, record, figures, uncertain
//! parameters), each mistake reported with the file and the entry.

use super::experiment::check_times;
use super::Linear;
use super::{
    declared_ledger, err, Bond, BondSide, BondSideFile, Connection, Figure, FigureFile, FigureKind, Instance, Ledger,
    ParameterValue, Port, Scenario, ScenarioError, ScenarioFile, StartValue,
};
use crate::var_name::{VarName, VarNameError};
use harness_host::fmu::{Described, Interface};
use harness_host::value;
use model_description::{BaseType, Causality, ScalarVariable};
use std::collections::BTreeMap;
use std::path::Path;

pub(super) fn names<V>(m: &BTreeMap<String, V>) -> String {
    m.keys().cloned().collect::<Vec<_>>().join(", ")
}

fn base_type(v: &ScalarVariable) -> BaseType {
    v.kind.base_type()
}

/// The port of variable `v` of instance number `instance`, named `name`.
fn port_of(instance: usize, name: &VarName, v: &ScalarVariable) -> Port {
    Port { instance, name: name.to_string(), vr: v.value_reference, ty: base_type(v), causality: v.causality }
}

/// Resolves `inst.var` to a port.
fn port(path: &Path, entry: &str, instances: &[Instance], text: &str) -> Result<Port, ScenarioError> {
    let name = VarName::parse(text.trim()).ok_or_else(|| err(path, entry, VarNameError(text.into()).to_string()))?;
    let (inst, var) = (&name.instance, &name.variable);
    let i = instances.iter().position(|x| &x.name == inst).ok_or_else(|| {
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
    Ok(port_of(i, &name, v))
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
    let (a, linear) = linear_map(a).map_err(|why| err(path, entry, format!("'{text}': {why}")))?;
    let from = port(path, entry, instances, a)?;
    let to = port(path, entry, instances, b)?;
    if linear.is_some() && (parameters || from.ty != BaseType::Real) {
        return Err(err(
            path,
            entry,
            format!("'{text}': a factor or offset applies to a connection of Real outputs to Real inputs only"),
        ));
    }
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
    Ok(Connection { from, to, text: text.trim().to_string(), linear })
}

/// The source side of a connection, `inst.var`, `inst.var * F`,
/// `inst.var + O`, `inst.var * F + O` or `inst.var * F - O` (operators
/// between spaces): the port's text and the map, none for a plain copy.
fn linear_map(side: &str) -> Result<(&str, Option<Linear>), String> {
    let tokens: Vec<&str> = side.split_whitespace().collect();
    let Some((&port, rest)) = tokens.split_first() else { return Ok((side, None)) };
    let number = |t: &str| {
        t.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| format!("'{t}' is not a finite number"))
    };
    let form = "expected \"inst.var * FACTOR + OFFSET -> inst.var\" (each part optional, operators between spaces)";
    let (mut factor, mut offset) = (1.0, 0.0);
    let mut rest = rest;
    if let ["*", f, tail @ ..] = rest {
        factor = number(f)?;
        rest = tail;
    }
    match rest {
        [] => {}
        ["+", o] => offset = number(o)?,
        ["-", o] => offset = -number(o)?,
        _ => return Err(form.to_string()),
    }
    if rest.is_empty() && tokens.len() == 1 {
        return Ok((port, None));
    }
    Ok((port, Some(Linear { factor, offset })))
}

/// The start value of `var` of instance `name` (entry `instances.NAME.parameters.VAR`).
fn start(
    path: &Path,
    dir: &Path,
    (name, number): (&str, usize),
    fmu: &Described,
    fmu_path: &Path,
    (var, value): (&str, &ParameterValue),
) -> Result<(Port, StartValue), ScenarioError> {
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
    let mut sv = value::resolve(&fmu.description, v, &value.given()).map_err(|e| err(path, &entry, e.to_string()))?;
    // A file named relative to the scenario (a road table, say) reaches
    // the FMU as an absolute path, whatever the working directory; one given
    // on the command line (`--set`, the only Text) that is not there, relative
    // to the working directory, as `--swap`'s FMU. Any other relative name
    // goes to the FMU as it is: a unit of this project opens it in its
    // resources folder (fmu-builder's Values::file).
    if let StartValue::String(text) = &sv {
        if !text.is_empty() && Path::new(text).is_relative() {
            let mut places = vec![dir.join(text)];
            if matches!(value, ParameterValue::Text(_)) {
                places.push(Path::new(text).to_path_buf());
            }
            if let Some(candidate) = places.into_iter().find(|c| c.is_file()) {
                let abs = std::fs::canonicalize(&candidate)
                    .map_err(|e| err(path, &entry, format!("{}: {e}", candidate.display())))?;
                sv = StartValue::String(abs.display().to_string());
            }
        }
    }
    Ok((port_of(number, &VarName::new(name, var), v), sv))
}

/// Reads every instance's FMU description and resolves its start values.
fn instances(path: &Path, file: &ScenarioFile) -> Result<Vec<Instance>, ScenarioError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut instances = Vec::new();
    let mut loaded: std::collections::HashMap<(std::path::PathBuf, Interface), Described> = Default::default();
    for (name, spec) in &file.instances {
        let entry = format!("instances.{name}.fmu");
        let fmu_path = dir.join(&spec.fmu);
        // The description only: the master loads the binary (Described::loaded).
        let fmu = Described::read(&fmu_path).map_err(|e| err(path, &entry, e.to_string()))?;
        let one_ode = file.experiment.algorithm == super::Algorithm::OneOde;
        let fmu = match &spec.interface {
            // One ODE: every instance is Model Exchange.
            None if one_ode => {
                if fmu.description.model_exchange.is_none() {
                    return Err(err(
                        path,
                        &entry,
                        format!(
                            "{}: not a Model Exchange FMU (modelDescription.xml has no <ModelExchange> element); \
                             experiment.algorithm = \"one-ode\" integrates every instance as Model Exchange",
                            fmu_path.display()
                        ),
                    ));
                }
                fmu.with_interface(Interface::ModelExchange).map_err(|e| err(path, &entry, e.to_string()))?
            }
            None => Described::read_runnable(&fmu_path).map_err(|e| err(path, &entry, e.to_string()))?,
            Some(text) => {
                let entry = format!("instances.{name}.interface");
                let interface = Interface::parse(text).ok_or_else(|| {
                    err(path, &entry, format!("\"{text}\" is not an interface (co-simulation, model-exchange)"))
                })?;
                if one_ode && interface != Interface::ModelExchange {
                    return Err(err(
                        path,
                        &entry,
                        "experiment.algorithm = \"one-ode\" integrates every instance's states in one ODE, as Model Exchange; \
                         a Co-Simulation instance cannot join it (leave out interface, or choose another algorithm)",
                    ));
                }
                fmu.with_interface(interface).map_err(|e| err(path, &entry, e.to_string()))?
            }
        };
        if spec.tolerance.is_some() && fmu.interface != Interface::ModelExchange {
            return Err(err(
                path,
                format!("instances.{name}.tolerance"),
                "a tolerance is for the harness's integrator of a Model Exchange instance; a Co-Simulation FMU integrates itself",
            ));
        }
        if let Some(t) = spec.tolerance.filter(|t| !(*t > 0.0 && *t < 1.0)) {
            return Err(err(path, format!("instances.{name}.tolerance"), format!("{t} is not in (0, 1)")));
        }
        // One library per FMU file and interface: the instances of one FMU
        // share its extraction, its dlopen and so its statics (as fmpy's
        // instances of one extracted FMU do; the road unit shares the tiles
        // of one track so), unless the FMU can be instantiated only once
        // per process: then each instance loads a copy of its own.
        let key = (std::fs::canonicalize(&fmu_path).unwrap_or_else(|_| fmu_path.clone()), fmu.interface);
        let fmu = if fmu.capabilities().can_be_instantiated_only_once_per_process == Some(true) {
            fmu
        } else {
            loaded.entry(key).or_insert(fmu).clone()
        };
        warn_rule_errors(&fmu_path, &fmu.warnings);
        let starts = spec
            .parameters
            .iter()
            .map(|(var, value)| {
                start(path, dir, (name.as_str(), instances.len()), &fmu, &fmu_path, (var.as_str(), value))
            })
            .collect::<Result<_, _>>()?;
        instances.push(Instance { name: name.clone(), fmu_path, fmu, starts, ledger: None, tolerance: spec.tolerance });
    }
    if instances.is_empty() {
        return Err(err(path, "instances", "the scenario has no instances"));
    }
    Ok(instances)
}

/// Ledgers name variables of their own instance: the scenario's, else the
/// roles the unit declares (docs/annotations.md).
fn ledgers(path: &Path, file: &ScenarioFile, instances: &mut [Instance]) -> Result<(), ScenarioError> {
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
            list.iter().map(|v| port(path, &entry, instances, &format!("{name}.{v}"))).collect()
        };
        let ledger =
            Ledger { injected: ports(&l.injected)?, stored: ports(&l.stored)?, dissipated: ports(&l.dissipated)? };
        instances[i].ledger = Some(ledger);
    }
    Ok(())
}

/// The connections (each input fed once) and the parameter connections.
fn connections(
    path: &Path,
    file: &ScenarioFile,
    instances: &[Instance],
) -> Result<(Vec<Connection>, Vec<Connection>), ScenarioError> {
    let mut connections = Vec::new();
    for (k, c) in file.connections.iter().enumerate() {
        connections.push(connection(path, &format!("connections[{k}]"), instances, c, false)?);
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
        parameter_connections.push(connection(path, &format!("parameter_connections[{k}]"), instances, c, true)?);
    }
    Ok((connections, parameter_connections))
}

fn bonds(path: &Path, file: &ScenarioFile, instances: &[Instance]) -> Result<Vec<Bond>, ScenarioError> {
    let mut bonds = Vec::new();
    for (k, b) in file.bonds.iter().enumerate() {
        let entry = format!("bonds[{k}] ({})", b.name);
        let side = |s: &BondSideFile| -> Result<BondSide, ScenarioError> {
            let effort = port(path, &entry, instances, &s.effort)?;
            let flow = port(path, &entry, instances, &s.flow)?;
            for p in [&effort, &flow] {
                if p.ty != BaseType::Real {
                    return Err(err(path, &entry, format!("{} is not Real", p.name)));
                }
            }
            Ok(BondSide { effort, flow, sign: s.sign })
        };
        bonds.push(Bond { name: b.name.clone(), a: side(&b.a)?, b: side(&b.b)? });
    }
    Ok(bonds)
}

/// What is recorded: every output (record_all) or the file's list.
fn record(path: &Path, file: &ScenarioFile, instances: &[Instance]) -> Result<Vec<Port>, ScenarioError> {
    let mut record = Vec::new();
    if file.record_all {
        for (i, inst) in instances.iter().enumerate() {
            for v in &inst.fmu.description.model_variables.variables {
                if matches!(v.causality, Causality::Output) && v.kind.base_type() != BaseType::String {
                    record.push(port_of(i, &VarName::new(&inst.name, &v.name), v));
                }
            }
        }
    } else {
        for (k, r) in file.record.iter().enumerate() {
            let p = port(path, &format!("record[{k}]"), instances, r)?;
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
    Ok(record)
}

/// One figure; the signals it is computed from are added to `record`.
fn figure(
    path: &Path,
    k: usize,
    f: &FigureFile,
    instances: &[Instance],
    record: &mut Vec<Port>,
) -> Result<Figure, ScenarioError> {
    let entry = format!("figures[{k}] ({})", f.name);
    let p = port(path, &entry, instances, &f.variable)?;
    // A Boolean counts as 0/1: its integral is the time it is true.
    if p.ty == BaseType::String {
        return Err(err(path, format!("figures[{k}]"), format!("{} is a String, not a number", p.name)));
    }
    match (f.paper, f.class) {
        (Some(_), None) => {
            return Err(err(
                path,
                &entry,
                "a paper value needs its class: class = \"reproduced\", \"paper_inconsistent\" or \"input_not_given\"",
            ))
        }
        (None, Some(_)) => return Err(err(path, &entry, "class is for a figure with a paper value")),
        _ => {}
    }
    if !record.contains(&p) {
        record.push(p.clone());
    }
    let reference = match (&f.reference, f.kind) {
        (Some(r), FigureKind::Seat) => {
            let rp = port(path, &format!("{entry}.reference"), instances, r)?;
            if !record.contains(&rp) {
                record.push(rp.clone());
            }
            Some(rp)
        }
        (None, FigureKind::Seat) => {
            return Err(err(path, &entry, "kind = \"seat\" needs reference = \"inst.var\" (the floor acceleration)"))
        }
        (Some(_), _) => return Err(err(path, &entry, "reference is for kind = \"seat\" only")),
        (None, _) => None,
    };
    Ok(Figure { spec: f.clone(), port: p, reference })
}

/// The parameters the measured-data loop may re-identify, with their bounds.
fn uncertain(path: &Path, file: &ScenarioFile, instances: &[Instance]) -> Result<Vec<(Port, f64, f64)>, ScenarioError> {
    let mut uncertain = Vec::new();
    for (name, [lo, hi]) in &file.uncertain {
        let entry = format!("uncertain.{name}");
        let p = port(path, &entry, instances, name)?;
        if p.causality != Causality::Parameter || p.ty != BaseType::Real {
            return Err(err(path, &entry, format!("{name} is not a Real parameter")));
        }
        if !(lo < hi) {
            return Err(err(path, &entry, format!("bounds [{lo}, {hi}] are not increasing")));
        }
        uncertain.push((p, *lo, *hi));
    }
    Ok(uncertain)
}

pub(super) fn resolve(path: &Path, file: ScenarioFile) -> Result<Scenario, ScenarioError> {
    let mut instances = instances(path, &file)?;
    ledgers(path, &file, &mut instances)?;
    let (connections, parameter_connections) = connections(path, &file, &instances)?;
    let bonds = bonds(path, &file, &instances)?;
    let mut record = record(path, &file, &instances)?;
    let figures = file
        .figures
        .iter()
        .enumerate()
        .map(|(k, f)| figure(path, k, f, &instances, &mut record))
        .collect::<Result<_, _>>()?;
    let uncertain = uncertain(path, &file, &instances)?;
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
