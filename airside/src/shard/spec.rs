//! Which runs a shard holds: shard K of N (`K/N` on the command line) has the runs whose index
//! k has `k mod N = K - 1`, and how such a spec is read and written.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Most shards a campaign can be cut into (as many as it can have runs).
pub const MAX_SHARDS: u64 = 1_000_000;

/// Shard K of N (`K/N` on the command line), K from 1 to N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Shard {
    index: u64,
    count: u64,
}

/// A `K/N` that is not a shard.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShardSpecError {
    #[error("`{0}`: expected K/N, two whole numbers such as 3/10")]
    Syntax(String),
    #[error("`{0}`: the number of shards N must be between 1 and {MAX_SHARDS}")]
    Count(String),
    #[error("`{0}`: the shard K must be between 1 and N")]
    Index(String),
}

impl Shard {
    /// The whole campaign: shard 1 of 1.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    pub fn new(index: u64, count: u64) -> Result<Self, ShardSpecError> {
        let spec = || format!("{index}/{count}");
        if count == 0 || count > MAX_SHARDS {
            return Err(ShardSpecError::Count(spec()));
        }
        if index == 0 || index > count {
            return Err(ShardSpecError::Index(spec()));
        }
        Ok(Self { index, count })
    }

    /// K, from 1.
    pub fn index(self) -> u64 {
        self.index
    }

    /// N.
    pub fn count(self) -> u64 {
        self.count
    }

    pub fn is_whole(self) -> bool {
        self.count == 1
    }

    /// Whether run `run` (an index from 0, not a seed) belongs to this shard.
    pub fn contains(self, run: u64) -> bool {
        run % self.count == self.index - 1
    }

    /// The run indices of this shard in a campaign of `runs` runs, in order.
    pub fn runs(self, runs: u64) -> impl Iterator<Item = u64> {
        let step = usize::try_from(self.count).unwrap_or(usize::MAX);
        (self.index - 1..runs).step_by(step)
    }

    /// How many of a campaign's `runs` runs this shard holds.
    pub fn len(self, runs: u64) -> u64 {
        if runs >= self.index { (runs - self.index) / self.count + 1 } else { 0 }
    }

    /// The first run index both shards hold, if any below `runs`.
    pub fn overlap(self, other: Shard, runs: u64) -> Option<u64> {
        // Runs of `self` repeat every N; walking N' of them covers every residue modulo N'.
        self.runs(runs).take(other.count as usize).find(|k| other.contains(*k))
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = ShardSpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let syntax = || ShardSpecError::Syntax(s.to_string());
        let (k, n) = s.split_once('/').ok_or_else(syntax)?;
        let number = |t: &str| {
            if t.is_empty() || !t.bytes().all(|b| b.is_ascii_digit()) {
                return Err(syntax());
            }
            t.parse::<u64>().map_err(|_| syntax())
        };
        let (k, n) = (number(k)?, number(n)?);
        Shard::new(k, n).map_err(|e| match e {
            ShardSpecError::Count(_) => ShardSpecError::Count(s.to_string()),
            ShardSpecError::Index(_) => ShardSpecError::Index(s.to_string()),
            other => other,
        })
    }
}

impl TryFrom<String> for Shard {
    type Error = ShardSpecError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}
