//! Drawing figures as SVG and PNG, pure Rust: panels of series (lines, markers, error bars,
//! hollow markers, dashed reference lines) on linear or log axes, with a legend.
//!
//! Text is laid out (and, in PNG, drawn) with a DejaVu Sans subset compiled into the binary
//! (`assets/fonts/`, Bitstream Vera licence, which allows redistribution), so no system font
//! or C library is involved. SVG files keep text as `<text>` elements, readable by tests.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The embedded font (DejaVu Sans: Latin, Greek, sub- and superscripts, math signs).
static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans-subset.ttf");

/// Registers the embedded font under the family names plotters asks for (once).
pub fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        for family in ["sans-serif", "serif", "monospace"] {
            for style in [FontStyle::Normal, FontStyle::Bold] {
                // The bytes are a valid font (checked by the tests); nothing to recover.
                let _ = plotters::style::register_font(family, style, FONT);
            }
        }
    });
}

/// Colors of successive series (colorblind-friendly, as matplotlib's tab10).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// One data point: position, error bar (NaN for none), and whether it is drawn hollow.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Datum {
    /// Abscissa.
    pub x: f64,
    /// Ordinate.
    pub y: f64,
    /// Half-height of the error bar; NaN or 0 for none.
    pub error: f64,
    /// Drawn as an open marker (e.g. a point not at steady state).
    pub hollow: bool,
}

impl Datum {
    /// A point without error bar.
    pub fn at(x: f64, y: f64) -> Datum {
        Datum {
            x,
            y,
            error: f64::NAN,
            hollow: false,
        }
    }
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// A line through the points.
    Line,
    /// A thin line (noisy time series, where thick joins would spike).
    Trace,
    /// A dashed line (fits, reference curves).
    Dashed,
    /// Markers (with error bars), joined by a thin line.
    Markers,
}

/// A labelled series.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// The points, in drawing order.
    pub data: Vec<Datum>,
    /// How it is drawn.
    pub style: Style,
    /// Index into [`PALETTE`].
    pub color: usize,
}

/// A vertical or horizontal reference line with its label.
#[derive(Clone, Debug)]
pub struct Rule {
    /// Position on its axis.
    pub at: f64,
    /// Legend text.
    pub label: String,
    /// Index into [`PALETTE`]; gray if none.
    pub color: Option<usize>,
}

impl Rule {
    /// A gray reference line.
    pub fn gray(at: f64, label: impl Into<String>) -> Rule {
        Rule {
            at,
            label: label.into(),
            color: None,
        }
    }
}

/// One panel.
#[derive(Clone, Debug, Default)]
pub struct Plot {
    /// Caption.
    pub title: String,
    /// x-axis label, with symbol and unit.
    pub x_label: String,
    /// y-axis label, with symbol and unit.
    pub y_label: String,
    /// Log x axis.
    pub x_log: bool,
    /// Log y axis.
    pub y_log: bool,
    /// The series.
    pub series: Vec<Series>,
    /// Vertical reference lines (dashed, gray).
    pub vlines: Vec<Rule>,
    /// Horizontal reference lines (dotted, gray).
    pub hlines: Vec<Rule>,
    /// y range to show instead of the data's (what falls outside is clipped).
    pub y_range: Option<(f64, f64)>,
}

fn err<E: std::fmt::Display>(what: &str) -> impl Fn(E) -> String + '_ {
    move |e| format!("cannot draw {what}: {e}")
}

/// Display coordinate of a value on a linear or log axis (NaN where a log axis has none).
fn display(v: f64, log: bool) -> f64 {
    if !log {
        v
    } else if v > 0.0 {
        v.log10()
    } else {
        f64::NAN
    }
}

fn undisplay(v: f64, log: bool) -> f64 {
    if log {
        10f64.powf(v)
    } else {
        v
    }
}

/// The padded range of finite display values, in display coordinates.
fn span(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return None;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.05
    };
    Some((lo - pad, hi + pad))
}

