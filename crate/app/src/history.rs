//! Undo and redo as document snapshots that share their strokes, bounded by bytes.
//!
//! Each step keeps the whole document but for its strokes, and the strokes as shared
//! references: a stroke equal to the one at the same place in the step recorded before
//! (or after, on the other stack) is the same allocation. Most edits add, remove or
//! change one stroke, so a step costs a pointer per stroke plus the strokes it changed,
//! instead of a copy of every point; a snapshot per step is still simpler and more
//! robust than inverse operations. The history holds at most [`LIMIT`] steps and
//! [`BYTE_LIMIT`] bytes of what only it holds (strokes, operations, text), estimated from
//! lengths; the oldest steps go first.

use std::sync::Arc;

use treesketch_core::{Document, Stroke};

/// Most undo steps kept.
pub const LIMIT: usize = 200;

/// Most bytes the undo and redo steps hold together (see the module docs).
pub const BYTE_LIMIT: usize = 64 << 20;

/// One recorded document: everything but the strokes, and the strokes shared.
struct Step {
    rest: Document,
    strokes: Vec<Arc<Stroke>>,
}

impl Step {
    fn into_document(self) -> Document {
        let mut doc = self.rest;
        doc.strokes = self.strokes.into_iter().map(Arc::unwrap_or_clone).collect();
        doc
    }
}

/// Estimated heap bytes of a stroke (its points, pressures, rule text and parameters).
fn stroke_bytes(s: &Stroke) -> usize {
    std::mem::size_of::<Stroke>()
        + s.points.len() * std::mem::size_of::<[f32; 2]>()
        + s.pressure.as_ref().map_or(0, |p| p.len() * 4)
        + s.lsystem.as_ref().map_or(0, String::len)
        + s.params.keys().map(|k| k.len() + 40).sum::<usize>()
}

/// Estimated bytes a step holds besides its strokes' points: the document without its
/// strokes (operations serialised as the file writes them) and a pointer per stroke.
fn rest_bytes(rest: &Document, strokes: usize) -> usize {
    let operations = if rest.operations.is_empty() { 0 } else { rest.to_json().len() };
    std::mem::size_of::<Document>() + operations + strokes * std::mem::size_of::<Arc<Stroke>>()
}

/// Undo and redo stacks of documents.
#[derive(Default)]
pub struct History {
    undo: Vec<Step>,
    redo: Vec<Step>,
    /// Estimated bytes held: each step's [`rest_bytes`], and each stroke allocation
    /// once.
    bytes: usize,
}

impl History {
    /// Records `before` as the state to return to; clears redo.
    pub fn push(&mut self, before: Document) {
        for step in std::mem::take(&mut self.redo) {
            self.release(step);
        }
        let step = self.record(before, true);
        self.undo.push(step);
        while self.undo.len() > LIMIT || (self.bytes > BYTE_LIMIT && self.undo.len() > 1) {
            let oldest = self.undo.remove(0);
            self.release(oldest);
        }
    }

    /// Steps back: returns the document to show, storing `current` for redo.
    pub fn undo(&mut self, current: Document) -> Option<Document> {
        let prev = self.undo.pop()?;
        let step = self.record(current, false);
        self.redo.push(step);
        Some(self.take(prev))
    }

    /// Steps forward again.
    pub fn redo(&mut self, current: Document) -> Option<Document> {
        let next = self.redo.pop()?;
        let step = self.record(current, true);
        self.undo.push(step);
        Some(self.take(next))
    }

    /// Whether there is anything to undo.
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// Whether there is anything to redo.
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// Estimated bytes the history holds (see the module docs).
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    /// A step for `doc`, its strokes shared with the step on top of the undo stack (or
    /// of the redo stack when `undo_side` is false, falling back to the other) where
    /// they are equal.
    fn record(&mut self, mut doc: Document, undo_side: bool) -> Step {
        let (near, far) = if undo_side { (&self.undo, &self.redo) } else { (&self.redo, &self.undo) };
        let neighbours: Vec<&[Arc<Stroke>]> =
            [near.last(), far.last()].into_iter().flatten().map(|s| s.strokes.as_slice()).collect();
        let mut added = 0;
        let strokes: Vec<Arc<Stroke>> = std::mem::take(&mut doc.strokes)
            .into_iter()
            .enumerate()
            .map(|(i, s)| {
                let shared = neighbours.iter().find_map(|n| n.get(i).filter(|a| ***a == s));
                match shared {
                    Some(a) => Arc::clone(a),
                    None => {
                        added += stroke_bytes(&s);
                        Arc::new(s)
                    }
                }
            })
            .collect();
        self.bytes += added + rest_bytes(&doc, strokes.len());
        Step { rest: doc, strokes }
    }

    /// Drops a step, counting off what only it held.
    fn release(&mut self, step: Step) {
        let _ = self.take(step);
    }

    /// The document of a step leaving the history, its bytes counted off.
    fn take(&mut self, step: Step) -> Document {
        let only_here: usize =
            step.strokes.iter().filter(|a| Arc::strong_count(a) == 1).map(|a| stroke_bytes(a)).sum();
        self.bytes = self.bytes.saturating_sub(only_here + rest_bytes(&step.rest, step.strokes.len()));
        step.into_document()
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

    fn stroke(points: usize, k: usize) -> Stroke {
        Stroke { points: (0..points).map(|i| [i as f32, k as f32]).collect(), ..Stroke::default() }
    }

    #[test]
    fn strokes_drawn_one_by_one_are_stored_once_and_come_back_equal() {
        let mut h = History::default();
        let mut d = Document::default();
        let mut states = Vec::new();
        for k in 0..100 {
            states.push(d.clone());
            h.push(d.clone());
            d.strokes.push(stroke(1000, k));
        }
        // 100 steps of up to 99 strokes of 1000 points: about 80 MB as whole copies,
        // each stroke once here.
        let points_once = 99 * 1000 * 8;
        assert!(h.bytes() >= points_once && h.bytes() < 2 * points_once, "{} bytes", h.bytes());
        // Undo all the way and redo all the way: every state comes back as it was.
        for want in states.iter().rev() {
            d = h.undo(d).unwrap();
            assert_eq!(&d, want);
        }
        assert!(!h.can_undo());
        for want in states.iter().skip(1) {
            d = h.redo(d).unwrap();
            assert_eq!(&d, want);
        }
        assert!(h.bytes() < 2 * points_once, "{} bytes after undo and redo", h.bytes());
    }

    #[test]
    fn bounded_by_bytes_oldest_first() {
        let mut h = History::default();
        // Each step a different 1M-point stroke (8 MB): the oldest go once past the limit.
        for k in 0..20 {
            h.push(Document { strokes: vec![stroke(1 << 20, k)], ..Document::default() });
            assert!(h.bytes() <= BYTE_LIMIT, "{} bytes", h.bytes());
        }
        let mut kept = 0;
        let mut cur = Document::default();
        while let Some(d) = h.undo(cur.clone()) {
            kept += 1;
            cur = d;
        }
        assert!((6..=8).contains(&kept), "{kept} steps kept");
        // The oldest kept is the stroke pushed 20 − kept steps in.
        assert_eq!(cur.strokes[0].points[0], [0.0, (20 - kept) as f32]);
        // A step larger than the limit alone is still kept (the last edit can be undone).
        let mut h = History::default();
        h.push(Document { strokes: vec![stroke(10 << 20, 0)], ..Document::default() });
        assert!(h.can_undo());
    }
}
