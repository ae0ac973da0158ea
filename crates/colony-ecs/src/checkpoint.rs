//! Checkpoints: everything a run needs to continue bit for bit — every grain with every
//! component, the clock, the next id, the relaxation's warm-start memory and the grid's build
//! state — and the scenario itself. Bud sites come from a counter-based hash, so there is no
//! random-generator state to keep.

use bevy_ecs::prelude::*;
use colony_kernel::Vector;
use colony_kernel::budding::BudState;
use colony_kernel::geometry::{ContactList, grid_pairs};
use colony_kernel::growth::GrowthLaw;
use colony_scenario::Scenario;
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
                Grain,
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
            _ => {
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
