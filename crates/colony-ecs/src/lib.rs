//! The ECS layer of colony: grains are `bevy_ecs` entities, each stage of a step is a system set.
//!
//! Systems gather their inputs into plain slices in [`GrainTable`] order, call one kernel of
//! `colony-kernel`, and scatter the result back: all numerics live in the kernel crate.
//! [`Plan`] reads a scenario and decides which systems the scene gets; [`Simulation`] owns the
//! world and the step schedule.
//!
//! ```
//! use colony_ecs::Simulation;
//! use colony_kernel::DVec2;
//! use colony_scenario::Scenario;
//!
//! let scenario = Scenario::from_json(
//!     r#"{ "dimension": 2, "time": { "dt": 0.01, "t_end": 0.1 },
//!          "grains": [ { "position": [0, 0], "radius": 1 },
//!                      { "position": [1.5, 0], "radius": 1 } ],
//!          "relaxation": {} }"#,
//!     "inline.json",
//! ).unwrap();
//! let mut sim = Simulation::<DVec2>::new(&scenario).unwrap();
//! while !sim.is_finished() {
//!     sim.step().unwrap();
//! }
//! assert!(sim.stats().max_overlap <= 1e-10);
//! ```

pub mod checkpoint;
mod components;
mod resources;
mod schedule;
mod simulation;
mod systems;

pub use components::*;
pub use resources::*;
pub use schedule::{Plan, PlanParams, StepSystems};
pub use simulation::{GrainState, SetupError, Simulation, StepFailure, TRACKED_GRAINS_MAX};
pub use systems::{
    SUBSTEP_FRACTION, StatsQuery, StepSnapshot, advance_clock, bud_grains, detect_contacts,
    drift_grains, grow_grains, grown_sizes, integrate_contacts, integration_stable, limit_growth,
    measure_stats, rebuild_if_stale, record_stats, relax_overlaps, relaxation_converged,
};
