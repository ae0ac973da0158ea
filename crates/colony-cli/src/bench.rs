//! `colony bench`: the scaling benchmarks of `docs/performance.md`.
//!
//! Four parts, each written as a CSV (and a PNG where a curve says more) into the output
//! directory:
//! * `memory.csv` — peak resident memory per grain of a simulation of `--memory` grains through
//!   two steps on a loose lattice, and of a tenth as many relaxed by `interior_point` from a
//!   squeezed one (each a child process, so nothing else is resident);
//! * `scaling.csv`, `scaling.png` — on dense random packings of each `--sizes` N: contact
//!   detection (cell grid, incidence table, colouring) and one relaxation sweep (`jacobi`,
//!   `pgs`), on 1 and 2 threads (rayon pools, alternating repeat by repeat), median of repeats:
//!   seconds, grain updates per second, speed-up; each packing once in its random order and once
//!   sorted along a Z-order curve ([`spatial_order`]); and `ceilings.csv`, what the machine
//!   gives any loop on 2 threads, measured the same way: STREAM's triad over about as many bytes
//!   as a sweep of the largest N streams (memory bandwidth), and multiply–add chains in registers
//!   (arithmetic);
//! * `packing.csv` — one dense random packing of `--packing` discs relaxed to 1e-3 of the mean
//!   radius by each solver (the candidate list rebuilt as in a run): wall time, sweeps, cost
//!   `Σ m |Δx|²` against the lowest found, packing fraction;
//! * `colony.csv`, `colony.png` — the `--colony` scene grown step by step by each of
//!   `--solvers`, each until the scene's end or `--budget` seconds: grains, relaxation iterations
//!   and wall time of every step.
//!
//! Wall times are medians of a few repeats, measured with `Instant` on whatever the machine is
//! doing: compare the rows of one run, not runs of different days.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use colony_ecs::Simulation;
use colony_kernel::budding::uniform;
use colony_kernel::geometry::{
    ContactList, grid_pairs, max_overlap, packing_fraction, spatial_order,
};
use colony_kernel::relaxation::{Method, RelaxParams, Relaxer};
use colony_kernel::{DVec2, DVec3, Vector, ball_mass};
use colony_scenario::{GrainSpec, Scenario, Solver};
use plotters::prelude::RGBColor;
use rayon::prelude::*;

use crate::CliError;
use crate::output::write_atomic;
use crate::plot::{self, Curve, Legend, Mark, PALETTE, Panel};

/// What to run.
#[derive(Clone, Debug)]
pub struct BenchArgs {
    /// Grain counts of the scaling part.
    pub sizes: Vec<usize>,
    /// Discs of the dense-packing comparison (0: skip).
    pub packing: usize,
    /// The solvers the dense-packing comparison runs, in this order.
    pub packing_solvers: Vec<PackingSolver>,
    /// Grains of the memory probe (0: skip).
    pub memory: usize,
    /// The scene of the growth part (none: skip).
    pub colony: Option<PathBuf>,
    /// The solvers the growth part compares.
    pub solvers: Vec<Solver>,
    /// Wall-time budget of each growth run, in seconds.
    pub budget_s: f64,
    /// Output directory.
    pub out: PathBuf,
}

/// Sweeps timed beyond the first in the scaling part.
const SWEEPS: u32 = 4;

/// Target packing fraction of the random packings (heavily overlapping, as in the issue).
const PHI: f64 = 0.9;

/// `n` discs of radius `0.5 · (0.8 … 1.2)` at uniform random centres in a square whose side
/// makes `Σ π r² / side² = PHI`. Counter-based randomness: the same `n` gives the same packing.
#[must_use]
pub fn dense_packing(n: usize, seed: u64) -> (Vec<DVec2>, Vec<f64>) {
    let radii: Vec<f64> = (0..n as u64)
        .map(|k| 0.5 * (0.8 + 0.4 * uniform(seed, k, 0, 2)))
        .collect();
    let area: f64 = radii.iter().map(|r| std::f64::consts::PI * r * r).sum();
    let side = (area / PHI).sqrt();
    let x = (0..n as u64)
        .map(|k| DVec2::new(side * uniform(seed, k, 0, 0), side * uniform(seed, k, 0, 1)))
        .collect();
    (x, radii)
}

/// The mass-weighted squared displacement `Σ m |x − x₀|²` that the relaxation minimises.
#[must_use]
pub fn displacement_cost(x: &[DVec2], x0: &[DVec2], m: &[f64]) -> f64 {
    x.iter()
        .zip(x0)
        .zip(m)
        .map(|((a, b), m)| m * (*a - *b).length_squared())
        .sum()
}

/// What [`relax_packing`] did.
#[derive(Clone, Debug)]
pub struct PackingRelax {
    /// Final positions.
    pub positions: Vec<DVec2>,
    /// Sweeps over all rebuilds.
    pub sweeps: u64,
    /// Pair visits over all rebuilds.
    pub pair_visits: u64,
    /// Contact-list builds.
    pub builds: u32,
    /// Whether the largest overlap, over a fresh list of every touching pair, is within the
    /// tolerance.
    pub converged: bool,
    /// Wall time, list builds included.
    pub wall_s: f64,
}

