//! Colonies: grain counts against the budding schedule, bud-site patterns, invariants after every
//! step, grid against all pairs, and determinism.

mod common;

use colony::cli::simulate::simulate;
use colony::ecs::{
    Budding, ContactBuild, Contacts, GrainState, GrainTable, RelaxationAudit, Simulation,
    StepFailure,
};
use colony::kernel::{DVec2, DVec3, Vector};
use colony::scenario::{BudPattern, Detection, Scenario, Solver};
use common::scenario;

/// The number of grains at each step, computed from the budding rules alone: a grain mature at
/// `m` is due at `m + delay + k·period`; a bud is born at the first step time reaching that, and
/// is mature `mature_time` after its birth.
fn expected_counts(s: &Scenario) -> Vec<usize> {
    let b = s.budding.as_ref().unwrap();
    let dt = s.time.dt;
    let steps = s.steps();
    // Each grain: (maturity, buds so far).
    let mut grains: Vec<(f64, u32)> = s.grains.iter().map(|_| (s.time.t_start, 0)).collect();
    let mut counts = vec![grains.len()];
    for k in 1..=steps {
        let t = (s.time.t_start + k as f64 * dt).min(s.time.t_end);
        let mut born = Vec::new();
        for g in grains.iter_mut() {
            while g.0 + b.delay + f64::from(g.1) * b.period <= t {
                g.1 += 1;
                born.push((t + b.daughter.mature_time, 0));
            }
        }
        grains.extend(born);
        counts.push(grains.len());
    }
    counts
}

#[test]
fn grain_counts_follow_the_budding_schedule() {
    let s = scenario("colony_small_2d.json");
    let trace = simulate(&s).unwrap();
    assert_eq!(trace.failure, None);
    let expected = expected_counts(&s);
    assert_eq!(trace.rows.len(), expected.len());
    for (row, &n) in trace.rows.iter().zip(&expected) {
        assert_eq!(row.grains, n, "t = {}", row.time);
    }
    assert_eq!(*expected.last().unwrap(), 64, "six doublings");
}

#[test]
fn max_grains_caps_budding_and_the_run_goes_on() {
    let mut s = scenario("colony_small_2d.json");
    s.budding.as_mut().unwrap().max_grains = Some(20);
    let trace = simulate(&s).unwrap();
    assert_eq!(trace.failure, None);
    assert_eq!(trace.rows.last().unwrap().grains, 20);
    assert_eq!(trace.rows.last().unwrap().time, s.time.t_end);
    // Steps of two periods: each mother buds twice a step, and the cap falls between a
    // mother's buds (3 grains after the first step, 9 due after the second).
    s.time.dt = 2.0;
    s.time.t_end = 6.0;
    s.budding.as_mut().unwrap().max_grains = Some(6);
    let trace = simulate(&s).unwrap();
    assert_eq!(trace.failure, None);
    let counts: Vec<_> = trace.rows.iter().map(|r| r.grains).collect();
    assert_eq!(counts, [1, 3, 6, 6]);
}

#[test]
fn no_overlap_above_tolerance_after_any_step_and_momentum_conserved() {
    for (file, dim) in [("colony_small_2d.json", 2), ("colony_small_2d.json", 3)] {
        let mut s = scenario(file);
        if dim == 3 {
            s.dimension = 3;
            s.grains[0].position = vec![0.0, 0.0, 0.0];
            s.time.t_end = 4.5;
        }
        let tol = s.relaxation.as_ref().unwrap().tolerance;
        let trace = simulate(&s).unwrap();
        assert_eq!(trace.failure, None, "{dim}-D");
        for row in &trace.rows {
            assert!(
                row.max_overlap <= tol,
                "{dim}-D t = {}: overlap {}",
                row.time,
                row.max_overlap
            );
            let p = row.momentum.iter().map(|c| c * c).sum::<f64>().sqrt();
            assert!(
                p <= 1e-12 * row.mass.max(1.0),
                "{dim}-D t = {}: momentum {p}",
                row.time
            );
        }
    }
}

