//! Keying every stage of a study's cases and running the unique stages level
//! by level, on this machine or through an executor; and computing one stage
//! as an executor's job does.

use super::node::{Done, Node, NodeContext, PlainLog, Wait, run_node};
use super::*;

/// A keyed stage of a case: stage, key (or why not computable), upstream key, parameters.
type ChainLink = (Stage, Result<Key, String>, Option<Key>, serde_json::Value);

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
    let mut warnings = warnings.into_inner().unwrap_or_default();
    warnings.extend(stage_warnings(&results));
    Ok(RunReport {
        cases: results,
        products,
        warnings,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The warnings stages wrote into their summaries (`"warnings": [...]`, for
/// example a solve whose augmented Lagrangian stopped at its update limit),
/// one line per case and stage, in case order; a cached result warns again.
fn stage_warnings(results: &[CaseResult]) -> Vec<String> {
    let mut out = Vec::new();
    for c in results {
        for st in &c.stages {
            let Some(list) = st.summary.get("warnings").and_then(|w| w.as_array()) else {
                continue;
            };
            for w in list.iter().filter_map(|w| w.as_str()) {
                out.push(format!("warning: {} {}: {w}", c.case.name, st.stage.name()));
            }
        }
    }
    out
}
