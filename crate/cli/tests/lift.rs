//! `treesketch lift` and `treesketch skeleton` as other tools meet them: the printed
//! points, projected with the printed `view_proj` and `viewport`, land on the document's
//! strokes; bad input gets one line on stderr and exit 1.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::{Value, json};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_treesketch"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("treesketch-cli-lift-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn examples() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(repo().join("static/examples"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    v.sort();
    assert!(v.len() >= 3);
    v
}

/// Projects a world point with a column-major world→clip matrix to canvas pixels.
fn project(m: &[f64], vp: [f64; 2], p: [f64; 3]) -> [f64; 2] {
    let row = |r: usize| m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r];
    let (x, y, w) = (row(0), row(1), row(3));
    assert!(w > 0.0, "point behind the camera");
    [(x / w + 1.0) / 2.0 * vp[0], (1.0 - y / w) / 2.0 * vp[1]]
}

fn distance_to_polyline(p: [f64; 2], line: &[Value]) -> f64 {
    let pts: Vec<[f64; 2]> = line.iter().map(|q| [q[0].as_f64().unwrap(), q[1].as_f64().unwrap()]).collect();
    let mut best = f64::INFINITY;
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let ab = [b[0] - a[0], b[1] - a[1]];
        let l2 = ab[0] * ab[0] + ab[1] * ab[1];
        let u = if l2 > 0.0 {
            (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = [a[0] + ab[0] * u, a[1] + ab[1] * u];
        best = best.min(((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt());
    }
    best
}

fn run_ok(cmd: &str, path: &Path) -> Value {
    let out = bin().arg(cmd).arg(path).output().unwrap();
    assert!(out.status.success(), "{cmd} {}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Checks the schema and that every branch projects onto its stroke; returns the worst
/// distance in pixels.
fn check_projects_onto_strokes(doc: &Value, printed: &Value, with_radii: bool) -> f64 {
    let strokes = doc["strokes"].as_array().unwrap();
    let branches = printed["branches"].as_array().unwrap();
    assert!(!branches.is_empty());
    let mut worst: f64 = 0.0;
    for (i, b) in branches.iter().enumerate() {
        assert_eq!(b["id"].as_u64().unwrap() as usize, i);
        if let Some(p) = b["parent"].as_u64() {
            assert!((p as usize) < i, "parents first");
        } else {
            assert!(b["parent"].is_null());
        }
        let m: Vec<f64> = b["view_proj"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(m.len(), 16);
        let vp = b["viewport"].as_array().unwrap();
        let vp = [vp[0].as_f64().unwrap(), vp[1].as_f64().unwrap()];
        let points = b["points"].as_array().unwrap();
        assert!(points.len() >= 2);
        if with_radii {
            let r = b["radii"].as_array().unwrap();
            assert_eq!(r.len(), points.len());
            assert!(r.iter().all(|x| x.as_f64().unwrap() > 0.0));
        }
        let stroke = &strokes[b["stroke"].as_u64().unwrap() as usize]["points"];
        for p in points {
            let p = [p[0].as_f64().unwrap(), p[1].as_f64().unwrap(), p[2].as_f64().unwrap()];
            let q = project(&m, vp, p);
            worst = worst.max(distance_to_polyline(q, stroke.as_array().unwrap()));
        }
    }
    worst
}

#[test]
fn lifted_examples_project_onto_their_strokes() {
    for path in examples() {
        let doc: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let printed = run_ok("lift", &path);
        let worst = check_projects_onto_strokes(&doc, &printed, false);
        assert!(worst < 2.0, "{}: {worst} px", path.display());
        let m = &printed["metrics"];
        for key in [
            "max_reprojection_px",
            "mean_reprojection_px",
            "spread_m",
            "spread_flat_m",
            "near_collisions",
            "near_collision_m",
            "hull_violations",
            "hull_max_excess_m",
            "tree_height_m",
        ] {
            assert!(m[key].is_number(), "{key} in {m}");
        }
        assert!(m["max_reprojection_px"].as_f64().unwrap() < 0.01, "{m}");
        assert_eq!(m["hull_violations"].as_u64(), Some(0), "{}: {m}", path.display());
        // every usable stroke became a branch exactly once
        let mut strokes: Vec<u64> =
            printed["branches"].as_array().unwrap().iter().map(|b| b["stroke"].as_u64().unwrap()).collect();
        strokes.dedup();
        assert_eq!(strokes.len(), doc["strokes"].as_array().unwrap().len());
    }
}

#[test]
fn skeleton_has_radii_and_the_same_points() {
    for path in examples() {
        let doc: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let lifted = run_ok("lift", &path);
        let skel = run_ok("skeleton", &path);
        let a = lifted["branches"].as_array().unwrap();
        // The skeleton lists the drawn branches first, as lifted, then what grew on them.
        let drawn: Vec<Value> =
            skel["branches"].as_array().unwrap().iter().filter(|b| b["source"] == "drawn").cloned().collect();
        let b = &drawn;
        let worst = check_projects_onto_strokes(&doc, &json!({ "branches": drawn }), true);
        assert!(worst < 2.0, "{}: {worst} px", path.display());
        assert_eq!(a.len(), b.len());
        assert_eq!(skel["branches"].as_array().unwrap()[..b.len()], b[..], "drawn branches come first");
        for (x, y) in a.iter().zip(b) {
            assert_eq!(x["points"], y["points"]);
            assert_eq!(x["parent"], y["parent"]);
            assert_eq!(x["view_proj"], y["view_proj"]);
        }
    }
}

/// Radius of a printed branch at arc-length parameter `t`.
fn radius_at(b: &Value, t: f64) -> f64 {
    let p: Vec<[f64; 3]> = b["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| [q[0].as_f64().unwrap(), q[1].as_f64().unwrap(), q[2].as_f64().unwrap()])
        .collect();
    let r: Vec<f64> = b["radii"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let d = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let total: f64 = p.windows(2).map(|w| d(w[0], w[1])).sum();
    let target = t * total;
    let mut acc = 0.0;
    for i in 0..p.len() - 1 {
        let s = d(p[i], p[i + 1]);
        if acc + s >= target {
            let f = if s > 0.0 { (target - acc) / s } else { 0.0 };
            return r[i] + (r[i + 1] - r[i]) * f;
        }
        acc += s;
    }
    *r.last().unwrap()
}

#[test]
fn skeleton_lists_grown_branches_with_radii() {
    let doc = r#"{"strokes":[
        {"points":[[400,560],[401,420],[399,250],[400,140]]},
        {"points":[[400,450],[470,400],[570,330]]},
        {"points":[[400,330],[470,280],[550,230]]},
        {"points":[[451,414],[446,380],[440,350]]},
        {"tool":"lsystem","lsystem":"ternary","points":[[640,560],[642,450],[638,330]]}],
      "operations":[{"op":"multiply","example":1}]}"#;
    let path = scratch("grown.json", doc);
    let skel = run_ok("skeleton", &path);
    let b = skel["branches"].as_array().unwrap();
    let grown: Vec<&Value> = b.iter().filter(|x| x["generated"] == true).collect();
    assert!(grown.iter().any(|x| x["source"] == "brush"), "the brush stroke grew");
    assert!(grown.iter().any(|x| x["source"] == "multiplied"), "the operation copied");
    assert_eq!(skel["grow"]["brushes"][0]["stroke"], 4);
    assert!(skel["grow"]["operations"][0]["branches"].as_u64().unwrap() >= 1);
    for (i, x) in b.iter().enumerate() {
        let r = x["radii"].as_array().unwrap();
        assert_eq!(r.len(), x["points"].as_array().unwrap().len(), "branch {i}");
        assert!(r.iter().all(|v| v.as_f64().unwrap() > 0.0));
        if let Some(p) = x["parent"].as_u64() {
            let parent = &b[p as usize];
            let at = radius_at(parent, x["attach_t"].as_f64().unwrap());
            let r0 = r[0].as_f64().unwrap();
            assert!(r0 <= at * 1.0001, "branch {i} starts at {r0} on a parent of {at}");
            assert_eq!(x["order"].as_u64().unwrap(), parent["order"].as_u64().unwrap() + 1);
        }
    }
}

#[test]
fn the_side_view_example_uses_each_strokes_camera() {
    let printed = run_ok("lift", &repo().join("static/examples/side-view.json"));
    let b = printed["branches"].as_array().unwrap();
    assert_ne!(b[0]["view_proj"], b[3]["view_proj"], "stroke 3 was drawn under a rotated camera");
    assert_eq!(b[3]["view_proj"], b[4]["view_proj"]);
}

#[test]
fn output_is_the_same_every_run() {
    let p = repo().join("static/examples/oak.json");
    let a = bin().arg("lift").arg(&p).output().unwrap().stdout;
    let b = bin().arg("lift").arg(&p).output().unwrap().stdout;
    assert_eq!(a, b);
}

fn assert_clean_failure(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "exit code for bad input: {stderr}");
    assert!(stderr.starts_with("treesketch: "), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(needle), "expected {needle:?} in {stderr}");
    assert!(out.stdout.is_empty());
}

#[test]
fn bad_input_is_one_line_and_exit_1() {
    for cmd in ["lift", "skeleton"] {
        let out = bin().args([cmd, "/nonexistent/doc.json"]).output().unwrap();
        assert_clean_failure(&out, "cannot read /nonexistent/doc.json");
        for (name, text, needle) in [
            ("malformed.json", "{\"strokes\": [ ", "malformed document"),
            ("nan.json", r#"{"strokes":[{"points":[[400,500],[NaN,300]]}]}"#, "non-finite number `NaN`"),
            ("empty.json", r#"{"strokes":[]}"#, "no strokes"),
            ("dots.json", r#"{"strokes":[{"points":[[1,1]]}]}"#, "two distinct points"),
            ("camera.json", r#"{"strokes":[{"points":[[1,1],[9,9]],"camera":{"distance":-3}}]}"#, "camera"),
        ] {
            let out = bin().arg(cmd).arg(scratch(name, text)).output().unwrap();
            assert_clean_failure(&out, needle);
        }
        let out = bin().arg(cmd).output().unwrap();
        assert_eq!(out.status.code(), Some(2));
        let out = bin().args([cmd, "a.json", "b.json"]).output().unwrap();
        assert_eq!(out.status.code(), Some(2));
    }
}

/// A skeleton whose JSON would not fit the memory budget is refused in one line before it
/// is printed (the hostile corpus's 300 long brush strokes grow about 100k branches: at
/// the default 512 MB their JSON took 2 GB), and the same document prints under a budget
/// that holds it; `lift` takes the flag as well.
#[test]
fn output_over_the_memory_budget_is_refused() {
    let p = repo().join("tests/hostile/bush-300-long.json");
    let out = bin().args(["skeleton"]).arg(&p).output().unwrap();
    assert_clean_failure(&out, "over this command's memory budget of 512 MB");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--max-memory"));
    let oak = repo().join("static/examples/oak.json");
    let sketch = repo().join("tests/sketches/sketch-105.json");
    for (cmd, doc, refused, fits) in [("skeleton", &oak, "4", "64"), ("lift", &sketch, "1", "8")] {
        let out = bin().args([cmd, "--max-memory", refused]).arg(doc).output().unwrap();
        assert_clean_failure(&out, "points would take about");
        let out = bin().args([cmd, "--max-memory", fits]).arg(doc).output().unwrap();
        assert!(out.status.success(), "{cmd}: {}", String::from_utf8_lossy(&out.stderr));
    }
}

/// A reader that goes away before the output is written (a pipe into `head`) is no
/// failure: no panic, exit 0.
#[test]
fn a_closed_pipe_is_not_a_panic() {
    let p = repo().join("tests/sketches/sketch-105.json");
    let mut child = bin()
        .arg("lift")
        .arg(&p)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
}
