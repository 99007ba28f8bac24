//! Lifting throughput (criterion): whole lifts of 10, 100 and 1,000 hand-like strokes
//! (the synthetic trees of `tests/support/synth.rs`, drawn from the front camera), and
//! adding one stroke to a 500-stroke tree with the incremental [`Lifter`] (the lift alone,
//! and the lift plus the full report).
//!
//! Run: `cargo bench -p treesketch-core --bench lift -- --warm-up-time 1 --measurement-time 3`

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

#[path = "../tests/support/synth.rs"]
mod synth;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use treesketch_core::lift::{self, Lifter};

fn whole(c: &mut Criterion) {
    let mut g = c.benchmark_group("lift_document");
    g.sample_size(10);
    for n in [10usize, 100, 1000] {
        let doc = synth::document(7, n);
        g.bench_function(format!("{n}_strokes"), |b| {
            b.iter(|| lift::lift_document(black_box(&doc)).unwrap())
        });
    }
    g.finish();
}

fn append(c: &mut Criterion) {
    let full = synth::document(8, 501);
    let mut base = full.clone();
    base.strokes.truncate(500);
    let lifter = Lifter::from_document(&base).unwrap();
    let last = full.strokes[500].clone();
    let cam = full.camera_for(&last);
    // make sure the measured push is the append path, not a full lift
    let mut probe = lifter.clone();
    probe.push_stroke(&last, cam).unwrap();
    assert_eq!(probe.full_lifts(), lifter.full_lifts(), "stroke 501 should append");
    let mut g = c.benchmark_group("lifter_push");
    g.sample_size(20);
    g.bench_function("one_stroke_onto_500", |b| {
        b.iter_batched(
            || lifter.clone(),
            |mut l| {
                l.push_stroke(black_box(&last), cam).unwrap();
                l
            },
            BatchSize::LargeInput,
        )
    });
    g.bench_function("one_stroke_onto_500_with_report", |b| {
        b.iter_batched(
            || lifter.clone(),
            |mut l| {
                l.push_stroke(black_box(&last), cam).unwrap();
                l.report()
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(benches, whole, append);
criterion_main!(benches);
