//! Lighting tests on small scenes built directly: the sun's shadow falls where it should
//! and nowhere else (no acne on sunlit bark), leaves lit from behind pass light through
//! unless something shades them, and both faces of a leaf are shaded alike.
//!
//! Each test renders the same scene twice with one lighting term changed and compares
//! pixels at points projected from the scene, so the margins measure that term alone.
//! The images are written to `target/golden/lighting-*.png`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

mod common;

use common::{luma, out_dir, px, render, write_png};
use glam::{Vec2, Vec3};
use treesketch_core::mesh::{Material, MeshPart};
use treesketch_core::{Camera, Mesh};
use treesketch_render::{Image, Lighting};

const WIDTH: u32 = 320;
const HEIGHT: u32 = 240;

/// Appends a quad `a b c d` (counter-clockwise seen from the side `normal` points to)
/// with UVs over the whole texture (`a` at the bottom left, glTF's v down).
fn quad(mesh: &mut Mesh, [a, b, c, d]: [Vec3; 4], normal: Vec3) {
    let base = mesh.positions.len() as u32;
    for (p, uv) in [(a, [0.0, 1.0]), (b, [1.0, 1.0]), (c, [1.0, 0.0]), (d, [0.0, 0.0])] {
        mesh.positions.push(p.to_array());
        mesh.normals.push(normal.to_array());
        mesh.uvs.push(uv);
        mesh.tangents.push([1.0, 0.0, 0.0, 1.0]);
    }
    mesh.indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
}

/// Marks everything added since `start_index`/`start_vertex` as one part.
fn part(mesh: &mut Mesh, material: Material, start_index: usize, start_vertex: usize) {
    mesh.parts.push(MeshPart {
        name: material.name().to_owned(),
        material,
        indices: start_index as u32..mesh.indices.len() as u32,
        vertices: start_vertex as u32..mesh.positions.len() as u32,
    });
}

/// A box of bark with outward normals.
fn bark_box(mesh: &mut Mesh, centre: Vec3, half: Vec3) {
    let (i0, v0) = (mesh.indices.len(), mesh.positions.len());
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            // Two axes spanning the face, ordered so (u × v) points along n.
            let (mut u, mut v) = (Vec3::ZERO, Vec3::ZERO);
            u[(axis + 1) % 3] = 1.0;
            v[(axis + 2) % 3] = 1.0;
            if sign < 0.0 {
                std::mem::swap(&mut u, &mut v);
            }
            let (c, u, v) = (centre + n * half, u * half, v * half);
            quad(mesh, [c - u - v, c + u - v, c + u + v, c - u + v], n);
        }
    }
    part(mesh, Material::Bark, i0, v0);
}

/// A faceted bark cylinder standing on the ground, smooth normals, no caps.
fn bark_cylinder(mesh: &mut Mesh, radius: f32, height: f32, segments: u32) {
    let (i0, v0) = (mesh.indices.len(), mesh.positions.len());
    for s in 0..=segments {
        let a = s as f32 / segments as f32 * std::f32::consts::TAU;
        let n = Vec3::new(a.sin(), 0.0, a.cos());
        for y in [0.0, height] {
            mesh.positions.push((n * radius + Vec3::Y * y).to_array());
            mesh.normals.push(n.to_array());
            mesh.uvs.push([s as f32 / segments as f32, 1.0 - y / height]);
            mesh.tangents.push([n.z, 0.0, -n.x, 1.0]);
        }
    }
    for s in 0..segments {
        let (b0, t0, b1, t1) = (2 * s, 2 * s + 1, 2 * s + 2, 2 * s + 3);
        mesh.indices.extend([b0, b1, t1, b0, t1, t0].map(|i| i + v0 as u32));
    }
    part(mesh, Material::Bark, i0, v0);
}

