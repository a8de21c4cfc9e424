//! Writes the detector renders of `tests/support/render_set.rs` into a folder, for MediaPipe's
//! reference answers:
//!
//! ```text
//! cargo run --release --example render_fixtures -- /tmp/renders
//! python3 ../shared/tools/mediapipe_oracle.py --task ~/.cache/myoface/assets/face_landmarker.task \
//!     --out tests/fixtures/render_mediapipe /tmp/renders/*.png
//! ```
//!
//! Beside each `NAME.png` it writes `NAME.landmarks.json`: the model's 468 landmarks
//! (`FaceModel::landmarks`) projected into the render, in pixels.

#[path = "../tests/support/render_set.rs"]
mod render_set;

use myoface::{FaceModel, GpuContext, TissueParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: render_fixtures OUTPUT_DIR")?,
    );
    std::fs::create_dir_all(&dir)?;
    let gpu = GpuContext::new_fallback()?;
    let model = FaceModel::load_default(&TissueParams::default())?;
    let mut renderer = render_set::renderer(&gpu, &model);
    for solved in render_set::solve_all(&gpu, &model) {
        for yaw in render_set::YAWS {
            let image = renderer.render_state(&solved.state, solved.jaw, render_set::head(yaw))?;
            let path = dir.join(render_set::file_name(&solved.name, yaw));
            image.save(&path)?;
            // The model's own landmarks in pixels, to compare with a detector's.
            let projected: Vec<[f32; 2]> = model
                .landmark_positions(&solved.state)
                .into_iter()
                .map(|p| renderer.project(render_set::head(yaw), p))
                .collect();
            std::fs::write(
                path.with_extension("landmarks.json"),
                serde_json::to_string(&projected)?,
            )?;
            println!("{}", path.display());
        }
    }
    Ok(())
}
