//! What a run writes beside its log: the hip's Foxglove pressure scenes and
//! figures (Anderson 2010 Fig. 3 maps, Fig. 4 bars), the knee's film grids
//! and figures (Day 2024 Figs. 7–8), the population verdict grid of a
//! study with population claims, and the ParaView files of every solved
//! case. Built on a pool of `jobs` threads, each part collected in case
//! order, so the files do not depend on scheduling. The CLI prints the
//! [`Line`]s; nothing here prints.

use super::{figures, hip, knee, paraview, population};
use crate::record;
use crate::runner::RunReport;
use crate::study::Study;
use rayon::prelude::*;
use std::path::Path;

/// A line for the user: on standard output, or a warning on standard error.
#[derive(Debug, Clone, PartialEq)]
pub enum Line {
    /// For standard output (`figure: …`).
    Out(String),
    /// A warning for standard error.
    Warn(String),
}

/// The outputs of a run: the messages for its log and the lines to print,
/// in order.
#[derive(Debug, Default)]
pub struct RunOutputs {
    /// Messages (topic, body) for the run log.
    pub messages: Vec<(String, serde_json::Value)>,
    /// What was written, and what could not be.
    pub lines: Vec<Line>,
}

/// Build every output of `report` beside the run log `run_log` (its stem
/// names the files) on `jobs` threads.
pub fn run_outputs(
    s: &Study,
    report: &RunReport,
    run_log: &Path,
    jobs: usize,
) -> Result<RunOutputs, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| format!("error: could not start {jobs} worker threads: {e}"))?;
    let mut out = RunOutputs::default();
    let fields = pool.install(|| hip::hip_pressure_fields(report));
    if !fields.is_empty() {
        let (scenes, pictures) = pool.install(|| {
            rayon::join(
                || hip_scenes(&fields),
                || hip_figures(s, report, &fields, run_log),
            )
        });
        out.messages.extend(scenes);
        for (file, r) in pictures {
            out.lines.push(drawn(file, r));
        }
    }
    let knee = knee::knee_cases(report);
    knee_outputs(&s.name, &knee, run_log, &mut out);
    population_outputs(s, report, run_log, &mut out);
    match pool
        .install(|| paraview::write_pressure_vtus(&run_log.with_extension(""), &fields, &knee))
    {
        Ok(files) => {
            if let Some(pvd) = files.last() {
                out.lines.push(Line::Out(format!(
                    "paraview: {} ({} cases)",
                    pvd.display(),
                    files.len() - 1
                )));
            }
        }
        Err(e) => out.lines.push(Line::Warn(format!(
            "warning: could not write the ParaView files: {e}"
        ))),
    }
    Ok(out)
}

fn drawn(file: String, r: Result<(), figures::FigureError>) -> Line {
    match r {
        Ok(()) => Line::Out(format!("figure: {file}")),
        Err(e) => Line::Warn(format!("warning: could not draw {file}: {e}")),
    }
}

/// The Foxglove pressure scene of each hip case, for the run log (in case
/// order, one colour scale over all cases).
fn hip_scenes(fields: &[hip::HipPressureField]) -> Vec<(String, serde_json::Value)> {
    let vmax = fields
        .iter()
        .flat_map(|f| f.values.iter().copied())
        .fold(0.0f64, f64::max);
    fields
        .par_iter()
        .map(|f| {
            // Foxglove expects metres
            let v: Vec<[f64; 3]> = f
                .vertices
                .iter()
                .map(|x| [x[0] * 1e-3, x[1] * 1e-3, x[2] * 1e-3])
                .collect();
            (
                record::foxglove::SCENE_TOPIC.to_string(),
                record::foxglove::scene_update(
                    &f.case,
                    "pelvis",
                    &v,
                    &f.triangles,
                    &f.values,
                    vmax,
                ),
            )
        })
        .collect()
}

/// Draw the hip figures beside the run log `path` (Fig. 3 pressure maps,
/// Fig. 4 bar charts, each as PNG and SVG), in parallel; returns each file
/// with its outcome, in a fixed order.
fn hip_figures(
    s: &Study,
    report: &RunReport,
    fields: &[hip::HipPressureField],
    path: &Path,
) -> Vec<(String, Result<(), figures::FigureError>)> {
    let stem = path.with_extension("");
    let figure = |suffix: &str| format!("{}-{suffix}", stem.display());
    let published = hip::published_values(s);
    let bars = [
        ("peak_pressure", "Peak contact pressure (MPa)", 1e-6, "peak"),
        ("mean_pressure", "Mean contact pressure (MPa)", 1e-6, "mean"),
        ("contact_area", "Contact area (mm²)", 1e6, "area"),
    ];
    // index 0 is the pressure maps, 1.. the bar charts; each as PNG and SVG
    (0..=bars.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            if i == 0 {
                let maps = hip::pressure_maps(&s.name, report, fields);
                return figures::write_maps(&maps, &figure("pressure-maps"));
            }
            let (metric, label, factor, suffix) = bars[i - 1];
            let mut chart = hip::metric_bars(report, metric, label, factor, &published);
            chart.title = format!("{}: {label}", s.name);
            figures::write_bars(&chart, &figure(suffix))
        })
        .collect()
}

/// The knee outputs of a run whose log goes to `run_log`: one
/// `foxglove.Grid` of the film per measured knee case, and the figures
/// `<stamp>-knee-maps.png`/`.svg` (Day 2024 Fig. 7) and
/// `<stamp>-knee-areas.png`/`.svg` (Fig. 8), where unsolved cases show as
/// not computed. Nothing when no
/// knee case has a result; a figure that cannot be drawn is a warning.
fn knee_outputs(study: &str, cases: &[knee::KneeCase], run_log: &Path, out: &mut RunOutputs) {
    if cases.iter().all(|c| c.payload.is_none()) {
        return;
    }
    for p in cases.iter().filter_map(|c| c.payload.as_ref()) {
        out.messages.push((
            record::foxglove::GRID_TOPIC.to_string(),
            record::foxglove::sensor_grid("tibia", &p.sensor_map),
        ));
    }
    let stem = run_log.with_extension("");
    let figure = |suffix: &str| format!("{}-{suffix}", stem.display());
    let maps = figures::write_maps(&knee::knee_maps(study, cases), &figure("knee-maps"));
    let areas = figures::write_bars(&knee::knee_area_bars(study, cases), &figure("knee-areas"));
    for (file, r) in maps.into_iter().chain(areas) {
        out.lines.push(drawn(file, r));
    }
}

/// The population verdict grid `<stamp>-population.png`/`.svg`: one mark
/// per specimen and trend of the study's population claims; nothing
/// without them.
fn population_outputs(s: &Study, report: &RunReport, run_log: &Path, out: &mut RunOutputs) {
    let verdicts = crate::claims::evaluate(s, &report.cases);
    let Some(grid) = population::verdict_grid(&s.name, &verdicts) else {
        return;
    };
    let stem = run_log.with_extension("");
    let stem = format!("{}-population", stem.display());
    for (file, r) in figures::write_verdicts(&grid, &stem) {
        out.lines.push(drawn(file, r));
    }
}
