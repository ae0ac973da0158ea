//! PNG plots and pictures, drawn with plotters and an embedded font (`DejaVu` Sans), so text
//! renders on a machine with no system fonts.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TrueType font shipped in the crate; failure is a build defect.
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans font failed to load"));
    });
}

/// A drawing area of a PNG being drawn.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// How a curve is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// A solid line.
    Line,
    /// Circles at the points.
    Circles,
    /// Filled squares at the points.
    Squares,
}

/// One curve of a panel.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// Points, in data coordinates (not log-transformed).
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: RGBColor,
    /// Line or markers.
    pub mark: Mark,
}

impl Curve {
    /// A curve.
    #[must_use]
    pub fn new(
        label: impl Into<String>,
        points: Vec<(f64, f64)>,
        color: RGBColor,
        mark: Mark,
    ) -> Self {
        Self {
            label: label.into(),
            points,
            color,
            mark,
        }
    }
}

/// One chart.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Curves.
    pub curves: Vec<Curve>,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Where the legend goes.
    pub legend: Legend,
}

/// Legend corner.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Legend {
    /// Upper left (default).
    #[default]
    UpperLeft,
    /// Upper right.
    UpperRight,
    /// Lower left.
    LowerLeft,
    /// Lower right.
    LowerRight,
}

/// A palette that stays distinguishable for the first several curves.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// A plotting failure, as text.
pub type PlotResult = Result<(), String>;

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("cannot draw the picture: {e}")
}

