//! The lift against synthetic ground truth: seeded 3D trees drawn as hand-like strokes
//! from one or more cameras, lifted, and checked for what `docs/LIFT.md` asks of a lift —
//! the lifted branches project back onto the drawing, stay in the swept hull, spread out
//! in depth (fewer near-collisions than random depths on the same strokes) — plus
//! determinism, the incremental lifter's equality with the full lift, and bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/synth.rs"]
mod synth;

use treesketch_core::camera::Camera;
use treesketch_core::error::LiftError;
use treesketch_core::lift::{self, LiftedBranch, Lifter, SyncKind, metrics};
use treesketch_core::skeleton::point_at;
use treesketch_core::{Document, Stroke};

/// Fraction of lifted points whose projection lies within `px` of the drawn stroke.
fn fraction_on_strokes(doc: &Document, branches: &[LiftedBranch], px: f32) -> f32 {
    let (mut ok, mut all) = (0usize, 0usize);
    for b in branches {
        let drawn = &doc.strokes[b.stroke].points;
        for p in &b.points {
            let q = b.camera.project(*p).unwrap();
            all += 1;
            if synth::distance_to_stroke(q, drawn) <= px {
                ok += 1;
            }
        }
    }
    ok as f32 / all.max(1) as f32
}

#[test]
fn lifted_branches_project_onto_the_drawn_strokes() {
    for seed in [1, 2, 3] {
        let doc = synth::document(seed, 30);
        let (b, report) = lift::lift_document(&doc).unwrap();
        assert_eq!(b.len(), 30);
        let f = fraction_on_strokes(&doc, &b, 2.0);
        assert!(f >= 0.95, "seed {seed}: only {f} of the points within 2 px");
        assert!(report.metrics.max_reprojection_px < 0.01, "{:?}", report.metrics);
        // the invariant, exactly: each point is on its own cleaned point's view ray
        for br in &b {
            for (p, q) in br.points.iter().zip(&br.points_2d) {
                let again = br.camera.point_at_depth(*q, br.camera.depth_of(*p));
                assert!(again.distance(*p) < 1e-4 * br.camera.distance, "{p} vs {again}");
            }
        }
    }
}

#[test]
fn no_point_leaves_the_hull() {
    for seed in [4, 5, 6, 7] {
        let doc = synth::document(seed, 40);
        let lifter = Lifter::from_document(&doc).unwrap();
        let m = lifter.report().metrics;
        assert_eq!(m.hull_violations, 0, "seed {seed}: {m:?}");
        // and checked here directly, point by point, margin included
        for b in lifter.branches() {
            for p in &b.points {
                assert!(lifter.hull().excess(*p) <= 0.0, "seed {seed}: {p} outside");
            }
        }
        assert!(lifter.report().unfitted.is_empty(), "seed {seed}: {:?}", lifter.report().unfitted);
    }
}

/// Near-collisions (branch pairs closer than 3% of the tree's height away from their
/// bases) against random depth profiles from the search's own ranges on the same strokes,
/// same seeds; summed over five trees so one unlucky crossing does not decide.
#[test]
fn spreads_better_than_random_depths() {
    let n = std::env::var("NB").ok().and_then(|v| v.parse().ok()).unwrap_or(80);
    let (mut ours_total, mut random_total) = (0usize, 0.0f32);
    for seed in [11, 12, 13, 14, 15] {
        let doc = synth::document(seed, n);
        let (b, report) = lift::lift_document(&doc).unwrap();
        let m = &report.metrics;
        let thr = m.near_collision_m;
        let excl = metrics::BASE_EXCLUSION_FRACTION * m.tree_height_m;
        let ours = metrics::near_collisions(&b, thr, excl);
        assert_eq!(ours, m.near_collisions);
        let draws = 8;
        let random: usize = (0..draws)
            .map(|k| metrics::near_collisions(&synth::random_depths(&b, seed * 100 + k), thr, excl))
            .sum();
        let random_mean = random as f32 / draws as f32;
        eprintln!(
            "seed {seed}: near-collisions {ours} vs random depths {random_mean}; spread {} vs flat {}",
            m.spread_m, m.spread_flat_m
        );
        ours_total += ours;
        random_total += random_mean;
        // depth spreads the tips apart on the ground compared with the flat drawing
        assert!(m.spread_m > m.spread_flat_m * 1.2, "seed {seed}: {m:?}");
    }
    eprintln!("total: {ours_total} vs {random_total}");
    assert!(random_total >= 15.0, "baseline too small to compare: {random_total}");
    assert!(
        (ours_total as f32) <= 0.6 * random_total,
        "{ours_total} near-collisions vs {random_total} with random depths"
    );
}

