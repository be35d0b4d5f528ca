//! Surface input: every refusal of a surface file with the exact
//! text a user sees, the repairs that are reported, the bundled LibHip hips
//! read as one closed shell each (the one with a known non-manifold edge is
//! refused with its edge), and no panic on any input: random bytes and
//! mutated STL (ASCII and binary), VTK and OBJ files (proptest, a few hundred
//! cases each, well under a second in all).

use arthro::geometry::trimesh::check::{CheckedSurface, check_closed_surface};
use arthro::geometry::trimesh::read::{parse_surface, parse_surface_limited, read_surface};
use arthro::geometry::trimesh::{Repair, SurfaceError};
use proptest::prelude::*;
use std::path::Path;

const TET_V: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";
const TET: [[usize; 3]; 4] = [[1, 3, 2], [1, 2, 4], [1, 4, 3], [2, 3, 4]];

/// A tetrahedron (outward) with faces `faces` (1-based), as OBJ text.
fn tet_obj(faces: &[[usize; 3]]) -> String {
    let mut s = String::from(TET_V);
    for f in faces {
        s += &format!("f {} {} {}\n", f[0], f[1], f[2]);
    }
    s
}

/// The tetrahedron as ASCII STL, each facet on 7 lines.
fn tet_stl() -> String {
    let v = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let mut s = String::from("solid tet\n");
    for f in TET {
        s += "facet normal 0 0 0\n outer loop\n";
        for i in f {
            let p: [f64; 3] = v[i - 1];
            s += &format!("  vertex {} {} {}\n", p[0], p[1], p[2]);
        }
        s += " endloop\nendfacet\n";
    }
    s + "endsolid tet\n"
}

