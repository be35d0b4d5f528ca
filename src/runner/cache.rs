//! The content-addressed store of stage outputs.
//!
//! One file per entry, `<root>/<stage>/<key>.entry`, written to a temporary
//! file in the same folder and renamed into place, so a reader never sees a
//! half-written entry. Each entry ends with a blake3 checksum of everything
//! before it and repeats its own key; an entry that fails either check is
//! reported as corrupt, and the runner recomputes it.
//!
//! A stage being computed is *claimed* by `<root>/<stage>/<key>.claim`
//! ([`Cache::claim`], [`crate::shared_fs::claim`]): other runs on the same
//! cache, on this machine or another one sharing the folder, wait for it
//! and read the entry instead of computing it again; the claim of a
//! killed run is taken over once it is stale. [`Cache::gc`] removes what
//! killed runs leave: stale claims and temporary files.
//!
//! Layout: magic (16 bytes) ‖ key (32) ‖ meta length (u64 LE) ‖ meta JSON ‖
//! payload length (u64 LE) ‖ payload ‖ blake3 of all the above (32).

use super::key::Key;
use serde::{Deserialize, Serialize};
use std::fs;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 16] = b"arthro-cache-v1\n";

/// What an entry says about itself (small; read with every hit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EntryMeta {
    /// Stage name.
    pub stage: String,
    /// The code-version salt it was computed with.
    pub salt: String,
    /// The stage's summary (recorded in the run log).
    pub summary: serde_json::Value,
    /// Metrics the stage produced, SI.
    pub metrics: crate::measure::Metrics,
}

/// A verified entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The key it is stored under.
    pub key: Key,
    /// Its metadata.
    pub meta: EntryMeta,
    /// The stage's full output, as the stage serialised it.
    pub payload: Vec<u8>,
}

/// Why an entry could not be used.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// Reading or writing the store failed.
    #[error("cache I/O at {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The entry exists but is damaged or truncated.
    #[error("corrupt cache entry {path}: {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// The result of a lookup.
#[derive(Debug)]
pub enum Lookup {
    /// A verified entry.
    Hit(Entry),
    /// No entry.
    Miss,
    /// An entry exists but failed verification (it will be recomputed).
    Corrupt(String),
}

/// A cache folder.
#[derive(Debug, Clone)]
pub struct Cache {
    root: PathBuf,
}

/// What a file of the store is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// `<key>.entry`.
    Entry(Key),
    /// A claim on a stage being computed, `<key>.claim`.
    Claim,
    /// A temporary file being written (or left by a killed run).
    Partial,
    /// Anything else.
    Other,
}

/// One file as listed by `arthro cache ls`.
#[derive(Debug, Clone, PartialEq)]
pub struct Listed {
    /// Stage folder.
    pub stage: String,
    /// What the file is.
    pub kind: FileKind,
    /// File size.
    pub bytes: u64,
    /// The file.
    pub path: PathBuf,
}

/// A file `gc` removed, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Removed {
    /// The file.
    pub path: PathBuf,
    /// Why it went.
    pub reason: String,
}