#[test]
fn grid_and_all_pairs_give_the_same_colony() {
    // With the Jacobi solver a candidate that does not overlap contributes an exact zero, so a
    // grid that finds every contact gives the all-pairs colony. Not to the bit: the grid's
    // kernel order is sorted in space (`KernelOrder`), so each grain sums its pairs' moves in
    // another order than all pairs does, which changes the last bits (about 1e-14 here). A
    // contact the grid missed would move grains by the tolerance (5e-7) or more.
    let mut s = scenario("colony_small_2d.json");
    s.relaxation.as_mut().unwrap().solver = Solver::Jacobi;
    s.relaxation.as_mut().unwrap().max_iterations = 200_000;
    s.time.t_end = 4.5;
    let run = |detection| {
        let mut s = s.clone();
        s.contacts.detection = detection;
        let mut sim = Simulation::<DVec2>::new(&s).unwrap();
        while !sim.is_finished() {
            sim.step().unwrap();
        }
        let pairs = sim.world().resource::<Contacts>().0.pairs.len();
        (sim.grains(), pairs)
    };
    let ((grid, grid_pairs), (all, all_pairs)) = (run(Detection::Grid), run(Detection::AllPairs));
    assert!(grid.len() > 16);
    assert_eq!(grid.len(), all.len());
    // Each scene builds the list it asked for: every pair, or the grid's few a grain.
    let n = all.len();
    assert_eq!(all_pairs, n * (n - 1) / 2);
    assert!(
        grid_pairs < all_pairs / 2,
        "{grid_pairs} candidates for {n} grains"
    );
    for (g, a) in grid.iter().zip(&all) {
        assert_eq!(
            (g.id, g.parent, g.generation, g.birth_time, g.radius, g.mass),
            (a.id, a.parent, a.generation, a.birth_time, a.radius, a.mass)
        );
        assert!(
            (g.position - a.position).length() < 1e-10,
            "grain {}: {:?} against {:?}",
            g.id,
            g.position,
            a.position
        );
    }
}

/// Bud directions of the founder, from buds that never grow (so never move): each sits exactly
/// at the founder's surface in its bud direction.
fn founder_bud_sites<V: Vector>(pattern: BudPattern) -> Vec<V> {
    let text = format!(
        r#"{{ "dimension": {d}, "time": {{ "dt": 0.25, "t_end": 6.0 }}, "seed": 3,
             "grains": [ {{ "position": {p}, "radius": 1.0 }} ],
             "budding": {{ "period": 1.0, "pattern": "{pat}",
                          "daughter": {{ "mature_time": 1000.0, "max_radius": 1.0 }} }} }}"#,
        d = V::DIM,
        p = if V::DIM == 2 { "[0, 0]" } else { "[0, 0, 0]" },
        pat = serde_json::to_value(pattern).unwrap().as_str().unwrap(),
    );
    let s = Scenario::from_json(&text, "sites.json").unwrap();
    let mut sim = Simulation::<V>::new(&s).unwrap();
    while !sim.is_finished() {
        sim.step().unwrap();
    }
    let grains = sim.grains();
    let (founder, radius) = (grains[0].position, grains[0].radius);
    let buds: Vec<_> = grains
        .iter()
        .filter(|g| g.parent == Some(grains[0].id))
        .collect();
    // Each bud was born on the surface in the direction its own axis records.
    for g in &buds {
        let axis = g.bud_state.unwrap().axis.unwrap();
        assert!(
            (g.position - (founder + axis * radius)).length() < 1e-12,
            "bud {} at {:?}, its axis {axis:?}",
            g.id,
            g.position
        );
    }
    buds.iter()
        .map(|g| (g.position - founder).normalize_or_x())
        .collect()
}

#[test]
fn axial_buds_sit_next_to_the_previous_site() {
    for sites in [
        founder_bud_sites::<DVec2>(BudPattern::Axial)
            .iter()
            .map(|v| v.extend(0.0))
            .collect::<Vec<_>>(),
        founder_bud_sites::<DVec3>(BudPattern::Axial),
    ] {
        assert!(sites.len() >= 5);
        for w in sites.windows(2) {
            // Adjacent buds of equal size: 60 degrees apart.
            let angle = w[0].dot(w[1]).clamp(-1.0, 1.0).acos();
            assert!(
                (angle - std::f64::consts::FRAC_PI_3).abs() < 1e-6,
                "angle {angle}"
            );
        }
    }
}

