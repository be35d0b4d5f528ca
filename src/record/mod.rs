//! The record: every run as an MCAP file of JSON messages, one channel per
//! kind of fact, each with a JSON schema.
//!
//! Result channels (`/study/*`, `/stage/output`, `/metrics`, `/claims`) hold
//! only what is a function of the study and the code, and their log times
//! are message counters, so two runs of one study give identical result
//! messages. What differs between runs (cache hit or miss, wall-clock time,
//! warnings) goes on the `/run/*` channels. Pressure surfaces and sensor
//! maps for the Foxglove app go on `/pressure/scene` and `/sensor/grid`
//! with Foxglove's own schemas (see [`foxglove`]).

pub mod foxglove;

use crate::claims::ClaimOutcome;
use crate::runner::{RunReport, Status};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Channels whose messages must not differ between reruns.
pub const RESULT_TOPICS: &[&str] = &[
    "/study/source",
    "/study/cases",
    "/stage/output",
    "/metrics",
    "/claims",
];

/// Why a record could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// File system error.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The MCAP library reported an error.
    #[error("MCAP error in {path}: {message}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The message.
        message: String,
    },
    /// A message is not valid JSON.
    #[error("{path}: message on {topic} is not JSON: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The channel.
        topic: String,
        /// The parser's message.
        message: String,
    },
}

/// What the run log needs besides the run report.
pub struct RunContext<'a> {
    /// The study file as given.
    pub study_file: &'a Path,
    /// Its text.
    pub source: &'a str,
    /// The study name.
    pub study_name: &'a str,
    /// Worker threads used.
    pub jobs: usize,
}

/// One decoded message.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedMessage {
    /// The channel's topic.
    pub topic: String,
    /// The message's log time (a counter on result channels).
    pub log_time: u64,
    /// The JSON body.
    pub body: Value,
}

