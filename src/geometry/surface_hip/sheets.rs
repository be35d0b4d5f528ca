//! A closed cartilage shell split into its two sheets about the head
//! centre (module docs of [`super`], "Sheets"): the triangles facing the
//! centre and the others, each checked to be one connected piece.

use super::*;

/// Triangles whose unit normal is within this cosine of tangential to the
/// ray from the centre are wall, in neither sheet (a layer's side wall,
/// where a cut-off layer has one, lies along the rays and is never crossed).
pub const WALL_COS: f64 = 0.1;

/// A shell's two sheets about the origin: (inner, outer) triangle lists.
pub(super) fn split(mesh: &TriMesh) -> (Vec<usize>, Vec<usize>) {
    let mut inner = Vec::new();
    let mut outer = Vec::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let p = tri.map(|v| mesh.vertices[v as usize]);
        let n = super::super::hip::cross(
            [p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]],
            [p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]],
        );
        let c: [f64; 3] = std::array::from_fn(|k| (p[0][k] + p[1][k] + p[2][k]) / 3.0);
        let s = dot(n, c) / (norm(n) * norm(c));
        if s < -WALL_COS {
            inner.push(t)
        } else if s > WALL_COS {
            outer.push(t)
        }
    }
    (inner, outer)
}

/// The sub-mesh of `tris` (vertices renumbered in order of use).
pub(super) fn submesh(mesh: &TriMesh, tris: &[usize]) -> TriMesh {
    let mut map = vec![u32::MAX; mesh.vertices.len()];
    let mut out = TriMesh::default();
    for &t in tris {
        let tri = mesh.triangles[t].map(|v| {
            if map[v as usize] == u32::MAX {
                map[v as usize] = out.vertices.len() as u32;
                out.vertices.push(mesh.vertices[v as usize]);
            }
            map[v as usize]
        });
        out.triangles.push(tri);
    }
    out
}

/// Edge-connected pieces of a triangle mesh, largest first (triangle counts).
pub(super) fn pieces(mesh: &TriMesh) -> Vec<usize> {
    let n = mesh.triangles.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let mut by_edge: std::collections::HashMap<(u32, u32), usize> = Default::default();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let e = (a.min(b), a.max(b));
            if let Some(&s) = by_edge.get(&e) {
                let (ra, rb) = (root(&mut parent, s), root(&mut parent, t));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
            } else {
                by_edge.insert(e, t);
            }
        }
    }
    let mut count: std::collections::BTreeMap<usize, usize> = Default::default();
    for t in 0..n {
        *count.entry(root(&mut parent, t)).or_default() += 1;
    }
    let mut sizes: Vec<usize> = count.into_values().collect();
    sizes.sort_unstable_by(|a, b| b.cmp(a));
    sizes
}

pub(super) fn area(mesh: &TriMesh) -> f64 {
    super::super::trimesh::check::area_volume(mesh).0
}

/// Read, check and place one shell: its checked surface in RAS mm.
pub(super) fn read_shell(
    file: &str,
    bytes: &[u8],
    p: &SurfaceHipParams,
) -> Result<(CheckedSurface, TriMesh), SurfaceHipError> {
    let raw = parse_surface(file, bytes)?;
    let checked = check_closed_surface(&raw)?;
    let r = p.frame.rotation();
    let s = p.units.to_mm();
    let mesh = TriMesh {
        vertices: checked
            .mesh
            .vertices
            .iter()
            .map(|&v| rotate(&r, v.map(|c| c * s)))
            .collect(),
        triangles: checked.mesh.triangles.clone(),
    };
    Ok((checked, mesh))
}

pub(super) fn translate(mesh: &mut TriMesh, c: [f64; 3]) {
    for v in &mut mesh.vertices {
        for k in 0..3 {
            v[k] -= c[k];
        }
    }
}

/// The two sheets of a shell about the origin as (inner, outer), each one
/// connected piece.
pub(super) fn sheets(file: &str, mesh: &TriMesh) -> Result<(TriMesh, TriMesh), SurfaceHipError> {
    let (inner, outer) = split(mesh);
    let (inner, outer) = (submesh(mesh, &inner), submesh(mesh, &outer));
    for (name, s) in [("inner", &inner), ("outer", &outer)] {
        let p = pieces(s);
        if p.len() != 1 {
            return Err(SurfaceHipError::Split {
                file: file.to_string(),
                reason: format!(
                    "its {name} sheet (triangles facing {} the centre) has {} pieces ({} triangles); the centre may lie outside the head, or the layer folds over",
                    if name == "inner" {
                        "towards"
                    } else {
                        "away from"
                    },
                    p.len(),
                    p.iter()
                        .map(|n| n.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
    }
    Ok((inner, outer))
}

/// The normalised mean of unit directions.
pub(super) fn mean_direction(dirs: &[[f64; 3]]) -> [f64; 3] {
    let s: [f64; 3] = std::array::from_fn(|k| dirs.iter().map(|u| u[k]).sum::<f64>());
    let l = norm(s);
    if l > 0.0 {
        s.map(|c| c / l)
    } else {
        [0.0, 0.0, 1.0]
    }
}