fn transform(v: f64, log: bool) -> Option<f64> {
    if log {
        (v > 0.0 && v.is_finite()).then(|| v.log10())
    } else {
        v.is_finite().then_some(v)
    }
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    // A linear range narrower than round-off of O(1) values is drawn as flat: plotters' own
    // tick arithmetic breaks down below that.
    if hi - lo <= 1e-12 * hi.abs().max(lo.abs()).max(1.0) {
        let mid = 0.5 * (lo + hi);
        let pad = if mid.abs() < 1e-12 {
            1.0
        } else {
            0.05 * mid.abs()
        };
        return (mid - pad, mid + pad);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

fn tick_label(v: f64, log: bool) -> String {
    if log {
        if (v - v.round()).abs() < 1e-9 {
            format!("1e{v:.0}")
        } else {
            format!("{:.1e}", 10f64.powf(v))
        }
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e4) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Draws `panel` into `area`.
///
/// # Errors
/// The drawing backend's error, as text.
pub fn draw_panel(area: &Area<'_>, panel: &Panel) -> PlotResult {
    register_font();
    let curves: Vec<(&Curve, Vec<(f64, f64)>)> = panel
        .curves
        .iter()
        .map(|c| {
            let pts = c
                .points
                .iter()
                .filter_map(|&(x, y)| {
                    Some((transform(x, panel.log_x)?, transform(y, panel.log_y)?))
                })
                .collect();
            (c, pts)
        })
        .collect();
    let all = curves.iter().flat_map(|(_, p)| p.iter().copied());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in all {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let (x0, x1) = padded(x0, x1);
    let (y0, y1) = padded(y0, y1);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let (lx, ly) = (panel.log_x, panel.log_y);
    let fx = move |v: &f64| tick_label(*v, lx);
    let fy = move |v: &f64| tick_label(*v, ly);
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_labels(6)
        .y_labels(6)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    for (curve, pts) in &curves {
        let color = curve.color;
        let series = match curve.mark {
            Mark::Line => chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(err)?,
            Mark::Circles => chart
                .draw_series(
                    pts.iter()
                        .map(|&p| Circle::new(p, 4, color.stroke_width(1))),
                )
                .map_err(err)?,
            Mark::Squares => chart
                .draw_series(pts.iter().map(|&p| {
                    EmptyElement::at(p) + Rectangle::new([(-3, -3), (3, 3)], color.filled())
                }))
                .map_err(err)?,
        };
        if !curve.label.is_empty() {
            let series = series.label(&curve.label);
            if curve.mark == Mark::Line {
                series.legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            } else {
                series.legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
            }
        }
    }
    if curves.iter().any(|(c, _)| !c.label.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .position(match panel.legend {
                Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
                Legend::UpperRight => SeriesLabelPosition::UpperRight,
                Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
                Legend::LowerRight => SeriesLabelPosition::LowerRight,
            })
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// A disc to draw: centre, radius, colour.
#[derive(Clone, Copy, Debug)]
pub struct Disc {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Radius (data units).
    pub r: f64,
    /// Fill colour.
    pub color: RGBColor,
}

/// Draws discs to scale (equal aspect) with a title, a caption and a scale bar.
///
/// # Errors
/// The drawing backend's error, as text.
pub fn draw_discs(area: &Area<'_>, title: &str, caption: &str, discs: &[Disc]) -> PlotResult {
    register_font();
    area.fill(&WHITE).map_err(err)?;
    let (w, h) = area.dim_in_pixel();
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for d in discs
        .iter()
        .filter(|d| d.x.is_finite() && d.y.is_finite() && d.r.is_finite())
    {
        x0 = x0.min(d.x - d.r);
        x1 = x1.max(d.x + d.r);
        y0 = y0.min(d.y - d.r);
        y1 = y1.max(d.y + d.r);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    // Equal aspect: one scale for both axes, fitted with a margin.
    let (top, bottom, side) = (40.0, 40.0, 20.0);
    let span_x = (x1 - x0).max(1e-12);
    let span_y = (y1 - y0).max(1e-12);
    let scale = ((f64::from(w) - 2.0 * side) / span_x).min((f64::from(h) - top - bottom) / span_y);
    let cx = 0.5 * (x0 + x1);
    let cy = 0.5 * (y0 + y1);
    let to_px = |x: f64, y: f64| -> (i32, i32) {
        (
            (f64::from(w) / 2.0 + (x - cx) * scale) as i32,
            (top + (f64::from(h) - top - bottom) / 2.0 - (y - cy) * scale) as i32,
        )
    };
    for d in discs {
        let r_px = (d.r * scale).max(0.0);
        if r_px <= 0.0 || !d.x.is_finite() || !d.y.is_finite() {
            continue;
        }
        let c = to_px(d.x, d.y);
        if r_px < 1.0 {
            area.draw_pixel(c, &d.color).map_err(err)?;
        } else {
            let r_px = r_px as i32;
            area.draw(&Circle::new(c, r_px, d.color.filled()))
                .map_err(err)?;
            if r_px >= 4 {
                area.draw(&Circle::new(c, r_px, BLACK.mix(0.6).stroke_width(1)))
                    .map_err(err)?;
            }
        }
    }
    area.draw(&Text::new(
        title.to_string(),
        (10, 8),
        ("sans-serif", 20).into_font(),
    ))
    .map_err(err)?;
    area.draw(&Text::new(
        caption.to_string(),
        (10, h as i32 - 28),
        ("sans-serif", 15).into_font(),
    ))
    .map_err(err)?;
    // Scale bar: a round length near a fifth of the width.
    let target = 0.2 * f64::from(w) / scale;
    let bar = 10f64.powf(target.log10().floor());
    let bar = [5.0, 2.0, 1.0]
        .iter()
        .map(|m| m * bar)
        .find(|&b| b <= target)
        .unwrap_or(bar);
    let px = (bar * scale) as i32;
    let (bx, by) = (w as i32 - px - 20, h as i32 - 20);
    area.draw(&PathElement::new(
        vec![(bx, by), (bx + px, by)],
        BLACK.stroke_width(3),
    ))
    .map_err(err)?;
    area.draw(&Text::new(
        tick_label(bar, false),
        (bx, by - 20),
        ("sans-serif", 14).into_font(),
    ))
    .map_err(err)?;
    Ok(())
}

/// Draws a picture of `size` pixels, on white, and writes it to `path` as an 8-bit RGB PNG.
///
/// The picture is drawn into memory, encoded by the `png` crate and written through
/// [`crate::output::write_atomic`]: a drawing that fails leaves no file, and an earlier picture
/// at `path` is replaced whole or not at all. (Plotters' own file encoder would pull in the
/// whole `image` crate for this one format.)
///
/// # Errors
/// [`crate::CliError::Io`], naming `path`: the drawing's error, the encoder's, or the file's.
pub fn save_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> PlotResult,
) -> Result<(), crate::CliError> {
    let fail = |e: String| crate::CliError::Io(format!("{}: {e}", path.display()));
    register_font();
    let mut pixels = vec![0_u8; 3 * size.0 as usize * size.1 as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        root.fill(&WHITE).map_err(err).map_err(fail)?;
        draw(&root).map_err(fail)?;
        root.present().map_err(err).map_err(fail)?;
    }
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, size.0, size.1);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    // What plotters' encoder (the `image` crate's default) set: the pictures keep their bytes.
    encoder.set_compression(png::Compression::Fast);
    encoder.set_filter(png::FilterType::Sub);
    encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    encoder
        .write_header()
        .and_then(|mut w| w.write_image_data(&pixels))
        .map_err(|e| fail(format!("cannot encode the picture: {e}")))?;
    crate::output::write_atomic(path, &bytes)
}

/// Draws discs into a new 900 × 900 PNG at `path` ([`save_png`]).
///
/// # Errors
/// [`crate::CliError::Io`] if the picture cannot be drawn or written.
pub fn save_discs(
    path: &Path,
    title: &str,
    caption: &str,
    discs: &[Disc],
) -> Result<(), crate::CliError> {
    save_png(path, (900, 900), |root| {
        draw_discs(root, title, caption, discs)
    })
}

/// Draws panels in a grid into a new PNG of `size` pixels at `path` ([`save_png`]).
///
/// # Errors
/// [`crate::CliError::Io`] if the picture cannot be drawn or written.
pub fn save_panels(
    path: &Path,
    size: (u32, u32),
    grid: (usize, usize),
    panels: &[Panel],
) -> Result<(), crate::CliError> {
    save_png(path, size, |root| {
        let areas = root.split_evenly(grid);
        for (area, panel) in areas.iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        Ok(())
    })
}

/// A colour per generation, cycling through [`PALETTE`] (for a handful of series).
#[must_use]
pub fn generation_color(generation: u32) -> RGBColor {
    PALETTE[generation as usize % PALETTE.len()]
}

/// Viridis from the oldest (`0`, dark) to the youngest generation (`max`, yellow).
#[must_use]
pub fn generation_gradient(generation: u32, max: u32) -> RGBColor {
    let h = if max == 0 {
        0.0
    } else {
        f64::from(generation) / f64::from(max)
    };
    ViridisRGB::get_color(h.clamp(0.0, 1.0))
}
