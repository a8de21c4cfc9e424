//! The GPU: one `wgpu` device shared by simulation and rendering, and the tissue kernel on it.
//!
//! The simulation state lives in two storage buffers that the kernel ping-pongs between; a
//! renderer can draw straight from [`GpuSim::current_state_buffer`]. Nothing is read back per
//! step: only the equilibrium solve reads one `u32` (the residual) every
//! [`crate::sim::CHECK_EVERY`] iterations. In the relaxation a third dispatch after each step
//! (`power_sum`, one workgroup) adds up the nodes' power, whose sign the next step reads to
//! decide whether every node starts again from rest (see [`crate::StepMode::Relax`]).
//!
//! The spring loop, the kernel's hottest, reads its spring records and its neighbours' positions
//! from textures rather than storage buffers: the positions are copied into a texture before
//! each step. On a CPU driver a storage-buffer load at an index that differs per invocation goes
//! lane by lane (lavapipe 22.3 tests each lane's bit of the execution mask and the buffer's
//! bounds, then loads one 32-bit word), while a texel fetch is a straight gather of whole
//! texels. Measured on lavapipe against the same kernel reading storage buffers, alternately in
//! one process with bit-identical results: 1.12 to 1.26, 1.09 to 1.40 and 1.13 to 1.22 times as
//! fast at subdivision levels 1, 2 and 3 (each run's median over 30 to 40 alternating batches
//! of 20 relaxation steps; 4 or 5 runs). The other loops' loads gained nothing measurable as
//! textures, so they stay storage buffers.
//!
//! Where lavapipe spends the step: in a `perf` profile of relaxation steps at level 1
//! (2026-12-20), 84% of the samples fall in the shader code and 21.5% on one instruction, the
//! first word of the node step's load of a prism corner's terms (`element_terms`, 2 MB at
//! level 1, scattered over the prisms of the node); the CPU twin stalls on the same load (18.8%
//! of its samples). None of these made the kernel measurably faster at level 1 (bit-identical
//! or equivalent results, measured alternately in one process): the terms written as a storage
//! texture and read as a texture (0.91 to 1.03 times the speed at levels 1 to 3); the terms
//! written in the nodes' order, each corner to its place in its node's element list, so that a
//! node reads its terms side by side (1.00 to 1.05); the stiffness half of the terms left
//! unwritten in the dynamics (0.98 to 1.08); the vertices renumbered by place (Morton order) so
//! that consecutive nodes share prisms (0.94 to 1.05 at level 1, 1.09 to 1.10 at level 2; the
//! CPU twin 0.97 to 1.11 and 1.20 to 1.42).

use std::sync::Arc;
use std::time::Duration;

use wgpu::util::DeviceExt;

use crate::error::{Result, TissueError};
use crate::layout::{MuscleRecord, StepUniforms};
use crate::model::{BONE, FaceModel};
use crate::muscles::Activations;
use crate::sim::{Simulator, StepMode};

/// How long a wait on the GPU may take before it is an error.
pub const GPU_TIMEOUT: Duration = Duration::from_secs(120);

/// Storage buffers the tissue kernel binds at once; the adapter must allow this many.
pub const STORAGE_BUFFERS_NEEDED: u32 = 10;

/// The shared GPU device and queue.
#[derive(Clone, Debug)]
pub struct GpuContext {
    /// The device.
    pub device: Arc<wgpu::Device>,
    /// Its queue.
    pub queue: Arc<wgpu::Queue>,
    /// What the adapter is.
    pub adapter_info: wgpu::AdapterInfo,
}

