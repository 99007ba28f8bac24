//! Renders a document offscreen to a PNG, to look at a tree without a browser:
//!
//! ```text
//! cargo run -p treesketch-render --example snapshot -- DOC.json OUT.png [YAW_DEGREES]
//! ```
//!
//! The camera frames the tree from the default front view turned by `YAW_DEGREES`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a developer tool: fail loudly

use treesketch_core::{Camera, Document, build};
use treesketch_render::{SceneRenderer, View, supported_sample_count};

const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [doc_path, out, rest @ ..] = args.as_slice() else {
        eprintln!("usage: snapshot DOC.json OUT.png [YAW_DEGREES]");
        std::process::exit(2);
    };
    let yaw: f32 = rest.first().map_or(0.0, |s| s.parse().expect("yaw in degrees"));
    let doc = Document::from_json(&std::fs::read_to_string(doc_path).unwrap()).unwrap();
    let built = build(&doc).unwrap_or_else(|e| panic!("{doc_path}: {e}"));
    let (lo, hi) = built.skeleton.bounds().expect("a tree");
    let centre = (lo + hi) * 0.5;
    let size = (hi - lo).max_element().max(0.1);
    let camera = Camera { yaw, pitch: 8.0, distance: size * 1.9, target: centre.into(), ..Camera::default() }
        .with_viewport(WIDTH as f32, HEIGHT as f32);

    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: wgpu::Backends::VULKAN | wgpu::Backends::GL,
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    });
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
        .expect("no wgpu adapter: install mesa-vulkan-drivers (lavapipe)");
    let (device, queue) =
        pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor::default())).expect("device");
    let mut r = SceneRenderer::new(&device, supported_sample_count(&adapter));
    r.set_mesh(&device, &built.mesh);
    let mut encoder = device.create_command_encoder(&Default::default());
    r.render(&device, &queue, &mut encoder, &View::from_camera(&camera), [WIDTH, HEIGHT]);
    let readback = r.read_pixels(&device, &mut encoder).expect("rendered");
    queue.submit([encoder.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    readback.map(move |img| tx.send(img).unwrap());
    device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    let img = rx.recv().unwrap().expect("mapped");
    let file = std::io::BufWriter::new(std::fs::File::create(out).unwrap());
    let mut enc = png::Encoder::new(file, img.width, img.height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(&img.rgba).unwrap();
    println!("{out}: {} branches, {} triangles", built.skeleton.branches.len(), built.mesh.triangle_count());
}