/// The part of the segment `a`-`b` inside the box (Liang-Barsky), in display coordinates.
fn clip(a: (f64, f64), b: (f64, f64), bx: (f64, f64), by: (f64, f64)) -> Option<[(f64, f64); 2]> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - bx.0),
        (dx, bx.1 - a.0),
        (-dy, a.1 - by.0),
        (dy, by.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some([
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ])
}

/// Pieces of a polyline inside the box, in display coordinates.
fn clipped_pieces(points: &[(f64, f64)], bx: (f64, f64), by: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
            if current.len() > 1 {
                pieces.push(std::mem::take(&mut current));
            }
            current.clear();
            continue;
        }
        match clip(a, b, bx, by) {
            Some([p, q]) => {
                if current.last() != Some(&p) {
                    if current.len() > 1 {
                        pieces.push(std::mem::take(&mut current));
                    }
                    current = vec![p];
                }
                current.push(q);
            }
            None => {
                if current.len() > 1 {
                    pieces.push(std::mem::take(&mut current));
                }
                current.clear();
            }
        }
    }
    if current.len() > 1 {
        pieces.push(current);
    }
    pieces
}

impl Plot {
    /// The shown ranges, in display coordinates.
    fn ranges(&self) -> Option<((f64, f64), (f64, f64))> {
        let xs = span(
            self.series
                .iter()
                .flat_map(|s| s.data.iter().map(|d| display(d.x, self.x_log)))
                .chain(self.vlines.iter().map(|r| display(r.at, self.x_log))),
        )?;
        let ys = match self.y_range {
            Some((a, b)) => (display(a, self.y_log), display(b, self.y_log)),
            None => span(
                self.series
                    .iter()
                    .flat_map(|s| {
                        s.data.iter().flat_map(|d| {
                            let e = if d.error.is_finite() { d.error } else { 0.0 };
                            [d.y - e, d.y + e].map(|v| display(v, self.y_log))
                        })
                    })
                    .chain(self.hlines.iter().map(|r| display(r.at, self.y_log))),
            )?,
        };
        (ys.0.is_finite() && ys.1.is_finite() && ys.1 > ys.0).then_some((xs, ys))
    }

