//! `InteriorPoint`: the linearised least-displacement problem of [`crate::dual`] solved by a
//! primal–dual interior-point method, each step one sparse Cholesky factorisation (faer), and
//! finished by an exact active-set solve (crossover).
//!
//! **The problem in the grains' moves.** From the linearisation point grains move by `z`; pair
//! `p = (i, j)` has unit normal `n_p` (from `j` to `i`) and gap `c_p`, its linear gap is
//! `h_p(z) = c_p + n_pᵀ (z_i − z_j)`, and the least-displacement state minimises
//! `½ (z + y_a)ᵀ M (z + y_a)` subject to `h(z) ≥ 0`, where `y_a` are the moves of the separations
//! already applied in this relaxation. Its multipliers are the pairs' impulses `λ_p = ρ_p μ_p`,
//! `ρ_p = m_i m_j / (m_i + m_j)`, and at the optimum `M (z + y_a) = Jᵀ λ`: the grains move exactly
//! as the separations `μ` of the other methods move them, pair by pair, so momentum is conserved
//! to round-off whatever the solver's own accuracy.
//!
//! **Interior point.** Mehrotra's predictor–corrector on the slacks `s = h(z) ≥ 0` and the
//! multipliers, centred on `s_p μ_p = σ ν` (the complementarity is measured in `μ = λ / ρ`, so a
//! newborn bud's contacts are centred like a mature cell's). Each step factorises the reduced
//! Newton matrix `M + Jᵀ diag(λ / s) J` (symmetric positive definite for positive masses,
//! whatever the contact network) and solves with it twice. The factor absorbs the conditioning
//! that makes the iteration counts of the projected methods grow like the colony: growing
//! `yeast_colony_2d_100k.json`, the median work per step went 19.5 / 23 / 24.5 / 27 / 30.5 / 33.5
//! factorisations at 4096 / 8192 / 16 384 / 32 768 / 65 536 / 10⁵ grains
//! (`docs/bench/colony_100k_ip/colony.csv`), against `apgd`'s 7935 / 15 079 / 27 835 iterations
//! at the first three (`docs/bench/colony_100k/colony.csv`; `docs/performance.md`).
//!
//! **Start.** A cold start (the step's grains where they are, every slack one largest overlap
//! inside) spends most of a colony step's factorisations on short steps: a few dozen pairs,
//! often ones not yet touching, block the step while the Newton directions find which pairs
//! the answer holds. So each solve for `N` grains first runs `2 √N` iterations of `apgd`
//! ([`crate::dual`]; at least 100), each one pass over the pairs, far cheaper
//! than a factorisation. If its answer (clipped at zero) passes the solvers' test, that is the
//! answer and no factorisation is made. Otherwise the interior steps start from its
//! separations and the moves they stand for, every slack twice its largest remaining overlap
//! inside, every pair centred as in the cold start. That about halves the factorisations a
//! colony needs (`docs/performance.md`). A warm start the interior steps cannot finish from is
//! followed by a cold one (none was seen in the colony scenes; a start only 0.3 times the
//! largest remaining overlap inside was seen to stall).
//!
//! **Crossover.** An interior point approaches the answer without reaching it. Once the pairs
//! the iterate holds (`μ_p > s_p`) stop changing, they are held at contact exactly by multiplier
//! rounds on one factorisation of `M + Σ κ_p ∇h_p ∇h_pᵀ`, `κ_p = `[`PENALTY`]` ρ_p`, in correction
//! form: each round starts from the exact gaps of the current multipliers (the moves they stand
//! for), so it is a penalty step and an iterative refinement of the factor's round-off at once.
//! Then a few active-set corrections (release a pair that pulls, add a pair that overlaps). The
//! answer is accepted only by the test every solver uses ([`crate::dual`]): no overlap above the
//! tolerance, no pair holding a separation with a gap above it; otherwise the interior steps go
//! on.
//!
//! **Sparsity.** The symbolic factorisation (AMD ordering, supernodes) depends only on the
//! candidate pairs, so it is computed once per contact list and kept in [`Cache`], with the
//! pattern of the matrix in that order: the assembly writes the values straight into it, and
//! a factorisation calls faer's supernodal one directly instead of letting faer permute the
//! matrix on every call (the same factor, bit for bit; 2–3 % off a colony's wall time,
//! `docs/performance.md`).
//! The cache also keeps the last factor's values for the next factorisation: a colony's
//! factor outgrows glibc's 32 MiB heap threshold at about 20 000 grains, and a fresh one was
//! mapped and page-faulted in every time (recycled, the 100k scene reached 10⁵ grains in 0.86
//! of the time, the same factor bit for bit; `docs/performance.md`).
//!
//! **Determinism.** faer is built without its parallel feature and called with `Par::Seq`; the
//! assembly and every pass over the pairs run in a fixed order. The answer is bit-identical
//! whatever the thread count. Only the warm start's `apgd` passes use the second core (its
//! reductions are deterministic, [`crate::dual`]); the factorisations do not: faer's parallel
//! dense kernels inside the supernodes were measured slower on colony matrices
//! (`docs/performance.md`).

use std::cell::RefCell;
use std::sync::{Arc, Mutex, PoisonError};

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::supernodal::{
    SymbolicSupernodalCholesky, factorize_supernodal_numeric_llt,
    factorize_supernodal_numeric_llt_scratch,
};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::utils::{permute_self_adjoint_scratch, permute_self_adjoint_to_unsorted};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

use crate::cancel::{Budget, Cancel};
use crate::dual::{LinearSolve, Linearised, test};
use crate::geometry::{Pair, adopt_if_same};
use crate::math::Vector;

/// The crossover's penalty relative to a pair's reduced mass: a multiplier round contracts the
/// error of a mode of the (unit-diagonal) dual operator with eigenvalue `e` by `1 / (1 + β e)`,
/// and the Newton matrix's condition number, about `4 β`, leaves the solve accurate to ~1e-9.
pub const PENALTY: f64 = 1e6;
/// Interior-point steps before the solve reports non-convergence.
const MAX_INTERIOR_STEPS: u32 = 200;

#[cfg(test)]
thread_local! {
    /// A lower cap for tests of what happens when a solve stops short (this thread only).
    pub(crate) static TEST_STEP_CAP: std::cell::Cell<u32> =
        const { std::cell::Cell::new(MAX_INTERIOR_STEPS) };
}

/// The cap on interior-point steps.
fn step_cap() -> u32 {
    #[cfg(test)]
    return TEST_STEP_CAP.with(std::cell::Cell::get);
    #[cfg(not(test))]
    MAX_INTERIOR_STEPS
}
/// The fewest `apgd` iterations that give a solve its start (module docs, "Start").
const WARM_ITERATIONS: u32 = 100;

/// How far inside a warm start puts every slack, in its largest remaining overlaps.
const WARM_SHIFT: f64 = 2.0;

#[cfg(test)]
thread_local! {
    /// Tests can switch the warm start off (this thread only).
    pub(crate) static TEST_WARM: std::cell::Cell<bool> = const { std::cell::Cell::new(true) };
    /// And give it another shift, to make it fail (this thread only).
    pub(crate) static TEST_WARM_SHIFT: std::cell::Cell<f64> =
        const { std::cell::Cell::new(WARM_SHIFT) };
}

/// The warm start's shift ([`WARM_SHIFT`]).
fn warm_shift() -> f64 {
    #[cfg(test)]
    return TEST_WARM_SHIFT.with(std::cell::Cell::get);
    #[cfg(not(test))]
    WARM_SHIFT
}

/// The `apgd` iterations of the warm start for `grains` grains: `2 √grains`, at least
/// [`WARM_ITERATIONS`]. An iteration costs one pass over the pairs, a 2-D factorisation about
/// `grains^1.5`, so this keeps the warm start's share of a solve about the same at every size
/// (measured best at 32 768 grains: 400 iterations, against 200 and 800).
fn warm_iterations(grains: usize) -> u32 {
    #[cfg(test)]
    if !TEST_WARM.with(std::cell::Cell::get) {
        return 0;
    }
    ((2.0 * (grains as f64).sqrt()).ceil() as u32).max(WARM_ITERATIONS)
}
/// Active-set corrections one crossover may make.
const MAX_CROSSOVER_STEPS: u32 = 4;
/// Multiplier rounds on one active set.
const MAX_ROUNDS: u32 = 12;

