//! The growth law of seed Eq. (5), evaluated in closed form at any time.
//!
//! The seed's own program accumulates `R += Ṙ·dt` and so overshoots `R_max` by up to one step's
//! growth; here the radius is a function of time, clamped, and never exceeds `max_radius`.

use crate::math::Vector;

/// Linear growth from `initial_radius` at `birth_time` to `max_radius` over `mature_time`.
///
/// `R(t) = R₀` for `t < birth_time`, `R₀ + (R_max − R₀)(t − t⁺)/T⁺` while growing, `R_max` after
/// `birth_time + mature_time`. With `R₀ = 0` this is exactly seed Eq. (5), whose growth rate is
/// `Ṙ⁺ = R_max / T⁺`. A `mature_time` of zero is an instantaneous jump at `birth_time`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GrowthLaw {
    /// Time `t⁺` at which growth starts.
    pub birth_time: f64,
    /// Duration `T⁺` of the linear growth (≥ 0).
    pub mature_time: f64,
    /// Radius before and at birth (≥ 0, ≤ `max_radius`).
    pub initial_radius: f64,
    /// Radius once mature.
    pub max_radius: f64,
}

impl GrowthLaw {
    /// Fraction of the growth completed at time `t`, in `[0, 1]`.
    #[must_use]
    pub fn progress(&self, t: f64) -> f64 {
        if t < self.birth_time {
            0.0
        } else if self.mature_time <= 0.0 {
            1.0
        } else {
            ((t - self.birth_time) / self.mature_time).clamp(0.0, 1.0)
        }
    }

    /// Radius at time `t`; never below `initial_radius`, never above `max_radius`.
    #[must_use]
    pub fn radius_at(&self, t: f64) -> f64 {
        let s = self.progress(t);
        if s >= 1.0 {
            // Exactly max_radius, with no rounding above it.
            self.max_radius
        } else {
            (self.initial_radius + (self.max_radius - self.initial_radius) * s).min(self.max_radius)
        }
    }

    /// Radius growth rate `Ṙ⁺` while growing (infinite for an instantaneous jump).
    #[must_use]
    pub fn rate(&self) -> f64 {
        (self.max_radius - self.initial_radius) / self.mature_time
    }

    /// Time at which the grain reaches `max_radius`.
    #[must_use]
    pub fn maturity_time(&self) -> f64 {
        self.birth_time + self.mature_time
    }
}

/// The nutrient layer (issue #3, item 5): only grains whose centre lies within `thickness` of the
/// colony's edge grow and bud. The edge is the colony's own boundary, found on a grid by
/// [`depths`], so a lobe, a finger or a notch has its own edge: a grain's depth is its distance
/// from the nearest free space outside the colony, not from a circle about the colony's centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GrowthLayer {
    /// How far inside the edge a grain's centre may lie and still grow.
    pub thickness: f64,
}

impl GrowthLayer {
    /// The side of the depth grid's cells for grains of these radii: half the largest radius,
    /// or half the layer when every grain is a point.
    #[must_use]
    pub fn cell(self, radii: &[f64]) -> f64 {
        let largest = radii.iter().copied().fold(0.0, f64::max);
        if largest > 0.0 {
            0.5 * largest
        } else {
            0.5 * self.thickness
        }
    }

    /// Whether each grain lies deeper than the layer, and so pauses.
    #[must_use]
    pub fn deep<V: Vector>(self, positions: &[V], radii: &[f64]) -> Vec<bool> {
        depths(positions, radii, self.cell(radii))
            .depth
            .iter()
            .map(|&d| d > self.thickness)
            .collect()
    }
}

/// The most cells the depth grid may have; past it the cells grow instead of the memory (a
/// scene of grains spread far apart), and the depths coarsen with them.
pub const DEPTH_GRID_MAX_CELLS: usize = 1 << 24;

