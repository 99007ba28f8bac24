//! Fuzz target: any text through the L-system parser; what parses is derived under small
//! limits and interpreted. Nothing may panic, hang or exhaust memory.
#![no_main]

use libfuzzer_sys::fuzz_target;
use treesketch_core::lsystem::{self, InterpretSettings, Limits};

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else { return };
    let Ok(sys) = lsystem::parse(src) else { return };
    let limits = Limits { max_modules: 20_000, max_params: 40_000, max_steps: 50, max_work: 200_000 };
    let steps = sys.steps().map(|n| n.min(6));
    let Ok(s) = sys.derive(steps.or(Some(3)), 7, &limits) else { return };
    let printed = sys.print(&s);
    // What a derivation prints must parse back as an axiom and print the same.
    let again = sys.with_axiom(&printed).expect("printed text parses");
    let s2 = again.derive(Some(0), 0, &limits).expect("axiom derives");
    assert_eq!(again.print(&s2), printed);
    let _ = lsystem::interpret(&sys, &s, &InterpretSettings::default());
});
