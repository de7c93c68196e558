//! The static checks of `harness validate`: the archive, the description
//! and its rule check, the binaries of every platform folder (read, not
//! loaded), in this process.

use super::{Report, Severity};
use crate::archive;
use crate::fmu::{self, Interface, PLATFORM};
use std::path::Path;

/// The platform folders FMI 2.0 names (x86 only: "32" is 32-bit x86, "64" 64-bit x86).
const PLATFORMS: &[&str] = &["win32", "win64", "linux32", "linux64", "darwin32", "darwin64"];
/// FMI 3.0's platform tuples `<arch>-<sys>` (FMI 3.0 section 2.5.1.4.1),
/// which FMI 2.0.4 (section 2.3) prescribes for every other platform.
const TUPLE_ARCHITECTURES: &[&str] = &["aarch32", "aarch64", "riscv32", "riscv64", "x86", "x86_64", "ppc32", "ppc64"];
const TUPLE_SYSTEMS: &[&str] = &["darwin", "linux", "windows"];

/// Whether `platform` names a platform folder: an FMI 2.0 name or an FMI 3.0 platform tuple.
fn known_platform(platform: &str) -> bool {
    PLATFORMS.contains(&platform)
        || platform
            .rsplit_once('-')
            .is_some_and(|(arch, sys)| TUPLE_ARCHITECTURES.contains(&arch) && TUPLE_SYSTEMS.contains(&sys))
}

/// The file format and machine of a platform folder's binary that the
/// harness reads without loading it: the Windows and Linux platforms other
/// than its own (linux64 is loaded by the probe). None for the others
/// (darwin: Mach-O is not read; 32-bit ARM, RISC-V and POWER: not checked).
fn foreign_machine(platform: &str) -> Option<(object::BinaryFormat, object::Architecture)> {
    use object::{Architecture as A, BinaryFormat as F};
    let (arch, sys) = match platform {
        "win32" => ("x86", "windows"),
        "win64" => ("x86_64", "windows"),
        "linux32" => ("x86", "linux"),
        other => other.rsplit_once('-')?,
    };
    let format = match sys {
        "windows" => F::Pe,
        "linux" => F::Elf,
        _ => return None,
    };
    let machine = match arch {
        "x86" => A::I386,
        "x86_64" if format == F::Pe => A::X86_64,
        "aarch64" => A::Aarch64,
        _ => return None,
    };
    Some((format, machine))
}

