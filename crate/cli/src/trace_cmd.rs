//! `treesketch trace`: a tree traced in a laser scan.
//!
//! ```text
//! treesketch trace DOC.json -o OUT.glb [--auto] [--voxel M] [--no-fill] [--no-twigs] [--fit] [--max-memory MB]
//! treesketch trace SCAN -o OUT.glb --auto [--up z|y] [--voxel M] [--no-twigs] [--fit] [--max-memory MB]
//! ```
//!
//! - `DOC.json`: a document whose `scan` names the scan (`path` relative to the
//!   document's folder, never outside it; `up`) and whose `trace` strokes are traced
//!   over it (`core::scan::stroke`); with none, `--auto` traces the whole scan.
//! - `SCAN`: a point cloud, `.xyz`/`.txt` (x y z per line), `.ply` (ASCII or binary) or `.las`,
//!   traced with no strokes (`--auto`, `core::scan::trace`).
//! - `--up z|y`: a scan's up axis (default `z`). The cloud is placed as
//!   `core::scan::place` says (base centred, lowest point on the ground).
//! - `--voxel M`: the trace's sample size in metres (default 0.02).
//! - `--fit`: also measure the model against the scan (`core::scan::compare::scan_fit`):
//!   the share of points within 5 cm of the bark and the share of bark more than 5 cm
//!   from every point, for the traced branches alone and for the finished tree.
//! - `--no-fill`: with strokes, their branches alone; by default the scanned wood no
//!   stroke went over is filled in from the automatic trace (`core::scan::stroke::fill_from`).
//! - `--no-twigs`: the traced branches alone; by default twigs are grown on them and the
//!   radii given again (`core::scan::finish_traced`), as on a sketched tree.
//!
//! Prints one JSON line of stats: points, samples, branches, triangles, the measured
//! trunk radius, and milliseconds per stage.

use std::path::{Component, Path, PathBuf};
use std::time::Instant;

use treesketch_core::scan::{self, StrokeSettings, TraceSettings, Up};
use treesketch_core::{Document, Tool, export, mesh, pipeline, texture};

use crate::lift_cmd::CmdError;

/// The distance within which a scan point counts as explained by the bark, and beyond
/// which bark counts as invented (`--fit`), metres.
const FIT_TOLERANCE: f32 = 0.05;

/// Bytes a point costs through the trace: its raw `f64` coordinates, the placed copy,
/// the voxel keys and the samples, the graph and the search (generously).
const BYTES_PER_POINT: usize = 160;

/// Reads and parses a document; one larger than a quarter of `budget` (its text, the
/// parsed strokes and the lift's copies of them must fit) is refused unread. Shared by
/// every command that reads a document.
pub(crate) fn read_document(path: &Path, budget: &pipeline::Budget) -> Result<Document, CmdError> {
    refuse_over_quarter(path, "document", budget)?;
    let text = std::fs::read_to_string(path)
        .map_err(|e| CmdError::Input(format!("cannot read {}: {e}", path.display())))?;
    Document::from_json(&text).map_err(|e| CmdError::Input(format!("{}: {e}", path.display())))
}

/// Refuses, unread, a file (the `what` of the message) larger than a quarter of
/// `budget`.
fn refuse_over_quarter(path: &Path, what: &str, budget: &pipeline::Budget) -> Result<(), CmdError> {
    match std::fs::metadata(path) {
        Ok(meta) if usize::try_from(meta.len()).map_or(true, |n| n > budget.bytes / 4) => {
            Err(CmdError::Input(format!(
                "{}: the {what} is {} MB, over a quarter of this build's memory budget of {} MB (--max-memory)",
                path.display(),
                meta.len() >> 20,
                budget.bytes >> 20
            )))
        }
        _ => Ok(()),
    }
}

/// The scan a document names: its path (see [`scan_path_within`]) and up axis, or an
/// error when it names none.
fn document_scan(path: &Path, doc: &Document) -> Result<(PathBuf, Up), CmdError> {
    let source = doc.scan.as_ref().ok_or_else(|| {
        CmdError::Input(format!(
            "{}: the document names no scan to trace (a \"scan\": {{\"path\": …}} field)",
            path.display()
        ))
    })?;
    Ok((scan_path_within(path, &source.path)?, source.up))
}

/// The document's scan path, relative to the document's folder; refused when it is
/// absolute or climbs out of that folder (`..`), so that a document cannot read files
/// elsewhere.
fn scan_path_within(doc: &Path, relative: &str) -> Result<PathBuf, CmdError> {
    let rel = Path::new(relative);
    let escapes = rel.is_absolute()
        || relative.starts_with('/')
        || relative.starts_with('\\')
        || rel.components().any(|c| !matches!(c, Component::Normal(_) | Component::CurDir));
    if relative.is_empty() || escapes {
        return Err(CmdError::Input(format!(
            "{}: the scan path \"{relative}\" escapes the document's folder (give a path inside it)",
            doc.display()
        )));
    }
    Ok(doc.parent().unwrap_or(Path::new(".")).join(rel))
}

