//! Writes `unit()`, the reference's table of this project's units, from the
//! unit crates this crate depends on (`[dependencies]` entries whose path is
//! `../../fmus/<unit>`): each crate's `UnitModel` (the type its lib.rs
//! exports with `export_fmu!`) under the crate's name, which is also its
//! model identifier. A new unit joins the reference with its line in
//! Cargo.toml and nothing else.

use std::fmt::Write;

fn main() {
    println!("cargo::rerun-if-changed=Cargo.toml");
    let manifest = std::fs::read_to_string("Cargo.toml").expect("harness/reference/Cargo.toml is readable");
    let manifest: toml::Table = manifest.parse().expect("harness/reference/Cargo.toml is TOML");
    let dependencies = manifest["dependencies"].as_table().expect("[dependencies] is a table");
    let mut units: Vec<&str> = dependencies
        .iter()
        .filter(|(_, spec)| spec.get("path").and_then(|p| p.as_str()).is_some_and(|p| p.starts_with("../../fmus/")))
        .map(|(name, _)| name.as_str())
        .collect();
    units.sort_unstable();
    assert!(!units.is_empty(), "harness/reference/Cargo.toml names no unit crate under ../../fmus/");
    let mut code = String::from(
        "/// A unit of this project by its model identifier.\n\
         fn unit(model_identifier: &str) -> Option<Box<dyn Unit>> {\n    Some(match model_identifier {\n",
    );
    for unit in units {
        writeln!(code, "        {unit:?} => Box::new(Composed::<{unit}::UnitModel>::new()),").unwrap();
    }
    code.push_str("        _ => return None,\n    })\n}\n");
    let out = std::path::Path::new(&std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("units.rs");
    std::fs::write(out, code).expect("OUT_DIR is writable");
}
