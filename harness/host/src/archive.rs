//! The one ZIP reader: an FMU (or any archive the harness opens) read within
//! limits on sizes, ratios and entry paths, so that a hostile archive is
//! refused before anything is written.

use std::io::Read;
use std::path::{Path, PathBuf};

use model_description::ModelDescription;

use crate::fmu::LoadError;

/// The most bytes the entries of an FMU may extract to, all together
/// (1 GiB; the environment variable `HARNESS_MAX_EXTRACTED_BYTES` sets
/// another). A ZIP bomb is refused before anything is written.
pub const MAX_EXTRACTED_BYTES: u64 = 1 << 30;
/// The most bytes `modelDescription.xml` may have (64 MiB; the largest
/// description of the Modelica Association's cross-check FMUs is under 20 MB).
pub const MAX_DESCRIPTION_BYTES: u64 = 64 << 20;
/// The highest ratio of an entry's extracted size to its compressed size,
/// for entries over [`RATIO_FROM_BYTES`]: deflate reaches about 1030:1 on
/// zeros, binaries and descriptions stay under 30:1.
pub const MAX_RATIO: u64 = 200;
/// Entries up to this size are not held to [`MAX_RATIO`] (1 MiB).
pub const RATIO_FROM_BYTES: u64 = 1 << 20;

/// The limit on the extracted size in force.
pub fn max_extracted_bytes() -> u64 {
    std::env::var("HARNESS_MAX_EXTRACTED_BYTES").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(MAX_EXTRACTED_BYTES)
}

/// Why an entry's path is refused: absolute (`/x`, `\\x`, `C:`), or with a
/// `..` component. The same rule for `info`, `run` and `validate`.
pub fn entry_path_problem(name: &str) -> Option<&'static str> {
    let b = name.as_bytes();
    if name.starts_with('/') || name.starts_with('\\') || (b.len() >= 2 && b[1] == b':') {
        return Some("has an absolute path; FMU paths are relative to the archive root");
    }
    if name.split(['/', '\\']).any(|c| c == "..") {
        return Some("has a \"..\" component; it would be extracted outside the FMU folder");
    }
    None
}

/// Checks the sizes the archive declares, without extracting anything: no
/// entry over the ratio, the description under its cap, the total under
/// [`max_extracted_bytes`]. The extraction then holds every entry to its
/// declared size (a header that lies is caught while copying).
pub fn check_sizes<R: std::io::Read + std::io::Seek>(
    path: &Path,
    archive: &mut zip::ZipArchive<R>,
) -> Result<(), LoadError> {
    let limit = max_extracted_bytes();
    let mut total: u64 = 0;
    for i in 0..archive.len() {
        let Ok(entry) = archive.by_index_raw(i) else { continue };
        let name = entry.name().map(|n| n.to_string()).unwrap_or_else(|_| format!("#{i}"));
        let size = entry.size();
        let packed = entry.compressed_size().max(1);
        if size > RATIO_FROM_BYTES && size / packed > MAX_RATIO {
            return Err(LoadError::TooLarge {
                path: path.to_path_buf(),
                reason: format!(
                    "entry \"{name}\" extracts to {size} bytes from {packed}, a ratio of {}:1 (the limit is {MAX_RATIO}:1 for entries over {RATIO_FROM_BYTES} bytes): a ZIP bomb?",
                    size / packed
                ),
            });
        }
        if name == "modelDescription.xml" && size > MAX_DESCRIPTION_BYTES {
            return Err(LoadError::TooLarge {
                path: path.to_path_buf(),
                reason: format!("modelDescription.xml has {size} bytes; the limit is {MAX_DESCRIPTION_BYTES} bytes"),
            });
        }
        total = total.saturating_add(size);
        if total > limit {
            return Err(LoadError::TooLarge {
                path: path.to_path_buf(),
                reason: format!(
                    "the entries extract to more than {limit} bytes (at \"{name}\"); set HARNESS_MAX_EXTRACTED_BYTES to allow more"
                ),
            });
        }
    }
    Ok(())
}

