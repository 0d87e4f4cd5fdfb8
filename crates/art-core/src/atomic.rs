//! Output folders that appear whole or not at all: everything is written into
//! a hidden sibling folder, which is renamed onto the final path only when the
//! caller commits. Dropping an uncommitted [`AtomicDir`] removes it. A
//! committed folder holds the marker file [`OUTPUT_MARKER`], by which
//! [`claim_output`] knows that a folder a user names with `-o` is one of our
//! own outputs, which may be replaced, and not their data.

use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// The file every committed [`AtomicDir`] holds: "an art command wrote this
/// folder, and may replace it".
pub const OUTPUT_MARKER: &str = ".art-output";

/// A folder being written; see the module docs.
#[derive(Debug)]
pub struct AtomicDir {
    tmp: PathBuf,
    target: PathBuf,
    committed: bool,
}

impl AtomicDir {
    /// Starts writing the folder `target` (its parent is created if needed).
    pub fn create(target: impl AsRef<Path>) -> Result<Self> {
        let target = target.as_ref().to_path_buf();
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        remove_stale_folders(&parent, &name);
        let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        }
        std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        if let Ok(mut known) = TEMPORARY_NAMES.lock() {
            known.push((tmp.clone(), target.clone()));
        }
        Ok(AtomicDir { tmp, target, committed: false })
    }

    /// Where to write the folder's contents until [`commit`](Self::commit).
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// The final path.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the finished folder onto the target, replacing what was there.
    pub fn commit(mut self) -> Result<PathBuf> {
        let marker = self.tmp.join(OUTPUT_MARKER);
        std::fs::write(&marker, b"written by art; an art command may replace this folder\n")
            .map_err(|e| Error::io(&self.target, e))?;
        if self.target.exists() {
            let old = self.tmp.with_extension("old");
            std::fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
            std::fs::rename(&self.tmp, &self.target).map_err(|e| Error::io(&self.target, e))?;
            let _ = std::fs::remove_dir_all(&old);
        } else {
            std::fs::rename(&self.tmp, &self.target).map_err(|e| Error::io(&self.target, e))?;
        }
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for AtomicDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// Every temporary folder this process has written, with its target: for
/// [`in_user_terms`].
static TEMPORARY_NAMES: std::sync::Mutex<Vec<(PathBuf, PathBuf)>> =
    std::sync::Mutex::new(Vec::new());

/// `message` (an error's text) with every temporary folder this process
/// wrote replaced by the output path the user named: an error while writing
/// `out/.rec.tmp-42/meshes/part_0.obj` reads `out/rec/meshes/part_0.obj`.
pub fn in_user_terms(message: &str) -> String {
    let Ok(known) = TEMPORARY_NAMES.lock() else { return message.to_string() };
    let mut text = message.to_string();
    // Longest first, so that a folder inside another maps whole.
    let mut pairs: Vec<&(PathBuf, PathBuf)> = known.iter().collect();
    pairs.sort_by_key(|(tmp, _)| std::cmp::Reverse(tmp.as_os_str().len()));
    for (tmp, target) in pairs {
        text = text.replace(&*tmp.to_string_lossy(), &target.to_string_lossy());
    }
    text
}

/// Removes what killed processes left of earlier writes of `name` in
/// `parent`: the folders `.NAME.tmp-PID` (and `.NAME.tmp-PID.old`) of a PID
/// that no longer runs. Only where the running processes can be listed
/// (`/proc`); elsewhere they stay. Best effort: a folder that cannot be
/// removed is left.
fn remove_stale_folders(parent: &Path, name: &str) {
    let proc = Path::new("/proc/self");
    if !proc.exists() {
        return;
    }
    let prefix = format!(".{name}.tmp-");
    let Ok(entries) = std::fs::read_dir(parent) else { return };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(rest) = file_name.to_str().and_then(|n| n.strip_prefix(&prefix)) else {
            continue;
        };
        let pid = rest.strip_suffix(".old").unwrap_or(rest);
        let Ok(pid) = pid.parse::<u32>() else { continue };
        let alive = Path::new("/proc").join(pid.to_string()).exists();
        if !alive && entry.path().is_dir() {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// A claim on an output folder ([`claim_output`]): while it lives, no other
/// art process can claim the same folder. Dropping it releases the claim.
#[derive(Debug)]
pub struct OutputClaim {
    lock: Option<(std::fs::File, PathBuf)>,
}

impl Drop for OutputClaim {
    fn drop(&mut self) {
        if let Some((file, path)) = self.lock.take() {
            let _ = std::fs::remove_file(&path);
            drop(file);
        }
    }
}

/// Checks, before any work, that the folder `target` a user gave as `-o`
/// may be written (and replaced) by an [`AtomicDir`], and claims it:
///
/// - it may not be, or contain, any of `inputs` (their data would go with
///   it), nor the current folder or one above it;
/// - an existing `target` must be a folder, and one that an art command
///   wrote (it holds [`OUTPUT_MARKER`]) or an empty one, unless `force`;
/// - no other art process may be writing it (a lock file beside it,
///   `.NAME.lock`, held until the claim is dropped).
pub fn claim_output(target: &Path, inputs: &[&Path], force: bool) -> Result<OutputClaim> {
    let out = absolute(target)?;
    let cwd = std::env::current_dir().map_err(|e| Error::io(target, e))?;
    if cwd.canonicalize().unwrap_or(cwd).starts_with(&out) {
        return Err(refuse(
            target,
            "is the current folder or one above it; name a new folder for the output".into(),
        ));
    }
    refuse_inputs(target, &out, inputs)?;
    if out.exists() {
        let mut entries = std::fs::read_dir(&out).map_err(|e| Error::io(target, e))?;
        let empty = entries.next().is_none();
        if !force && !empty && !out.join(OUTPUT_MARKER).is_file() {
            return Err(refuse(
                target,
                format!(
                    "exists and is not an art output (no {OUTPUT_MARKER} in it), so it is not \
                     replaced; remove it, name another folder, or pass --force to replace it"
                ),
            ));
        }
    }
    lock(target, &out)
}

/// Checks, before any work, that the folder `target` a user gave as `-o`
/// to a command that adds to it step by step and never replaces or empties
/// it (`art train`'s run folder, `art generate`'s dataset) may be written,
/// and claims it: it may not be, or contain, any of `inputs`, an existing
/// `target` must be a folder, and no other art process may be writing it
/// (the lock of [`claim_output`]). What may already be in it is the
/// command's to decide.
pub fn claim_growing_folder(target: &Path, inputs: &[&Path]) -> Result<OutputClaim> {
    let out = absolute(target)?;
    refuse_inputs(target, &out, inputs)?;
    lock(target, &out)
}

/// An error about the output folder `target`.
fn refuse(target: &Path, message: String) -> Error {
    Error::io(target, std::io::Error::new(std::io::ErrorKind::InvalidInput, message))
}

/// `p` made absolute: canonical where it exists, else its parent's
/// canonical form with its name.
fn absolute(p: &Path) -> Result<PathBuf> {
    if let Ok(c) = p.canonicalize() {
        return Ok(c);
    }
    let cwd = std::env::current_dir().map_err(|e| Error::io(p, e))?;
    let joined = cwd.join(p);
    match (joined.parent(), joined.file_name()) {
        (Some(parent), Some(name)) => {
            Ok(parent.canonicalize().unwrap_or_else(|_| parent.to_path_buf()).join(name))
        }
        _ => Ok(joined),
    }
}

/// Refuses an output `out` (`target` as the user named it) that is, or
/// holds, one of `inputs`, or that exists and is not a folder.
fn refuse_inputs(target: &Path, out: &Path, inputs: &[&Path]) -> Result<()> {
    for input in inputs {
        let inp = absolute(input)?;
        if inp.starts_with(out) {
            return Err(refuse(
                target,
                format!(
                    "holds the input {}, which writing there would destroy; name another \
                     output folder",
                    input.display()
                ),
            ));
        }
    }
    if out.exists() && !out.is_dir() {
        return Err(refuse(target, "exists and is not a folder".into()));
    }
    Ok(())
}

/// Takes the lock file beside `out` (`target` as the user named it),
/// `.NAME.lock`, or fails at once when another art process holds it.
fn lock(target: &Path, out: &Path) -> Result<OutputClaim> {
    let (parent, name) = match (out.parent(), out.file_name()) {
        (Some(p), Some(n)) => (p.to_path_buf(), n.to_string_lossy().into_owned()),
        _ => return Err(refuse(target, "is not a folder that can be written".into())),
    };
    std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
    let lock_path = parent.join(format!(".{name}.lock"));
    // The holder removes the lock file when it is done, so a lock taken on a
    // file that has meanwhile been removed (or replaced) guards nothing: then
    // try again on the file that is there now.
    for _ in 0..8 {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(|e| Error::io(&lock_path, e))?;
        match file.try_lock() {
            Ok(()) if same_file(&file, &lock_path) => {
                return Ok(OutputClaim { lock: Some((file, lock_path)) })
            }
            Ok(()) => continue,
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(refuse(
                    target,
                    "is being written by another art process (its lock file is held); wait for \
                     it or name another folder"
                        .into(),
                ))
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(Error::io(&lock_path, e)),
        }
    }
    Err(refuse(target, "its lock file keeps changing; another art process is writing it".into()))
}

/// Whether the open `file` is the one at `path` now.
fn same_file(file: &std::fs::File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

/// Writes one file atomically (temporary sibling, then rename).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_file_name(format!(
        ".{}.tmp-{}",
        path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        std::process::id()
    ));
    if path.is_dir() {
        let e = std::io::Error::new(std::io::ErrorKind::IsADirectory, "is a folder, not a file");
        return Err(Error::io(path, e));
    }
    // Errors name the user's path, never the temporary one.
    let written = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    written.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uncommitted_folder_leaves_nothing() {
        let root = tempfile::tempdir().expect("tempdir");
        let target = root.path().join("out");
        {
            let d = AtomicDir::create(&target).expect("create");
            std::fs::write(d.path().join("a.txt"), "x").expect("write");
        }
        assert!(!target.exists());
        assert_eq!(std::fs::read_dir(root.path()).expect("read").count(), 0);
        let d = AtomicDir::create(&target).expect("create");
        std::fs::write(d.path().join("a.txt"), "y").expect("write");
        d.commit().expect("commit");
        assert_eq!(std::fs::read_to_string(target.join("a.txt")).expect("read"), "y");
        assert!(target.join(OUTPUT_MARKER).is_file());
    }

    #[test]
    fn errors_read_in_the_paths_the_user_named() {
        let root = tempfile::tempdir().expect("tempdir");
        let target = root.path().join("rec");
        let d = AtomicDir::create(&target).expect("create");
        let inside = d.path().join("meshes/part_0.obj");
        let message = format!("{}: No space left on device", inside.display());
        let mapped = in_user_terms(&message);
        assert_eq!(
            mapped,
            format!("{}: No space left on device", target.join("meshes/part_0.obj").display())
        );
        drop(d);
        assert_eq!(in_user_terms(&message), mapped, "also after the folder is gone");
    }

    #[test]
    fn a_new_write_removes_what_a_killed_process_left() {
        let root = tempfile::tempdir().expect("tempdir");
        let target = root.path().join("out");
        // No process has PID u32::MAX - 1 (Linux caps PIDs at 2^22); this
        // process's own PID is alive.
        let dead = root.path().join(format!(".out.tmp-{}", u32::MAX - 1));
        let other = root.path().join(format!(".other.tmp-{}", u32::MAX - 1));
        for d in [&dead, &other] {
            std::fs::create_dir_all(d.join("x")).expect("mkdir");
        }
        let d = AtomicDir::create(&target).expect("create");
        if Path::new("/proc/self").exists() {
            assert!(!dead.exists(), "a dead process's folder is removed");
        }
        assert!(other.exists(), "another output's folder is left");
        d.commit().expect("commit");
    }

    #[test]
    fn a_file_written_onto_a_folder_is_an_error_and_leaves_nothing() {
        let root = tempfile::tempdir().expect("tempdir");
        let dir = root.path().join("dir");
        std::fs::create_dir(&dir).expect("mkdir");
        let err = write_file(&dir, b"x").expect_err("a folder").to_string();
        assert!(err.contains("dir") && !err.contains(".tmp-"), "{err}");
        let missing = root.path().join("no/such/file.json");
        let err = write_file(&missing, b"x").expect_err("no parent").to_string();
        assert!(err.contains("file.json") && !err.contains(".tmp-"), "{err}");
        let names: Vec<_> = std::fs::read_dir(root.path()).expect("ls").flatten().collect();
        assert_eq!(names.len(), 1, "only dir/ is left: {names:?}");
    }

    #[test]
    fn an_output_claim_protects_inputs_and_other_data() {
        let root = tempfile::tempdir().expect("tempdir");
        let input = root.path().join("cap");
        std::fs::create_dir_all(input.join("images")).expect("mkdir");
        let msg = |r: Result<OutputClaim>| r.expect_err("refused").to_string();
        // the input itself, and a folder above it
        assert!(msg(claim_output(&input, &[&input], false)).contains("holds the input"));
        assert!(msg(claim_output(root.path(), &[&input], true)).contains("holds the input"));
        // a folder of someone's data, unless --force
        let data = root.path().join("data");
        std::fs::create_dir_all(&data).expect("mkdir");
        std::fs::write(data.join("keep"), "x").expect("write");
        assert!(msg(claim_output(&data, &[&input], false)).contains("not an art output"));
        drop(claim_output(&data, &[&input], true).expect("forced"));
        // a file
        let file = root.path().join("file");
        std::fs::write(&file, "x").expect("write");
        assert!(msg(claim_output(&file, &[], true)).contains("not a folder"));
        // new, empty and our own outputs are fine; a second claim waits
        let out = root.path().join("out");
        let claim = claim_output(&out, &[&input], false).expect("new folder");
        assert!(msg(claim_output(&out, &[&input], false)).contains("another art process"));
        let d = AtomicDir::create(&out).expect("create");
        d.commit().expect("commit");
        drop(claim);
        drop(claim_output(&out, &[&input], false).expect("our own output"));
        assert!(!root.path().join(".out.lock").exists(), "the lock file goes with the claim");
    }
}
