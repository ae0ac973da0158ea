//! The math façade: names the vector types once and the one trait the kernels are generic over.
//!
//! Every kernel is written once, for any [`Vector`]; 2-D runs on [`DVec2`] (discs) and 3-D on
//! [`DVec3`] (spheres). Nothing outside this module names a concrete dimension.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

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

    /// Volume of a ball of this dimension with radius `r`: π r² in 2-D, 4/3 π r³ in 3-D.
    #[must_use]
    fn ball_volume(r: f64) -> f64;
}

impl Vector for DVec2 {
    const DIM: usize = 2;
    const ZERO: Self = DVec2::ZERO;
    const UNIT_X: Self = DVec2::X;

    fn dot(self, other: Self) -> f64 {
        DVec2::dot(self, other)
    }

    fn component(self, k: usize) -> f64 {
        self[k]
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
}

impl Vector for DVec3 {
    const DIM: usize = 3;
    const ZERO: Self = DVec3::ZERO;
    const UNIT_X: Self = DVec3::X;

    fn dot(self, other: Self) -> f64 {
        DVec3::dot(self, other)
    }

    fn component(self, k: usize) -> f64 {
        self[k]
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
}

/// Mass of a grain of radius `r` and uniform `density` (per area in 2-D, seed Eq. 7; per volume
/// in 3-D).
#[must_use]
pub fn ball_mass<V: Vector>(r: f64, density: f64) -> f64 {
    density * V::ball_volume(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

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
    fn from_slice_checks_the_dimension() {
        assert_eq!(
            <DVec2 as Vector>::try_from_slice(&[1.0, 2.0]),
            Some(DVec2::new(1.0, 2.0))
        );
        assert_eq!(<DVec2 as Vector>::try_from_slice(&[1.0, 2.0, 3.0]), None);
        assert_eq!(<DVec3 as Vector>::try_from_slice(&[1.0, 2.0]), None);
        assert_eq!(DVec3::new(1.0, 2.0, 3.0).to_vec(), vec![1.0, 2.0, 3.0]);
    }
}
