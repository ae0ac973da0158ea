//! The seed's two-grain case against the closed form (`docs/closed_form.md`): error bounds tied
//! to dt, the measured order of both mass weightings in 2-D and 3-D, momentum, overlap and the
//! growth law as invariants, and the spring-dashpot baseline's unphysical overlap.

mod common;

use colony::cli::simulate::{Trace, fitted_order, simulate};
use colony::ecs::{SUBSTEP_FRACTION, Simulation, StepFailure};
use colony::kernel::DVec2;
use colony::kernel::forces::MAX_SUBSTEPS;
use colony::scenario::{MassWeighting, Scenario};
use common::{scenario, variant};

/// Powers of two: exact step times, and every step boundary lands on the growth law's kinks.
const DTS: [f64; 6] = [
    1.0 / 32.0,
    1.0 / 64.0,
    1.0 / 128.0,
    1.0 / 256.0,
    1.0 / 512.0,
    1.0 / 1024.0,
];

fn run(s: &Scenario) -> Trace {
    let t = simulate(s).expect("sets up");
    assert_eq!(t.failure, None, "{} failed", s.name());
    t
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Final centre-of-mass error against the closed form.
fn com_error(s: &Scenario) -> f64 {
    let case = s.two_grain_case().expect("closed-form scene");
    let t = run(s);
    let last = t.rows.last().unwrap();
    dist(&last.com, &case.centre_of_mass_at(last.time))
}

#[test]
fn paper_scene_tracks_the_closed_form_within_its_first_order_bound() {
    // End-of-step weighting errs by -1/2 Rdot dt [w(R) - w(0)] <= 0.1 dt at every time
    // (Rdot = 0.4, w <= 1/2): check every logged step, both grains and the centre of mass.
    let s = scenario("paper_two_grains.json");
    let case = s.two_grain_case().unwrap();
    let dt = s.time.dt;
    let bound = 0.1 * dt * 1.02 + 1e-12;
    let t = run(&s);
    assert_eq!(t.rows.len(), 1001);
    for row in &t.rows {
        let (m, b) = case.positions_at(row.time);
        assert!(
            dist(&row.tracked[0].position, &m) <= bound,
            "mother at t = {}",
            row.time
        );
        assert!(
            dist(&row.tracked[1].position, &b) <= bound,
            "bud at t = {}",
            row.time
        );
        assert!(
            dist(&row.com, &case.centre_of_mass_at(row.time)) <= bound,
            "com at t = {}",
            row.time
        );
    }
    // And the bound is tight, not vacuous: the final error is the predicted 0.1 dt.
    let final_error = com_error(&s);
    assert!(
        (final_error / (0.1 * dt) - 1.0).abs() < 0.01,
        "error {final_error}"
    );
}

#[test]
fn the_papers_eight_percent_shift_is_the_exact_pi_over_four() {
    // The seed reports a centre-of-mass shift of "about 0.08" from r = 1 and calls it an error.
    // The closed form says it is pi a / 4 = 0.0785...: the bud's mass is created at the bud.
    let s = scenario("paper_two_grains.json");
    let com = run(&variant(&s, 1.0 / 1024.0, MassWeighting::Midpoint))
        .rows
        .last()
        .unwrap()
        .com[0];
    let exact = 1.0 + std::f64::consts::PI * 0.1 / 4.0;
    assert!((com - exact).abs() < 1e-7, "com {com}");
    assert!((com - 1.0 - 0.08).abs() < 0.002);
}

fn orders(file: &str) -> (f64, f64, Vec<(f64, f64)>, Vec<(f64, f64)>) {
    let s = scenario(file);
    let case = s.two_grain_case().unwrap();
    let mut e = Vec::new();
    let mut m = Vec::new();
    for &dt in &DTS {
        e.push((dt, com_error(&variant(&s, dt, MassWeighting::EndOfStep))));
        m.push((dt, com_error(&variant(&s, dt, MassWeighting::Midpoint))));
    }
    let (pe, pm) = (fitted_order(&e), fitted_order(&m));
    // The leading-term constants derived in docs/closed_form.md, at the finest step.
    let (dt, err_e) = *e.last().unwrap();
    let lead_e = case.reference.end_of_step_error_per_dt().abs() * dt;
    assert!(
        (err_e / lead_e - 1.0).abs() < 0.01,
        "{file}: end-of-step {err_e} vs {lead_e}"
    );
    let (dt, err_m) = *m.last().unwrap();
    let lead_m = case.reference.midpoint_error_per_dt2().abs() * dt * dt;
    assert!(
        (err_m / lead_m - 1.0).abs() < 0.01,
        "{file}: midpoint {err_m} vs {lead_m}"
    );
    (pe, pm, e, m)
}

#[test]
fn end_of_step_is_first_order_and_midpoint_second_order_in_2d() {
    let (pe, pm, _, _) = orders("paper_two_grains.json");
    assert!((pe - 1.0).abs() < 0.05, "end_of_step order {pe}");
    assert!((pm - 2.0).abs() < 0.05, "midpoint order {pm}");
}

#[test]
fn end_of_step_is_first_order_and_midpoint_second_order_in_3d() {
    let (pe, pm, _, _) = orders("paper_two_spheres_3d.json");
    assert!((pe - 1.0).abs() < 0.05, "end_of_step order {pe}");
    assert!((pm - 2.0).abs() < 0.05, "midpoint order {pm}");
}

#[test]
fn momentum_overlap_and_growth_law_hold_at_every_step() {
    for file in ["paper_two_grains.json", "paper_two_spheres_3d.json"] {
        let base = scenario(file);
        let law = base.grains[1].growth.as_ref().unwrap().law(0.0);
        let tol = base.relaxation.as_ref().unwrap().tolerance;
        for weighting in [MassWeighting::EndOfStep, MassWeighting::Midpoint] {
            for dt in [1e-2, 1e-3, 1e-5] {
                let t = run(&variant(&base, dt, weighting));
                for row in &t.rows {
                    let p = row.momentum.iter().map(|c| c * c).sum::<f64>().sqrt();
                    assert!(
                        p <= 1e-12,
                        "{file} {weighting:?} dt {dt}: momentum {p} at t {}",
                        row.time
                    );
                    assert!(
                        row.max_overlap <= tol,
                        "overlap {} at t {}",
                        row.max_overlap,
                        row.time
                    );
                    let r = row.tracked[1].radius;
                    assert!(r <= law.max_radius, "radius above max");
                    assert_eq!(r, law.radius_at(row.time), "radius off the growth law");
                }
            }
        }
    }
}

#[test]
fn every_solver_reproduces_the_seed_and_pgs_warm_starts_steady_growth() {
    use colony::scenario::Solver;
    let base = scenario("paper_two_grains.json");
    let mut finals = Vec::new();
    for solver in [
        Solver::Jacobi,
        Solver::JacobiAveraged,
        Solver::GaussSeidel,
        Solver::Pgs,
        Solver::Multilevel,
        Solver::Apgd,
        Solver::Mprgp,
        Solver::InteriorPoint,
        Solver::Fire,
    ] {
        let mut s = base.clone();
        s.relaxation.as_mut().unwrap().solver = solver;
        let t = run(&s);
        let sweeps = t.total_iterations;
        match solver {
            // A lone pair at factor 1: one sweep per growing step (250 of them), as in the seed.
            Solver::Jacobi | Solver::JacobiAveraged | Solver::GaussSeidel => {
                assert_eq!(sweeps, 250, "{solver:?}")
            }
            // The warm start predicts linear growth exactly: sweeps only where growth starts and
            // stops.
            // (Multilevel smooths the grains with pgs first, and a lone pair needs no more.)
            // Apgd's projected gradient steps are shorter than a pair projection (a fraction
            // 1/L of the gap): a few per growing step.
            Solver::Apgd => assert!(sweeps <= 5 * 250, "apgd took {sweeps} steps"),
            // Conjugate gradients solve a lone pair's linear problem in one step.
            Solver::Mprgp => assert!(sweeps <= 2 * 250, "mprgp took {sweeps} steps"),
            // A handful of interior steps (factorisations) per growing step.
            Solver::InteriorPoint => {
                assert!(
                    sweeps <= 10 * 250,
                    "interior_point took {sweeps} factorisations"
                )
            }
            // FIRE's first step is a fraction of a projection, and its motion takes a few
            // iterations to build up.
            Solver::Fire => assert!(sweeps <= 40 * 250, "fire took {sweeps} iterations"),
            Solver::Pgs | Solver::Multilevel => {
                assert!(sweeps <= 4, "{solver:?} took {sweeps} sweeps")
            }
        }
        finals.push(t.rows.last().unwrap().tracked[0].position[0]);
    }
    // Each stops once overlaps are under the tolerance (1e-10), so they agree to it; all but
    // FIRE, whose inertia carries the pair a little past contact.
    let fire = finals.pop().unwrap();
    assert!(
        finals.iter().all(|x| (x - finals[0]).abs() < 1e-10),
        "{finals:?}"
    );
    assert!(
        (fire - finals[0]).abs() < 1e-8,
        "fire {fire} against {finals:?}"
    );
}

#[test]
fn spring_dashpot_alone_leaves_the_unphysical_overlap() {
    // Fig. 1(c): the soft contact cannot keep up with growth; the overlap reaches most of the
    // bud's radius.
    let t = run(&scenario("paper_spring_dashpot.json"));
    let worst = t.rows.iter().map(|r| r.max_overlap).fold(0.0, f64::max);
    assert!(worst > 0.05, "largest overlap {worst}");
    // The stiff one keeps the overlap small but turns growth into real momentum: the bud
    // leaves at the growth rate and keeps going.
    let t = run(&scenario("paper_spring_dashpot_stiff.json"));
    let last = t.rows.last().unwrap();
    let apart =
        |r: &colony::cli::simulate::Row| dist(&r.tracked[1].position, &r.tracked[0].position);
    let gap = apart(last) - 0.2;
    assert!(gap > 0.05, "bud only {gap} away");
    // After maturity (t = 0.75) nothing acts on the pair: the two centres part at a steady
    // 0.40, the growth rate, as docs/paper_figures.md says (here over the last 0.2).
    let earlier = t
        .rows
        .iter()
        .rev()
        .find(|r| r.time <= last.time - 0.2 + 1e-9)
        .unwrap();
    let speed = (apart(last) - apart(earlier)) / (last.time - earlier.time);
    assert!((speed - 0.4).abs() < 0.005, "parting speed {speed}");
    let worst = t.rows.iter().map(|r| r.max_overlap).fold(0.0, f64::max);
    assert!(worst > 1e-3 && worst < 0.01, "stiff overlap {worst}");
}

#[test]
fn without_sub_steps_the_baseline_stops_at_the_stability_limit() {
    let mut s = scenario("paper_spring_dashpot.json");
    s.contact_force.as_mut().unwrap().substep = false;
    let t = simulate(&s).unwrap();
    let failure = t
        .failure
        .expect("dt = 1e-3 is beyond the limit of the newborn bud's contact");
    assert!(
        failure.contains("unstable explicit step at step 501"),
        "{failure}"
    );
    assert!(failure.contains("critical time step 1.00"), "{failure}");
}

#[test]
fn sub_steps_stop_at_their_cap_and_the_step_fails_untouched() {
    // `stiff_spring_substep.json` needs about 630 sub-steps at k = 1e9; at k = 1e15 the
    // critical step is 10^3 times shorter and a step would need some 6e5, past the cap of 1e5.
    let text = r#"{ "dimension": 2, "time": { "dt": 0.01, "t_end": 0.01 },
        "grains": [ { "position": [0.0, 0.0], "radius": 1.0 },
                    { "position": [1.9, 0.0], "radius": 1.0 } ],
        "contact_force": { "model": "spring_dashpot", "stiffness": 1e15, "damping": 0.0,
                           "substep": true } }"#;
    let s = Scenario::from_json(text, "capped.json").unwrap();
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    let before = sim.grains();
    match sim.step() {
        Err(StepFailure::Unstable {
            step,
            dt,
            critical,
            substep,
            ..
        }) => {
            assert_eq!((step, substep), (1, true));
            let needed = dt / (SUBSTEP_FRACTION * critical);
            assert!(needed > MAX_SUBSTEPS as f64, "{needed} sub-steps");
        }
        other => panic!("past the sub-step cap: {other:?}"),
    }
    assert_eq!(sim.last_good_grains(), before);
}

