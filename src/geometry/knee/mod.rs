//! Synthetic knee specimen (mm) for the tibiofemoral osteochondral-graft test
//! of Day, Jones, Mengoni & Wilcox (2024): distal femoral condyles, tibial
//! plateau, cartilage thickness fields, a BV/TV field for the bones, the
//! flexion axis, femur positioning at a flexion angle, and the interventions
//! (holes, grafts, pins).
//!
//! # Frames
//! *Global (= tibia) frame*: `+x` lateral, `+y` anterior, `+z` superior (the
//! load axis; the femur sits above the tibia). The centres of the tibial
//! compartments lie at `z = 0`.
//!
//! *Femur frame*: the flexion axis is the `x` axis through the origin (the
//! transepicondylar / cylindrical axis through the centres of the posterior
//! condylar arcs, Eckhoff et al. 2005, Hollister et al. 1993). At zero
//! flexion the femur frame is parallel to the global frame.
//!
//! # Condyles
//! Each condyle's sagittal profile is a convex curve `P(θ)` in the `(y, z)`
//! plane parameterised by the angle `θ` of its outward normal
//! `n(θ) = (0, −sin θ, −cos θ)` (θ = 0 distal, θ = 90° posterior). Its radius
//! of curvature `ρ(θ)` is `distal_radius` for `θ ≤ ramp_start`, falls
//! linearly to `posterior_radius` at `ramp_end`, and stays there (a two-arc
//! profile with a linear-curvature transition, cf. the extension/flexion
//! facets of Iwaki et al. 2000, Freeman & Pinskerova 2005). The posterior
//! arc is centred on the flexion axis; the distal part is closed-form
//! integrated from it (`P' = ρ t`, `t = dn/dθ`). Because `θ` is the normal
//! angle, **the point that is lowest when the femur is flexed by `φ` is
//! `P(φ)`**, which is what makes "loaded along its axis at φ° flexion"
//! precise. Across the condyle, the surface drops by a coronal circle of
//! radius `coronal_radius`: the articular surface is
//! `X(u, θ) = (x_c + u, P(θ) + d_a(u, θ)·n(θ))` with
//! `d_a = −(R_c − √(R_c² − u²)) + ε·S(u, v)`, `v` the arc length along the
//! profile from θ = 0 and `S` a seeded unit-RMS random Fourier field.
//! "Condyle coordinates" `(u, θ, d)` address any point near a condyle
//! (`d` = signed distance along `n(θ)` from the nominal profile).
//!
//! # Cartilage and bone
//! Thickness `t = max(t_min, t_edge + (t_0 − t_edge)(1 − ū²)(1 − v̄²) + τ S)`
//! (normalised patch coordinates `ū, v̄ ∈ [−1, 1]`: thinner at the edges).
//! Tibial compartments are height fields `z = T(x, y)` over an ellipse:
//! medial concave, lateral sagittally convex and coronally nearly flat.
//! BV/TV at depth `δ` below the bone–cartilage interface (subchondral
//! plate): `clamp(deep + (subchondral − deep)·e^(−δ/λ) + σ S)`, decreasing
//! with depth as described by Day et al. (2024, discussion: "a notable
//! decline in density across the 1 to 2 cm region beneath the cortical
//! shell").
//!
//! # Positioning rule
//! [`place_femur`]: rotate the femur by `+φ` about the flexion axis (right
//! hand about `+x`, which brings the posterior condyles down), translate
//! it antero-posteriorly so that the lowest point of the medial condyle's
//! centre line lies above the centre (the bottom) of the concave medial
//! dish — where a frictionless condyle comes to rest under an axial load,
//! and where an experimenter aligns the joint in the jig (without this the
//! distal condyle sits over the anterior rim at 0°) — then translate it
//! along `z` so that the smallest *vertical* distance
//! `z_femur(x, y) − T(x, y)` between the **intact** femoral articular
//! surface and the tibial articular surface, over the points above a tibial
//! compartment, equals `placement_gap` (default 0.05 mm). Holes do not
//! change the placement (the experiment aligns the joint, then loads under
//! force control).

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};
use thiserror::Error;

mod holes;
mod placement;

pub use holes::*;
pub use placement::*;

use crate::geometry::ParamRange;
use crate::geometry::rng::SplitMix64;

