//! `colony validate`, `colony schema` and `colony plan`: look at scenarios without running them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use colony_ecs::{Plan, StepSystems};
use colony_scenario::{Num, Scenario};

use crate::CliError;

/// `n` and the noun, plural unless `n` is 1: "1 grain", "352 steps".
pub(crate) fn counted(n: u64, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// Validates each file; returns the report (one line per file) or the first failures.
///
/// # Errors
/// [`CliError::Input`] listing every file that fails, after checking them all.
pub fn validate(files: &[PathBuf]) -> Result<String, CliError> {
    let mut ok = String::new();
    let mut bad = Vec::new();
    for file in files {
        match Scenario::load(file) {
            Ok(s) => {
                writeln!(
                    ok,
                    "{}: ok ({}-D, {}, {})",
                    file.display(),
                    s.dimension,
                    counted(s.grains.len() as u64, "grain"),
                    counted(s.steps(), "step")
                )
                .expect("write to String");
            }
            Err(e) => bad.push(e.to_string()),
        }
    }
    if bad.is_empty() {
        Ok(ok)
    } else {
        Err(CliError::Input(bad.join("\n")))
    }
}

/// What `colony plan` prints for a scenario.
///
/// # Errors
/// [`CliError::Input`] for a bad scenario.
pub fn plan(file: &Path) -> Result<String, CliError> {
    let s = Scenario::load(file).map_err(|e| CliError::Input(e.to_string()))?;
    let plan = Plan::for_scenario(&s);
    let mut out = String::new();
    let w = &mut out;
    writeln!(
        w,
        "scenario {} ({}-D, {} at t = {}, {} of dt = {} to t = {})",
        s.name(),
        s.dimension,
        counted(s.grains.len() as u64, "grain"),
        Num(s.time.t_start),
        counted(s.steps(), "step"),
        Num(s.time.dt),
        Num(s.time.t_end)
    )
    .expect("write to String");
    writeln!(w, "\nstages, in order, each step:").expect("write to String");
    for (k, (stage, systems)) in plan.stages().into_iter().enumerate() {
        let list = if systems.is_empty() {
            "(none scheduled)".to_string()
        } else {
            systems.join(", ")
        };
        write!(w, "  {}. {:<15} {list}", k + 1, format!("{stage:?}")).expect("write to String");
        if let Some(condition) = Plan::run_condition(stage) {
            write!(w, "   [run if {condition}]").expect("write to String");
        }
        if stage == StepSystems::Relax
            && let Some(r) = &s.relaxation
        {
            write!(
                w,
                "   [solver {}, factor {}, tolerance {:e}, at most {} sweeps, {} mass]",
                json_name(&r.solver),
                r.factor,
                r.tolerance,
                r.max_iterations,
                json_name(&r.mass_weighting)
            )
            .expect("write to String");
        }
        writeln!(w).expect("write to String");
    }
    writeln!(w, "\ncontact detection: {}", plan.detection()).expect("write to String");
    writeln!(w, "grain components: {}", plan.components().join(", ")).expect("write to String");
    writeln!(w, "resources: {}", plan.resources().join(", ")).expect("write to String");
    Ok(out)
}

/// A unit enum's name as the scenario file spells it.
fn json_name<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_value(value)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}
