//! Installing Debian packages for tests that need external tools: `apt-get install -y
//! --no-install-recommends` (waiting for apt's own lock), with `apt-get update` and a second
//! try when the first install fails, under a lock file that serialises installs between test
//! processes. Whatever cannot be installed is an error: tests that need a tool fail, they never
//! skip. Used by the HDL co-simulation (Verilator, Yosys, GTKWave) and the uHand firmware's AVR
//! build (avr-gcc, avr-libc, binutils-avr).

use std::path::{Path, PathBuf};
use std::process::Command;

/// Errors of an install.
#[derive(Debug, thiserror::Error)]
pub enum AptError {
    /// An apt-get command failed (or did not start).
    #[error("`{command}` failed ({status}): {output}")]
    Install {
        command: String,
        status: String,
        /// The last lines of its output.
        output: String,
    },
    /// The lock file (or its directory) could not be made, or the file not locked.
    #[error("{}: {source}", path.display())]
    Lock {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Runs `apt-get ARGS` non-interactively.
pub fn apt_get(args: &[&str]) -> Result<(), AptError> {
    let mut command = Command::new("apt-get");
    command.args(args).env("DEBIAN_FRONTEND", "noninteractive");
    crate::process::run(&mut command, format!("apt-get {}", args.join(" "))).map_err(|f| {
        AptError::Install {
            command: f.command,
            status: f.status,
            output: f.output,
        }
    })
}

/// `apt-get install` of `packages` (`name` or `name=version`); on failure `apt-get update`
/// and once more.
pub fn install(packages: &[&str]) -> Result<(), AptError> {
    let mut args = vec![
        "install",
        "-y",
        "--no-install-recommends",
        "-o",
        "DPkg::Lock::Timeout=600",
    ];
    args.extend_from_slice(packages);
    if apt_get(&args).is_ok() {
        return Ok(());
    }
    apt_get(&["update", "-o", "DPkg::Lock::Timeout=600"])?;
    apt_get(&args)
}

/// Installs what `missing` lists, holding the lock file `lock_path` (its directory is made
/// when absent); `missing` is asked again once the lock is held, so a process that waited for
/// another one's install finds nothing left to do.
pub fn install_locked(
    lock_path: &Path,
    missing: impl Fn() -> Vec<&'static str>,
) -> Result<(), AptError> {
    if missing().is_empty() {
        return Ok(());
    }
    let _lock = crate::process::lock(lock_path)
        .map_err(|(path, source)| AptError::Lock { path, source })?;
    let packages = missing();
    if packages.is_empty() {
        return Ok(());
    }
    install(&packages)
}
