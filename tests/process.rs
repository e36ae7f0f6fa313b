//! What the installers ([`crate::apt`], [`crate::pip`]) share: running a command and keeping the
//! last lines of its output when it fails, and the lock file that serialises installs between
//! test processes.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A command that failed or did not start.
pub(crate) struct Failure {
    /// The command line as shown in the error.
    pub command: String,
    pub status: String,
    /// The last eight lines of its standard output and error.
    pub output: String,
}

/// Runs `command` (shown as `shown`) to its end.
pub(crate) fn run(command: &mut Command, shown: String) -> Result<(), Failure> {
    let out = command.output().map_err(|e| Failure {
        command: shown.clone(),
        status: "not started".into(),
        output: e.to_string(),
    })?;
    if out.status.success() {
        return Ok(());
    }
    let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.push_str(&String::from_utf8_lossy(&out.stderr));
    let tail: Vec<&str> = text.lines().rev().take(8).collect();
    Err(Failure {
        command: shown,
        status: out.status.to_string(),
        output: tail.into_iter().rev().collect::<Vec<_>>().join("\n"),
    })
}

/// Creates the lock file `path` (and its directory) and holds its exclusive lock until the
/// returned file is dropped; an error names the path that failed.
pub(crate) fn lock(path: &Path) -> Result<File, (PathBuf, std::io::Error)> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| (dir.to_path_buf(), e))?;
    }
    let file = File::create(path).map_err(|e| (path.to_path_buf(), e))?;
    file.lock().map_err(|e| (path.to_path_buf(), e))?;
    Ok(file)
}
