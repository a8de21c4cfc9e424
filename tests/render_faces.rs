//! The renderer (issue 3): the normal kernel against its CPU twin, snapshots of neutral and the
//! six expressions at 256x256, and face detectors reading the renders: MediaPipe's own answers
//! (kept in `tests/fixtures/render_mediapipe/`, made by `examples/render_fixtures.rs` and
//! `../shared/tools/mediapipe_oracle.py`) and the project's detector on fresh renders.
//!
//! Runs on the fallback (CPU) adapter, lavapipe in CI; needs the model bundle.
//!
//! Thresholds: a snapshot pixel differs when a channel is off by more than 8/255; a snapshot
//! fails when more than 0.5% of its pixels differ. A blendshape "rises" when it is at least 0.05
//! above neutral's. Set `MYOFACE_UPDATE_SNAPSHOTS=1` to rewrite the references.

#[path = "support/render_set.rs"]
mod render_set;
#[path = "support/shared.rs"]
mod shared;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use image::RgbaImage;
use myoface::au_detect::frame::Frame;
use myoface::au_detect::landmarker::{
    BLENDSHAPE_LANDMARKS, BLENDSHAPE_NAMES, FaceLandmarker, LandmarkerOptions,
};
use myoface::au_detect::tflite::{Interpreter, Model, Tensor};
use myoface::render::normals::{VertexTriangles, cpu_normals, crease_reference};
use myoface::render::{HeadPose, RenderOptions, Renderer};
use myoface::tissue::assets::ModelBundle;
use myoface::tissue::jaw::JawPose;
use myoface::{FaceModel, GpuContext, TissueParams};
use render_set::Solved;
use shared::crate_dir;

struct Fixture {
    gpu: GpuContext,
    model: FaceModel,
    solved: Vec<Solved>,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let gpu = GpuContext::new_fallback().expect("the fallback adapter (lavapipe)");
        let model = FaceModel::load_default(&TissueParams::default()).expect("the model bundle");
        let solved = render_set::solve_all(&gpu, &model);
        Fixture { gpu, model, solved }
    })
}

fn out_dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("render-faces");
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn gpu_normals_match_the_cpu_twin() {
    let f = fixture();
    let mut r = Renderer::new(&f.gpu, &f.model, &RenderOptions::default()).unwrap();
    let adjacency = VertexTriangles::new(f.model.vertex_count(), &f.model.surface.triangles);
    let rest_length = crease_reference(
        &f.model.rest_state(),
        &f.model.surface.triangles,
        &adjacency,
    );
    for s in &f.solved {
        r.render_state(&s.state, s.jaw, HeadPose::default())
            .unwrap();
        let gpu = r.read_normals().unwrap();
        let cpu = cpu_normals(
            &s.state,
            &f.model.surface.triangles,
            &adjacency,
            &rest_length,
        );
        // The normal, and in w the share of rest area kept that the creases are shaded by.
        let worst = gpu
            .iter()
            .zip(&cpu)
            .map(|(a, b)| (0..4).map(|k| (a[k] - b[k]).abs()).fold(0.0f32, f32::max))
            .fold(0.0f32, f32::max);
        assert!(
            worst < 1e-4,
            "{}: GPU and CPU normals differ by {worst}",
            s.name
        );
    }
}

#[test]
fn drawing_the_simulation_buffer_equals_drawing_an_uploaded_state() {
    let f = fixture();
    let mut sim = myoface::tissue::gpu::GpuSim::new(&f.gpu, &f.model).unwrap();
    let joy = &f.solved[1];
    use myoface::tissue::Simulator;
    sim.set_activations(
        &myoface::expressions::Expression::Joy
            .weights()
            .activations(1.0)
            .unwrap(),
    )
    .unwrap();
    sim.set_state(&joy.state).unwrap();
    let mut r = Renderer::new(&f.gpu, &f.model, &RenderOptions::default()).unwrap();
    let direct = r.render_sim(&sim, HeadPose::default()).unwrap();
    let uploaded = r
        .render_state(&joy.state, joy.jaw, HeadPose::default())
        .unwrap();
    assert_eq!(direct.as_raw(), uploaded.as_raw());
}

