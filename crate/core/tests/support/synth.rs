//! Synthetic ground truth for the lift: seeded 3D trees built in code, drawn as hand-like
//! strokes (uneven spacing, jitter, starts a little off the parent) from given cameras.
//! Shared by `tests/lift.rs`, `benches/lift.rs` and the native-vs-wasm harness; its
//! trigonometry goes through `libm` so the inputs are the same bits on every platform.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use glam::{Vec2, Vec3};
use treesketch_core::camera::Camera;
use treesketch_core::lift::{LiftedBranch, Lifter};
use treesketch_core::lsystem::rng::SplitMix64;
use treesketch_core::skeleton::{point_at, polyline_length};
use treesketch_core::{Document, Stroke};

/// A seeded generator with the helpers the generator needs.
pub struct Rng(pub SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(SplitMix64::new(seed))
    }
    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.0.next_f64() as f32
    }
    pub fn index(&mut self, n: usize) -> usize {
        ((self.0.next_f64() * n as f64) as usize).min(n.saturating_sub(1))
    }
}

/// A 3D branch of the ground-truth tree.
#[derive(Clone, Debug)]
pub struct TrueBranch {
    pub points: Vec<Vec3>,
    pub parent: Option<usize>,
    pub order: u32,
}

/// A tree of `n` branches (the first is the trunk), sizes shrinking with the count so a
/// thousand branches still fit the default view.
pub fn tree(seed: u64, n: usize) -> Vec<TrueBranch> {
    let mut rng = Rng::new(seed);
    let height = 4.2;
    let mut trunk = Vec::new();
    let lean = Vec3::new(rng.range(-0.15, 0.15), 0.0, rng.range(-0.15, 0.15));
    for i in 0..=40 {
        let f = i as f32 / 40.0;
        trunk.push(Vec3::new(0.0, height * f, 0.0) + lean * f * f);
    }
    let mut out = vec![TrueBranch { points: trunk, parent: None, order: 0 }];
    let shrink = libm::powf(20.0 / n.max(20) as f32, 0.35);
    while out.len() < n {
        // parents: the trunk for a third of the branches, otherwise a branch of order < 3
        let p = if rng.range(0.0, 1.0) < 0.35 || out.len() < 4 {
            0
        } else {
            let cands: Vec<usize> = (0..out.len()).filter(|&i| out[i].order < 3).collect();
            cands[rng.index(cands.len())]
        };
        let parent = &out[p];
        let t = if p == 0 { rng.range(0.35, 0.95) } else { rng.range(0.25, 0.9) };
        let base = point_at(&parent.points, t);
        let plen = polyline_length(&parent.points);
        let len = (plen * rng.range(0.3, 0.6) * if p == 0 { shrink } else { 1.0 }).max(0.15);
        let az = rng.range(0.0, std::f32::consts::TAU);
        let el = rng.range(15f32.to_radians(), 60f32.to_radians());
        let mut dir =
            Vec3::new(libm::cosf(az) * libm::cosf(el), libm::sinf(el), libm::sinf(az) * libm::cosf(el));
        let steps = ((len / 0.06).ceil() as usize).clamp(4, 60);
        let droop = rng.range(-0.3, 0.3);
        let mut pts = vec![base];
        for _ in 0..steps {
            dir = (dir + Vec3::new(0.0, droop / steps as f32, 0.0)).normalize();
            let last = *pts.last().unwrap();
            pts.push(last + dir * (len / steps as f32));
        }
        let order = out[p].order + 1;
        out.push(TrueBranch { points: pts, parent: Some(p), order });
    }
    out
}

