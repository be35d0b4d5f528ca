//! The command-line interface: argument parsing and the commands, each a thin
//! layer over the library that renders its errors once.

mod diagnose;
mod inspect;
mod run;
use diagnose::*;
use inspect::*;
use run::*;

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
