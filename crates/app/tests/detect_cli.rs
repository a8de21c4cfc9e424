//! `myoface detect` as a user runs it, on the real photos of `../shared/faces` (skipped, saying
//! so, when they are absent): one row per face with its input, `success 0` rows for photos
//! without a face, a corrupt input reported with exit code 1 while the others are written, and
//! the CSV reading back.

use std::path::PathBuf;
use std::process::Command;

use myoface::au_detect::openface::read_csv;

mod common;
#[path = "../../../tests/support/shared.rs"]
mod shared;

fn faces_dir() -> Option<PathBuf> {
    shared::shared_with(&["faces"]).map(|d| d.join("faces"))
}

#[test]
fn detect_writes_rows_and_reports_bad_inputs() {
    let Some(faces) = faces_dir() else { return };
    let dir = common::scratch("detect", "rows");
    let corrupt = dir.join("truncated.jpg");
    let jpeg = std::fs::read(faces.join("faceapi/angry.jpg")).unwrap();
    std::fs::write(&corrupt, &jpeg[..jpeg.len() / 3]).unwrap();
    // Named neither as a photo nor as a video.
    let unknown = dir.join("clip.heic");
    std::fs::write(&unknown, "not an image").unwrap();
    let csv = dir.join("aus.csv");
    let overlay = dir.join("overlay");
    let o = Command::new(env!("CARGO_BIN_EXE_myoface"))
        .arg("detect")
        .arg(faces.join("faceapi/faces.jpg"))
        .arg(faces.join("faceapi/white.png"))
        .arg(&corrupt)
        .arg(&unknown)
        .arg(faces.join("pyfeat/single_face.jpg"))
        .arg(faces.join("pyfeat/no_face.mp4"))
        .args(["--max-frames", "10"])
        .args([
            "-o",
            csv.to_str().unwrap(),
            "--overlay",
            overlay.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("truncated.jpg"),
        "the bad input is named: {err}"
    );
    assert!(
        err.contains("clip.heic: not a photo this reads (")
            && err.contains("and not named as a video (mp4, m4v,"),
        "{err}"
    );
    assert!(err.contains("4 of 6 inputs read without an error"), "{err}");
    let rows = read_csv(&csv).unwrap();
    let of = |name: &str| {
        rows.iter()
            .filter(|r| r.input.ends_with(name))
            .collect::<Vec<_>>()
    };
    let group = of("faces.jpg");
    assert_eq!(group.len(), 4, "four faces (the most by default)");
    assert_eq!(
        group.iter().map(|r| r.face_id).collect::<Vec<_>>(),
        [0, 1, 2, 3]
    );
    let white = of("white.png");
    assert_eq!(white.len(), 1);
    assert!(!white[0].success && white[0].intensity == [0.0; 17]);
    let smile = of("single_face.jpg");
    assert_eq!(smile.len(), 1);
    assert!(
        smile[0].success && smile[0].intensity[8] > 3.0,
        "AU12 of the smile"
    );
    assert!(of("truncated.jpg").is_empty());
    let video = of("no_face.mp4");
    assert_eq!(video.len(), 10, "a row per frame read");
    assert!(
        video.iter().all(|r| !r.success),
        "no false face in no_face.mp4"
    );
    assert_eq!(
        video.iter().map(|r| r.frame).collect::<Vec<_>>(),
        (1..=10).collect::<Vec<_>>()
    );
    assert!(overlay.join("faces.png").is_file());

    // A folder's photos are read; its videos are named in a note, not passed over in silence.
    let folder = dir.join("folder");
    std::fs::create_dir_all(&folder).unwrap();
    std::fs::copy(faces.join("faceapi/white.png"), folder.join("white.png")).unwrap();
    std::fs::copy(faces.join("pyfeat/no_face.mp4"), folder.join("clip.mp4")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_myoface"))
        .arg("detect")
        .arg(&folder)
        .args(["-o", csv.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("holds 1 video, which a folder does not read"),
        "{err}"
    );
    let rows = read_csv(&csv).unwrap();
    assert_eq!(rows.len(), 1, "the photo's row only");
    assert!(rows[0].input.ends_with("white.png"));
}

#[test]
fn openface_1x_files_are_read() {
    let Some(faces) = faces_dir() else { return };
    let rows = read_csv(&faces.join("pyfeat/OpenFace_Test.csv")).unwrap();
    assert_eq!(rows.len(), 100);
    assert_eq!(rows[0].frame, 1);
    assert!(
        (rows[0].intensity[0] - 0.6773).abs() < 1e-6,
        "AU01_r of the first row"
    );
    assert_eq!(rows[0].face_id, 0);
}

/// Outputs that would destroy an input, or each other, are refused before any work (exit 2),
/// and a run in which no input could be read leaves an existing CSV as it was (exit 1).
#[test]
fn outputs_never_replace_inputs_or_an_earlier_csv() {
    let dir = common::scratch("detect", "outputs");
    let s = |p: &std::path::Path| p.to_str().unwrap().to_owned();
    let photos = dir.join("photos");
    std::fs::create_dir(&photos).unwrap();
    let (a_jpg, a_png) = (photos.join("a.jpg"), photos.join("a.png"));
    std::fs::write(&a_jpg, b"not really a photo").unwrap();
    std::fs::write(&a_png, b"not really a photo either").unwrap();
    let table = dir.join("table.csv");
    std::fs::write(&table, "earlier,rows\n1,2\n").unwrap();
    let refused = |args: &[&str], expected: &str| {
        let o = common::myoface(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expected), "{args:?}: {err}");
    };
    refused(
        &["detect", &s(&a_jpg), "-o", &s(&a_jpg)],
        "so the name must end in .csv",
    );
    refused(&["detect", &s(&table), "-o", &s(&table)], "is the input");
    let overlay = s(&dir.join("overlay"));
    refused(
        &["detect", &s(&photos), "--overlay", &overlay],
        "would both write",
    );
    refused(
        &["detect", &s(&a_png), "--overlay", &s(&photos)],
        "is the input",
    );
    refused(&["detect", "/dev/zero"], "not a regular file");
    refused(
        &[
            "detect",
            &s(&a_png),
            "-o",
            &s(&table),
            "--overlay",
            &s(&table),
        ],
        "are the same file",
    );
    // Videos write STEM_NNNNN.png: two of one stem, or a photo named like their frames.
    let (v1, v2) = (dir.join("v1"), dir.join("v2"));
    for v in [&v1, &v2] {
        std::fs::create_dir(v).unwrap();
        std::fs::write(v.join("clip.mp4"), b"not really a video").unwrap();
    }
    std::fs::write(v1.join("clip_00001.jpg"), b"not a photo").unwrap();
    let (c1, c2) = (s(&v1.join("clip.mp4")), s(&v2.join("clip.mp4")));
    refused(
        &["detect", &c1, &c2, "--overlay", &overlay],
        "would both write",
    );
    let frame = s(&v1.join("clip_00001.jpg"));
    refused(
        &["detect", &c1, &frame, "--overlay", &overlay],
        "the name of a frame of",
    );
    // An overlay would replace a read-only file: a photo's, or one of a video's frames.
    let kept = dir.join("kept");
    std::fs::create_dir(&kept).unwrap();
    for name in ["a.png", "clip_00007.png"] {
        let p = kept.join(name);
        std::fs::write(&p, b"mine").unwrap();
        let mut read_only = std::fs::metadata(&p).unwrap().permissions();
        read_only.set_readonly(true);
        std::fs::set_permissions(&p, read_only).unwrap();
    }
    let k = s(&kept);
    refused(
        &["detect", &s(&a_jpg), "--overlay", &k],
        "a.png is read-only",
    );
    refused(
        &["detect", &c1, "--overlay", &k],
        "clip_00007.png is read-only",
    );
    assert_eq!(std::fs::read(kept.join("a.png")).unwrap(), b"mine");
    assert_eq!(std::fs::read(&a_jpg).unwrap(), b"not really a photo");
    assert_eq!(std::fs::read(&a_png).unwrap(), b"not really a photo either");
    assert!(
        !dir.join("overlay").exists(),
        "nothing made before the checks"
    );

    // Nothing written into an overlay folder the run made: the folder goes again.
    let fresh = dir.join("fresh");
    let csv = s(&dir.join("fresh.csv"));
    let o = common::myoface(&["detect", &s(&a_jpg), "-o", &csv, "--overlay", &s(&fresh)]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!fresh.exists(), "an empty overlay folder was left");

    // Every input unreadable: an error, and the CSV of an earlier run stays.
    let o = common::myoface(&["detect", &s(&a_jpg), &s(&a_png), "-o", &s(&table)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("none of the 2 inputs could be read"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&table).unwrap(),
        "earlier,rows\n1,2\n"
    );
}

/// A count below 1 is bad usage that says what a count must be, negative numbers too (they had
/// been "invalid digit found in string"), and one past the type's range says it is too large
/// (it had been told "at least 1").
#[test]
fn counts_below_one_are_refused_saying_what_they_must_be() {
    for (option, value, says) in [
        ("--max-faces", "-1", "expected a whole number of at least 1"),
        ("--max-faces", "0", "expected a whole number of at least 1"),
        (
            "--max-frames",
            "-5",
            "expected a whole number of at least 1",
        ),
        (
            "--max-faces",
            "99999999999999999999",
            "too large a number for a count",
        ),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_myoface"))
            .args(["detect", "photo.jpg", option, value])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains(&format!("invalid value '{value}' for '{option}")) && err.contains(says),
            "{err}"
        );
    }
}
