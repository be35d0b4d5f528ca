//! The indentation problem as a CalculiX deck, for the same-problem
//! comparison with `ccx` (`arthro export --inp`, `benches/contact.rs`).
//!
//! The layer, its supports, material and load are arthro's model
//! ([`Indentation::model`]), written by
//! [`write_contact_inp`](crate::contact::export::write_contact_inp). The
//! rigid sphere, analytic in arthro, becomes a meshed rigid surface: a
//! spherical cap of one layer of hexes over the meshed part of the layer,
//! at twice its in-plane resolution (the facets' sag, h²/8R, is then below
//! 0.05 % of the indentation on the 20 × 20 mesh), its nodes tied with the
//! sphere's centre to one `*RIGID BODY` whose reference node carries the
//! force. The sphere starts at first contact (arthro closes the initial gap
//! geometrically as well), and a weak grounding spring (`SPRING1` on the
//! reference node's z, [`GROUNDING_STIFFNESS`]) makes the free body's
//! first increment well posed, as the peers' CalculiX run needed
//! (`reference/peers.md`). Contact: node-to-surface, LINEAR
//! pressure–overclosure of slope ε, which CalculiX applies per current
//! slave area; the deck says so in a comment and says which area arthro
//! uses for the case. Mean-dilatation blocks are written as `C3D8R`, the
//! peers' element.

use std::io::Write;

use super::{Indentation, PenaltyArea};
use crate::contact::ContactError;
use crate::contact::export::{
    CcxContactType, ContactInpOptions, InpContactPair, write_contact_inp,
};
use crate::fe::export::{IncompressibleElement, InpOptions};
use crate::fe::mesh::BoxMesh;
use crate::fe::{ElementBlock, FeError, Formulation, Material};

/// Stiffness of the grounding spring on the sphere's reference node
/// (N/mm): at the peers' 0.45 mm indentation it carries about 0.045 N of
/// the quarter's 500 N (1e-4 relative), below the comparison's tolerances.
pub const GROUNDING_STIFFNESS: f64 = 0.1;

/// What a written deck needs to be read back.
#[derive(Debug, Clone, PartialEq)]
pub struct CcxIndentationDeck {
    /// 1-based id of the sphere's centre node (its U3 is minus the
    /// indentation).
    pub centre_id: usize,
    /// Number of symmetric copies the deck's model stands for (4 or 1).
    pub copies: f64,
}

impl Indentation {
    /// Writes the problem as a CalculiX deck (see the module docs).
    pub fn write_ccx_deck(&self, out: &mut impl Write) -> Result<CcxIndentationDeck, ContactError> {
        let fe = |e: FeError| ContactError::InvalidParameter(format!("CalculiX deck: {e}"));
        let (mut m, faces, centre) = self.model()?;
        let r = self.radius;
        let [nx, ny, _] = self.elements;
        let (x0, w) = if self.quarter {
            (0.0, self.half_width)
        } else {
            (-self.half_width, 2.0 * self.half_width)
        };
        let corner = (x0.abs().max((x0 + w).abs())) * std::f64::consts::SQRT_2;
        if corner >= 0.95 * r {
            return Err(ContactError::InvalidParameter(format!(
                "CalculiX deck: the meshed sphere covers the layer, whose corners are {corner:.3} mm \
                 from the axis: the radius ({r} mm) must exceed them by 5 %"
            )));
        }
        // first contact: the sphere lowered by the smallest gap over the
        // layer's top nodes
        let top = self.thickness;
        let zc = top + r + self.gap;
        let sphere_z = |x: f64, y: f64| zc - (r * r - x * x - y * y).sqrt();
        let closure = m
            .nodes
            .iter()
            .filter(|p| (p[2] - top).abs() < 1e-9 * top)
            .map(|p| sphere_z(p[0], p[1]) - top)
            .fold(f64::INFINITY, f64::min);
        let zc = zc - closure;
        m.nodes[centre][2] = zc;
        m.rigid_bodies[0].reference_point = m.nodes[centre];
        // the rigid cap: surface nodes (k = 0) on the sphere, inner nodes
        // (k = 1) a tenth of the radius further in, radially
        let (cx, cy) = (2 * nx, 2 * ny);
        let cap = BoxMesh::with_map([cx, cy, 1], |i, j, k| {
            let x = x0 + w * i as f64 / cx as f64;
            let y = x0 + w * j as f64 / cy as f64;
            let s = [x, y, zc - (r * r - x * x - y * y).sqrt()];
            let f = if k == 0 { 1.0 } else { 0.9 };
            [f * s[0], f * s[1], zc + f * (s[2] - zc)]
        });
        let off = m.nodes.len();
        m.nodes.extend_from_slice(&cap.nodes);
        m.blocks.push(ElementBlock {
            name: "sphere".into(),
            elements: cap.elements.iter().map(|e| e.map(|n| n + off)).collect(),
            material: Material::Rigid { body: 0 },
            formulation: Formulation::Displacement,
            modulus_scale: None,
        });
        let master: Vec<_> = (0..cap.elements.len()).map(|e| (1, e, 0)).collect();
        let h = w / nx.max(ny) as f64;
        let pair = InpContactPair {
            slave: faces,
            master,
            penalty: self.penalty,
            tension: 1e-6 * self.penalty * h,
            c0: 1.0,
            kind: CcxContactType::NodeToSurface,
            adjust: None,
        };
        let opt = ContactInpOptions {
            step: InpOptions {
                initial_increment: 0.1,
                min_increment: 1e-5,
                max_increment: 0.5,
                mean_dilatation_element: IncompressibleElement::C3D8R,
            },
            reaction_sets: Vec::new(),
        };
        let mut body = Vec::new();
        write_contact_inp(&m, &[pair], &opt, &mut body).map_err(fe)?;
        let body = String::from_utf8(body).map_err(|e| fe(FeError::Io(e.to_string())))?;
        let Some(step) = body.find("*STEP") else {
            return Err(fe(FeError::Io("the deck has no *STEP".into())));
        };
        let reference = m.nodes.len() + 1;
        let spring_id = m.blocks.iter().map(|b| b.elements.len()).sum::<usize>() + 1;
        let arthro_area = match self.penalty_area {
            PenaltyArea::Current => {
                "per current area too (penalty_area = current): the same problem"
            }
            PenaltyArea::Reference => {
                "per reference area (penalty_area = reference): a different penalty \
                 problem, about 1.5x deeper penetration in arthro"
            }
        };
        let io = |e: std::io::Error| fe(FeError::Io(e.to_string()));
        writeln!(
            out,
            "** arthro indentation benchmark: rigid sphere R = {r} mm on a {} mm layer, {} model, \
             {nx} x {ny} x {} hex8, {} N on the sphere ({} N on this model)",
            self.thickness,
            if self.quarter { "quarter" } else { "full" },
            self.elements[2],
            self.force,
            self.force / self.copies(),
        )
        .map_err(io)?;
        writeln!(
            out,
            "** penalty: LINEAR pressure-overclosure, slope {} MPa/mm; CalculiX applies it per \
             current slave area; arthro solves this case with the penalty {arthro_area}",
            self.penalty
        )
        .map_err(io)?;
        if self.gap_tolerance.is_some() {
            writeln!(
                out,
                "** arthro augments the penalty (augmented Lagrangian); CalculiX solves the pure penalty problem"
            )
            .map_err(io)?;
        }
        out.write_all(&body.as_bytes()[..step]).map_err(io)?;
        writeln!(
            out,
            "** grounding spring on the sphere's reference node (z): {GROUNDING_STIFFNESS} N/mm"
        )
        .map_err(io)?;
        writeln!(out, "*ELEMENT, TYPE=SPRING1, ELSET=GROUND").map_err(io)?;
        writeln!(out, "{spring_id}, {reference}").map_err(io)?;
        writeln!(out, "*SPRING, ELSET=GROUND\n3\n{GROUNDING_STIFFNESS}").map_err(io)?;
        out.write_all(&body.as_bytes()[step..]).map_err(io)?;
        Ok(CcxIndentationDeck {
            centre_id: centre + 1,
            copies: self.copies(),
        })
    }
}

