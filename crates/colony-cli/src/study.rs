//! `colony study`: a work-precision study over any scenario fields.
//!
//! `--vary PATH=V1,V2,…` (repeatable) names a field by its JSON path and the values it takes;
//! every combination is run. The error of a run is the largest distance, over the grains present
//! in both, between its final positions and the reference: the closed form where the scene has
//! one (one bud growing on one mother, 2-D or 3-D), else a run of the same variant at a 4× finer
//! step that the study makes itself. `--shard I/N` runs every N-th combination from the I-th, and
//! `--merge` joins the parts' `study.csv` files, so a large study spreads over a job array.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use colony_scenario::Scenario;
use serde_json::Value;

use crate::CliError;
use crate::output::write_atomic;
use crate::plot::{self, Curve, Legend, Mark, PALETTE, Panel};
use crate::simulate::{fitted_order, richardson, simulate};

/// One `--vary`: a JSON path and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct Vary {
    /// The field's JSON path (`time.dt`, `relaxation.mass_weighting`).
    pub path: String,
    /// Its values, as JSON.
    pub values: Vec<Value>,
}

impl std::str::FromStr for Vary {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (path, values) = s
            .split_once('=')
            .ok_or_else(|| format!("--vary {s}: expected PATH=V1,V2,…"))?;
        let values: Vec<Value> = values
            .split(',')
            .filter(|v| !v.is_empty())
            .map(|v| serde_json::from_str(v).unwrap_or_else(|_| Value::String(v.to_string())))
            .collect();
        if path.is_empty() || values.is_empty() {
            return Err(format!("--vary {s}: expected PATH=V1,V2,…"));
        }
        Ok(Self {
            path: path.to_string(),
            values,
        })
    }
}

/// `I/N` of `--shard`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This part, 1-based.
    pub index: usize,
    /// Number of parts.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard {s}: expected I/N with 1 <= I <= N");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) =
            (i.parse().map_err(|_| bad())?, n.parse().map_err(|_| bad())?);
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

fn set_path(doc: &mut Value, path: &str, value: Value) -> Result<(), String> {
    let mut node = doc;
    let parts: Vec<&str> = path.split('.').collect();
    for (k, part) in parts.iter().enumerate() {
        let (name, index) = match part.split_once('[') {
            Some((n, rest)) => (
                n,
                Some(
                    rest.trim_end_matches(']')
                        .parse::<usize>()
                        .map_err(|_| format!("{path}: bad index"))?,
                ),
            ),
            None => (*part, None),
        };
        let last = k + 1 == parts.len() && index.is_none();
        let obj = node
            .as_object_mut()
            .ok_or_else(|| format!("{path}: `{name}` is not inside an object"))?;
        if last {
            obj.insert(name.to_string(), value);
            return Ok(());
        }
        node = obj
            .entry(name.to_string())
            .or_insert_with(|| Value::Object(Default::default()));
        if let Some(i) = index {
            node = node
                .get_mut(i)
                .ok_or_else(|| format!("{path}: no element {i}"))?;
            if k + 1 == parts.len() {
                *node = value;
                return Ok(());
            }
        }
    }
    Ok(())
}

/// One run of the study.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyRow {
    /// The varied values, in `--vary` order, as JSON text.
    pub values: Vec<String>,
    /// Steps taken.
    pub steps: u64,
    /// Wall time of the run.
    pub wall_time_s: f64,
    /// Largest position error over grains.
    pub error: f64,
    /// `closed_form`, `fine_run`, or `none` (no fine run asked for).
    pub reference: String,
    /// Largest overlap at the end.
    pub max_overlap: f64,
    /// |momentum| at the end.
    pub momentum: f64,
    /// Relaxation sweeps.
    pub relaxation_iterations: u64,
    /// `time.dt` of the run.
    pub dt: f64,
    /// Packing fraction of the final grains (equivalent-ball definition).
    pub packing_fraction: f64,
    /// When relaxation fields are varied: the largest distance of a grain from the step's
    /// least-displacement answer over the run (NaN otherwise).
    pub least_displacement_distance: f64,
}

