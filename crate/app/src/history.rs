//! Undo and redo as document snapshots.
//!
//! Documents are small (strokes of a few hundred points), so a snapshot per edit is
//! simpler and more robust than inverse operations; the history is capped.

use treesketch_core::Document;

/// Most undo steps kept.
pub const LIMIT: usize = 200;

/// Undo and redo stacks of whole documents.
#[derive(Default)]
pub struct History {
    undo: Vec<Document>,
    redo: Vec<Document>,
}

impl History {
    /// Records `before` as the state to return to; clears redo.
    pub fn push(&mut self, before: Document) {
        if self.undo.len() >= LIMIT {
            self.undo.remove(0);
        }
        self.undo.push(before);
        self.redo.clear();
    }

    /// Steps back: returns the document to show, storing `current` for redo.
    pub fn undo(&mut self, current: Document) -> Option<Document> {
        let prev = self.undo.pop()?;
        self.redo.push(current);
        Some(prev)
    }

    /// Steps forward again.
    pub fn redo(&mut self, current: Document) -> Option<Document> {
        let next = self.redo.pop()?;
        self.undo.push(current);
        Some(next)
    }

    /// Whether there is anything to undo.
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// Whether there is anything to redo.
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(seed: u64) -> Document {
        Document { seed, ..Document::default() }
    }

    #[test]
    fn undo_redo_round_trip() {
        let mut h = History::default();
        h.push(doc(0));
        h.push(doc(1));
        let cur = doc(2);
        let a = h.undo(cur.clone()).unwrap();
        assert_eq!(a.seed, 1);
        let b = h.undo(a).unwrap();
        assert_eq!(b.seed, 0);
        assert!(!h.can_undo());
        let c = h.redo(b).unwrap();
        assert_eq!(c.seed, 1);
        h.push(doc(9));
        assert!(!h.can_redo(), "a new edit clears redo");
    }

    #[test]
    fn capped() {
        let mut h = History::default();
        for i in 0..(LIMIT as u64 + 10) {
            h.push(doc(i));
        }
        let mut cur = doc(999);
        let mut n = 0;
        while let Some(d) = h.undo(cur.clone()) {
            cur = d;
            n += 1;
        }
        assert_eq!(n, LIMIT);
        assert_eq!(cur.seed, 10);
    }
}
