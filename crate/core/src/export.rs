//! Mesh → glTF 2.0 binary (.glb), written with `gltf-json`.
//!
//! Layout: one buffer (the GLB BIN chunk) holding, per attribute, a tightly packed
//! block (positions, normals, UVs, then indices), each 4-byte aligned; one accessor per
//! block with `min`/`max`; one mesh whose primitives are the mesh parts, each with its
//! PBR metallic-roughness material ("bark"); one node "tree"; Y up, metres. The GLB
//! container (header, JSON chunk padded with spaces, BIN chunk padded with zeros) is
//! written here by hand as the glTF 2.0 specification §4.4 lays it out.
//!
//! Output is a pure function of the mesh: the same mesh gives the same bytes.

use std::collections::BTreeMap;

use gltf_json as json;
use json::validation::Checked::Valid;
use json::validation::USize64;

use crate::error::ExportError;
use crate::mesh::{Material, Mesh};

/// The `asset.generator` string.
pub const GENERATOR: &str = concat!("treesketch ", env!("CARGO_PKG_VERSION"));

/// Writes a mesh as a .glb file's bytes.
pub fn to_glb(mesh: &Mesh) -> Result<Vec<u8>, ExportError> {
    if mesh.indices.is_empty() || mesh.positions.is_empty() {
        return Err(ExportError::EmptyMesh);
    }
    let vertex_count = mesh.positions.len();
    let bytes_needed = vertex_count * (12 + 12 + 8) + mesh.indices.len() * 4 + 64;
    if bytes_needed > (u32::MAX as usize) / 2 {
        return Err(ExportError::TooLarge { bytes: bytes_needed });
    }

    let mut bin: Vec<u8> = Vec::with_capacity(bytes_needed);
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

    let view =
        |root: &mut json::Root, bin: &mut Vec<u8>, data: &[u8], target: json::buffer::Target, name: &str| {
            while !bin.len().is_multiple_of(4) {
                bin.push(0);
            }
            let offset = bin.len();
            bin.extend_from_slice(data);
            root.push(json::buffer::View {
                buffer,
                byte_length: USize64::from(data.len()),
                byte_offset: Some(USize64::from(offset)),
                byte_stride: None,
                name: Some(name.to_owned()),
                target: Some(Valid(target)),
                extensions: None,
                extras: Default::default(),
            })
        };

    let positions = flatten3(&mesh.positions);
    let normals = flatten3(&mesh.normals);
    let uvs: Vec<u8> = mesh.uvs.iter().flat_map(|v| v.iter().flat_map(|c| c.to_le_bytes())).collect();
    let indices: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();

    let (pmin, pmax) = min_max3(&mesh.positions);
    let (nmin, nmax) = min_max3(&mesh.normals);
    let (uvmin, uvmax) = min_max2(&mesh.uvs);

    let v_pos = view(&mut root, &mut bin, &positions, json::buffer::Target::ArrayBuffer, "positions");
    let v_nrm = view(&mut root, &mut bin, &normals, json::buffer::Target::ArrayBuffer, "normals");
    let v_uv = view(&mut root, &mut bin, &uvs, json::buffer::Target::ArrayBuffer, "uvs");
    let v_idx = view(&mut root, &mut bin, &indices, json::buffer::Target::ElementArrayBuffer, "indices");
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }

    let accessor = |view: json::Index<json::buffer::View>,
                    offset: usize,
                    count: usize,
                    ty: json::accessor::Type,
                    ct: json::accessor::ComponentType,
                    min: Vec<f64>,
                    max: Vec<f64>,
                    name: &str| json::Accessor {
        buffer_view: Some(view),
        byte_offset: Some(USize64::from(offset)),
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
    };
    use json::accessor::{ComponentType as C, Type as T};
    let a_pos = root.push(accessor(v_pos, 0, vertex_count, T::Vec3, C::F32, pmin, pmax, "POSITION"));
    let a_nrm = root.push(accessor(v_nrm, 0, vertex_count, T::Vec3, C::F32, nmin, nmax, "NORMAL"));
    let a_uv = root.push(accessor(v_uv, 0, vertex_count, T::Vec2, C::F32, uvmin, uvmax, "TEXCOORD_0"));

    let mut materials: BTreeMap<&'static str, json::Index<json::Material>> = BTreeMap::new();
    let mut primitives = Vec::with_capacity(mesh.parts.len());
    for part in &mesh.parts {
        let range = part.indices.start as usize..part.indices.end as usize;
        let slice = &mesh.indices[range.clone()];
        let (imin, imax) = slice.iter().fold((u32::MAX, 0u32), |(lo, hi), &i| (lo.min(i), hi.max(i)));
        let a_idx = root.push(accessor(
            v_idx,
            range.start * 4,
            slice.len(),
            T::Scalar,
            C::U32,
            vec![imin as f64],
            vec![imax as f64],
            &format!("{}_indices", part.name),
        ));
        let name = part.material.name();
        let material = match materials.get(name) {
            Some(m) => *m,
            None => {
                let m = root.push(material(part.material));
                materials.insert(name, m);
                m
            }
        };
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), a_pos);
        attributes.insert(Valid(json::mesh::Semantic::Normals), a_nrm);
        attributes.insert(Valid(json::mesh::Semantic::TexCoords(0)), a_uv);
        primitives.push(json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: Default::default(),
            indices: Some(a_idx),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        });
    }
    let gmesh = root.push(json::Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some("tree".to_owned()),
        primitives,
        weights: None,
    });
    let node =
        root.push(json::Node { mesh: Some(gmesh), name: Some("tree".to_owned()), ..Default::default() });
    let scene = root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("treesketch".to_owned()),
        nodes: vec![node],
    });
    root.scene = Some(scene);
    root.buffers[0].byte_length = USize64::from(bin.len());

    let text = json::serialize::to_string(&root).map_err(|e| ExportError::Json(e.to_string()))?;
    Ok(glb_container(text.into_bytes(), bin))
}

