//! Resources: scenario-driven `…Params`, per-step `…Stats`, and the shared tables of a step.

use bevy_ecs::prelude::*;
use colony_kernel::Vector;
use colony_kernel::forces::SpringDashpot;
use colony_kernel::geometry::ContactList;
use colony_kernel::relaxation::{RelaxParams, Relaxer};
use colony_scenario::MassWeighting;

/// Time stepping from the scenario.
#[derive(Resource, Clone, Copy, Debug)]
pub struct TimeParams {
    /// Nominal step.
    pub dt: f64,
    /// Start time.
    pub t_start: f64,
    /// End time; the last step is shortened to land on it.
    pub t_end: f64,
    /// Number of steps to `t_end`.
    pub steps: u64,
}

impl TimeParams {
    /// The time stepping of `scenario`.
    #[must_use]
    pub fn of(scenario: &colony_scenario::Scenario) -> Self {
        Self {
            dt: scenario.time.dt,
            t_start: scenario.time.t_start,
            t_end: scenario.time.t_end,
            steps: scenario.steps(),
        }
    }

    /// Time after `step` steps: `t_start + step·dt` (a product, so no drift from summing), never
    /// past `t_end`, and exactly `t_end` after the last step.
    #[must_use]
    pub fn time_at(&self, step: u64) -> f64 {
        if step >= self.steps {
            self.t_end
        } else {
            (self.t_start + step as f64 * self.dt).min(self.t_end)
        }
    }
}

/// The simulation clock. During a step, `time` is the step's end and `previous` its start.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct Clock {
    /// Steps completed (or, during a step, the step being taken, counted from 1).
    pub step: u64,
    /// Current time.
    pub time: f64,
    /// Time at the start of the current step.
    pub previous: f64,
}

impl Clock {
    /// Length of the current step.
    #[must_use]
    pub fn dt(&self) -> f64 {
        self.time - self.previous
    }
}

/// Material and mass bookkeeping from the scenario.
#[derive(Resource, Clone, Copy, Debug)]
pub struct MaterialParams {
    /// Mass density shared by all grains.
    pub density: f64,
    /// Which mass weights a grain's share of a separation.
    pub weighting: MassWeighting,
}

/// The implicit relaxation's settings.
#[derive(Resource, Clone, Copy, Debug)]
pub struct RelaxationParams(pub RelaxParams);

/// The explicit contact force's settings.
#[derive(Resource, Clone, Copy, Debug)]
pub struct ContactForceParams {
    /// The force law.
    pub law: SpringDashpot,
    /// Split a step beyond the stability limit into sub-steps (else the run stops).
    pub substep: bool,
}

/// What the explicit step did.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct IntegrationStats {
    /// Sub-steps of the last step.
    pub substeps: u64,
    /// Sub-steps over the run.
    pub total_substeps: u64,
    /// Beyond the stability limit: the critical step, the pair's ids, whether sub-steps were
    /// allowed (and too many).
    pub unstable: Option<(f64, [u64; 2], bool)>,
}

/// Budding settings from the scenario.
#[derive(Resource, Clone, Copy, Debug)]
pub struct BuddingParams {
    /// Time between a mother's buds.
    pub period: f64,
    /// Time from maturity to the first bud.
    pub delay: f64,
    /// Bud-site pattern.
    pub pattern: colony_kernel::budding::Pattern,
    /// Growth duration of a bud.
    pub daughter_mature_time: f64,
    /// Final radius of a bud.
    pub daughter_max_radius: f64,
    /// No budding once the colony has this many grains.
    pub max_grains: u64,
    /// Seed of the bud sites.
    pub seed: u64,
}

/// The id the next bud will get.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct NextGrainId(pub u64);

/// How contacts are found.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct ContactParams {
    /// Uniform grid with a skin (else all pairs).
    pub grid: bool,
    /// Skin as a fraction of the largest radius.
    pub skin_fraction: f64,
    /// Largest radius any grain will reach (for the skin).
    pub largest_radius: f64,
}

impl ContactParams {
    /// The absolute skin length.
    #[must_use]
    pub fn skin(&self) -> f64 {
        self.skin_fraction * self.largest_radius
    }
}