/// Reads the scan at `path` and places it with `up` along its up axis, within
/// `budget`: the placed cloud and the most points the budget takes.
fn load_scan(path: &Path, up: Up, budget: &pipeline::Budget) -> Result<(scan::Cloud, usize), CmdError> {
    let max_points = (budget.bytes / BYTES_PER_POINT).max(1);
    refuse_over_quarter(path, "scan", budget)?;
    let bytes =
        std::fs::read(path).map_err(|e| CmdError::Input(format!("cannot read {}: {e}", path.display())))?;
    let fail = |e: &dyn std::fmt::Display| CmdError::Input(format!("{}: {e}", path.display()));
    let raw = scan::read_cloud(&bytes, max_points).map_err(|e| fail(&e))?;
    drop(bytes);
    let cloud = scan::place(&raw, up).map_err(|e| fail(&e))?;
    Ok((cloud, max_points))
}

/// The finished skeleton of a trace document (one that names a scan), as `treesketch
/// trace DOC.json` builds it with its default settings: its trace strokes traced over the
/// scan and the rest filled in from the automatic trace, or with no trace strokes the
/// automatic trace alone; then twigs, radii and the scanned trunk's radius. With the
/// cloud's placement offset (see [`scan::place`]).
pub(crate) fn trace_document(
    path: &Path,
    doc: &Document,
    budget: &pipeline::Budget,
) -> Result<(scan::Traced, [f64; 3]), CmdError> {
    let (scan_path, up) = document_scan(path, doc)?;
    let (cloud, max_points) = load_scan(&scan_path, up, budget)?;
    let fail = |e: &dyn std::fmt::Display| CmdError::Input(format!("{}: {e}", scan_path.display()));
    let settings = TraceSettings { max_samples: max_points, ..TraceSettings::default() };
    let mut traced = if doc.strokes.iter().any(|s| s.tool == Tool::Trace) {
        scan::trace_strokes(
            &cloud.points,
            doc,
            &StrokeSettings { fill: Some(settings), ..StrokeSettings::default() },
        )
    } else {
        scan::trace_auto(&cloud.points, &settings, &doc.settings)
    }
    .map_err(|e| fail(&e))?;
    scan::finish_traced(&mut traced, doc, &cloud.points).map_err(|e| fail(&e))?;
    if traced.skeleton.branches.len() > budget.max_branches() {
        return Err(fail(&format!(
            "the trace found {} branches, over this build's budget of {} (--max-memory)",
            traced.skeleton.branches.len(),
            budget.max_branches()
        )));
    }
    Ok((traced, cloud.offset))
}

fn ms(t: Instant) -> f64 {
    (t.elapsed().as_secs_f64() * 1e6).round() / 1e3
}

