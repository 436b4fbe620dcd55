//! The simulation thread: steps the vehicle in real time × K, applies the stations' commands
//! through the adapter, and publishes telemetry, events and camera frames.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use protocol::codec::encode_frame;
use protocol::msg::{
    Command, CommandRequest, CommandResult, EventKind, FEATURE_PILOT, FEATURE_TAKE_OFF, Message,
    RejectCode, Welcome,
};
use protocol::session::{Authority, CommandLedger, PilotFilter, PilotVerdict, Verdict};
use tokio::sync::mpsc;

use crate::link::adapter::{Adapter, LandingHooks};
use crate::runtime::Vehicle;

use super::shared::*;

pub(super) struct ConnInfo {
    pub(super) station: u64,
    pub(super) reply: mpsc::UnboundedSender<FromSim>,
}

pub(super) struct SimLoop<H> {
    pub(super) vehicle: Vehicle,
    pub(super) adapter: Adapter<H>,
    pub(super) opts: ServeOptions,
    pub(super) inbox: std::sync::mpsc::Receiver<ToSim>,
    pub(super) shared: Arc<Shared>,
    pub(super) conns: HashMap<u64, ConnInfo>,
    pub(super) ledger: CommandLedger,
    pub(super) authority: Authority,
    pub(super) pilot: PilotFilter,
    pub(super) stop: Arc<AtomicBool>,
}

pub(super) fn wall_time_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

impl<H: LandingHooks> SimLoop<H> {
    pub(super) fn run(mut self) {
        let dt_s = self.vehicle.world().dt_s();
        let start = std::time::Instant::now();
        let mut sim_base_s = self.vehicle.time_s();
        let mut wall_base = start;
        let tel_period = Duration::from_secs_f64(1.0 / self.opts.telemetry_rate_hz.max(0.1));
        let cam_period = Duration::from_secs_f64(1.0 / self.opts.camera_rate_hz.max(0.01));
        let mut next_tel = start;
        let mut next_cam = start;
        // At most this much simulated time per pass, so requests and telemetry keep flowing.
        let max_steps_per_pass = ((0.05 * self.opts.speed) / dt_s).ceil().max(1.0) as u64;
        while !self.stop.load(Ordering::Relaxed) {
            let now = std::time::Instant::now();
            let target_s = sim_base_s + (now - wall_base).as_secs_f64() * self.opts.speed;
            let due = ((target_s - self.vehicle.time_s()) / dt_s).floor().max(0.0) as u64;
            if due > 10 * max_steps_per_pass {
                // Too far behind (slow machine): let simulated time slip instead of racing.
                sim_base_s = self.vehicle.time_s();
                wall_base = now;
            }
            for _ in 0..due.min(max_steps_per_pass) {
                self.vehicle.step();
                let events = self.vehicle.drain_events();
                self.adapter.after_step(&self.vehicle, &events);
            }
            self.shared.stats.ticks.fetch_add(due.min(max_steps_per_pass), Ordering::Relaxed);
            self.shared
                .stats
                .sim_time_bits
                .store(self.vehicle.time_s().to_bits(), Ordering::Relaxed);

            while let Ok(m) = self.inbox.try_recv() {
                self.on_message(m);
            }

            let now = std::time::Instant::now();
            if now >= next_tel {
                next_tel = (next_tel + tel_period).max(now);
                self.publish_telemetry();
            }
            if now >= next_cam {
                next_cam = (next_cam + cam_period).max(now);
                if let Some(f) = self.adapter.hooks_mut().camera_frame(&self.vehicle)
                    && let Ok(b) = encode_frame(&Message::CameraFrame(f))
                {
                    let _ = self.shared.camera.send(Arc::new(b));
                }
            }
            if due <= max_steps_per_pass {
                std::thread::sleep(Duration::from_micros(500));
            }
        }
    }

    pub(super) fn stations(&self) -> u32 {
        self.conns.len() as u32
    }

    /// Sends the vehicle's events so far (those of the steps, and those the commands, the
    /// pilot's switch or a failsafe caused since), in the order they happened.
    pub(super) fn send_events(&mut self) {
        let events = self.vehicle.drain_events();
        self.adapter.queue_events(&events);
        for e in self.adapter.events() {
            let _ = self.shared.events.send(e);
        }
    }

    /// An event of the server's own (failsafe, commander). The caller sends the vehicle's
    /// events first, so the stream stays in the order things happened.
    pub(super) fn send_server_event(&mut self, kind: EventKind) {
        let e = self.adapter.make_event(&self.vehicle, kind);
        let _ = self.shared.events.send(e);
    }

    pub(super) fn publish_telemetry(&mut self) {
        // Before the telemetry that shows what they did.
        self.send_events();
        let mut t = self.adapter.telemetry(
            &self.vehicle,
            self.authority.commander(),
            self.stations(),
            wall_time_us(),
        );
        t.mavlink = self.shared.mavlink_report().map(|mut m| {
            // Authority is the server's: the endpoint knows its peers, not who commands.
            for p in &mut m.peers {
                p.commander = t.commander == Some(p.station_id);
            }
            m
        });
        match encode_frame(&Message::Telemetry(Box::new(t))) {
            Ok(b) => {
                let _ = self.shared.telemetry.send(Arc::new(b));
                self.shared.stats.telemetry_sent.fetch_add(1, Ordering::Relaxed);
            }
            Err(e) => eprintln!("airside: telemetry not sent: {e}"),
        }
    }

