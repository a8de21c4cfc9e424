// One step of the layered soft-tissue face (Lee, Terzopoulos, Waters 1995), one invocation per
// node. Every force is gathered from the node's own lists (CSR), so nothing is accumulated with
// atomics. The CPU twin is `crates/tissue/src/cpu.rs`; keep the two line for line alike.

struct Node {
    spring_start: u32,
    element_start: u32,
    muscle_start: u32,
    skull: u32,
    inv_mass: f32,
    restore_k: f32,
    pad0: f32,
    pad1: f32,
}

struct Prism {
    n0: u32, n1: u32, n2: u32, n3: u32, n4: u32, n5: u32,
    rest_volume: f32,
    k1: f32,
    k2: f32,
    gradient_sum: f32,
    longest_edge: f32,
    pad0: u32,
}

struct Muscle {
    point: vec4<f32>,
    axis_major: vec4<f32>,
    axis_minor: vec4<f32>,
    normal: vec4<f32>,
    force: vec4<f32>,
}

struct Uniforms {
    node_count: u32,
    mode: u32,
    critical_strain: f32,
    velocity_keep: f32,
    dt: f32,
    mass_per_stiffness: f32,
    max_speed: f32,
    move_weight: f32,
    // The volume barrier, the bone's contact distance and the sphincters' fade (TissueParams).
    barrier_start: f32,
    barrier_gain: f32,
    barrier_floor: f32,
    contact_tolerance: f32,
    sphincter_soft: f32,
    pad0: f32,
    pad1: f32,
    pad2: f32,
}

const NO_SKULL: u32 = 0xffffffffu;
const MODE_RELAX: u32 = 1u;
// Row sum of the shape term's stiffness in units of k2 (see model.rs).
const SHAPE_ROW_SUM: f32 = 5.0 / 3.0;
// Row-sum bound of the volume's second derivative, in units of the longest edge (model.rs).
const VOLUME_CURVATURE_ROW_SUM: f32 = 3.0;
// The relaxation's block step adds this fraction of the scalar stiffness bound to every
// direction of the node's 3x3 stiffness, so no step is more than ten times the scalar one.
const BLOCK_FLOOR: f32 = 0.1;

@group(0) @binding(0) var<uniform> u: Uniforms;
// Positions (xyz) in [0, n), velocities in [n, 2n).
@group(0) @binding(1) var<storage, read> state_in: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> state_out: array<vec4<f32>>;
// Posed rest positions in [0, n), bone normals in [n, 2n).
@group(0) @binding(3) var<storage, read> pose: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> nodes: array<Node>;
@group(0) @binding(6) var<storage, read> element_refs: array<vec2<u32>>;
@group(0) @binding(7) var<storage, read> prisms: array<Prism>;
@group(0) @binding(8) var<storage, read> muscle_refs: array<vec2<u32>>;
@group(0) @binding(9) var<storage, read> muscles: array<Muscle>;
// The largest node residual of the last step, the force's correction or the weighted move (its
// bits: for positive floats the order of the bits is the order of the numbers), and the
// tissue's power in the last relaxation step.
struct Stats {
    residual_bits: atomic<u32>,
    last_power: f32,
}
@group(0) @binding(10) var<storage, read_write> stats: Stats;
// Per prism corner two entries: force (xyz) and scalar stiffness bound (w); then the corner's
// stiffness as an isotropic part (w) plus the outer product of a vector (xyz).
@group(0) @binding(11) var<storage, read_write> element_terms: array<vec4<f32>>;
// What the spring loop reads, as tables in textures of TABLE_WIDTH texels a row: the positions
// (a copy of state_in's, made before each step) and per spring the other node, then rest length,
// alpha and beta as bits. On a CPU driver (lavapipe) a texel fetch at an index that differs per
// invocation is a plain gather, while a storage-buffer load at such an index goes lane by lane
// (see gpu.rs).
@group(0) @binding(12) var position_texels: texture_2d<f32>;
@group(0) @binding(13) var spring_texels: texture_2d<u32>;
// Each node's power f . v in the last relaxation step (0 on the bone), which `power_sum` adds up;
// the dynamics leave it alone.
@group(0) @binding(14) var<storage, read_write> node_power: array<f32>;

// TABLE_WIDTH in gpu.rs is 1 << TABLE_WIDTH_LOG2.
const TABLE_WIDTH_LOG2: u32 = 10u;

// The texel of a table's entry `index`.
fn texel(index: u32) -> vec2<u32> {
    return vec2<u32>(index & ((1u << TABLE_WIDTH_LOG2) - 1u), index >> TABLE_WIDTH_LOG2);
}

