//! Tests of `shard`.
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
    assert!(matches!("1/99999999999999999999".parse::<Shard>(), Err(ShardSpecError::Syntax(_))));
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
            deck: crate::mission::DeckScore::default(),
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
        assert!(matches!(parse_reports(&path, &bytes[..cut]), Err(ShardError::NoHeader { .. })));
    }
    assert!(matches!(parse_reports(&path, b"not cbor at all"), Err(ShardError::NotReports { .. })));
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
        assert!(matches!(ReportsWriter::open(&d, &header, true), Err(ShardError::Locked { .. })));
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
