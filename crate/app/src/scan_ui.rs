//! Laser scans in the app: a point cloud opened from a file (`.xyz`/`.txt`, `.ply`,
//! `.las`) is placed in the world as `core::scan::place` says, held in memory (never
//! stored: the document names it by its file name), drawn as depth-coloured points, and
//! traced into a tree (`core::pipeline::build_traced`, after Qiu 2009, "Polygonal models
//! from range scanned trees"): with no trace strokes the whole scan is traced
//! automatically, and each stroke drawn with the trace tool over a branch's points finds
//! that branch, the rest being filled in from the automatic trace.
//!
//! Opening a scan starts a new trace document (the drawing before it is one undo away).
//! A document that names a scan the app does not hold (an autosave after a reload, a
//! document opened from a file) keeps its strokes and says which file to open again.

use treesketch_core::document::{ScanSource, ScanUp};
use treesketch_core::pipeline::BYTES_PER_SCAN_POINT;
use treesketch_core::scan::{self, IndexedCloud, TraceReport};
use treesketch_core::{Document, Tool};

use crate::view::Orbit;
use crate::{Status, ToolMode, TreesketchApp};

/// The file name endings read as scans (the rest are documents). LAZ is refused when
/// read, with how to decompress it.
pub const SCAN_EXTENSIONS: [&str; 5] = [".xyz", ".txt", ".ply", ".las", ".laz"];

/// Whether a file of this name is read as a scan.
pub fn is_scan_name(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    SCAN_EXTENSIONS.iter().any(|e| lower.ends_with(e))
}

/// A scan the app holds: the file's coordinates, and the cloud placed by the up axis.
pub(crate) struct HeldScan {
    /// The file's name, as the document's `scan.path` names it.
    pub name: String,
    /// The coordinates as read, kept to place them again when the up axis changes.
    raw: scan::RawPoints,
    /// The up axis the cloud was placed with.
    pub up: ScanUp,
    /// The placed cloud and its index.
    pub cloud: IndexedCloud,
    /// Whether the renderer has the placed points.
    pub uploaded: bool,
    /// What the last trace found.
    pub report: Option<TraceReport>,
}

impl HeldScan {
    fn place(name: String, raw: scan::RawPoints, up: ScanUp) -> Result<Self, String> {
        let placed = scan::place(&raw, up).map_err(|e| e.to_string())?;
        let cloud = IndexedCloud::new(placed.points).map_err(|e| e.to_string())?;
        Ok(Self { name, raw, up, cloud, uploaded: false, report: None })
    }
}

/// What the app holds of a scan, for the host's summary ([`TreesketchApp::scan_summary`]).
#[derive(Clone, Debug)]
pub struct ScanSummary {
    /// The file's name.
    pub name: String,
    /// Its points.
    pub points: usize,
    /// Whether the document traces it and its points are drawn.
    pub shown: bool,
    /// Whether the tree traced in it is drawn.
    pub tree_shown: bool,
    /// The document's trace strokes.
    pub trace_strokes: usize,
    /// What the last trace found (`None` before one, or when it failed).
    pub report: Option<TraceReport>,
    /// The traced tree's height, metres (`None` with no tree).
    pub height: Option<f32>,
}

impl TreesketchApp {
    /// The scan held, if any.
    pub fn scan_summary(&self) -> Option<ScanSummary> {
        let held = self.scan.as_ref()?;
        let traced = self.doc.scan.as_ref().is_some_and(|s| s.path == held.name);
        Some(ScanSummary {
            name: held.name.clone(),
            points: held.cloud.points().len(),
            shown: traced && self.show_scan,
            tree_shown: self.show_traced,
            trace_strokes: self.doc.strokes.iter().filter(|s| s.tool == Tool::Trace).count(),
            report: held.report.clone(),
            height: self
                .built
                .as_ref()
                .filter(|_| traced)
                .and_then(|b| b.skeleton.bounds())
                .map(|(lo, hi)| hi.y - lo.y),
        })
    }

