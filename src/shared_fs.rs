//! What arthro needs from a folder that several processes, or several
//! machines on a network filesystem (NFS, Lustre, GPFS), write at once.
//!
//! Only two filesystem operations are relied on, both atomic on every
//! such filesystem: *create-new* (`O_CREAT | O_EXCL`: exactly one of
//! several creators of one name succeeds) and *rename within one folder*
//! (a reader sees the old file or the new one, never a mix). No `flock`.
//!
//! * [`write_atomic`] writes a whole file under a temporary name
//!   (`.partial-<owner>-<n>`) and renames it into place; files follow the
//!   process's umask (0644 under umask 022), as any other tool's would.
//! * [`reserve`] takes a fresh name (`<stem>.mcap`, `<stem>-2.mcap`, ...)
//!   by create-new, never by check-then-create.
//! * [`Owner`] names this process (host, pid, a random nonce); files it
//!   holds open-ended (claims, reservations, partial files) are kept
//!   fresh by the [`heartbeat`] thread, which touches them every
//!   [`heartbeat_every`]. Another process judges such a file *stale* when
//!   its owner is a dead process on the same host, or when it has not
//!   been touched for [`stale_after`], measured against the folder's own
//!   clock ([`folder_now`]), so clocks that differ between machines do
//!   not matter.

use std::collections::BTreeSet;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, SystemTime};

/// The prefix of every temporary file arthro writes before renaming it.
pub const PARTIAL_PREFIX: &str = ".partial-";

/// The default time after which an untouched claim, reservation or
/// partial file counts as abandoned; `ARTHRO_STALE_SECS` overrides it.
/// Two minutes is well past a network filesystem's attribute cache (NFS
/// caches file times up to 60 s by default).
pub const DEFAULT_STALE_SECS: u64 = 120;

/// The time after which an untouched file of another process is stale
/// (`ARTHRO_STALE_SECS`, default [`DEFAULT_STALE_SECS`], at least 1 s).
pub fn stale_after() -> Duration {
    static STALE: OnceLock<Duration> = OnceLock::new();
    *STALE.get_or_init(|| {
        let secs = std::env::var("ARTHRO_STALE_SECS")
            .ok()
            .and_then(|s| s.trim().parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 1.0)
            .unwrap_or(DEFAULT_STALE_SECS as f64);
        Duration::from_secs_f64(secs)
    })
}

/// How often the heartbeat touches the files it keeps fresh: a sixth of
/// [`stale_after`], so a file is touched several times before anyone may
/// judge it stale.
pub fn heartbeat_every() -> Duration {
    stale_after() / 6
}

/// A process that holds files in a shared folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Owner {
    /// Host name (characters outside `[A-Za-z0-9.]` replaced by `_`).
    pub host: String,
    /// Process id on that host.
    pub pid: u32,
    /// Random, so that a reused pid is another owner.
    pub nonce: String,
}

impl Owner {
    /// This process.
    pub fn me() -> &'static Owner {
        static ME: OnceLock<Owner> = OnceLock::new();
        ME.get_or_init(|| {
            let pid = std::process::id();
            let mut h = blake3::Hasher::new();
            h.update(&pid.to_le_bytes());
            let now = SystemTime::now()
                .duration_since(SystemTime::UNIX_EPOCH)
                .unwrap_or_default();
            h.update(&now.as_nanos().to_le_bytes());
            // the address of a stack value adds the process's ASLR entropy
            let local = 0u8;
            h.update(&(std::ptr::addr_of!(local) as usize).to_le_bytes());
            Owner {
                host: host_name(),
                pid,
                nonce: h.finalize().to_hex()[..8].to_string(),
            }
        })
    }

    /// `host_pid_nonce`: a file-name-safe id (the host has no `_`).
    pub fn id(&self) -> String {
        format!("{}_{}_{}", self.host, self.pid, self.nonce)
    }

    /// Parse an [`Owner::id`].
    pub fn parse(id: &str) -> Option<Owner> {
        let mut parts = id.rsplitn(3, '_');
        let nonce = parts.next()?;
        let pid = parts.next()?.parse().ok()?;
        let host = parts.next()?;
        if host.is_empty() || nonce.is_empty() || !nonce.chars().all(|c| c.is_ascii_hexdigit()) {
            return None;
        }
        Some(Owner {
            host: host.to_string(),
            pid,
            nonce: nonce.to_string(),
        })
    }

    /// The owner is a process of this host that no longer runs (on hosts
    /// without `/proc` this is never known, and only the heartbeat tells).
    pub fn is_dead_here(&self) -> bool {
        if self.host != Owner::me().host {
            return false;
        }
        if *self == *Owner::me() {
            return false;
        }
        if !Path::new("/proc/self").exists() {
            return false;
        }
        match fs::read_to_string(format!("/proc/{}/stat", self.pid)) {
            // the state follows the command name in parentheses
            Ok(stat) => stat
                .rsplit_once(')')
                .and_then(|(_, rest)| rest.split_whitespace().next())
                .is_some_and(|state| state == "Z" || state == "X"),
            Err(_) => true,
        }
    }
}