/// Errors of the knee geometry and interventions.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KneeError {
    /// A parameter is out of its admissible range.
    #[error("invalid knee parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// What is required.
        reason: &'static str,
    },
    /// A parameter lies outside its published range (e.g. [`FLEXION_DEG`]).
    #[error("invalid knee parameter `{name}` = {value}: must be in [{}, {}]", range.min, range.max)]
    OutOfRange {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// The admissible range.
        range: ParamRange,
    },
    /// A point could not be mapped to condyle coordinates.
    #[error("point outside the condyle chart: {0}")]
    OutsideChart(&'static str),
    /// The femur could not be placed (no femoral point above the plateau).
    #[error("femur placement failed: {0}")]
    Placement(&'static str),
}

/// Which femoral condyle / tibial compartment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Condyle {
    /// Medial (−x).
    Medial,
    /// Lateral (+x).
    Lateral,
}

/// One femoral condyle (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CondyleParams {
    /// `x` of the condyle centre line (mm).
    pub centre_x: f64,
    /// Meshed medio-lateral width of the articular surface (mm).
    pub width: f64,
    /// Sagittal radius of curvature of the distal (extension) arc (mm).
    pub distal_radius: f64,
    /// Sagittal radius of the posterior (flexion) arc, centred on the axis (mm).
    pub posterior_radius: f64,
    /// Coronal radius of the condyle cross-section (mm).
    pub coronal_radius: f64,
    /// Cartilage thickness at the patch centre (mm).
    pub cartilage_thickness: f64,
    /// Cartilage thickness at the patch edges (mm).
    pub edge_thickness: f64,
}

/// One tibial compartment (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlateauParams {
    /// `x` of the compartment centre (mm).
    pub centre_x: f64,
    /// `y` of the compartment centre (mm).
    pub centre_y: f64,
    /// Height `z` of the compartment centre (mm).
    pub centre_z: f64,
    /// Medio-lateral semi-axis of the meshed elliptical patch (mm).
    pub semi_ml: f64,
    /// Antero-posterior semi-axis (mm).
    pub semi_ap: f64,
    /// Sagittal radius of curvature; positive = concave (dish), negative =
    /// convex (mm). `|R| ≥ 10`.
    pub sagittal_radius: f64,
    /// Coronal radius of curvature, same sign convention (mm).
    pub coronal_radius: f64,
    /// Cartilage thickness at the centre (mm).
    pub cartilage_thickness: f64,
    /// Cartilage thickness at the rim (mm).
    pub edge_thickness: f64,
}

/// Bone volume fraction field (dimensionless).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BvtvParams {
    /// BV/TV directly under the subchondral plate.
    pub subchondral: f64,
    /// BV/TV far below the plate.
    pub deep: f64,
    /// Decay length of the depth profile (mm).
    pub decay_length: f64,
    /// RMS of the seeded in-plane variation.
    pub variation: f64,
    /// Lower clamp.
    pub min: f64,
    /// Upper clamp.
    pub max: f64,
}

/// Parameters of the synthetic knee (lengths mm, angles deg). Defaults are
/// typical adult dimensions; where a number is an assumption it says so.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KneeParams {
    /// Seed of all random fields.
    pub seed: u64,
    /// Medial condyle (default: centre x −23, width 26, distal radius 38,
    /// posterior radius 21, coronal radius 30; sagittal radii as the
    /// extension/flexion facets of Iwaki et al. 2000 ≈ 35–40 / ≈ 20–22 mm;
    /// widths and coronal radius are assumptions of typical size).
    pub medial: CondyleParams,
    /// Lateral condyle (default: centre x +23, width 26, distal 34,
    /// posterior 20, coronal 28; assumptions as above).
    pub lateral: CondyleParams,
    /// Flexion angle where the sagittal radius starts to fall (deg;
    /// assumption 10°).
    pub ramp_start_deg: f64,
    /// Flexion angle where it reaches the posterior radius (deg; assumption 35°).
    pub ramp_end_deg: f64,
    /// First normal angle of the modelled profile (deg, anterior extension).
    pub profile_min_deg: f64,
    /// Last normal angle of the modelled profile (deg, posterior).
    pub profile_max_deg: f64,
    /// Depth of the femoral bone slab below the nominal profile (mm); must
    /// exceed the deepest hole plus cartilage with a margin.
    pub femoral_bone_depth: f64,
    /// Medial tibial compartment (concave).
    pub medial_plateau: PlateauParams,
    /// Lateral tibial compartment (convex sagittally, nearly flat coronally;
    /// centre 1.5 mm above the medial one — an assumption that puts both
    /// compartments within ≈ 0.5 mm of contact over 0–30° flexion, as the
    /// smaller lateral radii would otherwise leave a 1–2 mm lateral gap).
    pub lateral_plateau: PlateauParams,
    /// Depth of the tibial bone slab: bottom plane at `z = −depth` (mm).
    pub tibial_bone_depth: f64,
    /// RMS of the articular irregularity `ε` (mm).
    pub articular_irregularity: f64,
    /// RMS of the irregular thickness variation `τ` (mm).
    pub thickness_variation: f64,
    /// Mean wavelength of the random Fourier fields (mm).
    pub irregularity_wavelength: f64,
    /// Floor of all cartilage thicknesses (mm).
    pub min_thickness: f64,
    /// BV/TV field of femur and tibia.
    pub bvtv: BvtvParams,
    /// Minimal vertical femur–tibia gap after positioning (mm).
    pub placement_gap: f64,
}

