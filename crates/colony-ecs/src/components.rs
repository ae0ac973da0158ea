//! Components of a grain entity. Every grain carries all of these but [`Growth`] (only grains
//! that grow), [`Budding`] (only in scenes with budding), [`Force`] (only in scenes with a
//! contact force) and [`Velocity`] (only in scenes that integrate: a contact force, or drift).

use bevy_ecs::prelude::*;
use colony_kernel::Vector;
use colony_kernel::budding::BudState;
use colony_kernel::growth::GrowthLaw;

/// The grain's stable identifier: unique, assigned in spawn order, written to every output.
/// Resources are entities too, so a query that names no other grain component filters on
/// `With<GrainId>`. There is no marker component besides: a zero-sized column still costs
/// `bevy_ecs`'s two change ticks, 8 bytes a grain.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct GrainId(pub u64);

/// Where the grain came from: the mother's id and the birth time as a bud (both absent for a
/// founder), and the generations since the founders.
///
/// Stored without `Option`s, as 24 bytes rather than 40 (16 MB at 10⁶ grains): a founder's
/// mother is `u64::MAX` (ids are at most [`colony_scenario::MAX_GRAIN_ID`] plus the buds) and
/// its birth time NaN (birth times are finite).
#[derive(Component, Clone, Copy, Debug)]
pub struct Lineage {
    parent: u64,
    birth_time: f64,
    generation: u32,
}

impl Lineage {
    /// A grain's lineage.
    ///
    /// # Panics
    /// Panics if `parent` is `u64::MAX` or `birth_time` is NaN, which no validated scenario or
    /// checkpoint holds.
    #[must_use]
    pub fn new(parent: Option<u64>, generation: u32, birth_time: Option<f64>) -> Self {
        assert!(
            parent != Some(u64::MAX),
            "a mother's id of u64::MAX is reserved"
        );
        assert!(
            !birth_time.is_some_and(f64::is_nan),
            "a birth time cannot be NaN"
        );
        Self {
            parent: parent.unwrap_or(u64::MAX),
            birth_time: birth_time.unwrap_or(f64::NAN),
            generation,
        }
    }

    /// The mother's id; `None` for a founder.
    #[must_use]
    pub fn parent(&self) -> Option<u64> {
        (self.parent != u64::MAX).then_some(self.parent)
    }

    /// Generations since the founders.
    #[must_use]
    pub fn generation(&self) -> u32 {
        self.generation
    }

    /// When the grain was born as a bud; `None` for a founder.
    #[must_use]
    pub fn birth_time(&self) -> Option<f64> {
        (!self.birth_time.is_nan()).then_some(self.birth_time)
    }
}

impl PartialEq for Lineage {
    fn eq(&self, other: &Self) -> bool {
        (self.parent(), self.generation, self.birth_time())
            == (other.parent(), other.generation, other.birth_time())
    }
}

/// Centre of the grain.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Position<V: Vector>(pub V);

/// Integrated (physical) velocity; changed only by the integration stage, and carried only in
/// scenes that have one (elsewhere it is zero, and outputs write zero).
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Velocity<V: Vector>(pub V);

/// The pseudo-velocity of the implicit step, `Δx_relax / dt` (seed Eqs. 9–10): logged, never
/// integrated.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct InducedVelocity<V: Vector>(pub V);

/// Radius of the disc or sphere.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Radius(pub f64);

/// Mass at the current radius (seed Eq. 7).
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Mass(pub f64);

/// The mass this step's relaxation weights the grain's share by (end-of-step or midpoint mass).
/// The induced momentum `Σ RelaxationMass × InducedVelocity` is conserved to round-off.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct RelaxationMass(pub f64);

/// The grain's growth law.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Growth(pub GrowthLaw);

/// Total contact force on the grain this step.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Force<V: Vector>(pub V);

/// A grain's budding record and the time of its next bud (only in scenes with budding).
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Budding<V: Vector> {
    /// Buds made, last site, own axis.
    pub state: BudState<V>,
    /// When the next bud is due.
    pub next_time: f64,
}

// The point of `Lineage`'s sentinels.
const _: () = assert!(std::mem::size_of::<Lineage>() == 24);

#[cfg(test)]
mod tests {
    use super::Lineage;

    #[test]
    fn lineages_compare_by_what_they_say_not_by_their_sentinels() {
        // A founder's birth time is stored as NaN, which a derived `==` would call unequal to
        // itself.
        let founder = Lineage::new(None, 0, None);
        assert_eq!(founder, founder);
        assert_eq!(founder, Lineage::new(None, 0, None));
        let bud = Lineage::new(Some(3), 1, Some(2.5));
        assert_eq!(
            (bud.parent(), bud.generation(), bud.birth_time()),
            (Some(3), 1, Some(2.5))
        );
        assert_eq!(bud, Lineage::new(Some(3), 1, Some(2.5)));
        for other in [
            Lineage::new(Some(4), 1, Some(2.5)),
            Lineage::new(Some(3), 2, Some(2.5)),
            Lineage::new(Some(3), 1, Some(2.75)),
            Lineage::new(None, 1, Some(2.5)),
            Lineage::new(Some(3), 1, None),
        ] {
            assert_ne!(bud, other);
        }
        assert_eq!((founder.parent(), founder.birth_time()), (None, None));
    }
}
