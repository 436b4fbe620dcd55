//! Mode buttons (Assisted, Land, Hold, Abort), the go-to entry and command authority. A press
//! sends an [`Outgoing`] command on the link channel and the button shows "pending" until the
//! vehicle's result for that command comes back, then the result (accepted, or refused and why).
//!
//! Frames: the go-to point is in the world frame (ENU metres); its yaw is entered in degrees
//! (counter-clockwise from east) and sent in radians.

use eframe::egui::{self, RichText};
use protocol::{Command, CommandResult, ModeRequest, RejectCode};
use tokio::sync::mpsc::UnboundedSender;

use super::{BAD, OK, WARN};
use crate::channels::Outgoing;

/// Which control a command came from (one status line per control).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Control {
    Assisted,
    Land,
    Hold,
    Abort,
    GoTo,
    TakeCommand,
    ReleaseCommand,
    PlatformPrior,
    TakeOff,
}

impl Control {
    pub fn label(self) -> &'static str {
        match self {
            Control::Assisted => "Assisted",
            Control::Land => "Land",
            Control::Hold => "Hold",
            Control::Abort => "Abort",
            Control::GoTo => "Go to",
            Control::TakeCommand => "Take command",
            Control::ReleaseCommand => "Release command",
            Control::PlatformPrior => "Set platform prior",
            Control::TakeOff => "Take off",
        }
    }
}

/// Where one command stands.
#[derive(Debug, Clone, PartialEq)]
pub enum CommandState {
    Pending,
    Done(CommandResult),
    /// The channel to the network side is gone.
    NotSent,
}

/// One command sent from a control.
#[derive(Debug, Clone, PartialEq)]
pub struct Sent {
    pub ticket: u64,
    pub control: Control,
    pub command: Command,
    pub state: CommandState,
    /// When it was handed to the link, for the command round trip.
    pub sent_at: std::time::Instant,
}

/// The command panel.
#[derive(Debug)]
pub struct CommandPanel {
    sender: UnboundedSender<Outgoing>,
    next_ticket: u64,
    /// Newest last; the latest per control is what its status shows.
    pub sent: Vec<Sent>,
    goto: [String; 4],
    prior: [String; 3],
    /// The take-off height field, metres above the ground.
    takeoff_m: String,
    /// Whether the vehicle has a platform to land on (telemetry's `platform_known`; `None`
    /// before any telemetry). Without one Land is refused, so the panel says what is missing.
    pub platform_known: Option<bool>,
}

/// The text of a result for the operator.
pub fn describe(result: &CommandResult) -> String {
    if result.is_accepted() {
        return if result.duplicate {
            "accepted (already applied)".into()
        } else {
            "accepted".into()
        };
    }
    let code = match result.code {
        Some(RejectCode::NotCommander) => "not the commander",
        Some(RejectCode::InvalidArgument) => "invalid argument",
        Some(RejectCode::WrongMode) => "wrong mode",
        Some(RejectCode::Unsupported) => "unsupported",
        Some(RejectCode::StaleId) => "stale id",
        Some(RejectCode::Timeout) => "no answer",
        Some(RejectCode::Unknown) | None => "refused",
    };
    if result.reason.is_empty() {
        format!("refused: {code}")
    } else {
        format!("refused: {code}: {}", result.reason)
    }
}

impl CommandPanel {
    pub fn new(sender: UnboundedSender<Outgoing>) -> Self {
        Self {
            sender,
            next_ticket: 1,
            sent: Vec::new(),
            goto: ["0".into(), "0".into(), "5".into(), String::new()],
            prior: ["12".into(), "6".into(), "30".into()],
            takeoff_m: "5".into(),
            platform_known: None,
        }
    }