/// Why an entry could not be copied out of an archive.
#[derive(Debug, thiserror::Error)]
pub enum CopyError {
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A header that understates the size.
    #[error("is larger than its declared uncompressed size ({declared} bytes)")]
    Larger { declared: u64 },
}

/// Why an entry could not be read whole.
#[derive(Debug, thiserror::Error)]
enum ReadEntryError {
    #[error("it has {size} bytes; the limit is {max} bytes")]
    TooLarge { size: u64, max: u64 },
    #[error(transparent)]
    Copy(#[from] CopyError),
}

/// Copies an entry into `out`, at most its declared size: more is refused
/// (a header that understates the size).
pub fn copy_bounded(
    entry: &mut zip::read::ZipFile<'_, impl std::io::Read>,
    out: &mut impl std::io::Write,
) -> Result<u64, CopyError> {
    let declared = entry.size();
    let n = std::io::copy(&mut entry.take(declared.saturating_add(1)), out)?;
    if n > declared {
        return Err(CopyError::Larger { declared });
    }
    Ok(n)
}

/// Reads the whole entry `name` of an archive (at most `max` bytes), or None if there is none.
fn read_entry<R: std::io::Read + std::io::Seek>(
    archive: &mut zip::ZipArchive<R>,
    name: &str,
    max: u64,
) -> Option<Result<Vec<u8>, ReadEntryError>> {
    let mut file = archive.by_name(name).ok()?;
    if file.size() > max {
        return Some(Err(ReadEntryError::TooLarge { size: file.size(), max }));
    }
    let mut bytes = Vec::new();
    Some(copy_bounded(&mut file, &mut bytes).map(|_| bytes).map_err(ReadEntryError::from))
}

/// The sizes and the entry paths of an archive, before anything is read.
pub fn check_entries<R: std::io::Read + std::io::Seek>(
    path: &Path,
    archive: &mut zip::ZipArchive<R>,
) -> Result<(), LoadError> {
    check_sizes(path, archive)?;
    for i in 0..archive.len() {
        let Ok(entry) = archive.by_index_raw(i) else { continue };
        let Ok(name) = entry.name() else { continue };
        if let Some(problem) = entry_path_problem(&name) {
            return Err(LoadError::BadEntry {
                path: path.to_path_buf(),
                entry: name.to_string(),
                reason: problem.into(),
            });
        }
    }
    Ok(())
}

/// Opens an FMU file as a ZIP archive.
pub fn open_archive(path: &Path) -> Result<zip::ZipArchive<std::fs::File>, LoadError> {
    let file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(LoadError::MissingFile { path: path.to_path_buf() })
        }
        Err(e) => return Err(LoadError::Unreadable { path: path.to_path_buf(), reason: e.to_string() }),
    };
    if file.metadata().is_ok_and(|m| m.is_dir()) {
        return Err(LoadError::Unreadable {
            path: path.to_path_buf(),
            reason: "it is a directory, not an .fmu file".into(),
        });
    }
    zip::ZipArchive::new(file).map_err(|e| LoadError::NotZip { path: path.to_path_buf(), reason: e.to_string() })
}

/// Reads `modelDescription.xml` from the root of an archive (with a hint if
/// it is elsewhere, e.g. the FMU was zipped with its enclosing folder).
pub fn read_description<R: std::io::Read + std::io::Seek>(
    path: &Path,
    archive: &mut zip::ZipArchive<R>,
) -> Result<ModelDescription, LoadError> {
    let text = read_description_text(path, archive)?;
    model_description::from_str(&text)
        .map_err(|e| LoadError::Description { path: path.to_path_buf(), message: e.to_string() })
}

