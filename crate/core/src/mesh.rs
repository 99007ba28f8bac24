//! Skeleton → triangle mesh: branches as generalised cylinders.
//!
//! Each branch becomes a closed tube: rings of vertices around the axis, oriented by
//! rotation-minimising frames computed with the double-reflection method (Wang, Jüttler,
//! Zheng & Liu 2008, "Computation of rotation minimizing frames", Algorithm 1), so tubes
//! do not twist; flat caps close both ends. A child's tube starts at its attachment
//! point on the parent's axis, so its base is sunk inside the parent and no gap shows.
//! Bark UVs keep a constant texel density: `u` runs once around the ring and `v`
//! advances by arc length divided by the local circumference.
//!
//! Thin for now: the axis is the skeleton polyline itself (no spline smoothing yet),
//! and there are no leaves.

use std::f32::consts::TAU;
use std::ops::Range;

use glam::Vec3;

use crate::error::MeshError;
use crate::skeleton::Skeleton;

/// Material of a mesh part.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Material {
    /// Bark: branches and trunks.
    Bark,
}

impl Material {
    /// Name used in exported files.
    pub fn name(self) -> &'static str {
        match self {
            Material::Bark => "bark",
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
}

/// A triangle mesh as plain arrays; GPU layouts belong to the renderer.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, metres, Y up.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals.
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates.
    pub uvs: Vec<[f32; 2]>,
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

/// Meshing settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshSettings {
    /// Ring vertices on the thickest branch; thinner branches get fewer (at least 5).
    pub radial_segments: u32,
}

impl Default for MeshSettings {
    fn default() -> Self {
        Self { radial_segments: 16 }
    }
}

/// Largest vertex count a mesh may have.
pub const MAX_VERTICES: usize = 1 << 26;

/// Meshes every branch of a skeleton as a closed tube.
pub fn mesh_skeleton(skeleton: &Skeleton, settings: MeshSettings) -> Result<Mesh, MeshError> {
    let max_r =
        skeleton.branches.iter().flat_map(|b| b.radii.iter().copied()).fold(0.0f32, f32::max).max(1e-6);
    let mut mesh = Mesh::default();
    let mut axis: Vec<Vec3> = Vec::new();
    let mut radii: Vec<f32> = Vec::new();
    for (bi, b) in skeleton.branches.iter().enumerate() {
        if b.points.iter().any(|p| !p.is_finite()) || b.radii.iter().any(|r| !r.is_finite()) {
            return Err(MeshError::NonFinite { branch: bi });
        }
        axis.clear();
        radii.clear();
        let r0 = b.radii.first().copied().unwrap_or(0.01);
        if b.parent.is_some() && b.points.first().is_some_and(|p| p.distance(b.attach.point) > r0 * 0.25) {
            axis.push(b.attach.point);
            radii.push(r0);
        }
        for (k, p) in b.points.iter().enumerate() {
            let r = b.radii.get(k).copied().unwrap_or(r0);
            if axis.last().is_none_or(|l| l.distance(*p) > 1e-5) {
                axis.push(*p);
                radii.push(r.max(1e-5));
            }
        }
        if axis.len() < 2 {
            continue;
        }
        let ring = ring_segments(r0, max_r, settings.radial_segments);
        let needed = mesh.positions.len() + axis.len() * (ring + 1) + 2 * (ring + 1);
        if needed > MAX_VERTICES {
            return Err(MeshError::TooLarge { vertices: needed, limit: MAX_VERTICES });
        }
        tube(&mut mesh, &axis, &radii, ring);
    }
    let end = mesh.indices.len() as u32;
    if end > 0 {
        mesh.parts.push(MeshPart { name: "branches".to_owned(), material: Material::Bark, indices: 0..end });
    }
    Ok(mesh)
}

