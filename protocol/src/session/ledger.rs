//! The vehicle-wide state beside the sessions: the [`CommandLedger`] (applied command ids per
//! station, so a retried command is answered again but never applied twice), the command
//! [`Authority`] and the [`PilotFilter`].

use std::collections::{HashMap, VecDeque};

use crate::msg::{CommandResult, PilotSticks};

/// What the ledger says about a command id.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Never seen: apply it, then [`CommandLedger::record`] the result.
    Fresh,
    /// Seen: send this result again (marked duplicate), do not apply.
    Duplicate(CommandResult),
    /// Older than the remembered window: refuse, it may have been applied.
    Stale,
}

#[derive(Debug, Default)]
struct StationLedger {
    results: VecDeque<CommandResult>,
    /// Every id at or below this has been forgotten (or never used).
    floor: u64,
    highest: u64,
    last_used: u64,
}

/// The vehicle's bounded memory of command ids, per station.
#[derive(Debug)]
pub struct CommandLedger {
    window: usize,
    max_stations: usize,
    stations: HashMap<u64, StationLedger>,
    clock: u64,
}

impl CommandLedger {
    /// Remembers the last `window` results of each of at most `max_stations` stations.
    pub fn new(window: usize, max_stations: usize) -> Self {
        Self {
            window: window.max(1),
            max_stations: max_stations.max(1),
            stations: HashMap::new(),
            clock: 0,
        }
    }

    pub fn check(&self, station: u64, id: u64) -> Verdict {
        let Some(s) = self.stations.get(&station) else {
            return if id == 0 { Verdict::Stale } else { Verdict::Fresh };
        };
        if let Some(r) = s.results.iter().find(|r| r.id == id) {
            let mut r = r.clone();
            r.duplicate = true;
            return Verdict::Duplicate(r);
        }
        if id <= s.floor { Verdict::Stale } else { Verdict::Fresh }
    }

    /// Records the result of a command that was just applied (or refused).
    pub fn record(&mut self, station: u64, result: CommandResult) {
        self.clock += 1;
        if !self.stations.contains_key(&station)
            && self.stations.len() >= self.max_stations
            && let Some((&oldest, _)) = self.stations.iter().min_by_key(|(_, s)| s.last_used)
        {
            self.stations.remove(&oldest);
        }
        let s = self.stations.entry(station).or_default();
        s.last_used = self.clock;
        s.highest = s.highest.max(result.id);
        s.results.push_back(result);
        while s.results.len() > self.window {
            if let Some(old) = s.results.pop_front() {
                s.floor = s.floor.max(old.id);
            }
        }
    }

    /// The highest id recorded for a station (0: none).
    pub fn highest(&self, station: u64) -> u64 {
        self.stations.get(&station).map_or(0, |s| s.highest)
    }
}

/// Why command authority was not handed over.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AuthorityError {
    /// `take_command` while another connected station holds it.
    #[error("station {0:016x} holds command")]
    HeldBy(u64),
    /// `release_command` from a station that does not hold it.
    #[error("station {0:016x} holds command, not this one")]
    NotHolder(u64),
}

/// Which station holds command. One at a time; handed over explicitly.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Authority {
    commander: Option<u64>,
}

impl Authority {
    pub fn commander(&self) -> Option<u64> {
        self.commander
    }

    /// `take_command` from `station`. Granted when nobody holds command, the station already
    /// does, or the holder is not connected (`holder_connected` false). Returns whether the
    /// commander changed.
    pub fn take(&mut self, station: u64, holder_connected: bool) -> Result<bool, AuthorityError> {
        match self.commander {
            Some(h) if h == station => Ok(false),
            Some(h) if holder_connected => Err(AuthorityError::HeldBy(h)),
            _ => {
                self.commander = Some(station);
                Ok(true)
            }
        }
    }

    /// `release_command` from `station`. Returns whether the commander changed.
    pub fn release(&mut self, station: u64) -> Result<bool, AuthorityError> {
        match self.commander {
            Some(h) if h == station => {
                self.commander = None;
                Ok(true)
            }
            Some(h) => Err(AuthorityError::NotHolder(h)),
            None => Ok(false),
        }
    }

    /// Whether `station` may send commands that need authority.
    pub fn allows(&self, station: u64) -> bool {
        self.commander == Some(station)
    }
}

/// What [`PilotFilter`] says about a pilot sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PilotVerdict {
    /// Use it: hand it to the vehicle with the time it was received.
    Use,
    /// Its `seq` is not above the last one used from this station (a reordered or repeated
    /// datagram): dropped.
    OutOfOrder,
    /// The station does not hold command: only the commander flies.
    NotCommander,
}

/// The vehicle's gate for pilot samples: only the commander's, and only in `seq` order.
/// Staleness is the vehicle's own rule (receipt time, `[pilot] stale_after_s`).
#[derive(Debug, Default)]
pub struct PilotFilter {
    last_seq: HashMap<u64, u64>,
    /// Counts since start, for diagnostics.
    pub used: u64,
    pub out_of_order: u64,
    pub not_commander: u64,
}

impl PilotFilter {
    pub fn new() -> Self {
        Self::default()
    }

    /// Judges one sample from `station` against the current command authority.
    pub fn check(&mut self, station: u64, p: &PilotSticks, authority: &Authority) -> PilotVerdict {
        if !authority.allows(station) {
            self.not_commander += 1;
            return PilotVerdict::NotCommander;
        }
        let last = self.last_seq.entry(station).or_insert(0);
        if p.seq <= *last {
            self.out_of_order += 1;
            return PilotVerdict::OutOfOrder;
        }
        *last = p.seq;
        self.used += 1;
        PilotVerdict::Use
    }
}
