//! Campaigns cut into shards that run apart (on the machines of a cluster) and merge into what one
//! machine would have written.
//!
//! Shard K of N holds the runs whose index k (the run's seed is `seed_base + k`) has
//! `k mod N = K - 1`. Which shard a run falls in depends on the cut; what the run gives depends
//! only on its seed, so merged shards are the one-machine campaign whatever the cut, and shard K
//! of N is exactly shards K and K + N of 2N together.
//!
//! A campaign's folder keeps every finished run's complete report in `reports.cbor`: a CBOR
//! sequence (RFC 8742) of a [`Header`] naming the campaign and the shard, then one [`RunRecord`]
//! per run as it finishes. CBOR rather than JSON because it keeps every bit of an `f64`, NaN and
//! infinities included (an aborted run has no error), and a merge must give the same bytes as one
//! machine. A process killed while writing leaves at most a partial last record: readers ignore
//! it, and a resumed shard cuts it off and flies that run again, so no run is counted twice.
//!
//! No frames of its own: the reports are [`crate::mission`]'s (world ENU).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::campaign::{Conditions, Profile};
use crate::mission::LandingReport;

/// The file in a campaign's folder that holds its runs' reports.
pub const REPORTS_FILE: &str = "reports.cbor";

/// The first field of every reports file: what it is, and the version of its layout.
pub const FORMAT: &str = "heliland-campaign-reports/1";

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

impl From<Shard> for String {
    fn from(s: Shard) -> String {
        s.to_string()
    }
}

/// What makes two folders parts of one campaign: everything the runs' results depend on besides
/// their seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignId {
    pub profile: Profile,
    pub seed_base: u64,
    pub runs: u64,
    /// The configuration the runs are drawn on: the defaults with the user's file laid over them,
    /// as one TOML text (see [`crate::config::AirsideConfig::load_resolved`]).
    pub config_toml: String,
    pub airside_version: String,
    /// `--model-spread`: 0 for the configured helicopter (and in shards written before it).
    #[serde(default)]
    pub model_spread: f64,
}

impl CampaignId {
    /// The run index of `seed`, if it is a run of this campaign.
    pub fn run_of(&self, seed: u64) -> Option<u64> {
        seed.checked_sub(self.seed_base).filter(|k| *k < self.runs)
    }

    /// What differs between two campaigns, said for a person; `None` if they are the same.
    pub fn difference(&self, other: &CampaignId) -> Option<String> {
        if self.profile != other.profile {
            return Some(format!("profile {} against {}", self.profile, other.profile));
        }
        if self.seed_base != other.seed_base {
            return Some(format!("seed base {} against {}", self.seed_base, other.seed_base));
        }
        if self.runs != other.runs {
            return Some(format!("{} runs against {}", self.runs, other.runs));
        }
        if self.model_spread.to_bits() != other.model_spread.to_bits() {
            return Some(format!(
                "model spread {} against {}",
                self.model_spread, other.model_spread
            ));
        }
        if self.airside_version != other.airside_version {
            return Some(format!(
                "airside {} against {}",
                self.airside_version, other.airside_version
            ));
        }
        if self.config_toml != other.config_toml {
            let mut a = self.config_toml.lines();
            let mut b = other.config_toml.lines();
            for line in 1.. {
                match (a.next(), b.next()) {
                    (Some(x), Some(y)) if x == y => continue,
                    (x, y) => {
                        return Some(format!(
                            "configuration line {line}: `{}` against `{}`",
                            x.unwrap_or("(end)"),
                            y.unwrap_or("(end)")
                        ));
                    }
                }
            }
        }
        None
    }
}

/// The first item of a reports file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub format: String,
    pub campaign: CampaignId,
    pub shard: Shard,
}

impl Header {
    pub fn new(campaign: CampaignId, shard: Shard) -> Self {
        Self { format: FORMAT.to_string(), campaign, shard }
    }
}

/// One finished run: everything the campaign's outputs are made of.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRecord {
    pub report: LandingReport,
    pub conditions: Conditions,
}

