//! The scenario loader on arbitrary input: bytes, JSON values, and mutations of a real scenario;
//! the checkpoint loader on mutations of a real checkpoint, and `study --merge` on mutations of a
//! real `study.csv`.
//! No input may panic, hang or allocate without bound; an accepted scenario sets up and steps.
//! Runs a fixed number of cases from a fixed seed, so CI time is bounded; the hand-made corpus of
//! awkward inputs is `tests/fuzz_corpus/`, and proptest keeps any failure it finds in
//! `tests/fuzz.proptest-regressions`.

mod common;

use colony::ecs::Simulation;
use colony::ecs::checkpoint::Checkpoint;
use colony::kernel::{DVec2, DVec3};
use colony::scenario::Scenario;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use serde_json::Value;

/// Loads `text`; if accepted, sets it up and takes a few steps (never more than the scenario
/// asks for), which must not panic either.
fn exercise(text: &str) -> bool {
    let Ok(mut s) = Scenario::from_json(text, "fuzz.json") else {
        return false;
    };
    // Keep accepted scenes small enough to step here.
    if s.grains.len() > 200 {
        return true;
    }
    if let Some(b) = &mut s.budding {
        b.max_grains = Some(b.max_grains.unwrap_or(64).min(64));
    }
    let steps = s.steps().min(5);
    match s.dimension {
        2 => {
            let mut sim = Simulation::<DVec2>::new(&s).expect("a valid scenario sets up");
            for _ in 0..steps {
                if sim.step().is_err() {
                    break;
                }
            }
        }
        _ => {
            let mut sim = Simulation::<DVec3>::new(&s).expect("a valid scenario sets up");
            for _ in 0..steps {
                if sim.step().is_err() {
                    break;
                }
            }
        }
    }
    true
}

fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]))
}

#[test]
fn the_corpus_never_panics() {
    let dir = common::repo("tests/fuzz_corpus");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let bytes = std::fs::read(&path).unwrap();
        let _ = exercise(&String::from_utf8_lossy(&bytes));
        // Through the file path too, as the CLI reads it.
        let _ = Scenario::load(&path);
        n += 1;
    }
    assert!(n >= 10, "the corpus has {n} files");
}

#[test]
fn arbitrary_bytes_never_panic() {
    runner(2000)
        .run(&proptest::collection::vec(any::<u8>(), 0..512), |bytes| {
            let _ = exercise(&String::from_utf8_lossy(&bytes));
            Ok(())
        })
        .unwrap();
}

fn json_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<f64>()
            .prop_map(|f| serde_json::Number::from_f64(f).map_or(Value::Null, Value::Number)),
        (-5i64..5).prop_map(Value::from),
        "[a-z_]{0,12}".prop_map(Value::String),
    ];
    leaf.prop_recursive(4, 64, 8, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            proptest::collection::btree_map("[a-z_]{1,12}", inner, 0..6)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

#[test]
fn arbitrary_json_values_never_panic() {
    runner(1000)
        .run(&json_value(), |v| {
            let _ = exercise(&v.to_string());
            Ok(())
        })
        .unwrap();
}

/// Walks `v` to a pseudo-random node (`pick`) and replaces it: a number is scaled by `factor`
/// for two `kind`s in three (the most common kind of bad value), anything else by `replacement`.
fn mutate(v: &mut Value, pick: u64, replacement: Value, factor: f64, kind: u8) {
    let mut node = v;
    let mut choice = pick;
    loop {
        let len = match node {
            Value::Object(m) => m.len(),
            Value::Array(a) => a.len(),
            _ => 0,
        };
        if len == 0 || choice.is_multiple_of(3) {
            break;
        }
        let k = (choice as usize / 3) % len;
        choice /= 7;
        node = match node {
            Value::Object(m) => m.values_mut().nth(k).unwrap(),
            Value::Array(a) => &mut a[k],
            _ => unreachable!(),
        };
    }
    match (kind, node.as_f64()) {
        (0 | 1, Some(x)) => {
            *node = serde_json::Number::from_f64(x * factor).map_or(Value::Null, Value::Number);
        }
        _ => *node = replacement,
    }
}

/// Scale factors for numbers: zero, sign flips, tiny and huge, and anything in between.
fn factors() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-1.0),
        Just(0.5),
        Just(2.0),
        Just(1e-300),
        Just(1e300),
        -10.0..10.0f64
    ]
}

