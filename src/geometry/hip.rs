//! Synthetic subject-specific hip (mm), calibrated to Table 2 of Anderson,
//! Ellis, Maas & Weiss (2010).
//!
//! # Anatomical frame (right hip)
//! `+x` lateral, `+y` anterior, `+z` superior; the joint centre is the origin.
//! All four surfaces are star-shaped radial surfaces `r(u)` about the origin.
//!
//! * Femoral head axis `n_f` (towards the head pole, up the neck): elevation
//!   `neck_shaft_angle − 90°` above horizontal, pointing medially, rotated
//!   anteriorly by the femoral anteversion.
//! * Acetabular opening axis: lateral–inferior, `inclination` from vertical in
//!   the frontal plane, rotated anteriorly by the acetabular anteversion. The
//!   acetabular *pole* `d_a` (dome, fossa centre) is its opposite
//!   (medial–superior–posterior).
//! * Acetabular chart: polar angle `ψ` from `d_a`, azimuth `φ` about `d_a`
//!   measured from the superior direction `e1` (projection of `+z`) towards
//!   `e2 = d_a × e1`, which points anteriorly. So `φ = 0°` superior, `90°`
//!   anterior, `180°` inferior (the notch), `270°` posterior.
//!
//! # Surfaces
//! With `S_*` seeded real-spherical-harmonic fields of unit RMS (degrees
//! `sh_min_degree..=sh_max_degree`) and `floor(x)` a smooth floor at
//! `min_thickness`:
//!
//! * femoral articular `r_fa(u) = R_fa + ε·S_art(u)`
//! * femoral thickness `t_f(u) = floor(t_f0 + A_z·√5·P2(u·n_f) + τ_f·S_f(u))`
//!   — the zonal `P2` term about the head axis is the conchoid-like shape
//! * femoral bone `r_fb = r_fa − t_f`
//! * gap (incongruity) `g(u) = Δ·(1 − u·u_c)·floor'(1 + κ·S_g(u)) + D·h(u)²`
//!   — the first term is zero at the contact direction `u_c`, so the
//!   surfaces touch at one point at rest; the second, with
//!   `h = max(0, (u·d_a − cos rim)/(1 − cos rim))` the height above the rim
//!   towards the acetabular pole `d_a`, deepens the dome (`D`, zero by
//!   default): a socket that meets the head at its periphery first; and
//!   `+ L·max(0, 1 + S_l(u))²/2` (`L`, zero by default), a gap of mean
//!   about `L` that is closed wherever `S_l ≤ −1`: patches of local first
//!   contact
//! * acetabular articular `r_aa = r_fa + g`
//! * acetabular thickness `t_a(u) = floor(t_a0 + τ_a·S_a(u))`
//! * acetabular bone `r_ab = r_aa + t_a`
//!
//! Cartilage regions: femoral cartilage is the cap `angle(u, n_f) ≤
//! femoral_coverage_deg`; acetabular cartilage is the lunate horseshoe
//! `ψ_in(φ) ≤ ψ ≤ rim_deg`, minus the notch `|φ − 180°| < notch_width/2`,
//! where the fossa boundary is `ψ_in(φ) = fossa_deg − fossa_eccentricity_deg·cos φ`
//! (wider inferiorly, where it runs into the notch).
//!
//! # Calibration (Table 2)
//! The fitted nodes are the bone–cartilage interface sampled on a Fibonacci
//! lattice of `fit_samples` directions restricted to the cartilage regions
//! (near area-uniform, so the fit error approximates the area-RMS distance and
//! does not depend on the mesh). [`calibrate`] is a fixed-point iteration on
//! `(R_fa, t_a0, τ_f, A_z, τ_a)`:
//! `R_fa += Rf* − Rf`, `t_a0 += Ra* − Ra`, `τ_a *= ea*/ea`,
//! `τ_f *= ec*/ec` and `A_z *= √((ef*² − ec*²)/(ef² − ec²))` (femoral
//! sphere error `ef`, conchoid error `ec`), all other parameters fixed. The
//! [`Default`] constants are its converged output, pasted in; a test checks the
//! Table 2 match and that they are a fixed point.

use std::f64::consts::PI;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::ParamRange;
use super::Variant;
use super::fit::{ConchoidFit, FitError, SphereFit, fit_conchoid_from_sphere, fit_sphere};
use super::sh::{ShField, fibonacci_directions};
pub use super::ssm::SsmFields;
use super::surface::{SsmLayer, Surface};

/// Errors of geometry synthesis and variant construction.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// A parameter is out of its admissible range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// What is required.
        reason: &'static str,
    },
    /// A parameter lies outside its published range (`HipParams::*` consts).
    #[error("invalid parameter `{name}` = {value}: must be in [{}, {}]", range.min, range.max)]
    OutOfRange {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// The admissible range.
        range: ParamRange,
    },
    /// A fit failed.
    #[error("fit failed: {0}")]
    Fit(#[from] FitError),
    /// A cartilage layer would have zero or negative thickness somewhere.
    #[error("{layer} cartilage thickness reaches {min:.4} mm (must stay positive)")]
    NonPositiveThickness {
        /// Layer name.
        layer: &'static str,
        /// Minimum thickness found (mm).
        min: f64,
    },
    /// Variants must be derived from the subject-specific geometry.
    #[error("variants must be derived from the subject-specific geometry, got {0:?}")]
    NotSubjectSpecific(Variant),
    /// The calibration did not converge.
    #[error("calibration did not converge: residual {0}")]
    CalibrationFailed(f64),
}