#[test]
fn bipolar_buds_alternate_between_opposite_poles() {
    for sites in [
        founder_bud_sites::<DVec2>(BudPattern::Bipolar)
            .iter()
            .map(|v| v.extend(0.0))
            .collect::<Vec<_>>(),
        founder_bud_sites::<DVec3>(BudPattern::Bipolar),
    ] {
        assert!(sites.len() >= 5);
        for w in sites.windows(2) {
            assert!(
                w[0].dot(w[1]) < -0.85,
                "consecutive buds not at opposite poles: {w:?}"
            );
        }
        for w in sites.windows(3) {
            assert!(
                w[0].dot(w[2]) > 0.85,
                "every other bud at the same pole: {w:?}"
            );
        }
    }
}

#[test]
fn random_buds_spread_around_the_mother() {
    let sites = founder_bud_sites::<DVec2>(BudPattern::Random);
    let mean = sites.iter().fold(DVec2::ZERO, |a, &b| a + b) / sites.len() as f64;
    assert!(
        sites.len() >= 5 && mean.length() < 0.8,
        "mean direction {mean:?}"
    );
}

#[test]
fn lineage_is_kept() {
    let s = scenario("colony_small_2d.json");
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    while !sim.is_finished() {
        sim.step().unwrap();
    }
    let grains = sim.grains();
    let by_id: std::collections::HashMap<u64, _> = grains.iter().map(|g| (g.id, g)).collect();
    for g in &grains[1..] {
        let mother = by_id[&g.parent.expect("every bud has a mother")];
        assert_eq!(g.generation, mother.generation + 1);
        let born = g.birth_time.unwrap();
        assert!(mother.birth_time.is_none_or(|t| t < born));
        assert_eq!(g.growth.unwrap().birth_time, born);
    }
}

/// A checkpoint whose ids could overflow the next bud's (or repeat an id), or that moves a grain
/// in a scene without integration, is refused, not run.
#[test]
fn a_checkpoint_with_ids_past_the_next_bud_is_refused() {
    let s = scenario("colony_small_2d.json");
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    for _ in 0..20 {
        sim.step().unwrap();
    }
    let good = sim.checkpoint(&s, 0);
    assert!(Simulation::<DVec2>::resume(&good).is_ok());
    let mut bad = good.clone();
    bad.grains[1].id = u64::MAX;
    let Err(e) = Simulation::<DVec2>::resume(&bad) else {
        panic!("a grain id of 2^64 - 1 resumed");
    };
    assert!(e.to_string().contains("grains[1]"), "{e}");
    let mut bad = good.clone();
    bad.next_id = bad.grains.iter().map(|g| g.id).max().unwrap();
    assert!(Simulation::<DVec2>::resume(&bad).is_err());
    // A mother that is not among the grains (a scenario may name one) is no reason to refuse.
    let mut absent = good.clone();
    absent.grains[0].parent = Some(absent.next_id + 5);
    assert!(Simulation::<DVec2>::resume(&absent).is_ok());
    let mut bad = good.clone();
    bad.grains[0].parent = Some(1 << 60);
    assert!(Simulation::<DVec2>::resume(&bad).is_err());
    // The colony never integrates, so its grains carry no velocity to restore.
    let mut bad = good;
    bad.grains[1].velocity = vec![1.0, 0.0];
    let Err(e) = Simulation::<DVec2>::resume(&bad) else {
        panic!("a velocity resumed into a scene without integration");
    };
    assert!(e.to_string().contains("grains[1] has a velocity"), "{e}");
}

