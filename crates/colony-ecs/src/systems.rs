//! The systems of a step. Each gathers what one kernel needs (in [`GrainTable`] order, or in
//! [`KernelOrder`] for the kernels that take the contact list), calls that kernel, and scatters
//! the result back; none holds numerical logic of its own.

use bevy_ecs::prelude::*;
use colony_kernel::budding::{BudState, adjacent_angle, bud_direction, bud_time};
use colony_kernel::cancel::Cancel;
use colony_kernel::geometry::{ContactList, grid_pairs_until, max_overlap, spatial_order};
use colony_kernel::growth::{GrowthLaw, GrowthLayer};
use colony_kernel::{Vector, ball_mass, mass_and_centre};
use colony_scenario::MassWeighting;

use colony_kernel::relaxation::{Method, RelaxParams, Relaxer, mass_weighted_rms_distance};

use crate::components::*;
use crate::resources::*;

/// Snapshot of the state at the start of the step: what `last_good.json` is made of when the
/// step fails, and what [`Simulation::step`](crate::Simulation::step) restores when the step is
/// cancelled. Grain columns are copied every step; the candidate list's build state and the
/// kernel order only when the step replaces them.
#[derive(Resource, Debug)]
pub struct StepSnapshot<V: Vector> {
    /// Positions at the start of the step, in table order.
    pub positions: Vec<V>,
    /// Velocities at the start of the step, in table order.
    pub velocities: Vec<V>,
    /// `(radius, mass, relaxation mass)` of each growing grain at the start of the step (table
    /// index, sizes), only if [`record_sizes`](Self::record_sizes): on a simulation's first
    /// step, whose sizes came from its scenario or checkpoint. Every later step starts from the
    /// sizes [`grow_grains`] gave ([`grown_sizes`] of the laws the snapshot keeps), and the
    /// sizes of grains that do not grow never change.
    pub sizes: Vec<(usize, [f64; 3])>,
    /// Whether this step records [`sizes`](Self::sizes) (set by the simulation each step).
    pub record_sizes: bool,
    /// Budding records this step changed, as they were (table index, record).
    pub budding: Vec<(usize, Budding<V>)>,
    /// Growth laws this step changed, as they were (table index, law).
    pub growth: Vec<(usize, GrowthLaw)>,
    /// The grid's build state before the step's first rebuild, if it rebuilt.
    pub contact_build: Option<ContactBuild<V>>,
    /// The kernel order before the step's first re-sort, if it re-sorted.
    pub order: Option<Vec<u32>>,
    /// A rebuild of the candidate list this step was cancelled: the list is not this step's,
    /// and the relaxation must not run on it.
    pub detection_cancelled: bool,
}

impl<V: Vector> Default for StepSnapshot<V> {
    fn default() -> Self {
        Self {
            positions: Vec::new(),
            velocities: Vec::new(),
            sizes: Vec::new(),
            record_sizes: true,
            budding: Vec::new(),
            growth: Vec::new(),
            contact_build: None,
            order: None,
            detection_cancelled: false,
        }
    }
}

/// Advances [`Clock`] by one step and snapshots the state the step starts from.
pub fn advance_clock<V: Vector>(
    params: Res<TimeParams>,
    mut clock: ResMut<Clock>,
    table: Res<GrainTable>,
    mut snapshot: ResMut<StepSnapshot<V>>,
    grains: Query<(
        &Position<V>,
        Option<&Velocity<V>>,
        Has<Growth>,
        &Radius,
        &Mass,
        &RelaxationMass,
    )>,
) {
    clock.previous = clock.time;
    clock.step += 1;
    clock.time = params.time_at(clock.step);
    let snapshot = &mut *snapshot;
    snapshot.positions.clear();
    snapshot.velocities.clear();
    snapshot.sizes.clear();
    snapshot.budding.clear();
    snapshot.growth.clear();
    snapshot.contact_build = None;
    snapshot.order = None;
    snapshot.detection_cancelled = false;
    for (k, &e) in table.entities.iter().enumerate() {
        let (x, v, grows, r, m, w) = grains.get(e).expect("table entities are grains");
        snapshot.positions.push(x.0);
        // Grains carry a velocity only in scenes that integrate one.
        if let Some(v) = v {
            snapshot.velocities.push(v.0);
        }
        if snapshot.record_sizes && grows {
            snapshot.sizes.push((k, [r.0, m.0, w.0]));
        }
    }
}

