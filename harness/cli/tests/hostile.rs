//! Hostile and broken inputs, generated here (no binaries committed): ZIP
//! bombs, archives whose headers lie, oversized descriptions, entries with
//! absolute or `..` paths, an FMU whose library runs code when loaded, FMUs
//! that crash or hang, bad experiment times. `info`, `run` and `validate`
//! must refuse the same archives with the same words, write nothing for a
//! refused archive, run nothing for `info`, and leave no temporary folder.

mod common;

use harness_host::fmu::{Described, Fmu, LoadError};
use harness_host::validate::{self, Probe, Severity};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

#[test]
fn probe_child_entry() {
    common::probe_child_entry();
}

fn dahlquist_xml() -> String {
    std::fs::read_to_string(common::c_fmus().join("dahlquist.xml")).unwrap()
}

/// The harness binary with its temporary directory in `tmp`.
fn harness(tmp: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_harness"));
    c.env("TMPDIR", tmp);
    c
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// What a folder holds (names), empty if it does not exist.
fn listing(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|r| r.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default()
}

/// A ZIP of these entries, deflated or stored.
fn zip_with(path: &Path, entries: &[(&str, &[u8])], stored: bool) {
    let mut z = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let method = if stored { zip::CompressionMethod::Stored } else { zip::CompressionMethod::Deflated };
    let opts = zip::write::SimpleFileOptions::default().compression_method(method).large_file(false);
    for (name, bytes) in entries {
        z.start_file(*name, opts).unwrap();
        z.write_all(bytes).unwrap();
    }
    z.finish().unwrap();
}

/// Rewrites the uncompressed size of the entry `name` in its local and
/// central headers (a header that lies about the size it extracts to).
fn understate_size(path: &Path, name: &str, size: u32) {
    let mut b = std::fs::read(path).unwrap();
    let n = name.as_bytes();
    let mut patched = 0;
    for i in 0..b.len().saturating_sub(46 + n.len()) {
        let (size_at, name_at) = match u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]) {
            0x0403_4b50 => (22, 30),
            0x0201_4b50 => (24, 46),
            _ => continue,
        };
        if &b[i + name_at..i + name_at + n.len()] == n {
            b[i + size_at..i + size_at + 4].copy_from_slice(&size.to_le_bytes());
            patched += 1;
        }
    }
    assert_eq!(patched, 2, "the local and the central header of {name}");
    std::fs::write(path, b).unwrap();
}

struct Corpus {
    _dir: tempfile::TempDir,
    /// (name, file, words every refusal must contain)
    cases: Vec<(&'static str, PathBuf, &'static str)>,
}

fn corpus() -> Corpus {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let xml = dahlquist_xml();
    let lib = std::fs::read(common::compile("dahlquist", d, &[])).unwrap();
    let base = |extra: &[(&str, &[u8])]| -> Vec<(String, Vec<u8>)> {
        let mut v = vec![
            ("modelDescription.xml".to_string(), xml.as_bytes().to_vec()),
            ("binaries/linux64/dahlquist.so".to_string(), lib.clone()),
        ];
        v.extend(extra.iter().map(|(n, b)| (n.to_string(), b.to_vec())));
        v
    };
    let write = |name: &str, entries: Vec<(String, Vec<u8>)>, stored: bool| -> PathBuf {
        let p = d.join(name);
        let refs: Vec<(&str, &[u8])> = entries.iter().map(|(n, b)| (n.as_str(), b.as_slice())).collect();
        zip_with(&p, &refs, stored);
        p
    };
    let mut cases = Vec::new();
    // 64 MiB of zeros deflate to about 64 KB (1000:1): a bomb.
    let zeros = vec![0u8; 64 << 20];
    cases.push(("ratio bomb", write("bomb.fmu", base(&[("resources/zeros.bin", &zeros)]), false), "a ZIP bomb"));
    // 512 KiB of zeros whose headers say 1000 bytes (under the ratio's floor).
    let liar = write("liar.fmu", base(&[("resources/liar.bin", &zeros[..512 << 10])]), false);
    understate_size(&liar, "resources/liar.bin", 1000);
    cases.push(("lying header", liar, "than its declared"));
    // A description over 64 MiB, stored (no ratio to catch it).
    let mut big = xml.clone().into_bytes();
    big.truncate(big.len() - "</fmiModelDescription>\n".len());
    big.extend(std::iter::repeat_n(b' ', 65 << 20));
    big.extend(b"</fmiModelDescription>\n");
    let mut entries = base(&[]);
    entries[0].1 = big;
    cases.push(("huge description", write("huge.fmu", entries, true), "the limit is 67108864 bytes"));
    cases.push((
        "absolute path",
        write("absolute.fmu", base(&[("/tmp/harness-evil.txt", b"x")]), false),
        "has an absolute path",
    ));
    cases.push(("dot-dot path", write("dotdot.fmu", base(&[("resources/../../evil.txt", b"x")]), false), "\"..\""));
    Corpus { _dir: dir, cases }
}

