//! The module structure of `src/` (docs/architecture.md): the file-level
//! import graph has no cycles, no solver (`fe`, `contact`, `dea`) imports
//! the runner, reports, diagnosis or CLI, and no code outside `study/`
//! reads a study entity's fields by name.
//!
//! The graph is computed from the source text: every `use` path and every
//! inline `crate::`/`super::`/`self::` path of a file (comments, strings and
//! `#[cfg(test)]` items removed) is resolved to the deepest source file it
//! names. A folder's `mod.rs` and the files directly in that folder are one
//! module (the parent declares and re-exports its children, the children
//! share the parent's types), so arrows between them are not counted;
//! every other arrow is. Cost: reading `src/`, milliseconds.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The source without comments, string and char literals.
fn strip(s: &str) -> String {
    let b: Vec<char> = s.chars().collect();
    let mut out = String::with_capacity(s.len());
    let mut i = 0;
    let at = |i: usize, t: &str| t.chars().enumerate().all(|(k, c)| b.get(i + k) == Some(&c));
    while i < b.len() {
        if at(i, "//") {
            while i < b.len() && b[i] != '\n' {
                i += 1;
            }
        } else if at(i, "/*") {
            i += 2;
            while i < b.len() && !at(i, "*/") {
                i += 1;
            }
            i += 2;
        } else if b[i] == 'r'
            && (i == 0 || !(b[i - 1].is_alphanumeric() || b[i - 1] == '_'))
            && (b.get(i + 1) == Some(&'"') || b.get(i + 1) == Some(&'#'))
        {
            // raw string r#"..."#
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(b[i]);
                i += 1;
                continue;
            }
            j += 1;
            let end: String = std::iter::once('"')
                .chain(std::iter::repeat_n('#', hashes))
                .collect();
            while j < b.len() && !at(j, &end) {
                j += 1;
            }
            i = j + end.chars().count();
            out.push_str("\"\"");
        } else if b[i] == '"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != '"' {
                j += if b[j] == '\\' { 2 } else { 1 };
            }
            i = j + 1;
            out.push_str("\"\"");
        } else if b[i] == '\'' && b.get(i + 2) == Some(&'\'') {
            i += 3;
        } else if b[i] == '\'' && b.get(i + 1) == Some(&'\\') {
            let mut j = i + 3;
            while j < b.len() && b[j] != '\'' {
                j += 1;
            }
            i = j + 1;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    out
}

/// The source without `#[cfg(test)]` items.
fn drop_tests(mut s: String) -> String {
    while let Some(k) = s.find("#[cfg(test)]") {
        let rest = &s[k..];
        let (Some(brace), semi) = (rest.find('{'), rest.find(';')) else {
            s.truncate(k);
            break;
        };
        if semi.is_some_and(|x| x < brace) {
            s.replace_range(k..k + semi.unwrap() + 1, "");
            continue;
        }
        let mut depth = 0;
        let mut end = k + brace;
        for (j, c) in s[k + brace..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = k + brace + j;
                        break;
                    }
                }
                _ => {}
            }
        }
        s.replace_range(k..=end, "");
    }
    s
}

/// Expand `a::{b, c::{d, e}}` into `a::b`, `a::c::d`, `a::c::e`.
fn expand(t: &str) -> Vec<String> {
    let t: String = t.chars().filter(|c| !c.is_whitespace()).collect();
    let Some(i) = t.find('{') else {
        return vec![t];
    };
    let mut depth = 0;
    let mut j = i;
    for (k, c) in t[i..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    j = i + k;
                    break;
                }
            }
            _ => {}
        }
    }
    let (pre, inner, post) = (&t[..i], &t[i + 1..j], &t[j + 1..]);
    let mut parts = Vec::new();
    let (mut depth, mut cur) = (0, String::new());
    for c in inner.chars() {
        match c {
            ',' if depth == 0 => parts.push(std::mem::take(&mut cur)),
            '{' => {
                depth += 1;
                cur.push(c)
            }
            '}' => {
                depth -= 1;
                cur.push(c)
            }
            _ => cur.push(c),
        }
    }
    parts.push(cur);
    parts
        .into_iter()
        .filter(|p| !p.is_empty())
        .flat_map(|p| expand(&format!("{pre}{p}{post}")))
        .collect()
}

struct Tree {
    root: PathBuf,
}

impl Tree {
    /// The folder a file's child modules live in.
    fn module_dir(&self, f: &Path) -> PathBuf {
        let name = f.file_name().unwrap().to_str().unwrap();
        if ["mod.rs", "lib.rs", "main.rs"].contains(&name) {
            f.parent().unwrap().to_path_buf()
        } else {
            f.with_extension("")
        }
    }

