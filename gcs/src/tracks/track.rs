//! One time-ordered track of world positions in a [`Ring`], with block summaries that keep
//! its decimation for plots and the 3D view cheap when the ring is full.

use super::ring::Ring;

/// One point of a track. Time is kept in `f64` (vehicle seconds grow without bound); the
/// position in `f32`, enough for drawing (a tenth of a millimetre at a kilometre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    pub time_s: f64,
    pub pos_in_world_m: [f32; 3],
}

/// A time-ordered track of positions.
#[derive(Debug, Clone)]
pub struct Track {
    points: Ring<TrackPoint>,
    /// Summaries of aligned blocks of [`BLOCK`] consecutive points, so a plot column that spans
    /// many points reads a few summaries instead (the cost of a frame follows the plot's width,
    /// not the 30 minutes held).
    blocks: Ring<BlockSummary>,
    /// Points pushed since the track was last cleared: the global index of the next point.
    pushed: u64,
}

/// Points per block summary.
pub const BLOCK: usize = 16;

/// First, minimum, maximum and last `[t, v]` of each coordinate over one block.
#[derive(Debug, Clone, Copy, PartialEq)]
struct BlockSummary {
    last_t: f64,
    axes: [Bucket; 3],
}

impl Track {
    pub fn new(capacity: usize) -> Self {
        Self {
            points: Ring::with_capacity(capacity),
            blocks: Ring::with_capacity(capacity / BLOCK + 2),
            pushed: 0,
        }
    }