/// The nutrient layer (issue #3, item 5), checked step by step against the rule applied here to
/// the state each step starts from: each grain's depth from the kernel's grid (its own tests
/// check the depths against the geometry) and, for each grain deeper than the layer, its growth
/// law and its bud schedule delayed by the step, and no bud from it, even on the step its bud
/// falls due; every other grain's as the budding rules leave them, and every bud born in the
/// step unpaused.
#[test]
fn only_grains_within_the_growth_layer_of_the_edge_grow_and_bud() {
    use colony::ecs::{GrainId, Growth, Lineage, Position, Radius};
    use colony::kernel::growth::{GrowthLayer, depths};
    use colony::scenario::NutrientSpec;
    let mut s = scenario("colony_small_2d.json");
    let layer = 1.2;
    s.nutrients = Some(NutrientSpec {
        growth_layer: layer,
    });
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    let (mut paused, mut growing, mut born) = (0, 0, 0);
    while !sim.is_finished() {
        let w = sim.world();
        let before: Vec<_> = w
            .resource::<GrainTable>()
            .entities
            .iter()
            .map(|&e| {
                (
                    e,
                    w.get::<Position<DVec2>>(e).unwrap().0,
                    w.get::<Radius>(e).unwrap().0,
                    w.get::<Growth>(e).map(|g| g.0),
                    w.get::<Budding<DVec2>>(e).unwrap().next_time,
                    w.get::<GrainId>(e).unwrap().0,
                )
            })
            .collect();
        let (positions, radii): (Vec<DVec2>, Vec<f64>) = before.iter().map(|g| (g.1, g.2)).unzip();
        let depths = depths(
            &positions,
            &radii,
            GrowthLayer { thickness: layer }.cell(&radii),
        );
        let t0 = sim.clock().time;
        sim.step().unwrap();
        let (w, t1) = (sim.world(), sim.clock().time);
        let dt = t1 - t0;
        let table = &w.resource::<GrainTable>().entities;
        let mut deep_ids = Vec::new();
        for (&(e, _, _, law, next, id), &depth) in before.iter().zip(&depths.depth) {
            if (depth - layer).abs() < 1e-9 {
                continue;
            }
            let deep = depth > layer;
            let (law_after, next_after) = (
                w.get::<Growth>(e).map(|g| g.0),
                w.get::<Budding<DVec2>>(e).unwrap().next_time,
            );
            if let (Some(old), Some(new)) = (law, law_after) {
                let pauses = deep && t0 < old.maturity_time();
                let expected = if pauses {
                    old.birth_time + dt
                } else {
                    old.birth_time
                };
                assert_eq!(new.birth_time, expected, "t = {t1}, deep {deep}");
                if pauses {
                    paused += 1;
                } else if t0 < old.maturity_time() {
                    growing += 1;
                }
            }
            if deep {
                // Paused before the buds are spawned: a bud due this step waits too.
                assert_eq!(next_after, next + dt, "t = {t1}, grain {id} is deep");
                deep_ids.push(id);
            } else if next > t1 {
                assert_eq!(next_after, next, "t = {t1}, grain {id}");
            }
        }
        for &e in &table[before.len()..] {
            let parent = w.get::<Lineage>(e).unwrap().parent().unwrap();
            assert!(
                !deep_ids.contains(&parent),
                "t = {t1}: grain {parent}, deeper than the layer, budded"
            );
            // Born at the step's end, a bud has not grown yet, so nothing of it is paused.
            assert_eq!(w.get::<Growth>(e).unwrap().0.birth_time, t1);
            born += 1;
        }
    }
    assert!(born > 0);
    assert!(
        paused > 100 && growing > 100,
        "paused {paused}, growing {growing}"
    );
    // The limited colony is smaller than the free one (the budding rules alone, 64 grains).
    let limited = sim.grains().len();
    assert!(
        limited < *expected_counts(&s).last().unwrap(),
        "{limited} grains with the layer"
    );
}