impl GpuContext {
    /// The adapter from `WGPU_BACKEND` / `WGPU_ADAPTER_NAME`, or the system's default
    /// (`WGPU_POWER_PREF` is heeded). `WGPU_ADAPTER_NAME` picks the first adapter whose name
    /// holds it, ignoring case, as `wgpu::util::initialize_adapter_from_env` does; a name that
    /// no adapter has is an error that lists the adapters there are (that wgpu function panics),
    /// and an empty one counts as unset.
    pub fn new() -> Result<Self> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        // Empty counts as unset, as MYOFACE_ASSETS does (wgpu would take the first adapter).
        let wanted = std::env::var("WGPU_ADAPTER_NAME")
            .ok()
            .filter(|n| !n.is_empty());
        let adapter = match wanted {
            Some(name) => {
                let adapters =
                    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
                let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
                let key = name.to_lowercase();
                adapters
                    .into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&key))
                    .ok_or_else(|| {
                        TissueError::Gpu(format!(
                            "WGPU_ADAPTER_NAME is {name:?}, and no adapter's name holds it; the \
                             adapters here are {}; unset it for the default adapter",
                            if names.is_empty() {
                                "none".to_string()
                            } else {
                                names.join(", ")
                            }
                        ))
                    })?
            }
            None => pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::from_env().unwrap_or_default(),
                ..Default::default()
            }))
            .map_err(|e| no_adapter(&e.to_string()))?,
        };
        Self::from_adapter(adapter)
    }

    /// The fallback (CPU) adapter, e.g. Mesa lavapipe: what tests use, so that their numbers
    /// and images do not depend on the machine's GPU.
    pub fn new_fallback() -> Result<Self> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            force_fallback_adapter: true,
            ..Default::default()
        }))
        .map_err(|e| no_adapter(&e.to_string()))?;
        Self::from_adapter(adapter)
    }

    fn from_adapter(adapter: wgpu::Adapter) -> Result<Self> {
        let info = adapter.get_info();
        let have = adapter.limits();
        if have.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS_NEEDED {
            return Err(TissueError::Gpu(format!(
                "adapter {} allows {} storage buffers per shader stage; the tissue kernel needs {}",
                info.name, have.max_storage_buffers_per_shader_stage, STORAGE_BUFFERS_NEEDED
            )));
        }
        let limits = wgpu::Limits {
            max_storage_buffers_per_shader_stage: STORAGE_BUFFERS_NEEDED,
            max_storage_buffer_binding_size: have.max_storage_buffer_binding_size,
            max_buffer_size: have.max_buffer_size,
            ..wgpu::Limits::default().using_resolution(have.clone())
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("myoface"),
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| TissueError::Gpu(format!("could not open a device on {}: {e}", info.name)))?;
        tracing::info!(adapter = %info.name, backend = ?info.backend, "GPU device ready");
        Ok(Self {
            device: Arc::new(device),
            queue: Arc::new(queue),
            adapter_info: info,
        })
    }

    /// Whether the adapter is a driver that runs on the CPU (Mesa lavapipe, SwiftShader): there
    /// the tissue kernel runs at 0.14 to 0.74 times the speed of the CPU twin on the same cores
    /// (the README's benchmark figures), so a solve is faster on [`crate::cpu::CpuSim`].
    pub fn is_cpu_driver(&self) -> bool {
        self.adapter_info.device_type == wgpu::DeviceType::Cpu
    }

    /// Waits for all submitted work, at most [`GPU_TIMEOUT`].
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: Some(GPU_TIMEOUT),
            })
            .map(|_| ())
            .map_err(|e| TissueError::Gpu(format!("waiting for the GPU failed: {e}")))
    }

    /// Copies a buffer back to the CPU (for tests, export and the residual).
    pub fn read_buffer(&self, buffer: &wgpu::Buffer, size: u64) -> Result<Vec<u8>> {
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(buffer, 0, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait()?;
        rx.recv_timeout(GPU_TIMEOUT)
            .map_err(|_| TissueError::Gpu("the read-back never completed".into()))?
            .map_err(|e| TissueError::Gpu(format!("mapping the read-back failed: {e}")))?;
        let out = slice
            .get_mapped_range()
            .map_err(|e| TissueError::Gpu(format!("reading the mapped buffer failed: {e}")))?
            .to_vec();
        staging.unmap();
        Ok(out)
    }
}

fn no_adapter(detail: &str) -> TissueError {
    TissueError::Gpu(format!(
        "no GPU adapter ({detail}). On Debian install the software Vulkan driver with \
         `apt-get install mesa-vulkan-drivers libvulkan1` and run with WGPU_BACKEND=vulkan"
    ))
}

/// The WGSL source of the tissue step.
pub const TISSUE_STEP_WGSL: &str = include_str!("../../../shaders/tissue_step.wgsl");

