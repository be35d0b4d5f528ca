//! Slurm as an executor: arthro describes the work, Slurm schedules it.
//!
//! [`Slurm::submit`] takes the stages a run needs that the shared cache
//! lacks ([`super::missing_stages`]) and submits one job array per stage
//! level (all geometries, then all meshes, then all solves), each level's
//! array depending on the one before (`--dependency=afterany`, so one
//! failed task does not hold back the others' downstream stages). Task
//! `i` of a level runs the hidden `arthro slurm-task` command on line `i`
//! of the level's task file, which computes that one stage against the
//! cache ([`super::compute_stage`]: claimed, stored whole by rename) and
//! fails, storing nothing, when it cannot. The run waits for each stage
//! ([`Executor::wait_for`]: `squeue` while the task is queued or running,
//! then the cache entry, or `scontrol` and the tail of the task's log for
//! why there is none) and gathers the results into its log exactly as a
//! local run does.
//!
//! Task files and job logs live in `<cache>/.slurm/<batch>/`, on the
//! shared filesystem the jobs write the cache to.

use super::{Executor, Pipeline, Progress, RunError, RunOptions, StageJobError, Status};
use crate::measure::Stage;
use crate::runner::key::Key;
use crate::study::Study;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Stage kinds submitted as jobs. A measure costs milliseconds and reads
/// only its solve: the submitting run computes it, as it would locally.
const SUBMITTED: [Stage; 3] = [Stage::Geometry, Stage::Mesh, Stage::Solve];

/// Why Slurm work could not be submitted, waited for or run.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// A Slurm command could not be started.
    #[error("cannot run {command}: {source} (is Slurm installed and on PATH?)")]
    Spawn {
        /// The command line.
        command: String,
        /// The error.
        source: std::io::Error,
    },
    /// A Slurm command failed.
    #[error("{command} failed ({status}): {stderr}")]
    Command {
        /// The command line.
        command: String,
        /// Its exit status.
        status: std::process::ExitStatus,
        /// What it printed on stderr.
        stderr: String,
    },
    /// `sbatch --parsable` printed no job id.
    #[error("sbatch printed no job id")]
    NoJobId,
    /// A file of the batch could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A task file has no such task, or a malformed line.
    #[error("{path}: {message}")]
    TaskFile {
        /// The task file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A `--time`/`--mem` setting names no stage.
    #[error(
        "bad --{option} `{spec}`: `{stage}` is not a stage (geometry, mesh, solve); give `VALUE` or `STAGE=VALUE,...`"
    )]
    Setting {
        /// The option.
        option: &'static str,
        /// The whole value given.
        spec: String,
        /// The unknown stage name.
        stage: String,
    },
    /// The run could not be planned.
    #[error(transparent)]
    Run(#[from] RunError),
    /// A task's stage failed or could not start.
    #[error(transparent)]
    Stage(#[from] StageJobError),
    /// The job that was to compute a stage ended without success.
    #[error("Slurm job {job} {state} (log {log}): {tail}")]
    JobEnded {
        /// `ARRAYID_TASK`.
        job: String,
        /// Its state (`FAILED`, `CANCELLED`, `TIMEOUT`, ...).
        state: String,
        /// Its log file.
        log: PathBuf,
        /// The last lines of the log.
        tail: String,
    },
    /// No job was submitted for a stage the run waits for.
    #[error("no Slurm job was submitted for this {0} stage")]
    NotSubmitted(&'static str),
}

/// How jobs are submitted: `sbatch` options, per stage kind where they
/// differ (a solve needs more time and memory than a geometry).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SlurmSettings {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--time` by stage name (`""` for every stage).
    pub time: BTreeMap<String, String>,
    /// `--mem` by stage name (`""` for every stage).
    pub mem: BTreeMap<String, String>,
    /// Further `sbatch` arguments, as given.
    pub extra: Vec<String>,
}

impl SlurmSettings {
    /// Parse the value of `--time` or `--mem` (`option`): `VALUE` for
    /// every stage, or `STAGE=VALUE` pairs, comma-separated.
    pub fn per_stage(
        option: &'static str,
        spec: &str,
    ) -> Result<BTreeMap<String, String>, SlurmError> {
        let mut out = BTreeMap::new();
        for part in spec.split(',').filter(|s| !s.trim().is_empty()) {
            let (k, v) = match part.split_once('=') {
                Some((k, v)) => (k.trim().to_string(), v.trim().to_string()),
                None => (String::new(), part.trim().to_string()),
            };
            if !k.is_empty() && !SUBMITTED.iter().any(|s| s.name() == k) {
                return Err(SlurmError::Setting {
                    option,
                    spec: spec.to_string(),
                    stage: k,
                });
            }
            out.insert(k, v);
        }
        Ok(out)
    }

    fn for_stage<'a>(map: &'a BTreeMap<String, String>, stage: &str) -> Option<&'a str> {
        map.get(stage).or_else(|| map.get("")).map(String::as_str)
    }
}

