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
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

mod spec;

pub use spec::{MAX_SHARDS, Shard, ShardSpecError};

use crate::campaign::{Conditions, Profile};
use crate::mission::LandingReport;

/// The file in a campaign's folder that holds its runs' reports.
pub const REPORTS_FILE: &str = "reports.cbor";

/// The first field of every reports file: what it is, and the version of its layout.
pub const FORMAT: &str = "heliland-campaign-reports/1";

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
mod tests;
