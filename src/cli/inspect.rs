//! `arthro check`, `show` and `cache`: reading a study or a run log and
//! printing what it holds, without solving anything.

use super::*;

pub(super) fn check(files: &[PathBuf]) -> Result<ExitCode, String> {
    let mut failed = false;
    for f in files {
        match load(f) {
            Ok((_, s)) => {
                println!(
                    "{}: ok — study `{}`, {} cases",
                    f.display(),
                    s.name,
                    s.case_count()
                );
                for note in unavailable_notes(&s) {
                    println!("  not computable: {note}");
                }
                for line in film_lines(&s) {
                    println!("  {line}");
                }
            }
            Err(text) => {
                // rendered diagnostics end with a newline; a read error does not
                if text.ends_with('\n') {
                    eprint!("{text}");
                } else {
                    eprintln!("{text}");
                }
                failed = true;
            }
        }
    }
    Ok(if failed {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// The pressure film of each knee specimen of `s`, one line per pad: its
/// grid, pitch, placement (origin = outer corner of sensel (0, 0), and
/// the pad's centre, in the plateau plane: x medio-lateral, y
/// antero-posterior), rotation and compartment, so the film can be
/// placed as the study assumes.
pub(super) fn film_lines(s: &Study) -> Vec<String> {
    let Ok(cases) = study::expand(s) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut seen = Vec::new();
    for c in &cases {
        if c.specimen.kind != "synthetic_knee" || seen.contains(&c.specimen.name) {
            continue;
        }
        seen.push(c.specimen.name.clone());
        let recipe = match crate::specimen::knee::knee_recipe(c) {
            Ok(r) => r,
            Err(e) => {
                out.push(format!("film of `{}`: {e}", c.specimen.name));
                continue;
            }
        };
        let film = crate::specimen::knee::KneeMeasureRecipe::of(&recipe).film();
        out.push(format!(
            "film of `{}` ({} pad{}; plateau plane, mm: x medio-lateral, y antero-posterior):",
            c.specimen.name,
            film.pads.len(),
            if film.pads.len() == 1 { "" } else { "s" }
        ));
        for p in &film.pads {
            let g = &p.grid;
            let (a, b) = (
                g.sensel_centre(0, 0),
                g.sensel_centre(g.rows - 1, g.cols - 1),
            );
            out.push(format!(
                "  pad `{}` ({}): {} × {} sensels at {:.3} mm, origin ({:.2}, {:.2}) mm (outer corner of sensel (0, 0)), centre ({:.2}, {:.2}) mm, rotation {:.2} deg",
                p.name,
                p.side.name(),
                g.rows,
                g.cols,
                g.pitch * 1e3,
                g.origin[0] * 1e3,
                g.origin[1] * 1e3,
                0.5 * (a[0] + b[0]) * 1e3,
                0.5 * (a[1] + b[1]) * 1e3,
                g.rotation.to_degrees()
            ));
        }
    }
    if !seen.is_empty() {
        out.push(diagnosis_line(s));
    }
    out
}

/// The forward model a diagnosis of `s` uses, and where that comes from.
pub(super) fn diagnosis_line(s: &Study) -> String {
    match diagnosis::forward_of_study(s, None) {
        Ok(f) if Forward::follows_solver(&s.diagnosis) => format!(
            "diagnosis: forward model {} (the study's solver method; `diagnosis {{ forward = fe | dea }}` or `--forward` choose)",
            f.name()
        ),
        Ok(f) => format!(
            "diagnosis: forward model {} (diagnosis {{ forward = {} }})",
            f.name(),
            f.name()
        ),
        Err(e) => format!("diagnosis: {e}"),
    }
}

pub(super) fn uses_dea(s: &Study) -> bool {
    matches!(
        study::typed::Solver::build(&s.solver),
        Ok(study::typed::Solver {
            method: study::typed::Method::Dea,
            ..
        })
    )
}

/// Requested outputs this version cannot produce, with the reason, per specimen kind.
pub(super) fn unavailable_notes(s: &Study) -> Vec<String> {
    let mut notes = Vec::new();
    let mut kinds: Vec<&str> = s.specimens.iter().map(|x| x.kind.as_str()).collect();
    kinds.dedup();
    for kind in kinds {
        let mut by_reason: Vec<(&str, Vec<String>)> = Vec::new();
        for o in requested_outputs(s) {
            if let Some(r) = measure::unavailable(&o, kind, uses_dea(s)) {
                match by_reason.iter_mut().find(|(x, _)| *x == r) {
                    Some((_, v)) => v.push(o),
                    None => by_reason.push((r, vec![o])),
                }
            }
        }
        for (r, names) in by_reason {
            notes.push(format!("{} ({kind}): {r}", names.join(", ")));
        }
    }
    notes
}

/// The outputs a study asks for, or every metric of the implemented stages.
pub(super) fn requested_outputs(s: &Study) -> Vec<String> {
    if s.outputs.is_empty() {
        measure::METRICS
            .iter()
            .filter(|m| {
                s.specimens
                    .iter()
                    .any(|x| measure::unavailable(m.name, &x.kind, uses_dea(s)).is_none())
            })
            .map(|m| m.name.to_string())
            .collect()
    } else {
        s.outputs.clone()
    }
}

/// Print a report's lines: output on stdout, warnings on stderr.
pub(super) fn print_lines(lines: &[report::outputs::Line]) {
    for l in lines {
        match l {
            report::outputs::Line::Out(t) => println!("{t}"),
            report::outputs::Line::Warn(t) => eprintln!("{t}"),
        }
    }
}

pub(super) fn show(file: &Path, wide: bool, json: bool) -> Result<ExitCode, String> {
    let (messages, truncated) = record::read_log(file).map_err(|e| format!("error: {e}"))?;
    if let Some(t) = &truncated {
        eprintln!("warning: {}: {t}", file.display());
    }
    let mut rows = Vec::new();
    let mut columns: Vec<String> = Vec::new();
    let mut claims_out = Vec::new();
    let mut source = serde_json::Value::Null;
    let mut timing = serde_json::Value::Null;
    for m in &messages {
        match m.topic.as_str() {
            "/study/source" => source = m.body.clone(),
            "/metrics" => {
                if let Ok(lm) = serde_json::from_value::<record::LoggedMetrics>(m.body.clone()) {
                    for k in lm.metrics.keys() {
                        if !columns.contains(k) {
                            columns.push(k.clone());
                        }
                    }
                    rows.push((lm.case, lm.metrics));
                }
            }
            "/claims" => {
                if let Ok(c) = serde_json::from_value::<claims::ClaimOutcome>(m.body.clone()) {
                    claims_out.push(c);
                }
            }
            "/run/timing" => timing = m.body.clone(),
            _ => {}
        }
    }
    if json {
        let text = |k: &str| source[k].clone();
        let doc = serde_json::json!({
            "log": file.to_string_lossy(),
            "study": text("study"),
            "file": text("file"),
            "arthro_version": text("arthro_version"),
            "run": timing,
            "cases": rows.iter().map(|(case, metrics)| serde_json::json!({"case": case, "metrics": metrics})).collect::<Vec<_>>(),
            "claims": claims_out,
            "units": "SI (m, N, Pa, m², radians)",
            "truncated": truncated.as_ref().map(|t| serde_json::json!({
                "intact_bytes": t.intact_bytes,
                "total_bytes": t.total_bytes,
                "messages": t.messages,
            })),
        });
        let text = serde_json::to_string_pretty(&doc).map_err(|e| format!("error: {e}"))?;
        println!("{text}");
        return Ok(ExitCode::SUCCESS);
    }
    let w = width(wide);
    if !source.is_null() {
        print!(
            "{}",
            report::wrap(
                &format!(
                    "study `{}` from {} (arthro {})\n",
                    source["study"].as_str().unwrap_or("?"),
                    source["file"].as_str().unwrap_or("?"),
                    source["arthro_version"].as_str().unwrap_or("?")
                ),
                w
            )
        );
    }
    if let Some(Ok(study)) = source["source"].as_str().map(study::check_source) {
        for line in film_lines(&study) {
            println!("{line}");
        }
    }
    if !timing.is_null() {
        let counts: Vec<String> = timing["counts"]
            .as_object()
            .map(|o| {
                o.iter()
                    .map(|(k, v)| format!("{} {k}", v.as_u64().unwrap_or(0)))
                    .collect()
            })
            .unwrap_or_default();
        println!(
            "run: {:.2} s on {} threads; stages: {}",
            timing["seconds"].as_f64().unwrap_or(0.0),
            timing["jobs"].as_u64().unwrap_or(0),
            counts.join(", ")
        );
    }
    let order: Vec<String> = measure::METRICS
        .iter()
        .map(|m| m.name.to_string())
        .filter(|n| columns.contains(n))
        .collect();
    print!("{}", report::metrics_table_fit(&rows, &order, w));
    if !claims_out.is_empty() {
        println!();
        print!("{}", report::wrap(&report::claims_table(&claims_out), w));
        print!("{}", report::population::population_tables(&claims_out));
    }
    Ok(ExitCode::SUCCESS)
}

pub(super) fn cache(action: CacheAction, dir: &Path) -> Result<ExitCode, String> {
    let cache = Cache::new(dir);
    match action {
        CacheAction::Ls => {
            let list = cache.list().map_err(|e| format!("error: {e}"))?;
            let mut by_stage: std::collections::BTreeMap<&str, (usize, u64)> = Default::default();
            let (mut claims, mut partial) = (0, 0);
            for l in &list {
                match l.kind {
                    FileKind::Entry(_) => {
                        let e = by_stage.entry(l.stage.as_str()).or_default();
                        e.0 += 1;
                        e.1 += l.bytes;
                    }
                    FileKind::Claim => claims += 1,
                    FileKind::Partial => partial += 1,
                    FileKind::Other => {}
                }
            }
            println!("cache {}", dir.display());
            for (stage, (n, bytes)) in &by_stage {
                println!(
                    "  {stage:10} {n:6} entries {:10.1} MiB",
                    *bytes as f64 / 1048576.0
                );
            }
            if by_stage.is_empty() {
                println!("  (empty)");
            }
            if claims + partial > 0 {
                println!("  {claims} stages being computed, {partial} files being written");
            }
        }
        CacheAction::Gc { runs_dir } => {
            let current = runner::stages::salts();
            let removed = cache
                .gc(&|stage, salt| {
                    current
                        .get(stage)
                        .is_some_and(|s| s.iter().any(|x| x == salt))
                })
                .map_err(|e| format!("error: {e}"))?;
            for r in &removed {
                println!("removing {}: {}", r.path.display(), r.reason);
            }
            let runs = record::gc_runs(&runs_dir).map_err(|e| format!("error: {e}"))?;
            for (path, reason) in &runs {
                println!("removing {}: {reason}", path.display());
            }
            println!(
                "gc: removed {} cache files, {} files of unfinished runs",
                removed.len(),
                runs.len()
            );
        }
        CacheAction::Clear => {
            cache.clear().map_err(|e| format!("error: {e}"))?;
            println!("cleared {}", dir.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
