//! Mesh → glTF 2.0 binary (.glb), written with `gltf-json` (DESIGN §7).
//!
//! Layout: one buffer (the GLB BIN chunk). Each mesh part gets its own tightly packed,
//! 4-byte aligned buffer views (positions, normals, UVs, indices rebased to the part's
//! first vertex) and accessors with `min`/`max`, one glTF mesh and one node named after
//! the part ("branches", "leaves"), children of a root node "tree"; Y up, metres.
//! Materials are PBR metallic-roughness: "bark" (base colour and normal map, REPEAT
//! sampler) and "leaf" (RGBA base colour, `alphaMode` MASK with cutoff 0.5,
//! double-sided, CLAMP_TO_EDGE sampler). The textures ([`Textures`]) are PNGs stored in
//! buffer views (`mimeType` image/png); only the materials and images a part uses are
//! written. The GLB container (header, JSON chunk padded with spaces, BIN chunk padded
//! with zeros) is written by hand as glTF 2.0 §4.4 lays it out.
//!
//! Output is a pure function of the mesh (and the textures): the same mesh gives the
//! same bytes.
//!
//! With [`ExportOptions::instancing`] the leaves are written with
//! `EXT_mesh_gpu_instancing` (Khronos vendor extension): the "leaves" node's mesh is the
//! one shared [`leaf_template`] (15 vertices) and the node carries `TRANSLATION`,
//! `ROTATION` (unit quaternions) and `SCALE` accessors, one element per leaf of
//! [`Mesh::leaf_instances`], so that `T · R · S` maps the template onto exactly the
//! merged leaf of the plain export. The extension defines no fallback (without it a
//! viewer would draw the template once, a one-metre leaf at the origin), so, as the
//! extension's specification recommends, it is listed in `extensionsRequired` as well
//! as `extensionsUsed`: a viewer without it refuses the file rather than showing a
//! wrong tree. The fallback is the plain export (the default), which every viewer
//! reads. Not done: `KHR_mesh_quantization`.

use std::collections::BTreeMap;

use gltf_json as json;
use json::validation::Checked::Valid;
use json::validation::USize64;

use crate::error::ExportError;
use crate::mesh::{LEAF_VERTICES, LeafPlacement, Material, Mesh, MeshPart, leaf_template};
use crate::texture::Textures;

/// The `asset.generator` string.
pub const GENERATOR: &str = concat!("treesketch ", env!("CARGO_PKG_VERSION"));

/// Name of the GPU instancing extension.
pub const EXT_MESH_GPU_INSTANCING: &str = "EXT_mesh_gpu_instancing";

/// How [`to_glb_with_options`] writes a mesh.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExportOptions {
    /// Write the leaves as one template mesh drawn once per leaf through
    /// `EXT_mesh_gpu_instancing` (then a required extension) instead of one merged
    /// buffer. Needs [`Mesh::leaf_instances`] to describe the leaf part.
    pub instancing: bool,
}

/// Writes a mesh as a .glb file's bytes, generating the textures.
pub fn to_glb(mesh: &Mesh) -> Result<Vec<u8>, ExportError> {
    to_glb_with_textures(mesh, &Textures::generate()?)
}

/// A part's positions, normals, UVs, indices and the vertex its indices count from.
type PartData<'a> = (&'a [[f32; 3]], &'a [[f32; 3]], &'a [[f32; 2]], &'a [u32], u32);