/// Parameters of the synthetic subject-specific hip (lengths mm, angles deg).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HipParams {
    /// Seed of all random fields.
    pub seed: u64,
    /// `R_fa`: mean radius of the femoral articular surface (mm).
    pub femoral_articular_radius: f64,
    /// `t_f0`: nominal femoral cartilage thickness (mm).
    pub femoral_thickness: f64,
    /// `t_a0`: nominal acetabular cartilage thickness (mm).
    pub acetabular_thickness: f64,
    /// Smooth floor of both cartilage thickness fields (mm).
    pub min_thickness: f64,
    /// `ε`: RMS of the shared articular irregularity (mm).
    pub articular_irregularity: f64,
    /// `τ_f`: RMS of the irregular femoral thickness variation (mm).
    pub femoral_thickness_variation: f64,
    /// `A_z`: RMS of the zonal (P2 about the head axis) thickness term (mm);
    /// the conchoid-like component of the femoral bone.
    pub femoral_conchoid_amplitude: f64,
    /// `τ_a`: RMS of the acetabular thickness variation (mm).
    pub acetabular_thickness_variation: f64,
    /// Lowest spherical-harmonic degree of the irregular fields.
    pub sh_min_degree: usize,
    /// Highest spherical-harmonic degree of the irregular fields.
    pub sh_max_degree: usize,
    /// Coefficient decay exponent `l^-decay` of the irregular fields.
    pub sh_decay: f64,
    /// `Δ`: incongruity amplitude (mm); gap is `Δ(1 − cos ψ_c)`.
    pub incongruity: f64,
    /// `κ`: relative irregular modulation of the gap.
    pub incongruity_variation: f64,
    /// `D`: extra depth of the acetabular dome over the rim (mm), so that
    /// the head meets the socket at its periphery first; 0 (default) adds
    /// nothing.
    pub dome_incongruity: f64,
    /// `L`: mean of a patchy gap that closes only in places (mm), so that
    /// the loaded zone has local first contacts; 0 (default) adds nothing.
    pub local_incongruity: f64,
    /// Polar angle of the rest contact point from the acetabular pole (deg).
    pub contact_polar_deg: f64,
    /// Azimuth of the rest contact point in the acetabular chart (deg).
    pub contact_azimuth_deg: f64,
    /// Femoral neck–shaft angle (deg).
    pub neck_shaft_angle_deg: f64,
    /// Femoral anteversion (deg).
    pub femoral_anteversion_deg: f64,
    /// Half-angle of the femoral cartilage cap about the head axis (deg).
    pub femoral_coverage_deg: f64,
    /// Acetabular inclination of the opening axis from vertical (deg).
    pub acetabular_inclination_deg: f64,
    /// Acetabular anteversion (deg).
    pub acetabular_anteversion_deg: f64,
    /// Polar angle of the acetabular cartilage rim from the pole (deg).
    pub rim_deg: f64,
    /// Mean polar angle of the fossa boundary (deg).
    pub fossa_deg: f64,
    /// Inferior widening of the fossa (deg): `ψ_in = fossa − ecc·cos φ`.
    pub fossa_eccentricity_deg: f64,
    /// Full azimuthal width of the inferior acetabular notch (deg).
    pub notch_width_deg: f64,
    /// Femoral cortical bone shell thickness (mm).
    pub femoral_cortical_thickness: f64,
    /// Acetabular (subchondral/cortical) bone shell thickness (mm).
    pub acetabular_cortical_thickness: f64,
    /// Number of Fibonacci directions on the whole sphere used to sample
    /// fit nodes and statistics.
    pub fit_samples: usize,
}

impl Default for HipParams {
    /// Calibrated defaults (see module docs): reproduce Table 2 within 1%.
    fn default() -> Self {
        Self {
            seed: 4,
            femoral_articular_radius: 26.257269,
            femoral_thickness: 1.28,
            acetabular_thickness: 1.310619,
            min_thickness: 0.35,
            articular_irregularity: 0.05,
            femoral_thickness_variation: 0.154629,
            femoral_conchoid_amplitude: 0.060549,
            acetabular_thickness_variation: 0.551620,
            sh_min_degree: 2,
            sh_max_degree: 8,
            sh_decay: 1.0,
            incongruity: 0.25,
            incongruity_variation: 0.5,
            dome_incongruity: 0.0,
            local_incongruity: 0.0,
            contact_polar_deg: 40.0,
            contact_azimuth_deg: 0.0,
            neck_shaft_angle_deg: 130.0,
            femoral_anteversion_deg: 15.0,
            femoral_coverage_deg: 115.0,
            acetabular_inclination_deg: 45.0,
            acetabular_anteversion_deg: 20.0,
            rim_deg: 85.0,
            fossa_deg: 36.0,
            fossa_eccentricity_deg: 8.0,
            notch_width_deg: 50.0,
            femoral_cortical_thickness: 1.5,
            acetabular_cortical_thickness: 1.5,
            fit_samples: 16_000,
        }
    }
}

fn positive(name: &'static str, v: f64) -> Result<(), GeometryError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(GeometryError::InvalidParameter {
            name,
            value: v,
            reason: "must be finite and > 0",
        })
    }
}

fn in_range(name: &'static str, value: f64, range: ParamRange) -> Result<(), GeometryError> {
    if range.contains(value) {
        Ok(())
    } else {
        Err(GeometryError::OutOfRange { name, value, range })
    }
}

