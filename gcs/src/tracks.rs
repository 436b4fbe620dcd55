//! Position tracks kept by the station: fixed-capacity ring buffers of timestamped points, and
//! the decimation that keeps drawing and plotting cheap when the buffers are full.
//!
//! Frames: every point is a position in the world frame (ENU: x east, y north, z up; metres),
//! stamped with vehicle time in seconds. Vision poses arrive as the camera in the platform frame
//! and are turned into the world frame by [`vision_in_world`] before they are stored, as the
//! paper's Fig. 5 does to compare them with GPS.
//!
//! Sizes: 30 minutes at 50 Hz is 90 000 points per track. A point is 16 bytes (`f32` position,
//! `f64` time would be 32 with padding), so four full tracks take under 6 MB.

use protocol::{Telemetry, VisionSample};

/// Thirty minutes of 50 Hz samples.
pub const TRACK_CAPACITY: usize = 30 * 60 * 50;

/// One point of a track. Time is kept in `f64` (vehicle seconds grow without bound); the
/// position in `f32`, enough for drawing (a tenth of a millimetre at a kilometre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    pub time_s: f64,
    pub pos_in_world_m: [f32; 3],
}

/// A ring buffer of at most `capacity` items; pushing into a full buffer drops the oldest.
#[derive(Debug, Clone)]
pub struct Ring<T> {
    items: Vec<T>,
    /// Index of the oldest item once the buffer has wrapped.
    head: usize,
    capacity: usize,
}

impl<T: Copy> Ring<T> {
    pub fn with_capacity(capacity: usize) -> Self {
        Self { items: Vec::with_capacity(capacity.max(1)), head: 0, capacity: capacity.max(1) }
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn push(&mut self, item: T) {
        if self.items.len() < self.capacity {
            self.items.push(item);
        } else {
            self.items[self.head] = item;
            self.head = (self.head + 1) % self.capacity;
        }
    }

    pub fn clear(&mut self) {
        self.items.clear();
        self.head = 0;
    }

    /// The `i`-th item, oldest first.
    pub fn get(&self, i: usize) -> Option<&T> {
        if i >= self.items.len() {
            return None;
        }
        let j = (self.head + i) % self.items.len();
        self.items.get(j)
    }

    pub fn last(&self) -> Option<&T> {
        self.items.len().checked_sub(1).and_then(|i| self.get(i))
    }

    pub fn last_mut(&mut self) -> Option<&mut T> {
        let n = self.items.len();
        if n == 0 {
            return None;
        }
        let j = (self.head + n - 1) % n;
        self.items.get_mut(j)
    }

    /// The items as two slices, oldest first (the second is empty until the buffer wraps).
    pub fn as_slices(&self) -> (&[T], &[T]) {
        let (newer, older) = self.items.split_at(self.head);
        (older, newer)
    }

    /// Oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &T> + '_ {
        let (a, b) = self.as_slices();
        a.iter().chain(b.iter())
    }

    /// The index (oldest first) of the first item for which `pred` is false, the items being
    /// partitioned (all `true` before all `false`), as [`slice::partition_point`].
    pub fn partition_point(&self, mut pred: impl FnMut(&T) -> bool) -> usize {
        let (a, b) = self.as_slices();
        let in_a = a.partition_point(&mut pred);
        if in_a < a.len() { in_a } else { a.len() + b.partition_point(pred) }
    }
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

/// The tracks of Fig. 5 plus the estimate the controllers fly on, and the truth in simulation.
#[derive(Debug, Clone)]
pub struct Tracks {
    pub gps: Track,
    /// The camera position from vision, in the world frame.
    pub vision: Track,
    pub estimate: Track,
    pub reference: Track,
    pub truth: Track,
}

/// Which track, for plots and the 3D view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackKind {
    Gps,
    Vision,
    Estimate,
    Reference,
    Truth,
}

impl TrackKind {
    pub const ALL: [TrackKind; 5] = [
        TrackKind::Gps,
        TrackKind::Vision,
        TrackKind::Estimate,
        TrackKind::Reference,
        TrackKind::Truth,
    ];