    pub fn points(&self) -> &Ring<TrackPoint> {
        &self.points
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn last(&self) -> Option<&TrackPoint> {
        self.points.last()
    }

    /// Appends a point. A point older than the last one (a vehicle restart, a reordered
    /// sample) starts the track afresh: the decimation relies on time order.
    pub fn push(&mut self, time_s: f64, pos_in_world_m: [f64; 3]) {
        if !time_s.is_finite() || pos_in_world_m.iter().any(|v| !v.is_finite()) {
            return;
        }
        if let Some(last) = self.points.last()
            && time_s < last.time_s
        {
            self.clear();
        }
        let p = TrackPoint { time_s, pos_in_world_m: pos_in_world_m.map(|v| v as f32) };
        self.points.push(p);
        let v = |k: usize| f64::from(p.pos_in_world_m[k]);
        if self.pushed.is_multiple_of(BLOCK as u64) {
            let axes = std::array::from_fn(|k| Bucket::new(time_s, v(k)));
            self.blocks.push(BlockSummary { last_t: time_s, axes });
        } else if let Some(b) = self.blocks.last_mut() {
            b.last_t = time_s;
            for (k, bk) in b.axes.iter_mut().enumerate() {
                bk.add(time_s, v(k));
            }
        }
        self.pushed += 1;
    }

    pub fn clear(&mut self) {
        self.points.clear();
        self.blocks.clear();
        self.pushed = 0;
    }

    /// The summary of the block starting at logical index `i`, if `i` starts a block whose
    /// points are all still held.
    fn block_at(&self, i: usize) -> Option<&BlockSummary> {
        let global = self.pushed - self.points.len() as u64 + i as u64;
        if !global.is_multiple_of(BLOCK as u64) {
            return None;
        }
        let k = global / BLOCK as u64;
        let newest = (self.pushed - 1) / BLOCK as u64;
        let back = usize::try_from(newest - k).ok()?;
        let idx = self.blocks.len().checked_sub(1 + back)?;
        self.blocks.get(idx)
    }

    /// The index range of the points with `t0 <= time_s <= t1`.
    pub fn range(&self, t0: f64, t1: f64) -> std::ops::Range<usize> {
        let a = self.points.partition_point(|p| p.time_s < t0);
        let b = self.points.partition_point(|p| p.time_s <= t1);
        a..b.max(a)
    }

    /// One coordinate (`axis` 0 = x, 1 = y, 2 = z) over `[t0, t1]` for a plot `columns` wide:
    /// each column keeps its first, minimum, maximum and last sample in time order, so peaks and
    /// jumps survive (a GPS jump of Fig. 2 stays visible) while the output stays under
    /// `4 * columns` points whatever the buffer holds. Appends `[t, value]` pairs to `out`.
    pub fn decimate_axis(
        &self,
        axis: usize,
        t0: f64,
        t1: f64,
        columns: usize,
        out: &mut Vec<[f64; 2]>,
    ) {
        self.decimate_axes([axis], t0, t1, columns, [out]);
    }

    /// [`Track::decimate_axis`] for several coordinates in one pass over the points (the two
    /// plots of Fig. 5 read x and y of the same samples).
    pub fn decimate_axes<const N: usize>(
        &self,
        axes: [usize; N],
        t0: f64,
        t1: f64,
        columns: usize,
        mut outs: [&mut Vec<[f64; 2]>; N],
    ) {
        let axes = axes.map(|a| a.min(2));
        let range = self.range(t0, t1);
        let n = range.len();
        let (Some(first), Some(last)) = (
            self.points.get(range.start),
            range.end.checked_sub(1).and_then(|i| self.points.get(i)),
        ) else {
            return;
        };
        let columns = columns.max(1);
        let (a, b) = self.points.as_slices();
        let (start, end) = (range.start, range.end);
        // Walk the two slices of the ring directly: indexing through `get` costs a modulo.
        let parts = [
            &a[start.min(a.len())..end.min(a.len())],
            &b[start.saturating_sub(a.len())..end.saturating_sub(a.len())],
        ];
        if n <= 4 * columns {
            for p in parts.into_iter().flatten() {
                for (k, out) in outs.iter_mut().enumerate() {
                    out.push([p.time_s, f64::from(p.pos_in_world_m[axes[k]])]);
                }
            }
            return;
        }
        // Columns span the data actually in the window, so an open window (t0 = -inf) works.
        let (lo, hi) = (t0.max(first.time_s), t1.min(last.time_s));
        let width = (hi - lo).max(f64::EPSILON) / columns as f64;
        // The hot loop compares with the next column edge instead of dividing per point, and
        // takes a whole block's summary when the block fits in the current column.
        let mut edge = f64::NEG_INFINITY;
        let mut buckets = [Bucket::new(0.0, 0.0); N];
        let mut open = false;
        let mut i = start;
        while i < end {
            let Some(p) = self.points.get(i) else { break };
            let t = p.time_s;
            if t >= edge {
                if open {
                    for (bk, out) in buckets.iter().zip(outs.iter_mut()) {
                        bk.flush(out);
                    }
                }
                let col = ((t - lo) / width).floor();
                edge = lo + (col + 1.0) * width;
                open = false;
            }
            if i + BLOCK <= end
                && let Some(b) = self.block_at(i)
                && b.last_t < edge
            {
                for (k, bk) in buckets.iter_mut().enumerate() {
                    let s = &b.axes[axes[k]];
                    if open { bk.merge(s) } else { *bk = *s }
                }
                open = true;
                i += BLOCK;
                continue;
            }
            for (k, bk) in buckets.iter_mut().enumerate() {
                let v = f64::from(p.pos_in_world_m[axes[k]]);
                if open { bk.add(t, v) } else { *bk = Bucket::new(t, v) }
            }
            open = true;
            i += 1;
        }
        if open {
            for (bk, out) in buckets.iter().zip(outs.iter_mut()) {
                bk.flush(out);
            }
        }
    }

    /// The track over `[t0, t1]` as at most about `max_points` positions for a 3D line strip:
    /// an even stride through the points, always ending on the newest one so the line reaches
    /// the vehicle.
    pub fn decimate_path(&self, t0: f64, t1: f64, max_points: usize, out: &mut Vec<[f32; 3]>) {
        let range = self.range(t0, t1);
        let n = range.len();
        if n == 0 {
            return;
        }
        let stride = n.div_ceil(max_points.max(2) - 1).max(1);
        let mut i = range.start;
        while i < range.end {
            if let Some(p) = self.points.get(i) {
                out.push(p.pos_in_world_m);
            }
            i += stride;
        }
        if !(range.end - 1 - range.start).is_multiple_of(stride)
            && let Some(p) = self.points.get(range.end - 1)
        {
            out.push(p.pos_in_world_m);
        }
    }
}

/// Samples of one plot column.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Bucket {
    first: [f64; 2],
    min: [f64; 2],
    max: [f64; 2],
    last: [f64; 2],
}

impl Bucket {
    fn new(t: f64, v: f64) -> Self {
        Self { first: [t, v], min: [t, v], max: [t, v], last: [t, v] }
    }

    fn add(&mut self, t: f64, v: f64) {
        if v < self.min[1] {
            self.min = [t, v];
        }
        if v > self.max[1] {
            self.max = [t, v];
        }
        self.last = [t, v];
    }

    /// Takes in a later run of samples.
    fn merge(&mut self, later: &Bucket) {
        if later.min[1] < self.min[1] {
            self.min = later.min;
        }
        if later.max[1] > self.max[1] {
            self.max = later.max;
        }
        self.last = later.last;
    }

