//! Growing workloads shared by the criterion bench `benches/grow.rs` and the
//! native-versus-wasm harness (`crate/bench`). Trigonometry goes through `libm` so that
//! both builds start from the same bytes.

#![allow(dead_code)]

use std::collections::BTreeMap;

use glam::{Vec2, Vec3};
use treesketch_core::document::{Multiply, Operation};
use treesketch_core::lift::Lifter;
use treesketch_core::lift::hull::Hull;
use treesketch_core::skeleton::{Attachment, Branch, Skeleton, Source};
use treesketch_core::{Document, Stroke, Tool};

/// A document whose only stroke is a ternary-tree brush stroke grown 8 steps (9,833
/// branches), and its lift.
pub fn brush_case() -> (Document, Lifter) {
    let points: Vec<[f32; 2]> =
        (0..60).map(|i| [400.0 + 8.0 * libm::sinf(i as f32 * 0.1), 560.0 - 7.0 * i as f32]).collect();
    let doc = Document {
        strokes: vec![Stroke {
            tool: Tool::Lsystem,
            lsystem: Some("ternary".to_owned()),
            params: BTreeMap::from([("n".to_owned(), 8.0), ("internode".to_owned(), 0.05)]),
            points,
            ..Stroke::default()
        }],
        ..Document::default()
    };
    let lifter = Lifter::from_document(&doc).expect("the brush stroke lifts");
    (doc, lifter)
}

/// A trunk with 500 bare branches in a spiral and one example branch with three
/// children, as a skeleton (branch `i` comes from stroke `i`), a document holding the
/// multiply operation, and a hull around it.
pub fn multiply_case() -> (Skeleton, Document, Hull) {
    let trunk: Vec<Vec3> = (0..=20).map(|i| Vec3::new(0.0, i as f32 * 0.5, 0.0)).collect();
    let mut branches = vec![Branch {
        points: trunk,
        radii: Vec::new(),
        parent: None,
        attach: Attachment { t: 0.0, point: Vec3::ZERO },
        stroke: Some(0),
        order: 0,
        source: Source::Drawn,
    }];
    let line =
        |from: Vec3, dir: Vec3, len: f32| (0..=8).map(|k| from + dir * (len * k as f32 / 8.0)).collect();
    for i in 0..501 {
        let t = 0.1 + 0.85 * i as f32 / 501.0;
        let a = i as f32 * 2.399_963;
        let from = Vec3::new(0.0, t * 10.0, 0.0);
        let dir = Vec3::new(libm::cosf(a), 0.6, libm::sinf(a)).normalize();
        branches.push(Branch {
            points: line(from, dir, 2.5 - 1.5 * t),
            radii: Vec::new(),
            parent: Some(0),
            attach: Attachment { t, point: from },
            stroke: Some(i + 1),
            order: 1,
            source: Source::Drawn,
        });
    }
    // Three children on branch 1 (the example).
    let ex = branches[1].points.clone();
    for (k, f) in [0.3f32, 0.55, 0.8].into_iter().enumerate() {
        let from = ex[0].lerp(ex[8], f);
        let dir = Vec3::new(0.2 * k as f32 - 0.2, 1.0, 0.3).normalize();
        branches.push(Branch {
            points: line(from, dir, 0.6),
            radii: Vec::new(),
            parent: Some(1),
            attach: Attachment { t: f, point: from },
            stroke: Some(502 + k),
            order: 2,
            source: Source::Drawn,
        });
    }
    let doc = Document {
        operations: vec![Operation::Multiply(Multiply { example: 1, targets: None, jitter: 0.15 })],
        ..Document::default()
    };
    let hull = Hull::new(Vec2::ZERO, 1.0).with_points(&[
        Vec2::new(0.0, 0.5),
        Vec2::new(3.0, 3.5),
        Vec2::new(7.0, 3.0),
        Vec2::new(11.5, 0.5),
    ]);
    (Skeleton { branches }, doc, hull)
}

/// The scene a person works on: the 29-stroke hand-drawn-like sketch (with its twigs and
/// leaves) and, drawn onto its trunk, a ternary-tree brush stroke that grows 8 steps
/// (about 9,800 branches), so the tree holds about 10,000 branches. Returns the document
/// before the brush stroke, the brush stroke (all its points) and a branch stroke to
/// commit afterwards.
pub fn interactive_case() -> (Document, Stroke, Stroke) {
    let doc = Document::from_json(include_str!("../../../../tests/sketches/sketch-29.json"))
        .expect("the sketch parses");
    let points: Vec<[f32; 2]> = (0..50)
        .map(|i| [404.0 + 3.0 * i as f32, 330.0 - 3.0 * i as f32 + 2.0 * libm::sinf(i as f32 * 0.3)])
        .collect();
    let brush = Stroke {
        tool: Tool::Lsystem,
        lsystem: Some("ternary".to_owned()),
        params: BTreeMap::from([("n".to_owned(), 8.0), ("internode".to_owned(), 0.05)]),
        points,
        ..Stroke::default()
    };
    let limb = Stroke {
        points: (0..24).map(|i| [401.0 - 6.0 * i as f32, 420.0 - 5.0 * i as f32]).collect(),
        ..Stroke::default()
    };
    (doc, brush, limb)
}

/// An empty mesh with the room of `m`'s arrays, its memory written once: the buffers of
/// the build before, which the app meshes the next build into (a clone of a mesh has
/// arrays only as long as their contents).
pub fn resident(m: &treesketch_core::Mesh) -> treesketch_core::Mesh {
    fn room<T: Clone + Default>(cap: usize) -> Vec<T> {
        let mut v = Vec::with_capacity(cap);
        v.resize(cap, T::default());
        v.clear();
        v
    }
    treesketch_core::Mesh {
        positions: room(m.positions.capacity()),
        normals: room(m.normals.capacity()),
        uvs: room(m.uvs.capacity()),
        tangents: room(m.tangents.capacity()),
        indices: room(m.indices.capacity()),
        leaf_instances: Vec::with_capacity(m.leaf_instances.capacity()),
        ..treesketch_core::Mesh::default()
    }
}
