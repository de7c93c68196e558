//! fmu-pack: builds units' cdylibs and writes `dist/<unit>.fmu`.
//!
//! For each unit: `cargo build --release` of its crate, then the model
//! description is read from the library through its C-ABI entry point
//! `fmu_builder_model_description` (no Rust ABI across dlopen), checked with
//! the standard's rules, and written with the binary and the generated
//! documentation into a ZIP with fixed timestamps and order, so the same
//! sources give a byte-identical FMU.

use anyhow::{bail, Context, Result};
use clap::Parser;
use model_description as md;
use std::ffi::{c_char, CStr};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(Parser)]
#[command(about = "Build units and package them as FMI 2.0 Co-Simulation FMUs")]
struct Args {
    /// Units to package (crate names under fmus/); all of them when none are given.
    units: Vec<String>,
    /// Output folder for the .fmu files.
    #[arg(long, default_value = "dist")]
    out: PathBuf,
    /// Workspace root.
    #[arg(long, default_value = ".")]
    workspace: PathBuf,
    /// Build the units with fmu-builder's `count-allocations` feature: each
    /// library counts its allocations and exports the count
    /// (`fmu_builder_allocations`), for `harness/tests/allocations.rs`.
    #[arg(long)]
    count_allocations: bool,
}

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("fmu-pack: error: {e:#}");
        std::process::exit(2);
    }
}

fn run(args: Args) -> Result<()> {
    let units = if args.units.is_empty() { all_units(&args.workspace)? } else { args.units.clone() };
    if units.is_empty() {
        bail!("no units found under {}", args.workspace.join("fmus").display());
    }
    let mut cargo = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    cargo.current_dir(&args.workspace).args(["build", "--release", "--lib"]);
    for u in &units {
        cargo.args(["-p", u]);
    }
    // The FMI symbols are behind each unit's `fmi-export` feature.
    let mut features: Vec<String> = units.iter().map(|u| format!("{u}/fmi-export")).collect();
    if args.count_allocations {
        features.push("fmu-builder/count-allocations".into());
    }
    cargo.args(["--features", &features.join(",")]);
    let status = cargo.status().context("running cargo build")?;
    if !status.success() {
        bail!("cargo build of {} failed", units.join(", "));
    }
    let target =
        std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| args.workspace.join("target"));
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    for unit in &units {
        let lib = target.join("release").join(format!("lib{unit}.so"));
        let fmu = args.out.join(format!("{unit}.fmu"));
        package(&lib, &fmu).with_context(|| format!("packaging {unit}"))?;
        println!("fmu-pack: wrote {}", fmu.display());
    }
    Ok(())
}

fn all_units(root: &Path) -> Result<Vec<String>> {
    let dir = root.join("fmus");
    let mut units = Vec::new();
    for entry in std::fs::read_dir(&dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        if path.join("Cargo.toml").is_file() {
            units.push(path.file_name().unwrap().to_string_lossy().into_owned());
        }
    }
    units.sort();
    Ok(units)
}

/// Calls a `() -> *const c_char` entry point of the library.
fn c_string(lib: &libloading::Library, symbol: &[u8]) -> Result<String> {
    // SAFETY: the symbol is defined by `export_fmu!` with this signature and
    // returns a pointer to a static NUL-terminated string (or NULL).
    unsafe {
        let f: libloading::Symbol<unsafe extern "C" fn() -> *const c_char> = lib.get(symbol).with_context(|| {
            format!("the library has no {}: was it built with export_fmu!?", String::from_utf8_lossy(symbol))
        })?;
        let p = f();
        if p.is_null() {
            bail!("{} returned NULL", String::from_utf8_lossy(symbol));
        }
        Ok(CStr::from_ptr(p).to_str()?.to_string())
    }
}

