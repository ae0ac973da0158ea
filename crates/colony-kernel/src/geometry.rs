//! Contact geometry: overlap (seed Eq. 1), the contact normal (seed Eq. 4), and contact
//! detection.
//!
//! Pairs are stored as `[i, j]` with `i < j`, sorted, so every consumer visits them in one
//! deterministic order.

use std::sync::{Arc, OnceLock};

use crate::cancel::Cancel;
use crate::math::Vector;

/// A candidate contact between grains `pair[0] < pair[1]` (indices into the kernel's slices).
pub type Pair = [u32; 2];

/// Overlap `ξ_ij = max(0, R_i + R_j − |r_i − r_j|)` (seed Eq. 1).
#[must_use]
pub fn overlap<V: Vector>(xi: V, xj: V, ri: f64, rj: f64) -> f64 {
    (ri + rj - (xi - xj).length()).max(0.0)
}

/// The unit normal from `xj` to `xi` (seed Eq. 4) and the centre distance.
///
/// Coincident centres have no normal; the documented, deterministic fallback is the first axis
/// ([`Vector::UNIT_X`]), so the lower-indexed grain of the pair is pushed along +x. No NaN can
/// come out of this function for finite input.
#[must_use]
pub fn normal_and_distance<V: Vector>(xi: V, xj: V) -> (V, f64) {
    let d = xi - xj;
    let dist = d.length();
    if dist > 0.0 && dist.is_finite() {
        (d * (1.0 / dist), dist)
    } else {
        (V::UNIT_X, 0.0)
    }
}

/// Every pair `i < j` of `n` grains, in lexicographic order: the detection used by small scenes,
/// which need no grid and no rebuild criterion since no contact can be missed.
///
/// # Panics
/// Panics if `n` exceeds `u32::MAX`.
#[must_use]
pub fn all_pairs(n: usize) -> Vec<Pair> {
    let n = u32::try_from(n).expect("grain count fits in u32");
    let mut pairs = Vec::with_capacity((n as usize) * (n as usize).saturating_sub(1) / 2);
    for i in 0..n {
        for j in (i + 1)..n {
            pairs.push([i, j]);
        }
    }
    pairs
}

/// The pairs that actually overlap (`ξ > 0`), found by brute force: the reference that every
/// faster detector must reproduce exactly.
#[must_use]
pub fn overlapping_pairs_brute_force<V: Vector>(positions: &[V], radii: &[f64]) -> Vec<Pair> {
    all_pairs(positions.len())
        .into_iter()
        .filter(|&[i, j]| {
            let (i, j) = (i as usize, j as usize);
            overlap(positions[i], positions[j], radii[i], radii[j]) > 0.0
        })
        .collect()
}

/// Largest overlap over `pairs`, with the first pair (in slice order) attaining it.
#[must_use]
pub fn max_overlap<V: Vector>(
    positions: &[V],
    radii: &[f64],
    pairs: &[Pair],
) -> (f64, Option<Pair>) {
    let mut best = (0.0, None);
    for &[i, j] in pairs {
        let (a, b) = (i as usize, j as usize);
        let xi = overlap(positions[a], positions[b], radii[a], radii[b]);
        if xi > best.0 {
            best = (xi, Some([i, j]));
        }
    }
    best
}

/// For each grain, the pairs it belongs to, as a compressed sparse row table.
///
/// The gather step of every pair kernel walks these lists in a fixed order, so per-grain sums
/// are bit-identical whatever the number of threads that computed the per-pair terms.
#[derive(Clone, Debug, Default)]
pub struct Incidence {
    /// `offsets[k]..offsets[k + 1]` indexes `entries` for grain `k`.
    pub offsets: Vec<u32>,
    /// Pair index `p` and whether the grain is the pair's first (`i`) member, packed as
    /// `p << 1 | first` (4 bytes an entry, half of a `(u32, bool)`): read them with [`Self::of`].
    pub entries: Vec<u32>,
}

