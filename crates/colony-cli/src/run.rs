//! `colony run`: a scenario to its end, with every output written safely.

use std::path::{Path, PathBuf};
use std::time::Instant;

use colony_ecs::{GrainState, Simulation, StepFailure};
use colony_kernel::cancel::Cancel;
use colony_kernel::{DVec2, DVec3, Vector};
use colony_scenario::{Num, Scenario};
use serde::Serialize;

use crate::CliError;
use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

use std::sync::atomic::{AtomicBool, Ordering};

use colony_ecs::checkpoint::Checkpoint;

use crate::lock::{DirLock, lock_dir};
use crate::output::{GrainsFile, SeriesWriter, write_atomic, write_json};
use crate::plot::{self, Disc};
use crate::vtk::VtkSeries;

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub name: String,
    /// 2 or 3.
    pub dimension: usize,
    /// `"completed"`, `"interrupted"`, `"not_converged"`, `"non_finite"`, `"unstable"` or
    /// `"write_failed"`.
    pub status: String,
    /// Whether every step's relaxation reached tolerance and no step failed; `None` (written as
    /// `null`) in a scene without a relaxation, whose overlaps nothing bounds.
    pub converged: Option<bool>,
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
    /// Sub-steps of the explicit integration over the whole run (one a step unless the step is
    /// past the stability limit and `contact_force.substep` is on); `None` (written as `null`) in
    /// a scene without a contact force.
    pub integration_substeps: Option<u64>,
    /// The other outputs in the run's directory when the summary was written, each complete:
    /// the names of [`OUTPUT_NAMES`] present, and `png` (the `output.png_every` pictures).
    pub outputs: Vec<String>,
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
pub fn run_file(path: &Path, out: Option<&Path>, force: bool) -> Result<PathBuf, CliError> {
    let scenario = Scenario::load(path).map_err(|e| CliError::Input(e.to_string()))?;
    let dir = output_dir(&scenario, out);
    let _lock = prepare_dir(&dir, force)?;
    install_interrupt_handler();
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

/// Files and folders a run writes: what `--force` may remove.
pub const OUTPUT_NAMES: [&str; 9] = [
    "summary.json",
    "final.json",
    "last_good.json",
    "series.csv",
    "colony.png",
    "series.png",
    "colony.pvd",
    "vtk",
    "checkpoints",
];

/// Checks that `dir` can be written, takes its lock ([`crate::lock`]: held until the returned
/// guard is dropped), and refuses to mix a new run with an earlier one in `dir` unless `force`,
/// which removes the earlier run's outputs (and nothing else).
///
/// # Errors
/// [`CliError::Input`] if `dir` cannot be written, another process holds it, or it holds an
/// earlier run and `force` is off.
pub fn prepare_dir(dir: &Path, force: bool) -> Result<DirLock, CliError> {
    check_writable(dir)?;
    let lock = lock_dir(dir)?;
    let present: Vec<&str> = OUTPUT_NAMES
        .iter()
        .copied()
        .filter(|n| dir.join(n).exists())
        .collect();
    if !present.is_empty() {
        if !force {
            return Err(CliError::Input(format!(
                "{}: holds the outputs of an earlier run ({}); pass --force to replace them, or \
                 choose another --out",
                dir.display(),
                present.join(", ")
            )));
        }
        for name in present {
            let p = dir.join(name);
            let removed = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            removed.map_err(|e| CliError::Io(format!("{}: {e}", p.display())))?;
        }
    }
    Ok(lock)
}

/// Whether `dir` could be written: probes the nearest existing ancestor without creating it.
fn check_writable(dir: &Path) -> Result<(), CliError> {
    let mut probe = dir;
    while !probe.exists() {
        match probe.parent() {
            Some(p) if !p.as_os_str().is_empty() => probe = p,
            _ => {
                probe = Path::new(".");
                break;
            }
        }
    }
    let meta = std::fs::metadata(probe)
        .map_err(|e| CliError::Input(format!("output.dir {}: {e}", dir.display())))?;
    if !meta.is_dir() || meta.permissions().readonly() {
        return Err(CliError::Input(format!(
            "output.dir {}: {} is not a writable directory",
            dir.display(),
            probe.display()
        )));
    }
    Ok(())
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
    sim.set_cancel(interrupt_token());
    std::fs::create_dir_all(dir).map_err(|e| CliError::Io(format!("{}: {e}", dir.display())))?;
    let initial = sim.drain_series();
    let mut series = SeriesWriter::create::<V>(&dir.join("series.csv"), sim.tracked_grains())?;
    series.write(&initial)?;
    let vtk = if scenario.output.vtk {
        let mut v = VtkSeries::new(dir)?;
        v.write(0, sim.clock().time, &sim.grains())?;
        Some(v)
    } else {
        None
    };
    drive(sim, scenario, dir, pictures, series, vtk)
}

/// Continues a run from a checkpoint file, writing into `out` (default: the run directory the
/// checkpoint lies in). The series rows up to the checkpoint are copied from that run's
/// `series.csv` (or its temporary, after a kill), so the outputs match an uninterrupted run.
///
/// # Errors
/// [`CliError::Input`] for an unreadable or inconsistent checkpoint, else as [`run_file`].
pub fn resume_file(path: &Path, out: Option<&Path>) -> Result<PathBuf, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        CliError::Input(format!(
            "{}: cannot read the checkpoint: {e}",
            path.display()
        ))
    })?;
    let cp: Checkpoint = serde_json::from_str(&text)
        .map_err(|e| CliError::Input(format!("{}: not a checkpoint: {e}", path.display())))?;
    let source = path
        .parent()
        .and_then(Path::parent)
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let dir = out.map_or_else(|| source.clone(), Path::to_path_buf);
    check_writable(&dir)?;
    let _lock = lock_dir(&dir)?;
    install_interrupt_handler();
    let failure = match cp.scenario.dimension {
        2 => resume::<DVec2>(&cp, path, &source, &dir)?.failure,
        _ => resume::<DVec3>(&cp, path, &source, &dir)?.failure,
    };
    match failure {
        Some(f) => Err(CliError::Physical(format!("{}: {f}", path.display()))),
        None => Ok(dir),
    }
}