#[test]
fn same_output_every_run() {
    let doc = synth::document(21, 60);
    let a = lift::lift_document(&doc).unwrap();
    let b = lift::lift_document(&doc).unwrap();
    assert_eq!(a, b);
    let c = Lifter::from_document(&doc).unwrap().into_parts();
    assert_eq!(a, c);
}

#[test]
fn incremental_lifter_equals_full_lift() {
    let full = synth::document(31, 60);
    let mut part = full.clone();
    part.strokes.truncate(10);
    let mut lifter = Lifter::from_document(&part).unwrap();
    let mut appended = 0;
    for n in 11..=full.strokes.len() {
        let mut doc = full.clone();
        doc.strokes.truncate(n);
        let before = lifter.full_lifts();
        let kind = lifter.sync(&doc).unwrap();
        if kind == SyncKind::Appended {
            appended += 1;
            assert_eq!(lifter.full_lifts(), before);
        }
        let expect = lift::lift_document(&doc).unwrap();
        assert_eq!(lifter.branches(), &expect.0[..], "after {n} strokes ({kind:?})");
        assert_eq!(lifter.report(), expect.1);
    }
    eprintln!("{appended} of 50 strokes appended without a full lift");
    assert!(appended > 0, "the incremental path was never taken");
    // an edited earlier stroke lifts everything again
    let mut edited = full.clone();
    edited.strokes[3].points[1][0] += 5.0;
    assert_eq!(lifter.sync(&edited).unwrap(), SyncKind::Relifted);
    assert_eq!(lifter.branches(), &lift::lift_document(&edited).unwrap().0[..]);
    assert_eq!(lifter.sync(&edited).unwrap(), SyncKind::Unchanged);
}

/// The live preview of a stroke being drawn: exactly the pushed lift when appending is
/// exact, the earlier branches held (and the new one still on its stroke, in the grown
/// hull) when the push lifts everything again; both cases are met.
#[test]
fn preview_equals_push_or_holds_the_earlier_branches() {
    let (mut exact, mut held) = (0, 0);
    for seed in [31, 32, 33] {
        let full = synth::document(seed, 40);
        let mut part = full.clone();
        part.strokes.truncate(1);
        let mut lifter = Lifter::from_document(&part).unwrap();
        for (si, s) in full.strokes.iter().enumerate().skip(1) {
            let camera = full.camera_for(s);
            let preview = lifter.preview_stroke(s, camera).unwrap();
            let before = lifter.clone();
            lifter.push_stroke(s, camera).unwrap();
            let appended = lifter.full_lifts() == before.full_lifts();
            assert_eq!(preview.held, !appended, "seed {seed}");
            let n = before.branches().len();
            if appended {
                exact += 1;
                assert_eq!(preview.branches, lifter.branches());
                assert_eq!(preview.report, lifter.report());
                assert_eq!(&preview.hull, lifter.hull());
            } else {
                held += 1;
                assert_eq!(&preview.branches[..n], before.branches());
                assert_eq!(&preview.hull, lifter.hull(), "the grown hull is the same");
            }
            let b = &preview.branches[n];
            assert_eq!(b.stroke, si);
            assert!(fraction_on_strokes(&full, std::slice::from_ref(b), 2.0) > 0.99, "seed {seed}");
            for p in &b.points {
                assert!(preview.hull.excess(*p) <= 0.0, "seed {seed}, stroke {si}: {p} outside");
            }
        }
    }
    eprintln!("previews: {exact} exact, {held} held");
    assert!(exact > 0 && held > 0, "{exact} exact, {held} held: a case was never met");
    // a preview under an unusable camera is an error, and the lifter is untouched
    let l = Lifter::from_document(&synth::document(31, 3)).unwrap();
    let bad = Camera { distance: f32::NAN, ..Camera::default() };
    let s = Stroke { points: vec![[400.0, 380.0], [500.0, 300.0]], ..Stroke::default() };
    assert!(matches!(l.preview_stroke(&s, bad), Err(LiftError::InvalidCamera { .. })));
}

/// The same equality over more trees, with every third stroke under a rotated camera
/// and a dot now and then, pushed one stroke at a time.
#[test]
fn incremental_equals_full_on_more_trees() {
    for seed in [32, 33, 34, 35] {
        let mut full = synth::document(seed, 36);
        let side = Camera { yaw: 50.0 + seed as f32, pitch: 15.0, ..Camera::default() };
        let truth = synth::tree(seed, 36);
        let mut rng = synth::Rng::new(seed + 7);
        for (i, s) in full.strokes.iter_mut().enumerate().skip(1) {
            if i % 3 == 0 {
                s.points = synth::draw(&mut rng, &side, &truth[i].points, 0.6, true);
                s.camera = Some(side);
            }
            if i % 11 == 0 {
                s.points.truncate(1);
            }
        }
        let mut first = full.clone();
        first.strokes.truncate(1);
        let mut lifter = Lifter::from_document(&first).unwrap();
        for n in 2..=full.strokes.len() {
            let s = &full.strokes[n - 1];
            lifter.push_stroke(s, full.camera_for(s)).unwrap();
            let mut doc = full.clone();
            doc.strokes.truncate(n);
            let (b, r) = lift::lift_document(&doc).unwrap();
            assert_eq!(lifter.branches(), &b[..], "seed {seed}, {n} strokes");
            assert_eq!(lifter.report(), r, "seed {seed}, {n} strokes");
        }
        eprintln!("seed {seed}: {} full lifts for {} pushes", lifter.full_lifts(), full.strokes.len() - 1);
    }
}

