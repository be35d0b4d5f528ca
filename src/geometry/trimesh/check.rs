//! Validation of a surface that must be one closed shell, and the repairs a
//! user expects (each reported in [`CheckedSurface::repairs`]).
//!
//! In order, the first failure is the error (within one check, the first
//! triangle in file order):
//! 1. repairs: vertices with identical coordinates merged, unused ones
//!    dropped;
//! 2. degenerate triangles (repeated corners, or a height below 1e-10 of
//!    the longest edge);
//! 3. edges used by more than two triangles (non-manifold), by one (the
//!    surface is not closed), or twice in the same direction (inconsistent
//!    orientation);
//! 4. vertices whose triangles form more than one fan (non-manifold vertex);
//! 5. more than one connected shell;
//! 6. repair: an inside-out shell (negative enclosed volume) is reversed;
//! 7. self-intersection: two triangles that share no corner and cross,
//!    found with a [`Bvh`] box query (cheap: about n log n).

use std::collections::HashMap;

use super::bvh::{Bvh, cross, dot, segment_crossing, sub};
use super::{RawSurface, Repair, SurfaceError, TriMesh, fmt_point};

/// A surface that passed every check.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedSurface {
    /// The file's name.
    pub file: String,
    /// The closed, outward-oriented shell.
    pub mesh: TriMesh,
    /// For each triangle, its 0-based index in the file.
    pub source_triangle: Vec<u32>,
    /// What was repaired, in order.
    pub repairs: Vec<Repair>,
    /// Surface area (file units²).
    pub area: f64,
    /// Enclosed volume (file units³, positive).
    pub volume: f64,
}

