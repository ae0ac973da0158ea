//! Closed forms: the continuum limit of the implicit step for one bud growing on one mother.
//!
//! In the limit `dt → 0` the implicit step keeps the pair exactly in contact,
//! `x_b − x_m = a + R` (mother radius `a`, bud radius `R`, positions along the contact normal),
//! and conserves the momentum of the induced motion, `M ẋ_m + m(R) ẋ_b = 0`. Eliminating time,
//! `dx_m = −w(R) dR` with the bud's share `w(R) = m(R)/(M + m(R)) = R^d/(a^d + R^d)` for equal
//! densities in `d` dimensions. So
//!
//! ```text
//! x_m(R) = x_m(R₀) − [F(R) − F(R₀)],     x_b(R) = x_m(R) + a + R,
//! F(r) = r − a·atan(r/a)                                              (d = 2)
//! F(r) = r − a³·[ ln((r+a)²/(r²−ar+a²))/(6a²) + atan((2r−a)/(√3 a))/(√3 a²) ]   (d = 3)
//! ```
//!
//! The centre of mass is *not* conserved although momentum is: the bud's mass appears at the
//! bud, `d(M_tot r_com)/dt = ṁ x_b`. For the seed's scene (a bud growing from nothing to the
//! mother's size in 2-D) it ends `π a / 4` beyond the mother's starting point — the "unphysical
//! shift of about 0.08" the seed reports is exactly this, `π/4 × 0.1 = 0.0785`, and is no error
//! of the algorithm. `docs/closed_form.md` derives all of it, and the leading discretisation
//! errors of the two mass weightings, whose coefficients are given here too.

use crate::growth::GrowthLaw;

/// One bud growing on one mother of radius `mother_radius`, equal densities, in `dimension` 2 or
/// 3. Positions are coordinates along the contact normal (mother → bud).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoGrainReference {
    /// 2 (discs) or 3 (spheres).
    pub dimension: u32,
    /// The mother's radius `a` (constant).
    pub mother_radius: f64,
    /// The mother's coordinate at the start.
    pub mother_start: f64,
    /// The bud's growth law; at the start the bud touches the mother.
    pub bud: GrowthLaw,
}

impl TwoGrainReference {
    /// The bud's share `w(R) = R^d / (a^d + R^d)` of each separation.
    #[must_use]
    pub fn bud_share(&self, r: f64) -> f64 {
        let (rd, ad) = self.powers(r);
        if rd + ad > 0.0 { rd / (ad + rd) } else { 0.5 }
    }

    /// Derivative `w'(R)`.
    #[must_use]
    pub fn bud_share_derivative(&self, r: f64) -> f64 {
        let d = f64::from(self.dimension);
        let (rd, ad) = self.powers(r);
        if r <= 0.0 {
            return 0.0;
        }
        d * ad * rd / r / ((ad + rd) * (ad + rd))
    }

    fn powers(&self, r: f64) -> (f64, f64) {
        let a = self.mother_radius;
        match self.dimension {
            2 => (r * r, a * a),
            _ => (r * r * r, a * a * a),
        }
    }

    /// An antiderivative `F` of [`Self::bud_share`].
    #[must_use]
    pub fn share_integral(&self, r: f64) -> f64 {
        let a = self.mother_radius;
        match self.dimension {
            2 => r - a * (r / a).atan(),
            _ => {
                let s3 = 3f64.sqrt();
                let log = ((r + a) * (r + a) / (r * r - a * r + a * a)).ln() / (6.0 * a * a);
                let atan = ((2.0 * r - a) / (s3 * a)).atan() / (s3 * a * a);
                r - a * a * a * (log + atan)
            }
        }
    }

    /// How far the mother has been pushed back once the bud has radius `r`.
    #[must_use]
    pub fn mother_shift(&self, r: f64) -> f64 {
        self.share_integral(r) - self.share_integral(self.bud.initial_radius)
    }

    /// Coordinates `(mother, bud)` once the bud has radius `r`.
    #[must_use]
    pub fn positions_at_radius(&self, r: f64) -> (f64, f64) {
        let xm = self.mother_start - self.mother_shift(r);
        (xm, xm + self.mother_radius + r)
    }

    /// Coordinates `(mother, bud)` at time `t`.
    #[must_use]
    pub fn positions_at(&self, t: f64) -> (f64, f64) {
        self.positions_at_radius(self.bud.radius_at(t))
    }

