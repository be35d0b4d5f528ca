//! The knee outputs of a run (Day 2024 Figs. 7 and 8, ParaView files,
//! Foxglove grids) from the cache, end to end through the runner: the
//! `day2024_knee` study is planned by the standard pipeline, but its knee
//! solve stage is replaced by a synthetic one (Hertz-like patches on both
//! plateaus of the case's knee, sensed by the case's default film), so the
//! outputs are checked in seconds, without FE solves. One case (pin at 30°)
//! is made to fail, to show how unsolved cases appear.

use arthro::measure::Stage;
use arthro::measure::sensor::{self, Mask, PressureField};
use arthro::record::foxglove;
use arthro::report::{figures, knee, paraview};
use arthro::runner::knee::{KneeRecipe, default_sensor};
use arthro::runner::stages::StandardPipeline;
use arthro::runner::{self, Pipeline, PlannedStage, Product, RunOptions, StageError, StagePlan};
use arthro::study::{Case, check_source};
use std::path::Path;

struct SyntheticKnee;

/// Pressure (Pa) of the synthetic contact at `(x, y)` (m) of a recipe: one
/// elliptical Hertz patch per compartment, moving posteriorly and growing
/// with flexion; a hole (no pressure) in the medial patch for a defect, a
/// stiffer spot there for a pin.
fn pressure(r: &KneeRecipe, x: f64, y: f64) -> f64 {
    let k = 1.0 + r.flexion_deg / 60.0;
    let mut p = 0.0;
    for (pl, p0) in [
        (&r.knee.medial_plateau, 2.6e6),
        (&r.knee.lateral_plateau, 1.9e6),
    ] {
        let (cx, cy) = (
            pl.centre_x * 1e-3,
            (pl.centre_y - 0.1 * r.flexion_deg) * 1e-3,
        );
        let (a, b) = (0.45 * pl.semi_ml * 1e-3, 0.45 * pl.semi_ap * 1e-3);
        let q = ((x - cx) / a).powi(2) + ((y - cy) / b).powi(2);
        if q < 1.0 {
            p += p0 * k * (1.0 - q).sqrt();
        }
    }
    if let Some(h) = r.holes.first() {
        let m = &r.knee.medial_plateau;
        let d = (x - m.centre_x * 1e-3).hypot(y - (m.centre_y - 0.1 * r.flexion_deg) * 1e-3);
        if d < 0.5 * h.diameter * 1e-3 {
            p *= match h.fill {
                arthro::geometry::knee::Fill::Empty => 0.0,
                arthro::geometry::knee::Fill::Pin { .. } => 1.3,
                _ => 0.95,
            };
        }
    }
    p
}

/// The tibial surface of both compartments (elliptical patches of
/// 1 mm quads, m) with the synthetic pressure.
fn field(r: &KneeRecipe) -> PressureField {
    let mut vertices = Vec::new();
    let mut values = Vec::new();
    let mut quads = Vec::new();
    for pl in [&r.knee.medial_plateau, &r.knee.lateral_plateau] {
        let (nx, ny) = (
            (2.0 * pl.semi_ml).ceil() as usize,
            (2.0 * pl.semi_ap).ceil() as usize,
        );
        let base = vertices.len();
        for i in 0..=ny {
            for j in 0..=nx {
                let x = (pl.centre_x - pl.semi_ml + 2.0 * pl.semi_ml * j as f64 / nx as f64) * 1e-3;
                let y = (pl.centre_y - pl.semi_ap + 2.0 * pl.semi_ap * i as f64 / ny as f64) * 1e-3;
                vertices.push([x, y]);
                values.push(pressure(r, x, y));
            }
        }
        for i in 0..ny {
            for j in 0..nx {
                let a = base + i * (nx + 1) + j;
                let q = [a, a + 1, a + nx + 2, a + nx + 1];
                let c = q.iter().fold([0.0; 2], |s, &v| {
                    [s[0] + 0.25 * vertices[v][0], s[1] + 0.25 * vertices[v][1]]
                });
                let e = ((c[0] * 1e3 - pl.centre_x) / pl.semi_ml).powi(2)
                    + ((c[1] * 1e3 - pl.centre_y) / pl.semi_ap).powi(2);
                if e < 1.0 {
                    quads.push(q);
                }
            }
        }
    }
    PressureField::from_quads(vertices, values, &quads).unwrap()
}

impl Pipeline for SyntheticKnee {
    fn plan(&self, case: &Case) -> Vec<StagePlan> {
        StandardPipeline.plan(case)
    }

