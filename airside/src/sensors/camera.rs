//! The camera: its mounting on the helicopter (`[camera]` of the airside config) and the
//! simulation of the 8-bit grayscale image it sees.
//!
//! Frames: body FLU; camera OpenCV axes (x right, y down, z optical axis); world ENU; platform
//! frame (board centre, z up, rotated by the heading about world z); image pixels (u right, v
//! down, integer values at pixel centres).
//!
//! The nominal mount looks straight down with the top of the image forward: camera x = body -y
//! (right), camera y = body -x (backward), camera z = body -z (down). `mount_rpy_deg` is a small
//! rotation from that, roll/pitch/yaw about the camera's own x/y/z axes (ZYX order).
//!
//! Rendering, row by row: every pixel's ray (undistorted once, at construction) meets the board's
//! plane and the ground plane; the board and its rectangles are drawn with analytic area coverage
//! over the pixel's footprint (anti-aliased edges, plus a little optical blur), the ground with a
//! procedural texture fixed to the world (tiled, generated once from the seed) and optional
//! clutter patches. Then brightness, vignetting, optional motion blur along the image motion over
//! the exposure, and Gaussian-like sensor noise. Randomness comes only from the generator passed
//! in. The per-frame path does not allocate.

use std::sync::Arc;

use image::GrayImage;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, RngCore};
use serde::Deserialize;

use super::Sensor;
use crate::config::{ConfigError, check};
use crate::rng::SimRng;
use crate::sim::{PlatformTruth, WorldTruth};
use crate::vision::{CameraModel, Pattern};

/// `[camera]`: the mount and the image's look.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Optical centre in body FLU axes, metres from the centre of mass.
    pub mount_position_m: [f64; 3],
    /// Rotation from the nominal straight-down mount, degrees (roll, pitch, yaw about camera
    /// x, y, z).
    pub mount_rpy_deg: [f64; 3],
    pub rate_hz: f64,
    pub latency_s: f64,
    /// Exposure time (for motion blur).
    pub exposure_s: f64,
    /// Standard deviation of the sensor noise, grey levels.
    pub noise_sigma: f64,
    /// Overall brightness (exposure gain), 1 = nominal.
    pub brightness: f64,
    /// Relative frame-to-frame brightness change (1 σ), e.g. 0.02 for 2 %.
    pub brightness_jitter: f64,
    /// Darkening at the image corners, 0 = none, 0.3 = 30 %.
    pub vignetting: f64,
    /// Optical blur added to the anti-aliasing, pixels.
    pub blur_px: f64,
    pub motion_blur: bool,
    /// Grey levels of the dark board and the white rectangles at nominal brightness.
    pub board_grey: f64,
    pub white_grey: f64,
}

impl CameraConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::all_finite(s, "mount_position_m", &self.mount_position_m)?;
        for v in self.mount_position_m {
            check::rule(
                v.abs() <= 2.0,
                s,
                "mount_position_m",
                self.mount_position_m,
                "must be within 2 m of the centre of mass",
            )?;
        }
        check::all_finite(s, "mount_rpy_deg", &self.mount_rpy_deg)?;
        for v in self.mount_rpy_deg {
            check::rule(
                v.abs() <= 30.0,
                s,
                "mount_rpy_deg",
                self.mount_rpy_deg,
                "each angle must be within 30 degrees of the nominal downward mount",
            )?;
        }
        check::in_range(s, "rate_hz", self.rate_hz, 1.0, 200.0)?;
        check::in_range(s, "latency_s", self.latency_s, 0.0, 1.0)?;
        check::in_range(s, "exposure_s", self.exposure_s, 0.0, 1.0 / self.rate_hz)?;
        check::in_range(s, "noise_sigma", self.noise_sigma, 0.0, 64.0)?;
        check::in_range(s, "brightness", self.brightness, 0.05, 2.0)?;
        check::in_range(s, "brightness_jitter", self.brightness_jitter, 0.0, 0.5)?;
        check::in_range(s, "vignetting", self.vignetting, 0.0, 0.9)?;
        check::in_range(s, "blur_px", self.blur_px, 0.0, 5.0)?;
        check::in_range(s, "board_grey", self.board_grey, 0.0, 255.0)?;
        check::in_range(s, "white_grey", self.white_grey, 0.0, 255.0)?;
        check::rule(
            self.white_grey >= self.board_grey + 40.0,
            s,
            "white_grey",
            self.white_grey,
            "must be at least 40 grey levels above board_grey",
        )
    }

    /// `body_from_camera`: maps camera-axis vectors and points to body FLU.
    pub fn body_from_camera(&self) -> Isometry3<f64> {
        let nominal = Rotation3::from_matrix_unchecked(Matrix3::new(
            0.0, -1.0, 0.0, //
            -1.0, 0.0, 0.0, //
            0.0, 0.0, -1.0,
        ));
        let [r, p, y] = self.mount_rpy_deg.map(f64::to_radians);
        let offset = Rotation3::from_euler_angles(r, p, y);
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.mount_position_m)),
            UnitQuaternion::from_rotation_matrix(&(nominal * offset)),
        )
    }

    /// The look of the image.
    pub fn look(&self) -> ImageLook {
        ImageLook {
            noise_sigma: self.noise_sigma,
            brightness: self.brightness,
            brightness_jitter: self.brightness_jitter,
            vignetting: self.vignetting,
            blur_px: self.blur_px,
            motion_blur: self.motion_blur,
            exposure_s: self.exposure_s,
            board_grey: self.board_grey,
            white_grey: self.white_grey,
        }
    }
}