#[test]
fn hostile_archives_are_refused_alike_by_load_info_and_validate() {
    let c = corpus();
    for (name, path, words) in &c.cases {
        let load = Fmu::load(path).map(|_| ()).unwrap_err().to_string();
        assert!(load.contains(words), "{name}: Fmu::load: {load}");
        let info = Described::read(path).map(|_| ()).err().map(|e| e.to_string());
        // The lying header is caught while extracting; `info` extracts nothing
        // but the description, whose header is true.
        if *name != "lying header" {
            let info = info.unwrap_or_else(|| panic!("{name}: Described::read accepted it"));
            assert!(info.contains(words), "{name}: info: {info}");
        }
        let report = validate::validate_with(path, Probe::Command(common::probe_command()));
        assert!(!report.ok(), "{name}: validate calls it valid:\n{report}");
        let errors: Vec<String> = report.errors().map(|f| f.message.clone()).collect();
        assert!(errors.iter().any(|e| e.contains(words)), "{name}: validate: {errors:?}");
    }
    assert!(!Path::new("/tmp/harness-evil.txt").exists());
}

#[test]
fn a_refused_archive_writes_nothing_to_the_temporary_directory() {
    let c = corpus();
    let tmp = tempfile::tempdir().unwrap();
    for (name, path, words) in &c.cases {
        for args in [vec!["info"], vec!["run"], vec!["validate"]] {
            if *name == "lying header" && args[0] == "info" {
                continue; // info reads the description alone, whose header is true
            }
            let mut cmd = harness(tmp.path());
            cmd.args(&args).arg(path);
            if args[0] == "run" {
                cmd.arg("--out").arg(tmp.path().join("out"));
            }
            let o = cmd.output().unwrap();
            assert!(!o.status.success(), "{name}: harness {args:?} succeeded");
            assert!(
                stderr(&o).contains(words) || String::from_utf8_lossy(&o.stdout).contains(words),
                "{name}: {args:?}: {}",
                stderr(&o)
            );
            assert_eq!(listing(tmp.path()), Vec::<String>::new(), "{name}: harness {args:?} left files");
        }
    }
}

#[test]
fn the_size_limit_is_checked_before_extraction() {
    let c = corpus();
    let (_, bomb, _) = &c.cases[0];
    match Fmu::load(bomb) {
        Err(LoadError::TooLarge { reason, .. }) => {
            assert!(reason.contains("ratio of") && reason.contains("200:1"), "{reason}")
        }
        other => panic!("expected TooLarge, got {other:?}"),
    }
}

#[test]
fn info_does_not_run_the_fmus_code() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = common::c_fmu("dahlquist", dir.path(), &["CONSTRUCTOR_MARKER"], None);
    let marker = dir.path().join("loaded");
    let o = harness(dir.path()).env("DAHLQUIST_MARKER", &marker).arg("info").arg(&fmu).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("Dahlquist"));
    assert!(!marker.exists(), "harness info loaded the library (its constructor ran)");
    // Running it loads it: the marker shows that the check can see a load.
    let o = harness(dir.path())
        .env("DAHLQUIST_MARKER", &marker)
        .args(["run", "--stop", "0.2", "--out"])
        .arg(dir.path().join("out"))
        .arg(&fmu)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(marker.exists(), "run loads the library");
}

/// `harness run FMU ARGS`: (exit code, stderr).
fn run_fmu(fmu: &Path, args: &[&str]) -> (Option<i32>, String) {
    let tmp = tempfile::tempdir().unwrap();
    let o =
        harness(tmp.path()).arg("run").arg(fmu).args(args).arg("--out").arg(tmp.path().join("out")).output().unwrap();
    (o.status.code(), stderr(&o))
}

