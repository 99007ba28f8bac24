//! wgpu renderer for treesketch: draws a [`Mesh`] lit by the sun over a ground into an
//! offscreen target, for the live preview (blitted into the UI by [`Blitter`]) and for
//! snapshot tests (read back with [`SceneRenderer::read_pixels`]).
//!
//! It only uses what WebGL2 offers (`wgpu::Limits::downlevel_webgl2_defaults`): uniform
//! buffers, vertex buffers, sampled 2D textures, a depth texture read through a
//! comparison sampler (`DownlevelFlags::COMPARISON_SAMPLERS`, which wgpu's GL backend
//! has), the rasteriser's depth bias (GL's polygon offset; no bias clamp, which GL lacks),
//! no storage buffers and no compute. Bark is drawn with a procedural groove pattern; the
//! leaves with a second pipeline that samples the same RGBA leaf texture the exporter
//! embeds (`treesketch_core::texture::leaf_rgba`), alpha-tested at 0.5 like glTF's MASK
//! mode, double-sided without culling.
//!
//! The leaves of a mesh that lists them ([`Mesh::leaf_instances`]) are drawn as
//! instances of the shared leaf template: one 48-byte placement per leaf instead of nine
//! vertices and 24 indices (a sixth of the bytes to upload), placed by the vertex shader
//! as the mesher places them. So the mesh's leaf vertices, if it has any, are not
//! uploaded, and a mesh built without them ([`treesketch_core::mesh::MeshSettings`]'s
//! `leaf_vertices` off, the live preview's) draws the same. A mesh with a leaf part
//! ([`Material::Leaf`]) and no placements has that part's triangles drawn as they are.
//!
//! # Lighting
//!
//! The light is a directional sun ([`Lighting::sun`]) and a sky; every term is cheap
//! enough for WebGL2 on a small device, and the scene costs one extra depth pass only
//! when the mesh or the sun changes.
//!
//! - **Sun shadows** are a shadow map (Williams, *Casting curved shadows on curved
//!   surfaces*, 1978): the bark and the alpha-tested leaves are drawn depth-only from the
//!   sun into a [`SHADOW_FORMAT`] texture of [`shadow_map_size`] texels (2048, or less
//!   where the device's `max_texture_dimension_2d` is smaller), through an orthographic
//!   projection fitted to the mesh bounds and their shadow on the ground each time the
//!   mesh changes ([`sun_view_proj`]). The scene reads it with percentage-closer
//!   filtering (Reeves, Salesin and Cook, *Rendering antialiased shadows with depth
//!   maps*, 1987): a 3×3 grid of comparison taps, each of which the sampler already
//!   filters bilinearly over 2×2 texels, so the edge is a smooth ramp about four texels
//!   wide. Acne is kept off the bark by three biases: the rasteriser's slope-scaled depth
//!   bias when the map is drawn, a receiver-side bias growing with the tangent of the
//!   angle to the sun, and a normal offset of the lookup point (Holbert, *Saying goodbye
//!   to shadow acne*, 2011).
//! - **Leaf back-lighting** is diffuse transmission: a leaf seen from the side away from
//!   the sun gets `max(0, −N·L)` times the leaf's transmission colour
//!   ([`Lighting::leaf_transmission`]) times the sun's visibility, with `N` the normal of
//!   the side the camera sees (flipped on back faces, so both faces of the double-sided
//!   leaf are shaded as what they are). It is the diffuse half of the leaf model of
//!   Habel, Kusternig and Wimmer, *Physically based real-time translucency for leaves*,
//!   2007, without their per-leaf thickness maps.
//! - **Soft ambient** is hemisphere lighting (a sky colour from above blended to a ground
//!   bounce from below by the normal's height, as in Rost, *OpenGL Shading Language*,
//!   2004) darkened by an analytic crown occlusion. The crown is the ellipsoid fitted to
//!   the leaves' bounds (to the upper branches' bounds for a bare tree); outside it the
//!   occlusion falls off like the configuration factor of a sphere seen from a surface
//!   element, `(r/d)² cos θ` (Howell, *A catalog of radiation heat transfer configuration
//!   factors*, 1982; here in the ellipsoid's unit-sphere space, with the cosine softened
//!   so a sphere half below the horizon still counts), and inside it grows smoothly to
//!   full at the centre. How dark "full" is follows Beer–Lambert extinction through the
//!   foliage (Monsi and Saeki, 1953): leaf and bark area inside the crown give an optical
//!   depth from the centre to the crown's rim, so a sparse tree is barely darkened and a
//!   dense one up to [`MAX_CROWN_OCCLUSION`]. This is a per-fragment formula on a few
//!   uniforms: it darkens the inside of the crown, the trunk and the ground under it,
//!   smoothly and without noise. Screen-space ambient occlusion would need a depth
//!   pre-pass, 8–16 depth taps per pixel and a blur (too heavy for WebGL2 on a phone, and
//!   awkward with MSAA); sampling the sun's shadow map from above would need a second map
//!   and gives blocky, direction-biased answers. The tree's own small creases are not
//!   darkened; that is the trade.
//!
//! The ground ([`Lighting::ground`]) is a soft-edged plane at `y = 0` with a metre grid
//! that receives the shadows; it exists only in the preview, never in exported files.
//!
//! ```no_run
//! # async fn demo(device: wgpu::Device, queue: wgpu::Queue, mesh: treesketch_core::Mesh) {
//! use treesketch_render::{Lighting, SceneRenderer, View};
//! let mut r = SceneRenderer::new(&device, 4);
//! r.set_mesh(&device, &mesh).expect("the mesh fits the device");
//! r.set_lighting(Lighting { ground: false, ..Lighting::default() });
//! let mut encoder = device.create_command_encoder(&Default::default());
//! r.render(&device, &queue, &mut encoder, &View::from_camera(&treesketch_core::Camera::default()), [800, 600]);
//! queue.submit([encoder.finish()]);
//! # }
//! ```

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3, Vec4};
use treesketch_core::camera::look_at_rh;
use treesketch_core::document::Species;
use treesketch_core::mesh::{
    LEAF_TRIANGLES, LEAF_VARIANTS, LEAF_VERTICES, LeafPlacement, Material, leaf_template,
};
use treesketch_core::texture::{LEAF_HEIGHT, LEAF_WIDTH, leaf_atlas_uv, leaf_rgba};
use treesketch_core::{Camera, Mesh};
use wgpu::util::DeviceExt as _;

/// Format of the offscreen scene target (linear shading, sRGB storage).
pub const SCENE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// Depth format.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth24Plus;
/// Format of the sun's shadow map (WebGPU core and WebGL2's `DEPTH_COMPONENT32F`; both
/// sample it through a comparison sampler with linear filtering).
pub const SHADOW_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Largest shadow map side, texels: WebGL2 guarantees 2048.
pub const SHADOW_MAP_MAX: u32 = 2048;
/// Background colour (linear).
pub const CLEAR: wgpu::Color = wgpu::Color { r: 0.52, g: 0.66, b: 0.84, a: 1.0 };
/// Most the crown occlusion darkens the ambient light (at the centre of a dense crown).
pub const MAX_CROWN_OCCLUSION: f32 = 0.7;

/// Half extent of the ground plane, metres, for a tree that fits in it.
const GROUND_EXTENT: f32 = 14.0;
/// Sun irradiance (linear RGB; a white surface facing the sun reflects this much).
const SUN_COLOUR: [f32; 3] = [1.15, 1.06, 0.92];
/// Ambient from straight up (sky) and straight down (ground bounce), linear RGB.
const SKY: [f32; 3] = [0.36, 0.42, 0.52];
const BOUNCE: [f32; 3] = [0.17, 0.16, 0.12];
/// How the preview draws one species' bark: the colour of its ridges (linear RGB,
/// about the exported texture's ridge colour) and the shader's pattern: grooves around
/// the branch per unit of `u`, their depth (the darkening at the bottom of a groove),
/// whether it is a birch's smooth bark with lenticels (1) or furrowed (0), and cracks
/// across the ridges per unit of `v` (plates; 0 for none). A procedural stand-in for the
/// exported bark texture ([`treesketch_core::texture`]), costing no texture fetch.
fn bark_look(species: Species) -> ([f32; 3], [f32; 4]) {
    match species {
        Species::Broadleaf => ([0.24, 0.155, 0.09], [9.0, 0.22, 0.0, 0.0]),
        Species::RedOak => ([0.22, 0.20, 0.17], [14.0, 0.3, 0.0, 0.0]),
        Species::Pine => ([0.24, 0.09, 0.045], [5.0, 0.45, 0.0, 3.0]),
        Species::Birch => ([0.72, 0.70, 0.64], [0.0, 0.0, 1.0, 0.0]),
    }
}

