//! The baseline the seed argues against: a linear spring-dashpot normal contact force.
//!
//! For a pair with overlap `ξ > 0`, normal `n` (from `j` to `i`) and normal relative velocity
//! `v_n = (v_i − v_j)·n`, grain `i` feels `f n` and grain `j` feels `−f n`, with
//! `f = max(0, k ξ − γ v_n)`: the spring pushes apart, the dashpot damps the approach and the
//! separation, and the clamp keeps the contact from pulling grains together. Per-grain sums are
//! gathered in incidence order, so forces are bit-identical whatever the thread count.

use rayon::prelude::*;

use crate::geometry::{ContactList, normal_and_distance};
use crate::math::Vector;

const MIN_PARALLEL_LEN: usize = 4096;

/// Stiffness `k` and damping coefficient `γ` of the linear spring-dashpot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringDashpot {
    /// Spring constant `k` (force per length of overlap).
    pub stiffness: f64,
    /// Dashpot coefficient `γ` (force per normal relative speed).
    pub damping: f64,
}

impl SpringDashpot {
    /// Magnitude of the repulsive normal force for overlap `xi` and normal approach `v_n`.
    #[must_use]
    pub fn magnitude(&self, xi: f64, normal_velocity: f64) -> f64 {
        if xi > 0.0 {
            (self.stiffness * xi - self.damping * normal_velocity).max(0.0)
        } else {
            0.0
        }
    }

    /// Writes into `forces` the total contact force on every grain (`pair_forces` is scratch).
    ///
    /// # Panics
    /// Panics if the slices disagree in length or with `contacts`.
    pub fn forces<V: Vector>(
        &self,
        positions: &[V],
        velocities: &[V],
        radii: &[f64],
        contacts: &ContactList,
        pair_forces: &mut Vec<V>,
        forces: &mut [V],
    ) {
        let (pairs, incidence) = (&contacts.pairs[..], contacts.incidence());
        assert_eq!(positions.len(), velocities.len());
        assert_eq!(positions.len(), forces.len());
        pair_forces.clear();
        pair_forces.resize(pairs.len(), V::ZERO);
        pair_forces
            .par_iter_mut()
            .zip(pairs.par_iter())
            .with_min_len(MIN_PARALLEL_LEN)
            .for_each(|(f, &[i, j])| {
                let (i, j) = (i as usize, j as usize);
                let (n, dist) = normal_and_distance(positions[i], positions[j]);
                let xi = radii[i] + radii[j] - dist;
                let vn = (velocities[i] - velocities[j]).dot(n);
                *f = n * self.magnitude(xi, vn);
            });
        let pair_forces = &*pair_forces;
        forces
            .par_iter_mut()
            .enumerate()
            .with_min_len(MIN_PARALLEL_LEN)
            .for_each(|(k, f)| {
                let mut sum = V::ZERO;
                for (p, first) in incidence.of(k) {
                    if first {
                        sum += pair_forces[p as usize];
                    } else {
                        sum -= pair_forces[p as usize];
                    }
                }
                *f = sum;
            });
    }

    /// The explicit stability limit of a pair of reduced mass `mu`: the undamped oscillator
    /// `μ ẍ = −k x` integrated by symplectic Euler is stable only for `dt < 2/ω`, `ω = √(k/μ)`;
    /// the dashpot's rate `γ/μ` adds the limit `dt < 2μ/γ`. Returns the smaller.
    #[must_use]
    pub fn critical_time_step(&self, mu: f64) -> f64 {
        let spring = 2.0 * (mu / self.stiffness).sqrt();
        let dashpot = if self.damping > 0.0 {
            2.0 * mu / self.damping
        } else {
            f64::INFINITY
        };
        spring.min(dashpot)
    }
}

/// The most sub-steps one step may be split into before the run is declared unstable.
pub const MAX_SUBSTEPS: u64 = 100_000;

