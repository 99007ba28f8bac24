//! The growth panels: the sketch L-system brush (preset, rule editor with the fault
//! underlined at its line and column, sliders for the rules' `#define`s, live re-grow of
//! the selected brush stroke), multiplication of a selected example branch, and the
//! leaf and allometry settings.

use std::collections::BTreeMap;
use std::sync::Arc;

use egui::{Color32, Ui};
use treesketch_core::document::{Allometry, LeafArrangement, Multiply, Operation, Settings};
use treesketch_core::grow::{DEFAULT_INTERNODE, PARAM_INTERNODE, PARAM_STEPS, PRESETS};
use treesketch_core::lsystem;
use treesketch_core::skeleton::Source;
use treesketch_core::{Stroke, Tool};

use crate::{Status, TreesketchApp};

/// The brush the next L-system stroke is drawn with (and the selected brush stroke is
/// edited with).
#[derive(Clone, Debug)]
pub(crate) struct Brush {
    /// Index into [`PRESETS`], or `PRESETS.len()` for the person's own rules.
    pub preset: usize,
    /// The rules in the editor.
    pub text: String,
    /// Values replacing the rules' constants, plus `n` and `internode`.
    pub params: BTreeMap<String, f64>,
    /// The parse fault of `text`: line, column (1-based) and message.
    pub error: Option<(usize, usize, String)>,
    /// The constants `text` defines, as written.
    pub constants: Vec<(String, f64)>,
    /// The step count `text` sets.
    pub steps: Option<u32>,
}

impl Default for Brush {
    fn default() -> Self {
        let mut b = Brush {
            preset: 0,
            text: PRESETS[0].1.to_owned(),
            params: BTreeMap::new(),
            error: None,
            constants: Vec::new(),
            steps: None,
        };
        b.reparse();
        b
    }
}

impl Brush {
    /// The `lsystem` field of a stroke drawn with this brush: the preset's name while the
    /// text is the preset's, else the text.
    pub fn lsystem_field(&self) -> String {
        match PRESETS.get(self.preset) {
            Some((name, text)) if *text == self.text => (*name).to_owned(),
            _ => self.text.clone(),
        }
    }

    /// A stroke drawn with this brush.
    pub fn stroke(&self, points: Vec<[f32; 2]>, camera: treesketch_core::Camera) -> Stroke {
        Stroke {
            points,
            camera: Some(camera),
            tool: Tool::Lsystem,
            lsystem: Some(self.lsystem_field()),
            params: self.params.clone(),
            ..Stroke::default()
        }
    }

    /// Parses the text again: the fault, or the constants and step count.
    pub fn reparse(&mut self) {
        match lsystem::parse(&self.text) {
            Ok(sys) => {
                self.error = None;
                self.constants = sys.constants().to_vec();
                self.steps = sys.steps();
                // Overrides of constants the text no longer has are dropped.
                let names: Vec<&str> = self.constants.iter().map(|(n, _)| n.as_str()).collect();
                self.params
                    .retain(|k, _| k == PARAM_STEPS || k == PARAM_INTERNODE || names.contains(&k.as_str()));
            }
            Err(e) => {
                let (line, column) = e.position().unwrap_or((1, 1));
                self.error = Some((line, column, e.to_string()));
            }
        }
    }

    /// Takes the rules and parameters of a brush stroke.
    pub fn load(&mut self, stroke: &Stroke) {
        let field = stroke.lsystem.clone().unwrap_or_else(|| PRESETS[0].0.to_owned());
        match PRESETS.iter().position(|(n, _)| *n == field) {
            Some(i) => {
                self.preset = i;
                self.text = PRESETS[i].1.to_owned();
            }
            None => {
                self.preset = PRESETS.len();
                self.text = field;
            }
        }
        self.params = stroke.params.clone();
        self.reparse();
    }
}

/// Byte offset in `text` of 1-based `line`, `column` (columns in characters).
fn offset_of(text: &str, line: usize, column: usize) -> Option<usize> {
    let start: usize = text.split_inclusive('\n').take(line.saturating_sub(1)).map(str::len).sum();
    let rest = text.get(start..)?;
    let first_line = rest.split('\n').next().unwrap_or("");
    Some(start + first_line.char_indices().nth(column.saturating_sub(1)).map_or(first_line.len(), |(i, _)| i))
}

