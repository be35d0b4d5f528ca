//! The command-line interface: argument parsing and the commands, each a thin
//! layer over the library that renders its errors once.

use crate::claims;
use crate::diagnosis;
use crate::language::diagnostic::render_all;
use crate::measure;
use crate::record::{self, RunContext};
use crate::report;
use crate::runner::{
    self, RunOptions,
    cache::{Cache, FileKind},
    stages::StandardPipeline,
};
use crate::study::typed::Forward;
use crate::study::{self, Study};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// arthro: reproducible finite-element studies of cartilage contact.
#[derive(Debug, Parser)]
#[command(name = "arthro", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check study files and report every mistake with line and column.
    Check {
        /// Study files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Run a study: expand cases, compute what the cache lacks, report, record.
    Run {
        /// The study file.
        file: PathBuf,
        #[command(flatten)]
        run: RunArgs,
        /// Folder for run logs (a `<study>/` folder is made inside).
        #[arg(long, default_value = "runs")]
        runs_dir: PathBuf,
        /// Print the metrics table in one piece, however wide (by default
        /// it is split to fit 100 columns).
        #[arg(long)]
        wide: bool,
        #[command(flatten)]
        executor: ExecutorArgs,
    },
    /// Compute one stage of a study against a shared cache: the work of
    /// one Slurm array task (`run --executor slurm` submits these).
    #[command(hide = true)]
    SlurmTask {
        /// The study file.
        file: PathBuf,
        /// The shared cache.
        #[arg(long)]
        cache_dir: PathBuf,
        /// The level's task file (one `stage key` line per task).
        #[arg(long)]
        tasks: PathBuf,
        /// The task's line (`$SLURM_ARRAY_TASK_ID`).
        #[arg(long)]
        index: usize,
        /// The run's `--only`, so the task plans the same cases.
        #[arg(long)]
        only: Option<String>,
    },
    /// Print the summary and metrics table of a run log (read as far as
    /// it is intact).
    Show {
        /// An `.mcap` file written by `arthro run`.
        file: PathBuf,
        /// Print the metrics table in one piece, however wide.
        #[arg(long)]
        wide: bool,
        /// Print the summary as JSON (metrics in SI units), for machines.
        #[arg(long)]
        json: bool,
    },
    /// Inspect or clean the cache.
    Cache {
        /// ls, gc or clear.
        #[command(subcommand)]
        action: CacheAction,
        /// The cache folder.
        #[arg(long, default_value = ".arthro/cache", global = true)]
        cache_dir: PathBuf,
    },
    /// Export the models of a study's cases for other tools.
    Export {
        /// The study file.
        file: PathBuf,
        /// Write one VTU file per case mesh into this folder (ParaView).
        #[arg(long)]
        vtu: Option<PathBuf>,
        /// Write one CalculiX/Abaqus `.inp` deck per solvable case into this folder.
        #[arg(long)]
        inp: Option<PathBuf>,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Diagnose the gap between a knee study's model (knee DEA) and
    /// measurements: where, which effect, how far.
    Diagnose {
        /// The study file (synthetic_knee cases).
        file: PathBuf,
        /// Measurements: JSON data set or CSV of scalars (see `diagnosis::measured`).
        #[arg(long)]
        measured: PathBuf,
        /// Also write the diagnosis as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Write PNG maps (measured, model, |residual|) into this folder.
        #[arg(long)]
        png: Option<PathBuf>,
        /// Restrict the candidate library (comma-separated effect names).
        #[arg(long, value_delimiter = ',')]
        only: Vec<String>,
        /// Folder for the diagnosis log (`<study>/<stamp>-diagnosis.mcap`
        /// with the `/diagnosis` channel).
        #[arg(long, default_value = "runs")]
        runs_dir: PathBuf,
        #[command(flatten)]
        forward: ForwardArgs,
    },
    /// Write synthetic measurements of a knee study with one planted effect
    /// (the blind test's truth generator), e.g. to try `diagnose`.
    Synthesize {
        /// The study file (synthetic_knee cases).
        file: PathBuf,
        /// The planted effect (a library name, `modulus_gradient_ap`,
        /// `surface_wave`, or `none`).
        #[arg(long, default_value = "none")]
        effect: String,
        /// Its parameter values in display units (comma-separated).
        #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
        params: Vec<f64>,
        /// Relative and absolute (MPa) sensel noise.
        #[arg(long, value_delimiter = ',', default_values_t = [0.03, 0.01])]
        noise: Vec<f64>,
        /// Noise seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output JSON data set.
        #[arg(long)]
        out: PathBuf,
    },
    /// Blind test of the diagnosis on synthetic measurements with hidden effects.
    Blindtest {
        /// The study file (synthetic_knee cases).
        file: PathBuf,
        /// Number of blind cases.
        #[arg(long, default_value_t = 30)]
        cases: usize,
        /// Seed of the truth generator.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Folder for the measurement files and the revealed truth.
        #[arg(long, default_value = "blindtest")]
        dir: PathBuf,
        /// Also write the scored report as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        #[command(flatten)]
        forward: ForwardArgs,
        /// FE forward model: the truth study (the same cases solved by
        /// another model: other mesh, material law, bone modulus).
        #[arg(long)]
        truth: Option<PathBuf>,
        /// FE forward model: a truth study planting a library effect on
        /// the truth, `EFFECT=V[,V]:STUDY` (repeat for several).
        #[arg(long)]
        planted: Vec<String>,
    },
}

/// The forward-model options of `diagnose` and `blindtest`.
#[derive(Debug, clap::Args)]
pub struct ForwardArgs {
    /// Forward model, `fe` or `dea` (default: the study's `diagnosis {
    /// forward }`, by default `fe` for a study whose solver is FE, else `dea`).
    #[arg(long)]
    pub forward: Option<Forward>,
    /// Only the study's cases whose name matches this glob.
    #[arg(long)]
    pub study_cases: Option<String>,
    /// Worker threads of the FE solves (default: all cores).
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// The cache folder of the FE solves.
    #[arg(long, default_value = ".arthro/cache")]
    pub cache_dir: PathBuf,
}

impl ForwardArgs {
    fn kind(&self, s: &Study) -> Result<Forward, String> {
        diagnosis::forward_of_study(s, self.forward).map_err(|e| format!("error: {e}"))
    }

    fn run_options(&self) -> RunOptions {
        RunOptions {
            jobs: self
                .jobs
                .unwrap_or_else(|| RunOptions::default().jobs)
                .max(1),
            only: self.study_cases.clone(),
            quiet: true,
            cache_dir: self.cache_dir.clone(),
        }
    }

    /// The FE forward model of `s` (solved through the runner's cache).
    fn fe_model(
        &self,
        s: &Study,
    ) -> Result<(diagnosis::forward::KneeFeForward, diagnosis::SolveCost), String> {
        let (cases, cost) = diagnosis::solved_knee_cases(
            s,
            self.study_cases.as_deref(),
            &StandardPipeline,
            &self.run_options(),
        )
        .map_err(|e| format!("error: {e}"))?;
        let model = diagnosis::forward::KneeFeForward::new(
            cases,
            crate::dea::knee::KneeDeaOptions::default(),
            6,
        )
        .map_err(|e| format!("error: {e}"))?;
        eprintln!(
            "FE forward model: {} cases, {} solved, {} from the cache ({:.1} s)",
            cost.cases, cost.computed, cost.cached, cost.seconds
        );
        Ok((model, cost))
    }
}

/// Where a run computes its stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExecutorKind {
    /// This machine's threads (`--jobs`).
    Local,
    /// Slurm job arrays on a cluster sharing the cache folder.
    Slurm,
}

