//! The safety pilot's transmitter in the station: sticks from the keyboard or a gamepad and the
//! autonomous/manual switch, sent to the vehicle as `pilot` datagrams while the pilot link is
//! on. The panel samples the inputs ([`PilotPanel::sample`], in the app's logic step) and hands
//! the latest sample to the network side, which sends it at its own rate (50 Hz) on its own
//! timer ([`crate::link::pace_pilot`]): a window that stops repainting keeps the sticks held.
//!
//! Sticks are the stabiliser's inputs in [-1, 1] (body axes FLU): positive roll banks right,
//! positive elevate pitches nose down (forward), collective 0 is hover thrust, positive yaw
//! turns left. The keys spring back to centre when released, as RC sticks do (collective too:
//! centre is hover).
//!
//! | stick | keyboard | gamepad (RC "mode 2") |
//! |---|---|---|
//! | elevate | W / S | right stick up / down |
//! | roll | A / D | right stick left / right |
//! | collective | arrow up / down | left stick up / down |
//! | yaw | Q (left) / E (right) | left stick left / right |
//! | switch manual <-> auto | M | South button (A / cross) |
//!
//! The vehicle uses only the commander's samples, drops reordered ones and centres the sticks
//! when they stop coming (`[pilot] stale_after_s`). The panel reads no clock.

use eframe::egui::{self, Key, RichText};
use protocol::ControlWire;

use super::{BAD, OK, WARN};
use crate::channels::{PILOT_RATE_HZ, PilotLink, PilotOut};
use crate::station::Station;

/// How far a held key deflects its stick.
pub const KEY_DEFLECTION: f64 = 0.5;
/// Gamepad stick values below this are noise around centre.
#[cfg(feature = "gamepad")]
const GAMEPAD_DEADZONE: f32 = 0.05;

/// What a gamepad gave this frame.
#[derive(Debug, Clone, Copy, Default)]
struct PadState {
    sticks: Option<[f64; 4]>,
    toggle: bool,
}

/// A gamepad through gilrs, when the machine has one (and the input subsystem is there). Only
/// in builds with the `gamepad` feature: gilrs links libudev, whose -dev package a fresh
/// machine lacks (`scripts/setup.sh` installs it and the test command turns the feature on).
#[cfg(feature = "gamepad")]
struct Gamepad {
    gilrs: gilrs::Gilrs,
}

#[cfg(feature = "gamepad")]
impl std::fmt::Debug for Gamepad {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gamepad").field("connected", &self.gilrs.gamepads().count()).finish()
    }
}

#[cfg(feature = "gamepad")]
impl Gamepad {
    /// None when gamepads cannot be read here (no input subsystem): the keyboard still works.
    fn open() -> Option<Gamepad> {
        gilrs::Gilrs::new().ok().map(|gilrs| Gamepad { gilrs })
    }

    fn connected(&self) -> bool {
        self.gilrs.gamepads().next().is_some()
    }

    fn poll(&mut self) -> PadState {
        let mut toggle = false;
        while let Some(ev) = self.gilrs.next_event() {
            if let gilrs::EventType::ButtonPressed(gilrs::Button::South, _) = ev.event {
                toggle = true;
            }
        }
        let sticks = self.gilrs.gamepads().next().map(|(_, pad)| {
            let axis = |a: gilrs::Axis| {
                let v = pad.value(a);
                if v.abs() < GAMEPAD_DEADZONE { 0.0 } else { f64::from(v).clamp(-1.0, 1.0) }
            };
            [
                axis(gilrs::Axis::RightStickX),
                axis(gilrs::Axis::RightStickY),
                axis(gilrs::Axis::LeftStickY),
                // Stick right turns right, which is negative yaw (counter-clockwise positive).
                -axis(gilrs::Axis::LeftStickX),
            ]
        });
        PadState { sticks, toggle }
    }
}

/// Built without the `gamepad` feature: there is never a gamepad, the keys fly.
#[cfg(not(feature = "gamepad"))]
#[derive(Debug)]
enum Gamepad {}

#[cfg(not(feature = "gamepad"))]
impl Gamepad {
    fn open() -> Option<Gamepad> {
        None
    }

    fn connected(&self) -> bool {
        match *self {}
    }

    fn poll(&mut self) -> PadState {
        match *self {}
    }
}

/// What the panel says when gamepads cannot be read.
const NO_GAMEPAD: &str = if cfg!(feature = "gamepad") {
    "no gamepad support here"
} else {
    "no gamepad support in this build (cargo feature `gamepad`)"
};

/// The pilot panel.
#[derive(Debug)]
pub struct PilotPanel {
    link: PilotLink,
    gamepad: Option<Gamepad>,
    /// Whether pilot samples are being sent (the panel flies the vehicle's receiver).
    pub link_on: bool,
    /// The switch: true asks for manual control.
    pub manual: bool,
    /// `[roll, elevate, collective, yaw]` now.
    pub sticks: [f64; 4],
    /// Whether the keys fly the sticks (off while the operator types into a field elsewhere).
    pub keyboard: bool,
}

/// The sticks from the keys held now (centred when none).
pub fn sticks_from_keys(i: &egui::InputState) -> [f64; 4] {
    let axis = |plus: Key, minus: Key| {
        let mut v = 0.0;
        if i.key_down(plus) {
            v += KEY_DEFLECTION;
        }
        if i.key_down(minus) {
            v -= KEY_DEFLECTION;
        }
        v
    };
    [
        axis(Key::D, Key::A),
        axis(Key::W, Key::S),
        axis(Key::ArrowUp, Key::ArrowDown),
        axis(Key::Q, Key::E),
    ]
}

