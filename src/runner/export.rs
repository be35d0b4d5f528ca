//! Exports of a run for other tools: meshes as VTU (ParaView) and FE models
//! as Abaqus/CalculiX decks, built from the meshes the run produced
//! ([`RunReport::products`](super::RunReport::products)), so an export
//! reads nothing from the cache a second time.
//!
//! The hip deck is the model arthro solves, with arthro's own start written
//! into it: the femur's seating as a rigid move of its nodes and the
//! strain-free removal of the initial overclosure as a move of the slave
//! nodes onto the master. CalculiX's own `ADJUST` of `*CONTACT PAIR` would do
//! the second, but on the full-density hip it inverts elements
//! (docs/hip-fe-contact.md, item 16).
//!
//! An export runs each case only up to its mesh ([`MeshesOnly`]): a deck
//! or a VTU needs the mesh, not the solve. The mesh stages are keyed as in
//! a full run, so they come from the cache when the study ran before, and
//! a later run finds them there.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::stages::{self, HipFeRecipe, StandardPipeline};
use super::{
    Pipeline, PlannedStage, Product, Progress, RunOptions, RunReport, StageError, StagePlan, Status,
};
use crate::contact::HexFace;
use crate::contact::NodeToSegment;
use crate::contact::export::{ContactInpOptions, InpContactPair, write_contact_inp};
use crate::fe::Model;
use crate::fe::export::{IncompressibleElement, InpOptions};
use crate::measure::Stage;
use crate::mesh::HexMesh;
use crate::study::{Case, Study};

/// A case left out of an export: its name and why.
pub type Skipped = (String, String);

/// The mesh of `case` from the run's products (`None`: no mesh stage, or
/// it failed).
fn case_mesh(report: &RunReport, case: &super::CaseResult) -> Result<Option<HexMesh>, String> {
    let Some(key) = case
        .stages
        .iter()
        .find(|s| s.stage == Stage::Mesh)
        .and_then(|s| s.key)
    else {
        return Ok(None);
    };
    match report.product(&key) {
        Some(p) => stages::decode_mesh(p).map(Some),
        None => Ok(None),
    }
}

/// The standard pipeline cut after each case's mesh stage. A case without
/// a mesh stage of its own (the knee meshes inside its solve) gets no
/// stage that computes: its chain is one not-computable stage saying so.
pub struct MeshesOnly;

impl Pipeline for MeshesOnly {
    fn plan(&self, case: &Case) -> Vec<StagePlan> {
        let mut plan = StandardPipeline.plan(case);
        let stage_of = |p: &StagePlan| match p {
            StagePlan::Run(s) => s.stage,
            StagePlan::NotComputable { stage, .. } => *stage,
        };
        match plan.iter().position(|p| stage_of(p) == Stage::Mesh) {
            Some(i) => {
                plan.truncate(i + 1);
                plan
            }
            None => vec![StagePlan::NotComputable {
                stage: Stage::Mesh,
                reason: format!(
                    "`{}` cases mesh inside their solve stage; nothing to export for them yet",
                    case.specimen.kind
                ),
            }],
        }
    }

    fn compute(
        &self,
        stage: &PlannedStage,
        upstream: Option<&[u8]>,
        progress: &Progress<'_>,
    ) -> Result<Product, StageError> {
        StandardPipeline.compute(stage, upstream, progress)
    }
}

/// Why `case` has no mesh in `report`: its mesh stage's status, or the
/// first stage that did not produce a result.
fn no_mesh_reason(case: &super::CaseResult) -> String {
    let why = case.stages.iter().find_map(|s| match &s.status {
        Status::NotComputable(r) => Some(r.clone()),
        Status::Failed(e) => Some(format!("{} failed: {e}", s.stage.name())),
        Status::Skipped if s.stage == Stage::Mesh => Some("an upstream stage failed".into()),
        _ => None,
    });
    why.unwrap_or_else(|| "no mesh was produced".into())
}

