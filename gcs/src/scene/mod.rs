//! The live 3D view: ground grid, the platform with its pattern, the estimated helicopter and
//! platform poses, the true poses as ghosts in simulation, the camera frustum, the tracks of
//! GPS, vision, estimate and reference, the platform's own track and velocity (an arrow to where
//! it will be in a second, when it rides on a truck) and its broadcast positions. Orbit (drag), pan (right or middle drag, or shift-drag),
//! zoom (scroll), and a follow mode that keeps the helicopter at the centre.
//!
//! Frames: world ENU z-up metres. The orbit camera looks at `target` from azimuth `azimuth_rad`
//! (counter-clockwise from east) and elevation `elevation_rad` above the ground plane.

pub mod geometry;
pub mod pattern;
pub mod render;

use eframe::egui::{self, RichText};
use eframe::egui_wgpu;
use nalgebra::{Isometry3, Matrix4, Point3, Vector3};

use crate::panels::color_of;
use crate::station::Station;
use crate::tracks::TrackKind;
use geometry::{
    Geometry, body_pose, camera_pose_from_vision, downward_camera, mount_pose, platform_pose,
};
use pattern::Pattern;
use render::SceneCallback;

/// The most points of one track the view draws.
pub const MAX_PATH_POINTS: usize = 2000;
/// Horizontal field of view of the drawn frustum when the vehicle's `welcome` has no camera
/// (an older vehicle).
const FALLBACK_HFOV_RAD: f32 = 1.05;
/// The rotor radius drawn when the vehicle's `welcome` has no airframe (an older vehicle).
const ROTOR_RADIUS_M: f32 = 0.67;

/// The orbit camera.
#[derive(Debug, Clone, PartialEq)]
pub struct OrbitCamera {
    pub target: [f32; 3],
    pub azimuth_rad: f32,
    pub elevation_rad: f32,
    pub distance_m: f32,
    pub vfov_rad: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: [6.0, 3.0, 1.0],
            azimuth_rad: -2.2,
            elevation_rad: 0.6,
            distance_m: 22.0,
            vfov_rad: 0.9,
        }
    }
}

impl OrbitCamera {
    pub fn eye(&self) -> Point3<f32> {
        let (ce, se) = (self.elevation_rad.cos(), self.elevation_rad.sin());
        let (ca, sa) = (self.azimuth_rad.cos(), self.azimuth_rad.sin());
        Point3::new(
            self.target[0] + self.distance_m * ce * ca,
            self.target[1] + self.distance_m * ce * sa,
            self.target[2] + self.distance_m * se,
        )
    }

    /// World to clip space for wgpu (right-handed view, depth 0 at `near`, 1 at `far`).
    pub fn view_proj(&self, aspect: f32) -> Matrix4<f32> {
        let target = Point3::from(self.target);
        let view = Isometry3::look_at_rh(&self.eye(), &target, &Vector3::z()).to_homogeneous();
        let near = (self.distance_m * 0.01).clamp(0.02, 1.0);
        let far = self.distance_m * 50.0 + 200.0;
        let f = 1.0 / (self.vfov_rad / 2.0).tan();
        let a = aspect.max(0.01);
        #[rustfmt::skip]
        let proj = Matrix4::new(
            f / a, 0.0, 0.0, 0.0,
            0.0, f, 0.0, 0.0,
            0.0, 0.0, far / (near - far), near * far / (near - far),
            0.0, 0.0, -1.0, 0.0,
        );
        proj * view
    }

    pub fn orbit(&mut self, dx_px: f32, dy_px: f32) {
        self.azimuth_rad -= dx_px * 0.008;
        self.elevation_rad = (self.elevation_rad + dy_px * 0.008).clamp(-0.1, 1.55);
    }

    /// Moves the target in the ground plane, by screen drag, scaled with the distance.
    pub fn pan(&mut self, dx_px: f32, dy_px: f32) {
        let k = self.distance_m * 0.0018;
        let (ca, sa) = (self.azimuth_rad.cos(), self.azimuth_rad.sin());
        // Screen right is the horizontal perpendicular to the viewing direction; screen up
        // moves the target away from the eye.
        let right = [-sa, ca];
        let away = [-ca, -sa];
        self.target[0] += k * (-dx_px * right[0] + dy_px * away[0]);
        self.target[1] += k * (-dx_px * right[1] + dy_px * away[1]);
    }