/// What can be wrong with a campaign folder's reports.
#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    // `error`, not `source`: the message carries the cause once (a chain would print it twice).
    #[error("{}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{}: ends before its header (nothing recorded yet)", path.display())]
    NoHeader { path: PathBuf },
    #[error("{}: not a campaign's reports file ({reason})", path.display())]
    NotReports { path: PathBuf, reason: String },
    #[error("{}: record {record} (at byte {offset}) is unreadable: {reason}", path.display())]
    Corrupt { path: PathBuf, record: usize, offset: usize, reason: String },
    #[error("{}: seed {seed} is not a run of shard {shard} of this campaign", path.display())]
    ForeignSeed { path: PathBuf, seed: u64, shard: Shard },
    #[error("{}: seed {seed} is recorded twice", path.display())]
    Twice { path: PathBuf, seed: u64 },
    #[error(
        "{}: in use by another campaign process (it holds the file's lock); wait for it or stop it",
        path.display()
    )]
    Locked { path: PathBuf },
    #[error(
        "{}: holds another campaign ({what}); give another --out, or leave out --resume to start it again",
        path.display()
    )]
    OtherCampaign { path: PathBuf, what: String },
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> ShardError + '_ {
    move |error| ShardError::Io { path: path.to_path_buf(), error }
}

/// A campaign folder's reports as read from its file.
#[derive(Debug, Clone)]
pub struct ShardReports {
    pub path: PathBuf,
    pub header: Header,
    /// In the order they were written.
    pub records: Vec<RunRecord>,
    /// Bytes of the header and the complete records.
    pub complete_len: u64,
    /// The file ends in part of a record (its process was killed while writing it).
    pub partial_tail: bool,
}

impl ShardReports {
    /// The shard's runs not in the file, as seeds.
    pub fn missing_seeds(&self) -> Vec<u64> {
        let done: BTreeSet<u64> = self.records.iter().map(|r| r.report.seed).collect();
        let c = &self.header.campaign;
        self.header
            .shard
            .runs(c.runs)
            .map(|k| c.seed_base + k)
            .filter(|s| !done.contains(s))
            .collect()
    }

    pub fn is_complete(&self) -> bool {
        self.records.len() as u64 == self.header.shard.len(self.header.campaign.runs)
    }
}

/// Reads `dir/reports.cbor`.
pub fn read_reports(dir: &Path) -> Result<ShardReports, ShardError> {
    let path = dir.join(REPORTS_FILE);
    let bytes = std::fs::read(&path).map_err(io_error(&path))?;
    parse_reports(&path, &bytes)
}

fn is_eof(e: &ciborium::de::Error<std::io::Error>) -> bool {
    matches!(e, ciborium::de::Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof)
}

/// Parses a reports file's bytes (`path` only names it in errors). A file cut inside its header
/// is [`ShardError::NoHeader`]; one cut inside its last record keeps the records before it.
pub fn parse_reports(path: &Path, bytes: &[u8]) -> Result<ShardReports, ShardError> {
    let not_reports = |reason: String| ShardError::NotReports { path: path.to_path_buf(), reason };
    let mut rest = bytes;
    let header: Header = ciborium::from_reader(&mut rest).map_err(|e| {
        if is_eof(&e) {
            ShardError::NoHeader { path: path.to_path_buf() }
        } else {
            not_reports(format!("its header is unreadable: {e}"))
        }
    })?;
    if header.format != FORMAT {
        return Err(not_reports(format!(
            "format `{}`, this airside reads `{FORMAT}`",
            header.format
        )));
    }
    let mut records = Vec::new();
    let mut seen = BTreeSet::new();
    let mut partial_tail = false;
    let mut complete_len = bytes.len() - rest.len();
    while !rest.is_empty() {
        let offset = bytes.len() - rest.len();
        match ciborium::from_reader::<RunRecord, _>(&mut rest) {
            Ok(r) => {
                let seed = r.report.seed;
                let in_shard =
                    header.campaign.run_of(seed).is_some_and(|k| header.shard.contains(k));
                if !in_shard {
                    return Err(ShardError::ForeignSeed {
                        path: path.to_path_buf(),
                        seed,
                        shard: header.shard,
                    });
                }
                if !seen.insert(seed) {
                    return Err(ShardError::Twice { path: path.to_path_buf(), seed });
                }
                records.push(r);
                complete_len = bytes.len() - rest.len();
            }
            Err(e) if is_eof(&e) => {
                partial_tail = true;
                break;
            }
            Err(e) => {
                return Err(ShardError::Corrupt {
                    path: path.to_path_buf(),
                    record: records.len() + 1,
                    offset,
                    reason: e.to_string(),
                });
            }
        }
    }
    Ok(ShardReports {
        path: path.to_path_buf(),
        header,
        records,
        complete_len: complete_len as u64,
        partial_tail,
    })
}