/// A founder's budding record (buds so far, last site, own axis), as `final.json` writes it,
/// is what the simulation starts from: a colony continued from its `final.json` keeps its
/// axial and bipolar sites. The next bud is counted after the recorded one.
#[test]
fn a_founders_bud_record_is_read_from_the_scenario() {
    let text = r#"{ "dimension": 2, "seed": 7, "time": { "dt": 0.25, "t_end": 1.5 },
        "grains": [ { "position": [0.0, 0.0], "radius": 0.5,
                      "bud_state": { "buds": 1, "last_site": [0.0, 1.0], "axis": [1.0, 0.0] } } ],
        "budding": { "period": 1.0, "delay": 0.25, "pattern": "bipolar",
                     "daughter": { "mature_time": 0.75, "max_radius": 0.5 } },
        "relaxation": { "tolerance": 5e-7 } }"#;
    let s = Scenario::from_json(text, "recorded.json").unwrap();
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    let record = sim.grains()[0].bud_state.unwrap();
    assert_eq!(
        (record.buds, record.last_site, record.axis),
        (1, Some(DVec2::Y), Some(DVec2::X))
    );
    // Mature from the start, its second bud is due at delay + period = 1.25.
    while !sim.is_finished() {
        sim.step().unwrap();
    }
    let grains = sim.grains();
    assert_eq!(grains.len(), 2);
    assert_eq!(grains[1].birth_time, Some(1.25));
    assert_eq!(grains[0].bud_state.unwrap().buds, 2);
}

/// Seven founders in a hexagon under the small colony's budding rules: `centre` at the origin
/// and six grains of radius 0.5 around it at `spacing`, the `k`-th at `k · 60°` with the extra
/// fields `ring(k)` gives; `rest` holds the scene's other blocks (its time among them).
fn hexagon(centre: &str, spacing: f64, ring: impl Fn(u32) -> String, rest: &str) -> Scenario {
    let grains = std::iter::once(centre.to_string())
        .chain((0..6).map(|k| {
            let a = std::f64::consts::FRAC_PI_3 * f64::from(k);
            format!(
                r#"{{ "position": [{}, {}], "radius": 0.5{} }}"#,
                spacing * a.cos(),
                spacing * a.sin(),
                ring(k)
            )
        }))
        .collect::<Vec<_>>()
        .join(", ");
    let text = format!(
        r#"{{ "dimension": 2, "seed": 7, "grains": [ {grains} ],
        "budding": {{ "period": 1.0, "delay": 0.25, "pattern": "random",
                     "daughter": {{ "mature_time": 0.75, "max_radius": 0.5 }} }}, {rest} }}"#
    );
    Scenario::from_json(&text, "hexagon.json").unwrap()
}

/// A simulation resumed from a checkpoint reports the checkpoint's invariants and grains before
/// it takes a step (a summary written then, or after a first step that fails, reports them).
#[test]
fn a_resumed_colony_reports_the_checkpoints_state_before_its_first_step() {
    let s = scenario("colony_small_2d.json");
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    for _ in 0..200 {
        sim.step().unwrap();
    }
    let resumed = Simulation::<DVec2>::resume(&sim.checkpoint(&s, 0)).unwrap();
    assert_eq!(
        (resumed.clock().step, resumed.clock().time),
        (sim.clock().step, sim.clock().time)
    );
    assert_eq!(resumed.grains(), sim.grains());
    assert_eq!(resumed.stats(), sim.stats());
}

/// When a step fails, the last good state is each grain as the step found it, though the step
/// had already paused some grains (the growth layer), budded others and spawned their buds.
/// Seven founders in an overlapping hexagon, each with its own budding record; the centre is
/// still growing and deeper than the layer, the grain at 0° is due at the step's end; the
/// spring is far too stiff for the step, so the explicit step fails after the budding.
#[test]
fn a_failed_step_restores_every_grains_own_budding_record_and_growth_law() {
    let centre = r#"{ "position": [0.0, 0.0], "radius": 0.5,
        "growth": { "birth_time": -0.5, "mature_time": 1.0, "initial_radius": 0.25, "max_radius": 0.75 },
        "bud_state": { "buds": 0, "last_site": [0.0, 1.0] } }"#;
    let s = hexagon(
        centre,
        0.99,
        |k| {
            format!(
                r#", "bud_state": {{ "buds": {} }}"#,
                if k == 0 { 0 } else { k + 1 }
            )
        },
        r#""time": { "dt": 0.25, "t_end": 0.5 },
        "contact_force": { "model": "spring_dashpot", "stiffness": 1e6, "damping": 0.0 },
        "nutrients": { "growth_layer": 0.6 }"#,
    );
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    let before = sim.grains();
    let failure = sim.step().unwrap_err();
    assert!(
        matches!(failure, StepFailure::Unstable { step: 1, .. }),
        "{failure}"
    );
    // The step did pause the centre and bud the grain at 0° before it failed.
    let after = sim.grains();
    assert_eq!(after.len(), 8);
    assert_ne!(after[0].growth, before[0].growth);
    assert_eq!(after[1].bud_state.unwrap().buds, 1);
    assert_eq!(sim.last_good_grains(), before);
}

