//! wgpu renderer for treesketch: draws a [`Mesh`] lit over a ground into an offscreen
//! target, for the live preview (blitted into the UI by [`Blitter`]) and for snapshot
//! tests (read back with [`SceneRenderer::read_pixels`]).
//!
//! It only uses what WebGL2 offers (`wgpu::Limits::downlevel_webgl2_defaults`): uniform
//! buffers, vertex buffers, sampled textures (the leaf texture, the blit source), no
//! storage buffers. Bark is drawn with a procedural groove pattern; the leaf part of the
//! mesh ([`Material::Leaf`]) with a second pipeline that samples the same RGBA leaf
//! texture the exporter embeds (`treesketch_core::texture::leaf_rgba`), alpha-tested at
//! 0.5 like glTF's MASK mode, double-sided without culling.
//!
//! ```no_run
//! # async fn demo(device: wgpu::Device, queue: wgpu::Queue, mesh: treesketch_core::Mesh) {
//! use treesketch_render::{SceneRenderer, View};
//! let mut r = SceneRenderer::new(&device, 4);
//! r.set_mesh(&device, &mesh);
//! let mut encoder = device.create_command_encoder(&Default::default());
//! r.render(&device, &queue, &mut encoder, &View::from_camera(&treesketch_core::Camera::default()), [800, 600]);
//! queue.submit([encoder.finish()]);
//! # }
//! ```

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};
use treesketch_core::mesh::Material;
use treesketch_core::texture::{LEAF_HEIGHT, LEAF_WIDTH, leaf_rgba};
use treesketch_core::{Camera, Mesh};
use wgpu::util::DeviceExt as _;

/// Format of the offscreen scene target (linear shading, sRGB storage).
pub const SCENE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// Depth format.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth24Plus;
/// Background colour (linear).
pub const CLEAR: wgpu::Color = wgpu::Color { r: 0.52, g: 0.66, b: 0.84, a: 1.0 };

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

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    light_dir: [f32; 4],
    bark: [f32; 4],
    ground: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Vertex {
    position: [f32; 3],
    normal: [f32; 3],
    uv: [f32; 2],
}

struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    /// Index ranges and their materials, in drawing order.
    parts: Vec<(Material, std::ops::Range<u32>)>,
    /// Contact shadow centre (x, z) and radius.
    shadow: [f32; 3],
}

struct Target {
    size: [u32; 2],
    msaa: Option<wgpu::TextureView>,
    resolve: wgpu::Texture,
    resolve_view: wgpu::TextureView,
    depth: wgpu::TextureView,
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
    fragment: &'static str,
    buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
    cull: Option<wgpu::Face>,
    depth_write: bool,
    blend: Option<wgpu::BlendState>,
}

/// Draws a tree mesh and the ground into its own offscreen target.
pub struct SceneRenderer {
    tree: wgpu::RenderPipeline,
    leaf: wgpu::RenderPipeline,
    leaf_bind_group: wgpu::BindGroup,
    leaf_texture: wgpu::Texture,
    leaf_uploaded: bool,
    ground: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    mesh: Option<GpuMesh>,
    target: Option<Target>,
    sample_count: u32,
}

