//! Leaf arrangement (ABOP §4.1 phyllotaxis) measured on the placed geometry: leaves per
//! node and divergence per arrangement, petiole angle, density, blade orientation,
//! which branches are leafy, leaf-tool painting and determinism.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use glam::{Vec2, Vec3};
use treesketch_core::camera::Camera;
use treesketch_core::document::{Document, LeafArrangement, Stroke, Tool};
use treesketch_core::mesh::{
    LEAF_BRUSH_RADIUS_PX, LEAF_VERTICES, LeafPaint, LeafPlacement, LeafSettings, Material, MeshSettings,
    leaf_placements, leafy_branches, mesh_skeleton, mesh_skeleton_painted,
};
use treesketch_core::skeleton::{Attachment, Branch, RadiusSettings, Skeleton, Source, assign_radii};

/// Axis of the straight test branch.
fn axis() -> Vec3 {
    Vec3::new(1.0, 2.0, 0.5).normalize()
}

/// One straight trunk, 4 m along [`axis`], no children (so it is leafy; its outer half
/// carries leaves).
fn straight() -> Skeleton {
    let points: Vec<Vec3> = (0..9).map(|i| axis() * (i as f32 * 0.5)).collect();
    let mut s = Skeleton {
        branches: vec![Branch {
            attach: Attachment { t: 0.0, point: points[0] },
            points,
            radii: vec![],
            parent: None,
            stroke: None,
            order: 0,
            source: Source::Drawn,
        }],
    };
    assign_radii(&mut s, RadiusSettings::default());
    s
}

fn settings(arrangement: LeafArrangement, density: f32) -> MeshSettings {
    MeshSettings {
        leaves: LeafSettings { arrangement, density, seed: 7, ..LeafSettings::default() },
        ..MeshSettings::default()
    }
}

/// Angle of a leaf around the straight branch, degrees in [0, 360), measured from its
/// direction projected on the plane normal to the axis.
fn around(l: &LeafPlacement) -> f32 {
    let t = axis();
    let e1 = t.any_orthonormal_vector();
    let e2 = t.cross(e1);
    let radial = l.direction - t * l.direction.dot(t);
    radial.dot(e2).atan2(radial.dot(e1)).to_degrees().rem_euclid(360.0)
}

/// Leaves grouped into nodes by their position along the axis (measured, not by the
/// reported node index), in order along the branch.
fn nodes(leaves: &[LeafPlacement]) -> Vec<Vec<LeafPlacement>> {
    let t = axis();
    // The base sits off the axis by the radius; its axial coordinate is the node's.
    let mut sorted = leaves.to_vec();
    sorted.sort_by(|a, b| a.base.dot(t).total_cmp(&b.base.dot(t)));
    let mut groups: Vec<Vec<LeafPlacement>> = Vec::new();
    for l in sorted {
        match groups.last_mut() {
            Some(g) if (g[0].base.dot(t) - l.base.dot(t)).abs() < 1e-4 => g.push(l),
            _ => groups.push(vec![l]),
        }
    }
    groups
}

/// Distance of `x` from `expected` modulo `period` (degrees).
fn off_by(x: f32, expected: f32, period: f32) -> f32 {
    let r = (x - expected).rem_euclid(period);
    r.min(period - r)
}

/// Checks leaves per node, the spacing within a node and the turn between nodes.
fn check(arrangement: LeafArrangement, per_node: usize, within: f32, between: f32, period: f32, tol: f32) {
    let leaves = leaf_placements(&straight(), &settings(arrangement, 10.0), &LeafPaint::default());
    let groups = nodes(&leaves);
    assert!(groups.len() >= 15, "{arrangement:?}: {} nodes on 2 m at 10 per metre", groups.len());
    for g in &groups {
        assert_eq!(g.len(), per_node, "{arrangement:?}: leaves at one node");
        let mut a: Vec<f32> = g.iter().map(around).collect();
        a.sort_by(f32::total_cmp);
        for k in 0..a.len() {
            let next = if k + 1 < a.len() { a[k + 1] } else { a[0] + 360.0 };
            assert!((next - a[k] - within).abs() < tol, "{arrangement:?}: within a node {:?}", a);
        }
    }
    for w in groups.windows(2) {
        let turn = around(&w[1][0]) - around(&w[0][0]);
        assert!(
            off_by(turn, between, period) < tol,
            "{arrangement:?}: node turns by {turn}°, expected {between}° mod {period}°"
        );
    }
}

