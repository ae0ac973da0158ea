//! The implicit overlap relaxation of seed Eqs. (9)–(12), generalised from one pair to many.
//!
//! Every method moves the two grains of an overlapping pair apart along their normal, grain `i`
//! by the share `m_j / (m_i + m_j)` and grain `j` by `m_i / (m_i + m_j)` of the separation, so
//! `m_i Δx_i + m_j Δx_j = 0`: the momentum of the induced motion is conserved pair by pair (seed
//! Eq. 12). They differ in how the pairs are visited and what is remembered:
//!
//! | [`Method`] | visits | remembers |
//! |---|---|---|
//! | `Jacobi` | all pairs at once from the same positions (the seed's program) | nothing |
//! | `JacobiAveraged` | as `Jacobi`, each pair's move divided by its grains' overlapping contacts | nothing |
//! | `GaussSeidel` | pairs colour by colour, each seeing the moves before it | nothing |
//! | `Pgs` | as `GaussSeidel` | each pair's accumulated separation `μ ≥ 0` |
//! | `Multilevel` | as `Pgs`, plus rigid-cluster coarse levels ([`crate::multilevel`]) | as `Pgs` |
//! | `Apgd`, `Mprgp` | all pairs at once, on the problem linearised at the call's start ([`crate::dual`]) | as `Pgs` |
//! | `InteriorPoint` | the same problem, by sparse factorisations ([`crate::interior_point`]) | as `Pgs` |
//! | `Fire` | all pairs at once, as forces on grains that keep a damped velocity ([`crate::fire`]) | the velocities, while a call stops at its travel allowance |
//!
//! A projection that only ever pushes reaches *a* non-overlapping state, not the least-displacement
//! one: over-pushed grains stay apart. `Pgs` is projected Gauss–Seidel on the dual of
//! `min Σ m |x − x₀|²` subject to no overlap: it accumulates each pair's separation and may take
//! it back (`μ` is clamped at zero, not reset), which is Dykstra's correction of alternating
//! projections, so it converges to the least-displacement state; its test also requires that no
//! pair holding a separation is left with a gap. Its `μ` is warm-started from the last call.
//!
//! Determinism: `Jacobi` computes per-pair terms in parallel into a slot per pair, then each grain
//! gathers its own in the fixed order of its [`Incidence`] list. The coloured methods update the
//! pairs of one colour in parallel, and pairs of one colour share no grain, so no value is ever
//! written by two tasks or read while written. Every floating-point operation happens in the same
//! order on one thread or many: results are bit-identical whatever the thread count.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use crate::cancel::{Budget, Cancel};
use crate::dual;
use crate::geometry::{
    ContactList, Incidence, Pair, adopt_if_same, max_overlap, normal_and_distance,
};
use crate::math::Vector;

/// Work smaller than this many items runs on the calling thread (rayon splitting costs more).
const MIN_PARALLEL_LEN: usize = 4096;
/// The same for the pairs of one colour.
const MIN_COLOUR_LEN: usize = 2048;
/// Linearisations one relaxation of `apgd`, `mprgp` or `interior_point` may make. Each
/// re-linearisation starts where the last answer's true overlaps are second order in its
/// moves, so a handful suffice; the cap only ends one that round-off keeps above a tolerance
/// of zero.
const MAX_LINEARISATIONS: u32 = 64;

/// How the sweeps visit the pairs (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// All pairs at once, the seed's program.
    #[default]
    Jacobi,
    /// Jacobi with each grain's move averaged over its overlapping contacts.
    JacobiAveraged,
    /// Colour-by-colour pair projections; `factor > 1` is SOR.
    GaussSeidel,
    /// Projected Gauss–Seidel with accumulated, retractable separations and warm start.
    Pgs,
    /// `Pgs` on the grains plus rigid-cluster coarse levels (see [`crate::multilevel`]).
    Multilevel,
    /// Nesterov-accelerated projected gradient on the dual linearised at the call's start
    /// (experimental).
    Apgd,
    /// Projected conjugate gradients (Dostál's MPRGP) on the same dual. It scales by the
    /// masses, so the pairs that touch a massless grain go to `Pgs`, after the massive grains'
    /// own pairs are solved ([`Relaxer::relax`]).
    Mprgp,
    /// Primal–dual interior point on the same problem, each step a sparse Cholesky
    /// factorisation, finished by an exact active-set solve ([`crate::interior_point`]); leaves
    /// the pairs that touch a massless grain to `Pgs`, as `Mprgp` does.
    InteriorPoint,
    /// Damped inertial motion in pseudo-time (FIRE) pushed by the pair projections
    /// ([`crate::fire`]): for heavy overlaps; reaches a state without overlap near the
    /// least-displacement one, not that state. Leaves the pairs that touch a massless grain to
    /// `Pgs`, as `Mprgp` does.
    Fire,
}

impl Method {
    /// Every method, in declaration order (for tests and benchmarks that cover them all).
    pub const ALL: [Method; 9] = [
        Method::Jacobi,
        Method::JacobiAveraged,
        Method::GaussSeidel,
        Method::Pgs,
        Method::Multilevel,
        Method::Apgd,
        Method::Mprgp,
        Method::InteriorPoint,
        Method::Fire,
    ];
}

/// `Multilevel`: `Pgs` sweeps on the grains per cycle.
pub const MULTILEVEL_FINE_SWEEPS: u32 = 2;
/// `Multilevel`: sweeps per coarse level per cycle.
pub const MULTILEVEL_COARSE_SWEEPS: u32 = 2;
/// `Multilevel`: the finest clusters are cells of this many largest diameters.
pub const MULTILEVEL_CELL_DIAMETERS: f64 = 2.0;

/// Settings of one relaxation (one time step's implicit step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelaxParams {
    /// Stop once the largest overlap is at most this length (and, for `Pgs`, no pair holding a
    /// separation has a gap above it).
    pub tolerance: f64,
    /// Give up (and report non-convergence) after this many sweeps.
    pub max_iterations: u32,
    /// The relaxation factor `α` of the seed's program: the fraction of each overlap removed per
    /// sweep (1 removes a lone pair's overlap in one sweep); above 1, over-relaxation.
    pub factor: f64,
    /// How the sweeps visit the pairs.
    pub method: Method,
    /// `Pgs`, `Apgd` and `Mprgp`: the fraction of the kept separations applied before the first
    /// sweep (the start of `Apgd`'s and `Mprgp`'s iterations): the last step's, or for `Pgs`
    /// its last call's ([`Relaxer::relax_continued`]).
    pub warm_start: f64,
    /// `Fire` only: stop once a grain has moved this far from where the call started (what is
    /// left of the candidate list's skin criterion), reporting [`RelaxReport::outran`].
    pub travel: f64,
    /// Polled with the sweep cap: once raised, the call returns unconverged within an
    /// iteration (a sweep, an inner step or a factorisation), and its moves are to be discarded.
    pub cancel: Cancel,
}

impl RelaxParams {
    /// The seed's settings: Jacobi, `α`, no warm start.
    #[must_use]
    pub fn jacobi(tolerance: f64, max_iterations: u32, factor: f64) -> Self {
        Self {
            tolerance,
            max_iterations,
            factor,
            method: Method::Jacobi,
            warm_start: 0.0,
            travel: f64::INFINITY,
            cancel: Cancel::NEVER,
        }
    }

    /// The sweep cap and the cancellation token, as one budget.
    #[must_use]
    pub fn budget(&self) -> Budget {
        Budget {
            iterations: self.max_iterations,
            cancel: self.cancel,
        }
    }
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
    /// `Pgs`: the largest gap of a pair that still holds a separation (0 for other methods).
    pub max_held_gap: f64,
    /// Work done, in pair visits (a sweep over `P` pairs is `P`; coarse levels count their
    /// crossing pairs): the fair measure of cost between methods.
    pub pair_visits: u64,
    /// Whether the tolerance was reached within `max_iterations`.
    pub converged: bool,
    /// `Fire`: the call stopped because a grain moved farther than `RelaxParams::travel`; the
    /// caller rebuilds the candidate list and calls again, and the motion continues.
    pub outran: bool,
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

/// Sets `out` to each incidence entry's signed [`shares`] of its pair: `share_i` for the pair's
/// first grain, `−share_j` for its second, so that a gather in incidence order needs no branch
/// on the grain's side (`dx += s · (−share_j)` is `dx −= s · share_j` exactly: negation and
/// `a + (−b)` are exact).
pub(crate) fn signed_shares(
    out: &mut Vec<f64>,
    masses: &[f64],
    pairs: &[Pair],
    incidence: &Incidence,
) {
    out.clear();
    out.resize(incidence.entries.len(), 0.0);
    out.par_iter_mut()
        .zip(incidence.entries.par_iter())
        .with_min_len(MIN_PARALLEL_LEN)
        .for_each(|(s, &e)| {
            let [i, j] = pairs[(e >> 1) as usize];
            let (share_i, share_j) = shares(masses[i as usize], masses[j as usize]);
            *s = if e & 1 == 1 { share_i } else { -share_j };
        });
}

/// Each pair's move for one sweep, and each grain's signed share of it: the shares depend
/// only on the masses, so they are set once a call ([`PairMoves::set_shares`]), one per entry
/// of the incidence table, and a sweep writes only the separations (half the bytes a sweep
/// wrote when each pair held its shares, and no division per pair). The gather then reads the
/// shares in the table's order and needs no branch on the grain's side of the pair.
#[derive(Clone, Debug)]
pub(crate) struct PairMoves<V> {
    /// `α ξ n`: the full separation this sweep applies to each pair.
    pub(crate) separations: Vec<V>,
    /// Per incidence entry, the grain's [`signed_shares`] of its pair.
    shares: Vec<f64>,
}

impl<V> Default for PairMoves<V> {
    fn default() -> Self {
        Self::new()
    }
}

impl<V> PairMoves<V> {
    /// No pairs yet; the buffers grow on first use.
    pub(crate) const fn new() -> Self {
        Self {
            separations: Vec::new(),
            shares: Vec::new(),
        }
    }
}

impl<V: Vector> PairMoves<V> {
    /// Sets every incidence entry's share from the masses, which stay fixed through a call.
    pub(crate) fn set_shares(&mut self, masses: &[f64], pairs: &[Pair], incidence: &Incidence) {
        signed_shares(&mut self.shares, masses, pairs, incidence);
    }

