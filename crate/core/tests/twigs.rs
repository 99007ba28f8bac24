//! Twigs grown on drawn branches (`core::grow::twigs`): they fill the crown, stay inside
//! the swept hull and clear of the limbs, count in the pipe model so trunks come out
//! slender, are seeded, and can be turned off per document and per stroke.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use glam::Vec3;
use treesketch_core::document::{Document, Tool, Twigs};
use treesketch_core::error::{Error, GrowError};
use treesketch_core::geom::point_segment_distance_3d;
use treesketch_core::grow::twigs::{CLEARANCE, MAX_TWIGS};
use treesketch_core::lift::{Lifter, MARGIN_FRACTION};
use treesketch_core::skeleton::{Skeleton, Source, polyline_length, radius_at};

#[path = "support/documents.rs"]
mod documents;
use documents::documents;

fn skeleton(doc: &Document) -> Skeleton {
    treesketch_core::build(doc).unwrap().skeleton
}

/// Height of a trunk (vertical extent of its axis) over its base diameter.
fn slenderness(s: &Skeleton, trunk: usize) -> f32 {
    let b = &s.branches[trunk];
    let (lo, hi) = b.points.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| (lo.min(p.y), hi.max(p.y)));
    (hi - lo) / (2.0 * b.radii[0])
}

#[test]
fn trunks_are_slender_and_limbs_thinner_than_trunks() {
    for (name, doc) in documents() {
        let s = skeleton(&doc);
        let trunks: Vec<usize> = (0..s.branches.len()).filter(|&i| s.branches[i].parent.is_none()).collect();
        assert!(!trunks.is_empty(), "{name}");
        for &t in &trunks {
            let ratio = slenderness(&s, t);
            assert!((30.0..=80.0).contains(&ratio), "{name}: trunk {t} height / base diameter {ratio:.1}");
        }
        // Drawn limbs on the trunks: the child's base over the trunk's radius where it leaves.
        let mut ratios: Vec<f32> = s
            .branches
            .iter()
            .filter(|b| b.source == Source::Drawn && b.parent.is_some_and(|p| trunks.contains(&p)))
            .map(|b| b.radii[0] / radius_at(&s.branches[b.parent.unwrap()], b.attach.t))
            .collect();
        ratios.sort_by(f32::total_cmp);
        if let Some(&median) = ratios.get(ratios.len() / 2) {
            assert!(median <= 0.8, "{name}: limb / trunk radius median {median:.2}");
        }
    }
}

#[test]
fn every_drawn_branch_grows_twigs_inside_the_hull() {
    for (name, doc) in documents() {
        let lifter = Lifter::from_document(&doc).unwrap();
        let hull = lifter.hull();
        let s = skeleton(&doc);
        let twigs = s.branches.iter().filter(|b| b.source == Source::Twig).count();
        // Drawn with the branch tool (brush strokes grow their own laterals).
        let drawn: Vec<usize> = (0..s.branches.len())
            .filter(|&i| s.branches[i].stroke.is_some_and(|k| doc.strokes[k].tool == Tool::Branch))
            .collect();
        assert!(twigs >= 5 * drawn.len(), "{name}: {twigs} twigs on {} drawn branches", drawn.len());
        // Every drawn branch gets laterals, but for the odd one squeezed so close to
        // others that no lateral clears them (at most one in fifty).
        let long: Vec<usize> =
            drawn.iter().copied().filter(|&d| polyline_length(&s.branches[d].points) >= 0.3).collect();
        let bare: Vec<usize> = long
            .iter()
            .copied()
            .filter(|&d| !s.branches.iter().any(|b| b.parent == Some(d) && b.source == Source::Twig))
            .collect();
        assert!(
            bare.len() * 50 <= long.len(),
            "{name}: drawn branches {bare:?} of {} have no twig",
            long.len()
        );
        for (i, b) in s.branches.iter().enumerate().filter(|(_, b)| b.source == Source::Twig) {
            for &p in &b.points {
                assert!(hull.excess(p) <= 1e-4, "{name}: twig {i} leaves the hull by {}", hull.excess(p));
            }
            assert_eq!(b.order, s.branches[b.parent.unwrap()].order + 1);
        }
    }
}