/// Spawns the buds due by the step's end: on each due mother's surface, radius 0, growing by the
/// daughter law, in the direction its pattern gives. Spawns go through `Commands` (applied before
/// the growth stage) and are appended to [`GrainTable`] with increasing ids.
#[expect(
    clippy::too_many_arguments,
    reason = "a system names each resource it touches"
)]
pub fn bud_grains<V: Vector>(
    mut commands: Commands,
    clock: Res<Clock>,
    params: Res<BuddingParams>,
    plan: Res<crate::schedule::PlanParams>,
    mut table: ResMut<GrainTable>,
    mut next_id: ResMut<NextGrainId>,
    mut snapshot: ResMut<StepSnapshot<V>>,
    mut grains: Query<(&GrainId, &Position<V>, &Radius, &Lineage, &mut Budding<V>)>,
) {
    let t = clock.time;
    let adjacent = adjacent_angle(params.daughter_max_radius, params.daughter_max_radius);
    let mothers = table.entities.len();
    for k in 0..mothers {
        if table.entities.len() as u64 >= params.max_grains {
            break;
        }
        let e = table.entities[k];
        let Ok((id, x, r, lineage, mut budding)) = grains.get_mut(e) else {
            continue;
        };
        if budding.next_time > t {
            continue;
        }
        snapshot.budding.push((k, *budding));
        let maturity =
            budding.next_time - bud_time(0.0, params.delay, params.period, budding.state.buds);
        while budding.next_time <= t && (table.entities.len() as u64) < params.max_grains {
            let dir: V = bud_direction(params.pattern, &budding.state, params.seed, id.0, adjacent);
            let bud_id = next_id.0;
            next_id.0 += 1;
            let law = GrowthLaw {
                birth_time: t,
                mature_time: params.daughter_mature_time,
                initial_radius: 0.0,
                max_radius: params.daughter_max_radius,
            };
            let mut bud = commands.spawn((
                GrainId(bud_id),
                Lineage::new(Some(id.0), lineage.generation() + 1, Some(t)),
                Position(x.0 + dir * r.0),
                InducedVelocity(V::ZERO),
                Radius(0.0),
                Mass(0.0),
                RelaxationMass(0.0),
                Growth(law),
                Budding {
                    state: BudState::new(Some(dir)),
                    next_time: bud_time(law.maturity_time(), params.delay, params.period, 0),
                },
            ));
            // A scene with a force integrates, so its grains carry a velocity too.
            if plan.forces {
                bud.insert((Velocity(V::ZERO), Force(V::ZERO)));
            } else if plan.velocities {
                bud.insert(Velocity(V::ZERO));
            }
            table.entities.push(bud.id());
            budding.state.buds += 1;
            budding.state.last_site = Some(dir);
            budding.next_time = bud_time(maturity, params.delay, params.period, budding.state.buds);
        }
    }
}

