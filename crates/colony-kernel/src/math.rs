//! The math façade: names the vector types once and the one trait the kernels are generic over,
//! with two mass helpers: a ball's mass, and a set of grains' total mass and centre of mass.
//!
//! Every kernel is written once, for any [`Vector`]; 2-D runs on [`DVec2`] (discs) and 3-D on
//! [`DVec3`] (spheres). Nothing outside this module names a concrete dimension.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};
use std::sync::atomic::{AtomicU64, Ordering};

pub use glam::{DVec2, DVec3};

/// A point or displacement in the simulation's space (2-D or 3-D, `f64` components).
pub trait Vector:
    Copy
    + Debug
    + PartialEq
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
    + AddAssign
    + SubAssign
{
    /// Number of components: 2 or 3.
    const DIM: usize;
    /// The zero vector.
    const ZERO: Self;
    /// The unit vector along the first axis: the documented fallback contact normal for
    /// coincident centres.
    const UNIT_X: Self;

    /// Dot product.
    #[must_use]
    fn dot(self, other: Self) -> f64;

    /// Euclidean length.
    #[must_use]
    fn length(self) -> f64 {
        self.dot(self).sqrt()
    }

    /// Component `k` (`k < DIM`).
    ///
    /// # Panics
    /// Panics if `k >= DIM`.
    #[must_use]
    fn component(self, k: usize) -> f64;

    /// Builds a vector from its components `f(0), …, f(DIM − 1)`.
    #[must_use]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self;

    /// Builds a vector from exactly `DIM` components; `None` if the slice has another length.
    #[must_use]
    fn try_from_slice(components: &[f64]) -> Option<Self>;

    /// The components as a `Vec` of length `DIM`.
    #[must_use]
    fn to_vec(self) -> Vec<f64> {
        (0..Self::DIM).map(|k| self.component(k)).collect()
    }

    /// True when every component is finite.
    #[must_use]
    fn is_finite(self) -> bool {
        (0..Self::DIM).all(|k| self.component(k).is_finite())
    }

    /// The vector as atomics, one `AtomicU64` holding each component's `f64` bits, for the
    /// passes whose tasks share a vector of them (the coloured sweeps). It has the size and
    /// alignment of `Self`, so a `Vec<Self>` becomes a `Vec<Self::Shared>` and back in place,
    /// in the same allocation.
    type Shared: Send + Sync;

    /// `self` as atomics.
    #[must_use]
    fn to_shared(self) -> Self::Shared;

    /// The vector `shared` holds (relaxed loads).
    #[must_use]
    fn load_shared(shared: &Self::Shared) -> Self;

    /// Writes `self` into `shared` (relaxed stores).
    fn store_shared(self, shared: &Self::Shared);

    /// Volume of a ball of this dimension with radius `r`: π r² in 2-D, 4/3 π r³ in 3-D.
    #[must_use]
    fn ball_volume(r: f64) -> f64;

    /// A unit vector uniformly distributed on the circle (2-D, angle `2πu`) or the sphere
    /// (3-D, `z = 2u − 1`, azimuth `2πv`) for `u, v` uniform in `[0, 1)`.
    #[must_use]
    fn unit_from_uniforms(u: f64, v: f64) -> Self;

    /// The unit vector at `angle` from the unit vector `self`, turned about it by `u ∈ [0, 1)`:
    /// in 2-D the sign of the rotation (`u < ½` counter-clockwise), in 3-D the azimuth `2πu`.
    #[must_use]
    fn tilt(self, angle: f64, u: f64) -> Self;

    /// `self / |self|`, or the first axis for a zero or non-finite vector.
    #[must_use]
    fn normalize_or_x(self) -> Self {
        let l = self.length();
        if l > 0.0 && l.is_finite() {
            self * (1.0 / l)
        } else {
            Self::UNIT_X
        }
    }
}

impl Vector for DVec2 {
    const DIM: usize = 2;
    const ZERO: Self = DVec2::ZERO;
    const UNIT_X: Self = DVec2::X;

    type Shared = [AtomicU64; 2];

    fn to_shared(self) -> Self::Shared {
        [
            AtomicU64::new(self.x.to_bits()),
            AtomicU64::new(self.y.to_bits()),
        ]
    }

    fn load_shared([s0, s1]: &Self::Shared) -> Self {
        DVec2::new(
            f64::from_bits(s0.load(Ordering::Relaxed)),
            f64::from_bits(s1.load(Ordering::Relaxed)),
        )
    }

    fn store_shared(self, [s0, s1]: &Self::Shared) {
        s0.store(self.x.to_bits(), Ordering::Relaxed);
        s1.store(self.y.to_bits(), Ordering::Relaxed);
    }