    /// The file of the module whose folder is `d`.
    fn module_file(&self, d: &Path) -> Option<PathBuf> {
        if d == self.root {
            return Some(self.root.join("lib.rs"));
        }
        let f = d.with_extension("rs");
        if f.exists() {
            return Some(f);
        }
        let m = d.join("mod.rs");
        m.exists().then_some(m)
    }

    /// The deepest source file a path used in `f` names.
    fn resolve(&self, f: &Path, path: &str) -> Option<PathBuf> {
        let path = path.split(" as ").next().unwrap_or(path);
        let segs: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
        let first = *segs.first()?;
        let here = self.module_dir(f);
        let (mut d, rest) = match first {
            "crate" => (self.root.clone(), &segs[1..]),
            "super" => {
                let mut d = here.clone();
                let mut k = 0;
                while segs.get(k) == Some(&"super") {
                    d = d.parent()?.to_path_buf();
                    k += 1;
                }
                (d, &segs[k..])
            }
            "self" => (here.clone(), &segs[1..]),
            child if self.module_file(&here.join(child)).is_some() => (here.clone(), &segs[..]),
            _ => return None,
        };
        for s in rest {
            let next = d.join(s);
            if self.module_file(&next).is_some() {
                d = next;
            } else {
                break;
            }
        }
        self.module_file(&d)
    }
}

/// Whether `a` and `b` are a module and a child module of it: a folder's
/// `mod.rs` and a file directly in it, or (the other layout of the same
/// tree) `name.rs` and a file directly in the folder `name/`.
fn family(a: &Path, b: &Path) -> bool {
    let is_mod = |p: &Path| p.file_name().is_some_and(|n| n == "mod.rs");
    let parent_of = |p: &Path, c: &Path| !is_mod(p) && c.parent() == Some(&p.with_extension(""));
    (is_mod(a) && b.parent() == a.parent())
        || (is_mod(b) && a.parent() == b.parent())
        || parent_of(a, b)
        || parent_of(b, a)
}

/// Every file's imports (family arrows removed) and the stripped sources.
fn graph() -> (
    BTreeMap<PathBuf, BTreeSet<PathBuf>>,
    BTreeMap<PathBuf, String>,
) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let tree = Tree { root: root.clone() };
    let mut files = Vec::new();
    rust_files(&root, &mut files);
    let mut edges = BTreeMap::new();
    let mut sources = BTreeMap::new();
    for f in &files {
        let text = drop_tests(strip(&std::fs::read_to_string(f).unwrap()));
        let mut to = BTreeSet::new();
        let mut rest = String::new();
        let mut s = text.as_str();
        // `use` statements
        while let Some(k) = find_word(s, "use") {
            rest.push_str(&s[..k]);
            let end = s[k..].find(';').map_or(s.len(), |e| k + e);
            for p in expand(&s[k + 3..end]) {
                to.extend(tree.resolve(f, &p));
            }
            s = &s[(end + 1).min(s.len())..];
        }
        rest.push_str(s);
        // inline paths
        for start in ["crate::", "super::", "self::"] {
            let mut from = 0;
            while let Some(k) = rest[from..].find(start) {
                let k = from + k;
                from = k + start.len();
                if k > 0 {
                    let c = rest[..k].chars().last().unwrap();
                    if c.is_alphanumeric() || c == '_' {
                        continue;
                    }
                }
                let end = rest[k..]
                    .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                    .map_or(rest.len(), |e| k + e);
                to.extend(tree.resolve(f, &rest[k..end]));
            }
        }
        to.remove(f);
        to.retain(|t| !family(f, t));
        edges.insert(f.clone(), to);
        sources.insert(f.clone(), text);
    }
    (edges, sources)
}

/// The first `word` in `s` that stands alone.
fn find_word(s: &str, word: &str) -> Option<usize> {
    let mut from = 0;
    while let Some(k) = s[from..].find(word) {
        let k = from + k;
        let before = s[..k].chars().last();
        let after = s[k + word.len()..].chars().next();
        let alone = |c: Option<char>| c.is_none_or(|c| !(c.is_alphanumeric() || c == '_'));
        if alone(before) && alone(after) {
            return Some(k);
        }
        from = k + word.len();
    }
    None
}

fn short(p: &Path) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    p.strip_prefix(root).unwrap_or(p).display().to_string()
}