#[test]
fn alternate_is_one_leaf_per_node_half_a_turn_apart() {
    check(LeafArrangement::Alternate, 1, 360.0, 180.0, 360.0, 0.05);
}

#[test]
fn opposite_pairs_lie_in_one_plane() {
    check(LeafArrangement::Opposite, 2, 180.0, 0.0, 180.0, 0.05);
}

#[test]
fn decussate_pairs_turn_a_quarter() {
    check(LeafArrangement::Decussate, 2, 180.0, 90.0, 180.0, 0.05);
}

#[test]
fn whorls_are_even_and_offset_by_half_a_step() {
    for n in [3u32, 4, 5] {
        let step = 360.0 / n as f32;
        check(LeafArrangement::Whorled { n }, n as usize, step, step / 2.0, step, 0.05);
    }
}

#[test]
fn spiral_divergence_is_the_golden_angle() {
    check(LeafArrangement::Spiral { angle: 137.5 }, 1, 360.0, 137.5, 360.0, 0.1);
    // Measured over many successive pairs, not just modulo: the mean turn too.
    let leaves =
        leaf_placements(&straight(), &settings(LeafArrangement::default(), 30.0), &LeafPaint::default());
    let g = nodes(&leaves);
    let turns: Vec<f32> =
        g.windows(2).map(|w| (around(&w[1][0]) - around(&w[0][0])).rem_euclid(360.0)).collect();
    let mean = turns.iter().sum::<f32>() / turns.len() as f32;
    assert!(turns.len() > 50 && (mean - 137.5).abs() < 0.1, "mean divergence {mean}° over {}", turns.len());
    // Another divergence is honoured as well.
    check(LeafArrangement::Spiral { angle: 99.5 }, 1, 360.0, 99.5, 360.0, 0.1);
}

#[test]
fn reported_azimuth_matches_the_geometry() {
    let leaves =
        leaf_placements(&straight(), &settings(LeafArrangement::Decussate, 10.0), &LeafPaint::default());
    let (a0, m0) = (leaves[0].azimuth.to_degrees(), around(&leaves[0]));
    for l in &leaves {
        assert!((0.0..std::f32::consts::TAU).contains(&l.azimuth));
        let d = (l.azimuth.to_degrees() - a0) - (around(l) - m0);
        assert!(off_by(d, 0.0, 360.0) < 0.05, "reported and measured azimuths differ by {d}°");
    }
}

#[test]
fn petiole_angle_is_measured_from_the_tangent() {
    for petiole in [20.0f32, 50.0, 75.0] {
        let mut s = settings(LeafArrangement::default(), 10.0);
        s.leaves.petiole_angle = petiole;
        let leaves = leaf_placements(&straight(), &s, &LeafPaint::default());
        assert!(!leaves.is_empty());
        for l in &leaves {
            let angle = l.direction.dot(axis()).clamp(-1.0, 1.0).acos().to_degrees();
            assert!((angle - petiole).abs() < 0.05, "petiole {angle}° for {petiole}°");
            assert!((l.direction.length() - 1.0).abs() < 1e-5);
        }
    }
}

#[test]
fn density_scales_the_count() {
    for arrangement in
        [LeafArrangement::default(), LeafArrangement::Opposite, LeafArrangement::Whorled { n: 3 }]
    {
        let count = |d| leaf_placements(&straight(), &settings(arrangement, d), &LeafPaint::default()).len();
        let per = match arrangement {
            LeafArrangement::Whorled { n } => n as usize,
            LeafArrangement::Opposite => 2,
            _ => 1,
        };
        // 2 m of leafy zone: density · 2 nodes (nodes are spread over the whole 4 m,
        // rounded by a seeded fraction, and jittered across the zone's edge: ±2).
        for density in [5.0f32, 20.0, 80.0] {
            let nodes = count(density) / per;
            assert_eq!(count(density) % per, 0);
            assert!(nodes.abs_diff((density * 2.0) as usize) <= 2, "{nodes} nodes at {density}/m");
        }
        assert_eq!(count(0.0), 0);
    }
}

