//! The grey levels of a frame's pixels before exposure and noise, per block as `blocks`
//! classified it: flat fills, the ground texture at interpolated ground points, and near edges
//! the analytic area coverage of the board, its rectangles and the clutter over each pixel's
//! footprint (anti-aliasing plus the optical blur). Methods of the renderer of `render`.
//!
//! Frames: image pixels (u right, v down); the board plane in platform x/y; the ground in world
//! x/y (ENU).

use super::blocks::{Frame, grid_cell};
use super::render::{
    BLOCK, BOARD_ALL, BOARD_NONE, Block, FLAT_DARK, FLAT_WHITE, GROUND, MIXED, Renderer,
};
use super::texture::{TEX_SIZE, texel_index, texture_at};

impl Renderer {
    /// The grey levels (before exposure and noise) of the pixels of block row `by` in blocks
    /// `bx0..bx1`, into `vals`: the block row's image rows one after the other, `stride`
    /// values each (indexed by column). Block by block, all its rows at once: what a block
    /// needs (its kind, corners, footprint) is fetched once, and the frame's constants are
    /// set up once per call rather than once per image row.
    pub(super) fn shade_blocks(
        &self,
        f: &Frame,
        by: usize,
        bx0: usize,
        bx1: usize,
        vals: &mut [f32],
        stride: usize,
    ) {
        let nu = self.corner_u.len();
        let nbx = nu - 1;
        let (v0, v1) = (self.corner_v[by], self.corner_v[by + 1]);
        let board_grey = self.look.board_grey as f32;
        let white = (self.look.white_grey - self.look.board_grey) as f32;
        for bx in bx0..bx1 {
            let (u0, u1) = (self.corner_u[bx], self.corner_u[bx + 1]);
            let block = &self.blocks[by * nbx + bx];
            let rows = vals[..(v1 - v0) * stride].chunks_exact_mut(stride);
            match block.kind {
                FLAT_DARK => rows.for_each(|row| row[u0..u1].fill(board_grey)),
                FLAT_WHITE => rows.for_each(|row| row[u0..u1].fill(board_grey + white)),
                GROUND => {
                    // The ground points of each row, interpolated between the block's corners
                    // (the mapping is nearly affine over a block).
                    let g = &self.corner_ground;
                    let (a, b) = (g[by * nu + bx], g[by * nu + bx + 1]);
                    let (c, d) = (g[(by + 1) * nu + bx], g[(by + 1) * nu + bx + 1]);
                    let n = (u1 - u0) as f32;
                    let tex = &self.texture[..TEX_SIZE * TEX_SIZE];
                    for (v, row) in (v0..v1).zip(rows) {
                        let t = (v - v0) as f32 / (v1 - v0) as f32;
                        let lx = a[0] + (c[0] - a[0]) * t;
                        let ly = a[1] + (c[1] - a[1]) * t;
                        let sx = (b[0] + (d[0] - b[0]) * t - lx) / n;
                        let sy = (b[1] + (d[1] - b[1]) * t - ly) / n;
                        // Texel indices for a whole block first (a fixed-length loop that
                        // vectorises), then the lookups.
                        let mut idx = [0u32; BLOCK];
                        for (k, i) in idx.iter_mut().enumerate() {
                            let s = k as f32;
                            *i = texel_index(lx + s * sx, ly + s * sy);
                        }
                        for (out, &i) in row[u0..u1].iter_mut().zip(&idx) {
                            *out = f32::from(tex[i as usize & (TEX_SIZE * TEX_SIZE - 1)]);
                        }
                    }
                }
                MIXED => {
                    for (v, row) in (v0..v1).zip(rows) {
                        let span = &mut row[u0..u1];
                        if block.nrects != u8::MAX
                            && let Ok(run) = <&mut [f32; BLOCK]>::try_from(&mut *span)
                        {
                            self.shade_edge_run(f, block, u0, v, board_grey, white, run);
                        } else {
                            for (k, out) in span.iter_mut().enumerate() {
                                *out =
                                    self.shade_edge_pixel(f, block, u0 + k, v, board_grey, white);
                            }
                        }
                    }
                }
                _ => {
                    for (v, row) in (v0..v1).zip(rows) {
                        for (k, out) in row[u0..u1].iter_mut().enumerate() {
                            *out = self.shade_pixel(f, u0 + k, v, board_grey, white);
                        }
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
    #[expect(
        clippy::too_many_arguments,
        reason = "the hot loop's inputs passed flat, so each stage vectorises"
    )]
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
}

/// Coverage of a 1-D box of footprint `1 / inv_width` whose centre is `inside` metres inside an
/// edge.
#[inline]
fn ramp(inside: f32, inv_width: f32) -> f32 {
    (inside * inv_width + 0.5).clamp(0.0, 1.0)
}