/// Nutrient limitation: a growing grain farther than the growth layer from the colony's edge
/// (its own boundary, on the grid of [`GrowthLayer::deep`]) pauses — its growth law and its bud
/// schedule are delayed by the step. It runs before [`bud_grains`], on the state the step
/// starts from, so a grain deep in the colony does not bud on the step its bud falls due, and a
/// bud is not paused on the step it is born (it has not yet grown).
pub fn limit_growth<V: Vector>(
    clock: Res<Clock>,
    params: Res<NutrientParams>,
    table: Res<GrainTable>,
    mut snapshot: ResMut<StepSnapshot<V>>,
    mut grains: Query<(
        &Position<V>,
        &Radius,
        Option<&mut Growth>,
        Option<&mut Budding<V>>,
    )>,
) {
    let dt = clock.dt();
    let (positions, radii): (Vec<V>, Vec<f64>) = table
        .entities
        .iter()
        .map(|&e| {
            let (x, r, ..) = grains.get(e).expect("table entities are grains");
            (x.0, r.0)
        })
        .unzip();
    let layer = GrowthLayer {
        thickness: params.growth_layer,
    };
    let deep = layer.deep(&positions, &radii);
    for ((k, &e), deep) in table.entities.iter().enumerate().zip(deep) {
        let (_, _, growth, budding) = grains.get_mut(e).expect("table entities are grains");
        if !deep {
            continue;
        }
        if let Some(mut g) = growth
            && clock.previous < g.0.maturity_time()
        {
            snapshot.growth.push((k, g.0));
            g.0.birth_time += dt;
        }
        if let Some(mut b) = budding {
            snapshot.budding.push((k, *b));
            b.next_time += dt;
        }
    }
}

/// Sets every growing grain's radius, mass and relaxation mass from its growth law at the
/// step's end (and, for midpoint weighting, at its middle).
pub fn grow_grains<V: Vector>(
    clock: Res<Clock>,
    material: Res<MaterialParams>,
    mut grains: Query<(&Growth, &mut Radius, &mut Mass, &mut RelaxationMass)>,
) {
    for (growth, mut radius, mut mass, mut weight) in &mut grains {
        [radius.0, mass.0, weight.0] = grown_sizes::<V>(&growth.0, &clock, &material);
    }
}

/// A growing grain's radius, mass and relaxation mass at the end of the step `clock` ends, by
/// its law `law`: what [`grow_grains`] writes, and what a cancelled step restores.
#[must_use]
pub fn grown_sizes<V: Vector>(
    law: &GrowthLaw,
    clock: &Clock,
    material: &MaterialParams,
) -> [f64; 3] {
    let radius = law.radius_at(clock.time);
    let mass = ball_mass::<V>(radius, material.density);
    let weight = match material.weighting {
        MassWeighting::EndOfStep => mass,
        MassWeighting::Midpoint => ball_mass::<V>(
            law.radius_at(0.5 * (clock.previous + clock.time)),
            material.density,
        ),
    };
    [radius, mass, weight]
}

/// Contact candidates: all pairs (rebuilt only when the grain count changes), or the grid's pairs
/// within the skin, rebuilt when [`ContactBuild::stale`] says a contact might be missing. A grid
/// rebuild here also re-sorts the [`KernelOrder`] along a Z-order curve (cells of one largest
/// diameter) and carries the relaxer's warm start over to the new indices.
#[expect(
    clippy::too_many_arguments,
    reason = "a system names each resource it touches"
)]
pub fn detect_contacts<V: Vector>(
    params: Res<ContactParams>,
    table: Res<GrainTable>,
    mut contacts: ResMut<Contacts>,
    mut build: ResMut<ContactBuild<V>>,
    mut order: ResMut<KernelOrder>,
    mut buffers: ResMut<KernelBuffers<V>>,
    mut snapshot: ResMut<StepSnapshot<V>>,
    relaxation: Option<Res<RelaxationParams>>,
    grains: Query<(&Position<V>, &Radius)>,
) {
    let n = table.entities.len();
    if !params.grid {
        if contacts.0.grains() != n {
            contacts.0 = ContactList::all_pairs(n);
        }
        return;
    }
    let b = &mut *buffers;
    let current = order.0.len() == n || (order.0.is_empty() && build.positions.len() == n);
    // Table-order positions and radii for the new order: from the kernel-order gather if the
    // old order is current (it is a permutation then), else gathered afresh.
    let (x, r) = if current {
        b.positions.clear();
        b.radii.clear();
        for e in order.entities(&table) {
            let (x, r) = grains.get(e).expect("table entities are grains");
            b.positions.push(x.0);
            b.radii.push(r.0);
        }
        if !build.stale(&b.positions, &b.radii, params.skin()) && contacts.0.grains() == n {
            return;
        }
        let (mut x, mut r) = (vec![V::ZERO; n], vec![0.0; n]);
        for k in 0..n {
            let t = if order.0.is_empty() {
                k
            } else {
                order.0[k] as usize
            };
            x[t] = b.positions[k];
            r[t] = b.radii[k];
        }
        (x, r)
    } else {
        table
            .entities
            .iter()
            .map(|&e| {
                let (x, r) = grains.get(e).expect("table entities are grains");
                (x.0, r.0)
            })
            .unzip()
    };
    let sorted = spatial_order(&x, 2.0 * params.largest_radius.max(f64::MIN_POSITIVE));
    b.positions.clear();
    b.radii.clear();
    b.positions.extend(sorted.iter().map(|&t| x[t as usize]));
    b.radii.extend(sorted.iter().map(|&t| r[t as usize]));
    // The relaxer's warm start follows its grains: old kernel index → table index → new one.
    let mut new_index = vec![0u32; n];
    for (k, &t) in sorted.iter().enumerate() {
        new_index[t as usize] = k as u32;
    }
    let old = std::mem::replace(&mut order.0, sorted);
    if !old.is_empty() {
        new_index = old.iter().map(|&t| new_index[t as usize]).collect();
    }
    snapshot.order.get_or_insert(old);
    b.relaxer.renumber(&new_index);
    rebuild(
        &params,
        &mut contacts,
        &mut build,
        &mut snapshot,
        &b.positions,
        &b.radii,
        relaxation.map_or(Cancel::NEVER, |r| r.0.cancel),
    );
}