    /// Opens the scan in `bytes` (the file `name`): read within the build's memory
    /// budget, placed with the z axis up, and traced as a new trace document (undoable).
    /// On error the drawing and any scan held stay as they were.
    pub fn open_scan(&mut self, name: &str, bytes: &[u8]) -> Result<(), String> {
        let most = (self.cache.budget.bytes / BYTES_PER_SCAN_POINT).max(1);
        let raw = scan::read_cloud(bytes, most).map_err(|e| format!("{name}: {e}"))?;
        let held = HeldScan::place(name.to_owned(), raw, ScanUp::Z).map_err(|e| format!("{name}: {e}"))?;
        let points = held.cloud.points().len();
        self.orbit = framing(&held.cloud);
        self.scan = Some(held);
        self.set_document(Document {
            settings: self.doc.settings,
            scan: Some(ScanSource { path: name.to_owned(), up: ScanUp::Z }),
            ..Document::default()
        });
        if !self.viewer {
            self.tool = ToolMode::Trace;
        }
        self.status = Some(Status { text: format!("opened the scan {name}: {points} points"), error: false });
        Ok(())
    }

    /// The held scan, if the document traces it: the one its `scan.path` names, placed
    /// with its up axis (placed again here when the document's axis changed, as an undo
    /// of the axis does).
    pub(crate) fn scan_for_document(&mut self) -> Option<&HeldScan> {
        let source = self.doc.scan.as_ref()?;
        let held = self.scan.as_mut().filter(|s| s.name == source.path)?;
        if held.up != source.up {
            let raw = std::mem::take(&mut held.raw);
            match HeldScan::place(held.name.clone(), raw, source.up) {
                Ok(placed) => *held = placed,
                Err(e) => {
                    self.status = Some(Status { text: e, error: true });
                    return None;
                }
            }
        }
        self.scan.as_ref()
    }

    /// The build of a trace document: traced over the held scan, or an error naming the
    /// file to open again when the app does not hold it.
    pub(crate) fn rebuild_traced(&mut self) -> Result<treesketch_core::Built, String> {
        let path = self.doc.scan.as_ref().map(|s| s.path.clone()).unwrap_or_default();
        let missing =
            || format!("this drawing traces the scan {path}: open it again (Open scan…) to see the tree");
        if self.scan_for_document().is_none() {
            return Err(missing());
        }
        let Some(held) = self.scan.as_mut() else { return Err(missing()) };
        let host = &self.host;
        let mut marks = Vec::with_capacity(4);
        let built =
            treesketch_core::pipeline::build_traced(&self.doc, &held.cloud, &mut self.cache, &mut |stage| {
                if let Some(t) = host.now_ms() {
                    marks.push((stage, t));
                }
            });
        self.build_times = crate::stage_times(&marks, self.host.now_ms());
        match built {
            Ok((built, report)) => {
                held.report = Some(report);
                Ok(built)
            }
            Err(e) => {
                held.report = None;
                Err(e.to_string())
            }
        }
    }

