//! EKF costs in release: one prediction (10 ms), one vision update (6-DOF, Joseph form), one GPS
//! update, and a late vision fix with rewind and replay over 50 ms; for the paper's 19 states
//! (`ekf_*`) and with the GPS-bias states, 22 (`ekf22_*`).

#![allow(clippy::expect_used)] // a benchmark's setup failing is a bug to see at once

use std::hint::black_box;

use airside::config::AirsideConfig;
use airside::fusion::Estimator;
use airside::fusion::ekf::{
    BIAS_N, Ekf, FilterState, PAPER_N, ProcessModel, StateCov, StateVec, idx, predict,
};
use airside::fusion::vision::{self, nominal_body_from_camera};
use airside::sensors::{CompassReading, GpsFix, Timestamped, VisionFix};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3};

fn state<const N: usize>() -> FilterState<N> {
    let mut x = StateVec::<N>::zeros();
    x[idx::POS + 2] = 2.0;
    x[idx::YAW] = 0.8;
    x[idx::PLAT_YAW] = 0.5;
    let mut p = StateCov::<N>::identity() * 0.01;
    p[(idx::POS, idx::PLAT)] = 0.005;
    p[(idx::PLAT, idx::POS)] = 0.005;
    FilterState::new(0.0, x, p)
}

fn fix_for<const N: usize>(s: &FilterState<N>) -> VisionFix {
    let b = nominal_body_from_camera();
    let (t, r) = vision::predicted_pose(&s.x, &b);
    VisionFix {
        platform_from_camera: Isometry3::from_parts(
            Translation3::from(t + Vector3::new(0.01, -0.01, 0.005)),
            UnitQuaternion::from_rotation_matrix(&r),
        ),
        covariance: Matrix6::from_diagonal(&nalgebra::Vector6::new(
            2e-4, 2e-4, 2e-4, 3e-5, 3e-5, 3e-5,
        )),
        corners: 48,
        reprojection_rms_px: 0.3,
    }
}

fn bench_ekf(c: &mut Criterion) {
    bench_dim::<PAPER_N>(c, "ekf");
    bench_dim::<BIAS_N>(c, "ekf22");
}

fn bench_dim<const N: usize>(c: &mut Criterion, prefix: &str) {
    let name = |what: &str| format!("{prefix}_{what}");
    let cfg = AirsideConfig::defaults().expect("defaults").ekf;
    let model = ProcessModel::new(&cfg);
    let b = nominal_body_from_camera();
    c.bench_function(&name("predict_10ms"), |bch| {
        let mut s = state::<N>();
        bch.iter(|| {
            predict(&mut s, &model, black_box(0.01));
            s.p = state::<N>().p;
        })
    });
    let s0 = state::<N>();
    let fix = fix_for(&s0);
    c.bench_function(&name("vision_update"), |bch| {
        bch.iter(|| {
            let mut s = s0.clone();
            vision::fuse(&mut s, black_box(&fix), &b, &cfg, 1e9).expect("update");
            s
        })
    });
    c.bench_function(&name("gps_update"), |bch| {
        let g = GpsFix {
            pos_in_world_m: Vector3::new(0.1, 0.0, 2.0),
            vel_in_world_mps: Vector3::zeros(),
        };
        bch.iter(|| {
            let mut s = s0.clone();
            airside::fusion::gps::fuse(&mut s, black_box(&g), &cfg, 1e9).expect("update");
            s
        })
    });
    // The whole filter: 100 Hz predicts, vision arriving 50 ms late (rewind + replay).
    let mut ekf = Ekf::<N>::new(&cfg, b);
    ekf.fuse_gps(&Timestamped {
        valid_at_s: 0.0,
        value: GpsFix {
            pos_in_world_m: Vector3::new(0.0, 0.0, 2.0),
            vel_in_world_mps: Vector3::zeros(),
        },
    });
    ekf.fuse_compass(&Timestamped { valid_at_s: 0.0, value: CompassReading { yaw_rad: 0.8 } });
    ekf.set_platform_prior(Vector3::zeros(), 0.5, 1.0);
    let mut t = 0.0;
    for _ in 0..50 {
        t += 0.01;
        ekf.predict_to(t);
    }
    let fix = fix_for(ekf.state());
    c.bench_function(&name("late_vision_fix_replay_50ms"), |bch| {
        bch.iter(|| {
            let mut e = ekf.clone();
            e.fuse_vision(&Timestamped { valid_at_s: t - 0.05, value: fix });
            e
        })
    });
}

criterion_group!(benches, bench_ekf);
criterion_main!(benches);
