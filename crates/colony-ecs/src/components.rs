//! Components of a grain entity. Every grain carries all of these but [`Growth`] (only grains
//! that grow) and [`Force`] (only in scenes with a contact force).

use bevy_ecs::prelude::*;
use colony_kernel::Vector;
use colony_kernel::budding::BudState;
use colony_kernel::growth::GrowthLaw;

/// Marks an entity as a grain (resources are entities too: broad queries filter on this).
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct Grain;

/// The grain's stable identifier: unique, assigned in spawn order, written to every output.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct GrainId(pub u64);

/// Where the grain came from.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Lineage {
    /// The mother's id; `None` for a founder.
    pub parent: Option<u64>,
    /// Generations since the founders.
    pub generation: u32,
    /// When the grain was born as a bud; `None` for a founder.
    pub birth_time: Option<f64>,
}

/// Centre of the grain.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Position<V: Vector>(pub V);

/// Integrated (physical) velocity; changed only by the integration stage.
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