/// The photometric side of the camera simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageLook {
    pub noise_sigma: f64,
    pub brightness: f64,
    pub brightness_jitter: f64,
    pub vignetting: f64,
    pub blur_px: f64,
    pub motion_blur: bool,
    pub exposure_s: f64,
    pub board_grey: f64,
    pub white_grey: f64,
}

impl Default for ImageLook {
    fn default() -> Self {
        Self {
            noise_sigma: 3.0,
            brightness: 1.0,
            brightness_jitter: 0.0,
            vignetting: 0.25,
            blur_px: 0.5,
            motion_blur: false,
            exposure_s: 0.008,
            board_grey: 25.0,
            white_grey: 235.0,
        }
    }
}

/// A flat patch lying on the ground (clutter for tests): a rotated rectangle of one grey level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundPatch {
    pub center_in_world_m: [f64; 2],
    pub size_m: [f64; 2],
    pub angle_rad: f64,
    pub grey: f64,
}

/// The camera's motion during the exposure, camera axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraMotion {
    pub vel_mps: Vector3<f64>,
    pub rate_radps: Vector3<f64>,
}

const TEX_SIZE: usize = 512;
const TEX_TEXEL_M: f64 = 0.02;
/// Rectangles are looked up through a grid over the board; each cell lists those within this
/// margin, which bounds the anti-aliasing ramp (pixel footprints up to about 0.1 m).
const CELL_MARGIN_M: f64 = 0.06;
const GRID: usize = 16;

/// The renderer: camera, pattern, ground texture and working memory.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: CameraModel,
    pattern: Pattern,
    look: ImageLook,
    /// Undistorted normalised x and y of every pixel, for rows -1..h and columns 0..=w (the extra
    /// row and column give the footprint's derivatives).
    ray_x: Vec<f32>,
    ray_y: Vec<f32>,
    /// Standard normal quantiles: noise is drawn by indexing with random bits.
    noise_table: Vec<f32>,
    texture: Vec<u8>,
    /// Per grid cell, the rectangles (index into `rects`) near it.
    cells: Vec<Vec<u16>>,
    /// Rectangles as (cx, cy, half w, half h), f32.
    rects: Vec<[f32; 4]>,
    row_lx: [Vec<f32>; 2],
    row_ly: [Vec<f32>; 2],
    row_gx: Vec<f32>,
    row_gy: Vec<f32>,
    row_ix: Vec<f32>,
    row_iy: Vec<f32>,
    row_cb: Vec<f32>,
    row_val: Vec<f32>,
    /// Clutter of the frame as (cx, cy, cos, sin, half w, half h, grey).
    patches: Vec<[f32; 7]>,
    scratch: Vec<u8>,
}

const NOISE_BITS: u32 = 12;

/// A fast generator for the per-pixel noise, seeded per frame from the simulation's stream.
struct Wy(u64);

