//! The output-folder protocol, used by every command and by library callers.
//!
//! - An output folder written by quadctl holds a marker, `.quadctl-output`, naming the command
//!   that wrote it ([`Writer`]) and listing the files quadctl wrote there. Only those are ever
//!   replaced or removed; a re-run replaces them file by file and removes the ones it did not
//!   write again.
//! - A folder written by another command (a run's folder given to `quadctl sweep`) is refused,
//!   naming what it holds, unless `force` says to replace that result.
//! - A non-empty folder without the marker is refused unless `force` is given; even then no
//!   file quadctl did not write is overwritten (the write is refused, naming the file).
//! - While a folder is written it holds `INCOMPLETE`, removed when every file is in place; an
//!   interrupted run leaves it, so the folder says it is not a whole result.
//! - The folder is locked (`flock` on `.quadctl-lock`, which holds the writer's PID) for the
//!   whole write: a second writer is refused with the holder's PID. The lock file is removed
//!   when the writer is done (complete, failed or refused), so two identical runs leave
//!   identical folders.
//! - Every file is written under a temporary name (`.NAME.tmp-PID`) and renamed when complete;
//!   temporaries left by killed runs are removed when the lock is next taken.
//! - No write follows a symbolic link: a linked subfolder or file inside the folder is refused.

use std::collections::BTreeSet;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;
use thiserror::Error;

/// The marker of a folder written by quadctl.
pub const MARKER: &str = ".quadctl-output";
/// Present while a folder is being written.
pub const INCOMPLETE: &str = "INCOMPLETE";
/// The lock file.
pub const LOCK: &str = ".quadctl-lock";

/// The command that writes an output folder, recorded in its marker: a folder written by one
/// command is not written by another unless `force` says to replace it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Writer {
    /// `quadctl run` (and library callers flying scenarios into a folder).
    Run,
    /// `quadctl sweep` (a study, or one shard of it).
    Sweep,
    /// `quadctl merge` (a study joined from its shards).
    Merge,
    /// `quadctl report`.
    Report,
    /// `quadctl reproduce`.
    Reproduce,
    /// `quadctl analyze`.
    Analyze,
}

impl Writer {
    const ALL: [Writer; 6] = [
        Writer::Run,
        Writer::Sweep,
        Writer::Merge,
        Writer::Report,
        Writer::Reproduce,
        Writer::Analyze,
    ];

    /// The command's name (`run`, `sweep`, …).
    pub fn name(self) -> &'static str {
        match self {
            Writer::Run => "run",
            Writer::Sweep => "sweep",
            Writer::Merge => "merge",
            Writer::Report => "report",
            Writer::Reproduce => "reproduce",
            Writer::Analyze => "analyze",
        }
    }

    /// What a folder written by the command holds.
    pub fn holds(self) -> &'static str {
        match self {
            Writer::Run => "the flights of a scenario",
            Writer::Sweep => "a study (its journal and tables)",
            Writer::Merge => "a study merged from its shards",
            Writer::Report => "a report on run folders",
            Writer::Reproduce => "the paper's reproduction",
            Writer::Analyze => "a robustness analysis of a scenario's controllers",
        }
    }

    /// Files earlier versions wrote without listing them in the marker.
    fn unlisted_by_earlier_versions(self) -> &'static [&'static str] {
        match self {
            Writer::Sweep => &[".runs.journal", "runs.csv", "runs.parquet"],
            Writer::Merge => &["runs.csv", "runs.parquet"],
            _ => &[],
        }
    }

    fn from_name(name: &str) -> Option<Writer> {
        Writer::ALL.into_iter().find(|w| w.name() == name)
    }

    /// The writer of a folder whose marker (from an earlier version) does not name it, from the
    /// files it lists and the files present.
    fn infer(root: &Path, files: &BTreeSet<String>) -> Option<Writer> {
        let has = |f: &str| files.contains(f);
        if has("study.json") {
            Some(if root.join(".runs.journal").exists() {
                Writer::Sweep
            } else {
                Writer::Merge
            })
        } else if has("claims.json") || has("metrics.json") {
            Some(Writer::Reproduce)
        } else if has("scenario.toml") {
            Some(Writer::Run)
        } else if has("report.html") {
            Some(Writer::Report)
        } else {
            None
        }
    }
}

