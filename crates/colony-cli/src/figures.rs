//! `colony figures`: the seed paper's Figs. 1, 3 and 4 regenerated from our runs, with the
//! closed form drawn beside the numerical curves (with `fig4.csv`, the numbers of Fig. 4's
//! sweep over the time step), and the convergence study of the two mass weightings
//! (`convergence.csv`, `convergence.png`).

use std::fmt::Write as _;
use std::path::Path;

use colony_scenario::{MassWeighting, Num, Scenario, Solver, TwoGrainCase};
use plotters::prelude::*;

use crate::CliError;
use crate::output::write_atomic;
use crate::plot::{
    self, Curve, Disc, Legend, Mark, PALETTE, Panel, draw_discs, draw_panel, generation_color,
};
use crate::simulate::{Trace, fitted_order, simulate};

fn load(dir: &Path, file: &str) -> Result<Scenario, CliError> {
    Scenario::load(&dir.join(file)).map_err(|e| CliError::Input(e.to_string()))
}

fn run(s: &Scenario) -> Result<Trace, CliError> {
    let trace = simulate(s)?;
    match &trace.failure {
        Some(f) => Err(CliError::Physical(format!("{}: {f}", s.name()))),
        None => Ok(trace),
    }
}

fn case(s: &Scenario) -> Result<TwoGrainCase, CliError> {
    s.two_grain_case()
        .ok_or_else(|| CliError::Input(format!("{}: not a two-grain closed-form scene", s.name())))
}

fn without_relaxation(s: &Scenario) -> Scenario {
    let mut s = s.clone();
    s.relaxation = None;
    s
}

/// Every `k`-th point, so markers stay legible.
fn every<T: Clone>(v: &[T], k: usize) -> Vec<T> {
    v.iter().step_by(k.max(1)).cloned().collect()
}

/// (t, f(row)) for every row.
fn series(trace: &Trace, f: impl Fn(&crate::simulate::Row) -> f64) -> Vec<(f64, f64)> {
    trace.rows.iter().map(|r| (r.time, f(r))).collect()
}

fn discs_at(trace: &Trace, t: f64) -> Vec<Disc> {
    let row = trace
        .rows
        .iter()
        .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
        .expect("a run logs at least its initial state");
    row.tracked
        .iter()
        .enumerate()
        .map(|(k, g)| Disc {
            x: g.position[0],
            y: g.position[1],
            r: g.radius,
            color: generation_color(k as u32),
        })
        .collect()
}

/// Writes `fig1.png` and `fig3.png` with `fig1.csv` and `fig3.csv` (the points of their
/// charts), `fig4.png` with `fig4.csv` (the numbers of its panels (a) and (b)),
/// `convergence.png` and `convergence.csv` into `out`, from the paper scenarios in
/// `scenarios`.
///
/// # Errors
/// A [`CliError`] if a scenario is missing or bad, a run fails, or a file cannot be written.
pub fn write_all(scenarios: &Path, out: &Path) -> Result<(), CliError> {
    // An interrupt ends the run in progress within a step (exit 4); each figure written
    // before it is complete.
    crate::run::install_interrupt_handler();
    std::fs::create_dir_all(out).map_err(|e| CliError::Io(format!("{}: {e}", out.display())))?;
    let paper = load(scenarios, "paper_two_grains.json")?;
    let soft = load(scenarios, "paper_spring_dashpot.json")?;
    let stiff = load(scenarios, "paper_spring_dashpot_stiff.json")?;
    let spheres = load(scenarios, "paper_two_spheres_3d.json")?;
    let relaxed = run(&paper)?;
    let growth_only = run(&without_relaxation(&paper))?;
    let soft_run = run(&soft)?;
    let stiff_run = run(&stiff)?;
    let paper_case = case(&paper)?;

    figure_1(out, &relaxed, &growth_only, &soft_run, &stiff_run)?;
    figure_3(out, &relaxed, &growth_only, &paper_case)?;
    figure_4(out, &paper, &spheres)?;
    let report = convergence(out, &paper, &spheres)?;
    print!("{report}");
    println!("wrote {}", out.display());
    Ok(())
}

fn figure_1(
    out: &Path,
    relaxed: &Trace,
    growth_only: &Trace,
    soft: &Trace,
    stiff: &Trace,
) -> Result<(), CliError> {
    let [panel_a, panel_b] = figure_1_panels(relaxed, growth_only, soft, stiff);
    write_atomic(
        &out.join("fig1.csv"),
        panels_csv(&[&panel_a, &panel_b]).as_bytes(),
    )?;
    plot::save_png(&out.join("fig1.png"), (1400, 1000), |root| {
        let areas = root.split_evenly((2, 2));
        draw_panel(&areas[0], &panel_a)?;
        draw_panel(&areas[1], &panel_b)?;
        draw_discs(
            &areas[2],
            "(c) spring-dashpot only, t = 0.75",
            "unphysical overlap",
            &discs_at(soft, 0.75),
        )?;
        draw_discs(
            &areas[3],
            "(d) implicit step, t = 0.75",
            "expected: in contact, no overlap",
            &discs_at(relaxed, 0.75),
        )
    })
}

