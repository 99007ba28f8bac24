//! Scan read, placement and automatic trace: any bytes, read as a point cloud (text or
//! PLY) of at most 20,000 points and, when they read and place, traced and finished.
//! Each stage must return a result or a typed error; never panic, overflow or hang.
#![no_main]

use libfuzzer_sys::fuzz_target;
use treesketch_core::Document;
use treesketch_core::scan::{self, TraceSettings, Up};

fuzz_target!(|data: &[u8]| {
    let Ok(raw) = scan::read_cloud(data, 20_000) else { return };
    let up = if data.first().is_some_and(|b| b & 1 == 1) { Up::Y } else { Up::Z };
    let Ok(cloud) = scan::place(&raw, up) else { return };
    let doc = Document::default();
    let settings = TraceSettings { max_samples: 20_000, ..TraceSettings::default() };
    if let Ok(mut traced) = scan::trace_auto(&cloud.points, &settings, &doc.settings) {
        let _ = scan::finish_traced(&mut traced, &doc, &cloud.points);
    }
});
