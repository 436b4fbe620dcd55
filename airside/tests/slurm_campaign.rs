//! A campaign through a real Slurm instance (issue 21): a private single-node cluster
//! (`scripts/slurm-local.sh`: munged, slurmctld and slurmd with a generated configuration), 9
//! landings in 3 shards through `scripts/slurm-campaign.sh`, shard 2 killed on the way (in its
//! first run and again in the launcher's retry, so the retries run out), the campaign resumed,
//! merged by its merge job, and compared byte for byte with the same campaign flown on one
//! machine. The finished shards are never flown again and no run is counted twice.
//!
//! Skipped, saying so, where Slurm cannot be run: its daemons not installed (`scripts/setup.sh`
//! installs Debian's slurmctld, slurmd, slurm-client and munge) or not root (slurmd runs jobs as
//! their users).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const RUNS: usize = 9;

fn scripts() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts")
}

fn missing_tools() -> Vec<&'static str> {
    ["munged", "mungekey", "slurmctld", "slurmd", "sbatch", "squeue", "scancel", "sbcast"]
        .into_iter()
        .filter(|t| {
            Command::new("sh")
                .args(["-c", &format!("command -v {t}")])
                .output()
                .map_or(true, |o| !o.status.success())
        })
        .collect()
}

fn is_root() -> bool {
    Command::new("id").arg("-u").output().is_ok_and(|o| o.stdout.starts_with(b"0\n"))
}

