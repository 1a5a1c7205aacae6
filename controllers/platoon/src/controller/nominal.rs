//! The nominal surge model of one platoon member in the error coordinates of thesis (6.4):
//! `z = q - q_des(t)`, `q_des(t) = [x_0(t) - index d_x, mu_0(t)]`.
//!
//! The dynamics are integrated in absolute coordinates (where they are time-invariant and the
//! kinks of the reference's acceleration do not enter) with RK4 at `substeps` sub-steps per
//! sampling period, the input held; the SCP linearises this discrete map.

use crate::profile::SpeedProfile;
use crate::surge::SurgeParams;
use models::integrate::{rk4, rk4_visiting, Stage};

/// `[position, velocity]`.
pub(crate) type Pair = [f64; 2];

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
        let f = |_: Stage, q: &Pair| [q[1], member.surge.acceleration(q[1], u)];
        rk4_visiting(f, &q, (0.0, self.period_s), substeps, |k, q| visit(k, *q))
    }

    /// The map's value and derivatives in the velocity and the input (the position enters only
    /// additively, with derivative 1). The same RK4 steps integrate the state and its
    /// variational equations together, which gives the exact derivatives of the discrete map
    /// in one pass (central differences took four more integrations, the SCP's largest cost
    /// besides Clarabel, and were accurate to about 1e-10).
    pub fn linearise(&self, member: &Member, q: Pair, u: f64) -> Linearisation {
        let surge = &member.surge;
        // [position, speed, d/d mu0 of both, d/du of both]
        let f = |_: Stage, x: &[f64; 6]| {
            let slope =
                (surge.linear_drag + 2.0 * surge.quadratic_drag * x[1].abs()) / surge.mass_x;
            [
                x[1],
                surge.acceleration(x[1], u),
                x[3],
                slope * x[3],
                x[5],
                slope * x[5] + 1.0 / surge.mass_x,
            ]
        };
        let start = [q[0], q[1], 0.0, 1.0, 0.0, 0.0];
        let x = rk4(f, &start, (0.0, self.period_s), self.substeps);
        Linearisation {
            value: [x[0], x[1]],
            psi_mu: x[2],
            phi_mu: x[3],
            psi_u: x[4],
            phi_u: x[5],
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
