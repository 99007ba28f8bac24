//! `treesketch lift DOC.json` and `treesketch skeleton DOC.json` (each with
//! `--max-memory MB`, as for `build`): the lifted branches (or the skeleton with radii) as
//! JSON, with each stroke's camera so other tools can project
//! the points back onto the drawing.
//!
//! ```text
//! {"branches":[{"id":n,"parent":id|null,"stroke":index|null,"points":[[x,y,z],...],
//!               "view_proj":[16 numbers, column-major, world→clip],"viewport":[w,h]
//!               (,"order":n,"attach_t":t on the parent,
//!                "source":"drawn|brush|multiplied|turtle|twig|traced","generated":bool,
//!                "radii":[...] for skeleton)}],
//!  "metrics":{...} (,"grow":{"brushes":[{"stroke","steps","branches"}],
//!                            "operations":[{...}]} for skeleton)}
//! ```
//!
//! On a trace document (one that names a scan), `skeleton` gives the finished skeleton
//! that `treesketch trace DOC.json` meshes, and `"trace":{"points","trace_strokes",
//! "skipped_strokes","filled_branches","trunk_radius_m","offset"}` in place of
//! `"metrics"` and `"grow"`; `lift`, which lifts drawn strokes, says to use those two.
//!
//! World is Y up; a point projects to canvas pixels as `((ndc.x+1)/2·w, (1−ndc.y)/2·h)`.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use treesketch_core::camera::Camera;
use treesketch_core::grow::{GrowReport, Grower};
use treesketch_core::lift::{self, LiftReport};
use treesketch_core::skeleton::Skeleton;
use treesketch_core::{Document, Tool, pipeline};

/// Why a subcommand failed.
pub enum CmdError {
    /// The command line is wrong (exit 2, with the usage).
    Usage(String),
    /// The input is wrong (exit 1).
    Input(String),
}

/// Reads the single document argument.
fn one_document(args: &[String]) -> Result<(PathBuf, Document), CmdError> {
    let path = match args {
        [p] if !p.starts_with('-') => PathBuf::from(p),
        [] => return Err(CmdError::Usage("no input document given".to_owned())),
        [p] => return Err(CmdError::Usage(format!("unknown option `{p}`"))),
        [_, extra, ..] => return Err(CmdError::Usage(format!("unexpected argument `{extra}`"))),
    };
    let text = std::fs::read_to_string(&path)
        .map_err(|e| CmdError::Input(format!("cannot read {}: {e}", path.display())))?;
    let doc = Document::from_json(&text).map_err(|e| CmdError::Input(format!("{}: {e}", path.display())))?;
    Ok((path, doc))
}

fn camera_json(c: &Camera) -> (Value, Value) {
    (json!(c.view_proj().to_cols_array().to_vec()), json!(c.viewport))
}

fn metrics_json(r: &LiftReport) -> Value {
    let m = &r.metrics;
    json!({
        "max_reprojection_px": m.max_reprojection_px,
        "mean_reprojection_px": m.mean_reprojection_px,
        "spread_m": m.spread_m,
        "spread_flat_m": m.spread_flat_m,
        "near_collisions": m.near_collisions,
        "near_collision_m": m.near_collision_m,
        "hull_violations": m.hull_violations,
        "hull_max_excess_m": m.hull_max_excess_m,
        "tree_height_m": m.tree_height_m,
        "skipped_strokes": r.skipped,
        "unfitted_strokes": r.unfitted,
    })
}

/// Bytes counted for the JSON these commands print, per point and per branch: the
/// values of the whole list are held at once, then its text. Measured: 300 long brush
/// strokes' skeleton of 437,850 branches and 963,331 points peaked at 2.1 GB (this
/// model says 2.3), the oak's of 1,318 branches and 8,147 points at 13 MB (12).
const BYTES_PER_POINT: usize = 1000;
/// See [`BYTES_PER_POINT`]: a branch's camera, ids and object.
const BYTES_PER_BRANCH_OUT: usize = 3000;

/// Refuses output of more than `budget`'s bytes pay for at [`BYTES_PER_POINT`] and
/// [`BYTES_PER_BRANCH_OUT`].
fn check_output(
    branches: usize,
    points: usize,
    budget: &pipeline::Budget,
    path: &std::path::Path,
) -> Result<(), CmdError> {
    let need =
        points.saturating_mul(BYTES_PER_POINT).saturating_add(branches.saturating_mul(BYTES_PER_BRANCH_OUT));
    if need > budget.bytes {
        return Err(CmdError::Input(format!(
            "{}: the output of {branches} branches and {points} points would take about {} MB, over this command's memory budget of {} MB (--max-memory)",
            path.display(),
            need.div_ceil(1 << 20),
            budget.bytes >> 20
        )));
    }
    Ok(())
}

