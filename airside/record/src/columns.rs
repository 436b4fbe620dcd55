//! The telemetry a recorder keeps until it sends it: each telemetry entity's samples (poses,
//! landing step, innovations, gating) as columns, one `send_columns` chunk per entity instead of
//! a `log` call per sample. Frames: as the crate's (world ENU, poses `world_from_body` and
//! `world_from_platform`).

use re_sdk::RecordingStream;
use re_sdk::log::TimeColumn;
use re_sdk_types::archetypes::{Scalars, Transform3D};
use re_sdk_types::datatypes::Quaternion;

use crate::paths;
use crate::stream::{SIM_TIME, WALL_TIME, ok};

/// What one telemetry entity holds per sample.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Kind {
    /// A Transform3D: translation and rotation quaternion (x, y, z, w).
    Pose,
    /// Scalars, this many per sample.
    Scalars(usize),
}

/// The samples of one telemetry entity not sent yet: its times and values, sent as one chunk
/// (`send_columns`) instead of a `log` call each.
#[derive(Debug)]
pub(crate) struct Series {
    path: &'static str,
    kind: Kind,
    sim_s: Vec<f64>,
    /// The wall time of every sample, or of none.
    wall_s: Vec<f64>,
    values: Vec<f64>,
}

impl Series {
    pub(crate) fn new(path: &'static str, kind: Kind) -> Self {
        Self { path, kind, sim_s: Vec::new(), wall_s: Vec::new(), values: Vec::new() }
    }

    pub(crate) fn push(
        &mut self,
        rec: &RecordingStream,
        sim_s: f64,
        wall_s: Option<f64>,
        values: &[f64],
    ) {
        // One chunk has a wall time for every row or for none.
        if !self.sim_s.is_empty() && wall_s.is_some() != (self.wall_s.len() == self.sim_s.len()) {
            self.send(rec);
        }
        self.sim_s.push(sim_s);
        self.wall_s.extend(wall_s);
        self.values.extend_from_slice(values);
    }

    pub(crate) fn push_pose(
        &mut self,
        rec: &RecordingStream,
        sim_s: f64,
        wall_s: Option<f64>,
        (t, q): ([f32; 3], Quaternion),
    ) {
        let [x, y, z, w] = q.0;
        let v = [t[0], t[1], t[2], x, y, z, w].map(f64::from);
        self.push(rec, sim_s, wall_s, &v);
    }

    pub(crate) fn send(&mut self, rec: &RecordingStream) {
        let n = self.sim_s.len();
        if n == 0 {
            return;
        }
        let mut times = vec![TimeColumn::new_duration_secs(SIM_TIME, self.sim_s.drain(..))];
        if self.wall_s.len() == n {
            times
                .push(TimeColumn::new_timestamp_secs_since_epoch(WALL_TIME, self.wall_s.drain(..)));
        }
        self.wall_s.clear();
        let values = std::mem::take(&mut self.values);
        let r = match self.kind {
            Kind::Pose => {
                let t = values.chunks_exact(7).map(|v| [v[0] as f32, v[1] as f32, v[2] as f32]);
                let q = values.chunks_exact(7).map(|v| {
                    Quaternion::from_xyzw([v[3] as f32, v[4] as f32, v[5] as f32, v[6] as f32])
                });
                Transform3D::update_fields()
                    .with_many_translation(t)
                    .with_many_quaternion(q)
                    .columns_of_unit_batches()
                    .map_err(re_sdk::RecordingStreamError::from)
                    .and_then(|c| rec.send_columns(self.path, times, c))
            }
            Kind::Scalars(k) => Scalars::update_fields()
                .with_scalars(values)
                .columns(std::iter::repeat_n(k, n))
                .map_err(re_sdk::RecordingStreamError::from)
                .and_then(|c| rec.send_columns(self.path, times, c)),
        };
        ok(r);
    }
}

/// The telemetry entities, sent as columns.
#[derive(Debug)]
pub(crate) struct TelemetryColumns {
    pub(crate) heli: Series,
    pub(crate) platform: Series,
    pub(crate) true_heli: Series,
    pub(crate) true_platform: Series,
    pub(crate) landing: [Series; 4],
    /// The helicopter relative to the platform: (distance, height) and (horizontal, vertical)
    /// speed.
    pub(crate) relative: [Series; 2],
    pub(crate) innovation_gps: Series,
    pub(crate) innovation_vision: Series,
    pub(crate) gating: [Series; 3],
    /// Samples since the last send.
    pub(crate) pending: usize,
}

impl TelemetryColumns {
    pub(crate) fn new() -> Self {
        Self {
            heli: Series::new(paths::HELI, Kind::Pose),
            platform: Series::new(paths::PLATFORM, Kind::Pose),
            true_heli: Series::new(paths::TRUE_HELI, Kind::Pose),
            true_platform: Series::new(paths::TRUE_PLATFORM, Kind::Pose),
            landing: [paths::LANDING_RH, paths::LANDING_D, paths::LANDING_S, paths::LANDING_A]
                .map(|p| Series::new(p, Kind::Scalars(1))),
            relative: [paths::RELATIVE_POSITION, paths::RELATIVE_SPEED]
                .map(|p| Series::new(p, Kind::Scalars(2))),
            innovation_gps: Series::new(paths::INNOVATION_GPS, Kind::Scalars(3)),
            innovation_vision: Series::new(paths::INNOVATION_VISION, Kind::Scalars(3)),
            gating: [paths::GATING_GPS, paths::GATING_COMPASS, paths::GATING_VISION]
                .map(|p| Series::new(p, Kind::Scalars(3))),
            pending: 0,
        }
    }

    pub(crate) fn send(&mut self, rec: &RecordingStream) {
        self.pending = 0;
        for s in [
            &mut self.heli,
            &mut self.platform,
            &mut self.true_heli,
            &mut self.true_platform,
            &mut self.innovation_gps,
            &mut self.innovation_vision,
        ]
        .into_iter()
        .chain(&mut self.landing)
        .chain(&mut self.relative)
        .chain(&mut self.gating)
        {
            s.send(rec);
        }
    }
}