/// The sub-steps over a run, in closed form. The stiff bounce (k = 1e9, two unit discs of mass
/// π, so μ = π/2) is in contact during its first step only: its half period π √(μ/k) = 1.2e-4 is
/// a hundredth of dt, and the discs leave it apart. That step takes ⌈dt / (f · 2 √(μ/k))⌉
/// sub-steps (f = [`SUBSTEP_FRACTION`]) and each of the other 99 steps one. A run resumed from a
/// checkpoint halfway keeps the count.
#[test]
fn the_sub_step_count_is_the_bounces_closed_form_and_a_resume_keeps_it() {
    let s = scenario("stress/stiff_spring_substep.json");
    let force = s.contact_force.as_ref().unwrap();
    let mu = std::f64::consts::FRAC_PI_2;
    let first = (s.time.dt / (SUBSTEP_FRACTION * 2.0 * (mu / force.stiffness).sqrt())).ceil();
    let expected = first as u64 + s.steps() - 1;
    let total = |sim: &Simulation<DVec2>| sim.integration_stats().unwrap().total_substeps;
    let mut sim = Simulation::<DVec2>::new(&s).unwrap();
    for _ in 0..s.steps() / 2 {
        sim.step().unwrap();
    }
    let mut resumed = Simulation::<DVec2>::resume(&sim.checkpoint(&s, 0)).unwrap();
    for sim in [&mut sim, &mut resumed] {
        while !sim.is_finished() {
            sim.step().unwrap();
        }
    }
    assert_eq!(total(&sim), expected, "{first} sub-steps in the first step");
    assert_eq!(total(&resumed), expected);
    // A scene without a contact force integrates nothing and counts nothing.
    let paper = Simulation::<DVec2>::new(&scenario("paper_two_grains.json")).unwrap();
    assert!(paper.integration_stats().is_none());
}

