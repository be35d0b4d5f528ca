//! The PNG backend: plotters' bitmap backend with the text set by this
//! module (ab_glyph, the embedded font), everything else passed through.
//!
//! Why text is set here (seen in the figures and in plotters 0.3.7's
//! `src/style/font/ab_glyph.rs`): its ab_glyph text draws each glyph's
//! outline at the pen position without the glyph's left side bearing, so
//! the gaps before round letters shrink and spaces vanish ("Contact
//! pressure" came out as "Contactpressure" on the colour bar), and it puts
//! the baseline half a font size below the top of the text box, so
//! centred text sits high. Here a glyph goes where its bearing says, the
//! box is the font's ascent to descent with the baseline at the ascent, and
//! measuring uses the same metrics (advances and kerning) as drawing. The
//! SVG backend writes text as `<text>` elements and is used as it is.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use plotters::prelude::BitMapBackend;
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
    text_anchor::{HPos, VPos},
};

use super::{FONT_BYTES, FigureError};

/// Width (advances and kerning) and line height (ascent − descent) of `s`
/// at `px`, in pixels.
pub(super) fn measure(font: &FontRef<'_>, s: &str, px: f32) -> (f32, f32) {
    let sf = font.as_scaled(PxScale::from(px));
    let mut caret = 0.0f32;
    let mut prev = None;
    for ch in s.chars() {
        let id = sf.glyph_id(ch);
        if let Some(p) = prev {
            caret += sf.kern(p, id);
        }
        caret += sf.h_advance(id);
        prev = Some(id);
    }
    (caret, (sf.ascent() - sf.descent()).ceil())
}

/// The embedded font.
pub(super) fn typeface() -> Result<FontRef<'static>, FigureError> {
    FontRef::try_from_slice(FONT_BYTES).map_err(|e| FigureError::Font(e.to_string()))
}

/// Coverage of `s` at `px` in a box from the left edge and the ascent
/// line: (width, height, alpha row-major).
fn coverage(font: &FontRef<'_>, s: &str, px: f32) -> (usize, usize, Vec<f32>) {
    let scale = PxScale::from(px);
    let sf = font.as_scaled(scale);
    let (w, h) = measure(font, s, px);
    let (w, h) = (w.ceil() as usize + 2, h as usize);
    let mut a = vec![0.0f32; w * h];
    let mut caret = 1.0f32;
    let mut prev = None;
    for ch in s.chars() {
        let id = sf.glyph_id(ch);
        if let Some(p) = prev {
            caret += sf.kern(p, id);
        }
        let glyph = id.with_scale_and_position(scale, point(caret, sf.ascent()));
        if let Some(outline) = font.outline_glyph(glyph) {
            let b = outline.px_bounds();
            outline.draw(|gx, gy, cov| {
                let x = b.min.x as i64 + gx as i64;
                let y = b.min.y as i64 + gy as i64;
                if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                    let i = y as usize * w + x as usize;
                    a[i] = (a[i] + cov).min(1.0);
                }
            });
        }
        caret += sf.h_advance(id);
        prev = Some(id);
    }
    (w, h, a)
}

/// Plotters' bitmap backend with this module's text.
pub(super) struct Png<'a> {
    inner: BitMapBackend<'a>,
    font: FontRef<'static>,
}

impl<'a> Png<'a> {
    /// A backend drawing into `px` (RGB, `w × h`).
    pub(super) fn new(px: &'a mut [u8], (w, h): (u32, u32)) -> Result<Self, FigureError> {
        Ok(Png {
            inner: BitMapBackend::with_buffer(px, (w, h)),
            font: typeface()?,
        })
    }
}

type Failed<B> = DrawingErrorKind<<B as DrawingBackend>::ErrorType>;

impl DrawingBackend for Png<'_> {
    type ErrorType = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), Failed<Self>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), Failed<Self>> {
        self.inner.present()
    }
    fn draw_pixel(&mut self, p: BackendCoord, c: BackendColor) -> Result<(), Failed<Self>> {
        self.inner.draw_pixel(p, c)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), Failed<Self>> {
        self.inner.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), Failed<Self>> {
        self.inner.draw_rect(a, b, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), Failed<Self>> {
        self.inner.draw_path(path, style)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), Failed<Self>> {
        self.inner.draw_circle(c, r, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), Failed<Self>> {
        self.inner.fill_polygon(vert, style)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), Failed<Self>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> Result<(u32, u32), Failed<Self>> {
        let (w, h) = measure(&self.font, text, style.size() as f32);
        Ok((w.ceil() as u32, h as u32))
    }

    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Result<(), Failed<Self>> {
        let color = style.color();
        if text.is_empty() || color.alpha == 0.0 {
            return Ok(());
        }
        let (w, h, a) = coverage(&self.font, text, style.size() as f32);
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0,
            HPos::Center => -(w as i32) / 2,
            HPos::Right => -(w as i32),
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0,
            VPos::Center => -(h as i32) / 2,
            VPos::Bottom => -(h as i32),
        };
        let turn = style.transform();
        let (cw, ch) = self.get_size();
        for by in 0..h {
            for bx in 0..w {
                let cov = a[by * w + bx];
                if cov <= 0.0 {
                    continue;
                }
                let (x, y) = turn.transform(bx as i32 + dx, by as i32 + dy);
                let (x, y) = (pos.0 + x, pos.1 + y);
                if x >= 0 && y >= 0 && (x as u32) < cw && (y as u32) < ch {
                    let c = BackendColor {
                        alpha: color.alpha * cov as f64,
                        rgb: color.rgb,
                    };
                    self.inner.draw_pixel((x, y), c)?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gap a space leaves is the space's advance, whatever the letters
    /// around it: "t p" is wider than "tp" by at least most of a space.
    #[test]
    fn spaces_keep_their_width() {
        let font = typeface().unwrap();
        let ink = |s: &str| {
            let (w, h, a) = coverage(&font, s, 13.0);
            let cols: Vec<usize> = (0..w)
                .filter(|&x| (0..h).any(|y| a[y * w + x] > 0.3))
                .collect();
            cols.last().unwrap() - cols.first().unwrap()
        };
        let space = measure(&font, " ", 13.0).0;
        let gap = ink("t p") as f32 - ink("tp") as f32;
        assert!(gap > 0.8 * space, "gap {gap} px for a {space} px space");
    }
}
