//! Small geometric helpers shared by the stages: nearest points on segments, seed
//! mixing, and a vector in `f64`.

use glam::{Vec2, Vec3};

/// Parameter `u ∈ [0, 1]` of the point of segment `ab` nearest `p` (0 for a degenerate
/// segment).
fn nearest_param(ap: f32, len2: f32) -> f32 {
    if len2 > 0.0 { (ap / len2).clamp(0.0, 1.0) } else { 0.0 }
}

/// Distance from `p` to segment `ab` in the plane, and the parameter of the nearest point.
pub fn point_segment_2d(p: Vec2, a: Vec2, b: Vec2) -> (f32, f32) {
    let ab = b - a;
    let u = nearest_param((p - a).dot(ab), ab.length_squared());
    (p.distance(a + ab * u), u)
}

/// Distance from `p` to segment `ab` in the plane.
pub fn point_segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    point_segment_2d(p, a, b).0
}

/// Distance from `p` to segment `ab` in space.
pub fn point_segment_distance_3d(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let u = nearest_param((p - a).dot(ab), ab.length_squared());
    p.distance(a + ab * u)
}

/// Parameters `(s, t) ∈ [0, 1]²` of the nearest points `p0 + s (p1 − p0)` and
/// `q0 + t (q1 − q0)` of two segments in space (Ericson, "Real-Time Collision Detection",
/// 2005, §5.1.9; a degenerate segment is treated as its first point).
pub fn segment_segment_params(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> (f32, f32) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    const EPS: f32 = 1e-12;
    if a <= EPS && e <= EPS {
        return (0.0, 0.0);
    }
    if a <= EPS {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(r);
    if e <= EPS {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(d2);
    let denom = a * e - b * b;
    let mut s = if denom > EPS * a * e { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

/// A seed for the random stream of item `index` of kind `salt` under the document seed
/// `seed`: distinct odd multipliers keep streams of different items and kinds apart.
pub fn mix_seed(seed: u64, index: u64, salt: u64) -> u64 {
    seed ^ index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ salt.wrapping_add(1).wrapping_mul(0xD6E8_FEB8_6659_FD93)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_to_segments() {
        let (d, u) = point_segment_2d(Vec2::new(1.0, 1.0), Vec2::ZERO, Vec2::new(2.0, 0.0));
        assert!((d - 1.0).abs() < 1e-6 && (u - 0.5).abs() < 1e-6);
        assert!((point_segment_distance(Vec2::new(-3.0, 4.0), Vec2::ZERO, Vec2::X) - 5.0).abs() < 1e-6);
        assert_eq!(point_segment_distance(Vec2::ONE, Vec2::ZERO, Vec2::ZERO), Vec2::ONE.length());
        let d3 = point_segment_distance_3d(Vec3::new(0.5, 2.0, 0.0), Vec3::ZERO, Vec3::X);
        assert!((d3 - 2.0).abs() < 1e-6);
        assert!(mix_seed(1, 2, 3) != mix_seed(1, 3, 2));
    }

    #[test]
    fn nearest_points_of_two_segments_beat_sampling() {
        // Crossing, parallel, touching at an end, and degenerate segments: the distance
        // at the returned parameters is never more than the best of a dense sampling.
        let cases = [
            (Vec3::ZERO, Vec3::X, Vec3::new(0.5, -1.0, 1.0), Vec3::new(0.5, 1.0, 1.0)),
            (Vec3::ZERO, Vec3::X, Vec3::new(0.2, 1.0, 0.0), Vec3::new(3.0, 1.0, 0.0)),
            (Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.5, 0.0), Vec3::new(4.0, 3.0, 1.0)),
            (Vec3::ONE, Vec3::ONE, Vec3::ZERO, Vec3::new(0.0, 2.0, 0.0)),
            (Vec3::ZERO, Vec3::Y, Vec3::X, Vec3::X),
            (Vec3::ZERO, Vec3::ZERO, Vec3::X, Vec3::X),
        ];
        for (p0, p1, q0, q1) in cases {
            let (s, t) = segment_segment_params(p0, p1, q0, q1);
            assert!((0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t));
            let d = p0.lerp(p1, s).distance(q0.lerp(q1, t));
            let mut best = f32::MAX;
            for i in 0..=200 {
                for j in 0..=200 {
                    let a = p0.lerp(p1, i as f32 / 200.0);
                    best = best.min(a.distance(q0.lerp(q1, j as f32 / 200.0)));
                }
            }
            assert!(d <= best + 1e-5, "{p0} {p1} {q0} {q1}: {d} > {best}");
        }
    }
}

/// A 3-vector in `f64` (glam's f64 types are not enabled in this workspace): the
/// L-system turtle keeps its state in it, and the mesh checks test triangles with it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DVec3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl DVec3 {
    /// All zeros.
    pub const ZERO: Self = Self::new(0.0, 0.0, 0.0);
    /// All `+∞`.
    pub const INFINITY: Self = Self::splat(f64::INFINITY);
    /// All `−∞`.
    pub const NEG_INFINITY: Self = Self::splat(f64::NEG_INFINITY);
    /// The unit x axis.
    pub const X: Self = Self::new(1.0, 0.0, 0.0);
    /// The unit y axis.
    pub const Y: Self = Self::new(0.0, 1.0, 0.0);
    /// The unit z axis.
    pub const Z: Self = Self::new(0.0, 0.0, 1.0);
    /// A vector from its coordinates.
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self { x, y, z }
    }
    /// A vector from an array.
    pub fn from(a: [f64; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
    /// All three coordinates `v`.
    pub const fn splat(v: f64) -> Self {
        Self::new(v, v, v)
    }
    /// Dot product.
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product.
    pub fn cross(self, o: Self) -> Self {
        Self::new(self.y * o.z - self.z * o.y, self.z * o.x - self.x * o.z, self.x * o.y - self.y * o.x)
    }
    /// Squared length.
    pub fn length_squared(self) -> f64 {
        self.dot(self)
    }
    /// Length.
    pub fn length(self) -> f64 {
        self.dot(self).sqrt()
    }
    /// This vector scaled to unit length.
    pub fn normalize(self) -> Self {
        self * (1.0 / self.length())
    }
    /// Squared distance to `o`.
    pub fn distance_squared(self, o: Self) -> f64 {
        (self - o).length_squared()
    }
    /// Whether every coordinate is finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
    /// Per-coordinate minimum.
    pub fn min(self, o: Self) -> Self {
        Self::new(self.x.min(o.x), self.y.min(o.y), self.z.min(o.z))
    }
    /// Per-coordinate maximum.
    pub fn max(self, o: Self) -> Self {
        Self::new(self.x.max(o.x), self.y.max(o.y), self.z.max(o.z))
    }
    /// The largest coordinate.
    pub fn max_element(self) -> f64 {
        self.x.max(self.y).max(self.z)
    }
    /// As an `f32` vector.
    pub fn as_vec3(self) -> Vec3 {
        Vec3::new(self.x as f32, self.y as f32, self.z as f32)
    }
    /// Per-coordinate absolute value.
    pub fn abs(self) -> Self {
        Self::new(self.x.abs(), self.y.abs(), self.z.abs())
    }
    /// Whether every coordinate is at most `o`'s.
    pub fn le_all(self, o: Self) -> bool {
        self.x <= o.x && self.y <= o.y && self.z <= o.z
    }
    /// Rodrigues' rotation of `self` about the unit `axis` by `angle` radians.
    pub fn rotate(self, axis: Self, angle: f64) -> Self {
        let (s, c) = (libm::sin(angle), libm::cos(angle));
        self * c + axis.cross(self) * s + axis * (axis.dot(self) * (1.0 - c))
    }
}

impl std::ops::Add for DVec3 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl std::ops::Sub for DVec3 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl std::ops::Mul<f64> for DVec3 {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self::new(self.x * k, self.y * k, self.z * k)
    }
}

impl std::ops::Index<usize> for DVec3 {
    type Output = f64;
    /// Coordinate `i` (0 x, 1 y, anything else z).
    fn index(&self, i: usize) -> &f64 {
        match i {
            0 => &self.x,
            1 => &self.y,
            _ => &self.z,
        }
    }
}

impl std::fmt::Display for DVec3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}, {}, {})", self.x, self.y, self.z)
    }
}
