//! The diagnosis as figures: one PNG per case with the measured, modelled
//! and residual maps.

use super::*;

/// Write one PNG per case into `dir`: measured map, base model, |residual|
/// and (with a winner) the model with the winning effect, in MPa, one
/// colour scale (sensel grid drawn in the sensor frame, mm).
pub fn write_maps(
    d: &Diagnosis,
    measured: &Measured,
    model: &dyn ForwardModel,
    candidates: &[Candidate<'_>],
    dir: &std::path::Path,
) -> Result<(), DiagnosisError> {
    use crate::report::figures::{MapFigure, MapPanel, grid_panel, render_maps};
    std::fs::create_dir_all(dir)
        .map_err(|e| DiagnosisError::Input(format!("cannot create {}: {e}", dir.display())))?;
    let film = model.film();
    // every pad drawn at its place in the plateau plane (mm), unrotated
    let panel = |title: &str, v: &[f64]| -> MapPanel {
        let mut out: Option<MapPanel> = None;
        for (pad, off) in film.pads.iter().zip(film.offsets()) {
            let g = &pad.grid;
            let n = g.rows * g.cols;
            let origin = if film.pads.len() == 1 {
                [0.0, 0.0]
            } else {
                [g.origin[0] * 1e3, g.origin[1] * 1e3]
            };
            let part = grid_panel(
                title,
                g.rows,
                g.cols,
                g.pitch * 1e3,
                v.get(off..off + n).unwrap_or(&[]),
                origin,
            )
            .scaled(1e-6);
            match out.as_mut() {
                None => out = Some(part),
                Some(o) => {
                    o.triangles.extend(part.triangles);
                    o.values.extend(part.values);
                }
            }
        }
        out.unwrap_or_else(|| grid_panel(title, 0, 0, 1.0, &[], [0.0, 0.0]))
    };
    let win = d
        .winner
        .as_ref()
        .and_then(|w| candidates.iter().find(|c| c.name() == w))
        .map(|c| c.setting(&d.candidates[0].params, model.case_names()))
        .transpose()?;
    let names = model.case_names();
    for c in &d.cases {
        let Some(i) = names.iter().position(|n| *n == c.case) else {
            continue;
        };
        let Some(m) = measured
            .cases
            .get(&c.case)
            .and_then(|m| m.film_values(film))
        else {
            continue;
        };
        let base = model.predict(i, &Augment::default())?;
        let mut panels = vec![
            ("measured", m.clone()),
            ("model", base.map.clone()),
            (
                "|measured - model|",
                m.iter()
                    .zip(&base.map)
                    .map(|(a, b)| (a - b).abs())
                    .collect(),
            ),
        ];
        if let Some(a) = &win {
            panels.push(("model + winner", a.predict(model, i)?.map));
        }
        let fig = MapFigure {
            rows: vec![c.case.clone()],
            cols: panels.iter().map(|p| p.0.to_string()).collect(),
            panels: panels.iter().map(|(t, v)| Some(panel(t, v))).collect(),
            unit: "MPa".into(),
            vmax: None,
            title: format!("diagnosis: {}", c.case),
        };
        let file = dir.join(format!("{}.png", c.case.replace(['/', ' ', '='], "_")));
        render_maps(&fig, &file)
            .map_err(|e| DiagnosisError::Input(format!("{}: {e}", file.display())))?;
    }
    Ok(())
}
