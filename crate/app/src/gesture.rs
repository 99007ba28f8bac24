//! Gestures drawn with the branch tool: a scribble over a branch erases it, with every
//! branch that grows from it, as in Okabe, Owada & Igarashi 2005 ("Interactive design of
//! botanical trees using freehand sketches and example-based editing"), where the person
//! "scribbles over a branch" to delete it.
//!
//! A scribble is told from a branch by its shape alone, before anything is lifted: the
//! path is resampled every [`STEP`] pixels (so the pointer's jitter does not count) and
//! must turn back on itself — a turn of more than [`TURN_DEGREES`] between successive
//! steps — at least [`TURNS`] times, and be at least [`LENGTH_RATIO`] times longer than
//! the diagonal of its bounds. A branch stroke is smooth and about as long as its
//! bounds, so even a wavy one is neither.

/// Resampling step, pixels.
pub const STEP: f32 = 6.0;
/// A turn sharper than this between two resampled steps is a reversal, degrees.
pub const TURN_DEGREES: f32 = 120.0;
/// Reversals a scribble has at least.
pub const TURNS: usize = 3;
/// A scribble's path is at least this many times its bounds' diagonal.
pub const LENGTH_RATIO: f32 = 2.5;

/// The path resampled every [`STEP`] pixels of its length (its first point, then one
/// point each time the path has run `STEP` further): what [`is_scribble`] judges, and
/// the points that vote on what a scribble covers.
pub fn samples(points: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let mut out = Vec::with_capacity(points.len());
    let Some(&first) = points.first() else { return out };
    out.push(first);
    let mut last = first;
    for &p in &points[1..] {
        if !(p[0].is_finite() && p[1].is_finite()) {
            continue;
        }
        let d = (p[0] - last[0]).hypot(p[1] - last[1]);
        if d >= STEP {
            out.push(p);
            last = p;
        }
    }
    out
}

/// Whether the pointer path `points` (pixels) is a scribble (see the module docs).
pub fn is_scribble(points: &[[f32; 2]]) -> bool {
    let q = samples(points);
    if q.len() < TURNS + 2 {
        return false;
    }
    let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
    let mut length = 0.0f32;
    for w in q.windows(2) {
        length += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
    }
    for p in &q {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let diagonal = (hi[0] - lo[0]).hypot(hi[1] - lo[1]).max(1.0);
    let cos_turn = TURN_DEGREES.to_radians().cos();
    let turns = q
        .windows(3)
        .filter(|w| {
            let a = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
            let b = [w[2][0] - w[1][0], w[2][1] - w[1][1]];
            let (la, lb) = (a[0].hypot(a[1]), b[0].hypot(b[1]));
            la > 0.0 && lb > 0.0 && (a[0] * b[0] + a[1] * b[1]) / (la * lb) < cos_turn
        })
        .count();
    turns >= TURNS && length >= LENGTH_RATIO * diagonal
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A zigzag of `n` strokes `width` wide, moving `advance` along per stroke, sampled
    /// every pixel.
    fn zigzag(n: usize, width: f32, advance: f32) -> Vec<[f32; 2]> {
        let mut out = Vec::new();
        for i in 0..n {
            let (x0, x1) = if i % 2 == 0 { (0.0, width) } else { (width, 0.0) };
            for k in 0..=width as usize {
                let t = k as f32 / width;
                out.push([300.0 + x0 + (x1 - x0) * t, 300.0 + advance * (i as f32 + t)]);
            }
        }
        out
    }

    #[test]
    fn a_zigzag_is_a_scribble() {
        assert!(is_scribble(&zigzag(6, 60.0, 4.0)));
        assert!(is_scribble(&zigzag(4, 40.0, 2.0)));
        // Two passes are not enough.
        assert!(!is_scribble(&zigzag(2, 60.0, 4.0)));
    }

    #[test]
    fn branches_are_not_scribbles() {
        // Straight, curved, and a wavy branch that bends a few times.
        let straight: Vec<[f32; 2]> = (0..200).map(|i| [400.0, 560.0 - i as f32 * 2.0]).collect();
        let curved: Vec<[f32; 2]> = (0..100)
            .map(|i| (i as f32 * 0.02).sin_cos())
            .map(|(s, c)| [400.0 + 200.0 * s, 500.0 - 200.0 * c])
            .collect();
        let wavy: Vec<[f32; 2]> =
            (0..300).map(|i| [300.0 + i as f32, 300.0 + 20.0 * (i as f32 * 0.05).sin()]).collect();
        for (name, p) in [("straight", straight), ("curved", curved), ("wavy", wavy)] {
            assert!(!is_scribble(&p), "{name}");
        }
        // Too short to say, and not a number.
        assert!(!is_scribble(&[[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]]));
        assert!(!is_scribble(&[[f32::NAN, 0.0]; 40]));
        assert!(!is_scribble(&[]));
    }

    #[test]
    fn jitter_is_not_a_turn() {
        // A straight stroke with a pixel of jitter at every sample.
        let jittery: Vec<[f32; 2]> =
            (0..400).map(|i| [200.0 + i as f32, 300.0 + if i % 2 == 0 { 1.0 } else { -1.0 }]).collect();
        assert!(!is_scribble(&jittery));
    }
}
