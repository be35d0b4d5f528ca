//! The hip comparison's pictures (Anderson 2010 Figs. 3 and 4) and the
//! Foxglove pressure scenes, built from a run's cached stage products.
//!
//! A pressure field is the acetabular articular surface of a case's mesh
//! (quads split into triangles) with, at each vertex, the mean contact
//! pressure of the acetabular faces around it (faces below the threshold
//! count as zero, as in the solve's measures). Maps view the cup from the
//! femoral head, along the mean direction from the joint centre to the
//! cup, by Lambert equal-area projection (areas are preserved), anterior
//! to the right.

use crate::fe::element::HEX8_FACES;
use crate::measure::Stage;
use crate::report::figures::{BarChart, MapFigure, MapPanel, project_cup};
use crate::runner::key::Key;
use crate::runner::{CaseResult, RunReport};
use rayon::prelude::*;
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};

/// The acetabular contact pressure of one solved hip case (mm, MPa).
#[derive(Debug, Clone, PartialEq)]
pub struct HipPressureField {
    /// Case name (`ssm/walking`).
    pub case: String,
    /// Variant name of the study (`ssm`).
    pub variant: String,
    /// Load name (`walking`).
    pub load: String,
    /// Surface vertices (mm, pelvis frame, joint centre at the origin).
    pub vertices: Vec<[f64; 3]>,
    /// Triangles (indices into `vertices`).
    pub triangles: Vec<[usize; 3]>,
    /// Contact pressure at each vertex (MPa).
    pub values: Vec<f64>,
    /// Displacement of each vertex (mm), from the solve payload; empty when
    /// the payload has none (older cache entries).
    pub displacements: Vec<[f64; 3]>,
    /// Part index (into the mesh's parts) of the element under each
    /// triangle, for the ParaView export's `part` cell data.
    pub triangle_part: Vec<usize>,
    /// Contact pressure of the face each triangle comes from (MPa, zero at
    /// or below the threshold): the solver's face value, before the nodal
    /// averaging of `values`.
    pub triangle_pressure: Vec<f64>,
}

/// The part of a hip mesh stage's payload (synthetic or surface hip) that
/// the pictures use.
#[derive(Deserialize)]
struct MeshPictureData {
    mesh: crate::mesh::HexMesh,
}

/// The parts of a hip FE solve's cached payload that the pictures use
/// (the payload holds more; unknown fields are skipped while parsing).
#[derive(Deserialize)]
struct SolvePictureData {
    /// `(face index in the acetabular articular face set, pressure MPa)`.
    acetabular_face_pressure_mpa: Vec<(usize, f64)>,
    /// Every node's displacement (mm); absent in older cache entries.
    #[serde(default)]
    displacements_mm: Vec<[f64; 3]>,
}

/// Pressure fields of every hip case whose FE solve succeeded in `report`
/// (cases without one are left out), from the mesh and solve products the
/// run already read and checksummed; an undecodable product leaves the
/// case out. Meshes and cases are decoded in parallel on the current rayon
/// pool; the result keeps the report's case order.
pub fn hip_pressure_fields(report: &RunReport) -> Vec<HipPressureField> {
    let keyed: Vec<(&CaseResult, Key, Key)> = report
        .cases
        .iter()
        .filter_map(|c| {
            let find = |stage: Stage| {
                c.stages
                    .iter()
                    .find(|s| s.stage == stage && s.status.ok())
                    .and_then(|s| s.key)
            };
            Some((c, find(Stage::Mesh)?, find(Stage::Solve)?))
        })
        .collect();
    // a mesh is shared by the cases of one variant: decode it once
    let mesh_keys: BTreeSet<Key> = keyed.iter().map(|&(_, mk, _)| mk).collect();
    let meshes: BTreeMap<Key, MeshPictureData> = mesh_keys
        .into_par_iter()
        .filter_map(|mk| Some((mk, serde_json::from_slice(report.product(&mk)?).ok()?)))
        .collect();
    keyed
        .par_iter()
        .filter_map(|&(c, mk, sk)| {
            let mesh = meshes.get(&mk)?;
            let solve: SolvePictureData = serde_json::from_slice(report.product(&sk)?).ok()?;
            pressure_field(c, mesh, &solve)
        })
        .collect()
}

/// One case's field from its decoded mesh and solve products.
fn pressure_field(
    c: &CaseResult,
    mesh: &MeshPictureData,
    solve: &SolvePictureData,
) -> Option<HipPressureField> {
    let faces = mesh.mesh.face_sets.get("acetabular_articular")?;
    let mut face_p = vec![0.0; faces.len()];
    for &(f, v) in &solve.acetabular_face_pressure_mpa {
        if let Some(slot) = face_p.get_mut(f) {
            *slot = v;
        }
    }
    let threshold = c.case.inputs.solver.pressure_threshold;
    let mut index = BTreeMap::new();
    let mut vertices = Vec::new();
    let mut sum = Vec::new();
    let mut count = Vec::new();
    let mut triangles = Vec::new();
    let mut nodes = Vec::new();
    let mut triangle_part = Vec::new();
    let mut triangle_pressure = Vec::new();
    for (k, &(e, f)) in faces.iter().enumerate() {
        let conn = mesh.mesh.elements[e];
        let q: Vec<usize> = HEX8_FACES[f as usize]
            .iter()
            .map(|&i| {
                let n = conn[i];
                *index.entry(n).or_insert_with(|| {
                    vertices.push(mesh.mesh.nodes[n]);
                    nodes.push(n);
                    sum.push(0.0);
                    count.push(0usize);
                    vertices.len() - 1
                })
            })
            .collect();
        let p = if face_p[k] > threshold {
            face_p[k]
        } else {
            0.0
        };
        for &v in &q {
            sum[v] += p;
            count[v] += 1;
        }
        triangles.push([q[0], q[1], q[2]]);
        triangles.push([q[0], q[2], q[3]]);
        let part = mesh.mesh.element_part.get(e).copied().unwrap_or(0);
        triangle_part.extend([part, part]);
        triangle_pressure.extend([p, p]);
    }
    let all = &solve.displacements_mm;
    let displacements: Vec<[f64; 3]> = nodes.iter().map_while(|&n| all.get(n).copied()).collect();
    let displacements = if displacements.len() == nodes.len() {
        displacements
    } else {
        Vec::new()
    };
    let values = sum
        .iter()
        .zip(&count)
        .map(|(s, &n)| if n > 0 { s / n as f64 } else { 0.0 })
        .collect();
    Some(HipPressureField {
        case: c.case.name.clone(),
        variant: c.case.variant.name.clone(),
        load: c.case.load.name.clone(),
        vertices,
        triangles,
        values,
        displacements,
        triangle_part,
        triangle_pressure,
    })
}