impl Default for KneeParams {
    /// Typical adult knee. Cartilage: femoral ≈ 2 mm, tibial 2.5 (medial)
    /// and 3.0 mm (lateral), thinner at the edges (order of magnitude as in
    /// MRI/µCT cartilage maps, e.g. Shepherd & Seedhom 1999; values are
    /// assumptions). BV/TV 0.85 → 0.40 with a 5 mm decay: mean over the
    /// first 10 mm ≈ 0.59, between the two host specimens of Day et al.
    /// (2024, Table 1: 0.818 and 0.458).
    fn default() -> Self {
        let condyle = |x, rd, rp, rc| CondyleParams {
            centre_x: x,
            width: 26.0,
            distal_radius: rd,
            posterior_radius: rp,
            coronal_radius: rc,
            cartilage_thickness: 2.0,
            edge_thickness: 1.0,
        };
        Self {
            seed: 1,
            medial: condyle(-23.0, 38.0, 21.0, 30.0),
            lateral: condyle(23.0, 34.0, 20.0, 28.0),
            ramp_start_deg: 10.0,
            ramp_end_deg: 35.0,
            profile_min_deg: -15.0,
            profile_max_deg: 65.0,
            femoral_bone_depth: 16.0,
            medial_plateau: PlateauParams {
                centre_x: -23.0,
                centre_y: -1.0,
                centre_z: 0.0,
                semi_ml: 12.0,
                semi_ap: 17.0,
                sagittal_radius: 80.0,
                coronal_radius: 60.0,
                cartilage_thickness: 2.5,
                edge_thickness: 1.2,
            },
            lateral_plateau: PlateauParams {
                centre_x: 23.0,
                centre_y: -1.0,
                centre_z: 1.5,
                semi_ml: 12.0,
                semi_ap: 16.0,
                sagittal_radius: -100.0,
                coronal_radius: 300.0,
                cartilage_thickness: 3.0,
                edge_thickness: 1.2,
            },
            tibial_bone_depth: 12.0,
            articular_irregularity: 0.04,
            thickness_variation: 0.1,
            irregularity_wavelength: 10.0,
            min_thickness: 0.5,
            bvtv: BvtvParams {
                subchondral: 0.85,
                deep: 0.40,
                decay_length: 5.0,
                variation: 0.02,
                min: 0.2,
                max: 0.9,
            },
            placement_gap: 0.05,
        }
    }
}

fn bad(name: &'static str, value: f64, reason: &'static str) -> KneeError {
    KneeError::InvalidParameter {
        name,
        value,
        reason,
    }
}

fn pos(name: &'static str, v: f64) -> Result<(), KneeError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(name, v, "must be finite and > 0"))
    }
}

fn nonneg(name: &'static str, v: f64) -> Result<(), KneeError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(name, v, "must be finite and ≥ 0"))
    }
}

impl CondyleParams {
    fn validate(&self, min_t: f64) -> Result<(), KneeError> {
        if !self.centre_x.is_finite() {
            return Err(bad("condyle.centre_x", self.centre_x, "must be finite"));
        }
        pos("condyle.width", self.width)?;
        pos("condyle.posterior_radius", self.posterior_radius)?;
        pos("condyle.distal_radius", self.distal_radius)?;
        pos("condyle.coronal_radius", self.coronal_radius)?;
        if self.width / 2.0 >= 0.9 * self.coronal_radius {
            return Err(bad(
                "condyle.width",
                self.width,
                "half-width must be < 0.9 × coronal_radius",
            ));
        }
        pos("condyle.cartilage_thickness", self.cartilage_thickness)?;
        pos("condyle.edge_thickness", self.edge_thickness)?;
        if self.cartilage_thickness < min_t || self.edge_thickness < min_t {
            return Err(bad(
                "condyle.edge_thickness",
                self.edge_thickness,
                "thicknesses must be ≥ min_thickness",
            ));
        }
        Ok(())
    }
}