fn schema_for(topic: &str) -> Value {
    if let Some(schema) = foxglove::schema_for_topic(topic) {
        return schema;
    }
    let (title, props): (&str, Value) = match topic {
        "/study/source" => (
            "arthro.StudySource",
            json!({"file": {"type": "string"}, "study": {"type": "string"}, "source": {"type": "string"}, "arthro_version": {"type": "string"}}),
        ),
        "/study/cases" => ("arthro.Cases", json!({"cases": {"type": "array"}})),
        "/stage/output" => (
            "arthro.StageOutput",
            json!({"case": {"type": "string"}, "stage": {"type": "string"}, "key": {"type": ["string", "null"]}, "upstream": {"type": ["string", "null"]}, "result": {"type": "string"}, "summary": {}, "metrics": {"type": "object"}}),
        ),
        "/metrics" => (
            "arthro.Metrics",
            json!({"case": {"type": "string"}, "metrics": {"type": "object", "additionalProperties": {"type": "number"}}}),
        ),
        "/claims" => (
            "arthro.Claim",
            json!({"name": {"type": "string"}, "verdict": {"type": "string"}, "checks": {"type": "array"}}),
        ),
        "/run/provenance" => (
            "arthro.Provenance",
            json!({"case": {"type": "string"}, "stage": {"type": "string"}, "key": {"type": ["string", "null"]}, "status": {"type": "string"}, "seconds": {"type": "number"}}),
        ),
        "/run/timing" => (
            "arthro.Timing",
            json!({"started_unix": {"type": "number"}, "seconds": {"type": "number"}, "jobs": {"type": "integer"}, "counts": {"type": "object"}}),
        ),
        "/calibration" => (
            "arthro.Calibration",
            json!({"name": {"type": "string"}, "parameters": {"type": "array", "items": {"type": "string"}}, "bounds": {"type": "array"}, "objective": {"type": "string"}, "cases": {"type": "array"}, "best": {"type": "array", "items": {"type": "number"}}, "best_objective": {"type": ["number", "null"]}, "start_objective": {"type": ["number", "null"]}, "standard_error": {"type": ["array", "null"]}, "converged": {"type": "boolean"}, "trajectory": {"type": "array"}, "comparisons": {"type": "array"}}),
        ),
        "/diagnosis" => (
            "arthro.Diagnosis",
            json!({"study": {"type": "string"}, "measured": {"type": "string"}, "fit_cases": {"type": "array", "items": {"type": "string"}}, "held_out_cases": {"type": "array", "items": {"type": "string"}}, "base_objective": {"type": "array"}, "candidates": {"type": "array"}, "winner": {"type": ["string", "null"]}, "held_out_after": {"type": ["number", "null"]}, "cases": {"type": "array"}, "seconds": {"type": "number"}}),
        ),
        _ => ("arthro.Warning", json!({"message": {"type": "string"}})),
    };
    json!({"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title, "type": "object", "properties": props})
}

/// Status words on the result channel: outcome only, not how it was obtained.
fn result_word(s: &Status) -> String {
    match s {
        Status::Hit | Status::Computed | Status::Recomputed => "ok".into(),
        Status::Failed(m) => format!("failed: {m}"),
        Status::Skipped => "skipped: an upstream stage has no result".into(),
        Status::NotComputable(r) => format!("not computable: {r}"),
    }
}

fn status_word(s: &Status) -> &'static str {
    match s {
        Status::Hit => "hit",
        Status::Computed => "computed",
        Status::Recomputed => "recomputed",
        Status::Failed(_) => "failed",
        Status::Skipped => "skipped",
        Status::NotComputable(_) => "not computable",
    }
}

/// The messages of a run, in write order.
pub fn run_messages(
    cx: &RunContext<'_>,
    report: &RunReport,
    claims: &[ClaimOutcome],
    started_unix: f64,
) -> Vec<(String, Value)> {
    let mut m: Vec<(String, Value)> = Vec::new();
    m.push((
        "/study/source".into(),
        json!({"file": cx.study_file.to_string_lossy(), "study": cx.study_name, "source": cx.source, "arthro_version": env!("CARGO_PKG_VERSION")}),
    ));
    let cases: Vec<Value> = report
        .cases
        .iter()
        .map(|c| {
            json!({
                "name": c.case.name,
                "stages": c.stages.iter().map(|s| json!({
                    "stage": s.stage.name(),
                    "key": s.key.map(|k| k.hex()),
                    "upstream": s.upstream.map(|k| k.hex()),
                    "params": s.params,
                })).collect::<Vec<_>>(),
            })
        })
        .collect();
    m.push(("/study/cases".into(), json!({"cases": cases})));
    for c in &report.cases {
        for s in &c.stages {
            m.push((
                "/stage/output".into(),
                json!({"case": c.case.name, "stage": s.stage.name(), "key": s.key.map(|k| k.hex()), "upstream": s.upstream.map(|k| k.hex()), "result": result_word(&s.status), "summary": s.summary, "metrics": s.metrics}),
            ));
        }
    }
    for c in &report.cases {
        m.push((
            "/metrics".into(),
            json!({"case": c.case.name, "metrics": c.metrics()}),
        ));
    }
    for cl in claims {
        m.push((
            "/claims".into(),
            serde_json::to_value(cl).unwrap_or(Value::Null),
        ));
    }
    for c in &report.cases {
        for s in &c.stages {
            m.push((
                "/run/provenance".into(),
                json!({"case": c.case.name, "stage": s.stage.name(), "key": s.key.map(|k| k.hex()), "status": status_word(&s.status), "seconds": s.seconds}),
            ));
        }
    }
    for w in &report.warnings {
        m.push(("/run/warnings".into(), json!({"message": w})));
    }
    m.push((
        "/run/timing".into(),
        json!({"started_unix": started_unix, "seconds": report.seconds, "jobs": cx.jobs, "counts": report.counts()}),
    ));
    m
}

/// Write messages to `path` as MCAP, atomically (temporary file, then rename).
pub fn write_mcap(path: &Path, messages: &[(String, Value)]) -> Result<(), RecordError> {
    let io = |source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mcap_err = |e: mcap::McapError| RecordError::Mcap {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let tmp = tempfile::Builder::new()
        .prefix(".partial-")
        .suffix(".mcap")
        .tempfile_in(dir)
        .map_err(io)?;
    {
        let file = tmp.as_file().try_clone().map_err(io)?;
        let mut w = mcap::Writer::new(BufWriter::new(file)).map_err(mcap_err)?;
        let mut channels: BTreeMap<String, u16> = BTreeMap::new();
        for (seq, (topic, body)) in messages.iter().enumerate() {
            let id = match channels.get(topic) {
                Some(id) => *id,
                None => {
                    let schema = serde_json::to_vec(&schema_for(topic)).expect("schema serialises");
                    let title = schema_for(topic)["title"]
                        .as_str()
                        .unwrap_or("arthro")
                        .to_string();
                    let sid = w
                        .add_schema(&title, "jsonschema", &schema)
                        .map_err(mcap_err)?;
                    let cid = w
                        .add_channel(sid, topic, "json", &BTreeMap::new())
                        .map_err(mcap_err)?;
                    channels.insert(topic.clone(), cid);
                    cid
                }
            };
            let data = serde_json::to_vec(body).expect("message serialises");
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: id,
                    sequence: seq as u32,
                    log_time: seq as u64,
                    publish_time: seq as u64,
                },
                &data,
            )
            .map_err(mcap_err)?;
        }
        w.finish().map_err(mcap_err)?;
        let mut inner = w.into_inner();
        inner.flush().map_err(io)?;
    }
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}

