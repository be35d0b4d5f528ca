//! Export of a model with node-to-segment contact pairs as a CalculiX deck,
//! for cross-checks of [`NodeToSegment`] against
//! `ccx` on the same mesh.
//!
//! The model part (nodes, C3D8 elements, materials, rigid bodies, BCs,
//! loads, `*NODE PRINT` U) is written by
//! [`write_inp_with`](crate::fe::export::write_inp_with); this module adds
//! per pair, before `*STEP`:
//!
//! ```text
//! *SURFACE, NAME=SLAVEi, TYPE=ELEMENT     (element id, S{face+1})
//! *SURFACE, NAME=MASTERi, TYPE=ELEMENT
//! *SURFACE INTERACTION, NAME=SIi
//! *SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR
//! ε, σ∞, c0
//! *CONTACT PAIR, INTERACTION=SIi, TYPE=NODE TO SURFACE
//! SLAVEi, MASTERi
//! ```
//!
//! and inside the step `*CONTACT PRINT` / `*CONTACT FILE` with CSTR and
//! CDIS, plus optional `*NODE PRINT, TOTALS=ONLY` RF for node sets (total
//! reaction forces). Element ids are those of the model export (global,
//! 1-based, blocks in order); face k of a hex is the label `S{k+1}`.
//!
//! # Why node-to-surface with a LINEAR penalty
//! CalculiX's node-to-surface contact (`springforc_n2f`) is the same
//! formulation as arthro's: each slave node is projected onto a bilinear
//! master face, the clearance is measured along that face's normal at the
//! projection point, and the spring force is p A_s with A_s the slave
//! node's share of the slave face areas. Its LINEAR pressure–overclosure
//! law is p = K o (½ + atan(o/e)/π), e = π σ∞ / K, o the overclosure: a
//! ramp of slope K rounded over a width e, tending to a tension −σ∞ at
//! large clearance and to K o − σ∞ in contact. With K = arthro's penalty ε
//! and σ∞ ≪ the contact pressures (default: the pressure of a penetration
//! of 1e-6 slave edge lengths) both codes solve the same penalty problem,
//! so they can be compared node by node. `HARD` contact is a different
//! regularisation (CalculiX picks its own stiffness) and would only agree
//! up to the penalty error of each code.
//! [`CcxContactType::SurfaceToSurface`] (CalculiX's face-to-face penalty)
//! is offered for completeness; it integrates the gap at slave-face points
//! and is not node-by-node comparable.

use std::io::Write;

use super::{HexFace, NodeToSegment};
use crate::fe::export::{InpOptions, write_inp_sections};
use crate::fe::{FeError, Model};

/// CalculiX contact formulation (`TYPE=` of `*CONTACT PAIR`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CcxContactType {
    /// `NODE TO SURFACE` (default): closest to arthro's node-to-segment.
    #[default]
    NodeToSurface,
    /// `SURFACE TO SURFACE` (face-to-face penalty).
    SurfaceToSurface,
}

/// One contact pair of a CalculiX deck.
#[derive(Debug, Clone, PartialEq)]
pub struct InpContactPair {
    /// Slave faces `(block, element, face)`.
    pub slave: Vec<HexFace>,
    /// Master faces `(block, element, face)`.
    pub master: Vec<HexFace>,
    /// Slope K of the LINEAR pressure–overclosure law (= arthro's ε,
    /// pressure per unit penetration).
    pub penalty: f64,
    /// σ∞ of the LINEAR law (tension at large clearance, > 0).
    pub tension: f64,
    /// CalculiX's `c0coef`: a slave node gets a contact spring when its
    /// clearance is below `c0 · √(slave node area)` (ccx default 1e-3, i.e.
    /// only touching nodes, which makes the active set chatter between
    /// iterations; springs of open nodes carry only −σ∞ and no stiffness,
    /// so a larger c0 changes convergence, not the solution).
    pub c0: f64,
    /// Contact formulation.
    pub kind: CcxContactType,
    /// `ADJUST=` of `*CONTACT PAIR`: at the start CalculiX moves slave
    /// nodes closer than this (penetrating ones included) onto the master,
    /// strain-free — the counterpart of
    /// [`NodeToSegment::adjust_initial_overclosure`] for a small value.
    pub adjust: Option<f64>,
}

