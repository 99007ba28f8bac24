//! Skeleton → triangle mesh: branches as generalised cylinders, leaves as folded cards.
//!
//! DESIGN §6. Each branch axis (with the child's attachment point on the parent's axis
//! prepended, so the child's base is sunk inside the parent and no gap shows) is
//! smoothed by a centripetal Catmull–Rom spline (Yuksel, Schaefer & Keyser 2011, "Parameterization
//! and applications of Catmull–Rom curves", evaluated with the Barry–Goldman pyramid) and
//! resampled: a segment is subdivided only where the polyline bends, with at most one
//! ring per `0.12 / detail` metres. Rings are oriented by rotation-minimising frames
//! computed with the double-reflection method (Wang, Jüttler, Zheng & Liu 2008,
//! "Computation of rotation minimizing frames", Algorithm 1), so tubes do not twist.
//! The ring vertex count falls with the square root of the branch's base radius and
//! scales with `detail`; radii come from the skeleton's allometry (pipe model) and are
//! interpolated along the curve. Flat caps close both ends, so every tube is a closed
//! surface once coincident seam vertices are welded.
//!
//! Bark UVs: `u` runs once around the ring (0 → 1, a duplicated seam column), `v`
//! advances by arc length divided by the local circumference, so a square texel stays
//! square on every branch (the texel density follows the circumference; it is constant
//! along a branch of constant radius, not across branches of different radii).
//!
//! Leaves ([`LeafSettings`]): a placeholder arrangement until the arrangement issue lands:
//! along the outer part of every branch beyond its last child (the outer 65 % of
//! branches of order ≥ 1, the outer half of trunks) at `density` leaves per metre,
//! 137.5° apart around the branch (ABOP §4.1 phyllotaxis divergence), angled 50° from
//! the branch towards its tip and rolled so the blade faces the sky (a tilt towards the
//! light, which comes from above). Each leaf is one shared template, a blade folded along
//! its midrib and curved down towards the tip (3 × 5 vertices, 16 triangles, UVs over the
//! whole leaf texture whose alpha gives the silhouette and petiole), transformed into
//! place and merged into one buffer: 50 000 leaves are 750 000 vertices. Size jitter,
//! roll jitter and the first divergence angle come from a SplitMix64 seeded by the
//! document seed and the branch index.
//!
//! The hot loop writes straight into the output arrays (reserved per branch) and reuses
//! its scratch buffers across branches: no allocation per ring or per leaf.

use std::f32::consts::TAU;
use std::ops::Range;

use glam::Vec3;

use crate::error::MeshError;
use crate::lsystem::rng::SplitMix64;
use crate::skeleton::Skeleton;

/// Material of a mesh part.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Material {
    /// Bark: branches and trunks.
    Bark,
    /// Leaves: alpha-masked, double-sided.
    Leaf,
}

impl Material {
    /// Name used in exported files.
    pub fn name(self) -> &'static str {
        match self {
            Material::Bark => "bark",
            Material::Leaf => "leaf",
        }
    }
}

/// A range of triangles drawn with one material.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshPart {
    /// Node and mesh name in exported files.
    pub name: String,
    /// Its material.
    pub material: Material,
    /// Range into [`Mesh::indices`] (a multiple of 3 long).
    pub indices: Range<u32>,
    /// Range of vertices its indices refer to (every index lies in it).
    pub vertices: Range<u32>,
}

/// A triangle mesh as plain arrays; GPU layouts belong to the renderer.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, metres, Y up.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals.
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates (glTF convention: `v` grows down the image).
    pub uvs: Vec<[f32; 2]>,
    /// Tangent space for normal maps, one per vertex: `xyz` the unit tangent along
    /// growing `u`, `w` = ±1 the bitangent sign, bitangent = `w · normal × tangent`
    /// pointing up the image (towards shrinking `v`), as glTF 2.0 `TANGENT` defines it.
    pub tangents: Vec<[f32; 4]>,
    /// Triangle list, counter-clockwise front faces.
    pub indices: Vec<u32>,
    /// Material ranges over `indices`.
    pub parts: Vec<MeshPart>,
}

impl Mesh {
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// Empties every array and the parts, keeping the arrays' capacity.
    pub fn clear(&mut self) {
        self.positions.clear();
        self.normals.clear();
        self.uvs.clear();
        self.tangents.clear();
        self.indices.clear();
        self.parts.clear();
    }

    /// The part drawn with `material`, if any.
    pub fn part(&self, material: Material) -> Option<&MeshPart> {
        self.parts.iter().find(|p| p.material == material)
    }

    /// Axis-aligned bounds of the positions, `None` when empty.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let first = *self.positions.first()?;
        Some(self.positions.iter().fold((first, first), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
            )
        }))
    }
}

/// Leaf placement settings (see the module docs for the arrangement).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeafSettings {
    /// Whether to make leaves at all.
    pub enabled: bool,
    /// Leaves per metre of leafy branch.
    pub density: f32,
    /// Leaf length (petiole to tip), metres; each leaf varies ±25 % around it.
    pub size: f32,
    /// Seed for size, roll and divergence jitter.
    pub seed: u64,
}