fn resume<V: Vector>(
    cp: &Checkpoint,
    path: &Path,
    source: &Path,
    dir: &Path,
) -> Result<RunResult<V>, CliError> {
    let mut sim = Simulation::<V>::resume(cp)
        .map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
    sim.set_cancel(interrupt_token());
    std::fs::create_dir_all(dir).map_err(|e| CliError::Io(format!("{}: {e}", dir.display())))?;
    // The rows written before the checkpoint, from the finished or the interrupted file.
    let earlier = [
        source.join("series.csv"),
        crate::output::temporary_name(&source.join("series.csv")),
    ]
    .into_iter()
    .find_map(|p| std::fs::read_to_string(p).ok());
    let path = dir.join("series.csv");
    let series = match earlier {
        Some(text) => {
            let keep: Vec<&str> = text.lines().take(1 + cp.series_rows as usize).collect();
            SeriesWriter::create_with_lines(&path, &keep)?
        }
        None => SeriesWriter::create::<V>(&path, sim.tracked_grains())?,
    };
    let vtk = if cp.scenario.output.vtk {
        Some(VtkSeries::resume(dir, cp.time)?)
    } else {
        None
    };
    drive(sim, &cp.scenario, dir, true, series, vtk)
}

/// Set by SIGINT or SIGTERM: the relaxation in progress stops within an iteration, and the run
/// loop writes a checkpoint of the step's start and stops.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// The token the long loops poll: raised by the first SIGINT or SIGTERM.
#[must_use]
pub fn interrupt_token() -> Cancel {
    Cancel::on(&INTERRUPTED)
}

/// Exit code of a second interrupt, which ends the process at once (128 + SIGINT, as a shell
/// reports it).
pub const EXIT_SECOND_INTERRUPT: i32 = 130;

/// Installs the SIGINT/SIGTERM handler (once per process; later calls do nothing). The first
/// signal raises [`interrupt_token`]; a second, while the first is being answered, exits at
/// once with [`EXIT_SECOND_INTERRUPT`] and writes nothing more.
pub fn install_interrupt_handler() {
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            std::process::exit(EXIT_SECOND_INTERRUPT);
        }
    });
}

/// Steps `sim` to its end (or a failure, or an interrupt), streaming the series, writing
/// snapshots and checkpoints, then the final outputs.
///
/// A write that fails ends the run with [`CliError::Io`]: the series is put in place with the
/// rows written so far (or, if that fails too, its temporary is removed), the files completed
/// before stay as they were, and `summary.json` says `write_failed` and lists them, if it can
/// still be written.
fn drive<V: Vector>(
    mut sim: Simulation<V>,
    scenario: &Scenario,
    dir: &Path,
    pictures: bool,
    series: SeriesWriter,
    vtk: Option<VtkSeries>,
) -> Result<RunResult<V>, CliError> {
    let start = Instant::now();
    let result = drive_steps(&mut sim, scenario, dir, pictures, series, vtk, start);
    if let Err(CliError::Io(message)) = &result {
        let clock = sim.clock();
        let summary = summarise(
            &sim,
            scenario,
            dir,
            Ending {
                status: "write_failed",
                grains: sim.grains().len(),
                steps: clock.step,
                time: clock.time,
                wall_time_s: start.elapsed().as_secs_f64(),
                failure: None,
                error: Some(message.clone()),
            },
        );
        // Best effort: the disk that refused the last write may refuse this one too.
        let _ = write_json(&dir.join("summary.json"), &summary);
    }
    result
}

