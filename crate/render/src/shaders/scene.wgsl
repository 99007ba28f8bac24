// Lit tree and ground for the treesketch preview (see the crate docs for the techniques
// and the papers they come from).
//
// All shading is in linear colour; the render target is sRGB so the hardware encodes on
// store. Every surface gets
//   sun:     Lambert × sun visibility from the shadow map (3×3 comparison taps, PCF),
//   leaves:  + transmission × max(0, −N·L) × sun visibility (light through a leaf lit
//            from behind),
//   ambient: a sky/ground hemisphere × crown occlusion (an analytic estimate from the
//            ellipsoid fitted to the crown).
// Bark gets a procedural pattern of its species from its UVs; leaves sample the leaf
// texture.

struct Globals {
    view_proj: mat4x4<f32>,
    sun_view_proj: mat4x4<f32>,   // world → the shadow map's clip space
    eye: vec4<f32>,
    sun_dir: vec4<f32>,           // xyz: unit direction towards the sun
    sun_colour: vec4<f32>,        // rgb: sun irradiance
    sky: vec4<f32>,               // rgb: ambient from straight up
    bounce: vec4<f32>,            // rgb: ambient from straight down (ground bounce)
    bark: vec4<f32>,              // rgb: bark colour
    bark_pattern: vec4<f32>,      // x: grooves around per u, y: groove depth,
                                  // z: 1 for a birch's lenticels, w: plates per v
    transmission: vec4<f32>,      // rgb: leaf transmission colour
    crown_centre: vec4<f32>,      // xyz: crown ellipsoid centre, w: occlusion strength
    crown_radii: vec4<f32>,       // xyz: crown ellipsoid radii
    shadow: vec4<f32>,            // x: PCF tap spacing (shadow-map uv), y: normal offset (m),
                                  // z: slope bias (depth units), w: shadow strength (0 off)
    ground: vec4<f32>,            // w: ground half extent (m)
    points: vec4<f32>,            // xy: a pixel's size in clip space, z: a point's side (px)
    points_depth: vec4<f32>,      // xy: nearest and farthest depth (clip w) of the scan's bounds
};

@group(0) @binding(0) var<uniform> g: Globals;

@group(1) @binding(0) var leaf_tex: texture_2d<f32>;
@group(1) @binding(1) var leaf_smp: sampler;

@group(2) @binding(0) var shadow_map: texture_depth_2d;
@group(2) @binding(1) var shadow_smp: sampler_comparison;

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
    return tree_vertex(v);
}

fn tree_vertex(v: VsIn) -> VsOut {
    var o: VsOut;
    o.clip = g.view_proj * vec4<f32>(v.position, 1.0);
    o.world = v.position;
    o.normal = v.normal;
    o.uv = v.uv;
    return o;
}

// A leaf drawn as an instance of the shared leaf template: the template vertex in leaf
// space (x across the blade, y along it, z its normal; uv scaled to one atlas cell) and
// the leaf's placement (the core's LeafPlacement: base, unit axis, unit blade normal,
// length, and the offset of its look's atlas cell). The frame is orthonormal, so the
// template's unit normal stays unit; this is the transform the mesher applies when it
// writes the leaf's vertices out.
struct LeafIn {
    @location(3) base_size: vec4<f32>,
    @location(4) direction_u: vec4<f32>,
    @location(5) normal_v: vec4<f32>,
};

fn leaf_vertex(v: VsIn, l: LeafIn) -> VsIn {
    let d = l.direction_u.xyz;
    let n = l.normal_v.xyz;
    let w = cross(d, n);
    var o: VsIn;
    o.position = l.base_size.xyz + (w * v.position.x + d * v.position.y + n * v.position.z) * l.base_size.w;
    o.normal = w * v.normal.x + d * v.normal.y + n * v.normal.z;
    o.uv = vec2<f32>(l.direction_u.w, l.normal_v.w) + v.uv;
    return o;
}

@vertex
fn vs_leaf(v: VsIn, l: LeafIn) -> VsOut {
    return tree_vertex(leaf_vertex(v, l));
}

// ---- Shadow pass: depth from the sun (bark: depth only; leaves: alpha-tested) ----

struct ShadowOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_shadow(v: VsIn) -> ShadowOut {
    return shadow_vertex(v);
}

fn shadow_vertex(v: VsIn) -> ShadowOut {
    var o: ShadowOut;
    o.clip = g.sun_view_proj * vec4<f32>(v.position, 1.0);
    o.uv = v.uv;
    return o;
}

