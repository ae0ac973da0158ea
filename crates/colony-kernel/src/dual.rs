//! The least-displacement problem linearised at a state, and the two solvers that work on it
//! directly: `Apgd` and `Mprgp` (see [`Method`](crate::relaxation::Method)).
//!
//! At positions `x₀`, a pair `p = (i, j)` with unit normal `n_p` (from `j` to `i`) and gap `c_p`
//! is separated by `μ_p ≥ 0`: grain `i` moves by `s_i μ_p n_p`, grain `j` by `−s_j μ_p n_p`,
//! with the mass shares `s_i = m_j / (m_i + m_j)`, `s_j = m_i / (m_i + m_j)` (momentum exact). To
//! first order the gaps become `c + G μ`, where `G = K W⁻¹`, `K = A M⁻¹ Aᵀ` is the contact graph's
//! dual operator and `W = diag(1/m_i + 1/m_j)`; `G` has a unit diagonal. The least-displacement
//! state `min Σ m_i |Δx_i|²` subject to `c + G μ ≥ 0` is the minimiser over `μ ≥ 0` of
//!
//! ```text
//! J(μ) = ½ μᵀ H μ + (ρ ∘ c)ᵀ μ,     H = diag(ρ) G  (symmetric),  ρ_p = m_i m_j / (m_i + m_j),
//! ```
//!
//! whose gradient is `ρ ∘ gap`. Both solvers stop on the same test as `Pgs`: no overlap above the
//! tolerance and no pair holding a separation with a gap above it (complementarity).
//!
//! * `Apgd`: Nesterov-accelerated projected gradient in `μ` with gradient restarts. Its test
//!   runs at the extrapolated point, which also has to hold no negative separation (a pull).
//! * `Mprgp`: Dostál's *modified proportioning with reduced gradient projections*, conjugate
//!   gradients on the face of the free pairs (`μ > 0`), expansion steps (a projected gradient
//!   step once CG would cross a bound) and proportioning steps (release pairs whose gradient asks
//!   for a separation), on the diagonally scaled variables `u = √ρ ∘ μ` (scaled `H` has a unit
//!   diagonal). It is conjugate gradients once the active set is known, so its step count grows
//!   like the square root of the condition number, not like it.
//!
//! Reductions (dot products, maxima) are taken over fixed-size chunks in a fixed order, so the
//! answer is bit-identical whatever the thread count.

use std::sync::Arc;

use rayon::prelude::*;

use crate::cancel::Budget;
use crate::geometry::{ContactList, Incidence, Pair, normal_and_distance};
use crate::math::Vector;
use crate::relaxation::signed_shares;

/// Work on fewer items runs on the calling thread: below this, waking a second thread costs
/// more than it saves. Chosen on `yeast_colony_3d.json` (`apgd`, 16 384 spheres) on two
/// threads: 24.1 s against 33.6 s with the 32 768 it was before, the same output
/// (`docs/performance.md`, "Contact detection and one sweep against N"); 8192 gained little,
/// 1024 and 512 no more than this.
const MIN_PARALLEL_LEN: usize = if cfg!(test) { 1024 } else { 2048 };
/// Reductions sum chunks of this many terms, then the chunk sums in order.
const CHUNK: usize = 4096;

#[cfg(test)]
thread_local! {
    /// Passes over the pairs made on this thread, counted where they are made: the tests hold
    /// the solvers' reported `products` to it.
    pub(crate) static PASSES: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Counts one pass over the pairs (`PASSES`, tests only).
#[inline]
pub(crate) fn count_pass() {
    #[cfg(test)]
    PASSES.with(|c| c.set(c.get() + 1));
}

/// The contacts of a state, linearised.
pub(crate) struct Linearised<'a, V> {
    pairs: &'a Arc<[Pair]>,
    inc: &'a Incidence,
    grains: usize,
    /// Normal and gap of each pair at the linearisation point.
    lin: Vec<(V, f64)>,
    /// Per incidence entry, the grain's signed share of its pair's separation
    /// ([`signed_shares`]): a gather needs no branch on the grain's side.
    shares: Vec<f64>,
}

impl<'a, V: Vector> Linearised<'a, V> {
    pub(crate) fn new(
        positions: &[V],
        radii: &[f64],
        masses: &[f64],
        contacts: &'a ContactList,
    ) -> Self {
        let pairs = &contacts.pairs;
        let lin = pairs
            .par_iter()
            .with_min_len(MIN_PARALLEL_LEN)
            .map(|&[i, j]| {
                let (i, j) = (i as usize, j as usize);
                let (n, dist) = normal_and_distance(positions[i], positions[j]);
                (n, dist - radii[i] - radii[j])
            })
            .collect();
        let inc = contacts.incidence();
        let mut shares = Vec::new();
        signed_shares(&mut shares, masses, pairs, inc);
        Self {
            pairs,
            inc,
            grains: positions.len(),
            lin,
            shares,
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.pairs.len()
    }

    /// The pairs, as given.
    pub(crate) fn pairs(&self) -> &'a [Pair] {
        self.pairs
    }