    pub fn label(self) -> &'static str {
        match self {
            TrackKind::Gps => "GPS",
            TrackKind::Vision => "vision",
            TrackKind::Estimate => "estimate",
            TrackKind::Reference => "reference",
            TrackKind::Truth => "truth",
        }
    }

    /// RGBA colour used for this track everywhere (plots, 3D view), linear 0..1.
    pub fn rgba(self) -> [f32; 4] {
        match self {
            TrackKind::Gps => [0.95, 0.55, 0.10, 1.0],
            TrackKind::Vision => [0.20, 0.80, 0.30, 1.0],
            TrackKind::Estimate => [0.25, 0.55, 1.00, 1.0],
            TrackKind::Reference => [0.90, 0.20, 0.25, 1.0],
            TrackKind::Truth => [0.75, 0.75, 0.75, 0.8],
        }
    }
}

impl Default for Tracks {
    fn default() -> Self {
        Self::with_capacity(TRACK_CAPACITY)
    }
}

impl Tracks {
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            gps: Track::new(capacity),
            vision: Track::new(capacity),
            estimate: Track::new(capacity),
            reference: Track::new(capacity),
            truth: Track::new(capacity),
        }
    }

    pub fn get(&self, kind: TrackKind) -> &Track {
        match kind {
            TrackKind::Gps => &self.gps,
            TrackKind::Vision => &self.vision,
            TrackKind::Estimate => &self.estimate,
            TrackKind::Reference => &self.reference,
            TrackKind::Truth => &self.truth,
        }
    }

    /// Records one telemetry sample: the estimate, reference and truth at the sample's time, and
    /// every GPS fix and vision pose it carries at their own validity times.
    pub fn ingest(&mut self, t: &Telemetry) {
        self.estimate.push(t.time_s, t.state.pos_in_world_m);
        self.reference.push(t.time_s, t.reference.pos_in_world_m);
        if let Some(truth) = &t.truth {
            self.truth.push(t.time_s, truth.pos_in_world_m);
        }
        for g in &t.gps {
            self.gps.push(g.valid_at_s, g.pos_in_world_m);
        }
        for v in &t.vision {
            let p =
                vision_in_world(v, t.state.platform_pos_in_world_m, t.state.platform_heading_rad);
            self.vision.push(v.valid_at_s, p);
        }
    }

    /// The newest time of any track.
    pub fn latest_time_s(&self) -> Option<f64> {
        TrackKind::ALL.iter().filter_map(|k| self.get(*k).last().map(|p| p.time_s)).reduce(f64::max)
    }

    pub fn total_points(&self) -> usize {
        TrackKind::ALL.iter().map(|k| self.get(*k).len()).sum()
    }
}

/// The camera position of a vision pose in the world frame, through the platform pose the
/// estimator holds: `world_from_platform = translate(platform_pos) * rot_z(heading)`.
pub fn vision_in_world(
    v: &VisionSample,
    platform_pos_in_world_m: [f64; 3],
    heading_rad: f64,
) -> [f64; 3] {
    let (s, c) = heading_rad.sin_cos();
    let p = v.camera_in_platform_m;
    [
        platform_pos_in_world_m[0] + c * p[0] - s * p[1],
        platform_pos_in_world_m[1] + s * p[0] + c * p[1],
        platform_pos_in_world_m[2] + p[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_wraps_and_keeps_order() {
        let mut r = Ring::with_capacity(3);
        for i in 0..5 {
            r.push(i);
        }
        assert_eq!(r.len(), 3);
        assert_eq!(r.iter().copied().collect::<Vec<_>>(), vec![2, 3, 4]);
        assert_eq!(r.get(0), Some(&2));
        assert_eq!(r.last(), Some(&4));
        assert_eq!(r.partition_point(|&x| x < 4), 2);
        assert_eq!(r.partition_point(|&x| x < 3), 1);
        assert_eq!(r.partition_point(|&x| x < 9), 3);
    }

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

    #[test]
    fn vision_goes_through_platform_heading() {
        let v = VisionSample {
            valid_at_s: 0.0,
            camera_in_platform_m: [1.0, 0.0, 3.0],
            platform_from_camera_wxyz: [1.0, 0.0, 0.0, 0.0],
            pos_std_m: [0.0; 3],
            corners: 0,
            reprojection_rms_px: 0.0,
        };
        let p = vision_in_world(&v, [10.0, 5.0, 0.5], std::f64::consts::FRAC_PI_2);
        assert!(
            (p[0] - 10.0).abs() < 1e-9 && (p[1] - 6.0).abs() < 1e-9 && (p[2] - 3.5).abs() < 1e-9
        );
    }
}