impl InpContactPair {
    /// The pair of `contact` (built from `slave` and `master` faces of
    /// `model`): K = [`NodeToSegment::penalty`], σ∞ = 1e-6 ε h with h the
    /// mean slave edge length, c0 = 1 (springs for slave nodes within about
    /// one element of the master, cf. arthro's pattern margin),
    /// node-to-surface. Only the first pass is
    /// exported (a [`Passes::TwoHalf`](super::Passes::TwoHalf) pair has no
    /// CalculiX counterpart).
    pub fn from_contact(
        model: &Model,
        contact: &NodeToSegment,
        slave: &[HexFace],
        master: &[HexFace],
    ) -> Self {
        let penalty = contact.penalty();
        Self {
            slave: slave.to_vec(),
            master: master.to_vec(),
            penalty,
            tension: 1e-6 * penalty * contact.slave_edge_length(model),
            c0: 1.0,
            kind: CcxContactType::NodeToSurface,
            adjust: None,
        }
    }
}

/// Options of [`write_contact_inp`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ContactInpOptions {
    /// Step controls.
    pub step: InpOptions,
    /// Node sets (name, 0-based model nodes) whose total reaction force is
    /// printed (`*NODE PRINT, NSET=name, TOTALS=ONLY` RF; read back with
    /// [`read_dat_total_force`](crate::fe::export::read_dat_total_force)).
    /// Index `nodes.len() + 2 b` is rigid body `b`'s reference node, as the
    /// deck numbers it (a held rigid body's support reaction).
    /// Names must be valid CalculiX set names and not clash with `NALL`,
    /// `B<i>`, `RB<i>`.
    pub reaction_sets: Vec<(String, Vec<usize>)>,
}

fn io(e: std::io::Error) -> FeError {
    FeError::Io(e.to_string())
}

fn fmt(v: f64) -> String {
    let s = format!("{v:.11e}");
    match s.split_once('e') {
        Some((m, e)) => {
            let ev: i32 = e.parse().unwrap_or(0);
            format!("{m}E{}{:02}", if ev < 0 { '-' } else { '+' }, ev.abs())
        }
        None => s,
    }
}