impl Default for LeafSettings {
    fn default() -> Self {
        Self { enabled: true, density: 30.0, size: 0.12, seed: 0 }
    }
}

/// Meshing settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshSettings {
    /// Ring vertices on the thickest branch at detail 1; thinner branches get fewer
    /// (at least 5, or `radial_segments` if that is smaller).
    pub radial_segments: u32,
    /// Overall detail factor: scales both the vertices per ring and the rings per metre
    /// (the triangle count grows roughly with its square). 1 is the default.
    pub detail: f32,
    /// Leaves.
    pub leaves: LeafSettings,
}

impl Default for MeshSettings {
    fn default() -> Self {
        Self { radial_segments: 16, detail: 1.0, leaves: LeafSettings::default() }
    }
}

/// Largest vertex count a mesh may have.
pub const MAX_VERTICES: usize = 1 << 26;

/// Most curve samples one skeleton segment is split into.
const MAX_SUBDIVISIONS: usize = 16;
/// Ring spacing at detail 1 where the axis bends, metres.
const RING_SPACING: f32 = 0.12;
/// Turn (radians) below which a segment is left straight.
const STRAIGHT: f32 = 0.035;

/// Phyllotactic divergence angle, 137.5° in radians.
const DIVERGENCE: f32 = 137.5 * std::f32::consts::PI / 180.0;

/// Scratch buffers reused from branch to branch.
#[derive(Default)]
struct Scratch {
    axis: Vec<Vec3>,
    radii: Vec<f32>,
    curve: Vec<Vec3>,
    curve_r: Vec<f32>,
    tangents: Vec<Vec3>,
    normals: Vec<Vec3>,
    arc: Vec<f32>,
    ring: Vec<[f32; 2]>,
}

/// Where one leaf goes: its base and orthonormal frame (width, length, face normal).
#[derive(Clone, Copy, Debug)]
struct LeafAnchor {
    base: Vec3,
    width: Vec3,
    length: Vec3,
    normal: Vec3,
    size: f32,
}

/// Meshes every branch of a skeleton as a closed tube and adds the leaves.
///
/// The result has a part named `"branches"` ([`Material::Bark`]) and, when leaves are
/// enabled and any were placed, a part `"leaves"` ([`Material::Leaf`]) after it.
/// Allocates a new [`Mesh`]; a caller that rebuilds often can keep one and use
/// [`mesh_skeleton_into`] instead (same result).
pub fn mesh_skeleton(skeleton: &Skeleton, settings: MeshSettings) -> Result<Mesh, MeshError> {
    let mut mesh = Mesh::default();
    mesh_skeleton_into(skeleton, settings, &mut mesh)?;
    Ok(mesh)
}

