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
//! Rendering: every pixel's ray (undistorted once, at construction) meets the board's plane and
//! the ground plane. The board and its rectangles are drawn with analytic area coverage over the
//! pixel's footprint on the board plane (anti-aliased edges, plus a little optical blur), the
//! ground with a procedural texture fixed to the world (tiled, generated once from the seed) and
//! optional clutter patches, anti-aliased over the footprint on the ground. To keep a frame
//! under a millisecond, the image is first split into 8 x 8 pixel blocks whose corners are
//! projected: a block whose grown footprint lies wholly on the dark board or inside one white
//! rectangle is filled with that grey level, one wholly on plain ground reads the texture at
//! ground points interpolated between its corners, and only blocks near an edge (or near the
//! horizon) compute each pixel's own ray and coverage. Then brightness, vignetting, optional
//! motion blur along the image motion over the exposure, and sensor noise: each row adds a
//! slice, at a random offset, of a fixed shuffled table of standard normal draws. Randomness
//! comes only from the generator passed in (one brightness draw and one seed per frame), so the
//! same seed gives the same image bit for bit.
//!
//! Development on demand: the camera as a sensor ([`CameraSensor`]) fixes a frame's
//! [`Exposure`] when it samples and computes pixels only when they are read
//! ([`Renderer::develop`], block by block), as a machine-vision sensor reads out a window. Each
//! row's noise offset is drawn in row order from the frame's seed whatever is developed, so a
//! developed pixel equals the whole-frame render's. Tracking then pays for the windows around
//! the rectangles it expects, not for the frame.

use image::GrayImage;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, RngCore};
use serde::Deserialize;

use super::Sensor;
use crate::rng::SimRng;
use crate::sim::{PlatformTruth, WorldTruth};
use crate::vision::{CameraModel, FrameSource, Pattern, PixelRect};
use flight::config::{ConfigError, check};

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

/// What a frame's pixels depend on, fixed at the moment of exposure: the camera's true pose, the
/// scene, and the frame's own random draws.
#[derive(Debug, Clone)]
pub struct Exposure {
    pub world_from_camera: Isometry3<f64>,
    pub platform: Option<PlatformTruth>,
    pub clutter: Vec<GroundPatch>,
    pub motion: Option<CameraMotion>,
    gain: f64,
    seed: u64,
}

/// A camera frame whose pixels are computed when first read ([`Renderer::develop`]), like a
/// sensor's windowed readout: tracking reads only the window around the expected pattern, the
/// search and the station the whole frame. Developed pixels are exactly those of a whole-frame
/// render of the same exposure; the others are not part of the frame (a delivery says whether
/// it is complete).
#[derive(Debug, Clone)]
pub struct CameraFrame {
    exposure: Exposure,
    image: GrayImage,
    /// Per 8 x 8 block, row-major: whether its pixels are computed.
    developed: Vec<bool>,
    pending: usize,
}

impl CameraFrame {
    pub fn exposure(&self) -> &Exposure {
        &self.exposure
    }

    /// The pixels so far (undeveloped blocks hold stale values: see [`Renderer::start_frame`]).
    pub fn image(&self) -> &GrayImage {
        &self.image
    }

    /// Whether every pixel is developed.
    pub fn is_complete(&self) -> bool {
        self.pending == 0
    }

    pub fn into_image(self) -> GrayImage {
        self.image
    }
}

/// A frame being read by the vision system: develops what it asks for.
#[derive(Debug)]
pub struct Developing<'a> {
    pub renderer: &'a mut Renderer,
    pub frame: &'a mut CameraFrame,
}

impl FrameSource for Developing<'_> {
    fn pixels(&mut self, reads: Option<&[PixelRect]>) -> &GrayImage {
        self.renderer.develop(self.frame, reads);
        &self.frame.image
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
    /// Pixel columns and rows of the block corners (multiples of `BLOCK`, then the image size).
    corner_u: Vec<usize>,
    corner_v: Vec<usize>,
    /// Undistorted normalised rays of the block corners, row-major over `corner_u` x `corner_v`.
    corner_ray: Vec<[f32; 2]>,
    /// Per frame: the corners' board-plane points (platform x/y), ground points (world x/y), and
    /// whether their ray points down steeply enough for the ground to be interpolated.
    corner_board: Vec<[f32; 2]>,
    corner_ground: Vec<[f32; 2]>,
    corner_steep: Vec<bool>,
    /// Per frame: what each block shows.
    blocks: Vec<Block>,
    /// Standard normal draws in a fixed shuffled order, plus a copy of the first row's worth at
    /// the end: each image row adds `sigma` times a slice of it starting at a random offset.
    noise_table: Vec<f32>,
    /// Squared column distance from the principal point, for the vignetting.
    col_du2: Vec<f32>,
    /// Per frame: `gain * vignetting * du²` per column.
    col_vig: Vec<f32>,
    texture: Vec<u8>,
    /// Per grid cell, the rectangles (index into `rects`) near it.
    cells: Vec<Vec<u16>>,
    /// Rectangles as (cx, cy, half w, half h), f32.
    rects: Vec<[f32; 4]>,
    row_val: Vec<f32>,
    /// Per frame: each row's offset into the noise table.
    row_noise: Vec<usize>,
    /// Clutter of the frame as (cx, cy, cos, sin, half w, half h, grey, bounding radius).
    patches: Vec<[f32; 8]>,
    scratch: Vec<u8>,
}

