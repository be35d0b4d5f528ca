//! Interventions on the synthetic knee: a drilled hole's site, size and
//! fill (empty, osteochondral graft, metal pin), their checks against the
//! geometry, and the holes of Day et al. (2024) ([`paper_holes`]). mm, deg.

use super::*;

/// Where a hole is: on a condyle, at the surface point that is lowest (so
/// the hole axis is aligned with the load axis) at `flexion_deg`, shifted
/// medio-laterally by `offset` (mm, +x) from the condyle centre line. The
/// hole axis is `n(flexion)`, i.e. exactly vertical at that flexion; the
/// hole is drilled from the articular surface point at the site.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HoleSite {
    /// Condyle.
    pub condyle: Condyle,
    /// Flexion angle at which the hole is loaded along its axis (deg).
    pub flexion_deg: f64,
    /// Medio-lateral offset from the condyle centre line (mm, +x).
    pub offset: f64,
}

/// Material of a metal pin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PinMaterial {
    /// Stainless steel, E = 200 GPa, ν = 0.3.
    Steel,
    /// Rigid body.
    Rigid,
}

impl PinMaterial {
    /// `(E in MPa, ν)` of a deformable pin; `None` for rigid.
    pub fn elastic(&self) -> Option<(f64, f64)> {
        match self {
            PinMaterial::Steel => Some((200_000.0, 0.3)),
            PinMaterial::Rigid => None,
        }
    }
}

/// What fills a hole. `recess` is measured along the hole axis from the
/// intact articular surface down to the top of the fill (positive = below
/// flush); the fill's top surface is the intact surface translated by
/// `recess` along the axis. A fill with `recess + length < depth` leaves a
/// void under it (held by press fit in reality; bonded here).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Fill {
    /// Empty hole (cartilage defect).
    Empty,
    /// Osteochondral graft: bone with the host's cartilage thickness on top.
    Graft {
        /// Graft length along the axis (mm).
        length: f64,
        /// Recess below flush (mm, ≥ 0).
        recess: f64,
        /// Uniform BV/TV of the graft bone.
        bvtv: f64,
    },
    /// Metal pin of the graft geometry.
    Pin {
        /// Pin material.
        material: PinMaterial,
        /// Pin length (mm).
        length: f64,
        /// Recess below flush (mm, ≥ 0).
        recess: f64,
    },
}

/// A drilled hole (flat bottom at `depth` below the articular surface point
/// of the site, measured along the axis) and its fill.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hole {
    /// Site and axis.
    pub site: HoleSite,
    /// Drill diameter (mm).
    pub diameter: f64,
    /// Drill depth (mm).
    pub depth: f64,
    /// Fill.
    pub fill: Fill,
}

impl Hole {
    /// Check the hole against the geometry: positive sizes, the fill fits
    /// in the hole (`recess ≥ 0`, `recess + length ≤ depth`), the graft is
    /// longer than the cartilage + 1 mm, and the hole ends ≥ 1 mm above the
    /// bone slab's deep surface.
    pub fn validate(&self, g: &KneeGeometry) -> Result<(), KneeError> {
        let cp = g.params.condyle(self.site.condyle);
        let s = &self.site;
        if !(s.flexion_deg.is_finite()
            && s.flexion_deg > g.params.profile_min_deg
            && s.flexion_deg < g.params.profile_max_deg)
        {
            return Err(bad(
                "hole.flexion_deg",
                s.flexion_deg,
                "must lie inside the modelled profile range",
            ));
        }
        pos("hole.diameter", self.diameter)?;
        pos("hole.depth", self.depth)?;
        if !(s.offset.is_finite() && s.offset.abs() + self.diameter / 2.0 < cp.width / 2.0) {
            return Err(bad(
                "hole.offset",
                s.offset,
                "the hole must lie on the condyle",
            ));
        }
        let theta = s.flexion_deg.to_radians();
        let d_a = g.femoral_articular_offset(s.condyle, s.offset, theta);
        let t = g.femoral_thickness(s.condyle, s.offset, theta);
        if self.depth + 1.0 > d_a + g.params.femoral_bone_depth {
            return Err(bad(
                "hole.depth",
                self.depth,
                "hole must end ≥ 1 mm above the femoral slab's deep surface",
            ));
        }
        if self.depth <= t + 0.2 {
            return Err(bad(
                "hole.depth",
                self.depth,
                "must exceed the cartilage by 0.2 mm",
            ));
        }
        let (length, recess) = match self.fill {
            Fill::Empty => return Ok(()),
            Fill::Graft {
                length,
                recess,
                bvtv,
            } => {
                if !(bvtv.is_finite() && bvtv > 0.0 && bvtv <= 1.0) {
                    return Err(bad("graft.bvtv", bvtv, "must be in (0, 1]"));
                }
                if length <= t + 1.0 {
                    return Err(bad("graft.length", length, "must exceed cartilage + 1 mm"));
                }
                (length, recess)
            }
            Fill::Pin { length, recess, .. } => (length, recess),
        };
        pos("fill.length", length)?;
        nonneg("fill.recess", recess)?;
        if recess + length > self.depth + 1e-9 {
            return Err(bad(
                "fill.length",
                length,
                "recess + length must be ≤ the hole depth",
            ));
        }
        Ok(())
    }
}

/// The six holes of Day et al. (2024, Fig. 3): 1–3 lateral, 4–6 medial
/// (hole 5's below-flush graft changed the *medial* pressure); 1 and 4
/// defects loaded at 0°, 2 and 5 grafts at 10°, 3 and 6 steel pins at 30°;
/// 6.35 mm drill, 10 mm deep, 10 mm grafts/pins. Hole 5 drilled 11.1 mm: its
/// 10 mm graft seated on the hole bottom sits 1.1 mm below flush (the paper
/// only says "below flush"; its FE graft subsided a further ~0.5 mm, which a
/// bonded model cannot reproduce). Hole 3's pin "slightly below" flush:
/// assumed 0.5 mm with a 9.5 mm pin seated on the bottom. Medio-lateral
/// offsets ±6.5 mm (assumption, so that the holes can be loaded
/// separately). Graft BV/TV 0.646 (knee 2 graft sites, Table 1; the
/// tibiofemoral specimen's value is not reported).
pub fn paper_holes() -> Vec<Hole> {
    let site = |condyle, flexion_deg, offset| HoleSite {
        condyle,
        flexion_deg,
        offset,
    };
    let graft = |length: f64, recess| Fill::Graft {
        length,
        recess,
        bvtv: 0.646,
    };
    let pin = |length: f64, recess| Fill::Pin {
        material: PinMaterial::Steel,
        length,
        recess,
    };
    let hole = |site, depth, fill| Hole {
        site,
        diameter: 6.35,
        depth,
        fill,
    };
    use Condyle::{Lateral, Medial};
    vec![
        hole(site(Lateral, 0.0, -6.5), 10.0, Fill::Empty),
        hole(site(Lateral, 10.0, 6.5), 10.0, graft(10.0, 0.0)),
        hole(site(Lateral, 30.0, -6.5), 10.0, pin(9.5, 0.5)),
        hole(site(Medial, 0.0, 6.5), 10.0, Fill::Empty),
        hole(site(Medial, 10.0, -6.5), 11.1, graft(10.0, 1.1)),
        hole(site(Medial, 30.0, 6.5), 10.0, pin(10.0, 0.0)),
    ]
}
