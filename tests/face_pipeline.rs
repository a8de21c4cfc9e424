//! The face pipeline against MediaPipe's own answers (`../shared/golden/*.json`) on every photo
//! and video of `../shared/faces` (the first 120 frames of each video): the same number of faces
//! (on every photo, on at least 98% of video frames); for matched faces (nearest nose tip) the
//! mean landmark error at most 1.5% of the inter-ocular distance (between the pupils, landmarks
//! 468 and 473), the mean blendshape difference at most 0.03 and the head rotation within 2
//! degrees. Also: AUs on real photos, and unusual and broken inputs.
//!
//! Needs the model bundle and `../shared` (or `MYOFACE_SHARED`); without the photos it says so
//! and passes.

#[path = "support/shared.rs"]
mod shared;

use std::path::{Path, PathBuf};

use myoface::au_detect::frame::Frame;
use myoface::au_detect::landmarker::{
    BLENDSHAPE_NAMES, Face, FaceLandmarker, FaceTracker, LandmarkerOptions,
};
use myoface::au_detect::pose::HeadPoseSolver;
use myoface::au_detect::video::VideoReader;
use myoface::tissue::assets::ModelBundle;
use myoface::tissue::canonical::CanonicalMesh;
use serde_json::Value;

/// `../shared` with its photos and MediaPipe's answers on them.
fn shared_data() -> Option<PathBuf> {
    shared::shared_with(&["faces", "golden"])
}

fn landmarker() -> FaceLandmarker {
    landmarker_with(LandmarkerOptions::default())
}

fn landmarker_with(options: LandmarkerOptions) -> FaceLandmarker {
    let b = ModelBundle::open_default().unwrap_or_else(|e| panic!("{e}"));
    let m = |n: &str| b.member(&format!("{n}.tflite")).unwrap();
    FaceLandmarker::new(
        &m("face_detector"),
        &m("face_landmarks_detector"),
        &m("face_blendshapes"),
        options,
    )
    .unwrap()
}

fn photos(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for sub in ["faceapi", "pyfeat"] {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("faces").join(sub))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("jpg" | "png")))
            .collect();
        files.sort();
        out.extend(files);
    }
    out
}

fn pose_solver() -> HeadPoseSolver {
    let mesh = CanonicalMesh::from_bundle(&ModelBundle::open_default().unwrap()).unwrap();
    let cm: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.map(|v| v / 10.0)).collect();
    HeadPoseSolver::new(&cm, &mesh.procrustes_weights).unwrap()
}

fn golden(dir: &Path, name: &str) -> Value {
    let path = dir.join("golden").join(format!("{name}.json"));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// How one of our faces compares with one of MediaPipe's.
struct Comparison {
    /// Mean landmark distance over the inter-pupil distance.
    landmarks: f32,
    /// Mean absolute blendshape difference.
    blendshapes: f32,
    /// Angle between the two head rotations, degrees.
    rotation: f32,
}

/// Our face nearest to MediaPipe's face `g` (by the nose tip, landmark 4), compared with it;
/// `None` when we found no face.
fn compare(
    faces: &[Face],
    g: &Value,
    w: f32,
    h: f32,
    solver: &HeadPoseSolver,
) -> Option<Comparison> {
    let gl: Vec<[f32; 2]> = g["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            [
                p[0].as_f64().unwrap() as f32 * w,
                p[1].as_f64().unwrap() as f32 * h,
            ]
        })
        .collect();
    let nose_gap =
        |f: &Face| (f.landmarks[4][0] * w - gl[4][0]).hypot(f.landmarks[4][1] * h - gl[4][1]);
    let ours = faces
        .iter()
        .min_by(|a, b| nose_gap(a).total_cmp(&nose_gap(b)))?;
    let iod = (gl[468][0] - gl[473][0]).hypot(gl[468][1] - gl[473][1]);
    let landmarks = ours
        .landmarks
        .iter()
        .zip(&gl)
        .map(|(p, q)| (p[0] * w - q[0]).hypot(p[1] * h - q[1]))
        .sum::<f32>()
        / gl.len() as f32
        / iod;
    let blendshapes = BLENDSHAPE_NAMES
        .iter()
        .enumerate()
        .map(|(i, n)| (ours.blendshapes[i] - g["blendshapes"][n].as_f64().unwrap() as f32).abs())
        .sum::<f32>()
        / 52.0;
    let gm: Vec<Vec<f32>> = g["transform"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap() as f32)
                .collect()
        })
        .collect();
    let gs = (gm[0][0].powi(2) + gm[1][0].powi(2) + gm[2][0].powi(2)).sqrt();
    let rotation = match solver.solve(&ours.landmarks, w, h) {
        Some(pose) => {
            let r = pose.rotation();
            let trace: f32 = (0..3)
                .flat_map(|i| (0..3).map(move |k| (i, k)))
                .map(|(i, k)| r[k][i] * gm[k][i] / gs)
                .sum();
            ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
        }
        None => 180.0,
    };
    Some(Comparison {
        landmarks,
        blendshapes,
        rotation,
    })
}