#[test]
fn bad_experiment_times_are_refused_by_the_harness() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = common::c_fmu("dahlquist", dir.path(), &[], None);
    for (args, words) in [
        (vec!["--stop", "inf"], "inf is not a finite number of seconds"),
        (vec!["--stop", "NaN"], "NaN is not a finite number of seconds"),
        (vec!["--stop", "-1"], "stop = -1 s is not after start = 0 s"),
        (vec!["--step", "-0.1"], "-0.1 must be a positive number of seconds"),
        (vec!["--step", "1e-14"], "below the resolution of the times"),
        (vec!["--step", "1e-8"], "is 100000000 steps, more than the limit of 2000000"),
        (vec!["--max-steps", "5"], "is 10 steps, more than the limit of 5"),
    ] {
        let (code, err) = run_fmu(&fmu, &args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(words), "{args:?}: {err}");
        assert!(!err.contains("unexpected argument"), "{args:?}: clap answered: {err}");
    }
    let (code, err) = run_fmu(&fmu, &["--max-steps", "10"]);
    assert_eq!(code, Some(0), "{err}");
    // DefaultExperiment times from the description.
    for (experiment, words) in [
        (r#"startTime="-1e300" stopTime="1" stepSize="0.1""#, "below the resolution of the times"),
        (r#"startTime="-INF" stopTime="1" stepSize="0.1""#, "is not a finite number"),
        (r#"startTime="0" stopTime="INF" stepSize="0.1""#, "is not a finite number"),
    ] {
        let xml = dahlquist_xml().replace(r#"startTime="0" stopTime="1" stepSize="0.1""#, experiment);
        let fmu = common::c_fmu("dahlquist", dir.path(), &[], Some(&xml));
        let (code, err) = run_fmu(&fmu, &[]);
        assert_eq!(code, Some(2), "{experiment}: {err}");
        assert!(err.contains(words), "{experiment}: {err}");
    }
}

#[test]
fn run_warns_of_what_validate_calls_not_valid_in_the_same_words() {
    let dir = tempfile::tempdir().unwrap();
    let xml = dahlquist_xml().replacen(r#"<Real start="1"/>"#, r#"<Real start="NaN"/>"#, 1);
    assert_ne!(xml, dahlquist_xml());
    let fmu = common::c_fmu("dahlquist", dir.path(), &[], Some(&xml));
    let report = validate::validate_with(&fmu, Probe::Skip);
    let rules: Vec<String> = report
        .findings
        .iter()
        .filter(|f| f.check == "rules" && f.severity == Severity::Error)
        .map(|f| f.message.clone())
        .collect();
    assert!(!rules.is_empty(), "validate finds nothing:\n{report}");
    let (code, err) = run_fmu(&fmu, &["--stop", "0.2"]);
    assert_eq!(code, Some(0), "{err}");
    for m in &rules {
        assert!(err.contains(m), "run does not say \"{m}\":\n{err}");
    }
    assert!(err.contains("not valid FMI 2.0"), "{err}");
}

#[test]
fn validate_removes_the_probe_folder_after_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = common::c_fmu("dahlquist", dir.path(), &["CRASH_ON_STEP"], None);
    let r = validate::validate_with(&fmu, Probe::Command(common::probe_command()));
    assert!(r.errors().any(|f| f.message.contains("SIGSEGV")), "{r}");
    let folder = r
        .findings
        .iter()
        .find_map(|f| f.message.strip_prefix("the probe's temporary folder ")?.strip_suffix(" is removed"))
        .unwrap_or_else(|| panic!("no word of the probe's folder:\n{r}"));
    assert!(folder.contains("harness-probe-"), "{folder}");
    assert!(!Path::new(folder).exists(), "{folder} is left");
}

#[test]
fn sigterm_and_a_crash_in_run_leave_no_temporary_folder() {
    let dir = tempfile::tempdir().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // A hanging FMU, terminated once it is extracted and stepping.
    let hang = common::c_fmu("dahlquist", dir.path(), &["HANG_ON_STEP"], None);
    let mut child = harness(tmp.path()).arg("run").arg(&hang).arg("--out").arg(&out).spawn().unwrap();
    let mut waited = 0;
    while !listing(tmp.path()).iter().any(|n| n.starts_with("harness-fmu-")) {
        assert!(waited < 6000, "the run never extracted its FMU");
        std::thread::sleep(std::time::Duration::from_millis(10));
        waited += 1;
    }
    std::thread::sleep(std::time::Duration::from_millis(200));
    let status = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let code = child.wait().unwrap();
    assert_eq!(code.code(), Some(130), "{code:?}");
    assert_eq!(listing(tmp.path()), Vec::<String>::new(), "SIGTERM left files");

    // A crashing FMU kills the run; the next run removes what it left.
    let crash = common::c_fmu("dahlquist", dir.path(), &["CRASH_ON_STEP"], None);
    let _ = std::fs::remove_dir_all(&out);
    let o = harness(tmp.path()).arg("run").arg(&crash).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), None, "the crash kills the process: {}", stderr(&o));
    // The results went to disk as they came: the row at the start is there.
    let csv = std::fs::read_to_string(out.join("results.csv")).expect("results.csv of the crashed run");
    assert_eq!(csv.lines().collect::<Vec<_>>(), ["time,x", "0,1"], "{csv}");
    assert!(!listing(tmp.path()).is_empty(), "the crash leaves its folder (nothing runs after SIGSEGV)");
    let good = common::c_fmu("dahlquist", dir.path(), &[], None);
    let o = harness(tmp.path()).args(["run", "--stop", "0.2"]).arg(&good).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(listing(tmp.path()), Vec::<String>::new(), "the next run did not remove the crashed run's folder");
}

#[test]
fn a_scenario_with_an_infinite_stop_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = common::c_fmu("dahlquist", dir.path(), &[], None);
    let toml =
        format!("record = []\n\n[experiment]\nstop = inf\nstep = 0.1\n\n[instances.d]\nfmu = \"{}\"\n", fmu.display());
    let path = dir.path().join("inf.toml");
    std::fs::write(&path, toml).unwrap();
    let e = harness_system::scenario::Scenario::load(&path, &Default::default()).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("experiment.stop") && e.contains("not a finite number"), "{e}");
}

