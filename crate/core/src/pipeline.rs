//! The whole pipeline in one call, and the stage functions it chains.
//!
//! [`build`] runs document validation → [`lift`](crate::lift::lift_document) →
//! [`skeleton_from_lift`] → [`mesh_skeleton`]. Callers
//! that time stages (the CLI) call the stage functions themselves in the same order.

use crate::document::{Document, Settings};
use crate::error::Error;
use crate::lift::{LiftReport, LiftedBranch, lift_document};
use crate::mesh::{LeafSettings, Mesh, MeshSettings, mesh_skeleton};
use crate::skeleton::{Branch, RadiusSettings, Skeleton, assign_radii};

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

/// Turns lifted branches into a skeleton with radii.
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
            }
        })
        .collect();
    let mut skeleton = Skeleton { branches };
    assign_radii(&mut skeleton, RadiusSettings { tip_radius: settings.tip_radius, taper: settings.taper });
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
            seed,
        },
    }
}

/// Runs the whole pipeline on a document.
pub fn build(doc: &Document) -> Result<Built, Error> {
    doc.validate()?;
    let (lifted, report) = lift_document(doc)?;
    let skeleton = skeleton_from_lift(&lifted, &doc.settings);
    let mesh = mesh_skeleton(&skeleton, mesh_settings_seeded(&doc.settings, doc.seed))?;
    Ok(Built { lifted, report, skeleton, mesh })
}