/// The symbolic part of the factorisation for one candidate-pair list, and where each entry of
/// the Hessian sits in the values array.
#[derive(Debug)]
pub struct Cache {
    /// The pairs the pattern was built for: the contact list's own, shared.
    pairs: Arc<[Pair]>,
    dim: usize,
    /// `u32` indices (faer takes any index type): half the memory of `usize` for the pattern
    /// and the symbolic factor; a problem too large for them has no cache, and the solve reports
    /// failure (the relaxation then goes on with `apgd`).
    /// Shared, so that a factorisation running on a thread of its own may outlive the call
    /// that abandoned it ([`Problem::factorise`]).
    symbolic: Arc<SymbolicCholesky<u32>>,
    /// Where each column of the lower triangle of `K = M + Σ ∇h ∇hᵀ` starts, the unknowns in
    /// the grains' order (the order [`Cache::assemble`] walks).
    col_ptr: Vec<u32>,
    /// The lower triangle of `P K Pᵀ` (`P` the fill-reducing order), which the supernodal
    /// factorisation reads, and where each entry of `K`'s lower triangle lands in it: the
    /// assembly writes the values in that order, so faer need not permute the matrix on every
    /// factorisation.
    permuted: Arc<SymbolicSparseColMat<u32>>,
    slot: Vec<u32>,
    /// Each pair's position among its first grain's pairs (that grain's off-diagonal block).
    rank: Vec<u32>,
    /// The values of the last factor, kept for the next factorisation on this list (faer
    /// zeroes them itself). A colony's factor outgrows glibc's largest threshold for serving
    /// an allocation from the heap (32 MiB; about 20 000 grains), so a fresh one was mapped
    /// and page-faulted in on every factorisation (`docs/performance.md`).
    spare: Mutex<Vec<f64>>,
}

impl Cache {
    /// The pairs the pattern was built for.
    #[cfg(test)]
    pub(crate) fn pairs(&self) -> &Arc<[Pair]> {
        &self.pairs
    }

    /// The pattern of the lower triangle of `M + Σ ∇h ∇hᵀ` over `pairs` (sorted, `i < j`), for
    /// `grains` grains of dimension `dim`, and its symbolic factorisation.
    fn new(grains: usize, dim: usize, pairs: &Arc<[Pair]>) -> Option<Self> {
        // Pairs are sorted, so each grain's pairs as first member are consecutive.
        let mut upper = vec![0u32; grains];
        let mut rank = Vec::with_capacity(pairs.len());
        for &[i, _] in pairs.iter() {
            rank.push(upper[i as usize]);
            upper[i as usize] += 1;
        }
        let n = grains * dim;
        let index = |k: usize| u32::try_from(k).ok();
        index(n)?;
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx: Vec<u32> = Vec::new();
        col_ptr.push(0);
        let mut first = 0;
        for a in 0..grains {
            let neighbours = &pairs[first..first + upper[a] as usize];
            first += upper[a] as usize;
            for q in 0..dim {
                row_idx.extend((q..dim).map(|p| (dim * a + p) as u32));
                for &[_, b] in neighbours {
                    row_idx.extend((0..dim).map(|p| (dim * b as usize + p) as u32));
                }
                col_ptr.push(index(row_idx.len())?);
            }
        }
        let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        // Supernodal always: on colony graphs faer's automatic choice picks the simplicial
        // factorisation, measured 4× slower at 8192 grains and 12× at 10⁵.
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Lower,
            SymmetricOrdering::Amd,
            params,
        )
        .ok()?;
        let (permuted, slot) = permute(&pattern, &symbolic)?;
        Some(Self {
            pairs: Arc::clone(pairs),
            dim,
            symbolic: Arc::new(symbolic),
            col_ptr: pattern.col_ptr().to_vec(),
            permuted: Arc::new(permuted),
            slot,
            rank,
            spare: Mutex::new(Vec::new()),
        })
    }

    /// The supernodal structure: `FORCE_SUPERNODAL` makes every factorisation supernodal.
    fn supernodal(&self) -> &SymbolicSupernodalCholesky<u32> {
        supernodal(&self.symbolic)
    }

    /// The values of `M + Σ_p penalty_p ∇h_p ∇h_pᵀ`, in the order of the permuted pattern.
    fn assemble<V: Vector>(
        &self,
        lin: &Linearised<'_, V>,
        masses: &[f64],
        penalty: &[f64],
    ) -> Vec<f64> {
        let d = self.dim;
        let mut val = vec![0.0; self.slot.len()];
        let col_ptr = &self.col_ptr;
        let slot = |e: usize| self.slot[e] as usize;
        let diag = |a: usize, p: usize, q: usize| slot(col_ptr[d * a + q] as usize + (p - q));
        for (a, &m) in masses.iter().enumerate() {
            for q in 0..d {
                val[diag(a, q, q)] = m;
            }
        }
        for (p, (&[i, j], &k)) in self.pairs.iter().zip(penalty).enumerate() {
            if k <= 0.0 {
                continue;
            }
            let n = lin.normal(p);
            let (i, j) = (i as usize, j as usize);
            for q in 0..d {
                for r in q..d {
                    let v = k * n.component(r) * n.component(q);
                    val[diag(i, r, q)] += v;
                    val[diag(j, r, q)] += v;
                }
                let base = col_ptr[d * i + q] as usize + (d - q) + self.rank[p] as usize * d;
                for r in 0..d {
                    val[slot(base + r)] -= k * n.component(r) * n.component(q);
                }
            }
        }
        val
    }
}

/// The supernodal structure of `symbolic` (`FORCE_SUPERNODAL` makes every factorisation
/// supernodal).
fn supernodal(symbolic: &SymbolicCholesky<u32>) -> &SymbolicSupernodalCholesky<u32> {
    match symbolic.raw() {
        SymbolicCholeskyRaw::Supernodal(s) => s,
        SymbolicCholeskyRaw::Simplicial(_) => unreachable!("checked by `permute`"),
    }
}

/// Factorisations with at least this many stored values run on a thread of their own, which
/// the solve stops waiting for once it is cancelled: from about 40 000 grains in 2-D, where one
/// takes some 0.2 s (`docs/performance.md`); at 10⁵ grains one takes about 0.6 s, longer than
/// an interrupt should wait beside a checkpoint's 0.4 s. Smaller ones run on the calling
/// thread: a factor written on another core may be slower to solve with from this one, a cost
/// that same-run timings at 32 768 grains could not tell from the machine's noise.
pub(crate) const DETACHED_FACTOR_VALUES: usize = 1 << 19;

/// The numeric Cholesky factor of the matrix `values` (in the order of `permuted`) into
/// `factor`, with `scratch`; `None` if it is not positive definite.
fn numeric_factor(
    symbolic: &SymbolicCholesky<u32>,
    permuted: &SymbolicSparseColMat<u32>,
    values: &[f64],
    mut factor: Vec<f64>,
    mut scratch: MemBuffer,
) -> Option<(Vec<f64>, MemBuffer)> {
    let matrix = SparseColMatRef::new(permuted.as_ref(), values);
    factorize_supernodal_numeric_llt::<u32, f64>(
        &mut factor,
        matrix,
        LltRegularization::default(),
        supernodal(symbolic),
        Par::Seq,
        MemStack::new(&mut scratch),
        Default::default(),
    )
    .ok()?;
    Some((factor, scratch))
}

/// [`numeric_factor`] on a thread of its own, polling `cancel` every 20 ms while it runs:
/// `None` if cancelled (the thread finishes alone and its factor is dropped) or if it failed.
/// The factorisation is sequential (`Par::Seq`), so its values are the same bits on any
/// thread; where no thread can be started it runs on this one.
fn detached_factor(
    cache: &Cache,
    values: Vec<f64>,
    factor: Vec<f64>,
    scratch: MemBuffer,
    cancel: Cancel,
) -> Option<(Vec<f64>, MemBuffer)> {
    use std::sync::mpsc::{RecvTimeoutError, SendError, sync_channel};
    let (symbolic, permuted) = (Arc::clone(&cache.symbolic), Arc::clone(&cache.permuted));
    // The work goes over a channel once the thread runs, so that it is still here if none can.
    let (give, take) = sync_channel::<(Vec<f64>, Vec<f64>, MemBuffer)>(1);
    let (done, answer) = sync_channel(1);
    let spawned = std::thread::Builder::new()
        .name("factorise".into())
        .spawn(move || {
            if let Ok((values, factor, scratch)) = take.recv() {
                let _ = done.send(numeric_factor(
                    &symbolic, &permuted, &values, factor, scratch,
                ));
            }
        });
    let job = (values, factor, scratch);
    let job = match spawned {
        Ok(_) => match give.send(job) {
            Ok(()) => None,
            Err(SendError(job)) => Some(job),
        },
        Err(_) => Some(job),
    };
    if let Some((values, factor, scratch)) = job {
        return numeric_factor(&cache.symbolic, &cache.permuted, &values, factor, scratch);
    }
    loop {
        match answer.recv_timeout(std::time::Duration::from_millis(20)) {
            Ok(factored) => return factored,
            Err(RecvTimeoutError::Timeout) if cancel.requested() => return None,
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return None,
        }
    }
}