impl HipParams {
    /// Range of `ε` (mm).
    pub const ARTICULAR_IRREGULARITY: ParamRange = ParamRange::new(0.0, 1.0);
    /// Range of `A_z` (mm).
    pub const FEMORAL_CONCHOID_AMPLITUDE: ParamRange = ParamRange::new(-5.0, 5.0);
    /// Range of `τ_f` and `τ_a` (mm).
    pub const THICKNESS_VARIATION: ParamRange = ParamRange::new(0.0, 2.0);
    /// Range of the coefficient decay exponent.
    pub const SH_DECAY: ParamRange = ParamRange::new(0.0, 10.0);
    /// Range of `Δ` (mm).
    pub const INCONGRUITY: ParamRange = ParamRange::new(0.0, 5.0);
    /// Range of `D` (mm).
    pub const DOME_INCONGRUITY: ParamRange = ParamRange::new(0.0, 5.0);
    /// Range of `L` (mm).
    pub const LOCAL_INCONGRUITY: ParamRange = ParamRange::new(0.0, 2.0);
    /// Range of `κ`.
    pub const INCONGRUITY_VARIATION: ParamRange = ParamRange::new(0.0, 1.0);
    /// Range of the rest contact point's polar angle (deg).
    pub const CONTACT_POLAR_DEG: ParamRange = ParamRange::new(0.0, 90.0);
    /// Range of the rest contact point's azimuth (deg).
    pub const CONTACT_AZIMUTH_DEG: ParamRange = ParamRange::new(-360.0, 360.0);
    /// Range of the neck–shaft angle (deg).
    pub const NECK_SHAFT_ANGLE_DEG: ParamRange = ParamRange::new(90.0, 180.0);
    /// Range of the femoral anteversion (deg).
    pub const FEMORAL_ANTEVERSION_DEG: ParamRange = ParamRange::new(-60.0, 60.0);
    /// Range of the femoral cartilage cap's half-angle (deg).
    pub const FEMORAL_COVERAGE_DEG: ParamRange = ParamRange::new(10.0, 150.0);
    /// Range of the acetabular inclination (deg).
    pub const ACETABULAR_INCLINATION_DEG: ParamRange = ParamRange::new(0.0, 90.0);
    /// Range of the acetabular anteversion (deg).
    pub const ACETABULAR_ANTEVERSION_DEG: ParamRange = ParamRange::new(-60.0, 60.0);
    /// Range of the highest spherical-harmonic degree of the irregular
    /// fields, `sh_max_degree` (which must also be ≥ `sh_min_degree`).
    pub const SH_MAX_DEGREE: ParamRange = ParamRange::new(2.0, 40.0);
    /// Range of the acetabular rim's polar angle (deg).
    pub const RIM_DEG: ParamRange = ParamRange::new(10.0, 140.0);
    /// Range of the fossa boundary's mean polar angle (deg).
    pub const FOSSA_DEG: ParamRange = ParamRange::new(0.0, 120.0);
    /// Range of the fossa's inferior widening (deg).
    pub const FOSSA_ECCENTRICITY_DEG: ParamRange = ParamRange::new(-60.0, 60.0);
    /// Range of the acetabular notch's width (deg).
    pub const NOTCH_WIDTH_DEG: ParamRange = ParamRange::new(0.0, 300.0);