/// What the camera sees: the matrices the shaders need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// World → clip.
    pub view_proj: Mat4,
    /// Eye position.
    pub eye: Vec3,
}

impl View {
    /// The view of a document camera (its own viewport's aspect).
    pub fn from_camera(camera: &Camera) -> Self {
        Self { view_proj: camera.view_proj(), eye: camera.eye() }
    }
}

/// How the scene is lit and what is drawn besides the tree (see the crate docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Direction towards the sun (normalised when used; pointing below the horizon, the
    /// sun lights from straight above).
    pub sun: Vec3,
    /// Whether the sun casts shadows.
    pub shadows: bool,
    /// Linear RGB fraction of the sun a leaf lit from behind passes to its other side
    /// (multiplied by the leaf's colour); zero turns back-lighting off.
    pub leaf_transmission: Vec3,
    /// Whether the crown darkens the ambient light around and under it.
    pub crown_occlusion: bool,
    /// Whether the ground plane is drawn (it is never exported).
    pub ground: bool,
    /// Whether the background is the sky's colour ([`CLEAR`]); off, it is transparent
    /// (alpha 0, as a screenshot for another background wants it).
    pub sky: bool,
}

impl Default for Lighting {
    fn default() -> Self {
        Self {
            sun: Vec3::new(0.45, 0.8, 0.4),
            shadows: true,
            leaf_transmission: Vec3::new(0.8, 0.9, 0.35),
            crown_occlusion: true,
            ground: true,
            sky: true,
        }
    }
}

impl Lighting {
    /// The unit direction towards the sun.
    pub fn sun_dir(&self) -> Vec3 {
        let s = self.sun.normalize_or(Vec3::Y);
        if s.y > 0.02 { s } else { Vec3::Y }
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    sun_view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    sun_dir: [f32; 4],
    sun_colour: [f32; 4],
    sky: [f32; 4],
    bounce: [f32; 4],
    bark: [f32; 4],
    bark_pattern: [f32; 4],
    transmission: [f32; 4],
    crown_centre: [f32; 4],
    crown_radii: [f32; 4],
    shadow: [f32; 4],
    ground: [f32; 4],
    /// The scan's points: x, y the size of a pixel in clip space, z the point's side in
    /// pixels.
    points: [f32; 4],
    /// x, y: the nearest and farthest depth along the view (clip w) of the scan's bounds.
    points_depth: [f32; 4],
}

/// One leaf for the instanced leaf pipelines (`LeafIn` in the shader).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct LeafInstance {
    base: [f32; 3],
    size: f32,
    direction: [f32; 3],
    /// Atlas cell offset, `u`.
    cell_u: f32,
    normal: [f32; 3],
    /// Atlas cell offset, `v`.
    cell_v: f32,
}

impl LeafInstance {
    fn of(a: &LeafPlacement) -> Self {
        let [cell_u, cell_v] = leaf_atlas_uv(a.variant % LEAF_VARIANTS, [0.0, 0.0]);
        Self {
            base: a.base.to_array(),
            size: a.size,
            direction: a.direction.to_array(),
            cell_u,
            normal: a.normal.to_array(),
            cell_v,
        }
    }
}

/// The leaf template's vertex attributes for instancing (positions, normals, texture
/// coordinates): positions and normals in leaf space, the texture coordinates scaled to
/// one atlas cell (each instance adds its cell's offset; the mapping [`leaf_atlas_uv`]
/// is the same affine map in every cell).
#[allow(clippy::type_complexity)]
fn leaf_template_vertices()
-> ([[f32; 3]; LEAF_VERTICES], [[f32; 3]; LEAF_VERTICES], [[f32; 2]; LEAF_VERTICES]) {
    let tpl = leaf_template();
    let [u0, v0] = leaf_atlas_uv(0, [0.0, 0.0]);
    let [u1, v1] = leaf_atlas_uv(0, [1.0, 1.0]);
    (tpl.positions, tpl.normals, tpl.uvs.map(|[u, v]| [u * (u1 - u0), v * (v1 - v0)]))
}

/// A GPU buffer holding one attribute (or the indices, or the leaf placements) of the
/// uploaded mesh, copied straight from the core's array. Each upload creates it mapped
/// (`mapped_at_creation`) and copies the bytes in: refilling a kept buffer with
/// `Queue::write_buffer` instead stalled the page's main thread for seconds in Chromium
/// on a software GPU (the write waits for the GPU process to take it), while a mapped
/// buffer is written at once.
struct AttributeBuffer {
    buffer: Option<wgpu::Buffer>,
    usage: wgpu::BufferUsages,
    label: &'static str,
    /// On the browser's WebGPU: the bytes are copied straight into the mapping's
    /// `Uint8Array`. wgpu's mutable view of a mapping there is a copy of it in the wasm
    /// heap (the mapping copied in, the bytes copied over it, the whole copied back when
    /// the view drops): three copies and an allocation the size of the buffer, where
    /// this makes one.
    #[cfg(target_arch = "wasm32")]
    direct: bool,
}

impl AttributeBuffer {
    fn new(device: &wgpu::Device, label: &'static str, usage: wgpu::BufferUsages) -> Self {
        #[cfg(not(target_arch = "wasm32"))]
        let _ = device;
        Self {
            buffer: None,
            usage,
            label,
            #[cfg(target_arch = "wasm32")]
            direct: device.adapter_info().backend == wgpu::Backend::BrowserWebGpu,
        }
    }

    /// Replaces the buffer by one holding `bytes` (a multiple of 4 long).
    fn write(&mut self, device: &wgpu::Device, bytes: &[u8]) {
        #[cfg(target_arch = "wasm32")]
        if self.direct && !bytes.is_empty() && bytes.len().is_multiple_of(4) {
            let buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(self.label),
                size: bytes.len() as u64,
                usage: self.usage,
                mapped_at_creation: true,
            });
            // A read view: taking it copies nothing, and its `Uint8Array` is the mapping
            // itself, which WebGPU lets a buffer mapped at creation write.
            let written =
                buffer.slice(..).get_mapped_range().map(|view| view.as_uint8array().copy_from(bytes));
            buffer.unmap();
            if written.is_ok() {
                self.buffer = Some(buffer);
                return;
            }
        }
        self.buffer = (!bytes.is_empty()).then(|| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(self.label),
                contents: bytes,
                usage: self.usage,
            })
        });
    }

    fn slice(&self, bytes: u64) -> Option<wgpu::BufferSlice<'_>> {
        self.buffer.as_ref().map(|b| b.slice(..bytes.max(4)))
    }
}

/// The crown as the ambient occlusion sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crown {
    /// Ellipsoid centre.
    pub centre: Vec3,
    /// Ellipsoid radii.
    pub radii: Vec3,
    /// How much it darkens the ambient light at its centre, in `[0, MAX_CROWN_OCCLUSION]`.
    pub strength: f32,
}

impl Crown {
    /// The crown of a mesh: the ellipsoid in the bounds of its leaves (of the branches
    /// above a third of its height when it has none), and an occlusion strength from
    /// Beer–Lambert extinction `1 − exp(−k r)`, where `k` is the projected area of the
    /// leaves (half their one-sided area, for leaves facing every way) and of the bark
    /// (a quarter of its area, Cauchy's mean projection of a convex body) inside the
    /// crown per unit of its volume, and `r` its mean radius. `None` for an empty mesh.
    /// The areas are sampled: at most [`CROWN_SAMPLES`] triangles of a part (every n-th,
    /// each standing for n), and a placed leaf is inside when the middle of its blade is.
    pub fn of(mesh: &Mesh) -> Option<Crown> {
        let leaves = leaf_bounds(mesh);
        Some(Self::with_bounds(mesh, scene_bounds_with(mesh, leaves)?, leaves))
    }

