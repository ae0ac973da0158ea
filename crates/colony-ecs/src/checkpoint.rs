//! Checkpoints: everything a run needs to continue bit for bit — every grain with every
//! component, the clock, the next id, the relaxation's warm-start memory and the grid's build
//! state — and the scenario itself. Bud sites come from a counter-based hash, so there is no
//! random-generator state to keep.

use bevy_ecs::prelude::*;
use colony_kernel::Vector;
use colony_kernel::budding::BudState;
use colony_kernel::geometry::{ContactList, grid_pairs};
use colony_kernel::growth::GrowthLaw;
use colony_scenario::{ColonySums, Num, Scenario};
use serde::{Deserialize, Serialize};

use crate::components::*;
use crate::resources::*;
use crate::simulation::{SetupError, Simulation};

/// The format tag of checkpoint files.
pub const FORMAT: &str = "colony-checkpoint-1";

/// One grain, every component.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrainRecord {
    /// Id.
    pub id: u64,
    /// Mother's id.
    pub parent: Option<u64>,
    /// Generation.
    pub generation: u32,
    /// Birth time as a bud.
    pub birth_time: Option<f64>,
    /// Position.
    pub position: Vec<f64>,
    /// Integrated velocity.
    pub velocity: Vec<f64>,
    /// Induced velocity of the last step.
    pub induced_velocity: Vec<f64>,
    /// Radius.
    pub radius: f64,
    /// Mass.
    pub mass: f64,
    /// Relaxation mass of the last step.
    pub relaxation_mass: f64,
    /// Growth law `[birth_time, mature_time, initial_radius, max_radius]`.
    pub growth: Option<[f64; 4]>,
    /// Budding record.
    pub budding: Option<BuddingRecord>,
    /// Contact force of the last step.
    pub force: Option<Vec<f64>>,
}

/// A grain's budding record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuddingRecord {
    /// Buds made.
    pub buds: u32,
    /// Direction of the last bud.
    pub last_site: Option<Vec<f64>>,
    /// Own axis.
    pub axis: Option<Vec<f64>>,
    /// When the next bud is due.
    pub next_time: f64,
}

/// The grid's candidate list, as built.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuildRecord {
    /// Positions at the build.
    pub positions: Vec<Vec<f64>>,
    /// Radii at the build.
    pub radii: Vec<f64>,
    /// Rebuilds so far.
    pub rebuilds: u64,
    /// The kernel order the list was built in ([`KernelOrder`]; empty: table order).
    #[serde(default)]
    pub order: Vec<u32>,
}

/// A complete checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// [`FORMAT`].
    pub format: String,
    /// The scenario being run.
    pub scenario: Scenario,
    /// Steps completed.
    pub step: u64,
    /// Time reached.
    pub time: f64,
    /// Start time of the last step.
    pub previous: f64,
    /// The next bud's id.
    pub next_id: u64,
    /// Relaxation sweeps so far.
    pub total_iterations: u64,
    /// Sub-steps of the explicit integration so far (0 in a scene without a contact force, and
    /// in checkpoints written before it was recorded).
    #[serde(default)]
    pub total_substeps: u64,
    /// Grains, in id order.
    pub grains: Vec<GrainRecord>,
    /// The relaxation's pairs and their accumulated separations.
    pub warm_start: (Vec<[u32; 2]>, Vec<f64>),
    /// The grid's build state (scenes with the grid).
    pub contact_build: Option<BuildRecord>,
    /// Rows of `series.csv` written so far (after the header).
    pub series_rows: u64,
}

fn vec_of<V: Vector>(v: &[f64], what: &str) -> Result<V, SetupError> {
    V::try_from_slice(v)
        .ok_or_else(|| SetupError(format!("checkpoint: {what} has {} components", v.len())))
}

fn refuse(message: String) -> Result<(), SetupError> {
    Err(SetupError(format!("checkpoint: {message}")))
}

