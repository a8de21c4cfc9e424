//! Ctrl-C. While a long loop that checks for it runs (today the frames of `render --ramp`), the
//! first press asks it to stop before its next step: the command then ends with exit code 130
//! (as a shell reports SIGINT), its hidden folder of frames or partial video removed and the
//! output as it was before the run. A second press, or a press anywhere else, ends the process
//! at once, as Ctrl-C does without a handler, after removing the hidden files and folders that
//! are registered with [`remove_on_forced_stop`] (a ramp's frames or partial video), and the
//! empty folders the run created ([`remove_on_forced_stop_if_empty`]), and the staging files of
//! a command's outputs: the other commands write each output whole, through a temporary file
//! that lives for one write (`detect --overlay` writes each overlay as its input is read, the
//! CSV at the end), and a forced stop waits for such a write to end
//! ([`myoface_files::finish_writes`]). While
//! finished outputs are being renamed into place ([`committing`]), a press waits for the
//! renames.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

static PRESSED: AtomicBool = AtomicBool::new(false);
/// Set while a forced stop removes the temporaries and ends the process.
static STOPPING: AtomicBool = AtomicBool::new(false);

/// Called by `main` before it returns: while a forced stop is ending the process, the main
/// thread waits for it rather than exit alongside it (two threads in `exit` at once is
/// undefined, and once killed the process by a signal instead of exit code 130).
pub(crate) fn wait_for_a_forced_stop() {
    while STOPPING.load(Ordering::SeqCst) {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}
/// How many [`checking`] guards are alive.
static CHECKING: AtomicUsize = AtomicUsize::new(0);
/// How many [`committing`] guards are alive.
static COMMITTING: AtomicUsize = AtomicUsize::new(0);
/// The longest a forced stop waits for the writes under way ([`myoface_files::finish_writes`]):
/// a write that hangs (a file system that stopped answering) must not keep Ctrl-C from ending
/// the process.
const MOST_WAIT_FOR_WRITES: std::time::Duration = std::time::Duration::from_secs(2);
/// What a forced stop removes: the paths of the live [`Temporary`] guards, each with whether
/// it goes only when empty.
static TEMPORARIES: Mutex<Vec<(PathBuf, bool)>> = Mutex::new(Vec::new());

/// A hidden file or folder that a forced stop (the second Ctrl-C) removes before the process
/// ends, while this guard lives; its owner removes it itself on every other way out.
pub(crate) struct Temporary(PathBuf);

/// Registers `path` (a file, or a folder with all in it) for removal by a forced stop.
pub(crate) fn remove_on_forced_stop(path: &Path) -> Temporary {
    register(path, false)
}

/// Registers a folder the run created for removal by a forced stop if it is empty then (after
/// the temporaries in it are gone): a folder that holds files is an output, or the user's.
pub(crate) fn remove_on_forced_stop_if_empty(folder: &Path) -> Temporary {
    register(folder, true)
}

fn register(path: &Path, only_if_empty: bool) -> Temporary {
    lock_temporaries().push((path.to_owned(), only_if_empty));
    Temporary(path.to_owned())
}

impl Drop for Temporary {
    fn drop(&mut self) {
        let mut list = lock_temporaries();
        if let Some(k) = list.iter().position(|(p, _)| *p == self.0) {
            list.swap_remove(k);
        }
    }
}

fn lock_temporaries() -> std::sync::MutexGuard<'static, Vec<(PathBuf, bool)>> {
    // A panic while it was held leaves the list as it was, which is still right.
    TEMPORARIES.lock().unwrap_or_else(|e| e.into_inner())
}

