//! Force control from an initial gap, on the peers' benchmark
//! (`/work/shared/reference/peers.md`).
//!
//! Problem: rigid sphere R = 25 mm on a 1.5 mm neo-Hookean layer bonded to
//! a rigid base, G = 13.6 MPa, K = 675.5 MPa (uncoupled form, CalculiX
//! NEO HOOKE C10 = 6.8, D1 = 2/K), mean-dilatation hex8 (locking-free,
//! like FEBio's three-field hex8), quarter model 12 × 12 mm with symmetry
//! planes x = 0, y = 0, 20 × 20 × 4 elements, 500 N on the quarter
//! (2000 N total). The sphere starts 0.1 mm *above* the layer and is
//! loaded by a force through its rigid body (x, y translations and the
//! rotation fixed by symmetry): singular stiffness before contact.
//! Scheme under test (see `arthro::contact::force_control`): geometric
//! gap closure along the load + relaxing grounding spring removed at λ = 1.
//! Checks:
//! * converges without any user tuning; the residual spring force at the
//!   end is below 1e-6 of the load (it is relaxed to 1e-8 by default);
//! * contact force = applied load within 0.1%;
//! * the force-controlled state equals the displacement-controlled state at
//!   the same indentation: re-solving with the sphere centre *prescribed*
//!   at the indentation found must give 500 N within 0.1% (that is the
//!   test that the spring left no bias);
//! * penalty 2000 MPa/mm (matched to the peers): indentation within 1.5%
//!   of the peers' 0.4525–0.4554 mm (20×20×4), full-model contact area
//!   within 10% of 83.4 mm² (areas are counted differently: ours is the
//!   tributary area of nodes with p > 0; the peers' 83.4 mm² matches our
//!   *reference*-configuration area — the current area is ~13% larger at
//!   this 30% compression, both are printed), peak (Cauchy, force / current
//!   area) pressure within 10% of 48.9–50.8 MPa and within 10% of −σ_zz
//!   of the top element on the axis (continuum cross-check). Lesson kept
//!   in the docs: the nominal pressure (force / reference area) is ~1.5×
//!   the Cauchy value here; reporting it would have looked like a 45%
//!   disagreement with the peers. Also run with augmented Lagrangian
//!   (penetration < 1 µm), which removes the penalty dependence.

use crate::common;

use arthro::contact::indentation::Indentation;
use arthro::contact::{
    Augmentation, ContactParameters, GroundingSpring, NodeToSegment, Penalty, RigidSphere, Side,
};
use arthro::fe::{
    Contribution, ElementBlock, Formulation, Material, Model, RigidBody, RotationBc,
    SolverSettings, solve_with,
};
use common::*;
use std::time::Instant;

const R: f64 = 25.0;
const H: f64 = 1.5;
const GAP0: f64 = 0.1;
const LOAD: f64 = 500.0;

/// The peers' 20 × 20 × 4 quarter model as the library builds it
/// ([`Indentation::model`]): the layer, its top faces and the sphere's
/// centre node, tied to rigid body 0 that carries the quarter's 500 N,
/// `GAP0` above the layer.
fn layer() -> (Model, Vec<(usize, usize, usize)>, usize) {
    let p = Indentation::peers(20, 4);
    assert_eq!((p.radius, p.thickness, p.gap), (R, H, GAP0));
    assert_eq!(p.force / p.copies(), LOAD);
    p.model().unwrap()
}

struct Run {
    indentation: f64,
    area: f64,
    area_ref: f64,
    peak: f64,
    force: f64,
    spring: f64,
    iterations: usize,
    factorisations: usize,
    steps: usize,
    seconds: f64,
    top_szz: f64,
}

fn force_controlled(params: &ContactParameters) -> Run {
    force_controlled_with(params, &SolverSettings::default())
}

