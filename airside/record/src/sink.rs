//! Where a recording goes (`spawn`, `connect URL`, `save F.rrd`), checked before anything
//! flies, and the Ctrl-C handler that finishes every open recording before the process exits.
//! No frames here.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use re_sdk::{RecordingStream, RecordingStreamBuilder};

use super::layout;

/// The Rerun application id of every heliland recording.
pub const APP_ID: &str = "heliland";

/// How long a flush may wait for a slow viewer before giving up.
pub const FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

/// Where a recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sink {
    /// Start a Rerun viewer (the `rerun` executable on PATH) and stream to it.
    Spawn,
    /// Stream to a running viewer or server at a `rerun+http://HOST:PORT/proxy` URL.
    Connect(String),
    /// Write an `.rrd` file as the run goes.
    Save(PathBuf),
}

/// Why a recording could not be opened or finished.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("--rerun {0}: unknown mode (expected `spawn`, `connect [URL]` or `save FILE.rrd`)")]
    UnknownMode(String),
    #[error("--rerun {0}: {1}")]
    BadArgs(String, &'static str),
    #[error(
        "--rerun connect {url}: not a Rerun proxy URL like rerun+http://127.0.0.1:9876/proxy ({reason})"
    )]
    BadUrl { url: String, reason: String },
    #[error("{}: cannot write the recording there: {error}", path.display())]
    Unwritable { path: PathBuf, error: std::io::Error },
    #[error("cannot start the recording ({what}): {message}")]
    Open { what: String, message: String },
    #[error("the recording could not be flushed: {0}")]
    Flush(String),
}

impl Sink {
    /// Parses the values of `--rerun`: `spawn`, `connect [URL]`, `save FILE`.
    pub fn parse(values: &[String]) -> Result<Self, RecordError> {
        let joined = values.join(" ");
        match values {
            [m] if m == "spawn" => Ok(Sink::Spawn),
            [m] if m == "connect" => Ok(Sink::Connect(re_sdk::DEFAULT_CONNECT_URL.to_string())),
            [m, url] if m == "connect" => {
                check_url(url)?;
                Ok(Sink::Connect(url.clone()))
            }
            [m, path] if m == "save" => Ok(Sink::Save(PathBuf::from(path))),
            [m] if m == "save" => Err(RecordError::BadArgs(joined, "save needs a file name")),
            [m, _] if m == "spawn" => Err(RecordError::BadArgs(joined, "spawn takes no value")),
            [m, ..] => Err(RecordError::UnknownMode(m.clone())),
            [] => Err(RecordError::BadArgs(joined, "a mode is needed")),
        }
    }

    /// Checks what can be checked before a run (the URL's form, the file's folder) so a bad
    /// value fails at once; the file itself is created by [`Sink::open`].
    pub fn check(&self) -> Result<(), RecordError> {
        match self {
            Sink::Spawn => Ok(()),
            Sink::Connect(url) => check_url(url),
            Sink::Save(path) => check_writable(path),
        }
    }

    /// Opens a recording named `name` on this sink.
    pub fn open(&self, name: &str) -> Result<RecordingStream, RecordError> {
        let builder = RecordingStreamBuilder::new(APP_ID)
            .recording_name(name)
            .with_blueprint(layout::blueprint());
        let what = match self {
            Sink::Spawn => "spawn".to_string(),
            Sink::Connect(u) => format!("connect {u}"),
            Sink::Save(p) => format!("save {}", p.display()),
        };
        let r = match self {
            Sink::Spawn => builder.spawn(),
            Sink::Connect(url) => {
                check_url(url)?;
                builder.connect_grpc_opts(url.clone())
            }
            Sink::Save(path) => {
                check_writable(path)?;
                builder.save(path)
            }
        };
        let rec = r.map_err(|e| RecordError::Open { what, message: e.to_string() })?;
        register_for_interrupt(&rec);
        Ok(rec)
    }
}