impl PlateauParams {
    fn validate(&self, min_t: f64) -> Result<(), KneeError> {
        if !(self.centre_x.is_finite() && self.centre_y.is_finite() && self.centre_z.is_finite()) {
            return Err(bad("plateau.centre", self.centre_x, "must be finite"));
        }
        pos("plateau.semi_ml", self.semi_ml)?;
        pos("plateau.semi_ap", self.semi_ap)?;
        for (n, r) in [
            ("plateau.sagittal_radius", self.sagittal_radius),
            ("plateau.coronal_radius", self.coronal_radius),
        ] {
            if !(r.is_finite() && r.abs() >= 10.0) {
                return Err(bad(n, r, "must be finite with |R| ≥ 10 mm"));
            }
        }
        pos("plateau.cartilage_thickness", self.cartilage_thickness)?;
        pos("plateau.edge_thickness", self.edge_thickness)?;
        if self.cartilage_thickness < min_t || self.edge_thickness < min_t {
            return Err(bad(
                "plateau.edge_thickness",
                self.edge_thickness,
                "thicknesses must be ≥ min_thickness",
            ));
        }
        Ok(())
    }
}

impl KneeParams {
    /// Check every parameter; nothing downstream panics on a validated set.
    pub fn validate(&self) -> Result<(), KneeError> {
        pos("min_thickness", self.min_thickness)?;
        self.medial.validate(self.min_thickness)?;
        self.lateral.validate(self.min_thickness)?;
        if self.medial.centre_x + self.medial.width / 2.0
            > self.lateral.centre_x - self.lateral.width / 2.0
        {
            return Err(bad(
                "medial.centre_x",
                self.medial.centre_x,
                "the medial condyle must lie medial (−x) of the lateral one without overlap",
            ));
        }
        let (a, b) = (self.ramp_start_deg, self.ramp_end_deg);
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(bad("ramp_end_deg", b, "need ramp_start_deg < ramp_end_deg"));
        }
        let (lo, hi) = (self.profile_min_deg, self.profile_max_deg);
        if !(lo.is_finite() && hi.is_finite() && lo < hi && lo >= -60.0 && hi <= 120.0) {
            return Err(bad(
                "profile_max_deg",
                hi,
                "need −60 ≤ profile_min_deg < profile_max_deg ≤ 120",
            ));
        }
        pos("femoral_bone_depth", self.femoral_bone_depth)?;
        let rmin = self
            .medial
            .posterior_radius
            .min(self.lateral.posterior_radius)
            .min(self.medial.distal_radius)
            .min(self.lateral.distal_radius);
        if self.femoral_bone_depth >= 0.9 * rmin {
            return Err(bad(
                "femoral_bone_depth",
                self.femoral_bone_depth,
                "must be < 0.9 × the smallest sagittal radius (offset surfaces stay regular)",
            ));
        }
        self.medial_plateau.validate(self.min_thickness)?;
        self.lateral_plateau.validate(self.min_thickness)?;
        pos("tibial_bone_depth", self.tibial_bone_depth)?;
        nonneg("articular_irregularity", self.articular_irregularity)?;
        nonneg("thickness_variation", self.thickness_variation)?;
        pos("irregularity_wavelength", self.irregularity_wavelength)?;
        if self.articular_irregularity > 0.5 || self.thickness_variation > 0.5 {
            return Err(bad(
                "articular_irregularity",
                self.articular_irregularity.max(self.thickness_variation),
                "irregularity amplitudes must be ≤ 0.5 mm (low amplitude)",
            ));
        }
        let v = &self.bvtv;
        for (n, x) in [
            ("bvtv.subchondral", v.subchondral),
            ("bvtv.deep", v.deep),
            ("bvtv.min", v.min),
            ("bvtv.max", v.max),
        ] {
            if !(x.is_finite() && x > 0.0 && x <= 1.0) {
                return Err(bad(n, x, "must be in (0, 1]"));
            }
        }
        if v.min > v.max {
            return Err(bad("bvtv.min", v.min, "must be ≤ bvtv.max"));
        }
        pos("bvtv.decay_length", v.decay_length)?;
        nonneg("bvtv.variation", v.variation)?;
        nonneg("placement_gap", self.placement_gap)?;
        Ok(())
    }

    /// The parameters of one condyle.
    pub fn condyle(&self, c: Condyle) -> &CondyleParams {
        match c {
            Condyle::Medial => &self.medial,
            Condyle::Lateral => &self.lateral,
        }
    }

    /// The parameters of one tibial compartment.
    pub fn plateau(&self, c: Condyle) -> &PlateauParams {
        match c {
            Condyle::Medial => &self.medial_plateau,
            Condyle::Lateral => &self.lateral_plateau,
        }
    }
}