/// Ring vertex count for a branch of base radius `r`: proportional to `r / max_r`.
fn ring_segments(r: f32, max_r: f32, max_segments: u32) -> usize {
    let max_segments = max_segments.max(3) as f32;
    let n = (max_segments * (r / max_r).sqrt()).round();
    n.clamp(5f32.min(max_segments), max_segments) as usize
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

/// Appends one closed tube along `axis` with per-point `radii`.
fn tube(mesh: &mut Mesh, axis: &[Vec3], radii: &[f32], ring: usize) {
    let n = axis.len();
    let mut tangents = Vec::with_capacity(n);
    for i in 0..n {
        let a = axis[i.saturating_sub(1)];
        let b = axis[(i + 1).min(n - 1)];
        tangents.push((b - a).normalize_or(Vec3::Y));
    }
    let mut normals = Vec::with_capacity(n);
    rmf_normals(axis, &tangents, &mut normals);

    let base = mesh.positions.len() as u32;
    let stride = ring as u32 + 1;
    let mut v = 0.0f32;
    for i in 0..n {
        if i > 0 {
            let circ = TAU * 0.5 * (radii[i] + radii[i - 1]);
            v += axis[i].distance(axis[i - 1]) / circ.max(1e-6);
        }
        let t = tangents[i];
        let r_vec = normals[i];
        let b_vec = t.cross(r_vec);
        for j in 0..=ring {
            let a = TAU * (j % ring) as f32 / ring as f32;
            let dir = r_vec * a.cos() + b_vec * a.sin();
            mesh.positions.push((axis[i] + dir * radii[i]).to_array());
            mesh.normals.push(dir.normalize().to_array());
            mesh.uvs.push([j as f32 / ring as f32, v]);
        }
    }
    for i in 0..n as u32 - 1 {
        for j in 0..ring as u32 {
            let a = base + i * stride + j;
            let b = a + 1;
            let d = a + stride;
            let c = d + 1;
            mesh.indices.extend_from_slice(&[a, b, d, b, c, d]);
        }
    }
    // Caps: duplicate the end rings with the axis direction as normal, fan to a centre.
    for (ring_index, sign) in [(n - 1, 1.0f32), (0, -1.0f32)] {
        let normal = (tangents[ring_index] * sign).to_array();
        let centre = mesh.positions.len() as u32;
        mesh.positions.push(axis[ring_index].to_array());
        mesh.normals.push(normal);
        mesh.uvs.push([0.5, 0.5]);
        let first = mesh.positions.len() as u32;
        let src = (base + ring_index as u32 * stride) as usize;
        for j in 0..ring {
            let p = mesh.positions[src + j];
            let (t, r) = (tangents[ring_index], normals[ring_index]);
            let d = Vec3::from(p) - axis[ring_index];
            let (x, y) = (d.dot(r), d.dot(t.cross(r)));
            let rr = radii[ring_index].max(1e-6);
            mesh.positions.push(p);
            mesh.normals.push(normal);
            mesh.uvs.push([0.5 + 0.5 * x / rr, 0.5 + 0.5 * y / rr]);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Attachment, Branch, RadiusSettings, assign_radii};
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
                },
                Branch {
                    attach: Attachment { t: 0.45, point: Vec3::new(0.0, 1.8, 0.0) },
                    points: branch,
                    radii: vec![],
                    parent: Some(0),
                    stroke: Some(1),
                    order: 1,
                },
            ],
        };
        assign_radii(&mut s, RadiusSettings::default());
        s
    }

    #[test]
    fn indices_in_range_normals_unit_no_degenerates() {
        let m = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        assert!(m.triangle_count() > 100);
        assert!(m.indices.iter().all(|&i| (i as usize) < m.positions.len()));
        assert!(m.normals.iter().all(|n| (Vec3::from(*n).length() - 1.0).abs() < 1e-4));
        for t in m.indices.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(m.positions[t[k] as usize]));
            assert!((b - a).cross(c - a).length() > 1e-10, "degenerate triangle");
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
        for t in m.indices.chunks(3) {
            for k in 0..3 {
                let (a, b) = (ids[t[k] as usize], ids[t[(k + 1) % 3] as usize]);
                *edges.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        assert!(edges.values().all(|&c| c == 2), "open edges found");
    }

    #[test]
    fn outward_winding() {
        // Each side triangle's face normal agrees with its vertex normals.
        let m = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        for t in m.indices.chunks(3) {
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
    fn same_input_same_mesh() {
        let a = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        let b = mesh_skeleton(&sample(), MeshSettings::default()).unwrap();
        assert_eq!(a, b);
    }
}
