//! Cross-check against CalculiX (ccx 2.20, Debian package `calculix-ccx`).
//!
//! Reference: the same mesh, materials and loads exported with
//! `arthro::fe::export::write_inp` and solved by `ccx` (C3D8, NLGEOM,
//! *HYPERELASTIC NEO HOOKE with C10 = G/2, D1 = 2/K, *ELASTIC for bone).
//! Both codes then discretise the same problem with the same fully
//! integrated trilinear brick (arthro `Formulation::Displacement`), so the
//! displacements should agree to the Newton tolerances of both codes.
//! Cases:
//! 1. two-layer block 4×4×4 mm (bone 2 mm SVK E = 500 MPa, ν = 0.3, under
//!    cartilage 2 mm neo-Hookean G = 1.37 MPa, K = 16.67 MPa), 4×4×4
//!    elements, bottom fixed, top face displaced −0.4 mm (10 % nominal),
//!    lateral faces free;
//! 2. spherical cap (gnomonic 8×8 patch, ±30°, R = 25 mm at the bone base):
//!    3 mm bone (2 layers) under 2 mm cartilage (2 layers), bone base fixed,
//!    follower pressure 1 MPa on the articular surface (CalculiX applies
//!    pressure as a follower load with NLGEOM; arthro uses
//!    `PressureKind::Follower`);
//! 3. the two-layer block compressed through a rigid plate (`*RIGID BODY`
//!    with REF/ROT nodes on the CalculiX side), plate translated
//!    (0.1, 0, −0.4) mm with its rotation fixed.
//!
//! Expected: max nodal |u_arthro − u_ccx| ≤ 1 % of max |u_ccx| (the
//! issue's acceptance criterion; the measured agreement is printed).
//! When `ccx` is missing the test fails if CI=true, otherwise it prints a
//! skip notice and returns.

#![allow(clippy::needless_range_loop)]

use crate::common;
use std::process::Command;

use arthro::fe::export::{read_dat_displacements, write_inp};
use arthro::fe::mesh::BoxMesh;
use arthro::fe::{
    ElementBlock, FacePressure, Formulation, Material, Model, PrescribedDisplacement, PressureKind,
    SolverSettings, solve,
};

fn run_ccx(model: &Model) -> Vec<[f64; 3]> {
    let dir = tempfile::tempdir().expect("temp dir");
    let inp = dir.path().join("job.inp");
    let mut f = std::fs::File::create(&inp).expect("create inp");
    write_inp(model, &mut f).expect("export");
    drop(f);
    let out = Command::new("ccx")
        .arg("-i")
        .arg("job")
        .current_dir(dir.path())
        .env("OMP_NUM_THREADS", "1")
        .output()
        .expect("run ccx");
    let dat = std::fs::read_to_string(dir.path().join("job.dat")).unwrap_or_default();
    assert!(
        out.status.success() && !dat.is_empty(),
        "ccx failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .rev()
            .take(30)
            .collect::<Vec<_>>()
            .join("\n"),
        String::from_utf8_lossy(&out.stderr)
    );
    let table = read_dat_displacements(&dat).expect("parse dat");
    let mut u = vec![[f64::NAN; 3]; model.nodes.len()];
    for (id, v) in table {
        if id >= 1 && id <= model.nodes.len() {
            u[id - 1] = v;
        }
    }
    assert!(
        u.iter().all(|v| v[0].is_finite()),
        "ccx output misses nodes"
    );
    u
}

fn compare(name: &str, model: &Model) {
    if !common::ccx_available() {
        return;
    }
    let sol =
        solve(model, &SolverSettings::default(), None).unwrap_or_else(|e| panic!("arthro: {e}"));
    let t = std::time::Instant::now();
    let uc = run_ccx(model);
    let tc = t.elapsed().as_secs_f64();
    let mut umax = 0.0f64;
    let mut dmax = 0.0f64;
    for (a, c) in sol.displacements.iter().zip(&uc) {
        let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        umax = umax.max(n);
        let d = ((a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2) + (a[2] - c[2]).powi(2)).sqrt();
        dmax = dmax.max(d);
    }
    println!(
        "{name}: max|u_ccx| = {umax:.6e} mm, max|u_arthro - u_ccx| = {dmax:.3e} mm ({:.3e} of max), arthro {} iterations, ccx {tc:.2} s",
        dmax / umax,
        sol.history.iterations.len()
    );
    assert!(
        dmax <= 0.01 * umax,
        "{name}: disagreement {dmax:e} > 1% of {umax:e}"
    );
}