fn host_name() -> String {
    let raw = fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_default();
    let clean: String = raw
        .trim()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if clean.is_empty() {
        "localhost".into()
    } else {
        clean
    }
}

/// The owner named in a temporary file's name (`.partial-<owner>-<n>...`).
pub fn partial_owner(file_name: &str) -> Option<Owner> {
    let rest = file_name.strip_prefix(PARTIAL_PREFIX)?;
    let (id, _) = rest.rsplit_once('-')?;
    Owner::parse(id)
}

/// A fresh temporary name in `dir` for this process.
fn partial_path(dir: &Path, suffix: &str) -> PathBuf {
    static N: AtomicU64 = AtomicU64::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    dir.join(format!("{PARTIAL_PREFIX}{}-{n}{suffix}", Owner::me().id()))
}

/// Create `path` only if no file of that name exists, with `bytes` in it.
/// `Ok(false)` when the name is taken. The file follows the umask.
pub fn create_new(path: &Path, bytes: &[u8]) -> io::Result<bool> {
    match OpenOptions::new().write(true).create_new(true).open(path) {
        Ok(mut f) => {
            f.write_all(bytes)?;
            f.sync_all()?;
            Ok(true)
        }
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => Ok(false),
        Err(e) => Err(e),
    }
}

/// Write `bytes` to `path` whole or not at all: a temporary file in the
/// same folder (kept fresh by the heartbeat while it is written), synced,
/// then renamed over `path`. The folder is made if missing. Files and
/// folders follow the umask.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    fs::create_dir_all(dir)?;
    let suffix = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = partial_path(dir, &suffix);
    let _beat = heartbeat().keep(&tmp);
    let written = (|| {
        let mut f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)
    })();
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written
}

/// Take the first free name `<stem><suffix>`, `<stem>-2<suffix>`,
/// `<stem>-3<suffix>`, ... in `dir` by create-new, writing `marker` into
/// it. Two processes never get the same name.
pub fn reserve(dir: &Path, stem: &str, suffix: &str, marker: &[u8]) -> io::Result<PathBuf> {
    fs::create_dir_all(dir)?;
    for n in 1..=100_000u32 {
        let name = if n == 1 {
            format!("{stem}{suffix}")
        } else {
            format!("{stem}-{n}{suffix}")
        };
        let path = dir.join(name);
        if create_new(&path, marker)? {
            return Ok(path);
        }
    }
    Err(io::Error::other(format!(
        "no free name {stem}-N{suffix} in {}",
        dir.display()
    )))
}

/// The folder's own "now": the modification time of a file this process
/// just touched in `dir` (the file server's clock on a network
/// filesystem, so another machine's skewed clock does not matter).
pub fn folder_now(dir: &Path) -> io::Result<SystemTime> {
    fs::create_dir_all(dir)?;
    let probe = dir.join(format!(".clock-{}", Owner::me().id()));
    let f = OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .open(&probe)?;
    f.set_modified(SystemTime::now())?;
    let t = f.metadata()?.modified()?;
    drop(f);
    let _ = fs::remove_file(&probe);
    Ok(t)
}