/// How a run ended, for its [`Summary`].
struct Ending<'a> {
    status: &'static str,
    grains: usize,
    steps: u64,
    time: f64,
    wall_time_s: f64,
    failure: Option<&'a StepFailure>,
    error: Option<String>,
}

/// The summary of `sim` as it ended, listing the outputs now in `dir`.
fn summarise<V: Vector>(
    sim: &Simulation<V>,
    scenario: &Scenario,
    dir: &Path,
    end: Ending<'_>,
) -> Summary {
    let stats = sim.stats();
    Summary {
        name: scenario.name().to_string(),
        dimension: V::DIM,
        status: end.status.to_string(),
        converged: scenario
            .relaxation
            .is_some()
            .then_some(end.failure.is_none()),
        grains: end.grains,
        steps: end.steps,
        time: end.time,
        wall_time_s: end.wall_time_s,
        threads: rayon::current_num_threads(),
        max_overlap: stats.max_overlap,
        momentum: stats.momentum.to_vec(),
        com: stats.centre_of_mass.to_vec(),
        relaxation_iterations: sim.relaxation_stats().total_iterations,
        integration_substeps: sim.integration_stats().map(|s| s.total_substeps),
        outputs: OUTPUT_NAMES
            .iter()
            .chain(&["png"])
            .filter(|&&n| n != "summary.json" && dir.join(n).exists())
            .map(|&n| n.to_string())
            .collect(),
        error: end.error,
    }
}

/// [`drive`]'s steps and outputs; the series writer is dropped (finished or removed) on an
/// early return.
fn drive_steps<V: Vector>(
    sim: &mut Simulation<V>,
    scenario: &Scenario,
    dir: &Path,
    pictures: bool,
    mut series: SeriesWriter,
    mut vtk: Option<VtkSeries>,
    start: Instant,
) -> Result<RunResult<V>, CliError> {
    let png_every = scenario.output.png_every.filter(|_| pictures);
    if png_every.is_some() {
        std::fs::create_dir_all(dir.join("png"))
            .map_err(|e| CliError::Io(format!("{}: {e}", dir.join("png").display())))?;
    }
    let checkpoint_every = scenario.output.checkpoint_every;
    let progress = progress_bar(sim.steps());
    progress.set_position(sim.clock().step);
    tracing::info!(
        "{}: {} steps, {} grains, plan {:?}",
        scenario.name(),
        sim.steps(),
        scenario.grains.len(),
        sim.plan()
    );
    let first_step = sim.clock().step;
    let mut failure = None;
    let mut interrupted = false;
    while !sim.is_finished() {
        if INTERRUPTED.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        match sim.step() {
            Ok(()) => {}
            // Abandoned mid-step: the simulation is back at the step's start.
            Err(f) if f.is_interrupted() => {
                interrupted = true;
                break;
            }
            Err(f) => {
                failure = Some(f);
                break;
            }
        }
        let rows = sim.drain_series();
        series.write(&rows)?;
        let clock = sim.clock();
        if let Some(v) = &mut vtk
            && !rows.is_empty()
        {
            v.write(clock.step, clock.time, &sim.grains())?;
        }
        if let Some(k) = png_every
            && clock.step.is_multiple_of(k)
        {
            let path = dir.join(format!("png/colony_{:08}.png", clock.step));
            draw_colony(&path, scenario.name(), clock.time, &sim.grains())?;
        }
        if let Some(k) = checkpoint_every
            && clock.step.is_multiple_of(k)
            && !sim.is_finished()
        {
            write_checkpoint(sim, scenario, dir, &mut series)?;
        }
        if clock.step.is_multiple_of(16) || sim.is_finished() {
            let rate = (clock.step - first_step) as f64 / start.elapsed().as_secs_f64().max(1e-9);
            progress.set_position(clock.step);
            progress.set_message(format!(
                "t = {:.4}  grains {}  {rate:.0} steps/s",
                clock.time,
                sim.stats().grains
            ));
        }
    }
    progress.finish_and_clear();
    let wall_time_s = start.elapsed().as_secs_f64();
    let checkpoint = if interrupted {
        Some(write_checkpoint(sim, scenario, dir, &mut series)?)
    } else {
        None
    };
    series.finish()?;

    let clock = sim.clock();
    let (grains, time, steps) = if failure.is_some() {
        (sim.last_good_grains(), clock.previous, clock.step - 1)
    } else {
        (sim.grains(), clock.time, clock.step)
    };
    let file = GrainsFile::new(time, &grains);
    let status = match (&failure, interrupted) {
        (None, false) => "completed",
        (None, true) => "interrupted",
        (Some(StepFailure::NotConverged { .. }), _) => "not_converged",
        (Some(StepFailure::NonFinite { .. }), _) => "non_finite",
        (Some(StepFailure::Unstable { .. }), _) => "unstable",
        (Some(StepFailure::Interrupted { .. }), _) => "interrupted",
    };
    if failure.is_some() {
        write_json(&dir.join("last_good.json"), &file)?;
    } else if !interrupted {
        write_json(&dir.join("final.json"), &file)?;
    }
    if pictures && !interrupted {
        draw_run(dir, scenario.name(), time, &grains)?;
    }
    // Last, so that it lists every other output as complete.
    let summary = summarise(
        sim,
        scenario,
        dir,
        Ending {
            status,
            grains: grains.len(),
            steps,
            time,
            wall_time_s,
            failure: failure.as_ref(),
            error: failure.as_ref().map(ToString::to_string),
        },
    );
    write_json(&dir.join("summary.json"), &summary)?;
    if let Some(path) = checkpoint {
        return Err(CliError::Interrupted(format!(
            "interrupted at step {} (t = {time}); resume with `colony resume {}`",
            clock.step,
            path.display()
        )));
    }
    Ok(RunResult {
        summary,
        grains,
        failure,
    })
}

