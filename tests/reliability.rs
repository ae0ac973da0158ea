//! Checkpoints, restart and crash safety, with real child processes: a run resumed from any
//! checkpoint ends byte for byte like the uninterrupted one; SIGKILL at any moment leaves only
//! complete files; SIGINT and SIGTERM stop cleanly with a checkpoint.

mod common;

use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{colony, repo, write};
use serde_json::Value;

fn with_checkpoints(file: &str, every: u64, patch: impl Fn(&mut Value)) -> String {
    let mut s: Value =
        serde_json::from_str(&fs::read_to_string(repo(&format!("scenarios/{file}"))).unwrap())
            .unwrap();
    s["output"] = serde_json::json!({ "every": 1, "checkpoint_every": every });
    patch(&mut s);
    s.to_string()
}

/// Runs `scen` to its end into `tmp/<name>` and returns that directory.
fn run_to_end(tmp: &Path, scen: &str, name: &str) -> std::path::PathBuf {
    let out = tmp.join(name);
    let o = colony(tmp, &["run", scen, "--out", out.to_str().unwrap()], None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// `colony resume CHECKPOINT --out OUT`, run in `tmp`.
fn resume_into(tmp: &Path, checkpoint: &Path, out: &Path) -> std::process::Output {
    colony(
        tmp,
        &[
            "resume",
            checkpoint.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    )
}

fn newest_checkpoint(dir: &Path) -> Option<std::path::PathBuf> {
    let mut all: Vec<_> = fs::read_dir(dir.join("checkpoints"))
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    all.sort();
    all.pop()
}

#[test]
fn resuming_from_any_checkpoint_is_bit_identical_with_every_solver_in_2d_and_3d() {
    let tmp = tempfile::tempdir().unwrap();
    // Every solver: each keeps its own state between steps (`pgs` its separations,
    // `interior_point` a symbolic factorisation a resumed run rebuilds, `fire` velocities only
    // within a step, `gauss_seidel` none,
    // which its checkpoint once claimed wrongly and a resume panicked on), and none of it may
    // change a bit.
    let solvers = [
        "jacobi",
        "jacobi_averaged",
        "gauss_seidel",
        "pgs",
        "multilevel",
        "apgd",
        "mprgp",
        "interior_point",
        "fire",
    ];
    let small = [40, 160, 320];
    let runs = solvers
        .iter()
        .map(|&s| ("colony_small_2d.json", Some(s), small))
        .chain([
            ("colony_small_3d.json", None, small),
            ("colony_small_2d_bipolar.json", None, small),
            // Its growth layer pauses buds at radius 0, and `interior_point` splits the
            // massless grains' pairs off to `pgs`, with a warm start of their own. Of its 144
            // steps to `t = 9`, those from step 100 (`t = 6.25`, a budding) on hold massless
            // buds.
            ("yeast_colony_2d_nutrients.json", None, [40, 100, 120]),
        ]);
    for (file, solver, steps) in runs {
        let text = with_checkpoints(file, 20, |s| {
            if let Some(solver) = solver {
                s["relaxation"]["solver"] = solver.into();
            }
            if file.contains("nutrients") {
                s["time"]["t_end"] = 9.0.into();
            }
        });
        let file = &format!(
            "{}{file}",
            solver.map_or(String::new(), |s| format!("{s}-"))
        );
        let scen = write(tmp.path(), file, &text);
        let whole = run_to_end(tmp.path(), &scen, &format!("{file}-whole"));
        for step in steps {
            let cp = whole.join(format!("checkpoints/checkpoint_{step:08}.json"));
            let out = tmp.path().join(format!("{file}-from-{step}"));
            let o = resume_into(tmp.path(), &cp, &out);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            for f in ["final.json", "series.csv"] {
                assert!(
                    fs::read(whole.join(f)).unwrap() == fs::read(out.join(f)).unwrap(),
                    "{file}: {f} differs after resuming at step {step}"
                );
            }
        }
    }
}

/// Every visible file of an output directory is complete: JSON parses, CSV rows all have the
/// header's width, PNGs end with their IEND chunk.
fn assert_complete(dir: &Path) {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = fs::read_dir(&d) else {
            continue;
        };
        for entry in entries.flatten() {
            let p = entry.path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if name.starts_with('.') {
                continue; // temporaries, renamed into place only when complete
            }
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let bytes = fs::read(&p).unwrap();
            match p.extension().and_then(|x| x.to_str()) {
                Some("json") => {
                    serde_json::from_slice::<Value>(&bytes)
                        .unwrap_or_else(|e| panic!("{name}: {e}"));
                }
                Some("csv") => {
                    let text = String::from_utf8(bytes).unwrap();
                    let mut lines = text.lines();
                    let width = lines.next().unwrap().split(',').count();
                    assert!(text.ends_with('\n'), "{name} ends mid-line");
                    assert!(
                        lines.all(|l| l.split(',').count() == width),
                        "{name} has a short row"
                    );
                }
                Some("png") => assert!(
                    bytes.ends_with(&[0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82]),
                    "{name} truncated"
                ),
                _ => {}
            }
        }
    }
}

fn long_scene(tmp: &Path) -> String {
    // The seed's two grains for 10^5 steps: long enough to be killed mid-run.
    let text = with_checkpoints("paper_two_grains.json", 5_000, |s| {
        s["time"]["dt"] = serde_json::json!(1e-5);
        s["output"]["every"] = serde_json::json!(100);
    });
    write(tmp, "long.json", &text)
}

fn spawn_run(tmp: &Path, scen: &str, out: &str) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_colony"))
        .current_dir(tmp)
        .args(["run", scen, "--out", out])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn wait_for_checkpoint(dir: &Path, child: &mut std::process::Child) -> bool {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(60) {
        if newest_checkpoint(dir).is_some() {
            return true;
        }
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

#[test]
fn sigkill_at_any_moment_leaves_complete_files_and_a_loadable_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = long_scene(tmp.path());
    let reference = run_to_end(tmp.path(), &scen, "reference");
    let mut resumed = 0;
    for (k, delay) in [0u64, 3, 20, 60, 150].into_iter().enumerate() {
        let out = format!("killed-{k}");
        let mut child = spawn_run(tmp.path(), &scen, &out);
        let dir = tmp.path().join(&out);
        if delay > 0 && wait_for_checkpoint(&dir, &mut child) {
            std::thread::sleep(Duration::from_millis(delay));
        }
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        assert_complete(&dir);
        if let Some(cp) = newest_checkpoint(&dir) {
            let o = colony(tmp.path(), &["resume", cp.to_str().unwrap()], None);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            assert_complete(&dir);
            assert!(
                fs::read(reference.join("final.json")).unwrap()
                    == fs::read(dir.join("final.json")).unwrap(),
                "resumed after SIGKILL: final.json differs"
            );
            resumed += 1;
        }
    }
    assert!(
        resumed >= 3,
        "only {resumed} kills landed after a checkpoint"
    );
}

#[test]
fn sigint_and_sigterm_stop_cleanly_with_a_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = long_scene(tmp.path());
    let reference = run_to_end(tmp.path(), &scen, "reference");
    let mut stopped = 0;
    for signal in ["-INT", "-TERM"] {
        let out = format!("signal{signal}");
        let mut child = spawn_run(tmp.path(), &scen, &out);
        let dir = tmp.path().join(&out);
        assert!(
            wait_for_checkpoint(&dir, &mut child),
            "no checkpoint before the run ended"
        );
        let status = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
        let code = child.wait().unwrap().code();
        if code == Some(0) {
            continue; // the run finished before the signal arrived
        }
        assert_eq!(code, Some(4), "{signal}: exit code");
        stopped += 1;
        let summary: Value =
            serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["status"], "interrupted");
        // No final state, so no picture of one either.
        for file in ["final.json", "colony.png", "series.png"] {
            assert!(!dir.join(file).exists(), "{signal}: {file}");
        }
        assert_complete(&dir);
        let cp = newest_checkpoint(&dir).unwrap();
        let o = colony(tmp.path(), &["resume", cp.to_str().unwrap()], None);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(
            fs::read(reference.join("final.json")).unwrap()
                == fs::read(dir.join("final.json")).unwrap()
        );
        assert!(
            fs::read(reference.join("series.csv")).unwrap()
                == fs::read(dir.join("series.csv")).unwrap()
        );
    }
    assert!(stopped >= 1, "no signal arrived before its run finished");
}

/// A run resumed in its own directory continues its `ParaView` collection: `colony.pvd` keeps
/// the entries up to the checkpoint, the resumed steps write the rest again, and the collection
/// and every snapshot end byte for byte as the run left them.
#[test]
fn a_run_resumed_in_place_continues_its_paraview_collection() {
    let tmp = tempfile::tempdir().unwrap();
    let file = "colony_small_2d.json";
    let text = with_checkpoints(file, 160, |s| {
        s["output"]["vtk"] = true.into();
        s["output"]["every"] = 32.into();
    });
    let scen = write(tmp.path(), file, &text);
    let whole = run_to_end(tmp.path(), &scen, "whole");
    let snapshots = |dir: &Path| {
        let mut all: Vec<(String, Vec<u8>)> = fs::read_dir(dir.join("vtk"))
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    fs::read(e.path()).unwrap(),
                )
            })
            .collect();
        all.sort();
        all
    };
    let (pvd, vtk) = (
        fs::read(whole.join("colony.pvd")).unwrap(),
        snapshots(&whole),
    );
    assert_eq!(vtk.len(), 12, "steps 0, 32, ..., 352");
    let cp = whole.join("checkpoints/checkpoint_00000160.json");
    let o = colony(tmp.path(), &["resume", cp.to_str().unwrap()], None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        fs::read(whole.join("colony.pvd")).unwrap() == pvd,
        "colony.pvd changed"
    );
    assert!(snapshots(&whole) == vtk, "the snapshots changed");
}

