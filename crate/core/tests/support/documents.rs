//! The documents the whole-tree tests run on: the bundled examples (the grown one by
//! L-system brushes) and the hand-drawn-like sketches of 7, 29 and 105 strokes.

use treesketch_core::document::Document;

/// Each document with its name.
pub fn documents() -> Vec<(&'static str, Document)> {
    [
        ("oak", include_str!("../../../../static/examples/oak.json")),
        ("grown", include_str!("../../../../static/examples/grown.json")),
        ("twin-birches", include_str!("../../../../static/examples/twin-birches.json")),
        ("pine", include_str!("../../../../static/examples/pine.json")),
        ("side-view", include_str!("../../../../static/examples/side-view.json")),
        ("minimal", include_str!("../../../../static/examples/minimal.json")),
        ("sketch-7", include_str!("../../../../tests/sketches/sketch-7.json")),
        ("sketch-29", include_str!("../../../../tests/sketches/sketch-29.json")),
        ("sketch-105", include_str!("../../../../tests/sketches/sketch-105.json")),
    ]
    .into_iter()
    .map(|(name, text)| (name, Document::from_json(text).expect("a bundled document parses")))
    .collect()
}