    /// Centre of mass at time `t`.
    #[must_use]
    pub fn centre_of_mass_at(&self, t: f64) -> f64 {
        let r = self.bud.radius_at(t);
        let (xm, xb) = self.positions_at_radius(r);
        let w = self.bud_share(r);
        (1.0 - w) * xm + w * xb
    }

    /// Induced velocities `(mother, bud)` at time `t` (the seed's Eqs. 9–10 as `dt → 0`).
    #[must_use]
    pub fn velocities_at(&self, t: f64) -> (f64, f64) {
        let growing = t >= self.bud.birth_time && t < self.bud.maturity_time();
        if !growing {
            return (0.0, 0.0);
        }
        let rate = self.bud.rate();
        let w = self.bud_share(self.bud.radius_at(t));
        (-w * rate, (1.0 - w) * rate)
    }

    /// Leading error of the mother's final coordinate with end-of-step weighting, per unit `dt`:
    /// the right Riemann sum of `w` over steps `ΔR = Ṙ dt` errs by `−½ ΔR [w(R_end) − w(R₀)]`
    /// (the mother is pushed too far), so the error is first order.
    #[must_use]
    pub fn end_of_step_error_per_dt(&self) -> f64 {
        let b = &self.bud;
        -0.5 * b.rate() * (self.bud_share(b.max_radius) - self.bud_share(b.initial_radius))
    }

