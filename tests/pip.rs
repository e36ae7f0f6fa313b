//! A Python virtual environment for tests that read our files with the Python packages their
//! users have (the `mcap` reader, `jsonschema`): `python3 -m venv` and `pip install` of pinned
//! versions, under a lock file that serialises installs between test processes, the
//! environment kept and reused while it imports what is asked. Whatever cannot be installed is
//! an error: tests that need a package fail, they never skip. When `python3 -m venv` is missing
//! (Debian's `python3-venv` not installed) it is installed with [`crate::apt`].

use std::path::{Path, PathBuf};
use std::process::Command;

/// Errors of making the environment.
#[derive(Debug, thiserror::Error)]
pub enum PipError {
    /// A command failed (or did not start).
    #[error("`{command}` failed ({status}): {output}")]
    Command {
        command: String,
        status: String,
        /// The last lines of its output.
        output: String,
    },
    #[error("{}: {source}", path.display())]
    Lock {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Apt(#[from] crate::apt::AptError),
}

fn run(program: &Path, args: &[&str]) -> Result<(), PipError> {
    let shown = format!("{} {}", program.display(), args.join(" "));
    crate::process::run(Command::new(program).args(args), shown).map_err(|f| PipError::Command {
        command: f.command,
        status: f.status,
        output: f.output,
    })
}

/// The environment's interpreter.
fn python(dir: &Path) -> PathBuf {
    dir.join("bin").join("python3")
}

/// The interpreter imports every module of `modules`.
fn imports(python: &Path, modules: &[&str]) -> bool {
    let code = modules
        .iter()
        .map(|m| format!("import {m}"))
        .collect::<Vec<_>>()
        .join("; ");
    Command::new(python)
        .args(["-c", &code])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// A virtual environment at `dir` whose interpreter imports `modules`, installing
/// `requirements` (`name==version`) with pip when it does not; returns its interpreter.
pub fn venv(dir: &Path, requirements: &[&str], modules: &[&str]) -> Result<PathBuf, PipError> {
    let py = python(dir);
    if imports(&py, modules) {
        return Ok(py);
    }
    let _lock = crate::process::lock(&dir.with_extension("lock"))
        .map_err(|(path, source)| PipError::Lock { path, source })?;
    if imports(&py, modules) {
        return Ok(py);
    }
    let system = Path::new("python3");
    let dir_s = dir.to_string_lossy();
    if run(system, &["-m", "venv", "--clear", &dir_s]).is_err() {
        crate::apt::install(&["python3-venv"])?;
        run(system, &["-m", "venv", "--clear", &dir_s])?;
    }
    let mut args = vec![
        "-m",
        "pip",
        "install",
        "--quiet",
        "--disable-pip-version-check",
    ];
    args.extend_from_slice(requirements);
    run(&py, &args)?;
    if imports(&py, modules) {
        Ok(py)
    } else {
        Err(PipError::Command {
            command: format!("{} -c 'import {}'", py.display(), modules.join(", ")),
            status: "failed after the install".into(),
            output: String::new(),
        })
    }
}
