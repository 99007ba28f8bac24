//! Native-versus-wasm timing: runs the same workloads of the core and prints one JSON
//! line of medians (milliseconds). `scripts/bench-wasm.sh` builds it for the host and for
//! `wasm32-wasip1`, runs the wasm build under node's WASI, and prints the ratios.
//!
//! The criterion benches in `crate/core/benches/` are the reference figures for native;
//! this harness exists because criterion does not run on wasm. Both builds measure with
//! `std::time::Instant` (the WASI clock under node), median of several runs.
//!
//! With `--outputs` every workload runs once and the timings are left out (`"ms"` is 0):
//! the test script compares the output fingerprints of the two builds, which must be
//! the same bytes.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark binary: fail loudly

#[path = "../../core/benches/support/grow_cases.rs"]
mod grow_cases;
#[path = "../../core/tests/support/synth.rs"]
mod synth;
#[path = "../../core/benches/support/systems.rs"]
mod systems;

use std::hint::black_box;
use std::time::Instant;

use treesketch_core::lift;
use treesketch_core::lsystem;

/// FNV-1a over bytes: a fingerprint to compare native and wasm outputs.
fn fnv(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// Whether each workload runs once, untimed (`--outputs`).
static OUTPUTS_ONLY: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn outputs_only() -> bool {
    OUTPUTS_ONLY.load(std::sync::atomic::Ordering::Relaxed)
}

/// Median wall time of `runs` calls of `f`, milliseconds (0 after one call with
/// `--outputs`).
fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    f(); // warm up
    if outputs_only() {
        return 0.0;
    }
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// Median wall time of `runs` calls of `routine` on a fresh `setup()` each, milliseconds:
/// neither the setup nor dropping what the routine returns is timed.
fn median_ms_batched<I, O>(
    runs: usize,
    mut setup: impl FnMut() -> I,
    mut routine: impl FnMut(I) -> O,
) -> f64 {
    drop(routine(setup())); // warm up
    if outputs_only() {
        return 0.0;
    }
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let input = setup();
            let s = Instant::now();
            let out = routine(input);
            let ms = s.elapsed().as_secs_f64() * 1e3;
            drop(black_box(out));
            ms
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn main() {
    if std::env::args().any(|a| a == "--outputs") {
        OUTPUTS_ONLY.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    let mut out = Vec::new();

    // The same systems as the criterion bench `crate/core/benches/lsystem.rs`.
    let big = lsystem::Limits {
        max_modules: 100_000_000,
        max_params: 200_000_000,
        max_steps: 100,
        max_work: u64::MAX,
    };
    let fig = lsystem::parse("n = 9\nδ = 25.7\nω : F\np1 : F → F[+F]F[-F]F\n").unwrap();
    let symbols = fig.derive(None, 0, &big).unwrap().len();
    let ms = median_ms(9, || {
        black_box(fig.derive(None, 0, &big).unwrap());
    });
    out.push(format!("\"lsystem_bracketed\":{{\"ms\":{ms:.3},\"symbols\":{symbols}}}"));

    let honda = lsystem::parse(systems::HONDA).unwrap();
    let modules = honda.derive(None, 1, &big).unwrap().len();
    let ms = median_ms(5, || {
        black_box(honda.derive(None, 1, &big).unwrap());
    });
    out.push(format!("\"lsystem_parametric\":{{\"ms\":{ms:.3},\"modules\":{modules}}}"));

    for strokes in [100usize, 1000] {
        let doc = synth::document(7, strokes);
        let ms = median_ms(5, || {
            black_box(lift::lift_document(&doc).unwrap());
        });
        let (branches, _) = lift::lift_document(&doc).unwrap();
        let hash = fnv(branches
            .iter()
            .flat_map(|b| b.points.iter())
            .flat_map(|p| p.to_array())
            .flat_map(f32::to_le_bytes));
        out.push(format!("\"lift_{strokes}\":{{\"ms\":{ms:.3},\"hash\":\"{hash:016x}\"}}"));
    }

    let (lifter, last, cam) = synth::append_case();
    let ms = median_ms(21, || {
        let mut l = lifter.clone();
        l.push_stroke(black_box(&last), cam).unwrap();
        black_box(l);
    });
    let clone_ms = median_ms(21, || {
        black_box(lifter.clone());
    });
    out.push(format!("\"lift_append_onto_500\":{{\"ms\":{:.3}}}", (ms - clone_ms).max(0.0)));

    let oak =
        treesketch_core::Document::from_json(include_str!("../../../static/examples/oak.json")).unwrap();
    let ms = median_ms(21, || {
        let built = treesketch_core::build(&oak).unwrap();
        black_box(treesketch_core::export::to_glb(&built.mesh).unwrap());
    });
    let glb = treesketch_core::export::to_glb(&treesketch_core::build(&oak).unwrap().mesh).unwrap();
    out.push(format!("\"oak_to_glb_with_textures\":{{\"ms\":{ms:.3},\"hash\":\"{:016x}\"}}", fnv(glb)));
    // The same with the textures generated once beforehand, as the app keeps them.
    let textures =
        treesketch_core::texture::Textures::generate(treesketch_core::document::Species::Broadleaf).unwrap();
    let ms = median_ms(21, || {
        let built = treesketch_core::build(&oak).unwrap();
        black_box(treesketch_core::export::to_glb_with_textures(&built.mesh, &textures).unwrap());
    });
    out.push(format!("\"oak_to_glb_kept_textures\":{{\"ms\":{ms:.3}}}"));

    // The same cases as the criterion bench `crate/core/benches/grow.rs`.
    let (doc, lifter) = grow_cases::brush_case();
    let mut grower = treesketch_core::grow::Grower::default();
    let grow = |g: &mut treesketch_core::grow::Grower| {
        treesketch_core::pipeline::grow_skeleton(&doc, lifter.branches(), Some(lifter.hull()), g).unwrap().0
    };
    let grown = grow(&mut grower);
    let hash = fnv(grown
        .branches
        .iter()
        .flat_map(|b| b.points.iter().map(|p| p.to_array()).chain(b.radii.iter().map(|&r| [r, 0.0, 0.0])))
        .flatten()
        .flat_map(f32::to_le_bytes));
    let ms = median_ms(21, || {
        black_box(grow(&mut grower));
    });
    out.push(format!(
        "\"brush_regrow_cached_{}\":{{\"ms\":{ms:.3},\"hash\":\"{hash:016x}\"}}",
        grown.branches.len()
    ));
    let ms = median_ms(9, || {
        black_box(grow(&mut treesketch_core::grow::Grower::default()));
    });
    out.push(format!("\"brush_grow_uncached\":{{\"ms\":{ms:.3}}}"));
    let (skeleton, mdoc, hull) = grow_cases::multiply_case();
    let ms = median_ms(5, || {
        let mut s = skeleton.clone();
        treesketch_core::grow::apply_operations(&mut s, &mdoc, Some(&hull)).unwrap();
        black_box(s);
    });
    let mut s = skeleton.clone();
    treesketch_core::grow::apply_operations(&mut s, &mdoc, Some(&hull)).unwrap();
    let hash = fnv(s
        .branches
        .iter()
        .flat_map(|b| b.points.iter())
        .flat_map(|p| p.to_array())
        .flat_map(f32::to_le_bytes));
    out.push(format!("\"multiply_onto_500\":{{\"ms\":{ms:.3},\"hash\":\"{hash:016x}\"}}"));

    // A synthetic scan traced with no strokes and finished (the criterion bench
    // `crate/core/benches/scan.rs`): the ray casting, the trace and the twigs.
    let tree = treesketch_core::scan::synth::sample_tree();
    let scan_settings = treesketch_core::scan::synth::ScanSettings::around(&tree, 1, 10.0, 0.01, 42);
    let trace = || {
        let points = treesketch_core::scan::synth::scan_skeleton(&tree, &scan_settings);
        let doc = treesketch_core::Document::default();
        let mut t = treesketch_core::scan::trace_auto(
            &points,
            &treesketch_core::scan::TraceSettings::default(),
            &doc.settings,
        )
        .unwrap();
        treesketch_core::scan::finish_traced(&mut t, &doc, &points).unwrap();
        t.skeleton
    };
    let traced = trace();
    let hash = fnv(traced
        .branches
        .iter()
        .flat_map(|b| b.points.iter().map(|p| p.to_array()).chain(b.radii.iter().map(|&r| [r, 0.0, 0.0])))
        .flatten()
        .flat_map(f32::to_le_bytes));
    let ms = median_ms(5, || {
        black_box(trace());
    });
    out.push(format!(
        "\"scan_trace_finish_{}\":{{\"ms\":{ms:.3},\"hash\":\"{hash:016x}\"}}",
        traced.branches.len()
    ));

    // The interactive path, as the criterion bench `crate/core/benches/interactive.rs`.
    let (idoc, ibrush, ilimb) = grow_cases::interactive_case();
    let mut cache = treesketch_core::pipeline::BuildCache::default();
    treesketch_core::pipeline::build_incremental(&idoc, &mut cache).unwrap();
    let base = cache.lifter.clone().unwrap();
    let camera = idoc.camera_for(&ibrush);
    let mut with_brush = idoc.clone();
    with_brush.strokes.push(ibrush.clone());
    let built = treesketch_core::pipeline::build_incremental(&with_brush, &mut cache).unwrap();
    let hash = fnv(built.mesh.positions.iter().flatten().flat_map(|v| v.to_le_bytes()));
    let branches = built.skeleton.branches.len();
    cache.recycle(built);
    let mut grower = cache.grower.clone();
    let mut spare = std::mem::take(&mut cache.spare);
    // The app's pointer move: the stroke lifted on top (earlier branches held), the
    // branches not welded, the leaves listed.
    let ms = median_ms(11, || {
        let preview = base.preview_stroke(&ibrush, camera).unwrap();
        let mut d = idoc.clone();
        d.strokes.push(ibrush.clone());
        let b = treesketch_core::pipeline::build_preview_into(
            &d,
            preview,
            &mut grower,
            std::mem::take(&mut spare),
            &treesketch_core::pipeline::Budget::default(),
        )
        .unwrap();
        spare = b.mesh;
    });
    let preview_hash = fnv(spare
        .positions
        .iter()
        .flatten()
        .copied()
        .chain(
            spare
                .leaf_instances
                .iter()
                .flat_map(|l| l.base.to_array().into_iter().chain(l.normal.to_array())),
        )
        .flat_map(f32::to_le_bytes));
    out.push(format!(
        "\"brush_pointer_move_{branches}\":{{\"ms\":{ms:.3},\"hash\":\"{preview_hash:016x}\"}}"
    ));
    // The general path: pushed onto a copy of the lift (which lifts everything again
    // here) and welded.
    let ms = median_ms(11, || {
        let mut l = base.clone();
        l.push_stroke(&ibrush, camera).unwrap();
        let mut d = idoc.clone();
        d.strokes.push(ibrush.clone());
        let b = treesketch_core::pipeline::build_lifted_into(
            &d,
            &l,
            &mut grower,
            std::mem::take(&mut spare),
            &treesketch_core::pipeline::Budget::default(),
        )
        .unwrap();
        spare = b.mesh;
    });
    out.push(format!("\"brush_move_welded\":{{\"ms\":{ms:.3},\"hash\":\"{hash:016x}\"}}"));
    let mut committed = with_brush.clone();
    committed.strokes.push(ilimb);
    // The app's cache: its builds list the leaves (the renderer places them), and the
    // exporter writes them out.
    let mut before = treesketch_core::pipeline::BuildCache { leaves_listed: true, ..Default::default() };
    for d in [&idoc, &with_brush] {
        let b0 = treesketch_core::pipeline::build_incremental(d, &mut before).unwrap();
        before.recycle(b0);
    }
    // The general path, `commit_stroke_anew`: nothing kept of the build before's junctions.
    for (name, keep_junctions) in [("commit_stroke", true), ("commit_stroke_anew", false)] {
        let ms = median_ms_batched(
            11,
            || {
                let mut c = before.clone();
                c.spare = grow_cases::resident(&before.spare);
                if !keep_junctions {
                    c.junctions = Default::default();
                }
                c
            },
            |mut c| (treesketch_core::pipeline::build_incremental(&committed, &mut c).unwrap(), c),
        );
        out.push(format!("\"{name}\":{{\"ms\":{ms:.3}}}"));
    }
    let built = treesketch_core::pipeline::build_incremental(&with_brush, &mut before).unwrap();
    let textures =
        treesketch_core::texture::Textures::generate(treesketch_core::document::Species::Broadleaf).unwrap();
    // The app's Export: the build's listed leaves written into its buffers, then the file.
    let ms = median_ms_batched(
        11,
        || built.mesh.clone(),
        |mut m| {
            m.write_leaves().unwrap();
            (treesketch_core::export::to_glb_with_textures(&m, &textures).unwrap(), m)
        },
    );
    let glb = treesketch_core::export::to_glb_with_textures(&built.mesh, &textures).unwrap();
    out.push(format!("\"export_click\":{{\"ms\":{ms:.3},\"hash\":\"{:016x}\"}}", fnv(glb)));

    println!("{{\"target\":\"{}\",{}}}", std::env::consts::ARCH, out.join(","));
}