impl Cache {
    /// A cache rooted at `root` (created on first write).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Cache { root: root.into() }
    }

    /// The root folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    fn path(&self, stage: &str, key: &Key) -> PathBuf {
        self.root.join(stage).join(format!("{}.entry", key.hex()))
    }

    /// Look up and verify an entry.
    pub fn get(&self, stage: &str, key: &Key) -> Lookup {
        let path = self.path(stage, key);
        let bytes = match fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Lookup::Miss,
            Err(e) => return Lookup::Corrupt(format!("{}: {e}", path.display())),
        };
        match decode(&bytes) {
            Ok(entry) if entry.key == *key && entry.meta.stage == stage => Lookup::Hit(entry),
            Ok(_) => Lookup::Corrupt(format!("{}: stored under the wrong key", path.display())),
            Err(reason) => Lookup::Corrupt(format!("{}: {reason}", path.display())),
        }
    }

    /// Store an entry atomically (temporary file, then rename).
    pub fn put(&self, entry: &Entry) -> Result<(), CacheError> {
        let dir = self.root.join(&entry.meta.stage);
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| CacheError::Io { path, source }
        };
        fs::create_dir_all(&dir).map_err(io(&dir))?;
        let bytes = encode(entry);
        let dest = self.path(&entry.meta.stage, &entry.key);
        crate::shared_fs::write_atomic(&dest, &bytes).map_err(io(&dest))?;
        Ok(())
    }

    /// Every file in the stage folders of the store (not the executor's
    /// `.slurm/` folder of task files and job logs).
    pub fn list(&self) -> Result<Vec<Listed>, CacheError> {
        let mut out = Vec::new();
        let stages = match fs::read_dir(&self.root) {
            Ok(rd) => rd,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
            Err(source) => {
                return Err(CacheError::Io {
                    path: self.root.clone(),
                    source,
                });
            }
        };
        for stage in stages.filter_map(Result::ok) {
            // `.slurm/` holds the executor's task files and job logs
            if stage.file_name().to_string_lossy().starts_with('.') {
                continue;
            }
            let Ok(files) = fs::read_dir(stage.path()) else {
                continue;
            };
            for f in files.filter_map(Result::ok) {
                if f.file_type().is_ok_and(|t| t.is_dir()) {
                    continue;
                }
                let path = f.path();
                let name = f.file_name().to_string_lossy().to_string();
                let kind = if name.starts_with(crate::shared_fs::PARTIAL_PREFIX) {
                    FileKind::Partial
                } else if let Some(key) = name.strip_suffix(".entry").and_then(Key::from_hex) {
                    FileKind::Entry(key)
                } else if name
                    .strip_suffix(".claim")
                    .and_then(Key::from_hex)
                    .is_some()
                {
                    FileKind::Claim
                } else {
                    FileKind::Other
                };
                let bytes = f.metadata().map(|m| m.len()).unwrap_or(0);
                out.push(Listed {
                    stage: stage.file_name().to_string_lossy().to_string(),
                    kind,
                    bytes,
                    path,
                });
            }
        }
        out.sort_by(|a, b| a.path.cmp(&b.path));
        Ok(out)
    }

    /// Claim the computation of a stage's entry (see [`crate::shared_fs::claim`]).
    pub fn claim(&self, stage: &str, key: &Key) -> Result<crate::shared_fs::Claimed, CacheError> {
        let path = self.root.join(stage).join(format!("{}.claim", key.hex()));
        crate::shared_fs::claim(&path).map_err(|source| CacheError::Io { path, source })
    }

    /// Remove what no run will use: entries that fail verification or
    /// whose code-version salt `current(stage, salt)` rejects, and claims,
    /// temporary and unknown files left by runs that died (see
    /// [`crate::shared_fs::abandoned`]). Files of live runs stay.
    pub fn gc(&self, current: &dyn Fn(&str, &str) -> bool) -> Result<Vec<Removed>, CacheError> {
        let mut removed = Vec::new();
        let list = self.list()?;
        let now = if list.is_empty() {
            std::time::SystemTime::now()
        } else {
            crate::shared_fs::folder_now(&self.root).map_err(|source| CacheError::Io {
                path: self.root.clone(),
                source,
            })?
        };
        for l in list {
            let reason = match l.kind {
                FileKind::Entry(key) => match self.get(&l.stage, &key) {
                    Lookup::Hit(e) if current(&e.meta.stage, &e.meta.salt) => None,
                    Lookup::Hit(_) => Some("made by another code version".to_string()),
                    Lookup::Miss => None,
                    Lookup::Corrupt(r) => Some(r),
                },
                FileKind::Claim => {
                    let text = fs::read_to_string(&l.path).unwrap_or_default();
                    crate::shared_fs::abandoned(&l.path, Some(&text), now).then(|| {
                        format!(
                            "claim of a run that died ({})",
                            crate::shared_fs::owner_in(&text).unwrap_or("owner unknown")
                        )
                    })
                }
                FileKind::Partial | FileKind::Other => {
                    crate::shared_fs::abandoned(&l.path, None, now).then(|| {
                        if l.kind == FileKind::Partial {
                            "partial file of a run that died".to_string()
                        } else {
                            "not a cache file".to_string()
                        }
                    })
                }
            };
            if let Some(reason) = reason {
                match fs::remove_file(&l.path) {
                    Ok(()) => removed.push(Removed {
                        path: l.path,
                        reason,
                    }),
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(source) => {
                        return Err(CacheError::Io {
                            path: l.path,
                            source,
                        });
                    }
                }
            }
        }
        Ok(removed)
    }

    /// Remove the whole store.
    pub fn clear(&self) -> Result<(), CacheError> {
        match fs::remove_dir_all(&self.root) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(source) => Err(CacheError::Io {
                path: self.root.clone(),
                source,
            }),
        }
    }
}