    /// Leading error of the mother's final coordinate with midpoint weighting, per unit `dt²`:
    /// the midpoint rule errs by `ΔR²/24 [w'(R_end) − w'(R₀)]`, second order.
    #[must_use]
    pub fn midpoint_error_per_dt2(&self) -> f64 {
        let b = &self.bud;
        let rate = b.rate();
        rate * rate / 24.0
            * (self.bud_share_derivative(b.max_radius)
                - self.bud_share_derivative(b.initial_radius))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn paper(dimension: u32) -> TwoGrainReference {
        TwoGrainReference {
            dimension,
            mother_radius: 0.1,
            mother_start: 1.0,
            bud: GrowthLaw {
                birth_time: 0.5,
                mature_time: 0.25,
                initial_radius: 0.0,
                max_radius: 0.1,
            },
        }
    }

    /// Composite Simpson rule, to check the antiderivatives independently.
    fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
        let h = (b - a) / n as f64;
        let mut s = f(a) + f(b);
        for k in 1..n {
            s += f(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    #[test]
    fn antiderivatives_match_quadrature_in_2d_and_3d() {
        for d in [2, 3] {
            let r = paper(d);
            for &x in &[0.01, 0.05, 0.1, 0.3] {
                let q = simpson(|s| r.bud_share(s), 0.0, x, 2000);
                assert!((r.mother_shift(x) - q).abs() < 1e-13, "d = {d}, R = {x}");
            }
        }
    }

    #[test]
    fn share_derivative_matches_finite_difference() {
        for d in [2, 3] {
            let r = paper(d);
            let h = 1e-6;
            for &x in &[0.02, 0.1] {
                let fd = (r.bud_share(x + h) - r.bud_share(x - h)) / (2.0 * h);
                assert!((r.bud_share_derivative(x) - fd).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn the_papers_eight_percent_shift_is_pi_a_over_four() {
        let r = paper(2);
        let com = r.centre_of_mass_at(1.0);
        assert!((com - (1.0 + PI * 0.1 / 4.0)).abs() < 1e-15);
        assert!((com - 1.0 - 0.0785).abs() < 1e-4);
        // Before birth the bud is massless and the centre of mass is the mother's.
        assert_eq!(r.centre_of_mass_at(0.2), 1.0);
    }

    #[test]
    fn contact_is_kept_and_bud_moves_by_the_complementary_share() {
        let r = paper(3);
        let (xm, xb) = r.positions_at(0.6);
        let rb = r.bud.radius_at(0.6);
        assert!((xb - xm - 0.1 - rb).abs() < 1e-15);
        let (vm, vb) = r.velocities_at(0.6);
        assert!((vb - vm - r.bud.rate()).abs() < 1e-15);
        // Momentum: M vm + m vb = 0 with equal densities.
        let ratio = (rb / 0.1).powi(3);
        assert!((vm + ratio * vb).abs() < 1e-15);
    }

    /// The paper's scene with the bud starting at radius 0.02 (so `w(R₀)` and `w'(R₀)` are not
    /// zero, as they are from nothing).
    fn from_a_seedling(dimension: u32) -> TwoGrainReference {
        let mut r = paper(dimension);
        r.bud.initial_radius = 0.02;
        r
    }

    #[test]
    fn error_coefficients_predict_the_discrete_sums() {
        // The mother's discrete shift is the sum over steps of the bud's share times the step's
        // growth, the share taken at the step's end or at its midpoint; against the closed form
        // its error over dt (end) or dt² (midpoint) must approach the coefficients.
        for d in [2, 3] {
            let r = from_a_seedling(d);
            let (b, steps) = (r.bud, 2000);
            let dr = (b.max_radius - b.initial_radius) / f64::from(steps);
            let dt = b.mature_time / f64::from(steps);
            let at = |k: f64| b.initial_radius + k * dr;
            let exact = -r.mother_shift(b.max_radius);
            let end: f64 = -(1..=steps)
                .map(|k| r.bud_share(at(f64::from(k))) * dr)
                .sum::<f64>();
            let mid: f64 = -(0..steps)
                .map(|k| r.bud_share(at(f64::from(k) + 0.5)) * dr)
                .sum::<f64>();
            let (e1, c1) = ((end - exact) / dt, r.end_of_step_error_per_dt());
            let (e2, c2) = ((mid - exact) / (dt * dt), r.midpoint_error_per_dt2());
            assert!((e1 / c1 - 1.0).abs() < 1e-3, "d = {d}: end {e1} vs {c1}");
            assert!(
                (e2 / c2 - 1.0).abs() < 1e-3,
                "d = {d}: midpoint {e2} vs {c2}"
            );
        }
    }

    #[test]
    fn shares_and_their_slopes_at_the_edges() {
        for d in [2, 3] {
            let r = paper(d);
            // A bud of nothing takes no share, and the share grows from zero slope.
            assert_eq!(r.bud_share(0.0), 0.0);
            assert_eq!(r.bud_share_derivative(0.0), 0.0);
            // Equal grains share equally; a huge bud takes nearly all.
            assert!((r.bud_share(0.1) - 0.5).abs() < 1e-15);
            assert!(r.bud_share(1e3) > 1.0 - 1e-8);
            // Two massless grains share equally, as `relaxation::shares` has them.
            let mut massless = r;
            massless.mother_radius = 0.0;
            assert_eq!(massless.bud_share(0.0), 0.5);
        }
    }

    #[test]
    fn the_bud_moves_only_while_it_grows() {
        for d in [2, 3] {
            let r = from_a_seedling(d);
            let rate = r.bud.rate();
            assert!((rate - 0.32).abs() < 1e-15);
            // Before birth and from maturity on, nothing moves.
            for t in [0.0, 0.499, 0.75, 0.8, 2.0] {
                assert_eq!(r.velocities_at(t), (0.0, 0.0), "d = {d}, t = {t}");
            }
            // At birth the seedling of radius 0.02 already takes its share.
            let w = r.bud_share(0.02);
            assert!(w > 0.0);
            let (vm, vb) = r.velocities_at(0.5);
            assert!((vm + w * rate).abs() < 1e-15 && (vb - (1.0 - w) * rate).abs() < 1e-15);
            // Just before maturity, at nearly equal radii, the shares are nearly equal.
            let (vm, vb) = r.velocities_at(0.749_999);
            assert!((vm + 0.5 * rate).abs() < 1e-5 && (vb - 0.5 * rate).abs() < 1e-5);
            // The mother is pushed by the integral of the share from the seedling's radius.
            let (xm, xb) = r.positions_at(0.75);
            let q = simpson(|s| r.bud_share(s), 0.02, 0.1, 2000);
            assert!((xm - (1.0 - q)).abs() < 1e-13, "d = {d}");
            assert!((xb - xm - 0.2).abs() < 1e-15);
        }
    }

    #[test]
    fn error_coefficients_of_the_paper_scene() {
        let r = paper(2);
        // -1/2 * 0.4 * (1/2 - 0) = -0.1
        assert!((r.end_of_step_error_per_dt() + 0.1).abs() < 1e-15);
        // 0.4^2/24 * 1/(2a) = 0.16 / 4.8
        assert!((r.midpoint_error_per_dt2() - 0.16 / 4.8).abs() < 1e-14);
    }
}