/// Relaxes `x0` from scratch as a run does: a cell-grid candidate list with a skin of half the
/// largest radius, relaxed to `tolerance`; then a fresh list of the touching pairs checks the
/// result, and while grains have met pairs the list did not hold, it is rebuilt and relaxed again
/// (at most 50 such builds; `cap` sweeps per relaxation). `Fire` also stops once a grain has
/// moved half the skin, and goes on, its motion kept, on a list rebuilt there (those builds are
/// counted but not capped: its sweeps are, at `cap` in all).
#[must_use]
pub fn relax_packing(
    x0: &[DVec2],
    r: &[f64],
    m: &[f64],
    method: Method,
    factor: f64,
    tolerance: f64,
    cap: u32,
) -> PackingRelax {
    let t = Instant::now();
    let skin = 0.5 * r.iter().copied().fold(0.0, f64::max);
    let mut x = x0.to_vec();
    let mut d = vec![DVec2::ZERO; x.len()];
    let (mut sweeps, mut visits, mut builds) = (0u64, 0u64, 0u32);
    let mut converged = false;
    let mut relaxer = Relaxer::new();
    let mut checks = 0;
    let mut fire_sweeps = 0;
    while checks < 50 {
        let contacts = ContactList::new(x.len(), grid_pairs(&x, r, skin));
        builds += 1;
        let params = RelaxParams {
            method,
            warm_start: 0.0,
            travel: 0.5 * skin,
            cancel: crate::run::interrupt_token(),
            ..RelaxParams::jacobi(tolerance, cap - fire_sweeps, factor)
        };
        let report = relaxer.relax(&mut x, &mut d, r, m, &contacts, &params);
        if params.cancel.requested() {
            break;
        }
        sweeps += u64::from(report.iterations);
        visits += report.pair_visits;
        if report.outran {
            fire_sweeps += report.iterations;
            continue;
        }
        fire_sweeps = 0;
        checks += 1;
        let (worst, _) = max_overlap(&x, r, &grid_pairs(&x, r, 0.0));
        if !report.converged {
            break;
        }
        if worst <= tolerance {
            converged = true;
            break;
        }
    }
    PackingRelax {
        positions: x,
        sweeps,
        pair_visits: visits,
        builds,
        converged,
        wall_s: t.elapsed().as_secs_f64(),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn pool(threads: usize) -> Result<rayon::ThreadPool, CliError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CliError::Io(format!("thread pool: {e}")))
}

/// Runs every part into `args.out`.
///
/// # Errors
/// [`CliError::Io`] if an output cannot be written, [`CliError::Input`] for a bad scene.
pub fn run(args: &BenchArgs) -> Result<(), CliError> {
    crate::run::install_interrupt_handler();
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::Io(format!("{}: {e}", args.out.display())))?;
    if args.memory > 0 {
        memory(args.memory, &args.out)?;
    }
    if !args.sizes.is_empty() {
        scaling(&args.sizes, &args.out)?;
    }
    if args.packing > 0 {
        packing(args.packing, &args.packing_solvers, &args.out)?;
    }
    if let Some(scene) = &args.colony {
        colony(scene, &args.solvers, args.budget_s, &args.out)?;
    }
    Ok(())
}

/// `colony bench --memory-probe N` in a child: prints the resident kilobytes before set-up,
/// the peak while a simulation of `n` grains on a hexagonal lattice (contact detection and
/// relaxation scheduled) takes two steps, and the steps it took. The lattice is loose (no
/// contact, `pgs`: what the simulation holds) or, if `squeezed`, every neighbour overlaps by
/// 2 % of a diameter (`interior_point`, which relaxes it: its working memory, the factor,
/// included).
///
/// # Errors
/// [`CliError::Input`] if the simulation cannot be set up.
pub fn memory_probe(n: usize, squeezed: bool) -> Result<(), CliError> {
    let before = resident_kib();
    let (_, solver) = probe_kind(squeezed);
    let grains: Vec<GrainSpec> = probe_lattice(n, squeezed)
        .into_iter()
        .map(|position| GrainSpec {
            id: None,
            position: position.to_vec(),
            velocity: None,
            radius: 0.5,
            mass: None,
            growth: None,
            parent: None,
            generation: 0,
            birth_time: None,
            bud_state: None,
        })
        .collect();
    let mut scenario = Scenario::from_json(
        &format!(
            r#"{{"dimension": 2, "time": {{"dt": 0.01, "t_end": 0.02}},
                "grains": [{{"position": [0, 0], "radius": 0.5}}],
                "relaxation": {{"solver": "{solver}", "tolerance": 1e-6}}}}"#
        ),
        "memory-probe",
    )
    .map_err(|e| CliError::Input(e.to_string()))?;
    scenario.grains = grains;
    let mut sim = Simulation::<DVec2>::new(&scenario).map_err(|e| CliError::Input(e.0))?;
    drop(scenario);
    // Reset the peak to the current resident size: the setup's transient copies do not count.
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    while !sim.is_finished() {
        sim.step()
            .map_err(|e| CliError::Physical(format!("memory probe: {e}")))?;
    }
    println!("{before} {} {}", peak_kib(), sim.clock().step);
    Ok(())
}

