//! Instances of one FMU file share one loaded library: one extraction, one
//! dlopen, the same statics (as in fmpy, which loads an extracted FMU's
//! library once for all its instances). The road unit shares its tiles
//! between the instances of one track so. An FMU whose description says
//! canBeInstantiatedOnlyOncePerProcess gets a library of its own per
//! instance, as every instance did before.

mod common;
use harness_host::fmu::Fmu;
use harness_system::scenario::{Overrides, Scenario};
use std::path::Path;

fn library<'a>(s: &'a Scenario, name: &str) -> &'a Fmu {
    let i = s.instances.iter().find(|i| i.name == name).unwrap_or_else(|| panic!("no instance {name}"));
    i.fmu.loaded().unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn instances_of_one_fmu_file_share_one_library() {
    let dist = common::dist_dir();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/full_vehicle_stack.toml");
    let plain = Scenario::load(&path, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    let swap = plain
        .instances
        .iter()
        .map(|i| format!("{}={}", i.name, dist.join(i.fmu_path.file_name().unwrap()).display()))
        .collect();
    let s = Scenario::load(&path, &Overrides { swap, ..Default::default() }).unwrap_or_else(|e| panic!("{e}"));
    let road = library(&s, "road_fl");
    for other in ["road_fr", "road_rl", "road_rr"] {
        assert!(std::ptr::eq(road, library(&s, other)), "road_fl and {other}: two libraries");
        assert_eq!(road.library_path(), library(&s, other).library_path());
    }
    for (a, b) in [("road_fl", "piezo_stack_fl"), ("piezo_stack_fl", "power_electronics_fl")] {
        assert!(!std::ptr::eq(library(&s, a), library(&s, b)), "{a} and {b}: one library");
    }
    assert!(std::ptr::eq(library(&s, "piezo_stack_fl"), library(&s, "piezo_stack_rr")));
}

#[test]
fn an_fmu_instantiated_only_once_per_process_gets_a_library_per_instance() {
    let dir = tempfile::tempdir().unwrap();
    let (once_dir, plain_dir) = (dir.path().join("once"), dir.path().join("plain"));
    std::fs::create_dir_all(&once_dir).unwrap();
    std::fs::create_dir_all(&plain_dir).unwrap();
    let xml = std::fs::read_to_string(common::c_fmus().join("dahlquist.xml")).unwrap();
    let once_xml = xml.replace("<CoSimulation\n", "<CoSimulation\n    canBeInstantiatedOnlyOncePerProcess=\"true\"\n");
    assert_ne!(once_xml, xml);
    let once = common::c_fmu("dahlquist", &once_dir, &[], Some(&once_xml));
    let plain = common::c_fmu("dahlquist", &plain_dir, &[], None);
    let path = dir.path().join("four.toml");
    std::fs::write(
        &path,
        format!(
            "description = \"two instances of each FMU\"\n[experiment]\nstop = 0.1\nstep = 0.01\n\
             [instances.a]\nfmu = \"{}\"\n[instances.b]\nfmu = \"{}\"\n\
             [instances.c]\nfmu = \"{}\"\n[instances.d]\nfmu = \"{}\"\n",
            once.display(),
            once.display(),
            plain.display(),
            plain.display()
        ),
    )
    .unwrap();
    let s = Scenario::load(&path, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    let a = s.instances.iter().find(|i| i.name == "a").unwrap();
    assert_eq!(a.fmu.capabilities().can_be_instantiated_only_once_per_process, Some(true));
    assert!(!std::ptr::eq(library(&s, "a"), library(&s, "b")), "once per process, yet one library");
    assert_ne!(library(&s, "a").library_path(), library(&s, "b").library_path());
    assert!(std::ptr::eq(library(&s, "c"), library(&s, "d")), "the plain FMU: two libraries");
}