/// How long ago `path` was last touched, by the clock `now` (zero when
/// its time is ahead of `now`); `None` when it does not exist.
pub fn untouched_for(path: &Path, now: SystemTime) -> Option<Duration> {
    let modified = fs::metadata(path).ok()?.modified().ok()?;
    Some(now.duration_since(modified).unwrap_or_default())
}

/// Whether a file held by `owner` (if known), last touched `age` ago, is
/// abandoned: its owner is a dead process on this host, or nobody has
/// touched it for [`stale_after`].
pub fn is_stale(owner: Option<&Owner>, age: Duration) -> bool {
    owner.is_some_and(Owner::is_dead_here) || age >= stale_after()
}

/// The files this process keeps fresh (see [`heartbeat`]).
pub struct Heartbeat {
    files: Mutex<BTreeSet<PathBuf>>,
}

/// The process's heartbeat: a background thread, started on first use,
/// that touches every file registered with [`Heartbeat::keep`] each
/// [`heartbeat_every`].
pub fn heartbeat() -> &'static Heartbeat {
    static BEAT: OnceLock<&'static Heartbeat> = OnceLock::new();
    BEAT.get_or_init(|| {
        let beat: &'static Heartbeat = Box::leak(Box::new(Heartbeat {
            files: Mutex::new(BTreeSet::new()),
        }));
        let _ = std::thread::Builder::new()
            .name("arthro-heartbeat".into())
            .spawn(move || {
                loop {
                    std::thread::sleep(heartbeat_every());
                    beat.touch_all();
                }
            });
        beat
    })
}

impl Heartbeat {
    /// Keep `path` fresh until the returned guard is dropped.
    pub fn keep(&'static self, path: &Path) -> Beating {
        if let Ok(mut f) = self.files.lock() {
            f.insert(path.to_path_buf());
        }
        Beating {
            beat: self,
            path: path.to_path_buf(),
        }
    }

    fn touch_all(&self) {
        let files: Vec<PathBuf> = match self.files.lock() {
            Ok(f) => f.iter().cloned().collect(),
            Err(_) => return,
        };
        for p in files {
            touch(&p);
        }
    }
}

/// Set a file's modification time to now (errors ignored: the file may
/// just have been renamed or removed).
pub fn touch(path: &Path) {
    if let Ok(f) = File::options().append(true).open(path) {
        let _ = f.set_modified(SystemTime::now());
    }
}

/// A file kept fresh by the heartbeat; dropping it stops that.
pub struct Beating {
    beat: &'static Heartbeat,
    path: PathBuf,
}

impl Drop for Beating {
    fn drop(&mut self) {
        if let Ok(mut f) = self.beat.files.lock() {
            f.remove(&self.path);
        }
    }
}

/// The outcome of [`claim`].
#[derive(Debug)]
pub enum Claimed {
    /// This process holds the claim until the guard is dropped.
    Mine(Claim),
    /// A live process holds it (its owner id, `?` when not yet written).
    Held(String),
}

/// A claim on a piece of work, held by this process: a file
/// `<name>.claim` whose text names the owner, kept fresh by the
/// heartbeat, removed when dropped.
#[derive(Debug)]
pub struct Claim {
    path: PathBuf,
    _beat: Beating,
}

impl std::fmt::Debug for Beating {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Beating").field("path", &self.path).finish()
    }
}

fn claim_text(owner: &Owner) -> String {
    format!("owner {}\n", owner.id())
}

/// The owner id written in a claim or reservation text (`owner <id>`).
pub fn owner_in(text: &str) -> Option<&str> {
    text.lines().find_map(|l| l.strip_prefix("owner "))
}