/// A recording kept in memory, and what it holds (for tests).
pub fn memory(
    name: &str,
) -> Result<(RecordingStream, re_sdk::sink::MemorySinkStorage), RecordError> {
    RecordingStreamBuilder::new(APP_ID)
        .recording_name(name)
        .memory()
        .map_err(|e| RecordError::Open { what: "memory".into(), message: e.to_string() })
}

fn check_url(url: &str) -> Result<(), RecordError> {
    match url.parse::<re_sdk::external::re_uri::RedapUri>() {
        Ok(re_sdk::external::re_uri::RedapUri::Proxy(_)) => Ok(()),
        Ok(_) => Err(RecordError::BadUrl {
            url: url.to_string(),
            reason: "a URL of another kind; the path must be /proxy".into(),
        }),
        Err(e) => Err(RecordError::BadUrl { url: url.to_string(), reason: e.to_string() }),
    }
}

/// Creating the file is the only test of writability that does not guess.
fn check_writable(path: &Path) -> Result<(), RecordError> {
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map(drop)
        .map_err(|error| RecordError::Unwritable { path: path.to_path_buf(), error })
}

/// The open recordings a Ctrl-C must finish (weak handles: a finished run's stream is gone).
fn open_recordings() -> &'static Mutex<Vec<RecordingStream>> {
    static OPEN: OnceLock<Mutex<Vec<RecordingStream>>> = OnceLock::new();
    OPEN.get_or_init(|| Mutex::new(Vec::new()))
}

fn register_for_interrupt(rec: &RecordingStream) {
    crate::exit::on_interrupt(finish_all);
    if let Ok(mut open) = open_recordings().lock() {
        open.retain(|r| r.ref_count() > 0);
        open.push(rec.clone_weak());
    }
}

/// Finishes every open recording: flushes it and closes its sink (a file gets its footer).
pub fn finish_all() {
    let open = match open_recordings().lock() {
        Ok(mut open) => std::mem::take(&mut *open),
        Err(_) => return,
    };
    for rec in open {
        let _ = rec.flush_with_timeout(FLUSH_TIMEOUT);
        rec.finalize_deferred_sinks();
    }
}

/// Installs (once per process) a Ctrl-C / SIGTERM handler that finishes the open recordings
/// and exits with status 130, the shell's code for an interrupt (see [`crate::exit`]).
pub fn finish_on_interrupt() -> Result<(), RecordError> {
    crate::exit::install_interrupt_handler()
        .map_err(|message| RecordError::Open { what: "Ctrl-C handler".into(), message })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &[&str]) -> Vec<String> {
        s.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn modes_parse() {
        assert_eq!(Sink::parse(&v(&["spawn"])).ok(), Some(Sink::Spawn));
        assert_eq!(
            Sink::parse(&v(&["connect"])).ok(),
            Some(Sink::Connect("rerun+http://127.0.0.1:9876/proxy".into()))
        );
        assert_eq!(
            Sink::parse(&v(&["connect", "rerun+http://10.0.0.2:9876/proxy"])).ok(),
            Some(Sink::Connect("rerun+http://10.0.0.2:9876/proxy".into()))
        );
        assert_eq!(Sink::parse(&v(&["save", "a.rrd"])).ok(), Some(Sink::Save("a.rrd".into())));
    }

    #[test]
    fn bad_values_are_named() {
        let e = Sink::parse(&v(&["stream"])).unwrap_err().to_string();
        assert!(e.contains("stream"), "{e}");
        let e = Sink::parse(&v(&["connect", "http//nope"])).unwrap_err().to_string();
        assert!(e.contains("http//nope"), "{e}");
        let e = Sink::parse(&v(&["save"])).unwrap_err().to_string();
        assert!(e.contains("file name"), "{e}");
    }

    #[test]
    fn an_unwritable_path_is_named() {
        let e = Sink::Save("/nonexistent-dir/x.rrd".into()).check().unwrap_err().to_string();
        assert!(e.contains("/nonexistent-dir/x.rrd"), "{e}");
    }
}
