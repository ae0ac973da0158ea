//! Rigid-cluster coarse levels for the relaxation of jammed colonies (experimental).
//!
//! In a jammed colony the push of a growing grain must travel to the edge: the slow error modes
//! of the relaxation are long-wavelength (an expansion of the whole colony), and a sweep over
//! pairs moves information by one grain. This module coarsens the grains into rigid clusters —
//! the cells of a grid whose side doubles from level to level — and relaxes the clusters against
//! each other: a coarse constraint between two adjacent clusters is the non-overlap of their
//! closest crossing pair, projected with the clusters' total masses (so momentum is conserved at
//! every level), with an accumulated separation of its own. A sawtooth cycle smooths the grains
//! with `Pgs` and then each level from fine to coarse; a level's sweep costs its crossing pairs,
//! a fraction of the fine pairs that halves per level.
//!
//! **Known limitation.** The clusters' separations are not separations of grain pairs, and the
//! grain-level test cannot ask them back: the method reaches the tolerance in far fewer sweeps
//! than `Pgs`, but at a state more expanded than the least-displacement one (on the jammed
//! hexagonal patch of the tests, its mass-weighted squared displacement is 1.6 times `Pgs`'s).
//! A dual variant — common increments of the grains' own separations over cell groups, with an
//! exact line search — keeps `Pgs`'s fixed point but gave no speed-up there (the separations of
//! a jammed packing are not smooth in space), so it is not kept.

use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use crate::geometry::{ContactList, Pair, colour_pairs, normal_and_distance};
use crate::math::Vector;
use crate::relaxation::{SharedVectors, shares};

const MIN_COLOUR_LEN: usize = 1024;

/// One coarse level: grains grouped into clusters, and the constraints between clusters.
#[derive(Clone, Debug, Default)]
pub struct Level {
    /// The cluster of each grain.
    pub cluster_of: Vec<u32>,
    /// Total mass of each cluster.
    pub masses: Vec<f64>,
    /// Adjacent cluster pairs `a < b` (sharing at least one candidate fine pair).
    pub pairs: Vec<Pair>,
    /// `start[q]..start[q + 1]` indexes `crossing` for coarse pair `q`.
    pub start: Vec<u32>,
    /// Fine pairs crossing between the clusters of a coarse pair, and whether the fine pair's
    /// first grain lies in the coarse pair's second cluster (its normal is then flipped).
    pub crossing: Vec<(u32, bool)>,
    /// Coarse pairs grouped so that no two of a group share a cluster.
    pub colours: Vec<Vec<u32>>,
}

/// The levels above the grains, finest first, for cells of side `cell`, `2·cell`, …, until a
/// level has no adjacent clusters.
#[must_use]
pub fn build_hierarchy<V: Vector>(
    positions: &[V],
    masses: &[f64],
    contacts: &ContactList,
    cell: f64,
) -> Vec<Level> {
    let n = positions.len();
    let mut levels = Vec::new();
    if n < 2 || contacts.pairs.is_empty() || cell.is_nan() || cell <= 0.0 {
        return levels;
    }
    let mut lo = [f64::INFINITY; 3];
    for x in positions {
        for (k, l) in lo.iter_mut().enumerate().take(V::DIM) {
            *l = l.min(x.component(k));
        }
    }
    let mut h = cell;
    for _ in 0..24 {
        let key = |x: &V| -> [i64; 3] {
            let mut c = [0i64; 3];
            for (k, ck) in c.iter_mut().enumerate().take(V::DIM) {
                *ck = ((x.component(k) - lo[k]) / h).floor() as i64;
            }
            c
        };
        let keys: Vec<[i64; 3]> = positions.iter().map(key).collect();
        let mut order: Vec<u32> = (0..n as u32).collect();
        order.sort_unstable_by_key(|&k| (keys[k as usize], k));
        let mut cluster_of = vec![0u32; n];
        let mut clusters = 0u32;
        for (rank, &k) in order.iter().enumerate() {
            if rank > 0 && keys[k as usize] != keys[order[rank - 1] as usize] {
                clusters += 1;
            }
            cluster_of[k as usize] = clusters;
        }
        let clusters = clusters as usize + 1;
        if clusters < 2 {
            break;
        }
        let mut cluster_mass = vec![0.0; clusters];
        for (k, &c) in cluster_of.iter().enumerate() {
            cluster_mass[c as usize] += masses[k];
        }
        let mut cross: Vec<(u32, u32, u32, bool)> = contacts
            .pairs
            .iter()
            .enumerate()
            .filter_map(|(p, &[i, j])| {
                let (a, b) = (cluster_of[i as usize], cluster_of[j as usize]);
                (a != b).then(|| (a.min(b), a.max(b), p as u32, a > b))
            })
            .collect();
        if cross.is_empty() {
            break;
        }
        cross.sort_unstable();
        let mut pairs = Vec::new();
        let mut start = Vec::new();
        for (k, &(a, b, _, _)) in cross.iter().enumerate() {
            if k == 0 || (a, b) != (cross[k - 1].0, cross[k - 1].1) {
                pairs.push([a, b]);
                start.push(k as u32);
            }
        }
        start.push(cross.len() as u32);
        let colours = colour_pairs(clusters, &pairs);
        levels.push(Level {
            cluster_of,
            masses: cluster_mass,
            pairs,
            start,
            crossing: cross.iter().map(|&(_, _, p, flip)| (p, flip)).collect(),
            colours,
        });
        if clusters <= 2 {
            break;
        }
        h *= 2.0;
    }
    levels
}