/// Validate `raw` as one closed shell (module docs), repairing what users
/// expect to be repaired.
pub fn check_closed_surface(raw: &RawSurface) -> Result<CheckedSurface, SurfaceError> {
    let file = raw.file.clone();
    let name = |t: u32| raw.triangle_name(t as usize);
    let mut repairs = Vec::new();
    // 1. merge identical coordinates, drop unused vertices
    let mut index: HashMap<[u64; 3], u32> = HashMap::new();
    let mut remap = vec![0u32; raw.mesh.vertices.len()];
    let mut merged_vertices: Vec<[f64; 3]> = Vec::new();
    for (i, p) in raw.mesh.vertices.iter().enumerate() {
        // +0.0 and -0.0 are one point
        let key = p.map(|c| (c + 0.0).to_bits());
        let next = merged_vertices.len() as u32;
        remap[i] = *index.entry(key).or_insert_with(|| {
            merged_vertices.push(*p);
            next
        });
    }
    let duplicates = raw.mesh.vertices.len() - merged_vertices.len();
    if duplicates > 0 {
        repairs.push(Repair::MergedDuplicateVertices { count: duplicates });
    }
    let mut used = vec![u32::MAX; merged_vertices.len()];
    let mut vertices = Vec::new();
    let mut triangles = Vec::with_capacity(raw.mesh.triangles.len());
    for t in &raw.mesh.triangles {
        let t = t.map(|v| {
            let m = remap[v as usize] as usize;
            if used[m] == u32::MAX {
                used[m] = vertices.len() as u32;
                vertices.push(merged_vertices[m]);
            }
            used[m]
        });
        triangles.push(t);
    }
    let unused = merged_vertices.len() - vertices.len();
    if unused > 0 {
        repairs.push(Repair::DroppedUnusedVertices { count: unused });
    }
    let mut mesh = TriMesh {
        vertices,
        triangles,
    };
    let at = |v: u32| fmt_point(mesh.vertices[v as usize]);
    // 2. degenerate triangles
    let degenerate: Vec<usize> = (0..mesh.triangles.len())
        .filter(|&t| is_degenerate(&mesh, t))
        .collect();
    if let Some(&t) = degenerate.first() {
        let [a, b, c] = mesh.triangles[t];
        return Err(SurfaceError::Degenerate {
            file,
            triangle: name(t as u32),
            corners: format!("{}, {}, {}", at(a), at(b), at(c)),
            count: degenerate.len(),
        });
    }
    // 3. edges: (low, high) → [(triangle, runs low → high)]
    let mut edges: HashMap<(u32, u32), Vec<(u32, bool)>> = HashMap::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            edges
                .entry((a.min(b), a.max(b)))
                .or_default()
                .push((t as u32, a < b));
        }
    }
    // the first offending edge by its first triangle, then by vertices
    type Uses = Vec<(u32, bool)>;
    let first = |pred: &dyn Fn(&Uses) -> bool| {
        let mut bad: Vec<(&(u32, u32), &Uses)> = edges.iter().filter(|(_, u)| pred(u)).collect();
        bad.sort_by_key(|(e, u)| (u.iter().map(|x| x.0).min(), **e));
        (bad.len(), bad.first().map(|(e, u)| (**e, (*u).clone())))
    };
    let (count, nm) = first(&|u| u.len() > 2);
    if let Some(((a, b), uses)) = nm {
        let list: Vec<String> = uses.iter().map(|&(t, _)| name(t)).collect();
        return Err(SurfaceError::NonManifoldEdge {
            file,
            edge: format!("{}–{}", at(a), at(b)),
            uses: uses.len(),
            triangles: list.join(", "),
            count,
        });
    }
    let (count, open) = first(&|u| u.len() == 1);
    if let Some(((a, b), uses)) = open {
        return Err(SurfaceError::Open {
            file,
            triangle: name(uses[0].0),
            edge: format!("{}–{}", at(a), at(b)),
            count,
        });
    }
    let (count, flipped) = first(&|u| u[0].1 == u[1].1);
    if let Some(((a, b), uses)) = flipped {
        let (s, t) = (uses[0].0.min(uses[1].0), uses[0].0.max(uses[1].0));
        return Err(SurfaceError::Orientation {
            file,
            first: name(s),
            second: name(t),
            edge: format!("{}–{}", at(a), at(b)),
            count,
        });
    }
    // 4. each vertex's triangles must form one fan (joined through edges
    // at the vertex)
    let mut around: Vec<Vec<u32>> = vec![Vec::new(); mesh.vertices.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for &v in tri {
            around[v as usize].push(t as u32);
        }
    }
    let mut bad_vertex = None;
    for (v, tris) in around.iter().enumerate() {
        let fans = fans_at(&mesh, v as u32, tris);
        if fans > 1 {
            let first_t = tris.iter().copied().min().unwrap_or(0);
            if bad_vertex.is_none_or(|(t0, _, _)| first_t < t0) {
                bad_vertex = Some((first_t, v as u32, fans));
            }
        }
    }
    if let Some((_, v, fans)) = bad_vertex {
        return Err(SurfaceError::NonManifoldVertex {
            file,
            at: at(v),
            fans,
        });
    }
    // 5. one shell
    let mut shell = UnionFind::new(mesh.triangles.len());
    for uses in edges.values() {
        shell.join(uses[0].0 as usize, uses[1].0 as usize);
    }
    let mut sizes: HashMap<usize, usize> = HashMap::new();
    for t in 0..mesh.triangles.len() {
        *sizes.entry(shell.root(t)).or_default() += 1;
    }
    if sizes.len() > 1 {
        let mut s: Vec<usize> = sizes.into_values().collect();
        s.sort_unstable_by(|a, b| b.cmp(a));
        let list: Vec<String> = s.iter().map(|n| n.to_string()).collect();
        return Err(SurfaceError::Shells {
            file,
            shells: s.len(),
            sizes: list.join(", "),
        });
    }
    // 6. outward orientation
    let (area, volume) = area_volume(&mesh);
    if volume < 0.0 {
        for t in &mut mesh.triangles {
            t.swap(1, 2);
        }
        repairs.push(Repair::Reoriented);
    }
    // 7. self-intersection
    if let Some((s, t, p)) = first_crossing(&mesh) {
        return Err(SurfaceError::SelfIntersection {
            file,
            first: name(s),
            second: name(t),
            at: fmt_point(p),
        });
    }
    Ok(CheckedSurface {
        file,
        mesh,
        source_triangle: (0..raw.mesh.triangles.len() as u32).collect(),
        repairs,
        area,
        volume: volume.abs(),
    })
}

