//! The bark is one surface: each child's tube welded into its parent's
//! (`core::mesh::junction`), checked with `core::mesh::check` after welding vertices by
//! position, over the bundled examples and the hand-drawn-like sketches.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use treesketch_core::document::Document;
use treesketch_core::mesh::{Material, Mesh, check};

#[path = "support/documents.rs"]
mod documents;
use documents::documents;

fn bark(m: &Mesh) -> &[u32] {
    let part = m.part(Material::Bark).expect("a bark part");
    &m.indices[part.indices.start as usize..part.indices.end as usize]
}

#[test]
fn bark_is_closed_two_manifold_and_one_piece_per_trunk() {
    for (name, doc) in documents() {
        let out = treesketch_core::build(&doc).unwrap();
        let m = &out.mesh;
        let trunks = out.skeleton.branches.iter().filter(|b| b.parent.is_none()).count();
        let children = out.skeleton.branches.len() - trunks;
        let welded = check::weld(&m.positions);
        let topo = check::topology(&welded, bark(m));
        eprintln!("{name}: {topo:?}, joints {:?}", m.joints);
        assert!(topo.is_closed_manifold(), "{name}: {topo:?}");
        // Every child either welded or left as its own closed piece: nothing else.
        assert_eq!(m.joints.welded + m.joints.capped, children as u32, "{name}");
        assert_eq!(topo.components, trunks + m.joints.capped as usize, "{name}");
        // Every child is welded. Two drawn limbs leaving their parent side by side, level
        // along it, need a parent ring fine enough for a column of cells between their
        // openings (the 29-stroke sketch kept one capped on a 9-column ring: its parent
        // now gets 24, `finer_rings_between_openings`). An L-system's forks put two or three
        // children at one tip, and only one can take it: the others are slid down to
        // leave from the side (`stagger_forks`), far enough that their openings clear the
        // tip's (178 of the grown example's 985 stayed capped when the slide did not
        // depend on the child's angle, 240 before the staggering). A twig whose opening
        // would share its parent's cells with another child's is not grown
        // (`prune_touching_twigs`): the oak kept one such twig capped before.
        assert_eq!(m.joints.capped, 0, "{name}: {} of {children} children not welded", m.joints.capped);
    }
}

#[test]
fn welded_bark_has_few_crossing_triangles() {
    // The aim is none. Parent and child no longer cross: before welding every child's
    // base was sunk into its parent, and the oak's bark had 18,616 crossing pairs in
    // 1,328 pieces (92,144 triangles); welded it has 401 in 4 (123,204). What is left
    // is mostly siblings and twigs crossing each other, which the junctions do not
    // resolve.
    // Twigs that touch another branch are now dropped (`prune_touching_twigs`), which
    // took the oak from 323 pairs to 118, the birches from 619 to 42 and the 105-stroke
    // sketch from 1,047 to 552; what is left is not two twig axes closer than their radii
    // (a tighter test drops more twigs and removes no more pairs).
    // Then two fixes in the mesher took the 105-stroke sketch from 554 to 16 and the
    // 29-stroke one from 243 to 88: a limb that starts beyond its parent's far side
    // leaves from its attachment towards its first point ahead instead of turning back
    // through the parent (its four limbs could not be welded and crossed the trunk), and
    // rings are added to a parent at the edges of a footprint whose nearest ring lies
    // more than two footprint lengths away (the band reached it in slivers that the
    // child's own tube passed through: 223 of the 286 pairs left).
    // The L-system example's forks, whose second and third children stayed capped and
    // sunk into their parents (3,198 pairs, 60 per 1000), now weld (72 pairs).
    // Then (364 pairs over the eight trees, 0.1–1.4 per 1000, to 66):
    // - a child tried on a sibling's tube must sit on it: one that projected onto the
    //   sibling's first segment from 15 cm away spanned the gap with its band (44 of the
    //   oak's 88 pairs, 18 of the side view's);
    // - twigs beside another child's opening are not grown, so no twig stays capped and
    //   sunk into its parent;
    // - a child's ring is moved out until its parent's rim lies behind the ring's plane,
    //   where a cell reaching past it pulled the band over the child's first cells
    //   (1–2 pairs at each of a few dozen slanting twigs on every tree);
    // - twigs touching brush growth are dropped as twigs touching limbs are, and a
    //   child's tube leaves its attachment straight for the first point clear of the
    //   parent instead of running out along a stub and turning within its own radius
    //   (the grown example's 72 to 0).
    // Then (66 pairs to 19) the 29-stroke sketch's last capped limb was welded (a finer
    // ring on its parent parts its opening from its neighbour's: 29 pairs), and two of
    // its limbs that left their parent 4 cm apart, one running past the other's base and
    // 0.6 mm from touching it, were bent apart part of the way where the whole bend did
    // not fit above the junction (18 pairs; `separate_drawn`).
    // This bounds it so it cannot grow back: at most 0.1 crossing pairs per thousand bark
    // triangles (measured 0 to 0.05 on every tree; every child is welded, see above).
    for (name, doc) in documents() {
        let m = treesketch_core::build(&doc).unwrap().mesh;
        let bound = 0.1;
        let tris = bark(&m);
        let welded = check::weld(&m.positions);
        let crossings = check::crossings(&m.positions, &welded, tris);
        let per_thousand = crossings as f32 * 1000.0 / (tris.len() / 3) as f32;
        eprintln!(
            "{name}: {crossings} crossing pairs in {} triangles ({per_thousand:.2} per 1000)",
            tris.len() / 3
        );
        assert!(per_thousand <= bound, "{name}: {crossings} crossing pairs ({per_thousand:.2} per 1000)");
    }
}