    /// The side panel's scan section: open a scan; with one held, its points, up axis,
    /// whether its points and the tree traced in it are drawn, and what the trace found.
    pub(crate) fn scan_panel(&mut self, ui: &mut egui::Ui) {
        if self.button(ui, "Open scan…", true) {
            self.host.pick_scan();
        }
        let Some(source) = self.doc.scan.clone() else { return };
        let held = self.scan.as_ref().filter(|s| s.name == source.path);
        let Some(held) = held else {
            ui.label(format!("scan {} (not open)", source.path));
            return;
        };
        ui.label(format!("scan {}: {} points", held.name, held.cloud.points().len()));
        if let Some(r) = &held.report {
            let traced = self.doc.strokes.iter().filter(|s| s.tool == Tool::Trace).count();
            let how = if traced == 0 {
                "traced automatically".to_owned()
            } else {
                format!("{traced} trace strokes, {} branches filled in", r.filled)
            };
            let trunk =
                r.trunk_radius.map_or(String::new(), |t| format!(", trunk radius {:.0} mm", t * 1000.0));
            ui.label(egui::RichText::new(format!("{how}{trunk}")).small());
        }
        ui.horizontal(|ui| {
            let mut up = source.up;
            ui.label("up");
            let z = ui.radio_value(&mut up, ScanUp::Z, "z");
            self.record_rect("scan:up-z", z.rect);
            let y = ui.radio_value(&mut up, ScanUp::Y, "y");
            self.record_rect("scan:up-y", y.rect);
            if up != source.up {
                let mut doc = self.doc.clone();
                doc.scan = Some(ScanSource { up, ..source.clone() });
                self.set_document(doc);
                if let Some(held) = self.scan_for_document() {
                    self.orbit = framing(&held.cloud);
                }
            }
        });
        ui.horizontal(|ui| {
            ui.label("show");
            let r = ui.checkbox(&mut self.show_scan, "points");
            self.record_rect("scan:points", r.rect);
            let r = ui.checkbox(&mut self.show_traced, "tree");
            self.record_rect("scan:tree", r.rect);
        });
    }
}

