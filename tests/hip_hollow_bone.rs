//! Hollow cortical shells (`bone_support = hollow`, trabecular bone omitted
//! as in Anderson 2010, the bundled hip studies' setting): each shell is
//! meshed past the cartilage and held only along its far edge, so it bends
//! under the contact and spreads it. The backed model here is the same mesh
//! held over the femoral shell's inner and the acetabular shell's outer
//! surface.
//!
//! References: the load itself (contact force = applied force, 1e-4, the
//! runner's force-balance guard) and the backed model of the same case:
//! a hollow shell is more compliant than one backed over its whole surface,
//! so the femur must travel further, the peak pressure fall and the contact
//! area grow. The rim sets hold each shell through its thickness (their
//! positions are checked in `tests/mesh_quality.rs`). Both solves must leave no
//! acetabular (slave) node without a femoral master point.

use arthro::runner::stages::{self, BoneSupport};

const STUDY: &str = "studies/anderson2010_hip_coarse.study";

fn case(hollow: bool) -> arthro::study::Case {
    let mut src =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(STUDY))
            .unwrap();
    assert!(src.contains("    bone_support = hollow\n"));
    if !hollow {
        src = src.replace("    bone_support = hollow\n", "    bone_support = backed\n");
    }
    let study = arthro::study::check_source(&src).unwrap();
    arthro::study::expand(&study)
        .unwrap()
        .into_iter()
        .find(|c| c.name == "ssm/walking")
        .unwrap()
}

#[test]
fn hollow_shells_bend_and_spread_the_contact() {
    let (backed, hollow) = (case(false), case(true));
    let rb = stages::hip_fe_recipe(&backed).unwrap();
    let rh = stages::hip_fe_recipe(&hollow).unwrap();
    assert_eq!(rb.bone_support, BoneSupport::Backed);
    assert_eq!(rh.bone_support, BoneSupport::Hollow);

    // one mesh, the hollow case's (shells past the cartilage), both ways
    let up = stages::hip_mesh_payload(&hollow).unwrap();
    let mesh = &up.mesh;
    // rim nodes: a proper subset of the bone nodes, through each shell's
    // thickness (one bone layer: as many on the held surface as off it)
    for (rim, surface) in [
        ("femoral_bone_rim", "femoral_bone_inner"),
        ("acetabular_bone_rim", "acetabular_bone_outer"),
    ] {
        let r = &mesh.node_sets[rim];
        let s = &mesh.node_sets[surface];
        let on = r.iter().filter(|n| s.binary_search(n).is_ok()).count();
        assert!(on > 0 && 2 * on == r.len(), "{rim}: {on} of {}", r.len());
        assert!(on < s.len() / 4, "{rim}: {on} of {} nodes", s.len());
    }

    let quiet = |_: &str| {};
    let t = hollow.inputs.solver.pressure_threshold;
    let b = stages::compute_hip_fe(&up, &rb, &quiet).expect("backed solve");
    let h = stages::compute_hip_fe(&up, &rh, &quiet).expect("hollow solve");
    let (b, h) = (
        stages::with_measures(b, t).unwrap(),
        stages::with_measures(h, t).unwrap(),
    );
    for p in [&b, &h] {
        let f = p.metrics["contact_force"] / p.metrics["applied_force"];
        assert!((f - 1.0).abs() < 1e-4, "contact / applied = {f}");
        // the premise of the acetabular slave (`stages::hip_fe_model`):
        // the femoral cartilage overhangs the lunate, so every acetabular
        // node has a master point at the solution
        assert_eq!(
            p.summary["unpaired_slave_nodes"], 0,
            "of {} slave nodes",
            p.summary["slave_nodes"]
        );
    }
    let travel = |p: &arthro::runner::Product| {
        let t = &p.summary["femur_translation_mm"];
        (0..3)
            .map(|k| t[k].as_f64().unwrap().powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let (tb, th) = (travel(&b), travel(&h));
    eprintln!(
        "femur travel {tb:.4} -> {th:.4} mm; peak {:.3} -> {:.3} MPa; area {:.1} -> {:.1} mm2",
        b.metrics["peak_pressure"] * 1e-6,
        h.metrics["peak_pressure"] * 1e-6,
        b.metrics["contact_area"] * 1e6,
        h.metrics["contact_area"] * 1e6
    );
    assert!(th > 1.2 * tb, "femur travel {tb} mm backed, {th} mm hollow");
    assert!(h.metrics["peak_pressure"] < 0.95 * b.metrics["peak_pressure"]);
    assert!(h.metrics["contact_area"] > 1.05 * b.metrics["contact_area"]);
}
