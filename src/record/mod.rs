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
use crate::shared_fs;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::collections::BTreeMap;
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
    /// The log's name is taken by a run that has not written it (still
    /// running, or killed).
    #[error(
        "{path} is not written yet: its run is still running or was killed (owner {owner}); `arthro cache gc` removes it once it is stale"
    )]
    NotWritten {
        /// The file.
        path: PathBuf,
        /// The process that reserved it.
        owner: String,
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

/// The messages as MCAP bytes (one JSON-schema channel per topic, log
/// times the message counter).
pub fn mcap_bytes(messages: &[(String, Value)]) -> Result<Vec<u8>, mcap::McapError> {
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new()))?;
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    for (seq, (topic, body)) in messages.iter().enumerate() {
        let id = match channels.get(topic) {
            Some(id) => *id,
            None => {
                let schema = schema_for(topic);
                let title = schema["title"].as_str().unwrap_or("arthro").to_string();
                let schema = serde_json::to_vec(&schema).expect("schema serialises");
                let sid = w.add_schema(&title, "jsonschema", &schema)?;
                let cid = w.add_channel(sid, topic, "json", &BTreeMap::new())?;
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
        )?;
    }
    w.finish()?;
    Ok(w.into_inner().into_inner())
}

/// Write messages to `path` as MCAP, atomically (temporary file, then
/// rename; the file follows the umask).
pub fn write_mcap(path: &Path, messages: &[(String, Value)]) -> Result<(), RecordError> {
    let bytes = mcap_bytes(messages).map_err(|e| RecordError::Mcap {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    shared_fs::write_atomic(path, &bytes).map_err(|source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The first line of a reserved log that is not written yet.
const RESERVED: &str = "arthro run in progress, not an MCAP log yet";

/// Read every message of an MCAP run log.
pub fn read_mcap(path: &Path) -> Result<Vec<LoggedMessage>, RecordError> {
    let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if let Some(owner) = reserved_by(&bytes) {
        return Err(RecordError::NotWritten {
            path: path.to_path_buf(),
            owner,
        });
    }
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

/// How much of a truncated log could not be read.
#[derive(Debug, Clone, PartialEq)]
pub struct Truncation {
    /// Bytes read in whole records or messages.
    pub intact_bytes: u64,
    /// The file's size.
    pub total_bytes: u64,
    /// Messages read.
    pub messages: usize,
}

impl std::fmt::Display for Truncation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let lost = self.total_bytes.saturating_sub(self.intact_bytes);
        write!(
            f,
            "the log is truncated: {} messages read from its first {} bytes; the rest ({} bytes of {}, {:.0} %, the end of the run) is lost",
            self.messages,
            self.intact_bytes,
            lost,
            self.total_bytes,
            100.0 * lost as f64 / self.total_bytes.max(1) as f64
        )
    }
}

/// Read a run log as far as it is intact: every message of a whole log,
/// or, of a log cut short (a full disk, a killed copy), the messages
/// before the cut, with how much was lost. Only a file that is not an
/// MCAP log at all, or a reserved log not written yet, is an error.
pub fn read_log(path: &Path) -> Result<(Vec<LoggedMessage>, Option<Truncation>), RecordError> {
    match read_mcap(path) {
        Ok(m) => return Ok((m, None)),
        Err(RecordError::Mcap { .. }) => {}
        Err(e) => return Err(e),
    }
    let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut r = LinearRead::default();
    let intact = r.records(&bytes).ok_or_else(|| RecordError::Mcap {
        path: path.to_path_buf(),
        message: "not an MCAP file (no MCAP magic at its start)".into(),
    })?;
    let mut out = Vec::with_capacity(r.messages.len());
    for (topic, log_time, data) in r.messages {
        let body = serde_json::from_slice(&data).map_err(|e| RecordError::Json {
            path: path.to_path_buf(),
            topic: topic.clone(),
            message: e.to_string(),
        })?;
        out.push(LoggedMessage {
            topic,
            log_time,
            body,
        });
    }
    let t = Truncation {
        intact_bytes: intact as u64,
        total_bytes: bytes.len() as u64,
        messages: out.len(),
    };
    Ok((out, Some(t)))
}

/// A forgiving linear walk over MCAP records, for logs whose end is
/// missing: whole top-level records, then the whole records inside a
/// chunk cut short (chunks are written uncompressed).
#[derive(Default)]
struct LinearRead {
    topics: BTreeMap<u16, String>,
    messages: Vec<(String, u64, Vec<u8>)>,
}

impl LinearRead {
    const MAGIC: &'static [u8] = b"\x89MCAP0\r\n";

    /// Walk `bytes`; the number of bytes read in whole records, or
    /// `None` without the MCAP magic.
    fn records(&mut self, bytes: &[u8]) -> Option<usize> {
        if !bytes.starts_with(Self::MAGIC) {
            return None;
        }
        let mut at = Self::MAGIC.len();
        loop {
            let Some(head) = bytes.get(at..at + 9) else {
                return Some(at);
            };
            let op = head[0];
            let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes")) as usize;
            let body_at = at + 9;
            match bytes.get(body_at..body_at.saturating_add(len)) {
                Some(body) => {
                    match mcap::read::parse_record(op, body) {
                        Ok(rec) => {
                            if !self.record(rec) {
                                return Some(body_at + len);
                            }
                        }
                        Err(_) => return Some(at),
                    }
                    at = body_at + len;
                }
                None => {
                    // the record the file ends in: a chunk's leading records
                    // may be whole
                    let body = &bytes[body_at.min(bytes.len())..];
                    return Some(if op == 0x06 {
                        body_at + self.partial_chunk(body)
                    } else {
                        at
                    });
                }
            }
        }
    }

    /// Take one record; false at the end of the data section.
    fn record(&mut self, rec: mcap::records::Record<'_>) -> bool {
        use mcap::records::Record;
        match rec {
            Record::Channel(c) => {
                self.topics.insert(c.id, c.topic);
            }
            Record::Message { header, data } => {
                let topic = self
                    .topics
                    .get(&header.channel_id)
                    .cloned()
                    .unwrap_or_default();
                self.messages
                    .push((topic, header.log_time, data.into_owned()));
            }
            Record::Chunk { header, data } => {
                if let Ok(inner) = mcap::read::ChunkReader::new(header, &data) {
                    for r in inner {
                        match r {
                            Ok(r) => {
                                self.record(r);
                            }
                            Err(_) => break,
                        }
                    }
                }
            }
            Record::DataEnd(_) | Record::Footer(_) => return false,
            _ => {}
        }
        true
    }

    /// The whole records at the start of a chunk's body cut short; the
    /// bytes of the body they take up (with the chunk's header).
    fn partial_chunk(&mut self, body: &[u8]) -> usize {
        // start and end time, uncompressed size, crc, compression, records length
        let Some(clen) = body.get(28..32) else {
            return 0;
        };
        let clen = u32::from_le_bytes(clen.try_into().expect("4 bytes")) as usize;
        let compression = body.get(32..32 + clen);
        let records_at = 32 + clen + 8;
        if compression != Some(b"".as_slice()) || body.len() < records_at {
            return 0;
        }
        let mut at = records_at;
        loop {
            let Some(head) = body.get(at..at + 9) else {
                return at;
            };
            let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes")) as usize;
            let Some(inner) = body.get(at + 9..(at + 9).saturating_add(len)) else {
                return at;
            };
            match mcap::read::parse_record(head[0], inner) {
                Ok(r) => {
                    self.record(r);
                }
                Err(_) => return at,
            }
            at += 9 + len;
        }
    }
}

/// The owner named by a reservation's marker, if `bytes` are one.
pub fn reserved_by(bytes: &[u8]) -> Option<String> {
    let text = std::str::from_utf8(bytes).ok()?;
    let rest = text.strip_prefix(RESERVED)?;
    Some(
        rest.lines()
            .find_map(|l| l.strip_prefix("owner "))
            .unwrap_or("?")
            .to_string(),
    )
}

/// A run's id, taken: the log's name `<dir>/<stamp>.mcap` (or
/// `<stamp>-2.mcap`, ...) exists, created with create-new, and holds a
/// marker naming this process until the log replaces it. The run's other
/// files are named after it, `<id>-<name>` ([`RunId::output`]), so no two
/// runs, however many start in one second, share a file.
///
/// The heartbeat keeps the marker fresh while the run writes its outputs;
/// dropping an id whose log was not written removes the marker and the
/// run's outputs. A killed run leaves its marker, which `arthro cache gc`
/// removes with the outputs once it is stale.
pub struct RunId {
    log: PathBuf,
    written: bool,
    _beat: shared_fs::Beating,
}

impl RunId {
    /// Take the first free id for a run started at `now_unix` in `dir`;
    /// `suffix` ends the log's name (`.mcap`, or `-diagnosis.mcap`).
    pub fn reserve(dir: &Path, now_unix: f64, suffix: &str) -> Result<RunId, RecordError> {
        let marker = format!("{RESERVED}\nowner {}\n", shared_fs::Owner::me().id());
        let stamp = utc_stamp(now_unix as i64);
        let log = shared_fs::reserve(dir, &stamp, suffix, marker.as_bytes()).map_err(|source| {
            RecordError::Io {
                path: dir.to_path_buf(),
                source,
            }
        })?;
        Ok(RunId {
            _beat: shared_fs::heartbeat().keep(&log),
            log,
            written: false,
        })
    }

    /// The log's path.
    pub fn log(&self) -> &Path {
        &self.log
    }

    /// The path of the run's output `<id>-<name>` (`name` starts with a
    /// letter, so it is never another run's id).
    pub fn output(&self, name: &str) -> PathBuf {
        let file = self
            .log
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        let id = split_run_name(&file).map_or(file.as_str(), |(id, _)| id);
        self.log.with_file_name(format!("{id}-{name}"))
    }

    /// Write the log over the marker; the id is the run's for good.
    pub fn write_log(mut self, messages: &[(String, Value)]) -> Result<PathBuf, RecordError> {
        write_mcap(&self.log, messages)?;
        self.written = true;
        Ok(self.log.clone())
    }
}

impl Drop for RunId {
    fn drop(&mut self) {
        if self.written {
            return;
        }
        let Some(dir) = self.log.parent() else {
            return;
        };
        let Some((id, _)) = self
            .log
            .file_name()
            .and_then(|f| f.to_str())
            .and_then(split_run_name)
        else {
            return;
        };
        if let Ok(rd) = std::fs::read_dir(dir) {
            for e in rd.filter_map(Result::ok) {
                let name = e.file_name().to_string_lossy().into_owned();
                if output_of(&name) == Some(id) {
                    let p = e.path();
                    let _ = if p.is_dir() {
                        std::fs::remove_dir_all(&p)
                    } else {
                        std::fs::remove_file(&p)
                    };
                }
            }
        }
        if std::fs::read(&self.log).is_ok_and(|b| reserved_by(&b).is_some()) {
            let _ = std::fs::remove_file(&self.log);
        }
    }
}

/// Remove from a runs folder (`<runs>/<study>/...`) what runs that never
/// finished left: a log name still holding its marker whose run died
/// (see [`shared_fs::abandoned`]), with that run's outputs, and abandoned
/// temporary files. Finished logs and the files of live runs stay.
pub fn gc_runs(runs: &Path) -> Result<Vec<(PathBuf, String)>, RecordError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RecordError::Io { path, source }
    };
    let mut removed = Vec::new();
    let mut folders = vec![runs.to_path_buf()];
    match std::fs::read_dir(runs) {
        Ok(rd) => folders.extend(rd.filter_map(Result::ok).map(|e| e.path()).filter(|p| {
            p.is_dir() && output_of(&p.file_name().unwrap_or_default().to_string_lossy()).is_none()
        })),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(removed),
        Err(e) => return Err(io(runs)(e)),
    }
    for folder in folders {
        let mut names: Vec<String> = std::fs::read_dir(&folder)
            .map_err(io(&folder))?
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        let now = shared_fs::folder_now(&folder).map_err(io(&folder))?;
        let mut dead_ids = Vec::new();
        for name in &names {
            let path = folder.join(name);
            if name.starts_with(shared_fs::PARTIAL_PREFIX) {
                if shared_fs::abandoned(&path, None, now) {
                    removed.push((path, "partial file of a run that died".to_string()));
                }
                continue;
            }
            if !name.ends_with(".mcap") {
                continue;
            }
            let Some(owner) = std::fs::read(&path).ok().and_then(|b| reserved_by(&b)) else {
                continue;
            };
            let text = format!("owner {owner}\n");
            if shared_fs::abandoned(&path, Some(&text), now) {
                removed.push((path, format!("log of a run that never finished ({owner})")));
                if let Some((id, ".mcap")) = split_run_name(name) {
                    dead_ids.push(id.to_string());
                }
            }
        }
        for name in &names {
            if output_of(name).is_some_and(|id| dead_ids.iter().any(|d| d == id)) {
                removed.push((
                    folder.join(name),
                    "output of a run that never finished".to_string(),
                ));
            }
        }
    }
    for (path, _) in &removed {
        let gone = if path.is_dir() {
            std::fs::remove_dir_all(path)
        } else {
            std::fs::remove_file(path)
        };
        match gone {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(path)(e)),
        }
    }
    Ok(removed)
}

