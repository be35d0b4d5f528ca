//! `arthro run` and `arthro export`: a study's cases through the runner
//! (locally or on Slurm), with progress, claims, figures and exports.

use super::*;

pub(super) fn now_unix() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The width tables are fitted to: [`report::WIDTH`], or none with `--wide`.
pub(super) fn width(wide: bool) -> Option<usize> {
    (!wide).then_some(report::WIDTH)
}

/// Submit the stages a run lacks to Slurm (see [`runner::slurm`]).
pub(super) fn slurm_executor(
    file: &Path,
    s: &Study,
    opts: &RunOptions,
    ex: &ExecutorArgs,
) -> Result<runner::slurm::Slurm, String> {
    use runner::slurm::{Slurm, SlurmSettings, SlurmWork};
    let err = |e: runner::slurm::SlurmError| format!("error: {e}");
    let per_stage = |option, v: &Option<String>| {
        v.as_deref()
            .map(|v| SlurmSettings::per_stage(option, v))
            .transpose()
            .map(Option::unwrap_or_default)
            .map_err(err)
    };
    // the command line overrides the study's `executor` block
    let study = &s.executor;
    let settings = SlurmSettings {
        partition: ex.partition.clone().or_else(|| study.partition.clone()),
        account: ex.account.clone().or_else(|| study.account.clone()),
        time: per_stage("time", &ex.time.clone().or_else(|| study.time.clone()))?,
        mem: per_stage("mem", &ex.mem.clone().or_else(|| study.mem.clone()))?,
        extra: study.sbatch.iter().chain(&ex.sbatch).cloned().collect(),
    };
    let work = SlurmWork::new(file, opts).map_err(err)?;
    let slurm = Slurm::submit_missing(s, &StandardPipeline, opts, &work, &settings).map_err(err)?;
    if !opts.quiet {
        eprintln!(
            "slurm: {} stages in {} job arrays{}",
            slurm.task_count(),
            slurm.jobs().len(),
            if slurm.jobs().is_empty() {
                String::new()
            } else {
                format!(" ({})", slurm.jobs().join(", "))
            }
        );
    }
    Ok(slurm)
}

/// One Slurm array task: compute the stage on line `index` of `tasks`.
pub(super) fn slurm_task(
    file: &Path,
    cache_dir: &Path,
    tasks: &Path,
    index: usize,
    only: Option<String>,
) -> Result<ExitCode, String> {
    let (_, s) = load(file)?;
    let opts = RunOptions {
        jobs: 1,
        only,
        quiet: false,
        cache_dir: cache_dir.to_path_buf(),
    };
    let (stage, key, status) = runner::slurm::run_task(&s, &StandardPipeline, &opts, tasks, index)
        .map_err(|e| format!("error: {e}"))?;
    println!("{} {}: {status:?}", stage.name(), key.hex());
    Ok(ExitCode::SUCCESS)
}

pub(super) fn run_study(
    file: &Path,
    args: &RunArgs,
    runs_dir: &Path,
    wide: bool,
    ex: &ExecutorArgs,
) -> Result<ExitCode, String> {
    let (source, s) = load(file)?;
    let opts = args.options();
    let started = now_unix();
    let pipeline = StandardPipeline;
    let slurm = match ex.executor {
        ExecutorKind::Local => {
            if let Some(o) = ex.slurm_option() {
                return Err(format!(
                    "error: {o} is a Slurm option; add --executor slurm"
                ));
            }
            None
        }
        ExecutorKind::Slurm => Some(slurm_executor(file, &s, &opts, ex)?),
    };
    let report = runner::run_with(
        &s,
        &pipeline,
        &opts,
        slurm.as_ref().map(|x| x as &dyn runner::Executor),
    )
    .map_err(|e| format!("error: {e}"))?;
    for w in &report.warnings {
        eprintln!("{w}");
    }
    let verdicts = claims::evaluate(&s, &report.cases);
    let outputs = requested_outputs(&s);
    let rows: Vec<(String, measure::Metrics)> = report
        .cases
        .iter()
        .map(|c| (c.case.name.clone(), c.metrics()))
        .collect();
    println!("study `{}`: {} cases", s.name, report.cases.len());
    print!(
        "{}",
        report::metrics_table_fit(&rows, &outputs, width(wide))
    );
    let mut failed = false;
    for c in &report.cases {
        for st in &c.stages {
            if let runner::Status::Failed(m) = &st.status {
                failed = true;
                eprintln!("error: {} {} failed: {m}", c.case.name, st.stage.name());
            }
        }
    }
    for note in unavailable_notes(&s) {
        print!("{}", report::wrap(&format!("— {note}\n"), width(wide)));
    }
    if !verdicts.is_empty() {
        println!();
        print!(
            "{}",
            report::wrap(&report::claims_table(&verdicts), width(wide))
        );
        print!("{}", report::population::population_tables(&verdicts));
    }
    let counts = report.counts();
    let summary: Vec<String> = counts.iter().map(|(k, v)| format!("{v} {k}")).collect();
    println!("stages: {}  ({:.2} s)", summary.join(", "), report.seconds);

    let ctx = RunContext {
        study_file: file,
        source: &source,
        study_name: &s.name,
        jobs: opts.jobs,
    };
    let mut messages = record::run_messages(&ctx, &report, &verdicts, started);
    let run = record::RunId::reserve(&runs_dir.join(&s.name), started, ".mcap")
        .map_err(|e| format!("error: could not take a run id: {e}"))?;
    let path = run.log().to_path_buf();
    let quiet = opts.quiet;
    let progress = |line: &str| {
        if !quiet {
            eprintln!("{line}");
        }
    };
    let (calibrations, lines, ok) =
        diagnosis::calibrate::run_study_calibrations(file, &s, &pipeline, &opts, &path, &progress);
    messages.extend(calibrations);
    print_lines(&lines);
    failed |= !ok;
    let outputs = report::outputs::run_outputs(&s, &report, &path, opts.jobs)?;
    messages.extend(outputs.messages);
    print_lines(&outputs.lines);
    let path = run
        .write_log(&messages)
        .map_err(|e| format!("error: could not write the run log: {e}"))?;
    println!("run log: {}", path.display());
    Ok(if failed {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

pub(super) fn export(
    file: &Path,
    vtu: Option<&Path>,
    inp: Option<&Path>,
    args: &RunArgs,
) -> Result<ExitCode, String> {
    let (_, s) = load(file)?;
    if vtu.is_none() && inp.is_none() {
        return Err("error: say what to export: `--vtu DIR` and/or `--inp DIR`".into());
    }
    let opts = args.options();
    let mut written = Vec::new();
    if let Some(dir) = vtu {
        let (files, skipped) =
            runner::export::export_vtu(&s, &opts, dir).map_err(|e| format!("error: {e}"))?;
        written.extend(files);
        for (case, why) in skipped {
            eprintln!("skipped {case} (vtu): {why}");
        }
    }
    if let Some(dir) = inp {
        let (files, skipped) =
            runner::export::export_inp(&s, &opts, dir).map_err(|e| format!("error: {e}"))?;
        written.extend(files);
        for (case, why) in skipped {
            eprintln!("skipped {case}: {why}");
        }
    }
    for p in written {
        println!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}