// ------------------------------------------------------------ random fields

/// Seeded random 2-D Fourier field of unit RMS: `Σ a cos(k·x + φ)`, 12 modes
/// with wavelengths uniform in `[λ/2, 2λ]` and isotropic directions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fourier2 {
    /// Modes `(kx, ky, phase)`.
    pub modes: Vec<[f64; 3]>,
}

impl Fourier2 {
    /// New field from `seed` with mean wavelength `lambda` (mm).
    pub fn random(seed: u64, lambda: f64) -> Self {
        let mut r = SplitMix64::new(seed);
        let modes = (0..12)
            .map(|_| {
                let wl = lambda * (0.5 + 1.5 * r.next_f64());
                let ang = 2.0 * PI * r.next_f64();
                let k = 2.0 * PI / wl;
                [k * ang.cos(), k * ang.sin(), 2.0 * PI * r.next_f64()]
            })
            .collect();
        Self { modes }
    }

    /// Value at `(x, y)` (unit RMS over a large area).
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        let a = (2.0 / self.modes.len() as f64).sqrt();
        self.modes
            .iter()
            .map(|m| a * (m[0] * x + m[1] * y + m[2]).cos())
            .sum()
    }
}

// ------------------------------------------------------------ profile

/// Sagittal condyle profile (see module docs), angles in radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// Distal radius (mm).
    pub distal_radius: f64,
    /// Posterior radius (mm).
    pub posterior_radius: f64,
    /// Ramp start (rad).
    pub ramp_start: f64,
    /// Ramp end (rad).
    pub ramp_end: f64,
}

/// Outward normal of the profile at normal angle `t`, as `(y, z)`.
pub fn normal2(t: f64) -> [f64; 2] {
    [-t.sin(), -t.cos()]
}

/// Unit tangent `dn/dθ` of the profile (towards increasing θ), as `(y, z)`.
pub fn tangent2(t: f64) -> [f64; 2] {
    [-t.cos(), t.sin()]
}

impl Profile {
    /// Radius of curvature at normal angle `t` (mm).
    pub fn rho(&self, t: f64) -> f64 {
        if t <= self.ramp_start {
            self.distal_radius
        } else if t >= self.ramp_end {
            self.posterior_radius
        } else {
            let s = (t - self.ramp_start) / (self.ramp_end - self.ramp_start);
            self.distal_radius + (self.posterior_radius - self.distal_radius) * s
        }
    }

    /// Profile point `P(t)` as `(y, z)` in the femur frame (mm).
    pub fn point(&self, t: f64) -> [f64; 2] {
        let (rp, rd) = (self.posterior_radius, self.distal_radius);
        let (ta, tb) = (self.ramp_start, self.ramp_end);
        let n = normal2;
        let f = |p: f64| {
            let (a, b) = (n(p), tangent2(p));
            [p * a[0] + b[0], p * a[1] + b[1]]
        };
        if t >= tb {
            let q = n(t);
            return [rp * q[0], rp * q[1]];
        }
        // P(t) = P(tb) − ∫_t^tb ρ t̂ dφ, ramp ρ = a + bφ on [ta, tb].
        let slope = (rp - rd) / (tb - ta);
        let a0 = rd - slope * ta;
        let ramp = |lo: f64, hi: f64| {
            let (nl, nh, fl, fh) = (n(lo), n(hi), f(lo), f(hi));
            [
                a0 * (nh[0] - nl[0]) + slope * (fh[0] - fl[0]),
                a0 * (nh[1] - nl[1]) + slope * (fh[1] - fl[1]),
            ]
        };
        let pb = n(tb);
        let pb = [rp * pb[0], rp * pb[1]];
        if t >= ta {
            let i = ramp(t, tb);
            return [pb[0] - i[0], pb[1] - i[1]];
        }
        let i = ramp(ta, tb);
        let pa = [pb[0] - i[0], pb[1] - i[1]];
        let (na, nt) = (n(ta), n(t));
        [pa[0] - rd * (na[0] - nt[0]), pa[1] - rd * (na[1] - nt[1])]
    }

    /// Support function `h(t) = P(t)·n(t)`: distance of the lowest point
    /// below the flexion axis when the femur is flexed by `t` (mm).
    pub fn support(&self, t: f64) -> f64 {
        let (p, n) = (self.point(t), normal2(t));
        p[0] * n[0] + p[1] * n[1]
    }

