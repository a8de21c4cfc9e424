//! Ctrl-C, and on Unix SIGTERM (what `kill`, `timeout` and a batch system's time limit send),
//! which is handled the same way. While a long loop that checks for it runs (today the frames of
//! `render --ramp`), the first signal asks it to stop before its next step: the command then
//! ends with exit code 128 plus the signal's number, as a shell reports a process the signal
//! killed (130 for Ctrl-C, 143 for SIGTERM), its hidden folder of frames or partial video removed
//! and the output as it was before the run. A second signal, or one anywhere else, ends the
//! process at once, as the signal does without a handler, after removing the hidden files and
//! folders that are registered with [`remove_on_forced_stop`] (a ramp's frames or partial
//! video), and the empty folders the run created ([`remove_on_forced_stop_if_empty`]), and the
//! staging files of a command's outputs: the other commands write each output whole, through a
//! temporary file that lives for one write (`detect --overlay` writes each overlay as its input
//! is read, the CSV at the end), and a forced stop waits for such a write to end
//! ([`myoface_files::finish_writes`]). While finished outputs are being renamed into place
//! ([`committing`]), a signal waits for the renames. SIGHUP is left as it is: a run started
//! under `nohup` must keep ignoring it.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicUsize, Ordering};

static PRESSED: AtomicBool = AtomicBool::new(false);
/// The number of the first signal received (0 before any): the one that asked a loop to stop,
/// which the command's error and exit code name.
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// SIGINT's number, Ctrl-C's: 2 on every platform, Windows' C runtime included.
const SIGINT: i32 = 2;
#[cfg(unix)]
use signal_hook::consts::SIGTERM;
/// Set while a forced stop removes the temporaries and ends the process.
static STOPPING: AtomicBool = AtomicBool::new(false);

/// Claims the process's end, so that only one thread calls `exit` (two at once is undefined,
/// and once killed the process by a signal instead of exit code 130 or 143): called by `main`
/// before it returns and by a forced stop. A thread that finds the end already claimed waits
/// for the one that claimed it to end the process.
pub(crate) fn claim_the_exit() {
    if STOPPING.swap(true, Ordering::SeqCst) {
        loop {
            std::thread::park();
        }
    }
}
/// How many [`checking`] guards are alive.
static CHECKING: AtomicUsize = AtomicUsize::new(0);
/// How many [`committing`] guards are alive.
static COMMITTING: AtomicUsize = AtomicUsize::new(0);
/// The longest a forced stop waits for the writes under way ([`myoface_files::finish_writes`]):
/// a write that hangs (a file system that stopped answering) must not keep a signal from ending
/// the process.
const MOST_WAIT_FOR_WRITES: std::time::Duration = std::time::Duration::from_secs(2);
/// What a forced stop removes: the paths of the live [`Temporary`] guards, each with whether
/// it goes only when empty.
static TEMPORARIES: Mutex<Vec<(PathBuf, bool)>> = Mutex::new(Vec::new());

/// A hidden file or folder that a forced stop (a second Ctrl-C or SIGTERM) removes before the
/// process ends, while this guard lives; its owner removes it itself on every other way out.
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

/// What the messages call `signal`.
fn name_of(signal: i32) -> &'static str {
    match signal {
        #[cfg(unix)]
        SIGTERM => "SIGTERM",
        _ => "Ctrl-C",
    }
}

/// The exit code of a process that `signal` stopped: 128 plus its number, as a shell reports a
/// process that the signal killed.
fn exit_code_of(signal: i32) -> u8 {
    128 + signal as u8
}

/// The exit code of a command that a signal asked to stop ([`Interrupted`]).
pub(crate) fn exit_code() -> u8 {
    exit_code_of(first_signal())
}

/// The first signal received, SIGINT before any.
fn first_signal() -> i32 {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => SIGINT,
        signal => signal,
    }
}

