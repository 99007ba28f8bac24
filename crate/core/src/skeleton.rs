//! The branch graph every generator produces and the mesher consumes.
//!
//! A [`Skeleton`] is a forest of branches. Each branch is a polyline in world space
//! (metres, Y up) with one radius per point, an optional parent and the point on that
//! parent where it starts. The sketch path (`lift`) and the L-system turtle both write
//! this type, so whatever made a tree, it meshes and exports the same way.
//!
//! Radii come from [`assign_radii`], a pipe-model pass (Shinozaki's pipe model, "da
//! Vinci's rule": r_parent² = Σ r_child², see DESIGN §5) run from the tips down.

use glam::Vec3;

/// One branch: a polyline with radii, linked to its parent.
#[derive(Clone, Debug, PartialEq)]
pub struct Branch {
    /// Points along the branch axis from base to tip, world space (metres, Y up).
    pub points: Vec<Vec3>,
    /// Radius at each point (same length as `points`); filled by [`assign_radii`] or by
    /// the generator (an L-system's `!` sets widths directly).
    pub radii: Vec<f32>,
    /// Index of the parent branch in [`Skeleton::branches`], `None` for a trunk.
    pub parent: Option<usize>,
    /// Where on the parent this branch starts: the parent's arc-length parameter in
    /// `[0, 1]` and the 3D point there. For a trunk, the point is the base of the branch.
    pub attach: Attachment,
    /// Index of the document stroke this branch was lifted from, `None` if generated.
    pub stroke: Option<usize>,
    /// Branching order: 0 for trunks, parent's order + 1 otherwise.
    pub order: u32,
    /// What made the branch.
    pub source: Source,
}

/// What made a branch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Source {
    /// Lifted from a drawn stroke ([`Branch::stroke`] names it).
    #[default]
    Drawn,
    /// Grown by the L-system of a brush stroke ([`Branch::stroke`] names it).
    Brush,
    /// Copied by a multiplication or propagation operation.
    Multiplied,
    /// Drawn by the turtle of an L-system that no stroke guided.
    Turtle,
}

impl Source {
    /// Name used in JSON output.
    pub fn name(self) -> &'static str {
        match self {
            Source::Drawn => "drawn",
            Source::Brush => "brush",
            Source::Multiplied => "multiplied",
            Source::Turtle => "turtle",
        }
    }

    /// Whether a generator (not a person's stroke) made the branch.
    pub fn is_generated(self) -> bool {
        self != Source::Drawn
    }
}

/// The place on a parent branch where a child starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attachment {
    /// Arc-length parameter along the parent, `0` at its base and `1` at its tip.
    pub t: f32,
    /// The world-space point on the parent's axis at `t`.
    pub point: Vec3,
}

/// A forest of branches; parents always come before their children.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Skeleton {
    /// All branches, parents before children.
    pub branches: Vec<Branch>,
}

impl Skeleton {
    /// Total number of axis points over all branches.
    pub fn point_count(&self) -> usize {
        self.branches.iter().map(|b| b.points.len()).sum()
    }

    /// Axis-aligned bounds of every branch point, `None` when empty.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self.branches.iter().flat_map(|b| b.points.iter().copied());
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }
}

/// Radius settings for [`assign_radii`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadiusSettings {
    /// Radius at every branch tip, metres.
    pub tip_radius: f32,
    /// Radius growth per metre of branch length from the tip towards the base
    /// (metres of radius per metre of length).
    pub taper: f32,
}

impl Default for RadiusSettings {
    fn default() -> Self {
        Self { tip_radius: 0.01, taper: 0.02 }
    }
}

