//! The six model variants of Anderson et al. (2010) and geometry statistics
//! (mm).
//!
//! | variant | bone–cartilage interface | articular surface |
//! |---|---|---|
//! | `SubjectSpecific` (SSM) | irregular | irregular, varying thickness |
//! | `ConstantThickness` (Model 1) | irregular | bone ± t, t = (Ra − Rf)/2 (Eq. 1) |
//! | `RigidBone` (Model 2) | SSM, bones flagged rigid | SSM |
//! | `SmoothedCartilage` (Model 3) | irregular | spheres of radius R = (Ra + Rf)/2 (Eq. 2) about a common centre |
//! | `Sphere` (Model 4) | best-fit spheres | spheres of radius Rf + t, Ra − t about the fitted centres |
//! | `Conchoid` (Model 5) | best-fit conchoids | conchoids with `a ± t` |
//!
//! Thickness offsets are *radial*: along rays from the joint centre for
//! Model 1 (the mesher's extrusion direction), along rays from the fitted
//! centre for Models 4 and 5 (exact constant normal thickness for the sphere;
//! for the conchoid the normal thickness is `t·cos β`, β the angle between the
//! radius and the normal, ≤ a few % smaller). The common centre of Model 3 is
//! the midpoint of the femoral and acetabular sphere-fit centres, so both
//! articular spheres coincide (perfect congruence, documented choice).

use crate::geometry::strictly_positive;
use serde::{Deserialize, Serialize};

use super::hip::{GeometryError, HipFits, HipGeometry};
use super::surface::Surface;

pub use super::Variant;

/// Eq. 1: constant thickness `t = (Ra − Rf)/2` from the sphere fits (mm).
pub fn eq1_thickness(f: &HipFits) -> f64 {
    0.5 * (f.acetabulum_sphere.radius - f.femur_sphere.radius)
}

/// Eq. 2: common articular radius `R = (Ra + Rf)/2` (mm).
pub fn eq2_radius(f: &HipFits) -> f64 {
    0.5 * (f.acetabulum_sphere.radius + f.femur_sphere.radius)
}

/// Build `variant` from the subject-specific geometry `ssm`. The constant
/// thickness of Models 1, 4, 5 is Eq. 1 unless `thickness` overrides it.
/// Errors if `ssm` is not the SSM, the override is not positive, or a
/// cartilage layer would have non-positive thickness.
pub fn apply_variant(
    ssm: &HipGeometry,
    variant: Variant,
    thickness: Option<f64>,
) -> Result<HipGeometry, GeometryError> {
    if ssm.variant != Variant::SubjectSpecific {
        return Err(GeometryError::NotSubjectSpecific(ssm.variant));
    }
    let t = match thickness {
        Some(t) if !(t.is_finite() && t > 0.0) => {
            return Err(GeometryError::InvalidParameter {
                name: "thickness",
                value: t,
                reason: "constant cartilage thickness must be finite and > 0",
            });
        }
        Some(t) => t,
        None => eq1_thickness(&ssm.fits),
    };
    if !strictly_positive(t) {
        return Err(GeometryError::NonPositiveThickness {
            layer: "Eq. 1 constant",
            min: t,
        });
    }
    let f = &ssm.fits;
    let mut g = ssm.clone();
    g.variant = variant;
    match variant {
        Variant::SubjectSpecific => {}
        Variant::RigidBone => g.bone_rigid = true,
        Variant::ConstantThickness => {
            g.femoral_articular = Surface::RadialOffset {
                base: Box::new(ssm.femoral_bone.clone()),
                offset: t,
            };
            g.acetabular_articular = Surface::RadialOffset {
                base: Box::new(ssm.acetabular_bone.clone()),
                offset: -t,
            };
            g.constant_thickness = Some(t);
        }
        Variant::SmoothedCartilage => {
            let cf = f.femur_sphere.centre;
            let ca = f.acetabulum_sphere.centre;
            let centre = [
                0.5 * (cf[0] + ca[0]),
                0.5 * (cf[1] + ca[1]),
                0.5 * (cf[2] + ca[2]),
            ];
            let s = Surface::Sphere {
                centre,
                radius: eq2_radius(f),
            };
            g.femoral_articular = s.clone();
            g.acetabular_articular = s;
        }
        Variant::Sphere => {
            let (fs, as_) = (&f.femur_sphere, &f.acetabulum_sphere);
            if as_.radius - t <= 0.0 {
                return Err(GeometryError::NonPositiveThickness {
                    layer: "acetabular sphere articular radius",
                    min: as_.radius - t,
                });
            }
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
            let (fc, ac) = (&f.femur_conchoid, &f.acetabulum_conchoid);
            let con = |c: &super::fit::ConchoidFit, da: f64| Surface::Conchoid {
                centre: c.centre,
                axis: c.axis,
                a: c.a + da,
                b: c.b,
            };
            if ac.a - t <= ac.b.abs() {
                return Err(GeometryError::NonPositiveThickness {
                    layer: "acetabular conchoid",
                    min: ac.a - t - ac.b.abs(),
                });
            }
            g.femoral_bone = con(fc, 0.0);
            g.femoral_articular = con(fc, t);
            g.acetabular_bone = con(ac, 0.0);
            g.acetabular_articular = con(ac, -t);
            g.constant_thickness = Some(t);
        }
    }
    let st = geometry_stats(&g);
    if !strictly_positive(st.femoral.min) {
        return Err(GeometryError::NonPositiveThickness {
            layer: "femoral",
            min: st.femoral.min,
        });
    }
    if !strictly_positive(st.acetabular.min) {
        return Err(GeometryError::NonPositiveThickness {
            layer: "acetabular",
            min: st.acetabular.min,
        });
    }
    // The acetabular articular surface must stay outside the femoral bone
    // (an overlap of the two articular surfaces is allowed and reported as a
    // negative gap; crossing the opposite bone is not).
    let crossing = g
        .acetabular_directions()
        .iter()
        .map(|u| g.acetabular_articular.radius(*u) - g.femoral_bone.radius(*u))
        .fold(f64::INFINITY, f64::min);
    if !strictly_positive(crossing) {
        return Err(GeometryError::NonPositiveThickness {
            layer: "joint (acetabular articular surface inside femoral bone)",
            min: crossing,
        });
    }
    Ok(g)
}