/// Positions and radii when the grid's candidate list was built, for the rebuild criterion.
#[derive(Resource, Clone, Debug, PartialEq)]
pub struct ContactBuild<V: Vector> {
    /// Positions at the build.
    pub positions: Vec<V>,
    /// Radii at the build.
    pub radii: Vec<f64>,
    /// Grid rebuilds so far.
    pub rebuilds: u64,
}

impl<V: Vector> Default for ContactBuild<V> {
    fn default() -> Self {
        Self {
            positions: Vec::new(),
            radii: Vec::new(),
            rebuilds: 0,
        }
    }
}

impl<V: Vector> ContactBuild<V> {
    /// Whether a candidate might be missing: some grain moved plus grew by more than half the
    /// skin since the build, or the grain count changed.
    #[must_use]
    pub fn stale(&self, positions: &[V], radii: &[f64], skin: f64) -> bool {
        if positions.len() != self.positions.len() {
            return true;
        }
        positions
            .iter()
            .zip(&self.positions)
            .zip(radii.iter().zip(&self.radii))
            .any(|((x, xb), (r, rb))| (*x - *xb).length() + (r - rb).max(0.0) > 0.5 * skin)
    }

    /// How far every grain may still move before [`stale`](Self::stale) could turn true: half
    /// the skin less the largest move plus growth since the build (0 if the list is stale or
    /// built for another grain count).
    #[must_use]
    pub fn allowance(&self, positions: &[V], radii: &[f64], skin: f64) -> f64 {
        if positions.len() != self.positions.len() {
            return 0.0;
        }
        let used = positions
            .iter()
            .zip(&self.positions)
            .zip(radii.iter().zip(&self.radii))
            .map(|((x, xb), (r, rb))| (*x - *xb).length() + (r - rb).max(0.0))
            .fold(0.0, f64::max);
        (0.5 * skin - used).max(0.0)
    }
}

/// A viscous medium.
#[derive(Resource, Clone, Copy, Debug)]
pub struct MediumParams {
    /// Linear drag coefficient.
    pub drag: f64,
}

/// Nutrient-limited growth.
#[derive(Resource, Clone, Copy, Debug)]
pub struct NutrientParams {
    /// Only grains this close to the colony's edge grow and bud.
    pub growth_layer: f64,
}

/// Logging cadence.
#[derive(Resource, Clone, Copy, Debug)]
pub struct LogParams {
    /// Record a row every this many steps (and after the last step).
    pub every: u64,
    /// Record per-grain columns for the first this many grains (small scenes only).
    pub tracked_grains: usize,
}

/// Every grain entity in canonical order (ascending [`GrainId`](crate::GrainId)); index `k`
/// here is index `k` in every kernel slice of the step.
#[derive(Resource, Clone, Debug, Default)]
pub struct GrainTable {
    /// The grains, in id order.
    pub entities: Vec<Entity>,
}

/// The order in which the kernels see the grains: kernel index `k` is table index `self.0[k]`
/// ([`GrainTable::entities`]); empty means table order. [`Contacts`], [`KernelBuffers`], the
/// grid's [`ContactBuild`] and the relaxer's warm start are all in kernel order. With the grid,
/// [`crate::systems::detect_contacts`] sorts it along a Z-order curve at every rebuild it makes,
/// so grains near in space are near in memory (at 10⁶ grains that halves a sweep, see
/// `docs/performance.md`).
#[derive(Resource, Clone, Debug, Default, PartialEq, Eq)]
pub struct KernelOrder(pub Vec<u32>);

impl KernelOrder {
    /// The entity at kernel index `k`.
    ///
    /// # Panics
    /// Panics if `k` is out of range.
    #[must_use]
    pub fn entity(&self, table: &GrainTable, k: usize) -> Entity {
        if self.0.is_empty() {
            table.entities[k]
        } else {
            table.entities[self.0[k] as usize]
        }
    }

    /// The entities in kernel order.
    pub fn entities<'a>(&'a self, table: &'a GrainTable) -> impl Iterator<Item = Entity> + 'a {
        let n = if self.0.is_empty() {
            table.entities.len()
        } else {
            self.0.len()
        };
        (0..n).map(move |k| self.entity(table, k))
    }
}

