//! `EXT_mesh_gpu_instancing` export of leaves: one template, per-leaf TRS accessors that
//! reproduce the merged leaves exactly, the extension declared used and required, and
//! much smaller files. Writes the instanced .glb files into `$TREESKETCH_GLB_OUT` when
//! set, so the test script runs the Khronos validator over them.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use std::path::PathBuf;

use glam::{Quat, Vec3};
use treesketch_core::export::{
    EXT_MESH_GPU_INSTANCING, ExportOptions, to_glb_with_options, to_glb_with_textures,
};
use treesketch_core::mesh::{
    LEAF_VERTICES, LeafSettings, Material, Mesh, MeshSettings, leaf_template, mesh_skeleton,
};
use treesketch_core::skeleton::{
    Attachment, Branch, RadiusSettings, Skeleton, Source, assign_radii, point_at,
};
use treesketch_core::texture::Textures;
use treesketch_core::{Document, build};

fn out(name: &str, bytes: &[u8]) {
    if let Some(dir) = std::env::var_os("TREESKETCH_GLB_OUT") {
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(name), bytes).unwrap();
    }
}

fn oak() -> Mesh {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../static/examples/oak.json");
    let doc = Document::from_json(&std::fs::read_to_string(path).unwrap()).unwrap();
    build(&doc).unwrap().mesh
}

/// A trunk with `n` childless side branches whose leaves add up to about 50 000.
fn big_tree() -> Mesh {
    let trunk: Vec<Vec3> = (0..13).map(|i| Vec3::Y * (i as f32 * 0.5)).collect();
    let mut s = Skeleton {
        branches: vec![Branch {
            attach: Attachment { t: 0.0, point: Vec3::ZERO },
            points: trunk,
            radii: vec![],
            parent: None,
            stroke: None,
            order: 0,
            source: Source::Turtle,
        }],
    };
    for i in 0..1000u32 {
        let t = 0.3 + 0.7 * (i as f32 / 1000.0);
        let a = i as f32 * 2.399_963;
        let start = point_at(&s.branches[0].points, t);
        let dir = Vec3::new(a.cos(), 0.5, a.sin()).normalize();
        let points =
            (0..5).map(|k| start + dir * (k as f32 * 0.3) + Vec3::Y * (k * k) as f32 * 0.01).collect();
        s.branches.push(Branch {
            attach: Attachment { t, point: start },
            points,
            radii: vec![],
            parent: Some(0),
            stroke: None,
            order: 1,
            source: Source::Turtle,
        });
    }
    assign_radii(&mut s, RadiusSettings::default());
    let leaves = LeafSettings { density: 64.0, ..LeafSettings::default() };
    mesh_skeleton(&s, MeshSettings { leaves, ..MeshSettings::default() }).unwrap()
}

/// Reads an accessor of `f32` elements (tightly packed) from the .glb's BIN chunk.
fn floats(json: &serde_json::Value, bin: &[u8], accessor: u64, width: usize) -> Vec<Vec<f32>> {
    let a = &json["accessors"][accessor as usize];
    let view = &json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    let offset = view["byteOffset"].as_u64().unwrap_or(0) as usize;
    let count = a["count"].as_u64().unwrap() as usize;
    (0..count)
        .map(|i| {
            (0..width)
                .map(|k| {
                    let at = offset + (i * width + k) * 4;
                    f32::from_le_bytes(bin[at..at + 4].try_into().unwrap())
                })
                .collect()
        })
        .collect()
}

/// Splits a .glb into its JSON and BIN chunks.
fn chunks(glb: &[u8]) -> (serde_json::Value, &[u8]) {
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let json: serde_json::Value =
        serde_json::from_str(std::str::from_utf8(&glb[20..20 + json_len]).unwrap()).unwrap();
    let bin_start = 20 + json_len + 8;
    (json, &glb[bin_start..])
}