    /// Sets every pair's move `α ξ n` from the current positions, a slot per pair; returns the
    /// largest overlap and its pair (first on ties). `Jacobi`'s sweep and `Fire`'s pushes.
    pub(crate) fn update(
        &mut self,
        positions: &[V],
        radii: &[f64],
        pairs: &[Pair],
        factor: f64,
    ) -> (f64, Option<usize>) {
        self.separations.resize(pairs.len(), V::ZERO);
        let (worst, index) = self
            .separations
            .par_iter_mut()
            .zip(pairs.par_iter())
            .enumerate()
            .with_min_len(MIN_PARALLEL_LEN)
            .map(|(p, (sep, &[i, j]))| {
                let (i, j) = (i as usize, j as usize);
                let (n, dist) = normal_and_distance(positions[i], positions[j]);
                let xi = (radii[i] + radii[j] - dist).max(0.0);
                *sep = n * (factor * xi);
                (xi, p)
            })
            .reduce(|| (0.0, usize::MAX), pick_worst);
        (worst, (worst > 0.0).then_some(index))
    }

    /// Grain `k`'s move: its shares of its pairs' moves, summed in incidence order.
    ///
    /// # Panics
    /// If the shares were not set for `incidence` ([`PairMoves::set_shares`]).
    pub(crate) fn gathered(&self, incidence: &Incidence, k: usize) -> V {
        let mut dx = V::ZERO;
        for (p, share) in incidence.of_with(k, &self.shares) {
            dx += self.separations[p] * share;
        }
        dx
    }
}

/// Vectors shared by the tasks of one colour, as [`Vector::Shared`] atomics. Pairs of one
/// colour touch disjoint grains, so relaxed loads and stores never race; the end of each
/// colour's parallel loop orders it before the next colour.
pub(crate) struct SharedVectors<V: Vector> {
    items: Vec<V::Shared>,
}

impl<V: Vector> SharedVectors<V> {
    /// `v` turned into atomics in its own allocation: `V` and `V::Shared` share size and
    /// alignment, so the collect reuses the buffer rather than holding a second copy.
    pub(crate) fn from_vec(v: Vec<V>) -> Self {
        Self {
            items: v.into_iter().map(V::to_shared).collect(),
        }
    }

    pub(crate) fn get(&self, k: usize) -> V {
        V::load_shared(&self.items[k])
    }

    pub(crate) fn set(&self, k: usize, x: V) {
        x.store_shared(&self.items[k]);
    }

    /// The vectors back, in the same allocation.
    pub(crate) fn into_vec(self) -> Vec<V> {
        self.items.into_iter().map(|s| V::load_shared(&s)).collect()
    }
}

/// The warm-start memory of a [`Relaxer`] at one moment ([`Relaxer::memory`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WarmStart {
    pairs: Arc<[Pair]>,
    mu: Vec<f64>,
}

/// Reusable buffers and the warm-start memory of the relaxation.
#[derive(Debug, Default)]
pub struct Relaxer<V> {
    moves: PairMoves<V>,
    /// `JacobiAveraged`: overlapping contacts per grain.
    counts: Vec<u32>,
    /// `Pgs`: accumulated separation of each pair, in `pairs` order.
    mu: Vec<f64>,
    /// The pairs `mu` belongs to: the contact list's own, shared, once a call has used it.
    mu_pairs: Arc<[Pair]>,
    /// `InteriorPoint`: the symbolic factorisation for the last pair list.
    factorisation: Option<crate::interior_point::Cache>,
    /// `Fire`: the motion a call stopped at its allowance leaves to the next, and buffers.
    fire: crate::fire::Fire<V>,
    /// `Mprgp`, `InteriorPoint`, `Fire`: the last list split at its massless grains.
    split: Option<Split>,
}

/// A contact list's pairs split at the grains that cannot be scaled by their mass (zero or not
/// finite: the *light* grains), for the methods that scale by it ([`Relaxer::relax`]).
///
/// A pair of a light grain and a massive one moves only the light grain (its share of the
/// massive one is `m_light / (m_light + m) = 0`), so the massive grains' pairs are a problem
/// of their own, and the pairs touching a light grain are a second problem against the massive
/// grains where the first left them. The two lists keep the grains' numbering and the source's
/// pair order.
#[derive(Debug)]
struct Split {
    /// The list that was split: kept, so its allocation cannot be reused by another list that
    /// the pointer comparison would take for it.
    source: Arc<[Pair]>,
    /// Whether each grain is light.
    light: Vec<bool>,
    /// The pairs of two massive grains.
    heavy: ContactList,
    /// Where each of `heavy`'s pairs is in `source`.
    heavy_index: Vec<u32>,
    /// The pairs touching a light grain.
    touching: ContactList,
    /// Where each of `touching`'s pairs is in `source`.
    touching_index: Vec<u32>,
}

/// Whether the mass-scaled methods cannot scale by mass `m` (see [`Split`]).
fn is_light(m: f64) -> bool {
    !(m.is_finite() && m > 0.0)
}

impl Split {
    fn new(contacts: &ContactList, masses: &[f64]) -> Self {
        let light: Vec<bool> = masses.iter().map(|&m| is_light(m)).collect();
        let (mut heavy, mut heavy_index, mut touching, mut touching_index) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (p, &[i, j]) in contacts.pairs.iter().enumerate() {
            let p = u32::try_from(p).expect("a contact list indexes its pairs by u32");
            if light[i as usize] || light[j as usize] {
                touching.push([i, j]);
                touching_index.push(p);
            } else {
                heavy.push([i, j]);
                heavy_index.push(p);
            }
        }
        let n = contacts.grains();
        Self {
            source: Arc::clone(&contacts.pairs),
            light,
            heavy: ContactList::new(n, heavy),
            heavy_index,
            touching: ContactList::new(n, touching),
            touching_index,
        }
    }

    /// Whether this is the split of `contacts` at these masses' light grains.
    fn fits(&self, contacts: &ContactList, masses: &[f64]) -> bool {
        Arc::ptr_eq(&self.source, &contacts.pairs)
            && self.light.len() == masses.len()
            && self
                .light
                .iter()
                .zip(masses)
                .all(|(&l, &m)| l == is_light(m))
    }
}

impl<V: Vector> Relaxer<V> {
    /// An empty relaxer; buffers grow on first use.
    #[must_use]
    pub fn new() -> Self {
        Self {
            moves: PairMoves::new(),
            counts: Vec::new(),
            mu: Vec::new(),
            mu_pairs: Arc::default(),
            factorisation: None,
            fire: crate::fire::Fire::new(),
            split: None,
        }
    }

    /// Forgets the warm-start memory.
    pub fn reset(&mut self) {
        self.mu.clear();
        self.mu_pairs = Arc::default();
        self.fire.stop();
        self.split = None;
    }

    /// Restores the warm-start memory (from a checkpoint): `mu[k]` belongs to `pairs[k]`.
    ///
    /// # Panics
    /// Panics if the lengths differ.
    pub fn set_separations(&mut self, pairs: Vec<Pair>, mu: Vec<f64>) {
        assert_eq!(pairs.len(), mu.len());
        self.mu_pairs = pairs.into();
        self.mu = mu;
    }

    /// The warm-start memory, to [`restore`](Self::restore) if the work that follows is
    /// abandoned (the pairs are shared, the separations copied).
    #[must_use]
    pub fn memory(&self) -> WarmStart {
        WarmStart {
            pairs: Arc::clone(&self.mu_pairs),
            mu: self.mu.clone(),
        }
    }

    /// Puts back the warm-start memory [`memory`](Self::memory) took, and forgets the motion
    /// and the split an abandoned call may have left: the next call is the one that would have
    /// followed the call `memory` was taken after.
    pub fn restore(&mut self, memory: WarmStart) {
        self.mu_pairs = memory.pairs;
        self.mu = memory.mu;
        self.fire.stop();
        self.split = None;
    }

    /// Renames the grains of the warm-start memory: grain `k` becomes `new_index[k]` (the grains
    /// were reordered). Each pair keeps its separation; the pairs are sorted again.
    ///
    /// # Panics
    /// Panics if a remembered pair names a grain `>= new_index.len()`.
    pub fn renumber(&mut self, new_index: &[u32]) {
        self.fire.stop();
        self.split = None;
        let mut renamed: Vec<(Pair, f64)> = self
            .mu_pairs
            .iter()
            .zip(&self.mu)
            .map(|(&[i, j], &m)| {
                let (a, b) = (new_index[i as usize], new_index[j as usize]);
                ([a.min(b), a.max(b)], m)
            })
            .collect();
        renamed.sort_unstable_by_key(|&(p, _)| p);
        self.mu_pairs = renamed.iter().map(|&(p, _)| p).collect();
        self.mu = renamed.into_iter().map(|(_, m)| m).collect();
    }

    /// The accumulated separations of the last `Pgs` call, in the order of its pairs.
    #[must_use]
    pub fn separations(&self) -> (&[Pair], &[f64]) {
        (&self.mu_pairs, &self.mu)
    }