/// The lower triangle of `P K Pᵀ` for the pattern of `K` and the order `P` of `symbolic` (what
/// faer's own `factorize_numeric_llt` computes on every call), and where each entry of
/// `pattern` lands in it. `None` if the factorisation is not supernodal or the workspace cannot
/// be allocated.
fn permute(
    pattern: &SymbolicSparseColMat<u32>,
    symbolic: &SymbolicCholesky<u32>,
) -> Option<(SymbolicSparseColMat<u32>, Vec<u32>)> {
    if !matches!(symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_)) {
        return None;
    }
    let n = pattern.nrows();
    let nnz = pattern.row_idx().len();
    let Some(perm) = symbolic.perm() else {
        return Some((pattern.clone(), (0..nnz as u32).collect()));
    };
    // Permute the entries' own indices, held exactly as `f64` (`nnz` < 2³²).
    let index: Vec<f64> = (0..nnz).map(|k| k as f64).collect();
    let mut new_val = vec![0.0; nnz];
    let mut new_col_ptr = vec![0u32; n + 1];
    let mut new_row_idx = vec![0u32; nnz];
    let mut scratch = MemBuffer::try_new(permute_self_adjoint_scratch::<u32>(n)).ok()?;
    permute_self_adjoint_to_unsorted(
        &mut new_val,
        &mut new_col_ptr,
        &mut new_row_idx,
        SparseColMatRef::new(pattern.as_ref(), &index),
        perm,
        Side::Lower,
        Side::Lower,
        MemStack::new(&mut scratch),
    );
    let mut slot = vec![0u32; nnz];
    for (t, &k) in new_val.iter().enumerate() {
        slot[k as usize] = t as u32;
    }
    let permuted = SymbolicSparseColMat::new_unsorted_checked(n, n, new_col_ptr, None, new_row_idx);
    Some((permuted, slot))
}

/// The linearised problem in the grains' moves, with the data every pass needs.
struct Problem<'l, 'a, V> {
    lin: &'l Linearised<'a, V>,
    masses: &'l [f64],
    /// Reduced mass of each pair: `λ = ρ μ`.
    rho: Vec<f64>,
    /// The moves of the separations already applied, flat (`dim` per grain).
    y_a: Vec<f64>,
}

impl<'l, 'a, V: Vector> Problem<'l, 'a, V> {
    /// The problem on `lin` for grains of `masses`, with separations `applied` already applied.
    fn new(lin: &'l Linearised<'a, V>, masses: &'l [f64], applied: &[f64]) -> Self {
        let rho = lin
            .pairs()
            .iter()
            .map(|&[i, j]| {
                let (mi, mj) = (masses[i as usize], masses[j as usize]);
                mi * mj / (mi + mj)
            })
            .collect();
        let y_a = lin
            .moves(applied)
            .iter()
            .flat_map(|x| (0..V::DIM).map(move |k| x.component(k)))
            .collect();
        Self {
            lin,
            masses,
            rho,
            y_a,
        }
    }

    fn unknowns(&self) -> usize {
        self.masses.len() * V::DIM
    }

    /// `out = J z`.
    fn stretch(&self, z: &[f64], out: &mut [f64]) {
        crate::dual::count_pass();
        let d = V::DIM;
        for (p, (&[i, j], o)) in self.lin.pairs().iter().zip(out.iter_mut()).enumerate() {
            let n = self.lin.normal(p);
            let (i, j) = (i as usize, j as usize);
            *o = (0..d)
                .map(|k| n.component(k) * (z[d * i + k] - z[d * j + k]))
                .sum();
        }
    }

    /// `out = Jᵀ w − M y_a`: the right-hand side for pair impulses `w`.
    fn forces(&self, w: &[f64], out: &mut [f64]) {
        crate::dual::count_pass();
        let d = V::DIM;
        for (u, o) in out.iter_mut().enumerate() {
            *o = -self.masses[u / d] * self.y_a[u];
        }
        for (p, (&[i, j], &wp)) in self.lin.pairs().iter().zip(w).enumerate() {
            if wp != 0.0 {
                let n = self.lin.normal(p);
                for k in 0..d {
                    out[d * i as usize + k] += wp * n.component(k);
                    out[d * j as usize + k] -= wp * n.component(k);
                }
            }
        }
    }

    /// Factorises `M + Σ_p weight_p ∇h_p ∇h_pᵀ`; `None` if it is not numerically positive
    /// definite (non-finite input), its workspace cannot be allocated, or `cancel` was raised
    /// while a factorisation of at least `detach_at` values ran on its own thread.
    fn factorise<'c>(
        &self,
        cache: &'c Cache,
        weight: &[f64],
        cancel: Cancel,
        detach_at: usize,
    ) -> Option<Factor<'c>> {
        let values = cache.assemble(self.lin, self.masses, weight);
        let symbolic = &*cache.symbolic;
        let par = Par::Seq;
        let scratch = MemBuffer::try_new(
            factorize_supernodal_numeric_llt_scratch::<u32, f64>(
                cache.supernodal(),
                par,
                Default::default(),
            )
            .or(symbolic.solve_in_place_scratch::<f64>(1, par)),
        )
        .ok()?;
        let mut factor =
            std::mem::take(&mut *cache.spare.lock().unwrap_or_else(PoisonError::into_inner));
        factor.resize(symbolic.len_val(), 0.0);
        let (factor, scratch) = if values.len() >= detach_at && cancel != Cancel::NEVER {
            detached_factor(cache, values, factor, scratch, cancel)?
        } else {
            numeric_factor(symbolic, &cache.permuted, &values, factor, scratch)?
        };
        Some(Factor {
            symbolic,
            values: factor,
            scratch: RefCell::new(scratch),
            home: &cache.spare,
        })
    }

    /// The separations `μ = λ / ρ`.
    fn separations(&self, lambda: &[f64]) -> Vec<f64> {
        lambda.iter().zip(&self.rho).map(|(l, r)| l / r).collect()
    }
}

/// A numeric factorisation, with the workspace its solves use.
struct Factor<'c> {
    symbolic: &'c SymbolicCholesky<u32>,
    values: Vec<f64>,
    scratch: RefCell<MemBuffer>,
    /// Where the values go back when the factor is dropped ([`Cache`]'s `spare`).
    home: &'c Mutex<Vec<f64>>,
}

impl Drop for Factor<'_> {
    fn drop(&mut self) {
        *self.home.lock().unwrap_or_else(PoisonError::into_inner) =
            std::mem::take(&mut self.values);
    }
}

impl Factor<'_> {
    /// `x ← K⁻¹ x`.
    fn solve(&self, x: &mut [f64]) {
        let n = x.len();
        LltRef::new(self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(x, n, 1),
            Par::Seq,
            MemStack::new(&mut self.scratch.borrow_mut()),
        );
    }
}

/// Solves the linearised problem, writing the total separations into `mu` (of which `applied`
/// are already applied). `cache` keeps the symbolic factorisation between calls on the same
/// pair list. Every mass must be positive and finite. `iterations` counts factorisations;
/// `products` counts passes over the pairs.
pub(crate) fn solve<V: Vector>(
    lin: &Linearised<'_, V>,
    masses: &[f64],
    applied: &[f64],
    mu: &mut [f64],
    tolerance: f64,
    budget: Budget,
    cache: &mut Option<Cache>,
) -> LinearSolve {
    let pairs = lin.shared_pairs();
    // The same list, or a rebuilt one with the same pairs: the pattern stands.
    let stands = cache
        .as_mut()
        .is_some_and(|c| c.dim == V::DIM && adopt_if_same(&mut c.pairs, pairs));
    if !stands {
        *cache = Cache::new(masses.len(), V::DIM, pairs);
    }
    let Some(cache) = cache.as_ref() else {
        return Counts::default().failed();
    };
    let problem = Problem::new(lin, masses, applied);
    let mut counts = Counts::default();
    match warm_start(&problem, applied, tolerance, budget, &mut counts, mu) {
        Warm::Solved(held) => return counts.report(true, held),
        Warm::From(guess) => {
            let solve = interior_point(
                &problem,
                cache,
                applied,
                Some(&guess),
                mu,
                tolerance,
                budget,
                &mut counts,
            );
            if solve.converged {
                return solve;
            }
            // A warm start the interior steps could not finish from: start again, cold.
        }
        Warm::Off => {}
    }
    interior_point(
        &problem,
        cache,
        applied,
        None,
        mu,
        tolerance,
        budget,
        &mut counts,
    )
}

/// What the warm start left.
enum Warm {
    /// Switched off (tests).
    Off,
    /// `apgd`'s answer, clipped at zero, passes the solvers' test and is in `mu`; the largest
    /// gap of a pair holding a separation.
    Solved(f64),
    /// The separations to start the interior steps from.
    From(Vec<f64>),
}

