//! The skids' contact sensor (weight on skids): a touchdown when the skids meet a surface after
//! a flight, with the vertical speed then and whether the surface is the platform. Bounces
//! within a landing are not new touchdowns (the world starts a new flight after two seconds in
//! the air). Unlike the other sensors it has no rate: it reports when contact begins.
//!
//! Frames: the vertical speed relative to the surface touched, along its normal (world z for the
//! ground and a still board, the deck's normal on a truck; negative down).

use flight::measure::Touchdown;

use crate::sensors::Timestamped;
use crate::sim::WorldTruth;

/// Watches the world's skid contact for the first touchdown of each flight.
#[derive(Debug, Clone, Default)]
pub struct ContactSensor {
    /// The world's first touchdown of the flight last reported.
    seen_s: Option<f64>,
}

impl ContactSensor {
    /// A touchdown that began at `now_s`, if one did.
    pub fn step(&mut self, truth: &WorldTruth, now_s: f64) -> Option<Timestamped<Touchdown>> {
        let c = truth.contact;
        let new = c.touchdown_at_s.is_some() && c.touchdown_at_s != self.seen_s;
        self.seen_s = c.touchdown_at_s;
        new.then_some(Timestamped {
            valid_at_s: now_s,
            value: Touchdown { vz_mps: c.touchdown_vz_mps, on_platform: c.on_platform },
        })
    }
}
