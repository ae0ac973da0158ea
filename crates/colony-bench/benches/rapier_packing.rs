//! Side by side, in one run: colony's solvers and rapier2d relaxing the same dense random packing
//! of 10⁴ discs (packing fraction 0.9, heavy overlaps) to a largest overlap of 1e-3 of the mean
//! radius; wall time, and what each leaves behind (largest overlap, displacement cost
//! `Σ m |x − x₀|²` against the lowest found — heavy overlaps make the problem non-convex, with
//! no single reference state — and packing fraction).
//!
//! `cargo bench -p colony-bench --bench rapier_packing` prints the table (CSV) and writes
//! `docs/bench/rapier.csv` (`COLONY_BENCH_OUT` overrides the directory; `COLONY_BENCH_GRAINS`
//! the disc count; `COLONY_BENCH_SOLVERS`, comma-separated, which of colony's solvers run beside
//! rapier2d: all six by default; at 10⁵ discs plain Jacobi ran 14 minutes without finishing,
//! `docs/performance.md`; `COLONY_BENCH_RAPIER`, comma-separated, which rapier runs:
//! `f32,f32_centred,f64` by default).
//!
//! rapier is a rigid-body engine: there is no "relax" call, so its world (no gravity, no
//! friction, no restitution, no sleeping, linear damping 5 so the pushed-apart discs come to rest, 60 Hz
//! steps, 4 solver iterations, its defaults otherwise) is stepped until our own measure of the
//! largest overlap reaches the tolerance, or 20 000 steps; only its steps are timed, as only the
//! relaxation is for ours (contacts are built beforehand).
//!
//! It runs three ways: `rapier2d`, which computes in `f32`, on the packing as it is (`f32`, a
//! corner at the origin) and moved so that its centre is at the origin (`f32_centred`; the
//! positions are moved back for our measures), and `rapier2d-f64`, the same engine in `f64`
//! (`f64`). At 10⁵ discs the packing is about 297 wide, so in `f32` a coordinate above 256 is
//! resolved to 3·10⁻⁵; the last discs to be pushed apart move by about that or less in a step,
//! such coordinates stop changing, and `f32` stalls above the tolerance. Centred, no coordinate
//! passes about 150 and `f32_centred` reaches it, as `f64` does (`docs/performance.md`).

use std::fmt::Write as _;
use std::time::Instant;

use colony_cli::bench::{dense_packing, displacement_cost, packing_solvers, relax_packing};
use colony_kernel::geometry::{grid_pairs, max_overlap, packing_fraction};
use colony_kernel::relaxation::Method;
use colony_kernel::{DVec2, ball_mass};

struct Outcome {
    name: String,
    wall_s: f64,
    work: String,
    converged: bool,
    positions: Vec<DVec2>,
}

