//! full_vehicle against what it did not compute: the undamped modes of the
//! linear 7-DOF model (M and K assembled here from the parameters, the
//! generalized eigenproblem solved with nalgebra), left/right symmetry, the
//! energy ledger, refused parameters and the declared direct dependencies.

use fmu_builder::{Declarations, Model, Runner, VarRef};
use full_vehicle::FullVehicle;
use nalgebra::{Complex, Matrix3, SMatrix, SVector, SymmetricEigen, Vector3};
use std::f64::consts::PI;

// Defaults of the unit, written down again (Abid et al. 2015 Table 2; Chater Table 5).
const M_B: f64 = 1460.0;
const I_PITCH: f64 = 2460.0;
const I_ROLL: f64 = 460.0;
const A: f64 = 1.011;
const B: f64 = 1.803;
const T_F: f64 = 1.51;
const T_R: f64 = 1.51;
const M_U: [f64; 4] = [18.0, 18.0, 14.0, 14.0];
const K_S: [f64; 4] = [21000.0; 4];
const K_T: f64 = 175500.0;
const C_S: [f64; 4] = [2000.0, 2000.0, 1500.0, 1500.0];
const C_T: f64 = 14.6;

const CORNERS: [&str; 4] = ["fl", "fr", "rl", "rr"];
/// Generalized coordinates, in this order.
const DOFS: [&str; 7] = ["z_s", "theta", "phi", "z_u_fl", "z_u_fr", "z_u_rl", "z_u_rr"];

/// Strut positions: x forward, y left; theta > 0 nose up, phi > 0 left side up.
fn strut_xy() -> [(f64, f64); 4] {
    [(A, T_F / 2.0), (A, -T_F / 2.0), (-B, T_R / 2.0), (-B, -T_R / 2.0)]
}

type M7 = SMatrix<f64, 7, 7>;
type V7 = SVector<f64, 7>;

/// Mass and stiffness matrices from the kinetic and strain energies:
/// T = ½ m_b ż² + ½ I_p θ̇² + ½ I_r φ̇² + Σ ½ m_u ż_u², U = Σ ½ k_s (z + x θ + y φ - z_u)² + ½ k_t z_u².
fn mass_stiffness() -> (M7, M7) {
    let m = M7::from_diagonal(&V7::from_column_slice(&[M_B, I_PITCH, I_ROLL, M_U[0], M_U[1], M_U[2], M_U[3]]));
    let mut k = M7::zeros();
    for (i, (x, y)) in strut_xy().into_iter().enumerate() {
        let mut g = V7::zeros(); // d(defl_i)/dq
        g[0] = 1.0;
        g[1] = x;
        g[2] = y;
        g[3 + i] = -1.0;
        k += K_S[i] * g * g.transpose();
        k[(3 + i, 3 + i)] += K_T;
    }
    (m, k)
}

struct Mode {
    f_hz: f64,
    /// Mass-normalized shape (φᵀ M φ = 1).
    shape: V7,
    name: String,
}

/// Undamped modes, ascending, from M^-1/2 K M^-1/2, each named by where its kinetic energy is.
fn modes() -> Vec<Mode> {
    let (m, k) = mass_stiffness();
    let m_isqrt = M7::from_diagonal(&m.diagonal().map(|d| 1.0 / d.sqrt()));
    let eig = SymmetricEigen::new(m_isqrt * k * m_isqrt);
    let mut order: Vec<usize> = (0..7).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].partial_cmp(&eig.eigenvalues[j]).unwrap());
    order
        .into_iter()
        .map(|j| {
            let shape: V7 = m_isqrt * eig.eigenvectors.column(j);
            let energy: Vec<f64> = (0..7).map(|d| m[(d, d)] * shape[d] * shape[d]).collect();
            let body = energy[0] + energy[1] + energy[2];
            let name = if body > 0.5 {
                let top = (0..3).max_by(|&p, &q| energy[p].partial_cmp(&energy[q]).unwrap()).unwrap();
                ["body heave", "body pitch", "body roll"][top].to_string()
            } else {
                let front = energy[3] + energy[4] > energy[5] + energy[6];
                let (l, r) = if front { (3, 4) } else { (5, 6) };
                let phase = if shape[l] * shape[r] > 0.0 { "in phase (axle hop)" } else { "anti-phase (tramp)" };
                format!("{} wheels {}", if front { "front" } else { "rear" }, phase)
            };
            Mode { f_hz: eig.eigenvalues[j].sqrt() / (2.0 * PI), shape, name }
        })
        .collect()
}