/// Fig. 1's two charts: (a) the radii of the relaxed run, (b) the overlap of each run.
fn figure_1_panels(
    relaxed: &Trace,
    growth_only: &Trace,
    soft: &Trace,
    stiff: &Trace,
) -> [Panel; 2] {
    let radius = |k: usize| move |r: &crate::simulate::Row| r.tracked[k].radius;
    let panel_a = Panel {
        title: "(a) radii: bud R_i (circles), mother R_j (line)".into(),
        x_label: "t".into(),
        y_label: "R".into(),
        curves: vec![
            Curve::new(
                "R_i",
                every(&series(relaxed, radius(1)), 20),
                PALETTE[1],
                Mark::Circles,
            ),
            Curve::new("R_j", series(relaxed, radius(0)), PALETTE[0], Mark::Line),
        ],
        ..Panel::default()
    };
    let overlap = |r: &crate::simulate::Row| r.max_overlap;
    let panel_b = Panel {
        title: "(b) overlap produced by growth".into(),
        x_label: "t".into(),
        y_label: "overlap".into(),
        curves: vec![
            Curve::new(
                "growth alone (no contact response)",
                series(growth_only, overlap),
                PALETTE[0],
                Mark::Line,
            ),
            Curve::new(
                "spring-dashpot k=0.1, gamma=0.1",
                series(soft, overlap),
                PALETTE[1],
                Mark::Line,
            ),
            Curve::new(
                "spring-dashpot k=10 (bud drifts off)",
                series(stiff, overlap),
                PALETTE[2],
                Mark::Line,
            ),
            Curve::new(
                "implicit step",
                series(relaxed, overlap),
                PALETTE[3],
                Mark::Line,
            ),
        ],
        ..Panel::default()
    };
    [panel_a, panel_b]
}

fn figure_3(
    out: &Path,
    relaxed: &Trace,
    growth_only: &Trace,
    case: &TwoGrainCase,
) -> Result<(), CliError> {
    let panels = figure_3_panels(relaxed, growth_only, case);
    write_atomic(
        &out.join("fig3.csv"),
        panels_csv(&[&panels[0], &panels[1]]).as_bytes(),
    )?;
    plot::save_panels(&out.join("fig3.png"), (1400, 550), (1, 2), &panels)
}

/// The points of a figure's charts, one row each: the chart's letter (`a` for the first), the
/// curve's legend text (quoted where it holds a comma), and the point, as [`Num`] writes it.
fn panels_csv(panels: &[&Panel]) -> String {
    let mut csv = String::from("panel,curve,x,y\n");
    for (k, panel) in panels.iter().enumerate() {
        let letter = char::from(b'a' + u8::try_from(k).expect("a few charts"));
        for curve in &panel.curves {
            let label = if curve.label.contains(',') {
                format!("\"{}\"", curve.label.replace('"', "\"\""))
            } else {
                curve.label.clone()
            };
            for &(x, y) in &curve.points {
                writeln!(csv, "{letter},{label},{},{}", Num(x), Num(y)).expect("write to String");
            }
        }
    }
    csv
}

/// Fig. 3's two charts: (a) the positions before and after the implicit step, with the
/// closed form, (b) the overlap before and after.
fn figure_3_panels(relaxed: &Trace, growth_only: &Trace, case: &TwoGrainCase) -> [Panel; 2] {
    let pos = |k: usize| move |r: &crate::simulate::Row| r.tracked[k].position[0];
    let times: Vec<f64> = relaxed.rows.iter().map(|r| r.time).collect();
    let exact = |k: usize| -> Vec<(f64, f64)> {
        times
            .iter()
            .map(|&t| {
                let (m, b) = case.positions_at(t);
                (t, if k == case.mother { m[0] } else { b[0] })
            })
            .collect()
    };
    let panel_a = Panel {
        title: "(a) positions before (squares) and after (circles) the implicit step".into(),
        x_label: "t".into(),
        y_label: "x".into(),
        curves: vec![
            Curve::new(
                "x_i before",
                every(&series(growth_only, pos(1)), 20),
                PALETTE[1],
                Mark::Squares,
            ),
            Curve::new(
                "x_j before",
                every(&series(growth_only, pos(0)), 20),
                PALETTE[0],
                Mark::Squares,
            ),
            Curve::new(
                "x_i after",
                every(&series(relaxed, pos(1)), 20),
                PALETTE[1],
                Mark::Circles,
            ),
            Curve::new(
                "x_j after",
                every(&series(relaxed, pos(0)), 20),
                PALETTE[0],
                Mark::Circles,
            ),
            Curve::new("x_i closed form", exact(1), BLACK, Mark::Line),
            Curve::new("x_j closed form", exact(0), BLACK, Mark::Line),
        ],
        ..Panel::default()
    };
    let overlap = |r: &crate::simulate::Row| r.max_overlap;
    let panel_b = Panel {
        title: "(b) overlap before (squares) and after (circles)".into(),
        x_label: "t".into(),
        y_label: "overlap".into(),
        curves: vec![
            Curve::new(
                "before",
                every(&series(growth_only, overlap), 20),
                PALETTE[1],
                Mark::Squares,
            ),
            Curve::new(
                "after",
                every(&series(relaxed, overlap), 20),
                PALETTE[0],
                Mark::Circles,
            ),
        ],
        ..Panel::default()
    };
    [panel_a, panel_b]
}

