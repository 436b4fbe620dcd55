//! The link panel (state, round trip, loss, silence, who holds command) and the non-modal alerts
//! shown over the window when the link is lost or comes back.

use eframe::egui::{self, RichText};

use super::{BAD, OK, WARN};
use crate::station::{AlertKind, LinkView, SILENCE_S, Station};

/// What the link panel says about the connection, and in which colour.
pub fn link_summary(view: &LinkView) -> (String, egui::Color32) {
    match view {
        LinkView::Starting => ("starting".into(), WARN),
        LinkView::Connected => ("connected".into(), OK),
        LinkView::Connecting { attempt, last_error, auth_refused } => {
            let mut s = format!("connecting (attempt {attempt})");
            if *auth_refused {
                s.push_str(
                    "\ncertificate refused: the vehicle and this station do not trust each other's \
                     certificates (check --auth-dir); retrying",
                );
            } else if let Some(e) = last_error {
                s.push_str(&format!("\nlast attempt: {e}; retrying"));
            }
            (s, if *auth_refused { BAD } else { WARN })
        }
        LinkView::Lost { reason, auth_refused } => {
            let s = if *auth_refused {
                format!("certificate refused ({reason}); check --auth-dir; retrying")
            } else {
                format!("no link: {reason}; retrying")
            };
            (s, BAD)
        }
        LinkView::Closed => ("closed".into(), BAD),
        LinkView::Fatal(why) => (format!("cannot connect: {why}"), BAD),
    }
}

#[derive(Debug, Default)]
pub struct LinkPanel;

impl LinkPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, station: &Station, now_s: f64) {
        ui.heading("Link");
        let (text, color) = link_summary(&station.link.view);
        ui.label(RichText::new(text).color(color));
        egui::Grid::new("link-grid").num_columns(2).show(ui, |ui| {
            if let Some(w) = &station.welcome {
                ui.label("vehicle");
                ui.label(format!(
                    "{}{}",
                    w.vehicle_name,
                    if w.simulated { " (simulated)" } else { "" }
                ));
                ui.end_row();
            }
            ui.label("latency");
            // The client does not expose the heartbeat RTT; the telemetry's one-way age (valid
            // with agreeing clocks) stands in for it.
            match station.latency_us {
                Some(us) => {
                    ui.label(format!("{:.1} ms one-way (telemetry age)", us as f64 / 1000.0))
                }
                None => ui.label("—"),
            };
            ui.end_row();
            ui.label("command RTT");
            match station.command_round_trip_s {
                Some(s) => ui.label(format!("{:.1} ms (last command)", s * 1000.0)),
                None => ui.label("— (no command yet)"),
            };
            ui.end_row();
            ui.label("loss");
            ui.label(format!(
                "{:.1} % ({} of {} samples)",
                100.0 * station.loss.fraction(),
                station.loss.missed,
                station.loss.missed + station.loss.received
            ));
            ui.end_row();
            ui.label("last heard");
            match station.silence_s(now_s) {
                Some(s) if s > SILENCE_S => {
                    ui.label(RichText::new(format!("{s:.1} s ago")).color(BAD))
                }
                Some(s) => ui.label(format!("{:.0} ms ago", s * 1000.0)),
                None => ui.label("never"),
            };
            ui.end_row();
            ui.label("command");
            let who = match (station.commander, station.station_id) {
                (None, _) => RichText::new("nobody holds command").color(WARN),
                (Some(c), Some(me)) if c == me => RichText::new("this station").color(OK),
                (Some(c), _) => RichText::new(format!("station {c:016x}")).color(WARN),
            };
            ui.label(who);
            ui.end_row();
            if let Some(t) = &station.latest {
                ui.label("stations");
                ui.label(t.stations.to_string());
                ui.end_row();
            }
        });
    }
}

/// Draws the current alerts in the top-right corner without blocking anything beneath.
pub fn show_alerts(ctx: &egui::Context, station: &Station) {
    if station.alerts.is_empty() {
        return;
    }
    egui::Area::new(egui::Id::unique("gcs-alerts"))
        .anchor(egui::Align2::RIGHT_TOP, egui::vec2(-12.0, 40.0))
        .interactable(false)
        .order(egui::Order::Foreground)
        .show(ctx, |ui| {
            for a in &station.alerts {
                let color = match a.kind {
                    AlertKind::LinkLost | AlertKind::Vehicle => BAD,
                    AlertKind::Reconnected => OK,
                };
                egui::Frame::popup(ui.style()).show(ui, |ui| {
                    ui.label(RichText::new(&a.text).color(color).strong());
                });
            }
        });
}