/// The private cluster; dropping it cancels its jobs and stops its daemons.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let out = Command::new("bash")
            .arg(scripts().join("slurm-local.sh"))
            .arg("start")
            .arg(dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "slurm-local.sh start: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::create_dir_all(dir.join("node-tmp")).unwrap();
        Cluster { dir: dir.to_path_buf(), conf: dir.join("slurm.conf") }
    }

    /// A command on this cluster. Its jobs inherit the environment: TMPDIR puts the copies
    /// that the shards `sbcast` to their node (left behind by a killed shard) under the test's
    /// folder.
    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf).env("TMPDIR", self.dir.join("node-tmp"));
        c
    }

    fn run(&self, program: &str, args: &[&str]) -> String {
        let out = self.cmd(program).args(args).output().unwrap();
        assert!(
            out.status.success(),
            "{program} {args:?}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// Whether the job has left the queue (finished, failed or killed).
    fn gone(&self, job: &str) -> bool {
        self.cmd("squeue")
            .args(["-h", "-j", job, "-o", "%T"])
            .output()
            .map_or(true, |o| !o.status.success() || o.stdout.iter().all(u8::is_ascii_whitespace))
    }

    fn launcher(&self, args: &[&str]) -> String {
        let script = scripts().join("slurm-campaign.sh");
        let mut all = vec![script.to_str().unwrap()];
        all.extend_from_slice(args);
        self.run("bash", &all)
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = self.cmd("scancel").args(["--user", "root"]).output();
        let _ = Command::new("bash")
            .arg(scripts().join("slurm-local.sh"))
            .arg("stop")
            .arg(&self.dir)
            .output();
    }
}

/// Polls `probe` until it gives a value (every 50 ms, for at most `limit`), so the test waits
/// as long as a loaded machine needs and no longer.
fn wait_for<T>(what: &str, limit: Duration, mut probe: impl FnMut() -> Option<T>) -> T {
    let t0 = Instant::now();
    loop {
        if let Some(v) = probe() {
            return v;
        }
        assert!(t0.elapsed() < limit, "waited {limit:?} for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn records(dir: &Path) -> usize {
    airside::shard::read_reports(dir).map_or(0, |r| r.records.len())
}

/// The array job of the launcher's attempt `attempt` in `launcher.log`, once it is there: the
/// last submission with that attempt number.
fn array_job(camp: &Path, attempt: u32) -> Option<String> {
    let log = std::fs::read_to_string(camp.join("launcher.log")).ok()?;
    let key = format!("attempt {attempt}: array job ");
    log.lines().rev().find_map(|l| {
        l.split_once(&key).map(|(_, rest)| rest.split(' ').next().unwrap().to_string())
    })
}

fn log_has(camp: &Path, needle: &str) -> Option<String> {
    let log = std::fs::read_to_string(camp.join("launcher.log")).ok()?;
    log.contains(needle).then_some(log)
}

fn shard_logs(camp: &Path, k: u32) -> Vec<String> {
    let mut logs: Vec<(PathBuf, String)> = std::fs::read_dir(camp.join("logs"))
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.file_name().unwrap().to_str().unwrap().starts_with(&format!("shard-{k}-job")))
        .map(|p| (p.clone(), std::fs::read_to_string(&p).unwrap()))
        .collect();
    // Job ids grow: the order they ran in.
    logs.sort_by_key(|(p, _)| {
        let n = p.file_name().unwrap().to_str().unwrap().to_string();
        n.trim_start_matches(&format!("shard-{k}-job"))
            .trim_end_matches(".out")
            .parse::<u64>()
            .unwrap()
    });
    logs.into_iter().map(|(_, t)| t).collect()
}

#[test]
fn a_sharded_campaign_through_slurm_survives_killed_shards_and_equals_one_machine() {
    let missing = missing_tools();
    if !missing.is_empty() {
        eprintln!(
            "skipped: Slurm is not installed here ({} missing; bash scripts/setup.sh installs it)",
            missing.join(", ")
        );
        return;
    }
    if !is_root() {
        eprintln!("skipped: a private Slurm instance needs root (slurmd)");
        return;
    }
    let limit = Duration::from_secs(900);
    let root = std::env::temp_dir().join(format!("heliland-slurm-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let bin = env!("CARGO_BIN_EXE_airside");
    let (one, camp) = (root.join("one"), root.join("camp"));
    let runs = RUNS.to_string();

    let out = Command::new(bin)
        .args(["campaign", "--runs", &runs, "--seed-base", "1000", "--jobs", "2", "--out"])
        .arg(&one)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let cluster = Cluster::start(&root.join("slurm"));
    let c = camp.to_str().unwrap();
    cluster.launcher(&[
        "submit",
        "--dir",
        c,
        "--runs",
        &runs,
        "--shards",
        "3",
        "--seed-base",
        "1000",
        "--bin",
        bin,
        "--retries",
        "1",
    ]);
    let shard2 = camp.join("shards/2");

    // Kill shard 2 once it has finished a run: the merge job resubmits it (attempt 1).
    let first = array_job(&camp, 0).expect("the launcher logs its array job");
    wait_for("shard 2's first run", limit, || (records(&shard2) >= 1).then_some(()));
    let task = format!("{first}_2");
    cluster.run("scancel", &["--signal=KILL", "--full", &task]);
    wait_for("the killed shard to leave the queue", limit, || cluster.gone(&task).then_some(()));
    // Its retry waits for the whole first array (shards 1 and 3 too): this count is final.
    let after_first_kill = records(&shard2);
    assert!(
        (1..3).contains(&after_first_kill),
        "shard 2 killed before its end: {after_first_kill}"
    );
    let retry = wait_for("the retry of shard 2", limit, || array_job(&camp, 1));
    let log = log_has(&camp, "").unwrap();
    assert!(log.contains("attempt 0: shards 2 did not finish; resubmitting"), "{log}");
    assert!(log.contains(&format!("attempt 1: array job {retry} for shards 2;")), "{log}");

    // Kill it again in the retry, after one more run if it lacks two: the retries are spent.
    let target = (after_first_kill + 1).min(2);
    wait_for("shard 2's next run", limit, || (records(&shard2) >= target).then_some(()));
    cluster.run("scancel", &["--signal=KILL", "--full", &format!("{retry}_2")]);
    let log = wait_for("the retries to run out", limit, || {
        log_has(&camp, "failed: shards 2 did not finish")
    });
    assert!(log.contains("resume with: scripts/slurm-campaign.sh submit --dir"), "{log}");
    let before_resume = records(&shard2);
    assert!(before_resume < 3, "shard 2 killed before its end: {before_resume}");
    assert_eq!(records(&camp.join("shards/1")), 3);
    assert_eq!(records(&camp.join("shards/3")), 3);

    // Resume: only shard 2 is submitted, and it flies only the runs it lacks.
    let resumed = cluster.launcher(&["submit", "--dir", c]);
    assert!(resumed.contains("for shards 2;"), "{resumed}");
    let log = wait_for("the merge", limit, || log_has(&camp, "merged into"));
    assert!(!log.contains("failed: shards 1") && !log.contains("failed: shards 3"), "{log}");

    for f in ["runs.csv", "summary.json", "scatter.png", "reports.cbor"] {
        let a = std::fs::read(one.join(f)).unwrap();
        let b = std::fs::read(camp.join("merged").join(f)).unwrap();
        assert!(a == b, "{f}: the merged campaign differs from the one-machine campaign");
    }
    let csv = std::fs::read_to_string(camp.join("merged/runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), RUNS + 1, "{csv}");

    // Shards 1 and 3 ran once; shard 2 three times, each going on from the runs kept before.
    assert_eq!(shard_logs(&camp, 1).len(), 1);
    assert_eq!(shard_logs(&camp, 3).len(), 1);
    let logs = shard_logs(&camp, 2);
    // (The retry has no log if it was killed before it started: only when the first kill came
    // after two runs.)
    assert!(logs.len() == 3 || (logs.len() == 2 && after_first_kill == 2), "{logs:#?}");
    if logs.len() == 3 {
        let l = &logs[1];
        assert!(l.contains(&format!("{after_first_kill} of 3 runs already done")), "{l}");
    }
    let last = logs.last().unwrap();
    assert!(last.contains(&format!("{before_resume} of 3 runs already done")), "{last}");
    assert!(logs.iter().all(|l| !l.contains("sbcast failed")), "shipped with sbcast: {logs:#?}");
    let shard = airside::shard::read_reports(&shard2).unwrap();
    assert!(shard.is_complete() && !shard.partial_tail);

    let status = cluster.launcher(&["status", c]);
    assert!(status.contains(&format!("done         {RUNS}/{RUNS}")), "{status}");
    drop(cluster);
    std::fs::remove_dir_all(&root).unwrap();
}