    pub(super) fn station_connected(&self, station: u64) -> bool {
        self.conns.values().any(|c| c.station == station)
    }

    pub(super) fn on_message(&mut self, m: ToSim) {
        match m {
            ToSim::Hello { conn, station, reply } => {
                let w = Welcome {
                    version: protocol::PROTOCOL_VERSION,
                    vehicle_name: self.opts.vehicle_name.clone(),
                    simulated: true,
                    commander: self.authority.commander(),
                    last_command_id: self.ledger.highest(station),
                    features: vec![FEATURE_PILOT.into(), FEATURE_TAKE_OFF.into()],
                    camera: self.opts.camera.clone(),
                    platform: self.opts.platform.clone(),
                    airframe: self.opts.airframe.clone(),
                };
                let _ = reply.send(FromSim::Welcome(Box::new(w)));
                self.conns.insert(conn, ConnInfo { station, reply });
            }
            ToSim::Command { conn, station, req } => {
                let result = self.on_command(station, req);
                if let Some(c) = self.conns.get(&conn) {
                    let _ = c.reply.send(FromSim::Result(result));
                }
            }
            ToSim::Pilot { station, sample } => {
                // Received now: the vehicle times staleness from this moment (vehicle time).
                let counter = match self.pilot.check(station, &sample, &self.authority) {
                    PilotVerdict::Use => {
                        self.adapter.pilot(&mut self.vehicle, sample.sticks, sample.manual);
                        &self.shared.stats.pilot_used
                    }
                    PilotVerdict::OutOfOrder => &self.shared.stats.pilot_out_of_order,
                    PilotVerdict::NotCommander => &self.shared.stats.pilot_not_commander,
                };
                counter.fetch_add(1, Ordering::Relaxed);
            }
            ToSim::Configure { station, token, change, reply } => {
                let result = match self.authority.commander() {
                    Some(h) if h != station && self.station_connected(h) => {
                        Err(format!("station {h:016x} holds command"))
                    }
                    _ => {
                        let FlightConfigChange { landing, takeoff } = *change;
                        self.vehicle.set_landing_takeoff_config(landing, takeoff);
                        Ok(())
                    }
                };
                let _ = reply.send((token, result));
            }
            ToSim::Gone { conn } => {
                let Some(info) = self.conns.remove(&conn) else { return };
                if self.authority.commander() == Some(info.station)
                    && !self.station_connected(info.station)
                {
                    // What happened before the link was lost, then the failsafe, then (at the
                    // next send) what the failsafe made the vehicle do.
                    self.send_events();
                    let action = self.adapter.failsafe(&mut self.vehicle, self.opts.failsafe);
                    self.shared.stats.failsafes.fetch_add(1, Ordering::Relaxed);
                    self.send_server_event(EventKind::Failsafe { action });
                }
            }
        }
    }

    pub(super) fn on_command(&mut self, station: u64, req: CommandRequest) -> CommandResult {
        match self.ledger.check(station, req.id) {
            Verdict::Duplicate(r) => return r,
            Verdict::Stale => {
                return CommandResult::rejected(
                    req.id,
                    RejectCode::StaleId,
                    "command id older than the remembered window; not applied",
                );
            }
            Verdict::Fresh => {}
        }
        let id = req.id;
        let mut authority_changed = false;
        let result = match &req.command {
            Command::TakeCommand => {
                let holder_connected =
                    self.authority.commander().is_some_and(|h| self.station_connected(h));
                match self.authority.take(station, holder_connected) {
                    Ok(changed) => {
                        authority_changed = changed;
                        CommandResult::accepted(id)
                    }
                    Err(why) => {
                        CommandResult::rejected(id, RejectCode::NotCommander, why.to_string())
                    }
                }
            }
            Command::ReleaseCommand => match self.authority.release(station) {
                Ok(changed) => {
                    authority_changed = changed;
                    CommandResult::accepted(id)
                }
                Err(why) => CommandResult::rejected(id, RejectCode::NotCommander, why.to_string()),
            },
            c if !self.authority.allows(station) => CommandResult::rejected(
                id,
                RejectCode::NotCommander,
                match self.authority.commander() {
                    Some(h) => format!("station {h:016x} holds command"),
                    None => format!("send take_command before `{c:?}`"),
                },
            ),
            c => match self.adapter.apply(&mut self.vehicle, c) {
                Ok(()) => {
                    if let Ok(mut a) = self.shared.stats.applied.lock() {
                        a.push(Applied {
                            station,
                            id,
                            command: c.clone(),
                            time_s: self.vehicle.time_s(),
                        });
                    }
                    CommandResult::accepted(id)
                }
                Err((code, why)) => CommandResult::rejected(id, code, why),
            },
        };
        self.ledger.record(station, result.clone());
        if authority_changed {
            self.send_events();
            self.send_server_event(EventKind::CommanderChanged {
                commander: self.authority.commander(),
            });
        }
        result
    }
}