/// The PBR material for a mesh part.
fn material(m: Material) -> json::Material {
    let (color, roughness) = match m {
        Material::Bark => ([0.33, 0.22, 0.14, 1.0], 0.92),
    };
    json::Material {
        name: Some(m.name().to_owned()),
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor(color),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(roughness),
            ..Default::default()
        },
        ..Default::default()
    }
}

/// GLB container: 12-byte header, JSON chunk, BIN chunk (glTF 2.0 §4.4).
fn glb_container(mut json_bytes: Vec<u8>, mut bin: Vec<u8>) -> Vec<u8> {
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

fn flatten3(v: &[[f32; 3]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(v.len() * 12);
    for p in v {
        for c in p {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    out
}

fn min_max3(v: &[[f32; 3]]) -> (Vec<f64>, Vec<f64>) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in v {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo.iter().map(|&x| x as f64).collect(), hi.iter().map(|&x| x as f64).collect())
}

fn min_max2(v: &[[f32; 2]]) -> (Vec<f64>, Vec<f64>) {
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    for p in v {
        for k in 0..2 {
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
        let (doc, buffers, _images) = gltf::import_slice(&glb).unwrap();
        let gmesh = doc.meshes().next().unwrap();
        let prim = gmesh.primitives().next().unwrap();
        assert_eq!(prim.material().name(), Some("bark"));
        let reader = prim.reader(|b| Some(&buffers[b.index()]));
        let pos: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
        assert_eq!(pos, mesh.positions);
        let idx: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
        assert_eq!(idx, mesh.indices);
        assert_eq!(doc.nodes().next().unwrap().name(), Some("tree"));
    }

    #[test]
    fn header_and_alignment() {
        let (_, glb) = sample_glb();
        assert_eq!(&glb[0..4], b"glTF");
        assert_eq!(u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize, glb.len());
        assert_eq!(glb.len() % 4, 0);
        let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
        assert_eq!(json_len % 4, 0);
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