impl Wy {
    #[inline]
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0xa076_1d64_78bd_642f);
        let t = u128::from(self.0) * u128::from(self.0 ^ 0xe703_7ed1_a0b4_28db);
        ((t >> 64) as u64) ^ (t as u64)
    }
}

/// The standard normal CDF (Abramowitz and Stegun 7.1.26, error below 1.5e-7).
fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    if x >= 0.0 { 0.5 * (1.0 + erf) } else { 0.5 * (1.0 - erf) }
}

fn normal_quantiles(n: usize) -> Vec<f32> {
    (0..n)
        .map(|i| {
            let p = (i as f64 + 0.5) / n as f64;
            let (mut lo, mut hi) = (-8.0, 8.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if normal_cdf(mid) < p {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            (0.5 * (lo + hi)) as f32
        })
        .collect()
}

impl Renderer {
    /// A renderer; the ground texture is generated from `texture_seed` (world-fixed).
    pub fn new(camera: CameraModel, pattern: Pattern, look: ImageLook, texture_seed: u64) -> Self {
        let (w, h) = (camera.width_px as usize, camera.height_px as usize);
        let mut ray_x = Vec::with_capacity((w + 1) * (h + 1));
        let mut ray_y = Vec::with_capacity((w + 1) * (h + 1));
        for y in -1..h as i64 {
            for x in 0..=w {
                let n = camera.pixel_to_normalised(&nalgebra::Point2::new(x as f64, y as f64));
                ray_x.push(n.x as f32);
                ray_y.push(n.y as f32);
            }
        }
        let texture = ground_texture(texture_seed);
        let [bw, bh] = pattern.board_size_m;
        let mut cells = vec![Vec::new(); GRID * GRID];
        for (i, r) in pattern.rectangles.iter().enumerate() {
            for cy in 0..GRID {
                for cx in 0..GRID {
                    let x0 = -0.5 * bw + bw * cx as f64 / GRID as f64 - CELL_MARGIN_M;
                    let x1 = -0.5 * bw + bw * (cx + 1) as f64 / GRID as f64 + CELL_MARGIN_M;
                    let y0 = -0.5 * bh + bh * cy as f64 / GRID as f64 - CELL_MARGIN_M;
                    let y1 = -0.5 * bh + bh * (cy + 1) as f64 / GRID as f64 + CELL_MARGIN_M;
                    let (hx, hy) = (0.5 * r.size_m[0], 0.5 * r.size_m[1]);
                    if r.center_m.x + hx > x0
                        && r.center_m.x - hx < x1
                        && r.center_m.y + hy > y0
                        && r.center_m.y - hy < y1
                    {
                        cells[cy * GRID + cx].push(i as u16);
                    }
                }
            }
        }
        let rects = pattern
            .rectangles
            .iter()
            .map(|r| {
                [
                    r.center_m.x as f32,
                    r.center_m.y as f32,
                    0.5 * r.size_m[0] as f32,
                    0.5 * r.size_m[1] as f32,
                ]
            })
            .collect();
        Self {
            camera,
            pattern,
            look,
            ray_x,
            ray_y,
            noise_table: normal_quantiles(1 << NOISE_BITS),
            texture,
            cells,
            rects,
            row_lx: [vec![0.0; w + 1], vec![0.0; w + 1]],
            row_ly: [vec![0.0; w + 1], vec![0.0; w + 1]],
            row_gx: vec![0.0; w + 1],
            row_gy: vec![0.0; w + 1],
            row_ix: vec![0.0; w],
            row_iy: vec![0.0; w],
            row_cb: vec![0.0; w],
            row_val: vec![0.0; w],
            patches: Vec::new(),
            scratch: vec![0; w * h],
        }
    }

    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }

    pub fn look(&self) -> &ImageLook {
        &self.look
    }

    pub fn set_look(&mut self, look: ImageLook) {
        self.look = look;
    }

    /// A new image of the camera's size.
    pub fn blank_image(&self) -> GrayImage {
        GrayImage::new(self.camera.width_px, self.camera.height_px)
    }

    /// Renders what the camera at `world_from_camera` sees into `out` (resized if needed). The
    /// board is drawn with the pattern's size at `platform`'s pose (`None`: no platform);
    /// `clutter` lies on the ground; `motion` (camera axes) blurs the image when the look's
    /// motion blur is on.
    pub fn render(
        &mut self,
        world_from_camera: &Isometry3<f64>,
        platform: Option<&PlatformTruth>,
        clutter: &[GroundPatch],
        motion: Option<&CameraMotion>,
        rng: &mut SimRng,
        out: &mut GrayImage,
    ) {
        let (w, h) = (self.camera.width_px as usize, self.camera.height_px as usize);
        if out.width() as usize != w || out.height() as usize != h {
            *out = self.blank_image();
        }
        let look = self.look;
        let gain = look.brightness * (1.0 + look.brightness_jitter * gauss64(rng)).max(0.0);
        let seed = rng.next_u64();
        let r = world_from_camera.rotation.to_rotation_matrix().into_inner();
        let c = world_from_camera.translation.vector;
        // Platform axes in camera coordinates, and the camera centre in platform coordinates.
        let (heading, ppos) = match platform {
            Some(p) => (p.heading_rad, p.pos_in_world_m),
            None => (0.0, Vector3::new(0.0, 0.0, -1e9)),
        };
        let (sh, ch) = heading.sin_cos();
        let rt = r.transpose();
        let f = |v: Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        let ex = f(rt * Vector3::new(ch, sh, 0.0));
        let ey = f(rt * Vector3::new(-sh, ch, 0.0));
        let ez = f(rt * Vector3::z());
        let wx = f(rt * Vector3::x());
        let wy = f(rt * Vector3::y());
        let d = c - ppos;
        let (ox, oy) = ((d.x * ch + d.y * sh) as f32, (-d.x * sh + d.y * ch) as f32);
        let board_dz = (ppos.z - c.z) as f32;
        let ground_dz = (-c.z) as f32;
        let (cwx, cwy) = (c.x as f32, c.y as f32);
        let has_board = platform.is_some() && board_dz < 0.0;
        let hbw = 0.5 * self.pattern.board_size_m[0] as f32;
        let hbh = 0.5 * self.pattern.board_size_m[1] as f32;
        let board_grey = look.board_grey as f32;
        let white = (look.white_grey - look.board_grey) as f32;
        let blur = 1.0 + 0.5 * look.blur_px as f32;
        let (cx, cy) = (self.camera.cx_px as f32, self.camera.cy_px as f32);
        let rmax2 = cx.max(w as f32 - cx).powi(2) + cy.max(h as f32 - cy).powi(2);
        let vig = look.vignetting as f32 / rmax2;
        let gain = gain as f32;
        let grid_sx = GRID as f32 / (2.0 * hbw);
        let grid_sy = GRID as f32 / (2.0 * hbh);
        self.patches.clear();
        for p in clutter {
            let (s, co) = p.angle_rad.sin_cos();
            self.patches.push([
                p.center_in_world_m[0] as f32,
                p.center_in_world_m[1] as f32,
                co as f32,
                s as f32,
                0.5 * p.size_m[0] as f32,
                0.5 * p.size_m[1] as f32,
                p.grey as f32,
            ]);
        }
        let stride = w + 1;
        let [mut lx_prev, mut lx_cur] = std::mem::take(&mut self.row_lx);
        let [mut ly_prev, mut ly_cur] = std::mem::take(&mut self.row_ly);
        let (mut gxs, mut gys) =
            (std::mem::take(&mut self.row_gx), std::mem::take(&mut self.row_gy));
        // Board-plane (platform x/y) and ground-plane (world x/y) points of LUT row `lut_row`.
        let plane_row = |rx: &[f32],
                         ry: &[f32],
                         lx: &mut [f32],
                         ly: &mut [f32],
                         gx: &mut [f32],
                         gy: &mut [f32]| {
            for u in 0..rx.len() {
                let (x, y) = (rx[u], ry[u]);
                let rz = (ez[0] * x + ez[1] * y + ez[2]).min(-1e-6);
                let inv = 1.0 / rz;
                let sb = board_dz * inv;
                lx[u] = ox + sb * (ex[0] * x + ex[1] * y + ex[2]);
                ly[u] = oy + sb * (ey[0] * x + ey[1] * y + ey[2]);
                let sg = ground_dz * inv;
                gx[u] = cwx + sg * (wx[0] * x + wx[1] * y + wx[2]);
                gy[u] = cwy + sg * (wy[0] * x + wy[1] * y + wy[2]);
            }
        };
        plane_row(
            &self.ray_x[..stride],
            &self.ray_y[..stride],
            &mut lx_prev,
            &mut ly_prev,
            &mut gxs,
            &mut gys,
        );
        let mut noise = Wy(seed);
        let table = &self.noise_table[..];
        let mask = (1u64 << NOISE_BITS) - 1;
        let sigma = look.noise_sigma as f32;
        let add_noise_now = !(look.motion_blur && motion.is_some());
        let target: &mut [u8] = if add_noise_now { &mut *out } else { &mut self.scratch[..] };
        for v in 0..h {
            let lut = (v + 1) * stride..(v + 2) * stride;
            plane_row(
                &self.ray_x[lut.clone()],
                &self.ray_y[lut],
                &mut lx_cur,
                &mut ly_cur,
                &mut gxs,
                &mut gys,
            );
            let row = &mut target[v * w..(v + 1) * w];
            let dyv = v as f32 - cy;
            let vrow = 1.0 - vig * dyv * dyv;
            // Footprints and board coverage: plain arithmetic over the row (vectorised).
            let (ixs, iys, cbs, vals) = (
                &mut self.row_ix[..w],
                &mut self.row_iy[..w],
                &mut self.row_cb[..w],
                &mut self.row_val[..w],
            );
            for u in 0..w {
                let (lx, ly) = (lx_cur[u], ly_cur[u]);
                let dxu = lx_cur[u + 1] - lx;
                let dyu = ly_cur[u + 1] - ly;
                let dxv = lx - lx_prev[u];
                let dyv2 = ly - ly_prev[u];
                // The pixel's footprint on the board along platform x and y, widened by the blur.
                let fx_w = ((dxu.abs() + dxv.abs()) * blur).max(1e-6);
                let fy_w = ((dyu.abs() + dyv2.abs()) * blur).max(1e-6);
                let inv = 1.0 / (fx_w * fy_w);
                let (ix, iy) = (fy_w * inv, fx_w * inv);
                ixs[u] = ix;
                iys[u] = iy;
                cbs[u] = if has_board {
                    ramp(hbw - lx.abs(), ix) * ramp(hbh - ly.abs(), iy)
                } else {
                    0.0
                };
            }
            // Ground where the board does not cover the pixel.
            for u in 0..w {
                if cbs[u] >= 1.0 {
                    continue;
                }
                let (gx, gy) = (gxs[u], gys[u]);
                let mut g = texture_at(&self.texture, gx, gy);
                let ig = ixs[u].min(iys[u]);
                for p in &self.patches {
                    let dx = gx - p[0];
                    let dy = gy - p[1];
                    let px = p[2] * dx + p[3] * dy;
                    let py = -p[3] * dx + p[2] * dy;
                    let a = ramp(p[4] - px.abs(), ig);
                    if a > 0.0 {
                        g += (p[6] - g) * a * ramp(p[5] - py.abs(), ig);
                    }
                }
                vals[u] = g;
            }
            // The board and its rectangles.
            for u in 0..w {
                let cb = cbs[u];
                if cb <= 0.0 {
                    continue;
                }
                let (lx, ly, ix, iy) = (lx_cur[u], ly_cur[u], ixs[u], iys[u]);
                let gx = ((lx + hbw) * grid_sx).clamp(0.0, (GRID - 1) as f32) as usize;
                let gy = ((ly + hbh) * grid_sy).clamp(0.0, (GRID - 1) as f32) as usize;
                let mut white_cov = 0.0;
                for &i in &self.cells[gy * GRID + gx] {
                    let [rcx, rcy, rhw, rhh] = self.rects[usize::from(i)];
                    let a = ramp(rhw - (lx - rcx).abs(), ix);
                    if a > 0.0 {
                        white_cov += a * ramp(rhh - (ly - rcy).abs(), iy);
                    }
                }
                let board = board_grey + white * white_cov;
                vals[u] = if cb >= 1.0 { board } else { vals[u] + (board - vals[u]) * cb };
            }
            // Exposure, vignetting, noise, quantisation.
            let mut bits = 0u64;
            for u in 0..w {
                let du = u as f32 - cx;
                let mut value = vals[u] * gain * (vrow - vig * du * du);
                if add_noise_now {
                    if u % 5 == 0 {
                        bits = noise.next();
                    }
                    value += sigma * table[(bits & mask) as usize];
                    bits >>= NOISE_BITS;
                }
                // `as u8` saturates at 0 and 255.
                row[u] = (value + 0.5) as u8;
            }
            std::mem::swap(&mut lx_prev, &mut lx_cur);
            std::mem::swap(&mut ly_prev, &mut ly_cur);
        }
        self.row_lx = [lx_prev, lx_cur];
        self.row_ly = [ly_prev, ly_cur];
        self.row_gx = gxs;
        self.row_gy = gys;
        if !add_noise_now {
            let m = motion.copied().unwrap_or_default();
            self.motion_blur_into(world_from_camera, platform, &m, out);
            let mut bits = 0u64;
            for (i, p) in out.iter_mut().enumerate() {
                if i % 5 == 0 {
                    bits = noise.next();
                }
                *p = (f32::from(*p) + sigma * table[(bits & mask) as usize] + 0.5) as u8;
                bits >>= NOISE_BITS;
            }
        }
    }

    /// Blurs `self.scratch` along the image motion at the image centre over the exposure, into
    /// `out`.
    fn motion_blur_into(
        &self,
        world_from_camera: &Isometry3<f64>,
        platform: Option<&PlatformTruth>,
        m: &CameraMotion,
        out: &mut GrayImage,
    ) {
        let (w, h) = (self.camera.width_px as usize, self.camera.height_px as usize);
        // Depth of the surface under the image centre.
        let axis = world_from_camera.rotation * Vector3::z();
        let surface_z = platform.map_or(0.0, |p| p.pos_in_world_m.z);
        let depth = if axis.z < -1e-3 {
            ((surface_z - world_from_camera.translation.vector.z) / axis.z).max(0.05)
        } else {
            1e3
        };
        let t = self.look.exposure_s;
        let du = self.camera.fx_px * (-m.vel_mps.x / depth - m.rate_radps.y) * t;
        let dv = self.camera.fy_px * (-m.vel_mps.y / depth + m.rate_radps.x) * t;
        let len = du.hypot(dv);
        let taps = (len.ceil() as usize + 1).clamp(1, 24);
        let dst: &mut [u8] = out;
        if taps <= 1 || !len.is_finite() {
            dst.copy_from_slice(&self.scratch);
            return;
        }
        let src = &self.scratch;
        for v in 0..h {
            for u in 0..w {
                let mut acc = 0u32;
                for k in 0..taps {
                    let s = k as f64 / (taps - 1) as f64 - 0.5;
                    let x = (u as f64 + s * du).round().clamp(0.0, (w - 1) as f64) as usize;
                    let y = (v as f64 + s * dv).round().clamp(0.0, (h - 1) as f64) as usize;
                    acc += u32::from(src[y * w + x]);
                }
                dst[v * w + u] = ((acc as f64) / taps as f64).round() as u8;
            }
        }
    }
}

/// Coverage of a 1-D box of footprint `1 / inv_width` whose centre is `inside` metres inside an
/// edge.
#[inline]
fn ramp(inside: f32, inv_width: f32) -> f32 {
    (inside * inv_width + 0.5).clamp(0.0, 1.0)
}

/// `floor` to an integer without a libm call (baseline x86-64 has no rounding instruction).
#[inline]
fn floor_i32(x: f32) -> i32 {
    let t = x as i32;
    t - i32::from(x < t as f32)
}

#[inline]
fn texture_at(tex: &[u8], x: f32, y: f32) -> f32 {
    const MASK: i32 = TEX_SIZE as i32 - 1;
    let k = 1.0 / TEX_TEXEL_M as f32;
    let i = (floor_i32(x * k) & MASK) as usize;
    let j = (floor_i32(y * k) & MASK) as usize;
    f32::from(tex[j * TEX_SIZE + i])
}

fn gauss64(rng: &mut SimRng) -> f64 {
    rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, rng)
}