/// Inputs (f_strut_i, f_unsprung_i) whose generalized force is `q`: the body
/// part Σ f_strut_i (1, x_i, y_i) by least norm, then f_unsprung_i = q_wheel_i + f_strut_i.
fn inputs_for(q: &V7) -> ([f64; 4], [f64; 4]) {
    let xy = strut_xy();
    let g = SMatrix::<f64, 3, 4>::from_fn(|r, c| [1.0, xy[c].0, xy[c].1][r]);
    let gg: Matrix3<f64> = g * g.transpose();
    let body = Vector3::new(q[0], q[1], q[2]);
    let f_s = g.transpose() * gg.try_inverse().expect("regular") * body;
    let f_strut: [f64; 4] = std::array::from_fn(|i| f_s[i]);
    let f_unsprung: [f64; 4] = std::array::from_fn(|i| q[3 + i] + f_strut[i]);
    (f_strut, f_unsprung)
}

fn set_forces(r: &mut Runner<FullVehicle>, f_strut: &[f64; 4], f_unsprung: &[f64; 4]) {
    for (i, c) in CORNERS.iter().enumerate() {
        r.set(&format!("f_strut_{c}"), f_strut[i]).unwrap();
        r.set(&format!("f_unsprung_{c}"), f_unsprung[i]).unwrap();
    }
}

fn state(r: &mut Runner<FullVehicle>) -> V7 {
    V7::from_fn(|d, _| r.get(DOFS[d]).unwrap())
}

/// Mean frequency from the zero crossings (linear interpolation) of a sampled signal.
fn zero_crossing_frequency(ts: &[f64], ys: &[f64]) -> f64 {
    let mut crossings = Vec::new();
    for k in 1..ys.len() {
        if (ys[k - 1] < 0.0) != (ys[k] < 0.0) {
            let s = ys[k - 1] / (ys[k - 1] - ys[k]);
            crossings.push(ts[k - 1] + s * (ts[k] - ts[k - 1]));
        }
    }
    assert!(crossings.len() >= 20, "only {} zero crossings", crossings.len());
    (crossings.len() - 1) as f64 / (2.0 * (crossings[crossings.len() - 1] - crossings[0]))
}

/// Undamped free response after a short force pulse with the spatial pattern
/// M φ_k, which excites mode k alone if the unit's M and K are those above.
/// Returns the frequency identified from the zero crossings of the
/// coordinate that carries most of the mode's kinetic energy, and the largest
/// departure of the response from the mode shape (M-norm, relative).
fn simulate_mode(mode: &Mode) -> (f64, f64, &'static str) {
    let (m, _) = mass_stiffness();
    let period = 1.0 / mode.f_hz;
    let h = period / 200.0;
    let mut r: Runner<FullVehicle> = Runner::new();
    for name in ["c_s_front", "c_s_rear", "c_t"] {
        r.set(name, 0.0).unwrap();
    }
    r.init(0.0).unwrap();
    // Pulse of one communication step; scaled so the modal velocity after it is 0.05 (kg^½·m/s).
    let q = m * mode.shape * (0.05 / h);
    let (f_strut, f_unsprung) = inputs_for(&q);
    set_forces(&mut r, &f_strut, &f_unsprung);
    r.step(h).unwrap();
    set_forces(&mut r, &[0.0; 4], &[0.0; 4]);
    let energy: Vec<f64> = (0..7).map(|d| m[(d, d)] * mode.shape[d].powi(2)).collect();
    let dof = (0..7).max_by(|&p, &q| energy[p].partial_cmp(&energy[q]).unwrap()).unwrap();
    let (mut ts, mut ys) = (Vec::new(), Vec::new());
    let (mut worst_residual, mut largest): (f64, f64) = (0.0, 0.0);
    for _ in 0..(30 * 200) {
        r.step(h).unwrap();
        let x = state(&mut r);
        let modal = (mode.shape.transpose() * m * x)[0];
        let residual = x - mode.shape * modal;
        worst_residual = worst_residual.max((residual.transpose() * m * residual)[0].sqrt());
        largest = largest.max((x.transpose() * m * x)[0].sqrt());
        ts.push(r.time());
        ys.push(x[dof]);
    }
    (zero_crossing_frequency(&ts, &ys), worst_residual / largest, DOFS[dof])
}

