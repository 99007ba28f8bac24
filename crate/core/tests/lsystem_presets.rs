//! Every preset in `static/lsystems/` parses, derives and interprets to a non-empty
//! skeleton with sane geometry.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use treesketch_core::lsystem::{self, InterpretSettings, Limits};

fn presets() -> Vec<(String, String)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../static/lsystems");
    let mut out = Vec::new();
    for e in std::fs::read_dir(&dir).expect("static/lsystems exists") {
        let p = e.expect("dir entry").path();
        if matches!(p.extension().and_then(|x| x.to_str()), Some("ls" | "txt")) {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("?").to_string();
            out.push((name, std::fs::read_to_string(&p).expect("readable preset")));
        }
    }
    out.sort();
    out
}

#[test]
fn all_required_presets_exist() {
    let names: Vec<String> = presets().into_iter().map(|(n, _)| n).collect();
    for want in [
        "abop-1.24a.ls",
        "abop-1.24b.ls",
        "abop-1.24c.ls",
        "abop-1.24d.ls",
        "abop-1.24e.ls",
        "abop-1.24f.ls",
        "binary-tree.ls",
        "honda.ls",
        "aono-kunii.ls",
        "growing-tree.ls",
        "crocus.ls",
        "phyllotaxis.ls",
    ] {
        assert!(names.iter().any(|n| n == want), "missing preset {want}");
    }
}

#[test]
fn every_preset_derives_and_interprets() {
    for (name, src) in presets() {
        let sys = lsystem::parse(&src).unwrap_or_else(|e| panic!("{name}: {e}"));
        let s = sys.derive(None, 1, &Limits::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(s.len() > 10, "{name}: only {} modules", s.len());
        let out = lsystem::interpret(&sys, &s, &InterpretSettings::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let sk = &out.skeleton;
        assert!(!sk.branches.is_empty(), "{name}: empty skeleton");
        let (lo, hi) = sk.bounds().expect("bounds");
        let height = hi.y - lo.y;
        assert!(height > 0.5 && height <= 4.0 + 1e-3, "{name}: height {height}");
        for (i, b) in sk.branches.iter().enumerate() {
            assert!(b.points.len() >= 2, "{name}: branch {i} has {} points", b.points.len());
            assert_eq!(b.points.len(), b.radii.len(), "{name}: branch {i}");
            assert!(b.points.iter().all(|p| p.is_finite()), "{name}: branch {i}");
            assert!(b.radii.iter().all(|r| r.is_finite() && *r > 0.0 && *r < 0.5), "{name}: radii");
            if let Some(p) = b.parent {
                assert!(p < i, "{name}: parent after child");
                assert_eq!(b.order, sk.branches[p].order + 1);
                assert!((0.0..=1.0).contains(&b.attach.t));
            } else {
                assert_eq!(b.order, 0);
            }
            assert!(b.stroke.is_none());
        }
        eprintln!(
            "{name}: {} modules, {} branches, {} polygons, {} surfaces",
            s.len(),
            sk.branches.len(),
            out.polygons.len(),
            out.surfaces.len()
        );
    }
}
