//! Scans: reading, and the automatic trace, criterion.
//!
//! - `read/ply_binary_1m`: [`read_cloud`] of a binary PLY of 1,000,000 points,
//!   `read/las_1m`: of a LAS 1.2 file of the same points (point format 0, millimetres),
//!   and `read/xyz_text_100k`: of a text cloud of 100,000 (the file's bytes already in
//!   memory).
//! - `trace/auto_100k`: [`trace_auto`] on a synthetic scan of the sample tree from three
//!   scanners, about 100,000 points (the path `treesketch trace --auto` waits on before
//!   meshing), and `trace/auto_36k` on a sparser scan of it (about 36,000).
//! - `trace/finish_36k`: the twigs and radii after the trace ([`finish_traced`]).
//! - `stroke/index_1m`: the [`CloudIndex`] of a scan of about 1,000,000 points, made
//!   once when a scan is opened; `stroke/one_of_1m_indexed`: one trace stroke (over the
//!   trunk) through that indexed scan, its branch alone ([`trace_strokes_in`] without
//!   the fill: the culled projection, the band, the layers and the lift of one stroke:
//!   what a person waits on per stroke); `stroke/one_of_1m`: the same with the index
//!   made in the call ([`trace_strokes`], the command line's path); and
//!   `stroke/six_with_fill_36k`: six strokes over the trunk and limbs of the 36k-point
//!   scan, joined, with the automatic fill (the general path of `treesketch trace DOC`).
//!
//! Run: `cargo bench -p treesketch-core --bench scan -- --warm-up-time 1 --measurement-time 5`

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use treesketch_core::scan::read::{write_las, write_ply_binary};
use treesketch_core::scan::synth::{ScanSettings, sample_tree, scan_skeleton};
use treesketch_core::scan::{CloudIndex, StrokeSettings, trace_strokes, trace_strokes_in};
use treesketch_core::scan::{TraceSettings, finish_traced, read_cloud, trace_auto};
use treesketch_core::skeleton::Skeleton;
use treesketch_core::{Camera, Document, Stroke, Tool};

fn scan(spacing: f32) -> Vec<Vec3> {
    let tree = sample_tree();
    scan_skeleton(
        &tree,
        &ScanSettings { max_rays: 50_000_000, ..ScanSettings::around(&tree, 3, 10.0, spacing, 1) },
    )
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("read");
    g.sample_size(10);
    let million: Vec<[f32; 3]> = (0..1_000_000u32)
        .map(|i| [(i % 1000) as f32 * 0.01, (i / 1000) as f32 * 0.01, (i % 7) as f32])
        .collect();
    let ply = write_ply_binary(&million);
    g.bench_function("ply_binary_1m", |b| b.iter(|| read_cloud(black_box(&ply), 2_000_000).unwrap()));
    let wide: Vec<[f64; 3]> = million.iter().map(|p| p.map(f64::from)).collect();
    let las = write_las(&wide).unwrap();
    g.bench_function("las_1m", |b| b.iter(|| read_cloud(black_box(&las), 2_000_000).unwrap()));
    let text: String = million[..100_000].iter().map(|p| format!("{} {} {}\n", p[0], p[1], p[2])).collect();
    g.bench_function("xyz_text_100k", |b| {
        b.iter(|| read_cloud(black_box(text.as_bytes()), 2_000_000).unwrap())
    });
    g.finish();

    let settings = TraceSettings::default();
    let doc = Document::default();
    let dense = scan(0.006);
    let sparse = scan(0.01);
    eprintln!("scan: dense {} points, sparse {} points", dense.len(), sparse.len());
    let mut g = c.benchmark_group("trace");
    g.sample_size(10);
    g.bench_function("auto_100k", |b| {
        b.iter(|| trace_auto(black_box(&dense), &settings, &doc.settings).unwrap())
    });
    g.bench_function("auto_36k", |b| {
        b.iter(|| trace_auto(black_box(&sparse), &settings, &doc.settings).unwrap())
    });
    let traced = trace_auto(&sparse, &settings, &doc.settings).unwrap();
    g.bench_function("finish_36k", |b| {
        b.iter(|| {
            let mut t = traced.clone();
            finish_traced(&mut t, &doc, &sparse).unwrap();
            t
        })
    });
    g.finish();
}

/// Trace strokes over the trunk (front view) and the limbs (each from its side) of `tree`.
fn strokes(tree: &Skeleton, limbs: bool) -> Vec<Stroke> {
    let front = Camera { distance: 13.0, target: [0.0, 3.2, 0.0], ..Camera::default() };
    tree.branches
        .iter()
        .filter(|b| b.order == 0 || (limbs && b.order == 1))
        .map(|b| {
            let dir = *b.points.last().unwrap() - b.points[0];
            let side = |yaw: f32| Camera { yaw, ..front }.forward().dot(dir).abs();
            let yaw = if b.order == 0 {
                0.0
            } else {
                (0..72).map(|k| k as f32 * 5.0).min_by(|&a, &b| side(a).total_cmp(&side(b))).unwrap()
            };
            let camera = Camera { yaw, ..front };
            let points = b.points.iter().step_by(2).map(|&p| camera.project(p).unwrap().to_array()).collect();
            Stroke { points, tool: Tool::Trace, camera: Some(camera), ..Stroke::default() }
        })
        .collect()
}

fn bench_strokes(c: &mut Criterion) {
    let tree = sample_tree();
    let million = scan(0.0019);
    let sparse = scan(0.01);
    eprintln!("stroke: {} and {} points", million.len(), sparse.len());
    let one = Document { strokes: strokes(&tree, false), ..Document::default() };
    let six = Document { strokes: strokes(&tree, true), ..Document::default() };
    let alone = StrokeSettings { fill: None, ..StrokeSettings::default() };
    let mut g = c.benchmark_group("stroke");
    g.sample_size(10);
    g.bench_function("index_1m", |b| b.iter(|| CloudIndex::new(black_box(&million)).unwrap()));
    let index = CloudIndex::new(&million).unwrap();
    g.bench_function("one_of_1m_indexed", |b| {
        b.iter(|| trace_strokes_in(black_box(&index), &one, &alone).unwrap())
    });
    g.bench_function("one_of_1m", |b| b.iter(|| trace_strokes(black_box(&million), &one, &alone).unwrap()));
    g.bench_function("six_with_fill_36k", |b| {
        b.iter(|| trace_strokes(black_box(&sparse), &six, &StrokeSettings::default()).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench, bench_strokes);
criterion_main!(benches);
