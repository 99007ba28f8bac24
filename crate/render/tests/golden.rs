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

/// Each species draws its own leaves and bark: the example oak with each species'
/// habit, against a render of nothing (the background) to find the tree's pixels. The
/// red oak's crown is red and orange where the broadleaf's has none; the pine's
/// needles are green (its sparser crown lets more sky through than the broadleaf's);
/// bare, the birch's trunk is far brighter than the broadleaf's. Every render is written to `target/golden/species-*.png`.
#[test]
fn each_species_draws_its_own_leaves_and_bark() {
    use treesketch_core::document::Species;
    let text = std::fs::read_to_string(repo().join("static/examples/oak.json")).unwrap();
    let oak = Document::from_json(&text).unwrap();
    let lighting = Lighting { ground: false, ..Lighting::default() };
    let camera = Camera::default();
    let background = common::render(&treesketch_core::Mesh::default(), &camera, lighting, WIDTH, HEIGHT);
    // The tree's pixels: (red share, mean luma of the trunk below the crown, green
    // share) over those that differ from the background.
    let look = |species: Species, leaves: bool| {
        let mut doc = oak.clone();
        doc.settings = species.habit(&doc.settings);
        doc.settings.leaves = leaves;
        let built = build(&doc).expect("example builds");
        let img = common::render_species(&built.mesh, &camera, lighting, species, WIDTH, HEIGHT);
        let name = format!("species-{}{}.png", species.name(), if leaves { "" } else { "-bare" });
        write_png(&out_dir().join(name), &img);
        let (mut n, mut red, mut green, mut trunk, mut luma) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for (i, (a, b)) in img.rgba.chunks(4).zip(background.rgba.chunks(4)).enumerate() {
            if (0..3).map(|k| (a[k] as i32 - b[k] as i32).abs()).max().unwrap_or(0) < 12 {
                continue;
            }
            let [r, g, bl] = [a[0], a[1], a[2]].map(f64::from);
            n += 1.0;
            red += f64::from(u8::from(r > g * 1.5 && r > bl * 1.5));
            green += f64::from(u8::from(g > r && g > bl));
            // The trunk: the lower sixth of the image.
            if i as u32 / WIDTH > HEIGHT * 5 / 6 - 20 {
                trunk += 1.0;
                luma += f64::from(common::luma([a[0], a[1], a[2]]));
            }
        }
        assert!(n > 2000.0 && trunk > 50.0, "{species:?}: only {n} pixels of tree, {trunk} of trunk");
        (red / n, luma / trunk, green / n)
    };
    let (broad_red, _, broad_green) = look(Species::Broadleaf, true);
    let (oak_red, _, oak_green) = look(Species::RedOak, true);
    assert!(broad_red < 0.02 && oak_red > 0.3, "red share: broadleaf {broad_red}, red oak {oak_red}");
    assert!(
        broad_green > 0.5 && oak_green < 0.1,
        "green share: broadleaf {broad_green}, red oak {oak_green}"
    );
    // (Its red-brown bark is its only red.)
    let (pine_red, _, pine_green) = look(Species::Pine, true);
    assert!(pine_red < 0.1 && pine_green > 0.5, "pine: red share {pine_red}, green share {pine_green}");
    let (_, bare_luma, _) = look(Species::Broadleaf, false);
    let (_, birch_luma, _) = look(Species::Birch, false);
    assert!(birch_luma > bare_luma * 1.4, "bare bark luma: birch {birch_luma}, broadleaf {bare_luma}");
    look(Species::Birch, true);
}