/// Min/mean/max/std of a sampled field (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldStats {
    /// Minimum.
    pub min: f64,
    /// Mean.
    pub mean: f64,
    /// Maximum.
    pub max: f64,
    /// Standard deviation.
    pub std: f64,
    /// Number of samples.
    pub n: usize,
}

impl FieldStats {
    /// Statistics of a sample (NaN entries make every statistic NaN).
    pub fn of(v: &[f64]) -> Self {
        let n = v.len().max(1) as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let nan = v.iter().any(|x| x.is_nan());
        let pick = |init: f64, f: fn(f64, f64) -> f64| {
            if nan {
                f64::NAN
            } else {
                v.iter().copied().fold(init, f)
            }
        };
        Self {
            min: pick(f64::INFINITY, f64::min),
            mean,
            max: pick(f64::NEG_INFINITY, f64::max),
            std: var.sqrt(),
            n: v.len(),
        }
    }
}

/// Geometry statistics of one variant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeometryStats {
    /// Variant.
    pub variant: Variant,
    /// Femoral cartilage thickness (articular − bone radius, along rays from
    /// the joint centre) over the femoral cap.
    pub femoral: FieldStats,
    /// Acetabular cartilage thickness (bone − articular radius) over the lunate.
    pub acetabular: FieldStats,
    /// Joint gap (acetabular − femoral articular radius) over the lunate;
    /// negative values are initial overlap.
    pub gap: FieldStats,
    /// Constant thickness used (Models 1, 4, 5).
    pub constant_thickness: Option<f64>,
    /// Fits of the subject-specific bone interfaces.
    pub fits: HipFits,
}

/// Sample thickness and gap statistics of `g` on the fit-sample directions.
pub fn geometry_stats(g: &HipGeometry) -> GeometryStats {
    let fd = g.femoral_directions();
    let ad = g.acetabular_directions();
    let tf: Vec<f64> = fd
        .iter()
        .map(|u| g.femoral_articular.radius(*u) - g.femoral_bone.radius(*u))
        .collect();
    let ta: Vec<f64> = ad
        .iter()
        .map(|u| g.acetabular_bone.radius(*u) - g.acetabular_articular.radius(*u))
        .collect();
    let gap: Vec<f64> = ad
        .iter()
        .map(|u| g.acetabular_articular.radius(*u) - g.femoral_articular.radius(*u))
        .collect();
    GeometryStats {
        variant: g.variant,
        femoral: FieldStats::of(&tf),
        acetabular: FieldStats::of(&ta),
        gap: FieldStats::of(&gap),
        constant_thickness: g.constant_thickness,
        fits: g.fits,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_stats_known_values() {
        let s = FieldStats::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((s.min, s.max, s.n), (1.0, 4.0, 4));
        assert!((s.mean - 2.5).abs() < 1e-15);
        assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
        assert!(FieldStats::of(&[1.0, f64::NAN]).min.is_nan());
    }

    #[test]
    fn ids_are_unique() {
        let mut ids: Vec<_> = Variant::ALL.iter().map(|v| v.id()).collect();
        ids.dedup();
        assert_eq!(ids.len(), 6);
    }
}
