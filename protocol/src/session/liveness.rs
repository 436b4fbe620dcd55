//! Heartbeats and link-loss timing, common to both sides of a session: the [`Timing`] of the
//! heartbeats, handshake, retries and deadlines, and the heartbeat bookkeeping (sequence
//! numbers, echoes, the round trip, when the peer was last heard). Time is passed in.

use std::time::{Duration, Instant};

use crate::msg::Heartbeat;

/// The session's timers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// How often each side sends a heartbeat datagram.
    pub heartbeat_interval: Duration,
    /// Silence from the peer after which the link is lost.
    pub link_timeout: Duration,
    /// Time from the start of a session to the end of the handshake.
    pub handshake_timeout: Duration,
    /// A station resends a command without a result after this long (same id).
    pub command_retry: Duration,
    /// A station gives a command up after this long without a result.
    pub command_deadline: Duration,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            heartbeat_interval: Duration::from_millis(200),
            link_timeout: Duration::from_millis(1500),
            handshake_timeout: Duration::from_secs(5),
            command_retry: Duration::from_secs(2),
            command_deadline: Duration::from_secs(30),
        }
    }
}

/// Heartbeat bookkeeping common to both sides.
#[derive(Debug)]
pub(super) struct Liveness {
    pub(super) started: Instant,
    pub(super) last_heard: Instant,
    pub(super) next_heartbeat: Instant,
    pub(super) seq: u64,
    pub(super) rtt: Option<Duration>,
}

impl Liveness {
    pub(super) fn new(now: Instant) -> Self {
        Self { started: now, last_heard: now, next_heartbeat: now, seq: 0, rtt: None }
    }

    pub(super) fn ms_since_start(&self, now: Instant) -> u64 {
        now.saturating_duration_since(self.started).as_millis() as u64
    }

    /// Handles a heartbeat: returns the echo to send, if one is due.
    pub(super) fn on_heartbeat(&mut self, now: Instant, hb: &Heartbeat) -> Option<Heartbeat> {
        match (hb.echo_of, hb.echo_sent_ms) {
            (None, _) => Some(Heartbeat {
                seq: 0,
                sent_ms: self.ms_since_start(now),
                echo_of: Some(hb.seq),
                echo_sent_ms: Some(hb.sent_ms),
            }),
            (Some(_), Some(sent_ms)) => {
                let now_ms = self.ms_since_start(now);
                if sent_ms <= now_ms {
                    self.rtt = Some(Duration::from_millis(now_ms - sent_ms));
                }
                None
            }
            (Some(_), None) => None,
        }
    }

    pub(super) fn heartbeat_due(&mut self, now: Instant, interval: Duration) -> Option<Heartbeat> {
        if now < self.next_heartbeat {
            return None;
        }
        self.next_heartbeat = now + interval;
        self.seq += 1;
        Some(Heartbeat {
            seq: self.seq,
            sent_ms: self.ms_since_start(now),
            echo_of: None,
            echo_sent_ms: None,
        })
    }
}
