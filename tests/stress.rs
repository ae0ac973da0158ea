//! The stability suite: every scene in `scenarios/stress/` run through the `colony` binary, with
//! its documented outcome (`docs/stability.md`) and the invariants that hold.

mod common;

use std::fs;
use std::path::Path;

use common::{colony, repo};
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

fn norm(v: &Value) -> f64 {
    v.as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_f64().unwrap().powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Runs one stress scene; returns its exit code, stderr, and output directory.
fn run(tmp: &Path, name: &str) -> (Option<i32>, String, std::path::PathBuf) {
    let out = tmp.join(name);
    let scen = repo(&format!("scenarios/stress/{name}.json"));
    let o = colony(
        tmp,
        &[
            "run",
            scen.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    );
    // No output file ever holds a non-finite number.
    for f in ["summary.json", "final.json", "last_good.json", "series.csv"] {
        if let Ok(text) = fs::read_to_string(out.join(f)) {
            assert!(
                !text.contains("NaN") && !text.contains("inf"),
                "{name}/{f}: non-finite value"
            );
        }
    }
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        out,
    )
}

#[test]
fn every_stress_scene_has_its_documented_outcome() {
    let tmp = tempfile::tempdir().unwrap();
    let mut seen = 0;
    for entry in fs::read_dir(repo("scenarios/stress")).unwrap() {
        let name = entry
            .unwrap()
            .path()
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        let (code, err, out) = run(tmp.path(), &name);
        seen += 1;
        match name.as_str() {
            "stiff_spring" => {
                // Detected before it blows up, with the critical time step in the message.
                assert_eq!(code, Some(3), "{err}");
                assert!(err.contains("unstable explicit step at step 1"), "{err}");
                assert!(err.contains("critical time step 7.92"), "{err}");
                let last = json(&out.join("last_good.json"));
                assert_eq!(
                    last["grains"][1]["position"][0], 1.9,
                    "the state before the step"
                );
                assert_eq!(json(&out.join("summary.json"))["status"], "unstable");
            }
            "overflow" => {
                // A position overflows to infinity: detected, reported, never written.
                assert_eq!(code, Some(3), "{err}");
                assert!(
                    err.contains("non-finite position of grain 0 at step 1"),
                    "{err}"
                );
                let s = json(&out.join("summary.json"));
                assert_eq!(s["status"], "non_finite");
                assert!(
                    s["com"][0].is_f64(),
                    "the summary reports the last good state"
                );
                assert_eq!(
                    json(&out.join("last_good.json"))["grains"][0]["position"][0],
                    1e307
                );
            }
            "no_convergence" => {
                assert_eq!(code, Some(3), "{err}");
                assert!(err.contains("did not converge at step 51"), "{err}");
                assert_eq!(json(&out.join("last_good.json"))["time"], 0.5);
            }
            _ => {
                assert_eq!(code, Some(0), "{name}: {err}");
                let s = json(&out.join("summary.json"));
                // `converged` speaks of the relaxation: `null` in a scene that has none.
                let relaxes = json(&repo(&format!("scenarios/stress/{name}.json")))
                    .get("relaxation")
                    .is_some();
                let expected = if relaxes {
                    Value::Bool(true)
                } else {
                    Value::Null
                };
                assert_eq!(s["converged"], expected, "{name}");
                let fin = json(&out.join("final.json"));
                let grains = fin["grains"].as_array().unwrap();
                let scale: f64 = grains
                    .iter()
                    .map(|g| g["mass"].as_f64().unwrap() * (1.0 + norm(&g["velocity"])))
                    .sum();
                // Momentum is conserved: the initial momentum (only t_end_before_dt starts moving:
                // a unit disc at unit speed, pi).
                let p0 = if name == "t_end_before_dt" {
                    std::f64::consts::PI
                } else {
                    0.0
                };
                let p = s["momentum"].as_array().unwrap();
                let dp = ((p[0].as_f64().unwrap() - p0).powi(2)
                    + p[1..]
                        .iter()
                        .map(|c| c.as_f64().unwrap().powi(2))
                        .sum::<f64>())
                .sqrt();
                assert!(
                    dp <= 1e-12 * scale.max(1.0),
                    "{name}: momentum {}",
                    s["momentum"]
                );
                check(&name, &s, grains);
            }
        }
    }
    assert_eq!(seen, 15, "a stress scene without an expected outcome");
}

/// The largest overlap over every pair of grains (discs or spheres), not only the candidate
/// list's.
fn overlap_over_all_pairs(grains: &[Value]) -> f64 {
    let p: Vec<([f64; 3], f64)> = grains
        .iter()
        .map(|g| {
            let c = |a: usize| g["position"][a].as_f64().unwrap_or(0.0);
            ([c(0), c(1), c(2)], g["radius"].as_f64().unwrap())
        })
        .collect();
    let mut worst: f64 = 0.0;
    for a in 0..p.len() {
        for b in a + 1..p.len() {
            let d = (0..3)
                .map(|k| (p[a].0[k] - p[b].0[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            worst = worst.max(p[a].1 + p[b].1 - d);
        }
    }
    worst
}

fn check(name: &str, s: &Value, grains: &[Value]) {
    let overlap = s["max_overlap"].as_f64().unwrap();
    let x = |k: usize, axis: usize| grains[k]["position"][axis].as_f64().unwrap();
    match name {
        "fast_growth" | "dt_beyond_growth" => {
            // The bud reaches full size within a single step; the overlap is still removed.
            assert!(overlap <= 1e-10, "{name}: overlap {overlap}");
            assert_eq!(grains[1]["radius"], 0.1);
            assert!(
                (x(1, 0) - x(0, 0) - 0.2).abs() < 1e-9,
                "{name}: not in contact"
            );
        }
        "born_in_jam" => {
            // 25 founders bud at the first step; their buds, mature at t = 0.51, bud once more.
            assert_eq!(grains.len(), 75);
            assert!(overlap <= 1e-6, "overlap {overlap}");
        }
        "coincident" => {
            // No normal: the documented fallback pushes along x; no NaN anywhere.
            assert!(overlap <= 1e-10, "overlap {overlap}");
            assert!(
                (0..3).all(|k| x(k, 1) == 0.0 && x(k, 2) == 0.0),
                "moved off the x axis"
            );
        }
        "mass_ratio" => {
            // A 1e-12 mass ratio: the light grain takes the whole move, the heavy one stays.
            assert!(overlap <= 1e-12, "overlap {overlap}");
            assert!(x(0, 0).abs() < 1e-15, "heavy grain moved by {}", x(0, 0));
        }
        "zero_and_huge" => assert!(overlap <= 1e-6, "overlap {overlap}"),
        "dense_packing" => {
            // Heavy overlaps relaxed by `fire`, whose grains travel several skins in the step.
            // The list is rebuilt wherever a grain used up its allowance and the motion goes
            // on: 125 iterations. Restarted from rest after each rebuild instead (a throwaway
            // change), it took about six times as many. The overlap is checked over every pair, not the
            // summary's candidate list.
            assert_eq!(grains.len(), 300);
            let iterations = s["relaxation_iterations"].as_u64().unwrap();
            assert!(iterations <= 200, "{iterations} iterations");
            let worst = overlap_over_all_pairs(grains);
            assert!(worst <= 1e-3, "overlap over all pairs {worst}");
            assert!(overlap <= 1e-3, "overlap {overlap}");
        }
        "jam_doubling" | "jam_doubling_3d" => {
            // Every radius of a jammed lattice (hexagonal discs; face-centred cubic spheres)
            // doubles in one step. The answer is the lattice dilated twofold about its centre of
            // mass, every neighbour pair exactly touching (docs/closed_form.md): measured 4.4e-9
            // away in 4 factorisations of `interior_point` in 2-D, 1.8e-6 in 273 iterations of
            // `apgd` in 3-D (both stop at the overlap tolerance, 5e-7).
            let scene = json(&repo(&format!("scenarios/stress/{name}.json")));
            let start: Vec<Vec<f64>> = scene["grains"]
                .as_array()
                .unwrap()
                .iter()
                .map(|g| {
                    let p = g["position"].as_array().unwrap();
                    p.iter().map(|c| c.as_f64().unwrap()).collect()
                })
                .collect();
            assert_eq!(grains.len(), start.len());
            let dim = start[0].len();
            let n = start.len() as f64;
            let c: Vec<f64> = (0..dim)
                .map(|a| start.iter().map(|p| p[a]).sum::<f64>() / n)
                .collect();
            let off = (0..grains.len())
                .map(|k| {
                    (0..dim)
                        .map(|a| (x(k, a) - (c[a] + 2.0 * (start[k][a] - c[a]))).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .fold(0.0, f64::max);
            let (bound, work) = if dim == 2 { (1e-6, 10) } else { (1e-5, 1000) };
            assert!(off <= bound, "{name}: {off} from the twofold dilation");
            let iterations = s["relaxation_iterations"].as_u64().unwrap();
            assert!(iterations <= work, "{name}: {iterations} iterations");
            assert!(grains.iter().all(|g| g["radius"] == 1.0));
            let worst = overlap_over_all_pairs(grains);
            assert!(worst <= 5e-7, "{name}: overlap over all pairs {worst}");
        }
        "t_end_before_dt" => {
            assert_eq!(s["steps"], 1);
            assert_eq!(s["time"], 0.1);
            assert!(
                (x(0, 0) - 0.1).abs() < 1e-15,
                "drift over the shortened step"
            );
        }
        "million_steps" => {
            // 10^6 steps: the invariants do not drift beyond round-off growth.
            assert_eq!(s["steps"], 1_000_000);
            let com = s["com"][0].as_f64().unwrap();
            let exact = 1.0 + std::f64::consts::PI * 0.1 / 4.0;
            assert!(
                (com - exact).abs() < 1e-9,
                "centre of mass off by {}",
                com - exact
            );
            assert!(overlap <= 1e-10);
        }
        "stiff_spring_substep" => {
            // Sub-stepped: the pair bounces apart with its energy kept (k = 1e9, overlap 0.1:
            // potential 5e6 becomes kinetic energy of two unit-area discs).
            let e: f64 = grains
                .iter()
                .map(|g| 0.5 * g["mass"].as_f64().unwrap() * norm(&g["velocity"]).powi(2))
                .sum();
            assert!((e / 5e6 - 1.0).abs() < 0.05, "energy {e}");
            assert!(x(1, 0) - x(0, 0) > 2.0, "still in contact");
            // 631 sub-steps in the contact step, one in each of the other 99
            // (tests/paper_two_grains.rs derives the count).
            assert_eq!(s["integration_substeps"], 730);
        }
        other => panic!("{other}: no expected outcome"),
    }
}
