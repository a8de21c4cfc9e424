// Moves every node by its own offset: used when the jaw pose changes, to carry the tissue with
// the mandible before the solver starts (the CPU twin is `CpuSim::set_activations`).

@group(0) @binding(0) var<storage, read> offsets: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> state: array<vec4<f32>>;

@compute @workgroup_size(64)
fn shift(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&offsets) {
        return;
    }
    state[i] = vec4<f32>(state[i].xyz + offsets[i].xyz, 0.0);
}
