//! The `colony` binary end to end: outputs, round trip, bad input, the failure contract and
//! determinism across thread counts.

mod common;

use std::fs;

use common::{colony, paper_text, repo, write};
use serde_json::Value;

fn json(path: &std::path::Path) -> Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn run_writes_every_output_with_the_documented_fields() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = repo("scenarios/paper_two_grains.json");
    let out = tmp.path().join("o");
    let o = colony(
        tmp.path(),
        &[
            "run",
            scen.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "summary.json",
        "final.json",
        "series.csv",
        "colony.png",
        "series.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let s = json(&out.join("summary.json"));
    assert_eq!(s["grains"], 2);
    assert_eq!(s["steps"], 1000);
    assert_eq!(s["time"], 1.0);
    assert_eq!(s["converged"], true);
    // The default solver (pgs) warm-starts from the last step: steady growth needs almost no
    // sweeps (tests/paper_two_grains.rs pins the counts of each solver).
    assert!(s["relaxation_iterations"].as_u64().unwrap() <= 250);
    // Nothing integrates in the paper scene.
    assert!(s["integration_substeps"].is_null());
    assert!(s["wall_time_s"].as_f64().unwrap() >= 0.0);
    assert!(s["max_overlap"].as_f64().unwrap() <= 1e-10);
    let com = s["com"][0].as_f64().unwrap();
    assert!((com - (1.0 + std::f64::consts::PI * 0.1 / 4.0)).abs() < 1.1e-4);
    assert!(
        s["momentum"]
            .as_array()
            .unwrap()
            .iter()
            .all(|p| p.as_f64().unwrap().abs() <= 1e-12)
    );
    let series = fs::read_to_string(out.join("series.csv")).unwrap();
    let mut lines = series.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "t",
        "grains",
        "com_x",
        "momentum_x",
        "max_overlap",
        "iterations",
        "g1_r",
        "g1_x",
        "g0_ux",
    ] {
        assert!(header.contains(&col), "series.csv lacks {col}");
    }
    assert_eq!(
        lines.count(),
        1001,
        "one row per step plus the initial state"
    );
    // No temporary file is left behind.
    let leftovers: Vec<_> = fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| {
            let n = e.unwrap().file_name().to_string_lossy().into_owned();
            n.contains(".tmp").then_some(n)
        })
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn final_json_loads_back_as_a_scenarios_grains() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = write(
        tmp.path(),
        "a.json",
        &paper_text().replace("\"t_end\": 1.0", "\"t_end\": 0.6"),
    );
    let o = colony(tmp.path(), &["run", &scen, "--out", "a"], None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fin = json(&tmp.path().join("a/final.json"));
    assert_eq!(fin["time"], 0.6);
    // Continue from it: the grains of final.json, t_start = its time.
    let mut next: Value = serde_json::from_str(&paper_text()).unwrap();
    next["grains"] = fin["grains"].clone();
    next["time"]["t_start"] = fin["time"].clone();
    let scen2 = write(tmp.path(), "b.json", &next.to_string());
    let o = colony(tmp.path(), &["run", &scen2, "--out", "b"], None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let whole = write(tmp.path(), "c.json", &paper_text());
    let o = colony(tmp.path(), &["run", &whole, "--out", "c"], None);
    assert!(o.status.success());
    let b = json(&tmp.path().join("b/final.json"));
    let c = json(&tmp.path().join("c/final.json"));
    for k in 0..2 {
        for axis in 0..2 {
            let (x, y) = (
                b["grains"][k]["position"][axis].as_f64().unwrap(),
                c["grains"][k]["position"][axis].as_f64().unwrap(),
            );
            // final.json carries no solver warm-start memory, so the continued run takes other
            // (equally converged) sweeps: agreement to round-off, not to the bit.
            assert!(
                (x - y).abs() < 1e-10,
                "grain {k}: continued {x} vs whole {y}"
            );
        }
    }
}

/// Each bad input: exit code 2, a message naming the file, the JSON path and the problem, no
/// panic, and no output directory.
#[test]
fn bad_input_is_reported_with_file_path_and_problem() {
    let tmp = tempfile::tempdir().unwrap();
    let paper = paper_text();
    let cases: Vec<(&str, String, &str, &str)> = vec![
        (
            "invalid.json",
            "{ \"dimension\": 2,, }".into(),
            "",
            "line 1",
        ),
        (
            "unknown.json",
            paper.replace("\"density\": 1.0", "\"densty\": 1.0"),
            "densty",
            "unknown field `densty`",
        ),
        (
            "missing.json",
            paper.replace("\"dimension\": 2,", ""),
            "",
            "missing field `dimension`",
        ),
        (
            "dimension.json",
            paper.replace("[1.1, 0.0]", "[1.1, 0.0, 0.0]"),
            "grains[1].position",
            "expected a vector of 2 components",
        ),
        (
            "dt.json",
            paper.replace("\"dt\": 0.001", "\"dt\": 0"),
            "time.dt",
            "must be positive",
        ),
        (
            "radius.json",
            paper.replace("\"radius\": 0.1 }", "\"radius\": -0.1 }"),
            "grains[0].radius",
            "cannot be negative",
        ),
        (
            "type.json",
            paper.replace("\"max_iterations\": 10000", "\"max_iterations\": \"many\""),
            "relaxation.max_iterations",
            "invalid type",
        ),
    ];
    for (name, text, path, problem) in cases {
        let file = write(tmp.path(), name, &text);
        let out = tmp.path().join(format!("out-{name}"));
        let o = colony(
            tmp.path(),
            &["run", &file, "--out", out.to_str().unwrap()],
            None,
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(name), "{name}: file not named: {err}");
        assert!(err.contains(path), "{name}: path {path} not named: {err}");
        assert!(err.contains(problem), "{name}: problem not said: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(!out.exists(), "{name}: an output directory was created");
    }
    let o = colony(tmp.path(), &["run", "no/such/file.json"], None);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no/such/file.json: cannot read"));
}

#[test]
fn non_convergence_stops_with_code_3_and_keeps_the_last_good_state() {
    let tmp = tempfile::tempdir().unwrap();
    // One sweep at factor 0.5 halves the overlap: never under 1e-10 once the bud grows.
    let text = paper_text()
        .replace("\"max_iterations\": 10000", "\"max_iterations\": 1")
        .replace("\"factor\": 1.0", "\"factor\": 0.5");
    let file = write(tmp.path(), "stuck.json", &text);
    let o = colony(tmp.path(), &["run", &file, "--out", "o"], None);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("did not converge at step 501"), "{err}");
    assert!(err.contains("between grains 0 and 1"), "{err}");
    let out = tmp.path().join("o");
    let s = json(&out.join("summary.json"));
    assert_eq!(s["converged"], false);
    assert_eq!(s["status"], "not_converged");
    assert_eq!(s["steps"], 500);
    assert!(
        !out.join("final.json").exists(),
        "no final state for a failed run"
    );
    let last = json(&out.join("last_good.json"));
    assert_eq!(last["time"], 0.5);
    assert_eq!(
        last["grains"][1]["radius"], 0.0,
        "the state before the failing step"
    );
    // The last good state loads back as a scenario's grains.
    let mut next: Value = serde_json::from_str(&paper_text()).unwrap();
    next["grains"] = last["grains"].clone();
    next["time"]["t_start"] = last["time"].clone();
    let again = write(tmp.path(), "again.json", &next.to_string());
    let o = colony(tmp.path(), &["run", &again, "--out", "again"], None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["series.csv", "summary.json", "last_good.json"] {
        let text = fs::read_to_string(out.join(f)).unwrap();
        assert!(
            !text.contains("NaN") && !text.contains("inf"),
            "{f} has a non-finite value"
        );
    }
}

#[test]
fn outputs_are_bit_identical_on_one_and_two_threads_and_across_reruns() {
    let tmp = tempfile::tempdir().unwrap();
    for file in [
        "paper_two_grains.json",
        "paper_two_spheres_3d.json",
        "paper_spring_dashpot.json",
        "colony_small_2d.json",
    ] {
        let scen = repo(&format!("scenarios/{file}"));
        let mut outputs = Vec::new();
        for (k, threads) in [1, 2, 2].into_iter().enumerate() {
            let out = tmp.path().join(format!("{file}-{k}"));
            let o = colony(
                tmp.path(),
                &[
                    "run",
                    scen.to_str().unwrap(),
                    "--out",
                    out.to_str().unwrap(),
                ],
                Some(threads),
            );
            assert!(o.status.success());
            outputs.push((
                fs::read(out.join("final.json")).unwrap(),
                fs::read(out.join("series.csv")).unwrap(),
            ));
        }
        assert!(
            outputs.windows(2).all(|w| w[0] == w[1]),
            "{file}: outputs differ"
        );
    }
}

#[test]
fn validate_checks_every_file_and_names_the_bad_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let good = repo("scenarios/paper_two_grains.json");
    let bad = write(
        tmp.path(),
        "bad.json",
        &paper_text().replace("\"dt\": 0.001", "\"dt\": -1"),
    );
    let o = colony(tmp.path(), &["validate", good.to_str().unwrap()], None);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("ok (2-D, 2 grains, 1000 steps)"));
    let o = colony(
        tmp.path(),
        &["validate", good.to_str().unwrap(), &bad],
        None,
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.json: time.dt (line 4, column"), "{err}");
    assert!(!tmp.path().join("out").exists());
}

#[test]
fn an_earlier_run_is_not_mixed_with_a_new_one_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = write(
        tmp.path(),
        "s.json",
        &paper_text().replace("\"t_end\": 1.0", "\"t_end\": 0.1"),
    );
    assert!(
        colony(tmp.path(), &["run", &scen, "--out", "o"], None)
            .status
            .success()
    );
    let o = colony(tmp.path(), &["run", &scen, "--out", "o"], None);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("pass --force"));
    std::fs::write(tmp.path().join("o/notes.txt"), "mine").unwrap();
    let o = colony(tmp.path(), &["run", &scen, "--out", "o", "--force"], None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(tmp.path().join("o/notes.txt")).unwrap(),
        "mine",
        "--force removes only run outputs"
    );
}

