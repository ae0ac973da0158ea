//! `ParaView` output, pictures, progress and logs.

mod common;

use std::fs;

use common::{colony, repo, write};
use serde_json::Value;

fn colony_scene(tmp: &std::path::Path) -> String {
    let mut s: Value =
        serde_json::from_str(&fs::read_to_string(repo("scenarios/colony_small_2d.json")).unwrap())
            .unwrap();
    s["output"] = serde_json::json!({ "every": 64, "vtk": true, "png_every": 176 });
    write(tmp, "c.json", &s.to_string())
}

#[test]
fn vtk_snapshots_are_well_formed_and_round_trip() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = colony_scene(tmp.path());
    let o = colony(tmp.path(), &["run", &scen, "--out", "o"], None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = tmp.path().join("o");
    let pvd = fs::read_to_string(out.join("colony.pvd")).unwrap();
    let doc = roxmltree::Document::parse(&pvd).expect("colony.pvd is XML");
    let sets: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("DataSet"))
        .collect();
    // Steps 0, 64, ..., 320 and the last (352).
    assert_eq!(sets.len(), 7);
    let times: Vec<f64> = sets
        .iter()
        .map(|n| n.attribute("timestep").unwrap().parse().unwrap())
        .collect();
    assert_eq!(times.first(), Some(&0.0));
    assert_eq!(times.last(), Some(&5.5));
    assert!(times.windows(2).all(|w| w[0] < w[1]));
    let last = sets.last().unwrap().attribute("file").unwrap();
    let vtp = fs::read_to_string(out.join(last)).unwrap();
    let doc = roxmltree::Document::parse(&vtp).expect("the snapshot is XML");
    let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
    let n: usize = piece.attribute("NumberOfPoints").unwrap().parse().unwrap();
    let array = |name: &str| -> Vec<f64> {
        let node = doc
            .descendants()
            .find(|x| x.has_tag_name("DataArray") && x.attribute("Name") == Some(name))
            .unwrap_or_else(|| panic!("no {name} array"));
        node.text()
            .unwrap()
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect()
    };
    for (name, per) in [
        ("radius", 1),
        ("mass", 1),
        ("velocity", 3),
        ("generation", 1),
        ("parent", 1),
        ("position", 3),
    ] {
        assert_eq!(array(name).len(), n * per, "{name}");
    }
    // The last snapshot is the final state.
    let fin: Value =
        serde_json::from_str(&fs::read_to_string(out.join("final.json")).unwrap()).unwrap();
    let grains = fin["grains"].as_array().unwrap();
    assert_eq!(grains.len(), n);
    let (pos, radius, parent) = (array("position"), array("radius"), array("parent"));
    for (k, g) in grains.iter().enumerate() {
        assert_eq!(pos[3 * k], g["position"][0].as_f64().unwrap());
        assert_eq!(pos[3 * k + 1], g["position"][1].as_f64().unwrap());
        assert_eq!(pos[3 * k + 2], 0.0, "2-D points lie in z = 0");
        assert_eq!(radius[k], g["radius"].as_f64().unwrap());
        assert_eq!(parent[k], g["parent"].as_f64().unwrap_or(-1.0));
    }
    // png_every: pictures at step 176 and 352.
    assert!(out.join("png/colony_00000176.png").is_file());
    assert!(out.join("png/colony_00000352.png").is_file());
}

#[test]
fn render_draws_any_field_and_rejects_unknown_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = colony_scene(tmp.path());
    assert!(
        colony(tmp.path(), &["run", &scen, "--out", "o"], None)
            .status
            .success()
    );
    for field in ["generation", "radius", "speed"] {
        let picture = format!("r-{field}.png");
        let o = colony(
            tmp.path(),
            &["render", "o", "--color-by", field, "--out", &picture],
            None,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let bytes = fs::read(tmp.path().join(&picture)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }
    assert!(tmp.path().join("o/render_series.png").is_file());
    let o = colony(tmp.path(), &["render", "o", "--color-by", "colour"], None);
    assert_eq!(o.status.code(), Some(2));
    let o = colony(tmp.path(), &["render", "nowhere"], None);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no final.json"));
    // A grain whose radius or position is not a number is named, not drawn as zero.
    let fin = tmp.path().join("o/final.json");
    let mut doc: Value = serde_json::from_str(&fs::read_to_string(&fin).unwrap()).unwrap();
    doc["grains"][1]["radius"] = "big".into();
    fs::write(&fin, doc.to_string()).unwrap();
    let o = colony(tmp.path(), &["render", "o"], None);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("final.json: grains[1].radius: not a number"),
        "{err}"
    );
    doc["grains"][1]["radius"] = 0.5.into();
    doc["grains"][1]["position"][1] = Value::Null;
    fs::write(&fin, doc.to_string()).unwrap();
    let o = colony(tmp.path(), &["render", "o"], None);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("grains[1].position[1]: not a number"), "{err}");
}

#[test]
fn no_progress_bar_when_not_a_terminal_and_logs_follow_the_flags() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = write(
        tmp.path(),
        "s.json",
        &fs::read_to_string(repo("scenarios/paper_two_grains.json")).unwrap(),
    );
    let o = colony(tmp.path(), &["run", &scen, "--out", "a"], None);
    assert!(o.status.success());
    assert!(
        o.stderr.is_empty(),
        "quiet by default, no bar off a terminal: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = colony(tmp.path(), &["-v", "run", &scen, "--out", "b"], None);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("1000 steps"),
        "-v logs the run"
    );
    let o = colony(tmp.path(), &["-q", "run", "missing.json"], None);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("missing.json"),
        "errors still print under -q"
    );
}

/// `series.csv`'s numbers: the shortest text that reads back to the same `f64`, plain between
/// 1e-4 and 1e15 (and at zero), in exponent form outside, and empty if not finite.
#[test]
fn series_numbers_are_plain_in_range_and_exponents_outside_it() {
    use colony::cli::output::num;
    for (x, text) in [
        (0.0, "0"),
        (-0.0, "-0"),
        (1.5, "1.5"),
        (-2.25, "-2.25"),
        (1e-4, "0.0001"),
        (9.99e14, "999000000000000"),
        (1e15, "1e15"),
        (-3e-5, "-3e-5"),
        (1.25e-20, "1.25e-20"),
        (6.02e23, "6.02e23"),
        (0.1 + 0.2, "0.30000000000000004"),
    ] {
        assert_eq!(num(x), text, "{x:e}");
        assert_eq!(num(x).parse::<f64>().unwrap().to_bits(), x.to_bits());
    }
    for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(num(x), "");
    }
}
