//! The nominal surge model of one platoon member in the error coordinates of thesis (6.4):
//! `z = q - q_des(t)`, `q_des(t) = [x_0(t) - index d_x, mu_0(t)]`.
//!
//! The dynamics are integrated in absolute coordinates (where they are time-invariant and the
//! kinks of the reference's acceleration do not enter) with RK4 at `substeps` sub-steps per
//! sampling period, the input held; the SCP linearises this discrete map.

use msgs::tube_platoon::{SpeedProfile, SurgeParams};

/// `[position, velocity]`.
pub(crate) type Pair = [f64; 2];

/// Step used for the central differences of the discrete map (inputs are O(10) N, speeds O(1)).
const DIFF_STEP: f64 = 1e-6;

/// One modelled platoon member: the own vessel or the local copy of the predecessor.
#[derive(Debug, Clone)]
pub(crate) struct Member {
    pub index: u32,
    pub surge: SurgeParams,
    pub input_bound: f64,
    pub tube_position_bound: f64,
}

/// What the whole platoon shares: the reference and the spacing.
#[derive(Debug, Clone)]
pub(crate) struct Reference {
    pub speed: SpeedProfile,
    pub spacing_m: f64,
    pub period_s: f64,
    pub substeps: u32,
}

/// The linearisation of the discrete map at one point: `q+ ~ value + jq (q - q0) + ju (u - u0)`
/// with `jq = [[1, psi_mu], [0, phi_mu]]` and `ju = [psi_u, phi_u]`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Linearisation {
    pub value: Pair,
    pub psi_mu: f64,
    pub phi_mu: f64,
    pub psi_u: f64,
    pub phi_u: f64,
}

impl Reference {
    /// `q_des(t)` of the member with `index`.
    pub fn desired(&self, index: u32, t: f64) -> Pair {
        [
            self.speed.position(t) - f64::from(index) * self.spacing_m,
            self.speed.speed(t),
        ]
    }

    /// Average reference acceleration over the period starting at `t`.
    pub fn mean_acceleration(&self, t: f64) -> f64 {
        (self.speed.speed(t + self.period_s) - self.speed.speed(t)) / self.period_s
    }

    /// The force that keeps the member on its reference over the period starting at `t`
    /// ("zero input" of the error dynamics, where `f(0) = 0` of Assumption 6.1 holds).
    pub fn feedforward(&self, member: &Member, t: f64) -> f64 {
        member
            .surge
            .holding_force(self.speed.speed(t), self.mean_acceleration(t))
    }

    /// The discrete nominal map: `q` one period later under the held force `u`.
    pub fn step(&self, member: &Member, q: Pair, u: f64) -> Pair {
        self.integrate(member, q, u, self.substeps, |_, _| {})
    }

    /// Integrates one period in `substeps` RK4 steps, calling `visit(k, q)` at every sub-step
    /// grid point `k = 0..=substeps`.
    pub fn integrate(
        &self,
        member: &Member,
        q: Pair,
        u: f64,
        substeps: u32,
        mut visit: impl FnMut(usize, Pair),
    ) -> Pair {
        let h = self.period_s / f64::from(substeps.max(1));
        let f = |q: Pair| [q[1], member.surge.acceleration(q[1], u)];
        let mut q = q;
        visit(0, q);
        for k in 0..substeps.max(1) {
            let k1 = f(q);
            let k2 = f([q[0] + h / 2.0 * k1[0], q[1] + h / 2.0 * k1[1]]);
            let k3 = f([q[0] + h / 2.0 * k2[0], q[1] + h / 2.0 * k2[1]]);
            let k4 = f([q[0] + h * k3[0], q[1] + h * k3[1]]);
            for i in 0..2 {
                q[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            visit(k as usize + 1, q);
        }
        q
    }

    /// Central differences of the map in the velocity and the input (the position enters
    /// only additively, with derivative 1).
    pub fn linearise(&self, member: &Member, q: Pair, u: f64) -> Linearisation {
        let value = self.step(member, q, u);
        let plus_mu = self.step(member, [q[0], q[1] + DIFF_STEP], u);
        let minus_mu = self.step(member, [q[0], q[1] - DIFF_STEP], u);
        let plus_u = self.step(member, q, u + DIFF_STEP);
        let minus_u = self.step(member, q, u - DIFF_STEP);
        let d = 2.0 * DIFF_STEP;
        Linearisation {
            value,
            psi_mu: (plus_mu[0] - minus_mu[0]) / d,
            phi_mu: (plus_mu[1] - minus_mu[1]) / d,
            psi_u: (plus_u[0] - minus_u[0]) / d,
            phi_u: (plus_u[1] - minus_u[1]) / d,
        }
    }

    /// Rolls `inputs` out from the error state `z0` at time `t0`; `errors[j] = z(j)`,
    /// `errors.len() = inputs.len() + 1`.
    pub fn roll_out(
        &self,
        member: &Member,
        t0: f64,
        z0: Pair,
        inputs: &[f64],
        errors: &mut [Pair],
    ) {
        let mut q = add(z0, self.desired(member.index, t0));
        errors[0] = z0;
        for (j, &u) in inputs.iter().enumerate() {
            q = self.step(member, q, u);
            let t = t0 + (j + 1) as f64 * self.period_s;
            errors[j + 1] = sub(q, self.desired(member.index, t));
        }
    }

    /// The terminal law `kappa(z, t) = u_ff(t) - K_t z`, saturated to the member's bound.
    pub fn terminal_law(&self, member: &Member, gain: Pair, z: Pair, t: f64) -> f64 {
        let u = self.feedforward(member, t) - gain[0] * z[0] - gain[1] * z[1];
        u.clamp(-member.input_bound, member.input_bound)
    }
}

pub(crate) fn add(a: Pair, b: Pair) -> Pair {
    [a[0] + b[0], a[1] + b[1]]
}

pub(crate) fn sub(a: Pair, b: Pair) -> Pair {
    [a[0] - b[0], a[1] - b[1]]
}

pub(crate) fn norm(a: Pair) -> f64 {
    a[0].hypot(a[1])
}