/// [`mesh_skeleton`] into a kept mesh: `out` is cleared and refilled, its arrays keep
/// their capacity, so a caller that rebuilds the mesh every frame writes into memory it
/// already has instead of faulting in fresh pages. The result equals what
/// [`mesh_skeleton`] returns. On error `out` is left empty (its buffers are released).
pub fn mesh_skeleton_into(
    skeleton: &Skeleton,
    settings: MeshSettings,
    out: &mut Mesh,
) -> Result<(), MeshError> {
    let mut mesh = std::mem::take(out);
    mesh.clear();
    let detail = if settings.detail.is_finite() { settings.detail.clamp(0.05, 8.0) } else { 1.0 };
    let max_r =
        skeleton.branches.iter().flat_map(|b| b.radii.iter().copied()).fold(0.0f32, f32::max).max(1e-6);
    let count = skeleton.branches.len();
    // Highest attachment parameter of any child, per branch: leaves grow beyond it.
    let mut last_child = vec![-1.0f32; count];
    for b in &skeleton.branches {
        if let Some(p) = b.parent.filter(|&p| p < count) {
            last_child[p] = last_child[p].max(b.attach.t);
        }
    }
    let leaves = settings.leaves;
    let leafy = leaves.enabled
        && leaves.density.is_finite()
        && leaves.density > 0.0
        && leaves.size.is_finite()
        && leaves.size > 0.0;

    reserve_estimate(&mut mesh, skeleton, &settings, detail, max_r, leafy, &last_child);
    let mut s = Scratch::default();
    let mut anchors: Vec<LeafAnchor> = Vec::new();
    for (bi, b) in skeleton.branches.iter().enumerate() {
        if b.points.iter().any(|p| !p.is_finite()) || b.radii.iter().any(|r| !r.is_finite()) {
            return Err(MeshError::NonFinite { branch: bi });
        }
        s.axis.clear();
        s.radii.clear();
        let r0 = b.radii.first().copied().unwrap_or(0.01).max(1e-5);
        if b.parent.is_some() && b.points.first().is_some_and(|p| p.distance(b.attach.point) > r0 * 0.25) {
            s.axis.push(b.attach.point);
            s.radii.push(r0);
        }
        for (k, p) in b.points.iter().enumerate() {
            let r = b.radii.get(k).copied().unwrap_or(r0);
            if s.axis.last().is_none_or(|l| l.distance(*p) > 1e-5) {
                s.axis.push(*p);
                s.radii.push(r.max(1e-5));
            }
        }
        if s.axis.len() < 2 {
            continue;
        }
        resample(&s.axis, &s.radii, detail, &mut s.curve, &mut s.curve_r);
        tangents(&s.curve, &mut s.tangents);
        rmf_normals(&s.curve, &s.tangents, &mut s.normals);
        s.arc.clear();
        let mut acc = 0.0f32;
        for (i, p) in s.curve.iter().enumerate() {
            if i > 0 {
                acc += p.distance(s.curve[i - 1]);
            }
            s.arc.push(acc);
        }
        let ring = ring_segments(r0, max_r, settings.radial_segments, detail);
        let needed = mesh.positions.len() + s.curve.len() * (ring + 1) + 2 * (ring + 1);
        if needed > MAX_VERTICES {
            return Err(MeshError::TooLarge { vertices: needed, limit: MAX_VERTICES });
        }
        s.ring.clear();
        s.ring.extend((0..ring).map(|j| {
            let a = TAU * j as f32 / ring as f32;
            [libm::cosf(a), libm::sinf(a)]
        }));
        tube(&mut mesh, &s, ring);
        if leafy {
            let frac: f32 = if b.order >= 1 { 0.35 } else { 0.5 };
            place_leaves(&s, frac.max(last_child[bi]), &leaves, bi, &mut anchors);
        }
    }
    let bark_end = mesh.indices.len() as u32;
    let bark_vertices = mesh.positions.len() as u32;
    if bark_end > 0 {
        mesh.parts.push(MeshPart {
            name: "branches".to_owned(),
            material: Material::Bark,
            indices: 0..bark_end,
            vertices: 0..bark_vertices,
        });
    }
    if !anchors.is_empty() {
        let needed = mesh.positions.len() + anchors.len() * LEAF_VERTICES;
        if needed > MAX_VERTICES {
            return Err(MeshError::TooLarge { vertices: needed, limit: MAX_VERTICES });
        }
        emit_leaves(&mut mesh, &anchors);
        mesh.parts.push(MeshPart {
            name: "leaves".to_owned(),
            material: Material::Leaf,
            indices: bark_end..mesh.indices.len() as u32,
            vertices: bark_vertices..mesh.positions.len() as u32,
        });
    }
    *out = mesh;
    Ok(())
}

/// Reserves the output arrays once, before meshing, from a bound on what meshing writes:
/// per branch, the rings `resample` can make at most (every segment split every
/// `RING_SPACING / detail` metres, at most `MAX_SUBDIVISIONS` pieces, the attachment
/// segment included) and, with leaves on, the leaves of its leafy zone (beyond the
/// larger of the zone start and its last child) at the set density plus a tenth for the
/// spline being longer than the polyline. Reserving touches no memory, but a tight
/// reservation lets the allocator keep the freed arrays for the next rebuild (glibc
/// returns a free block at the top of its heap to the kernel once it is more than twice
/// the largest recent block, and a fresh block costs a page fault per 4 KiB written).
/// A mesh that outgrows it grows as usual.
fn reserve_estimate(
    mesh: &mut Mesh,
    skeleton: &Skeleton,
    settings: &MeshSettings,
    detail: f32,
    max_r: f32,
    leafy: bool,
    last_child: &[f32],
) {
    let spacing = RING_SPACING / detail;
    let pieces = |a: Vec3, b: Vec3| ((a.distance(b) / spacing).ceil() as usize).clamp(1, MAX_SUBDIVISIONS);
    let (mut verts, mut tris, mut leaves) = (0usize, 0usize, 0.0f32);
    for (bi, b) in skeleton.branches.iter().enumerate() {
        let r0 = b.radii.first().copied().unwrap_or(0.01).max(1e-5);
        let ring = ring_segments(r0, max_r, settings.radial_segments, detail);
        let attach = match (b.parent, b.points.first()) {
            (Some(_), Some(&first)) => pieces(b.attach.point, first),
            _ => 0,
        };
        let rings = 1 + attach + b.points.windows(2).map(|w| pieces(w[0], w[1])).sum::<usize>();
        verts += rings * (ring + 1) + 2 * (ring + 1);
        tris += rings.saturating_sub(1) * ring * 2 + 2 * ring;
        if leafy {
            let frac: f32 = if b.order >= 1 { 0.35 } else { 0.5 };
            let start = frac.max(last_child.get(bi).copied().unwrap_or(-1.0)).clamp(0.0, 1.0);
            let zone = crate::skeleton::polyline_length(&b.points) * (1.0 - start);
            leaves += settings.leaves.density * zone * 1.1 + 1.0;
        }
    }
    let leaves = if leaves.is_finite() { leaves as usize } else { 0 };
    verts = verts.saturating_add(leaves.saturating_mul(LEAF_VERTICES));
    tris = tris.saturating_add(leaves.saturating_mul(LEAF_TRIANGLES));
    let verts = verts.min(MAX_VERTICES);
    let tris = tris.min(2 * MAX_VERTICES);
    mesh.positions.reserve(verts);
    mesh.normals.reserve(verts);
    mesh.tangents.reserve(verts);
    mesh.uvs.reserve(verts);
    mesh.indices.reserve(tris * 3);
}