/// Strokes drawn under rotated cameras on the lifted tree, one after another as a person
/// would after orbiting, attach to it and lift under their own camera.
#[test]
fn strokes_from_several_views() {
    let mut doc = synth::document(41, 20);
    let mut lifter = Lifter::from_document(&doc).unwrap();
    let mut rng = synth::Rng::new(99);
    let views = [
        Camera { yaw: 70.0, pitch: 10.0, ..Camera::default() },
        Camera { yaw: -120.0, pitch: 25.0, ..Camera::default() },
    ];
    let mut attached_when_drawn = 0;
    for cam in views {
        for _ in 0..8 {
            let current = lifter.branches();
            let b = &current[1 + rng.index(current.len() - 1)];
            let base = point_at(&b.points, rng.range(0.3, 0.9));
            let az = rng.range(0.0, std::f32::consts::TAU);
            let dir = glam::Vec3::new(az.cos() * 0.8, 0.6, az.sin() * 0.8).normalize();
            let pts: Vec<glam::Vec3> = (0..12).map(|i| base + dir * (0.07 * i as f32)).collect();
            let drawn = synth::draw(&mut rng, &cam, &pts, 0.5, false);
            doc.strokes.push(Stroke { points: drawn, camera: Some(cam), ..Stroke::default() });
            lifter.sync(&doc).unwrap();
            attached_when_drawn += usize::from(lifter.branches().last().unwrap().parent.is_some());
        }
    }
    let (b, report) = lift::lift_document(&doc).unwrap();
    assert_eq!(lifter.branches(), &b[..]);
    assert_eq!(b.len(), 36);
    assert!(fraction_on_strokes(&doc, &b, 2.0) >= 0.95);
    assert!(report.metrics.max_reprojection_px < 0.01, "{:?}", report.metrics);
    assert_eq!(report.metrics.hull_violations, 0, "{:?}", report.metrics);
    let attached = b[20..].iter().filter(|x| x.parent.is_some()).count();
    eprintln!("side-view strokes attached: {attached_when_drawn} when drawn, {attached} in the final lift");
    assert!(attached >= 12, "only {attached} of 16 side-view strokes attached");
    for x in &b[20..] {
        assert_eq!(x.camera, doc.strokes[x.stroke].camera.unwrap());
    }
}

/// Every stroke attaches where the plain scan over the branches placed before it
/// ([`lift::find_attachment`], bounding spheres and all) says, bit for bit: the lifter
/// finds it through a grid of the branches' images. A crowd of limbs from one trunk, with
/// starts on and off the branches, near the canvas edge and beyond it, under two cameras
/// taken in turn (the grid is made again for each) and a snap radius of 25 px.
#[test]
fn attachments_are_the_plain_scans() {
    let mut rng = synth::Rng::new(7);
    let cams = [Camera::default(), Camera { yaw: 40.0, pitch: 15.0, ..Camera::default() }];
    let mut strokes =
        vec![Stroke { points: vec![[400.0, 545.0], [400.0, 330.0], [401.0, 115.0]], ..Stroke::default() }];
    for i in 0..400 {
        let (x, y) = match i % 10 {
            // near the canvas edge and beyond it
            0 => (rng.range(-40.0, 840.0), rng.range(-40.0, 20.0)),
            1 => (rng.range(780.0, 860.0), rng.range(0.0, 600.0)),
            _ => (400.0 + rng.range(-60.0, 60.0), rng.range(120.0, 540.0)),
        };
        let (dx, dy) = (rng.range(-90.0, 90.0), rng.range(-70.0, 10.0));
        let camera = (i % 50 >= 40).then_some(cams[1]);
        strokes.push(Stroke {
            points: vec![[x, y], [x + dx * 0.5, y + dy * 0.6], [x + dx, y + dy]],
            camera,
            ..Stroke::default()
        });
    }
    let mut doc = Document { strokes, ..Document::default() };
    doc.settings.snap_radius_px = 25.0;
    let (b, _) = lift::lift_document(&doc).unwrap();
    let mut attached = 0;
    for (i, br) in b.iter().enumerate() {
        let plain = lift::find_attachment(&b[..i], &br.camera, br.points_2d[0], 25.0);
        assert_eq!(br.parent, plain.map(|a| a.0), "branch {i}");
        if let Some((_, t, _)) = plain {
            assert_eq!(br.attach.t.to_bits(), t.to_bits(), "branch {i}");
            attached += 1;
        }
    }
    assert!(attached > 300, "the crowd should attach: {attached} of {}", b.len());
    assert!(b.len() > 350, "{} branches", b.len());
}