    /// Draws the panel on `area` (nothing when it has no finite data).
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        register_fonts();
        let Some(((x0, x1), (y0, y1))) = self.ranges() else {
            return Ok(());
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, ("sans-serif", 17))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(62)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err(&self.title))?;
        let (xl, yl) = (self.x_log, self.y_log);
        let fx = move |v: &f64| tick(undisplay(*v, xl), xl, x1 - x0);
        let fy = move |v: &f64| tick(undisplay(*v, yl), yl, y1 - y0);
        chart
            .configure_mesh()
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(err(&self.title))?;
        self.draw_series(&mut chart, (x0, x1), (y0, y1))?;
        if self
            .series
            .iter()
            .any(|s| !s.label.is_empty() && !s.data.is_empty())
            || !self.vlines.is_empty()
            || !self.hlines.is_empty()
        {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.5))
                .label_font(("sans-serif", 13))
                .position(self.legend_corner((x0, x1), (y0, y1)))
                .draw()
                .map_err(err(&self.title))?;
        }
        Ok(())
    }

    /// The corner of the panel whose quarter holds the fewest data points: where the legend
    /// hides the least.
    fn legend_corner(&self, bx: (f64, f64), by: (f64, f64)) -> SeriesLabelPosition {
        let count = |right: bool, upper: bool| {
            self.series
                .iter()
                .flat_map(|s| s.data.iter())
                .filter(|d| {
                    let fx = (display(d.x, self.x_log) - bx.0) / (bx.1 - bx.0);
                    let fy = (display(d.y, self.y_log) - by.0) / (by.1 - by.0);
                    let in_x = if right { fx > 0.55 } else { fx < 0.45 };
                    let in_y = if upper { fy > 0.6 } else { fy < 0.4 };
                    in_x && in_y
                })
                .count()
        };
        [
            (SeriesLabelPosition::UpperRight, count(true, true)),
            (SeriesLabelPosition::UpperLeft, count(false, true)),
            (SeriesLabelPosition::LowerRight, count(true, false)),
            (SeriesLabelPosition::LowerLeft, count(false, false)),
        ]
        .into_iter()
        .min_by_key(|c| c.1)
        .map_or(SeriesLabelPosition::UpperRight, |c| c.0)
    }

    fn draw_series<DB: DrawingBackend>(
        &self,
        chart: &mut ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        bx: (f64, f64),
        by: (f64, f64),
    ) -> Result<(), String> {
        let e = err(&self.title);
        let (xl, yl) = (self.x_log, self.y_log);
        let gray = RGBColor(90, 90, 90);
        let shade = |r: &Rule| r.color.map_or(gray, |k| PALETTE[k % PALETTE.len()]);
        for r in &self.vlines {
            let gray = shade(r);
            let x = display(r.at, xl);
            let series = chart
                .draw_series(DashedLineSeries::new(
                    vec![(x, by.0), (x, by.1)],
                    6,
                    4,
                    gray.stroke_width(1),
                ))
                .map_err(&e)?;
            if !r.label.is_empty() {
                series.label(r.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], gray.stroke_width(1))
                });
            }
        }
        for r in &self.hlines {
            let gray = shade(r);
            let y = display(r.at, yl);
            let series = chart
                .draw_series(DashedLineSeries::new(
                    vec![(bx.0, y), (bx.1, y)],
                    2,
                    3,
                    gray.stroke_width(1),
                ))
                .map_err(&e)?;
            if !r.label.is_empty() {
                series.label(r.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], gray.stroke_width(1))
                });
            }
        }
        for s in &self.series {
            let color = PALETTE[s.color % PALETTE.len()];
            let pts: Vec<(f64, f64)> = s
                .data
                .iter()
                .map(|d| (display(d.x, xl), display(d.y, yl)))
                .collect();
            let pieces = clipped_pieces(&pts, bx, by);
            let width = match s.style {
                Style::Markers | Style::Trace => 1,
                _ => 2,
            };
            let mut labelled = false;
            for piece in pieces {
                let drawn = if s.style == Style::Dashed {
                    chart.draw_series(DashedLineSeries::new(
                        piece,
                        7,
                        4,
                        color.stroke_width(width),
                    ))
                } else {
                    chart.draw_series(LineSeries::new(piece, color.stroke_width(width)))
                }
                .map_err(&e)?;
                if !labelled && !s.label.is_empty() && s.style != Style::Markers {
                    labelled = true;
                    drawn.label(s.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
                }
            }
            if s.style == Style::Markers {
                let inside = |p: &(f64, f64)| {
                    p.0.is_finite()
                        && p.1.is_finite()
                        && (bx.0..=bx.1).contains(&p.0)
                        && (by.0..=by.1).contains(&p.1)
                };
                let bars: Vec<PathElement<(f64, f64)>> = s
                    .data
                    .iter()
                    .filter(|d| d.error.is_finite() && d.error > 0.0)
                    .filter_map(|d| {
                        let x = display(d.x, xl);
                        let lo = display(d.y - d.error, yl).max(by.0);
                        let hi = display(d.y + d.error, yl).min(by.1);
                        let lo = if lo.is_finite() { lo } else { by.0 };
                        (x.is_finite() && hi > lo).then(|| {
                            PathElement::new(vec![(x, lo), (x, hi)], color.stroke_width(1))
                        })
                    })
                    .collect();
                chart.draw_series(bars).map_err(&e)?;
                let marks: Vec<Circle<(f64, f64), i32>> = s
                    .data
                    .iter()
                    .zip(&pts)
                    .filter(|(_, p)| inside(p))
                    .map(|(d, p)| {
                        let style = if d.hollow {
                            color.stroke_width(2)
                        } else {
                            color.filled()
                        };
                        Circle::new(*p, 4, style)
                    })
                    .collect();
                let drawn = chart.draw_series(marks).map_err(&e)?;
                if !s.label.is_empty() {
                    drawn
                        .label(s.label.as_str())
                        .legend(move |(x, y)| Circle::new((x + 9, y), 4, color.filled()));
                }
            }
        }
        Ok(())
    }
}

