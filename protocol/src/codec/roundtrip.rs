//! Property tests: every message survives a round trip through the codec and the framing.

use proptest::prelude::*;

use super::*;
use crate::msg::*;

fn finite() -> impl Strategy<Value = f64> {
    -1e6..1e6f64
}

fn v3() -> impl Strategy<Value = [f64; 3]> {
    [finite(), finite(), finite()]
}

fn command() -> impl Strategy<Value = Command> {
    prop_oneof![
        Just(Command::Hold),
        Just(Command::Abort),
        Just(Command::TakeCommand),
        Just(Command::ReleaseCommand),
        Just(Command::SetMode { mode: ModeRequest::Landing }),
        Just(Command::SetMode { mode: ModeRequest::Assisted }),
        finite().prop_map(|height_m| Command::TakeOff { height_m }),
        (v3(), proptest::option::of(finite()))
            .prop_map(|(p, y)| Command::GoTo { pos_in_world_m: p, yaw_rad: y }),
        (v3(), finite())
            .prop_map(|(p, h)| Command::SetPlatformPrior { pos_in_world_m: p, heading_rad: h }),
    ]
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (any::<u64>(), command())
            .prop_map(|(id, command)| Message::Command(CommandRequest { id, command })),
        (any::<u64>(), any::<u64>(), proptest::option::of(any::<u64>())).prop_map(
            |(seq, sent_ms, e)| Message::Heartbeat(Heartbeat {
                seq,
                sent_ms,
                echo_of: e,
                echo_sent_ms: e
            })
        ),
        (any::<u64>(), ".{0,20}").prop_map(|(id, r)| Message::CommandResult(
            CommandResult::rejected(id, RejectCode::WrongMode, r)
        )),
        (any::<u64>(), [finite(), finite(), finite(), finite()], any::<bool>(), any::<u64>())
            .prop_map(|(seq, sticks, manual, sent_ms)| Message::Pilot(PilotSticks {
                seq,
                sticks,
                manual,
                sent_ms
            })),
        (any::<u16>(), any::<u64>(), ".{0,20}").prop_map(|(version, station_id, station_name)| {
            Message::Hello(Hello { version, station_id, station_name })
        }),
        (any::<u64>(), finite(), proptest::collection::vec(any::<u8>(), 0..64)).prop_map(
            |(seq, t, px)| {
                Message::CameraFrame(CameraFrame {
                    seq,
                    time_s: t,
                    width_px: px.len() as u32,
                    height_px: 1,
                    gray8: px,
                    downscale: 1,
                    corners_px: vec![[t, -t]],
                })
            }
        ),
    ]
}

proptest! {
    /// Any valid messages, framed back to back and cut anywhere, decode to themselves.
    #[test]
    fn frames_round_trip(msgs in proptest::collection::vec(message(), 1..6), cut in 1usize..97) {
        let mut bytes = Vec::new();
        for m in &msgs {
            bytes.extend(encode_frame(m).unwrap());
        }
        let mut d = FrameDecoder::new();
        let mut out = Vec::new();
        for chunk in bytes.chunks(cut) {
            d.push(chunk);
            while let Some(m) = d.next_message().unwrap() {
                out.push(m);
            }
        }
        prop_assert_eq!(out, msgs);
        prop_assert!(d.finish().is_ok());
    }
}
