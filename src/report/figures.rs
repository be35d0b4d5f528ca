//! Figures: contact-pressure maps and grouped bar charts as PNG files.
//!
//! These draw the two kinds of picture that the published comparisons use
//! (Anderson et al. 2010: Fig. 3, pressure maps per model and activity;
//! Fig. 4, grouped bars of peak pressure and contact area) without any system
//! library: a small software rasteriser, the DejaVu Sans font embedded in the
//! binary (read with `ab_glyph`) and the pure-Rust `png` encoder. The output
//! is a function of the input only, so one figure gives byte-identical files
//! on every run, and every file is written atomically.
//!
//! Colour map: viridis (perceptually uniform, readable in grey scale and by
//! colour-blind readers) rather than the paper's jet-like blue-to-red scale.
//! Pressure at or below [`CONTACT_THRESHOLD`] of the scale maximum is drawn
//! light grey ([`NO_CONTACT`]), so the loaded surface outside the contact
//! patch stays visible.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use std::path::{Path, PathBuf};

/// DejaVu Sans (Bitstream Vera licence, see `assets/fonts/LICENSE`).
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// An 8-bit sRGB colour.
pub type Rgb = [u8; 3];

/// Colour of surface where the pressure is at or below the contact threshold.
pub const NO_CONTACT: Rgb = [214, 214, 214];

/// Pressures at or below this fraction of the colour-scale maximum count as
/// "no contact" and are drawn in [`NO_CONTACT`] grey.
pub const CONTACT_THRESHOLD: f64 = 0.005;

/// Largest picture side in pixels; larger layouts are refused.
const MAX_SIDE: usize = 16_000;

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// File system error while writing the picture.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The PNG encoder failed.
    #[error("PNG encoding failed: {0}")]
    Png(String),
    /// The embedded font could not be parsed.
    #[error("embedded font unreadable: {0}")]
    Font(String),
    /// The figure description is inconsistent (shapes, scale, size).
    #[error("invalid figure: {0}")]
    Invalid(String),
}

// ---------------------------------------------------------------- colour map

/// Viridis at nine evenly spaced stops (as in matplotlib / R `viridis(9)`),
/// interpolated linearly in sRGB.
const VIRIDIS: [Rgb; 9] = [
    [0x44, 0x01, 0x54],
    [0x47, 0x2d, 0x7b],
    [0x3b, 0x52, 0x8b],
    [0x2c, 0x72, 0x8e],
    [0x21, 0x90, 0x8c],
    [0x27, 0xad, 0x81],
    [0x5d, 0xc8, 0x63],
    [0xaa, 0xdc, 0x32],
    [0xfd, 0xe7, 0x25],
];

/// Viridis colour for `t` in [0, 1] (clamped; non-finite gives the low end).
pub fn viridis(t: f64) -> Rgb {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |k: usize| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * f).round() as u8;
    [mix(0), mix(1), mix(2)]
}

/// Colour of a pressure on a 0..`vmax` scale: [`NO_CONTACT`] grey at or
/// below the threshold (or for non-finite input), viridis above it. Shared by
/// the PNG maps and the Foxglove scene so both show the same colours.
pub fn pressure_color(value: f64, vmax: f64) -> Rgb {
    if !(value.is_finite() && vmax.is_finite() && vmax > 0.0) || value <= CONTACT_THRESHOLD * vmax {
        NO_CONTACT
    } else {
        viridis(value / vmax)
    }
}

// ---------------------------------------------------------------- figure data

/// One map panel: a 2-D triangulated surface with a value at each corner.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPanel {
    /// Small caption drawn under the map (may be empty).
    pub title: String,
    /// Triangles in the plane, in any consistent length unit (y up).
    pub triangles: Vec<[[f64; 2]; 3]>,
    /// Values at the three corners of each triangle, in the figure's unit;
    /// interpolated linearly over the triangle (Gouraud).
    pub values: Vec<[f64; 3]>,
}

impl MapPanel {
    /// The panel with every value multiplied by `factor` (e.g. 1e-6 to turn
    /// Pa into MPa before drawing with unit "MPa").
    pub fn scaled(mut self, factor: f64) -> Self {
        for v in &mut self.values {
            for x in v.iter_mut() {
                *x *= factor;
            }
        }
        self
    }
}

/// A grid of map panels sharing one colour scale (Anderson 2010, Fig. 3).
#[derive(Debug, Clone, PartialEq)]
pub struct MapFigure {
    /// Row titles (model variants: "SSM", "Model 1", ...).
    pub rows: Vec<String>,
    /// Column titles (activities: "walking", "stair_down", ...).
    pub cols: Vec<String>,
    /// `rows.len() * cols.len()` panels, row-major; `None` is drawn as a grey
    /// "not computed" box.
    pub panels: Vec<Option<MapPanel>>,
    /// Unit of the values, shown on the colour bar (e.g. "MPa").
    pub unit: String,
    /// Top of the colour scale; `None` takes the maximum over all panels.
    pub vmax: Option<f64>,
    /// Figure title (may be empty).
    pub title: String,
}

/// Grouped bar chart (Anderson 2010, Fig. 4): one group per activity, one
/// bar per model variant, optional published values as black markers.
#[derive(Debug, Clone, PartialEq)]
pub struct BarChart {
    /// Chart title (may be empty).
    pub title: String,
    /// Y-axis label with unit, e.g. "Peak pressure (MPa)".
    pub y_label: String,
    /// Group names along the x axis (activities).
    pub groups: Vec<String>,
    /// Series names in the legend (model variants).
    pub series: Vec<String>,
    /// `values[series][group]`; `None` is marked "n/c" (not computed).
    pub values: Vec<Vec<Option<f64>>>,
    /// Published values, same shape as `values`, drawn as black diamonds;
    /// may be empty when there is nothing to compare with.
    pub reference: Vec<Vec<Option<f64>>>,
}

// ---------------------------------------------------------------- projection