/// A grain deep in the colony on the step its bud falls due does not bud: the layer is judged
/// before the buds are spawned. Seven founders in a hexagon, mature from the start and due at
/// 0.25 (the delay), stepped once to it: each of the six outer grains, its centre about a
/// radius (0.5) from the edge, buds; the centre grain, walled in by the ring, waits a step.
#[test]
fn a_grain_deeper_than_the_layer_does_not_bud_on_its_due_step() {
    let s = hexagon(
        r#"{ "position": [0.0, 0.0], "radius": 0.5 }"#,
        1.0,
        |_| String::new(),
        r#""time": { "dt": 0.25, "t_end": 0.25 }, "relaxation": { "tolerance": 5e-7 },
        "nutrients": { "growth_layer": 0.6 }"#,
    );
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    let due = |sim: &Simulation<DVec2>| {
        let w = sim.world();
        let centre = w.resource::<GrainTable>().entities[0];
        w.get::<Budding<DVec2>>(centre).unwrap().next_time
    };
    assert_eq!(due(&sim), 0.25);
    sim.step().unwrap();
    let grains = sim.grains();
    let mothers: Vec<u64> = grains.iter().filter_map(|g| g.parent).collect();
    assert_eq!(mothers, [1, 2, 3, 4, 5, 6], "the buds' mothers");
    assert_eq!(due(&sim), 0.25 + s.time.dt);
    assert_eq!(grains[0].bud_state.unwrap().buds, 0);
}

/// A lone founder of radius 0 lies on the colony's edge and grows (and its centre stays within
/// a layer wider than its radius): a point has no depth.
#[test]
fn a_massless_founder_grows_under_the_growth_layer() {
    let text = r#"{ "dimension": 2, "time": { "dt": 0.25, "t_end": 1.0 },
        "grains": [ { "position": [3.0, 4.0], "radius": 0.0,
                      "growth": { "mature_time": 1.0, "max_radius": 0.5 } } ],
        "nutrients": { "growth_layer": 1.0 } }"#;
    let s = Scenario::from_json(text, "massless.json").unwrap();
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    while !sim.is_finished() {
        sim.step().unwrap();
    }
    let founder = &sim.grains()[0];
    assert_eq!(founder.growth.unwrap().birth_time, 0.0);
    assert_eq!(founder.radius, 0.5);
}

/// What one step of a scene did: its result, the grains after it, the grid's builds so far
/// and the step's relaxation iterations.
struct OneStep {
    result: Result<(), StepFailure>,
    grains: Vec<GrainState<DVec2>>,
    builds: u64,
    iterations: u32,
}

fn step_once(s: &Scenario) -> OneStep {
    let mut sim = Simulation::<DVec2>::new(s).unwrap();
    let result = sim.step();
    OneStep {
        result,
        grains: sim.grains(),
        builds: sim.world().resource::<ContactBuild<DVec2>>().rebuilds,
        iterations: sim.relaxation_stats().iterations,
    }
}

