//! Advisory locks on a results folder: one writer per shard, and nothing rewrites or
//! merges the whole folder while a writer runs.
//!
//! The lock files live in `DIR/.locks/`, outside the dataset folders that readers glob:
//! - `shard-NNNNN.lock` is held exclusively by the writer of shard NNNNN for its whole
//!   life, so a second writer of that shard fails at once ([`LockError::ShardHeld`]);
//! - `folder.lock` is held shared by every writer, and exclusively by what needs the
//!   whole folder to itself (`--force` while it clears, `merge` while it reads), so two
//!   shards still run side by side.
//!
//! The locks are `flock`s (`File::lock`), which the kernel releases when the holder's
//! file closes, `kill -9` included: a lock file left behind never blocks anyone. The
//! holder's pid, host and start time are written into a lock file once it is held, only
//! so that the message of a refused process can name it. Lock files are never deleted:
//! removing one while it is held would let a second process lock a fresh file of the
//! same name.
//!
//! Acquisition order rules out deadlock: a writer tries its shard lock (never waits),
//! then takes the folder lock shared (waits while a merge or a clear holds it); exclusive
//! holders only ever try, and hold it for a bounded time.
//!
//! This module touches only `DIR/.locks/`; it knows nothing of parts or manifests.

use std::fmt;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{self, Seek, Write};
use std::path::{Path, PathBuf};

/// Name of the folder, beside the dataset folders, that holds the lock files.
pub const LOCKS: &str = ".locks";

/// File name of the folder-level lock inside [`LOCKS`].
const FOLDER_LOCK: &str = "folder.lock";

/// Why a lock could not be taken; each message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process is writing this shard into this folder.
    #[error(
        "shard {shard} of {} is being written by {}; wait for it to finish, or stop that \
         process and run again with --resume (--force does not take over a shard whose \
         writer is running)",
        dir.display(),
        held_by(holder.as_ref())
    )]
    ShardHeld {
        /// The results folder.
        dir: PathBuf,
        /// The shard index.
        shard: u32,
        /// Who holds it, as its lock file says (absent if it has not written it yet).
        holder: Option<Holder>,
    },
    /// Writers are running in a folder that something wants to itself.
    #[error(
        "{what} needs {} to itself, but it is in use: {holders}; wait for those processes to \
         finish (or stop them), then run {what} again",
        dir.display()
    )]
    FolderBusy {
        /// What was refused (`--force`, `merge`).
        what: &'static str,
        /// The results folder.
        dir: PathBuf,
        /// The holders found, described for the message.
        holders: String,
    },
    /// A lock file could not be created, opened, locked or written.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done.
        action: &'static str,
        /// The lock file or folder.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: io::Error,
    },
}

fn held_by(holder: Option<&Holder>) -> String {
    holder.map_or_else(
        || "another process (its lock file does not name it yet)".to_string(),
        |h| format!("{h} (on that host: kill {})", h.pid),
    )
}

fn io_err(action: &'static str, path: &Path) -> impl FnOnce(io::Error) -> LockError {
    let path = path.to_path_buf();
    move |source| LockError::Io {
        action,
        path,
        source,
    }
}

/// The process that holds a lock, as recorded in its lock file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    /// Process id.
    pub pid: u32,
    /// Host name (`unknown` where it cannot be read).
    pub host: String,
    /// When it took the lock (UTC, RFC 3339).
    pub since: String,
}

impl Holder {
    fn this_process() -> Self {
        let host = ["/proc/sys/kernel/hostname", "/etc/hostname"]
            .iter()
            .find_map(|p| std::fs::read_to_string(p).ok())
            .map(|h| h.trim().to_string())
            .filter(|h| !h.is_empty())
            .or_else(|| std::env::var("HOSTNAME").ok())
            .unwrap_or_else(|| "unknown".to_string());
        Holder {
            pid: std::process::id(),
            host,
            since: crate::engine::run::utc_now(),
        }
    }

    /// Parses the `pid=… host=… since=…` lines of a lock file.
    fn parse(text: &str) -> Option<Self> {
        let field = |key: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(key)?.strip_prefix('='))
                .map(str::to_string)
        };
        Some(Holder {
            pid: field("pid")?.parse().ok()?,
            host: field("host")?,
            since: field("since")?,
        })
    }

    fn read(path: &Path) -> Option<Self> {
        Self::parse(&std::fs::read_to_string(path).ok()?)
    }
}

impl fmt::Display for Holder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "pid {} on {} since {}", self.pid, self.host, self.since)
    }
}

/// An open lock file with a lock on it; closing it (drop) releases the lock.
#[derive(Debug)]
struct Held {
    file: File,
    path: PathBuf,
}

impl Held {
    /// Opens (creating) `DIR/.locks/NAME`; creates `DIR` too when `create_dir` is set.
    fn open(dir: &Path, name: &str, create_dir: bool) -> Result<(File, PathBuf), LockError> {
        let locks = dir.join(LOCKS);
        let made = if create_dir {
            std::fs::create_dir_all(&locks)
        } else {
            std::fs::create_dir(&locks).or_else(|e| match e.kind() {
                io::ErrorKind::AlreadyExists => Ok(()),
                _ => Err(e),
            })
        };
        made.map_err(io_err("create the lock folder", &locks))?;
        let path = locks.join(name);
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io_err("open the lock file", &path))?;
        Ok((file, path))
    }

    /// Tries to lock exclusively; `Ok(None)` when another process holds the lock.
    fn try_exclusive(dir: &Path, name: &str, create_dir: bool) -> Result<Option<Self>, LockError> {
        let (file, path) = Self::open(dir, name, create_dir)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => return Ok(None),
            Err(TryLockError::Error(e)) => return Err(io_err("lock", &path)(e)),
        }
        let held = Held { file, path };
        held.record()?;
        Ok(Some(held))
    }

    /// Writes this process as the holder, replacing the previous holder's record.
    fn record(&self) -> Result<(), LockError> {
        let h = Holder::this_process();
        let text = format!("pid={}\nhost={}\nsince={}\n", h.pid, h.host, h.since);
        let mut f = &self.file;
        f.set_len(0)
            .and_then(|()| f.rewind())
            .and_then(|()| f.write_all(text.as_bytes()))
            .map_err(io_err("write the holder into", &self.path))
    }
}