#[test]
fn an_inconsistent_checkpoint_is_refused_with_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let file = "colony_small_2d.json";
    let scen = write(tmp.path(), file, &with_checkpoints(file, 40, |_| {}));
    let whole = run_to_end(tmp.path(), &scen, "whole");
    let cp = whole.join("checkpoints/checkpoint_00000160.json");
    let good: Value = serde_json::from_str(&fs::read_to_string(&cp).unwrap()).unwrap();
    let grains = good["grains"].as_array().unwrap().len();
    assert!(
        good["contact_build"]["order"].as_array().unwrap().len() > 2,
        "the grid's list is built in a sorted order"
    );
    assert!(
        good["warm_start"][0].as_array().unwrap().len() > 1,
        "pgs keeps separations"
    );
    let corruptions: [(&str, fn(&mut Value, usize)); 9] = [
        // Until session 19 these two resumed and ran to the end, writing outputs.
        (
            "scenario.time.dt: the time step must be positive",
            |v, _| {
                v["scenario"]["time"]["dt"] = serde_json::json!(-0.015625);
            },
        ),
        ("grains[0].radius is -0.5, not a finite radius", |v, _| {
            v["grains"][0]["radius"] = serde_json::json!(-0.5);
        }),
        // Found by `tests/fuzz.rs`: it panicked in the first step's statistics.
        ("contact_build missing", |v, _| {
            v["contact_build"] = Value::Null;
        }),
        ("contact_build.order is not a permutation", |v, _| {
            let order = v["contact_build"]["order"].as_array_mut().unwrap();
            order[1] = order[0].clone();
        }),
        // A build record with fewer radii than positions panicked in the grid before session 11.
        ("but 1 radii", |v, _| {
            v["contact_build"]["radii"] = serde_json::json!([0.5]);
        }),
        ("contact_build.radii[0] is -1", |v, _| {
            v["contact_build"]["radii"][0] = serde_json::json!(-1.0);
        }),
        ("warm_start holds", |v, _| {
            v["warm_start"][1].as_array_mut().unwrap().pop();
        }),
        ("warm_start pair", |v, n| {
            v["warm_start"][0][0] = serde_json::json!([0, n]);
        }),
        ("warm_start pairs are not sorted", |v, _| {
            let pairs = v["warm_start"][0].as_array_mut().unwrap();
            pairs[1] = pairs[0].clone();
        }),
    ];
    for (k, (message, corrupt)) in corruptions.into_iter().enumerate() {
        let mut v = good.clone();
        corrupt(&mut v, grains);
        let bad = tmp.path().join(format!("bad{k}.json"));
        fs::write(&bad, v.to_string()).unwrap();
        let out = tmp.path().join(format!("resumed{k}"));
        let o = resume_into(tmp.path(), &bad, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{message}: resumed");
        assert!(err.contains(message), "{message}: {err}");
        assert!(
            err.contains(&format!("bad{k}.json: ")),
            "names the file: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.join("final.json").exists(), "{message}: wrote outputs");
    }
}

/// A dense random packing of `n` discs relaxed in one step by `solver`: a step that lasts
/// seconds in a test build, spent in the solver's iterations (or factorisations).
fn packing_scene(tmp: &Path, n: usize, solver: &str) -> String {
    let (x, r) = colony::cli::bench::dense_packing(n, 3);
    let grains: Vec<Value> = x
        .iter()
        .zip(&r)
        .map(|(x, r)| serde_json::json!({ "position": [x.x, x.y], "radius": r }))
        .collect();
    let scene = serde_json::json!({
        "name": format!("packing-{solver}"),
        "dimension": 2,
        "time": { "dt": 1.0, "t_end": 1.0 },
        "grains": grains,
        "relaxation": { "solver": solver, "tolerance": 1e-3, "max_iterations": 10_000_000 },
    });
    write(tmp, &format!("packing-{solver}.json"), &scene.to_string())
}

/// Sends `signals` to `child` in one shell, back to back, `after` its start; returns its exit
/// code and how long after the signals it came.
fn signal_after(
    child: &mut std::process::Child,
    after: Duration,
    signals: &[&str],
) -> (Option<i32>, Duration) {
    std::thread::sleep(after);
    let pid = child.id();
    let script: Vec<String> = signals.iter().map(|s| format!("kill {s} {pid}")).collect();
    let sent = Instant::now();
    let status = Command::new("sh")
        .args(["-c", &script.join("; ")])
        .status()
        .unwrap();
    assert!(status.success());
    let code = child.wait().unwrap().code();
    (code, sent.elapsed())
}

#[test]
fn an_interrupt_mid_relaxation_answers_within_a_second_and_resumes_bit_identically() {
    let tmp = tempfile::tempdir().unwrap();
    // `interior_point` spends its step in factorisations, `pgs` in sweeps.
    for (solver, n) in [("interior_point", 2000), ("pgs", 1000)] {
        let scen = packing_scene(tmp.path(), n, solver);
        let started = Instant::now();
        let reference = run_to_end(tmp.path(), &scen, &format!("{solver}-whole"));
        let whole = started.elapsed();
        // A third of the way into its only step; sooner, if the run (on a machine busy with
        // other tests when the reference ran) finished first.
        let mut delay = whole / 3;
        let dir = loop {
            let out = format!("{solver}-stopped-{}", delay.as_millis());
            let mut child = spawn_run(tmp.path(), &scen, &out);
            let (code, answered) = signal_after(&mut child, delay, &["-TERM"]);
            if code == Some(0) && delay > Duration::from_millis(200) {
                delay /= 2;
                continue;
            }
            assert_eq!(code, Some(4), "{solver}: exit code");
            assert!(
                answered < Duration::from_secs(1),
                "{solver}: exited {answered:?} after SIGTERM, a step takes {whole:?}"
            );
            break tmp.path().join(&out);
        };
        let summary: Value =
            serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["status"], "interrupted");
        assert_eq!(
            (summary["steps"].as_u64(), summary["time"].as_f64()),
            (Some(0), Some(0.0))
        );
        assert_complete(&dir);
        let cp = dir.join("checkpoints/checkpoint_00000000.json");
        let o = colony(tmp.path(), &["resume", cp.to_str().unwrap()], None);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for f in ["final.json", "series.csv"] {
            assert!(
                fs::read(reference.join(f)).unwrap() == fs::read(dir.join(f)).unwrap(),
                "{solver}: {f} differs after the interrupted step was run again"
            );
        }
    }
}