    /// The contact list's own pairs, for what keeps them (the interior point's pattern).
    pub(crate) fn shared_pairs(&self) -> &'a Arc<[Pair]> {
        self.pairs
    }

    /// The unit normal of pair `p` (from its second grain to its first) at the linearisation
    /// point.
    pub(crate) fn normal(&self, p: usize) -> V {
        self.lin[p].0
    }

    /// The gap of pair `p` at the linearisation point.
    pub(crate) fn gap(&self, p: usize) -> f64 {
        self.lin[p].1
    }

    /// The grains' moves for pair separations `delta`.
    pub(crate) fn moves(&self, delta: &[f64]) -> Vec<V> {
        (0..self.grains)
            .into_par_iter()
            .with_min_len(MIN_PARALLEL_LEN)
            .map(|k| {
                let mut s = V::ZERO;
                for (p, share) in self.inc.of_with(k, &self.shares) {
                    s += self.lin[p].0 * (delta[p] * share);
                }
                s
            })
            .collect()
    }

    /// `out = G delta`: the change of every gap for separations `delta`; returns the moves.
    pub(crate) fn apply(&self, delta: &[f64], out: &mut Vec<f64>) -> Vec<V> {
        count_pass();
        let dx = self.moves(delta);
        out.clear();
        out.par_extend(
            self.pairs
                .par_iter()
                .zip(self.lin.par_iter())
                .with_min_len(MIN_PARALLEL_LEN)
                .map(|(&[i, j], &(n, _))| (dx[i as usize] - dx[j as usize]).dot(n)),
        );
        dx
    }

    /// `out = c + G (y − applied)`: the linear gaps at separations `y`, without a separation
    /// vector in between.
    pub(crate) fn gaps_at(&self, y: &[f64], applied: &[f64], out: &mut [f64]) {
        count_pass();
        let dx: Vec<V> = (0..self.grains)
            .into_par_iter()
            .with_min_len(MIN_PARALLEL_LEN)
            .map(|k| {
                let mut s = V::ZERO;
                for (p, share) in self.inc.of_with(k, &self.shares) {
                    s += self.lin[p].0 * ((y[p] - applied[p]) * share);
                }
                s
            })
            .collect();
        out.par_iter_mut()
            .zip(self.pairs.par_iter().zip(self.lin.par_iter()))
            .with_min_len(MIN_PARALLEL_LEN)
            .for_each(|(o, (&[i, j], &(n, gap)))| {
                *o = gap + (dx[i as usize] - dx[j as usize]).dot(n);
            });
    }

    /// An upper estimate of the largest eigenvalue of `G`, by twelve power iterations.
    pub(crate) fn largest_eigenvalue(&self) -> f64 {
        let np = self.len();
        let mut v: Vec<f64> = (0..np).map(|p| 1.0 + (p % 7) as f64 * 0.1).collect();
        let mut w = Vec::with_capacity(np);
        let mut lmax: f64 = 1.0;
        for _ in 0..12 {
            self.apply(&v, &mut w);
            let norm = dot(&w, &w).sqrt();
            let vn = dot(&v, &v).sqrt();
            if norm.is_nan() || norm <= 0.0 || vn <= 0.0 {
                break;
            }
            lmax = norm / vn;
            v.iter_mut().zip(&w).for_each(|(a, b)| *a = b / norm);
        }
        1.1 * lmax.max(1.0)
    }
}

/// `Σ a_k b_k`, summed in fixed chunks in a fixed order (deterministic under any thread count).
#[must_use]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let chunk = |(a, b): (&[f64], &[f64])| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    if a.len() < MIN_PARALLEL_LEN {
        return a.chunks(CHUNK).zip(b.chunks(CHUNK)).map(chunk).sum();
    }
    let partial: Vec<f64> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(chunk)
        .collect();
    partial.iter().sum()
}

/// What an inner solve of the linear problem did.
#[derive(Debug)]
pub(crate) struct LinearSolve {
    pub iterations: u32,
    /// Matrix-vector products, each a pass over the pairs (and the grains).
    pub products: u64,
    pub max_held_gap: f64,
    pub converged: bool,
}

/// The convergence test on the linear gaps: largest overlap, largest gap of a pair holding a
/// separation.
pub(crate) fn test(mu: &[f64], gap: &[f64]) -> (f64, f64) {
    // Maxima do not depend on the order: one pass, split or not.
    let fold = |(w, h): (f64, f64), (&m, &g): (&f64, &f64)| {
        (f64::max(w, -g), if m > 0.0 { f64::max(h, g) } else { h })
    };
    if mu.len() < MIN_PARALLEL_LEN {
        return mu.iter().zip(gap).fold((0.0, 0.0), fold);
    }
    mu.par_iter()
        .zip(gap.par_iter())
        .fold(|| (0.0, 0.0), fold)
        .reduce(
            || (0.0, 0.0),
            |(w, h), (a, b)| (f64::max(w, a), f64::max(h, b)),
        )
}

/// Nesterov-accelerated projected gradient on `J`, from `mu` (already applied: `applied`).
///
/// One iteration is three passes over the pairs and one over the grains: the grains' moves for
/// the extrapolated separations `y`, the gaps, then (fused) the convergence test, the projected
/// step and the restart test, and the extrapolation.
///
/// A converged answer holds no negative separation (a pull). One that ran out of `budget` is
/// the last extrapolated point, which may hold some: the interior-point warm start clips them,
/// and a relaxation that runs out fails its step.
pub(crate) fn solve_apgd<V: Vector>(
    lin: &Linearised<'_, V>,
    applied: &[f64],
    mu: &mut Vec<f64>,
    tolerance: f64,
    budget: Budget,
) -> LinearSolve {
    let np = lin.len();
    let t = 1.0 / lin.largest_eigenvalue();
    let mut products = 12;
    let mut y = mu.clone();
    let mut next = vec![0.0; np];
    let mut c = vec![0.0; np];
    let mut theta_k = 1.0f64;
    let mut iterations = 0;
    loop {
        lin.gaps_at(&y, applied, &mut c);
        products += 1;
        // Fused: test at y, projected step from y, and the restart test `c · (next − mu)`.
        let parts: Vec<(f64, f64, f64, f64)> = fused_chunks(np, |range| {
            let (mut worst, mut held, mut pull, mut uphill) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
            for p in range {
                let (yp, cp) = (y[p], c[p]);
                worst = worst.max(-cp);
                if yp > 0.0 {
                    held = held.max(cp);
                }
                pull = pull.max(-yp);
                let n = (yp - t * cp).max(0.0);
                uphill += cp * (n - mu[p]);
            }
            (worst, held, pull, uphill)
        });
        let (worst, held, pull) = parts
            .iter()
            .fold((0.0, 0.0, 0.0), |(w, h, q), &(a, b, c, _)| {
                (f64::max(w, a), f64::max(h, b), f64::max(q, c))
            });
        // The extrapolated `y` can hold a negative separation (a pull) where a pair's
        // separation has just fallen to zero; it is an answer only without one.
        let converged = worst <= tolerance && held <= tolerance && pull <= 0.0;
        if converged || budget.spent(iterations) {
            mu.clone_from(&y);
            return LinearSolve {
                iterations,
                products,
                max_held_gap: held.max(0.0),
                converged,
            };
        }
        iterations += 1;
        let uphill: f64 = parts.iter().map(|p| p.3).sum();
        for_each_chunk(&mut next, |offset, out| {
            for (k, o) in out.iter_mut().enumerate() {
                let p = offset + k;
                *o = (y[p] - t * c[p]).max(0.0);
            }
        });
        // Gradient restart: drop the momentum when it points uphill.
        let theta_next = (1.0 + (1.0 + 4.0 * theta_k * theta_k).sqrt()) / 2.0;
        let beta = if uphill > 0.0 {
            0.0
        } else {
            (theta_k - 1.0) / theta_next
        };
        theta_k = if uphill > 0.0 { 1.0 } else { theta_next };
        let old = &*mu;
        for_each_chunk(&mut y, |offset, out| {
            for (k, o) in out.iter_mut().enumerate() {
                let p = offset + k;
                *o = next[p] + beta * (next[p] - old[p]);
            }
        });
        std::mem::swap(mu, &mut next);
    }
}

