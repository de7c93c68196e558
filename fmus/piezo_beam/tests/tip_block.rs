//! The tip mass as a block (centre offset along the beam, rotary inertia)
//! against a finite-element model built here: Euler-Bernoulli beam elements
//! with Hermite cubics, the block as a rigid body on the end node, and the
//! generalised eigenproblem solved with nalgebra. Nothing of the unit's
//! characteristic equation or shapes is used.

use fmu_builder::Runner;
use nalgebra::{DMatrix, SymmetricEigen};
use piezo_beam::PiezoBeam;
use std::f64::consts::PI;

mod common;
use common::*;

/// FE modes of the clamped beam with a rigid block (mass mt, centre e from the
/// end, inertia i about its centre): (frequencies [Hz], phi(L), sigma) of the
/// first `n`, mass-normalised.
fn fe_modes(mt: f64, e: f64, i: f64, n: usize) -> Vec<(f64, f64, f64)> {
    let m = B * (RHO_S * HS + 2.0 * RHO_P * HP);
    let yi = B / 12.0 * YS * HS.powi(3) + 2.0 * B * YP * (HP.powi(3) / 12.0 + HP * ((HP + HS) / 2.0).powi(2));
    let ne = 80;
    let h = L / ne as f64;
    let dofs = 2 * ne; // node 0 clamped: nodes 1..=ne, (w, slope) each
    let mut k = DMatrix::<f64>::zeros(dofs, dofs);
    let mut mm = DMatrix::<f64>::zeros(dofs, dofs);
    let ke = [
        [12.0, 6.0 * h, -12.0, 6.0 * h],
        [6.0 * h, 4.0 * h * h, -6.0 * h, 2.0 * h * h],
        [-12.0, -6.0 * h, 12.0, -6.0 * h],
        [6.0 * h, 2.0 * h * h, -6.0 * h, 4.0 * h * h],
    ];
    let me = [
        [156.0, 22.0 * h, 54.0, -13.0 * h],
        [22.0 * h, 4.0 * h * h, 13.0 * h, -3.0 * h * h],
        [54.0, 13.0 * h, 156.0, -22.0 * h],
        [-13.0 * h, -3.0 * h * h, -22.0 * h, 4.0 * h * h],
    ];
    for el in 0..ne {
        // Global dofs of the element's (w0, s0, w1, s1); -1 for the clamp.
        let g = |a: usize| -> Option<usize> {
            let node = el + a / 2;
            (node > 0).then(|| 2 * (node - 1) + a % 2)
        };
        for a in 0..4 {
            for b in 0..4 {
                if let (Some(p), Some(q)) = (g(a), g(b)) {
                    k[(p, q)] += yi / h.powi(3) * ke[a][b];
                    mm[(p, q)] += m * h / 420.0 * me[a][b];
                }
            }
        }
    }
    // The block: its centre moves by w + e s, it turns by s.
    let (w, s) = (dofs - 2, dofs - 1);
    mm[(w, w)] += mt;
    mm[(w, s)] += mt * e;
    mm[(s, w)] += mt * e;
    mm[(s, s)] += i + mt * e * e;
    // K x = w^2 M x  ->  (C^-1 K C^-T) y = w^2 y, M = C C^T, x = C^-T y.
    let c = mm.clone().cholesky().expect("mass matrix positive definite").l();
    let ci = c.clone().try_inverse().unwrap();
    let a = &ci * &k * ci.transpose();
    let a = 0.5 * (&a + a.transpose());
    let eig = SymmetricEigen::new(a);
    let mut order: Vec<usize> = (0..dofs).collect();
    order.sort_by(|&p, &q| eig.eigenvalues[p].partial_cmp(&eig.eigenvalues[q]).unwrap());
    // A rigid translation of the clamp: 1 on every w dof.
    let r = DMatrix::<f64>::from_fn(dofs, 1, |p, _| if p % 2 == 0 { 1.0 } else { 0.0 });
    order[..n]
        .iter()
        .map(|&p| {
            let x = ci.transpose() * eig.eigenvectors.column(p);
            let sigma = (x.transpose() * &mm * &r)[(0, 0)];
            let phi_tip = x[w];
            // One sign for the shape: tip deflection positive.
            let sgn = phi_tip.signum();
            (eig.eigenvalues[p].sqrt() / (2.0 * PI), sgn * phi_tip, sgn * sigma)
        })
        .collect()
}