/// The checks a checkpoint's scenario, clock and grains must pass before anything is built
/// from them. A checkpoint written by a run passes them all; one edited by hand (or damaged)
/// might not, and would otherwise run on (a negative time step, a grain of negative radius or
/// of a mass its radius does not give) and write outputs as if nothing were wrong.
fn check_records<V: Vector>(cp: &Checkpoint) -> Result<(), SetupError> {
    if let Err((path, message)) = cp.scenario.validate() {
        return refuse(format!("scenario.{path}: {message}"));
    }
    let time = TimeParams::of(&cp.scenario);
    if cp.step > time.steps {
        return refuse(format!(
            "step {} is past the scenario's last step, {}",
            cp.step, time.steps
        ));
    }
    // The clock is a function of the step (`TimeParams::time_at`), so a run's checkpoint holds
    // exactly these values.
    let (now, before) = (
        time.time_at(cp.step),
        time.time_at(cp.step.saturating_sub(1)),
    );
    if cp.time.to_bits() != now.to_bits() || cp.previous.to_bits() != before.to_bits() {
        return refuse(format!(
            "time {} and previous {} are not those of step {}, {} and {}",
            Num(cp.time),
            Num(cp.previous),
            cp.step,
            Num(now),
            Num(before)
        ));
    }
    let density = cp.scenario.density;
    let mut ids = std::collections::HashMap::with_capacity(cp.grains.len());
    let mut sums = ColonySums::default();
    for (k, g) in cp.grains.iter().enumerate() {
        let at = format!("grains[{k}]");
        if let Some(first) = ids.insert(g.id, k) {
            return refuse(format!("{at}.id {} is taken by grains[{first}] too", g.id));
        }
        if !(g.radius.is_finite() && g.radius >= 0.0) {
            return refuse(format!(
                "{at}.radius is {}, not a finite radius ≥ 0",
                Num(g.radius)
            ));
        }
        let expected = colony_kernel::ball_mass::<V>(g.radius, density);
        if !(g.mass.is_finite() && (g.mass - expected).abs() <= 1e-9 * expected) {
            return refuse(format!(
                "{at}.mass is {}, not density × volume(radius) = {}",
                Num(g.mass),
                Num(expected)
            ));
        }
        if !(g.relaxation_mass.is_finite() && g.relaxation_mass >= 0.0) {
            return refuse(format!(
                "{at}.relaxation_mass is {}, not a finite mass ≥ 0",
                Num(g.relaxation_mass)
            ));
        }
        if let Some(law @ [_, duration, initial, last]) = g.growth {
            let law_ok = law.iter().all(|x| x.is_finite())
                && duration >= 0.0
                && 0.0 <= initial
                && initial <= last;
            if !law_ok {
                return refuse(format!(
                    "{at}.growth {law:?} is not [birth time, duration ≥ 0, initial radius ≥ 0, \
                     final radius ≥ initial]"
                ));
            }
        }
        if let Some(b) = &g.budding {
            if !b.next_time.is_finite() {
                return refuse(format!("{at}.budding.next_time is {}", b.next_time));
            }
            for (name, v) in [("last_site", &b.last_site), ("axis", &b.axis)] {
                if let Some(length) = v.as_deref().and_then(colony_scenario::off_unit_length) {
                    return refuse(format!(
                        "{at}.budding.{name} has length {}, not a unit vector",
                        Num(length)
                    ));
                }
            }
        }
        let vectors = [
            ("position", Some(&g.position)),
            ("velocity", Some(&g.velocity)),
            ("induced_velocity", Some(&g.induced_velocity)),
            ("force", g.force.as_ref()),
        ];
        for (name, v) in vectors {
            if let Some(v) = v
                && !v.iter().all(|x| x.is_finite())
            {
                return refuse(format!("{at}.{name} {v:?} is not finite"));
            }
        }
        if g.birth_time.is_some_and(|t| !t.is_finite()) {
            return refuse(format!("{at}.birth_time is not finite"));
        }
        // As in a scenario, the centre of mass and the momentum must stay finite.
        if let Err((field, message)) = sums.add(g.mass, &g.position, Some(&g.velocity)) {
            return refuse(format!("{at}.{field}: {message}"));
        }
    }
    if let Some(k) = cp.warm_start.1.iter().position(|m| !m.is_finite()) {
        return refuse(format!(
            "warm_start separation {k} is {}, not finite",
            cp.warm_start.1[k]
        ));
    }
    Ok(())
}

