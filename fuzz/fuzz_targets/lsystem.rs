//! L-system parse, derive and interpret: any bytes, read as rules (lossy UTF-8), derived
//! a few steps within tight limits and interpreted. Each must return a value or an
//! error; never panic or overflow.
#![no_main]

use libfuzzer_sys::fuzz_target;
use treesketch_core::lsystem::{self, InterpretSettings, Limits};

fuzz_target!(|data: &[u8]| {
    // The first byte picks the step count and the seed, the rest are the rules.
    let Some((&knobs, rules)) = data.split_first() else { return };
    let text = String::from_utf8_lossy(rules);
    let Ok(sys) = lsystem::parse(&text) else { return };
    let limits = Limits { max_modules: 20_000, max_params: 40_000, max_steps: 16, max_work: 200_000 };
    let steps = Some(u32::from(knobs & 0x0f));
    let Ok(derived) = sys.derive(steps, u64::from(knobs >> 4), &limits) else { return };
    let _ = sys.print(&derived);
    let _ = lsystem::interpret(&sys, &derived, &InterpretSettings::default());
});
