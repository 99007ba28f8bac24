//! `EXT_mesh_gpu_instancing`: the leaves as instances of one template (see the module
//! docs of [`crate::export`]).

use super::*;

/// The per-leaf transforms of the instanced leaves of one look, one entry per element of
/// [`Mesh::leaf_instances`] with that variant, in their order (see [`leaf_trs`]).
pub(super) struct Instances {
    /// The leaf look ([`LeafPlacement::variant`]).
    pub(super) variant: u32,
    /// The template's texture coordinates in the look's atlas cell.
    pub(super) uvs: [[f32; 2]; LEAF_VERTICES],
    pub(super) translations: Vec<[f32; 3]>,
    pub(super) rotations: Vec<[f32; 4]>,
    pub(super) scales: Vec<[f32; 3]>,
    /// The rotations as normalized `SHORT`s (`c = round(q · 32767)`), for the quantized
    /// export.
    pub(super) rotations16: Option<Encoded>,
}

impl Instances {
    /// The instances of `mesh`'s leaves, one entry per look that any leaf wears in
    /// ascending order; empty when `instancing` is off or the mesh describes none; an
    /// error when they do not account for the leaf part's vertices.
    pub(super) fn of(
        mesh: &Mesh,
        template: &LeafTemplate,
        instancing: bool,
        short_rotations: bool,
    ) -> Result<Vec<Self>, ExportError> {
        if !instancing || mesh.leaf_instances.is_empty() {
            return Ok(Vec::new());
        }
        let leaf_vertices = mesh.part(Material::Leaf).map_or(0, |p| p.vertices.len());
        if leaf_vertices != mesh.leaf_instances.len() * LEAF_VERTICES {
            return Err(ExportError::LeafInstances {
                instances: mesh.leaf_instances.len(),
                vertices: leaf_vertices,
            });
        }
        let mut by_variant: BTreeMap<u32, Instances> = BTreeMap::new();
        for leaf in &mesh.leaf_instances {
            let variant = leaf.variant % LEAF_VARIANTS;
            let out = by_variant.entry(variant).or_insert_with(|| Instances {
                variant,
                uvs: template.uvs.map(|uv| leaf_atlas_uv(variant, uv)),
                translations: Vec::new(),
                rotations: Vec::new(),
                scales: Vec::new(),
                rotations16: None,
            });
            let (t, r, s) = leaf_trs(leaf);
            out.translations.push(t);
            out.rotations.push(r);
            out.scales.push(s);
        }
        let mut out: Vec<Instances> = by_variant.into_values().collect();
        if short_rotations {
            for inst in &mut out {
                let q16 = inst
                    .rotations
                    .iter()
                    .map(|q| q.map(|c| (c * 32767.0).round().clamp(-32767.0, 32767.0) as i16));
                inst.rotations16 = Some(encode(q16, 0));
            }
        }
        Ok(out)
    }
}

/// Translation, rotation (unit quaternion `xyzw`) and uniform scale that map the leaf
/// template onto a placed leaf: the rotation's columns are `width`, `direction` and
/// `normal` (Shepperd's method for the quaternion of a rotation matrix).
pub fn leaf_trs(leaf: &LeafPlacement) -> ([f32; 3], [f32; 4], [f32; 3]) {
    let (c0, c1, c2) = (leaf.width(), leaf.direction, leaf.normal);
    let (m00, m10, m20) = (c0.x, c0.y, c0.z);
    let (m01, m11, m21) = (c1.x, c1.y, c1.z);
    let (m02, m12, m22) = (c2.x, c2.y, c2.z);
    let trace = m00 + m11 + m22;
    let q = if trace > 0.0 {
        let s = (trace + 1.0).sqrt() * 2.0;
        [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s]
    } else if m00 > m11 && m00 > m22 {
        let s = (1.0 + m00 - m11 - m22).max(1e-12).sqrt() * 2.0;
        [0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s]
    } else if m11 > m22 {
        let s = (1.0 + m11 - m00 - m22).max(1e-12).sqrt() * 2.0;
        [(m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s]
    } else {
        let s = (1.0 + m22 - m00 - m11).max(1e-12).sqrt() * 2.0;
        [(m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s]
    };
    let len = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt().max(1e-12);
    let q = q.map(|c| c / len);
    (leaf.base.to_array(), q, [leaf.size; 3])
}