/// `run`'s executor options.
#[derive(Debug, clap::Args)]
pub struct ExecutorArgs {
    /// Where stages missing from the cache are computed.
    #[arg(long, value_enum, default_value = "local")]
    pub executor: ExecutorKind,
    /// Slurm partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// Slurm account.
    #[arg(long)]
    pub account: Option<String>,
    /// Slurm time limit: `1:00:00` for every stage, or per stage kind,
    /// `mesh=10:00,solve=4:00:00`.
    #[arg(long)]
    pub time: Option<String>,
    /// Slurm memory: `4G`, or per stage kind, `solve=16G`.
    #[arg(long)]
    pub mem: Option<String>,
    /// A further `sbatch` argument (repeat for several), e.g. `--sbatch=--qos=short`.
    #[arg(long = "sbatch", allow_hyphen_values = true)]
    pub sbatch: Vec<String>,
}

impl ExecutorArgs {
    /// The first Slurm option given, if any (they need `--executor slurm`).
    fn slurm_option(&self) -> Option<&'static str> {
        [
            ("--partition", self.partition.is_some()),
            ("--account", self.account.is_some()),
            ("--time", self.time.is_some()),
            ("--mem", self.mem.is_some()),
            ("--sbatch", !self.sbatch.is_empty()),
        ]
        .into_iter()
        .find_map(|(o, given)| given.then_some(o))
    }
}

/// Options shared by commands that run stages.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Worker threads (default: all cores).
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// Only cases whose name matches this glob, e.g. `sphere/*`.
    #[arg(long)]
    pub only: Option<String>,
    /// No progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// The cache folder.
    #[arg(long, default_value = ".arthro/cache")]
    pub cache_dir: PathBuf,
}

