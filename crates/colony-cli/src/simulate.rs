//! In-memory runs, dimension-erased, for figures and studies: no file is written.

use colony_ecs::{GrainState, RelaxationAudit, SeriesRow, Simulation};
use colony_kernel::geometry::packing_fraction;
use colony_kernel::{DVec2, DVec3, Vector};
use colony_scenario::Scenario;

use crate::CliError;

/// A tracked grain's columns, as plain vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackedRow {
    /// Radius.
    pub radius: f64,
    /// Position.
    pub position: Vec<f64>,
    /// Induced (relaxation) velocity.
    pub induced_velocity: Vec<f64>,
}

/// One logged step, as plain vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Time.
    pub time: f64,
    /// Grains present.
    pub grains: usize,
    /// Total mass.
    pub mass: f64,
    /// Centre of mass.
    pub com: Vec<f64>,
    /// Total momentum.
    pub momentum: Vec<f64>,
    /// Largest overlap.
    pub max_overlap: f64,
    /// Relaxation sweeps that step.
    pub iterations: u32,
    /// Tracked grains.
    pub tracked: Vec<TrackedRow>,
}

/// A whole run, as plain vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// Logged rows, from step 0.
    pub rows: Vec<Row>,
    /// Final grains: position, radius, generation.
    pub grains: Vec<(Vec<f64>, f64, u32)>,
    /// The failure, if the run stopped early.
    pub failure: Option<String>,
    /// Sweeps over the whole run.
    pub total_iterations: u64,
    /// With [`simulate_audited`]: the largest distance of a grain from the step's
    /// least-displacement answer, over the steps.
    pub least_displacement_distance: Option<f64>,
    /// Wall time the audit took (0 without it).
    pub audit_seconds: f64,
    /// Packing fraction of the final grains ([`colony_kernel::geometry::packing_fraction`]).
    pub packing_fraction: f64,
}

fn row<V: Vector>(r: &SeriesRow<V>) -> Row {
    Row {
        time: r.time,
        grains: r.stats.grains,
        mass: r.stats.mass,
        com: r.stats.centre_of_mass.to_vec(),
        momentum: r.stats.momentum.to_vec(),
        max_overlap: r.stats.max_overlap,
        iterations: r.iterations,
        tracked: r
            .tracked
            .iter()
            .map(|g| TrackedRow {
                radius: g.radius,
                position: g.position.to_vec(),
                induced_velocity: g.induced_velocity.to_vec(),
            })
            .collect(),
    }
}

fn simulate_in<V: Vector>(
    scenario: &Scenario,
    audit: Option<RelaxationAudit>,
) -> Result<Trace, CliError> {
    let mut sim = Simulation::<V>::new(scenario).map_err(|e| CliError::Input(e.to_string()))?;
    if let Some(audit) = audit {
        sim.enable_relaxation_audit(audit);
    }
    let cancel = crate::run::interrupt_token();
    sim.set_cancel(cancel);
    let mut rows: Vec<Row> = sim.drain_series().iter().map(row).collect();
    let mut failure = None;
    while !sim.is_finished() {
        let step = sim.step();
        if cancel.requested() {
            return Err(CliError::Interrupted(format!(
                "{}: interrupted at step {}",
                scenario.name(),
                sim.clock().step
            )));
        }
        if let Err(f) = step {
            failure = Some(f.to_string());
            break;
        }
        rows.extend(sim.drain_series().iter().map(row));
    }
    let grains: Vec<GrainState<V>> = if failure.is_some() {
        sim.last_good_grains()
    } else {
        sim.grains()
    };
    let x: Vec<V> = grains.iter().map(|g| g.position).collect();
    let r: Vec<f64> = grains.iter().map(|g| g.radius).collect();
    Ok(Trace {
        packing_fraction: packing_fraction(&x, &r),
        // A reference that did not converge makes the distance meaningless: NaN, not a number.
        least_displacement_distance: sim.relaxation_audit().map(|a| {
            if a.unconverged > 0 {
                f64::NAN
            } else {
                a.max_distance
            }
        }),
        audit_seconds: sim.relaxation_audit().map_or(0.0, |a| a.seconds),
        rows,
        grains: grains
            .iter()
            .map(|g| (g.position.to_vec(), g.radius, g.generation))
            .collect(),
        failure,
        total_iterations: sim.relaxation_stats().total_iterations,
    })
}

