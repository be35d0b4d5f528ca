//! The surface hip: a real hip from segmented cartilage surfaces.
//!
//! * Round trip: the synthetic hip's cartilage, meshed and written as STL
//!   (binary, in LPS millimetres, shifted), read back as a surface hip gives
//!   the fits of the same mesh's bone–cartilage interface nodes to 1e-6
//!   relative (float32 coordinates: about 1e-7 of a 25 mm radius).
//! * The bundled m4 left hip: its Table-2-like fits, its mesh and the six
//!   models built on it.
//! * Refusals: wrong units, wrong side, with the exact text.

use arthro::geometry::fit::{fit_conchoid_from_sphere, fit_sphere};
use arthro::geometry::hip::{HipParams, synthesize};
use arthro::geometry::surface_hip::{
    InputFrame, LengthUnit, Side, SurfaceHip, SurfaceHipParams, surface_variant,
};
use arthro::geometry::variant::Variant;
use arthro::mesh::quality::check_quality;
use arthro::mesh::surface_hip::mesh_surface_hip;
use arthro::mesh::{HEX_FACES, HexMesh, MeshParams, mesh_hip};
use std::collections::HashMap;
use std::sync::Arc;

/// The outer boundary of the elements of `part` as a binary STL, each
/// point mapped by `to_file` (outward triangles).
fn boundary_stl(mesh: &HexMesh, part: &str, to_file: impl Fn([f64; 3]) -> [f64; 3]) -> Vec<u8> {
    let p = mesh.part_index(part).unwrap();
    let mut count: HashMap<[usize; 4], (usize, [usize; 4])> = HashMap::new();
    for (e, conn) in mesh.elements.iter().enumerate() {
        if mesh.element_part[e] != p {
            continue;
        }
        for f in HEX_FACES {
            let ids = f.map(|i| conn[i]);
            let mut key = ids;
            key.sort_unstable();
            count.entry(key).or_insert((0, ids)).0 += 1;
        }
    }
    let mut tris = Vec::new();
    let mut faces: Vec<_> = count.into_values().filter(|(n, _)| *n == 1).collect();
    faces.sort_unstable_by_key(|(_, ids)| *ids);
    for (_, ids) in faces {
        // HEX_FACES run inwards: reversed, outwards
        let v = ids.map(|n| {
            let x = to_file(mesh.nodes[n]);
            stl_io::Vertex::new(x.map(|c| c as f32))
        });
        for t in [[v[0], v[3], v[2]], [v[0], v[2], v[1]]] {
            tris.push(stl_io::Triangle {
                normal: stl_io::Normal::new([0.0; 3]),
                vertices: t,
            });
        }
    }
    let mut out = Vec::new();
    stl_io::write_stl(&mut out, tris.iter()).unwrap();
    out
}

#[test]
fn synthetic_hip_round_trip_through_stl() {
    let g = synthesize(&HipParams::default()).unwrap();
    let mesh = mesh_hip(&g, &MeshParams::coarse()).unwrap();
    // the synthetic frame is a right hip's RAS; write it as LPS, elsewhere
    let offset = [-92.5, 18.25, -356.0];
    let to_lps = |x: [f64; 3]| [-x[0] + offset[0], -x[1] + offset[1], x[2] + offset[2]];
    let fc = boundary_stl(&mesh, "femoral_cartilage", to_lps);
    let ac = boundary_stl(&mesh, "acetabular_cartilage", to_lps);
    let p = SurfaceHipParams::new(
        "fc.stl",
        "ac.stl",
        LengthUnit::Mm,
        InputFrame::Lps,
        Side::Right,
    );
    let hip = SurfaceHip::build(&p, &fc, &ac).unwrap();
    // the same fits from the mesh's own interface nodes, in f64
    let nodes = |set: &str| -> Vec<[f64; 3]> {
        mesh.node_sets[set].iter().map(|&n| mesh.nodes[n]).collect()
    };
    for (set, sphere, conchoid) in [
        (
            "femoral_interface",
            hip.fits.femur_sphere,
            hip.fits.femur_conchoid,
        ),
        (
            "acetabular_interface",
            hip.fits.acetabulum_sphere,
            hip.fits.acetabulum_conchoid,
        ),
    ] {
        let pts = nodes(set);
        let s = fit_sphere(&pts).unwrap();
        let c = fit_conchoid_from_sphere(&pts, &s).unwrap();
        assert_eq!(
            sphere.n_points,
            pts.len(),
            "{set}: every interface node fitted"
        );
        let rel = |a: f64, b: f64, scale: f64| (a - b).abs() / scale;
        assert!(
            rel(sphere.radius, s.radius, s.radius) < 1e-6,
            "{set}: {} vs {}",
            sphere.radius,
            s.radius
        );
        assert!(
            rel(sphere.fit_error, s.fit_error, s.fit_error) < 1e-6,
            "{set}: {} vs {}",
            sphere.fit_error,
            s.fit_error
        );
        assert!(
            rel(conchoid.fit_error, c.fit_error, c.fit_error) < 1e-6,
            "{set}: {} vs {}",
            conchoid.fit_error,
            c.fit_error
        );
        assert!(
            rel(conchoid.a, c.a, c.a) < 1e-6,
            "{set}: a {} vs {}",
            conchoid.a,
            c.a
        );
        // the centre, back in the file's coordinates
        let back = hip.input_point(sphere.centre);
        let want = to_lps(s.centre);
        for k in 0..3 {
            assert!(
                (back[k] - want[k]).abs() < 1e-6 * s.radius,
                "{set}: centre {back:?} vs {want:?}"
            );
        }
    }
}