/// A marker line matching files by a pattern with one `*` standing for one or more digits
/// (`traces/run-*.parquet`): a family of files too numerous to list one by one.
fn pattern_matches(pattern: &str, rel: &str) -> bool {
    let Some((pre, post)) = pattern.split_once('*') else {
        return false;
    };
    rel.len() > pre.len() + post.len()
        && rel.starts_with(pre)
        && rel.ends_with(post)
        && rel[pre.len()..rel.len() - post.len()]
            .bytes()
            .all(|b| b.is_ascii_digit())
}

/// Why an output folder or file could not be used or written.
#[derive(Debug, Error)]
pub enum OutputError {
    /// The path exists and is not a folder.
    #[error("output {path}: exists and is not a folder")]
    NotAFolder {
        /// The path.
        path: String,
    },
    /// A non-empty folder without the marker, and no `force`.
    #[error(
        "output folder {path} is not empty and holds no earlier quadctl result; pass --force to write into it"
    )]
    NotEmpty {
        /// The path.
        path: String,
    },
    /// The folder holds the result of another command, and no `force`.
    #[error(
        "output folder {path} holds {holds}, written by `quadctl {by}` ({files}); `quadctl {this}` does not write into another command's folder: choose another folder, or pass --force to replace that result"
    )]
    OtherCommand {
        /// The path.
        path: String,
        /// What the folder holds.
        holds: &'static str,
        /// The command that wrote it.
        by: &'static str,
        /// The command refused.
        this: &'static str,
        /// Some of the files it holds.
        files: String,
    },
    /// The output folder is one of the command's inputs.
    #[error(
        "output folder {path} is also an input of `quadctl {this}`: writing it would replace what is being read; choose another --out folder"
    )]
    IsInput {
        /// The path.
        path: String,
        /// The command.
        this: &'static str,
    },
    /// Another process holds the folder's lock.
    #[error(
        "output folder {path} is being written by another quadctl process (PID {pid}); wait for it or choose another folder"
    )]
    Locked {
        /// The path.
        path: String,
        /// The holder's PID, as recorded in the lock file.
        pid: String,
    },
    /// A file quadctl did not write is in the way.
    #[error(
        "output {path}: a file quadctl did not write is in the way (it never overwrites one); move it or choose another folder"
    )]
    Foreign {
        /// The path.
        path: String,
    },
    /// A symbolic link inside the folder.
    #[error(
        "output {path}: is a symbolic link; quadctl never writes through links inside an output folder"
    )]
    Symlink {
        /// The path.
        path: String,
    },
    /// A relative path that leaves the folder.
    #[error("output file name {name:?} leaves the output folder")]
    Escapes {
        /// The name.
        name: String,
    },
    /// Not enough free disk space for what is about to be written.
    #[error("output folder {path}: about {need_mb:.1} MB are needed but {free_mb:.1} MB are free")]
    NoSpace {
        /// The path.
        path: String,
        /// Estimated need (MB).
        need_mb: f64,
        /// Free space (MB).
        free_mb: f64,
    },
    /// The folder cannot be created.
    #[error("cannot create output folder {path}: {reason}")]
    Create {
        /// The path.
        path: String,
        /// The OS reason.
        reason: String,
    },
    /// An operating-system error.
    #[error("cannot write {path}: {reason}")]
    Io {
        /// The path.
        path: String,
        /// The OS reason.
        reason: String,
    },
}

impl OutputError {
    /// Whether the error is the user's to fix before anything is written (exit code 2), rather
    /// than a failure while writing (exit code 1).
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, OutputError::Io { .. })
    }
}

fn io(path: &Path, e: impl std::fmt::Display) -> OutputError {
    OutputError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

fn tmp_name(name: &str) -> String {
    format!(".{name}.tmp-{}", std::process::id())
}

/// The temporary name `.NAME.tmp-PID` beside `target` (the form [`is_temporary`] knows and
/// a later run removes), creating the folder; an error names the path it is about.
pub(crate) fn temp_beside(target: &Path) -> Result<PathBuf, (PathBuf, std::io::Error)> {
    let dir = target
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| (dir.to_path_buf(), e))?;
    let name = target
        .file_name()
        .ok_or_else(|| (target.to_path_buf(), std::io::Error::other("no file name")))?;
    Ok(dir.join(tmp_name(&name.to_string_lossy())))
}