/// `f` over consecutive ranges of `CHUNK` indices of `0..n`, results in order (in parallel for
/// long inputs; the same ranges either way, so order-dependent sums are deterministic).
fn fused_chunks<T: Send>(n: usize, f: impl Fn(std::ops::Range<usize>) -> T + Sync) -> Vec<T> {
    let ranges = n.div_ceil(CHUNK);
    let range = |k: usize| k * CHUNK..((k + 1) * CHUNK).min(n);
    if n < MIN_PARALLEL_LEN {
        (0..ranges).map(|k| f(range(k))).collect()
    } else {
        (0..ranges).into_par_iter().map(|k| f(range(k))).collect()
    }
}

/// `f(offset, chunk)` over `CHUNK`-long pieces of `out` (in parallel for long inputs).
fn for_each_chunk(out: &mut [f64], f: impl Fn(usize, &mut [f64]) + Sync) {
    if out.len() < MIN_PARALLEL_LEN {
        for (k, c) in out.chunks_mut(CHUNK).enumerate() {
            f(k * CHUNK, c);
        }
    } else {
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(k, c)| f(k * CHUNK, c));
    }
}

/// Whether `Mprgp` can scale by the reduced masses: every one positive and finite.
pub(crate) fn scalable(masses: &[f64]) -> bool {
    masses.iter().all(|m| m.is_finite() && *m > 0.0)
}

/// The pairs grouped by their lighter grain (ties: the pair's first grain), for the block
/// preconditioner: a light grain's contacts couple strongly through it, and one small dense solve
/// per block takes that coupling (and so the mass ratio) out of the conditioning.
struct Blocks {
    /// Pair indices, block by block.
    order: Vec<u32>,
    /// `start[b]..start[b + 1]` indexes `order` for block `b`; empty blocks are dropped.
    start: Vec<u32>,
    /// The grain owning each block.
    owner: Vec<u32>,
}

impl Blocks {
    fn new(pairs: &[Pair], masses: &[f64]) -> Self {
        let key = |&[i, j]: &Pair| {
            if masses[j as usize] < masses[i as usize] {
                j
            } else {
                i
            }
        };
        let mut order: Vec<u32> = (0..pairs.len() as u32).collect();
        order.sort_by_key(|&p| (key(&pairs[p as usize]), p));
        let mut start = Vec::new();
        let mut owner = Vec::new();
        for (k, &p) in order.iter().enumerate() {
            let g = key(&pairs[p as usize]);
            if owner.last() != Some(&g) {
                owner.push(g);
                start.push(k as u32);
            }
        }
        start.push(order.len() as u32);
        Self {
            order,
            start,
            owner,
        }
    }
}

/// The blocks of `K`, assembled once per linearisation.
struct Factors {
    /// Per block, `k × k` entries (row-major lower triangle), at `offset[b]`.
    values: Vec<f64>,
    offset: Vec<usize>,
    /// Blocks that are not positive definite to round-off: their diagonal is used instead.
    diagonal: Vec<bool>,
}

impl Factors {
    fn new<V: Vector>(lin: &Linearised<'_, V>, masses: &[f64], blocks: &Blocks) -> Self {
        let pairs = lin.pairs;
        let mut offset = Vec::with_capacity(blocks.owner.len() + 1);
        let mut total = 0;
        for b in 0..blocks.owner.len() {
            offset.push(total);
            let k = (blocks.start[b + 1] - blocks.start[b]) as usize;
            total += k * k;
        }
        offset.push(total);
        let parts: Vec<(Vec<f64>, bool)> = (0..blocks.owner.len())
            .into_par_iter()
            .with_min_len(MIN_PARALLEL_LEN / 8)
            .map(|b| {
                let members = &blocks.order[blocks.start[b] as usize..blocks.start[b + 1] as usize];
                let k = members.len();
                let g = blocks.owner[b];
                // K_pq = ±(n_p · n_q) / m_owner (two distinct pairs share at most one grain),
                // plus 1 / m_other on the diagonal.
                let side = |p: u32| -> (f64, usize) {
                    let [i, j] = pairs[p as usize];
                    if i == g {
                        (1.0, j as usize)
                    } else {
                        (-1.0, i as usize)
                    }
                };
                let inv_owner = 1.0 / masses[g as usize];
                let mut a = vec![0.0; k * k];
                for r in 0..k {
                    let (sr, other) = side(members[r]);
                    let nr = lin.lin[members[r] as usize].0;
                    for c in 0..=r {
                        let (sc, _) = side(members[c]);
                        let nc = lin.lin[members[c] as usize].0;
                        let mut v = sr * sc * nr.dot(nc) * inv_owner;
                        if r == c {
                            v += 1.0 / masses[other];
                        }
                        a[r * k + c] = v;
                    }
                }
                let mut f = a.clone();
                let ok = cholesky(&mut f, k);
                (a, !ok)
            })
            .collect();
        let mut values = Vec::with_capacity(total);
        let mut diagonal = Vec::with_capacity(parts.len());
        for (a, d) in parts {
            values.extend(a);
            diagonal.push(d);
        }
        Self {
            values,
            offset,
            diagonal,
        }
    }
}