impl PilotPanel {
    /// A panel with the keyboard only (tests, machines without gamepads).
    pub fn new(link: PilotLink) -> Self {
        Self {
            link,
            gamepad: None,
            link_on: false,
            manual: false,
            sticks: [0.0; 4],
            keyboard: true,
        }
    }

    /// Samples the network side has sent so far.
    pub fn sent(&self) -> u64 {
        self.link.sent()
    }

    /// Also reads the first gamepad, if gamepads can be read on this machine at all.
    pub fn open_gamepad(&mut self) {
        self.gamepad = Gamepad::open();
    }

    pub fn has_gamepad_support(&self) -> bool {
        self.gamepad.is_some()
    }

    /// Flips the switch. Switching to manual turns the pilot link on (the vehicle must hear
    /// it); the link stays on after a switch back so the vehicle hears "auto" too.
    pub fn toggle_switch(&mut self) {
        self.manual = !self.manual;
        if self.manual {
            self.link_on = true;
        }
    }

    /// Reads the inputs and hands the sample to the link (or nothing, while the pilot link is
    /// off). Called once per pass of the app's logic, before any panel draws.
    pub fn sample(&mut self, ctx: &egui::Context) {
        let keys_free = self.keyboard && !ctx.egui_wants_keyboard_input();
        let (keys, toggle_key) = ctx.input(|i| {
            (
                if keys_free { sticks_from_keys(i) } else { [0.0; 4] },
                keys_free && i.key_pressed(Key::M),
            )
        });
        let pad = self.gamepad.as_mut().map(Gamepad::poll).unwrap_or_default();
        if toggle_key || pad.toggle {
            self.toggle_switch();
        }
        // A key held wins over the gamepad's stick on the same axis.
        let pad_sticks = pad.sticks.unwrap_or([0.0; 4]);
        for (k, s) in self.sticks.iter_mut().enumerate() {
            *s = if keys[k] != 0.0 { keys[k] } else { pad_sticks[k] };
        }
        self.publish();
        if self.link_on {
            // Keep reading the sticks at the pilot rate while the link is on (the sending
            // does not depend on it).
            ctx.request_repaint_after(std::time::Duration::from_secs_f64(1.0 / PILOT_RATE_HZ));
        }
    }

    /// Hands the current sample (or none, with the link off) to the network side.
    fn publish(&self) {
        let sample = PilotOut { sticks: self.sticks, manual: self.manual };
        self.link.set(self.link_on.then_some(sample));
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, station: &Station) {
        ui.heading("Pilot");
        let (who, color) = control_text(station);
        ui.label(RichText::new(who).strong().color(color));
        ui.horizontal(|ui| {
            let label = if self.manual { "Switch: MANUAL" } else { "Switch: AUTO" };
            let b =
                egui::Button::new(RichText::new(label).strong()).min_size(egui::vec2(120.0, 0.0));
            if ui.add(b).on_hover_text("M key, or the gamepad's South button").clicked() {
                self.toggle_switch();
            }
            // Only in auto may the link go off: in manual the vehicle would fly on centred sticks.
            ui.add_enabled_ui(!self.manual, |ui| ui.checkbox(&mut self.link_on, "pilot link on"));
        });
        // A click above changes what is sent at once, not at the next logic pass.
        self.publish();
        let [r, e, c, y] = self.sticks;
        ui.label(format!("roll {r:+.2}  elevate {e:+.2}  collective {c:+.2}  yaw {y:+.2}"));
        ui.label(if self.link_on {
            format!("sending at {PILOT_RATE_HZ:.0} Hz ({} sent)", self.sent())
        } else {
            "pilot link off".to_string()
        });
        let pads = match &self.gamepad {
            Some(g) if g.connected() => "gamepad connected",
            Some(_) => "no gamepad connected",
            None => NO_GAMEPAD,
        };
        ui.label(RichText::new(format!("keys W/S A/D arrows Q/E, M switch; {pads}")).small());
        if self.manual && !station.holds_command() {
            ui.label(
                RichText::new("this station is not the commander: the vehicle ignores its sticks")
                    .color(WARN),
            );
        }
    }
}

/// Who flies, from the latest telemetry, for the banner and the panel.
pub fn control_text(station: &Station) -> (String, egui::Color32) {
    match &station.latest {
        None => ("CONTROL: unknown (no telemetry)".into(), WARN),
        Some(t) => match t.control {
            ControlWire::Computer => (format!("CONTROL: COMPUTER ({})", mode_name(t.mode)), OK),
            ControlWire::Pilot => {
                let age = t.pilot_age_s.map_or(String::new(), |a| format!(", sticks {a:.2} s old"));
                (format!("CONTROL: PILOT{age}"), BAD)
            }
            ControlWire::Other => ("CONTROL: unknown to this station".into(), WARN),
        },
    }
}

/// The mode as the operator reads it.
pub fn mode_name(m: protocol::ModeWire) -> &'static str {
    use protocol::ModeWire as M;
    match m {
        M::Assisted => "assisted",
        M::Landing => "landing",
        M::Idle => "idle",
        M::TakingOff => "taking off",
        M::Manual => "manual",
        M::Other => "other",
    }
}
