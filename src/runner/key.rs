//! Content keys: a blake3 hash of a canonical, type-tagged encoding of a
//! stage's inputs, the keys of the stages it depends on, the bytes of its
//! input files and the version of its code.
//!
//! The encoding tags every value with its type and length, writes floats by
//! bit pattern and map entries in sorted order, so `1` and `1.0` differ, a
//! number never collides with a string, and field order does not matter.

use serde::{Deserialize, Serialize};
use std::fmt;

/// A 32-byte content key.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Key(#[serde(with = "hex32")] pub [u8; 32]);

impl Key {
    /// Lower-case hex, 64 characters.
    pub fn hex(&self) -> String {
        blake3::Hash::from_bytes(self.0).to_hex().to_string()
    }

    /// The first 12 hex characters, for tables.
    pub fn short(&self) -> String {
        self.hex()[..12].to_string()
    }

    /// Parse 64 hex characters.
    pub fn from_hex(s: &str) -> Option<Key> {
        blake3::Hash::from_hex(s).ok().map(|h| Key(*h.as_bytes()))
    }
}

impl fmt::Debug for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Key({})", self.short())
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.hex())
    }
}

mod hex32 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(k: &[u8; 32], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&blake3::Hash::from_bytes(*k).to_hex())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[u8; 32], D::Error> {
        let s = String::deserialize(d)?;
        blake3::Hash::from_hex(s.as_str())
            .map(|h| *h.as_bytes())
            .map_err(serde::de::Error::custom)
    }
}

/// Everything a stage key is made of.
pub struct KeyInputs<'a> {
    /// Stage name (`geometry`, `mesh`, ...).
    pub stage: &'a str,
    /// Version of the code that computes the stage.
    pub salt: &'a str,
    /// The stage's own parameters after unit normalisation.
    pub params: &'a serde_json::Value,
    /// Keys of the stages it depends on, in order.
    pub upstream: &'a [Key],
    /// Bytes of every input file, in order.
    pub files: &'a [Vec<u8>],
}

/// Compute a stage key.
pub fn stage_key(k: &KeyInputs<'_>) -> Key {
    let mut h = blake3::Hasher::new();
    h.update(b"arthro stage key v1\0");
    put_str(&mut h, k.stage);
    put_str(&mut h, k.salt);
    encode(&mut h, k.params);
    h.update(&(k.upstream.len() as u64).to_le_bytes());
    for u in k.upstream {
        h.update(&u.0);
    }
    h.update(&(k.files.len() as u64).to_le_bytes());
    for f in k.files {
        h.update(&(f.len() as u64).to_le_bytes());
        h.update(f);
    }
    Key(*h.finalize().as_bytes())
}

/// The canonical bytes of a value (exposed for tests and debugging).
pub fn canonical_bytes(v: &serde_json::Value) -> Vec<u8> {
    struct Collect(Vec<u8>);
    impl Sink for Collect {
        fn put(&mut self, b: &[u8]) {
            self.0.extend_from_slice(b);
        }
    }
    let mut c = Collect(Vec::new());
    encode(&mut c, v);
    c.0
}

trait Sink {
    fn put(&mut self, b: &[u8]);
}

impl Sink for blake3::Hasher {
    fn put(&mut self, b: &[u8]) {
        self.update(b);
    }
}

fn put_str(s: &mut impl Sink, text: &str) {
    s.put(&(text.len() as u64).to_le_bytes());
    s.put(text.as_bytes());
}

fn encode(s: &mut impl Sink, v: &serde_json::Value) {
    use serde_json::Value as V;
    match v {
        V::Null => s.put(b"n"),
        V::Bool(b) => s.put(if *b { b"t" } else { b"f" }),
        V::Number(n) => {
            if let Some(u) = n.as_u64() {
                s.put(b"u");
                s.put(&u.to_le_bytes());
            } else if let Some(i) = n.as_i64() {
                s.put(b"i");
                s.put(&i.to_le_bytes());
            } else {
                s.put(b"d");
                // Normalise -0.0 to 0.0: they compute the same results.
                let x = n.as_f64().unwrap_or(f64::NAN);
                let x = if x == 0.0 { 0.0 } else { x };
                s.put(&x.to_bits().to_le_bytes());
            }
        }
        V::String(t) => {
            s.put(b"s");
            put_str(s, t);
        }
        V::Array(items) => {
            s.put(b"l");
            s.put(&(items.len() as u64).to_le_bytes());
            for it in items {
                encode(s, it);
            }
        }
        V::Object(map) => {
            // serde_json's map is ordered by key (no preserve_order feature),
            // but sort anyway so the encoding never depends on it.
            let mut entries: Vec<_> = map.iter().collect();
            entries.sort_by(|a, b| a.0.cmp(b.0));
            s.put(b"m");
            s.put(&(entries.len() as u64).to_le_bytes());
            for (k, val) in entries {
                put_str(s, k);
                encode(s, val);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn key(params: serde_json::Value) -> Key {
        stage_key(&KeyInputs {
            stage: "geometry",
            salt: "v",
            params: &params,
            upstream: &[],
            files: &[],
        })
    }

    #[test]
    fn types_do_not_collide() {
        assert_ne!(key(json!({"a": 1})), key(json!({"a": 1.0})));
        assert_ne!(key(json!({"a": 1})), key(json!({"a": "1"})));
        assert_ne!(key(json!({"a": [1, 2]})), key(json!({"a": [[1], 2]})));
        assert_ne!(key(json!({"ab": "c"})), key(json!({"a": "bc"})));
        assert_eq!(key(json!({"a": 1, "b": 2})), key(json!({"b": 2, "a": 1})));
        assert_eq!(key(json!({"a": 0.0})), key(json!({"a": -0.0})));
    }

    #[test]
    fn every_part_matters() {
        let p = json!({"x": 1.5});
        let base = KeyInputs {
            stage: "mesh",
            salt: "v1",
            params: &p,
            upstream: &[],
            files: &[],
        };
        let k0 = stage_key(&base);
        assert_ne!(k0, stage_key(&KeyInputs { salt: "v2", ..base }));
        assert_ne!(
            k0,
            stage_key(&KeyInputs {
                stage: "solve",
                ..base
            })
        );
        let up = [Key([7; 32])];
        assert_ne!(
            k0,
            stage_key(&KeyInputs {
                upstream: &up,
                ..base
            })
        );
        let files = [b"abc".to_vec()];
        assert_ne!(
            k0,
            stage_key(&KeyInputs {
                files: &files,
                ..base
            })
        );
        assert_eq!(Key::from_hex(&k0.hex()), Some(k0));
    }
}
