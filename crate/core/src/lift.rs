//! Lifting 2D strokes to 3D branches.
//!
//! Each stroke is cleaned ([`clean_stroke`]), attached to the branch whose screen
//! projection passes nearest its first point ([`find_attachment`], within the snap
//! radius; otherwise it starts a new trunk on the ground), and lifted: every point
//! moves only along its own view ray, so the branch projects exactly onto what was
//! drawn from the view it was drawn in.
//!
//! **Depth is a placeholder for now.** The base depth is exact (the attachment point on
//! the 3D parent, or the ground under the first point for a trunk), but the depth
//! profile along a branch is a fixed linear tilt out of the picture plane whose angle
//! follows a golden-angle sequence over siblings — not yet the distance-field search of
//! Okabe et al. 2005 (DESIGN §2), which replaces [`depth_profile`] with a search over the
//! same interface: stroke + camera + base depth in, points on the view rays out.

use glam::{Vec2, Vec3};

use crate::camera::Camera;
use crate::document::Document;
use crate::error::LiftError;
use crate::skeleton::{Attachment, point_at};

/// Repeated points closer than this (pixels) are dropped.
pub const REPEAT_PX: f32 = 0.5;
/// Preferred spacing of resampled stroke points, pixels.
pub const SPACING_PX: f32 = 6.0;
/// Most points a cleaned stroke keeps; longer strokes are resampled more coarsely.
pub const MAX_CLEAN_POINTS: usize = 512;

/// A branch lifted from one stroke.
#[derive(Clone, Debug, PartialEq)]
pub struct LiftedBranch {
    /// Index of the stroke in the document.
    pub stroke: usize,
    /// Index of the parent in the lifted list, `None` for a trunk.
    pub parent: Option<usize>,
    /// Where it starts on the parent (for a trunk: its own base).
    pub attach: Attachment,
    /// 3D points, each on the view ray of the cleaned 2D point with the same index.
    pub points: Vec<Vec3>,
    /// The cleaned 2D stroke, canvas pixels.
    pub points_2d: Vec<Vec2>,
    /// The camera it was lifted under.
    pub camera: Camera,
}

/// What lifting did, for the stats line and the UI.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LiftReport {
    /// Strokes dropped because they had fewer than two distinct points.
    pub skipped: Vec<usize>,
    /// Largest distance in pixels between a lifted point's projection and its 2D point.
    pub max_reprojection_px: f32,
}

/// Drops repeated points, resamples by arc length and smooths lightly.
///
/// Spacing is [`SPACING_PX`] (coarser for very long strokes so at most
/// [`MAX_CLEAN_POINTS`] remain); one pass of a (1, 2, 1)/4 filter on interior points keeps
/// the drawn shape to within a fraction of a pixel for hand-drawn input. End points stay
/// exactly where they were drawn. Returns fewer than two points for a stroke that is a
/// dot.
pub fn clean_stroke(points: &[[f32; 2]]) -> Vec<Vec2> {
    let mut pts: Vec<Vec2> = Vec::with_capacity(points.len().min(4096));
    for p in points {
        let v = Vec2::new(p[0], p[1]);
        if !v.is_finite() {
            continue;
        }
        if pts.last().is_none_or(|l| l.distance(v) >= REPEAT_PX) {
            pts.push(v);
        }
    }
    if pts.len() < 2 {
        return pts;
    }
    let total: f32 = pts.windows(2).map(|w| w[0].distance(w[1])).sum();
    let n = ((total / SPACING_PX).ceil() as usize).clamp(1, MAX_CLEAN_POINTS - 1);
    let step = total / n as f32;
    let mut out = Vec::with_capacity(n + 1);
    out.push(pts[0]);
    let (mut seg, mut acc) = (0usize, 0.0f32);
    for k in 1..n {
        let target = step * k as f32;
        while seg + 1 < pts.len() - 1 && acc + pts[seg].distance(pts[seg + 1]) < target {
            acc += pts[seg].distance(pts[seg + 1]);
            seg += 1;
        }
        let d = pts[seg].distance(pts[seg + 1]);
        let f = if d > 0.0 { ((target - acc) / d).clamp(0.0, 1.0) } else { 0.0 };
        out.push(pts[seg].lerp(pts[seg + 1], f));
    }
    out.push(pts[pts.len() - 1]);
    if out.len() > 2 {
        let orig = out.clone();
        for i in 1..out.len() - 1 {
            out[i] = (orig[i - 1] + orig[i] * 2.0 + orig[i + 1]) * 0.25;
        }
    }
    out
}

