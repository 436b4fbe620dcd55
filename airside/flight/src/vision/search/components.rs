//! Connected components of the bright pixels of an image window: each row's runs at or above a
//! threshold (a bit mask read off by its transitions), joined across rows by union-find, with
//! per-component statistics and, for the components that can be rectangles, their boundary
//! points (the run ends). The search labels the 2 x 2 averaged image with it, then each
//! candidate's window at full resolution.
//!
//! Frames: image pixels (x = u right, y = v down, integer pixel positions) of the image given,
//! whatever its resolution.

use nalgebra::Point2;

use crate::vision::refine::Img;

#[derive(Debug, Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    /// One past the last bright pixel.
    x1: u32,
}

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Comp {
    pub(super) area: u64,
    /// Sums over the pixels of 2 x and of y (integers: exact and cheap).
    sx2: u64,
    sy: u64,
    pub(super) x0: u32,
    pub(super) y0: u32,
    pub(super) x1: u32,
    pub(super) y1: u32,
    /// Runs filed so far (while gathering boundary points).
    first_run: u32,
    runs: u32,
    /// Whether it can be a rectangle of the pattern (size, not touching the image border).
    candidate: bool,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[parent[i as usize] as usize];
        parent[i as usize] = p;
        i = p;
    }
    i
}

/// Appends the runs of pixels at or above `t` of image row `y` to `runs`. The row is compared
/// into `bright` (0 or 1 per pixel, a loop the compiler vectorises) and packed into a bit mask
/// eight pixels per multiply; the runs are then read off the mask's bit transitions, so the cost
/// is per run rather than per pixel. `bright` is zero past the row, a multiple of 64 long.
fn row_runs(row: &[u8], y: u32, t: u8, bright: &mut [u8], runs: &mut Vec<Run>) {
    for (b, &p) in bright.iter_mut().zip(row) {
        *b = u8::from(p >= t);
    }
    let w = row.len() as u32;
    let mut open: Option<u32> = None;
    for (k, block) in bright.chunks_exact(64).enumerate() {
        let mut m = 0u64;
        for (j, bytes) in block.chunks_exact(8).enumerate() {
            let mut b = [0u8; 8];
            b.copy_from_slice(bytes);
            // Byte i's low bit lands on bit 56 + i (no two partial products meet below bit 56).
            let packed = u64::from_le_bytes(b).wrapping_mul(0x0102_0408_1020_4080) >> 56;
            m |= packed << (8 * j);
        }
        let base = 64 * k as u32;
        let mut at = 0u32;
        while at < 64 {
            let rest = m >> at;
            match open {
                None => {
                    if rest == 0 {
                        break;
                    }
                    at += rest.trailing_zeros();
                    open = Some(base + at);
                }
                Some(x0) => {
                    at += (!rest).trailing_zeros().min(64 - at);
                    if at < 64 {
                        runs.push(Run { y, x0, x1: (base + at).min(w) });
                        open = None;
                    }
                }
            }
        }
    }
    if let Some(x0) = open {
        runs.push(Run { y, x0, x1: w });
    }
}

/// Connected components of the bright pixels of a window of an image, with the boundary points
/// (run ends) of those that can be rectangles. Working memory reused frame to frame.
#[derive(Debug, Default)]
pub(super) struct Labels {
    runs: Vec<Run>,
    /// One row's pixels compared with the threshold (0 or 1), padded to a multiple of 64.
    bright: Vec<u8>,
    parent: Vec<u32>,
    row_start: Vec<usize>,
    pub(super) comps: Vec<Comp>,
    /// Per run, its component; per component, where its boundary points start.
    comp_of: Vec<u32>,
    first_point: Vec<u32>,
    points: Vec<Point2<f64>>,
}

