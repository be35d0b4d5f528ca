//! Hashes the source of every module (file and folder) so every cache key carries the
//! version of the code that computes its stage (see `runner::salt`).

use std::fs;
use std::path::Path;

fn hash_tree(path: &Path, hasher: &mut blake3::Hasher) {
    if path.is_dir() {
        let mut entries: Vec<_> = fs::read_dir(path)
            .map(|rd| rd.filter_map(Result::ok).map(|e| e.path()).collect())
            .unwrap_or_default();
        entries.sort();
        for e in entries {
            hash_tree(&e, hasher);
        }
    } else if let Ok(bytes) = fs::read(path) {
        let name = path.to_string_lossy().replace('\\', "/");
        hasher.update(&(name.len() as u64).to_le_bytes());
        hasher.update(name.as_bytes());
        hasher.update(&(bytes.len() as u64).to_le_bytes());
        hasher.update(&bytes);
    }
}

/// Every file and folder below `path`, sorted, folders included.
fn walk(path: &Path, out: &mut Vec<std::path::PathBuf>) {
    out.push(path.to_path_buf());
    if path.is_dir() {
        let mut entries: Vec<_> = fs::read_dir(path)
            .map(|rd| rd.filter_map(Result::ok).map(|e| e.path()).collect())
            .unwrap_or_default();
        entries.sort();
        for e in entries {
            walk(&e, out);
        }
    }
}

fn main() {
    let mut rows = Vec::new();
    let mut entries = Vec::new();
    walk(Path::new("src"), &mut entries);
    entries.push(Path::new("grammar").to_path_buf());
    entries.push(Path::new("Cargo.lock").to_path_buf());
    for e in &entries {
        let mut h = blake3::Hasher::new();
        hash_tree(e, &mut h);
        let name = e.to_string_lossy().replace('\\', "/");
        let name = name.trim_end_matches(".rs").to_string();
        rows.push(format!(
            "    (\"{name}\", \"{}\"),\n",
            h.finalize().to_hex()
        ));
    }
    let out = std::env::var("OUT_DIR").expect("OUT_DIR set by cargo");
    let code = format!(
        "/// blake3 of each top-level source module, `Cargo.lock` and the grammar.\npub const SOURCE_HASHES: &[(&str, &str)] = &[\n{}];\n",
        rows.concat()
    );
    fs::write(Path::new(&out).join("source_hashes.rs"), code).expect("write source hashes");
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=grammar");
    println!("cargo:rerun-if-changed=Cargo.lock");
}
