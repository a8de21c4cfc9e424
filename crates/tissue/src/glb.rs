//! glTF 2.0 binary (`.glb`) export of the deformed face with normals and UVs, the rigid parts,
//! and the model's 468 landmarks as points. glTF's unit is the metre, so millimetres are scaled
//! by 1/1000; +y is up and the face looks down +z, as glTF expects. The skin's material takes a
//! base colour texture in the skin's UVs when one is given (`myoface sim` gives the renderer's
//! procedural skin, `myoface::render::skin_texture`), else a plain skin colour.

use std::path::Path;

use serde_json::{Value, json};

use crate::error::{Result, TissueError};
use crate::jaw::JawPose;
use crate::model::FaceModel;
use crate::rigid::SKIN;
use crate::surface::vertex_normals;

/// Name of the skin's mesh and node in the exported file.
pub const FACE_NODE: &str = "face";

/// Name of the landmarks' mesh and node: the model's 468 landmarks
/// ([`FaceModel::landmarks`]) in the deformed state, one point each (a `POINTS` primitive), in
/// landmark order, so that a tool can compare them with a detector's landmarks of a photo.
pub const LANDMARKS_NODE: &str = "landmarks";

/// Roughness of the skin's material, the face's and that of the head shell and neck.
const SKIN_ROUGHNESS: f64 = 0.55;