impl Drop for Held {
    fn drop(&mut self) {
        // An empty lock file names nobody; the lock itself goes with the file.
        let _ = self.file.set_len(0);
    }
}

/// The exclusive lock on one shard of a results folder, before the folder lock is joined.
#[derive(Debug)]
pub struct ShardLock {
    held: Held,
    dir: PathBuf,
    shard: u32,
}

/// Path of shard `shard`'s lock file in `dir`.
pub fn shard_lock_path(dir: &Path, shard: u32) -> PathBuf {
    dir.join(LOCKS).join(shard_lock_name(shard))
}

fn shard_lock_name(shard: u32) -> String {
    format!("shard-{shard:05}.lock")
}

impl ShardLock {
    /// Takes the lock of shard `shard` in `dir` (created if needed), or fails at once with
    /// [`LockError::ShardHeld`] naming the holder.
    pub fn try_acquire(dir: &Path, shard: u32) -> Result<Self, LockError> {
        match Held::try_exclusive(dir, &shard_lock_name(shard), true)? {
            Some(held) => Ok(ShardLock {
                held,
                dir: dir.to_path_buf(),
                shard,
            }),
            None => Err(LockError::ShardHeld {
                dir: dir.to_path_buf(),
                shard,
                holder: Holder::read(&shard_lock_path(dir, shard)),
            }),
        }
    }

    /// Takes the folder lock exclusively for `what` (`--force`), as
    /// [`FolderLock::try_exclusive`]; this writer's own shard lock is no obstacle.
    pub fn try_folder_exclusive(&self, what: &'static str) -> Result<FolderLock, LockError> {
        FolderLock::try_exclusive_beside(&self.dir, what, Some(self.shard))
    }

    /// Joins the writers of the folder (the folder lock, shared), waiting while a merge
    /// or a `--force` clear holds it, and returns the writer's lock for its whole life.
    pub fn join(self) -> Result<WriterLock, LockError> {
        let (file, path) = Held::open(&self.dir, FOLDER_LOCK, true)?;
        file.lock_shared().map_err(io_err("lock", &path))?;
        Ok(WriterLock {
            shard: self,
            _folder: file,
        })
    }
}

/// What a writer of one shard holds for its whole life: the shard's lock and a share of
/// the folder's. While it is held, every staged file of the shard in the folder belongs
/// to a writer that is gone, and nothing else clears or merges the folder.
#[derive(Debug)]
pub struct WriterLock {
    shard: ShardLock,
    /// The folder lock file, locked shared. Shared holders write no record in it (there
    /// may be many); their shard locks name them.
    _folder: File,
}

impl WriterLock {
    /// The results folder.
    pub fn dir(&self) -> &Path {
        &self.shard.dir
    }

    /// The shard index.
    pub fn shard(&self) -> u32 {
        self.shard.shard
    }

    /// The shard's lock file.
    pub fn path(&self) -> &Path {
        &self.shard.held.path
    }
}

/// The folder lock held exclusively: no writer runs in the folder while it is held.
#[derive(Debug)]
pub struct FolderLock {
    _held: Held,
    dir: PathBuf,
}

impl FolderLock {
    /// Takes the folder lock of `dir` exclusively for `what` (`--force`, `merge`), or fails
    /// at once with [`LockError::FolderBusy`] naming the writers found. `dir` must exist.
    pub fn try_exclusive(dir: &Path, what: &'static str) -> Result<Self, LockError> {
        Self::try_exclusive_beside(dir, what, None)
    }

    fn try_exclusive_beside(
        dir: &Path,
        what: &'static str,
        own: Option<u32>,
    ) -> Result<Self, LockError> {
        match Held::try_exclusive(dir, FOLDER_LOCK, false)? {
            Some(held) => Ok(FolderLock {
                _held: held,
                dir: dir.to_path_buf(),
            }),
            None => Err(LockError::FolderBusy {
                what,
                dir: dir.to_path_buf(),
                holders: busy_holders(dir, own),
            }),
        }
    }

    /// The results folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// Describes who holds the folder lock: the writers whose shard locks are held, else the
/// exclusive holder recorded in the folder lock file.
/// `own` is the asking writer's shard, whose lock is no obstacle to name.
fn busy_holders(dir: &Path, own: Option<u32>) -> String {
    let own = own.map(shard_lock_name);
    let locks = dir.join(LOCKS);
    let mut names: Vec<String> = std::fs::read_dir(&locks)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| n.starts_with("shard-") && n.ends_with(".lock"))
        .collect();
    names.sort();
    let mut found = Vec::new();
    for name in names {
        let path = locks.join(&name);
        // A shared probe: it conflicts only with a writer trying this very shard now.
        let held = File::open(&path).is_ok_and(|f| f.try_lock_shared().is_err());
        if held && Some(name.as_str()) != own.as_deref() {
            let shard = name.trim_start_matches("shard-").trim_end_matches(".lock");
            let holder = Holder::read(&path);
            found.push(format!("shard {shard} by {}", held_by(holder.as_ref())));
        }
    }
    if found.is_empty() {
        let who = Holder::read(&locks.join(FOLDER_LOCK));
        return format!("a merge or a --force clear by {}", held_by(who.as_ref()));
    }
    found.join(", ")
}
