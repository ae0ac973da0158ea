//! The implicit overlap relaxation of seed Eqs. (9)–(12), generalised from one pair to many.
//!
//! Each sweep visits every contact pair with overlap `ξ > 0` and moves its two grains apart
//! along the normal by `α ξ`, grain `i` by the share `m_j / (m_i + m_j)` and grain `j` by
//! `m_i / (m_i + m_j)`, so `m_i Δx_i + m_j Δx_j = 0`: momentum of the induced motion is conserved
//! pair by pair (seed Eq. 12). Sweeps repeat until the largest overlap is at most the tolerance.
//!
//! Parallelism without races or order-dependence: the per-pair terms are computed in parallel
//! into a slot per pair, then each grain gathers its own terms in the fixed order of its
//! [`Incidence`] list. Every floating-point sum is therefore performed in the same order on one
//! thread or many, and the result is bit-identical whatever the thread count.

use rayon::prelude::*;

use crate::geometry::{ContactList, Incidence, Pair, normal_and_distance};
use crate::math::Vector;

/// Work smaller than this many items runs on the calling thread (rayon splitting costs more).
const MIN_PARALLEL_LEN: usize = 4096;

/// Settings of one relaxation (one time step's implicit step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelaxParams {
    /// Stop once the largest overlap is at most this length.
    pub tolerance: f64,
    /// Give up (and report non-convergence) after this many sweeps.
    pub max_iterations: u32,
    /// The relaxation factor `α` of the seed's program: the fraction of each overlap removed per
    /// sweep (1 removes a lone pair's overlap in one sweep).
    pub factor: f64,
}

/// What a relaxation did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelaxReport {
    /// Sweeps applied.
    pub iterations: u32,
    /// Largest overlap left, over the given pairs.
    pub max_overlap: f64,
    /// The pair with that overlap (first in pair order on ties), if any overlaps.
    pub worst_pair: Option<Pair>,
    /// Whether `max_overlap <= tolerance` was reached within `max_iterations`.
    pub converged: bool,
}

/// The mass-weighted shares `(m_j / M, m_i / M)` by which grains `i` and `j` of a pair move.
///
/// Two massless grains share equally; a massless grain facing a massive one takes it all.
#[must_use]
pub fn shares(mi: f64, mj: f64) -> (f64, f64) {
    let total = mi + mj;
    if total > 0.0 {
        (mj / total, mi / total)
    } else {
        (0.5, 0.5)
    }
}

#[derive(Clone, Copy, Debug)]
struct PairMove<V> {
    /// `α ξ n`: the full separation this sweep applies to the pair.
    separation: V,
    share_i: f64,
    share_j: f64,
}

/// Reusable buffers of the relaxation (no allocation per sweep).
#[derive(Clone, Debug, Default)]
pub struct Relaxer<V> {
    moves: Vec<PairMove<V>>,
}

impl<V: Vector> Relaxer<V> {
    /// An empty relaxer; buffers grow on first use.
    #[must_use]
    pub fn new() -> Self {
        Self { moves: Vec::new() }
    }

    /// Relaxes `positions` in place until every pair's overlap is at most `params.tolerance`,
    /// and writes each grain's total move into `displacements`.
    ///
    /// The displacements are summed from the moves themselves, not taken as `x_end − x_start`,
    /// so the induced momentum `Σ m Δx` cancels to the round-off of the moves (~1e-16 of them)
    /// rather than of the positions. `masses` are the weights of the shares (the scene's mass
    /// weighting chooses them); `contacts` must have been built for `positions.len()` grains.
    ///
    /// # Panics
    /// Panics if the slices disagree in length with each other or with `contacts`.
    pub fn relax(
        &mut self,
        positions: &mut [V],
        displacements: &mut [V],
        radii: &[f64],
        masses: &[f64],
        contacts: &ContactList,
        params: &RelaxParams,
    ) -> RelaxReport {
        let (pairs, incidence) = (&contacts.pairs[..], &contacts.incidence);
        assert_eq!(positions.len(), radii.len());
        assert_eq!(positions.len(), masses.len());
        assert_eq!(positions.len(), displacements.len());
        assert_eq!(incidence.grains(), positions.len());
        displacements.fill(V::ZERO);
        self.moves.clear();
        self.moves.resize(
            pairs.len(),
            PairMove {
                separation: V::ZERO,
                share_i: 0.0,
                share_j: 0.0,
            },
        );
        let mut iterations = 0;
        loop {
            let (worst, worst_index) = self.measure(positions, radii, masses, pairs, params.factor);
            let worst_pair = worst_index.map(|p| pairs[p]);
            if worst <= params.tolerance || iterations >= params.max_iterations {
                return RelaxReport {
                    iterations,
                    max_overlap: worst,
                    worst_pair,
                    converged: worst <= params.tolerance,
                };
            }
            self.apply(positions, displacements, incidence);
            iterations += 1;
        }
    }

