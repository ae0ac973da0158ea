//! `Fire`: the overlaps relaxed by damped inertial motion in pseudo-time (FIRE, the Fast
//! Inertial Relaxation Engine of Bitzek et al., *Phys. Rev. Lett.* 97, 170201, 2006), the
//! method jamming studies use to take a packing of soft discs to a state without overlap.
//!
//! Each grain `k` is pushed by the seed's pair projection: its acceleration is the full Jacobi
//! move `a_k = Σ_p s_kp ξ_p n_p` (share `s_kp = m_other / (m_i + m_j)`, overlap `ξ_p`, normal
//! `n_p`), which is the force of a contact of stiffness `m_i m_j / (m_i + m_j)` on the pair's
//! overlap divided by the grain's mass. Grains carry a velocity `v` between iterations, and
//! each iteration (with `|·|` the mass-weighted norm `√Σ m |·|²`):
//!
//! 1. if the power `P = Σ m a · v` is positive, mixes `v ← (1 − α) v + α |v| a / |a|`, and
//!    after [`N_MIN`] such iterations in a row grows the step `Δt ← min(F_INC Δt, Δt_max)` and
//!    lowers `α ← F_ALPHA α`;
//! 2. otherwise (the grains run uphill) halves `Δt` (not below [`DT_MIN`] `Δt_max`), takes back
//!    half a step of `v`, stops every grain (`v = 0`) and resets `α` to [`ALPHA_START`];
//! 3. moves `v ← v + Δt a`, `x ← x + Δt v` (semi-implicit Euler).
//!
//! `Δt_max` is the relaxation factor (`RelaxParams::factor`); the first step is [`DT_START`]
//! of it. `Σ m a = 0` pair by pair, and the mixing adds a multiple of `a`, so `Σ m v` stays zero
//! and the induced momentum is conserved to round-off, as for every other method.
//!
//! Inertia carries grains past the point where their overlap vanishes, and a push never pulls
//! them back: the state reached is *a* state without overlap near the least-displacement one,
//! not that state (`Pgs` and the dual solvers reach it). What FIRE is for is heavy overlaps,
//! such as a dense random packing: there it needs a few hundred iterations where the
//! projections need tens of thousands (`docs/performance.md`).
//!
//! Grains can travel far in one call, so a call stops once a grain has moved more than
//! `RelaxParams::travel` from where the call started (the candidate list's allowance) and
//! reports [`RelaxReport::outran`](crate::relaxation::RelaxReport::outran); the velocities and
//! the step are kept, and the next call continues the same motion on the rebuilt list.
//!
//! Determinism: pair terms go to a slot per pair, each grain gathers its own in its incidence
//! order, and the three sums are taken over fixed chunks of grains added in chunk order, so every
//! floating-point operation happens in the same order on any number of threads.

use rayon::prelude::*;

use crate::geometry::ContactList;
use crate::math::Vector;
use crate::relaxation::{PairMoves, RelaxParams, RelaxReport};

/// The first step, as a fraction of `Δt_max`.
pub const DT_START: f64 = 0.3;
/// The smallest step, as a fraction of `Δt_max`.
pub const DT_MIN: f64 = 0.02;
/// Downhill iterations in a row before the step may grow.
pub const N_MIN: u32 = 5;
/// Growth of the step.
pub const F_INC: f64 = 1.1;
/// Shrinking of the step on an uphill iteration.
pub const F_DEC: f64 = 0.5;
/// The mixing `α` after a stop.
pub const ALPHA_START: f64 = 0.1;
/// Decay of `α` while downhill.
pub const F_ALPHA: f64 = 0.99;

/// Grains per chunk of the sums (fixed, so the sums do not depend on the thread count).
const CHUNK: usize = 4096;
/// Work smaller than this many items runs on the calling thread.
const MIN_PARALLEL_LEN: usize = 4096;

/// The motion a call leaves for the next one when it stopped at its travel allowance, and the
/// buffers of its passes.
#[derive(Clone, Debug, Default)]
pub(crate) struct Fire<V> {
    velocities: Vec<V>,
    dt: f64,
    alpha: f64,
    downhill: u32,
    /// Whether the last call stopped at its allowance (so the next one continues).
    live: bool,
    /// `ξ_p n_p` of each pair, with its shares.
    pushes: PairMoves<V>,
    /// `a_k` of each grain.
    accelerations: Vec<V>,
    /// Positions at the call's start (for the travel allowance).
    start: Vec<V>,
}