/// Whether the probe can run (an FMI 2.0 description and a linux64
/// binary); if not, why it is skipped.
pub(super) fn static_checks(path: &Path, r: &mut Report) -> Result<(), String> {
    const CANNOT: &str = "dynamic probe skipped: the FMU cannot be loaded (see the errors above)";
    let cannot = || CANNOT.to_string();
    let mut archive = match archive::open_archive(path) {
        Ok(a) => a,
        Err(e) => {
            r.push(Severity::Error, "file", e.to_string());
            return Err(cannot());
        }
    };
    let mut names = Vec::new();
    for i in 0..archive.len() {
        match archive.by_index(i) {
            Ok(entry) => match entry.name() {
                Ok(n) => names.push((n.to_string(), entry.is_dir())),
                Err(e) => r.push(Severity::Error, "zip", format!("entry #{i} has an unreadable name: {e}")),
            },
            Err(e) => r.push(Severity::Error, "zip", format!("entry #{i} cannot be read: {e}")),
        }
    }
    let mut layout_ok = true;
    if let Err(e) = archive::check_sizes(path, &mut archive) {
        r.push(Severity::Error, "zip", e.to_string());
        return Err(cannot());
    }
    for (name, _) in &names {
        if let Some(problem) = archive::entry_path_problem(name) {
            r.push(Severity::Error, "zip", format!("entry \"{name}\" {problem}"));
            layout_ok = false;
        }
        if name.contains('\\') {
            r.push(
                Severity::Warning,
                "zip",
                format!("entry \"{name}\" uses backslashes; ZIP paths separate folders with '/'"),
            );
        }
    }
    if layout_ok {
        r.push(Severity::Info, "zip", format!("{} entries, all with relative paths inside the archive", names.len()));
    }

    let text = match archive::read_description_text(path, &mut archive) {
        Ok(t) => t,
        Err(e) => {
            r.push(Severity::Error, "description", e.to_string());
            return Err(cannot());
        }
    };
    if model_description::fmi3::fmi_version(&text).is_some_and(|v| v.starts_with('3')) {
        return fmi3_checks(path, &text, &names, &mut archive, r);
    }
    let md = match model_description::from_str(&text) {
        Ok(md) => md,
        Err(e) => {
            let e = fmu::LoadError::Description { path: path.to_path_buf(), message: e.to_string() };
            r.push(Severity::Error, "description", e.to_string());
            return Err(cannot());
        }
    };
    r.push(
        Severity::Info,
        "description",
        format!("modelDescription.xml at the root reads (model \"{}\")", md.model_name),
    );
    let violations = model_description::check(&md);
    for v in &violations {
        r.push(v.severity, "rules", format!("{}: {}", v.subject, v.message));
    }
    if violations.is_empty() {
        r.push(Severity::Info, "rules", "the FMI 2.0 rule check finds nothing");
    }
    // The kinds, each with its binary and the functions it needs.
    let mut kinds: Vec<Kind> = Vec::new();
    if let Some(cs) = &md.co_simulation {
        kinds.push(Kind {
            element: "CoSimulation",
            label: "FMI 2.0 Co-Simulation",
            id: cs.model_identifier.clone(),
            functions: fmu::mandatory_functions(Interface::CoSimulation),
        });
    }
    if let Some(me) = &md.model_exchange {
        kinds.push(Kind {
            element: "ModelExchange",
            label: "FMI 2.0 Model Exchange",
            id: me.model_identifier.clone(),
            functions: fmu::mandatory_functions(Interface::ModelExchange),
        });
    }
    if kinds.is_empty() {
        r.push(Severity::Error, "description", "neither <CoSimulation> nor <ModelExchange>: no interface to run");
        return Err(cannot());
    }
    let described: Vec<&str> = kinds.iter().map(|k| k.element).collect();
    r.push(Severity::Info, "description", format!("FMI 2.0: {}", described.join(" and ")));
    let blocking = fmu::blocking_problems(&md);
    for v in &blocking {
        r.push(Severity::Error, "harness", format!("the harness cannot run this FMU: {}: {}", v.subject, v.message));
    }
    let runnable = kinds_binaries(&names, &kinds, &mut archive, PLATFORM, r);
    if runnable && layout_ok && blocking.is_empty() {
        Ok(())
    } else {
        Err(cannot())
    }
}

/// One interface of an archive: its element, modelIdentifier and the
/// functions an importer of that kind needs.
struct Kind {
    element: &'static str,
    /// "FMI 2.0 Co-Simulation", ...
    label: &'static str,
    id: String,
    functions: Vec<&'static str>,
}

/// The binaries of every kind: the harness's own platform (`platform`)
/// present, each foreign one read for its exports. Whether every kind has
/// its binary on `platform`.
fn kinds_binaries<R: std::io::Read + std::io::Seek>(
    names: &[(String, bool)],
    kinds: &[Kind],
    archive: &mut zip::ZipArchive<R>,
    platform: &str,
    r: &mut Report,
) -> bool {
    let mut runnable = true;
    let mut seen: Vec<&str> = Vec::new();
    for k in kinds {
        if seen.contains(&k.id.as_str()) {
            continue;
        }
        seen.push(&k.id);
        runnable &= binary_checks(names, &k.id, k.element, platform, r);
    }
    let folders: std::collections::BTreeSet<&str> =
        names.iter().filter_map(|(n, _)| n.strip_prefix("binaries/")?.split_once('/').map(|(p, _)| p)).collect();
    for folder in folders {
        let Some((format, machine)) = foreign_machine(folder) else { continue };
        for id in &seen {
            let entry = format!("binaries/{folder}/{id}.{}", fmu::binary_extension(folder));
            let of_it: Vec<&Kind> = kinds.iter().filter(|k| k.id == *id).collect();
            if names.iter().any(|(n, dir)| *n == entry && !dir) {
                foreign_exports(archive, &entry, folder, format, machine, &of_it, r);
            }
        }
    }
    runnable
}

