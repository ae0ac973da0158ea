//! Criterion benchmarks of colony (`cargo bench -p colony-bench`): contact detection, one
//! relaxation sweep and a whole schedule step against N, on 1 and 2 threads. The crate has no
//! API; the benches live in `benches/kernels.rs`. `colony bench` (the CLI) writes the CSV tables
//! and plots of `docs/performance.md`; these are the same operations under criterion's
//! statistics, for comparing a change against a saved baseline
//! (`cargo bench -p colony-bench -- --save-baseline before`, then `--baseline before`).