/// The memory probe's `n` centres of discs of diameter 1, row by row on a hexagonal lattice about
/// `√n` wide: 1.1 apart along a row and rows 0.95 apart (no two touch: the nearest are 1.098
/// apart), or, if `squeezed`, every neighbour 0.98 apart (each overlaps by 2 % of a diameter).
fn probe_lattice(n: usize, squeezed: bool) -> Vec<[f64; 2]> {
    let side = (n as f64).sqrt().ceil() as usize;
    let (dx, dy) = if squeezed {
        (0.98, 0.98 * 0.75f64.sqrt())
    } else {
        (1.1, 0.95)
    };
    (0..n)
        .map(|k| {
            let (row, col) = (k / side, k % side);
            let shift = if row % 2 == 0 { 0.0 } else { dx / 2.0 };
            [dx * col as f64 + shift, dy * row as f64]
        })
        .collect()
}

/// The memory probe's lattice and solver.
fn probe_kind(squeezed: bool) -> (&'static str, &'static str) {
    if squeezed {
        ("squeezed", "interior_point")
    } else {
        ("loose", "pgs")
    }
}

/// `VmRSS` of this process, in KiB (0 where `/proc` is missing).
fn resident_kib() -> u64 {
    status_kib("VmRSS:")
}

/// `VmHWM` of this process, in KiB (0 where `/proc` is missing).
fn peak_kib() -> u64 {
    status_kib("VmHWM:")
}

fn status_kib(key: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(key))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

/// The memory part: the loose lattice of `n` grains (what a simulation holds), then a squeezed
/// one of `n / 10` relaxed by `interior_point` (with a solver's working memory), each in a child.
fn memory(n: usize, out: &Path) -> Result<(), CliError> {
    let exe = std::env::current_exe().map_err(|e| CliError::Io(e.to_string()))?;
    let mut csv = String::from("grains,lattice,solver,baseline_kib,peak_kib,bytes_per_grain\n");
    for (grains, squeezed) in [(n, false), ((n / 10).max(1), true)] {
        let mut cmd = Command::new(&exe);
        cmd.args(["bench", "--memory-probe", &grains.to_string()]);
        let tunables = std::env::var("GLIBC_TUNABLES").ok();
        cmd.env("GLIBC_TUNABLES", pinned_tunables(tunables.as_deref()));
        if squeezed {
            cmd.arg("--memory-probe-squeezed");
        }
        let output = probe_output(cmd)?;
        let text = String::from_utf8_lossy(&output.stdout);
        let mut it = text
            .split_whitespace()
            .map(|v| v.parse::<u64>().unwrap_or(0));
        let (before, peak) = (it.next().unwrap_or(0), it.next().unwrap_or(0));
        if !output.status.success() || peak == 0 {
            return Err(CliError::Io(format!(
                "memory probe failed: {}",
                String::from_utf8_lossy(&output.stderr)
            )));
        }
        // The peak is a step's: a probe that took no step measured only the set-up.
        let steps = it.next().unwrap_or(0);
        if steps != 2 {
            return Err(CliError::Io(format!(
                "memory probe: {steps} steps taken, not 2"
            )));
        }
        let per_grain = peak.saturating_sub(before) as f64 * 1024.0 / grains as f64;
        let (lattice, solver) = probe_kind(squeezed);
        eprintln!(
            "memory: {grains} grains, {lattice} lattice, {solver}: peak {peak} KiB, \
             {per_grain:.0} bytes per grain"
        );
        let _ = writeln!(
            csv,
            "{grains},{lattice},{solver},{before},{peak},{per_grain:.1}"
        );
    }
    write_atomic(&out.join("memory.csv"), csv.as_bytes())
}

