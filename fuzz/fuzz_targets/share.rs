//! Share links: any bytes, written in base64url after `doc=` as a link's fragment would
//! carry them, read back as a document (inflated within its limit, parsed, validated).
//! Reading must return a document or an error, never panic; a document read so must
//! give a link of its own that reads back as the same document.
#![no_main]

use libfuzzer_sys::fuzz_target;
use treesketch_core::share::{PREFIX, fragment, from_fragment};

const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";

/// `doc=` and `data` in base64url without padding (RFC 4648 §5).
fn link(data: &[u8]) -> String {
    let mut out = String::from(PREFIX);
    for chunk in data.chunks(3) {
        let b = [chunk[0], chunk.get(1).copied().unwrap_or(0), chunk.get(2).copied().unwrap_or(0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..=chunk.len() {
            out.push(char::from(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize]));
        }
    }
    out
}

fuzz_target!(|data: &[u8]| {
    let Ok(doc) = from_fragment(&link(data)) else { return };
    // A document too large for a link is refused when shared; any other is carried whole.
    if let Ok(again) = fragment(&doc) {
        assert_eq!(from_fragment(&again).as_ref(), Ok(&doc), "a shared document reads back the same");
    }
});