    /// Sends a command from `control`; returns its ticket.
    pub fn send(&mut self, control: Control, command: Command) -> u64 {
        let ticket = self.next_ticket;
        self.next_ticket += 1;
        let state = match self.sender.send(Outgoing { ticket, command: command.clone() }) {
            Ok(()) => CommandState::Pending,
            Err(_) => CommandState::NotSent,
        };
        // Keep the list short: the history only needs the recent commands.
        if self.sent.len() >= 64 {
            self.sent.remove(0);
        }
        self.sent.push(Sent {
            ticket,
            control,
            command,
            state,
            sent_at: std::time::Instant::now(),
        });
        ticket
    }

    /// Records the vehicle's result for a ticket; returns the command's round trip (press to
    /// result) when the vehicle answered (not for a local timeout).
    pub fn on_result(&mut self, ticket: u64, result: CommandResult) -> Option<std::time::Duration> {
        let s = self.sent.iter_mut().find(|s| s.ticket == ticket)?;
        let answered = result.code != Some(RejectCode::Timeout);
        s.state = CommandState::Done(result);
        answered.then(|| s.sent_at.elapsed())
    }

    fn latest(&self, control: Control) -> Option<&Sent> {
        self.sent.iter().rev().find(|s| s.control == control)
    }

    fn status_text(&self, control: Control, ui: &mut egui::Ui) {
        match self.latest(control).map(|s| &s.state) {
            None => {}
            Some(CommandState::Pending) => {
                ui.label(RichText::new("pending…").color(WARN));
            }
            Some(CommandState::NotSent) => {
                ui.label(RichText::new("not sent: link task gone").color(BAD));
            }
            Some(CommandState::Done(r)) => {
                ui.label(RichText::new(describe(r)).color(if r.is_accepted() { OK } else { BAD }));
            }
        }
    }

    fn button(&mut self, ui: &mut egui::Ui, control: Control, command: Command) {
        ui.horizontal(|ui| {
            let pending =
                matches!(self.latest(control).map(|s| &s.state), Some(CommandState::Pending));
            let button = egui::Button::new(RichText::new(control.label()).strong())
                .min_size(egui::vec2(90.0, 0.0));
            // A pending command keeps its button pressable: the vehicle dedupes, and an
            // operator must be able to insist on Abort.
            let resp = ui.add(button);
            if resp.clicked() {
                self.send(control, command);
            }
            if pending {
                resp.on_hover_text("waiting for the vehicle's answer");
            }
            self.status_text(control, ui);
        });
    }

    pub fn ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Commands");
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.takeoff_m)
                    .hint_text("height m")
                    .desired_width(42.0),
            );
            ui.label("m");
            match parse_takeoff(&self.takeoff_m) {
                Ok(cmd) => {
                    if ui.button(RichText::new("Take off").strong()).clicked() {
                        self.send(Control::TakeOff, cmd);
                    }
                    self.status_text(Control::TakeOff, ui);
                }
                Err(why) => {
                    ui.add_enabled(false, egui::Button::new("Take off"));
                    ui.label(RichText::new(why).color(BAD));
                }
            }
        });
        self.button(ui, Control::Assisted, Command::SetMode { mode: ModeRequest::Assisted });
        if self.platform_known == Some(false) {
            // The vehicle would refuse it: say what is missing instead of offering the press.
            ui.horizontal(|ui| {
                ui.add_enabled(
                    false,
                    egui::Button::new(RichText::new(Control::Land.label()).strong())
                        .min_size(egui::vec2(90.0, 0.0)),
                );
                ui.label(RichText::new(NO_PLATFORM).color(WARN));
            });
        } else {
            self.button(ui, Control::Land, Command::SetMode { mode: ModeRequest::Landing });
        }
        self.button(ui, Control::Hold, Command::Hold);
        self.button(ui, Control::Abort, Command::Abort);

        ui.separator();
        ui.label("Go to (world ENU, m; yaw in degrees, empty keeps heading)");
        ui.horizontal(|ui| {
            for (text, hint) in self.goto.iter_mut().zip(["x", "y", "z", "yaw°"]) {
                ui.add(egui::TextEdit::singleline(text).hint_text(hint).desired_width(42.0));
            }
        });
        let goto = parse_goto(&self.goto);
        ui.horizontal(|ui| match goto {
            Ok(cmd) => {
                if ui.button(RichText::new("Go to").strong()).clicked() {
                    self.send(Control::GoTo, cmd);
                }
                self.status_text(Control::GoTo, ui);
            }
            Err(why) => {
                ui.add_enabled(false, egui::Button::new("Go to"));
                ui.label(RichText::new(why).color(BAD));
            }
        });

        ui.separator();
        ui.label("Platform prior (world ENU, m; heading in degrees)");
        ui.horizontal(|ui| {
            for (text, hint) in self.prior.iter_mut().zip(["x", "y", "hdg°"]) {
                ui.add(egui::TextEdit::singleline(text).hint_text(hint).desired_width(42.0));
            }
        });
        let prior = parse_prior(&self.prior);
        ui.horizontal(|ui| match prior {
            Ok(cmd) => {
                if ui.button("Set prior").clicked() {
                    self.send(Control::PlatformPrior, cmd);
                }
                self.status_text(Control::PlatformPrior, ui);
            }
            Err(why) => {
                ui.add_enabled(false, egui::Button::new("Set prior"));
                ui.label(RichText::new(why).color(BAD));
            }
        });

        ui.separator();
        self.button(ui, Control::TakeCommand, Command::TakeCommand);
        self.button(ui, Control::ReleaseCommand, Command::ReleaseCommand);
    }
}

