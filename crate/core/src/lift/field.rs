//! The ground distance field of Okabe, Owada & Igarashi 2005 (§4, "depth by distance
//! field"; seed `002_…` §2.2, Figure 2.2): every placed branch is projected onto the
//! ground plane (world `y = 0`, coordinates `(x, z)`) and the field at a ground point is
//! the distance to the nearest projected branch.
//!
//! The paper rasterises the field; here it is exact: projected branches are kept as
//! segments in a uniform grid of buckets, and a query walks rings of cells outwards until
//! no unvisited cell can hold anything nearer. Distances are capped at `cap` (beyond it a
//! candidate gains nothing, and the walk stays local), so the answer is
//! `min(exact distance, cap)` whatever the grid's extent or resolution: points outside the
//! grid fall in its border cells and are still answered exactly. Adding a branch costs its
//! segments' bucket inserts, a query touches a few cells where branches are dense; unlike a
//! raster with an exact EDT, nothing is recomputed when a branch is added.

use glam::Vec2;

/// Segments projected onto the ground, bucketed in a uniform grid.
#[derive(Clone, Debug, PartialEq)]
pub struct GroundField {
    origin: Vec2,
    cell: f32,
    n: usize,
    cap: f32,
    buckets: Vec<Vec<u32>>,
    segs: Vec<[Vec2; 2]>,
}

impl GroundField {
    /// A field over the square `centre ± half` (ground `(x, z)`), `n × n` cells, with
    /// distances capped at `cap`.
    pub fn new(centre: Vec2, half: f32, n: usize, cap: f32) -> Self {
        let n = n.clamp(1, 1024);
        let half = if half.is_finite() && half > 0.0 { half } else { 1.0 };
        Self {
            origin: centre - Vec2::splat(half),
            cell: 2.0 * half / n as f32,
            n,
            cap: if cap.is_finite() && cap > 0.0 { cap } else { half },
            buckets: vec![Vec::new(); n * n],
            segs: Vec::new(),
        }
    }

    /// The distance cap.
    pub fn cap(&self) -> f32 {
        self.cap
    }

    /// Number of segments held.
    pub fn len(&self) -> usize {
        self.segs.len()
    }

    /// Whether nothing was added yet.
    pub fn is_empty(&self) -> bool {
        self.segs.is_empty()
    }

    fn cell_of(&self, p: Vec2) -> (usize, usize) {
        let c = (p - self.origin) / self.cell;
        let clampi = |v: f32| {
            if v.is_nan() { 0 } else { (v.floor().max(0.0) as usize).min(self.n - 1) }
        };
        (clampi(c.x), clampi(c.y))
    }

    /// Adds a projected polyline.
    pub fn add_polyline(&mut self, pts: &[Vec2]) {
        for w in pts.windows(2) {
            if !(w[0].is_finite() && w[1].is_finite()) {
                continue;
            }
            let id = self.segs.len() as u32;
            self.segs.push([w[0], w[1]]);
            let (x0, y0) = self.cell_of(w[0].min(w[1]));
            let (x1, y1) = self.cell_of(w[0].max(w[1]));
            for y in y0..=y1 {
                for x in x0..=x1 {
                    self.buckets[y * self.n + x].push(id);
                }
            }
        }
    }

    /// `min(distance to the nearest segment, cap)`; `cap` when the field is empty.
    pub fn distance(&self, p: Vec2) -> f32 {
        if !p.is_finite() {
            return 0.0;
        }
        let (cx, cy) = self.cell_of(p);
        let mut best = self.cap;
        let n = self.n as i64;
        let kmax = (self.cap / self.cell).ceil() as i64 + 1;
        for k in 0..=kmax {
            // every cell of ring k is at least (k - 1) cells away from p
            if (k - 1) as f32 * self.cell >= best {
                break;
            }
            let (x0, x1, y0, y1) = (cx as i64 - k, cx as i64 + k, cy as i64 - k, cy as i64 + k);
            for y in y0.max(0)..=y1.min(n - 1) {
                let edge = y == y0 || y == y1;
                let step = if edge { 1 } else { (x1 - x0).max(1) as usize };
                let mut x = x0;
                while x <= x1 {
                    if x >= 0 && x < n {
                        for &s in &self.buckets[y as usize * self.n + x as usize] {
                            let [a, b] = self.segs[s as usize];
                            best = best.min(point_segment_distance(p, a, b));
                        }
                    }
                    x += step as i64;
                }
            }
        }
        best
    }
}

/// Distance from `p` to the segment `ab`.
pub fn point_segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let u = if len2 > 0.0 { ((p - a).dot(ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    p.distance(a + ab * u)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lsystem::rng::SplitMix64;

    #[test]
    fn matches_brute_force_inside_and_outside_the_grid() {
        let mut rng = SplitMix64::new(5);
        let mut r = || rng.next_f64() as f32 * 8.0 - 4.0;
        let mut f = GroundField::new(Vec2::ZERO, 2.0, 16, 1.5);
        let mut segs = Vec::new();
        for _ in 0..60 {
            let a = Vec2::new(r(), r());
            let b = a + Vec2::new(r(), r()) * 0.2;
            f.add_polyline(&[a, b]);
            segs.push((a, b));
        }
        for _ in 0..2000 {
            let p = Vec2::new(r(), r()) * 1.3;
            let brute = segs.iter().map(|(a, b)| point_segment_distance(p, *a, *b)).fold(1.5f32, f32::min);
            assert!((f.distance(p) - brute).abs() < 1e-6, "{p}: {} vs {brute}", f.distance(p));
        }
        assert_eq!(GroundField::new(Vec2::ZERO, 1.0, 8, 0.7).distance(Vec2::ONE), 0.7);
    }
}