/// Strongly connected components with more than one file (Tarjan).
fn cycles(edges: &BTreeMap<PathBuf, BTreeSet<PathBuf>>) -> Vec<Vec<String>> {
    struct T<'a> {
        e: &'a BTreeMap<PathBuf, BTreeSet<PathBuf>>,
        index: BTreeMap<&'a Path, usize>,
        low: BTreeMap<&'a Path, usize>,
        stack: Vec<&'a Path>,
        on: BTreeSet<&'a Path>,
        next: usize,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(t: &mut T<'a>, v: &'a Path) {
        t.index.insert(v, t.next);
        t.low.insert(v, t.next);
        t.next += 1;
        t.stack.push(v);
        t.on.insert(v);
        for w in t.e.get(v).into_iter().flatten() {
            let w = w.as_path();
            if !t.index.contains_key(w) {
                visit(t, w);
                let lw = t.low[w];
                let lv = t.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if t.on.contains(w) {
                let iw = t.index[w];
                let lv = t.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if t.low[v] == t.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = t.stack.pop().unwrap();
                t.on.remove(w);
                comp.push(short(w));
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                t.out.push(comp);
            }
        }
    }
    let mut t = T {
        e: edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !t.index.contains_key(v.as_path()) {
            visit(&mut t, v);
        }
    }
    t.out
}

fn top(p: &Path) -> String {
    let s = short(p);
    let mut parts = s.split('/');
    parts.next(); // src
    parts
        .next()
        .unwrap_or("")
        .trim_end_matches(".rs")
        .to_string()
}

#[test]
fn the_import_graph_has_no_cycles() {
    let (edges, _) = graph();
    assert!(edges.len() > 50, "{} files", edges.len());
    // the resolver finds real arrows (a sample known to exist)
    let runner_stages = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/runner/stages.rs");
    assert!(
        edges[&runner_stages].iter().any(|t| top(t) == "specimen"),
        "runner/stages.rs imports the specimens"
    );
    let found = cycles(&edges);
    let new: Vec<&Vec<String>> = found
        .iter()
        .filter(|c| !KNOWN_CYCLES.iter().any(|k| k == c))
        .collect();
    assert!(new.is_empty(), "import cycles between files: {new:?}");
    // a listed cycle that is gone must leave the list
    for k in KNOWN_CYCLES {
        assert!(
            found.iter().any(|c| c == k),
            "{k:?} is no longer a cycle: remove it from KNOWN_CYCLES"
        );
    }
}

/// Cycles with an owner working on them, each listed until it is removed
/// (the test fails on any other cycle, and on a listed one that is gone).
/// None at present.
const KNOWN_CYCLES: &[&[&str]] = &[];

#[test]
fn solvers_import_nothing_above_them() {
    let (edges, _) = graph();
    let mut up = Vec::new();
    for (f, to) in &edges {
        if ["fe", "contact", "dea"].contains(&top(f).as_str()) {
            for t in to {
                if ["runner", "report", "diagnosis", "cli", "record"].contains(&top(t).as_str()) {
                    up.push(format!("{} -> {}", short(f), short(t)));
                }
            }
        }
    }
    assert!(up.is_empty(), "solvers importing upwards: {up:?}");
}

/// Stages read typed inputs (`study::typed`); only `study/` reads an
/// entity's fields by name.
#[test]
fn only_the_study_reads_entity_fields() {
    let (_, sources) = graph();
    let mut found = Vec::new();
    for (f, text) in &sources {
        if top(f) == "study" {
            continue;
        }
        for accessor in [".number(", ".text(", ".vector(", ".flag("] {
            // the string literal inside the call was stripped to `""`
            let call = format!("{accessor}\"\")");
            if text.contains(&call) {
                found.push(format!("{}: {accessor}…", short(f)));
            }
        }
    }
    assert!(
        found.is_empty(),
        "entity fields read outside study/: {found:?}"
    );
}

/// Every file of `tests/` is a module of the one test binary
/// (`tests/suite.rs`, with `autotests = false` in `Cargo.toml`): a file
/// left out would never be built or run.
#[test]
fn every_test_file_is_in_the_suite() {
    let tests = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let suite = std::fs::read_to_string(tests.join("suite.rs")).unwrap();
    let declared: BTreeSet<String> = suite
        .lines()
        .filter_map(|l| l.trim().strip_prefix("mod "))
        .filter_map(|l| l.strip_suffix(';'))
        .map(str::to_string)
        .collect();
    let mut missing = Vec::new();
    for entry in std::fs::read_dir(&tests).unwrap() {
        let path = entry.unwrap().path();
        let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        let is_module = (path.extension().is_some_and(|e| e == "rs") && stem != "suite")
            || path.join("mod.rs").is_file();
        if is_module && !declared.contains(stem) {
            missing.push(stem.to_string());
        }
    }
    missing.sort();
    assert!(
        missing.is_empty(),
        "test files not declared in tests/suite.rs (add `mod NAME;`): {missing:?}"
    );
    let cargo =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml")).unwrap();
    assert!(
        cargo.contains("autotests = false"),
        "Cargo.toml builds tests/*.rs as binaries of their own"
    );
}
