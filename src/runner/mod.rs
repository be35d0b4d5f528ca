//! The runner: expands a study into cases, keys every stage of every case,
//! reuses what the cache holds, computes the rest in parallel and reports what
//! happened.
//!
//! Stages of all cases are gathered by key, so a geometry shared by three
//! load cases is computed once. Stages run level by level (all geometries,
//! then all meshes, ...), each level in parallel on a rayon pool of
//! `--jobs` threads. Every stage result is a pure function of its key, so the
//! outcome does not depend on scheduling.

pub mod cache;
pub mod export;
pub mod key;
pub mod knee;
pub mod slurm;
pub mod stages;

use crate::measure::{Metrics, Stage};
use crate::study::{Case, Study};
use cache::{Cache, Entry, EntryMeta, Lookup};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use key::{Key, KeyInputs, stage_key};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

mod source_hashes {
    include!(concat!(env!("OUT_DIR"), "/source_hashes.rs"));
}

/// The code-version salt of a stage: the crate version plus the hashes of the
/// source modules its result depends on (from `build.rs`), so any edit of
/// those modules, or of `Cargo.lock`, changes every key of the stage.
pub fn salt(modules: &[&str]) -> String {
    let mut h = blake3::Hasher::new();
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    for m in modules {
        let hash = source_hashes::SOURCE_HASHES
            .iter()
            .find(|(name, _)| name == m)
            .map_or("absent", |(_, h)| h);
        h.update(m.as_bytes());
        h.update(hash.as_bytes());
    }
    h.finalize().to_hex()[..16].to_string()
}

/// Whether the build hashed `module` (a path like `src/geometry` or
/// `src/runner/stages`).
pub fn module_is_hashed(module: &str) -> bool {
    source_hashes::SOURCE_HASHES
        .iter()
        .any(|(n, _)| *n == module)
}

#[cfg(test)]
mod salt_tests {
    #[test]
    fn every_stage_names_existing_source() {
        for list in super::stages::code_paths() {
            let list: &[&str] = list;
            for m in list {
                assert!(
                    super::module_is_hashed(m),
                    "stage salt names `{m}`, which build.rs did not hash"
                );
            }
        }
        assert_ne!(super::salt(&["src/geometry"]), super::salt(&["src/mesh"]));
    }
}

/// One stage of a case, ready to be keyed.
#[derive(Debug, Clone)]
pub struct PlannedStage {
    /// Which stage.
    pub stage: Stage,
    /// Its parameters, SI, as a JSON value (the key covers all of it).
    pub params: serde_json::Value,
    /// The version of its code.
    pub salt: String,
    /// Input files whose bytes the result depends on.
    pub files: Vec<PathBuf>,
}

/// A step of a case's chain.
#[derive(Debug, Clone)]
pub enum StagePlan {
    /// The stage can run.
    Run(PlannedStage),
    /// This version cannot compute the stage; the reason says why.
    NotComputable {
        /// Which stage.
        stage: Stage,
        /// Why.
        reason: String,
    },
}

pub use crate::stage::{Product, Progress, StageError};

/// Turns cases into stage chains and computes stages. The hip and knee
/// pipelines implement it; tests use small fakes.
pub trait Pipeline: Sync {
    /// The chain of stages of a case, upstream first.
    fn plan(&self, case: &Case) -> Vec<StagePlan>;
    /// Compute one stage from its parameters and the payload of the stage
    /// before it. `progress` takes short status lines (Newton iterations).
    fn compute(
        &self,
        stage: &PlannedStage,
        upstream: Option<&[u8]>,
        progress: &Progress<'_>,
    ) -> Result<Product, StageError>;

    /// Cross-case metrics of the finished cases (one map per case, same
    /// order), from the run's `products`; computed on every run (they are
    /// cheap next to a solve) and never cached themselves. The default has
    /// none.
    fn compare(&self, cases: &[CaseResult], _products: &Products) -> Vec<Metrics> {
        vec![Metrics::new(); cases.len()]
    }
}

