//! `colony run`: a scenario to its end, with every output written safely.

use std::path::{Path, PathBuf};
use std::time::Instant;

use colony_ecs::{GrainState, SeriesRow, Simulation, StepFailure};
use colony_kernel::{DVec2, DVec3, Vector};
use colony_scenario::Scenario;
use plotters::prelude::*;
use serde::Serialize;

use crate::CliError;
use crate::output::{GrainsFile, SeriesWriter, write_json};
use crate::plot::{self, Curve, Disc, Mark, Panel};

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub name: String,
    /// 2 or 3.
    pub dimension: usize,
    /// `"completed"`, `"not_converged"` or `"non_finite"`.
    pub status: String,
    /// Whether every step's relaxation reached tolerance (and the run completed).
    pub converged: bool,
    /// Grain count at the end (of the last good state, on failure).
    pub grains: usize,
    /// Steps completed.
    pub steps: u64,
    /// Time reached.
    pub time: f64,
    /// Wall-clock time of the stepping loop, seconds (not part of any determinism promise).
    pub wall_time_s: f64,
    /// Worker threads of the parallel kernels.
    pub threads: usize,
    /// Largest overlap in the final state.
    pub max_overlap: f64,
    /// Total momentum (induced plus integrated).
    pub momentum: Vec<f64>,
    /// Centre of mass.
    pub com: Vec<f64>,
    /// Relaxation sweeps over the whole run.
    pub relaxation_iterations: u64,
    /// The failure, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// What a finished run hands back to its caller (the figures and tests use it).
pub struct RunResult<V: Vector> {
    /// The summary written.
    pub summary: Summary,
    /// Final grains (the last good state on failure).
    pub grains: Vec<GrainState<V>>,
    /// Every logged row.
    pub series: Vec<SeriesRow<V>>,
    /// The failure, if any.
    pub failure: Option<StepFailure>,
}

/// Where a run writes: `--out`, else the scenario's `output.dir`, else `out/<name>`.
#[must_use]
pub fn output_dir(scenario: &Scenario, out: Option<&Path>) -> PathBuf {
    out.map(Path::to_path_buf)
        .or_else(|| scenario.output.dir.as_ref().map(PathBuf::from))
        .unwrap_or_else(|| Path::new("out").join(scenario.name()))
}

/// Loads and runs a scenario file, writing its outputs into `out` (see [`output_dir`]).
///
/// # Errors
/// [`CliError::Input`] for a bad scenario (nothing is written), [`CliError::Physical`] for a
/// numerical failure (outputs and `last_good.json` are written first), [`CliError::Io`].
pub fn run_file(path: &Path, out: Option<&Path>) -> Result<PathBuf, CliError> {
    let scenario = Scenario::load(path).map_err(|e| CliError::Input(e.to_string()))?;
    let dir = output_dir(&scenario, out);
    let failure = match scenario.dimension {
        2 => run::<DVec2>(&scenario, &dir, true)?.failure,
        _ => run::<DVec3>(&scenario, &dir, true)?.failure,
    };
    match failure {
        Some(f) => Err(CliError::Physical(format!(
            "{}: {f}; the last good state is in {}",
            path.display(),
            dir.join("last_good.json").display()
        ))),
        None => Ok(dir),
    }
}