fn unit(mt: f64, e: f64, i: f64) -> Runner<PiezoBeam> {
    let mut r = Runner::<PiezoBeam>::new();
    r.set("m_tip", mt).unwrap();
    r.set("tip_offset", e).unwrap();
    r.set("tip_inertia", i).unwrap();
    r.set_int("n_modes", 3).unwrap();
    r.init(0.0).unwrap();
    r
}

#[test]
fn a_block_on_the_end_matches_a_finite_element_model() {
    // 10 g: a steel cube of 10.8 mm (I = M a^2/6) at the end, centred 15 mm
    // inboard, and centred 5 mm outboard; and a point mass for reference.
    let a = 0.0108;
    let i_cube = 0.01 * a * a / 6.0;
    for (mt, e, i) in
        [(0.01, 0.0, 0.0), (0.01, -0.015, i_cube), (0.01, 0.005, i_cube), (0.004, -0.03, 0.0), (0.01, -0.06, 0.0)]
    {
        let mut r = unit(mt, e, i);
        let fe = fe_modes(mt, e, i, 3);
        for (k, (f_fe, _, _)) in fe.iter().enumerate() {
            let f = r.get(&format!("f_mode_{}", k + 1)).unwrap();
            let err = (f - f_fe) / f_fe;
            println!(
                "m_tip {mt} kg, offset {e} m, inertia {i:.3e}: mode {} {f:.6} Hz, FE {f_fe:.6} Hz ({err:+.2e})",
                k + 1
            );
            assert!(err.abs() < 1e-6, "mode {}: {f} Hz against FE {f_fe} Hz", k + 1);
        }
        // Mode 1 referred to the tip: m_modal_1 = 1/phi(L)^2, forcing_1 = phi(L) sigma.
        let (_, phi, sigma) = fe[0];
        let m_modal = r.get("m_modal_1").unwrap();
        let forcing = r.get("forcing_1").unwrap();
        println!(
            "  m_modal_1 {m_modal:.6e} kg (FE {:.6e}), forcing_1 {forcing:.7} (FE {:.7})",
            1.0 / (phi * phi),
            phi * sigma
        );
        assert!((m_modal * phi * phi - 1.0).abs() < 1e-6, "m_modal_1 {m_modal} against FE {}", 1.0 / (phi * phi));
        assert!((forcing / (phi * sigma) - 1.0).abs() < 1e-6, "forcing_1 {forcing} against FE {}", phi * sigma);
    }
}

#[test]
fn moving_the_block_towards_the_clamp_raises_the_frequency_towards_the_bare_beams() {
    // The block is a rigid body on the end: its centre moves by w(L) + e w'(L),
    // about (1 + 1.5 e/L) w(L) in mode 1 (a tip-loaded cantilever's slope is
    // 1.5 w/L), so the mass the mode carries falls as e goes from 0 to -2L/3.
    let bare = unit(0.0, 0.0, 0.0).get("f_sc").unwrap();
    let mut last = 0.0;
    for e in [0.0, -0.01, -0.02, -0.03, -0.04] {
        let f = unit(0.01, e, 0.0).get("f_sc").unwrap();
        assert!(f > last && f < bare, "offset {e}: {f} Hz (bare {bare} Hz, previous {last} Hz)");
        last = f;
    }
}

#[test]
fn a_block_behind_the_clamp_is_refused() {
    let mut r = Runner::<PiezoBeam>::new();
    r.set("m_tip", 0.01).unwrap();
    r.set("tip_offset", -0.07).unwrap();
    let e = r.init(0.0).unwrap_err().to_string();
    assert!(e.contains("tip_offset"), "{e}");
}
