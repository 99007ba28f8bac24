//! Synthetic scans: a known tree ray-cast from one and from three scanner positions
//! (occlusion by the branches, 5 mm range noise, 10 % of returns lost, 1 % outliers),
//! traced with no strokes, and the trace measured against the truth; and scan files
//! written by another implementation.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use treesketch_core::document::Settings;
use treesketch_core::scan::compare::{Comparison, compare};
use treesketch_core::scan::synth::{ScanSettings, sample_tree, scan_skeleton};
use treesketch_core::scan::{TraceSettings, trace_auto};
use treesketch_core::skeleton::Skeleton;

fn trace(truth: &Skeleton, scanners: usize) -> (Comparison, usize, usize) {
    let settings = ScanSettings::around(truth, scanners, 10.0, 0.01, 42);
    let points = scan_skeleton(truth, &settings);
    let traced = trace_auto(&points, &TraceSettings::default(), &Settings::default()).unwrap();
    let c = compare(truth, &traced.skeleton);
    eprintln!(
        "{scanners} scanner(s): {} points, {} branches traced of {}, {c:?}, {:?}",
        points.len(),
        traced.skeleton.branches.len(),
        truth.branches.len(),
        traced.report
    );
    (c, points.len(), traced.skeleton.branches.len())
}

#[test]
fn the_test_tree_has_thick_limbs() {
    let t = sample_tree();
    assert_eq!(t.branches.len(), 16);
    let thick = t.branches.iter().filter(|b| b.radii[0] > 0.03).count();
    assert!(thick >= 6, "{thick}");
    assert!((0.06..0.2).contains(&t.branches[0].radii[0]), "{}", t.branches[0].radii[0]);
}

#[test]
fn three_scanners_trace_the_tree() {
    let truth = sample_tree();
    let (c, points, branches) = trace(&truth, 3);
    assert!(points > 20_000, "{points}");
    // Measured: 6.6 mm, every thick branch, 0.9 % off the trunk's radius, 16 branches.
    assert!(c.mean_distance < 0.015, "{c:?}");
    assert!(c.thick_recall >= 0.99, "{c:?}");
    assert!(c.trunk_radius_error.unwrap() < 0.05, "{c:?}");
    assert!((16..=24).contains(&branches), "{branches} branches for 16");
}

#[test]
fn one_scanner_traces_the_tree() {
    let truth = sample_tree();
    let (c, _, branches) = trace(&truth, 1);
    // Measured: 2.1 cm, every thick branch, 14.5 % off the trunk's radius (the circle fit of
    // a half-seen trunk reads small), 19 branches.
    assert!(c.mean_distance < 0.04, "{c:?}");
    assert!(c.thick_recall >= 0.99, "{c:?}");
    assert!(c.trunk_radius_error.unwrap() < 0.25, "{c:?}");
    assert!((14..=32).contains(&branches), "{branches} branches for 16");
}

#[test]
fn finished_twigs_stay_in_the_scanned_crown() {
    use treesketch_core::Document;
    use treesketch_core::scan::finish_traced;
    use treesketch_core::scan::trace::CROWN_REACH;
    use treesketch_core::skeleton::Source;
    let truth = sample_tree();
    let points = scan_skeleton(&truth, &ScanSettings::around(&truth, 3, 10.0, 0.02, 42));
    let mut traced = trace_auto(&points, &TraceSettings::default(), &Settings::default()).unwrap();
    let trunk = traced.report.trunk_radius.unwrap();
    let (grown, outside) = finish_traced(&mut traced, &Document::default(), &points).unwrap();
    let twigs: Vec<_> = traced.skeleton.branches.iter().filter(|b| b.source == Source::Twig).collect();
    assert!(grown.total() > 50, "{grown:?}");
    // Twigs go outside the crown or touching another branch; none appear.
    assert!(twigs.len() + outside <= grown.total(), "{} + {outside} > {}", twigs.len(), grown.total());
    assert!(!twigs.is_empty());
    // The sample tree's crown is bare limbs: the twigs that reach out of it go.
    assert!(outside > 0);
    for b in &twigs {
        for &p in &b.points {
            let d = points.iter().map(|q| q.distance(p)).fold(f32::INFINITY, f32::min);
            // A marked cell next to the point's: at most two cells' diagonals away.
            assert!(d <= 2.0 * 3f32.sqrt() * CROWN_REACH, "a twig point {p} is {d} m from the scan");
        }
    }
    // The trunk keeps the radius the scan measured, twigs and all.
    let r = traced.skeleton.branches[0].radii[3];
    assert!((r - trunk).abs() < 0.3 * trunk, "{r} against {trunk}");
    // Parents come before their children.
    for (i, b) in traced.skeleton.branches.iter().enumerate() {
        assert!(b.parent.is_none_or(|p| p < i));
    }
}