    /// `∫_0^t ρ dθ`: arc length from the θ = 0 point (negative for t < 0).
    pub fn arc(&self, t: f64) -> f64 {
        let int = |lo: f64, hi: f64| -> f64 {
            // ∫ ρ over [lo, hi] (lo ≤ hi), piecewise linear ρ: trapezoid on
            // pieces is exact.
            let mut cuts = vec![lo];
            for c in [self.ramp_start, self.ramp_end] {
                if c > lo && c < hi {
                    cuts.push(c);
                }
            }
            cuts.push(hi);
            cuts.windows(2)
                .map(|w| 0.5 * (w[1] - w[0]) * (self.rho(w[0]) + self.rho(w[1])))
                .sum()
        };
        if t >= 0.0 { int(0.0, t) } else { -int(t, 0.0) }
    }

    /// Inverse of [`Profile::arc`] (bisection, deterministic).
    pub fn theta_of_arc(&self, v: f64) -> f64 {
        let rmin = self.distal_radius.min(self.posterior_radius);
        let span = v.abs() / rmin + 1.0;
        let (mut lo, mut hi) = (-span, span);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.arc(mid) < v {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo < 1e-15 {
                break;
            }
        }
        0.5 * (lo + hi)
    }

    /// Foot point of `(y, z)` on the profile: the normal angle `θ` with
    /// `(Y − P(θ))·t(θ) = 0` and the signed offset `d = (Y − P)·n`.
    /// Valid within the offset region `d > −ρ`.
    pub fn foot(&self, y: f64, z: f64) -> Option<(f64, f64)> {
        let mut t = (-y).atan2(-z);
        for _ in 0..100 {
            let p = self.point(t);
            let (tn, nn) = (tangent2(t), normal2(t));
            let r = [y - p[0], z - p[1]];
            let g = r[0] * tn[0] + r[1] * tn[1];
            let d = r[0] * nn[0] + r[1] * nn[1];
            let den = self.rho(t) + d;
            if den.is_nan() || den <= 1e-9 {
                return None;
            }
            let dt = g / den;
            t += dt;
            if dt.abs() < 1e-15 {
                break;
            }
        }
        let p = self.point(t);
        let nn = normal2(t);
        let d = (y - p[0]) * nn[0] + (z - p[1]) * nn[1];
        (t.is_finite() && d.is_finite()).then_some((t, d))
    }
}

// ------------------------------------------------------------ geometry

/// The synthesised knee: parameters plus the seeded random fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KneeGeometry {
    /// Parameters it was built from.
    pub params: KneeParams,
    /// Sagittal profiles (medial, lateral).
    pub profiles: [Profile; 2],
    /// Articular irregularity fields of the condyles (medial, lateral), in `(u, v)`.
    pub femoral_surface_field: [Fourier2; 2],
    /// Femoral cartilage thickness fields.
    pub femoral_thickness_field: [Fourier2; 2],
    /// Tibial articular fields (medial, lateral), in `(x − cx, y − cy)`.
    pub tibial_surface_field: [Fourier2; 2],
    /// Tibial thickness fields.
    pub tibial_thickness_field: [Fourier2; 2],
    /// BV/TV in-plane variation field (femur and tibia).
    pub bvtv_field: Fourier2,
}

fn idx(c: Condyle) -> usize {
    match c {
        Condyle::Medial => 0,
        Condyle::Lateral => 1,
    }
}

/// Synthesize the knee from validated parameters (deterministic in the seed).
pub fn synthesize_knee(p: &KneeParams) -> Result<KneeGeometry, KneeError> {
    p.validate()?;
    let prof = |c: &CondyleParams| Profile {
        distal_radius: c.distal_radius,
        posterior_radius: c.posterior_radius,
        ramp_start: p.ramp_start_deg.to_radians(),
        ramp_end: p.ramp_end_deg.to_radians(),
    };
    let mut seeds = SplitMix64::new(p.seed ^ 0x4B4E_4545_u64);
    let mut f = || Fourier2::random(seeds.next_u64(), p.irregularity_wavelength);
    Ok(KneeGeometry {
        params: p.clone(),
        profiles: [prof(&p.medial), prof(&p.lateral)],
        femoral_surface_field: [f(), f()],
        femoral_thickness_field: [f(), f()],
        tibial_surface_field: [f(), f()],
        tibial_thickness_field: [f(), f()],
        bvtv_field: f(),
    })
}

/// Condyle coordinates of a point: lateral offset `u` from the centre line,
/// normal angle `theta` (rad), offset `d` along `n(θ)` from the nominal profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CondyleCoords {
    /// Lateral offset (mm).
    pub u: f64,
    /// Normal angle (rad).
    pub theta: f64,
    /// Offset along the normal (mm, outward positive).
    pub d: f64,
}