/// Draws a 3D polyline under `camera` as a hand would: uneven spacing (2 to 12 px),
/// ±`jitter` px noise, and (for a child) the first point moved 1–4 px off the parent.
pub fn draw(rng: &mut Rng, camera: &Camera, pts: &[Vec3], jitter: f32, off_parent: bool) -> Vec<[f32; 2]> {
    let px: Vec<Vec2> = pts.iter().filter_map(|p| camera.project(*p)).collect();
    let total: f32 = px.windows(2).map(|w| w[0].distance(w[1])).sum();
    let mut out = Vec::new();
    let mut s = 0.0;
    let mut seg = 0;
    let mut acc = 0.0;
    while s <= total && px.len() >= 2 {
        while seg + 2 < px.len() && acc + px[seg].distance(px[seg + 1]) < s {
            acc += px[seg].distance(px[seg + 1]);
            seg += 1;
        }
        let d = px[seg].distance(px[seg + 1]).max(1e-6);
        let q = px[seg].lerp(px[seg + 1], ((s - acc) / d).clamp(0.0, 1.0));
        let n = Vec2::new(rng.range(-jitter, jitter), rng.range(-jitter, jitter));
        out.push([q.x + n.x, q.y + n.y]);
        s += rng.range(2.0, 12.0);
    }
    if let Some(last) = px.last() {
        out.push([last.x, last.y]);
    }
    if off_parent && !out.is_empty() {
        let a = rng.range(0.0, std::f32::consts::TAU);
        let r = rng.range(1.0, 4.0);
        out[0][0] += libm::cosf(a) * r;
        out[0][1] += libm::sinf(a) * r;
    }
    out
}

/// A document drawing `tree` under the default front camera.
pub fn document(seed: u64, n: usize) -> Document {
    let t = tree(seed, n);
    let camera = Camera::default();
    let mut rng = Rng::new(seed ^ 0xD1B5_4A32_D192_ED03);
    let strokes = t
        .iter()
        .map(|b| Stroke {
            points: draw(&mut rng, &camera, &b.points, 0.6, b.parent.is_some()),
            ..Stroke::default()
        })
        .collect();
    Document { seed, strokes, ..Document::default() }
}

/// Distance from `p` to a drawn polyline, pixels.
pub fn distance_to_stroke(p: Vec2, stroke: &[[f32; 2]]) -> f32 {
    let pts: Vec<Vec2> = stroke.iter().map(|q| Vec2::new(q[0], q[1])).collect();
    if pts.len() == 1 {
        return p.distance(pts[0]);
    }
    pts.windows(2)
        .map(|w| {
            let ab = w[1] - w[0];
            let l2 = ab.length_squared();
            let u = if l2 > 0.0 { ((p - w[0]).dot(ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
            p.distance(w[0] + ab * u)
        })
        .fold(f32::INFINITY, f32::min)
}

/// The same strokes with random depth profiles (uniform tilt in ±60°, bend in ±0.5, about the
/// search's own ranges), each base on its randomised parent: the baseline the search
/// must beat.
pub fn random_depths(branches: &[LiftedBranch], seed: u64) -> Vec<LiftedBranch> {
    let mut rng = Rng::new(seed);
    let mut out: Vec<LiftedBranch> = Vec::with_capacity(branches.len());
    for b in branches {
        let cam = b.camera;
        let d0 = match b.parent {
            Some(p) => cam.depth_of(point_at(&out[p].points, b.attach.t)),
            None => cam.depth_of(b.points[0]),
        };
        let flat: Vec<Vec3> = b.points_2d.iter().map(|p| cam.point_at_depth(*p, d0)).collect();
        let total = polyline_length(&flat).max(1e-9);
        let a = libm::tanf(rng.range(-60f32.to_radians(), 60f32.to_radians()));
        let bend = rng.range(-0.5, 0.5);
        let mut s = 0.0;
        let mut pts = Vec::with_capacity(flat.len());
        for (i, p2) in b.points_2d.iter().enumerate() {
            if i > 0 {
                s += flat[i].distance(flat[i - 1]);
            }
            let d = (d0 + a * s + bend * s * s / total).max(0.1);
            pts.push(cam.point_at_depth(*p2, d));
        }
        let mut nb = b.clone();
        nb.points = pts;
        out.push(nb);
    }
    out
}

/// The append case the benchmarks time: a [`Lifter`] holding a 500-stroke tree, the
/// 501st stroke and its camera. Asserts that pushing it takes the append path.
pub fn append_case() -> (Lifter, Stroke, Camera) {
    let full = document(8, 501);
    let mut base = full.clone();
    base.strokes.truncate(500);
    let lifter = Lifter::from_document(&base).unwrap();
    let last = full.strokes[500].clone();
    let cam = full.camera_for(&last);
    let mut probe = lifter.clone();
    probe.push_stroke(&last, cam).unwrap();
    assert_eq!(probe.full_lifts(), lifter.full_lifts(), "stroke 501 should append");
    (lifter, last, cam)
}