fn tet_det(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, d: vec3<f32>) -> f32 {
    return dot(cross(b - a, c - a), d - a) / 6.0;
}

// A tetrahedron's determinant volume and half the gradients of it with respect to its corners
// b, c, d (the mean of two splits takes half of each).
struct TetTerms {
    det: f32,
    g1: vec3<f32>,
    g2: vec3<f32>,
    g3: vec3<f32>,
}

fn tet_terms(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, d: vec3<f32>) -> TetTerms {
    let k = 1.0 / 12.0;
    return TetTerms(
        tet_det(a, b, c, d),
        cross(c - a, d - a) * k,
        cross(d - a, b - a) * k,
        cross(b - a, c - a) * k,
    );
}

// The share of a node's force and stiffness of one corner of a prism.
struct CornerTerm {
    force_and_bound: vec4<f32>,
    stiffness: vec4<f32>,
}

// `g_length` is |g|; `isotropic` the corners' common share of the shape and curvature terms.
fn corner_term(pr: Prism, g: vec3<f32>, g_length: f32, p_k: vec3<f32>, pose_k: vec3<f32>,
               centroid: vec3<f32>, rest_centroid: vec3<f32>, pressure: f32, stiffness: f32,
               gradient_sum: f32, isotropic: f32) -> CornerTerm {
    let force = (pose_k - rest_centroid - (p_k - centroid)) * pr.k2 - g * pressure;
    let volume_bound = stiffness * g_length * gradient_sum / pr.rest_volume;
    // The volume term's share as a 3x3 matrix: along the gradient only, with the same bound
    // (w w^T has the eigenvalue |w|^2 = volume_bound along g).
    let w = g * sqrt(stiffness * gradient_sum / (pr.rest_volume * max(g_length, 1e-20)));
    return CornerTerm(vec4<f32>(force, volume_bound + isotropic), vec4<f32>(w, isotropic));
}

fn store_corner(index: u32, t: CornerTerm) {
    element_terms[2u * index] = t.force_and_bound;
    element_terms[2u * index + 1u] = t.stiffness;
}

// A symmetric 3x3 matrix: the diagonal (xx, yy, zz) and the rest (xy, xz, yz).
struct Sym3 {
    diagonal: vec3<f32>,
    off: vec3<f32>,
}

fn outer_off(a: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(a.x * a.y, a.x * a.z, a.y * a.z);
}

// Solves h x = b by the adjugate; `ok` is false when h is not positive definite enough to
// trust (then the caller takes the scalar step).
struct Sym3Solve {
    x: vec3<f32>,
    ok: bool,
}

fn sym3_solve(h: Sym3, b: vec3<f32>) -> Sym3Solve {
    let a = h.diagonal.x;
    let e = h.diagonal.y;
    let i = h.diagonal.z;
    let bb = h.off.x;
    let c = h.off.y;
    let f = h.off.z;
    let c00 = e * i - f * f;
    let c01 = c * f - bb * i;
    let c02 = bb * f - e * c;
    let c11 = a * i - c * c;
    let c12 = bb * c - a * f;
    let c22 = a * e - bb * bb;
    let det = a * c00 + bb * c01 + c * c02;
    let x = vec3<f32>(
        c00 * b.x + c01 * b.y + c02 * b.z,
        c01 * b.x + c11 * b.y + c12 * b.z,
        c02 * b.x + c12 * b.y + c22 * b.z,
    ) / det;
    return Sym3Solve(x, det > 0.0 && all(abs(x) < vec3<f32>(1e30)));
}