fn package(lib_path: &Path, fmu_path: &Path) -> Result<()> {
    // SAFETY: loading our own unit library; its initializers are Rust statics only.
    let lib =
        unsafe { libloading::Library::new(lib_path) }.with_context(|| format!("loading {}", lib_path.display()))?;
    let xml = c_string(&lib, b"fmu_builder_model_description")?;
    let doc = c_string(&lib, b"fmu_builder_documentation")?;
    let desc = md::from_str(&xml).context("reading the generated model description")?;
    let violations = md::check(&desc);
    for v in &violations {
        eprintln!("fmu-pack: {}: {v}", desc.model_name);
    }
    if violations.iter().any(|v| v.severity == md::Severity::Error) {
        bail!("the model description of {} breaks the FMI 2.0 rules (above)", desc.model_name);
    }
    let identifier =
        desc.co_simulation.as_ref().map(|c| c.model_identifier.clone()).context("no CoSimulation element")?;
    let binary = std::fs::read(lib_path)?;
    let html = documentation_html(&desc, &doc);

    let file = std::fs::File::create(fmu_path).with_context(|| format!("creating {}", fmu_path.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = |mode: u32| {
        zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(mode)
    };
    let entries: [(String, &[u8], u32); 3] = [
        ("modelDescription.xml".into(), xml.as_bytes(), 0o644),
        (format!("binaries/linux64/{identifier}.so"), &binary, 0o755),
        ("documentation/index.html".into(), html.as_bytes(), 0o644),
    ];
    for (name, data, mode) in entries {
        zip.start_file(name, opts(mode))?;
        zip.write_all(data)?;
    }
    zip.finish()?;
    Ok(())
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The unit's Markdown documentation as HTML, followed by a table of every
/// variable generated from the description.
fn documentation_html(desc: &md::ModelDescription, markdown: &str) -> String {
    let mut body = String::new();
    pulldown_cmark::html::push_html(
        &mut body,
        pulldown_cmark::Parser::new_ext(markdown, pulldown_cmark::Options::ENABLE_TABLES),
    );
    let mut rows = String::new();
    for v in &desc.model_variables.variables {
        let (ty, unit, start, min, max) = match &v.kind {
            md::VariableKind::Real(r) => (
                "Real",
                r.unit.clone().unwrap_or_default(),
                r.start.map(|x| x.to_string()),
                r.min.map(|x| x.to_string()),
                r.max.map(|x| x.to_string()),
            ),
            md::VariableKind::Integer(i) => (
                "Integer",
                String::new(),
                i.start.map(|x| x.to_string()),
                i.min.map(|x| x.to_string()),
                i.max.map(|x| x.to_string()),
            ),
            md::VariableKind::Boolean(b) => ("Boolean", String::new(), b.start.map(|x| x.to_string()), None, None),
            md::VariableKind::String(s) => {
                ("String", String::new(), s.start.clone().map(|x| format!("\"{x}\"")), None, None)
            }
            md::VariableKind::Enumeration(e) => {
                let item = e.start.and_then(|s| {
                    desc.enumeration(&e.declared_type)
                        .and_then(|t| t.items.iter().find(|i| i.value == s).map(|i| i.name.clone()))
                });
                ("Enumeration", String::new(), item, None, None)
            }
        };
        rows.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{:?}</td><td>{:?}</td><td>{ty}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(&v.name),
            v.causality,
            v.variability(),
            escape(&unit),
            escape(&start.unwrap_or_default()),
            min.unwrap_or_default(),
            max.unwrap_or_default(),
            escape(v.description.as_deref().unwrap_or("")),
        ));
    }
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{name}</title>\n<style>body{{font-family:sans-serif;max-width:60em;margin:auto}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 6px}}</style></head><body>\n{body}\n<h2>Variables</h2>\n<p>Generated from the model description (GUID <code>{guid}</code>).</p>\n<table><tr><th>name</th><th>causality</th><th>variability</th><th>type</th><th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>\n{rows}</table>\n</body></html>\n",
        name = escape(&desc.model_name),
        guid = escape(&desc.guid),
    )
}
