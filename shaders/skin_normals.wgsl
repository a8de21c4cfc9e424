// Vertex normals of the deformed skin, read straight from the tissue state buffer so that the
// renderer needs no read-back. One invocation per skin vertex gathers the (area-weighted) face
// normals of its triangles from a CSR list; the CPU twin is `myoface::render::normals::cpu_normals`.
// The normal's w is the length of that sum against its length at rest: about how much of its
// area the skin around the vertex keeps (below 1 where it is compressed and folds).

struct Params {
    vertex_count: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
// Tissue state: positions (xyz, w unused) of all nodes, epidermis first, then velocities.
@group(0) @binding(1) var<storage, read> state: array<vec4<f32>>;
// Three vertex ids per triangle.
@group(0) @binding(2) var<storage, read> triangles: array<u32>;
// CSR: the triangles of vertex v are vertex_triangles[vertex_start[v] .. vertex_start[v + 1]].
@group(0) @binding(3) var<storage, read> vertex_start: array<u32>;
@group(0) @binding(4) var<storage, read> vertex_triangles: array<u32>;
@group(0) @binding(5) var<storage, read_write> normals: array<vec4<f32>>;
// The length of each vertex's sum at rest.
@group(0) @binding(6) var<storage, read> rest_length: array<f32>;

@compute @workgroup_size(64)
fn skin_normals(@builtin(global_invocation_id) id: vec3<u32>) {
    let v = id.x;
    if v >= params.vertex_count {
        return;
    }
    var sum = vec3<f32>(0.0);
    for (var k = vertex_start[v]; k < vertex_start[v + 1u]; k++) {
        let t = vertex_triangles[k];
        let a = state[triangles[3u * t]].xyz;
        let b = state[triangles[3u * t + 1u]].xyz;
        let c = state[triangles[3u * t + 2u]].xyz;
        sum += cross(b - a, c - a);
    }
    let len = length(sum);
    var n = vec3<f32>(0.0, 0.0, 1.0);
    if len > 1e-12 {
        n = sum / len;
    }
    var kept = 1.0;
    if rest_length[v] > 1e-12 {
        kept = len / rest_length[v];
    }
    normals[v] = vec4<f32>(n, kept);
}