    /// [`Crown::of`] given the mesh's [`scene_bounds_with`] and [`leaf_bounds`].
    fn with_bounds(mesh: &Mesh, (lo, hi): (Vec3, Vec3), leaf_bounds: Option<(Vec3, Vec3)>) -> Crown {
        let instanced = !mesh.leaf_instances.is_empty();
        let (clo, chi) = leaf_bounds.unwrap_or((Vec3::new(lo.x, lo.y + (hi.y - lo.y) / 3.0, lo.z), hi));
        let centre = (clo + chi) * 0.5;
        let half = (chi - clo) * 0.5;
        // A flat crown (every branch in one plane) still occludes like a slab of foliage.
        let radii = half.max(Vec3::splat(half.max_element() * 0.25)).max(Vec3::splat(0.05));
        let inside = |c: Vec3| ((c - centre) / radii).length_squared() <= 1.0;
        let mut projected = 0.0f32;
        // Triangles by part (all bark when the mesh has none); the leaf parts of a mesh
        // whose leaves are placed are counted from the placements below.
        let whole = [(Material::Bark, 0..mesh.indices.len() as u32)];
        let parts: Vec<(Material, std::ops::Range<u32>)> = if mesh.parts.is_empty() {
            whole.to_vec()
        } else {
            mesh.parts.iter().map(|p| (p.material, p.indices.clone())).collect()
        };
        for (material, range) in parts {
            let leaf = material == Material::Leaf;
            if leaf && instanced {
                continue;
            }
            let tris = mesh.indices.get(range.start as usize..range.end as usize).unwrap_or(&[]);
            // A sample of every `stride`-th triangle stands for the part (the strength is
            // an estimate; a 600k-triangle preview is measured on every pointer move).
            let stride = (tris.len() / 3 / CROWN_SAMPLES).max(1);
            let weight = if leaf { 0.5 } else { 0.25 } * stride as f32;
            for tri in tris.chunks_exact(3).step_by(stride) {
                let vertex = |k: usize| mesh.positions.get(tri[k] as usize).copied().map(Vec3::from);
                let (Some(a), Some(b), Some(c)) = (vertex(0), vertex(1), vertex(2)) else { continue };
                if inside((a + b + c) / 3.0) {
                    projected += (b - a).cross(c - a).length() * 0.5 * weight;
                }
            }
        }
        // A placed leaf is the template turned and scaled by its size: its area is the
        // template's times size², counted when the middle of the placed blade is inside.
        let tpl = leaf_template();
        let (middle, area) = tpl.indices.chunks_exact(3).fold((Vec3::ZERO, 0.0f32), |(m, sum), t| {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(tpl.positions[t[k] as usize]));
            let area = (b - a).cross(c - a).length() * 0.5;
            (m + (a + b + c) / 3.0 * area, sum + area)
        });
        let middle = (middle / area.max(1e-12)).to_array();
        for l in &mesh.leaf_instances {
            if inside(l.transform(middle)) {
                projected += area * l.size * l.size * 0.5;
            }
        }
        let volume = 4.0 / 3.0 * std::f32::consts::PI * radii.x * radii.y * radii.z;
        let mean_radius = (radii.x + radii.y + radii.z) / 3.0;
        let k = projected / volume;
        let strength = (1.0 - (-k * mean_radius).exp()).clamp(0.0, MAX_CROWN_OCCLUSION);
        Crown { centre, radii, strength }
    }
}

/// Most triangles of a part the crown's occlusion strength is measured on.
pub const CROWN_SAMPLES: usize = 20_000;

/// The smaller and larger corner of a point set's bounds, grown by `p`.
fn grow(acc: Option<(Vec3, Vec3)>, p: Vec3) -> Option<(Vec3, Vec3)> {
    Some(acc.map_or((p, p), |(a, b)| (a.min(p), b.max(p))))
}

/// Bounds of a mesh's leaves: its placements' template points (the vertices the mesher
/// writes for them), else its leaf parts' vertices.
fn leaf_bounds(mesh: &Mesh) -> Option<(Vec3, Vec3)> {
    if mesh.leaf_instances.is_empty() {
        mesh.parts
            .iter()
            .filter(|p| p.material == Material::Leaf)
            .flat_map(|p| {
                mesh.positions.get(p.vertices.start as usize..p.vertices.end as usize).unwrap_or(&[])
            })
            .map(|p| Vec3::from(*p))
            .fold(None, grow)
    } else {
        // A plain loop with comparisons (not `Vec3::min`, which is IEEE minNum and slow
        // on wasm32): this runs over the 45k leaves of a preview on every pointer move.
        let tpl = leaf_template();
        let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for a in &mesh.leaf_instances {
            let width = a.width();
            for &[x, y, z] in &tpl.positions {
                let q = a.base + (width * x + a.direction * y + a.normal * z) * a.size;
                lo = Vec3::select(q.cmplt(lo), q, lo);
                hi = Vec3::select(q.cmpgt(hi), q, hi);
            }
        }
        (lo.cmple(hi).all()).then_some((lo, hi))
    }
}

/// Bounds of everything a mesh draws, given its [`leaf_bounds`]: its vertices and its
/// placed leaves (which a mesh built without leaf vertices has no vertices for).
fn scene_bounds_with(mesh: &Mesh, leaves: Option<(Vec3, Vec3)>) -> Option<(Vec3, Vec3)> {
    let vertices = mesh.bounds().map(|(lo, hi)| (Vec3::from(lo), Vec3::from(hi)));
    match (vertices, leaves.filter(|_| !mesh.leaf_instances.is_empty())) {
        (Some((a, b)), Some((c, d))) => Some((a.min(c), b.max(d))),
        (v, l) => v.or(l),
    }
}

/// Why [`SceneRenderer::set_mesh`] refused a mesh.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum UploadError {
    /// One of the mesh's GPU buffers would be larger than the device allows.
    #[error(
        "the tree's {what} need a {} MiB GPU buffer, over this device's limit of {} MiB: lower the detail or the leaf density",
        bytes.div_ceil(1 << 20),
        limit >> 20
    )]
    TooLarge {
        /// Which buffer.
        what: &'static str,
        /// Its size, bytes.
        bytes: u64,
        /// The device's `max_buffer_size`, bytes.
        limit: u64,
    },
}

/// What [`SceneRenderer::set_mesh`] uploaded into the renderer's [`MeshBuffers`].
struct GpuMesh {
    /// Vertices and indices uploaded (0 when every triangle is a placed leaf's).
    vertices: u32,
    indices: u32,
    /// Index ranges and their materials, in drawing order (without the leaf parts of a
    /// mesh whose leaves are drawn as instances).
    parts: Vec<(Material, std::ops::Range<u32>)>,
    /// Placed leaves uploaded, one [`LeafInstance`] each.
    leaves: u32,
    /// Bounds of every vertex.
    bounds: (Vec3, Vec3),
    crown: Crown,
}

/// The mesh's vertex attributes, indices and leaf placements on the GPU, one buffer
/// each (so each is copied straight from the core's arrays), replaced on each upload.
struct MeshBuffers {
    positions: AttributeBuffer,
    normals: AttributeBuffer,
    uvs: AttributeBuffer,
    indices: AttributeBuffer,
    leaves: AttributeBuffer,
}

struct Target {
    size: [u32; 2],
    msaa: Option<wgpu::TextureView>,
    resolve: wgpu::Texture,
    resolve_view: wgpu::TextureView,
    depth: wgpu::TextureView,
}

/// The sun's shadow map and what its contents depend on.
struct ShadowMap {
    size: u32,
    view: wgpu::TextureView,
    bind_group: wgpu::BindGroup,
    /// Whether the map must be drawn again (new mesh or sun) before it is read.
    dirty: bool,
}

/// Bindings 0 and 1, fragment stage: a filterable 2D texture and its sampler (the leaf
/// texture and the blit source share this layout).
fn texture_and_sampler() -> [wgpu::BindGroupLayoutEntry; 2] {
    [
        wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: true },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        },
        wgpu::BindGroupLayoutEntry {
            binding: 1,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
            count: None,
        },
    ]
}