/// How a stage's result was obtained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Read from the cache.
    Hit,
    /// Computed in this run (and cached).
    Computed,
    /// Computed because the cached entry was corrupt.
    Recomputed,
    /// The stage failed; nothing was cached.
    Failed(String),
    /// An upstream stage failed or was not computable.
    Skipped,
    /// This version cannot compute it.
    NotComputable(String),
}

impl Status {
    /// Did the stage produce a result?
    pub fn ok(&self) -> bool {
        matches!(self, Status::Hit | Status::Computed | Status::Recomputed)
    }
}

/// One stage of one case, as run.
#[derive(Debug, Clone, PartialEq)]
pub struct StageRecord {
    /// Which stage.
    pub stage: Stage,
    /// Its key (none when not computable).
    pub key: Option<Key>,
    /// The key of the stage before it.
    pub upstream: Option<Key>,
    /// Parameters it was keyed on.
    pub params: serde_json::Value,
    /// How the result was obtained.
    pub status: Status,
    /// Summary (empty when it has no result).
    pub summary: serde_json::Value,
    /// Metrics.
    pub metrics: Metrics,
    /// Wall time spent on it in this run, seconds (0 for a hit shared with another case).
    pub seconds: f64,
}

/// The outcome of one case.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// Its stages, upstream first.
    pub stages: Vec<StageRecord>,
    /// Cross-case metrics computed after every stage ran, from the cached
    /// results of several cases (e.g. a repair's film map against the
    /// intact joint's, [`Pipeline::compare`]); empty when none apply.
    pub derived: Metrics,
}

impl CaseResult {
    /// All metrics of all stages that produced a result.
    pub fn metrics(&self) -> Metrics {
        let mut m = Metrics::new();
        for s in &self.stages {
            m.extend(s.metrics.iter().map(|(k, v)| (k.clone(), *v)));
        }
        m.extend(self.derived.iter().map(|(k, v)| (k.clone(), *v)));
        m
    }

    /// The status of the stage that produces a metric, if the case has it.
    pub fn stage_status(&self, stage: Stage) -> Option<&Status> {
        self.stages
            .iter()
            .find(|s| s.stage == stage)
            .map(|s| &s.status)
    }
}

/// Options of a run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Worker threads (at least 1).
    pub jobs: usize,
    /// Only cases whose name matches this glob.
    pub only: Option<String>,
    /// No progress bar.
    pub quiet: bool,
    /// The cache folder.
    pub cache_dir: PathBuf,
}

/// Computes stages elsewhere (a cluster's jobs) against the shared cache;
/// [`run_with`] waits for them instead of computing on this machine.
pub trait Executor: Send + Sync {
    /// Wait until the stage `stage` with `key` has been computed and stored
    /// in the cache (its job ended), or say why it was not: the job's id,
    /// state and the tail of its log.
    fn wait_for(
        &self,
        stage: Stage,
        key: &Key,
        progress: &Progress<'_>,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>>;

    /// Whether this executor was given the stage to compute (the run then
    /// reports it computed, even when its job finished before the run
    /// looked). Stages it was not given are computed on this machine.
    fn submitted(&self, stage: Stage, key: &Key) -> bool;
}

/// Why [`compute_stage`] computed nothing.
#[derive(Debug, thiserror::Error)]
pub enum StageJobError {
    /// The study could not be planned.
    #[error(transparent)]
    Run(#[from] RunError),
    /// No case of the study has the stage (the study or the code changed
    /// since the work was described).
    #[error("the study has no {stage} stage with key {key}")]
    NotPlanned {
        /// The stage.
        stage: &'static str,
        /// Its key, hex.
        key: String,
    },
    /// The stage's upstream stage is not in the cache (its job failed).
    #[error("the upstream {stage} stage ({key}) has no entry in the cache")]
    UpstreamMissing {
        /// The upstream stage.
        stage: &'static str,
        /// Its key, hex.
        key: String,
    },
    /// The stage itself failed; nothing was stored.
    #[error("{stage} {key} failed: {message}")]
    Failed {
        /// The stage.
        stage: &'static str,
        /// Its key, hex.
        key: String,
        /// Why.
        message: String,
    },
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            only: None,
            quiet: true,
            cache_dir: PathBuf::from(".arthro/cache"),
        }
    }
}

