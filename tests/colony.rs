//! Colonies: grain counts against the budding schedule, bud-site patterns, invariants after every
//! step, grid against all pairs, and determinism.

mod common;

use colony::cli::simulate::simulate;
use colony::ecs::Simulation;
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
        sim.grains()
    };
    let (grid, all) = (run(Detection::Grid), run(Detection::AllPairs));
    assert!(grid.len() > 16);
    assert_eq!(grid.len(), all.len());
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
    let founder = grains[0].position;
    grains
        .iter()
        .filter(|g| g.parent == Some(grains[0].id))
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
