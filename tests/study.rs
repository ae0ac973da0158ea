//! `colony study`: fitted orders on the seed's scene in 2-D and 3-D, sharding and merging.

mod common;

use std::fs;
use std::path::Path;

use colony::cli::simulate::{fitted_order, simulate};
use common::{colony, repo};

const DTS: &str = "time.dt=0.03125,0.015625,0.0078125,0.00390625,0.001953125";

/// (weighting, dt, error) of each row of a `study.csv`.
fn rows(dir: &Path) -> Vec<(String, f64, f64)> {
    let text = fs::read_to_string(dir.join("study.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (dt, w, e) = (
        col("time.dt"),
        col("relaxation.mass_weighting"),
        col("error"),
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[w].to_string(),
                f[dt].parse().unwrap(),
                f[e].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn the_study_fits_order_one_and_two_for_the_two_weightings_in_2d_and_3d() {
    let tmp = tempfile::tempdir().unwrap();
    for file in ["paper_two_grains.json", "paper_two_spheres_3d.json"] {
        let out = tmp.path().join(file);
        let o = colony(
            tmp.path(),
            &[
                "study",
                repo(&format!("scenarios/{file}")).to_str().unwrap(),
                "--vary",
                DTS,
                "--vary",
                "relaxation.mass_weighting=end_of_step,midpoint",
                "--out",
                out.to_str().unwrap(),
            ],
            None,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let rows = rows(&out);
        assert_eq!(rows.len(), 10);
        for (weighting, expected) in [("\"end_of_step\"", 1.0), ("\"midpoint\"", 2.0)] {
            let points: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.0 == weighting)
                .map(|r| (r.1, r.2))
                .collect();
            let order = fitted_order(&points);
            assert!(
                (order - expected).abs() < 0.05,
                "{file} {weighting}: order {order}"
            );
        }
        let md = fs::read_to_string(out.join("study.md")).unwrap();
        assert!(
            md.contains("closed_form")
                && md.contains("| relaxation.mass_weighting=\"midpoint\" | 2.0")
                && !md.contains("Packing fraction against dt"),
            "{md}"
        );
        assert!(out.join("work_precision.png").is_file());
    }
}

#[test]
fn shards_merge_into_the_whole_study() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = repo("scenarios/paper_two_grains.json");
    let run = |extra: &[&str], out: &str| {
        let mut args = vec![
            "study",
            scen.to_str().unwrap(),
            "--vary",
            DTS,
            "--vary",
            "relaxation.mass_weighting=end_of_step,midpoint",
            "--out",
            out,
        ];
        args.extend_from_slice(extra);
        let o = colony(tmp.path(), &args, None);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&[], "whole");
    run(&["--shard", "1/3"], "p1");
    run(&["--shard", "2/3"], "p2");
    run(&["--shard", "3/3"], "p3");
    let o = colony(
        tmp.path(),
        &["study", "--merge", "p1", "p2", "p3", "--out", "merged"],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut whole = rows(&tmp.path().join("whole"));
    let mut merged = rows(&tmp.path().join("merged"));
    let key = |r: &(String, f64, f64)| (r.0.clone(), r.1.to_bits());
    whole.sort_by_key(key);
    merged.sort_by_key(key);
    assert_eq!(
        whole, merged,
        "errors are deterministic; only wall times may differ"
    );
}

#[test]
fn a_bad_variation_is_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = repo("scenarios/paper_two_grains.json");
    let o = colony(
        tmp.path(),
        &[
            "study",
            scen.to_str().unwrap(),
            "--vary",
            "time.dt=-1",
            "--out",
            "o",
        ],
        None,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("time.dt"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = colony(
        tmp.path(),
        &[
            "study",
            scen.to_str().unwrap(),
            "--vary",
            "nonsense",
            "--out",
            "o",
        ],
        None,
    );
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn a_solver_study_reports_the_distance_from_least_displacement_and_packing_fraction() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("solvers");
    let o = colony(
        tmp.path(),
        &[
            "study",
            repo("scenarios/colony_small_2d.json").to_str().unwrap(),
            "--vary",
            "time.t_end=3.5",
            "--vary",
            "relaxation.solver=mprgp,gauss_seidel",
            "--vary",
            "relaxation.factor=1.9",
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = fs::read_to_string(out.join("study.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (phi, far) = (col("packing_fraction"), col("least_displacement_distance"));
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[phi].parse().unwrap(), f[far].parse().unwrap())
        })
        .collect();
    assert_eq!(rows.len(), 2);
    let (mprgp, sor) = (rows[0], rows[1]);
    for (phi, _) in &rows {
        assert!(*phi > 0.3 && *phi < 1.0, "packing fraction {phi}");
    }
    // The audit's reference is mprgp from scratch: the scene's warm-started mprgp is within
    // its tolerance (5e-7) of it...
    assert!(mprgp.1 < 1e-5, "mprgp: {}", mprgp.1);
    // ...push-only SOR at 1.9 overshoots, never takes it back, and leaves a looser colony.
    assert!(sor.1 > 1e-3, "gauss_seidel: {}", sor.1);
    assert!(sor.0 < mprgp.0, "packing fraction {} vs {}", sor.0, mprgp.0);
    let md = fs::read_to_string(out.join("study.md")).unwrap();
    assert!(md.contains("from least displacement"), "{md}");
}

#[test]
fn a_colony_study_without_fine_runs_reads_the_packing_fraction() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = repo("scenarios/colony_small_2d.json");
    let dts = "time.dt=0.0625,0.03125,0.015625";
    let run = |extra: &[&str], out: &str| {
        let mut args = vec!["study", scen.to_str().unwrap(), "--vary", dts, "--out", out];
        args.extend_from_slice(extra);
        let o = colony(tmp.path(), &args, None);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        fs::read_to_string(tmp.path().join(out).join("study.csv")).unwrap()
    };
    // The packing fraction (second-to-last column) is the same with and without the fine runs;
    // only the error and its reference go.
    let column = |csv: &str, back: usize| -> Vec<String> {
        csv.lines()
            .skip(1)
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                f[f.len() - back].to_string()
            })
            .collect()
    };
    let with = run(&[], "with");
    let without = run(&["--no-fine-run"], "without");
    assert_eq!(column(&with, 2), column(&without, 2));
    assert!(column(&with, 7).iter().all(|r| r == "fine_run"), "{with}");
    assert!(column(&without, 7).iter().all(|r| r == "none"), "{without}");
    assert!(column(&without, 8).iter().all(|e| e == "NaN"), "{without}");
    let md = fs::read_to_string(tmp.path().join("without/study.md")).unwrap();
    assert!(
        md.contains("## Packing fraction against dt") && !md.contains("order of the error"),
        "{md}"
    );
    assert!(tmp.path().join("without/work_precision.png").is_file());
}

#[test]
fn seeds_are_averaged_before_the_packing_fraction_is_extrapolated() {
    let tmp = tempfile::tempdir().unwrap();
    // Three realisations of `φ(dt) = 0.86 − 0.3 dt^0.6`, offset by −0.001, 0 and +0.001: their
    // means follow the power law exactly, and leaving one seed out shifts them by ±0.0005.
    let part = tmp.path().join("part");
    fs::create_dir(&part).unwrap();
    let mut csv = String::from(
        "time.dt,seed,steps,wall_time_s,error,reference,max_overlap,momentum,\
         relaxation_iterations,dt,packing_fraction,least_displacement_distance\n",
    );
    for dt in [0.25f64, 0.125, 0.0625, 0.03125] {
        for (seed, offset) in [(1, -0.001), (2, 0.0), (3, 0.001)] {
            let phi = 0.86 - 0.3 * dt.powf(0.6) + offset;
            csv += &format!("{dt},{seed},1,1,NaN,none,0,0,1,{dt},{phi},NaN\n");
        }
    }
    fs::write(part.join("study.csv"), csv).unwrap();
    let o = colony(
        tmp.path(),
        &["study", "--merge", "part", "--out", "merged"],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = fs::read_to_string(tmp.path().join("merged/study.md")).unwrap();
    let mean = 0.86 - 0.3 * 0.03125f64.powf(0.6);
    assert!(
        md.contains(&format!("| all | 0.03125 | 3 | {mean:.4} | 0.0010 |")),
        "{md}"
    );
    assert!(
        md.contains(&format!(
            "| all | 3 | 0.60 | 0.8600 | {mean:.4} | {:.4} | 0.8595–0.8605 |",
            0.86 - mean
        )),
        "{md}"
    );

    // A real study: seeds vary as any field does, and each mean is the mean of the rows.
    let scen = repo("scenarios/colony_small_2d.json");
    let o = colony(
        tmp.path(),
        &[
            "study",
            scen.to_str().unwrap(),
            "--vary",
            "time.dt=0.0625,0.03125,0.015625",
            "--vary",
            "seed=1,2",
            "--no-fine-run",
            "--out",
            "real",
        ],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = fs::read_to_string(tmp.path().join("real/study.csv")).unwrap();
    let md = fs::read_to_string(tmp.path().join("real/study.md")).unwrap();
    for dt in ["0.0625", "0.03125", "0.015625"] {
        let phis: Vec<f64> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').collect::<Vec<_>>())
            .filter(|f| f[0] == dt)
            .map(|f| f[10].parse().unwrap())
            .collect();
        assert_eq!(phis.len(), 2);
        let mean = (phis[0] + phis[1]) / 2.0;
        assert!(
            md.contains(&format!("| all | {dt} | 2 | {mean:.4} |")),
            "{dt}: {md}"
        );
    }
}

#[test]
fn a_malformed_part_is_bad_input_and_an_old_one_merges() {
    let tmp = tempfile::tempdir().unwrap();
    let header = "time.dt,steps,wall_time_s,error,reference,max_overlap,momentum,\
                  relaxation_iterations,dt,packing_fraction,least_displacement_distance";
    let merge = |csv: &str| {
        let part = tmp.path().join("part");
        fs::create_dir_all(&part).unwrap();
        fs::write(part.join("study.csv"), csv).unwrap();
        let o = colony(
            tmp.path(),
            &["study", "--merge", "part", "--out", "merged"],
            None,
        );
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    for (csv, expected) in [
        (
            "time.dt,steps\n0.1,3\n".to_string(),
            "line 1: not a study's header",
        ),
        (
            // The oldest study's columns end at `dt`: one that stops before it is not a study.
            "time.dt,steps,wall_time_s,error,reference,max_overlap,momentum,relaxation_iterations\n\
             0.1,3,1,2e-3,fine_run,0,0,1\n"
                .to_string(),
            "line 1: not a study's header",
        ),
        (
            format!("{header}\n0.1,3,1,NaN,none,0,0,1,0.1\n"),
            "line 2: 9 fields where the header has 11",
        ),
        (
            format!("{header}\n0.1,3,fast,NaN,none,0,0,1,0.1,0.8,NaN\n"),
            "line 2: wall_time_s: \"fast\" is not a number",
        ),
        (
            format!(
                "{header}\n0.1,3,1,NaN,none,0,0,1,0.1,0.8,NaN\n0.1,-3,1,NaN,none,0,0,1,0.1,0.8,NaN\n"
            ),
            "line 3: steps: \"-3\" is not a count",
        ),
    ] {
        let (code, err) = merge(&csv);
        assert_eq!(code, Some(2), "{err}");
        assert!(err.contains("study.csv") && err.contains(expected), "{err}");
    }
    // A study written before the packing fraction was added ends at `dt`.
    let (code, err) = merge(
        "time.dt,steps,wall_time_s,error,reference,max_overlap,momentum,relaxation_iterations,dt\n\
         0.1,3,1,2e-3,fine_run,0,0,1,0.1\n",
    );
    assert_eq!(code, Some(0), "{err}");
    let csv = fs::read_to_string(tmp.path().join("merged/study.csv")).unwrap();
    assert_eq!(
        csv,
        format!("{header}\n0.1,3,1,2e-3,fine_run,0e0,0e0,1,0.1,NaN,NaN\n")
    );
}

#[test]
fn a_row_is_its_run_and_its_error_is_the_distance_from_the_run_at_a_quarter_of_its_step() {
    // A small colony has no closed form: its row's error is measured against the same scene at a
    // quarter of the step. Both runs are repeated here, in this process, and every column the
    // run gives must be theirs to the bit (outputs are deterministic).
    let tmp = tempfile::tempdir().unwrap();
    let o = colony(
        tmp.path(),
        &[
            "study",
            repo("scenarios/colony_small_2d.json").to_str().unwrap(),
            "--vary",
            "time.dt=0.0625",
            "--vary",
            "time.t_end=2.5",
            "--out",
            "o",
        ],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = fs::read_to_string(tmp.path().join("o/study.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let fields: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(lines.next(), None);
    let col = |name: &str| fields[header.iter().position(|h| *h == name).unwrap()];
    let num = |name: &str| col(name).parse::<f64>().unwrap();

    let mut s = common::scenario("colony_small_2d.json");
    s.time.dt = 0.0625;
    s.time.t_end = 2.5;
    let run = simulate(&s).unwrap();
    let mut fine = s.clone();
    fine.time.dt /= 4.0;
    let reference = simulate(&fine).unwrap();
    let error = run
        .grains
        .iter()
        .zip(&reference.grains)
        .map(|(a, b)| {
            a.0.iter()
                .zip(&b.0)
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max);
    assert!(error > 0.0);
    assert_eq!(num("error").to_bits(), error.to_bits(), "error");
    assert_eq!(col("reference"), "fine_run");
    let last = run.rows.last().unwrap();
    let momentum = last.momentum.iter().map(|p| p * p).sum::<f64>().sqrt();
    for (name, expected) in [
        ("steps", s.steps() as f64),
        ("max_overlap", last.max_overlap),
        ("momentum", momentum),
        ("relaxation_iterations", run.total_iterations as f64),
        ("dt", 0.0625),
        ("packing_fraction", run.packing_fraction),
    ] {
        assert_eq!(num(name).to_bits(), expected.to_bits(), "{name}");
    }
    // Not a relaxation study: no audit, and no distance from least displacement.
    assert!(num("least_displacement_distance").is_nan());
}