/// Ring vertex count for a branch of base radius `r`: `max_segments · detail · √(r / max_r)`,
/// at least 5 (or the maximum if that is smaller).
fn ring_segments(r: f32, max_r: f32, max_segments: u32, detail: f32) -> usize {
    let top = (max_segments.max(3) as f32 * detail).round().clamp(3.0, 256.0);
    let n = (top * (r / max_r).clamp(0.0, 1.0).sqrt()).round();
    n.clamp(5f32.min(top), top) as usize
}

/// Centripetal Catmull–Rom point between `p1` and `p2` at `u ∈ [0, 1]` (Barry–Goldman).
fn catmull_rom(p0: Vec3, p1: Vec3, p2: Vec3, p3: Vec3, u: f32) -> Vec3 {
    let knot = |a: Vec3, b: Vec3| a.distance(b).sqrt().max(1e-4);
    let t1 = knot(p0, p1);
    let t2 = t1 + knot(p1, p2);
    let t3 = t2 + knot(p2, p3);
    let t = t1 + (t2 - t1) * u;
    let a1 = p0 * ((t1 - t) / t1) + p1 * (t / t1);
    let a2 = p1 * ((t2 - t) / (t2 - t1)) + p2 * ((t - t1) / (t2 - t1));
    let a3 = p2 * ((t3 - t) / (t3 - t2)) + p3 * ((t - t2) / (t3 - t2));
    let b1 = a1 * ((t2 - t) / t2) + a2 * (t / t2);
    let b2 = a2 * ((t3 - t) / (t3 - t1)) + a3 * ((t - t1) / (t3 - t1));
    b1 * ((t2 - t) / (t2 - t1)) + b2 * ((t - t1) / (t2 - t1))
}

/// Resamples the polyline `p` (radii `r`) along its centripetal Catmull–Rom spline: the
/// original points are kept, a segment that turns by more than about 2° at either end is
/// split every `RING_SPACING / detail` metres (at most `MAX_SUBDIVISIONS` pieces).
fn resample(p: &[Vec3], r: &[f32], detail: f32, out: &mut Vec<Vec3>, out_r: &mut Vec<f32>) {
    out.clear();
    out_r.clear();
    let n = p.len();
    let spacing = RING_SPACING / detail;
    let cos_straight = 1.0 - STRAIGHT * STRAIGHT * 0.5;
    for i in 0..n - 1 {
        let (p1, p2) = (p[i], p[i + 1]);
        let p0 = if i > 0 { p[i - 1] } else { p1 * 2.0 - p2 };
        let p3 = if i + 2 < n { p[i + 2] } else { p2 * 2.0 - p1 };
        out.push(p1);
        out_r.push(r[i]);
        let d = p2 - p1;
        let len = d.length();
        let cos_in = (p1 - p0).normalize_or_zero().dot(d / len);
        let cos_out = (p3 - p2).normalize_or_zero().dot(d / len);
        if cos_in.min(cos_out) >= cos_straight {
            continue;
        }
        let m = ((len / spacing).ceil() as usize).clamp(1, MAX_SUBDIVISIONS);
        for k in 1..m {
            let u = k as f32 / m as f32;
            out.push(catmull_rom(p0, p1, p2, p3, u));
            out_r.push(r[i] + (r[i + 1] - r[i]) * u);
        }
    }
    out.push(p[n - 1]);
    out_r.push(r[n - 1]);
}

/// Unit tangents by central differences (one-sided at the ends).
fn tangents(axis: &[Vec3], out: &mut Vec<Vec3>) {
    out.clear();
    let n = axis.len();
    out.extend((0..n).map(|i| (axis[(i + 1).min(n - 1)] - axis[i.saturating_sub(1)]).normalize_or(Vec3::Y)));
}

/// Rotation-minimising frames by double reflection (Wang et al. 2008, Algorithm 1).
/// Returns one unit normal per axis point, perpendicular to the tangent there.
fn rmf_normals(axis: &[Vec3], tangents: &[Vec3], out: &mut Vec<Vec3>) {
    out.clear();
    let t0 = tangents[0];
    let helper = if t0.x.abs() < 0.9 { Vec3::X } else { Vec3::Z };
    let mut r = (helper - t0 * helper.dot(t0)).normalize();
    out.push(r);
    for i in 0..axis.len() - 1 {
        let v1 = axis[i + 1] - axis[i];
        let c1 = v1.dot(v1);
        if c1 < 1e-12 {
            out.push(r);
            continue;
        }
        let r_l = r - v1 * (2.0 / c1 * v1.dot(r));
        let t_l = tangents[i] - v1 * (2.0 / c1 * v1.dot(tangents[i]));
        let v2 = tangents[i + 1] - t_l;
        let c2 = v2.dot(v2);
        r = if c2 < 1e-12 { r_l } else { r_l - v2 * (2.0 / c2 * v2.dot(r_l)) };
        // Re-orthogonalise against drift.
        let t = tangents[i + 1];
        r = (r - t * r.dot(t)).normalize_or(r);
        out.push(r);
    }
}

