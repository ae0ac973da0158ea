//! A scenario turned into a world and a schedule, stepped to its end.

use std::fmt;
use std::marker::PhantomData;

use bevy_ecs::prelude::*;
use colony_kernel::budding::{BudState, Pattern, bud_time};
use colony_kernel::cancel::Cancel;
use colony_kernel::forces::SpringDashpot;
use colony_kernel::geometry::{ContactList, grid_pairs};
use colony_kernel::growth::GrowthLaw;
use colony_kernel::relaxation::{Method, RelaxParams, WarmStart};
use colony_kernel::{Vector, ball_mass};
use colony_scenario::{BudPattern, MassWeighting, Num, Scenario, Solver};

use crate::components::*;
use crate::resources::*;
use crate::schedule::{Plan, PlanParams};
use crate::systems::{StepSnapshot, detect_contacts, grown_sizes, record_stats};

fn vector<V: Vector>(v: &Option<Vec<f64>>) -> Option<V> {
    v.as_ref().and_then(|c| V::try_from_slice(c))
}

/// Scenes with at most this many grains, and no budding, log per-grain columns.
pub const TRACKED_GRAINS_MAX: usize = 4;

/// One grain's complete state, as written to `final.json`.
#[derive(Clone, Debug, PartialEq)]
pub struct GrainState<V: Vector> {
    /// Stable id.
    pub id: u64,
    /// Mother's id.
    pub parent: Option<u64>,
    /// Generation.
    pub generation: u32,
    /// When it was born as a bud.
    pub birth_time: Option<f64>,
    /// Budding record, in scenes with budding.
    pub bud_state: Option<BudState<V>>,
    /// When the next bud is due (the growth layer's pauses included), in scenes with budding.
    pub next_bud_time: Option<f64>,
    /// Centre.
    pub position: V,
    /// Integrated velocity.
    pub velocity: V,
    /// Last step's induced (relaxation) velocity.
    pub induced_velocity: V,
    /// Radius.
    pub radius: f64,
    /// Mass.
    pub mass: f64,
    /// Growth law, if the grain grows.
    pub growth: Option<GrowthLaw>,
}

/// Why a step could not be completed. The state before the step is kept
/// ([`Simulation::last_good_grains`]).
#[derive(Clone, Debug, PartialEq)]
pub enum StepFailure {
    /// The relaxation did not reach its tolerance within its sweep cap.
    NotConverged {
        /// The step that failed (1-based).
        step: u64,
        /// Time at the end of that step.
        time: f64,
        /// Sweeps done.
        iterations: u32,
        /// Largest overlap left.
        max_overlap: f64,
        /// Ids of the pair with that overlap.
        worst_pair: Option<[u64; 2]>,
        /// The tolerance asked for.
        tolerance: f64,
    },
    /// The explicit step exceeded the stability limit of a contact.
    Unstable {
        /// The step that failed (1-based).
        step: u64,
        /// Time at the end of that step.
        time: f64,
        /// The step's length.
        dt: f64,
        /// The explicit stability limit of the worst contact.
        critical: f64,
        /// Ids of that pair.
        pair: [u64; 2],
        /// Whether sub-steps were allowed (then more than the cap would have been needed).
        substep: bool,
    },
    /// The step was abandoned: its contact detection or relaxation saw the cancellation token
    /// raised ([`Simulation::set_cancel`]). The simulation was rewound to the state the step
    /// started from, so a checkpoint written now continues as if the step had never begun.
    Interrupted {
        /// The step that was abandoned (1-based); the simulation has completed the one before.
        step: u64,
        /// Time at the start of that step (the time the simulation is back at).
        time: f64,
    },
    /// A position or velocity stopped being finite, or the colony's centre of mass or momentum
    /// overflowed while every grain's own state stayed finite.
    NonFinite {
        /// The step that failed (1-based).
        step: u64,
        /// Time at the end of that step.
        time: f64,
        /// The first grain (in id order) with a non-finite value; `None` when no grain has one
        /// and the sum over the grains overflowed.
        grain: Option<u64>,
        /// Which quantity: `position` or `velocity` of that grain, else `centre of mass` or
        /// `momentum` of the colony.
        quantity: &'static str,
    },
}

