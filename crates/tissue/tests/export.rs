//! The `.glb` export loads with the `gltf` crate and holds the model, and the Khronos
//! glTF-Validator finds nothing wrong with it.

mod common;
#[path = "../../../tests/support/gltf_validator.rs"]
mod gltf_validator;
#[path = "../../../tests/support/shared.rs"]
mod shared;

use std::path::PathBuf;

use myoface_tissue::glb;
use myoface_tissue::jaw::JawPose;

/// A smile with the jaw a little open, solved at level 1 and written to `DIR/face.glb` in a
/// fresh scratch folder `DIR` named after `tag`: the state, the jaw and the folder.
fn solved_glb(tag: &str) -> (Vec<[f32; 4]>, JawPose, PathBuf) {
    let model = common::model(1);
    let smile = [("zygomaticus_major", 0.7), ("jaw_rotation", 0.4)];
    let state = common::solve(model, &smile);
    let a = common::activations(&smile);
    let dir = std::env::temp_dir().join(format!("myoface-export-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    glb::write_glb(model, &state, a.jaw(), None, &dir.join("face.glb")).unwrap();
    (state, a.jaw(), dir)
}

#[test]
fn glb_loads_with_the_models_counts_and_bounds() {
    let model = common::model(1);
    let (state, _, dir) = solved_glb("counts");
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
        glb::write_glb(model, &model.rest_state(), Default::default(), None, &path).unwrap();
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

/// The Khronos glTF-Validator (the version of `scripts/gltf-validator`) reports no error and no
/// warning on the `.glb`. Without a skin texture its one remark is an info: the UVs are unused;
/// with one, it has nothing to remark. The same file cut short is reported, so the check can
/// fail.
#[test]
fn glb_passes_the_khronos_gltf_validator() {
    let Some(validator) = gltf_validator::installed() else {
        return;
    };
    let (state, jaw, dir) = solved_glb("validator");
    let path = dir.join("face.glb");
    let (errors, warnings, lines) = gltf_validator::validate(&validator, &path);
    eprintln!("glTF validator: {errors} errors, {warnings} warnings; {lines:#?}");
    assert_eq!((errors, warnings), (0, 0), "{lines:#?}");
    assert!(
        lines.len() == 1 && lines[0].contains("UNUSED_OBJECT") && lines[0].contains("TEXCOORD_0"),
        "{lines:#?}"
    );

    let textured = dir.join("textured.glb");
    let png = gradient_png(64, 64);
    glb::write_glb(common::model(1), &state, jaw, Some(&png), &textured).unwrap();
    let (errors, warnings, lines) = gltf_validator::validate(&validator, &textured);
    assert_eq!((errors, warnings, lines.len()), (0, 0, 0), "{lines:#?}");

    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.glb");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let (errors, _, lines) = gltf_validator::validate(&validator, &cut);
    assert!(errors > 0, "a file cut in half passed: {lines:#?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A small RGBA image as a PNG file: a gradient, so that its texels can be told apart.
fn gradient_png(width: u32, height: u32) -> Vec<u8> {
    let image = image::RgbaImage::from_fn(width, height, |x, y| {
        image::Rgba([(x * 255 / width) as u8, (y * 255 / height) as u8, 128, 255])
    });
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    png
}

/// With a skin texture, the `.glb` holds it as the skin's base colour, read through the skin's
/// UVs, with a white factor so that the texture's colours are the skin's; without one the skin
/// has its plain colour. Bytes that are not a PNG file are refused, naming the problem.
#[test]
fn a_skin_texture_is_the_skins_base_colour() {
    let model = common::model(0);
    let state = model.rest_state();
    let png = gradient_png(16, 8);
    let bytes = glb::to_glb(model, &state, Default::default(), Some(&png)).unwrap();
    let (doc, _, images) = gltf::import_slice(&bytes).expect("gltf can import the bytes");
    let face = doc
        .meshes()
        .find(|m| m.name() == Some(glb::FACE_NODE))
        .unwrap();
    let prim = face.primitives().next().unwrap();
    let pbr = prim.material().pbr_metallic_roughness();
    let info = pbr.base_color_texture().expect("a base colour texture");
    assert_eq!(info.tex_coord(), 0);
    assert_eq!(pbr.base_color_factor(), [1.0; 4]);
    let image = &images[info.texture().source().index()];
    assert_eq!((image.width, image.height), (16, 8));
    let decoded = image::load_from_memory(&png).unwrap().to_rgba8();
    assert_eq!(
        image.pixels,
        decoded.into_raw(),
        "the texture's texels as given"
    );
    assert_eq!(doc.images().count(), 1);

    let plain = glb::to_glb(model, &state, Default::default(), None).unwrap();
    let (doc, _, images) = gltf::import_slice(&plain).unwrap();
    assert!(images.is_empty());
    let skin = doc.materials().find(|m| m.name() == Some("skin")).unwrap();
    assert!(skin.pbr_metallic_roughness().base_color_texture().is_none());
    assert_eq!(
        skin.pbr_metallic_roughness().base_color_factor(),
        [0.80, 0.57, 0.47, 1.0]
    );

    let jpeg_like = [0xff, 0xd8, 0xff, 0xe0, 0, 0x10];
    let e = glb::to_glb(model, &state, Default::default(), Some(&jpeg_like)).unwrap_err();
    assert!(e.to_string().contains("not a PNG file"), "{e}");
}

/// A state of the wrong length or a jaw value outside [0, 1] is an error before any byte is
/// built: a short state had panicked, and a NaN jaw had been written into the file as NaN
/// positions of the teeth and the mandible while the bounds stayed finite.
#[test]
fn a_wrong_state_or_jaw_is_refused() {
    let model = common::model(0);
    let state = model.rest_state();
    for short in [&[][..], &state[..10], &state[..model.node_count() + 1]] {
        let e = glb::to_glb(model, short, Default::default(), None).unwrap_err();
        assert!(e.to_string().contains("another subdivision level"), "{e}");
    }
    // The skin, the positions, and the whole state are each taken.
    for whole in [model.vertex_count(), model.node_count(), state.len()] {
        glb::to_glb(model, &state[..whole], Default::default(), None).unwrap();
    }
    for jaw in [
        JawPose {
            rotation: f32::NAN,
            ..Default::default()
        },
        JawPose {
            slide: 7.0,
            ..Default::default()
        },
        JawPose {
            twist: -0.1,
            ..Default::default()
        },
    ] {
        let e = glb::to_glb(model, &state, jaw, None).unwrap_err();
        assert!(e.to_string().contains("expected 0 to 1"), "{jaw:?}: {e}");
    }
}