/// A 1 m leaf card in the plane z = 0 spanning x ∈ [−0.5, 0.5], y ∈ [0.5, 1.5]; its
/// front (normal, counter-clockwise side) faces +z, or −z when `flipped`.
fn leaf_card(mesh: &mut Mesh, flipped: bool) {
    let (i0, v0) = (mesh.indices.len(), mesh.positions.len());
    let corners = [
        Vec3::new(-0.5, 0.5, 0.0),
        Vec3::new(0.5, 0.5, 0.0),
        Vec3::new(0.5, 1.5, 0.0),
        Vec3::new(-0.5, 1.5, 0.0),
    ];
    quad(mesh, corners, if flipped { Vec3::NEG_Z } else { Vec3::Z });
    if flipped {
        let tri = mesh.indices.len() - 6;
        mesh.indices[tri..].copy_from_slice(&[0, 2, 1, 0, 3, 2].map(|i| i + v0 as u32));
    }
    part(mesh, Material::Leaf, i0, v0);
}

fn camera(target: Vec3, yaw: f32, pitch: f32, distance: f32) -> Camera {
    Camera { yaw, pitch, distance, target: target.to_array(), ..Camera::default() }
        .with_viewport(WIDTH as f32, HEIGHT as f32)
}

/// Mean luma of the 5×5 pixels around where `p` projects.
fn patch(img: &Image, camera: &Camera, p: Vec3) -> f32 {
    let c = camera.project(p).expect("in front of the camera");
    let (x, y) = (c.x.round() as i32, c.y.round() as i32);
    let mut sum = 0.0;
    for dy in -2..=2 {
        for dx in -2..=2 {
            let (x, y) = ((x + dx).clamp(0, WIDTH as i32 - 1), (y + dy).clamp(0, HEIGHT as i32 - 1));
            sum += luma(px(img, x as u32, y as u32));
        }
    }
    sum / 25.0
}

fn save(name: &str, img: &Image) {
    write_png(&out_dir().join(format!("lighting-{name}.png")), img);
}

#[test]
fn a_slab_shades_the_ground_on_the_side_away_from_the_sun() {
    // A bark slab 1.5 m up; the sun leans towards +x, so the shadow lies 0.75 m towards
    // −x. The ground at (−0.85, 0.3) is in it, its mirror image (0.85, 0.3) is not; the
    // scene is otherwise symmetric in x, so with shadows off the two match.
    let mut mesh = Mesh::default();
    bark_box(&mut mesh, Vec3::new(0.0, 1.5, 0.0), Vec3::new(0.5, 0.05, 0.5));
    let cam = camera(Vec3::ZERO, 0.0, 60.0, 6.0);
    let lit = Lighting { sun: Vec3::new(0.5, 1.0, 0.0), ..Lighting::default() };
    let on = render(&mesh, &cam, lit, WIDTH, HEIGHT);
    let off = render(&mesh, &cam, Lighting { shadows: false, ..lit }, WIDTH, HEIGHT);
    save("slab", &on);
    let (shaded, sunny) = (Vec3::new(-0.85, 0.0, 0.3), Vec3::new(0.85, 0.0, 0.3));
    let (s_on, l_on) = (patch(&on, &cam, shaded), patch(&on, &cam, sunny));
    let (s_off, l_off) = (patch(&off, &cam, shaded), patch(&off, &cam, sunny));
    eprintln!("shadows on: shaded {s_on:.1}, sunny {l_on:.1}; off: {s_off:.1}, {l_off:.1}");
    assert!((s_off - l_off).abs() < 2.0, "without shadows the ground is symmetric: {s_off:.1} vs {l_off:.1}");
    assert!((l_on - l_off).abs() < 2.0, "the sunny side is unchanged by shadows: {l_on:.1} vs {l_off:.1}");
    assert!(
        s_on < l_on - 30.0 && s_on < 0.75 * l_on,
        "the shadow darkens the ground: {s_on:.1} vs {l_on:.1}"
    );
    // The slab's own top faces the sun and is lit.
    let top = patch(&on, &cam, Vec3::new(0.0, 1.55, 0.0));
    let top_off = patch(&off, &cam, Vec3::new(0.0, 1.55, 0.0));
    assert!((top - top_off).abs() < 2.0, "the sunlit top is not self-shadowed: {top:.1} vs {top_off:.1}");
}