/// What differs between the scene's pipelines.
struct ScenePipeline<'a> {
    label: &'static str,
    layout: &'a wgpu::PipelineLayout,
    vertex: &'static str,
    /// Fragment entry point; `None` for depth only.
    fragment: Option<&'static str>,
    buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
    cull: Option<wgpu::Face>,
    depth_write: bool,
    blend: Option<wgpu::BlendState>,
    /// Shadow-map pipelines write depth only, single-sampled, with slope-scaled bias.
    shadow: bool,
}

/// Draws a tree mesh and the ground into its own offscreen target.
pub struct SceneRenderer {
    tree: wgpu::RenderPipeline,
    leaf: wgpu::RenderPipeline,
    leaf_instanced: wgpu::RenderPipeline,
    shadow_leaf_instanced: wgpu::RenderPipeline,
    /// The leaf template's positions, normals, texture coordinates and indices, for the
    /// instanced leaf pipelines.
    template: [wgpu::Buffer; 4],
    buffers: MeshBuffers,
    /// Scratch for the leaf placements as the GPU reads them.
    instances: Vec<LeafInstance>,
    ground: wgpu::RenderPipeline,
    shadow_bark: wgpu::RenderPipeline,
    shadow_leaf: wgpu::RenderPipeline,
    leaf_bind_group: wgpu::BindGroup,
    leaf_texture: wgpu::Texture,
    leaf_uploaded: bool,
    /// Whose leaf texture and bark pattern are drawn.
    species: Species,
    shadow: ShadowMap,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    mesh: Option<GpuMesh>,
    /// A scanned point cloud drawn as depth-coloured squares (`vs_point`).
    point_pipeline: wgpu::RenderPipeline,
    points: AttributeBuffer,
    /// Points uploaded, and their bounds.
    point_count: u32,
    point_bounds: Option<(Vec3, Vec3)>,
    /// Whether the points are drawn, and their side in pixels.
    show_points: bool,
    /// Whether the mesh is drawn (its shadow too).
    show_mesh: bool,
    point_px: f32,
    target: Option<Target>,
    sample_count: u32,
    /// The largest side the offscreen target may have: the device's
    /// `max_texture_dimension_2d` (4096 on some WebGL2 devices), at most 8192.
    max_target: u32,
    lighting: Lighting,
}

/// The side of the sun's shadow map for a device: [`SHADOW_MAP_MAX`], or the device's
/// `max_texture_dimension_2d` when that is smaller.
pub fn shadow_map_size(limits: &wgpu::Limits) -> u32 {
    limits.max_texture_dimension_2d.clamp(1, SHADOW_MAP_MAX)
}

/// The sun's view of the scene, fitted to a mesh ([`sun_view_proj`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SunProjection {
    /// World → shadow-map clip space (x, y in `[−1, 1]`, depth in `[0, 1]`).
    pub view_proj: Mat4,
    /// Side of a shadow-map texel, metres.
    pub texel: f32,
    /// Depth units per metre along the sun.
    pub depth_per_metre: f32,
}

/// The shadow map's projection for a sun in direction `sun` (unit, towards the sun) over
/// a mesh with bounds `lo..hi` standing on the ground `y = 0`, for a map of `size`
/// texels: orthographic along the sun, its box holding the bounds and their shadow on
/// the ground (cut at four tree sizes for a low sun). Every shadow the mesh casts on
/// itself or the ground then lies in the map.
pub fn sun_view_proj(sun: Vec3, lo: Vec3, hi: Vec3, size: u32) -> SunProjection {
    let centre = (lo + hi) * 0.5;
    let up = if sun.y.abs() > 0.99 { Vec3::Z } else { Vec3::Y };
    let view = look_at_rh(centre, centre - sun, up);
    let height = (hi.y - lo.y).max(hi.x - lo.x).max(hi.z - lo.z).max(0.1);
    let mut min = Vec3::splat(f32::INFINITY);
    let mut max = Vec3::splat(f32::NEG_INFINITY);
    for i in 0..8 {
        let corner = Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        );
        // Its shadow on the ground, no further than four tree sizes away.
        let along = (corner.y.max(0.0) / sun.y.max(1e-3)).min(4.0 * height);
        for p in [corner, corner - sun * along] {
            let v = view.transform_point3(p);
            min = min.min(v);
            max = max.max(v);
        }
    }
    // A margin of a few texels so the PCF taps at the rim stay inside.
    let extent = (max.x - min.x).max(max.y - min.y);
    let pad = extent * 4.0 / size as f32 + 0.01;
    let (min, max) = (min - Vec3::splat(pad), max + Vec3::splat(pad));
    // View space looks along −z: the nearest point to the sun has the largest z.
    let proj = orthographic_rh(min, max);
    let texel = (max.x - min.x).max(max.y - min.y) / size as f32;
    SunProjection { view_proj: proj * view, texel, depth_per_metre: 1.0 / (max.z - min.z) }
}

/// Right-handed orthographic projection of the view-space box `min..max` (looking along
/// −z) to wgpu's clip space: x, y to `[−1, 1]`, depth from `max.z` (0) to `min.z` (1).
fn orthographic_rh(min: Vec3, max: Vec3) -> Mat4 {
    let size = max - min;
    Mat4::from_cols(
        Vec4::new(2.0 / size.x, 0.0, 0.0, 0.0),
        Vec4::new(0.0, 2.0 / size.y, 0.0, 0.0),
        Vec4::new(0.0, 0.0, -1.0 / size.z, 0.0),
        Vec4::new(-(max.x + min.x) / size.x, -(max.y + min.y) / size.y, max.z / size.z, 1.0),
    )
}

