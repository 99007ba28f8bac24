//! Document → .glb export of the oak example (`static/examples/oak.json`), criterion.
//!
//! - `oak/document_to_glb_cached`: build the document (`build`) and write the .glb
//!   with textures generated once outside the timing (`to_glb_with_textures`), as an
//!   app that keeps its [`Textures`] does.
//! - `oak/document_to_glb_generated`: the same, generating and encoding the textures on
//!   every export (`to_glb`).
//! - `oak/mesh_to_glb_cached`: only the export of the built mesh with kept textures,
//!   what the app's export button runs.
//! - `textures/generate`: [`Textures::generate`] alone for the broadleaf (the bark
//!   height field and the maps made from it, the leaf texture, PNG encoding), and
//!   `textures/generate_birch`, `_red_oak`, `_pine` for the other species (the pine's
//!   needle atlas measures distances to every needle of its shoot at each texel).
//!
//! Run: `cargo bench -p treesketch-core --bench export -- --warm-up-time 1 --measurement-time 3`

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use treesketch_core::export::{to_glb, to_glb_with_textures};
use treesketch_core::texture::Textures;
use treesketch_core::{Document, build};

fn oak() -> Document {
    Document::from_json(include_str!("../../../static/examples/oak.json")).unwrap()
}

fn bench(c: &mut Criterion) {
    let doc = oak();
    let textures = Textures::generate(treesketch_core::document::Species::Broadleaf).unwrap();
    let mesh = build(&doc).unwrap().mesh;
    assert_eq!(to_glb(&mesh).unwrap(), to_glb_with_textures(&mesh, &textures).unwrap());
    let mut g = c.benchmark_group("oak");
    g.sample_size(20);
    g.bench_function("document_to_glb_cached", |b| {
        b.iter(|| to_glb_with_textures(&build(black_box(&doc)).unwrap().mesh, &textures).unwrap())
    });
    g.bench_function("document_to_glb_generated", |b| {
        b.iter(|| to_glb(&build(black_box(&doc)).unwrap().mesh).unwrap())
    });
    g.bench_function("mesh_to_glb_cached", |b| {
        b.iter(|| to_glb_with_textures(black_box(&mesh), &textures).unwrap())
    });
    g.finish();
    let mut g = c.benchmark_group("textures");
    g.sample_size(20);
    g.bench_function("generate", |b| {
        b.iter(|| Textures::generate(treesketch_core::document::Species::Broadleaf).unwrap())
    });
    for species in &treesketch_core::document::Species::ALL[1..] {
        g.bench_function(format!("generate_{}", species.name()), |b| {
            b.iter(|| Textures::generate(black_box(*species)).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
