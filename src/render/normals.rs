//! Skin vertex normals of a deformed state, on the GPU (`shaders/skin_normals.wgsl`) and in its
//! CPU twin [`cpu_normals`]: each vertex sums the area-weighted normals of its triangles, in
//! the order of a CSR list, and normalises. The normal's w is the sum's length against its
//! length at rest ([`crease_reference`]): about the share of its rest area that the skin around
//! the vertex keeps, which the renderer shades as creases.

use wgpu::util::DeviceExt;

use crate::error::{Error, Result};

/// The WGSL source of the normal kernel.
pub const SKIN_NORMALS_WGSL: &str = include_str!("../../shaders/skin_normals.wgsl");

/// Invocations per workgroup of the kernel.
const WORKGROUP: u32 = 64;

/// Which triangles touch each vertex, as a CSR list.
#[derive(Clone, Debug, PartialEq)]
pub struct VertexTriangles {
    /// `start[v] .. start[v + 1]` indexes `triangles` for vertex `v`; `vertex_count + 1` entries.
    pub start: Vec<u32>,
    /// Triangle ids, grouped by vertex, ascending within a vertex.
    pub triangles: Vec<u32>,
}

impl VertexTriangles {
    /// Builds the list for `vertex_count` vertices.
    pub fn new(vertex_count: usize, triangles: &[[u32; 3]]) -> Self {
        let mut count = vec![0u32; vertex_count + 1];
        for t in triangles {
            for &v in t {
                count[v as usize + 1] += 1;
            }
        }
        for v in 0..vertex_count {
            count[v + 1] += count[v];
        }
        let start = count.clone();
        let mut fill = count;
        let mut list = vec![0u32; start[vertex_count] as usize];
        for (i, t) in triangles.iter().enumerate() {
            for &v in t {
                list[fill[v as usize] as usize] = i as u32;
                fill[v as usize] += 1;
            }
        }
        Self {
            start,
            triangles: list,
        }
    }
}

/// Each vertex's sum of the (area-weighted) normals of its triangles, in the list's order.
fn normal_sums(
    positions: &[[f32; 4]],
    triangles: &[[u32; 3]],
    adjacency: &VertexTriangles,
) -> Vec<glam::Vec3> {
    let p = |i: u32| glam::Vec3::from_slice(&positions[i as usize][..3]);
    (0..adjacency.start.len() - 1)
        .map(|v| {
            let mut sum = glam::Vec3::ZERO;
            for k in adjacency.start[v]..adjacency.start[v + 1] {
                let [a, b, c] = triangles[adjacency.triangles[k as usize] as usize];
                let a = p(a);
                sum += (p(b) - a).cross(p(c) - a);
            }
            sum
        })
        .collect()
}

/// The length of each vertex's normal sum: twice its triangles' area where they lie flat.
pub fn normal_sum_lengths(
    positions: &[[f32; 4]],
    triangles: &[[u32; 3]],
    adjacency: &VertexTriangles,
) -> Vec<f32> {
    normal_sums(positions, triangles, adjacency)
        .iter()
        .map(|s| s.length())
        .collect()
}

/// The reference the kernel measures creases against: [`normal_sum_lengths`] at the rest
/// positions, and 0 (no crease) on the vertices of an open edge (the face's outer edge, the lid
/// and lip margins), whose rings are open and whose area follows the openings, not folds.
pub fn crease_reference(
    rest: &[[f32; 4]],
    triangles: &[[u32; 3]],
    adjacency: &VertexTriangles,
) -> Vec<f32> {
    let mut lengths = normal_sum_lengths(rest, triangles, adjacency);
    for (a, b) in myoface_tissue::surface::boundary_edges(triangles) {
        for v in [a, b] {
            if let Some(l) = lengths.get_mut(v as usize) {
                *l = 0.0;
            }
        }
    }
    lengths
}

/// The CPU twin of the kernel: unit normals of the first `start.len() - 1` positions, with w
/// the normal sum's length over `rest_length` (1 where the rest length is zero).
pub fn cpu_normals(
    positions: &[[f32; 4]],
    triangles: &[[u32; 3]],
    adjacency: &VertexTriangles,
    rest_length: &[f32],
) -> Vec<[f32; 4]> {
    normal_sums(positions, triangles, adjacency)
        .iter()
        .zip(rest_length)
        .map(|(&sum, &rest)| {
            let len = sum.length();
            let n = if len > 1e-12 {
                sum / len
            } else {
                glam::Vec3::Z
            };
            let kept = if rest > 1e-12 { len / rest } else { 1.0 };
            [n.x, n.y, n.z, kept]
        })
        .collect()
}

/// The kernel with its static buffers; writes into [`NormalPass::normals`].
pub struct NormalPass {
    pipeline: wgpu::ComputePipeline,
    params: wgpu::Buffer,
    triangles: wgpu::Buffer,
    start: wgpu::Buffer,
    list: wgpu::Buffer,
    rest_length: wgpu::Buffer,
    /// One `vec4<f32>` normal per skin vertex; also a vertex buffer of the renderer.
    pub normals: wgpu::Buffer,
    vertex_count: u32,
    groups: StateBindGroups,
}

/// Bind groups of the state buffers seen last, one per buffer (a simulator ping-pongs between
/// two), so that a frame does not build one.
#[derive(Default)]
pub struct StateBindGroups {
    groups: Vec<(wgpu::Buffer, wgpu::BindGroup)>,
}

