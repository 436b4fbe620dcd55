//! The session on a virtual clock: simulated latency, datagram loss and link outages, no sockets.

use std::time::{Duration, Instant};

use super::*;
use crate::PROTOCOL_VERSION;
use crate::codec::{ErrorCode, FrameDecoder, decode, encode, encode_frame};
use crate::msg::{
    Command, CommandRequest, CommandResult, Hello, Message, Outcome, PilotSticks, RejectCode,
    Welcome,
};

/// A tiny deterministic generator (the tests must not depend on the platform's randomness).
struct XorShift(u64);
impl XorShift {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The vehicle's side of the test: one server session, the ledger, what was applied.
struct FakeVehicle {
    session: ServerSession,
    ledger: CommandLedger,
    authority: Authority,
    applied: Vec<(u64, u64)>,
    pilots: Vec<PilotSticks>,
}

impl FakeVehicle {
    fn process(&mut self, now: Instant) {
        while let Some(ev) = self.session.poll_event() {
            match ev {
                ServerEvent::Hello(h) => {
                    let w = Welcome {
                        version: PROTOCOL_VERSION,
                        vehicle_name: "sim".into(),
                        simulated: true,
                        commander: self.authority.commander(),
                        last_command_id: self.ledger.highest(h.station_id),
                        features: Vec::new(),
                        camera: None,
                        platform: None,
                        airframe: None,
                    };
                    self.session.welcome(now, w);
                }
                ServerEvent::Command(req) => {
                    let station = self.session.station_id().unwrap();
                    let result = match self.ledger.check(station, req.id) {
                        Verdict::Duplicate(r) => r,
                        Verdict::Stale => {
                            CommandResult::rejected(req.id, RejectCode::StaleId, "stale")
                        }
                        Verdict::Fresh => {
                            self.applied.push((station, req.id));
                            let r = CommandResult::accepted(req.id);
                            self.ledger.record(station, r.clone());
                            r
                        }
                    };
                    self.session.send_result(result);
                }
                ServerEvent::Pilot(p) => self.pilots.push(p),
                ServerEvent::Closed(_) => {}
            }
        }
    }
}

/// Two endpoints joined by a link with latency, datagram loss and an on/off switch. Stream
/// bytes are reliable while the link is up (as QUIC streams are) and lost when it goes down.
struct Net {
    now: Instant,
    latency: Duration,
    datagram_loss: f64,
    up: bool,
    rng: XorShift,
    to_vehicle: Vec<(Instant, Transmit)>,
    to_station: Vec<(Instant, Transmit)>,
}

impl Net {
    fn new(latency_ms: u64, loss: f64) -> Self {
        Self {
            now: Instant::now(),
            latency: Duration::from_millis(latency_ms),
            datagram_loss: loss,
            up: true,
            rng: XorShift(0x9e37_79b9_7f4a_7c15),
            to_vehicle: Vec::new(),
            to_station: Vec::new(),
        }
    }

    fn carry(&mut self, t: Transmit, to_vehicle: bool) {
        if !self.up || (t.channel == Channel::Datagram && self.rng.unit() < self.datagram_loss) {
            return;
        }
        let at = self.now + self.latency;
        if to_vehicle { self.to_vehicle.push((at, t)) } else { self.to_station.push((at, t)) }
    }