/// An output directory that cannot be made is bad input, found before any step and before
/// anything is written: a regular file in its place, or a nearest existing ancestor that is a
/// read-only directory (its mode, which even root's runs respect here). A relative `--out`
/// whose ancestors do not exist yet is probed at the working directory.
#[test]
fn an_output_directory_that_cannot_be_written_is_refused_before_the_run() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = tempfile::tempdir().unwrap();
    let scen = write(
        tmp.path(),
        "s.json",
        &paper_text().replace("\"t_end\": 1.0", "\"t_end\": 0.1"),
    );
    fs::write(tmp.path().join("taken"), "a file").unwrap();
    let locked = tmp.path().join("locked");
    fs::create_dir(&locked).unwrap();
    fs::set_permissions(&locked, fs::Permissions::from_mode(0o555)).unwrap();
    for (out, probe) in [("taken", "taken"), ("locked/a/b", "locked")] {
        let o = colony(tmp.path(), &["run", &scen, "--out", out], None);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{out}: {err}");
        assert!(
            err.contains(&format!(
                "output.dir {out}: {probe} is not a writable directory"
            )),
            "{err}"
        );
    }
    assert!(!locked.join("a").exists());
    fs::set_permissions(&locked, fs::Permissions::from_mode(0o755)).unwrap();
    let o = colony(tmp.path(), &["run", &scen, "--out", "fresh/a/b"], None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(tmp.path().join("fresh/a/b/final.json").exists());
}

