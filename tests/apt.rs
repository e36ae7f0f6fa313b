//! Installing Debian packages for tests that need external tools: `apt-get install -y
//! --no-install-recommends` (waiting for apt's own lock), with `apt-get update` and a second
//! try when the first install fails, under a lock file that serialises installs between test
//! processes. Whatever cannot be installed is an error: tests that need a tool fail, they never
//! skip. Used by the HDL co-simulation (Verilator, Yosys, GTKWave) and the uHand firmware's AVR
//! build (avr-gcc, avr-libc, binutils-avr).

use std::fs::File;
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
    let command = format!("apt-get {}", args.join(" "));
    let out = Command::new("apt-get")
        .args(args)
        .env("DEBIAN_FRONTEND", "noninteractive")
        .output()
        .map_err(|e| AptError::Install {
            command: command.clone(),
            status: "not started".into(),
            output: e.to_string(),
        })?;
    if out.status.success() {
        return Ok(());
    }
    let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.push_str(&String::from_utf8_lossy(&out.stderr));
    let tail: Vec<&str> = text.lines().rev().take(8).collect();
    Err(AptError::Install {
        command,
        status: out.status.to_string(),
        output: tail.into_iter().rev().collect::<Vec<_>>().join("\n"),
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
    let lock_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| AptError::Lock { path, source }
    };
    if let Some(dir) = lock_path.parent() {
        std::fs::create_dir_all(dir).map_err(lock_err(dir))?;
    }
    let lock = File::create(lock_path).map_err(lock_err(lock_path))?;
    lock.lock().map_err(lock_err(lock_path))?;
    let packages = missing();
    if packages.is_empty() {
        return Ok(());
    }
    install(&packages)
}
