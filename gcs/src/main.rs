//! The ground control station binary. The station proper (egui/eframe with a wgpu 3D view) is
//! built on the link; until then this prints what to run instead.

fn main() -> anyhow::Result<()> {
    println!(
        "gcs {} (protocol v{}): the station is not built yet; fly headless with `airside fly`",
        env!("CARGO_PKG_VERSION"),
        protocol::PROTOCOL_VERSION
    );
    Ok(())
}