/// `treesketch lift DOC.json [--max-memory MB]`.
pub fn lift_main(args: &[String], budget: &pipeline::Budget) -> Result<String, CmdError> {
    let (path, doc) = one_document(args)?;
    let (branches, report) =
        lift::lift_document(&doc).map_err(|e| CmdError::Input(with_scan_hint(&path, &doc, &e)))?;
    check_output(branches.len(), branches.iter().map(|b| b.points.len()).sum(), budget, &path)?;
    let out: Vec<Value> = branches
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let (vp, vs) = camera_json(&b.camera);
            json!({
                "id": i,
                "parent": b.parent,
                "stroke": b.stroke,
                "points": b.points.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
                "view_proj": vp,
                "viewport": vs,
            })
        })
        .collect();
    Ok(json!({ "branches": out, "metrics": metrics_json(&report) }).to_string())
}

/// `"PATH: ERROR"`, and for a trace document (whose trace strokes are not lifted) where
/// its tree comes from instead.
pub(crate) fn with_scan_hint(path: &Path, doc: &Document, e: &dyn std::fmt::Display) -> String {
    if doc.scan.is_some() {
        format!(
            "{}: {e} (the document traces a scan: `treesketch trace` builds it and `treesketch skeleton` gives its skeleton)",
            path.display()
        )
    } else {
        format!("{}: {e}", path.display())
    }
}

/// `treesketch skeleton DOC.json [--max-memory MB]`: grown within `budget`'s branches,
/// and refused when the JSON of it would not fit in its bytes.
pub fn skeleton_main(args: &[String], budget: &pipeline::Budget) -> Result<String, CmdError> {
    let (path, doc) = one_document(args)?;
    if doc.scan.is_some() {
        return traced_skeleton(&path, &doc, budget);
    }
    let lifter =
        lift::Lifter::from_document(&doc).map_err(|e| CmdError::Input(format!("{}: {e}", path.display())))?;
    let report = lifter.report();
    let mut grower = Grower::default();
    grower.max_branches = Some(budget.max_branches());
    let (skeleton, grown) =
        pipeline::grow_skeleton(&doc, lifter.branches(), Some(lifter.hull()), &mut grower)
            .map_err(|e| CmdError::Input(format!("{}: {e}", path.display())))?;
    let out = skeleton_json(&skeleton, &doc, budget, &path)?;
    Ok(json!({ "branches": out, "metrics": metrics_json(&report), "grow": grow_json(&grown) }).to_string())
}

/// `treesketch skeleton` on a trace document: the finished skeleton that `treesketch
/// trace DOC.json` meshes, with what the trace found (`"trace"`: points, trace strokes
/// used and skipped, branches traced and filled in, trunk radius, and the offset the
/// scan's coordinates were placed by) in place of the lift's metrics.
fn traced_skeleton(path: &Path, doc: &Document, budget: &pipeline::Budget) -> Result<String, CmdError> {
    let (traced, offset) = crate::trace_cmd::trace_document(path, doc, budget)?;
    let out = skeleton_json(&traced.skeleton, doc, budget, path)?;
    let r = &traced.report;
    let trace = json!({
        "points": r.points,
        "trace_strokes": doc.strokes.iter().filter(|s| s.tool == Tool::Trace).count(),
        "skipped_strokes": r.skipped_strokes,
        "filled_branches": r.filled,
        "trunk_radius_m": r.trunk_radius,
        "offset": offset,
    });
    Ok(json!({ "branches": out, "trace": trace }).to_string())
}

/// Every branch of `skeleton` as JSON (see the module docs), refused when that would not
/// fit in `budget`'s bytes. A branch from a stroke carries that stroke's camera; a
/// generated one the document's camera.
fn skeleton_json(
    skeleton: &Skeleton,
    doc: &Document,
    budget: &pipeline::Budget,
    path: &Path,
) -> Result<Vec<Value>, CmdError> {
    let points = skeleton.branches.iter().map(|b| b.points.len()).sum();
    check_output(skeleton.branches.len(), points, budget, path)?;
    let default_camera = doc.camera.unwrap_or_default().with_viewport(doc.canvas[0], doc.canvas[1]);
    Ok(skeleton
        .branches
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let camera =
                b.stroke.and_then(|s| doc.strokes.get(s)).map_or(default_camera, |s| doc.camera_for(s));
            let (vp, vs) = camera_json(&camera);
            json!({
                "id": i,
                "parent": b.parent,
                "stroke": b.stroke,
                "order": b.order,
                "attach_t": b.attach.t,
                "source": b.source.name(),
                "generated": b.source.is_generated(),
                "points": b.points.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
                "radii": b.radii,
                "view_proj": vp,
                "viewport": vs,
            })
        })
        .collect())
}

fn grow_json(g: &GrowReport) -> Value {
    json!({
        "brushes": g.brushes.iter().map(|&(stroke, steps, branches)| json!({
            "stroke": stroke, "steps": steps, "branches": branches,
        })).collect::<Vec<_>>(),
        "operations": g.operations.iter().map(|o| json!({
            "operation": o.operation, "example": o.example, "pattern": o.pattern,
            "targets": o.targets, "branches": o.branches, "shrunk": o.shrunk, "skipped": o.skipped,
        })).collect::<Vec<_>>(),
        "twigs": {
            "per_level": g.twigs.per_level, "shrunk": g.twigs.shrunk, "dropped": g.twigs.dropped,
        },
    })
}
