//! Export of a [`Model`] as a CalculiX/Abaqus `.inp` deck and a reader for
//! the displacement tables of CalculiX's `.dat` output, for cross-checks.
//!
//! Element type: `C3D8` for `Formulation::Displacement` blocks — CalculiX's
//! C3D8 is the same fully integrated 2×2×2 trilinear brick, so both codes
//! solve the same discrete problem. `Formulation::MeanDilatation` blocks are
//! written as `C3D8` by default (CalculiX has no hybrid C3D8H brick; C3D8R
//! would need hourglass control and differs more), with a comment flagging
//! the formulation difference: results then agree only up to the volumetric
//! locking of C3D8, so nearly incompressible cross-checks need fine meshes,
//! `C3D8I` ([`IncompressibleElement::C3D8I`], incompatible modes, same nodes
//! and faces) or C3D20R on the CalculiX side.
//!
//! Materials: `NeoHookeanUncoupled` → `*HYPERELASTIC, NEO HOOKE` with
//! C10 = G/2, D1 = 2/K (identical energy); `StVenantKirchhoff` → `*ELASTIC`
//! (with NLGEOM CalculiX uses St Venant–Kirchhoff for `*ELASTIC`);
//! the coupled `NeoHookean` has no exact CalculiX counterpart and is
//! written as NEO HOOKE with the same G and K (documented approximation).
//! A per-element modulus scale creates one material per distinct value.
//!
//! Rigid bodies: `*RIGID BODY, NSET=..., REF NODE=..., ROT NODE=...`
//! (CalculiX uses a second node for the rotational dofs), with the body's
//! translation/rotation BCs on those nodes and its force/moment as `*CLOAD`.
//! A rigid block's elements get a placeholder `*ELASTIC` (ccx wants a
//! material on every element; tied to the body, they carry no load).

use std::collections::BTreeMap;
use std::io::Write;

use super::FeError;
use super::material::{Material, lame};
use super::model::{Model, PressureKind, RotationBc};

/// Fortran-friendly number, e.g. `-1.23456789012E-01` (CalculiX rejects
/// Rust's `1e0` exponent style and over-long fields).
fn num(v: f64) -> String {
    let s = format!("{v:.11e}");
    match s.split_once('e') {
        Some((m, e)) => {
            let ev: i32 = e.parse().unwrap_or(0);
            format!("{m}E{}{:02}", if ev < 0 { '-' } else { '+' }, ev.abs())
        }
        None => s,
    }
}

fn io(e: std::io::Error) -> FeError {
    FeError::Io(e.to_string())
}

/// Options for [`write_inp_with`].
#[derive(Debug, Clone, PartialEq)]
pub struct InpOptions {
    /// Initial increment and total time for `*STATIC` (time period 1).
    pub initial_increment: f64,
    /// Minimum increment.
    pub min_increment: f64,
    /// Maximum increment.
    pub max_increment: f64,
    /// CalculiX element written for arthro's mean-dilatation blocks.
    pub mean_dilatation_element: IncompressibleElement,
}

/// The CalculiX brick that stands in for arthro's Q1/P0 mean-dilatation hex
/// (CalculiX has no hybrid or mean-dilatation C3D8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IncompressibleElement {
    /// Fully integrated C3D8: the same trilinear brick, but it locks
    /// volumetrically on nearly incompressible material.
    #[default]
    C3D8,
    /// C3D8I, incompatible modes: relieves much of the locking (bending and
    /// near-incompressibility) with the same nodes and faces, though it
    /// stays stiffer than Q1/P0 on a nearly incompressible layer.
    C3D8I,
    /// C3D8R, reduced (one-point) integration with hourglass control: free
    /// of volumetric locking like the mean-dilatation hex, the element the
    /// peers' CalculiX run of the indentation benchmark used
    /// (`reference/peers.md`).
    C3D8R,
}

impl Default for InpOptions {
    fn default() -> Self {
        Self {
            initial_increment: 0.1,
            min_increment: 1e-5,
            max_increment: 0.25,
            mean_dilatation_element: IncompressibleElement::C3D8,
        }
    }
}

