//! The windowed station: an eframe app that lays the panels out around the 3D view. Each pass
//! runs in two steps, as eframe 0.37's `App` has them: [`StationApp::logic`] drains the link's
//! inbox (never waiting on it), streams what it receives to Rerun (`--rerun`, through
//! the `recorder` crate, the same recorder the headless commands use, its scene drawn from the
//! connected vehicle's `welcome`) and samples the pilot's
//! inputs; [`StationApp::show`] only draws. eframe also runs the logic step while the window is
//! hidden and something asks for a repaint (the link thread does on every item). The command
//! line is [`crate::cli`], the `--screenshot` step [`crate::screenshot`].
//!
//! Layout: link summary on top; commands, link and landing step on the left; telemetry and the
//! camera image on the right; Fig. 5 plots and the Fig. 8 touchdowns at the bottom; the 3D
//! view in the centre. Frames: as in [`crate::station`].

use std::sync::Arc;
use std::time::{Duration, Instant};

use eframe::egui::{self, RichText};
use protocol::client::LinkStatus;
use protocol::{Command, ModeRequest};
use recorder::{RecordError, Recorder, Scene, Sink};

use crate::channels::{self, Inbound, LinkHandle, Waker};
use crate::link::{self, LinkSetup};
use crate::panels::camera::CameraPanel;
use crate::panels::commands::{CommandPanel, Control};
use crate::panels::landing::LandingPanel;
use crate::panels::link::{LinkPanel, link_summary, show_alerts};
use crate::panels::pilot::{PilotPanel, control_text};
use crate::panels::plots::{PlotsPanel, TouchdownPlot};
use crate::panels::telemetry::TelemetryPanel;
use crate::scene::SceneView;
use crate::scene::pattern::{NOT_DESCRIBED, Pattern};
use crate::scene::render::{DEPTH_BITS, SceneRenderer};
use crate::screenshot::Screenshot;
use crate::station::{Station, wall_clock_us};

/// At most this many inbound items are applied per frame, so a burst cannot stall a frame.
const MAX_ITEMS_PER_FRAME: usize = 2000;

/// The station application.
pub struct StationApp {
    pub station: Station,
    link: LinkHandle,
    pub commands: CommandPanel,
    pub pilot: PilotPanel,
    landing: LandingPanel,
    telemetry: TelemetryPanel,
    link_panel: LinkPanel,
    plots: PlotsPanel,
    touchdowns: TouchdownPlot,
    camera: CameraPanel,
    scene: SceneView,
    has_wgpu: bool,
    start: Instant,
    screenshot: Screenshot,
    seen_connections: u32,
    /// Ask for command authority on connection when nobody holds it.
    pub auto_take_command: bool,
    /// At start-up, once command is asked for: send this platform prior and press Land.
    pub land_on_connect: Option<([f64; 3], f64)>,
    /// Streams what the station receives to Rerun (`--rerun`).
    recorder: Option<Recorder>,
}

impl std::fmt::Debug for StationApp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StationApp").field("has_wgpu", &self.has_wgpu).finish_non_exhaustive()
    }
}

impl StationApp {
    /// A station on the given channel ends; `has_wgpu` says whether the 3D view can draw.
    pub fn new(link: LinkHandle, pattern: Result<Pattern, String>, has_wgpu: bool) -> Self {
        Self {
            station: Station::default(),
            commands: CommandPanel::new(link.commands.clone()),
            pilot: PilotPanel::new(link.pilot.clone()),
            link,
            landing: LandingPanel,
            telemetry: TelemetryPanel,
            link_panel: LinkPanel,
            plots: PlotsPanel::default(),
            touchdowns: TouchdownPlot,
            camera: CameraPanel::default(),
            scene: SceneView::new(pattern),
            has_wgpu,
            start: Instant::now(),
            screenshot: Screenshot::default(),
            seen_connections: 0,
            auto_take_command: true,
            land_on_connect: None,
            recorder: None,
        }
    }

    /// Streams everything the station receives (telemetry, events, camera frames) to Rerun.
    pub fn with_recorder(mut self, recorder: Option<Recorder>) -> Self {
        self.recorder = recorder;
        self
    }

    /// Flushes and closes the Rerun recording, if any (the window is closing).
    pub fn finish_recording(&mut self) {
        if let Some(r) = self.recorder.take()
            && let Err(e) = r.finish()
        {
            eprintln!("gcs: {e}");
        }
    }

