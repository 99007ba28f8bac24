//! The L-system subcommands of `treesketch`: `derive` prints a derived string and
//! `lsystem` interprets a system into a skeleton for the caller to mesh and export.
//!
//! Both take the words *after* the subcommand name, parsed by hand:
//!
//! ```text
//! treesketch derive FILE [-n N] [--seed S] [--max-modules M]
//! treesketch lsystem FILE -o OUT.glb [-n N] [--seed S] [--height METRES] [--max-modules M]
//! ```
//!
//! - `FILE`: an L-system in the notation of `docs/LSYSTEM.md` (e.g. `static/lsystems/honda.ls`).
//! - `-n N`: derivation steps, overriding the file's `n = …` (required if the file has none).
//! - `--seed S`: the random seed (unsigned 64-bit, default 0) for stochastic productions and
//!   `rand`.
//! - `--max-modules M`: the module limit (default 5 000 000, [`Limits::default`]).
//! - `-o OUT.glb`: where the caller writes the exported tree (required for `lsystem`).
//! - `--height METRES`: the tree's height (default 4).
//!
//! The derived string prints each module as its symbol, parametric modules as
//! `NAME(v1,v2)`, no spaces; numbers are Rust's `Display` for `f64`, the shortest decimal
//! that reads back to the same value, without exponent: `1.0` prints `1`, `0.5` prints
//! `0.5`, `-0.0` prints `-0`.

use std::path::PathBuf;

use treesketch_core::Skeleton;
use treesketch_core::lsystem::{self, InterpretSettings, Interpretation, Limits};

/// Options shared by both subcommands.
#[derive(Debug, Default, PartialEq)]
struct Options {
    file: Option<PathBuf>,
    out: Option<PathBuf>,
    steps: Option<u32>,
    seed: u64,
    height: Option<f32>,
    max_modules: Option<usize>,
}

fn value<'a>(args: &'a [String], i: &mut usize, flag: &str) -> Result<&'a str, String> {
    *i += 1;
    args.get(*i).map(String::as_str).ok_or_else(|| format!("{flag} needs a value"))
}

fn parse_args(args: &[String], usage: &str) -> Result<Options, String> {
    let mut o = Options::default();
    let mut i = 0;
    while i < args.len() {
        let a = args[i].as_str();
        match a {
            "-n" | "--steps" => {
                let v = value(args, &mut i, a)?;
                o.steps = Some(v.parse().map_err(|_| format!("{a}: not a step count: {v}"))?);
            }
            "--seed" => {
                let v = value(args, &mut i, a)?;
                o.seed = v.parse().map_err(|_| format!("--seed: not an unsigned integer: {v}"))?;
            }
            "--height" => {
                let v = value(args, &mut i, a)?;
                let h: f32 = v.parse().map_err(|_| format!("--height: not a number: {v}"))?;
                if !(h.is_finite() && h > 0.0) {
                    return Err(format!("--height must be a positive number of metres, got {v}"));
                }
                o.height = Some(h);
            }
            "--max-modules" => {
                let v = value(args, &mut i, a)?;
                o.max_modules = Some(v.parse().map_err(|_| format!("--max-modules: not a count: {v}"))?);
            }
            "-o" | "--out" => o.out = Some(PathBuf::from(value(args, &mut i, a)?)),
            _ if a.starts_with('-') && a.len() > 1 => {
                return Err(format!("unknown option {a}\nusage: {usage}"));
            }
            _ => {
                if o.file.is_some() {
                    return Err(format!("more than one file given ({a})\nusage: {usage}"));
                }
                o.file = Some(PathBuf::from(a));
            }
        }
        i += 1;
    }
    Ok(o)
}

const DERIVE_USAGE: &str = "treesketch derive FILE [-n N] [--seed S] [--max-modules M]";
const LSYSTEM_USAGE: &str =
    "treesketch lsystem FILE -o OUT.glb [-n N] [--seed S] [--height METRES] [--max-modules M]";

fn limits(o: &Options) -> Limits {
    let mut l = Limits::default();
    if let Some(m) = o.max_modules {
        l.max_modules = m;
    }
    l
}

