//! Output files, for every crate of the workspace: each is written to a temporary file of a
//! fresh name beside it and renamed into place, so that an existing file is replaced whole or
//! not at all and no file of the user's is touched on the way. A program about to end at
//! once (on a second Ctrl-C or SIGTERM) calls [`finish_writes`] first, so that no temporary
//! file is left.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// How many writes are under way, and whether new ones are refused ([`finish_writes`]).
static WRITES: AtomicUsize = AtomicUsize::new(0);
static FINISHING: AtomicBool = AtomicBool::new(false);

/// For a program about to end without returning (a forced stop: `process::exit` from a signal
/// handler's thread): refuses every write that begins from now on, with an error of kind
/// [`std::io::ErrorKind::Interrupted`] and before it makes a file, and waits at most `most` for
/// those under way to end, so that none leaves its temporary file behind (their names are
/// known only to the writers). Returns whether they all ended in time.
pub fn finish_writes(most: Duration) -> bool {
    FINISHING.store(true, Ordering::SeqCst);
    let start = Instant::now();
    while WRITES.load(Ordering::SeqCst) > 0 {
        if start.elapsed() >= most {
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    true
}

/// Counts a write under way while it lives.
struct Writing;

impl Writing {
    fn begin() -> std::io::Result<Self> {
        // Counted before the flag is looked at, and the flag set before the count is (both
        // SeqCst): either this write sees the flag, or `finish_writes` sees this write.
        WRITES.fetch_add(1, Ordering::SeqCst);
        let writing = Self;
        if FINISHING.load(Ordering::SeqCst) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::Interrupted,
                "not written: the program is ending",
            ));
        }
        Ok(writing)
    }
}

impl Drop for Writing {
    fn drop(&mut self) {
        WRITES.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Writes `bytes` to `path` through a temporary file beside it, of a fresh name and created new
/// (never a file of the user's nor a link), synced and then renamed over `path`: an existing
/// file is replaced whole or not at all, and a failed write leaves no temporary file behind.
/// The error is the system's alone (its kind and text, e.g. "No space left on device"): the
/// caller names `path`, and the temporary file, gone by then, is not named. A file replaced
/// keeps its permissions ([`keep_permissions`]). After [`finish_writes`] it writes nothing and
/// fails.
pub fn write_replacing(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let _writing = Writing::begin()?;
    write_through_temporary(path, bytes).map_err(system_error)
}

/// Gives `replacement` the permissions of the regular file at `existing`, if there is one, so
/// that a file replaced keeps them (a private 0600 file came back 0644). A link at `existing` is
/// replaced by the file like any other name, its target left as it was.
pub fn keep_permissions(existing: &Path, replacement: &Path) -> std::io::Result<()> {
    match std::fs::symlink_metadata(existing) {
        Ok(meta) if meta.is_file() => std::fs::set_permissions(replacement, meta.permissions()),
        _ => Ok(()),
    }
}

/// `tempfile`'s errors end their text with the temporary file's path (` at path "..."`), a
/// hidden name that is gone by the time the user reads it: the system's text alone is kept.
fn system_error(e: std::io::Error) -> std::io::Error {
    let text = e.to_string();
    match text.split_once(" at path \"") {
        Some((system, _)) => std::io::Error::new(e.kind(), system.to_owned()),
        None => e,
    }
}

fn write_through_temporary(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".myoface-").suffix(".partial");
    // The permissions of a file made by `File::create` (tempfile's own are the owner's only).
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    let mut file = builder.tempfile_in(folder)?;
    file.write_all(bytes)?;
    keep_permissions(path, file.path())?;
    file.as_file().sync_all()?;
    file.persist(path).map_err(|e| e.error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file of the user's named like a temporary (`out.csv.partial`) stays as it was, nothing
    /// else is left beside the output, and the output has the permissions of a file made by
    /// `File::create`. Every writer of the workspace goes through here.
    #[test]
    fn writing_replaces_the_output_and_leaves_the_files_beside_it_alone() {
        let dir = std::env::temp_dir().join(format!("myoface-mlp-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let theirs = dir.join("out.csv.partial");
        std::fs::write(&theirs, "the user's notes").unwrap();
        let reference = dir.join("reference");
        std::fs::File::create(&reference).unwrap();
        let path = dir.join("out.csv");
        write_replacing(&path, b"first").unwrap();
        write_replacing(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert_eq!(
            std::fs::read_to_string(&theirs).unwrap(),
            "the user's notes"
        );
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 3);
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions();
        assert_eq!(mode(&path), mode(&reference));
        // A private file stays private when it is replaced.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
            write_replacing(&path, b"third").unwrap();
            assert_eq!(mode(&path).mode() & 0o777, 0o600);
            std::fs::set_permissions(&path, mode(&reference)).unwrap();
        }
        // Into a folder that is not there: an error, and nothing made.
        let missing = dir.join("no such folder").join("out.csv");
        let e = write_replacing(&missing, b"x").unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
        // The system's error alone, once, without the temporary file's name.
        let text = e.to_string();
        assert!(
            !text.contains(".partial") && !text.contains(" at path "),
            "{text}"
        );
        assert!(text.starts_with("No such file or directory"), "{text}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
