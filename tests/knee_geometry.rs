//! Synthetic knee specimen and its hex mesh (Day et al. 2024 setup):
//! condyle radius vs flexion, femur positioning gap at 0°/10°/30°, hole
//! roundness and wall resolution, removed volume vs π r² depth, graft/pin
//! recess measured on the mesh, mesh validity and quality, BV/TV field,
//! seeded determinism, VTU export and typed errors.

use arthro::geometry::knee::{
    Condyle, Fill, Hole, HoleSite, KneeParams, paper_holes, place_femur, synthesize_knee,
};
use arthro::mesh::knee::{KneeMesh, KneeMeshError, KneeMeshParams, mesh_knee};
use arthro::mesh::quality::check_quality;
use arthro::mesh::vtu::write_vtu;
use std::f64::consts::PI;

fn coarse(flexion: f64, holes: &[Hole]) -> KneeMesh {
    let g = synthesize_knee(&KneeParams::default()).unwrap();
    mesh_knee(&g, holes, flexion, &KneeMeshParams::coarse()).unwrap_or_else(|e| panic!("{e}"))
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[test]
fn condyle_radius_varies_with_flexion() {
    let g = synthesize_knee(&KneeParams::default()).unwrap();
    for c in [Condyle::Medial, Condyle::Lateral] {
        let pr = g.profile(c);
        // radius of the circle through three nearby profile points
        let circ = |deg: f64| {
            let t = deg.to_radians();
            let d = 0.5f64.to_radians();
            let (a, b, e) = (pr.point(t - d), pr.point(t), pr.point(t + d));
            let (ab, be, ae) = (
                (a[0] - b[0]).hypot(a[1] - b[1]),
                (b[0] - e[0]).hypot(b[1] - e[1]),
                (a[0] - e[0]).hypot(a[1] - e[1]),
            );
            let area2 = ((b[0] - a[0]) * (e[1] - a[1]) - (e[0] - a[0]) * (b[1] - a[1])).abs();
            ab * be * ae / (2.0 * area2)
        };
        let r: Vec<f64> = [0.0, 10.0, 20.0, 30.0, 60.0, 90.0]
            .iter()
            .map(|&d| circ(d))
            .collect();
        println!("{c:?}: radius at 0/10/20/30/60/90° = {r:.2?} mm");
        assert!(r[0] >= 33.0 && r[0] <= 40.0, "distal radius {}", r[0]);
        assert!(r[5] >= 19.0 && r[5] <= 22.0, "posterior radius {}", r[5]);
        assert!(r[2] < r[1] && r[3] < r[2], "radius falls over the ramp");
        assert!((r[0] - g.sagittal_radius(c, 0.0)).abs() < 0.01);
        // posterior arc centred on the flexion axis
        let p = pr.point(80f64.to_radians());
        assert!((p[0].hypot(p[1]) - pr.posterior_radius).abs() < 1e-12);
    }
}

fn min_gap(g: &arthro::geometry::knee::KneeGeometry, km: &KneeMesh) -> f64 {
    let mut best = f64::INFINITY;
    for &(e, f) in &km.mesh.face_sets["femur_contact"] {
        for &i in &arthro::mesh::HEX_FACES[f as usize] {
            let x = km.mesh.nodes[km.mesh.elements[e][i]];
            if let Some(c) = g.plateau_at(x[0], x[1]) {
                best = best.min(x[2] - g.tibial_articular(c, x[0], x[1]));
            }
        }
    }
    best
}

#[test]
fn femur_positioning_gives_the_requested_gap() {
    let g = synthesize_knee(&KneeParams::default()).unwrap();
    for flex in [0.0, 10.0, 30.0] {
        let pl = place_femur(&g, flex).unwrap();
        // exact on the continuous surface: re-evaluate at the minimiser
        let (c, u, t) = pl.contact;
        let x = pl.apply(g.femoral_articular_point(c, u, t));
        let k = g.plateau_at(x[0], x[1]).unwrap();
        let gap = x[2] - g.tibial_articular(k, x[0], x[1]);
        let km = coarse(flex, &[]);
        let mesh_gap = min_gap(&g, &km);
        println!(
            "flexion {flex}°: t_z = {:.4} mm, contact on {c:?} at u = {u:.2} mm, θ = {:.2}°, \
             surface gap {gap:.6} mm, mesh-node gap {mesh_gap:.4} mm",
            pl.translation[2],
            t.to_degrees()
        );
        assert!((gap - 0.05).abs() < 1e-6);
        assert!((0.05 - 1e-6..0.05 + 0.03).contains(&mesh_gap), "{mesh_gap}");
        // contact point near the flexion angle (lowest point ≈ P(flexion))
        assert!((t.to_degrees() - flex).abs() < 6.0);
    }
}

#[test]
fn holes_are_round_volumes_and_recesses_match() {
    let holes = paper_holes();
    let km = coarse(10.0, &holes);
    for (i, hm) in km.holes.iter().enumerate() {
        let r = hm.hole.diameter / 2.0;
        let mut dev: f64 = 0.0;
        for col in &hm.wall_columns {
            for &n in &col[hm.bottom_level..=hm.top_level] {
                let w = sub(km.mesh.nodes[n], hm.centre);
                let a = dot(w, hm.axis);
                let radial = (dot(w, w) - a * a).max(0.0).sqrt();
                dev = dev.max((radial - r).abs());
            }
        }
        // recess on the mesh: host top vs fill top along the axis, per wall node
        let mut rec: (f64, f64) = (f64::INFINITY, f64::NEG_INFINITY);
        for col in &hm.wall_columns {
            let d = dot(
                sub(
                    km.mesh.nodes[col[hm.top_level]],
                    km.mesh.nodes[col[hm.fill_top_level]],
                ),
                hm.axis,
            );
            rec = (rec.0.min(d), rec.1.max(d));
        }
        let nominal = PI * r * r * hm.hole.depth;
        println!(
            "hole {}: {:?}, wall nodes {}, max radial deviation {dev:.2e} mm, removed {:.1} mm³ \
             (π r² depth {nominal:.1}), fill {:.1} mm³, recess on mesh {:.6}..{:.6} mm",
            i + 1,
            hm.hole.fill,
            hm.wall_columns.len(),
            hm.removed_volume,
            hm.fill_volume,
            rec.0,
            rec.1
        );
        assert!(hm.wall_columns.len() >= 16);
        assert!(dev < 0.05 * hm.hole.diameter, "{dev}");
        match hm.hole.fill {
            Fill::Empty => {
                let err = (hm.removed_volume - nominal).abs() / nominal;
                assert!(err < 0.03, "removed volume error {err}");
            }
            Fill::Graft { recess, .. } | Fill::Pin { recess, .. } => {
                assert!((rec.0 - recess).abs() < 1e-6 && (rec.1 - recess).abs() < 1e-6);
                let total = hm.removed_volume + hm.fill_volume;
                assert!(
                    (total - nominal).abs() / nominal < 0.03,
                    "{total} vs {nominal}"
                );
            }
        }
    }
    let names: Vec<&str> = km.mesh.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "femur_bone",
            "femur_cartilage",
            "tibia_cartilage",
            "tibia_bone",
            "graft_bone",
            "graft_cartilage",
            "pin"
        ]
    );
}