/// Relaxes the clusters of `level` against each other for `sweeps` sweeps, then moves every grain
/// by its cluster's translation (adding it to `displacements`). `mu` holds the level's accumulated
/// separations. Returns the number of fine crossing-pair visits (the work done).
#[expect(
    clippy::too_many_arguments,
    reason = "explicit containers, as in rapier's pipeline"
)]
pub fn relax_level<V: Vector>(
    level: &Level,
    positions: &mut [V],
    displacements: &mut [V],
    radii: &[f64],
    pairs: &[Pair],
    mu: &mut [f64],
    factor: f64,
    sweeps: u32,
) -> u64 {
    let clusters = level.masses.len();
    // Cluster translations, written by one task per colour.
    let y = SharedVectors::from_vec(vec![V::ZERO; clusters]);
    let mu_shared: Vec<AtomicU64> = mu.iter().map(|m| AtomicU64::new(m.to_bits())).collect();
    let x: &[V] = positions;
    for _ in 0..sweeps {
        for colour in &level.colours {
            colour
                .par_iter()
                .with_min_len(MIN_COLOUR_LEN)
                .for_each(|&q| {
                    let q = q as usize;
                    let [a, b] = level.pairs[q];
                    let (a, b) = (a as usize, b as usize);
                    let (ya, yb): (V, V) = (y.get(a), y.get(b));
                    // The closest crossing pair, with its normal pointing from b's side to a's.
                    let mut best = (f64::INFINITY, V::ZERO);
                    let members =
                        &level.crossing[level.start[q] as usize..level.start[q + 1] as usize];
                    for &(p, flip) in members {
                        let [i, j] = pairs[p as usize];
                        let (i, j) = (i as usize, j as usize);
                        let (oi, oj) = if flip { (yb, ya) } else { (ya, yb) };
                        let (n, dist) = normal_and_distance(x[i] + oi, x[j] + oj);
                        let gap = dist - radii[i] - radii[j];
                        if gap < best.0 {
                            best = (gap, if flip { -n } else { n });
                        }
                    }
                    let (gap, n) = best;
                    let old = f64::from_bits(mu_shared[q].load(Ordering::Relaxed));
                    let new = (old - factor * gap).max(0.0);
                    let delta = new - old;
                    if delta != 0.0 {
                        let (sa, sb) = shares(level.masses[a], level.masses[b]);
                        y.set(a, ya + n * (delta * sa));
                        y.set(b, yb - n * (delta * sb));
                    }
                    mu_shared[q].store(new.to_bits(), Ordering::Relaxed);
                });
        }
    }
    for (m, s) in mu.iter_mut().zip(&mu_shared) {
        *m = f64::from_bits(s.load(Ordering::Relaxed));
    }
    positions
        .par_iter_mut()
        .zip(displacements.par_iter_mut())
        .zip(level.cluster_of.par_iter())
        .with_min_len(4096)
        .for_each(|((x, d), &c)| {
            let off: V = y.get(c as usize);
            *x += off;
            *d += off;
        });
    u64::from(sweeps) * level.crossing.len() as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ball_mass;
    use crate::geometry::grid_pairs;
    use crate::math::DVec2;
    use crate::relaxation::{Method, RelaxParams, Relaxer, momentum};

    #[test]
    fn hierarchy_coarsens_until_no_neighbours() {
        // A 16 x 16 lattice of touching unit discs.
        let x: Vec<DVec2> = (0..256)
            .map(|k| DVec2::new(f64::from(k % 16) * 2.0, f64::from(k / 16) * 2.0))
            .collect();
        let r = vec![1.0; 256];
        let m = vec![1.0; 256];
        let contacts = ContactList::new(256, grid_pairs(&x, &r, 0.1));
        let levels = build_hierarchy(&x, &m, &contacts, 4.0);
        assert!(levels.len() >= 3, "{} levels", levels.len());
        let counts: Vec<usize> = levels.iter().map(|l| l.masses.len()).collect();
        assert!(counts.windows(2).all(|w| w[1] < w[0]), "{counts:?}");
        for l in &levels {
            assert!(
                (l.masses.iter().sum::<f64>() - 256.0).abs() < 1e-12,
                "mass kept"
            );
            assert_eq!(*l.start.last().unwrap() as usize, l.crossing.len());
        }
    }

    #[test]
    fn degenerate_scenes_and_cells_have_no_levels() {
        let x = vec![DVec2::ZERO, DVec2::new(1.5, 0.0), DVec2::new(3.0, 0.0)];
        let m = vec![1.0; 3];
        let all = ContactList::all_pairs(3);
        assert_eq!(
            build_hierarchy(&x, &m, &all, 1.0).len(),
            2,
            "the scene has levels"
        );
        assert!(build_hierarchy(&x[..1], &m[..1], &ContactList::all_pairs(1), 1.0).is_empty());
        assert!(build_hierarchy(&x, &m, &ContactList::new(3, Vec::new()), 1.0).is_empty());
        for cell in [0.0, -1.0, f64::NAN] {
            assert!(
                build_hierarchy(&x, &m, &all, cell).is_empty(),
                "cell {cell}"
            );
        }
    }

    #[test]
    fn a_level_sweep_separates_two_clusters_rigidly_and_keeps_momentum() {
        // Two rigid blocks of two discs each, overlapping across the block boundary by 0.5.
        let mut x = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(2.0, 0.0),
            DVec2::new(3.5, 0.0),
            DVec2::new(5.5, 0.0),
        ];
        let r = vec![1.0; 4];
        let m = vec![1.0, 1.0, 2.0, 2.0];
        let contacts = ContactList::all_pairs(4);
        let levels = build_hierarchy(&x, &m, &contacts, 3.0);
        let level = &levels[0];
        assert_eq!(level.masses, vec![2.0, 4.0]);
        let mut d = vec![DVec2::ZERO; 4];
        let mut mu = vec![0.0; level.pairs.len()];
        let visits = relax_level(level, &mut x, &mut d, &r, &contacts.pairs, &mut mu, 1.0, 1);
        // The work is the fine pairs crossing between the blocks, each visited once a sweep.
        assert_eq!(level.crossing.len(), 4);
        assert_eq!(visits, 4);
        assert!(
            ((x[2] - x[1]).length() - 2.0).abs() < 1e-12,
            "crossing pair now touching"
        );
        assert!(
            ((x[1] - x[0]).length() - 2.0).abs() < 1e-12,
            "block moved rigidly"
        );
        let p: DVec2 = d.iter().zip(&m).fold(DVec2::ZERO, |a, (d, m)| a + *d * *m);
        assert!(p.length() < 1e-15);
        // The lighter block moved twice as far.
        assert!((d[0].x + 1.0 / 3.0).abs() < 1e-12 && (d[3].x - 1.0 / 6.0).abs() < 1e-12);
    }

    /// A hexagonal patch of touching discs, every radius then grown by 1 %: a jammed packing
    /// whose relaxation must expand the whole patch.
    fn jammed(side: usize) -> (Vec<DVec2>, Vec<f64>, Vec<f64>) {
        let mut x = Vec::new();
        for row in 0..side {
            for col in 0..side {
                let shift = if row % 2 == 1 { 1.0 } else { 0.0 };
                x.push(DVec2::new(
                    2.0 * col as f64 + shift,
                    3f64.sqrt() * row as f64,
                ));
            }
        }
        let r = vec![1.01; x.len()];
        let m = r.iter().map(|&r| ball_mass::<DVec2>(r, 1.0)).collect();
        (x, r, m)
    }

    /// Relaxes the patch; returns the mass-weighted squared displacement, the grain sweeps, and
    /// the induced momentum.
    fn solve(method: Method, factor: f64) -> (f64, u32, f64) {
        let (mut x, r, m) = jammed(24);
        let contacts = ContactList::new(x.len(), grid_pairs(&x, &r, 0.5));
        let mut d = vec![DVec2::ZERO; x.len()];
        let params = RelaxParams {
            method,
            warm_start: 0.0,
            ..RelaxParams::jacobi(1e-9, 200_000, factor)
        };
        let report = Relaxer::new().relax(&mut x, &mut d, &r, &m, &contacts, &params);
        assert!(
            report.converged && report.max_overlap <= 1e-9,
            "{method:?}: {report:?}"
        );
        let cost = d.iter().zip(&m).map(|(d, m)| m * d.length().powi(2)).sum();
        (cost, report.iterations, momentum(&m, &d).length())
    }

    #[test]
    fn apgd_reaches_the_least_displacement_state_in_fewer_sweeps_than_pgs() {
        let (cost_pgs, sweeps_pgs, _) = solve(Method::Pgs, 1.0);
        let (cost_apgd, sweeps_apgd, p) = solve(Method::Apgd, 1.0);
        assert!(p < 1e-12, "momentum {p}");
        assert!(
            (cost_apgd / cost_pgs - 1.0).abs() < 1e-6,
            "pgs {cost_pgs} vs apgd {cost_apgd}"
        );
        assert!(
            sweeps_apgd * 2 < sweeps_pgs,
            "apgd {sweeps_apgd} vs pgs {sweeps_pgs}"
        );
    }

    #[test]
    fn mprgp_reaches_the_least_displacement_state_in_fewer_steps_than_apgd() {
        let (cost_pgs, sweeps_pgs, _) = solve(Method::Pgs, 1.0);
        let (_, sweeps_apgd, _) = solve(Method::Apgd, 1.0);
        let (cost, sweeps, p) = solve(Method::Mprgp, 1.0);
        assert!(p < 1e-12, "momentum {p}");
        assert!(
            (cost / cost_pgs - 1.0).abs() < 1e-6,
            "pgs {cost_pgs} vs mprgp {cost}"
        );
        eprintln!("jammed patch: pgs {sweeps_pgs}, apgd {sweeps_apgd}, mprgp {sweeps}");
        assert!(sweeps < sweeps_apgd, "mprgp {sweeps} vs apgd {sweeps_apgd}");
    }

    #[test]
    fn interior_point_reaches_the_least_displacement_state_in_a_few_factorisations() {
        let (cost_pgs, sweeps_pgs, _) = solve(Method::Pgs, 1.0);
        let (cost, factorisations, p) = solve(Method::InteriorPoint, 1.0);
        assert!(p < 1e-12, "momentum {p}");
        assert!(
            (cost / cost_pgs - 1.0).abs() < 1e-6,
            "pgs {cost_pgs} vs interior point {cost}"
        );
        eprintln!(
            "jammed patch: pgs {sweeps_pgs} sweeps, interior point {factorisations} factorisations"
        );
        assert!(factorisations < 40, "{factorisations} factorisations");
    }

    #[test]
    fn multilevel_is_fast_over_relaxed_but_pgs_is_the_least_displacement_state() {
        let (cost_pgs, sweeps_pgs, p_pgs) = solve(Method::Pgs, 1.0);
        let (cost_ml1, sweeps_ml1, p_ml1) = solve(Method::Multilevel, 1.0);
        let (cost_ml, sweeps_ml, p_ml) = solve(Method::Multilevel, 1.6);
        assert!(p_pgs < 1e-12 && p_ml < 1e-12 && p_ml1 < 1e-12, "momentum");
        // Over-relaxed, the coarse levels reach the tolerance in a tenth of the sweeps...
        assert!(
            sweeps_ml * 10 < sweeps_pgs,
            "multilevel {sweeps_ml} vs pgs {sweeps_pgs} sweeps"
        );
        // ...but at a more expanded state: the least-displacement state is Pgs's, and the
        // rigid clusters' separations are never asked back (the module docs' limitation).
        assert!(
            cost_pgs < cost_ml1 && cost_ml1 < cost_ml,
            "{cost_pgs} {cost_ml1} {cost_ml}"
        );
        eprintln!(
            "jammed patch: pgs {sweeps_pgs} sweeps, cost {cost_pgs:.2}; multilevel x1 {sweeps_ml1}, \
             {cost_ml1:.2}; multilevel x1.6 {sweeps_ml}, {cost_ml:.2}"
        );
    }
}
