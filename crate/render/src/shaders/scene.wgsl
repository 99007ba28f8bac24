// Lit tree and ground for the treesketch preview.
//
// Lighting: a key light (Lambert with wrap) plus a sky/ground hemisphere ambient, all in
// linear colour; the render target is sRGB so the hardware encodes on store. Bark gets a
// procedural groove pattern from its UVs (a sawtooth with value noise, after the bark
// function in the lecture notes); leaves sample the leaf texture (fs_leaf).

struct Globals {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    light_dir: vec4<f32>,   // xyz: direction towards the light
    bark: vec4<f32>,        // rgb: bark colour
    ground: vec4<f32>,      // xy: shadow centre (x,z), z: shadow radius, w: ground extent
};

@group(0) @binding(0) var<uniform> g: Globals;

struct VsIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
};

@vertex
fn vs_tree(v: VsIn) -> VsOut {
    var o: VsOut;
    o.clip = g.view_proj * vec4<f32>(v.position, 1.0);
    o.world = v.position;
    o.normal = v.normal;
    o.uv = v.uv;
    return o;
}

fn hash(p: vec2<f32>) -> f32 {
    return fract(sin(dot(p, vec2<f32>(127.1, 311.7))) * 43758.5453);
}

fn value_noise(p: vec2<f32>) -> f32 {
    let i = floor(p);
    let f = fract(p);
    let u = f * f * (3.0 - 2.0 * f);
    let a = hash(i);
    let b = hash(i + vec2<f32>(1.0, 0.0));
    let c = hash(i + vec2<f32>(0.0, 1.0));
    let d = hash(i + vec2<f32>(1.0, 1.0));
    return mix(mix(a, b, u.x), mix(c, d, u.x), u.y);
}

fn lighting(n: vec3<f32>) -> vec3<f32> {
    let l = normalize(g.light_dir.xyz);
    let wrap = max((dot(n, l) + 0.25) / 1.25, 0.0);
    let sky = vec3<f32>(0.55, 0.62, 0.75);
    let soil = vec3<f32>(0.30, 0.26, 0.20);
    let hemi = mix(soil, sky, n.y * 0.5 + 0.5);
    return vec3<f32>(1.0, 0.96, 0.88) * wrap * 1.1 + hemi * 0.45;
}

@fragment
fn fs_tree(i: VsOut) -> @location(0) vec4<f32> {
    let n = normalize(i.normal);
    // Bark grooves: sawtooth around the branch, broken up by noise along it.
    let around = i.uv.x * 9.0 + value_noise(vec2<f32>(i.uv.x * 9.0, i.uv.y * 3.0)) * 1.5;
    let saw = fract(around);
    let groove = 0.78 + 0.22 * smoothstep(0.0, 0.35, saw) * (1.0 - smoothstep(0.75, 1.0, saw));
    let grain = 0.9 + 0.1 * value_noise(vec2<f32>(i.uv.x * 40.0, i.uv.y * 12.0));
    let albedo = g.bark.rgb * groove * grain;
    return vec4<f32>(albedo * lighting(n), 1.0);
}

@group(1) @binding(0) var leaf_tex: texture_2d<f32>;
@group(1) @binding(1) var leaf_smp: sampler;

// Leaves: the exporter's RGBA leaf texture, alpha-tested at 0.5 (glTF MASK), lit on
// whichever side faces the camera.
@fragment
fn fs_leaf(i: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let c = textureSample(leaf_tex, leaf_smp, i.uv);
    if (c.a < 0.5) {
        discard;
    }
    var n = normalize(i.normal);
    if (!front) {
        n = -n;
    }
    return vec4<f32>(c.rgb * lighting(n), 1.0);
}

struct GroundOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
};

@vertex
fn vs_ground(@builtin(vertex_index) vi: u32) -> GroundOut {
    // Two triangles covering [-extent, extent]² at y = 0.
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(1.0, -1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(-1.0, 1.0), vec2<f32>(1.0, 1.0),
    );
    let c = corners[vi] * g.ground.w;
    var o: GroundOut;
    o.world = vec3<f32>(c.x, 0.0, c.y);
    o.clip = g.view_proj * vec4<f32>(o.world, 1.0);
    return o;
}

@fragment
fn fs_ground(i: GroundOut) -> @location(0) vec4<f32> {
    let p = i.world.xz;
    let r = length(p) / g.ground.w;
    // Grid lines every metre, anti-aliased with screen-space derivatives.
    let cell = abs(fract(p + 0.5) - 0.5) / fwidth(p);
    let line = 1.0 - min(min(cell.x, cell.y), 1.0);
    var colour = mix(vec3<f32>(0.36, 0.45, 0.30), vec3<f32>(0.30, 0.38, 0.25), line * 0.6);
    // Soft contact shadow under the tree.
    let d = length(p - g.ground.xy) / max(g.ground.z, 0.1);
    colour = colour * (1.0 - 0.45 * exp(-d * d * 2.0));
    colour = colour * lighting(vec3<f32>(0.0, 1.0, 0.0)) * 0.9;
    let alpha = 1.0 - smoothstep(0.55, 1.0, r);
    return vec4<f32>(colour, alpha);
}
