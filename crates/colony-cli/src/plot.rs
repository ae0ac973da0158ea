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
    // Bounds past a quarter of the largest float are clamped there, so that the padded width
    // stays finite: on an infinite width plotters' tick loop never ends.
    const LIMIT: f64 = f64::MAX / 4.0;
    let (lo, hi) = (lo.clamp(-LIMIT, LIMIT), hi.clamp(-LIMIT, LIMIT));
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

/// Each curve's points in plot coordinates: log10 of a logarithmic axis, and without the points
/// an axis cannot show (a non-finite value, or one not positive on a logarithmic axis).
fn plotted_points(panel: &Panel) -> Vec<Vec<(f64, f64)>> {
    panel
        .curves
        .iter()
        .map(|c| {
            c.points
                .iter()
                .filter_map(|&(x, y)| {
                    Some((transform(x, panel.log_x)?, transform(y, panel.log_y)?))
                })
                .collect()
        })
        .collect()
}

/// The x and y ranges of a chart: the points' bounds, [`padded`].
fn axis_ranges<'a>(curves: impl Iterator<Item = &'a [(f64, f64)]>) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in curves.flatten() {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    (padded(x0, x1), padded(y0, y1))
}

/// Draws `panel` into `area`.
///
/// # Errors
/// The drawing backend's error, as text.
pub fn draw_panel(area: &Area<'_>, panel: &Panel) -> PlotResult {
    register_font();
    let points = plotted_points(panel);
    let curves: Vec<(&Curve, Vec<(f64, f64)>)> = panel.curves.iter().zip(points).collect();
    let ((x0, x1), (y0, y1)) = axis_ranges(curves.iter().map(|(_, p)| p.as_slice()));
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

/// Where a disc picture puts its discs: one scale for both axes (equal aspect), fitted to the
/// finite discs' bounds within margins of [`DiscFrame::TOP`], [`DiscFrame::BOTTOM`] and
/// [`DiscFrame::SIDE`] pixels, and the bounds' centre at the middle of the space between.
#[derive(Clone, Copy, Debug, PartialEq)]
struct DiscFrame {
    /// Pixels per data unit.
    scale: f64,
    /// The data point drawn at the middle.
    centre: (f64, f64),
    /// The picture's size in pixels.
    size: (f64, f64),
}

impl DiscFrame {
    /// The margin above, for the title.
    const TOP: f64 = 40.0;
    /// The margin below, for the caption and the scale bar.
    const BOTTOM: f64 = 40.0;
    /// The margin at each side.
    const SIDE: f64 = 20.0;

    /// The frame of `discs` in a picture of `(w, h)` pixels. Discs with a non-finite centre or
    /// radius are left out of the bounds; with none left, the bounds are the square
    /// `[-1, 1]²`.
    fn fit(discs: &[Disc], (w, h): (u32, u32)) -> Self {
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
        let (w, h) = (f64::from(w), f64::from(h));
        let span_x = (x1 - x0).max(1e-12);
        let span_y = (y1 - y0).max(1e-12);
        let scale = ((w - 2.0 * Self::SIDE) / span_x).min((h - Self::TOP - Self::BOTTOM) / span_y);
        Self {
            scale,
            centre: (0.5 * (x0 + x1), 0.5 * (y0 + y1)),
            size: (w, h),
        }
    }

    /// The pixel of the data point `(x, y)` (y grows upwards in data, downwards in pixels).
    fn to_px(self, x: f64, y: f64) -> (i32, i32) {
        let (w, h) = self.size;
        let (cx, cy) = self.centre;
        (
            (w / 2.0 + (x - cx) * self.scale) as i32,
            (Self::TOP + (h - Self::TOP - Self::BOTTOM) / 2.0 - (y - cy) * self.scale) as i32,
        )
    }
}

/// The scale bar's length for a `target` length: the largest of 5, 2 or 1 times a power of ten
/// that is not longer.
fn scale_bar(target: f64) -> f64 {
    let bar = 10f64.powf(target.log10().floor());
    [5.0, 2.0, 1.0]
        .iter()
        .map(|m| m * bar)
        .find(|&b| b <= target)
        .unwrap_or(bar)
}

/// Draws discs to scale (equal aspect) with a title, a caption and a scale bar.
///
/// # Errors
/// The drawing backend's error, as text.
pub fn draw_discs(area: &Area<'_>, title: &str, caption: &str, discs: &[Disc]) -> PlotResult {
    register_font();
    area.fill(&WHITE).map_err(err)?;
    let (w, h) = area.dim_in_pixel();
    let frame = DiscFrame::fit(discs, (w, h));
    let scale = frame.scale;
    for d in discs {
        let r_px = (d.r * scale).max(0.0);
        if r_px <= 0.0 || !d.x.is_finite() || !d.y.is_finite() {
            continue;
        }
        let c = frame.to_px(d.x, d.y);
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
    let bar = scale_bar(0.2 * f64::from(w) / scale);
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

/// The size and RGB bytes, row by row, of the 8-bit RGB PNG at `path`, as [`save_png`] writes
/// them, for the tests of the modules that draw.
///
/// # Panics
/// If the file cannot be read or is not an 8-bit RGB PNG.
#[cfg(test)]
pub(crate) fn decode_png(path: &Path) -> ((u32, u32), Vec<u8>) {
    let file = std::fs::File::open(path).unwrap();
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut pixels = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut pixels).unwrap();
    assert_eq!(frame.color_type, png::ColorType::Rgb);
    assert_eq!(frame.bit_depth, png::BitDepth::Eight);
    pixels.truncate(frame.buffer_size());
    ((frame.width, frame.height), pixels)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `draw` run on a white picture of `size` pixels in memory: its RGB bytes, row by row.
    fn drawn(size: (u32, u32), draw: impl FnOnce(&Area<'_>) -> PlotResult) -> Vec<u8> {
        let mut pixels = vec![0_u8; 3 * size.0 as usize * size.1 as usize];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
            root.fill(&WHITE).unwrap();
            draw(&root).unwrap();
            root.present().unwrap();
        }
        pixels
    }

    fn pixel(pixels: &[u8], width: u32, (x, y): (i32, i32)) -> [u8; 3] {
        let at = 3 * (y as usize * width as usize + x as usize);
        [pixels[at], pixels[at + 1], pixels[at + 2]]
    }

    fn rgb(c: RGBColor) -> [u8; 3] {
        [c.0, c.1, c.2]
    }

    fn count(pixels: &[u8], c: RGBColor) -> usize {
        pixels.chunks_exact(3).filter(|p| *p == rgb(c)).count()
    }

    /// Equal to 12 digits (exactly, for 0).
    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs()
    }

    #[test]
    fn a_drawing_error_says_it_is_one() {
        assert_eq!(err("out of range"), "cannot draw the picture: out of range");
    }

    #[test]
    fn an_axis_keeps_only_the_values_it_can_show() {
        assert_eq!(transform(100.0, true), Some(2.0));
        assert_eq!(transform(1e-3, true), Some(-3.0));
        for v in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            assert_eq!(transform(v, true), None, "{v}");
        }
        assert_eq!(transform(-3.0, false), Some(-3.0));
        assert_eq!(transform(0.0, false), Some(0.0));
        for v in [f64::NEG_INFINITY, f64::NAN] {
            assert_eq!(transform(v, false), None, "{v}");
        }
    }

    #[test]
    fn a_range_is_padded_by_a_twentieth_and_a_flat_one_widened() {
        assert_eq!(padded(0.0, 10.0), (-0.5, 10.5));
        assert_eq!(padded(-4.0, -2.0), (-4.1, -1.9));
        // Flat: 5 % of the value either side, or 1 about zero.
        let (lo, hi) = padded(2.0, 2.0);
        assert!(close(lo, 1.9) && close(hi, 2.1), "{lo} {hi}");
        assert_eq!(padded(0.0, 0.0), (-1.0, 1.0));
        // A width of exactly the flatness threshold (1e-12 of the largest value, or of 1) is
        // flat, and widened by 1 about a mean under 1e-12; a mean of exactly 1e-12 is widened
        // by 5 % of it; twice the threshold is padded as a range.
        let (lo, hi) = padded(0.0, 1e-12);
        assert!(close(lo, -1.0) && close(hi, 1.0), "{lo} {hi}");
        let (lo, hi) = padded(1e-12, 1e-12);
        assert!(close(lo, 0.95e-12) && close(hi, 1.05e-12), "{lo} {hi}");
        let (lo, hi) = padded(0.0, 2e-12);
        assert!(close(lo, -1e-13) && close(hi, 2.1e-12), "{lo} {hi}");
        // The threshold scales with values over 1: a width of 1e-10 at 1000 is flat.
        let (lo, hi) = padded(1000.0, 1000.0 + 1e-10);
        assert!(close(lo, 950.0) && close(hi, 1050.0), "{lo} {hi}");
        // Bounds whose width overflows are clamped to ±f64::MAX / 4 first, then padded.
        let limit = f64::MAX / 4.0;
        assert_eq!(padded(-1e308, 1e308), (-1.1 * limit, 1.1 * limit));
        assert_eq!(padded(f64::MAX, f64::MAX), (0.95 * limit, 1.05 * limit));
        // No finite bounds (no points): the unit range.
        assert_eq!(padded(f64::INFINITY, f64::NEG_INFINITY), (0.0, 1.0));
        assert_eq!(padded(0.0, f64::NAN), (0.0, 1.0));
        assert_eq!(padded(f64::NAN, 1.0), (0.0, 1.0));
    }

    #[test]
    fn ticks_are_labelled_briefly() {
        // Logarithmic axes label log10 values: powers as 1eK, others as their value.
        assert_eq!(tick_label(2.0, true), "1e2");
        assert_eq!(tick_label(-3.0, true), "1e-3");
        assert_eq!(tick_label(2.5, true), "3.2e2");
        assert_eq!(tick_label(2.0 + 2e-9, true), "1.0e2");
        // A power is one within 1e-9 (not up to it: 1e-9 − 0 is exactly 1e-9).
        assert_eq!(tick_label(1e-9, true), "1.0e0");
        assert_eq!(tick_label(5e-10, true), "1e0");
        // Linear: trailing zeros trimmed; tiny and huge values in exponent form.
        assert_eq!(tick_label(0.0, false), "0");
        assert_eq!(tick_label(2.0, false), "2");
        assert_eq!(tick_label(1.25, false), "1.25");
        assert_eq!(tick_label(-0.5, false), "-0.5");
        assert_eq!(tick_label(1e-3, false), "0.001");
        assert_eq!(tick_label(-9.99e-4, false), "-1.0e-3");
        assert_eq!(tick_label(9999.0, false), "9999");
        assert_eq!(tick_label(1e4, false), "1.0e4");
        assert_eq!(tick_label(-12_345.0, false), "-1.2e4");
    }

    #[test]
    fn a_chart_spans_the_points_its_axes_can_show() {
        let panel = Panel {
            curves: vec![
                Curve::new(
                    "a",
                    vec![(0.0, 1.0), (-1.0, 2.0), (10.0, 3.0), (100.0, f64::NAN)],
                    PALETTE[0],
                    Mark::Line,
                ),
                Curve::new("", vec![(1000.0, 5.0)], PALETTE[1], Mark::Circles),
                Curve::new("", vec![], PALETTE[2], Mark::Circles),
            ],
            log_x: true,
            ..Panel::default()
        };
        let points = plotted_points(&panel);
        assert_eq!(points, vec![vec![(1.0, 3.0)], vec![(3.0, 5.0)], vec![]]);
        let ((x0, x1), (y0, y1)) = axis_ranges(points.iter().map(Vec::as_slice));
        assert!(close(x0, 0.9) && close(x1, 3.1), "{x0} {x1}");
        assert!(close(y0, 2.9) && close(y1, 5.1), "{y0} {y1}");
        // The bounds are each axis's own: the least x and the greatest y need not share a point.
        let ((x0, x1), (y0, y1)) =
            axis_ranges([&[(0.0, 10.0), (10.0, 0.0)][..], &[(5.0, 20.0)]].into_iter());
        assert_eq!(((x0, x1), (y0, y1)), ((-0.5, 10.5), (-1.0, 21.0)));
        assert_eq!(axis_ranges(std::iter::empty()), ((0.0, 1.0), (0.0, 1.0)));
    }

    #[test]
    fn values_near_the_largest_float_are_drawn_and_do_not_hang_the_axes() {
        // A range of ±1e308 is wider than the largest float: until the clamp in `padded`,
        // plotters' tick loop never returned on it.
        let panel = Panel {
            curves: vec![Curve::new(
                "huge",
                vec![(-1e308, 0.0), (1e308, 1.0), (f64::MAX, -f64::MAX)],
                PALETTE[0],
                Mark::Line,
            )],
            ..Panel::default()
        };
        let pixels = drawn((300, 200), |area| draw_panel(area, &panel));
        assert!(count(&pixels, PALETTE[0]) > 0);
        let discs = [
            disc(-1e308, 0.0, 1.0, PALETTE[1]),
            disc(1e308, f64::MAX, 1e308, PALETTE[1]),
        ];
        drawn((300, 200), |area| draw_discs(area, "t", "c", &discs));
    }

    fn disc(x: f64, y: f64, r: f64, color: RGBColor) -> Disc {
        Disc { x, y, r, color }
    }

    #[test]
    fn a_disc_frame_fits_the_finite_discs_at_one_scale() {
        let discs = [
            disc(0.0, 0.0, 1.0, PALETTE[0]),
            disc(3.0, 0.0, 0.5, PALETTE[1]),
            disc(f64::NAN, 0.0, 1.0, PALETTE[2]),
            disc(50.0, f64::INFINITY, 1.0, PALETTE[2]),
            disc(50.0, 50.0, f64::NAN, PALETTE[2]),
        ];
        // Bounds [-1, 3.5] × [-1, 1]: the width limits, at (200 - 2·20) / 4.5 pixels a unit.
        let frame = DiscFrame::fit(&discs, (200, 200));
        assert!(close(frame.scale, 160.0 / 4.5), "{frame:?}");
        assert_eq!(frame.centre, (1.25, 0.0));
        assert_eq!(frame.size, (200.0, 200.0));
        // The middle of the space between the margins, and a point one unit up and right.
        assert_eq!(frame.to_px(1.25, 0.0), (100, 100));
        assert_eq!(frame.to_px(0.0, 0.0), (55, 100));
        assert_eq!(frame.to_px(2.25, 1.0), (135, 64));
        // A wide picture: the height limits, at (200 - 40 - 40) / 2.
        let frame = DiscFrame::fit(&discs[..1], (400, 200));
        assert_eq!(frame.scale, 60.0);
        assert_eq!(frame.to_px(0.0, 0.0), (200, 100));
        assert_eq!(frame.to_px(-1.0, -1.0), (140, 160));
        // Off the origin: the centre of the bounds is drawn at the middle.
        let frame = DiscFrame::fit(&[disc(-3.0, 2.0, 1.0, PALETTE[0])], (200, 200));
        assert_eq!((frame.scale, frame.centre), (60.0, (-3.0, 2.0)));
        assert_eq!(frame.to_px(-3.0, 2.0), (100, 100));
        assert_eq!(frame.to_px(-2.0, 3.0), (160, 40));
        // No finite disc: the square [-1, 1]², here height-limited too.
        let frame = DiscFrame::fit(&discs[2..], (300, 200));
        assert_eq!((frame.scale, frame.centre), (60.0, (0.0, 0.0)));
    }

    #[test]
    fn the_scale_bar_is_the_longest_round_length_not_above_its_target() {
        for (target, bar) in [
            (3.7, 2.0),
            (7.5, 5.0),
            (99.0, 50.0),
            (0.6, 0.5),
            (0.049, 0.02),
            (1.5, 1.0),
            (1.0, 1.0),
            (10.0, 10.0),
            (5.0, 5.0),
        ] {
            assert!(
                close(scale_bar(target), bar),
                "{target}: {}",
                scale_bar(target)
            );
        }
    }

    #[test]
    fn discs_are_drawn_where_their_frame_puts_them() {
        let (red, green, blue, grey) = (
            RGBColor(200, 0, 0),
            RGBColor(0, 200, 0),
            RGBColor(0, 0, 200),
            RGBColor(90, 90, 90),
        );
        let discs = [
            disc(0.0, 0.0, 1.0, red),
            disc(3.0, 0.0, 0.5, green),
            // Under a pixel across: one pixel.
            disc(1.5, 0.9, 1e-3, blue),
            // Not drawn: no area, or no place.
            disc(1.0, -0.5, 0.0, grey),
            disc(1.0, -0.5, -1.0, grey),
            disc(f64::NAN, 0.0, 1.0, grey),
        ];
        let size = (200, 200);
        let frame = DiscFrame::fit(&discs, size);
        let pixels = drawn(size, |area| draw_discs(area, "title", "caption", &discs));
        let at = |p| pixel(&pixels, size.0, p);
        let dark_in = |xs: std::ops::Range<i32>, ys: std::ops::Range<i32>| {
            ys.flat_map(|y| xs.clone().map(move |x| (x, y)))
                .filter(|&p| at(p).iter().all(|&c| c < 100))
                .count()
        };
        assert_eq!(at(frame.to_px(0.0, 0.0)), rgb(red));
        assert_eq!(at(frame.to_px(0.5, 0.5)), rgb(red));
        assert_eq!(at(frame.to_px(3.0, 0.0)), rgb(green));
        assert_eq!(at(frame.to_px(3.0, 0.4)), rgb(green));
        assert_eq!(at(frame.to_px(1.5, 0.9)), rgb(blue));
        assert_eq!(count(&pixels, blue), 1);
        assert_eq!(count(&pixels, grey), 0);
        assert_eq!(at(frame.to_px(1.0, -0.5)), rgb(WHITE));
        assert_eq!(at(frame.to_px(1.5, 0.0)), rgb(WHITE));
        // The large discs are outlined (darker than their fill at the rim); the small one at
        // 35.6 · 0.5 = 17 pixels too.
        let (cx, cy) = frame.to_px(0.0, 0.0);
        let rim = at((cx, cy - 35));
        assert!(rim != rgb(red) && rim.iter().all(|&c| c < 200), "{rim:?}");
        // The scale bar: 1 unit (the target is a fifth of the width, 40 / 35.6 = 1.125 units),
        // 35 pixels, black, ending 20 pixels from the right, 20 from the bottom, and its
        // length written above its start.
        assert_eq!(scale_bar(0.2 * 200.0 / frame.scale), 1.0);
        let black: Vec<i32> = (0..200).filter(|&x| at((x, 180)) == rgb(BLACK)).collect();
        assert_eq!(black, (145..180).collect::<Vec<_>>());
        assert!(dark_in(140..160, 158..178) > 5);
        // Text: the title in the top margin, the caption at the bottom left.
        assert!(dark_in(0..100, 0..35) > 20);
        assert!(dark_in(0..100, 170..200) > 20);
    }

    #[test]
    fn a_disc_of_a_pixel_is_drawn_as_a_disc_and_one_under_it_as_a_pixel() {
        // 64 pixels a unit (the height limits: (208 − 80) / 2), so a radius of 1/64 is one
        // pixel exactly.
        let (red, green, blue) = (
            RGBColor(200, 0, 0),
            RGBColor(0, 200, 0),
            RGBColor(0, 0, 200),
        );
        let discs = [
            disc(0.0, 0.0, 1.0, red),
            disc(0.5, 0.5, 1.0 / 64.0, green),
            disc(-0.5, -0.5, 0.99 / 64.0, blue),
        ];
        let size = (400, 208);
        assert_eq!(DiscFrame::fit(&discs, size).scale, 64.0);
        let pixels = drawn(size, |area| draw_discs(area, "", "", &discs));
        assert!(count(&pixels, green) > 1, "{}", count(&pixels, green));
        assert_eq!(count(&pixels, blue), 1);
    }

    #[test]
    fn a_panel_draws_each_curve_in_its_colour_and_a_legend_for_the_labelled() {
        // The points stay in the lower right, away from the legend at the upper left.
        let panel = |labels: [&str; 3]| Panel {
            title: "t".into(),
            curves: vec![
                Curve::new(
                    labels[0],
                    vec![(5.0, 0.0), (10.0, 2.0)],
                    PALETTE[2],
                    Mark::Line,
                ),
                Curve::new(
                    labels[1],
                    vec![(6.0, 1.0), (8.0, 1.0), (10.0, 10.0)],
                    PALETTE[3],
                    Mark::Circles,
                ),
                Curve::new(
                    labels[2],
                    vec![(7.0, 0.5), (9.0, 0.5)],
                    PALETTE[4],
                    Mark::Squares,
                ),
            ],
            legend: Legend::UpperLeft,
            ..Panel::default()
        };
        let size = (400, 300);
        let counts = |labels| {
            let pixels = drawn(size, |area| draw_panel(area, &panel(labels)));
            [2, 3, 4].map(|k| count(&pixels, PALETTE[k]))
        };
        let none = counts(["", "", ""]);
        assert!(none.iter().all(|&n| n > 0), "{none:?}");
        // Two filled 6 × 6 squares.
        assert_eq!(none[2], 2 * 36, "{none:?}");
        // A label adds the curve's swatch to the legend, and only its own.
        let line = counts(["line", "", ""]);
        assert!(
            line[0] > none[0] && line[1..] == none[1..],
            "{none:?} {line:?}"
        );
        let circles = counts(["", "circles", ""]);
        assert!(circles[1] > none[1], "{none:?} {circles:?}");
        assert!(
            circles[0] == none[0] && circles[2] == none[2],
            "{circles:?}"
        );
        let all = counts(["line", "circles", "squares"]);
        assert!(
            all.iter().zip(&none).all(|(a, n)| a > n),
            "{none:?} {all:?}"
        );
        // The swatches: a line 20 pixels long for a line, a disc 9 across at its middle for
        // markers, one above the other. The bounds of the pixels each label added:
        let bare = drawn(size, |area| draw_panel(area, &panel(["", "", ""])));
        let labelled = drawn(size, |area| {
            draw_panel(area, &panel(["line", "circles", "squares"]))
        });
        let swatch = |c: RGBColor| {
            let (mut x0, mut x1, mut y0, mut y1) = (i32::MAX, i32::MIN, i32::MAX, i32::MIN);
            for (i, (p, q)) in labelled
                .chunks_exact(3)
                .zip(bare.chunks_exact(3))
                .enumerate()
            {
                if p == rgb(c) && q != rgb(c) {
                    let (x, y) = ((i % size.0 as usize) as i32, (i / size.0 as usize) as i32);
                    (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
                }
            }
            (x0, x1, y0, y1)
        };
        let line = swatch(PALETTE[2]);
        let circles = swatch(PALETTE[3]);
        let squares = swatch(PALETTE[4]);
        assert!(line.1 - line.0 >= 19 && line.3 - line.2 <= 2, "{line:?}");
        for disc in [circles, squares] {
            let (w, h) = (disc.1 - disc.0, disc.3 - disc.2);
            assert!((7..=9).contains(&w) && (7..=9).contains(&h), "{disc:?}");
            let middle = (disc.0 + disc.1) / 2;
            assert!(
                (middle - (line.0 + line.1) / 2).abs() <= 1,
                "{line:?} {disc:?}"
            );
        }
        assert!(
            line.3 < circles.2 && circles.3 < squares.2,
            "{line:?} {circles:?} {squares:?}"
        );
    }

    #[test]
    fn a_picture_is_written_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        save_panels(
            &path,
            (300, 100),
            (1, 2),
            &[
                Panel {
                    curves: vec![Curve::new(
                        "",
                        vec![(0.0, 0.0), (1.0, 1.0)],
                        PALETTE[5],
                        Mark::Line,
                    )],
                    ..Panel::default()
                },
                Panel {
                    curves: vec![Curve::new(
                        "",
                        vec![(0.0, 1.0), (1.0, 0.0)],
                        PALETTE[6],
                        Mark::Line,
                    )],
                    ..Panel::default()
                },
            ],
        )
        .unwrap();
        let (size, pixels) = decode_png(&path);
        assert_eq!(size, (300, 100));
        // Each panel in its half of the grid.
        let columns = |c: RGBColor| {
            let xs: Vec<usize> = pixels
                .chunks_exact(3)
                .enumerate()
                .filter(|(_, p)| *p == rgb(c))
                .map(|(i, _)| i % 300)
                .collect();
            (xs.iter().min().copied(), xs.iter().max().copied())
        };
        let (lo, hi) = columns(PALETTE[5]);
        assert!(lo.is_some() && hi < Some(150), "{lo:?} {hi:?}");
        let (lo, hi) = columns(PALETTE[6]);
        assert!(lo >= Some(150), "{lo:?} {hi:?}");
        let before = std::fs::read(&path).unwrap();
        // A drawing that fails writes nothing, names the file and keeps an earlier picture.
        for target in [path.clone(), dir.path().join("new.png")] {
            let e = save_png(&target, (10, 10), |_| Err("no ink".into())).unwrap_err();
            assert!(
                matches!(&e, crate::CliError::Io(m)
                if m.contains(&target.display().to_string()) && m.contains("no ink")),
                "{e}"
            );
        }
        assert_eq!(std::fs::read(&path).unwrap(), before);
        assert!(!dir.path().join("new.png").exists());
        // A disc picture is 900 pixels square.
        let discs = dir.path().join("d.png");
        save_discs(&discs, "t", "c", &[disc(0.0, 0.0, 1.0, PALETTE[7])]).unwrap();
        let (size, pixels) = decode_png(&discs);
        assert_eq!(size, (900, 900));
        assert!(count(&pixels, PALETTE[7]) > 100_000);
    }

    #[test]
    fn generations_are_coloured_by_palette_and_by_gradient() {
        assert_eq!(generation_color(0), PALETTE[0]);
        assert_eq!(generation_color(9), PALETTE[1]);
        assert_eq!(generation_color(15), PALETTE[7]);
        let viridis = |h: f64| ViridisRGB::get_color(h);
        assert_eq!(generation_gradient(0, 0), viridis(0.0));
        assert_eq!(generation_gradient(3, 0), viridis(0.0));
        assert_eq!(generation_gradient(0, 10), viridis(0.0));
        assert_eq!(generation_gradient(5, 10), viridis(0.5));
        assert_eq!(generation_gradient(10, 10), viridis(1.0));
        assert_eq!(generation_gradient(20, 10), viridis(1.0));
        assert_ne!(viridis(0.0), viridis(1.0));
        assert_ne!(viridis(0.5), viridis(1.0));
    }
}
