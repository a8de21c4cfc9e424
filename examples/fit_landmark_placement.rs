//! Fits `data/landmark_placement.json` (see `myoface_tissue::placement`) to MediaPipe's answers
//! on the neutral detector renders:
//!
//! ```text
//! cargo run --release --example render_fixtures -- /tmp/renders
//! python3 ../shared/tools/mediapipe_oracle.py --task ~/.cache/myoface/assets/face_landmarker.task \
//!     --out /tmp/renders/mp /tmp/renders/*.png
//! cargo run --release --example fit_landmark_placement -- /tmp/renders/mp data/landmark_placement.json
//! ```
//!
//! Only `neutral_yaw-30`, `neutral_yaw+0` and `neutral_yaw+30` are read. Each landmark's 3-D
//! point is triangulated from the three views (least squares through the renderer's own
//! projection). Then the landmarks are placed on the canonical skin (its first Loop subdivision,
//! the default level) as near those points as a stiffness on the mesh's edges lets them: an
//! edge between two landmarks resists a change of the vector between them, so that the noise
//! of single readings does not scatter neighbours. Landmarks of the lid margins and the inner
//! lips stay on their margin; those of the outer edge may move inward onto the skin. The result is made mirror symmetric and written as
//! offsets from the canonical vertices. The renders do not depend on the placement, so one run
//! is the whole fit.

#[path = "../tests/support/render_set.rs"]
mod render_set;

use glam::{Mat3, Vec2, Vec3};
use myoface::tissue::canonical::{CANONICAL_VERTICES, CanonicalMesh};
use myoface::tissue::landmarks;
use myoface::tissue::placement::{LandmarkPlacement, SkinLocator};
use myoface::tissue::surface::Surface;
use myoface::{FaceModel, GpuContext, TissueParams};

/// Stiffness of the edges between landmarks against the pull toward the triangulated points,
/// relative to that pull. The fit's own figures for the neutral renders' mean landmark error
/// (frontal; -30 and +30) are 2.17% (3.21, 3.09) of the IOD at 1, 1.91% (2.77, 2.72) at 0.3,
/// 1.77% (2.57, 2.53) at 0.1 and 1.71% (2.50, 2.44) at 0.001, against 3.19% (4.85, 4.50) at the
/// canonical vertices. 0.1 is about as close as no stiffness at all, with neighbours still held
/// together.
const EDGE_STIFFNESS: f32 = 0.1;
const N: usize = CANONICAL_VERTICES;

