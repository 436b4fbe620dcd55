//! Shared helpers for the workspace-level end-to-end tests in `tests/tests/`.

/// Path of the built `airside` binary when run under `cargo test` in this workspace.
pub fn workspace_root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}
