//! Golden-image test: the example oak rendered offscreen on the machine's wgpu adapter
//! (lavapipe, Mesa's CPU Vulkan driver, in CI) and compared with a committed PNG.
//!
//! Set `TREESKETCH_UPDATE_GOLDEN=1` to rewrite the golden image after an intended change,
//! then look at it before committing. Every run also writes the rendered image to
//! `target/golden/` for people to look at.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use std::path::{Path, PathBuf};

use treesketch_core::{Camera, Document, build};
use treesketch_render::{SceneRenderer, View, supported_sample_count};

const WIDTH: u32 = 400;
const HEIGHT: u32 = 300;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn device() -> (wgpu::Adapter, wgpu::Device, wgpu::Queue) {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: wgpu::Backends::VULKAN | wgpu::Backends::GL,
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    });
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
        .expect("no wgpu adapter: install mesa-vulkan-drivers (lavapipe) for offscreen rendering");
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("golden"),
        required_limits: wgpu::Limits::downlevel_webgl2_defaults(),
        ..Default::default()
    }))
    .expect("request_device");
    (adapter, device, queue)
}

fn render(doc: &Document, camera: Camera) -> treesketch_render::Image {
    let (adapter, device, queue) = device();
    eprintln!("adapter: {:?}", adapter.get_info());
    let built = build(doc).expect("example builds");
    let mut r = SceneRenderer::new(&device, supported_sample_count(&adapter));
    r.set_mesh(&device, &built.mesh);
    let mut encoder = device.create_command_encoder(&Default::default());
    r.render(
        &device,
        &queue,
        &mut encoder,
        &View::from_camera(&camera.with_viewport(WIDTH as f32, HEIGHT as f32)),
        [WIDTH, HEIGHT],
    );
    let readback = r.read_pixels(&device, &mut encoder).expect("rendered");
    queue.submit([encoder.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    readback.map(move |img| tx.send(img).unwrap());
    device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    rx.recv().unwrap().expect("mapped")
}

fn write_png(path: &Path, img: &treesketch_render::Image) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut enc = png::Encoder::new(file, img.width, img.height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(&img.rgba).unwrap();
}

fn read_png(path: &Path) -> treesketch_render::Image {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    assert_eq!(info.color_type, png::ColorType::Rgba);
    treesketch_render::Image { width: info.width, height: info.height, rgba: buf }
}

#[test]
fn oak_matches_golden() {
    let text = std::fs::read_to_string(repo().join("static/examples/oak.json")).unwrap();
    let doc = Document::from_json(&text).unwrap();
    let img = render(&doc, Camera::default());
    let target_dir =
        std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| repo().join("target"));
    write_png(&target_dir.join("golden/oak.png"), &img);

    // The tree is there: bark-coloured pixels in the middle column, sky at the top
    // corners, ground at the bottom.
    let px = |x: u32, y: u32| {
        let i = ((y * img.width + x) * 4) as usize;
        [img.rgba[i], img.rgba[i + 1], img.rgba[i + 2]]
    };
    let bark = (HEIGHT / 3..HEIGHT * 5 / 6).filter(|&y| {
        let [r, g, b] = px(WIDTH / 2, y);
        r > b && r < 140 && g < 110
    });
    assert!(bark.count() > 20, "trunk not visible in the centre column");
    let [r, g, b] = px(2, 2);
    assert!(b > r && b > g, "sky expected at the top-left corner, got {r},{g},{b}");

    let golden_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/oak.png");
    if std::env::var_os("TREESKETCH_UPDATE_GOLDEN").is_some() {
        write_png(&golden_path, &img);
        return;
    }
    let golden = read_png(&golden_path);
    assert_eq!((golden.width, golden.height), (img.width, img.height));
    let mut total = 0u64;
    let mut far = 0usize;
    for (a, b) in img.rgba.chunks(4).zip(golden.rgba.chunks(4)) {
        let d = (0..3).map(|k| (a[k] as i32 - b[k] as i32).unsigned_abs()).max().unwrap_or(0);
        total += u64::from(d);
        if d > 40 {
            far += 1;
        }
    }
    let pixels = (img.width * img.height) as f64;
    let mean = total as f64 / pixels;
    let far_fraction = far as f64 / pixels;
    assert!(
        mean < 2.0 && far_fraction < 0.005,
        "render differs from golden: mean {mean:.3}/255, {:.3}% pixels off by >40 (see target/golden/oak.png)",
        far_fraction * 100.0
    );
}