fn load(o: &Options, usage: &str) -> Result<(PathBuf, lsystem::LSystem), String> {
    let file = o.file.clone().ok_or_else(|| format!("no L-system file given\nusage: {usage}"))?;
    let src = std::fs::read_to_string(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    let sys = lsystem::parse(&src).map_err(|e| format!("{}:{e}", file.display()))?;
    Ok((file, sys))
}

/// `treesketch derive FILE [-n N] [--seed S] [--max-modules M]`: the derived string,
/// followed by a newline (print it with `print!`), or the error message for stderr (a
/// parse error reads `FILE:LINE:COLUMN: …`). `args` are the words after `derive`.
pub fn derive_main(args: &[String]) -> Result<String, String> {
    let o = parse_args(args, DERIVE_USAGE)?;
    if o.out.is_some() || o.height.is_some() {
        return Err(format!("-o and --height belong to `treesketch lsystem`\nusage: {DERIVE_USAGE}"));
    }
    let (file, sys) = load(&o, DERIVE_USAGE)?;
    let s = sys.derive(o.steps, o.seed, &limits(&o)).map_err(|e| format!("{}: {e}", file.display()))?;
    let mut text = sys.print(&s);
    text.push('\n');
    Ok(text)
}

/// `treesketch lsystem FILE -o OUT.glb [-n N] [--seed S] [--height METRES]`: the whole
/// interpretation (skeleton, leaf polygons, surfaces) and the output path. `args` are the
/// words after `lsystem`.
pub fn lsystem_interpretation(args: &[String]) -> Result<(Interpretation, PathBuf), String> {
    let o = parse_args(args, LSYSTEM_USAGE)?;
    let out = o.out.clone().ok_or_else(|| format!("no output given (-o OUT.glb)\nusage: {LSYSTEM_USAGE}"))?;
    let (file, sys) = load(&o, LSYSTEM_USAGE)?;
    let s = sys.derive(o.steps, o.seed, &limits(&o)).map_err(|e| format!("{}: {e}", file.display()))?;
    let settings =
        InterpretSettings { target_height: Some(o.height.unwrap_or(4.0)), ..InterpretSettings::default() };
    let t = lsystem::interpret(&sys, &s, &settings).map_err(|e| format!("{}: {e}", file.display()))?;
    if t.skeleton.branches.is_empty() {
        return Err(format!("{}: the system draws no branches (no F), nothing to export", file.display()));
    }
    Ok((t, out))
}

/// `treesketch lsystem FILE -o OUT.glb [-n N] [--seed S] [--height METRES]`: the
/// interpreted skeleton (metres, Y up, radii set) and the output path; the caller meshes
/// and exports it. `args` are the words after `lsystem`.
pub fn lsystem_skeleton(args: &[String]) -> Result<(Skeleton, PathBuf), String> {
    lsystem_interpretation(args).map(|(t, out)| (t.skeleton, out))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    fn preset(name: &str) -> String {
        format!("{}/../../static/lsystems/{name}", env!("CARGO_MANIFEST_DIR"))
    }

    #[test]
    fn derive_prints_the_string() {
        let out = derive_main(&args(&format!("{} -n 1", preset("abop-1.24a.ls")))).unwrap();
        assert_eq!(out, "F[+F]F[-F]F\n");
        let out = derive_main(&args(&format!("{} -n 1", preset("binary-tree.ls")))).unwrap();
        assert_eq!(out, "F(1)[+A(0.6868131868131868)][-A(0.6868131868131868)]\n");
    }

    #[test]
    fn derive_errors() {
        let e = derive_main(&args(&format!("{} -n 40", preset("binary-tree.ls")))).unwrap_err();
        assert!(
            e.ends_with(
                "step 20 would produce 8388601 modules, over the limit of 5000000 (Limits::max_modules)"
            ),
            "{e}"
        );
        let e = derive_main(&args(&format!("{} --max-modules 100", preset("abop-1.24a.ls")))).unwrap_err();
        assert!(e.contains("over the limit of 100"), "{e}");
        assert!(derive_main(&args("")).unwrap_err().starts_with("no L-system file given"));
        assert!(derive_main(&args("/nonexistent.ls")).unwrap_err().starts_with("/nonexistent.ls: "));
        assert!(derive_main(&args("a.ls --bogus")).unwrap_err().starts_with("unknown option --bogus"));
        assert_eq!(derive_main(&args("a.ls -n")).unwrap_err(), "-n needs a value");
        assert_eq!(derive_main(&args("a.ls -n x")).unwrap_err(), "-n: not a step count: x");
        assert_eq!(derive_main(&args("a.ls --seed -1")).unwrap_err(), "--seed: not an unsigned integer: -1");
        let dir = std::env::temp_dir().join(format!("treesketch-lsys-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("bad.ls");
        std::fs::write(&bad, "n = 2\nω : A\nA(x) → G(x,2\n").unwrap();
        let e = derive_main(&[bad.display().to_string()]).unwrap_err();
        assert_eq!(
            e,
            format!("{}:3:13: expected ')' to close the parameters of G, found end of line", bad.display())
        );
    }

    #[test]
    fn seed_changes_stochastic_output() {
        let dir = std::env::temp_dir().join(format!("treesketch-lsys-seed-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("stoch.ls");
        std::fs::write(&f, "n = 6\nω : F\nF →(0.5) F[+F]F\nF →(0.5) F[-F]F\n").unwrap();
        let f = f.display().to_string();
        let a = derive_main(&args(&format!("{f} --seed 1"))).unwrap();
        let b = derive_main(&args(&format!("{f} --seed 1"))).unwrap();
        let c = derive_main(&args(&format!("{f} --seed 2"))).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn every_preset_gives_a_skeleton() {
        let dir = format!("{}/../../static/lsystems", env!("CARGO_MANIFEST_DIR"));
        let mut n = 0;
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path().display().to_string();
            let (sk, out) = lsystem_skeleton(&args(&format!("{p} -o tree.glb --seed 3 --height 6"))).unwrap();
            assert_eq!(out, PathBuf::from("tree.glb"));
            assert!(!sk.branches.is_empty(), "{p}");
            let (lo, hi) = sk.bounds().unwrap();
            assert!(hi.y - lo.y <= 6.0 + 1e-3, "{p}");
            n += 1;
        }
        assert!(n >= 12);
        let e = lsystem_skeleton(&args(&preset("honda.ls"))).unwrap_err();
        assert!(e.starts_with("no output given (-o OUT.glb)"), "{e}");
        let e = lsystem_skeleton(&args(&format!("{} -o x.glb --height 0", preset("honda.ls")))).unwrap_err();
        assert_eq!(e, "--height must be a positive number of metres, got 0");
    }
}
