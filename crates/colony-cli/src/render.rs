//! `colony render DIR`: pictures from a run's files — the grains of `final.json` (or
//! `last_good.json`) coloured by any per-grain field, and the series plots of `series.csv`.

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use serde_json::Value;

use crate::CliError;
use crate::plot::{self, Curve, Disc, Mark, PALETTE, Panel};

/// Fields a picture can be coloured by.
pub const FIELDS: [&str; 6] = ["generation", "radius", "mass", "speed", "parent", "id"];

fn read(path: &Path) -> Result<String, CliError> {
    std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("{}: cannot read: {e}", path.display())))
}

/// Draws `DIR/render.png` (or `out`) from the grains, coloured by `field`, and
/// `DIR/render_series.png` from `series.csv`. Returns the files written.
///
/// # Errors
/// [`CliError::Input`] if the run's files are missing or malformed or `field` is unknown;
/// [`CliError::Io`] if a picture cannot be written.
pub fn render(dir: &Path, field: &str, out: Option<&Path>) -> Result<Vec<PathBuf>, CliError> {
    if !FIELDS.contains(&field) {
        return Err(CliError::Input(format!(
            "--color-by {field}: unknown field; expected one of {}",
            FIELDS.join(", ")
        )));
    }
    let grains_file = ["final.json", "last_good.json"]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.exists())
        .ok_or_else(|| {
            CliError::Input(format!(
                "{}: no final.json or last_good.json",
                dir.display()
            ))
        })?;
    let doc: Value = serde_json::from_str(&read(&grains_file)?)
        .map_err(|e| CliError::Input(format!("{}: {e}", grains_file.display())))?;
    let bad = |what: &str| CliError::Input(format!("{}: {what}", grains_file.display()));
    let grains = doc["grains"]
        .as_array()
        .ok_or_else(|| bad("no `grains` array"))?;
    let time = doc["time"].as_f64().unwrap_or(f64::NAN);
    let mut rows = Vec::with_capacity(grains.len());
    for (k, g) in grains.iter().enumerate() {
        let pos = g["position"]
            .as_array()
            .ok_or_else(|| bad(&format!("grains[{k}].position missing")))?;
        let c = |i: usize| {
            pos.get(i)
                .and_then(Value::as_f64)
                .ok_or_else(|| bad(&format!("grains[{k}].position[{i}]: not a number")))
        };
        let (x, y) = (c(0)?, c(1)?);
        let radius = g["radius"]
            .as_f64()
            .filter(|r| *r >= 0.0)
            .ok_or_else(|| bad(&format!("grains[{k}].radius: not a number ≥ 0")))?;
        // The colouring field, where the grain has it (a founder has no parent).
        let number = |name: &str, absent: f64| match &g[name] {
            Value::Null => Ok(absent),
            v => v
                .as_f64()
                .ok_or_else(|| bad(&format!("grains[{k}].{name}: not a number"))),
        };
        let speed = g["velocity"].as_array().map_or(0.0, |v| {
            v.iter()
                .filter_map(Value::as_f64)
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt()
        });
        let value = match field {
            "generation" => number("generation", 0.0)?,
            "radius" => radius,
            "mass" => number("mass", 0.0)?,
            "speed" => speed,
            "parent" => number("parent", -1.0)?,
            _ => number("id", k as f64)?,
        };
        rows.push((x, y, radius, value));
    }
    let (lo, hi) = rows
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
            (a.min(r.3), b.max(r.3))
        });
    let discs: Vec<Disc> = rows
        .iter()
        .map(|&(x, y, r, v)| Disc {
            x,
            y,
            r,
            color: ViridisRGB::get_color(if hi > lo { (v - lo) / (hi - lo) } else { 0.0 }),
        })
        .collect();
    let picture = out.map_or_else(|| dir.join("render.png"), Path::to_path_buf);
    let caption = format!(
        "t = {time}, {} grains, coloured by {field} (dark: {lo}, yellow: {hi})",
        rows.len()
    );
    plot::save_discs(&picture, &dir.display().to_string(), &caption, &discs)?;
    let mut written = vec![picture];
    let series = dir.join("series.csv");
    if series.exists() {
        let path = dir.join("render_series.png");
        series_plots(&read(&series)?, &series, &path)?;
        written.push(path);
    }
    Ok(written)
}

/// Grain count (log axis), centre of mass, largest overlap and sweeps per step from the text of
/// a `series.csv`.
///
/// # Errors
/// [`CliError::Input`] if a column is missing, [`CliError::Io`] if the picture cannot be written.
pub fn series_plots(text: &str, source: &Path, path: &Path) -> Result<(), CliError> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| CliError::Input(format!("{}: no `{name}` column", source.display())))
    };
    let (t, n, cx, ov, it) = (
        col("t")?,
        col("grains")?,
        col("com_x")?,
        col("max_overlap")?,
        col("iterations")?,
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let pick = |k: usize| -> Vec<(f64, f64)> { rows.iter().map(|r| (r[t], r[k])).collect() };
    let panel = |title: &str, y: &str, k: usize, log_y: bool| Panel {
        title: title.into(),
        x_label: "t".into(),
        y_label: y.into(),
        curves: vec![Curve::new("", pick(k), PALETTE[0], Mark::Line)],
        log_y,
        ..Panel::default()
    };
    let panels = [
        panel("grains (log axis)", "N", n, true),
        panel("centre of mass (x)", "x_com", cx, false),
        panel("largest overlap (zeros not drawn)", "max overlap", ov, true),
        panel("relaxation sweeps per step", "sweeps", it, false),
    ];
    plot::save_panels(path, (1200, 800), (2, 2), &panels)
}
