//! The landing-step panel (paper, Algorithm 2): the reference height `rh` above the platform,
//! and `d` (horizontal distance to the platform), `s` (speed) and `a` (height error) live against
//! the current step's thresholds; each condition is lit green when it holds and red when it is
//! what keeps the descent back. Then the helicopter relative to the platform (distance, height,
//! horizontal and vertical speed), which on a moving platform (a truck) is what the landing must
//! bring to zero, not the ground speed. Below, the history of step changes.

use eframe::egui::{self, RichText};
use protocol::msg::RelativeMotion;
use protocol::{LandingStep, ModeWire};

use super::{BAD, OK};
use crate::station::Station;

/// One condition of a step: value, threshold, and whether it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    pub name: &'static str,
    pub unit: &'static str,
    pub value: f64,
    pub max: Option<f64>,
}

impl Condition {
    /// Holds when below its threshold (Algorithm 2 compares with `<`); a missing threshold
    /// (after the last step) holds trivially.
    pub fn holds(&self) -> bool {
        self.max.is_none_or(|m| self.value < m)
    }
}

/// The three conditions of a step in the paper's order.
pub fn conditions(step: &LandingStep) -> [Condition; 3] {
    [
        Condition { name: "d", unit: "m", value: step.d_m, max: step.d_max_m },
        Condition { name: "s", unit: "m/s", value: step.s_mps, max: step.s_max_mps },
        Condition { name: "a", unit: "m", value: step.a_m, max: step.a_max_m },
    ]
}

/// The names of the conditions that block the descent, as the panel shows them.
pub fn blocking(step: &LandingStep) -> Vec<&'static str> {
    conditions(step).into_iter().filter(|c| !c.holds()).map(|c| c.name).collect()
}

/// The relative motion's line as the panel shows it.
pub fn relative_text(r: &RelativeMotion) -> String {
    format!(
        "relative to the platform: {:.2} m away, {:.2} m above; speed {:.2} m/s horizontal, {:+.2} m/s vertical",
        r.distance_m, r.height_m, r.horizontal_speed_mps, r.vertical_speed_mps
    )
}

/// The platform's own ground speed, when it moves (a truck), as the panel shows it.
pub fn platform_speed_text(v: [f64; 3]) -> Option<String> {
    let h = v[0].hypot(v[1]);
    (h >= 0.05).then(|| format!("platform moving at {h:.2} m/s ({:.1} km/h)", h * 3.6))
}

#[derive(Debug, Default)]
pub struct LandingPanel;

impl LandingPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, station: &Station) {
        ui.heading("Landing step");
        let Some(t) = &station.latest else {
            ui.label("no telemetry yet");
            return;
        };
        match (&t.landing, t.mode) {
            (Some(step), _) => step_ui(ui, step),
            (None, ModeWire::Landing) => {
                ui.label("landing mode, no step reported");
            }
            (None, _) => {
                ui.label(if t.landed { "landed" } else { "not landing (assisted mode)" });
            }
        }
        if t.state.platform_known {
            ui.label(relative_text(&t.state.relative_to_platform()));
            if let Some(text) = platform_speed_text(t.state.platform_velocity()) {
                ui.label(text);
            }
        }
        ui.separator();
        ui.label(RichText::new("Step history").strong());
        if station.steps.is_empty() {
            ui.label("no step changes yet");
        }
        egui::ScrollArea::vertical().id_salt("step-history").max_height(90.0).show(ui, |ui| {
            for s in station.steps.iter().rev() {
                ui.label(format!(
                    "t = {:7.1} s   rh {:+.1} m -> {:+.1} m",
                    s.time_s, s.from_rh_m, s.to_rh_m
                ));
            }
        });
    }
}

fn step_ui(ui: &mut egui::Ui, step: &LandingStep) {
    ui.label(RichText::new(format!("rh = {:.1} m above the platform", step.rh_m)).strong());
    egui::Grid::new("landing-conditions").num_columns(3).striped(true).show(ui, |ui| {
        for c in conditions(step) {
            let (color, verdict) = if c.holds() { (OK, "ok") } else { (BAD, "blocks") };
            ui.label(RichText::new(c.name).strong().color(color));
            let text = match c.max {
                Some(m) => format!("{:.2} {} < {:.2}", c.value, c.unit, m),
                None => format!("{:.2} {}", c.value, c.unit),
            };
            ui.label(RichText::new(text).color(color));
            ui.label(RichText::new(verdict).color(color));
            ui.end_row();
        }
    });
    let blocked = blocking(step);
    if !step.blocked_by.is_empty() {
        ui.label(RichText::new(format!("held back by: {}", step.blocked_by)).color(BAD));
    } else if !blocked.is_empty() {
        ui.label(RichText::new(format!("held back by: {}", blocked.join(", "))).color(BAD));
    } else if step.d_max_m.is_none() {
        ui.label("final step: descending to touchdown");
    } else {
        ui.label(RichText::new("all conditions hold: stepping down").color(OK));
    }
}