/// Time steps of the paper's Fig. 4 sweep.
pub const FIG4_DTS: [f64; 9] = [1e-1, 5e-2, 2e-2, 1e-2, 5e-3, 2e-3, 1e-3, 1e-4, 1e-5];
/// Growth durations of the paper's Fig. 4 sweep.
pub const FIG4_MATURE_TIMES: [f64; 5] = [0.05, 0.10, 0.15, 0.20, 0.25];
/// Time steps of the convergence study, `2^-5 … 2^-11`: powers of two, so every step time is
/// exact in binary and each divides the birth and growth times of the paper scene — no step
/// straddles a kink of the growth law, and the leading-error predictions hold as derived.
pub const CONVERGENCE_DTS: [f64; 7] = [
    0.031_25,
    0.015_625,
    0.007_812_5,
    0.003_906_25,
    0.001_953_125,
    0.000_976_562_5,
    0.000_488_281_25,
];

fn with(base: &Scenario, dt: f64, mature_time: Option<f64>, weighting: MassWeighting) -> Scenario {
    let mut s = base.clone();
    s.time.dt = dt;
    if let Some(t) = mature_time {
        for g in &mut s.grains {
            if let Some(growth) = &mut g.growth {
                growth.mature_time = t;
            }
        }
    }
    if let Some(r) = &mut s.relaxation {
        r.mass_weighting = weighting;
    }
    s
}

/// The final centre of mass's first coordinate, and the largest speed of the centre of mass
/// (`|P| / M`) over the rows.
///
/// # Panics
/// If the trace has no rows (a run logs at least its initial state).
fn final_com_and_peak_speed(trace: &Trace) -> (f64, f64) {
    let last = trace
        .rows
        .last()
        .expect("a run logs at least its initial state");
    let peak = trace
        .rows
        .iter()
        .map(|r| r.momentum.iter().map(|p| p * p).sum::<f64>().sqrt() / r.mass)
        .fold(0.0, f64::max);
    (last.com[0], peak)
}

/// One run of the Fig. 4 sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Fig4Point {
    mature_time: f64,
    dt: f64,
    /// The centre of mass's x at the end.
    com: f64,
    /// The closed form's.
    com_exact: f64,
    /// The leading term of the error, `|e_end|` of `docs/closed_form.md`
    /// ([`colony_kernel::reference::TwoGrainReference::end_of_step_error_per_dt`] times `dt`).
    predicted_error: f64,
    /// The largest `|v_com|` over the run.
    peak_speed: f64,
}

/// The paper scene with the seed's end-of-step weighting, for every growth duration of
/// [`FIG4_MATURE_TIMES`] and time step of [`FIG4_DTS`], in that order.
fn fig4_sweep(paper: &Scenario) -> Result<Vec<Fig4Point>, CliError> {
    let mut points = Vec::new();
    for &mature_time in &FIG4_MATURE_TIMES {
        for &dt in &FIG4_DTS {
            let scene = with(paper, dt, Some(mature_time), MassWeighting::EndOfStep);
            let (com, peak_speed) = final_com_and_peak_speed(&run(&scene)?);
            let c = case(&scene)?;
            let com_exact = c.centre_of_mass_at(scene.time.t_end)[0];
            points.push(Fig4Point {
                mature_time,
                dt,
                com,
                com_exact,
                predicted_error: (c.reference.end_of_step_error_per_dt() * dt).abs(),
                peak_speed,
            });
        }
    }
    Ok(points)
}

/// `fig4.csv`: one row per run of the sweep, shortest round-trip decimals.
fn fig4_csv(points: &[Fig4Point]) -> String {
    let mut csv =
        String::from("mature_time,dt,com,com_exact,com_error,predicted_error,peak_com_speed\n");
    for p in points {
        writeln!(
            csv,
            "{},{},{},{},{:e},{:e},{:e}",
            p.mature_time,
            p.dt,
            p.com,
            p.com_exact,
            (p.com - p.com_exact).abs(),
            p.predicted_error,
            p.peak_speed
        )
        .expect("write to String");
    }
    csv
}