/// The FMI 3.0 archive: the description's consistency (`statics3.rs`), the
/// harness's view of it, the binaries. The dynamic probe drives FMI 2.0
/// instances and is not run.
fn fmi3_checks<R: std::io::Read + std::io::Seek>(
    path: &Path,
    text: &str,
    names: &[(String, bool)],
    archive: &mut zip::ZipArchive<R>,
    r: &mut Report,
) -> Result<(), String> {
    const SKIPPED: &str =
        "dynamic probe not run: it drives FMI 2.0 instances (an FMI 3.0 archive gets the static checks)";
    let md = match model_description::fmi3::from_str(text) {
        Ok(md) => md,
        Err(e) => {
            r.push(Severity::Error, "description", format!("{}: {e}", path.display()));
            return Err(SKIPPED.into());
        }
    };
    r.push(
        Severity::Info,
        "description",
        format!("modelDescription.xml at the root reads (FMI {}, model \"{}\")", md.fmi_version, md.model_name),
    );
    super::statics3::check(&md, r);
    for note in fmu::view3::view(&md).notes {
        r.push(Severity::Warning, "harness", format!("{}: {}", note.subject, note.message));
    }
    let mut kinds: Vec<Kind> = Vec::new();
    if let Some(cs) = &md.co_simulation {
        kinds.push(Kind {
            element: "CoSimulation",
            label: "FMI 3.0 Co-Simulation",
            id: cs.model_identifier.clone(),
            functions: fmu::required_fmi3_functions(Interface::CoSimulation),
        });
    }
    if let Some(me) = &md.model_exchange {
        kinds.push(Kind {
            element: "ModelExchange",
            label: "FMI 3.0 Model Exchange",
            id: me.model_identifier.clone(),
            functions: fmu::required_fmi3_functions(Interface::ModelExchange),
        });
    }
    if !kinds.is_empty() {
        kinds_binaries(names, &kinds, archive, fmu::PLATFORM3, r);
    }
    // No probe loads the harness's own platform's binary: read it as the others.
    let mut ids: Vec<&str> = kinds.iter().map(|k| k.id.as_str()).collect();
    ids.dedup();
    for id in ids {
        let entry = format!("binaries/{}/{id}.so", fmu::PLATFORM3);
        let of_it: Vec<&Kind> = kinds.iter().filter(|k| k.id == id).collect();
        if names.iter().any(|(n, dir)| *n == entry && !dir) {
            let (format, machine) = (object::BinaryFormat::Elf, object::Architecture::X86_64);
            foreign_exports(archive, &entry, fmu::PLATFORM3, format, machine, &of_it, r);
        }
    }
    Err(SKIPPED.into())
}

