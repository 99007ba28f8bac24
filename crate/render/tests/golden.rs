//! Golden-image test: the example oak rendered offscreen on the machine's wgpu adapter
//! (lavapipe, Mesa's CPU Vulkan driver, in CI) and compared with a committed PNG.
//!
//! Set `TREESKETCH_UPDATE_GOLDEN=1` to rewrite the golden image after an intended change
//! (`TREESKETCH_UPDATE_GOLDEN=1 cargo test -p treesketch-render --test golden`), then look
//! at `crate/render/tests/golden/oak.png` before committing. Every run also writes the
//! rendered image to `target/golden/` for people to look at. `WGPU_BACKEND=gl` renders
//! on wgpu's GL backend (the WebGL2 code path), which must match the same golden image.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

mod common;

use std::path::Path;

use common::{out_dir, px, read_png, repo, write_png};
use treesketch_core::{Camera, Document, build};
use treesketch_render::Lighting;

const WIDTH: u32 = 400;
const HEIGHT: u32 = 300;

#[test]
fn oak_matches_golden() {
    let text = std::fs::read_to_string(repo().join("static/examples/oak.json")).unwrap();
    let doc = Document::from_json(&text).unwrap();
    let built = build(&doc).expect("example builds");
    let img = common::render(&built.mesh, &Camera::default(), Lighting::default(), WIDTH, HEIGHT);
    write_png(&out_dir().join("oak.png"), &img);

    // The tree is there: bark-coloured pixels in the middle column, sky at the top
    // corners, ground at the bottom.
    let px = |x: u32, y: u32| px(&img, x, y);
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

/// The leaves drawn as instances of the template (the path every built mesh takes) look
/// like the same leaves drawn as the mesh's own triangles, and a mesh built with its
/// leaves only listed (the live preview's) draws exactly what the full mesh draws.
#[test]
fn instanced_leaves_draw_the_mesh_leaves() {
    let text = std::fs::read_to_string(repo().join("static/examples/oak.json")).unwrap();
    let doc = Document::from_json(&text).unwrap();
    let built = build(&doc).expect("example builds");
    assert!(!built.mesh.leaf_instances.is_empty());
    let camera = Camera::default();
    let instanced = common::render(&built.mesh, &camera, Lighting::default(), WIDTH, HEIGHT);
    let mut triangles = built.mesh.clone();
    triangles.leaf_instances.clear();
    let drawn = common::render(&triangles, &camera, Lighting::default(), WIDTH, HEIGHT);
    write_png(&out_dir().join("oak-leaf-triangles.png"), &drawn);
    let (mut total, mut far) = (0u64, 0usize);
    for (a, b) in instanced.rgba.chunks(4).zip(drawn.rgba.chunks(4)) {
        let d = (0..3).map(|k| (a[k] as i32 - b[k] as i32).unsigned_abs()).max().unwrap_or(0);
        total += u64::from(d);
        far += usize::from(d > 40);
    }
    let pixels = f64::from(WIDTH * HEIGHT);
    let (mean, far) = (total as f64 / pixels, far as f64 / pixels);
    assert!(mean < 0.5 && far < 0.001, "instanced and triangle leaves differ: mean {mean:.3}, far {far:.4}");

    let mut settings = treesketch_core::pipeline::mesh_settings_seeded(&doc.settings, doc.seed);
    settings.leaf_vertices = false;
    let listed = treesketch_core::mesh::mesh_skeleton_painted(
        &built.skeleton,
        settings,
        &treesketch_core::mesh::LeafPaint::from_document(&doc),
    )
    .unwrap();
    assert!(listed.leaves_unwritten());
    let preview = common::render(&listed, &camera, Lighting::default(), WIDTH, HEIGHT);
    assert!(preview.rgba == instanced.rgba, "a mesh without leaf vertices draws differently");
}
