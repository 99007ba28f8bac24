//! `EXT_mesh_gpu_instancing` export of leaves: one template mesh per leaf look (the
//! look's atlas cell in its UVs), per-leaf TRS accessors that reproduce the merged leaves
//! of that look exactly, the extension declared used and required, and much smaller
//! files; alone and together with `KHR_mesh_quantization` (normalized 16-bit rotations,
//! quantized bark). Writes the instanced .glb files into `$TREESKETCH_GLB_OUT` when set,
//! so the test script runs the Khronos validator over them.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use std::path::PathBuf;

use glam::{Quat, Vec3};
use treesketch_core::export::{
    EXT_MESH_GPU_INSTANCING, ExportOptions, to_glb_with_options, to_glb_with_textures,
};
use treesketch_core::mesh::{
    LEAF_TRIANGLES, LEAF_VARIANTS, LEAF_VERTICES, LeafSettings, Material, Mesh, MeshSettings, leaf_template,
    mesh_skeleton,
};
use treesketch_core::skeleton::{
    Attachment, Branch, RadiusSettings, Skeleton, Source, assign_radii, point_at,
};
use treesketch_core::texture::{Textures, leaf_atlas_uv};
use treesketch_core::{Document, build};

const INSTANCED: ExportOptions = ExportOptions { instancing: true, quantize: false };
const BOTH: ExportOptions = ExportOptions { instancing: true, quantize: true };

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

/// Reads a `VEC4` rotation accessor: `FLOAT`, or normalized `SHORT` (`max(c / 32767, -1)`).
fn rotations(json: &serde_json::Value, bin: &[u8], accessor: u64) -> Vec<Vec<f32>> {
    let a = &json["accessors"][accessor as usize];
    match a["componentType"].as_u64().unwrap() {
        5126 => floats(json, bin, accessor, 4),
        5122 => {
            assert_eq!(a["normalized"], true);
            let view = &json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
            let offset = view["byteOffset"].as_u64().unwrap_or(0) as usize;
            let count = a["count"].as_u64().unwrap() as usize;
            (0..count)
                .map(|i| {
                    (0..4)
                        .map(|k| {
                            let at = offset + (i * 4 + k) * 2;
                            let c = i16::from_le_bytes(bin[at..at + 2].try_into().unwrap());
                            (c as f32 / 32767.0).max(-1.0)
                        })
                        .collect()
                })
                .collect()
        }
        other => panic!("ROTATION component type {other}"),
    }
}

/// Splits a .glb into its JSON and BIN chunks.
fn chunks(glb: &[u8]) -> (serde_json::Value, &[u8]) {
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let json: serde_json::Value =
        serde_json::from_str(std::str::from_utf8(&glb[20..20 + json_len]).unwrap()).unwrap();
    let bin_start = 20 + json_len + 8;
    (json, &glb[bin_start..])
}