/// The payloads of a run's mesh and solve stages that succeeded, by key:
/// read and checksummed once, by the run, for what is built from them
/// afterwards (cross-case metrics, reports, calibration).
pub type Products = BTreeMap<Key, std::sync::Arc<Vec<u8>>>;

/// Everything a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// Case results in case order.
    pub cases: Vec<CaseResult>,
    /// The payloads of the mesh and solve stages that succeeded, by key
    /// (read and checksummed once, by the run), for the reports.
    pub products: Products,
    /// Warnings (corrupt cache entries, cache write failures).
    pub warnings: Vec<String>,
    /// Total wall time, seconds.
    pub seconds: f64,
}

impl RunReport {
    /// The payload of the stage with `key`, if it ran or was read from the
    /// cache successfully in this run (meshes and solves).
    pub fn product(&self, key: &Key) -> Option<&[u8]> {
        self.products.get(key).map(|p| p.as_slice())
    }

    /// Count of stages by status name; a stage shared by several cases
    /// (same key) counts once.
    pub fn counts(&self) -> BTreeMap<&'static str, usize> {
        let mut c = BTreeMap::new();
        let mut seen = std::collections::BTreeSet::new();
        for s in self.cases.iter().flat_map(|c| &c.stages) {
            if let Some(k) = s.key
                && !seen.insert(k)
            {
                continue;
            }

            let name = match s.status {
                Status::Hit => "hit",
                Status::Computed => "computed",
                Status::Recomputed => "recomputed",
                Status::Failed(_) => "failed",
                Status::Skipped => "skipped",
                Status::NotComputable(_) => "not computable",
            };
            *c.entry(name).or_insert(0) += 1;
        }
        c
    }
}

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// `--only` is not a valid glob.
    #[error("bad --only pattern `{pattern}`: {message}")]
    BadGlob {
        /// The pattern.
        pattern: String,
        /// The parser's message.
        message: String,
    },
    /// A case's typed inputs could not be built (the typed model and the
    /// schema disagree).
    #[error("{0}")]
    Model(#[from] crate::study::ModelError),
    /// `--only` matched no case.
    #[error("--only `{pattern}` matches no case; cases are named like `{example}`")]
    NoCase {
        /// The pattern.
        pattern: String,
        /// A case name.
        example: String,
    },
    /// An input file could not be read.
    #[error("cannot read input file {path}: {source}")]
    InputFile {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The thread pool could not be built.
    #[error("cannot start {jobs} worker threads: {message}")]
    Pool {
        /// Requested threads.
        jobs: usize,
        /// The error.
        message: String,
    },
}

/// The cases of a study selected by `--only`.
pub fn select_cases(study: &Study, only: Option<&str>) -> Result<Vec<Case>, RunError> {
    let cases = crate::study::expand(study)?;
    let Some(pattern) = only else {
        return Ok(cases);
    };
    let glob = globset::Glob::new(pattern)
        .map_err(|e| RunError::BadGlob {
            pattern: pattern.to_string(),
            message: e.kind().to_string(),
        })?
        .compile_matcher();
    let example = cases.first().map(|c| c.name.clone()).unwrap_or_default();
    let selected: Vec<Case> = cases
        .into_iter()
        .filter(|c| glob.is_match(&c.name))
        .collect();
    if selected.is_empty() {
        return Err(RunError::NoCase {
            pattern: pattern.to_string(),
            example,
        });
    }
    Ok(selected)
}

/// A keyed stage of a case: stage, key (or why not computable), upstream key, parameters.
type ChainLink = (Stage, Result<Key, String>, Option<Key>, serde_json::Value);

struct Node {
    planned: PlannedStage,
    upstream: Option<Key>,
    /// The first case that needs the stage, with how many others share it
    /// (for progress lines).
    label: String,
    shared_by: usize,
}

/// Outcome of one unique stage node.
#[derive(Clone)]
struct Done {
    status: Status,
    meta: Option<EntryMeta>,
    payload: Option<std::sync::Arc<Vec<u8>>>,
    seconds: f64,
}

/// Plan and key every stage of every case: each case's chain, and the
/// unique stages by stage and key.
#[allow(clippy::type_complexity)]
fn key_cases(
    cases: &[Case],
    pipeline: &dyn Pipeline,
) -> Result<(Vec<Vec<ChainLink>>, BTreeMap<(Stage, Key), Node>), RunError> {
    let mut chains: Vec<Vec<ChainLink>> = Vec::new();
    let mut nodes: BTreeMap<(Stage, Key), Node> = BTreeMap::new();
    for case in cases {
        let mut chain = Vec::new();
        let mut upstream: Option<Key> = None;
        let mut broken: Option<String> = None;
        for plan in pipeline.plan(case) {
            match plan {
                StagePlan::NotComputable { stage, reason } => {
                    let r = broken.clone().unwrap_or(reason);
                    broken = Some(r.clone());
                    chain.push((stage, Err(r), upstream, serde_json::Value::Null));
                }
                StagePlan::Run(p) => {
                    if let Some(r) = &broken {
                        chain.push((p.stage, Err(r.clone()), upstream, p.params.clone()));
                        continue;
                    }
                    let mut files = Vec::new();
                    for f in &p.files {
                        files.push(std::fs::read(f).map_err(|source| RunError::InputFile {
                            path: f.clone(),
                            source,
                        })?);
                    }
                    let key = stage_key(&KeyInputs {
                        stage: p.stage.name(),
                        salt: &p.salt,
                        params: &p.params,
                        upstream: upstream.as_slice(),
                        files: &files,
                    });
                    chain.push((p.stage, Ok(key), upstream, p.params.clone()));
                    nodes
                        .entry((p.stage, key))
                        .and_modify(|n| n.shared_by += 1)
                        .or_insert(Node {
                            planned: p,
                            upstream,
                            label: case.name.clone(),
                            shared_by: 0,
                        });
                    upstream = Some(key);
                }
            }
        }
        chains.push(chain);
    }

    Ok((chains, nodes))
}

/// The stages the selected cases of a study need that the cache does not
/// hold (whole and verified), upstream levels first: what an executor
/// must compute.
pub fn missing_stages(
    study: &Study,
    pipeline: &dyn Pipeline,
    opts: &RunOptions,
) -> Result<Vec<(Stage, Key)>, RunError> {
    let cases = select_cases(study, opts.only.as_deref())?;
    let (_, nodes) = key_cases(&cases, pipeline)?;
    let cache = Cache::new(&opts.cache_dir);
    Ok(nodes
        .keys()
        .filter(|(s, k)| !matches!(cache.get(s.name(), k), Lookup::Hit(_)))
        .copied()
        .collect())
}

/// Compute the one stage `stage` with `key` of a study's cases against
/// the cache, as a run would (claimed, stored on success), reading its
/// upstream stage from the cache: the work of one executor job.
pub fn compute_stage(
    study: &Study,
    pipeline: &dyn Pipeline,
    opts: &RunOptions,
    stage: Stage,
    key: &Key,
) -> Result<Status, StageJobError> {
    let cases = select_cases(study, opts.only.as_deref())?;
    let (_, nodes) = key_cases(&cases, pipeline)?;
    let node = nodes
        .get(&(stage, *key))
        .ok_or_else(|| StageJobError::NotPlanned {
            stage: stage.name(),
            key: key.hex(),
        })?;
    let cache = Cache::new(&opts.cache_dir);
    let mut done = BTreeMap::new();
    if let Some(u) = node.upstream {
        let up_stage = nodes
            .keys()
            .find(|(_, k)| *k == u)
            .map_or(Stage::Geometry, |(s, _)| *s);
        let Lookup::Hit(e) = cache.get(up_stage.name(), &u) else {
            return Err(StageJobError::UpstreamMissing {
                stage: up_stage.name(),
                key: u.hex(),
            });
        };
        done.insert(
            u,
            Done {
                status: Status::Hit,
                meta: Some(e.meta),
                payload: Some(std::sync::Arc::new(e.payload)),
                seconds: 0.0,
            },
        );
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .build()
        .map_err(|e| RunError::Pool {
            jobs: opts.jobs,
            message: e.to_string(),
        })?;
    let warnings = Mutex::new(Vec::new());
    let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::hidden());
    let log = (!opts.quiet).then(|| PlainLog {
        started: Instant::now(),
        stages: 1,
        ended: std::sync::atomic::AtomicUsize::new(0),
    });
    let ctx = NodeContext {
        done: &done,
        cache: &cache,
        pipeline,
        warnings: &warnings,
        bar: &bar,
        log: log.as_ref(),
        executor: None,
    };
    let d = pool.install(|| run_node(key, node, &ctx, Wait::Yes));
    for w in warnings.into_inner().unwrap_or_default() {
        eprintln!("{w}");
    }
    match d.map(|d| d.status) {
        Some(Status::Failed(message)) => Err(StageJobError::Failed {
            stage: stage.name(),
            key: key.hex(),
            message,
        }),
        Some(s) => Ok(s),
        // Wait::Yes always ends with the stage's outcome
        None => Err(StageJobError::Failed {
            stage: stage.name(),
            key: key.hex(),
            message: "not run".into(),
        }),
    }
}

/// Run the cases of a study through a pipeline.
pub fn run(
    study: &Study,
    pipeline: &dyn Pipeline,
    opts: &RunOptions,
) -> Result<RunReport, RunError> {
    run_with(study, pipeline, opts, None)
}

/// [`run`], with the stages missing from the cache computed by `executor`
/// (its jobs store them in the shared cache; the run waits for each and
/// reads it) instead of on this machine when one is given.
pub fn run_with(
    study: &Study,
    pipeline: &dyn Pipeline,
    opts: &RunOptions,
    executor: Option<&dyn Executor>,
) -> Result<RunReport, RunError> {
    let started = Instant::now();
    let cases = select_cases(study, opts.only.as_deref())?;
    let cache = Cache::new(&opts.cache_dir);

    let (chains, nodes) = key_cases(&cases, pipeline)?;

    let bar = if opts.quiet {
        ProgressBar::with_draw_target(Some(nodes.len() as u64), ProgressDrawTarget::hidden())
    } else {
        ProgressBar::new(nodes.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} stages  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let log = if opts.quiet || std::io::stderr().is_terminal() {
        None
    } else {
        Some(PlainLog {
            started,
            stages: nodes.len(),
            ended: std::sync::atomic::AtomicUsize::new(0),
        })
    };
    let warnings = Mutex::new(Vec::new());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .build()
        .map_err(|e| RunError::Pool {
            jobs: opts.jobs,
            message: e.to_string(),
        })?;

    let mut done: BTreeMap<Key, Done> = BTreeMap::new();
    let levels = [Stage::Geometry, Stage::Mesh, Stage::Solve, Stage::Measure];
    for level in levels {
        let todo: Vec<(&Key, &Node)> = nodes
            .iter()
            .filter(|((s, _), _)| *s == level)
            .map(|((_, k), n)| (k, n))
            .collect();
        if todo.is_empty() {
            continue;
        }
        bar.set_message(format!("{} ({} to do)", level.name(), todo.len()));
        let ctx = NodeContext {
            executor,
            done: &done,
            cache: &cache,
            pipeline,
            warnings: &warnings,
            bar: &bar,
            log: log.as_ref(),
        };
        // First every stage no other run is computing; then those claimed
        // by another run, waiting for its entry (or taking over its claim
        // if it dies).
        let first: Vec<(Key, Option<Done>)> = pool.install(|| {
            todo.par_iter()
                .map(|(key, node)| {
                    let d = run_node(key, node, &ctx, Wait::No);
                    if d.is_some() {
                        bar.inc(1);
                    }
                    (**key, d)
                })
                .collect()
        });
        let held: Vec<(&Key, &Node)> = todo
            .iter()
            .zip(&first)
            .filter(|(_, (_, d))| d.is_none())
            .map(|(t, _)| *t)
            .collect();
        let waited: Vec<(Key, Done)> = pool.install(|| {
            held.par_iter()
                .filter_map(|(key, node)| {
                    let d = run_node(key, node, &ctx, Wait::Yes)?;
                    bar.inc(1);
                    Some((**key, d))
                })
                .collect()
        });
        done.extend(first.into_iter().filter_map(|(k, d)| Some((k, d?))));
        done.extend(waited);
        // A geometry is only needed by the mesh level; meshes and solves
        // are kept for the reports (`RunReport::product`), so that these
        // read nothing from the cache again.
        if level != Stage::Geometry {
            for d in done.values_mut() {
                if d.meta
                    .as_ref()
                    .is_some_and(|m| m.stage == Stage::Geometry.name())
                {
                    d.payload = None;
                }
            }
        }
    }
    let products: Products = done
        .iter()
        .filter(|(_, d)| d.status.ok())
        .filter_map(|(k, d)| Some((*k, d.payload.clone()?)))
        .collect();
    bar.finish_and_clear();

    let mut counted: std::collections::BTreeSet<Key> = std::collections::BTreeSet::new();
    let results = cases
        .into_iter()
        .zip(chains)
        .map(|(case, chain)| {
            let stages = chain
                .into_iter()
                .map(|(stage, key, upstream, params)| match key {
                    Err(reason) => StageRecord {
                        stage,
                        key: None,
                        upstream,
                        params,
                        status: Status::NotComputable(reason),
                        summary: serde_json::Value::Null,
                        metrics: Metrics::new(),
                        seconds: 0.0,
                    },
                    Ok(key) => {
                        let d = done.get(&key).cloned().unwrap_or(Done {
                            status: Status::Skipped,
                            meta: None,
                            payload: None,
                            seconds: 0.0,
                        });
                        let first = counted.insert(key);
                        StageRecord {
                            stage,
                            key: Some(key),
                            upstream,
                            params,
                            status: d.status,
                            summary: d
                                .meta
                                .as_ref()
                                .map_or(serde_json::Value::Null, |m| m.summary.clone()),
                            metrics: d.meta.map(|m| m.metrics).unwrap_or_default(),
                            seconds: if first { d.seconds } else { 0.0 },
                        }
                    }
                })
                .collect();
            CaseResult {
                case,
                stages,
                derived: Metrics::new(),
            }
        })
        .collect::<Vec<_>>();
    let derived = pipeline.compare(&results, &products);
    let mut results = results;
    for (c, d) in results.iter_mut().zip(derived) {
        c.derived = d;
    }
    Ok(RunReport {
        cases: results,
        products,
        warnings: warnings.into_inner().unwrap_or_default(),
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// What every stage of a level runs against: the finished upstream
/// stages, the cache, the pipeline and the progress sinks.
struct NodeContext<'a> {
    /// Computes stages elsewhere instead of on this machine.
    executor: Option<&'a dyn Executor>,
    done: &'a BTreeMap<Key, Done>,
    cache: &'a Cache,
    pipeline: &'a dyn Pipeline,
    warnings: &'a Mutex<Vec<String>>,
    bar: &'a ProgressBar,
    log: Option<&'a PlainLog>,
}

/// Whether a stage claimed by another run is waited for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wait {
    /// No: [`run_node`] returns `None` for it.
    No,
    /// Yes, until its entry is stored or its claim is taken over.
    Yes,
}

/// How often a stage claimed by another run is looked at again: from
/// [`POLL_FIRST`] up, growing by half each time, to [`POLL_MAX`].
const POLL_FIRST: std::time::Duration = std::time::Duration::from_millis(50);
const POLL_MAX: std::time::Duration = std::time::Duration::from_secs(2);

fn run_node(key: &Key, node: &Node, ctx: &NodeContext<'_>, wait: Wait) -> Option<Done> {
    let t0 = Instant::now();
    let stage = node.planned.stage.name();
    let who = if node.shared_by == 0 {
        format!("{} {stage}", node.label)
    } else {
        format!("{} {stage} (+{} cases)", node.label, node.shared_by)
    };
    let d = run_node_inner(key, node, ctx, &who, t0, wait)?;
    if let Some(log) = ctx.log {
        let n = 1 + log.ended.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let of = format!("{n} of {} stages done", log.stages);
        match &d.status {
            Status::Computed | Status::Recomputed => {
                log.line(&who, &format!("computed in {:.1} s ({of})", d.seconds));
            }
            Status::Failed(m) => log.line(
                &who,
                &format!("failed after {:.1} s ({of}): {m}", d.seconds),
            ),
            _ => {}
        }
    }
    Some(d)
}

/// Progress as plain lines on stderr, for a log file or a pipe, where the
/// progress bar draws nothing: the end of every computed stage with how
/// many of the run's stages have ended, and its progress lines at most
/// once per [`PlainLog::EVERY`] per stage.
struct PlainLog {
    started: Instant,
    /// Stages of the run (computed, cached or skipped).
    stages: usize,
    /// Stages ended so far, for the "k of n" count.
    ended: std::sync::atomic::AtomicUsize,
}

impl PlainLog {
    /// The least time between two progress lines of one stage.
    const EVERY: std::time::Duration = std::time::Duration::from_secs(10);

    fn line(&self, who: &str, what: &str) {
        eprintln!(
            "[{:8.1} s] {who}: {what}",
            self.started.elapsed().as_secs_f64()
        );
    }
}

/// [`run_node`] without the closing log line: the cached entry, or the
/// stage computed under a claim, or (`Wait::No`) `None` when another run
/// holds the claim.
fn run_node_inner(
    key: &Key,
    node: &Node,
    ctx: &NodeContext<'_>,
    who: &str,
    t0: Instant,
    wait: Wait,
) -> Option<Done> {
    let NodeContext {
        done,
        cache,
        warnings,
        bar,
        log,
        ..
    } = *ctx;
    let stage = node.planned.stage.name();
    let warn = |w: String| {
        if let Ok(mut v) = warnings.lock() {
            v.push(w);
        }
    };
    let upstream_payload = match node.upstream {
        None => None,
        Some(u) => match done.get(&u) {
            Some(d) if d.status.ok() => d.payload.clone(),
            _ => {
                return Some(Done {
                    status: Status::Skipped,
                    meta: None,
                    payload: None,
                    seconds: 0.0,
                });
            }
        },
    };
    let hit = |entry: Entry| Done {
        status: Status::Hit,
        meta: Some(entry.meta),
        payload: Some(std::sync::Arc::new(entry.payload)),
        seconds: t0.elapsed().as_secs_f64(),
    };
    let mut corrupt: Option<String> = None;
    let mut waited_for: Option<String> = None;
    let mut poll = POLL_FIRST;
    if let Some(ex) = ctx.executor
        && ex.submitted(node.planned.stage, key)
    {
        return Some(wait_elsewhere(ex, key, node, ctx, t0));
    }
    loop {
        match cache.get(stage, key) {
            Lookup::Hit(entry) => return Some(hit(entry)),
            Lookup::Miss => {}
            Lookup::Corrupt(reason) => {
                if corrupt.is_none() {
                    warn(format!("warning: {reason}; recomputing"));
                }
                corrupt = Some(reason);
            }
        }
        let claim = match cache.claim(stage, key) {
            Ok(crate::shared_fs::Claimed::Mine(c)) => Some(c),
            Ok(crate::shared_fs::Claimed::Held(owner)) => {
                if wait == Wait::No {
                    return None;
                }
                if waited_for.as_deref() != Some(owner.as_str()) {
                    let line = format!("waiting for run {owner}, which is computing it");
                    bar.set_message(format!("{stage}: {line}"));
                    if let Some(log) = log {
                        log.line(who, &line);
                    }
                    waited_for = Some(owner);
                }
                std::thread::sleep(poll);
                poll = (poll * 3 / 2).min(POLL_MAX);
                continue;
            }
            Err(e) => {
                warn(format!(
                    "warning: could not claim {stage} {}: {e}; computing it unclaimed",
                    key.hex()
                ));
                None
            }
        };
        // another run may have stored it just before the claim was taken
        if claim.is_some()
            && let Lookup::Hit(entry) = cache.get(stage, key)
        {
            return Some(hit(entry));
        }
        let d = compute_node(key, node, ctx, who, t0, upstream_payload, corrupt.is_some());
        drop(claim);
        return Some(d);
    }
}

/// A stage computed by an executor's job: waited for, then read from the
/// cache.
fn wait_elsewhere(
    ex: &dyn Executor,
    key: &Key,
    node: &Node,
    ctx: &NodeContext<'_>,
    t0: Instant,
) -> Done {
    let stage = node.planned.stage;
    // on the bar every poll; as a plain line when the counts change, at
    // most once per PlainLog::EVERY
    let last = Mutex::new((None::<Instant>, String::new()));
    let progress = |line: &str| {
        ctx.bar.set_message(format!("{}: {line}", stage.name()));
        if let Some(log) = ctx.log
            && let Ok(mut last) = last.lock()
            && last.1 != line
            && last.0.is_none_or(|t| t.elapsed() >= PlainLog::EVERY)
        {
            *last = (Some(Instant::now()), line.to_string());
            log.line(&format!("{} {}", node.label, stage.name()), line);
        }
    };
    let failed = |m: String| Done {
        status: Status::Failed(m),
        meta: None,
        payload: None,
        seconds: t0.elapsed().as_secs_f64(),
    };
    if let Err(e) = ex.wait_for(stage, key, &progress) {
        return failed(e.to_string());
    }
    match ctx.cache.get(stage.name(), key) {
        Lookup::Hit(entry) => Done {
            status: Status::Computed,
            meta: Some(entry.meta),
            payload: Some(std::sync::Arc::new(entry.payload)),
            seconds: t0.elapsed().as_secs_f64(),
        },
        Lookup::Miss => failed("its job ended without storing a result".into()),
        Lookup::Corrupt(r) => failed(format!("its job stored a corrupt entry: {r}")),
    }
}

/// Compute a stage and store its entry (nothing is stored on failure).
fn compute_node(
    key: &Key,
    node: &Node,
    ctx: &NodeContext<'_>,
    who: &str,
    t0: Instant,
    upstream_payload: Option<std::sync::Arc<Vec<u8>>>,
    recomputed: bool,
) -> Done {
    let NodeContext {
        cache,
        pipeline,
        warnings,
        bar,
        log,
        ..
    } = *ctx;
    let stage = node.planned.stage.name();
    let warn = |w: String| {
        if let Ok(mut v) = warnings.lock() {
            v.push(w);
        }
    };
    // when the last plain line was printed, and the last line not printed
    let last = Mutex::new((None::<Instant>, None::<String>));
    let progress = |line: &str| {
        bar.set_message(format!("{stage}: {line}"));
        if let Some(log) = log
            && let Ok(mut last) = last.lock()
        {
            if last.0.is_none_or(|t| t.elapsed() >= PlainLog::EVERY) {
                *last = (Some(Instant::now()), None);
                log.line(who, line);
            } else {
                last.1 = Some(line.to_string());
            }
        }
    };
    let computed = pipeline.compute(
        &node.planned,
        upstream_payload.as_deref().map(|v| v.as_slice()),
        &progress,
    );
    // the stage's last word (a solve's iteration count) is never dropped
    if let Some(log) = log
        && let Ok(mut last) = last.lock()
        && let Some(line) = last.1.take()
    {
        log.line(who, &line);
    }
    match computed {
        Ok(product) => {
            let entry = Entry {
                key: *key,
                meta: EntryMeta {
                    stage: stage.to_string(),
                    salt: node.planned.salt.clone(),
                    summary: product.summary,
                    metrics: product.metrics,
                },
                payload: product.payload,
            };
            if let Err(e) = cache.put(&entry) {
                warn(format!("warning: could not store {stage} result: {e}"));
            }
            Done {
                status: if recomputed {
                    Status::Recomputed
                } else {
                    Status::Computed
                },
                meta: Some(entry.meta),
                payload: Some(std::sync::Arc::new(entry.payload)),
                seconds: t0.elapsed().as_secs_f64(),
            }
        }
        Err(e) => Done {
            status: Status::Failed(e.message),
            meta: None,
            payload: None,
            seconds: t0.elapsed().as_secs_f64(),
        },
    }
}
