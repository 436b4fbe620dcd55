//! The telemetry panel: position, velocity and attitude of the estimate, the platform estimate,
//! the GPS-to-vision offset and the estimator's gating counts.
//!
//! Frames: world ENU metres and m/s; attitude shown in degrees (roll, pitch, yaw ZYX, yaw
//! counter-clockwise from east), headings likewise.

use eframe::egui::{self, RichText};
use protocol::SourceCountsWire;

use crate::station::Station;

fn v3(v: [f64; 3], digits: usize) -> String {
    format!("{:+.*}  {:+.*}  {:+.*}", digits, v[0], digits, v[1], digits, v[2])
}

fn counts(c: &SourceCountsWire) -> String {
    format!(
        "{} fused · {} gated · {} invalid · {} stale",
        c.fused, c.rejected_gate, c.rejected_invalid, c.rejected_stale
    )
}

#[derive(Debug, Default)]
pub struct TelemetryPanel;

impl TelemetryPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, station: &Station) {
        ui.heading("Telemetry");
        let Some(t) = &station.latest else {
            ui.label("no telemetry yet");
            return;
        };
        let s = &t.state;
        egui::Grid::new("telemetry-grid").num_columns(2).striped(true).show(ui, |ui| {
            ui.label("time");
            ui.label(format!(
                "{:.2} s  (mode {:?}{})",
                t.time_s,
                t.mode,
                if t.landed { ", landed" } else { "" }
            ));
            ui.end_row();
            ui.label("position m");
            ui.label(v3(s.pos_in_world_m, 2));
            ui.end_row();
            ui.label("± std m");
            ui.label(v3(s.pos_std_m, 2));
            ui.end_row();
            ui.label("velocity m/s");
            ui.label(v3(s.vel_in_world_mps, 2));
            ui.end_row();
            ui.label("roll pitch yaw °");
            ui.label(v3(s.euler_rad.map(f64::to_degrees), 1));
            ui.end_row();
            ui.label("platform m");
            ui.label(format!(
                "{}  hdg {:.1}°",
                v3(s.platform_pos_in_world_m, 2),
                s.platform_heading_rad.to_degrees()
            ));
            ui.end_row();
            ui.label("rel. ± std m");
            ui.label(v3(s.rel_pos_std_m, 2));
            ui.end_row();
            ui.label("reference m");
            ui.label(v3(t.reference.pos_in_world_m, 2));
            ui.end_row();
            ui.label("GPS − vision m");
            match station.gps_minus_vision_m() {
                Some(d) => ui.label(v3(d, 2)),
                None => ui.label("no recent vision"),
            };
            ui.end_row();
            let d = &t.diagnostics;
            ui.label("GPS");
            ui.label(counts(&d.gps));
            ui.end_row();
            ui.label("compass");
            ui.label(counts(&d.compass));
            ui.end_row();
            ui.label("vision");
            ui.label(counts(&d.vision));
            ui.end_row();
            if let Some(v) = t.vision.last() {
                ui.label("vision fix");
                ui.label(format!("{} corners, {:.2} px rms", v.corners, v.reprojection_rms_px));
                ui.end_row();
            }
            if let Some(why) = &d.last_rejection {
                ui.label("last rejection");
                ui.label(why.as_str());
                ui.end_row();
            }
            if let Some(truth) = &t.truth {
                ui.label(RichText::new("truth m").weak());
                ui.label(RichText::new(v3(truth.pos_in_world_m, 2)).weak());
                ui.end_row();
                let err: [f64; 3] =
                    std::array::from_fn(|i| s.pos_in_world_m[i] - truth.pos_in_world_m[i]);
                ui.label(RichText::new("estimate error m").weak());
                ui.label(RichText::new(v3(err, 2)).weak());
                ui.end_row();
            }
        });
    }
}