/// Lambert azimuthal equal-area projection of points on a roughly spherical
/// cup (an acetabulum, a femoral head), seen along `axis`.
///
/// `centre` is the sphere centre and `axis` points from it to the pole of the
/// cup (the dome); the viewer stands at the centre and looks along `axis`, at
/// the concave articular side. `reference` fixes the image x direction: its
/// part perpendicular to `axis` points right, and image y is `x × axis`
/// (up on the picture as that viewer sees it).
///
/// A point at distance `r` from the centre and angle `θ` from the pole maps
/// to radius `2 r sin(θ/2)` in the direction of its tangential component:
/// areas on the sphere are preserved, the pole maps to the origin and a
/// hemisphere to a disc of radius `√2 r`. Output is in the input's length
/// unit. Degenerate input is tolerated: a zero `axis` is taken as +z, a
/// `reference` parallel to `axis` is replaced by any perpendicular, a point
/// at the centre maps to the origin and the antipode to radius `2 r` on +x.
pub fn project_cup(
    points: &[[f64; 3]],
    centre: [f64; 3],
    axis: [f64; 3],
    reference: [f64; 3],
) -> Vec<[f64; 2]> {
    let a = normalize(axis).unwrap_or([0.0, 0.0, 1.0]);
    let ra = dot(reference, a);
    let e1 = normalize(sub(reference, scale3(a, ra)))
        .or_else(|| {
            // Any vector perpendicular to a: cross with the least aligned basis axis.
            let basis = if a[0].abs() <= a[1].abs() && a[0].abs() <= a[2].abs() {
                [1.0, 0.0, 0.0]
            } else if a[1].abs() <= a[2].abs() {
                [0.0, 1.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            };
            normalize(cross(a, basis))
        })
        .unwrap_or([1.0, 0.0, 0.0]);
    let e2 = cross(e1, a);
    points
        .iter()
        .map(|&p| {
            let d = sub(p, centre);
            let r = dot(d, d).sqrt();
            if !(r.is_finite() && r > 0.0) {
                return [0.0, 0.0];
            }
            let u = scale3(d, 1.0 / r);
            let c = dot(u, a).clamp(-1.0, 1.0);
            let (x, y) = (dot(u, e1), dot(u, e2));
            let t = (x * x + y * y).sqrt();
            // |projected| = 2 r sin(θ/2) = r sqrt(2 (1 - cos θ)).
            let rho = r * (2.0 * (1.0 - c)).max(0.0).sqrt();
            if t < 1e-15 {
                [if c < 0.0 { rho } else { 0.0 }, 0.0]
            } else {
                [rho * x / t, rho * y / t]
            }
        })
        .collect()
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale3(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn normalize(a: [f64; 3]) -> Option<[f64; 3]> {
    let n = dot(a, a).sqrt();
    (n.is_finite() && n > 1e-300).then(|| scale3(a, 1.0 / n))
}

/// A map panel for a rectangular sensor (a knee pressure film or sensel
/// array): `rows × cols` square sensels of side `pitch`, values row-major.
///
/// Sensel (i, j) covers x in `origin.x + [j, j+1]·pitch` and y in
/// `origin.y + [i, i+1]·pitch`, so row 0 is at the bottom of the picture, the
/// same layout as the Foxglove grid of [`crate::record::foxglove::grid`].
/// Each sensel is two triangles whose corners all carry the sensel value
/// (flat colour). Missing values (a `values` slice shorter than
/// `rows × cols`) are NaN and drawn as no contact; extra values are ignored.
pub fn grid_panel(
    title: &str,
    rows: usize,
    cols: usize,
    pitch: f64,
    values: &[f64],
    origin: [f64; 2],
) -> MapPanel {
    let n = rows.saturating_mul(cols);
    let mut triangles = Vec::with_capacity(2 * n);
    let mut vals = Vec::with_capacity(2 * n);
    for i in 0..rows {
        for j in 0..cols {
            let v = values.get(i * cols + j).copied().unwrap_or(f64::NAN);
            let x0 = origin[0] + j as f64 * pitch;
            let y0 = origin[1] + i as f64 * pitch;
            let (x1, y1) = (x0 + pitch, y0 + pitch);
            triangles.push([[x0, y0], [x1, y0], [x1, y1]]);
            triangles.push([[x0, y0], [x1, y1], [x0, y1]]);
            vals.push([v; 3]);
            vals.push([v; 3]);
        }
    }
    MapPanel {
        title: title.to_string(),
        triangles,
        values: vals,
    }
}

// ---------------------------------------------------------------- canvas

/// An RGB raster, origin top-left.
struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: usize, h: usize, bg: Rgb) -> Self {
        let mut px = Vec::with_capacity(w * h * 3);
        for _ in 0..w * h {
            px.extend_from_slice(&bg);
        }
        Canvas { w, h, px }
    }

    fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = (y as usize * self.w + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    fn blend(&mut self, x: i64, y: i64, c: Rgb, a: f32) {
        if a <= 0.0 || x < 0 || y < 0 || x as usize >= self.w || y as usize >= self.h {
            return;
        }
        let a = a.min(1.0);
        let i = (y as usize * self.w + x as usize) * 3;
        for (dst, &src) in self.px[i..i + 3].iter_mut().zip(&c) {
            let old = *dst as f32;
            *dst = (old + (src as f32 - old) * a).round() as u8;
        }
    }

    /// Fill the half-open pixel rectangle [x0, x1) × [y0, y1), clipped.
    fn fill_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        let (x0, x1) = (x0.max(0), x1.min(self.w as i64));
        let (y0, y1) = (y0.max(0), y1.min(self.h as i64));
        for y in y0..y1 {
            for x in x0..x1 {
                self.put(x, y, c);
            }
        }
    }

    /// A one-pixel outline just inside [x0, x1) × [y0, y1).
    fn stroke_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        self.fill_rect(x0, y0, x1, y0 + 1, c);
        self.fill_rect(x0, y1 - 1, x1, y1, c);
        self.fill_rect(x0, y0, x0 + 1, y1, c);
        self.fill_rect(x1 - 1, y0, x1, y1, c);
    }

    /// Fill a triangle (pixel coordinates), colouring each pixel centre by the
    /// linearly interpolated corner value. Pixels on shared edges are covered
    /// by both neighbours (same value there), so meshes have no gaps.
    fn fill_triangle(&mut self, p: [[f64; 2]; 3], v: [f64; 3], shade: &dyn Fn(f64) -> Rgb) {
        if p.iter().flatten().any(|c| !c.is_finite()) {
            return;
        }
        let area =
            (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
        if area.abs() < 1e-12 {
            return;
        }
        let xmin = p.iter().map(|q| q[0]).fold(f64::INFINITY, f64::min);
        let xmax = p.iter().map(|q| q[0]).fold(f64::NEG_INFINITY, f64::max);
        let ymin = p.iter().map(|q| q[1]).fold(f64::INFINITY, f64::min);
        let ymax = p.iter().map(|q| q[1]).fold(f64::NEG_INFINITY, f64::max);
        let x0 = (xmin - 0.5).ceil().max(0.0) as i64;
        let x1 = (xmax - 0.5).floor().min(self.w as f64 - 1.0) as i64;
        let y0 = (ymin - 0.5).ceil().max(0.0) as i64;
        let y1 = (ymax - 0.5).floor().min(self.h as f64 - 1.0) as i64;
        let edge = |a: [f64; 2], b: [f64; 2], x: f64, y: f64| {
            (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])
        };
        let eps = -1e-9 * area.abs();
        for y in y0..=y1 {
            let cy = y as f64 + 0.5;
            for x in x0..=x1 {
                let cx = x as f64 + 0.5;
                let w0 = edge(p[1], p[2], cx, cy) * area.signum();
                let w1 = edge(p[2], p[0], cx, cy) * area.signum();
                let w2 = edge(p[0], p[1], cx, cy) * area.signum();
                if w0 >= eps && w1 >= eps && w2 >= eps {
                    let s = area.abs();
                    let val = (w0 * v[0] + w1 * v[1] + w2 * v[2]) / s;
                    self.put(x, y, shade(val));
                }
            }
        }
    }

    /// An anti-aliased diamond of half-diagonal `r` centred at (cx, cy).
    fn fill_diamond(&mut self, cx: f64, cy: f64, r: f64, c: Rgb) {
        let x0 = (cx - r - 1.0).floor() as i64;
        let x1 = (cx + r + 1.0).ceil() as i64;
        let y0 = (cy - r - 1.0).floor() as i64;
        let y1 = (cy + r + 1.0).ceil() as i64;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let d = ((x as f64 + 0.5 - cx).abs() + (y as f64 + 0.5 - cy).abs() - r)
                    / std::f64::consts::SQRT_2;
                self.blend(x, y, c, (0.5 - d).clamp(0.0, 1.0) as f32);
            }
        }
    }

    /// Average `factor × factor` blocks of `self` into `dst` at (x, y).
    fn downsample_into(&self, dst: &mut Canvas, x: i64, y: i64, factor: usize) {
        let n = (factor * factor) as u32;
        for oy in 0..self.h / factor {
            for ox in 0..self.w / factor {
                let mut sum = [0u32; 3];
                for sy in 0..factor {
                    for sx in 0..factor {
                        let i = ((oy * factor + sy) * self.w + ox * factor + sx) * 3;
                        for (k, s) in sum.iter_mut().enumerate() {
                            *s += self.px[i + k] as u32;
                        }
                    }
                }
                let c = sum.map(|s| ((s + n / 2) / n) as u8);
                dst.put(x + ox as i64, y + oy as i64, c);
            }
        }
    }

    fn encode_png(&self) -> Result<Vec<u8>, FigureError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.w as u32, self.h as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::Balanced);
            let mut w = enc
                .write_header()
                .map_err(|e| FigureError::Png(e.to_string()))?;
            w.write_image_data(&self.px)
                .map_err(|e| FigureError::Png(e.to_string()))?;
            w.finish().map_err(|e| FigureError::Png(e.to_string()))?;
        }
        Ok(out)
    }
}