/// The tissue simulation on the GPU.
pub struct GpuSim<'m> {
    model: &'m FaceModel,
    gpu: GpuContext,
    pipeline: wgpu::ComputePipeline,
    prism_pipeline: wgpu::ComputePipeline,
    /// The relaxation's sum of the nodes' power after each step, and its bind group.
    power_pipeline: wgpu::ComputePipeline,
    power_group: wgpu::BindGroup,
    /// Bind groups of the prism pass, reading `states[k]`.
    prism_groups: [wgpu::BindGroup; 2],
    states: [wgpu::Buffer; 2],
    /// Bind group reading `states[k]` and writing `states[1 - k]`.
    bind_groups: [wgpu::BindGroup; 2],
    current: usize,
    uniforms: wgpu::Buffer,
    pose: wgpu::Buffer,
    muscles: wgpu::Buffer,
    /// The kernel's `Stats`: the largest residual's bits (u32), then the last relaxation
    /// step's power (f32).
    stats: wgpu::Buffer,
    shift_pipeline: wgpu::ComputePipeline,
    /// The per-node offsets of a jaw change, and bind groups applying them to `states[k]`.
    shift_offsets: wgpu::Buffer,
    shift_groups: [wgpu::BindGroup; 2],
    jaw: crate::jaw::JawPose,
    /// The posed bone node positions of `jaw` (rewritten into the state on every activation).
    bone_pose: Vec<[f32; 4]>,
    /// The positions that the spring loop reads (whole rows of `states[current]`, so the last
    /// one also holds a few velocities), copied before each step.
    position_texels: wgpu::Texture,
}

/// The WGSL source of the jaw shift.
pub const TISSUE_SHIFT_WGSL: &str = include_str!("../../../shaders/tissue_shift.wgsl");

/// Texels per row of the tables that the kernel reads as textures (`TABLE_WIDTH_LOG2` in the
/// shader): a power of two, so that an index splits into column and row with a mask and a shift.
pub const TABLE_WIDTH: u32 = 1024;

/// The rows of a table of `texels` texels.
fn table_rows(texels: usize) -> u32 {
    (texels as u32).div_ceil(TABLE_WIDTH).max(1)
}

/// Bytes of a table's texel: one 16-byte record (`Rgba32Float` or `Rgba32Uint`).
const TEXEL_BYTES: usize = 16;

/// The size in bytes of a [`GpuSim`]'s state buffers for a model of `node_count` nodes: the
/// positions then the velocities, padded with zeros to whole rows of [`TABLE_WIDTH`] texels.
pub fn state_buffer_size(node_count: usize) -> u64 {
    u64::from(table_rows(2 * node_count)) * u64::from(TABLE_WIDTH) * TEXEL_BYTES as u64
}

/// `records` padded with zeros to whole table rows.
fn table_bytes(records: &[u8]) -> Vec<u8> {
    let mut data = records.to_vec();
    let rows = table_rows(records.len().div_ceil(TEXEL_BYTES)) as usize;
    data.resize(rows * TABLE_WIDTH as usize * TEXEL_BYTES, 0);
    data
}

/// A table of records as a 2D texture, [`TABLE_WIDTH`] texels a row, the last row padded with
/// zeros: the kernel fetches from it what it would otherwise load from a storage buffer at an
/// index that differs per invocation (see the shader's `texel`).
fn table_texture(
    gpu: &GpuContext,
    label: &str,
    format: wgpu::TextureFormat,
    records: &[u8],
) -> Result<wgpu::Texture> {
    let rows = table_rows(records.len().div_ceil(TEXEL_BYTES));
    let limit = gpu.device.limits().max_texture_dimension_2d;
    if rows > limit {
        return Err(TissueError::Gpu(format!(
            "the {label} table needs {rows} texture rows, more than the adapter's {limit}; \
             use a lower subdivision level"
        )));
    }
    Ok(gpu.device.create_texture_with_data(
        &gpu.queue,
        &wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width: TABLE_WIDTH,
                height: rows,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        &table_bytes(records),
    ))
}

