//! Documents too large to build are refused before their memory is asked for: the peak
//! of the bytes requested from the allocator (counted by a wrapping global allocator)
//! while such a document is built stays small, and the error says what was too large.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly
#![allow(unsafe_code)] // the counting allocator wraps the system one

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use treesketch_core::error::{Error, MeshError};
use treesketch_core::mesh::{MeshSettings, mesh_skeleton};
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
