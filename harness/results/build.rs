//! Finds the plotting library that every report.html inlines (uPlot, pinned
//! in report/package.json and report/package-lock.json, installed into
//! report/node_modules by `make setup`, which runs `npm ci --prefix
//! harness/results/report`), checks that the installed version is the
//! pinned one, and hands its files to src/html/ as UPLOT_JS, UPLOT_CSS and
//! UPLOT_LICENSE (paths for include_str!).

use std::path::{Path, PathBuf};

fn version_in(text: &str, what: &Path) -> String {
    // The first "version": "X" (node_modules/uplot/package.json) or
    // "uplot": "X" (report/package.json); no JSON parser needed at build time.
    let key = if what.ends_with("report/package.json") { "\"uplot\"" } else { "\"version\"" };
    let at = text.find(key).unwrap_or_else(|| panic!("{}: no {key} in it", what.display()));
    let rest = &text[at + key.len()..];
    let start = rest.find('"').expect("a quoted value") + 1;
    let end = start + rest[start..].find('"').expect("a closed quote");
    rest[start..end].to_string()
}

fn main() {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let report = dir.join("report");
    let package = report.join("package.json");
    let installed = report.join("node_modules/uplot");
    let files = [
        ("UPLOT_JS", installed.join("dist/uPlot.iife.min.js")),
        ("UPLOT_CSS", installed.join("dist/uPlot.min.css")),
        ("UPLOT_LICENSE", installed.join("LICENSE")),
        ("UPLOT_PACKAGE", installed.join("package.json")),
    ];
    println!("cargo:rerun-if-changed={}", package.display());
    for (_, f) in &files {
        println!("cargo:rerun-if-changed={}", f.display());
        if !f.is_file() {
            panic!(
                "\n\nharness-results inlines uPlot into report.html, and {} is missing.\n\
                 Install the pinned version with `make setup`, or `npm ci --prefix {}`.\n\n",
                f.display(),
                report.display()
            );
        }
    }
    let read = |p: &Path| std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let pinned = version_in(&read(&package), &package);
    let have = version_in(&read(&files[3].1), &files[3].1);
    if pinned != have {
        panic!(
            "\n\n{} pins uplot {pinned}, and {} holds {have}: run `npm ci --prefix {}` (or `make setup`).\n\n",
            package.display(),
            installed.display(),
            report.display()
        );
    }
    println!("cargo:rustc-env=UPLOT_VERSION={have}");
    for (name, f) in &files[..3] {
        println!("cargo:rustc-env={name}={}", f.display());
    }
}