    /// Check every parameter; errors instead of panics on bad input.
    pub fn validate(&self) -> Result<(), GeometryError> {
        positive("femoral_articular_radius", self.femoral_articular_radius)?;
        positive("femoral_thickness", self.femoral_thickness)?;
        positive("acetabular_thickness", self.acetabular_thickness)?;
        positive("min_thickness", self.min_thickness)?;
        in_range(
            "articular_irregularity",
            self.articular_irregularity,
            Self::ARTICULAR_IRREGULARITY,
        )?;
        in_range(
            "femoral_thickness_variation",
            self.femoral_thickness_variation,
            Self::THICKNESS_VARIATION,
        )?;
        in_range(
            "femoral_conchoid_amplitude",
            self.femoral_conchoid_amplitude,
            Self::FEMORAL_CONCHOID_AMPLITUDE,
        )?;
        in_range(
            "acetabular_thickness_variation",
            self.acetabular_thickness_variation,
            Self::THICKNESS_VARIATION,
        )?;
        in_range(
            "sh_max_degree",
            self.sh_max_degree as f64,
            Self::SH_MAX_DEGREE,
        )?;
        if self.sh_max_degree < self.sh_min_degree {
            return Err(GeometryError::InvalidParameter {
                name: "sh_max_degree",
                value: self.sh_max_degree as f64,
                reason: "must be ≥ sh_min_degree",
            });
        }
        in_range("sh_decay", self.sh_decay, Self::SH_DECAY)?;
        in_range("incongruity", self.incongruity, Self::INCONGRUITY)?;
        in_range(
            "dome_incongruity",
            self.dome_incongruity,
            Self::DOME_INCONGRUITY,
        )?;
        in_range(
            "local_incongruity",
            self.local_incongruity,
            Self::LOCAL_INCONGRUITY,
        )?;
        in_range(
            "incongruity_variation",
            self.incongruity_variation,
            Self::INCONGRUITY_VARIATION,
        )?;
        in_range(
            "contact_polar_deg",
            self.contact_polar_deg,
            Self::CONTACT_POLAR_DEG,
        )?;
        in_range(
            "contact_azimuth_deg",
            self.contact_azimuth_deg,
            Self::CONTACT_AZIMUTH_DEG,
        )?;
        in_range(
            "neck_shaft_angle_deg",
            self.neck_shaft_angle_deg,
            Self::NECK_SHAFT_ANGLE_DEG,
        )?;
        in_range(
            "femoral_anteversion_deg",
            self.femoral_anteversion_deg,
            Self::FEMORAL_ANTEVERSION_DEG,
        )?;
        in_range(
            "femoral_coverage_deg",
            self.femoral_coverage_deg,
            Self::FEMORAL_COVERAGE_DEG,
        )?;
        in_range(
            "acetabular_inclination_deg",
            self.acetabular_inclination_deg,
            Self::ACETABULAR_INCLINATION_DEG,
        )?;
        in_range(
            "acetabular_anteversion_deg",
            self.acetabular_anteversion_deg,
            Self::ACETABULAR_ANTEVERSION_DEG,
        )?;
        in_range("rim_deg", self.rim_deg, Self::RIM_DEG)?;
        in_range("fossa_deg", self.fossa_deg, Self::FOSSA_DEG)?;
        in_range(
            "fossa_eccentricity_deg",
            self.fossa_eccentricity_deg,
            Self::FOSSA_ECCENTRICITY_DEG,
        )?;
        if self.fossa_deg - self.fossa_eccentricity_deg.abs() < 1.0 {
            return Err(GeometryError::InvalidParameter {
                name: "fossa_eccentricity_deg",
                value: self.fossa_eccentricity_deg,
                reason: "fossa_deg − |eccentricity| must be ≥ 1° (the fossa is a hole)",
            });
        }
        if self.fossa_deg + self.fossa_eccentricity_deg.abs() + 5.0 > self.rim_deg {
            return Err(GeometryError::InvalidParameter {
                name: "fossa_deg",
                value: self.fossa_deg,
                reason: "fossa (plus eccentricity) must stay ≥ 5° inside the rim",
            });
        }
        in_range(
            "notch_width_deg",
            self.notch_width_deg,
            Self::NOTCH_WIDTH_DEG,
        )?;
        positive(
            "femoral_cortical_thickness",
            self.femoral_cortical_thickness,
        )?;
        positive(
            "acetabular_cortical_thickness",
            self.acetabular_cortical_thickness,
        )?;
        if self.fit_samples < 500 || self.fit_samples > 10_000_000 {
            return Err(GeometryError::InvalidParameter {
                name: "fit_samples",
                value: self.fit_samples as f64,
                reason: "must be in [500, 10^7]",
            });
        }
        if self.femoral_articular_radius
            < 5.0 * (self.femoral_thickness + self.acetabular_thickness)
        {
            return Err(GeometryError::InvalidParameter {
                name: "femoral_articular_radius",
                value: self.femoral_articular_radius,
                reason: "must be ≥ 5 × total nominal cartilage thickness",
            });
        }
        Ok(())
    }
}

// ------------------------------------------------------------ vector helpers

pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub(crate) fn normalize(v: [f64; 3]) -> [f64; 3] {
    let l = dot(v, v).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

// ------------------------------------------------------------ frame/regions

/// Anatomical frame and principal axes (see module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnatomicalFrame {
    /// Joint centre (always the origin, mm).
    pub joint_centre: [f64; 3],
    /// Unit femoral head axis `n_f` (towards the head pole).
    pub femoral_axis: [f64; 3],
    /// Unit acetabular pole `d_a` (towards the dome/fossa centre).
    pub acetabular_pole: [f64; 3],
    /// Acetabular chart reference `e1` (superior, ⟂ pole).
    pub acetabular_e1: [f64; 3],
    /// Acetabular chart `e2 = d_a × e1` (anterior, ⟂ pole).
    pub acetabular_e2: [f64; 3],
}

impl AnatomicalFrame {
    /// Frame from the orientation angles of the parameters.
    pub fn from_params(p: &HipParams) -> Self {
        let elev = (p.neck_shaft_angle_deg - 90.0).to_radians();
        let av = p.femoral_anteversion_deg.to_radians();
        let femoral_axis = normalize([-elev.cos() * av.cos(), elev.cos() * av.sin(), elev.sin()]);
        let inc = p.acetabular_inclination_deg.to_radians();
        let aav = p.acetabular_anteversion_deg.to_radians();
        let opening = [inc.sin() * aav.cos(), inc.sin() * aav.sin(), -inc.cos()];
        let pole = normalize([-opening[0], -opening[1], -opening[2]]);
        let z = [0.0, 0.0, 1.0];
        let zp = dot(z, pole);
        let e1 = if (1.0 - zp.abs()) < 1e-9 {
            normalize(cross(pole, [0.0, 1.0, 0.0]))
        } else {
            normalize([
                z[0] - zp * pole[0],
                z[1] - zp * pole[1],
                z[2] - zp * pole[2],
            ])
        };
        let e2 = cross(pole, e1);
        Self {
            joint_centre: [0.0; 3],
            femoral_axis,
            acetabular_pole: pole,
            acetabular_e1: e1,
            acetabular_e2: e2,
        }
    }

    /// Acetabular chart coordinates `(ψ, φ)` in radians of unit direction `u`:
    /// polar angle from the pole and azimuth from superior towards anterior,
    /// `φ ∈ [0, 2π)`.
    pub fn acetabular_polar(&self, u: [f64; 3]) -> (f64, f64) {
        let c = dot(u, self.acetabular_pole).clamp(-1.0, 1.0);
        let x = dot(u, self.acetabular_e1);
        let y = dot(u, self.acetabular_e2);
        let mut phi = y.atan2(x);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        (c.acos(), phi)
    }

