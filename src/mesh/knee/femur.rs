//! The femoral condyles of the knee mesh: each condyle's chart (rays from
//! the offset surface to the articular surface, parallel to a hole's axis
//! inside its disc), the structured grid welded around the holes' O-grids,
//! and the extrusion of bone, cartilage and fills along the rays
//! ([`mesh_condyle`]). Units mm. See the parent module for what is meshed.

use super::*;

// ------------------------------------------------------------ condyle chart

/// Role of a snapped level in a hole patch.
#[derive(Debug, Clone, Copy, PartialEq)]
enum KeyRole {
    Bottom,
    FillBottom,
    GraftInterface,
    FillTop,
}

#[derive(Debug, Clone)]
struct Patch {
    hole: usize,
    centre: [f64; 2],
    r: f64,
    sq_c: [f64; 2],
    a: [f64; 2],
    ij: [usize; 2],
    m: [usize; 2],
    n_h: [f64; 3],
    t_h: [f64; 3],
    origin: [f64; 3],
    /// Articular point at the centre (femur frame).
    art_c: [f64; 3],
    recess: f64,
    depth: f64,
    fill_depth: f64,
    keys: Vec<(KeyRole, usize)>,
}

impl Patch {
    fn level(&self, role: KeyRole) -> Option<usize> {
        self.keys.iter().find(|k| k.0 == role).map(|k| k.1)
    }

    fn in_circle(&self, x: [f64; 2]) -> bool {
        (x[0] - self.centre[0]).hypot(x[1] - self.centre[1]) <= self.r * (1.0 + 1e-9)
    }

    /// For a point of the ring (inside the rectangle, outside the circle):
    /// polar angle about the hole centre and the weight `w`, linear in the
    /// radial position: 1 on the circle … 0 on the rectangle.
    fn ring_weight(&self, x: [f64; 2]) -> Option<(f64, f64)> {
        let d = [x[0] - self.sq_c[0], x[1] - self.sq_c[1]];
        let inside = (self.a[0] - d[0].abs()).min(self.a[1] - d[1].abs());
        if inside <= 1e-9 * self.r || self.in_circle(x) {
            return None;
        }
        let (dx, dy) = (x[0] - self.centre[0], x[1] - self.centre[1]);
        let rad = dx.hypot(dy);
        let e = [dx / rad, dy / rad];
        // distance from the centre to the rectangle along e
        let mut t_out = f64::INFINITY;
        for (k, ek) in e.iter().enumerate() {
            if ek.abs() > 1e-14 {
                let wall = self.sq_c[k] + self.a[k] * ek.signum() - self.centre[k];
                t_out = t_out.min(wall / ek);
            }
        }
        let lam = ((rad - self.r) / (t_out - self.r)).clamp(0.0, 1.0);
        // linear, not smoothstep: the ring map `far(ρ) + w δ` stays
        // monotone iff far(a) > r (the patch-size criterion) only for the
        // smallest slope |w'| = 1/(a − r)
        Some((dy.atan2(dx), 1.0 - lam))
    }
}

struct CondyleChart<'a> {
    g: &'a KneeGeometry,
    c: Condyle,
    depth: f64,
    patches: &'a [Patch],
}

impl CondyleChart<'_> {
    fn far_ray(&self, x: [f64; 2]) -> (Ray, f64) {
        let pr = self.g.profile(self.c);
        let theta = pr.theta_of_arc(x[1]);
        let p = pr.point(theta);
        let n = normal2(theta);
        let xc = self.g.params.condyle(self.c).centre_x;
        (
            Ray {
                param: x,
                origin: [
                    xc + x[0],
                    p[0] - self.depth * n[0],
                    p[1] - self.depth * n[1],
                ],
                dir: lift(n),
            },
            theta,
        )
    }

    /// The patch whose hole circle contains `x` (closed disc).
    fn patch_of(&self, x: [f64; 2]) -> Option<(usize, f64)> {
        self.patches
            .iter()
            .position(|p| p.in_circle(x))
            .map(|i| (i, 1.0))
    }
}