    /// Computes every pair's move from the current positions; returns the largest overlap.
    fn measure(
        &mut self,
        positions: &[V],
        radii: &[f64],
        masses: &[f64],
        pairs: &[Pair],
        factor: f64,
    ) -> (f64, Option<usize>) {
        let (worst, index) = self
            .moves
            .par_iter_mut()
            .zip(pairs.par_iter())
            .enumerate()
            .with_min_len(MIN_PARALLEL_LEN)
            .map(|(p, (mv, &[i, j]))| {
                let (i, j) = (i as usize, j as usize);
                let (n, dist) = normal_and_distance(positions[i], positions[j]);
                let xi = (radii[i] + radii[j] - dist).max(0.0);
                let (share_i, share_j) = shares(masses[i], masses[j]);
                *mv = PairMove {
                    separation: n * (factor * xi),
                    share_i,
                    share_j,
                };
                (xi, p)
            })
            .reduce(|| (0.0, usize::MAX), pick_worst);
        (worst, (worst > 0.0).then_some(index))
    }

    /// Moves every grain by the sum of its pairs' shares, gathered in incidence order.
    fn apply(&self, positions: &mut [V], displacements: &mut [V], incidence: &Incidence) {
        let moves = &self.moves;
        positions
            .par_iter_mut()
            .zip(displacements.par_iter_mut())
            .enumerate()
            .with_min_len(MIN_PARALLEL_LEN)
            .for_each(|(k, (x, d))| {
                let mut dx = V::ZERO;
                for &(p, first) in incidence.of(k) {
                    let mv = moves[p as usize];
                    if first {
                        dx += mv.separation * mv.share_i;
                    } else {
                        dx -= mv.separation * mv.share_j;
                    }
                }
                *x += dx;
                *d += dx;
            });
    }
}

/// Associative, commutative choice of the larger overlap, lower index on ties: any reduction
/// tree gives the same answer.
fn pick_worst(a: (f64, usize), b: (f64, usize)) -> (f64, usize) {
    if a.0 > b.0 || (a.0 == b.0 && a.1 < b.1) {
        a
    } else {
        b
    }
}