/// Writes `model` as a CalculiX `.inp` deck with default step controls.
pub fn write_inp(model: &Model, out: &mut impl Write) -> Result<(), FeError> {
    write_inp_with(model, &InpOptions::default(), out)
}

fn write_ids(out: &mut impl Write, ids: &[usize]) -> Result<(), FeError> {
    for chunk in ids.chunks(16) {
        let s: Vec<String> = chunk.iter().map(|i| i.to_string()).collect();
        writeln!(out, "{}", s.join(", ")).map_err(io)?;
    }
    Ok(())
}

/// (set name, explicit element ids or empty for the whole block, (block, modulus scale))
type ElementSet = (String, Vec<usize>, Option<(usize, f64)>);

/// Writes `model` as a CalculiX `.inp` deck. Node ids are 1-based
/// (`node + 1`); rigid body b gets reference node `N + 2b + 1` and rotation
/// node `N + 2b + 2`. Element ids are global 1-based (blocks in order).
pub fn write_inp_with(
    model: &Model,
    opt: &InpOptions,
    out: &mut impl Write,
) -> Result<(), FeError> {
    write_inp_sections(model, opt, "", "", out)
}

/// [`write_inp_with`] with extra keyword lines: `model_data` is written
/// just before `*STEP` (surfaces, interactions, contact pairs) and
/// `step_data` just before `*END STEP` (extra output requests). Both are
/// written verbatim and must end with a newline when non-empty.
pub(crate) fn write_inp_sections(
    model: &Model,
    opt: &InpOptions,
    model_data: &str,
    step_data: &str,
    out: &mut impl Write,
) -> Result<(), FeError> {
    model.validate()?;
    let nn = model.nodes.len();
    writeln!(out, "** arthro FE model export (CalculiX)").map_err(io)?;
    writeln!(out, "*NODE, NSET=NALL").map_err(io)?;
    for (i, p) in model.nodes.iter().enumerate() {
        writeln!(
            out,
            "{}, {}, {}, {}",
            i + 1,
            num(p[0]),
            num(p[1]),
            num(p[2])
        )
        .map_err(io)?;
    }
    for (b, r) in model.rigid_bodies.iter().enumerate() {
        let p = r.reference_point;
        writeln!(
            out,
            "{}, {}, {}, {}",
            nn + 2 * b + 1,
            num(p[0]),
            num(p[1]),
            num(p[2])
        )
        .map_err(io)?;
        writeln!(
            out,
            "{}, {}, {}, {}",
            nn + 2 * b + 2,
            num(p[0]),
            num(p[1]),
            num(p[2])
        )
        .map_err(io)?;
    }
    // elements grouped by (block, material-scale) so that each set has one material
    let mut eid = 1usize;
    let mut elsets: Vec<ElementSet> = Vec::new();
    let mut first_id = Vec::new();
    for (bi, blk) in model.blocks.iter().enumerate() {
        first_id.push(eid);
        let mean_dilatation = blk.formulation == super::model::Formulation::MeanDilatation;
        let kind = match opt.mean_dilatation_element {
            IncompressibleElement::C3D8I if mean_dilatation => "C3D8I",
            IncompressibleElement::C3D8R if mean_dilatation => "C3D8R",
            _ => "C3D8",
        };
        writeln!(out, "*ELEMENT, TYPE={kind}, ELSET=B{bi}").map_err(io)?;
        if mean_dilatation {
            writeln!(
                out,
                "** block {bi} uses mean dilatation in arthro; {kind} stands in for it"
            )
            .map_err(io)?;
        }
        let mut groups: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
        for (ei, c) in blk.elements.iter().enumerate() {
            writeln!(
                out,
                "{}, {}, {}, {}, {}, {}, {}, {}, {}",
                eid,
                c[0] + 1,
                c[1] + 1,
                c[2] + 1,
                c[3] + 1,
                c[4] + 1,
                c[5] + 1,
                c[6] + 1,
                c[7] + 1
            )
            .map_err(io)?;
            let s = blk.modulus_scale.as_ref().map_or(1.0, |v| v[ei]);
            groups.entry(s.to_bits()).or_default().push(eid);
            eid += 1;
        }
        if groups.len() == 1 {
            let (k, _) = groups
                .iter()
                .next()
                .map(|(k, v)| (*k, v.clone()))
                .unwrap_or_default();
            elsets.push((format!("B{bi}"), Vec::new(), Some((bi, f64::from_bits(k)))));
        } else {
            for (gi, (k, ids)) in groups.into_iter().enumerate() {
                elsets.push((format!("B{bi}S{gi}"), ids, Some((bi, f64::from_bits(k)))));
            }
        }
    }
    for (name, ids, _) in &elsets {
        if !ids.is_empty() {
            writeln!(out, "*ELSET, ELSET={name}").map_err(io)?;
            write_ids(out, ids)?;
        }
    }
    for (name, _, mat) in &elsets {
        let Some((bi, scale)) = mat else { continue };
        let m = &model.blocks[*bi].material;
        writeln!(out, "*MATERIAL, NAME=M{name}").map_err(io)?;
        match *m {
            Material::NeoHookean {
                bulk_modulus,
                shear_modulus,
            }
            | Material::NeoHookeanUncoupled {
                shear_modulus,
                bulk_modulus,
            } => {
                if matches!(m, Material::NeoHookean { .. }) {
                    writeln!(
                        out,
                        "** coupled neo-Hookean approximated by uncoupled NEO HOOKE"
                    )
                    .map_err(io)?;
                }
                writeln!(out, "*HYPERELASTIC, NEO HOOKE").map_err(io)?;
                writeln!(
                    out,
                    "{}, {}",
                    num(0.5 * scale * shear_modulus),
                    num(2.0 / (scale * bulk_modulus))
                )
                .map_err(io)?;
            }
            Material::StVenantKirchhoff {
                youngs_modulus,
                poisson_ratio,
            } => {
                let _ = lame(youngs_modulus, poisson_ratio);
                writeln!(out, "*ELASTIC").map_err(io)?;
                writeln!(
                    out,
                    "{}, {}",
                    num(scale * youngs_modulus),
                    num(poisson_ratio)
                )
                .map_err(io)?;
            }
            Material::Rigid { body } => {
                // ccx needs a material on every element; a rigid block's
                // nodes are all tied to its *RIGID BODY, so this one carries
                // no load and does not change the answer
                writeln!(
                    out,
                    "** rigid block: its nodes are tied to RB{body}; the material only completes the deck"
                )
                .map_err(io)?;
                writeln!(out, "*ELASTIC").map_err(io)?;
                writeln!(out, "1, 0.3").map_err(io)?;
            }
        }
        writeln!(out, "*SOLID SECTION, ELSET={name}, MATERIAL=M{name}").map_err(io)?;
    }
    // rigid bodies
    let mut tied: Vec<Vec<usize>> = vec![Vec::new(); model.rigid_bodies.len()];
    for (b, r) in model.rigid_bodies.iter().enumerate() {
        tied[b].extend(r.tied_nodes.iter().copied());
    }
    for blk in &model.blocks {
        if let Material::Rigid { body } = blk.material {
            for c in &blk.elements {
                tied[body].extend(c.iter().copied());
            }
        }
    }
    for (b, t) in tied.iter_mut().enumerate() {
        t.sort_unstable();
        t.dedup();
        if t.is_empty() {
            continue;
        }
        writeln!(out, "*NSET, NSET=RB{b}").map_err(io)?;
        let ids: Vec<usize> = t.iter().map(|i| i + 1).collect();
        write_ids(out, &ids)?;
        writeln!(
            out,
            "*RIGID BODY, NSET=RB{b}, REF NODE={}, ROT NODE={}",
            nn + 2 * b + 1,
            nn + 2 * b + 2
        )
        .map_err(io)?;
    }
    out.write_all(model_data.as_bytes()).map_err(io)?;
    writeln!(out, "*STEP, NLGEOM, INC=1000").map_err(io)?;
    writeln!(out, "*STATIC").map_err(io)?;
    writeln!(
        out,
        "{}, 1.0, {}, {}",
        num(opt.initial_increment),
        num(opt.min_increment),
        num(opt.max_increment)
    )
    .map_err(io)?;
    writeln!(out, "*BOUNDARY").map_err(io)?;
    for p in &model.prescribed {
        writeln!(
            out,
            "{}, {}, {}, {}",
            p.node + 1,
            p.component + 1,
            p.component + 1,
            num(p.value)
        )
        .map_err(io)?;
    }
    for (b, r) in model.rigid_bodies.iter().enumerate() {
        for c in 0..3 {
            if let Some(v) = r.translation[c] {
                writeln!(out, "{}, {}, {}, {}", nn + 2 * b + 1, c + 1, c + 1, num(v))
                    .map_err(io)?;
            }
        }
        if let RotationBc::Prescribed(th) = r.rotation {
            for (c, v) in th.iter().enumerate() {
                writeln!(out, "{}, {}, {}, {}", nn + 2 * b + 2, c + 1, c + 1, num(*v))
                    .map_err(io)?;
            }
        }
    }
    let mut cl = Vec::new();
    for f in &model.nodal_forces {
        for c in 0..3 {
            if f.force[c] != 0.0 {
                cl.push((f.node + 1, c + 1, f.force[c]));
            }
        }
    }
    for (b, r) in model.rigid_bodies.iter().enumerate() {
        for c in 0..3 {
            if r.force[c] != 0.0 {
                cl.push((nn + 2 * b + 1, c + 1, r.force[c]));
            }
            if r.moment[c] != 0.0 {
                cl.push((nn + 2 * b + 2, c + 1, r.moment[c]));
            }
        }
    }
    if !cl.is_empty() {
        writeln!(out, "*CLOAD").map_err(io)?;
        for (n, c, v) in cl {
            writeln!(out, "{n}, {c}, {}", num(v)).map_err(io)?;
        }
    }
    if !model.pressures.is_empty() {
        if model.pressures.iter().any(|p| p.kind == PressureKind::Dead) {
            writeln!(
                out,
                "** dead pressures in arthro; CalculiX applies follower pressure with NLGEOM"
            )
            .map_err(io)?;
        }
        writeln!(out, "*DLOAD").map_err(io)?;
        for p in &model.pressures {
            writeln!(
                out,
                "{}, P{}, {}",
                first_id[p.block] + p.element,
                p.face + 1,
                num(p.pressure)
            )
            .map_err(io)?;
        }
    }
    writeln!(out, "*NODE PRINT, NSET=NALL").map_err(io)?;
    writeln!(out, "U").map_err(io)?;
    writeln!(out, "*NODE FILE").map_err(io)?;
    writeln!(out, "U").map_err(io)?;
    out.write_all(step_data.as_bytes()).map_err(io)?;
    writeln!(out, "*END STEP").map_err(io)?;
    Ok(())
}