// Volume preservation, k1 (V_rest - V) grad V, and the shape term k2 of one prism, for each of
// its six corners: one invocation per prism, so each is evaluated once, not once per node.
@compute @workgroup_size(64)
fn prism_terms(@builtin(global_invocation_id) gid: vec3<u32>) {
    let e = gid.x;
    if e >= arrayLength(&prisms) {
        return;
    }
    let pr = prisms[e];
    let p0 = state_in[pr.n0].xyz;
    let p1 = state_in[pr.n1].xyz;
    let p2 = state_in[pr.n2].xyz;
    let p3 = state_in[pr.n3].xyz;
    let p4 = state_in[pr.n4].xyz;
    let p5 = state_in[pr.n5].xyz;
    let q0 = pose[pr.n0].xyz;
    let q1 = pose[pr.n1].xyz;
    let q2 = pose[pr.n2].xyz;
    let q3 = pose[pr.n3].xyz;
    let q4 = pose[pr.n4].xyz;
    let q5 = pose[pr.n5].xyz;
    let centroid = (p0 + p1 + p2 + p3 + p4 + p5) * (1.0 / 6.0);
    let rest_centroid = (q0 + q1 + q2 + q3 + q4 + q5) * (1.0 / 6.0);
    // Two splits into tetrahedra (0,1,2,3), (1,2,3,4), (2,3,4,5): of the prism as it is and
    // of the prism read with its triangle reversed (corners 0,2,1,3,5,4), whose volume is
    // the sum itself. The volume and its gradient are their mean, so mirror image prisms
    // behave alike. All six corners' gradients are formed: their lengths bound the
    // element's stiffness (a Gershgorin row sum) in the current shape. Written out corner by
    // corner, without arrays indexed at run time, which a CPU driver would keep in memory.
    var volume = 0.0;
    var g0 = vec3<f32>(0.0);
    var g1 = vec3<f32>(0.0);
    var g2 = vec3<f32>(0.0);
    var g3 = vec3<f32>(0.0);
    var g4 = vec3<f32>(0.0);
    var g5 = vec3<f32>(0.0);
    let a0 = tet_terms(p0, p1, p2, p3);
    volume -= 0.5 * a0.det;
    g0 += a0.g1 + a0.g2 + a0.g3; g1 -= a0.g1; g2 -= a0.g2; g3 -= a0.g3;
    let b0 = tet_terms(p0, p2, p1, p3);
    volume += 0.5 * b0.det;
    g0 -= b0.g1 + b0.g2 + b0.g3; g2 += b0.g1; g1 += b0.g2; g3 += b0.g3;
    let a1 = tet_terms(p1, p2, p3, p4);
    volume -= 0.5 * a1.det;
    g1 += a1.g1 + a1.g2 + a1.g3; g2 -= a1.g1; g3 -= a1.g2; g4 -= a1.g3;
    let b1 = tet_terms(p2, p1, p3, p5);
    volume += 0.5 * b1.det;
    g2 -= b1.g1 + b1.g2 + b1.g3; g1 += b1.g1; g3 += b1.g2; g5 += b1.g3;
    let a2 = tet_terms(p2, p3, p4, p5);
    volume -= 0.5 * a2.det;
    g2 += a2.g1 + a2.g2 + a2.g3; g3 -= a2.g1; g4 -= a2.g2; g5 -= a2.g3;
    let b2 = tet_terms(p1, p3, p5, p4);
    volume += 0.5 * b2.det;
    g1 -= b2.g1 + b2.g2 + b2.g3; g3 += b2.g1; g5 += b2.g2; g4 += b2.g3;
    let l0 = length(g0);
    let l1 = length(g1);
    let l2 = length(g2);
    let l3 = length(g3);
    let l4 = length(g4);
    let l5 = length(g5);
    let gradient_sum = l0 + l1 + l2 + l3 + l4 + l5;
    // Below u.barrier_start (half its rest volume by default) an element also meets a barrier
    // that grows as 1 / J and keeps it from turning inside out.
    let j = volume / pr.rest_volume;
    var pressure = pr.k1 * (j - 1.0);
    var stiffness = pr.k1;
    if j < u.barrier_start {
        let jc = max(j, u.barrier_floor);
        // Below the floor the barrier goes on along its tangent, so that it keeps growing.
        pressure += pr.k1 * u.barrier_gain
            * (1.0 - u.barrier_start / jc + u.barrier_start / (jc * jc) * (j - jc));
        stiffness += pr.k1 * u.barrier_gain * u.barrier_start / (jc * jc);
    }
    // Edges grow as the square root of the faces' areas.
    let edge = pr.longest_edge * max(1.0, sqrt(gradient_sum / pr.gradient_sum));
    let isotropic = abs(pressure) * VOLUME_CURVATURE_ROW_SUM * edge + SHAPE_ROW_SUM * pr.k2;
    let base = e * 6u;
    store_corner(base, corner_term(pr, g0, l0, p0, q0, centroid, rest_centroid, pressure, stiffness, gradient_sum, isotropic));
    store_corner(base + 1u, corner_term(pr, g1, l1, p1, q1, centroid, rest_centroid, pressure, stiffness, gradient_sum, isotropic));
    store_corner(base + 2u, corner_term(pr, g2, l2, p2, q2, centroid, rest_centroid, pressure, stiffness, gradient_sum, isotropic));
    store_corner(base + 3u, corner_term(pr, g3, l3, p3, q3, centroid, rest_centroid, pressure, stiffness, gradient_sum, isotropic));
    store_corner(base + 4u, corner_term(pr, g4, l4, p4, q4, centroid, rest_centroid, pressure, stiffness, gradient_sum, isotropic));
    store_corner(base + 5u, corner_term(pr, g5, l5, p5, q5, centroid, rest_centroid, pressure, stiffness, gradient_sum, isotropic));
}

