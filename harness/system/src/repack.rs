//! Re-packaging an FMU of this project with other parameter start values (a
//! calibrated FMU: see fmu-builder's calibration module). The description gets the
//! new start values and a recomputed GUID, and is also written to
//! `resources/calibration.xml`, where the binary reads it; every other entry
//! is copied as it is. Only FMUs built with fmu-builder accept it.

use crate::scenario::{Instance, StartValue};
use harness_host::archive;
use harness_host::fmu::LoadError;
use model_description as md;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why an FMU could not be repacked.
#[derive(Debug, thiserror::Error)]
pub enum RepackError {
    /// The source archive could not be read (within the limits of every archive).
    #[error(transparent)]
    Read(#[from] LoadError),
    #[error("{path}: no variable '{name}'")]
    NoVariable { path: PathBuf, name: String },
    #[error("{path}: '{name}' is not a parameter")]
    NotAParameter { path: PathBuf, name: String },
    #[error("{path}: '{name}' has another type than {value:?}")]
    WrongType { path: PathBuf, name: String, value: StartValue },
    #[error("{path}: entry {entry}: {reason}")]
    Entry { path: PathBuf, entry: String, reason: String },
    #[error("{path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("{path}: {source}")]
    Zip { path: PathBuf, source: zip::result::ZipError },
    #[error(transparent)]
    Description(#[from] md::Error),
    /// A file to add under `resources/` whose name the FMU uses already.
    #[error("{path}: {entry} is in the FMU already; the file {} cannot go there", .file.display())]
    ResourceTaken { path: PathBuf, entry: String, file: PathBuf },
    #[error("{path}: {source}")]
    ReadFile { path: PathBuf, source: std::io::Error },
    /// Two files named by String parameters with one file name: both would
    /// be `resources/<name>` of the FMU.
    #[error("{path}: {first} and {second} have one file name; the FMU carries both in resources/")]
    FileName { path: PathBuf, first: String, second: String },
}

/// Whether `inst`'s FMU was built by fmu-builder: its binary accepts a
/// re-packaged description and opens a relative file name in its resources.
pub fn ours(inst: &Instance) -> bool {
    inst.fmu.description.generation_tool.as_deref().is_some_and(|t| t.starts_with("fmu-builder"))
}

/// The files the String parameters of a unit of this project name (a road's
/// `table_file`; the scenario, or `--set`, resolved a relative name to an
/// absolute path): each goes into the FMU's `resources/` under its file
/// name, and the value becomes that name, which the unit opens in its
/// resources folder wherever the FMU is run (an SSP archive's component,
/// `harness repack`'s output). Returns `(name, file)` for
/// [`with_start_values_and_files`]. An FMU of another tool keeps the path as
/// it is.
pub fn carried_files(
    inst: &Instance,
    values: &mut [(String, StartValue)],
) -> Result<Vec<(String, PathBuf)>, RepackError> {
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    if !ours(inst) {
        return Ok(files);
    }
    for (name, value) in values.iter_mut() {
        let is_parameter = inst.fmu.description.variable(name).is_some_and(|v| v.causality == md::Causality::Parameter);
        let StartValue::String(text) = value else { continue };
        let path = Path::new(text.as_str());
        let Some(file_name) = path.file_name().and_then(|f| f.to_str()) else { continue };
        if !is_parameter || !path.is_absolute() || !path.is_file() {
            continue;
        }
        let file_name = file_name.to_string();
        match files.iter().find(|(n, _)| *n == file_name) {
            Some((_, other)) if other != path => {
                return Err(RepackError::FileName {
                    path: inst.fmu_path.clone(),
                    first: other.display().to_string(),
                    second: text.clone(),
                })
            }
            Some(_) => {}
            None => files.push((file_name.clone(), path.to_path_buf())),
        }
        *value = StartValue::String(file_name);
    }
    Ok(files)
}

/// Writes `dst`: `src` with the given parameter start values. The source is
/// read within the limits of every archive the harness opens
/// (harness_host::archive); its binary is not loaded.
pub fn with_start_values(src: &Path, dst: &Path, values: &[(String, StartValue)]) -> Result<(), RepackError> {
    with_start_values_and_files(src, dst, values, &[])
}

/// [`with_start_values`], and each `(name, file)` of `files` copied to
/// `resources/<name>`, where the unit opens a relative file name (a road's
/// `table_file`, fmu-builder's `Values::file`). A name the FMU has already
/// (its `calibration.xml` among them) is refused.
pub fn with_start_values_and_files(
    src: &Path,
    dst: &Path,
    values: &[(String, StartValue)],
    files: &[(String, PathBuf)],
) -> Result<(), RepackError> {
    let mut archive = archive::open_archive(src)?;
    archive::check_entries(src, &mut archive)?;
    let mut desc = archive::read_description(src, &mut archive)?;
    for (name, file) in files {
        let entry = format!("resources/{name}");
        if name == md::CALIBRATION_FILE || archive.index_for_name(&entry).is_some() {
            return Err(RepackError::ResourceTaken { path: src.to_path_buf(), entry, file: file.clone() });
        }
    }
    for (name, value) in values {
        let v = desc
            .model_variables
            .variables
            .iter_mut()
            .find(|v| &v.name == name)
            .ok_or_else(|| RepackError::NoVariable { path: src.to_path_buf(), name: name.clone() })?;
        if v.causality != md::Causality::Parameter {
            return Err(RepackError::NotAParameter { path: src.to_path_buf(), name: name.clone() });
        }
        match (&mut v.kind, value) {
            (md::VariableKind::Real(r), StartValue::Real(x)) => r.start = Some(*x),
            (md::VariableKind::Integer(r), StartValue::Integer(x)) => r.start = Some(*x),
            (md::VariableKind::Enumeration(r), StartValue::Integer(x)) => r.start = Some(*x),
            (md::VariableKind::Boolean(r), StartValue::Boolean(x)) => r.start = Some(*x),
            (md::VariableKind::String(r), StartValue::String(x)) => r.start = Some(x.clone()),
            _ => {
                return Err(RepackError::WrongType {
                    path: src.to_path_buf(),
                    name: name.clone(),
                    value: value.clone(),
                })
            }
        }
    }
    desc.guid = md::guid_of(&desc);
    let xml = md::to_xml(&desc)?;
    let write = |source| RepackError::Write { path: dst.to_path_buf(), source };
    let zip_err = |source| RepackError::Zip { path: dst.to_path_buf(), source };
    let out = std::fs::File::create(dst).map_err(write)?;
    let mut zip = zip::ZipWriter::new(out);
    let calibration = format!("resources/{}", md::CALIBRATION_FILE);
    let opts = |mode: u32| {
        zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(mode)
    };
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).map_err(|source| RepackError::Zip { path: src.to_path_buf(), source })?;
        let name = entry.name().map_err(|source| RepackError::Zip { path: src.to_path_buf(), source })?.to_string();
        if name == calibration {
            continue; // replaced below
        }
        zip.start_file(name.as_str(), opts(entry.unix_mode().unwrap_or(0o644))).map_err(zip_err)?;
        if name == "modelDescription.xml" {
            zip.write_all(xml.as_bytes()).map_err(write)?;
        } else {
            archive::copy_bounded(&mut entry, &mut zip).map_err(|e| RepackError::Entry {
                path: src.to_path_buf(),
                entry: name.clone(),
                reason: e.to_string(),
            })?;
        }
    }
    zip.start_file(calibration.as_str(), opts(0o644)).map_err(zip_err)?;
    zip.write_all(xml.as_bytes()).map_err(write)?;
    for (name, file) in files {
        let entry = format!("resources/{name}");
        let data = std::fs::read(file).map_err(|source| RepackError::ReadFile { path: file.clone(), source })?;
        zip.start_file(entry.as_str(), opts(0o644)).map_err(zip_err)?;
        zip.write_all(&data).map_err(write)?;
    }
    zip.finish().map_err(zip_err)?;
    Ok(())
}
