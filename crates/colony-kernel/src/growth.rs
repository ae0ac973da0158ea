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
/// colony's edge grow and bud. The edge is the farthest grain surface from the colony's centre,
/// so a grain's centre lies at least its own radius inside it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GrowthLayer<V> {
    /// The colony's centre (of mass).
    pub centre: V,
    /// The farthest distance of a grain's surface from `centre`.
    pub edge: f64,
    /// How far inside the edge a grain's centre may lie and still grow.
    pub thickness: f64,
}

impl<V: Vector> GrowthLayer<V> {
    /// The layer of `thickness` for grains given as `(position, radius)`, about `centre`.
    #[must_use]
    pub fn new(centre: V, thickness: f64, grains: impl IntoIterator<Item = (V, f64)>) -> Self {
        let edge = grains
            .into_iter()
            .map(|(x, r)| (x - centre).length() + r)
            .fold(0.0, f64::max);
        Self {
            centre,
            edge,
            thickness,
        }
    }

    /// Whether a grain centred at `x` lies deeper than the layer, and so pauses.
    #[must_use]
    pub fn is_deep(&self, x: V) -> bool {
        self.edge - (x - self.centre).length() > self.thickness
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

    #[test]
    fn a_lone_grain_lies_its_radius_inside_the_edge() {
        use crate::math::DVec2;
        let at = DVec2::new(3.0, 4.0);
        let layer = |thickness| GrowthLayer::new(at, thickness, [(at, 0.5)]);
        assert_eq!(layer(0.5).edge, 0.5);
        assert!(!layer(0.5).is_deep(at));
        assert!(layer(0.499).is_deep(at));
    }

    #[test]
    fn the_centre_of_a_hexagon_is_deep_and_its_ring_is_not() {
        use crate::math::DVec2;
        let ring: Vec<DVec2> = (0..6)
            .map(|k| DVec2::from_angle(std::f64::consts::FRAC_PI_3 * f64::from(k)))
            .collect();
        let grains = std::iter::once(DVec2::ZERO).chain(ring.iter().copied());
        let layer = GrowthLayer::new(DVec2::ZERO, 0.6, grains.map(|x| (x, 0.5)));
        assert!((layer.edge - 1.5).abs() < 1e-15);
        assert!(layer.is_deep(DVec2::ZERO));
        assert!(ring.iter().all(|&x| !layer.is_deep(x)));
    }
}