#[test]
fn the_checked_in_schema_is_the_generated_one_and_the_reference_covers_it() {
    let checked_in = fs::read_to_string(repo("docs/scenario.schema.json")).unwrap();
    assert_eq!(
        checked_in,
        colony::scenario::json_schema(),
        "run `colony schema > docs/scenario.schema.json`"
    );
    let reference = fs::read_to_string(repo("docs/scenario.md")).unwrap();
    let schema: Value = serde_json::from_str(&checked_in).unwrap();
    let mut names = Vec::new();
    let mut collect = |props: &Value| {
        for k in props.as_object().unwrap().keys() {
            names.push(k.clone());
        }
    };
    collect(&schema["properties"]);
    for def in schema["$defs"].as_object().unwrap().values() {
        if let Some(p) = def.get("properties") {
            collect(p);
        }
    }
    for name in names {
        assert!(
            reference.contains(&format!("`{name}`")),
            "docs/scenario.md does not document `{name}`"
        );
    }
    // The schema's enums are the scenario's spellings.
    assert!(checked_in.contains("\"end_of_step\"") && checked_in.contains("\"multilevel\""));
}

#[test]
fn plan_prints_stages_and_detection() {
    let tmp = tempfile::tempdir().unwrap();
    let o = colony(
        tmp.path(),
        &[
            "plan",
            repo("scenarios/colony_small_2d.json").to_str().unwrap(),
        ],
        None,
    );
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.starts_with(
            "scenario colony-small-2d (2-D, 1 grain at t = 0, 352 steps of dt = 0.015625 to t = 5.5)"
        ),
        "{text}"
    );
    assert!(text.contains("3. Bud             bud_grains"), "{text}");
    // The gates the schedule puts on the explicit step and the logging, and on nothing else.
    let line = |stage: &str| text.lines().find(|l| l.contains(stage)).unwrap_or_default();
    assert!(
        line("7. Integrate")
            .ends_with("[run if relaxation_converged (every overlap under tolerance)]"),
        "{text}"
    );
    assert!(
        line("8. Log").contains("[run if relaxation_converged and integration_stable"),
        "{text}"
    );
    assert_eq!(text.matches("run if").count(), 2, "{text}");
    assert!(
        text.contains("contact detection: uniform cell grid"),
        "{text}"
    );
    assert!(text.contains("solver pgs"), "{text}");
}