impl<V: Vector> Simulation<V> {
    /// The checkpoint of the current state (between steps). `series_rows` is what the caller has
    /// written to `series.csv` so far.
    #[must_use]
    pub fn checkpoint(&self, scenario: &Scenario, series_rows: u64) -> Checkpoint {
        let w = self.world();
        let table = w.resource::<GrainTable>();
        let grains = table
            .entities
            .iter()
            .map(|&e| {
                let lineage = w.get::<Lineage>(e).expect("grain");
                GrainRecord {
                    id: w.get::<GrainId>(e).expect("grain").0,
                    parent: lineage.parent(),
                    generation: lineage.generation(),
                    birth_time: lineage.birth_time(),
                    position: w.get::<Position<V>>(e).expect("grain").0.to_vec(),
                    velocity: w.get::<Velocity<V>>(e).map_or(V::ZERO, |v| v.0).to_vec(),
                    induced_velocity: w.get::<InducedVelocity<V>>(e).expect("grain").0.to_vec(),
                    radius: w.get::<Radius>(e).expect("grain").0,
                    mass: w.get::<Mass>(e).expect("grain").0,
                    relaxation_mass: w.get::<RelaxationMass>(e).expect("grain").0,
                    growth: w.get::<Growth>(e).map(|g| {
                        let l = g.0;
                        [l.birth_time, l.mature_time, l.initial_radius, l.max_radius]
                    }),
                    budding: w.get::<Budding<V>>(e).map(|b| BuddingRecord {
                        buds: b.state.buds,
                        last_site: b.state.last_site.map(Vector::to_vec),
                        axis: b.state.axis.map(Vector::to_vec),
                        next_time: b.next_time,
                    }),
                    force: w.get::<Force<V>>(e).map(|f| f.0.to_vec()),
                }
            })
            .collect();
        let clock = *w.resource::<Clock>();
        let (pairs, mu) = w.resource::<KernelBuffers<V>>().relaxer.separations();
        let contact_build = w.resource::<ContactParams>().grid.then(|| {
            let b = w.resource::<ContactBuild<V>>();
            BuildRecord {
                positions: b.positions.iter().map(|x| x.to_vec()).collect(),
                radii: b.radii.clone(),
                rebuilds: b.rebuilds,
                order: w.resource::<KernelOrder>().0.clone(),
            }
        });
        Checkpoint {
            format: FORMAT.to_string(),
            scenario: scenario.clone(),
            step: clock.step,
            time: clock.time,
            previous: clock.previous,
            next_id: w.resource::<NextGrainId>().0,
            total_iterations: w.resource::<RelaxationStats>().total_iterations,
            total_substeps: w
                .get_resource::<IntegrationStats>()
                .map_or(0, |s| s.total_substeps),
            grains,
            warm_start: (pairs.to_vec(), mu.to_vec()),
            contact_build,
            series_rows,
        }
    }