/// Records the copy of the start of a buffer, laid out as a table, into a table texture.
fn copy_to_table(enc: &mut wgpu::CommandEncoder, buffer: &wgpu::Buffer, texture: &wgpu::Texture) {
    enc.copy_buffer_to_texture(
        wgpu::TexelCopyBufferInfo {
            buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(TABLE_WIDTH * TEXEL_BYTES as u32),
                rows_per_image: None,
            },
        },
        texture.as_image_copy(),
        texture.size(),
    );
}

/// Error scopes around the building of GPU resources, for out of memory as well as validation:
/// wgpu's default for an error outside a scope is a panic, and a large buffer or texture can
/// exceed a GPU's memory. The renderer builds its resources inside them too.
#[must_use = "the scopes must be popped to learn whether the build failed"]
pub struct BuildScopes {
    // Fields drop in this order, the last pushed first: wgpu's scopes are a stack (an early
    // return between `push` and `pop` drops them).
    validation: wgpu::ErrorScopeGuard,
    out_of_memory: wgpu::ErrorScopeGuard,
}

/// Why building GPU resources failed (see [`BuildScopes`]).
#[derive(Debug)]
pub enum BuildFailure {
    /// A resource did not fit in the GPU's memory.
    OutOfMemory(wgpu::Error),
    /// A resource or pipeline was invalid.
    Invalid(wgpu::Error),
}

impl BuildScopes {
    /// Starts catching the errors of `device` on this thread.
    pub fn push(device: &wgpu::Device) -> Self {
        let out_of_memory = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
        Self {
            validation,
            out_of_memory,
        }
    }

    /// Stops catching and says what failed, out of memory before a validation error: a
    /// resource that did not fit is then invalid, and the validation error it causes would
    /// hide the reason.
    pub fn pop(self) -> Option<BuildFailure> {
        let invalid = pollster::block_on(self.validation.pop());
        let out_of_memory = pollster::block_on(self.out_of_memory.pop());
        out_of_memory
            .map(BuildFailure::OutOfMemory)
            .or(invalid.map(BuildFailure::Invalid))
    }
}

fn storage(
    gpu: &GpuContext,
    label: &str,
    contents: &[u8],
    extra: wgpu::BufferUsages,
) -> wgpu::Buffer {
    upload(gpu, label, contents, wgpu::BufferUsages::STORAGE | extra)
}

/// A buffer holding `contents`, written through the queue. Not `create_buffer_init`, which maps
/// the buffer at creation and panics when that fails, as it does when the buffer did not fit in
/// the GPU's memory: this way the failure reaches the caller's error scope.
fn upload(
    gpu: &GpuContext,
    label: &str,
    contents: &[u8],
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    // wgpu rejects empty bindings, and writes whole 4-byte words: at least 16 bytes, padded.
    let mut data = contents.to_vec();
    data.resize(data.len().max(16).next_multiple_of(4), 0);
    let buffer = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: data.len() as u64,
        usage: usage | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    gpu.queue.write_buffer(&buffer, 0, &data);
    buffer
}