impl Incidence {
    /// Builds the table for `n` grains from sorted or unsorted `pairs`.
    ///
    /// # Panics
    /// Panics if a pair names a grain `>= n` or there are more than `2³¹ − 1` pairs.
    #[must_use]
    pub fn new(n: usize, pairs: &[Pair]) -> Self {
        let mut counts = vec![0u32; n + 1];
        for &[i, j] in pairs {
            counts[i as usize + 1] += 1;
            counts[j as usize + 1] += 1;
        }
        for k in 0..n {
            counts[k + 1] += counts[k];
        }
        let offsets = counts;
        let mut fill = offsets.clone();
        let mut entries = vec![0u32; 2 * pairs.len()];
        for (p, &[i, j]) in pairs.iter().enumerate() {
            let p = u32::try_from(p)
                .ok()
                .filter(|&p| p < 1 << 31)
                .expect("pair count fits in 31 bits");
            entries[fill[i as usize] as usize] = p << 1 | 1;
            fill[i as usize] += 1;
            entries[fill[j as usize] as usize] = p << 1;
            fill[j as usize] += 1;
        }
        Self { offsets, entries }
    }

    /// The incidence list of grain `k`: each pair index, and whether `k` is its first member.
    #[must_use]
    pub fn of(&self, k: usize) -> impl ExactSizeIterator<Item = (u32, bool)> + '_ {
        self.entries[self.offsets[k] as usize..self.offsets[k + 1] as usize]
            .iter()
            .map(|&e| (e >> 1, e & 1 == 1))
    }

    /// Grain `k`'s pair indices, each with its value in `per_entry` (one value per entry of
    /// the table, in the table's order: a signed share, say), in incidence order.
    pub(crate) fn of_with<'a, T: Copy>(
        &'a self,
        k: usize,
        per_entry: &'a [T],
    ) -> impl Iterator<Item = (usize, T)> + 'a {
        let range = self.offsets[k] as usize..self.offsets[k + 1] as usize;
        self.entries[range.clone()]
            .iter()
            .zip(&per_entry[range])
            .map(|(&e, &v)| ((e >> 1) as usize, v))
    }

    /// Number of grains the table covers.
    #[must_use]
    pub fn grains(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
}

/// Contact candidates, with their incidence table and an edge colouring built on first use:
/// what every pair kernel takes.
///
/// The dual methods, Jacobi, FIRE and the contact force walk the incidence table; the coloured
/// sweeps (`pgs`, Gauss–Seidel, multilevel) walk the colours. Neither is needed by every
/// solver, so each is built the first time it is asked for (the same table whichever thread
/// asks first) and a scene pays only for what its solver reads.
#[derive(Clone, Debug, Default)]
pub struct ContactList {
    /// Candidate pairs, `i < j`, sorted. Shared, not copied, by what must know later which
    /// list its state belongs to (the relaxer's warm start, the interior point's pattern).
    pub pairs: Arc<[Pair]>,
    /// Grain count the list was built for.
    grains: usize,
    /// Per-grain incidence of `pairs`, built by [`Self::incidence`].
    incidence: OnceLock<Incidence>,
    /// The colouring of `pairs`, built by [`Self::colours`].
    colours: OnceLock<Vec<Vec<u32>>>,
}

impl ContactList {
    /// The list for `n` grains and these `pairs`.
    ///
    /// # Panics
    /// Panics if a pair names a grain `>= n`.
    #[must_use]
    pub fn new(n: usize, pairs: Vec<Pair>) -> Self {
        if let Some(&[i, j]) = pairs.iter().find(|&&[i, j]| i.max(j) as usize >= n) {
            panic!("pair [{i}, {j}] names a grain beyond the {n} of the list");
        }
        Self {
            pairs: pairs.into(),
            grains: n,
            incidence: OnceLock::new(),
            colours: OnceLock::new(),
        }
    }

    /// Every pair of `n` grains.
    #[must_use]
    pub fn all_pairs(n: usize) -> Self {
        Self::new(n, all_pairs(n))
    }

    /// Grain count the list was built for.
    #[must_use]
    pub fn grains(&self) -> usize {
        self.grains
    }

    /// Per-grain incidence of [`Self::pairs`] ([`Incidence::new`]), built on the first call.
    ///
    /// # Panics
    /// Panics if there are more than `2³¹ − 1` pairs.
    #[must_use]
    pub fn incidence(&self) -> &Incidence {
        self.incidence
            .get_or_init(|| Incidence::new(self.grains, &self.pairs))
    }

