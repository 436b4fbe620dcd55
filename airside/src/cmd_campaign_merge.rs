//! `airside campaign merge DIR... --out DIR`: the shards of a campaign (each flown by `airside
//! campaign --shard K/N`) joined into the `runs.csv`, `summary.json`, `scatter.png` and
//! `reports.cbor` one machine would have written, byte for byte: the runs are read whole from the
//! shards' `reports.cbor` and written by the one-machine campaign's own
//! [`write_outputs`](crate::cmd_campaign_output::write_outputs), so the statistics are those of the
//! merged runs and a column added to the reports reaches the merge without a change here.

use std::path::PathBuf;

use airside::exit::{Failure, Status};
use airside::shard::{Shard, merge, read_reports};
use anyhow::Context;
use clap::Args;

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shards' folders (their --out), in any order.
    #[arg(required = true, value_name = "DIR")]
    shards: Vec<PathBuf>,
    /// Folder for the merged campaign (created; must not be one of the shards).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: &MergeArgs) -> anyhow::Result<()> {
    let mut shards = Vec::with_capacity(a.shards.len());
    for dir in &a.shards {
        // The shards are the command's input: a folder that is not one is bad input (status 2).
        shards.push(read_reports(dir).with_context(|| {
            Failure::new(Status::BadInput, format!("reading shard {}", dir.display()))
        })?);
    }
    let merged =
        merge(&shards).with_context(|| Failure::new(Status::BadInput, "merging the shards"))?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let out = std::fs::canonicalize(&a.out)?;
    for dir in &a.shards {
        anyhow::ensure!(
            std::fs::canonicalize(dir).is_ok_and(|d| d != out),
            "--out {}: is one of the shards; give a folder of its own",
            a.out.display()
        );
    }
    let c = &merged.campaign;
    let s = crate::cmd_campaign_output::write_outputs(&a.out, &merged.records, c, Shard::WHOLE)?;
    println!(
        "{} landings, profile {:?}, seeds {}..{}, merged from {} shards",
        s.runs,
        c.profile,
        c.seed_base,
        c.seed_base + c.runs - 1,
        shards.len()
    );
    crate::cmd_campaign_output::print_summary(&s, None);
    println!(
        "  written: {}, {}, {}, {}",
        a.out.join("runs.csv").display(),
        a.out.join("summary.json").display(),
        a.out.join("scatter.png").display(),
        a.out.join(airside::shard::REPORTS_FILE).display()
    );
    Ok(())
}
