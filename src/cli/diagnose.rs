//! `arthro diagnose`, `blindtest` and `synthesize`: the sim-to-real
//! diagnosis commands over a study's knee cases.

use super::*;

pub(super) fn knee_cases(
    s: &Study,
) -> Result<Vec<(String, crate::runner::knee::KneeRecipe)>, String> {
    diagnosis::knee_cases_of_study(s).map_err(|e| format!("error: {e}"))
}

pub(super) fn diagnose(
    file: &Path,
    measured: &Path,
    json: Option<&Path>,
    png: Option<&Path>,
    only: Vec<String>,
    runs_dir: &Path,
    forward: &ForwardArgs,
) -> Result<ExitCode, String> {
    let started = now_unix();
    let (source, s) = load(file)?;
    // the study's `sensor { frame = N }` picks the frame of exports whose
    // entry names none
    let frame = s
        .sensor
        .as_ref()
        .and_then(|e| study::typed::Sensor::build(e, &s.pads).ok())
        .and_then(|f| f.frame);
    let data = diagnosis::measured::read_measured_at(measured, frame).map_err(|e| e.to_string())?;
    let dea = crate::dea::knee::KneeDeaOptions::default();
    let subsamples = 6;
    let kind = forward.kind(&s)?;
    let model: Box<dyn diagnosis::forward::ForwardModel> = match kind {
        Forward::Dea => {
            let mut kc = knee_cases(&s)?;
            if let Some(g) = &forward.study_cases {
                let sel = runner::select_cases(&s, Some(g)).map_err(|e| format!("error: {e}"))?;
                kc.retain(|(n, _)| sel.iter().any(|c| c.name == *n));
            }
            Box::new(
                diagnosis::forward::KneeDeaForward::new(kc, dea, subsamples)
                    .map_err(|e| format!("error: {e}"))?,
            )
        }
        Forward::Fe => Box::new(forward.fe_model(&s)?.0),
    };
    let model = model.as_ref();
    // a study's own candidates re-model the study with the DEA: with the
    // FE forward model only the library's effects apply
    let candidates = match kind {
        Forward::Dea => diagnosis::candidates_of_study(&s, dea, subsamples),
        Forward::Fe => diagnosis::effects::library(),
    };
    for n in &only {
        if !candidates.iter().any(|c| c.name() == n) {
            let names = candidates.iter().map(|c| c.name());
            let hint = crate::language::diagnostic::did_you_mean(n, names).unwrap_or_default();
            return Err(format!(
                "error: unknown effect `{n}` (not in the library nor a `candidate` of the study) {hint}"
            ));
        }
    }
    let opts = diagnosis::DiagnosisOptions {
        only,
        ..match kind {
            Forward::Dea => Default::default(),
            Forward::Fe => diagnosis::DiagnosisOptions::model_form(),
        }
    };
    let d = diagnosis::diagnose_with(model, &data, &candidates, &opts)
        .map_err(|e| format!("error: {e}"))?;
    print!("{}", d.to_text());
    if let Some(j) = json {
        let text = serde_json::to_string_pretty(&d).map_err(|e| format!("error: {e}"))?;
        std::fs::write(j, text).map_err(|e| format!("error: cannot write {}: {e}", j.display()))?;
    }
    if let Some(dir) = png {
        diagnosis::write_maps(&d, &data, model, &candidates, dir)
            .map_err(|e| format!("error: {e}"))?;
    }
    let log = record::RunId::reserve(&runs_dir.join(&s.name), started, "-diagnosis.mcap")
        .map_err(|e| format!("error: could not take a run id: {e}"))?;
    let mut body = serde_json::to_value(&d).map_err(|e| format!("error: {e}"))?;
    if let Some(o) = body.as_object_mut() {
        o.insert("study".into(), s.name.clone().into());
        o.insert("measured".into(), measured.display().to_string().into());
        o.insert("forward".into(), kind.name().into());
    }
    let messages = vec![
        (
            "/study/source".to_string(),
            serde_json::json!({"file": file.to_string_lossy(), "study": s.name, "source": source, "arthro_version": env!("CARGO_PKG_VERSION")}),
        ),
        ("/diagnosis".to_string(), body),
    ];
    let log = log
        .write_log(&messages)
        .map_err(|e| format!("error: could not write the diagnosis log: {e}"))?;
    println!("diagnosis log: {}", log.display());
    Ok(ExitCode::SUCCESS)
}

