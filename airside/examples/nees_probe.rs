//! Consistency of the estimate in closed-loop landings with the real camera and vision (a tuning
//! aid, not a test): `cargo run --release -p airside --example nees_probe -- RUNS [CONFIG]
//! [PROFILE]` (seeds 1000..1000 + RUNS of the campaign's draw).
//!
//! Per run, while the helicopter is 1-6 m above the board, before touchdown, with a vision fix
//! fused in the last 0.2 s: the helicopter-to-platform estimate's normalised squared error per
//! axis (error² over the filter's variance; 1 if consistent) and its RMS; the true motion's jerk
//! PSD (variance of the true acceleration's change over 0.1 s, divided by 0.1 s) against the
//! filter's `[ekf] jerk_psd_*`; the jerk PSD of the stick input model's commanded acceleration
//! (the filter's `InputState`, run on the vehicle's sticks) and of the true minus the commanded
//! (what `[ekf] input_jerk_noise` has to cover). And per vision fix (every fix of the run, against the true camera
//! pose at the fix's time): the normalised squared error of the 6-DOF pose and of its translation
//! against the fix's own covariance, median and mean (5.35 / 6 and 2.37 / 3 if consistent).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::VecDeque;

use airside::campaign::{Profile, draw_run};
use airside::config::AirsideConfig;
use airside::mission::run_landing;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs: u64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(10);
    let cfg = args.get(2).filter(|s| !s.is_empty()).map(std::path::PathBuf::from);
    let profile = match args.get(3).map(String::as_str) {
        Some("calm") => Profile::Calm,
        Some("windy") => Profile::Windy,
        _ => Profile::Default,
    };
    let base = AirsideConfig::load(cfg.as_deref()).unwrap();
    let (mut all_nees, mut all_e2, mut all_count) = (Vector3::zeros(), Vector3::zeros(), 0usize);
    let (mut all_fix6, mut all_fix3) = (Vec::new(), Vec::new());
    for seed in 1000..1000 + runs {
        let (run, _) = draw_run(&base, profile, seed, 0.0);
        let body_from_camera = run.cfg.camera.body_from_camera();
        let (mut nees, mut e2, mut count) = (Vector3::<f64>::zeros(), Vector3::zeros(), 0usize);
        let (mut last_acc, mut jerk2, mut jerk_n) = (VecDeque::new(), Vector3::zeros(), 0usize);
        // The stick input model's commanded acceleration (as the EKF's `InputState`), and what of
        // the true jerk it leaves unexplained.
        let e = &run.cfg.ekf;
        let (mut att, mut climb) = ([0.0f64; 2], 0.0f64);
        let (mut last_cmd, mut cmd2, mut res2) =
            (VecDeque::new(), Vector3::zeros(), Vector3::zeros());
        // The true camera pose in the platform frame over the last 0.4 s, for the fixes.
        let mut poses: VecDeque<(f64, Isometry3<f64>)> = VecDeque::new();
        let (mut fix6, mut fix3) = (Vec::new(), Vec::new());
        let mut last_fix_s = f64::NEG_INFINITY;
        let mut tick = 0u64;
        let report = run_landing(&run, |v, _| {
            tick += 1;
            let tr = v.truth();
            let wb = Isometry3::from_parts(
                Translation3::from(tr.heli.pos_in_world_m),
                tr.heli.world_from_body,
            );
            let wp = Isometry3::from_parts(
                Translation3::from(tr.platform.pos_in_world_m),
                UnitQuaternion::from_euler_angles(0.0, 0.0, tr.platform.heading_rad),
            );
            poses.push_back((tr.time_s, wp.inverse() * wb * body_from_camera));
            if poses.len() > 400 {
                poses.pop_front();
            }
            if let Some(c) = v.delivered().camera.as_ref()
                && let Some(fix) = c.value.vision.fix.as_ref()
                && c.valid_at_s > last_fix_s
            {
                last_fix_s = c.valid_at_s;
                let at = c.valid_at_s;
                let truth =
                    poses.iter().min_by(|a, b| (a.0 - at).abs().total_cmp(&(b.0 - at).abs()));
                if let Some((_, pc)) = truth {
                    // The VisionFix convention: t_true = t + δt, R_true = exp([δθ]×) R.
                    let dt = pc.translation.vector - fix.platform_from_camera.translation.vector;
                    let dth =
                        (pc.rotation * fix.platform_from_camera.rotation.inverse()).scaled_axis();
                    let e = Vector6::new(dt.x, dt.y, dt.z, dth.x, dth.y, dth.z);
                    if let Some(ci) = fix.covariance.try_inverse() {
                        fix6.push(e.dot(&(ci * e)));
                    }
                    let c3 = fix.covariance.fixed_view::<3, 3>(0, 0).into_owned();
                    if let Some(ci) = c3.try_inverse() {
                        fix3.push(dt.dot(&(ci * dt)));
                    }
                }
            }
            if !tick.is_multiple_of(10) {
                return;
            }
            let height = tr.heli.pos_in_world_m.z - tr.platform.pos_in_world_m.z;
            let airborne = (1.0..6.0).contains(&height) && tr.contact.touchdowns == 0;
            let st = v.sticks();
            let ka = (-0.01 / e.attitude_tau_s).exp();
            let kr = (-0.01 / e.rotor_lag_s).exp();
            let tilt = e.stick_tilt_deg.to_radians();
            for (k, u) in [st.roll, st.elevate].into_iter().enumerate() {
                att[k] = u * tilt + (att[k] - u * tilt) * ka;
            }
            climb = st.collective * e.collective_accel_mps2
                + (climb - st.collective * e.collective_accel_mps2) * kr;
            let yaw = tr.heli.world_from_body.euler_angles().2;
            let (sr, cr) = att[0].sin_cos();
            let (sp, cp) = att[1].sin_cos();
            let (sy, cy) = yaw.sin_cos();
            let zz = (cr * cp).max(0.2);
            let cmd = Vector3::new(
                9.80665 * (cy * cr * sp + sy * sr) / zz,
                9.80665 * (sy * cr * sp - cy * sr) / zz,
                climb,
            );
            last_cmd.push_back(cmd);
            last_acc.push_back(tr.heli.acc_in_world_mps2);
            if last_acc.len() > 11 {
                last_acc.pop_front();
                last_cmd.pop_front();
            }
            if airborne && last_acc.len() == 11 {
                let d = last_acc[10] - last_acc[0];
                let dc = last_cmd[10] - last_cmd[0];
                jerk2 += d.component_mul(&d);
                cmd2 += dc.component_mul(&dc);
                res2 += (d - dc).component_mul(&(d - dc));
                jerk_n += 1;
            }
            let n = v.estimate();
            let fresh = n.diagnostics.last_vision_s.is_some_and(|t| v.time_s() - t < 0.2);
            if airborne && fresh {
                let e = n.rel_pos_m() - (tr.heli.pos_in_world_m - tr.platform.pos_in_world_m);
                let s = n.rel_pos_std_m;
                nees += Vector3::from_fn(|i, _| e[i] * e[i] / (s[i] * s[i]));
                e2 += e.component_mul(&e);
                count += 1;
            }
        });
        let c = count.max(1) as f64;
        let jerk = jerk2 / (jerk_n.max(1) as f64 * 0.1);
        let (cmdj, resj) =
            (cmd2 / (jerk_n.max(1) as f64 * 0.1), res2 / (jerk_n.max(1) as f64 * 0.1));
        println!(
            "seed {seed}: commanded jerk PSD [{:.3} {:.3} {:.3}], true minus commanded [{:.3} {:.3} {:.3}]",
            cmdj.x, cmdj.y, cmdj.z, resj.x, resj.y, resj.z
        );
        println!(
            "seed {seed}: {:?}, error {:.3} m; {count} samples: relative NEES per axis [{:.2} {:.2} \
             {:.2}], error RMS [{:.1} {:.1} {:.1}] mm; true jerk PSD [{:.2} {:.2} {:.2}]; {} \
             fixes: NEES 6-DOF median {:.2} mean {:.2}, translation median {:.2} mean {:.2}",
            report.outcome,
            report.error_m,
            nees.x / c,
            nees.y / c,
            nees.z / c,
            (e2.x / c).sqrt() * 1e3,
            (e2.y / c).sqrt() * 1e3,
            (e2.z / c).sqrt() * 1e3,
            jerk.x,
            jerk.y,
            jerk.z,
            fix6.len(),
            median(&mut fix6.clone()),
            mean(&fix6),
            median(&mut fix3.clone()),
            mean(&fix3),
        );
        all_nees += nees;
        all_e2 += e2;
        all_count += count;
        all_fix6.extend(fix6);
        all_fix3.extend(fix3);
    }
    let c = all_count.max(1) as f64;
    println!(
        "all: relative NEES per axis [{:.2} {:.2} {:.2}] (1 if consistent), error RMS [{:.1} {:.1} \
         {:.1}] mm; filter jerk PSD [{}, {}]; {} fixes: NEES 6-DOF median {:.2} (5.35) mean {:.2} \
         (6), translation median {:.2} (2.37) mean {:.2} (3)",
        all_nees.x / c,
        all_nees.y / c,
        all_nees.z / c,
        (all_e2.x / c).sqrt() * 1e3,
        (all_e2.y / c).sqrt() * 1e3,
        (all_e2.z / c).sqrt() * 1e3,
        base.ekf.jerk_psd_horizontal,
        base.ekf.jerk_psd_vertical,
        all_fix6.len(),
        median(&mut all_fix6.clone()),
        mean(&all_fix6),
        median(&mut all_fix3.clone()),
        mean(&all_fix3),
    );
}