impl SpringDashpot {
    /// The smallest explicit stability limit over the pairs now in contact whose grains both have
    /// mass (a massless grain is not integrated), with that pair.
    #[must_use]
    pub fn critical_step<V: Vector>(
        &self,
        positions: &[V],
        radii: &[f64],
        masses: &[f64],
        contacts: &ContactList,
    ) -> Option<(f64, [u32; 2])> {
        contacts
            .pairs
            .iter()
            .filter_map(|&[i, j]| {
                let (a, b) = (i as usize, j as usize);
                let (mi, mj) = (masses[a], masses[b]);
                let touching = (positions[a] - positions[b]).length() < radii[a] + radii[b];
                (touching && mi > 0.0 && mj > 0.0)
                    .then(|| (self.critical_time_step(mi * mj / (mi + mj)), [i, j]))
            })
            .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)))
    }

    /// Symplectic Euler of the contact dynamics over `dt` in `substeps` equal sub-steps, the
    /// forces recomputed at each; `forces` ends with the last sub-step's forces.
    #[expect(
        clippy::too_many_arguments,
        reason = "explicit containers, as in rapier's pipeline"
    )]
    pub fn integrate<V: Vector>(
        &self,
        positions: &mut [V],
        velocities: &mut [V],
        radii: &[f64],
        masses: &[f64],
        contacts: &ContactList,
        drag: f64,
        dt: f64,
        substeps: u64,
        pair_forces: &mut Vec<V>,
        forces: &mut [V],
    ) {
        let h = dt / substeps.max(1) as f64;
        for _ in 0..substeps.max(1) {
            self.forces(positions, velocities, radii, contacts, pair_forces, forces);
            crate::integrate::symplectic_euler(positions, velocities, forces, masses, drag, h);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::DVec2;

    #[test]
    fn spring_pushes_apart_and_never_pulls() {
        let law = SpringDashpot {
            stiffness: 10.0,
            damping: 1.0,
        };
        assert_eq!(law.magnitude(0.1, 0.0), 1.0);
        assert_eq!(law.magnitude(0.0, -5.0), 0.0);
        assert_eq!(
            law.magnitude(0.1, 5.0),
            0.0,
            "separating fast: clamp, no pull"
        );
        assert_eq!(law.magnitude(0.1, -1.0), 2.0, "approaching: damped harder");
    }

    #[test]
    fn pair_forces_are_equal_and_opposite() {
        let law = SpringDashpot {
            stiffness: 100.0,
            damping: 0.0,
        };
        let x = [DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(10.0, 0.0)];
        let v = [DVec2::ZERO; 3];
        let r = [1.0, 1.0, 1.0];
        let contacts = ContactList::all_pairs(3);
        let mut f = [DVec2::ZERO; 3];
        law.forces(&x, &v, &r, &contacts, &mut Vec::new(), &mut f);
        assert_eq!(f[0], DVec2::new(-50.0, 0.0));
        assert_eq!(f[1], DVec2::new(50.0, 0.0));
        assert_eq!(f[2], DVec2::ZERO);
    }

    #[test]
    fn sub_stepping_a_stiff_contact_keeps_its_energy() {
        // k = 1e6 on unit masses overlapping by 0.01: the limit is 2 sqrt(mu/k) = 1.41e-3. One
        // step of 0.01 is far beyond it and creates energy; 200 sub-steps resolve the bounce.
        let law = SpringDashpot {
            stiffness: 1e6,
            damping: 0.0,
        };
        let contacts = ContactList::all_pairs(2);
        let energy = |x: &[DVec2; 2], v: &[DVec2; 2]| {
            let xi = (2.0 - (x[1] - x[0]).length()).max(0.0);
            0.5 * (v[0].length_squared() + v[1].length_squared()) + 0.5 * 1e6 * xi * xi
        };
        let start = ([DVec2::ZERO, DVec2::new(1.99, 0.0)], [DVec2::ZERO; 2]);
        let e0 = energy(&start.0, &start.1);
        let run = |substeps| {
            let (mut x, mut v) = start;
            let mut f = [DVec2::ZERO; 2];
            for _ in 0..10 {
                law.integrate(
                    &mut x,
                    &mut v,
                    &[1.0; 2],
                    &[1.0; 2],
                    &contacts,
                    0.0,
                    0.01,
                    substeps,
                    &mut Vec::new(),
                    &mut f,
                );
            }
            energy(&x, &v)
        };
        let (crit, _) = law
            .critical_step(&start.0, &[1.0; 2], &[1.0; 2], &contacts)
            .unwrap();
        assert!((crit - 2.0 * (0.5f64 / 1e6).sqrt()).abs() < 1e-15);
        assert!(
            run(1) > 10.0 * e0,
            "one step beyond the limit creates energy"
        );
        assert!(
            (run(200) / e0 - 1.0).abs() < 0.05,
            "sub-stepped: energy kept"
        );
    }

    #[test]
    fn critical_step_is_two_over_omega() {
        let law = SpringDashpot {
            stiffness: 4.0,
            damping: 0.0,
        };
        assert!((law.critical_time_step(1.0) - 1.0).abs() < 1e-15);
        assert!((law.critical_time_step(9.0) - 3.0).abs() < 1e-15);
    }

    #[test]
    fn a_dashpot_limits_the_step_to_two_mu_over_gamma() {
        // k = 4: the spring's limit is 2 sqrt(mu / 4) = sqrt(mu); the dashpot's 2 mu / gamma.
        let law = |damping| SpringDashpot {
            stiffness: 4.0,
            damping,
        };
        for (damping, mu, limit, which) in [
            (8.0, 1.0, 0.25, "dashpot"),
            (1.0, 1.0, 1.0, "spring"),
            (3.0, 9.0, 3.0, "spring"),
            (12.0, 9.0, 1.5, "dashpot"),
        ] {
            let dt = law(damping).critical_time_step(mu);
            assert!((dt - limit).abs() < 1e-15, "{which}: {dt}");
        }
    }

    #[test]
    fn the_critical_pair_overlaps_and_has_mass_on_both_sides() {
        let law = SpringDashpot {
            stiffness: 1.0,
            damping: 0.0,
        };
        let r = [1.0; 6];
        // A row far from the origin: 0–1, 1–2 and 2–3 overlap, 4–5 just touch (no overlap, no
        // spring), 4 and 5 overlap nothing else. Grains 0 and 3 are massless; 1 and 2 (masses 1
        // and 3, reduced mass 3/4) are the only overlapping pair with mass on both sides; 4–5 and
        // 1–4 have smaller reduced masses (1/8 and 1/5).
        let x = [8.5, 10.0, 11.5, 12.5, 30.0, 32.0].map(|x| DVec2::new(x, 0.0));
        let m = [0.0, 1.0, 3.0, 0.0, 0.25, 0.25];
        let contacts = ContactList::all_pairs(6);
        let (dt, pair) = law.critical_step(&x, &r, &m, &contacts).unwrap();
        assert_eq!(pair, [1, 2]);
        assert!((dt - 2.0 * 0.75f64.sqrt()).abs() < 1e-15, "{dt}");
        // Nothing overlapping with mass on both sides: no limit.
        let m = [0.0, 1.0, 0.0, 0.0, 0.25, 0.25];
        assert_eq!(law.critical_step(&x, &r, &m, &contacts), None);
    }

    #[test]
    fn the_dashpot_damps_the_normal_approach() {
        let law = SpringDashpot {
            stiffness: 100.0,
            damping: 10.0,
        };
        // Overlap 0.5, closing at relative speed 1 (each grain moving at 0.5 towards the other).
        let x = [DVec2::ZERO, DVec2::new(1.5, 0.0)];
        let v = [DVec2::new(0.5, 0.0), DVec2::new(-0.5, 0.0)];
        let contacts = ContactList::all_pairs(2);
        let mut f = [DVec2::ZERO; 2];
        law.forces(&x, &v, &[1.0; 2], &contacts, &mut Vec::new(), &mut f);
        assert_eq!(f[0], DVec2::new(-60.0, 0.0));
        assert_eq!(f[1], DVec2::new(60.0, 0.0));
    }
}
