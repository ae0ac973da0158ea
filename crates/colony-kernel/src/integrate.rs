//! Explicit time integration of forces.

use rayon::prelude::*;

use crate::math::Vector;

const MIN_PARALLEL_LEN: usize = 4096;

/// One semi-implicit (symplectic) Euler step with linear drag `−c v` taken implicitly:
/// `v ← (v + dt F/m) / (1 + dt c/m)`, then `x ← x + dt v`. The implicit drag is unconditionally
/// stable, however strong (the overdamped limit `v → F/c`).
///
/// A massless grain (radius 0, not yet born or just budded) has no inertia to integrate: it feels
/// no acceleration and keeps its velocity. Its placement is the relaxation's job.
///
/// # Panics
/// Panics if the slices disagree in length.
pub fn symplectic_euler<V: Vector>(
    positions: &mut [V],
    velocities: &mut [V],
    forces: &[V],
    masses: &[f64],
    drag: f64,
    dt: f64,
) {
    assert_eq!(positions.len(), velocities.len());
    assert_eq!(positions.len(), forces.len());
    assert_eq!(positions.len(), masses.len());
    positions
        .par_iter_mut()
        .zip(velocities.par_iter_mut())
        .zip(forces.par_iter().zip(masses.par_iter()))
        .with_min_len(MIN_PARALLEL_LEN)
        .for_each(|((x, v), (&f, &m))| {
            if m > 0.0 {
                *v = (*v + f * (dt / m)) * (1.0 / (1.0 + dt * drag / m));
            }
            *x += *v * dt;
        });
}

/// Free flight `x ← x + dt v` (a scene with velocities but no force).
///
/// # Panics
/// Panics if the slices disagree in length.
pub fn drift<V: Vector>(positions: &mut [V], velocities: &[V], dt: f64) {
    assert_eq!(positions.len(), velocities.len());
    positions
        .par_iter_mut()
        .zip(velocities.par_iter())
        .with_min_len(MIN_PARALLEL_LEN)
        .for_each(|(x, &v)| *x += v * dt);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::DVec2;

    #[test]
    fn constant_force_gives_the_symplectic_euler_update() {
        let mut x = [DVec2::ZERO];
        let mut v = [DVec2::X];
        symplectic_euler(&mut x, &mut v, &[DVec2::Y * 2.0], &[2.0], 0.0, 0.5);
        assert_eq!(v[0], DVec2::new(1.0, 0.5));
        assert_eq!(x[0], DVec2::new(0.5, 0.25));
    }

    #[test]
    fn massless_grain_is_not_accelerated() {
        let mut x = [DVec2::ZERO];
        let mut v = [DVec2::ZERO];
        symplectic_euler(&mut x, &mut v, &[DVec2::X], &[0.0], 0.0, 1.0);
        assert_eq!((x[0], v[0]), (DVec2::ZERO, DVec2::ZERO));
    }

    #[test]
    fn strong_drag_gives_the_overdamped_velocity() {
        let mut x = [DVec2::ZERO];
        let mut v = [DVec2::ZERO];
        for _ in 0..50 {
            symplectic_euler(&mut x, &mut v, &[DVec2::X * 3.0], &[1.0], 1e6, 0.1);
        }
        assert!((v[0].x - 3.0 / 1e6).abs() < 1e-12, "terminal velocity F/c");
        let mut v = [DVec2::X];
        symplectic_euler(&mut x, &mut v, &[DVec2::ZERO], &[1.0], 1.0, 1.0);
        assert_eq!(v[0], DVec2::X * 0.5, "implicit decay 1/(1 + c dt/m)");
        // A heavier grain decays more slowly: m = 4, c dt = 1, so v ← v / (1 + 1/4).
        let mut v = [DVec2::X];
        symplectic_euler(&mut x, &mut v, &[DVec2::ZERO], &[4.0], 1.0, 1.0);
        assert_eq!(v[0], DVec2::X * 0.8, "implicit decay 1/(1 + c dt/m)");
    }

    #[test]
    fn drift_moves_at_constant_velocity() {
        let mut x = [DVec2::ZERO];
        drift(&mut x, &[DVec2::new(1.0, -2.0)], 0.25);
        assert_eq!(x[0], DVec2::new(0.25, -0.5));
    }
}
