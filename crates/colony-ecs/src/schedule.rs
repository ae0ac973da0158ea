//! The ordered stages of a step, and the plan that decides which systems a scene gets.

use std::any::TypeId;

use bevy_ecs::prelude::*;
use colony_kernel::Vector;
use colony_scenario::{ALL_PAIRS_MAX, Detection, Scenario};

use crate::systems::*;

/// The stages of one time step, chained in this order. Each owns one part of the state.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum StepSystems {
    /// Advances the clock and snapshots the state the step starts from.
    Clock,
    /// The nutrient layer: pauses the growth law and the bud schedule of every grain deeper than
    /// the growth layer, judged from the state the step starts from and before any bud is due.
    Limit,
    /// Spawns buds on mature grains (through `Commands`, applied before growth).
    Bud,
    /// Sets radii and masses from the growth law at the step's end.
    Grow,
    /// Finds the contact candidates for the relaxation, the forces and the overlap statistics.
    DetectContacts,
    /// The implicit step: moves grains apart until every overlap is under tolerance.
    Relax,
    /// The explicit step (forces, then integration); runs only if the relaxation converged.
    Integrate,
    /// Measures the invariants and records a series row; runs only if the relaxation converged.
    Log,
}

impl StepSystems {
    /// Every stage, in execution order.
    pub const ALL: [Self; 8] = [
        Self::Clock,
        Self::Limit,
        Self::Bud,
        Self::Grow,
        Self::DetectContacts,
        Self::Relax,
        Self::Integrate,
        Self::Log,
    ];
}

/// Which systems a scene needs: read off the scenario, and the single source of truth for both
/// the schedule that runs and the plan that `colony plan` prints.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    /// Some grain has a growth law.
    pub growth: bool,
    /// The scenario has a `relaxation` block.
    pub relaxation: bool,
    /// The scenario has a `contact_force` block.
    pub contact_force: bool,
    /// Some grain starts with a non-zero velocity (and there is no force to integrate).
    pub drift: bool,
    /// The scenario has a `budding` block.
    pub budding: bool,
    /// Contacts come from the cell grid (else all pairs).
    pub grid: bool,
    /// The scenario has a `nutrients` block.
    pub nutrients: bool,
    /// The scenario has a `medium` block (drag in the integration).
    pub drag: bool,
}

/// The parts of the [`Plan`] that systems consult.
#[derive(Resource, Clone, Copy, Debug)]
pub struct PlanParams {
    /// Grains carry a [`Force`](crate::Force) (new buds get one too).
    pub forces: bool,
    /// Grains carry a [`Velocity`](crate::Velocity) (new buds get one too): the scene integrates
    /// (a contact force, or drift).
    pub velocities: bool,
}

impl Plan {
    /// The plan for `scenario`.
    #[must_use]
    pub fn for_scenario(scenario: &Scenario) -> Self {
        let moving = scenario.grains.iter().any(|g| {
            g.velocity
                .as_ref()
                .is_some_and(|v| v.iter().any(|&c| c != 0.0))
        });
        let budding = scenario.budding.is_some();
        let grid = match scenario.contacts.detection {
            Detection::AllPairs => false,
            Detection::Grid => true,
            Detection::Auto => budding || scenario.grains.len() > ALL_PAIRS_MAX,
        };
        Self {
            growth: budding || scenario.grains.iter().any(|g| g.growth.is_some()),
            relaxation: scenario.relaxation.is_some(),
            contact_force: scenario.contact_force.is_some(),
            drift: moving && scenario.contact_force.is_none(),
            budding,
            grid,
            nutrients: scenario.nutrients.is_some()
                && (budding || scenario.grains.iter().any(|g| g.growth.is_some())),
            drag: scenario.medium.is_some() && scenario.contact_force.is_some(),
        }
    }

    /// Grains carry a velocity: only a scene that integrates (a contact force, or drift) has one
    /// to carry. Elsewhere every velocity is zero, and it is written as zero.
    #[must_use]
    pub fn velocities(&self) -> bool {
        self.contact_force || self.drift
    }