impl fmt::Display for StepFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotConverged {
                step,
                time,
                iterations,
                max_overlap,
                worst_pair,
                tolerance,
            } => {
                write!(
                    f,
                    "relaxation did not converge at step {step} (t = {time}): after {iterations} \
                     sweeps the largest overlap is {max_overlap:e} > tolerance {tolerance:e}",
                    time = Num(*time)
                )?;
                if let Some([i, j]) = worst_pair {
                    write!(f, ", between grains {i} and {j}")?;
                }
                write!(
                    f,
                    "; raise relaxation.max_iterations or the tolerance, or lower time.dt"
                )
            }
            Self::Unstable {
                step,
                time,
                dt,
                critical,
                pair,
                substep,
            } => {
                write!(
                    f,
                    "unstable explicit step at step {step} (t = {time}): dt = {dt:e} exceeds the \
                     critical time step {critical:e} of the contact between grains {} and {}",
                    pair[0],
                    pair[1],
                    time = Num(*time)
                )?;
                if *substep {
                    write!(
                        f,
                        " by more than {} sub-steps allow",
                        colony_kernel::forces::MAX_SUBSTEPS
                    )
                } else {
                    write!(f, "; lower time.dt below it, or set contact_force.substep")
                }
            }
            Self::Interrupted { step, time } => write!(
                f,
                "interrupted during step {step}; the state is that of t = {time}, before it",
                time = Num(*time)
            ),
            Self::NonFinite {
                step,
                time,
                grain: Some(grain),
                quantity,
            } => write!(
                f,
                "non-finite {quantity} of grain {grain} at step {step} (t = {time}): the explicit \
                 step is unstable; lower time.dt",
                time = Num(*time)
            ),
            Self::NonFinite {
                step,
                time,
                grain: None,
                quantity,
            } => write!(
                f,
                "the colony's {quantity} overflows the range of f64 at step {step} (t = {time}), \
                 though every grain's position and velocity is finite: masses times positions or \
                 velocities sum past it; bring the grains nearer the origin or slow them",
                time = Num(*time)
            ),
        }
    }
}

impl std::error::Error for StepFailure {}

impl StepFailure {
    /// Whether the step was abandoned at a cancellation request rather than failed: the
    /// simulation is then back at the state the step started from, and may be stepped again.
    #[must_use]
    pub fn is_interrupted(&self) -> bool {
        matches!(self, Self::Interrupted { .. })
    }
}

/// A scenario that does not fit this simulation.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SetupError(pub String);

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SetupError {}

/// A running scenario: a world of grain entities and the schedule of one step.
pub struct Simulation<V: Vector> {
    world: World,
    schedule: Schedule,
    plan: Plan,
    /// Polled by the relaxation ([`Simulation::set_cancel`]).
    cancel: Cancel,
    /// What a cancelled step restores besides [`StepSnapshot`]: kept only with a token set.
    start: Option<StepStart>,
    /// No step has completed yet: the grains' sizes are the scenario's or the checkpoint's.
    first_step: bool,
    _dimension: PhantomData<V>,
}

/// The state outside the grain columns that a step changes before its relaxation ends.
struct StepStart {
    clock: Clock,
    next_id: u64,
    grains: usize,
    relaxation: RelaxationStats,
    warm_start: WarmStart,
}