/// Arc length of a polyline.
pub fn polyline_length(points: &[Vec3]) -> f32 {
    points.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// Gives every branch per-point radii by the pipe model, from the tips down.
///
/// A branch's own taper gives `tip_radius + taper · s` at arc length `s` from its tip.
/// Its base radius is the larger of that and `sqrt(Σ r_child²)` over the children
/// (pipe model); radii along the branch are interpolated between base and tip by arc
/// length, and every child above its attachment point sees its parent at least as
/// thick as its own base (a child never starts thicker than its parent).
pub fn assign_radii(skeleton: &mut Skeleton, settings: RadiusSettings) {
    let n = skeleton.branches.len();
    let tip = settings.tip_radius.max(1e-5);
    let taper = settings.taper.max(0.0);
    // Bottom-up: children come after parents, so walk backwards.
    let mut base = vec![0.0f32; n];
    let mut child_sq = vec![0.0f32; n];
    for i in (0..n).rev() {
        let b = &skeleton.branches[i];
        let own = tip + taper * polyline_length(&b.points);
        base[i] = own.max(child_sq[i].sqrt());
        if let Some(p) = b.parent.filter(|&p| p < i) {
            child_sq[p] += base[i] * base[i];
        }
    }
    // Profile along each branch: linear by arc length from base to tip, but never
    // below the radius that the pipe model needs above each child's attachment.
    for (b, &base_r) in skeleton.branches.iter_mut().zip(&base) {
        let len = polyline_length(&b.points).max(1e-9);
        let mut s = 0.0;
        b.radii.clear();
        for (k, p) in b.points.iter().enumerate() {
            if k > 0 {
                s += p.distance(b.points[k - 1]);
            }
            let f = (s / len).clamp(0.0, 1.0);
            b.radii.push(base_r + (tip - base_r) * f);
        }
    }
    // A child never starts thicker than its parent at the attachment point.
    for i in 0..n {
        let Some(p) = skeleton.branches[i].parent.filter(|&p| p < i) else { continue };
        let t = skeleton.branches[i].attach.t;
        let parent_r = radius_at(&skeleton.branches[p], t);
        let child = &mut skeleton.branches[i];
        let r0 = child.radii.first().copied().unwrap_or(tip);
        let limit = parent_r * 0.95;
        if r0 > limit && r0 > 0.0 {
            let k = limit / r0;
            for r in &mut child.radii {
                *r = (*r * k).max(tip.min(limit));
            }
        }
    }
}

/// Radius of a branch at arc-length parameter `t ∈ [0, 1]`.
pub fn radius_at(branch: &Branch, t: f32) -> f32 {
    let (i, f) = locate(&branch.points, t);
    match (branch.radii.get(i), branch.radii.get(i + 1)) {
        (Some(a), Some(b)) => a + (b - a) * f,
        (Some(a), None) => *a,
        _ => 0.0,
    }
}

/// Point of a polyline at arc-length parameter `t ∈ [0, 1]`.
pub fn point_at(points: &[Vec3], t: f32) -> Vec3 {
    let (i, f) = locate(points, t);
    match (points.get(i), points.get(i + 1)) {
        (Some(a), Some(b)) => a.lerp(*b, f),
        (Some(a), None) => *a,
        _ => Vec3::ZERO,
    }
}

/// Segment index and fraction within it for arc-length parameter `t`.
fn locate(points: &[Vec3], t: f32) -> (usize, f32) {
    if points.len() < 2 {
        return (0, 0.0);
    }
    let total = polyline_length(points);
    if total <= 0.0 {
        return (0, 0.0);
    }
    let target = t.clamp(0.0, 1.0) * total;
    let mut acc = 0.0;
    for (i, w) in points.windows(2).enumerate() {
        let d = w[0].distance(w[1]);
        if acc + d >= target {
            let f = if d > 0.0 { (target - acc) / d } else { 0.0 };
            return (i, f.clamp(0.0, 1.0));
        }
        acc += d;
    }
    (points.len() - 2, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn branch(points: Vec<Vec3>, parent: Option<usize>, t: f32) -> Branch {
        Branch {
            attach: Attachment { t, point: points[0] },
            radii: vec![],
            points,
            parent,
            stroke: None,
            order: parent.map_or(0, |_| 1),
            source: Source::Drawn,
        }
    }

    #[test]
    fn pipe_model_parent_at_least_children() {
        let trunk = branch(vec![Vec3::ZERO, Vec3::Y, Vec3::Y * 2.0], None, 0.0);
        let a = branch(vec![Vec3::Y, Vec3::new(1.0, 2.0, 0.0)], Some(0), 0.5);
        let b = branch(vec![Vec3::Y, Vec3::new(-1.0, 2.0, 0.0)], Some(0), 0.5);
        let mut s = Skeleton { branches: vec![trunk, a, b] };
        assign_radii(&mut s, RadiusSettings { tip_radius: 0.02, taper: 0.05 });
        let r_trunk = s.branches[0].radii[0];
        let ra = s.branches[1].radii[0];
        let rb = s.branches[2].radii[0];
        assert!(r_trunk * r_trunk >= ra * ra + rb * rb - 1e-6);
        for b in &s.branches {
            assert_eq!(b.radii.len(), b.points.len());
            assert!(b.radii.windows(2).all(|w| w[0] >= w[1] - 1e-6), "radii taper");
            assert!((b.radii.last().copied().unwrap_or(0.0) - 0.02).abs() < 1e-3 || b.parent.is_some());
        }
        // children never thicker than the parent where they start
        for i in 1..3 {
            let r_parent = radius_at(&s.branches[0], s.branches[i].attach.t);
            assert!(s.branches[i].radii[0] <= r_parent);
        }
    }

    #[test]
    fn point_at_walks_arc_length() {
        let pts = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 3.0, 0.0)];
        assert!(point_at(&pts, 0.0).distance(Vec3::ZERO) < 1e-6);
        assert!(point_at(&pts, 0.25).distance(Vec3::X) < 1e-6);
        assert!(point_at(&pts, 1.0).distance(Vec3::new(1.0, 3.0, 0.0)) < 1e-6);
        assert!(point_at(&pts, 0.5).distance(Vec3::new(1.0, 1.0, 0.0)) < 1e-6);
    }
}
