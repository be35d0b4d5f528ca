//! Development harness, ignored by default: the FE contact solve of one
//! coarse hip case (subject-specific model, walking). In this version it
//! does not converge (Newton stalls near load factor 0.24 after cut-backs on
//! the 3 mm mesh), so the runner reports hip FE pressures as not computable.
//! Run with `cargo test --release --test hip_fe_contact -- --ignored --nocapture`.

use arthro::runner::stages::{self, GeometryPayload, HipMeshPayload};

#[test]
#[ignore = "the hip FE contact solve does not converge yet"]
fn coarse_ssm_walking_hip_fe_contact() {
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/studies/anderson2010_hip_coarse.study"
    ))
    .unwrap();
    let study = arthro::study::check_source(&src).unwrap();
    let case = arthro::study::expand(&study)
        .into_iter()
        .find(|c| c.name == "ssm/walking")
        .unwrap();
    let geometry = stages::compute_geometry(&stages::geometry_recipe(&case)).unwrap();
    let payload: GeometryPayload = serde_json::from_slice(&geometry.payload).unwrap();
    let (_, hex) = stages::compute_mesh(&payload, &stages::mesh_recipe(&case)).unwrap();
    let up = HipMeshPayload {
        geometry: payload,
        mesh: hex,
    };
    let recipe = stages::hip_fe_recipe(&case).unwrap();
    let progress = |line: &str| eprintln!("{line}");
    let product = stages::compute_hip_fe(&up, &recipe, &progress).expect("hip FE contact solve");
    eprintln!("{:#?}", product.metrics);
    let f = product.metrics["contact_force"] / product.metrics["applied_force"];
    assert!(
        (f - 1.0).abs() < 1e-3,
        "contact force / applied force = {f}"
    );
}
