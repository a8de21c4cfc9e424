//! The `.glb` export loads with the `gltf` crate and holds the model, and the Khronos
//! glTF-Validator finds nothing wrong with it.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use myoface_tissue::cpu::{CpuSim, Threads};
use myoface_tissue::{Activations, Simulator, glb, solve_equilibrium};

/// A smile with the jaw a little open, solved at level 1 and written to `DIR/face.glb` in a
/// fresh scratch folder `DIR` named after `tag`: the state and the folder.
fn solved_glb(tag: &str) -> (Vec<[f32; 4]>, PathBuf) {
    let model = common::model(1);
    let mut sim = CpuSim::new(model, Threads::All);
    let mut a = Activations::neutral();
    a.set("zygomaticus_major", 0.7).unwrap();
    a.set("jaw_rotation", 0.4).unwrap();
    solve_equilibrium(&mut sim, &a).unwrap();
    let state = sim.state().unwrap();
    let dir = std::env::temp_dir().join(format!("myoface-export-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    glb::write_glb(model, &state, a.jaw(), &dir.join("face.glb")).unwrap();
    (state, dir)
}

#[test]
fn glb_loads_with_the_models_counts_and_bounds() {
    let model = common::model(1);
    let (state, dir) = solved_glb("counts");
    let path = dir.join("face.glb");

    let (doc, buffers, _) = gltf::import(&path).expect("gltf can import the file");
    let face = doc
        .meshes()
        .find(|m| m.name() == Some(glb::FACE_NODE))
        .expect("a face mesh");
    let prim = face.primitives().next().unwrap();
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    let normals: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
    let uvs: Vec<[f32; 2]> = reader.read_tex_coords(0).unwrap().into_f32().collect();
    let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
    assert_eq!(positions.len(), model.vertex_count());
    assert_eq!(normals.len(), model.vertex_count());
    assert_eq!(uvs.len(), model.vertex_count());
    assert_eq!(indices.len(), model.surface.triangles.len() * 3);
    // What is written is the solved state: vertex i is the epidermis node i, in metres, with a
    // unit normal, and the triangles are the model's.
    for (i, p) in positions.iter().enumerate() {
        for k in 0..3 {
            assert!(
                (p[k] - state[i][k] * 1e-3).abs() < 1e-7,
                "vertex {i}: {p:?} against {:?}",
                state[i]
            );
        }
        let n = normals[i];
        assert!(
            ((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-4,
            "normal {i}"
        );
    }
    let triangles: Vec<u32> = model.surface.triangles.iter().flatten().copied().collect();
    assert_eq!(indices, triangles);
    // Bounds: the accessor's min/max are the deformed skin's, in metres.
    let skin = glb::skin_positions(model, &state);
    let bb = prim.bounding_box();
    for k in 0..3 {
        let lo = skin.iter().map(|p| p[k]).fold(f32::MAX, f32::min) * 1e-3;
        let hi = skin.iter().map(|p| p[k]).fold(f32::MIN, f32::max) * 1e-3;
        assert!((bb.min[k] - lo).abs() < 1e-6 && (bb.max[k] - hi).abs() < 1e-6);
    }
    assert!((bb.max[0] - bb.min[0] - model.face_width * 1e-3).abs() < 0.01);
    // The rigid parts are there too.
    for name in [
        "head",
        "neck",
        "eye_left_iris",
        "eye_right_pupil",
        "teeth_lower",
        "mouth_cavity",
    ] {
        assert!(
            doc.meshes().any(|m| m.name() == Some(name)),
            "missing {name}"
        );
    }
    // The skin of the head shell and the neck has the face's material but for its colour, so a
    // viewer draws no seam where they meet.
    let roughness = |name: &str| {
        doc.meshes()
            .find(|m| m.name() == Some(name))
            .and_then(|m| m.primitives().next())
            .map(|p| p.material().pbr_metallic_roughness().roughness_factor())
            .unwrap()
    };
    for name in ["head", "neck"] {
        assert_eq!(roughness(name), roughness(glb::FACE_NODE), "{name}");
    }
    // The landmarks, as points where the model has them.
    let points = doc
        .meshes()
        .find(|m| m.name() == Some(glb::LANDMARKS_NODE))
        .and_then(|m| m.primitives().next())
        .expect("a landmarks mesh");
    assert_eq!(points.mode(), gltf::mesh::Mode::Points);
    let read: Vec<[f32; 3]> = points
        .reader(|b| Some(&buffers[b.index()]))
        .read_positions()
        .unwrap()
        .collect();
    let expected = model.landmark_positions(&state);
    assert_eq!(read.len(), 468);
    for (r, e) in read.iter().zip(&expected) {
        for k in 0..3 {
            assert!((r[k] - e[k] * 1e-3).abs() < 1e-7, "{r:?} against {e:?} mm");
        }
    }
    // No mesh has a triangle without area (validators flag them, and they shade nothing).
    for mesh in doc.meshes() {
        for prim in mesh
            .primitives()
            .filter(|p| p.mode() == gltf::mesh::Mode::Triangles)
        {
            let reader = prim.reader(|b| Some(&buffers[b.index()]));
            let p: Vec<glam::Vec3> = reader
                .read_positions()
                .unwrap()
                .map(glam::Vec3::from)
                .collect();
            let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
            let flat = indices
                .chunks_exact(3)
                .filter(|t| {
                    let [a, b, c] = [t[0], t[1], t[2]].map(|i| p[i as usize]);
                    (b - a).cross(c - a).length() < 1e-12
                })
                .count();
            assert_eq!(flat, 0, "{:?}: {flat} triangles without area", mesh.name());
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Writing the `.glb` goes through a temporary file of a fresh name: a file of the user's named
/// like the old temporary (`face.glb.partial`) stays as it was, nothing else is left beside
/// the output, and the output has the permissions of a file made by `File::create`.
#[test]
fn writing_a_glb_leaves_the_files_beside_it_alone() {
    let model = common::model(1);
    let dir = std::env::temp_dir().join(format!("myoface-export-beside-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let theirs = dir.join("face.glb.partial");
    std::fs::write(&theirs, "the user's notes").unwrap();
    let reference = dir.join("reference");
    std::fs::File::create(&reference).unwrap();
    let path = dir.join("face.glb");
    for _ in 0..2 {
        // Once new, once replacing.
        glb::write_glb(model, &model.rest_state(), Default::default(), &path).unwrap();
    }
    assert_eq!(
        std::fs::read_to_string(&theirs).unwrap(),
        "the user's notes"
    );
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["face.glb", "face.glb.partial", "reference"]);
    let mode = |p: &std::path::Path| std::fs::metadata(p).unwrap().permissions();
    assert_eq!(mode(&path), mode(&reference));
    gltf::import(&path).expect("gltf can import the file");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Where `scripts/setup.sh` installs the Khronos glTF-Validator (`MYOFACE_GLTF_VALIDATOR`, else
/// the user cache folder), when it did and `node` runs; `None`, saying why, where not.
fn gltf_validator() -> Option<PathBuf> {
    let dir = std::env::var_os("MYOFACE_GLTF_VALIDATOR")
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
        .or_else(|| {
            let cache = std::env::var_os("XDG_CACHE_HOME")
                .filter(|d| !d.is_empty())
                .map(PathBuf::from)
                .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
            Some(cache.join("myoface/gltf-validator"))
        })?;
    let node = Command::new("node").arg("--version").output();
    if !node.is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: no `node` to run the glTF validator with (apt-get install npm)");
        return None;
    }
    if !dir.join("node_modules/gltf-validator").is_dir() {
        eprintln!(
            "skipped: the glTF validator is not installed in {} (bash scripts/setup.sh installs it \
             where npm is)",
            dir.display()
        );
        return None;
    }
    Some(dir)
}

/// The validator's report on `file`: (errors, warnings, each issue as a line).
fn validate(validator: &Path, file: &Path) -> (u64, u64, Vec<String>) {
    // Read when the test runs: a shared target folder may hold another checkout's build.
    let crate_dir = std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from);
    let script = crate_dir.join("../../scripts/gltf-validator/validate.js");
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

/// The Khronos glTF-Validator (the version of `scripts/gltf-validator`) reports no error and no
/// warning on the `.glb`. Its one remark today is an info: the UVs are unused, since no
/// material has a texture. The same file cut short is reported, so the check can fail.
#[test]
fn glb_passes_the_khronos_gltf_validator() {
    let Some(validator) = gltf_validator() else {
        return;
    };
    let (_, dir) = solved_glb("validator");
    let path = dir.join("face.glb");
    let (errors, warnings, lines) = validate(&validator, &path);
    eprintln!("glTF validator: {errors} errors, {warnings} warnings; {lines:#?}");
    assert_eq!((errors, warnings), (0, 0), "{lines:#?}");

    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.glb");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let (errors, _, lines) = validate(&validator, &cut);
    assert!(errors > 0, "a file cut in half passed: {lines:#?}");
    std::fs::remove_dir_all(&dir).ok();
}