#[test]
fn unseated_graft_leaves_a_void_below() {
    let mut h = paper_holes()[4];
    h.depth = 10.0;
    h.fill = Fill::Graft {
        length: 8.0,
        recess: 0.5,
        bvtv: 0.7,
    };
    let km = coarse(10.0, &[h]);
    let hm = &km.holes[0];
    let r = h.diameter / 2.0;
    let expect = PI * r * r * (0.5 + 1.5);
    println!(
        "unseated graft: levels bottom {} fill bottom {} interface {:?} top {} / {}; void {:.1} mm³ \
         (π r² × 2 mm = {expect:.1}), fill {:.1} mm³ (π r² × 8 mm = {:.1})",
        hm.bottom_level,
        hm.fill_bottom_level,
        hm.graft_interface_level,
        hm.fill_top_level,
        hm.top_level,
        hm.removed_volume,
        hm.fill_volume,
        PI * r * r * 8.0
    );
    assert!(hm.fill_bottom_level > hm.bottom_level);
    assert!((hm.removed_volume - expect).abs() / expect < 0.05);
    assert!((hm.fill_volume - PI * r * r * 8.0).abs() / (PI * r * r * 8.0) < 0.03);
    assert!(check_quality(&km.mesh).unwrap().min_scaled_jacobian > 0.2);
}