impl<'m> GpuSim<'m> {
    /// Uploads the model; the state starts at rest with neutral activations.
    pub fn new(gpu: &GpuContext, model: &'m FaceModel) -> Result<Self> {
        let device = &gpu.device;
        let copy = wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC;
        let rest = model.rest_state();
        // Whole texture rows, so that the positions copy into `position_texels` as they are.
        let state_bytes = table_bytes(bytemuck::cast_slice(&rest));
        debug_assert_eq!(
            state_bytes.len() as u64,
            state_buffer_size(model.node_count())
        );
        let limit = device.limits().max_storage_buffer_binding_size as usize;
        if state_bytes.len() > limit {
            return Err(TissueError::Gpu(format!(
                "the state needs {} bytes, more than the adapter's {} byte storage binding limit; \
                 use a lower subdivision level",
                state_bytes.len(),
                limit
            )));
        }
        // The buffers of level 3 are large for a small GPU.
        let scopes = BuildScopes::push(device);
        let states = [
            storage(
                gpu,
                "state 0",
                &state_bytes,
                copy | wgpu::BufferUsages::VERTEX,
            ),
            storage(
                gpu,
                "state 1",
                &state_bytes,
                copy | wgpu::BufferUsages::VERTEX,
            ),
        ];
        // The positions' rows of the state (the spring loop reads no velocities).
        let position_rows = table_rows(model.node_count()) as usize;
        let position_texels = table_texture(
            gpu,
            "positions",
            wgpu::TextureFormat::Rgba32Float,
            &state_bytes[..position_rows * TABLE_WIDTH as usize * TEXEL_BYTES],
        )?;
        let spring_texels = table_texture(
            gpu,
            "springs",
            wgpu::TextureFormat::Rgba32Uint,
            bytemuck::cast_slice(&model.springs),
        )?;
        let position_view = position_texels.create_view(&Default::default());
        let spring_view = spring_texels.create_view(&Default::default());
        let a = Activations::neutral();
        let (posed, normals) = model.pose(a.jaw());
        let mut pose_data = posed;
        pose_data.extend(normals);
        let pose = storage(gpu, "pose", bytemuck::cast_slice(&pose_data), copy);
        let nodes = storage(gpu, "nodes", bytemuck::cast_slice(&model.nodes), copy);
        let element_refs = storage(
            gpu,
            "element refs",
            bytemuck::cast_slice(&model.element_refs),
            copy,
        );
        let prisms = storage(gpu, "prisms", bytemuck::cast_slice(&model.prisms), copy);
        let muscle_refs = storage(
            gpu,
            "muscle refs",
            bytemuck::cast_slice(&model.muscle_refs),
            copy,
        );
        let muscles = storage(
            gpu,
            "muscles",
            bytemuck::cast_slice(&model.muscle_records(&a)),
            copy,
        );
        let stats = storage(gpu, "stats", &[0u8; 16], copy);
        let node_power = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("node power"),
            size: (model.node_count().max(4) * 4) as u64,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        let uniforms = upload(
            gpu,
            "step uniforms",
            bytemuck::bytes_of(&StepMode::Dynamics.uniforms(model)),
            wgpu::BufferUsages::UNIFORM,
        );
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("tissue_step.wgsl"),
            source: wgpu::ShaderSource::Wgsl(TISSUE_STEP_WGSL.into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("tissue step"),
            layout: None,
            module: &module,
            entry_point: Some("step"),
            compilation_options: Default::default(),
            cache: None,
        });
        let shift_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("tissue_shift.wgsl"),
            source: wgpu::ShaderSource::Wgsl(TISSUE_SHIFT_WGSL.into()),
        });
        let shift_pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("tissue shift"),
            layout: None,
            module: &shift_module,
            entry_point: Some("shift"),
            compilation_options: Default::default(),
            cache: None,
        });
        let shift_offsets = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("jaw shift"),
            size: (model.node_count() * 16) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let shift_groups = [0, 1].map(|k| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("tissue shift"),
                layout: &shift_pipeline.get_bind_group_layout(0),
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: shift_offsets.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: states[k].as_entire_binding(),
                    },
                ],
            })
        });
        let bone_pose = pose_data[model.node(BONE, 0)..model.node_count()].to_vec();
        let prism_pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("tissue prism terms"),
            layout: None,
            module: &module,
            entry_point: Some("prism_terms"),
            compilation_options: Default::default(),
            cache: None,
        });
        let power_pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("tissue power sum"),
            layout: None,
            module: &module,
            entry_point: Some("power_sum"),
            compilation_options: Default::default(),
            cache: None,
        });
        let element_terms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("element terms"),
            size: (model.prisms.len().max(1) * 6 * 32) as u64,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        // Each pipeline's layout holds just the bindings its entry point uses.
        let make = |pipeline: &wgpu::ComputePipeline, entries: &[(u32, wgpu::BindingResource)]| {
            let entries: Vec<wgpu::BindGroupEntry> = entries
                .iter()
                .map(|(binding, resource)| wgpu::BindGroupEntry {
                    binding: *binding,
                    resource: resource.clone(),
                })
                .collect();
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("tissue step"),
                layout: &pipeline.get_bind_group_layout(0),
                entries: &entries,
            })
        };
        // Bind groups reading `states[k]` and writing `states[1 - k]`. The uniforms are
        // rewritten by every run, before its dispatches.
        let step_group = |k: usize| {
            make(
                &pipeline,
                &[
                    (0, uniforms.as_entire_binding()),
                    (1, states[k].as_entire_binding()),
                    (2, states[1 - k].as_entire_binding()),
                    (3, pose.as_entire_binding()),
                    (4, nodes.as_entire_binding()),
                    (6, element_refs.as_entire_binding()),
                    (8, muscle_refs.as_entire_binding()),
                    (9, muscles.as_entire_binding()),
                    (10, stats.as_entire_binding()),
                    (11, element_terms.as_entire_binding()),
                    (12, wgpu::BindingResource::TextureView(&position_view)),
                    (13, wgpu::BindingResource::TextureView(&spring_view)),
                    (14, node_power.as_entire_binding()),
                ],
            )
        };
        let prism_group = |k: usize| {
            make(
                &prism_pipeline,
                &[
                    (0, uniforms.as_entire_binding()),
                    (1, states[k].as_entire_binding()),
                    (3, pose.as_entire_binding()),
                    (7, prisms.as_entire_binding()),
                    (11, element_terms.as_entire_binding()),
                ],
            )
        };
        let power_group = make(
            &power_pipeline,
            &[
                (0, uniforms.as_entire_binding()),
                (10, stats.as_entire_binding()),
                (14, node_power.as_entire_binding()),
            ],
        );
        let bind_groups = [step_group(0), step_group(1)];
        let prism_groups = [prism_group(0), prism_group(1)];
        match scopes.pop() {
            Some(BuildFailure::OutOfMemory(err)) => {
                return Err(TissueError::Gpu(format!(
                    "the tissue kernel for {} nodes ran out of GPU memory ({err}); a lower \
                     subdivision level needs less",
                    model.node_count()
                )));
            }
            Some(BuildFailure::Invalid(err)) => {
                return Err(TissueError::Gpu(format!(
                    "creating the tissue kernel failed: {err}"
                )));
            }
            None => {}
        }
        Ok(Self {
            model,
            gpu: gpu.clone(),
            pipeline,
            prism_pipeline,
            power_pipeline,
            power_group,
            prism_groups,
            states,
            bind_groups,
            current: 0,
            uniforms,
            pose,
            muscles,
            stats,
            shift_pipeline,
            shift_offsets,
            shift_groups,
            jaw: a.jaw(),
            bone_pose,
            position_texels,
        })
    }

    /// The storage buffer holding the current positions (`vec4<f32>` per node, nodes in
    /// [`FaceModel`] order) then velocities, padded to [`state_buffer_size`]: a renderer draws
    /// from it directly.
    pub fn current_state_buffer(&self) -> &wgpu::Buffer {
        &self.states[self.current]
    }

    /// The shared GPU context.
    pub fn context(&self) -> &GpuContext {
        &self.gpu
    }

    /// A new state has no last step: its power is 0, so the next relaxation step keeps the
    /// velocities (as the CPU twin's `last_power`).
    fn forget_power(&self) {
        self.gpu
            .queue
            .write_buffer(&self.stats, 4, bytemuck::bytes_of(&0.0f32));
    }
}

