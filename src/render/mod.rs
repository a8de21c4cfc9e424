//! The face renderer: a wgpu raster pipeline that draws the tissue's GPU state buffer directly
//! (no read-back per frame), with the rigid head shell, neck, eyes, teeth and mouth cavity.
//!
//! ```no_run
//! use myoface::render::{HeadPose, RenderOptions, Renderer};
//! use myoface::tissue::{gpu::GpuSim, solve_equilibrium};
//! use myoface::{Activations, FaceModel, GpuContext, TissueParams};
//! let gpu = GpuContext::new()?;
//! let model = FaceModel::load_default(&TissueParams::default())?;
//! let mut sim = GpuSim::new(&gpu, &model)?;
//! let joy = myoface::expressions::Expression::Joy.weights().activations(0.8)?;
//! solve_equilibrium(&mut sim, &joy)?;
//! let mut renderer = Renderer::new(&gpu, &model, &RenderOptions::default())?;
//! renderer.render_sim(&sim, HeadPose::default())?.save("joy.png").unwrap();
//! # Ok::<(), myoface::Error>(())
//! ```
//!
//! Conventions: model space is the face model's (mm; +x the subject's left, +y up, +z out of the
//! face). The head turns about [`HEAD_PIVOT`]; the neck turns by half the head's rotation
//! about the same point (the cervical spine shares the turn).

pub mod normals;
pub mod skin_texture;

use glam::{Mat4, Quat, Vec3};
use wgpu::util::DeviceExt;

use crate::error::{Error, Result};
use myoface_tissue::gpu::{BuildFailure, BuildScopes, GpuContext, GpuSim};
use myoface_tissue::jaw::{JawPose, blend, blend_normal};
use myoface_tissue::rigid::RigidMesh;
use myoface_tissue::{FaceModel, Simulator};

/// The WGSL source of the raster pipeline.
pub const RENDER_MESH_WGSL: &str = include_str!("../../shaders/render_mesh.wgsl");

/// The point the head turns about, model space (mm): roughly the atlanto-occipital joint,
/// behind and below the ears.
pub const HEAD_PIVOT: Vec3 = Vec3::new(0.0, -40.0, -55.0);

/// Colour target format: sRGB, so the shader works in linear RGB.
const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Side of the procedural skin texture, texels (the renderer's and the `.glb`'s).
pub const SKIN_TEXTURE_SIZE: u32 = 1024;

/// Head orientation, degrees, applied as yaw, then pitch, then roll (intrinsic Y-X-Z) about
/// [`HEAD_PIVOT`]. The signs are those of OpenFace's `pose_Ry`, `pose_Rx` and `pose_Rz` as
/// `myoface detect` writes them, so a pose read from a photo renders the same way (tested in
/// `tests/render_faces.rs`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HeadPose {
    /// Turn about the vertical axis; positive turns the face toward the subject's right (the
    /// viewer's left). Default 0.
    pub yaw_deg: f32,
    /// Nod; positive lowers the chin (flexion). Default 0.
    pub pitch_deg: f32,
    /// Tilt; positive brings the left ear toward the left shoulder. Default 0.
    pub roll_deg: f32,
}

impl HeadPose {
    /// The rotation in model space.
    pub fn rotation(&self) -> Quat {
        Quat::from_rotation_y(-self.yaw_deg.to_radians())
            * Quat::from_rotation_x(self.pitch_deg.to_radians())
            * Quat::from_rotation_z(-self.roll_deg.to_radians())
    }

    /// Checks that every angle is finite and within 90 degrees either way.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("yaw", self.yaw_deg),
            ("pitch", self.pitch_deg),
            ("roll", self.roll_deg),
        ] {
            if !v.is_finite() || v.abs() > 90.0 {
                return Err(Error::InvalidInput(format!(
                    "head {name} {v} degrees: expected a finite angle within 90 degrees either way"
                )));
            }
        }
        Ok(())
    }
}

/// The camera: it orbits [`Camera::target`] and looks at it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Orbit about the vertical axis, degrees; positive moves the camera toward the subject's
    /// left. Default 0 (in front of the face).
    pub yaw_deg: f32,
    /// Orbit elevation, degrees; positive looks down from above. Default 0.
    pub pitch_deg: f32,
    /// Distance from the target, mm. Default 620 (a portrait at arm's length).
    pub distance_mm: f32,
    /// Vertical field of view, degrees. Default 25.
    pub fov_y_deg: f32,
    /// The point looked at, model space (mm). Default the middle of the face, (0, 0, 0).
    pub target: [f32; 3],
}