    /// Advances the clock by `dt`, moving bytes and firing timers. Returns the station's events.
    fn step(
        &mut self,
        dt: Duration,
        st: &mut ClientSession,
        v: &mut FakeVehicle,
    ) -> Vec<ClientEvent> {
        self.now += dt;
        let now = self.now;
        if !self.up {
            self.to_vehicle.clear();
            self.to_station.clear();
        }
        let (due, rest): (Vec<_>, Vec<_>) =
            self.to_vehicle.drain(..).partition(|(at, _)| *at <= now);
        self.to_vehicle = rest;
        for (_, t) in due {
            match t.channel {
                Channel::Control => v.session.handle_control(now, &t.bytes),
                Channel::Datagram => v.session.handle_datagram(now, &t.bytes),
            }
        }
        let (due, rest): (Vec<_>, Vec<_>) =
            self.to_station.drain(..).partition(|(at, _)| *at <= now);
        self.to_station = rest;
        for (_, t) in due {
            match t.channel {
                Channel::Control => st.handle_control(now, &t.bytes),
                Channel::Datagram => st.handle_datagram(now, &t.bytes),
            }
        }
        st.handle_timeout(now);
        v.session.handle_timeout(now);
        v.process(now);
        while let Some(t) = st.poll_transmit() {
            self.carry(t, true);
        }
        while let Some(t) = v.session.poll_transmit() {
            self.carry(t, false);
        }
        let mut out = Vec::new();
        while let Some(e) = st.poll_event() {
            out.push(e);
        }
        out
    }
}

fn pair(net: &Net) -> (ClientSession, FakeVehicle) {
    let st = ClientSession::new(net.now, 42, "test", Timing::default());
    let v = FakeVehicle {
        session: ServerSession::new(net.now, Timing::default()),
        ledger: CommandLedger::new(64, 8),
        authority: Authority::default(),
        applied: Vec::new(),
        pilots: Vec::new(),
    };
    (st, v)
}

const TICK: Duration = Duration::from_millis(10);

#[test]
fn commands_over_latency_and_datagram_loss() {
    let mut net = Net::new(80, 0.3);
    let (mut st, mut v) = pair(&net);
    let mut results = Vec::new();
    let mut lost = Vec::new();
    let mut sent = Vec::new();
    for k in 0..3000 {
        if k % 100 == 50 {
            sent.push(st.command(net.now, Command::Hold));
        }
        for e in net.step(TICK, &mut st, &mut v) {
            match e {
                ClientEvent::CommandResult(r) => results.push(r),
                ClientEvent::LinkLost(e) => lost.push(e),
                _ => {}
            }
        }
    }
    assert!(lost.is_empty(), "30 % datagram loss must not lose the link: {lost:?}");
    assert_eq!(results.len(), sent.len());
    assert!(results.iter().all(|r| r.outcome == Outcome::Accepted && !r.duplicate));
    assert_eq!(v.applied.len(), sent.len());
    let rtt = st.rtt().unwrap();
    assert!(rtt >= Duration::from_millis(160) && rtt <= Duration::from_millis(200), "{rtt:?}");
}

#[test]
fn pilot_samples_travel_as_datagrams_in_order_and_keep_the_link_alive() {
    let mut net = Net::new(30, 0.2);
    let (mut st, mut v) = pair(&net);
    assert_eq!(st.pilot(net.now, [0.1, 0.0, 0.0, 0.0], true), None, "not connected: dropped");
    let mut sent = 0;
    for k in 0..500 {
        if st.is_established() && k % 2 == 0 {
            let x = f64::from(k) / 500.0;
            st.pilot(net.now, [x, -x, 0.0, 0.0], true).unwrap();
            sent += 1;
        }
        let ev = net.step(TICK, &mut st, &mut v);
        assert!(!ev.iter().any(|e| matches!(e, ClientEvent::LinkLost(_))), "{ev:?}");
    }
    // Datagrams are lossy (20 % here): most arrive, in increasing seq, none twice.
    assert!(v.pilots.len() > sent / 2 && v.pilots.len() <= sent, "{} of {sent}", v.pilots.len());
    assert!(v.pilots.windows(2).all(|w| w[0].seq < w[1].seq));
    assert!(v.pilots.iter().all(|p| p.manual));
}

#[test]
fn pilot_on_the_control_stream_is_a_violation() {
    let now = Instant::now();
    let mut s = ServerSession::new(now, Timing::default());
    let hello = Hello { version: PROTOCOL_VERSION, station_id: 3, station_name: "p".into() };
    s.handle_control(now, &encode_frame(&Message::Hello(hello)).unwrap());
    let p = PilotSticks { seq: 1, sticks: [0.0; 4], manual: true, sent_ms: 0 };
    s.handle_control(now, &encode_frame(&Message::Pilot(p)).unwrap());
    assert_eq!(s.close_reason().map(|e| e.code), Some(ErrorCode::ProtocolViolation));
}

#[test]
fn pilot_filter_takes_only_the_commanders_samples_in_order() {
    let mut f = PilotFilter::new();
    let mut a = Authority::default();
    let p = |seq| PilotSticks { seq, sticks: [0.2, 0.0, 0.0, 0.0], manual: true, sent_ms: seq };
    assert_eq!(f.check(7, &p(1), &a), PilotVerdict::NotCommander, "nobody holds command");
    a.take(7, false).unwrap();
    assert_eq!(f.check(8, &p(1), &a), PilotVerdict::NotCommander, "an observer does not fly");
    assert_eq!(f.check(7, &p(1), &a), PilotVerdict::Use);
    assert_eq!(f.check(7, &p(3), &a), PilotVerdict::Use);
    assert_eq!(f.check(7, &p(2), &a), PilotVerdict::OutOfOrder, "older than the last used");
    assert_eq!(f.check(7, &p(3), &a), PilotVerdict::OutOfOrder, "a repeat");
    assert_eq!(f.check(7, &p(4), &a), PilotVerdict::Use);
    assert_eq!((f.used, f.out_of_order, f.not_commander), (3, 2, 2));
}

#[test]
fn outage_is_detected_and_a_reconnect_never_applies_twice() {
    let mut net = Net::new(50, 0.0);
    let (mut st, mut v) = pair(&net);
    for _ in 0..50 {
        net.step(TICK, &mut st, &mut v);
    }
    assert!(st.is_established() && v.session.is_established());
    let id = st.command(net.now, Command::Hold);
    // The command reaches the vehicle (50 ms), then the link drops before the result returns.
    for _ in 0..7 {
        net.step(TICK, &mut st, &mut v);
    }
    assert_eq!(v.applied, vec![(42, id)]);
    net.up = false;
    let t_down = net.now;
    let (mut st_lost, mut v_lost) = (None, None);
    for _ in 0..300 {
        for e in net.step(TICK, &mut st, &mut v) {
            if let ClientEvent::LinkLost(e) = e {
                st_lost.get_or_insert((net.now - t_down, e.code));
            }
        }
        if v.session.is_closed() && v_lost.is_none() {
            v_lost = Some((net.now - t_down, v.session.close_reason().unwrap().code));
        }
    }
    let timeout = Timing::default().link_timeout;
    let (dt, code) = st_lost.unwrap();
    assert_eq!(code, ErrorCode::LinkTimeout);
    assert!(dt <= timeout + Duration::from_millis(300), "station noticed after {dt:?}");
    let (dt, code) = v_lost.unwrap();
    assert_eq!(code, ErrorCode::LinkTimeout);
    assert!(dt <= timeout + Duration::from_millis(300), "vehicle noticed after {dt:?}");
    assert_eq!(st.pending_commands(), 1);

    // Reconnect: a fresh server session, the same station session restarted.
    net.up = true;
    st.restart(net.now);
    v.session = ServerSession::new(net.now, Timing::default());
    let second = st.command(net.now, Command::Abort);
    let mut results = Vec::new();
    for _ in 0..100 {
        for e in net.step(TICK, &mut st, &mut v) {
            if let ClientEvent::CommandResult(r) = e {
                results.push(r);
            }
        }
    }
    assert_eq!(v.applied, vec![(42, id), (42, second)], "each id applied exactly once");
    let first = results.iter().find(|r| r.id == id).unwrap();
    assert!(first.duplicate && first.is_accepted());
    assert_eq!(results.len(), 2);
}

#[test]
fn retry_on_a_timer_is_deduplicated() {
    let mut net = Net::new(20, 0.0);
    let (mut st, mut v) = pair(&net);
    for _ in 0..20 {
        net.step(TICK, &mut st, &mut v);
    }
    let id = st.command(net.now, Command::Hold);
    // Make the vehicle deaf to the result path by never processing results: drop every
    // vehicle transmit for 3 s so the station retries on its timer (heartbeats lost too,
    // so keep it shorter than the link timeout by letting datagrams through).
    let mut retries_seen = 0;
    for _ in 0..300 {
        net.step(TICK, &mut st, &mut v);
        // Drop command results on their way back while counting them.
        let before = net.to_station.len();
        net.to_station.retain(|(_, t)| t.channel == Channel::Datagram);
        retries_seen += before - net.to_station.len();
    }
    assert!(retries_seen >= 2, "the station retried ({retries_seen} results dropped)");
    assert_eq!(v.applied, vec![(42, id)]);
}

#[test]
fn handshake_errors_close_with_their_codes() {
    let now = Instant::now();
    let cases: Vec<(Vec<u8>, ErrorCode)> = vec![
        (
            encode_frame(&Message::Hello(Hello {
                version: 99,
                station_id: 1,
                station_name: "x".into(),
            }))
            .unwrap(),
            ErrorCode::UnsupportedVersion,
        ),
        (
            encode_frame(&Message::Command(CommandRequest { id: 1, command: Command::Hold }))
                .unwrap(),
            ErrorCode::ProtocolViolation,
        ),
        (vec![0, 0, 0, 3, 0xff, 0xfe, 0xfd], ErrorCode::Malformed),
        (vec![0xff, 0xff, 0xff, 0xff], ErrorCode::FrameTooLarge),
    ];
    for (bytes, code) in cases {
        let mut s = ServerSession::new(now, Timing::default());
        s.handle_control(now, &bytes);
        assert_eq!(s.close_reason().map(|e| e.code), Some(code));
        assert!(matches!(s.poll_event(), Some(ServerEvent::Closed(_))));
    }
    let mut s = ServerSession::new(now, Timing::default());
    s.handle_control(now, &[0, 0, 0, 9, 1]);
    s.handle_control_finished(now);
    assert_eq!(s.close_reason().map(|e| e.code), Some(ErrorCode::TruncatedFrame));

    let mut s = ServerSession::new(now, Timing::default());
    let cmd = encode(&Message::Command(CommandRequest { id: 1, command: Command::Hold })).unwrap();
    s.handle_datagram(now, &cmd);
    assert_eq!(s.close_reason().map(|e| e.code), Some(ErrorCode::ProtocolViolation));

    let mut s = ServerSession::new(now, Timing::default());
    s.handle_timeout(now + Duration::from_secs(6));
    assert_eq!(s.close_reason().map(|e| e.code), Some(ErrorCode::HandshakeTimeout));
}

#[test]
fn commands_expire_when_never_connected() {
    let now = Instant::now();
    let mut st = ClientSession::new(now, 1, "x", Timing::default());
    let id = st.command(now, Command::Hold);
    st.handle_timeout(now + Duration::from_secs(31));
    let timeout = std::iter::from_fn(|| st.poll_event())
        .find_map(|e| match e {
            ClientEvent::CommandResult(r) => Some(r),
            _ => None,
        })
        .unwrap();
    assert_eq!((timeout.id, timeout.code), (id, Some(RejectCode::Timeout)));
}

#[test]
fn ledger_window_and_stale_ids() {
    let mut l = CommandLedger::new(4, 2);
    for id in 1..=10 {
        assert_eq!(l.check(7, id), Verdict::Fresh);
        l.record(7, CommandResult::accepted(id));
    }
    assert!(matches!(l.check(7, 10), Verdict::Duplicate(r) if r.duplicate));
    assert!(matches!(l.check(7, 7), Verdict::Duplicate(_)));
    assert_eq!(l.check(7, 6), Verdict::Stale);
    assert_eq!(l.check(7, 11), Verdict::Fresh);
    assert_eq!(l.highest(7), 10);
    l.record(8, CommandResult::accepted(1));
    l.record(9, CommandResult::accepted(1));
    assert_eq!(l.highest(7), 0, "the least recently used station is forgotten");
}

#[test]
fn authority_is_handed_over_explicitly() {
    let mut a = Authority::default();
    assert_eq!(a.take(1, false), Ok(true));
    assert!(a.take(2, true).is_err());
    assert!(a.release(2).is_err());
    assert_eq!(a.release(1), Ok(true));
    assert_eq!(a.take(2, false), Ok(true));
    assert_eq!(a.take(1, false), Ok(true), "a disconnected holder can be replaced");
    assert!(a.allows(1) && !a.allows(2));
}

mod fuzz {
    use proptest::prelude::*;

