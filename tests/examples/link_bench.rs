//! Link benchmarks on loopback: telemetry latency (vehicle encode → station delivery), command
//! round trip, and 20 observers at the full telemetry rate. Prints a Markdown table.
//!
//! `cargo run -p heliland-tests --example link_bench [-- SECONDS]`

use std::future::Future;
use std::time::{Duration, Instant};

use anyhow::Context;
use heliland_tests::link::{serve, station};
use protocol::client::Client;
use protocol::msg::Command;

fn now_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() - 1) as f64 * p).round() as usize;
    v[i]
}

/// Collects (latency ms) of every telemetry sample a client receives for `secs`.
async fn collect(c: &Client, secs: f64) -> Vec<f64> {
    let mut rx = c.subscribe_telemetry();
    let mut out = Vec::new();
    let end = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    while let Ok(Ok(t)) = tokio::time::timeout_at(end, rx.recv()).await {
        out.push(now_us().saturating_sub(t.wall_time_us) as f64 / 1000.0);
    }
    out
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let secs: f64 =
        std::env::args().nth(1).map(|s| s.parse()).transpose().context("SECONDS")?.unwrap_or(10.0);
    let (server, dir) = serve("bench", 1.0, 7)?;
    let addr = server.local_addr();

    // 1. One station: telemetry latency.
    let one = station(addr, &dir, "bench-1")?;
    one.wait_connected(Duration::from_secs(10)).await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut lat = collect(&one, secs).await;
    let n1 = lat.len();
    let (l50, l99) = (pct(&mut lat, 0.5), pct(&mut lat, 0.99));

    // 2. Command round trip (hold, applied on the simulation thread).
    anyhow::ensure!(one.command(Command::TakeCommand).await?.is_accepted(), "take_command refused");
    let mut rtt = Vec::new();
    for _ in 0..200 {
        let t0 = Instant::now();
        let r = one.command(Command::Hold).await?;
        anyhow::ensure!(r.is_accepted(), "hold refused: {r:?}");
        rtt.push(t0.elapsed().as_secs_f64() * 1000.0);
    }
    let (c50, c99) = (pct(&mut rtt, 0.5), pct(&mut rtt, 0.99));
    one.close().await;

    // 3. Twenty observers at the full rate.
    let mut obs = Vec::new();
    for k in 0..20 {
        obs.push(station(addr, &dir, &format!("observer-{k}"))?);
    }
    for o in &obs {
        o.wait_connected(Duration::from_secs(10)).await?;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let sim0 = server.stats.sim_time_s();
    let w0 = Instant::now();
    let results = futures_join(&obs, secs).await;
    let sim_rate = (server.stats.sim_time_s() - sim0) / w0.elapsed().as_secs_f64();
    let mut all: Vec<f64> = results.iter().flatten().copied().collect();
    let min_rate = results.iter().map(|r| r.len() as f64 / secs).fold(f64::INFINITY, f64::min);
    let (o50, o99) = (pct(&mut all, 0.5), pct(&mut all, 0.99));
    for o in obs {
        o.close().await;
    }
    server.shutdown().await;

    println!("| measurement | samples | p50 | p99 |");
    println!("| --- | ---: | ---: | ---: |");
    println!("| telemetry latency, 1 station | {n1} | {l50:.2} ms | {l99:.2} ms |");
    println!("| command round trip (`hold`) | {} | {c50:.2} ms | {c99:.2} ms |", rtt.len());
    println!("| telemetry latency, 20 observers | {} | {o50:.2} ms | {o99:.2} ms |", all.len());
    println!();
    println!(
        "20 observers: slowest station received {min_rate:.1} samples/s (nominal {}); simulation ran at {sim_rate:.3}x real time meanwhile.",
        protocol::TELEMETRY_RATE_HZ
    );
    Ok(())
}

async fn futures_join(obs: &[Client], secs: f64) -> Vec<Vec<f64>> {
    let mut set = Vec::new();
    for o in obs {
        set.push(collect(o, secs));
    }
    let mut out = Vec::new();
    // Poll all collectors concurrently.
    let joined = tokio_join_all(set).await;
    out.extend(joined);
    out
}

async fn tokio_join_all<F: Future<Output = Vec<f64>>>(futs: Vec<F>) -> Vec<Vec<f64>> {
    let mut pinned: Vec<std::pin::Pin<Box<F>>> = futs.into_iter().map(Box::pin).collect();
    let mut done: Vec<Option<Vec<f64>>> = vec![None; pinned.len()];
    std::future::poll_fn(|cx| {
        let mut pending = false;
        for (i, f) in pinned.iter_mut().enumerate() {
            if done[i].is_none() {
                match f.as_mut().poll(cx) {
                    std::task::Poll::Ready(v) => done[i] = Some(v),
                    std::task::Poll::Pending => pending = true,
                }
            }
        }
        if pending { std::task::Poll::Pending } else { std::task::Poll::Ready(()) }
    })
    .await;
    done.into_iter().map(Option::unwrap_or_default).collect()
}