/// A binary STL of the given triangles.
fn binary_stl(tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend_from_slice(&[0u8; 12]);
        for p in t {
            for c in p {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

fn check(file: &str, bytes: &[u8]) -> Result<CheckedSurface, SurfaceError> {
    check_closed_surface(&parse_surface(file, bytes)?)
}

fn refusal(file: &str, bytes: impl AsRef<[u8]>) -> String {
    check(file, bytes.as_ref()).unwrap_err().to_string()
}

#[test]
fn format_and_size_refusals() {
    assert_eq!(
        refusal("hip.ply", "ply"),
        "surface `hip.ply`: unknown surface format `.ply` (arthro reads .stl, .vtk and .obj)"
    );
    assert_eq!(
        refusal(
            "bad.stl",
            "solid x\nfacet normal 0 0 0\n outer loop\n  vertex 0 0 0\n  vertex 1 0\n"
        ),
        "surface `bad.stl`: not a valid ASCII STL in the facet starting at line 2: vertex f32 f32 f32, got [\"vertex\", \"1\", \"0\"]"
    );
    assert_eq!(
        refusal("empty.stl", "solid x\nendsolid x\n"),
        "surface `empty.stl`: has no triangles"
    );
    assert_eq!(
        refusal("short.stl", [0u8; 20]),
        "surface `short.stl`: not a valid binary STL: 20 bytes is shorter than a binary STL header (84) and the file does not start with `solid`"
    );
    // a header claiming 4e9 triangles: refused by its length, nothing allocated
    let mut hostile = vec![0u8; 80];
    hostile.extend_from_slice(&4_000_000_000u32.to_le_bytes());
    hostile.extend_from_slice(&[0u8; 100]);
    assert_eq!(
        refusal("big.stl", &hostile),
        "surface `big.stl`: binary STL header claims 4000000000 triangles (200000000084 bytes) but the file has 184 bytes (truncated, or not an STL)"
    );
    let one = binary_stl(&[[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]; 3]);
    assert_eq!(
        parse_surface_limited("many.stl", &one, 2)
            .unwrap_err()
            .to_string(),
        "surface `many.stl`: at least 3 triangles, more than the 2 arthro accepts (decimate the surface first)"
    );
    let nan = binary_stl(&[[[0.0; 3], [f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]]]);
    assert_eq!(
        refusal("nan.stl", &nan),
        "surface `nan.stl`: vertex 2 has a non-finite coordinate"
    );
    assert_eq!(
        refusal("bad.obj", tet_obj(&[[1, 3, 2], [1, 2, 9]])),
        "surface `bad.obj`: not a valid OBJ at line 6: face vertex index out of bounds"
    );
    let vtk_head = "# vtk DataFile Version 2.0\nt\nASCII\n";
    assert_eq!(
        refusal("x.vtk", "<?xml version=\"1.0\"?>\n<VTKFile>"),
        "surface `x.vtk`: not a valid legacy VTK at line 1: expected `# vtk DataFile Version 2.0` on the first line (arthro reads legacy VTK; XML .vtp is not read)"
    );
    assert_eq!(
        refusal("grid.vtk", format!("{vtk_head}DATASET UNSTRUCTURED_GRID\n")),
        "surface `grid.vtk`: not a valid legacy VTK at line 4: expected `DATASET POLYDATA`, found `DATASET UNSTRUCTURED_GRID` (a surface is POLYDATA)"
    );
    // a count far beyond the data is a parse error, not an allocation
    assert_eq!(
        refusal(
            "count.vtk",
            format!("{vtk_head}DATASET POLYDATA\nPOINTS 4000000000 float\n0 0 0\n")
        ),
        "surface `count.vtk`: not a valid legacy VTK: Parse error: Complete (check the counts after POINTS and POLYGONS against the data)"
    );
    assert_eq!(
        refusal(
            "index.vtk",
            format!(
                "{vtk_head}DATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 7\n"
            )
        ),
        "surface `index.vtk`: triangle 1 refers to vertex 8, but there are 3 vertices"
    );
}

#[test]
fn topology_refusals_name_the_first_bad_triangle_or_edge() {
    assert_eq!(
        refusal(
            "flat.obj",
            "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\nf 1 4 2\n"
        ),
        "surface `flat.obj`: degenerate triangle 1 (line 5): corners (0.000, 0.000, 0.000), (1.000, 0.000, 0.000), (2.000, 0.000, 0.000) enclose no area (1 degenerate triangle in all); remove them in your mesh tool"
    );
    assert_eq!(
        refusal("open.obj", tet_obj(&TET[..3])),
        "surface `open.obj`: not closed: edge (0.000, 1.000, 0.000)–(1.000, 0.000, 0.000) of triangle 1 (line 5) borders a hole (3 open edges in all); export the segmentation as a closed surface"
    );
    assert_eq!(
        refusal(
            "flip.obj",
            tet_obj(&[[1, 3, 2], [1, 2, 4], [1, 3, 4], [2, 3, 4]])
        ),
        "surface `flip.obj`: inconsistent orientation: triangle 1 (line 5) and triangle 3 (line 7) both run edge (0.000, 0.000, 0.000)–(0.000, 1.000, 0.000) the same way (one of them faces inwards); 3 edges run the same way"
    );
    // a fin: a fifth triangle on the tetrahedron's edge 1–2
    let fin = format!("{}v 0.5 -1 0.5\nf 1 2 5\nf 2 1 5\n", tet_obj(&TET));
    assert_eq!(
        refusal("fin.obj", fin),
        "surface `fin.obj`: non-manifold edge (0.000, 0.000, 0.000)–(1.000, 0.000, 0.000): 4 triangles share it (triangle 1 (line 5), triangle 2 (line 6), triangle 5 (line 10), triangle 6 (line 11)); 1 non-manifold edge in all; a cartilage surface must be a single sheet at every edge"
    );
    // two tetrahedra touching at a corner, and two apart
    let second = |dx: f64| format!("v {dx} 0 0\nv {} 0 0\nv {dx} 1 0\nv {dx} 0 1\n", dx + 1.0);
    let pair = |dx: f64| {
        let mut s = format!("{TET_V}{}", second(dx));
        for f in TET {
            s += &format!("f {} {} {}\n", f[0], f[1], f[2]);
        }
        for f in TET {
            s += &format!("f {} {} {}\n", f[0] + 4, f[1] + 4, f[2] + 4);
        }
        s
    };
    assert_eq!(
        refusal("pinch.obj", pair(1.0)),
        "surface `pinch.obj`: non-manifold vertex (1.000, 0.000, 0.000): its triangles form 2 separate fans (two sheets touch there)"
    );
    assert_eq!(
        refusal("two.obj", pair(3.0)),
        "surface `two.obj`: 2 separate closed surfaces (of 4, 4 triangles); one cartilage layer per file"
    );
    // a box whose bottom's centre is pushed up through its top
    let spike = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nv 0.5 0.5 2\n\
                 f 1 9 2\nf 2 9 3\nf 3 9 4\nf 4 9 1\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\n\
                 f 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";
    assert_eq!(
        refusal("spike.obj", spike),
        "surface `spike.obj`: self-intersecting: triangle 1 (line 10) and triangle 5 (line 14) cross at (0.750, 0.250, 1.000)"
    );
}

#[test]
fn repairs_are_reported() {
    // every face reversed: the shell is turned outwards
    let inside_out: Vec<[usize; 3]> = TET.iter().map(|f| [f[0], f[2], f[1]]).collect();
    let s = check("inv.obj", tet_obj(&inside_out).as_bytes()).unwrap();
    assert_eq!(s.repairs, vec![Repair::Reoriented]);
    assert!((s.volume - 1.0 / 6.0).abs() < 1e-12);
    assert_eq!(
        s.repairs[0].to_string(),
        "reversed every triangle (the surface was inside out: its normals pointed inwards)"
    );
    // a vertex written twice, and one nobody uses
    let dup = "# vtk DataFile Version 3.0\ntet\nASCII\nDATASET POLYDATA\nPOINTS 6 float\n\
               0 0 0 1 0 0 0 1 0 0 0 1 1 0 0 9 9 9\n\
               POLYGONS 4 16\n3 0 2 1\n3 0 4 3\n3 0 3 2\n3 1 2 3\n";
    let s = check("dup.vtk", dup.as_bytes()).unwrap();
    assert_eq!(
        s.repairs.iter().map(|r| r.to_string()).collect::<Vec<_>>(),
        [
            "merged 1 duplicate vertices",
            "dropped 1 vertices no triangle uses"
        ]
    );
    assert_eq!(s.mesh.vertices.len(), 4);
    // STL, ASCII and binary, and VTK give the same shell, nothing repaired
    let a = check("tet.stl", tet_stl().as_bytes()).unwrap();
    assert!(a.repairs.is_empty());
    let corners: Vec<[[f32; 3]; 3]> = a
        .mesh
        .triangles
        .iter()
        .map(|t| t.map(|v| a.mesh.vertices[v as usize].map(|c| c as f32)))
        .collect();
    let b = check("tet.stl", &binary_stl(&corners)).unwrap();
    assert_eq!(a.mesh, b.mesh);
    let vtk = "# vtk DataFile Version 3.0\ntet\nASCII\nDATASET POLYDATA\nPOINTS 4 double\n\
               0 0 0 1 0 0 0 1 0 0 0 1\nPOLYGONS 4 16\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
    let c = check("tet.vtk", vtk.as_bytes()).unwrap();
    assert_eq!(c.mesh, a.mesh);
}

/// The 14 bundled hips (28 files): each file is one closed shell, except
/// m2 left femoral cartilage, whose one non-manifold edge is refused by name.
/// Femoral shells are tori (the cartilage has a hole at the fovea),
/// acetabular ones spheres (the lunate is a horseshoe).
#[test]
fn bundled_libhip_surfaces() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/libhip");
    let mut read = 0;
    for m in ["m1", "m2", "m3", "m4", "m5", "m6", "m8"] {
        for side in ["l", "r"] {
            for part in ["fc", "ac"] {
                let name = format!("{m}_cg_jnt_{side}hip_{part}_wo_gap.stl");
                let raw = read_surface(&dir.join(&name), &name).unwrap();
                let checked = check_closed_surface(&raw);
                if name == "m2_cg_jnt_lhip_fc_wo_gap.stl" {
                    assert_eq!(
                        checked.unwrap_err().to_string(),
                        "surface `m2_cg_jnt_lhip_fc_wo_gap.stl`: non-manifold edge (110.207, 30.917, -564.181)–(110.354, 30.191, -562.270): 4 triangles share it (triangle 3814, triangle 3816, triangle 3817, triangle 3818); 1 non-manifold edge in all; a cartilage surface must be a single sheet at every edge"
                    );
                    continue;
                }
                let c = checked.unwrap_or_else(|e| panic!("{e}"));
                assert!(c.repairs.is_empty(), "{name}: {:?}", c.repairs);
                // a closed triangle shell of genus g: V − E + F = 2 − 2g, E = 3F/2
                let genus = if part == "fc" { 1 } else { 0 };
                assert_eq!(
                    2 * c.mesh.vertices.len() + 4 * genus,
                    c.mesh.triangles.len() + 4,
                    "{name}"
                );
                read += 1;
            }
        }
    }
    assert_eq!(read, 27);
}

// ------------------------------------------------------------- no panics

/// Parse and check: any outcome but a panic is fine.
fn exercise(file: &str, bytes: &[u8]) {
    if let Ok(raw) = parse_surface(file, bytes) {
        let _ = check_closed_surface(&raw);
    }
}

fn mutate(base: &[u8], edits: &[(usize, usize, u8, u8)]) -> Vec<u8> {
    let mut b = base.to_vec();
    for &(at, len, byte, kind) in edits {
        let at = at % (b.len() + 1);
        let end = (at + len).min(b.len());
        match kind % 4 {
            0 => {
                b.drain(at..end);
            }
            1 => b.insert(at, byte),
            2 => {
                if at < b.len() {
                    b[at] = byte;
                }
            }
            _ => {
                let piece = b[at..end].to_vec();
                b.splice(end..end, piece);
            }
        }
    }
    b
}

fn edits() -> impl Strategy<Value = Vec<(usize, usize, u8, u8)>> {
    proptest::collection::vec((0usize..4096, 0usize..64, any::<u8>(), any::<u8>()), 1..6)
}

fn vtk_tet() -> Vec<u8> {
    b"# vtk DataFile Version 3.0\ntet\nASCII\nDATASET POLYDATA\nPOINTS 4 float\n\
      0 0 0 1 0 0 0 1 0 0 0 1\nPOLYGONS 4 16\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n\
      TRIANGLE_STRIPS 1 5\n4 0 1 2 3\n"
        .to_vec()
}

/// The count of cases per property: `ARTHRO_FUZZ_CASES` (README,
/// "Reliability"), else `default`.
fn fuzz_cases(default: u32) -> u32 {
    std::env::var("ARTHRO_FUZZ_CASES")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(default)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: fuzz_cases(256), .. ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400), ext in 0usize..3) {
        exercise(["r.stl", "r.vtk", "r.obj"][ext], &bytes);
        let mut solid = b"solid ".to_vec();
        solid.extend_from_slice(&bytes);
        exercise("s.stl", &solid);
        let mut head = b"# vtk DataFile Version 2.0\nx\nASCII\nDATASET POLYDATA\n".to_vec();
        head.extend_from_slice(&bytes);
        exercise("h.vtk", &head);
    }

    #[test]
    fn mutated_files_never_panic(e in edits()) {
        exercise("m.stl", &mutate(tet_stl().as_bytes(), &e));
        let b = check("b.stl", tet_stl().as_bytes()).unwrap();
        let corners: Vec<[[f32; 3]; 3]> = b.mesh.triangles.iter()
            .map(|t| t.map(|v| b.mesh.vertices[v as usize].map(|c| c as f32))).collect();
        let bin = binary_stl(&corners);
        exercise("m.stl", &mutate(&bin, &e));
        // a mutation inside a binary STL's body keeps its length valid
        let mut body = bin.clone();
        for &(at, _, byte, _) in &e {
            let n = body.len();
            body[84 + at % (n - 84)] = byte;
        }
        exercise("m.stl", &body);
        exercise("m.vtk", &mutate(&vtk_tet(), &e));
        exercise("m.obj", &mutate(tet_obj(&TET).as_bytes(), &e));
    }
}
