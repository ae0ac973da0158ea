//! `colony render DIR`: pictures from a run's files — the grains of `final.json` (or
//! `last_good.json`) coloured by any per-grain field, and the series plots of `series.csv`.

use std::path::{Path, PathBuf};

use colony_scenario::Num;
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
    let bad = |what: String| CliError::Input(format!("{}: {what}", grains_file.display()));
    let grains = doc["grains"]
        .as_array()
        .ok_or_else(|| bad("no `grains` array".into()))?;
    let time = doc["time"].as_f64().unwrap_or(f64::NAN);
    let (discs, lo, hi) = shaded_discs(grains, field).map_err(bad)?;
    let picture = out.map_or_else(|| dir.join("render.png"), Path::to_path_buf);
    let caption = format!(
        "t = {}, {}, coloured by {field} (dark: {}, yellow: {})",
        Num(time),
        crate::inspect::counted(discs.len() as u64, "grain"),
        Num(lo),
        Num(hi)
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

/// The discs of a run's `grains`, each shaded on the viridis map by its `field` (one of
/// [`FIELDS`]) between the smallest value `lo` (dark) and the largest `hi` (yellow); all dark
/// if they are equal. A grain without the field takes generation 0, mass 0, parent −1 (a
/// founder) or its index as its id.
///
/// # Errors
/// The grain and the entry when a position, a radius or the field is not a number (or a
/// radius is negative).
fn shaded_discs(grains: &[Value], field: &str) -> Result<(Vec<Disc>, f64, f64), String> {
    let mut rows = Vec::with_capacity(grains.len());
    for (k, g) in grains.iter().enumerate() {
        let pos = g["position"]
            .as_array()
            .ok_or_else(|| format!("grains[{k}].position missing"))?;
        let c = |i: usize| {
            pos.get(i)
                .and_then(Value::as_f64)
                .ok_or_else(|| format!("grains[{k}].position[{i}]: not a number"))
        };
        let (x, y) = (c(0)?, c(1)?);
        let radius = g["radius"]
            .as_f64()
            .filter(|r| *r >= 0.0)
            .ok_or_else(|| format!("grains[{k}].radius: not a number ≥ 0"))?;
        // The colouring field, where the grain has it (a founder has no parent).
        let number = |name: &str, absent: f64| match &g[name] {
            Value::Null => Ok(absent),
            v => v
                .as_f64()
                .ok_or_else(|| format!("grains[{k}].{name}: not a number")),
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
    let discs = rows
        .iter()
        .map(|&(x, y, r, v)| Disc {
            x,
            y,
            r,
            color: ViridisRGB::get_color(if hi > lo { (v - lo) / (hi - lo) } else { 0.0 }),
        })
        .collect();
    Ok((discs, lo, hi))
}

/// Grain count (log axis), centre of mass, largest overlap and sweeps per step from the text of
/// a `series.csv`.
///
/// # Errors
/// [`CliError::Input`] if a column is missing, [`CliError::Io`] if the picture cannot be written.
pub fn series_plots(text: &str, source: &Path, path: &Path) -> Result<(), CliError> {
    plot::save_panels(path, (1200, 800), (2, 2), &series_panels(text, source)?)
}

/// The four panels of [`series_plots`], against `t`, from the columns named in the header
/// (in any order); a value that does not parse is NaN, which the plot leaves out.
fn series_panels(text: &str, source: &Path) -> Result<[Panel; 4], CliError> {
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
    Ok([
        panel("grains (log axis)", "N", n, true),
        panel("centre of mass (x)", "x_com", cx, false),
        panel("largest overlap (zeros not drawn)", "max overlap", ov, true),
        panel("relaxation sweeps per step", "sweeps", it, false),
    ])
}

#[cfg(test)]
mod tests {
    use super::{series_panels, shaded_discs};
    use plotters::prelude::*;
    use serde_json::{Value, json};
    use std::path::Path;

    fn colony() -> Vec<Value> {
        vec![
            json!({ "id": 10, "position": [0.0, 1.0], "radius": 0.5, "mass": 0.25,
                    "velocity": [3.0, 4.0], "generation": 0 }),
            json!({ "id": 11, "position": [2.0, -1.0], "radius": 0.0, "mass": 0.0,
                    "velocity": [0.0, -1.0], "generation": 2, "parent": 10 }),
            json!({ "id": 12, "position": [-2.0, 0.5, 7.0], "radius": 0.25, "mass": 0.75,
                    "velocity": [0.0, 0.0, 0.0], "generation": 1, "parent": 10 }),
        ]
    }

    #[test]
    fn each_field_shades_its_grains_from_dark_to_yellow() {
        // Each field's values on the three grains, its range and where each grain lies in it.
        for (field, (lo, hi), shares) in [
            ("generation", (0.0, 2.0), [0.0, 1.0, 0.5]),
            ("radius", (0.0, 0.5), [1.0, 0.0, 0.5]),
            ("mass", (0.0, 0.75), [1.0 / 3.0, 0.0, 1.0]),
            ("speed", (0.0, 5.0), [1.0, 0.2, 0.0]),
            ("parent", (-1.0, 10.0), [0.0, 1.0, 1.0]),
            ("id", (10.0, 12.0), [0.0, 0.5, 1.0]),
        ] {
            let (discs, low, high) = shaded_discs(&colony(), field).unwrap();
            assert_eq!((low, high), (lo, hi), "{field}");
            let drawn: Vec<_> = discs.iter().map(|d| (d.x, d.y, d.r, d.color)).collect();
            let expected: Vec<_> = [(0.0, 1.0, 0.5), (2.0, -1.0, 0.0), (-2.0, 0.5, 0.25)]
                .iter()
                .zip(shares)
                .map(|(&(x, y, r), s)| (x, y, r, ViridisRGB::get_color(s)))
                .collect();
            assert_eq!(drawn, expected, "{field}");
        }
    }

    #[test]
    fn a_grain_without_the_field_takes_its_default_and_equal_values_are_all_dark() {
        let grains = [
            json!({ "position": [0.0, 0.0], "radius": 1.0 }),
            json!({ "position": [3.0, 0.0], "radius": 1.0, "parent": 0, "generation": 1,
                    "mass": 2.0, "velocity": [1.0, 2.0, 2.0] }),
        ];
        for (field, range) in [
            ("id", (0.0, 1.0)),
            ("parent", (-1.0, 0.0)),
            ("generation", (0.0, 1.0)),
            ("mass", (0.0, 2.0)),
            ("speed", (0.0, 3.0)),
        ] {
            let (discs, lo, hi) = shaded_discs(&grains, field).unwrap();
            assert_eq!((lo, hi), range, "{field}");
            let colours: Vec<_> = discs.iter().map(|d| d.color).collect();
            assert_eq!(
                colours,
                [ViridisRGB::get_color(0.0), ViridisRGB::get_color(1.0)],
                "{field}"
            );
        }
        for field in super::FIELDS {
            let (discs, lo, hi) = shaded_discs(&grains[1..], field).unwrap();
            assert_eq!(lo, hi, "{field}");
            assert_eq!(discs[0].color, ViridisRGB::get_color(0.0), "{field}");
        }
        let (discs, lo, hi) = shaded_discs(&[], "radius").unwrap();
        assert!(discs.is_empty() && lo.is_infinite() && hi.is_infinite());
    }

    #[test]
    fn an_entry_that_is_not_a_number_is_named() {
        let grain = |radius: Value, position: Value, mass: Value| {
            [json!({ "radius": radius, "position": position, "mass": mass })]
        };
        for (grains, field, expected) in [
            (
                grain(json!(-1.0), json!([0.0, 0.0]), json!(1.0)),
                "radius",
                "grains[0].radius: not a number ≥ 0",
            ),
            (
                grain(json!(1.0), json!(null), json!(1.0)),
                "radius",
                "grains[0].position missing",
            ),
            (
                grain(json!(1.0), json!([0.0]), json!(1.0)),
                "radius",
                "grains[0].position[1]: not a number",
            ),
            (
                grain(json!(1.0), json!([0.0, 0.0]), json!("heavy")),
                "mass",
                "grains[0].mass: not a number",
            ),
        ] {
            assert_eq!(shaded_discs(&grains, field).unwrap_err(), expected);
        }
        // A bud of radius 0 is drawn.
        assert!(shaded_discs(&grain(json!(0.0), json!([0.0, 0.0]), json!(1.0)), "radius").is_ok());
    }

    #[test]
    fn the_series_panels_read_their_columns_by_name() {
        // The columns in an order of their own, and one value that does not parse.
        let csv = "iterations,max_overlap,t,com_y,com_x,grains\n\
                   0,0,0,9,0.5,1\n\
                   7,1e-3,0.5,9,0.25,2\n\
                   3,bad,1,9,-0.5,4\n";
        let panels = series_panels(csv, Path::new("series.csv")).unwrap();
        let seen: Vec<_> = panels
            .iter()
            .map(|p| {
                assert_eq!(p.curves.len(), 1);
                assert_eq!(p.x_label, "t");
                let y: Vec<String> = p.curves[0]
                    .points
                    .iter()
                    .map(|&(t, y)| format!("{t}:{y}"))
                    .collect();
                (p.title.as_str(), p.y_label.as_str(), p.log_y, y.join(" "))
            })
            .collect();
        assert_eq!(
            seen,
            [
                ("grains (log axis)", "N", true, "0:1 0.5:2 1:4".into()),
                (
                    "centre of mass (x)",
                    "x_com",
                    false,
                    "0:0.5 0.5:0.25 1:-0.5".into()
                ),
                (
                    "largest overlap (zeros not drawn)",
                    "max overlap",
                    true,
                    "0:0 0.5:0.001 1:NaN".into()
                ),
                (
                    "relaxation sweeps per step",
                    "sweeps",
                    false,
                    "0:0 0.5:7 1:3".into()
                ),
            ]
        );
        let e = series_panels("t,grains,com_x,max_overlap\n", Path::new("s.csv")).unwrap_err();
        assert_eq!(e.to_string(), "s.csv: no `iterations` column");
    }
}