/// A binary for another machine, read without loading it (the harness runs
/// on x86_64 Linux): it must be a shared library of the platform's file
/// format and machine (a PE DLL for Windows, an ELF shared object for Linux),
/// and its export table must name every mandatory FMI 2.0 function
/// ([`fmu::mandatory_functions`]), as an importer on that platform requires.
fn foreign_exports<R: std::io::Read + std::io::Seek>(
    archive: &mut zip::ZipArchive<R>,
    entry: &str,
    platform: &str,
    format: object::BinaryFormat,
    machine: object::Architecture,
    kinds: &[&Kind],
    r: &mut Report,
) {
    use object::{Object, ObjectKind};
    let (kind, library) = match format {
        object::BinaryFormat::Pe => ("a Windows PE", "a DLL"),
        _ => ("an ELF", "a shared object"),
    };
    let mut bytes = Vec::new();
    if let Err(e) = archive
        .by_name(entry)
        .map_err(|e| e.to_string())
        .and_then(|mut f| std::io::Read::read_to_end(&mut f, &mut bytes).map_err(|e| e.to_string()))
    {
        r.push(Severity::Error, "binary", format!("{entry} cannot be read from the archive: {e}"));
        return;
    }
    let file = match object::File::parse(&*bytes) {
        Ok(f) if f.format() == format => f,
        Ok(other) => {
            r.push(Severity::Error, "binary", format!("{entry} is not {kind} file ({:?})", other.format()));
            return;
        }
        Err(e) => {
            r.push(Severity::Error, "binary", format!("{entry} is not {kind} file: {e}"));
            return;
        }
    };
    if file.architecture() != machine {
        r.push(
            Severity::Error,
            "binary",
            format!("{entry} is built for {:?}, not for {platform} ({machine:?})", file.architecture()),
        );
        return;
    }
    if file.kind() != ObjectKind::Dynamic {
        r.push(Severity::Error, "binary", format!("{entry} is not {library} ({:?})", file.kind()));
        return;
    }
    let exports = match file.exports() {
        Ok(e) => e,
        Err(e) => {
            r.push(Severity::Error, "binary", format!("{entry}: the export table cannot be read: {e}"));
            return;
        }
    };
    let names: std::collections::HashSet<&[u8]> = exports.iter().map(|e| e.name()).collect();
    // Each kind the binary serves: complete, or its missing functions (once each).
    let mut missing: Vec<&str> = Vec::new();
    for k in kinds {
        let of_kind: Vec<&str> = k.functions.iter().copied().filter(|f| !names.contains(f.as_bytes())).collect();
        if of_kind.is_empty() {
            r.push(
                Severity::Info,
                "binary",
                format!("{entry} exports all {} {} functions", k.functions.len(), k.label),
            );
        }
        for f in of_kind {
            if !missing.contains(&f) {
                missing.push(f);
            }
        }
    }
    if !missing.is_empty() {
        r.push(
            Severity::Error,
            "binary",
            format!("{entry} does not export {} (an importer on {platform} cannot load it)", missing.join(", ")),
        );
    }
}

fn binary_checks(names: &[(String, bool)], id: &str, element: &str, own: &str, r: &mut Report) -> bool {
    // platform -> files directly in binaries/<platform>/
    let mut platforms: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    for (name, is_dir) in names {
        let parts: Vec<&str> = name.trim_end_matches('/').split('/').collect();
        if parts.first() != Some(&"binaries") || parts.len() < 2 {
            continue;
        }
        let files = platforms.entry(parts[1].to_string()).or_default();
        if parts.len() == 3 && !is_dir {
            files.push(parts[2].to_string());
        }
    }
    if platforms.is_empty() {
        let sources = names.iter().any(|(n, _)| n.starts_with("sources/"));
        r.push(
            Severity::Error,
            "binary",
            if sources {
                "no binaries/ folder, only sources/: a source-code FMU, which the harness cannot run (compile it for linux64)".to_string()
            } else {
                "no binaries/ folder".to_string()
            },
        );
        return false;
    }
    for (platform, files) in &platforms {
        if !known_platform(platform) {
            r.push(
                Severity::Warning,
                "binary",
                format!(
                    "binaries/{platform} is not an FMI 2.0 platform folder ({}) nor an FMI 3.0 platform tuple (<arch>-<sys>: {} - {})",
                    PLATFORMS.join(", "),
                    TUPLE_ARCHITECTURES.join("|"),
                    TUPLE_SYSTEMS.join("|")
                ),
            );
            continue;
        }
        let expected = format!("{id}.{}", fmu::binary_extension(platform));
        if !files.contains(&expected) && platform != own {
            r.push(
                Severity::Warning,
                "binary",
                format!(
                    "binaries/{platform} has no {expected} (it has: {})",
                    if files.is_empty() { "nothing".into() } else { files.join(", ") }
                ),
            );
        }
    }
    let list: Vec<&str> = platforms.keys().map(String::as_str).collect();
    match platforms.get(own) {
        None => {
            r.push(Severity::Error, "binary", format!("no binaries/{own} folder: binary for {} only", list.join(", ")));
            false
        }
        Some(files) if !files.contains(&format!("{id}.so")) => {
            r.push(
                Severity::Error,
                "binary",
                format!(
                    "no binaries/{own}/{id}.so (the {element} modelIdentifier is \"{id}\"; binaries/{own} has: {})",
                    if files.is_empty() { "nothing".into() } else { files.join(", ") }
                ),
            );
            false
        }
        Some(_) => {
            r.push(
                Severity::Info,
                "binary",
                format!("binaries/{own}/{id}.so present (platforms: {})", list.join(", ")),
            );
            true
        }
    }
}