/// What the jobs run: the arthro binary, the study and the cache, as the
/// jobs see them (absolute paths on the shared filesystem).
#[derive(Debug, Clone)]
pub struct SlurmWork {
    /// The arthro binary the jobs run.
    pub arthro: PathBuf,
    /// The study file.
    pub study: PathBuf,
    /// The shared cache.
    pub cache_dir: PathBuf,
    /// `--only`, passed on so the jobs plan the same cases.
    pub only: Option<String>,
}

impl SlurmWork {
    /// The work of a run of `study` with `opts`, by this arthro binary;
    /// paths made absolute (the jobs start in the submitting folder, but
    /// need not resolve them the same way).
    pub fn new(study: &Path, opts: &RunOptions) -> Result<SlurmWork, SlurmError> {
        let abs = |p: &Path| {
            std::path::absolute(p).map_err(|source| SlurmError::Io {
                path: p.to_path_buf(),
                source,
            })
        };
        std::fs::create_dir_all(&opts.cache_dir).map_err(|source| SlurmError::Io {
            path: opts.cache_dir.clone(),
            source,
        })?;
        Ok(SlurmWork {
            arthro: std::env::current_exe().map_err(|source| SlurmError::Io {
                path: PathBuf::from("arthro"),
                source,
            })?,
            study: abs(study)?,
            cache_dir: abs(&opts.cache_dir)?,
            only: opts.only.clone(),
        })
    }
}

/// Submitted job arrays and what their tasks compute.
pub struct Slurm {
    /// Task by stage: (array job id, task index, task log).
    tasks: BTreeMap<(Stage, Key), (String, usize, PathBuf)>,
    /// The array job ids.
    jobs: Vec<String>,
    /// The last `squeue` answer: state by task id (`J_i`), and when.
    queue: Mutex<(Option<Instant>, BTreeMap<String, String>)>,
    /// Tasks seen ended: (completed, not completed).
    ended: Mutex<(usize, usize)>,
    /// How often `squeue` is asked.
    poll: Duration,
}