#[test]
fn spring_dashpot_with_the_implicit_step_has_no_overlap() {
    // Fig. 1(d).
    let s = scenario("paper_spring_dashpot_relaxed.json");
    let tol = s.relaxation.as_ref().unwrap().tolerance;
    let t = run(&s);
    assert!(t.rows.iter().all(|r| r.max_overlap <= tol));
    let p = t
        .rows
        .iter()
        .map(|r| r.momentum[0].abs())
        .fold(0.0, f64::max);
    assert!(p <= 1e-12, "momentum {p}");
}

#[test]
fn spheres_push_the_mother_less_than_discs() {
    // The bud's share w = R^3/(a^3 + R^3) in 3-D is below R^2/(a^2 + R^2) in 2-D for R < a, so
    // the sphere mother moves less, by the amounts the two closed forms give.
    let final_mother = |file: &str| {
        let s = scenario(file);
        let case = s.two_grain_case().unwrap();
        let x = run(&s).rows.last().unwrap().tracked[0].position[0];
        (x, case.positions_at(s.time.t_end).0[0])
    };
    let (d2, e2) = final_mother("paper_two_grains.json");
    let (d3, e3) = final_mother("paper_two_spheres_3d.json");
    assert!(d3 > d2, "3-D mother {d3} should move less than 2-D {d2}");
    assert!((e2 - (0.9 + 0.1 * std::f64::consts::FRAC_PI_4)).abs() < 1e-15);
    assert!((d2 - e2).abs() < 1.1e-4 && (d3 - e3).abs() < 1.1e-4);
}