impl<V: Vector> Fire<V> {
    pub(crate) fn new() -> Self {
        Self {
            velocities: Vec::new(),
            dt: 0.0,
            alpha: ALPHA_START,
            downhill: 0,
            live: false,
            pushes: PairMoves::new(),
            accelerations: Vec::new(),
            start: Vec::new(),
        }
    }

    /// Forgets the motion: the next call starts at rest.
    pub(crate) fn stop(&mut self) {
        self.live = false;
        self.velocities = Vec::new();
    }
}

/// Relaxes with FIRE (see the module docs); `state` carries the velocities between calls.
pub(crate) fn relax<V: Vector>(
    state: &mut Fire<V>,
    positions: &mut [V],
    displacements: &mut [V],
    radii: &[f64],
    masses: &[f64],
    contacts: &ContactList,
    params: &RelaxParams,
) -> RelaxReport {
    let n = positions.len();
    let pairs = &contacts.pairs[..];
    let Fire {
        velocities,
        dt: step,
        alpha,
        downhill,
        live,
        pushes,
        accelerations,
        start,
    } = state;
    let dt_max = params.factor;
    if !(*live && velocities.len() == n) {
        velocities.clear();
        velocities.resize(n, V::ZERO);
        *step = DT_START * dt_max;
        *alpha = ALPHA_START;
        *downhill = 0;
    }
    *live = false;
    accelerations.resize(n, V::ZERO);
    start.clear();
    start.extend_from_slice(positions);
    pushes.set_shares(masses, pairs, contacts.incidence());
    let mut iterations = 0;
    loop {
        // Pair terms (the full projections), and the largest overlap.
        let (worst, index) = pushes.update(positions, radii, pairs, 1.0);
        let converged = worst <= params.tolerance;
        if converged || params.budget().spent(iterations) {
            return RelaxReport {
                iterations,
                max_overlap: worst,
                worst_pair: index.map(|p| pairs[p]),
                max_held_gap: 0.0,
                pair_visits: u64::from(iterations) * pairs.len() as u64,
                converged,
                outran: false,
            };
        }
        // Accelerations, and the power and norms summed chunk by chunk.
        let (pushed, moving) = (&*pushes, &*velocities);
        let incidence = contacts.incidence();
        let gather = |(c, acc): (usize, &mut [V])| {
            let mut sums = [0.0; 3];
            for (o, a) in acc.iter_mut().enumerate() {
                let k = c * CHUNK + o;
                let sum = pushed.gathered(incidence, k);
                *a = sum;
                let (m, v) = (masses[k], moving[k]);
                sums[0] += m * sum.dot(v);
                sums[1] += m * v.dot(v);
                sums[2] += m * sum.dot(sum);
            }
            sums
        };
        let partial: Vec<[f64; 3]> = if n < MIN_PARALLEL_LEN {
            accelerations
                .chunks_mut(CHUNK)
                .enumerate()
                .map(gather)
                .collect()
        } else {
            accelerations
                .par_chunks_mut(CHUNK)
                .enumerate()
                .map(gather)
                .collect()
        };
        let [power, v2, a2] = partial
            .iter()
            .fold([0.0; 3], |s, p| [s[0] + p[0], s[1] + p[1], s[2] + p[2]]);
        // The FIRE rules.
        let (mix, keep, back) = if power > 0.0 {
            let mix = if a2 > 0.0 {
                *alpha * (v2 / a2).sqrt()
            } else {
                0.0
            };
            let keep = 1.0 - *alpha;
            *downhill += 1;
            if *downhill > N_MIN {
                *step = (*step * F_INC).min(dt_max);
                *alpha *= F_ALPHA;
            }
            (mix, keep, 0.0)
        } else {
            *downhill = 0;
            *step = (*step * F_DEC).max(DT_MIN * dt_max);
            *alpha = ALPHA_START;
            (0.0, 0.0, 0.5 * *step)
        };
        let dt = *step;
        let (pulled, origin) = (&*accelerations, &*start);
        let far = positions
            .par_iter_mut()
            .zip(displacements.par_iter_mut())
            .zip(velocities.par_iter_mut())
            .enumerate()
            .with_min_len(MIN_PARALLEL_LEN)
            .map(|(k, ((x, d), v))| {
                // Uphill: half a step back along the old velocity, then from rest.
                let mut dx = *v * (-back);
                *v = *v * keep + pulled[k] * mix;
                *v += pulled[k] * dt;
                dx += *v * dt;
                *x += dx;
                *d += dx;
                (*x - origin[k]).length()
            })
            .reduce(|| 0.0, f64::max);
        iterations += 1;
        if far > params.travel {
            *live = true;
            let (worst, worst_pair) = crate::geometry::max_overlap(positions, radii, pairs);
            return RelaxReport {
                iterations,
                max_overlap: worst,
                worst_pair,
                max_held_gap: 0.0,
                pair_visits: u64::from(iterations) * pairs.len() as u64,
                converged: false,
                outran: true,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DVec2;
    use crate::geometry::{grid_pairs, max_overlap};
    use crate::relaxation::{Method, Relaxer, momentum};

    /// `n` discs of radius 0.4–0.6 at uniform random centres in a square filled to packing
    /// fraction 0.9: heavy overlaps.
    fn packing(n: usize) -> (Vec<DVec2>, Vec<f64>, Vec<f64>) {
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let r: Vec<f64> = (0..n).map(|_| 0.4 + 0.2 * next()).collect();
        let area: f64 = r.iter().map(|r| std::f64::consts::PI * r * r).sum();
        let side = (area / 0.9).sqrt();
        let x = (0..n)
            .map(|_| DVec2::new(side * next(), side * next()))
            .collect();
        let m = r
            .iter()
            .map(|&r| crate::ball_mass::<DVec2>(r, 1.0))
            .collect();
        (x, r, m)
    }

    fn params(method: Method, travel: f64) -> RelaxParams {
        RelaxParams {
            method,
            travel,
            ..RelaxParams::jacobi(1e-3, 100_000, 1.0)
        }
    }

    /// Relaxes `x0` as a run does, on grid lists with a skin of 0.3 rebuilt whenever a call
    /// stops at half the skin or the grains have met a pair the list did not hold; returns the
    /// positions, displacements, iterations in all and list builds.
    fn relax_rebuilding(
        method: Method,
        x0: &[DVec2],
        r: &[f64],
        m: &[f64],
    ) -> (Vec<DVec2>, Vec<DVec2>, u32, u32) {
        let skin = 0.3;
        let (mut x, mut d) = (x0.to_vec(), vec![DVec2::ZERO; x0.len()]);
        let mut relaxer = Relaxer::new();
        let (mut iterations, mut builds) = (0, 0);
        loop {
            let contacts = ContactList::new(x.len(), grid_pairs(&x, r, skin));
            builds += 1;
            let report =
                relaxer.relax(&mut x, &mut d, r, m, &contacts, &params(method, 0.5 * skin));
            iterations += report.iterations;
            let (all, _) = max_overlap(&x, r, &grid_pairs(&x, r, 0.0));
            if method == Method::Fire {
                assert!(
                    all <= report.max_overlap,
                    "a contact outside the list: {all}"
                );
            }
            if !report.outran && all <= 1e-3 {
                assert!(report.converged);
                return (x, d, iterations, builds);
            }
            assert!(builds < 1000, "{method:?} does not converge");
        }
    }

    /// FIRE as the module docs state it, written plainly: all pairs, serial sums, no buffers.
    /// Returns the positions after `iterations` iterations (or fewer, once the largest overlap
    /// is at most `tolerance` or a grain has moved farther than `travel`), the iterations
    /// taken, and how many were uphill and how many grew the step.
    fn textbook_fire(
        x0: &[DVec2],
        r: &[f64],
        m: &[f64],
        [dt_max, tolerance, travel]: [f64; 3],
        iterations: u32,
    ) -> (Vec<DVec2>, u32, [u32; 2]) {
        let n = x0.len();
        let mut counts = [0; 2];
        let mut x = x0.to_vec();
        let mut v = vec![DVec2::ZERO; n];
        let (mut dt, mut alpha, mut downhill) = (DT_START * dt_max, ALPHA_START, 0);
        for it in 0..iterations {
            let mut a = vec![DVec2::ZERO; n];
            let mut worst: f64 = 0.0;
            for i in 0..n {
                for j in i + 1..n {
                    let d = x[i] - x[j];
                    let xi = (r[i] + r[j] - d.length()).max(0.0);
                    worst = worst.max(xi);
                    let push = d.normalize() * xi;
                    let total = m[i] + m[j];
                    a[i] += push * (m[j] / total);
                    a[j] -= push * (m[i] / total);
                }
            }
            if worst <= tolerance {
                return (x, it, counts);
            }
            let power: f64 = (0..n).map(|k| m[k] * a[k].dot(v[k])).sum();
            let v_norm = (0..n).map(|k| m[k] * v[k].dot(v[k])).sum::<f64>().sqrt();
            let a_norm = (0..n).map(|k| m[k] * a[k].dot(a[k])).sum::<f64>().sqrt();
            let mut back = 0.0;
            if power > 0.0 {
                for k in 0..n {
                    v[k] = v[k] * (1.0 - alpha) + a[k] * (alpha * v_norm / a_norm);
                }
                downhill += 1;
                if downhill > N_MIN {
                    counts[1] += 1;
                    dt = (dt * F_INC).min(dt_max);
                    alpha *= F_ALPHA;
                }
            } else {
                counts[0] += 1;
                downhill = 0;
                dt = (dt * F_DEC).max(DT_MIN * dt_max);
                alpha = ALPHA_START;
                back = 0.5 * dt;
            }
            for k in 0..n {
                let old = v[k];
                if back > 0.0 {
                    v[k] = DVec2::ZERO;
                }
                v[k] += a[k] * dt;
                x[k] += v[k] * dt - old * back;
            }
            if (0..n).any(|k| (x[k] - x0[k]).length() > travel) {
                return (x, it + 1, counts);
            }
        }
        (x, iterations, counts)
    }

    #[test]
    fn the_iterations_are_the_textbook_rules() {
        // A packing whose relaxation goes uphill and downhill, at a step limit of 0.7 (not 1,
        // where a product and a quotient of it cannot be told apart).
        let (x0, r, m) = packing(60);
        let contacts = ContactList::all_pairs(x0.len());
        let cases = [1, 2, 7, 8, 40, 400].map(|k| (k, f64::INFINITY, 0.7));
        let more = [(400, 0.3, 0.7), (400, 1.0, 0.7), (60, f64::INFINITY, 6.0)];
        for (iterations, travel, dt_max) in cases.into_iter().chain(more) {
            let (want, taken, [uphill, grown]) =
                textbook_fire(&x0, &r, &m, [dt_max, 1e-3, travel], iterations);
            if iterations == 400 && travel.is_infinite() {
                assert!(uphill > 2 && grown > 10, "{uphill} uphill, {grown} grown");
            }
            let (mut x, mut d) = (x0.clone(), vec![DVec2::ZERO; x0.len()]);
            let p = RelaxParams {
                max_iterations: iterations,
                factor: dt_max,
                ..params(Method::Fire, travel)
            };
            let report = Relaxer::new().relax(&mut x, &mut d, &r, &m, &contacts, &p);
            assert_eq!(report.iterations, taken, "after {iterations}, {travel}");
            let far = (0..x.len()).any(|k| (want[k] - x0[k]).length() > travel);
            assert_eq!(far, travel.is_finite(), "the allowance {travel} is reached");
            assert_eq!(report.outran, far, "after {iterations}, {travel}");
            if far {
                assert!(taken < iterations && taken > 1, "{taken} of {iterations}");
                assert_eq!(report.max_overlap, max_overlap(&x, &r, &contacts.pairs).0);
            }
            assert_eq!(report.converged, taken < iterations && !far);
            assert_eq!(
                report.pair_visits,
                u64::from(taken) * contacts.pairs.len() as u64
            );
            for k in 0..x.len() {
                assert!(
                    (x[k] - want[k]).length() <= 1e-12,
                    "grain {k} after {iterations}: {} vs {}",
                    x[k],
                    want[k]
                );
                assert!((x[k] - x0[k] - d[k]).length() <= 1e-12, "displacement {k}");
            }
        }
    }

    #[test]
    fn a_reset_forgets_the_motion_of_a_call_stopped_at_its_allowance() {
        let (x0, r, m) = packing(200);
        let contacts = ContactList::all_pairs(x0.len());
        let stopped = params(Method::Fire, 0.02);
        // Two relaxers stopped at their allowance at the same state; one is then reset.
        let stop = || {
            let mut relaxer = Relaxer::new();
            let (mut x, mut d) = (x0.clone(), vec![DVec2::ZERO; x0.len()]);
            assert!(
                relaxer
                    .relax(&mut x, &mut d, &r, &m, &contacts, &stopped)
                    .outran
            );
            (relaxer, x, d)
        };
        let (mut kept, mut continued, mut d) = stop();
        let (mut reset, mut restarted, mut e) = stop();
        assert_eq!(continued, restarted);
        let mut again = continued.clone();
        kept.relax(&mut continued, &mut d, &r, &m, &contacts, &stopped);
        reset.reset();
        let a = reset.relax(&mut restarted, &mut e, &r, &m, &contacts, &stopped);
        let mut f = vec![DVec2::ZERO; x0.len()];
        let b = Relaxer::new().relax(&mut again, &mut f, &r, &m, &contacts, &stopped);
        assert_eq!(a, b);
        assert_eq!(restarted, again, "a reset relaxer moves as a new one");
        assert_ne!(continued, again, "without the reset the motion continues");
    }

    #[test]
    fn a_dense_packing_relaxes_in_far_fewer_iterations_than_by_jacobi() {
        let (x0, r, m) = packing(1000);
        let (x, d, fire, builds) = relax_rebuilding(Method::Fire, &x0, &r, &m);
        let (_, _, jacobi, _) = relax_rebuilding(Method::Jacobi, &x0, &r, &m);
        assert!(
            builds > 2,
            "{builds} builds: the allowance was never reached"
        );
        let (worst, _) = max_overlap(&x, &r, &grid_pairs(&x, &r, 0.0));
        assert!(worst <= 1e-3, "largest overlap {worst}");
        assert!(
            10 * fire < jacobi,
            "fire {fire} iterations, jacobi {jacobi}"
        );
        let p = momentum(&m, &d);
        let scale: f64 = m.iter().zip(&d).map(|(m, d)| m * d.length()).sum();
        assert!(
            p.length() <= 1e-12 * scale,
            "momentum {p:?} against {scale}"
        );
    }

    #[test]
    fn a_call_stopped_at_its_allowance_continues_the_same_motion() {
        let (x0, r, m) = packing(200);
        let contacts = ContactList::all_pairs(x0.len());
        let (mut x, mut d) = (x0.clone(), vec![DVec2::ZERO; x0.len()]);
        let whole = Relaxer::new().relax(
            &mut x,
            &mut d,
            &r,
            &m,
            &contacts,
            &params(Method::Fire, f64::INFINITY),
        );
        let (mut y, mut e) = (x0.clone(), vec![DVec2::ZERO; x0.len()]);
        let mut relaxer = Relaxer::new();
        let (mut calls, mut iterations) = (0, 0);
        loop {
            let report = relaxer.relax(
                &mut y,
                &mut e,
                &r,
                &m,
                &contacts,
                &params(Method::Fire, 0.02),
            );
            calls += 1;
            iterations += report.iterations;
            if !report.outran {
                assert!(report.converged);
                break;
            }
        }
        assert!(calls > 5, "the allowance stopped it only {calls} times");
        assert_eq!(iterations, whole.iterations);
        assert_eq!(x, y, "positions");
        assert_eq!(d, e, "displacements");
        // A fresh call after a finished one starts from rest: the same answer again.
        let (mut z, mut f) = (x0.clone(), vec![DVec2::ZERO; x0.len()]);
        relaxer.relax(
            &mut z,
            &mut f,
            &r,
            &m,
            &contacts,
            &params(Method::Fire, f64::INFINITY),
        );
        assert_eq!(x, z);
    }

    #[test]
    fn spheres_relax_too_with_momentum_conserved() {
        use crate::DVec3;
        // 216 spheres of radius 0.5 on a cubic lattice squeezed to a spacing of 0.8.
        let x0: Vec<DVec3> = (0..216)
            .map(|k| {
                let (a, b, c) = (k % 6, (k / 6) % 6, k / 36);
                DVec3::new(f64::from(a), f64::from(b), f64::from(c)) * 0.8
                    + DVec3::new(0.01 * f64::from(k % 7), 0.0, 0.01 * f64::from(k % 5))
            })
            .collect();
        let r: Vec<f64> = (0..216).map(|k| 0.4 + 0.002 * f64::from(k % 50)).collect();
        let m: Vec<f64> = r
            .iter()
            .map(|&r| crate::ball_mass::<DVec3>(r, 1.0))
            .collect();
        let contacts = ContactList::all_pairs(x0.len());
        let (mut x, mut d) = (x0.clone(), vec![DVec3::ZERO; x0.len()]);
        let report = Relaxer::new().relax(
            &mut x,
            &mut d,
            &r,
            &m,
            &contacts,
            &params(Method::Fire, f64::INFINITY),
        );
        assert!(report.converged, "{report:?}");
        let (worst, _) = max_overlap(&x, &r, &contacts.pairs);
        assert!(worst <= 1e-3, "largest overlap {worst}");
        let p = momentum(&m, &d);
        let scale: f64 = m.iter().zip(&d).map(|(m, d)| m * d.length()).sum();
        assert!(scale > 1.0, "the lattice dilated");
        assert!(
            p.length() <= 1e-12 * scale,
            "momentum {p:?} against {scale}"
        );
    }
}