/// Rebuilds the grid's candidate list if it may miss a contact, or if `forced` (a `Fire`
/// relaxation stopped at the list's allowance); returns whether it did. The step's first
/// rebuild keeps the build state it replaces in `snapshot`; a rebuild stopped by `cancel`
/// changes nothing but [`StepSnapshot::detection_cancelled`].
#[expect(
    clippy::too_many_arguments,
    reason = "the list, its build state and the step's record, passed through"
)]
pub fn rebuild_if_stale<V: Vector>(
    params: &ContactParams,
    contacts: &mut Contacts,
    build: &mut ContactBuild<V>,
    snapshot: &mut StepSnapshot<V>,
    positions: &[V],
    radii: &[f64],
    forced: bool,
    cancel: Cancel,
) -> bool {
    if !forced
        && !build.stale(positions, radii, params.skin())
        && contacts.0.grains() == positions.len()
    {
        return false;
    }
    rebuild(params, contacts, build, snapshot, positions, radii, cancel)
}

/// The grid's candidate list for these positions and radii, and the build state it is checked
/// against; the step's first rebuild moves the state it replaces into `snapshot`. Returns
/// false, changing nothing but [`StepSnapshot::detection_cancelled`], if `cancel` stopped it.
fn rebuild<V: Vector>(
    params: &ContactParams,
    contacts: &mut Contacts,
    build: &mut ContactBuild<V>,
    snapshot: &mut StepSnapshot<V>,
    positions: &[V],
    radii: &[f64],
    cancel: Cancel,
) -> bool {
    let Some(pairs) = grid_pairs_until(positions, radii, params.skin(), cancel) else {
        snapshot.detection_cancelled = true;
        return false;
    };
    contacts.0 = ContactList::new(positions.len(), pairs);
    if snapshot.contact_build.is_none() {
        snapshot.contact_build = Some(ContactBuild {
            positions: std::mem::take(&mut build.positions),
            radii: std::mem::take(&mut build.radii),
            rebuilds: build.rebuilds,
        });
    }
    build.positions.clear();
    build.positions.extend_from_slice(positions);
    build.radii.clear();
    build.radii.extend_from_slice(radii);
    build.rebuilds += 1;
    true
}