impl Simulator for GpuSim<'_> {
    fn model(&self) -> &FaceModel {
        self.model
    }

    fn set_activations(&mut self, activations: &Activations) -> Result<()> {
        let m = self.model;
        let n = m.node_count();
        let q = &self.gpu.queue;
        if activations.jaw() != self.jaw {
            let shift = m.jaw_shift(self.jaw, activations.jaw());
            q.write_buffer(&self.shift_offsets, 0, bytemuck::cast_slice(&shift));
            let mut enc = self.gpu.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.shift_pipeline);
                pass.set_bind_group(0, &self.shift_groups[self.current], &[]);
                pass.dispatch_workgroups((n as u32).div_ceil(64), 1, 1);
            }
            q.submit([enc.finish()]);
            self.jaw = activations.jaw();
            let (rest, normals) = m.pose(self.jaw);
            q.write_buffer(&self.pose, 0, bytemuck::cast_slice(&rest));
            q.write_buffer(&self.pose, (n * 16) as u64, bytemuck::cast_slice(&normals));
            self.bone_pose = rest[m.node(BONE, 0)..n].to_vec();
        }
        // The bone nodes are where the jaw puts them, whatever state was set.
        q.write_buffer(
            &self.states[self.current],
            (m.node(BONE, 0) * 16) as u64,
            bytemuck::cast_slice(&self.bone_pose),
        );
        let records: Vec<MuscleRecord> = m.muscle_records(activations);
        q.write_buffer(&self.muscles, 0, bytemuck::cast_slice(&records));
        Ok(())
    }

    fn run(&mut self, steps: u32, mode: StepMode) -> Result<f32> {
        if steps == 0 {
            return Ok(0.0);
        }
        let u: StepUniforms = mode.uniforms(self.model);
        self.gpu
            .queue
            .write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&u));
        let groups = (self.model.node_count() as u32).div_ceil(64);
        let prism_groups = (self.model.prisms.len() as u32).div_ceil(64);
        let relax = mode == StepMode::Relax;
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        let dispatch = |enc: &mut wgpu::CommandEncoder, count: u32, current: &mut usize| {
            for _ in 0..count {
                copy_to_table(enc, &self.states[*current], &self.position_texels);
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("tissue step"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&self.prism_pipeline);
                pass.set_bind_group(0, &self.prism_groups[*current], &[]);
                pass.dispatch_workgroups(prism_groups, 1, 1);
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &self.bind_groups[*current], &[]);
                pass.dispatch_workgroups(groups, 1, 1);
                if relax {
                    pass.set_pipeline(&self.power_pipeline);
                    pass.set_bind_group(0, &self.power_group, &[]);
                    pass.dispatch_workgroups(1, 1, 1);
                }
                *current = 1 - *current;
            }
        };
        let mut current = self.current;
        dispatch(&mut enc, steps - 1, &mut current);
        // The residual only: the power of the last step is the next step's.
        enc.clear_buffer(&self.stats, 0, Some(4));
        dispatch(&mut enc, 1, &mut current);
        self.gpu.queue.submit([enc.finish()]);
        self.current = current;
        let bits = self.gpu.read_buffer(&self.stats, 16)?;
        Ok(f32::from_bits(u32::from_le_bytes([
            bits[0], bits[1], bits[2], bits[3],
        ])))
    }

    fn state(&mut self) -> Result<Vec<[f32; 4]>> {
        let size = (self.model.node_count() * 2 * 16) as u64;
        let bytes = self.gpu.read_buffer(&self.states[self.current], size)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }

    fn set_state(&mut self, state: &[[f32; 4]]) -> Result<()> {
        crate::sim::check_state_len(self.model, state)?;
        self.gpu
            .queue
            .write_buffer(&self.states[self.current], 0, bytemuck::cast_slice(state));
        self.forget_power();
        Ok(())
    }

    fn jaw(&self) -> Option<crate::jaw::JawPose> {
        Some(self.jaw)
    }

    fn last_power(&mut self) -> Result<f32> {
        let bytes = self.gpu.read_buffer(&self.stats, 8)?;
        Ok(f32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]))
    }

    fn zero_velocities(&mut self) -> Result<()> {
        let n = self.model.node_count() as u64;
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.states[self.current], n * 16, Some(n * 16));
        self.gpu.queue.submit([enc.finish()]);
        self.forget_power();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shader_splits_table_indices_at_table_width() {
        let line = TISSUE_STEP_WGSL
            .lines()
            .find(|l| l.starts_with("const TABLE_WIDTH_LOG2"))
            .expect("the shader declares TABLE_WIDTH_LOG2");
        let log2: u32 = line
            .trim_start_matches("const TABLE_WIDTH_LOG2: u32 = ")
            .trim_end_matches("u;")
            .parse()
            .expect("TABLE_WIDTH_LOG2 is a u32 literal");
        assert_eq!(1 << log2, TABLE_WIDTH);
    }

    #[test]
    fn tables_are_padded_to_whole_rows() {
        let records = vec![7u8; TEXEL_BYTES * (TABLE_WIDTH as usize + 3)];
        let padded = table_bytes(&records);
        assert_eq!(padded.len(), TEXEL_BYTES * 2 * TABLE_WIDTH as usize);
        assert_eq!(&padded[..records.len()], &records[..]);
        assert!(padded[records.len()..].iter().all(|&b| b == 0));
        assert_eq!(table_bytes(&[]).len(), TEXEL_BYTES * TABLE_WIDTH as usize);
    }
}