    /// Relaxes `positions` in place until every pair's overlap is at most `params.tolerance`,
    /// and adds each grain's total move to `displacements`.
    ///
    /// The displacements are summed from the moves themselves, not taken as `x_end − x_start`,
    /// so the induced momentum `Σ m Δx` cancels to the round-off of the moves (~1e-16 of them)
    /// rather than of the positions. `masses` are the weights of the shares (the scene's mass
    /// weighting chooses them); `contacts` must have been built for `positions.len()` grains.
    ///
    /// `positions` and `displacements` are `Vec`s, not slices, because the coloured sweeps
    /// (`Pgs`, `GaussSeidel`, `Multilevel`) turn them into atomics for their parallel passes
    /// in their own allocations and back, rather than holding a shared copy of each; every
    /// method leaves them the same length.
    ///
    /// `Mprgp`, `InteriorPoint` and `Fire` scale by the masses. While a grain is massless (a
    /// bud born or paused at radius 0), they solve the pairs of two massive grains, and `Pgs`
    /// then solves the pairs touching a massless grain, which move only their massless grains
    /// (`Relaxer::relax_split`).
    ///
    /// # Panics
    /// Panics if the slices disagree in length with each other or with `contacts`.
    pub fn relax(
        &mut self,
        positions: &mut Vec<V>,
        displacements: &mut Vec<V>,
        radii: &[f64],
        masses: &[f64],
        contacts: &ContactList,
        params: &RelaxParams,
    ) -> RelaxReport {
        assert_eq!(positions.len(), radii.len());
        assert_eq!(positions.len(), masses.len());
        assert_eq!(positions.len(), displacements.len());
        assert_eq!(contacts.grains(), positions.len());
        match params.method {
            Method::Jacobi | Method::JacobiAveraged => {
                self.relax_jacobi(positions, displacements, radii, masses, contacts, params)
            }
            Method::GaussSeidel | Method::Pgs => {
                self.relax_coloured(positions, displacements, radii, masses, contacts, params)
            }
            Method::Mprgp | Method::InteriorPoint | Method::Fire if !dual::scalable(masses) => {
                self.relax_split(positions, displacements, radii, masses, contacts, params)
            }
            Method::Apgd | Method::Mprgp | Method::InteriorPoint => {
                // Every mass scales: the split kept for a massless grain is no longer needed.
                self.split = None;
                self.relax_dual(positions, displacements, radii, masses, contacts, params)
            }
            Method::Multilevel => {
                self.relax_multilevel(positions, displacements, radii, masses, contacts, params)
            }
            Method::Fire => {
                self.split = None;
                crate::fire::relax(
                    &mut self.fire,
                    positions,
                    displacements,
                    radii,
                    masses,
                    contacts,
                    params,
                )
            }
        }
    }

    /// Goes on with the same step's relaxation after its candidate list was rebuilt: as
    /// [`Self::relax`] with no warm start (the step's separations so far are already applied).
    /// For `Apgd`, `Mprgp` and `InteriorPoint` the separations this call finds are added to
    /// those the step's earlier calls left, carried over to the new list, so the next step's
    /// warm start is the whole step's separations, not only what was left after the rebuild
    /// (most often nothing). Their warm start is only the first guess of a problem whose
    /// answer does not depend on it. `Pgs` applies its warm start as moves before it sweeps,
    /// and a whole step's led it to answers far from the least-displacement state
    /// (`docs/performance.md`), so it keeps only this call's.
    ///
    /// # Panics
    /// As [`Self::relax`].
    pub fn relax_continued(
        &mut self,
        positions: &mut Vec<V>,
        displacements: &mut Vec<V>,
        radii: &[f64],
        masses: &[f64],
        contacts: &ContactList,
        params: &RelaxParams,
    ) -> RelaxReport {
        let params = RelaxParams {
            warm_start: 0.0,
            ..*params
        };
        let carries = matches!(
            params.method,
            Method::Apgd | Method::Mprgp | Method::InteriorPoint
        );
        if !carries {
            return self.relax(positions, displacements, radii, masses, contacts, &params);
        }
        self.remap(&contacts.pairs);
        let mut carried = self.mu.clone();
        if params.method != Method::Apgd && !dual::scalable(masses) {
            // The pairs touching a massless grain go to `Pgs` (`relax`), which keeps only this
            // call's separations.
            let split = self.take_split(contacts, masses);
            for &p in &split.touching_index {
                carried[p as usize] = 0.0;
            }
            self.split = Some(split);
        }
        let report = self.relax(positions, displacements, radii, masses, contacts, &params);
        for (m, c) in self.mu.iter_mut().zip(&carried) {
            *m += c;
        }
        report
    }

    /// The split of `contacts` at the light grains of `masses`: the kept one if it still fits,
    /// else a new one. The caller puts it back in `self.split`.
    fn take_split(&mut self, contacts: &ContactList, masses: &[f64]) -> Split {
        match self.split.take() {
            Some(split) if split.fits(contacts, masses) => split,
            _ => Split::new(contacts, masses),
        }
    }

    /// `Mprgp`, `InteriorPoint` or `Fire` on the pairs of two massive grains, then `Pgs` on the
    /// pairs touching a massless grain, against the massive grains where the first solve left
    /// them (see [`Split`]). The massive grains' answer is the one they would reach without the
    /// massless grains; the massless grains', the least-displacement one with the massive grains
    /// held, weighted equally among themselves (the shares `relaxation::shares` gives two
    /// massless grains). The second solve runs only once the first has converged, on what is
    /// left of the sweep budget; the report sums the two solves' work and measures the overlaps
    /// over every pair.
    fn relax_split(
        &mut self,
        positions: &mut Vec<V>,
        displacements: &mut Vec<V>,
        radii: &[f64],
        masses: &[f64],
        contacts: &ContactList,
        params: &RelaxParams,
    ) -> RelaxReport {
        let split = self.take_split(contacts, masses);
        self.remap(&contacts.pairs);
        let mut mu = std::mem::take(&mut self.mu);
        let pick = |mu: &[f64], index: &[u32]| -> Vec<f64> {
            index.iter().map(|&p| mu[p as usize]).collect()
        };
        // The light grains have no pair here; a unit mass keeps every scaling finite.
        let heavy_masses: Vec<f64> = masses
            .iter()
            .zip(&split.light)
            .map(|(&m, &light)| if light { 1.0 } else { m })
            .collect();
        self.mu = pick(&mu, &split.heavy_index);
        self.mu_pairs = Arc::clone(&split.heavy.pairs);
        let heavy = match params.method {
            Method::Fire => crate::fire::relax(
                &mut self.fire,
                positions,
                displacements,
                radii,
                &heavy_masses,
                &split.heavy,
                params,
            ),
            _ => self.relax_dual(
                positions,
                displacements,
                radii,
                &heavy_masses,
                &split.heavy,
                params,
            ),
        };
        for (&p, &m) in split.heavy_index.iter().zip(&self.mu) {
            mu[p as usize] = m;
        }
        let mut report = heavy;
        // (A `Fire` call that outran its allowance has not converged: the caller calls again.)
        if heavy.converged {
            self.mu = pick(&mu, &split.touching_index);
            self.mu_pairs = Arc::clone(&split.touching.pairs);
            let pgs = RelaxParams {
                method: Method::Pgs,
                max_iterations: params.max_iterations.saturating_sub(heavy.iterations),
                ..*params
            };
            let light = self.relax_coloured(
                positions,
                displacements,
                radii,
                masses,
                &split.touching,
                &pgs,
            );
            for (&p, &m) in split.touching_index.iter().zip(&self.mu) {
                mu[p as usize] = m;
            }
            report.iterations += light.iterations;
            report.pair_visits += light.pair_visits;
            report.max_held_gap = report.max_held_gap.max(light.max_held_gap);
            report.converged = light.converged;
        }
        (report.max_overlap, report.worst_pair) = max_overlap(positions, radii, &contacts.pairs);
        report.converged &= report.max_overlap <= params.tolerance;
        self.mu = mu;
        self.mu_pairs = Arc::clone(&contacts.pairs);
        self.split = Some(split);
        report
    }

    /// Sawtooth cycles: `Pgs` sweeps on the grains, then a few sweeps on each coarse level from
    /// fine to coarse, until the grains' test passes. `iterations` counts the grain sweeps.
    fn relax_multilevel(
        &mut self,
        positions: &mut Vec<V>,
        displacements: &mut Vec<V>,
        radii: &[f64],
        masses: &[f64],
        contacts: &ContactList,
        params: &RelaxParams,
    ) -> RelaxReport {
        let r_max = radii.iter().copied().fold(0.0, f64::max);
        let cell = MULTILEVEL_CELL_DIAMETERS * 2.0 * r_max;
        let mut fine = RelaxParams {
            method: Method::Pgs,
            max_iterations: MULTILEVEL_FINE_SWEEPS.min(params.max_iterations),
            ..*params
        };
        let mut report =
            self.relax_coloured(positions, displacements, radii, masses, contacts, &fine);
        if report.converged {
            return report;
        }
        let levels = crate::multilevel::build_hierarchy(positions, masses, contacts, cell);
        let mut mu: Vec<Vec<f64>> = levels.iter().map(|l| vec![0.0; l.pairs.len()]).collect();
        let mut sweeps = report.iterations;
        let mut visits = report.pair_visits;
        fine.warm_start = 0.0;
        while !report.converged && !params.budget().spent(sweeps) {
            for (level, mu) in levels.iter().zip(&mut mu) {
                visits += crate::multilevel::relax_level(
                    level,
                    positions,
                    displacements,
                    radii,
                    &contacts.pairs,
                    mu,
                    params.factor,
                    MULTILEVEL_COARSE_SWEEPS,
                );
            }
            fine.max_iterations = MULTILEVEL_FINE_SWEEPS.min(params.max_iterations - sweeps);
            report = self.relax_coloured(positions, displacements, radii, masses, contacts, &fine);
            sweeps += report.iterations;
            visits += report.pair_visits;
        }
        report.iterations = sweeps;
        report.pair_visits = visits;
        report
    }