/// The memory probe child's output, polling for an interrupt every 50 ms while it runs (and
/// killing it on one).
fn probe_output(mut cmd: Command) -> Result<std::process::Output, CliError> {
    let io = |e: std::io::Error| CliError::Io(format!("memory probe: {e}"));
    let mut child = cmd
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(io)?;
    while child.try_wait().map_err(io)?.is_none() {
        if let Err(e) = answer_interrupt() {
            let _ = child.kill();
            let _ = child.wait();
            return Err(e);
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.wait_with_output().map_err(io)
}

/// glibc's tunables for the memory probe's child: `tunables` (the parent's, if any) with the
/// mmap threshold held at glibc's initial 128 KiB. glibc otherwise raises the threshold each
/// time a mapped block is freed, so which of the simulation's buffers live in the heap, and
/// how much freed heap stays resident, would depend on what the probe's set-up happened to free
/// first: 382 or 408 bytes per grain for the same simulation code (docs/performance.md,
/// "Memory"). Other allocators ignore the variable.
fn pinned_tunables(tunables: Option<&str>) -> String {
    const PIN: &str = "glibc.malloc.mmap_threshold=131072";
    match tunables {
        Some(t) if !t.is_empty() => format!("{t}:{PIN}"),
        _ => PIN.to_owned(),
    }
}

struct ScalingRow {
    grains: usize,
    /// `random` (as generated) or `morton` (sorted along a Z-order curve).
    order: &'static str,
    pairs: usize,
    threads: usize,
    detect_s: f64,
    jacobi_s: f64,
    pgs_s: f64,
}

/// Runs `f` `repeats` times on each of the two pools, alternating repeat by repeat which pool
/// goes first, and returns each pool's results in order. The machine's drift (this project's VM
/// runs the same binary 10–60 % slower from one minute to the next) then falls on both thread
/// counts alike, so their ratio is measured on the same minutes rather than on minutes apart.
/// Each run is preceded by a task on every thread of its pool, so that threads which slept
/// while the other pool ran are awake, as in a run that keeps its pool busy.
///
/// # Errors
/// [`CliError::Interrupted`] once SIGINT or SIGTERM has arrived, polled before every run.
fn alternating<S: Send, T: Send>(
    pools: &[rayon::ThreadPool; 2],
    states: &mut [S; 2],
    repeats: usize,
    f: impl Fn(&mut S) -> T + Sync,
) -> Result<[Vec<T>; 2], CliError> {
    let mut results = [Vec::new(), Vec::new()];
    for rep in 0..repeats {
        for k in [rep % 2, 1 - rep % 2] {
            answer_interrupt()?;
            let state = &mut states[k];
            pools[k].broadcast(|_| ());
            let t = pools[k].install(|| f(state));
            results[k].push(t);
        }
    }
    Ok(results)
}

/// [`CliError::Interrupted`] once SIGINT or SIGTERM has arrived: every part polls it between its
/// runs, and its solvers poll the same token ([`crate::run::interrupt_token`]) every iteration.
fn answer_interrupt() -> Result<(), CliError> {
    if crate::run::interrupt_token().requested() {
        return Err(CliError::Interrupted(
            "bench interrupted; the parts it had finished are written, the rest are not"
                .to_string(),
        ));
    }
    Ok(())
}

/// STREAM's triad `c = a + 1.5 b` over arrays of `len` values on 1 and 2 threads,
/// alternating: the median seconds of one pass on each, and the bytes a pass counts (24 a
/// value, STREAM's convention: the write-allocate read of `c` is not counted).
fn triad(
    pools: &[rayon::ThreadPool; 2],
    len: usize,
    repeats: usize,
) -> Result<([f64; 2], f64), CliError> {
    let (a, b) = (vec![1.0_f64; len], vec![2.0_f64; len]);
    let mut cs = [vec![0.0_f64; len], vec![0.0_f64; len]];
    let pass = |c: &mut Vec<f64>| {
        let t = Instant::now();
        c.par_iter_mut()
            .zip(a.par_iter().zip(&b))
            .with_min_len(1 << 16)
            .for_each(|(c, (a, b))| *c = a + 1.5 * b);
        t.elapsed().as_secs_f64()
    };
    alternating(pools, &mut cs, 1, pass)?;
    let times = alternating(pools, &mut cs, repeats, pass)?.map(median);
    Ok((times, (3 * 8 * len) as f64))
}

/// Independent multiply–add chains that live in registers (16 a task, 64 tasks of `steps`
/// steps each), on 1 and 2 threads, alternating: the median seconds of one pass on each, and
/// the multiply–adds a pass makes. No memory traffic and nothing shared, so its speed-up on 2
/// threads is what the machine gives a loop that is limited by neither.
fn chains(
    pools: &[rayon::ThreadPool; 2],
    steps: usize,
    repeats: usize,
) -> Result<([f64; 2], f64), CliError> {
    const TASKS: usize = 64;
    const CHAINS: usize = 16;
    let pass = |(): &mut ()| {
        let t = Instant::now();
        let sum: f64 = (0..TASKS)
            .into_par_iter()
            .map(|task| {
                let (m, c) = std::hint::black_box((0.999_999_9, 1e-9));
                let mut x = [task as f64; CHAINS];
                for _ in 0..steps {
                    for x in &mut x {
                        *x = *x * m + c;
                    }
                }
                x.iter().sum::<f64>()
            })
            .sum();
        std::hint::black_box(sum);
        t.elapsed().as_secs_f64()
    };
    alternating(pools, &mut [(), ()], 1, pass)?;
    let times = alternating(pools, &mut [(), ()], repeats, pass)?.map(median);
    Ok((times, (TASKS * CHAINS * steps) as f64))
}

fn scaling(sizes: &[usize], out: &Path) -> Result<(), CliError> {
    let pools = [pool(1)?, pool(2)?];
    // What the machine gives any loop on 2 threads, beside which the sweeps' speed-ups are
    // read: the triad over 8 values a grain of the largest N (at 10⁶ grains 192 MB a pass,
    // about what one Jacobi sweep streams there, six times this machine's L3), and 128
    // multiply–adds a grain of it.
    let largest = sizes.iter().max().copied().unwrap_or(0).max(512);
    let mut csv = String::from("loop,threads,work,seconds,giga_per_s,speedup\n");
    for (name, (times, work)) in [
        ("triad_bytes", triad(&pools, 8 * largest, 21)?),
        ("chain_multiply_adds", chains(&pools, largest / 8, 21)?),
    ] {
        for (k, &t) in times.iter().enumerate() {
            let rate = work / t / 1e9;
            let speedup = times[0] / t;
            eprintln!(
                "ceilings: {name} on {} thread(s): {rate:.2}e9 a second, speed-up {speedup:.3}",
                k + 1
            );
            let _ = writeln!(
                csv,
                "{name},{},{work},{t:.4e},{rate:.4},{speedup:.3}",
                k + 1
            );
        }
    }
    write_atomic(&out.join("ceilings.csv"), csv.as_bytes())?;
    let mut rows = Vec::new();
    for &n in sizes {
        let (x, r) = dense_packing(n, 1);
        // The same discs along a Z-order curve over cells of one largest diameter.
        let sorted = spatial_order(&x, 1.2);
        let xs: Vec<DVec2> = sorted.iter().map(|&k| x[k as usize]).collect();
        let rs: Vec<f64> = sorted.iter().map(|&k| r[k as usize]).collect();
        let repeats = (2_000_000 / n.max(1)).clamp(7, 21);
        for (order, x, r) in [("random", &x, &r), ("morton", &xs, &rs)] {
            let m: Vec<f64> = r.iter().map(|&r| ball_mass::<DVec2>(r, 1.0)).collect();
            let (x, r) = (x.as_slice(), r.as_slice());
            // Detection as the sweeps use it: the incidence table and the colouring, which the
            // list builds on first use, are timed with the grid.
            let mut lists = [(); 2].map(|()| ContactList::new(0, Vec::new()));
            let detect = alternating(&pools, &mut lists, repeats, |contacts| {
                let t = Instant::now();
                *contacts = ContactList::new(n, grid_pairs(x, r, 0.0));
                let _ = (contacts.incidence(), contacts.colours());
                t.elapsed().as_secs_f64()
            })?;
            let [contacts, _] = lists;
            // The marginal cost of a sweep: (t(1 + SWEEPS) − t(1)) / SWEEPS, so the per-call
            // set-up (buffers sized, the first measure) is not counted; one relaxer per pool
            // for all repeats, warmed up by an untimed call, as in a run.
            let sweep = |method: Method| {
                let timed = |relaxer: &mut Relaxer<DVec2>, sweeps: u32| {
                    let params = RelaxParams {
                        method,
                        warm_start: 0.0,
                        cancel: crate::run::interrupt_token(),
                        ..RelaxParams::jacobi(0.0, sweeps, 0.5)
                    };
                    let mut y = x.to_vec();
                    let mut d = vec![DVec2::ZERO; n];
                    let t = Instant::now();
                    relaxer.relax(&mut y, &mut d, r, &m, &contacts, &params);
                    t.elapsed().as_secs_f64()
                };
                let mut relaxers = [Relaxer::new(), Relaxer::new()];
                alternating(&pools, &mut relaxers, 1, |relaxer| timed(relaxer, 1))?;
                let times = alternating(&pools, &mut relaxers, repeats, |relaxer| {
                    (timed(relaxer, 1), timed(relaxer, 1 + SWEEPS))
                })?;
                // A sweep cut short by an interrupt is not timed.
                answer_interrupt()?;
                Ok::<_, CliError>(times.map(|times| {
                    let (one, more): (Vec<f64>, Vec<f64>) = times.into_iter().unzip();
                    (median(more) - median(one)) / f64::from(SWEEPS)
                }))
            };
            let (jacobi, pgs) = (sweep(Method::Jacobi)?, sweep(Method::Pgs)?);
            for (k, detect) in detect.into_iter().enumerate() {
                let row = ScalingRow {
                    grains: n,
                    order,
                    pairs: contacts.pairs.len(),
                    threads: k + 1,
                    detect_s: median(detect),
                    jacobi_s: jacobi[k],
                    pgs_s: pgs[k],
                };
                eprintln!(
                    "scaling: N {n}, {order} order, {} thread(s): detect {:.3e} s, jacobi sweep {:.3e} s, pgs sweep {:.3e} s",
                    row.threads, row.detect_s, row.jacobi_s, row.pgs_s
                );
                rows.push(row);
            }
        }
    }
    let mut csv = String::from(
        "grains,order,pairs,threads,detect_s,jacobi_sweep_s,pgs_sweep_s,jacobi_grain_updates_per_s,pgs_grain_updates_per_s,speedup_detect,speedup_jacobi,speedup_pgs\n",
    );
    for row in &rows {
        let one = rows
            .iter()
            .find(|o| o.grains == row.grains && o.order == row.order && o.threads == 1)
            .unwrap_or(row);
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.4e},{:.4e},{:.4e},{:.4e},{:.4e},{:.3},{:.3},{:.3}",
            row.grains,
            row.order,
            row.pairs,
            row.threads,
            row.detect_s,
            row.jacobi_s,
            row.pgs_s,
            row.grains as f64 / row.jacobi_s,
            row.grains as f64 / row.pgs_s,
            one.detect_s / row.detect_s,
            one.jacobi_s / row.jacobi_s,
            one.pgs_s / row.pgs_s,
        );
    }
    write_atomic(&out.join("scaling.csv"), csv.as_bytes())?;
    let curve =
        |label: &str, order: &str, threads: usize, f: fn(&ScalingRow) -> f64, color: RGBColor| {
            Curve::new(
                format!("{label}, {order} order, {threads} thread(s)"),
                rows.iter()
                    .filter(|r| r.threads == threads && r.order == order)
                    .map(|r| (r.grains as f64, f(r)))
                    .collect(),
                color,
                match (threads, order) {
                    (1, "morton") => Mark::Circles,
                    (_, "morton") => Mark::Squares,
                    _ => Mark::Line,
                },
            )
        };
    type Series = (
        &'static str,
        &'static str,
        usize,
        fn(&ScalingRow) -> f64,
        RGBColor,
    );
    let curves = |series: &[Series]| -> Vec<Curve> {
        series
            .iter()
            .map(|&(label, order, threads, f, color)| curve(label, order, threads, f, color))
            .collect()
    };
    let jacobi_rate: fn(&ScalingRow) -> f64 = |r| r.grains as f64 / r.jacobi_s;
    let pgs_rate: fn(&ScalingRow) -> f64 = |r| r.grains as f64 / r.pgs_s;
    let time = Panel {
        title: "dense random packings, sorted: time per operation".into(),
        x_label: "grains N".into(),
        y_label: "seconds (median)".into(),
        curves: curves(&[
            ("contact detection", "morton", 1, |r| r.detect_s, PALETTE[0]),
            ("contact detection", "morton", 2, |r| r.detect_s, PALETTE[0]),
            ("jacobi sweep", "morton", 1, |r| r.jacobi_s, PALETTE[1]),
            ("jacobi sweep", "morton", 2, |r| r.jacobi_s, PALETTE[1]),
            ("pgs sweep", "morton", 1, |r| r.pgs_s, PALETTE[2]),
            ("pgs sweep", "morton", 2, |r| r.pgs_s, PALETTE[2]),
        ]),
        log_x: true,
        log_y: true,
        legend: Legend::UpperLeft,
    };
    let rate = Panel {
        title: "grain updates per second (one sweep)".into(),
        x_label: "grains N".into(),
        y_label: "grain updates / s".into(),
        curves: curves(&[
            ("jacobi", "morton", 1, jacobi_rate, PALETTE[1]),
            ("jacobi", "morton", 2, jacobi_rate, PALETTE[1]),
            ("jacobi", "random", 1, jacobi_rate, PALETTE[3]),
            ("pgs", "morton", 1, pgs_rate, PALETTE[2]),
            ("pgs", "morton", 2, pgs_rate, PALETTE[2]),
        ]),
        log_x: true,
        log_y: true,
        legend: Legend::LowerLeft,
    };
    plot::save_panels(&out.join("scaling.png"), (1400, 600), (1, 2), &[time, rate])
}