/// Strokes over the sample tree's trunk and five limbs, as a person draws them over the
/// scan's image: each limb under a camera turned to see it from the side (as a person
/// orbits to see a limb before tracing it), the trunk under `camera`; each axis
/// projected every 20 cm, a pixel or two off.
fn strokes_over_limbs(truth: &Skeleton, camera: treesketch_core::Camera) -> Vec<treesketch_core::Stroke> {
    use treesketch_core::lsystem::rng::SplitMix64;
    use treesketch_core::{Stroke, Tool};
    let mut rng = SplitMix64::new(9);
    truth
        .branches
        .iter()
        .filter(|b| b.order <= 1)
        .map(|b| {
            let dir = *b.points.last().unwrap() - b.points[0];
            let side = |yaw: f32| treesketch_core::Camera { yaw, ..camera }.forward().dot(dir).abs();
            let yaw = if b.order == 0 {
                camera.yaw
            } else {
                (0..72).map(|k| k as f32 * 5.0).min_by(|&a, &b| side(a).total_cmp(&side(b))).unwrap()
            };
            let camera = treesketch_core::Camera { yaw, ..camera };
            let mut points = Vec::new();
            let mut walked = 0.2f32;
            for w in b.points.windows(2) {
                walked += w[0].distance(w[1]);
                if walked >= 0.2 {
                    walked = 0.0;
                    let p = camera.project(w[0]).unwrap();
                    let jitter = |r: &mut SplitMix64| (r.next_f64() as f32 - 0.5) * 3.0;
                    points.push([p.x + jitter(&mut rng), p.y + jitter(&mut rng)]);
                }
            }
            let tip = camera.project(*b.points.last().unwrap()).unwrap();
            points.push(tip.to_array());
            Stroke { points, tool: Tool::Trace, camera: Some(camera), ..Stroke::default() }
        })
        .collect()
}

#[test]
fn strokes_over_the_limbs_trace_them() {
    use treesketch_core::scan::{StrokeSettings, trace_strokes};
    use treesketch_core::{Camera, Document};
    let truth = sample_tree();
    let points = scan_skeleton(&truth, &ScanSettings::around(&truth, 3, 10.0, 0.01, 42));
    let camera = Camera { distance: 13.0, target: [0.0, 3.2, 0.0], ..Camera::default() };
    let doc = Document { strokes: strokes_over_limbs(&truth, camera), ..Document::default() };
    assert_eq!(doc.strokes.len(), 6);
    let traced = trace_strokes(&points, &doc, &StrokeSettings::default()).unwrap();
    let c = compare(&truth, &traced.skeleton);
    eprintln!("{c:?} {:?}", traced.report);
    // The six strokes' branches, and the side branches no stroke went over filled in
    // from the automatic trace (10 in the tree; measured: 9 added).
    let filled = traced.report.filled;
    assert!((8..=14).contains(&filled), "{:?}", traced.report);
    assert_eq!(traced.skeleton.branches.len(), 6 + filled);
    // Every thick branch found, each traced one on a true one (measured: 1.2 cm on
    // average; 1.4 % off the trunk's radius), and with the fill the whole tree found
    // (2.4 cm from the true axes to the traced ones on average, 12.7 cm without it).
    assert!(c.thick_recall >= 0.99, "{c:?}");
    assert!(c.traced_to_true < 0.03, "{c:?}");
    assert!(c.true_to_traced < 0.05, "{c:?}");
    // The trunk's radius and the tree's height as the scan's.
    assert!(c.trunk_radius_error.unwrap() < 0.1, "{c:?}");
    let height = |s: &Skeleton| s.bounds().map(|(lo, hi)| hi.y - lo.y).unwrap();
    assert!(
        (height(&traced.skeleton) / height(&truth) - 1.0).abs() < 0.05,
        "{} {}",
        height(&traced.skeleton),
        height(&truth)
    );
    // Without the fill, the strokes' branches alone.
    let bare = StrokeSettings { fill: None, ..StrokeSettings::default() };
    let alone = trace_strokes(&points, &doc, &bare).unwrap();
    assert_eq!((alone.skeleton.branches.len(), alone.report.filled), (6, 0));
    // The limbs hang from the trunk, the side branches filled in from the limbs.
    let parents: Vec<_> = traced.skeleton.branches.iter().map(|b| b.parent).collect();
    assert!(parents[1..6].iter().all(|&p| p == Some(0)), "{parents:?}");
    assert!(parents[6..].iter().all(|&p| p.is_some_and(|p| (1..6).contains(&p))), "{parents:?}");
}