    /// Emits the distinct samples in time order.
    fn flush(&self, out: &mut Vec<[f64; 2]>) {
        let mut pts = [self.first, self.min, self.max, self.last];
        pts.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let mut prev_t = f64::NAN;
        for p in pts {
            // Same time means the same sample (a bucket's min can be its first, etc.).
            if p[0].total_cmp(&prev_t).is_ne() {
                out.push(p);
                prev_t = p[0];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracks::TRACK_CAPACITY;

    fn line_track(n: usize) -> Track {
        let mut t = Track::new(n);
        for i in 0..n {
            let ts = i as f64 * 0.02;
            t.push(ts, [ts.sin(), ts.cos(), 1.0]);
        }
        t
    }

    #[test]
    fn axis_decimation_is_bounded_ordered_and_keeps_extremes() {
        let mut t = Track::new(TRACK_CAPACITY);
        for i in 0..TRACK_CAPACITY {
            let ts = i as f64 * 0.02;
            // A single spike that a plain stride would most likely miss.
            let x = if i == 45_001 { 50.0 } else { 0.0 };
            t.push(ts, [x, 0.0, 0.0]);
        }
        let mut out = Vec::new();
        t.decimate_axis(0, 0.0, 1800.0, 800, &mut out);
        assert!(out.len() <= 4 * 800 + 4, "{}", out.len());
        assert!(out.windows(2).all(|w| w[0][0] <= w[1][0]));
        assert!(out.iter().any(|p| (p[1] - 50.0).abs() < 1e-9));
    }

    /// The decimation without block summaries, for comparison.
    fn naive(t: &Track, axis: usize, lo: f64, hi: f64, columns: usize) -> Vec<[f64; 2]> {
        let width = (hi - lo) / columns as f64;
        let mut out = Vec::new();
        let mut cur: Option<(i64, Bucket)> = None;
        for p in t.points().iter() {
            let c = ((p.time_s - lo) / width).floor() as i64;
            let v = f64::from(p.pos_in_world_m[axis]);
            match &mut cur {
                Some((col, bk)) if *col == c => bk.add(p.time_s, v),
                _ => {
                    if let Some((_, bk)) = cur.take() {
                        bk.flush(&mut out);
                    }
                    cur = Some((c, Bucket::new(p.time_s, v)));
                }
            }
        }
        if let Some((_, bk)) = cur {
            bk.flush(&mut out);
        }
        out
    }

    #[test]
    fn block_summaries_give_the_same_plot_as_every_point() {
        // A wrapped ring (capacity not a multiple of the block) with an irregular signal.
        let mut t = Track::new(10_007);
        for i in 0..23_456u64 {
            let ts = i as f64 * 0.02;
            let x = ((i * 7919) % 1000) as f64 / 100.0 + (ts * 0.3).sin();
            t.push(ts, [x, -x, 0.0]);
        }
        let first = t.points().get(0).map(|p| p.time_s).unwrap();
        let last = t.last().map(|p| p.time_s).unwrap();
        let mut fast = Vec::new();
        t.decimate_axis(0, f64::NEG_INFINITY, f64::INFINITY, 300, &mut fast);
        let slow = naive(&t, 0, first, last, 300);
        assert_eq!(fast.len(), slow.len());
        for (a, b) in fast.iter().zip(&slow) {
            assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-6, "{a:?} {b:?}");
        }
    }

    #[test]
    fn open_window_still_uses_every_column() {
        let t = line_track(50_000);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        t.decimate_axes([0, 1], f64::NEG_INFINITY, f64::INFINITY, 500, [&mut x, &mut y]);
        assert!(x.len() > 1000 && x.len() <= 2000, "{}", x.len());
        assert!(y.len() > 1000 && y.len() <= 2000, "{}", y.len());
        assert!(x.windows(2).all(|w| w[0][0] <= w[1][0]));
    }

    #[test]
    fn axis_decimation_passes_small_ranges_through() {
        let t = line_track(100);
        let mut out = Vec::new();
        t.decimate_axis(1, 0.5, 1.0, 100, &mut out);
        assert_eq!(out.len(), 26);
        assert!((out[0][0] - 0.5).abs() < 1e-9);
    }

    #[test]
    fn path_decimation_is_bounded_and_ends_at_newest() {
        let t = line_track(10_000);
        let mut out = Vec::new();
        t.decimate_path(f64::NEG_INFINITY, f64::INFINITY, 500, &mut out);
        assert!(out.len() <= 501, "{}", out.len());
        let last = t.last().map(|p| p.pos_in_world_m);
        assert_eq!(out.last().copied(), last);
    }

    #[test]
    fn older_point_restarts_track() {
        let mut t = Track::new(10);
        t.push(5.0, [0.0; 3]);
        t.push(6.0, [0.0; 3]);
        t.push(1.0, [0.0; 3]);
        assert_eq!(t.len(), 1);
        t.push(f64::NAN, [0.0; 3]);
        assert_eq!(t.len(), 1);
    }
}
