//! Writes a synthetic scan of the core's sample tree (`scan::synth::sample_tree`) as a
//! binary PLY (Y up, as the world; trace it with `--up y`).
//!
//! ```text
//! cargo run -p treesketch-core --example synthetic_scan -- OUT.ply [SCANNERS] [SPACING_M] [SEED]
//! ```
//!
//! Defaults: 3 scanners 10 m from the trunk, rays 1 cm apart at the tree, seed 42; the
//! usual noise of `ScanSettings::around` (5 mm range noise, 10 % lost, 1 % outliers).

use std::process::ExitCode;

use treesketch_core::scan::read::write_ply_binary;
use treesketch_core::scan::synth::{ScanSettings, sample_tree, scan_skeleton};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first() else {
        eprintln!("usage: synthetic_scan OUT.ply [SCANNERS] [SPACING_M] [SEED]");
        return ExitCode::from(2);
    };
    let scanners = args.get(1).and_then(|v| v.parse().ok()).unwrap_or(3usize).clamp(1, 16);
    let spacing = args.get(2).and_then(|v| v.parse().ok()).unwrap_or(0.01f32).clamp(0.001, 1.0);
    let seed = args.get(3).and_then(|v| v.parse().ok()).unwrap_or(42u64);
    let tree = sample_tree();
    let points = scan_skeleton(&tree, &ScanSettings::around(&tree, scanners, 10.0, spacing, seed));
    let xyz: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
    if let Err(e) = std::fs::write(out, write_ply_binary(&xyz)) {
        eprintln!("synthetic_scan: cannot write {out}: {e}");
        return ExitCode::from(1);
    }
    println!("{} points from {scanners} scanner(s) into {out}", xyz.len());
    ExitCode::SUCCESS
}