fn encode<T: Serialize>(path: &Path, item: &T) -> Result<Vec<u8>, ShardError> {
    let mut buf = Vec::new();
    ciborium::into_writer(item, &mut buf).map_err(|e| ShardError::Io {
        path: path.to_path_buf(),
        error: std::io::Error::other(e.to_string()),
    })?;
    Ok(buf)
}

/// The whole reports file of a campaign: its header, then the records in the order given.
pub fn encode_reports(
    path: &Path,
    header: &Header,
    records: &[RunRecord],
) -> Result<Vec<u8>, ShardError> {
    let mut bytes = encode(path, header)?;
    for r in records {
        bytes.extend(encode(path, r)?);
    }
    Ok(bytes)
}

/// Appends a running campaign's records to `dir/reports.cbor`, holding the file's lock so that
/// no other process writes the same folder.
#[derive(Debug)]
pub struct ReportsWriter {
    file: std::fs::File,
    path: PathBuf,
}

impl ReportsWriter {
    /// Opens the reports file of `header`'s shard in `dir`. With `resume`, the records already
    /// there are kept (a partial last one cut off) and returned, after checking that they are of
    /// the same campaign and shard; without, the file starts empty.
    pub fn open(
        dir: &Path,
        header: &Header,
        resume: bool,
    ) -> Result<(Self, Vec<RunRecord>), ShardError> {
        let path = dir.join(REPORTS_FILE);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io_error(&path))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => return Err(ShardError::Locked { path }),
            Err(std::fs::TryLockError::Error(e)) => return Err(io_error(&path)(e)),
        }
        let mut kept = Vec::new();
        let mut keep_len = 0;
        if resume {
            let mut bytes = Vec::new();
            file.read_to_end(&mut bytes).map_err(io_error(&path))?;
            match parse_reports(&path, &bytes) {
                Ok(old) => {
                    let what = if old.header.format != header.format {
                        Some(format!("format {}", old.header.format))
                    } else if let Some(d) = old.header.campaign.difference(&header.campaign) {
                        Some(d)
                    } else if old.header.shard != header.shard {
                        Some(format!("shard {} against {}", old.header.shard, header.shard))
                    } else {
                        None
                    };
                    if let Some(what) = what {
                        return Err(ShardError::OtherCampaign { path, what });
                    }
                    keep_len = old.complete_len;
                    kept = old.records;
                }
                // Killed before its header was written whole: nothing to keep.
                Err(ShardError::NoHeader { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        if keep_len == 0 {
            file.set_len(0).map_err(io_error(&path))?;
            file.seek(SeekFrom::Start(0)).map_err(io_error(&path))?;
            file.write_all(&encode(&path, header)?).map_err(io_error(&path))?;
        } else {
            file.set_len(keep_len).map_err(io_error(&path))?;
            file.seek(SeekFrom::End(0)).map_err(io_error(&path))?;
        }
        Ok((Self { file, path }, kept))
    }

    /// Appends one record in one write, so that a kill leaves at most a prefix of it.
    pub fn append(&mut self, record: &RunRecord) -> Result<(), ShardError> {
        let bytes = encode(&self.path, record)?;
        self.file.write_all(&bytes).map_err(io_error(&self.path))
    }
}

/// A campaign's runs gathered from its shards, in seed order.
#[derive(Debug, Clone)]
pub struct Merged {
    pub campaign: CampaignId,
    pub records: Vec<RunRecord>,
}

/// Why shards do not make one campaign.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("no shard folders given")]
    Nothing,
    #[error("{} and {} are not of one campaign: {what}", a.display(), b.display())]
    Inconsistent { a: PathBuf, b: PathBuf, what: String },
    #[error("shard {shard} is given twice: {} and {}", a.display(), b.display())]
    SameShard { shard: Shard, a: PathBuf, b: PathBuf },
    #[error(
        "shards {sa} ({}) and {sb} ({}) overlap: both hold seed {seed}",
        a.display(),
        b.display()
    )]
    Overlap { sa: Shard, a: PathBuf, sb: Shard, b: PathBuf, seed: u64 },
    #[error("{missing} of {runs} runs are missing: {detail}")]
    Incomplete { missing: u64, runs: u64, detail: String },
}

