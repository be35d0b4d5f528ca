//! The synthetic subject-specific hip reproduces Table 2 of Anderson et al.
//! (2010) and has the intended anatomy.

use arthro::geometry::hip::{
    GeometryError, HipParams, Table2Targets, calibrate, synthesize, table2_residual,
};
use arthro::geometry::surface::{SsmLayer, Surface};
use arthro::geometry::variant::geometry_stats;

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

#[test]
fn defaults_reproduce_table2_within_one_percent() {
    let g = synthesize(&HipParams::default()).unwrap();
    let f = g.fits;
    println!(
        "femur sphere r {:.4} err {:.4} | conchoid a {:.3} b {:.3} err {:.4}",
        f.femur_sphere.radius,
        f.femur_sphere.fit_error,
        f.femur_conchoid.a,
        f.femur_conchoid.b,
        f.femur_conchoid.fit_error
    );
    println!(
        "acetabulum sphere r {:.4} err {:.4} | conchoid a {:.3} b {:.3} err {:.4}",
        f.acetabulum_sphere.radius,
        f.acetabulum_sphere.fit_error,
        f.acetabulum_conchoid.a,
        f.acetabulum_conchoid.b,
        f.acetabulum_conchoid.fit_error
    );
    assert!(rel(f.femur_sphere.radius, 25.055) < 0.01);
    assert!(rel(f.femur_sphere.fit_error, 0.182) < 0.01);
    assert!(rel(f.acetabulum_sphere.radius, 27.623) < 0.01);
    assert!(rel(f.acetabulum_sphere.fit_error, 0.531) < 0.01);
    // conchoid: a little better than the sphere for the femur (0.172 vs
    // 0.182), essentially no gain for the acetabulum (0.530 vs 0.531).
    assert!(rel(f.femur_conchoid.fit_error, 0.172) < 0.01);
    assert!(f.femur_conchoid.fit_error < f.femur_sphere.fit_error);
    assert!(f.acetabulum_conchoid.fit_error <= f.acetabulum_sphere.fit_error);
    assert!(f.acetabulum_sphere.fit_error - f.acetabulum_conchoid.fit_error < 0.005);
    assert!(
        f.femur_conchoid.b > 0.0,
        "femur conchoid elongated along n, as in Table 2"
    );
    assert!(table2_residual(&f, &Table2Targets::default()) < 0.01);
}

#[test]
fn defaults_are_a_fixed_point_of_the_calibration() {
    // The documented procedure started at the defaults stops immediately.
    let c = calibrate(&HipParams::default(), &Table2Targets::default(), 1e-3, 0).unwrap();
    assert_eq!(c.iterations, 0);
    assert!(c.max_relative_residual < 1e-3);
}

#[test]
fn calibration_recovers_targets_from_a_perturbed_start() {
    let mut p = HipParams::default();
    p.femoral_articular_radius += 0.3;
    p.acetabular_thickness_variation *= 0.8;
    p.femoral_thickness_variation *= 1.2;
    let before = table2_residual(&synthesize(&p).unwrap().fits, &Table2Targets::default());
    assert!(before > 0.01);
    let c = calibrate(&p, &Table2Targets::default(), 2e-3, 30).unwrap();
    assert!(c.max_relative_residual <= 2e-3);
    assert!(
        (c.params.femoral_articular_radius - HipParams::default().femoral_articular_radius).abs()
            < 0.02
    );
    // An impossible budget reports failure instead of a wrong answer.
    assert!(matches!(
        calibrate(&p, &Table2Targets::default(), 1e-9, 0),
        Err(GeometryError::CalibrationFailed(_))
    ));
}

