//! Where the vision's time goes in a campaign's landings (a tuning aid): the frames by the
//! helicopter's true height above the platform, and how each was read: tracked, searched around
//! the board after tracking failed (local), searched whole after that failed, searched whole
//! without a prior, or not read; with the fixes, and why tracking's own pose was refused.
//! `cargo run --release -p airside --example vision_stats -- RUNS [SEED_BASE]`; `OVERLAY` (TOML
//! text) changes the configuration; `TRACE=1` prints every frame above 4 m.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;

use airside::campaign::{Profile, draw_run};
use airside::config::AirsideConfig;
use airside::mission::run_landing;
use airside::vision::{CameraModel, Method, Pattern, search_min_range_m};

fn main() {
    let mut args = std::env::args().skip(1);
    let runs: u64 = args.next().map(|s| s.parse().unwrap()).unwrap_or(5);
    let base: u64 = args.next().map(|s| s.parse().unwrap()).unwrap_or(1000);
    let overlay = std::env::var("OVERLAY").ok();
    let cfg = AirsideConfig::from_overlay_str(overlay.as_deref().map(|o| ("OVERLAY", o))).unwrap();
    let trace = std::env::var("TRACE").is_ok();
    let min_range = search_min_range_m(
        &Pattern::default_pattern().unwrap(),
        &CameraModel::load(None).unwrap(),
        3,
    );
    println!("the search needs the camera at least {min_range:.3} m over the board");
    let edges = [0.0, 0.3, 0.6, 1.0, 1.5, 2.5, 4.0, 100.0];
    // Per height bin: frames, tracked, local search, whole search after tracking, whole search
    // without a prior, not read, fixes.
    let mut bins = vec![[0u64; 7]; edges.len() - 1];
    let mut refused: BTreeMap<(usize, String), u64> = BTreeMap::new();
    for seed in base..base + runs {
        let (run, _) = draw_run(&cfg, Profile::Default, seed, 0.0);
        let mut last_t = f64::NAN;
        run_landing(&run, |v, _| {
            let Some(c) = v.last_camera() else { return };
            if c.valid_at_s.to_bits() == last_t.to_bits() {
                return;
            }
            last_t = c.valid_at_s;
            let t = v.truth();
            let h = t.heli.pos_in_world_m.z - t.platform.pos_in_world_m.z;
            let Some(b) = edges.windows(2).position(|w| h >= w[0] && h < w[1]) else { return };
            let d = &c.value.vision.diagnostics;
            let bin = &mut bins[b];
            bin[0] += 1;
            let k = match (c.value.had_prior, d.method) {
                (true, Some(Method::Tracking)) => 1,
                (true, Some(Method::LocalSearch)) => 2,
                (true, Some(Method::Search)) => 3,
                (false, Some(_)) => 4,
                (_, None) => 5,
            };
            bin[k] += 1;
            if c.value.vision.fix.is_some() {
                bin[6] += 1;
            }
            if let Some(r) = d.rejection {
                *refused.entry((b, format!("{r:?}"))).or_default() += 1;
            }
            if trace && h > 4.0 {
                let n = v.estimate();
                let rel_err = n.rel_pos_m() - (t.heli.pos_in_world_m - t.platform.pos_in_world_m);
                let (r, p, y) = t.heli.world_from_body.euler_angles();
                let e = (n.euler_rad - nalgebra::Vector3::new(r, p, y)) * 57.3;
                println!(
                    "t {:6.2} prior {} {:?} expected {} found {} fix {} refused {:?} rel err \
                     {:.2?} m attitude err {:.2?} deg",
                    c.valid_at_s,
                    c.value.had_prior,
                    d.method,
                    d.expected_rectangles,
                    d.rectangles,
                    c.value.vision.fix.is_some(),
                    d.rejection,
                    rel_err.as_slice(),
                    e.as_slice()
                );
            }
        });
    }
    println!("height_m     frames tracked   local whole_after whole_noprior unread  fixes");
    for (k, b) in bins.iter().enumerate() {
        println!(
            "{:4.1}-{:5.1} {:7} {:7} {:7} {:11} {:13} {:6} {:6}",
            edges[k],
            edges[k + 1],
            b[0],
            b[1],
            b[2],
            b[3],
            b[4],
            b[5],
            b[6]
        );
    }
    for ((b, r), n) in &refused {
        println!("{:.1}-{:.1} m: a pose refused ({r}) {n} times", edges[*b], edges[b + 1]);
    }
}