@vertex
fn vs_shadow_leaf(v: VsIn, l: LeafIn) -> ShadowOut {
    return shadow_vertex(leaf_vertex(v, l));
}

@fragment
fn fs_shadow_leaf(i: ShadowOut) {
    if (textureSample(leaf_tex, leaf_smp, i.uv).a < 0.5) {
        discard;
    }
}

// ---- Lighting ----

// Fraction of the sun that reaches `world` (1 lit, 0 in shadow). `n` is the unit normal
// on the side facing the sun. Normal-offset and slope-scaled receiver bias keep sunlit
// surfaces off their own depth; 3×3 bilinear comparison taps soften the edge.
fn sun_visibility(world: vec3<f32>, n: vec3<f32>) -> f32 {
    let l = g.sun_dir.xyz;
    let cos_t = clamp(dot(n, l), 0.0, 1.0);
    let sin_t = sqrt(1.0 - cos_t * cos_t);
    let p = world + n * (g.shadow.y * (0.25 + sin_t));
    let c = g.sun_view_proj * vec4<f32>(p, 1.0);
    let uv = c.xy * vec2<f32>(0.5, -0.5) + vec2<f32>(0.5, 0.5);
    let tan_t = min(sin_t / max(cos_t, 0.05), 10.0);
    let depth = c.z - g.shadow.z * tan_t;
    // Outside the fitted map (no caster there) or nearer the sun than every caster: lit.
    let inside = all(uv >= vec2<f32>(0.0)) && all(uv <= vec2<f32>(1.0)) && depth <= 1.0;
    if (g.shadow.w <= 0.0 || !inside) {
        return 1.0;
    }
    var sum = 0.0;
    for (var y = -1; y <= 1; y++) {
        for (var x = -1; x <= 1; x++) {
            let o = vec2<f32>(f32(x), f32(y)) * g.shadow.x;
            sum += textureSampleCompareLevel(shadow_map, shadow_smp, uv + o, depth);
        }
    }
    return mix(1.0, sum / 9.0, g.shadow.w);
}

// Ambient light that reaches `world` with normal `n`, as a factor in [1 − strength, 1]:
// the crown, an ellipsoid of partly transparent foliage, blocks the sky. Outside it the
// occlusion falls off like a sphere's configuration factor, (r/d)² times a softened
// cosine towards its centre; inside it grows with depth to full at the centre.
fn crown_ambient(world: vec3<f32>, n: vec3<f32>) -> f32 {
    let r = max(g.crown_radii.xyz, vec3<f32>(1e-3));
    let q = (world - g.crown_centre.xyz) / r;
    let d = max(length(q), 1e-4);
    // The normal in the space where the ellipsoid is the unit sphere.
    let ns = normalize(n * r);
    let facing = clamp((1.0 - dot(ns, q / d)) * 0.5, 0.0, 1.0);
    let outside = facing / (d * d);
    let inside = mix(facing, 1.0, smoothstep(0.0, 1.0, 1.0 - d));
    let occ = select(outside, inside, d < 1.0);
    return 1.0 - g.crown_centre.w * clamp(occ, 0.0, 1.0);
}

fn hemisphere(n: vec3<f32>) -> vec3<f32> {
    return mix(g.bounce.rgb, g.sky.rgb, n.y * 0.5 + 0.5);
}

// ---- Bark ----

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

// The species' bark: furrows around the branch (broken across into plates when
// `bark_pattern.w` > 0), or a birch's white bark with dark lenticel dashes (one per
// cell of a jittered lattice, 6 around and 22 along a texture tile, as the exported
// texture has) and dark patches.
fn bark_albedo(uv: vec2<f32>) -> vec3<f32> {
    let p = g.bark_pattern;
    let grain = 0.9 + 0.1 * value_noise(vec2<f32>(uv.x * 40.0, uv.y * 12.0));
    if (p.z > 0.5) {
        let q = vec2<f32>(uv.x * 6.0, uv.y * 22.0);
        let cell = floor(q);
        var mark = 0.0;
        for (var dy: i32 = -1; dy <= 1; dy = dy + 1) {
            for (var dx: i32 = -1; dx <= 1; dx = dx + 1) {
                let c = cell + vec2<f32>(f32(dx), f32(dy));
                let centre = c + vec2<f32>(hash(c), hash(c + vec2<f32>(17.0, 5.0)));
                let half_size = vec2<f32>(0.12 + 0.3 * hash(c + vec2<f32>(31.0, 3.0)),
                                          0.09 + 0.07 * hash(c + vec2<f32>(7.0, 41.0)));
                let d = (q - centre) / half_size;
                mark = max(mark, clamp(1.0 - dot(d, d), 0.0, 1.0));
            }
        }
        let blotch = clamp((value_noise(uv * 4.0) - 0.62) * 4.0, 0.0, 1.0);
        let dark = max(sqrt(mark), blotch * 0.8);
        return mix(g.bark.rgb, vec3<f32>(0.03, 0.028, 0.025), dark) * grain;
    }
    // Grooves: sawtooth around the branch, broken up by noise along it.
    let around = uv.x * p.x + value_noise(vec2<f32>(uv.x * p.x, uv.y * 3.0)) * 1.5;
    let saw = fract(around);
    let floor_level = 1.0 - p.y;
    var groove = floor_level + p.y * smoothstep(0.0, 0.35, saw) * (1.0 - smoothstep(0.75, 1.0, saw));
    if (p.w > 0.0) {
        let along = fract(uv.y * p.w + hash(vec2<f32>(floor(around), 0.0)));
        let crack = smoothstep(0.0, 0.12, along) * (1.0 - smoothstep(0.88, 1.0, along));
        groove = min(groove, floor_level + p.y * crack);
    }
    return g.bark.rgb * groove * grain;
}