fn check_instanced(mesh: &Mesh, glb: &[u8]) {
    assert_eq!(&glb[0..4], b"glTF");
    assert_eq!(u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize, glb.len());
    let (json, bin) = chunks(glb);
    assert_eq!(json["extensionsUsed"], serde_json::json!([EXT_MESH_GPU_INSTANCING]));
    assert_eq!(json["extensionsRequired"], serde_json::json!([EXT_MESH_GPU_INSTANCING]));
    let nodes = json["nodes"].as_array().unwrap();
    let leaf_node = nodes.iter().find(|n| n["name"] == "leaves").unwrap();
    let attrs = &leaf_node["extensions"][EXT_MESH_GPU_INSTANCING]["attributes"];
    // Only the leaf node is instanced.
    assert_eq!(nodes.iter().filter(|n| n.get("extensions").is_some()).count(), 1);
    let t = floats(&json, bin, attrs["TRANSLATION"].as_u64().unwrap(), 3);
    let r = floats(&json, bin, attrs["ROTATION"].as_u64().unwrap(), 4);
    let s = floats(&json, bin, attrs["SCALE"].as_u64().unwrap(), 3);
    assert_eq!(t.len(), mesh.leaf_instances.len());
    assert_eq!((r.len(), s.len()), (t.len(), t.len()));
    // The leaf mesh is the template alone.
    let gmesh = &json["meshes"][leaf_node["mesh"].as_u64().unwrap() as usize];
    let prim = &gmesh["primitives"][0];
    let pos = floats(&json, bin, prim["attributes"]["POSITION"].as_u64().unwrap(), 3);
    let tpl = leaf_template();
    assert_eq!(pos.len(), LEAF_VERTICES);
    assert!(pos.iter().zip(&tpl.positions).all(|(a, b)| a[..] == b[..]));
    // T · R · S of every instance maps the template onto the merged leaf.
    let part = mesh.part(Material::Leaf).unwrap();
    for i in 0..t.len() {
        let q = Quat::from_xyzw(r[i][0], r[i][1], r[i][2], r[i][3]);
        assert!((q.length() - 1.0).abs() < 1e-5);
        for k in 0..LEAF_VERTICES {
            let p = Vec3::from_slice(&t[i]) + q * (Vec3::from(tpl.positions[k]) * Vec3::from_slice(&s[i]));
            let merged = Vec3::from(mesh.positions[part.vertices.start as usize + i * LEAF_VERTICES + k]);
            assert!(p.distance(merged) < 1e-5, "leaf {i} vertex {k}: {p} vs {merged}");
        }
    }
}

#[test]
fn instanced_leaves_reproduce_the_merged_ones() {
    let textures = Textures::generate().unwrap();
    let mesh = oak();
    assert!(!mesh.leaf_instances.is_empty());
    let plain = to_glb_with_textures(&mesh, &textures).unwrap();
    assert_eq!(to_glb_with_options(&mesh, &textures, ExportOptions::default()).unwrap(), plain);
    let instanced = to_glb_with_options(&mesh, &textures, ExportOptions { instancing: true }).unwrap();
    check_instanced(&mesh, &instanced);
    assert_eq!(instanced, to_glb_with_options(&mesh, &textures, ExportOptions { instancing: true }).unwrap());
    // Bark is written the same way: read it back without the extension's validation.
    let doc = gltf::Gltf::from_slice_without_validation(&instanced).unwrap();
    assert_eq!(doc.meshes().count(), 2);
    out("instanced-oak.glb", &instanced);
    eprintln!(
        "oak: {} leaves, plain {} bytes, instanced {} bytes",
        mesh.leaf_instances.len(),
        plain.len(),
        instanced.len()
    );
    assert!(instanced.len() < plain.len());
}

#[test]
fn fifty_thousand_leaves_instanced_are_far_smaller() {
    let textures = Textures::generate().unwrap();
    let mesh = big_tree();
    let n = mesh.leaf_instances.len();
    assert!((45_000..=55_000).contains(&n), "{n} leaves");
    let plain = to_glb_with_textures(&mesh, &textures).unwrap();
    let instanced = to_glb_with_options(&mesh, &textures, ExportOptions { instancing: true }).unwrap();
    check_instanced(&mesh, &instanced);
    out("instanced-50k.glb", &instanced);
    eprintln!("{n} leaves: plain {} bytes, instanced {} bytes", plain.len(), instanced.len());
    // 672 bytes a merged leaf (15 vertices of position, normal, uv and 48 indices)
    // against 40 bytes an instance: the leaves alone shrink about 17 times.
    let saved = plain.len() - instanced.len();
    assert!(saved >= n * (672 - 40) - 4096, "saved only {saved} bytes");
}

#[test]
fn mismatched_instances_are_an_error() {
    let textures = Textures::generate().unwrap();
    let mut mesh = oak();
    mesh.leaf_instances.pop();
    let e = to_glb_with_options(&mesh, &textures, ExportOptions { instancing: true }).unwrap_err();
    assert!(matches!(e, treesketch_core::error::ExportError::LeafInstances { .. }), "{e}");
    // Without leaves, instancing changes nothing.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../static/examples/oak.json");
    let mut doc = Document::from_json(&std::fs::read_to_string(path).unwrap()).unwrap();
    doc.settings.leaves = false;
    let bare = build(&doc).unwrap().mesh;
    assert!(bare.leaf_instances.is_empty());
    assert_eq!(
        to_glb_with_options(&bare, &textures, ExportOptions { instancing: true }).unwrap(),
        to_glb_with_textures(&bare, &textures).unwrap()
    );
}
