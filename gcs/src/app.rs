//! The windowed station: an eframe app that lays the panels out around the 3D view, drains the
//! link's inbox each frame (never waiting on it), and can render itself to a PNG and exit
//! (`--screenshot F.png --after S`), and streams what it receives to Rerun (`--rerun`, through
//! `airside::record`, the same recorder the headless commands use).
//!
//! Layout: link summary on top; commands, link and landing step on the left; telemetry and the
//! camera image on the right; Fig. 5 plots and the Fig. 8 touchdowns at the bottom; the 3D
//! view in the centre. Frames: as in [`crate::station`].

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};
use std::time::{Duration, Instant};

use airside::config::AirsideConfig;
use airside::record::{RecordError, Recorder, Scene, Sink};
use eframe::egui::{self, RichText};
use protocol::{Command, ModeRequest};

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
use crate::scene::pattern::Pattern;
use crate::scene::render::{DEPTH_BITS, SceneRenderer};
use crate::station::{Station, wall_clock_us};

/// At most this many inbound items are applied per frame, so a burst cannot stall a frame.
const MAX_ITEMS_PER_FRAME: usize = 2000;

/// A screenshot to take: where, and after how many seconds of running.
#[derive(Debug, Clone)]
pub struct ScreenshotPlan {
    pub path: PathBuf,
    pub after: Duration,
}

/// Where the screenshot stands, shared with the callback eframe calls.
const SHOT_IDLE: u8 = 0;
const SHOT_REQUESTED: u8 = 1;
const SHOT_SAVED: u8 = 2;
const SHOT_FAILED: u8 = 3;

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
    screenshot: Option<ScreenshotPlan>,
    shot_state: Arc<AtomicU8>,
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

/// The platform pattern from `assets/platform.toml` next to the executable's workspace, or the
/// reason it is unavailable.
pub fn load_pattern() -> Result<Pattern, String> {
    let candidates = [
        PathBuf::from("assets/platform.toml"),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/platform.toml"),
    ];
    let Some(path) = candidates.iter().find(|p| p.exists()) else {
        return Err("assets/platform.toml not found".into());
    };
    Pattern::load(path).map_err(|e| e.to_string())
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
            screenshot: None,
            shot_state: Arc::new(AtomicU8::new(SHOT_IDLE)),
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

    fn record(&mut self, item: &Inbound, wall_us: u64) {
        let Some(r) = &mut self.recorder else { return };
        match item {
            Inbound::Telemetry(t) => r.log_telemetry(t),
            Inbound::Event(e) => r.log_event(e, Some(wall_us)),
            Inbound::Camera(f) => r.log_camera(f, Some(wall_us)),
            _ => {}
        }
    }

    pub fn with_screenshot(mut self, plan: Option<ScreenshotPlan>) -> Self {
        self.screenshot = plan;
        self
    }

    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Applies what the network side sent since the last frame.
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

    fn screenshot_step(&mut self, ctx: &egui::Context) {
        let Some(plan) = &self.screenshot else { return };
        match self.shot_state.load(Ordering::Acquire) {
            SHOT_IDLE if self.start.elapsed() >= plan.after => {
                self.shot_state.store(SHOT_REQUESTED, Ordering::Release);
                let (path, state, ctx2) = (plan.path.clone(), self.shot_state.clone(), ctx.clone());
                ctx.request_screenshot(move |image| {
                    let ok = match save_png(&path, &image) {
                        Ok(()) => {
                            eprintln!("gcs: screenshot written to {}", path.display());
                            true
                        }
                        Err(e) => {
                            eprintln!("gcs: screenshot {}: {e}", path.display());
                            false
                        }
                    };
                    state.store(if ok { SHOT_SAVED } else { SHOT_FAILED }, Ordering::Release);
                    ctx2.request_repaint();
                });
            }
            SHOT_IDLE => ctx.request_repaint_after(Duration::from_millis(100)),
            SHOT_SAVED | SHOT_FAILED => ctx.send_viewport_cmd(egui::ViewportCommand::Close),
            _ => ctx.request_repaint(),
        }
    }

    /// Whether a planned screenshot failed (the binary exits non-zero then).
    pub fn shot_failed(state: &AtomicU8) -> bool {
        state.load(Ordering::Acquire) == SHOT_FAILED
    }

    /// The whole window.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.drain_inbox();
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
        self.screenshot_step(&ctx);
        // Silence must show even when nothing arrives: tick once a second without telemetry.
        ctx.request_repaint_after(Duration::from_secs(1));
    }
}

impl eframe::App for StationApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }

    fn on_exit(&mut self) {
        self.finish_recording();
    }
}

/// Writes an egui screenshot as an RGBA PNG.
pub fn save_png(path: &Path, image: &egui::ColorImage) -> Result<(), image::ImageError> {
    let [w, h] = image.size;
    let mut bytes = Vec::with_capacity(w * h * 4);
    for p in &image.pixels {
        bytes.extend_from_slice(&p.to_array());
    }
    image::save_buffer(path, &bytes, w as u32, h as u32, image::ExtendedColorType::Rgba8)
}

