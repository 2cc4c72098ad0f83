//! Drawing figures as SVG and PNG, pure Rust: panels of series (lines, markers, error bars,
//! hollow markers, dashed reference lines) on linear or log axes, with a legend.
//!
//! Text is laid out (and, in PNG, drawn) with a DejaVu Sans subset compiled into the binary
//! (`assets/fonts/`, Bitstream Vera licence, which allows redistribution), so no system font
//! or C library is involved. SVG files keep text as `<text>` elements, readable by tests.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

pub use error::PlotError;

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

/// Turns a drawing error into a message naming the panel.
fn err<E: std::fmt::Display>(what: &str) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::draw(what, e)
}

mod axes;
mod clip;
mod error;
mod legend;
mod series;
mod text;

use axes::{tick, undisplay};

impl Plot {
    /// Draws the panel on `area` (nothing when it has no finite data).
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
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
        if self.has_legend() {
            self.draw_legend(&mut chart, (x0, x1), (y0, y1))?;
        }
        Ok(())
    }
}

/// Writes `plots` laid out in `grid` (rows, columns) as `<stem>.svg` and `<stem>.png`, each
/// panel `panel` pixels; returns both paths.
pub fn save(
    stem: &Path,
    grid: (usize, usize),
    panel: (u32, u32),
    plots: &[Plot],
) -> Result<Vec<PathBuf>, PlotError> {
    register_fonts();
    let size = (panel.0 * grid.1 as u32, panel.1 * grid.0 as u32);
    let svg = stem.with_extension("svg");
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw_all(&root, grid, plots)?;
        root.present().map_err(|e| PlotError::Svg {
            path: svg.clone(),
            message: e.to_string(),
        })?;
    }
    let png = stem.with_extension("png");
    let mut buffer = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        // Text laid out by `text::Kerned`: plotters' own bitmap text misplaces letters.
        let root = text::Kerned(BitMapBackend::with_buffer(&mut buffer, size)).into_drawing_area();
        draw_all(&root, grid, plots)?;
        root.present()
            .map_err(|e| PlotError::draw(png.display(), e))?;
    }
    write_png(&png, size, &buffer)?;
    Ok(vec![svg, png])
}

fn draw_all<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    grid: (usize, usize),
    plots: &[Plot],
) -> Result<(), PlotError> {
    root.fill(&WHITE)
        .map_err(|e| PlotError::draw("the background", e))?;
    let areas = root.split_evenly(grid);
    for (area, plot) in areas.iter().zip(plots) {
        plot.draw(area)?;
    }
    Ok(())
}

/// Encodes an RGB buffer as PNG.
fn write_png(path: &Path, size: (u32, u32), rgb: &[u8]) -> Result<(), PlotError> {
    let fail = |source| PlotError::Png {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(|e| PlotError::io("write", path, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), size.0, size.1);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(fail)?;
    w.write_image_data(rgb).map_err(fail)?;
    w.finish().map_err(fail)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_font_is_usable() {
        assert!(ab_glyph_ok(), "the embedded font does not parse");
    }

    fn ab_glyph_ok() -> bool {
        plotters::style::register_font("test-font", FontStyle::Normal, FONT).is_ok()
    }
}
