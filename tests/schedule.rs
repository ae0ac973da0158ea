//! Each scene gets only the systems it needs, and the integration stage is gated on the
//! relaxation's convergence.

mod common;

use colony::ecs::{Plan, Simulation, StepFailure, StepSystems};
use colony::kernel::DVec2;
use colony::scenario::{ALL_PAIRS_MAX, NutrientSpec, Scenario};
use common::scenario;

fn systems(plan: &Plan, stage: StepSystems) -> Vec<&'static str> {
    plan.stages()
        .into_iter()
        .find(|(s, _)| *s == stage)
        .unwrap()
        .1
}

#[test]
fn the_paper_scene_schedules_no_budding_no_force_and_no_integration() {
    let plan = Plan::for_scenario(&scenario("paper_two_grains.json"));
    assert!(systems(&plan, StepSystems::Bud).is_empty());
    assert_eq!(systems(&plan, StepSystems::Grow), ["grow_grains"]);
    assert_eq!(systems(&plan, StepSystems::Relax), ["relax_overlaps"]);
    assert!(systems(&plan, StepSystems::Integrate).is_empty());
    assert!(systems(&plan, StepSystems::DetectContacts)[0].contains("all pairs"));
}

#[test]
fn the_spring_dashpot_scene_schedules_forces_and_no_relaxation() {
    let plan = Plan::for_scenario(&scenario("paper_spring_dashpot.json"));
    assert!(systems(&plan, StepSystems::Relax).is_empty());
    assert_eq!(
        systems(&plan, StepSystems::Integrate),
        ["integrate_contacts (spring-dashpot, stability check)"]
    );
}

#[test]
fn integration_does_not_run_when_relaxation_fails() {
    // Velocities would move the grains if integration ran; the failing step must leave them.
    let mut s = scenario("paper_spring_dashpot_relaxed.json");
    let r = s.relaxation.as_mut().unwrap();
    r.max_iterations = 1;
    r.factor = 0.5;
    s.grains[0].velocity = Some(vec![1.0, 0.0]);
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    let mut failed = None;
    for _ in 0..s.steps() {
        let before = sim.grains();
        if let Err(f) = sim.step() {
            failed = Some((before, f));
            break;
        }
    }
    let (before, failure) =
        failed.expect("the bud's first growth step cannot converge in one half-sweep");
    let after = sim.grains();
    assert_eq!(
        before[0].position, after[0].position,
        "integration ran after a failed relaxation"
    );
    assert_eq!(before[0].velocity, after[0].velocity);
    let good = sim.last_good_grains();
    assert_eq!(good[0].position, before[0].position);
    assert_eq!(good[1].radius, before[1].radius);
    assert!(failure.to_string().contains("did not converge"));
}

#[test]
fn a_colony_scene_schedules_budding_and_the_grid() {
    let plan = Plan::for_scenario(&scenario("colony_small_2d.json"));
    assert_eq!(systems(&plan, StepSystems::Bud), ["bud_grains"]);
    assert!(systems(&plan, StepSystems::Limit).is_empty());
    let mut fed = scenario("colony_small_2d.json");
    fed.nutrients = Some(NutrientSpec { growth_layer: 1.0 });
    let fed = Plan::for_scenario(&fed);
    assert_eq!(systems(&fed, StepSystems::Limit), ["limit_growth"]);
    assert_eq!(systems(&fed, StepSystems::Grow), ["grow_grains"]);
    assert!(systems(&plan, StepSystems::DetectContacts)[0].contains("grid"));
    assert!(plan.components().contains(&"Budding"));
    assert!(plan.resources().contains(&"BuddingParams"));
    // Nothing integrates, so no grain carries a velocity (24 bytes a grain in the ECS).
    assert!(!plan.components().contains(&"Velocity"));
    let forced = Plan::for_scenario(&scenario("paper_spring_dashpot.json"));
    assert!(forced.components().contains(&"Velocity"));
    let paper = Plan::for_scenario(&scenario("paper_two_grains.json"));
    assert!(!paper.components().contains(&"Budding") && !paper.components().contains(&"Force"));
    assert!(!paper.resources().contains(&"ContactForceParams"));
}

/// A position that overflows is reported with its own grain, though the momentum stays finite
/// and the grain is not the first: grain 0 rests at the origin, and grain 1 (radius 1e-3, so
/// its first moment and momentum stay finite) drifts past the largest `f64` in the first step.
#[test]
fn an_overflowing_position_is_reported_with_its_own_grain() {
    let text = r#"{ "dimension": 2, "time": { "dt": 10.0, "t_end": 20.0 },
        "grains": [ { "position": [0.0, 0.0], "radius": 1.0 },
                    { "position": [1.7e308, 0.0], "radius": 0.001, "velocity": [1e307, 0.0] } ] }"#;
    let s = Scenario::from_json(text, "overflow.json").unwrap();
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    let before = sim.stats();
    match sim.step() {
        Err(StepFailure::NonFinite {
            step,
            grain,
            quantity,
            ..
        }) => assert_eq!((step, grain, quantity), (1, Some(1), "position")),
        other => panic!("an overflow: {other:?}"),
    }
    let g = &sim.grains()[1];
    assert!(g.position.x.is_infinite() && (g.velocity * g.mass).is_finite());
    assert_eq!(sim.stats(), before);
    assert_eq!(sim.last_good_grains()[1].position.x, 1.7e308);
}

