//! Where the tests find the real data of `../shared` (photos, videos, MediaPipe's answers,
//! reference tensors, the neck model): beside the checkout, or at `MYOFACE_SHARED`. The root
//! crate's tests and the member crates' tests include this one file (`#[path]`).
#![allow(dead_code)]

use std::path::PathBuf;

/// The folder of the crate whose test runs, read when the test runs (cargo sets it): a target
/// folder that two checkouts share holds a build of the other one, whose compile-time path is
/// not this one.
pub fn crate_dir() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

/// The shared data folder when it holds every folder of `needs`; `None`, saying which is
/// missing, where it does not (the tests that need it then pass without checking anything).
pub fn shared_with(needs: &[&str]) -> Option<PathBuf> {
    let dir = std::env::var_os("MYOFACE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("../shared"));
    match needs.iter().map(|n| dir.join(n)).find(|d| !d.is_dir()) {
        None => Some(dir),
        Some(missing) => {
            eprintln!(
                "skipped: {} is missing; set MYOFACE_SHARED to the shared data folder",
                missing.display()
            );
            None
        }
    }
}

/// The checkout: the nearest folder at or above [`crate_dir`] that holds the workspace's
/// `Cargo.lock` (the root crate's folder, or two above a member crate's).
pub fn workspace_root() -> PathBuf {
    let dir = crate_dir();
    dir.ancestors()
        .find(|d| d.join("Cargo.lock").is_file())
        .map_or(dir.clone(), PathBuf::from)
}
