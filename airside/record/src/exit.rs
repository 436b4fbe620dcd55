//! One exit-status convention for every command of `airside` and `gcs` (README, "Exit status"),
//! and the Ctrl-C / SIGTERM handler both install: it finishes open recordings and ends the
//! process with [`Status::Interrupted`], or lets a command that stops gracefully (`airside
//! serve`) see the interrupt and end by itself. No frames here.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

/// How a command ended, as its process exit status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// 0: done as asked.
    Done,
    /// 1: it ran, but the goal was not reached (a landing that crashed, timed out, gave up or
    /// was aborted; a command the vehicle refused; no platform in the image; a plan not flown
    /// to its end).
    NotReached,
    /// 2: bad input: arguments, configuration, input files, identities the vehicle refuses.
    BadInput,
    /// 3: an I/O or link failure: an output that cannot be written, a socket that cannot be
    /// bound, a vehicle that cannot be reached or a link that broke.
    Failed,
    /// 130: interrupted (Ctrl-C or SIGTERM), the shell's code for an interrupt.
    Interrupted,
}

impl Status {
    /// The process exit status.
    pub fn code(self) -> u8 {
        match self {
            Status::Done => 0,
            Status::NotReached => 1,
            Status::BadInput => 2,
            Status::Failed => 3,
            Status::Interrupted => 130,
        }
    }
}

/// The convention as the commands' `--help` shows it.
pub const HELP: &str = "Exit status: 0 done as asked; 1 ran, but the goal was not reached \
    (a landing that did not end on the platform, a refused command, no platform found); \
    2 bad input (arguments, configuration, files, refused identities); 3 I/O or link failure; \
    130 interrupted (Ctrl-C).";

/// An error that says which status it ends the process with. A command returns it (or wraps
/// an error in it) where the default of its binary would be wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct Failure {
    pub status: Status,
    pub message: String,
}

impl Failure {
    pub fn new(status: Status, message: impl Into<String>) -> Self {
        Self { status, message: message.into() }
    }
    /// The command ran, but did not reach its goal.
    pub fn not_reached(message: impl Into<String>) -> Self {
        Self::new(Status::NotReached, message)
    }
    /// An output, a socket or the link failed.
    pub fn io(message: impl Into<String>) -> Self {
        Self::new(Status::Failed, message)
    }
    /// Ctrl-C.
    pub fn interrupted() -> Self {
        Self::new(Status::Interrupted, "interrupted")
    }
}

static GRACEFUL: AtomicBool = AtomicBool::new(false);
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// What the interrupt handler runs before it exits: the recorder's `finish_all`, set when the
/// first recording opens (the recorder sits above this module; it registers itself here rather
/// than this module calling up into it).
static CLEANUP: OnceLock<fn()> = OnceLock::new();

/// Has the interrupt handler run `cleanup` before it exits (the first one given wins).
pub fn on_interrupt(cleanup: fn()) {
    let _ = CLEANUP.set(cleanup);
}

/// Installs (once per process) the Ctrl-C / SIGTERM handler: it finishes every open recording
/// and exits with status 130, unless [`stop_gracefully_on_interrupt`] was called, in which case
/// the first interrupt only sets [`interrupted`] (a second one exits at once).
pub fn install_interrupt_handler() -> Result<(), String> {
    static INSTALLED: OnceLock<Result<(), String>> = OnceLock::new();
    INSTALLED
        .get_or_init(|| {
            ctrlc::set_handler(|| {
                if GRACEFUL.load(Ordering::SeqCst) && !INTERRUPTED.swap(true, Ordering::SeqCst) {
                    eprintln!("interrupted: stopping");
                    return;
                }
                eprintln!("interrupted: finishing the recordings");
                if let Some(cleanup) = CLEANUP.get() {
                    cleanup();
                }
                std::process::exit(i32::from(Status::Interrupted.code()));
            })
            .map_err(|e| e.to_string())
        })
        .clone()
}

/// The caller stops by itself when [`interrupted`] turns true (and then exits with 130).
pub fn stop_gracefully_on_interrupt() {
    GRACEFUL.store(true, Ordering::SeqCst);
}

/// Whether an interrupt arrived (only ever true after [`stop_gracefully_on_interrupt`]).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_codes_are_the_documented_ones() {
        let all = [
            (Status::Done, 0),
            (Status::NotReached, 1),
            (Status::BadInput, 2),
            (Status::Failed, 3),
            (Status::Interrupted, 130),
        ];
        for (s, c) in all {
            assert_eq!(s.code(), c);
            assert!(HELP.contains(&format!("{c} ")), "{c} missing from the help");
        }
    }
}