    fn compute(
        &self,
        stage: &PlannedStage,
        upstream: Option<&[u8]>,
        _progress: &runner::Progress<'_>,
    ) -> Result<Product, StageError> {
        // the synthetic solve below measures too: its measure stage passes
        // the film on
        if stage.stage == Stage::Measure {
            return Ok(Product {
                summary: serde_json::json!({"synthetic": true}),
                metrics: arthro::measure::Metrics::new(),
                payload: upstream.unwrap_or_default().to_vec(),
            });
        }
        let r: KneeRecipe = serde_json::from_value(stage.params.clone()).unwrap();
        let pin = r
            .holes
            .first()
            .is_some_and(|h| matches!(h.fill, arthro::geometry::knee::Fill::Pin { .. }));
        if (r.flexion_deg - 30.0).abs() < 1e-9 && pin {
            return Err(StageError {
                stage: Stage::Solve.name().into(),
                message: "did not converge (synthetic)".into(),
            });
        }
        let f = field(&r);
        let mut spec = default_sensor(&r.knee);
        spec.threshold = 0.1e6;
        let map = sensor::sense(&spec, &f).unwrap();
        let xm = knee::midline_x(&r);
        let mut m = arthro::measure::Metrics::new();
        for (name, normal) in [("medial", -1.0), ("lateral", 1.0)] {
            let mask = Mask::HalfPlane {
                point: [xm, 0.0],
                normal: [normal, 0.0],
            };
            m.insert(
                format!("sensor_contact_area_{name}"),
                map.measures_in(&mask).contact_area,
            );
            // FE area: triangles whose mean pressure exceeds the threshold
            let area: f64 = f
                .triangles
                .iter()
                .filter(|t| {
                    let cx = t.iter().map(|&i| f.vertices[i][0]).sum::<f64>() / 3.0;
                    let p = t.iter().map(|&i| f.values[i]).sum::<f64>() / 3.0;
                    (cx - xm) * normal >= 0.0 && p > 0.1e6
                })
                .map(|t| {
                    let [a, b, c] = t.map(|i| f.vertices[i]);
                    0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs()
                })
                .sum();
            m.insert(format!("contact_area_{name}"), area);
        }
        Ok(Product {
            summary: serde_json::json!({"synthetic": true}),
            metrics: m,
            payload: serde_json::to_vec(&serde_json::json!({
                "tibial_pressure_field": f,
                "sensor_spec": spec,
                "sensor_map": map,
            }))
            .unwrap(),
        })
    }
}

#[test]
fn knee_outputs_from_the_cache() {
    let src = std::fs::read_to_string("studies/day2024_knee.study").unwrap();
    let study = check_source(&src).unwrap();
    let cache_dir = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        jobs: 2,
        only: None,
        quiet: true,
        cache_dir: cache_dir.path().to_path_buf(),
    };
    let report = runner::run(&study, &SyntheticKnee, &opts).unwrap();
    let cases = knee::knee_cases(&report);
    assert_eq!(cases.len(), 12);
    assert_eq!(cases[0].case, "intact/flex0");
    let unsolved: Vec<&str> = cases
        .iter()
        .filter(|c| c.payload.is_none())
        .map(|c| c.case.as_str())
        .collect();
    assert_eq!(unsolved, ["pin/flex30"]);
    let flex30 = cases.iter().find(|c| c.case == "graft/flex30").unwrap();
    assert!((flex30.flexion_deg - 30.0).abs() < 1e-9);
    let xm = flex30.midline_x.unwrap();
    let map = &flex30.payload.as_ref().unwrap().sensor_map;
    // the midline lies between the two loaded compartments of the film
    let (mut left, mut right) = (0usize, 0usize);
    for r in 0..map.rows {
        for c in 0..map.cols {
            if map.get(r, c).unwrap() > 0.0 {
                if map.sensel_centre(r, c)[0] < xm {
                    left += 1;
                } else {
                    right += 1;
                }
            }
        }
    }
    assert!(
        left > 50 && right > 50,
        "{left} medial, {right} lateral sensels"
    );

    // figures: a rerun from the cache draws byte-identical pictures
    let out = tempfile::tempdir().unwrap();
    let draw = |cases: &[knee::KneeCase], tag: &str| {
        let maps = out.path().join(format!("{tag}-knee-maps.png"));
        let areas = out.path().join(format!("{tag}-knee-areas.png"));
        figures::render_maps(&knee::knee_maps(&study.name, cases), &maps).unwrap();
        figures::render_bars(&knee::knee_area_bars(&study.name, cases), &areas).unwrap();
        (std::fs::read(maps).unwrap(), std::fs::read(areas).unwrap())
    };
    let first = draw(&cases, "a");
    let again = runner::run(&study, &SyntheticKnee, &opts).unwrap();
    assert!(
        again
            .cases
            .iter()
            .filter(|c| c.case.name != "pin/flex30")
            .all(|c| c.stages.iter().all(|s| s.status == runner::Status::Hit))
    );
    let cases2 = knee::knee_cases(&again);
    assert_eq!(cases2, cases);
    assert_eq!(draw(&cases2, "b"), first);
    let chart = knee::knee_area_bars(&study.name, &cases);
    assert_eq!(chart.values[0][11], None, "pin/flex30 is n/c");
    let film_medial = chart.values[1][0].unwrap();
    assert!(
        film_medial > 50.0 && film_medial < 2000.0,
        "{film_medial} mm²"
    );

    // ParaView: one file per solved case and the collection
    let stem = out.path().join("run");
    let files = paraview::write_pressure_vtus(&stem, &[], &cases).unwrap();
    assert_eq!(files.len(), 12);
    let pvd = std::fs::read_to_string(files.last().unwrap()).unwrap();
    assert_eq!(pvd.matches("<DataSet ").count(), 11);
    assert!(!pvd.contains("pin/flex30"));

    // Foxglove: one grid per solved case, with the film's shape
    for c in cases.iter().filter(|c| c.payload.is_some()) {
        let m = &c.payload.as_ref().unwrap().sensor_map;
        let g = foxglove::sensor_grid("tibia", m);
        assert_eq!(g["column_count"], m.cols);
        assert_eq!(
            g["data"].as_str().unwrap().len(),
            (m.rows * m.cols * 4).div_ceil(3) * 4
        );
    }

    if let Ok(dir) = std::env::var("ARTHRO_FIGURE_DIR") {
        let dir = Path::new(&dir);
        // a one-case run (`--only intact/flex0`) gives a narrow figure
        figures::render_maps(
            &knee::knee_maps(&study.name, &cases[..1]),
            &dir.join("one-knee-maps.png"),
        )
        .unwrap();
        std::fs::write(dir.join("study-knee-maps.png"), &first.0).unwrap();
        std::fs::write(dir.join("study-knee-areas.png"), &first.1).unwrap();
    }
}