#[test]
fn sunlit_bark_has_no_shadow_acne() {
    // A coarse cylinder (12 facets, smooth normals: the worst case for self-shadowing)
    // with the sun behind the camera: every visible point within 35° of the front faces
    // the sun (N·L > 0.5) and nothing but itself lies between them, so each such pixel
    // must be the same with shadows on and off.
    let mut mesh = Mesh::default();
    bark_cylinder(&mut mesh, 0.3, 2.0, 12);
    let cam = camera(Vec3::new(0.0, 1.0, 0.0), 0.0, 10.0, 3.5);
    let lit = Lighting { sun: Vec3::new(0.3, 0.5, 1.0), ..Lighting::default() };
    let on = render(&mesh, &cam, lit, WIDTH, HEIGHT);
    let off = render(&mesh, &cam, Lighting { shadows: false, ..lit }, WIDTH, HEIGHT);
    save("cylinder", &on);
    let mut checked = 0;
    let mut worst = (0, Vec2::ZERO);
    for a in -7..=7 {
        let angle = (a as f32 * 5.0).to_radians();
        for h in 0..=30 {
            let p = Vec3::new(0.3 * angle.sin(), 0.2 + h as f32 * 0.05, 0.3 * angle.cos());
            let c = cam.project(p).unwrap();
            let (x, y) = (c.x.round() as u32, c.y.round() as u32);
            let (a, b) = (px(&on, x, y), px(&off, x, y));
            assert!(b[0] > b[2] + 10, "({x}, {y}) is bark: {b:?}");
            let d = (0..3).map(|k| a[k].abs_diff(b[k])).max().unwrap();
            if d > worst.0 {
                worst = (d, c);
            }
            checked += 1;
        }
    }
    assert!(checked > 400);
    assert!(worst.0 <= 3, "sunlit bark darkened by its own shadow: off by {} at {:?}", worst.0, worst.1);
}

/// Leaf pixels (differing from the sky in `reference`) and their mean luma in `img`.
fn leaf_luma(reference: &Image, img: &Image) -> (usize, f32) {
    let sky = px(reference, 1, 1);
    let mut n = 0;
    let mut sum = 0.0;
    for y in 0..HEIGHT {
        for x in 0..WIDTH {
            let p = px(reference, x, y);
            if (0..3).any(|k| p[k].abs_diff(sky[k]) > 12) {
                n += 1;
                sum += luma(px(img, x, y));
            }
        }
    }
    (n, sum / n.max(1) as f32)
}

#[test]
fn a_leaf_lit_from_behind_passes_light_unless_shaded() {
    // A leaf card facing the camera with the sun behind it: no direct light on the side
    // seen, so all the difference transmission makes is light through the leaf.
    let mut leaf = Mesh::default();
    leaf_card(&mut leaf, false);
    let cam = camera(Vec3::new(0.0, 1.0, 0.0), 0.0, 0.0, 2.5);
    let behind = Lighting { sun: Vec3::new(0.2, 0.4, -1.0), ground: false, ..Lighting::default() };
    let dark = Lighting { leaf_transmission: Vec3::ZERO, ..behind };
    let glow = render(&leaf, &cam, behind, WIDTH, HEIGHT);
    let plain = render(&leaf, &cam, dark, WIDTH, HEIGHT);
    save("leaf-back-lit", &glow);
    let (n, with) = leaf_luma(&plain, &glow);
    let (_, without) = leaf_luma(&plain, &plain);
    eprintln!("{n} leaf pixels: back-lit {with:.1}, without transmission {without:.1}");
    assert!(n > 2000, "the leaf is in view: {n} pixels");
    assert!(with > without + 20.0, "light through the leaf: {with:.1} vs {without:.1}");

    // A bark board between the leaf and the sun: the leaf is in its shadow, so no light
    // passes through it.
    let mut shaded = leaf.clone();
    bark_box(&mut shaded, Vec3::new(0.3, 1.6, -1.5), Vec3::new(1.0, 1.0, 0.05));
    let glow = render(&shaded, &cam, behind, WIDTH, HEIGHT);
    let plain_shaded = render(&shaded, &cam, dark, WIDTH, HEIGHT);
    save("leaf-back-lit-shaded", &glow);
    let (_, with) = leaf_luma(&plain, &glow);
    let (_, without) = leaf_luma(&plain, &plain_shaded);
    eprintln!("shaded leaf: back-lit {with:.1}, without transmission {without:.1}");
    assert!((with - without).abs() < 2.0, "no light through a shaded leaf: {with:.1} vs {without:.1}");
}