    /// The recording's scene, once a vehicle has described itself.
    pub fn recording_scene(&self) -> Option<&Scene> {
        self.recorder.as_ref().map(Recorder::scene)
    }

    fn record(&mut self, item: &Inbound, wall_us: u64) {
        let Some(r) = &mut self.recorder else { return };
        match item {
            // The scene is the connected vehicle's, drawn anew if another one answers.
            Inbound::Status(LinkStatus::Connected(w)) => r.set_scene(Scene::from_welcome(w)),
            Inbound::Telemetry(t) => r.log_telemetry(t),
            Inbound::Event(e) => r.log_event(e, Some(wall_us)),
            Inbound::Camera(f) => r.log_camera(f, Some(wall_us)),
            _ => {}
        }
    }

    pub fn with_screenshot(mut self, screenshot: Screenshot) -> Self {
        self.screenshot = screenshot;
        self
    }

    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// The logic step of a pass, before anything draws: applies what the network side sent
    /// and samples the pilot's inputs (the network side paces their sending).
    pub fn logic(&mut self, ctx: &egui::Context) {
        self.drain_inbox();
        self.pilot.sample(ctx);
    }

    /// Applies what the network side sent since the last pass.
    pub fn drain_inbox(&mut self) {
        let now = self.now_s();
        let wall = wall_clock_us();
        for _ in 0..MAX_ITEMS_PER_FRAME {
            match self.link.inbox.try_recv() {
                Ok(Inbound::CommandResult { ticket, result }) => {
                    if let Some(rtt) = self.commands.on_result(ticket, result) {
                        self.station.command_round_trip_s = Some(rtt.as_secs_f64());
                    }
                }
                Ok(item) => {
                    self.record(&item, wall);
                    self.station.ingest(item, now, wall);
                }
                Err(_) => break,
            }
        }
        self.station.expire_alerts(now);
        // On each new connection, ask for command authority when nobody holds it, so the
        // operator's first press works; a station that holds it already keeps it.
        if self.station.link.connections > self.seen_connections {
            self.seen_connections = self.station.link.connections;
            if self.station.commander.is_none() && self.auto_take_command {
                self.commands.send(Control::TakeCommand, Command::TakeCommand);
            }
        }
        // Commands travel independently, so the landing waits until authority is granted.
        if self.station.holds_command()
            && let Some((pos_in_world_m, heading_rad)) = self.land_on_connect.take()
        {
            self.commands
                .send(Control::Land, Command::SetPlatformPrior { pos_in_world_m, heading_rad });
            self.commands.send(Control::Land, Command::SetMode { mode: ModeRequest::Landing });
        }
    }

    /// The whole window, drawn from the state the logic step left.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        let now = self.now_s();
        egui::Panel::top("gcs-top").show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.heading("heliland station");
                // A loss shows here for as long as it lasts, whatever the alerts do.
                match self.station.link_lost_for_s(now) {
                    Some(s) => ui.label(
                        RichText::new(format!("LINK LOST for {s:.0} s"))
                            .heading()
                            .strong()
                            .color(crate::panels::BAD),
                    ),
                    None => {
                        let (text, color) = link_summary(&self.station.link.view);
                        ui.label(
                            RichText::new(text.lines().next().unwrap_or_default()).color(color),
                        )
                    }
                };
                if let Some(t) = &self.station.latest {
                    ui.label(format!("· t = {:.1} s", t.time_s));
                }
                // Who flies, at all times, where the eye goes first.
                let (who, color) = control_text(&self.station);
                ui.label(RichText::new(who).heading().strong().color(color));
            });
        });
        egui::Panel::left("gcs-left").resizable(true).default_size(330.0).show(ui, |ui| {
            egui::ScrollArea::vertical().id_salt("left-scroll").show(ui, |ui| {
                self.commands.platform_known =
                    self.station.latest.as_ref().map(|t| t.state.platform_known);
                self.commands.ui(ui);
                ui.separator();
                self.pilot.ui(ui, &self.station);
                ui.separator();
                self.link_panel.ui(ui, &self.station, now);
                ui.separator();
                self.landing.ui(ui, &self.station);
                ui.separator();
                ui.label(RichText::new("Events").strong());
                for (t, text) in self.station.events.iter().rev().take(12) {
                    ui.label(format!("{t:7.1} s  {text}"));
                }
            });
        });
        egui::Panel::right("gcs-right").resizable(true).default_size(360.0).show(ui, |ui| {
            egui::ScrollArea::vertical().id_salt("right-scroll").show(ui, |ui| {
                self.telemetry.ui(ui, &self.station);
                ui.separator();
                ui.heading("Camera");
                self.camera.ui(ui, &self.station);
            });
        });
        egui::Panel::bottom("gcs-bottom").resizable(true).default_size(300.0).show(ui, |ui| {
            // Fig. 5 takes the width; Fig. 8 is a square at the right.
            let h = ui.available_height();
            let fig8 = h.min(ui.available_width() * 0.35);
            ui.horizontal(|ui| {
                let w = (ui.available_width() - fig8 - 8.0).max(100.0);
                ui.allocate_ui(egui::vec2(w, h), |ui| {
                    ui.vertical(|ui| self.plots.ui(ui, &self.station));
                });
                ui.allocate_ui(egui::vec2(fig8, h), |ui| {
                    ui.vertical(|ui| self.touchdowns.ui(ui, &self.station));
                });
            });
        });
        egui::CentralPanel::default().show(ui, |ui| {
            if self.has_wgpu {
                self.scene.ui(ui, &self.station);
            } else {
                ui.label("3D view unavailable: the window has no wgpu renderer");
            }
        });
        show_alerts(&ctx, &self.station);
        self.screenshot.step(&ctx, self.start.elapsed());
        // Silence must show even when nothing arrives: tick once a second without telemetry.
        ctx.request_repaint_after(Duration::from_secs(1));
    }
}