fn is_degenerate(mesh: &TriMesh, t: usize) -> bool {
    let [a, b, c] = mesh.triangles[t];
    if a == b || b == c || a == c {
        return true;
    }
    let p = [a, b, c].map(|v| mesh.vertices[v as usize]);
    let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
    let longest = (0..3)
        .map(|k| {
            let e = sub(p[(k + 1) % 3], p[k]);
            dot(e, e)
        })
        .fold(0.0, f64::max);
    // twice the area over the longest edge is the height
    dot(n, n).sqrt() <= 1e-10 * longest
}

/// Number of fans the triangles `tris` around vertex `v` form.
fn fans_at(mesh: &TriMesh, v: u32, tris: &[u32]) -> usize {
    if tris.len() <= 1 {
        return tris.len();
    }
    let mut uf = UnionFind::new(tris.len());
    // triangles around v that share an edge (v, w) join
    let mut by_other: HashMap<u32, usize> = HashMap::new();
    for (i, &t) in tris.iter().enumerate() {
        for &w in &mesh.triangles[t as usize] {
            if w == v {
                continue;
            }
            if let Some(&j) = by_other.get(&w) {
                uf.join(i, j);
            } else {
                by_other.insert(w, i);
            }
        }
    }
    let mut roots: Vec<usize> = (0..tris.len()).map(|i| uf.root(i)).collect();
    roots.sort_unstable();
    roots.dedup();
    roots.len()
}

/// Area and signed enclosed volume (divergence theorem) of a closed mesh.
pub fn area_volume(mesh: &TriMesh) -> (f64, f64) {
    let mut area = 0.0;
    let mut vol = 0.0;
    // about the centroid of the vertices, for accuracy far from the origin
    let n = mesh.vertices.len().max(1) as f64;
    let c: [f64; 3] = std::array::from_fn(|k| mesh.vertices.iter().map(|p| p[k]).sum::<f64>() / n);
    for t in &mesh.triangles {
        let p = t.map(|v| sub(mesh.vertices[v as usize], c));
        let x = cross(sub(p[1], p[0]), sub(p[2], p[0]));
        area += 0.5 * dot(x, x).sqrt();
        vol += dot(p[0], cross(p[1], p[2])) / 6.0;
    }
    (area, vol)
}

/// The first pair of triangles (in file order) that share no corner and
/// cross, with a point where one's edge crosses the other.
fn first_crossing(mesh: &TriMesh) -> Option<(u32, u32, [f64; 3])> {
    let bvh = Bvh::new(mesh);
    let corners = |t: u32| mesh.triangles[t as usize].map(|v| mesh.vertices[v as usize]);
    let mut candidates = Vec::new();
    for (s, ts) in mesh.triangles.iter().enumerate() {
        let c = corners(s as u32);
        let lo = std::array::from_fn(|k| c.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min));
        let hi = std::array::from_fn(|k| c.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max));
        bvh.overlapping(lo, hi, &mut candidates);
        candidates.sort_unstable();
        for &t in &candidates {
            if t as usize <= s {
                continue;
            }
            let tt = mesh.triangles[t as usize];
            if ts.iter().any(|v| tt.contains(v)) {
                continue;
            }
            let d = corners(t);
            let crossing = (0..3)
                .find_map(|k| segment_crossing(c[k], c[(k + 1) % 3], &d))
                .or_else(|| (0..3).find_map(|k| segment_crossing(d[k], d[(k + 1) % 3], &c)));
            if let Some(p) = crossing {
                return Some((s as u32, t, p));
            }
        }
    }
    None
}

/// Disjoint sets with path halving.
struct UnionFind(Vec<usize>);

impl UnionFind {
    fn new(n: usize) -> Self {
        Self((0..n).collect())
    }
    fn root(&mut self, mut i: usize) -> usize {
        while self.0[i] != i {
            self.0[i] = self.0[self.0[i]];
            i = self.0[i];
        }
        i
    }
    fn join(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.root(a), self.root(b));
        if ra != rb {
            self.0[ra.max(rb)] = ra.min(rb);
        }
    }
}