    fn dot(self, other: Self) -> f64 {
        DVec2::dot(self, other)
    }

    fn component(self, k: usize) -> f64 {
        self[k]
    }

    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        DVec2::new(f(0), f(1))
    }

    fn try_from_slice(components: &[f64]) -> Option<Self> {
        match components {
            [x, y] => Some(DVec2::new(*x, *y)),
            _ => None,
        }
    }

    fn ball_volume(r: f64) -> f64 {
        std::f64::consts::PI * r * r
    }

    fn unit_from_uniforms(u: f64, _v: f64) -> Self {
        let (s, c) = (std::f64::consts::TAU * u).sin_cos();
        DVec2::new(c, s)
    }

    fn tilt(self, angle: f64, u: f64) -> Self {
        let a = if u < 0.5 { angle } else { -angle };
        DVec2::from_angle(a).rotate(self)
    }
}

impl Vector for DVec3 {
    const DIM: usize = 3;
    const ZERO: Self = DVec3::ZERO;
    const UNIT_X: Self = DVec3::X;

    type Shared = [AtomicU64; 3];

    fn to_shared(self) -> Self::Shared {
        [
            AtomicU64::new(self.x.to_bits()),
            AtomicU64::new(self.y.to_bits()),
            AtomicU64::new(self.z.to_bits()),
        ]
    }

    fn load_shared([s0, s1, s2]: &Self::Shared) -> Self {
        DVec3::new(
            f64::from_bits(s0.load(Ordering::Relaxed)),
            f64::from_bits(s1.load(Ordering::Relaxed)),
            f64::from_bits(s2.load(Ordering::Relaxed)),
        )
    }

    fn store_shared(self, [s0, s1, s2]: &Self::Shared) {
        s0.store(self.x.to_bits(), Ordering::Relaxed);
        s1.store(self.y.to_bits(), Ordering::Relaxed);
        s2.store(self.z.to_bits(), Ordering::Relaxed);
    }

    fn dot(self, other: Self) -> f64 {
        DVec3::dot(self, other)
    }

    fn component(self, k: usize) -> f64 {
        self[k]
    }

    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        DVec3::new(f(0), f(1), f(2))
    }

    fn try_from_slice(components: &[f64]) -> Option<Self> {
        match components {
            [x, y, z] => Some(DVec3::new(*x, *y, *z)),
            _ => None,
        }
    }

    fn ball_volume(r: f64) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * r * r * r
    }

    fn unit_from_uniforms(u: f64, v: f64) -> Self {
        let z = 2.0 * u - 1.0;
        let rho = (1.0 - z * z).max(0.0).sqrt();
        let (s, c) = (std::f64::consts::TAU * v).sin_cos();
        DVec3::new(rho * c, rho * s, z)
    }

    fn tilt(self, angle: f64, u: f64) -> Self {
        let (e1, e2) = self.any_orthonormal_pair();
        let (s, c) = (std::f64::consts::TAU * u).sin_cos();
        let perp = e1 * c + e2 * s;
        (self * angle.cos() + perp * angle.sin()).normalize_or_x()
    }
}

/// Mass of a grain of radius `r` and uniform `density` (per area in 2-D, seed Eq. 7; per volume
/// in 3-D).
#[must_use]
pub fn ball_mass<V: Vector>(r: f64, density: f64) -> f64 {
    density * V::ball_volume(r)
}

