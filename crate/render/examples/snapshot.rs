//! Renders a document offscreen to a PNG, to look at a tree without a browser:
//!
//! ```text
//! cargo run -p treesketch-render --example snapshot -- DOC.json OUT.png [YAW_DEGREES [ZOOM [HEIGHT [ACROSS]]]]
//! ```
//!
//! The camera frames the tree from the default front view turned by `YAW_DEGREES`,
//! `ZOOM` times closer (default 1), aimed at `HEIGHT` (0 the bottom of the tree's
//! bounds, 1 the top; default 0.5) and `ACROSS` (0 the bounds' smallest x, 1 the
//! largest; default 0.5), to look at a joint or a leaf up close.
//!
//! It draws the document's species. It prints the adapter and two frame times: the first frame after the mesh was set,
//! and the fastest and median of nine more (the cost of a frame while orbiting).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a developer tool: fail loudly

use treesketch_core::{Camera, Document, build};
use treesketch_render::{SceneRenderer, View, supported_sample_count};

const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [doc_path, out, rest @ ..] = args.as_slice() else {
        eprintln!("usage: snapshot DOC.json OUT.png [YAW_DEGREES [ZOOM [HEIGHT [ACROSS]]]]");
        std::process::exit(2);
    };
    let yaw: f32 = rest.first().map_or(0.0, |s| s.parse().expect("yaw in degrees"));
    let zoom: f32 = rest.get(1).map_or(1.0, |s| s.parse().expect("zoom factor"));
    let height: f32 = rest.get(2).map_or(0.5, |s| s.parse().expect("height in [0, 1]"));
    let across: f32 = rest.get(3).map_or(0.5, |s| s.parse().expect("across in [0, 1]"));
    let doc = Document::from_json(&std::fs::read_to_string(doc_path).unwrap()).unwrap();
    let built = build(&doc).unwrap_or_else(|e| panic!("{doc_path}: {e}"));
    let (lo, hi) = built.skeleton.bounds().expect("a tree");
    let mut centre = (lo + hi) * 0.5;
    centre.y = lo.y + (hi.y - lo.y) * height;
    centre.x = lo.x + (hi.x - lo.x) * across;
    let size = (hi - lo).max_element().max(0.1);
    let distance = size * 1.9 / zoom.max(0.01);
    let camera = Camera { yaw, pitch: 8.0, distance, target: centre.into(), ..Camera::default() }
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
    r.set_species(doc.settings.species);
    r.set_mesh(&device, &built.mesh).expect("the mesh fits the device");
    // The first frame after a new mesh does the mesh's one-off work; later frames show
    // what orbiting costs. Both are timed up to the pixels being read back.
    let mut frame = || {
        let start = std::time::Instant::now();
        let mut encoder = device.create_command_encoder(&Default::default());
        r.render(&device, &queue, &mut encoder, &View::from_camera(&camera), [WIDTH, HEIGHT]);
        let readback = r.read_pixels(&device, &mut encoder).expect("rendered");
        queue.submit([encoder.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        readback.map(move |img| tx.send(img).unwrap());
        device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
        (rx.recv().unwrap().expect("mapped"), start.elapsed())
    };
    let (_, first) = frame();
    let mut later = Vec::new();
    let mut img = None;
    for _ in 0..9 {
        let (i, t) = frame();
        later.push(t);
        img = Some(i);
    }
    let img = img.expect("rendered");
    later.sort();
    println!(
        "{:?} {}: first frame {:.1} ms, the next {}: fastest {:.1} ms, median {:.1} ms",
        adapter.get_info().backend,
        adapter.get_info().name,
        first.as_secs_f64() * 1e3,
        later.len(),
        later[0].as_secs_f64() * 1e3,
        later[later.len() / 2].as_secs_f64() * 1e3
    );
    let file = std::io::BufWriter::new(std::fs::File::create(out).unwrap());
    let mut enc = png::Encoder::new(file, img.width, img.height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(&img.rgba).unwrap();
    println!("{out}: {} branches, {} triangles", built.skeleton.branches.len(), built.mesh.triangle_count());
    if let Some(c) = r.crown() {
        println!("crown: centre {:.2}, radii {:.2}, occlusion strength {:.2}", c.centre, c.radii, c.strength);
    }
}