#[test]
fn free_response_frequencies_match_the_analytic_modes() {
    let modes = modes();
    println!("  mode                              analytic [Hz]   simulated [Hz]   error %   from     off-shape");
    let mut worst: f64 = 0.0;
    for mode in &modes {
        let (f_sim, off_shape, dof) = simulate_mode(mode);
        let err = 100.0 * (f_sim - mode.f_hz) / mode.f_hz;
        println!(
            "  {:<32}  {:>12.6}   {:>14.6}   {:>+8.5}   {:<7}  {:.1e}",
            mode.name, mode.f_hz, f_sim, err, dof, off_shape
        );
        assert!(err.abs() < 0.5, "{}: simulated {f_sim} Hz, analytic {} Hz ({err:+.3} %)", mode.name, mode.f_hz);
        assert!(off_shape < 1e-5, "{}: the response leaves the mode shape by {off_shape:.2e}", mode.name);
        worst = worst.max(err.abs());
    }
    println!("  worst frequency error {worst:.2e} %");
    let names: Vec<&str> = modes.iter().map(|m| m.name.as_str()).collect();
    for expected in ["body heave", "body pitch", "body roll"] {
        assert!(names.contains(&expected), "no mode named {expected}: {names:?}");
    }
    assert_eq!(names.iter().filter(|n| n.contains("wheels")).count(), 4, "{names:?}");
}

/// Haversine bump of height `hgt` between t0 and t0 + dur, and its slope.
fn bump(t: f64, t0: f64, dur: f64, hgt: f64) -> (f64, f64) {
    if t <= t0 || t >= t0 + dur {
        return (0.0, 0.0);
    }
    let w = 2.0 * PI / dur;
    (0.5 * hgt * (1.0 - (w * (t - t0)).cos()), 0.5 * hgt * w * (w * (t - t0)).sin())
}

/// Road under corner `c`: piecewise linear between the samples at t and t + h,
/// its slope given both as the input derivative and as y_road_dot, so that the
/// tire sees exactly the road whose work e_road integrates.
fn set_road(r: &mut Runner<FullVehicle>, c: &str, y: f64, y_next: f64, h: f64) {
    let slope = (y_next - y) / h;
    r.set(&format!("y_road_{c}"), y).unwrap();
    r.set_input_derivative(&format!("y_road_{c}"), slope).unwrap();
    r.set(&format!("y_road_dot_{c}"), slope).unwrap();
}

