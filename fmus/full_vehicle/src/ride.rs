//! The linear 7-DOF ride model (body heave, pitch, roll; four wheel hops)
//! about the static equilibrium: corner geometry, strut and tire forces, the
//! accelerations and the energy terms. No FMI here.
//!
//! Axes: x forward, y to the left, z up, origin at the body's centre of
//! gravity. `theta` > 0 lifts the front (nose up), `phi` > 0 lifts the left
//! side. A point (x, y) of the body moves vertically by z + x·theta + y·phi.
//! `defl` = z_s - z_u (+ in extension); strut and tire forces + in compression.

/// Corner suffixes, in the order of every per-corner array.
pub const CORNERS: [&str; 4] = ["fl", "fr", "rl", "rr"];
pub const FL: usize = 0;
pub const FR: usize = 1;
pub const RL: usize = 2;
pub const RR: usize = 3;

/// Front corners (index < 2) belong to the front axle.
pub fn is_front(i: usize) -> bool {
    i < 2
}

/// Parameters of the linear model, per corner where they differ.
#[derive(Debug, Clone, Copy)]
pub struct Params {
    pub m_b: f64,
    pub i_pitch: f64,
    pub i_roll: f64,
    /// Longitudinal position of each strut (+ forward) [m].
    pub x: [f64; 4],
    /// Lateral position of each strut (+ left) [m].
    pub y: [f64; 4],
    /// Moving unsprung mass of each wheel (m_u of its axle + m_attached) [kg].
    pub m_w: [f64; 4],
    pub k_s: [f64; 4],
    pub c_s: [f64; 4],
    pub k_t: f64,
    pub c_t: f64,
}

impl Params {
    /// Every field NaN: the parameters of a model not yet initialized, so
    /// that an evaluation before `initialize` shows as NaN.
    pub const fn unset() -> Self {
        const N: f64 = f64::NAN;
        Params {
            m_b: N,
            i_pitch: N,
            i_roll: N,
            x: [N; 4],
            y: [N; 4],
            m_w: [N; 4],
            k_s: [N; 4],
            c_s: [N; 4],
            k_t: N,
            c_t: N,
        }
    }

    /// Corner positions from the CG-to-axle distances and the track widths.
    pub fn geometry(a: f64, b: f64, t_f: f64, t_r: f64) -> ([f64; 4], [f64; 4]) {
        ([a, a, -b, -b], [0.5 * t_f, -0.5 * t_f, 0.5 * t_r, -0.5 * t_r])
    }
}

/// Body coordinates and their rates.
#[derive(Debug, Clone, Copy, Default)]
pub struct Body {
    pub z: f64,
    pub theta: f64,
    pub phi: f64,
    pub v: f64,
    pub theta_dot: f64,
    pub phi_dot: f64,
}

/// What the ports give, per corner.
#[derive(Debug, Clone, Copy, Default)]
pub struct Inputs {
    pub y_road: [f64; 4],
    pub y_road_dot: [f64; 4],
    pub f_unsprung: [f64; 4],
    pub f_strut: [f64; 4],
}

/// Everything at one (t, x), computed once for derivatives and outputs.
#[derive(Debug, Clone, Copy, Default)]
pub struct Response {
    /// Body vertical displacement and velocity at each strut.
    pub z_s: [f64; 4],
    pub v_s: [f64; 4],
    pub defl: [f64; 4],
    pub defl_dot: [f64; 4],
    /// Spring + damper force, + in compression (f_strut not included).
    pub f_sd: [f64; 4],
    /// Tire force about the static load, + in compression.
    pub f_tire: [f64; 4],
    /// Tire compression y_road - z_u and its rate.
    pub tire: [f64; 4],
    pub tire_dot: [f64; 4],
    /// Heave [m/s2], pitch and roll [rad/s2] accelerations.
    pub z_ddot: f64,
    pub theta_ddot: f64,
    pub phi_ddot: f64,
    /// Body vertical acceleration at each strut; wheel accelerations.
    pub a_s: [f64; 4],
    pub a_u: [f64; 4],
}