    /// Pair indices grouped so that no two pairs of a group share a grain ([`colour_pairs`]),
    /// built on the first call.
    #[must_use]
    pub fn colours(&self) -> &[Vec<u32>] {
        self.colours
            .get_or_init(|| colour_pairs(self.grains, &self.pairs))
    }
}

/// Whether `kept` (pairs some state was built for) holds the same pairs as a contact list's
/// `list`; if so, `kept` now shares `list`'s, so a rebuilt list with unchanged pairs leaves no
/// second copy behind.
pub(crate) fn adopt_if_same(kept: &mut Arc<[Pair]>, list: &Arc<[Pair]>) -> bool {
    let same = Arc::ptr_eq(kept, list) || **kept == **list;
    if same {
        *kept = Arc::clone(list);
    }
    same
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{DVec2, DVec3};

    #[test]
    fn overlap_is_zero_apart_and_positive_inside() {
        let a = DVec2::new(0.0, 0.0);
        assert_eq!(overlap(a, DVec2::new(3.0, 0.0), 1.0, 1.0), 0.0);
        assert_eq!(overlap(a, DVec2::new(2.0, 0.0), 1.0, 1.0), 0.0);
        assert!((overlap(a, DVec2::new(1.5, 0.0), 1.0, 1.0) - 0.5).abs() < 1e-15);
        let b = DVec3::new(0.0, 0.0, 1.0);
        assert!((overlap(DVec3::ZERO, b, 0.75, 0.75) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn normal_points_from_j_to_i_and_falls_back_on_coincidence() {
        let (n, d) = normal_and_distance(DVec2::new(0.0, 2.0), DVec2::ZERO);
        assert_eq!(n, DVec2::Y);
        assert_eq!(d, 2.0);
        let (n, d) = normal_and_distance(DVec3::ONE, DVec3::ONE);
        assert_eq!(n, DVec3::X);
        assert_eq!(d, 0.0);
    }

    #[test]
    fn all_pairs_are_sorted_and_complete() {
        assert_eq!(all_pairs(3), vec![[0, 1], [0, 2], [1, 2]]);
        assert!(all_pairs(1).is_empty());
        assert_eq!(all_pairs(10).len(), 45);
    }

    #[test]
    fn incidence_lists_each_pair_twice_in_order() {
        let pairs = all_pairs(3);
        let inc = Incidence::new(3, &pairs);
        let of = |k| inc.of(k).collect::<Vec<_>>();
        assert_eq!(of(0), [(0, true), (1, true)]);
        assert_eq!(of(1), [(0, false), (2, true)]);
        assert_eq!(of(2), [(1, false), (2, false)]);
        assert_eq!(inc.grains(), 3);
    }

    #[test]
    fn a_list_builds_its_incidence_and_colours_only_when_asked() {
        let pairs = vec![[0, 1], [0, 3], [1, 2], [2, 3]];
        let list = ContactList::new(5, pairs.clone());
        assert_eq!(list.grains(), 5);
        assert!(list.incidence.get().is_none() && list.colours.get().is_none());
        assert_eq!(list.colours(), colour_pairs(5, &pairs));
        assert!(
            list.incidence.get().is_none(),
            "colours alone build no incidence"
        );
        let eager = Incidence::new(5, &pairs);
        assert_eq!(list.incidence().offsets, eager.offsets);
        assert_eq!(list.incidence().entries, eager.entries);
    }

    #[test]
    #[should_panic(expected = "names a grain beyond")]
    fn a_list_refuses_a_pair_beyond_its_grains() {
        let _ = ContactList::new(2, vec![[0, 2]]);
    }

    #[test]
    fn the_largest_overlap_names_its_first_pair_and_touching_is_none() {
        // 0–1 and 2–3 overlap by 0.5 each, 4–5 just touch.
        let x = [0.0, 1.5, 10.0, 11.5, 20.0, 22.0].map(|x| DVec2::new(x, 0.0));
        let r = [1.0; 6];
        assert_eq!(
            max_overlap(&x, &r, &[[4, 5], [0, 1], [2, 3]]),
            (0.5, Some([0, 1]))
        );
        assert_eq!(max_overlap(&x, &r, &[[4, 5]]), (0.0, None));
        assert_eq!(max_overlap::<DVec2>(&[], &[], &[]), (0.0, None));
    }

    #[test]
    fn kept_pairs_adopt_a_lists_equal_pairs_and_keep_other_ones() {
        let list: Arc<[Pair]> = Arc::from(vec![[0, 1], [1, 2]]);
        // Equal content in another allocation: shared afterwards.
        let mut kept: Arc<[Pair]> = Arc::from(vec![[0, 1], [1, 2]]);
        assert!(adopt_if_same(&mut kept, &list));
        assert!(Arc::ptr_eq(&kept, &list));
        // Already the list's own: still shared.
        assert!(adopt_if_same(&mut kept, &list));
        assert!(Arc::ptr_eq(&kept, &list));
        // Other pairs: kept as they are.
        let mut other: Arc<[Pair]> = Arc::from(vec![[0, 2]]);
        let before = Arc::clone(&other);
        assert!(!adopt_if_same(&mut other, &list));
        assert!(Arc::ptr_eq(&other, &before));
    }
}

/// A permutation of the grains along a Z-order (Morton) curve over cells of side `cell`:
/// `order[k]` is the grain to put at position `k`. Grains near in space get near indices, so
/// the gathers of every pair kernel stay in the caches and the pairs one thread works on touch
/// grains few other pairs of another thread touch. Ties (one cell) keep index order, so the
/// permutation is a pure function of the input.
///
/// # Panics
/// Panics if there are more than `u32::MAX` grains.
#[must_use]
pub fn spatial_order<V: Vector>(positions: &[V], cell: f64) -> Vec<u32> {
    let n = u32::try_from(positions.len()).expect("grain count fits in u32");
    let mut lo = [f64::INFINITY; 3];
    for x in positions {
        for (a, l) in lo.iter_mut().enumerate().take(V::DIM) {
            *l = l.min(x.component(a));
        }
    }
    let bits = 63 / V::DIM as u32;
    let top = (1u64 << bits) - 1;
    let cell = if cell > 0.0 && cell.is_finite() {
        cell
    } else {
        1.0
    };
    let key = |x: &V| -> u64 {
        let mut k = 0u64;
        for (a, l) in lo.iter().enumerate().take(V::DIM) {
            let c = ((x.component(a) - l) / cell).floor();
            let c = if c.is_finite() {
                (c.max(0.0) as u64).min(top)
            } else {
                0
            };
            k |= spread(c, V::DIM) << a;
        }
        k
    };
    let mut keyed: Vec<(u64, u32)> = positions
        .iter()
        .zip(0..n)
        .map(|(x, i)| (key(x), i))
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// The bits of `c` spread `d` apart (bit `b` of `c` to bit `d · b`).
fn spread(c: u64, d: usize) -> u64 {
    let mut out = 0;
    for b in 0..(64 / d) {
        out |= ((c >> b) & 1) << (d * b);
    }
    out
}

/// Every pair whose surfaces are closer than `skin` (`|x_i − x_j| < R_i + R_j + skin`), found
/// with a uniform cell grid: grains are counting-sorted into cells of side `2 R_max + skin`, and
/// each grain looks at its own and the adjacent cells (9 in 2-D, 27 in 3-D). O(N) for bounded
/// density. The result is sorted, so it equals the brute-force list exactly.
///
/// # Panics
/// Panics if the slices disagree in length or hold more than `u32::MAX` grains.
#[must_use]
pub fn grid_pairs<V: Vector>(positions: &[V], radii: &[f64], skin: f64) -> Vec<Pair> {
    grid_pairs_until(positions, radii, skin, Cancel::NEVER).expect("never cancelled")
}

/// [`grid_pairs`], polling `cancel` once a grain: `None` if it was raised before the list was
/// complete (the grains after it are skipped, so a cancelled search ends within microseconds).
///
/// # Panics
/// As [`grid_pairs`].
#[must_use]
pub fn grid_pairs_until<V: Vector>(
    positions: &[V],
    radii: &[f64],
    skin: f64,
    cancel: Cancel,
) -> Option<Vec<Pair>> {
    use rayon::prelude::*;
    assert_eq!(positions.len(), radii.len());
    let n = positions.len();
    if n < 2 {
        return Some(Vec::new());
    }
    let r_max = radii.iter().copied().fold(0.0, f64::max);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for x in positions {
        for k in 0..V::DIM {
            lo[k] = lo[k].min(x.component(k));
            hi[k] = hi[k].max(x.component(k));
        }
    }
    // Cells no smaller than the reach; coarser if a sparse scene would need too many.
    let mut cell = (2.0 * r_max + skin).max(f64::MIN_POSITIVE);
    let budget = (4 * n).max(64) as f64;
    loop {
        let count: f64 = (0..V::DIM)
            .map(|k| ((hi[k] - lo[k]) / cell).floor() + 1.0)
            .product();
        if count <= budget {
            break;
        }
        cell *= 2.0;
    }
    let dims: Vec<usize> = (0..V::DIM)
        .map(|k| ((hi[k] - lo[k]) / cell) as usize + 1)
        .collect();
    let coord = |x: &V, k: usize| (((x.component(k) - lo[k]) / cell) as usize).min(dims[k] - 1);
    let linear = |c: &[usize]| {
        c.iter()
            .zip(&dims)
            .rev()
            .fold(0, |acc, (&ci, &d)| acc * d + ci)
    };
    let cells: Vec<usize> = positions
        .iter()
        .map(|x| {
            let c: Vec<usize> = (0..V::DIM).map(|k| coord(x, k)).collect();
            linear(&c)
        })
        .collect();
    let total: usize = dims.iter().product();
    let mut start = vec![0u32; total + 1];
    for &c in &cells {
        start[c + 1] += 1;
    }
    for c in 0..total {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut sorted = vec![0u32; n];
    for (i, &c) in cells.iter().enumerate() {
        sorted[fill[c] as usize] = i as u32;
        fill[c] += 1;
    }
    let offsets: Vec<[isize; 3]> = {
        let r: &[isize] = &[-1, 0, 1];
        let zs: &[isize] = if V::DIM == 3 { r } else { &[0] };
        let mut v = Vec::new();
        for &dz in zs {
            for &dy in r {
                for &dx in r {
                    v.push([dx, dy, dz]);
                }
            }
        }
        v
    };
    let mut pairs: Vec<Pair> = (0..n)
        .into_par_iter()
        .with_min_len(1024)
        .flat_map_iter(|i| {
            let mut found = Vec::new();
            if cancel.requested() {
                return found;
            }
            let xi = positions[i];
            let c: Vec<usize> = (0..V::DIM).map(|k| coord(&xi, k)).collect();
            for off in &offsets {
                let mut nc = [0usize; 3];
                let mut inside = true;
                for k in 0..V::DIM {
                    let v = c[k] as isize + off[k];
                    if v < 0 || v >= dims[k] as isize {
                        inside = false;
                        break;
                    }
                    nc[k] = v as usize;
                }
                if !inside {
                    continue;
                }
                let cell_index = linear(&nc[..V::DIM]);
                for &j in &sorted[start[cell_index] as usize..start[cell_index + 1] as usize] {
                    let j = j as usize;
                    if j > i && (xi - positions[j]).length() < radii[i] + radii[j] + skin {
                        found.push([i as u32, j as u32]);
                    }
                }
            }
            found
        })
        .collect();
    if cancel.requested() {
        return None;
    }
    pairs.par_sort_unstable();
    Some(pairs)
}

/// Every pair with `|x_i − x_j| < R_i + R_j + skin`, by brute force: the reference the grid must
/// reproduce.
#[must_use]
pub fn pairs_within_brute_force<V: Vector>(positions: &[V], radii: &[f64], skin: f64) -> Vec<Pair> {
    all_pairs(positions.len())
        .into_iter()
        .filter(|&[i, j]| {
            let (i, j) = (i as usize, j as usize);
            (positions[i] - positions[j]).length() < radii[i] + radii[j] + skin
        })
        .collect()
}

/// A greedy edge colouring of `pairs`: no two pairs of one colour share a grain, so a colour's
/// pairs can be projected in parallel. Returns the pair indices grouped by colour, in order.
#[must_use]
pub fn colour_pairs(n: usize, pairs: &[Pair]) -> Vec<Vec<u32>> {
    // Colours used at each grain, as a bitmask (more than 64 falls back to a list scan).
    let mut used: Vec<u64> = vec![0; n];
    let mut overflow: Vec<Vec<u32>> = Vec::new();
    let mut colours: Vec<Vec<u32>> = Vec::new();
    for (p, &[i, j]) in pairs.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        let taken = used[i] | used[j];
        let c = if taken != u64::MAX {
            (!taken).trailing_zeros() as usize
        } else {
            // Rare: a grain with 64+ candidates. Find the first colour free at both.
            if overflow.is_empty() {
                overflow = vec![Vec::new(); n];
            }
            (64..)
                .find(|c| {
                    !overflow[i].contains(&(*c as u32)) && !overflow[j].contains(&(*c as u32))
                })
                .expect("some colour is free")
        };
        if c < 64 {
            used[i] |= 1 << c;
            used[j] |= 1 << c;
        } else {
            overflow[i].push(c as u32);
            overflow[j].push(c as u32);
        }
        if colours.len() <= c {
            colours.resize(c + 1, Vec::new());
        }
        colours[c].push(p as u32);
    }
    colours
}

#[cfg(test)]
mod grid_tests {
    use super::*;
    use crate::budding::uniform;
    use crate::math::{DVec2, DVec3};

    #[test]
    fn spatial_order_is_a_permutation_that_keeps_cells_together() {
        // A 32 x 32 lattice listed in a scrambled order.
        let n = 1024usize;
        let x: Vec<DVec2> = (0..n)
            .map(|k| {
                let s = (k * 389) % n;
                DVec2::new((s % 32) as f64, (s / 32) as f64)
            })
            .collect();
        let order = spatial_order(&x, 4.0);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..n as u32).collect::<Vec<_>>());
        // Each run of 16 grains along the curve is one 4 x 4 cell.
        for run in order.chunks(16) {
            let cell = |g: u32| {
                (
                    (x[g as usize].x / 4.0) as i64,
                    (x[g as usize].y / 4.0) as i64,
                )
            };
            assert!(run.iter().all(|&g| cell(g) == cell(run[0])));
        }
        // Consecutive grains are far closer along the curve than in the scrambled input.
        let mean = |order: &[u32]| {
            order
                .windows(2)
                .map(|w| (x[w[0] as usize] - x[w[1] as usize]).length())
                .sum::<f64>()
                / (n - 1) as f64
        };
        let scrambled = mean(&(0..n as u32).collect::<Vec<_>>());
        assert!(
            mean(&order) < 0.25 * scrambled,
            "{} {scrambled}",
            mean(&order)
        );
        assert_eq!(spatial_order(&x, 4.0), order, "deterministic");
    }

    #[test]
    fn spatial_order_runs_each_cell_in_index_order_wherever_the_grains_lie() {
        // A 30 x 30 lattice of spacing 1/4 with its corner off the origin, scrambled; cells of 3
        // (not a power of two times the spacing, so that no rescaled curve agrees by accident),
        // and cells that are not positive and finite, which mean 1.
        let n = 900usize;
        let corner = DVec2::new(100.5, -7.25);
        let x: Vec<DVec2> = (0..n)
            .map(|k| {
                let s = (k * 389) % n;
                corner + DVec2::new((s % 30) as f64, (s / 30) as f64) * 0.25
            })
            .collect();
        for (asked, side) in [
            (3.0, 3.0),
            (0.0, 1.0),
            (-2.0, 1.0),
            (f64::NAN, 1.0),
            (f64::INFINITY, 1.0),
        ] {
            let cell = |g: &u32| {
                let d = (x[*g as usize] - corner) / side;
                (d.x.floor() as i64, d.y.floor() as i64)
            };
            let order = spatial_order(&x, asked);
            let runs: Vec<&[u32]> = order.chunk_by(|a, b| cell(a) == cell(b)).collect();
            let cells: std::collections::BTreeSet<_> = order.iter().map(cell).collect();
            assert_eq!(runs.len(), cells.len(), "cell {asked}: a cell split in two");
            for run in runs {
                assert!(run.is_sorted(), "cell {asked}: ties out of index order");
            }
        }
    }

    fn scatter<V: Vector>(n: usize, side: f64, seed: u64) -> (Vec<V>, Vec<f64>) {
        let x = (0..n)
            .map(|k| V::from_fn(|c| side * uniform(seed, k as u64, c as u32, 0)))
            .collect();
        let r = (0..n)
            .map(|k| 0.05 + 0.5 * uniform(seed, k as u64, 9, 1))
            .collect();
        (x, r)
    }

    #[test]
    fn grid_finds_exactly_the_brute_force_pairs() {
        // Each scene also far from the origin, where a grid that bins `x + lo` instead of
        // `x − lo` would put grains in the wrong cells.
        fn away<V: Vector>(x: &[V], shift: V) -> Vec<V> {
            x.iter().map(|&x| x + shift).collect()
        }
        for seed in 0..20 {
            let (x, r) = scatter::<DVec2>(300, 12.0, seed);
            for x in [x.clone(), away(&x, DVec2::new(-523.25, 1000.5))] {
                for skin in [1e-9, 0.1, 0.7] {
                    assert_eq!(
                        grid_pairs(&x, &r, skin),
                        pairs_within_brute_force(&x, &r, skin),
                        "seed {seed}"
                    );
                }
            }
            let (x, r) = scatter::<DVec3>(300, 6.0, seed);
            for x in [x.clone(), away(&x, DVec3::new(77.0, -523.25, 1000.5))] {
                assert_eq!(
                    grid_pairs(&x, &r, 0.2),
                    pairs_within_brute_force(&x, &r, 0.2),
                    "3-D seed {seed}"
                );
            }
        }
    }

    #[test]
    fn a_cancelled_search_returns_no_list() {
        use crate::cancel::Cancel;
        use std::sync::atomic::AtomicBool;
        static RAISED: AtomicBool = AtomicBool::new(true);
        let (x, r) = scatter::<DVec2>(2000, 30.0, 5);
        assert_eq!(
            grid_pairs_until(&x, &r, 0.1, Cancel::NEVER),
            Some(grid_pairs(&x, &r, 0.1))
        );
        assert_eq!(grid_pairs_until(&x, &r, 0.1, Cancel::on(&RAISED)), None);
    }

    #[test]
    fn grid_handles_sparse_and_degenerate_scenes() {
        // Far-flung grains force coarser cells; coincident grains share one cell.
        let x = vec![
            DVec2::ZERO,
            DVec2::new(1e6, 0.0),
            DVec2::new(0.5, 0.0),
            DVec2::ZERO,
        ];
        let r = vec![0.3, 0.3, 0.3, 0.0];
        assert_eq!(
            grid_pairs(&x, &r, 0.01),
            pairs_within_brute_force(&x, &r, 0.01)
        );
        assert!(grid_pairs::<DVec2>(&[DVec2::ZERO], &[1.0], 0.1).is_empty());
        let two = [DVec2::ZERO, DVec2::new(1.0, 0.0)];
        assert_eq!(grid_pairs(&two, &[0.5; 2], 0.1), vec![[0, 1]]);
        // Exactly `R_i + R_j + skin` apart is not within it, for the grid and the reference.
        let apart = [DVec2::ZERO, DVec2::new(1.25, 0.0)];
        assert!(grid_pairs(&apart, &[0.5; 2], 0.25).is_empty());
        assert!(pairs_within_brute_force(&apart, &[0.5; 2], 0.25).is_empty());
    }

    #[test]
    fn colours_share_no_grain() {
        let (x, r) = scatter::<DVec2>(500, 8.0, 3);
        let pairs = grid_pairs(&x, &r, 0.2);
        let colours = colour_pairs(x.len(), &pairs);
        let mut seen = 0;
        for colour in &colours {
            let mut grains = std::collections::HashSet::new();
            for &p in colour {
                let [i, j] = pairs[p as usize];
                assert!(
                    grains.insert(i) && grains.insert(j),
                    "two pairs of a colour share a grain"
                );
            }
            seen += colour.len();
        }
        assert_eq!(seen, pairs.len());
    }

    /// Every pair in exactly one colour, no colour empty, no two pairs of a colour sharing a grain.
    fn check_colouring(n: usize, pairs: &[Pair], colours: &[Vec<u32>]) {
        let mut seen = vec![0; pairs.len()];
        for colour in colours {
            assert!(!colour.is_empty(), "an empty colour");
            let mut grains = vec![false; n];
            for &p in colour {
                seen[p as usize] += 1;
                for g in pairs[p as usize] {
                    assert!(!std::mem::replace(&mut grains[g as usize], true));
                }
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
    }

    #[test]
    fn greedy_colours_are_few_and_survive_grains_of_more_than_64_pairs() {
        // A chain: two colours, alternating.
        let chain = [[0, 1], [1, 2], [2, 3], [3, 4]];
        let colours = colour_pairs(5, &chain);
        check_colouring(5, &chain, &colours);
        assert_eq!(colours, vec![vec![0, 2], vec![1, 3]]);
        // Two hubs, of 70 and 66 leaves, then the pair joining them: their colours pass the
        // 64-bit masks, and the joining pair needs the first colour free at both (70).
        let mut pairs: Vec<Pair> = (2..72).map(|l| [0, l]).collect();
        pairs.extend((72..138).map(|l| [1, l]));
        pairs.push([0, 1]);
        let colours = colour_pairs(138, &pairs);
        check_colouring(138, &pairs, &colours);
        assert_eq!(colours.len(), 71);
        assert_eq!(colours[70], vec![136]);
    }

    #[test]
    fn packing_fractions_of_two_grains_have_closed_forms() {
        // Two discs of radius r whose centres are 2a apart: R_g = a, R = √2 a, φ = r²/a².
        let pair = [DVec2::new(-2.0, 1.0), DVec2::new(2.0, 1.0)];
        assert!((packing_fraction(&pair, &[1.0, 1.0]) - 0.25).abs() < 1e-15);
        // Radii 1 and 2 touching (centres 0 and 3): volume-weighted centre 2.4, R_g² = 1.44,
        // R² = 2.88, φ = 5 / 2.88.
        let touching = [DVec2::ZERO, DVec2::new(3.0, 0.0)];
        let phi = packing_fraction(&touching, &[1.0, 2.0]);
        assert!((phi - 5.0 / 2.88).abs() < 1e-14, "{phi}");
        // Two unit spheres touching: R_g = 1, R = √(5/3), φ = 2 / (5/3)^{3/2}.
        let spheres = [DVec3::new(0.0, 0.0, -1.0), DVec3::new(0.0, 0.0, 1.0)];
        let phi = packing_fraction(&spheres, &[1.0, 1.0]);
        assert!(
            (phi - 2.0 / (5.0f64 / 3.0).powf(1.5)).abs() < 1e-14,
            "{phi}"
        );
        // The same far from the origin: `Σ v (x − c)·(x + c)` equals `Σ v |x − c|²` in exact
        // arithmetic, but not in floating point at 10⁸.
        let far = pair.map(|x| x + DVec2::new(1e8, -3e8));
        assert!((packing_fraction(&far, &[1.0, 1.0]) - 0.25).abs() < 1e-12);
        // No grains, no volume, or a radius that is not a number: NaN.
        assert!(packing_fraction::<DVec2>(&[], &[]).is_nan());
        assert!(packing_fraction(&pair, &[0.0, 0.0]).is_nan());
        assert!(packing_fraction(&pair, &[1.0, f64::NAN]).is_nan());
    }
}

/// Packing fraction against the equivalent ball: `Σ V_i / V(R)` with `R = √((d+2)/d) · R_g`, the
/// radius of the uniform ball whose radius of gyration is the grains' volume-weighted `R_g`.
/// Exact for a uniformly filled disc or ball; NaN for no grains or no volume.
#[must_use]
pub fn packing_fraction<V: Vector>(positions: &[V], radii: &[f64]) -> f64 {
    let volumes: Vec<f64> = radii
        .iter()
        .map(|&r| crate::ball_mass::<V>(r, 1.0))
        .collect();
    let total: f64 = volumes.iter().sum();
    if positions.is_empty() || total.is_nan() || total <= 0.0 {
        return f64::NAN;
    }
    let mut c = V::ZERO;
    for (x, v) in positions.iter().zip(&volumes) {
        c += *x * (v / total);
    }
    let rg2: f64 = positions
        .iter()
        .zip(&volumes)
        .map(|(x, v)| v * (*x - c).dot(*x - c))
        .sum::<f64>()
        / total;
    let d = V::DIM as f64;
    total / crate::ball_mass::<V>(((d + 2.0) / d * rg2).sqrt(), 1.0)
}