#[test]
fn a_leaf_seen_from_its_back_is_shaded_like_its_front() {
    // The same card, once facing the camera and once turned away (normal and winding
    // reversed), lit from the camera's side with no transmission: the face seen must be
    // shaded with its own normal either way.
    let cam = camera(Vec3::new(0.0, 1.0, 0.0), 0.0, 0.0, 2.5);
    let lighting = Lighting {
        sun: Vec3::new(0.3, 0.6, 1.0),
        leaf_transmission: Vec3::ZERO,
        ground: false,
        ..Lighting::default()
    };
    let mut front = Mesh::default();
    leaf_card(&mut front, false);
    let mut back = Mesh::default();
    leaf_card(&mut back, true);
    let a = render(&front, &cam, lighting, WIDTH, HEIGHT);
    let b = render(&back, &cam, lighting, WIDTH, HEIGHT);
    save("leaf-front", &a);
    save("leaf-back", &b);
    let (n, la) = leaf_luma(&a, &a);
    let (_, lb) = leaf_luma(&a, &b);
    // The sunlit leaf is brighter than ambient alone would make it.
    let unlit = render(&front, &cam, Lighting { sun: Vec3::new(0.3, 0.6, -1.0), ..lighting }, WIDTH, HEIGHT);
    let (_, dark) = leaf_luma(&a, &unlit);
    eprintln!("{n} leaf pixels: front {la:.1}, back {lb:.1}, sun behind {dark:.1}");
    assert!(n > 2000, "the leaf is in view: {n} pixels");
    assert!(la > dark + 20.0, "the sun lights the leaf: {la:.1} vs {dark:.1}");
    assert!((la - lb).abs() < 2.0, "back face shaded like the front: {lb:.1} vs {la:.1}");
}

#[test]
fn without_the_sky_and_the_ground_the_background_is_transparent_and_the_tree_opaque() {
    let mut mesh = Mesh::default();
    bark_cylinder(&mut mesh, 0.3, 2.0, 16);
    let cam = camera(Vec3::new(0.0, 1.0, 0.0), 0.0, 10.0, 5.0);
    let clear = Lighting { sky: false, ground: false, ..Lighting::default() };
    let img = render(&mesh, &cam, clear, WIDTH, HEIGHT);
    save("transparent", &img);
    let alpha = |p: Vec3| {
        let c = cam.project(p).unwrap();
        img.rgba[((c.y.round() as u32 * img.width + c.x.round() as u32) * 4 + 3) as usize]
    };
    assert_eq!(alpha(Vec3::new(0.0, 1.0, 0.0)), 255, "the trunk is opaque");
    assert_eq!(alpha(Vec3::new(1.5, 1.0, 0.0)), 0, "the sky beside it is clear");
    assert_eq!(img.rgba[3], 0, "the corner is clear");
    let opaque = img.rgba.chunks(4).filter(|p| p[3] == 255).count();
    let clear_px = img.rgba.chunks(4).filter(|p| p[3] == 0).count();
    assert!(opaque > 1000 && clear_px > opaque, "{opaque} opaque, {clear_px} clear");
    // With the sky, nothing is transparent.
    let sky = render(&mesh, &cam, Lighting { ground: false, ..Lighting::default() }, WIDTH, HEIGHT);
    assert!(sky.rgba.chunks(4).all(|p| p[3] == 255));
}
