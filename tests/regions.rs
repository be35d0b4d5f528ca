//! Anatomical regions of the acetabular articular surface mesh.

use arthro::geometry::hip::{HipParams, synthesize};
use arthro::geometry::region::{Quadrant, acetabular_region};
use arthro::mesh::{MeshParams, mesh_hip};

#[test]
fn articular_nodes_classify_into_all_quadrants_and_avoid_the_notch() {
    let g = synthesize(&HipParams::default()).unwrap();
    let m = mesh_hip(&g, &MeshParams::coarse()).unwrap();
    let mut counts = std::collections::HashMap::new();
    let (mut ant, mut post) = (0, 0);
    for &n in &m.node_sets["acetabular_articular"] {
        let r = acetabular_region(&g, m.nodes[n]).unwrap();
        // mesh nodes lie on the closed lunate (boundary nodes included)
        assert!(r.polar_deg <= g.params.rim_deg + 1e-9);
        let from_notch = (r.azimuth_deg - 180.0).abs();
        assert!(
            from_notch >= 0.5 * g.params.notch_width_deg - 1e-6,
            "node {n} in the notch"
        );
        assert!((0.0..12.0).contains(&r.clock_hours));
        *counts.entry(r.quadrant).or_insert(0usize) += 1;
        if r.anterior { ant += 1 } else { post += 1 }
    }
    for q in [
        Quadrant::AnteroSuperior,
        Quadrant::AnteroInferior,
        Quadrant::PosteroInferior,
        Quadrant::PosteroSuperior,
    ] {
        assert!(
            counts.get(&q).copied().unwrap_or(0) > 10,
            "{q:?}: {counts:?}"
        );
    }
    // the horseshoe is symmetric in azimuth about the notch: balanced halves
    let ratio = ant as f64 / post as f64;
    assert!(
        (0.8..1.25).contains(&ratio),
        "{ant} anterior vs {post} posterior"
    );
    // the rest contact point (superior dome) is classified superior, on cartilage
    let u = g.fields.contact_direction();
    let r = acetabular_region(&g, [27.0 * u[0], 27.0 * u[1], 27.0 * u[2]]).unwrap();
    assert!(
        r.superior && r.on_cartilage && (r.polar_deg - g.params.contact_polar_deg).abs() < 1e-9
    );
}