/// Split a file name of a runs folder into the run id
/// (`YYYYMMDDTHHMMSSZ` or `YYYYMMDDTHHMMSSZ-N`) and the rest (`.mcap`,
/// `-peak.png`, `-diagnosis.mcap`, ...); `None` for other names.
pub fn split_run_name(name: &str) -> Option<(&str, &str)> {
    let b = name.as_bytes();
    let stamp_ok = b.len() >= 16
        && b[..8].iter().all(u8::is_ascii_digit)
        && b[8] == b'T'
        && b[9..15].iter().all(u8::is_ascii_digit)
        && b[15] == b'Z';
    if !stamp_ok {
        return None;
    }
    let mut end = 16;
    if b.get(16) == Some(&b'-') {
        let digits = b[17..].iter().take_while(|c| c.is_ascii_digit()).count();
        if digits > 0 && matches!(b.get(17 + digits), None | Some(b'.') | Some(b'-')) {
            end = 17 + digits;
        }
    }
    let rest = &name[end..];
    (rest.is_empty() || rest.starts_with('.') || rest.starts_with('-'))
        .then_some((&name[..end], rest))
}

/// The run id whose output `name` is (`<id>-<letter>...`, not itself a
/// log), if it is one.
pub fn output_of(name: &str) -> Option<&str> {
    let (id, rest) = split_run_name(name)?;
    let first = rest.strip_prefix('-')?.chars().next()?;
    (first.is_alphabetic() && !name.ends_with(".mcap")).then_some(id)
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
    fn run_names_split_into_id_and_rest() {
        let id = "20261221T134509Z";
        assert_eq!(split_run_name("20261221T134509Z.mcap"), Some((id, ".mcap")));
        assert_eq!(
            split_run_name("20261221T134509Z-12-peak.png"),
            Some(("20261221T134509Z-12", "-peak.png"))
        );
        assert_eq!(output_of("20261221T134509Z-peak.png"), Some(id));
        assert_eq!(output_of("20261221T134509Z-pressure"), Some(id));
        assert_eq!(output_of("20261221T134509Z-diagnosis.mcap"), None);
        assert_eq!(output_of("20261221T134509Z-2.mcap"), None);
        assert_eq!(
            output_of("20261221T134509Z-2-peak.png"),
            Some("20261221T134509Z-2")
        );
        assert_eq!(split_run_name("notes.txt"), None);
        assert_eq!(split_run_name("20261221T134509Zx"), None);
    }

    #[test]
    fn a_run_id_is_taken_once_and_an_unwritten_one_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let a = RunId::reserve(dir.path(), 1_797_071_400.0, ".mcap").unwrap();
        let b = RunId::reserve(dir.path(), 1_797_071_400.0, ".mcap").unwrap();
        assert_eq!(a.log(), dir.path().join("20261212T103000Z.mcap"));
        assert_eq!(b.log(), dir.path().join("20261212T103000Z-2.mcap"));
        assert_eq!(
            b.output("peak.png"),
            dir.path().join("20261212T103000Z-2-peak.png")
        );
        // a reserved log says so when read
        let err = read_mcap(a.log()).unwrap_err().to_string();
        assert!(err.contains("is not written yet"), "{err}");
        std::fs::write(a.output("peak.png"), b"png").unwrap();
        std::fs::write(b.output("peak.png"), b"png").unwrap();
        let log = b.write_log(&[("/claims".into(), json!({}))]).unwrap();
        drop(a);
        let mut names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(
            names,
            ["20261212T103000Z-2-peak.png", "20261212T103000Z-2.mcap"]
        );
        assert_eq!(read_mcap(&log).unwrap().len(), 1);
    }

    #[test]
    fn a_truncated_log_is_read_as_far_as_it_is_intact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let msgs: Vec<(String, Value)> = (0..200)
            .map(|i| {
                (
                    if i % 2 == 0 { "/metrics" } else { "/claims" }.to_string(),
                    json!({"case": format!("c{i}"), "metrics": {"x": i}}),
                )
            })
            .collect();
        write_mcap(&path, &msgs).unwrap();
        let whole = std::fs::read(&path).unwrap();
        let (all, cut) = read_log(&path).unwrap();
        assert_eq!((all.len(), cut), (200, None));
        for keep in [whole.len() * 2 / 3, whole.len() / 3] {
            std::fs::write(&path, &whole[..keep]).unwrap();
            assert!(
                read_mcap(&path).is_err(),
                "a cut log fails the strict reader"
            );
            let (got, cut) = read_log(&path).unwrap();
            let cut = cut.expect("reported as truncated");
            assert!(got.len() > 10 && got.len() < 200, "{} messages", got.len());
            assert_eq!(cut.messages, got.len());
            assert_eq!(cut.total_bytes, keep as u64);
            assert!(cut.intact_bytes <= keep as u64 && cut.intact_bytes > 0);
            for (g, (topic, body)) in got.iter().zip(&msgs) {
                assert_eq!((&g.topic, &g.body), (topic, body));
            }
            assert!(cut.to_string().contains("is lost"), "{cut}");
        }
        std::fs::write(&path, b"not a log").unwrap();
        assert!(read_log(&path).is_err());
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
