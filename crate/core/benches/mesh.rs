//! Meshing and .glb export throughput (criterion); figures in `docs/GEOMETRY.md`.
//!
//! Skeletons are generated here: a tree grown breadth first, every branch a bent
//! 10-point polyline carrying four children, until it has `n` branches, with radii from
//! the pipe model (`assign_radii`); `n` is searched so the mesh (tubes and leaves at
//! the default settings) has about 10 k, 100 k and 1 M triangles.
//!
//! - `mesh_new/…`: skeleton → a new [`Mesh`] (`mesh_skeleton`) every iteration, allocated
//!   and dropped inside the timing; throughput in triangles. Not a cold process: the
//!   allocator may hand back memory the previous iteration freed, or map fresh pages
//!   (glibc returns large blocks to the kernel), depending on its thresholds, which move
//!   with what the process freed before (two .glb exports before the 100k timing made
//!   every iteration fault: 2.1 → 4.2 ms).
//! - `mesh_into/…`: skeleton → a kept [`Mesh`] (`mesh_skeleton_into`), its buffers
//!   reused from iteration to iteration: the steady state of an app that rebuilds the
//!   mesh every frame.
//! - `glb/…`: skeleton → mesh → .glb bytes, textures generated once outside the timing
//!   (`to_glb_with_textures`), as an app that caches them would.
//! - `glb_quantized/…`: the same with `to_glb_quantized` (`KHR_mesh_quantization`). The
//!   bench prints both files' sizes and the largest position error of the quantized one
//!   after all timings (so those allocations do not precede one).
//!
//! Run: `cargo bench -p treesketch-core --bench mesh -- --warm-up-time 1 --measurement-time 3`

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::Vec3;
use treesketch_core::export::{PositionGrid, to_glb_quantized, to_glb_with_textures};
use treesketch_core::lsystem::rng::SplitMix64;
use treesketch_core::mesh::{Mesh, MeshSettings, mesh_skeleton, mesh_skeleton_into};
use treesketch_core::skeleton::{
    Attachment, Branch, RadiusSettings, Skeleton, Source, assign_radii, point_at,
};
use treesketch_core::texture::Textures;

/// A tree of `n` branches grown breadth first.
fn tree(n: usize) -> Skeleton {
    let mut rng = SplitMix64::new(7);
    let mut rnd = move || rng.next_f64() as f32;
    let mut s = Skeleton::default();
    let polyline = |start: Vec3, dir: Vec3, len: f32, bend: Vec3| -> Vec<Vec3> {
        (0..10)
            .map(|k| {
                let t = k as f32 / 9.0;
                start + dir * (len * t) + bend * (len * 0.15 * t * t)
            })
            .collect()
    };
    s.branches.push(Branch {
        points: polyline(Vec3::ZERO, Vec3::Y, 6.0, Vec3::X),
        radii: Vec::new(),
        parent: None,
        attach: Attachment { t: 0.0, point: Vec3::ZERO },
        stroke: None,
        order: 0,
        source: Source::Turtle,
    });
    let mut next_parent = 0;
    while s.branches.len() < n {
        let parent = next_parent;
        next_parent += 1;
        for c in 0..4 {
            if s.branches.len() >= n {
                break;
            }
            let p = &s.branches[parent];
            let t = 0.3 + 0.17 * c as f32 + 0.05 * rnd();
            let point = point_at(&p.points, t);
            let axis = (p.points[9] - p.points[0]).normalize();
            let side = axis.any_orthonormal_vector();
            let angle = c as f32 * 2.4 + rnd();
            let radial = side * angle.cos() + axis.cross(side) * angle.sin();
            let dir = (axis * 0.6 + radial).normalize();
            let len = polyline_len(&p.points) * 0.55;
            let order = p.order + 1;
            s.branches.push(Branch {
                points: polyline(point, dir, len, Vec3::Y),
                radii: Vec::new(),
                parent: Some(parent),
                attach: Attachment { t, point },
                stroke: None,
                order,
                source: Source::Turtle,
            });
        }
    }
    assign_radii(&mut s, RadiusSettings { tip_radius: 0.01, taper: 0.02 });
    s
}