fn is_temporary(name: &str) -> bool {
    name.starts_with('.')
        && name
            .rsplit_once(".tmp-")
            .is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
}

/// Reads at most `max` bytes of `path` as UTF-8 text: a larger file (or a device such as
/// `/dev/zero`) is an error of kind `FileTooLarge` after reading `max + 1` bytes, never an
/// unbounded allocation.
pub fn read_capped(path: &Path, max: u64) -> std::io::Result<String> {
    use std::io::Read;
    let f = File::open(path)?;
    let meta = f.metadata()?;
    if meta.is_dir() {
        return Err(std::io::Error::other("is a folder, not a file"));
    }
    let mut bytes = Vec::with_capacity(meta.len().min(max) as usize);
    f.take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(std::io::Error::new(
            std::io::ErrorKind::FileTooLarge,
            format!("larger than {} bytes, the most read from it", max),
        ));
    }
    String::from_utf8(bytes).map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
}

/// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes).map_err(|e| io(path, e))?;
    f.commit()
}

/// A file written under a temporary name and renamed into place by [`AtomicFile::commit`];
/// dropped without a commit, it removes its temporary.
pub struct AtomicFile {
    target: PathBuf,
    tmp: PathBuf,
    out: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Starts writing `target` (its folder must exist or be creatable).
    pub fn create(target: &Path) -> Result<AtomicFile, OutputError> {
        if target.file_name().is_none() {
            return Err(OutputError::Escapes {
                name: target.display().to_string(),
            });
        }
        let tmp = temp_beside(target).map_err(|(p, e)| io(&p, e))?;
        let f = File::create(&tmp).map_err(|e| io(&tmp, e))?;
        Ok(AtomicFile {
            target: target.to_path_buf(),
            tmp,
            out: Some(BufWriter::with_capacity(1 << 16, f)),
        })
    }

    /// The final path.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flushes, syncs and renames into place.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let Some(out) = self.out.take() else {
            return Ok(());
        };
        let f = out.into_inner().map_err(|e| io(&self.target, e.error()))?;
        f.sync_all().map_err(|e| io(&self.target, e))?;
        std::fs::rename(&self.tmp, &self.target).map_err(|e| io(&self.target, e))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.out {
            Some(o) => o.write(buf),
            None => Err(std::io::Error::other("file already committed")),
        }
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        match &mut self.out {
            Some(o) => o.write_all(buf),
            None => Err(std::io::Error::other("file already committed")),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.out {
            Some(o) => o.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Free bytes on the file system holding `path`, where the OS tells.
pub fn free_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
    // SAFETY: `c` is a valid NUL-terminated path and `st` a properly sized out-parameter.
    unsafe {
        let mut st: libc::statvfs = std::mem::zeroed();
        if libc::statvfs(c.as_ptr(), &mut st) != 0 {
            return None;
        }
        Some((st.f_bavail as u64).saturating_mul(st.f_frsize as u64))
    }
}

/// Refuses when fewer than `bytes` are free on the file system that holds `path` (or, if it
/// does not exist yet, its nearest existing parent): checked before anything is written.
pub fn check_space(path: &Path, bytes: u64) -> Result<(), OutputError> {
    let mut probe = path;
    while !probe.exists() {
        match probe.parent() {
            Some(p) if !p.as_os_str().is_empty() => probe = p,
            _ => {
                probe = Path::new(".");
                break;
            }
        }
    }
    if let Some(free) = free_bytes(probe)
        && free < bytes
    {
        return Err(OutputError::NoSpace {
            path: path.display().to_string(),
            need_mb: bytes as f64 / 1e6,
            free_mb: free as f64 / 1e6,
        });
    }
    Ok(())
}

/// An output folder being written (see the module documentation).
pub struct OutputDir {
    root: PathBuf,
    writer: Writer,
    lock: Option<File>,
    previous: BTreeSet<String>,
    written: Mutex<BTreeSet<String>>,
}

impl std::fmt::Debug for OutputDir {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OutputDir")
            .field("root", &self.root)
            .field("writer", &self.writer)
            .finish_non_exhaustive()
    }
}