impl eframe::App for StationApp {
    fn logic(&mut self, ctx: &egui::Context, _frame: &mut eframe::Frame) {
        StationApp::logic(self, ctx);
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }

    fn on_exit(&mut self) {
        self.finish_recording();
    }
}

/// How to run the windowed station.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub setup: LinkSetup,
    pub screenshot: Option<crate::screenshot::ScreenshotPlan>,
    pub window_size: [f32; 2],
    /// Once connected: send this platform prior (world ENU metres, heading radians) and land.
    pub land_on_connect: Option<([f64; 3], f64)>,
    /// Stream to Rerun (`--rerun`).
    pub rerun: Option<Sink>,
}

/// Errors of the windowed station.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("cannot start the link thread: {0}")]
    Thread(std::io::Error),
    #[error("the window failed: {0}")]
    Window(String),
    #[error("the screenshot could not be written")]
    Screenshot,
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// Opens the window and runs until it is closed (or the screenshot is taken).
pub fn run(opts: RunOptions) -> Result<(), RunError> {
    // The recording opens before the window so a bad sink fails at once.
    let recorder = match &opts.rerun {
        None => None,
        Some(sink) => {
            recorder::sink::finish_on_interrupt()?;
            // Nothing of the vehicle is drawn until its `welcome` describes it.
            Some(Recorder::open(sink, "heliland station", Scene::default())?)
        }
    };
    let (handle, ends) = channels::channels();
    let ctx_slot: Arc<std::sync::OnceLock<egui::Context>> = Arc::new(std::sync::OnceLock::new());
    let slot = ctx_slot.clone();
    // The network side wakes the UI through the context once the window exists.
    let wake: Waker = Arc::new(move || {
        if let Some(ctx) = slot.get() {
            ctx.request_repaint();
        }
    });
    let _thread =
        link::spawn_link(opts.setup.clone(), "gcs".into(), ends, wake).map_err(RunError::Thread)?;
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size(opts.window_size)
            .with_title("heliland station"),
        depth_buffer: DEPTH_BITS,
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    let screenshot = Screenshot::new(opts.screenshot.clone());
    let shot_for_app = screenshot.clone();
    let land_on_connect = opts.land_on_connect;
    eframe::run_native(
        "heliland station",
        native,
        Box::new(move |cc| {
            let _ = ctx_slot.set(cc.egui_ctx.clone());
            let has_wgpu = match &cc.wgpu_render_state {
                Some(rs) => {
                    SceneRenderer::install(rs);
                    true
                }
                None => false,
            };
            let mut app = StationApp::new(handle, Err(NOT_DESCRIBED.into()), has_wgpu)
                .with_screenshot(shot_for_app)
                .with_recorder(recorder);
            // A gamepad is optional: without one (or without the input subsystem) the keys fly.
            app.pilot.open_gamepad();
            app.land_on_connect = land_on_connect;
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| RunError::Window(e.to_string()))?;
    if screenshot.failed() {
        return Err(RunError::Screenshot);
    }
    Ok(())
}
