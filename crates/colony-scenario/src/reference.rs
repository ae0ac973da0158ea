//! Recognises scenes that have a closed-form solution, and places that solution in space.

use colony_kernel::reference::TwoGrainReference;

use crate::Scenario;

/// A scene of one bud growing on one resting mother, touching, under the implicit relaxation
/// and nothing else: the continuum limit is [`TwoGrainReference`], along `axis` from `origin`.
#[derive(Clone, Debug, PartialEq)]
pub struct TwoGrainCase {
    /// The closed form, with coordinates measured along `axis` from `origin`.
    pub reference: TwoGrainReference,
    /// Index of the mother in `grains`.
    pub mother: usize,
    /// Index of the bud in `grains`.
    pub bud: usize,
    /// The mother's starting position.
    pub origin: Vec<f64>,
    /// Unit vector from the mother to the bud.
    pub axis: Vec<f64>,
}

impl TwoGrainCase {
    /// The point `origin + s·axis`.
    #[must_use]
    pub fn point(&self, s: f64) -> Vec<f64> {
        self.origin
            .iter()
            .zip(&self.axis)
            .map(|(o, a)| o + s * a)
            .collect()
    }

    /// Centre of mass at time `t`.
    #[must_use]
    pub fn centre_of_mass_at(&self, t: f64) -> Vec<f64> {
        self.point(self.reference.centre_of_mass_at(t))
    }

    /// Positions `(mother, bud)` at time `t`.
    #[must_use]
    pub fn positions_at(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        let (m, b) = self.reference.positions_at(t);
        (self.point(m), self.point(b))
    }
}

impl Scenario {
    /// The closed-form case of this scene, if it is one: two grains at rest and touching, one
    /// growing and one not, relaxation on, no contact force.
    #[must_use]
    pub fn two_grain_case(&self) -> Option<TwoGrainCase> {
        if self.grains.len() != 2 || self.relaxation.is_none() || self.contact_force.is_some() {
            return None;
        }
        let at_rest = |k: usize| {
            self.grains[k]
                .velocity
                .as_ref()
                .is_none_or(|v| v.iter().all(|&c| c == 0.0))
        };
        let (mother, bud) = match (&self.grains[0].growth, &self.grains[1].growth) {
            (None, Some(_)) => (0, 1),
            (Some(_), None) => (1, 0),
            _ => return None,
        };
        if !(at_rest(0) && at_rest(1)) {
            return None;
        }
        let (m, b) = (&self.grains[mother], &self.grains[bud]);
        let d: Vec<f64> = b
            .position
            .iter()
            .zip(&m.position)
            .map(|(x, y)| x - y)
            .collect();
        let dist = d.iter().map(|c| c * c).sum::<f64>().sqrt();
        let touching = (dist - (m.radius + b.radius)).abs() <= 1e-12 * dist.max(1.0);
        if dist <= 0.0 || !touching {
            return None;
        }
        let law = b.growth.as_ref()?.law(b.radius);
        Some(TwoGrainCase {
            reference: TwoGrainReference {
                dimension: self.dimension,
                mother_radius: m.radius,
                mother_start: 0.0,
                bud: law,
            },
            mother,
            bud,
            origin: m.position.clone(),
            axis: d.iter().map(|c| c / dist).collect(),
        })
    }
}