#[test]
fn a_second_signal_ends_the_run_at_once_writing_nothing_more() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = packing_scene(tmp.path(), 2000, "pgs");
    let mut child = spawn_run(tmp.path(), &scen, "twice");
    let (code, answered) =
        signal_after(&mut child, Duration::from_millis(1500), &["-INT", "-TERM"]);
    assert_eq!(code, Some(130), "exit code");
    assert!(
        answered < Duration::from_secs(1),
        "exited {answered:?} after the signals"
    );
    let dir = tmp.path().join("twice");
    assert!(!dir.join("summary.json").exists(), "wrote a summary");
    assert_complete(&dir);
}

#[test]
fn study_and_bench_answer_an_interrupt_within_a_second() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = packing_scene(tmp.path(), 2000, "pgs");
    let commands: [(&str, Vec<&str>, &str); 3] = [
        (
            "study",
            vec![
                "study",
                &scen,
                "--vary",
                "relaxation.tolerance=1e-3,2e-3",
                "--no-fine-run",
            ],
            "study",
        ),
        (
            "bench's packing",
            vec!["bench", "--sizes", "0", "--memory", "0", "--colony", "none"],
            "packing",
        ),
        (
            "bench's scaling",
            vec![
                "bench",
                "--packing",
                "0",
                "--memory",
                "0",
                "--colony",
                "none",
            ],
            "scaling",
        ),
    ];
    for (what, mut args, out) in commands {
        match out {
            "packing" => args.extend(["--packing", "3000", "--packing-solvers", "pgs"]),
            "scaling" => args.extend(["--sizes", "300000"]),
            _ => {}
        }
        args.extend(["--out", out]);
        let mut child = Command::new(env!("CARGO_BIN_EXE_colony"))
            .current_dir(tmp.path())
            .args(&args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let (code, answered) = signal_after(&mut child, Duration::from_millis(1500), &["-INT"]);
        assert_eq!(code, Some(4), "{what}: exit code");
        assert!(
            answered < Duration::from_secs(1),
            "{what}: exited {answered:?} after SIGINT"
        );
        let dir = tmp.path().join(out);
        for file in ["study.csv", "packing.csv", "scaling.csv"] {
            assert!(!dir.join(file).exists(), "{what}: wrote {file}");
        }
    }
}

