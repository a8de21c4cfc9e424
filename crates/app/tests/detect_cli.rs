//! `myoface detect` as a user runs it, on the real photos of `../shared/faces` (skipped, saying
//! so, when they are absent): one row per face with its input, `success 0` rows for photos
//! without a face, a corrupt input reported with exit code 1 while the others are written, and
//! the CSV reading back.

use std::path::PathBuf;
use std::process::Command;

use myoface::au_detect::openface::read_csv;

mod common;

fn faces_dir() -> Option<PathBuf> {
    let shared = std::env::var_os("MYOFACE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(
                std::env::var("CARGO_MANIFEST_DIR")
                    .unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()),
            )
            .join("../../../shared")
        });
    let d = shared.join("faces");
    if d.is_dir() {
        Some(d)
    } else {
        eprintln!("skipped: {} is missing; set MYOFACE_SHARED", d.display());
        None
    }
}

#[test]
fn detect_writes_rows_and_reports_bad_inputs() {
    let Some(faces) = faces_dir() else { return };
    let dir = common::scratch("detect", "rows");
    let corrupt = dir.join("truncated.jpg");
    let jpeg = std::fs::read(faces.join("faceapi/angry.jpg")).unwrap();
    std::fs::write(&corrupt, &jpeg[..jpeg.len() / 3]).unwrap();
    let csv = dir.join("aus.csv");
    let overlay = dir.join("overlay");
    let o = Command::new(env!("CARGO_BIN_EXE_myoface"))
        .arg("detect")
        .arg(faces.join("faceapi/faces.jpg"))
        .arg(faces.join("faceapi/white.png"))
        .arg(&corrupt)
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