fn figure_4(out: &Path, paper: &Scenario, spheres: &Scenario) -> Result<(), CliError> {
    let sweep = fig4_sweep(paper)?;
    write_atomic(&out.join("fig4.csv"), fig4_csv(&sweep).as_bytes())?;
    let exact = case(paper)?.centre_of_mass_at(paper.time.t_end)[0];
    let sphere_run = run(spheres)?;
    let sphere_case = case(spheres)?;
    let with_solver = |solver| {
        let mut s = paper.clone();
        if let Some(r) = &mut s.relaxation {
            r.solver = solver;
        }
        s
    };
    let jacobi = run(&with_solver(Solver::Jacobi))?;
    let pgs = run(&with_solver(Solver::Pgs))?;
    plot::save_panels(
        &out.join("fig4.png"),
        (1400, 1000),
        (2, 2),
        &figure_4_panels(&sweep, exact, (&sphere_run, &sphere_case), [&jacobi, &pgs]),
    )
}

/// Fig. 4's four charts: (a) and (b) from the sweep over the time step, whose closed-form
/// centre of mass is `exact`; (c) the 3-D run and its closed form; (d) the sweeps per step of
/// the paper scene with the seed's Jacobi and with `pgs`, in that order.
fn figure_4_panels(
    sweep: &[Fig4Point],
    exact: f64,
    (sphere_run, sphere_case): (&Trace, &TwoGrainCase),
    [jacobi, pgs]: [&Trace; 2],
) -> [Panel; 4] {
    let mut com_curves = Vec::new();
    let mut vel_curves = Vec::new();
    for (k, &t_grow) in FIG4_MATURE_TIMES.iter().enumerate() {
        let runs = sweep.iter().filter(|p| p.mature_time == t_grow);
        let com: Vec<(f64, f64)> = runs.clone().map(|p| (p.dt, p.com)).collect();
        let vel: Vec<(f64, f64)> = runs.map(|p| (p.dt, p.peak_speed)).collect();
        let label = format!("T = {t_grow}");
        com_curves.push(Curve::new(
            label.clone(),
            com.clone(),
            PALETTE[k],
            Mark::Circles,
        ));
        com_curves.push(Curve::new("", com, PALETTE[k], Mark::Line));
        vel_curves.push(Curve::new(label, vel, PALETTE[k], Mark::Circles));
    }
    com_curves.push(Curve::new(
        format!("closed form 1 + pi a/4 = {exact:.6}"),
        vec![(FIG4_DTS[8], exact), (FIG4_DTS[0], exact)],
        BLACK,
        Mark::Line,
    ));
    let panel_a = Panel {
        title: "(a) centre of mass at t = 1 against dt".into(),
        x_label: "dt".into(),
        y_label: "x_com".into(),
        curves: com_curves,
        log_x: true,
        legend: Legend::LowerLeft,
        ..Panel::default()
    };
    let panel_b = Panel {
        title: "(b) largest |v_com| over the run against dt".into(),
        x_label: "dt".into(),
        y_label: "|v_com|".into(),
        curves: vel_curves,
        log_x: true,
        legend: Legend::UpperRight,
        ..Panel::default()
    };
    let pos = |k: usize| move |r: &crate::simulate::Row| r.tracked[k].position[0];
    let times: Vec<f64> = sphere_run.rows.iter().map(|r| r.time).collect();
    let exact_path = |bud: bool| -> Vec<(f64, f64)> {
        times
            .iter()
            .map(|&t| {
                let (m, b) = sphere_case.positions_at(t);
                (t, if bud { b[0] } else { m[0] })
            })
            .collect()
    };
    let com_exact: Vec<(f64, f64)> = times
        .iter()
        .map(|&t| (t, sphere_case.centre_of_mass_at(t)[0]))
        .collect();
    let panel_c = Panel {
        title: "(c) 3-D spheres: positions and centre of mass".into(),
        x_label: "t".into(),
        y_label: "x".into(),
        curves: vec![
            Curve::new(
                "bud",
                every(&series(sphere_run, pos(1)), 20),
                PALETTE[1],
                Mark::Circles,
            ),
            Curve::new(
                "mother",
                every(&series(sphere_run, pos(0)), 20),
                PALETTE[0],
                Mark::Circles,
            ),
            Curve::new(
                "centre of mass",
                every(&series(sphere_run, |r| r.com[0]), 20),
                PALETTE[2],
                Mark::Circles,
            ),
            Curve::new("closed form", exact_path(true), BLACK, Mark::Line),
            Curve::new("", exact_path(false), BLACK, Mark::Line),
            Curve::new("", com_exact, BLACK, Mark::Line),
        ],
        ..Panel::default()
    };
    let sweeps = |r: &crate::simulate::Row| f64::from(r.iterations);
    let panel_d = Panel {
        title: "(d) relaxation sweeps per step (paper scene, dt = 1e-3)".into(),
        x_label: "t".into(),
        y_label: "sweeps".into(),
        curves: vec![
            Curve::new(
                "jacobi, factor 1 (the seed's)",
                series(jacobi, sweeps),
                PALETTE[0],
                Mark::Line,
            ),
            Curve::new(
                "pgs, warm-started (default)",
                series(pgs, sweeps),
                PALETTE[1],
                Mark::Line,
            ),
        ],
        ..Panel::default()
    };
    [panel_a, panel_b, panel_c, panel_d]
}

