//! seat against closed forms: 3-DOF transmissibility, stick/slip, energy ledger.
use fmu_builder::Runner;
use seat::Seat;
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug)]
struct C(f64, f64);
impl C {
    fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
    fn sub(self, o: C) -> C {
        C(self.0 - o.0, self.1 - o.1)
    }
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn div(self, o: C) -> C {
        let d = o.0 * o.0 + o.1 * o.1;
        C((self.0 * o.0 + self.1 * o.1) / d, (self.1 * o.0 - self.0 * o.1) / d)
    }
    fn abs(self) -> f64 {
        self.0.hypot(self.1)
    }
}

#[allow(clippy::needless_range_loop)]
/// Complex amplitudes X1, X2, X3 per unit floor displacement (Appendix A, mu_s = 0, f_act = 0).
fn analytic(f: f64) -> [C; 3] {
    let (m1, m2, m3) = (25.18, 46.77, 8.04);
    let (d12, c12, d23, c23, d2, c2, ds, cs) = (582.0, 15815.0, 59.0, 5809.0, 5.0, 50.0, 1000.0, 10000.0);
    let w = 2.0 * PI * f;
    let z = |m: f64, c: f64, d: f64| C(c - m * w * w, d * w); // c + i w d - m w^2
    let e = |c: f64, d: f64| C(c, d * w);
    let mut a = [
        [z(m1, cs + c12, ds + d12), C(0.0, 0.0).sub(e(c12, d12)), C(0.0, 0.0)],
        [C(0.0, 0.0).sub(e(c12, d12)), z(m2, c12 + c23 + c2, d12 + d23 + d2), C(0.0, 0.0).sub(e(c23, d23))],
        [C(0.0, 0.0), C(0.0, 0.0).sub(e(c23, d23)), z(m3, c23, d23)],
    ];
    let mut b = [e(cs, ds), e(c2, d2), C(0.0, 0.0)];
    for k in 0..3 {
        for r in k + 1..3 {
            let q = a[r][k].div(a[k][k]);
            for c in k..3 {
                a[r][c] = a[r][c].sub(q.mul(a[k][c]));
            }
            b[r] = b[r].sub(q.mul(b[k]));
        }
    }
    let mut x = [C(0.0, 0.0); 3];
    for k in (0..3).rev() {
        let mut s = b[k];
        for c in k + 1..3 {
            s = s.sub(a[k][c].mul(x[c]));
        }
        x[k] = s.div(a[k][k]);
    }
    let _ = C::add;
    x
}

/// Runs a harmonic floor displacement and returns the fitted amplitudes of x1, x3 over the last periods.
fn simulated(f: f64, amp: f64, mu: f64) -> (f64, f64, Runner<Seat>) {
    let mut r = Runner::<Seat>::new();
    r.set("mu_s", mu).unwrap();
    r.init(0.0).unwrap();
    let w = 2.0 * PI * f;
    let h = 5e-4;
    let t_end = (6.0f64).max(8.0 / f);
    let t_fit = t_end - (4.0f64).max((2.0 * f).ceil()) / f;
    let n = (t_end / h).round() as usize;
    let (mut s1, mut c1, mut s3, mut c3, mut nn) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..n {
        let t = k as f64 * h;
        r.set("x_floor", amp * (w * t).sin()).unwrap();
        r.set("v_floor", amp * w * (w * t).cos()).unwrap();
        r.set_input_derivative("x_floor", amp * w * (w * t).cos()).unwrap();
        r.set_input_derivative("v_floor", -amp * w * w * (w * t).sin()).unwrap();
        r.step(h).unwrap();
        let te = t + h;
        if te > t_fit {
            let (x1, x3) = (r.get("x1").unwrap(), r.get("x3").unwrap());
            s1 += x1 * (w * te).sin();
            c1 += x1 * (w * te).cos();
            s3 += x3 * (w * te).sin();
            c3 += x3 * (w * te).cos();
            nn += 1.0;
        }
    }
    let a1 = 2.0 * (s1 * s1 + c1 * c1).sqrt() / nn;
    let a3 = 2.0 * (s3 * s3 + c3 * c3).sqrt() / nn;
    (a1 / amp, a3 / amp, r)
}