/// A marker as read: the command named on its first line (markers of earlier versions name
/// none) and the files listed below it.
fn read_marker(path: &Path) -> (Option<Writer>, BTreeSet<String>) {
    // A marker lists file names: a megabyte is far more than any folder needs.
    let Ok(text) = read_capped(path, 16 << 20) else {
        return (None, BTreeSet::new());
    };
    let mut lines = text.lines();
    let writer = lines.next().and_then(|first| {
        let rest = &first[first.find("(`quadctl ")? + "(`quadctl ".len()..];
        Writer::from_name(&rest[..rest.find('`')?])
    });
    let files = lines
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect();
    (writer, files)
}

/// Up to three of `files` (top-level ones first) and how many more, for messages.
fn some_files(files: &BTreeSet<String>) -> String {
    let mut sorted: Vec<&str> = files
        .iter()
        .filter(|f| *f != INCOMPLETE)
        .map(String::as_str)
        .collect();
    sorted.sort_by_key(|f| (f.matches('/').count(), *f));
    let shown: Vec<&str> = sorted.into_iter().take(3).collect();
    let more = files
        .len()
        .saturating_sub(shown.len() + usize::from(files.contains(INCOMPLETE)));
    if more > 0 {
        format!("{} and {more} more", shown.join(", "))
    } else {
        shown.join(", ")
    }
}