/// A tick label: plain numbers on linear axes, powers of ten on log axes; `span` (the
/// axis length in display units) turns rounding noise around zero into 0.
fn tick(v: f64, log: bool, span: f64) -> String {
    let v = if !log && v.abs() < 1e-9 * span {
        0.0
    } else {
        v
    };
    if log {
        let e = v.log10();
        if (1e-3..1e4).contains(&v) {
            // Two significant digits: 0.1, 0.13, 0.16, 0.2, ...
            let digits = (1 - e.floor() as i32).max(0) as usize;
            let s = format!("{v:.digits$}");
            return if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                s
            };
        }
        if (e - e.round()).abs() < 1e-6 {
            return format!("1e{}", e.round() as i64);
        }
        return format!("{:.1e}", v);
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.to_string()
        }
    }
}

/// Writes `plots` laid out in `grid` (rows, columns) as `<stem>.svg` and `<stem>.png`, each
/// panel `panel` pixels; returns both paths.
pub fn save(
    stem: &Path,
    grid: (usize, usize),
    panel: (u32, u32),
    plots: &[Plot],
) -> Result<Vec<PathBuf>, String> {
    register_fonts();
    let size = (panel.0 * grid.1 as u32, panel.1 * grid.0 as u32);
    let svg = stem.with_extension("svg");
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw_all(&root, grid, plots)?;
        root.present()
            .map_err(|e| format!("cannot write {}: {e}", svg.display()))?;
    }
    let png = stem.with_extension("png");
    let mut buffer = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
        draw_all(&root, grid, plots)?;
        root.present()
            .map_err(|e| format!("cannot draw {}: {e}", png.display()))?;
    }
    write_png(&png, size, &buffer)?;
    Ok(vec![svg, png])
}

fn draw_all<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    grid: (usize, usize),
    plots: &[Plot],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let areas = root.split_evenly(grid);
    for (area, plot) in areas.iter().zip(plots) {
        plot.draw(area)?;
    }
    Ok(())
}

/// Encodes an RGB buffer as PNG.
fn write_png(path: &Path, size: (u32, u32), rgb: &[u8]) -> Result<(), String> {
    let fail = |e: &dyn std::fmt::Display| format!("cannot write {}: {e}", path.display());
    let file = std::fs::File::create(path).map_err(|e| fail(&e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), size.0, size.1);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| fail(&e))?;
    w.write_image_data(rgb).map_err(|e| fail(&e))?;
    w.finish().map_err(|e| fail(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_are_clipped_to_the_box() {
        let b = ((0.0, 1.0), (0.0, 1.0));
        assert_eq!(
            clip((-1.0, 0.5), (2.0, 0.5), b.0, b.1),
            Some([(0.0, 0.5), (1.0, 0.5)])
        );
        assert_eq!(clip((0.0, 2.0), (1.0, 3.0), b.0, b.1), None);
        let pieces = clipped_pieces(&[(0.1, 0.5), (0.2, 5.0), (0.3, 0.5)], b.0, b.1);
        assert_eq!(pieces.len(), 2, "{pieces:?}");
    }

    #[test]
    fn ticks_read_well() {
        assert_eq!(tick(0.5, false, 1.0), "0.5");
        assert_eq!(tick(0.8433, false, 1.0), "0.8433");
        assert_eq!(tick(1e-5, true, 1.0), "1e-5");
        assert_eq!(tick(0.1258925, true, 1.0), "0.13");
        assert_eq!(tick(1.0, true, 1.0), "1");
        assert_eq!(tick(2.5e-5, true, 1.0), "2.5e-5");
        assert_eq!(tick(2.0e-7, false, 1e-6), "2.0e-7");
        assert_eq!(tick(-2.8e-17, false, 1.0), "0");
    }

    #[test]
    fn the_embedded_font_is_usable() {
        assert!(ab_glyph_ok(), "the embedded font does not parse");
    }

    fn ab_glyph_ok() -> bool {
        plotters::style::register_font("test-font", FontStyle::Normal, FONT).is_ok()
    }
}
