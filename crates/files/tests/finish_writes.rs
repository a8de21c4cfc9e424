//! `finish_writes`, in a process of its own since it ends every write after it: a write under
//! way when it is called ends first, whole, leaving no temporary file, and a write after it
//! writes nothing and says why.

use std::time::Duration;

use myoface_files::{finish_writes, write_replacing};

/// The names in `dir`.
fn listed(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn writes_under_way_end_first_and_later_ones_write_nothing() {
    let dir = std::env::temp_dir().join(format!("myoface-finish-writes-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // Large enough that the write (and its sync) is still going when `finish_writes` is called.
    let big = vec![7u8; 256 << 20];
    let out = dir.join("big.bin");
    let writer = {
        let out = out.clone();
        std::thread::spawn(move || write_replacing(&out, &big))
    };
    std::thread::sleep(Duration::from_millis(20));
    assert!(
        finish_writes(Duration::from_secs(60)),
        "the write ends in time"
    );
    // Whatever the write had reached, it is whole or not begun: no temporary file is left.
    let names = listed(&dir);
    assert!(names.is_empty() || names == ["big.bin"], "{names:?}");
    let written = writer.join().unwrap();
    match &written {
        Ok(()) => assert_eq!(std::fs::metadata(&out).unwrap().len(), 256 << 20),
        Err(e) => assert_eq!(e.kind(), std::io::ErrorKind::Interrupted, "{e}"),
    }
    let later = dir.join("later.csv");
    let e = write_replacing(&later, b"x").unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::Interrupted);
    assert!(e.to_string().contains("the program is ending"), "{e}");
    assert!(!later.exists());
    assert_eq!(listed(&dir), names, "the later write made no file");
    std::fs::remove_dir_all(&dir).unwrap();
}