/// Reads the *last* "displacements (vx,vy,vz)" table of a CalculiX `.dat`
/// file; returns (1-based node id, displacement) pairs.
pub fn read_dat_displacements(text: &str) -> Result<Vec<(usize, [f64; 3])>, FeError> {
    let mut last: Option<Vec<(usize, [f64; 3])>> = None;
    let mut cur: Option<Vec<(usize, [f64; 3])>> = None;
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with("displacements (vx,vy,vz)") {
            if let Some(c) = cur.take() {
                last = Some(c);
            }
            cur = Some(Vec::new());
            continue;
        }
        if let Some(c) = cur.as_mut() {
            if t.is_empty() {
                if !c.is_empty() {
                    last = cur.take();
                }
                continue;
            }
            let f: Vec<&str> = t.split_whitespace().collect();
            if f.len() != 4 {
                last = cur.take();
                continue;
            }
            let id = f[0]
                .parse::<usize>()
                .map_err(|e| FeError::Io(format!("bad node id '{}': {e}", f[0])))?;
            let mut v = [0.0; 3];
            for k in 0..3 {
                v[k] = f[k + 1]
                    .parse::<f64>()
                    .map_err(|e| FeError::Io(format!("bad value '{}': {e}", f[k + 1])))?;
            }
            c.push((id, v));
        }
    }
    if let Some(c) = cur
        && !c.is_empty()
    {
        last = Some(c);
    }
    last.ok_or_else(|| FeError::Io("no displacement table in .dat".into()))
}

