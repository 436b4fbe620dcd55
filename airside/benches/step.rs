//! The vehicle step without the camera: world physics, GPS and compass, estimator and
//! controller, at 1 kHz. `flight_60s` is the figure the real-time factor is computed from.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use airside::config::AirsideConfig;
use airside::runtime::Vehicle;
use criterion::{Criterion, criterion_group, criterion_main};

fn windy() -> AirsideConfig {
    AirsideConfig::from_overlay_str(Some((
        "bench",
        "[sim]\ncamera_in_loop = false\n[wind]\nmean_mps = [3.0, 0.0, 0.0]\ngust_sigma_mps = 1.0\ngust_sigma_vertical_mps = 0.3\n",
    )))
    .expect("bench config")
}

fn bench_step(c: &mut Criterion) {
    let cfg = windy();
    let mut v = Vehicle::new(&cfg, 7);
    c.bench_function("vehicle_step_1ms", |b| b.iter(|| v.step()));
    let mut g = c.benchmark_group("flight");
    g.sample_size(10);
    g.bench_function("flight_60s_no_camera", |b| {
        b.iter(|| {
            let mut v = Vehicle::new(&cfg, 7);
            v.run_for(60.0);
            v.truth().heli.pos_in_world_m
        })
    });
    g.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
