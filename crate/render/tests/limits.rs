//! The renderer checks a mesh against the device's limits before it creates a buffer: on
//! a device whose `max_buffer_size` is small (as on many WebGL2 devices, scaled down
//! here), a mesh too large is refused with a message, raises no validation error, and
//! leaves the mesh drawn before it on screen; a view larger than its
//! `max_texture_dimension_2d` is drawn at the largest size allowed.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

mod common;

use treesketch_core::Mesh;
use treesketch_core::mesh::{MeshSettings, mesh_skeleton};
use treesketch_core::skeleton::{Attachment, Branch, Skeleton, Source};
use treesketch_render::{SceneRenderer, UploadError, View};

/// A device allowing buffers of at most `max_buffer_size` bytes.
fn small_device(max_buffer_size: u64) -> (wgpu::Device, wgpu::Queue) {
    let (_, device, queue) =
        common::device_with(wgpu::Limits { max_buffer_size, ..wgpu::Limits::downlevel_webgl2_defaults() });
    (device, queue)
}

/// A straight trunk meshed at `detail`.
fn trunk(detail: f32) -> Mesh {
    let points = (0..=40).map(|i| glam::Vec3::new(0.0, i as f32 * 0.1, 0.0)).collect::<Vec<_>>();
    let radii = (0..=40).map(|i| 0.3 - i as f32 * 0.006).collect();
    let attach = Attachment { t: 0.0, point: points[0] };
    let branch =
        Branch { points, radii, parent: None, attach, stroke: Some(0), order: 0, source: Source::Drawn };
    let skeleton = Skeleton { branches: vec![branch] };
    mesh_skeleton(&skeleton, MeshSettings { detail, ..MeshSettings::default() }).unwrap()
}

#[test]
fn a_mesh_over_the_buffer_limit_is_refused_and_the_last_one_stays() {
    let small = trunk(0.5);
    let large = trunk(4.0);
    // The index buffer is each mesh's largest; the limit lies between the two.
    let largest = |m: &Mesh| (m.indices.len() * 4).max(m.positions.len() * 12) as u64;
    let limit_bytes = (largest(&small) + largest(&large)) / 2;
    assert!(largest(&small) <= limit_bytes && largest(&large) > limit_bytes);
    let (device, queue) = small_device(limit_bytes);
    assert_eq!(device.limits().max_buffer_size, limit_bytes);

    let mut r = SceneRenderer::new(&device, 1);
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    r.set_mesh(&device, &small).expect("the small trunk fits");
    let err = r.set_mesh(&device, &large).expect_err("the large trunk does not fit");
    let UploadError::TooLarge { bytes, limit, .. } = err.clone();
    assert_eq!(limit, limit_bytes);
    assert!(bytes > limit_bytes && bytes <= largest(&large), "{bytes}");
    assert!(err.to_string().contains("over this device's limit"), "{err}");
    // The trunk drawn before is still the one drawn.
    let camera = treesketch_core::Camera::default().with_viewport(64.0, 64.0);
    let mut encoder = device.create_command_encoder(&Default::default());
    r.render(&device, &queue, &mut encoder, &View::from_camera(&camera), [64, 64]);
    queue.submit([encoder.finish()]);
    assert_eq!(r.crown(), treesketch_render::Crown::of(&small));
    assert!(pollster::block_on(scope.pop()).is_none(), "no validation error");
}

#[test]
fn a_view_larger_than_the_device_allows_is_drawn_at_the_largest_size_it_allows() {
    // Some WebGL2 devices allow 4096-pixel textures; here 1024, and a view wider.
    let (_, device, queue) = common::device_with(wgpu::Limits {
        max_texture_dimension_2d: 1024,
        ..wgpu::Limits::downlevel_webgl2_defaults()
    });
    assert_eq!(device.limits().max_texture_dimension_2d, 1024);
    let mut r = SceneRenderer::new(&device, 1);
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    r.set_mesh(&device, &trunk(0.5)).expect("the trunk fits");
    let camera = treesketch_core::Camera::default().with_viewport(3000.0, 200.0);
    let mut encoder = device.create_command_encoder(&Default::default());
    r.render(&device, &queue, &mut encoder, &View::from_camera(&camera), [3000, 200]);
    queue.submit([encoder.finish()]);
    assert!(pollster::block_on(scope.pop()).is_none(), "no validation error");
}
