//! The whole pipeline in one call, and the stage functions it chains.
//!
//! [`build`] runs document validation → [`lift`](crate::lift::lift_document) →
//! [`skeleton_from_lift`] → [`mesh_document`]. Callers
//! that time stages (the CLI) call the stage functions themselves in the same order.
//! [`build_incremental`] does the same with a kept [`Lifter`], so an interactive caller
//! that appends strokes re-lifts only the new ones (same result as [`build`]).

use crate::document::{Document, Settings};
use crate::error::Error;
use crate::error::MeshError;
use crate::lift::{LiftReport, LiftedBranch, Lifter, lift_document};
use crate::mesh::{LeafPaint, LeafSettings, Mesh, MeshSettings, mesh_skeleton_painted};
use crate::skeleton::{Branch, RadiusSettings, Skeleton, Source, assign_radii_with, shape_generated};

/// Everything one build produces.
#[derive(Clone, Debug)]
pub struct Built {
    /// The lifted branches, one per usable stroke.
    pub lifted: Vec<LiftedBranch>,
    /// What lifting reported.
    pub report: LiftReport,
    /// The branch graph with radii.
    pub skeleton: Skeleton,
    /// The triangle mesh.
    pub mesh: Mesh,
}

/// Turns lifted branches into a skeleton with radii by `settings.allometry`
/// ([`assign_radii_with`]), then shapes its generated branches ([`shape_generated`]:
/// Murray angle and gravity; drawn branches are never moved).
pub fn skeleton_from_lift(lifted: &[LiftedBranch], settings: &Settings) -> Skeleton {
    let mut order = vec![0u32; lifted.len()];
    let branches = lifted
        .iter()
        .enumerate()
        .map(|(i, b)| {
            order[i] = b.parent.map_or(0, |p| order[p] + 1);
            Branch {
                points: b.points.clone(),
                radii: Vec::new(),
                parent: b.parent,
                attach: b.attach,
                stroke: Some(b.stroke),
                order: order[i],
                source: Source::Drawn,
            }
        })
        .collect();
    let mut skeleton = Skeleton { branches };
    assign_radii_with(
        &mut skeleton,
        RadiusSettings { tip_radius: settings.tip_radius, taper: settings.taper },
        settings.allometry,
    );
    shape_generated(&mut skeleton, settings);
    skeleton
}

/// Mesh settings from document settings, with leaf seed 0 (see [`mesh_settings_seeded`]).
pub fn mesh_settings(settings: &Settings) -> MeshSettings {
    mesh_settings_seeded(settings, 0)
}

/// Mesh settings from document settings and the document seed (leaf jitter).
pub fn mesh_settings_seeded(settings: &Settings, seed: u64) -> MeshSettings {
    MeshSettings {
        radial_segments: settings.radial_segments,
        detail: settings.detail,
        leaves: LeafSettings {
            enabled: settings.leaves,
            density: settings.leaf_density,
            size: settings.leaf_size,
            size_variation: settings.leaf_size_variation,
            arrangement: settings.leaf_arrangement,
            petiole_angle: settings.leaf_petiole_angle,
            orders: settings.leaf_orders,
            seed,
        },
    }
}

/// Meshes a document's skeleton: its settings and seed ([`mesh_settings_seeded`]) and
/// the paint of its leaf-tool strokes ([`LeafPaint::from_document`]).
pub fn mesh_document(skeleton: &Skeleton, doc: &Document) -> Result<Mesh, MeshError> {
    mesh_skeleton_painted(
        skeleton,
        mesh_settings_seeded(&doc.settings, doc.seed),
        &LeafPaint::from_document(doc),
    )
}

/// Runs the whole pipeline on a document.
pub fn build(doc: &Document) -> Result<Built, Error> {
    doc.validate()?;
    let (lifted, report) = lift_document(doc)?;
    let skeleton = skeleton_from_lift(&lifted, &doc.settings);
    let mesh = mesh_document(&skeleton, doc)?;
    Ok(Built { lifted, report, skeleton, mesh })
}

/// [`build`] with a kept [`Lifter`]: validates, brings `lifter` up to date with
/// [`Lifter::sync`] (appending strokes when only strokes were appended, lifting everything
/// otherwise, or creating it when `None`), then builds the skeleton and the mesh. The
/// result equals [`build`]'s. On a lift error `lifter` is reset to `None`.
pub fn build_incremental(doc: &Document, lifter: &mut Option<Lifter>) -> Result<Built, Error> {
    doc.validate()?;
    let synced = match lifter {
        Some(l) => l.sync(doc).map(|_| ()),
        None => Lifter::from_document(doc).map(|l| *lifter = Some(l)),
    };
    if let Err(e) = synced {
        *lifter = None;
        return Err(e.into());
    }
    let l = lifter.as_ref().ok_or(crate::error::LiftError::NoStrokes)?;
    let lifted = l.branches().to_vec();
    let report = l.report();
    let skeleton = skeleton_from_lift(&lifted, &doc.settings);
    let mesh = mesh_document(&skeleton, doc)?;
    Ok(Built { lifted, report, skeleton, mesh })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::document::Stroke;

    #[test]
    fn incremental_build_equals_build() {
        let strokes: Vec<Vec<[f32; 2]>> = vec![
            vec![[400.0, 560.0], [402.0, 400.0], [398.0, 200.0]],
            vec![[400.0, 380.0], [520.0, 260.0], [600.0, 220.0]],
            vec![[399.0, 300.0], [300.0, 200.0]],
            vec![[401.0, 250.0], [460.0, 150.0]],
            vec![[5.0, 5.0]],
            vec![[520.0, 262.0], [560.0, 300.0]],
        ];
        let mut lifter = None;
        let mut doc = Document::default();
        assert!(build_incremental(&doc, &mut lifter).is_err());
        assert!(lifter.is_none());
        for s in strokes {
            doc.strokes.push(Stroke { points: s, ..Stroke::default() });
            let a = build_incremental(&doc, &mut lifter).unwrap();
            let b = build(&doc).unwrap();
            assert_eq!(a.lifted, b.lifted);
            assert_eq!(a.report, b.report);
            assert_eq!(a.skeleton, b.skeleton);
            assert_eq!(a.mesh, b.mesh);
        }
        // an edit (undo) goes back to a full lift with the same result
        doc.strokes.truncate(2);
        let a = build_incremental(&doc, &mut lifter).unwrap();
        assert_eq!(a.skeleton, build(&doc).unwrap().skeleton);
    }
}