/// Each grain's depth in the colony, and the side of the grid's cells it was measured on.
#[derive(Clone, Debug, PartialEq)]
pub struct Depths {
    /// The side of the cells (the one asked for, or larger if the grid would have had more than
    /// [`DEPTH_GRID_MAX_CELLS`]).
    pub cell: f64,
    /// Each grain's depth, in the order of the positions given.
    pub depth: Vec<f64>,
}

/// How deep each grain lies in the colony: the distance from its centre to the nearest free
/// space outside the colony, on a grid of cells of side `cell` (`h`).
///
/// * A cell is *occupied* when its centre lies within `r + h` of a grain's centre. The margin
///   `h` closes the pores between grains in contact, and the pores narrower than about `2h`
///   between grains nearly in contact.
/// * The *exterior* is the unoccupied cells joined to the grid's border through unoccupied
///   cells (face to face), so a void enclosed by the colony is not outside it.
/// * An exact Euclidean distance transform (Felzenszwalb and Huttenlocher's lower envelope of
///   parabolas, one axis at a time, carrying each minimum's site) gives every cell its nearest
///   exterior cell. A grain centred at `x` whose cell's nearest exterior cell is centred at `s`
///   has depth `max(0, |x − s| − h(1 + √d))`: `h` for the margin and `h√d` for the cells'
///   sampling, so that a lone grain's depth is never more than its radius (between
///   `r − h(1 + √d)` and `r`). A grain on the colony's rim lies about its radius deep, one in a
///   notch deeper, one inside a jammed colony its distance from the rim, and a depth errs low
///   by up to about `h(1 + √d)`.
///
/// The grid spans the grains with at least two free cells on each side. Serial and
/// deterministic: the same input gives the same depths, bit for bit.
///
/// # Panics
/// If `positions` and `radii` differ in length, or `cell` is not positive and finite.
#[must_use]
pub fn depths<V: Vector>(positions: &[V], radii: &[f64], cell: f64) -> Depths {
    assert_eq!(positions.len(), radii.len(), "a radius for each position");
    assert!(
        cell > 0.0 && cell.is_finite(),
        "a positive cell, not {cell}"
    );
    if positions.is_empty() {
        return Depths {
            cell,
            depth: Vec::new(),
        };
    }
    let d = V::DIM;
    let (mut lo, mut hi) = ([0.0_f64; 3], [0.0_f64; 3]);
    for k in 0..d {
        let (mut l, mut u) = (f64::INFINITY, f64::NEG_INFINITY);
        for (x, &r) in positions.iter().zip(radii) {
            l = l.min(x.component(k) - r);
            u = u.max(x.component(k) + r);
        }
        (lo[k], hi[k]) = (l, u);
    }
    // Occupancy reaches `r + h`; two more cells keep the border free.
    let count = |h: f64| -> f64 {
        (0..d)
            .map(|k| ((hi[k] - lo[k]) / h).ceil() + 7.0)
            .product::<f64>()
    };
    let mut h = cell;
    #[expect(
        clippy::cast_precision_loss,
        reason = "the cap, 2^24, is exact in an f64"
    )]
    let cap = DEPTH_GRID_MAX_CELLS as f64;
    while count(h) > cap {
        h *= (count(h) / cap).powf(1.0 / d as f64).max(1.01);
    }
    let mut dims = [1_usize; 3];
    let mut origin = [0.0_f64; 3];
    for k in 0..d {
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a count of cells, positive and below the cap"
        )]
        let n = ((hi[k] - lo[k]) / h).ceil() as usize + 7;
        dims[k] = n;
        origin[k] = lo[k] - 3.5 * h;
    }
    let stride = [1, dims[0], dims[0] * dims[1]];
    let cells = dims[0] * dims[1] * dims[2];
    let centre = |i: usize, k: usize| origin[k] + (i as f64 + 0.5) * h;
    let index_of = |coordinate: f64, k: usize| -> usize {
        let i = ((coordinate - origin[k]) / h).floor();
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "clamped to the grid first"
        )]
        let i = i.clamp(0.0, (dims[k] - 1) as f64) as usize;
        i
    };

    // Occupancy.
    const FREE: u8 = 0;
    const OCCUPIED: u8 = 1;
    const EXTERIOR: u8 = 2;
    let mut state = vec![FREE; cells];
    for (&x, &r) in positions.iter().zip(radii) {
        let reach = r + h;
        let mut from = [0_usize; 3];
        let mut to = [0_usize; 3];
        for k in 0..d {
            from[k] = index_of(x.component(k) - reach, k);
            to[k] = index_of(x.component(k) + reach, k);
        }
        for i2 in from[2]..=to[2] {
            for i1 in from[1]..=to[1] {
                for i0 in from[0]..=to[0] {
                    let i = [i0, i1, i2];
                    let gap: f64 = (0..d)
                        .map(|k| (centre(i[k], k) - x.component(k)).powi(2))
                        .sum();
                    if gap <= reach * reach {
                        state[i0 + stride[1] * i1 + stride[2] * i2] = OCCUPIED;
                    }
                }
            }
        }
    }

    // The exterior: a flood fill from the border.
    let unflatten = |c: usize| [c % dims[0], (c / dims[0]) % dims[1], c / stride[2]];
    let mut stack: Vec<usize> = (0..cells)
        .filter(|&c| {
            let i = unflatten(c);
            (0..d).any(|k| i[k] == 0 || i[k] == dims[k] - 1)
        })
        .collect();
    while let Some(c) = stack.pop() {
        if state[c] != FREE {
            continue;
        }
        state[c] = EXTERIOR;
        let i = unflatten(c);
        for k in 0..d {
            if i[k] > 0 && state[c - stride[k]] == FREE {
                stack.push(c - stride[k]);
            }
            if i[k] + 1 < dims[k] && state[c + stride[k]] == FREE {
                stack.push(c + stride[k]);
            }
        }
    }

    // Squared distances to the nearest exterior cell centre, in cells², one axis at a time,
    // and which cell that is.
    let far = 4.0 * cap * cap;
    let mut squared: Vec<f64> = state
        .iter()
        .map(|&s| if s == EXTERIOR { 0.0 } else { far })
        .collect();
    #[expect(
        clippy::cast_possible_truncation,
        reason = "cells are at most 2^24 (and the border always exterior)"
    )]
    let mut site: Vec<u32> = (0..cells).map(|c| c as u32).collect();
    let longest = dims.iter().copied().max().unwrap_or(1);
    let mut scratch = Envelope::new(longest);
    for k in 0..d {
        let n = dims[k];
        for start in 0..cells {
            if unflatten(start)[k] != 0 {
                continue;
            }
            for q in 0..n {
                scratch.f[q] = squared[start + q * stride[k]];
                scratch.site[q] = site[start + q * stride[k]];
            }
            scratch.transform(n);
            for q in 0..n {
                squared[start + q * stride[k]] = scratch.out[q];
                site[start + q * stride[k]] = scratch.out_site[q];
            }
        }
    }

    #[expect(clippy::cast_precision_loss, reason = "2 or 3")]
    let diagonal = (d as f64).sqrt();
    let depth = positions
        .iter()
        .map(|&x| {
            let c: usize = (0..d)
                .map(|k| index_of(x.component(k), k) * stride[k])
                .sum();
            let nearest = unflatten(site[c] as usize);
            let gap = (0..d)
                .map(|k| (x.component(k) - centre(nearest[k], k)).powi(2))
                .sum::<f64>()
                .sqrt();
            (gap - h * (1.0 + diagonal)).max(0.0)
        })
        .collect();
    Depths { cell: h, depth }
}