#[test]
fn fire_stops_at_the_next_grain_instead_of_passing_through_it() {
    // A small grain deep inside a big one is pushed 0.59 along +x; a second small grain sits
    // across its path, 0.3 apart, beyond the 0.25 skin, so the pair is not a candidate at the
    // start. `fire` stops once a grain has used up the list's allowance and the list is rebuilt,
    // so the pair takes part before the grains meet: the second grain is pushed ahead. Without
    // the allowance the first grain would cross the other's centre before the rebuild that ends
    // the step, and the rebuilt pair would push it out on the far side.
    let text = r#"{ "dimension": 2, "time": { "dt": 1.0, "t_end": 1.0 },
        "grains": [ { "position": [0.0, 0.0], "radius": 1.0 },
                    { "position": [0.5, 0.0], "radius": 0.1 },
                    { "position": [1.0, 0.0], "radius": 0.1 } ],
        "relaxation": { "solver": "fire", "tolerance": 1e-6 },
        "contacts": { "detection": "grid", "skin": 0.25 } }"#;
    let s = Scenario::from_json(text, "tunnel.json").unwrap();
    let run = step_once(&s);
    run.result.unwrap();
    assert!(run.builds >= 2, "{} builds", run.builds);
    let g = &run.grains;
    let x = |k: usize| g[k].position.x;
    assert!(
        x(0) < x(1) && x(1) < x(2),
        "order along x: {:?}",
        [x(0), x(1), x(2)]
    );
    for (i, j) in [(0, 1), (1, 2), (0, 2)] {
        let gap = (g[i].position - g[j].position).length() - g[i].radius - g[j].radius;
        assert!(gap >= -1e-6, "grains {i} and {j} overlap by {}", -gap);
    }
}

#[test]
fn the_sweep_cap_counts_over_the_whole_step_rebuilds_included() {
    // The dense packing takes its `fire` relaxation over several candidate lists, rebuilt as
    // grains use up the skin, 125 iterations in all (tests/stress.rs). A cap below that stops
    // the step, however few of the iterations each list's call took.
    let mut s = Scenario::load(&common::repo("scenarios/stress/dense_packing.json")).unwrap();
    let free = step_once(&s);
    free.result.unwrap();
    assert!(free.builds >= 3, "{} builds", free.builds);
    let need = free.iterations;
    let cap = need - need / 4;
    s.relaxation.as_mut().unwrap().max_iterations = cap;
    match step_once(&s).result {
        Err(StepFailure::NotConverged { iterations, .. }) => {
            assert!(
                iterations <= cap,
                "{iterations} iterations against a cap of {cap}"
            );
        }
        other => panic!("with a cap of {cap} below the {need} needed: {other:?}"),
    }
}

#[test]
fn the_relaxation_audit_counts_every_step_and_times_itself() {
    // `pgs` lands off the least-displacement state in a growing colony (docs/accuracy.md),
    // `mprgp` within its tolerance of it; the audit measures by how much against `mprgp` solved
    // from scratch to a tighter tolerance, once a step, and keeps its own wall time apart so that
    // a study can leave it out of the run's.
    let audited = |solver| {
        let mut s = scenario("colony_small_2d.json");
        s.time.t_end = 3.0;
        s.relaxation.as_mut().unwrap().solver = solver;
        let mut sim = Simulation::<DVec2>::new(&s).unwrap();
        sim.enable_relaxation_audit(RelaxationAudit::new(1e-9));
        let clock = std::time::Instant::now();
        while !sim.is_finished() {
            sim.step().unwrap();
        }
        let wall = clock.elapsed().as_secs_f64();
        let audit = sim.relaxation_audit().unwrap();
        assert_eq!(audit.steps, s.steps(), "{solver:?}");
        assert_eq!(audit.unconverged, 0, "{solver:?}");
        assert!(
            audit.seconds > 0.0 && audit.seconds < wall,
            "{solver:?}: {} s of {wall} s",
            audit.seconds
        );
        audit.max_distance / s.relaxation.unwrap().tolerance
    };
    let (pgs, mprgp) = (audited(Solver::Pgs), audited(Solver::Mprgp));
    assert!(pgs > 10.0, "pgs: {pgs} tolerances from least displacement");
    assert!(
        mprgp < 20.0,
        "mprgp: {mprgp} tolerances from least displacement"
    );
}

#[test]
fn the_relaxation_audit_counts_the_references_that_stop_short() {
    // The paper's bud, five steps of its growth: every step opens an overlap, so a reference
    // with no sweeps to spend stops short on each, and one with the default budget on none.
    let mut s = Scenario::load(&common::repo("scenarios/paper_two_grains.json")).unwrap();
    (s.time.dt, s.time.t_start, s.time.t_end) = (0.05, 0.5, 0.75);
    let unconverged = |max_iterations| {
        let mut sim = Simulation::<DVec2>::new(&s).unwrap();
        sim.enable_relaxation_audit(RelaxationAudit {
            max_iterations,
            ..RelaxationAudit::new(1e-12)
        });
        while !sim.is_finished() {
            sim.step().unwrap();
        }
        let audit = sim.relaxation_audit().unwrap();
        assert_eq!(audit.steps, 5);
        audit.unconverged
    };
    assert_eq!(unconverged(RelaxationAudit::REFERENCE_BUDGET), 0);
    assert_eq!(unconverged(0), 5);
}