/// Runs `treesketch trace` on the words after `trace`; the stats line on success.
pub fn trace_main(args: &[String], budget: &pipeline::Budget) -> Result<String, CmdError> {
    let usage = CmdError::Usage;
    let (mut input, mut output, mut auto, mut up, mut voxel) = (None, None, false, Up::Z, None);
    let mut up_given = false;
    let (mut no_twigs, mut fit, mut no_fill) = (false, false, false);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--auto" => auto = true,
            "--no-twigs" => no_twigs = true,
            "--no-fill" => no_fill = true,
            "--fit" => fit = true,
            "-o" | "--output" => {
                output = Some(PathBuf::from(it.next().ok_or_else(|| usage("-o needs a file name".into()))?))
            }
            "--up" => {
                let v = it.next().ok_or_else(|| usage("--up needs z or y".into()))?;
                up = Up::parse(v).ok_or_else(|| usage(format!("--up {v}: the up axis is z or y")))?;
                up_given = true;
            }
            "--voxel" => {
                let v = it.next().ok_or_else(|| usage("--voxel needs a size in metres".into()))?;
                let m: f32 = v
                    .parse()
                    .ok()
                    .filter(|m: &f32| m.is_finite() && (0.002..=1.0).contains(m))
                    .ok_or_else(|| usage(format!("--voxel {v}: a size in metres from 0.002 to 1")))?;
                voxel = Some(m);
            }
            s if s.starts_with('-') && s.len() > 1 => return Err(usage(format!("unknown option `{s}`"))),
            s if input.is_none() => input = Some(PathBuf::from(s)),
            s => return Err(usage(format!("unexpected argument `{s}`"))),
        }
    }
    let input = input.ok_or_else(|| usage("no scan or document given".into()))?;
    let output = output.ok_or_else(|| usage("no output given (-o OUT.glb)".into()))?;
    let start = Instant::now();
    // A document (JSON) names its scan and carries the trace strokes; anything else is
    // the scan itself.
    let is_document = input.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let (doc, scan_path) = if is_document {
        if up_given {
            return Err(usage(
                "--up belongs to a scan given directly; a document gives its scan's \"up\"".into(),
            ));
        }
        let doc = read_document(&input, budget)?;
        let path;
        (path, up) = document_scan(&input, &doc)?;
        let strokes = doc.strokes.iter().filter(|s| s.tool == Tool::Trace).count();
        if strokes == 0 && !auto {
            return Err(CmdError::Input(format!(
                "{}: the document has no trace strokes; give --auto to trace the whole scan with none",
                input.display()
            )));
        }
        (doc, path)
    } else {
        if !auto {
            return Err(CmdError::Input(format!(
                "{}: a scan given directly is traced with --auto (strokes come in a document that names the scan)",
                input.display()
            )));
        }
        (Document::default(), input.clone())
    };
    let with_strokes = doc.strokes.iter().any(|s| s.tool == Tool::Trace);
    let (cloud, max_points) = load_scan(&scan_path, up, budget)?;
    let fail = |e: &dyn std::fmt::Display| CmdError::Input(format!("{}: {e}", scan_path.display()));
    let read_ms = ms(start);

    let t = Instant::now();
    let mut settings = TraceSettings { max_samples: max_points, ..TraceSettings::default() };
    if let Some(v) = voxel {
        settings.voxel = v;
    }
    let mut traced = if with_strokes {
        let fill = (!no_fill).then_some(settings);
        scan::trace_strokes(&cloud.points, &doc, &StrokeSettings { fill, ..StrokeSettings::default() })
    } else {
        scan::trace_auto(&cloud.points, &settings, &doc.settings)
    }
    .map_err(|e| fail(&e))?;
    let trace_ms = ms(t);
    let t = Instant::now();
    let traced_branches = traced.skeleton.branches.len();
    let traced_fit = fit.then(|| scan::compare::scan_fit(&cloud.points, &traced.skeleton, FIT_TOLERANCE));
    let (twigs, twigs_outside) = if no_twigs {
        (0, 0)
    } else {
        let (grown, outside) = scan::finish_traced(&mut traced, &doc, &cloud.points).map_err(|e| fail(&e))?;
        (grown.total(), outside)
    };
    let twigs_ms = ms(t);
    if traced.skeleton.branches.len() > budget.max_branches() {
        return Err(fail(&format!(
            "the trace found {} branches, over this build's budget of {} (--max-memory)",
            traced.skeleton.branches.len(),
            budget.max_branches()
        )));
    }

    let t = Instant::now();
    let mesh_settings = mesh::MeshSettings {
        max_vertices: budget.max_vertices(),
        ..pipeline::mesh_settings_seeded(&doc.settings, doc.seed)
    };
    let paint = mesh::LeafPaint::from_document(&doc);
    let mesh = mesh::mesh_skeleton_painted(&traced.skeleton, mesh_settings, &paint).map_err(|e| fail(&e))?;
    let mesh_ms = ms(t);
    let t = Instant::now();
    let glb = export::check_not_empty(&mesh)
        .and_then(|()| texture::Textures::generate(doc.settings.species))
        .and_then(|textures| export::to_glb_with_options(&mesh, &textures, export::ExportOptions::default()))
        .map_err(|e| fail(&e))?;
    let export_ms = ms(t);
    std::fs::write(&output, &glb)
        .map_err(|e| CmdError::Input(format!("cannot write {}: {e}", output.display())))?;
    let fit_json = |f: scan::compare::ScanFit| serde_json::json!({ "explained": f.explained, "invented": f.invented, "bark_m2": f.bark_area });
    let fits = traced_fit.map(|t| {
        let finished = scan::compare::scan_fit(&cloud.points, &traced.skeleton, FIT_TOLERANCE);
        serde_json::json!({ "tolerance_m": FIT_TOLERANCE, "traced": fit_json(t), "finished": fit_json(finished) })
    });
    let r = &traced.report;
    let height = traced.skeleton.bounds().map_or(0.0, |(lo, hi)| hi.y - lo.y);
    let mut stats = serde_json::json!({
        "points": r.points,
        "trace_strokes": doc.strokes.iter().filter(|s| s.tool == Tool::Trace).count(),
        "skipped_strokes": r.skipped_strokes,
        "filled_branches": r.filled,
        "samples": r.samples,
        "outliers": r.outliers,
        "ground_points": r.ground,
        "spacing_m": r.spacing,
        "components": r.components,
        "bridged": r.bridged,
        "dropped_samples": r.dropped_samples,
        "nodes": r.nodes,
        "fitted_nodes": r.fitted_nodes,
        "trunk_radius_m": r.trunk_radius,
        "height_m": height,
        "offset": cloud.offset,
        "branches": traced.skeleton.branches.len(),
        "traced_branches": traced_branches,
        "twigs": twigs,
        "twigs_outside_crown": twigs_outside,
        "vertices": mesh.positions.len(),
        "triangles": mesh.triangle_count(),
        "leaves": mesh.leaf_instances.len(),
        "bytes": glb.len(),
        "ms": { "read": read_ms, "trace": trace_ms, "twigs": twigs_ms, "mesh": mesh_ms, "export": export_ms, "total": ms(start) },
    });
    if let Some(f) = fits {
        stats["fit"] = f;
    }
    Ok(stats.to_string())
}