impl SceneRenderer {
    /// Creates the pipelines and the shadow map. `sample_count` is 1 or 4 (MSAA); pick
    /// what the adapter supports for [`SCENE_FORMAT`] (see [`supported_sample_count`]).
    pub fn new(device: &wgpu::Device, sample_count: u32) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("treesketch scene"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shaders/scene.wgsl").into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("treesketch globals"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("treesketch globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("treesketch globals"),
            layout: &bgl,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() }],
        });
        let (leaf_layout, leaf_bind_group, leaf_texture) = leaf_texture(device);
        let (shadow_layout, shadow) = shadow_map(device);
        // Every scene pipeline shares one layout (globals, leaf texture, shadow map); the
        // shadow pass cannot bind the map it draws into, so it has its own.
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("treesketch scene"),
            bind_group_layouts: &[Some(&bgl), Some(&leaf_layout), Some(&shadow_layout)],
            immediate_size: 0,
        });
        let shadow_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("treesketch shadow"),
            bind_group_layouts: &[Some(&bgl), Some(&leaf_layout)],
            immediate_size: 0,
        });
        // One buffer per attribute: positions, normals, texture coordinates.
        let attribute = |location: u32, format: wgpu::VertexFormat| {
            [wgpu::VertexAttribute { format, offset: 0, shader_location: location }]
        };
        let (position, normal, uv) = (
            attribute(0, wgpu::VertexFormat::Float32x3),
            attribute(1, wgpu::VertexFormat::Float32x3),
            attribute(2, wgpu::VertexFormat::Float32x2),
        );
        let per_vertex = |stride: u64, attributes| wgpu::VertexBufferLayout {
            array_stride: stride,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes,
        };
        let vertex_layouts = [per_vertex(12, &position), per_vertex(12, &normal), per_vertex(8, &uv)];
        let colour_target = [Some(wgpu::ColorTargetState {
            format: SCENE_FORMAT,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        })];
        let pipeline = |spec: ScenePipeline<'_>| {
            let targets =
                [colour_target[0].clone().map(|t| wgpu::ColorTargetState { blend: spec.blend, ..t })];
            let (format, samples, bias) = if spec.shadow {
                // Slope-scaled depth bias (GL's polygon offset): a surface at a grazing
                // angle to the sun is pushed back by more.
                (SHADOW_FORMAT, 1, wgpu::DepthBiasState { constant: 2, slope_scale: 2.0, clamp: 0.0 })
            } else {
                (DEPTH_FORMAT, sample_count, wgpu::DepthBiasState::default())
            };
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(spec.label),
                layout: Some(spec.layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(spec.vertex),
                    compilation_options: Default::default(),
                    buffers: spec.buffers,
                },
                primitive: wgpu::PrimitiveState {
                    cull_mode: spec.cull,
                    front_face: wgpu::FrontFace::Ccw,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format,
                    depth_write_enabled: Some(spec.depth_write),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias,
                }),
                multisample: wgpu::MultisampleState {
                    count: samples,
                    mask: !0,
                    alpha_to_coverage_enabled: false,
                },
                fragment: spec.fragment.map(|entry| wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    targets: if spec.shadow { &[] } else { &targets },
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let leaf_attributes = wgpu::vertex_attr_array![3 => Float32x4, 4 => Float32x4, 5 => Float32x4];
        let instanced_buffers = [
            Some(vertex_layouts[0].clone()),
            Some(vertex_layouts[1].clone()),
            Some(vertex_layouts[2].clone()),
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<LeafInstance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &leaf_attributes,
            }),
        ];
        let mesh_buffers = vertex_layouts.map(Some);
        let tree = pipeline(ScenePipeline {
            label: "treesketch tree",
            layout: &layout,
            vertex: "vs_tree",
            fragment: Some("fs_tree"),
            buffers: &mesh_buffers,
            cull: Some(wgpu::Face::Back),
            depth_write: true,
            blend: None,
            shadow: false,
        });
        // Leaves are cards seen from both sides, alpha-tested in the shader.
        let leaf = pipeline(ScenePipeline {
            label: "treesketch leaf",
            layout: &layout,
            vertex: "vs_tree",
            fragment: Some("fs_leaf"),
            buffers: &mesh_buffers,
            cull: None,
            depth_write: true,
            blend: None,
            shadow: false,
        });
        let leaf_instanced = pipeline(ScenePipeline {
            label: "treesketch leaf instanced",
            layout: &layout,
            vertex: "vs_leaf",
            fragment: Some("fs_leaf"),
            buffers: &instanced_buffers,
            cull: None,
            depth_write: true,
            blend: None,
            shadow: false,
        });
        // The ground fades out at its rim, so it blends and writes no depth.
        let ground = pipeline(ScenePipeline {
            label: "treesketch ground",
            layout: &layout,
            vertex: "vs_ground",
            fragment: Some("fs_ground"),
            buffers: &[],
            cull: None,
            depth_write: false,
            blend: Some(wgpu::BlendState::ALPHA_BLENDING),
            shadow: false,
        });
        // Both faces cast: branch ends may be open, and leaves are single cards.
        let shadow_bark = pipeline(ScenePipeline {
            label: "treesketch shadow bark",
            layout: &shadow_pipeline_layout,
            vertex: "vs_shadow",
            fragment: None,
            buffers: &mesh_buffers,
            cull: None,
            depth_write: true,
            blend: None,
            shadow: true,
        });
        let shadow_leaf = pipeline(ScenePipeline {
            label: "treesketch shadow leaf",
            layout: &shadow_pipeline_layout,
            vertex: "vs_shadow",
            fragment: Some("fs_shadow_leaf"),
            buffers: &mesh_buffers,
            cull: None,
            depth_write: true,
            blend: None,
            shadow: true,
        });
        let shadow_leaf_instanced = pipeline(ScenePipeline {
            label: "treesketch shadow leaf instanced",
            layout: &shadow_pipeline_layout,
            vertex: "vs_shadow_leaf",
            fragment: Some("fs_shadow_leaf"),
            buffers: &instanced_buffers,
            cull: None,
            depth_write: true,
            blend: None,
            shadow: true,
        });
        // The scan's points: one square of two triangles per point, from its position
        // alone (an instance).
        let point_attributes = wgpu::vertex_attr_array![0 => Float32x3];
        let point_buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: 12,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &point_attributes,
        })];
        let point_pipeline = pipeline(ScenePipeline {
            label: "treesketch scan points",
            layout: &layout,
            vertex: "vs_point",
            fragment: Some("fs_point"),
            buffers: &point_buffers,
            cull: None,
            depth_write: true,
            blend: None,
            shadow: false,
        });
        let (tpl_positions, tpl_normals, tpl_uvs) = leaf_template_vertices();
        let init = |label: &'static str, contents: &[u8], usage| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let template = [
            init(
                "treesketch leaf template positions",
                bytemuck::cast_slice(&tpl_positions),
                wgpu::BufferUsages::VERTEX,
            ),
            init(
                "treesketch leaf template normals",
                bytemuck::cast_slice(&tpl_normals),
                wgpu::BufferUsages::VERTEX,
            ),
            init("treesketch leaf template uvs", bytemuck::cast_slice(&tpl_uvs), wgpu::BufferUsages::VERTEX),
            init(
                "treesketch leaf template indices",
                bytemuck::cast_slice(&leaf_template().indices),
                wgpu::BufferUsages::INDEX,
            ),
        ];
        let vertex = wgpu::BufferUsages::VERTEX;
        let buffers = MeshBuffers {
            positions: AttributeBuffer::new(device, "treesketch positions", vertex),
            normals: AttributeBuffer::new(device, "treesketch normals", vertex),
            uvs: AttributeBuffer::new(device, "treesketch uvs", vertex),
            indices: AttributeBuffer::new(device, "treesketch indices", wgpu::BufferUsages::INDEX),
            leaves: AttributeBuffer::new(device, "treesketch leaf instances", vertex),
        };
        Self {
            tree,
            leaf,
            leaf_instanced,
            shadow_leaf_instanced,
            template,
            buffers,
            max_target: device.limits().max_texture_dimension_2d.clamp(1, 8192),
            instances: Vec::new(),
            ground,
            shadow_bark,
            shadow_leaf,
            leaf_bind_group,
            leaf_texture,
            leaf_uploaded: false,
            species: Species::Broadleaf,
            shadow,
            globals,
            bind_group,
            mesh: None,
            point_pipeline,
            points: AttributeBuffer::new(device, "treesketch scan points", vertex),
            point_count: 0,
            point_bounds: None,
            show_points: true,
            show_mesh: true,
            point_px: 3.0,
            target: None,
            sample_count,
            lighting: Lighting::default(),
        }
    }

    /// Uploads a mesh to draw (replacing the previous one); an empty mesh draws nothing.
    /// The shadow map is fitted to it and drawn again on the next render.
    ///
    /// Every buffer is checked against the device's `max_buffer_size` before any is
    /// created (256 MiB on many WebGL2 devices, where wgpu would otherwise raise a
    /// validation error, which panics unless the host catches it): a mesh that does not
    /// fit is refused with [`UploadError::TooLarge`] and the previous mesh stays drawn.
    pub fn set_mesh(&mut self, device: &wgpu::Device, mesh: &Mesh) -> Result<(), UploadError> {
        let leaves = leaf_bounds(mesh);
        let Some((lo, hi)) = scene_bounds_with(mesh, leaves) else {
            self.shadow.dirty = true;
            self.mesh = None;
            return Ok(());
        };
        let instanced = !mesh.leaf_instances.is_empty();
        let parts: Vec<(Material, std::ops::Range<u32>)> = if mesh.parts.is_empty() {
            vec![(Material::Bark, 0..mesh.indices.len() as u32)]
        } else {
            mesh.parts.iter().map(|p| (p.material, p.indices.clone())).collect()
        };
        // Leaves drawn as instances need neither their triangles nor, when they trail the
        // other parts (as the mesher writes them), their vertices.
        let parts: Vec<_> =
            parts.into_iter().filter(|(m, r)| !(r.is_empty() || instanced && *m == Material::Leaf)).collect();
        let used_vertices = if instanced {
            let kept = mesh.parts.iter().filter(|p| p.material != Material::Leaf);
            let end = kept.map(|p| p.vertices.end as usize).max().unwrap_or(0);
            let leaves_trail = mesh
                .parts
                .iter()
                .filter(|p| p.material == Material::Leaf)
                .all(|p| p.vertices.start as usize >= end);
            if leaves_trail && !mesh.parts.is_empty() { end } else { mesh.positions.len() }
        } else {
            mesh.positions.len()
        };
        let used_vertices = used_vertices.min(mesh.normals.len()).min(mesh.uvs.len());
        let index_end = parts.iter().map(|(_, r)| r.end as usize).max().unwrap_or(0).min(mesh.indices.len());
        let triangles = !parts.is_empty() && used_vertices > 0;
        let limit = device.limits().max_buffer_size;
        let sizes = [
            ("positions", if triangles { used_vertices * 12 } else { 0 }),
            ("normals", if triangles { used_vertices * 12 } else { 0 }),
            ("texture coordinates", if triangles { used_vertices * 8 } else { 0 }),
            ("indices", if triangles { index_end * 4 } else { 0 }),
            ("leaf placements", mesh.leaf_instances.len() * std::mem::size_of::<LeafInstance>()),
        ];
        if let Some(&(what, bytes)) = sizes.iter().find(|(_, bytes)| *bytes as u64 > limit) {
            return Err(UploadError::TooLarge { what, bytes: bytes as u64, limit });
        }
        self.shadow.dirty = true;
        self.mesh = None;
        let crown = Crown::with_bounds(mesh, (lo, hi), leaves);
        let b = &mut self.buffers;
        if triangles {
            b.positions.write(device, bytemuck::cast_slice(&mesh.positions[..used_vertices]));
            b.normals.write(device, bytemuck::cast_slice(&mesh.normals[..used_vertices]));
            b.uvs.write(device, bytemuck::cast_slice(&mesh.uvs[..used_vertices]));
            b.indices.write(device, bytemuck::cast_slice(&mesh.indices[..index_end]));
        }
        if instanced {
            self.instances.clear();
            self.instances.extend(mesh.leaf_instances.iter().map(LeafInstance::of));
            b.leaves.write(device, bytemuck::cast_slice(&self.instances));
        }
        if !triangles && !instanced {
            return Ok(());
        }
        self.mesh = Some(GpuMesh {
            vertices: if triangles { used_vertices as u32 } else { 0 },
            indices: if triangles { index_end as u32 } else { 0 },
            parts: if triangles { parts } else { Vec::new() },
            leaves: if instanced { mesh.leaf_instances.len() as u32 } else { 0 },
            bounds: (lo, hi),
            crown,
        });
        Ok(())
    }

    /// Uploads a scanned point cloud to draw as depth-coloured squares of `px` pixels
    /// (replacing the previous one; none draws nothing). Checked against the device's
    /// `max_buffer_size` as [`SceneRenderer::set_mesh`] checks a mesh: a cloud that does
    /// not fit is refused with [`UploadError::TooLarge`] and the previous one stays.
    pub fn set_points(&mut self, device: &wgpu::Device, points: &[Vec3], px: f32) -> Result<(), UploadError> {
        let bytes = std::mem::size_of_val(points) as u64;
        let limit = device.limits().max_buffer_size;
        if bytes > limit {
            return Err(UploadError::TooLarge { what: "scan points", bytes, limit });
        }
        let count = u32::try_from(points.len()).map_err(|_| UploadError::TooLarge {
            what: "scan points",
            bytes,
            limit,
        })?;
        let flat: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
        self.points.write(device, bytemuck::cast_slice(&flat));
        self.point_bounds = points.iter().fold(None, |acc, &p| grow(acc, p));
        self.point_count = count;
        self.point_px = if px.is_finite() { px.clamp(1.0, 16.0) } else { 3.0 };
        Ok(())
    }

    /// Whether the uploaded points are drawn.
    pub fn show_points(&mut self, show: bool) {
        self.show_points = show;
    }

    /// Whether the mesh is drawn, with its shadow (hidden, it stays uploaded): a scan's
    /// points can then be seen where the tree traced in them would cover them.
    pub fn show_mesh(&mut self, show: bool) {
        if show != self.show_mesh {
            self.show_mesh = show;
            self.shadow.dirty = true;
        }
    }

    /// Changes the lighting; a new sun direction redraws the shadow map on the next
    /// render.
    pub fn set_lighting(&mut self, lighting: Lighting) {
        if lighting.sun_dir() != self.lighting.sun_dir() {
            self.shadow.dirty = true;
        }
        self.lighting = lighting;
    }

    /// Chooses the species whose leaves and bark are drawn (the leaf texture is made
    /// and uploaded again on the next render when it changes).
    pub fn set_species(&mut self, species: Species) {
        if species != self.species {
            self.species = species;
            // The leaves cast their new outlines.
            self.leaf_uploaded = false;
            self.shadow.dirty = true;
        }
    }

    /// The species drawn.
    pub fn species(&self) -> Species {
        self.species
    }

    /// The current lighting.
    pub fn lighting(&self) -> Lighting {
        self.lighting
    }

    /// The crown ellipsoid of the current mesh, if any.
    pub fn crown(&self) -> Option<Crown> {
        self.mesh.as_ref().map(|m| m.crown)
    }

    /// The resolved colour texture of the last render, if any.
    pub fn target_texture(&self) -> Option<&wgpu::Texture> {
        self.target.as_ref().map(|t| &t.resolve)
    }

    /// A view of the resolved colour texture of the last render, if any.
    pub fn target_view(&self) -> Option<&wgpu::TextureView> {
        self.target.as_ref().map(|t| &t.resolve_view)
    }

    fn globals(&self, view: &View, size: [u32; 2]) -> Globals {
        let l = self.lighting;
        let sun = l.sun_dir();
        let (lo, hi) = self.mesh.as_ref().map_or((Vec3::ZERO, Vec3::ONE), |m| m.bounds);
        let fit = sun_view_proj(sun, lo, hi, self.shadow.size);
        let crown = match &self.mesh {
            Some(m) if l.crown_occlusion => m.crown,
            _ => Crown { centre: Vec3::ZERO, radii: Vec3::ONE, strength: 0.0 },
        };
        let reach = (hi.x.abs().max(lo.x.abs()).max(hi.z.abs()).max(lo.z.abs()) * 4.0).max(GROUND_EXTENT);
        let v4 = |v: Vec3, w: f32| v.extend(w).to_array();
        let (bark_colour, bark_pattern) = bark_look(self.species);
        Globals {
            view_proj: view.view_proj.to_cols_array_2d(),
            sun_view_proj: fit.view_proj.to_cols_array_2d(),
            eye: v4(view.eye, 1.0),
            sun_dir: v4(sun, 0.0),
            sun_colour: v4(Vec3::from(SUN_COLOUR), 0.0),
            sky: v4(Vec3::from(SKY), 0.0),
            bounce: v4(Vec3::from(BOUNCE), 0.0),
            bark: v4(Vec3::from(bark_colour), 1.0),
            bark_pattern,
            transmission: v4(l.leaf_transmission.max(Vec3::ZERO), 0.0),
            crown_centre: v4(crown.centre, crown.strength),
            crown_radii: v4(crown.radii, 0.0),
            shadow: [
                1.0 / self.shadow.size as f32,
                fit.texel * 1.5,
                fit.texel * 0.5 * fit.depth_per_metre,
                if l.shadows { 1.0 } else { 0.0 },
            ],
            ground: [0.0, 0.0, 0.0, reach],
            points: [2.0 / size[0].max(1) as f32, 2.0 / size[1].max(1) as f32, self.point_px, 0.0],
            points_depth: self.point_bounds.map_or([0.0, 1.0, 0.0, 0.0], |(lo, hi)| {
                // The nearest and farthest a point can be along the view: the bounding
                // box's corners' depths (clip w).
                let (mut near, mut far) = (f32::MAX, f32::MIN);
                for k in 0..8 {
                    let pick = |bit: usize, l: f32, h: f32| if k & bit == 0 { l } else { h };
                    let c = Vec3::new(pick(1, lo.x, hi.x), pick(2, lo.y, hi.y), pick(4, lo.z, hi.z));
                    let w = (view.view_proj * c.extend(1.0)).w;
                    (near, far) = (near.min(w), far.max(w));
                }
                [near.max(0.0), far, 0.0, 0.0]
            }),
        }
    }

    /// Records the scene into the offscreen target of `size` pixels (reallocated on
    /// size change), after the shadow map when the mesh or the sun changed. Returns
    /// `true` when the target was reallocated.
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        view: &View,
        size: [u32; 2],
    ) -> bool {
        // A view larger than the device's textures may be is drawn at the largest size
        // they allow (and shown scaled), not refused by validation.
        let size = [size[0].clamp(1, self.max_target), size[1].clamp(1, self.max_target)];
        let reallocated = self.target.as_ref().is_none_or(|t| t.size != size);
        if reallocated {
            self.target = Some(create_target(device, size, self.sample_count));
        }
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&self.globals(view, size)));
        if !self.leaf_uploaded {
            queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &self.leaf_texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                &leaf_rgba(self.species),
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(LEAF_WIDTH * 4),
                    rows_per_image: Some(LEAF_HEIGHT),
                },
                wgpu::Extent3d { width: LEAF_WIDTH, height: LEAF_HEIGHT, depth_or_array_layers: 1 },
            );
            self.leaf_uploaded = true;
        }
        if self.shadow.dirty {
            self.draw_shadow_map(encoder);
            self.shadow.dirty = false;
        }
        let Some(target) = self.target.as_ref() else { return reallocated };
        let (view_tex, resolve) = match &target.msaa {
            Some(msaa) => (msaa, Some(&target.resolve_view)),
            None => (&target.resolve_view, None),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("treesketch scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: view_tex,
                depth_slice: None,
                resolve_target: resolve,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(if self.lighting.sky {
                        CLEAR
                    } else {
                        wgpu::Color::TRANSPARENT
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth,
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
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_bind_group(1, &self.leaf_bind_group, &[]);
        pass.set_bind_group(2, &self.shadow.bind_group, &[]);
        if let Some(mesh) = self.mesh.as_ref().filter(|_| self.show_mesh) {
            self.draw_mesh(&mut pass, mesh, [&self.tree, &self.leaf, &self.leaf_instanced]);
        }
        if self.show_points
            && self.point_count > 0
            && let Some(points) = self.points.slice(u64::from(self.point_count) * 12)
        {
            pass.set_pipeline(&self.point_pipeline);
            pass.set_vertex_buffer(0, points);
            pass.draw(0..6, 0..self.point_count);
        }
        if self.lighting.ground {
            pass.set_pipeline(&self.ground);
            pass.draw(0..6, 0..1);
        }
        reallocated
    }

    /// The depth pass from the sun: bark and alpha-tested leaves into the shadow map
    /// (cleared to "nothing in the way" where there is no mesh).
    fn draw_shadow_map(&self, encoder: &mut wgpu::CommandEncoder) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("treesketch shadow"),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.shadow.view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        let Some(mesh) = self.mesh.as_ref().filter(|_| self.show_mesh) else { return };
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_bind_group(1, &self.leaf_bind_group, &[]);
        self.draw_mesh(&mut pass, mesh, [&self.shadow_bark, &self.shadow_leaf, &self.shadow_leaf_instanced]);
    }

    /// Draws the mesh's parts and its placed leaves with `[bark, leaf triangles, leaf
    /// instances]`.
    fn draw_mesh(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        mesh: &GpuMesh,
        pipelines: [&wgpu::RenderPipeline; 3],
    ) {
        let [bark, leaf, instanced] = pipelines;
        let b = &self.buffers;
        let v = u64::from(mesh.vertices);
        if let (Some(p), Some(n), Some(uv), Some(ix)) = (
            b.positions.slice(v * 12),
            b.normals.slice(v * 12),
            b.uvs.slice(v * 8),
            b.indices.slice(u64::from(mesh.indices) * 4),
        ) && mesh.vertices > 0
        {
            pass.set_vertex_buffer(0, p);
            pass.set_vertex_buffer(1, n);
            pass.set_vertex_buffer(2, uv);
            pass.set_index_buffer(ix, wgpu::IndexFormat::Uint32);
            for (material, range) in &mesh.parts {
                pass.set_pipeline(match material {
                    Material::Bark => bark,
                    Material::Leaf => leaf,
                });
                pass.draw_indexed(range.clone(), 0, 0..1);
            }
        }
        let size = std::mem::size_of::<LeafInstance>() as u64;
        if let Some(instances) = b.leaves.slice(u64::from(mesh.leaves) * size)
            && mesh.leaves > 0
        {
            pass.set_pipeline(instanced);
            for (slot, buffer) in self.template[..3].iter().enumerate() {
                pass.set_vertex_buffer(slot as u32, buffer.slice(..));
            }
            pass.set_vertex_buffer(3, instances);
            pass.set_index_buffer(self.template[3].slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..(LEAF_TRIANGLES * 3) as u32, 0, 0..mesh.leaves);
        }
    }

    /// Copies the last render into a mappable buffer; call [`Readback::map`] after the
    /// encoder has been submitted.
    pub fn read_pixels(&self, device: &wgpu::Device, encoder: &mut wgpu::CommandEncoder) -> Option<Readback> {
        let target = self.target.as_ref()?;
        let [w, h] = target.size;
        let padded =
            (w * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("treesketch readback"),
            size: u64::from(padded) * u64::from(h),
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &target.resolve,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        );
        Some(Readback { buffer, width: w, height: h, padded_row: padded })
    }
}

/// The shadow map texture (of [`shadow_map_size`] for the device), its comparison
/// sampler and their bind group.
fn shadow_map(device: &wgpu::Device) -> (wgpu::BindGroupLayout, ShadowMap) {
    let size = shadow_map_size(&device.limits());
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("treesketch shadow map"),
        size: wgpu::Extent3d { width: size, height: size, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: SHADOW_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        view_formats: &[],
    });
    let view = texture.create_view(&Default::default());
    // Lit where the receiver is no further from the sun than the nearest caster; linear
    // filtering makes each comparison a bilinear blend of four.
    let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("treesketch shadow"),
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        compare: Some(wgpu::CompareFunction::LessEqual),
        ..Default::default()
    });
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("treesketch shadow"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Depth,
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                count: None,
            },
        ],
    });
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("treesketch shadow"),
        layout: &layout,
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&view) },
            wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(&sampler) },
        ],
    });
    (layout, ShadowMap { size, view, bind_group, dirty: true })
}