fn polyline_len(p: &[Vec3]) -> f32 {
    p.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// The smallest tree (by bisection on branch count) with at least `target` triangles.
fn tree_with_about(target: usize) -> (Skeleton, usize) {
    let tris = |n| mesh_skeleton(&tree(n), MeshSettings::default()).unwrap().triangle_count();
    let (mut lo, mut hi) = (1usize, 2usize);
    while tris(hi) < target {
        lo = hi;
        hi *= 2;
    }
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if tris(mid) < target { lo = mid } else { hi = mid }
    }
    (tree(hi), tris(hi))
}

const SIZES: [(&str, usize); 3] = [("10k", 10_000), ("100k", 100_000), ("1M", 1_000_000)];

fn bench(c: &mut Criterion) {
    let textures = Textures::generate(treesketch_core::document::Species::Broadleaf).unwrap();
    for (label, target) in SIZES {
        let (skeleton, tris) = tree_with_about(target);
        eprintln!("{label}: {} branches, {tris} triangles", skeleton.branches.len());
        let mut g = c.benchmark_group("mesh_new");
        g.throughput(Throughput::Elements(tris as u64));
        g.bench_function(label, |b| b.iter(|| mesh_skeleton(black_box(&skeleton), MeshSettings::default())));
        g.finish();
        let mut g = c.benchmark_group("mesh_into");
        g.throughput(Throughput::Elements(tris as u64));
        let mut kept = Mesh::default();
        g.bench_function(label, |b| {
            b.iter(|| {
                mesh_skeleton_into(black_box(&skeleton), MeshSettings::default(), &mut kept).unwrap();
                kept.indices.len()
            })
        });
        g.finish();
        let mut g = c.benchmark_group("glb");
        g.throughput(Throughput::Elements(tris as u64));
        g.bench_function(label, |b| {
            b.iter(|| {
                let mesh = mesh_skeleton(black_box(&skeleton), MeshSettings::default()).unwrap();
                to_glb_with_textures(&mesh, &textures).unwrap()
            })
        });
        g.finish();
        let mut g = c.benchmark_group("glb_quantized");
        g.throughput(Throughput::Elements(tris as u64));
        g.bench_function(label, |b| {
            b.iter(|| {
                let mesh = mesh_skeleton(black_box(&skeleton), MeshSettings::default()).unwrap();
                to_glb_quantized(&mesh, &textures).unwrap()
            })
        });
        g.finish();
    }
    // Sizes and errors after all timings: their allocations would otherwise precede a
    // timing and shift the allocator's thresholds (whether freed blocks go back to the
    // kernel), which `mesh_new` is sensitive to.
    for (label, target) in SIZES {
        let (skeleton, _) = tree_with_about(target);
        let mesh = mesh_skeleton(&skeleton, MeshSettings::default()).unwrap();
        let (plain, quantized) =
            (to_glb_with_textures(&mesh, &textures).unwrap(), to_glb_quantized(&mesh, &textures).unwrap());
        let grid = PositionGrid::covering(&mesh.positions).unwrap();
        let error = mesh
            .positions
            .iter()
            .flat_map(|&p| {
                let d = grid.dequantize(grid.quantize(p));
                (0..3).map(move |k| (d[k] - p[k]).abs())
            })
            .fold(0.0f32, f32::max);
        eprintln!(
            "{label}: .glb {} bytes, quantized {} bytes ({:.1} %), largest position error {:.4} mm (step {:.4} mm)",
            plain.len(),
            quantized.len(),
            100.0 * quantized.len() as f64 / plain.len() as f64,
            error * 1e3,
            grid.step * 1e3
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
