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
//! projection) and made mirror symmetric. The landmark is that point, carried by the triangle of
//! the canonical skin (its first Loop subdivision, the default level) closest to it
//! ([`SkinLocator::attach`]); a landmark of the lid margins or the inner lips is the closest
//! point of its margin instead. The result is written as offsets from the canonical vertices.
//! The renders do not depend on the placement, so one run is the whole fit.
//!
//! No smoothing: an earlier fit held neighbouring landmarks together by a stiffness on the mesh's
//! edges, against the noise of single readings. The expressions' renders, which the fit does not
//! read, were read the closer the weaker it was: the mean landmark error over the 21 detector
//! renders was 3.05% of the IOD at a stiffness of 1 (relative to the pull toward the points),
//! 2.70% at 0.3, 2.53% at 0.1, 2.48% at 0.03 and 2.46% at 0.001, as without it.

#[path = "../tests/support/render_set.rs"]
mod render_set;

use glam::{Mat3, Vec2, Vec3};
use myoface::tissue::canonical::{CANONICAL_VERTICES, CanonicalMesh};
use myoface::tissue::landmarks;
use myoface::tissue::placement::{LandmarkPlacement, SkinLocator};
use myoface::tissue::surface::Surface;
use myoface::{FaceModel, GpuContext, TissueParams};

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

    // Each landmark carried by the skin where it was seen (on its margin for one of a margin).
    let place: Vec<Vec3> = (0..N)
        .map(|i| Vec3::from(skin.attach(i as u32, seen[i]).at(&level1.positions)))
        .collect();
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