    /// Looks at the helicopter and the platform together: the target between them, far
    /// enough back that both are in view.
    pub fn frame(&mut self, heli_in_world_m: [f64; 3], platform_in_world_m: [f64; 3]) {
        let mid: [f32; 3] =
            std::array::from_fn(|i| ((heli_in_world_m[i] + platform_in_world_m[i]) / 2.0) as f32);
        let sep = (0..3)
            .map(|i| (heli_in_world_m[i] - platform_in_world_m[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        self.target = mid;
        self.distance_m = (sep as f32 * 0.85).clamp(6.0, 200.0);
    }

    pub fn zoom(&mut self, scroll: f32) {
        self.distance_m = (self.distance_m * (-scroll * 0.0025).exp()).clamp(1.0, 2000.0);
    }
}

/// Slower than this a platform's velocity is drawn as no arrow (an estimate's noise on a still
/// one).
const MIN_ARROW_MPS: f64 = 0.05;

/// Which parts the operator wants drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Layers {
    pub tracks: [bool; 7],
    pub ghosts: bool,
    pub frustum: bool,
}

impl Default for Layers {
    fn default() -> Self {
        Self { tracks: [true, true, true, true, false, true, true], ghosts: true, frustum: true }
    }
}

/// The 3D view panel.
#[derive(Debug)]
pub struct SceneView {
    pub camera: OrbitCamera,
    pub follow: bool,
    pub layers: Layers,
    pattern: Pattern,
    pattern_note: Option<String>,
    /// The vehicle's description `pattern` was drawn from, once one gave it.
    described: Option<protocol::msg::PlatformInfo>,
    /// Reused between frames so building the geometry allocates nothing once warm.
    scratch: Geometry,
    path: Vec<[f32; 3]>,
    /// Whether the view has been framed on the first telemetry (or on request).
    framed: bool,
}

impl SceneView {
    /// `pattern`: the platform pattern, or the reason it could not be read (a stand-in board
    /// is drawn then and the view says why).
    pub fn new(pattern: Result<Pattern, String>) -> Self {
        let (pattern, pattern_note) = match pattern {
            Ok(p) => (p, None),
            Err(e) => (Pattern::fallback(), Some(e)),
        };
        Self {
            camera: OrbitCamera::default(),
            follow: false,
            layers: Layers::default(),
            pattern,
            pattern_note,
            described: None,
            scratch: Geometry::default(),
            path: Vec::new(),
            framed: false,
        }
    }

    /// Draws the pattern the connected vehicle describes in its `welcome`, once it does.
    fn follow_vehicle_pattern(&mut self, station: &Station) {
        let Some(p) = station.welcome.as_ref().and_then(|w| w.platform.as_ref()) else { return };
        if self.described.as_ref() != Some(p) {
            self.pattern = Pattern::from_platform(p);
            self.pattern_note = None;
            self.described = Some(p.clone());
        }
    }

    /// The pattern drawn on the platform.
    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }

    /// Builds this frame's geometry from the station into `out`.
    pub fn build(&mut self, station: &Station, out: &mut Geometry) {
        self.follow_vehicle_pattern(station);
        out.clear();
        out.grid([self.camera.target[0], self.camera.target[1]], 40);
        let Some(t) = &station.latest else { return };
        let s = &t.state;
        let world_from_platform = platform_pose(s.platform_pos_in_world_m, s.platform_heading_rad);
        // Until a prior or a vision fix gives one, the filter's platform is a placeholder: not
        // drawn as if it were known.
        if s.platform_known {
            out.platform(&world_from_platform, &self.pattern, false);
            // Where the platform goes in the next second (a truck's; nothing for a still one).
            let v = s.platform_velocity();
            if v.iter().any(|x| x.abs() > MIN_ARROW_MPS) {
                let from = s.platform_pos_in_world_m.map(|x| x as f32);
                out.arrow(from, v.map(|x| x as f32), TrackKind::Platform.rgba());
            }
        }
        let world_from_body = body_pose(s.pos_in_world_m, s.euler_rad);
        // The connected vehicle's rotor (its `welcome`); an older vehicle's is guessed.
        let rotor_m = station
            .welcome
            .as_ref()
            .and_then(|w| w.airframe.as_ref())
            .map_or(ROTOR_RADIUS_M, |a| a.rotor_radius_m as f32);
        out.helicopter(&world_from_body, rotor_m, false);
        if self.layers.ghosts
            && let Some(truth) = &t.truth
        {
            out.platform(
                &platform_pose(truth.platform_pos_in_world_m, truth.platform_heading_rad),
                &self.pattern,
                true,
            );
            out.helicopter(&body_pose(truth.pos_in_world_m, truth.euler_rad), rotor_m, true);
        }
        if self.layers.frustum {
            // The connected vehicle's camera (its `welcome`); an older vehicle's is guessed.
            let info = station.welcome.as_ref().and_then(|w| w.camera.as_ref());
            let (hfov, aspect) = match info.filter(|c| c.height_px > 0 && c.fx_px > 0.0) {
                Some(c) => (c.hfov_rad() as f32, c.width_px as f32 / c.height_px as f32),
                None => (
                    FALLBACK_HFOV_RAD,
                    station
                        .camera
                        .as_ref()
                        .filter(|f| f.height_px > 0)
                        .map_or(4.0 / 3.0, |f| f.width_px as f32 / f.height_px as f32),
                ),
            };
            let length =
                (s.pos_in_world_m[2] - s.platform_pos_in_world_m[2]).clamp(0.5, 6.0) as f32;
            match t.vision.last() {
                Some(v) => {
                    let cam = camera_pose_from_vision(
                        &world_from_platform,
                        v.camera_in_platform_m,
                        v.platform_from_camera_wxyz,
                    );
                    out.frustum(&cam, hfov, aspect, length, [0.3, 1.0, 0.45, 1.0]);
                }
                None => {
                    let cam = match info {
                        Some(c) => world_from_body * mount_pose(c),
                        None => downward_camera(&world_from_body),
                    };
                    out.frustum(&cam, hfov, aspect, length, [0.6, 0.6, 0.6, 1.0]);
                }
            }
        }
        let t1 = station.tracks.latest_time_s().unwrap_or(t.time_s);
        for (i, kind) in TrackKind::ALL.iter().enumerate() {
            if !self.layers.tracks[i] {
                continue;
            }
            self.path.clear();
            station.tracks.get(*kind).decimate_path(
                f64::NEG_INFINITY,
                t1,
                MAX_PATH_POINTS,
                &mut self.path,
            );
            if matches!(kind, TrackKind::Gps | TrackKind::Broadcast) {
                // GPS fixes (the helicopter's and the truck's) are scattered by noise and bias:
                // as a line they scribble over the helicopter, as small crosses they show the
                // spread.
                for p in &self.path {
                    out.cross(*p, 0.06, kind.rgba());
                }
            } else {
                out.polyline(&self.path, kind.rgba());
            }
        }
        // The reference as a small cross where the controller is taking the helicopter.
        let r = t.reference.pos_in_world_m.map(|v| v as f32);
        let c = TrackKind::Reference.rgba();
        out.line([r[0] - 0.3, r[1], r[2]], [r[0] + 0.3, r[1], r[2]], c);
        out.line([r[0], r[1] - 0.3, r[2]], [r[0], r[1] + 0.3, r[2]], c);
        out.line([r[0], r[1], r[2] - 0.3], [r[0], r[1], r[2] + 0.3], c);
    }

    fn controls(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.toggle_value(&mut self.follow, "follow");
            ui.checkbox(&mut self.layers.ghosts, "truth ghosts");
            ui.checkbox(&mut self.layers.frustum, "frustum");
            for (i, kind) in TrackKind::ALL.iter().enumerate() {
                ui.checkbox(
                    &mut self.layers.tracks[i],
                    RichText::new(kind.label()).color(color_of(kind.rgba())),
                );
            }
            if ui.button("frame").on_hover_text("look at the helicopter and the platform").clicked()
            {
                self.camera = OrbitCamera::default();
                self.framed = false;
            }
        });
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, station: &Station) {
        self.follow_vehicle_pattern(station);
        self.controls(ui);
        if let Some(note) = &self.pattern_note {
            ui.label(
                RichText::new(format!("platform pattern: {note}; drawing a stand-in"))
                    .color(crate::panels::WARN),
            );
        }
        let (rect, resp) =
            ui.allocate_exact_size(ui.available_size(), egui::Sense::click_and_drag());
        let shift = ui.input(|i| i.modifiers.shift);
        let d = resp.drag_delta();
        if resp.dragged_by(egui::PointerButton::Secondary)
            || resp.dragged_by(egui::PointerButton::Middle)
            || (shift && resp.dragged_by(egui::PointerButton::Primary))
        {
            self.camera.pan(d.x, d.y);
            self.follow = false;
        } else if resp.dragged_by(egui::PointerButton::Primary) {
            self.camera.orbit(d.x, d.y);
        }
        if resp.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom(scroll);
            }
        }
        if resp.double_clicked() {
            self.follow = !self.follow;
        }
        if let Some(t) = &station.latest {
            // Frame once the estimate stands on a GPS fix: before it, a flight estimator's
            // position is still its zero start.
            if !self.framed && t.diagnostics.gps.fused > 0 {
                // Without a platform estimate, frame the helicopter alone.
                let platform = if t.state.platform_known {
                    t.state.platform_pos_in_world_m
                } else {
                    t.state.pos_in_world_m
                };
                self.camera.frame(t.state.pos_in_world_m, platform);
                self.framed = true;
            }
            if self.follow {
                self.camera.target = t.state.pos_in_world_m.map(|v| v as f32);
            }
        }

        let mut geometry = std::mem::take(&mut self.scratch);
        self.build(station, &mut geometry);
        let aspect = rect.width() / rect.height().max(1.0);
        let vp = self.camera.view_proj(aspect);
        let view_proj: [[f32; 4]; 4] = vp.into();
        // The callback owns its frame's vertices; the scratch buffer is refilled next frame.
        let callback = SceneCallback { view_proj, geometry: geometry.clone() };
        self.scratch = geometry;
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(rect, callback));
        if station.latest.is_none() {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "waiting for telemetry",
                egui::FontId::proportional(18.0),
                egui::Color32::GRAY,
            );
        }
        ui.painter().text(
            rect.left_bottom() + egui::vec2(6.0, -6.0),
            egui::Align2::LEFT_BOTTOM,
            format!(
                "{}drag: orbit · right/shift-drag: pan · scroll: zoom · double-click: follow",
                if self.follow { "following · " } else { "" }
            ),
            egui::FontId::proportional(12.0),
            egui::Color32::from_gray(160),
        );
    }
}
