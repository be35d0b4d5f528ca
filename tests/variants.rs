//! The six model variants of Anderson et al. (2010).

use std::sync::OnceLock;

use arthro::geometry::hip::{GeometryError, HipGeometry, HipParams, fit_hip, synthesize};
use arthro::geometry::variant::{
    Variant, apply_variant, eq1_thickness, eq2_radius, geometry_stats,
};

fn ssm() -> &'static HipGeometry {
    static G: OnceLock<HipGeometry> = OnceLock::new();
    G.get_or_init(|| synthesize(&HipParams::default()).unwrap())
}

#[test]
fn eq1_and_eq2_match_the_paper() {
    let f = &ssm().fits;
    let t = eq1_thickness(f);
    let r = eq2_radius(f);
    // paper: t = 1.28 mm; R = (27.623 + 25.055)/2 = 26.339 mm
    assert!((t - 1.284).abs() / 1.284 < 0.01, "t = {t}");
    assert!((r - 26.339).abs() / 26.339 < 0.01, "R = {r}");
}

#[test]
fn statistics_of_every_variant() {
    let t = eq1_thickness(&ssm().fits);
    let r = eq2_radius(&ssm().fits);
    for v in Variant::ALL {
        let g = apply_variant(ssm(), v, None).unwrap();
        let s = geometry_stats(&g);
        println!(
            "{:>6}: femoral t {:.3}/{:.3}/{:.3} sd {:.3} | acetabular t {:.3}/{:.3}/{:.3} sd {:.3} | gap {:.3}/{:.3}/{:.3}",
            v.id(),
            s.femoral.min,
            s.femoral.mean,
            s.femoral.max,
            s.femoral.std,
            s.acetabular.min,
            s.acetabular.mean,
            s.acetabular.max,
            s.acetabular.std,
            s.gap.min,
            s.gap.mean,
            s.gap.max
        );
        assert_eq!(g.variant, v);
        assert_eq!(g.bone_rigid, v == Variant::RigidBone);
        assert!(s.femoral.min > 0.0 && s.acetabular.min > 0.0);
        match v {
            Variant::SubjectSpecific | Variant::RigidBone => {
                assert!(s.femoral.std > 0.1 && s.acetabular.std > 0.3);
                assert!(s.gap.min >= 0.0);
                assert_eq!(g.femoral_bone, ssm().femoral_bone);
            }
            Variant::ConstantThickness => {
                assert_eq!(g.constant_thickness, Some(t));
                assert!(s.femoral.std < 1e-12 && (s.femoral.mean - t).abs() < 1e-12);
                assert!(s.acetabular.std < 1e-12 && (s.acetabular.mean - t).abs() < 1e-12);
                assert_eq!(g.femoral_bone, ssm().femoral_bone);
                assert_eq!(g.acetabular_bone, ssm().acetabular_bone);
            }
            Variant::SmoothedCartilage => {
                // varying thickness, perfectly congruent articular spheres at R
                assert!(s.femoral.std > 0.1 && s.acetabular.std > 0.3);
                assert!(s.gap.min.abs() < 1e-9 && s.gap.max.abs() < 1e-9);
                for u in g.acetabular_directions().iter().step_by(50) {
                    let fa = g.femoral_articular.radius(*u);
                    assert!((fa - r).abs() < 0.6, "articular radius {fa} vs R {r}");
                }
            }
            Variant::Sphere | Variant::Conchoid => {
                // constant thickness along rays from the fitted centre: along
                // rays from the joint centre it varies only by O(offset²/R)
                assert_eq!(g.constant_thickness, Some(t));
                assert!((s.femoral.mean - t).abs() < 0.02, "{:?}", s.femoral);
                assert!((s.acetabular.mean - t).abs() < 0.02, "{:?}", s.acetabular);
                assert!(s.femoral.std < 0.03 && s.acetabular.std < 0.03);
            }
        }
    }
}

#[test]
fn smoothed_bones_are_the_fits() {
    let f = ssm().fits;
    let g4 = apply_variant(ssm(), Variant::Sphere, None).unwrap();
    let fits4 = fit_hip(&g4).unwrap();
    assert!(fits4.femur_sphere.fit_error < 1e-9);
    assert!((fits4.femur_sphere.radius - f.femur_sphere.radius).abs() < 1e-9);
    assert!(fits4.acetabulum_sphere.fit_error < 1e-9);
    let g5 = apply_variant(ssm(), Variant::Conchoid, None).unwrap();
    let p = g5.femoral_bone_points();
    let c = f.femur_conchoid;
    for q in &p {
        let d = arthro::geometry::fit::conchoid_distance(*q, c.centre, c.axis, c.a, c.b);
        assert!(d.abs() < 1e-9, "{d}");
    }
    // the subject-specific fits travel with every variant
    assert_eq!(g5.fits, f);
}

#[test]
fn thickness_override_and_errors() {
    let g = apply_variant(ssm(), Variant::ConstantThickness, Some(1.0)).unwrap();
    let s = geometry_stats(&g);
    assert!((s.femoral.mean - 1.0).abs() < 1e-12 && (s.acetabular.mean - 1.0).abs() < 1e-12);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            apply_variant(ssm(), Variant::Sphere, Some(bad)),
            Err(GeometryError::InvalidParameter { .. })
        ));
    }
    assert!(matches!(
        apply_variant(&g, Variant::Sphere, None),
        Err(GeometryError::NotSubjectSpecific(
            Variant::ConstantThickness
        ))
    ));
    // a thickness the acetabular sphere cannot hold is an error, not a panic
    assert!(apply_variant(ssm(), Variant::Sphere, Some(40.0)).is_err());
}