/// A tileable ground texture: value noise over several octaves plus grain, mean about 120.
fn ground_texture(seed: u64) -> Vec<u8> {
    let mut rng = crate::rng::stream(seed, "ground-texture");
    let mut acc = vec![0f32; TEX_SIZE * TEX_SIZE];
    for (period, amp) in [
        (256usize, 26.0f32),
        (128, 22.0),
        (64, 18.0),
        (32, 14.0),
        (16, 10.0),
        (8, 8.0),
        (4, 6.0),
        (2, 4.0),
    ] {
        let n = TEX_SIZE / period;
        let lattice: Vec<f32> = (0..n * n).map(|_| rng.random::<f32>() * 2.0 - 1.0).collect();
        for y in 0..TEX_SIZE {
            let fy = y as f32 / period as f32;
            let (y0, ty) = (fy.floor() as usize, fy.fract());
            let sy = ty * ty * (3.0 - 2.0 * ty);
            for x in 0..TEX_SIZE {
                let fx = x as f32 / period as f32;
                let (x0, tx) = (fx.floor() as usize, fx.fract());
                let sx = tx * tx * (3.0 - 2.0 * tx);
                let at = |i: usize, j: usize| lattice[(j % n) * n + (i % n)];
                let a = at(x0, y0) + (at(x0 + 1, y0) - at(x0, y0)) * sx;
                let b = at(x0, y0 + 1) + (at(x0 + 1, y0 + 1) - at(x0, y0 + 1)) * sx;
                acc[y * TEX_SIZE + x] += amp * (a + (b - a) * sy);
            }
        }
    }
    acc.iter()
        .map(|v| (120.0 + v + 8.0 * (rng.random::<f32>() - 0.5)).round().clamp(0.0, 255.0) as u8)
        .collect()
}