/// A real checkpoint (a budding 2-D colony on the grid, with a warm start and a build record)
/// with one value replaced: refused with an error, or resumed and stepped, never a panic.
#[test]
fn mutated_checkpoints_never_panic() {
    let scenario = Scenario::from_json(
        &std::fs::read_to_string(common::repo("scenarios/colony_small_2d.json")).unwrap(),
        "colony_small_2d.json",
    )
    .unwrap();
    let mut sim = Simulation::<DVec2>::new(&scenario).unwrap();
    for _ in 0..160 {
        sim.step().unwrap();
    }
    let base = serde_json::to_value(sim.checkpoint(&scenario, 160)).unwrap();
    assert!(
        base["contact_build"]["order"].as_array().unwrap().len() > 2
            && base["warm_start"][0].as_array().unwrap().len() > 2,
        "a checkpoint with a build record and a warm start"
    );
    let strategy = (any::<u64>(), json_value(), factors(), 0..3u8);
    let resumed = std::cell::Cell::new(0u32);
    runner(2000)
        .run(&strategy, |(pick, replacement, factor, kind)| {
            let mut v = base.clone();
            mutate(&mut v, pick, replacement, factor, kind);
            let Ok(cp) = serde_json::from_value::<Checkpoint>(v) else {
                return Ok(());
            };
            let stepped = match cp.scenario.dimension {
                2 => Simulation::<DVec2>::resume(&cp)
                    .map(|mut s| (0..5).take_while(|_| s.step().is_ok()).count()),
                _ => Simulation::<DVec3>::resume(&cp)
                    .map(|mut s| (0..5).take_while(|_| s.step().is_ok()).count()),
            };
            if stepped.is_ok() {
                resumed.set(resumed.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    assert!(
        resumed.get() > 50,
        "only {} mutated checkpoints were resumed",
        resumed.get()
    );
}

/// The paper scenario with one value replaced at a random place by a random value.
#[test]
fn mutated_scenarios_never_panic() {
    let base: Value = serde_json::from_str(&common::paper_text()).unwrap();
    let colony: Value = serde_json::from_str(
        &std::fs::read_to_string(common::repo("scenarios/colony_small_2d.json")).unwrap(),
    )
    .unwrap();
    let strategy = (any::<bool>(), any::<u64>(), json_value(), factors(), 0..3u8);
    let accepted = std::cell::Cell::new(0u32);
    runner(1500)
        .run(&strategy, |(which, pick, replacement, factor, kind)| {
            let mut v = if which { base.clone() } else { colony.clone() };
            mutate(&mut v, pick, replacement, factor, kind);
            if exercise(&v.to_string()) {
                accepted.set(accepted.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    // Many mutations keep the scenario valid (a new name, a replaced output block...), so the
    // simulation itself is exercised too.
    assert!(
        accepted.get() > 50,
        "only {} mutated scenarios were accepted",
        accepted.get()
    );
}

/// A real `study.csv` with one field replaced, a line dropped or the text cut short: `colony
/// study --merge` refuses it with an error or redraws the study, never a panic.
#[test]
fn mutated_study_parts_never_panic() {
    let base =
        std::fs::read_to_string(common::repo("docs/studies/colony_dt_seeds/study.csv")).unwrap();
    let fields = prop_oneof![
        Just(String::new()),
        Just("NaN".to_string()),
        Just("-1".to_string()),
        Just("1e999".to_string()),
        Just("x".to_string()),
        Just(",".to_string()),
        Just("18446744073709551616".to_string()),
        "[ -~]{0,12}",
    ];
    let strategy = (any::<usize>(), any::<usize>(), fields, 0..3u8);
    let tmp = tempfile::tempdir().unwrap();
    let part = tmp.path().join("part");
    std::fs::create_dir(&part).unwrap();
    let out = tmp.path().join("merged");
    let (merged, refused) = (std::cell::Cell::new(0u32), std::cell::Cell::new(0u32));
    runner(300)
        .run(&strategy, |(line, field, replacement, kind)| {
            let mut lines: Vec<String> = base.lines().map(String::from).collect();
            let k = line % lines.len();
            match kind {
                0 => {
                    let mut f: Vec<String> = lines[k].split(',').map(String::from).collect();
                    let j = field % f.len();
                    f[j] = replacement;
                    lines[k] = f.join(",");
                }
                1 => {
                    lines.remove(k);
                }
                _ => {
                    let cut = field % (lines[k].len() + 1);
                    lines[k].truncate(cut);
                    lines.truncate(k + 1);
                }
            }
            std::fs::write(part.join("study.csv"), lines.join("\n")).unwrap();
            let cell = match colony::cli::study::merge(std::slice::from_ref(&part), &out) {
                Ok(()) => &merged,
                Err(_) => &refused,
            };
            cell.set(cell.get() + 1);
            Ok(())
        })
        .unwrap();
    assert!(
        merged.get() > 10 && refused.get() > 10,
        "{} merged, {} refused",
        merged.get(),
        refused.get()
    );
}