/// Gathers the shards of one campaign into all its runs, in seed order. Refuses shards of
/// different campaigns, shards that overlap (a run would count twice), and an incomplete set:
/// the error names the shards that are not given or not finished.
pub fn merge(shards: &[ShardReports]) -> Result<Merged, MergeError> {
    let first = shards.first().ok_or(MergeError::Nothing)?;
    let campaign = &first.header.campaign;
    for s in &shards[1..] {
        if let Some(what) = campaign.difference(&s.header.campaign) {
            return Err(MergeError::Inconsistent {
                a: first.path.clone(),
                b: s.path.clone(),
                what,
            });
        }
    }
    for (i, a) in shards.iter().enumerate() {
        for b in &shards[i + 1..] {
            let (sa, sb) = (a.header.shard, b.header.shard);
            if sa == sb {
                return Err(MergeError::SameShard {
                    shard: sa,
                    a: a.path.clone(),
                    b: b.path.clone(),
                });
            }
            if let Some(k) = sa.overlap(sb, campaign.runs) {
                return Err(MergeError::Overlap {
                    sa,
                    a: a.path.clone(),
                    sb,
                    b: b.path.clone(),
                    seed: campaign.seed_base + k,
                });
            }
        }
    }
    // Disjoint shards of one campaign whose files each hold only their own runs once: no seed can
    // come twice, and the map puts the runs in seed order.
    let mut by_seed = BTreeMap::new();
    for s in shards {
        for r in &s.records {
            by_seed.insert(r.report.seed, r.clone());
        }
    }
    let missing = campaign.runs - by_seed.len() as u64;
    if missing > 0 {
        return Err(MergeError::Incomplete {
            missing,
            runs: campaign.runs,
            detail: describe_missing(shards, campaign),
        });
    }
    Ok(Merged { campaign: campaign.clone(), records: by_seed.into_values().collect() })
}

