//! Document parse and build: any bytes, read as a document (lossy UTF-8, as a browser
//! hands a page a file's text) and, when they parse, built within a small budget. The
//! build must return, refuse with an error, or build; never panic or overflow.
#![no_main]

use libfuzzer_sys::fuzz_target;
use treesketch_core::Document;
use treesketch_core::pipeline::{Budget, BuildCache, build_incremental};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let Ok(doc) = Document::from_json(&text) else { return };
    let mut cache = BuildCache { budget: Budget::from_bytes(64 << 20), ..BuildCache::default() };
    let _ = build_incremental(&doc, &mut cache);
});
