//! Growing (`docs/GROW.md`): the sketch L-system brush and example-based multiplication.
//!
//! Brush: the main axis projects onto the stroke, a longer stroke grows more steps, every
//! preset grows and exports a valid .glb, the same seed gives the same tree, no child
//! starts thicker than its parent, runaway rules fail cleanly. Multiplication: copies keep
//! the example's positions, angles and relative lengths; none leaves the hull; rolls
//! chosen by the distance field collide less than random rolls; propagation reaches the
//! next order; operations re-apply when the sketch changes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use glam::{Vec2, Vec3};
use treesketch_core::document::{Multiply, Operation};
use treesketch_core::error::{Error, GrowError};
use treesketch_core::grow::{self, Grower, PRESETS};
use treesketch_core::lift::Lifter;
use treesketch_core::lift::metrics::{NEAR_COLLISION_FRACTION, near_collisions_of};
use treesketch_core::lsystem::rng::SplitMix64;
use treesketch_core::pipeline::{self, BuildCache, build_incremental};
use treesketch_core::skeleton::{Skeleton, Source, point_at, polyline_length, radius_at};
use treesketch_core::{Document, Stroke, Tool, build, export};

fn out_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(std::env::var_os("TREESKETCH_GLB_OUT")?);
    std::fs::create_dir_all(&dir).unwrap();
    Some(dir)
}

/// A hand-like vertical stroke from the ground of `len` pixels.
fn trunk_points(len: f32) -> Vec<[f32; 2]> {
    let n = (len / 8.0) as usize + 2;
    (0..n)
        .map(|i| {
            let f = i as f32 / (n - 1) as f32;
            [400.0 + 6.0 * (f * 5.0).sin(), 560.0 - len * f]
        })
        .collect()
}

fn brush_doc(preset: &str, len: f32) -> Document {
    Document {
        strokes: vec![Stroke {
            tool: Tool::Lsystem,
            lsystem: Some(preset.to_owned()),
            points: trunk_points(len),
            ..Stroke::default()
        }],
        ..Document::default()
    }
}