fn m4_left() -> (SurfaceHipParams, Vec<u8>, Vec<u8>) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/data/libhip/");
    let f = "m4_cg_jnt_lhip_fc_wo_gap.stl";
    let a = "m4_cg_jnt_lhip_ac_wo_gap.stl";
    let p = SurfaceHipParams::new(f, a, LengthUnit::Mm, InputFrame::Lps, Side::Left);
    (
        p,
        std::fs::read(format!("{dir}{f}")).unwrap(),
        std::fs::read(format!("{dir}{a}")).unwrap(),
    )
}

/// The six models of m4 left mesh on the same cells (the same topology, as
/// the paper's models shared one mesh), without inverted elements.
#[test]
fn m4_left_six_models_share_one_mesh_topology() {
    let (p, fc, ac) = m4_left();
    let hip = Arc::new(SurfaceHip::build(&p, &fc, &ac).unwrap());
    let mp = MeshParams {
        element_size: 3.0,
        ..MeshParams::coarse()
    };
    let mut counts = Vec::new();
    for v in Variant::ALL {
        let g = surface_variant(&hip, v, None).unwrap();
        let m = mesh_surface_hip(&g, &mp).unwrap();
        let q = check_quality(&m).unwrap();
        assert!(
            q.min_scaled_jacobian > 0.3,
            "{v:?}: {}",
            q.min_scaled_jacobian
        );
        assert_eq!(m.parts[2].rigid, v == Variant::RigidBone);
        counts.push((m.nodes.len(), m.part_counts()));
    }
    assert!(counts.windows(2).all(|w| w[0] == w[1]), "{counts:?}");
}

