//! `treesketch`: the command line over the core pipeline.
//!
//! ```text
//! treesketch build DOC.json -o OUT.glb          build a document into a .glb, print stats
//!                  [--quantize]                 16/8-bit vertex data (KHR_mesh_quantization)
//!                  [--instanced]                one leaf mesh drawn per leaf (EXT_mesh_gpu_instancing);
//!                                               the two combine
//!                  [--max-memory MB]            the build's memory budget (default 512)
//! treesketch derive FILE [-n N] [--seed S]      print an L-system's derived string
//! treesketch lsystem FILE -o OUT.glb [--seed S] interpret an L-system, export a .glb
//!                  [--max-memory MB]            (as for build)
//! treesketch lift DOC.json                      print the lifted branches and metrics (JSON)
//!                  [--max-memory MB]            (as for build)
//! treesketch skeleton DOC.json                  the same after radii, with per-point radii
//!                                               (of a trace document: its traced tree)
//!                  [--max-memory MB]            (as for build)
//! treesketch trace DOC.json -o OUT.glb          trace a document's strokes over its scan and
//!                  [--no-fill]                  fill in the rest from the automatic trace
//! treesketch trace SCAN -o OUT.glb --auto       trace a tree in a point cloud (.xyz, .ply, .las)
//!                  [--up z|y] [--voxel M]       with no strokes, export a .glb, print stats
//!                  [--no-twigs] [--fit]         (twigs are grown on the traced branches; --fit
//!                                               measures the model against the scan)
//!                  [--max-memory MB]            (as for build)
//! ```
//!
//! Every failure prints one line `treesketch: …` on stderr and exits non-zero
//! (1 for bad input, 2 for a bad command line); nothing panics on bad input.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use treesketch_core::{Document, export, lift, mesh, pipeline, texture};

mod lift_cmd;
mod lsystem_cmd;
mod trace_cmd;

const USAGE: &str = "usage: treesketch build DOC.json -o OUT.glb [--quantize] [--instanced] [--max-memory MB]
       treesketch derive FILE [-n N] [--seed S] [--max-modules M]
       treesketch lsystem FILE -o OUT.glb [-n N] [--seed S] [--height METRES] [--max-modules M] [--max-memory MB]
       treesketch lift DOC.json [--max-memory MB]
       treesketch skeleton DOC.json [--max-memory MB]
       treesketch trace DOC.json -o OUT.glb [--auto] [--voxel M] [--no-fill] [--no-twigs] [--fit] [--max-memory MB]
       treesketch trace SCAN -o OUT.glb --auto [--up z|y] [--voxel M] [--no-twigs] [--fit] [--max-memory MB]";

/// A failure: message and exit code.
struct Failure {
    message: String,
    code: u8,
}

impl Failure {
    fn input(message: impl Into<String>) -> Self {
        Self { message: message.into(), code: 1 }
    }
    fn usage(message: impl Into<String>) -> Self {
        Self { message: format!("{}\n{USAGE}", message.into()), code: 2 }
    }
}