    /// Unit direction of acetabular chart coordinates `(ψ, φ)` (radians).
    pub fn acetabular_direction(&self, psi: f64, phi: f64) -> [f64; 3] {
        let (sp, cp) = psi.sin_cos();
        let (sf, cf) = phi.sin_cos();
        let (d, e1, e2) = (self.acetabular_pole, self.acetabular_e1, self.acetabular_e2);
        normalize([
            cp * d[0] + sp * (cf * e1[0] + sf * e2[0]),
            cp * d[1] + sp * (cf * e1[1] + sf * e2[1]),
            cp * d[2] + sp * (cf * e1[2] + sf * e2[2]),
        ])
    }
}

/// The acetabular lunate (horseshoe) cartilage region in the acetabular chart.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lunate {
    /// Rim polar angle (rad).
    pub rim: f64,
    /// Mean fossa polar angle (rad).
    pub fossa: f64,
    /// Fossa eccentricity (rad): `ψ_in(φ) = fossa − ecc cos φ`.
    pub fossa_eccentricity: f64,
    /// Half-width of the notch about `φ = π` (rad).
    pub notch_half_width: f64,
}

impl Lunate {
    /// Inner (fossa) boundary polar angle at azimuth `phi` (rad).
    pub fn inner(&self, phi: f64) -> f64 {
        (self.fossa - self.fossa_eccentricity * phi.cos()).max(0.0)
    }
    /// Outer (rim) boundary polar angle at azimuth `phi` (rad).
    pub fn outer(&self, _phi: f64) -> f64 {
        self.rim
    }
    /// Azimuth range `[φ0, φ1]` covered by cartilage (the notch is the gap
    /// around `π`); `φ0 > π` and `φ1 = φ0 + 2π − notch` wrap through 0.
    pub fn azimuth_range(&self) -> (f64, f64) {
        (PI + self.notch_half_width, 3.0 * PI - self.notch_half_width)
    }
    /// Is the chart point `(ψ, φ)` on the lunate cartilage?
    pub fn contains(&self, psi: f64, phi: f64) -> bool {
        let dphi = (phi - PI).rem_euclid(2.0 * PI);
        let dphi = dphi.min(2.0 * PI - dphi);
        psi <= self.outer(phi) && psi >= self.inner(phi) && dphi >= self.notch_half_width
    }
}

/// The femoral cartilage cap.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FemoralCap {
    /// Unit cap axis (femoral head axis).
    pub axis: [f64; 3],
    /// Half-angle (rad).
    pub half_angle: f64,
}

impl FemoralCap {
    /// Is the unit direction `u` on the femoral cartilage?
    pub fn contains(&self, u: [f64; 3]) -> bool {
        dot(u, self.axis) >= self.half_angle.cos()
    }
}

// ------------------------------------------------------------ fields

impl SsmFields {
    /// Build the fields from parameters (seeded, deterministic).
    pub fn new(p: &HipParams, frame: &AnatomicalFrame) -> Self {
        let (lmin, lmax, dec) = (p.sh_min_degree, p.sh_max_degree, p.sh_decay);
        let s = p.seed;
        Self {
            r_fa: p.femoral_articular_radius,
            eps: p.articular_irregularity,
            s_art: ShField::random(s ^ 0xA11C_0001, lmin, lmax, dec),
            t_f0: p.femoral_thickness,
            a_z: p.femoral_conchoid_amplitude,
            n_f: frame.femoral_axis,
            tau_f: p.femoral_thickness_variation,
            s_f: ShField::random(s ^ 0xFE30_0002, lmin, lmax, dec),
            t_a0: p.acetabular_thickness,
            tau_a: p.acetabular_thickness_variation,
            s_a: ShField::random(s ^ 0xACE7_0003, lmin, lmax, dec),
            t_min: p.min_thickness,
            delta: p.incongruity,
            kappa: p.incongruity_variation,
            u_c: frame.acetabular_direction(
                p.contact_polar_deg.to_radians(),
                p.contact_azimuth_deg.to_radians(),
            ),
            s_g: ShField::random(s ^ 0x6A90_0004, lmin, lmax, dec),
            dome: p.dome_incongruity,
            d_a: frame.acetabular_pole,
            cos_rim: p.rim_deg.to_radians().cos(),
            local: p.local_incongruity,
            s_l: ShField::random(s ^ 0x10CA_0005, lmin, lmax, dec),
        }
    }
}

// ------------------------------------------------------------ geometry

/// Best fits of the subject-specific bone–cartilage interfaces (Table 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HipFits {
    /// Femoral bone–cartilage interface, sphere.
    pub femur_sphere: SphereFit,
    /// Femoral bone–cartilage interface, conchoid.
    pub femur_conchoid: ConchoidFit,
    /// Acetabular bone–cartilage interface, sphere.
    pub acetabulum_sphere: SphereFit,
    /// Acetabular bone–cartilage interface, conchoid.
    pub acetabulum_conchoid: ConchoidFit,
}

