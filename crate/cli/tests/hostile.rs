//! The hostile corpus (`tests/hostile/`, written by its `make.py`) through the command
//! line: every case builds within the default memory budget or is refused with one line
//! on stderr within a second, as its `expect.json` says, and no case's process peaks
//! above 512 MB of resident memory (its rusage from `wait4`). The large cases are
//! written at test time. Timed against a release build, so it runs only there
//! (`cargo test --release -p treesketch-cli --test hostile`, as the test script does).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly
#![allow(unsafe_code)] // wait4 reports the child's peak memory

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Most resident memory a case may take, bytes.
const PEAK_LIMIT: u64 = 512 << 20;
/// Longest a refusal may take.
const REFUSAL_LIMIT: Duration = Duration::from_secs(1);

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The cases of `dir` and what `expect.json` there says the command line does with each
/// (`"built"`, `"refused"`, or `{"cli": …, "wasm": …}` where the two differ).
fn cases(dir: &Path) -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(dir.join("expect.json")).unwrap();
    let expect: BTreeMap<String, serde_json::Value> = serde_json::from_str(&text).unwrap();
    expect
        .into_iter()
        .map(|(name, v)| {
            assert!(dir.join(&name).is_file(), "{name} is listed but missing in {}", dir.display());
            let outcome = v.get("cli").unwrap_or(&v).as_str().unwrap().to_owned();
            (name, outcome)
        })
        .collect()
}

/// What one run of the command line did.
struct Run {
    success: bool,
    code: Option<i32>,
    stderr: String,
    elapsed: Duration,
    peak_bytes: u64,
}

/// Runs `treesketch build|lsystem FILE -o OUT`, waiting with `wait4` for its rusage.
#[allow(clippy::zombie_processes)] // reaped by wait4, which also gives its rusage
fn run(file: &Path, out: &Path) -> Run {
    let sub = if file.extension().is_some_and(|e| e == "ls") { "lsystem" } else { "build" };
    let err_path = out.with_extension("stderr");
    let err_file = std::fs::File::create(&err_path).unwrap();
    let start = Instant::now();
    let child = Command::new(env!("CARGO_BIN_EXE_treesketch"))
        .arg(sub)
        .arg(file)
        .arg("-o")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(err_file)
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: rusage is plain data, zeroed is a valid value; wait4 writes it.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `pid` is our child, not yet waited for; the pointers are valid.
    let waited = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let elapsed = start.elapsed();
    assert_eq!(waited, pid, "wait4 failed");
    let stderr = String::from_utf8_lossy(&std::fs::read(&err_path).unwrap()).into_owned();
    let exited = libc::WIFEXITED(status);
    let code = exited.then(|| libc::WEXITSTATUS(status));
    Run {
        success: code == Some(0),
        code,
        stderr,
        elapsed,
        // ru_maxrss is in kilobytes on Linux.
        peak_bytes: u64::try_from(usage.ru_maxrss).unwrap_or(0) * 1024,
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "timed against a release build: run with --release")]
fn every_hostile_case_builds_within_the_budget_or_is_refused_fast() {
    let small = repo().join("tests/hostile");
    let large = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hostile");
    let made = Command::new("python3").arg(small.join("make.py")).arg(&large).status().unwrap();
    assert!(made.success(), "make.py failed to write the large cases");
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hostile-out.glb");

    let mut failures = Vec::new();
    let (mut built, mut refused) = (0, 0);
    let mut slowest_refusal = (Duration::ZERO, String::new());
    let mut largest_peak = (0u64, String::new());
    let mut rows = Vec::new();
    for dir in [&small, &large] {
        for (name, expected) in cases(dir) {
            let r = run(&dir.join(&name), &out);
            let outcome = if r.success { "built" } else { "refused" };
            let first = r.stderr.lines().next().unwrap_or("").to_owned();
            rows.push(format!(
                "{name:28} {outcome:8} {:6.0} ms {:5} MB  {}",
                r.elapsed.as_secs_f64() * 1e3,
                r.peak_bytes >> 20,
                first.chars().take(110).collect::<String>()
            ));
            if outcome != expected {
                failures.push(format!("{name}: {outcome}, expected {expected}: {first}"));
            }
            if r.peak_bytes > PEAK_LIMIT {
                failures.push(format!("{name}: peaked at {} MB, over 512 MB", r.peak_bytes >> 20));
            }
            if r.peak_bytes > largest_peak.0 {
                largest_peak = (r.peak_bytes, name.clone());
            }
            if r.success {
                built += 1;
                continue;
            }
            refused += 1;
            if r.code != Some(1) {
                failures.push(format!("{name}: exit {:?} (a crash?), expected 1: {}", r.code, r.stderr));
            }
            if r.stderr.lines().count() != 1 || !first.starts_with("treesketch: ") {
                failures.push(format!("{name}: the refusal is not one `treesketch: …` line: {:?}", r.stderr));
            }
            if r.elapsed > REFUSAL_LIMIT {
                failures.push(format!("{name}: refused after {:?}, over {REFUSAL_LIMIT:?}", r.elapsed));
            }
            if r.elapsed > slowest_refusal.0 {
                slowest_refusal = (r.elapsed, name.clone());
            }
        }
    }
    let _ = std::fs::remove_file(&out);
    println!("{}", rows.join("\n"));
    println!(
        "hostile corpus: {} cases, {refused} refused, {built} built; slowest refusal {:.0} ms ({}); \
         largest peak {} MB ({})",
        refused + built,
        slowest_refusal.0.as_secs_f64() * 1e3,
        slowest_refusal.1,
        largest_peak.0 >> 20,
        largest_peak.1
    );
    assert!(refused + built >= 40, "the corpus has at least 40 cases");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