#[test]
fn rows_go_to_the_sink_as_they_come_and_not_to_memory() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = common::c_fmu("dahlquist", dir.path(), &[], None);
    let s = harness_system::scenario::Scenario::single_fmu(&fmu, &Default::default()).unwrap();
    let kept = harness_master::Master::new(&s).unwrap().run(|_| {}).unwrap();
    let mut streamed = Vec::new();
    let mut sink = |t: f64, row: &[f64]| {
        streamed.push((t, row.to_vec()));
        Ok(())
    };
    let r = harness_master::Master::new(&s).unwrap().run_observed(&mut sink).unwrap();
    assert!(r.times.is_empty() && r.rows.is_empty(), "streamed rows are not kept");
    assert_eq!(streamed.len() as u64, r.steps + 1);
    let pairs: Vec<(f64, Vec<f64>)> = kept.times.iter().copied().zip(kept.rows.iter().cloned()).collect();
    assert_eq!(streamed, pairs);
    // `harness run` streams results.csv; read back, it is the kept run bit for bit.
    let out = dir.path().join("out");
    let o = harness(dir.path()).arg("run").arg(&fmu).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let mut back = harness_master::RunResult { columns: kept.columns.clone(), ..Default::default() };
    harness_results::read_rows(&out.join("results.csv"), &mut back).unwrap();
    assert_eq!((back.times, back.rows), (kept.times, kept.rows));
}

/// The entries of an FMU, with `name`'s bytes replaced by `bytes`.
fn entries_with(fmu: &Path, name: &str, bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut a = zip::ZipArchive::new(std::fs::File::open(fmu).unwrap()).unwrap();
    (0..a.len())
        .map(|i| {
            let mut e = a.by_index(i).unwrap();
            let n = e.name().unwrap().to_string();
            let mut data = Vec::new();
            std::io::Read::read_to_end(&mut e, &mut data).unwrap();
            let data = if n == name { bytes.to_vec() } else { data };
            (n, data)
        })
        .collect()
}