/// The contact candidates of this step (indices into [`GrainTable::entities`]).
#[derive(Resource, Clone, Debug, Default)]
pub struct Contacts(pub ContactList);

/// Reusable kernel buffers, so a step allocates nothing once warm.
#[derive(Resource, Debug)]
pub struct KernelBuffers<V: Vector> {
    /// Positions gathered for a kernel.
    pub positions: Vec<V>,
    /// Each grain's total relaxation move this step.
    pub displacements: Vec<V>,
    /// Velocities gathered for a kernel.
    pub velocities: Vec<V>,
    /// Forces computed by a kernel.
    pub forces: Vec<V>,
    /// Per-pair forces.
    pub pair_forces: Vec<V>,
    /// Radii gathered for a kernel.
    pub radii: Vec<f64>,
    /// Masses gathered for a kernel.
    pub masses: Vec<f64>,
    /// The relaxation's own buffers.
    pub relaxer: Relaxer<V>,
}

impl<V: Vector> Default for KernelBuffers<V> {
    fn default() -> Self {
        Self {
            positions: Vec::new(),
            displacements: Vec::new(),
            velocities: Vec::new(),
            forces: Vec::new(),
            pair_forces: Vec::new(),
            radii: Vec::new(),
            masses: Vec::new(),
            relaxer: Relaxer::new(),
        }
    }
}

/// Optional audit of the relaxation (studies insert it): every step, the start state is also
/// relaxed by `Mprgp` from scratch to `tolerance`, and the largest mass-weighted RMS distance
/// `√(Σ m |x − x*|² / Σ m)` of the step's answer from that least-displacement answer is kept.
#[derive(Resource, Clone, Copy, Debug)]
pub struct RelaxationAudit {
    /// Tolerance of the reference relaxation (a length).
    pub tolerance: f64,
    /// Sweep budget of the reference relaxation, a step; [`RelaxationAudit::new`] sets
    /// [`RelaxationAudit::REFERENCE_BUDGET`].
    pub max_iterations: u32,
    /// Largest mass-weighted RMS distance from the reference answer, over the steps so far.
    pub max_distance: f64,
    /// Steps audited.
    pub steps: u64,
    /// Steps whose reference did not converge (their distance is still counted).
    pub unconverged: u64,
    /// Wall time spent on the audit, to leave out of a run's timing.
    pub seconds: f64,
}

impl RelaxationAudit {
    /// The reference's default sweep budget: enough for `Mprgp` to reach any tolerance the
    /// scenes ask for, so that a reference that stops short marks a problem, not a budget.
    pub const REFERENCE_BUDGET: u32 = 10_000_000;

    /// An audit with a reference tolerance, the default budget, and nothing counted yet.
    #[must_use]
    pub const fn new(tolerance: f64) -> Self {
        Self {
            tolerance,
            max_iterations: Self::REFERENCE_BUDGET,
            max_distance: 0.0,
            steps: 0,
            unconverged: 0,
            seconds: 0.0,
        }
    }
}

/// What this step's relaxation did.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct RelaxationStats {
    /// Sweeps this step.
    pub iterations: u32,
    /// Sweeps over the whole run.
    pub total_iterations: u64,
    /// Largest overlap left after the relaxation.
    pub max_overlap: f64,
    /// Ids of the pair with that overlap.
    pub worst_pair: Option<[u64; 2]>,
    /// Whether the tolerance was reached; when false the step is not completed.
    pub converged: bool,
    /// Whether the relaxation stopped because its cancellation token was raised (then it has
    /// not converged, and the step is abandoned rather than failed).
    pub cancelled: bool,
}

/// The state's invariants after the last completed step.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct StepStats<V: Vector> {
    /// Grains present.
    pub grains: usize,
    /// Total mass.
    pub mass: f64,
    /// Centre of mass (the origin for grains without mass).
    pub centre_of_mass: V,
    /// Total momentum: induced (`Σ RelaxationMass × InducedVelocity`) plus integrated
    /// (`Σ Mass × Velocity`).
    pub momentum: V,
    /// Largest overlap over the contact candidates.
    pub max_overlap: f64,
}

impl<V: Vector> Default for StepStats<V> {
    fn default() -> Self {
        Self {
            grains: 0,
            mass: 0.0,
            centre_of_mass: V::ZERO,
            momentum: V::ZERO,
            max_overlap: 0.0,
        }
    }
}