/// Appends one closed tube along the scratch curve with `ring` vertices per ring.
fn tube(mesh: &mut Mesh, s: &Scratch, ring: usize) {
    let n = s.curve.len();
    let stride = ring + 1;
    let verts = n * stride + 2 * (ring + 1);
    mesh.positions.reserve(verts);
    mesh.normals.reserve(verts);
    mesh.uvs.reserve(verts);
    mesh.tangents.reserve(verts);
    mesh.indices.reserve((n - 1) * ring * 6 + ring * 6);
    let base = mesh.positions.len() as u32;
    let mut v = 0.0f32;
    for i in 0..n {
        if i > 0 {
            let circ = TAU * 0.5 * (s.curve_r[i] + s.curve_r[i - 1]);
            v += (s.arc[i] - s.arc[i - 1]) / circ.max(1e-6);
        }
        let (c, t, rv, rad) = (s.curve[i], s.tangents[i], s.normals[i], s.curve_r[i]);
        let bv = t.cross(rv);
        for j in 0..=ring {
            let [cos, sin] = s.ring[j % ring];
            let dir = rv * cos + bv * sin;
            mesh.positions.push((c + dir * rad).to_array());
            // rv ⟂ bv, both unit, cos² + sin² = 1: dir is unit already.
            mesh.normals.push(dir.to_array());
            mesh.uvs.push([j as f32 / ring as f32, v]);
            // Along growing u; normal × tangent is the axis direction (growing v), so w = -1.
            let tan = bv * cos - rv * sin;
            mesh.tangents.push([tan.x, tan.y, tan.z, -1.0]);
        }
    }
    let stride = stride as u32;
    for i in 0..n as u32 - 1 {
        for j in 0..ring as u32 {
            let a = base + i * stride + j;
            let b = a + 1;
            let d = a + stride;
            let c = d + 1;
            mesh.indices.extend_from_slice(&[a, b, d, b, c, d]);
        }
    }
    // Caps: copies of the end rings with the axis direction as normal, fanned to a centre.
    for (ri, sign) in [(n - 1, 1.0f32), (0, -1.0f32)] {
        let normal = (s.tangents[ri] * sign).to_array();
        // Cap UVs: u along the ring normal, v along the binormal; see the side's tangents.
        let rv = s.normals[ri];
        let cap_tangent = [rv.x, rv.y, rv.z, -sign];
        let centre = mesh.positions.len() as u32;
        mesh.positions.push(s.curve[ri].to_array());
        mesh.normals.push(normal);
        mesh.uvs.push([0.5, 0.5]);
        mesh.tangents.push(cap_tangent);
        let first = mesh.positions.len() as u32;
        let src = (base + ri as u32 * stride) as usize;
        for j in 0..ring {
            let p = mesh.positions[src + j];
            let [cos, sin] = s.ring[j];
            mesh.positions.push(p);
            mesh.normals.push(normal);
            mesh.uvs.push([0.5 + 0.5 * cos, 0.5 + 0.5 * sin]);
            mesh.tangents.push(cap_tangent);
        }
        for j in 0..ring as u32 {
            let (p, q) = (first + j, first + (j + 1) % ring as u32);
            if sign > 0.0 {
                mesh.indices.extend_from_slice(&[p, q, centre]);
            } else {
                mesh.indices.extend_from_slice(&[q, p, centre]);
            }
        }
    }
}

/// A uniform `f32` in `[0, 1)`.
fn unit(rng: &mut SplitMix64) -> f32 {
    rng.next_f64() as f32
}