/// The implicit step: relaxes every overlap to tolerance. Positions and induced velocities are
/// written back only if it converged; otherwise [`RelaxationStats::converged`] is false and the
/// integration and logging stages do not run. A relaxation stopped by its cancellation token
/// sets [`RelaxationStats::cancelled`] too.
#[expect(
    clippy::too_many_arguments,
    reason = "a system names each resource it touches"
)]
pub fn relax_overlaps<V: Vector>(
    clock: Res<Clock>,
    params: Res<RelaxationParams>,
    contact_params: Res<ContactParams>,
    table: Res<GrainTable>,
    mut contacts: ResMut<Contacts>,
    mut build: ResMut<ContactBuild<V>>,
    mut snapshot: ResMut<StepSnapshot<V>>,
    order: Res<KernelOrder>,
    mut buffers: ResMut<KernelBuffers<V>>,
    mut stats: ResMut<RelaxationStats>,
    audit: Option<ResMut<RelaxationAudit>>,
    ids: Query<&GrainId>,
    mut grains: Query<(
        &mut Position<V>,
        &Radius,
        &RelaxationMass,
        &mut InducedVelocity<V>,
    )>,
) {
    if snapshot.detection_cancelled {
        stats.converged = false;
        stats.cancelled = true;
        return;
    }
    let b = &mut *buffers;
    b.positions.clear();
    b.radii.clear();
    b.masses.clear();
    for e in order.entities(&table) {
        let (x, r, m, _) = grains.get(e).expect("table entities are grains");
        b.positions.push(x.0);
        b.radii.push(r.0);
        b.masses.push(m.0);
    }
    b.displacements.clear();
    b.displacements.resize(b.positions.len(), V::ZERO);
    let start = audit.is_some().then(|| b.positions.clone());
    // `Fire` stops where a grain could meet one outside the candidate list.
    let skin = contact_params.skin();
    let travel = |build: &ContactBuild<V>, x: &[V], r: &[f64]| {
        if contact_params.grid {
            build.allowance(x, r, skin)
        } else {
            f64::INFINITY
        }
    };
    let first = RelaxParams {
        travel: travel(&build, &b.positions, &b.radii),
        ..params.0
    };
    let mut report = b.relaxer.relax(
        &mut b.positions,
        &mut b.displacements,
        &b.radii,
        &b.masses,
        &contacts.0,
        &first,
    );
    // Grains that moved far enough to meet a grain outside the candidate list (or, for `Fire`,
    // reached the list's allowance): rebuild and go on relaxing (the sweep cap counts over the
    // whole step).
    while contact_params.grid
        && !params.0.cancel.requested()
        && rebuild_if_stale(
            &contact_params,
            &mut contacts,
            &mut build,
            &mut snapshot,
            &b.positions,
            &b.radii,
            report.outran,
            params.0.cancel,
        )
    {
        let left = params.0.max_iterations.saturating_sub(report.iterations);
        let done = report.iterations;
        let more = RelaxParams {
            max_iterations: left,
            travel: travel(&build, &b.positions, &b.radii),
            ..params.0
        };
        // The dual methods keep the step's separations so far for the next step's warm start.
        report = b.relaxer.relax_continued(
            &mut b.positions,
            &mut b.displacements,
            &b.radii,
            &b.masses,
            &contacts.0,
            &more,
        );
        report.iterations += done;
        if left == 0 {
            break;
        }
    }
    // A relaxation stopped short, or one whose list could not be rebuilt where it had to be.
    let cancelled =
        (!report.converged || snapshot.detection_cancelled) && params.0.cancel.requested();
    if let (Some(mut audit), Some(mut x), false) = (audit, start, cancelled) {
        let clock = std::time::Instant::now();
        let mut d = vec![V::ZERO; x.len()];
        let reference = RelaxParams {
            tolerance: audit.tolerance,
            max_iterations: audit.max_iterations,
            method: Method::Mprgp,
            warm_start: 0.0,
            ..params.0
        };
        let r = Relaxer::new().relax(&mut x, &mut d, &b.radii, &b.masses, &contacts.0, &reference);
        let far = mass_weighted_rms_distance(&b.masses, &x, &b.positions);
        audit.max_distance = audit.max_distance.max(far);
        audit.steps += 1;
        audit.unconverged += u64::from(!r.converged);
        audit.seconds += clock.elapsed().as_secs_f64();
    }
    stats.iterations = report.iterations;
    stats.total_iterations += u64::from(report.iterations);
    stats.max_overlap = report.max_overlap;
    stats.converged = report.converged;
    stats.cancelled = cancelled;
    stats.worst_pair = report.worst_pair.map(|[i, j]| {
        let id = |k: u32| {
            ids.get(order.entity(&table, k as usize))
                .map_or(u64::MAX, |g| g.0)
        };
        [id(i), id(j)]
    });
    if !report.converged {
        return;
    }
    let inv_dt = 1.0 / clock.dt();
    for (k, e) in order.entities(&table).enumerate() {
        let (mut x, _, _, mut u) = grains.get_mut(e).expect("table entities are grains");
        x.0 = b.positions[k];
        u.0 = b.displacements[k] * inv_dt;
    }
}