/// A bind group of whole buffers, each at its binding.
pub fn buffer_bind_group(
    device: &wgpu::Device,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    buffers: &[(u32, &wgpu::Buffer)],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = buffers
        .iter()
        .map(|&(binding, buffer)| wgpu::BindGroupEntry {
            binding,
            resource: buffer.as_entire_binding(),
        })
        .collect();
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// How many state buffers' bind groups a [`StateBindGroups`] keeps.
const CACHED_GROUPS: usize = 4;

impl StateBindGroups {
    /// The group of `state`, made by `make` the first time it is seen.
    pub fn get(
        &mut self,
        state: &wgpu::Buffer,
        make: impl FnOnce() -> wgpu::BindGroup,
    ) -> &wgpu::BindGroup {
        let index = match self.groups.iter().position(|(b, _)| b == state) {
            Some(i) => i,
            None => {
                if self.groups.len() == CACHED_GROUPS {
                    self.groups.remove(0);
                }
                self.groups.push((state.clone(), make()));
                self.groups.len() - 1
            }
        };
        &self.groups[index].1
    }
}

impl NormalPass {
    /// Uploads the skin topology and the crease reference ([`crease_reference`]) of `rest`
    /// (the skin's rest positions, at least `vertex_count` of them).
    pub fn new(
        device: &wgpu::Device,
        vertex_count: usize,
        triangles: &[[u32; 3]],
        rest: &[[f32; 4]],
    ) -> Result<Self> {
        if rest.len() < vertex_count {
            return Err(Error::InvalidInput(format!(
                "{} rest positions for {vertex_count} skin vertices",
                rest.len()
            )));
        }
        if triangles
            .iter()
            .flatten()
            .any(|&v| v as usize >= vertex_count)
        {
            return Err(Error::InvalidInput(
                "a skin triangle names a vertex beyond the vertex count".into(),
            ));
        }
        let adjacency = VertexTriangles::new(vertex_count, triangles);
        let rest_length = crease_reference(rest, triangles, &adjacency);
        let storage = |label: &str, bytes: &[u8]| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytes,
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("skin_normals.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SKIN_NORMALS_WGSL.into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("skin normals"),
            layout: None,
            module: &module,
            entry_point: Some("skin_normals"),
            compilation_options: Default::default(),
            cache: None,
        });
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("skin normals params"),
            contents: bytemuck::cast_slice(&[vertex_count as u32, 0, 0, 0]),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        Ok(Self {
            pipeline,
            params,
            triangles: storage("skin triangles", bytemuck::cast_slice(triangles)),
            start: storage(
                "vertex triangle starts",
                bytemuck::cast_slice(&adjacency.start),
            ),
            list: storage(
                "vertex triangles",
                bytemuck::cast_slice(&adjacency.triangles),
            ),
            rest_length: storage(
                "normal sum lengths at rest",
                bytemuck::cast_slice(&rest_length),
            ),
            normals: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("skin normals"),
                size: (vertex_count.max(1) * 16) as u64,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::VERTEX
                    | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            vertex_count: vertex_count as u32,
            groups: StateBindGroups::default(),
        })
    }

    /// Records the pass reading positions from `state` (a tissue state buffer, epidermis first).
    pub fn encode(
        &mut self,
        device: &wgpu::Device,
        encoder: &mut wgpu::CommandEncoder,
        state: &wgpu::Buffer,
    ) {
        let Self {
            pipeline,
            params,
            triangles,
            start,
            list,
            normals,
            rest_length,
            groups,
            ..
        } = self;
        let group = groups.get(state, || {
            buffer_bind_group(
                device,
                "skin normals",
                &pipeline.get_bind_group_layout(0),
                &[
                    (0, params),
                    (1, state),
                    (2, triangles),
                    (3, start),
                    (4, list),
                    (5, normals),
                    (6, rest_length),
                ],
            )
        });
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("skin normals"),
            timestamp_writes: None,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.dispatch_workgroups(self.vertex_count.div_ceil(WORKGROUP), 1, 1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csr_lists_every_corner_once() {
        let tris = [[0, 1, 2], [0, 2, 3]];
        let adj = VertexTriangles::new(4, &tris);
        assert_eq!(adj.start, vec![0, 2, 3, 5, 6]);
        assert_eq!(adj.triangles, vec![0, 1, 0, 0, 1, 1]);
    }

    #[test]
    fn flat_square_faces_up() {
        let p = [
            [0.0, 0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            [1.0, 1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
        ];
        let tris = [[0, 1, 2], [0, 2, 3]];
        let adj = VertexTriangles::new(4, &tris);
        let rest = normal_sum_lengths(&p, &tris, &adj);
        let n = cpu_normals(&p, &tris, &adj, &rest);
        for v in n {
            approx::assert_abs_diff_eq!(v[2], 1.0, epsilon = 1e-6);
            approx::assert_abs_diff_eq!(v[3], 1.0, epsilon = 1e-6);
        }
        // Squeezed to half its width, the square keeps half its area.
        let squeezed: Vec<[f32; 4]> = p.iter().map(|q| [q[0] * 0.5, q[1], q[2], 0.0]).collect();
        for v in cpu_normals(&squeezed, &tris, &adj, &rest) {
            approx::assert_abs_diff_eq!(v[3], 0.5, epsilon = 1e-6);
        }
    }
}