/// A tmpfs of `size` mounted on a new directory, unmounted when dropped; `None` where mounting
/// is not allowed (not root, or a container without the right).
struct Tmpfs(std::path::PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Option<Self> {
        fs::create_dir_all(dir).unwrap();
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        mounted.then(|| Self(dir.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// Every file under `dir` whose name starts with a dot, but the directory's lock.
fn temporaries(dir: &Path) -> Vec<String> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = entry.path();
            let name = entry.file_name().to_string_lossy().into_owned();
            if p.is_dir() {
                stack.push(p);
            } else if name.starts_with('.') && name != ".colony.lock" {
                found.push(p.display().to_string());
            }
        }
    }
    found
}

#[test]
fn a_failing_write_leaves_only_complete_files_listed_in_the_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let file = "colony_small_2d.json";
    let scen = write(
        tmp.path(),
        file,
        &with_checkpoints(file, 50, |s| s["output"]["vtk"] = true.into()),
    );
    // A disk that fills mid-run: a 300 KiB tmpfs where the machine lets us mount one (CI runs
    // as root), else a limit on the size of any one file the run writes (`ulimit -f`, with
    // SIGXFSZ ignored so that the write fails rather than the process).
    let mount = tmp.path().join("small-disk");
    let tmpfs = Tmpfs::mount(&mount, "300k");
    let out = mount.join("run");
    let o = if tmpfs.is_some() {
        colony(
            tmp.path(),
            &["run", &scen, "--out", out.to_str().unwrap()],
            None,
        )
    } else {
        eprintln!("no tmpfs could be mounted: the file-size limit stands in for a full disk");
        let exe = env!("CARGO_BIN_EXE_colony");
        let script = format!(
            "ulimit -f 200; trap '' XFSZ; exec '{exe}' run '{scen}' --out '{}'",
            out.display()
        );
        Command::new("sh").args(["-c", &script]).output().unwrap()
    };
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("{}/", out.display()))
            && (err.contains("No space left on device") || err.contains("File too large")),
        "names the file and the OS error: {err}"
    );
    assert_eq!(temporaries(&out), Vec::<String>::new(), "temporaries left");
    assert_complete(&out);
    let summary: Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "write_failed");
    assert!(
        err.contains(summary["error"].as_str().unwrap()),
        "{summary}"
    );
    let outputs: Vec<&str> = summary["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(
        outputs.contains(&"series.csv") && outputs.contains(&"vtk"),
        "{outputs:?}"
    );
    for name in outputs {
        assert!(out.join(name).exists(), "{name} is listed but missing");
    }
    // The series holds every step the run completed, and a checkpoint it wrote resumes.
    let rows = fs::read_to_string(out.join("series.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(rows as u64, summary["steps"].as_u64().unwrap() + 1);
    drop(tmpfs);

    // A path that is a file where a folder must go: `png/` for `output.png_every`.
    let scen = write(
        tmp.path(),
        "pictures.json",
        &with_checkpoints(file, 50, |s| s["output"]["png_every"] = 16.into()),
    );
    let out = tmp.path().join("blocked");
    fs::create_dir_all(&out).unwrap();
    fs::write(out.join("png"), "not a folder").unwrap();
    let o = colony(
        tmp.path(),
        &["run", &scen, "--out", out.to_str().unwrap()],
        None,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("{}", out.join("png").display())),
        "{err}"
    );
    assert_eq!(temporaries(&out), Vec::<String>::new(), "temporaries left");
    assert_complete(&out);
}