/// Writes `model` with the contact `pairs` as a CalculiX `.inp` deck (see
/// the module docs for the keywords). Node ids are `node + 1`, element ids
/// global 1-based in block order, as in
/// [`write_inp_with`](crate::fe::export::write_inp_with). Results: nodal U
/// for `NALL`; per slave node contact pressure and tangential stresses
/// (CSTR, read with
/// [`read_dat_contact_stress`](crate::fe::export::read_dat_contact_stress))
/// and relative displacements (CDIS) in the `.dat` and `.frd` files.
pub fn write_contact_inp(
    model: &Model,
    pairs: &[InpContactPair],
    opt: &ContactInpOptions,
    out: &mut impl Write,
) -> Result<(), FeError> {
    let mut first = Vec::with_capacity(model.blocks.len());
    let mut id = 1usize;
    for b in &model.blocks {
        first.push(id);
        id += b.elements.len();
    }
    let face_id = |&(b, e, f): &HexFace| -> Result<(usize, usize), FeError> {
        match model.blocks.get(b) {
            Some(blk) if e < blk.elements.len() && f < 6 => Ok((first[b] + e, f + 1)),
            _ => Err(FeError::InvalidBoundaryCondition(format!(
                "contact face ({b}, {e}, {f}) does not exist"
            ))),
        }
    };
    let mut md: Vec<u8> = Vec::new();
    for (i, p) in pairs.iter().enumerate() {
        if [p.penalty, p.tension, p.c0]
            .iter()
            .any(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err(FeError::InvalidBoundaryCondition(format!(
                "contact pair {i}: penalty, tension and c0 must be finite and > 0"
            )));
        }
        if p.slave.is_empty() || p.master.is_empty() {
            return Err(FeError::InvalidBoundaryCondition(format!(
                "contact pair {i}: empty surface"
            )));
        }
        for (name, faces) in [("SLAVE", &p.slave), ("MASTER", &p.master)] {
            writeln!(md, "*SURFACE, NAME={name}{i}, TYPE=ELEMENT").map_err(io)?;
            for f in faces {
                let (e, s) = face_id(f)?;
                writeln!(md, "{e}, S{s}").map_err(io)?;
            }
        }
        writeln!(md, "*SURFACE INTERACTION, NAME=SI{i}").map_err(io)?;
        writeln!(md, "*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR").map_err(io)?;
        writeln!(md, "{}, {}, {}", fmt(p.penalty), fmt(p.tension), fmt(p.c0)).map_err(io)?;
        let kind = match p.kind {
            CcxContactType::NodeToSurface => "NODE TO SURFACE",
            CcxContactType::SurfaceToSurface => "SURFACE TO SURFACE",
        };
        let adjust = match p.adjust {
            Some(a) if a.is_finite() && a >= 0.0 => format!(", ADJUST={}", fmt(a)),
            Some(a) => {
                return Err(FeError::InvalidBoundaryCondition(format!(
                    "contact pair {i}: adjust must be finite and ≥ 0 (got {a})"
                )));
            }
            None => String::new(),
        };
        writeln!(md, "*CONTACT PAIR, INTERACTION=SI{i}, TYPE={kind}{adjust}").map_err(io)?;
        writeln!(md, "SLAVE{i}, MASTER{i}").map_err(io)?;
    }
    let numbered = model.nodes.len() + 2 * model.rigid_bodies.len();
    for (name, nodes) in &opt.reaction_sets {
        if nodes.is_empty() || nodes.iter().any(|&n| n >= numbered) {
            return Err(FeError::InvalidBoundaryCondition(format!(
                "reaction set {name}: empty or node out of range"
            )));
        }
        writeln!(md, "*NSET, NSET={name}").map_err(io)?;
        for chunk in nodes.chunks(16) {
            let s: Vec<String> = chunk.iter().map(|n| (n + 1).to_string()).collect();
            writeln!(md, "{}", s.join(", ")).map_err(io)?;
        }
    }
    let mut sd: Vec<u8> = Vec::new();
    if !pairs.is_empty() {
        writeln!(sd, "*CONTACT PRINT").map_err(io)?;
        writeln!(sd, "CSTR, CDIS").map_err(io)?;
        writeln!(sd, "*CONTACT FILE").map_err(io)?;
        writeln!(sd, "CSTR, CDIS").map_err(io)?;
    }
    for (name, _) in &opt.reaction_sets {
        writeln!(sd, "*NODE PRINT, NSET={name}, TOTALS=ONLY").map_err(io)?;
        writeln!(sd, "RF").map_err(io)?;
    }
    let md = String::from_utf8(md).map_err(|e| FeError::Io(e.to_string()))?;
    let sd = String::from_utf8(sd).map_err(|e| FeError::Io(e.to_string()))?;
    write_inp_sections(model, &opt.step, &md, &sd, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::mesh::BoxMesh;
    use crate::fe::{ElementBlock, Formulation, Material};

    #[test]
    fn writes_surfaces_pair_and_output_requests() {
        let a = BoxMesh::new([1, 1, 1], [1.0, 1.0, 1.0]);
        let mut model = Model {
            nodes: a.nodes.clone(),
            ..Default::default()
        };
        model
            .nodes
            .extend(a.nodes.iter().map(|p| [p[0], p[1], p[2] + 1.0]));
        let mat = Material::NeoHookeanUncoupled {
            shear_modulus: 1.0,
            bulk_modulus: 2.0,
        };
        for off in [0, 8] {
            model.blocks.push(ElementBlock {
                name: format!("b{off}"),
                elements: a.elements.iter().map(|e| e.map(|n| n + off)).collect(),
                material: mat.clone(),
                formulation: Formulation::Displacement,
                modulus_scale: None,
            });
        }
        let pair = InpContactPair {
            slave: vec![(1, 0, 0)],
            master: vec![(0, 0, 1)],
            penalty: 10.0,
            tension: 1e-6,
            c0: 0.5,
            kind: CcxContactType::NodeToSurface,
            adjust: None,
        };
        let opt = ContactInpOptions {
            reaction_sets: vec![("TOP".into(), vec![12, 13])],
            ..Default::default()
        };
        let mut buf = Vec::new();
        write_contact_inp(&model, std::slice::from_ref(&pair), &opt, &mut buf).unwrap();
        let s = String::from_utf8(buf).unwrap();
        for needle in [
            "*SURFACE, NAME=SLAVE0, TYPE=ELEMENT\n2, S1\n",
            "*SURFACE, NAME=MASTER0, TYPE=ELEMENT\n1, S2\n",
            "PRESSURE-OVERCLOSURE=LINEAR\n1.00000000000E+01, 1.00000000000E-06, 5.00000000000E-01\n",
            "*CONTACT PAIR, INTERACTION=SI0, TYPE=NODE TO SURFACE\nSLAVE0, MASTER0\n",
            "*NSET, NSET=TOP\n13, 14\n",
            "*CONTACT PRINT\nCSTR, CDIS\n",
            "*NODE PRINT, NSET=TOP, TOTALS=ONLY\nRF\n*END STEP",
        ] {
            assert!(s.contains(needle), "missing {needle:?} in\n{s}");
        }
        assert!(s.find("*CONTACT PAIR").unwrap() < s.find("*STEP").unwrap());
        let bad = InpContactPair {
            slave: vec![(1, 3, 0)],
            ..pair
        };
        assert!(write_contact_inp(&model, &[bad], &opt, &mut Vec::new()).is_err());
    }
}
