//! Derivation against the independent Python reference (`tests/data/expected.py`), and
//! the behaviours of parametric, conditional, context-sensitive and stochastic systems.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use treesketch_core::lsystem::{self, DeriveError, LSystem, Limits};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn preset(name: &str) -> String {
    std::fs::read_to_string(root().join("../../static/lsystems").join(format!("{name}.ls")))
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn fnv1a64(s: &str) -> u64 {
    s.bytes().fold(0xCBF2_9CE4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3))
}

const FIG_1_31A: &str = "
#ignore: +-F
n = 30, δ = 22.5
ω : F1F1F1
p1 : 0 < 0 > 0 → 0
p2 : 0 < 0 > 1 → 1[+F1F1]
p3 : 0 < 1 > 0 → 1
p4 : 0 < 1 > 1 → 1
p5 : 1 < 0 > 0 → 0
p6 : 1 < 0 > 1 → 1F1
p7 : 1 < 1 > 0 → 1
p8 : 1 < 1 > 1 → 0
p9 : * < + > * → -
p10 : * < - > * → +
";

const CONTEXT_BRANCHES: &str = "
ω : ABC[DE][SG[HI[JK]L]MNO]
BC < S > G[H]M → X
A < B → Y
C < D → Z
H > ]M → W
BC < G → V
";

const SIGNAL: &str = "ω : baaaaaaaa[aa]aaaa\nb < a → b\n";

fn source(name: &str) -> String {
    match name {
        "abop-1.31a" => FIG_1_31A.to_string(),
        "context-branches" => CONTEXT_BRANCHES.to_string(),
        "signal" => SIGNAL.to_string(),
        other => preset(other),
    }
}