impl TreesketchApp {
    /// The L-system brush panel.
    pub(crate) fn brush_panel(&mut self, ui: &mut Ui) {
        let mut edited = false;
        let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).chain(["custom"]).collect();
        let r = egui::ComboBox::from_label("system")
            .selected_text(names[self.brush.preset.min(names.len() - 1)])
            .show_ui(ui, |ui| {
                for (i, name) in names.iter().enumerate() {
                    if ui.selectable_label(self.brush.preset == i, *name).clicked() && self.brush.preset != i
                    {
                        self.brush.preset = i;
                        if let Some((_, text)) = PRESETS.get(i) {
                            self.brush.text = (*text).to_owned();
                        }
                        self.brush.params.clear();
                        self.brush.reparse();
                        edited = true;
                    }
                }
            });
        self.record_rect("brush:system", r.response.rect);

        // Sliders for the constants the rules define, the steps and the internode.
        ui.spacing_mut().slider_width = 90.0;
        let steps_now = self.brush.params.get(PARAM_STEPS).copied().or(self.brush.steps.map(f64::from));
        let mut steps = steps_now.unwrap_or(8.0);
        if ui.add(egui::Slider::new(&mut steps, 1.0..=14.0).step_by(1.0).text("steps (n)")).changed() {
            self.brush.params.insert(PARAM_STEPS.to_owned(), steps);
            edited = true;
        }
        let mut internode =
            self.brush.params.get(PARAM_INTERNODE).copied().unwrap_or(f64::from(DEFAULT_INTERNODE));
        if ui
            .add(egui::Slider::new(&mut internode, 0.05..=2.0).logarithmic(true).text("internode m"))
            .changed()
        {
            self.brush.params.insert(PARAM_INTERNODE.to_owned(), internode);
            edited = true;
        }
        for (name, written) in self.brush.constants.clone() {
            let mut v = self.brush.params.get(&name).copied().unwrap_or(written);
            // Angles get degrees; ratios and rates a range around what the rules say.
            let range = if written.abs() > 3.0 {
                0.0..=(written.abs() * 2.0).max(180.0)
            } else {
                0.0..=(written.abs() * 2.0).max(1.0)
            };
            if ui.add(egui::Slider::new(&mut v, range).text(&name)).changed() {
                self.brush.params.insert(name, v);
                edited = true;
            }
        }