/// Final centre-of-mass error against dt for both weightings in 2-D and 3-D; writes
/// `convergence.csv` and `convergence.png` and returns a text report with the fitted orders.
fn convergence(out: &Path, paper: &Scenario, spheres: &Scenario) -> Result<String, CliError> {
    let mut csv = String::from("dimension,mass_weighting,dt,com,com_exact,error,predicted_error\n");
    let mut report = String::new();
    let mut curves = Vec::new();
    let combos = [
        (paper, MassWeighting::EndOfStep, "end_of_step"),
        (paper, MassWeighting::Midpoint, "midpoint"),
        (spheres, MassWeighting::EndOfStep, "end_of_step"),
        (spheres, MassWeighting::Midpoint, "midpoint"),
    ];
    for (k, (base, weighting, name)) in combos.into_iter().enumerate() {
        let c = case(base)?;
        let t_end = base.time.t_end;
        let exact = c.centre_of_mass_at(t_end);
        let mut points = Vec::new();
        let mut predicted = Vec::new();
        for &dt in &CONVERGENCE_DTS {
            let trace = run(&with(base, dt, None, weighting))?;
            let com = &trace.rows.last().expect("rows").com;
            let error = com
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            // At the end both grains are mature and touching, so the centre of mass errs by
            // exactly the mother's error (equal final masses: half of it, twice).
            let lead = match weighting {
                MassWeighting::EndOfStep => c.reference.end_of_step_error_per_dt() * dt,
                MassWeighting::Midpoint => c.reference.midpoint_error_per_dt2() * dt * dt,
            }
            .abs();
            writeln!(
                csv,
                "{},{name},{dt},{},{},{error:e},{lead:e}",
                base.dimension, com[0], exact[0]
            )
            .expect("write to String");
            points.push((dt, error));
            predicted.push((dt, lead));
        }
        let order = fitted_order(&points);
        writeln!(
            report,
            "{}-D {name}: fitted order {order:.3}",
            base.dimension
        )
        .expect("write to String");
        curves.push(Curve::new(
            format!("{}-D {name} (order {order:.2})", base.dimension),
            points,
            PALETTE[k],
            Mark::Circles,
        ));
        curves.push(Curve::new("", predicted, PALETTE[k], Mark::Line));
    }
    write_atomic(&out.join("convergence.csv"), csv.as_bytes())?;
    let panel = Panel {
        title: "error of the final centre of mass (markers: runs, lines: leading-term prediction)"
            .into(),
        x_label: "dt".into(),
        y_label: "|com - closed form|".into(),
        curves,
        log_x: true,
        log_y: true,
        legend: Legend::LowerRight,
    };
    plot::save_panels(&out.join("convergence.png"), (1000, 700), (1, 1), &[panel])?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::{Row, TrackedRow};

    fn row(time: f64, mass: f64, momentum: [f64; 2], positions: &[[f64; 2]]) -> Row {
        Row {
            time,
            grains: positions.len(),
            mass,
            com: vec![10.0 * time, -time],
            momentum: momentum.to_vec(),
            max_overlap: 0.0,
            iterations: 0,
            tracked: positions
                .iter()
                .enumerate()
                .map(|(k, p)| TrackedRow {
                    radius: 0.5 + k as f64,
                    position: p.to_vec(),
                    induced_velocity: vec![0.0, 0.0],
                })
                .collect(),
        }
    }

    fn trace(rows: Vec<Row>) -> Trace {
        Trace {
            rows,
            grains: Vec::new(),
            failure: None,
            total_iterations: 0,
            least_displacement_distance: None,
            audit_seconds: 0.0,
            packing_fraction: f64::NAN,
        }
    }

    fn scenarios() -> &'static Path {
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios"))
    }

    fn paper() -> Scenario {
        load(scenarios(), "paper_two_grains.json").unwrap()
    }

    /// The curve of `panel` labelled `label`.
    fn curve<'a>(panel: &'a Panel, label: &str) -> &'a [(f64, f64)] {
        let found: Vec<&Curve> = panel.curves.iter().filter(|c| c.label == label).collect();
        assert_eq!(found.len(), 1, "{label:?} in {:?}", panel.title);
        &found[0].points
    }

    /// Every chart has a title and names its axes.
    fn assert_labelled(panels: &[Panel]) {
        for p in panels {
            assert!(
                !p.title.is_empty() && p.x_label == "t" && !p.y_label.is_empty(),
                "{p:?}"
            );
        }
    }

    /// The seed's bud: born at 0.5, growing at 0.4 to 0.1 at 0.75 (seed Eq. 5).
    fn bud_radius(t: f64) -> f64 {
        (0.4 * (t - 0.5)).clamp(0.0, 0.1)
    }

    #[test]
    fn fig1_draws_the_radii_and_each_runs_overlap_as_the_docs_describe_them() {
        let paper = paper();
        let relaxed = run(&paper).unwrap();
        let growth_only = run(&without_relaxation(&paper)).unwrap();
        let soft = run(&load(scenarios(), "paper_spring_dashpot.json").unwrap()).unwrap();
        let stiff = run(&load(scenarios(), "paper_spring_dashpot_stiff.json").unwrap()).unwrap();
        let panels = figure_1_panels(&relaxed, &growth_only, &soft, &stiff);
        assert_labelled(&panels);
        let [radii, overlaps] = &panels;
        // (a) The bud on the growth law, every 20th step; the mother at 0.1 throughout.
        let bud = curve(radii, "R_i");
        assert_eq!(bud.len(), relaxed.rows.len().div_ceil(20));
        assert!(
            bud.iter().all(|&(t, r)| (r - bud_radius(t)).abs() < 1e-12),
            "{bud:?}"
        );
        assert_eq!(bud.last().unwrap().1, 0.1);
        let mother = curve(radii, "R_j");
        assert_eq!(mother.len(), relaxed.rows.len());
        assert!(mother.iter().all(|&(_, r)| r == 0.1));
        // (b) Growth alone: the overlap is the bud's radius. The soft spring leaves 92 % of
        // it at maturity, the stiff one under 0.004, the implicit step none.
        let alone = curve(overlaps, "growth alone (no contact response)");
        assert!(
            alone
                .iter()
                .all(|&(t, o)| (o - bud_radius(t)).abs() < 1e-12)
        );
        let at_maturity = |points: &[(f64, f64)]| {
            points
                .iter()
                .find(|&&(t, _)| (t - 0.75).abs() < 1e-9)
                .unwrap()
                .1
        };
        let soft_overlap = at_maturity(curve(overlaps, "spring-dashpot k=0.1, gamma=0.1"));
        assert!((0.0915..0.0925).contains(&soft_overlap), "{soft_overlap}");
        let stiff_curve = curve(overlaps, "spring-dashpot k=10 (bud drifts off)");
        assert!(stiff_curve.iter().all(|&(_, o)| o < 0.004));
        assert!(stiff_curve.iter().any(|&(_, o)| o > 0.001));
        let implicit = curve(overlaps, "implicit step");
        assert_eq!(implicit.len(), relaxed.rows.len());
        assert!(implicit.iter().all(|&(_, o)| o <= 1e-10), "{implicit:?}");
    }

    #[test]
    fn fig4_draws_the_sweep_the_spheres_and_the_sweeps_per_step_as_the_docs_describe_them() {
        // (a), (b): a made-up sweep of two steps for each growth time, in the sweep's order.
        let sweep: Vec<Fig4Point> = FIG4_MATURE_TIMES
            .iter()
            .flat_map(|&mature_time| {
                [0.1, 0.01].map(|dt| Fig4Point {
                    mature_time,
                    dt,
                    com: 1.0 + mature_time + dt,
                    com_exact: 1.0,
                    predicted_error: dt,
                    peak_speed: mature_time * dt,
                })
            })
            .collect();
        let paper = paper();
        let spheres = load(scenarios(), "paper_two_spheres_3d.json").unwrap();
        let sphere_run = run(&spheres).unwrap();
        let sphere_case = case(&spheres).unwrap();
        let solver = |solver| {
            let mut s = paper.clone();
            s.relaxation.as_mut().unwrap().solver = solver;
            run(&s).unwrap()
        };
        let (jacobi, pgs) = (solver(Solver::Jacobi), solver(Solver::Pgs));
        let panels = figure_4_panels(&sweep, 1.25, (&sphere_run, &sphere_case), [&jacobi, &pgs]);
        let [com, speed, positions, sweeps] = &panels;
        for p in &panels {
            assert!(!p.title.is_empty() && !p.x_label.is_empty() && !p.y_label.is_empty());
        }
        assert!(com.log_x && speed.log_x && !positions.log_x && !sweeps.log_x);
        assert_eq!((com.x_label.as_str(), sweeps.x_label.as_str()), ("dt", "t"));
        for (k, &mature_time) in FIG4_MATURE_TIMES.iter().enumerate() {
            let label = format!("T = {mature_time}");
            let markers = com.curves.iter().find(|c| c.label == label).unwrap();
            let expected = [0.1, 0.01].map(|dt| (dt, 1.0 + mature_time + dt));
            assert_eq!(markers.points, expected);
            assert_eq!((markers.color, markers.mark), (PALETTE[k], Mark::Circles));
            let speeds = curve(speed, &label);
            assert_eq!(speeds, [0.1, 0.01].map(|dt| (dt, mature_time * dt)));
        }
        // Each growth time's markers are joined by a line of its colour.
        let lines: Vec<&Curve> = com.curves.iter().filter(|c| c.label.is_empty()).collect();
        assert_eq!(lines.len(), FIG4_MATURE_TIMES.len());
        assert!(lines.iter().enumerate().all(|(k, c)| c.color == PALETTE[k]));
        assert_eq!(
            curve(com, "closed form 1 + pi a/4 = 1.250000"),
            [(1e-5, 1.25), (0.1, 1.25)]
        );
        // (c) The spheres on their closed form (to 0.1 dt, the end-of-step weighting's
        // first-order error; the labelled line is the bud's), every 20th step.
        let on = |points: &[(f64, f64)], exact: &dyn Fn(f64) -> f64| {
            assert_eq!(points.len(), sphere_run.rows.len().div_ceil(20));
            for &(t, x) in points {
                assert!(
                    (x - exact(t)).abs() <= 1.01e-4,
                    "t = {t}: {x} against {}",
                    exact(t)
                );
            }
        };
        let bud = |t: f64| sphere_case.positions_at(t).1[0];
        let mother = |t: f64| sphere_case.positions_at(t).0[0];
        on(curve(positions, "bud"), &bud);
        on(curve(positions, "mother"), &mother);
        on(curve(positions, "centre of mass"), &|t| {
            sphere_case.centre_of_mass_at(t)[0]
        });
        assert!(
            curve(positions, "closed form")
                .iter()
                .all(|&(t, x)| x == bud(t))
        );
        // (d) The seed's Jacobi sweeps once on each of the 250 growing steps; `pgs`, warm
        // started, only where growth starts and where it stops.
        let growing = |t: f64| t > 0.5 && t <= 0.75 + 1e-9;
        let jacobi_sweeps = curve(sweeps, "jacobi, factor 1 (the seed's)");
        assert_eq!(jacobi_sweeps.len(), jacobi.rows.len());
        for &(t, n) in jacobi_sweeps {
            assert_eq!(n, if growing(t) { 1.0 } else { 0.0 }, "t = {t}");
        }
        let pgs_sweeps: Vec<(f64, f64)> = curve(sweeps, "pgs, warm-started (default)")
            .iter()
            .copied()
            .filter(|&(_, n)| n > 0.0)
            .collect();
        assert_eq!(pgs_sweeps.len(), 2, "{pgs_sweeps:?}");
        assert!((pgs_sweeps[0].0 - 0.501).abs() < 1e-9 && (pgs_sweeps[1].0 - 0.751).abs() < 1e-9);
        assert!(pgs_sweeps.iter().all(|&(_, n)| n == 1.0));
    }

    #[test]
    fn fig3_draws_the_grains_before_and_after_on_their_closed_form() {
        let paper = paper();
        let relaxed = run(&paper).unwrap();
        let growth_only = run(&without_relaxation(&paper)).unwrap();
        let c = case(&paper).unwrap();
        let panels = figure_3_panels(&relaxed, &growth_only, &c);
        assert_labelled(&panels);
        let [positions, overlaps] = &panels;
        // Before: the grains stay put.
        assert!(
            curve(positions, "x_i before")
                .iter()
                .all(|&(_, x)| x == 1.1)
        );
        assert!(
            curve(positions, "x_j before")
                .iter()
                .all(|&(_, x)| x == 1.0)
        );
        // After: the bud forward, the mother back, each on its closed form to the end-of-step
        // weighting's first-order error, 0.1 dt.
        let on = |after: &[(f64, f64)], closed: &[(f64, f64)]| {
            for &(t, x) in after {
                let &(_, exact) = closed.iter().find(|&&(s, _)| s == t).unwrap();
                assert!((x - exact).abs() <= 1.01e-4, "t = {t}: {x} against {exact}");
            }
        };
        let bud_after = curve(positions, "x_i after");
        let mother_after = curve(positions, "x_j after");
        on(bud_after, curve(positions, "x_i closed form"));
        on(mother_after, curve(positions, "x_j closed form"));
        assert!(bud_after.last().unwrap().1 > 1.1 + 0.05);
        assert!(mother_after.last().unwrap().1 < 1.0 - 0.005);
        // (b) Before, the overlap is the bud's radius; after, none.
        let before = curve(overlaps, "before");
        assert!(
            before
                .iter()
                .all(|&(t, o)| (o - bud_radius(t)).abs() < 1e-12)
        );
        assert!(before.iter().any(|&(_, o)| o > 0.1 - 1e-12));
        assert!(curve(overlaps, "after").iter().all(|&(_, o)| o <= 1e-10));
    }

    #[test]
    fn the_centre_of_mass_ends_where_the_last_row_has_it_and_peaks_at_the_fastest_row() {
        let t = trace(vec![
            row(0.0, 2.0, [0.0, 0.0], &[]),
            // |P| = 5 over a mass of 2: the peak, though the momentum is larger later.
            row(0.5, 2.0, [3.0, -4.0], &[]),
            row(1.0, 10.0, [6.0, 8.0], &[]),
        ]);
        assert_eq!(final_com_and_peak_speed(&t), (10.0, 2.5));
        let still = trace(vec![row(0.25, 1.0, [0.0, 0.0], &[])]);
        assert_eq!(final_com_and_peak_speed(&still), (2.5, 0.0));
    }

    #[test]
    fn a_figures_csv_holds_every_point_of_every_chart_by_letter_and_legend() {
        let chart = |curves: Vec<Curve>| Panel {
            curves,
            ..Panel::default()
        };
        let a = chart(vec![
            Curve::new("R_i", vec![(0.5, 0.0), (0.75, 0.1)], BLACK, Mark::Circles),
            Curve::new("k=0.1, \"soft\"", vec![(1.0, 1e-300)], BLACK, Mark::Line),
        ]);
        let b = chart(vec![Curve::new(
            "after",
            vec![(2.0, -3e20)],
            BLACK,
            Mark::Line,
        )]);
        assert_eq!(
            panels_csv(&[&a, &b]),
            "panel,curve,x,y\n\
             a,R_i,0.5,0\n\
             a,R_i,0.75,0.1\n\
             a,\"k=0.1, \"\"soft\"\"\",1,1e-300\n\
             b,after,2,-3e20\n"
        );
    }

    #[test]
    fn fig4_csv_writes_each_run_with_its_error() {
        let points = [
            Fig4Point {
                mature_time: 0.25,
                dt: 1e-3,
                com: 1.5,
                com_exact: 1.25,
                predicted_error: 0.125,
                peak_speed: 0.0,
            },
            Fig4Point {
                mature_time: 0.05,
                dt: 0.1,
                com: 1.0,
                com_exact: 1.125,
                predicted_error: 2e-3,
                peak_speed: 3e-17,
            },
        ];
        assert_eq!(
            fig4_csv(&points),
            "mature_time,dt,com,com_exact,com_error,predicted_error,peak_com_speed\n\
             0.25,0.001,1.5,1.25,2.5e-1,1.25e-1,0e0\n\
             0.05,0.1,1,1.125,1.25e-1,2e-3,3e-17\n"
        );
    }

    #[test]
    fn the_discs_drawn_are_the_tracked_grains_of_the_row_nearest_the_time() {
        let t = trace(vec![
            row(0.0, 1.0, [0.0, 0.0], &[[0.0, 0.0], [1.0, 0.0]]),
            row(0.5, 1.0, [0.0, 0.0], &[[2.0, 1.0], [3.0, -1.0]]),
            row(1.0, 1.0, [0.0, 0.0], &[[4.0, 2.0], [5.0, -2.0]]),
        ]);
        for (time, row) in [(0.7, 1), (0.8, 2), (0.2, 0), (-1.0, 0), (0.5, 1), (9.0, 2)] {
            let discs = discs_at(&t, time);
            let tracked = &t.rows[row].tracked;
            assert_eq!(discs.len(), 2);
            for (k, (d, g)) in discs.iter().zip(tracked).enumerate() {
                assert_eq!(
                    (d.x, d.y, d.r),
                    (g.position[0], g.position[1], g.radius),
                    "{time}"
                );
                assert_eq!(d.color, generation_color(k as u32));
            }
        }
    }

    #[test]
    fn markers_thin_to_every_kth_point_from_the_first() {
        let v: Vec<u32> = (0..10).collect();
        assert_eq!(every(&v, 3), [0, 3, 6, 9]);
        assert_eq!(every(&v, 20), [0]);
        assert_eq!(every(&v, 1), v);
        assert_eq!(every(&v, 0), v, "0 is taken as 1");
        let t = trace(vec![
            row(0.0, 1.0, [0.0, 0.0], &[]),
            row(0.5, 4.0, [0.0, 0.0], &[]),
        ]);
        assert_eq!(series(&t, |r| r.mass), [(0.0, 1.0), (0.5, 4.0)]);
    }

    #[test]
    fn the_sweeps_change_only_the_step_the_growth_time_and_the_weighting() {
        let paper = paper();
        assert!(paper.relaxation.is_some());
        assert!(paper.grains.iter().any(|g| g.growth.is_some()));
        let s = with(&paper, 0.01, Some(0.05), MassWeighting::Midpoint);
        assert_eq!(s.time.dt, 0.01);
        for (g, before) in s.grains.iter().zip(&paper.grains) {
            let expected = before.growth.clone().map(|mut growth| {
                growth.mature_time = 0.05;
                growth
            });
            assert_eq!(g.growth, expected);
        }
        let relaxation = s.relaxation.clone().unwrap();
        assert_eq!(relaxation.mass_weighting, MassWeighting::Midpoint);
        let mut back = s;
        back.time.dt = paper.time.dt;
        back.grains.clone_from(&paper.grains);
        back.relaxation.as_mut().unwrap().mass_weighting =
            paper.relaxation.as_ref().unwrap().mass_weighting;
        assert_eq!(back, paper, "nothing else changed");
        // No growth time given: the grains' own are kept.
        assert_eq!(
            with(&paper, 0.01, None, MassWeighting::EndOfStep).grains,
            paper.grains
        );
        let bare = without_relaxation(&paper);
        assert_eq!(bare.relaxation, None);
        assert_eq!(
            Scenario {
                relaxation: paper.relaxation.clone(),
                ..bare
            },
            paper
        );
    }
}