impl Default for Camera {
    fn default() -> Self {
        Self {
            yaw_deg: 0.0,
            pitch_deg: 0.0,
            distance_mm: 620.0,
            fov_y_deg: 25.0,
            target: [0.0, 0.0, 0.0],
        }
    }
}

impl Camera {
    /// Position of the eye, model space (mm).
    pub fn eye(&self) -> Vec3 {
        let (y, p) = (self.yaw_deg.to_radians(), self.pitch_deg.to_radians());
        Vec3::from(self.target)
            + Vec3::new(y.sin() * p.cos(), p.sin(), y.cos() * p.cos()) * self.distance_mm
    }

    /// The view-projection matrix for an aspect ratio (wgpu clip space, depth 0..1).
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let near = (self.distance_mm * 0.25).max(1.0);
        let far = self.distance_mm * 4.0 + 500.0;
        // wgpu's clip space is Direct3D's: y up, depth 0..1.
        glam::camera::rh::proj::directx::perspective(self.fov_y_deg.to_radians(), aspect, near, far)
            * glam::camera::rh::view::look_at_mat4(self.eye(), Vec3::from(self.target), Vec3::Y)
    }
}

/// One light of the rig.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Direction from the subject toward the light, camera-independent model space (need not
    /// be unit length).
    pub direction: [f32; 3],
    /// Linear RGB intensity.
    pub color: [f32; 3],
}

/// A neutral three-point rig: a warm key high on the subject's right, a cool weaker fill on the
/// left, a rim light behind, and a sky/ground ambient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightRig {
    /// Key light. Default from (-0.5, 0.55, 0.8), intensity 0.95.
    pub key: Light,
    /// Fill light. Default from (0.7, 0.1, 0.7), intensity 0.38.
    pub fill: Light,
    /// Rim light. Default from (0.2, 0.6, -0.9), intensity 0.3.
    pub rim: Light,
    /// Ambient from above, linear RGB. Default 0.16.
    pub ambient_sky: [f32; 3],
    /// Ambient from below, linear RGB. Default 0.07.
    pub ambient_ground: [f32; 3],
}

impl Default for LightRig {
    fn default() -> Self {
        Self {
            key: Light {
                direction: [-0.5, 0.55, 0.8],
                color: [1.0, 0.96, 0.90].map(|c| c * 0.95),
            },
            fill: Light {
                direction: [0.7, 0.1, 0.7],
                color: [0.90, 0.95, 1.0].map(|c| c * 0.38),
            },
            rim: Light {
                direction: [0.2, 0.6, -0.9],
                color: [1.0, 1.0, 1.0].map(|c| c * 0.3),
            },
            ambient_sky: [0.16, 0.16, 0.17],
            ambient_ground: [0.08, 0.07, 0.065],
        }
    }
}

/// Skin shading constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkinShading {
    /// Diffuse wrap, 0 (Lambert) to 1: how far light bleeds past the terminator. Default 0.35.
    pub wrap: f32,
    /// Specular strength, 0 to 1. Default 0.18.
    pub specular: f32,
    /// Blinn-Phong exponent. Default 24.
    pub shininess: f32,
    /// Red subsurface tint in the wrapped band, 0 to 1. Default 0.6.
    pub subsurface: f32,
    /// Creases: where the skin around a vertex has lost a share `s` of its rest area, it folds,
    /// and its colour is darkened by `crease_gain * s`, at most `crease_max` (the fold's
    /// cavity, which the smooth surface itself does not show: the mesh is too coarse for the
    /// fold's own shading). Default 4. The resting face has none. With them MediaPipe read
    /// joy's smile at yaw +30 as 0.56 and 0.40, without them 0.40 and 0.26 (before joy's
    /// zygomaticus minor went from 0.6 to 1); anger's browDown fell from +0.21 to +0.06 at yaw
    /// -30, as the squeezed lids darken too.
    pub crease_gain: f32,
    /// Most darkening of a crease, 0 to 1. Default 0.5.
    pub crease_max: f32,
}

impl Default for SkinShading {
    fn default() -> Self {
        Self {
            wrap: 0.35,
            specular: 0.18,
            shininess: 24.0,
            subsurface: 0.6,
            crease_gain: 4.0,
            crease_max: 0.5,
        }
    }
}