impl SceneRenderer {
    /// Creates the pipelines. `sample_count` is 1 or 4 (MSAA); pick what the adapter
    /// supports for [`SCENE_FORMAT`] (see [`supported_sample_count`]).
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
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("treesketch scene"),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let (leaf_layout, leaf_bind_group, leaf_texture) = leaf_texture(device);
        let leaf_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("treesketch leaf"),
            bind_group_layouts: &[Some(&bgl), Some(&leaf_layout)],
            immediate_size: 0,
        });
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2];
        let vertex_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attributes,
        };
        let multisample =
            wgpu::MultisampleState { count: sample_count, mask: !0, alpha_to_coverage_enabled: false };
        let pipeline = |spec: ScenePipeline<'_>| {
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
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(spec.depth_write),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample,
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(spec.fragment),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: SCENE_FORMAT,
                        blend: spec.blend,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh_buffers = [Some(vertex_layout)];
        let tree = pipeline(ScenePipeline {
            label: "treesketch tree",
            layout: &layout,
            vertex: "vs_tree",
            fragment: "fs_tree",
            buffers: &mesh_buffers,
            cull: Some(wgpu::Face::Back),
            depth_write: true,
            blend: None,
        });
        // Leaves are cards seen from both sides, alpha-tested in the shader.
        let leaf = pipeline(ScenePipeline {
            label: "treesketch leaf",
            layout: &leaf_pipeline_layout,
            vertex: "vs_tree",
            fragment: "fs_leaf",
            buffers: &mesh_buffers,
            cull: None,
            depth_write: true,
            blend: None,
        });
        // The ground fades out at its rim, so it blends and writes no depth.
        let ground = pipeline(ScenePipeline {
            label: "treesketch ground",
            layout: &layout,
            vertex: "vs_ground",
            fragment: "fs_ground",
            buffers: &[],
            cull: None,
            depth_write: false,
            blend: Some(wgpu::BlendState::ALPHA_BLENDING),
        });
        Self {
            tree,
            leaf,
            leaf_bind_group,
            leaf_texture,
            leaf_uploaded: false,
            ground,
            globals,
            bind_group,
            mesh: None,
            target: None,
            sample_count,
        }
    }

    /// Uploads a mesh to draw (replacing the previous one); an empty mesh draws nothing.
    pub fn set_mesh(&mut self, device: &wgpu::Device, mesh: &Mesh) {
        if mesh.indices.is_empty() {
            self.mesh = None;
            return;
        }
        let vertices: Vec<Vertex> = mesh
            .positions
            .iter()
            .zip(&mesh.normals)
            .zip(&mesh.uvs)
            .map(|((p, n), uv)| Vertex { position: *p, normal: *n, uv: *uv })
            .collect();
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("treesketch vertices"),
            contents: bytemuck::cast_slice(&vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("treesketch indices"),
            contents: bytemuck::cast_slice(&mesh.indices),
            usage: wgpu::BufferUsages::INDEX,
        });
        let shadow = match mesh.bounds() {
            Some((lo, hi)) => {
                let r = ((hi[0] - lo[0]).max(hi[2] - lo[2]) * 0.5).max(0.4);
                [(lo[0] + hi[0]) * 0.5, (lo[2] + hi[2]) * 0.5, r]
            }
            None => [0.0, 0.0, 1.0],
        };
        let parts = if mesh.parts.is_empty() {
            vec![(Material::Bark, 0..mesh.indices.len() as u32)]
        } else {
            mesh.parts.iter().map(|p| (p.material, p.indices.clone())).collect()
        };
        self.mesh = Some(GpuMesh { vertices, indices, parts, shadow });
    }

    /// The resolved colour texture of the last render, if any.
    pub fn target_texture(&self) -> Option<&wgpu::Texture> {
        self.target.as_ref().map(|t| &t.resolve)
    }

    /// A view of the resolved colour texture of the last render, if any.
    pub fn target_view(&self) -> Option<&wgpu::TextureView> {
        self.target.as_ref().map(|t| &t.resolve_view)
    }

    /// Records the scene into the offscreen target of `size` pixels (reallocated on
    /// size change). Returns `true` when the target was reallocated.
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        view: &View,
        size: [u32; 2],
    ) -> bool {
        let size = [size[0].clamp(1, 8192), size[1].clamp(1, 8192)];
        let reallocated = self.target.as_ref().is_none_or(|t| t.size != size);
        if reallocated {
            self.target = Some(create_target(device, size, self.sample_count));
        }
        let shadow = self.mesh.as_ref().map_or([0.0, 0.0, 1.0], |m| m.shadow);
        let globals = Globals {
            view_proj: view.view_proj.to_cols_array_2d(),
            eye: view.eye.extend(1.0).to_array(),
            light_dir: Vec3::new(0.45, 0.8, 0.4).normalize().extend(0.0).to_array(),
            bark: [0.24, 0.155, 0.09, 1.0],
            ground: [shadow[0], shadow[1], shadow[2], 14.0],
        };
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));
        if !self.leaf_uploaded {
            queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &self.leaf_texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                &leaf_rgba(),
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(LEAF_WIDTH * 4),
                    rows_per_image: Some(LEAF_HEIGHT),
                },
                wgpu::Extent3d { width: LEAF_WIDTH, height: LEAF_HEIGHT, depth_or_array_layers: 1 },
            );
            self.leaf_uploaded = true;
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
                ops: wgpu::Operations { load: wgpu::LoadOp::Clear(CLEAR), store: wgpu::StoreOp::Store },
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
        if let Some(mesh) = &self.mesh {
            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
            pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
            for (material, range) in &mesh.parts {
                match material {
                    Material::Bark => pass.set_pipeline(&self.tree),
                    Material::Leaf => {
                        pass.set_pipeline(&self.leaf);
                        pass.set_bind_group(1, &self.leaf_bind_group, &[]);
                    }
                }
                pass.draw_indexed(range.clone(), 0, 0..1);
            }
        }
        pass.set_pipeline(&self.ground);
        pass.draw(0..6, 0..1);
        reallocated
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