impl KneeGeometry {
    /// Profile of a condyle.
    pub fn profile(&self, c: Condyle) -> &Profile {
        &self.profiles[idx(c)]
    }

    /// Arc-length range `[v_min, v_max]` of the modelled profile (mm).
    pub fn arc_range(&self, c: Condyle) -> (f64, f64) {
        let pr = self.profile(c);
        (
            pr.arc(self.params.profile_min_deg.to_radians()),
            pr.arc(self.params.profile_max_deg.to_radians()),
        )
    }

    /// Sagittal radius of curvature of a condyle at flexion `deg` (mm).
    pub fn sagittal_radius(&self, c: Condyle, deg: f64) -> f64 {
        self.profile(c).rho(deg.to_radians())
    }

    /// Flexion axis in the femur frame: `(point, unit direction)`; the `x`
    /// axis through the centres of the posterior arcs.
    pub fn flexion_axis(&self) -> ([f64; 3], [f64; 3]) {
        ([0.0; 3], [1.0, 0.0, 0.0])
    }

    /// Femur-frame point of condyle coordinates.
    pub fn condyle_point(&self, c: Condyle, q: CondyleCoords) -> [f64; 3] {
        let cp = self.params.condyle(c);
        let p = self.profile(c).point(q.theta);
        let n = normal2(q.theta);
        [cp.centre_x + q.u, p[0] + q.d * n[0], p[1] + q.d * n[1]]
    }

    /// Condyle coordinates of a femur-frame point (foot point on the profile).
    pub fn condyle_coords(&self, c: Condyle, x: [f64; 3]) -> Result<CondyleCoords, KneeError> {
        let cp = self.params.condyle(c);
        let (theta, d) = self
            .profile(c)
            .foot(x[1], x[2])
            .ok_or(KneeError::OutsideChart(
                "no foot point on the condyle profile",
            ))?;
        Ok(CondyleCoords {
            u: x[0] - cp.centre_x,
            theta,
            d,
        })
    }

    fn patch_coords(&self, c: Condyle, u: f64, theta: f64) -> (f64, f64, f64) {
        let cp = self.params.condyle(c);
        let v = self.profile(c).arc(theta);
        let (v0, v1) = self.arc_range(c);
        let ub = (u / (cp.width / 2.0)).clamp(-1.0, 1.0);
        let vb = ((v - 0.5 * (v0 + v1)) / (0.5 * (v1 - v0))).clamp(-1.0, 1.0);
        (v, ub, vb)
    }

    /// Offset `d_a(u, θ)` of the femoral articular surface from the nominal
    /// profile (coronal drop plus irregularity), mm.
    pub fn femoral_articular_offset(&self, c: Condyle, u: f64, theta: f64) -> f64 {
        let rc = self.params.condyle(c).coronal_radius;
        let uu = u.clamp(-0.95 * rc, 0.95 * rc);
        let drop = rc - (rc * rc - uu * uu).sqrt();
        let v = self.profile(c).arc(theta);
        -drop + self.params.articular_irregularity * self.femoral_surface_field[idx(c)].eval(u, v)
    }

    /// Femoral cartilage thickness at `(u, θ)` (mm, along the normal).
    pub fn femoral_thickness(&self, c: Condyle, u: f64, theta: f64) -> f64 {
        let cp = self.params.condyle(c);
        let (v, ub, vb) = self.patch_coords(c, u, theta);
        let base = cp.edge_thickness
            + (cp.cartilage_thickness - cp.edge_thickness) * (1.0 - ub * ub) * (1.0 - vb * vb);
        let t = base
            + self.params.thickness_variation * self.femoral_thickness_field[idx(c)].eval(u, v);
        t.max(self.params.min_thickness)
    }

    /// Offset of the femoral bone–cartilage interface (mm).
    pub fn femoral_interface_offset(&self, c: Condyle, u: f64, theta: f64) -> f64 {
        self.femoral_articular_offset(c, u, theta) - self.femoral_thickness(c, u, theta)
    }

    /// Femoral articular point (femur frame) at `(u, θ)`.
    pub fn femoral_articular_point(&self, c: Condyle, u: f64, theta: f64) -> [f64; 3] {
        let d = self.femoral_articular_offset(c, u, theta);
        self.condyle_point(c, CondyleCoords { u, theta, d })
    }