/// Drives the car over bumps (per corner: start time, or None for a flat
/// road), 5 cm high, 0.2 s long; returns the largest |phi|, |phi_dot|, the
/// first extremum of theta and phi, and the largest left/right wheel difference.
fn drive(starts: [Option<f64>; 4], t_end: f64) -> (f64, f64, f64, f64, f64) {
    let h = 1e-3;
    let mut r: Runner<FullVehicle> = Runner::new();
    r.init(0.0).unwrap();
    let (mut phi_max, mut phi_dot_max, mut lr_max): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let (mut theta_first, mut phi_first) = (0.0, 0.0);
    let mut t = 0.0;
    while t < t_end - 0.5 * h {
        for (i, c) in CORNERS.iter().enumerate() {
            let (y0, y1) = match starts[i] {
                Some(t0) => (bump(t, t0, 0.2, 0.05).0, bump(t + h, t0, 0.2, 0.05).0),
                None => (0.0, 0.0),
            };
            set_road(&mut r, c, y0, y1, h);
        }
        r.step(h).unwrap();
        t = r.time();
        let (phi, theta) = (r.get("phi").unwrap(), r.get("theta").unwrap());
        phi_max = phi_max.max(phi.abs());
        phi_dot_max = phi_dot_max.max(r.get("phi_dot").unwrap().abs());
        if theta_first == 0.0 && theta.abs() > 1e-6 {
            theta_first = theta;
        }
        if phi_first == 0.0 && phi.abs() > 1e-6 {
            phi_first = phi;
        }
        for (l, rr) in [("fl", "fr"), ("rl", "rr")] {
            lr_max = lr_max.max((r.get(&format!("z_u_{l}")).unwrap() - r.get(&format!("z_u_{rr}")).unwrap()).abs());
        }
    }
    (phi_max, phi_dot_max, theta_first, phi_first, lr_max)
}

#[test]
fn symmetric_road_gives_no_roll() {
    // Both front wheels at 0.1 s, both rear wheels a wheelbase later at 30 km/h.
    let delay = (A + B) / (30.0 / 3.6);
    let (phi_max, phi_dot_max, theta_first, _, lr) =
        drive([Some(0.1), Some(0.1), Some(0.1 + delay), Some(0.1 + delay)], 3.0);
    println!("symmetric: max |phi| = {phi_max:.1e} rad, max |phi_dot| = {phi_dot_max:.1e} rad/s, max |z_u_l - z_u_r| = {lr:.1e} m");
    assert!(phi_max < 1e-12 && phi_dot_max < 1e-12 && lr < 1e-12);
    assert!(theta_first > 0.0, "a bump under the front axle must lift the nose first (theta > 0): {theta_first}");
    // Control: the same bump under the left front wheel alone rolls the car, left side up first.
    let (phi_max, _, theta_first, phi_first, _) = drive([Some(0.1), None, None, None], 1.0);
    println!(
        "left front only: max |phi| = {phi_max:.2e} rad, first phi {phi_first:+.2e}, first theta {theta_first:+.2e}"
    );
    assert!(phi_max > 1e-3 && phi_first > 0.0 && theta_first > 0.0);
}

#[test]
fn energy_ledger_closes_for_a_bump_on_one_wheel() {
    // 5 cm haversine under the right rear wheel, plus the external ports:
    // a force pulse on the left front strut and on the right front wheel.
    let h = 1e-3;
    let mut r: Runner<FullVehicle> = Runner::new();
    r.init(0.0).unwrap();
    let (mut worst, mut e_road_max, mut e_ext_max): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut t = 0.0;
    while t < 4.0 - 0.5 * h {
        let (y0, y1) = (bump(t, 0.2, 0.2, 0.05).0, bump(t + h, 0.2, 0.2, 0.05).0);
        set_road(&mut r, "rr", y0, y1, h);
        let pulse = if (1.0..1.05).contains(&t) { 1.0 } else { 0.0 };
        r.set("f_strut_fl", 800.0 * pulse).unwrap();
        r.set("f_unsprung_fr", -500.0 * pulse).unwrap();
        r.step(h).unwrap();
        t = r.time();
        worst = worst.max(r.get("e_balance").unwrap().abs());
        e_road_max = e_road_max.max(r.get("e_road").unwrap().abs());
        e_ext_max = e_ext_max.max(r.get("e_ext").unwrap().abs());
    }
    let (e_kin, e_pot, e_dis) =
        (r.get("e_kinetic").unwrap(), r.get("e_potential").unwrap(), r.get("e_dissipated").unwrap());
    let scale = e_road_max + e_ext_max;
    println!(
        "e_road max {e_road_max:.4} J, e_ext max {e_ext_max:.4} J; at 4 s kinetic {e_kin:.3e}, potential {e_pot:.3e}, dissipated {e_dis:.4} J; worst residual {worst:.2e} J = {:.2e} relative",
        worst / scale
    );
    assert!(e_road_max > 1.0 && e_ext_max > 0.1 && e_dis > 0.5 * scale);
    assert!(worst < 1e-6 * scale, "ledger residual {worst:.3e} J against {scale:.3} J");
}