impl<V: Vector> Simulation<V> {
    /// Builds the world and schedule of a validated scenario.
    ///
    /// # Errors
    /// A [`SetupError`] if the scenario's dimension is not `V`'s.
    pub fn new(scenario: &Scenario) -> Result<Self, SetupError> {
        if scenario.dimension as usize != V::DIM {
            return Err(SetupError(format!(
                "a {}-D scenario cannot run in a {}-D simulation",
                scenario.dimension,
                V::DIM
            )));
        }
        let plan = Plan::for_scenario(scenario);
        let mut world = World::new();
        let t0 = scenario.time.t_start;
        let weighting = scenario
            .relaxation
            .as_ref()
            .map_or(MassWeighting::EndOfStep, |r| r.mass_weighting);
        world.insert_resource(TimeParams::of(scenario));
        world.insert_resource(Clock {
            step: 0,
            time: t0,
            previous: t0,
        });
        world.insert_resource(MaterialParams {
            density: scenario.density,
            weighting,
        });
        if let Some(r) = &scenario.relaxation {
            world.insert_resource(RelaxationParams(RelaxParams {
                tolerance: r.tolerance,
                max_iterations: r.max_iterations,
                factor: r.factor,
                method: match r.solver {
                    Solver::Jacobi => Method::Jacobi,
                    Solver::JacobiAveraged => Method::JacobiAveraged,
                    Solver::GaussSeidel => Method::GaussSeidel,
                    Solver::Pgs => Method::Pgs,
                    Solver::Multilevel => Method::Multilevel,
                    Solver::Apgd => Method::Apgd,
                    Solver::Mprgp => Method::Mprgp,
                    Solver::InteriorPoint => Method::InteriorPoint,
                    Solver::Fire => Method::Fire,
                },
                warm_start: 1.0,
                // Set per call from the candidate list's skin (`relax_overlaps`).
                travel: f64::INFINITY,
                // A caller that can be interrupted sets its token (`Simulation::set_cancel`).
                cancel: Cancel::NEVER,
            }));
        }
        if let Some(c) = &scenario.contact_force {
            world.insert_resource(ContactForceParams {
                law: SpringDashpot {
                    stiffness: c.stiffness,
                    damping: c.damping,
                },
                substep: c.substep,
            });
            world.insert_resource(IntegrationStats::default());
        }
        world.insert_resource(PlanParams {
            forces: plan.contact_force,
            velocities: plan.velocities(),
        });
        let largest_radius = scenario
            .grains
            .iter()
            .map(|g| {
                g.growth
                    .as_ref()
                    .map_or(g.radius, |l| l.max_radius.max(g.radius))
            })
            .chain(scenario.budding.as_ref().map(|b| b.daughter.max_radius))
            .fold(0.0, f64::max);
        world.insert_resource(ContactParams {
            grid: plan.grid,
            skin_fraction: scenario.contacts.skin(
                scenario
                    .relaxation
                    .as_ref()
                    .map(|r| r.solver)
                    .unwrap_or_default(),
            ),
            largest_radius: if largest_radius > 0.0 {
                largest_radius
            } else {
                1.0
            },
        });
        world.insert_resource(ContactBuild::<V>::default());
        if let Some(b) = &scenario.budding {
            world.insert_resource(BuddingParams {
                period: b.period,
                delay: b.delay,
                pattern: match b.pattern {
                    BudPattern::Random => Pattern::Random,
                    BudPattern::Axial => Pattern::Axial,
                    BudPattern::Bipolar => Pattern::Bipolar,
                },
                daughter_mature_time: b.daughter.mature_time,
                daughter_max_radius: b.daughter.max_radius,
                max_grains: b.max_grains.unwrap_or(u64::MAX),
                seed: scenario.seed,
            });
        }
        if let Some(m) = scenario.medium.as_ref().filter(|_| plan.drag) {
            world.insert_resource(MediumParams { drag: m.drag });
        }
        if let Some(n) = scenario.nutrients.as_ref().filter(|_| plan.nutrients) {
            world.insert_resource(NutrientParams {
                growth_layer: n.growth_layer,
            });
        }
        world.insert_resource(LogParams {
            every: scenario.output.every(),
            tracked_grains: if scenario.grains.len() <= TRACKED_GRAINS_MAX && !plan.budding {
                scenario.grains.len()
            } else {
                0
            },
        });
        world.insert_resource(RelaxationStats {
            converged: true,
            ..RelaxationStats::default()
        });
        world.insert_resource(Contacts::default());
        world.insert_resource(KernelOrder::default());
        world.insert_resource(KernelBuffers::<V>::default());
        world.insert_resource(StepStats::<V>::default());
        world.insert_resource(SeriesBuffer::<V>::default());
        world.insert_resource(StepSnapshot::<V>::default());
        // Every resource exists before the first grain: a resource is an entity, and one
        // spawned after n grains costs its component's sparse set 4 bytes per grain.
        world.insert_resource(NextGrainId(0));
        world.insert_resource(GrainTable::default());
        world.init_resource::<Schedules>();

        let mut spawned: Vec<(u64, Entity)> = Vec::with_capacity(scenario.grains.len());
        for (spec, id) in scenario.grains.iter().zip(scenario.grain_ids()) {
            let position = V::try_from_slice(&spec.position).ok_or_else(|| {
                SetupError(format!("grain {id}: position of the wrong dimension"))
            })?;
            let velocity = match &spec.velocity {
                Some(v) => V::try_from_slice(v).ok_or_else(|| {
                    SetupError(format!("grain {id}: velocity of the wrong dimension"))
                })?,
                None => V::ZERO,
            };
            let mass = ball_mass::<V>(spec.radius, scenario.density);
            let mut entity = world.spawn((
                GrainId(id),
                Lineage::new(spec.parent, spec.generation, spec.birth_time),
                Position(position),
                InducedVelocity(V::ZERO),
                Radius(spec.radius),
                Mass(mass),
                RelaxationMass(mass),
            ));
            if plan.velocities() {
                entity.insert(Velocity(velocity));
            }
            if let Some(g) = &spec.growth {
                entity.insert(Growth(g.law(spec.radius)));
            }
            if plan.contact_force {
                entity.insert(Force(V::ZERO));
            }
            if let Some(b) = &scenario.budding {
                let record = spec.bud_state.clone().unwrap_or_default();
                let state = BudState::<V> {
                    buds: record.buds,
                    last_site: vector(&record.last_site),
                    axis: vector(&record.axis),
                };
                // A founder without growth is mature at the start time.
                let maturity = spec
                    .growth
                    .as_ref()
                    .map_or(t0, |g| g.law(spec.radius).maturity_time());
                // A state file's own schedule (it holds the pauses); else the law's.
                entity.insert(Budding {
                    state,
                    next_time: record
                        .next_time
                        .unwrap_or_else(|| bud_time(maturity, b.delay, b.period, state.buds)),
                });
            }
            spawned.push((id, entity.id()));
        }
        spawned.sort_unstable_by_key(|&(id, _)| id);
        world.resource_mut::<NextGrainId>().0 = spawned.last().map_or(0, |&(id, _)| id + 1);
        // A fresh vector: collecting `into_iter()` would reuse `spawned`'s allocation, twice the
        // size of the entities it keeps.
        world.resource_mut::<GrainTable>().entities = spawned.iter().map(|&(_, e)| e).collect();

        // Log the initial state as step 0.
        let mut initial = Schedule::default();
        initial.add_systems((detect_contacts::<V>, record_stats::<V>).chain());
        initial.run(&mut world);

        let schedule = plan.schedule::<V>();
        Ok(Self {
            world,
            schedule,
            plan,
            cancel: Cancel::NEVER,
            start: None,
            first_step: true,
            _dimension: PhantomData,
        })
    }