/// The first bytes of every PNG file.
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Builder {
    /// A buffer view of `bytes`; `target` is the GPU buffer it is for (none for an image).
    fn push(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        let mut view = json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()});
        if let Some(target) = target {
            view["target"] = json!(target);
        }
        self.views.push(view);
        self.views.len() - 1
    }

    fn vec3(&mut self, data: &[[f32; 3]], with_bounds: bool) -> usize {
        let view = self.push(bytemuck::cast_slice(data), Some(34962));
        let mut acc = json!({
            "bufferView": view, "componentType": 5126, "count": data.len(), "type": "VEC3"
        });
        if with_bounds {
            let mut lo = [f32::MAX; 3];
            let mut hi = [f32::MIN; 3];
            for p in data {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    fn vec2(&mut self, data: &[[f32; 2]]) -> usize {
        let view = self.push(bytemuck::cast_slice(data), Some(34962));
        self.accessors.push(json!({
            "bufferView": view, "componentType": 5126, "count": data.len(), "type": "VEC2"
        }));
        self.accessors.len() - 1
    }

    fn indices(&mut self, tris: &[[u32; 3]]) -> usize {
        let view = self.push(bytemuck::cast_slice(tris), Some(34963));
        self.accessors.push(json!({
            "bufferView": view, "componentType": 5125, "count": tris.len() * 3, "type": "SCALAR"
        }));
        self.accessors.len() - 1
    }
}

/// The skin positions (mm) of a simulator state: the epidermis nodes, which come first.
///
/// # Panics
///
/// If `state` holds fewer entries than the model has skin vertices.
pub fn skin_positions(model: &FaceModel, state: &[[f32; 4]]) -> Vec<[f32; 3]> {
    assert!(
        state.len() >= model.vertex_count(),
        "a state of {} entries has fewer than the model's {} skin vertices",
        state.len(),
        model.vertex_count()
    );
    state[..model.vertex_count()]
        .iter()
        .map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// Builds the `.glb` bytes for a state and jaw pose. `state` is a simulator's (positions then
/// velocities, [`crate::Simulator::state`]), its positions alone, or the skin's alone (the
/// first [`FaceModel::vertex_count`]); another length is an error, as is a jaw value outside
/// [0, 1]. `skin_texture_png`, when given, is the skin's base colour as a PNG file in the UVs
/// of [`FaceModel::surface`] (sRGB, its first row at v = 0, as glTF reads an image); it is
/// embedded as it is.
pub fn to_glb(
    model: &FaceModel,
    state: &[[f32; 4]],
    jaw: JawPose,
    skin_texture_png: Option<&[u8]>,
) -> Result<Vec<u8>> {
    let (skin_len, nodes) = (model.vertex_count(), model.node_count());
    if ![skin_len, nodes, 2 * nodes].contains(&state.len()) {
        return Err(TissueError::InvalidParameter {
            name: "state".into(),
            detail: format!(
                "{} entries; this model's state has {skin_len} (the skin), {nodes} (the \
                 nodes' positions) or {} (positions then velocities): is it a state of another \
                 subdivision level?",
                state.len(),
                2 * nodes
            ),
        });
    }
    // The rigid parts are posed by the jaw: a NaN had been written into the file, whose bounds
    // stayed finite.
    jaw.validate()?;
    let to_m = |p: [f32; 3]| [p[0] * 1e-3, p[1] * 1e-3, p[2] * 1e-3];
    let skin = skin_positions(model, state);
    if skin.iter().flatten().any(|v| !v.is_finite()) {
        return Err(TissueError::Unstable(
            "the face state has non-finite positions".into(),
        ));
    }
    if let Some(png) = skin_texture_png
        && !png.starts_with(&PNG_SIGNATURE)
    {
        return Err(TissueError::Export {
            path: "<memory>".into(),
            detail: format!(
                "the skin texture ({} bytes) is not a PNG file: it does not start with PNG's \
                 signature",
                png.len()
            ),
        });
    }
    let mut b = Builder {
        bin: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let mut meshes = Vec::new();
    let mut materials = Vec::new();
    let mut nodes = Vec::new();
    // The skin.
    let normals = vertex_normals(&skin, &model.surface.triangles);
    let pos = b.vec3(&skin.iter().map(|&p| to_m(p)).collect::<Vec<_>>(), true);
    let nrm = b.vec3(&normals, false);
    let uv = b.vec2(&model.surface.uvs);
    let idx = b.indices(&model.surface.triangles);
    let mut skin_pbr = json!({
        "baseColorFactor": SKIN, "metallicFactor": 0.0, "roughnessFactor": SKIN_ROUGHNESS
    });
    let skin_view = skin_texture_png.map(|png| b.push(png, None));
    if skin_view.is_some() {
        skin_pbr["baseColorFactor"] = json!([1.0, 1.0, 1.0, 1.0]);
        skin_pbr["baseColorTexture"] = json!({"index": 0, "texCoord": 0});
    }
    materials.push(json!({"name": "skin", "pbrMetallicRoughness": skin_pbr, "doubleSided": true}));
    meshes.push(json!({"name": FACE_NODE, "primitives": [{
        "attributes": {"POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv}, "indices": idx, "material": 0
    }]}));
    nodes.push(json!({"name": FACE_NODE, "mesh": 0}));
    // The rigid parts; the lower teeth and the head shell's jaw line follow the jaw, and the
    // shell's edge is on the face's.
    let motion = model.jaw.motion(jaw);
    for part in &model.rigid.meshes {
        let (positions, normals) = part.posed(&motion, state);
        let pos = b.vec3(
            &positions.iter().map(|&p| to_m(p)).collect::<Vec<_>>(),
            true,
        );
        let nrm = b.vec3(&normals, false);
        let idx = b.indices(&part.triangles);
        let roughness = if part.is_skin() { SKIN_ROUGHNESS } else { 0.6 };
        materials.push(json!({
            "name": part.name,
            "pbrMetallicRoughness": {"baseColorFactor": part.color, "metallicFactor": 0.0, "roughnessFactor": roughness}
        }));
        let material = materials.len() - 1;
        meshes.push(json!({"name": part.name, "primitives": [{
            "attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx, "material": material
        }]}));
        nodes.push(json!({"name": part.name, "mesh": meshes.len() - 1}));
    }
    let landmarks: Vec<[f32; 3]> = model
        .landmark_positions(state)
        .into_iter()
        .map(to_m)
        .collect();
    let pos = b.vec3(&landmarks, true);
    meshes.push(json!({"name": LANDMARKS_NODE, "primitives": [{
        "attributes": {"POSITION": pos}, "mode": 0
    }]}));
    nodes.push(json!({"name": LANDMARKS_NODE, "mesh": meshes.len() - 1}));
    while !b.bin.len().is_multiple_of(4) {
        b.bin.push(0);
    }
    let mut root = json!({
        "asset": {"version": "2.0", "generator": concat!("myoface-tissue ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"name": "myoface", "nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "buffers": [{"byteLength": b.bin.len()}],
        "bufferViews": b.views,
        "accessors": b.accessors,
    });
    if let Some(view) = skin_view {
        root["images"] = json!([{"name": "skin", "bufferView": view, "mimeType": "image/png"}]);
        // Trilinear filtering, and no wrap: the UVs stay within the image.
        root["samplers"] =
            json!([{"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071}]);
        root["textures"] = json!([{"name": "skin", "source": 0, "sampler": 0}]);
    }
    let json_bytes = serde_json::to_vec(&root).map_err(|e| TissueError::Export {
        path: "<memory>".into(),
        detail: e.to_string(),
    })?;
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: std::borrow::Cow::Owned(json_bytes),
        bin: Some(std::borrow::Cow::Owned(b.bin)),
    };
    glb.to_vec().map_err(|e| TissueError::Export {
        path: "<memory>".into(),
        detail: e.to_string(),
    })
}

/// Writes the `.glb` ([`to_glb`]) to `path` through a temporary file, so an existing file is
/// never left half-written.
pub fn write_glb(
    model: &FaceModel,
    state: &[[f32; 4]],
    jaw: JawPose,
    skin_texture_png: Option<&[u8]>,
    path: &Path,
) -> Result<()> {
    let bytes = to_glb(model, state, jaw, skin_texture_png)?;
    myoface_files::write_replacing(path, &bytes).map_err(|e| TissueError::Export {
        path: path.to_owned(),
        detail: e.to_string(),
    })
}
