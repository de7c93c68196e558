//! A calibrated FMU: our unit re-packaged with other parameter start values
//! instantiates, uses them as its defaults, and a hand-edited description
//! (GUID not recomputed) is refused with the reason.

mod common;
use harness_host::fmu::Fmu;
use harness_system::scenario::StartValue;
use std::io::{Read, Write};
use std::path::PathBuf;

fn dist(unit: &str) -> PathBuf {
    common::fmu(unit)
}

fn k_s_after_init(path: &std::path::Path) -> Result<f64, String> {
    harness_host::fmu::install_logger();
    let fmu = Fmu::load(path).map_err(|e| e.to_string())?;
    let vr = fmu.variable("k_s").unwrap().value_reference;
    let mut inst = fmu.instantiate("calibrated", false).map_err(|e| e.to_string())?;
    inst.setup_experiment(None, 0.0, None).map_err(|e| e.to_string())?;
    inst.enter_initialization_mode().map_err(|e| e.to_string())?;
    inst.exit_initialization_mode().map_err(|e| e.to_string())?;
    let mut out = [0.0];
    inst.get_real(&[vr], &mut out).map_err(|e| e.to_string())?;
    Ok(out[0])
}

#[test]
fn repacked_start_values_become_the_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let dst = dir.path().join("suspension_k20000.fmu");
    harness_system::repack::with_start_values(&dist("suspension"), &dst, &[("k_s".into(), StartValue::Real(20000.0))])
        .unwrap();
    assert_eq!(k_s_after_init(&dist("suspension")).unwrap(), 15000.0);
    assert_eq!(k_s_after_init(&dst).unwrap(), 20000.0);
    // The GUID changed with the content.
    let a = Fmu::load(&dist("suspension")).unwrap().description.guid.clone();
    let b = Fmu::load(&dst).unwrap().description.guid.clone();
    assert_ne!(a, b);
}

#[test]
fn a_hand_edited_description_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let dst = dir.path().join("edited.fmu");
    // Change a start value and the GUID by hand (not to the content's hash).
    let file = std::fs::File::open(dist("suspension")).unwrap();
    let mut archive = zip::ZipArchive::new(file).unwrap();
    let out = std::fs::File::create(&dst).unwrap();
    let mut zip = zip::ZipWriter::new(out);
    let mut edited = Vec::new();
    for i in 0..archive.len() {
        let mut e = archive.by_index(i).unwrap();
        let name = e.name().unwrap().to_string();
        let mut data = Vec::new();
        e.read_to_end(&mut data).unwrap();
        if name == "modelDescription.xml" {
            let xml = String::from_utf8(data).unwrap().replacen("start=\"15000\"", "start=\"20000\"", 1);
            let guid_at = xml.find("guid=\"{").unwrap() + 6;
            let xml = format!("{}{{00000000-1111-2222-3333-444444444444}}{}", &xml[..guid_at], &xml[guid_at + 38..]);
            assert!(xml.contains("start=\"20000\"") && xml.contains("{00000000-1111"));
            data = xml.into_bytes();
            edited = data.clone();
        }
        zip.start_file(name.as_str(), zip::write::SimpleFileOptions::default()).unwrap();
        zip.write_all(&data).unwrap();
    }
    // ... and put it where the binary looks for a calibrated description.
    zip.start_file("resources/calibration.xml", zip::write::SimpleFileOptions::default()).unwrap();
    zip.write_all(&edited).unwrap();
    zip.finish().unwrap();
    let err = k_s_after_init(&dst).unwrap_err();
    assert!(err.contains("not the hash of its content"), "{err}");
}

#[test]
fn a_calibrated_fmu_without_its_resource_is_refused_with_the_reason() {
    // A description with another GUID but no resources/calibration.xml: the
    // binary says which file it looked for.
    let dir = tempfile::tempdir().unwrap();
    let dst = dir.path().join("no_resource.fmu");
    harness_system::repack::with_start_values(&dist("suspension"), &dst, &[("k_s".into(), StartValue::Real(20000.0))])
        .unwrap();
    let file = std::fs::File::open(&dst).unwrap();
    let mut archive = zip::ZipArchive::new(file).unwrap();
    let stripped = dir.path().join("stripped.fmu");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&stripped).unwrap());
    for i in 0..archive.len() {
        let mut e = archive.by_index(i).unwrap();
        let name = e.name().unwrap().to_string();
        if name.ends_with("calibration.xml") {
            continue;
        }
        let mut data = Vec::new();
        e.read_to_end(&mut data).unwrap();
        zip.start_file(name.as_str(), zip::write::SimpleFileOptions::default()).unwrap();
        zip.write_all(&data).unwrap();
    }
    zip.finish().unwrap();
    let err = k_s_after_init(&stripped).unwrap_err();
    assert!(err.contains("does not match this binary") && err.contains("calibration.xml"), "{err}");
}