// ---------------------------------------------------------------- text

/// Where a text box sits relative to its anchor point.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Align {
    Start,
    Middle,
    End,
}

/// The embedded font, with measuring and drawing of single-line text.
struct Typeface {
    font: FontRef<'static>,
}

impl Typeface {
    fn load() -> Result<Self, FigureError> {
        FontRef::try_from_slice(FONT_BYTES)
            .map(|font| Typeface { font })
            .map_err(|e| FigureError::Font(e.to_string()))
    }

    /// Advance width of `s` at `size` px, including kerning.
    fn width(&self, s: &str, size: f32) -> f64 {
        let sf = self.font.as_scaled(PxScale::from(size));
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
        caret as f64
    }

    /// Line height (ascent - descent) at `size` px.
    fn height(&self, size: f32) -> f64 {
        let sf = self.font.as_scaled(PxScale::from(size));
        (sf.ascent() - sf.descent()).ceil() as f64
    }

    /// Coverage bitmap of `s`: (width, height, alpha row-major).
    fn raster(&self, s: &str, size: f32) -> (usize, usize, Vec<f32>) {
        let scale = PxScale::from(size);
        let sf = self.font.as_scaled(scale);
        let w = self.width(s, size).ceil() as usize + 2;
        let h = self.height(size) as usize;
        let mut a = vec![0.0f32; w * h];
        let mut caret = 1.0f32;
        let mut prev = None;
        for ch in s.chars() {
            let id = sf.glyph_id(ch);
            if let Some(p) = prev {
                caret += sf.kern(p, id);
            }
            let glyph = id.with_scale_and_position(scale, point(caret, sf.ascent()));
            if let Some(og) = self.font.outline_glyph(glyph) {
                let b = og.px_bounds();
                og.draw(|gx, gy, cov| {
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

    /// Draw `s` with its box aligned to (x, y); `vertical` turns it 90°
    /// counter-clockwise (reading upwards, for y-axis labels).
    #[allow(clippy::too_many_arguments)]
    fn draw(
        &self,
        c: &mut Canvas,
        s: &str,
        x: f64,
        y: f64,
        size: f32,
        color: Rgb,
        (ha, va): (Align, Align),
        vertical: bool,
    ) {
        if s.is_empty() {
            return;
        }
        let (w, h, a) = self.raster(s, size);
        let (bw, bh) = if vertical { (h, w) } else { (w, h) };
        let left = match ha {
            Align::Start => x,
            Align::Middle => x - bw as f64 / 2.0,
            Align::End => x - bw as f64,
        }
        .round() as i64;
        let top = match va {
            Align::Start => y,
            Align::Middle => y - bh as f64 / 2.0,
            Align::End => y - bh as f64,
        }
        .round() as i64;
        for by in 0..h {
            for bx in 0..w {
                let cov = a[by * w + bx];
                if cov > 0.0 {
                    let (px, py) = if vertical {
                        (left + by as i64, top + (w - 1 - bx) as i64)
                    } else {
                        (left + bx as i64, top + by as i64)
                    };
                    c.blend(px, py, color, cov);
                }
            }
        }
    }
}

// ---------------------------------------------------------------- numbers

/// A "nice" step (1, 2, 2.5 or 5 × 10^k) giving about `target` intervals
/// over `range`.
fn nice_step(range: f64, target: usize) -> f64 {
    let range = if range.is_finite() && range > 0.0 {
        range
    } else {
        1.0
    };
    let raw = range / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let nice = if norm <= 1.0 {
        1.0
    } else if norm <= 2.0 {
        2.0
    } else if norm <= 2.5 {
        2.5
    } else if norm <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// Decimals needed to print multiples of `step` exactly.
fn step_decimals(step: f64) -> usize {
    (0..=8)
        .find(|&d| {
            let s = step * 10f64.powi(d as i32);
            (s - s.round()).abs() < 1e-6 * s.abs().max(1.0)
        })
        .unwrap_or(8)
}

/// Tick label: fixed decimals, true minus sign, no "-0".
fn tick_label(v: f64, decimals: usize) -> String {
    let s = format!("{:.*}", decimals, v);
    let zero = s
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.');
    if zero {
        s.trim_start_matches('-').to_string()
    } else if let Some(rest) = s.strip_prefix('-') {
        format!("\u{2212}{rest}")
    } else {
        s
    }
}

// ---------------------------------------------------------------- writing

/// Write `bytes` to `path` atomically ([`crate::shared_fs::write_atomic`];
/// the file follows the umask).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FigureError> {
    crate::shared_fs::write_atomic(path, bytes).map_err(|source| FigureError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Horizontal centre of a title `title_w` pixels wide on a picture
/// `width` wide: `wanted` (the centre of the plot area), moved just enough
/// to keep 16 px of margin on both sides, so a title longer than the plot
/// area is never cut off (the picture is made at least `title_w + 32`
/// wide for it).
fn title_centre(wanted: usize, title_w: usize, width: usize) -> f64 {
    let half = title_w as f64 / 2.0;
    let lo = half + 16.0;
    let hi = (width as f64 - half - 16.0).max(lo);
    (wanted as f64).clamp(lo, hi)
}

fn check_size(w: usize, h: usize) -> Result<(), FigureError> {
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(FigureError::Invalid(format!(
            "picture would be {w}×{h} pixels (limit {MAX_SIDE} per side)"
        )));
    }
    Ok(())
}

// ---------------------------------------------------------------- maps

const INK: Rgb = [20, 20, 20];
const MUTED: Rgb = [110, 110, 110];
const FRAME: Rgb = [222, 222, 222];
const MISSING_FILL: Rgb = [236, 236, 236];
const WHITE: Rgb = [255, 255, 255];

const TITLE_PX: f32 = 22.0;
const HEADER_PX: f32 = 17.0;
const TICK_PX: f32 = 13.0;
const CAPTION_PX: f32 = 12.0;

/// Map cell side and gap between cells, pixels.
const CELL: usize = 230;
const GAP: usize = 10;
/// Supersampling factor for the map interiors (smooth outlines).
const SS: usize = 3;

/// Top of the colour scale for `fig`: the given `vmax`, or the largest finite
/// value over all panels (1 when there is none above zero).
fn map_scale(fig: &MapFigure) -> Result<f64, FigureError> {
    if let Some(v) = fig.vmax {
        if !(v.is_finite() && v > 0.0) {
            return Err(FigureError::Invalid(format!(
                "vmax must be positive and finite, got {v}"
            )));
        }
        return Ok(v);
    }
    let max = fig
        .panels
        .iter()
        .flatten()
        .flat_map(|p| p.values.iter().flatten())
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    Ok(if max > 0.0 { max } else { 1.0 })
}

fn check_map(fig: &MapFigure) -> Result<(), FigureError> {
    let want = fig.rows.len() * fig.cols.len();
    if fig.panels.len() != want {
        return Err(FigureError::Invalid(format!(
            "{} panels for {} rows × {} columns",
            fig.panels.len(),
            fig.rows.len(),
            fig.cols.len()
        )));
    }
    for (i, p) in fig.panels.iter().enumerate() {
        if let Some(p) = p
            && p.values.len() != p.triangles.len()
        {
            return Err(FigureError::Invalid(format!(
                "panel {i}: {} triangles but {} value triples",
                p.triangles.len(),
                p.values.len()
            )));
        }
    }
    Ok(())
}

/// Render a map figure to PNG bytes (see [`render_maps`]).
pub fn encode_maps(fig: &MapFigure) -> Result<Vec<u8>, FigureError> {
    check_map(fig)?;
    let vmax = map_scale(fig)?;
    let tf = Typeface::load()?;
    let (nr, nc) = (fig.rows.len(), fig.cols.len());

    let title_h = if fig.title.is_empty() {
        0
    } else {
        tf.height(TITLE_PX) as usize + 12
    };
    let header_h = tf.height(HEADER_PX) as usize;
    let row_w = fig
        .rows
        .iter()
        .map(|r| tf.width(r, HEADER_PX).ceil() as usize)
        .max()
        .unwrap_or(0);
    let captions = fig.panels.iter().flatten().any(|p| !p.title.is_empty());
    let caption_h = if captions {
        tf.height(CAPTION_PX) as usize + 4
    } else {
        0
    };
    let cell_h = CELL + caption_h;

    let left = 16 + if row_w > 0 { row_w + 14 } else { 0 };
    let top = 14 + title_h + header_h + 8;
    let grid_w = nc.max(1) * CELL + nc.saturating_sub(1) * GAP;
    let grid_h = nr.max(1) * cell_h + nr.saturating_sub(1) * GAP;

    // Colour bar geometry and labels.
    let step = nice_step(vmax, 5);
    let dec = step_decimals(step);
    let nticks = (vmax / step + 1e-9).floor() as usize;
    let ticks: Vec<f64> = (0..=nticks).map(|i| i as f64 * step).collect();
    let tick_w = ticks
        .iter()
        .map(|&t| tf.width(&tick_label(t, dec), TICK_PX).ceil() as usize)
        .chain(std::iter::once(
            tf.width(&tick_label(vmax, dec + 1), TICK_PX).ceil() as usize,
        ))
        .max()
        .unwrap_or(0);
    let nc_label = "no contact";
    let nc_w = tf.width(nc_label, CAPTION_PX).ceil() as usize;
    let bar_label = if fig.unit.is_empty() {
        "Contact pressure".to_string()
    } else {
        format!("Contact pressure ({})", fig.unit)
    };
    let bar_w = 22usize;
    let label_h = tf.height(TICK_PX) as usize;
    let right = 28 + bar_w + (8 + tick_w).max(nc_w.saturating_sub(bar_w) + 4) + 10 + label_h + 16;
    let bar_h = grid_h.clamp(120.min(grid_h), 460);

    let title_w = tf.width(&fig.title, TITLE_PX).ceil() as usize;
    let width = (left + grid_w + right).max(title_w + 32);
    let height = top + grid_h.max(bar_h + 40) + 16;
    check_size(width, height)?;
    let mut c = Canvas::new(width, height, WHITE);

    if !fig.title.is_empty() {
        tf.draw(
            &mut c,
            &fig.title,
            title_centre(left + grid_w / 2, title_w, width),
            14.0,
            TITLE_PX,
            INK,
            (Align::Middle, Align::Start),
            false,
        );
    }
    for (j, name) in fig.cols.iter().enumerate() {
        let cx = left + j * (CELL + GAP) + CELL / 2;
        tf.draw(
            &mut c,
            name,
            cx as f64,
            (top - 6) as f64,
            HEADER_PX,
            INK,
            (Align::Middle, Align::End),
            false,
        );
    }
    for (i, name) in fig.rows.iter().enumerate() {
        let cy = top + i * (cell_h + GAP) + CELL / 2;
        tf.draw(
            &mut c,
            name,
            (left - 14) as f64,
            cy as f64,
            HEADER_PX,
            INK,
            (Align::End, Align::Middle),
            false,
        );
    }

    if nr == 0 || nc == 0 {
        c.stroke_rect(
            left as i64,
            top as i64,
            (left + grid_w) as i64,
            (top + grid_h) as i64,
            FRAME,
        );
        tf.draw(
            &mut c,
            "no panels",
            (left + grid_w / 2) as f64,
            (top + grid_h / 2) as f64,
            HEADER_PX,
            MUTED,
            (Align::Middle, Align::Middle),
            false,
        );
    }

    let shade = |v: f64| pressure_color(v, vmax);
    for i in 0..nr {
        for j in 0..nc {
            let x0 = left + j * (CELL + GAP);
            let y0 = top + i * (cell_h + GAP);
            draw_panel(
                &mut c,
                &tf,
                fig.panels[i * nc + j].as_ref(),
                x0,
                y0,
                &shade,
                caption_h,
            );
        }
    }

    // Colour bar: gradient, ticks, "no contact" swatch, rotated label.
    let bx = (left + grid_w + 28) as i64;
    let by = (top + (grid_h.saturating_sub(bar_h + 40)) / 2) as i64;
    let bh = bar_h as i64;
    for y in 0..bh {
        let v = vmax * (1.0 - (y as f64 + 0.5) / bh as f64);
        c.fill_rect(bx, by + y, bx + bar_w as i64, by + y + 1, viridis(v / vmax));
    }
    c.stroke_rect(bx - 1, by - 1, bx + bar_w as i64 + 1, by + bh + 1, INK);
    let ypos = |v: f64| by as f64 + bh as f64 * (1.0 - v / vmax);
    let tx = bx + bar_w as i64;
    for &t in &ticks {
        let y = ypos(t).round().min((by + bh) as f64) as i64;
        c.fill_rect(tx, y, tx + 5, y + 1, INK);
        tf.draw(
            &mut c,
            &tick_label(t, dec),
            (tx + 8) as f64,
            y as f64,
            TICK_PX,
            INK,
            (Align::Start, Align::Middle),
            false,
        );
    }
    // Label the exact top of the scale when it is not a tick and has room.
    if let Some(&last) = ticks.last()
        && ypos(last) - ypos(vmax) >= 16.0
    {
        let y = by;
        c.fill_rect(tx, y, tx + 5, y + 1, INK);
        tf.draw(
            &mut c,
            &tick_label(vmax, dec + 1),
            (tx + 8) as f64,
            y as f64,
            TICK_PX,
            INK,
            (Align::Start, Align::Middle),
            false,
        );
    }
    let sy = by + bh + 14;
    c.fill_rect(bx, sy, bx + bar_w as i64, sy + 14, NO_CONTACT);
    c.stroke_rect(bx - 1, sy - 1, bx + bar_w as i64 + 1, sy + 15, INK);
    tf.draw(
        &mut c,
        nc_label,
        bx as f64,
        (sy + 18) as f64,
        CAPTION_PX,
        INK,
        (Align::Start, Align::Start),
        false,
    );
    let lx = tx + 8 + tick_w as i64 + 10;
    tf.draw(
        &mut c,
        &bar_label,
        lx as f64,
        by as f64 + bh as f64 / 2.0,
        TICK_PX,
        INK,
        (Align::Start, Align::Middle),
        true,
    );
    c.encode_png()
}

/// Draw one cell at (x0, y0): the map fitted with equal aspect, or a grey
/// "not computed" box.
fn draw_panel(
    c: &mut Canvas,
    tf: &Typeface,
    panel: Option<&MapPanel>,
    x0: usize,
    y0: usize,
    shade: &dyn Fn(f64) -> Rgb,
    caption_h: usize,
) {
    let (x0i, y0i) = (x0 as i64, y0 as i64);
    let centre = ((x0 + CELL / 2) as f64, (y0 + CELL / 2) as f64);
    let Some(p) = panel else {
        c.fill_rect(x0i, y0i, x0i + CELL as i64, y0i + CELL as i64, MISSING_FILL);
        c.stroke_rect(x0i, y0i, x0i + CELL as i64, y0i + CELL as i64, FRAME);
        tf.draw(
            c,
            "not computed",
            centre.0,
            centre.1,
            HEADER_PX - 2.0,
            MUTED,
            (Align::Middle, Align::Middle),
            false,
        );
        return;
    };
    c.stroke_rect(x0i, y0i, x0i + CELL as i64, y0i + CELL as i64, FRAME);
    if caption_h > 0 {
        tf.draw(
            c,
            &p.title,
            centre.0,
            (y0 + CELL + 3) as f64,
            CAPTION_PX,
            MUTED,
            (Align::Middle, Align::Start),
            false,
        );
    }
    let pts = || {
        p.triangles
            .iter()
            .flatten()
            .filter(|q| q[0].is_finite() && q[1].is_finite())
    };
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for q in pts() {
        xmin = xmin.min(q[0]);
        xmax = xmax.max(q[0]);
        ymin = ymin.min(q[1]);
        ymax = ymax.max(q[1]);
    }
    if xmin > xmax {
        tf.draw(
            c,
            "no surface",
            centre.0,
            centre.1,
            HEADER_PX - 2.0,
            MUTED,
            (Align::Middle, Align::Middle),
            false,
        );
        return;
    }
    let pad = 10usize;
    let inner = CELL - 2 * pad;
    let span = (xmax - xmin).max(ymax - ymin);
    let s = if span > 0.0 {
        (inner * SS) as f64 / span
    } else {
        1.0
    };
    // Equal aspect: one scale for x and y, map centred in the cell.
    let ox = (inner * SS) as f64 / 2.0 - (xmin + xmax) / 2.0 * s;
    let oy = (inner * SS) as f64 / 2.0 + (ymin + ymax) / 2.0 * s;
    let mut off = Canvas::new(inner * SS, inner * SS, WHITE);
    for (t, v) in p.triangles.iter().zip(&p.values) {
        let tp = t.map(|q| [ox + q[0] * s, oy - q[1] * s]);
        off.fill_triangle(tp, *v, shade);
    }
    off.downsample_into(c, (x0 + pad) as i64, (y0 + pad) as i64, SS);
}

/// Draw a map figure (Anderson 2010, Fig. 3 style) and write it to `path` as
/// PNG, atomically. Errors on inconsistent shapes or a bad `vmax`; a figure
/// with no rows or columns still gives a valid picture.
pub fn render_maps(fig: &MapFigure, path: &Path) -> Result<(), FigureError> {
    let bytes = encode_maps(fig)?;
    write_atomic(path, &bytes)
}

// ---------------------------------------------------------------- bars

/// Series colours: Okabe–Ito (colour-blind safe) without black, which is
/// kept for the published-value markers; then a neutral grey.
const PALETTE: [Rgb; 8] = [
    [0xe6, 0x9f, 0x00],
    [0x56, 0xb4, 0xe9],
    [0x00, 0x9e, 0x73],
    [0xf0, 0xe4, 0x42],
    [0x00, 0x72, 0xb2],
    [0xd5, 0x5e, 0x00],
    [0xcc, 0x79, 0xa7],
    [0x99, 0x99, 0x99],
];

/// Colour of series `i` in bar charts.
fn series_color(i: usize) -> Rgb {
    PALETTE[i % PALETTE.len()]
}

fn check_bars(chart: &BarChart) -> Result<(), FigureError> {
    let shape_ok = |m: &Vec<Vec<Option<f64>>>| {
        m.len() == chart.series.len() && m.iter().all(|r| r.len() == chart.groups.len())
    };
    if !shape_ok(&chart.values) {
        return Err(FigureError::Invalid(format!(
            "values must be [{} series][{} groups]",
            chart.series.len(),
            chart.groups.len()
        )));
    }
    if !chart.reference.is_empty() && !shape_ok(&chart.reference) {
        return Err(FigureError::Invalid(
            "reference must be empty or the same shape as values".into(),
        ));
    }
    Ok(())
}

/// Render a bar chart to PNG bytes (see [`render_bars`]).
pub fn encode_bars(chart: &BarChart) -> Result<Vec<u8>, FigureError> {
    check_bars(chart)?;
    let tf = Typeface::load()?;
    let (ns, ng) = (chart.series.len(), chart.groups.len());
    let finite = |m: &Vec<Vec<Option<f64>>>| -> Vec<f64> {
        m.iter()
            .flatten()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .collect()
    };
    let vals = finite(&chart.values);
    let refs = finite(&chart.reference);
    let lo = vals.iter().chain(&refs).copied().fold(0.0f64, f64::min);
    let mut hi = vals.iter().chain(&refs).copied().fold(0.0f64, f64::max);
    if hi - lo <= 0.0 {
        hi = lo + 1.0;
    }
    let step = nice_step(hi - lo, 5);
    let dec = step_decimals(step);
    let k0 = (lo / step + 1e-9).floor() as i64;
    let k1 = (hi / step - 1e-9).ceil() as i64;
    let (ymin, ymax) = (k0 as f64 * step, k1 as f64 * step);

    let title_h = if chart.title.is_empty() {
        0
    } else {
        tf.height(TITLE_PX) as usize + 14
    };
    let ylab_h = if chart.y_label.is_empty() {
        0
    } else {
        tf.height(HEADER_PX - 2.0) as usize + 10
    };
    let tick_w = (k0..=k1)
        .map(|k| tf.width(&tick_label(k as f64 * step, dec), TICK_PX).ceil() as usize)
        .max()
        .unwrap_or(0);
    let group_h = tf.height(HEADER_PX - 2.0) as usize;
    let has_ref = !refs.is_empty();
    let ref_label = "published value";
    let legend_w = chart
        .series
        .iter()
        .map(|s| tf.width(s, TICK_PX).ceil() as usize)
        .chain(has_ref.then(|| tf.width(ref_label, TICK_PX).ceil() as usize))
        .max()
        .unwrap_or(0);
    let legend_rows = ns + usize::from(has_ref);

    let left = 16 + ylab_h + tick_w + 6 + 5;
    let top = 16 + title_h;
    let slot = (ns.max(1) * 30 + 44).max(120);
    let plot_w = (ng.max(1) * slot).max(420);
    let plot_h = 380usize;
    let legend_x = left + plot_w + 24;
    let width = legend_x
        + if legend_rows > 0 {
            14 + 8 + legend_w + 16
        } else {
            0
        };
    let title_w = tf.width(&chart.title, TITLE_PX).ceil() as usize;
    let width = width.max(title_w + 32);
    let height = (top + plot_h + 8 + group_h + 18).max(top + legend_rows * 22 + 16);
    check_size(width, height)?;
    let mut c = Canvas::new(width, height, WHITE);

    let (pl, pt) = (left as i64, top as i64);
    let (pr, pb) = ((left + plot_w) as i64, (top + plot_h) as i64);
    let ypos = |v: f64| pt as f64 + plot_h as f64 * (ymax - v) / (ymax - ymin);

    if !chart.title.is_empty() {
        tf.draw(
            &mut c,
            &chart.title,
            title_centre(left + plot_w / 2, title_w, width),
            16.0,
            TITLE_PX,
            INK,
            (Align::Middle, Align::Start),
            false,
        );
    }
    // Grid lines and y ticks.
    for k in k0..=k1 {
        let v = k as f64 * step;
        let y = ypos(v).round() as i64;
        if k != k0 {
            c.fill_rect(pl + 1, y, pr, y + 1, [232, 232, 232]);
        }
        c.fill_rect(pl - 5, y, pl, y + 1, INK);
        tf.draw(
            &mut c,
            &tick_label(v, dec),
            (pl - 8) as f64,
            y as f64,
            TICK_PX,
            INK,
            (Align::End, Align::Middle),
            false,
        );
    }
    if !chart.y_label.is_empty() {
        tf.draw(
            &mut c,
            &chart.y_label,
            16.0,
            (top + plot_h / 2) as f64,
            HEADER_PX - 2.0,
            INK,
            (Align::Start, Align::Middle),
            true,
        );
    }

    // Bars, "n/c" marks and published-value markers.
    let gslot = plot_w as f64 / ng.max(1) as f64;
    let bw = gslot * 0.8 / ns.max(1) as f64;
    let zero = ypos(0.0);
    let bar_x = |g: usize, s: usize| pl as f64 + g as f64 * gslot + gslot * 0.1 + s as f64 * bw;
    for g in 0..ng {
        for s in 0..ns {
            let xa = bar_x(g, s).round() as i64 + 1;
            let xb = (bar_x(g, s) + bw).round() as i64 - 1;
            match chart.values[s][g].filter(|v| v.is_finite()) {
                Some(v) => {
                    let (ya, yb) = {
                        let a = ypos(v).round() as i64;
                        let b = zero.round() as i64;
                        (a.min(b), a.max(b))
                    };
                    let col = series_color(s);
                    c.fill_rect(xa, ya, xb, yb.max(ya + 1), col);
                    let edge = col.map(|k| (k as f64 * 0.6) as u8);
                    c.stroke_rect(xa, ya, xb, yb.max(ya + 1), edge);
                }
                None => {
                    // Horizontal when it fits the bar, else reading upwards.
                    let vertical = tf.width("n/c", CAPTION_PX) > (xb - xa) as f64;
                    tf.draw(
                        &mut c,
                        "n/c",
                        (xa + xb) as f64 / 2.0,
                        zero - 4.0,
                        CAPTION_PX,
                        MUTED,
                        (Align::Middle, Align::End),
                        vertical,
                    );
                }
            }
        }
    }
    // Axes on top of the bars.
    c.fill_rect(pl, pt, pl + 1, pb + 1, INK);
    let zy = zero.round() as i64;
    c.fill_rect(pl, zy, pr, zy + 1, INK);
    if zy != pb {
        c.fill_rect(pl, pb, pr, pb + 1, [180, 180, 180]);
    }
    if has_ref {
        for g in 0..ng {
            for s in 0..ns {
                if let Some(v) = chart.reference[s][g].filter(|v| v.is_finite()) {
                    let cx = bar_x(g, s) + bw / 2.0;
                    let cy = ypos(v);
                    c.fill_diamond(cx, cy, 7.0, WHITE);
                    c.fill_diamond(cx, cy, 5.0, [0, 0, 0]);
                }
            }
        }
    }
    for (g, name) in chart.groups.iter().enumerate() {
        let cx = pl as f64 + (g as f64 + 0.5) * gslot;
        c.fill_rect(cx.round() as i64, pb, cx.round() as i64 + 1, pb + 5, INK);
        tf.draw(
            &mut c,
            name,
            cx,
            (pb + 8) as f64,
            HEADER_PX - 2.0,
            INK,
            (Align::Middle, Align::Start),
            false,
        );
    }
    if ng == 0 || ns == 0 {
        tf.draw(
            &mut c,
            "no data",
            (left + plot_w / 2) as f64,
            (top + plot_h / 2) as f64,
            HEADER_PX,
            MUTED,
            (Align::Middle, Align::Middle),
            false,
        );
    }

    // Legend.
    let lx = legend_x as i64;
    for (s, name) in chart.series.iter().enumerate() {
        let y = pt + s as i64 * 22;
        let col = series_color(s);
        c.fill_rect(lx, y + 2, lx + 14, y + 16, col);
        c.stroke_rect(
            lx,
            y + 2,
            lx + 14,
            y + 16,
            col.map(|k| (k as f64 * 0.6) as u8),
        );
        tf.draw(
            &mut c,
            name,
            (lx + 22) as f64,
            (y + 9) as f64,
            TICK_PX,
            INK,
            (Align::Start, Align::Middle),
            false,
        );
    }
    if has_ref {
        let y = pt + ns as i64 * 22;
        c.fill_diamond((lx + 7) as f64, (y + 9) as f64, 5.0, [0, 0, 0]);
        tf.draw(
            &mut c,
            ref_label,
            (lx + 22) as f64,
            (y + 9) as f64,
            TICK_PX,
            INK,
            (Align::Start, Align::Middle),
            false,
        );
    }
    c.encode_png()
}

/// Draw a grouped bar chart (Anderson 2010, Fig. 4 style) and write it to
/// `path` as PNG, atomically. Errors on inconsistent shapes; an empty chart
/// still gives a valid picture saying "no data".
pub fn render_bars(chart: &BarChart, path: &Path) -> Result<(), FigureError> {
    let bytes = encode_bars(chart)?;
    write_atomic(path, &bytes)
}

// ---------------------------------------------------------------- tests

#[cfg(test)]
mod tests {
    use super::*;

    /// Decode a PNG and return (width, height, RGB bytes).
    fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        assert_eq!(info.color_type, png::ColorType::Rgb);
        (info.width, info.height, buf)
    }

    /// A hemisphere cup of radius `r` (mm), triangulated in rings.
    fn hemisphere(r: f64, rings: usize, segs: usize) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        let mut pts = vec![[0.0, 0.0, r]];
        for i in 1..=rings {
            let th = std::f64::consts::FRAC_PI_2 * i as f64 / rings as f64;
            for j in 0..segs {
                let ph = std::f64::consts::TAU * j as f64 / segs as f64;
                pts.push([
                    r * th.sin() * ph.cos(),
                    r * th.sin() * ph.sin(),
                    r * th.cos(),
                ]);
            }
        }
        let mut tris = Vec::new();
        for j in 0..segs {
            tris.push([0, 1 + j, 1 + (j + 1) % segs]);
        }
        for i in 1..rings {
            let a = 1 + (i - 1) * segs;
            let b = 1 + i * segs;
            for j in 0..segs {
                let j1 = (j + 1) % segs;
                tris.push([a + j, b + j, b + j1]);
                tris.push([a + j, b + j1, a + j1]);
            }
        }
        (pts, tris)
    }

    /// Hertz-like pressure spot: p0 sqrt(1 - (d/a)²) around `spot`.
    fn hertz(pts: &[[f64; 3]], spot: [f64; 3], a: f64, p0: f64) -> Vec<f64> {
        let n = normalize(spot).unwrap();
        pts.iter()
            .map(|&p| {
                let u = normalize(p).unwrap();
                let d = dot(u, n).clamp(-1.0, 1.0).acos() * dot(p, p).sqrt();
                let q = 1.0 - (d / a).powi(2);
                if q > 0.0 { p0 * q.sqrt() } else { 0.0 }
            })
            .collect()
    }

    fn cup_panel(title: &str, spot: [f64; 3], a: f64, p0: f64) -> MapPanel {
        let (pts, tris) = hemisphere(25.0, 48, 144);
        let vals = hertz(&pts, spot, a, p0);
        let uv = project_cup(&pts, [0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        MapPanel {
            title: title.into(),
            triangles: tris.iter().map(|t| t.map(|i| uv[i])).collect(),
            values: tris.iter().map(|t| t.map(|i| vals[i])).collect(),
        }
    }

    fn sample_maps() -> MapFigure {
        let rows: Vec<String> = ["SSM", "Model 1", "Model 2", "Model 3", "Model 4", "Model 5"]
            .map(String::from)
            .to_vec();
        let cols: Vec<String> = ["walking", "stair_down", "stair_up"]
            .map(String::from)
            .to_vec();
        let mut panels = Vec::new();
        for (i, _) in rows.iter().enumerate() {
            for (j, _) in cols.iter().enumerate() {
                if i == 4 && j == 2 {
                    panels.push(None);
                    continue;
                }
                let phi = 0.6 + 0.5 * j as f64 + 0.1 * i as f64;
                let spot = [phi.cos() * 0.6, phi.sin() * 0.6, 0.8];
                let p0 = 4.0 + 1.5 * j as f64 + 0.4 * i as f64;
                panels.push(Some(cup_panel(
                    &format!("peak {p0:.1} MPa"),
                    spot,
                    9.0 + i as f64,
                    p0,
                )));
            }
        }
        MapFigure {
            rows,
            cols,
            panels,
            unit: "MPa".into(),
            vmax: None,
            title: "Acetabular contact pressure".into(),
        }
    }

    fn sample_bars() -> BarChart {
        let series: Vec<String> = ["SSM", "Model 1", "Model 2", "Model 3", "Model 4", "Model 5"]
            .map(String::from)
            .to_vec();
        let groups: Vec<String> = ["walking", "stair_down", "stair_up"]
            .map(String::from)
            .to_vec();
        let values = (0..6)
            .map(|s| {
                (0..3)
                    .map(|g| (s != 4 || g != 2).then_some(5.0 + g as f64 * 1.3 + s as f64 * 0.7))
                    .collect()
            })
            .collect();
        let reference = (0..6)
            .map(|s| {
                (0..3)
                    .map(|g| (s < 3).then_some(5.4 + g as f64 * 1.1 + s as f64 * 0.5))
                    .collect()
            })
            .collect();
        BarChart {
            title: "Peak contact pressure".into(),
            y_label: "Peak pressure (MPa)".into(),
            groups,
            series,
            values,
            reference,
        }
    }

    fn sample_sensor() -> MapFigure {
        let (rows, cols) = (26, 22);
        let mut vals = Vec::new();
        for i in 0..rows {
            for j in 0..cols {
                let (x, y) = (j as f64 - 5.5, i as f64 - 13.0);
                let (x2, y2) = (j as f64 - 16.0, i as f64 - 12.0);
                let a = (1.0 - (x * x + y * y) / 20.0).max(0.0).sqrt() * 3.2;
                let b = (1.0 - (x2 * x2 + y2 * y2) / 14.0).max(0.0).sqrt() * 2.4;
                vals.push(a + b);
            }
        }
        MapFigure {
            rows: vec!["knee".into()],
            cols: vec!["tibial plateau".into()],
            panels: vec![Some(grid_panel(
                "26 × 22 sensels, 1.3 mm",
                rows,
                cols,
                1.3,
                &vals,
                [0.0, 0.0],
            ))],
            unit: "MPa".into(),
            vmax: Some(4.0),
            title: "Sensor map".into(),
        }
    }

    #[test]
    fn viridis_ends_and_threshold() {
        assert_eq!(viridis(0.0), VIRIDIS[0]);
        assert_eq!(viridis(1.0), VIRIDIS[8]);
        assert_eq!(viridis(2.0), VIRIDIS[8]);
        assert_eq!(viridis(f64::NAN), VIRIDIS[0]);
        assert_eq!(pressure_color(0.0, 5.0), NO_CONTACT);
        assert_eq!(pressure_color(0.001, 5.0), NO_CONTACT);
        assert_eq!(pressure_color(5.0, 5.0), VIRIDIS[8]);
        assert_eq!(pressure_color(f64::NAN, 5.0), NO_CONTACT);
        assert_eq!(pressure_color(1.0, 0.0), NO_CONTACT);
    }

    #[test]
    fn nice_ticks_and_labels() {
        assert_eq!(nice_step(10.0, 5), 2.0);
        assert_eq!(nice_step(7.83, 5), 2.0);
        assert_eq!(nice_step(1.0, 4), 0.25);
        assert_eq!(nice_step(0.0, 5), 0.2);
        assert_eq!(step_decimals(2.0), 0);
        assert_eq!(step_decimals(0.25), 2);
        assert_eq!(step_decimals(0.5), 1);
        assert_eq!(tick_label(-0.0, 1), "0.0");
        assert_eq!(tick_label(-1.5, 1), "\u{2212}1.5");
        assert_eq!(tick_label(2.0, 0), "2");
    }

    #[test]
    fn project_cup_is_equal_area_lambert() {
        let r = 20.0;
        let pts = [
            [0.0, 0.0, r],  // pole
            [r, 0.0, 0.0],  // rim on the reference direction
            [0.0, r, 0.0],  // rim, 90° around
            [0.0, 0.0, -r], // antipode
            [0.0, 0.0, 0.0],
        ];
        let uv = project_cup(&pts, [0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9;
        assert!(close(uv[0], [0.0, 0.0]));
        let rim = r * 2f64.sqrt();
        assert!(close(uv[1], [rim, 0.0]));
        // Viewed along +z from the centre: y = x × axis = -y_world.
        assert!(close(uv[2], [0.0, -rim]));
        assert!(close(uv[3], [2.0 * r, 0.0]));
        assert!(close(uv[4], [0.0, 0.0]));
        // Shifted centre, tilted axis, reference not perpendicular.
        let c = [1.0, 2.0, 3.0];
        let uv = project_cup(&[[1.0, 2.0, 3.0 + r]], c, [0.0, 0.0, 2.0], [1.0, 0.0, 5.0]);
        assert!(close(uv[0], [0.0, 0.0]));
        // Degenerate axis/reference do not panic.
        let uv = project_cup(&pts, [0.0; 3], [0.0; 3], [0.0, 0.0, 1.0]);
        assert_eq!(uv.len(), pts.len());
        assert!(uv.iter().flatten().all(|v| v.is_finite()));
    }

    #[test]
    fn project_cup_preserves_area() {
        // The projected hemisphere mesh covers area 2πr² (= disc of √2 r).
        let (pts, tris) = hemisphere(10.0, 40, 160);
        let uv = project_cup(&pts, [0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let area: f64 = tris
            .iter()
            .map(|t| {
                let (a, b, c) = (uv[t[0]], uv[t[1]], uv[t[2]]);
                ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs() / 2.0
            })
            .sum();
        let want = std::f64::consts::TAU * 100.0;
        assert!((area - want).abs() / want < 0.01, "{area} vs {want}");
    }

    #[test]
    fn grid_panel_two_flat_triangles_per_sensel() {
        let p = grid_panel("g", 2, 3, 0.5, &[1.0, 2.0, 3.0, 4.0, 5.0], [1.0, -1.0]);
        assert_eq!(p.triangles.len(), 12);
        assert_eq!(p.values.len(), 12);
        assert_eq!(p.values[2], [2.0; 3]);
        assert!(p.values[11].iter().all(|v| v.is_nan()));
        // Sensel (1, 2): x in [2.0, 2.5], y in [-0.5, 0.0].
        assert_eq!(p.triangles[10][0], [2.0, -0.5]);
        assert_eq!(p.triangles[10][2], [2.5, 0.0]);
        let empty = grid_panel("e", 0, 0, 1.0, &[], [0.0, 0.0]);
        assert!(empty.triangles.is_empty());
    }

    #[test]
    fn maps_render_deterministically_and_atomically() {
        let fig = sample_maps();
        let a = encode_maps(&fig).unwrap();
        let b = encode_maps(&fig).unwrap();
        assert_eq!(a, b, "same figure must give identical bytes");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/maps.png");
        render_maps(&fig, &path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), a);
        let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "no temporary file left: {names:?}");
        let (w, h, px) = decode(&a);
        assert!(w > 3 * CELL as u32 && h > 6 * CELL as u32);
        // Both the top and the low end of the colour map appear.
        let has = |c: Rgb| px.chunks(3).any(|p| p == c);
        assert!(has(NO_CONTACT));
        assert!(px.chunks(3).any(|p| p[0] > 200 && p[1] > 200 && p[2] < 80));
    }

    #[test]
    fn maps_fixed_vmax_changes_colours() {
        let mut fig = sample_sensor();
        let a = encode_maps(&fig).unwrap();
        fig.vmax = Some(8.0);
        let b = encode_maps(&fig).unwrap();
        assert_ne!(a, b);
        fig.vmax = Some(0.0);
        assert!(matches!(encode_maps(&fig), Err(FigureError::Invalid(_))));
        fig.vmax = Some(f64::NAN);
        assert!(matches!(encode_maps(&fig), Err(FigureError::Invalid(_))));
    }

    #[test]
    fn maps_empty_and_bad_shapes() {
        let empty = MapFigure {
            rows: vec![],
            cols: vec![],
            panels: vec![],
            unit: String::new(),
            vmax: None,
            title: String::new(),
        };
        let (w, h, _) = decode(&encode_maps(&empty).unwrap());
        assert!(w > 0 && h > 0);
        // A panel with no triangles, and one with NaN values and coordinates.
        let odd = MapFigure {
            rows: vec!["a".into()],
            cols: vec!["x".into(), "y".into()],
            panels: vec![
                Some(MapPanel {
                    title: String::new(),
                    triangles: vec![],
                    values: vec![],
                }),
                Some(MapPanel {
                    title: "nan".into(),
                    triangles: vec![
                        [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
                        [[f64::NAN, 0.0], [1.0, 0.0], [0.0, 1.0]],
                    ],
                    values: vec![[f64::NAN, 1.0, 2.0], [1.0; 3]],
                }),
            ],
            unit: "MPa".into(),
            vmax: None,
            title: "odd".into(),
        };
        encode_maps(&odd).unwrap();
        let mut bad = odd.clone();
        bad.panels.pop();
        assert!(matches!(encode_maps(&bad), Err(FigureError::Invalid(_))));
        let mut bad = odd;
        if let Some(Some(p)) = bad.panels.get_mut(1) {
            p.values.pop();
        }
        assert!(matches!(encode_maps(&bad), Err(FigureError::Invalid(_))));
    }

    #[test]
    fn long_titles_are_not_cut_off() {
        let title =
            "a long figure title that is much wider than a single map cell or a small chart";
        let tf = Typeface::load().unwrap();
        let title_w = tf.width(title, TITLE_PX).ceil() as u32;
        let maps = MapFigure {
            rows: vec!["r".into()],
            cols: vec!["c".into()],
            panels: vec![None],
            unit: "MPa".into(),
            vmax: None,
            title: title.into(),
        };
        let bars = BarChart {
            title: title.into(),
            y_label: "y".into(),
            groups: vec!["g".into()],
            series: vec!["s".into()],
            values: vec![vec![Some(1.0)]],
            reference: Vec::new(),
        };
        for png in [encode_maps(&maps).unwrap(), encode_bars(&bars).unwrap()] {
            let (w, _, px) = decode(&png);
            assert!(w >= title_w + 32, "{w} px for a {title_w} px title");
            // the title band's outer 12 px columns stay white: nothing is clipped
            let band = (tf.height(TITLE_PX) as usize) + 16;
            for y in 0..band {
                for x in (0..12).chain(w as usize - 12..w as usize) {
                    let i = 3 * (y * w as usize + x);
                    assert_eq!(&px[i..i + 3], &[255, 255, 255], "ink at ({x}, {y})");
                }
            }
        }
        assert_eq!(title_centre(100, 400, 432), 216.0);
        assert_eq!(title_centre(300, 100, 1000), 300.0);
    }

    #[test]
    fn bars_render_deterministically() {
        let chart = sample_bars();
        let a = encode_bars(&chart).unwrap();
        assert_eq!(a, encode_bars(&chart).unwrap());
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bars.png");
        render_bars(&chart, &path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), a);
        let (_, _, px) = decode(&a);
        for s in 0..6 {
            let col = series_color(s);
            assert!(px.chunks(3).any(|p| p == col), "series {s} colour missing");
        }
        assert!(px.chunks(3).any(|p| p == [0, 0, 0]), "reference markers");
    }

    #[test]
    fn bars_empty_negative_and_bad_shapes() {
        let empty = BarChart {
            title: String::new(),
            y_label: String::new(),
            groups: vec![],
            series: vec![],
            values: vec![],
            reference: vec![],
        };
        decode(&encode_bars(&empty).unwrap());
        let neg = BarChart {
            title: "change".into(),
            y_label: "Δ area (mm²)".into(),
            groups: vec!["walking".into()],
            series: vec!["a".into(), "b".into()],
            values: vec![vec![Some(-3.0)], vec![Some(f64::NAN)]],
            reference: vec![],
        };
        decode(&encode_bars(&neg).unwrap());
        let mut bad = neg.clone();
        bad.values[1].clear();
        assert!(matches!(encode_bars(&bad), Err(FigureError::Invalid(_))));
        let mut bad = neg;
        bad.reference = vec![vec![None]];
        assert!(matches!(encode_bars(&bad), Err(FigureError::Invalid(_))));
    }

    /// Full-size sample pictures; written to `$ARTHRO_FIGURE_SAMPLES` when
    /// set (for looking at them), else to a temporary directory.
    #[test]
    fn sample_pictures() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = std::env::var_os("ARTHRO_FIGURE_SAMPLES")
            .map(PathBuf::from)
            .unwrap_or_else(|| tmp.path().to_path_buf());
        render_maps(&sample_maps(), &dir.join("maps_6x3.png")).unwrap();
        render_bars(&sample_bars(), &dir.join("bars_6x3.png")).unwrap();
        render_maps(&sample_sensor(), &dir.join("sensor_grid.png")).unwrap();
    }
}
