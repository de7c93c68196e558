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

/// The GUID fmi2Instantiate was given and the binary's own, which differ.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GuidMismatch {
    pub given: String,
    pub compiled: String,
}

impl std::fmt::Display for GuidMismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "fmuGUID {} does not match this binary's {}", self.given, self.compiled)
    }
}

/// Why the calibrated description beside the binary is not accepted: the
/// file, the GUIDs, the variable that differs; the I/O and XML errors are
/// kept as the sources.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("'{uri}' is not a file URI")]
    NotFileUri { uri: String },
    #[error("the resource URI is not UTF-8")]
    UriNotUtf8(#[source] std::string::FromUtf8Error),
    #[error("{mismatch}, and {} (a calibrated description?) cannot be read: {source}", .path.display())]
    Unreadable { mismatch: GuidMismatch, path: PathBuf, source: std::io::Error },
    #[error("{mismatch}, and {}: {source}", .path.display())]
    Unparsable { mismatch: GuidMismatch, path: PathBuf, source: md::Error },
    #[error("{mismatch}, nor that of {} ({theirs})", .path.display())]
    OtherGuid { mismatch: GuidMismatch, path: PathBuf, theirs: String },
    #[error("{mismatch}; {} has it, but its GUID is not the hash of its content: it was edited without recomputing the GUID", .path.display())]
    GuidNotHash { mismatch: GuidMismatch, path: PathBuf },
    #[error("{} has {theirs} variables, this binary {ours}", .path.display())]
    VariableCount { path: PathBuf, theirs: usize, ours: usize },
    #[error("{}: variable '{theirs}' where this binary has '{ours}'", .path.display())]
    VariableName { path: PathBuf, theirs: String, ours: String },
    #[error("{}: '{name}' differs from this binary's and is not a parameter", .path.display())]
    NotAParameter { path: PathBuf, name: String },
    #[error("a calibrated start value is missing")]
    MissingStart { path: PathBuf, name: String },
    #[error("{}: '{name}' has another type than in this binary", .path.display())]
    OtherType { path: PathBuf, name: String },
    #[error("{} differs from this binary's description in more than parameter start values", .path.display())]
    NotOnlyStarts { path: PathBuf },
}

/// The resources folder from its `file:` URI (with %-escapes; on Windows
/// `file:///C:/dir` is `C:/dir`).
pub(crate) fn resources_of(resource_uri: &str) -> Result<PathBuf, CalibrationError> {
    let path = resource_uri
        .strip_prefix("file://")
        .or_else(|| resource_uri.strip_prefix("file:"))
        .ok_or_else(|| CalibrationError::NotFileUri { uri: resource_uri.to_string() })?;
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
    let path = String::from_utf8(decoded).map_err(CalibrationError::UriNotUtf8)?;
    let drive = path.as_bytes().get(1..3).is_some_and(|b| b[0].is_ascii_alphabetic() && b[1] == b':');
    if cfg!(windows) && path.starts_with('/') && drive {
        return Ok(PathBuf::from(&path[1..]));
    }
    Ok(PathBuf::from(path))
}

/// The start values of the calibrated description beside the binary.
pub fn calibrated_starts(
    compiled: &md::ModelDescription,
    resource_uri: &str,
    guid: &str,
) -> Result<Vec<Start>, CalibrationError> {
    let path = resources_of(resource_uri)?.join(FILE);
    let mismatch = GuidMismatch { given: guid.to_string(), compiled: compiled.guid.clone() };
    let xml = match std::fs::read_to_string(&path) {
        Ok(xml) => xml,
        Err(source) => return Err(CalibrationError::Unreadable { mismatch, path, source }),
    };
    let theirs = match md::from_str(&xml) {
        Ok(d) => d,
        Err(source) => return Err(CalibrationError::Unparsable { mismatch, path, source }),
    };
    if theirs.guid != guid {
        return Err(CalibrationError::OtherGuid { mismatch, path, theirs: theirs.guid });
    }
    if guid_of(&theirs) != theirs.guid {
        return Err(CalibrationError::GuidNotHash { mismatch, path });
    }
    // Everything but the parameters' start values must be as compiled.
    let mut a = compiled.clone();
    let mut b = theirs.clone();
    a.guid.clear();
    b.guid.clear();
    let (va, vb) = (&mut a.model_variables.variables, &mut b.model_variables.variables);
    if va.len() != vb.len() {
        return Err(CalibrationError::VariableCount { path, theirs: vb.len(), ours: va.len() });
    }
    let mut starts = Vec::new();
    for (x, y) in va.iter_mut().zip(vb.iter_mut()) {
        if x.name != y.name {
            return Err(CalibrationError::VariableName { path, theirs: y.name.clone(), ours: x.name.clone() });
        }
        if x.kind == y.kind {
            continue;
        }
        if x.causality != md::Causality::Parameter {
            return Err(CalibrationError::NotAParameter { path, name: x.name.clone() });
        }
        let vr = x.value_reference;
        let missing = || CalibrationError::MissingStart { path: path.clone(), name: x.name.clone() };
        let start = match (&mut x.kind, &y.kind) {
            (md::VariableKind::Real(p), md::VariableKind::Real(q)) => {
                p.start = q.start;
                Start::Real(vr, q.start.ok_or_else(missing)?)
            }
            (md::VariableKind::Integer(p), md::VariableKind::Integer(q)) => {
                p.start = q.start;
                Start::Integer(vr, q.start.ok_or_else(missing)?)
            }
            (md::VariableKind::Enumeration(p), md::VariableKind::Enumeration(q)) => {
                p.start = q.start;
                Start::Integer(vr, q.start.ok_or_else(missing)?)
            }
            (md::VariableKind::Boolean(p), md::VariableKind::Boolean(q)) => {
                p.start = q.start;
                Start::Boolean(vr, q.start.ok_or_else(missing)?)
            }
            (md::VariableKind::String(p), md::VariableKind::String(q)) => {
                p.start = q.start.clone();
                Start::String(vr, q.start.clone().ok_or_else(missing)?)
            }
            _ => return Err(CalibrationError::OtherType { path, name: x.name.clone() }),
        };
        starts.push(start);
    }
    if a != b {
        return Err(CalibrationError::NotOnlyStarts { path });
    }
    Ok(starts)
}