impl From<lift_cmd::CmdError> for Failure {
    fn from(e: lift_cmd::CmdError) -> Self {
        match e {
            lift_cmd::CmdError::Usage(m) => Failure::usage(m),
            lift_cmd::CmdError::Input(m) => Failure::input(m),
        }
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(out) => {
            // Written, not printed: `print!` panics when the reader has gone (a pipe into
            // `head`), which is no failure of ours; anything else is one.
            use std::io::Write;
            let newline = if out.ends_with('\n') { "" } else { "\n" };
            let mut stdout = std::io::stdout().lock();
            match stdout.write_all(out.as_bytes()).and_then(|()| stdout.write_all(newline.as_bytes())) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("treesketch: cannot write the output: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Err(f) => {
            eprintln!("treesketch: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

fn run(args: &[String]) -> Result<String, Failure> {
    match args.first().map(String::as_str) {
        Some("build") => build(&args[1..]),
        Some("derive") => lsystem_cmd::derive_main(&args[1..]).map_err(Failure::input),
        Some("lsystem") => lsystem(&args[1..]),
        Some("lift") => {
            let mut rest = args[1..].to_vec();
            let budget = take_budget(&mut rest)?;
            lift_cmd::lift_main(&rest, &budget).map_err(Failure::from)
        }
        Some("skeleton") => {
            let mut rest = args[1..].to_vec();
            let budget = take_budget(&mut rest)?;
            lift_cmd::skeleton_main(&rest, &budget).map_err(Failure::from)
        }
        Some("trace") => {
            let mut rest = args[1..].to_vec();
            let budget = take_budget(&mut rest)?;
            trace_cmd::trace_main(&rest, &budget).map_err(Failure::from)
        }
        Some("-h" | "--help" | "help") => Ok(USAGE.to_owned()),
        Some("--version" | "-V") => Ok(concat!("treesketch ", env!("CARGO_PKG_VERSION")).to_owned()),
        Some(other) => Err(Failure::usage(format!("unknown command `{other}`"))),
        None => Err(Failure::usage("no command given")),
    }
}

/// Parses `DOC.json -o OUT.glb` in any order.
fn input_and_output(args: &[String]) -> Result<(PathBuf, PathBuf), Failure> {
    let (mut input, mut output) = (None, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "-o" | "--output" => match it.next() {
                Some(o) => output = Some(PathBuf::from(o)),
                None => return Err(Failure::usage("-o needs a file name")),
            },
            s if s.starts_with('-') && s.len() > 1 => {
                return Err(Failure::usage(format!("unknown option `{s}`")));
            }
            s if input.is_none() => input = Some(PathBuf::from(s)),
            s => return Err(Failure::usage(format!("unexpected argument `{s}`"))),
        }
    }
    let input = input.ok_or_else(|| Failure::usage("no input document given"))?;
    let output = output.ok_or_else(|| Failure::usage("no output given (-o OUT.glb)"))?;
    Ok((input, output))
}

/// The memory budget of every command that builds when `--max-memory` is not given, in MiB.
const DEFAULT_MAX_MEMORY_MB: usize = 512;

/// Takes `--max-memory MB` out of `args`: the build's [`pipeline::Budget`] (default
/// [`DEFAULT_MAX_MEMORY_MB`]).
fn take_budget(args: &mut Vec<String>) -> Result<pipeline::Budget, Failure> {
    let mut mb = DEFAULT_MAX_MEMORY_MB;
    if let Some(i) = args.iter().position(|a| a == "--max-memory") {
        let value = args.get(i + 1).ok_or_else(|| Failure::usage("--max-memory needs a size in MB"))?;
        mb = value.parse::<usize>().ok().filter(|m| (1..=1 << 20).contains(m)).ok_or_else(|| {
            Failure::usage(format!("--max-memory {value}: a whole number of MB, 1 to 1048576"))
        })?;
        args.drain(i..i + 2);
    }
    Ok(pipeline::Budget::from_bytes(mb << 20))
}

/// Reads and parses a document ([`trace_cmd::read_document`]).
fn read_document(path: &std::path::Path, budget: &pipeline::Budget) -> Result<Document, Failure> {
    trace_cmd::read_document(path, budget).map_err(Failure::from)
}

fn ms(t: Instant) -> f64 {
    (t.elapsed().as_secs_f64() * 1e6).round() / 1e3
}

/// `treesketch lsystem`: interpret, then mesh and export through the same path as
/// `build`. The system's own leaf polygons and `~` surfaces are not meshed yet: the
/// tree gets branches and the mesher's placeholder leaves (default leaf settings).
fn lsystem(args: &[String]) -> Result<String, Failure> {
    let mut args = args.to_vec();
    let budget = take_budget(&mut args)?;
    let start = Instant::now();
    let (skeleton, output) = lsystem_cmd::lsystem_skeleton(&args).map_err(Failure::input)?;
    let interpret_ms = ms(start);
    if skeleton.branches.len() > budget.max_branches() {
        return Err(Failure::input(format!(
            "the L-system draws {} branches, over this build's budget of {} (--max-memory)",
            skeleton.branches.len(),
            budget.max_branches()
        )));
    }
    let t = Instant::now();
    let settings =
        mesh::MeshSettings { max_vertices: budget.max_vertices(), ..mesh::MeshSettings::default() };
    let mesh = mesh::mesh_skeleton(&skeleton, settings).map_err(|e| Failure::input(e.to_string()))?;
    let mesh_ms = ms(t);
    let t = Instant::now();
    let glb = export::to_glb(&mesh).map_err(|e| Failure::input(e.to_string()))?;
    let export_ms = ms(t);
    std::fs::write(&output, &glb)
        .map_err(|e| Failure::input(format!("cannot write {}: {e}", output.display())))?;
    Ok(serde_json::json!({
        "branches": skeleton.branches.len(),
        "vertices": mesh.positions.len(),
        "triangles": mesh.triangle_count(),
        "leaves": mesh.leaf_instances.len(),
        "bytes": glb.len(),
        "ms": { "derive_interpret": interpret_ms, "mesh": mesh_ms, "export": export_ms, "total": ms(start) },
    })
    .to_string())
}

fn build(args: &[String]) -> Result<String, Failure> {
    let quantize = args.iter().any(|a| a == "--quantize");
    let instanced = args.iter().any(|a| a == "--instanced");
    let mut args: Vec<String> =
        args.iter().filter(|a| *a != "--quantize" && *a != "--instanced").cloned().collect();
    let budget = take_budget(&mut args)?;
    let (input, output) = input_and_output(&args)?;
    let start = Instant::now();
    let t = Instant::now();
    let doc = read_document(&input, &budget)?;
    let parse_ms = ms(t);

    let t = Instant::now();
    let lifter = lift::Lifter::from_document(&doc)
        .map_err(|e| Failure::input(lift_cmd::with_scan_hint(&input, &doc, &e)))?;
    let report = lifter.report();
    let lift_ms = ms(t);

    let t = Instant::now();
    let mut grower = treesketch_core::grow::Grower::default();
    grower.max_branches = Some(budget.max_branches());
    let settings = mesh::MeshSettings {
        max_vertices: budget.max_vertices(),
        ..pipeline::mesh_settings_seeded(&doc.settings, doc.seed)
    };
    let paint = mesh::LeafPaint::from_document(&doc);
    let (skeleton, grown) = pipeline::grow_skeleton_within(
        &doc,
        lifter.branches(),
        Some(lifter.hull()),
        &mut grower,
        &settings,
        &paint,
    )
    .map_err(|e| Failure::input(format!("{}: {e}", input.display())))?;
    let skeleton_ms = ms(t);

    let t = Instant::now();
    let mesh = mesh::mesh_skeleton_painted(&skeleton, settings, &paint)
        .map_err(|e| Failure::input(format!("{}: {e}", input.display())))?;
    let mesh_ms = ms(t);

    let t = Instant::now();
    let options = export::ExportOptions { instancing: instanced, quantize };
    // An empty mesh is refused before the textures are made (most of an export's time).
    let glb = export::check_not_empty(&mesh)
        .and_then(|()| texture::Textures::generate(doc.settings.species))
        .and_then(|textures| export::to_glb_with_options(&mesh, &textures, options))
        .map_err(|e| Failure::input(format!("{}: {e}", input.display())))?;
    let export_ms = ms(t);

    std::fs::write(&output, &glb)
        .map_err(|e| Failure::input(format!("cannot write {}: {e}", output.display())))?;
    let mut stats = serde_json::json!({
        "strokes": doc.strokes.len(),
        "branches": skeleton.branches.len(),
        "generated_branches": skeleton.branches.iter().filter(|b| b.source.is_generated()).count(),
        "twigs": grown.twigs.total(),
        "brushes": grown.brushes.iter().map(|&(stroke, steps, branches)| serde_json::json!({
            "stroke": stroke, "steps": steps, "branches": branches,
        })).collect::<Vec<_>>(),
        "skipped_strokes": report.skipped.len(),
        "vertices": mesh.positions.len(),
        "triangles": mesh.triangle_count(),
        "leaves": mesh.leaf_instances.len(),
        "bytes": glb.len(),
        "max_reprojection_px": report.max_reprojection_px,
        "ms": {
            "parse": parse_ms,
            "lift": lift_ms,
            "skeleton": skeleton_ms,
            "mesh": mesh_ms,
            "export": export_ms,
            "total": ms(start),
        },
    });
    if quantize {
        // One grid for the whole mesh; a coordinate is off by at most half a step.
        let step = export::PositionGrid::covering(&mesh.positions).map(|g| g.step as f64 * 1e3);
        stats["position_step_mm"] = serde_json::json!(step);
    }
    Ok(stats.to_string())
}
