//! One station's connection: its session, its streams and datagrams, and how it closes.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use protocol::codec::ErrorCode;
use protocol::session::{Channel, ServerEvent, ServerSession};
use tokio::sync::{broadcast, mpsc};
use tokio::time::Instant;

use super::shared::*;

/// How long an error close waits for the station to acknowledge the control stream's reset.
pub(super) const CLOSE_LINGER: Duration = Duration::from_secs(3);

/// Closes with `e` so that the station learns the code (§7). A CONNECTION_CLOSE is sent once,
/// and quinn answers the station's later packets with it again only for three probe timeouts
/// (tens of milliseconds on a short path): when that one packet is lost, the station's next
/// packet would meet a forgotten connection and a stateless reset, and the station would learn
/// no code. So an error first resets the control stream with the same code (RESET_STREAM is
/// resent until acknowledged), and the connection is closed once the station has acknowledged
/// it (or after [`CLOSE_LINGER`]), on a path just shown to work, while the station is still
/// reading.
pub(super) async fn close_reaching_the_station(
    conn: &quinn::Connection,
    control: Option<&mut quinn::SendStream>,
    e: &protocol::LinkError,
) {
    let code = quinn::VarInt::from_u32(e.code.as_u32());
    if e.code != ErrorCode::NoError
        && let Some(s) = control
        && s.reset(code).is_ok()
    {
        let deadline = Instant::now() + CLOSE_LINGER;
        // A reset stream is forgotten (and `stopped` completes) once the reset is
        // acknowledged; the station may also stop the stream or close the connection itself.
        while Instant::now() < deadline && conn.close_reason().is_none() {
            if tokio::time::timeout(Duration::from_millis(20), s.stopped()).await.is_ok() {
                break;
            }
        }
    }
    conn.close(code, e.reason.as_bytes());
}

pub(super) enum Input {
    Control(Vec<u8>),
    ControlFinished,
    ControlFailed,
}

pub(super) fn spawn_writer(
    conn: quinn::Connection,
    mut rx: broadcast::Receiver<Arc<Vec<u8>>>,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let Ok(mut s) = conn.open_uni().await else { return };
        loop {
            match rx.recv().await {
                Ok(bytes) => {
                    if s.write_all(&bytes).await.is_err() {
                        return;
                    }
                }
                // A slow station skips samples; the vehicle never waits for it.
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                Err(broadcast::error::RecvError::Closed) => return,
            }
        }
    })
}

pub(super) async fn serve_connection(incoming: quinn::Incoming, shared: Arc<Shared>) {
    let conn = match incoming.await {
        Ok(c) => c,
        Err(e) => {
            shared.stats.refused_handshakes.fetch_add(1, Ordering::Relaxed);
            eprintln!("airside: refused a connection at the handshake: {e}");
            return;
        }
    };
    let id = shared.next_conn.fetch_add(1, Ordering::Relaxed);
    let mut session = ServerSession::new(Instant::now().into_std(), shared.timing);
    let (reply_tx, mut replies) = mpsc::unbounded_channel();
    let (in_tx, mut inputs) = mpsc::unbounded_channel();
    let mut control: Option<quinn::SendStream> = None;
    let mut events = shared.events.subscribe();
    let mut writers: Vec<tokio::task::JoinHandle<()>> = Vec::new();
    let mut said_hello = false;
    let mut reader: Option<tokio::task::JoinHandle<()>> = None;

    loop {
        // Outputs first.
        let mut write_failed = false;
        while let Some(t) = session.poll_transmit() {
            match (t.channel, control.as_mut()) {
                (Channel::Control, Some(s)) => {
                    if s.write_all(&t.bytes).await.is_err() {
                        write_failed = true;
                        break;
                    }
                }
                (Channel::Control, None) => {}
                (Channel::Datagram, _) => {
                    let _ = conn.send_datagram(bytes::Bytes::from(t.bytes));
                }
            }
        }
        if write_failed {
            break;
        }
        let mut closed = None;
        while let Some(ev) = session.poll_event() {
            match ev {
                ServerEvent::Hello(h) => {
                    said_hello = true;
                    shared.send(ToSim::Hello {
                        conn: id,
                        station: h.station_id,
                        reply: reply_tx.clone(),
                    });
                }
                ServerEvent::Command(req) => {
                    if let Some(station) = session.station_id() {
                        shared.send(ToSim::Command { conn: id, station, req });
                    }
                }
                ServerEvent::Pilot(sample) => {
                    if let Some(station) = session.station_id() {
                        shared.send(ToSim::Pilot { station, sample });
                    }
                }
                ServerEvent::Closed(e) => closed = Some(e),
            }
        }
        if let Some(e) = closed {
            // Nothing the station sends is handled any more.
            if let Some(r) = reader.take() {
                r.abort();
            }
            for w in writers.drain(..) {
                w.abort();
            }
            close_reaching_the_station(&conn, control.as_mut(), &e).await;
            if let Ok(mut c) = shared.stats.closed.lock() {
                c.push(Closed { conn: id, code: e.code, reason: e.reason.clone() });
            }
            if e.code != ErrorCode::NoError {
                eprintln!("airside: closed connection {id}: {e}");
            }
            break;
        }
        let deadline = session.poll_timeout().map(Instant::from_std);
        let timer = async {
            match deadline {
                Some(d) => tokio::time::sleep_until(d).await,
                None => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            s = conn.accept_bi(), if control.is_none() => match s {
                Ok((send, mut recv)) => {
                    control = Some(send);
                    let tx = in_tx.clone();
                    reader = Some(tokio::spawn(async move {
                        let mut buf = vec![0u8; 64 * 1024];
                        loop {
                            match recv.read(&mut buf).await {
                                Ok(Some(n)) => {
                                    if tx.send(Input::Control(buf[..n].to_vec())).is_err() {
                                        return;
                                    }
                                }
                                Ok(None) => {
                                    let _ = tx.send(Input::ControlFinished);
                                    return;
                                }
                                Err(_) => {
                                    let _ = tx.send(Input::ControlFailed);
                                    return;
                                }
                            }
                        }
                    }));
                }
                Err(_) => break,
            },
            i = inputs.recv() => {
                let now = Instant::now().into_std();
                match i {
                    Some(Input::Control(b)) => session.handle_control(now, &b),
                    Some(Input::ControlFinished) => session.handle_control_finished(now),
                    Some(Input::ControlFailed) | None => break,
                }
            }
            d = conn.read_datagram() => match d {
                Ok(b) => session.handle_datagram(Instant::now().into_std(), &b),
                Err(_) => break,
            },
            r = replies.recv() => match r {
                Some(FromSim::Welcome(w)) => {
                    session.welcome(Instant::now().into_std(), *w);
                    writers.push(spawn_writer(conn.clone(), shared.telemetry.subscribe()));
                    writers.push(spawn_writer(conn.clone(), shared.camera.subscribe()));
                }
                Some(FromSim::Result(r)) => session.send_result(r),
                None => break,
            },
            e = events.recv() => match e {
                Ok(e) => session.send_event(e),
                Err(broadcast::error::RecvError::Lagged(_)) => {}
                Err(broadcast::error::RecvError::Closed) => break,
            },
            _ = timer => session.handle_timeout(Instant::now().into_std()),
        }
    }
    for w in writers {
        w.abort();
    }
    if let Some(r) = reader {
        r.abort();
    }
    if said_hello {
        shared.send(ToSim::Gone { conn: id });
    }
}