/// Row and column names in study order (variants × loads) of a report.
fn rows_and_cols(report: &RunReport) -> (Vec<String>, Vec<String>) {
    let mut rows: Vec<String> = Vec::new();
    let mut cols: Vec<String> = Vec::new();
    for c in &report.cases {
        if !rows.contains(&c.case.variant.name) {
            rows.push(c.case.variant.name.clone());
        }
        if !cols.contains(&c.case.load.name) {
            cols.push(c.case.load.name.clone());
        }
    }
    (rows, cols)
}

/// Fig. 3: acetabular pressure maps, variants × activities, one colour scale.
pub fn pressure_maps(title: &str, report: &RunReport, fields: &[HipPressureField]) -> MapFigure {
    let (rows, cols) = rows_and_cols(report);
    let mut panels = vec![None; rows.len() * cols.len()];
    for f in fields {
        let (Some(r), Some(c)) = (
            rows.iter().position(|x| *x == f.variant),
            cols.iter().position(|x| *x == f.load),
        ) else {
            continue;
        };
        let mut axis = [0.0; 3];
        for v in &f.vertices {
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-12);
            for i in 0..3 {
                axis[i] += v[i] / l;
            }
        }
        let p2 = project_cup(&f.vertices, [0.0; 3], axis, [0.0, 1.0, 0.0]);
        let peak = f.values.iter().fold(0.0f64, |a, &b| a.max(b));
        panels[r * cols.len() + c] = Some(MapPanel {
            title: format!("peak {peak:.2} MPa (nodal mean)"),
            triangles: f
                .triangles
                .iter()
                .map(|t| [p2[t[0]], p2[t[1]], p2[t[2]]])
                .collect(),
            values: f
                .triangles
                .iter()
                .map(|t| [f.values[t[0]], f.values[t[1]], f.values[t[2]]])
                .collect(),
        });
    }
    MapFigure {
        rows,
        cols,
        panels,
        unit: "MPa".into(),
        vmax: None,
        title: format!(
            "{title}: acetabular contact pressure (view from the femoral head, anterior right)"
        ),
    }
}

/// Fig. 4: grouped bars of one metric per variant × activity, in display
/// units (`factor` from SI), with published values where the study's
/// claims give them (`reference[(case, metric)]`, SI).
pub fn metric_bars(
    report: &RunReport,
    metric: &str,
    label: &str,
    factor: f64,
    reference: &BTreeMap<(String, String), f64>,
) -> BarChart {
    let (rows, cols) = rows_and_cols(report);
    let mut values = vec![vec![None; cols.len()]; rows.len()];
    let mut refs = vec![vec![None; cols.len()]; rows.len()];
    let mut any_ref = false;
    for c in &report.cases {
        let (Some(r), Some(k)) = (
            rows.iter().position(|x| *x == c.case.variant.name),
            cols.iter().position(|x| *x == c.case.load.name),
        ) else {
            continue;
        };
        values[r][k] = c.metrics().get(metric).map(|v| v * factor);
        if let Some(v) = reference.get(&(c.case.name.clone(), metric.to_string())) {
            refs[r][k] = Some(v * factor);
            any_ref = true;
        }
    }
    BarChart {
        title: label.to_string(),
        y_label: label.to_string(),
        groups: cols,
        series: rows,
        values,
        reference: if any_ref { refs } else { Vec::new() },
    }
}

/// Published values a study's claims state outright: every check
/// `metric[case] within X of V` with a literal case pattern and a constant
/// target gives `(case, metric) → V` (SI), drawn as reference markers.
pub fn published_values(study: &crate::study::model::Study) -> BTreeMap<(String, String), f64> {
    use crate::study::model::{ClaimExpr, Comparison, PatternSegment};
    let mut out = BTreeMap::new();
    for claim in &study.claims {
        for check in &claim.checks {
            let target = match &check.comparison {
                Comparison::WithinRelative(_, ClaimExpr::Const(v))
                | Comparison::WithinAbsolute(_, ClaimExpr::Const(v)) => *v,
                _ => continue,
            };
            let ClaimExpr::Metric { metric, pattern } = &check.lhs else {
                continue;
            };
            let literal: Option<Vec<&str>> = pattern
                .iter()
                .map(|p| match p {
                    PatternSegment::Name(n) => Some(n.as_str()),
                    _ => None,
                })
                .collect();
            if let Some(parts) = literal {
                out.insert((parts.join("/"), metric.clone()), target);
            }
        }
    }
    out
}