/// Runs `apgd` from the separations applied (module docs, "Start").
fn warm_start<V: Vector>(
    problem: &Problem<'_, '_, V>,
    applied: &[f64],
    tolerance: f64,
    budget: Budget,
    counts: &mut Counts,
    mu: &mut [f64],
) -> Warm {
    let k = warm_iterations(problem.masses.len());
    if k == 0 {
        return Warm::Off;
    }
    let mut guess = applied.to_vec();
    let run = crate::dual::solve_apgd(problem.lin, applied, &mut guess, tolerance, budget.with(k));
    counts.passes += run.products;
    // `apgd` reports its extrapolated point, which may hold small negative separations.
    for g in &mut guess {
        *g = g.max(0.0);
    }
    if let Some(held) = passes(problem, applied, &guess, tolerance, counts) {
        mu.copy_from_slice(&guess);
        return Warm::Solved(held);
    }
    Warm::From(guess)
}

/// Whether separations `trial` pass the solvers' test ([`crate::dual`]): then the largest gap
/// of a pair holding a separation.
fn passes<V: Vector>(
    problem: &Problem<'_, '_, V>,
    applied: &[f64],
    trial: &[f64],
    tolerance: f64,
    counts: &mut Counts,
) -> Option<f64> {
    let mut gap = vec![0.0; trial.len()];
    problem.lin.gaps_at(trial, applied, &mut gap);
    counts.passes += 1;
    let (worst, held) = test(trial, &gap);
    (worst <= tolerance && held <= tolerance).then_some(held.max(0.0))
}

/// Work done so far.
#[derive(Default)]
struct Counts {
    factorisations: u32,
    passes: u64,
}

impl Counts {
    fn report(&self, converged: bool, max_held_gap: f64) -> LinearSolve {
        LinearSolve {
            iterations: self.factorisations,
            products: self.passes,
            max_held_gap,
            converged,
        }
    }

    fn failed(&self) -> LinearSolve {
        self.report(false, f64::NAN)
    }
}

/// The step along `(ds, dl)` that keeps `s` and `l` non-negative, at most 1.
fn max_step(s: &[f64], ds: &[f64], l: &[f64], dl: &[f64]) -> f64 {
    let mut a: f64 = 1.0;
    for p in 0..s.len() {
        if ds[p] < 0.0 {
            a = a.min(-s[p] / ds[p]);
        }
        if dl[p] < 0.0 {
            a = a.min(-l[p] / dl[p]);
        }
    }
    a
}

/// A Newton direction of the interior-point system.
struct Direction {
    dz: Vec<f64>,
    ds: Vec<f64>,
    dl: Vec<f64>,
}

/// The interior-point iterate and its residuals.
struct Iterate {
    z: Vec<f64>,
    s: Vec<f64>,
    lambda: Vec<f64>,
    /// `r_p = s − h(z)`.
    rp: Vec<f64>,
    /// `r_d = M (z + y_a) − Jᵀ λ`.
    rd: Vec<f64>,
}

impl Iterate {
    fn residuals<V: Vector>(&mut self, problem: &Problem<'_, '_, V>) {
        let lin = problem.lin;
        problem.stretch(&self.z, &mut self.rp);
        for (p, r) in self.rp.iter_mut().enumerate() {
            *r = self.s[p] - (lin.gap(p) + *r);
        }
        problem.forces(&self.lambda, &mut self.rd);
        for (u, r) in self.rd.iter_mut().enumerate() {
            *r = problem.masses[u / V::DIM] * self.z[u] - *r;
        }
    }

    /// Solves `M dz − Jᵀ dλ = −r_d`, `ds − J dz = −r_p`, `Λ ds + S dλ = rc` by eliminating
    /// `ds` and `dλ`: `(M + Jᵀ S⁻¹Λ J) dz = −r_d + Jᵀ S⁻¹ (rc + Λ r_p)`.
    fn direction<V: Vector>(
        &self,
        problem: &Problem<'_, '_, V>,
        factor: &Factor<'_>,
        rc: &[f64],
    ) -> Direction {
        let np = self.s.len();
        let w: Vec<f64> = (0..np)
            .map(|p| (rc[p] + self.lambda[p] * self.rp[p]) / self.s[p])
            .collect();
        let mut dz = vec![0.0; problem.unknowns()];
        problem.forces(&w, &mut dz);
        for (u, r) in dz.iter_mut().enumerate() {
            *r += problem.masses[u / V::DIM] * problem.y_a[u] - self.rd[u];
        }
        factor.solve(&mut dz);
        let mut ds = vec![0.0; np];
        problem.stretch(&dz, &mut ds);
        let mut dl = vec![0.0; np];
        for p in 0..np {
            ds[p] -= self.rp[p];
            dl[p] = (rc[p] - self.lambda[p] * ds[p]) / self.s[p];
        }
        Direction { dz, ds, dl }
    }
}

/// Mehrotra's predictor–corrector from a centred start, with a crossover attempt whenever the
/// held pairs settle (module docs).
#[expect(
    clippy::too_many_arguments,
    reason = "the solve's state, passed through as it is"
)]
fn interior_point<V: Vector>(
    problem: &Problem<'_, '_, V>,
    cache: &Cache,
    applied: &[f64],
    guess: Option<&[f64]>,
    mu: &mut [f64],
    tolerance: f64,
    budget: Budget,
    counts: &mut Counts,
) -> LinearSolve {
    let lin = problem.lin;
    let np = lin.len();
    let rho = &problem.rho;
    let mut gap = vec![0.0; np];
    // The start's separations (the ones applied, or the warm start's) and the moves on top of
    // the applied ones that they stand for.
    let (start, z) = match guess {
        Some(g) => {
            let delta: Vec<f64> = g.iter().zip(applied).map(|(a, b)| a - b).collect();
            let z = lin
                .moves(&delta)
                .iter()
                .flat_map(|x| (0..V::DIM).map(move |k| x.component(k)))
                .collect();
            (g, z)
        }
        None => (applied, vec![0.0; problem.unknowns()]),
    };
    lin.gaps_at(start, applied, &mut gap);
    counts.passes += 1;
    // Start every slack `τ` inside (a cold start: one largest overlap; a warm one: twice its
    // largest remaining overlap), and every pair's separation `τ² / s` beyond the start's (the
    // dual residual starts small), so that all pairs start with the same complementarity τ².
    let worst = gap.iter().map(|g| -g).fold(tolerance, f64::max);
    let tau = if guess.is_some() {
        warm_shift() * worst
    } else {
        worst
    };
    let s: Vec<f64> = gap.iter().map(|g| g.max(0.0) + tau).collect();
    let lambda = (0..np)
        .map(|p| rho[p] * (start[p] + tau * tau / s[p]))
        .collect();
    let mut it = Iterate {
        z,
        s,
        lambda,
        rp: vec![0.0; np],
        rd: vec![0.0; problem.unknowns()],
    };
    let attempt = |holding: &[bool], lambda: &[f64], counts: &mut Counts, mu: &mut [f64]| {
        try_crossover(
            problem, cache, applied, holding, lambda, tolerance, budget, counts, mu,
        )
    };
    let mut last_held: Option<Vec<bool>> = None;
    let mut crossed: Option<Vec<bool>> = None;
    let mut held_gap = f64::NAN;
    for _ in 0..step_cap() {
        it.residuals(problem);
        counts.passes += 2;
        let mean = (0..np)
            .map(|p| it.s[p] * it.lambda[p] / rho[p])
            .sum::<f64>()
            / np.max(1) as f64;
        // The answer the iterate stands for: the pairs the barrier holds apart released.
        for p in 0..np {
            let m = it.lambda[p] / rho[p];
            mu[p] = if m > it.s[p] { m } else { 0.0 };
        }
        lin.gaps_at(mu, applied, &mut gap);
        counts.passes += 1;
        let (worst, held) = test(mu, &gap);
        held_gap = held;
        if worst <= tolerance && held <= tolerance {
            return counts.report(true, held.max(0.0));
        }
        // Below this the barrier no longer moves the iterate, only round-off does.
        if budget.spent(counts.factorisations)
            || !mean.is_finite()
            || mean < 1e-4 * tolerance * tolerance
        {
            break;
        }
        let holding: Vec<bool> = mu.iter().map(|m| *m > 0.0).collect();
        let settled = last_held.as_ref() == Some(&holding) || mean < tolerance * tolerance;
        if settled && crossed.as_ref() != Some(&holding) {
            if let Some(done) = attempt(&holding, &it.lambda, counts, mu) {
                return done;
            }
            crossed = Some(holding.clone());
            if budget.spent(counts.factorisations) {
                break;
            }
        }
        last_held = Some(holding);

        let weight: Vec<f64> = (0..np).map(|p| it.lambda[p] / it.s[p]).collect();
        let Some(factor) = problem.factorise(cache, &weight, budget.cancel, DETACHED_FACTOR_VALUES)
        else {
            break;
        };
        counts.factorisations += 1;
        // Predictor (affine scaling), then the centred corrector on the same factor.
        let rc: Vec<f64> = (0..np).map(|p| -it.s[p] * it.lambda[p]).collect();
        let aff = it.direction(problem, &factor, &rc);
        let a_aff = max_step(&it.s, &aff.ds, &it.lambda, &aff.dl);
        let mean_aff = (0..np)
            .map(|p| (it.s[p] + a_aff * aff.ds[p]) * (it.lambda[p] + a_aff * aff.dl[p]) / rho[p])
            .sum::<f64>()
            / np.max(1) as f64;
        let sigma = (mean_aff / mean).powi(3).min(1.0);
        let rc: Vec<f64> = (0..np)
            .map(|p| -it.s[p] * it.lambda[p] - aff.ds[p] * aff.dl[p] + sigma * mean * rho[p])
            .collect();
        let step = it.direction(problem, &factor, &rc);
        counts.passes += 4;
        let a = (0.995 * max_step(&it.s, &step.ds, &it.lambda, &step.dl)).min(1.0);
        for (x, dx) in it.z.iter_mut().zip(&step.dz) {
            *x += a * dx;
        }
        for p in 0..np {
            it.s[p] += a * step.ds[p];
            it.lambda[p] += a * step.dl[p];
        }
    }
    // The barrier can take the iterate no closer (round-off, or a singular weight): a last
    // crossover from the pairs it holds now, if not tried already.
    let holding: Vec<bool> = mu.iter().map(|m| *m > 0.0).collect();
    if crossed.as_ref() != Some(&holding)
        && let Some(done) = attempt(&holding, &it.lambda, counts, mu)
    {
        return done;
    }
    counts.report(false, held_gap)
}

