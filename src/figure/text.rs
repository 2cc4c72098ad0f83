//! Text in bitmap figures, laid out glyph by glyph at the exact pen position.
//!
//! plotters' own layout (its `ab_glyph` font backend) draws each glyph at its pen position
//! truncated to a whole pixel and without the glyph's left side bearing, so letters with a
//! wide bearing (`i`, `n`, `r`) move left and the gap after them opens: "averagin g". The
//! [`Kerned`] backend wraps a bitmap backend and draws text itself: each glyph outlined at
//! its fractional pen position (kerning included), its pixels where the outline falls.
//! Everything else, including where a text is anchored and how large it is estimated to be,
//! is left to the wrapped backend and to plotters, so only the letters inside a text move.

use super::FONT;
use ab_glyph::{point, Font, FontRef, OutlinedGlyph, ScaleFont};
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};

/// The embedded font, parsed once.
fn font() -> &'static FontRef<'static> {
    static PARSED: std::sync::OnceLock<FontRef<'static>> = std::sync::OnceLock::new();
    // The bytes are a valid font (checked by the tests); nothing to recover.
    PARSED.get_or_init(|| FontRef::try_from_slice(FONT).expect("the embedded font parses"))
}

/// The glyphs of `text` set in the embedded font at `size` pixels, each outlined at its pen
/// position (kerning included), with the pixel its bitmap starts at: the pen starts at x = 0
/// and, as plotters places text, the baseline is at y = size / 2 (rounded as plotters rounds
/// it, so that text keeps its height).
fn placed(text: &str, size: f64) -> Vec<((i32, i32), OutlinedGlyph)> {
    let font = font().as_scaled(size as f32);
    let mut glyphs = Vec::new();
    let mut pen = 0f32;
    let mut previous = None;
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = previous {
            pen += font.kern(p, id);
        }
        previous = Some(id);
        let glyph = id.with_scale_and_position(font.scale(), point(pen, 0.0));
        if let Some(outline) = font.outline_glyph(glyph) {
            // The bounds hold the glyph's position: its bearing and the pen's fraction.
            let bounds = outline.px_bounds();
            let start = (
                bounds.min.x as i32,
                ((size as f32) / 2.0 + bounds.min.y) as i32,
            );
            glyphs.push((start, outline));
        }
        pen += font.h_advance(id);
    }
    glyphs
}

/// Calls `pixel(x, y, coverage)` for every pixel of `text` set as [`placed`] sets it.
pub fn rasterize(text: &str, size: f64, mut pixel: impl FnMut(i32, i32, f32)) {
    for ((x0, y0), outline) in placed(text, size) {
        outline.draw(|x, y, coverage| pixel(x0 + x as i32, y0 + y as i32, coverage));
    }
}

/// A drawing backend whose text is laid out by [`rasterize`]; everything else is the
/// wrapped backend's.
pub struct Kerned<B>(pub B);

impl<B: DrawingBackend> DrawingBackend for Kerned<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.fill_polygon(vert, style)
    }

    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        self.0.estimate_text_size(text, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.blit_bitmap(pos, size, src)
    }

    /// plotters' own `draw_text` (anchor, rotation, clipping to the canvas) with the glyphs
    /// of [`rasterize`].
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let ((min_x, min_y), (max_x, max_y)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (width, height) = (max_x - min_x, max_y - min_y);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let transform = style.transform();
        let (w, h) = self.get_size();
        let mut result = Ok(());
        rasterize(text, style.size(), |x, y, coverage| {
            let (x, y) = transform.transform(x + dx - min_x, y + dy - min_y);
            let (x, y) = (pos.0 + x, pos.1 + y);
            if result.is_ok() && x >= 0 && x < w as i32 && y >= 0 && y < h as i32 {
                result = self.0.draw_pixel((x, y), color.mix(coverage as f64));
            }
        });
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_glyph_is_drawn_where_its_ink_is() {
        // A glyph's ink starts at its pen position (advances and kerning summed exactly) plus
        // its left side bearing. plotters' own layout truncates the pen and drops the bearing,
        // which puts `n` of "averaging" two pixels left of its place at 13 px.
        for size in [13.0, 15.0, 17.0] {
            let font = font().as_scaled(size as f32);
            let text = "averaging";
            let glyphs = placed(text, size);
            assert_eq!(glyphs.len(), text.len());
            let mut pen = 0f32;
            let mut previous = None;
            let mut last_start = i32::MIN;
            for (c, ((x0, _), _)) in text.chars().zip(&glyphs) {
                let id = font.glyph_id(c);
                pen += previous.map_or(0.0, |p| font.kern(p, id));
                previous = Some(id);
                let ink = pen + font.h_side_bearing(id);
                assert!(
                    (*x0 as f32 - ink).abs() < 1.0,
                    "size {size}: {c:?} drawn from {x0}, its ink starts at {ink}"
                );
                assert!(
                    *x0 > last_start,
                    "size {size}: {c:?} drawn before the glyph ahead of it"
                );
                last_start = *x0;
                pen += font.h_advance(id);
            }
        }
    }
}
