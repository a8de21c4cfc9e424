//! What the CLI tests share: running the binary and a scratch folder per test.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `myoface` with `args`.
pub fn myoface(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_myoface"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A fresh folder `myoface-<suite>-<pid>-<name>` in the temporary directory, removed when the
/// test ends; a failing test keeps it, and says where, for the files it wrote.
pub fn scratch(suite: &str, name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("myoface-{suite}-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

/// A test's scratch folder (see [`scratch`]).
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kept the failing test's files in {}", self.0.display());
        } else {
            std::fs::remove_dir_all(&self.0).ok();
        }
    }
}