#[test]
fn transmissibility_matches_the_analytic_three_dof_response() {
    let mut worst: f64 = 0.0;
    for &f in &[0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0] {
        let x = analytic(f);
        let (t1, t3, _) = simulated(f, 1e-3, 0.0);
        let e1 = (t1 / x[0].abs() - 1.0).abs();
        let e3 = (t3 / x[2].abs() - 1.0).abs();
        println!("f = {f:5.1} Hz  seat |X1/Xs| sim {t1:.5} analytic {:.5} (err {:.2e})  head |X3/Xs| sim {t3:.5} analytic {:.5} (err {:.2e})", x[0].abs(), e1, x[2].abs(), e3);
        worst = worst.max(e1).max(e3);
    }
    println!("worst relative error {worst:.2e}");
    assert!(worst < 0.01, "transmissibility off by {worst}");
}

#[test]
fn friction_sticks_at_small_amplitude_and_slips_at_large() {
    // 1 Hz floor; friction limit mu (m1+m2+m3) g = 0.05 * 79.99 * 9.81 = 39.2 N.
    let f = 1.0;
    let w = 2.0 * PI * f;
    // small: 0.2 m/s2 floor acceleration (about 16 N of inertia force for 80 kg): sticks
    let (t_small, _, _) = simulated(f, 0.2 / (w * w), 0.05);
    // large: 3 m/s2 (about 240 N): slips
    let (t_large, _, mut r) = simulated(f, 3.0 / (w * w), 0.05);
    // relative travel amplitude per floor amplitude: |X1/Xs - 1| approximated through |X1/Xs|
    println!("mu_s = 0.05: |X1/Xs| small amplitude {t_small:.5}, large amplitude {t_large:.5}");
    let e_f = r.get("e_friction").unwrap();
    println!("friction loss at large amplitude {e_f:.3} J");
    // sticking: the seat moves with the floor (ratio 1 within the regularisation creep)
    assert!((t_small - 1.0).abs() < 0.02, "small amplitude should stick: {t_small}");
    assert!((t_large - 1.0).abs() > 0.1, "large amplitude should slip: {t_large}");
    assert!(e_f > 1.0);
}

#[test]
fn energy_ledger_closes_with_friction_and_actuator() {
    let mut r = Runner::<Seat>::new();
    r.set("mu_s", 0.05).unwrap();
    r.init(0.0).unwrap();
    let h = 5e-4;
    let mut through: f64 = 0.0;
    for k in 0..8000 {
        let t = k as f64 * h;
        let (x, v) = (
            0.02 * (2.0 * PI * 1.3 * t).sin() + 0.005 * (2.0 * PI * 4.1 * t).sin(),
            0.02 * 2.0 * PI * 1.3 * (2.0 * PI * 1.3 * t).cos() + 0.005 * 2.0 * PI * 4.1 * (2.0 * PI * 4.1 * t).cos(),
        );
        r.set("x_floor", x).unwrap();
        r.set("v_floor", v).unwrap();
        r.set("f_act", 30.0 * (2.0 * PI * 0.7 * t).sin()).unwrap();
        r.step(h).unwrap();
        through = through.max(r.get("e_dissipated").unwrap());
    }
    let bal = r.get("e_balance").unwrap();
    let (ef, ea, ed, efr) = (
        r.get("e_floor").unwrap(),
        r.get("e_act").unwrap(),
        r.get("e_dissipated").unwrap(),
        r.get("e_friction").unwrap(),
    );
    println!("e_floor {ef:.4} J, e_act {ea:.4} J, e_dissipated {ed:.4} J (friction {efr:.4} J), kinetic {:.4}, potential {:.4}, balance {bal:.3e} J", r.get("e_kinetic").unwrap(), r.get("e_potential").unwrap());
    assert!(efr > 0.1 * ed && efr < ed);
    assert!(bal.abs() < 1e-3 * through, "ledger off by {bal} J of {through} J");
}

#[test]
fn a1_depends_directly_on_f_act() {
    let mut r = Runner::<Seat>::new();
    r.init(0.0).unwrap();
    r.set("f_act", 25.18).unwrap();
    assert!((r.get("a1").unwrap() - 1.0).abs() < 1e-12);
}

#[test]
fn bad_parameters_are_refused() {
    let mut r = Runner::<Seat>::new();
    assert!(r.set("m1", 0.0).is_err());
    assert!(r.set("mu_s", -0.1).is_err());
}

/// Without friction (the default) the seat is linear and the framework steps
/// it exactly; with friction (the bundled scenarios' mu_s = 0.05) the
/// integrator does.
#[test]
fn the_frictionless_seat_is_stepped_exactly_and_friction_by_the_integrator() {
    for (mu, exact) in [(0.0, true), (0.05, false)] {
        let mut r: Runner<Seat> = Runner::new();
        r.set("mu_s", mu).unwrap();
        r.init(0.0).unwrap();
        assert_eq!(r.instance().sim.linear.is_some(), exact, "mu_s = {mu}");
    }
}
