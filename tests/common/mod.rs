//! Helpers shared by the end-to-end tests.
#![allow(dead_code, reason = "each test binary uses a different subset")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use colony::scenario::{MassWeighting, Scenario};

/// A file under the repository root.
pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// A shipped scenario, loaded and validated.
pub fn scenario(file: &str) -> Scenario {
    Scenario::load(&repo(&format!("scenarios/{file}"))).expect("shipped scenarios are valid")
}

/// The paper scene with another step and mass weighting.
pub fn variant(base: &Scenario, dt: f64, weighting: MassWeighting) -> Scenario {
    let mut s = base.clone();
    s.time.dt = dt;
    s.relaxation.as_mut().expect("relaxation").mass_weighting = weighting;
    s
}

/// Runs the `colony` binary with `args` in `dir`, with `RAYON_NUM_THREADS` set if given.
pub fn colony(dir: &Path, args: &[&str], threads: Option<usize>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_colony"));
    cmd.current_dir(dir).args(args);
    if let Some(n) = threads {
        cmd.env("RAYON_NUM_THREADS", n.to_string());
    }
    cmd.output().expect("the colony binary runs")
}

/// Writes `text` to `dir/name` and returns the path as a string.
pub fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write a test scenario");
    p.to_string_lossy().into_owned()
}

/// The paper scenario's text.
pub fn paper_text() -> String {
    std::fs::read_to_string(repo("scenarios/paper_two_grains.json")).expect("shipped")
}