/// Takes the lock of `lock_path`: creates the file, `flock`s it and checks that the file locked
/// is still the one at the path (a writer finishing removes it: a lock taken on the removed file
/// would lock nothing).
fn take_lock(root: &Path, lock_path: &Path) -> Result<File, OutputError> {
    use std::os::unix::fs::MetadataExt;
    for _ in 0..100 {
        if lock_path.is_symlink() {
            return Err(OutputError::Symlink {
                path: lock_path.display().to_string(),
            });
        }
        let lock = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(lock_path)
            .map_err(|e| io(lock_path, e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let pid = std::fs::read_to_string(lock_path)
                    .map(|s| s.trim().to_string())
                    .unwrap_or_default();
                return Err(OutputError::Locked {
                    path: root.display().to_string(),
                    pid: if pid.is_empty() {
                        "unknown".into()
                    } else {
                        pid
                    },
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(io(lock_path, e)),
        }
        let held = lock.metadata().map_err(|e| io(lock_path, e))?;
        match std::fs::symlink_metadata(lock_path) {
            Ok(now) if now.dev() == held.dev() && now.ino() == held.ino() => return Ok(lock),
            // Removed (or replaced) by the writer that held it before: try again.
            _ => continue,
        }
    }
    Err(io(lock_path, "the lock file keeps changing under us"))
}

/// How [`OutputDir::walk`] treats a name's components.
#[derive(Clone, Copy)]
enum Walk {
    /// Create the missing subfolders ([`OutputDir::resolve`]).
    Create,
    /// Create nothing; an existing file must be quadctl's ([`OutputDir::check_writable`]).
    Check,
}

impl OutputDir {
    /// Opens `root` for `writer` to write: creates it, takes its lock, checks it may be
    /// written, removes stale temporaries, and marks it `INCOMPLETE`.
    ///
    /// Checked before writing anything (even `INCOMPLETE`), each refusal leaving the folder as
    /// it was (an earlier complete result stays complete; exit code 2):
    /// - a non-empty folder without the marker needs `force`;
    /// - a folder written by another command needs `force` (which replaces that result: the
    ///   files its marker lists and this command does not write again are removed by
    ///   [`OutputDir::finish`]);
    /// - every file of `planned` (relative names; a name with one `*` is a pattern, see
    ///   [`OutputDir::claim_pattern`]) may be written: none is a file quadctl did not write,
    ///   and no symbolic link is on the way.
    pub fn open(
        root: &Path,
        writer: Writer,
        force: bool,
        planned: &[String],
    ) -> Result<OutputDir, OutputError> {
        let p = root.display().to_string();
        match std::fs::metadata(root) {
            Ok(m) if !m.is_dir() => return Err(OutputError::NotAFolder { path: p }),
            Ok(_) => {}
            Err(_) => std::fs::create_dir_all(root).map_err(|e| OutputError::Create {
                path: p.clone(),
                reason: e.to_string(),
            })?,
        }
        let marker = root.join(MARKER);
        let ours = marker.is_file();
        if !ours && !force {
            let non_empty = std::fs::read_dir(root)
                .map_err(|e| io(root, e))?
                .filter_map(Result::ok)
                .any(|e| e.file_name() != LOCK);
            if non_empty {
                return Err(OutputError::NotEmpty { path: p });
            }
        }
        let lock_path = root.join(LOCK);
        let mut lock = take_lock(root, &lock_path)?;
        // From here on the lock file is ours: dropping `dir` (on any error) removes it.
        let mut dir = OutputDir {
            root: root.to_path_buf(),
            writer,
            lock: None,
            previous: BTreeSet::new(),
            written: Mutex::new(BTreeSet::new()),
        };
        lock.set_len(0).map_err(|e| io(&lock_path, e))?;
        writeln!(lock, "{}", std::process::id()).map_err(|e| io(&lock_path, e))?;
        dir.lock = Some(lock);
        if ours {
            let (by, files) = read_marker(&marker);
            let legacy = by.is_none();
            let by = by.or_else(|| Writer::infer(root, &files));
            let mut files = files;
            if legacy && let Some(w) = by {
                // Earlier versions wrote these without listing them.
                for f in w.unlisted_by_earlier_versions() {
                    if root.join(f).is_file() {
                        files.insert(f.to_string());
                    }
                }
            }
            if let Some(by) = by
                && by != writer
                && !force
            {
                return Err(OutputError::OtherCommand {
                    path: p,
                    holds: by.holds(),
                    by: by.name(),
                    this: writer.name(),
                    files: some_files(&files),
                });
            }
            dir.previous = files;
        }
        for rel in std::iter::once(INCOMPLETE).chain(planned.iter().map(String::as_str)) {
            if !rel.contains('*') {
                dir.check_writable(rel)?;
            }
        }
        dir.remove_stale_temporaries(root)?;
        dir.write(INCOMPLETE, "quadctl is writing this folder (or was interrupted while writing it): its contents are not a complete result.\n".as_bytes())?;
        dir.write_marker()?;
        Ok(dir)
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The command writing it.
    pub fn writer(&self) -> Writer {
        self.writer
    }

    fn remove_stale_temporaries(&self, dir: &Path) -> Result<(), OutputError> {
        // We hold the lock: no live quadctl writes here, so every temporary is stale.
        let entries = std::fs::read_dir(dir).map_err(|e| io(dir, e))?;
        for e in entries.filter_map(Result::ok) {
            let Ok(ft) = e.file_type() else { continue };
            let name = e.file_name().to_string_lossy().into_owned();
            if ft.is_dir() {
                self.remove_stale_temporaries(&e.path())?;
            } else if ft.is_file() && is_temporary(&name) {
                std::fs::remove_file(e.path()).map_err(|err| io(&e.path(), err))?;
            }
        }
        Ok(())
    }

    /// Resolves a relative file name inside the folder, creating its subfolders; refuses names
    /// that leave the folder and symbolic links on the way. Nothing is claimed: write through
    /// [`OutputDir::write`], [`OutputDir::create`] or [`OutputDir::claim_path`].
    pub fn resolve(&self, rel: &str) -> Result<PathBuf, OutputError> {
        self.walk(rel, Walk::Create)
    }

    /// Walks `rel` from the folder's root, component by component: refuses names that leave
    /// the folder, symbolic links on the way and non-folders where a folder is needed. With
    /// [`Walk::Create`] missing subfolders are created; with [`Walk::Check`] nothing is created,
    /// an existing file must be one an earlier run listed, and the walk ends at the first
    /// missing component (nothing below it can be in the way).
    fn walk(&self, rel: &str, how: Walk) -> Result<PathBuf, OutputError> {
        let rel_path = Path::new(rel);
        if rel.is_empty()
            || rel_path
                .components()
                .any(|c| !matches!(c, Component::Normal(_)))
        {
            return Err(OutputError::Escapes { name: rel.into() });
        }
        let mut cur = self.root.clone();
        let comps: Vec<_> = rel_path.components().collect();
        for (i, c) in comps.iter().enumerate() {
            let last = i + 1 == comps.len();
            cur.push(c.as_os_str());
            let foreign = || OutputError::Foreign {
                path: cur.display().to_string(),
            };
            match (std::fs::symlink_metadata(&cur), how) {
                (Ok(m), _) if m.file_type().is_symlink() => {
                    return Err(OutputError::Symlink {
                        path: cur.display().to_string(),
                    });
                }
                (Ok(m), _) if !last && !m.is_dir() => return Err(foreign()),
                (Ok(_), Walk::Check) if last && !self.listed_before(rel) => return Err(foreign()),
                (Ok(_), _) => {}
                (Err(_), Walk::Check) => break,
                (Err(_), Walk::Create) if !last => {
                    std::fs::create_dir(&cur).map_err(|e| io(&cur, e))?;
                }
                (Err(_), Walk::Create) => {}
            }
        }
        Ok(cur)
    }

    /// Whether an earlier run listed `rel`, by name or by pattern.
    fn listed_before(&self, rel: &str) -> bool {
        self.previous.contains(rel)
            || self
                .previous
                .iter()
                .any(|p| p.contains('*') && pattern_matches(p, rel))
    }

    /// Whether `rel` could be written, without creating or writing anything.
    fn check_writable(&self, rel: &str) -> Result<(), OutputError> {
        self.walk(rel, Walk::Check).map(|_| ())
    }

    /// Checks that `rel` may be written and lists it in the marker *before* anything is
    /// written under its name, so the files of a run killed part-way are known as quadctl's
    /// to the next run (which replaces them) rather than taken for the user's.
    fn claim(&self, rel: &str) -> Result<PathBuf, OutputError> {
        let path = self.resolve(rel)?;
        let mut written = self
            .written
            .lock()
            .map_err(|_| io(&self.root, "output bookkeeping poisoned by a panic"))?;
        let known = written.contains(rel) || self.listed_before(rel);
        if path.exists() && !known {
            return Err(OutputError::Foreign {
                path: path.display().to_string(),
            });
        }
        let by_pattern = written
            .iter()
            .any(|p| p.contains('*') && pattern_matches(p, rel));
        if !written.contains(rel) && !by_pattern {
            written.insert(rel.to_string());
            // Written under the lock: parallel writers never race on the marker's temporary.
            self.write_marker_of(&written)?;
        }
        Ok(path)
    }

    /// Claims `rel` (checked and listed in the marker, as by [`OutputDir::write`]) for a file
    /// written in place rather than through this folder: the study journal (appended to and
    /// resumed) and the tables (whose writer takes a path). Returns its path.
    pub fn claim_path(&self, rel: &str) -> Result<PathBuf, OutputError> {
        self.claim(rel)
    }

    /// Lists a family of files by a pattern with one `*` standing for one or more digits
    /// (`traces/run-*.parquet`, one file per run: too many to list one by one). A file the
    /// pattern matches is then written with [`OutputDir::claim_path`] or [`OutputDir::write`]
    /// without a marker update of its own; one an earlier run's pattern matched is replaced, one
    /// that was there otherwise is refused as the user's.
    pub fn claim_pattern(&self, pattern: &str) -> Result<(), OutputError> {
        if pattern.matches('*').count() != 1 {
            return Err(OutputError::Escapes {
                name: pattern.into(),
            });
        }
        let mut written = self
            .written
            .lock()
            .map_err(|_| io(&self.root, "output bookkeeping poisoned by a panic"))?;
        if written.insert(pattern.to_string()) {
            self.write_marker_of(&written)?;
        }
        Ok(())
    }

    fn record(&self, rel: &str) {
        if let Ok(mut w) = self.written.lock()
            && !w.iter().any(|p| p.contains('*') && pattern_matches(p, rel))
        {
            w.insert(rel.to_string());
        }
    }

    /// Writes a whole file atomically.
    pub fn write(&self, rel: &str, bytes: &[u8]) -> Result<(), OutputError> {
        let path = self.claim(rel)?;
        write_atomic(&path, bytes)?;
        self.record(rel);
        Ok(())
    }

    /// Starts a file written piece by piece; [`OutputFile::commit`] puts it in place.
    pub fn create(&self, rel: &str) -> Result<OutputFile<'_>, OutputError> {
        let path = self.claim(rel)?;
        Ok(OutputFile {
            dir: self,
            rel: rel.to_string(),
            file: AtomicFile::create(&path)?,
        })
    }

    fn write_marker(&self) -> Result<(), OutputError> {
        let written = self
            .written
            .lock()
            .map_err(|_| io(&self.root, "output bookkeeping poisoned by a panic"))?;
        self.write_marker_of(&written)
    }

    fn write_marker_of(&self, written: &BTreeSet<String>) -> Result<(), OutputError> {
        let mut all: BTreeSet<String> = self.previous.clone();
        all.extend(written.iter().cloned());
        let mut text = format!(
            "written by quadctl {} (`quadctl {}`); the files it wrote here (it replaces or removes only these):\n",
            env!("CARGO_PKG_VERSION"),
            self.writer.name()
        );
        for f in &all {
            text.push_str(f);
            text.push('\n');
        }
        write_atomic(&self.root.join(MARKER), text.as_bytes())
    }

    /// Removes a file quadctl wrote, and the subfolder it leaves empty (also one a killed run
    /// created before the file was complete).
    fn remove_ours(&self, p: &Path) -> Result<(), OutputError> {
        if p.is_file() {
            std::fs::remove_file(p).map_err(|e| io(p, e))?;
        }
        if let Some(parent) = p.parent()
            && parent != self.root
        {
            let _ = std::fs::remove_dir(parent);
        }
        Ok(())
    }

    /// Completes the folder: removes the files an earlier run wrote that this one did not,
    /// records what is there, and removes `INCOMPLETE` (and the lock file, when dropped).
    pub fn finish(mut self) -> Result<(), OutputError> {
        let written = self.written.lock().map(|w| w.clone()).unwrap_or_default();
        for old in self.previous.difference(&written) {
            if old == INCOMPLETE {
                continue;
            }
            if let Some((dir, _)) = old.split_once('*') {
                // A pattern no longer written: every file it matches goes.
                let (folder, _) = dir.rsplit_once('/').unwrap_or(("", dir));
                let Ok(base) = (if folder.is_empty() {
                    Ok(self.root.clone())
                } else {
                    self.resolve(&format!("{folder}/x"))
                        .map(|p| p.parent().map(Path::to_path_buf).unwrap_or_default())
                }) else {
                    continue;
                };
                if let Ok(entries) = std::fs::read_dir(&base) {
                    for e in entries.filter_map(Result::ok) {
                        let name = e.file_name().to_string_lossy().into_owned();
                        let rel = if folder.is_empty() {
                            name
                        } else {
                            format!("{folder}/{name}")
                        };
                        if pattern_matches(old, &rel)
                            && !written.contains(&rel)
                            && e.file_type().is_ok_and(|t| t.is_file())
                        {
                            self.remove_ours(&e.path())?;
                        }
                    }
                }
                if base != self.root {
                    let _ = std::fs::remove_dir(&base);
                }
                continue;
            }
            if written
                .iter()
                .any(|p| p.contains('*') && pattern_matches(p, old))
            {
                continue;
            }
            if let Ok(p) = self.resolve(old) {
                self.remove_ours(&p)?;
            }
        }
        let mut kept = written;
        kept.remove(INCOMPLETE);
        self.previous = BTreeSet::new();
        self.written = Mutex::new(kept);
        self.write_marker()?;
        let inc = self.root.join(INCOMPLETE);
        std::fs::remove_file(&inc).map_err(|e| io(&inc, e))
    }
}

impl Drop for OutputDir {
    /// Removes the lock file while still holding its lock (a writer that opened it meanwhile
    /// sees it gone and takes a new one: `take_lock`).
    fn drop(&mut self) {
        if let Some(lock) = self.lock.take() {
            let _ = std::fs::remove_file(self.root.join(LOCK));
            drop(lock);
        }
    }
}

/// A file being written into an [`OutputDir`].
pub struct OutputFile<'a> {
    dir: &'a OutputDir,
    rel: String,
    file: AtomicFile,
}

impl OutputFile<'_> {
    /// Puts the file in place and records it.
    pub fn commit(self) -> Result<(), OutputError> {
        self.file.commit()?;
        self.dir.record(&self.rel);
        Ok(())
    }

    /// The writer.
    pub fn writer(&mut self) -> &mut AtomicFile {
        &mut self.file
    }
}

/// Replaces every character of `name` that is not `A-Z a-z 0-9 . _ -` by `_` and strips
/// leading dots and dashes, so a scenario name can name a folder without leaving its parent.
pub fn sanitize(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let s = s.trim_start_matches(['.', '-']).to_string();
    let s: String = s.chars().take(80).collect();
    if s.is_empty() { "scenario".into() } else { s }
}

/// `YYYYMMDDTHHMMSSZ` for a Unix time (UTC).
pub fn utc_stamp(unix_secs: u64) -> String {
    let days = (unix_secs / 86_400) as i64;
    let rem = unix_secs % 86_400;
    // Civil from days (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// A new, unique folder `parent/<name>-<UTC stamp>[-N]`, created atomically.
pub fn unique_folder(parent: &Path, name: &str) -> Result<PathBuf, OutputError> {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let base = format!("{}-{}", sanitize(name), utc_stamp(secs));
    std::fs::create_dir_all(parent).map_err(|e| io(parent, e))?;
    for n in 0..10_000u32 {
        let dir = if n == 0 {
            parent.join(&base)
        } else {
            parent.join(format!("{base}-{n}"))
        };
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(io(&dir, e)),
        }
    }
    Err(io(parent, "no free folder name"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps_match_known_dates() {
        assert_eq!(utc_stamp(0), "19700101T000000Z");
        assert_eq!(utc_stamp(951_782_400), "20000229T000000Z");
        assert_eq!(utc_stamp(1_797_169_501), "20261213T134501Z");
    }

    #[test]
    fn names_are_sanitized() {
        assert_eq!(sanitize("../../x"), "_.._x");
        assert_eq!(sanitize("/abs/path"), "_abs_path");
        assert_eq!(sanitize("ok-name_1.2"), "ok-name_1.2");
        assert_eq!(sanitize("..."), "scenario");
        assert!(is_temporary(".trajectory.csv.tmp-1234"));
        assert!(!is_temporary("trajectory.csv"));
        assert!(!is_temporary(".x.tmp-"));
    }

    #[test]
    fn patterns_match_digits_only() {
        let p = "traces/run-*.parquet";
        assert!(pattern_matches(p, "traces/run-0.parquet"));
        assert!(pattern_matches(p, "traces/run-123456.parquet"));
        assert!(!pattern_matches(p, "traces/run-.parquet"));
        assert!(!pattern_matches(p, "traces/run-1a.parquet"));
        assert!(!pattern_matches(p, "traces/run-1/x.parquet"));
        assert!(!pattern_matches(p, "traces/mine.parquet"));
        assert!(!pattern_matches("runs.csv", "runs.csv"));
    }

    #[test]
    fn a_marker_names_its_writer_and_old_markers_are_recognised_by_their_files() {
        let d = std::env::temp_dir().join(format!("quadctl-marker-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let dir = OutputDir::open(&d, Writer::Sweep, false, &[]).unwrap();
        dir.write("study.json", b"{}").unwrap();
        dir.finish().unwrap();
        let (w, files) = read_marker(&d.join(MARKER));
        assert_eq!(w, Some(Writer::Sweep));
        assert!(files.contains("study.json") && !files.contains(INCOMPLETE));
        assert!(!d.join(LOCK).exists());
        let e = OutputDir::open(&d, Writer::Run, false, &[]).unwrap_err();
        assert!(
            matches!(e, OutputError::OtherCommand { by: "sweep", .. }),
            "{e}"
        );
        // A marker of an earlier version (no command): a study, from its files.
        std::fs::write(
            d.join(MARKER),
            "written by quadctl 0.1.0; the files\nstudy.json\n",
        )
        .unwrap();
        std::fs::write(d.join(".runs.journal"), "{}\n").unwrap();
        let e = OutputDir::open(&d, Writer::Report, false, &[]).unwrap_err();
        assert!(
            matches!(e, OutputError::OtherCommand { by: "sweep", .. }),
            "{e}"
        );
        // …whose journal, unlisted then, is taken as quadctl's.
        let dir = OutputDir::open(&d, Writer::Sweep, false, &[".runs.journal".into()]).unwrap();
        drop(dir);
        let _ = std::fs::remove_dir_all(&d);
    }
}