    /// Per-grain series columns are written for this many grains.
    #[must_use]
    pub fn tracked_grains(&self) -> usize {
        self.world.resource::<LogParams>().tracked_grains
    }

    /// Which systems this scene runs.
    #[must_use]
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The clock.
    #[must_use]
    pub fn clock(&self) -> Clock {
        *self.world.resource::<Clock>()
    }

    /// Whether the last step has been taken.
    #[must_use]
    pub fn is_finished(&self) -> bool {
        self.clock().step >= self.world.resource::<TimeParams>().steps
    }

    /// Total number of steps of the run.
    #[must_use]
    pub fn steps(&self) -> u64 {
        self.world.resource::<TimeParams>().steps
    }

    /// Lets the relaxation be cancelled: once `cancel` is raised, a step in progress stops
    /// within one iteration of its solver and [`step`](Self::step) returns
    /// [`StepFailure::Interrupted`] with the simulation rewound to the step's start. With a
    /// token set, each step also keeps the relaxer's warm start as it began (a copy of one
    /// number a pair).
    pub fn set_cancel(&mut self, cancel: Cancel) {
        self.cancel = cancel;
        if let Some(mut p) = self.world.get_resource_mut::<RelaxationParams>() {
            p.0.cancel = cancel;
        }
    }

    /// Runs one step.
    ///
    /// # Errors
    /// A [`StepFailure`] if the relaxation did not converge or the state became non-finite;
    /// the simulation must not be stepped again after that. [`StepFailure::Interrupted`] if
    /// the step was cancelled: the simulation is then as it was before the call.
    pub fn step(&mut self) -> Result<(), StepFailure> {
        let before = *self.world.resource::<StepStats<V>>();
        if self.cancel != Cancel::NEVER {
            self.start = Some(StepStart {
                clock: self.clock(),
                next_id: self.world.resource::<NextGrainId>().0,
                grains: self.world.resource::<GrainTable>().entities.len(),
                relaxation: *self.world.resource::<RelaxationStats>(),
                warm_start: self.world.resource::<KernelBuffers<V>>().relaxer.memory(),
            });
        }
        self.world.resource_mut::<StepSnapshot<V>>().record_sizes = self.first_step;
        let failure = self.run_step();
        self.first_step &= failure.is_err();
        if failure.is_err() {
            // The invariants reported after a failure are those of the last good state.
            *self.world.resource_mut::<StepStats<V>>() = before;
            self.world.resource_mut::<SeriesBuffer<V>>().rows.clear();
        }
        failure
    }