/// MediaPipe's 468 landmarks of one render, in pixels.
fn read_landmarks(dir: &str, name: &str) -> Result<Vec<Vec2>, Box<dyn std::error::Error>> {
    let path = format!("{dir}/{name}.json");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
    let (Some(w), Some(h)) = (v["width"].as_f64(), v["height"].as_f64()) else {
        return Err(format!("{path}: no image size").into());
    };
    let face = &v["faces"][0]["landmarks"];
    (0..N)
        .map(|i| match (face[i][0].as_f64(), face[i][1].as_f64()) {
            (Some(x), Some(y)) => Ok(Vec2::new((x * w) as f32, (y * h) as f32)),
            _ => Err(format!("{path}: no face, or landmark {i} missing").into()),
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, mp_dir, out] = &args[..] else {
        return Err("usage: fit_landmark_placement MEDIAPIPE_ANSWERS_DIR OUTPUT_JSON".into());
    };
    let gpu = GpuContext::new_fallback()?;
    let bundle = myoface::tissue::assets::ModelBundle::open_default()?;
    let mesh = CanonicalMesh::from_bundle(&bundle)?;
    let model = FaceModel::build(&mesh, &TissueParams::default())?;
    let renderer = render_set::renderer(&gpu, &model);
    let project =
        |yaw: f32, p: Vec3| Vec2::from(renderer.project(render_set::head(yaw), p.to_array()));
    let readings: Vec<(f32, Vec<Vec2>)> = render_set::YAWS
        .iter()
        .map(|&yaw| {
            Ok((
                yaw,
                read_landmarks(mp_dir, &render_set::file_name("neutral", yaw))?,
            ))
        })
        .collect::<Result<_, Box<dyn std::error::Error>>>()?;

    let level0 = Surface::from_canonical(&mesh);
    let level1 = level0.subdivide();
    let skin = SkinLocator::new(&level1);
    let canonical: Vec<Vec3> = (0..N).map(|i| Vec3::from(level1.positions[i])).collect();
    let mirror: Vec<usize> = landmarks::mirror_map(&mesh.positions, 0.05)
        .into_iter()
        .enumerate()
        .map(|(i, m)| {
            m.map(|m| m as usize)
                .ok_or(format!("landmark {i} has no mirror image"))
        })
        .collect::<Result<_, String>>()?;
    let flip = Vec3::new(-1.0, 1.0, 1.0);
    let symmetric =
        |p: &[Vec3]| -> Vec<Vec3> { (0..N).map(|i| (p[i] + p[mirror[i]] * flip) * 0.5).collect() };

    // Each landmark's point, triangulated from the three views by Gauss-Newton.
    let mut seen = canonical.clone();
    for (i, x) in seen.iter_mut().enumerate() {
        for _ in 0..10 {
            let (mut jtj, mut jtr) = (Mat3::ZERO, Vec3::ZERO);
            for (yaw, lm) in &readings {
                let f0 = project(*yaw, *x);
                let h = 0.01;
                let cols =
                    [Vec3::X, Vec3::Y, Vec3::Z].map(|e| (project(*yaw, *x + e * h) - f0) / h);
                for a in 0..3 {
                    for b in 0..3 {
                        jtj.col_mut(b)[a] += cols[a].dot(cols[b]);
                    }
                    jtr[a] += cols[a].dot(lm[i] - f0);
                }
            }
            *x += (jtj + Mat3::IDENTITY * 1e-3).inverse() * jtr;
        }
    }
    let seen = symmetric(&seen);

    let neighbours = level0.neighbours();
    // Jacobi iterations of the pull toward the points against the edges, each step back onto
    // the skin.
    let k = EDGE_STIFFNESS;
    let mut place = canonical.clone();
    for _ in 0..300 {
        let before = place.clone();
        for i in 0..N {
            let pull: Vec3 = neighbours[i]
                .iter()
                .map(|&j| before[j as usize] + canonical[i] - canonical[j as usize])
                .sum();
            let want = (seen[i] + pull * k) / (1.0 + k * neighbours[i].len() as f32);
            place[i] = Vec3::from(skin.locate(i as u32, want).at(&level1.positions));
        }
    }
    let place = symmetric(&place);
    let offsets: Vec<[f32; 3]> = (0..N)
        .map(|i| {
            let o = place[i] - Vec3::from(mesh.positions[i]);
            // To 0.1 micrometre, mirror images exactly mirrored.
            let r = |v: f32| (v * 1e4).round() / 1e4;
            [if mirror[i] == i { 0.0 } else { r(o.x) }, r(o.y), r(o.z)]
        })
        .collect();
    let text = serde_json::to_string(&serde_json::json!({
        "about": "The model's landmarks: offsets (mm) of landmark i from vertex i of the canonical \
                  mesh, fitted by examples/fit_landmark_placement.rs to MediaPipe's landmarks on \
                  the neutral renders at yaw -30, 0 and +30 degrees; see \
                  crates/tissue/src/placement.rs.",
        "offsets_mm": offsets,
    }))?;
    LandmarkPlacement::parse(&text)?;
    std::fs::write(out, text + "\n")?;

    let current = model.landmark_positions(&model.rest_state());
    for (yaw, lm) in &readings {
        let error = |at: &dyn Fn(usize) -> Vec3| {
            let p = |i: usize| project(*yaw, at(i));
            let mid = |a: usize, b: usize| (p(a) + p(b)) * 0.5;
            let iod = (mid(263, 362) - mid(33, 133)).length();
            (0..N).map(|i| (lm[i] - p(i)).length()).sum::<f32>() / N as f32 / iod * 100.0
        };
        println!(
            "neutral, yaw {yaw:+.0}: mean landmark error {:.2}% of the IOD at the canonical \
             vertices, {:.2}% at the landmarks placed before, {:.2}% at the new ones",
            error(&|i| canonical[i]),
            error(&|i| Vec3::from(current[i])),
            error(&|i| place[i]),
        );
    }
    println!("wrote {out}");
    Ok(())
}
