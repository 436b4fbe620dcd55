//! The station against its embedded simulated vehicle over loopback QUIC, driven through
//! egui_kittest: the link thread connects, telemetry fills the panels, the station takes
//! command, and a Go to pressed in the window comes back accepted. The UI only ever polls its
//! inbox, so every step of the harness returns at once whatever the network does.

// The embedded simulated vehicle (or airside's server) is only in a station built with it.
#![cfg(feature = "embedded")]

use std::sync::Arc;
use std::time::{Duration, Instant};

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use gcs::app::StationApp;
use gcs::channels::channels;
use gcs::link::{LinkSetup, spawn_link};
use gcs::scene::pattern::Pattern;

fn step_until(harness: &mut Harness<'_, StationApp>, what: &str, ok: impl Fn(&StationApp) -> bool) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while !ok(harness.state()) {
        let t = Instant::now();
        harness.step();
        assert!(t.elapsed() < Duration::from_millis(500), "a frame took {:?}", t.elapsed());
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn go_to_through_the_window_is_accepted_by_the_embedded_vehicle() {
    let (handle, ends) = channels();
    let _link = spawn_link(
        LinkSetup::Embedded { seed: 3, speed: 1.0 },
        "kittest".into(),
        ends,
        Arc::new(|| {}),
    )
    .expect("link thread");
    let app = StationApp::new(handle, Ok(Pattern::fallback()), false);
    let mut harness =
        Harness::builder().with_size(eframe::egui::vec2(1400.0, 900.0)).build_ui_state(
            |ui, app: &mut StationApp| {
                app.logic(ui.ctx());
                app.show(ui);
            },
            app,
        );
    step_until(&mut harness, "telemetry", |a| a.station.latest.is_some());
    step_until(&mut harness, "command authority", |a| a.station.holds_command());
    harness.get_by_label("Go to").click();
    harness.step();
    step_until(&mut harness, "the go-to result", |a| {
        a.commands.sent.iter().any(|s| {
            matches!(&s.command, protocol::Command::GoTo { .. })
                && matches!(&s.state, gcs::panels::commands::CommandState::Done(_))
        })
    });
    harness.step();
    harness.run_steps(2);
    assert!(harness.query_all_by_label("accepted").count() >= 2, "take command and go to accepted");

    // Land needs a platform to land on: the prior first (until the vehicle has one, the panel
    // says so instead of offering Land), then Land, whose answer replaces "pending".
    harness.get_by_label("Set prior").click();
    harness.step();
    step_until(&mut harness, "a platform estimate", |a| {
        a.station.latest.as_ref().is_some_and(|t| t.state.platform_known)
    });
    harness.run_steps(2);
    harness.get_by_label("Land").click();
    harness.step();
    step_until(&mut harness, "the land result", |a| {
        a.commands.sent.iter().any(|s| {
            s.command == protocol::Command::SetMode { mode: protocol::ModeRequest::Landing }
                && matches!(&s.state, gcs::panels::commands::CommandState::Done(_))
        })
    });
    harness.run_steps(2);
    assert!(harness.query_by_label("pending…").is_none());
    let answered = harness.query_all_by_label_contains("refused").count()
        + harness.query_all_by_label("accepted").count();
    assert!(answered >= 3, "the land result is shown");
    assert!(harness.state().station.command_round_trip_s.is_some());
}

/// Commands reach the vehicle in the order the UI sent them (a platform prior before the Land
/// that needs it): the vehicle's command ids, which the session hands out as it sends, follow
/// the UI's tickets. Each result is awaited on a task of its own, which once let a later
/// command overtake an earlier one (`--land` then found no platform, one run in a few).
#[test]
fn commands_reach_the_vehicle_in_the_order_sent() {
    use gcs::channels::{Inbound, Outgoing};
    use protocol::client::LinkStatus;
    let (handle, ends) = channels();
    let _link = spawn_link(
        LinkSetup::Embedded { seed: 4, speed: 1.0 },
        "order".into(),
        ends,
        Arc::new(|| {}),
    )
    .expect("link thread");
    let deadline = Instant::now() + Duration::from_secs(30);
    let next = |what: &str| {
        let left = deadline.saturating_duration_since(Instant::now());
        handle.inbox.recv_timeout(left).unwrap_or_else(|e| panic!("waiting for {what}: {e}"))
    };
    while !matches!(next("the connection"), Inbound::Status(LinkStatus::Connected(_))) {}
    let n = 40u64;
    for ticket in 0..n {
        let command = protocol::Command::Hold;
        handle.commands.send(Outgoing { ticket, command }).expect("the link takes commands");
    }
    let mut ids = vec![0; n as usize];
    let mut got = 0;
    while got < n {
        if let Inbound::CommandResult { ticket, result } = next("the results") {
            ids[ticket as usize] = result.id;
            got += 1;
        }
    }
    assert!(ids.iter().all(|id| *id > 0), "every command reached the vehicle: {ids:?}");
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "ids in the order sent: {ids:?}");
}