/// The highest of 4 and 1 that the adapter supports for multisampling [`SCENE_FORMAT`]
/// and [`DEPTH_FORMAT`].
pub fn supported_sample_count(adapter: &wgpu::Adapter) -> u32 {
    let colour = adapter.get_texture_format_features(SCENE_FORMAT).flags;
    let depth = adapter.get_texture_format_features(DEPTH_FORMAT).flags;
    if colour.sample_count_supported(4) && depth.sample_count_supported(4) { 4 } else { 1 }
}

/// The leaf texture (filled on the first render), its sampler and bind group.
fn leaf_texture(device: &wgpu::Device) -> (wgpu::BindGroupLayout, wgpu::BindGroup, wgpu::Texture) {
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("treesketch leaf"),
        size: wgpu::Extent3d { width: LEAF_WIDTH, height: LEAF_HEIGHT, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba8UnormSrgb,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let view = texture.create_view(&Default::default());
    let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("treesketch leaf"),
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        ..Default::default()
    });
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("treesketch leaf"),
        entries: &texture_and_sampler(),
    });
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("treesketch leaf"),
        layout: &layout,
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&view) },
            wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(&sampler) },
        ],
    });
    (layout, bind_group, texture)
}

fn create_target(device: &wgpu::Device, size: [u32; 2], sample_count: u32) -> Target {
    let extent = wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 };
    let tex = |label, format, samples, usage| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: extent,
            mip_level_count: 1,
            sample_count: samples,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let resolve = tex(
        "treesketch scene colour",
        SCENE_FORMAT,
        1,
        wgpu::TextureUsages::RENDER_ATTACHMENT
            | wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_SRC,
    );
    let msaa = (sample_count > 1).then(|| {
        tex("treesketch scene msaa", SCENE_FORMAT, sample_count, wgpu::TextureUsages::RENDER_ATTACHMENT)
            .create_view(&Default::default())
    });
    let depth =
        tex("treesketch scene depth", DEPTH_FORMAT, sample_count, wgpu::TextureUsages::RENDER_ATTACHMENT)
            .create_view(&Default::default());
    let resolve_view = resolve.create_view(&Default::default());
    Target { size, msaa, resolve, resolve_view, depth }
}