/// Data for one buffer view, copied into the BIN chunk once the layout is known.
enum Chunk<'a> {
    F2(&'a [[f32; 2]]),
    F3(&'a [[f32; 3]]),
    F4(&'a [[f32; 4]]),
    /// Indices with the part's first vertex subtracted.
    Indices(&'a [u32], u32),
    Bytes(&'a [u8]),
}

impl Chunk<'_> {
    fn byte_len(&self) -> usize {
        match self {
            Chunk::F2(v) => v.len() * 8,
            Chunk::F3(v) => v.len() * 12,
            Chunk::F4(v) => v.len() * 16,
            Chunk::Indices(v, _) => v.len() * 4,
            Chunk::Bytes(v) => v.len(),
        }
    }

    /// Writes the little-endian bytes into `out` (exactly `byte_len` long).
    fn write(&self, out: &mut [u8]) {
        fn floats<const N: usize>(v: &[[f32; N]], out: &mut [u8]) {
            for (dst, p) in out.chunks_exact_mut(N * 4).zip(v) {
                for (d, c) in dst.chunks_exact_mut(4).zip(p) {
                    d.copy_from_slice(&c.to_le_bytes());
                }
            }
        }
        match self {
            Chunk::F2(v) => floats(v, out),
            Chunk::F3(v) => floats(v, out),
            Chunk::F4(v) => floats(v, out),
            Chunk::Indices(v, base) => {
                for (d, &i) in out.chunks_exact_mut(4).zip(v.iter()) {
                    d.copy_from_slice(&i.wrapping_sub(*base).to_le_bytes());
                }
            }
            Chunk::Bytes(v) => out.copy_from_slice(v),
        }
    }
}

/// Builder state: the JSON root and the layout of the binary chunk. Data is only
/// referenced here and copied once, into the final .glb buffer (no intermediate BIN).
struct Writer<'a> {
    root: json::Root,
    len: usize,
    chunks: Vec<(usize, Chunk<'a>)>,
    buffer: json::Index<json::Buffer>,
}

impl<'a> Writer<'a> {
    fn view(
        &mut self,
        data: Chunk<'a>,
        target: Option<json::buffer::Target>,
        name: &str,
    ) -> json::Index<json::buffer::View> {
        self.len = self.len.next_multiple_of(4);
        let offset = self.len;
        let len = data.byte_len();
        self.len += len;
        self.chunks.push((offset, data));
        self.root.push(json::buffer::View {
            buffer: self.buffer,
            byte_length: USize64::from(len),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: Some(name.to_owned()),
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn accessor(
        &mut self,
        view: json::Index<json::buffer::View>,
        count: usize,
        ty: json::accessor::Type,
        ct: json::accessor::ComponentType,
        min: Vec<f64>,
        max: Vec<f64>,
        name: &str,
    ) -> json::Index<json::Accessor> {
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(ct)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(ty),
            min: Some(json::Value::from(min)),
            max: Some(json::Value::from(max)),
            name: Some(name.to_owned()),
            normalized: false,
            sparse: None,
        })
    }

    /// A float accessor of per-instance data (no buffer view target: not vertex data).
    fn instance_attribute(
        &mut self,
        data: Chunk<'a>,
        count: usize,
        ty: json::accessor::Type,
        name: &str,
    ) -> json::Index<json::Accessor> {
        let (min, max) = match &data {
            Chunk::F3(v) => min_max(v),
            Chunk::F4(v) => min_max(v),
            Chunk::F2(v) => min_max(v),
            Chunk::Indices(..) | Chunk::Bytes(_) => (Vec::new(), Vec::new()),
        };
        let view = self.view(data, None, name);
        self.accessor(view, count, ty, json::accessor::ComponentType::F32, min, max, name)
    }

    fn image(&mut self, png: &'a [u8], name: &str) -> json::Index<json::Image> {
        let view = self.view(Chunk::Bytes(png), None, name);
        self.root.push(json::Image {
            buffer_view: Some(view),
            mime_type: Some(json::image::MimeType("image/png".to_owned())),
            name: Some(name.to_owned()),
            uri: None,
            extensions: None,
            extras: Default::default(),
        })
    }

    fn texture(
        &mut self,
        png: &'a [u8],
        name: &str,
        wrap: json::texture::WrappingMode,
    ) -> json::texture::Info {
        let source = self.image(png, name);
        let sampler = self.root.push(json::texture::Sampler {
            mag_filter: Some(Valid(json::texture::MagFilter::Linear)),
            min_filter: Some(Valid(json::texture::MinFilter::LinearMipmapLinear)),
            name: Some(name.to_owned()),
            wrap_s: Valid(wrap),
            wrap_t: Valid(wrap),
            extensions: None,
            extras: Default::default(),
        });
        let index = self.root.push(json::Texture {
            name: Some(name.to_owned()),
            sampler: Some(sampler),
            source,
            extensions: None,
            extras: Default::default(),
        });
        json::texture::Info { index, tex_coord: 0, extensions: None, extras: Default::default() }
    }

    /// The PBR material for a mesh part, with its textures.
    fn material(&mut self, m: Material, textures: &'a Textures) -> json::Index<json::Material> {
        use json::texture::WrappingMode::{ClampToEdge, Repeat};
        let material = match m {
            Material::Bark => {
                let color = self.texture(&textures.bark_color, "bark_color", Repeat);
                let normal = self.texture(&textures.bark_normal, "bark_normal", Repeat);
                json::Material {
                    name: Some(m.name().to_owned()),
                    pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                        base_color_texture: Some(color),
                        metallic_factor: json::material::StrengthFactor(0.0),
                        roughness_factor: json::material::StrengthFactor(0.92),
                        ..Default::default()
                    },
                    normal_texture: Some(json::material::NormalTexture {
                        index: normal.index,
                        scale: 1.0,
                        tex_coord: 0,
                        extensions: None,
                        extras: Default::default(),
                    }),
                    ..Default::default()
                }
            }
            Material::Leaf => {
                let color = self.texture(&textures.leaf_color, "leaf_color", ClampToEdge);
                json::Material {
                    name: Some(m.name().to_owned()),
                    alpha_mode: Valid(json::material::AlphaMode::Mask),
                    alpha_cutoff: Some(json::material::AlphaCutoff(0.5)),
                    double_sided: true,
                    pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                        base_color_texture: Some(color),
                        metallic_factor: json::material::StrengthFactor(0.0),
                        roughness_factor: json::material::StrengthFactor(0.6),
                        ..Default::default()
                    },
                    ..Default::default()
                }
            }
        };
        self.root.push(material)
    }
}

/// Writes a mesh as a .glb file's bytes with textures generated beforehand (so repeated
/// exports can share one [`Textures::generate`]).
pub fn to_glb_with_textures(mesh: &Mesh, textures: &Textures) -> Result<Vec<u8>, ExportError> {
    to_glb_with_options(mesh, textures, ExportOptions::default())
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

/// Writes a mesh as a .glb file's bytes with the given options (see the module docs for
/// the instanced layout).
pub fn to_glb_with_options(
    mesh: &Mesh,
    textures: &Textures,
    options: ExportOptions,
) -> Result<Vec<u8>, ExportError> {
    if mesh.indices.is_empty() || mesh.positions.is_empty() {
        return Err(ExportError::EmptyMesh);
    }
    let vertex_count = mesh.positions.len();
    if mesh.normals.len() != vertex_count || mesh.uvs.len() != vertex_count {
        return Err(ExportError::AttributeLengths {
            positions: vertex_count,
            normals: mesh.normals.len(),
            uvs: mesh.uvs.len(),
        });
    }
    let bytes_needed = vertex_count * (12 + 12 + 8 + 16)
        + mesh.indices.len() * 4
        + textures.bark_color.len()
        + textures.bark_normal.len()
        + textures.leaf_color.len()
        + 64 * (mesh.parts.len() + 4);
    if bytes_needed > (u32::MAX as usize) / 2 {
        return Err(ExportError::TooLarge { bytes: bytes_needed });
    }
    let whole;
    let parts: &[MeshPart] = if mesh.parts.is_empty() {
        whole = [MeshPart {
            name: "branches".to_owned(),
            material: Material::Bark,
            indices: 0..mesh.indices.len() as u32,
            vertices: 0..vertex_count as u32,
        }];
        &whole
    } else {
        &mesh.parts
    };

    // Per-leaf transforms and the template, when leaves are instanced.
    let instanced = options.instancing && !mesh.leaf_instances.is_empty();
    let template = leaf_template();
    let (mut translations, mut rotations, mut scales) = (Vec::new(), Vec::new(), Vec::new());
    if instanced {
        let leaf_vertices = mesh.part(Material::Leaf).map_or(0, |p| p.vertices.len());
        if leaf_vertices != mesh.leaf_instances.len() * LEAF_VERTICES {
            return Err(ExportError::LeafInstances {
                instances: mesh.leaf_instances.len(),
                vertices: leaf_vertices,
            });
        }
        translations.reserve(mesh.leaf_instances.len());
        rotations.reserve(mesh.leaf_instances.len());
        scales.reserve(mesh.leaf_instances.len());
        for leaf in &mesh.leaf_instances {
            let (t, r, s) = leaf_trs(leaf);
            translations.push(t);
            rotations.push(r);
            scales.push(s);
        }
    }
    let mut instancing_node = None;

    let mut root = json::Root {
        asset: json::Asset {
            generator: Some(GENERATOR.to_owned()),
            version: "2.0".to_owned(),
            copyright: None,
            extensions: None,
            extras: Default::default(),
            min_version: None,
        },
        ..Default::default()
    };
    let buffer = root.push(json::Buffer {
        byte_length: USize64(0),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let mut w = Writer { root, len: 0, chunks: Vec::with_capacity(parts.len() * 5 + 3), buffer };

    let mut materials: BTreeMap<Material, json::Index<json::Material>> = BTreeMap::new();
    let mut nodes = Vec::with_capacity(parts.len());

    use json::accessor::{ComponentType as C, Type as T};
    use json::buffer::Target::{ArrayBuffer, ElementArrayBuffer};
    for part in parts {
        let (v0, v1) = (part.vertices.start as usize, part.vertices.end as usize);
        let (i0, i1) = (part.indices.start as usize, part.indices.end as usize);
        if v1 > vertex_count || v0 >= v1 || i1 > mesh.indices.len() || i0 >= i1 {
            continue;
        }
        let name = &part.name;
        let instance_part = instanced && part.material == Material::Leaf;
        let (positions, normals, uvs, indices, index_base): PartData<'_> = if instance_part {
            (&template.positions, &template.normals, &template.uvs, &template.indices, 0)
        } else {
            (
                &mesh.positions[v0..v1],
                &mesh.normals[v0..v1],
                &mesh.uvs[v0..v1],
                &mesh.indices[i0..i1],
                part.vertices.start,
            )
        };
        let count = positions.len();
        let (pmin, pmax) = min_max(positions);
        let (nmin, nmax) = min_max(normals);
        let (umin, umax) = min_max(uvs);
        let view = w.view(Chunk::F3(positions), Some(ArrayBuffer), &format!("{name}_positions"));
        let a_pos = w.accessor(view, count, T::Vec3, C::F32, pmin, pmax, &format!("{name}_POSITION"));
        let view = w.view(Chunk::F3(normals), Some(ArrayBuffer), &format!("{name}_normals"));
        let a_nrm = w.accessor(view, count, T::Vec3, C::F32, nmin, nmax, &format!("{name}_NORMAL"));
        let view = w.view(Chunk::F2(uvs), Some(ArrayBuffer), &format!("{name}_uvs"));
        let a_uv = w.accessor(view, count, T::Vec2, C::F32, umin, umax, &format!("{name}_TEXCOORD_0"));
        // Tangents only where the material has a normal map (bark).
        let a_tan = if part.material == Material::Bark && mesh.tangents.len() == vertex_count {
            let tangents = &mesh.tangents[v0..v1];
            let (tmin, tmax) = min_max(tangents);
            let view = w.view(Chunk::F4(tangents), Some(ArrayBuffer), &format!("{name}_tangents"));
            Some(w.accessor(view, count, T::Vec4, C::F32, tmin, tmax, &format!("{name}_TANGENT")))
        } else {
            None
        };
        let (mut imin, mut imax) = (u32::MAX, 0u32);
        for &i in indices {
            let local = i.wrapping_sub(index_base);
            imin = imin.min(local);
            imax = imax.max(local);
        }
        if imax as usize >= count {
            let index = imax.wrapping_add(index_base);
            return Err(ExportError::IndexOutsidePart { part: name.clone(), index });
        }
        let view =
            w.view(Chunk::Indices(indices, index_base), Some(ElementArrayBuffer), &format!("{name}_indices"));
        let a_idx = w.accessor(
            view,
            indices.len(),
            T::Scalar,
            C::U32,
            vec![imin as f64],
            vec![imax as f64],
            &format!("{name}_indices"),
        );
        let material = match materials.get(&part.material) {
            Some(m) => *m,
            None => {
                let m = w.material(part.material, textures);
                materials.insert(part.material, m);
                m
            }
        };
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), a_pos);
        attributes.insert(Valid(json::mesh::Semantic::Normals), a_nrm);
        attributes.insert(Valid(json::mesh::Semantic::TexCoords(0)), a_uv);
        if let Some(a_tan) = a_tan {
            attributes.insert(Valid(json::mesh::Semantic::Tangents), a_tan);
        }
        let gmesh = w.root.push(json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: Some(name.clone()),
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: None,
                extras: Default::default(),
                indices: Some(a_idx),
                material: Some(material),
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
        });
        let node =
            w.root.push(json::Node { mesh: Some(gmesh), name: Some(name.clone()), ..Default::default() });
        if instance_part {
            let n = translations.len();
            let a_t =
                w.instance_attribute(Chunk::F3(&translations), n, T::Vec3, &format!("{name}_TRANSLATION"));
            let a_r = w.instance_attribute(Chunk::F4(&rotations), n, T::Vec4, &format!("{name}_ROTATION"));
            let a_s = w.instance_attribute(Chunk::F3(&scales), n, T::Vec3, &format!("{name}_SCALE"));
            instancing_node = Some((node.value(), [a_t.value(), a_r.value(), a_s.value()]));
        }
        nodes.push(node);
    }
    if nodes.is_empty() {
        return Err(ExportError::EmptyMesh);
    }
    w.len = w.len.next_multiple_of(4);
    let tree = w.root.push(json::Node {
        children: Some(nodes),
        name: Some("tree".to_owned()),
        ..Default::default()
    });
    let scene = w.root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("treesketch".to_owned()),
        nodes: vec![tree],
    });
    w.root.scene = Some(scene);
    w.root.buffers[0].byte_length = USize64::from(w.len);

    let text = match instancing_node {
        None => json::serialize::to_string(&w.root).map_err(|e| ExportError::Json(e.to_string()))?,
        Some((node, [t, r, s])) => {
            w.root.extensions_used.push(EXT_MESH_GPU_INSTANCING.to_owned());
            w.root.extensions_required.push(EXT_MESH_GPU_INSTANCING.to_owned());
            let mut value = serde_json::to_value(&w.root).map_err(|e| ExportError::Json(e.to_string()))?;
            let slot = value
                .get_mut("nodes")
                .and_then(|n| n.get_mut(node))
                .and_then(|n| n.as_object_mut())
                .ok_or_else(|| ExportError::Json("instanced node missing".to_owned()))?;
            slot.insert(
                "extensions".to_owned(),
                serde_json::json!({ EXT_MESH_GPU_INSTANCING: {
                    "attributes": { "TRANSLATION": t, "ROTATION": r, "SCALE": s }
                }}),
            );
            serde_json::to_string(&value).map_err(|e| ExportError::Json(e.to_string()))?
        }
    };
    Ok(glb_container(text.into_bytes(), w.len, &w.chunks))
}