/// A hip geometry ready to mesh: four radial surfaces, cartilage regions,
/// bone shell thicknesses and the variant it represents.
#[derive(Debug, Clone, PartialEq)]
pub struct HipGeometry {
    /// Parameters it was synthesised from.
    pub params: HipParams,
    /// Which of the six models this is.
    pub variant: Variant,
    /// Anatomical frame.
    pub frame: AnatomicalFrame,
    /// Femoral cartilage region.
    pub femoral_cap: FemoralCap,
    /// Acetabular cartilage region.
    pub lunate: Lunate,
    /// Femoral bone–cartilage interface.
    pub femoral_bone: Surface,
    /// Femoral articular surface.
    pub femoral_articular: Surface,
    /// Acetabular articular surface.
    pub acetabular_articular: Surface,
    /// Acetabular bone–cartilage interface.
    pub acetabular_bone: Surface,
    /// Femoral cortical shell thickness (mm), meshed under the cartilage.
    pub femoral_cortical_thickness: f64,
    /// Acetabular cortical shell thickness (mm), meshed under the cartilage.
    pub acetabular_cortical_thickness: f64,
    /// Bones to be treated as rigid (Model 2).
    pub bone_rigid: bool,
    /// Fits of the subject-specific bone interfaces (shared by all variants).
    pub fits: HipFits,
    /// Constant cartilage thickness used (Models 1, 4, 5), mm.
    pub constant_thickness: Option<f64>,
    /// The subject-specific fields (for diagnostics, e.g. the rest contact).
    pub fields: Arc<SsmFields>,
}

impl HipGeometry {
    /// Fibonacci sample directions on the femoral cartilage.
    pub fn femoral_directions(&self) -> Vec<[f64; 3]> {
        fibonacci_directions(self.params.fit_samples)
            .into_iter()
            .filter(|u| self.femoral_cap.contains(*u))
            .collect()
    }

    /// Fibonacci sample directions on the acetabular lunate cartilage.
    pub fn acetabular_directions(&self) -> Vec<[f64; 3]> {
        fibonacci_directions(self.params.fit_samples)
            .into_iter()
            .filter(|u| {
                let (psi, phi) = self.frame.acetabular_polar(*u);
                self.lunate.contains(psi, phi)
            })
            .collect()
    }

    /// Femoral bone–cartilage interface nodes used for the fits (mm).
    pub fn femoral_bone_points(&self) -> Vec<[f64; 3]> {
        points_on(&self.femoral_bone, &self.femoral_directions())
    }

    /// Acetabular bone–cartilage interface nodes used for the fits (mm).
    pub fn acetabular_bone_points(&self) -> Vec<[f64; 3]> {
        points_on(&self.acetabular_bone, &self.acetabular_directions())
    }
}

fn points_on(s: &Surface, dirs: &[[f64; 3]]) -> Vec<[f64; 3]> {
    dirs.iter()
        .map(|u| {
            let r = s.radius(*u);
            [r * u[0], r * u[1], r * u[2]]
        })
        .collect()
}

/// Fit spheres and conchoids to both bone–cartilage interfaces of `g`.
pub fn fit_hip(g: &HipGeometry) -> Result<HipFits, GeometryError> {
    let fp = g.femoral_bone_points();
    let ap = g.acetabular_bone_points();
    let femur_sphere = fit_sphere(&fp)?;
    let femur_conchoid = fit_conchoid_from_sphere(&fp, &femur_sphere)?;
    let acetabulum_sphere = fit_sphere(&ap)?;
    let acetabulum_conchoid = fit_conchoid_from_sphere(&ap, &acetabulum_sphere)?;
    Ok(HipFits {
        femur_sphere,
        femur_conchoid,
        acetabulum_sphere,
        acetabulum_conchoid,
    })
}

/// Synthesise the subject-specific hip (Variant::SubjectSpecific) and fit
/// its bone–cartilage interfaces.
pub fn synthesize(p: &HipParams) -> Result<HipGeometry, GeometryError> {
    let mut g = synthesize_unfitted(p)?;
    g.fits = fit_hip(&g)?;
    Ok(g)
}

/// Rebuild the subject-specific hip with fits computed earlier by
/// [`synthesize`] for the same parameters (the fits are the expensive part;
/// the mesh stage reuses the geometry stage's). The caller guarantees that
/// `fits` belong to `p`; the runner does so by keying both on `p`.
pub fn synthesize_with_fits(p: &HipParams, fits: HipFits) -> Result<HipGeometry, GeometryError> {
    let mut g = synthesize_unfitted(p)?;
    g.fits = fits;
    Ok(g)
}

/// The surfaces of the subject-specific hip, with placeholder (zero) fits.
fn synthesize_unfitted(p: &HipParams) -> Result<HipGeometry, GeometryError> {
    p.validate()?;
    let frame = AnatomicalFrame::from_params(p);
    let fields = Arc::new(SsmFields::new(p, &frame));
    let ssm = |layer| Surface::Ssm {
        fields: fields.clone(),
        layer,
    };
    let dummy_sphere = SphereFit {
        centre: [0.0; 3],
        radius: 0.0,
        fit_error: 0.0,
        max_distance: 0.0,
        n_points: 0,
    };
    let dummy_conchoid = ConchoidFit {
        centre: [0.0; 3],
        axis: [0.0, 0.0, 1.0],
        a: 0.0,
        b: 0.0,
        offset: 0.0,
        fit_error: 0.0,
        sphere: dummy_sphere,
    };
    Ok(HipGeometry {
        params: p.clone(),
        variant: Variant::SubjectSpecific,
        frame,
        femoral_cap: FemoralCap {
            axis: frame.femoral_axis,
            half_angle: p.femoral_coverage_deg.to_radians(),
        },
        lunate: Lunate {
            rim: p.rim_deg.to_radians(),
            fossa: p.fossa_deg.to_radians(),
            fossa_eccentricity: p.fossa_eccentricity_deg.to_radians(),
            notch_half_width: 0.5 * p.notch_width_deg.to_radians(),
        },
        femoral_bone: ssm(SsmLayer::FemoralBone),
        femoral_articular: ssm(SsmLayer::FemoralArticular),
        acetabular_articular: ssm(SsmLayer::AcetabularArticular),
        acetabular_bone: ssm(SsmLayer::AcetabularBone),
        femoral_cortical_thickness: p.femoral_cortical_thickness,
        acetabular_cortical_thickness: p.acetabular_cortical_thickness,
        bone_rigid: false,
        fits: HipFits {
            femur_sphere: dummy_sphere,
            femur_conchoid: dummy_conchoid,
            acetabulum_sphere: dummy_sphere,
            acetabulum_conchoid: dummy_conchoid,
        },
        constant_thickness: None,
        fields,
    })
}