/// A crossover from the pairs `holding`; the report if its answer passes the solvers' test
/// (and then `mu` holds it). Like the interior steps, it makes no factorisation once the solve
/// has made `budget`.
#[expect(
    clippy::too_many_arguments,
    reason = "the solve's state, passed through as it is"
)]
fn try_crossover<V: Vector>(
    problem: &Problem<'_, '_, V>,
    cache: &Cache,
    applied: &[f64],
    holding: &[bool],
    lambda: &[f64],
    tolerance: f64,
    budget: Budget,
    counts: &mut Counts,
    mu: &mut [f64],
) -> Option<LinearSolve> {
    let lambda = crossover(
        problem, cache, applied, holding, lambda, tolerance, budget, counts,
    )?;
    let trial = problem.separations(&lambda);
    let held = passes(problem, applied, &trial, tolerance, counts)?;
    mu.copy_from_slice(&trial);
    Some(counts.report(true, held))
}

/// Holds the pairs of `active` at contact exactly, then corrects the set: releases a pair that
/// pulls, adds a pair that overlaps, at most [`MAX_CROSSOVER_STEPS`] times. Returns the
/// multipliers once the set is consistent, or `None` if it is not by then or the solve's
/// factorisations reach `budget` first.
///
/// Holding is by multiplier rounds in correction form: from the exact gaps `g` of the current
/// multipliers (the moves they stand for, not the solve's `z`), solve
/// `(M + Σ_A κ_p ∇h_p ∇h_pᵀ) δz = −Σ_A κ_p g_p ∇h_p` and set `δλ_A = −κ (g + J δz)_A`, with
/// `κ_p = `[`PENALTY`]` ρ_p`. Each round is a penalty step (contracting a mode of eigenvalue `e`
/// by `1 / (1 + β e)`) and an iterative refinement at once: the factor's own inaccuracy, about
/// `4 β` times round-off, is corrected by the next round's exact residual.
#[expect(
    clippy::too_many_arguments,
    reason = "the solve's state, passed through as it is"
)]
fn crossover<V: Vector>(
    problem: &Problem<'_, '_, V>,
    cache: &Cache,
    applied: &[f64],
    active: &[bool],
    lambda: &[f64],
    tolerance: f64,
    budget: Budget,
    counts: &mut Counts,
) -> Option<Vec<f64>> {
    let lin = problem.lin;
    let np = lin.len();
    let mut active = active.to_vec();
    let mut lambda: Vec<f64> = (0..np)
        .map(|p| if active[p] { lambda[p] } else { 0.0 })
        .collect();
    let mut w = vec![0.0; np];
    let mut dz = vec![0.0; problem.unknowns()];
    let mut stretch = vec![0.0; np];
    let mut g = vec![0.0; np];
    let gaps = |lambda: &[f64], g: &mut [f64], counts: &mut Counts| {
        lin.gaps_at(&problem.separations(lambda), applied, g);
        counts.passes += 1;
    };
    for _ in 0..MAX_CROSSOVER_STEPS {
        let kappa: Vec<f64> = (0..np)
            .map(|p| {
                if active[p] {
                    PENALTY * problem.rho[p]
                } else {
                    0.0
                }
            })
            .collect();
        if budget.spent(counts.factorisations) {
            return None;
        }
        let factor = problem.factorise(cache, &kappa, budget.cancel, DETACHED_FACTOR_VALUES)?;
        counts.factorisations += 1;
        gaps(&lambda, &mut g, counts);
        for _ in 0..MAX_ROUNDS {
            let residual = (0..np)
                .filter(|&p| active[p])
                .map(|p| g[p].abs())
                .fold(0.0, f64::max);
            if residual <= 0.01 * tolerance {
                break;
            }
            for p in 0..np {
                w[p] = -kappa[p] * g[p];
            }
            // `forces` subtracts M y_a; the correction has no such term.
            problem.forces(&w, &mut dz);
            for (u, x) in dz.iter_mut().enumerate() {
                *x += problem.masses[u / V::DIM] * problem.y_a[u];
            }
            factor.solve(&mut dz);
            problem.stretch(&dz, &mut stretch);
            counts.passes += 2;
            for p in 0..np {
                if active[p] {
                    lambda[p] -= kappa[p] * (g[p] + stretch[p]);
                }
            }
            gaps(&lambda, &mut g, counts);
        }
        let mut changed = false;
        for p in 0..np {
            let keep = if active[p] {
                lambda[p] > -0.1 * tolerance * problem.rho[p]
            } else {
                g[p] < -0.5 * tolerance
            };
            if keep != active[p] {
                changed = true;
                active[p] = keep;
                lambda[p] = 0.0;
            }
        }
        if !changed {
            return Some(lambda.iter().map(|l| l.max(0.0)).collect());
        }
    }
    None
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::dual::tests::{passes_made, row_of_discs};
    use crate::geometry::ContactList;
    use crate::math::DVec2;
    use crate::relaxation::{Method, RelaxParams, Relaxer, momentum};

    fn relax(x: &mut [DVec2], r: &[f64], m: &[f64], tolerance: f64) -> (Vec<DVec2>, u32) {
        let contacts = ContactList::all_pairs(x.len());
        let mut d = vec![DVec2::ZERO; x.len()];
        let params = RelaxParams {
            method: Method::InteriorPoint,
            warm_start: 0.0,
            ..RelaxParams::jacobi(tolerance, 100, 1.0)
        };
        let mut y = x.to_vec();
        let report = Relaxer::new().relax(&mut y, &mut d, r, m, &contacts, &params);
        x.copy_from_slice(&y);
        assert!(report.converged, "{report:?}");
        (d, report.iterations)
    }

    /// The largest difference between two vectors of separations, entry by entry.
    pub(crate) fn largest_difference(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
    }

    /// A solve stopped short by its cap is not applied: the relaxation finishes with `apgd`
    /// on the same linearisation and reaches the same least-displacement state.
    #[test]
    fn a_solve_that_stops_short_hands_over_to_apgd() {
        // A row of 20 touching discs, the first two overlapping: each correction of a
        // crossover can add only the next pair, so it needs more than it may make.
        let x0: Vec<DVec2> = (0..20)
            .map(|k| DVec2::new(if k == 0 { 0.3 } else { k as f64 }, 0.0))
            .collect();
        let r = vec![0.5; 20];
        let m: Vec<f64> = (0..20).map(|k| 1.0 + (k % 3) as f64).collect();
        let tolerance = 1e-9;
        let all = ContactList::all_pairs(20);
        // Cold starts only, so that the interior steps, not `apgd`'s warm start, face the cap.
        TEST_WARM.with(|c| c.set(false));
        let run = |method: Method, cap: u32| {
            TEST_STEP_CAP.with(|c| c.set(cap));
            let mut x = x0.clone();
            let mut d = vec![DVec2::ZERO; x.len()];
            let params = RelaxParams {
                method,
                warm_start: 0.0,
                ..RelaxParams::jacobi(tolerance, 100_000, 1.0)
            };
            let report = Relaxer::new().relax(&mut x, &mut d, &r, &m, &all, &params);
            TEST_STEP_CAP.with(|c| c.set(MAX_INTERIOR_STEPS));
            (x, d, report)
        };
        // With one interior step a solve cannot finish on its own.
        let lin = Linearised::new(&x0, &r, &m, &all);
        TEST_STEP_CAP.with(|c| c.set(1));
        let alone = solve(
            &lin,
            &m,
            &[0.0; 190],
            &mut [0.0; 190],
            tolerance,
            Budget::of(1000),
            &mut None,
        );
        TEST_STEP_CAP.with(|c| c.set(MAX_INTERIOR_STEPS));
        assert!(!alone.converged);
        let (x, d, report) = run(Method::InteriorPoint, 1);
        assert!(
            report.converged && report.max_overlap <= tolerance,
            "{report:?}"
        );
        assert!(momentum(&m, &d).length() < 1e-12);
        let (y, _, full) = run(Method::InteriorPoint, MAX_INTERIOR_STEPS);
        assert!(full.converged);
        let far = x
            .iter()
            .zip(&y)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, f64::max);
        TEST_WARM.with(|c| c.set(true));
        assert!(far < 1e-6, "{far}");
    }

    /// 64 discs of mixed radii on a hexagonal lattice squeezed to 0.9 of a diameter; every
    /// seventh a light bud.
    pub(crate) fn squeezed_patch() -> (Vec<DVec2>, Vec<f64>, Vec<f64>) {
        let x: Vec<DVec2> = (0..64)
            .map(|k| {
                let (a, b) = ((k % 8) as f64, (k / 8) as f64);
                DVec2::new(0.9 * (a + 0.5 * (b % 2.0)), 0.9 * 0.866 * b)
            })
            .collect();
        let r: Vec<f64> = (0..64).map(|k| 0.5 - 0.02 * (k % 5) as f64).collect();
        let m: Vec<f64> = (0..64)
            .map(|k| {
                if k % 7 == 3 {
                    0.01
                } else {
                    1.0 + (k % 3) as f64
                }
            })
            .collect();
        (x, r, m)
    }

    /// A squeezed patch of 64 discs, some of them light buds: the interior steps started from
    /// `apgd`'s warm start reach the state a cold start reaches.
    #[test]
    fn a_warm_start_reaches_the_cold_starts_answer() {
        let (x0, r, m) = squeezed_patch();
        let run = |warm: bool| {
            TEST_WARM.with(|c| c.set(warm));
            let mut x = x0.clone();
            let (d, iterations) = relax(&mut x, &r, &m, 1e-10);
            TEST_WARM.with(|c| c.set(true));
            (d, iterations)
        };
        let (cold, cold_factorisations) = run(false);
        let (warm, warm_factorisations) = run(true);
        assert!(cold_factorisations > 0 && warm_factorisations > 0);
        let far = cold
            .iter()
            .zip(&warm)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, f64::max);
        assert!(far < 1e-7, "{far}");
        assert!(momentum(&m, &warm).length() < 1e-12);
    }

    /// A warm start the interior steps cannot finish from (here: no shift inside at all, so
    /// the overlapping pairs start on the barrier) is followed by a cold one, which reaches the
    /// cold start's answer.
    #[test]
    fn a_warm_start_that_fails_is_followed_by_a_cold_one() {
        let (x0, r, m) = squeezed_patch();
        let tolerance = 1e-10;
        let all = ContactList::all_pairs(64);
        let lin = Linearised::new(&x0, &r, &m, &all);
        let np = lin.len();
        let solve_with = |shift: f64| {
            TEST_WARM_SHIFT.with(|c| c.set(shift));
            let mut mu = vec![0.0; np];
            let report = solve(
                &lin,
                &m,
                &vec![0.0; np],
                &mut mu,
                tolerance,
                Budget::of(1000),
                &mut None,
            );
            TEST_WARM_SHIFT.with(|c| c.set(WARM_SHIFT));
            (report, mu)
        };
        // The failing warm start on its own.
        TEST_WARM_SHIFT.with(|c| c.set(0.0));
        let problem = Problem::new(&lin, &m, &vec![0.0; np]);
        let mut counts = Counts::default();
        let mut mu = vec![0.0; np];
        let Warm::From(guess) = warm_start(
            &problem,
            &vec![0.0; np],
            tolerance,
            Budget::of(1000),
            &mut counts,
            &mut mu,
        ) else {
            panic!("apgd should not finish this patch in its warm-start iterations");
        };
        let cache = Cache::new(64, 2, lin.shared_pairs()).unwrap();
        let alone = interior_point(
            &problem,
            &cache,
            &vec![0.0; np],
            Some(&guess),
            &mut mu,
            tolerance,
            Budget::of(1000),
            &mut counts,
        );
        TEST_WARM_SHIFT.with(|c| c.set(WARM_SHIFT));
        assert!(!alone.converged, "{} factorisations", alone.iterations);
        let (failed_first, mu_after) = solve_with(0.0);
        let (normal, mu_normal) = solve_with(WARM_SHIFT);
        assert!(failed_first.converged && normal.converged);
        let far = largest_difference(&mu_after, &mu_normal);
        assert!(far < 1e-8, "{far}");
    }

    /// A factorisation into the values a dropped factor left in the cache is the same, bit for
    /// bit, as one into fresh memory: faer zeroes them itself, and nothing of the last factor
    /// leaks into the next.
    #[test]
    fn a_recycled_or_detached_factor_is_the_same_as_a_fresh_one() {
        let (x, r, m) = squeezed_patch();
        let contacts = ContactList::all_pairs(x.len());
        let lin = Linearised::new(&x, &r, &m, &contacts);
        let problem = Problem {
            lin: &lin,
            masses: &m,
            rho: Vec::new(),
            y_a: Vec::new(),
        };
        let np = lin.len();
        let first: Vec<f64> = (0..np).map(|p| 10f64.powi((p % 7) as i32 - 3)).collect();
        let second: Vec<f64> = (0..np).map(|p| 1.0 + (p % 5) as f64).collect();
        let b: Vec<f64> = (0..2 * x.len()).map(|u| (u % 11) as f64 - 5.0).collect();
        // Detached (on a thread of its own, with a token that is never raised) or not.
        static LOWERED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
        let solve_with = |cache: &Cache, weight: &[f64], detach_at: usize| {
            let factor = problem
                .factorise(cache, weight, Cancel::on(&LOWERED), detach_at)
                .expect("positive definite");
            let mut y = b.clone();
            factor.solve(&mut y);
            y
        };
        let solve = |cache: &Cache, weight: &[f64]| solve_with(cache, weight, usize::MAX);
        let recycled = Cache::new(x.len(), 2, lin.shared_pairs()).expect("pattern");
        drop(solve(&recycled, &first));
        assert!(
            !recycled.spare.lock().expect("unpoisoned").is_empty(),
            "the first factor's values went back to the cache"
        );
        let again = solve(&recycled, &second);
        let fresh = solve(
            &Cache::new(x.len(), 2, lin.shared_pairs()).expect("pattern"),
            &second,
        );
        assert!(
            again
                .iter()
                .zip(&fresh)
                .all(|(a, f)| a.to_bits() == f.to_bits())
        );
        let detached = solve_with(&recycled, &second, 0);
        assert!(
            detached
                .iter()
                .zip(&fresh)
                .all(|(a, f)| a.to_bits() == f.to_bits()),
            "a factorisation on its own thread gives the same bits"
        );
    }

    /// Where `apgd`'s warm start already passes the test (one pair: its first step is exact),
    /// the solve makes no factorisation.
    #[test]
    fn an_answer_the_warm_start_finds_needs_no_factorisation() {
        let mut x = vec![DVec2::new(0.0, 0.0), DVec2::new(1.5, 0.0)];
        let (r, m) = (vec![1.0, 1.0], vec![1.0, 3.0]);
        let (d, factorisations) = relax(&mut x, &r, &m, 1e-12);
        assert_eq!(factorisations, 0);
        assert!((d[0].x + 0.375).abs() < 1e-12, "{d:?}");
        TEST_WARM.with(|c| c.set(false));
        let mut x = vec![DVec2::new(0.0, 0.0), DVec2::new(1.5, 0.0)];
        let (cold, factorisations) = relax(&mut x, &r, &m, 1e-12);
        TEST_WARM.with(|c| c.set(true));
        assert!(factorisations > 0);
        assert!((cold[0].x + 0.375).abs() < 1e-12, "{cold:?}");
    }

    #[test]
    fn two_grains_move_by_the_papers_mass_shares() {
        // Overlap 0.5 along x; the lighter grain takes m_j / (m_i + m_j) = 3/4 of it.
        let mut x = vec![DVec2::new(0.0, 0.0), DVec2::new(1.5, 0.0)];
        let (r, m) = (vec![1.0, 1.0], vec![1.0, 3.0]);
        let (d, _) = relax(&mut x, &r, &m, 1e-12);
        assert!((d[0].x + 0.375).abs() < 1e-12, "{d:?}");
        assert!((d[1].x - 0.125).abs() < 1e-12, "{d:?}");
        assert!(d[0].y.abs() < 1e-15 && d[1].y.abs() < 1e-15);
        assert!(momentum(&m, &d).length() < 1e-15);
    }

    #[test]
    fn a_pair_with_a_gap_is_not_pulled() {
        // Three in a row: 0–1 overlap by 0.2, 1–2 apart by 0.5. The barrier starts every pair
        // with a separation; the answer must hold none on 1–2 and leave grain 2 where it is.
        let mut x = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(1.8, 0.0),
            DVec2::new(4.3, 0.0),
        ];
        let (r, m) = (vec![1.0; 3], vec![1.0; 3]);
        let (d, _) = relax(&mut x, &r, &m, 1e-12);
        assert!(
            (d[0].x + 0.1).abs() < 1e-12 && (d[1].x - 0.1).abs() < 1e-12,
            "{d:?}"
        );
        assert_eq!(d[2], DVec2::ZERO);
    }

    #[test]
    fn the_assembled_matrix_is_mass_plus_penalised_normals() {
        // Four grains, five pairs, in 2-D: compare K v with M v + Σ κ n (nᵀ (v_i − v_j)) at
        // both ends, for the lower triangle read as symmetric.
        let x = [
            DVec2::new(0.0, 0.0),
            DVec2::new(1.9, 0.2),
            DVec2::new(0.3, 1.8),
            DVec2::new(2.1, 2.0),
        ];
        let r = [1.0; 4];
        let m = [1.0, 2.0, 0.5, 3.0];
        let contacts = ContactList::new(4, vec![[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]);
        let lin = Linearised::new(&x, &r, &m, &contacts);
        let cache = Cache::new(4, 2, &contacts.pairs).expect("pattern");
        let kappa = [1.0, 0.0, 2.5, 4.0, 0.5];
        let values = cache.assemble(&lin, &m, &kappa);
        let v: Vec<f64> = (0..8).map(|k| 0.3 + k as f64 * 0.7).collect();
        let mut expected: Vec<f64> = (0..8).map(|u| m[u / 2] * v[u]).collect();
        for (p, &[i, j]) in contacts.pairs.iter().enumerate() {
            let n = lin.normal(p);
            let (i, j) = (i as usize, j as usize);
            let s = n.x * (v[2 * i] - v[2 * j]) + n.y * (v[2 * i + 1] - v[2 * j + 1]);
            expected[2 * i] += kappa[p] * s * n.x;
            expected[2 * i + 1] += kappa[p] * s * n.y;
            expected[2 * j] -= kappa[p] * s * n.x;
            expected[2 * j + 1] -= kappa[p] * s * n.y;
        }
        // The values are the lower triangle of `P K Pᵀ`, the matrix the factorisation reads:
        // its row `k` is row `fwd[k]` of `K`.
        let (fwd, _) = cache.symbolic.perm().expect("an AMD order").arrays();
        assert!(
            fwd.iter().enumerate().any(|(k, &u)| u as usize != k),
            "a trivial order"
        );
        let col_ptr = cache.permuted.col_ptr();
        let row_idx = cache.permuted.row_idx();
        let mut pkv = [0.0; 8];
        for c in 0..8 {
            for e in col_ptr[c] as usize..col_ptr[c + 1] as usize {
                let row = row_idx[e] as usize;
                assert!(row >= c, "an entry above the diagonal");
                pkv[row] += values[e] * v[fwd[c] as usize];
                if row != c {
                    pkv[c] += values[e] * v[fwd[row] as usize];
                }
            }
        }
        for k in 0..8 {
            let u = fwd[k] as usize;
            assert!(
                (pkv[k] - expected[u]).abs() < 1e-12,
                "{k} ({u}): {} vs {}",
                pkv[k],
                expected[u]
            );
        }
    }

    #[test]
    fn the_warm_start_runs_twice_the_root_of_the_grains_and_at_least_the_floor() {
        assert_eq!(warm_iterations(1), WARM_ITERATIONS);
        assert_eq!(warm_iterations(2500), WARM_ITERATIONS);
        assert_eq!(warm_iterations(10_000), 200);
        // 2 √10 001 = 200.01: rounded up.
        assert_eq!(warm_iterations(10_001), 201);
        assert_eq!(warm_iterations(1 << 20), 2048);
    }

    #[test]
    fn the_step_stops_where_a_slack_or_a_multiplier_would_reach_zero() {
        // Nothing decreasing: the full step.
        assert_eq!(
            max_step(&[1.0, 2.0], &[0.0, 3.0], &[1.0, 1.0], &[0.0, 0.5]),
            1.0
        );
        // The first slack reaches zero at a quarter, the second multiplier at a half.
        assert_eq!(
            max_step(&[1.0, 2.0], &[-4.0, 1.0], &[1.0, 1.0], &[0.0, -2.0]),
            0.25
        );
        assert_eq!(
            max_step(&[1.0, 2.0], &[-1.0, 1.0], &[1.0, 1.0], &[0.0, -2.0]),
            0.5
        );
    }

    /// The solve minimises the displacement from before the separations already applied:
    /// on a row of discs (every normal along `x`, so the linearisation is exact), a solve from
    /// a state pushed on by separations `a`, with `a` given as applied, returns the separations
    /// a solve from the first state returns, pulling back what was pushed too far. Cold (the
    /// interior steps and the crossover) and warm (`apgd`'s start) alike.
    #[test]
    fn separations_already_applied_are_counted_in_the_displacement() {
        let (x0, r, m) = row_of_discs();
        let all = ContactList::all_pairs(6);
        let np = all.pairs.len();
        let tolerance = 1e-11;
        let run = |lin: &Linearised<'_, DVec2>, applied: &[f64], warm: bool| {
            TEST_WARM.with(|c| c.set(warm));
            let mut mu = vec![0.0; np];
            let report = solve(
                lin,
                &m,
                applied,
                &mut mu,
                tolerance,
                Budget::of(1000),
                &mut None,
            );
            TEST_WARM.with(|c| c.set(true));
            assert!(report.converged, "{report:?}");
            (mu, report)
        };
        let lin0 = Linearised::new(&x0, &r, &m, &all);
        let (mu0, cold0) = run(&lin0, &vec![0.0; np], false);
        assert!(cold0.iterations > 0, "the interior steps ran");
        assert!(mu0.iter().any(|&m| m > 0.1), "{mu0:?}");
        // Push on: every pair half as far again as needed, and a little more.
        let a: Vec<f64> = mu0.iter().map(|m| 1.5 * m + 0.02).collect();
        let x1: Vec<DVec2> = x0.iter().zip(lin0.moves(&a)).map(|(x, d)| *x + d).collect();
        let lin1 = Linearised::new(&x1, &r, &m, &all);
        for warm in [false, true] {
            let (mu1, report) = run(&lin1, &a, warm);
            let far = largest_difference(&mu0, &mu1);
            assert!(far < 1e-9, "warm {warm}: {far}, {report:?}");
            // And it says so itself: its separations pass the test at `a`.
            let mut gap = vec![0.0; np];
            lin1.gaps_at(&mu1, &a, &mut gap);
            let (worst, held) = test(&mu1, &gap);
            assert!(worst <= tolerance && held <= tolerance, "{worst} {held}");
        }
    }

    /// On a squeezed patch given separations far beyond its answer as applied, whatever path
    /// the solve takes, what it returns passes the solvers' whole test there: no overlap, and
    /// no pair holding a separation with a gap.
    #[test]
    fn an_answer_from_far_beyond_passes_both_halves_of_the_test() {
        let (x, r, m) = squeezed_patch();
        let all = ContactList::all_pairs(64);
        let lin = Linearised::new(&x, &r, &m, &all);
        let np = lin.len();
        let tolerance = 1e-10;
        for scale in [0.05, 0.5, 5.0] {
            let applied: Vec<f64> = (0..np).map(|p| scale * (p % 3) as f64).collect();
            let mut mu = vec![0.0; np];
            let report = solve(
                &lin,
                &m,
                &applied,
                &mut mu,
                tolerance,
                Budget::of(1000),
                &mut None,
            );
            assert!(report.converged, "{report:?}");
            let mut gap = vec![0.0; np];
            lin.gaps_at(&mu, &applied, &mut gap);
            let (worst, held) = test(&mu, &gap);
            assert!(worst <= tolerance, "scale {scale}: overlap {worst}");
            assert!(held <= tolerance, "scale {scale}: held gap {held}");
        }
    }

    /// Given the answer's own active set, a crossover holds it in one factorisation and
    /// returns the answer's separations `λ / ρ`, from the answer's multipliers or from half
    /// of them (the multiplier rounds make up the rest).
    #[test]
    fn a_crossover_from_the_answers_active_set_returns_the_answer() {
        let (x, r, m) = squeezed_patch();
        let all = ContactList::all_pairs(64);
        let lin = Linearised::new(&x, &r, &m, &all);
        let np = lin.len();
        let tolerance = 1e-10;
        let zeros = vec![0.0; np];
        let mut answer = vec![0.0; np];
        assert!(
            solve(
                &lin,
                &m,
                &zeros,
                &mut answer,
                tolerance,
                Budget::of(1000),
                &mut None
            )
            .converged
        );
        let problem = Problem::new(&lin, &m, &zeros);
        assert!(problem.rho.iter().any(|&r| (r - 1.0).abs() > 0.1));
        let holding: Vec<bool> = answer.iter().map(|&a| a > 0.0).collect();
        let cache = Cache::new(64, 2, lin.shared_pairs()).expect("pattern");
        for scale in [1.0, 0.5] {
            let lambda: Vec<f64> = (0..np)
                .map(|p| scale * problem.rho[p] * answer[p])
                .collect();
            let mut counts = Counts::default();
            let mut mu = vec![0.0; np];
            let report = try_crossover(
                &problem,
                &cache,
                &zeros,
                &holding,
                &lambda,
                tolerance,
                Budget::of(1000),
                &mut counts,
                &mut mu,
            )
            .expect("the answer's set is consistent");
            assert!(report.converged);
            assert_eq!(report.iterations, 1, "one factorisation");
            let far = largest_difference(&mu, &answer);
            assert!(far < 1e-8, "scale {scale}: {far}");
        }
    }

    /// A solve on the list its cache was built for keeps the cache (its symbolic factorisation
    /// and pattern); a list with other pairs, or of another dimension, gets a new one.
    #[test]
    fn a_solve_on_the_same_list_keeps_its_symbolic_factorisation() {
        let (x, r, m) = squeezed_patch();
        let all = ContactList::all_pairs(64);
        let lin = Linearised::new(&x, &r, &m, &all);
        let np = lin.len();
        let zeros = vec![0.0; np];
        fn solved<V: Vector>(
            lin: &Linearised<'_, V>,
            m: &[f64],
            zeros: &[f64],
            mu: &mut [f64],
            cache: &mut Option<Cache>,
        ) -> bool {
            solve(lin, m, zeros, mu, 1e-10, Budget::of(1000), cache).converged
        }
        let mut cache = None;
        let pattern =
            |cache: &Option<Cache>| cache.as_ref().expect("a cache").permuted.row_idx().as_ptr();
        let mut mu = vec![0.0; np];
        TEST_WARM.with(|c| c.set(false));
        assert!(solved(&lin, &m, &zeros, &mut mu, &mut cache));
        let first = pattern(&cache);
        // A rebuilt list with the same pairs.
        let again = ContactList::all_pairs(64);
        let lin_again = Linearised::new(&x, &r, &m, &again);
        assert!(solved(&lin_again, &m, &zeros, &mut mu, &mut cache));
        assert_eq!(pattern(&cache), first, "the same pattern, kept");
        // The same pairs in 3-D: another pattern.
        let x3: Vec<crate::math::DVec3> = x
            .iter()
            .map(|p| crate::math::DVec3::new(p.x, p.y, 0.0))
            .collect();
        let lin3 = Linearised::new(&x3, &r, &m, &again);
        assert!(solved(&lin3, &m, &zeros, &mut mu, &mut cache));
        TEST_WARM.with(|c| c.set(true));
        assert_eq!(cache.as_ref().expect("a cache").dim, 3);
        assert_ne!(
            pattern(&cache),
            first,
            "a pattern for three unknowns a grain"
        );
    }

    /// The work a solve reports: where `apgd`'s warm start finishes, its passes and the one
    /// of the test, and no factorisation.
    #[test]
    fn a_warm_finish_reports_apgds_passes_and_the_tests() {
        let x = vec![DVec2::new(0.0, 0.0), DVec2::new(1.5, 0.0)];
        let (r, m) = (vec![1.0, 1.0], vec![1.0, 3.0]);
        let all = ContactList::all_pairs(2);
        let lin = Linearised::new(&x, &r, &m, &all);
        let mut alone = vec![0.0];
        let apgd =
            crate::dual::solve_apgd(&lin, &[0.0], &mut alone, 1e-12, Budget::of(WARM_ITERATIONS));
        assert!(apgd.converged && apgd.products > 1);
        let mut mu = vec![0.0];
        let report = solve(
            &lin,
            &m,
            &[0.0],
            &mut mu,
            1e-12,
            Budget::of(1000),
            &mut None,
        );
        assert!(report.converged);
        assert_eq!(report.iterations, 0);
        assert_eq!(report.products, apgd.products + 1);
        assert_eq!(mu, alone);
    }

    /// With its own shift, the warm start on the squeezed patch is finished by the interior
    /// steps, with no cold start after it: the solve makes exactly the factorisations of the
    /// interior steps from `apgd`'s guess.
    #[test]
    fn the_default_warm_start_is_finished_without_a_cold_one() {
        let (x, r, m) = squeezed_patch();
        let tolerance = 1e-10;
        let all = ContactList::all_pairs(64);
        let lin = Linearised::new(&x, &r, &m, &all);
        let np = lin.len();
        let zeros = vec![0.0; np];
        let problem = Problem::new(&lin, &m, &zeros);
        let mut counts = Counts::default();
        let mut mu = vec![0.0; np];
        let Warm::From(guess) = warm_start(
            &problem,
            &zeros,
            tolerance,
            Budget::of(1000),
            &mut counts,
            &mut mu,
        ) else {
            panic!("apgd should not finish this patch in its warm-start iterations");
        };
        let cache = Cache::new(64, 2, lin.shared_pairs()).expect("pattern");
        let alone = interior_point(
            &problem,
            &cache,
            &zeros,
            Some(&guess),
            &mut mu,
            tolerance,
            Budget::of(1000),
            &mut counts,
        );
        assert!(alone.converged, "{alone:?}");
        let mut whole = vec![0.0; np];
        let report = solve(
            &lin,
            &m,
            &zeros,
            &mut whole,
            tolerance,
            Budget::of(1000),
            &mut None,
        );
        assert!(report.converged);
        assert_eq!(
            report.iterations, alone.iterations,
            "no cold start after it"
        );
        assert_eq!(whole, mu);
    }

    /// The test a warm start or a crossover must pass has two halves, and each refuses on its
    /// own: an overlap left where no pair holds a separation, or a pair held apart with a gap
    /// and no overlap anywhere.
    #[test]
    fn the_test_refuses_an_overlap_and_a_held_gap_each_on_its_own() {
        // Overlap 0.5 along x; the answer is a separation of 0.5.
        let x = vec![DVec2::new(0.0, 0.0), DVec2::new(1.5, 0.0)];
        let (r, m) = (vec![1.0, 1.0], vec![1.0, 3.0]);
        let all = ContactList::all_pairs(2);
        let lin = Linearised::new(&x, &r, &m, &all);
        let problem = Problem::new(&lin, &m, &[0.0]);
        let mut counts = Counts::default();
        let mut check = |trial: f64| passes(&problem, &[0.0], &[trial], 1e-12, &mut counts);
        assert_eq!(check(0.0), None, "an overlap, nothing held");
        assert_eq!(check(2.0), None, "no overlap, a gap of 1.5 held");
        assert_eq!(check(0.5), Some(0.0));
        assert_eq!(counts.passes, 3);
    }

    /// The interior steps' own efficiency, which the answer's test cannot see (a slower
    /// centring, a worse start or a crossover tried at the wrong time still ends at the answer):
    /// on the squeezed patch, cold or from `apgd`'s start, with or without separations applied,
    /// Mehrotra's steps and the crossover finish in 13 to 19 factorisations (session 21). The
    /// bound is 20: a change that needs more should say so here and in `docs/performance.md`.
    #[test]
    fn mehrotras_steps_finish_the_squeezed_patch_in_few_factorisations() {
        let (x, r, m) = squeezed_patch();
        let all = ContactList::all_pairs(64);
        let lin = Linearised::new(&x, &r, &m, &all);
        let np = lin.len();
        for tolerance in [1e-6, 1e-10, 1e-12] {
            for warm in [false, true] {
                for scale in [0.0, 0.05] {
                    let applied: Vec<f64> = (0..np).map(|p| scale * (p % 3) as f64).collect();
                    TEST_WARM.with(|c| c.set(warm));
                    let mut mu = vec![0.0; np];
                    let (report, made) = passes_made(|| {
                        solve(
                            &lin,
                            &m,
                            &applied,
                            &mut mu,
                            tolerance,
                            Budget::of(1000),
                            &mut None,
                        )
                    });
                    TEST_WARM.with(|c| c.set(true));
                    assert!(
                        report.converged && (1..=20).contains(&report.iterations),
                        "tolerance {tolerance}, warm {warm}, applied {scale}: {report:?}"
                    );
                    // And the passes it reports are the passes it made (the bench's pair
                    // visits), counted where each is made.
                    assert_eq!(report.products, made, "tolerance {tolerance}, warm {warm}");
                }
            }
        }
    }
}