/// CalculiX's answer read from its `.dat` file (full-model values, mm, MPa).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CcxIndentationResult {
    /// Sphere travel from first contact.
    pub indentation: f64,
    /// Largest nodal contact pressure (CSTR).
    pub peak_pressure: f64,
}

impl CcxIndentationDeck {
    /// Reads the last increment of the `.dat` file ccx wrote for this deck.
    pub fn read(&self, dat: &str) -> Result<CcxIndentationResult, FeError> {
        let u = crate::fe::export::read_dat_displacements(dat)?;
        let centre = u
            .iter()
            .find(|(id, _)| *id == self.centre_id)
            .ok_or_else(|| FeError::Io(format!("no displacement of node {}", self.centre_id)))?;
        let p = crate::fe::export::read_dat_contact_stress(dat)?;
        Ok(CcxIndentationResult {
            indentation: -centre.1[2],
            peak_pressure: p.iter().map(|(_, v)| v[0]).fold(0.0, f64::max),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_deck_has_the_cap_the_body_the_spring_and_says_its_penalty() {
        let p = Indentation::peers(4, 2);
        let mut buf = Vec::new();
        let d = p.write_ccx_deck(&mut buf).unwrap();
        let s = String::from_utf8(buf).unwrap();
        for needle in [
            "per current slave area",
            "per reference area (penalty_area = reference)",
            "*RIGID BODY, NSET=RB0",
            "*ELEMENT, TYPE=C3D8R, ELSET=B0",
            "*ELEMENT, TYPE=SPRING1, ELSET=GROUND",
            "*CONTACT PAIR, INTERACTION=SI0, TYPE=NODE TO SURFACE",
            "*CLOAD",
        ] {
            assert!(s.contains(needle), "missing {needle:?}");
        }
        assert!(s.find("*SPRING, ELSET=GROUND").unwrap() < s.find("*STEP").unwrap());
        // the quarter's 4 x 4 top faces are slaves, the 8 x 8 cap's faces masters
        let slave = s.split("*SURFACE, NAME=SLAVE0").nth(1).unwrap();
        let slave = slave
            .split('*')
            .next()
            .unwrap()
            .lines()
            .skip(1)
            .filter(|l| !l.is_empty());
        assert_eq!(slave.count(), 16);
        let master = s.split("*SURFACE, NAME=MASTER0").nth(1).unwrap();
        let master = master
            .split('*')
            .next()
            .unwrap()
            .lines()
            .skip(1)
            .filter(|l| !l.is_empty());
        assert_eq!(master.count(), 64);
        // the centre starts at first contact: 1.5 + 25 mm above the base
        let line = s
            .lines()
            .find(|l| l.starts_with(&format!("{}, ", d.centre_id)))
            .unwrap();
        let z: f64 = line.split(',').nth(3).unwrap().trim().parse().unwrap();
        assert!((z - 26.5).abs() < 1e-9, "{line}");
        assert_eq!(d.copies, 4.0);
    }
}