        ui.label(egui::RichText::new("rules").small());
        let error = self.brush.error.clone();
        let text_before = self.brush.text.clone();
        let mut layouter = |ui: &Ui, buf: &dyn egui::TextBuffer, wrap: f32| -> Arc<egui::Galley> {
            let text = buf.as_str();
            let font = egui::FontId::monospace(11.0);
            let colour = ui.visuals().text_color();
            let mut job = egui::text::LayoutJob::default();
            job.wrap.max_width = wrap;
            let plain = egui::TextFormat::simple(font.clone(), colour);
            let fault = egui::TextFormat {
                underline: egui::Stroke::new(2.0, Color32::from_rgb(230, 60, 50)),
                color: Color32::from_rgb(230, 60, 50),
                ..egui::TextFormat::simple(font, colour)
            };
            match error.as_ref().and_then(|(l, c, _)| offset_of(text, *l, *c)) {
                Some(at) if at <= text.len() => {
                    let end = text[at..].chars().next().map_or(at, |ch| at + ch.len_utf8());
                    job.append(&text[..at], 0.0, plain.clone());
                    // An error at the end of a line underlines a space drawn there.
                    let mark = if end > at && &text[at..end] != "\n" { &text[at..end] } else { " " };
                    job.append(mark, 0.0, fault);
                    job.append(&text[if mark == " " { at } else { end }..], 0.0, plain);
                }
                _ => job.append(text, 0.0, plain),
            }
            ui.fonts_mut(|f| f.layout_job(job))
        };
        let r = egui::ScrollArea::vertical()
            .id_salt("brush-rules")
            .max_height(200.0)
            .show(ui, |ui| {
                ui.add(
                    egui::TextEdit::multiline(&mut self.brush.text)
                        .code_editor()
                        .desired_rows(6)
                        .desired_width(f32::INFINITY)
                        .layouter(&mut layouter),
                )
            })
            .inner;
        self.record_rect("brush:rules", r.rect);
        if self.brush.text != text_before {
            self.brush.preset = match PRESETS.iter().position(|(_, t)| *t == self.brush.text) {
                Some(i) => i,
                None => PRESETS.len(),
            };
            self.brush.reparse();
            edited = true;
        }
        // The message starts with the line and column of the fault.
        if let Some((_, _, message)) = &self.brush.error {
            let r = ui.colored_label(Color32::from_rgb(220, 80, 60), message);
            self.record_rect("brush:error", r.rect);
        }
        if edited && self.brush.error.is_none() {
            self.regrow_selected_brush();
        }
    }

    /// Applies the brush to the selected brush stroke (the live re-grow), one undo step
    /// per run of edits.
    fn regrow_selected_brush(&mut self) {
        let Some(si) =
            self.selected.filter(|&s| self.doc.strokes.get(s).is_some_and(|s| s.tool == Tool::Lsystem))
        else {
            return;
        };
        let field = self.brush.lsystem_field();
        let stroke = &self.doc.strokes[si];
        if stroke.lsystem.as_deref() == Some(field.as_str()) && stroke.params == self.brush.params {
            return;
        }
        if !self.brush_editing {
            self.history.push(self.doc.clone());
            self.brush_editing = true;
        }
        let before = self.doc.strokes[si].clone();
        self.doc.strokes[si].lsystem = Some(field);
        self.doc.strokes[si].params = self.brush.params.clone();
        self.rebuild();
        if self.build_error.is_some() {
            // Rules that parse but do not grow (a runaway, no F): keep the last tree.
            let e = self.build_error.take().unwrap_or_default();
            self.doc.strokes[si] = before;
            self.rebuild();
            self.status = Some(Status { text: format!("not applied: {e}"), error: true });
        } else {
            self.autosave();
        }
    }

    /// The multiplication panel: the selected branch is the example.
    pub(crate) fn multiply_panel(&mut self, ui: &mut Ui) {
        let example = self.selected.filter(|&s| {
            self.doc.strokes.get(s).is_some_and(|st| st.tool.lifts())
                && self.built.as_ref().is_some_and(|b| {
                    let bi = b.skeleton.branches.iter().position(|x| x.stroke == Some(s));
                    // Children the person drew or grew: twigs are not a pattern to copy.
                    bi.is_some_and(|bi| {
                        b.skeleton.branches.iter().any(|x| x.parent == Some(bi) && x.source != Source::Twig)
                    })
                })
        });
        match self.selected {
            Some(s) => ui.label(format!("example: stroke {s}")),
            None => ui.label(egui::RichText::new("Select a branch with children (Select tool)").small()),
        };
        // Twigs on the selected drawn branch, or not.
        if let Some(s) =
            self.selected.filter(|&s| self.doc.strokes.get(s).is_some_and(|st| st.tool == Tool::Branch))
        {
            let default = self.doc.settings.twigs.enabled;
            let mut on = self.doc.strokes[s].twigs.unwrap_or(default);
            if ui.checkbox(&mut on, "twigs on this branch").changed() {
                self.history.push(self.doc.clone());
                self.doc.strokes[s].twigs = (on != default).then_some(on);
                self.changed();
            }
        }
        ui.add(egui::Slider::new(&mut self.jitter, 0.0..=1.0).text("jitter"));
        ui.horizontal(|ui| {
            let m = ui.add_enabled(example.is_some(), egui::Button::new("Multiply"));
            self.record_rect("Multiply", m.rect);
            let p = ui.add_enabled(example.is_some(), egui::Button::new("Propagate"));
            self.record_rect("Propagate", p.rect);
            if let Some(e) = example {
                let op = Multiply { example: e, targets: None, jitter: self.jitter };
                if m.clicked() {
                    self.add_operation(Operation::Multiply(op));
                } else if p.clicked() {
                    self.add_operation(Operation::Propagate(op));
                }
            }
        });
        if !self.doc.operations.is_empty() {
            ui.label(egui::RichText::new(format!("{} operations", self.doc.operations.len())).small());
            if self.button(ui, "Remove operations", true) {
                self.history.push(self.doc.clone());
                self.doc.operations.clear();
                self.changed();
            }
        }
    }

    pub(crate) fn add_operation(&mut self, op: Operation) {
        let before = self.doc.clone();
        self.doc.operations.push(op);
        self.changed();
        if let Some(e) = self.build_error.clone() {
            // An operation that cannot apply is not kept, and leaves the history as it
            // was: no undo step, and the redo steps still there.
            self.doc.operations.pop();
            self.changed();
            self.status = Some(Status { text: e, error: true });
        } else {
            self.history.push(before);
        }
    }

    /// Leaf and allometry settings; returns whether a slider drag started and stopped
    /// (for one undo step per drag) through the same fields the branch sliders use.
    pub(crate) fn leaf_settings(ui: &mut Ui, s: &mut Settings) -> (bool, bool, bool) {
        let (mut start, mut stop, mut changed) = (false, false, false);
        let mut picked = false;
        let mut track = |r: egui::Response| {
            start |= r.drag_started();
            stop |= r.drag_stopped();
            changed |= r.changed();
        };
        // A species sets the look and the leaf and twig settings that suit it; each
        // can be changed after.
        let mut species = s.species;
        egui::ComboBox::from_label("species").selected_text(species_label(species)).show_ui(ui, |ui| {
            for option in treesketch_core::document::Species::ALL {
                ui.selectable_value(&mut species, option, species_label(option));
            }
        });
        if species != s.species {
            *s = species.habit(s);
            picked = true;
        }
        track(ui.checkbox(&mut s.leaves, "leaves"));
        let kinds = ["alternate", "opposite", "decussate", "whorled", "spiral"];
        let current = match s.leaf_arrangement {
            LeafArrangement::Alternate => 0,
            LeafArrangement::Opposite => 1,
            LeafArrangement::Decussate => 2,
            LeafArrangement::Whorled { .. } => 3,
            LeafArrangement::Spiral { .. } => 4,
        };
        let mut chosen = current;
        egui::ComboBox::from_label("arrangement").selected_text(kinds[current]).show_ui(ui, |ui| {
            for (i, k) in kinds.iter().enumerate() {
                ui.selectable_value(&mut chosen, i, *k);
            }
        });
        if chosen != current {
            s.leaf_arrangement = match chosen {
                0 => LeafArrangement::Alternate,
                1 => LeafArrangement::Opposite,
                2 => LeafArrangement::Decussate,
                3 => LeafArrangement::Whorled { n: 3 },
                _ => LeafArrangement::Spiral { angle: 137.5 },
            };
            picked = true;
        }
        match &mut s.leaf_arrangement {
            LeafArrangement::Whorled { n } => track(ui.add(egui::Slider::new(n, 3..=12).text("per whorl"))),
            LeafArrangement::Spiral { angle } => {
                track(ui.add(egui::Slider::new(angle, 1.0..=359.0).text("divergence °")))
            }
            _ => {}
        }
        track(ui.add(egui::Slider::new(&mut s.leaf_density, 0.0..=120.0).text("nodes / m")));
        track(ui.add(egui::Slider::new(&mut s.leaf_size, 0.02..=0.5).text("size m")));
        track(ui.add(egui::Slider::new(&mut s.leaf_size_variation, 0.0..=1.0).text("size variation")));
        track(ui.add(egui::Slider::new(&mut s.leaf_petiole_angle, 0.0..=90.0).text("petiole °")));
        track(ui.add(egui::Slider::new(&mut s.leaf_orders, 0..=6).text("leafy orders")));
        track(ui.add(egui::Slider::new(&mut s.leaf_cluster, 0..=12).text("leaves at shoot tips")));
        ui.label("Twigs");
        let t = &mut s.twigs;
        track(ui.checkbox(&mut t.enabled, "twigs on drawn branches"));
        ui.add_enabled_ui(t.enabled, |ui| {
            track(ui.add(egui::Slider::new(&mut t.density, 0.0..=20.0).text("laterals / m")));
            track(ui.add(egui::Slider::new(&mut t.orders, 1..=3).text("levels")));
            track(ui.add(egui::Slider::new(&mut t.angle, 10.0..=90.0).text("angle °")));
            track(ui.add(egui::Slider::new(&mut t.length_ratio, 0.05..=1.0).text("length ratio")));
        });
        ui.label("Allometry");
        let mut murray = s.allometry == Allometry::Murray;
        ui.horizontal(|ui| {
            let a = ui.selectable_value(&mut murray, false, "pipe r²");
            let b = ui.selectable_value(&mut murray, true, "Murray r^2.49");
            picked |= a.changed() || b.changed();
        });
        s.allometry = if murray { Allometry::Murray } else { Allometry::Pipe };
        track(ui.checkbox(&mut s.murray_angle, "Murray angle (grown)"));
        track(ui.add(egui::Slider::new(&mut s.gravity, -1.0..=1.0).text("gravity (grown)")));
        (start, stop, changed || picked)
    }
}

/// What the species menu shows for `species`.
fn species_label(species: treesketch_core::document::Species) -> &'static str {
    use treesketch_core::document::Species;
    match species {
        Species::Broadleaf => "broadleaf",
        Species::Birch => "birch",
        Species::RedOak => "red oak (autumn)",
        Species::Pine => "pine",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_count_characters() {
        let t = "ab\nδc(d\n";
        assert_eq!(offset_of(t, 1, 1), Some(0));
        assert_eq!(offset_of(t, 2, 2), Some(5));
        assert_eq!(offset_of(t, 2, 9), Some(8), "past the end of the line: its end");
    }

    #[test]
    fn brush_keeps_a_preset_name_until_edited() {
        let mut b = Brush::default();
        assert_eq!(b.lsystem_field(), PRESETS[0].0);
        b.text.push_str("\np9 : Q → F\n");
        b.reparse();
        assert!(b.error.is_none());
        assert!(b.lsystem_field().contains("p9"));
        b.text.push_str("p10 : Q → F(");
        b.reparse();
        let (line, _, msg) = b.error.clone().unwrap();
        assert!(line > 10 && !msg.is_empty());
    }
}