/// Everything that decides the picture, apart from the face state and head pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Image width, pixels. Default 512.
    pub width: u32,
    /// Image height, pixels. Default 512.
    pub height: u32,
    /// MSAA samples: 1 or 4. Default 4.
    pub msaa_samples: u32,
    /// The camera.
    pub camera: Camera,
    /// The lights.
    pub lights: LightRig,
    /// Skin shading.
    pub skin: SkinShading,
    /// Background colour, sRGB 0..1. Default a mid grey (0.55, 0.56, 0.58).
    pub background: [f32; 3],
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            width: 512,
            height: 512,
            msaa_samples: 4,
            camera: Camera::default(),
            lights: LightRig::default(),
            skin: SkinShading::default(),
            background: [0.55, 0.56, 0.58],
        }
    }
}

impl RenderOptions {
    /// Checks every value; an error names the option.
    pub fn validate(&self, max_texture: u32) -> Result<()> {
        let bad = |s: String| Err(Error::InvalidInput(s));
        if self.width == 0 || self.height == 0 || self.width.max(self.height) > max_texture {
            return bad(format!(
                "resolution {}x{}: each side must be 1 to {max_texture} pixels",
                self.width, self.height
            ));
        }
        if self.msaa_samples != 1 && self.msaa_samples != 4 {
            return bad(format!(
                "MSAA samples {}: expected 1 or 4",
                self.msaa_samples
            ));
        }
        let c = &self.camera;
        if !(c.distance_mm.is_finite() && (50.0..=1e5).contains(&c.distance_mm)) {
            return bad(format!(
                "camera distance {} mm: expected 50 to 100000",
                c.distance_mm
            ));
        }
        if !(c.fov_y_deg.is_finite() && (1.0..=150.0).contains(&c.fov_y_deg)) {
            return bad(format!(
                "field of view {} degrees: expected 1 to 150",
                c.fov_y_deg
            ));
        }
        if !(c.yaw_deg.is_finite() && c.pitch_deg.is_finite() && c.pitch_deg.abs() <= 89.0) {
            return bad(format!(
                "camera yaw {} / pitch {}: expected finite, pitch within +-89",
                c.yaw_deg, c.pitch_deg
            ));
        }
        if c.target.iter().any(|v| !v.is_finite()) {
            return bad("camera target is not finite".into());
        }
        let k = &self.skin;
        if !(k.crease_gain.is_finite()
            && k.crease_gain >= 0.0
            && (0.0..=1.0).contains(&k.crease_max))
        {
            return bad(format!(
                "crease gain {} / most darkening {}: expected a gain of at least 0 and at most \
                 1 of darkening",
                k.crease_gain, k.crease_max
            ));
        }
        for (name, v) in [
            ("wrap", k.wrap),
            ("specular", k.specular),
            ("subsurface", k.subsurface),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(format!("skin {name} {v}: expected 0 to 1"));
            }
        }
        if !(k.shininess.is_finite() && k.shininess > 0.0) {
            return bad(format!(
                "skin shininess {}: expected a finite exponent above 0",
                k.shininess
            ));
        }
        let l = &self.lights;
        for (name, light) in [("key", l.key), ("fill", l.fill), ("rim", l.rim)] {
            // Its length finite too: [1e30; 3]'s overflowed, and the light silently became +z.
            let d = Vec3::from(light.direction);
            if !(d.is_finite() && d.length() > 1e-6 && d.length().is_finite()) {
                return bad(format!(
                    "{name} light direction {:?}: expected a finite, non-zero vector of finite \
                     length",
                    light.direction
                ));
            }
            if light.color.iter().any(|c| !(c.is_finite() && *c >= 0.0)) {
                return bad(format!(
                    "{name} light colour {:?}: expected finite values of at least 0",
                    light.color
                ));
            }
        }
        for (name, c) in [("sky", l.ambient_sky), ("ground", l.ambient_ground)] {
            if c.iter().any(|c| !(c.is_finite() && *c >= 0.0)) {
                return bad(format!(
                    "{name} ambient {c:?}: expected finite values of at least 0"
                ));
            }
        }
        if self.background.iter().any(|v| !(0.0..=1.0).contains(v)) {
            return bad(format!(
                "background {:?}: each channel must be in [0, 1]",
                self.background
            ));
        }
        Ok(())
    }
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct LightUniform {
    direction: [f32; 4],
    color: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct FrameUniform {
    view_proj: [[f32; 4]; 4],
    head: [[f32; 4]; 4],
    neck: [[f32; 4]; 4],
    camera_position: [f32; 4],
    key: LightUniform,
    fill: LightUniform,
    rim: LightUniform,
    ambient_sky: [f32; 4],
    ambient_ground: [f32; 4],
    skin: [f32; 4],
    crease: [f32; 4],
}

/// One vertex of the rigid parts: position (w: 0 head, 1 neck), normal (w: its share of skin,
/// [`skin_share`]), colour (w: specular where it is not skin), and the skin vertex it is drawn
/// on ([`NOT_JOINED`] for none: see [`myoface_tissue::rigid::RigidMesh::joined_to_skin`]).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct RigidVertex {
    position: [f32; 4],
    normal: [f32; 4],
    color: [f32; 4],
    skin_vertex: u32,
}