    /// Puts the world back as it was before the step that [`StepStart`] and [`StepSnapshot`]
    /// recorded: the grains' columns, the buds the step spawned, the clock, the next id, the
    /// grid's build state and kernel order, and the relaxer's warm start.
    fn rewind(&mut self, start: StepStart) {
        let velocities = self.plan.velocities();
        let world = &mut self.world;
        let snapshot = std::mem::take(&mut *world.resource_mut::<StepSnapshot<V>>());
        let born = world
            .resource_mut::<GrainTable>()
            .entities
            .split_off(start.grains);
        for e in born {
            world.despawn(e);
        }
        let table = world.resource::<GrainTable>().entities.clone();
        // Each grain's first record is its state before the step: apply the records last first.
        for &(k, b) in snapshot.budding.iter().rev() {
            world.entity_mut(table[k]).insert(b);
        }
        for &(k, law) in snapshot.growth.iter().rev() {
            world.entity_mut(table[k]).insert(Growth(law));
        }
        let material = *world.resource::<MaterialParams>();
        for (k, &e) in table.iter().enumerate() {
            let mut grain = world.entity_mut(e);
            grain.insert(Position(snapshot.positions[k]));
            if velocities {
                grain.insert(Velocity(snapshot.velocities[k]));
            }
            // The sizes the last step's growth gave (a first step's are recorded, below).
            if !snapshot.record_sizes
                && let Some(g) = grain.get::<Growth>()
            {
                let [r, m, w] = grown_sizes::<V>(&g.0, &start.clock, &material);
                grain.insert((Radius(r), Mass(m), RelaxationMass(w)));
            }
        }
        for &(k, [r, m, w]) in &snapshot.sizes {
            world
                .entity_mut(table[k])
                .insert((Radius(r), Mass(m), RelaxationMass(w)));
        }
        if let Some(order) = snapshot.order {
            world.resource_mut::<KernelOrder>().0 = order;
        }
        if let Some(build) = snapshot.contact_build {
            // The list the step started with, rebuilt from its build state as a resume does.
            let skin = world.resource::<ContactParams>().skin();
            world.resource_mut::<Contacts>().0 = ContactList::new(
                build.positions.len(),
                grid_pairs(&build.positions, &build.radii, skin),
            );
            *world.resource_mut::<ContactBuild<V>>() = build;
        }
        world
            .resource_mut::<KernelBuffers<V>>()
            .relaxer
            .restore(start.warm_start);
        *world.resource_mut::<Clock>() = start.clock;
        world.resource_mut::<NextGrainId>().0 = start.next_id;
        *world.resource_mut::<RelaxationStats>() = start.relaxation;
    }