#[test]
fn photos_match_mediapipe() {
    let Some(dir) = shared_data() else { return };
    let (lm, solver) = (landmarker(), pose_solver());
    let mut failures = Vec::new();
    for path in photos(&dir) {
        let name = path.file_name().unwrap().to_str().unwrap().to_owned();
        let g = golden(&dir, &name);
        let frame = Frame::open(&path).unwrap();
        let (w, h) = (frame.width as f32, frame.height as f32);
        let t = std::time::Instant::now();
        let faces = lm.detect(&frame).unwrap();
        let elapsed = t.elapsed();
        let want = g["faces"].as_array().unwrap();
        let mut line = format!(
            "{name:<28} faces {} (MediaPipe {}) {elapsed:>6.0?}",
            faces.len(),
            want.len()
        );
        if faces.len() != want.len() {
            failures.push(format!(
                "{name}: {} faces, MediaPipe {}",
                faces.len(),
                want.len()
            ));
        }
        for gf in want {
            let Some(c) = compare(&faces, gf, w, h, &solver) else {
                continue;
            };
            line += &format!(
                "  landmarks {:.2}% IOD, blendshapes {:.4}, rotation {:.2} deg",
                100.0 * c.landmarks,
                c.blendshapes,
                c.rotation
            );
            if c.landmarks > 0.015 || c.blendshapes > 0.03 || c.rotation > 2.0 {
                failures.push(format!("{name}: {line}"));
            }
        }
        println!("{line}");
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn videos_match_mediapipe() {
    let Some(dir) = shared_data() else { return };
    let (lm, solver) = (landmarker(), pose_solver());
    let mut failures = Vec::new();
    for name in [
        "WolfgangLanger_Pexels.mp4",
        "single_face.mp4",
        "no_face.mp4",
    ] {
        let g = golden(&dir, name);
        let frames = g["frames"].as_array().unwrap();
        let mut reader = VideoReader::open(&dir.join("faces/pyfeat").join(name))
            .unwrap_or_else(|e| panic!("{e}"));
        let mut tracker = FaceTracker::default();
        let (w, h) = (reader.width as f32, reader.height as f32);
        let (mut same_count, mut found) = (0usize, Vec::new());
        for gframe in frames {
            let frame = reader
                .next_frame()
                .unwrap()
                .expect("as many frames as MediaPipe read");
            let faces = tracker.next(&lm, &frame).unwrap();
            let want = gframe["faces"].as_array().unwrap();
            same_count += usize::from(faces.len() == want.len());
            found.extend(
                want.iter()
                    .filter_map(|gf| compare(&faces, gf, w, h, &solver)),
            );
        }
        let n = frames.len();
        let mean = |f: fn(&Comparison) -> f32| {
            if found.is_empty() {
                0.0
            } else {
                found.iter().map(f).sum::<f32>() / found.len() as f32
            }
        };
        let worst = |f: fn(&Comparison) -> f32| found.iter().map(f).fold(0.0, f32::max);
        println!(
            "{name}: {n} frames, face count equal on {same_count} ({:.1}%), landmark error mean {:.2}% (worst {:.2}%) of IOD, blendshapes mean {:.4} (worst {:.4}), head rotation worst {:.3} deg",
            100.0 * same_count as f32 / n as f32,
            100.0 * mean(|c| c.landmarks),
            100.0 * worst(|c| c.landmarks),
            mean(|c| c.blendshapes),
            worst(|c| c.blendshapes),
            worst(|c| c.rotation)
        );
        if (same_count as f32) < 0.98 * n as f32
            || mean(|c| c.landmarks) > 0.015
            || mean(|c| c.blendshapes) > 0.03
            || worst(|c| c.rotation) > 2.0
        {
            failures.push(name);
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// `frame` beside its mirror image, the mirror a little brighter: two faces alike enough that
/// the detector's order of them changes from frame to frame.
fn beside_its_mirror(frame: &Frame) -> Frame {
    let (w, h) = (frame.width, frame.height);
    let mut rgb = Vec::with_capacity(2 * w * h * 3);
    for row in frame.rgb.chunks_exact(w * 3) {
        rgb.extend_from_slice(row);
        for px in row.chunks_exact(3).rev() {
            rgb.extend(px.iter().map(|&v| v.saturating_add(13)));
        }
    }
    Frame {
        width: 2 * w,
        height: h,
        rgb,
    }
}

/// In a video a face keeps its track number: of two people side by side, each keeps theirs in
/// every frame (face_id had been the order of the detector's scores, and swapped between them),
/// and one face is not reported twice (a tracked region and a detection of the same face that
/// overlap less than `min_tracking_iou`: the first 2 s of `single_face.mp4`, encoded again and
/// marked to be shown a quarter turned, had three frames with two).
#[test]
fn video_faces_keep_their_track_numbers() {
    let Some(dir) = shared_data() else { return };
    let lm = landmarker();
    let video = dir.join("faces/pyfeat/single_face.mp4");
    let mut reader = VideoReader::open(&video).unwrap_or_else(|e| panic!("{e}"));
    let mut tracker = FaceTracker::default();
    let mut frames = 0;
    while let Some(frame) = reader.next_frame().unwrap() {
        frames += 1;
        let faces = tracker
            .next_tracked(&lm, &beside_its_mirror(&frame))
            .unwrap();
        let sides: Vec<(u32, bool)> = faces
            .iter()
            .map(|(id, f)| (*id, f.landmarks[1][0] < 0.5))
            .collect();
        assert_eq!(sides, [(0, true), (1, false)], "frame {frames}");
    }
    assert_eq!(frames, 72);

    let scratch = std::env::temp_dir().join(format!("myoface-turned-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let (again, turned) = (scratch.join("again.mp4"), scratch.join("turned.mp4"));
    let ffmpeg = |args: &[&std::ffi::OsStr]| {
        let ok = std::process::Command::new("ffmpeg")
            .args(["-v", "error", "-y", "-nostdin"])
            .args(args)
            .status()
            .expect("ffmpeg (installed by scripts/setup.sh)")
            .success();
        assert!(ok, "ffmpeg {args:?}");
    };
    let os = |s: &'static str| std::ffi::OsStr::new(s);
    ffmpeg(&[
        os("-i"),
        video.as_os_str(),
        os("-t"),
        os("2"),
        os("-c:v"),
        os("libx264"),
        again.as_os_str(),
    ]);
    ffmpeg(&[
        os("-i"),
        again.as_os_str(),
        os("-c"),
        os("copy"),
        os("-metadata:s:v"),
        os("rotate=270"),
        turned.as_os_str(),
    ]);
    let mut reader = VideoReader::open(&turned).unwrap();
    let mut tracker = FaceTracker::default();
    let mut frames = 0;
    while let Some(frame) = reader.next_frame().unwrap() {
        frames += 1;
        let ids: Vec<u32> = tracker
            .next_tracked(&lm, &frame)
            .unwrap()
            .iter()
            .map(|(id, _)| *id)
            .collect();
        assert_eq!(ids, [0], "frame {frames}: one face, one track");
    }
    assert_eq!(frames, 60);
    std::fs::remove_dir_all(&scratch).ok();
}

/// AUs of one photo, by name.
fn aus_of(dir: &Path, lm: &FaceLandmarker, file: &str) -> Vec<(&'static str, f32)> {
    let frame = Frame::open(&dir.join("faces").join(file)).unwrap();
    let faces = lm.detect(&frame).unwrap();
    assert_eq!(faces.len(), 1, "{file}");
    let v =
        myoface::au_detect::aus::intensities(&faces[0], frame.width as f32, frame.height as f32);
    let named: Vec<(&str, f32)> = myoface::au_detect::aus::AU_NAMES
        .iter()
        .copied()
        .zip(v)
        .collect();
    println!(
        "{file}: {}",
        named
            .iter()
            .map(|(n, v)| format!("{n} {v:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    named
}

#[test]
fn aus_read_the_expressions_a_person_sees() {
    let Some(dir) = shared_data() else { return };
    let lm = landmarker();
    let get = |aus: &[(&str, f32)], n: &str| aus.iter().find(|a| a.0 == n).unwrap().1;
    let others_max = |aus: &[(&str, f32)], except: &[&str]| {
        aus.iter()
            .filter(|a| !except.contains(&a.0))
            .map(|a| a.1)
            .fold(0.0, f32::max)
    };

    let smile = aus_of(&dir, &lm, "pyfeat/single_face.jpg");
    let top = others_max(&smile, &["AU06", "AU12"]);
    assert!(
        get(&smile, "AU06") > top + 0.5 && get(&smile, "AU12") > top + 0.5,
        "smile: AU06 and AU12 above the rest ({top})"
    );

    let surprised = aus_of(&dir, &lm, "faceapi/surprised.jpg");
    assert!(
        get(&surprised, "AU01") >= 1.0 && get(&surprised, "AU02") >= 1.0,
        "surprise raises the brows"
    );
    assert!(
        get(&surprised, "AU26") >= 1.0 || get(&surprised, "AU25") >= 1.0,
        "surprise opens the mouth"
    );

    let angry = aus_of(&dir, &lm, "faceapi/angry.jpg");
    assert!(get(&angry, "AU04") >= 1.0, "anger lowers the brows");
}

#[test]
fn unusual_images_work() {
    let Some(dir) = shared_data() else { return };
    let lm = landmarker();
    let src = image::open(dir.join("faces/pyfeat/single_face.jpg")).unwrap();
    let tmp = std::env::temp_dir().join(format!("myoface-unusual-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let count = |img: image::DynamicImage, name: &str| -> usize {
        let path = tmp.join(name);
        img.save(&path).unwrap();
        let frame = Frame::open(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let faces = lm.detect(&frame).unwrap_or_else(|e| panic!("{name}: {e}"));
        println!(
            "{name}: {} x {}, {} faces",
            frame.width,
            frame.height,
            faces.len()
        );
        faces.len()
    };
    assert_eq!(
        count(image::DynamicImage::ImageLuma8(src.to_luma8()), "grey.png"),
        1
    );
    assert_eq!(
        count(image::DynamicImage::ImageRgba8(src.to_rgba8()), "alpha.png"),
        1
    );
    assert_eq!(
        count(image::DynamicImage::ImageRgb16(src.to_rgb16()), "deep.png"),
        1
    );
    // The photo enlarged onto a 8000 x 6000 canvas.
    let mut big = image::RgbImage::new(8000, 6000);
    let enlarged = src
        .resize_exact(6100, 6000, image::imageops::FilterType::Nearest)
        .to_rgb8();
    image::imageops::overlay(&mut big, &enlarged, 950, 0);
    assert_eq!(count(image::DynamicImage::ImageRgb8(big), "big.png"), 1);
    // 16 x 16: too small for a face, but not an error.
    let tiny = src.resize_exact(16, 16, image::imageops::FilterType::Triangle);
    assert!(count(tiny, "tiny.png") <= 1);
    // Corrupt and truncated files are errors that name the file.
    let jpeg = std::fs::read(dir.join("faces/pyfeat/single_face.jpg")).unwrap();
    std::fs::write(tmp.join("cut.jpg"), &jpeg[..jpeg.len() / 2]).unwrap();
    let e = Frame::open(&tmp.join("cut.jpg")).unwrap_err().to_string();
    assert!(e.contains("cut.jpg"), "{e}");
    std::fs::write(tmp.join("noise.png"), [0x89, b'P', b'N', b'G', 1, 2, 3]).unwrap();
    assert!(Frame::open(&tmp.join("noise.png")).is_err());
    let video = std::fs::read(dir.join("faces/pyfeat/single_face.mp4")).unwrap();
    std::fs::write(tmp.join("cut.mp4"), &video[..video.len() / 3]).unwrap();
    let mut read = 0;
    let result =
        myoface::au_detect::video::VideoReader::open(&tmp.join("cut.mp4")).and_then(|mut r| {
            while r.next_frame()?.is_some() {
                read += 1;
            }
            Ok(())
        });
    println!("truncated video: {read} frames, then {result:?}");
    assert!(result.is_err(), "a truncated video is an error");
    // With its index first (faststart), a truncated file still gives its first frames, and
    // ffmpeg exits 0: the damage is still an error, after those frames.
    let faststart = tmp.join("faststart.mp4");
    let remux = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-i"])
        .arg(dir.join("faces/pyfeat/single_face.mp4"))
        .args(["-c", "copy", "-movflags", "faststart"])
        .arg(&faststart)
        .status()
        .expect("ffmpeg (installed by scripts/setup.sh)");
    assert!(remux.success());
    let bytes = std::fs::read(&faststart).unwrap();
    std::fs::write(tmp.join("cut_faststart.mp4"), &bytes[..bytes.len() / 3]).unwrap();
    let mut reader = VideoReader::open(&tmp.join("cut_faststart.mp4")).unwrap();
    let mut read = 0;
    let end = loop {
        match reader.next_frame() {
            Ok(Some(_)) => read += 1,
            other => break other,
        }
    };
    let e = end
        .expect_err("a damaged video ends in an error")
        .to_string();
    assert!(
        read > 0 && e.contains("cut_faststart.mp4") && e.contains("damaged"),
        "{read} frames, then {e}"
    );
    std::fs::remove_dir_all(&tmp).ok();
}

/// A frame built by hand whose bytes do not fit its size is an error from the detector and
/// the landmark network, not a panic in the crop; the head pose of non-finite sizes or
/// landmarks is none; and a suppression threshold that no overlap exceeds (1, NaN) runs,
/// where it once looped forever allocating.
#[test]
fn hand_built_frames_and_odd_options_give_errors_or_answers() {
    let lm = landmarker();
    let short = Frame {
        width: 4,
        height: 4,
        rgb: vec![0; 3],
    };
    let e = lm.detect(&short).unwrap_err().to_string();
    assert!(e.contains("4 x 4 pixels with 3 bytes"), "{e}");
    // An empty frame has no face.
    let empty = Frame {
        width: 0,
        height: 0,
        rgb: Vec::new(),
    };
    assert!(lm.detect(&empty).unwrap().is_empty());
    let region = myoface::au_detect::landmarker::NormRect {
        x: 0.5,
        y: 0.5,
        width: 0.5,
        height: 0.5,
        rotation: 0.0,
    };
    let d = myoface::au_detect::detect::Detection {
        xmin: 0.25,
        ymin: 0.25,
        width: 0.5,
        height: 0.5,
        keypoints: [[0.5, 0.5]; 6],
        score: 0.9,
    };
    assert!(lm.landmarks_in(&short, d.clone(), region).is_err());
    // A tracker whose detections could never replace its tracked faces would report each face
    // twice: NaN and 1 are refused, naming the setting.
    let grey = Frame {
        width: 8,
        height: 8,
        rgb: vec![128; 8 * 8 * 3],
    };
    for min_tracking_iou in [f32::NAN, 1.0, -0.1] {
        let mut tracker = FaceTracker::default();
        tracker.min_tracking_iou = min_tracking_iou;
        let e = tracker.next(&lm, &grey).unwrap_err().to_string();
        assert!(e.contains("min_tracking_iou"), "{e}");
    }
    assert!(FaceTracker::default().next(&lm, &grey).unwrap().is_empty());
    // Settings out of range are refused, naming the setting: NaN confidences had let every
    // candidate through (four faces in a grey image), negative ones 340.
    let grey64 = Frame {
        width: 64,
        height: 64,
        rgb: vec![150; 64 * 64 * 3],
    };
    assert!(lm.detect(&grey64).unwrap().is_empty());
    type Spoil = fn(&mut LandmarkerOptions);
    let settings: [(&str, Spoil); 5] = [
        ("min_detection_confidence", |o| {
            o.min_detection_confidence = f32::NAN
        }),
        ("min_presence_confidence", |o| {
            o.min_presence_confidence = -0.5
        }),
        ("min_suppression_iou", |o| o.min_suppression_iou = 1.5),
        ("region_scale", |o| o.region_scale = -1.0),
        ("max_faces", |o| o.max_faces = 0),
    ];
    for (name, spoil) in settings {
        let mut bad = lm.clone();
        spoil(&mut bad.options);
        let e = bad.detect(&grey64).unwrap_err().to_string();
        assert!(e.contains(name), "{name}: {e}");
        assert!(
            bad.landmarks_in(&grey64, d.clone(), region).is_err(),
            "{name}"
        );
    }
    // A pose from NaN or infinite sizes or landmarks is no pose (it was a matrix of NaN).
    let solver = pose_solver();
    let flat: Vec<[f32; 3]> = (0..468)
        .map(|i| [(i % 20) as f32 / 20.0, (i / 20) as f32 / 24.0, 0.0])
        .collect();
    assert!(solver.solve(&flat, 640.0, 480.0).is_some());
    assert!(solver.solve(&flat, f32::NAN, 480.0).is_none());
    assert!(solver.solve(&flat, 640.0, f32::INFINITY).is_none());
    let mut nan = flat.clone();
    nan[7][2] = f32::NAN;
    assert!(solver.solve(&nan, 640.0, 480.0).is_none());
    // Landmarks on a line of the image (here a diagonal, with depth) are no face.
    let line: Vec<[f32; 3]> = (0..468)
        .map(|i| {
            let t = i as f32 / 468.0;
            [0.2 + 0.6 * t, 0.3 + 0.4 * t, 0.1 * (i % 7) as f32]
        })
        .collect();
    assert!(solver.solve(&line, 640.0, 480.0).is_none());
    let Some(dir) = shared_data() else {
        println!("skipped the photo: ../shared (or MYOFACE_SHARED) has no faces and golden");
        return;
    };
    let photo = Frame::open(&dir.join("faces/pyfeat/single_face.jpg")).unwrap();
    // An overlap of 1 merges no detections, and still finds the face (NaN is refused above).
    let lm = landmarker_with(LandmarkerOptions {
        min_suppression_iou: 1.0,
        ..Default::default()
    });
    let faces = lm.detect(&photo).unwrap();
    println!("min_suppression_iou 1: {} faces", faces.len());
    assert!(!faces.is_empty());
}