/// Runs a validated scenario in dimension `V`, writing outputs into `dir` (and the pictures if
/// `pictures`). A numerical failure is reported in the result, after the outputs are written.
///
/// # Errors
/// [`CliError::Input`] if the scenario does not fit `V`, [`CliError::Io`] if an output cannot be
/// written.
pub fn run<V: Vector>(
    scenario: &Scenario,
    dir: &Path,
    pictures: bool,
) -> Result<RunResult<V>, CliError> {
    let mut sim = Simulation::<V>::new(scenario).map_err(|e| CliError::Input(e.to_string()))?;
    std::fs::create_dir_all(dir).map_err(|e| CliError::Io(format!("{}: {e}", dir.display())))?;
    let tracked = sim.drain_series().into_iter().collect::<Vec<_>>();
    let mut series_file = SeriesWriter::create::<V>(
        &dir.join("series.csv"),
        tracked.first().map_or(0, |r| r.tracked.len()),
    )?;
    series_file.write(&tracked)?;
    let mut series = tracked;
    let start = Instant::now();
    let mut failure = None;
    while !sim.is_finished() {
        if let Err(f) = sim.step() {
            failure = Some(f);
            break;
        }
        let rows = sim.drain_series();
        series_file.write(&rows)?;
        series.extend(rows);
    }
    let wall_time_s = start.elapsed().as_secs_f64();
    series_file.finish()?;

    let clock = sim.clock();
    let (grains, time, steps) = if failure.is_some() {
        (sim.last_good_grains(), clock.previous, clock.step - 1)
    } else {
        (sim.grains(), clock.time, clock.step)
    };
    let file = GrainsFile::new(time, &grains);
    let stats = sim.stats();
    let status = match &failure {
        None => "completed",
        Some(StepFailure::NotConverged { .. }) => "not_converged",
        Some(StepFailure::NonFinite { .. }) => "non_finite",
    };
    let summary = Summary {
        name: scenario.name().to_string(),
        dimension: V::DIM,
        status: status.to_string(),
        converged: failure.is_none(),
        grains: grains.len(),
        steps,
        time,
        wall_time_s,
        threads: rayon::current_num_threads(),
        max_overlap: stats.max_overlap,
        momentum: stats.momentum.to_vec(),
        com: stats.centre_of_mass.to_vec(),
        relaxation_iterations: sim.relaxation_stats().total_iterations,
        error: failure.as_ref().map(ToString::to_string),
    };
    if failure.is_some() {
        write_json(&dir.join("last_good.json"), &file)?;
    } else {
        write_json(&dir.join("final.json"), &file)?;
    }
    write_json(&dir.join("summary.json"), &summary)?;
    if pictures {
        draw_run(dir, scenario.name(), time, &grains, &series)?;
    }
    Ok(RunResult {
        summary,
        grains,
        series,
        failure,
    })
}

/// `colony.png` (the grains, to scale, coloured by generation) and `series.png`.
fn draw_run<V: Vector>(
    dir: &Path,
    name: &str,
    time: f64,
    grains: &[GrainState<V>],
    series: &[SeriesRow<V>],
) -> Result<(), CliError> {
    let io = |e: String| CliError::Io(e);
    let max_generation = grains.iter().map(|g| g.generation).max().unwrap_or(0);
    let discs: Vec<Disc> = grains
        .iter()
        .map(|g| Disc {
            x: g.position.component(0),
            y: g.position.component(1),
            r: g.radius,
            color: plot::generation_gradient(g.generation, max_generation),
        })
        .collect();
    let projection = if V::DIM == 3 {
        " (projected on x-y)"
    } else {
        ""
    };
    let picture = dir.join("colony.png");
    let tmp = crate::output::temporary_name(&picture);
    {
        let root = BitMapBackend::new(&tmp, (900, 900)).into_drawing_area();
        plot::draw_discs(
            &root,
            &format!("{name}{projection}"),
            &format!(
                "t = {time}, {} grains, coloured by generation (dark: 0, yellow: {max_generation})",
                grains.len()
            ),
            &discs,
        )
        .map_err(io)?;
        root.present().map_err(|e| io(e.to_string()))?;
    }
    std::fs::rename(&tmp, &picture)
        .map_err(|e| CliError::Io(format!("{}: {e}", picture.display())))?;

    let pick = |f: &dyn Fn(&SeriesRow<V>) -> f64| -> Vec<(f64, f64)> {
        series.iter().map(|r| (r.time, f(r))).collect()
    };
    let panel = |title: &str, y: &str, points, log_y| Panel {
        title: title.into(),
        x_label: "t".into(),
        y_label: y.into(),
        curves: vec![Curve::new("", points, plot::PALETTE[0], Mark::Line)],
        log_y,
        ..Panel::default()
    };
    let panels = [
        panel("grains", "N", pick(&|r| r.stats.grains as f64), false),
        panel(
            "centre of mass (x)",
            "x_com",
            pick(&|r| r.stats.centre_of_mass.component(0)),
            false,
        ),
        panel(
            "largest overlap (zeros not drawn)",
            "max overlap",
            pick(&|r| r.stats.max_overlap),
            true,
        ),
        panel(
            "relaxation sweeps per step",
            "sweeps",
            pick(&|r| f64::from(r.iterations)),
            false,
        ),
    ];
    let path = dir.join("series.png");
    let tmp = crate::output::temporary_name(&path);
    plot::save_panels(&tmp, (1200, 800), (2, 2), &panels).map_err(io)?;
    std::fs::rename(&tmp, &path).map_err(|e| CliError::Io(format!("{}: {e}", path.display())))
}