    fn run_step(&mut self) -> Result<(), StepFailure> {
        self.schedule.run(&mut self.world);
        let clock = self.clock();
        let relax = *self.world.resource::<RelaxationStats>();
        if relax.cancelled
            && let Some(start) = self.start.take()
        {
            self.rewind(start);
            return Err(StepFailure::Interrupted {
                step: clock.step,
                time: clock.previous,
            });
        }
        if !relax.converged {
            let tolerance = self.world.resource::<RelaxationParams>().0.tolerance;
            return Err(StepFailure::NotConverged {
                step: clock.step,
                time: clock.time,
                iterations: relax.iterations,
                max_overlap: relax.max_overlap,
                worst_pair: relax.worst_pair,
                tolerance,
            });
        }
        if let Some((critical, pair, substep)) = self
            .world
            .get_resource::<IntegrationStats>()
            .and_then(|s| s.unstable)
        {
            return Err(StepFailure::Unstable {
                step: clock.step,
                time: clock.time,
                dt: clock.dt(),
                critical,
                pair,
                substep,
            });
        }
        let stats = *self.world.resource::<StepStats<V>>();
        if !(stats.centre_of_mass.is_finite() && stats.momentum.is_finite()) {
            let (grain, quantity) = self
                .grains()
                .iter()
                .find_map(|g| {
                    if !g.position.is_finite() {
                        Some((Some(g.id), "position"))
                    } else if !g.velocity.is_finite() {
                        Some((Some(g.id), "velocity"))
                    } else {
                        None
                    }
                })
                .unwrap_or(if stats.centre_of_mass.is_finite() {
                    (None, "momentum")
                } else {
                    (None, "centre of mass")
                });
            return Err(StepFailure::NonFinite {
                step: clock.step,
                time: clock.time,
                grain,
                quantity,
            });
        }
        Ok(())
    }

    /// Series rows logged since the last call.
    pub fn drain_series(&mut self) -> Vec<SeriesRow<V>> {
        std::mem::take(&mut self.world.resource_mut::<SeriesBuffer<V>>().rows)
    }

    /// Invariants after the last completed step.
    #[must_use]
    pub fn stats(&self) -> StepStats<V> {
        *self.world.resource::<StepStats<V>>()
    }

    /// Turns on the [`RelaxationAudit`] of every later step: `audit` gives the reference's
    /// tolerance and budget, and the counts it starts from (usually
    /// [`RelaxationAudit::new`]'s zeros).
    pub fn enable_relaxation_audit(&mut self, audit: RelaxationAudit) {
        self.world.insert_resource(audit);
    }

    /// The audit so far, if enabled.
    #[must_use]
    pub fn relaxation_audit(&self) -> Option<RelaxationAudit> {
        self.world.get_resource::<RelaxationAudit>().copied()
    }

    /// The relaxation's statistics.
    #[must_use]
    pub fn relaxation_stats(&self) -> RelaxationStats {
        *self.world.resource::<RelaxationStats>()
    }

    /// The explicit integration's statistics; `None` in a scene without a contact force.
    #[must_use]
    pub fn integration_stats(&self) -> Option<IntegrationStats> {
        self.world.get_resource::<IntegrationStats>().copied()
    }