/// A front view that frames the whole cloud.
pub(crate) fn framing(cloud: &IndexedCloud) -> Orbit {
    let mut orbit = Orbit::default();
    let Some((lo, hi)) = cloud.points().iter().fold(None::<(glam::Vec3, glam::Vec3)>, |acc, &p| {
        Some(acc.map_or((p, p), |(lo, hi)| (lo.min(p), hi.max(p))))
    }) else {
        return orbit;
    };
    let centre = (lo + hi) * 0.5;
    let size = (hi - lo).max_element().max(0.1);
    let half_fov = (orbit.camera.fov_y * 0.5).to_radians();
    orbit.camera.target = centre.to_array();
    orbit.camera.distance = (0.6 * size / half_fov.tan()).clamp(0.5, 200.0);
    orbit
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Options;

    /// A small tree's scan as an `.xyz` file: a trunk 4 m tall and two limbs, rings of
    /// points every 2 cm.
    pub(crate) fn tree_xyz() -> String {
        let mut out = String::new();
        let mut tube = |from: glam::Vec3, to: glam::Vec3, r: f32| {
            let axis = to - from;
            let n = (axis.length() / 0.02) as usize;
            let side = axis.cross(glam::Vec3::X).normalize_or(glam::Vec3::Y);
            let other = axis.normalize().cross(side);
            for i in 0..=n {
                let c = from + axis * (i as f32 / n as f32);
                for k in 0..12 {
                    let a = k as f32 / 12.0 * std::f32::consts::TAU;
                    let p = c + (side * a.cos() + other * a.sin()) * r;
                    // z up in the file.
                    out.push_str(&format!("{:.4} {:.4} {:.4}\n", p.x + 100.0, -p.z + 50.0, p.y + 10.0));
                }
            }
        };
        use glam::Vec3;
        tube(Vec3::ZERO, Vec3::new(0.0, 4.0, 0.0), 0.12);
        tube(Vec3::new(0.0, 2.0, 0.0), Vec3::new(1.5, 3.5, 0.0), 0.05);
        tube(Vec3::new(0.0, 2.8, 0.0), Vec3::new(-1.3, 4.0, 0.0), 0.05);
        out
    }

    #[test]
    fn an_opened_scan_is_traced_and_a_trace_stroke_traces_over_it() {
        let mut a = TreesketchApp::headless(Options {
            document: crate::examples::example("minimal").map(str::to_owned),
            ..Options::default()
        });
        let sketched = a.document().clone();
        assert!(a.open_scan("tree.xyz", b"").is_err(), "an empty file is refused");
        assert!(a.open_scan("tree.xyz", b"1 2 nan\n").is_err());
        assert_eq!(a.document(), &sketched, "a refused scan leaves the drawing");
        a.open_scan("tree.xyz", tree_xyz().as_bytes()).unwrap();
        assert_eq!(a.document().scan.as_ref().unwrap().path, "tree.xyz");
        assert!(a.document().strokes.is_empty());
        assert_eq!(a.tool(), ToolMode::Trace);
        let auto = a.built().expect("the automatic trace built").skeleton.clone();
        let height =
            |s: &treesketch_core::skeleton::Skeleton| s.bounds().map(|(lo, hi)| hi.y - lo.y).unwrap();
        assert!((height(&auto) / 4.0 - 1.0).abs() < 0.1, "{}", height(&auto));
        assert!(a.export_glb().is_ok());
        // A trace stroke up the trunk, under the framing camera.
        let camera = a.orbit.camera_for(800.0, 600.0);
        let up: Vec<[f32; 2]> = (0..=20)
            .map(|i| camera.project(glam::Vec3::new(0.0, 0.2 * i as f32, 0.0)).unwrap().to_array())
            .collect();
        a.add_stroke(treesketch_core::Stroke {
            points: up,
            camera: Some(camera),
            tool: Tool::Trace,
            ..Default::default()
        });
        let traced = a.built().expect("the stroke traced");
        assert_eq!(traced.skeleton.branches[0].source, treesketch_core::skeleton::Source::Traced);
        let report = a.scan.as_ref().unwrap().report.clone().unwrap();
        assert!(report.skipped_strokes.is_empty() && report.filled >= 1, "{report:?}");
        // The document names its scan; without the scan held, it says which to open.
        let json = a.document_json();
        let b = TreesketchApp::headless(Options { document: Some(json), ..Options::default() });
        assert!(b.built().is_none());
        assert!(b.build_error.as_deref().unwrap().contains("tree.xyz"), "{:?}", b.build_error);
        assert_eq!(b.document().strokes.len(), 1, "the strokes are kept");
        // Undo goes back to the sketch.
        a.undo();
        a.undo();
        assert_eq!(a.document(), &sketched);
        assert!(a.built().is_some_and(|b| !b.lifted.is_empty()), "the sketch builds again");
    }

    #[test]
    fn a_scribble_erases_a_trace_stroke_and_a_slash_cuts_one() {
        let mut a = TreesketchApp::headless(Options {
            document: Some("{\"strokes\":[]}".into()),
            ..Options::default()
        });
        a.open_scan("tree.xyz", tree_xyz().as_bytes()).unwrap();
        let camera = a.orbit.camera_for(800.0, 600.0);
        let along = |from: glam::Vec3, to: glam::Vec3| -> Vec<[f32; 2]> {
            (0..=20).map(|i| camera.project(from.lerp(to, i as f32 / 20.0)).unwrap().to_array()).collect()
        };
        let trace = |points: Vec<[f32; 2]>| treesketch_core::Stroke {
            points,
            camera: Some(camera),
            tool: Tool::Trace,
            ..Default::default()
        };
        use glam::Vec3;
        a.add_stroke(trace(along(Vec3::ZERO, Vec3::new(0.0, 4.0, 0.0))));
        a.add_stroke(trace(along(Vec3::new(0.05, 2.05, 0.0), Vec3::new(1.5, 3.5, 0.0))));
        let traced = a.document().clone();
        assert_eq!(a.scan.as_ref().unwrap().report.as_ref().unwrap().skipped_strokes, Vec::<usize>::new());
        // A scribble over the limb's middle erases its stroke.
        let mid = camera.project(Vec3::new(0.75, 2.75, 0.0)).unwrap();
        let zigzag = crate::tests::scribble_at(mid);
        assert!(crate::gesture::is_scribble(&zigzag));
        a.erase_scribbled(&zigzag, &camera);
        assert_eq!(a.document().strokes, traced.strokes[..1], "{:?}", a.status.as_ref().map(|s| &s.text));
        a.undo();
        assert_eq!(a.document(), &traced);
        // A slash across the trunk a metre up cuts its stroke there, and the limb traced
        // from beyond the cut goes with it.
        let at = camera.project(Vec3::new(0.0, 1.0, 0.0)).unwrap();
        let slash = [[at.x - 30.0, at.y], [at.x + 30.0, at.y]];
        assert!(crate::gesture::is_slash(&slash));
        assert!(a.cut_slashed(&slash, &camera), "{:?}", a.status.as_ref().map(|s| &s.text));
        let cut = a.document();
        assert_eq!(cut.strokes.len(), 1, "the limb beyond the cut went");
        let top = |s: &treesketch_core::Stroke| s.points.iter().map(|p| p[1]).fold(f32::MAX, f32::min);
        let (before, after) = (top(&traced.strokes[0]), top(&cut.strokes[0]));
        assert!((after - at.y).abs() < 2.0, "the trunk's stroke ends at the cut: {after} for {}", at.y);
        assert!(after > before + 50.0);
        // The stroke's branch ends there; the scanned wood above is filled in from the
        // automatic trace, as for any part no stroke covers.
        let built = a.built().unwrap();
        let trunk = built.skeleton.branches.iter().find(|b| b.stroke == Some(0)).unwrap();
        let top = trunk.points.iter().map(|p| p.y).fold(f32::MIN, f32::max);
        assert!((0.8..1.3).contains(&top), "the cut stroke's branch reaches {top} m");
        a.undo();
        assert_eq!(a.document(), &traced);
    }

    #[test]
    fn the_up_axis_places_the_scan_again() {
        let mut a = TreesketchApp::headless(Options {
            document: Some("{\"strokes\":[]}".into()),
            ..Options::default()
        });
        a.open_scan("tree.xyz", tree_xyz().as_bytes()).unwrap();
        let tall = a.built().unwrap().skeleton.bounds().unwrap();
        let mut doc = a.document().clone();
        doc.scan.as_mut().unwrap().up = ScanUp::Y;
        a.set_document(doc);
        // With y up, the file's 4 m tall trunk lies along the ground.
        let held = a.scan_for_document().unwrap();
        assert_eq!(held.up, ScanUp::Y);
        let top = held.cloud.points().iter().map(|p| p.y).fold(f32::MIN, f32::max);
        assert!(top < 3.5, "{top} {tall:?}");
    }

    #[test]
    fn drawing_on_a_scan_traces() {
        let mut a = TreesketchApp::headless(Options {
            document: Some("{\"strokes\":[]}".into()),
            ..Options::default()
        });
        a.open_scan("tree.xyz", tree_xyz().as_bytes()).unwrap();
        a.set_tool(ToolMode::Draw).unwrap();
        let ctx = egui::Context::default();
        let run = |a: &mut TreesketchApp, events: Vec<egui::Event>| {
            let mut out =
                ctx.run_ui(egui::RawInput { events, ..egui::RawInput::default() }, |ui| a.frame_ui(ui));
            out.textures_delta.clear();
        };
        let button = |p: egui::Pos2, pressed: bool| egui::Event::PointerButton {
            pos: p,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: egui::Modifiers::NONE,
        };
        run(&mut a, Vec::new());
        let [x, y, w, h] = a.widget_rects.lock().unwrap()["view"];
        let at = |f: f32| egui::Pos2::new(x + w * 0.5, y + h * (0.9 - 0.6 * f));
        run(&mut a, vec![egui::Event::PointerMoved(at(0.0)), button(at(0.0), true)]);
        for k in 1..=8 {
            run(&mut a, vec![egui::Event::PointerMoved(at(k as f32 / 8.0))]);
        }
        run(&mut a, vec![button(at(1.0), false)]);
        let strokes = &a.document().strokes;
        assert_eq!(strokes.len(), 1);
        assert_eq!(strokes[0].tool, Tool::Trace, "the Draw tool traces on a scan");
    }

    #[test]
    fn scan_names() {
        assert!(is_scan_name("Tree1.XYZ") && is_scan_name("a.las") && is_scan_name("b.ply"));
        assert!(is_scan_name("c.laz") && !is_scan_name("oak.json") && !is_scan_name("tree.e57"));
    }
}