impl RunArgs {
    fn options(&self) -> RunOptions {
        RunOptions {
            jobs: self
                .jobs
                .unwrap_or_else(|| RunOptions::default().jobs)
                .max(1),
            only: self.only.clone(),
            quiet: self.quiet,
            cache_dir: self.cache_dir.clone(),
        }
    }
}

/// Cache subcommands.
#[derive(Debug, Subcommand)]
pub enum CacheAction {
    /// List entries by stage with sizes.
    Ls,
    /// Remove corrupt entries, entries made by other code versions, and
    /// what runs that died left: claims, partial files, unfinished logs
    /// and their outputs in the runs folder.
    Gc {
        /// The runs folder to clean too.
        #[arg(long, default_value = "runs")]
        runs_dir: PathBuf,
    },
    /// Remove the whole cache.
    Clear,
}

/// Entry point: parse arguments and run the command.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(message) => {
            eprintln!("{message}");
            ExitCode::from(2)
        }
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode, String> {
    match cli.command {
        Command::Check { files } => check(&files),
        Command::Run {
            file,
            run,
            runs_dir,
            wide,
            executor,
        } => run_study(&file, &run, &runs_dir, wide, &executor),
        Command::SlurmTask {
            file,
            cache_dir,
            tasks,
            index,
            only,
        } => slurm_task(&file, &cache_dir, &tasks, index, only),
        Command::Show { file, wide, json } => show(&file, wide, json),
        Command::Cache { action, cache_dir } => cache(action, &cache_dir),
        Command::Export {
            file,
            vtu,
            inp,
            run,
        } => export(&file, vtu.as_deref(), inp.as_deref(), &run),
        Command::Diagnose {
            file,
            measured,
            json,
            png,
            only,
            runs_dir,
            forward,
        } => diagnose(
            &file,
            &measured,
            json.as_deref(),
            png.as_deref(),
            only,
            &runs_dir,
            &forward,
        ),
        Command::Synthesize {
            file,
            effect,
            params,
            noise,
            seed,
            out,
        } => synthesize(&file, &effect, params, &noise, seed, &out),
        Command::Blindtest {
            file,
            cases,
            seed,
            dir,
            json,
            forward,
            truth,
            planted,
        } => blindtest(
            &file,
            cases,
            seed,
            &dir,
            json.as_deref(),
            &forward,
            truth.as_deref(),
            &planted,
        ),
    }
}

/// Read and check a study, rendering diagnostics.
pub fn load(file: &Path) -> Result<(String, Study), String> {
    let source = std::fs::read_to_string(file)
        .map_err(|e| format!("error: cannot read {}: {e}", file.display()))?;
    match study::check_source(&source) {
        Ok(s) => Ok((source, s)),
        Err(diags) => Err(render_all(&diags, &file.display().to_string(), &source)),
    }
}

fn check(files: &[PathBuf]) -> Result<ExitCode, String> {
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
fn film_lines(s: &Study) -> Vec<String> {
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
fn diagnosis_line(s: &Study) -> String {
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

fn uses_dea(s: &Study) -> bool {
    matches!(
        study::typed::Solver::build(&s.solver),
        Ok(study::typed::Solver {
            method: study::typed::Method::Dea,
            ..
        })
    )
}

/// Requested outputs this version cannot produce, with the reason, per specimen kind.
fn unavailable_notes(s: &Study) -> Vec<String> {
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
fn requested_outputs(s: &Study) -> Vec<String> {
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

fn now_unix() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The width tables are fitted to: [`report::WIDTH`], or none with `--wide`.
fn width(wide: bool) -> Option<usize> {
    (!wide).then_some(report::WIDTH)
}

/// Submit the stages a run lacks to Slurm (see [`runner::slurm`]).
fn slurm_executor(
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
fn slurm_task(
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

fn run_study(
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

/// Print a report's lines: output on stdout, warnings on stderr.
fn print_lines(lines: &[report::outputs::Line]) {
    for l in lines {
        match l {
            report::outputs::Line::Out(t) => println!("{t}"),
            report::outputs::Line::Warn(t) => eprintln!("{t}"),
        }
    }
}

fn show(file: &Path, wide: bool, json: bool) -> Result<ExitCode, String> {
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
    }
    Ok(ExitCode::SUCCESS)
}

fn cache(action: CacheAction, dir: &Path) -> Result<ExitCode, String> {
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

fn export(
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

fn knee_cases(s: &Study) -> Result<Vec<(String, crate::runner::knee::KneeRecipe)>, String> {
    diagnosis::knee_cases_of_study(s).map_err(|e| format!("error: {e}"))
}

fn diagnose(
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
fn blindtest(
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

fn synthesize(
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