/// Calibration targets (Table 2 of Anderson et al. 2010, mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Table2Targets {
    /// Femur sphere radius.
    pub femur_radius: f64,
    /// Femur sphere fit error.
    pub femur_sphere_error: f64,
    /// Femur conchoid fit error.
    pub femur_conchoid_error: f64,
    /// Acetabulum sphere radius.
    pub acetabulum_radius: f64,
    /// Acetabulum sphere fit error.
    pub acetabulum_sphere_error: f64,
}

impl Default for Table2Targets {
    /// The published Table 2 values.
    fn default() -> Self {
        Self {
            femur_radius: 25.055,
            femur_sphere_error: 0.182,
            femur_conchoid_error: 0.172,
            acetabulum_radius: 27.623,
            acetabulum_sphere_error: 0.531,
        }
    }
}

/// Outcome of [`calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Calibrated parameters.
    pub params: HipParams,
    /// Fits at the calibrated parameters.
    pub fits: HipFits,
    /// Iterations used.
    pub iterations: usize,
    /// Largest relative deviation from the targets at the end.
    pub max_relative_residual: f64,
}

/// Largest relative deviation of fits from the targets.
pub fn table2_residual(f: &HipFits, t: &Table2Targets) -> f64 {
    [
        f.femur_sphere.radius / t.femur_radius,
        f.femur_sphere.fit_error / t.femur_sphere_error,
        f.femur_conchoid.fit_error / t.femur_conchoid_error,
        f.acetabulum_sphere.radius / t.acetabulum_radius,
        f.acetabulum_sphere.fit_error / t.acetabulum_sphere_error,
    ]
    .iter()
    .map(|r| (r - 1.0).abs())
    .fold(0.0, f64::max)
}