/// How to run the windowed station.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub setup: LinkSetup,
    pub screenshot: Option<ScreenshotPlan>,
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
            let cfg = AirsideConfig::defaults()
                .map_err(|e| RecordError::Open { what: "scene".into(), message: e.to_string() })?;
            let scene = Scene::from_config(&cfg)
                .map_err(|e| RecordError::Open { what: "scene".into(), message: e.to_string() })?;
            airside::record::sink::finish_on_interrupt()?;
            Some(Recorder::open(sink, "heliland station", scene)?)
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
    let shot_state = Arc::new(AtomicU8::new(SHOT_IDLE));
    let shot_for_app = shot_state.clone();
    let screenshot = opts.screenshot.clone();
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
            let mut app = StationApp::new(handle, load_pattern(), has_wgpu)
                .with_screenshot(screenshot)
                .with_recorder(recorder);
            // A gamepad is optional: without one (or without the input subsystem) the keys fly.
            app.pilot.open_gamepad();
            app.shot_state = shot_for_app;
            app.land_on_connect = land_on_connect;
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| RunError::Window(e.to_string()))?;
    if StationApp::shot_failed(&shot_state) {
        return Err(RunError::Screenshot);
    }
    Ok(())
}

/// The windowed station's command-line options (flattened into the `gcs` command).
#[derive(Debug, Clone, clap::Args)]
pub struct StationArgs {
    /// A vehicle elsewhere (`airside serve --listen`); without it an embedded simulated
    /// vehicle is started on loopback.
    #[arg(long, requires = "auth_dir")]
    pub connect: Option<std::net::SocketAddr>,
    /// Directory holding operator.crt, operator.key and the pinned vehicle.crt (with --connect).
    #[arg(long, requires = "connect")]
    pub auth_dir: Option<PathBuf>,
    /// Render the window to this PNG after --after seconds, then exit.
    #[arg(long, requires = "after")]
    pub screenshot: Option<PathBuf>,
    /// Seconds to run before the screenshot.
    #[arg(long)]
    pub after: Option<f64>,
    /// Seed of the embedded simulated vehicle.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Simulated seconds per wall second for the embedded vehicle.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Once connected: send `--platform-prior` and press Land (demos, screenshots of a landing).
    #[arg(long)]
    pub land: bool,
    /// The approximate platform pose `x,y,z,heading_deg` that `--land` sends (world ENU metres,
    /// degrees counter-clockwise from east); the default is about 1.4 m off the embedded
    /// vehicle's platform.
    #[arg(long, default_value = "13,5,0,30", value_parser = crate::headless::parse_prior, allow_hyphen_values = true)]
    pub platform_prior: ([f64; 3], f64),
    /// Window size in logical pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "1600x1000", value_parser = parse_size)]
    pub size: [f32; 2],
    /// Stream everything the station receives to Rerun: `spawn` (start a viewer), `connect
    /// [URL]` (a running viewer, default rerun+http://127.0.0.1:9876/proxy) or `save F.rrd`.
    #[arg(long, num_args = 1..=2, value_names = ["MODE", "ARG"])]
    pub rerun: Option<Vec<String>>,
}

fn parse_size(s: &str) -> Result<[f32; 2], String> {
    let (w, h) = s.split_once('x').ok_or_else(|| format!("`{s}`: expected WIDTHxHEIGHT"))?;
    let p = |v: &str| {
        v.trim().parse::<f32>().ok().filter(|v| v.is_finite() && *v >= 200.0 && *v <= 8000.0)
    };
    match (p(w), p(h)) {
        (Some(w), Some(h)) => Ok([w, h]),
        _ => Err(format!("`{s}`: sizes must be numbers in 200..=8000")),
    }
}

/// Errors in the command line of the windowed station.
#[derive(Debug, thiserror::Error)]
pub enum ArgsError {
    #[error("--after {0}: must be a non-negative number of seconds")]
    After(f64),
    #[error("--speed {0}: must be a number in (0, 1000]")]
    Speed(f64),
    #[error(transparent)]
    Rerun(RecordError),
    #[error(transparent)]
    Run(#[from] RunError),
}

impl ArgsError {
    /// The process exit status ([`airside::exit`]): 2 for bad input (arguments, an unwritable
    /// recording), 3 when the window, the link thread, the recording or the screenshot failed.
    pub fn exit_code(&self) -> u8 {
        use airside::exit::Status;
        match self {
            ArgsError::After(_) | ArgsError::Speed(_) | ArgsError::Rerun(_) => Status::BadInput,
            ArgsError::Run(RunError::Record(
                RecordError::Unwritable { .. }
                | RecordError::BadUrl { .. }
                | RecordError::UnknownMode(_)
                | RecordError::BadArgs(..),
            )) => Status::BadInput,
            ArgsError::Run(_) => Status::Failed,
        }
        .code()
    }
}

/// Runs the windowed station from its command-line options.
pub fn run_from_args(a: &StationArgs) -> Result<(), ArgsError> {
    if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= 1000.0) {
        return Err(ArgsError::Speed(a.speed));
    }
    let screenshot = match (&a.screenshot, a.after) {
        (Some(path), Some(after)) => {
            if !(after.is_finite() && after >= 0.0) {
                return Err(ArgsError::After(after));
            }
            Some(ScreenshotPlan { path: path.clone(), after: Duration::from_secs_f64(after) })
        }
        _ => None,
    };
    let setup = match (a.connect, &a.auth_dir) {
        (Some(addr), Some(dir)) => LinkSetup::Remote { addr, auth_dir: dir.clone() },
        _ => LinkSetup::Embedded { seed: a.seed, speed: a.speed },
    };
    let land_on_connect = a.land.then(|| (a.platform_prior.0, a.platform_prior.1.to_radians()));
    let rerun = match &a.rerun {
        None => None,
        Some(values) => {
            let sink = Sink::parse(values).map_err(ArgsError::Rerun)?;
            sink.check().map_err(ArgsError::Rerun)?;
            Some(sink)
        }
    };
    run(RunOptions { setup, screenshot, window_size: a.size, land_on_connect, rerun })?;
    Ok(())
}