#[test]
fn bad_parameters_are_refused_by_name() {
    for name in ["m_b", "i_pitch", "i_roll", "a", "b", "t_f", "t_r", "m_u_front", "m_u_rear", "k_t"] {
        for value in [0.0, -1.0] {
            let mut r: Runner<FullVehicle> = Runner::new();
            let err = r.set(name, value).expect_err(&format!("{name} = {value} accepted")).to_string();
            assert!(err.contains(&format!("'{name}'")), "{name} = {value}: message does not name it: {err}");
        }
    }
    for name in ["k_s_front", "c_s_rear", "c_t", "m_attached_fl", "m_attached_rr"] {
        let mut r: Runner<FullVehicle> = Runner::new();
        let err = r.set(name, -1.0).expect_err(&format!("{name} = -1 accepted")).to_string();
        assert!(err.contains(&format!("'{name}'")), "{name}: {err}");
    }
    // A refused set changes nothing: the instance still initializes and runs.
    let mut r: Runner<FullVehicle> = Runner::new();
    assert!(r.set("m_b", -5.0).is_err());
    r.init(0.0).unwrap();
    r.step(1e-3).unwrap();
    assert_eq!(r.get("m_b").unwrap(), M_B);
}

#[test]
fn calculated_parameters_follow_the_parameters() {
    // 2 kg of devices on the left front wheel; static strut loads from statics with the CG on the centreline.
    let mut r: Runner<FullVehicle> = Runner::new();
    r.set("m_attached_fl", 2.0).unwrap();
    r.init(0.0).unwrap();
    assert_eq!(r.get("m_wheel_fl").unwrap(), 20.0);
    assert_eq!(r.get("m_wheel_rr").unwrap(), 14.0);
    let l = A + B;
    assert!((r.get("f_static_front").unwrap() - M_B * 9.81 * B / (2.0 * l)).abs() < 1e-9);
    assert!((r.get("f_static_rear").unwrap() - M_B * 9.81 * A / (2.0 * l)).abs() < 1e-9);
}

#[test]
fn spring_damper_force_derivative_matches_finite_difference() {
    let h = 1e-4;
    let mut r: Runner<FullVehicle> = Runner::new();
    r.init(0.0).unwrap();
    r.set("f_strut_rl", 300.0).unwrap();
    r.set("f_unsprung_fr", 200.0).unwrap();
    for _ in 0..300 {
        r.step(h).unwrap();
    }
    for c in CORNERS {
        let name = format!("f_spring_damper_{c}");
        let (f0, d0) = (r.get(&name).unwrap(), r.get_output_derivative(&name).unwrap());
        r.step(h).unwrap();
        let (f1, d1) = (r.get(&name).unwrap(), r.get_output_derivative(&name).unwrap());
        let fd = (f1 - f0) / h;
        let mean = 0.5 * (d0 + d1);
        assert!((fd - mean).abs() < 1e-3 * mean.abs().max(1.0), "{name}: finite difference {fd}, derivative {mean}");
    }
}