/// Places this branch's leaves along the scratch curve beyond `start_fraction` of its length.
fn place_leaves(
    s: &Scratch,
    start_fraction: f32,
    leaves: &LeafSettings,
    bi: usize,
    out: &mut Vec<LeafAnchor>,
) {
    let Some(&len) = s.arc.last() else { return };
    let start = len * start_fraction.clamp(0.0, 1.0);
    let zone = len - start;
    if zone <= 0.0 {
        return;
    }
    let mut rng = SplitMix64::new(leaves.seed ^ (bi as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let n = (leaves.density * zone + unit(&mut rng)).floor() as usize;
    let phi0 = unit(&mut rng) * TAU;
    let (cos50, sin50) = (libm::cosf(50f32.to_radians()), libm::sinf(50f32.to_radians()));
    let mut j = 0usize;
    for k in 0..n {
        let jitter = (unit(&mut rng) - 0.5) * 0.6;
        let at = (start + zone * (k as f32 + 0.5 + jitter) / n as f32).clamp(0.0, len);
        while j + 2 < s.arc.len() && s.arc[j + 1] < at {
            j += 1;
        }
        let seg = (s.arc[j + 1] - s.arc[j]).max(1e-9);
        let f = ((at - s.arc[j]) / seg).clamp(0.0, 1.0);
        let pos = s.curve[j].lerp(s.curve[j + 1], f);
        let t = s.tangents[j].lerp(s.tangents[j + 1], f).normalize_or(s.tangents[j]);
        let nr = s.normals[j].lerp(s.normals[j + 1], f);
        let nr = (nr - t * nr.dot(t)).normalize_or(s.normals[j]);
        let bv = t.cross(nr);
        let r = s.curve_r[j] + (s.curve_r[j + 1] - s.curve_r[j]) * f;
        let phi = phi0 + k as f32 * DIVERGENCE;
        let radial = nr * libm::cosf(phi) + bv * libm::sinf(phi);
        let length = (t * cos50 + radial * sin50 + Vec3::Y * 0.3).normalize_or(radial);
        let across = length.cross(Vec3::Y);
        let width = if across.length_squared() > 1e-6 { across.normalize() } else { bv };
        let normal = width.cross(length).normalize_or(Vec3::Y);
        let roll = (unit(&mut rng) - 0.5) * 0.7;
        let (cr, sr) = (libm::cosf(roll), libm::sinf(roll));
        let size = leaves.size * (0.75 + 0.5 * unit(&mut rng));
        out.push(LeafAnchor {
            base: pos + radial * (r * 0.9),
            width: width * cr + normal * sr,
            length,
            normal: normal * cr - width * sr,
            size,
        });
    }
}

/// Columns and rows of the leaf template grid.
const LEAF_COLS: usize = 3;
const LEAF_ROWS: usize = 5;
/// Vertices per leaf.
pub const LEAF_VERTICES: usize = LEAF_COLS * LEAF_ROWS;
/// Triangles per leaf.
pub const LEAF_TRIANGLES: usize = (LEAF_COLS - 1) * (LEAF_ROWS - 1) * 2;

/// The shared leaf template in leaf space (x across, y along from petiole to tip, z the
/// face normal), unit length: positions, unit normals, UVs and triangle indices.
#[allow(clippy::type_complexity)]
fn leaf_template() -> (
    [[f32; 3]; LEAF_VERTICES],
    [[f32; 3]; LEAF_VERTICES],
    [[f32; 2]; LEAF_VERTICES],
    [u32; LEAF_TRIANGLES * 3],
) {
    let mut pos = [[0.0f32; 3]; LEAF_VERTICES];
    let mut uv = [[0.0f32; 2]; LEAF_VERTICES];
    for r in 0..LEAF_ROWS {
        for c in 0..LEAF_COLS {
            let x = (c as f32 / (LEAF_COLS - 1) as f32 - 0.5) * 0.5;
            let y = r as f32 / (LEAF_ROWS - 1) as f32;
            // Folded up along the midrib, curving down towards the tip.
            let z = 0.35 * x.abs() - 0.12 * y * y;
            pos[r * LEAF_COLS + c] = [x, y, z];
            uv[r * LEAF_COLS + c] = [x * 2.0 + 0.5, 1.0 - y];
        }
    }
    let mut idx = [0u32; LEAF_TRIANGLES * 3];
    let mut k = 0;
    for r in 0..LEAF_ROWS - 1 {
        for c in 0..LEAF_COLS - 1 {
            let a = (r * LEAF_COLS + c) as u32;
            let (b, d) = (a + 1, a + LEAF_COLS as u32);
            idx[k..k + 6].copy_from_slice(&[a, b, d + 1, a, d + 1, d]);
            k += 6;
        }
    }
    let mut nrm = [Vec3::ZERO; LEAF_VERTICES];
    for t in idx.chunks(3) {
        let [a, b, c] = [0, 1, 2].map(|i| Vec3::from(pos[t[i] as usize]));
        let face = (b - a).cross(c - a);
        for &i in t {
            nrm[i as usize] += face;
        }
    }
    (pos, nrm.map(|n| n.normalize_or(Vec3::Z).to_array()), uv, idx)
}

/// Appends every leaf as a transformed copy of the template.
fn emit_leaves(mesh: &mut Mesh, anchors: &[LeafAnchor]) {
    let (pos, nrm, uv, idx) = leaf_template();
    let verts = anchors.len() * LEAF_VERTICES;
    mesh.positions.reserve(verts);
    mesh.normals.reserve(verts);
    mesh.uvs.reserve(verts);
    mesh.tangents.reserve(verts);
    mesh.indices.reserve(anchors.len() * LEAF_TRIANGLES * 3);
    for a in anchors {
        let base = mesh.positions.len() as u32;
        for k in 0..LEAF_VERTICES {
            let [x, y, z] = pos[k];
            let p = a.base + (a.width * x + a.length * y + a.normal * z) * a.size;
            let [nx, ny, nz] = nrm[k];
            let n = (a.width * nx + a.length * ny + a.normal * nz).normalize_or(a.normal);
            mesh.positions.push(p.to_array());
            mesh.normals.push(n.to_array());
            mesh.uvs.push(uv[k]);
            // u grows across the blade (width); normal × width points to the tip, up the image.
            let t = (a.width - n * a.width.dot(n)).normalize_or(a.width);
            mesh.tangents.push([t.x, t.y, t.z, 1.0]);
        }
        mesh.indices.extend(idx.iter().map(|&i| base + i));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Attachment, Branch, RadiusSettings, Source, assign_radii};
    use std::collections::HashMap;

    fn sample() -> Skeleton {
        let trunk: Vec<Vec3> =
            (0..10).map(|i| Vec3::new((i as f32 * 0.3).sin() * 0.2, i as f32 * 0.4, 0.0)).collect();
        let branch: Vec<Vec3> =
            (0..8).map(|i| Vec3::new(0.1 + i as f32 * 0.3, 1.8 + i as f32 * 0.2, i as f32 * 0.1)).collect();
        let mut s = Skeleton {
            branches: vec![
                Branch {
                    attach: Attachment { t: 0.0, point: trunk[0] },
                    points: trunk,
                    radii: vec![],
                    parent: None,
                    stroke: Some(0),
                    order: 0,
                    source: Source::Drawn,
                },
                Branch {
                    attach: Attachment { t: 0.45, point: Vec3::new(0.0, 1.8, 0.0) },
                    points: branch,
                    radii: vec![],
                    parent: Some(0),
                    stroke: Some(1),
                    order: 1,
                    source: Source::Drawn,
                },
            ],
        };
        assign_radii(&mut s, RadiusSettings::default());
        s
    }

    fn bark_triangles(m: &Mesh) -> &[u32] {
        let p = m.part(Material::Bark).unwrap();
        &m.indices[p.indices.start as usize..p.indices.end as usize]
    }

    #[test]
    fn indices_in_range_normals_unit_no_degenerates() {
        let m = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        assert!(m.triangle_count() > 100);
        assert!(m.indices.iter().all(|&i| (i as usize) < m.positions.len()));
        assert!(m.normals.iter().all(|n| (Vec3::from(*n).length() - 1.0).abs() < 1e-4));
        assert_eq!(m.tangents.len(), m.positions.len());
        for (t, n) in m.tangents.iter().zip(&m.normals) {
            let tv = Vec3::new(t[0], t[1], t[2]);
            assert!(
                (tv.length() - 1.0).abs() < 1e-4 && tv.dot(Vec3::from(*n)).abs() < 1e-3 && t[3].abs() == 1.0
            );
        }
        for t in m.indices.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(m.positions[t[k] as usize]));
            assert!((b - a).cross(c - a).length() > 1e-10, "degenerate triangle");
        }
        for part in &m.parts {
            let idx = &m.indices[part.indices.start as usize..part.indices.end as usize];
            assert!(
                idx.iter().all(|i| part.vertices.contains(i)),
                "{} indexes outside its vertices",
                part.name
            );
        }
    }

    #[test]
    fn tubes_are_closed_after_welding() {
        let m = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        let mut weld: HashMap<[u32; 3], u32> = HashMap::new();
        let ids: Vec<u32> = m
            .positions
            .iter()
            .map(|p| {
                let key = p.map(f32::to_bits);
                let next = weld.len() as u32;
                *weld.entry(key).or_insert(next)
            })
            .collect();
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in bark_triangles(&m).chunks(3) {
            for k in 0..3 {
                let (a, b) = (ids[t[k] as usize], ids[t[(k + 1) % 3] as usize]);
                *edges.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        assert!(edges.values().all(|&c| c == 2), "open edges found");
    }

    #[test]
    fn outward_winding() {
        // Each bark triangle's face normal agrees with its vertex normals.
        let m = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        for t in bark_triangles(&m).chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(m.positions[t[k] as usize]));
            let face = (b - a).cross(c - a);
            let n = Vec3::from(m.normals[t[0] as usize]);
            assert!(face.dot(n) > 0.0);
        }
    }

    #[test]
    fn frames_do_not_twist_on_straight_axis() {
        let axis: Vec<Vec3> = (0..5).map(|i| Vec3::Y * i as f32).collect();
        let tangents = vec![Vec3::Y; 5];
        let mut n = Vec::new();
        rmf_normals(&axis, &tangents, &mut n);
        assert!(n.windows(2).all(|w| w[0].distance(w[1]) < 1e-6));
    }

    #[test]
    fn catmull_rom_interpolates_and_resample_keeps_points() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::new(2.0, 1.0, 0.0), Vec3::new(2.0, 3.0, 0.0)];
        assert!(catmull_rom(p[0], p[1], p[2], p[3], 0.0).distance(p[1]) < 1e-5);
        assert!(catmull_rom(p[0], p[1], p[2], p[3], 1.0).distance(p[2]) < 1e-5);
        let (mut out, mut out_r) = (Vec::new(), Vec::new());
        resample(&p, &[4.0, 3.0, 2.0, 1.0], 1.0, &mut out, &mut out_r);
        assert!(out.len() > p.len(), "a bent polyline is subdivided");
        for q in p {
            assert!(out.iter().any(|o| o.distance(q) < 1e-6), "original point kept");
        }
        assert!(out_r.windows(2).all(|w| w[0] >= w[1]), "radii interpolate monotonically");
        // A straight polyline is left alone.
        let straight = [Vec3::ZERO, Vec3::Y, Vec3::Y * 2.0];
        resample(&straight, &[1.0; 3], 1.0, &mut out, &mut out_r);
        assert_eq!(out.len(), 3);
    }

    #[test]
    fn detail_scales_triangle_count() {
        let no_leaves = LeafSettings { enabled: false, ..LeafSettings::default() };
        let tris = |detail| {
            mesh_skeleton(&sample(), MeshSettings { detail, leaves: no_leaves, ..MeshSettings::default() })
                .unwrap()
                .triangle_count()
        };
        assert!(tris(0.5) < tris(1.0));
        assert!(tris(1.0) * 2 < tris(2.0));
    }

    #[test]
    fn leaves_are_a_separate_part_and_follow_density() {
        let with = |density| {
            let leaves = LeafSettings { density, ..LeafSettings::default() };
            mesh_skeleton(&sample(), MeshSettings { leaves, ..MeshSettings::default() }).unwrap()
        };
        let m = with(30.0);
        let leaf = m.part(Material::Leaf).expect("leaf part");
        assert_eq!(leaf.name, "leaves");
        let n = (leaf.indices.end - leaf.indices.start) as usize / 3 / LEAF_TRIANGLES;
        assert!(n > 10, "{n} leaves");
        assert_eq!((leaf.vertices.end - leaf.vertices.start) as usize, n * LEAF_VERTICES);
        let m2 = with(60.0);
        let n2 = m2.part(Material::Leaf).map_or(0, |p| (p.indices.end - p.indices.start) as usize / 48);
        assert!(n2 > n * 3 / 2, "{n2} vs {n}");
        let off = mesh_skeleton(
            &sample(),
            MeshSettings {
                leaves: LeafSettings { enabled: false, ..LeafSettings::default() },
                ..Default::default()
            },
        )
        .unwrap();
        assert!(off.part(Material::Leaf).is_none());
        // Leaf blades face the sky on average (tilt towards the light).
        let up: f32 = m.normals[leaf.vertices.start as usize..].iter().map(|n| n[1]).sum::<f32>();
        assert!(up > 0.5 * (leaf.vertices.end - leaf.vertices.start) as f32);
    }

    #[test]
    fn seed_changes_leaves_not_bark() {
        let mk = |seed| {
            let leaves = LeafSettings { seed, ..LeafSettings::default() };
            mesh_skeleton(&sample(), MeshSettings { leaves, ..MeshSettings::default() }).unwrap()
        };
        let (a, b) = (mk(1), mk(2));
        let bark = a.part(Material::Bark).unwrap().vertices.end as usize;
        assert_eq!(a.positions[..bark], b.positions[..bark]);
        assert_ne!(a.positions[bark..], b.positions[bark.min(b.positions.len())..]);
    }

    #[test]
    fn into_a_kept_mesh_equals_a_new_mesh_and_reuses_its_buffers() {
        let fresh = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        // A kept mesh that held a larger, different mesh before.
        let mut kept =
            mesh_skeleton(&sample(), MeshSettings { detail: 2.5, ..MeshSettings::default() }).unwrap();
        assert!(kept.positions.len() > fresh.positions.len());
        mesh_skeleton_into(&sample(), MeshSettings::default(), &mut kept).unwrap();
        assert_eq!(kept, fresh);
        let ptrs = |m: &Mesh| {
            (
                m.positions.as_ptr(),
                m.normals.as_ptr(),
                m.uvs.as_ptr(),
                m.tangents.as_ptr(),
                m.indices.as_ptr(),
            )
        };
        let before = ptrs(&kept);
        mesh_skeleton_into(&sample(), MeshSettings::default(), &mut kept).unwrap();
        assert_eq!(kept, fresh);
        assert_eq!(ptrs(&kept), before, "a rebuild of the same size reallocates nothing");
    }

    #[test]
    fn into_leaves_the_mesh_empty_on_error() {
        let mut kept = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        let mut bad = sample();
        bad.branches[1].points[2].x = f32::NAN;
        let err = mesh_skeleton_into(&bad, MeshSettings::default(), &mut kept).unwrap_err();
        assert_eq!(err, MeshError::NonFinite { branch: 1 });
        assert_eq!(kept, Mesh::default());
    }

    #[test]
    fn reservation_covers_the_mesh() {
        // The estimate is a bound for bark and close for leaves: no growth while meshing,
        // and less than half of the capacity unused.
        for detail in [0.5, 1.0, 2.0] {
            let m = mesh_skeleton(&sample(), MeshSettings { detail, ..MeshSettings::default() }).unwrap();
            let (len, cap) = (m.positions.len(), m.positions.capacity());
            assert!(cap >= len && cap < len * 2, "detail {detail}: {len} vertices, capacity {cap}");
        }
    }

    #[test]
    fn same_input_same_mesh() {
        let a = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        let b = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        assert_eq!(a, b);
    }
}