/// Read every message of an MCAP run log.
pub fn read_mcap(path: &Path) -> Result<Vec<LoggedMessage>, RecordError> {
    let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| RecordError::Mcap {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut out = Vec::new();
    for msg in stream {
        let msg = msg.map_err(|e| RecordError::Mcap {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let body = serde_json::from_slice(&msg.data).map_err(|e| RecordError::Json {
            path: path.to_path_buf(),
            topic: msg.channel.topic.clone(),
            message: e.to_string(),
        })?;
        out.push(LoggedMessage {
            topic: msg.channel.topic.clone(),
            log_time: msg.log_time,
            body,
        });
    }
    Ok(out)
}

/// A file name for a new run: UTC time stamp, unique in `dir`.
pub fn new_run_path(dir: &Path, now_unix: f64) -> PathBuf {
    let stamp = utc_stamp(now_unix as i64);
    let mut path = dir.join(format!("{stamp}.mcap"));
    let mut n = 2;
    while path.exists() {
        path = dir.join(format!("{stamp}-{n}.mcap"));
        n += 1;
    }
    path
}

/// `YYYYMMDDTHHMMSSZ` for a Unix time.
pub fn utc_stamp(t: i64) -> String {
    let days = t.div_euclid(86_400);
    let secs = t.rem_euclid(86_400);
    // Civil-from-days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        secs / 3600,
        secs % 3600 / 60,
        secs % 60
    )
}

/// Keep only result-channel messages (for comparing two runs).
pub fn result_messages(all: &[LoggedMessage]) -> Vec<&LoggedMessage> {
    all.iter()
        .filter(|m| RESULT_TOPICS.contains(&m.topic.as_str()))
        .collect()
}

/// Deserialize helper for `show`: the metrics table of a log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoggedMetrics {
    /// Case name.
    pub case: String,
    /// Metric values, SI.
    pub metrics: BTreeMap<String, f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps() {
        assert_eq!(utc_stamp(0), "19700101T000000Z");
        assert_eq!(utc_stamp(1_797_071_400), "20261212T103000Z");
    }

    #[test]
    fn mcap_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let msgs = vec![
            (
                "/metrics".to_string(),
                json!({"case": "a", "metrics": {"x": 1.0}}),
            ),
            ("/claims".to_string(), json!({"name": "c"})),
            ("/metrics".to_string(), json!({"case": "b", "metrics": {}})),
        ];
        write_mcap(&path, &msgs).unwrap();
        let back = read_mcap(&path).unwrap();
        assert_eq!(back.len(), 3);
        assert_eq!(back[2].topic, "/metrics");
        assert_eq!(back[2].body, msgs[2].1);
        assert_eq!(back[1].log_time, 1);
        // No partial file left behind.
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1);
    }
}