/// The text of `modelDescription.xml` (the limits, the hint and the errors
/// of [`read_description`]), whatever its FMI version.
pub fn read_description_text<R: std::io::Read + std::io::Seek>(
    path: &Path,
    archive: &mut zip::ZipArchive<R>,
) -> Result<String, LoadError> {
    let bytes = match read_entry(archive, "modelDescription.xml", MAX_DESCRIPTION_BYTES) {
        Some(Ok(b)) => b,
        Some(Err(e)) => {
            return Err(LoadError::Extract {
                path: path.to_path_buf(),
                entry: "modelDescription.xml".into(),
                reason: e.to_string(),
            })
        }
        None => {
            let elsewhere: Vec<String> = archive
                .file_names()
                .filter_map(|n| n.ok().map(|n| n.to_string()))
                .filter(|n| n.ends_with("modelDescription.xml") || n.eq_ignore_ascii_case("modelDescription.xml"))
                .collect();
            let hint = match elsewhere.first() {
                Some(n) => format!(
                    " (there is \"{n}\"; it must be exactly \"modelDescription.xml\" at the root: zip the FMU's contents, not its folder)"
                ),
                None => String::new(),
            };
            return Err(LoadError::NoDescription { path: path.to_path_buf(), hint });
        }
    };
    String::from_utf8(bytes)
        .map_err(|e| LoadError::Description { path: path.to_path_buf(), message: format!("not UTF-8: {e}") })
}

/// Writes the entry `resources/<name>` of the FMU at `path` to `dir/<name>`
/// and returns that file: where the FMU's unit would open the relative file
/// name `name` (fmu-builder's `Values::file`), for a run of the unit outside
/// the FMU (the in-process reference). None when `name` is not a bare file
/// name or the FMU has no such entry.
pub fn extract_resource(path: &Path, name: &str, dir: &Path) -> Result<Option<PathBuf>, LoadError> {
    let bare = Path::new(name).file_name().is_some_and(|f| f == std::ffi::OsStr::new(name));
    if !bare || name == ".." {
        return Ok(None);
    }
    let mut archive = open_archive(path)?;
    check_entries(path, &mut archive)?;
    let entry_name = format!("resources/{name}");
    let Ok(mut entry) = archive.by_name(&entry_name) else { return Ok(None) };
    let fail = |reason: String| LoadError::Extract { path: path.to_path_buf(), entry: entry_name.clone(), reason };
    let target = dir.join(name);
    let mut out = std::fs::File::create(&target).map_err(|e| fail(format!("{}: {e}", target.display())))?;
    copy_bounded(&mut entry, &mut out).map_err(|e| fail(e.to_string()))?;
    Ok(Some(target))
}

/// Extracts every entry of the archive under `dir`, refusing entries that
/// would land outside it (absolute paths, `..`).
pub fn extract(path: &Path, archive: &mut zip::ZipArchive<std::fs::File>, dir: &Path) -> Result<(), LoadError> {
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).map_err(|e| LoadError::Extract {
            path: path.to_path_buf(),
            entry: format!("#{i}"),
            reason: e.to_string(),
        })?;
        let name = entry.name().map(|n| n.to_string()).unwrap_or_else(|_| format!("#{i}"));
        let fail = |reason: String| LoadError::Extract { path: path.to_path_buf(), entry: name.clone(), reason };
        if let Some(problem) = entry_path_problem(&name) {
            return Err(LoadError::BadEntry { path: path.to_path_buf(), entry: name, reason: problem.into() });
        }
        let Some(relative) = entry.enclosed_name() else {
            return Err(fail("the path is absolute or leaves the archive with \"..\"".into()));
        };
        let target = dir.join(relative);
        if entry.is_dir() {
            std::fs::create_dir_all(&target).map_err(|e| fail(e.to_string()))?;
            continue;
        }
        if entry.is_symlink() {
            // Not needed by any FMU, and a link could point anywhere: skip it.
            log::warn!(target: "harness", "{}: skipping symbolic link \"{name}\"", path.display());
            continue;
        }
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent).map_err(|e| fail(e.to_string()))?;
        }
        let mut out = std::fs::File::create(&target).map_err(|e| fail(e.to_string()))?;
        copy_bounded(&mut entry, &mut out).map_err(|e| fail(e.to_string()))?;
    }
    Ok(())
}