#[test]
fn blades_face_the_sky_and_sizes_vary_within_bounds() {
    let mut s = settings(LeafArrangement::Whorled { n: 6 }, 20.0);
    s.leaves.size_variation = 0.4;
    let leaves = leaf_placements(&straight(), &s, &LeafPaint::default());
    for l in &leaves {
        assert!(l.normal.dot(l.direction).abs() < 1e-4 && (l.normal.length() - 1.0).abs() < 1e-4);
        // Rolled about its axis towards +Y, up to the ±20° roll jitter.
        let best = (1.0 - l.direction.y * l.direction.y).max(0.0).sqrt();
        assert!(l.normal.y >= 0.35f32.cos() * best - 1e-4, "blade normal {:?}", l.normal);
        assert!(l.size >= 0.12 * 0.6 - 1e-6 && l.size <= 0.12 * 1.4 + 1e-6, "size {}", l.size);
    }
    let spread = leaves.iter().map(|l| l.size).fold(f32::MIN, f32::max)
        - leaves.iter().map(|l| l.size).fold(f32::MAX, f32::min);
    assert!(spread > 0.12 * 0.6, "sizes spread over {spread} m");
    s.leaves.size_variation = 0.0;
    assert!(leaf_placements(&straight(), &s, &LeafPaint::default()).iter().all(|l| l.size == 0.12));
}

/// Trunk → child (order 1) → grandchild (order 2), plus a bare second child (order 1).
fn three_orders() -> Skeleton {
    let line = |from: Vec3, dir: Vec3, n: usize| -> Vec<Vec3> {
        (0..n).map(|i| from + dir * (i as f32 * 0.4)).collect()
    };
    let b = |points: Vec<Vec3>, parent: Option<usize>, t: f32, order: u32| Branch {
        attach: Attachment { t, point: points[0] },
        points,
        radii: vec![],
        parent,
        stroke: None,
        order,
        source: Source::Drawn,
    };
    let mut s = Skeleton {
        branches: vec![
            b(line(Vec3::ZERO, Vec3::Y, 8), None, 0.0, 0),
            b(line(Vec3::Y * 2.0, Vec3::new(0.7, 0.7, 0.0), 6), Some(0), 2.0 / 2.8, 1),
            b(line(Vec3::new(1.12, 3.12, 0.0), Vec3::new(0.0, 0.6, 0.8), 5), Some(1), 0.8, 2),
            b(line(Vec3::Y * 2.4, Vec3::new(-0.7, 0.7, 0.0), 5), Some(0), 2.4 / 2.8, 1),
        ],
    };
    assign_radii(&mut s, RadiusSettings::default());
    s
}

#[test]
fn leaf_orders_choose_branches() {
    let s = three_orders();
    assert_eq!(leafy_branches(&s, 0), [false, false, true, true]);
    assert_eq!(leafy_branches(&s, 1), [false, false, true, true]);
    assert_eq!(leafy_branches(&s, 2), [false, true, true, true]);
    assert_eq!(leafy_branches(&s, 3), [true, true, true, true]);
    let on = |orders| {
        let mut m = MeshSettings::default();
        m.leaves.orders = orders;
        let mut b: Vec<usize> =
            leaf_placements(&s, &m, &LeafPaint::default()).iter().map(|l| l.branch).collect();
        b.dedup();
        b
    };
    // Branches with children carry leaves only on their terminal shoot, beyond the last
    // child: the trunk above 2.4 m, branch 1 beyond its child at 0.8.
    assert_eq!(on(0), [0, 1, 2, 3]);
    assert_eq!(on(2), [0, 1, 2, 3]);
    let placed = leaf_placements(&s, &MeshSettings::default(), &LeafPaint::default());
    assert!(placed.iter().filter(|l| l.branch == 0).all(|l| l.base.y >= 2.4 - 1e-3));
    let b1 = &s.branches[1].points;
    let far = b1[0].lerp(*b1.last().unwrap(), 0.8);
    assert!(
        placed
            .iter()
            .filter(|l| l.branch == 1)
            .all(|l| (l.base - b1[0]).length() >= (far - b1[0]).length() - 1e-3)
    );
}