impl Response {
    #[inline(always)]
    pub fn new(p: &Params, b: &Body, z_u: &[f64; 4], v_u: &[f64; 4], u: &Inputs) -> Self {
        let mut r = Response::default();
        let (mut f_z, mut m_pitch, mut m_roll) = (0.0, 0.0, 0.0);
        for i in 0..4 {
            r.z_s[i] = b.z + p.x[i] * b.theta + p.y[i] * b.phi;
            r.v_s[i] = b.v + p.x[i] * b.theta_dot + p.y[i] * b.phi_dot;
            r.defl[i] = r.z_s[i] - z_u[i];
            r.defl_dot[i] = r.v_s[i] - v_u[i];
            r.f_sd[i] = -p.k_s[i] * r.defl[i] - p.c_s[i] * r.defl_dot[i];
            r.tire[i] = u.y_road[i] - z_u[i];
            r.tire_dot[i] = u.y_road_dot[i] - v_u[i];
            r.f_tire[i] = p.k_t * r.tire[i] + p.c_t * r.tire_dot[i];
            // The strut pushes the body up at (x, y) by f_sd + f_strut.
            let f_body = r.f_sd[i] + u.f_strut[i];
            f_z += f_body;
            m_pitch += p.x[i] * f_body;
            m_roll += p.y[i] * f_body;
            r.a_u[i] = (r.f_tire[i] - f_body + u.f_unsprung[i]) / p.m_w[i];
        }
        r.z_ddot = f_z / p.m_b;
        r.theta_ddot = m_pitch / p.i_pitch;
        r.phi_ddot = m_roll / p.i_roll;
        for i in 0..4 {
            r.a_s[i] = r.z_ddot + p.x[i] * r.theta_ddot + p.y[i] * r.phi_ddot;
        }
        r
    }

    /// Power into the vehicle from the road [W]: sum of f_tire · y_road_dot.
    pub fn p_road(&self, u: &Inputs) -> f64 {
        (0..4).map(|i| self.f_tire[i] * u.y_road_dot[i]).sum()
    }

    /// Power of the external forces [W]: f_unsprung · v_u + f_strut · defl_dot.
    pub fn p_ext(&self, u: &Inputs, v_u: &[f64; 4]) -> f64 {
        (0..4).map(|i| u.f_unsprung[i] * v_u[i] + u.f_strut[i] * self.defl_dot[i]).sum()
    }

    /// Power dissipated in the dampers and the tires [W], >= 0.
    pub fn p_dissipated(&self, p: &Params) -> f64 {
        (0..4).map(|i| p.c_s[i] * self.defl_dot[i].powi(2) + p.c_t * self.tire_dot[i].powi(2)).sum()
    }

    /// Strain energy of the springs and tires about equilibrium [J].
    pub fn potential(&self, p: &Params) -> f64 {
        (0..4).map(|i| 0.5 * p.k_s[i] * self.defl[i].powi(2) + 0.5 * p.k_t * self.tire[i].powi(2)).sum()
    }

    /// d/dt of f_sd at each corner, from the accelerations.
    pub fn f_sd_rate(&self, p: &Params, i: usize) -> f64 {
        -p.k_s[i] * self.defl_dot[i] - p.c_s[i] * (self.a_s[i] - self.a_u[i])
    }
}

/// Kinetic energy of body (translation and both rotations) and wheels [J].
pub fn kinetic(p: &Params, b: &Body, v_u: &[f64; 4]) -> f64 {
    let wheels: f64 = (0..4).map(|i| 0.5 * p.m_w[i] * v_u[i] * v_u[i]).sum();
    0.5 * p.m_b * b.v * b.v
        + 0.5 * p.i_pitch * b.theta_dot * b.theta_dot
        + 0.5 * p.i_roll * b.phi_dot * b.phi_dot
        + wheels
}