@fragment
fn fs_tree(i: VsOut) -> @location(0) vec4<f32> {
    let n = normalize(i.normal);
    let albedo = bark_albedo(i.uv);
    let ndl = dot(n, g.sun_dir.xyz);
    var sun = vec3<f32>(0.0);
    if (ndl > 0.0) {
        sun = g.sun_colour.rgb * ndl * sun_visibility(i.world, n);
    }
    let ambient = hemisphere(n) * crown_ambient(i.world, n);
    return vec4<f32>(albedo * (sun + ambient), 1.0);
}

// ---- Leaves ----

// The exporter's RGBA leaf texture, alpha-tested at 0.5 (glTF MASK). Double-sided: the
// normal is flipped on back faces so whichever side the camera sees is shaded; a leaf
// lit from behind transmits light to that side.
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
    let ndl = dot(n, g.sun_dir.xyz);
    // The side facing the sun, for the shadow lookup.
    let lit_side = select(-n, n, ndl >= 0.0);
    let visible = sun_visibility(i.world, lit_side);
    let sun = g.sun_colour.rgb * (max(ndl, 0.0) + g.transmission.rgb * max(-ndl, 0.0)) * visible;
    let ambient = hemisphere(n) * crown_ambient(i.world, n);
    return vec4<f32>(c.rgb * (sun + ambient), 1.0);
}

// ---- Ground ----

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
    let albedo = mix(vec3<f32>(0.36, 0.45, 0.30), vec3<f32>(0.30, 0.38, 0.25), line * 0.6);
    let up = vec3<f32>(0.0, 1.0, 0.0);
    let sun = g.sun_colour.rgb * max(g.sun_dir.y, 0.0) * sun_visibility(i.world, up);
    let ambient = hemisphere(up) * crown_ambient(i.world, up);
    // The ground fades out at its rim.
    let alpha = 1.0 - smoothstep(0.55, 1.0, r);
    return vec4<f32>(albedo * (sun + ambient) * 0.8, alpha);
}

// A scanned point cloud: each point a square of `g.points.z` pixels facing the screen,
// coloured by its depth along the view across the cloud's bounds (near warm, far cool) so that a branch in
// front of another reads apart from it, as a depth image does (Qiu 2009, §4.2.1).

struct PointOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec3<f32>,
};

@vertex
fn vs_point(@builtin(vertex_index) vi: u32, @location(0) p: vec3<f32>) -> PointOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    var o: PointOut;
    let clip = g.view_proj * vec4<f32>(p, 1.0);
    let offset = corners[vi] * g.points.xy * (0.5 * g.points.z) * clip.w;
    o.clip = vec4<f32>(clip.xy + offset, clip.zw);
    let span = max(g.points_depth.y - g.points_depth.x, 1e-3);
    let t = clamp((clip.w - g.points_depth.x) / span, 0.0, 1.0);
    // Linear colours (the target is sRGB): orange red, yellow, blue.
    let near = vec3<f32>(0.90, 0.15, 0.02);
    let middle = vec3<f32>(0.80, 0.60, 0.05);
    let far = vec3<f32>(0.02, 0.10, 0.60);
    o.colour = select(mix(middle, far, t * 2.0 - 1.0), mix(near, middle, t * 2.0), t < 0.5);
    return o;
}

@fragment
fn fs_point(i: PointOut) -> @location(0) vec4<f32> {
    return vec4<f32>(i.colour, 1.0);
}