/// Where a new stroke attaches: the branch whose projection under `camera` passes
/// nearest to `start`, if within `snap_px`. Returns `(branch index, t, distance px)`.
pub fn find_attachment(
    branches: &[LiftedBranch],
    camera: &Camera,
    start: Vec2,
    snap_px: f32,
) -> Option<(usize, f32, f32)> {
    let mut best: Option<(usize, f32, f32)> = None;
    for (bi, b) in branches.iter().enumerate() {
        let total = crate::skeleton::polyline_length(&b.points).max(1e-9);
        let mut acc = 0.0;
        for w in b.points.windows(2) {
            let seg_len = w[0].distance(w[1]);
            if let (Some(a), Some(c)) = (camera.project(w[0]), camera.project(w[1])) {
                let (d, u) = point_segment(start, a, c);
                if d <= snap_px && best.is_none_or(|(_, _, bd)| d < bd) {
                    best = Some((bi, ((acc + u * seg_len) / total).clamp(0.0, 1.0), d));
                }
            }
            acc += seg_len;
        }
    }
    best
}

/// Distance from `p` to segment `ab` and the parameter of the nearest point.
fn point_segment(p: Vec2, a: Vec2, b: Vec2) -> (f32, f32) {
    let ab = b - a;
    let len2 = ab.length_squared();
    let u = if len2 > 0.0 { ((p - a).dot(ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p.distance(a + ab * u), u)
}

/// Depth of a new trunk's base: where the first point's ray meets the ground (y = 0) in
/// front of the camera, or the target's depth when the ray misses the ground nearby.
fn trunk_base_depth(camera: &Camera, start: Vec2) -> f32 {
    let ray = camera.ray(start);
    let fallback = camera.distance;
    if ray.dir.y < -1e-4 {
        let s = -ray.origin.y / ray.dir.y;
        let p = ray.origin + ray.dir * s;
        let d = camera.depth_of(p);
        if d > crate::camera::NEAR * 4.0 && d < camera.distance * 3.0 {
            return d;
        }
    }
    fallback
}

/// Placeholder depth profile: a linear tilt out of the picture plane.
///
/// `depth(s) = base + s · tan θ`, with `s` the stroke's arc length converted to metres at
/// the base depth and `θ` from a golden-angle sequence over the branch index and seed so
/// siblings lean alternately towards and away from the viewer. Trunks stay in the
/// picture plane. The distance-field search of DESIGN §2 replaces this.
pub fn depth_profile(
    points: &[Vec2],
    camera: &Camera,
    base_depth: f32,
    branch_index: usize,
    seed: u64,
    is_trunk: bool,
) -> Vec<f32> {
    let theta = if is_trunk {
        0.0
    } else {
        let phase = (seed % 1024) as f32 * 0.618_034;
        (branch_index as f32 * 2.399_963 + phase).sin() * 50f32.to_radians()
    };
    let k = theta.tan() * camera.world_per_px(base_depth);
    let mut s = 0.0;
    let mut out = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            s += p.distance(points[i - 1]);
        }
        out.push((base_depth + s * k).max(crate::camera::NEAR * 2.0));
    }
    out
}