fn describe_missing(shards: &[ShardReports], campaign: &CampaignId) -> String {
    const SHOWN: usize = 12;
    let mut parts = Vec::new();
    let count = shards[0].header.shard.count();
    if shards.iter().all(|s| s.header.shard.count() == count) {
        let given: BTreeMap<u64, &ShardReports> =
            shards.iter().map(|s| (s.header.shard.index(), s)).collect();
        let mut not_given = Vec::new();
        for k in 1..=count {
            match given.get(&k) {
                None => not_given.push(k),
                Some(s) if !s.is_complete() => {
                    let left = s.missing_seeds().len();
                    let total = s.header.shard.len(campaign.runs);
                    parts.push(format!(
                        "shard {k}/{count} ({}) has {} of {total} runs{}",
                        s.path.display(),
                        total - left as u64,
                        if s.partial_tail { ", killed while writing one" } else { "" }
                    ));
                }
                Some(_) => {}
            }
        }
        if !not_given.is_empty() {
            let list: Vec<String> = not_given.iter().take(SHOWN).map(u64::to_string).collect();
            let more = not_given.len().saturating_sub(SHOWN);
            parts.insert(
                0,
                format!(
                    "shard{} {} of {count} not given{}",
                    if not_given.len() > 1 { "s" } else { "" },
                    list.join(", "),
                    if more > 0 { format!(" (and {more} more)") } else { String::new() }
                ),
            );
        }
        if parts.len() > SHOWN {
            let more = parts.len() - SHOWN;
            parts.truncate(SHOWN);
            parts.push(format!("and {more} more shards unfinished"));
        }
    } else {
        let done: BTreeSet<u64> =
            shards.iter().flat_map(|s| s.records.iter().map(|r| r.report.seed)).collect();
        let seeds: Vec<String> = (0..campaign.runs)
            .map(|k| campaign.seed_base + k)
            .filter(|s| !done.contains(s))
            .take(SHOWN)
            .map(|s| s.to_string())
            .collect();
        parts.push(format!("seeds {}…", seeds.join(", ")));
    }
    parts.join("; ")
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::mission::Outcome;

    #[test]
    fn shard_specs_parse_and_refuse_what_is_not_a_shard() {
        assert_eq!("3/10".parse::<Shard>().unwrap(), Shard::new(3, 10).unwrap());
        assert_eq!("1/1".parse::<Shard>().unwrap(), Shard::WHOLE);
        for bad in ["", "3", "3/", "/3", "a/3", "3/b", "+1/3", "1/3/4", " 1/3", "1.0/3", "-1/3"] {
            assert!(matches!(bad.parse::<Shard>(), Err(ShardSpecError::Syntax(_))), "{bad}");
        }
        assert_eq!("0/3".parse::<Shard>(), Err(ShardSpecError::Index("0/3".into())));
        assert_eq!("4/3".parse::<Shard>(), Err(ShardSpecError::Index("4/3".into())));
        assert_eq!("0/0".parse::<Shard>(), Err(ShardSpecError::Count("0/0".into())));
        assert_eq!("1/0".parse::<Shard>(), Err(ShardSpecError::Count("1/0".into())));
        assert!(matches!("1/1000001".parse::<Shard>(), Err(ShardSpecError::Count(_))));
        assert!(matches!(
            "1/99999999999999999999".parse::<Shard>(),
            Err(ShardSpecError::Syntax(_))
        ));
        assert_eq!(Shard::new(2, 7).unwrap().to_string(), "2/7");
    }

    #[test]
    fn every_cut_gives_each_run_to_exactly_one_shard() {
        for runs in [1, 2, 9, 10, 11, 100] {
            for n in 1..=12 {
                let mut owner = vec![0; runs as usize];
                for k in 1..=n {
                    let s = Shard::new(k, n).unwrap();
                    let mine: Vec<u64> = s.runs(runs).collect();
                    assert_eq!(mine.len() as u64, s.len(runs), "{s} of {runs}");
                    for r in mine {
                        assert!(s.contains(r));
                        owner[r as usize] += 1;
                    }
                }
                assert!(owner.iter().all(|c| *c == 1), "{runs} runs cut in {n}: {owner:?}");
            }
        }
        // K of N is K and K + N of 2N.
        let (a, b, c) =
            (Shard::new(2, 3).unwrap(), Shard::new(2, 6).unwrap(), Shard::new(5, 6).unwrap());
        let mut halves: Vec<u64> = b.runs(50).chain(c.runs(50)).collect();
        halves.sort_unstable();
        assert_eq!(halves, a.runs(50).collect::<Vec<_>>());
    }

    #[test]
    fn overlap_is_found_exactly_when_two_shards_share_a_run() {
        for runs in [3, 7, 30] {
            for (n1, n2) in [(1, 3), (2, 3), (2, 4), (3, 3), (4, 6), (5, 7)] {
                for k1 in 1..=n1 {
                    for k2 in 1..=n2 {
                        let (a, b) = (Shard::new(k1, n1).unwrap(), Shard::new(k2, n2).unwrap());
                        let brute = (0..runs).find(|r| a.contains(*r) && b.contains(*r));
                        assert_eq!(a.overlap(b, runs), brute, "{a} {b} of {runs}");
                    }
                }
            }
        }
    }

    fn campaign(runs: u64) -> CampaignId {
        CampaignId {
            profile: Profile::Default,
            seed_base: 1000,
            runs,
            config_toml: "[a]\nx = 1\n".into(),
            airside_version: "test".into(),
            model_spread: 0.0,
        }
    }

    fn record(seed: u64) -> RunRecord {
        let (_, conditions) = crate::campaign::draw_run(
            &crate::config::AirsideConfig::defaults().unwrap(),
            Profile::Default,
            seed,
            0.0,
        );
        RunRecord {
            report: LandingReport {
                seed,
                outcome: if seed.is_multiple_of(3) { Outcome::Aborted } else { Outcome::Landed },
                error_m: if seed.is_multiple_of(3) { f64::NAN } else { 0.01 * seed as f64 / 7.0 },
                time_s: 20.0 + seed as f64 / 3.0,
                touchdown_speed_mps: f64::INFINITY,
                max_tilt_deg: -0.0,
                steps: vec![],
                offset_m: [1.0 / 3.0, f64::NEG_INFINITY],
                prior_error_m: 1e-300,
                platform_estimate_error_m: f64::MIN_POSITIVE / 3.0,
                sim_time_s: 24.5,
                go_arounds: 0,
                budget: crate::mission::ErrorBudget::default(),
            },
            conditions,
        }
    }

    fn shard_of(dir: &Path, runs: u64, shard: Shard, seeds: impl Iterator<Item = u64>) -> PathBuf {
        std::fs::create_dir_all(dir).unwrap();
        let (mut w, kept) =
            ReportsWriter::open(dir, &Header::new(campaign(runs), shard), false).unwrap();
        assert!(kept.is_empty());
        for s in seeds {
            w.append(&record(s)).unwrap();
        }
        dir.to_path_buf()
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("airside-shard-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn bits(r: &RunRecord) -> Vec<u64> {
        let p = &r.report;
        [
            p.error_m,
            p.time_s,
            p.touchdown_speed_mps,
            p.max_tilt_deg,
            p.offset_m[0],
            p.offset_m[1],
            p.prior_error_m,
            p.platform_estimate_error_m,
            r.conditions.gps_jump_at_s,
            r.conditions.wind_from_deg,
        ]
        .iter()
        .map(|v| v.to_bits())
        .collect()
    }

    #[test]
    fn records_keep_every_bit_and_a_cut_off_tail_is_only_a_partial_record() {
        let d = tmp("bits");
        shard_of(&d, 10, Shard::WHOLE, 1000..1004);
        let r = read_reports(&d).unwrap();
        assert!(!r.partial_tail && !r.is_complete());
        assert_eq!(r.records.len(), 4);
        for (got, seed) in r.records.iter().zip(1000..) {
            assert_eq!(bits(got), bits(&record(seed)), "seed {seed}");
            assert_eq!(
                format!("{:?}", got.report.outcome),
                format!("{:?}", record(seed).report.outcome)
            );
        }
        assert_eq!(r.missing_seeds(), (1004..1010).collect::<Vec<_>>());
        // Cut the file anywhere inside its last record: the three before it stay.
        let bytes = std::fs::read(d.join(REPORTS_FILE)).unwrap();
        let path = d.join(REPORTS_FILE);
        let three = parse_reports(&path, &bytes).unwrap().complete_len as usize
            - encode(&path, &record(1003)).unwrap().len();
        for cut in three + 1..bytes.len() {
            let p = parse_reports(&path, &bytes[..cut]).unwrap();
            assert!(p.partial_tail, "cut at {cut}");
            assert_eq!(p.records.len(), 3);
            assert_eq!(p.complete_len as usize, three);
        }
        for cut in [0, 5] {
            assert!(matches!(
                parse_reports(&path, &bytes[..cut]),
                Err(ShardError::NoHeader { .. })
            ));
        }
        assert!(matches!(
            parse_reports(&path, b"not cbor at all"),
            Err(ShardError::NotReports { .. })
        ));
        // A damaged byte in the middle is an error naming the record, not a short file.
        let mut bad = bytes.clone();
        bad[three - 40..three].fill(0xff);
        assert!(matches!(
            parse_reports(&path, &bad),
            Err(ShardError::Corrupt { .. }) | Err(ShardError::ForeignSeed { .. })
        ));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_resumed_shard_keeps_its_complete_records_and_refuses_another_campaign() {
        let d = tmp("resume");
        let shard = Shard::new(2, 3).unwrap();
        shard_of(&d, 10, shard, [1001, 1004, 1007].into_iter());
        // Killed in the middle of writing the fourth record.
        let path = d.join(REPORTS_FILE);
        let mut bytes = std::fs::read(&path).unwrap();
        let extra = encode(&path, &record(1007)).unwrap();
        bytes.truncate(bytes.len() - extra.len() / 2);
        std::fs::write(&path, &bytes).unwrap();
        let header = Header::new(campaign(10), shard);
        {
            let (mut w, kept) = ReportsWriter::open(&d, &header, true).unwrap();
            assert_eq!(kept.iter().map(|r| r.report.seed).collect::<Vec<_>>(), [1001, 1004]);
            // Another process cannot write the same folder meanwhile.
            assert!(matches!(
                ReportsWriter::open(&d, &header, true),
                Err(ShardError::Locked { .. })
            ));
            w.append(&record(1007)).unwrap();
        }
        let r = read_reports(&d).unwrap();
        assert!(r.is_complete() && !r.partial_tail);
        assert_eq!(r.records.iter().map(|r| r.report.seed).collect::<Vec<_>>(), [1001, 1004, 1007]);
        // Another campaign or shard in the folder is refused, not mixed in.
        let mut other = campaign(10);
        other.seed_base = 2000;
        for h in [Header::new(other, shard), Header::new(campaign(10), Shard::new(1, 3).unwrap())] {
            let e = ReportsWriter::open(&d, &h, true).unwrap_err();
            assert!(matches!(e, ShardError::OtherCampaign { .. }), "{e}");
        }
        // Without --resume the folder starts again.
        let (_, kept) = ReportsWriter::open(&d, &header, false).unwrap();
        assert!(kept.is_empty());
        assert!(read_reports(&d).unwrap().records.is_empty());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn merge_gathers_disjoint_shards_in_seed_order_and_names_what_is_wrong() {
        let root = tmp("merge");
        let runs = 10;
        let cut = |k, n| Shard::new(k, n).unwrap();
        let full = |k, n| {
            let s = cut(k, n);
            let dir = root.join(format!("s{k}of{n}"));
            let seeds: Vec<u64> = s.runs(runs).map(|r| 1000 + r).collect();
            shard_of(&dir, runs, s, seeds.into_iter().rev())
        };
        let read = |dirs: &[PathBuf]| -> Vec<ShardReports> {
            dirs.iter().map(|d| read_reports(d).unwrap()).collect()
        };
        let (a, b, c) = (full(1, 3), full(2, 3), full(3, 3));
        let m = merge(&read(&[c.clone(), a.clone(), b.clone()])).unwrap();
        assert_eq!(
            m.records.iter().map(|r| r.report.seed).collect::<Vec<_>>(),
            (1000..1010).collect::<Vec<_>>()
        );
        for r in &m.records {
            assert_eq!(bits(r), bits(&record(r.report.seed)));
        }
        // Another cut of the same campaign merges to the same runs.
        let (d, e) = (full(1, 2), full(2, 2));
        let m2 = merge(&read(&[d.clone(), e])).unwrap();
        assert_eq!(
            m2.records.iter().map(bits).collect::<Vec<_>>(),
            m.records.iter().map(bits).collect::<Vec<_>>()
        );

        let err = |dirs: &[PathBuf]| merge(&read(dirs)).unwrap_err().to_string();
        let msg = err(&[a.clone(), b.clone()]);
        assert!(
            msg.contains("3 of 10 runs are missing") && msg.contains("shard 3 of 3 not given"),
            "{msg}"
        );
        let msg = err(&[a.clone(), a.clone(), b.clone(), c.clone()]);
        assert!(msg.contains("shard 1/3 is given twice"), "{msg}");
        let msg = err(&[a.clone(), b.clone(), c.clone(), d.clone()]);
        assert!(msg.contains("overlap: both hold seed 1000"), "{msg}");
        // An unfinished shard is named with what it has.
        let part = root.join("part");
        shard_of(&part, runs, cut(3, 3), [1002].into_iter());
        let msg = err(&[a.clone(), b.clone(), part]);
        assert!(msg.contains("shard 3/3") && msg.contains("has 1 of 3 runs"), "{msg}");
        // Shards of other campaigns are refused with what differs.
        let other = root.join("other");
        std::fs::create_dir_all(&other).unwrap();
        let mut id = campaign(runs);
        id.profile = Profile::Windy;
        drop(ReportsWriter::open(&other, &Header::new(id, cut(3, 3)), false).unwrap());
        let msg = err(&[a.clone(), b.clone(), other.clone()]);
        assert!(msg.contains("not of one campaign: profile default against windy"), "{msg}");
        let mut id = campaign(runs);
        id.config_toml = "[a]\nx = 2\n".into();
        drop(ReportsWriter::open(&other, &Header::new(id, cut(3, 3)), false).unwrap());
        let msg = err(&[a, b, other]);
        assert!(msg.contains("configuration line 2: `x = 1` against `x = 2`"), "{msg}");
        std::fs::remove_dir_all(&root).unwrap();
    }
}