fn main() {
    let n: usize = std::env::var("COLONY_BENCH_GRAINS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let out = std::env::var("COLONY_BENCH_OUT")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/bench").to_string());
    let (x0, r) = dense_packing(n, 2);
    let m: Vec<f64> = r.iter().map(|&r| ball_mass::<DVec2>(r, 1.0)).collect();
    let mean_r = r.iter().sum::<f64>() / n as f64;
    let tolerance = 1e-3 * mean_r;

    // Six of the CLI's eight: `jacobi_averaged` and `mprgp` add nothing here.
    let names = std::env::var("COLONY_BENCH_SOLVERS")
        .unwrap_or_else(|_| "jacobi,gauss_seidel,pgs,apgd,interior_point,fire".into());
    let names: Vec<String> = names.split(',').map(String::from).collect();
    let chosen = packing_solvers(&names).unwrap_or_else(|e| {
        eprintln!("COLONY_BENCH_SOLVERS: {e}");
        std::process::exit(2)
    });

    let mut outcomes = Vec::new();
    for (key, method, factor) in chosen {
        let name = if factor == 1.0 {
            format!("colony {key}")
        } else {
            format!("colony {key} {factor}")
        };
        let o = relax_packing(&x0, &r, &m, method, factor, tolerance, 100_000);
        let unit = if method == Method::InteriorPoint {
            "factorisations"
        } else {
            "sweeps"
        };
        outcomes.push(Outcome {
            name,
            wall_s: o.wall_s,
            work: format!("{} {unit}", o.sweeps),
            converged: o.converged,
            positions: o.positions,
        });
    }
    let runs =
        std::env::var("COLONY_BENCH_RAPIER").unwrap_or_else(|_| "f32,f32_centred,f64".into());
    for run in runs.split(',') {
        let outcome = match run {
            "f32" => rapier_f32(&x0, &r, tolerance, DVec2::ZERO, "rapier2d 0.36"),
            "f64" => rapier_f64(&x0, &r, tolerance, DVec2::ZERO, "rapier2d-f64 0.36"),
            "f32_centred" => {
                let centre = x0.iter().fold(DVec2::ZERO, |a, &b| a + b) / n as f64;
                rapier_f32(&x0, &r, tolerance, centre, "rapier2d 0.36 centred")
            }
            other => {
                eprintln!("COLONY_BENCH_RAPIER: unknown run `{other}` (f32, f32_centred, f64)");
                std::process::exit(2)
            }
        };
        outcomes.push(outcome);
    }

    let cost = |x: &[DVec2]| displacement_cost(x, &x0, &m);
    let best = outcomes
        .iter()
        .map(|o| cost(&o.positions))
        .fold(f64::INFINITY, f64::min);
    let mut csv = format!(
        "# {n} discs, packing fraction 0.9 before, tolerance 1e-3 of the mean radius {mean_r:.4}; \
         cost = sum m |x - x0|^2 against the lowest found ({best:.6e})\n\
         solver,wall_s,work,converged,max_overlap_over_r,cost_over_lowest,packing_fraction\n"
    );
    for o in &outcomes {
        let (worst, _) = max_overlap(&o.positions, &r, &grid_pairs(&o.positions, &r, 0.0));
        let phi = packing_fraction(&o.positions, &r);
        let ratio = cost(&o.positions) / best;
        let _ = writeln!(
            csv,
            "{},{:.4},{},{},{:.3e},{:.6},{:.4}",
            o.name,
            o.wall_s,
            o.work,
            o.converged,
            worst / mean_r,
            ratio,
            phi
        );
    }
    print!("{csv}");
    std::fs::create_dir_all(&out).expect("output directory");
    std::fs::write(format!("{out}/rapier.csv"), csv).expect("write rapier.csv");
    println!("wrote {out}/rapier.csv");
}

macro_rules! rapier_relax {
    ($name:ident, $krate:ident) => {
        /// rapier stepped until the largest overlap is within `tolerance`, with `origin` at its
        /// origin (module docs).
        fn $name(x0: &[DVec2], r: &[f64], tolerance: f64, origin: DVec2, name: &str) -> Outcome {
            use $krate::prelude::*;
            let mut world = PhysicsWorld {
                gravity: Vector::ZERO,
                ..PhysicsWorld::default()
            };
            let mut handles = Vec::with_capacity(x0.len());
            for (x, &radius) in x0.iter().zip(r) {
                let (h, _) = world.insert(
                    RigidBodyBuilder::dynamic()
                        .translation(Vector::new(
                            (x.x - origin.x) as Real,
                            (x.y - origin.y) as Real,
                        ))
                        .linear_damping(5.0)
                        .lock_rotations()
                        .can_sleep(false),
                    ColliderBuilder::ball(radius as Real)
                        .density(1.0)
                        .friction(0.0)
                        .restitution(0.0),
                );
                handles.push(h);
            }
            let read = |world: &PhysicsWorld| -> Vec<DVec2> {
                handles
                    .iter()
                    .map(|&h| {
                        let p = world.bodies[h].translation();
                        DVec2::new(f64::from(p.x), f64::from(p.y)) + origin
                    })
                    .collect()
            };
            let mut steps = 0;
            let mut converged = false;
            let mut positions = read(&world);
            // Only the steps are timed (as only the relaxation is for ours): not the world's
            // set-up nor our overlap measure between steps.
            let mut wall_s = 0.0;
            while steps < 20_000 {
                let t = Instant::now();
                world.step();
                wall_s += t.elapsed().as_secs_f64();
                steps += 1;
                positions = read(&world);
                let (worst, _) = max_overlap(&positions, r, &grid_pairs(&positions, r, 0.0));
                if worst <= tolerance {
                    converged = true;
                    break;
                }
                // Progress on `stderr`, for runs that take minutes (10⁵ discs).
                if steps % 500 == 0 {
                    eprintln!(
                        "{name}: step {steps}, largest overlap {:.3} times the tolerance, \
                         {wall_s:.1} s of steps",
                        worst / tolerance
                    );
                }
            }
            Outcome {
                name: name.into(),
                wall_s,
                work: format!("{steps} steps"),
                converged,
                positions,
            }
        }
    };
}

rapier_relax!(rapier_f32, rapier2d);
rapier_relax!(rapier_f64, rapier2d_f64);