/// The leaf looks `mesh`'s leaves wear, ascending.
fn variants(mesh: &Mesh) -> Vec<u32> {
    let mut v: Vec<u32> = mesh.leaf_instances.iter().map(|l| l.variant).collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// Checks an instanced export, `quantized` or not, against the merged leaves of `mesh`.
fn check_instanced(mesh: &Mesh, glb: &[u8], quantized: bool) {
    assert_eq!(&glb[0..4], b"glTF");
    assert_eq!(u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize, glb.len());
    let (json, bin) = chunks(glb);
    let required = json["extensionsRequired"].as_array().unwrap();
    assert_eq!(json["extensionsUsed"].as_array().unwrap(), required);
    assert!(required.iter().any(|e| e == EXT_MESH_GPU_INSTANCING));
    assert_eq!(required.iter().any(|e| e == "KHR_mesh_quantization"), quantized);
    let nodes = json["nodes"].as_array().unwrap();
    // A "leaves" group, no mesh and no transform, with one instanced child per look.
    let group = nodes.iter().find(|n| n["name"] == "leaves").unwrap();
    for key in ["mesh", "translation", "rotation", "scale", "matrix", "extensions"] {
        assert!(group.get(key).is_none(), "the leaves group has {key}");
    }
    let looks = variants(mesh);
    assert!(looks.len() > 1 && looks.iter().all(|&v| v < LEAF_VARIANTS), "looks {looks:?}");
    let children: Vec<&serde_json::Value> =
        group["children"].as_array().unwrap().iter().map(|c| &nodes[c.as_u64().unwrap() as usize]).collect();
    let names: Vec<String> = children.iter().map(|c| c["name"].as_str().unwrap().to_owned()).collect();
    assert_eq!(names, looks.iter().map(|v| format!("leaves_{v}")).collect::<Vec<_>>());
    // Only the look nodes are instanced.
    assert_eq!(nodes.iter().filter(|n| n.get("extensions").is_some()).count(), children.len());
    let part = mesh.part(Material::Leaf).unwrap();
    let tpl = leaf_template();
    let (unit_tol, rel_tol) = if quantized { (1e-4, 1e-4) } else { (1e-5, 0.0) };
    let mut worst = 0.0f32;
    let mut seen = 0;
    let mut meshes = std::collections::BTreeSet::new();
    for (node, &v) in children.iter().zip(&looks) {
        let attrs = &node["extensions"][EXT_MESH_GPU_INSTANCING]["attributes"];
        let t = floats(&json, bin, attrs["TRANSLATION"].as_u64().unwrap(), 3);
        let r = rotations(&json, bin, attrs["ROTATION"].as_u64().unwrap());
        let s = floats(&json, bin, attrs["SCALE"].as_u64().unwrap(), 3);
        // The leaves of look v, in the merged part's order.
        let leaves: Vec<usize> =
            (0..mesh.leaf_instances.len()).filter(|&i| mesh.leaf_instances[i].variant == v).collect();
        assert_eq!(t.len(), leaves.len(), "look {v}");
        assert_eq!((r.len(), s.len()), (t.len(), t.len()));
        seen += t.len();
        // The look's mesh is the template alone, its UVs in the look's atlas cell.
        assert!(meshes.insert(node["mesh"].as_u64().unwrap()), "look {v} shares a mesh");
        let gmesh = &json["meshes"][node["mesh"].as_u64().unwrap() as usize];
        let prim = &gmesh["primitives"][0];
        let pos = floats(&json, bin, prim["attributes"]["POSITION"].as_u64().unwrap(), 3);
        assert_eq!(pos.len(), LEAF_VERTICES);
        assert!(pos.iter().zip(&tpl.positions).all(|(a, b)| a[..] == b[..]));
        let uv = floats(&json, bin, prim["attributes"]["TEXCOORD_0"].as_u64().unwrap(), 2);
        assert_eq!(uv.len(), LEAF_VERTICES);
        assert!(uv.iter().zip(&tpl.uvs).all(|(a, b)| a[..] == leaf_atlas_uv(v, *b)[..]), "look {v} UVs");
        // The node has no transform of its own (the instances' apply inside it).
        assert!(node.get("translation").is_none() && node.get("scale").is_none());
        // T · R · S of every instance maps the template onto the merged leaf: exactly
        // with float rotations; with 16-bit ones (each component within 1/65534) within
        // 1e-4 of the leaf's size. The merged leaf samples the same cell.
        for (j, &i) in leaves.iter().enumerate() {
            let q = Quat::from_xyzw(r[j][0], r[j][1], r[j][2], r[j][3]);
            assert!(
                (q.length() - 1.0).abs() < unit_tol,
                "rotation {j} of look {v} has length {}",
                q.length()
            );
            for (k, uv) in uv.iter().enumerate() {
                let at = part.vertices.start as usize + i * LEAF_VERTICES + k;
                let p =
                    Vec3::from_slice(&t[j]) + q * (Vec3::from(tpl.positions[k]) * Vec3::from_slice(&s[j]));
                let merged = Vec3::from(mesh.positions[at]);
                let tol = 1e-5 + rel_tol * s[j][0];
                worst = worst.max(p.distance(merged) / s[j][0]);
                assert!(p.distance(merged) < tol, "leaf {i} (look {v}) vertex {k}: {p} vs {merged}");
                assert_eq!(uv[..], mesh.uvs[at][..], "leaf {i} vertex {k} UV");
            }
        }
    }
    assert_eq!(seen, mesh.leaf_instances.len(), "every leaf instanced once");
    eprintln!("worst instanced vertex error: {worst:e} of the leaf's size");
    // The other parts: quantized (16-bit positions on a grid the node undoes) or float.
    for node in nodes.iter().filter(|n| n.get("mesh").is_some() && n.get("extensions").is_none()) {
        let gmesh = &json["meshes"][node["mesh"].as_u64().unwrap() as usize];
        let position =
            &json["accessors"][gmesh["primitives"][0]["attributes"]["POSITION"].as_u64().unwrap() as usize];
        let ty = position["componentType"].as_u64().unwrap();
        assert_eq!(ty, if quantized { 5123 } else { 5126 }, "{} positions", node["name"]);
        assert_eq!(node.get("scale").is_some(), quantized);
    }
}

#[test]
fn instanced_leaves_reproduce_the_merged_ones() {
    let textures = Textures::generate(treesketch_core::document::Species::Broadleaf).unwrap();
    let mesh = oak();
    assert!(!mesh.leaf_instances.is_empty());
    let plain = to_glb_with_textures(&mesh, &textures).unwrap();
    assert_eq!(to_glb_with_options(&mesh, &textures, ExportOptions::default()).unwrap(), plain);
    let instanced = to_glb_with_options(&mesh, &textures, INSTANCED).unwrap();
    check_instanced(&mesh, &instanced, false);
    assert_eq!(instanced, to_glb_with_options(&mesh, &textures, INSTANCED).unwrap());
    // Bark is written the same way: read it back without the extension's validation.
    let doc = gltf::Gltf::from_slice_without_validation(&instanced).unwrap();
    assert_eq!(doc.meshes().count(), 1 + variants(&mesh).len());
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
    let textures = Textures::generate(treesketch_core::document::Species::Broadleaf).unwrap();
    let mesh = big_tree();
    let n = mesh.leaf_instances.len();
    assert!((45_000..=55_000).contains(&n), "{n} leaves");
    let plain = to_glb_with_textures(&mesh, &textures).unwrap();
    let instanced = to_glb_with_options(&mesh, &textures, INSTANCED).unwrap();
    check_instanced(&mesh, &instanced, false);
    out("instanced-50k.glb", &instanced);
    eprintln!("{n} leaves: plain {} bytes, instanced {} bytes", plain.len(), instanced.len());
    // A merged leaf is its vertices' position, normal and uv (32 bytes each) and its
    // indices, against 40 bytes an instance. Fixed costs: the template and the first
    // look's mesh, node and accessors within 4 KiB, each further look (its UVs, mesh, node
    // and instance accessors) within 2.5 KiB.
    let merged = LEAF_VERTICES * 32 + LEAF_TRIANGLES * 3 * 4;
    let looks = variants(&mesh).len();
    assert_eq!(looks, LEAF_VARIANTS as usize);
    let saved = plain.len() - instanced.len();
    let fixed = 4096 + 2560 * (looks - 1);
    assert!(
        saved >= n * (merged - 40) - fixed,
        "saved only {saved} bytes, {} short",
        n * (merged - 40) - saved
    );
}

#[test]
fn instanced_and_quantized_together_are_the_smallest() {
    let textures = Textures::generate(treesketch_core::document::Species::Broadleaf).unwrap();
    for (name, mesh) in [("oak", oak()), ("50k", big_tree())] {
        let instanced = to_glb_with_options(&mesh, &textures, INSTANCED).unwrap();
        let quantized =
            to_glb_with_options(&mesh, &textures, ExportOptions { instancing: false, quantize: true })
                .unwrap();
        assert!(quantized == treesketch_core::export::to_glb_quantized(&mesh, &textures).unwrap());
        let both = to_glb_with_options(&mesh, &textures, BOTH).unwrap();
        check_instanced(&mesh, &both, true);
        assert!(both == to_glb_with_options(&mesh, &textures, BOTH).unwrap(), "not deterministic");
        out(&format!("instanced-quantized-{name}.glb"), &both);
        eprintln!(
            "{name}: instanced {} bytes, quantized {} bytes, both {} bytes",
            instanced.len(),
            quantized.len(),
            both.len()
        );
        assert!(both.len() < instanced.len() && both.len() < quantized.len());
    }
}

#[test]
fn mismatched_instances_are_an_error() {
    let textures = Textures::generate(treesketch_core::document::Species::Broadleaf).unwrap();
    let mut mesh = oak();
    mesh.leaf_instances.pop();
    for options in [INSTANCED, BOTH] {
        let e = to_glb_with_options(&mesh, &textures, options).unwrap_err();
        assert!(matches!(e, treesketch_core::error::ExportError::LeafInstances { .. }), "{e}");
    }
    // Without leaves, instancing changes nothing.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../static/examples/oak.json");
    let mut doc = Document::from_json(&std::fs::read_to_string(path).unwrap()).unwrap();
    doc.settings.leaves = false;
    let bare = build(&doc).unwrap().mesh;
    assert!(bare.leaf_instances.is_empty());
    assert_eq!(
        to_glb_with_options(&bare, &textures, INSTANCED).unwrap(),
        to_glb_with_textures(&bare, &textures).unwrap()
    );
}