/// Side of the square pixel blocks that a frame is classified into: a block wholly on the dark
/// board, wholly inside one white rectangle, or wholly on plain ground is drawn without the
/// per-pixel coverage; only blocks near an edge pay for it.
const BLOCK: usize = 8;
const FLAT_DARK: u8 = 0;
const FLAT_WHITE: u8 = 1;
const GROUND: u8 = 2;
/// Near an edge: each pixel's own ray, the block's footprint and candidate rectangles.
const MIXED: u8 = 3;
/// Near the horizon: each pixel on its own, footprints included.
const EXACT: u8 = 4;
const BOARD_NONE: u8 = 0;
const BOARD_EDGE: u8 = 1;
const BOARD_ALL: u8 = 2;

/// What one block of a frame shows.
#[derive(Debug, Clone, Copy, Default)]
struct Block {
    kind: u8,
    /// Whether the board covers none, some or all of the block (`BOARD_*`).
    board: u8,
    /// The rectangles that can touch the block (`u8::MAX`: too many, use the grid).
    nrects: u8,
    rects: [u8; 6],
    /// Whether a clutter patch can touch it.
    clutter: bool,
    /// Inverse footprint of a pixel on the board plane (platform x, y), and on the ground (the
    /// larger of x and y, for the turned clutter patches).
    inv_fp: [f32; 2],
    inv_fp_ground: f32,
}

/// The footprint of a block's pixel on a plane along x and y (blur included), from the block's
/// corner points `pts[ids]` (top-left, top-right, bottom-left, bottom-right).
fn block_footprint(
    pts: &[[f32; 2]],
    ids: &[usize; 4],
    bu: usize,
    bv: usize,
    blur: f32,
) -> (f32, f32) {
    let [a, b, c, d] = ids.map(|i| pts[i]);
    let along_u = |k: usize| 0.5 * ((b[k] - a[k]).abs() + (d[k] - c[k]).abs()) / bu as f32;
    let along_v = |k: usize| 0.5 * ((c[k] - a[k]).abs() + (d[k] - b[k]).abs()) / bv as f32;
    (((along_u(0) + along_v(0)) * blur).max(1e-6), ((along_u(1) + along_v(1)) * blur).max(1e-6))
}

