//! Criterion benchmarks of colony (`cargo bench -p colony-bench`): contact detection, one
//! relaxation sweep and a whole schedule step against N, on 1 and 2 threads. The crate has no
//! API; the benches live in `benches/kernels.rs`, and `benches/rapier_packing.rs` relaxes a dense
//! packing beside rapier2d and rapier2d-f64 (no criterion; it writes `docs/bench/rapier.csv`).
//! `colony bench` (the CLI) writes the CSV tables and plots of `docs/performance.md`; the
//! kernels bench runs the same operations under criterion's statistics, for comparing a change
//! against a saved baseline (`cargo bench -p colony-bench --bench kernels -- --save-baseline
//! before`, then `--baseline before`).
