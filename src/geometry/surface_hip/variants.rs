//! The six geometry models of Anderson et al. (2010) built on a real hip's
//! radial surfaces, with the floor that keeps each articular surface off
//! its bone, and the statistics of the result.

use super::*;

/// One of the six models built on a surface hip: four radial surfaces and
/// subject-specific cartilage regions they are meshed on.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceHipGeometry {
    /// The subject-specific hip it was built from.
    pub ssm: Arc<SurfaceHip>,
    /// Which model.
    pub variant: Variant,
    /// Femoral bone–cartilage interface.
    pub femoral_bone: Surface,
    /// Femoral articular surface.
    pub femoral_articular: Surface,
    /// Acetabular articular surface.
    pub acetabular_articular: Surface,
    /// Acetabular bone–cartilage interface.
    pub acetabular_bone: Surface,
    /// Bones rigid (Model 2).
    pub bone_rigid: bool,
    /// Constant cartilage thickness of Models 1, 4, 5 (mm).
    pub constant_thickness: Option<f64>,
    /// Where Model 3's Eq. 2 sphere was held `min_thickness` off a bone,
    /// in words (empty for the other models and where it never was).
    pub floored: Vec<String>,
}

/// Build `variant` on the subject-specific surface hip by the paper's
/// equations, as [`super::super::variant::apply_variant`] does for the synthetic
/// hip: Model 1 offsets the real bone interfaces by Eq. 1's `t` along the
/// rays; Model 3 puts both articular surfaces on the Eq. 2 sphere about the
/// midpoint of the fitted centres, kept `min_thickness` off each real bone
/// where the bone rises to it (reported in `floored`; docs/surface-hip.md);
/// Models 4 and 5 replace the bones by the best-fit spheres and conchoids,
/// articular surfaces `t` from them.
pub fn surface_variant(
    ssm: &Arc<SurfaceHip>,
    variant: Variant,
    thickness: Option<f64>,
) -> Result<SurfaceHipGeometry, SurfaceHipError> {
    let f = &ssm.fits;
    let t = match thickness {
        Some(t) if !(t.is_finite() && t > 0.0) => {
            return Err(GeometryError::InvalidParameter {
                name: "thickness",
                value: t,
                reason: "constant cartilage thickness must be finite and > 0",
            }
            .into());
        }
        Some(t) => t,
        None => eq1_thickness(f),
    };
    if !super::super::strictly_positive(t) {
        return Err(GeometryError::NonPositiveThickness {
            layer: "Eq. 1 constant",
            min: t,
        }
        .into());
    }
    let sheet = |s: &Arc<Sheet>| Surface::Sheet(s.clone());
    let mut g = SurfaceHipGeometry {
        ssm: ssm.clone(),
        variant,
        femoral_bone: sheet(&ssm.femoral_bone),
        femoral_articular: sheet(&ssm.femoral_articular),
        acetabular_articular: sheet(&ssm.acetabular_articular),
        acetabular_bone: sheet(&ssm.acetabular_bone),
        bone_rigid: false,
        constant_thickness: None,
        floored: Vec::new(),
    };
    match variant {
        Variant::SubjectSpecific => {}
        Variant::RigidBone => g.bone_rigid = true,
        Variant::ConstantThickness => {
            g.femoral_articular = Surface::RadialOffset {
                base: Box::new(g.femoral_bone.clone()),
                offset: t,
            };
            g.acetabular_articular = Surface::RadialOffset {
                base: Box::new(g.acetabular_bone.clone()),
                offset: -t,
            };
            g.constant_thickness = Some(t);
        }
        Variant::SmoothedCartilage => {
            let (cf, ca) = (f.femur_sphere.centre, f.acetabulum_sphere.centre);
            let s = Surface::Sphere {
                centre: std::array::from_fn(|k| 0.5 * (cf[k] + ca[k])),
                radius: eq2_radius(f),
            };
            let t = ssm.params.min_thickness;
            // a real bone is not a sphere: where it rises to within
            // min_thickness of the Eq. 2 sphere, the articular surface keeps
            // min_thickness of cartilage on it (reported, with how much and
            // whether the acetabular cartilage is opposite)
            g.floored = floor_report(ssm, &s, &g.femoral_bone, &g.acetabular_bone, t);
            g.femoral_articular = Surface::Clamped {
                surface: Box::new(s.clone()),
                limit: Box::new(Surface::RadialOffset {
                    base: Box::new(g.femoral_bone.clone()),
                    offset: t,
                }),
                above: true,
            };
            g.acetabular_articular = Surface::Clamped {
                surface: Box::new(s),
                limit: Box::new(Surface::RadialOffset {
                    base: Box::new(g.acetabular_bone.clone()),
                    offset: -t,
                }),
                above: false,
            };
        }
        Variant::Sphere => {
            let (fs, as_) = (&f.femur_sphere, &f.acetabulum_sphere);
            g.femoral_bone = Surface::Sphere {
                centre: fs.centre,
                radius: fs.radius,
            };
            g.femoral_articular = Surface::Sphere {
                centre: fs.centre,
                radius: fs.radius + t,
            };
            g.acetabular_bone = Surface::Sphere {
                centre: as_.centre,
                radius: as_.radius,
            };
            g.acetabular_articular = Surface::Sphere {
                centre: as_.centre,
                radius: as_.radius - t,
            };
            g.constant_thickness = Some(t);
        }
        Variant::Conchoid => {
            let con = |c: &super::super::fit::ConchoidFit, da: f64| Surface::Conchoid {
                centre: c.centre,
                axis: c.axis,
                a: c.a + da,
                b: c.b,
            };
            let (fc, ac) = (&f.femur_conchoid, &f.acetabulum_conchoid);
            if ac.a - t <= ac.b.abs() {
                return Err(GeometryError::NonPositiveThickness {
                    layer: "acetabular conchoid",
                    min: ac.a - t - ac.b.abs(),
                }
                .into());
            }
            g.femoral_bone = con(fc, 0.0);
            g.femoral_articular = con(fc, t);
            g.acetabular_bone = con(ac, 0.0);
            g.acetabular_articular = con(ac, -t);
            g.constant_thickness = Some(t);
        }
    }
    // the paper's models must keep positive cartilage where it is meshed,
    // and the acetabular articular surface outside the femoral bone
    let mesh_f = &ssm.femoral_directions;
    let mesh_a = &ssm.acetabular_directions;
    let min_over = |dirs: &[[f64; 3]], f: &dyn Fn([f64; 3]) -> f64| {
        dirs.iter().map(|&u| f(u)).fold(f64::INFINITY, f64::min)
    };
    let tf = min_over(mesh_f, &|u| {
        g.femoral_articular.radius(u) - g.femoral_bone.radius(u)
    });
    let ta = min_over(mesh_a, &|u| {
        g.acetabular_bone.radius(u) - g.acetabular_articular.radius(u)
    });
    let cross = min_over(mesh_a, &|u| {
        g.acetabular_articular.radius(u) - g.femoral_bone.radius(u)
    });
    for (layer, min) in [
        ("femoral", tf),
        ("acetabular", ta),
        (
            "joint (acetabular articular surface inside femoral bone)",
            cross,
        ),
    ] {
        if !super::super::strictly_positive(min) {
            return Err(GeometryError::NonPositiveThickness { layer, min }.into());
        }
    }
    Ok(g)
}