/// The camera as a sensor of the simulation: renders a frame at its rate from the truth.
#[derive(Debug, Clone)]
pub struct CameraSensor {
    renderer: Renderer,
    body_from_camera: Isometry3<f64>,
    rate_hz: f64,
    /// Frames handed out; one whose only owner is this pool is drawn into again.
    pool: Vec<Arc<GrayImage>>,
}

impl CameraSensor {
    pub fn new(
        cfg: &CameraConfig,
        camera: CameraModel,
        pattern: Pattern,
        texture_seed: u64,
    ) -> Self {
        Self {
            renderer: Renderer::new(camera, pattern, cfg.look(), texture_seed),
            body_from_camera: cfg.body_from_camera(),
            rate_hz: cfg.rate_hz,
            pool: Vec::new(),
        }
    }

    pub fn body_from_camera(&self) -> &Isometry3<f64> {
        &self.body_from_camera
    }

    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    pub fn renderer_mut(&mut self) -> &mut Renderer {
        &mut self.renderer
    }

    /// The true `world_from_camera` and the camera's motion (camera axes) of a truth.
    pub fn camera_truth(&self, truth: &WorldTruth) -> (Isometry3<f64>, CameraMotion) {
        let hs = &truth.heli;
        let world_from_body =
            Isometry3::from_parts(Translation3::from(hs.pos_in_world_m), hs.world_from_body);
        let world_from_camera = world_from_body * self.body_from_camera;
        let r_bc = self.body_from_camera.rotation;
        let vel_body = hs.world_from_body.inverse() * hs.vel_in_world_mps
            + hs.rate_in_body_radps.cross(&self.body_from_camera.translation.vector);
        let motion = CameraMotion {
            vel_mps: r_bc.inverse() * vel_body,
            rate_radps: r_bc.inverse() * hs.rate_in_body_radps,
        };
        (world_from_camera, motion)
    }
}

