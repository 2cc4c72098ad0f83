//! The legend: whether a panel has one, and the corner where it hides the least data.

use super::axes::display;
use super::{err, Plot, PlotError};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

impl Plot {
    /// Whether anything in the panel carries a label.
    pub(super) fn has_legend(&self) -> bool {
        self.series
            .iter()
            .any(|s| !s.label.is_empty() && !s.data.is_empty())
            || !self.vlines.is_empty()
            || !self.hlines.is_empty()
    }

    /// Draws the legend of the labelled series and rules, in the emptiest corner.
    pub(super) fn draw_legend<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        bx: (f64, f64),
        by: (f64, f64),
    ) -> Result<(), PlotError> {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.5))
            .label_font(("sans-serif", 13))
            .position(self.legend_corner(bx, by))
            .draw()
            .map_err(err(&self.title))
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
}