/// Claim the work at `path` (a `.claim` file): create it new, or, when
/// it exists but is stale (its owner died on this host, or it has not
/// been touched for [`stale_after`] by the folder's clock), take it over.
///
/// A stale claim is taken over by renaming it to a private temporary
/// name (of several takers exactly one rename succeeds) and checking
/// that the renamed file is the one judged stale; a fresh claim moved by
/// mistake is linked back. Claims only save duplicate work: entries are
/// written whole by rename, so two processes computing one stage at once
/// still store one correct entry.
pub fn claim(path: &Path) -> io::Result<Claimed> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir)?;
    let me = Owner::me();
    let mut last_owner = String::from("?");
    for _ in 0..8 {
        if create_new(path, claim_text(me).as_bytes())? {
            return Ok(Claimed::Mine(Claim {
                path: path.to_path_buf(),
                _beat: heartbeat().keep(path),
            }));
        }
        let text = match fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == io::ErrorKind::NotFound => continue,
            Err(e) => return Err(e),
        };
        let owner_id = owner_in(&text).unwrap_or("?").to_string();
        let owner = Owner::parse(&owner_id);
        let Some(age) = untouched_for(path, folder_now(dir)?) else {
            continue;
        };
        if owner.as_ref() == Some(me) || !is_stale(owner.as_ref(), age) {
            return Ok(Claimed::Held(owner_id));
        }
        let aside = partial_path(dir, ".claim");
        match fs::rename(path, &aside) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::NotFound => continue,
            Err(e) => return Err(e),
        }
        let moved = fs::read_to_string(&aside).unwrap_or_default();
        if moved != text {
            // another taker's fresh claim: give it back if the name is free
            let _ = fs::hard_link(&aside, path);
            let _ = fs::remove_file(&aside);
            last_owner = owner_in(&moved).unwrap_or("?").to_string();
            continue;
        }
        let _ = fs::remove_file(&aside);
    }
    Ok(Claimed::Held(last_owner))
}