    /// Every grain, in id order.
    #[must_use]
    pub fn grains(&self) -> Vec<GrainState<V>> {
        let table = self.world.resource::<GrainTable>();
        table
            .entities
            .iter()
            .map(|&e| self.grain_state(e))
            .collect()
    }

    /// The state at the start of the last step taken: after a [`StepFailure`], the last good
    /// state (grains as they were, radii and masses at that step's start time).
    #[must_use]
    pub fn last_good_grains(&self) -> Vec<GrainState<V>> {
        let snapshot = self.world.resource::<StepSnapshot<V>>();
        let t = self.clock().previous;
        let density = self.world.resource::<MaterialParams>().density;
        let table = self.world.resource::<GrainTable>();
        table
            .entities
            .iter()
            .take(snapshot.positions.len())
            .enumerate()
            .map(|(k, &e)| {
                let mut g = self.grain_state(e);
                g.position = snapshot.positions[k];
                g.velocity = snapshot.velocities.get(k).copied().unwrap_or(V::ZERO);
                g.induced_velocity = V::ZERO;
                // The first record of a grain in the snapshot is its state before the step.
                if let Some((_, b)) = snapshot.budding.iter().find(|(i, _)| *i == k) {
                    g.bud_state = Some(b.state);
                    g.next_bud_time = Some(b.next_time);
                }
                if let Some((_, law)) = snapshot.growth.iter().find(|(i, _)| *i == k) {
                    g.growth = Some(*law);
                }
                if let Some(law) = g.growth {
                    g.radius = law.radius_at(t);
                    g.mass = ball_mass::<V>(g.radius, density);
                }
                g
            })
            .collect()
    }

    fn grain_state(&self, e: Entity) -> GrainState<V> {
        let w = &self.world;
        let id = w.get::<GrainId>(e).expect("grain").0;
        let lineage = w.get::<Lineage>(e).expect("grain");
        GrainState {
            id,
            parent: lineage.parent(),
            generation: lineage.generation(),
            birth_time: lineage.birth_time(),
            bud_state: w.get::<Budding<V>>(e).map(|b| b.state),
            next_bud_time: w.get::<Budding<V>>(e).map(|b| b.next_time),
            position: w.get::<Position<V>>(e).expect("grain").0,
            velocity: w.get::<Velocity<V>>(e).map_or(V::ZERO, |v| v.0),
            induced_velocity: w.get::<InducedVelocity<V>>(e).expect("grain").0,
            radius: w.get::<Radius>(e).expect("grain").0,
            mass: w.get::<Mass>(e).expect("grain").0,
            growth: w.get::<Growth>(e).map(|g| g.0),
        }
    }

    /// The world, mutable (for restoring a checkpoint).
    pub(crate) fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// Recomputes [`StepStats`] from the current state without logging a row.
    pub(crate) fn refresh_stats(&mut self) {
        let mut once = Schedule::default();
        once.add_systems(record_stats::<V>);
        once.run(&mut self.world);
        let _ = self.drain_series();
    }

    /// The world, read-only (for inspection and tests).
    #[must_use]
    pub fn world(&self) -> &World {
        &self.world
    }
}

#[cfg(test)]
mod tests {
    use super::StepFailure;

    #[test]
    fn a_failure_names_its_time_in_exponent_form_when_it_is_astronomic() {
        let at = |time| StepFailure::NonFinite {
            step: 7,
            time,
            grain: Some(3),
            quantity: "position",
        };
        assert_eq!(
            at(1e300).to_string(),
            "non-finite position of grain 3 at step 7 (t = 1e300): the explicit step is \
             unstable; lower time.dt"
        );
        assert!(at(0.25).to_string().contains("(t = 0.25)"));
        let colony = StepFailure::NonFinite {
            step: 1,
            time: 0.5,
            grain: None,
            quantity: "momentum",
        };
        assert!(
            colony.to_string().starts_with(
                "the colony's momentum overflows the range of f64 at step 1 (t = 0.5),"
            ),
            "{colony}"
        );
    }
}
