//! `treesketch trace --auto` as a user meets it: a scanned tree (here a synthetic scan of
//! the core's sample tree, written as text and as binary PLY) becomes a .glb; bad scans
//! get one clear line and a non-zero exit, never a panic.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use std::path::PathBuf;
use std::process::{Command, Output};

use treesketch_core::scan::read::{write_las, write_ply_binary};
use treesketch_core::scan::synth::{ScanSettings, sample_tree, scan_skeleton};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_treesketch"))
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("treesketch-trace-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Where exported files go: `TREESKETCH_GLB_OUT` (the test script validates everything
/// there with the Khronos validator) or the scratch directory.
fn out_dir() -> PathBuf {
    let d = std::env::var_os("TREESKETCH_GLB_OUT").map(PathBuf::from).unwrap_or_else(dir);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The sample tree scanned from three positions, in the world's axes (Y up).
fn scan_points() -> Vec<[f32; 3]> {
    let tree = sample_tree();
    scan_skeleton(&tree, &ScanSettings::around(&tree, 3, 10.0, 0.015, 5))
        .iter()
        .map(|p| p.to_array())
        .collect()
}

fn assert_clean_failure(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {stderr}");
    assert_eq!(out.status.code(), Some(1), "exit code for bad input: {stderr}");
    assert!(stderr.starts_with("treesketch: "), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(needle), "expected {needle:?} in {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_scanned_tree_traces_into_a_glb_from_text_ply_and_las() {
    let pts = scan_points();
    // As text and as LAS, georeferenced with the scanner's z up (world y is the file's
    // z; world z is −y).
    let surveyed: Vec<[f64; 3]> = pts
        .iter()
        .map(|p| [f64::from(p[0]) + 512_000.0, -f64::from(p[2]) + 6_543_000.0, f64::from(p[1]) + 50.0])
        .collect();
    let mut text = String::from("X Y Z intensity\n");
    for p in &surveyed {
        text.push_str(&format!("{} {} {} 17\n", p[0], p[1], p[2]));
    }
    let xyz = dir().join("tree.xyz");
    std::fs::write(&xyz, text).unwrap();
    let ply = dir().join("tree.ply");
    std::fs::write(&ply, write_ply_binary(&pts)).unwrap();
    let las = dir().join("tree.las");
    std::fs::write(&las, write_las(&surveyed).unwrap()).unwrap();
    let mut heights = Vec::new();
    for (scan, up) in [(&xyz, "z"), (&ply, "y"), (&las, "z")] {
        let glb = out_dir().join(format!("trace-{}.glb", scan.extension().unwrap().to_string_lossy()));
        let out = bin().arg("trace").arg(scan).args(["--auto", "--up", up, "-o"]).arg(&glb).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(stats["points"].as_u64().unwrap() as usize, pts.len(), "{stats}");
        assert!(stats["branches"].as_u64().unwrap() >= 10, "{stats}");
        assert!(stats["triangles"].as_u64().unwrap() > 1000, "{stats}");
        let r = stats["trunk_radius_m"].as_f64().unwrap();
        let truth = f64::from(sample_tree().branches[0].radii[3]);
        assert!((r - truth).abs() < 0.25 * truth, "trunk radius {r} against {truth}: {stats}");
        for stage in ["read", "trace", "mesh", "export", "total"] {
            assert!(stats["ms"][stage].is_number(), "{stage} in {stats}");
        }
        heights.push(stats["height_m"].as_f64().unwrap());
        let bytes = std::fs::read(&glb).unwrap();
        let (doc, _, _) = gltf::import_slice(&bytes).unwrap();
        let materials: Vec<_> = doc.materials().filter_map(|m| m.name().map(str::to_owned)).collect();
        assert!(materials.iter().any(|m| m == "bark"), "{materials:?}");
    }
    // The same tree whichever file and axis it came in.
    assert!((heights[0] - heights[1]).abs() < 0.05, "{heights:?}");
    assert!((heights[0] - heights[2]).abs() < 0.05, "{heights:?}");
    assert!((5.0..7.0).contains(&heights[0]), "{heights:?}");
}

#[test]
fn bad_scans_are_one_line_errors() {
    let d = dir();
    let write = |name: &str, bytes: &[u8]| {
        let p = d.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let run = |p: &PathBuf, extra: &[&str]| {
        bin().arg("trace").arg(p).arg("--auto").args(extra).arg("-o").arg(d.join("bad.glb")).output().unwrap()
    };
    assert_clean_failure(&run(&write("empty.xyz", b""), &[]), "the scan holds no points");
    assert_clean_failure(
        &run(&write("nan.xyz", b"0 0 0\n1 nan 2\n"), &[]),
        "point 1: a coordinate is not a finite number",
    );
    assert_clean_failure(
        &run(&write("junk.xyz", &[0x89, 0x50, 0x4e, 0x47, 0, 0xff, 10, 1, 2]), &[]),
        "line 1: not text",
    );
    let mut ply = write_ply_binary(&[[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 2.0, 0.0]]);
    ply.truncate(ply.len() - 5);
    assert_clean_failure(&run(&write("cut.ply", &ply), &[]), "truncated");
    let mut laz = write_las(&[[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).unwrap();
    laz[104] |= 0x80;
    assert_clean_failure(&run(&write("tree.laz", &laz), &[]), "compressed (LAZ): decompress it");
    let las = write_las(&[[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).unwrap();
    assert_clean_failure(&run(&write("cut.las", &las[..las.len() - 3]), &[]), "truncated");
    assert_clean_failure(&run(&d.join("missing.xyz"), &[]), "cannot read");
    assert_clean_failure(&run(&write("far.xyz", b"0 0 0\n0 0 9000\n"), &[]), "over the 1000 m");
    assert_clean_failure(&run(&write("dot.xyz", b"1 1 1\n1 1 1.001\n"), &[]), "no tree found");
    // Over the budget: 1 MB allows 6,553 points.
    let many: String = (0..7000).map(|i| format!("0 0 {}\n", i as f32 * 0.001)).collect();
    assert_clean_failure(
        &run(&write("many.xyz", many.as_bytes()), &["--max-memory", "1"]),
        "over this build's budget",
    );
    // A scan given directly has no strokes: --auto is asked for.
    let out = bin().arg("trace").arg(d.join("empty.xyz")).arg("-o").arg(d.join("x.glb")).output().unwrap();
    assert_clean_failure(&out, "is traced with --auto");
    let out = bin().args(["trace", "--auto", "x.xyz", "--up", "x", "-o", "y.glb"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A trace document over the sample tree's scan: strokes over the trunk (front view) and
/// the five limbs (each seen from its side), as `scan.json` next to `scan.ply`.
fn trace_document(dir: &std::path::Path) -> PathBuf {
    use treesketch_core::{Camera, Document, Stroke, Tool};
    let pts = scan_points();
    std::fs::write(dir.join("scan.ply"), write_ply_binary(&pts)).unwrap();
    // The strokes are drawn over the scan as the trace places it (its box centred).
    let raw: Vec<[f64; 3]> = pts.iter().map(|p| p.map(f64::from)).collect();
    let o = treesketch_core::scan::place(&raw, treesketch_core::scan::Up::Y).unwrap().offset;
    let mut tree = sample_tree();
    let mut shift = tree.branches[0].points[0];
    (shift.x, shift.y, shift.z) = (o[0] as f32, o[1] as f32, o[2] as f32);
    for b in &mut tree.branches {
        for p in &mut b.points {
            *p -= shift;
        }
    }
    let front = Camera { distance: 13.0, target: [0.0, 3.2, 0.0], ..Camera::default() };
    let strokes = tree
        .branches
        .iter()
        .filter(|b| b.order <= 1)
        .map(|b| {
            let dir = *b.points.last().unwrap() - b.points[0];
            let side = |yaw: f32| Camera { yaw, ..front }.forward().dot(dir).abs();
            let yaw = if b.order == 0 {
                0.0
            } else {
                (0..72).map(|k| k as f32 * 5.0).min_by(|&a, &b| side(a).total_cmp(&side(b))).unwrap()
            };
            let camera = Camera { yaw, ..front };
            let points = b.points.iter().step_by(2).map(|&p| camera.project(p).unwrap().to_array()).collect();
            Stroke { points, tool: Tool::Trace, camera: Some(camera), ..Stroke::default() }
        })
        .collect();
    let doc = Document {
        scan: Some(serde_json::from_str(r#"{"path": "scan.ply", "up": "y"}"#).unwrap()),
        strokes,
        ..Document::default()
    };
    let path = dir.join("scan.json");
    std::fs::write(&path, serde_json::to_string(&doc).unwrap()).unwrap();
    path
}

#[test]
fn a_trace_document_traces_its_strokes_over_its_scan() {
    let d = dir().join("doc");
    std::fs::create_dir_all(&d).unwrap();
    let doc = trace_document(&d);
    let glb = out_dir().join("trace-strokes.glb");
    let out = bin().arg("trace").arg(&doc).arg("-o").arg(&glb).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(stats["trace_strokes"], 6, "{stats}");
    // The strokes' six, and the side branches filled in from the automatic trace.
    let filled = stats["filled_branches"].as_u64().unwrap();
    assert!((8..=14).contains(&filled), "{stats}");
    assert_eq!(stats["traced_branches"].as_u64().unwrap(), 6 + filled, "{stats}");
    assert_eq!(stats["skipped_strokes"].as_array().unwrap().len(), 0, "{stats}");
    assert!(stats["twigs"].as_u64().unwrap() > 50, "{stats}");
    let truth = sample_tree();
    let r = stats["trunk_radius_m"].as_f64().unwrap();
    let true_r = f64::from(truth.branches[0].radii[3]);
    assert!((r - true_r).abs() < 0.25 * true_r, "trunk radius {r} against {true_r}");
    let true_h = f64::from(truth.bounds().map(|(lo, hi)| hi.y - lo.y).unwrap());
    // The finished tree's twigs may reach a little above the traced crown.
    let h = stats["height_m"].as_f64().unwrap();
    assert!(h > 0.95 * true_h && h < 1.1 * true_h, "height {h} against {true_h}");
    gltf::import_slice(std::fs::read(&glb).unwrap()).unwrap();

    // `skeleton` gives the tree `trace` meshed: its branches, traced and twigs, with radii
    // and the trace's figures.
    let out = bin().arg("skeleton").arg(&doc).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let skeleton: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let branches = skeleton["branches"].as_array().unwrap();
    assert_eq!(branches.len() as u64, stats["branches"].as_u64().unwrap());
    let traced = branches.iter().filter(|b| b["source"] == "traced").count() as u64;
    assert_eq!(traced, stats["traced_branches"].as_u64().unwrap());
    assert!(branches.iter().all(|b| b["source"] == "traced" || b["source"] == "twig"));
    assert!(
        branches
            .iter()
            .all(|b| b["radii"].as_array().unwrap().len() == b["points"].as_array().unwrap().len())
    );
    assert_eq!(skeleton["trace"]["trace_strokes"], 6);
    assert_eq!(skeleton["trace"]["trunk_radius_m"], stats["trunk_radius_m"]);
    // `lift` and `build` lift drawn strokes only: they say where a trace document's tree
    // comes from.
    for cmd in [&["lift"][..], &["build", "-o", "never.glb"]] {
        let out = bin().args(cmd).arg(&doc).output().unwrap();
        assert_clean_failure(&out, "the document traces a scan: `treesketch trace` builds it");
    }

    // The same document with --auto and its strokes: the strokes win; without the fill,
    // their branches alone.
    let out = bin()
        .arg("trace")
        .arg(&doc)
        .args(["--auto", "--no-twigs", "--no-fill", "-o"])
        .arg(d.join("x.glb"))
        .output()
        .unwrap();
    let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(stats["branches"], 6, "{stats}");
}

#[test]
fn trace_documents_that_cannot_be_traced_say_why() {
    let d = dir().join("bad-docs");
    std::fs::create_dir_all(&d).unwrap();
    let write = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let run = |p: &PathBuf| bin().arg("trace").arg(p).arg("-o").arg(d.join("bad.glb")).output().unwrap();
    let stroke = r#"{"tool": "trace", "points": [[400, 500], [400, 100]]}"#;
    assert_clean_failure(
        &run(&write("noscan.json", &format!(r#"{{"strokes": [{stroke}]}}"#))),
        "names no scan",
    );
    for path in ["../outside.ply", "/etc/passwd", "a/../../b.ply", ""] {
        let doc = format!(r#"{{"scan": {{"path": "{path}"}}, "strokes": [{stroke}]}}"#);
        assert_clean_failure(&run(&write("escape.json", &doc)), "escapes the document's folder");
    }
    let doc = r#"{"scan": {"path": "none.ply"}, "strokes": [{"points": [[1, 2], [3, 4]]}]}"#;
    assert_clean_failure(&run(&write("nostrokes.json", doc)), "no trace strokes");
    let doc = format!(r#"{{"scan": {{"path": "missing.ply"}}, "strokes": [{stroke}]}}"#);
    assert_clean_failure(&run(&write("missing.json", &doc)), "cannot read");
    std::fs::write(d.join("far.xyz"), "0 0 0\n0 0.01 0\n0 0.02 0\n").unwrap();
    let doc = format!(r#"{{"scan": {{"path": "far.xyz"}}, "strokes": [{stroke}]}}"#);
    assert_clean_failure(&run(&write("nothing-under.json", &doc)), "no trace stroke found scanned points");
    let doc = r#"{"scan": {"path": "x.ply", "up": "sideways"}, "strokes": []}"#;
    assert_clean_failure(&run(&write("badup.json", doc)), "malformed document");
    let out = bin()
        .arg("trace")
        .arg(write("up.json", &format!(r#"{{"scan": {{"path": "far.xyz"}}, "strokes": [{stroke}]}}"#)))
        .args(["--up", "y", "-o", "x.glb"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn huge_and_many_trace_strokes_are_quick_or_refused() {
    let d = dir().join("hostile-docs");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("scan.ply"), write_ply_binary(&scan_points())).unwrap();
    let run = |name: &str, doc: String| {
        let p = d.join(name);
        std::fs::write(&p, doc).unwrap();
        let t = std::time::Instant::now();
        let out =
            bin().arg("trace").arg(&p).args(["--no-twigs", "-o"]).arg(d.join("out.glb")).output().unwrap();
        (out, t.elapsed())
    };
    // 200 strokes, each from the canvas to a billion pixels away: 10,000 stations each.
    let stroke = r#"{"tool": "trace", "points": [[400, 550], [400, 300], [1e9, -1e9]]}"#;
    let strokes = vec![stroke; 200].join(",");
    let (out, took) =
        run("huge.json", format!(r#"{{"scan": {{"path": "scan.ply", "up": "y"}}, "strokes": [{strokes}]}}"#));
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("panicked"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(took.as_secs_f32() < 20.0, "{took:?}");
    // More trace strokes than a trace joins.
    let strokes = vec![stroke; 600].join(",");
    let (out, _) =
        run("many.json", format!(r#"{{"scan": {{"path": "scan.ply", "up": "y"}}, "strokes": [{strokes}]}}"#));
    assert_clean_failure(&out, "600 trace strokes, over the 512");
}