/// One grain's columns in a series row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackedGrain<V: Vector> {
    /// Radius.
    pub radius: f64,
    /// Position.
    pub position: V,
    /// Induced (relaxation) velocity.
    pub induced_velocity: V,
    /// Integrated velocity.
    pub velocity: V,
}

/// One logged step.
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesRow<V: Vector> {
    /// Step number.
    pub step: u64,
    /// Time.
    pub time: f64,
    /// Invariants.
    pub stats: StepStats<V>,
    /// Relaxation sweeps this step.
    pub iterations: u32,
    /// The tracked grains, in id order.
    pub tracked: Vec<TrackedGrain<V>>,
}

/// Rows logged since the caller last drained them.
#[derive(Resource, Debug)]
pub struct SeriesBuffer<V: Vector> {
    /// Pending rows, oldest first.
    pub rows: Vec<SeriesRow<V>>,
}

impl<V: Vector> Default for SeriesBuffer<V> {
    fn default() -> Self {
        Self { rows: Vec::new() }
    }
}

#[cfg(test)]
mod tests {
    use super::{Clock, ContactBuild, ContactParams, TimeParams};
    use colony_kernel::DVec2;

    #[test]
    fn steps_land_on_their_products_and_the_last_on_the_end() {
        // 0.25 to 1.0 in steps of 0.3: 0.55, 0.85, then a short last step to 1.0.
        let t = TimeParams {
            dt: 0.3,
            t_start: 0.25,
            t_end: 1.0,
            steps: 3,
        };
        assert_eq!(t.time_at(0), 0.25);
        assert_eq!(t.time_at(1), 0.25 + 0.3);
        assert_eq!(t.time_at(2), 0.25 + 2.0 * 0.3);
        assert_eq!(t.time_at(3), 1.0);
        assert_eq!(t.time_at(4), 1.0);
        let clock = Clock {
            step: 3,
            time: t.time_at(3),
            previous: t.time_at(2),
        };
        assert_eq!(clock.dt(), 1.0 - (0.25 + 2.0 * 0.3));
    }

    #[test]
    fn the_list_is_stale_once_a_grain_moves_and_grows_past_half_the_skin() {
        // A skin of a quarter of the largest radius, 2: 0.5, so each grain may use 0.25.
        let skin = ContactParams {
            grid: true,
            skin_fraction: 0.25,
            largest_radius: 2.0,
        }
        .skin();
        assert_eq!(skin, 0.5);
        let build = ContactBuild {
            positions: vec![DVec2::ZERO, DVec2::new(5.0, 0.0)],
            radii: vec![1.0, 1.5],
            rebuilds: 1,
        };
        let check = |x1: DVec2, r1: f64| {
            let (x, r) = ([DVec2::ZERO, x1], [1.0, r1]);
            (build.stale(&x, &r, skin), build.allowance(&x, &r, skin))
        };
        // Unmoved: a quarter left. Moved 0.1 and grown 0.1: 0.05 left.
        assert_eq!(check(DVec2::new(5.0, 0.0), 1.5), (false, 0.25));
        let (stale, left) = check(DVec2::new(5.0, 0.1), 1.6);
        assert!(!stale && (left - 0.05).abs() < 1e-12, "{left}");
        // Exactly half the skin is not more than it: not stale, nothing left.
        assert_eq!(check(DVec2::new(4.75, 0.0), 1.5), (false, 0.0));
        // A shrinking grain uses nothing; moving 0.3 (more than 0.25) makes the list stale.
        assert_eq!(check(DVec2::new(5.0, 0.0), 1.0), (false, 0.25));
        assert_eq!(check(DVec2::new(4.7, 0.0), 1.5), (true, 0.0));
        // Grown by 0.3 in place: stale too.
        assert_eq!(check(DVec2::new(5.0, 0.0), 1.8), (true, 0.0));
        // Another grain count: stale, with nothing left.
        let three = [DVec2::ZERO; 3];
        assert!(build.stale(&three, &[1.0; 3], skin));
        assert_eq!(build.allowance(&three, &[1.0; 3], skin), 0.0);
    }
}