#[test]
fn each_steps_induced_velocity_is_its_pair_projection_over_dt() {
    // With end-of-step weighting a step that grows the bud from R₀ to R₁ (touching at R₀)
    // moves the mother by -w(R₁)(R₁ - R₀) and the bud by (1 - w(R₁))(R₁ - R₀) (seed Eqs. 9–11,
    // docs/closed_form.md), so the step's induced velocities are those moves over dt; the
    // tolerance left at either end of the step bounds the difference by 2 tol / dt.
    for file in ["paper_two_grains.json", "paper_two_spheres_3d.json"] {
        let s = scenario(file);
        let case = s.two_grain_case().unwrap();
        let (dt, tol) = (s.time.dt, s.relaxation.as_ref().unwrap().tolerance);
        let t = run(&s);
        let mut growing = 0;
        for pair in t.rows.windows(2) {
            let (before, after) = (&pair[0].tracked, &pair[1].tracked);
            let grown = after[case.bud].radius - before[case.bud].radius;
            growing += usize::from(grown > 0.0);
            let w = case.reference.bud_share(after[case.bud].radius);
            let along = |speed: f64| case.axis.iter().map(|a| a * speed).collect::<Vec<f64>>();
            let moves = [
                ("mother", case.mother, along(-w * grown / dt)),
                ("bud", case.bud, along((1.0 - w) * grown / dt)),
            ];
            for (name, k, want) in moves {
                let off = dist(&after[k].induced_velocity, &want);
                assert!(
                    off <= 2.0 * tol / dt,
                    "{file}: {name}'s induced velocity {:?} against {want:?} at t = {}",
                    after[k].induced_velocity,
                    pair[1].time
                );
            }
        }
        // The bud grows for a quarter of the run: 250 of its 1000 steps.
        assert_eq!(growing, 250, "{file}");
    }
}
