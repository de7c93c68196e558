//! Compiles the FMU logger callback (csrc/fmu_logger.c): FMI 2.0's logger is a
//! C variadic function, which stable Rust cannot define.
fn main() {
    println!("cargo::rerun-if-changed=csrc/fmu_logger.c");
    cc::Build::new().file("csrc/fmu_logger.c").warnings(true).compile("harness_fmu_logger");
}