/// Rows `(id, values)` of a `.dat` table (see [`read_dat_table`]).
pub type DatRows = Vec<(usize, Vec<f64>)>;

/// Rows `(id, values)` of the table that follows the *last* line of a
/// CalculiX `.dat` file starting with `header` (after trimming), each row
/// an integer id and `ncols` numbers; the table ends at the first line of
/// another shape (blank lines inside are skipped). `None` if the header
/// never occurs; an empty table (header with no rows) is `Some(vec![])`.
pub fn read_dat_table(text: &str, header: &str, ncols: usize) -> Result<Option<DatRows>, FeError> {
    let mut last: Option<DatRows> = None;
    let mut cur: Option<DatRows> = None;
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with(header) {
            if let Some(c) = cur.take() {
                last = Some(c);
            }
            cur = Some(Vec::new());
            continue;
        }
        let Some(c) = cur.as_mut() else { continue };
        if t.is_empty() {
            continue;
        }
        let f: Vec<&str> = t.split_whitespace().collect();
        let id = match f.first().map(|s| s.parse::<usize>()) {
            Some(Ok(id)) if f.len() == ncols + 1 => id,
            _ => {
                last = cur.take();
                continue;
            }
        };
        let v = f[1..]
            .iter()
            .map(|x| {
                x.parse::<f64>()
                    .map_err(|e| FeError::Io(format!("bad value '{x}': {e}")))
            })
            .collect::<Result<Vec<f64>, FeError>>()?;
        c.push((id, v));
    }
    if let Some(c) = cur {
        last = Some(c);
    }
    Ok(last)
}

