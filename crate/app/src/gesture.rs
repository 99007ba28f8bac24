//! Gestures drawn with the branch tool: a scribble over a branch erases it, with every
//! branch that grows from it, and a short stroke across a branch cuts it there, as in
//! Okabe, Owada & Igarashi 2005 ("Interactive design of botanical trees using freehand
//! sketches and example-based editing"), where the person "scribbles over a branch" to
//! delete it and draws a stroke across it to cut it.
//!
//! A cut is a slash: at most [`CUT_MAX_PX`] long from end to end, at least
//! [`CUT_MIN_PX`], and straight (its path at most [`CUT_STRAIGHTNESS`] times its
//! chord) ([`is_slash`]); the app then asks that it cross exactly one drawn branch,
//! between [`CUT_FROM`] and `1 − CUT_FROM` of its chord (a new limb starts on its
//! branch and leaves it, so it never crosses it in the middle). A crossing at a vertex
//! shared by two segments counts once.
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

/// Longest chord of a cut, pixels.
pub const CUT_MAX_PX: f32 = 120.0;
/// Shortest chord of a cut, pixels.
pub const CUT_MIN_PX: f32 = 12.0;
/// A cut's path is at most this many times its chord.
pub const CUT_STRAIGHTNESS: f32 = 1.25;
/// A cut crosses its branch at least this far along its chord, and as far from its end.
pub const CUT_FROM: f32 = 0.2;

/// Whether the pointer path `points` (pixels) has a cut's shape (see the module docs).
pub fn is_slash(points: &[[f32; 2]]) -> bool {
    let (Some(a), Some(b)) = (points.first(), points.last()) else { return false };
    let chord = (b[0] - a[0]).hypot(b[1] - a[1]);
    let path: f32 = points.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum();
    chord.is_finite()
        && path.is_finite()
        && (CUT_MIN_PX..=CUT_MAX_PX).contains(&chord)
        && path <= CUT_STRAIGHTNESS * chord
}

/// Where segment `a`→`b` crosses segment `c`→`d`, strictly inside both: the parameters
/// along each, or `None` when they do not cross (or are parallel).
pub fn crossing(a: [f32; 2], b: [f32; 2], c: [f32; 2], d: [f32; 2]) -> Option<(f32, f32)> {
    let r = [b[0] - a[0], b[1] - a[1]];
    let q = [d[0] - c[0], d[1] - c[1]];
    let den = r[0] * q[1] - r[1] * q[0];
    if den.abs() < 1e-9 {
        return None;
    }
    let w = [c[0] - a[0], c[1] - a[1]];
    let t = (w[0] * q[1] - w[1] * q[0]) / den;
    let u = (w[0] * r[1] - w[1] * r[0]) / den;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then_some((t, u))
}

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
    fn a_short_straight_stroke_is_a_slash_and_a_long_or_curved_one_is_not() {
        let line = |len: f32| {
            (0..=10).map(|i| [100.0 + len * i as f32 / 10.0, 200.0 + i as f32]).collect::<Vec<_>>()
        };
        assert!(is_slash(&line(60.0)));
        assert!(!is_slash(&line(200.0)), "too long");
        assert!(!is_slash(&line(5.0)), "too short");
        // A hook: the same chord, a path half as long again.
        let hook: Vec<[f32; 2]> = (0..=20)
            .map(|i| i as f32 / 20.0)
            .map(|t| [100.0 + 60.0 * t, 200.0 - 60.0 * (std::f32::consts::PI * t).sin()])
            .collect();
        assert!(!is_slash(&hook));
        assert!(!is_slash(&[]));
        assert!(!is_slash(&[[f32::NAN, 0.0], [40.0, 0.0]]));
    }

    #[test]
    fn segments_cross_where_they_meet() {
        let (t, u) = crossing([0.0, 0.0], [10.0, 0.0], [4.0, -5.0], [4.0, 5.0]).unwrap();
        assert!((t - 0.4).abs() < 1e-6 && (u - 0.5).abs() < 1e-6);
        assert_eq!(crossing([0.0, 0.0], [10.0, 0.0], [12.0, -5.0], [12.0, 5.0]), None);
        assert_eq!(crossing([0.0, 0.0], [10.0, 0.0], [0.0, 1.0], [10.0, 1.0]), None, "parallel");
    }

    #[test]
    fn jitter_is_not_a_turn() {
        // A straight stroke with a pixel of jitter at every sample.
        let jittery: Vec<[f32; 2]> =
            (0..400).map(|i| [200.0 + i as f32, 300.0 + if i % 2 == 0 { 1.0 } else { -1.0 }]).collect();
        assert!(!is_scribble(&jittery));
    }
}
