//! The synthetic subject-specific hip's fields: its layers' radii,
//! thicknesses and joint-space gap as functions of the direction `u` from
//! the joint centre (mm; formulas in [`super::hip`]'s module docs). Built
//! from the parameters by [`SsmFields::new`] (in `hip.rs`), evaluated by the
//! surfaces ([`super::surface::Surface::Ssm`]).

use super::sh::ShField;

/// Which layer of the synthetic subject-specific hip a surface is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SsmLayer {
    /// Femoral bone–cartilage interface.
    FemoralBone,
    /// Femoral articular (cartilage) surface.
    FemoralArticular,
    /// Acetabular articular (cartilage) surface.
    AcetabularArticular,
    /// Acetabular bone–cartilage interface.
    AcetabularBone,
}

/// The field definition of the synthetic subject-specific hip (see module
/// docs for the formulas).
#[derive(Debug, Clone, PartialEq)]
pub struct SsmFields {
    pub(super) r_fa: f64,
    pub(super) eps: f64,
    pub(super) s_art: ShField,
    pub(super) t_f0: f64,
    pub(super) a_z: f64,
    pub(super) n_f: [f64; 3],
    pub(super) tau_f: f64,
    pub(super) s_f: ShField,
    pub(super) t_a0: f64,
    pub(super) tau_a: f64,
    pub(super) s_a: ShField,
    pub(super) t_min: f64,
    pub(super) delta: f64,
    pub(super) kappa: f64,
    pub(super) u_c: [f64; 3],
    pub(super) s_g: ShField,
    pub(super) dome: f64,
    pub(super) d_a: [f64; 3],
    pub(super) cos_rim: f64,
    pub(super) local: f64,
    pub(super) s_l: ShField,
}

/// Rounding width of the thickness floor (mm).
const FLOOR_WIDTH: f64 = 0.1;

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Smooth floor: `≈ max(x, m)` with a rounding width `w`.
pub(super) fn soft_floor(x: f64, m: f64, w: f64) -> f64 {
    let z = (x - m) / w;
    if z > 30.0 { x } else { m + w * z.exp().ln_1p() }
}

impl SsmFields {
    /// Unit direction of the rest contact point (gap = 0).
    pub fn contact_direction(&self) -> [f64; 3] {
        self.u_c
    }

    /// Femoral cartilage thickness `t_f(u)` (mm, radial).
    pub fn femoral_thickness(&self, u: [f64; 3]) -> f64 {
        let x = dot(u, self.n_f);
        let p2 = 5.0f64.sqrt() * 0.5 * (3.0 * x * x - 1.0);
        let raw = self.t_f0 + self.a_z * p2 + self.tau_f * self.s_f.eval(u);
        soft_floor(raw, self.t_min, FLOOR_WIDTH)
    }

    /// Acetabular cartilage thickness `t_a(u)` (mm, radial).
    pub fn acetabular_thickness(&self, u: [f64; 3]) -> f64 {
        soft_floor(
            self.t_a0 + self.tau_a * self.s_a.eval(u),
            self.t_min,
            FLOOR_WIDTH,
        )
    }

    /// Joint-space gap `g(u) ≥ 0` between the articular surfaces (mm, radial).
    pub fn gap(&self, u: [f64; 3]) -> f64 {
        let m = soft_floor(1.0 + self.kappa * self.s_g.eval(u), 0.2, 0.05);
        let mut g = self.delta * (1.0 - dot(u, self.u_c)) * m;
        if self.dome != 0.0 {
            let h = ((dot(u, self.d_a) - self.cos_rim) / (1.0 - self.cos_rim)).max(0.0);
            g += self.dome * h * h;
        }
        if self.local != 0.0 {
            let s = (1.0 + self.s_l.eval(u)).max(0.0);
            g += 0.5 * self.local * s * s;
        }
        g
    }

    /// Radius of one layer along unit direction `u` (mm).
    pub fn radius(&self, layer: SsmLayer, u: [f64; 3]) -> f64 {
        let r_fa = self.r_fa + self.eps * self.s_art.eval(u);
        match layer {
            SsmLayer::FemoralArticular => r_fa,
            SsmLayer::FemoralBone => r_fa - self.femoral_thickness(u),
            SsmLayer::AcetabularArticular => r_fa + self.gap(u),
            SsmLayer::AcetabularBone => r_fa + self.gap(u) + self.acetabular_thickness(u),
        }
    }
}
