//! Example documents bundled into the app (the same files as `static/examples/`).

/// `(name, document JSON)` for every bundled example.
pub const EXAMPLES: &[(&str, &str)] = &[
    ("oak", include_str!("../../../static/examples/oak.json")),
    ("grown (L-system brush)", include_str!("../../../static/examples/grown.json")),
    ("twin-birches", include_str!("../../../static/examples/twin-birches.json")),
    ("pine", include_str!("../../../static/examples/pine.json")),
    ("side-view", include_str!("../../../static/examples/side-view.json")),
    ("minimal", include_str!("../../../static/examples/minimal.json")),
];

/// The JSON of a bundled example by name, or by its file's name (`"grown"` for
/// `"grown (L-system brush)"`).
pub fn example(name: &str) -> Option<&'static str> {
    let short = |n: &str| n.split(" (").next().unwrap_or(n).to_owned();
    EXAMPLES.iter().find(|(n, _)| *n == name || short(n) == name).map(|(_, json)| *json)
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_example_builds() {
        for (name, json) in super::EXAMPLES {
            let doc = treesketch_core::Document::from_json(json).unwrap_or_else(|e| panic!("{name}: {e}"));
            treesketch_core::build(&doc).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn examples_are_found_by_name_or_file_name() {
        let grown = super::example("grown (L-system brush)").unwrap();
        assert_eq!(super::example("grown"), Some(grown));
        assert_eq!(super::example("oak"), Some(include_str!("../../../static/examples/oak.json")));
        assert_eq!(super::example("grown (L-system"), None);
        assert_eq!(super::example("maple"), None);
    }
}