fn cartilage() -> Material {
    Material::NeoHookeanUncoupled {
        shear_modulus: 1.37,
        bulk_modulus: 16.67,
    }
}

fn bone() -> Material {
    Material::StVenantKirchhoff {
        youngs_modulus: 500.0,
        poisson_ratio: 0.3,
    }
}

fn layered(mesh: &BoxMesh, bone_layers: usize) -> Vec<ElementBlock> {
    let [nx, ny, nz] = mesh.n;
    let (mut b, mut c) = (Vec::new(), Vec::new());
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let e = mesh.elements[mesh.element(i, j, k)];
                if k < bone_layers {
                    b.push(e)
                } else {
                    c.push(e)
                }
            }
        }
    }
    vec![
        ElementBlock {
            name: "bone".into(),
            elements: b,
            material: bone(),
            formulation: Formulation::Displacement,
            modulus_scale: None,
        },
        ElementBlock {
            name: "cartilage".into(),
            elements: c,
            material: cartilage(),
            formulation: Formulation::Displacement,
            modulus_scale: None,
        },
    ]
}

#[test]
fn two_layer_block_in_compression() {
    let mesh = BoxMesh::new([4, 4, 4], [4.0, 4.0, 4.0]);
    let mut model = Model {
        nodes: mesh.nodes.clone(),
        blocks: layered(&mesh, 2),
        ..Default::default()
    };
    for n in mesh.nodes_where(2, 0.0) {
        model.fix_node(n);
    }
    for n in mesh.nodes_where(2, 4.0) {
        model.prescribed.push(PrescribedDisplacement {
            node: n,
            component: 2,
            value: -0.4,
        });
    }
    compare("two-layer block", &model);
}

#[test]
fn spherical_cap_under_pressure() {
    let (n, layers) = (8usize, 4usize);
    let alpha = 30f64.to_radians();
    let radii = [25.0, 26.5, 28.0, 29.0, 30.0];
    let mesh = BoxMesh::with_map([n, n, layers], |i, j, k| {
        let u = (2.0 * i as f64 / n as f64 - 1.0) * alpha;
        let v = (2.0 * j as f64 / n as f64 - 1.0) * alpha;
        let d = [u.tan(), v.tan(), 1.0];
        let l = (d[0] * d[0] + d[1] * d[1] + 1.0).sqrt();
        [
            radii[k] * d[0] / l,
            radii[k] * d[1] / l,
            radii[k] * d[2] / l,
        ]
    });
    let blocks = layered(&mesh, 2);
    let mut model = Model {
        nodes: mesh.nodes.clone(),
        blocks,
        ..Default::default()
    };
    for j in 0..=n {
        for i in 0..=n {
            model.fix_node(mesh.node(i, j, 0));
        }
    }
    // articular surface: top faces (S2) of the last cartilage layer; block 1 holds
    // cartilage elements in (k, j, i) order starting at k = 2
    for j in 0..n {
        for i in 0..n {
            let element = (layers - 3) * n * n + j * n + i;
            model.pressures.push(FacePressure {
                block: 1,
                element,
                face: 1,
                pressure: 1.0,
                kind: PressureKind::Follower,
            });
        }
    }
    compare("spherical cap", &model);
}

#[test]
fn two_layer_block_through_rigid_plate() {
    let mesh = BoxMesh::new([4, 4, 4], [4.0, 4.0, 4.0]);
    let mut model = Model {
        nodes: mesh.nodes.clone(),
        blocks: layered(&mesh, 2),
        ..Default::default()
    };
    for n in mesh.nodes_where(2, 0.0) {
        model.fix_node(n);
    }
    let mut rb = arthro::fe::RigidBody::new("plate", [2.0, 2.0, 4.0]);
    rb.tied_nodes = mesh.nodes_where(2, 4.0);
    rb.translation = [Some(0.1), Some(0.0), Some(-0.4)];
    rb.rotation = arthro::fe::RotationBc::Prescribed([0.0; 3]);
    model.rigid_bodies.push(rb);
    compare("rigid plate", &model);
}