// The relaxation's move of one node: the block-Jacobi step h^-1 f, which moves a node in a thin
// layer along the layer as fast as its stiffness there allows instead of at the pace of its
// stiffest direction. On the bone, the step is the one that minimises the node's quadratic
// energy without going into the bone. Falls back to the scalar step f / diag.
fn relax_step(h_in: Sym3, diag: f32, f: vec3<f32>, f_free: vec3<f32>, on_bone: bool,
              bone_normal: vec3<f32>) -> vec3<f32> {
    var h = h_in;
    h.diagonal += vec3<f32>(BLOCK_FLOOR * diag);
    var solve = sym3_solve(h, select(f, f_free, on_bone));
    if !solve.ok {
        return f / diag;
    }
    var step = solve.x;
    let inward = dot(step, bone_normal);
    if on_bone && inward < 0.0 {
        let across = sym3_solve(h, bone_normal);
        let stiff = dot(across.x, bone_normal);
        if !across.ok || stiff <= 0.0 {
            return f / diag;
        }
        step -= across.x * (inward / stiff);
    }
    return step;
}

@compute @workgroup_size(64)
fn step(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    let n = u.node_count;
    if i >= n {
        return;
    }
    let node = nodes[i];
    let next = nodes[i + 1u];
    let x = state_in[i].xyz;
    var v = state_in[n + i].xyz;
    if node.inv_mass == 0.0 {
        // Bone: placed by the jaw, not integrated.
        state_out[i] = state_in[i];
        state_out[n + i] = vec4<f32>(0.0);
        if u.mode == MODE_RELAX {
            node_power[i] = 0.0;
        }
        return;
    }
    var f = vec3<f32>(0.0);
    // A bound on the node's stiffness (its largest eigenvalue, with the neighbours' share: a
    // Gershgorin row sum), and the stiffness as a 3x3 matrix for the relaxation's block step.
    var diag = 0.0;
    var h = Sym3(vec3<f32>(0.0), vec3<f32>(0.0));
    // Only the relaxation needs the matrix.
    let relax = u.mode == MODE_RELAX;

    // Biphasic springs.
    for (var s = node.spring_start; s < next.spring_start; s++) {
        let sp = textureLoad(spring_texels, texel(s), 0);
        let d = textureLoad(position_texels, texel(sp.x), 0).xyz - x;
        let len = length(d);
        if len > 1e-9 {
            let rest = bitcast<f32>(sp.y);
            let alpha = bitcast<f32>(sp.z);
            let beta = bitcast<f32>(sp.w);
            let stretch = len - rest;
            var mag = alpha * stretch;
            var k = alpha;
            if stretch > u.critical_strain * rest {
                mag = alpha * u.critical_strain * rest + beta * (stretch - u.critical_strain * rest);
                k = beta;
            }
            f += d * (mag / len);
            // A squeezed spring is stiffer across than along (its geometric stiffness).
            let across = abs(mag) / len;
            diag += max(k, across);
            // k along the spring, `across` in the two directions across it.
            if relax {
                let w = (k - across) / (len * len);
                h.diagonal += vec3<f32>(across) + w * d * d;
                h.off += w * outer_off(d);
            }
        }
    }

    // Volume preservation and the shape term: each prism's share, made once per prism by
    // `prism_terms` in the dispatch before this one.
    for (var e = node.element_start; e < next.element_start; e++) {
        let r = element_refs[e];
        let index = 2u * (r.x * 6u + r.y);
        let t = element_terms[index];
        f += t.xyz;
        diag += t.w;
        if relax {
            let k = element_terms[index + 1u];
            h.diagonal += vec3<f32>(k.w) + k.xyz * k.xyz;
            h.off += outer_off(k.xyz);
        }
    }

    // Weak restoring force toward the posed rest shape.
    f += (pose[i].xyz - x) * node.restore_k;
    diag += node.restore_k;
    h.diagonal += vec3<f32>(node.restore_k);

    // Muscles.
    for (var m = node.muscle_start; m < next.muscle_start; m++) {
        let r = muscle_refs[m];
        let mu = muscles[r.x];
        let force = mu.force.x * bitcast<f32>(r.y);
        if force == 0.0 {
            continue;
        }
        if mu.point.w == 0.0 {
            let d = mu.point.xyz - x;
            let len = length(d);
            if len > 1e-6 {
                f += d * (force / len);
            }
        } else {
            let q = x - mu.point.xyz;
            let qu = dot(q, mu.axis_major.xyz) * mu.force.y;
            let qv = dot(q, mu.axis_minor.xyz);
            let inplane = length(vec2<f32>(qu, qv));
            let dir = -(mu.axis_major.xyz * qu + mu.axis_minor.xyz * qv)
                / max(inplane, u.sphincter_soft);
            f += (dir - mu.normal.xyz * mu.normal.w) * force;
        }
    }

    // Skull non-penetration: at or inside the bone, the inward parts of force and velocity go.
    var on_bone = false;
    // Before the bone takes its share: the block step needs it to stay on the bone.
    let f_free = f;
    var bone_point = vec3<f32>(0.0);
    var bone_normal = vec3<f32>(0.0);
    if node.skull != NO_SKULL {
        bone_point = state_in[node.skull].xyz;
        bone_normal = pose[n + node.skull].xyz;
        on_bone = dot(x - bone_point, bone_normal) <= u.contact_tolerance;
        if on_bone {
            let fn_ = dot(f, bone_normal);
            if fn_ < 0.0 {
                f -= bone_normal * fn_;
            }
            let vn = dot(v, bone_normal);
            if vn < 0.0 {
                v -= bone_normal * vn;
            }
        }
    }

    // Mass scaling with the current stiffness: the step stays within half the critical one even
    // where springs stiffen or the volume barrier engages.
    let inv_m = min(node.inv_mass, 1.0 / (diag * u.mass_per_stiffness));
    // The mass of the last step is kept in the velocity's w. When the mass grows, momentum is
    // kept (the velocity drops); when it shrinks, the velocity is kept: either way the kinetic
    // energy does not grow, so a changing mass cannot pump energy into the tissue.
    let last_inv_m = state_in[n + i].w;
    if !relax && last_inv_m > 0.0 {
        v *= min(1.0, inv_m / last_inv_m);
    }
    var kept_inv_m = inv_m;
    var power = 0.0;
    if relax {
        kept_inv_m = 0.0;
        power = dot(f, v);
        // Restart: when the tissue as a whole moved against its forces in the last step, every
        // node loses its momentum (no limit cycles).
        if stats.last_power < 0.0 {
            v = vec3<f32>(0.0);
        }
        v = v * u.velocity_keep + relax_step(h, diag, f, f_free, on_bone, bone_normal);
    } else {
        v = v * u.velocity_keep + f * (u.dt * inv_m);
    }
    // No tissue moves faster than this; it keeps a jolt of the kinematic jaw from growing.
    let speed = length(v);
    if speed > u.max_speed {
        v *= u.max_speed / speed;
    }
    // The node's residual: its force's scalar correction and, in the relaxation, its move, each
    // in units of the residual tolerance (two maxima, so that a NaN in either wins).
    atomicMax(&stats.residual_bits, bitcast<u32>(length(f) / diag));
    atomicMax(&stats.residual_bits, bitcast<u32>(length(v) * u.move_weight));
    var x_new = x + v * u.dt;
    if node.skull != NO_SKULL {
        let depth = dot(x_new - bone_point, bone_normal);
        if depth < 0.0 {
            x_new -= bone_normal * depth;
        }
    }
    state_out[i] = vec4<f32>(x_new, 0.0);
    state_out[n + i] = vec4<f32>(v, kept_inv_m);
    // Only the relaxation's `power_sum` reads it.
    if relax {
        node_power[i] = power;
    }
}

// Invocations of `power_sum` (POWER_LANES in cpu.rs).
const POWER_LANES: u32 = 64u;
var<workgroup> power_partial: array<f32, POWER_LANES>;

// The tissue's power, the sum of the nodes' f . v, after each relaxation step: strided partial
// sums, then a pairwise tree over them, in a fixed order that the CPU twin repeats.
@compute @workgroup_size(64)
fn power_sum(@builtin(local_invocation_index) t: u32) {
    var sum = 0.0;
    for (var i = t; i < u.node_count; i += POWER_LANES) {
        sum += node_power[i];
    }
    power_partial[t] = sum;
    workgroupBarrier();
    for (var half = POWER_LANES / 2u; half > 0u; half /= 2u) {
        if t < half {
            power_partial[t] += power_partial[t + half];
        }
        workgroupBarrier();
    }
    if t == 0u {
        stats.last_power = power_partial[0];
    }
}