/// `z = P φ` on the free pairs (`free[p]`), zero elsewhere: per block, the free pairs' part of
/// `K` solved by Cholesky (its diagonal alone if round-off makes it indefinite).
fn precondition<V: Vector>(
    lin: &Linearised<'_, V>,
    masses: &[f64],
    blocks: &Blocks,
    factors: &Factors,
    free: &[bool],
    phi: &[f64],
    z: &mut Vec<f64>,
) {
    let pairs = lin.pairs;
    // z in block order, one slice per block.
    let mut ordered = vec![0.0; phi.len()];
    let mut slices = Vec::with_capacity(blocks.owner.len());
    let mut rest = &mut ordered[..];
    for b in 0..blocks.owner.len() {
        let (head, tail) = rest.split_at_mut((blocks.start[b + 1] - blocks.start[b]) as usize);
        slices.push(head);
        rest = tail;
    }
    slices
        .into_par_iter()
        .enumerate()
        .with_min_len(MIN_PARALLEL_LEN / 8)
        .for_each_init(
            || (Vec::new(), Vec::new(), Vec::new()),
            |(sub, x, kept): &mut (Vec<f64>, Vec<f64>, Vec<usize>), (b, out)| {
                let members = &blocks.order[blocks.start[b] as usize..blocks.start[b + 1] as usize];
                let k = members.len();
                kept.clear();
                kept.extend((0..k).filter(|&r| free[members[r] as usize]));
                let f = kept.len();
                if f == 0 {
                    return;
                }
                let a = &factors.values[factors.offset[b]..factors.offset[b + 1]];
                sub.clear();
                sub.resize(f * f, 0.0);
                for (r, &kr) in kept.iter().enumerate() {
                    for (c, &kc) in kept.iter().enumerate().take(r + 1) {
                        sub[r * f + c] = a[kr * k + kc];
                    }
                }
                x.clear();
                x.extend(kept.iter().map(|&r| phi[members[r] as usize]));
                if !factors.diagonal[b] && cholesky(sub, f) {
                    cholesky_solve(sub, f, x);
                } else {
                    for (x, &r) in x.iter_mut().zip(kept.iter()) {
                        let [i, j] = pairs[members[r] as usize];
                        *x /= 1.0 / masses[i as usize] + 1.0 / masses[j as usize];
                    }
                }
                for (&r, &v) in kept.iter().zip(x.iter()) {
                    out[r] = v;
                }
            },
        );
    z.clear();
    z.resize(phi.len(), 0.0);
    for (&p, v) in blocks.order.iter().zip(ordered) {
        z[p as usize] = v;
    }
}