/// Fraction of pixels that differ, and the difference image (amplified).
fn compare(actual: &RgbaImage, expected: &RgbaImage) -> (f32, RgbaImage) {
    let mut diff = RgbaImage::new(actual.width(), actual.height());
    let mut differing = 0usize;
    for ((a, e), d) in actual
        .pixels()
        .zip(expected.pixels())
        .zip(diff.pixels_mut())
    {
        let m = (0..3).map(|k| a[k].abs_diff(e[k])).max().unwrap();
        if m > 8 {
            differing += 1;
        }
        let v = (m as u32 * 8).min(255) as u8;
        *d = image::Rgba([v, v, v, 255]);
    }
    (
        differing as f32 / (actual.width() * actual.height()) as f32,
        diff,
    )
}

#[test]
fn snapshots_of_neutral_and_the_six_expressions() {
    let f = fixture();
    let options = RenderOptions {
        width: 256,
        height: 256,
        ..RenderOptions::default()
    };
    let mut r = Renderer::new(&f.gpu, &f.model, &options).unwrap();
    let refs = crate_dir().join("tests/snapshots");
    let update = std::env::var_os("MYOFACE_UPDATE_SNAPSHOTS").is_some();
    let mut failures = Vec::new();
    for s in &f.solved {
        let actual = r
            .render_state(&s.state, s.jaw, HeadPose::default())
            .unwrap();
        let path = refs.join(format!("{}.png", s.name));
        if update {
            actual.save(&path).unwrap();
            continue;
        }
        let expected = image::open(&path)
            .unwrap_or_else(|e| {
                panic!(
                    "{}: {e}; run with MYOFACE_UPDATE_SNAPSHOTS=1 to write it",
                    path.display()
                )
            })
            .to_rgba8();
        assert_eq!(expected.dimensions(), actual.dimensions());
        let (fraction, diff) = compare(&actual, &expected);
        println!("{}: {:.3}% of pixels differ", s.name, fraction * 100.0);
        if fraction > 0.005 {
            let dir = out_dir();
            let a = dir.join(format!("{}.actual.png", s.name));
            let d = dir.join(format!("{}.diff.png", s.name));
            actual.save(&a).unwrap();
            diff.save(&d).unwrap();
            failures.push(format!(
                "{}: {:.2}% of pixels differ (limit 0.5%); wrote {} and {}",
                s.name,
                fraction * 100.0,
                a.display(),
                d.display()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// What a detector said about one render.
struct Reading {
    /// Landmarks 0..468 in pixels; empty where the reading is of the model's landmarks themselves.
    landmarks_px: Vec<[f32; 2]>,
    blendshapes: HashMap<String, f32>,
}

/// The head shell is shaded as the face's skin where it meets the face: across the join at the
/// top of the forehead (vertices 10, 109, 338, 67 and 297, on the edge of the face mesh, which face
/// the camera), each frontal detector render changes by at most 6 levels (of 255, any channel)
/// from 2 pixels inside the face to 2 pixels outside it. The skin changes by 1 or 2 over as many
/// pixels there. When the shell had half the skin's diffuse wrap, none of its subsurface tint and
/// 0.6 of its specular, the step was 12 to 15 levels at landmark 297 (a visible band) and 2 to 5
/// at the others; it is 4 at most today.
#[test]
fn the_head_shell_meets_the_forehead_without_a_seam() {
    let f = fixture();
    let mut r = render_set::renderer(&f.gpu, &f.model);
    let mut seams = Vec::new();
    for s in &f.solved {
        let image = r
            .render_state(&s.state, s.jaw, render_set::head(0.0))
            .unwrap();
        // The skin's vertices (the skin layer's nodes come first in the state), not the
        // landmarks, which may lie inside the edge.
        let vertex = |v: usize| {
            let p = s.state[v];
            r.project(render_set::head(0.0), [p[0], p[1], p[2]])
        };
        // Outward from the nose tip (vertex 1), across the edge.
        let centre = vertex(1);
        for id in [10, 109, 338, 67, 297] {
            let p = vertex(id);
            let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
            let len = dx.hypot(dy);
            let at = |t: f32| {
                let x = (p[0] + dx / len * t).round() as u32;
                let y = (p[1] + dy / len * t).round() as u32;
                *image.get_pixel(x, y)
            };
            let (inside, outside) = (at(-2.0), at(2.0));
            let step = (0..3)
                .map(|k| inside[k].abs_diff(outside[k]))
                .max()
                .unwrap();
            println!("{}: vertex {id}: {step} levels across the join", s.name);
            if step > 6 {
                seams.push(format!(
                    "{} vertex {id}: {inside:?} inside, {outside:?} outside",
                    s.name
                ));
            }
        }
    }
    assert!(seams.is_empty(), "a seam at the forehead: {seams:?}");
}

/// The model's own landmarks (`FaceModel::landmarks`) projected into the render, and the
/// inter-ocular distance (between the midpoints of each eye's corners), pixels.
fn projected(r: &Renderer, s: &Solved, yaw: f32) -> (Vec<[f32; 2]>, f32) {
    let p: Vec<[f32; 2]> = fixture()
        .model
        .landmark_positions(&s.state)
        .into_iter()
        .map(|q| r.project(render_set::head(yaw), q))
        .collect();
    let mid = |a: usize, b: usize| [(p[a][0] + p[b][0]) / 2.0, (p[a][1] + p[b][1]) / 2.0];
    let (l, rr) = (mid(263, 362), mid(33, 133));
    let iod = ((l[0] - rr[0]).powi(2) + (l[1] - rr[1]).powi(2)).sqrt();
    (p, iod)
}

fn mean_error_over_iod(reading: &Reading, model_px: &[[f32; 2]], iod: f32) -> f32 {
    let sum: f32 = model_px
        .iter()
        .zip(&reading.landmarks_px)
        .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
        .sum();
    sum / model_px.len() as f32 / iod
}

/// The blendshape checks of issue 3 against neutral at the same yaw; returns the failures.
fn blendshape_failures(
    name: &str,
    yaw: f32,
    b: &HashMap<String, f32>,
    n: &HashMap<String, f32>,
) -> Vec<String> {
    let v = |k: &str| b[k];
    let rise = |k: &str| b[k] - n[k] >= 0.05;
    let mut f = Vec::new();
    let mut check = |ok: bool, what: &str| {
        if !ok {
            let shown: Vec<String> = what
                .split(|c: char| !c.is_alphanumeric())
                .filter(|w| b.contains_key(*w))
                .map(|w| format!("{w} {:.3} (neutral {:.3})", b[w], n[w]))
                .collect();
            f.push(format!("{name} yaw {yaw:+}: {what}: {}", shown.join(", ")));
        }
    };
    match name {
        "joy" => check(
            v("mouthSmileLeft") >= 0.4 && v("mouthSmileRight") >= 0.4,
            "mouthSmileLeft and mouthSmileRight >= 0.4",
        ),
        "surprise" => check(
            v("browInnerUp") >= 0.4 && v("jawOpen") >= 0.2,
            "browInnerUp >= 0.4 and jawOpen >= 0.2",
        ),
        "sadness" => check(
            rise("browInnerUp") || rise("mouthFrownLeft") || rise("mouthFrownRight"),
            "browInnerUp or mouthFrownLeft or mouthFrownRight rises",
        ),
        "anger" => check(
            rise("browDownLeft") || rise("browDownRight"),
            "browDownLeft or browDownRight rises",
        ),
        "disgust" => check(
            [
                "noseSneerLeft",
                "noseSneerRight",
                "mouthUpperUpLeft",
                "mouthUpperUpRight",
            ]
            .iter()
            .any(|k| rise(k)),
            "noseSneerLeft or noseSneerRight or mouthUpperUpLeft or mouthUpperUpRight rises",
        ),
        "fear" => check(
            (rise("eyeWideLeft") || rise("eyeWideRight") || rise("browInnerUp"))
                && (rise("mouthStretchLeft") || rise("mouthStretchRight")),
            "eyeWideLeft or eyeWideRight or browInnerUp rises, with mouthStretchLeft or \
             mouthStretchRight",
        ),
        _ => {}
    }
    f
}

/// The checks of issue 3 over all renders; `read` gives the faces a detector found in one.
/// Returns every render's mean landmark error (a fraction of the IOD) with its name, and the
/// blendshape failures; prints every figure.
fn detector_checks(
    who: &str,
    mut read: impl FnMut(&Solved, f32) -> Vec<Reading>,
) -> (Vec<(String, f32)>, Vec<String>) {
    let f = fixture();
    let r = render_set::renderer(&f.gpu, &f.model);
    let (mut landmark_errors, mut blend_failures) = (Vec::new(), Vec::new());
    for yaw in render_set::YAWS {
        let mut neutral: Option<HashMap<String, f32>> = None;
        for s in &f.solved {
            let faces = read(s, yaw);
            assert_eq!(
                faces.len(),
                1,
                "{who}: {} faces in {}",
                faces.len(),
                render_set::file_name(&s.name, yaw)
            );
            // A reading with no landmarks of its own is not compared with the model's.
            if !faces[0].landmarks_px.is_empty() {
                let (model_px, iod) = projected(&r, s, yaw);
                let e = mean_error_over_iod(&faces[0], &model_px, iod);
                println!(
                    "{who}: {} yaw {yaw:+}: mean landmark error {:.2}% of the inter-ocular \
                     distance",
                    s.name,
                    e * 100.0
                );
                landmark_errors.push((format!("{} yaw {yaw:+}", s.name), e));
            }
            let b = faces.into_iter().next().unwrap().blendshapes;
            match &neutral {
                None => neutral = Some(b),
                Some(n) => blend_failures.extend(blendshape_failures(&s.name, yaw, &b, n)),
            }
        }
    }
    for line in &blend_failures {
        println!("{who}: not met: {line}");
    }
    (landmark_errors, blend_failures)
}

/// MediaPipe's answer on a detector render, kept in `tests/fixtures/render_mediapipe/`.
fn fixture_answer(s: &Solved, yaw: f32) -> PathBuf {
    crate_dir()
        .join("tests/fixtures/render_mediapipe")
        .join(format!("{}.json", render_set::file_name(&s.name, yaw)))
}

/// One of `mediapipe_oracle.py`'s answers, with the width and height of its image.
fn oracle_answer(path: &Path) -> (serde_json::Value, f64, f64) {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e} (see examples/render_fixtures.rs)", path.display()));
    let json: serde_json::Value =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (w, h) = (
        json["width"].as_f64().unwrap(),
        json["height"].as_f64().unwrap(),
    );
    (json, w, h)
}

fn mediapipe_readings(s: &Solved, yaw: f32) -> Vec<Reading> {
    let (json, w, h) = oracle_answer(&fixture_answer(s, yaw));
    let (w, h) = (w as f32, h as f32);
    json["faces"]
        .as_array()
        .unwrap()
        .iter()
        .map(|face| Reading {
            landmarks_px: face["landmarks"].as_array().unwrap()[..468]
                .iter()
                .map(|p| {
                    [
                        p[0].as_f64().unwrap() as f32 * w,
                        p[1].as_f64().unwrap() as f32 * h,
                    ]
                })
                .collect(),
            blendshapes: face["blendshapes"]
                .as_object()
                .unwrap()
                .iter()
                .map(|(k, v)| (k.clone(), v.as_f64().unwrap() as f32))
                .collect(),
        })
        .collect()
}

fn own_readings() -> impl FnMut(&Solved, f32) -> Vec<Reading> {
    let f = fixture();
    let bundle = ModelBundle::open_default().unwrap();
    let m = |n: &str| bundle.member(&format!("{n}.tflite")).unwrap();
    let lm = FaceLandmarker::new(
        &m("face_detector"),
        &m("face_landmarks_detector"),
        &m("face_blendshapes"),
        LandmarkerOptions::default(),
    )
    .unwrap();
    let mut r = render_set::renderer(&f.gpu, &f.model);
    move |s: &Solved, yaw: f32| {
        let image = r
            .render_state(&s.state, s.jaw, render_set::head(yaw))
            .unwrap();
        let frame = Frame::from_image(&image::DynamicImage::ImageRgba8(image), "render").unwrap();
        let (w, h) = (render_set::SIZE as f32, render_set::SIZE as f32);
        lm.detect(&frame)
            .unwrap()
            .into_iter()
            .map(|face| Reading {
                landmarks_px: face.landmarks[..468]
                    .iter()
                    .map(|p| [p[0] * w, p[1] * h])
                    .collect(),
                blendshapes: BLENDSHAPE_NAMES
                    .iter()
                    .zip(face.blendshapes)
                    .map(|(k, v)| (k.to_string(), v))
                    .collect(),
            })
            .collect()
    }
}

/// The iris landmarks 468 to 477 of the model's own eyeballs, in the head frame (mm): for the
/// eye near landmark 33 and then the one near 263, the centre of the iris and the four points
/// of its rim that MediaPipe gives (image right, up, left and down; the head frame's +x, +y,
/// -x, -y). The eyes move with the skull, so these do not depend on the expression.
fn iris_landmarks(model: &FaceModel) -> Vec<[f32; 3]> {
    let mesh = |name: &str| {
        model
            .rigid
            .meshes
            .iter()
            .find(|m| m.name == name)
            .unwrap_or_else(|| panic!("the model has no {name}"))
    };
    let mut out = Vec::new();
    for side in ["right", "left"] {
        // The pupil cap ends in the iris's pole; the iris cap's outermost ring is its rim.
        let pole = mesh(&format!("eye_{side}_pupil"))
            .positions
            .iter()
            .copied()
            .max_by(|a, b| a[2].total_cmp(&b[2]))
            .unwrap();
        let rim = mesh(&format!("eye_{side}_iris"))
            .positions
            .iter()
            .map(|p| ((p[0] - pole[0]).powi(2) + (p[1] - pole[1]).powi(2)).sqrt())
            .fold(0.0f32, f32::max);
        for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)] {
            out.push([pole[0] + dx * rim, pole[1] + dy * rim, pole[2]]);
        }
    }
    out
}

/// The blendshape network of the project's detector on the model's own geometry: its 468
/// landmarks and its irises projected into the render, with no image in between. It says whether
/// the face takes the shape of the expression, apart from whether a detector sees that shape
/// in the pixels.
fn geometry_readings() -> impl FnMut(&Solved, f32) -> Vec<Reading> {
    let f = fixture();
    let bundle = ModelBundle::open_default().unwrap();
    let network = Interpreter::new(
        Model::from_bytes(&bundle.member("face_blendshapes.tflite").unwrap()).unwrap(),
    )
    .unwrap();
    let r = render_set::renderer(&f.gpu, &f.model);
    let irises = iris_landmarks(&f.model);
    move |s: &Solved, yaw: f32| {
        let (mut points, _) = projected(&r, s, yaw);
        points.extend(irises.iter().map(|&p| r.project(render_set::head(yaw), p)));
        let input: Vec<f32> = BLENDSHAPE_LANDMARKS
            .iter()
            .flat_map(|&i| points[i])
            .collect();
        let out = network.run(&[Tensor::f32(vec![1, 146, 2], input)]).unwrap();
        let scores = out[0].as_f32().unwrap();
        vec![Reading {
            landmarks_px: Vec::new(),
            blendshapes: BLENDSHAPE_NAMES
                .iter()
                .zip(scores)
                .map(|(k, v)| (k.to_string(), *v))
                .collect(),
        }]
    }
}

/// Issue 3's landmark criterion: the mean distance from a detector's landmarks to the model's
/// (`myoface_tissue::placement`), a fraction of the inter-ocular distance (IOD), in each render.
/// MediaPipe's answers lie 0.0155 to 0.0289 from them (0.0234 on average over the 21 renders;
/// the project's detector reads the same to 0.0001). On the neutral renders (1.55 to 1.84%)
/// what is left is the three views' disagreement: no one point per landmark projects onto what
/// MediaPipe reads at yaw -30, 0 and +30 (it reads the turned head as turned by 25 to 30
/// degrees). On the expressions the model's deformation adds to it; the closest are disgust at
/// -30 (2.89%), anger at -30 (2.85%), disgust from the front (2.78%), and surprise at +30
/// (2.76%).
const LANDMARK_LIMIT: f32 = 0.03;

/// The renders whose mean landmark error is above [`LANDMARK_LIMIT`], one line each.
fn landmark_excess(errors: &[(String, f32)]) -> Vec<String> {
    errors
        .iter()
        .filter(|(_, e)| *e > LANDMARK_LIMIT)
        .map(|(name, e)| {
            format!(
                "{name}: mean landmark error {:.2}% of the IOD (limit {:.0}%)",
                e * 100.0,
                LANDMARK_LIMIT * 100.0
            )
        })
        .collect()
}

/// MediaPipe's answers on the renders (`tests/fixtures/render_mediapipe/`): one face in each,
/// its landmarks within [`LANDMARK_LIMIT`] of the model's, and every blendshape criterion of
/// issue 3 met at every yaw. The narrowest margins are at yaw +30: joy's mouthSmileRight 0.44
/// (goal 0.4), surprise's jawOpen 0.22 (goal 0.2), and disgust's mouthUpperUp, which rises
/// +0.057 / +0.039 (left / right; goal +0.05 on either) against +0.076 / +0.158 at -30 and
/// +0.153 / +0.207 from the front, while noseSneer stays at 0.000 everywhere. MediaPipe reads this
/// face's upper-lip raise less when it turns to +30 than to -30: with earlier disgust weights,
/// mirrored left to right, the +30 render read +0.064 / +0.140 and the -30 render +0.028 /
/// +0.015. It reads neither blendshape on the one real disgust photo of `../shared/golden`
/// either (`45-m7-di-ph.jpg`: noseSneer 0.000 / 0.000, mouthUpperUp 0.000 / 0.001), while
/// broad smiles that bare the upper teeth read mouthUpperUp at 0.64 to 0.77.
#[test]
fn mediapipe_finds_one_face_near_the_models_landmarks() {
    let (landmarks, blends) = detector_checks("MediaPipe", mediapipe_readings);
    let bad = landmark_excess(&landmarks);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    assert!(blends.is_empty(), "{}", blends.join("\n"));
}

/// The same for the project's detector on renders made now.
#[test]
fn own_detector_finds_one_face_near_the_models_landmarks_in_fresh_renders() {
    let (landmarks, blends) = detector_checks("myoface-au", own_readings());
    let bad = landmark_excess(&landmarks);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    assert!(blends.is_empty(), "{}", blends.join("\n"));
}

/// The face takes the expressions' shapes: the blendshape network on the model's own projected
/// landmarks meets every blendshape criterion of issue 3 at every yaw. (On the canonical
/// vertices, before the landmark placement, fear's mouthStretch rose only +0.01 from the front
/// and +0.04 at yaw +30.)
#[test]
fn the_blendshape_network_reads_the_expressions_from_the_models_own_geometry() {
    let (_, blends) = detector_checks("geometry", geometry_readings());
    assert!(blends.is_empty(), "{blends:?}");
}

/// MediaPipe's landmarks 0..468 of every face in one of its answers (the oracle's JSON) in 3D,
/// in the model's axes: x and y in pixels with y up, z (on x's scale) toward the camera.
fn mediapipe_landmarks_3d(path: &Path) -> Vec<Vec<[f64; 3]>> {
    let (json, w, h) = oracle_answer(path);
    json["faces"]
        .as_array()
        .unwrap()
        .iter()
        .map(|face| {
            face["landmarks"].as_array().unwrap()[..468]
                .iter()
                .map(|p| {
                    let c = |k: usize| p[k].as_f64().unwrap();
                    [c(0) * w, -c(1) * h, -c(2) * w]
                })
                .collect()
        })
        .collect()
}

/// Where a detector's landmarks of a face lie against a reference shape (mm): the landmarks
/// fitted to the reference by a similarity (scale, rotation, translation), minus the reference,
/// per landmark, as fractions of the reference's inter-ocular distance.
fn offsets_from(reference: &[[f64; 3]], landmarks: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let (s, r, t) = myoface::au_detect::pose::procrustes(landmarks, reference, &[1.0; 468])
        .expect("a similarity fit");
    let mid = |a: usize, b: usize| -> [f64; 3] {
        std::array::from_fn(|k| (reference[a][k] + reference[b][k]) / 2.0)
    };
    let (l, rr) = (mid(263, 362), mid(33, 133));
    let iod = (0..3).map(|k| (l[k] - rr[k]).powi(2)).sum::<f64>().sqrt();
    landmarks
        .iter()
        .zip(reference)
        .map(|(p, q)| {
            std::array::from_fn(|i| {
                (s * (0..3).map(|j| r[i][j] * p[j]).sum::<f64>() + t[i] - q[i]) / iod
            })
        })
        .collect()
}

/// The mean over the landmarks of an offset's length across the face (x and y of the model).
fn mean_across(offsets: &[[f64; 3]]) -> f64 {
    offsets.iter().map(|o| o[0].hypot(o[1])).sum::<f64>() / offsets.len() as f64
}

/// The correlation of two offset fields' x and y components.
fn correlation(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let flat = |o: &[[f64; 3]]| -> Vec<f64> { o.iter().flat_map(|v| [v[0], v[1]]).collect() };
    let (a, b) = (flat(a), flat(b));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (ma, mb) = (mean(&a), mean(&b));
    let cov: f64 = a.iter().zip(&b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let var = |v: &[f64], m: f64| v.iter().map(|x| (x - m).powi(2)).sum::<f64>();
    cov / (var(&a, ma) * var(&b, mb)).sqrt()
}

/// MediaPipe does not read real people as its own canonical mesh: its landmarks of the 18 faces
/// in its answers on the real photos of `../shared/golden`, each face fitted to the canonical
/// mesh by a similarity, lie off the mesh by a field whose mean over the faces (brows wider
/// apart, the top of the forehead lower; 11 of the 18 faces smile, so about the mouth it is no
/// neutral face's) is 4.4% of the IOD across the face. The landmark placement
/// (`myoface_tissue::placement`), fitted to MediaPipe's answers on the neutral renders alone,
/// moves the model's landmarks from the canonical vertices by a field that correlates with it
/// (0.66): the placement is MediaPipe's way of reading faces, not an artefact of the renders.
/// The renders' offsets from the model's landmarks are printed, against the real faces' field
/// too.
#[test]
fn the_landmark_placement_moves_the_landmarks_as_mediapipe_reads_real_faces() {
    let Some(golden) = shared::shared_with(&["golden"]).map(|d| d.join("golden")) else {
        return;
    };
    let f = fixture();
    let to_f64 = |p: &[f32]| [p[0] as f64, p[1] as f64, p[2] as f64];
    let canonical: Vec<[f64; 3]> = f.model.surface.positions[..468]
        .iter()
        .map(|p| to_f64(p))
        .collect();
    let placed: Vec<[f64; 3]> = f
        .model
        .landmark_positions(&f.model.rest_state())
        .iter()
        .map(|p| to_f64(p))
        .collect();
    let mut photos: Vec<PathBuf> = std::fs::read_dir(&golden)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let name = p.to_string_lossy();
            name.ends_with(".jpg.json") || name.ends_with(".png.json")
        })
        .collect();
    photos.sort();
    let real: Vec<Vec<[f64; 3]>> = photos
        .iter()
        .flat_map(|p| mediapipe_landmarks_3d(p))
        .map(|face| offsets_from(&canonical, &face))
        .collect();
    assert!(
        real.len() >= 10,
        "{} faces in {}",
        real.len(),
        golden.display()
    );
    let bias: Vec<[f64; 3]> = (0..468)
        .map(|i| {
            std::array::from_fn(|k| real.iter().map(|o| o[i][k]).sum::<f64>() / real.len() as f64)
        })
        .collect();
    let placement = offsets_from(&canonical, &placed);
    let r = correlation(&placement, &bias);
    println!(
        "MediaPipe on {} real faces: their mean offset from the canonical mesh is {:.2}% of the \
         IOD across the face (each face's own: {:.2}% on average); the placement's is {:.2}%, \
         correlation {r:.2}",
        real.len(),
        mean_across(&bias) * 100.0,
        real.iter().map(|o| mean_across(o)).sum::<f64>() / real.len() as f64 * 100.0,
        mean_across(&placement) * 100.0,
    );
    for yaw in render_set::YAWS {
        for s in &f.solved {
            let landmarks: Vec<[f64; 3]> = f
                .model
                .landmark_positions(&s.state)
                .iter()
                .map(|p| to_f64(p))
                .collect();
            let offsets = offsets_from(
                &landmarks,
                &mediapipe_landmarks_3d(&fixture_answer(s, yaw))[0],
            );
            println!(
                "MediaPipe: {} yaw {yaw:+}: {:.2}% of the IOD off the model's landmarks after a \
                 similarity fit (correlation with the real faces' offset {:.2})",
                s.name,
                mean_across(&offsets) * 100.0,
                correlation(&offsets, &bias)
            );
        }
    }
    assert!(r >= PLACEMENT_CORRELATION, "correlation {r:.3}");
}

/// The least correlation of the placement's field with the real faces' (0.66 measured).
const PLACEMENT_CORRELATION: f64 = 0.5;

#[test]
fn bad_states_options_and_poses_are_errors_that_name_the_problem() {
    let f = fixture();
    let bad = |o: RenderOptions| {
        Renderer::new(&f.gpu, &f.model, &o)
            .err()
            .map(|e| e.to_string())
    };
    let d = RenderOptions::default();
    assert!(
        bad(RenderOptions { width: 0, ..d })
            .unwrap()
            .contains("resolution")
    );
    assert!(
        bad(RenderOptions {
            msaa_samples: 2,
            ..d
        })
        .unwrap()
        .contains("MSAA")
    );
    let mut c = d;
    c.camera.fov_y_deg = f32::NAN;
    assert!(bad(c).unwrap().contains("field of view"));
    // The camera's ranges are as their messages give them, ends included (they had been refused).
    let camera = |distance_mm, fov_y_deg, pitch_deg| {
        let mut c = RenderOptions {
            width: 16,
            height: 16,
            ..d
        };
        c.camera.distance_mm = distance_mm;
        c.camera.fov_y_deg = fov_y_deg;
        c.camera.pitch_deg = pitch_deg;
        bad(c)
    };
    assert_eq!(camera(50.0, 1.0, 89.0), None);
    assert_eq!(camera(1e5, 150.0, -89.0), None);
    assert!(
        camera(49.9, 25.0, 0.0)
            .unwrap()
            .contains("expected 50 to 100000")
    );
    assert!(
        camera(620.0, 150.1, 0.0)
            .unwrap()
            .contains("expected 1 to 150")
    );
    assert!(
        camera(620.0, 25.0, 89.1)
            .unwrap()
            .contains("pitch within +-89")
    );
    let mut c = d;
    c.skin.crease_max = 1.5;
    assert!(bad(c).unwrap().contains("crease"));
    let mut c = d;
    c.skin.crease_gain = f32::NAN;
    assert!(bad(c).unwrap().contains("crease"));
    // Each of these rendered a dark face without a word.
    let mut c = d;
    c.skin.specular = f32::NAN;
    assert!(bad(c).unwrap().contains("skin specular"));
    let mut c = d;
    c.skin.shininess = 0.0;
    assert!(bad(c).unwrap().contains("skin shininess"));
    let mut c = d;
    c.lights.key.direction = [0.0; 3];
    assert!(bad(c).unwrap().contains("key light direction"));
    c.lights.key.direction = [1e30; 3];
    assert!(bad(c).unwrap().contains("finite length"));
    let mut c = d;
    c.lights.fill.color[1] = f32::INFINITY;
    assert!(bad(c).unwrap().contains("fill light colour"));
    let mut c = d;
    c.lights.ambient_ground[0] = -0.1;
    assert!(bad(c).unwrap().contains("ground ambient"));
    let mut r = Renderer::new(
        &f.gpu,
        &f.model,
        &RenderOptions {
            width: 64,
            height: 64,
            ..d
        },
    )
    .unwrap();
    let s = &f.solved[0];
    let mut nan = s.state.clone();
    nan[5][1] = f32::NAN;
    let e = r
        .render_state(&nan, s.jaw, HeadPose::default())
        .unwrap_err();
    assert!(e.to_string().contains("non-finite"), "{e}");
    let e = r
        .render_state(&s.state[..10], s.jaw, HeadPose::default())
        .unwrap_err();
    assert!(e.to_string().contains("expected"), "{e}");
    // A state of another subdivision level is longer than this model's skin, and refused.
    let mut longer = s.state.clone();
    longer.extend_from_slice(&s.state);
    let e = r
        .render_state(&longer, s.jaw, HeadPose::default())
        .unwrap_err();
    assert!(e.to_string().contains("another subdivision level"), "{e}");
    let wrong = f.gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: (s.state.len() * 16 + 16) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let e = r.draw(&wrong, s.jaw, HeadPose::default()).unwrap_err();
    assert!(e.to_string().contains("another subdivision level"), "{e}");
    let turned = HeadPose {
        yaw_deg: 120.0,
        ..HeadPose::default()
    };
    let e = r.render_state(&s.state, s.jaw, turned).unwrap_err();
    assert!(e.to_string().contains("yaw"), "{e}");
    let open = JawPose {
        rotation: f32::NAN,
        ..s.jaw
    };
    let e = r
        .render_state(&s.state, open, HeadPose::default())
        .unwrap_err();
    assert!(e.to_string().contains("jaw rotation NaN"), "{e}");
    // After the refusals the renderer still draws.
    let img = r
        .render_state(&s.state, s.jaw, HeadPose::default())
        .unwrap();
    assert_eq!(img.dimensions(), (64, 64));
}