/// Run a command, its stdout, or an error naming it and its stderr.
fn output(cmd: &mut Command) -> Result<String, SlurmError> {
    let command = format!("{cmd:?}");
    let out = cmd.output().map_err(|source| SlurmError::Spawn {
        command: command.clone(),
        source,
    })?;
    if !out.status.success() {
        return Err(SlurmError::Command {
            command,
            status: out.status,
            stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

impl Slurm {
    /// Submit what a run of `study` lacks in the cache: one job array per
    /// level of the missing geometries, meshes and solves, each depending
    /// on the one before; nothing is submitted when nothing is missing.
    pub fn submit_missing(
        study: &Study,
        pipeline: &dyn Pipeline,
        opts: &RunOptions,
        work: &SlurmWork,
        settings: &SlurmSettings,
    ) -> Result<Slurm, SlurmError> {
        let missing: Vec<(Stage, Key)> = super::missing_stages(study, pipeline, opts)?
            .into_iter()
            .filter(|(s, _)| SUBMITTED.contains(s))
            .collect();
        Slurm::submit(&missing, work, settings)
    }

    /// Submit the stages `missing` (upstream levels first) as one job
    /// array per level.
    pub fn submit(
        missing: &[(Stage, Key)],
        work: &SlurmWork,
        settings: &SlurmSettings,
    ) -> Result<Slurm, SlurmError> {
        let mut levels: Vec<(Stage, Vec<Key>)> = Vec::new();
        for (stage, key) in missing {
            match levels.last_mut() {
                Some((s, keys)) if s == stage => keys.push(*key),
                _ => levels.push((*stage, vec![*key])),
            }
        }
        let mut tasks = BTreeMap::new();
        let mut jobs: Vec<String> = Vec::new();
        let dir = work.cache_dir.join(".slurm").join(format!(
            "{}-{}",
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            crate::shared_fs::Owner::me().id()
        ));
        if !levels.is_empty() {
            std::fs::create_dir_all(&dir).map_err(|source| SlurmError::Io {
                path: dir.clone(),
                source,
            })?;
        }
        for (stage, keys) in &levels {
            let list = dir.join(format!("{}.tasks", stage.name()));
            let text: String = keys
                .iter()
                .map(|k| format!("{} {}\n", stage.name(), k.hex()))
                .collect();
            crate::shared_fs::write_atomic(&list, text.as_bytes()).map_err(|source| {
                SlurmError::Io {
                    path: list.clone(),
                    source,
                }
            })?;
            let mut cmd = Command::new("sbatch");
            cmd.arg("--parsable")
                .arg(format!("--job-name=arthro-{}", stage.name()))
                .arg(format!("--array=0-{}", keys.len() - 1))
                .arg(format!("--output={}/%A_%a.out", dir.display()))
                .arg("--ntasks=1");
            if let Some(p) = &settings.partition {
                cmd.arg(format!("--partition={p}"));
            }
            if let Some(a) = &settings.account {
                cmd.arg(format!("--account={a}"));
            }
            if let Some(t) = SlurmSettings::for_stage(&settings.time, stage.name()) {
                cmd.arg(format!("--time={t}"));
            }
            if let Some(m) = SlurmSettings::for_stage(&settings.mem, stage.name()) {
                cmd.arg(format!("--mem={m}"));
            }
            if let Some(prev) = jobs.last() {
                // afterany: one failed task does not hold back the other
                // tasks' downstream stages (a task whose upstream failed
                // finds no entry and fails at once)
                cmd.arg(format!("--dependency=afterany:{prev}"));
            }
            cmd.args(&settings.extra);
            let mut task = vec![
                sh_quote(&work.arthro.to_string_lossy()),
                "slurm-task".into(),
                sh_quote(&work.study.to_string_lossy()),
                "--cache-dir".into(),
                sh_quote(&work.cache_dir.to_string_lossy()),
                "--tasks".into(),
                sh_quote(&list.to_string_lossy()),
                "--index".into(),
                "\"$SLURM_ARRAY_TASK_ID\"".into(),
            ];
            if let Some(o) = &work.only {
                task.push("--only".into());
                task.push(sh_quote(o));
            }
            cmd.arg(format!("--wrap={}", task.join(" ")));
            let id = output(&mut cmd)?;
            // `--parsable` prints `id` or `id;cluster`
            let id = id.trim().split(';').next().unwrap_or("").to_string();
            if id.is_empty() {
                return Err(SlurmError::NoJobId);
            }
            for (i, k) in keys.iter().enumerate() {
                tasks.insert(
                    (*stage, *k),
                    (id.clone(), i, dir.join(format!("{id}_{i}.out"))),
                );
            }
            jobs.push(id);
        }
        Ok(Slurm {
            tasks,
            jobs,
            queue: Mutex::new((None, BTreeMap::new())),
            ended: Mutex::new((0, 0)),
            poll: Duration::from_secs(1),
        })
    }

    /// The array job ids submitted, upstream levels first.
    pub fn jobs(&self) -> &[String] {
        &self.jobs
    }

    /// How many tasks were submitted.
    pub fn task_count(&self) -> usize {
        self.tasks.len()
    }

    /// The queue's state of every task still in it, asking `squeue` at
    /// most once per poll interval.
    fn queue(&self) -> Result<BTreeMap<String, String>, SlurmError> {
        let mut q = self
            .queue
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if q.0.is_none_or(|t| t.elapsed() >= self.poll) {
            let text = match output(
                Command::new("squeue")
                    .args(["-h", "-r", "-o", "%i %T", "-j"])
                    .arg(self.jobs.join(",")),
            ) {
                Ok(t) => t,
                // squeue refuses ids that have all left the queue
                Err(SlurmError::Command { stderr, .. }) if stderr.contains("Invalid job id") => {
                    String::new()
                }
                Err(e) => return Err(e),
            };
            let states = text
                .lines()
                .filter_map(|l| l.split_once(' '))
                .map(|(id, st)| (id.to_string(), st.trim().to_string()))
                .collect();
            *q = (Some(Instant::now()), states);
        }
        Ok(q.1.clone())
    }

    /// Pending / running / done / failed counts of the submitted tasks.
    fn summary(&self, queue: &BTreeMap<String, String>) -> String {
        let pending = queue.values().filter(|s| s.as_str() == "PENDING").count();
        let running = queue.len() - pending;
        let failed = self
            .ended
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .1;
        let total = self.tasks.len();
        // ended tasks the run has not looked at yet count as done until it does
        let done = (total - queue.len()).saturating_sub(failed);
        format!(
            "slurm jobs: {pending} pending, {running} running, {done} done, {failed} failed of {total}"
        )
    }

    /// The state of an ended task (`COMPLETED`, `FAILED`, ...): `scontrol`
    /// keeps ended jobs for `MinJobAge`; a task cancelled before it started
    /// is only in its array's record.
    fn ended_state(id: &str, job: &str) -> String {
        let state_of = |id: &str| {
            output(Command::new("scontrol").args(["-o", "show", "job", id]))
                .ok()
                .and_then(|t| {
                    t.split_whitespace()
                        .find_map(|w| w.strip_prefix("JobState="))
                        .map(String::from)
                })
        };
        state_of(id)
            .or_else(|| state_of(job))
            .unwrap_or_else(|| "ENDED".into())
    }
}

impl Executor for Slurm {
    fn submitted(&self, stage: Stage, key: &Key) -> bool {
        self.tasks.contains_key(&(stage, *key))
    }

    fn wait_for(
        &self,
        stage: Stage,
        key: &Key,
        progress: &Progress<'_>,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let Some((job, index, log)) = self.tasks.get(&(stage, *key)) else {
            return Err(SlurmError::NotSubmitted(stage.name()).into());
        };
        let id = format!("{job}_{index}");
        loop {
            let queue = self.queue()?;
            if !queue.contains_key(&id) {
                break;
            }
            progress(&self.summary(&queue));
            std::thread::sleep(self.poll);
        }
        // the task has left the queue: the run reads the cache; when the
        // entry is not there, this says why
        let state = Self::ended_state(&id, job);
        let mut ended = self
            .ended
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if state == "COMPLETED" {
            ended.0 += 1;
            return Ok(());
        }
        ended.1 += 1;
        let tail = std::fs::read_to_string(log)
            .map(|t| {
                let lines: Vec<&str> = t.lines().filter(|l| !l.trim().is_empty()).collect();
                lines[lines.len().saturating_sub(5)..].join(" | ")
            })
            .unwrap_or_else(|e| format!("no log ({e})"));
        Err(SlurmError::JobEnded {
            job: id,
            state,
            log: log.clone(),
            tail,
        }
        .into())
    }
}

/// `s` quoted for `sh` (the `--wrap` command line).
fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Whether a Slurm controller responds here (`sinfo` lists a node state).
pub fn available() -> bool {
    Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .is_ok_and(|o| o.status.success() && !o.stdout.is_empty())
}

/// The line `index` of a task file: the stage and key a task computes.
pub fn read_task(list: &Path, index: usize) -> Result<(Stage, Key), SlurmError> {
    let bad = |message: String| SlurmError::TaskFile {
        path: list.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(list).map_err(|source| SlurmError::Io {
        path: list.to_path_buf(),
        source,
    })?;
    let line = text
        .lines()
        .nth(index)
        .ok_or_else(|| bad(format!("no task {index}")))?;
    let (stage, key) = line
        .split_once(' ')
        .ok_or_else(|| bad(format!("bad task line `{line}`")))?;
    let stage = SUBMITTED
        .into_iter()
        .find(|s| s.name() == stage)
        .ok_or_else(|| bad(format!("unknown stage `{stage}`")))?;
    let key = Key::from_hex(key.trim()).ok_or_else(|| bad(format!("bad key `{key}`")))?;
    Ok((stage, key))
}

/// One array task: compute the stage on line `index` of `tasks` against
/// the cache in `opts` (claimed, stored whole, nothing stored on failure),
/// on `$SLURM_CPUS_PER_TASK` threads (1 when unset).
pub fn run_task(
    study: &Study,
    pipeline: &dyn Pipeline,
    opts: &RunOptions,
    tasks: &Path,
    index: usize,
) -> Result<(Stage, Key, Status), SlurmError> {
    let (stage, key) = read_task(tasks, index)?;
    let jobs = std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|n| n.parse::<usize>().ok())
        .unwrap_or(1)
        .max(1);
    let opts = RunOptions {
        jobs,
        ..opts.clone()
    };
    let status = super::compute_stage(study, pipeline, &opts, stage, &key)?;
    Ok((stage, key, status))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_stage_settings_and_quoting() {
        let m = SlurmSettings::per_stage("time", "1:00:00,solve=4:00:00").unwrap();
        assert_eq!(SlurmSettings::for_stage(&m, "mesh"), Some("1:00:00"));
        assert_eq!(SlurmSettings::for_stage(&m, "solve"), Some("4:00:00"));
        assert_eq!(SlurmSettings::for_stage(&BTreeMap::new(), "solve"), None);
        assert_eq!(sh_quote("a b'c"), r"'a b'\''c'");
        let dir = tempfile::tempdir().unwrap();
        let list = dir.path().join("solve.tasks");
        let k = Key([7; 32]);
        std::fs::write(&list, format!("solve {}\n", k.hex())).unwrap();
        assert_eq!(read_task(&list, 0).unwrap(), (Stage::Solve, k));
        assert!(read_task(&list, 1).is_err());
        let e = SlurmSettings::per_stage("mem", "4G,slove=8G").unwrap_err();
        assert_eq!(
            e.to_string(),
            "bad --mem `4G,slove=8G`: `slove` is not a stage (geometry, mesh, solve); give `VALUE` or `STAGE=VALUE,...`"
        );
    }
}