#[test]
fn first_level_twigs_do_not_pass_through_limbs() {
    for (name, doc) in documents() {
        let lifter = Lifter::from_document(&doc).unwrap();
        let clearance = CLEARANCE * lifter.hull().margin() / MARGIN_FRACTION;
        let s = skeleton(&doc);
        let limbs: Vec<(Vec3, Vec3, usize)> = s
            .branches
            .iter()
            .enumerate()
            .filter(|(_, b)| b.source == Source::Drawn)
            .flat_map(|(i, b)| b.points.windows(2).map(move |w| (w[0], w[1], i)))
            .collect();
        let mut checked = 0;
        for b in s.branches.iter().filter(|b| b.source == Source::Twig) {
            let parent = b.parent.unwrap();
            if s.branches[parent].source != Source::Drawn {
                continue;
            }
            // The limbs meeting the parent at its forks are near its laterals there.
            let grandparent = s.branches[parent].parent;
            let adjacent =
                |li: usize| li == parent || Some(li) == grandparent || s.branches[li].parent == Some(parent);
            let n = b.points.len();
            for &p in &b.points[n / 4..] {
                for &(a, c, li) in &limbs {
                    if !adjacent(li) {
                        let d = point_segment_distance_3d(p, a, c);
                        assert!(d >= clearance * 0.999, "{name}: a twig passes {d} m from limb {li}");
                    }
                }
            }
            checked += 1;
        }
        assert!(checked > 0, "{name}");
    }
}

#[test]
fn twigs_are_seeded() {
    let (_, doc) = documents().remove(0);
    let a = skeleton(&doc);
    assert_eq!(a, skeleton(&doc), "deterministic");
    let other = skeleton(&Document { seed: doc.seed + 1, ..doc.clone() });
    let twig_points = |s: &Skeleton| -> Vec<Vec3> {
        s.branches.iter().filter(|b| b.source == Source::Twig).flat_map(|b| b.points.clone()).collect()
    };
    assert_ne!(twig_points(&a), twig_points(&other), "another seed, other twigs");
}

#[test]
fn twigs_turn_off_per_document_and_per_stroke_and_count_in_the_pipe_model() {
    let (_, mut doc) = documents().remove(0);
    let with = skeleton(&doc);
    doc.settings.twigs.enabled = false;
    let without = skeleton(&doc);
    assert!(without.branches.iter().all(|b| b.source == Source::Drawn));
    // The twigs' pipes thicken the trunk: with the same drawn tips, more tips below.
    doc.settings.twigs.enabled = true;
    doc.settings.tip_radius = doc.settings.twig_radius;
    let thin_tips = skeleton(&doc);
    assert!(thin_tips.branches[0].radii[0] > without.branches[0].radii[0] * 1.5);
    // The pipe model at every base: r_p ≥ (Σ r_c²)^½ over the children, but for the
    // allometry's rule that a child never starts thicker than 95 % of its parent where
    // it leaves (a child scaled down by it takes its own children's pipes with it).
    for (i, b) in with.branches.iter().enumerate() {
        let kids: f32 =
            with.branches.iter().filter(|c| c.parent == Some(i)).map(|c| c.radii[0].powi(2)).sum();
        assert!(b.radii[0] >= 0.95 * kids.sqrt() * 0.999, "branch {i}: {} {:?} {kids}", b.radii[0], b.source);
    }
    // One stroke opts out: its branch stays bare, the others do not.
    doc.strokes[1].twigs = Some(false);
    let s = skeleton(&doc);
    let branch_of = |stroke: usize| s.branches.iter().position(|b| b.stroke == Some(stroke)).unwrap();
    let (off, on) = (branch_of(1), branch_of(2));
    assert!(!s.branches.iter().any(|b| b.parent == Some(off) && b.source == Source::Twig));
    assert!(s.branches.iter().any(|b| b.parent == Some(on) && b.source == Source::Twig));
    let back = Document::from_json(&doc.to_json()).unwrap();
    assert_eq!(back.strokes[1].twigs, Some(false));
}

#[test]
fn runaway_twig_settings_are_refused() {
    let (_, mut doc) = documents().pop().unwrap();
    doc.settings.twigs = Twigs { density: 40.0, orders: 3, length_ratio: 1.0, ..Twigs::default() };
    match treesketch_core::build(&doc) {
        Err(Error::Grow(GrowError::TooManyTwigs { count, limit })) => {
            assert_eq!(limit, MAX_TWIGS);
            assert!(count > limit);
        }
        other => panic!("expected TooManyTwigs, got {:?}", other.map(|b| b.skeleton.branches.len())),
    }
    assert!(Document::from_json(r#"{"settings":{"twigs":{"orders":4}}}"#).is_err());
    assert!(Document::from_json(r#"{"settings":{"twigs":{"density":-1}}}"#).is_err());
}