#[test]
fn mesh_is_valid_with_good_quality_and_bvtv() {
    let g = synthesize_knee(&KneeParams::default()).unwrap();
    for (label, mp) in [
        ("coarse 2 mm", KneeMeshParams::coarse()),
        ("default 1 mm", KneeMeshParams::default()),
    ] {
        for (what, holes) in [("intact", vec![]), ("six holes", paper_holes())] {
            let t = std::time::Instant::now();
            let km = mesh_knee(&g, &holes, 10.0, &mp).unwrap_or_else(|e| panic!("{e}"));
            let dt = t.elapsed().as_secs_f64();
            km.mesh.validate().unwrap();
            let q = check_quality(&km.mesh).unwrap();
            println!(
                "{label}, {what}: {} nodes, {} elements {:?}, min scaled Jacobian {:.3} \
                 (mean {:.3}), max aspect {:.1}, meshed in {dt:.2} s",
                q.n_nodes,
                q.n_elements,
                q.elements_per_part,
                q.min_scaled_jacobian,
                q.mean_scaled_jacobian,
                q.max_aspect_ratio
            );
            assert!(q.min_scaled_jacobian > 0.2);
            assert_eq!(km.element_bvtv.len(), km.mesh.elements.len());
            for (e, b) in km.element_bvtv.iter().enumerate() {
                let part = &km.mesh.parts[km.mesh.element_part[e]];
                let bone = part.kind == arthro::mesh::PartKind::Bone;
                assert_eq!(b.is_some(), bone, "{}", part.name);
                if let Some(v) = b {
                    assert!((0.2..=0.9).contains(v));
                }
            }
            for s in ["femur_coupling", "tibia_fixed"] {
                assert!(!km.mesh.node_sets[s].is_empty());
            }
            for s in ["femur_contact", "tibia_contact"] {
                assert!(!km.mesh.face_sets[s].is_empty());
            }
            let fb = km.part_bvtv("femur_bone");
            let mean = fb.iter().sum::<f64>() / fb.len() as f64;
            println!("  femur_bone BV/TV mean {mean:.3}");
            assert_eq!(fb.len(), q.elements_per_part[0]);
        }
    }
}

#[test]
fn bvtv_decreases_with_depth() {
    let g = synthesize_knee(&KneeParams::default()).unwrap();
    let b: Vec<f64> = [0.0, 2.0, 5.0, 10.0, 20.0]
        .iter()
        .map(|&d| g.bvtv(d, 0.0, 0.0))
        .collect();
    println!("BV/TV at 0/2/5/10/20 mm: {b:.3?}");
    assert!(b.windows(2).all(|w| w[1] < w[0]));
}

#[test]
fn same_seed_gives_identical_nodes() {
    let p = KneeParams::default();
    let a = mesh_knee(
        &synthesize_knee(&p).unwrap(),
        &paper_holes(),
        30.0,
        &KneeMeshParams::coarse(),
    )
    .unwrap();
    let b = mesh_knee(
        &synthesize_knee(&p).unwrap(),
        &paper_holes(),
        30.0,
        &KneeMeshParams::coarse(),
    )
    .unwrap();
    assert_eq!(a.mesh.nodes.len(), b.mesh.nodes.len());
    assert!(
        a.mesh
            .nodes
            .iter()
            .zip(&b.mesh.nodes)
            .all(|(x, y)| x.iter().zip(y).all(|(u, v)| u.to_bits() == v.to_bits()))
    );
    assert_eq!(a, b);
    let q = KneeParams {
        seed: 2,
        ..KneeParams::default()
    };
    let c = mesh_knee(
        &synthesize_knee(&q).unwrap(),
        &paper_holes(),
        30.0,
        &KneeMeshParams::coarse(),
    )
    .unwrap();
    assert_ne!(a.mesh.nodes, c.mesh.nodes);
}

#[test]
fn vtu_export_and_typed_errors() {
    let km = coarse(10.0, &paper_holes());
    let mut buf = Vec::new();
    let bv = km.bvtv_field();
    write_vtu(&mut buf, &km.mesh, &[], &[("bvtv", &bv)]).unwrap();
    let path = std::env::temp_dir().join("arthro_knee_coarse_10deg.vtu");
    std::fs::write(&path, &buf).unwrap();
    println!("wrote {} ({} bytes)", path.display(), buf.len());
    let g = synthesize_knee(&KneeParams::default()).unwrap();
    let mp = KneeMeshParams::coarse();
    // overlapping patches
    let mut h = paper_holes();
    h[1].site = HoleSite {
        condyle: Condyle::Lateral,
        flexion_deg: 2.0,
        offset: -6.5,
    };
    assert!(matches!(
        mesh_knee(&g, &h, 10.0, &mp),
        Err(KneeMeshError::Hole { hole: 1, .. })
    ));
    // too deep
    let mut h = paper_holes();
    h[0].depth = 40.0;
    assert!(matches!(
        mesh_knee(&g, &h, 10.0, &mp),
        Err(KneeMeshError::Hole { hole: 0, .. })
    ));
    // bad flexion
    assert!(mesh_knee(&g, &[], f64::INFINITY, &mp).is_err());
}