    fn relax_jacobi(
        &mut self,
        positions: &mut [V],
        displacements: &mut [V],
        radii: &[f64],
        masses: &[f64],
        contacts: &ContactList,
        params: &RelaxParams,
    ) -> RelaxReport {
        let pairs = &contacts.pairs[..];
        let averaged = params.method == Method::JacobiAveraged;
        let mut iterations = 0;
        self.moves.set_shares(masses, pairs, contacts.incidence());
        loop {
            let (worst, worst_index) = self.moves.update(positions, radii, pairs, params.factor);
            let worst_pair = worst_index.map(|p| pairs[p]);
            if worst <= params.tolerance || params.budget().spent(iterations) {
                return RelaxReport {
                    iterations,
                    max_overlap: worst,
                    worst_pair,
                    max_held_gap: 0.0,
                    pair_visits: u64::from(iterations) * pairs.len() as u64,
                    converged: worst <= params.tolerance,
                    outran: false,
                };
            }
            self.apply(positions, displacements, contacts, averaged);
            iterations += 1;
        }
    }

    /// Moves every grain by the sum of its pairs' shares, gathered in incidence order. If
    /// `averaged`, each pair's separation is divided by the larger overlapping-contact count of
    /// its two grains: both grains of a pair scale alike, so momentum stays conserved (dividing
    /// each grain's sum by its own count would not).
    fn apply(
        &mut self,
        positions: &mut [V],
        displacements: &mut [V],
        contacts: &ContactList,
        averaged: bool,
    ) {
        let (pairs, incidence) = (&contacts.pairs[..], contacts.incidence());
        if averaged {
            let moves = &self.moves;
            self.counts.clear();
            self.counts.resize(positions.len(), 0);
            self.counts
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_PARALLEL_LEN)
                .for_each(|(k, c)| {
                    *c = incidence
                        .of(k)
                        .filter(|(p, _)| moves.separations[*p as usize] != V::ZERO)
                        .count() as u32;
                });
            let counts = &self.counts;
            self.moves
                .separations
                .par_iter_mut()
                .zip(pairs.par_iter())
                .with_min_len(MIN_PARALLEL_LEN)
                .for_each(|(sep, &[i, j])| {
                    let c = counts[i as usize].max(counts[j as usize]).max(1);
                    *sep = *sep * (1.0 / f64::from(c));
                });
        }
        let moves = &self.moves;
        positions
            .par_iter_mut()
            .zip(displacements.par_iter_mut())
            .enumerate()
            .with_min_len(MIN_PARALLEL_LEN)
            .for_each(|(k, (x, d))| {
                let dx = moves.gathered(incidence, k);
                *x += dx;
                *d += dx;
            });
    }

    /// `Apgd` and `Mprgp`: solve the problem linearised at the current positions (see
    /// [`crate::dual`]), apply the answer, and re-linearise while the true overlaps are above the
    /// tolerance. `iterations` counts inner steps over all linearisations.
    fn relax_dual(
        &mut self,
        positions: &mut [V],
        displacements: &mut [V],
        radii: &[f64],
        masses: &[f64],
        contacts: &ContactList,
        params: &RelaxParams,
    ) -> RelaxReport {
        self.remap(&contacts.pairs);
        let pairs = &contacts.pairs[..];
        let np = pairs.len();
        let mut iterations = 0u32;
        let mut visits = 0u64;
        // This step's separations: none applied yet; the last step's are the first guess.
        let mut applied = vec![0.0; np];
        let mut mu: Vec<f64> = self
            .mu
            .iter()
            .map(|m| m * params.warm_start.max(0.0))
            .collect();
        let mut method = params.method;
        let mut linearisations = 0u32;
        loop {
            linearisations += 1;
            let lin = dual::Linearised::new(positions, radii, masses, contacts);
            let budget = params.budget().with(params.max_iterations - iterations);
            let solve = match method {
                Method::Mprgp => {
                    dual::solve_mprgp(&lin, masses, &applied, &mut mu, params.tolerance, budget)
                }
                Method::InteriorPoint => crate::interior_point::solve(
                    &lin,
                    masses,
                    &applied,
                    &mut mu,
                    params.tolerance,
                    budget,
                    &mut self.factorisation,
                ),
                _ => dual::solve_apgd(&lin, &applied, &mut mu, params.tolerance, budget),
            };
            iterations += solve.iterations;
            visits += solve.products * np as u64;
            if method == Method::InteriorPoint
                && !solve.converged
                && !params.budget().spent(iterations)
            {
                // An interior-point solve that stopped short is not applied: the same
                // linearisation goes to `apgd`, warm-started from its answer, and so does the rest
                // of this relaxation (an answer applied short of convergence was seen to leave
                // every later interior-point solve stalled at its cap).
                method = Method::Apgd;
                continue;
            }
            let delta: Vec<f64> = mu.iter().zip(&applied).map(|(a, b)| a - b).collect();
            let dx = lin.moves(&delta);
            for k in 0..positions.len() {
                positions[k] += dx[k];
                displacements[k] += dx[k];
            }
            applied.clone_from(&mu);
            self.mu.clone_from(&mu);
            // The true (nonlinear) overlaps: re-linearise if the linear answer is not enough.
            let (worst, worst_pair) = max_overlap(positions, radii, pairs);
            let converged = solve.converged && worst <= params.tolerance;
            // The cap on linearisations ends a relaxation whose solves cost no iterations
            // (an interior-point solve that its warm start finishes) and whose true overlaps
            // stay above a tolerance of zero by round-off.
            if converged
                || params.budget().spent(iterations)
                || linearisations >= MAX_LINEARISATIONS
            {
                return RelaxReport {
                    iterations,
                    max_overlap: worst,
                    worst_pair,
                    max_held_gap: solve.max_held_gap,
                    pair_visits: visits,
                    converged,
                    outran: false,
                };
            }
        }
    }

    /// Carries the accumulated separations over to a new pair list (pairs present in both keep
    /// theirs, new pairs start at zero), and shares the list's pairs rather than copying them.
    /// Both lists are sorted.
    fn remap(&mut self, pairs: &Arc<[Pair]>) {
        if adopt_if_same(&mut self.mu_pairs, pairs) {
            return;
        }
        let mut mu = vec![0.0; pairs.len()];
        let mut k = 0;
        for (p, pair) in pairs.iter().enumerate() {
            while k < self.mu_pairs.len() && self.mu_pairs[k] < *pair {
                k += 1;
            }
            if k < self.mu_pairs.len() && self.mu_pairs[k] == *pair {
                mu[p] = self.mu[k];
            }
        }
        self.mu = mu;
        self.mu_pairs = Arc::clone(pairs);
    }

    fn relax_coloured(
        &mut self,
        positions: &mut Vec<V>,
        displacements: &mut Vec<V>,
        radii: &[f64],
        masses: &[f64],
        contacts: &ContactList,
        params: &RelaxParams,
    ) -> RelaxReport {
        let pairs = &contacts.pairs[..];
        let retract = params.method == Method::Pgs;
        if retract {
            self.remap(&contacts.pairs);
        } else {
            self.mu.clear();
            self.mu.resize(pairs.len(), 0.0);
        }
        // In place: `V` and `V::Shared`, `f64` and `AtomicU64` share size and alignment, so
        // these collects reuse the allocations rather than holding a second copy of every
        // grain's position and displacement and of every pair's separation.
        let x = SharedVectors::from_vec(std::mem::take(positions));
        let d = SharedVectors::from_vec(std::mem::take(displacements));
        let mu: Vec<AtomicU64> = std::mem::take(&mut self.mu)
            .into_iter()
            .map(|m| AtomicU64::new(m.to_bits()))
            .collect();
        let omega = params.factor;

        // One pass over the colours; `target(μ, c)` gives a pair's new accumulated separation
        // from its old one and its current gap `c` (negative: overlap).
        let pass = |target: &(dyn Fn(f64, f64) -> f64 + Sync)| {
            for colour in contacts.colours() {
                colour
                    .par_iter()
                    .with_min_len(MIN_COLOUR_LEN)
                    .for_each(|&p| {
                        let p = p as usize;
                        let [i, j] = pairs[p];
                        let (i, j) = (i as usize, j as usize);
                        let (xi, xj): (V, V) = (x.get(i), x.get(j));
                        let (n, dist) = normal_and_distance(xi, xj);
                        let gap = dist - radii[i] - radii[j];
                        let old = f64::from_bits(mu[p].load(Ordering::Relaxed));
                        let new = target(old, gap);
                        let delta = new - old;
                        if delta != 0.0 {
                            separate(&x, &d, [i, j], [xi, xj], n, delta, masses);
                        }
                        mu[p].store(new.to_bits(), Ordering::Relaxed);
                    });
            }
        };
        // Warm start: re-apply a fraction of the last separations along the current normals,
        // colour by colour; the sweeps may take all of it back.
        if retract {
            let beta = params.warm_start.max(0.0);
            for colour in contacts.colours() {
                colour
                    .par_iter()
                    .with_min_len(MIN_COLOUR_LEN)
                    .for_each(|&p| {
                        let p = p as usize;
                        let start = beta * f64::from_bits(mu[p].load(Ordering::Relaxed));
                        if start > 0.0 {
                            let [i, j] = pairs[p];
                            let (i, j) = (i as usize, j as usize);
                            let (xi, xj): (V, V) = (x.get(i), x.get(j));
                            let (n, _) = normal_and_distance(xi, xj);
                            separate(&x, &d, [i, j], [xi, xj], n, start, masses);
                        }
                        mu[p].store(start.max(0.0).to_bits(), Ordering::Relaxed);
                    });
            }
        }
        let sweep = |old: f64, gap: f64| {
            if retract {
                (old - omega * gap).max(0.0)
            } else if gap < 0.0 {
                old - omega * gap
            } else {
                old
            }
        };
        let mut iterations = 0;
        let report = loop {
            let (worst, worst_index, held) = measure_coloured::<V>(&x, &mu, radii, pairs, retract);
            let done = worst <= params.tolerance && held <= params.tolerance;
            if done || params.budget().spent(iterations) {
                break RelaxReport {
                    iterations,
                    max_overlap: worst,
                    worst_pair: worst_index.map(|p| pairs[p]),
                    max_held_gap: held,
                    pair_visits: u64::from(iterations) * pairs.len() as u64,
                    converged: done,
                    outran: false,
                };
            }
            pass(&sweep);
            iterations += 1;
        };
        *positions = x.into_vec();
        *displacements = d.into_vec();
        if retract {
            self.mu = mu
                .into_iter()
                .map(|m| f64::from_bits(m.into_inner()))
                .collect();
        }
        report
    }
}