/// The one-dimensional squared distance transform `out[q] = min_p (q − p)² + f[p]`, and the
/// site `out_site[q] = site[p]` of the minimising `p`, by the lower envelope of the parabolas
/// rooted at each `p` (Felzenszwalb and Huttenlocher, "Distance transforms of sampled
/// functions", Theory of Computing 8, 2012). Ties go to the smaller `p`.
struct Envelope {
    f: Vec<f64>,
    site: Vec<u32>,
    out: Vec<f64>,
    out_site: Vec<u32>,
    v: Vec<usize>,
    z: Vec<f64>,
}

impl Envelope {
    fn new(n: usize) -> Self {
        Self {
            f: vec![0.0; n],
            site: vec![0; n],
            out: vec![0.0; n],
            out_site: vec![0; n],
            v: vec![0; n],
            z: vec![0.0; n + 1],
        }
    }

    /// The transform of the first `n` entries of `f` and `site`.
    fn transform(&mut self, n: usize) {
        let (f, v, z) = (&self.f, &mut self.v, &mut self.z);
        let sq = |q: usize| {
            #[expect(clippy::cast_precision_loss, reason = "a cell index, below 2^24")]
            let q = q as f64;
            q * q
        };
        let mut k = 0;
        v[0] = 0;
        z[0] = f64::NEG_INFINITY;
        z[1] = f64::INFINITY;
        for q in 1..n {
            let mut s;
            loop {
                let p = v[k];
                #[expect(clippy::cast_precision_loss, reason = "cell indices, below 2^24")]
                let gap = 2.0 * (q as f64 - p as f64);
                s = ((f[q] + sq(q)) - (f[p] + sq(p))) / gap;
                if s <= z[k] && k > 0 {
                    k -= 1;
                } else {
                    break;
                }
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
        }
        k = 0;
        for q in 0..n {
            #[expect(clippy::cast_precision_loss, reason = "a cell index, below 2^24")]
            let at = q as f64;
            while z[k + 1] < at {
                k += 1;
            }
            let p = v[k];
            self.out[q] = sq(q.abs_diff(p)) + f[p];
            self.out_site[q] = self.site[p];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The seed's Fig. 1(a) parameters: Ṙ = 0.4, t⁺ = 0.5, T⁺ = 0.25, `R_max` = 0.1.
    const PAPER: GrowthLaw = GrowthLaw {
        birth_time: 0.5,
        mature_time: 0.25,
        initial_radius: 0.0,
        max_radius: 0.1,
    };

    #[test]
    fn zero_before_birth() {
        assert_eq!(PAPER.radius_at(0.0), 0.0);
        assert_eq!(PAPER.radius_at(0.499_999), 0.0);
        assert_eq!(PAPER.radius_at(0.5), 0.0);
    }

    #[test]
    fn linear_during_growth_at_the_papers_rate() {
        assert!((PAPER.rate() - 0.4).abs() < 1e-15);
        for k in 0..=100 {
            let t = 0.5 + 0.25 * f64::from(k) / 100.0;
            let expected = 0.4 * (t - 0.5);
            assert!((PAPER.radius_at(t) - expected).abs() < 1e-15, "t = {t}");
        }
    }

    #[test]
    fn max_radius_after_maturity() {
        assert_eq!(PAPER.radius_at(0.75), 0.1);
        assert_eq!(PAPER.radius_at(10.0), 0.1);
    }

    #[test]
    fn never_above_max_radius_on_any_step() {
        // The seed's program accumulates R += Ṙ dt and ends above R_max for dt = 0.1, T = 0.2.
        let law = GrowthLaw {
            mature_time: 0.2,
            ..PAPER
        };
        let mut accumulated: f64 = 0.0;
        let dt = 0.1;
        let mut t: f64 = 0.0;
        while t < 1.0 + dt {
            if law.birth_time <= t && t <= law.maturity_time() {
                accumulated += law.rate() * dt;
            }
            assert!(law.radius_at(t) <= law.max_radius);
            t += dt;
        }
        assert!(accumulated > law.max_radius, "the seed's scheme overshoots");
        for k in 0..100_000 {
            let t = f64::from(k) * 1e-5;
            assert!(law.radius_at(t) <= law.max_radius);
        }
    }

    #[test]
    fn instantaneous_growth_jumps_at_birth() {
        let law = GrowthLaw {
            mature_time: 0.0,
            ..PAPER
        };
        assert_eq!(law.radius_at(0.49), 0.0);
        assert_eq!(law.radius_at(0.5), 0.1);
    }

    #[test]
    fn growth_from_a_nonzero_initial_radius() {
        let law = GrowthLaw {
            initial_radius: 0.05,
            ..PAPER
        };
        assert_eq!(law.radius_at(0.0), 0.05);
        assert!((law.radius_at(0.625) - 0.075).abs() < 1e-15);
        assert_eq!(law.radius_at(0.8), 0.1);
        // Ṙ = (R_max − R₀) / T⁺ = 0.05 / 0.25; mature at t⁺ + T⁺.
        assert!((law.rate() - 0.2).abs() < 1e-15);
        assert_eq!(law.maturity_time(), 0.75);
        let late = GrowthLaw {
            birth_time: 2.0,
            mature_time: 0.5,
            initial_radius: 0.2,
            max_radius: 1.0,
        };
        assert!((late.rate() - 1.6).abs() < 1e-15);
        assert_eq!(late.maturity_time(), 2.5);
        assert!((late.radius_at(2.25) - 0.6).abs() < 1e-15);
    }

    use crate::math::{DVec2, DVec3};

    /// Hexagonally packed discs of radius `r` (spacing `2r`) whose centres lie within `inside`.
    fn hexagonal(r: f64, inside: impl Fn(DVec2) -> bool) -> Vec<DVec2> {
        let mut out = Vec::new();
        for j in -60_i32..=60 {
            for i in -60_i32..=60 {
                let x = DVec2::new(
                    2.0 * r * (f64::from(i) + 0.5 * f64::from(j)),
                    2.0 * r * f64::from(j) * 3.0_f64.sqrt() / 2.0,
                );
                if inside(x) {
                    out.push(x);
                }
            }
        }
        out
    }

    #[test]
    fn a_lone_grain_lies_at_most_its_radius_deep() {
        for (at, r, h) in [
            (DVec2::new(3.0, 4.0), 0.5, 0.25),
            (DVec2::new(-7.3, 0.1), 0.5, 0.1),
            (DVec2::new(0.0, 0.0), 2.0, 0.3),
            (DVec2::new(1e3, -2e3), 0.25, 0.125),
        ] {
            let d = depths(&[at], &[r], h).depth[0];
            assert!(d <= r && d >= r - h * (1.0 + 2.0_f64.sqrt()), "{d} for {r}");
        }
        let at = DVec3::new(1.0, -2.0, 0.5);
        let d = depths(&[at], &[0.5], 0.25).depth[0];
        assert!(d <= 0.5 && d >= 0.5 - 0.25 * (1.0 + 3.0_f64.sqrt()), "{d}");
        // A point has no depth; the layer's cell is then half the layer.
        assert_eq!(depths(&[at], &[0.0], 0.25).depth, [0.0]);
        let layer = GrowthLayer { thickness: 0.5 };
        assert_eq!(layer.cell(&[0.0, 0.0]), 0.25);
        assert_eq!(layer.cell(&[0.25, 0.5, 0.0]), 0.25);
        assert_eq!(layer.deep(&[DVec2::new(3.0, 4.0)], &[0.5]), [false]);
        assert_eq!(layer.deep::<DVec2>(&[], &[]), Vec::<bool>::new());
    }

    /// In a round colony a grain is no deeper than its distance from the circle about it (the
    /// rim's facets lie inside the circle, up to about two radii where the lattice's rows
    /// meet it obliquely), and as deep as the finest grid finds it to within the coarse grid's
    /// margin `h(1 + √2)`.
    #[test]
    fn the_depths_of_a_round_colony_are_its_distances_from_the_rim() {
        let (r, big) = (0.5, 8.0);
        let centre = DVec2::new(3.0, -2.0);
        let grains: Vec<DVec2> = hexagonal(r, |x| x.length() <= big)
            .into_iter()
            .map(|x| x + centre)
            .collect();
        let radii = vec![r; grains.len()];
        let layer = GrowthLayer { thickness: 2.0 };
        let h = layer.cell(&radii);
        let found = depths(&grains, &radii, h);
        let fine = depths(&grains, &radii, h / 10.0);
        assert_eq!((found.cell, fine.cell), (h, h / 10.0));
        let edge = big + r;
        let (mut below, mut above) = (0.0_f64, 0.0_f64);
        for ((x, d), f) in grains.iter().zip(&found.depth).zip(&fine.depth) {
            let circle = edge - (*x - centre).length();
            assert!(
                *d <= circle + h && *f <= circle + h,
                "{x:?} at {d}, {f}: past {circle}"
            );
            assert!(
                *d > circle - 2.0 - h * (1.0 + 2.0_f64.sqrt()),
                "{x:?} at {d}"
            );
            (below, above) = (below.max(f - d), above.max(d - f));
        }
        assert!(
            below <= h * (1.0 + 2.0_f64.sqrt()),
            "coarse below fine by {below}"
        );
        assert!(above <= 0.5 * h, "coarse above fine by {above}");
        // The middle lies the colony's radius deep, less the cells' margin.
        assert!(found.depth[grains.iter().position(|&x| x == centre).unwrap()] > big - 1.0);
        let deep = layer.deep(&grains, &radii);
        assert!(deep.iter().any(|&d| d) && !deep.iter().all(|&d| d));
        for ((x, deep), d) in grains.iter().zip(deep).zip(&found.depth) {
            assert_eq!(deep, *d > 2.0, "{x:?}");
        }
    }

    /// A small lobe budded off a big one has its own edge: its middle lies its own radius deep,
    /// and its rim grows. Measured from a circle about the colony's centre of mass (the rule
    /// before session 26), the whole small lobe would lie inside the big lobe's reach and only
    /// the far tip would grow.
    #[test]
    fn each_lobe_has_its_own_edge() {
        let r = 0.5;
        let small_at = DVec2::new(11.0, 0.0);
        let grains = hexagonal(r, |x| {
            x.length() <= 6.0
                || (x - small_at).length() <= 3.0
                || (x.y.abs() < 0.1 && x.x > 0.0 && x.x < 11.0)
        });
        let radii = vec![r; grains.len()];
        let found = depths(&grains, &radii, 0.25);
        let middle = grains
            .iter()
            .position(|&x| (x - small_at).length() < 1e-9)
            .unwrap();
        let big_middle = grains.iter().position(|&x| x.length() < 1e-9).unwrap();
        // Each middle is about its own lobe's radius deep (within its facets and margin).
        assert!(
            found.depth[middle] > 2.0 && found.depth[middle] <= 3.5 + 0.25,
            "{}",
            found.depth[middle]
        );
        assert!(
            found.depth[big_middle] > 5.0 && found.depth[big_middle] <= 6.5 + 0.25,
            "{}",
            found.depth[big_middle]
        );
        // The small lobe's far rim is no deeper than a radius: it grows under a layer of one.
        for (x, d) in grains.iter().zip(&found.depth) {
            if (*x - small_at).length() > 2.5 && x.x > small_at.x {
                assert!(*d <= r, "{x:?} at {d}");
            }
        }
        // The grains of the chain between them all lie within a radius of the edge.
        let chain: Vec<f64> = grains
            .iter()
            .zip(&found.depth)
            .filter(|(x, _)| x.x > 6.5 && x.x < 7.5)
            .map(|(_, &d)| d)
            .collect();
        assert_eq!(chain.len(), 1, "the chain's grain at x = 7");
        assert!(chain.iter().all(|&d| d <= r), "{chain:?}");
    }

    /// A void the colony encloses is not outside it: the grains around a hole in the middle
    /// lie as deep as the distance to the outer rim, not a radius.
    #[test]
    fn an_enclosed_void_is_not_outside() {
        let r = 0.5;
        let grains = hexagonal(r, |x| x.length() <= 7.0 && x.length() >= 2.5);
        let radii = vec![r; grains.len()];
        let found = depths(&grains, &radii, 0.25);
        for (x, d) in grains.iter().zip(&found.depth) {
            let circle = 7.5 - x.length();
            assert!(*d <= circle + 0.25, "{x:?} at {d}, past {circle}");
            if x.length() < 3.5 {
                assert!(*d > 3.0, "{x:?} by the void at {d}, not {circle}");
            }
        }
    }

    #[test]
    fn the_depths_of_a_ball_of_spheres_are_its_distances_from_the_rim() {
        let r = 0.5;
        let mut grains = Vec::new();
        for i in -5_i32..=5 {
            for j in -5_i32..=5 {
                for k in -5_i32..=5 {
                    let x = DVec3::new(f64::from(i), f64::from(j), f64::from(k));
                    if x.length() <= 4.0 {
                        grains.push(x + DVec3::new(0.3, -1.0, 2.0));
                    }
                }
            }
        }
        let radii = vec![r; grains.len()];
        let found = depths(&grains, &radii, 0.25);
        let centre = DVec3::new(0.3, -1.0, 2.0);
        let edge = grains
            .iter()
            .map(|&x| (x - centre).length() + r)
            .fold(0.0, f64::max);
        for (x, d) in grains.iter().zip(&found.depth) {
            let sphere = edge - (*x - centre).length();
            assert!(*d <= sphere + 0.25, "{x:?} at {d}, past {sphere}");
            assert!(*d > sphere - 2.0, "{x:?} at {d}, not {sphere}");
        }
        // The rim's terraces, where the lattice's planes meet the sphere obliquely, reach two
        // radii in (a lone sphere's margin is `h(1 + √3)`), and the middle is deep.
        let middle = grains.iter().position(|&x| x == centre).unwrap();
        assert!(found.depth[middle] > edge - 2.0, "{}", found.depth[middle]);
    }

    /// Grains spread far apart coarsen the cells rather than take the memory of a fine grid.
    #[test]
    fn a_scattered_scene_coarsens_the_grid_to_its_cap() {
        let grains = [DVec2::new(0.0, 0.0), DVec2::new(1e5, 3e4)];
        let found = depths(&grains, &[0.5, 0.5], 0.25);
        let cells = (1e5 / found.cell + 8.0) * (3e4 / found.cell + 8.0);
        #[expect(clippy::cast_precision_loss, reason = "2^24")]
        let cap = DEPTH_GRID_MAX_CELLS as f64;
        assert!(
            found.cell > 0.25 && cells <= cap,
            "{} cells of {}",
            cells,
            found.cell
        );
        assert!(cells > 0.5 * cap, "{cells}");
        assert_eq!(found.depth, [0.0, 0.0]);
    }

    #[test]
    fn the_lower_envelope_is_the_brute_force_transform() {
        let mut state = 12_345_u64;
        for n in [1_usize, 2, 3, 7, 40] {
            for _ in 0..20 {
                let f: Vec<f64> = (0..n)
                    .map(|_| {
                        state = crate::budding::mix(state);
                        match state % 4 {
                            0 => 0.0,
                            1 => 1e12,
                            _ => f64::from(u32::try_from(state % 50).unwrap()),
                        }
                    })
                    .collect();
                let mut e = Envelope::new(n + 3);
                e.f[..n].copy_from_slice(&f);
                for (p, s) in e.site.iter_mut().enumerate() {
                    *s = 100 + u32::try_from(p).unwrap();
                }
                e.transform(n);
                for q in 0..n {
                    let cost =
                        |p: usize| f64::from(u32::try_from(q.abs_diff(p)).unwrap()).powi(2) + f[p];
                    let brute = (0..n).map(cost).fold(f64::INFINITY, f64::min);
                    assert_eq!(e.out[q], brute, "{f:?} at {q}");
                    let p = usize::try_from(e.out_site[q] - 100).unwrap();
                    assert_eq!(cost(p), brute, "{f:?} at {q}: site {p}");
                }
            }
        }
    }
}