    /// Whether `(x, y)` lies over the meshed ellipse of tibial compartment `c`.
    pub fn over_plateau(&self, c: Condyle, x: f64, y: f64) -> bool {
        let p = self.params.plateau(c);
        let (a, b) = ((x - p.centre_x) / p.semi_ml, (y - p.centre_y) / p.semi_ap);
        a * a + b * b <= 1.0
    }

    /// Compartment under `(x, y)`, if any.
    pub fn plateau_at(&self, x: f64, y: f64) -> Option<Condyle> {
        [Condyle::Medial, Condyle::Lateral]
            .into_iter()
            .find(|&c| self.over_plateau(c, x, y))
    }

    /// Tibial articular height `T(x, y)` of compartment `c` (mm).
    pub fn tibial_articular(&self, c: Condyle, x: f64, y: f64) -> f64 {
        let p = self.params.plateau(c);
        let (dx, dy) = (x - p.centre_x, y - p.centre_y);
        p.centre_z
            + dx * dx / (2.0 * p.coronal_radius)
            + dy * dy / (2.0 * p.sagittal_radius)
            + self.params.articular_irregularity * self.tibial_surface_field[idx(c)].eval(dx, dy)
    }

    /// Tibial cartilage thickness of compartment `c` (mm, vertical).
    pub fn tibial_thickness(&self, c: Condyle, x: f64, y: f64) -> f64 {
        let p = self.params.plateau(c);
        let (dx, dy) = (x - p.centre_x, y - p.centre_y);
        let e = ((dx / p.semi_ml).powi(2) + (dy / p.semi_ap).powi(2)).min(1.0);
        let base = p.edge_thickness + (p.cartilage_thickness - p.edge_thickness) * (1.0 - e);
        let t = base
            + self.params.thickness_variation * self.tibial_thickness_field[idx(c)].eval(dx, dy);
        t.max(self.params.min_thickness)
    }

    /// BV/TV at `depth` (mm, ≥ 0) below the subchondral plate, with the
    /// in-plane variation evaluated at `(a, b)`.
    pub fn bvtv(&self, depth: f64, a: f64, b: f64) -> f64 {
        let q = &self.params.bvtv;
        let base = q.deep + (q.subchondral - q.deep) * (-depth.max(0.0) / q.decay_length).exp();
        (base + q.variation * self.bvtv_field.eval(a, b)).clamp(q.min, q.max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_is_continuous_and_normal_parameterised() {
        let g = synthesize_knee(&KneeParams::default()).unwrap();
        for pr in &g.profiles {
            for k in -20..100 {
                let t = (k as f64).to_radians();
                let h = 1e-6;
                let (a, b) = (pr.point(t - h), pr.point(t + h));
                let d = [(b[0] - a[0]) / (2.0 * h), (b[1] - a[1]) / (2.0 * h)];
                let tn = tangent2(t);
                // P' = ρ t
                assert!((d[0] - pr.rho(t) * tn[0]).abs() < 1e-5, "{k}");
                assert!((d[1] - pr.rho(t) * tn[1]).abs() < 1e-5, "{k}");
                let v = pr.arc(t);
                assert!((pr.theta_of_arc(v) - t).abs() < 1e-12);
                let p = pr.point(t);
                let (tf, df) = pr
                    .foot(p[0] + 0.3 * normal2(t)[0], p[1] + 0.3 * normal2(t)[1])
                    .unwrap();
                assert!((tf - t).abs() < 1e-10 && (df - 0.3).abs() < 1e-10);
            }
        }
    }

    #[test]
    fn validation_rejects_bad_parameters() {
        let mut p = KneeParams::default();
        p.medial.distal_radius = -1.0;
        assert!(synthesize_knee(&p).is_err());
        let p = KneeParams {
            femoral_bone_depth: 30.0,
            ..KneeParams::default()
        };
        assert!(p.validate().is_err());
        let mut p = KneeParams::default();
        p.bvtv.subchondral = f64::NAN;
        assert!(p.validate().is_err());
        let g = synthesize_knee(&KneeParams::default()).unwrap();
        let mut h = paper_holes()[1];
        h.fill = Fill::Graft {
            length: 10.0,
            recess: 0.5,
            bvtv: 0.6,
        };
        assert!(h.validate(&g).is_err(), "recess + length > depth");
        assert!(place_femur(&g, f64::NAN).is_err());
        assert!(place_femur(&g, FLEXION_DEG.max).is_ok());
        assert!(matches!(
            place_femur(&g, FLEXION_DEG.min - 0.5),
            Err(KneeError::OutOfRange { range, .. }) if range == FLEXION_DEG
        ));
        for h in paper_holes() {
            h.validate(&g).unwrap();
        }
    }
}