/// Ends the process with exit code 130 after removing the registered temporaries. A ramp's
/// ffmpeg, should it still be running (a terminal's Ctrl-C stops it too), has its partial file
/// removed under it and ends once its input closes with the process.
fn stop_at_once() -> ! {
    STOPPING.store(true, Ordering::SeqCst);
    // Every output goes through `write_replacing`, whose temporary file only it knows: the
    // writes under way end first (a Ctrl-C during `detect --overlay` had left a hidden
    // `.myoface-*.partial` in one run of eight), and later ones write nothing.
    myoface_files::finish_writes(MOST_WAIT_FOR_WRITES);
    let paths: Vec<(PathBuf, bool)> = lock_temporaries().clone();
    let (folders, temporaries): (Vec<_>, Vec<_>) = paths.into_iter().partition(|(_, e)| *e);
    // Only what is still there: a partial video already renamed into place is the output. At
    // once, with no second look: a pause here let the main thread reach its own exit while
    // this one exited, and the process died of a signal instead of exiting with 130.
    let mut removed = 0;
    for (path, _) in &temporaries {
        let gone = if path.is_dir() {
            std::fs::remove_dir_all(path)
        } else {
            std::fs::remove_file(path)
        };
        removed += usize::from(gone.is_ok());
    }
    // Then the folders the run made, if they are empty now.
    removed += folders
        .iter()
        .filter(|(path, _)| std::fs::remove_dir(path).is_ok())
        .count();
    // The claim only where something was removed (a press between the main thread's own
    // clean-up and its message finds nothing left); the stop is said either way.
    // Not `eprintln!`, which panics when standard error cannot be written (`2>/dev/full`): the
    // panic would end this thread with the stop begun, and the process would never exit.
    let said = if removed > 0 {
        "\nmyoface: stopped at once by Ctrl-C; the outputs are as they were before the run"
    } else {
        "\nmyoface: stopped at once by Ctrl-C"
    };
    let _ = writeln!(std::io::stderr(), "{said}");
    std::process::exit(130);
}

/// Counts itself in one of the counters above while it lives.
pub(crate) struct Guard(&'static AtomicUsize);

impl Guard {
    fn new(counter: &'static AtomicUsize) -> Self {
        counter.fetch_add(1, Ordering::SeqCst);
        Self(counter)
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Held by a loop that calls [`check`] before each step: while one is alive, the first Ctrl-C
/// only asks it to stop.
pub(crate) fn checking() -> Guard {
    Guard::new(&CHECKING)
}

/// Held while finished outputs are moved into place (a few renames): Ctrl-C then waits for
/// the moves, so that it never leaves some outputs new and others old. The command then ends as
/// it would have without the press.
pub(crate) fn committing() -> Guard {
    Guard::new(&COMMITTING)
}

/// The error of a command stopped by Ctrl-C.
#[derive(Debug)]
pub(crate) struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted by Ctrl-C: the outputs are as they were before the run")
    }
}

impl std::error::Error for Interrupted {}

/// Installs the handler. Without it Ctrl-C still stops the process, only less tidily, so a
/// failure is a warning.
pub(crate) fn install() {
    let handler = || {
        let again = PRESSED.swap(true, Ordering::SeqCst);
        if COMMITTING.load(Ordering::SeqCst) > 0 {
            let _ = writeln!(
                std::io::stderr(),
                "\nmyoface: Ctrl-C while the outputs are moved into place: they are, first"
            );
            return;
        }
        if CHECKING.load(Ordering::SeqCst) == 0 || again {
            stop_at_once();
        }
        // Not `eprintln!` (see `stop_at_once`): a panic would end the thread that handles the
        // presses to come.
        let _ = writeln!(
            std::io::stderr(),
            "\nmyoface: stopping before the next step (Ctrl-C again to stop at once)"
        );
    };
    if let Err(e) = ctrlc::set_handler(handler) {
        tracing::warn!("Ctrl-C will stop myoface at once, without tidying up: {e}");
    }
}

/// An [`Interrupted`] error once Ctrl-C has been pressed.
pub(crate) fn check() -> anyhow::Result<()> {
    if PRESSED.load(Ordering::SeqCst) {
        Err(Interrupted.into())
    } else {
        Ok(())
    }
}

/// `result`, except that an error after Ctrl-C is [`Interrupted`]: a terminal's Ctrl-C also stops
/// the children (ffmpeg), whose failure is then no error of its own.
pub(crate) fn or_interrupted<T>(result: anyhow::Result<T>) -> anyhow::Result<T> {
    match result {
        Err(_) if PRESSED.load(Ordering::SeqCst) => Err(Interrupted.into()),
        r => r,
    }
}