/// What the panel says beside a Land it cannot offer.
pub const NO_PLATFORM: &str =
    "no platform to land on: press Set prior below (or fly until the camera sees it)";

fn number(s: &str, name: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("{name}: `{}` is not a number", s.trim())),
    }
}

/// The go-to command from the entry fields (x, y, z in metres, optional yaw in degrees).
pub fn parse_goto(fields: &[String; 4]) -> Result<Command, String> {
    let x = number(&fields[0], "x")?;
    let y = number(&fields[1], "y")?;
    let z = number(&fields[2], "z")?;
    let yaw_rad = if fields[3].trim().is_empty() {
        None
    } else {
        Some(number(&fields[3], "yaw")?.to_radians())
    };
    Ok(Command::GoTo { pos_in_world_m: [x, y, z], yaw_rad })
}

/// The take-off command from the height field (metres above the ground, positive).
pub fn parse_takeoff(field: &str) -> Result<Command, String> {
    let h = number(field, "height")?;
    if h <= 0.0 {
        return Err(format!("height: {h} m must be positive"));
    }
    Ok(Command::TakeOff { height_m: h })
}

fn parse_prior(fields: &[String; 3]) -> Result<Command, String> {
    let x = number(&fields[0], "x")?;
    let y = number(&fields[1], "y")?;
    let heading = number(&fields[2], "heading")?;
    Ok(Command::SetPlatformPrior { pos_in_world_m: [x, y, 0.0], heading_rad: heading.to_radians() })
}

#[cfg(test)]
#[expect(clippy::float_cmp, reason = "parsed literals compare exactly")]
mod tests {
    use super::*;

    #[test]
    fn goto_parses_and_refuses() {
        let ok = parse_goto(&["1".into(), "-2.5".into(), "4".into(), "90".into()]);
        match ok {
            Ok(Command::GoTo { pos_in_world_m, yaw_rad: Some(y) }) => {
                assert_eq!(pos_in_world_m, [1.0, -2.5, 4.0]);
                assert!((y - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        assert!(parse_goto(&["1".into(), "x".into(), "4".into(), String::new()]).is_err());
        assert!(matches!(
            parse_goto(&["1".into(), "2".into(), "4".into(), String::new()]),
            Ok(Command::GoTo { yaw_rad: None, .. })
        ));
    }

    #[test]
    fn refusal_text_names_code_and_reason() {
        let r = CommandResult::rejected(3, RejectCode::WrongMode, "not hovering");
        assert_eq!(describe(&r), "refused: wrong mode: not hovering");
        assert_eq!(describe(&CommandResult::accepted(1)), "accepted");
    }
}
