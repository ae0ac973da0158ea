//! Property tests of the kernels: momentum, monotone overlap of a lone pair, invariance under
//! translation and under permutation of grain order. Fixed seed and case counts keep them
//! deterministic and bounded.

use colony::kernel::DVec2;
use colony::kernel::geometry::{ContactList, overlap};
use colony::kernel::relaxation::{Method, RelaxParams, Relaxer, momentum};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

const METHODS: [Method; 9] = Method::ALL;

fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[11; 32]))
}

/// Up to 24 discs in a 6 x 6 box: overlapping clusters of mixed sizes and masses.
fn cluster() -> impl Strategy<Value = Vec<(f64, f64, f64, f64)>> {
    proptest::collection::vec((0.0..6.0f64, 0.0..6.0f64, 0.2..1.0f64, 0.0..4.0f64), 2..24)
}

/// Relaxes the cluster; returns positions, displacements, masses and whether it converged.
fn relax(
    grains: &[(f64, f64, f64, f64)],
    method: Method,
    shift: DVec2,
) -> (Vec<DVec2>, Vec<DVec2>, Vec<f64>, bool) {
    let mut x: Vec<DVec2> = grains
        .iter()
        .map(|g| DVec2::new(g.0, g.1) + shift)
        .collect();
    let r: Vec<f64> = grains.iter().map(|g| g.2).collect();
    let m: Vec<f64> = grains.iter().map(|g| g.3).collect();
    let contacts = ContactList::all_pairs(x.len());
    let mut d = vec![DVec2::ZERO; x.len()];
    let params = RelaxParams {
        method,
        ..RelaxParams::jacobi(1e-10, 3000, 1.0)
    };
    let report = Relaxer::new().relax(&mut x, &mut d, &r, &m, &contacts, &params);
    (x, d, m, report.converged)
}

#[test]
fn relaxation_conserves_momentum() {
    runner(64)
        .run(&cluster(), |grains| {
            for method in METHODS {
                let (_, d, m, _) = relax(&grains, method, DVec2::ZERO);
                let p = momentum(&m, &d).length();
                let scale: f64 = m
                    .iter()
                    .zip(&d)
                    .map(|(m, d)| m * d.length())
                    .sum::<f64>()
                    .max(1e-300);
                prop_assert!(
                    p <= 1e-12 * scale,
                    "{method:?}: momentum {p} against {scale}"
                );
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn one_sweep_never_increases_a_lone_pairs_overlap() {
    let pair = (
        0.0..2.0f64,
        0.0..2.0f64,
        0.1..1.0f64,
        0.1..1.0f64,
        0.0..3.0f64,
        0.0..3.0f64,
        0.05..1.95f64,
    );
    runner(500)
        .run(&pair, |(dx, dy, ra, rb, ma, mb, factor)| {
            for method in METHODS {
                let mut x = vec![DVec2::ZERO, DVec2::new(dx, dy)];
                let before = overlap(x[0], x[1], ra, rb);
                let mut d = vec![DVec2::ZERO; 2];
                let params = RelaxParams {
                    method,
                    ..RelaxParams::jacobi(0.0, 1, factor)
                };
                Relaxer::new().relax(
                    &mut x,
                    &mut d,
                    &[ra, rb],
                    &[ma, mb],
                    &ContactList::all_pairs(2),
                    &params,
                );
                let after = overlap(x[0], x[1], ra, rb);
                prop_assert!(after <= before + 1e-15, "{method:?}: {before} -> {after}");
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn relaxation_is_invariant_under_translation() {
    runner(48)
        .run(
            &(cluster(), -100.0..100.0f64, -100.0..100.0f64),
            |(grains, sx, sy)| {
                // JacobiAveraged divides by the number of overlapping contacts, a discontinuous
                // function of the positions: a contact overlapping by one ulp in one frame and not in
                // the other changes its moves by a finite amount, so it is left out here.
                for method in METHODS.into_iter().filter(|m| *m != Method::JacobiAveraged) {
                    let (_, d0, _, c0) = relax(&grains, method, DVec2::ZERO);
                    let (_, d1, _, c1) = relax(&grains, method, DVec2::new(sx, sy));
                    // Runs that stall at the sweep cap (plain Jacobi can oscillate) say nothing.
                    if !(c0 && c1) {
                        continue;
                    }
                    // Shifted coordinates round differently (an ulp of 100 is 64 times one of 1), and
                    // thousands of sweeps amplify that; 1e-6 of a radius is far above round-off and
                    // far below any dependence on position.
                    for (a, b) in d0.iter().zip(&d1) {
                        prop_assert!((*a - *b).length() < 1e-6, "{method:?}: {a:?} vs {b:?}");
                    }
                }
                Ok(())
            },
        )
        .unwrap();
}

#[test]
fn relaxation_is_invariant_under_permutation() {
    runner(48)
        .run(&(cluster(), any::<u64>()), |(grains, seed)| {
            // A deterministic shuffle.
            let mut order: Vec<usize> = (0..grains.len()).collect();
            let mut s = seed | 1;
            for k in (1..order.len()).rev() {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                order.swap(k, (s % (k as u64 + 1)) as usize);
            }
            let shuffled: Vec<_> = order.iter().map(|&k| grains[k]).collect();
            for method in [Method::Jacobi, Method::JacobiAveraged] {
                // Simultaneous methods do not depend on the order the pairs are visited in.
                let (x0, _, _, c0) = relax(&grains, method, DVec2::ZERO);
                let (x1, _, _, c1) = relax(&shuffled, method, DVec2::ZERO);
                if !(c0 && c1) {
                    continue;
                }
                for (new, &old) in order.iter().enumerate() {
                    prop_assert!((x1[new] - x0[old]).length() < 1e-7, "{method:?}");
                }
            }
            // Sequential methods reach a state that depends on the visiting order in general; what
            // must not depend on it is that they reach the tolerance.
            for method in [Method::GaussSeidel, Method::Pgs] {
                let (x1, _, _, converged) = relax(&shuffled, method, DVec2::ZERO);
                let r: Vec<f64> = shuffled.iter().map(|g| g.2).collect();
                let worst = (0..x1.len())
                    .flat_map(|i| (i + 1..x1.len()).map(move |j| (i, j)))
                    .map(|(i, j)| overlap(x1[i], x1[j], r[i], r[j]))
                    .fold(0.0, f64::max);
                prop_assert!(converged && worst <= 1e-10, "{method:?}: overlap {worst}");
            }
            Ok(())
        })
        .unwrap();
}