#[test]
fn two_runs_never_share_an_output_directory_and_a_killed_one_frees_it() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = packing_scene(tmp.path(), 1000, "pgs");
    let mut first = spawn_run(tmp.path(), &scen, "shared");
    let dir = tmp.path().join("shared");
    let pid = first.id().to_string();
    let start = Instant::now();
    while fs::read_to_string(dir.join(".colony.lock")).map_or(true, |t| t.trim() != pid) {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the first run took no lock"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let shared = dir.to_str().unwrap();
    let others: [&[&str]; 3] = [
        &["run", &scen, "--out", shared],
        &["run", &scen, "--out", shared, "--force"],
        &[
            "study",
            &scen,
            "--vary",
            "relaxation.tolerance=1e-3",
            "--out",
            shared,
        ],
    ];
    for args in others {
        let o = colony(tmp.path(), args, None);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(shared) && err.contains(&format!("pid {pid}")),
            "{args:?} names the directory and the holder: {err}"
        );
    }
    assert!(
        first.try_wait().unwrap().is_none(),
        "the first run was disturbed"
    );
    let _ = first.kill(); // SIGKILL: the operating system drops its lock
    let _ = first.wait();
    let o = colony(
        tmp.path(),
        &["run", &scen, "--out", shared, "--force"],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `(t, grains)` of every row of a `series.csv` from time `from` on.
fn counts_from(series: &Path, from: f64) -> Vec<(f64, u64)> {
    let text = fs::read_to_string(series).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let mut f = l.split(',').skip(1);
            (
                f.next().unwrap().parse().unwrap(),
                f.next().unwrap().parse().unwrap(),
            )
        })
        .filter(|&(t, _)| t >= from)
        .collect()
}