#[test]
fn a_scene_without_mass_reports_its_centre_of_mass_at_the_origin() {
    // A grain of radius 0 that never grows has no mass: no centre of mass is defined, and the
    // fallback `StepStats::centre_of_mass` documents, the origin, keeps the invariants finite.
    let text = r#"{ "dimension": 2, "time": { "dt": 0.5, "t_end": 1.0 },
        "grains": [ { "position": [3.0, 4.0], "radius": 0.0 } ] }"#;
    let s = Scenario::from_json(text, "massless.json").unwrap();
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    while !sim.is_finished() {
        sim.step().unwrap();
        let stats = sim.stats();
        assert_eq!((stats.grains, stats.mass), (1, 0.0));
        assert_eq!(stats.centre_of_mass, DVec2::ZERO);
    }
}

/// The shipped nutrient-limited colony grows as Pirt's colonies do (`docs/closed_form.md`): only
/// a rim of the layer's width grows, so its radius advances at a constant speed
/// `K = μ w` (`μ = ln 2` a unit of time, the budding's doubling rate; `w` the width of the
/// growing rim, between `L − r` and `L + r` plus the depth grid's margin `h(1 + √2)`), where a
/// free colony's radius would grow by `√2` a unit; and it stays round, where the edge measured
/// from a circle about the centre of mass (before session 26, with the `mprgp` solver) grew it
/// into two lobes whose tips lay 1.70 times as far out as the disc of the grains' area at
/// `t = 9`.
#[test]
fn a_nutrient_limited_colony_stays_round_and_its_rim_advances_at_pirts_speed() {
    let mut s = scenario("yeast_colony_2d_nutrients.json");
    s.time.t_end = 9.0;
    let layer = s.nutrients.as_ref().unwrap().growth_layer;
    let r = s.grains[0].radius;
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    // At each whole time: the radius of the disc of the grains' own area, and the edge (the
    // farthest grain surface from the centre of mass).
    let mut shape = Vec::new();
    while !sim.is_finished() {
        sim.step().unwrap();
        let t = sim.clock().time;
        if t.fract() == 0.0 {
            let grains = sim.grains();
            let area: f64 = grains.iter().map(|g| g.radius * g.radius).sum();
            let mass: f64 = grains.iter().map(|g| g.mass).sum();
            let centre = grains
                .iter()
                .fold(DVec2::ZERO, |c, g| c + g.position * (g.mass / mass));
            let edge = grains
                .iter()
                .map(|g| (g.position - centre).length() + g.radius)
                .fold(0.0, f64::max);
            shape.push((t, grains.len(), area.sqrt(), edge));
        }
    }
    let (t, grains, disc, edge) = *shape.last().unwrap();
    assert_eq!(t, 9.0);
    assert!(
        grains < 1 << 9,
        "{grains} grains: the layer held nothing back"
    );
    assert!(edge < 1.35 * disc, "edge {edge} against a disc of {disc}");
    // Once the colony is wider than the layer, the radius gains about the same each unit.
    let gains: Vec<f64> = shape.windows(2).map(|w| w[1].2 - w[0].2).collect();
    let late = &gains[gains.len() - 3..];
    let speed = std::f64::consts::LN_2;
    for pair in late.windows(2) {
        assert!(
            pair[1] < 1.15 * pair[0] && pair[1] > pair[0] / 1.15,
            "{shape:?}"
        );
    }
    let h = 0.5 * r;
    for &gain in late {
        assert!(
            gain > speed * (layer - r) && gain < speed * (layer + r + h * (1.0 + 2.0_f64.sqrt())),
            "gain {gain} a unit: {shape:?}"
        );
    }
}