#[test]
fn every_shipped_scene_validates() {
    let tmp = tempfile::tempdir().unwrap();
    let mut files: Vec<String> = fs::read_dir(repo("scenarios"))
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension().is_some_and(|x| x == "json")).then(|| p.display().to_string())
        })
        .collect();
    files.sort();
    assert!(files.iter().any(|f| f.ends_with("yeast_colony_2d.json")));
    let mut args = vec!["validate"];
    args.extend(files.iter().map(String::as_str));
    let o = colony(tmp.path(), &args, None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn bench_skips_the_parts_set_to_zero_or_none() {
    let tmp = tempfile::tempdir().unwrap();
    let o = colony(
        tmp.path(),
        &[
            "bench",
            "--sizes",
            "0,100",
            "--packing",
            "0",
            "--memory",
            "0",
            "--colony",
            "none",
            "--out",
            "b",
        ],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut written: Vec<String> = fs::read_dir(tmp.path().join("b"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    assert_eq!(written, ["ceilings.csv", "scaling.csv", "scaling.png"]);
    // A size of 0 is no size: the rows are all of the 100 grains.
    let csv = fs::read_to_string(tmp.path().join("b/scaling.csv")).unwrap();
    let sizes: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert!(
        !sizes.is_empty() && sizes.iter().all(|&n| n == "100"),
        "{csv}"
    );
}

#[test]
fn bench_packing_runs_only_the_solvers_it_is_given() {
    let tmp = tempfile::tempdir().unwrap();
    let args = |solvers: &'static str, out: &'static str| {
        [
            "bench",
            "--sizes",
            "0",
            "--memory",
            "0",
            "--colony",
            "none",
            "--packing",
            "200",
            "--packing-solvers",
            solvers,
            "--out",
            out,
        ]
    };
    let o = colony(tmp.path(), &args("fire,apgd", "b"), None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = fs::read_to_string(tmp.path().join("b/packing.csv")).unwrap();
    let solvers: Vec<&str> = csv
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(solvers, ["fire", "apgd"], "{csv}");
    // An unknown name is bad input, refused before anything runs or is written.
    let o = colony(tmp.path(), &args("fire,newton", "c"), None);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("unknown solver \"newton\""),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!tmp.path().join("c").exists());
}

#[test]
fn bench_writes_every_part_with_measured_numbers() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bench");
    let o = colony(
        tmp.path(),
        &[
            "bench",
            "--sizes",
            "100,400",
            "--packing",
            "300",
            "--memory",
            "2000",
            "--colony",
            repo("scenarios/colony_small_2d.json").to_str().unwrap(),
            "--solvers",
            "mprgp,gauss_seidel",
            "--budget",
            "30",
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "memory.csv",
        "ceilings.csv",
        "scaling.csv",
        "scaling.png",
        "packing.csv",
        "colony.csv",
        "colony.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let data = |f: &str| -> Vec<Vec<String>> {
        fs::read_to_string(out.join(f))
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .skip(1)
            .map(|l| l.split(',').map(String::from).collect())
            .collect()
    };
    // The loose lattice of 2000 grains and the squeezed one of 200 that interior_point relaxes.
    let memory = data("memory.csv");
    assert_eq!(memory.len(), 2);
    for (row, (grains, lattice, solver)) in memory.iter().zip([
        ("2000", "loose", "pgs"),
        ("200", "squeezed", "interior_point"),
    ]) {
        assert_eq!([&row[0][..], &row[1], &row[2]], [grains, lattice, solver]);
        let bytes: f64 = row[5].parse().unwrap();
        assert!(bytes > 50.0 && bytes < 1e6, "bytes per grain {row:?}");
        // The peak over the baseline, in bytes, per grain (written to a tenth); the baseline
        // is measured too (a process holds more than 100 KiB before its set-up).
        let n = |k: usize| row[k].parse::<f64>().unwrap();
        assert!(n(3) > 100.0 && n(4) > n(3), "{row:?}");
        assert!(
            ((n(4) - n(3)) * 1024.0 / n(0) - bytes).abs() <= 0.05,
            "{row:?}"
        );
    }
    // The machine's ceilings, each loop on one thread and on two: the triad over 8 values a
    // grain of the largest size, at least 512 (4096 values here, 24 bytes each), and the
    // multiply-add chains, 64 tasks of 16 chains of a step for each 8 grains (64 steps here).
    // The rate is the work over the time, the speed-up the one-thread time over this row's
    // (each to the digits written).
    let ceilings = data("ceilings.csv");
    let kinds: Vec<[&str; 3]> = ceilings.iter().map(|r| [&r[0][..], &r[1], &r[2]]).collect();
    assert_eq!(
        kinds,
        [
            ["triad_bytes", "1", "98304"],
            ["triad_bytes", "2", "98304"],
            ["chain_multiply_adds", "1", "65536"],
            ["chain_multiply_adds", "2", "65536"],
        ]
    );
    for row in &ceilings {
        let n = |k: usize| row[k].parse::<f64>().unwrap();
        assert!(n(3) > 0.0, "{row:?}");
        assert!((n(4) / (n(2) / n(3) / 1e9) - 1.0).abs() < 1e-3, "{row:?}");
        let one = ceilings
            .iter()
            .find(|o| o[0] == row[0] && o[1] == "1")
            .unwrap();
        let ratio = one[3].parse::<f64>().unwrap() / n(3);
        assert!((n(5) - ratio).abs() <= 6e-4 * (1.0 + ratio), "{row:?}");
    }
    // Two sizes, in random and sorted order, on one and two threads; every time positive (a
    // sweep's marginal time too: five sweeps took longer than one).
    let scaling = data("scaling.csv");
    assert_eq!(scaling.len(), 8);
    for (row, order) in scaling
        .iter()
        .zip(["random", "random", "morton", "morton"].iter().cycle())
    {
        assert_eq!(row[1], *order, "{row:?}");
        for k in 4..7 {
            assert!(row[k].parse::<f64>().unwrap() > 0.0, "{row:?}");
        }
        // The pairs are those of the packing, in either order; the rates are grains over a
        // sweep's time, and the speed-ups the one-thread row's time over this row's (each to
        // the digits written).
        let n = |k: usize| row[k].parse::<f64>().unwrap();
        let (x, r) = colony::cli::bench::dense_packing(row[0].parse().unwrap(), 1);
        let pairs = colony::kernel::geometry::grid_pairs(&x, &r, 0.0).len();
        assert_eq!(row[2], pairs.to_string(), "{row:?}");
        let close = |a: f64, b: f64, digits: f64| (a / b - 1.0).abs() < digits;
        assert!(
            close(n(7), n(0) / n(5), 1e-3) && close(n(8), n(0) / n(6), 1e-3),
            "{row:?}"
        );
        let one = scaling
            .iter()
            .find(|o| o[0] == row[0] && o[1] == row[1] && o[3] == "1")
            .unwrap();
        for (speedup, time) in [(9, 4), (10, 5), (11, 6)] {
            let ratio = one[time].parse::<f64>().unwrap() / n(time);
            assert!(
                (n(speedup) - ratio).abs() <= 6e-4 * (1.0 + ratio),
                "{row:?} against {one:?}"
            );
        }
    }
    // The tolerance is a thousandth of the packing's mean radius, which the header gives.
    let (_, r) = colony::cli::bench::dense_packing(300, 2);
    let mean = r.iter().sum::<f64>() / 300.0;
    let text = fs::read_to_string(out.join("packing.csv")).unwrap();
    assert!(
        text.starts_with(&format!(
            "# 300 discs, packing fraction 0.9 before, tolerance 1e-3 of the mean radius {mean:.4};"
        )),
        "{text}"
    );
    // Every solver reaches the tolerance on a fresh contact list; costs are against the lowest.
    let packing = data("packing.csv");
    assert_eq!(packing.len(), 8, "one row per solver");
    let mut lowest = f64::INFINITY;
    for row in &packing {
        assert_eq!(row[6], "true", "{row:?}");
        assert!(row[7].parse::<f64>().unwrap() <= 1e-3, "{row:?}");
        let ratio: f64 = row[8].parse().unwrap();
        assert!(ratio >= 1.0, "{row:?}");
        lowest = lowest.min(ratio);
    }
    assert_eq!(lowest, 1.0);
    // The colony grows to 64 grains with both solvers.
    let colony_rows = data("colony.csv");
    for solver in ["mprgp", "gauss_seidel"] {
        let last = colony_rows.iter().rev().find(|r| r[0] == solver).unwrap();
        assert_eq!(last[2], "64", "{solver}: {last:?}");
        // Steps count from 1, and the total is the steps' times so far (each written to
        // 1e-5 s, the total to 1e-4 s).
        let mut total = 0.0;
        for (k, row) in colony_rows.iter().filter(|r| r[0] == solver).enumerate() {
            assert_eq!(row[1], (k + 1).to_string(), "{row:?}");
            total += row[4].parse::<f64>().unwrap();
            let written: f64 = row[5].parse().unwrap();
            assert!(
                (written - total).abs() <= 5e-5 + 5e-6 * (k + 1) as f64,
                "{row:?}: {total}"
            );
        }
    }
}

#[test]
fn log_levels_follow_the_flags_and_rust_log_overrides_them() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write(
        tmp.path(),
        "short.json",
        &paper_text().replace("\"t_end\": 1.0", "\"t_end\": 0.01"),
    );
    // The run's one info line: "paper-two-grains: 10 steps, 2 grains, plan …".
    let runs = std::cell::Cell::new(0);
    let stderr = |flags: &[&str], rust_log: Option<&str>| {
        runs.set(runs.get() + 1);
        let out = tmp.path().join(format!("o{}", runs.get()));
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_colony"));
        cmd.current_dir(tmp.path()).env_remove("RUST_LOG");
        cmd.args(flags)
            .args(["run", &file, "--force", "--out"])
            .arg(&out);
        if let Some(v) = rust_log {
            cmd.env("RUST_LOG", v);
        }
        let o = cmd.output().expect("the colony binary runs");
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{flags:?} {rust_log:?}: {err}");
        err
    };
    let info = |err: &str| err.contains("INFO") && err.contains("10 steps, 2 grains");
    assert!(!info(&stderr(&[], None)), "warnings only by default");
    assert!(info(&stderr(&["-v"], None)), "-v logs info");
    assert!(
        !info(&stderr(&["-v"], Some("colony_cli=warn"))),
        "RUST_LOG overrides -v"
    );
    assert!(
        info(&stderr(&[], Some("colony_cli=info"))),
        "RUST_LOG names a target"
    );
    assert!(
        info(&stderr(&["-q"], Some("info"))),
        "a bare level is the default"
    );
    assert!(
        info(&stderr(&["-v"], Some(" "))),
        "an empty RUST_LOG is unset"
    );
    let bad = stderr(&["-v"], Some("colony_cli=loud"));
    assert!(
        bad.contains("RUST_LOG=\"colony_cli=loud\" is not a log filter") && info(&bad),
        "a bad RUST_LOG is reported and the flags kept: {bad}"
    );
}
