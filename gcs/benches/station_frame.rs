//! The station's per-frame CPU work with full buffers: 30 minutes of 50 Hz telemetry in the
//! tracks (90 000 samples each), then per frame: ingest one new sample, decimate x and y of
//! every track for the two Fig. 5 plots (800 px wide, whole 30 minutes shown), and build the
//! 3D view's geometry (grid, platform, helicopter, ghosts, frustum, five decimated tracks).
//!
//! Run: `cargo bench -p gcs --bench station_frame`.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use gcs::channels::Inbound;
use gcs::panels::plots::series_xy;
use gcs::scene::SceneView;
use gcs::scene::geometry::Geometry;
use gcs::scene::pattern::Pattern;
use gcs::station::Station;
use gcs::tracks::TRACK_CAPACITY;

fn full_station() -> (Station, u64) {
    let mut st = Station::default();
    let n = TRACK_CAPACITY as u64;
    for seq in 0..n {
        st.ingest(
            Inbound::Telemetry(Arc::new(gcs::fixtures::telemetry(seq))),
            seq as f64 / 50.0,
            0,
        );
    }
    (st, n)
}

fn frame(c: &mut Criterion) {
    let (mut st, mut seq) = full_station();
    assert_eq!(st.tracks.estimate.len(), TRACK_CAPACITY);
    let mut view = SceneView::new(Ok(Pattern::fallback()));
    let mut geometry = Geometry::default();
    c.bench_function("station_frame_30min_full", |b| {
        b.iter(|| {
            st.ingest(
                Inbound::Telemetry(Arc::new(gcs::fixtures::telemetry(seq))),
                seq as f64 / 50.0,
                0,
            );
            seq += 1;
            let t1 = st.tracks.latest_time_s().unwrap_or(0.0);
            let [x, y] = series_xy(&st.tracks, f64::NEG_INFINITY, t1, 800, true);
            view.build(&st, &mut geometry);
            let plotted: usize = x.lines.iter().chain(&y.lines).map(|l| l.1.len()).sum();
            black_box((plotted, geometry.vertex_count()))
        })
    });
}

/// The two parts of a frame on their own, to see where the time goes.
fn parts(c: &mut Criterion) {
    let (st, _) = full_station();
    let t1 = st.tracks.latest_time_s().unwrap_or(0.0);
    c.bench_function("fig5_plots_decimation_30min", |b| {
        b.iter(|| black_box(series_xy(&st.tracks, f64::NEG_INFINITY, t1, 800, true)))
    });
    let mut view = SceneView::new(Ok(Pattern::fallback()));
    let mut geometry = Geometry::default();
    c.bench_function("scene_geometry_30min", |b| {
        b.iter(|| {
            view.build(&st, &mut geometry);
            black_box(geometry.vertex_count())
        })
    });
}

criterion_group!(benches, frame, parts);
criterion_main!(benches);