/// Runs a validated scenario to its end in memory.
///
/// # Errors
/// [`CliError::Input`] if the scenario cannot be set up; [`CliError::Interrupted`] once SIGINT
/// or SIGTERM has arrived (polled by the relaxation every iteration, and between steps).
pub fn simulate(scenario: &Scenario) -> Result<Trace, CliError> {
    match scenario.dimension {
        2 => simulate_in::<DVec2>(scenario, None),
        _ => simulate_in::<DVec3>(scenario, None),
    }
}

/// As [`simulate`], with the [`colony_ecs::RelaxationAudit`] on: every step's relaxation is also
/// done by `mprgp` from scratch to `tolerance`, and the trace reports the largest distance.
///
/// # Errors
/// [`CliError::Input`] if the scenario cannot be set up.
pub fn simulate_audited(scenario: &Scenario, tolerance: f64) -> Result<Trace, CliError> {
    let audit = Some(RelaxationAudit::new(tolerance));
    match scenario.dimension {
        2 => simulate_in::<DVec2>(scenario, audit),
        _ => simulate_in::<DVec3>(scenario, audit),
    }
}

/// Least-squares slope of `ln e` against `ln h`: the observed order of convergence.
#[must_use]
pub fn fitted_order(points: &[(f64, f64)]) -> f64 {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|(h, e)| *h > 0.0 && *e > 0.0)
        .map(|(h, e)| (h.ln(), e.ln()))
        .collect();
    let n = logs.len() as f64;
    let mx = logs.iter().map(|p| p.0).sum::<f64>() / n;
    // The slope Σ (x − x̄)(y − ȳ) / Σ (x − x̄)², where Σ (x − x̄) = 0 drops ȳ.
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * p.1).sum();
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// A quantity's limit as `dt → 0`, extrapolated from its values at three step sizes in a
/// constant ratio (Richardson; Roache's grid-convergence procedure).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extrapolation {
    /// The observed order `p` of `v(dt) = v₀ + C dt^p`.
    pub order: f64,
    /// The extrapolated `v₀`.
    pub limit: f64,
    /// The value at the smallest step, `v(h)`.
    pub finest: f64,
}

/// Fits `v(dt) = v₀ + C dt^p` through the three smallest step sizes of `points` (`(dt, v)`),
/// which must shrink by one constant ratio: `p = ln(d₁ / d₂) / ln r` from the differences
/// `d₁ = v(r² h) − v(r h)` and `d₂ = v(r h) − v(h)`, and `v₀ = v(h) − d₂ / (rᵖ − 1)`.
///
/// `None` with fewer than three points, a ratio that is not constant, or differences that do
/// not shrink with one sign (the values are not converging monotonically, so no order is
/// observed).
#[must_use]
pub fn richardson(points: &[(f64, f64)]) -> Option<Extrapolation> {
    let mut p: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(h, v)| *h > 0.0 && v.is_finite())
        .collect();
    if p.len() < 3 {
        return None;
    }
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    let [(h, v), (h1, v1), (h2, v2)] = [p[0], p[1], p[2]];
    let r = h1 / h;
    if r <= 1.0 || ((h2 / h1) - r).abs() > 1e-9 * r {
        return None;
    }
    let (d1, d2) = (v2 - v1, v1 - v);
    if d1 == 0.0 || d2 == 0.0 || d1.signum() != d2.signum() || d2.abs() >= d1.abs() {
        return None;
    }
    let order = (d1 / d2).ln() / r.ln();
    Some(Extrapolation {
        order,
        limit: v - d2 / (r.powf(order) - 1.0),
        finest: v,
    })
}

#[cfg(test)]
mod tests {
    use super::{Extrapolation, fitted_order, richardson, simulate_in};
    use colony_ecs::RelaxationAudit;
    use colony_kernel::DVec2;
    use colony_scenario::Scenario;