/// Every output with a derivative, asked in one fmi2GetRealOutputDerivatives
/// (one evaluation of the model: `output_derivatives`), equals each asked
/// alone, bit for bit, and each is the slope of its output: the trapezoid of
/// the derivatives at both ends of a step against the output's change.
#[test]
fn all_output_derivatives_in_one_call_match_each_alone_and_the_finite_differences() {
    let h = 1e-4;
    let mut names: Vec<String> = ["z_s", "v_s", "theta", "theta_dot", "phi", "phi_dot"].map(String::from).to_vec();
    for c in CORNERS {
        for q in ["z_u", "v_u", "defl", "defl_dot", "z_s", "v_s", "f_spring_damper"] {
            names.push(format!("{q}_{c}"));
        }
    }
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut r: Runner<FullVehicle> = Runner::new();
    r.init(0.0).unwrap();
    r.set("f_strut_rl", 300.0).unwrap();
    r.set("f_unsprung_fr", 200.0).unwrap();
    r.set("y_road_fl", 0.01).unwrap();
    for _ in 0..300 {
        r.step(h).unwrap();
    }
    let values = |r: &mut Runner<FullVehicle>| -> Vec<f64> { names.iter().map(|n| r.get(n).unwrap()).collect() };
    let (f0, d0) = (values(&mut r), r.get_output_derivatives(&names).unwrap());
    for (name, d) in names.iter().zip(&d0) {
        assert_eq!(r.get_output_derivative(name).unwrap().to_bits(), d.to_bits(), "{name}");
    }
    r.step(h).unwrap();
    let (f1, d1) = (values(&mut r), r.get_output_derivatives(&names).unwrap());
    for (k, name) in names.iter().enumerate() {
        let (fd, mean) = ((f1[k] - f0[k]) / h, 0.5 * (d0[k] + d1[k]));
        assert!(mean != 0.0, "{name}: the forcing moves it");
        assert!(
            (fd - mean).abs() < 1e-4 * (d0[k].abs() + d1[k].abs()),
            "{name}: finite difference {fd}, derivative {mean}"
        );
    }
    // One output without a derivative fails the call, naming it.
    let err = r.get_output_derivatives(&["z_s", "a_s", "v_s"]).unwrap_err().to_string();
    assert_eq!(err, "the derivative of 'a_s' is not available");
}

#[test]
fn direct_dependencies_are_declared_exactly() {
    let mut d = Declarations::default();
    let _ = FullVehicle::declare(&mut d);
    let names = |out: &str| -> Vec<String> {
        let decl = d.by_name(out).unwrap_or_else(|| panic!("no {out}"));
        let mut v: Vec<String> =
            decl.depends_on.iter().map(|r: &VarRef| d.find(*r).expect("declared").name.clone()).collect();
        v.sort();
        v
    };
    let sorted = |v: Vec<String>| -> Vec<String> {
        let mut v = v;
        v.sort();
        v
    };
    let all_struts = sorted(CORNERS.iter().map(|c| format!("f_strut_{c}")).collect());
    assert_eq!(names("a_s"), all_struts);
    for c in CORNERS {
        assert_eq!(names(&format!("a_s_{c}")), all_struts);
        assert_eq!(
            names(&format!("a_u_{c}")),
            sorted(vec![
                format!("f_strut_{c}"),
                format!("f_unsprung_{c}"),
                format!("y_road_{c}"),
                format!("y_road_dot_{c}")
            ])
        );
        assert_eq!(names(&format!("f_tire_{c}")), sorted(vec![format!("y_road_{c}"), format!("y_road_dot_{c}")]));
        for out in ["z_u", "v_u", "defl", "defl_dot", "f_spring_damper", "z_s", "v_s"] {
            assert!(names(&format!("{out}_{c}")).is_empty(), "{out}_{c} depends on an input");
        }
    }
    for out in [
        "z_s",
        "v_s",
        "theta",
        "theta_dot",
        "phi",
        "phi_dot",
        "e_road",
        "e_ext",
        "e_kinetic",
        "e_potential",
        "e_dissipated",
    ] {
        assert!(names(out).is_empty(), "{out} depends on an input");
    }
    // Every output is covered above or by the per-corner list.
    let outputs = d.variables.iter().filter(|v| format!("{:?}", v.causality) == "Output").count();
    assert_eq!(outputs, 12 + 4 * 10, "unexpected number of outputs");
}

/// Damping matrix, assembled like K from the dissipation function.
fn damping() -> M7 {
    let mut c = M7::zeros();
    for (i, (x, y)) in strut_xy().into_iter().enumerate() {
        let mut g = V7::zeros();
        g[0] = 1.0;
        g[1] = x;
        g[2] = y;
        g[3 + i] = -1.0;
        c += C_S[i] * g * g.transpose();
        c[(3 + i, 3 + i)] += C_T;
    }
    c
}