/// Lifts every stroke of the document, parents first (drawing order).
pub fn lift_document(doc: &Document) -> Result<(Vec<LiftedBranch>, LiftReport), LiftError> {
    if doc.strokes.is_empty() {
        return Err(LiftError::NoStrokes);
    }
    let mut branches: Vec<LiftedBranch> = Vec::with_capacity(doc.strokes.len());
    let mut report = LiftReport::default();
    for (si, stroke) in doc.strokes.iter().enumerate() {
        let camera = doc.camera_for(stroke);
        let pts = clean_stroke(&stroke.points);
        if pts.len() < 2 {
            report.skipped.push(si);
            continue;
        }
        let attach = find_attachment(&branches, &camera, pts[0], doc.settings.snap_radius_px);
        let (parent, t, anchor, base_depth) = match attach {
            Some((p, t, _)) => {
                let anchor = point_at(&branches[p].points, t);
                (Some(p), t, anchor, camera.depth_of(anchor))
            }
            None => {
                let d = trunk_base_depth(&camera, pts[0]);
                (None, 0.0, camera.point_at_depth(pts[0], d), d)
            }
        };
        if !base_depth.is_finite() || base_depth <= crate::camera::NEAR {
            return Err(LiftError::Unprojectable { stroke: si });
        }
        let depths = depth_profile(&pts, &camera, base_depth, branches.len(), doc.seed, parent.is_none());
        let points: Vec<Vec3> = pts.iter().zip(&depths).map(|(p, d)| camera.point_at_depth(*p, *d)).collect();
        if points.iter().any(|p| !p.is_finite()) {
            return Err(LiftError::Unprojectable { stroke: si });
        }
        for (p3, p2) in points.iter().zip(&pts) {
            if let Some(back) = camera.project(*p3) {
                report.max_reprojection_px = report.max_reprojection_px.max(back.distance(*p2));
            }
        }
        branches.push(LiftedBranch {
            stroke: si,
            parent,
            attach: Attachment { t, point: anchor },
            points,
            points_2d: pts,
            camera,
        });
    }
    if branches.is_empty() {
        return Err(LiftError::NothingUsable { strokes: doc.strokes.len() });
    }
    Ok((branches, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::document::Stroke;

    fn doc(strokes: &[&[[f32; 2]]]) -> Document {
        Document {
            strokes: strokes.iter().map(|p| Stroke { points: p.to_vec(), ..Stroke::default() }).collect(),
            ..Document::default()
        }
    }

    #[test]
    fn clean_drops_repeats_and_keeps_ends() {
        let raw = [[0.0, 0.0], [0.0, 0.0], [0.1, 0.0], [30.0, 0.0], [30.0, 40.0]];
        let c = clean_stroke(&raw);
        assert_eq!(c[0], Vec2::ZERO);
        assert_eq!(*c.last().unwrap(), Vec2::new(30.0, 40.0));
        assert!(c.windows(2).all(|w| w[0].distance(w[1]) < 8.0));
        assert!(clean_stroke(&[[5.0, 5.0], [5.1, 5.0]]).len() < 2);
    }

    #[test]
    fn huge_stroke_is_resampled() {
        let raw: Vec<[f32; 2]> =
            (0..100_000).map(|i| [i as f32 * 0.01, (i as f32 * 0.001).sin() * 50.0]).collect();
        let c = clean_stroke(&raw);
        assert!(c.len() <= MAX_CLEAN_POINTS);
        assert!(c.len() > 100);
    }

    #[test]
    fn lifted_points_reproject_onto_stroke() {
        let d = doc(&[
            &[[400.0, 540.0], [402.0, 400.0], [398.0, 200.0]],
            &[[400.0, 380.0], [520.0, 260.0], [600.0, 220.0]],
            &[[399.0, 300.0], [300.0, 200.0]],
        ]);
        let (b, report) = lift_document(&d).unwrap();
        assert_eq!(b.len(), 3);
        assert_eq!(b[0].parent, None);
        assert_eq!(b[1].parent, Some(0));
        assert_eq!(b[2].parent, Some(0));
        assert!(report.max_reprojection_px < 0.05, "{}", report.max_reprojection_px);
        // trunk base on the ground
        assert!(b[0].points[0].y.abs() < 1e-3, "{}", b[0].points[0]);
        // children leave the picture plane
        let z: Vec<f32> = b[1].points.iter().map(|p| p.z).collect();
        assert!((z[0] - z[z.len() - 1]).abs() > 0.05);
    }

    #[test]
    fn far_stroke_starts_new_trunk_and_dot_is_skipped() {
        let d = doc(&[&[[200.0, 540.0], [200.0, 300.0]], &[[600.0, 540.0], [600.0, 300.0]], &[[5.0, 5.0]]]);
        let (b, report) = lift_document(&d).unwrap();
        assert_eq!(b.len(), 2);
        assert_eq!(b[1].parent, None);
        assert_eq!(report.skipped, vec![2]);
    }

    #[test]
    fn empty_and_unusable_documents_are_errors() {
        assert_eq!(lift_document(&doc(&[])).unwrap_err(), LiftError::NoStrokes);
        assert!(matches!(
            lift_document(&doc(&[&[[1.0, 1.0]]])).unwrap_err(),
            LiftError::NothingUsable { .. }
        ));
    }

    #[test]
    fn rotated_camera_strokes_reproject_under_their_own_camera() {
        let mut d = doc(&[&[[400.0, 540.0], [400.0, 200.0]]]);
        let side = Camera { yaw: 90.0, ..Camera::default() };
        d.strokes.push(Stroke {
            points: vec![[400.0, 350.0], [250.0, 250.0]],
            camera: Some(side),
            ..Stroke::default()
        });
        let (b, report) = lift_document(&d).unwrap();
        assert_eq!(b[1].parent, Some(0));
        assert!(report.max_reprojection_px < 0.05);
        // seen from the side, the branch extends along the world Z axis
        let dz = b[1].points.last().unwrap().z - b[1].points[0].z;
        assert!(dz.abs() > 0.5, "{dz}");
    }
}