/// Reads the *last* node-to-surface contact stress table of a CalculiX
/// `.dat` file (`*CONTACT PRINT` CSTR; header "contact stress (slave
/// node,press,tang1,tang2)"): (1-based slave node id, [pressure, shear 1,
/// shear 2]) for the slave nodes that have a contact element in the last
/// increment (nodes without one carry no pressure). CalculiX's pressure is
/// the spring force divided by the slave node's area, the counterpart of
/// arthro's nominal pressure.
pub fn read_dat_contact_stress(text: &str) -> Result<Vec<(usize, [f64; 3])>, FeError> {
    let t = read_dat_table(text, "contact stress (slave node", 3)?
        .ok_or_else(|| FeError::Io("no node-to-surface contact stress table in .dat".into()))?;
    Ok(t.into_iter()
        .map(|(i, v)| (i, [v[0], v[1], v[2]]))
        .collect())
}

/// Reads the *last* "total force (fx,fy,fz) for set `set`" line group of a
/// CalculiX `.dat` file (`*NODE PRINT, NSET=set, TOTALS=ONLY` RF): the
/// total reaction force on the set.
pub fn read_dat_total_force(text: &str, set: &str) -> Result<[f64; 3], FeError> {
    let header = format!("total force (fx,fy,fz) for set {}", set.to_uppercase());
    let mut found = None;
    let mut want = false;
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with(&header) {
            want = true;
            continue;
        }
        if want && !t.is_empty() {
            want = false;
            let v: Vec<f64> = t
                .split_whitespace()
                .map(|x| {
                    x.parse::<f64>()
                        .map_err(|e| FeError::Io(format!("bad value '{x}': {e}")))
                })
                .collect::<Result<_, _>>()?;
            if v.len() != 3 {
                return Err(FeError::Io(format!("bad total force line '{t}'")));
            }
            found = Some([v[0], v[1], v[2]]);
        }
    }
    found.ok_or_else(|| FeError::Io(format!("no total force for set {set} in .dat")))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ccx refuses a deck with an element without material ("no material
    /// was assigned"): a rigid block's elements get one too, and its nodes
    /// are the body's.
    #[test]
    fn every_block_has_a_section_rigid_ones_too() {
        use crate::fe::mesh::BoxMesh;
        use crate::fe::{ElementBlock, Formulation, RigidBody};
        let m = BoxMesh::new([1, 1, 2], [1.0, 1.0, 2.0]);
        let (lower, upper) = (m.elements[0], m.elements[1]);
        let block = |name: &str, e: [usize; 8], material| ElementBlock {
            name: name.into(),
            elements: vec![e],
            material,
            formulation: Formulation::Displacement,
            modulus_scale: None,
        };
        let mut body = RigidBody::new("punch", [0.5, 0.5, 2.0]);
        body.translation = [Some(0.0), Some(0.0), Some(-0.1)];
        let model = Model {
            nodes: m.nodes,
            blocks: vec![
                block(
                    "soft",
                    lower,
                    Material::StVenantKirchhoff {
                        youngs_modulus: 1.0,
                        poisson_ratio: 0.3,
                    },
                ),
                block("punch", upper, Material::Rigid { body: 0 }),
            ],
            rigid_bodies: vec![body],
            ..Model::default()
        };
        let mut out = Vec::new();
        write_inp(&model, &mut out).unwrap();
        let deck = String::from_utf8(out).unwrap();
        assert!(
            deck.contains("*SOLID SECTION, ELSET=B0, MATERIAL=MB0"),
            "{deck}"
        );
        assert!(
            deck.contains("*SOLID SECTION, ELSET=B1, MATERIAL=MB1"),
            "{deck}"
        );
        assert!(deck.contains("*RIGID BODY, NSET=RB0"), "{deck}");
    }

    #[test]
    fn parses_dat_tables_and_keeps_last() {
        let txt = "\n displacements (vx,vy,vz) for set NALL and time  0.5000000E+00\n\n         1  1.0E-01  2.0E-01 -3.0E-01\n         2  0.0E+00  0.0E+00  0.0E+00\n\n displacements (vx,vy,vz) for set NALL and time  0.1000000E+01\n\n         1  2.000000E-01  4.0E-01 -6.0E-01\n         2  1.0E+00  0.0E+00  0.0E+00\n";
        let d = read_dat_displacements(txt).unwrap();
        assert_eq!(d.len(), 2);
        assert_eq!(d[0].0, 1);
        assert!((d[0].1[2] + 0.6).abs() < 1e-15);
        assert!((d[1].1[0] - 1.0).abs() < 1e-15);
        assert!(read_dat_displacements("nothing").is_err());
    }

    #[test]
    fn parses_contact_stress_and_total_force() {
        let txt = " contact stress (slave node,press,tang1,tang2) for all contact elements and time 0.5000000E+00\n\n         9  1.0E-03  0.0E+00  0.0E+00\n\n contact stress (slave node,press,tang1,tang2) for all contact elements and time 0.1000000E+01\n\n         9  4.433417E-03  0.000000E+00  0.000000E+00\n        10  2.0E-03  0.0E+00  0.0E+00\n\n relative contact displacement (slave node,normal,tang1,tang2) for all contact elements and time 0.1000000E+01\n\n         9 -4.4E-05  0.0E+00  0.0E+00\n\n total force (fx,fy,fz) for set TOP and time  0.1000000E+01\n\n        6.9E-18  1.0E-17 -2.847030E-02\n";
        let c = read_dat_contact_stress(txt).unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].0, 9);
        assert!((c[0].1[0] - 4.433417e-3).abs() < 1e-15);
        assert!((c[1].1[0] - 2e-3).abs() < 1e-15);
        let f = read_dat_total_force(txt, "top").unwrap();
        assert!((f[2] + 2.84703e-2).abs() < 1e-15);
        assert!(read_dat_total_force(txt, "OTHER").is_err());
        assert!(read_dat_contact_stress("nothing").is_err());
    }
}
