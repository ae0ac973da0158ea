//! Contact detection, one relaxation sweep, and a whole step against N, on 1 and 2 threads; and
//! the nutrient layer's depths (serial) beside the detection.
#![expect(
    missing_docs,
    reason = "criterion_group! generates an undocumented function"
)]

use std::hint::black_box;

use colony_cli::bench::dense_packing;
use colony_ecs::Simulation;
use colony_kernel::geometry::{ContactList, grid_pairs};
use colony_kernel::growth::GrowthLayer;
use colony_kernel::relaxation::{Method, RelaxParams, Relaxer};
use colony_kernel::{DVec2, ball_mass};
use colony_scenario::Scenario;
use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};

const SIZES: [usize; 3] = [1_000, 10_000, 100_000];

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

fn detection(c: &mut Criterion) {
    let mut group = c.benchmark_group("contact_detection");
    group.sample_size(10);
    for n in SIZES {
        let (x, r) = dense_packing(n, 1);
        for threads in [1, 2] {
            let pool = pool(threads);
            group.bench_with_input(
                BenchmarkId::new(format!("{threads}_threads"), n),
                &n,
                |b, &n| {
                    // The incidence table and the colouring are built on first use: time
                    // them with the grid, as the sweeps use them.
                    b.iter(|| {
                        pool.install(|| {
                            let list = ContactList::new(n, grid_pairs(&x, &r, 0.0));
                            let _ = (list.incidence(), list.colours());
                            list
                        })
                    });
                },
            );
        }
    }
    group.finish();
}

fn sweep(c: &mut Criterion) {
    let mut group = c.benchmark_group("relaxation_sweep");
    group.sample_size(10);
    for n in SIZES {
        let (x, r) = dense_packing(n, 1);
        let m: Vec<f64> = r.iter().map(|&r| ball_mass::<DVec2>(r, 1.0)).collect();
        let contacts = ContactList::new(n, grid_pairs(&x, &r, 0.0));
        for (name, method) in [("jacobi", Method::Jacobi), ("pgs", Method::Pgs)] {
            for threads in [1, 2] {
                let pool = pool(threads);
                let params = RelaxParams {
                    method,
                    warm_start: 0.0,
                    ..RelaxParams::jacobi(0.0, 1, 0.5)
                };
                let mut relaxer = Relaxer::new();
                group.bench_with_input(
                    BenchmarkId::new(format!("{name}_{threads}_threads"), n),
                    &n,
                    |b, &n| {
                        b.iter(|| {
                            let mut y = x.clone();
                            let mut d = vec![DVec2::ZERO; n];
                            pool.install(|| {
                                black_box(relaxer.relax(&mut y, &mut d, &r, &m, &contacts, &params))
                            })
                        });
                    },
                );
            }
        }
    }
    group.finish();
}

/// A whole schedule step of a growing 2-D colony: `yeast_colony_2d.json` advanced to 512 grains
/// and checkpointed; each sample resumes the checkpoint (untimed) and takes one step (budding,
/// growth, detection, relaxation with `apgd`, logging), so every sample times the same step.
fn step(c: &mut Criterion) {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/yeast_colony_2d.json"
    ))
    .expect("scene");
    let mut scenario = Scenario::from_json(&text, "yeast_colony_2d.json").expect("valid");
    scenario.time.t_end = 1.0e6;
    let mut sim = Simulation::<DVec2>::new(&scenario).expect("set up");
    while sim.stats().grains < 512 {
        sim.step().expect("step");
    }
    let checkpoint = sim.checkpoint(&scenario, 0);
    let mut group = c.benchmark_group("schedule_step");
    group.sample_size(10);
    group.bench_function("yeast_colony_2d_at_512_grains", |b| {
        b.iter_batched(
            || Simulation::<DVec2>::resume(&checkpoint).expect("resume"),
            |mut sim| sim.step().expect("step"),
            BatchSize::LargeInput,
        );
    });
    group.finish();
}

/// The growth layer's depth grid (`growth::depths`, serial) on the packings the detection uses.
fn depths(c: &mut Criterion) {
    let mut group = c.benchmark_group("growth_layer_depths");
    group.sample_size(10);
    let layer = GrowthLayer { thickness: 2.0 };
    for n in SIZES {
        let (x, r) = dense_packing(n, 1);
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| layer.deep(black_box(&x), &r));
        });
    }
    group.finish();
}

criterion_group!(benches, detection, sweep, step, depths);
criterion_main!(benches);
