//! The canonical face mesh of MediaPipe, decoded from
//! `geometry_pipeline_metadata_landmarks.binarypb` inside the model bundle.
//!
//! Vertex `i` of the mesh is landmark `i` of the face landmark detector. Coordinates are stored in
//! centimetres in the file and converted to millimetres here: +x is the subject's left, +y up,
//! +z out of the face.

use crate::error::{Result, TissueError};

/// Number of vertices of the canonical mesh (the 468 non-iris landmarks).
pub const CANONICAL_VERTICES: usize = 468;
/// Number of triangles of the canonical mesh.
pub const CANONICAL_TRIANGLES: usize = 898;

#[derive(Clone, PartialEq, prost::Message)]
struct GeometryPipelineMetadata {
    #[prost(message, optional, tag = "1")]
    canonical_mesh: Option<Mesh3d>,
    #[prost(message, repeated, tag = "2")]
    procrustes_landmark_basis: Vec<WeightedLandmarkRef>,
}

#[derive(Clone, PartialEq, prost::Message)]
struct Mesh3d {
    /// 0: VERTEX_PT, five floats a vertex (x, y, z, u, v).
    #[prost(int32, tag = "1")]
    vertex_type: i32,
    /// 0: TRIANGLE.
    #[prost(int32, tag = "2")]
    primitive_type: i32,
    #[prost(float, repeated, packed = "false", tag = "3")]
    vertex_buffer: Vec<f32>,
    #[prost(uint32, repeated, packed = "false", tag = "4")]
    index_buffer: Vec<u32>,
}

#[derive(Clone, PartialEq, prost::Message)]
struct WeightedLandmarkRef {
    #[prost(uint32, tag = "1")]
    landmark_id: u32,
    #[prost(float, tag = "2")]
    weight: f32,
}

/// The canonical face mesh in millimetres.
#[derive(Clone, Debug)]
pub struct CanonicalMesh {
    /// Vertex positions, mm.
    pub positions: Vec<[f32; 3]>,
    /// Texture coordinates in [0, 1].
    pub uvs: Vec<[f32; 2]>,
    /// Triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// The landmarks and weights for Procrustes pose fitting.
    pub procrustes_weights: Vec<(u32, f32)>,
}

impl CanonicalMesh {
    /// Reads the mesh from the bundle.
    pub fn from_bundle(bundle: &crate::assets::ModelBundle) -> Result<Self> {
        Self::from_binarypb(&bundle.member(crate::assets::GEOMETRY_MEMBER)?)
    }

    /// Decodes and checks the protobuf bytes of the geometry metadata.
    pub fn from_binarypb(bytes: &[u8]) -> Result<Self> {
        use prost::Message;
        let bad = |s: String| TissueError::MeshMalformed(s);
        let meta = GeometryPipelineMetadata::decode(bytes)
            .map_err(|e| bad(format!("protobuf decode failed: {e}")))?;
        let mesh = meta
            .canonical_mesh
            .ok_or_else(|| bad("no canonical_mesh field".into()))?;
        if mesh.vertex_type != 0 || mesh.primitive_type != 0 {
            return Err(bad(format!(
                "vertex type {} / primitive type {}, expected 0 / 0 (VERTEX_PT triangles)",
                mesh.vertex_type, mesh.primitive_type
            )));
        }
        if mesh.vertex_buffer.len() != CANONICAL_VERTICES * 5 {
            return Err(bad(format!(
                "{} vertex floats, expected {}",
                mesh.vertex_buffer.len(),
                CANONICAL_VERTICES * 5
            )));
        }
        if mesh.index_buffer.len() != CANONICAL_TRIANGLES * 3 {
            return Err(bad(format!(
                "{} indices, expected {}",
                mesh.index_buffer.len(),
                CANONICAL_TRIANGLES * 3
            )));
        }
        if let Some(v) = mesh.vertex_buffer.iter().find(|v| !v.is_finite()) {
            return Err(bad(format!("non-finite vertex value {v}")));
        }
        if let Some(i) = mesh
            .index_buffer
            .iter()
            .find(|&&i| i as usize >= CANONICAL_VERTICES)
        {
            return Err(bad(format!("index {i} out of range")));
        }
        let positions = mesh
            .vertex_buffer
            .chunks_exact(5)
            .map(|v| [v[0] * 10.0, v[1] * 10.0, v[2] * 10.0])
            .collect();
        let uvs = mesh
            .vertex_buffer
            .chunks_exact(5)
            .map(|v| [v[3], v[4]])
            .collect();
        let triangles = mesh
            .index_buffer
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        let procrustes_weights = meta
            .procrustes_landmark_basis
            .iter()
            .map(|w| (w.landmark_id, w.weight))
            .collect();
        Ok(Self {
            positions,
            uvs,
            triangles,
            procrustes_weights,
        })
    }
}