/// Writes `bytes` to `dir/name` through a temporary file and a rename, so
/// that an interrupted export leaves no half-written file.
fn write_whole(dir: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf, String> {
    let path = dir.join(name);
    let tmp = dir.join(format!(".partial-{}-{name}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, &path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

/// Write the mesh of every selected case as VTU, one file per distinct
/// mesh, named after the first case's variant. Runs the study's cases up to
/// their meshes first (from the cache where it can). Returns the files and
/// the cases without a mesh to write, with the reason (knee cases are
/// meshed inside their solve); the folder is made only when there is a
/// file to write.
pub fn export_vtu(
    study: &Study,
    opts: &RunOptions,
    dir: &Path,
) -> Result<(Vec<PathBuf>, Vec<Skipped>), String> {
    let report = super::run(study, &MeshesOnly, opts).map_err(|e| e.to_string())?;
    let mut written = Vec::new();
    let mut skipped = Vec::new();
    let mut done = BTreeSet::new();
    for c in &report.cases {
        let key = c
            .stages
            .iter()
            .find(|s| s.stage == Stage::Mesh)
            .and_then(|s| s.key);
        if let Some(key) = key
            && !done.insert(key)
        {
            continue;
        }
        let Some(hex) = case_mesh(&report, c)? else {
            skipped.push((c.case.name.clone(), no_mesh_reason(c)));
            continue;
        };
        let mut buf = Vec::new();
        crate::mesh::vtu::write_vtu(&mut buf, &hex, &[], &[]).map_err(|e| e.to_string())?;
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        written.push(write_whole(
            dir,
            &format!("{}.vtu", c.case.variant.name),
            &buf,
        )?);
    }
    Ok((written, skipped))
}

/// Penalty of the exported hip decks, in multiples of arthro's ε: CalculiX
/// solves the pure penalty problem, which at 10 ε is within a few per cent
/// of arthro's augmented-Lagrangian answer (tests/contact_calculix.rs).
pub const HIP_CCX_PENALTY_FACTOR: f64 = 10.0;

/// Write the FE model of every selected case that has one as a CalculiX
/// `.inp` deck (`<case name with / as _>.inp`): layered blocks as they are
/// solved, hip FE cases as [`hip_ccx_deck`] (cartilage as C3D8I, ccx's
/// closest brick to arthro's mean-dilatation hex), indentation cases with
/// the sphere as a meshed rigid cap
/// ([`Indentation::write_ccx_deck`](crate::contact::indentation::Indentation::write_ccx_deck)). Returns the files and
/// the cases skipped with the reason.
pub fn export_inp(
    study: &Study,
    opts: &RunOptions,
    dir: &Path,
) -> Result<(Vec<PathBuf>, Vec<Skipped>), String> {
    let report = super::run(study, &MeshesOnly, opts).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    let mut skipped = Vec::new();
    for c in &report.cases {
        if c.case.specimen.kind == "indentation" {
            // meshed by the deck itself (the solve builds its layer too)
            let mut buf = Vec::new();
            match crate::specimen::indentation::problem(&c.case)
                .and_then(|p| p.write_ccx_deck(&mut buf).map_err(|e| e.to_string()))
            {
                Ok(_) => written.push(write_whole(
                    dir,
                    &format!("{}.inp", c.case.name.replace('/', "_")),
                    &buf,
                )?),
                Err(why) => skipped.push((c.case.name.clone(), why)),
            }
            continue;
        }
        let hex = match case_mesh(&report, c)? {
            Some(h) => h,
            None => {
                skipped.push((c.case.name.clone(), no_mesh_reason(c)));
                continue;
            }
        };
        let mut buf = Vec::new();
        match case_deck(&c.case, &hex, &mut buf) {
            Ok(()) => written.push(write_whole(
                dir,
                &format!("{}.inp", c.case.name.replace('/', "_")),
                &buf,
            )?),
            Err(why) => skipped.push((c.case.name.clone(), why)),
        }
    }
    Ok((written, skipped))
}

/// The deck of one case into `out`, or why it has none.
fn case_deck(case: &Case, hex: &HexMesh, out: &mut Vec<u8>) -> Result<(), String> {
    match case.specimen.kind.as_str() {
        "layered_block" => {
            let recipe = stages::block_solve_recipe(case)?;
            let model = stages::block_model(hex, &recipe).map_err(|e| e.to_string())?;
            crate::fe::export::write_inp(&model, out).map_err(|e| e.to_string())
        }
        "synthetic_hip" | "surface_hip"
            if case.inputs.solver.method == crate::study::typed::Method::Dea =>
        {
            Err("solver = dea: no FE model to export".into())
        }
        "synthetic_hip" | "surface_hip" => {
            let recipe = if case.specimen.kind == "surface_hip" {
                crate::specimen::surface_hip::solve_recipe(case)?.surface_hip_fe
            } else {
                stages::hip_fe_recipe(case)?
            };
            let (model, slave, master) =
                stages::hip_fe_model(hex, &recipe).map_err(|e| e.to_string())?;
            let deck = hip_ccx_deck(
                &model,
                &slave,
                &master,
                &recipe,
                HIP_CCX_PENALTY_FACTOR,
                IncompressibleElement::C3D8I,
            )
            .map_err(|e| e.to_string())?;
            write_contact_inp(&deck.model, &[deck.pair], &deck.options, out)
                .map_err(|e| e.to_string())
        }
        other => Err(format!("no CalculiX export for `{other}` specimens yet")),
    }
}

/// A hip case ready for CalculiX (see the module docs).
#[derive(Debug, Clone)]
pub struct HipCcxDeck {
    /// The model with the femur seated and the overclosure removed.
    pub model: Model,
    /// The contact pair (ccx penalty = factor × arthro's ε, no `ADJUST`).
    pub pair: InpContactPair,
    /// Step controls and the support's reaction set `SUPPORT`.
    pub options: ContactInpOptions,
    /// The femur's seating translation written into its nodes (mm).
    pub femur_seat: [f64; 3],
    /// Slave nodes moved onto the master, and the largest move (mm).
    pub adjusted: (usize, f64),
}

/// The CalculiX deck of a hip model built by [`stages::hip_fe_model`]
/// (possibly changed by the caller, e.g. its cartilage law): arthro's
/// seating (`NodeToSegment::seat`, as [`stages::solve_hip_fe`] does it) as a
/// rigid move of the femoral blocks and the femur's reference point; then
/// every slave node that still penetrates the master moved out along its
/// contact normal by the penetration (arthro's
/// `adjust_initial_overclosure`, written into the geometry); penalty
/// `penalty_factor` × ε; cartilage blocks as `element`.
pub fn hip_ccx_deck(
    model: &Model,
    slave: &[HexFace],
    master: &[HexFace],
    recipe: &HipFeRecipe,
    penalty_factor: f64,
    element: IncompressibleElement,
) -> Result<HipCcxDeck, StageError> {
    let fail = |e: &dyn std::fmt::Display| StageError {
        stage: Stage::Solve.name().to_string(),
        message: format!("CalculiX deck: {e}"),
    };
    let params = stages::hip_contact_parameters(recipe);
    let mut pair = NodeToSegment::new(model, slave, master, &params).map_err(|e| fail(&e))?;
    // `seat` moves the slave (acetabular) side; the femur moves the other way
    let shift = pair.seat(model).map_err(|e| fail(&e))?;
    let seat = shift.map(|v| -v);
    let mut seated = model.clone();
    let femoral: BTreeSet<usize> = seated
        .blocks
        .iter()
        .filter(|b| b.name.starts_with("femoral"))
        .flat_map(|b| b.elements.iter().flatten().copied())
        .collect();
    let translate = |x: &mut [f64; 3]| {
        for (xk, sk) in x.iter_mut().zip(&seat) {
            *xk += sk;
        }
    };
    for &n in &femoral {
        translate(&mut seated.nodes[n]);
    }
    for rb in seated.rigid_bodies.iter_mut().filter(|b| b.name == "femur") {
        translate(&mut rb.reference_point);
    }
    // what still overlaps, moved onto the master in the reference geometry
    let fresh = NodeToSegment::new(&seated, slave, master, &params).map_err(|e| fail(&e))?;
    let zero = vec![[0.0; 3]; seated.nodes.len()];
    let at_rest = fresh.results(&seated, &zero).map_err(|e| fail(&e))?;
    let mut moves = Vec::new();
    let mut largest = 0.0f64;
    for s in &at_rest[0].slave {
        let f = s.force;
        let f_norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        if s.gap < 0.0 && f_norm > 0.0 {
            moves.push((s.node, f.map(|fk| -s.gap * fk / f_norm)));
            largest = largest.max(-s.gap);
        }
    }
    let block = slave.first().map_or(0, |f| f.0);
    thin_columns(&mut seated, block, &moves);
    let moved = moves.len();
    let mut ip = InpContactPair::from_contact(&seated, &fresh, slave, master);
    ip.penalty *= penalty_factor;
    ip.tension *= penalty_factor;
    // the support: the held nodes, and the reference node of a rigid body
    // held in translation (the pelvis of rigid-bone variants)
    let held_bodies = seated
        .rigid_bodies
        .iter()
        .enumerate()
        .filter(|(_, b)| b.translation.iter().all(Option::is_some))
        .map(|(b, _)| seated.nodes.len() + 2 * b);
    let support: Vec<usize> = seated
        .prescribed
        .iter()
        .map(|p| p.node)
        .chain(held_bodies)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let options = ContactInpOptions {
        step: InpOptions {
            initial_increment: 0.05,
            min_increment: 1e-6,
            max_increment: 0.25,
            mean_dilatation_element: element,
        },
        reaction_sets: vec![("SUPPORT".into(), support)],
    };
    Ok(HipCcxDeck {
        model: seated,
        pair: ip,
        options,
        femur_seat: seat,
        adjusted: (moved, largest),
    })
}

/// Moves each surface node of `moves` by its vector and the nodes beneath
/// it, down its column through the layer `block` (the hex edges between an
/// element's bottom and top faces, the extrusion direction), by the same
/// vector scaled linearly to zero at the column's far end: the layer is
/// thinned evenly through its thickness, so no element inverts as long as
/// a move is smaller than the layer. A node with no column moves alone.
fn thin_columns(model: &mut Model, block: usize, moves: &[(usize, [f64; 3])]) {
    use std::collections::BTreeMap;
    let mut partners: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
    if let Some(b) = model.blocks.get(block) {
        for e in &b.elements {
            for i in 0..4 {
                partners.entry(e[i]).or_default().insert(e[i + 4]);
                partners.entry(e[i + 4]).or_default().insert(e[i]);
            }
        }
    }
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let mut shifts: Vec<(usize, [f64; 3])> = Vec::new();
    for &(top, v) in moves {
        // down the column: each node's one partner other than the node
        // above it, until the bottom (no such partner) or a fork
        let mut column = vec![top];
        let (mut here, mut above) = (top, None);
        while let Some(p) = partners.get(&here) {
            let mut rest = p.iter().copied().filter(|&n| Some(n) != above);
            let next = match (rest.next(), rest.next()) {
                (Some(n), None) if !column.contains(&n) => n,
                _ => break,
            };
            column.push(next);
            (here, above) = (next, Some(here));
        }
        let arc: Vec<f64> = std::iter::once(0.0)
            .chain(column.windows(2).scan(0.0, |acc, w| {
                *acc += dist(model.nodes[w[0]], model.nodes[w[1]]);
                Some(*acc)
            }))
            .collect();
        let total = arc.last().copied().unwrap_or(0.0);
        for (&n, &s) in column.iter().zip(&arc) {
            let w = if total > 0.0 { 1.0 - s / total } else { 1.0 };
            shifts.push((n, v.map(|vk| w * vk)));
        }
    }
    for (n, d) in shifts {
        for (x, dk) in model.nodes[n].iter_mut().zip(d) {
            *x += dk;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::mesh::BoxMesh;
    use crate::fe::{ElementBlock, Formulation, Material};

    /// A 1 × 1 × 1 mm layer of 2 × 2 × 4 hexes, extruded along z (bottom
    /// face 0–3 below the top face 4–7, as the mesher builds them).
    fn layer() -> Model {
        let m = BoxMesh::new([2, 2, 4], [1.0, 1.0, 1.0]);
        Model {
            nodes: m.nodes,
            blocks: vec![ElementBlock {
                name: "acetabular_cartilage".into(),
                elements: m.elements,
                material: Material::StVenantKirchhoff {
                    youngs_modulus: 1.0,
                    poisson_ratio: 0.3,
                },
                formulation: Formulation::Displacement,
                modulus_scale: None,
            }],
            ..Model::default()
        }
    }

    #[test]
    fn thinning_moves_a_column_evenly_and_inverts_nothing() {
        let mut model = layer();
        let before = model.nodes.clone();
        // the top centre node pushed down by 0.9 of the layer: alone it
        // would cross three element layers
        let top = (0..model.nodes.len())
            .find(|&n| model.nodes[n] == [0.5, 0.5, 1.0])
            .unwrap();
        thin_columns(&mut model, 0, &[(top, [0.0, 0.0, -0.9])]);
        for (n, (a, b)) in before.iter().zip(&model.nodes).enumerate() {
            let on_column = a[0] == 0.5 && a[1] == 0.5;
            let expect = if on_column { -0.9 * a[2] } else { 0.0 };
            assert!(
                (b[2] - a[2] - expect).abs() < 1e-12,
                "node {n}: {a:?} -> {b:?}"
            );
            assert_eq!((a[0], a[1]), (b[0], b[1]));
        }
        model.validate().expect("no element inverted");
        // the same move on the surface node alone inverts its element
        let mut alone = layer();
        alone.nodes[top][2] -= 0.9;
        assert!(alone.validate().is_err());
    }
}
