//! The Khronos glTF-Validator, for the tests that check a `.glb` with it: where
//! `scripts/fetch-gltf-validator.sh` put it, and its report on a file. Included by `#[path]`
//! from the crates' tests, as `shared.rs` is, which the including test crate must also have as
//! its module `shared`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// Where `scripts/fetch-gltf-validator.sh` installs the Khronos glTF-Validator
/// (`MYOFACE_GLTF_VALIDATOR`, else the user cache folder), when it did and `node` runs; `None`,
/// saying why, where not.
pub fn installed() -> Option<PathBuf> {
    let dir = std::env::var_os("MYOFACE_GLTF_VALIDATOR")
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
        .or_else(|| {
            let cache = std::env::var_os("XDG_CACHE_HOME")
                .filter(|d| !d.is_empty())
                .map(PathBuf::from)
                .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
            Some(cache.join("myoface/gltf-validator"))
        })?;
    let node = Command::new("node").arg("--version").output();
    if !node.is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: no `node` to run the glTF validator with (apt-get install npm)");
        return None;
    }
    if !dir.join("node_modules/gltf-validator").is_dir() {
        eprintln!(
            "skipped: the glTF validator is not installed in {} (bash scripts/fetch-gltf-validator.sh \
             installs it where npm is)",
            dir.display()
        );
        return None;
    }
    Some(dir)
}

/// The validator's report on `file`: (errors, warnings, each issue as a line).
pub fn validate(validator: &Path, file: &Path) -> (u64, u64, Vec<String>) {
    let script = crate::shared::workspace_root().join("scripts/gltf-validator/validate.js");
    let out = Command::new("node")
        .arg(script)
        .arg(file)
        .env("NODE_PATH", validator.join("node_modules"))
        .output()
        .expect("node runs");
    assert!(
        out.status.success(),
        "the validator failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("the validator's report is JSON");
    let issues = &report["issues"];
    let count = |key: &str| issues[key].as_u64().expect("a count of issues");
    let lines = issues["messages"]
        .as_array()
        .expect("a list of issues")
        .iter()
        .map(|m| {
            let text = |key: &str| m[key].as_str().unwrap_or("?").to_owned();
            // Severity 0 is an error, 1 a warning, 2 an info, 3 a hint.
            let severity = m["severity"].as_u64().unwrap_or(0);
            format!(
                "severity {severity}: {} at {}: {}",
                text("code"),
                text("pointer"),
                text("message")
            )
        })
        .collect();
    (count("numErrors"), count("numWarnings"), lines)
}