/// Model 3 on m3 left, whose femoral bone rises up to 8.6 mm above the
/// Eq. 2 sphere beyond the acetabulum: built, with at least
/// `min_thickness` of cartilage everywhere, the sphere itself wherever it
/// leaves that much, the clamp reported, and a mesh without inverted
/// elements. m4 left's Model 3 is the plain sphere (nothing reported).
#[test]
fn smoothed_model_keeps_min_thickness_on_a_real_bone_and_says_where() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/data/libhip/");
    let f = "m3_cg_jnt_lhip_fc_wo_gap.stl";
    let a = "m3_cg_jnt_lhip_ac_wo_gap.stl";
    let p = SurfaceHipParams::new(f, a, LengthUnit::Mm, InputFrame::Lps, Side::Left);
    let read = |n: &str| std::fs::read(format!("{dir}{n}")).unwrap();
    let hip = Arc::new(SurfaceHip::build(&p, &read(f), &read(a)).unwrap());
    let g = surface_variant(&hip, Variant::SmoothedCartilage, None).unwrap();
    assert_eq!(g.floored.len(), 2, "{:?}", g.floored);
    assert!(
        g.floored[0].starts_with("Model 3: the femoral bone rises to within 0.3 mm of the Eq. 2 sphere on 959 of 11060 femoral directions (0 of them facing acetabular cartilage)"),
        "{:?}",
        g.floored
    );
    let fits = &hip.fits;
    let (cf, ca) = (fits.femur_sphere.centre, fits.acetabulum_sphere.centre);
    let sphere = arthro::geometry::surface::Surface::Sphere {
        centre: std::array::from_fn(|k| 0.5 * (cf[k] + ca[k])),
        radius: 0.5 * (fits.femur_sphere.radius + fits.acetabulum_sphere.radius),
    };
    let t = p.min_thickness;
    let mut lifted = 0;
    for &u in &hip.femoral_directions {
        let (bone, art, s) = (
            g.femoral_bone.radius(u),
            g.femoral_articular.radius(u),
            sphere.radius(u),
        );
        assert!(art - bone >= t - 1e-9, "{u:?}: {}", art - bone);
        if s - bone >= t {
            assert_eq!(art, s);
        } else {
            lifted += 1;
        }
    }
    assert_eq!(lifted, 959);
    let m = mesh_surface_hip(
        &g,
        &MeshParams {
            element_size: 3.0,
            ..MeshParams::coarse()
        },
    )
    .unwrap();
    assert!(check_quality(&m).unwrap().min_scaled_jacobian > 0.0);
    let (p4, fc, ac) = m4_left();
    let m4 = Arc::new(SurfaceHip::build(&p4, &fc, &ac).unwrap());
    let g4 = surface_variant(&m4, Variant::SmoothedCartilage, None).unwrap();
    assert!(g4.floored.is_empty(), "{:?}", g4.floored);
}

#[test]
fn wrong_units_and_side_are_refused() {
    let (p, fc, ac) = m4_left();
    // the same files in metres, read as millimetres
    let scaled = |b: &[u8]| -> Vec<u8> {
        let mut out = b[..84].to_vec();
        for tri in b[84..].chunks_exact(50) {
            out.extend_from_slice(&tri[..12]);
            for c in tri[12..48].chunks_exact(4) {
                let x = f32::from_le_bytes([c[0], c[1], c[2], c[3]]) * 1e-3;
                out.extend_from_slice(&x.to_le_bytes());
            }
            out.extend_from_slice(&tri[48..]);
        }
        out
    };
    let e = SurfaceHip::build(&p, &scaled(&fc), &scaled(&ac)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "surface `m4_cg_jnt_lhip_fc_wo_gap.stl`: femoral head radius 0.0246 mm is not a hip's (12–40 mm); with `units = m` it would be 24.6 mm"
    );
    let right = SurfaceHipParams {
        side: Side::Right,
        ..p.clone()
    };
    let e = SurfaceHip::build(&right, &fc, &ac).unwrap_err();
    assert_eq!(
        e.to_string(),
        "surface `m4_cg_jnt_lhip_fc_wo_gap.stl`: `side = right`, but the femoral cartilage faces the patient's right (RAS x = 0.63), as a left hip's does: check `side` and `frame`"
    );
    let ras = SurfaceHipParams {
        frame: InputFrame::Ras,
        ..p
    };
    let e = SurfaceHip::build(&ras, &fc, &ac).unwrap_err();
    assert_eq!(
        e.to_string(),
        "surface `m4_cg_jnt_lhip_fc_wo_gap.stl`: `side = left`, but the femoral cartilage faces the patient's left (RAS x = -0.63), as a right hip's does: check `side` and `frame`"
    );
}

#[test]
fn loads_of_a_left_hip_are_mirrored() {
    let f = [-0.276, 0.096, 0.956];
    assert_eq!(Side::Right.load_to_specimen(f), f);
    assert_eq!(Side::Left.load_to_specimen(f), [0.276, 0.096, 0.956]);
}