    /// The systems of each stage, by name, in order; stages without systems are empty.
    #[must_use]
    pub fn stages(&self) -> Vec<(StepSystems, Vec<&'static str>)> {
        StepSystems::ALL
            .iter()
            .map(|&stage| {
                let systems: Vec<&'static str> = match stage {
                    StepSystems::Clock => vec!["advance_clock"],
                    StepSystems::Limit => self
                        .nutrients
                        .then_some("limit_growth")
                        .into_iter()
                        .collect(),
                    StepSystems::Bud => self.budding.then_some("bud_grains").into_iter().collect(),
                    StepSystems::Grow => self.growth.then_some("grow_grains").into_iter().collect(),
                    StepSystems::DetectContacts => vec![if self.grid {
                        "detect_contacts (cell grid with skin)"
                    } else {
                        "detect_contacts (all pairs)"
                    }],
                    StepSystems::Relax => self
                        .relaxation
                        .then_some("relax_overlaps")
                        .into_iter()
                        .collect(),
                    StepSystems::Integrate => {
                        if self.contact_force && self.drag {
                            vec!["integrate_contacts (spring-dashpot, drag, stability check)"]
                        } else if self.contact_force {
                            vec!["integrate_contacts (spring-dashpot, stability check)"]
                        } else if self.drift {
                            vec!["drift_grains"]
                        } else {
                            vec![]
                        }
                    }
                    StepSystems::Log => vec!["record_stats"],
                };
                (stage, systems)
            })
            .collect()
    }

    /// How contact candidates are found.
    #[must_use]
    pub fn detection(&self) -> &'static str {
        if self.grid {
            "uniform cell grid with a Verlet skin, rebuilt on a displacement criterion"
        } else {
            "all pairs (no grid is built)"
        }
    }

    /// The run condition of each stage, if any.
    #[must_use]
    pub fn run_condition(stage: StepSystems) -> Option<&'static str> {
        match stage {
            StepSystems::Integrate => Some("relaxation_converged (every overlap under tolerance)"),
            StepSystems::Log => Some(
                "relaxation_converged and integration_stable (the explicit step within its limit)",
            ),
            _ => None,
        }
    }

    /// The components grain entities of this scene carry.
    #[must_use]
    pub fn components(&self) -> Vec<&'static str> {
        let mut v = vec!["GrainId", "Lineage", "Position"];
        if self.velocities() {
            v.push("Velocity");
        }
        v.extend(["InducedVelocity", "Radius", "Mass", "RelaxationMass"]);
        if self.growth {
            v.push("Growth");
        }
        if self.budding {
            v.push("Budding");
        }
        if self.contact_force {
            v.push("Force");
        }
        v
    }

    /// The resources this scene's world holds.
    #[must_use]
    pub fn resources(&self) -> Vec<&'static str> {
        self.resource_types::<colony_kernel::DVec2>()
            .into_iter()
            .map(|(name, _)| name)
            .collect()
    }

    /// The resources this scene's world holds, with their types for dimension `V`.
    #[must_use]
    pub fn resource_types<V: Vector>(&self) -> Vec<(&'static str, TypeId)> {
        Self::all_resource_types::<V>()
            .into_iter()
            .filter(|(name, _)| match *name {
                "RelaxationParams" => self.relaxation,
                "ContactForceParams" | "IntegrationStats" => self.contact_force,
                "BuddingParams" => self.budding,
                "MediumParams" => self.drag,
                "NutrientParams" => self.nutrients,
                _ => true,
            })
            .collect()
    }

    /// Every resource any scene may hold, for dimension `V`.
    #[must_use]
    pub fn all_resource_types<V: Vector>() -> Vec<(&'static str, TypeId)> {
        use crate::resources::*;
        use crate::systems::StepSnapshot;
        vec![
            ("TimeParams", TypeId::of::<TimeParams>()),
            ("Clock", TypeId::of::<Clock>()),
            ("MaterialParams", TypeId::of::<MaterialParams>()),
            ("PlanParams", TypeId::of::<PlanParams>()),
            ("ContactParams", TypeId::of::<ContactParams>()),
            ("ContactBuild", TypeId::of::<ContactBuild<V>>()),
            ("LogParams", TypeId::of::<LogParams>()),
            ("GrainTable", TypeId::of::<GrainTable>()),
            ("NextGrainId", TypeId::of::<NextGrainId>()),
            ("Contacts", TypeId::of::<Contacts>()),
            ("KernelBuffers", TypeId::of::<KernelBuffers<V>>()),
            ("RelaxationStats", TypeId::of::<RelaxationStats>()),
            ("StepStats", TypeId::of::<StepStats<V>>()),
            ("SeriesBuffer", TypeId::of::<SeriesBuffer<V>>()),
            ("StepSnapshot", TypeId::of::<StepSnapshot<V>>()),
            ("RelaxationParams", TypeId::of::<RelaxationParams>()),
            ("ContactForceParams", TypeId::of::<ContactForceParams>()),
            ("IntegrationStats", TypeId::of::<IntegrationStats>()),
            ("BuddingParams", TypeId::of::<BuddingParams>()),
            ("MediumParams", TypeId::of::<MediumParams>()),
            ("NutrientParams", TypeId::of::<NutrientParams>()),
        ]
    }

    /// Builds the step schedule for dimension `V`.
    #[must_use]
    pub fn schedule<V: Vector>(&self) -> Schedule {
        let mut schedule = Schedule::default();
        schedule.configure_sets(
            (
                StepSystems::Clock,
                StepSystems::Limit,
                StepSystems::Bud,
                StepSystems::Grow,
                StepSystems::DetectContacts,
                StepSystems::Relax,
                StepSystems::Integrate,
                StepSystems::Log,
            )
                .chain(),
        );
        schedule.configure_sets(
            (StepSystems::Integrate, StepSystems::Log).run_if(relaxation_converged),
        );
        schedule.configure_sets(StepSystems::Log.run_if(integration_stable));
        schedule.add_systems(advance_clock::<V>.in_set(StepSystems::Clock));
        if self.budding {
            schedule.add_systems(bud_grains::<V>.in_set(StepSystems::Bud));
        }
        if self.nutrients {
            schedule.add_systems(limit_growth::<V>.in_set(StepSystems::Limit));
        }
        if self.growth {
            schedule.add_systems(grow_grains::<V>.in_set(StepSystems::Grow));
        }
        schedule.add_systems(detect_contacts::<V>.in_set(StepSystems::DetectContacts));
        if self.relaxation {
            schedule.add_systems(relax_overlaps::<V>.in_set(StepSystems::Relax));
        }
        if self.contact_force {
            schedule.add_systems(integrate_contacts::<V>.in_set(StepSystems::Integrate));
        } else if self.drift {
            schedule.add_systems(drift_grains::<V>.in_set(StepSystems::Integrate));
        }
        schedule.add_systems(record_stats::<V>.in_set(StepSystems::Log));
        schedule
    }
}