/// Sub-steps are sized to a fifth of the critical step: stable, and accurate to a few per cent in
/// energy over a bounce.
pub const SUBSTEP_FRACTION: f64 = 0.2;

/// The explicit step with the linear spring-dashpot (and the medium's drag): checks the step
/// against the explicit stability limit of the contacts, sub-steps if the scene allows it, then
/// integrates by symplectic Euler and writes positions, velocities and [`Force`] back. Beyond the
/// limit without sub-steps it writes nothing and records the failure in [`IntegrationStats`].
#[expect(
    clippy::too_many_arguments,
    reason = "a system names each resource it touches"
)]
pub fn integrate_contacts<V: Vector>(
    clock: Res<Clock>,
    params: Res<ContactForceParams>,
    medium: Option<Res<MediumParams>>,
    table: Res<GrainTable>,
    contacts: Res<Contacts>,
    order: Res<KernelOrder>,
    mut buffers: ResMut<KernelBuffers<V>>,
    mut stats: ResMut<IntegrationStats>,
    ids: Query<&GrainId>,
    mut grains: Query<(
        &mut Position<V>,
        &mut Velocity<V>,
        &Radius,
        &Mass,
        &mut Force<V>,
    )>,
) {
    let b = &mut *buffers;
    b.positions.clear();
    b.velocities.clear();
    b.radii.clear();
    b.masses.clear();
    for e in order.entities(&table) {
        let (x, v, r, m, _) = grains.get(e).expect("table entities are grains");
        b.positions.push(x.0);
        b.velocities.push(v.0);
        b.radii.push(r.0);
        b.masses.push(m.0);
    }
    let dt = clock.dt();
    let law = params.law;
    stats.substeps = 1;
    stats.unstable = None;
    if let Some((critical, [i, j])) =
        law.critical_step(&b.positions, &b.radii, &b.masses, &contacts.0)
        && dt > critical
    {
        let needed = (dt / (SUBSTEP_FRACTION * critical)).ceil();
        let id = |k: u32| {
            ids.get(order.entity(&table, k as usize))
                .map_or(u64::MAX, |g| g.0)
        };
        if !params.substep || needed > colony_kernel::forces::MAX_SUBSTEPS as f64 {
            stats.unstable = Some((critical, [id(i), id(j)], params.substep));
            return;
        }
        stats.substeps = needed as u64;
    }
    b.forces.clear();
    b.forces.resize(b.positions.len(), V::ZERO);
    law.integrate(
        &mut b.positions,
        &mut b.velocities,
        &b.radii,
        &b.masses,
        &contacts.0,
        medium.map_or(0.0, |m| m.drag),
        dt,
        stats.substeps,
        &mut b.pair_forces,
        &mut b.forces,
    );
    stats.total_substeps += stats.substeps;
    for (k, e) in order.entities(&table).enumerate() {
        let (mut x, mut v, _, _, mut f) = grains.get_mut(e).expect("table entities are grains");
        x.0 = b.positions[k];
        v.0 = b.velocities[k];
        f.0 = b.forces[k];
    }
}