impl Claim {
    /// The claim file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        // remove it only while it is still ours
        let mine = claim_text(Owner::me());
        if fs::read_to_string(&self.path).is_ok_and(|t| t == mine) {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// Whether a file of a shared folder left by another process is
/// abandoned: a partial file or claim whose owner is dead or that has not
/// been touched for [`stale_after`] (by the folder clock `now`). `text`
/// is the file's content for claims and reservations (owner inside), or
/// `None` for partial files (owner in the name).
pub fn abandoned(path: &Path, text: Option<&str>, now: SystemTime) -> bool {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let owner = match text {
        Some(t) => owner_in(t).and_then(Owner::parse),
        None => partial_owner(&name),
    };
    if owner.as_ref() == Some(Owner::me()) {
        return false;
    }
    untouched_for(path, now).is_some_and(|age| is_stale(owner.as_ref(), age))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn owner_ids_round_trip_and_name_partial_files() {
        let me = Owner::me();
        assert_eq!(Owner::parse(&me.id()).as_ref(), Some(me));
        assert!(!me.is_dead_here());
        let dir = tempfile::tempdir().unwrap();
        let p = partial_path(dir.path(), ".entry");
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert_eq!(partial_owner(&name).as_ref(), Some(me));
        assert_eq!(partial_owner(".partial-x.tmp"), None);
        // a pid that cannot run on this host is dead
        let ghost = Owner {
            pid: u32::MAX - 1,
            ..me.clone()
        };
        assert!(!Path::new("/proc/self").exists() || ghost.is_dead_here());
        // another host is never judged by pid
        let far = Owner {
            host: "elsewhere".into(),
            ..ghost
        };
        assert!(!far.is_dead_here());
    }

    #[test]
    fn reservations_never_share_a_name() {
        let dir = tempfile::tempdir().unwrap();
        let paths: Vec<PathBuf> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..16)
                .map(|_| s.spawn(|| reserve(dir.path(), "t", ".mcap", b"x").unwrap()))
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let unique: BTreeSet<_> = paths.iter().collect();
        assert_eq!(unique.len(), 16);
        assert!(paths.contains(&dir.path().join("t.mcap")));
        assert!(paths.contains(&dir.path().join("t-16.mcap")));
    }

    #[cfg(unix)]
    #[test]
    fn atomic_writes_follow_the_umask_and_leave_no_partial() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/f.json");
        write_atomic(&path, b"one").unwrap();
        write_atomic(&path, b"two").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"two");
        let names: Vec<_> = fs::read_dir(dir.path().join("sub"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("f.json")]);
        // the mode is what a plain create gives under this process's umask
        let plain = dir.path().join("plain");
        File::create(&plain).unwrap();
        let mode = |p: &Path| fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&path), mode(&plain));
    }

    #[test]
    fn a_claim_is_held_once_released_on_drop_and_a_dead_ones_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("k.claim");
        let Claimed::Mine(c) = claim(&path).unwrap() else {
            panic!("a free claim is taken")
        };
        assert!(
            fs::read_to_string(c.path())
                .unwrap()
                .contains(&Owner::me().id())
        );
        // this process asking again finds it held (by itself)
        assert!(matches!(claim(&path).unwrap(), Claimed::Held(o) if o == Owner::me().id()));
        drop(c);
        assert!(!path.exists());
        // a live owner elsewhere, freshly touched: held
        let far = Owner {
            host: "elsewhere".into(),
            pid: 7,
            nonce: "ab".into(),
        };
        fs::write(&path, claim_text(&far)).unwrap();
        assert!(matches!(claim(&path).unwrap(), Claimed::Held(o) if o == far.id()));
        assert!(!abandoned(
            &path,
            Some(&claim_text(&far)),
            folder_now(dir.path()).unwrap()
        ));
        // ... untouched for longer than the stale time: taken over
        let old = SystemTime::now() - stale_after() - Duration::from_secs(5);
        File::options()
            .append(true)
            .open(&path)
            .unwrap()
            .set_modified(old)
            .unwrap();
        assert!(abandoned(
            &path,
            Some(&claim_text(&far)),
            folder_now(dir.path()).unwrap()
        ));
        let Claimed::Mine(c) = claim(&path).unwrap() else {
            panic!("a stale claim is taken over")
        };
        drop(c);
        // a dead process of this host: taken over at once
        if Path::new("/proc/self").exists() {
            let mut child = std::process::Command::new("true").spawn().unwrap();
            let pid = child.id();
            child.wait().unwrap();
            let dead = Owner {
                pid,
                nonce: "cd".into(),
                ..Owner::me().clone()
            };
            fs::write(&path, claim_text(&dead)).unwrap();
            assert!(matches!(claim(&path).unwrap(), Claimed::Mine(_)));
        }
        // no temporary file is left
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert!(names.is_empty(), "{names:?}");
    }

    #[test]
    fn concurrent_claimers_get_one_claim() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("k.claim");
        let mine = std::sync::atomic::AtomicUsize::new(0);
        let barrier = std::sync::Barrier::new(8);
        std::thread::scope(|s| {
            for _ in 0..8 {
                s.spawn(|| {
                    barrier.wait();
                    if let Claimed::Mine(c) = claim(&path).unwrap() {
                        mine.fetch_add(1, Ordering::SeqCst);
                        barrier.wait();
                        drop(c);
                    } else {
                        barrier.wait();
                    }
                });
            }
        });
        assert_eq!(mine.into_inner(), 1);
    }

    #[test]
    fn staleness_by_the_folders_clock() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("claim");
        fs::write(&f, b"").unwrap();
        let now = folder_now(dir.path()).unwrap();
        let age = untouched_for(&f, now).unwrap();
        assert!(age < Duration::from_secs(5), "{age:?}");
        assert!(!is_stale(Some(Owner::me()), age));
        let old = SystemTime::now() - stale_after() - Duration::from_secs(1);
        File::options()
            .append(true)
            .open(&f)
            .unwrap()
            .set_modified(old)
            .unwrap();
        let age = untouched_for(&f, folder_now(dir.path()).unwrap()).unwrap();
        assert!(is_stale(None, age));
        touch(&f);
        let age = untouched_for(&f, folder_now(dir.path()).unwrap()).unwrap();
        assert!(!is_stale(None, age));
        assert_eq!(untouched_for(&dir.path().join("none"), now), None);
    }
}