/// Pixels copied out of the scene target, waiting to be mapped.
pub struct Readback {
    buffer: wgpu::Buffer,
    width: u32,
    height: u32,
    padded_row: u32,
}

/// An RGBA8 image (sRGB-encoded), rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 4` bytes.
    pub rgba: Vec<u8>,
}

impl Readback {
    /// Maps the buffer; `done` receives the image once the GPU has finished. On native,
    /// drive it with `device.poll(wgpu::PollType::wait_indefinitely())`; on the web the
    /// browser's event loop calls it.
    pub fn map(self, done: impl FnOnce(Result<Image, String>) + 'static + wgpu::WasmNotSend) {
        let Readback { buffer, width, height, padded_row } = self;
        let slice_buffer = buffer.clone();
        buffer.slice(..).map_async(wgpu::MapMode::Read, move |result| {
            let image = result.map_err(|e| e.to_string()).and_then(|()| {
                let data = slice_buffer.slice(..).get_mapped_range().map_err(|e| e.to_string())?;
                let mut rgba = Vec::with_capacity((width * height * 4) as usize);
                for row in 0..height as usize {
                    let start = row * padded_row as usize;
                    rgba.extend_from_slice(&data[start..start + width as usize * 4]);
                }
                drop(data);
                slice_buffer.unmap();
                Ok(Image { width, height, rgba })
            });
            done(image);
        });
    }
}