impl Labels {
    /// Labels the pixels at or above `t` in the window `[x0, x1) x [y0, y1)` of `img` (image
    /// coordinates throughout). A component is a candidate when it has at least `min_area`
    /// pixels, spans at least `min_extent` + 1 pixels each way, is at most a third of the image
    /// and does not touch the window's border.
    pub(super) fn label(
        &mut self,
        img: &Img<'_>,
        win: [usize; 4],
        t: u8,
        min_area: u64,
        min_extent: u32,
    ) {
        let [x0, y0, x1, y1] = win;
        let w = img.width;
        self.runs.clear();
        self.row_start.clear();
        self.bright.clear();
        self.bright.resize((x1 - x0).div_ceil(64) * 64, 0);
        for y in y0..y1 {
            self.row_start.push(self.runs.len());
            let start = self.runs.len();
            row_runs(
                &img.data[y * w + x0..y * w + x1],
                y as u32,
                t,
                &mut self.bright,
                &mut self.runs,
            );
            for r in &mut self.runs[start..] {
                r.x0 += x0 as u32;
                r.x1 += x0 as u32;
            }
        }
        self.row_start.push(self.runs.len());
        let n = self.runs.len();
        self.parent.clear();
        self.parent.extend(0..n as u32);
        for k in 1..y1 - y0 {
            let (mut i, i_end) = (self.row_start[k], self.row_start[k + 1]);
            let (mut j, j_end) = (self.row_start[k - 1], self.row_start[k]);
            while i < i_end && j < j_end {
                let (a, b) = (self.runs[i], self.runs[j]);
                if a.x0 < b.x1 && b.x0 < a.x1 {
                    let ra = find(&mut self.parent, i as u32);
                    let rb = find(&mut self.parent, j as u32);
                    if ra != rb {
                        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
                        self.parent[hi as usize] = lo;
                    }
                }
                if a.x1 < b.x1 {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        // Statistics per component in one pass. A set's root is its smallest run and path
        // halving only moves parents further back, so every run's parent comes before it and
        // is labelled already: one forward pass labels all, without finding roots.
        self.comps.clear();
        self.comp_of.clear();
        self.comp_of.resize(n, 0);
        for i in 0..n {
            let p = self.parent[i] as usize;
            let ci = if p == i {
                self.comps.push(Comp { x0: u32::MAX, y0: u32::MAX, ..Comp::default() });
                self.comps.len() - 1
            } else {
                self.comp_of[p] as usize
            };
            self.comp_of[i] = ci as u32;
            let r = self.runs[i];
            let c = &mut self.comps[ci];
            let len = u64::from(r.x1 - r.x0);
            c.area += len;
            c.sx2 += u64::from(r.x0 + r.x1 - 1) * len;
            c.sy += u64::from(r.y) * len;
            c.x0 = c.x0.min(r.x0);
            c.x1 = c.x1.max(r.x1 - 1);
            c.y0 = c.y0.min(r.y);
            c.y1 = c.y1.max(r.y);
            c.runs += 1;
        }
        let max_area = (img.width * img.height / 3) as u64;
        // Boundary points (run ends) of the candidates, grouped by component.
        self.first_point.clear();
        let mut total = 0u32;
        for c in &mut self.comps {
            c.candidate = c.area >= min_area
                && c.area <= max_area
                && c.x0 as usize > x0
                && c.y0 as usize > y0
                && (c.x1 as usize) < x1 - 1
                && (c.y1 as usize) < y1 - 1
                && c.x1 - c.x0 >= min_extent
                && c.y1 - c.y0 >= min_extent;
            self.first_point.push(total);
            if c.candidate {
                total += 2 * c.runs;
            }
            c.first_run = 0;
        }
        self.points.clear();
        self.points.resize(total as usize, Point2::origin());
        for i in 0..n {
            let ci = self.comp_of[i] as usize;
            let c = &mut self.comps[ci];
            if !c.candidate {
                continue;
            }
            let r = self.runs[i];
            let at = (self.first_point[ci] + 2 * c.first_run) as usize;
            self.points[at] = Point2::new(f64::from(r.x0), f64::from(r.y));
            self.points[at + 1] = Point2::new(f64::from(r.x1 - 1), f64::from(r.y));
            c.first_run += 1;
        }
    }

    /// The candidates' statistics, boundary points and centroids.
    pub(super) fn candidates(&self) -> impl Iterator<Item = (&Comp, &[Point2<f64>], Point2<f64>)> {
        self.comps.iter().enumerate().filter(|(_, c)| c.candidate).map(|(ci, c)| {
            let start = self.first_point[ci] as usize;
            let centroid =
                Point2::new(0.5 * c.sx2 as f64 / c.area as f64, c.sy as f64 / c.area as f64);
            (c, &self.points[start..start + 2 * c.runs as usize], centroid)
        })
    }
}