fn force_controlled_with(params: &ContactParameters, settings: &SolverSettings) -> Run {
    let (m, faces, c) = layer();
    let mut sphere = RigidSphere::new(&m, &faces, c, R, params).unwrap();
    let moved = sphere.close_gap_along(&m, m.rigid_bodies[0].force).unwrap();
    assert!((moved - GAP0).abs() < 1e-12, "gap closure moved {moved}");
    let spring = GroundingSpring::automatic(&m, 0, sphere.node_stiffness()).unwrap();
    let extras: [&dyn Contribution; 2] = [&sphere, &spring];
    let t0 = Instant::now();
    let sol = solve_with(&m, settings, &extras, None).unwrap();
    let seconds = t0.elapsed().as_secs_f64();
    let res = sphere.results(&m, &sol.displacements).unwrap();
    let centre_now = sphere.centre_position(&m, &sol.displacements).unwrap();
    let f = spring.residual_force();
    let mut prof: Vec<(f64, f64)> = res
        .slave
        .iter()
        .filter(|s| m.nodes[s.node][1] == 0.0)
        .map(|s| (m.nodes[s.node][0], (s.pressure * 10.0).round() / 10.0))
        .collect();
    prof.sort_by(|a, b| a.0.total_cmp(&b.0));
    println!("pressure along y = 0: {prof:?}");
    // continuum cross-check of the peak: −σ_zz of the top element at the axis
    let szz = -sol.elements[20 * 20 * 3].cauchy[2];
    println!(
        "reference contact area (full) {:.2} mm², peak nominal pressure {:.2} MPa",
        4.0 * res.reference_contact_area,
        res.slave
            .iter()
            .fold(0.0f64, |a, s| a.max(s.nominal_pressure))
    );
    Run {
        indentation: H + R - centre_now[2],
        area: 4.0 * res.contact_area,
        area_ref: 4.0 * res.reference_contact_area,
        peak: res.max_pressure,
        force: -res.total_force[2],
        spring: (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt(),
        iterations: sol.history.iterations.len(),
        factorisations: sol.history.numeric_factorizations,
        steps: sol.history.steps.len(),
        seconds,
        top_szz: szz,
    }
}

fn displacement_controlled(params: &ContactParameters, indentation: f64) -> f64 {
    let (mut m, faces, c) = layer();
    // the centre prescribed instead of carried by the rigid body
    m.rigid_bodies.clear();
    m.nodes[c] = [0.0, 0.0, H + R];
    prescribe(&mut m, c, 0, 0.0);
    prescribe(&mut m, c, 1, 0.0);
    prescribe(&mut m, c, 2, -indentation);
    let sphere = RigidSphere::new(&m, &faces, c, R, params).unwrap();
    let extras: [&dyn Contribution; 1] = [&sphere];
    let sol = solve_with(&m, &SolverSettings::default(), &extras, None).unwrap();
    -sphere.results(&m, &sol.displacements).unwrap().total_force[2]
}

/// Augmented Lagrangian to a 1 µm gap tolerance (penalty-independent).
fn augmented_lagrangian() -> ContactParameters {
    ContactParameters {
        augmentation: Some(Augmentation {
            gap_tolerance: 1e-3,
            max_updates: 30,
        }),
        ..Default::default()
    }
}

fn report(name: &str, r: &Run) {
    println!(
        "{name}: indentation {:.4} mm, area {:.2} mm², peak {:.2} MPa, contact force {:.4} N \
         (quarter), spring residual {:.2e} N, {} Newton iterations / {} steps, {:.2} s; \
         −σzz of the top axis element {:.2} MPa",
        r.indentation,
        r.area,
        r.peak,
        r.force,
        r.spring,
        r.iterations,
        r.steps,
        r.seconds,
        r.top_szz
    );
}

#[test]
fn peers_benchmark_force_control_from_gap() {
    let penalty = ContactParameters {
        penalty: Penalty::Value(2000.0),
        ..Default::default()
    };
    let r = force_controlled(&penalty);
    report("penalty 2000", &r);
    assert!(r.spring <= 1e-6 * LOAD, "spring residual {}", r.spring);
    assert!((r.force - LOAD).abs() <= 1e-3 * LOAD, "force {}", r.force);
    assert!(r.indentation > 0.4525 * 0.985 && r.indentation < 0.4554 * 1.015);
    assert!(
        (r.area_ref / 83.4 - 1.0).abs() < 0.10,
        "area {}",
        r.area_ref
    );
    assert!(
        r.peak > 48.9 * 0.9 && r.peak < 50.8 * 1.1,
        "peak {}",
        r.peak
    );
    // peak: see the header — checked against the continuum stress, not the peers
    assert!(
        (r.peak / r.top_szz - 1.0).abs() < 0.10,
        "peak {} vs σzz {}",
        r.peak,
        r.top_szz
    );
    // no bias left by the stabilisation
    let f = displacement_controlled(&penalty, r.indentation);
    println!("displacement control at that indentation: {f:.4} N");
    assert!(
        (f - LOAD).abs() <= 1e-3 * LOAD,
        "displacement-controlled force {f}"
    );
}

/// Lagged factorisation (`SolverSettings::factor_reuse`) against the exact
/// Newton method it stands in for: on the peers' benchmark with augmented
/// Lagrangian, Newton–Krylov that keeps a factorised tangent for up to 4
/// iterations must reach the state of Newton–Krylov that refactorises
/// every iteration (same indentation and contact force to 1e-6, far below
/// any physical tolerance; both stop at a relative residual of 1e-8), with
/// fewer factorisations.
#[test]
fn lagged_factorisation_reaches_the_exact_newton_state() {
    let al = augmented_lagrangian();
    let exact = SolverSettings {
        krylov_iterations: 10,
        ..Default::default()
    };
    let lagged = SolverSettings {
        factor_reuse: 4,
        ..exact.clone()
    };
    let a = force_controlled_with(&al, &exact);
    let b = force_controlled_with(&al, &lagged);
    report("refactorised every iteration", &a);
    report("lagged factorisation", &b);
    println!(
        "numeric factorisations: {} (every iteration) vs {} (lagged)",
        a.factorisations, b.factorisations
    );
    for (what, x, y, tol) in [
        ("indentation", a.indentation, b.indentation, 1e-6),
        ("contact force", a.force, b.force, 1e-6),
        ("peak pressure", a.peak, b.peak, 1e-5),
    ] {
        assert!((x - y).abs() <= tol * x.abs(), "{what}: {x} vs {y}");
    }
    assert!(
        b.factorisations < a.factorisations,
        "lagged {} ≥ exact {} factorisations",
        b.factorisations,
        a.factorisations
    );
}

#[test]
fn the_hip_newton_safeguards_reach_the_exact_newton_state() {
    // reference: the same benchmark solved by plain Newton–Krylov. The
    // hip's safeguards (stall cut-back, residual merit, descent fallback,
    // bracketing line search) only choose the path to the solution, so
    // the converged state must agree to the augmented Lagrangian's gap
    // tolerance (1 µm: the multipliers are updated at the end of each
    // load step, and the steps differ once an increment is cut back) and
    // balance the load to the solver's tolerance
    let al = augmented_lagrangian();
    let exact = SolverSettings {
        krylov_iterations: 10,
        ..Default::default()
    };
    let guarded = SolverSettings {
        factor_reuse: 4,
        stall_window: 5,
        residual_merit: true,
        descent_fallback: true,
        bracketing_line_search: true,
        ..exact.clone()
    };
    let a = force_controlled_with(&al, &exact);
    let b = force_controlled_with(&al, &guarded);
    report("plain Newton-Krylov", &a);
    report("with the hip's safeguards", &b);
    let gap_tol = al.augmentation.unwrap().gap_tolerance;
    assert!(
        (a.indentation - b.indentation).abs() <= gap_tol,
        "indentation: {} vs {} mm",
        a.indentation,
        b.indentation
    );
    assert!(
        (a.force - b.force).abs() <= 1e-6 * a.force,
        "force: {} vs {}",
        a.force,
        b.force
    );
    // the same bound carried to the peak, which grows about linearly with
    // the indentation: gap tolerance / indentation (2.3e-3) relative
    let rel = gap_tol / a.indentation;
    assert!(
        (a.peak - b.peak).abs() <= rel * a.peak,
        "peak: {} vs {}",
        a.peak,
        b.peak
    );
}

#[test]
fn peers_benchmark_augmented_lagrangian() {
    let al = augmented_lagrangian();
    let r = force_controlled(&al);
    report("augmented Lagrangian", &r);
    assert!(r.spring <= 1e-6 * LOAD, "spring residual {}", r.spring);
    assert!((r.force - LOAD).abs() <= 1e-3 * LOAD, "force {}", r.force);
    assert!(
        (r.peak / r.top_szz - 1.0).abs() < 0.10,
        "peak {} vs σzz {}",
        r.peak,
        r.top_szz
    );
    // stiffer than the penalty runs (no penalty compliance): smaller indentation
    assert!(
        r.indentation < 0.4525 && r.indentation > 0.40,
        "indentation {}",
        r.indentation
    );
}

/// Meshed rigid punch (a `Material::Rigid` block, like a rigid femur;
/// 1.25 × 1.25 mm, overhanging) 0.05 mm above an elastic block (1 × 1 × 1 mm, 4 × 4 × 2, E = 2 MPa, ν = 0.3, on
/// rollers), loaded by 0.01 N through its rigid body (z free; x, y and the
/// rotation fixed — frictionless flat-on-flat contact has no tangential
/// stiffness at all). Node-to-segment, slave = elastic top (finer),
/// master = punch bottom (2 × 2 faces). Exact solution: homogeneous
/// uniaxial stress, uniform nominal pressure F/A. Checks: the ray-cast
/// closure moves the punch by exactly the gap (flat faces: 1e-12); the
/// pressure is uniform within 1e-6; the contact force equals the load
/// within 0.1%; the spring residual is below 1e-6 of the load.
#[test]
fn meshed_rigid_punch_force_control_from_gap() {
    let block = tensor_mesh(
        &uniform(0.0, 1.0, 4),
        &uniform(0.0, 1.0, 4),
        &uniform(0.0, 1.0, 2),
    );
    // the punch overhangs the block so the block's laterally expanding top
    // stays under it
    let punch = tensor_mesh(
        &uniform(0.0, 1.25, 2),
        &uniform(0.0, 1.25, 2),
        &uniform(1.05, 1.3, 1),
    );
    let mut m = Model::default();
    let ob = add_block(
        &mut m,
        &block,
        "block",
        Material::NeoHookean {
            bulk_modulus: 2.0 / 1.2,
            shear_modulus: 2.0 / 2.6,
        },
        Formulation::Displacement,
    );
    let op = m.nodes.len();
    m.nodes.extend_from_slice(&punch.nodes);
    m.blocks.push(ElementBlock {
        name: "punch".into(),
        elements: punch.elements.iter().map(|e| e.map(|n| n + op)).collect(),
        material: Material::Rigid { body: 0 },
        formulation: Formulation::Displacement,
        modulus_scale: None,
    });
    let mut rb = RigidBody::new("punch", [0.5, 0.5, 1.05]);
    rb.translation = [Some(0.0), Some(0.0), None];
    rb.rotation = RotationBc::Prescribed([0.0; 3]);
    let load = 0.01;
    rb.force = [0.0, 0.0, -load];
    m.rigid_bodies.push(rb);
    for n in nodes_at(&block, ob, 2, 0.0) {
        prescribe(&mut m, n, 2, 0.0);
    }
    for n in nodes_at(&block, ob, 0, 0.0) {
        prescribe(&mut m, n, 0, 0.0);
    }
    for n in nodes_at(&block, ob, 1, 0.0) {
        prescribe(&mut m, n, 1, 0.0);
    }
    let slave = top_faces(&block, 0, 0);
    let master = bottom_faces(&punch, 1, 0);
    let mut c = NodeToSegment::new(&m, &slave, &master, &ContactParameters::default()).unwrap();
    let t = c
        .close_gap_along(&m, Side::Master, [0.0, 0.0, -1.0])
        .unwrap();
    assert!((t - 0.05).abs() < 1e-12, "closure {t}");
    let spring = GroundingSpring::automatic(&m, 0, c.node_stiffness()).unwrap();
    let extras: [&dyn Contribution; 2] = [&c, &spring];
    let sol = solve_with(&m, &SolverSettings::default(), &extras, None).unwrap();
    let res = c.results(&m, &sol.displacements).unwrap();
    // force on the slave (elastic block) points down
    let fz = -res[0].total_force[2];
    let f = spring.residual_force();
    let fs = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    let spread = res[0]
        .slave
        .iter()
        .map(|s| (s.nominal_pressure - load).abs() / load)
        .fold(0.0, f64::max);
    println!(
        "punch: closure {t:.6} mm, contact force {fz:.6e} N, pressure spread {spread:.2e}, \
         spring residual {fs:.2e} N ({} relaxations), {} Newton iterations / {} steps",
        spring.relaxations(),
        sol.history.iterations.len(),
        sol.history.steps.len()
    );
    assert!((fz - load).abs() < 1e-3 * load);
    assert!(spread < 1e-6);
    assert!(fs < 1e-6 * load);
}