/// GLB container: 12-byte header, JSON chunk, BIN chunk (glTF 2.0 §4.4), written into
/// one buffer of the exact final size; `bin_len` is a multiple of 4.
fn glb_container(mut json_bytes: Vec<u8>, bin_len: usize, chunks: &[(usize, Chunk<'_>)]) -> Vec<u8> {
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin_len;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(bin_len as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    let bin_start = out.len();
    out.resize(total, 0);
    for (offset, chunk) in chunks {
        let start = bin_start + offset;
        chunk.write(&mut out[start..start + chunk.byte_len()]);
    }
    out
}

fn min_max<const N: usize>(v: &[[f32; N]]) -> (Vec<f64>, Vec<f64>) {
    let mut lo = [f32::INFINITY; N];
    let mut hi = [f32::NEG_INFINITY; N];
    for p in v {
        for k in 0..N {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo.iter().map(|&x| x as f64).collect(), hi.iter().map(|&x| x as f64).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Document, build};

    fn sample_glb() -> (Mesh, Vec<u8>) {
        let doc = Document::from_json(
            r#"{"strokes":[{"points":[[400,540],[405,400],[398,200]]},{"points":[[401,380],[520,270],[580,240]]}]}"#,
        )
        .unwrap();
        let built = build(&doc).unwrap();
        let glb = to_glb(&built.mesh).unwrap();
        (built.mesh, glb)
    }

    #[test]
    fn reads_back_with_gltf_crate() {
        let (mesh, glb) = sample_glb();
        let (doc, buffers, images) = gltf::import_slice(&glb).unwrap();
        let root = doc.default_scene().unwrap().nodes().next().unwrap();
        assert_eq!(root.name(), Some("tree"));
        let children: Vec<_> = root.children().map(|n| n.name().unwrap().to_owned()).collect();
        assert_eq!(children, ["branches", "leaves"]);
        for (node, part) in root.children().zip(&mesh.parts) {
            let gmesh = node.mesh().unwrap();
            assert_eq!(gmesh.name(), Some(part.name.as_str()));
            let prim = gmesh.primitives().next().unwrap();
            let reader = prim.reader(|b| Some(&buffers[b.index()]));
            let (v0, v1) = (part.vertices.start as usize, part.vertices.end as usize);
            let pos: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
            assert_eq!(pos, mesh.positions[v0..v1]);
            let uv: Vec<[f32; 2]> = reader.read_tex_coords(0).unwrap().into_f32().collect();
            assert_eq!(uv, mesh.uvs[v0..v1]);
            let tangents = reader.read_tangents().map(|t| t.collect::<Vec<_>>());
            assert_eq!(tangents.is_some(), part.material == Material::Bark);
            let idx: Vec<u32> =
                reader.read_indices().unwrap().into_u32().map(|i| i + part.vertices.start).collect();
            assert_eq!(idx, mesh.indices[part.indices.start as usize..part.indices.end as usize]);
            let m = prim.material();
            assert_eq!(m.name(), Some(part.material.name()));
            let pbr = m.pbr_metallic_roughness();
            let tex = pbr.base_color_texture().expect("base colour texture").texture();
            let img = &images[tex.source().index()];
            match part.material {
                Material::Bark => {
                    assert_eq!(m.alpha_mode(), gltf::material::AlphaMode::Opaque);
                    assert!(!m.double_sided());
                    assert!(m.normal_texture().is_some());
                    assert_eq!(tex.sampler().wrap_s(), gltf::texture::WrappingMode::Repeat);
                    assert_eq!(img.format, gltf::image::Format::R8G8B8);
                    assert_eq!(
                        (img.width, img.height),
                        (crate::texture::BARK_SIZE, crate::texture::BARK_SIZE)
                    );
                }
                Material::Leaf => {
                    assert_eq!(m.alpha_mode(), gltf::material::AlphaMode::Mask);
                    assert_eq!(m.alpha_cutoff(), Some(0.5));
                    assert!(m.double_sided());
                    assert_eq!(img.format, gltf::image::Format::R8G8B8A8);
                    assert!(
                        img.pixels.chunks(4).any(|p| p[3] == 0) && img.pixels.chunks(4).any(|p| p[3] == 255)
                    );
                }
            }
            match tex.source().source() {
                gltf::image::Source::View { mime_type, .. } => assert_eq!(mime_type, "image/png"),
                gltf::image::Source::Uri { .. } => panic!("image must be embedded"),
            }
        }
        assert_eq!(doc.materials().count(), 2);
        assert_eq!(doc.images().count(), 3);
    }

    #[test]
    fn header_and_alignment() {
        let (_, glb) = sample_glb();
        assert_eq!(&glb[0..4], b"glTF");
        assert_eq!(u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize, glb.len());
        assert_eq!(glb.len() % 4, 0);
        let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
        assert_eq!(json_len % 4, 0);
        let text = std::str::from_utf8(&glb[20..20 + json_len]).unwrap();
        let v: serde_json::Value = serde_json::from_str(text.trim_end()).unwrap();
        for view in v["bufferViews"].as_array().unwrap() {
            assert_eq!(view["byteOffset"].as_u64().unwrap() % 4, 0);
        }
        for a in v["accessors"].as_array().unwrap() {
            assert!(a["min"].is_array() && a["max"].is_array());
        }
    }

    #[test]
    fn bark_only_mesh_writes_no_leaf_material() {
        let (mut mesh, _) = sample_glb();
        let bark = mesh.parts[0].clone();
        mesh.parts.truncate(1);
        mesh.positions.truncate(bark.vertices.end as usize);
        mesh.normals.truncate(bark.vertices.end as usize);
        mesh.uvs.truncate(bark.vertices.end as usize);
        mesh.tangents.truncate(bark.vertices.end as usize);
        mesh.indices.truncate(bark.indices.end as usize);
        let (doc, _, _) = gltf::import_slice(to_glb(&mesh).unwrap()).unwrap();
        assert_eq!(doc.materials().count(), 1);
        assert_eq!(doc.images().count(), 2);
    }

    #[test]
    fn byte_identical_for_same_input() {
        assert_eq!(sample_glb().1, sample_glb().1);
    }

    #[test]
    fn empty_mesh_is_an_error() {
        assert_eq!(to_glb(&Mesh::default()).unwrap_err(), ExportError::EmptyMesh);
    }
}
