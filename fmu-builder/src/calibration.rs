//! Calibrated FMUs: a unit re-packaged with other start values (the
//! measured-data loop's fitted parameters), so that the effect travels to
//! fmpy or any other tool without rebuilding the binary.
//!
//! The binary knows its own description. When `fmi2Instantiate` is given
//! another GUID, it reads `calibration.xml` in the FMU's resources folder (a
//! copy of the re-packaged `modelDescription.xml`: every tool hands its
//! location to the FMU, and some, fmpy among them, extract nothing else
//! beside the binary) and accepts it only if (1) its GUID is the one given, (2) its GUID is the hash
//! of its own content (it was written by a tool that recomputed it, not edited
//! by hand), and (3) it differs from the compiled description in the start
//! values of parameters only. Those start values then replace the defaults.
//! A description edited without changing the GUID is, to the binary, its own:
//! the compiled values are used (re-package with `harness::repack` instead).

use crate::describe::guid_of;
use model_description as md;
use std::path::PathBuf;

/// A start value of the calibrated description that differs from the compiled one.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    Real(u32, f64),
    Integer(u32, i32),
    Boolean(u32, bool),
    String(u32, String),
}

/// The name of the calibrated description in the resources folder.
pub const FILE: &str = model_description::CALIBRATION_FILE;

/// The resources folder from its `file:` URI (with %-escapes).
fn resources_of(resource_uri: &str) -> Result<PathBuf, String> {
    let path = resource_uri
        .strip_prefix("file://")
        .or_else(|| resource_uri.strip_prefix("file:"))
        .ok_or_else(|| format!("'{resource_uri}' is not a file URI"))?;
    let bytes = path.as_bytes();
    let mut decoded = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let Ok(b) = u8::from_str_radix(&path[i + 1..i + 3], 16) {
                decoded.push(b);
                i += 3;
                continue;
            }
        }
        decoded.push(bytes[i]);
        i += 1;
    }
    Ok(PathBuf::from(String::from_utf8(decoded).map_err(|_| "the resource URI is not UTF-8".to_string())?))
}

/// The start values of the calibrated description beside the binary.
pub fn calibrated_starts(
    compiled: &md::ModelDescription,
    resource_uri: &str,
    guid: &str,
) -> Result<Vec<Start>, String> {
    let path = resources_of(resource_uri)?.join(FILE);
    let mismatch = format!("fmuGUID {guid} does not match this binary's {}", compiled.guid);
    let xml = std::fs::read_to_string(&path)
        .map_err(|e| format!("{mismatch}, and {} (a calibrated description?) cannot be read: {e}", path.display()))?;
    let theirs = md::from_str(&xml).map_err(|e| format!("{mismatch}, and {}: {e}", path.display()))?;
    if theirs.guid != guid {
        return Err(format!("{mismatch}, nor that of {} ({})", path.display(), theirs.guid));
    }
    if guid_of(&theirs) != theirs.guid {
        return Err(format!("{mismatch}; {} has it, but its GUID is not the hash of its content: it was edited without recomputing the GUID", path.display()));
    }
    // Everything but the parameters' start values must be as compiled.
    let mut a = compiled.clone();
    let mut b = theirs.clone();
    a.guid.clear();
    b.guid.clear();
    let (va, vb) = (&mut a.model_variables.variables, &mut b.model_variables.variables);
    if va.len() != vb.len() {
        return Err(format!("{} has {} variables, this binary {}", path.display(), vb.len(), va.len()));
    }
    let mut starts = Vec::new();
    for (x, y) in va.iter_mut().zip(vb.iter_mut()) {
        if x.name != y.name {
            return Err(format!("{}: variable '{}' where this binary has '{}'", path.display(), y.name, x.name));
        }
        if x.kind == y.kind {
            continue;
        }
        if x.causality != md::Causality::Parameter {
            return Err(format!("{}: '{}' differs from this binary's and is not a parameter", path.display(), x.name));
        }
        let vr = x.value_reference;
        let start = match (&mut x.kind, &y.kind) {
            (md::VariableKind::Real(p), md::VariableKind::Real(q)) => {
                p.start = q.start;
                Start::Real(vr, q.start.ok_or("a calibrated start value is missing")?)
            }
            (md::VariableKind::Integer(p), md::VariableKind::Integer(q)) => {
                p.start = q.start;
                Start::Integer(vr, q.start.ok_or("a calibrated start value is missing")?)
            }
            (md::VariableKind::Enumeration(p), md::VariableKind::Enumeration(q)) => {
                p.start = q.start;
                Start::Integer(vr, q.start.ok_or("a calibrated start value is missing")?)
            }
            (md::VariableKind::Boolean(p), md::VariableKind::Boolean(q)) => {
                p.start = q.start;
                Start::Boolean(vr, q.start.ok_or("a calibrated start value is missing")?)
            }
            (md::VariableKind::String(p), md::VariableKind::String(q)) => {
                p.start = q.start.clone();
                Start::String(vr, q.start.clone().ok_or("a calibrated start value is missing")?)
            }
            _ => return Err(format!("{}: '{}' has another type than in this binary", path.display(), x.name)),
        };
        starts.push(start);
    }
    if a != b {
        return Err(format!(
            "{} differs from this binary's description in more than parameter start values",
            path.display()
        ));
    }
    Ok(starts)
}