/// Writes `DIR/checkpoints/checkpoint_NNNNNNNN.json` (after flushing the series, which it
/// counts), atomically.
fn write_checkpoint<V: Vector>(
    sim: &Simulation<V>,
    scenario: &Scenario,
    dir: &Path,
    series: &mut SeriesWriter,
) -> Result<PathBuf, CliError> {
    let started = Instant::now();
    series.flush()?;
    let folder = dir.join("checkpoints");
    std::fs::create_dir_all(&folder)
        .map_err(|e| CliError::Io(format!("{}: {e}", folder.display())))?;
    let path = folder.join(format!("checkpoint_{:08}.json", sim.clock().step));
    let cp = sim.checkpoint(scenario, series.rows());
    let text =
        serde_json::to_string(&cp).map_err(|e| CliError::Io(format!("{}: {e}", path.display())))?;
    write_atomic(&path, text.as_bytes())?;
    tracing::info!(
        "checkpoint {}: {} grains, {} bytes in {:.3} s",
        path.display(),
        cp.grains.len(),
        text.len(),
        started.elapsed().as_secs_f64()
    );
    Ok(path)
}

/// `colony.png` (the grains, to scale, coloured by generation) and `series.png`.
fn draw_run<V: Vector>(
    dir: &Path,
    name: &str,
    time: f64,
    grains: &[GrainState<V>],
) -> Result<(), CliError> {
    draw_colony(&dir.join("colony.png"), name, time, grains)?;
    draw_series(dir)
}

/// A progress bar on stderr, drawn only when stdout is a terminal.
pub(crate) fn progress_bar(steps: u64) -> ProgressBar {
    if !std::io::stdout().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(steps);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// The grains to scale, coloured by generation, into the PNG `path` (written atomically).
///
/// # Errors
/// [`CliError::Io`] if the picture cannot be drawn or written.
pub fn draw_colony<V: Vector>(
    path: &Path,
    name: &str,
    time: f64,
    grains: &[GrainState<V>],
) -> Result<(), CliError> {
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
    plot::save_discs(
        path,
        &format!("{name}{projection}"),
        &format!(
            "t = {}, {}, coloured by generation (dark: 0, yellow: {max_generation})",
            Num(time),
            crate::inspect::counted(grains.len() as u64, "grain")
        ),
        &discs,
    )
}

/// `series.png`: the plots of `colony render`, from the `series.csv` just written.
fn draw_series(dir: &Path) -> Result<(), CliError> {
    let csv = dir.join("series.csv");
    let text = std::fs::read_to_string(&csv)
        .map_err(|e| CliError::Io(format!("{}: {e}", csv.display())))?;
    crate::render::series_plots(&text, &csv, &dir.join("series.png"))
}
