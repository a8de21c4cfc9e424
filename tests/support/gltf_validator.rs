//! The Khronos glTF-Validator, for the tests that check a `.glb` with it: where
//! `scripts/fetch-gltf-validator.sh` put it, and its report on a file. Included by `#[path]`
//! from the crates' tests, as `shared.rs` is, which the including test crate must also have as
//! its module `shared`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// Where `scripts/fetch-gltf-validator.sh` installs the Khronos glTF-Validator
/// (`MYOFACE_GLTF_VALIDATOR`, relative to the checkout, else the user cache folder), when it
/// did, at the version of the checkout's lock file, and `node` runs. Where not: `None`, saying
/// why, or a failure where `MYOFACE_REQUIRE_GLTF_VALIDATOR=1` asks for the validator.
pub fn installed() -> Option<PathBuf> {
    let root = crate::shared::workspace_root();
    let dir = match std::env::var_os("MYOFACE_GLTF_VALIDATOR").filter(|d| !d.is_empty()) {
        Some(dir) => root.join(dir),
        None => std::env::var_os("XDG_CACHE_HOME")
            .filter(|d| !d.is_empty())
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                PathBuf::from(std::env::var_os("HOME").unwrap_or_else(|| "/tmp".into()))
                    .join(".cache")
            })
            .join("myoface/gltf-validator"),
    };
    let node = Command::new("node").arg("--version").output();
    let missing = if !node.is_ok_and(|o| o.status.success()) {
        "no `node` to run the glTF validator with (apt-get install npm)".to_string()
    } else if !dir
        .join("node_modules/gltf-validator/package.json")
        .is_file()
    {
        format!("the glTF validator is not installed in {}", dir.display())
    } else if std::fs::read(dir.join("package-lock.json")).ok()
        != std::fs::read(root.join("scripts/gltf-validator/package-lock.json")).ok()
    {
        format!(
            "the glTF validator in {} is not the version of scripts/gltf-validator",
            dir.display()
        )
    } else {
        return Some(dir);
    };
    let fix = "bash scripts/fetch-gltf-validator.sh installs it where npm is";
    if std::env::var_os("MYOFACE_REQUIRE_GLTF_VALIDATOR").is_some_and(|v| v == "1") {
        panic!("MYOFACE_REQUIRE_GLTF_VALIDATOR=1, but {missing} ({fix})");
    }
    eprintln!("skipped: {missing} ({fix})");
    None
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