/// Ends the process after removing the registered temporaries, with the exit code of `signal`,
/// the one that forced the stop. A ramp's ffmpeg, should it still be running (a terminal's
/// Ctrl-C stops it too), has its partial file removed under it and ends once its input closes
/// with the process. Only the first caller goes on: Ctrl-C and SIGTERM each have a thread, and
/// two threads in `exit` at once is undefined.
fn stop_at_once(signal: i32) -> ! {
    claim_the_exit();
    // Every output goes through `write_replacing`, whose temporary file only it knows: the
    // writes under way end first (a Ctrl-C during `detect --overlay` had left a hidden
    // `.myoface-*.partial` in one run of eight), and later ones write nothing.
    myoface_files::finish_writes(MOST_WAIT_FOR_WRITES);
    let paths: Vec<(PathBuf, bool)> = lock_temporaries().clone();
    let (folders, temporaries): (Vec<_>, Vec<_>) = paths.into_iter().partition(|(_, e)| *e);
    // Only what is still there: a partial video already renamed into place is the output. At
    // once, with no second look: a pause here let the main thread reach its own exit while
    // this one exited, and the process died of a signal instead of exiting with its code.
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
    // clean-up and its message finds nothing left); the stop is said either way. With `tell!`,
    // which cannot panic: a panic here would end this thread with the stop begun, and the
    // process would never exit.
    let name = name_of(signal);
    if removed > 0 {
        tell!("\nmyoface: stopped at once by {name}; the outputs are as they were before the run");
    } else {
        tell!("\nmyoface: stopped at once by {name}");
    }
    std::process::exit(exit_code_of(signal).into());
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

/// Held by a loop that calls [`check`] before each step: while one is alive, the first signal
/// only asks it to stop.
pub(crate) fn checking() -> Guard {
    Guard::new(&CHECKING)
}

/// Held while finished outputs are moved into place (a few renames): a signal then waits for
/// the moves, so that it never leaves some outputs new and others old. The command then ends as
/// it would have without the signal.
pub(crate) fn committing() -> Guard {
    Guard::new(&COMMITTING)
}

/// The error of a command stopped by Ctrl-C or SIGTERM.
#[derive(Debug)]
pub(crate) struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interrupted by {}: the outputs are as they were before the run",
            name_of(first_signal())
        )
    }
}

impl std::error::Error for Interrupted {}

/// What a signal does: a first one while a [`checking`] loop runs asks it to stop; any other
/// stops the process at once (after the outputs being moved into place are).
fn received(signal: i32) {
    let _ = SIGNAL.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
    let again = PRESSED.swap(true, Ordering::SeqCst);
    if COMMITTING.load(Ordering::SeqCst) > 0 {
        tell!(
            "\nmyoface: {} while the outputs are moved into place: they are, first",
            name_of(signal)
        );
        return;
    }
    if CHECKING.load(Ordering::SeqCst) == 0 || again {
        stop_at_once(signal);
    }
    if signal == SIGINT {
        tell!("\nmyoface: stopping before the next step (Ctrl-C again to stop at once)");
    } else {
        tell!(
            "\nmyoface: {} received, stopping before the next step (a second signal stops at \
             once)",
            name_of(signal)
        );
    }
}

/// Installs the handlers. Without them the signals still stop the process, only less tidily,
/// so a failure is a warning.
pub(crate) fn install() {
    if let Err(e) = ctrlc::set_handler(|| received(SIGINT)) {
        tracing::warn!("Ctrl-C will stop myoface at once, without tidying up: {e}");
    }
    // The thread registers SIGTERM itself (registered first, a thread that then failed to
    // start would have left SIGTERM caught by nothing, so ignored), and says when it has, so
    // that from here on SIGTERM tidies up.
    #[cfg(unix)]
    {
        let (registered, told) = std::sync::mpsc::channel();
        let listening = std::thread::Builder::new()
            .name("myoface-sigterm".into())
            .spawn(
                move || match signal_hook::iterator::Signals::new([SIGTERM]) {
                    Ok(mut signals) => {
                        let _ = registered.send(Ok(()));
                        signals.forever().for_each(received);
                    }
                    Err(e) => {
                        let _ = registered.send(Err(e));
                    }
                },
            );
        let result = listening.and_then(|_| {
            told.recv()
                .unwrap_or_else(|_| Err(std::io::Error::other("its thread ended")))
        });
        if let Err(e) = result {
            tracing::warn!("SIGTERM will stop myoface at once, without tidying up: {e}");
        }
    }
}

/// An [`Interrupted`] error once Ctrl-C has been pressed or SIGTERM received.
pub(crate) fn check() -> anyhow::Result<()> {
    if PRESSED.load(Ordering::SeqCst) {
        Err(Interrupted.into())
    } else {
        Ok(())
    }
}

/// `result`, except that an error after a signal is [`Interrupted`]: a terminal's Ctrl-C also
/// stops the children (ffmpeg), whose failure is then no error of its own.
pub(crate) fn or_interrupted<T>(result: anyhow::Result<T>) -> anyhow::Result<T> {
    match result {
        Err(_) if PRESSED.load(Ordering::SeqCst) => Err(Interrupted.into()),
        r => r,
    }
}