/// Factorises in place the symmetric matrix whose lower triangle is in `a` (row-major, `k × k`)
/// as `L Lᵀ`; `false` if a pivot is not positive.
fn cholesky(a: &mut [f64], k: usize) -> bool {
    for r in 0..k {
        for c in 0..=r {
            let mut v = a[r * k + c];
            for t in 0..c {
                v -= a[r * k + t] * a[c * k + t];
            }
            if r == c {
                if v.is_nan() || v <= 0.0 {
                    return false;
                }
                a[r * k + r] = v.sqrt();
            } else {
                a[r * k + c] = v / a[c * k + c];
            }
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place for the factor of [`cholesky`].
fn cholesky_solve(a: &[f64], k: usize, x: &mut [f64]) {
    for r in 0..k {
        let mut v = x[r];
        for t in 0..r {
            v -= a[r * k + t] * x[t];
        }
        x[r] = v / a[r * k + r];
    }
    for r in (0..k).rev() {
        let mut v = x[r];
        for t in r + 1..k {
            v -= a[t * k + r] * x[t];
        }
        x[r] = v / a[r * k + r];
    }
}

/// Dostál's MPRGP with preconditioning in the face, on `J(λ) = ½ λᵀ K λ + cᵀ λ`, `λ = μ / w`,
/// from `mu` (already applied: `applied`). Needs [`scalable`] masses.
pub(crate) fn solve_mprgp<V: Vector>(
    lin: &Linearised<'_, V>,
    masses: &[f64],
    applied: &[f64],
    mu: &mut Vec<f64>,
    tolerance: f64,
    budget: Budget,
) -> LinearSolve {
    let np = lin.len();
    // w_p = 1/m_i + 1/m_j: μ = w λ, and the diagonal of K.
    let w: Vec<f64> = lin
        .pairs
        .par_iter()
        .with_min_len(MIN_PARALLEL_LEN)
        .map(|&[i, j]| 1.0 / masses[i as usize] + 1.0 / masses[j as usize])
        .collect();
    let blocks = Blocks::new(lin.pairs, masses);
    let factors = Factors::new(lin, masses, &blocks);
    let mut scratch = Vec::with_capacity(np);
    // K v = G (w ∘ v).
    let mut kmul = |v: &[f64], out: &mut Vec<f64>| {
        scratch.clear();
        scratch.extend(v.iter().zip(&w).map(|(v, w)| v * w));
        lin.apply(&scratch, out);
    };
    let lambda_applied: Vec<f64> = applied.iter().zip(&w).map(|(a, w)| a / w).collect();
    // The gradient is the linear gap.
    let gradient = |l: &[f64], g: &mut Vec<f64>, kmul: &mut dyn FnMut(&[f64], &mut Vec<f64>)| {
        let delta: Vec<f64> = l.iter().zip(&lambda_applied).map(|(l, a)| l - a).collect();
        kmul(&delta, g);
        g.iter_mut().enumerate().for_each(|(p, g)| *g += lin.gap(p));
    };
    // Expansion steps are projected gradient steps scaled by the diagonal: in μ, a step of
    // `ᾱ · gap`, stable for ᾱ ≤ 2 / λ_max(G).
    let alpha_bar = 1.0 / lin.largest_eigenvalue();
    let mut products: u64 = 12;
    let mut l: Vec<f64> = mu.iter().zip(&w).map(|(m, w)| m / w).collect();
    // c0: the gradient at λ = 0, so that J(λ) = ½ λ·(g(λ) + c0).
    let mut c0 = Vec::with_capacity(np);
    gradient(&vec![0.0; np], &mut c0, &mut kmul);
    let mut g = Vec::with_capacity(np);
    gradient(&l, &mut g, &mut kmul);
    products += 2;
    let free_of = |l: &[f64]| -> Vec<bool> { l.iter().map(|&l| l > 0.0).collect() };
    let masked = |free: &[bool], g: &[f64]| -> Vec<f64> {
        g.iter()
            .zip(free)
            .map(|(&g, &f)| if f { g } else { 0.0 })
            .collect()
    };
    // The free pairs of `l`, and `z`: the preconditioned free gradient.
    let face = |l: &[f64], g: &[f64], z: &mut Vec<f64>| -> Vec<bool> {
        let free = free_of(l);
        precondition(lin, masses, &blocks, &factors, &free, &masked(&free, g), z);
        free
    };
    let mut z = Vec::with_capacity(np);
    let mut free = face(&l, &g, &mut z);
    let mut z = Vec::with_capacity(np);
    precondition(
        lin,
        masses,
        &blocks,
        &factors,
        &free,
        &masked(&free, &g),
        &mut z,
    );
    let mut p = z.clone();
    let mut kp = Vec::with_capacity(np);
    let mut iterations = 0u32;
    loop {
        let mu_now: Vec<f64> = l.iter().zip(&w).map(|(l, w)| l * w).collect();
        let (worst, held) = test(&mu_now, &g);
        let converged = worst <= tolerance && held <= tolerance;
        if converged || budget.spent(iterations) {
            *mu = mu_now;
            return LinearSolve {
                iterations,
                products,
                max_held_gap: held.max(0.0),
                converged,
            };
        }
        iterations += 1;
        let phi = masked(&free, &g);
        // Chopped gradient (bound pairs asking for a separation), scaled by the diagonal.
        let beta: Vec<f64> = g
            .iter()
            .zip(&free)
            .map(|(&g, &f)| if f { 0.0 } else { g.min(0.0) })
            .collect();
        // Reduced free gradient: a free pair's step is cut at its bound (in the scaled metric).
        let phi_reduced: Vec<f64> = l
            .iter()
            .zip(&phi)
            .zip(&w)
            .map(|((&l, &f), &w)| {
                if l > 0.0 {
                    f.min(l * w / alpha_bar)
                } else {
                    0.0
                }
            })
            .collect();
        let weighted = |a: &[f64], b: &[f64]| -> f64 {
            let ab: Vec<f64> = a.iter().zip(&w).map(|(a, w)| a / w).collect();
            dot(&ab, b)
        };
        if weighted(&beta, &beta) <= weighted(&phi_reduced, &phi) {
            kmul(&p, &mut kp);
            products += 1;
            let pkp = dot(&p, &kp);
            if pkp.is_nan() || pkp <= 0.0 {
                precondition(lin, masses, &blocks, &factors, &free, &phi, &mut z);
                p.clone_from(&z);
                if dot(&p, &p) == 0.0 {
                    p = beta.iter().zip(&w).map(|(b, w)| b / w).collect();
                }
                continue;
            }
            let alpha_cg = dot(&g, &p) / pkp;
            let alpha_f = l
                .iter()
                .zip(&p)
                .filter(|(_, p)| **p > 0.0)
                .map(|(l, p)| l / p)
                .fold(f64::INFINITY, f64::min);
            if alpha_cg <= alpha_f {
                // Preconditioned conjugate gradient step in the face.
                l.iter_mut()
                    .zip(&p)
                    .for_each(|(l, p)| *l = (*l - alpha_cg * p).max(0.0));
                g.iter_mut().zip(&kp).for_each(|(g, k)| *g -= alpha_cg * k);
                free = face(&l, &g, &mut z);
                let gamma = dot(&z, &kp) / pkp;
                p.iter_mut().zip(&z).for_each(|(p, z)| *p = z - gamma * *p);
            } else {
                // Past a bound: first try the projected CG step (many pairs change side at once,
                // as the GPCG family does); keep it if it lowers J below the step to the bound.
                let energy = |l: &[f64], g: &[f64]| -> f64 {
                    let s: Vec<f64> = g.iter().zip(&c0).map(|(g, c)| g + c).collect();
                    0.5 * dot(l, &s)
                };
                let bound: Vec<f64> = l
                    .iter()
                    .zip(&p)
                    .map(|(l, p)| (l - alpha_f * p).max(0.0))
                    .collect();
                let g_bound: Vec<f64> = g.iter().zip(&kp).map(|(g, k)| g - alpha_f * k).collect();
                let trial: Vec<f64> = l
                    .iter()
                    .zip(&p)
                    .map(|(l, p)| (l - alpha_cg * p).max(0.0))
                    .collect();
                let mut g_trial = Vec::with_capacity(np);
                gradient(&trial, &mut g_trial, &mut kmul);
                products += 1;
                if energy(&trial, &g_trial) < energy(&bound, &g_bound) {
                    l = trial;
                    g = g_trial;
                } else {
                    // Dostál's expansion: to the bound, then a scaled projected gradient step.
                    l = bound;
                    g = g_bound;
                    let phi = masked(&free_of(&l), &g);
                    l.iter_mut()
                        .zip(&phi)
                        .zip(&w)
                        .for_each(|((l, f), w)| *l = (*l - alpha_bar * f / w).max(0.0));
                    gradient(&l, &mut g, &mut kmul);
                    products += 1;
                }
                free = face(&l, &g, &mut z);
                p.clone_from(&z);
            }
        } else {
            // Proportioning: release the bound pairs whose gradient asks for a separation.
            let d: Vec<f64> = beta.iter().zip(&w).map(|(b, w)| b / w).collect();
            kmul(&d, &mut kp);
            products += 1;
            let dkd = dot(&d, &kp);
            let alpha = if dkd > 0.0 {
                dot(&g, &d) / dkd
            } else {
                alpha_bar
            };
            l.iter_mut()
                .zip(&d)
                .for_each(|(l, d)| *l = (*l - alpha * d).max(0.0));
            g.iter_mut().zip(&kp).for_each(|(g, k)| *g -= alpha * k);
            free = face(&l, &g, &mut z);
            p.clone_from(&z);
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::ContactList;
    use crate::math::DVec2;
    use crate::relaxation::shares;

    #[test]
    fn apgd_answers_hold_no_pull() {
        // One pair barely overlapping, started from a large separation: the momentum carries the
        // extrapolated separation below zero just as the gap comes within the tolerance. A pull
        // is no answer: the solve goes on to the small push the overlap needs.
        let (r, m) = ([1.0, 1.0], [1.0, 1.0]);
        let contacts = ContactList::all_pairs(2);
        let mut pulls_seen = 0;
        for k in 1..=40 {
            let overlap = 2.5e-4 * f64::from(k);
            let x = [DVec2::ZERO, DVec2::new(2.0 - overlap, 0.0)];
            let lin = Linearised::new(&x, &r, &m, &contacts);
            for start in [0.5, 1.0, 2.0, 4.0] {
                let mut mu = vec![start];
                let solve = solve_apgd(&lin, &[0.0], &mut mu, 1e-2, Budget::of(1000));
                assert!(solve.converged);
                if mu[0] < 0.0 {
                    pulls_seen += 1;
                }
                let mut gap = [0.0];
                lin.gaps_at(&mu, &[0.0], &mut gap);
                assert!(gap[0] >= -1e-2, "overlap {} left", -gap[0]);
            }
        }
        assert_eq!(pulls_seen, 0, "answers holding a pull");
    }

    /// Nine discs of unequal radii and masses (1 to 9 times the lightest's scale) on a jittered
    /// 3 × 3 block, neighbours overlapping, every pair a candidate.
    fn patch() -> (Vec<DVec2>, Vec<f64>, Vec<f64>, ContactList) {
        let mut x = Vec::new();
        let mut r = Vec::new();
        for k in 0..9 {
            let (i, j) = ((k % 3) as f64, (k / 3) as f64);
            let jitter = 0.1 * ((k * 7 % 5) as f64 - 2.0);
            x.push(DVec2::new(1.7 * i + jitter, 1.7 * j - 0.5 * jitter));
            r.push(0.8 + 0.05 * (k % 4) as f64);
        }
        let m = (0..9).map(|k| r[k] * r[k] * (1.0 + k as f64)).collect();
        (x, r, m, ContactList::all_pairs(9))
    }

    /// Deterministic values of both signs.
    fn values(n: usize, seed: usize) -> Vec<f64> {
        (0..n)
            .map(|k| (((k + seed) * 37 % 23) as f64 - 11.0) / 7.0)
            .collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
    }

    /// Iterations of the plain projected gradient `μ ← max(0, μ − t c(μ))` (the step `apgd`
    /// takes, without its momentum) to pass the solvers' test from zero.
    fn plain_projected_gradient(lin: &Linearised<'_, DVec2>, tolerance: f64) -> u32 {
        let np = lin.len();
        let t = 1.0 / lin.largest_eigenvalue();
        let (applied, mut mu, mut c) = (vec![0.0; np], vec![0.0; np], vec![0.0; np]);
        for k in 0..200_000 {
            lin.gaps_at(&mu, &applied, &mut c);
            let (worst, held) = test(&mu, &c);
            if worst <= tolerance && held <= tolerance {
                return k;
            }
            for (m, c) in mu.iter_mut().zip(&c) {
                *m = (*m - t * c).max(0.0);
            }
        }
        panic!("the plain projected gradient did not converge");
    }

    /// Iterations each solver takes from zero to the tolerance on a problem.
    fn iterations(lin: &Linearised<'_, DVec2>, m: &[f64], tolerance: f64, mprgp: bool) -> u32 {
        let (applied, mut mu) = (vec![0.0; lin.len()], vec![0.0; lin.len()]);
        let solve = if mprgp {
            solve_mprgp(lin, m, &applied, &mut mu, tolerance, Budget::of(1_000_000))
        } else {
            solve_apgd(lin, &applied, &mut mu, tolerance, Budget::of(1_000_000))
        };
        assert!(solve.converged, "mprgp {mprgp}: {solve:?}");
        solve.iterations
    }

    #[test]
    fn apgds_momentum_needs_a_tenth_of_the_plain_gradients_iterations() {
        // The squeezed patch of 64 discs with its light buds made as heavy as the rest (with
        // them, the plain gradient did not reach even 1e-6 in 200 000 iterations): the same
        // step and the same test, with and without Nesterov's momentum and its restart.
        // Observed: 754 against 25 479. The bound of 1000 also pins the momentum's schedule
        // (`θ' = √(1 + 4θ²) / 2`, without the `1 +` before the root, needs 1747).
        let (x, r, m) = crate::interior_point::tests::squeezed_patch();
        let m: Vec<f64> = m.iter().map(|m| m.max(1.0)).collect();
        let contacts = ContactList::all_pairs(x.len());
        let lin = Linearised::new(&x, &r, &m, &contacts);
        let plain = plain_projected_gradient(&lin, 1e-5);
        let apgd = iterations(&lin, &m, 1e-5, false);
        assert!(
            10 * apgd <= plain && apgd <= 1000,
            "apgd {apgd}, the plain gradient {plain}"
        );
    }

    #[test]
    fn mprgp_needs_a_tenth_of_apgds_iterations_among_light_buds() {
        // The squeezed patch with its buds of a hundredth of a cell's mass: `mprgp`'s block
        // preconditioner takes the mass ratio out of the conditioning, `apgd`'s one step
        // length cannot. Observed: 110 against 4077. The bound of 130 also pins the expansion
        // step `ᾱ = 1 / λ_max` (`λ_max` instead needs 148) and the metric `Σ a b / w` of the
        // proportioning test (`Σ a b w`: 143).
        let (x, r, m) = crate::interior_point::tests::squeezed_patch();
        let contacts = ContactList::all_pairs(x.len());
        let lin = Linearised::new(&x, &r, &m, &contacts);
        let apgd = iterations(&lin, &m, 1e-5, false);
        let mprgp = iterations(&lin, &m, 1e-5, true);
        assert!(
            10 * mprgp <= apgd && mprgp <= 130,
            "mprgp {mprgp}, apgd {apgd}"
        );
    }

    /// The passes over the pairs that `f` makes, counted where they are made.
    pub(crate) fn passes_made<T>(f: impl FnOnce() -> T) -> (T, u64) {
        let before = PASSES.with(std::cell::Cell::get);
        let out = f();
        (out, PASSES.with(std::cell::Cell::get) - before)
    }

    #[test]
    fn both_solvers_report_the_passes_they_make() {
        // `products` is the bench's count of pair visits (`docs/performance.md`): on the
        // squeezed patch, with and without its light buds, from zero and from a start with
        // separations applied.
        let (x, r, m) = crate::interior_point::tests::squeezed_patch();
        let heavy: Vec<f64> = m.iter().map(|m| m.max(1.0)).collect();
        let contacts = ContactList::all_pairs(x.len());
        for m in [&m, &heavy] {
            let lin = Linearised::new(&x, &r, m, &contacts);
            let np = lin.len();
            let half: Vec<f64> = (0..np).map(|p| 0.01 * (p % 2) as f64).collect();
            for applied in [vec![0.0; np], half] {
                for mprgp in [false, true] {
                    let mut mu = applied.clone();
                    let (solve, made) = passes_made(|| {
                        if mprgp {
                            solve_mprgp(&lin, m, &applied, &mut mu, 1e-5, Budget::of(1_000_000))
                        } else {
                            solve_apgd(&lin, &applied, &mut mu, 1e-5, Budget::of(1_000_000))
                        }
                    });
                    assert!(solve.converged && solve.iterations > 10, "{solve:?}");
                    assert_eq!(solve.products, made, "mprgp {mprgp}");
                }
            }
        }
    }

    /// Six discs in a row (every normal along `x`, so the linearisation is exact), some
    /// overlapping and one apart, of masses 1 to 3.
    pub(crate) fn row_of_discs() -> (Vec<DVec2>, Vec<f64>, Vec<f64>) {
        let x = [0.0, 0.8, 1.7, 2.6, 3.6, 5.0]
            .iter()
            .map(|&x| DVec2::new(x, 0.0))
            .collect();
        (x, vec![0.5; 6], vec![1.0, 2.0, 3.0, 1.0, 2.0, 3.0])
    }

    #[test]
    fn separations_already_applied_are_counted_by_both_solvers() {
        // A row of discs, where the linearisation is exact: pushed on past its answer by
        // separations `a`, then solved again from there with `a` applied, each solver returns
        // the first state's total separations, from `a` or from any other start.
        let (x0, r, m) = row_of_discs();
        let all = ContactList::all_pairs(6);
        let np = all.pairs.len();
        let tolerance = 1e-11;
        let run = |lin: &Linearised<'_, DVec2>, applied: &[f64], start: &[f64], mprgp: bool| {
            let mut mu = start.to_vec();
            let report = if mprgp {
                solve_mprgp(lin, &m, applied, &mut mu, tolerance, Budget::of(100_000))
            } else {
                solve_apgd(lin, applied, &mut mu, tolerance, Budget::of(100_000))
            };
            assert!(report.converged, "mprgp {mprgp}: {report:?}");
            mu
        };
        let lin0 = Linearised::new(&x0, &r, &m, &all);
        let zero = vec![0.0; np];
        for mprgp in [false, true] {
            let mu0 = run(&lin0, &zero, &zero, mprgp);
            assert!(mu0.iter().any(|&m| m > 0.1), "{mu0:?}");
            let a: Vec<f64> = mu0.iter().map(|m| 1.5 * m + 0.02).collect();
            let x1: Vec<DVec2> = x0.iter().zip(lin0.moves(&a)).map(|(x, d)| *x + d).collect();
            let lin1 = Linearised::new(&x1, &r, &m, &all);
            let other: Vec<f64> = (0..np).map(|p| 0.05 * (p % 3) as f64).collect();
            for start in [&a, &zero, &other] {
                let mu1 = run(&lin1, &a, start, mprgp);
                let far = crate::interior_point::tests::largest_difference(&mu0, &mu1);
                assert!(far < 1e-9, "mprgp {mprgp}, start {start:?}: {far}");
            }
        }
    }

    #[test]
    fn the_linear_gaps_are_the_gaps_moved_by_g() {
        let (x, r, m, contacts) = patch();
        let lin = Linearised::new(&x, &r, &m, &contacts);
        let np = lin.len();
        assert_eq!(np, 36);
        assert_eq!(lin.pairs(), &contacts.pairs[..]);
        for (p, &[i, j]) in contacts.pairs.iter().enumerate() {
            let (i, j) = (i as usize, j as usize);
            let (n, d) = normal_and_distance(x[i], x[j]);
            assert_eq!(lin.normal(p), n);
            assert_eq!(lin.gap(p), d - r[i] - r[j]);
        }
        let (y, applied) = (values(np, 1), values(np, 5));
        let mut gaps = vec![0.0; np];
        lin.gaps_at(&y, &applied, &mut gaps);
        let delta: Vec<f64> = y.iter().zip(&applied).map(|(y, a)| y - a).collect();
        let mut change = Vec::new();
        let dx = lin.apply(&delta, &mut change);
        assert_eq!(dx, lin.moves(&delta));
        for p in 0..np {
            assert!(close(gaps[p], lin.gap(p) + change[p]), "pair {p}");
        }
        // Each pair's push conserves momentum, and moves its own gap by exactly its separation
        // (the mass shares sum to one): `G` has a unit diagonal.
        let momentum: DVec2 = dx.iter().zip(&m).map(|(v, m)| *v * *m).sum();
        assert!(momentum.length() <= 1e-12, "{momentum}");
        for p in 0..np {
            let mut unit = vec![0.0; np];
            unit[p] = 1.0;
            lin.apply(&unit, &mut change);
            assert!(close(change[p], 1.0), "pair {p}: {}", change[p]);
            let [i, j] = contacts.pairs[p];
            let (si, sj) = shares(m[i as usize], m[j as usize]);
            let moved = lin.moves(&unit);
            assert!((moved[i as usize] - lin.normal(p) * si).length() <= 1e-15);
            assert!((moved[j as usize] + lin.normal(p) * sj).length() <= 1e-15);
        }
    }

    #[test]
    fn the_eigenvalue_estimate_bounds_g_from_above() {
        let (x, r, m, contacts) = patch();
        let lin = Linearised::new(&x, &r, &m, &contacts);
        // `G` is similar to the symmetric `diag(√ρ) G diag(1/√ρ)`: its Rayleigh quotients in
        // that metric, over many power iterations, converge to its largest eigenvalue.
        let rho: Vec<f64> = contacts
            .pairs
            .iter()
            .map(|&[i, j]| {
                let (mi, mj) = (m[i as usize], m[j as usize]);
                mi * mj / (mi + mj)
            })
            .collect();
        let mut v = values(lin.len(), 3);
        let mut w = Vec::new();
        let mut largest = 0.0;
        for _ in 0..2000 {
            lin.apply(&v, &mut w);
            let weighted = |a: &[f64], b: &[f64]| -> f64 {
                a.iter().zip(b).zip(&rho).map(|((a, b), r)| a * b * r).sum()
            };
            largest = weighted(&v, &w) / weighted(&v, &v);
            let norm = weighted(&w, &w).sqrt();
            v.iter_mut().zip(&w).for_each(|(a, b)| *a = b / norm);
        }
        let estimate = lin.largest_eigenvalue();
        assert!(largest > 1.5, "{largest}");
        assert!(
            largest <= estimate && estimate <= 1.1 * largest * 1.01,
            "estimate {estimate}, eigenvalue {largest}"
        );
    }

    #[test]
    fn sums_and_maxima_are_the_same_serial_or_split() {
        // Below and above the length from which they run in chunks on the pool.
        for n in [10, 3 * MIN_PARALLEL_LEN + 5] {
            let (a, b) = (values(n, 2), values(n, 9));
            let naive: f64 = a.iter().zip(&b).map(|(a, b)| a * b).sum();
            assert!(close(dot(&a, &b), naive), "{n}: {} {naive}", dot(&a, &b));
            // Held: the largest gap of a pair with a positive separation.
            let held = a
                .iter()
                .zip(&b)
                .filter(|(m, _)| **m > 0.0)
                .map(|(_, g)| *g)
                .fold(0.0, f64::max);
            let worst = b.iter().map(|g| -g).fold(0.0, f64::max);
            assert_eq!(test(&a, &b), (worst, held), "{n}");
            assert!(worst > 1.0 && held > 1.0);
            // Nothing overlapping and nothing held: both zero.
            let free: Vec<f64> = b.iter().map(|g| g.abs()).collect();
            assert_eq!(test(&vec![0.0; n], &free), (0.0, 0.0));
        }
    }

    #[test]
    fn chunks_tile_the_range_in_order() {
        // One chunk, serial; one chunk, on the pool; three, on the pool. (`CHUNK` is above
        // `MIN_PARALLEL_LEN`, so the serial path only ever has one.)
        const { assert!(CHUNK > MIN_PARALLEL_LEN) };
        for n in [10, MIN_PARALLEL_LEN + 1, 2 * CHUNK + 5] {
            let ranges = fused_chunks(n, |r| r);
            assert_eq!(ranges.len(), n.div_ceil(CHUNK), "{n}");
            let mut next = 0;
            for r in &ranges {
                assert_eq!(r.start, next, "{n}: {ranges:?}");
                assert!(
                    r.end - r.start <= CHUNK && r.end > r.start,
                    "{n}: {ranges:?}"
                );
                next = r.end;
            }
            assert_eq!(next, n);
            let mut out = vec![f64::NAN; n];
            for_each_chunk(&mut out, |offset, c| {
                assert!(c.len() <= CHUNK);
                c.iter_mut()
                    .enumerate()
                    .for_each(|(k, o)| *o = (offset + k) as f64);
            });
            assert!(out.iter().enumerate().all(|(k, &o)| o == k as f64), "{n}");
        }
    }

    #[test]
    fn cholesky_solves_a_positive_definite_system_and_refuses_others() {
        // A = B Bᵀ + I for a fixed B, its lower triangle row-major.
        let k = 4;
        let b = values(k * k, 4);
        let mut a = vec![0.0; k * k];
        for r in 0..k {
            for c in 0..=r {
                let v: f64 = (0..k).map(|t| b[r * k + t] * b[c * k + t]).sum();
                a[r * k + c] = v + if r == c { 1.0 } else { 0.0 };
            }
        }
        let full = |r: usize, c: usize| if c <= r { a[r * k + c] } else { a[c * k + r] };
        let want = [1.0, -2.0, 0.5, 3.0];
        let mut x: Vec<f64> = (0..k)
            .map(|r| (0..k).map(|c| full(r, c) * want[c]).sum())
            .collect();
        let mut f = a.clone();
        assert!(cholesky(&mut f, k));
        cholesky_solve(&f, k, &mut x);
        for (x, w) in x.iter().zip(want) {
            assert!((x - w).abs() <= 1e-12, "{x} against {w}");
        }
        for bad in [
            vec![1.0, 0.0, 2.0, 1.0],
            vec![0.0, 0.0, 0.0, 1.0],
            vec![f64::NAN, 0.0, 0.0, 1.0],
            vec![1.0, 0.0, 1.0, 1.0],
        ] {
            let mut f = bad.clone();
            assert!(!cholesky(&mut f, 2), "{bad:?}");
        }
    }

    #[test]
    fn blocks_group_the_pairs_by_their_lighter_grain() {
        let pairs = [[0, 1], [0, 2], [1, 2], [2, 3], [1, 4]];
        // Pair [2, 3] is a tie (its first grain owns it); [1, 4] is owned by 1.
        let blocks = Blocks::new(&pairs, &[1.0, 2.0, 0.5, 0.5, 3.0]);
        assert_eq!(blocks.owner, [0, 1, 2]);
        assert_eq!(blocks.start, [0, 1, 2, 5]);
        assert_eq!(blocks.order, [0, 4, 1, 2, 3]);
    }

    #[test]
    fn the_preconditioner_solves_each_block_on_its_free_pairs() {
        let (x, r, m, contacts) = patch();
        let lin = Linearised::new(&x, &r, &m, &contacts);
        let np = lin.len();
        let blocks = Blocks::new(&contacts.pairs, &m);
        let factors = Factors::new(&lin, &m, &blocks);
        assert!(blocks.owner.len() >= 4 && !factors.diagonal.iter().any(|&d| d));
        let w: Vec<f64> = contacts
            .pairs
            .iter()
            .map(|&[i, j]| 1.0 / m[i as usize] + 1.0 / m[j as usize])
            .collect();
        let free: Vec<bool> = (0..np).map(|p| p % 3 != 1).collect();
        let phi = values(np, 7);
        let mut z = Vec::new();
        precondition(&lin, &m, &blocks, &factors, &free, &phi, &mut z);
        let mut k_z = Vec::new();
        for b in 0..blocks.owner.len() {
            let members = &blocks.order[blocks.start[b] as usize..blocks.start[b + 1] as usize];
            // `K v = G (w ∘ v)`, with `v` the block's part of `z`.
            let mut v = vec![0.0; np];
            for &p in members {
                v[p as usize] = z[p as usize] * w[p as usize];
            }
            lin.apply(&v, &mut k_z);
            for &p in members {
                let p = p as usize;
                if free[p] {
                    assert!(close(k_z[p], phi[p]), "block {b}, pair {p}");
                } else {
                    assert_eq!(z[p], 0.0, "pair {p} is bound");
                }
            }
        }
        // A block round-off made indefinite falls back to `K`'s diagonal, `w`.
        let mut factors = factors;
        factors.diagonal.iter_mut().for_each(|d| *d = true);
        precondition(&lin, &m, &blocks, &factors, &free, &phi, &mut z);
        for p in 0..np {
            let want = if free[p] { phi[p] / w[p] } else { 0.0 };
            assert!(close(z[p], want), "pair {p}: {} against {want}", z[p]);
        }
    }
}
