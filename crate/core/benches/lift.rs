//! Lifting throughput (criterion): whole lifts of 10, 100 and 1,000 hand-like strokes
//! (the synthetic trees of `tests/support/synth.rs`, drawn from the front camera), and
//! adding one stroke to a 500-stroke tree with the incremental `Lifter` (the lift alone,
//! and the lift plus the full report).
//!
//! Run: `cargo bench -p treesketch-core --bench lift -- --warm-up-time 1 --measurement-time 3`

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

#[path = "../tests/support/synth.rs"]
mod synth;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use treesketch_core::lift;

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
    let (lifter, last, cam) = synth::append_case();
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