impl Sensor for CameraSensor {
    type Output = Arc<GrayImage>;

    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn sample(&mut self, truth: &WorldTruth, _now_s: f64, rng: &mut SimRng) -> Arc<GrayImage> {
        let (world_from_camera, motion) = self.camera_truth(truth);
        let slot = self.pool.iter().position(|a| Arc::strong_count(a) == 1);
        let mut frame = match slot {
            Some(i) => self.pool.swap_remove(i),
            None => Arc::new(self.renderer.blank_image()),
        };
        if let Some(img) = Arc::get_mut(&mut frame) {
            self.renderer.render(
                &world_from_camera,
                Some(&truth.platform),
                &[],
                Some(&motion),
                rng,
                img,
            );
        }
        if self.pool.len() < 8 {
            self.pool.push(Arc::clone(&frame));
        }
        frame
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::AirsideConfig;

    #[test]
    fn nominal_mount_looks_down_with_image_top_forward() {
        let cfg = AirsideConfig::defaults().unwrap();
        let mut c = cfg.camera.clone();
        c.mount_rpy_deg = [0.0; 3];
        let b = c.body_from_camera();
        assert!((b.rotation * Vector3::z() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((b.rotation * Vector3::x() - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert!((b.rotation * Vector3::y() - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn bad_mount_is_named() {
        let e = AirsideConfig::from_overlay_str(Some((
            "t",
            "[camera]\nmount_rpy_deg = [0.0, 45.0, 0.0]\n",
        )))
        .unwrap_err();
        assert!(e.to_string().contains("camera.mount_rpy_deg"), "{e}");
    }

    #[test]
    fn render_is_deterministic_and_shows_the_board() {
        let cam = CameraModel::default_camera().unwrap();
        let pat = Pattern::default_pattern().unwrap();
        let mut r = Renderer::new(cam, pat, ImageLook::default(), 5);
        let platform = PlatformTruth {
            pos_in_world_m: Vector3::new(1.0, 2.0, 0.0),
            heading_rad: 0.4,
            size_m: nalgebra::Vector2::new(1.2, 1.2),
        };
        let cfg = AirsideConfig::defaults().unwrap();
        let mut c = cfg.camera.clone();
        c.mount_position_m = [0.0; 3];
        c.mount_rpy_deg = [0.0; 3];
        let body =
            Isometry3::from_parts(Translation3::new(1.0, 2.0, 2.0), UnitQuaternion::identity());
        let pose = body * c.body_from_camera();
        let mut a = r.blank_image();
        let mut b = r.blank_image();
        r.render(&pose, Some(&platform), &[], None, &mut crate::rng::from_seed(3), &mut a);
        r.render(&pose, Some(&platform), &[], None, &mut crate::rng::from_seed(3), &mut b);
        assert_eq!(a, b);
        // The centre of the image is the board's small centre rectangle: white.
        assert!(a.get_pixel(320, 240)[0] > 150);
        // Next to it, between rectangles: dark board.
        let dark = a.get_pixel(320, 240 + 25)[0];
        assert!(dark < 60, "{dark}");
    }

    #[test]
    fn motion_blur_smears_along_the_motion_and_the_board_is_still_read() {
        let cam = CameraModel::default_camera().unwrap();
        let pat = Pattern::default_pattern().unwrap();
        let look = ImageLook {
            motion_blur: true,
            exposure_s: 0.01,
            noise_sigma: 0.0,
            ..ImageLook::default()
        };
        let mut r = Renderer::new(cam, pat.clone(), look, 5);
        let platform = PlatformTruth {
            pos_in_world_m: Vector3::zeros(),
            heading_rad: 0.0,
            size_m: nalgebra::Vector2::new(1.2, 1.2),
        };
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 2.0),
            crate::vision::eval::look_down(0.0),
        );
        let mut still = r.blank_image();
        let mut moving = r.blank_image();
        r.render(&pose, Some(&platform), &[], None, &mut crate::rng::from_seed(1), &mut still);
        // 1 m/s along camera x at 2 m for 10 ms: about 2.3 pixels of smear.
        let m = CameraMotion { vel_mps: Vector3::new(1.0, 0.0, 0.0), rate_radps: Vector3::zeros() };
        r.render(&pose, Some(&platform), &[], Some(&m), &mut crate::rng::from_seed(1), &mut moving);
        assert_ne!(still, moving);
        // Edges across the motion (vertical in the image) soften; the pattern is still found.
        let grad = |img: &GrayImage| {
            (1..639u32)
                .map(|x| {
                    (i32::from(img.get_pixel(x + 1, 240)[0]) - i32::from(img.get_pixel(x, 240)[0]))
                        .abs()
                })
                .max()
                .unwrap_or(0)
        };
        assert!(grad(&moving) < grad(&still), "{} {}", grad(&moving), grad(&still));
        let mut v = crate::vision::Vision::new(pat, cam, crate::vision::VisionParams::default());
        assert!(v.process(&moving, Some(&pose)).unwrap().fix.is_some());
    }
}
