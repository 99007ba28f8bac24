//! A scanned point cloud drawn as depth-coloured squares: each point covers about the
//! side in pixels it was given, the nearest points are drawn warm and the farthest cool,
//! a nearer point hides a farther one behind it, and points not shown draw nothing.
//! The image is written to `target/golden/points.png`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

mod common;

use common::{device, out_dir, px, read_back, write_png};
use glam::Vec3;
use treesketch_core::Camera;
use treesketch_render::{Image, Lighting, SceneRenderer, View, supported_sample_count};

const W: u32 = 200;
const H: u32 = 150;

fn render(points: &[Vec3], side: f32, show: bool) -> (Image, Camera) {
    let (adapter, device, queue) = device();
    let mut r = SceneRenderer::new(&device, supported_sample_count(&adapter));
    r.set_points(&device, points, side).expect("the points fit");
    r.show_points(show);
    r.set_lighting(Lighting { ground: false, ..Lighting::default() });
    let camera = Camera { distance: 10.0, target: [0.0, 1.0, 0.0], ..Camera::default() }
        .with_viewport(W as f32, H as f32);
    let mut encoder = device.create_command_encoder(&Default::default());
    r.render(&device, &queue, &mut encoder, &View::from_camera(&camera), [W, H]);
    (read_back(&r, &device, &queue, encoder), camera)
}

#[test]
fn points_are_squares_coloured_by_depth() {
    // A near point on the left, a far one on the right, and a farther one straight
    // behind the near one on the eye's ray.
    let near = Vec3::new(-1.5, 1.0, 2.0);
    let far = Vec3::new(2.0, 1.0, -2.0);
    let (img, camera) = render(&[near, far], 6.0, true);
    let behind = camera.eye() + (near - camera.eye()) * 1.8;
    let (img_behind, _) = render(&[near, far, behind], 6.0, true);
    write_png(&out_dir().join("points.png"), &img_behind);
    let at = |p: Vec3| camera.project(p).unwrap();
    let (n, f) = (at(near), at(far));
    let sky = px(&img, 2, 2);
    let [nr, _, nb] = colour_of(&img, n);
    let [fr, _, fb] = colour_of(&img, f);
    assert!(nr > nb + 80, "the near point is warm: {:?}", colour_of(&img, n));
    assert!(fb > fr + 60, "the far point is cool: {:?}", colour_of(&img, f));
    // About six pixels wide: the near point's row, counted where it differs from the sky
    // (an edge pixel partly covered counts too).
    let row = n.y.round() as u32;
    let wide = (0..W).filter(|&x| (x as f32 - n.x).abs() < 12.0 && px(&img, x, row) != sky).count();
    assert!((5..=8).contains(&wide), "the near point is {wide} pixels wide");
    // The point behind, the farthest of the three, is hidden by the near one: the pixel
    // stays warm.
    let [r, _, b] = colour_of(&img_behind, n);
    assert!(r > b + 80, "the nearer point is in front: {:?}", [r, b]);
    // Hidden, the points draw nothing.
    let (bare, _) = render(&[near, far], 6.0, false);
    assert_eq!(colour_of(&bare, n), sky);
    assert_eq!(colour_of(&bare, f), sky);
}

fn colour_of(img: &Image, q: glam::Vec2) -> [u8; 3] {
    px(img, q.x.round() as u32, q.y.round() as u32)
}
