// The face renderer: the deformed skin (drawn from the tissue state buffer) with a procedural
// skin texture, and the rigid parts (head shell, neck, eyes, teeth, mouth cavity) with flat
// colours, the skin of the shell and the neck shaded as the face's. Lighting is a three-point
// rig plus a sky/ground ambient, shaded in linear RGB; the target is sRGB so the hardware
// encodes. The CPU side is `myoface::render`.

struct Light {
    // Unit direction toward the light (world space).
    direction: vec4<f32>,
    // Linear RGB radiance scale.
    color: vec4<f32>,
}

struct Frame {
    view_proj: mat4x4<f32>,
    // Model (mm) to world for the head and for the neck.
    head: mat4x4<f32>,
    neck: mat4x4<f32>,
    camera_position: vec4<f32>,
    key: Light,
    fill: Light,
    rim: Light,
    ambient_sky: vec4<f32>,
    ambient_ground: vec4<f32>,
    // x: diffuse wrap (0 Lambert .. 1), y: skin specular strength, z: skin shininess,
    // w: subsurface tint strength.
    skin: vec4<f32>,
    // x: crease darkening per share of rest area lost, y: most darkening.
    crease: vec4<f32>,
}

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var skin_texture: texture_2d<f32>;
@group(0) @binding(2) var skin_sampler: sampler;
// The tissue state (positions, epidermis first) and the skin normals of the normal pass: the
// rigid vertices joined to the skin are drawn there.
@group(0) @binding(3) var<storage, read> skin_state: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> skin_normals: array<vec4<f32>>;

// `skin_vertex` of a rigid vertex drawn where it is (`NOT_JOINED` on the CPU side).
const NOT_JOINED: u32 = 0xffffffffu;
// How far under the skin's edge the head shell's edge is drawn, mm: when the edge moves, no
// crack opens onto the inside of the head.
const JOIN_TUCK_MM: f32 = 1.0;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    // Rigid parts: linear RGB and specular strength.
    @location(3) color: vec4<f32>,
    // Skin: the share of its rest area that the skin keeps here (normal.w of the normal pass).
    @location(4) kept: f32,
    // Rigid parts: how much of the point is skin (normal.w), shaded as the face is.
    @location(5) skin_share: f32,
}

@vertex
fn vs_skin(
    @location(0) position: vec4<f32>,
    @location(1) normal: vec4<f32>,
    @location(2) uv: vec2<f32>,
) -> VsOut {
    let world = frame.head * vec4<f32>(position.xyz, 1.0);
    var out: VsOut;
    out.clip = frame.view_proj * world;
    out.world = world.xyz;
    out.normal = (frame.head * vec4<f32>(normal.xyz, 0.0)).xyz;
    out.uv = uv;
    out.color = vec4<f32>(0.0);
    out.kept = normal.w;
    out.skin_share = 1.0;
    return out;
}

@vertex
fn vs_rigid(
    // w: 0 moves with the head, 1 with the neck.
    @location(0) position: vec4<f32>,
    // w: the share of skin.
    @location(1) normal: vec4<f32>,
    @location(2) color: vec4<f32>,
    // The skin vertex this one is drawn on, or NOT_JOINED.
    @location(3) skin_vertex: u32,
) -> VsOut {
    var model = frame.head;
    if position.w > 0.5 {
        model = frame.neck;
    }
    var p = position.xyz;
    var n = normal.xyz;
    if skin_vertex != NOT_JOINED {
        n = skin_normals[skin_vertex].xyz;
        p = skin_state[skin_vertex].xyz - n * JOIN_TUCK_MM;
    }
    let world = model * vec4<f32>(p, 1.0);
    var out: VsOut;
    out.clip = frame.view_proj * world;
    out.world = world.xyz;
    out.normal = (model * vec4<f32>(n, 0.0)).xyz;
    out.uv = vec2<f32>(0.0);
    out.color = color;
    out.kept = 1.0;
    out.skin_share = normal.w;
    return out;
}

// Diffuse with a soft wrap (light bleeding past the terminator, as subsurface scattering does)
// and a reddish tint in the wrapped band, plus Blinn-Phong specular with Schlick's Fresnel.
fn shade(albedo: vec3<f32>, n: vec3<f32>, world: vec3<f32>, specular: f32, shininess: f32,
         wrap: f32, tint: f32) -> vec3<f32> {
    let v = normalize(frame.camera_position.xyz - world);
    let hemi = 0.5 + 0.5 * n.y;
    var color = albedo * mix(frame.ambient_ground.rgb, frame.ambient_sky.rgb, hemi);
    let lights = array<Light, 3>(frame.key, frame.fill, frame.rim);
    for (var i = 0; i < 3; i++) {
        let l = lights[i].direction.xyz;
        let nl = dot(n, l);
        let wrapped = max((nl + wrap) / (1.0 + wrap), 0.0);
        let lambert = max(nl, 0.0);
        let scatter = vec3<f32>(1.0, 0.45, 0.3) * (wrapped - lambert) * tint;
        color += albedo * lights[i].color.rgb * (wrapped + scatter);
        let h = normalize(l + v);
        let fresnel = 0.04 + 0.96 * pow(1.0 - max(dot(h, v), 0.0), 5.0);
        let spec = pow(max(dot(n, h), 0.0), shininess) * fresnel * specular * (shininess + 8.0) / 8.0;
        color += lights[i].color.rgb * spec * step(0.0, nl);
    }
    return color;
}

fn facing(normal: vec3<f32>, front: bool) -> vec3<f32> {
    let n = normalize(normal);
    return select(-n, n, front);
}

@fragment
fn fs_skin(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let n = facing(in.normal, front);
    let crease = clamp((1.0 - in.kept) * frame.crease.x, 0.0, frame.crease.y);
    let albedo = textureSample(skin_texture, skin_sampler, in.uv).rgb * (1.0 - crease);
    let c = shade(albedo, n, in.world, frame.skin.y, frame.skin.z, frame.skin.x, frame.skin.w);
    return vec4<f32>(c, 1.0);
}

@fragment
fn fs_rigid(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let n = facing(in.normal, front);
    let shininess = mix(frame.skin.z, 120.0, step(0.5, in.color.a));
    // Skin (the head shell, the neck) as the face is shaded; the rest with half its wrap.
    let s = in.skin_share;
    let specular = mix(in.color.a, frame.skin.y, s);
    let wrap = frame.skin.x * mix(0.5, 1.0, s);
    let c = shade(in.color.rgb, n, in.world, specular, shininess, wrap, frame.skin.w * s);
    return vec4<f32>(c, 1.0);
}