/// Free flight `x ← x + dt v` for scenes with initial velocities and no force.
pub fn drift_grains<V: Vector>(
    clock: Res<Clock>,
    mut grains: Query<(&mut Position<V>, &Velocity<V>)>,
) {
    let dt = clock.dt();
    for (mut x, v) in &mut grains {
        x.0 += v.0 * dt;
    }
}

/// Computes the invariants ([`StepStats`]) and, on logging steps, appends a [`SeriesRow`].
#[expect(
    clippy::too_many_arguments,
    reason = "a system names each resource it touches"
)]
pub fn record_stats<V: Vector>(
    clock: Res<Clock>,
    time: Res<TimeParams>,
    log: Res<LogParams>,
    table: Res<GrainTable>,
    contacts: Res<Contacts>,
    order: Res<KernelOrder>,
    relaxation: Res<RelaxationStats>,
    mut buffers: ResMut<KernelBuffers<V>>,
    mut stats: ResMut<StepStats<V>>,
    mut series: ResMut<SeriesBuffer<V>>,
    grains: StatsQuery<V>,
) {
    *stats = measure_stats(&table, &contacts, &order, &mut buffers, &grains);
    if clock.step.is_multiple_of(log.every) || clock.step >= time.steps {
        let tracked = table
            .entities
            .iter()
            .take(log.tracked_grains)
            .map(|&e| {
                let (x, v, u, r, _, _) = grains.get(e).expect("table entities are grains");
                TrackedGrain {
                    radius: r.0,
                    position: x.0,
                    induced_velocity: u.0,
                    velocity: v.map_or(V::ZERO, |v| v.0),
                }
            })
            .collect();
        series.rows.push(SeriesRow {
            step: clock.step,
            time: clock.time,
            stats: *stats,
            iterations: relaxation.iterations,
            tracked,
        });
    }
}

/// What [`measure_stats`] reads of each grain.
pub type StatsQuery<'w, 's, V> = Query<
    'w,
    's,
    (
        &'static Position<V>,
        Option<&'static Velocity<V>>,
        &'static InducedVelocity<V>,
        &'static Radius,
        &'static Mass,
        &'static RelaxationMass,
    ),
>;

/// The invariants of the current state (sums in table order; the overlap over the contact list,
/// in kernel order).
pub fn measure_stats<V: Vector>(
    table: &GrainTable,
    contacts: &Contacts,
    order: &KernelOrder,
    buffers: &mut KernelBuffers<V>,
    grains: &StatsQuery<V>,
) -> StepStats<V> {
    let b = buffers;
    b.positions.clear();
    b.radii.clear();
    let grain = |e| grains.get(e).expect("table entities are grains");
    let (mass, centre) = mass_and_centre(table.entities.iter().map(|&e| {
        let (x, _, _, _, m, _) = grain(e);
        (x.0, m.0)
    }));
    let momentum = table.entities.iter().fold(V::ZERO, |p, &e| {
        let (_, v, u, _, m, w) = grain(e);
        p + (v.map_or(V::ZERO, |v| v.0) * m.0 + u.0 * w.0)
    });
    for e in order.entities(table) {
        let (x, _, _, r, _, _) = grains.get(e).expect("table entities are grains");
        b.positions.push(x.0);
        b.radii.push(r.0);
    }
    let (max_overlap, _) = max_overlap(&b.positions, &b.radii, &contacts.0.pairs);
    StepStats {
        grains: table.entities.len(),
        mass,
        centre_of_mass: centre.unwrap_or(V::ZERO),
        momentum,
        max_overlap,
    }
}

/// Run condition of the integration and logging stages: the relaxation reached tolerance.
#[must_use]
pub fn relaxation_converged(stats: Res<RelaxationStats>) -> bool {
    stats.converged
}

/// Run condition of the logging stage: the explicit step was within its stability limit.
#[must_use]
pub fn integration_stable(stats: Option<Res<IntegrationStats>>) -> bool {
    stats.is_none_or(|s| s.unstable.is_none())
}