/// The bounding box `[x0, y0, x1, y1]` of the corner points `pts[ids]`, grown by 3/4 of the
/// footprint (1/2 is the ramp's reach; the rest is slack for the footprint's change and the
/// curvature of the mapping inside the block).
fn bounding_box(pts: &[[f32; 2]], ids: &[usize; 4], fx: f32, fy: f32) -> [f32; 4] {
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for &i in ids {
        let [x, y] = pts[i];
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let (mx, my) = (0.75 * fx, 0.75 * fy);
    [x0 - mx, y0 - my, x1 + mx, y1 + my]
}

/// The cell of the rectangle grid under board point `l`.
#[inline]
fn grid_cell(f: &Frame, l: &[f32; 2]) -> usize {
    let gx = ((l[0] + f.hbw) * (GRID as f32 / (2.0 * f.hbw))).clamp(0.0, (GRID - 1) as f32);
    let gy = ((l[1] + f.hbh) * (GRID as f32 / (2.0 * f.hbh))).clamp(0.0, (GRID - 1) as f32);
    gy as usize * GRID + gx as usize
}
/// A block corner whose ray's downward component (camera-to-world z) is weaker than this is
/// near the horizon, where ground points grow too fast to interpolate: its blocks are drawn
/// pixel by pixel.
const STEEP_RZ: f32 = 0.15;

const NOISE_BITS: u32 = 12;
const NOISE_LEN: usize = 1 << 16;

/// A fast generator for the per-row noise offsets, seeded per frame from the simulation's
/// stream.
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

/// `NOISE_LEN` standard normal draws (quantiles picked by a fixed generator, so every renderer
/// has the same table) followed by the first `pad` of them again, so that any offset below
/// `NOISE_LEN` can be read for `pad` values without wrapping.
fn noise_table(pad: usize) -> Vec<f32> {
    let quantiles = normal_quantiles(1 << NOISE_BITS);
    let mask = (1u64 << NOISE_BITS) - 1;
    let mut g = Wy(0x6e6f_6973_6574_6162);
    let mut t: Vec<f32> =
        (0..NOISE_LEN).map(|_| quantiles[((g.next() >> 20) & mask) as usize]).collect();
    let head: Vec<f32> = t.iter().copied().cycle().take(pad).collect();
    t.extend(head);
    t
}

/// The frame's geometry in f32: the board and ground planes seen from the camera.
#[derive(Debug, Clone, Copy)]
struct Frame {
    /// Platform x and y axes, world x and y axes and world z in camera coordinates.
    ex: [f32; 3],
    ey: [f32; 3],
    wx: [f32; 3],
    wy: [f32; 3],
    ez: [f32; 3],
    /// The camera centre in platform x/y and world x/y; heights of the board and the ground
    /// relative to the camera (negative below it).
    ox: f32,
    oy: f32,
    cwx: f32,
    cwy: f32,
    board_dz: f32,
    ground_dz: f32,
    has_board: bool,
    hbw: f32,
    hbh: f32,
    blur: f32,
}

impl Frame {
    /// Where the ray through normalised (x, y) meets the board plane (platform x/y) and the
    /// ground (world x/y), and the ray's world z (negative: downward).
    #[inline]
    fn hit(&self, x: f32, y: f32) -> ([f32; 2], [f32; 2], f32) {
        let rz = self.ez[0] * x + self.ez[1] * y + self.ez[2];
        let inv = 1.0 / rz.min(-1e-6);
        let sb = self.board_dz * inv;
        let sg = self.ground_dz * inv;
        let d = |e: &[f32; 3]| e[0] * x + e[1] * y + e[2];
        (
            [self.ox + sb * d(&self.ex), self.oy + sb * d(&self.ey)],
            [self.cwx + sg * d(&self.wx), self.cwy + sg * d(&self.wy)],
            rz,
        )
    }
}

impl Renderer {
    /// A renderer; the ground texture is generated from `texture_seed` (world-fixed).
    pub fn new(camera: CameraModel, pattern: Pattern, look: ImageLook, texture_seed: u64) -> Self {
        let (w, h) = (camera.width_px as usize, camera.height_px as usize);
        let ray = |x: f64, y: f64| {
            let n = camera.pixel_to_normalised(&nalgebra::Point2::new(x, y));
            [n.x as f32, n.y as f32]
        };
        // The undistortion only scales the distorted normalised point, by a factor that depends
        // on its radius alone: solved once per radius² on a fine table and interpolated (to
        // well below f32 precision), instead of Newton iterations for each of the 300 000 rays.
        let xd = |x: f64| (x - camera.cx_px) / camera.fx_px;
        let yd = |y: f64| (y - camera.cy_px) / camera.fy_px;
        let rd2_max = [(0.0, -1.0), (w as f64, -1.0), (0.0, h as f64), (w as f64, h as f64)]
            .iter()
            .map(|&(x, y)| xd(x).powi(2) + yd(y).powi(2))
            .fold(0.0, f64::max);
        const SCALE_STEPS: usize = 1 << 14;
        let scale: Vec<f64> = (0..=SCALE_STEPS + 1)
            .map(|i| {
                let rd = (rd2_max * i as f64 / SCALE_STEPS as f64).sqrt();
                if rd < 1e-9 {
                    return 1.0;
                }
                let n = camera.pixel_to_normalised(&nalgebra::Point2::new(
                    camera.cx_px + rd * camera.fx_px,
                    camera.cy_px,
                ));
                n.x / rd
            })
            .collect();
        let mut ray_x = Vec::with_capacity((w + 1) * (h + 1));
        let mut ray_y = Vec::with_capacity((w + 1) * (h + 1));
        for y in -1..h as i64 {
            let dy = yd(y as f64);
            for x in 0..=w {
                let dx = xd(x as f64);
                let t = (dx * dx + dy * dy) / rd2_max * SCALE_STEPS as f64;
                let i = (t as usize).min(SCALE_STEPS);
                let f = t - i as f64;
                let k = scale[i] + (scale[i + 1] - scale[i]) * f;
                ray_x.push((dx * k) as f32);
                ray_y.push((dy * k) as f32);
            }
        }
        let corners = |n: usize| -> Vec<usize> {
            let mut c: Vec<usize> = (0..n).step_by(BLOCK).collect();
            c.push(n);
            c
        };
        let (corner_u, corner_v) = (corners(w), corners(h));
        let corner_ray: Vec<[f32; 2]> = corner_v
            .iter()
            .flat_map(|&v| corner_u.iter().map(move |&u| (u, v)))
            .map(|(u, v)| ray(u as f64, v as f64))
            .collect();
        let nc = corner_ray.len();
        let nblocks = (corner_u.len() - 1) * (corner_v.len() - 1);
        let cx = camera.cx_px as f32;
        let col_du2 = (0..w).map(|u| (u as f32 - cx).powi(2)).collect();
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
            corner_u,
            corner_v,
            corner_ray,
            corner_board: vec![[0.0; 2]; nc],
            corner_ground: vec![[0.0; 2]; nc],
            corner_steep: vec![false; nc],
            blocks: vec![Block::default(); nblocks],
            noise_table: noise_table(w),
            col_du2,
            col_vig: vec![0.0; w],
            texture,
            cells,
            rects,
            row_val: vec![0.0; w],
            row_noise: vec![0; h],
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
        let exposure = self.expose(world_from_camera, platform, clutter, motion, rng);
        let mut frame = self.start_frame(exposure, std::mem::take(out));
        self.develop(&mut frame, None);
        *out = frame.image;
    }

    /// Fixes what a frame will show: the pose, the scene and the frame's random draws (one
    /// brightness draw and one noise seed, as [`Renderer::render`] takes them). No pixel is
    /// computed yet.
    pub fn expose(
        &self,
        world_from_camera: &Isometry3<f64>,
        platform: Option<&PlatformTruth>,
        clutter: &[GroundPatch],
        motion: Option<&CameraMotion>,
        rng: &mut SimRng,
    ) -> Exposure {
        let look = self.look;
        let gain = look.brightness * (1.0 + look.brightness_jitter * gauss64(rng)).max(0.0);
        let seed = rng.next_u64();
        Exposure {
            world_from_camera: *world_from_camera,
            platform: platform.copied(),
            clutter: clutter.to_vec(),
            motion: motion.copied(),
            gain,
            seed,
        }
    }

    /// A frame of `exposure` with nothing developed, drawn into `buffer` (reused if it has the
    /// camera's size). Undeveloped pixels hold whatever the buffer held (black when new): only
    /// developed pixels are the frame's.
    pub fn start_frame(&self, exposure: Exposure, mut buffer: GrayImage) -> CameraFrame {
        let (w, h) = (self.camera.width_px, self.camera.height_px);
        if buffer.dimensions() != (w, h) {
            buffer = self.blank_image();
        }
        let nblocks = self.blocks.len();
        CameraFrame { exposure, image: buffer, developed: vec![false; nblocks], pending: nblocks }
    }

    /// Computes the pixels of `frame` inside `rois` (`None`: all) that are not computed yet. A
    /// pixel comes out the same whichever parts were developed before it: the noise of each row
    /// starts at an offset drawn from the frame's seed in row order. With motion blur, which
    /// mixes neighbouring pixels, the whole frame is developed at once.
    pub fn develop(&mut self, frame: &mut CameraFrame, rois: Option<&[PixelRect]>) {
        if frame.pending == 0 || rois.is_some_and(|r| r.is_empty()) {
            return;
        }
        let (w, h) = (self.camera.width_px as usize, self.camera.height_px as usize);
        let nbx = self.corner_u.len() - 1;
        let nby = self.corner_v.len() - 1;
        let e = &frame.exposure;
        let look = self.look;
        let blur = look.motion_blur && e.motion.is_some();
        let whole = [PixelRect { u0: 0, v0: 0, u1: w as u32, v1: h as u32 }];
        let rois = match rois {
            Some(r) if !blur => r,
            _ => &whole,
        };
        let f = self.frame(&e.world_from_camera, e.platform.as_ref());
        self.patches.clear();
        for p in &e.clutter {
            let (s, co) = p.angle_rad.sin_cos();
            self.patches.push([
                p.center_in_world_m[0] as f32,
                p.center_in_world_m[1] as f32,
                co as f32,
                s as f32,
                0.5 * p.size_m[0] as f32,
                0.5 * p.size_m[1] as f32,
                p.grey as f32,
                0.5 * p.size_m[0].hypot(p.size_m[1]) as f32,
            ]);
        }
        let (cx, cy) = (self.camera.cx_px as f32, self.camera.cy_px as f32);
        let rmax2 = cx.max(w as f32 - cx).powi(2) + cy.max(h as f32 - cy).powi(2);
        let vig = look.vignetting as f32 / rmax2;
        let gain = e.gain as f32;
        for (cv, du2) in self.col_vig.iter_mut().zip(&self.col_du2) {
            *cv = gain * vig * du2;
        }
        // Row v's noise starts at the v-th draw of the frame's generator.
        let mut noise = Wy(e.seed);
        for o in self.row_noise.iter_mut() {
            *o = (noise.next() % NOISE_LEN as u64) as usize;
        }
        let sigma = look.noise_sigma as f32;
        let mut vals = std::mem::take(&mut self.row_val);
        if blur {
            self.classify_blocks(&f, 0..nbx, 0..nby);
            let mut scratch = std::mem::take(&mut self.scratch);
            for v in 0..h {
                self.shade_span(&f, v, 0, nbx, &mut vals);
                let dyv = v as f32 - cy;
                let vrow = gain * (1.0 - vig * dyv * dyv);
                let row = &mut scratch[v * w..(v + 1) * w];
                let (vals, cvig) = (&vals[..w], &self.col_vig[..w]);
                for u in 0..w {
                    row[u] = quantise(vals[u] * (vrow - cvig[u]));
                }
            }
            self.scratch = scratch;
            let m = e.motion.unwrap_or_default();
            self.motion_blur_into(&e.world_from_camera, e.platform.as_ref(), &m, &mut frame.image);
            let dst: &mut [u8] = &mut frame.image;
            for (v, row) in dst.chunks_exact_mut(w).enumerate() {
                let off = self.row_noise[v];
                let nz = &self.noise_table[off..off + w];
                for u in 0..w {
                    row[u] = quantise(f32::from(row[u]) + sigma * nz[u]);
                }
            }
            frame.developed.fill(true);
            frame.pending = 0;
            self.row_val = vals;
            return;
        }
        let dst: &mut [u8] = &mut frame.image;
        for r in rois {
            let bx0 = (r.u0 as usize / BLOCK).min(nbx);
            let bx1 = (r.u1 as usize).div_ceil(BLOCK).min(nbx);
            let by0 = (r.v0 as usize / BLOCK).min(nby);
            let by1 = (r.v1 as usize).div_ceil(BLOCK).min(nby);
            for by in by0..by1 {
                let mut bx = bx0;
                while bx < bx1 {
                    // A run of blocks of this block row still to develop.
                    if frame.developed[by * nbx + bx] {
                        bx += 1;
                        continue;
                    }
                    let start = bx;
                    while bx < bx1 && !frame.developed[by * nbx + bx] {
                        frame.developed[by * nbx + bx] = true;
                        bx += 1;
                    }
                    frame.pending -= bx - start;
                    self.classify_blocks(&f, start..bx, by..by + 1);
                    let (u0, u1) = (self.corner_u[start], self.corner_u[bx]);
                    for v in self.corner_v[by]..self.corner_v[by + 1] {
                        self.shade_span(&f, v, start, bx, &mut vals);
                        let dyv = v as f32 - cy;
                        let vrow = gain * (1.0 - vig * dyv * dyv);
                        let off = self.row_noise[v];
                        // Exposure, vignetting, noise, quantisation (indexed over equal lengths so
                        // that it vectorises).
                        let row = &mut dst[v * w + u0..v * w + u1];
                        let (vals, cvig) = (&vals[u0..u1], &self.col_vig[u0..u1]);
                        let nz = &self.noise_table[off + u0..off + u1];
                        for k in 0..row.len() {
                            row[k] = quantise(vals[k] * (vrow - cvig[k]) + sigma * nz[k]);
                        }
                    }
                }
            }
        }
        self.row_val = vals;
    }

    /// The frame's geometry: board and ground planes in camera coordinates.
    fn frame(&self, world_from_camera: &Isometry3<f64>, platform: Option<&PlatformTruth>) -> Frame {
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
        let d = c - ppos;
        let board_dz = (ppos.z - c.z) as f32;
        Frame {
            ex: f(rt * Vector3::new(ch, sh, 0.0)),
            ey: f(rt * Vector3::new(-sh, ch, 0.0)),
            wx: f(rt * Vector3::x()),
            wy: f(rt * Vector3::y()),
            ez: f(rt * Vector3::z()),
            ox: (d.x * ch + d.y * sh) as f32,
            oy: (-d.x * sh + d.y * ch) as f32,
            cwx: c.x as f32,
            cwy: c.y as f32,
            board_dz,
            ground_dz: (-c.z) as f32,
            has_board: platform.is_some() && board_dz < 0.0,
            hbw: 0.5 * self.pattern.board_size_m[0] as f32,
            hbh: 0.5 * self.pattern.board_size_m[1] as f32,
            blur: 1.0 + 0.5 * self.look.blur_px as f32,
        }
    }

    /// Projects the block corners and decides per block what it shows. A block is flat (dark
    /// board or white rectangle) or plain ground only when the bounding box of its corners'
    /// points, grown by more than the largest half footprint a pixel in it can have, stays clear
    /// of every edge: then the per-pixel coverage would be exactly 0 or 1 everywhere in it. Near
    /// an edge the block keeps the few rectangles that can touch it.
    fn classify_blocks(
        &mut self,
        f: &Frame,
        bxs: std::ops::Range<usize>,
        bys: std::ops::Range<usize>,
    ) {
        let nu = self.corner_u.len();
        let nbx = nu - 1;
        for cy in bys.start..=bys.end {
            for cx in bxs.start..=bxs.end {
                let i = cy * nu + cx;
                let r = self.corner_ray[i];
                let (b, g, rz) = f.hit(r[0], r[1]);
                self.corner_board[i] = b;
                self.corner_ground[i] = g;
                self.corner_steep[i] = rz < -STEEP_RZ;
            }
        }
        for by in bys {
            let bv = self.corner_v[by + 1] - self.corner_v[by];
            for bx in bxs.clone() {
                let bu = self.corner_u[bx + 1] - self.corner_u[bx];
                let ids =
                    [by * nu + bx, by * nu + bx + 1, (by + 1) * nu + bx, (by + 1) * nu + bx + 1];
                let block = if ids.iter().all(|&i| self.corner_steep[i]) {
                    self.classify(f, &ids, bu, bv)
                } else {
                    Block { kind: EXACT, ..Block::default() }
                };
                self.blocks[by * nbx + bx] = block;
            }
        }
    }

    fn classify(&self, f: &Frame, ids: &[usize; 4], bu: usize, bv: usize) -> Block {
        let mut block = Block { kind: MIXED, board: BOARD_NONE, ..Block::default() };
        if f.has_board {
            let (fx, fy) = block_footprint(&self.corner_board, ids, bu, bv, f.blur);
            block.inv_fp = [1.0 / fx, 1.0 / fy];
            let [x0, y0, x1, y1] = bounding_box(&self.corner_board, ids, fx, fy);
            let (hw, hh) = (f.hbw, f.hbh);
            let off = x1 <= -hw || x0 >= hw || y1 <= -hh || y0 >= hh;
            let inside = x0 >= -hw && x1 <= hw && y0 >= -hh && y1 <= hh;
            block.board = if off {
                BOARD_NONE
            } else if inside {
                BOARD_ALL
            } else {
                BOARD_EDGE
            };
            if !off {
                let mut white = false;
                let mut edge = false;
                for (k, &[rcx, rcy, rhw, rhh]) in self.rects.iter().enumerate() {
                    let (ax0, ax1, ay0, ay1) = (rcx - rhw, rcx + rhw, rcy - rhh, rcy + rhh);
                    if x1 <= ax0 || x0 >= ax1 || y1 <= ay0 || y0 >= ay1 {
                        continue;
                    }
                    if x0 >= ax0 && x1 <= ax1 && y0 >= ay0 && y1 <= ay1 {
                        white = true;
                    } else {
                        edge = true;
                    }
                    if usize::from(block.nrects) < block.rects.len() {
                        block.rects[usize::from(block.nrects)] = k as u8;
                        block.nrects += 1;
                    } else {
                        block.nrects = u8::MAX;
                    }
                }
                if inside && !edge {
                    block.kind = if white { FLAT_WHITE } else { FLAT_DARK };
                    return block;
                }
            }
        }
        if !self.patches.is_empty() && block.board != BOARD_ALL {
            let (fx, fy) = block_footprint(&self.corner_ground, ids, bu, bv, f.blur);
            block.inv_fp_ground = 1.0 / fx.max(fy);
            let [x0, y0, x1, y1] = bounding_box(&self.corner_ground, ids, fx, fy);
            let clear = self.patches.iter().all(|p| {
                p[0] + p[7] <= x0 || p[0] - p[7] >= x1 || p[1] + p[7] <= y0 || p[1] - p[7] >= y1
            });
            block.clutter = !clear;
        }
        if block.board == BOARD_NONE && !block.clutter {
            block.kind = GROUND;
        }
        block
    }

    /// The grey level (before exposure and noise) of the pixels of image row `v` in blocks
    /// `bx0..bx1`, into `vals` (indexed by column).
    fn shade_span(&self, f: &Frame, v: usize, bx0: usize, bx1: usize, vals: &mut [f32]) {
        let nu = self.corner_u.len();
        let nbx = nu - 1;
        let by = v / BLOCK;
        let (v0, v1) = (self.corner_v[by], self.corner_v[by + 1]);
        let t = (v - v0) as f32 / (v1 - v0) as f32;
        let board_grey = self.look.board_grey as f32;
        let white = (self.look.white_grey - self.look.board_grey) as f32;
        for bx in bx0..bx1 {
            let (u0, u1) = (self.corner_u[bx], self.corner_u[bx + 1]);
            let span = &mut vals[u0..u1];
            let block = &self.blocks[by * nbx + bx];
            match block.kind {
                FLAT_DARK => span.fill(board_grey),
                FLAT_WHITE => span.fill(board_grey + white),
                GROUND => {
                    // The ground points of the row, interpolated between the block's corners
                    // (the mapping is nearly affine over a block).
                    let g = &self.corner_ground;
                    let (a, b) = (g[by * nu + bx], g[by * nu + bx + 1]);
                    let (c, d) = (g[(by + 1) * nu + bx], g[(by + 1) * nu + bx + 1]);
                    let lx = a[0] + (c[0] - a[0]) * t;
                    let ly = a[1] + (c[1] - a[1]) * t;
                    let n = (u1 - u0) as f32;
                    let sx = (b[0] + (d[0] - b[0]) * t - lx) / n;
                    let sy = (b[1] + (d[1] - b[1]) * t - ly) / n;
                    // Texel indices for a whole block first (a fixed-length loop that
                    // vectorises), then the lookups.
                    let mut idx = [0u32; BLOCK];
                    for (k, i) in idx.iter_mut().enumerate() {
                        let s = k as f32;
                        *i = texel_index(lx + s * sx, ly + s * sy);
                    }
                    let tex = &self.texture[..TEX_SIZE * TEX_SIZE];
                    for (out, &i) in span.iter_mut().zip(&idx) {
                        *out = f32::from(tex[i as usize & (TEX_SIZE * TEX_SIZE - 1)]);
                    }
                }
                MIXED => {
                    if block.nrects != u8::MAX
                        && let Ok(run) = <&mut [f32; BLOCK]>::try_from(&mut *span)
                    {
                        self.shade_edge_run(f, block, u0, v, board_grey, white, run);
                    } else {
                        for (k, out) in span.iter_mut().enumerate() {
                            *out = self.shade_edge_pixel(f, block, u0 + k, v, board_grey, white);
                        }
                    }
                }
                _ => {
                    for (k, out) in span.iter_mut().enumerate() {
                        *out = self.shade_pixel(f, u0 + k, v, board_grey, white);
                    }
                }
            }
        }
    }

    /// A pixel of a block near an edge: its exact ray, the block's footprint and candidate
    /// rectangles.
    #[inline]
    fn shade_edge_pixel(
        &self,
        f: &Frame,
        block: &Block,
        u: usize,
        v: usize,
        board_grey: f32,
        white: f32,
    ) -> f32 {
        let stride = self.camera.width_px as usize + 1;
        let i = (v + 1) * stride + u;
        let (l, g, _) = f.hit(self.ray_x[i], self.ray_y[i]);
        let [ix, iy] = block.inv_fp;
        let mut cb = match block.board {
            BOARD_NONE => 0.0,
            BOARD_ALL => 1.0,
            _ => ramp(f.hbw - l[0].abs(), ix) * ramp(f.hbh - l[1].abs(), iy),
        };
        let mut board = board_grey;
        if cb > 0.0 {
            let mut white_cov = 0.0;
            let mut add = |k: usize| {
                let [rcx, rcy, rhw, rhh] = self.rects[k];
                let a = ramp(rhw - (l[0] - rcx).abs(), ix);
                if a > 0.0 {
                    white_cov += a * ramp(rhh - (l[1] - rcy).abs(), iy);
                }
            };
            if block.nrects == u8::MAX {
                for &k in &self.cells[grid_cell(f, &l)] {
                    add(usize::from(k));
                }
            } else {
                for &k in &block.rects[..usize::from(block.nrects)] {
                    add(usize::from(k));
                }
            }
            board += white * white_cov;
            if cb >= 1.0 {
                return board;
            }
        } else {
            cb = 0.0;
        }
        let ground = self.ground_at(block, g[0], g[1]);
        ground + (board - ground) * cb
    }

    /// [`Renderer::shade_edge_pixel`] for the 8 pixels of a block's row at once, stage by stage
    /// over fixed-length arrays so that each stage vectorises (the same operations per pixel,
    /// so the same values). For blocks with their own list of rectangles.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn shade_edge_run(
        &self,
        f: &Frame,
        block: &Block,
        u0: usize,
        v: usize,
        board_grey: f32,
        white: f32,
        out: &mut [f32; BLOCK],
    ) {
        let stride = self.camera.width_px as usize + 1;
        let i = (v + 1) * stride + u0;
        let (rx, ry) = (&self.ray_x[i..i + BLOCK], &self.ray_y[i..i + BLOCK]);
        let (mut lx, mut ly, mut gx, mut gy) =
            ([0f32; BLOCK], [0f32; BLOCK], [0f32; BLOCK], [0f32; BLOCK]);
        for k in 0..BLOCK {
            let (l, g, _) = f.hit(rx[k], ry[k]);
            lx[k] = l[0];
            ly[k] = l[1];
            gx[k] = g[0];
            gy[k] = g[1];
        }
        let [ix, iy] = block.inv_fp;
        let mut cb = [0f32; BLOCK];
        match block.board {
            BOARD_NONE => {}
            BOARD_ALL => cb = [1.0; BLOCK],
            _ => {
                for k in 0..BLOCK {
                    cb[k] = ramp(f.hbw - lx[k].abs(), ix) * ramp(f.hbh - ly[k].abs(), iy);
                }
            }
        }
        let mut wc = [0f32; BLOCK];
        for &r in &block.rects[..usize::from(block.nrects)] {
            let [rcx, rcy, rhw, rhh] = self.rects[usize::from(r)];
            for k in 0..BLOCK {
                // A pixel the rectangle misses adds 0 * ramp = +0.
                let a = ramp(rhw - (lx[k] - rcx).abs(), ix);
                wc[k] += a * ramp(rhh - (ly[k] - rcy).abs(), iy);
            }
        }
        for k in 0..BLOCK {
            let board = board_grey + white * wc[k];
            out[k] = if cb[k] >= 1.0 {
                board
            } else if cb[k] > 0.0 {
                let ground = self.ground_at(block, gx[k], gy[k]);
                ground + (board - ground) * cb[k]
            } else {
                self.ground_at(block, gx[k], gy[k])
            };
        }
    }

    /// The ground's grey level at world x/y, clutter included.
    #[inline]
    fn ground_at(&self, block: &Block, x: f32, y: f32) -> f32 {
        let ground = texture_at(&self.texture, x, y);
        if block.clutter { self.clutter_over(ground, &[x, y], block.inv_fp_ground) } else { ground }
    }

    /// The clutter patches over ground grey `ground` at ground point `g`, with the inverse
    /// footprint `ig`.
    #[inline]
    fn clutter_over(&self, mut ground: f32, g: &[f32; 2], ig: f32) -> f32 {
        for p in &self.patches {
            let dx = g[0] - p[0];
            let dy = g[1] - p[1];
            let px = p[2] * dx + p[3] * dy;
            let py = -p[3] * dx + p[2] * dy;
            let a = ramp(p[4] - px.abs(), ig);
            if a > 0.0 {
                ground += (p[6] - ground) * a * ramp(p[5] - py.abs(), ig);
            }
        }
        ground
    }

    /// One pixel with its exact coverage: the board and its rectangles over the footprint of the
    /// pixel on the board plane, the ground with its clutter over its footprint on the ground.
    #[inline]
    fn shade_pixel(&self, f: &Frame, u: usize, v: usize, board_grey: f32, white: f32) -> f32 {
        let stride = self.camera.width_px as usize + 1;
        let i = (v + 1) * stride + u;
        let (rx, ry) = (&self.ray_x, &self.ray_y);
        let (l, g, _) = f.hit(rx[i], ry[i]);
        let (lu, gu, _) = f.hit(rx[i + 1], ry[i + 1]);
        let (lv, gv, _) = f.hit(rx[i - stride], ry[i - stride]);
        let blur = f.blur;
        // The pixel's footprint on a plane along its x and y, widened by the blur.
        let footprint = |p: &[f32; 2], pu: &[f32; 2], pv: &[f32; 2]| {
            let fx = (((pu[0] - p[0]).abs() + (p[0] - pv[0]).abs()) * blur).max(1e-6);
            let fy = (((pu[1] - p[1]).abs() + (p[1] - pv[1]).abs()) * blur).max(1e-6);
            (fx, fy)
        };
        let cb = if f.has_board {
            let (fx, fy) = footprint(&l, &lu, &lv);
            let (ix, iy) = (1.0 / fx, 1.0 / fy);
            let cb = ramp(f.hbw - l[0].abs(), ix) * ramp(f.hbh - l[1].abs(), iy);
            if cb > 0.0 {
                let mut white_cov = 0.0;
                for &k in &self.cells[grid_cell(f, &l)] {
                    let [rcx, rcy, rhw, rhh] = self.rects[usize::from(k)];
                    let a = ramp(rhw - (l[0] - rcx).abs(), ix);
                    if a > 0.0 {
                        white_cov += a * ramp(rhh - (l[1] - rcy).abs(), iy);
                    }
                }
                let board = board_grey + white * white_cov;
                if cb >= 1.0 {
                    return board;
                }
                Some((cb, board))
            } else {
                None
            }
        } else {
            None
        };
        let mut ground = texture_at(&self.texture, g[0], g[1]);
        if !self.patches.is_empty() {
            let (fx, fy) = footprint(&g, &gu, &gv);
            // Patches are turned on the ground: ramp over the larger footprint.
            ground = self.clutter_over(ground, &g, 1.0 / fx.max(fy));
        }
        match cb {
            Some((cb, board)) => ground + (board - ground) * cb,
            None => ground,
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
        // The blur is the same shift-and-add everywhere: whole-pixel offsets per tap.
        let offsets: Vec<(i64, i64)> = (0..taps)
            .map(|k| {
                let s = k as f64 / (taps - 1) as f64 - 0.5;
                ((s * du).round() as i64, (s * dv).round() as i64)
            })
            .collect();
        let src = &self.scratch;
        let (wi, hi) = (w as i64, h as i64);
        for v in 0..hi {
            for u in 0..wi {
                let mut acc = 0u32;
                for &(ou, ov) in &offsets {
                    let x = (u + ou).clamp(0, wi - 1) as usize;
                    let y = (v + ov).clamp(0, hi - 1) as usize;
                    acc += u32::from(src[y * w + x]);
                }
                dst[v as usize * w + u as usize] = ((acc as f64) / taps as f64).round() as u8;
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

/// Adding this to an f32 of magnitude below 2^22 leaves its value rounded to the nearest integer
/// in the low mantissa bits (offset by 2^22): a float-to-integer rounding that needs no
/// conversion instruction, no libm call and no saturation checks, and that vectorises.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// `x` rounded to the nearest integer (ties to even), modulo 2^22, for |x| < 2^22; something in
/// 0..2^23 otherwise.
#[inline]
fn round_bits(x: f32) -> u32 {
    (x + ROUND_MAGIC).to_bits() & 0x7f_ffff
}

#[inline]
fn texture_at(tex: &[u8], x: f32, y: f32) -> f32 {
    f32::from(tex[texel_index(x, y) as usize])
}

/// The index into the tiled texture of the texel under world x/y (the texel size divides 2^22,
/// so the rounding's offset does not move the tiling).
#[inline]
fn texel_index(x: f32, y: f32) -> u32 {
    const MASK: u32 = TEX_SIZE as u32 - 1;
    let k = 1.0 / TEX_TEXEL_M as f32;
    let i = round_bits(x * k - 0.5) & MASK;
    let j = round_bits(y * k - 0.5) & MASK;
    j * TEX_SIZE as u32 + i
}

/// A grey level quantised to 8 bits (rounded, clamped to 0..=255).
#[inline]
fn quantise(v: f32) -> u8 {
    round_bits(v.clamp(0.0, 255.0)) as u8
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
        // The smoothstep weight of each position within a lattice cell. Positions and periods
        // are integers and powers of two, so integer division and remainder give exactly the
        // cell and fraction that `floor` and `fract` would (without their libm calls).
        let smooth: Vec<f32> = (0..period)
            .map(|k| {
                let t = k as f32 / period as f32;
                t * t * (3.0 - 2.0 * t)
            })
            .collect();
        for (y, row) in acc.chunks_exact_mut(TEX_SIZE).enumerate() {
            let (y0, sy) = (y / period, smooth[y % period]);
            // n is a power of two: the lattice wraps with a mask.
            let r0 = &lattice[(y0 & (n - 1)) * n..][..n];
            let r1 = &lattice[((y0 + 1) & (n - 1)) * n..][..n];
            for (x, out) in row.iter_mut().enumerate() {
                let (x0, sx) = (x / period, smooth[x % period]);
                let x1 = (x0 + 1) & (n - 1);
                let a = r0[x0] + (r0[x1] - r0[x0]) * sx;
                let b = r1[x0] + (r1[x1] - r1[x0]) * sx;
                *out += amp * (a + (b - a) * sy);
            }
        }
    }
    acc.iter()
        .map(|v| (120.0 + v + 8.0 * (rng.random::<f32>() - 0.5)).round().clamp(0.0, 255.0) as u8)
        .collect()
}

/// The camera as a sensor of the simulation: exposes a frame at its rate from the truth; the
/// pixels are developed when read.
#[derive(Debug, Clone)]
pub struct CameraSensor {
    renderer: Renderer,
    body_from_camera: Isometry3<f64>,
    rate_hz: f64,
    /// Image buffers of frames no longer read, drawn into again.
    pool: Vec<GrayImage>,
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

    /// Hands back the buffer of a frame nobody reads any more.
    pub fn recycle(&mut self, image: GrayImage) {
        if self.pool.len() < 4 {
            self.pool.push(image);
        }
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
    type Output = CameraFrame;

    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn sample(&mut self, truth: &WorldTruth, _now_s: f64, rng: &mut SimRng) -> CameraFrame {
        let (world_from_camera, motion) = self.camera_truth(truth);
        let exposure = self.renderer.expose(
            &world_from_camera,
            Some(&truth.platform),
            &[],
            Some(&motion),
            rng,
        );
        let buffer = self.pool.pop().unwrap_or_default();
        self.renderer.start_frame(exposure, buffer)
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
    fn developing_in_windows_gives_the_pixels_of_a_whole_render() {
        let cam = CameraModel::default_camera().unwrap();
        let pat = Pattern::default_pattern().unwrap();
        let look = ImageLook { noise_sigma: 8.0, brightness_jitter: 0.1, ..ImageLook::default() };
        let mut r = Renderer::new(cam, pat, look, 5);
        let platform = PlatformTruth {
            pos_in_world_m: Vector3::new(0.3, -0.2, 0.0),
            heading_rad: 0.7,
            size_m: nalgebra::Vector2::new(1.2, 1.2),
        };
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.8),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI + 0.1, 0.05, 0.3),
        );
        let mut whole = r.blank_image();
        r.render(&pose, Some(&platform), &[], None, &mut crate::rng::from_seed(9), &mut whole);
        let e = r.expose(&pose, Some(&platform), &[], None, &mut crate::rng::from_seed(9));
        let mut frame = r.start_frame(e, r.blank_image());
        // Odd, overlapping windows, not on block boundaries.
        let a = PixelRect { u0: 13, v0: 7, u1: 200, v1: 101 };
        let b = PixelRect { u0: 150, v0: 90, u1: 455, v1: 333 };
        r.develop(&mut frame, Some(&[a, b]));
        assert!(!frame.is_complete());
        for (u, v, p) in frame.image().enumerate_pixels() {
            let inside = |r: &PixelRect| u >= r.u0 && u < r.u1 && v >= r.v0 && v < r.v1;
            if inside(&a) || inside(&b) {
                assert_eq!(p[0], whole.get_pixel(u, v)[0], "pixel ({u}, {v})");
            }
        }
        // Far from both windows nothing is computed yet.
        assert_eq!(frame.image().get_pixel(600, 450)[0], 0);
        r.develop(&mut frame, None);
        assert!(frame.is_complete());
        assert_eq!(frame.image(), &whole);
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
    fn clutter_shows_without_a_platform_with_sharp_edges() {
        // Clutter's anti-aliasing follows its footprint on the ground, also when no board is
        // drawn (it once took the footprint from the board plane, which then lay 1e9 m down,
        // and smeared every patch over the whole image).
        let cam = CameraModel::default_camera().unwrap();
        let pat = Pattern::default_pattern().unwrap();
        let look = ImageLook { noise_sigma: 0.0, vignetting: 0.0, ..ImageLook::default() };
        let mut r = Renderer::new(cam, pat, look, 5);
        let patch = GroundPatch {
            center_in_world_m: [0.0, 0.0],
            size_m: [0.4, 0.4],
            angle_rad: 0.0,
            grey: 250.0,
        };
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 2.0),
            crate::vision_eval::look_down(0.0),
        );
        let mut img = r.blank_image();
        r.render(&pose, None, &[patch], None, &mut crate::rng::from_seed(1), &mut img);
        assert!(img.get_pixel(320, 240)[0] > 240);
        // 0.2 m from the centre at 2 m is about 46 px: ground at 60 px, one blended pixel at most.
        assert!(img.get_pixel(320 + 60, 240)[0] < 200);
        let blended = (330..400u32).filter(|&x| (200..240).contains(&img.get_pixel(x, 240)[0]));
        assert!(blended.count() <= 2);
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
            crate::vision_eval::look_down(0.0),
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
