//! Property tests (proptest): printing and parsing round-trip, derivation continues
//! exactly from printed text, the parser never panics, the turtle's skeleton invariants.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;
use treesketch_core::lsystem::{self, InterpretSettings, Limits};

/// A module symbol (no brackets: those get their own strategy).
fn symbol() -> impl Strategy<Value = char> {
    prop::sample::select(vec![
        'A', 'B', 'C', 'F', 'f', 'X', '+', '-', '&', '^', '/', '\\', '!', '~', 'L', '0', '1',
    ])
}

/// An expression over the formals `names` (no division, so values stay finite for the
/// few steps derived).
fn expr(names: Vec<&'static str>) -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        (0u32..20).prop_map(|v| v.to_string()),
        (0u32..100).prop_map(|v| format!("{}.{}", v / 10, v % 10)),
        prop::sample::select(if names.is_empty() { vec!["1"] } else { names.clone() }).prop_map(String::from),
    ];
    leaf.prop_recursive(3, 12, 2, |inner| {
        prop_oneof![
            (inner.clone(), prop::sample::select(vec!["+", "-", "*"]), inner.clone())
                .prop_map(|(a, op, b)| format!("({a}{op}{b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("min({a},{b})")),
            inner.clone().prop_map(|a| format!("abs({a})")),
            inner.prop_map(|a| format!("-{a}")),
        ]
    })
}

/// A successor: modules with 0..=2 parameters whose expressions use `names`.
fn successor(names: Vec<&'static str>) -> impl Strategy<Value = String> {
    let module = (symbol(), prop::collection::vec(expr(names), 0..=2))
        .prop_map(|(c, ps)| if ps.is_empty() { c.to_string() } else { format!("{c}({})", ps.join(",")) })
        .boxed();
    let item = prop_oneof![
        4 => module.clone(),
        1 => prop::collection::vec(module, 1..3).prop_map(|ms| format!("[{}]", ms.concat())),
    ];
    prop::collection::vec(item, 1..6).prop_map(|v| v.concat())
}

/// A deterministic parametric L-system (no rand, no probabilities), with optional left
/// and right contexts (a right context may hold a bracket).
fn system() -> impl Strategy<Value = String> {
    let ctx = prop_oneof![
        2 => Just(String::new()),
        1 => symbol().prop_map(|c| c.to_string()),
        1 => (symbol(), symbol()).prop_map(|(a, b)| format!("{a}{b}")),
    ];
    let rctx = prop_oneof![
        2 => Just(String::new()),
        1 => symbol().prop_map(|c| c.to_string()),
        1 => (symbol(), symbol()).prop_map(|(a, b)| format!("[{a}]{b}")),
    ];
    let prod = (symbol(), 0usize..=2, any::<bool>(), 0u32..10, ctx, rctx).prop_flat_map(
        |(c, arity, cond, k, left, right)| {
            let names: Vec<&'static str> = ["x", "y"][..arity].to_vec();
            successor(names.clone()).prop_map(move |succ| {
                let params = if arity == 0 { String::new() } else { format!("({})", names.join(",")) };
                let condition = if cond && arity > 0 { format!(" : x < {k}") } else { String::new() };
                let l = if left.is_empty() { String::new() } else { format!("{left} < ") };
                let r = if right.is_empty() { String::new() } else { format!(" > {right}") };
                format!("{l}{c}{params}{r}{condition} → {succ}\n")
            })
        },
    );
    (successor(vec![]), prop::collection::vec(prod, 1..5))
        .prop_map(|(axiom, prods)| format!("#ignore + -\nω : {axiom}\n{}", prods.concat()))
}

/// Any finite f64, with the awkward ones (±0, subnormal, huge) well represented.
fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<u64>().prop_map(f64::from_bits).prop_filter("finite", |v| v.is_finite()),
        prop::sample::select(vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1e-300,
            5e-324,
            f64::MAX,
            f64::MIN_POSITIVE,
            1e21
        ]),
        (-1000i32..1000).prop_map(f64::from),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn printed_strings_parse_back_to_themselves(
        mods in prop::collection::vec((symbol(), prop::collection::vec(finite(), 0..4)), 0..40)
    ) {
        let text: String = mods
            .iter()
            .map(|(c, ps)| {
                if ps.is_empty() {
                    c.to_string()
                } else {
                    format!("{c}({})", ps.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(","))
                }
            })
            .collect();
        let sys = lsystem::parse(&format!("ω : {text}\n")).unwrap();
        let s = sys.derive(Some(0), 0, &Limits::default()).unwrap();
        prop_assert_eq!(sys.print(&s), text.clone());
        // The values are bit-identical, not just equal (−0 stays −0).
        let got: Vec<u64> = sys.modules(&s).flat_map(|(_, p)| p.iter().map(|v| v.to_bits())).collect();
        let want: Vec<u64> = mods.iter().flat_map(|(_, p)| p.iter().map(|v| v.to_bits())).collect();
        prop_assert_eq!(got, want);
    }

    #[test]
    fn derive_print_parse_derive_round_trips(src in system(), n in 0u32..3, m in 0u32..3) {
        let sys = lsystem::parse(&src).unwrap();
        let limits = Limits { max_modules: 200_000, max_params: 400_000, ..Limits::default() };
        let (Ok(a), Ok(full)) = (sys.derive(Some(n), 0, &limits), sys.derive(Some(n + m), 0, &limits)) else {
            return Ok(()); // over the limit: nothing to compare
        };
        let printed = sys.print(&a);
        let cont = sys.with_axiom(&printed).unwrap();
        prop_assert_eq!(cont.print(&cont.derive(Some(0), 0, &limits).unwrap()), printed.clone());
        let b = cont.derive(Some(m), 0, &limits).unwrap();
        prop_assert_eq!(cont.print(&b), sys.print(&full));
    }

    #[test]
    fn same_seed_same_result(seed in any::<u64>()) {
        let sys = lsystem::parse("n = 4\nω : A(0)\nA(x) →(0.5) F(rand())[+A(x+1)]A(x+uniform(1,2))\nA(x) →(0.5) F(1)A(x)\n").unwrap();
        let a = sys.derive(None, seed, &Limits::default()).unwrap();
        let b = sys.derive(None, seed, &Limits::default()).unwrap();
        prop_assert_eq!(a, b);
    }

    #[test]
    fn parser_never_panics(src in "[ -~\n→ωδ≤]{0,200}") {
        let _ = lsystem::parse(&src);
    }

    #[test]
    fn parser_never_panics_on_near_valid_text(src in system(), cut in 0usize..400, junk in "[()\\[\\]:<>*→,=#/ ]{0,3}") {
        let chars: Vec<char> = src.chars().collect();
        let k = cut.min(chars.len());
        let mutated: String = chars[..k].iter().collect::<String>() + &junk + &chars[k..].iter().collect::<String>();
        if let Ok(sys) = lsystem::parse(&mutated) {
            let limits = Limits { max_modules: 10_000, max_params: 20_000, ..Limits::default() };
            if let Ok(s) = sys.derive(Some(2), 0, &limits) {
                let _ = lsystem::interpret(&sys, &s, &InterpretSettings::default());
            }
        }
    }

    #[test]
    fn skeleton_invariants_hold(src in system(), n in 0u32..4) {
        let sys = lsystem::parse(&src).unwrap();
        let limits = Limits { max_modules: 100_000, max_params: 200_000, ..Limits::default() };
        let Ok(s) = sys.derive(Some(n), 0, &limits) else { return Ok(()) };
        let Ok(t) = lsystem::interpret(&sys, &s, &InterpretSettings::default()) else { return Ok(()) };
        for (i, b) in t.skeleton.branches.iter().enumerate() {
            prop_assert!(b.points.len() >= 2);
            prop_assert_eq!(b.points.len(), b.radii.len());
            prop_assert!(b.points.iter().all(|p| p.is_finite()));
            prop_assert!(b.radii.iter().all(|r| r.is_finite() && *r > 0.0));
            if let Some(p) = b.parent {
                prop_assert!(p < i);
                prop_assert!((0.0..=1.0).contains(&b.attach.t));
            }
        }
        if let Some((lo, hi)) = t.skeleton.bounds() {
            prop_assert!(hi.y - lo.y <= 4.0 + 1e-3);
        }
    }
}