#[test]
fn a_scan_that_kept_its_ground_traces_the_tree_not_the_ground() {
    use treesketch_core::lsystem::rng::SplitMix64;
    use treesketch_core::scan::trace::ground_mask;
    let truth = sample_tree();
    let mut points = scan_skeleton(&truth, &ScanSettings::around(&truth, 3, 10.0, 0.01, 42));
    // Without ground, nothing is taken for it.
    assert!(ground_mask(&points).is_none());
    // Ground 6 m around, through the trunk's foot, sloping 5 cm a metre, points 5 cm
    // apart with 5 mm noise.
    let mut rng = SplitMix64::new(4);
    let first = points[0];
    for i in -120..=120 {
        for j in -120..=120 {
            let (x, z) = (i as f32 * 0.05, j as f32 * 0.05);
            if x * x + z * z > 36.0 {
                continue;
            }
            let mut p = first;
            (p.x, p.y, p.z) = (x, 0.05 * x - 0.02 + (rng.next_f64() as f32 - 0.5) * 0.01, z);
            points.push(p);
        }
    }
    let traced = trace_auto(&points, &TraceSettings::default(), &Settings::default()).unwrap();
    let c = compare(&truth, &traced.skeleton);
    eprintln!("with ground: {} branches, {c:?}, {:?}", traced.skeleton.branches.len(), traced.report);
    assert!(traced.report.ground > 40_000, "{:?}", traced.report);
    assert!(c.thick_recall >= 0.99, "{c:?}");
    assert!(c.traced_to_true < 0.03, "{c:?}");
    assert!(c.trunk_radius_error.unwrap() < 0.1, "{c:?}");
    assert!(traced.skeleton.branches.len() <= 32, "{}", traced.skeleton.branches.len());
}

/// LAS and LAZ written by another implementation (laspy; `data/make_las.py`): a LAS 1.4
/// file of point data format 7 reads as the points laspy reads back from it, and a LAZ
/// file is refused as compressed.
#[test]
fn las_written_by_laspy_reads_as_laspy_reads_it() {
    use treesketch_core::error::ScanError;
    use treesketch_core::scan::read_cloud;
    let las = read_cloud(include_bytes!("data/laspy-format7.las"), 1000).unwrap();
    let text = read_cloud(include_bytes!("data/laspy-format7.xyz"), 1000).unwrap();
    assert_eq!(las.len(), 40);
    assert_eq!(las.len(), text.len());
    for (a, b) in las.iter().zip(&text) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-6, "{a:?} against {b:?}");
        }
    }
    let laz = read_cloud(include_bytes!("data/laspy-format0.laz"), 1000);
    assert!(matches!(&laz, Err(ScanError::LasHeader(m)) if m.contains("compressed (LAZ)")), "{laz:?}");
}

#[test]
fn a_trace_document_builds_from_a_held_scan_as_the_command_line_traces_it() {
    use treesketch_core::pipeline::{Budget, BuildCache, build_traced};
    use treesketch_core::scan::{IndexedCloud, StrokeSettings, finish_traced, trace_strokes};
    use treesketch_core::{Camera, Document};
    let truth = sample_tree();
    let points = scan_skeleton(&truth, &ScanSettings::around(&truth, 3, 10.0, 0.01, 42));
    let index = IndexedCloud::new(points.clone()).unwrap();
    let camera = Camera { distance: 13.0, target: [0.0, 3.2, 0.0], ..Camera::default() };
    // No trace strokes: the automatic trace, finished.
    let mut doc = Document::default();
    let mut cache = BuildCache::default();
    let mut told = Vec::new();
    let (auto, report) = build_traced(&doc, &index, &mut cache, &mut |s| told.push(s)).unwrap();
    assert_eq!(told, treesketch_core::pipeline::Stage::ALL);
    let mut expected = trace_auto(&points, &TraceSettings::default(), &doc.settings).unwrap();
    finish_traced(&mut expected, &doc, &points).unwrap();
    assert_eq!(auto.skeleton, expected.skeleton);
    assert_eq!(report, expected.report);
    assert!(auto.lifted.is_empty() && auto.mesh.triangle_count() > 10_000, "{}", auto.mesh.triangle_count());
    // Strokes: traced over the scan, the rest filled in, finished.
    doc.strokes = strokes_over_limbs(&truth, camera);
    cache.recycle(auto);
    let (stroked, report) = build_traced(&doc, &index, &mut cache, &mut |_| {}).unwrap();
    let mut expected = trace_strokes(&points, &doc, &StrokeSettings::default()).unwrap();
    finish_traced(&mut expected, &doc, &points).unwrap();
    assert!(stroked.skeleton == expected.skeleton, "{report:?} {:?}", expected.report);
    assert_eq!(report.filled, expected.report.filled);
    assert!(stroked.grow.twigs.total() > 0, "twigs grown: {:?}", stroked.grow.twigs);
    // Built again, from the automatic trace the scan kept: the same tree.
    let (again, _) = build_traced(&doc, &index, &mut BuildCache::default(), &mut |_| {}).unwrap();
    assert!(again.skeleton == stroked.skeleton && again.mesh == stroked.mesh);
    // Other radii make the automatic trace again, as a new scan would.
    let mut thin = doc.clone();
    thin.settings.tip_radius *= 0.5;
    let kept = build_traced(&thin, &index, &mut BuildCache::default(), &mut |_| {}).unwrap().0;
    let fresh = IndexedCloud::new(points.clone()).unwrap();
    let new = build_traced(&thin, &fresh, &mut BuildCache::default(), &mut |_| {}).unwrap().0;
    assert!(kept.skeleton == new.skeleton);
    // A budget too small for the scan's points refuses it before tracing.
    let mut small = BuildCache { budget: Budget::from_bytes(points.len() * 100), ..BuildCache::default() };
    let e = build_traced(&doc, &index, &mut small, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("over this build's budget"), "{e}");
}