/// Where Model 3's sphere `s` comes within `t` of the femoral bone (over
/// the femoral cartilage region) or of the acetabular bone (over the
/// acetabular region): the share of directions, the largest lift, and for
/// the femur how many of them face acetabular cartilage.
pub(super) fn floor_report(
    ssm: &SurfaceHip,
    s: &Surface,
    femoral_bone: &Surface,
    acetabular_bone: &Surface,
    t: f64,
) -> Vec<String> {
    let mut out = Vec::new();
    let lifts = |dirs: &[[f64; 3]], lift: &dyn Fn([f64; 3]) -> f64| -> Vec<([f64; 3], f64)> {
        dirs.iter()
            .map(|&u| (u, lift(u)))
            .filter(|(_, l)| *l > 0.0)
            .collect()
    };
    let fem = lifts(&ssm.femoral_directions, &|u| {
        femoral_bone.radius(u) + t - s.radius(u)
    });
    if !fem.is_empty() {
        let opposite = fem
            .iter()
            .filter(|(u, _)| ssm.acetabular_articular.radius(*u).is_finite())
            .count();
        let most = fem.iter().map(|x| x.1).fold(0.0, f64::max);
        out.push(format!(
            "Model 3: the femoral bone rises to within {t} mm of the Eq. 2 sphere on {} of {} femoral directions ({opposite} of them facing acetabular cartilage); the articular surface keeps {t} mm of cartilage there (lifted by up to {most:.3} mm)",
            fem.len(),
            ssm.femoral_directions.len()
        ));
    }
    let ace = lifts(&ssm.acetabular_directions, &|u| {
        s.radius(u) - (acetabular_bone.radius(u) - t)
    });
    if !ace.is_empty() {
        let most = ace.iter().map(|x| x.1).fold(0.0, f64::max);
        out.push(format!(
            "Model 3: the acetabular bone comes to within {t} mm of the Eq. 2 sphere on {} of {} acetabular directions; the articular surface keeps {t} mm of cartilage there (lowered by up to {most:.3} mm)",
            ace.len(),
            ssm.acetabular_directions.len()
        ));
    }
    out
}

/// The sample directions of the femoral (`femoral`) or acetabular
/// cartilage region.
pub fn meshed_directions(g: &SurfaceHipGeometry, femoral: bool) -> Vec<[f64; 3]> {
    if femoral {
        g.ssm.femoral_directions.clone()
    } else {
        g.ssm.acetabular_directions.clone()
    }
}

/// Thickness and gap statistics of a model over the cartilage regions (as
/// [`super::super::variant::geometry_stats`] for the synthetic hip).
pub fn surface_stats(g: &SurfaceHipGeometry) -> GeometryStats {
    let s = &g.ssm;
    let tf: Vec<f64> = s
        .femoral_directions
        .iter()
        .map(|&u| g.femoral_articular.radius(u) - g.femoral_bone.radius(u))
        .collect();
    let ta: Vec<f64> = s
        .acetabular_directions
        .iter()
        .map(|&u| g.acetabular_bone.radius(u) - g.acetabular_articular.radius(u))
        .collect();
    let gap: Vec<f64> = s
        .acetabular_directions
        .iter()
        .map(|&u| g.acetabular_articular.radius(u) - g.femoral_articular.radius(u))
        .filter(|x| x.is_finite())
        .collect();
    GeometryStats {
        variant: g.variant,
        femoral: FieldStats::of(&tf),
        acetabular: FieldStats::of(&ta),
        gap: FieldStats::of(&gap),
        constant_thickness: g.constant_thickness,
        fits: s.fits,
    }
}
