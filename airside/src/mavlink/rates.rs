//! Which streamed messages are due when: their default rates and what `SET_MESSAGE_INTERVAL`
//! and `REQUEST_DATA_STREAM` make of them (wall time: a ground station counts in its own
//! seconds, whatever the simulation's speed).

use std::time::{Duration, Instant};

use mavlink::MessageData;
use mavlink::dialects::common::*;

/// The streamed messages and their default rates (Hz): those ArduPilot's and PX4's ground
/// station links send unasked, at about the rates QGroundControl shows them.
pub const DEFAULT_RATES_HZ: &[(u32, f64)] = &[
    (HEARTBEAT_DATA::ID, 1.0),
    (SYS_STATUS_DATA::ID, 1.0),
    (ATTITUDE_DATA::ID, 10.0),
    (GLOBAL_POSITION_INT_DATA::ID, 5.0),
    (LOCAL_POSITION_NED_DATA::ID, 5.0),
    (GPS_RAW_INT_DATA::ID, 2.0),
    (HOME_POSITION_DATA::ID, 0.5),
    (EXTENDED_SYS_STATE_DATA::ID, 1.0),
    (ESTIMATOR_STATUS_DATA::ID, 1.0),
];

/// Messages sent once when asked (`MAV_CMD_REQUEST_MESSAGE`) besides the streamed ones.
pub const ON_REQUEST: &[u32] = &[AUTOPILOT_VERSION_DATA::ID, LANDING_TARGET_DATA::ID];

/// One stream's schedule.
#[derive(Debug, Clone)]
struct Stream {
    id: u32,
    default: Option<Duration>,
    interval: Option<Duration>,
    next: Instant,
}

/// When each streamed message is due.
#[derive(Debug, Clone)]
pub struct Schedule {
    streams: Vec<Stream>,
}

fn period(hz: f64) -> Option<Duration> {
    (hz > 0.0).then(|| Duration::from_secs_f64(1.0 / hz))
}

impl Schedule {
    pub fn new(now: Instant) -> Self {
        let streams = DEFAULT_RATES_HZ
            .iter()
            .map(|&(id, hz)| Stream { id, default: period(hz), interval: period(hz), next: now })
            .collect();
        Self { streams }
    }

    /// Whether `id` can be streamed or sent on request.
    pub fn knows(&self, id: u32) -> bool {
        self.streams.iter().any(|s| s.id == id) || ON_REQUEST.contains(&id)
    }

    /// `SET_MESSAGE_INTERVAL`: −1 stops the stream, 0 restores its default, else microseconds.
    /// False for a message this vehicle does not stream.
    pub fn set_interval_us(&mut self, id: u32, interval_us: i64, now: Instant) -> bool {
        let Some(s) = self.streams.iter_mut().find(|s| s.id == id) else {
            return false;
        };
        s.interval = match interval_us {
            -1 => None,
            0 => s.default,
            us if us > 0 => Some(Duration::from_micros(us as u64)),
            _ => return false,
        };
        s.next = now;
        true
    }

    /// `REQUEST_DATA_STREAM` for all streams: a rate of 0 Hz (or stop) halts all but the
    /// heartbeat, any other rate restores the defaults.
    pub fn set_all(&mut self, run: bool, now: Instant) {
        for s in &mut self.streams {
            s.interval = if run || s.id == HEARTBEAT_DATA::ID { s.default } else { None };
            s.next = now;
        }
    }

    /// The interval in force (µs; −1 when stopped), for `MESSAGE_INTERVAL`.
    pub fn interval_us(&self, id: u32) -> Option<i32> {
        let s = self.streams.iter().find(|s| s.id == id)?;
        Some(s.interval.map_or(-1, |d| d.as_micros().min(i32::MAX as u128) as i32))
    }

    /// The messages due now.
    pub fn due(&mut self, now: Instant) -> Vec<u32> {
        let mut out = Vec::new();
        for s in &mut self.streams {
            if let Some(p) = s.interval
                && now >= s.next
            {
                out.push(s.id);
                // Keep the phase; after a stall, start again from now.
                s.next = (s.next + p).max(now);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_message_interval_stops_restores_and_sets() {
        let now = Instant::now();
        let mut s = Schedule::new(now);
        assert!(s.due(now).contains(&ATTITUDE_DATA::ID));
        assert!(s.set_interval_us(ATTITUDE_DATA::ID, -1, now));
        assert_eq!(s.interval_us(ATTITUDE_DATA::ID), Some(-1));
        assert!(!s.due(now + Duration::from_secs(1)).contains(&ATTITUDE_DATA::ID));
        assert!(s.set_interval_us(ATTITUDE_DATA::ID, 0, now));
        assert_eq!(s.interval_us(ATTITUDE_DATA::ID), Some(100_000));
        assert!(s.set_interval_us(ATTITUDE_DATA::ID, 20_000, now));
        assert_eq!(s.interval_us(ATTITUDE_DATA::ID), Some(20_000));
        assert!(!s.set_interval_us(12345, 0, now));
    }
}
