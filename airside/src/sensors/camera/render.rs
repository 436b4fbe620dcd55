//! The renderer: its state (camera, pattern, look, the undistorted rays, the block corners,
//! the tables of `noise` and `texture`, the rectangle grid, per-frame working memory), its
//! construction, and the development of a frame: exposure, then block by block the grey levels
//! (`blocks` classifies, `shade` computes), brightness, vignetting, noise and quantisation;
//! with motion blur the whole frame at once. [`Developing`] hands a frame to the vision.
//!
//! Frames: camera OpenCV axes (x right, y down, z optical axis), poses `world_from_camera` into
//! the world (ENU); the board in the platform frame (board centre, z up, rotated by the heading
//! about world z); image pixels (u right, v down, integer values at pixel centres).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use image::GrayImage;
use nalgebra::{Isometry3, Vector3};
use rand::RngCore;

use super::frame::{CameraFrame, CameraMotion, Exposure, GroundPatch};
use super::mount::ImageLook;
use super::noise::{NOISE_LEN, Wy, gauss64, noise_table};
use super::texture::{ground_texture, round_bits};
use crate::rng::SimRng;
use crate::sim::PlatformTruth;
use crate::vision::{CameraModel, FrameSource, Pattern, PixelRect};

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

/// Rectangles are looked up through a grid over the board; each cell lists those within this
/// margin, which bounds the anti-aliasing ramp (pixel footprints up to about 0.1 m).
const CELL_MARGIN_M: f64 = 0.06;
pub(super) const GRID: usize = 16;

/// The renderer: camera, pattern, ground texture and working memory.
///
/// The fields that `blocks` and `shade` read are `pub(super)`: those modules hold the
/// renderer's other methods, split off along the steps of a frame, not other owners.
#[derive(Debug, Clone)]
pub struct Renderer {
    pub(super) camera: CameraModel,
    pub(super) pattern: Pattern,
    pub(super) look: ImageLook,
    /// Undistorted normalised x and y of every pixel, for rows -1..h and columns 0..=w (the extra
    /// row and column give the footprint's derivatives).
    pub(super) ray_x: Arc<[f32]>,
    pub(super) ray_y: Arc<[f32]>,
    /// Pixel columns and rows of the block corners (multiples of `BLOCK`, then the image size).
    pub(super) corner_u: Vec<usize>,
    pub(super) corner_v: Vec<usize>,
    /// Undistorted normalised rays of the block corners, row-major over `corner_u` x `corner_v`.
    pub(super) corner_ray: Vec<[f32; 2]>,
    /// Per frame: the corners' board-plane points (platform x/y), ground points (world x/y), and
    /// whether their ray points down steeply enough for the ground to be interpolated.
    pub(super) corner_board: Vec<[f32; 2]>,
    pub(super) corner_ground: Vec<[f32; 2]>,
    pub(super) corner_steep: Vec<bool>,
    /// Per corner, the id of the frame its points above are of (0: none): a corner shared by
    /// blocks developed in different runs or reads is projected once per frame.
    pub(super) corner_frame: Vec<u64>,
    /// Per frame: what each block shows.
    pub(super) blocks: Vec<Block>,
    /// Standard normal draws in a fixed shuffled order, plus a copy of the first row's worth at
    /// the end: each image row adds `sigma` times a slice of it starting at a random offset.
    noise_table: Arc<[f32]>,
    /// Squared column distance from the principal point, for the vignetting.
    col_du2: Vec<f32>,
    /// Per frame: `gain * vignetting * du²` per column.
    col_vig: Vec<f32>,
    pub(super) texture: Vec<u8>,
    /// Per grid cell, the rectangles (index into `rects`) near it.
    pub(super) cells: Vec<Vec<u16>>,
    /// Rectangles as (cx, cy, half w, half h), f32.
    pub(super) rects: Vec<[f32; 4]>,
    /// Rectangles as (x0, x1, y0, y1) = (cx - half w, cx + half w, ...) of `rects`, in f32.
    pub(super) rect_bounds: Vec<[f32; 4]>,
    /// Per grid cell, the rectangles of `cells` as bits (rectangle k is bit k), when every
    /// rectangle lies on the board and there are at most 64 of them: `blocks` then looks only at
    /// the rectangles of the cells a block's box covers (`None`: at all of them).
    pub(super) cell_masks: Option<Vec<u64>>,
    /// Per block row: the grey levels of its image rows before exposure and noise.
    row_val: Vec<f32>,
    /// Per frame: each row's offset into the noise table.
    row_noise: Vec<usize>,
    /// Clutter of the frame as (cx, cy, cos, sin, half w, half h, grey, bounding radius).
    pub(super) patches: Vec<[f32; 8]>,
    scratch: Vec<u8>,
}

// The blocks' kinds and board coverage live here, with the renderer that stores them per frame:
// `blocks` writes them, `shade` reads them, and neither is imported by this module.

/// Side of the square pixel blocks that a frame is classified into: a block wholly on the dark
/// board, wholly inside one white rectangle, or wholly on plain ground is drawn without the
/// per-pixel coverage; only blocks near an edge pay for it.
pub(super) const BLOCK: usize = 8;
pub(super) const FLAT_DARK: u8 = 0;
pub(super) const FLAT_WHITE: u8 = 1;
pub(super) const GROUND: u8 = 2;
/// Near an edge: each pixel's own ray, the block's footprint and candidate rectangles.
pub(super) const MIXED: u8 = 3;
/// Near the horizon: each pixel on its own, footprints included.
pub(super) const EXACT: u8 = 4;
pub(super) const BOARD_NONE: u8 = 0;
pub(super) const BOARD_EDGE: u8 = 1;
pub(super) const BOARD_ALL: u8 = 2;