#[test]
fn mesh_leaves_are_the_placements() {
    let s = three_orders();
    let settings = MeshSettings::default();
    let placed = leaf_placements(&s, &settings, &LeafPaint::default());
    let m = mesh_skeleton(&s, settings).unwrap();
    assert_eq!(m.leaf_instances, placed);
    let part = m.part(Material::Leaf).unwrap();
    assert_eq!((part.vertices.end - part.vertices.start) as usize, placed.len() * LEAF_VERTICES);
    let tpl = treesketch_core::mesh::leaf_template();
    for (i, l) in placed.iter().enumerate() {
        for k in 0..LEAF_VERTICES {
            let v = Vec3::from(m.positions[part.vertices.start as usize + i * LEAF_VERTICES + k]);
            assert!(v.distance(l.transform(tpl.positions[k])) < 1e-5);
        }
    }
    // Deterministic, and the seed matters.
    assert_eq!(leaf_placements(&s, &settings, &LeafPaint::default()), placed);
    let mut other = settings;
    other.leaves.seed = 99;
    assert_ne!(leaf_placements(&s, &other, &LeafPaint::default()), placed);
}

/// The leaf vertices' normals are the template's turned into each leaf's frame (unit),
/// their tangents run across the blade (unit, perpendicular to the normal); a mesh built
/// with the leaves only listed is the same mesh once they are written out.
#[test]
fn leaf_frames_and_unwritten_leaves() {
    let s = three_orders();
    let m = mesh_skeleton(&s, MeshSettings::default()).unwrap();
    let part = m.part(Material::Leaf).unwrap().clone();
    let tpl = treesketch_core::mesh::leaf_template();
    for (i, l) in m.leaf_instances.iter().enumerate() {
        for k in 0..LEAF_VERTICES {
            let v = part.vertices.start as usize + i * LEAF_VERTICES + k;
            let n = Vec3::from(m.normals[v]);
            let [nx, ny, nz] = tpl.normals[k];
            let want = l.width() * nx + l.direction * ny + l.normal * nz;
            assert!((n.length() - 1.0).abs() < 1e-5 && n.distance(want) < 1e-5, "{n} vs {want}");
            let t = Vec3::from_slice(&m.tangents[v][..3]);
            assert!((t.length() - 1.0).abs() < 1e-5 && t.dot(n).abs() < 1e-5, "tangent {t} normal {n}");
            assert!(t.dot(l.width()) > 0.5, "the tangent runs across the blade");
        }
    }
    let listed = MeshSettings { leaf_vertices: false, ..MeshSettings::default() };
    let mut only = mesh_skeleton(&s, listed).unwrap();
    assert!(only.leaves_unwritten() && only.part(Material::Leaf).is_none());
    assert_eq!(only.leaf_instances, m.leaf_instances);
    assert_eq!(only.drawn_triangle_count(), m.triangle_count());
    assert!(only.triangle_count() < m.triangle_count());
    only.write_leaves().unwrap();
    assert!(!only.leaves_unwritten());
    assert_eq!(only, m);
    // written once: a second call changes nothing
    only.write_leaves().unwrap();
    assert_eq!(only, m);
}

/// Distance in pixels from `q` to a polyline.
fn px_distance(q: Vec2, pts: &[[f32; 2]]) -> f32 {
    pts.windows(2)
        .map(|w| {
            let (a, b) = (Vec2::from(w[0]), Vec2::from(w[1]));
            let d = b - a;
            let f = ((q - a).dot(d) / d.length_squared()).clamp(0.0, 1.0);
            q.distance(a + d * f)
        })
        .fold(f32::MAX, f32::min)
}