    /// The simulation a checkpoint describes, ready to take its next step.
    ///
    /// # Errors
    /// A [`SetupError`] if the checkpoint does not fit this dimension or is inconsistent.
    pub fn resume(cp: &Checkpoint) -> Result<Self, SetupError> {
        if cp.format != FORMAT {
            return Err(SetupError(format!(
                "checkpoint: format `{}`, expected `{FORMAT}`",
                cp.format
            )));
        }
        check_records::<V>(cp)?;
        // Ids a run can write (a scenario's, at most `MAX_GRAIN_ID`, then at most `MAX_GRAINS`
        // buds'), and the next bud's above them all.
        let limit = colony_scenario::MAX_GRAIN_ID + colony_scenario::MAX_GRAINS;
        if cp.next_id > limit {
            return Err(SetupError(format!(
                "checkpoint: next_id {} is above the largest id a run can write, {limit}",
                cp.next_id
            )));
        }
        for (k, g) in cp.grains.iter().enumerate() {
            // A scenario may name a mother that is not among its grains, so a mother's id is
            // bounded only as every id is.
            if g.id >= cp.next_id || g.parent.is_some_and(|p| p > limit) {
                return Err(SetupError(format!(
                    "checkpoint: grains[{k}]: id {} is not below the next id, {}, or its mother's \
                     {:?} is above {limit}",
                    g.id, cp.next_id, g.parent
                )));
            }
        }
        let mut sim = Self::new(&cp.scenario)?;
        let _ = sim.drain_series();
        let forces = sim.plan().contact_force;
        let velocities = sim.plan().velocities();
        let world = sim.world_mut();
        let old: Vec<Entity> = world.resource::<GrainTable>().entities.clone();
        for e in old {
            world.despawn(e);
        }
        let mut entities = Vec::with_capacity(cp.grains.len());
        for (k, g) in cp.grains.iter().enumerate() {
            let velocity = vec_of::<V>(&g.velocity, "a velocity")?;
            if !velocities && velocity != V::ZERO {
                return Err(SetupError(format!(
                    "checkpoint: grains[{k}] has a velocity, but its scene never integrates one"
                )));
            }
            let mut e = world.spawn((
                GrainId(g.id),
                Lineage::new(g.parent, g.generation, g.birth_time),
                Position(vec_of::<V>(&g.position, "a position")?),
                InducedVelocity(vec_of::<V>(&g.induced_velocity, "an induced velocity")?),
                Radius(g.radius),
                Mass(g.mass),
                RelaxationMass(g.relaxation_mass),
            ));
            if velocities {
                e.insert(Velocity(velocity));
            }
            if let Some([birth_time, mature_time, initial_radius, max_radius]) = g.growth {
                e.insert(Growth(GrowthLaw {
                    birth_time,
                    mature_time,
                    initial_radius,
                    max_radius,
                }));
            }
            if let Some(b) = &g.budding {
                let site = |v: &Option<Vec<f64>>| {
                    v.as_ref().map(|c| vec_of::<V>(c, "a bud site")).transpose()
                };
                e.insert(Budding {
                    state: BudState {
                        buds: b.buds,
                        last_site: site(&b.last_site)?,
                        axis: site(&b.axis)?,
                    },
                    next_time: b.next_time,
                });
            }
            if forces {
                let f = g
                    .force
                    .as_ref()
                    .map_or(Ok(V::ZERO), |f| vec_of::<V>(f, "a force"))?;
                e.insert(Force(f));
            }
            entities.push(e.id());
        }
        let n = entities.len();
        world.resource_mut::<GrainTable>().entities = entities;
        *world.resource_mut::<Clock>() = Clock {
            step: cp.step,
            time: cp.time,
            previous: cp.previous,
        };
        world.resource_mut::<NextGrainId>().0 = cp.next_id;
        world.resource_mut::<RelaxationStats>().total_iterations = cp.total_iterations;
        if let Some(mut stats) = world.get_resource_mut::<IntegrationStats>() {
            stats.total_substeps = cp.total_substeps;
        }
        let (pairs, mu) = cp.warm_start.clone();
        if pairs.len() != mu.len() {
            return Err(SetupError(format!(
                "checkpoint: warm_start holds {} pairs but {} separations",
                pairs.len(),
                mu.len()
            )));
        }
        if let Some(p) = pairs.iter().find(|&&[i, j]| i >= j || j as usize >= n) {
            return Err(SetupError(format!(
                "checkpoint: warm_start pair {p:?} is not two grains i < j of the {n}"
            )));
        }
        if pairs.windows(2).any(|w| w[0] >= w[1]) {
            return Err(SetupError(
                "checkpoint: warm_start pairs are not sorted without repeats".to_string(),
            ));
        }
        world
            .resource_mut::<KernelBuffers<V>>()
            .relaxer
            .set_separations(pairs, mu);
        let params = *world.resource::<ContactParams>();
        let contacts = match &cp.contact_build {
            Some(b) if params.grid => {
                let positions = b
                    .positions
                    .iter()
                    .map(|x| vec_of::<V>(x, "a build position"))
                    .collect::<Result<Vec<V>, _>>()?;
                // The record is of the grains at the last rebuild (none before the first).
                if positions.len() != b.radii.len() {
                    return Err(SetupError(format!(
                        "checkpoint: contact_build holds {} positions but {} radii",
                        positions.len(),
                        b.radii.len()
                    )));
                }
                if let Some(k) = b.radii.iter().position(|r| !(r.is_finite() && *r >= 0.0)) {
                    return Err(SetupError(format!(
                        "checkpoint: contact_build.radii[{k}] is {}, not a finite radius ≥ 0",
                        b.radii[k]
                    )));
                }
                let list = ContactList::new(
                    positions.len(),
                    grid_pairs(&positions, &b.radii, params.skin()),
                );
                let mut seen = vec![false; n];
                let permutation = b.order.len() == n
                    && b.order.iter().all(|&t| {
                        (t as usize) < n && !std::mem::replace(&mut seen[t as usize], true)
                    });
                if !(b.order.is_empty() || permutation) {
                    return Err(SetupError(format!(
                        "checkpoint: contact_build.order is not a permutation of the {n} grains"
                    )));
                }
                world.resource_mut::<KernelOrder>().0 = b.order.clone();
                let mut build = world.resource_mut::<ContactBuild<V>>();
                build.positions = positions;
                build.radii = b.radii.clone();
                build.rebuilds = b.rebuilds;
                list
            }
            None if params.grid => {
                return Err(SetupError(
                    "checkpoint: contact_build missing, but the scene detects contacts on the grid"
                        .to_string(),
                ));
            }
            Some(_) => {
                return Err(SetupError(
                    "checkpoint: contact_build given, but the scene compares all pairs and \
                     builds no grid"
                        .to_string(),
                ));
            }
            None => {
                // All pairs, in table order: no order left from the set-up's own grains.
                world.resource_mut::<KernelOrder>().0.clear();
                ContactList::all_pairs(n)
            }
        };
        world.resource_mut::<Contacts>().0 = contacts;
        sim.refresh_stats();
        Ok(sim)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use colony_kernel::DVec2;

    /// The small budding colony (on the grid, relaxed by `pgs`) after 80 steps, 4 grains.
    fn colony() -> (Simulation<DVec2>, Scenario) {
        let text = include_str!("../../../scenarios/colony_small_2d.json");
        let scenario = Scenario::from_json(text, "colony_small_2d.json").unwrap();
        let mut sim = Simulation::<DVec2>::new(&scenario).unwrap();
        for _ in 0..80 {
            sim.step().unwrap();
        }
        (sim, scenario)
    }

    /// The budding record of the first grain that holds a bud site and an axis.
    fn bud(c: &mut Checkpoint) -> &mut BuddingRecord {
        c.grains
            .iter_mut()
            .filter_map(|g| g.budding.as_mut())
            .find(|b| b.last_site.is_some() && b.axis.is_some())
            .expect("a grain that has budded and has an axis")
    }

    fn refusal(cp: &Checkpoint) -> String {
        match Simulation::<DVec2>::resume(cp) {
            Ok(_) => String::from("resumed"),
            Err(e) => e.0,
        }
    }

    #[test]
    fn a_resumed_run_takes_the_same_steps_as_the_original() {
        let (mut sim, scenario) = colony();
        let cp = sim.checkpoint(&scenario, 80);
        assert!(cp.grains.len() >= 4 && cp.warm_start.0.len() >= 3, "{cp:?}");
        let mut resumed = Simulation::<DVec2>::resume(&cp).unwrap();
        assert_eq!(resumed.checkpoint(&scenario, 80), cp);
        for _ in 0..40 {
            sim.step().unwrap();
            resumed.step().unwrap();
        }
        assert_eq!(
            resumed.checkpoint(&scenario, 0),
            sim.checkpoint(&scenario, 0)
        );
    }

    /// A token of its own (tests run side by side), and its flag.
    fn token() -> (
        colony_kernel::cancel::Cancel,
        &'static std::sync::atomic::AtomicBool,
    ) {
        let flag: &'static _ = Box::leak(Box::new(std::sync::atomic::AtomicBool::new(false)));
        (colony_kernel::cancel::Cancel::on(flag), flag)
    }

    #[test]
    fn a_cancelled_step_leaves_the_state_it_started_from() {
        use colony_scenario::Solver;
        use std::sync::atomic::Ordering;
        let small = include_str!("../../../scenarios/colony_small_2d.json");
        let nutrients = include_str!("../../../scenarios/yeast_colony_2d_nutrients.json");
        let paper = include_str!("../../../scenarios/paper_two_grains.json");
        // Each solver family's own memory (`pgs` and the dual methods their separations,
        // `fire` its motion), budding steps (buds spawned, then taken back, and the grid
        // rebuilt and re-sorted for them: steps 16, 80 and 144 of the small scene, 100 of the
        // nutrient one), and the growth layer's pauses.
        // The last flag: only a step that buds is cancelled. In the shipped scenes every bud
        // is born in a step that nothing else grows in (lockstep budding), and a bud is born at
        // radius 0, so those steps have no work to cancel; with daughters first budding an
        // eighth of a period early, buds are born while others grow.
        let cases = [
            (small, Some(Solver::Pgs), vec![15u64, 79, 100, 143], false),
            (small, Some(Solver::InteriorPoint), vec![79, 143], false),
            (small, Some(Solver::Apgd), vec![79, 143], false),
            (small, Some(Solver::Fire), vec![79, 143], false),
            (small, Some(Solver::Jacobi), vec![79, 143], false),
            (small, Some(Solver::Pgs), vec![150], true),
            (small, Some(Solver::InteriorPoint), vec![150], true),
            (nutrients, None, vec![99], false),
            // A first step: its sizes are the scenario's, not a growth step's.
            (paper, None, vec![0], false),
        ];
        for (text, solver, steps, budding) in cases {
            let mut scenario = Scenario::from_json(text, "scene.json").unwrap();
            // Room past the last target for a step with work and the eight steps after it.
            let last = *steps.iter().max().unwrap();
            if text == paper {
                // Its bud growing, though its scenario radius is 0: the first step starts from
                // a size no growth step gave.
                scenario.time.t_start = 0.6;
            }
            scenario.time.t_end = scenario.time.t_start + scenario.time.dt * (last + 60) as f64;
            if let Some(solver) = solver {
                scenario.relaxation.as_mut().unwrap().solver = solver;
            }
            if budding {
                scenario.budding.as_mut().unwrap().delay = 0.125;
            }
            for target in steps {
                let mut plain = Simulation::<DVec2>::new(&scenario).unwrap();
                let mut cancellable = Simulation::<DVec2>::new(&scenario).unwrap();
                for _ in 0..target {
                    plain.step().unwrap();
                    cancellable.step().unwrap();
                }
                // Every other target from a resumed run, whose first step's sizes are the
                // checkpoint's.
                if target % 2 == 1 {
                    cancellable =
                        Simulation::resume(&cancellable.checkpoint(&scenario, target)).unwrap();
                }
                let (cancel, flag) = token();
                cancellable.set_cancel(cancel);
                // Raised before the step: every stage before the relaxation runs, and its
                // solver stops at its first test, unless that test passes (the warm start
                // solved the step): then the step completes as it would have, and the next
                // one is tried.
                let mut k = target;
                let before = loop {
                    assert!(
                        k < target + 50,
                        "{solver:?}: no step from {target} had work"
                    );
                    let before = plain.checkpoint(&scenario, k);
                    assert_eq!(cancellable.checkpoint(&scenario, k), before);
                    let grains = plain.grains().len();
                    plain.step().unwrap();
                    k += 1;
                    if budding && plain.grains().len() == grains {
                        cancellable.step().unwrap();
                        continue;
                    }
                    flag.store(true, Ordering::Relaxed);
                    let outcome = cancellable.step();
                    flag.store(false, Ordering::Relaxed);
                    match outcome {
                        Ok(()) => {}
                        Err(f) => {
                            assert!(f.is_interrupted(), "{solver:?} step {k}: {f}");
                            break before;
                        }
                    }
                };
                assert_eq!(
                    cancellable.checkpoint(&scenario, k - 1),
                    before,
                    "{solver:?}: step {k} not rewound"
                );
                // And it goes on as if nothing had happened.
                cancellable.step().unwrap();
                for _ in 0..8 {
                    plain.step().unwrap();
                    cancellable.step().unwrap();
                }
                assert_eq!(
                    cancellable.checkpoint(&scenario, 0),
                    plain.checkpoint(&scenario, 0),
                    "{solver:?}: after step {k}"
                );
                // No grain left behind outside the table.
                let count = |sim: &mut Simulation<DVec2>| {
                    let world = sim.world_mut();
                    world.query::<&GrainId>().iter(world).count()
                };
                assert_eq!(count(&mut cancellable), count(&mut plain));
            }
        }
    }

    #[test]
    fn an_inconsistent_record_is_refused_naming_its_field() {
        let (sim, scenario) = colony();
        let good = sim.checkpoint(&scenario, 80);
        assert_eq!(refusal(&good), "resumed");
        type Edit = fn(&mut Checkpoint);
        let cases: &[(Edit, &str)] = &[
            (
                |c| c.format = "colony-checkpoint-0".into(),
                "format `colony-checkpoint-0`",
            ),
            (
                |c| c.scenario.time.dt = -1.0,
                "scenario.time.dt: the time step must be positive",
            ),
            (|c| c.scenario.density = 0.0, "scenario.density:"),
            (
                |c| c.step = 1000,
                "step 1000 is past the scenario's last step, 352",
            ),
            (
                |c| c.time += 1e-9,
                "are not those of step 80, 1.25 and 1.234375",
            ),
            (|c| c.previous = c.time, "are not those of step 80"),
            (
                |c| c.next_id = c.grains.len() as u64 - 1,
                "is not below the next id",
            ),
            (
                |c| c.grains[2].id = c.grains[1].id,
                "grains[2].id 1 is taken by grains[1] too",
            ),
            (
                |c| c.grains[1].radius = -0.1,
                "grains[1].radius is -0.1, not a finite radius",
            ),
            (|c| c.grains[1].radius = f64::NAN, "grains[1].radius is NaN"),
            (
                |c| c.grains[0].mass *= 1.0 + 1e-6,
                "grains[0].mass is 0.78539",
            ),
            (
                |c| c.grains[3].mass = f64::INFINITY,
                "grains[3].mass is inf",
            ),
            (
                |c| c.grains[2].relaxation_mass = -1.0,
                "grains[2].relaxation_mass is -1",
            ),
            (
                |c| c.grains[1].growth.as_mut().unwrap()[1] = -1.0,
                "grains[1].growth [",
            ),
            (
                |c| c.grains[1].growth.as_mut().unwrap()[2] = -1.0,
                "grains[1].growth [",
            ),
            (
                |c| c.grains[1].growth.as_mut().unwrap()[2] = 0.6,
                "grains[1].growth [",
            ),
            (
                |c| c.grains[1].growth.as_mut().unwrap()[0] = f64::NAN,
                "grains[1].growth [NaN",
            ),
            (
                |c| c.grains[0].budding.as_mut().unwrap().next_time = f64::NAN,
                "next_time is NaN",
            ),
            (
                |c| c.grains[3].position[0] = f64::NAN,
                "grains[3].position [NaN",
            ),
            (
                |c| bud(c).last_site = Some(vec![0.0, 0.0]),
                "budding.last_site has length 0",
            ),
            (
                |c| bud(c).axis = Some(vec![3.0, 4.0]),
                "budding.axis has length 5",
            ),
            (
                |c| bud(c).last_site = Some(vec![f64::NAN, 0.0]),
                "budding.last_site has length NaN",
            ),
            (
                |c| c.grains[3].velocity[1] = f64::INFINITY,
                "grains[3].velocity",
            ),
            (
                |c| c.grains[3].induced_velocity[0] = f64::NAN,
                "grains[3].induced_velocity",
            ),
            (
                |c| c.grains[2].birth_time = Some(f64::NAN),
                "grains[2].birth_time is not finite",
            ),
            // Two grains of mass over a half at the largest f64: each mass times position is
            // finite, their sum is not.
            (
                |c| {
                    for g in c.grains.iter_mut().filter(|g| g.mass > 0.5).take(2) {
                        g.position[0] = f64::MAX;
                    }
                },
                ".position[0]: the colony's centre of mass sums each grain's mass times its \
                 position, and passes the range of f64 at this grain (mass 0.78",
            ),
            (
                |c| c.grains[0].position.push(0.0),
                "a position has 3 components",
            ),
            (
                |c| c.grains[0].velocity = vec![1.0, 0.0],
                "never integrates one",
            ),
            (
                |c| c.warm_start.1[1] = f64::NAN,
                "warm_start separation 1 is NaN",
            ),
            (
                |c| c.warm_start.1.pop().map_or((), drop),
                "warm_start holds",
            ),
            (|c| c.warm_start.0[0] = [1, 1], "warm_start pair [1, 1]"),
            (|c| c.warm_start.0.swap(0, 1), "not sorted without repeats"),
            (|c| c.contact_build = None, "contact_build missing"),
            (
                |c| c.contact_build.as_mut().unwrap().radii[0] = f64::NAN,
                "radii[0] is NaN",
            ),
            (
                |c| c.contact_build.as_mut().unwrap().radii[0] = -0.5,
                "radii[0] is -0.5",
            ),
            (
                |c| c.contact_build.as_mut().unwrap().order[0] = 99,
                "not a permutation",
            ),
            // One past the last grain: the first index out of range.
            (
                |c| c.contact_build.as_mut().unwrap().order[0] = c.grains.len() as u32,
                "not a permutation",
            ),
        ];
        for (k, (edit, fragment)) in cases.iter().enumerate() {
            let mut cp = good.clone();
            edit(&mut cp);
            let message = refusal(&cp);
            assert!(message.contains(fragment), "case {k}: {message}");
            assert!(message.starts_with("checkpoint: "), "case {k}: {message}");
        }
        // A list built in table order has no order.
        let mut cp = good;
        cp.contact_build.as_mut().unwrap().order.clear();
        assert_eq!(refusal(&cp), "resumed");
    }

    /// The accepted side of the bounds above: each edit is at (or just inside) its bound, and a
    /// step past it is refused.
    #[test]
    fn a_record_at_the_edge_of_its_bounds_resumes() {
        let (sim, scenario) = colony();
        let good = sim.checkpoint(&scenario, 80);
        let limit = colony_scenario::MAX_GRAIN_ID + colony_scenario::MAX_GRAINS;
        type Edit = fn(&mut Checkpoint);
        let accepted: &[Edit] = &[
            // The checkpoint a finished run writes: the clock at the last step.
            |c| {
                let time = TimeParams::of(&c.scenario);
                c.step = time.steps;
                c.time = time.time_at(time.steps);
                c.previous = time.time_at(time.steps - 1);
            },
            // A heavier grain whose mass is off by the round-off of a decimal round trip: the
            // tolerance is relative to the mass, 1e-9 of it.
            |c| {
                c.grains[0].radius = 1.0;
                c.grains[0].mass = std::f64::consts::PI * (1.0 + 5e-10);
            },
            |c| c.next_id = colony_scenario::MAX_GRAIN_ID + colony_scenario::MAX_GRAINS,
        ];
        for (k, edit) in accepted.iter().enumerate() {
            let mut cp = good.clone();
            edit(&mut cp);
            assert_eq!(refusal(&cp), "resumed", "case {k}");
        }
        let refused: &[(Edit, &str)] = &[
            (
                |c| c.next_id += 1,
                "is above the largest id a run can write",
            ),
            (
                |c| c.grains[0].parent = Some(c.next_id + 1),
                "or its mother's",
            ),
        ];
        for (k, (edit, fragment)) in refused.iter().enumerate() {
            let mut cp = good.clone();
            cp.next_id = limit;
            // A mother's id is bounded as every id is (a scenario may name one not among its
            // grains), so it may be the largest.
            cp.grains[0].parent = Some(limit);
            assert_eq!(refusal(&cp), "resumed", "case {k}");
            edit(&mut cp);
            let message = refusal(&cp);
            assert!(message.contains(fragment), "case {k}: {message}");
        }
    }

    /// A scene of two grains compares all pairs, so its checkpoint holds no grid's build record,
    /// and one that holds one is refused rather than half-used.
    #[test]
    fn an_all_pairs_scene_refuses_a_build_record() {
        let text = include_str!("../../../scenarios/paper_two_grains.json");
        let scenario = Scenario::from_json(text, "paper_two_grains.json").unwrap();
        let mut sim = Simulation::<DVec2>::new(&scenario).unwrap();
        for _ in 0..10 {
            sim.step().unwrap();
        }
        let mut cp = sim.checkpoint(&scenario, 10);
        assert_eq!(cp.contact_build, None);
        assert_eq!(refusal(&cp), "resumed");
        cp.contact_build = Some(BuildRecord {
            positions: cp.grains.iter().map(|g| g.position.clone()).collect(),
            radii: cp.grains.iter().map(|g| g.radius).collect(),
            rebuilds: 0,
            order: Vec::new(),
        });
        let message = refusal(&cp);
        assert!(message.contains("compares all pairs"), "{message}");
    }
}