#[test]
fn derived_strings_match_the_python_reference() {
    let text = std::fs::read_to_string(root().join("tests/data/lsystem_expected.txt")).unwrap();
    let mut cases = 0;
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split('\t').collect();
        assert_eq!(f.len(), 5, "bad line {line}");
        let (name, steps, modules, hash, string) = (f[0], f[1], f[2], f[3], f[4]);
        let sys = lsystem::parse(&source(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let steps: u32 = steps.parse().unwrap();
        let s = sys.derive(Some(steps), 0, &Limits::default()).unwrap();
        let printed = sys.print(&s);
        assert_eq!(s.len(), modules.parse::<usize>().unwrap(), "{name} n={steps}: modules");
        if string != "-" {
            assert_eq!(printed, string, "{name} n={steps}");
        }
        assert_eq!(format!("{:016x}", fnv1a64(&printed)), hash, "{name} n={steps}: hash");
        cases += 1;
    }
    assert!(cases >= 30, "only {cases} cases");
}

#[test]
fn bracketed_figures_take_the_fast_path_and_parametric_do_not() {
    for name in ["abop-1.24a", "abop-1.24b", "abop-1.24c", "abop-1.24d", "abop-1.24e", "abop-1.24f"] {
        assert!(lsystem::parse(&preset(name)).unwrap().is_plain_bracketed(), "{name}");
    }
    for name in ["binary-tree", "honda", "crocus"] {
        assert!(!lsystem::parse(&preset(name)).unwrap().is_plain_bracketed(), "{name}");
    }
    assert!(!lsystem::parse(FIG_1_31A).unwrap().is_plain_bracketed());
}

/// Sums of parameters of all modules with symbol `c`.
fn sum_of(sys: &LSystem, s: &lsystem::ModuleString, c: char) -> (usize, f64) {
    sys.modules(s).filter(|(m, _)| *m == c).fold((0, 0.0), |(n, t), (_, p)| (n + 1, t + p[0]))
}

#[test]
fn binary_tree_counts_and_lengths() {
    let sys = lsystem::parse(&preset("binary-tree")).unwrap();
    let s = sys.derive(None, 0, &Limits::default()).unwrap();
    // After 10 steps: 2^10 - 1 internodes F and 2^10 apices A.
    let (nf, total) = sum_of(&sys, &s, 'F');
    let (na, _) = sum_of(&sys, &s, 'A');
    assert_eq!((nf, na), (1023, 1024));
    // Level k has 2^k internodes of length R^-k: Σ (2/R)^k.
    let r = 1.456f64;
    let want: f64 = (0..10).map(|k| (2.0 / r).powi(k)).sum();
    assert!((total - want).abs() < 1e-9, "{total} vs {want}");
    assert_eq!(s.param_count(), 1023 + 1024);
}

#[test]
fn honda_widths_shrink_by_wr_per_level() {
    let sys = lsystem::parse(&preset("honda")).unwrap();
    assert_eq!(sys.steps(), Some(10));
    assert_eq!(sys.constants().len(), 6);
    let s = sys.derive(None, 0, &Limits::default()).unwrap();
    let widths: Vec<f64> = sys.modules(&s).filter(|(c, _)| *c == '!').map(|(_, p)| p[0]).collect();
    // Every step turns each apex into one internode and two apices: 2^10 - 1 internodes.
    assert_eq!(widths.len(), 2usize.pow(10) - 1);
    assert!(widths.iter().all(|&w| w <= 10.0 && w > 10.0 * 0.707f64.powi(10)));
    assert_eq!(widths[0], 10.0);
}

#[test]
fn crocus_conditions_switch_at_ta() {
    let sys = lsystem::parse(&preset("crocus")).unwrap();
    let l = Limits::default();
    let s6 = sys.print(&sys.derive(Some(6), 0, &l).unwrap());
    assert!(s6.ends_with("a(7)"), "{s6}");
    let s7 = sys.print(&sys.derive(Some(7), 0, &l).unwrap());
    assert!(s7.ends_with("F(20)A"), "{s7}");
    let s8 = sys.print(&sys.derive(Some(8), 0, &l).unwrap());
    assert!(s8.ends_with("F(20)~K(0)"), "{s8}");
    let s20 = sys.print(&sys.derive(Some(20), 0, &l).unwrap());
    assert!(s20.ends_with("F(20)~K(5)"), "flower stops at TK: {s20}");
    assert_eq!(s20.matches("~L(9)").count(), 6, "leaves stop at TL: {s20}");
}

#[test]
fn chained_and_equality_conditions() {
    let sys = lsystem::parse(
        "n = 1\nω : C(1)C(440)C(441)C(565)C(566)C(611)\n\
         C(n) : n ≤ 440 → S\nC(n) : 440 < n <= 565 → R\nC(n) : 565 < n ≤ 610 → M\n\
         C(n) : n == 611 && !(n = 3) → P\n",
    )
    .unwrap();
    let s = sys.derive(None, 0, &Limits::default()).unwrap();
    assert_eq!(sys.print(&s), "SSRRMP");
}

#[test]
fn first_applicable_production_wins_and_unmatched_modules_stay() {
    let sys = lsystem::parse(
        "n = 1\nω : A(1)A(2)A(3)B(1,2)A\nA(x) : x > 1 → X\nA(x) : x > 2 → Y\nA(x) → Z(x*10)\n",
    )
    .unwrap();
    let s = sys.derive(None, 0, &Limits::default()).unwrap();
    // B(1,2) and the parameterless A have no production of their arity.
    assert_eq!(sys.print(&s), "Z(10)XXB(1,2)A");
}

#[test]
fn context_with_parameters_binds_neighbours() {
    // ABOP §1.10 style: a value passes from the left neighbour through the context.
    let sys = lsystem::parse(
        "n = 3\n#ignore F\nω : A(5)FB(0)FB(0)[B(0)]B(0)\nA(x) < B(y) → B(x+y)\nB(x) < B(y) → B(x+y+1)\n",
    )
    .unwrap();
    let l = Limits::default();
    assert_eq!(sys.print(&sys.derive(Some(1), 0, &l).unwrap()), "A(5)FB(5)FB(1)[B(1)]B(1)");
    assert_eq!(sys.print(&sys.derive(Some(2), 0, &l).unwrap()), "A(5)FB(10)FB(7)[B(3)]B(3)");
}

#[test]
fn derivation_stops_early_when_nothing_changes() {
    let sys = lsystem::parse("n = 4000000000\nω : AB\nA → C\n").unwrap();
    let limits = Limits { max_steps: u32::MAX, ..Limits::default() };
    let s = sys.derive(None, 0, &limits).unwrap();
    assert_eq!(sys.print(&s), "CB");
}

#[test]
fn stochastic_is_deterministic_per_seed() {
    let src = "n = 5\nδ = 25\nω : F\n\
               F →(0.33) F[+F]F[-F]F\nF →(0.33) F[+F]F\nF →(0.34) F[-F]F\n";
    let sys = lsystem::parse(src).unwrap();
    let l = Limits::default();
    let a = sys.print(&sys.derive(None, 7, &l).unwrap());
    let b = sys.print(&sys.derive(None, 7, &l).unwrap());
    assert_eq!(a, b);
    let distinct: std::collections::HashSet<String> =
        (0..20).map(|seed| sys.print(&sys.derive(None, seed, &l).unwrap())).collect();
    assert!(distinct.len() > 10, "only {} distinct results of 20 seeds", distinct.len());
}

#[test]
fn stochastic_frequencies_follow_the_probabilities() {
    let n = 20_000;
    let src = format!("n = 1\nω : {}\nA →(0.2) B\nA →(0.5) C\nA →(0.3) D\n", "A".repeat(n));
    let sys = lsystem::parse(&src).unwrap();
    let s = sys.print(&sys.derive(None, 99, &Limits::default()).unwrap());
    for (c, p) in [('B', 0.2), ('C', 0.5), ('D', 0.3)] {
        let k = s.chars().filter(|&x| x == c).count() as f64;
        let sigma = (n as f64 * p * (1.0 - p)).sqrt();
        assert!((k - n as f64 * p).abs() < 4.0 * sigma, "{c}: {k} of {n}, expected p = {p}");
    }
    // Weights are normalised: 1 and 3 behave like 0.25 and 0.75.
    let src = format!("n = 1\nω : {}\nA →(1) B\nA →(3) C\n", "A".repeat(n));
    let sys = lsystem::parse(&src).unwrap();
    let s = sys.print(&sys.derive(None, 5, &Limits::default()).unwrap());
    let k = s.chars().filter(|&x| x == 'B').count() as f64;
    assert!((k / n as f64 - 0.25).abs() < 0.03, "{k}");
}

#[test]
fn stochastic_group_respects_conditions() {
    // Only A(x) with x > 0 may take the stochastic group; A(0) takes the plain rule.
    let src = format!(
        "n = 1\nω : {}A(0)\nA(x) : x > 0 →(0.5) B\nA(x) : x > 0 →(0.5) C\nA(x) → Z\n",
        "A(1)".repeat(1000)
    );
    let sys = lsystem::parse(&src).unwrap();
    let s = sys.print(&sys.derive(None, 3, &Limits::default()).unwrap());
    assert!(s.ends_with('Z'));
    let b = s.matches('B').count();
    assert!(b > 400 && b < 600, "{b}");
    assert_eq!(s.matches('Z').count(), 1);
}

#[test]
fn rand_is_seeded_and_in_range() {
    let sys = lsystem::parse("n = 3\nω : A(0)\nA(x) → B(rand())B(uniform(2,3))B(rand(5))A(x+1)\n").unwrap();
    let l = Limits::default();
    let a = sys.derive(None, 11, &l).unwrap();
    let b = sys.derive(None, 11, &l).unwrap();
    let c = sys.derive(None, 12, &l).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    let bs: Vec<f64> = sys.modules(&a).filter(|(m, _)| *m == 'B').map(|(_, p)| p[0]).collect();
    assert_eq!(bs.len(), 9);
    for (k, v) in bs.iter().enumerate() {
        let range = match k % 3 {
            0 => 0.0..1.0,
            1 => 2.0..3.0,
            _ => 0.0..5.0,
        };
        assert!(range.contains(v), "{v} not in {range:?}");
    }
}

#[test]
fn expressions_and_functions() {
    let sys = lsystem::parse(
        "#define k 2\nn = 1\nω : A(9)\n\
         A(x) → B(sqrt(x), -2^2, 2^3^2, x % 4, abs(-3), floor(2.7), ceil(2.1), min(1,k), max(1,k), \
         exp(0), log(1), sin(0), cos(0), tan(0), 1 + 2 * 3, (1 + 2) * 3, 7 / 2, 3 > 2, 2 >= 3, 1 != 1, \
         x = 9, 0 || 2, 1 && 0, !0, pi, atan2(0, 1), pow(2, 10), sign(-4), 1.5e2, .5, √x + 1, 2 ≥ 2)\n",
    )
    .unwrap();
    let s = sys.derive(None, 0, &Limits::default()).unwrap();
    assert_eq!(
        sys.print(&s),
        format!(
            "B(3,-4,512,1,3,2,3,1,2,1,0,0,1,0,7,9,3.5,1,0,0,1,1,0,1,{},0,1024,-1,150,0.5,4,1)",
            std::f64::consts::PI
        )
    );
}

#[test]
fn module_limit_is_checked_before_allocating() {
    // 1.24a has 11, 61, 311, 1561 modules after steps 1..4: step 4 is the first over 1000.
    let sys = lsystem::parse(&preset("abop-1.24a")).unwrap();
    let limits = Limits { max_modules: 1000, ..Limits::default() };
    let err = sys.derive(None, 0, &limits).unwrap_err();
    assert_eq!(err, DeriveError::TooManyModules { step: 4, needed: 1561, limit: 1000 });
    // The same on the general (parametric) path: the binary tree has 1 + 8(2^k - 1).
    let sys = lsystem::parse(&preset("binary-tree")).unwrap();
    let err = sys.derive(None, 0, &limits).unwrap_err();
    assert_eq!(err, DeriveError::TooManyModules { step: 7, needed: 1017, limit: 1000 });
}

#[test]
fn limits_name_themselves_in_messages() {
    let sys = lsystem::parse(&preset("abop-1.24a")).unwrap();
    let err = sys.derive(None, 0, &Limits { max_modules: 1000, ..Limits::default() }).unwrap_err();
    assert_eq!(
        err.to_string(),
        "step 4 would produce 1561 modules, over the limit of 1000 (Limits::max_modules)"
    );
    let sys = lsystem::parse(&preset("binary-tree")).unwrap();
    let err = sys.derive(None, 0, &Limits { max_params: 100, ..Limits::default() }).unwrap_err();
    // Step k holds 2^k - 1 F and 2^k A parameters: step 6 has 127 > 100.
    assert_eq!(
        err.to_string(),
        "step 6 would produce 127 parameters, over the limit of 100 (Limits::max_params)"
    );
    let err = sys.derive(Some(200_000), 0, &Limits::default()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "200000 derivation steps asked for, over the limit of 100000 (Limits::max_steps)"
    );
    // The default limit stops an exponential system long before memory runs out.
    let err = sys.derive(Some(40), 0, &Limits::default()).unwrap_err();
    assert_eq!(err, DeriveError::TooManyModules { step: 20, needed: 8_388_601, limit: 5_000_000 });
}

#[test]
fn work_limit_bounds_long_small_derivations() {
    let sys = lsystem::parse("n = 100000\nω : A\nA → B\nB → A\n").unwrap();
    let err = sys.derive(None, 0, &Limits { max_work: 1000, ..Limits::default() }).unwrap_err();
    assert_eq!(err, DeriveError::TooMuchWork { step: 1001, limit: 1000 });
    assert_eq!(
        err.to_string(),
        "step 1001: more than 1000 modules written over all steps so far (Limits::max_work)"
    );
    // Within the budget the same system derives.
    let s = sys.derive(Some(999), 0, &Limits { max_work: 1000, ..Limits::default() }).unwrap();
    assert_eq!(sys.print(&s), "B");
}

#[test]
fn non_finite_values_are_errors() {
    let sys = lsystem::parse("n = 3\nω : A(1)\np1 : A(x) → A(x/0)\n").unwrap();
    let err = sys.derive(None, 0, &Limits::default()).unwrap_err();
    assert_eq!(err.to_string(), "step 1: a parameter of module 'A' became inf (production at line 3)");
    let sys = lsystem::parse("ω : A(sqrt(-1))\n").unwrap();
    let err = sys.derive(Some(0), 0, &Limits::default()).unwrap_err();
    assert_eq!(err.to_string(), "step 0: a parameter of module 'A' became NaN (production at line 1)");
    let sys = lsystem::parse("ω : A\n").unwrap();
    assert_eq!(sys.derive(None, 0, &Limits::default()).unwrap_err(), DeriveError::NoSteps);
}

/// Values produced by the wasm32-unknown-unknown build of this engine, run under node.
/// On x86_64 Debian 12, std's (glibc's) `sin`, `exp`, `log`, `pow` and `tan` give a
/// different last bit for the first five arguments, so this fails natively if the
/// engine goes back to std's functions.
#[test]
fn transcendental_functions_print_as_on_wasm() {
    let sys = lsystem::parse(
        "ω : A(sin(215*0.37), exp(7*0.37/10), log(1*0.37), pow(4*0.37/10, 1.7), tan(14*0.37), 2^(4*0.37/10))\n",
    )
    .unwrap();
    let s = sys.derive(Some(0), 0, &Limits::default()).unwrap();
    assert_eq!(
        sys.print(&s),
        "A(-0.8469295120109862,1.2956338048280482,-0.994252273343867,0.038854821323762,-1.9803386956216324,1.1080323478649259)"
    );
}

#[test]
fn printed_numbers_follow_the_display_rule() {
    let sys = lsystem::parse("ω : A(1.0, 0.1, -0, 1e21, 0.0000001, 2.50, 1/3)\n").unwrap();
    let s = sys.derive(Some(0), 0, &Limits::default()).unwrap();
    assert_eq!(sys.print(&s), "A(1,0.1,-0,1000000000000000000000,0.0000001,2.5,0.3333333333333333)");
}

#[test]
fn continuing_from_printed_text_equals_deriving_further() {
    for name in ["binary-tree", "honda", "growing-tree", "crocus", "abop-1.24f"] {
        let sys = lsystem::parse(&preset(name)).unwrap();
        let l = Limits::default();
        let s3 = sys.print(&sys.derive(Some(3), 0, &l).unwrap());
        let cont = sys.with_axiom(&s3).unwrap();
        let a = cont.print(&cont.derive(Some(2), 0, &l).unwrap());
        let b = sys.print(&sys.derive(Some(5), 0, &l).unwrap());
        assert_eq!(a, b, "{name}");
    }
}

#[test]
fn seeds_table_notation_parses_as_written() {
    // The table rows of the Eurographics 2002 tutorial "Modeling and Rendering of
    // Synthetic Plants", with its '::=' arrows (the braces of the set notation dropped).
    for (rules, n, delta, axiom) in [
        ("F ::= F[+F][F]F", 5, "25,7°", "F"),
        ("F ::= FF-[F+F+F][+F-F-F]", 4, "22,5°", "F"),
        ("X ::= F[+X][X]FX, F ::= FF", 7, "25,7°", "X"),
    ] {
        let delta = delta.replace(',', ".");
        let src = format!("n = {n}\nδ = {delta}\nw : {axiom}\n{}\n", rules.replace(", ", "\n"));
        let sys = lsystem::parse(&src).unwrap_or_else(|e| panic!("{rules}: {e}"));
        assert!(sys.derive(None, 0, &Limits::default()).unwrap().len() > 100);
    }
    // Row (d) lost a '[' in the OCR: it parses and derives, and the turtle reports it.
    let sys = lsystem::parse("n = 2\nw : X\nX ::= F[X]+X]+F[+FX]-X\nF ::= FF\n").unwrap();
    let s = sys.derive(None, 0, &Limits::default()).unwrap();
    let err = lsystem::interpret(&sys, &s, &Default::default()).unwrap_err();
    assert!(err.to_string().contains("unbalanced brackets"), "{err}");
}

#[test]
fn a_system_knows_whether_its_derivation_depends_on_the_seed() {
    let plain = lsystem::parse("ω : A\np1 : A → F[+A][-A]A").unwrap();
    let stochastic = lsystem::parse("ω : A\np1 : A →(0.5) F[+A]A\np2 : A →(0.5) F[-A]A").unwrap();
    let drawn = lsystem::parse("ω : A(1)\np1 : A(x) → F(rand(x))A(x)").unwrap();
    assert!(!plain.is_random());
    assert!(stochastic.is_random() && drawn.is_random());
    // What it says holds: the plain system derives the same string under any seed, the
    // others do not (over a few seeds).
    let derive = |s: &LSystem, seed| s.print(&s.derive(Some(6), seed, &Limits::default()).unwrap());
    assert!((1..8).all(|seed| derive(&plain, seed) == derive(&plain, 0)));
    for s in [&stochastic, &drawn] {
        assert!((1..8).any(|seed| derive(s, seed) != derive(s, 0)));
    }
    // The bundled brush presets but the stochastic ones share one derivation per step.
    for (name, rules) in treesketch_core::grow::PRESETS {
        let sys = lsystem::parse(rules).unwrap();
        assert_eq!(sys.is_random(), rules.contains("→(") || rules.contains("rand("), "{name}");
    }
}
