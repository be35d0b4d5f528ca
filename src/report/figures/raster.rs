//! The interior of a map panel as pixels: each triangle filled with its
//! corner values interpolated linearly (Gouraud shading), drawn 3× larger
//! and averaged down so outlines are smooth. Plotters places the result
//! ([`plotters::element::BitMapElement`]): drawn into the PNG, embedded as
//! a PNG image in the SVG.
//!
//! Why this part is hand-written (measured by
//! `cargo test --release --lib why_not_polygons -- --nocapture`):
//! - plotters fills a polygon with one colour, on whole-pixel corners and
//!   without anti-aliasing. The contact pressure is a nodal field; drawn as
//!   one flat colour per triangle (the mean of its corners) a map shows the
//!   mesh instead of the field: on a cup meshed like the coarse hip (3 mm
//!   elements, about 9 px triangles in a 210 px map) the flat triangles
//!   differ from the interpolated field by up to 70/255 of the colour
//!   scale, visible as facets;
//! - as SVG, one polygon per triangle is 70 bytes of plotters' output, so
//!   the knee FE maps (10,462 triangles a panel, 12 panels) would be 8.8 MB;
//!   the whole knee map figure with embedded pictures is 249 kB.
//!
//! Filling triangles by barycentric weights at pixel centres is some 60
//! lines here.

use super::Rgb;

/// Supersampling factor of the map interiors (smooth outlines).
pub(super) const SS: usize = 3;

/// An RGB raster, origin top-left.
pub(super) struct Raster {
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) px: Vec<u8>,
}

impl Raster {
    pub(super) fn new(w: usize, h: usize, bg: Rgb) -> Self {
        let mut px = Vec::with_capacity(w * h * 3);
        for _ in 0..w * h {
            px.extend_from_slice(&bg);
        }
        Raster { w, h, px }
    }

    fn put(&mut self, x: usize, y: usize, c: Rgb) {
        let i = (y * self.w + x) * 3;
        self.px[i..i + 3].copy_from_slice(&c);
    }

    /// Fill a triangle (pixel coordinates), colouring each pixel centre by
    /// the linearly interpolated corner value. Pixels on shared edges are
    /// covered by both neighbours (same value there), so meshes have no
    /// gaps. Degenerate or non-finite triangles are skipped.
    pub(super) fn fill_triangle(
        &mut self,
        p: [[f64; 2]; 3],
        v: [f64; 3],
        shade: &dyn Fn(f64) -> Rgb,
    ) {
        if p.iter().flatten().any(|c| !c.is_finite()) {
            return;
        }
        let area =
            (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
        if area.abs() < 1e-12 {
            return;
        }
        let lo = |k: usize| p.iter().map(|q| q[k]).fold(f64::INFINITY, f64::min);
        let hi = |k: usize| p.iter().map(|q| q[k]).fold(f64::NEG_INFINITY, f64::max);
        let x0 = (lo(0) - 0.5).ceil().max(0.0);
        let x1 = (hi(0) - 0.5).floor().min(self.w as f64 - 1.0);
        let y0 = (lo(1) - 0.5).ceil().max(0.0);
        let y1 = (hi(1) - 0.5).floor().min(self.h as f64 - 1.0);
        if x0 > x1 || y0 > y1 {
            return;
        }
        let edge = |a: [f64; 2], b: [f64; 2], x: f64, y: f64| {
            (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])
        };
        let eps = -1e-9 * area.abs();
        let (sign, s) = (area.signum(), area.abs());
        for y in y0 as usize..=y1 as usize {
            let cy = y as f64 + 0.5;
            for x in x0 as usize..=x1 as usize {
                let cx = x as f64 + 0.5;
                let w0 = edge(p[1], p[2], cx, cy) * sign;
                let w1 = edge(p[2], p[0], cx, cy) * sign;
                let w2 = edge(p[0], p[1], cx, cy) * sign;
                if w0 >= eps && w1 >= eps && w2 >= eps {
                    self.put(x, y, shade((w0 * v[0] + w1 * v[1] + w2 * v[2]) / s));
                }
            }
        }
    }

    /// The raster shrunk by `factor`, each pixel the rounded mean of a
    /// `factor × factor` block.
    pub(super) fn downsample(&self, factor: usize) -> Raster {
        let (w, h) = (self.w / factor, self.h / factor);
        let n = (factor * factor) as u32;
        let mut out = Raster::new(w, h, [0; 3]);
        for oy in 0..h {
            for ox in 0..w {
                let mut sum = [0u32; 3];
                for sy in 0..factor {
                    let row = (oy * factor + sy) * self.w;
                    for sx in 0..factor {
                        let i = (row + ox * factor + sx) * 3;
                        for (k, s) in sum.iter_mut().enumerate() {
                            *s += self.px[i + k] as u32;
                        }
                    }
                }
                out.put(ox, oy, sum.map(|s| ((s + n / 2) / n) as u8));
            }
        }
        out
    }
}