#[test]
fn validate_reads_the_win64_dlls_export_table() {
    let fmu = common::fmu("road");
    let tmp = tempfile::tempdir().unwrap();
    let dll_name = "binaries/win64/road.dll";
    let original = entries_with(&fmu, "", b"");
    let dll = &original.iter().find(|(n, _)| n == dll_name).expect("dist/road.fmu has a win64 DLL").1;
    let so = &original.iter().find(|(n, _)| n == "binaries/linux64/road.so").unwrap().1;
    let errors = |entries: Vec<(String, Vec<u8>)>, file: &str| {
        let path = tmp.path().join(file);
        let refs: Vec<(&str, &[u8])> = entries.iter().map(|(n, d)| (n.as_str(), d.as_slice())).collect();
        zip_with(&path, &refs, false);
        let report = validate::validate_with(&path, Probe::Skip);
        report.errors().map(|f| f.message.clone()).collect::<Vec<_>>()
    };
    // As packaged: no error, and the export check ran.
    let report = validate::validate_with(&fmu, Probe::Skip);
    assert!(report.ok(), "{report}");
    assert!(report
        .findings
        .iter()
        .any(|f| f.message == format!("{dll_name} exports all 34 FMI 2.0 Co-Simulation functions")));
    // One export renamed in the DLL's name table (same length, so the file stays a valid PE).
    let needle = b"fmi2CancelStep\0";
    // Only in the export section (.edata): .rdata and the symbol table hold the name too.
    let edata = {
        use object::{Object, ObjectSection};
        let file = object::File::parse(dll.as_slice()).unwrap();
        let (offset, size) = file.section_by_name(".edata").unwrap().file_range().unwrap();
        offset as usize..(offset + size) as usize
    };
    let at = edata.start
        + dll[edata]
            .windows(needle.len())
            .position(|w| w == needle)
            .expect("the export name table holds fmi2CancelStep");
    let mut renamed = dll.clone();
    renamed[at..at + needle.len()].copy_from_slice(b"fmi2CancelStop\0");
    let e = errors(entries_with(&fmu, dll_name, &renamed), "renamed.fmu");
    assert_eq!(e, vec![format!("{dll_name} does not export fmi2CancelStep (an importer on win64 cannot load it)")]);
    // The Linux library under the DLL's name.
    let e = errors(entries_with(&fmu, dll_name, so), "elf.fmu");
    assert!(e.len() == 1 && e[0].starts_with(&format!("{dll_name} is not a Windows PE file")), "{e:?}");
}

#[test]
fn validate_reads_the_aarch64_librarys_export_table() {
    let fmu = common::fmu("road");
    let tmp = tempfile::tempdir().unwrap();
    let name = "binaries/aarch64-linux/road.so";
    let original = entries_with(&fmu, "", b"");
    assert!(original.iter().any(|(n, _)| n == name), "dist/road.fmu has an aarch64 library");
    let x86 = &original.iter().find(|(n, _)| n == "binaries/linux64/road.so").unwrap().1;
    let dll = &original.iter().find(|(n, _)| n == "binaries/win64/road.dll").unwrap().1;
    let errors = |entries: Vec<(String, Vec<u8>)>, file: &str| {
        let path = tmp.path().join(file);
        let refs: Vec<(&str, &[u8])> = entries.iter().map(|(n, d)| (n.as_str(), d.as_slice())).collect();
        zip_with(&path, &refs, false);
        let report = validate::validate_with(&path, Probe::Skip);
        report.errors().map(|f| f.message.clone()).collect::<Vec<_>>()
    };
    // As packaged: no error nor warning on the folder's name, and the export check ran.
    let report = validate::validate_with(&fmu, Probe::Skip);
    assert!(report.ok(), "{report}");
    assert!(!report.to_string().contains("binaries/aarch64-linux is not"), "{report}");
    assert!(
        report.findings.iter().any(|f| f.message == format!("{name} exports all 34 FMI 2.0 Co-Simulation functions")),
        "{report}"
    );
    // The x86_64 library under the aarch64 name, then the DLL.
    let e = errors(entries_with(&fmu, name, x86), "x86.fmu");
    assert_eq!(e, vec![format!("{name} is built for X86_64, not for aarch64-linux (Aarch64)")]);
    let e = errors(entries_with(&fmu, name, dll), "pe.fmu");
    assert!(e.len() == 1 && e[0].starts_with(&format!("{name} is not an ELF file")), "{e:?}");
}