/// A solver of the dense-packing comparison: its name, method and relaxation factor.
pub type PackingSolver = (&'static str, Method, f64);

/// The dense-packing comparison's solvers, each once: plain Jacobi at the factor 0.5 that issue
/// #3's target names, every other at 1.
pub const PACKING_SOLVERS: [PackingSolver; 8] = [
    ("jacobi", Method::Jacobi, 0.5),
    ("jacobi_averaged", Method::JacobiAveraged, 1.0),
    ("gauss_seidel", Method::GaussSeidel, 1.0),
    ("pgs", Method::Pgs, 1.0),
    ("apgd", Method::Apgd, 1.0),
    ("mprgp", Method::Mprgp, 1.0),
    ("interior_point", Method::InteriorPoint, 1.0),
    ("fire", Method::Fire, 1.0),
];

/// The solvers of [`PACKING_SOLVERS`] that `names` names, in their order; all of them for no
/// names.
///
/// # Errors
/// [`CliError::Input`] naming the first name that is none of them.
pub fn packing_solvers(names: &[String]) -> Result<Vec<PackingSolver>, CliError> {
    if names.is_empty() {
        return Ok(PACKING_SOLVERS.to_vec());
    }
    names
        .iter()
        .map(|name| {
            PACKING_SOLVERS
                .iter()
                .find(|(known, _, _)| known == name)
                .copied()
                .ok_or_else(|| {
                    let known: Vec<&str> = PACKING_SOLVERS.iter().map(|s| s.0).collect();
                    CliError::Input(format!(
                        "--packing-solvers: unknown solver {name:?} (one of {})",
                        known.join(", ")
                    ))
                })
        })
        .collect()
}

fn packing(n: usize, solvers: &[PackingSolver], out: &Path) -> Result<(), CliError> {
    let (x0, r) = dense_packing(n, 2);
    let m: Vec<f64> = r.iter().map(|&r| ball_mass::<DVec2>(r, 1.0)).collect();
    let mean_r = r.iter().sum::<f64>() / n as f64;
    let cost = |x: &[DVec2]| displacement_cost(x, &x0, &m);
    // Heavy overlaps make the problem far from convex (many non-overlapping states are local
    // minima of the displacement), so there is no one reference state: each answer's cost is
    // reported against the lowest found.
    let mut rows = Vec::new();
    for &(name, method, factor) in solvers {
        let o = relax_packing(&x0, &r, &m, method, factor, 1e-3 * mean_r, 100_000);
        answer_interrupt()?;
        let (worst, _) = max_overlap(&o.positions, &r, &grid_pairs(&o.positions, &r, 0.0));
        eprintln!(
            "packing: {name} {:.3} s, {} sweeps, {} list builds, converged {}",
            o.wall_s, o.sweeps, o.builds, o.converged
        );
        let c = cost(&o.positions);
        let phi = packing_fraction(&o.positions, &r);
        rows.push((name, factor, o, worst, c, phi));
    }
    let best = rows.iter().map(|r| r.4).fold(f64::INFINITY, f64::min);
    let mut csv = format!(
        "# {n} discs, packing fraction {PHI} before, tolerance 1e-3 of the mean radius {mean_r:.4}; \
         cost = sum m |x - x0|^2, against the lowest found ({best:.6e})\n\
         solver,factor,wall_s,sweeps,pair_visits,list_builds,converged,max_overlap_over_r,cost_over_lowest,packing_fraction\n"
    );
    for (name, factor, o, worst, c, phi) in &rows {
        let _ = writeln!(
            csv,
            "{name},{factor},{:.4},{},{},{},{},{:.3e},{:.6},{:.4}",
            o.wall_s,
            o.sweeps,
            o.pair_visits,
            o.builds,
            o.converged,
            worst / mean_r,
            c / best,
            phi,
        );
    }
    write_atomic(&out.join("packing.csv"), csv.as_bytes())
}

fn colony(scene: &Path, solvers: &[Solver], budget_s: f64, out: &Path) -> Result<(), CliError> {
    let base = Scenario::load(scene).map_err(|e| CliError::Input(e.to_string()))?;
    let mut csv = format!(
        "# {} grown by each solver, each stopped after {budget_s} s of wall time\n\
         solver,step,grains,iterations,step_wall_s,total_wall_s\n",
        scene.display()
    );
    let mut iteration_curves = Vec::new();
    let mut wall_curves = Vec::new();
    for (k, &solver) in solvers.iter().enumerate() {
        let mut scenario = base.clone();
        if let Some(r) = scenario.relaxation.as_mut() {
            r.solver = solver;
        }
        let name = serde_json::to_value(solver)
            .ok()
            .and_then(|v| v.as_str().map(String::from))
            .unwrap_or_default();
        let (rows, outcome) = match scenario.dimension {
            2 => grow::<DVec2>(&scenario, budget_s)?,
            _ => grow::<DVec3>(&scenario, budget_s)?,
        };
        let _ = writeln!(csv, "# {name}: {outcome}");
        let mut total = 0.0;
        let mut points_it = Vec::new();
        let mut points_wall = Vec::new();
        for (step, (grains, iterations, wall)) in rows.iter().enumerate() {
            total += wall;
            let _ = writeln!(
                csv,
                "{name},{},{grains},{iterations},{wall:.5},{total:.4}",
                step + 1
            );
            points_it.push((*grains as f64, f64::from((*iterations).max(1))));
            points_wall.push((*grains as f64, total));
        }
        let grains = rows.last().map_or(0, |r| r.0);
        eprintln!(
            "colony: {name}: {} steps, {grains} grains, {total:.2} s, {outcome}",
            rows.len()
        );
        let color = PALETTE[k % PALETTE.len()];
        iteration_curves.push(Curve::new(name.clone(), points_it, color, Mark::Circles));
        wall_curves.push(Curve::new(name, points_wall, color, Mark::Line));
    }
    write_atomic(&out.join("colony.csv"), csv.as_bytes())?;
    let name = base.name();
    let panels = [
        Panel {
            title: format!("{name}: relaxation iterations per step"),
            x_label: "grains".into(),
            y_label: "iterations (at least 1)".into(),
            curves: iteration_curves,
            log_x: true,
            log_y: true,
            legend: Legend::UpperLeft,
        },
        Panel {
            title: format!("{name}: wall time to grow"),
            x_label: "grains".into(),
            y_label: "seconds since the start".into(),
            curves: wall_curves,
            log_x: true,
            log_y: true,
            legend: Legend::UpperLeft,
        },
    ];
    plot::save_panels(&out.join("colony.png"), (1400, 600), (1, 2), &panels)
}

/// Per step: grains, iterations, wall seconds.
type GrowthRow = (usize, u32, f64);

/// Steps the scene until its end, a failure or `budget_s` of wall time; the rows and how the
/// run ended.
fn grow<V: Vector>(
    scenario: &Scenario,
    budget_s: f64,
) -> Result<(Vec<GrowthRow>, String), CliError> {
    let mut sim = Simulation::<V>::new(scenario).map_err(|e| CliError::Input(e.0))?;
    sim.set_cancel(crate::run::interrupt_token());
    let mut rows = Vec::new();
    let mut total = 0.0;
    while !sim.is_finished() {
        if total >= budget_s {
            return Ok((rows, format!("stopped at the {budget_s} s budget")));
        }
        let t = Instant::now();
        let result = sim.step();
        let wall = t.elapsed().as_secs_f64();
        total += wall;
        answer_interrupt()?;
        if let Err(e) = result {
            return Ok((rows, format!("failed: {e}")));
        }
        rows.push((sim.stats().grains, sim.relaxation_stats().iterations, wall));
    }
    Ok((rows, "completed".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packing_fraction_of_a_filled_disc_is_about_its_lattice_density() {
        // Unit discs on a triangular lattice cut to a big circle: π / (2√3) ≈ 0.9069.
        let mut x = Vec::new();
        for row in -60i32..=60 {
            for col in -60i32..=60 {
                let p = DVec2::new(
                    2.0 * f64::from(col) + f64::from(row.rem_euclid(2)),
                    3f64.sqrt() * f64::from(row),
                );
                if p.length() < 100.0 {
                    x.push(p);
                }
            }
        }
        let r = vec![1.0; x.len()];
        let phi = packing_fraction(&x, &r);
        assert!((phi - 0.9069).abs() < 0.01, "{phi}");
    }

    #[test]
    fn dense_packing_has_the_target_fraction_and_is_reproducible() {
        let (x, r) = dense_packing(1000, 3);
        let (y, _) = dense_packing(1000, 3);
        assert_eq!(x, y);
        let area: f64 = r.iter().map(|r| std::f64::consts::PI * r * r).sum();
        let side = x.iter().map(|p| p.x.max(p.y)).fold(0.0, f64::max);
        assert!((area / (side * side) - PHI).abs() < 0.05);
        // Radii uniform in 0.5 · (0.8 … 1.2): a thousand of them reach within 1 % of each end,
        // and their mean is the middle's.
        let (lo, hi) = r
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
        assert!(
            (0.4..0.404).contains(&lo) && (0.596..0.6).contains(&hi),
            "{lo} {hi}"
        );
        let mean = r.iter().sum::<f64>() / 1000.0;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
        assert!(x.iter().all(|p| p.x >= 0.0 && p.y >= 0.0));
    }

    #[test]
    fn the_packing_runs_the_solvers_named_in_their_order_and_refuses_others() {
        let names = |v: &[&str]| v.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
        let picked = packing_solvers(&names(&["fire", "jacobi"])).unwrap();
        assert_eq!(
            picked,
            [("fire", Method::Fire, 1.0), ("jacobi", Method::Jacobi, 0.5)]
        );
        let all: Vec<String> = PACKING_SOLVERS.iter().map(|s| s.0.to_owned()).collect();
        assert_eq!(packing_solvers(&all).unwrap(), PACKING_SOLVERS);
        assert_eq!(packing_solvers(&[]).unwrap(), PACKING_SOLVERS);
        let err = packing_solvers(&names(&["apgd", "multigrid"])).unwrap_err();
        assert!(
            matches!(&err, CliError::Input(m) if m.starts_with(
                "--packing-solvers: unknown solver \"multigrid\" (one of jacobi, jacobi_averaged,"
            )),
            "{err:?}"
        );
    }

    #[test]
    fn the_probe_pins_the_mmap_threshold_after_the_callers_tunables() {
        let pin = "glibc.malloc.mmap_threshold=131072";
        assert_eq!(pinned_tunables(None), pin);
        assert_eq!(pinned_tunables(Some("")), pin);
        // glibc applies tunables in order, so the pin comes last and wins.
        assert_eq!(
            pinned_tunables(Some("glibc.malloc.arena_max=2")),
            format!("glibc.malloc.arena_max=2:{pin}")
        );
    }

    #[test]
    fn the_probe_lattices_are_loose_or_squeezed_by_two_percent() {
        for (squeezed, nearest) in [(false, 0.55f64.hypot(0.95)), (true, 0.98)] {
            let x = probe_lattice(50, squeezed);
            assert_eq!(x.len(), 50);
            assert_eq!(
                &x[..2],
                [[0.0, 0.0], [if squeezed { 0.98 } else { 1.1 }, 0.0]]
            );
            // Every grain's nearest neighbour is `nearest` away; in the middle of the lattice
            // (grain 27: the fourth of seven rows of eight, the last of two) six are, or four
            // in the loose one, whose grains are 1.1 apart along a row and 1.098 across rows.
            let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
            for (k, &a) in x.iter().enumerate() {
                let near = x
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != k)
                    .map(|(_, &b)| d(a, b))
                    .fold(f64::INFINITY, f64::min);
                assert!((near - nearest).abs() < 1e-12, "{squeezed} {k}: {near}");
            }
            let six = x
                .iter()
                .filter(|&&b| (d(x[27], b) - nearest).abs() < 1e-12)
                .count();
            assert_eq!(six, if squeezed { 6 } else { 4 }, "{squeezed}");
        }
    }

    #[test]
    fn the_median_is_the_middle_value_of_an_odd_count() {
        assert_eq!(median(vec![5.0, 1.0, 4.0, 2.0, 3.0]), 3.0);
        assert_eq!(median(vec![9.0, 7.0, 8.0]), 8.0);
    }

    #[test]
    fn the_displacement_cost_is_the_mass_weighted_squared_distance() {
        let x0 = [DVec2::new(1.0, 1.0), DVec2::new(-1.0, 0.0)];
        let x = [DVec2::new(2.0, 1.0), DVec2::new(-1.0, 2.0)];
        assert_eq!(
            displacement_cost(&x, &x0, &[2.0, 3.0]),
            2.0 * 1.0 + 3.0 * 4.0
        );
        assert_eq!(displacement_cost(&x0, &x0, &[2.0, 3.0]), 0.0);
    }

    #[test]
    fn each_method_relaxes_the_packing_its_own_way() {
        let (x0, r) = dense_packing(200, 4);
        let m: Vec<f64> = r.iter().map(|&r| ball_mass::<DVec2>(r, 1.0)).collect();
        let tolerance = 5e-4;
        let runs: Vec<PackingRelax> = [
            (Method::Jacobi, 0.5),
            (Method::Pgs, 1.0),
            (Method::Mprgp, 1.0),
            (Method::Fire, 1.0),
        ]
        .iter()
        .map(|&(method, factor)| relax_packing(&x0, &r, &m, method, factor, tolerance, 100_000))
        .collect();
        for o in &runs {
            assert!(o.converged && o.builds >= 1 && o.sweeps >= 1 && o.pair_visits > 0);
            let (worst, _) = max_overlap(&o.positions, &r, &grid_pairs(&o.positions, &r, 0.0));
            assert!(worst <= tolerance, "{worst}");
        }
        // The method asked for is the one used: four different answers.
        for (a, b) in [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)] {
            assert_ne!(runs[a].positions, runs[b].positions, "{a} {b}");
        }
        // `fire` stops each time a grain has moved half the skin, and goes on from a new list:
        // it builds more lists than the others (a throwaway print: 21, against 4 each).
        assert!(runs[..3].iter().all(|o| o.builds < runs[3].builds));
    }
}