/// Draws the scene target into another render pass (the UI's), filling its viewport.
pub struct Blitter {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    params: wgpu::Buffer,
    bind_group: Option<wgpu::BindGroup>,
}

impl Blitter {
    /// A blit pipeline writing to `target_format` with `sample_count` samples.
    pub fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat, sample_count: u32) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("treesketch blit"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shaders/blit.wgsl").into()),
        });
        let [texture, sampler] = texture_and_sampler();
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("treesketch blit"),
            entries: &[
                texture,
                sampler,
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("treesketch blit"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("treesketch blit"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState {
                count: sample_count,
                mask: !0,
                alpha_to_coverage_enabled: false,
            },
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("treesketch blit"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let encode = if target_format.is_srgb() { 0.0f32 } else { 1.0 };
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("treesketch blit params"),
            contents: bytemuck::cast_slice(&[encode, 0.0, 0.0, 0.0]),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        Self { pipeline, layout, sampler, params, bind_group: None }
    }

    /// Points the blit at a new source texture (after the scene target was reallocated).
    pub fn set_source(&mut self, device: &wgpu::Device, source: &wgpu::TextureView) {
        self.bind_group = Some(device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("treesketch blit"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(source) },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(&self.sampler) },
                wgpu::BindGroupEntry { binding: 2, resource: self.params.as_entire_binding() },
            ],
        }));
    }

    /// Draws the source over the pass's current viewport.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>) {
        if let Some(bg) = &self.bind_group {
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, bg, &[]);
            pass.draw(0..3, 0..1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use treesketch_core::mesh::MeshPart;

    #[test]
    fn shadow_map_fits_webgl2() {
        assert_eq!(shadow_map_size(&wgpu::Limits::downlevel_webgl2_defaults()), 2048);
        let small =
            wgpu::Limits { max_texture_dimension_2d: 1024, ..wgpu::Limits::downlevel_webgl2_defaults() };
        assert_eq!(shadow_map_size(&small), 1024);
        assert_eq!(shadow_map_size(&wgpu::Limits::default()), SHADOW_MAP_MAX);
    }

    #[test]
    fn sun_projection_holds_the_tree_and_its_shadow() {
        let (lo, hi) = (Vec3::new(-2.0, 0.0, -1.5), Vec3::new(2.5, 6.0, 1.0));
        for sun in [Vec3::Y, Vec3::new(0.45, 0.8, 0.4), Vec3::new(-0.9, 0.3, 0.1), Vec3::new(0.0, 0.05, -1.0)]
        {
            let sun = sun.normalize();
            let fit = sun_view_proj(sun, lo, hi, 2048);
            let height = 6.0f32;
            for i in 0..8 {
                let c = Vec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                );
                let along = (c.y / sun.y).min(4.0 * height);
                for p in [c, c - sun * along, (c + lo) * 0.5] {
                    let q = fit.view_proj.project_point3(p);
                    assert!(q.x.abs() < 1.0 && q.y.abs() < 1.0, "{p} outside the map for sun {sun}: {q}");
                    assert!(q.z > 0.0 && q.z < 1.0, "{p} outside the depth range for sun {sun}: {q}");
                }
                // Nearer the sun is smaller depth.
                let near = fit.view_proj.project_point3(c);
                let far = fit.view_proj.project_point3(c - sun * 0.5);
                assert!(far.z > near.z);
                assert!(((far.z - near.z) - 0.5 * fit.depth_per_metre).abs() < 1e-4);
            }
            assert!(fit.texel > 0.0 && fit.texel < 0.05, "texel {}", fit.texel);
        }
    }

    /// A mesh of `leaves` unit leaf cards scattered in a 2 m cube above a 1 m trunk.
    fn tree(leaves: usize) -> Mesh {
        let mut m = Mesh::default();
        let quad = |m: &mut Mesh, c: Vec3, u: Vec3, v: Vec3| {
            let base = m.positions.len() as u32;
            for p in [c - u - v, c + u - v, c + u + v, c - u + v] {
                m.positions.push(p.to_array());
                m.normals.push(u.cross(v).normalize().to_array());
                m.uvs.push([0.0, 0.0]);
                m.tangents.push([1.0, 0.0, 0.0, 1.0]);
            }
            m.indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        };
        quad(&mut m, Vec3::new(0.0, 0.5, 0.0), Vec3::X * 0.1, Vec3::Y * 0.5);
        m.parts.push(MeshPart {
            name: "bark".into(),
            material: Material::Bark,
            indices: 0..6,
            vertices: 0..4,
        });
        for i in 0..leaves {
            let t = i as f32 * 0.618_034;
            let c = Vec3::new((t * 7.0).sin(), 2.0 + (t * 3.0).cos(), (t * 5.0).sin());
            quad(&mut m, c, Vec3::new(t.cos(), 0.0, t.sin()) * 0.05, Vec3::Y * 0.05);
        }
        if leaves > 0 {
            m.parts.push(MeshPart {
                name: "leaf".into(),
                material: Material::Leaf,
                indices: 6..m.indices.len() as u32,
                vertices: 4..m.positions.len() as u32,
            });
        }
        m
    }

    #[test]
    fn the_crown_is_the_leaves_and_darkens_with_their_number() {
        assert_eq!(Crown::of(&Mesh::default()), None);
        let sparse = Crown::of(&tree(20)).unwrap();
        let dense = Crown::of(&tree(2000)).unwrap();
        let denser = Crown::of(&tree(20000)).unwrap();
        // The ellipsoid is in the leaves' bounds, above the trunk.
        assert!(sparse.centre.distance(Vec3::new(0.0, 2.0, 0.0)) < 0.2, "{sparse:?}");
        assert!(sparse.radii.cmple(Vec3::splat(1.1)).all() && sparse.radii.cmpge(Vec3::splat(0.8)).all());
        assert!(sparse.strength > 0.0 && sparse.strength < dense.strength, "{sparse:?} {dense:?}");
        assert!(dense.strength < denser.strength || denser.strength == MAX_CROWN_OCCLUSION);
        assert!(denser.strength <= MAX_CROWN_OCCLUSION);
        // Without leaves the crown is the upper two thirds of the bark.
        let bare = Crown::of(&tree(0)).unwrap();
        assert!(bare.centre.distance(Vec3::new(0.0, 2.0 / 3.0, 0.0)) < 1e-5, "{bare:?}");
        assert!((bare.radii.y - 1.0 / 3.0).abs() < 1e-5 && bare.strength <= MAX_CROWN_OCCLUSION, "{bare:?}");
    }
}