/// What one block of a frame shows.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Block {
    pub(super) kind: u8,
    /// Whether the board covers none, some or all of the block (`BOARD_*`).
    pub(super) board: u8,
    /// The rectangles that can touch the block (`u8::MAX`: too many, use the grid).
    pub(super) nrects: u8,
    pub(super) rects: [u8; 6],
    /// Whether a clutter patch can touch it.
    pub(super) clutter: bool,
    /// Inverse footprint of a pixel on the board plane (platform x, y), and on the ground (the
    /// larger of x and y, for the turned clutter patches).
    pub(super) inv_fp: [f32; 2],
    pub(super) inv_fp_ground: f32,
}

impl Renderer {
    /// A renderer; the ground texture is generated from `texture_seed` (world-fixed).
    pub fn new(camera: CameraModel, pattern: Pattern, look: ImageLook, texture_seed: u64) -> Self {
        let (w, h) = (camera.width_px as usize, camera.height_px as usize);
        let ray = |x: f64, y: f64| {
            let n = camera.pixel_to_normalised(&nalgebra::Point2::new(x, y));
            [n.x as f32, n.y as f32]
        };
        let (ray_x, ray_y, noise_table) = camera_tables(&camera);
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
        let rects: Vec<[f32; 4]> = pattern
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
        let rect_bounds: Vec<[f32; 4]> = rects
            .iter()
            .map(|&[rcx, rcy, rhw, rhh]| [rcx - rhw, rcx + rhw, rcy - rhh, rcy + rhh])
            .collect();
        // A rectangle reaching past the board could touch a block whose box lies off the board,
        // beyond every cell that lists it.
        let on_board = pattern.rectangles.iter().all(|r| {
            (r.center_m.x.abs() + 0.5 * r.size_m[0] <= 0.5 * bw)
                && (r.center_m.y.abs() + 0.5 * r.size_m[1] <= 0.5 * bh)
        });
        let cell_masks = (on_board && rects.len() <= 64)
            .then(|| cells.iter().map(|c| c.iter().fold(0u64, |m, &k| m | (1 << k))).collect());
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
            corner_frame: vec![0; nc],
            blocks: vec![Block::default(); nblocks],
            noise_table,
            col_du2,
            col_vig: vec![0.0; w],
            texture,
            cells,
            rects,
            rect_bounds,
            cell_masks,
            row_val: vec![0.0; BLOCK * w],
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
        // Ids from one counter for the whole process, so that no two exposures share one,
        // whichever renderer (or clone of one) starts or develops them.
        static NEXT_ID: AtomicU64 = AtomicU64::new(1);
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        CameraFrame {
            exposure,
            image: buffer,
            developed: vec![false; nblocks],
            pending: nblocks,
            id,
        }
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
            self.classify_blocks(&f, frame.id, 0..nbx, 0..nby);
            let mut scratch = std::mem::take(&mut self.scratch);
            for by in 0..nby {
                self.shade_blocks(&f, by, 0, nbx, &mut vals, w);
                let v0 = self.corner_v[by];
                for v in v0..self.corner_v[by + 1] {
                    let dyv = v as f32 - cy;
                    let vrow = gain * (1.0 - vig * dyv * dyv);
                    let row = &mut scratch[v * w..(v + 1) * w];
                    let (vals, cvig) = (&vals[(v - v0) * w..][..w], &self.col_vig[..w]);
                    for u in 0..w {
                        row[u] = quantise(vals[u] * (vrow - cvig[u]));
                    }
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
                    self.classify_blocks(&f, frame.id, start..bx, by..by + 1);
                    let (u0, u1) = (self.corner_u[start], self.corner_u[bx]);
                    self.shade_blocks(&f, by, start, bx, &mut vals, w);
                    let v0 = self.corner_v[by];
                    for v in v0..self.corner_v[by + 1] {
                        let dyv = v as f32 - cy;
                        let vrow = gain * (1.0 - vig * dyv * dyv);
                        let off = self.row_noise[v];
                        // Exposure, vignetting, noise, quantisation (indexed over equal lengths so
                        // that it vectorises).
                        let row = &mut dst[v * w + u0..v * w + u1];
                        let vals = &vals[(v - v0) * w..][u0..u1];
                        let cvig = &self.col_vig[u0..u1];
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

/// A camera's undistorted rays (normalised x and y of every pixel, rows -1..h and columns 0..=w)
/// and its noise table (padded by a row's width), shared by every renderer of that camera in
/// the process: they depend on the camera alone, and a campaign builds a renderer per landing,
/// for which they were half the cost. The last few cameras are kept.
fn camera_tables(camera: &CameraModel) -> Tables {
    static CACHE: Mutex<Vec<(CameraModel, Tables)>> = Mutex::new(Vec::new());
    // A panic elsewhere while the lock was held leaves the list whole (entries are pushed
    // complete): use it.
    let mut cache = CACHE.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some((_, t)) = cache.iter().find(|(c, _)| c == camera) {
        return t.clone();
    }
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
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
    let tables: Tables = (ray_x.into(), ray_y.into(), noise_table(w).into());
    if cache.len() >= 4 {
        cache.remove(0);
    }
    cache.push((*camera, tables.clone()));
    tables
}

/// The rays' x and y and the noise table of [`camera_tables`].
type Tables = (Arc<[f32]>, Arc<[f32]>, Arc<[f32]>);

/// A grey level quantised to 8 bits (rounded, clamped to 0..=255).
#[inline]
fn quantise(v: f32) -> u8 {
    round_bits(v.clamp(0.0, 255.0)) as u8
}
