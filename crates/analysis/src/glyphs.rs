//! Text in the PNGs with each glyph at its own left side bearing. plotters
//! 0.3.7's ab_glyph text drawing puts a glyph's ink at the pen position,
//! dropping the bearing, so a narrow glyph in a wide advance (the digit
//! "1" of the bundled Ubuntu face) leaves its whole margin on the right:
//! "(13)" read "(1 3)" (issue 17, "readable"). [`Glyphs`] wraps a backend
//! and draws text itself, as plotters' default `draw_text` does (the same
//! layout box, anchor and rotation) but with the glyphs where the font
//! puts them; everything else goes to the wrapped backend. The SVG needs
//! none of this: its text is laid out by whatever renders it.

use ab_glyph::{Font as _, FontRef, ScaleFont as _, point};
use plotters::prelude::DrawingBackend;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};

/// A drawing backend whose text is drawn glyph by glyph from `font`.
pub(crate) struct Glyphs<'f, DB> {
    /// The backend everything is drawn on.
    pub(crate) inner: DB,
    /// The face plotters was given for "sans-serif" (the bundled one).
    pub(crate) font: FontRef<'f>,
}

type Result<E> = std::result::Result<(), DrawingErrorKind<E>>;

impl<DB: DrawingBackend> DrawingBackend for Glyphs<'_, DB> {
    type ErrorType = DB::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<DB::ErrorType> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<DB::ErrorType> {
        self.inner.present()
    }

    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Result<DB::ErrorType> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<DB::ErrorType> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<DB::ErrorType> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<DB::ErrorType> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<DB::ErrorType> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<DB::ErrorType> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<DB::ErrorType> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<DB::ErrorType> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        // The box, anchor and transform exactly as plotters' own
        // `draw_text`, so the text sits where the charts expect it.
        let ((min_x, min_y), (max_x, max_y)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => min_x - max_x,
            HPos::Center => (min_x - max_x) / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => (min_y - max_y) / 2,
            VPos::Bottom => min_y - max_y,
        };
        let trans = style.transform();
        let (w, h) = self.get_size();
        let size = style.size() as f32;
        let font = self.font.as_scaled(size);
        let mut pen = 0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                pen += font.kern(p, id);
            }
            prev = Some(id);
            // plotters' baseline: half the size below the box's top.
            let glyph = id.with_scale_and_position(size, point(pen, size / 2.0));
            pen += font.h_advance(id);
            let Some(outline) = font.outline_glyph(glyph) else {
                continue;
            };
            let at = outline.px_bounds().min;
            let mut result = Ok(());
            outline.draw(|x, y, a| {
                if result.is_err() {
                    return;
                }
                let (x, y) = (at.x as i32 + x as i32, at.y as i32 + y as i32);
                let (x, y) = trans.transform(x + dx - min_x, y + dy - min_y);
                let (x, y) = (pos.0 + x, pos.1 + y);
                if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 {
                    result = self.inner.draw_pixel((x, y), color.mix(f64::from(a)));
                }
            });
            result?;
        }
        Ok(())
    }
}