fn distance_to_polyline(p: Vec2, pts: &[[f32; 2]]) -> f32 {
    pts.windows(2)
        .map(|w| {
            let (a, b) = (Vec2::from(w[0]), Vec2::from(w[1]));
            let ab = b - a;
            let u = ((p - a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
            p.distance(a + ab * u)
        })
        .fold(f32::INFINITY, f32::min)
}

fn no_child_thicker(s: &Skeleton) {
    for (i, b) in s.branches.iter().enumerate() {
        if let Some(p) = b.parent {
            let rp = radius_at(&s.branches[p], b.attach.t);
            assert!(b.radii[0] <= rp * 1.0001, "branch {i} starts at {} on a parent of {rp}", b.radii[0]);
        }
    }
}

#[test]
fn brush_main_axis_projects_onto_the_stroke() {
    for (name, _) in PRESETS {
        let doc = brush_doc(name, 420.0);
        let built = build(&doc).unwrap();
        let cam = doc.camera_for(&doc.strokes[0]);
        let axis = &built.skeleton.branches[0];
        assert_eq!(axis.stroke, Some(0));
        let worst = axis
            .points
            .iter()
            .map(|p| distance_to_polyline(cam.project(*p).unwrap(), &doc.strokes[0].points))
            .fold(0.0f32, f32::max);
        assert!(worst <= 3.0, "{name}: main axis {worst} px off the stroke");
        let grown = built.skeleton.branches.iter().filter(|b| b.source == Source::Brush).count();
        assert!(grown >= 20, "{name}: only {grown} branches grown");
        assert_eq!(built.grow.brushes.len(), 1);
        // every generated branch hangs (through its ancestors) off the stroke's branch
        for b in built.skeleton.branches.iter().skip(1) {
            let mut p = b.parent.unwrap();
            while let Some(q) = built.skeleton.branches[p].parent {
                p = q;
            }
            assert_eq!(p, 0);
        }
        no_child_thicker(&built.skeleton);
    }
}

#[test]
fn laterals_leave_the_axis_where_the_rules_put_them() {
    // Honda: one lateral per internode; internodes shrink by r1 = 0.9, so the k-th
    // lateral sits at Σ_{i<k} 0.9^i / Σ_{i<n} 0.9^i of the axis.
    let doc = brush_doc("honda", 420.0);
    let built = build(&doc).unwrap();
    let steps = built.grow.brushes[0].1;
    let total: f32 = (0..steps).map(|i| 0.9f32.powi(i as i32)).sum();
    let mut on_axis: Vec<f32> =
        built.skeleton.branches.iter().filter(|b| b.parent == Some(0)).map(|b| b.attach.t).collect();
    on_axis.sort_by(f32::total_cmp);
    assert_eq!(on_axis.len(), steps as usize - 1, "{on_axis:?}");
    for (k, t) in on_axis.iter().enumerate() {
        let want = (0..=k).map(|i| 0.9f32.powi(i as i32)).sum::<f32>() / total;
        assert!((t - want).abs() < 1e-3, "lateral {k} at {t}, rules say {want}");
    }
    // …at the rules' angle a0 = 45° from the axis
    let axis = &built.skeleton.branches[0];
    for b in built.skeleton.branches.iter().filter(|b| b.parent == Some(0)) {
        let s = b.attach.t * polyline_length(&axis.points);
        let ahead = point_at(&axis.points, (s + 0.05) / polyline_length(&axis.points));
        let behind = point_at(&axis.points, (s - 0.05).max(0.0) / polyline_length(&axis.points));
        let tangent = (ahead - behind).normalize();
        let dir = (b.points[1] - b.points[0]).normalize();
        let angle = tangent.dot(dir).clamp(-1.0, 1.0).acos().to_degrees();
        assert!((angle - 45.0).abs() < 6.0, "lateral at {angle}° from the axis");
    }
}

#[test]
fn longer_stroke_grows_more_steps() {
    let mut last = (0u32, 0usize);
    for len in [60.0, 140.0, 260.0, 420.0] {
        let built = build(&brush_doc("honda", len)).unwrap();
        let (_, steps, branches) = built.grow.brushes[0];
        assert!(
            steps > last.0 && branches > last.1,
            "{len} px: {steps} steps, {branches} branches after {last:?}"
        );
        last = (steps, branches);
    }
    // and the rules' n caps the development
    let built = build(&brush_doc("honda", 520.0)).unwrap();
    assert!(built.grow.brushes[0].1 <= 10);
}

#[test]
fn every_preset_exports_a_valid_glb() {
    for (name, _) in PRESETS {
        let built = build(&brush_doc(name, 380.0)).unwrap();
        let glb = export::to_glb(&built.mesh).unwrap();
        let (doc, buffers, _) = gltf::import_slice(&glb).unwrap();
        assert!(doc.meshes().count() >= 1 && !buffers.is_empty(), "{name}");
        if let Some(dir) = out_dir() {
            std::fs::write(dir.join(format!("brush-{name}.glb")), &glb).unwrap();
        }
    }
}

#[test]
fn same_seed_same_tree_and_the_cache_changes_nothing() {
    let stochastic = "n = 6\nω : A\np1 : A →(0.5) F[+A][-A]\np2 : A →(0.5) F[&A]/(120)[&A]A\n";
    let mut doc = brush_doc(stochastic, 400.0);
    let a = build(&doc).unwrap();
    let b = build(&doc).unwrap();
    assert_eq!(a.skeleton, b.skeleton);
    assert_eq!(export::to_glb(&a.mesh).unwrap(), export::to_glb(&b.mesh).unwrap());
    doc.seed = 99;
    let c = build(&doc).unwrap();
    assert_ne!(a.skeleton, c.skeleton, "the seed drives the stochastic rules");

    // A kept cache while the stroke grows point by point gives what a fresh build gives.
    let full = brush_doc("aono-kunii", 400.0);
    let mut cache = BuildCache::default();
    let mut doc = full.clone();
    for n in [4, 10, 20, 30, full.strokes[0].points.len()] {
        doc.strokes[0].points = full.strokes[0].points[..n].to_vec();
        let kept = build_incremental(&doc, &mut cache).unwrap();
        assert_eq!(kept.skeleton, build(&doc).unwrap().skeleton, "{n} points");
    }
}

#[test]
fn brush_params_override_the_rules() {
    let mut doc = brush_doc("honda", 420.0);
    let base = build(&doc).unwrap();
    doc.strokes[0].params = BTreeMap::from([("a0".to_owned(), 80.0)]);
    let wide = build(&doc).unwrap();
    assert_eq!(base.skeleton.branches.len(), wide.skeleton.branches.len());
    assert_ne!(base.skeleton, wide.skeleton);
    doc.strokes[0].params = BTreeMap::from([("n".to_owned(), 4.0)]);
    assert_eq!(build(&doc).unwrap().grow.brushes[0].1, 4);
    doc.strokes[0].params = BTreeMap::from([("internode".to_owned(), 0.2)]);
    assert!(build(&doc).unwrap().grow.brushes[0].1 >= base.grow.brushes[0].1);
}

fn fails(doc: &Document) -> Error {
    match build(doc) {
        Ok(b) => panic!("built {} branches", b.skeleton.branches.len()),
        Err(e) => e,
    }
}

#[test]
fn bad_rules_fail_with_a_clear_error() {
    let e = fails(&brush_doc("n = 3\nω : A\np1 : A → F(1[+A]", 300.0));
    let Error::Grow(GrowError::Rules { stroke: 0, .. }) = &e else { panic!("{e}") };
    assert!(e.to_string().contains("3:13"), "line:column of the fault: {e}");
    let e = fails(&brush_doc("willow", 300.0));
    assert!(e.to_string().contains("willow") && e.to_string().contains("honda"), "{e}");
    // runaway: exponential growth stops at the brush limits with an error, quickly
    let mut runaway = brush_doc("n = 40\nω : F\np1 : F → F[+F][-F]F", 600.0);
    runaway.strokes[0].params.insert("internode".into(), 0.01);
    let e = fails(&runaway);
    assert!(matches!(e, Error::Grow(GrowError::Rules { .. } | GrowError::TooManyBranches { .. })), "{e}");
    let e = fails(&brush_doc("n = 5\nω : A\np1 : A → +A", 300.0));
    assert!(matches!(e, Error::Grow(GrowError::NothingGrown { .. })), "{e}");
}

#[test]
fn brush_on_a_drawn_branch_grows_from_it() {
    let mut doc = Document::default();
    doc.strokes.push(Stroke { points: trunk_points(380.0), ..Stroke::default() });
    doc.strokes.push(Stroke {
        tool: Tool::Lsystem,
        lsystem: Some("sympodial".into()),
        points: vec![[402.0, 330.0], [450.0, 290.0], [500.0, 250.0], [560.0, 215.0], [620.0, 190.0]],
        ..Stroke::default()
    });
    let built = build(&doc).unwrap();
    assert_eq!(built.skeleton.branches[1].parent, Some(0));
    let grown: Vec<_> = built.skeleton.branches.iter().filter(|b| b.source == Source::Brush).collect();
    assert!(!grown.is_empty());
    assert!(grown.iter().all(|b| b.order >= 2 && b.stroke == Some(1)));
    no_child_thicker(&built.skeleton);
}

// ---------------------------------------------------------------- multiplication

/// A trunk, four bare branches and three children drawn on the first of them.
fn example_doc() -> Document {
    let line = |a: [f32; 2], b: [f32; 2]| {
        let n = 12;
        (0..=n)
            .map(|i| {
                let f = i as f32 / n as f32;
                [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f]
            })
            .collect::<Vec<_>>()
    };
    let mut doc = Document::default();
    let strokes = [
        line([400.0, 560.0], [400.0, 140.0]),
        line([400.0, 450.0], [570.0, 330.0]), // the example
        line([400.0, 400.0], [240.0, 300.0]),
        line([400.0, 330.0], [550.0, 230.0]),
        line([400.0, 270.0], [270.0, 190.0]),
        line([451.0, 414.0], [440.0, 350.0]), // its children
        line([493.0, 384.0], [530.0, 345.0]),
        line([535.0, 355.0], [560.0, 400.0]),
    ];
    for s in strokes {
        doc.strokes.push(Stroke { points: s, ..Stroke::default() });
    }
    doc
}

fn multiply(doc: &mut Document, example: usize, jitter: f32, propagate: bool) {
    let m = Multiply { example, targets: None, jitter };
    doc.operations.push(if propagate { Operation::Propagate(m) } else { Operation::Multiply(m) });
}

/// Unit tangent of a branch at parameter t.
fn tangent_at(points: &[Vec3], t: f32) -> Vec3 {
    let len = polyline_length(points);
    let d = 0.02 / len.max(1e-6);
    (point_at(points, (t + d).min(1.0)) - point_at(points, (t - d).max(0.0))).normalize()
}

#[test]
fn copies_keep_the_pattern() {
    let mut doc = example_doc();
    let plain = build(&doc).unwrap();
    for b in &plain.skeleton.branches[5..8] {
        assert_eq!(b.parent, Some(1), "the children attach to the example");
    }
    let jitter = 0.15;
    multiply(&mut doc, 1, jitter, false);
    let built = build(&doc).unwrap();
    let s = &built.skeleton;
    let r = &built.grow.operations[0];
    assert_eq!((r.example, r.pattern, r.targets + r.skipped), (1, 3, 3), "{r:?}");
    assert!(r.targets >= 2, "{r:?}");
    let ex = &s.branches[1];
    let ex_len = polyline_length(&ex.points);
    let pattern: Vec<(f32, f32, f32)> = s.branches[5..8]
        .iter()
        .map(|c| {
            let angle =
                tangent_at(&ex.points, c.attach.t).dot((c.points[1] - c.points[0]).normalize()).acos();
            (c.attach.t, angle.to_degrees(), polyline_length(&c.points) / ex_len)
        })
        .collect();
    let copies: Vec<_> = s.branches.iter().filter(|b| b.source == Source::Multiplied).collect();
    assert_eq!(copies.len(), 3 * r.targets);
    for (k, c) in copies.iter().enumerate() {
        let parent = &s.branches[c.parent.unwrap()];
        assert!(parent.stroke.is_some_and(|st| (2..=4).contains(&st)), "copies go on the bare branches");
        let (t, angle, rel) = pattern[k % 3];
        assert!((c.attach.t - t).abs() <= 0.1 * jitter + 1e-3, "position {} vs {t}", c.attach.t);
        let a = tangent_at(&parent.points, c.attach.t).dot((c.points[1] - c.points[0]).normalize()).acos();
        assert!((a.to_degrees() - angle).abs() < 3.0, "angle {} vs {angle}", a.to_degrees());
        let shrink = if r.shrunk > 0 { 0.8f32.powi(4) } else { 1.0 };
        let got = polyline_length(&c.points) / polyline_length(&parent.points);
        assert!(
            got <= rel * (1.0 + 0.2 * jitter) + 1e-3 && got >= rel * shrink * (1.0 - 0.2 * jitter) - 1e-3
        );
        assert_eq!(c.order, parent.order + 1);
    }
    no_child_thicker(s);
}

#[test]
fn copies_stay_in_the_hull_and_spread_better_than_random_rolls() {
    let mut doc = example_doc();
    // The copies' spread is measured alone: the twigs grown after them would swamp the
    // near-collision count (they are placed by the same field, after the copies).
    doc.settings.twigs.enabled = false;
    multiply(&mut doc, 1, 0.15, false);
    multiply(&mut doc, 1, 0.15, true);
    let lifter = Lifter::from_document(&doc).unwrap();
    let built = build(&doc).unwrap();
    let s = &built.skeleton;
    let copies: Vec<usize> =
        (0..s.branches.len()).filter(|&i| s.branches[i].source == Source::Multiplied).collect();
    assert!(copies.len() > 9, "{}", copies.len());
    for &i in &copies {
        for p in &s.branches[i].points {
            assert!(lifter.hull().excess(*p) <= 1e-4, "copy {i} leaves the hull at {p}");
        }
    }
    // Baseline: the same copies, each turned about its parent's axis by a random roll.
    let height = s.bounds().map(|(lo, hi)| hi.y - lo.y).unwrap();
    let thr = NEAR_COLLISION_FRACTION * height;
    let count = |sk: &Skeleton| {
        let polys: Vec<&[Vec3]> = sk.branches.iter().map(|b| b.points.as_slice()).collect();
        near_collisions_of(&polys, thr, 0.05 * height)
    };
    let ours = count(s);
    let mut worse = 0;
    let trials = 8;
    for seed in 0..trials {
        let mut rng = SplitMix64::new(seed);
        let mut random = s.clone();
        for &i in &copies {
            let b = &s.branches[i];
            let p = b.parent.unwrap();
            if s.branches[p].source == Source::Multiplied {
                continue; // moves with its root copy below
            }
            let axis = tangent_at(&s.branches[p].points, b.attach.t);
            let q = glam::Quat::from_axis_angle(axis, rng.next_f64() as f32 * std::f32::consts::TAU);
            let o = b.attach.point;
            // the copy and everything hanging off it
            let mut moved = vec![false; s.branches.len()];
            moved[i] = true;
            for j in i..s.branches.len() {
                if j > i && !s.branches[j].parent.is_some_and(|pp| moved[pp]) {
                    continue;
                }
                moved[j] = true;
                for pt in &mut random.branches[j].points {
                    *pt = o + q * (*pt - o);
                }
            }
        }
        if count(&random) >= ours {
            worse += 1;
        }
    }
    assert!(
        worse * 4 >= trials * 3,
        "random rolls beat the field in {} of {trials} trials ({ours} near-collisions)",
        trials - worse
    );
}

#[test]
fn propagation_reaches_the_next_order_and_operations_reapply() {
    let mut doc = example_doc();
    multiply(&mut doc, 1, 0.1, false);
    multiply(&mut doc, 1, 0.1, true);
    let built = build(&doc).unwrap();
    let r = &built.grow.operations[1];
    assert!(r.targets >= 6, "twigs go on the order-2 branches, drawn and copied: {r:?}");
    // Orders of the drawn and copied branches (the twigs grown on them go further).
    let max_order =
        built.skeleton.branches.iter().filter(|b| b.source != Source::Twig).map(|b| b.order).max().unwrap();
    assert_eq!(max_order, 3);
    // Change the sketch: the operations re-apply to the new strokes.
    doc.strokes[3].points.iter_mut().for_each(|p| p[1] -= 20.0);
    let again = build(&doc).unwrap();
    assert_eq!(again.grow.operations.len(), 2);
    assert_ne!(again.skeleton, built.skeleton);
    assert_eq!(build(&doc).unwrap().skeleton, again.skeleton, "deterministic");
    // Undo the operations: back to the drawn tree and its twigs.
    doc.operations.clear();
    let sk = build(&doc).unwrap().skeleton;
    assert!(sk.branches.iter().all(|b| matches!(b.source, Source::Drawn | Source::Twig)));
    assert!(sk.branches.iter().any(|b| b.source == Source::Twig));
}

#[test]
fn bad_operations_are_clear_errors() {
    let mut doc = example_doc();
    multiply(&mut doc, 3, 0.1, false); // stroke 3 has no children
    let e = build(&doc).unwrap_err();
    assert!(e.to_string().contains("no child"), "{e}");
    doc.operations[0] = Operation::Multiply(Multiply { example: 42, targets: None, jitter: 0.1 });
    assert!(build(&doc).unwrap_err().to_string().contains("42"));
    let json =
        r#"{"strokes":[{"points":[[1,2],[3,4]]}],"operations":[{"op":"multiply","example":0,"jitter":2}]}"#;
    assert!(Document::from_json(json).unwrap_err().to_string().contains("jitter"));
}

#[test]
fn multiplied_document_round_trips_and_lists_generated_branches() {
    let mut doc = example_doc();
    multiply(&mut doc, 1, 0.15, false);
    let back = Document::from_json(&doc.to_json()).unwrap();
    assert_eq!(back, doc);
    assert!(doc.to_json().contains("\"op\": \"multiply\""));
    let mut g = Grower::default();
    let lifter = Lifter::from_document(&doc).unwrap();
    let (sk, _) = pipeline::grow_skeleton(&doc, lifter.branches(), Some(lifter.hull()), &mut g).unwrap();
    assert!(sk.branches.iter().any(|b| b.source.is_generated()));
    let _ = grow::DEFAULT_PRESET;
}

#[test]
fn a_commit_copies_the_junctions_of_unchanged_branches_and_meshes_the_same() {
    // The brush-grown example, and a limb drawn from its trunk as the next edit.
    let mut doc = Document::from_json(include_str!("../../../static/examples/grown.json")).unwrap();
    let [x, y] = doc.strokes[0].points[doc.strokes[0].points.len() / 2];
    let last =
        Stroke { points: vec![[x, y], [x + 60.0, y - 40.0], [x + 120.0, y - 70.0]], ..Stroke::default() };
    let mut cache = BuildCache::default();
    let first = build_incremental(&doc, &mut cache).unwrap();
    let (copied, found) = cache.junctions.last_build();
    assert_eq!(copied, 0, "nothing to copy on a first build");
    assert!(found > 100, "{found} trims");
    cache.recycle(first);
    // The limb: most children are as they were.
    doc.strokes.push(last);
    let kept = build_incremental(&doc, &mut cache).unwrap();
    let (copied, found) = cache.junctions.last_build();
    assert!(copied > found && found > 0, "{copied} copied, {found} found");
    assert_eq!(kept.mesh, build(&doc).unwrap().mesh);
    cache.recycle(kept);
    // The same document again: every trim copied.
    let again = build_incremental(&doc, &mut cache).unwrap();
    let (copied, found) = cache.junctions.last_build();
    assert!(copied > 100 && found == 0, "{copied} copied, {found} found");
    assert_eq!(again.mesh, build(&doc).unwrap().mesh);
    cache.recycle(again);
    // Finer detail changes most curves (not the shortest twigs', on the fewest rings):
    // few copied, and the mesh is the fresh one.
    doc.settings.detail *= 1.5;
    let finer = build_incremental(&doc, &mut cache).unwrap();
    let (copied, found) = cache.junctions.last_build();
    assert!(copied < found / 4, "{copied} copied, {found} found");
    assert_eq!(finer.mesh, build(&doc).unwrap().mesh);
}

#[test]
fn a_leaf_setting_changed_copies_every_junction() {
    let mut doc = Document::from_json(include_str!("../../../static/examples/oak.json")).unwrap();
    let mut cache = BuildCache::default();
    let first = build_incremental(&doc, &mut cache).unwrap();
    cache.recycle(first);
    // A slider dragged: the same branches with other leaves.
    doc.settings.leaf_density *= 0.5;
    let thinner = build_incremental(&doc, &mut cache).unwrap();
    let (copied, found) = cache.junctions.last_build();
    assert!(copied > 500 && found == 0, "{copied} copied, {found} found");
    assert_eq!(thinner.mesh, build(&doc).unwrap().mesh);
}
