//! A frame's geometry in f32 (the board and ground planes seen from the camera) and the
//! classification of its 8 x 8 pixel blocks: which are wholly on the dark board, wholly inside
//! one white rectangle or wholly on plain ground (drawn without per-pixel coverage), and which
//! are near an edge or the horizon (drawn pixel by pixel). Methods of the renderer of `render`.
//!
//! Frames: camera OpenCV axes (x right, y down, z optical axis), rays as undistorted normalised
//! image coordinates; the board plane in platform x/y (board centre, rotated by the heading
//! about world z), the ground plane in world x/y (ENU); world z up.

use nalgebra::{Isometry3, Vector3};

use super::render::{
    BOARD_ALL, BOARD_EDGE, BOARD_NONE, Block, EXACT, FLAT_DARK, FLAT_WHITE, GRID, GROUND, MIXED,
    Renderer,
};
use crate::sim::PlatformTruth;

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
pub(super) fn grid_cell(f: &Frame, l: &[f32; 2]) -> usize {
    let (gx, gy) = grid_xy(f, l[0], l[1]);
    gy * GRID + gx
}

/// The column and row of the rectangle grid's cell under board point (x, y), clamped to the
/// grid.
#[inline]
fn grid_xy(f: &Frame, x: f32, y: f32) -> (usize, usize) {
    let gx = ((x + f.hbw) * (GRID as f32 / (2.0 * f.hbw))).clamp(0.0, (GRID - 1) as f32);
    let gy = ((y + f.hbh) * (GRID as f32 / (2.0 * f.hbh))).clamp(0.0, (GRID - 1) as f32);
    (gx as usize, gy as usize)
}

/// A block corner whose ray's downward component (camera-to-world z) is weaker than this is
/// near the horizon, where ground points grow too fast to interpolate: its blocks are drawn
/// pixel by pixel.
const STEEP_RZ: f32 = 0.15;

/// The frame's geometry in f32: the board and ground planes seen from the camera.
#[derive(Debug, Clone, Copy)]
pub(super) struct Frame {
    /// Platform x and y axes, world x and y axes and world z in camera coordinates, and the
    /// board's normal (world z unless the deck is tilted).
    ex: [f32; 3],
    ey: [f32; 3],
    wx: [f32; 3],
    wy: [f32; 3],
    ez: [f32; 3],
    en: [f32; 3],
    /// Whether the board lies level (its normal is world z): the ray meets it as it meets the
    /// ground, with one division for both.
    level: bool,
    /// The camera centre in platform x/y and world x/y; heights of the board (along its
    /// normal) and the ground relative to the camera (negative below it).
    ox: f32,
    oy: f32,
    cwx: f32,
    cwy: f32,
    board_dz: f32,
    ground_dz: f32,
    pub(super) has_board: bool,
    pub(super) hbw: f32,
    pub(super) hbh: f32,
    pub(super) blur: f32,
}

impl Frame {
    /// Where the ray through normalised (x, y) meets the board plane (platform x/y) and the
    /// ground (world x/y), and the ray's world z (negative: downward).
    #[inline]
    pub(super) fn hit(&self, x: f32, y: f32) -> ([f32; 2], [f32; 2], f32) {
        let rz = self.ez[0] * x + self.ez[1] * y + self.ez[2];
        let inv = 1.0 / rz.min(-1e-6);
        let sb = if self.level {
            self.board_dz * inv
        } else {
            let rn = self.en[0] * x + self.en[1] * y + self.en[2];
            self.board_dz / rn.min(-1e-6)
        };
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
    /// The frame's geometry: board and ground planes in camera coordinates.
    pub(super) fn frame(
        &self,
        world_from_camera: &Isometry3<f64>,
        platform: Option<&PlatformTruth>,
    ) -> Frame {
        let r = world_from_camera.rotation.to_rotation_matrix().into_inner();
        let c = world_from_camera.translation.vector;
        // Platform axes in camera coordinates, and the camera centre in platform coordinates.
        let (heading, ppos, level) = match platform {
            Some(p) => (p.heading_rad, p.pos_in_world_m, p.is_level()),
            None => (0.0, Vector3::new(0.0, 0.0, -1e9), true),
        };
        let rt = r.transpose();
        let f = |v: Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        let d = c - ppos;
        let (ex, ey, en, ox, oy, board_dz) = match platform {
            // A tilted deck (on a truck): its whole pose.
            Some(p) if !level => {
                let m = p.world_from_deck().into_inner();
                let (bx, by, bn) =
                    (m.column(0).into_owned(), m.column(1).into_owned(), m.column(2));
                (bx, by, bn.into_owned(), bx.dot(&d), by.dot(&d), -bn.dot(&d))
            }
            _ => {
                let (sh, ch) = heading.sin_cos();
                (
                    Vector3::new(ch, sh, 0.0),
                    Vector3::new(-sh, ch, 0.0),
                    Vector3::z(),
                    d.x * ch + d.y * sh,
                    -d.x * sh + d.y * ch,
                    ppos.z - c.z,
                )
            }
        };
        let board_dz = board_dz as f32;
        Frame {
            ex: f(rt * ex),
            ey: f(rt * ey),
            wx: f(rt * Vector3::x()),
            wy: f(rt * Vector3::y()),
            ez: f(rt * Vector3::z()),
            en: f(rt * en),
            level,
            ox: ox as f32,
            oy: oy as f32,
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

    /// Projects the block corners (those not projected for frame `frame_id` yet) and decides per block what it shows. A block is flat (dark
    /// board or white rectangle) or plain ground only when the bounding box of its corners'
    /// points, grown by more than the largest half footprint a pixel in it can have, stays clear
    /// of every edge: then the per-pixel coverage would be exactly 0 or 1 everywhere in it. Near
    /// an edge the block keeps the few rectangles that can touch it.
    pub(super) fn classify_blocks(
        &mut self,
        f: &Frame,
        frame_id: u64,
        bxs: std::ops::Range<usize>,
        bys: std::ops::Range<usize>,
    ) {
        let nu = self.corner_u.len();
        let nbx = nu - 1;
        for cy in bys.start..=bys.end {
            for cx in bxs.start..=bxs.end {
                let i = cy * nu + cx;
                if self.corner_frame[i] == frame_id {
                    continue;
                }
                self.corner_frame[i] = frame_id;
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
                // The rectangles that can overlap the box, in index order: those of the grid
                // cells it covers (every rectangle overlapping it overlaps one of them; the
                // cells' margin absorbs the rounding here), else all.
                let mut candidates = match &self.cell_masks {
                    // (A box with a NaN in it overlaps everything: all.)
                    Some(masks) if x0 <= x1 && y0 <= y1 => {
                        let (cx0, cy0) = grid_xy(f, x0, y0);
                        let (cx1, cy1) = grid_xy(f, x1, y1);
                        let mut m = 0u64;
                        for cy in cy0..=cy1 {
                            for cx in cx0..=cx1 {
                                m |= masks[cy * GRID + cx];
                            }
                        }
                        m
                    }
                    _ => u64::MAX,
                };
                while candidates != 0 {
                    let k = candidates.trailing_zeros() as usize;
                    candidates &= candidates - 1;
                    let Some(&[ax0, ax1, ay0, ay1]) = self.rect_bounds.get(k) else {
                        break;
                    };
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
}
