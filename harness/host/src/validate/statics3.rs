//! The FMI 3.0 description checks of `harness validate`: what the harness's
//! view of an FMI 3.0 description (`fmu::view3`) would otherwise drop or
//! misread without a word. Value references are FMI 3.0's addresses (unique
//! over all variables, and ModelStructure and `derivative` name variables
//! by them), so each reference must name a variable of the right kind:
//!
//! - `fmiVersion` 3.x, a non-empty instantiationToken, at least one of
//!   `<ModelExchange>` and `<CoSimulation>` (ScheduledExecution alone is
//!   not run by the harness), each modelIdentifier a C identifier;
//! - variable names and value references unique; exactly one variable of
//!   causality `independent`;
//! - a Float variable's `derivative` names another Float variable;
//! - ModelStructure: `Output` lists exactly the variables of causality
//!   `output`; a `ContinuousStateDerivative` names a Float variable with a
//!   `derivative` attribute whose state is a continuous Float variable;
//!   every reference of `InitialUnknown`, `EventIndicator` and of every
//!   `dependencies` list names a variable; an `EventIndicator` is a
//!   continuous Float variable; `dependenciesKind` has one entry per
//!   dependency;
//! - Model Exchange without `ContinuousStateDerivative` entries and without
//!   event indicators is reported (nothing for an integrator to do), as a
//!   warning.

use super::{Report, Severity};
use model_description::fmi3::{self as v3, Causality, Variability};
use std::collections::HashMap;

const CHECK: &str = "fmi3";