/// The triangles of a panel drawn into a `side × side` picture with equal
/// aspect, centred, on `bg`: `triangles` in the panel's plane (y up) with
/// their corner `values`, coloured by `shade`. `None` when no corner is
/// finite (nothing to draw).
pub(super) fn panel_picture(
    triangles: &[[[f64; 2]; 3]],
    values: &[[f64; 3]],
    side: usize,
    bg: Rgb,
    shade: &dyn Fn(f64) -> Rgb,
) -> Option<Raster> {
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for q in triangles
        .iter()
        .flatten()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
    {
        xmin = xmin.min(q[0]);
        xmax = xmax.max(q[0]);
        ymin = ymin.min(q[1]);
        ymax = ymax.max(q[1]);
    }
    if xmin > xmax {
        return None;
    }
    let big = side * SS;
    let span = (xmax - xmin).max(ymax - ymin);
    let s = if span > 0.0 { big as f64 / span } else { 1.0 };
    // Equal aspect: one scale for x and y, the map centred.
    let ox = big as f64 / 2.0 - (xmin + xmax) / 2.0 * s;
    let oy = big as f64 / 2.0 + (ymin + ymax) / 2.0 * s;
    let mut r = Raster::new(big, big, bg);
    for (t, v) in triangles.iter().zip(values) {
        r.fill_triangle(t.map(|q| [ox + q[0] * s, oy - q[1] * s]), *v, shade);
    }
    Some(r.downsample(SS))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangles_fill_without_gaps_and_interpolate() {
        let shade = |v: f64| [(v * 100.0) as u8, 0, 0];
        let mut r = Raster::new(10, 10, [255; 3]);
        // two triangles sharing the diagonal of a 10×10 square
        r.fill_triangle([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]], [1.0; 3], &shade);
        r.fill_triangle([[0.0, 0.0], [10.0, 10.0], [0.0, 10.0]], [1.0; 3], &shade);
        assert!(r.px.chunks(3).all(|p| p == [100, 0, 0]), "a gap");
        let mut r = Raster::new(10, 1, [255; 3]);
        r.fill_triangle(
            [[0.0, -1.0], [10.0, -1.0], [0.0, 3.0]],
            [0.0, 2.0, 0.0],
            &shade,
        );
        r.fill_triangle(
            [[10.0, -1.0], [10.0, 3.0], [0.0, 3.0]],
            [2.0, 2.0, 0.0],
            &shade,
        );
        // value rises along x: 0.5 px -> 0.1, 9.5 px -> 1.9
        assert_eq!(r.px[0], 10);
        assert_eq!(r.px[27], 190);
        // degenerate and non-finite triangles are skipped
        let mut r = Raster::new(4, 4, [255; 3]);
        r.fill_triangle([[0.0, 0.0], [4.0, 4.0], [2.0, 2.0]], [1.0; 3], &shade);
        r.fill_triangle([[f64::NAN, 0.0], [4.0, 0.0], [0.0, 4.0]], [1.0; 3], &shade);
        assert!(r.px.iter().all(|&b| b == 255));
    }

    #[test]
    fn downsample_averages_blocks() {
        let mut r = Raster::new(2, 2, [0; 3]);
        r.put(0, 0, [255, 255, 255]);
        r.put(1, 1, [255, 0, 0]);
        let d = r.downsample(2);
        assert_eq!((d.w, d.h), (1, 1));
        assert_eq!(d.px, vec![128, 64, 64]);
    }

    /// The measurements behind the module notes: a flat colour per triangle
    /// against the interpolated field, on a panel like the coarse hip's.
    #[test]
    fn why_not_polygons() {
        // A hemispherical cup of radius 25 mm in 3 mm elements, as in the
        // coarse hip study, with a Hertz-like pressure spot.
        let (rings, segs, r) = (13usize, 52usize, 25.0f64);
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
            let (a, b) = (1 + (i - 1) * segs, 1 + i * segs);
            for j in 0..segs {
                let j1 = (j + 1) % segs;
                tris.push([a + j, b + j, b + j1]);
                tris.push([a + j, b + j1, a + j1]);
            }
        }
        let val = |p: [f64; 3]| {
            let d = ((p[0] - 8.0).powi(2) + (p[1] - 4.0).powi(2)).sqrt();
            (4.0 * (1.0 - (d / 10.0).powi(2))).max(0.0).sqrt()
        };
        let uv = super::super::project_cup(&pts, [0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let triangles: Vec<[[f64; 2]; 3]> = tris.iter().map(|t| t.map(|i| uv[i])).collect();
        let nodal: Vec<[f64; 3]> = tris.iter().map(|t| t.map(|i| val(pts[i]))).collect();
        let flat: Vec<[f64; 3]> = nodal
            .iter()
            .map(|v| [(v[0] + v[1] + v[2]) / 3.0; 3])
            .collect();
        let grey = |v: f64| {
            let g = (v / 2.0 * 255.0).round().clamp(0.0, 255.0) as u8;
            [g, g, g]
        };
        let a = panel_picture(&triangles, &nodal, 210, [255; 3], &grey).unwrap();
        let b = panel_picture(&triangles, &flat, 210, [255; 3], &grey).unwrap();
        let worst =
            a.px.iter()
                .zip(&b.px)
                .map(|(x, y)| (*x as i32 - *y as i32).abs())
                .max()
                .unwrap();
        let edge_px = 210.0 / (2.0 * r * 2f64.sqrt()) * 3.0 * 1.0;
        println!(
            "{} triangles, edges about {edge_px:.1} px: flat triangles differ from the \
             interpolated field by up to {worst}/255 of the scale",
            tris.len()
        );
        // more than a tenth of the scale: visible as facets
        assert!(worst > 25, "{worst}");
        // The bytes plotters' SVG backend writes per filled triangle.
        use plotters::prelude::*;
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (230, 230)).into_drawing_area();
            for t in &triangles[..1000] {
                let corners: Vec<(i32, i32)> = t
                    .iter()
                    .map(|q| ((115.0 + 3.0 * q[0]) as i32, (115.0 - 3.0 * q[1]) as i32))
                    .collect();
                root.draw(&Polygon::new(corners, RGBColor(68, 1, 84).filled()))
                    .unwrap();
            }
        }
        let per = svg.len() / 1000;
        // the knee FE map panels: 10,462 triangles each, 12 in the figure
        println!(
            "{per} bytes of SVG per triangle: the knee FE maps as polygons would be {:.1} MB",
            (per * 10_462 * 12) as f64 / 1e6
        );
        assert!(per > 50, "{per}");
    }
}