#[test]
fn cartilage_thickness_gap_and_regions_are_anatomical() {
    let g = synthesize(&HipParams::default()).unwrap();
    let s = geometry_stats(&g);
    println!("{s:#?}");
    // mean thickness near 1.28 mm, varying, always positive
    assert!((s.femoral.mean - 1.28).abs() < 0.1, "{:?}", s.femoral);
    assert!((s.acetabular.mean - 1.28).abs() < 0.2, "{:?}", s.acetabular);
    assert!(s.femoral.min > 0.3 && s.acetabular.min > 0.3);
    assert!(s.femoral.std > 0.1 && s.acetabular.std > 0.3);
    // nearly congruent: touching (gap ≥ 0, ≈ 0 near the contact point),
    // small gap elsewhere
    assert!(s.gap.min >= 0.0 && s.gap.min < 0.01, "{:?}", s.gap);
    assert!(s.gap.max < 0.6 && s.gap.mean > 0.02, "{:?}", s.gap);
    let uc = g.fields.contact_direction();
    let (psi, phi) = g.frame.acetabular_polar(uc);
    assert!(
        g.lunate.contains(psi, phi),
        "rest contact lies on the lunate cartilage"
    );
    assert!(g.fields.gap(uc).abs() < 1e-12);
    assert!(uc[2] > 0.7, "contact in the superior dome");
    // fossa and notch have no cartilage; the femoral cap reaches beyond the rim
    let fossa = g.frame.acetabular_direction(0.1, 0.0);
    let notch = g
        .frame
        .acetabular_direction(70f64.to_radians(), std::f64::consts::PI);
    let (a, b) = g.frame.acetabular_polar(fossa);
    assert!(!g.lunate.contains(a, b));
    let (a, b) = g.frame.acetabular_polar(notch);
    assert!(!g.lunate.contains(a, b));
    for u in g.acetabular_directions() {
        assert!(
            g.femoral_cap.contains(u),
            "femoral cartilage covers the whole lunate"
        );
    }
    // surfaces are ordered along every ray
    for u in g.acetabular_directions().iter().step_by(7) {
        let r = |l| {
            Surface::Ssm {
                fields: g.fields.clone(),
                layer: l,
            }
            .radius(*u)
        };
        assert!(r(SsmLayer::FemoralBone) < r(SsmLayer::FemoralArticular));
        assert!(r(SsmLayer::FemoralArticular) <= r(SsmLayer::AcetabularArticular));
        assert!(r(SsmLayer::AcetabularArticular) < r(SsmLayer::AcetabularBone));
    }
}

#[test]
fn synthesis_is_deterministic_and_seeded() {
    let a = synthesize(&HipParams::default()).unwrap();
    let b = synthesize(&HipParams::default()).unwrap();
    assert_eq!(a.fits, b.fits);
    let c = synthesize(&HipParams {
        seed: 99,
        ..HipParams::default()
    })
    .unwrap();
    assert_ne!(a.fits.femur_sphere.radius, c.fits.femur_sphere.radius);
}

/// The documented calibration procedure that produced the `HipParams`
/// defaults: run with `--ignored --nocapture` and paste the printed
/// `femoral_articular_radius`, `acetabular_thickness`,
/// `femoral_thickness_variation`, `femoral_conchoid_amplitude` and
/// `acetabular_thickness_variation` (rounded to 6 decimals) into
/// `HipParams::default`.
#[test]
#[ignore = "calibration driver (≈1 min); prints the constants for HipParams::default"]
fn calibration_driver() {
    let c = calibrate(&HipParams::default(), &Table2Targets::default(), 1e-6, 60).unwrap();
    let p = &c.params;
    println!(
        "femoral_articular_radius: {:.6}",
        p.femoral_articular_radius
    );
    println!("acetabular_thickness: {:.6}", p.acetabular_thickness);
    println!(
        "femoral_thickness_variation: {:.6}",
        p.femoral_thickness_variation
    );
    println!(
        "femoral_conchoid_amplitude: {:.6}",
        p.femoral_conchoid_amplitude
    );
    println!(
        "acetabular_thickness_variation: {:.6}",
        p.acetabular_thickness_variation
    );
    println!(
        "iterations {} residual {:.2e}",
        c.iterations, c.max_relative_residual
    );
}
