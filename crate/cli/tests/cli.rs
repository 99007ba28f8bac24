//! The command line as a user meets it: good documents build, bad input gets one clear
//! line on stderr and a non-zero exit, never a panic.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_treesketch"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every bundled example document with its file stem (at least three).
fn examples() -> Vec<(PathBuf, String)> {
    let mut out: Vec<(PathBuf, String)> = std::fs::read_dir(repo().join("static/examples"))
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|e| e == "json"))
        .map(|path| {
            let stem = path.file_stem().unwrap().to_string_lossy().to_string();
            (path, stem)
        })
        .collect();
    out.sort();
    assert!(out.len() >= 3, "expected at least three examples, found {}", out.len());
    out
}

/// The JSON chunk of a .glb.
fn glb_json(bytes: &[u8]) -> serde_json::Value {
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&bytes[20..20 + json_len]).unwrap()
}

/// Where exported files go: `TREESKETCH_GLB_OUT` (the test script validates everything
/// there with the Khronos validator) or a temporary directory.
fn out_dir() -> PathBuf {
    let dir = std::env::var_os("TREESKETCH_GLB_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("treesketch-cli-tests"));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn scratch(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("treesketch-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn assert_clean_failure(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {stderr}");
    assert_eq!(out.status.code(), Some(1), "exit code for bad input: {stderr}");
    assert!(stderr.starts_with("treesketch: "), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(needle), "expected {needle:?} in {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(out.stdout.is_empty());
}

#[test]
fn builds_every_example_and_prints_stats() {
    for (path, stem) in examples() {
        let glb = out_dir().join(format!("cli-{stem}.glb"));
        let out = bin().arg("build").arg(&path).arg("-o").arg(&glb).output().unwrap();
        assert!(out.status.success(), "{}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
        let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(stats["triangles"].as_u64().unwrap() > 100, "{stats}");
        assert!(stats["branches"].as_u64().unwrap() >= 3, "{stats}");
        for stage in ["parse", "lift", "skeleton", "mesh", "export", "total"] {
            assert!(stats["ms"][stage].is_number(), "{stage} in {stats}");
        }
        let bytes = std::fs::read(&glb).unwrap();
        let (doc, _, _) = gltf::import_slice(&bytes).unwrap();
        assert!(doc.materials().any(|m| m.name() == Some("bark")));
        assert_eq!(stats["bytes"].as_u64().unwrap() as usize, bytes.len());
    }
}

#[test]
fn builds_every_example_quantized_and_smaller() {
    for (path, stem) in examples() {
        // Not the exported file of the test above: the two run at once, and one would
        // read the other's half-written file.
        let float = scratch(&format!("float-{stem}.glb"), "");
        let out = bin().arg("build").arg(&path).arg("-o").arg(&float).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let glb = out_dir().join(format!("cli-{stem}-quantized.glb"));
        let out = bin().arg("build").arg(&path).arg("--quantize").arg("-o").arg(&glb).output().unwrap();
        assert!(out.status.success(), "{}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
        let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let step = stats["position_step_mm"].as_f64().unwrap();
        assert!(step > 0.0 && step < 1.0, "{stats}");
        let bytes = std::fs::read(&glb).unwrap();
        assert_eq!(stats["bytes"].as_u64().unwrap() as usize, bytes.len());
        let float_len = std::fs::read(&float).unwrap().len();
        assert!(bytes.len() < float_len, "{stem}: {} vs {float_len} bytes", bytes.len());
        let json = glb_json(&bytes);
        assert!(
            json["extensionsRequired"].as_array().unwrap().iter().any(|e| e == "KHR_mesh_quantization"),
            "{stem}"
        );
    }
}

#[test]
fn builds_the_oak_with_instanced_leaves_and_smaller() {
    let oak = repo().join("static/examples/oak.json");
    let float = out_dir().join("cli-oak-plain-for-instancing.glb");
    let out = bin().arg("build").arg(&oak).arg("-o").arg(&float).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let glb = out_dir().join("cli-oak-instanced.glb");
    let out = bin().arg("build").arg(&oak).arg("--instanced").arg("-o").arg(&glb).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(stats["leaves"].as_u64().unwrap() > 50, "{stats}");
    let bytes = std::fs::read(&glb).unwrap();
    assert!(bytes.len() < std::fs::read(&float).unwrap().len());
    let json = glb_json(&bytes);
    assert!(json["extensionsRequired"].as_array().unwrap().iter().any(|e| e == "EXT_mesh_gpu_instancing"));

    // Both together: smaller than either alone, and requiring both extensions.
    let quantized = out_dir().join("cli-oak-quantized-for-instancing.glb");
    let out = bin().arg("build").arg(&oak).arg("--quantize").arg("-o").arg(&quantized).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let smallest = out_dir().join("cli-oak-instanced-quantized.glb");
    let out = bin()
        .arg("build")
        .arg(&oak)
        .args(["--instanced", "--quantize", "-o"])
        .arg(&smallest)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let both = std::fs::read(&smallest).unwrap();
    assert!(both.len() < bytes.len(), "{} vs instanced {}", both.len(), bytes.len());
    assert!(both.len() < std::fs::read(&quantized).unwrap().len());
    let json = glb_json(&both);
    let required = json["extensionsRequired"].as_array().unwrap();
    for ext in ["EXT_mesh_gpu_instancing", "KHR_mesh_quantization"] {
        assert!(required.iter().any(|e| e == ext), "{ext} not required: {required:?}");
    }
}

#[test]
fn missing_file() {
    let out = bin().args(["build", "/nonexistent/doc.json", "-o", "/tmp/x.glb"]).output().unwrap();
    assert_clean_failure(&out, "cannot read /nonexistent/doc.json");
}

#[test]
fn malformed_json() {
    let p = scratch("malformed.json", "{\"strokes\": [ {\"points\": [[1,2],]} ");
    let out = bin().arg("build").arg(&p).args(["-o", "/tmp/x.glb"]).output().unwrap();
    assert_clean_failure(&out, "malformed document at line 1");
}

#[test]
fn nan_coordinate() {
    let p = scratch("nan.json", r#"{"strokes":[{"points":[[400,500],[NaN,300]]}]}"#);
    let out = bin().arg("build").arg(&p).args(["-o", "/tmp/x.glb"]).output().unwrap();
    assert_clean_failure(&out, "non-finite number `NaN`");
}

#[test]
fn overflowing_coordinate() {
    let p = scratch("inf.json", r#"{"strokes":[{"points":[[400,500],[1e300,300]]}]}"#);
    let out = bin().arg("build").arg(&p).args(["-o", "/tmp/x.glb"]).output().unwrap();
    assert_clean_failure(&out, "stroke 0, point 1: coordinate is not a finite number");
}

#[test]
fn empty_document() {
    for (name, text, needle) in [
        ("empty.json", "{}", "no strokes"),
        ("empty-strokes.json", r#"{"strokes":[]}"#, "no strokes"),
        ("dots.json", r#"{"strokes":[{"points":[[1,1]]},{"points":[]}]}"#, "two distinct points"),
        ("blank.json", "", "malformed document"),
    ] {
        let p = scratch(name, text);
        let out = bin().arg("build").arg(&p).args(["-o", "/tmp/x.glb"]).output().unwrap();
        assert_clean_failure(&out, needle);
    }
}

#[test]
fn newer_version() {
    let p = scratch("v9.json", r#"{"version":9,"strokes":[{"points":[[1,1],[5,5]]}]}"#);
    let out = bin().arg("build").arg(&p).args(["-o", "/tmp/x.glb"]).output().unwrap();
    assert_clean_failure(&out, "version 9 is not supported");
}

#[test]
fn unwritable_output() {
    let p = repo().join("static/examples/minimal.json");
    let out = bin().arg("build").arg(&p).args(["-o", "/nonexistent/dir/x.glb"]).output().unwrap();
    assert_clean_failure(&out, "cannot write /nonexistent/dir/x.glb");
}

#[test]
fn bad_command_lines_exit_2() {
    for args in [&["build"][..], &["frobnicate"], &[], &["build", "a.json"], &["build", "a.json", "-o"]] {
        let out = bin().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("usage: treesketch"));
    }
}

#[test]
fn every_lsystem_preset_exports() {
    let dir = repo().join("static/lsystems");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        let glb = out_dir().join(format!("lsystem-{stem}.glb"));
        let out = bin().arg("lsystem").arg(&path).arg("-o").arg(&glb).output().unwrap();
        assert!(out.status.success(), "{}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
        let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(stats["triangles"].as_u64().unwrap() > 0, "{stem}: {stats}");
        gltf::import_slice(std::fs::read(glb).unwrap()).unwrap();
        count += 1;
    }
    assert!(count >= 10, "{count} presets");
}

#[test]
fn derive_prints_the_string() {
    let p = scratch("algae.ls", "w : A\nA -> AB\nB -> A\n");
    let out = bin().arg("derive").arg(&p).args(["-n", "4"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim_end(), "ABAABABA");
}

#[test]
fn derive_errors_are_one_line() {
    let p = scratch("bad.ls", "w : G(1\n");
    let out = bin().arg("derive").arg(&p).args(["-n", "1"]).output().unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.starts_with("treesketch: ") && stderr.contains("1:"), "{stderr}");
    let p = scratch("explode.ls", "w : F\nF -> FF\n");
    let out = bin().arg("derive").arg(&p).args(["-n", "40"]).output().unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("limit"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