fn is_c_identifier(s: &str) -> bool {
    s.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn is_float(v: &v3::Variable) -> bool {
    matches!(v, v3::Variable::Float32(_) | v3::Variable::Float64(_))
}

fn derivative_of(v: &v3::Variable) -> Option<u32> {
    match v {
        v3::Variable::Float32(f) | v3::Variable::Float64(f) => f.derivative,
        _ => None,
    }
}

/// The FMI 3.0 checks; returns the number of errors found.
pub(super) fn check(md: &v3::ModelDescription, r: &mut Report) -> usize {
    let before = r.errors().count();
    let err = |r: &mut Report, m: String| r.push(Severity::Error, CHECK, m);
    if !md.fmi_version.starts_with("3.") {
        err(r, format!("fmiVersion=\"{}\" is not 3.x", md.fmi_version));
    }
    if md.instantiation_token.trim().is_empty() {
        err(r, "instantiationToken is empty: fmi3Instantiate* is given it to check the binary".into());
    }
    let interfaces = [
        ("ModelExchange", md.model_exchange.as_ref().map(|m| m.model_identifier.as_str())),
        ("CoSimulation", md.co_simulation.as_ref().map(|c| c.model_identifier.as_str())),
    ];
    if interfaces.iter().all(|(_, id)| id.is_none()) {
        err(
            r,
            if md.scheduled_execution.is_some() {
                "only <ScheduledExecution>: the harness runs Model Exchange and Co-Simulation".into()
            } else {
                "neither <ModelExchange> nor <CoSimulation>: no interface to run".into()
            },
        );
    }
    for (element, id) in interfaces {
        if let Some(id) = id.filter(|id| !is_c_identifier(id)) {
            err(r, format!("<{element}> modelIdentifier=\"{id}\" is not a C identifier, so it cannot name the binary"));
        }
    }

    let vars = &md.model_variables.variables;
    let mut by_vr: HashMap<u32, &v3::Variable> = HashMap::new();
    let mut by_name: HashMap<&str, u32> = HashMap::new();
    for v in vars {
        let c = v.common();
        if let Some(other) = by_vr.insert(c.value_reference, v) {
            err(
                r,
                format!(
                    "valueReference {} is used by \"{}\" and \"{}\": FMI 3.0 value references are unique",
                    c.value_reference,
                    other.common().name,
                    c.name
                ),
            );
        }
        if by_name.insert(c.name, c.value_reference).is_some() {
            err(r, format!("the variable name \"{}\" is used twice", c.name));
        }
    }
    let independent = vars.iter().filter(|v| v.common().causality == Causality::Independent).count();
    if independent != 1 {
        err(r, format!("{independent} variables of causality \"independent\"; FMI 3.0 requires exactly one (time)"));
    }
    for v in vars {
        let Some(d) = derivative_of(v) else { continue };
        let name = v.common().name;
        match by_vr.get(&d) {
            None => err(r, format!("\"{name}\": derivative=\"{d}\" is not the valueReference of a variable")),
            Some(s) if !is_float(s) => err(
                r,
                format!(
                    "\"{name}\": derivative=\"{d}\" names \"{}\", a {}; the state must be a Float variable",
                    s.common().name,
                    s.element_name()
                ),
            ),
            Some(s) if s.common().value_reference == v.common().value_reference => {
                err(r, format!("\"{name}\": derivative=\"{d}\" names the variable itself"))
            }
            Some(_) => {}
        }
    }

    let s = &md.model_structure;
    let name_of = |vr: u32| by_vr.get(&vr).map(|v| v.common().name.to_string());
    let listed = |r: &mut Report, list: &str, u: &v3::Unknown| -> Option<&v3::Variable> {
        let v = by_vr.get(&u.value_reference).copied();
        if v.is_none() {
            r.push(
                Severity::Error,
                CHECK,
                format!("ModelStructure/{list} valueReference=\"{}\" names no variable", u.value_reference),
            );
        }
        for &d in u.dependencies.iter().flatten() {
            if !by_vr.contains_key(&d) {
                r.push(
                    Severity::Error,
                    CHECK,
                    format!(
                        "ModelStructure/{list} of {}: dependency {d} names no variable",
                        name_of(u.value_reference).unwrap_or_else(|| u.value_reference.to_string())
                    ),
                );
            }
        }
        if let (Some(d), Some(k)) = (&u.dependencies, &u.dependencies_kind) {
            if d.len() != k.len() {
                r.push(
                    Severity::Error,
                    CHECK,
                    format!(
                        "ModelStructure/{list} of {}: {} dependencies but {} dependenciesKind",
                        name_of(u.value_reference).unwrap_or_else(|| u.value_reference.to_string()),
                        d.len(),
                        k.len()
                    ),
                );
            }
        }
        v
    };
    let mut outputs = Vec::new();
    for u in &s.outputs {
        if let Some(v) = listed(r, "Output", u) {
            if v.common().causality != Causality::Output {
                err(
                    r,
                    format!("ModelStructure/Output lists \"{}\", which is not of causality output", v.common().name),
                );
            }
            outputs.push(u.value_reference);
        }
    }
    for v in vars.iter().filter(|v| v.common().causality == Causality::Output) {
        if !outputs.contains(&v.common().value_reference) {
            err(r, format!("the output \"{}\" is not listed in ModelStructure/Output", v.common().name));
        }
    }
    let mut states = 0;
    for u in &s.continuous_state_derivatives {
        let Some(v) = listed(r, "ContinuousStateDerivative", u) else { continue };
        let name = v.common().name;
        match derivative_of(v).and_then(|d| by_vr.get(&d)) {
            None => err(
                r,
                format!("ModelStructure/ContinuousStateDerivative lists \"{name}\", which has no derivative attribute naming its state"),
            ),
            Some(x) if !is_float(x) || x.variability() != Variability::Continuous => err(
                r,
                format!(
                    "ModelStructure/ContinuousStateDerivative \"{name}\": its state \"{}\" is not a continuous Float variable",
                    x.common().name
                ),
            ),
            Some(_) => states += 1,
        }
    }
    for u in &s.initial_unknowns {
        listed(r, "InitialUnknown", u);
    }
    for u in &s.event_indicators {
        let Some(v) = listed(r, "EventIndicator", u) else { continue };
        if !is_float(v) || v.variability() != Variability::Continuous {
            err(r, format!("ModelStructure/EventIndicator \"{}\" is not a continuous Float variable", v.common().name));
        }
    }
    for u in &s.clocked_states {
        listed(r, "ClockedState", u);
    }
    if md.model_exchange.is_some() && s.continuous_state_derivatives.is_empty() && s.event_indicators.is_empty() {
        r.push(
            Severity::Warning,
            CHECK,
            "Model Exchange with no ContinuousStateDerivative and no EventIndicator: nothing for an integrator to do",
        );
    }
    let errors = r.errors().count() - before;
    if errors == 0 {
        r.push(
            Severity::Info,
            CHECK,
            format!(
                "the FMI 3.0 description is consistent: {} variables with unique value references, {} outputs, {states} continuous states, {} event indicators",
                vars.len(),
                outputs.len(),
                s.event_indicators.len()
            ),
        );
    }
    errors
}