/// Complex amplitude X of x = Re(X e^{iwt}) per unit road amplitude under tire fl:
/// (-w² M + i w C + K) X = (k_t + i w c_t) e_fl.
fn road_transfer(w: f64) -> SVector<Complex<f64>, 7> {
    let (m, k) = mass_stiffness();
    let c = damping();
    let i = Complex::new(0.0, 1.0);
    let a =
        SMatrix::<Complex<f64>, 7, 7>::from_fn(|r, s| Complex::from(k[(r, s)] - w * w * m[(r, s)]) + i * w * c[(r, s)]);
    let mut rhs = SVector::<Complex<f64>, 7>::zeros();
    rhs[3] = Complex::from(K_T) + i * w * C_T;
    a.lu().solve(&rhs).expect("regular")
}

/// Least-squares fit of y = p sin(wt) + q cos(wt) + r; returns X = q - i p (x = Re(X e^{iwt})).
fn complex_amplitude(ts: &[f64], ys: &[f64], w: f64) -> Complex<f64> {
    let mut n = Matrix3::<f64>::zeros();
    let mut rhs = Vector3::<f64>::zeros();
    for (&t, &y) in ts.iter().zip(ys) {
        let phi = Vector3::new((w * t).sin(), (w * t).cos(), 1.0);
        n += phi * phi.transpose();
        rhs += phi * y;
    }
    let c = n.lu().solve(&rhs).expect("regular");
    Complex::new(c[1], -c[0])
}

#[test]
fn harmonic_road_under_one_wheel_matches_the_damped_transfer_function() {
    // Damping, the road path (k_t, c_t) and the per-axle c_s are what the
    // undamped mode test does not see.
    let y0 = 0.005;
    let mut worst: f64 = 0.0;
    println!("  f [Hz]   dof      |X/Y| sim      |X/Y| closed   complex err");
    for f in [0.5, 1.0, 1.4, 2.0, 4.0, 8.0, 16.6, 25.0] {
        let w = 2.0 * PI * f;
        let period = 1.0 / f;
        let h = (period / 200.0).min(1e-3);
        let t_settle = 12.0;
        let t_end = t_settle + (2.0 * f).ceil().max(2.0) * period;
        let mut r: Runner<FullVehicle> = Runner::new();
        r.init(0.0).unwrap();
        let mut ts = Vec::new();
        let mut xs: Vec<V7> = Vec::new();
        let mut t = 0.0;
        while t < t_end - 0.5 * h {
            set_road(&mut r, "fl", y0 * (w * t).sin(), y0 * (w * (t + h)).sin(), h);
            r.step(h).unwrap();
            t = r.time();
            if t > t_settle - 1e-12 {
                ts.push(t);
                xs.push(state(&mut r));
            }
        }
        // The road y0 sin(wt) = Re(-i y0 e^{iwt}).
        let reference = road_transfer(w) * Complex::new(0.0, -y0);
        let scale = reference.iter().map(|z| z.norm()).fold(0.0, f64::max);
        for d in 0..7 {
            let ys: Vec<f64> = xs.iter().map(|x| x[d]).collect();
            let sim = complex_amplitude(&ts, &ys, w);
            // Relative to the DOF's own amplitude, floored at 1e-3 of the largest one
            // (radians and metres are compared as they are: lever arms are about 1 m).
            let err = (sim - reference[d]).norm() / reference[d].norm().max(1e-3 * scale);
            worst = worst.max(err);
            if d == 0 || d == 1 || d == 2 || d == 3 || d == 6 {
                println!(
                    "  {f:>6.2}   {:<7}  {:>12.5e}   {:>12.5e}   {err:.1e}",
                    DOFS[d],
                    sim.norm() / y0,
                    reference[d].norm() / y0
                );
            }
            assert!(err < 2e-3, "{f} Hz, {}: simulated {sim}, closed form {}", DOFS[d], reference[d]);
        }
    }
    println!("  worst complex amplitude error {worst:.1e}");
}
