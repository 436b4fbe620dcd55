//! The link panel (state, round trip, loss, silence, who holds command, the vehicle's MAVLink
//! endpoint: its drop counts and ground stations) and the non-modal alerts shown over the
//! window when the link is lost or comes back.

use eframe::egui::{self, RichText};
use protocol::msg::{MavlinkDropsWire, MavlinkPeerWire};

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

/// The MAVLink endpoint's drop counts in one line, as the link panel shows them.
pub fn mavlink_drops_text(d: &MavlinkDropsWire) -> String {
    format!(
        "{} unsigned, {} wrongly signed, {} replayed, {} malformed, {} unknown ids, {} refused",
        d.unsigned, d.wrongly_signed, d.replayed, d.malformed, d.unknown_id, d.refused
    )
}

/// Whether any frame or command was dropped (the panel then shows the counts in the warning
/// colour: someone sends what the vehicle does not obey).
pub fn mavlink_dropped_any(d: &MavlinkDropsWire) -> bool {
    d.unsigned + d.wrongly_signed + d.replayed + d.malformed + d.unknown_id + d.refused > 0
}

/// One MAVLink ground station in one line: ids, address, signing, role, heartbeat age.
pub fn mavlink_peer_text(p: &MavlinkPeerWire) -> String {
    format!(
        "MAVLink {}/{} at {}, {}, {}, heartbeat {:.1} s ago{}",
        p.system_id,
        p.component_id,
        p.address,
        if p.signed { "signed" } else { "UNSIGNED" },
        if p.commander { "commander" } else { "observer" },
        p.heartbeat_age_s,
        if p.connected { "" } else { " (lost)" }
    )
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
                (Some(c), _) => {
                    let mav = station
                        .latest
                        .as_ref()
                        .and_then(|t| t.mavlink.as_ref())
                        .and_then(|m| m.peers.iter().find(|p| p.station_id == c));
                    let text = match mav {
                        Some(p) => format!("MAVLink station {}/{}", p.system_id, p.component_id),
                        None => format!("station {c:016x}"),
                    };
                    RichText::new(text).color(WARN)
                }
            };
            ui.label(who);
            ui.end_row();
            if let Some(t) = &station.latest {
                ui.label("stations");
                // QUIC and MAVLink stations alike; the MAVLink ones are listed below.
                let mav = t
                    .mavlink
                    .as_ref()
                    .map_or(0, |m| m.peers.iter().filter(|p| p.connected).count());
                ui.label(format!("{} connected ({mav} on MAVLink)", t.stations));
                ui.end_row();
                if let Some(m) = &t.mavlink {
                    ui.label("MAVLink dropped");
                    let text = mavlink_drops_text(&m.dropped);
                    let color = if mavlink_dropped_any(&m.dropped) { WARN } else { OK };
                    ui.label(RichText::new(text).color(color));
                    ui.end_row();
                    for p in &m.peers {
                        ui.label("MAVLink peer");
                        let color = match (p.connected, p.signed) {
                            (false, _) => BAD,
                            (true, false) => WARN,
                            (true, true) => OK,
                        };
                        ui.label(RichText::new(mavlink_peer_text(p)).color(color));
                        ui.end_row();
                    }
                }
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
