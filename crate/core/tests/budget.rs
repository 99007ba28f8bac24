//! Documents too large to build are refused before their memory is asked for: the peak
//! of the bytes requested from the allocator (counted by a wrapping global allocator)
//! while such a document is built stays small (within the build's budget where it has
//! one), and the error says what was too large.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly
#![allow(unsafe_code)] // the counting allocator wraps the system one

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use treesketch_core::error::{Error, GrowError, MeshError};
use treesketch_core::mesh::{MeshSettings, mesh_skeleton};
use treesketch_core::pipeline::{BYTES_PER_BRANCH, BYTES_PER_VERTEX, Budget, BuildCache, build_incremental};
use treesketch_core::skeleton::{Attachment, Branch, Skeleton, Source};
use treesketch_core::{Document, build};

/// The system allocator, counting the bytes live and their peak since the last reset.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
/// The tests here measure one at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        PEAK.fetch_max(live, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            let live = LIVE.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size - layout.size();
            PEAK.fetch_max(live, Ordering::Relaxed);
        } else {
            LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The result of `f` and the peak of the bytes requested while it ran, above those live
/// when it started.
fn peak_during<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let start = LIVE.load(Ordering::Relaxed);
    PEAK.store(start, Ordering::Relaxed);
    let out = f();
    (out, PEAK.load(Ordering::Relaxed).saturating_sub(start))
}

/// A skeleton of one drawn trunk.
fn trunk(points: Vec<glam::Vec3>, radii: Vec<f32>) -> Skeleton {
    let attach = Attachment { t: 0.0, point: points[0] };
    let branch =
        Branch { attach, radii, points, parent: None, stroke: Some(0), order: 0, source: Source::Drawn };
    Skeleton { branches: vec![branch] }
}

/// The trunk of a document whose end lies 90 million pixels down, and a limb 90 million
/// pixels to the right.
const FAR_OFF: &str = r#"[{"points":[[400,545],[402,-90000000]]},{"points":[[401,380],[90000000,320]]}]"#;