/// A colony whose grains stay finite but whose first moment overflows in the sum is reported
/// as the colony's, with no grain named. Two grains of mass π start at 2e307 (the sum of their
/// mass × position, 1.26e308, is finite, as validation requires) and move at 2.5e307 (their
/// momentum 1.57e308): after one step each is at 4.5e307, and the sum, 2.8e308, overflows.
#[test]
fn an_overflowing_centre_of_mass_names_the_colony_not_a_grain() {
    let text = r#"{ "dimension": 2, "time": { "dt": 1.0, "t_end": 2.0 },
        "grains": [ { "position": [2e307, 0.0], "radius": 1.0, "velocity": [2.5e307, 0.0] },
                    { "position": [2e307, 1e300], "radius": 1.0, "velocity": [2.5e307, 0.0] } ] }"#;
    let s = Scenario::from_json(text, "far.json").unwrap();
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    let err = sim.step().unwrap_err();
    match &err {
        StepFailure::NonFinite {
            step,
            grain,
            quantity,
            ..
        } => assert_eq!((*step, *grain, *quantity), (1, None, "centre of mass")),
        other => panic!("an overflow: {other:?}"),
    }
    let message = err.to_string();
    assert!(
        message.starts_with("the colony's centre of mass overflows the range of f64 at step 1"),
        "{message}"
    );
    assert!(sim.grains().iter().all(|g| g.position.is_finite()));
}

/// `auto` detection without budding: all pairs up to [`ALL_PAIRS_MAX`] grains, the grid past it.
#[test]
fn auto_detection_builds_the_grid_only_past_the_all_pairs_limit() {
    let base = scenario("paper_two_grains.json");
    let detection = |n: usize| {
        let mut s = base.clone();
        s.grains = (0..n)
            .map(|k| {
                let mut g = base.grains[0].clone();
                g.position = vec![10.0 * k as f64, 0.0];
                g
            })
            .collect();
        Plan::for_scenario(&s).detection()
    };
    assert!(detection(ALL_PAIRS_MAX).starts_with("all pairs"));
    assert!(detection(ALL_PAIRS_MAX + 1).starts_with("uniform cell grid"));
}

#[test]
fn the_plan_lists_exactly_what_the_world_holds() {
    for file in [
        "paper_two_grains.json",
        "paper_spring_dashpot.json",
        "colony_small_2d.json",
    ] {
        let s = scenario(file);
        let plan = Plan::for_scenario(&s);
        let mut sim = Simulation::<DVec2>::new(&s).unwrap();
        // Step past the first buds, which carry the components a founder may lack.
        for _ in 0..100 {
            sim.step().unwrap();
        }
        let world = sim.world();
        // Every grain carries the plan's components but Growth, which only growing grains have.
        let table = world.resource::<colony::ecs::GrainTable>();
        let most = table
            .entities
            .iter()
            .map(|&e| world.inspect_entity(e).unwrap().count())
            .max()
            .unwrap();
        assert_eq!(most, plan.components().len(), "{file}: components");
        // Each of our resource types is in the world exactly when the plan lists it (bevy_ecs
        // keeps a few resources of its own besides).
        let present: Vec<_> = world
            .iter_resources()
            .filter_map(|(_, info, _)| info.type_id())
            .collect();
        let listed = plan.resource_types::<DVec2>();
        for (name, id) in Plan::all_resource_types::<DVec2>() {
            let wanted = listed.iter().any(|(_, t)| *t == id);
            assert_eq!(present.contains(&id), wanted, "{file}: resource {name}");
        }
    }
}

#[test]
fn a_scene_with_velocities_and_no_force_drifts_in_free_flight() {
    // Two grains apart, moving: no contact, so no relaxation moves them, and the drift is
    // x = x₀ + v t. Every value is dyadic, so each step's `x += v dt` is exact.
    let text = r#"{ "dimension": 2, "time": { "dt": 0.125, "t_end": 1.0 },
        "grains": [ { "position": [0.0, 0.0], "radius": 0.5, "velocity": [1.0, 0.5] },
                    { "position": [-8.0, 4.0], "radius": 0.25, "velocity": [-0.25, 2.0] } ] }"#;
    let s = Scenario::from_json(text, "drift.json").unwrap();
    let plan = Plan::for_scenario(&s);
    assert_eq!(systems(&plan, StepSystems::Integrate), ["drift_grains"]);
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    let start = sim.grains();
    let momentum = start
        .iter()
        .fold(DVec2::ZERO, |p, g| p + g.velocity * g.mass);
    assert!(momentum.x != 0.0 && momentum.y != 0.0);
    while !sim.is_finished() {
        sim.step().unwrap();
        let t = sim.clock().time;
        for (g, g0) in sim.grains().iter().zip(&start) {
            assert_eq!(
                g.position,
                g0.position + g0.velocity * t,
                "grain {} at t = {t}",
                g.id
            );
            assert_eq!(g.velocity, g0.velocity);
        }
        assert!(
            (sim.stats().momentum - momentum).length() <= 1e-15 * momentum.length(),
            "momentum {} against {momentum}",
            sim.stats().momentum
        );
    }
    assert_eq!(sim.clock().step, 8);
}