impl Chart for CondyleChart<'_> {
    /// Inside a hole circle: rays parallel to the hole axis with an
    /// isometric parameter map of the plane ⟂ axis; elsewhere the condyle
    /// normals (ring nodes are moved after extrusion, see `mesh_condyle`).
    fn ray(&self, x: [f64; 2]) -> Ray {
        let Some((i, _)) = self.patch_of(x) else {
            return self.far_ray(x).0;
        };
        let p = &self.patches[i];
        let ex = [1.0, 0.0, 0.0];
        Ray {
            param: x,
            origin: axpy(
                x[1] - p.centre[1],
                p.t_h,
                axpy(x[0] - p.centre[0], ex, p.origin),
            ),
            dir: p.n_h,
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum SurfaceKind {
    Deep,
    Interface,
    Articular,
}

/// Distance along `ray` to a condyle surface translated by `−shift`
/// (points `X` with `X + shift` on the surface). Secant iteration on the
/// offset residual; NaN if it fails.
fn intersect(
    g: &KneeGeometry,
    c: Condyle,
    depth: f64,
    ray: &Ray,
    kind: SurfaceKind,
    shift: [f64; 3],
    guess: f64,
) -> f64 {
    let f = |s: f64| -> f64 {
        let x = axpy(1.0, shift, ray.at(s));
        match g.condyle_coords(c, x) {
            Ok(q) => {
                let target = match kind {
                    SurfaceKind::Deep => -depth,
                    SurfaceKind::Interface => g.femoral_interface_offset(c, q.u, q.theta),
                    SurfaceKind::Articular => g.femoral_articular_offset(c, q.u, q.theta),
                };
                q.d - target
            }
            Err(_) => f64::NAN,
        }
    };
    let (mut s0, mut s1) = (guess, guess + 0.01);
    let (mut f0, mut f1) = (f(s0), f(s1));
    for _ in 0..60 {
        if !(f0.is_finite() && f1.is_finite()) {
            return f64::NAN;
        }
        if f1 == 0.0 || (s1 - s0).abs() < 1e-13 {
            return s1;
        }
        let den = f1 - f0;
        if den == 0.0 {
            return f64::NAN;
        }
        let s2 = s1 - f1 * (s1 - s0) / den;
        (s0, f0) = (s1, f1);
        s1 = s2;
        f1 = f(s1);
    }
    if f1.abs() < 1e-9 { s1 } else { f64::NAN }
}

fn plane_distance(ray: &Ray, point: [f64; 3], normal: [f64; 3]) -> f64 {
    let w = [
        point[0] - ray.origin[0],
        point[1] - ray.origin[1],
        point[2] - ray.origin[2],
    ];
    dot(w, normal) / dot(ray.dir, normal)
}

/// Per-condyle mesher state.
struct CondyleMesher<'a> {
    g: &'a KneeGeometry,
    c: Condyle,
    depth: f64,
    n_b: usize,
    n_c: usize,
}

impl CondyleMesher<'_> {
    fn n_levels(&self) -> usize {
        self.n_b + self.n_c
    }

    /// Host surfaces (deep, interface, articular) along a ray.
    fn host(&self, chart: &CondyleChart, ray: &Ray) -> [f64; 3] {
        let far = chart.patch_of(ray.param).is_none();
        let g = self.g;
        if far {
            let (_, theta) = chart.far_ray(ray.param);
            let u = ray.param[0];
            return [
                0.0,
                self.depth + g.femoral_interface_offset(self.c, u, theta),
                self.depth + g.femoral_articular_offset(self.c, u, theta),
            ];
        }
        let (_, theta) = chart.far_ray(ray.param);
        let u = ray.param[0];
        let gi = self.depth + g.femoral_interface_offset(self.c, u, theta);
        let ga = self.depth + g.femoral_articular_offset(self.c, u, theta);
        let z = [0.0; 3];
        [
            intersect(g, self.c, self.depth, ray, SurfaceKind::Deep, z, 0.0),
            intersect(g, self.c, self.depth, ray, SurfaceKind::Interface, z, gi),
            intersect(g, self.c, self.depth, ray, SurfaceKind::Articular, z, ga),
        ]
    }

    fn key_target(&self, p: &Patch, role: KeyRole, ray: &Ray, host: &[f64; 3]) -> f64 {
        let sh = std::array::from_fn(|k| p.recess * p.n_h[k]);
        match role {
            KeyRole::Bottom => plane_distance(ray, axpy(-p.depth, p.n_h, p.art_c), p.n_h),
            KeyRole::FillBottom => plane_distance(ray, axpy(-p.fill_depth, p.n_h, p.art_c), p.n_h),
            KeyRole::GraftInterface => intersect(
                self.g,
                self.c,
                self.depth,
                ray,
                SurfaceKind::Interface,
                sh,
                host[1] - p.recess,
            ),
            KeyRole::FillTop => intersect(
                self.g,
                self.c,
                self.depth,
                ray,
                SurfaceKind::Articular,
                sh,
                host[2] - p.recess,
            ),
        }
    }

    /// Node levels along one ray (length `n_levels + 1`).
    fn levels(&self, chart: &CondyleChart, ray: &Ray) -> Vec<f64> {
        let host = self.host(chart, ray);
        let (nb, n) = (self.n_b, self.n_levels());
        let default = |k: usize| -> f64 {
            if k <= nb {
                host[0] + (host[1] - host[0]) * k as f64 / nb as f64
            } else {
                host[1] + (host[2] - host[1]) * (k - nb) as f64 / self.n_c as f64
            }
        };
        let mut keys: Vec<(usize, f64)> = vec![(0, host[0]), (nb, host[1]), (n, host[2])];
        if let Some((i, b)) = chart.patch_of(ray.param) {
            let p = &chart.patches[i];
            for &(role, k) in &p.keys {
                let t = self.key_target(p, role, ray, &host);
                keys.push((k, b * t + (1.0 - b) * default(k)));
            }
        }
        keys.sort_by_key(|k| k.0);
        let mut out = vec![0.0; n + 1];
        for w in keys.windows(2) {
            let ((k0, s0), (k1, s1)) = (w[0], w[1]);
            for (k, o) in out.iter_mut().enumerate().take(k1 + 1).skip(k0) {
                *o = s0 + (s1 - s0) * (k - k0) as f64 / (k1 - k0) as f64;
            }
        }
        out
    }
}
#[allow(clippy::too_many_lines)]
pub(super) fn mesh_condyle(
    g: &KneeGeometry,
    c: Condyle,
    holes: &[(usize, Hole)],
    mp: &KneeMeshParams,
    parts: &PartIds,
    mesh: &mut HexMesh,
) -> Result<Built, KneeMeshError> {
    let cp = g.params.condyle(c);
    let pr = g.profile(c);
    let h = mp.element_size;
    let depth = g.params.femoral_bone_depth;
    let (u0, u1) = (-cp.width / 2.0, cp.width / 2.0);
    let (v0, v1) = g.arc_range(c);
    let n_u = ((u1 - u0) / h).ceil().max(2.0) as usize;
    let n_v = ((v1 - v0) / h).ceil().max(2.0) as usize;
    let (hu, hv) = ((u1 - u0) / n_u as f64, (v1 - v0) / n_v as f64);
    let bone_t = depth - cp.cartilage_thickness;
    let mesher = CondyleMesher {
        g,
        c,
        depth,
        n_b: ((bone_t / h).ceil() as usize).max(4),
        n_c: mp.cartilage_layers,
    };
    let (nb, n_lev) = (mesher.n_b, mesher.n_levels());

    // ---- hole patches
    let mut patches: Vec<Patch> = Vec::new();
    for &(hi, hole) in holes {
        let r = hole.diameter / 2.0;
        let theta = hole.site.flexion_deg.to_radians();
        let centre = [hole.site.offset, pr.arc(theta)];
        let (recess0, len0) = match hole.fill {
            Fill::Empty => (0.0, 0.0),
            Fill::Graft { length, recess, .. } | Fill::Pin { length, recess, .. } => {
                (recess, length)
            }
        };
        // Sagittal normals converge: a node at arc distance a from the hole
        // centre comes within ≈ a(1 − d/ρ) of the hole axis at depth d, so
        // the patch must satisfy a_v (1 − d/ρ) > r + margin (rays in u are
        // parallel, no such condition).
        let d_max = hole.depth.max(recess0 + len0);
        let rho_min = pr.rho(theta + 15f64.to_radians());
        if d_max + 1.0 >= 0.8 * rho_min {
            return Err(hole_err(
                hi,
                "hole too deep for the local condyle curvature",
            ));
        }
        let need = [
            1.45 * r,
            (1.45 * r).max((r + 0.35) / (1.0 - (d_max + 1.0) / rho_min)),
        ];
        // smallest grid-aligned extent per direction containing the need
        let fit = |c: f64, lo: f64, hs: f64, n: usize, need: f64| -> Option<(usize, usize)> {
            let m0 = ((2.0 * need / hs).ceil() as usize).max(2);
            (m0..m0 + 6).find_map(|m| {
                let i0 = ((c - lo) / hs - m as f64 / 2.0).round();
                if i0 < 0.0 || i0 as usize + m > n {
                    return None;
                }
                let mid = lo + (i0 + m as f64 / 2.0) * hs;
                (m as f64 * hs / 2.0 - (c - mid).abs() >= need).then_some((i0 as usize, m))
            })
        };
        let (Some((i0, mut m_u)), Some((j0, m_v))) = (
            fit(centre[0], u0, hu, n_u, need[0]),
            fit(centre[1], v0, hv, n_v, need[1]),
        ) else {
            return Err(hole_err(hi, "the hole's mesh patch leaves the condyle"));
        };
        while 2 * (m_u + m_v) < mp.hole_segments && i0 + m_u < n_u {
            m_u += 1;
        }
        if 2 * (m_u + m_v) < mp.hole_segments {
            return Err(hole_err(hi, "too few segments around the hole"));
        }
        let m = [m_u, m_v];
        let a = [m_u as f64 * hu / 2.0, m_v as f64 * hv / 2.0];
        let sq_c = [u0 + (i0 as f64) * hu + a[0], v0 + (j0 as f64) * hv + a[1]];
        for q in &patches {
            let sep_i = i0 >= q.ij[0] + q.m[0] || q.ij[0] >= i0 + m[0];
            let sep_j = j0 >= q.ij[1] + q.m[1] || q.ij[1] >= j0 + m[1];
            if !(sep_i || sep_j) {
                return Err(hole_err(
                    hi,
                    format!("mesh patch overlaps that of hole {}", q.hole),
                ));
            }
        }
        let p2 = pr.point(theta);
        let n_h = lift(normal2(theta));
        let t_h = lift(tangent2(theta));
        let origin = [
            cp.centre_x + centre[0],
            p2[0] - depth * n_h[1],
            p2[1] - depth * n_h[2],
        ];
        let (recess, fill_len) = (recess0, len0);
        let mut p = Patch {
            hole: hi,
            centre,
            r,
            sq_c,
            a,
            ij: [i0, j0],
            m,
            n_h,
            t_h,
            origin,
            art_c: [0.0; 3],
            recess,
            depth: hole.depth,
            fill_depth: recess + fill_len,
            keys: Vec::new(),
        };
        // centre ray: pure hole chart
        let ray = Ray {
            param: centre,
            origin,
            dir: n_h,
        };
        let z = [0.0; 3];
        let s_d = intersect(g, c, depth, &ray, SurfaceKind::Deep, z, 0.0);
        let d_i = g.femoral_interface_offset(c, centre[0], theta);
        let d_a = g.femoral_articular_offset(c, centre[0], theta);
        let s_b = intersect(g, c, depth, &ray, SurfaceKind::Interface, z, depth + d_i);
        let s_a = intersect(g, c, depth, &ray, SurfaceKind::Articular, z, depth + d_a);
        if !(s_d.is_finite() && s_b.is_finite() && s_a.is_finite()) {
            return Err(hole_err(hi, "hole axis does not meet the condyle surfaces"));
        }
        p.art_c = ray.at(s_a);
        let mut targets: Vec<(KeyRole, f64)> = vec![(KeyRole::Bottom, s_a - hole.depth)];
        if !matches!(hole.fill, Fill::Empty) {
            if p.fill_depth < hole.depth - 1e-6 {
                targets.push((KeyRole::FillBottom, s_a - p.fill_depth));
            }
            if recess > 0.0 {
                if matches!(hole.fill, Fill::Graft { .. }) {
                    targets.push((KeyRole::GraftInterface, s_b - recess));
                }
                targets.push((KeyRole::FillTop, s_a - recess));
            }
        }
        if targets.iter().any(|t| (t.1 - s_b).abs() < 0.05) {
            return Err(hole_err(
                hi,
                "a hole/fill level lies within 0.05 mm of the cartilage–bone interface",
            ));
        }
        if targets.iter().any(|t| t.1 <= s_d + 0.5) {
            return Err(hole_err(
                hi,
                "hole or fill reaches the deep femoral surface",
            ));
        }
        targets.sort_by(|a, b| a.1.total_cmp(&b.1));
        let below: Vec<(KeyRole, f64)> = targets.iter().copied().filter(|t| t.1 < s_b).collect();
        let above: Vec<(KeyRole, f64)> = targets.iter().copied().filter(|t| t.1 > s_b).collect();
        let fb: Vec<f64> = below.iter().map(|t| (t.1 - s_d) / (s_b - s_d)).collect();
        let fa: Vec<f64> = above.iter().map(|t| (t.1 - s_b) / (s_a - s_b)).collect();
        let ib = assign_levels(&fb, 0, nb)
            .ok_or_else(|| hole_err(hi, "not enough bone layers for the hole levels"))?;
        let ia = assign_levels(&fa, nb, n_lev)
            .ok_or_else(|| hole_err(hi, "not enough cartilage layers for the fill top"))?;
        p.keys = below
            .iter()
            .zip(&ib)
            .chain(above.iter().zip(&ia))
            .map(|(t, &k)| (t.0, k))
            .collect();
        patches.push(p);
    }

    // ---- 2-D mesh
    let tol = 1e-6 * h;
    let far = QuadMesh2::rectangle(u0, v0, u1, v1, n_u, n_v)?;
    let in_patch = |cell: usize| {
        let (i, j) = (cell % n_u, cell / n_u);
        patches.iter().any(|p| {
            (p.ij[0]..p.ij[0] + p.m[0]).contains(&i) && (p.ij[1]..p.ij[1] + p.m[1]).contains(&j)
        })
    };
    let mut q2 = far.retain(|cell, _| !in_patch(cell));
    let mut tags = vec![CellTag::Far; q2.quads.len()];
    for (pi, p) in patches.iter().enumerate() {
        let [mu, mv] = p.m;
        let nt = 2 * (mu + mv);
        let (cc, r, sq, a) = (p.centre, p.r, p.sq_c, p.a);
        // boundary node j of a rectangle (half sizes b, centre o), CCW from
        // the corner (+b0, −b1): right side mv, top mu, left mv, bottom mu
        let rect = move |o: [f64; 2], b: [f64; 2], t: f64| {
            let j = ((t * nt as f64).round() as usize) % nt;
            let (side, k, n) = if j < mv {
                (0, j, mv)
            } else if j < mv + mu {
                (1, j - mv, mu)
            } else if j < 2 * mv + mu {
                (2, j - mv - mu, mv)
            } else {
                (3, j - 2 * mv - mu, mu)
            };
            let tau = k as f64 / n as f64;
            match side {
                0 => [o[0] + b[0], o[1] - b[1] + 2.0 * b[1] * tau],
                1 => [o[0] + b[0] - 2.0 * b[0] * tau, o[1] + b[1]],
                2 => [o[0] - b[0], o[1] + b[1] - 2.0 * b[1] * tau],
                _ => [o[0] - b[0] + 2.0 * b[0] * tau, o[1] - b[1]],
            }
        };
        let outer = move |t: f64| rect(sq, a, t);
        // circle nodes at the polar angles (about the hole centre) of the
        // outer boundary nodes: radial ring cells
        let circle = move |t: f64| {
            let q = rect(sq, a, t);
            let ang = (q[1] - cc[1]).atan2(q[0] - cc[0]);
            [cc[0] + r * ang.cos(), cc[1] + r * ang.sin()]
        };
        let kap = 0.5 * r / a[0].max(a[1]);
        let cb = [kap * a[0], kap * a[1]];
        let core_b = move |t: f64| rect(cc, cb, t);
        let core = QuadMesh2::rectangle(
            cc[0] - cb[0],
            cc[1] - cb[1],
            cc[0] + cb[0],
            cc[1] + cb[1],
            mu,
            mv,
        )?;
        let cell = 2.0 * std::f64::consts::PI * r / nt as f64;
        let n_ring = (((r - cb[0].max(cb[1])) / cell).round() as usize).max(1);
        let inner_ring = QuadMesh2::ring_between(core_b, circle, true, n_ring, nt)?;
        let n_r = (((a[0].max(a[1]) - r) / h).round() as usize).max(1);
        let ring = QuadMesh2::ring_between(circle, outer, true, n_r, nt)?;
        let disc = core.merge(&inner_ring, tol)?;
        q2 = q2.merge(&disc, tol)?;
        tags.extend(std::iter::repeat_n(CellTag::Disc(pi), disc.quads.len()));
        q2 = q2.merge(&ring, tol)?;
        tags.extend(std::iter::repeat_n(CellTag::Ring, ring.quads.len()));
    }

    // ---- levels and extrusion
    let chart = CondyleChart {
        g,
        c,
        depth,
        patches: &patches,
    };
    let lookup: HashMap<(u64, u64), usize> = q2
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| ((p[0].to_bits(), p[1].to_bits()), i))
        .collect();
    let levels: Vec<Vec<f64>> = q2
        .points
        .iter()
        .map(|&x| mesher.levels(&chart, &chart.ray(x)))
        .collect();
    let fns: Vec<LevelFn<'_>> = (0..=n_lev)
        .map(|k| {
            let (lookup, levels) = (&lookup, &levels);
            Box::new(move |r: &Ray| {
                lookup
                    .get(&(r.param[0].to_bits(), r.param[1].to_bits()))
                    .map_or(f64::NAN, |&j| levels[j][k])
            }) as LevelFn<'_>
        })
        .collect();
    let surfaces: Vec<&dyn Fn(&Ray) -> f64> = fns.iter().map(|f| f.as_ref()).collect();
    let segments: Vec<Segment> = (0..n_lev)
        .map(|k| Segment {
            layers: 1,
            part: if k < nb {
                parts.femur_bone
            } else {
                parts.femur_cartilage
            },
        })
        .collect();
    let names: Vec<&'static str> = (0..n_lev)
        .map(|k| {
            if k < nb {
                "femur_bone"
            } else {
                "femur_cartilage"
            }
        })
        .collect();
    let first_element = mesh.elements.len();
    let ex = extrude(mesh, &q2, &chart, &surfaces, &segments, &names)?;
    // Below a hole bottom the columns bend back to the condyle normals:
    // level k < B (B = hole-bottom level) is the far-field (normal-ray)
    // node plus k/B of the patch–far discrepancy at level B, so the deep
    // level lies exactly on the far-field rays. Without it the converging
    // normals around the patch would cross the parallel hole rays deep in
    // the bone.
    for (j, &x) in q2.points.iter().enumerate() {
        let Some((pi, _)) = chart.patch_of(x) else {
            continue;
        };
        let bottom = patches[pi].level(KeyRole::Bottom).unwrap_or(0);
        if bottom == 0 {
            continue;
        }
        let (far, theta) = chart.far_ray(x);
        let s_b = depth + g.femoral_interface_offset(c, x[0], theta);
        let xf = |k: usize| far.at(s_b * k as f64 / nb as f64);
        let xb = mesh.nodes[ex.levels[bottom][j]];
        let fb = xf(bottom);
        let delta = [xb[0] - fb[0], xb[1] - fb[1], xb[2] - fb[2]];
        for k in 0..bottom {
            let w = k as f64 / bottom as f64;
            mesh.nodes[ex.levels[k][j]] = axpy(w, delta, xf(k));
        }
    }

    // Ring nodes: far-field (normal-ray) position plus w × the
    // displacement that takes their radial partner on the hole circle
    // from its far-field position to its (bent) wall position, so the ring
    // blends the cylinder into the structured field level by level.
    let far_pos = |x: [f64; 2], k: usize| -> [f64; 3] {
        let (far, theta) = chart.far_ray(x);
        let s_b = depth + g.femoral_interface_offset(c, x[0], theta);
        let s_a = depth + g.femoral_articular_offset(c, x[0], theta);
        let s = if k <= nb {
            s_b * k as f64 / nb as f64
        } else {
            s_b + (s_a - s_b) * (k - nb) as f64 / mesher.n_c as f64
        };
        far.at(s)
    };
    for p in &patches {
        let wall: Vec<(f64, usize)> = q2
            .points
            .iter()
            .enumerate()
            .filter(|(_, x)| {
                ((x[0] - p.centre[0]).hypot(x[1] - p.centre[1]) - p.r).abs() < 1e-9 * p.r
            })
            .map(|(j, x)| ((x[1] - p.centre[1]).atan2(x[0] - p.centre[0]), j))
            .collect();
        for (j, &x) in q2.points.iter().enumerate() {
            let Some((ang, w)) = p.ring_weight(x) else {
                continue;
            };
            let angle_gap = |a: f64| {
                let d = (a - ang).rem_euclid(2.0 * std::f64::consts::PI);
                d.min(2.0 * std::f64::consts::PI - d)
            };
            let Some(&(_, jw)) = wall
                .iter()
                .min_by(|a, b| angle_gap(a.0).total_cmp(&angle_gap(b.0)))
            else {
                continue;
            };
            let xw = q2.points[jw];
            for k in 0..=n_lev {
                let xwall = mesh.nodes[ex.levels[k][jw]];
                let fw = far_pos(xw, k);
                let delta = [xwall[0] - fw[0], xwall[1] - fw[1], xwall[2] - fw[2]];
                let id = ex.levels[k][j];
                mesh.nodes[id] = axpy(w, delta, mesh.nodes[id]);
            }
        }
    }

    // ---- parts, voids, BV/TV

    let n_el = mesh.elements.len() - first_element;
    let mut void = vec![false; n_el];
    let mut bvtv = vec![None; n_el];
    let mut removed = vec![0.0; patches.len()];
    let mut filled = vec![0.0; patches.len()];
    for (l, layer) in ex.layer_elements.iter().enumerate() {
        for (cell, &e) in layer.iter().enumerate() {
            let local = e - first_element;
            let x: [[f64; 3]; 8] = std::array::from_fn(|i| mesh.nodes[mesh.elements[e][i]]);
            let mut part = if l < nb {
                parts.femur_bone
            } else {
                parts.femur_cartilage
            };
            let mut graft_bvtv = None;
            if let CellTag::Disc(pi) = tags[cell] {
                let p = &patches[pi];
                let hole = holes
                    .iter()
                    .find(|h| h.0 == p.hole)
                    .map(|h| h.1)
                    .ok_or_else(|| hole_err(p.hole, "internal: hole not found"))?;
                let bottom = p.level(KeyRole::Bottom).unwrap_or(0);
                let fill_bottom = p.level(KeyRole::FillBottom).unwrap_or(bottom);
                let top = p.level(KeyRole::FillTop).unwrap_or(n_lev);
                let inter = p.level(KeyRole::GraftInterface).unwrap_or(nb);
                let kind = if l < bottom {
                    Some(parts.femur_bone)
                } else {
                    match hole.fill {
                        Fill::Empty => None,
                        _ if l < fill_bottom || l >= top => None,
                        Fill::Graft { bvtv: gb, .. } => {
                            if l < inter {
                                graft_bvtv = Some(gb);
                                parts.graft_bone
                            } else {
                                parts.graft_cartilage
                            }
                        }
                        Fill::Pin { .. } => parts.pin,
                    }
                };
                let vol = element_volume(&x);
                match kind {
                    Some(k) => {
                        part = k;
                        if l >= bottom {
                            filled[pi] += vol;
                        }
                    }
                    None => {
                        void[local] = true;
                        removed[pi] += vol;
                    }
                }
            }
            mesh.element_part[e] = part;
            if part == parts.femur_bone {
                let cen = centroid(&x);
                let q = g.condyle_coords(c, cen)?;
                let dep = g.femoral_interface_offset(c, q.u, q.theta) - q.d;
                bvtv[local] = Some(g.bvtv(dep, cen[0], pr.arc(q.theta)));
            } else if graft_bvtv.is_some() {
                bvtv[local] = graft_bvtv;
            }
        }
    }
    // ---- hole bookkeeping
    let mut out_holes = Vec::new();
    for (pi, p) in patches.iter().enumerate() {
        let mut wall: Vec<(f64, usize)> = q2
            .points
            .iter()
            .enumerate()
            .filter(|(_, x)| {
                ((x[0] - p.centre[0]).hypot(x[1] - p.centre[1]) - p.r).abs() < 1e-9 * p.r
            })
            .map(|(j, x)| ((x[1] - p.centre[1]).atan2(x[0] - p.centre[0]), j))
            .collect();
        wall.sort_by(|a, b| a.0.total_cmp(&b.0));
        let hole = holes
            .iter()
            .find(|h| h.0 == p.hole)
            .map(|h| h.1)
            .ok_or_else(|| hole_err(p.hole, "internal: hole not found"))?;
        let bottom = p.level(KeyRole::Bottom).unwrap_or(0);
        out_holes.push((
            p.hole,
            HoleMesh {
                hole,
                axis: p.n_h,
                centre: p.art_c,
                wall_columns: wall
                    .iter()
                    .map(|&(_, j)| ex.levels.iter().map(|lv| lv[j]).collect())
                    .collect(),
                bottom_level: bottom,
                fill_bottom_level: p.level(KeyRole::FillBottom).unwrap_or(bottom),
                graft_interface_level: match hole.fill {
                    Fill::Graft { .. } => Some(p.level(KeyRole::GraftInterface).unwrap_or(nb)),
                    _ => None,
                },
                fill_top_level: p.level(KeyRole::FillTop).unwrap_or(n_lev),
                top_level: n_lev,
                removed_volume: removed[pi],
                fill_volume: filled[pi],
            },
        ));
    }
    Ok(Built {
        elements_void: void,
        bvtv,
        deep_nodes: ex.levels[0].clone(),
        holes: out_holes,
    })
}

/// A surface-level function of the extrusion (one node level).
type LevelFn<'a> = Box<dyn Fn(&Ray) -> f64 + 'a>;