#[test]
fn a_stroke_drawn_far_off_the_canvas_is_refused_before_its_mesh_is_allocated() {
    // Without twigs the mesher is the stage that refuses it.
    let doc = Document::from_json(&format!(
        r#"{{"settings":{{"twigs":{{"enabled":false}}}},"strokes":{FAR_OFF}}}"#
    ))
    .unwrap();
    let (result, peak) = peak_during(|| build(&doc));
    match result {
        // The trunk's leaves (placed before the tubes are built) are what is too many.
        Err(Error::Mesh(MeshError::TooManyLeaves { branch, .. })) => assert_eq!(branch, 0),
        Err(e) => panic!("refused for another reason: {e}"),
        Ok(b) => panic!("built {} vertices", b.mesh.positions.len()),
    }
    // The mesh it would be is gigabytes; what was asked for is what came before it.
    assert!(peak < 64 << 20, "{} MiB requested at the peak", peak >> 20);

    // With twigs (the default) their estimate refuses it first, as cheaply.
    let doc = Document::from_json(&format!(r#"{{"strokes":{FAR_OFF}}}"#)).unwrap();
    let (result, peak) = peak_during(|| build(&doc));
    let Err(err) = result else { panic!("built") };
    assert!(err.to_string().contains("twigs"), "{err}");
    assert!(peak < 64 << 20, "{} MiB requested at the peak", peak >> 20);
}

#[test]
fn leaves_past_the_limit_are_refused_before_they_are_placed() {
    // A straight trunk a thousand kilometres tall: two rings of bark, but leaves at the
    // default density all the way up.
    let skeleton = trunk(vec![glam::Vec3::ZERO, glam::Vec3::new(0.0, 1.0e6, 0.0)], vec![0.3, 0.01]);
    let (result, peak) = peak_during(|| mesh_skeleton(&skeleton, MeshSettings::default()));
    assert!(matches!(result, Err(MeshError::TooManyLeaves { branch: 0, .. })), "{result:?}");
    assert!(peak < 64 << 20, "{} MiB requested at the peak", peak >> 20);
}

#[test]
fn a_tube_past_the_limit_is_refused_before_it_is_built() {
    // A bare zigzag trunk of 400,000 kilometre-long segments: each is split into 16
    // pieces, with a thick trunk's ring of 17 vertices, over 100 million vertices.
    let points: Vec<glam::Vec3> = (0..400_000)
        .map(|i| glam::Vec3::new(if i % 2 == 0 { 0.0 } else { 1000.0 }, i as f32 * 1000.0, 0.0))
        .collect();
    let radii = vec![0.3; points.len()];
    let skeleton = trunk(points, radii);
    let mut settings = MeshSettings::default();
    settings.leaves.enabled = false;
    let (result, peak) = peak_during(|| mesh_skeleton(&skeleton, settings));
    assert!(matches!(result, Err(MeshError::TooLarge { vertices, limit }) if vertices > limit), "{result:?}");
    assert!(peak < 64 << 20, "{} MiB requested at the peak", peak >> 20);
}

/// The 13-stroke example oak.
fn oak() -> Document {
    Document::from_json(include_str!("../../../static/examples/oak.json")).unwrap()
}

/// [`treesketch_core::pipeline::build_incremental`] within `budget`.
fn build_within(doc: &Document, budget: Budget) -> Result<treesketch_core::Built, Error> {
    let mut cache = BuildCache { budget, ..BuildCache::default() };
    build_incremental(doc, &mut cache)
}

#[test]
fn a_budget_turns_into_branches_and_vertices() {
    let b = Budget::from_bytes(512 << 20);
    assert_eq!(b.max_vertices(), (512 << 20) / BYTES_PER_VERTEX);
    assert_eq!(b.max_branches(), (512 << 20) / BYTES_PER_BRANCH);
    // The tighter limit holds, and never more than the mesher's own.
    let b = Budget { vertices: 1000, ..Budget::from_bytes(512 << 20) };
    assert_eq!(b.max_vertices(), 1000);
    assert_eq!(Budget::default().max_vertices(), treesketch_core::mesh::MAX_VERTICES);
}

#[test]
fn a_tree_over_its_budget_is_refused_naming_what_to_lower_within_the_budget() {
    let doc = oak();
    let full = build_within(&doc, Budget::default()).unwrap();
    let vertices = full.mesh.positions.len();
    // Grown, counting the twigs dropped afterwards for touching another branch.
    let branches = full.skeleton.branches.len() + full.grow.separation.twigs_dropped;

    // Vertices: a budget that pays for half of the oak's mesh.
    let bytes = vertices / 2 * BYTES_PER_VERTEX;
    let (result, peak) = peak_during(|| build_within(&doc, Budget::from_bytes(bytes)));
    let err = result.expect_err("refused");
    match &err {
        Error::Mesh(MeshError::TooLarge { limit, .. } | MeshError::TooManyLeaves { limit, .. }) => {
            assert!(*limit <= vertices / 2, "{err}")
        }
        e => panic!("refused for another reason: {e}"),
    }
    assert!(err.to_string().contains("lower"), "the message says what to lower: {err}");
    assert!(peak < bytes, "{} KiB requested at the peak, over the budget of {} KiB", peak >> 10, bytes >> 10);

    // Branches: room for the drawn branches but not their twigs.
    let budget = Budget { branches: branches / 2, ..Budget::default() };
    match build_within(&doc, budget) {
        Err(Error::Grow(GrowError::OverBudget { what, count, limit })) => {
            assert_eq!(what, "the twigs");
            assert_eq!((count, limit), (branches, branches / 2));
        }
        other => panic!("{other:?}"),
    }

    // An L-system brush stroke over it is named.
    let mut grown = doc.clone();
    grown.strokes.push(treesketch_core::Stroke {
        points: vec![[400.0, 300.0], [330.0, 200.0], [300.0, 120.0]],
        tool: treesketch_core::Tool::Lsystem,
        lsystem: Some("ternary".to_owned()),
        ..Default::default()
    });
    let budget = Budget { branches: doc.strokes.len() + 20, ..Budget::default() };
    match build_within(&grown, budget) {
        Err(Error::Grow(e @ GrowError::OverBudget { .. })) => {
            assert!(e.to_string().starts_with(&format!("stroke {}", doc.strokes.len())), "{e}")
        }
        other => panic!("{other:?}"),
    }

    // Within its budget the same tree builds, the same bytes as without one.
    let within = build_within(&doc, Budget::from_bytes((vertices + 1) * BYTES_PER_VERTEX)).unwrap();
    assert_eq!(within.mesh.positions, full.mesh.positions);
}

#[test]
fn a_grown_tree_far_over_the_limit_is_refused_before_its_skeleton_is_finished() {
    use treesketch_core::mesh::{LeafPaint, MeshSettings, check_fits};
    use treesketch_core::pipeline::{EARLY_SLACK, grow_skeleton, mesh_settings_seeded};
    let doc = oak();
    let full = build_within(&doc, Budget::default()).unwrap();
    let vertices = full.mesh.positions.len();
    let lifter = treesketch_core::lift::Lifter::from_document(&doc).unwrap();
    let mut grower = treesketch_core::grow::Grower::default();
    let (skeleton, _) = grow_skeleton(&doc, lifter.branches(), Some(lifter.hull()), &mut grower).unwrap();
    let paint = LeafPaint::from_document(&doc);
    let within =
        |max_vertices: usize| MeshSettings { max_vertices, ..mesh_settings_seeded(&doc.settings, doc.seed) };
    // The tree's own size passes, even without slack; a quarter of it is refused, with
    // the slack the pipeline uses, and the mesher refuses it too.
    assert!(check_fits(&skeleton, &within(vertices), &paint, 1.0).is_ok());
    let err = check_fits(&skeleton, &within(vertices / 4), &paint, EARLY_SLACK).expect_err("refused");
    assert!(err.to_string().contains("lower"), "{err}");
    assert!(build_within(&doc, Budget { vertices: vertices / 4, ..Budget::default() }).is_err());
}

/// A trunk with `n` bush brush strokes `reach` pixels long, alternating sides.
fn bushes(n: usize, reach: f32) -> Document {
    let mut strokes = vec![treesketch_core::Stroke {
        points: vec![[400.0, 545.0], [400.0, 330.0], [401.0, 115.0]],
        ..Default::default()
    }];
    for i in 0..n {
        let y = 520.0 - i as f32 * 9.0;
        let s = if i % 2 == 1 { 1.0 } else { -1.0 };
        strokes.push(treesketch_core::Stroke {
            points: vec![
                [400.0, y],
                [400.0 + s * reach / 2.0, y - reach * 0.4],
                [400.0 + s * reach, y - reach * 0.75],
            ],
            tool: treesketch_core::Tool::Lsystem,
            lsystem: Some("bush".to_owned()),
            ..Default::default()
        });
    }
    Document { strokes, ..Document::default() }
}

#[test]
fn brush_shoots_whose_leaves_cannot_fit_are_refused_while_they_grow() {
    use treesketch_core::mesh::{LEAF_VERTICES, LeafPaint, leaf_placements};
    use treesketch_core::pipeline::mesh_settings_seeded;
    let doc = bushes(8, 160.0);
    let full = build_within(&doc, Budget::default()).unwrap();
    let counted = full.grow.shoot_leaves;
    // What the mesher places on the shoots (generated branches without children): the
    // count made while growing is a bound from below, and not a loose one.
    let b = &full.skeleton.branches;
    let mut has_child = vec![false; b.len()];
    for x in b {
        if let Some(p) = x.parent {
            has_child[p] = true;
        }
    }
    let settings = mesh_settings_seeded(&doc.settings, doc.seed);
    let placed = leaf_placements(&full.skeleton, &settings, &LeafPaint::from_document(&doc))
        .iter()
        .filter(|l| b[l.branch].source == Source::Brush && !has_child[l.branch])
        .count();
    assert!(counted > 1000, "{counted} leaves counted");
    assert!(counted <= placed, "{counted} counted, {placed} placed on the shoots");
    assert!(counted * 2 > placed, "{counted} counted, {placed} placed on the shoots");

    // Room for half the counted leaves: refused while growing, at a stroke before the
    // last, and fast (the strokes after it are not grown).
    let budget = Budget { vertices: counted / 2 * LEAF_VERTICES, ..Budget::default() };
    match build_within(&doc, budget) {
        Err(Error::Grow(e @ GrowError::TooManyLeaves { stroke, leaves, limit })) => {
            assert!(stroke < doc.strokes.len() - 1, "{e}");
            assert!(leaves > limit && limit <= counted / 2, "{e}");
            assert!(e.to_string().contains("lower leaves.density"), "{e}");
        }
        other => panic!("{:?}", other.map(|b| b.mesh.triangle_count())),
    }
    // Within a budget the mesh fits, it builds as before.
    let fits = Budget { vertices: full.mesh.positions.len(), ..Budget::default() };
    assert_eq!(build_within(&doc, fits).unwrap().mesh.positions, full.mesh.positions);

    // An operation may copy onto a shoot, which then has children: nothing is counted,
    // and the mesher decides.
    let mut copied = doc.clone();
    copied.operations =
        serde_json::from_str(r#"[{"op":"multiply","example":1,"jitter":0.3}]"#).expect("an operation");
    assert_eq!(build_within(&copied, Budget::default()).unwrap().grow.shoot_leaves, 0);
}