/// `RigidVertex::skin_vertex` of a vertex drawn where it is (`NOT_JOINED` in the shader).
const NOT_JOINED: u32 = u32::MAX;

/// Specular strength of a rigid part where it is not skin (the head shell's hair); 0.5 and above
/// also switches to a glossy exponent.
fn rigid_specular(name: &str) -> f32 {
    if name.starts_with("eye_") {
        0.8
    } else if name.starts_with("teeth") {
        0.3
    } else if name == "mouth_cavity" {
        0.0
    } else {
        HAIR_SPECULAR
    }
}

/// How much of a rigid part's point is skin, 0 to 1, given how much of it is hair
/// ([`hair_weight`] on the head shell, 0 elsewhere): the skin parts (the head shell and the neck)
/// but for the hair. The shader shades that share as it shades the face (the options' wrap,
/// subsurface tint and specular), so no seam shows where the shell meets the face.
fn skin_share(part: &RigidMesh, hair: f32) -> f32 {
    if part.is_skin() { 1.0 - hair } else { 0.0 }
}

/// Specular strength of the hair on the head shell.
const HAIR_SPECULAR: f32 = 0.054;

/// Linear RGB of the short hair painted on the head shell.
const HAIR_ALBEDO: [f32; 3] = [0.045, 0.032, 0.025];

fn smooth01(x: f32) -> f32 {
    skin_texture::smoothstep(0.0, 1.0, x)
}

/// How much of a head-shell point (mm) is hair: the scalp from 15 mm above the top of the face
/// mesh (landmark 10, whose forehead point lies below a real hairline) and the back of the
/// head, blended over 12 mm; the temples and the nape stay skin.
fn hair_weight(p: [f32; 3]) -> f32 {
    let top = smooth01((p[1] - 97.0) / 12.0);
    let back = smooth01((-p[2] - 45.0) / 12.0) * smooth01((p[1] + 15.0) / 12.0);
    top.max(back)
}

fn light(l: &Light) -> LightUniform {
    let d = Vec3::from(l.direction).normalize_or(Vec3::Z);
    LightUniform {
        direction: [d.x, d.y, d.z, 0.0],
        color: [l.color[0], l.color[1], l.color[2], 0.0],
    }
}

/// The head and neck model matrices for a pose.
pub fn head_matrices(head: HeadPose) -> (Mat4, Mat4) {
    let r = head.rotation();
    let about = |q: Quat| {
        Mat4::from_translation(HEAD_PIVOT)
            * Mat4::from_quat(q)
            * Mat4::from_translation(-HEAD_PIVOT)
    };
    (about(r), about(Quat::IDENTITY.slerp(r, 0.5)))
}

/// Renders the face. Built once for a model and an option set; each frame draws from a tissue
/// state buffer.
pub struct Renderer {
    gpu: GpuContext,
    options: RenderOptions,
    vertex_count: usize,
    /// The model's node count: a state buffer holds the skin alone, the positions of every
    /// node, or positions then velocities ([`Renderer::draw`]).
    node_count: usize,
    skin_pipeline: wgpu::RenderPipeline,
    rigid_pipeline: wgpu::RenderPipeline,
    normals: normals::NormalPass,
    uvs: wgpu::Buffer,
    skin_indices: wgpu::Buffer,
    skin_index_count: u32,
    rigid_vertices: wgpu::Buffer,
    rigid_indices: wgpu::Buffer,
    rigid_index_count: u32,
    /// Model-space rigid vertices at rest (before the jaw), each with how far it follows the
    /// mandible, to re-pose the lower teeth and the head shell's jaw line.
    rigid_rest: Vec<(RigidVertex, f32)>,
    rigid_jaw: Option<JawPose>,
    jaw_geometry: myoface_tissue::jaw::JawGeometry,
    frame: wgpu::Buffer,
    skin_group: wgpu::BindGroup,
    rigid_groups: normals::StateBindGroups,
    color_msaa: Option<wgpu::TextureView>,
    depth: wgpu::TextureView,
    resolved: wgpu::Texture,
    resolved_view: wgpu::TextureView,
    readback: wgpu::Buffer,
    padded_row: u32,
    /// A state buffer owned by the renderer, for states that live on the CPU.
    uploaded: Option<wgpu::Buffer>,
}