#[allow(clippy::too_many_arguments)]
pub(super) fn blindtest(
    file: &Path,
    cases: usize,
    seed: u64,
    dir: &Path,
    json: Option<&Path>,
    forward: &ForwardArgs,
    truth: Option<&Path>,
    planted: &[String],
) -> Result<ExitCode, String> {
    use crate::diagnosis;
    let (_, s) = load(file)?;
    let started = std::time::Instant::now();
    let report = match forward.kind(&s)? {
        Forward::Dea => {
            if truth.is_some() || !planted.is_empty() {
                return Err(
                    "error: --truth and --planted need the FE forward model (--forward fe)".into(),
                );
            }
            let kc = knee_cases(&s)?;
            let model = diagnosis::forward::KneeDeaForward::new(
                kc.clone(),
                crate::dea::knee::KneeDeaOptions::default(),
                6,
            )
            .map_err(|e| format!("error: {e}"))?;
            let opts = diagnosis::blindtest::BlindOptions {
                cases,
                seed,
                ..Default::default()
            };
            diagnosis::blindtest::blindtest(&kc, &model, dir, &opts, &|m| eprintln!("{m}"))
                .map_err(|e| format!("error: {e}"))?
        }
        Forward::Fe => {
            let Some(truth) = truth else {
                return Err("error: an FE blind test needs --truth STUDY: the same cases solved by another model than the forward model".into());
            };
            let (model, _) = forward.fe_model(&s)?;
            let fields_of =
                |path: &Path| -> Result<Vec<crate::measure::sensor::PressureField>, String> {
                    let (_, t) = load(path)?;
                    let (c, cost) = diagnosis::solved_knee_cases(
                        &t,
                        forward.study_cases.as_deref(),
                        &StandardPipeline,
                        &forward.run_options(),
                    )
                    .map_err(|e| format!("error: {}: {e}", path.display()))?;
                    eprintln!(
                        "truth {}: {} cases, {} solved, {} from the cache ({:.1} s)",
                        path.display(),
                        cost.cases,
                        cost.computed,
                        cost.cached,
                        cost.seconds
                    );
                    let names: Vec<&String> = c.iter().map(|c| &c.name).collect();
                    if names
                        .iter()
                        .copied()
                        .ne(diagnosis::forward::ForwardModel::case_names(&model).iter())
                    {
                        return Err(format!(
                            "error: {}: its cases are not the forward model's",
                            path.display()
                        ));
                    }
                    Ok(c.into_iter().map(|c| c.field).collect())
                };
            let nominal = fields_of(truth)?;
            let mut plants = Vec::new();
            for p in planted {
                let (spec, path) = p.split_once(':').ok_or_else(|| {
                    format!("error: --planted `{p}`: expected EFFECT=V[,V]:STUDY")
                })?;
                let (name, values) = spec.split_once('=').ok_or_else(|| {
                    format!("error: --planted `{p}`: expected EFFECT=V[,V]:STUDY")
                })?;
                let e = diagnosis::effects::effect(name)
                    .ok_or_else(|| format!("error: --planted: unknown effect `{name}`"))?;
                let values: Vec<f64> = values
                    .split(',')
                    .map(|v| v.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|e| format!("error: --planted `{p}`: {e}"))?;
                if values.len() != e.params.len() {
                    return Err(format!(
                        "error: --planted `{p}`: `{name}` takes {} value(s)",
                        e.params.len()
                    ));
                }
                plants.push((name.to_string(), values, fields_of(Path::new(path))?));
            }
            let t = diagnosis::blindtest::FeTruth {
                names: diagnosis::forward::ForwardModel::case_names(&model).to_vec(),
                nominal,
                planted: plants,
            };
            let opts = diagnosis::blindtest::FeBlindOptions {
                cases,
                seed,
                ..Default::default()
            };
            diagnosis::blindtest::blindtest_fe(&model, &t, dir, &opts, &|m| eprintln!("{m}"))
                .map_err(|e| format!("error: {e}"))?
        }
    };
    print!("{}", report.to_text());
    println!("wall time {:.1} s", started.elapsed().as_secs_f64());
    if let Some(j) = json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| format!("error: {e}"))?;
        std::fs::write(j, text).map_err(|e| format!("error: cannot write {}: {e}", j.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}

pub(super) fn synthesize(
    file: &Path,
    effect: &str,
    params: Vec<f64>,
    noise: &[f64],
    seed: u64,
    out: &Path,
) -> Result<ExitCode, String> {
    use crate::diagnosis::blindtest::{Truth, synthesize};
    use crate::diagnosis::effects;
    let (_, s) = load(file)?;
    let truth = match effect {
        "none" => Truth::Null,
        "modulus_gradient_ap" | "surface_wave" => Truth::OutOfLibrary {
            effect: effect.into(),
            value: *params
                .first()
                .ok_or_else(|| format!("error: `{effect}` needs one value in --params"))?,
        },
        name => {
            let e = effects::effect(name).ok_or_else(|| {
                let hint = crate::language::diagnostic::did_you_mean(
                    name,
                    effects::LIBRARY.iter().map(|e| e.name),
                )
                .unwrap_or_default();
                format!("error: unknown effect `{name}` {hint}")
            })?;
            if params.len() != e.params.len() {
                return Err(format!(
                    "error: `{name}` takes {} value(s) in --params ({})",
                    e.params.len(),
                    e.params
                        .iter()
                        .map(|p| format!("{} {}", p.name, p.unit))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
            for (p, v) in e.params.iter().zip(&params) {
                if !(v.is_finite() && *v >= p.lo && *v <= p.hi) {
                    return Err(format!(
                        "error: `{name}` {} = {v} is outside [{}, {}] {}",
                        p.name, p.lo, p.hi, p.unit
                    ));
                }
            }
            Truth::Library {
                effect: name.into(),
                params,
            }
        }
    };
    let (rel, abs) = match noise {
        [r, a] if r.is_finite() && a.is_finite() && *r >= 0.0 && *a >= 0.0 => (*r, a * 1e6),
        _ => return Err("error: --noise takes two values ≥ 0: relative, absolute (MPa)".into()),
    };
    let m = synthesize(&knee_cases(&s)?, &truth, (rel, abs, seed), 0.2)
        .map_err(|e| format!("error: {e}"))?;
    std::fs::write(out, m.to_json())
        .map_err(|e| format!("error: cannot write {}: {e}", out.display()))?;
    println!("wrote {} ({} cases)", out.display(), m.cases.len());
    Ok(ExitCode::SUCCESS)
}