/// Total momentum `Σ m_k v_k` of per-grain velocities.
#[must_use]
pub fn momentum<V: Vector>(masses: &[f64], velocities: &[V]) -> V {
    masses
        .iter()
        .zip(velocities)
        .fold(V::ZERO, |acc, (&m, &v)| acc + v * m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::overlap;
    use crate::math::{DVec2, DVec3, ball_mass};

    fn params(factor: f64) -> RelaxParams {
        RelaxParams {
            tolerance: 1e-12,
            max_iterations: 10_000,
            factor,
        }
    }

    fn relax_all<V: Vector>(x: &mut [V], r: &[f64], m: &[f64], p: &RelaxParams) -> RelaxReport {
        let contacts = ContactList::all_pairs(x.len());
        let mut d = vec![V::ZERO; x.len()];
        let x0 = x.to_vec();
        let report = Relaxer::new().relax(x, &mut d, r, m, &contacts, p);
        for k in 0..x.len() {
            assert!(
                (x[k] - x0[k] - d[k]).length() <= 1e-12,
                "displacement = move"
            );
        }
        report
    }

    #[test]
    fn one_pair_is_separated_in_one_sweep_with_momentum_exact() {
        let r = [0.1, 0.04];
        let m = [ball_mass::<DVec2>(0.1, 1.0), ball_mass::<DVec2>(0.04, 1.0)];
        let x0 = [DVec2::new(1.0, 0.0), DVec2::new(1.1, 0.0)];
        let mut x = x0;
        let report = relax_all(&mut x, &r, &m, &params(1.0));
        assert!(report.converged);
        assert_eq!(report.iterations, 1);
        assert!(overlap(x[0], x[1], r[0], r[1]) <= 1e-15);
        let contacts = ContactList::all_pairs(2);
        let mut y = x0;
        let mut d = [DVec2::ZERO; 2];
        Relaxer::new().relax(&mut y, &mut d, &r, &m, &contacts, &params(1.0));
        let p = momentum(&m, &d);
        assert!(p.length() <= 1e-19, "momentum {p:?}");
        // Seed Eqs. (9)-(10): the small grain takes the large share.
        let moved_small = (x[1] - x0[1]).length();
        let moved_large = (x[0] - x0[0]).length();
        assert!((moved_small / moved_large - m[0] / m[1]).abs() < 1e-9);
        assert!((moved_small + moved_large - 0.04).abs() < 1e-15);
    }

    #[test]
    fn factor_below_one_converges_geometrically_to_the_same_state() {
        let r = [0.5, 0.5];
        let m = [1.0, 3.0];
        let mut a = [DVec3::ZERO, DVec3::new(0.0, 0.0, 0.5)];
        let mut b = a;
        relax_all(&mut a, &r, &m, &params(1.0));
        let rep = relax_all(&mut b, &r, &m, &params(0.5));
        // (1 - 0.5)^k * 0.5 <= 1e-12 needs k = 39 sweeps.
        assert_eq!(rep.iterations, 39);
        assert!((a[0] - b[0]).length() < 1e-11 && (a[1] - b[1]).length() < 1e-11);
    }

    #[test]
    fn massless_grain_takes_the_whole_move() {
        let r = [1.0, 0.5];
        let m = [2.0, 0.0];
        let mut x = [DVec2::ZERO, DVec2::new(1.0, 0.0)];
        relax_all(&mut x, &r, &m, &params(1.0));
        assert_eq!(x[0], DVec2::ZERO);
        assert!((x[1].x - 1.5).abs() < 1e-15);
    }

    #[test]
    fn coincident_centres_separate_along_x_without_nan() {
        let r = [1.0, 1.0];
        let m = [1.0, 1.0];
        let mut x = [DVec2::ONE, DVec2::ONE];
        let rep = relax_all(&mut x, &r, &m, &params(1.0));
        assert!(rep.converged);
        assert_eq!(x[0], DVec2::new(2.0, 1.0));
        assert_eq!(x[1], DVec2::new(0.0, 1.0));
    }

    #[test]
    fn reports_non_convergence_with_the_worst_pair() {
        let r = [1.0, 1.0, 1.0];
        let m = [1.0, 1.0, 1.0];
        let mut x = [DVec2::ZERO, DVec2::new(0.5, 0.0), DVec2::new(1.0, 0.0)];
        let p = RelaxParams {
            tolerance: 1e-12,
            max_iterations: 2,
            factor: 0.1,
        };
        let rep = relax_all(&mut x, &r, &m, &p);
        assert!(!rep.converged);
        assert_eq!(rep.iterations, 2);
        assert!(rep.max_overlap > 1e-12);
        assert!(rep.worst_pair.is_some());
    }

    #[test]
    fn momentum_sums_mass_times_velocity() {
        let p = momentum(&[1.0, 2.0], &[DVec2::X, -DVec2::X]);
        assert_eq!(p, -DVec2::X);
    }
}

#[cfg(test)]
mod parity {
    //! The parallel path (above `MIN_PARALLEL_LEN` pairs) gives bit-identical results on one
    //! thread and on two.
    use super::*;
    use crate::geometry::{ContactList, overlapping_pairs_brute_force};
    use crate::math::DVec2;

    /// A deterministic jammed cluster: `n` discs on a jittered lattice closer than contact.
    fn cluster(n: usize) -> (Vec<DVec2>, Vec<f64>, Vec<f64>) {
        let side = (n as f64).sqrt().ceil() as usize;
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut x = Vec::with_capacity(n);
        let mut r = Vec::with_capacity(n);
        for k in 0..n {
            let (i, j) = ((k % side) as f64, (k / side) as f64);
            x.push(DVec2::new(1.6 * i + 0.3 * next(), 1.6 * j + 0.3 * next()));
            r.push(0.9 + 0.4 * next());
        }
        let m = r
            .iter()
            .map(|&r| crate::ball_mass::<DVec2>(r, 1.0))
            .collect();
        (x, r, m)
    }

    fn relax_on(
        threads: usize,
        x0: &[DVec2],
        r: &[f64],
        m: &[f64],
    ) -> (Vec<DVec2>, Vec<DVec2>, RelaxReport) {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let contacts = ContactList::new(x0.len(), overlapping_pairs_brute_force(x0, r));
            assert!(
                contacts.pairs.len() > 2 * MIN_PARALLEL_LEN,
                "exercise the parallel path"
            );
            let mut x = x0.to_vec();
            let mut d = vec![DVec2::ZERO; x.len()];
            let params = RelaxParams {
                tolerance: 1e-9,
                max_iterations: 200,
                factor: 0.5,
            };
            let report = Relaxer::new().relax(&mut x, &mut d, r, m, &contacts, &params);
            (x, d, report)
        })
    }

    #[test]
    fn one_and_two_threads_agree_bit_for_bit() {
        let (x0, r, m) = cluster(5000);
        let (x1, d1, rep1) = relax_on(1, &x0, &r, &m);
        let (x2, d2, rep2) = relax_on(2, &x0, &r, &m);
        assert_eq!(rep1, rep2);
        assert!(rep1.iterations > 10, "a real multi-sweep relaxation");
        let bits = |v: &[DVec2]| {
            v.iter()
                .flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&x1), bits(&x2));
        assert_eq!(bits(&d1), bits(&d2));
        // Momentum of the induced motion cancels to round-off of the moves.
        let p = momentum(&m, &d1);
        let scale: f64 = m.iter().zip(&d1).map(|(m, d)| m * d.length()).sum();
        assert!(
            p.length() <= 1e-12 * scale,
            "momentum {p:?} against scale {scale}"
        );
    }
}