/// Total mass of grains given as `(position, mass)`, and their centre of mass, both summed in the
/// order given. The centre is `None` when the total mass is not positive (no grains, or only
/// massless ones): each caller chooses its own fallback.
#[must_use]
pub fn mass_and_centre<V: Vector>(grains: impl IntoIterator<Item = (V, f64)>) -> (f64, Option<V>) {
    let (mass, moment) = grains
        .into_iter()
        .fold((0.0, V::ZERO), |(mass, moment), (x, m)| {
            (mass + m, moment + x * m)
        });
    (mass, (mass > 0.0).then(|| moment * (1.0 / mass)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_centre_of_mass_weights_each_position_by_its_mass() {
        let (mass, centre) = mass_and_centre([(DVec2::ZERO, 1.0), (DVec2::new(4.0, 8.0), 3.0)]);
        assert_eq!((mass, centre), (4.0, Some(DVec2::new(3.0, 6.0))));
        let one = mass_and_centre([(DVec3::new(1.0, 2.0, 3.0), 0.5)]);
        assert_eq!(one, (0.5, Some(DVec3::new(1.0, 2.0, 3.0))));
    }

    #[test]
    fn no_mass_has_no_centre() {
        assert_eq!(mass_and_centre::<DVec2>([]), (0.0, None));
        assert_eq!(
            mass_and_centre([(DVec2::X, 0.0), (DVec2::Y, 0.0)]),
            (0.0, None)
        );
    }

    #[test]
    fn mass_in_2d_is_pi_sigma_r_squared() {
        assert_eq!(ball_mass::<DVec2>(0.1, 2.0), 2.0 * PI * 0.01);
        assert_eq!(ball_mass::<DVec2>(0.0, 2.0), 0.0);
    }

    #[test]
    fn mass_in_3d_is_four_thirds_pi_rho_r_cubed() {
        let m = ball_mass::<DVec3>(0.5, 3.0);
        assert!((m - 3.0 * 4.0 / 3.0 * PI * 0.125).abs() < 1e-15);
    }

    #[test]
    fn tilt_keeps_unit_length_and_turns_by_the_angle() {
        let a = <DVec3 as Vector>::unit_from_uniforms(0.3, 0.7);
        assert!((a.length() - 1.0).abs() < 1e-15);
        for u in [0.0, 0.25, 0.9] {
            let b = a.tilt(0.5, u);
            assert!((b.length() - 1.0).abs() < 1e-15);
            assert!((Vector::dot(a, b) - 0.5f64.cos()).abs() < 1e-14);
        }
        let c = <DVec2 as Vector>::unit_from_uniforms(0.25, 0.0);
        assert!((c - DVec2::Y).length() < 1e-15);
        assert!((c.tilt(std::f64::consts::FRAC_PI_2, 0.1) + DVec2::X).length() < 1e-15);
        // From `u = ½` on, clockwise.
        for u in [0.5, 0.7] {
            assert!((c.tilt(std::f64::consts::FRAC_PI_2, u) - DVec2::X).length() < 1e-15);
        }
    }

    #[test]
    fn from_slice_checks_the_dimension() {
        assert_eq!(
            <DVec2 as Vector>::try_from_slice(&[1.0, 2.0]),
            Some(DVec2::new(1.0, 2.0))
        );
        assert_eq!(<DVec2 as Vector>::try_from_slice(&[1.0, 2.0, 3.0]), None);
        assert_eq!(<DVec3 as Vector>::try_from_slice(&[1.0, 2.0]), None);
        assert_eq!(
            <DVec3 as Vector>::try_from_slice(&[1.0, 2.0, 3.0]),
            Some(DVec3::new(1.0, 2.0, 3.0))
        );
        assert_eq!(DVec3::new(1.0, 2.0, 3.0).to_vec(), vec![1.0, 2.0, 3.0]);
    }

    #[test]
    fn uniforms_map_to_the_sphere_by_height_and_azimuth() {
        // z = 2u − 1, azimuth 2πv.
        let at = |u, v| <DVec3 as Vector>::unit_from_uniforms(u, v);
        assert!((at(0.0, 0.3) - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-15);
        assert!((at(0.5, 0.25) - DVec3::Y).length() < 1e-15);
        assert!((at(0.75, 0.5) - DVec3::new(-(0.75f64.sqrt()), 0.0, 0.5)).length() < 1e-15);
    }

    #[test]
    fn from_fn_fills_every_component_in_order() {
        assert_eq!(
            <DVec2 as Vector>::from_fn(|k| k as f64 + 0.5),
            DVec2::new(0.5, 1.5)
        );
        assert_eq!(
            <DVec3 as Vector>::from_fn(|k| k as f64 + 0.5),
            DVec3::new(0.5, 1.5, 2.5)
        );
    }

    #[test]
    fn normalising_falls_back_on_the_first_axis() {
        let unit = DVec2::new(3.0, 4.0).normalize_or_x();
        assert!((unit - DVec2::new(0.6, 0.8)).length() < 1e-15, "{unit:?}");
        assert_eq!(
            DVec3::new(0.0, 0.0, -2.0).normalize_or_x(),
            DVec3::new(0.0, 0.0, -1.0)
        );
        for bad in [
            DVec2::ZERO,
            DVec2::new(f64::INFINITY, 0.0),
            DVec2::new(f64::NAN, 1.0),
        ] {
            assert_eq!(bad.normalize_or_x(), DVec2::X, "{bad:?}");
        }
    }

    #[test]
    fn a_vector_is_finite_only_when_every_component_is() {
        assert!(Vector::is_finite(DVec2::new(1.0, -2.0)));
        assert!(Vector::is_finite(DVec3::new(0.0, 1e300, -5.0)));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!Vector::is_finite(DVec2::new(1.0, bad)));
            assert!(!Vector::is_finite(DVec2::new(bad, 1.0)));
            assert!(!Vector::is_finite(DVec3::new(1.0, 2.0, bad)));
        }
    }
}