fn encode(e: &Entry) -> Vec<u8> {
    let meta = serde_json::to_vec(&e.meta).expect("entry metadata serialises");
    let mut out = Vec::with_capacity(16 + 32 + 16 + meta.len() + e.payload.len() + 32);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&e.key.0);
    out.extend_from_slice(&(meta.len() as u64).to_le_bytes());
    out.extend_from_slice(&meta);
    out.extend_from_slice(&(e.payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&e.payload);
    let sum = blake3::hash(&out);
    out.extend_from_slice(sum.as_bytes());
    out
}

fn decode(bytes: &[u8]) -> Result<Entry, String> {
    if bytes.len() < 16 + 32 + 8 + 8 + 32 {
        return Err(format!("truncated ({} bytes)", bytes.len()));
    }
    if &bytes[..16] != MAGIC {
        return Err("not an arthro cache entry (bad magic)".into());
    }
    let (body, sum) = bytes.split_at(bytes.len() - 32);
    if blake3::hash(body).as_bytes() != sum {
        return Err("checksum mismatch (damaged or truncated)".into());
    }
    let mut key = [0u8; 32];
    key.copy_from_slice(&body[16..48]);
    let mut at = 48;
    let mut take = |n: usize| -> Result<&[u8], String> {
        let s = body.get(at..at + n).ok_or("lengths run past the end")?;
        at += n;
        Ok(s)
    };
    let len = |b: &[u8]| u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize;
    let meta_len = len(take(8)?);
    let meta: EntryMeta =
        serde_json::from_slice(take(meta_len)?).map_err(|e| format!("bad metadata: {e}"))?;
    let payload_len = len(take(8)?);
    let payload = take(payload_len)?.to_vec();
    if at != body.len() {
        return Err("trailing bytes".into());
    }
    Ok(Entry {
        key: Key(key),
        meta,
        payload,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry() -> Entry {
        Entry {
            key: Key([3; 32]),
            meta: EntryMeta {
                stage: "geometry".into(),
                salt: "s".into(),
                summary: serde_json::json!({"a": 1}),
                metrics: [("x".to_string(), 1.5)].into_iter().collect(),
            },
            payload: b"payload".to_vec(),
        }
    }

    #[test]
    fn round_trip_and_corruption_is_detected() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let e = entry();
        assert!(matches!(cache.get("geometry", &e.key), Lookup::Miss));
        cache.put(&e).unwrap();
        let Lookup::Hit(got) = cache.get("geometry", &e.key) else {
            panic!()
        };
        assert_eq!(got, e);
        // Truncate: detected.
        let path = cache.path("geometry", &e.key);
        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
        assert!(matches!(cache.get("geometry", &e.key), Lookup::Corrupt(_)));
        // Flip one payload byte: detected.
        let mut bad = bytes.clone();
        let i = bad.len() - 40;
        bad[i] ^= 1;
        fs::write(&path, &bad).unwrap();
        assert!(matches!(cache.get("geometry", &e.key), Lookup::Corrupt(_)));
        // A valid entry copied under another key: detected.
        fs::write(&path, &bytes).unwrap();
        let other = Key([4; 32]);
        fs::copy(&path, cache.path("geometry", &other)).unwrap();
        assert!(matches!(cache.get("geometry", &other), Lookup::Corrupt(_)));
        assert_eq!(cache.list().unwrap().len(), 2);
        // gc: the copy under the wrong key goes, the good entry stays
        let removed = cache.gc(&|_, _| true).unwrap();
        assert_eq!(removed.len(), 1, "{removed:?}");
        assert!(removed[0].reason.contains("wrong key"), "{removed:?}");
        let removed = cache.gc(&|_, salt| salt != "s").unwrap();
        assert_eq!(removed[0].reason, "made by another code version");
        cache.put(&e).unwrap();
        cache.clear().unwrap();
        assert!(cache.list().unwrap().is_empty());
    }
}