#[test]
fn bad_input_gives_errors_or_sane_results() {
    let trunk = vec![[400.0, 540.0], [401.0, 400.0], [399.0, 250.0]];
    let mk = |strokes: Vec<Vec<[f32; 2]>>| Document {
        strokes: strokes.into_iter().map(|points| Stroke { points, ..Stroke::default() }).collect(),
        ..Document::default()
    };
    // a one-point stroke is skipped
    let (b, r) = lift::lift_document(&mk(vec![trunk.clone(), vec![[400.0, 300.0]]])).unwrap();
    assert_eq!(b.len(), 1);
    assert_eq!(r.skipped, vec![1]);
    // a stroke starting on nothing becomes a new trunk on the ground
    let (b, _) = lift::lift_document(&mk(vec![trunk.clone(), vec![[700.0, 540.0], [700.0, 300.0]]])).unwrap();
    assert_eq!(b[1].parent, None);
    assert!(b[1].points[0].y.abs() < 1e-3);
    // 100,000 points in one stroke
    let huge: Vec<[f32; 2]> =
        (0..100_000).map(|i| [400.0 + (i as f32 * 0.003).sin() * 80.0, 380.0 - i as f32 * 0.002]).collect();
    let (b, r) = lift::lift_document(&mk(vec![trunk.clone(), huge])).unwrap();
    assert_eq!(b.len(), 2);
    assert!(b[1].points.len() <= lift::MAX_CLEAN_POINTS);
    assert!(r.metrics.max_reprojection_px < 0.01);
    // NaN and infinite coordinates (lift is also reached without validation): dropped
    let (b, _) = lift::lift_document(&mk(vec![
        trunk.clone(),
        vec![[400.0, 380.0], [f32::NAN, 300.0], [f32::INFINITY, 1.0], [520.0, 260.0]],
        vec![[f32::NAN, f32::NAN], [f32::NEG_INFINITY, 0.0]],
    ]))
    .unwrap();
    assert_eq!(b.len(), 2);
    assert!(b.iter().all(|x| x.points.iter().all(|p| p.is_finite())));
    assert_eq!(
        lift::lift_document(&mk(vec![vec![[f32::NAN, 1.0], [f32::NAN, 2.0]]])).unwrap_err(),
        LiftError::NothingUsable { strokes: 1 }
    );
    // validation names the point first
    let mut d = mk(vec![trunk.clone(), vec![[1.0, f32::NAN], [3.0, 4.0]]]);
    assert!(treesketch_core::build(&d).is_err());
    // a broken camera is an error, not a panic
    d.strokes[1].camera = Some(Camera { distance: f32::NAN, ..Camera::default() });
    assert_eq!(lift::lift_document(&d).unwrap_err(), LiftError::InvalidCamera { stroke: 1 });
    let mut l = Lifter::from_document(&mk(vec![trunk.clone()])).unwrap();
    let before = l.branches().to_vec();
    let bad = Camera { fov_y: f32::INFINITY, ..Camera::default() };
    assert!(
        l.push_stroke(&Stroke { points: vec![[400.0, 380.0], [500.0, 300.0]], ..Stroke::default() }, bad)
            .is_err()
    );
    assert_eq!(l.branches(), &before[..]);
    // extreme but valid cameras: straight down, very close, very wide
    for cam in [
        Camera { pitch: 89.0, ..Camera::default() },
        Camera { pitch: -60.0, distance: 0.5, ..Camera::default() },
        Camera { fov_y: 170.0, ..Camera::default() },
    ] {
        let mut d = mk(vec![trunk.clone()]);
        d.strokes.push(Stroke {
            points: vec![[400.0, 380.0], [300.0, 300.0], [250.0, 200.0]],
            camera: Some(cam),
            ..Stroke::default()
        });
        match lift::lift_document(&d) {
            Ok((b, r)) => {
                assert!(b.iter().all(|x| x.points.iter().all(|p| p.is_finite())));
                assert!(r.metrics.max_reprojection_px < 0.5, "{cam:?}: {:?}", r.metrics);
            }
            Err(e) => assert!(matches!(e, LiftError::Unprojectable { .. }), "{e}"),
        }
    }
}
