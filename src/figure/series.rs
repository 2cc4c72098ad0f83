//! Drawing a panel's content: reference lines, then each series as lines or as markers with
//! error bars, each registering its legend entry.

use super::axes::display;
use super::clip::clipped_pieces;
use super::{err, Datum, Plot, PlotError, Rule, Series, Style, PALETTE};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// The chart a panel draws on: display coordinates on both axes.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The legend sample of a line: a short stroke.
fn line_sample(color: RGBColor, width: u32) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(width))
}

impl Plot {
    /// Draws the reference lines and the series, clipped to the box `bx` x `by` (display
    /// coordinates).
    pub(super) fn draw_series<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        bx: (f64, f64),
        by: (f64, f64),
    ) -> Result<(), PlotError> {
        for r in &self.vlines {
            let x = display(r.at, self.x_log);
            self.draw_rule(chart, r, vec![(x, by.0), (x, by.1)], (6, 4))?;
        }
        for r in &self.hlines {
            let y = display(r.at, self.y_log);
            self.draw_rule(chart, r, vec![(bx.0, y), (bx.1, y)], (2, 3))?;
        }
        for s in &self.series {
            let pts: Vec<(f64, f64)> = s
                .data
                .iter()
                .map(|d| (display(d.x, self.x_log), display(d.y, self.y_log)))
                .collect();
            self.draw_lines(chart, s, &pts, bx, by)?;
            if s.style == Style::Markers {
                self.draw_markers(chart, s, &pts, bx, by)?;
            }
        }
        Ok(())
    }

    /// A reference line from end to end of the panel, dashed as `(dash, gap)` pixels.
    fn draw_rule<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        rule: &Rule,
        ends: Vec<(f64, f64)>,
        (dash, gap): (u32, u32),
    ) -> Result<(), PlotError> {
        let shade = rule
            .color
            .map_or(RGBColor(90, 90, 90), |k| PALETTE[k % PALETTE.len()]);
        let series = chart
            .draw_series(DashedLineSeries::new(
                ends,
                dash,
                gap,
                shade.stroke_width(1),
            ))
            .map_err(err(&self.title))?;
        if !rule.label.is_empty() {
            series
                .label(rule.label.as_str())
                .legend(line_sample(shade, 1));
        }
        Ok(())
    }

    /// The line through a series' points (`pts`, display coordinates), in the pieces that
    /// fall inside the box; the legend entry goes with the first piece, unless markers carry it.
    fn draw_lines<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        s: &Series,
        pts: &[(f64, f64)],
        bx: (f64, f64),
        by: (f64, f64),
    ) -> Result<(), PlotError> {
        let e = err(&self.title);
        let color = PALETTE[s.color % PALETTE.len()];
        let width = match s.style {
            Style::Markers | Style::Trace => 1,
            _ => 2,
        };
        let mut labelled = false;
        for piece in clipped_pieces(pts, bx, by) {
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
                drawn.label(s.label.as_str()).legend(line_sample(color, 2));
            }
        }
        Ok(())
    }

    /// A series' markers (filled, or open where a point is hollow) with their error bars,
    /// both cut to the box.
    fn draw_markers<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        s: &Series,
        pts: &[(f64, f64)],
        bx: (f64, f64),
        by: (f64, f64),
    ) -> Result<(), PlotError> {
        let e = err(&self.title);
        let color = PALETTE[s.color % PALETTE.len()];
        let inside = |p: &(f64, f64)| {
            p.0.is_finite()
                && p.1.is_finite()
                && (bx.0..=bx.1).contains(&p.0)
                && (by.0..=by.1).contains(&p.1)
        };
        let bars: Vec<PathElement<(f64, f64)>> = s
            .data
            .iter()
            .filter_map(|d| self.error_bar(d, by, color))
            .collect();
        chart.draw_series(bars).map_err(&e)?;
        let marks: Vec<Circle<(f64, f64), i32>> = s
            .data
            .iter()
            .zip(pts)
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
        Ok(())
    }

    /// The error bar of a point, cut to the panel's y range `by`; none for a point without
    /// error, or whose bar falls outside.
    fn error_bar(
        &self,
        d: &Datum,
        by: (f64, f64),
        color: RGBColor,
    ) -> Option<PathElement<(f64, f64)>> {
        if !(d.error.is_finite() && d.error > 0.0) {
            return None;
        }
        let x = display(d.x, self.x_log);
        let lo = display(d.y - d.error, self.y_log).max(by.0);
        let hi = display(d.y + d.error, self.y_log).min(by.1);
        let lo = if lo.is_finite() { lo } else { by.0 };
        (x.is_finite() && hi > lo)
            .then(|| PathElement::new(vec![(x, lo), (x, hi)], color.stroke_width(1)))
    }
}
