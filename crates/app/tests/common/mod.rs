//! What the CLI tests share: running the binary and a scratch folder per test.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs `myoface` with `args`.
pub fn myoface(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_myoface"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A fresh folder `myoface-<suite>-<pid>-<name>` in the temporary directory.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("myoface-{suite}-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
