//! Per-element modulus field (knee bone: E = k·BV/TV per element).
//! Reference: scaling every modulus of an element by s is the same as a
//! material with s·E. Mesh: 4×2×2 bar 4×1×1 mm, St Venant–Kirchhoff
//! E = 1000 MPa, ν = 0.3, x = 0 fixed, end load 5 N in x.
//! Checks: (1) uniform field s = 0.5 equals E = 500 exactly (bit-identical,
//! both evaluate the same products); (2) a field that halves the modulus in
//! the first half of the bar increases the tip displacement, by a ratio
//! close to the 1D estimate (1/0.5 + 1)/2 = 1.5 (±5 %, 3D end effects);
//! (3) the CalculiX export writes one material per distinct scale value.

#![allow(clippy::needless_range_loop)]

use arthro::fe::mesh::BoxMesh;
use arthro::fe::{ElementBlock, Formulation, Material, Model, NodalForce, SolverSettings, solve};

fn bar(e: f64, scale: Option<Vec<f64>>) -> (BoxMesh, Model) {
    let mesh = BoxMesh::new([4, 2, 2], [4.0, 1.0, 1.0]);
    let mut m = Model {
        nodes: mesh.nodes.clone(),
        blocks: vec![ElementBlock {
            name: "bone".into(),
            elements: mesh.elements.clone(),
            material: Material::StVenantKirchhoff {
                youngs_modulus: e,
                poisson_ratio: 0.3,
            },
            formulation: Formulation::Displacement,
            modulus_scale: scale,
        }],
        ..Default::default()
    };
    for n in mesh.nodes_where(0, 0.0) {
        m.fix_node(n);
    }
    let end = mesh.nodes_where(0, 4.0);
    for &n in &end {
        m.nodal_forces.push(NodalForce {
            node: n,
            force: [5.0 / end.len() as f64, 0.0, 0.0],
        });
    }
    (mesh, m)
}

fn tip(mesh: &BoxMesh, m: &Model) -> f64 {
    let s = solve(m, &SolverSettings::default(), None).unwrap_or_else(|e| panic!("{e}"));
    let end = mesh.nodes_where(0, 4.0);
    end.iter().map(|&n| s.displacements[n][0]).sum::<f64>() / end.len() as f64
}

#[test]
fn uniform_scale_equals_scaled_modulus() {
    let (mesh, a) = bar(1000.0, Some(vec![0.5; 16]));
    let (_, b) = bar(500.0, None);
    let (ua, ub) = (tip(&mesh, &a), tip(&mesh, &b));
    println!("scaled {ua:.12e} vs E=500 {ub:.12e}");
    assert_eq!(ua.to_bits(), ub.to_bits());
}

#[test]
fn graded_field_softens_and_exports_one_material_per_value() {
    let (mesh, uniform) = bar(1000.0, None);
    let scale: Vec<f64> = (0..16).map(|e| if e % 4 < 2 { 0.5 } else { 1.0 }).collect();
    let (_, graded) = bar(1000.0, Some(scale));
    let ratio = tip(&mesh, &graded) / tip(&mesh, &uniform);
    println!("tip ratio graded/uniform = {ratio:.4} (1D estimate 1.5)");
    assert!((ratio - 1.5).abs() < 0.075, "{ratio}");
    let mut inp = Vec::new();
    arthro::fe::export::write_inp(&graded, &mut inp).unwrap();
    let text = String::from_utf8(inp).unwrap();
    assert_eq!(text.matches("*MATERIAL").count(), 2);
    assert!(text.contains("5.00000000000E+02") && text.contains("1.00000000000E+03"));
}