/// A study of m4 left with its files at `fc` and `ac`, one model and one
/// activity, coarse.
fn m4_study(fc: &std::path::Path, ac: &std::path::Path) -> arthro::study::Study {
    arthro::study::check_source(&format!(
        "study m4 {{}}\n\
         material cartilage = neo_hookean {{ G = 13.6 MPa, incompressible }}\n\
         material cortical = elastic {{ E = 17 GPa, nu = 0.29 }}\n\
         specimen hip = surface_hip {{\n\
             femoral_cartilage = \"{}\"\n\
             acetabular_cartilage = \"{}\"\n\
             frame = lps, side = left, body_weight = 836 N\n\
             cartilage = cartilage, bone = cortical\n\
         }}\n\
         variant ssm = subject_specific\n\
         load walking = walking {{ magnitude = 238 %BW, direction = (-0.276, 0.096, 0.956) }}\n\
         mesh {{ element_size = 3 mm, cartilage_layers = 2, bone_layers = 1 }}\n\
         solver {{ method = fe, pressure_threshold = 0.1 MPa, load_steps = 4 }}\n",
        fc.display(),
        ac.display()
    ))
    .unwrap()
}

/// The real coarse SSM under walking through the runner (the
/// `anderson2010_hip_real` study's first case): the contact carries the
/// load (the solve fails beyond `FORCE_BALANCE`, 1e-4 of it), the load is
/// mirrored into the left hip's frame, and the files' bytes are in the key:
/// an edited file header (same geometry) recomputes the geometry, the same
/// bytes hit. Cost: one coarse FE solve, about 12 s in release.
#[test]
fn real_hip_solves_through_the_runner_and_files_key_it() {
    use arthro::runner::stages::StandardPipeline;
    use arthro::runner::{RunOptions, Status, run};
    use arthro::stage::Stage;
    let dir = tempfile::tempdir().unwrap();
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/libhip");
    let fc = dir.path().join("fc.stl");
    let ac = dir.path().join("ac.stl");
    std::fs::copy(data.join("m4_cg_jnt_lhip_fc_wo_gap.stl"), &fc).unwrap();
    std::fs::copy(data.join("m4_cg_jnt_lhip_ac_wo_gap.stl"), &ac).unwrap();
    let study = m4_study(&fc, &ac);
    let options = RunOptions {
        jobs: 2,
        only: None,
        quiet: true,
        cache_dir: dir.path().join("cache"),
    };
    let report = run(&study, &StandardPipeline, &options).unwrap();
    let case = &report.cases[0];
    for s in &case.stages {
        assert_eq!(s.status, Status::Computed, "{:?}", s.stage);
    }
    let m = case.metrics();
    // 238 %BW of 836 N along the study's direction
    let applied = 2.38 * 836.0;
    assert!(
        (m["applied_force"] - applied).abs() < 1e-3 * applied,
        "{m:?}"
    );
    let applied = m["applied_force"];
    assert!(
        (m["contact_force"] - applied).abs() <= 1e-4 * applied,
        "{m:?}"
    );
    let solve = &case.stages[2].summary;
    let f: [f64; 3] = serde_json::from_value(solve["force_specimen_frame_n"].clone()).unwrap();
    let p: [f64; 3] = serde_json::from_value(solve["force_pelvis_frame_n"].clone()).unwrap();
    assert!(p[0] < 0.0 && p[2] > 0.0, "{p:?}");
    assert_eq!(f, [-p[0], p[1], p[2]]);
    assert!(solve["assumption"].as_str().unwrap().contains("mirrored"));
    // a real hip's contact: MPa peaks, a patch of hundreds of mm²
    assert!((2e6..2e7).contains(&m["peak_pressure"]), "{m:?}");
    assert!((3e-4..3e-3).contains(&m["contact_area"]), "{m:?}");
    let geometry_key = case.stages[0].key;

    // the same bytes: every stage hits
    let again = run(&study, &StandardPipeline, &options).unwrap();
    assert!(
        again.cases[0]
            .stages
            .iter()
            .all(|s| s.status == Status::Hit)
    );
    // another STL header, the same triangles: the geometry is computed again
    let mut bytes = std::fs::read(&fc).unwrap();
    bytes[..8].copy_from_slice(b"EDITED  ");
    std::fs::write(&fc, &bytes).unwrap();
    let edited = run(&study, &arthro::runner::export::MeshesOnly, &options).unwrap();
    let g = &edited.cases[0].stages[0];
    assert_eq!(g.stage, Stage::Geometry);
    assert_eq!(g.status, Status::Computed);
    assert_ne!(g.key, geometry_key);
}