#[test]
fn painting_puts_leaves_only_under_the_brush() {
    let s = three_orders();
    let camera = Camera::default();
    // Paint across the upper part of the grandchild (branch 2) and of the left child
    // (branch 3), as seen from the front.
    let project = |p: Vec3| camera.project(p).unwrap();
    let g = &s.branches[2].points;
    let l = &s.branches[3].points;
    let stroke = [project(g[3]).to_array(), project(g[4]).to_array(), project(l[4]).to_array()];
    let mut paint = LeafPaint::default();
    paint.push(camera, &stroke);
    let mut settings = MeshSettings::default();
    settings.leaves.orders = 3; // every branch is leafy: the paint alone decides
    let all = leaf_placements(&s, &settings, &LeafPaint::default());
    let painted = leaf_placements(&s, &settings, &paint);
    assert!(!painted.is_empty());
    assert!(painted.len() < all.len() / 3, "{} painted of {}", painted.len(), all.len());
    // The bare tree has leaves far from the stroke; the painted one none.
    let far = |l: &LeafPlacement| px_distance(project(l.base), &stroke);
    assert!(all.iter().any(|l| far(l) > 4.0 * LEAF_BRUSH_RADIUS_PX));
    for l in &painted {
        // The base sits 0.9 radius off the axis: a few pixels at this distance.
        assert!(far(l) <= LEAF_BRUSH_RADIUS_PX + 4.0, "a leaf {} px from the stroke", far(l));
    }
    // Painting only removes leaves: the ones kept are exactly the painted nodes' leaves.
    for l in &painted {
        assert!(all.contains(l));
    }
    // A stroke painted under a camera that looks away covers nothing.
    let mut behind = LeafPaint::default();
    behind.push(Camera { yaw: 180.0, distance: 2.0, target: [0.0, 2.6, 8.0], ..Camera::default() }, &stroke);
    assert!(leaf_placements(&s, &settings, &behind).is_empty());
    let m = mesh_skeleton_painted(&s, settings, &paint).unwrap();
    assert_eq!(m.leaf_instances, painted);
}

#[test]
fn leaf_strokes_in_a_document_paint_leaves() {
    let mut doc = Document::from_json(
        r#"{"seed":3,"strokes":[{"points":[[400,560],[402,400],[398,200]]},
            {"points":[[401,380],[520,270],[600,240]]},
            {"points":[[399,300],[300,220],[240,200]]}]}"#,
    )
    .unwrap();
    // First on the drawn branches alone.
    doc.settings.twigs.enabled = false;
    let bare = treesketch_core::build(&doc).unwrap();
    let stroke = vec![[560.0, 230.0], [600.0, 250.0]];
    doc.strokes.push(Stroke { points: stroke.clone(), tool: Tool::Leaf, ..Stroke::default() });
    let painted = treesketch_core::build(&doc).unwrap();
    // The leaf stroke is no branch.
    assert_eq!(painted.skeleton, bare.skeleton);
    let camera = doc.camera_for(&doc.strokes[3]);
    let far = |l: &LeafPlacement| px_distance(camera.project(l.base).unwrap(), &stroke);
    assert!(bare.mesh.leaf_instances.iter().any(|l| far(l) > 100.0));
    assert!(!painted.mesh.leaf_instances.is_empty());
    assert!(painted.mesh.leaf_instances.iter().all(|l| far(l) <= LEAF_BRUSH_RADIUS_PX + 4.0));
    assert!(painted.mesh.leaf_instances.iter().all(|l| l.branch == 1));
    // With twigs the paint covers the twigs there too, and still nothing else.
    doc.settings.twigs.enabled = true;
    let twiggy = treesketch_core::build(&doc).unwrap();
    let leaves = &twiggy.mesh.leaf_instances;
    assert!(leaves.iter().all(|l| far(l) <= LEAF_BRUSH_RADIUS_PX + 4.0));
    assert!(leaves.iter().any(|l| twiggy.skeleton.branches[l.branch].source == Source::Twig));
    assert!(leaves.len() > painted.mesh.leaf_instances.len());
}