    use super::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

        #[test]
        fn arbitrary_bytes_never_panic(chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..300), 0..8)) {
            let now = Instant::now();
            let mut s = ServerSession::new(now, Timing::default());
            let mut c = ClientSession::new(now, 1, "f", Timing::default());
            let mut d = FrameDecoder::new();
            for (i, b) in chunks.iter().enumerate() {
                let _ = decode(b);
                d.push(b);
                while let Ok(Some(_)) = d.next_message() {}
                s.handle_control(now, b);
                s.handle_datagram(now, b);
                c.handle_control(now, b);
                c.handle_datagram(now, b);
                c.handle_uni(now, i % 3, b);
                s.handle_timeout(now + Duration::from_millis(i as u64 * 100));
                c.handle_timeout(now + Duration::from_millis(i as u64 * 100));
            }
            let _ = d.finish();
            s.handle_control_finished(now);
            c.handle_control_finished(now);
        }

        #[test]
        fn valid_prefix_then_arbitrary_bytes_never_panic(tail in proptest::collection::vec(any::<u8>(), 0..500)) {
            let now = Instant::now();
            let mut s = ServerSession::new(now, Timing::default());
            let hello = encode_frame(&Message::Hello(Hello { version: PROTOCOL_VERSION, station_id: 3, station_name: "p".into() })).unwrap();
            s.handle_control(now, &hello);
            s.welcome(now, Welcome { version: 1, vehicle_name: "v".into(), simulated: true, commander: None, last_command_id: 0, features: Vec::new(), camera: None, platform: None, airframe: None });
            s.handle_control(now, &tail);
            let mut framed = (tail.len() as u32).to_be_bytes().to_vec();
            framed.extend_from_slice(&tail);
            s.handle_control(now, &framed);
            while s.poll_event().is_some() {}
        }
    }
}
