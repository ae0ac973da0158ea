//! Contact geometry: overlap (seed Eq. 1), the contact normal (seed Eq. 4), and contact
//! detection.
//!
//! Pairs are stored as `[i, j]` with `i < j`, sorted, so every consumer visits them in one
//! deterministic order.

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
    /// Pair index, and whether the grain is the pair's first (`i`) member.
    pub entries: Vec<(u32, bool)>,
}

impl Incidence {
    /// Builds the table for `n` grains from sorted or unsorted `pairs`.
    ///
    /// # Panics
    /// Panics if a pair names a grain `>= n` or there are more than `u32::MAX` pairs.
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
        let mut entries = vec![(0u32, false); 2 * pairs.len()];
        for (p, &[i, j]) in pairs.iter().enumerate() {
            let p = u32::try_from(p).expect("pair count fits in u32");
            entries[fill[i as usize] as usize] = (p, true);
            fill[i as usize] += 1;
            entries[fill[j as usize] as usize] = (p, false);
            fill[j as usize] += 1;
        }
        Self { offsets, entries }
    }

    /// The incidence list of grain `k`.
    #[must_use]
    pub fn of(&self, k: usize) -> &[(u32, bool)] {
        &self.entries[self.offsets[k] as usize..self.offsets[k + 1] as usize]
    }

    /// Number of grains the table covers.
    #[must_use]
    pub fn grains(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
}

/// Contact candidates and their incidence table: what every pair kernel takes.
#[derive(Clone, Debug, Default)]
pub struct ContactList {
    /// Candidate pairs, `i < j`.
    pub pairs: Vec<Pair>,
    /// Per-grain incidence of `pairs`.
    pub incidence: Incidence,
}

impl ContactList {
    /// The list for `n` grains and these `pairs`.
    ///
    /// # Panics
    /// Panics if a pair names a grain `>= n`.
    #[must_use]
    pub fn new(n: usize, pairs: Vec<Pair>) -> Self {
        let incidence = Incidence::new(n, &pairs);
        Self { pairs, incidence }
    }

    /// Every pair of `n` grains.
    #[must_use]
    pub fn all_pairs(n: usize) -> Self {
        Self::new(n, all_pairs(n))
    }

    /// Grain count the list was built for.
    #[must_use]
    pub fn grains(&self) -> usize {
        self.incidence.grains()
    }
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
        assert_eq!(inc.of(0), &[(0, true), (1, true)]);
        assert_eq!(inc.of(1), &[(0, false), (2, true)]);
        assert_eq!(inc.of(2), &[(1, false), (2, false)]);
        assert_eq!(inc.grains(), 3);
    }
}
