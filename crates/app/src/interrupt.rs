//! Ctrl-C. While a long loop that checks for it runs (today the frames of `render --ramp`), the
//! first press asks it to stop before its next step: the command then ends with exit code 130
//! (as a shell reports SIGINT), its hidden folder of frames or partial video removed and the
//! output as it was before the run. A second press, or a press anywhere else, ends the process
//! at once, as Ctrl-C does without a handler: the other commands write their outputs only at
//! the end, each through a temporary file that lives for one write.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

static PRESSED: AtomicBool = AtomicBool::new(false);
/// How many [`Checking`] guards are alive.
static CHECKING: AtomicUsize = AtomicUsize::new(0);

/// Held by a loop that calls [`check`] before each step: while one is alive, the first Ctrl-C
/// only asks it to stop.
pub(crate) struct Checking(());

impl Checking {
    pub(crate) fn begin() -> Self {
        CHECKING.fetch_add(1, Ordering::SeqCst);
        Self(())
    }
}

impl Drop for Checking {
    fn drop(&mut self) {
        CHECKING.fetch_sub(1, Ordering::SeqCst);
    }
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
        if CHECKING.load(Ordering::SeqCst) == 0 || PRESSED.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\nmyoface: stopping before the next step (Ctrl-C again to stop at once)");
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