fn final_positions(
    s: &Scenario,
    audit: Option<f64>,
) -> Result<(BTreeMap<u64, Vec<f64>>, crate::simulate::Trace, f64), CliError> {
    let start = Instant::now();
    let trace = match audit {
        Some(tolerance) => crate::simulate::simulate_audited(s, tolerance)?,
        None => simulate(s)?,
    };
    // The audit's own relaxations are not the run's cost.
    let wall = start.elapsed().as_secs_f64() - trace.audit_seconds;
    if let Some(f) = &trace.failure {
        return Err(CliError::Physical(format!("{}: {f}", s.name())));
    }
    let map = trace
        .grains
        .iter()
        .enumerate()
        .map(|(k, g)| (k as u64, g.0.clone()))
        .collect();
    Ok((map, trace, wall))
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Runs the study (or one shard of it) and writes `study.csv`, `study.md` and
/// `work_precision.png` into `out`. A scene without a closed form is compared with a run at a
/// quarter of its `dt`, unless `fine_run` is false (then its error is NaN: a colony's
/// configuration does not converge pathwise, and its study reads the packing fraction instead).
///
/// # Errors
/// [`CliError::Input`] for a bad scenario or variation, [`CliError::Physical`] if a run fails.
pub fn study(
    scenario: &Path,
    vary: &[Vary],
    shard: Option<Shard>,
    fine_run: bool,
    out: &Path,
) -> Result<(), CliError> {
    let text = std::fs::read_to_string(scenario).map_err(|e| {
        CliError::Input(format!(
            "{}: cannot read the scenario: {e}",
            scenario.display()
        ))
    })?;
    let base: Value = serde_json::from_str(&text)
        .map_err(|e| CliError::Input(format!("{}: {e}", scenario.display())))?;
    Scenario::from_json(&text, &scenario.display().to_string())
        .map_err(|e| CliError::Input(e.to_string()))?;
    let mut combos: Vec<Vec<Value>> = vec![Vec::new()];
    for v in vary {
        combos = combos
            .into_iter()
            .flat_map(|c| {
                v.values
                    .iter()
                    .map(move |x| [c.clone(), vec![x.clone()]].concat())
            })
            .collect();
    }
    let shard = shard.unwrap_or(Shard { index: 1, count: 1 });
    let mine: Vec<(usize, Vec<Value>)> = combos
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % shard.count == shard.index - 1)
        .collect();
    let _lock = crate::lock::lock_dir(out)?;
    let bar = crate::run::progress_bar(mine.len() as u64);
    crate::run::install_interrupt_handler();
    let mut rows = Vec::new();
    for (done, (_, values)) in mine.iter().enumerate() {
        let mut doc = base.clone();
        for (v, value) in vary.iter().zip(values) {
            set_path(&mut doc, &v.path, value.clone()).map_err(CliError::Input)?;
        }
        let label = format!(
            "{} with {}",
            scenario.display(),
            vary.iter()
                .zip(values)
                .map(|(v, x)| format!("{}={x}", v.path))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let s = Scenario::from_json(&doc.to_string(), &label)
            .map_err(|e| CliError::Input(e.to_string()))?;
        // Varying the relaxation: audit every step against the least-displacement answer.
        let audit = vary
            .iter()
            .any(|v| v.path.starts_with("relaxation."))
            .then(|| s.relaxation.as_ref().map(|r| r.tolerance * 1e-3))
            .flatten();
        // The outputs are written only once every run is done: an interrupted study leaves none.
        let interrupted = |e: CliError| match e {
            CliError::Interrupted(why) => CliError::Interrupted(format!(
                "{why}, in run {} of {}; nothing written",
                done + 1,
                mine.len()
            )),
            e => e,
        };
        let (positions, trace, wall) = final_positions(&s, audit).map_err(interrupted)?;
        let (error, reference) = match s.two_grain_case() {
            Some(case) => {
                let (m, b) = case.positions_at(s.time.t_end);
                let e = distance(&positions[&(case.mother as u64)], &m)
                    .max(distance(&positions[&(case.bud as u64)], &b));
                (e, "closed_form")
            }
            None if !fine_run => (f64::NAN, "none"),
            None => {
                let mut fine = s.clone();
                fine.time.dt /= 4.0;
                let (reference, _, _) = final_positions(&fine, None).map_err(interrupted)?;
                let e = positions
                    .iter()
                    .filter_map(|(id, x)| reference.get(id).map(|y| distance(x, y)))
                    .fold(0.0, f64::max);
                (e, "fine_run")
            }
        };
        let last = trace.rows.last().expect("rows");
        rows.push(StudyRow {
            values: values.iter().map(Value::to_string).collect(),
            steps: s.steps(),
            wall_time_s: wall,
            error,
            reference: reference.to_string(),
            max_overlap: last.max_overlap,
            momentum: last.momentum.iter().map(|p| p * p).sum::<f64>().sqrt(),
            relaxation_iterations: trace.total_iterations,
            dt: s.time.dt,
            packing_fraction: trace.packing_fraction,
            least_displacement_distance: trace.least_displacement_distance.unwrap_or(f64::NAN),
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    let paths: Vec<String> = vary.iter().map(|v| v.path.clone()).collect();
    write_outputs(out, &paths, &rows)
}

const FIXED: [&str; 10] = [
    "steps",
    "wall_time_s",
    "error",
    "reference",
    "max_overlap",
    "momentum",
    "relaxation_iterations",
    "dt",
    "packing_fraction",
    "least_displacement_distance",
];

fn write_outputs(out: &Path, paths: &[String], rows: &[StudyRow]) -> Result<(), CliError> {
    std::fs::create_dir_all(out).map_err(|e| CliError::Io(format!("{}: {e}", out.display())))?;
    let mut csv = format!("{},{}\n", paths.join(","), FIXED.join(","));
    for r in rows {
        let quoted: Vec<String> = r.values.iter().map(|v| v.replace(',', ";")).collect();
        writeln!(
            csv,
            "{},{},{},{:e},{},{:e},{:e},{},{},{},{:e}",
            quoted.join(","),
            r.steps,
            r.wall_time_s,
            r.error,
            r.reference,
            r.max_overlap,
            r.momentum,
            r.relaxation_iterations,
            r.dt,
            r.packing_fraction,
            r.least_displacement_distance
        )
        .expect("write to String");
    }
    write_atomic(&out.join("study.csv"), csv.as_bytes())?;
    // Group by the non-dt variables; fit the order of each group's error against dt.
    let dt_column = paths.iter().position(|p| p == "time.dt");
    let mut groups: BTreeMap<String, Vec<&StudyRow>> = BTreeMap::new();
    for r in rows {
        let key: Vec<String> = paths
            .iter()
            .zip(&r.values)
            .enumerate()
            .filter(|(k, _)| Some(*k) != dt_column)
            .map(|(_, (p, v))| format!("{p}={v}"))
            .collect();
        groups
            .entry(if key.is_empty() {
                "all".into()
            } else {
                key.join(", ")
            })
            .or_default()
            .push(r);
    }
    let mut md = String::from("# Study\n\n");
    writeln!(
        md,
        "| {} | steps | wall time (s) | error | reference | sweeps | packing fraction | from least displacement |",
        paths.join(" | ")
    )
    .expect("write");
    writeln!(md, "|{}", "---|".repeat(paths.len() + 7)).expect("write");
    for r in rows {
        writeln!(
            md,
            "| {} | {} | {:.4} | {:.3e} | {} | {} | {:.4} | {:.3e} |",
            r.values.join(" | "),
            r.steps,
            r.wall_time_s,
            r.error,
            r.reference,
            r.relaxation_iterations,
            r.packing_fraction,
            r.least_displacement_distance
        )
        .expect("write");
    }
    // Without any finite error (no closed form, no fine run), the order table is left out and
    // the panels show the packing fraction instead.
    let by_error = rows.iter().any(|r| r.error.is_finite());
    let orders: Vec<f64> = groups
        .values()
        .map(|group| {
            let points: Vec<(f64, f64)> = group.iter().map(|r| (r.dt, r.error)).collect();
            if points.len() >= 2 {
                fitted_order(&points)
            } else {
                f64::NAN
            }
        })
        .collect();
    if by_error {
        md.push_str("\n## Fitted order of the error in dt\n\n| variant | order |\n|---|---|\n");
        for (name, order) in groups.keys().zip(&orders) {
            writeln!(md, "| {name} | {order:.3} |").expect("write");
        }
    }
    // A statistic of many grains, for scenes without a closed form.
    if dt_column.is_some() && rows.iter().any(|r| r.reference != "closed_form") {
        md.push_str(
            "\n## Packing fraction against dt\n\nRichardson extrapolation through the three \
             smallest dt of each variant, `φ(dt) = φ₀ + C dtᵖ` (— where they do not converge \
             monotonically):\n\n| variant | observed order | φ₀ (dt → 0) | φ at the smallest \
             dt | φ₀ − φ |\n|---|---|---|---|---|\n",
        );
        for (name, group) in &groups {
            let points: Vec<(f64, f64)> =
                group.iter().map(|r| (r.dt, r.packing_fraction)).collect();
            match richardson(&points) {
                Some(e) => writeln!(
                    md,
                    "| {name} | {:.2} | {:.4} | {:.4} | {:.4} |",
                    e.order,
                    e.limit,
                    e.finest,
                    e.limit - e.finest
                ),
                None => writeln!(md, "| {name} | — | — | — | — |"),
            }
            .expect("write");
        }
    }
    // Realisations: with the seed varied too, the means over seeds.
    if let (Some(dt), Some(seed)) = (dt_column, paths.iter().position(|p| p == "seed"))
        && rows.iter().any(|r| r.reference != "closed_form")
    {
        md.push_str(&seed_averages(paths, rows, dt, seed));
    }
    write_atomic(&out.join("study.md"), md.as_bytes())?;
    // The legends go where the curves are not: a colony's packing fraction rises with the
    // wall time and falls with dt.
    let (y_label, log_y, legends) = if by_error {
        ("error", true, [Legend::UpperRight, Legend::LowerRight])
    } else {
        (
            "packing fraction",
            false,
            [Legend::LowerRight, Legend::UpperRight],
        )
    };
    let y = |r: &StudyRow| {
        if by_error {
            r.error
        } else {
            r.packing_fraction
        }
    };
    let mut wp = Vec::new();
    let mut ed = Vec::new();
    for (k, ((name, group), order)) in groups.iter().zip(&orders).enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        wp.push(Curve::new(
            name.clone(),
            group
                .iter()
                .map(|r| (r.wall_time_s.max(1e-9), y(r)))
                .collect(),
            color,
            Mark::Circles,
        ));
        ed.push(Curve::new(
            if by_error {
                format!("{name} (order {order:.2})")
            } else {
                name.clone()
            },
            group.iter().map(|r| (r.dt, y(r))).collect(),
            color,
            Mark::Circles,
        ));
    }
    let panels = [
        Panel {
            title: format!("{y_label} against wall time"),
            x_label: "wall time (s)".into(),
            y_label: y_label.into(),
            curves: wp,
            log_x: true,
            log_y,
            legend: legends[0],
        },
        Panel {
            title: format!("{y_label} against dt"),
            x_label: "dt".into(),
            y_label: y_label.into(),
            curves: ed,
            log_x: true,
            log_y,
            legend: legends[1],
        },
    ];
    plot::save_panels(
        &out.join("work_precision.png"),
        (1400, 600),
        (1, 2),
        &panels,
    )
}

/// The packing fraction averaged over the seeds at each `dt`, for every combination of the other
/// variables, and the Richardson extrapolation of the means (one realisation's extrapolation
/// is at the mercy of its round-off: `docs/accuracy.md`). With three seeds or more, the
/// extrapolation is repeated leaving each seed out in turn, and the range of those limits is
/// the table's measure of how well the seeds pin it.
fn seed_averages(paths: &[String], rows: &[StudyRow], dt: usize, seed: usize) -> String {
    // Group → seed → (dt, φ) points.
    let mut groups: BTreeMap<String, BTreeMap<String, Vec<(f64, f64)>>> = BTreeMap::new();
    for r in rows {
        let key: Vec<String> = paths
            .iter()
            .zip(&r.values)
            .enumerate()
            .filter(|(k, _)| *k != dt && *k != seed)
            .map(|(_, (p, v))| format!("{p}={v}"))
            .collect();
        let name = if key.is_empty() {
            "all".into()
        } else {
            key.join(", ")
        };
        groups
            .entry(name)
            .or_default()
            .entry(r.values[seed].clone())
            .or_default()
            .push((r.dt, r.packing_fraction));
    }
    // Mean and sample standard deviation at each dt over the seeds that reached it.
    let pooled = |seeds: &BTreeMap<String, Vec<(f64, f64)>>, leave_out: Option<&String>| {
        let mut at: Vec<(f64, Vec<f64>)> = Vec::new();
        for (name, points) in seeds {
            if Some(name) == leave_out {
                continue;
            }
            for &(h, v) in points.iter().filter(|(_, v)| v.is_finite()) {
                match at.iter_mut().find(|(g, _)| *g == h) {
                    Some((_, vs)) => vs.push(v),
                    None => at.push((h, vec![v])),
                }
            }
        }
        at.sort_by(|a, b| b.0.total_cmp(&a.0));
        at
    };
    let mut md = String::from(
        "\n## Packing fraction averaged over seeds\n\nAt each dt, the mean over the seeds and \
         the sample standard deviation between them:\n\n| variant | dt | seeds | mean φ | \
         standard deviation |\n|---|---|---|---|---|\n",
    );
    let mut fits = String::from(
        "\nRichardson extrapolation of the means through the three smallest dt (— where they do \
         not converge monotonically), and the range of its limit with each seed left out in \
         turn (three seeds or more):\n\n| variant | seeds | observed order | φ₀ (dt → 0) | mean \
         φ at the smallest dt | φ₀ − φ | φ₀, one seed left out |\n|---|---|---|---|---|---|---|\n",
    );
    for (name, seeds) in &groups {
        let at = pooled(seeds, None);
        for (h, vs) in &at {
            let n = vs.len() as f64;
            let mean = vs.iter().sum::<f64>() / n;
            let sd = if vs.len() > 1 {
                (vs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
            } else {
                f64::NAN
            };
            writeln!(md, "| {name} | {h} | {} | {mean:.4} | {sd:.4} |", vs.len()).expect("write");
        }
        let means = |at: &[(f64, Vec<f64>)]| -> Vec<(f64, f64)> {
            at.iter()
                .map(|(h, vs)| (*h, vs.iter().sum::<f64>() / vs.len() as f64))
                .collect()
        };
        let spread = if seeds.len() >= 3 {
            let limits: Vec<f64> = seeds
                .keys()
                .filter_map(|s| richardson(&means(&pooled(seeds, Some(s)))))
                .map(|e| e.limit)
                .collect();
            if limits.len() == seeds.len() {
                let lo = limits.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = limits.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                format!("{lo:.4}–{hi:.4}")
            } else {
                "—".into()
            }
        } else {
            "—".into()
        };
        match richardson(&means(&at)) {
            Some(e) => writeln!(
                fits,
                "| {name} | {} | {:.2} | {:.4} | {:.4} | {:.4} | {spread} |",
                seeds.len(),
                e.order,
                e.limit,
                e.finest,
                e.limit - e.finest
            ),
            None => writeln!(
                fits,
                "| {name} | {} | — | — | — | — | {spread} |",
                seeds.len()
            ),
        }
        .expect("write");
    }
    md + &fits
}

/// How many of [`FIXED`]'s columns end `header`: all of them, or, in a study written before
/// the packing fraction was added, those up to `dt` (the rest are read as NaN); `None` if it
/// is not a study's header.
fn known_columns(header: &[String]) -> Option<usize> {
    let oldest = FIXED
        .iter()
        .position(|c| *c == "dt")
        .expect("a fixed column")
        + 1;
    (oldest..=FIXED.len())
        .rev()
        .find(|&k| header.len() >= k && header[header.len() - k..] == FIXED[..k])
}

/// Joins the `study.csv` of each part into `out` (and redraws `study.md` and the plot).
///
/// # Errors
/// [`CliError::Input`] if a part is missing, its columns are not a study's, they differ from the
/// first part's, or a row has the wrong number of fields or a number that does not parse (the
/// message names the file, the line and the column).
pub fn merge(parts: &[PathBuf], out: &Path) -> Result<(), CliError> {
    let _lock = crate::lock::lock_dir(out)?;
    let mut header: Option<Vec<String>> = None;
    let mut rows = Vec::new();
    for dir in parts {
        let path = dir.join("study.csv");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| CliError::Input(format!("{}: cannot read: {e}", path.display())))?;
        let bad = |line: usize, what: String| {
            CliError::Input(format!("{}: line {line}: {what}", path.display()))
        };
        let mut lines = text.lines().enumerate().map(|(k, l)| (k + 1, l));
        let h: Vec<String> = lines
            .next()
            .map(|(_, l)| l.split(',').map(String::from).collect())
            .unwrap_or_default();
        let Some(known) = known_columns(&h) else {
            return Err(bad(
                1,
                format!(
                    "not a study's header: the varied fields, then {}",
                    FIXED.join(",")
                ),
            ));
        };
        let n = h.len() - known;
        if header.as_ref().is_some_and(|x| *x != h) {
            return Err(CliError::Input(format!(
                "{}: columns differ from the first part",
                path.display()
            )));
        }
        for (number, line) in lines.filter(|(_, l)| !l.is_empty()) {
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != h.len() {
                return Err(bad(
                    number,
                    format!("{} fields where the header has {}", f.len(), h.len()),
                ));
            }
            let num = |k: usize| {
                if k >= known {
                    return Ok(f64::NAN);
                }
                f[n + k].parse::<f64>().map_err(|_| {
                    bad(
                        number,
                        format!("{}: {:?} is not a number", FIXED[k], f[n + k]),
                    )
                })
            };
            let count = |k: usize| {
                f[n + k].parse::<u64>().map_err(|_| {
                    bad(
                        number,
                        format!("{}: {:?} is not a count", FIXED[k], f[n + k]),
                    )
                })
            };
            rows.push(StudyRow {
                values: f[..n].iter().map(|v| v.replace(';', ",")).collect(),
                steps: count(0)?,
                wall_time_s: num(1)?,
                error: num(2)?,
                reference: f[n + 3].to_string(),
                max_overlap: num(4)?,
                momentum: num(5)?,
                relaxation_iterations: count(6)?,
                dt: num(7)?,
                packing_fraction: num(8)?,
                least_displacement_distance: num(9)?,
            });
        }
        header = Some(h);
    }
    let header = header.ok_or_else(|| CliError::Input("--merge: no parts".into()))?;
    let fixed = known_columns(&header).expect("checked when read");
    let paths: Vec<String> = header[..header.len() - fixed].to_vec();
    write_outputs(out, &paths, &rows)
}

#[cfg(test)]
mod tests {
    use super::{Shard, StudyRow, Vary, set_path, write_outputs};
    use crate::plot::PALETTE;
    use serde_json::json;

    #[test]
    fn a_variation_needs_a_path_and_a_value() {
        let v: Vary = "time.dt=0.1,0.05".parse().unwrap();
        assert_eq!(v.path, "time.dt");
        assert_eq!(v.values, [json!(0.1), json!(0.05)]);
        // A word that is not JSON is a string.
        let v: Vary = "relaxation.solver=mprgp".parse().unwrap();
        assert_eq!(v.values, [json!("mprgp")]);
        for bad in ["nonsense", "=0.1", "time.dt=", "time.dt=,,", "="] {
            let e = bad.parse::<Vary>().unwrap_err();
            assert!(e.contains("expected PATH=V1,V2"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_shard_is_one_of_its_parts() {
        assert_eq!("1/3".parse(), Ok(Shard { index: 1, count: 3 }));
        assert_eq!("3/3".parse(), Ok(Shard { index: 3, count: 3 }));
        for bad in ["0/3", "4/3", "0/0", "1", "a/3", "1/b", "-1/3"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("expected I/N"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_path_sets_a_field_an_element_or_a_field_of_an_element() {
        let mut doc =
            json!({ "time": { "dt": 0.1 }, "grains": [{ "radius": 1.0 }, { "radius": 2.0 }] });
        set_path(&mut doc, "time.dt", json!(0.05)).unwrap();
        set_path(&mut doc, "grains[1].radius", json!(3.0)).unwrap();
        set_path(&mut doc, "grains[0]", json!({ "radius": 4.0 })).unwrap();
        // A block the scenario leaves out is made.
        set_path(&mut doc, "budding.period", json!(1.0)).unwrap();
        assert_eq!(
            doc,
            json!({ "time": { "dt": 0.05 }, "grains": [{ "radius": 4.0 }, { "radius": 3.0 }],
                    "budding": { "period": 1.0 } })
        );
        for (path, expected) in [
            ("grains[2].radius", "grains[2].radius: no element 2"),
            ("grains[x]", "grains[x]: bad index"),
            ("time.dt.x", "time.dt.x: `x` is not inside an object"),
        ] {
            let before = doc.clone();
            let e = set_path(&mut doc, path, json!(0)).unwrap_err();
            assert_eq!(e, expected);
            assert_eq!(doc, before, "{path}");
        }
    }

    #[test]
    fn each_variant_is_drawn_in_its_own_colour() {
        let row = |weighting: &str, dt: f64| StudyRow {
            values: vec![dt.to_string(), weighting.into()],
            steps: 10,
            wall_time_s: dt,
            error: dt * dt,
            reference: "closed_form".into(),
            max_overlap: 0.0,
            momentum: 0.0,
            relaxation_iterations: 1,
            dt,
            packing_fraction: f64::NAN,
            least_displacement_distance: f64::NAN,
        };
        let rows: Vec<StudyRow> = ["\"end_of_step\"", "\"midpoint\""]
            .iter()
            .flat_map(|w| [0.1, 0.05, 0.025].map(|dt| row(w, dt)))
            .collect();
        let out = tempfile::tempdir().unwrap();
        let paths = ["time.dt".to_string(), "relaxation.mass_weighting".into()];
        write_outputs(out.path(), &paths, &rows).unwrap();
        let (_, pixels) = crate::plot::decode_png(&out.path().join("work_precision.png"));
        let count = |c: plotters::style::RGBColor| {
            pixels
                .chunks_exact(3)
                .filter(|p| *p == [c.0, c.1, c.2])
                .count()
        };
        // Both groups' markers and legend swatches, in the first two colours, and no other
        // (a throwaway print: 98 and 118 pixels of exactly those colours; 216 and 0 when both
        // groups took the first).
        let counts = PALETTE.map(count);
        assert!(counts[0] > 50 && counts[1] > 50, "{counts:?}");
        assert!(counts[2..].iter().all(|&n| n == 0), "{counts:?}");
    }
}