/// Smallest gap between two branches' tubes along their axes (axis distance less the
/// two radii there), sampling each segment of `a` at 17 points against `b`'s segments.
fn gap(a: &treesketch_core::skeleton::Branch, b: &treesketch_core::skeleton::Branch) -> f32 {
    let mut best = f32::MAX;
    for (i, w) in a.points.windows(2).enumerate() {
        let ra = a.radii[i].max(a.radii[i + 1]);
        for k in 0..=16 {
            let p = w[0].lerp(w[1], k as f32 / 16.0);
            for (j, v) in b.points.windows(2).enumerate() {
                let rb = b.radii[j].max(b.radii[j + 1]);
                let d = treesketch_core::geom::point_segment_distance_3d(p, v[0], v[1]);
                best = best.min(d - ra - rb);
            }
        }
    }
    best
}

#[test]
fn limbs_drawn_crossing_on_screen_stay_apart_in_depth() {
    use treesketch_core::skeleton::Source;
    // A trunk and four limbs, two pairs of which cross on screen like an X: the lift
    // spreads them in depth (its distance field), so their tubes stay apart.
    let doc = Document::from_json(
        r#"{"strokes":[
          {"points":[[400,560],[401,450],[400,300],[399,150]]},
          {"points":[[400,420],[450,380],[500,330],[560,270],[620,210]]},
          {"points":[[400,330],[470,340],[530,345],[600,350],[660,355]]},
          {"points":[[400,250],[360,300],[330,360],[300,420]]},
          {"points":[[400,430],[360,380],[320,330],[290,290]]}
        ]}"#,
    )
    .unwrap();
    let s = treesketch_core::build(&doc).unwrap().skeleton;
    let limb =
        |k: usize| s.branches.iter().find(|b| b.stroke == Some(k) && b.source == Source::Drawn).unwrap();
    for (a, b) in [(1, 2), (3, 4)] {
        let g = gap(limb(a), limb(b));
        assert!(g > 0.0, "limbs {a} and {b} cross on screen and touch in 3D (gap {g})");
    }
    // Over the examples and sketches, drawn branches that are not parent and child (nor
    // siblings leaving from one spot) never touch. The lift's distance field alone left
    // 1 of 369 pairs touching on the 29-stroke sketch and 8 of 5,228 on the 105-stroke
    // one; `core::grow::separate` seats and bends them apart.
    for (name, doc) in documents() {
        let built = treesketch_core::build(&doc).unwrap();
        assert_eq!(built.grow.separation.touching, 0, "{name}: {:?}", built.grow.separation);
        // The limbs still lie on their strokes: a bend moves points along their own view
        // rays, and only a child seated off its grandparent's bark slides along its
        // parent (by at most 8.6 px on the 105-stroke sketch).
        let mut off = 0.0f32;
        for (i, l) in built.lifted.iter().enumerate() {
            let b = &built.skeleton.branches[i];
            for (p, q) in b.points.iter().zip(&l.points_2d) {
                off = off.max(l.camera.project(*p).unwrap().distance(*q));
            }
        }
        eprintln!("{name}: drawn branches within {off:.2} px of their strokes, {:?}", built.grow.separation);
        let limit = if built.grow.separation.reseated == 0 { 1.5 } else { 12.0 };
        assert!(off <= limit, "{name}: a drawn branch is {off} px off its stroke");
        let s = built.skeleton;
        let drawn: Vec<usize> =
            (0..s.branches.len()).filter(|&i| s.branches[i].source == Source::Drawn).collect();
        let (mut pairs, mut touching) = (0usize, 0usize);
        for (i, &a) in drawn.iter().enumerate() {
            for &b in &drawn[i + 1..] {
                let (ba, bb) = (&s.branches[a], &s.branches[b]);
                let family = ba.parent == Some(b) || bb.parent == Some(a);
                let one_spot = ba.parent == bb.parent && ba.points[0].distance(bb.points[0]) < 0.3;
                if family || one_spot {
                    continue;
                }
                pairs += 1;
                touching += usize::from(gap(ba, bb) < 0.0);
            }
        }
        eprintln!("{name}: {touching} of {pairs} drawn pairs touch");
        assert_eq!(touching, 0, "{name}: {touching} of {pairs} drawn pairs touch");
    }
}