/// Each grain's lineage in a `final.json`: id, mother, generation, birth time.
fn lineages(file: &Path) -> Vec<(u64, Option<u64>, u64, Option<f64>)> {
    let v: Value = serde_json::from_str(&fs::read_to_string(file).unwrap()).unwrap();
    v["grains"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            (
                g["id"].as_u64().unwrap(),
                g["parent"].as_u64(),
                g["generation"].as_u64().unwrap_or(0),
                g["birth_time"].as_f64(),
            )
        })
        .collect()
}

#[test]
fn a_run_continued_from_its_final_json_buds_on_the_same_schedule() {
    let tmp = tempfile::tempdir().unwrap();
    // The nutrient-limited colony pauses its inner grains (their next buds are late by every
    // paused step); the plain one never pauses.
    for (file, t1, t2) in [
        ("yeast_colony_2d_nutrients.json", 7.0, 9.0),
        ("colony_small_2d.json", 3.0, 5.5),
    ] {
        let scene =
            |t_end: f64| with_checkpoints(file, 1_000_000, |s| s["time"]["t_end"] = t_end.into());
        let whole = run_to_end(
            tmp.path(),
            &write(tmp.path(), "whole.json", &scene(t2)),
            &format!("{file}-whole"),
        );
        let first = run_to_end(
            tmp.path(),
            &write(tmp.path(), "first.json", &scene(t1)),
            &format!("{file}-first"),
        );
        // The second half, as a user writes it: the first half's grains, from its time.
        let state: Value =
            serde_json::from_str(&fs::read_to_string(first.join("final.json")).unwrap()).unwrap();
        let mut rest: Value = serde_json::from_str(&scene(t2)).unwrap();
        rest["grains"] = state["grains"].clone();
        rest["time"]["t_start"] = state["time"].clone();
        let rest = run_to_end(
            tmp.path(),
            &write(tmp.path(), "rest.json", &rest.to_string()),
            &format!("{file}-rest"),
        );
        assert_eq!(
            counts_from(&rest.join("series.csv"), t1),
            counts_from(&whole.join("series.csv"), t1),
            "{file}: the grain count of each step after t = {t1}"
        );
        assert_eq!(
            lineages(&rest.join("final.json")),
            lineages(&whole.join("final.json")),
            "{file}: the grains born, their mothers and birth times"
        );
    }
}
