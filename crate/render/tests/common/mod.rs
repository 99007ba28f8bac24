//! Offscreen rendering on the machine's wgpu adapter (lavapipe, Mesa's CPU Vulkan
//! driver, in CI), shared by the render tests. `WGPU_BACKEND=gl` picks the GL backend
//! instead (the code path WebGL2 takes).

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use std::path::{Path, PathBuf};

use treesketch_core::document::Species;
use treesketch_core::{Camera, Mesh};
use treesketch_render::{Image, Lighting, SceneRenderer, View, supported_sample_count};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Where tests write the images they render, for people to look at.
pub fn out_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("target"))
        .join("golden")
}

/// A device limited to what WebGL2 guarantees.
pub fn device() -> (wgpu::Adapter, wgpu::Device, wgpu::Queue) {
    device_with(wgpu::Limits::downlevel_webgl2_defaults())
}

/// A device with the given limits.
pub fn device_with(required_limits: wgpu::Limits) -> (wgpu::Adapter, wgpu::Device, wgpu::Queue) {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: std::env::var("WGPU_BACKEND")
            .map(|s| wgpu::Backends::from_comma_list(&s))
            .unwrap_or(wgpu::Backends::VULKAN | wgpu::Backends::GL),
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    });
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
        .expect("no wgpu adapter: install mesa-vulkan-drivers (lavapipe) for offscreen rendering");
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("render test"),
        required_limits,
        ..Default::default()
    }))
    .expect("request_device");
    (adapter, device, queue)
}

/// Renders `mesh` under `lighting` through `camera` into a `width × height` image.
pub fn render(mesh: &Mesh, camera: &Camera, lighting: Lighting, width: u32, height: u32) -> Image {
    render_species(mesh, camera, lighting, Species::Broadleaf, width, height)
}

/// [`render`] with the leaves and bark of `species`.
pub fn render_species(
    mesh: &Mesh,
    camera: &Camera,
    lighting: Lighting,
    species: Species,
    width: u32,
    height: u32,
) -> Image {
    let (adapter, device, queue) = device();
    eprintln!("adapter: {:?}", adapter.get_info());
    let mut r = SceneRenderer::new(&device, supported_sample_count(&adapter));
    r.set_species(species);
    r.set_mesh(&device, mesh).expect("the mesh fits the device");
    r.set_lighting(lighting);
    let mut encoder = device.create_command_encoder(&Default::default());
    let camera = camera.with_viewport(width as f32, height as f32);
    r.render(&device, &queue, &mut encoder, &View::from_camera(&camera), [width, height]);
    read_back(&r, &device, &queue, encoder)
}

/// Submits `encoder` with a copy of `r`'s last render, and waits for its pixels.
pub fn read_back(
    r: &SceneRenderer,
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    mut encoder: wgpu::CommandEncoder,
) -> Image {
    let readback = r.read_pixels(device, &mut encoder).expect("rendered");
    queue.submit([encoder.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    readback.map(move |img| tx.send(img).unwrap());
    device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    rx.recv().unwrap().expect("mapped")
}

/// The RGB of pixel `(x, y)`.
pub fn px(img: &Image, x: u32, y: u32) -> [u8; 3] {
    let i = ((y * img.width + x) * 4) as usize;
    [img.rgba[i], img.rgba[i + 1], img.rgba[i + 2]]
}

/// Rec. 709 luma of an sRGB-encoded pixel, 0..255 (a brightness to compare).
pub fn luma([r, g, b]: [u8; 3]) -> f32 {
    0.2126 * f32::from(r) + 0.7152 * f32::from(g) + 0.0722 * f32::from(b)
}

pub fn write_png(path: &Path, img: &Image) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut enc = png::Encoder::new(file, img.width, img.height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(&img.rgba).unwrap();
}

pub fn read_png(path: &Path) -> Image {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    assert_eq!(info.color_type, png::ColorType::Rgba);
    Image { width: info.width, height: info.height, rgba: buf }
}