/// Moves grains `i` and `j` (now at `xs`) apart along `n` by `amount`, each by its mass share,
/// and adds the moves to their displacements. Only the task owning the pair's colour calls it.
fn separate<V: Vector>(
    x: &SharedVectors<V>,
    d: &SharedVectors<V>,
    [i, j]: [usize; 2],
    [xi, xj]: [V; 2],
    n: V,
    amount: f64,
    masses: &[f64],
) {
    let (si, sj) = shares(masses[i], masses[j]);
    let (di, dj) = (n * (amount * si), n * (amount * sj));
    x.set(i, xi + di);
    x.set(j, xj - dj);
    d.set(i, d.get(i) + di);
    d.set(j, d.get(j) - dj);
}

/// Largest overlap (with its pair) and, if `held`, the largest gap of a pair holding a
/// separation.
fn measure_coloured<V: Vector>(
    x: &SharedVectors<V>,
    mu: &[AtomicU64],
    radii: &[f64],
    pairs: &[Pair],
    held: bool,
) -> (f64, Option<usize>, f64) {
    let (worst, index, gap) = pairs
        .par_iter()
        .enumerate()
        .with_min_len(MIN_PARALLEL_LEN)
        .map(|(p, &[i, j])| {
            let (i, j) = (i as usize, j as usize);
            let dist = (x.get(i) - x.get(j)).length();
            let c = dist - radii[i] - radii[j];
            let holds = held && f64::from_bits(mu[p].load(Ordering::Relaxed)) > 0.0;
            ((-c).max(0.0), p, if holds { c.max(0.0) } else { 0.0 })
        })
        .reduce(
            || (0.0, usize::MAX, 0.0),
            |a, b| {
                let (w, i) = pick_worst((a.0, a.1), (b.0, b.1));
                (w, i, a.2.max(b.2))
            },
        );
    (worst, (worst > 0.0).then_some(index), gap)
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

/// `√(Σ m |a − b|² / Σ m)`: the distance between two states in the relaxation's own metric (0
/// without mass). A light grain counts little, as it does in the objective: a newborn bud costs
/// almost nothing to move, so answers within the tolerance may place it far apart.
#[must_use]
pub fn mass_weighted_rms_distance<V: Vector>(masses: &[f64], a: &[V], b: &[V]) -> f64 {
    let (num, den) = a
        .iter()
        .zip(b)
        .zip(masses)
        .fold((0.0, 0.0), |(n, d), ((a, b), m)| {
            (n + m * (*a - *b).dot(*a - *b), d + m)
        });
    if den > 0.0 { (num / den).sqrt() } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::overlap;
    use crate::math::{DVec2, DVec3, ball_mass};

    fn params(factor: f64) -> RelaxParams {
        RelaxParams::jacobi(1e-12, 10_000, factor)
    }

    fn relax_all<V: Vector>(x: &mut [V], r: &[f64], m: &[f64], p: &RelaxParams) -> RelaxReport {
        let contacts = ContactList::all_pairs(x.len());
        let mut d = vec![V::ZERO; x.len()];
        let x0 = x.to_vec();
        let mut y = x.to_vec();
        let report = Relaxer::new().relax(&mut y, &mut d, r, m, &contacts, p);
        x.copy_from_slice(&y);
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
        let mut y = x0.to_vec();
        let mut d = vec![DVec2::ZERO; 2];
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
    fn every_sweep_separates_a_lone_pair_outward_in_one_go() {
        // Radii 1 and 0.5 at distance 1: the small disc, a quarter of the mass, moves out by
        // 0.4 and the large one by 0.1, whichever way the sweep visits the pair.
        for method in [
            Method::Jacobi,
            Method::JacobiAveraged,
            Method::GaussSeidel,
            Method::Pgs,
            Method::Multilevel,
        ] {
            let mut x = [DVec2::ZERO, DVec2::new(1.0, 0.0)];
            let p = RelaxParams {
                method,
                ..params(1.0)
            };
            let rep = relax_all(&mut x, &[1.0, 0.5], &[4.0, 1.0], &p);
            assert!(rep.converged && rep.iterations == 1, "{method:?}: {rep:?}");
            assert!((x[0].x + 0.1).abs() < 1e-15, "{method:?}: {x:?}");
            assert!((x[1].x - 1.4).abs() < 1e-15, "{method:?}: {x:?}");
        }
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
    fn shares_are_the_other_grains_mass_fraction() {
        assert_eq!(shares(1.0, 3.0), (0.75, 0.25));
        assert_eq!(shares(2.0, 0.0), (0.0, 1.0));
        // Two massless grains share equally (not 0/0).
        assert_eq!(shares(0.0, 0.0), (0.5, 0.5));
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
        let p = RelaxParams::jacobi(1e-12, 2, 0.1);
        let rep = relax_all(&mut x, &r, &m, &p);
        assert!(!rep.converged);
        assert_eq!(rep.iterations, 2);
        assert!(rep.max_overlap > 1e-12);
        assert!(rep.worst_pair.is_some());
    }

    #[test]
    fn the_worst_pair_is_the_largest_overlap_first_in_pair_order() {
        // Discs 0-1 and 1-2 overlap by 0.5, 2-3 by `last`; no sweep is allowed, so the report
        // is the measurement of the start.
        for method in [Method::Jacobi, Method::Pgs, Method::GaussSeidel] {
            for (last, worst, pair) in [(0.25, 0.5, [0, 1]), (0.75, 0.75, [2, 3])] {
                let mut x = vec![
                    DVec2::ZERO,
                    DVec2::new(1.5, 0.0),
                    DVec2::new(3.0, 0.0),
                    DVec2::new(5.0 - last, 0.0),
                ];
                let p = RelaxParams {
                    method,
                    ..RelaxParams::jacobi(1e-12, 0, 1.0)
                };
                let rep = relax_all(&mut x, &[1.0; 4], &[1.0; 4], &p);
                assert!(!rep.converged && rep.iterations == 0, "{method:?}");
                assert_eq!(rep.max_overlap, worst, "{method:?}");
                assert_eq!(rep.worst_pair, Some(pair), "{method:?}");
                assert_eq!(rep.max_held_gap, 0.0);
            }
            // Nothing overlaps: no worst pair.
            let mut x = vec![DVec2::ZERO, DVec2::new(2.5, 0.0)];
            let p = RelaxParams {
                method,
                ..RelaxParams::jacobi(1e-12, 0, 1.0)
            };
            let rep = relax_all(&mut x, &[1.0; 2], &[1.0; 2], &p);
            assert!(rep.converged && rep.worst_pair.is_none() && rep.max_overlap == 0.0);
        }
    }

    #[test]
    fn pgs_reports_the_gap_of_a_pair_holding_a_separation() {
        // One sweep at 1.5 separates an overlap of 0.5 by 0.75: a gap of 0.25 held open.
        // `Pgs` reports it (and is not done); `GaussSeidel`, which cannot take it back, does not.
        for (method, held) in [(Method::Pgs, 0.25), (Method::GaussSeidel, 0.0)] {
            let mut x = vec![DVec2::ZERO, DVec2::new(1.5, 0.0)];
            let p = RelaxParams {
                method,
                ..RelaxParams::jacobi(1e-12, 1, 1.5)
            };
            let rep = relax_all(&mut x, &[1.0; 2], &[1.0; 2], &p);
            assert_eq!(rep.iterations, 1);
            assert_eq!(rep.max_overlap, 0.0, "{method:?}");
            assert!(
                (rep.max_held_gap - held).abs() < 1e-15,
                "{method:?}: {rep:?}"
            );
            assert_eq!(rep.converged, method == Method::GaussSeidel, "{method:?}");
        }
    }

    #[test]
    fn methods_that_scale_by_mass_leave_a_massless_grains_pairs_to_pgs() {
        // The chain with a massless last disc, over-relaxed. The massless disc moves no other,
        // so the first two reach what they reach without it, bit for bit (their pair's
        // separation too), and `Pgs` then pushes the massless disc out to touch. Except for
        // `Fire` (whose inertia overshoots), that is −0.25, 1.75, 3.75, as `Pgs` on the whole
        // chain has it.
        let r = [1.0; 3];
        let x0 = [DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(3.0, 0.0)];
        let run = |method, m: &[f64]| {
            let n = m.len();
            let (mut x, mut d) = (x0[..n].to_vec(), vec![DVec2::ZERO; n]);
            let p = RelaxParams {
                method,
                ..RelaxParams::jacobi(1e-12, 10_000, 1.5)
            };
            let mut relaxer = Relaxer::new();
            let list = ContactList::all_pairs(n);
            let rep = relaxer.relax(&mut x, &mut d, &r[..n], m, &list, &p);
            let (pairs, mu) = relaxer.separations();
            if method != Method::Fire || n == 3 {
                assert_eq!(
                    pairs,
                    &list.pairs[..],
                    "{method:?}: the whole list's separations"
                );
            }
            (x, d, rep, mu.to_vec())
        };
        for method in [
            Method::Pgs,
            Method::Mprgp,
            Method::InteriorPoint,
            Method::Fire,
        ] {
            let (x, d, rep, mu) = run(method, &[1.0, 1.0, 0.0]);
            assert!(
                rep.converged && rep.max_overlap <= 1e-12,
                "{method:?}: {rep:?}"
            );
            assert!((x[2].x - x[1].x - 2.0).abs() < 1e-11, "{method:?}: {x:?}");
            assert_eq!((d[0] + d[1]).length(), 0.0, "{method:?}: momentum");
            if method != Method::Fire {
                for (k, want) in [-0.25, 1.75, 3.75].into_iter().enumerate() {
                    assert!((x[k].x - want).abs() < 1e-11, "{method:?}: {x:?}");
                }
            }
            if method == Method::Pgs {
                continue;
            }
            let (x2, d2, rep2, mu2) = run(method, &[1.0, 1.0]);
            assert_eq!((&x[..2], &d[..2]), (&x2[..], &d2[..]), "{method:?}");
            if method != Method::Fire {
                assert_eq!(mu[0], mu2[0], "{method:?}: pair (0, 1)");
            }
            // The massless disc's pairs took sweeps of their own.
            assert!(rep.iterations > rep2.iterations, "{method:?}: {rep:?}");
        }
    }

    #[test]
    fn massless_grains_alone_are_left_wholly_to_pgs() {
        // Two massless discs overlapping by 0.5 share it equally, and a massive disc apart
        // from them has no pair to solve: each method gives `Pgs`'s answer, bit for bit, with
        // its sweeps and work.
        let (r, m) = ([1.0; 3], [0.0, 0.0, 1.0]);
        let x0 = vec![DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(10.0, 0.0)];
        let run = |method| {
            let (mut x, mut d) = (x0.clone(), vec![DVec2::ZERO; 3]);
            let p = RelaxParams {
                method,
                ..RelaxParams::jacobi(1e-12, 10_000, 1.5)
            };
            let rep = Relaxer::new().relax(&mut x, &mut d, &r, &m, &ContactList::all_pairs(3), &p);
            (x, d, rep)
        };
        let pgs = run(Method::Pgs);
        assert!(pgs.2.converged && pgs.2.iterations > 1, "{:?}", pgs.2);
        assert!((pgs.0[0].x + 0.25).abs() < 1e-11 && (pgs.0[1].x - 1.75).abs() < 1e-11);
        for method in [Method::Mprgp, Method::InteriorPoint, Method::Fire] {
            assert_eq!(run(method), pgs, "{method:?}");
        }
    }

    #[test]
    fn a_kept_split_is_reused_while_its_list_and_massless_grains_stay() {
        // The interior point keeps its symbolic factorisation for the pairs it was given, so a
        // split rebuilt on every call would cost one a call.
        let r = [1.0; 3];
        let x0 = vec![DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(3.0, 0.0)];
        let list = ContactList::all_pairs(3);
        let p = RelaxParams {
            method: Method::InteriorPoint,
            ..RelaxParams::jacobi(1e-12, 10_000, 1.0)
        };
        let mut relaxer = Relaxer::new();
        let mut heavy = Vec::new();
        for m in [[1.0, 1.0, 0.0], [2.0, 1.0, 0.0], [0.0, 2.0, 1.0]] {
            let (mut x, mut d) = (x0.clone(), vec![DVec2::ZERO; 3]);
            assert!(relaxer.relax(&mut x, &mut d, &r, &m, &list, &p).converged);
            let split = relaxer
                .split
                .as_ref()
                .expect("a massless grain splits the list");
            heavy.push(Arc::clone(&split.heavy.pairs));
        }
        // New masses, the same massless grain: the same split. Another massless grain: another.
        assert!(Arc::ptr_eq(&heavy[0], &heavy[1]));
        assert!(!Arc::ptr_eq(&heavy[1], &heavy[2]));
        assert_eq!(&heavy[2][..], &[[1, 2]]);
        // Every mass positive: the split is dropped.
        let (mut x, mut d) = (x0, vec![DVec2::ZERO; 3]);
        relaxer.relax(&mut x, &mut d, &r, &[1.0; 3], &list, &p);
        assert!(relaxer.split.is_none());
    }

    #[test]
    fn a_split_relaxation_left_holding_a_gap_has_not_converged() {
        // The chain with a massless last disc, over-relaxed, and a budget one sweep more than
        // the massive pair needs: `Pgs`'s one sweep pushes the massless disc 1.5 times its
        // overlap of 0.75 out, so nothing overlaps, but its pair holds a separation across a
        // gap of 0.375.
        let r = [1.0; 3];
        let x0 = [DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(3.0, 0.0)];
        for method in [Method::Mprgp, Method::InteriorPoint] {
            let run = |m: &[f64], budget| {
                let n = m.len();
                let (mut x, mut d) = (x0[..n].to_vec(), vec![DVec2::ZERO; n]);
                let p = RelaxParams {
                    method,
                    ..RelaxParams::jacobi(1e-12, budget, 1.5)
                };
                let list = ContactList::all_pairs(n);
                Relaxer::new().relax(&mut x, &mut d, &r[..n], m, &list, &p)
            };
            let massive = run(&[1.0, 1.0], 10_000);
            assert!(massive.converged);
            let rep = run(&[1.0, 1.0, 0.0], massive.iterations + 1);
            assert_eq!(rep.iterations, massive.iterations + 1, "{method:?}");
            assert!(rep.max_overlap <= 1e-12, "{method:?}: {rep:?}");
            assert!(
                (rep.max_held_gap - 0.375).abs() < 1e-9,
                "{method:?}: {rep:?}"
            );
            assert!(!rep.converged, "{method:?}: {rep:?}");
        }
    }

    #[test]
    fn a_kept_split_follows_the_grains_that_are_massless() {
        // One relaxer and one list; the massless disc moves from the end of the chain to its
        // start. The second call must split at the new massless disc, as a fresh relaxer does.
        let r = [1.0; 3];
        let x0 = vec![DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(3.0, 0.0)];
        let list = ContactList::all_pairs(3);
        for method in [Method::Mprgp, Method::InteriorPoint, Method::Fire] {
            let p = RelaxParams {
                method,
                ..RelaxParams::jacobi(1e-12, 10_000, 1.0)
            };
            let call = |relaxer: &mut Relaxer<DVec2>, m: &[f64]| {
                let (mut x, mut d) = (x0.clone(), vec![DVec2::ZERO; 3]);
                let rep = relaxer.relax(&mut x, &mut d, &r, m, &list, &p);
                (x, d, rep)
            };
            let mut kept = Relaxer::new();
            call(&mut kept, &[1.0, 1.0, 0.0]);
            let moved = call(&mut kept, &[0.0, 1.0, 1.0]);
            assert!(moved.2.converged, "{method:?}: {:?}", moved.2);
            assert_eq!(
                moved,
                call(&mut Relaxer::new(), &[0.0, 1.0, 1.0]),
                "{method:?}"
            );
        }
    }

    #[test]
    fn a_continued_pgs_call_applies_no_warm_start() {
        // Once settled, a continued call has nothing to do; a fresh call with the same warm
        // start re-applies the separations and must sweep to take them back.
        let (r, m) = ([1.0; 2], [1.0; 2]);
        let list = ContactList::all_pairs(2);
        let p = RelaxParams {
            method: Method::Pgs,
            warm_start: 1.0,
            ..RelaxParams::jacobi(1e-12, 100, 1.0)
        };
        let settle = || {
            let mut relaxer = Relaxer::new();
            let (mut x, mut d) = (
                vec![DVec2::ZERO, DVec2::new(1.5, 0.0)],
                vec![DVec2::ZERO; 2],
            );
            assert!(relaxer.relax(&mut x, &mut d, &r, &m, &list, &p).converged);
            (relaxer, x, d)
        };
        let (mut relaxer, mut x, mut d) = settle();
        let settled = x.clone();
        let rep = relaxer.relax_continued(&mut x, &mut d, &r, &m, &list, &p);
        assert_eq!((rep.iterations, &x), (0, &settled));
        let (mut relaxer, mut x, mut d) = settle();
        let rep = relaxer.relax(&mut x, &mut d, &r, &m, &list, &p);
        assert!(rep.converged && rep.iterations > 0, "{rep:?}");
    }

    #[test]
    fn the_dual_methods_and_multilevel_keep_to_their_sweep_budget() {
        let (x0, r, m) = super::parity::cluster(100);
        // Then with every seventh grain massless, whose pairs the mass-scaled methods leave to
        // `Pgs`: the two solves share the budget.
        let mut light = m.clone();
        for k in (0..light.len()).step_by(7) {
            light[k] = 0.0;
        }
        let list = ContactList::new(x0.len(), crate::geometry::grid_pairs(&x0, &r, 1.0));
        let cases = [
            (Method::Apgd, &m),
            (Method::Mprgp, &m),
            (Method::InteriorPoint, &m),
            (Method::Multilevel, &m),
            (Method::Mprgp, &light),
            (Method::InteriorPoint, &light),
        ];
        for (method, m) in cases {
            let split = m == &light;
            for budget in [1, 2, 3, 5, 8, 13, 21, 34, 55, 89, 144] {
                let (mut x, mut d) = (x0.clone(), vec![DVec2::ZERO; x0.len()]);
                let p = RelaxParams {
                    method,
                    ..RelaxParams::jacobi(1e-9, budget, 1.0)
                };
                let rep = Relaxer::new().relax(&mut x, &mut d, &r, m, &list, &p);
                assert!(
                    rep.iterations <= budget,
                    "{method:?}, split {split}: {rep:?} over {budget}"
                );
                assert!(
                    rep.converged || rep.iterations == budget,
                    "{method:?}: stopped at {} of {budget}",
                    rep.iterations
                );
                // The dual methods' work is whole passes over the pairs, at least one an
                // iteration.
                if method != Method::Multilevel && !split {
                    let np = list.pairs.len() as u64;
                    assert_eq!(rep.pair_visits % np, 0, "{method:?}");
                    assert!(rep.pair_visits >= np * u64::from(rep.iterations.max(1)));
                }
            }
        }
    }

    #[test]
    fn a_zero_warm_start_ignores_the_last_steps_separations() {
        // A relaxer that has solved a cluster and then meets it again, one disc moved, with no
        // warm start does exactly what a new one does.
        let (x0, r, m) = super::parity::cluster(100);
        let list = ContactList::new(x0.len(), crate::geometry::grid_pairs(&x0, &r, 1.0));
        for method in [Method::Apgd, Method::Mprgp, Method::InteriorPoint] {
            let p = RelaxParams {
                method,
                ..RelaxParams::jacobi(1e-9, 100_000, 1.0)
            };
            let mut second = x0.clone();
            second[99] += DVec2::new(0.1, 0.0);
            let mut used = Relaxer::new();
            let (mut x, mut d) = (x0.clone(), vec![DVec2::ZERO; x0.len()]);
            assert!(used.relax(&mut x, &mut d, &r, &m, &list, &p).converged);
            assert!(used.separations().1.iter().any(|&mu| mu > 0.0));
            let (mut a, mut b) = (second.clone(), second);
            let mut e = vec![DVec2::ZERO; x0.len()];
            let rep_used = used.relax(&mut a, &mut e, &r, &m, &list, &p);
            let mut f = vec![DVec2::ZERO; x0.len()];
            let rep_new = Relaxer::new().relax(&mut b, &mut f, &r, &m, &list, &p);
            assert_eq!(rep_used, rep_new, "{method:?}");
            assert_eq!(a, b, "{method:?}");
        }
    }

    fn chain(method: Method, factor: f64) -> (Vec<DVec2>, RelaxReport) {
        // Three equal discs in a row, each neighbour pair overlapping by 0.5.
        let mut x = vec![DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(3.0, 0.0)];
        let p = RelaxParams {
            method,
            ..RelaxParams::jacobi(1e-12, 10_000, factor)
        };
        let rep = relax_all(&mut x, &[1.0; 3], &[1.0; 3], &p);
        (x, rep)
    }

    #[test]
    fn averaging_divides_each_pairs_move_by_its_grains_larger_contact_count() {
        // The chain's middle disc has two overlapping contacts, so with averaging each pair's
        // move is halved: both overlaps shrink by a factor 3/4 a sweep instead of 1/2, and `0.5 q^k <= 1e-12` takes 39 sweeps for q = 1/2 and 94 for q = 3/4. The
        // middle disc never moves; the outer ones end 0.5 out either way.
        for (method, sweeps) in [(Method::Jacobi, 39), (Method::JacobiAveraged, 94)] {
            let (x, rep) = chain(method, 1.0);
            assert!(rep.converged, "{method:?}");
            assert_eq!(rep.iterations, sweeps, "{method:?}");
            assert_eq!(rep.pair_visits, u64::from(sweeps) * 3, "{method:?}");
            assert_eq!(x[1], DVec2::new(1.5, 0.0), "{method:?}");
            assert!((x[0].x + 0.5).abs() < 1e-11 && (x[2].x - 3.5).abs() < 1e-11);
        }
        // A lone overlapping pair has counts of one: averaging changes nothing.
        let (r, m) = ([1.0, 0.5], [2.0, 1.0]);
        let x0 = [DVec2::ZERO, DVec2::new(1.0, 0.0)];
        let (mut a, mut b) = (x0, x0);
        relax_all(&mut a, &r, &m, &params(1.0));
        let averaged = RelaxParams {
            method: Method::JacobiAveraged,
            ..params(1.0)
        };
        let rep = relax_all(&mut b, &r, &m, &averaged);
        assert_eq!((a, rep.iterations), (b, 1));
    }

    #[test]
    fn pgs_reaches_the_least_displacement_state_even_over_relaxed() {
        // min sum |dx|^2 with no overlap: the middle disc stays, the outer ones move out by 0.5.
        let expected = [-0.5, 1.5, 3.5];
        for factor in [1.0, 1.5] {
            let (x, rep) = chain(Method::Pgs, factor);
            assert!(rep.converged && rep.max_held_gap <= 1e-12, "{rep:?}");
            assert!(rep.iterations > 2, "{rep:?}");
            assert_eq!(
                rep.pair_visits,
                u64::from(rep.iterations) * 3,
                "all pairs a sweep"
            );
            for k in 0..3 {
                assert!(
                    (x[k].x - expected[k]).abs() < 1e-11,
                    "factor {factor}: {x:?}"
                );
            }
        }
    }

    #[test]
    fn push_only_projections_over_relaxed_leave_gaps() {
        // SOR on pure pushes overshoots and can never pull the grains back together: it ends
        // non-overlapping but spread wider than the least-displacement state.
        let (x, rep) = chain(Method::GaussSeidel, 1.9);
        assert!(rep.converged);
        let spread = x[2].x - x[0].x;
        assert!(spread > 4.0 + 1e-3, "spread {spread}: no gap left?");
        let (x, _) = chain(Method::Pgs, 1.9);
        assert!((x[2].x - x[0].x - 4.0).abs() < 1e-11);
    }

    #[test]
    fn renumbering_keeps_each_separation_with_its_pair() {
        let mut relaxer = Relaxer::<DVec2>::new();
        relaxer.set_separations(vec![[0, 1], [0, 2], [1, 2]], vec![0.1, 0.2, 0.3]);
        // Grain 0 becomes 2, 1 becomes 0, 2 becomes 1.
        relaxer.renumber(&[2, 0, 1]);
        let (pairs, mu) = relaxer.separations();
        assert_eq!(pairs, &[[0, 1], [0, 2], [1, 2]]);
        // [0, 1] → [0, 2], [0, 2] → [1, 2], [1, 2] → [0, 1], then sorted.
        assert_eq!(mu, &[0.3, 0.1, 0.2]);
    }

    #[test]
    fn a_new_list_keeps_the_separations_of_the_pairs_it_keeps() {
        let mut relaxer = Relaxer::<DVec2>::new();
        relaxer.set_separations(
            vec![[0, 1], [0, 2], [1, 2], [2, 5]],
            vec![0.1, 0.2, 0.3, 0.4],
        );
        let list: Arc<[Pair]> = vec![[0, 2], [1, 2], [1, 3], [2, 5], [4, 5]].into();
        relaxer.remap(&list);
        let (pairs, mu) = relaxer.separations();
        assert_eq!(pairs, &list[..]);
        assert_eq!(mu, &[0.2, 0.3, 0.0, 0.4, 0.0]);
    }

    #[test]
    fn a_pgs_warm_start_from_the_same_problem_lands_on_its_answer() {
        // The chain solved once; from the same start again, the full warm start applies the
        // separations found and lands on the least-displacement state with no sweep.
        let x0 = vec![DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(3.0, 0.0)];
        let list = ContactList::all_pairs(3);
        let p = RelaxParams {
            method: Method::Pgs,
            warm_start: 1.0,
            ..RelaxParams::jacobi(1e-12, 10_000, 1.0)
        };
        let mut relaxer = Relaxer::new();
        let (mut x, mut d) = (x0.clone(), vec![DVec2::ZERO; 3]);
        let first = relaxer.relax(&mut x, &mut d, &[1.0; 3], &[1.0; 3], &list, &p);
        assert!(first.converged && first.iterations > 1, "{first:?}");
        let (mut y, mut e) = (x0, vec![DVec2::ZERO; 3]);
        let again = relaxer.relax(&mut y, &mut e, &[1.0; 3], &[1.0; 3], &list, &p);
        assert!(again.converged, "{again:?}");
        assert!(again.iterations <= 1, "{again:?}");
        for (k, want) in [-0.5, 1.5, 3.5].into_iter().enumerate() {
            assert!((y[k].x - want).abs() < 1e-11, "{y:?}");
        }
    }

    #[test]
    fn pgs_warm_start_is_taken_back_when_not_needed() {
        // Solve once; then the same overlap-free state with a full warm start must return to it.
        let mut x = vec![DVec2::ZERO, DVec2::new(1.5, 0.0)];
        let contacts = ContactList::all_pairs(2);
        let p = RelaxParams {
            method: Method::Pgs,
            warm_start: 1.0,
            ..RelaxParams::jacobi(1e-12, 100, 1.0)
        };
        let mut relaxer = Relaxer::new();
        let mut d = vec![DVec2::ZERO; 2];
        relaxer.relax(&mut x, &mut d, &[1.0; 2], &[1.0; 2], &contacts, &p);
        let settled = x.clone();
        let mut d = vec![DVec2::ZERO; 2];
        let rep = relaxer.relax(&mut x, &mut d, &[1.0; 2], &[1.0; 2], &contacts, &p);
        assert!(rep.converged);
        assert!((x[0] - settled[0]).length() < 1e-12 && (x[1] - settled[1]).length() < 1e-12);
        assert!(d[0].length() < 1e-12, "the warm start was not taken back");
    }

    #[test]
    fn a_continued_call_adds_to_the_steps_separations_for_the_dual_methods() {
        // Equal discs of radius 1: 0 and 1 overlap by 0.5 on a list of their pair alone. Then
        // disc 2 overlaps disc 1 by 0.25 and the list is rebuilt with every pair. The chain's
        // least-displacement answer moves the discs by (−1/12, −1/12, 1/6): separations 1/6 for
        // (0, 1) and 1/3 for (1, 2). The dual methods' next warm start holds the whole step's:
        // 2/3 and 1/3; `Pgs` keeps only the call's own, 1/6 and 1/3.
        for (method, first_pair) in [
            (Method::Apgd, 2.0 / 3.0),
            (Method::Mprgp, 2.0 / 3.0),
            (Method::InteriorPoint, 2.0 / 3.0),
            (Method::Pgs, 1.0 / 6.0),
        ] {
            let (r, m) = ([1.0; 3], [1.0; 3]);
            let mut x = vec![DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(10.0, 0.0)];
            let p = RelaxParams {
                method,
                warm_start: 1.0,
                ..RelaxParams::jacobi(1e-12, 10_000, 1.0)
            };
            let mut relaxer = Relaxer::new();
            let mut d = vec![DVec2::ZERO; 3];
            let first = ContactList::new(3, vec![[0, 1]]);
            assert!(relaxer.relax(&mut x, &mut d, &r, &m, &first, &p).converged);
            x[2] = x[1] + DVec2::new(1.75, 0.0);
            let rebuilt = ContactList::new(3, vec![[0, 1], [0, 2], [1, 2]]);
            let rep = relaxer.relax_continued(&mut x, &mut d, &r, &m, &rebuilt, &p);
            assert!(rep.converged, "{method:?}");
            let (pairs, mu) = relaxer.separations();
            assert_eq!(pairs, &rebuilt.pairs[..]);
            for (got, want) in mu.iter().zip([first_pair, 0.0, 1.0 / 3.0]) {
                assert!((got - want).abs() < 1e-9, "{method:?}: {mu:?}");
            }
        }
    }

    #[test]
    fn a_continued_call_carries_the_massive_pairs_separations_and_not_the_massless_ones() {
        // Equal discs of radius 1, disc 2 massless, every pair listed. The first call separates
        // (0, 1) by 0.5 and then pushes disc 2 out by 0.75. Disc 2 is put back 0.25 into disc
        // 1 and the list rebuilt: the continued call pushes it out by 0.25 again. The next warm
        // start holds the step's 0.5 for the massive pair, as for every dual method, and only
        // the call's own 0.25 for the massless disc's pair, as for `Pgs`. `Apgd` solves every
        // pair itself, and keeps the step's 1.0 for that pair too.
        for (method, last) in [
            (Method::Mprgp, 0.25),
            (Method::InteriorPoint, 0.25),
            (Method::Apgd, 1.0),
        ] {
            let (r, m) = ([1.0; 3], [1.0, 1.0, 0.0]);
            let mut x = vec![DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(3.0, 0.0)];
            let p = RelaxParams {
                method,
                warm_start: 1.0,
                ..RelaxParams::jacobi(1e-12, 10_000, 1.0)
            };
            let mut relaxer = Relaxer::new();
            let mut d = vec![DVec2::ZERO; 3];
            let first = ContactList::all_pairs(3);
            assert!(relaxer.relax(&mut x, &mut d, &r, &m, &first, &p).converged);
            let (_, mu) = relaxer.separations();
            for (got, want) in mu.iter().zip([0.5, 0.0, 0.75]) {
                assert!((got - want).abs() < 1e-9, "{method:?}: {mu:?}");
            }
            x[2] = x[1] + DVec2::new(1.75, 0.0);
            let rebuilt = ContactList::all_pairs(3);
            let rep = relaxer.relax_continued(&mut x, &mut d, &r, &m, &rebuilt, &p);
            assert!(rep.converged, "{method:?}");
            let (pairs, mu) = relaxer.separations();
            assert_eq!(pairs, &rebuilt.pairs[..]);
            for (got, want) in mu.iter().zip([0.5, 0.0, last]) {
                assert!((got - want).abs() < 1e-9, "{method:?}: {mu:?}");
            }
        }
    }

    #[test]
    fn the_warm_start_and_the_pattern_share_the_lists_pairs() {
        // Three discs in a row, each overlapping the next: every method keeps separations.
        for method in [Method::Pgs, Method::Apgd, Method::InteriorPoint] {
            let (r, m) = ([1.0; 3], [1.0; 3]);
            let mut x = vec![DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(3.0, 0.0)];
            let p = RelaxParams {
                method,
                ..RelaxParams::jacobi(1e-12, 10_000, 1.0)
            };
            let mut relaxer = Relaxer::new();
            let mut d = vec![DVec2::ZERO; 3];
            let list = ContactList::all_pairs(3);
            assert!(relaxer.relax(&mut x, &mut d, &r, &m, &list, &p).converged);
            assert!(Arc::ptr_eq(&relaxer.mu_pairs, &list.pairs), "{method:?}");
            if method == Method::InteriorPoint {
                let cache = relaxer.factorisation.as_ref().expect("a pattern");
                assert!(Arc::ptr_eq(cache.pairs(), &list.pairs));
            }
            // A list rebuilt with the same pairs: the new list is shared and the old one goes.
            let rebuilt = ContactList::all_pairs(3);
            drop(list);
            assert!(
                relaxer
                    .relax(&mut x, &mut d, &r, &m, &rebuilt, &p)
                    .converged
            );
            assert!(Arc::ptr_eq(&relaxer.mu_pairs, &rebuilt.pairs), "{method:?}");
            let holders = 2 + usize::from(method == Method::InteriorPoint);
            assert_eq!(Arc::strong_count(&rebuilt.pairs), holders, "{method:?}");
        }
    }

    #[test]
    fn shared_vectors_live_in_the_vectors_own_allocation() {
        fn round_trip<V: Vector>(v: Vec<V>) {
            let (copy, at, capacity) = (v.clone(), v.as_ptr() as usize, v.capacity());
            let shared = SharedVectors::from_vec(v);
            assert_eq!(shared.items.as_ptr() as usize, at);
            shared.set(1, shared.get(1) * 2.0);
            let back = shared.into_vec();
            assert_eq!((back.as_ptr() as usize, back.capacity()), (at, capacity));
            assert_eq!(back[0], copy[0]);
            assert_eq!(back[1], copy[1] * 2.0);
            assert_eq!(back[2..], copy[2..]);
        }
        round_trip((0..1000).map(|k| DVec2::new(f64::from(k), -0.5)).collect());
        round_trip(
            (0..1000)
                .map(|k| DVec3::new(0.25, f64::from(k), -1e300))
                .collect(),
        );
    }

    #[test]
    fn rms_distance_weights_by_mass() {
        let a = [DVec2::ZERO, DVec2::ZERO];
        let b = [DVec2::new(3.0, 4.0), DVec2::new(100.0, 0.0)];
        // The light grain's large move hardly counts: √((1·25 + 1e-6·1e4) / (1 + 1e-6)).
        let d = mass_weighted_rms_distance(&[1.0, 1e-6], &a, &b);
        assert!((d - (25.01f64 / 1.000_001).sqrt()).abs() < 1e-12, "{d}");
        assert_eq!(
            mass_weighted_rms_distance::<DVec2>(&[0.0, 0.0], &a, &b),
            0.0
        );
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
    pub(super) fn cluster(n: usize) -> (Vec<DVec2>, Vec<f64>, Vec<f64>) {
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
        method: Method,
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
                method,
                warm_start: 1.0,
                ..RelaxParams::jacobi(1e-9, 60, 0.5)
            };
            let mut relaxer = Relaxer::new();
            let mut report = relaxer.relax(&mut x, &mut d, r, m, &contacts, &params);
            // A second call exercises the warm start.
            report.iterations += relaxer
                .relax(&mut x, &mut d, r, m, &contacts, &params)
                .iterations;
            (x, d, report)
        })
    }

    #[test]
    fn one_and_two_threads_agree_bit_for_bit() {
        let (x0, r, mut m) = cluster(5000);
        // Then with some grains massless: the mass-scaled methods split the list at them.
        let cases = Method::ALL.into_iter().map(|method| (method, false)).chain(
            [Method::Mprgp, Method::InteriorPoint, Method::Fire].map(|method| (method, true)),
        );
        for (method, massless) in cases {
            if massless {
                for k in (0..m.len()).step_by(97) {
                    m[k] = 0.0;
                }
            }
            let (x1, d1, rep1) = relax_on(1, method, &x0, &r, &m);
            let (x2, d2, rep2) = relax_on(2, method, &x0, &r, &m);
            assert_eq!(rep1, rep2, "{method:?}");
            assert!(
                rep1.iterations > 10,
                "{method:?}: a real multi-sweep relaxation"
            );
            let bits = |v: &[DVec2]| {
                v.iter()
                    .flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&x1), bits(&x2), "{method:?}");
            assert_eq!(bits(&d1), bits(&d2), "{method:?}");
            // Momentum of the induced motion cancels to round-off of the moves.
            let p = momentum(&m, &d1);
            let scale: f64 = m.iter().zip(&d1).map(|(m, d)| m * d.length()).sum();
            assert!(
                p.length() <= 1e-12 * scale,
                "{method:?}: momentum {p:?} against scale {scale}"
            );
        }
    }
}