    #[test]
    fn a_reference_that_stops_short_leaves_no_distance() {
        // The paper's bud, five steps of its growth: each step opens an overlap, so a reference
        // with no sweeps to spend stops short every step, and its distance means nothing.
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/paper_two_grains.json"
        );
        let mut scenario = Scenario::load(std::path::Path::new(path)).unwrap();
        (scenario.time.dt, scenario.time.t_start, scenario.time.t_end) = (0.05, 0.5, 0.75);
        let audited = |max_iterations| {
            let audit = RelaxationAudit {
                max_iterations,
                ..RelaxationAudit::new(1e-12)
            };
            let trace = simulate_in::<DVec2>(&scenario, Some(audit)).unwrap();
            assert_eq!(trace.failure, None);
            trace.least_displacement_distance.unwrap()
        };
        let full = audited(RelaxationAudit::REFERENCE_BUDGET);
        assert!((0.0..1e-9).contains(&full), "distance {full}");
        assert!(audited(0).is_nan());
    }

    #[test]
    fn fitted_order_recovers_a_power_law() {
        let pts: Vec<(f64, f64)> = [1e-1, 1e-2, 1e-3]
            .iter()
            .map(|&h: &f64| (h, 3.0 * h * h))
            .collect();
        assert!((fitted_order(&pts) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn fitted_order_leaves_out_points_with_no_logarithm() {
        // An error of exactly zero (a step that lands on the answer) and a step of zero have no
        // logarithm; either would make the slope infinite or NaN.
        let mut pts: Vec<(f64, f64)> = [1e-1, 1e-2, 1e-3]
            .iter()
            .map(|&h: &f64| (h, 3.0 * h * h))
            .collect();
        pts.extend([(0.05, 0.0), (0.0, 1.0), (-0.1, 1.0), (0.2, -1.0)]);
        assert!((fitted_order(&pts) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn richardson_recovers_the_order_and_limit_of_a_power_law() {
        // A quantity rising to 0.86 like dt^0.6, sampled at four halvings (the coarsest is
        // not used).
        let pts: Vec<(f64, f64)> = [0.25, 0.125, 0.0625, 0.03125]
            .iter()
            .map(|&h: &f64| (h, 0.86 - 0.3 * h.powf(0.6)))
            .collect();
        let Some(Extrapolation {
            order,
            limit,
            finest,
        }) = richardson(&pts)
        else {
            panic!("no extrapolation");
        };
        assert!((order - 0.6).abs() < 1e-9, "order {order}");
        assert!((limit - 0.86).abs() < 1e-12, "limit {limit}");
        assert_eq!(finest, pts[3].1);
    }

    #[test]
    fn richardson_takes_a_ratio_constant_to_a_billionth_of_itself() {
        let law = |h: f64| 0.86 - 0.3 * h.powf(0.6);
        // h₂ / h₁ = 2 + 1e-9 is off the ratio h₁ / h = 2 by half a billionth of it, so
        // accepted; 2 + 1e-8, off by 5e-9 of it, is not.
        let near = 0.4 + 2e-10;
        let pts = [(0.1, law(0.1)), (0.2, law(0.2)), (near, law(near))];
        assert!(richardson(&pts).is_some());
        let far = 0.4 + 2e-9;
        let pts = [(0.1, law(0.1)), (0.2, law(0.2)), (far, law(far))];
        assert_eq!(richardson(&pts), None);
    }

    #[test]
    fn richardson_declines_what_it_cannot_extrapolate() {
        let law = |h: f64| 1.0 + h;
        // Two points; a ratio that changes; differences that grow; differences of both signs.
        assert_eq!(richardson(&[(0.1, law(0.1)), (0.2, law(0.2))]), None);
        assert_eq!(
            richardson(&[(0.1, law(0.1)), (0.2, law(0.2)), (0.3, law(0.3))]),
            None
        );
        assert_eq!(richardson(&[(0.1, 1.0), (0.2, 1.1), (0.4, 1.15)]), None);
        assert_eq!(richardson(&[(0.1, 1.0), (0.2, 1.1), (0.4, 1.0)]), None);
        // Differences that stay the same, exactly (order 0: no limit), and one of zero.
        assert_eq!(richardson(&[(0.1, 1.0), (0.2, 1.5), (0.4, 2.0)]), None);
        assert_eq!(richardson(&[(0.1, 1.0), (0.2, 1.0), (0.4, 1.1)]), None);
        // Three values at one step size: no ratio, though the differences shrink.
        assert_eq!(richardson(&[(0.1, 1.0), (0.1, 1.1), (0.1, 1.3)]), None);
    }

    #[test]
    fn richardson_leaves_out_points_it_cannot_use() {
        let law = |h: f64| 0.86 - 0.3 * h.powf(0.6);
        let mut pts: Vec<(f64, f64)> = [0.125, 0.0625, 0.03125]
            .iter()
            .map(|&h| (h, law(h)))
            .collect();
        let clean = richardson(&pts).expect("a power law extrapolates");
        // A step of zero and a value that is not finite (a run that failed) are not samples.
        pts.extend([(0.0, 0.5), (-0.01, 0.5), (0.015625, f64::NAN)]);
        assert_eq!(richardson(&pts), Some(clean));
    }
}