impl Renderer {
    /// Builds the pipelines and uploads the model's static meshes and the skin texture.
    pub fn new(gpu: &GpuContext, model: &FaceModel, options: &RenderOptions) -> Result<Self> {
        let device = &gpu.device;
        options.validate(device.limits().max_texture_dimension_2d)?;
        // A large image with MSAA (8192 x 8192 x 4 samples) can exceed a GPU's memory.
        let scopes = BuildScopes::push(device);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("render_mesh.wgsl"),
            source: wgpu::ShaderSource::Wgsl(RENDER_MESH_WGSL.into()),
        });
        let vc = model.vertex_count();
        let normals =
            normals::NormalPass::new(device, vc, &model.surface.triangles, &model.rest_state())?;
        let uvs = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("skin uvs"),
            contents: bytemuck::cast_slice(&model.surface.uvs),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let skin_indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("skin indices"),
            contents: bytemuck::cast_slice(&model.surface.triangles),
            usage: wgpu::BufferUsages::INDEX,
        });
        // The rigid parts, all in one buffer. Where the head shell meets the face, the vertex
        // shader draws it on the deformed skin's edge with the skin's normal, so the join
        // follows every expression and shades without a seam.
        let mut rigid_rest = Vec::new();
        let mut rigid_idx: Vec<u32> = Vec::new();
        for part in &model.rigid.meshes {
            let base = rigid_rest.len() as u32;
            let on_neck = if part.name == "neck" { 1.0 } else { 0.0 };
            let spec = rigid_specular(part.name);
            let mut skin_vertex = vec![NOT_JOINED; part.positions.len()];
            for &(v, skin) in &part.joined_to_skin {
                skin_vertex[v as usize] = skin;
            }
            for (i, (p, n)) in part.positions.iter().zip(&part.normals).enumerate() {
                let mut color = [part.color[0], part.color[1], part.color[2], spec];
                let hair = if part.name == "head" {
                    hair_weight(*p)
                } else {
                    0.0
                };
                for k in 0..3 {
                    color[k] += (HAIR_ALBEDO[k] - color[k]) * hair;
                }
                if part.name == "neck" {
                    // The jaw's shadow on the throat (there are no cast shadows), which also
                    // keeps the chin's outline visible against the neck.
                    let open = smooth01((-p[1] - 55.0) / 45.0);
                    for c in &mut color[..3] {
                        *c *= 0.45 + 0.55 * open;
                    }
                }
                rigid_rest.push((
                    RigidVertex {
                        position: [p[0], p[1], p[2], on_neck],
                        normal: [n[0], n[1], n[2], skin_share(part, hair)],
                        color,
                        skin_vertex: skin_vertex[i],
                    },
                    part.jaw_weights[i],
                ));
            }
            rigid_idx.extend(part.triangles.iter().flatten().map(|&i| i + base));
        }
        let rigid_vertices = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("rigid vertices"),
            size: (rigid_rest.len().max(1) * std::mem::size_of::<RigidVertex>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let rigid_indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("rigid indices"),
            contents: bytemuck::cast_slice(&rigid_idx),
            usage: wgpu::BufferUsages::INDEX,
        });
        let texels = skin_texture::paint(&model.surface.uvs, SKIN_TEXTURE_SIZE);
        let texture = device.create_texture_with_data(
            &gpu.queue,
            &wgpu::TextureDescriptor {
                label: Some("skin texture"),
                size: wgpu::Extent3d {
                    width: SKIN_TEXTURE_SIZE,
                    height: SKIN_TEXTURE_SIZE,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba8UnormSrgb,
                usage: wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            &texels,
        );
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("skin sampler"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let frame = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame uniforms"),
            size: std::mem::size_of::<FrameUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let vec4 = |location| wgpu::VertexAttribute {
            format: wgpu::VertexFormat::Float32x4,
            offset: 0,
            shader_location: location,
        };
        let skin_buffers = [
            Some(wgpu::VertexBufferLayout {
                array_stride: 16,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &[vec4(0)],
            }),
            Some(wgpu::VertexBufferLayout {
                array_stride: 16,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &[vec4(1)],
            }),
            Some(wgpu::VertexBufferLayout {
                array_stride: 8,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &[wgpu::VertexAttribute {
                    format: wgpu::VertexFormat::Float32x2,
                    offset: 0,
                    shader_location: 2,
                }],
            }),
        ];
        let rigid_attributes = wgpu::vertex_attr_array![
            0 => Float32x4, 1 => Float32x4, 2 => Float32x4, 3 => Uint32
        ];
        let rigid_buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<RigidVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &rigid_attributes,
        })];
        let pipeline =
            |label: &str, vs: &str, fs: &str, buffers: &[Option<wgpu::VertexBufferLayout>]| {
                device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                    label: Some(label),
                    layout: None,
                    vertex: wgpu::VertexState {
                        module: &module,
                        entry_point: Some(vs),
                        compilation_options: Default::default(),
                        buffers,
                    },
                    primitive: wgpu::PrimitiveState {
                        topology: wgpu::PrimitiveTopology::TriangleList,
                        // The skin is an open surface seen from both sides (inside the mouth).
                        cull_mode: None,
                        ..Default::default()
                    },
                    depth_stencil: Some(wgpu::DepthStencilState {
                        format: DEPTH_FORMAT,
                        depth_write_enabled: Some(true),
                        depth_compare: Some(wgpu::CompareFunction::Less),
                        stencil: Default::default(),
                        bias: Default::default(),
                    }),
                    multisample: wgpu::MultisampleState {
                        count: options.msaa_samples,
                        ..Default::default()
                    },
                    fragment: Some(wgpu::FragmentState {
                        module: &module,
                        entry_point: Some(fs),
                        compilation_options: Default::default(),
                        targets: &[Some(COLOR_FORMAT.into())],
                    }),
                    multiview_mask: None,
                    cache: None,
                })
            };
        let skin_pipeline = pipeline("skin", "vs_skin", "fs_skin", &skin_buffers);
        let rigid_pipeline = pipeline("rigid parts", "vs_rigid", "fs_rigid", &rigid_buffers);
        let texture_view = texture.create_view(&Default::default());
        let skin_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("skin"),
            layout: &skin_pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: frame.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&texture_view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&sampler),
                },
            ],
        });
        let size = wgpu::Extent3d {
            width: options.width,
            height: options.height,
            depth_or_array_layers: 1,
        };
        let target = |label, format, samples, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let color_msaa = (options.msaa_samples > 1).then(|| {
            target(
                "colour (MSAA)",
                COLOR_FORMAT,
                options.msaa_samples,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
            .create_view(&Default::default())
        });
        let depth = target(
            "depth",
            DEPTH_FORMAT,
            options.msaa_samples,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        )
        .create_view(&Default::default());
        let resolved = target(
            "colour",
            COLOR_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let resolved_view = resolved.create_view(&Default::default());
        let padded_row = (options.width * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("image read-back"),
            size: (padded_row * options.height) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        match scopes.pop() {
            Some(BuildFailure::OutOfMemory(e)) => {
                return Err(Error::Gpu(format!(
                    "building the renderer for {} x {} pixels with {}x MSAA ran out of GPU \
                     memory ({e}); a smaller image or MSAA 1 needs less",
                    options.width, options.height, options.msaa_samples
                )));
            }
            Some(BuildFailure::Invalid(e)) => {
                return Err(Error::Gpu(format!("building the renderer failed: {e}")));
            }
            None => {}
        }
        Ok(Self {
            gpu: gpu.clone(),
            options: *options,
            vertex_count: vc,
            node_count: model.node_count(),
            skin_pipeline,
            rigid_pipeline,
            normals,
            uvs,
            skin_indices,
            skin_index_count: (model.surface.triangles.len() * 3) as u32,
            rigid_vertices,
            rigid_indices,
            rigid_index_count: rigid_idx.len() as u32,
            rigid_rest,
            rigid_jaw: None,
            jaw_geometry: model.jaw,
            frame,
            skin_group,
            rigid_groups: normals::StateBindGroups::default(),
            color_msaa,
            depth,
            resolved,
            resolved_view,
            readback,
            padded_row,
            uploaded: None,
        })
    }

    /// The options the renderer was built with.
    pub fn options(&self) -> &RenderOptions {
        &self.options
    }

    /// The resolved colour texture of the last frame (for a viewer that shows it directly).
    pub fn color_view(&self) -> &wgpu::TextureView {
        &self.resolved_view
    }

    /// Projects a model-space point (mm) to pixel coordinates (x right, y down) for a head pose.
    /// It checks nothing: a pose that [`HeadPose::validate`] refuses gives NaN, as does a point
    /// at the eye, and a point behind the camera lands mirrored on the image.
    pub fn project(&self, head: HeadPose, point: [f32; 3]) -> [f32; 2] {
        let o = &self.options;
        let (m, _) = head_matrices(head);
        let clip = o.camera.view_proj(o.width as f32 / o.height as f32)
            * m
            * Vec3::from(point).extend(1.0);
        let ndc = clip.truncate() / clip.w;
        [
            (ndc.x * 0.5 + 0.5) * o.width as f32,
            (0.5 - ndc.y * 0.5) * o.height as f32,
        ]
    }

    fn pose_rigid(&mut self, jaw: JawPose) {
        if self.rigid_jaw == Some(jaw) {
            return;
        }
        let motion = self.jaw_geometry.motion(jaw);
        let posed: Vec<RigidVertex> = self
            .rigid_rest
            .iter()
            .map(|&(mut v, w)| {
                if w > 0.0 {
                    let p = blend(Vec3::from_slice(&v.position[..3]), w, &motion);
                    let n = blend_normal(Vec3::from_slice(&v.normal[..3]), w, &motion);
                    v.position = [p.x, p.y, p.z, v.position[3]];
                    v.normal = [n.x, n.y, n.z, v.normal[3]];
                }
                v
            })
            .collect();
        self.gpu
            .queue
            .write_buffer(&self.rigid_vertices, 0, bytemuck::cast_slice(&posed));
        self.rigid_jaw = Some(jaw);
    }

    fn frame_uniform(&self, head: HeadPose) -> FrameUniform {
        let o = &self.options;
        let (m_head, m_neck) = head_matrices(head);
        let eye = o.camera.eye();
        let l = &o.lights;
        FrameUniform {
            view_proj: o
                .camera
                .view_proj(o.width as f32 / o.height as f32)
                .to_cols_array_2d(),
            head: m_head.to_cols_array_2d(),
            neck: m_neck.to_cols_array_2d(),
            camera_position: [eye.x, eye.y, eye.z, 1.0],
            key: light(&l.key),
            fill: light(&l.fill),
            rim: light(&l.rim),
            ambient_sky: [l.ambient_sky[0], l.ambient_sky[1], l.ambient_sky[2], 0.0],
            ambient_ground: [
                l.ambient_ground[0],
                l.ambient_ground[1],
                l.ambient_ground[2],
                0.0,
            ],
            skin: [
                o.skin.wrap,
                o.skin.specular,
                o.skin.shininess,
                o.skin.subsurface,
            ],
            crease: [o.skin.crease_gain, o.skin.crease_max, 0.0, 0.0],
        }
    }

    /// Draws a frame from `state` (a tissue state buffer: `vec4<f32>` positions, epidermis
    /// first, with VERTEX and STORAGE usage, such as [`GpuSim::current_state_buffer`]) and
    /// submits it; the image stays on the GPU ([`Renderer::color_view`]). The buffer holds this
    /// model's skin positions alone, the positions of all its nodes, or positions then
    /// velocities, unpadded or padded as a [`GpuSim`]'s
    /// ([`myoface_tissue::gpu::state_buffer_size`]); any other size is an error.
    pub fn draw(&mut self, state: &wgpu::Buffer, jaw: JawPose, head: HeadPose) -> Result<()> {
        head.validate()?;
        jaw.validate()?;
        // Exact sizes, so that a state of another subdivision level (longer than this skin's)
        // is refused rather than drawn as a tangle.
        let (skin, nodes) = (self.vertex_count as u64 * 16, self.node_count as u64 * 16);
        let simulator = myoface_tissue::gpu::state_buffer_size(self.node_count);
        if ![skin, nodes, 2 * nodes, simulator].contains(&state.size()) {
            return Err(Error::InvalidInput(format!(
                "the state buffer holds {} bytes; this model's need {skin} (the {} skin \
                 vertices), {nodes} (the positions of its {} nodes), {} (positions then \
                 velocities) or {simulator} (a GPU simulator's, padded): is it a state of \
                 another subdivision level?",
                state.size(),
                self.vertex_count,
                self.node_count,
                2 * nodes
            )));
        }
        self.pose_rigid(jaw);
        let uniform = self.frame_uniform(head);
        let gpu = self.gpu.clone();
        gpu.queue
            .write_buffer(&self.frame, 0, bytemuck::bytes_of(&uniform));
        let scope = gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        self.normals.encode(&gpu.device, &mut encoder, state);
        // The rigid parts' group reads the skin where the head shell joins it, so there is one
        // per state buffer (the simulator swaps two).
        let (rigid_pipeline, frame, normals) =
            (&self.rigid_pipeline, &self.frame, &self.normals.normals);
        let rigid_group = self.rigid_groups.get(state, || {
            normals::buffer_bind_group(
                &gpu.device,
                "rigid parts",
                &rigid_pipeline.get_bind_group_layout(0),
                &[(0, frame), (3, state), (4, normals)],
            )
        });
        let bg = self.options.background.map(|c| srgb_to_linear(c) as f64);
        {
            let (view, resolve) = match &self.color_msaa {
                Some(msaa) => (msaa, Some(&self.resolved_view)),
                None => (&self.resolved_view, None),
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("face"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: resolve,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0],
                            g: bg[1],
                            b: bg[2],
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.rigid_pipeline);
            pass.set_bind_group(0, rigid_group, &[]);
            pass.set_vertex_buffer(0, self.rigid_vertices.slice(..));
            pass.set_index_buffer(self.rigid_indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..self.rigid_index_count, 0, 0..1);
            pass.set_pipeline(&self.skin_pipeline);
            pass.set_bind_group(0, &self.skin_group, &[]);
            pass.set_vertex_buffer(0, state.slice(..(self.vertex_count * 16) as u64));
            pass.set_vertex_buffer(1, self.normals.normals.slice(..));
            pass.set_vertex_buffer(2, self.uvs.slice(..));
            pass.set_index_buffer(self.skin_indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..self.skin_index_count, 0, 0..1);
        }
        gpu.queue.submit([encoder.finish()]);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu(format!("drawing the face failed: {e}")));
        }
        Ok(())
    }

    /// Copies the last frame back as an RGBA image.
    pub fn read_image(&self) -> Result<image::RgbaImage> {
        let o = &self.options;
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        encoder.copy_texture_to_buffer(
            self.resolved.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.padded_row),
                    rows_per_image: None,
                },
            },
            self.resolved.size(),
        );
        self.gpu.queue.submit([encoder.finish()]);
        let slice = self.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.gpu.wait()?;
        rx.recv_timeout(myoface_tissue::gpu::GPU_TIMEOUT)
            .map_err(|_| Error::Gpu("the image read-back never completed".into()))?
            .map_err(|e| Error::Gpu(format!("mapping the image failed: {e}")))?;
        let mut pixels = Vec::with_capacity((o.width * o.height * 4) as usize);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| Error::Gpu(format!("reading the mapped image failed: {e}")))?;
            for row in data.chunks(self.padded_row as usize) {
                pixels.extend_from_slice(&row[..(o.width * 4) as usize]);
            }
        }
        self.readback.unmap();
        image::RgbaImage::from_raw(o.width, o.height, pixels)
            .ok_or_else(|| Error::Gpu("the read-back image has the wrong size".into()))
    }

    /// Draws the current state of a GPU simulation and reads the image back.
    pub fn render_sim(&mut self, sim: &GpuSim<'_>, head: HeadPose) -> Result<image::RgbaImage> {
        let jaw = sim.jaw().unwrap_or_default();
        self.draw(sim.current_state_buffer(), jaw, head)?;
        self.read_image()
    }

    /// Uploads a state held on the CPU (positions then velocities, as [`Simulator::state`]
    /// returns; only the skin positions are used), draws it and reads the image back.
    pub fn render_state(
        &mut self,
        state: &[[f32; 4]],
        jaw: JawPose,
        head: HeadPose,
    ) -> Result<image::RgbaImage> {
        if state.len() != 2 * self.node_count {
            return Err(Error::InvalidInput(format!(
                "the state has {} entries, expected {} (positions then velocities of the \
                 model's {} nodes): is it a state of another subdivision level?",
                state.len(),
                2 * self.node_count,
                self.node_count
            )));
        }
        if state[..self.vertex_count]
            .iter()
            .flatten()
            .any(|v| !v.is_finite())
        {
            return Err(Error::InvalidInput(
                "the state has non-finite skin positions".into(),
            ));
        }
        let bytes: &[u8] = bytemuck::cast_slice(&state[..self.vertex_count]);
        let buffer = self.uploaded.get_or_insert_with(|| {
            self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("uploaded skin state"),
                size: bytes.len() as u64,
                usage: wgpu::BufferUsages::VERTEX
                    | wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        self.gpu.queue.write_buffer(buffer, 0, bytes);
        let buffer = buffer.clone();
        self.draw(&buffer, jaw, head)?;
        self.read_image()
    }

    /// The skin normals the GPU computed for the last frame (for tests against the CPU twin).
    pub fn read_normals(&self) -> Result<Vec<[f32; 4]>> {
        let bytes = self
            .gpu
            .read_buffer(&self.normals.normals, (self.vertex_count * 16) as u64)?;
        Ok(bytemuck::cast_slice(&bytes).to_vec())
    }
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}