/// Fixed-point calibration of `(R_fa, t_a0, τ_f, A_z, τ_a)` to the targets
/// (module docs); stops when every target is met to `tol` (relative).
pub fn calibrate(
    start: &HipParams,
    targets: &Table2Targets,
    tol: f64,
    max_iter: usize,
) -> Result<Calibration, GeometryError> {
    let mut p = start.clone();
    let mut last = f64::INFINITY;
    for it in 0..=max_iter {
        let g = synthesize(&p)?;
        let f = g.fits;
        let res = table2_residual(&f, targets);
        last = res;
        if res <= tol {
            return Ok(Calibration {
                params: p,
                fits: f,
                iterations: it,
                max_relative_residual: res,
            });
        }
        if it == max_iter {
            break;
        }
        p.femoral_articular_radius += targets.femur_radius - f.femur_sphere.radius;
        p.acetabular_thickness += targets.acetabulum_radius - f.acetabulum_sphere.radius;
        p.acetabular_thickness_variation *=
            targets.acetabulum_sphere_error / f.acetabulum_sphere.fit_error;
        p.femoral_thickness_variation *= targets.femur_conchoid_error / f.femur_conchoid.fit_error;
        let want =
            (targets.femur_sphere_error.powi(2) - targets.femur_conchoid_error.powi(2)).max(1e-8);
        let have =
            (f.femur_sphere.fit_error.powi(2) - f.femur_conchoid.fit_error.powi(2)).max(1e-8);
        p.femoral_conchoid_amplitude *= (want / have).sqrt().clamp(0.5, 2.0);
    }
    Err(GeometryError::CalibrationFailed(last))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::ssm::soft_floor;

    #[test]
    fn frame_is_orthonormal_and_anatomical() {
        let f = AnatomicalFrame::from_params(&HipParams::default());
        for v in [
            f.femoral_axis,
            f.acetabular_pole,
            f.acetabular_e1,
            f.acetabular_e2,
        ] {
            assert!((dot(v, v) - 1.0).abs() < 1e-12);
        }
        assert!(dot(f.acetabular_pole, f.acetabular_e1).abs() < 1e-12);
        assert!(f.acetabular_e1[2] > 0.0, "e1 superior");
        assert!(f.acetabular_e2[1] > 0.0, "e2 anterior");
        assert!(
            f.acetabular_pole[0] < 0.0 && f.acetabular_pole[2] > 0.0,
            "dome medial-superior"
        );
        assert!(f.femoral_axis[0] < 0.0 && f.femoral_axis[1] > 0.0 && f.femoral_axis[2] > 0.0);
        let u = f.acetabular_direction(0.7, 4.0);
        let (psi, phi) = f.acetabular_polar(u);
        assert!((psi - 0.7).abs() < 1e-12 && (phi - 4.0).abs() < 1e-12);
    }

    /// The default specimen's frame, and the gap that `edit` adds to the
    /// default specimen's at each direction.
    fn added_gap(edit: impl Fn(&mut HipParams)) -> (AnatomicalFrame, impl Fn([f64; 3]) -> f64) {
        let base = HipParams::default();
        let mut changed = base.clone();
        edit(&mut changed);
        let frame = AnatomicalFrame::from_params(&base);
        let plain = SsmFields::new(&base, &frame);
        let changed = SsmFields::new(&changed, &frame);
        (frame, move |u| changed.gap(u) - plain.gap(u))
    }

    #[test]
    fn dome_incongruity_deepens_the_dome_and_leaves_the_rim() {
        let base = HipParams::default();
        let (frame, added) = added_gap(|p| p.dome_incongruity = 0.6);
        let rim = base.rim_deg.to_radians();
        let extra = |psi: f64, phi: f64| added(frame.acetabular_direction(psi, phi));
        for phi in [0.0, 1.0, 2.5, 4.0] {
            // D at the pole, D·h² between, nothing at or beyond the rim
            assert!((extra(0.0, phi) - 0.6).abs() < 1e-12);
            let psi = 0.5 * rim;
            let h = (psi.cos() - rim.cos()) / (1.0 - rim.cos());
            assert!((extra(psi, phi) - 0.6 * h * h).abs() < 1e-12);
            assert!(extra(rim, phi).abs() < 1e-12);
            assert_eq!(extra(rim + 0.2, phi), 0.0);
        }
        // off by default, so the calibrated specimen is unchanged
        assert_eq!(base.dome_incongruity, 0.0);
        assert_eq!(base.local_incongruity, 0.0);
        assert!(
            HipParams {
                dome_incongruity: -0.1,
                ..base
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn local_incongruity_adds_a_patchy_gap_of_its_mean() {
        let (_, added) = added_gap(|p| p.local_incongruity = 0.2);
        let extra: Vec<f64> = fibonacci_directions(4000).into_iter().map(added).collect();
        let mean = extra.iter().sum::<f64>() / extra.len() as f64;
        let min = extra.iter().copied().fold(f64::INFINITY, f64::min);
        let max = extra.iter().copied().fold(0.0, f64::max);
        // S_l has unit RMS and zero mean, so L(1 + S)^2/2 has mean L; the
        // floor at S = -1 takes a little off
        assert!(mean > 0.15 && mean <= 0.2, "mean {mean}");
        let closed = extra.iter().filter(|&&x| x == 0.0).count();
        assert!(
            min == 0.0 && closed > 40,
            "closed in patches: {closed} of 4000"
        );
        assert!(max > 0.5, "and opens elsewhere: max {max}");
    }

    #[test]
    fn lunate_membership() {
        let l = Lunate {
            rim: 85f64.to_radians(),
            fossa: 36f64.to_radians(),
            fossa_eccentricity: 8f64.to_radians(),
            notch_half_width: 25f64.to_radians(),
        };
        assert!(l.contains(60f64.to_radians(), 0.0));
        assert!(!l.contains(20f64.to_radians(), 0.0), "fossa");
        assert!(!l.contains(60f64.to_radians(), PI), "notch");
        assert!(!l.contains(88f64.to_radians(), 1.0), "beyond rim");
        assert!(l.contains(60f64.to_radians(), PI + 0.5));
    }

    #[test]
    fn soft_floor_behaves() {
        assert!((soft_floor(2.0, 0.35, 0.1) - 2.0).abs() < 1e-6);
        assert!(soft_floor(-5.0, 0.35, 0.1) >= 0.35);
        assert!(soft_floor(0.35, 0.35, 0.1) > 0.35);
    }

    #[test]
    fn published_ranges_are_the_ones_enforced() {
        let d = HipParams::default;
        let at = |p: HipParams| p.validate();
        let r = HipParams::RIM_DEG;
        assert!(
            at(HipParams {
                rim_deg: r.max,
                fossa_deg: 36.0,
                ..d()
            })
            .is_ok()
        );
        assert_eq!(
            at(HipParams {
                rim_deg: r.max + 1e-9,
                ..d()
            }),
            Err(GeometryError::OutOfRange {
                name: "rim_deg",
                value: r.max + 1e-9,
                range: r
            })
        );
        let e = at(HipParams {
            local_incongruity: -0.1,
            ..d()
        })
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid parameter `local_incongruity` = -0.1: must be in [0, 2]"
        );
        let top = HipParams::SH_MAX_DEGREE.max as usize;
        assert!(
            at(HipParams {
                sh_max_degree: top,
                ..d()
            })
            .is_ok()
        );
        assert!(matches!(
            at(HipParams {
                sh_max_degree: top + 1,
                ..d()
            }),
            Err(GeometryError::OutOfRange {
                name: "sh_max_degree",
                ..
            })
        ));
    }

    #[test]
    fn bad_params_are_errors() {
        let d = HipParams::default;
        let p = HipParams {
            femoral_thickness: -1.0,
            ..d()
        };
        assert!(matches!(
            synthesize(&p),
            Err(GeometryError::InvalidParameter { .. })
        ));
        assert!(
            HipParams {
                fossa_deg: 84.0,
                ..d()
            }
            .validate()
            .is_err()
        );
        let nan = HipParams {
            femoral_articular_radius: f64::NAN,
            ..d()
        };
        assert!(nan.validate().is_err());
        assert!(
            HipParams {
                fit_samples: 10,
                ..d()
            }
            .validate()
            .is_err()
        );
        assert!(
            HipParams {
                sh_max_degree: 1,
                ..d()
            }
            .validate()
            .is_err()
        );
        assert!(
            HipParams {
                femoral_cortical_thickness: 0.0,
                ..d()
            }
            .validate()
            .is_err()
        );
        assert!(
            HipParams {
                incongruity: -0.1,
                ..d()
            }
            .validate()
            .is_err()
        );
        assert!(d().validate().is_ok());
    }
}
