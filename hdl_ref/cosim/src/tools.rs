//! The external tools of the co-simulation (issue 5 item 6): Debian's Verilator 5.006 and
//! Yosys 0.23, pinned to the package versions `5.006-3` and `0.23-6`, plus the `g++` and
//! `make` that Verilator's C++ build needs.
//!
//! [`ensure_tools`] checks what is installed and, when something is missing, installs it with
//! `apt-get install -y --no-install-recommends` under a file lock (parallel test processes do
//! not race; apt's own lock is waited for), running `apt-get update` first if the install
//! cannot find the packages. Whatever it cannot install or finds in another version is an
//! error: the tests that need the tools fail, they never skip.

use std::fs::File;
use std::path::Path;
use std::process::Command;

use crate::error::{CosimError, Result};

/// Debian package version of Verilator.
pub const VERILATOR_PACKAGE: &str = "verilator=5.006-3";
/// Debian package version of Yosys.
pub const YOSYS_PACKAGE: &str = "yosys=0.23-6";
/// What `verilator --version` starts with.
pub const VERILATOR_VERSION: &str = "Verilator 5.006";
/// What `yosys -V` starts with.
pub const YOSYS_VERSION: &str = "Yosys 0.23 ";

/// The version lines of the tools found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Tools {
    pub verilator: String,
    pub yosys: String,
}

/// The first line a command prints (stdout), or `None` when it cannot run.
fn first_line(program: &str, arg: &str) -> Option<String> {
    let out = Command::new(program).arg(arg).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    Some(text.lines().next().unwrap_or("").trim().to_string())
}

/// The packages to install: those whose tool is absent or reports another version.
fn missing() -> Vec<&'static str> {
    let mut packages = Vec::new();
    if !first_line("verilator", "--version").is_some_and(|v| v.starts_with(VERILATOR_VERSION)) {
        packages.push(VERILATOR_PACKAGE);
    }
    if !first_line("yosys", "-V").is_some_and(|v| v.starts_with(YOSYS_VERSION)) {
        packages.push(YOSYS_PACKAGE);
    }
    if first_line("g++", "--version").is_none() {
        packages.push("g++");
    }
    if first_line("make", "--version").is_none() {
        packages.push("make");
    }
    packages
}

fn apt_get(args: &[&str]) -> Result<()> {
    let command = format!("apt-get {}", args.join(" "));
    let out = Command::new("apt-get")
        .args(args)
        .env("DEBIAN_FRONTEND", "noninteractive")
        .output()
        .map_err(|e| CosimError::Install {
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
    Err(CosimError::Install {
        command,
        status: out.status.to_string(),
        output: tail.into_iter().rev().collect::<Vec<_>>().join("\n"),
    })
}

fn install(packages: &[&str]) -> Result<()> {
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

/// Make sure the pinned Verilator and Yosys (and g++, make) are installed, installing them
/// when missing; `lock_dir` holds the lock file that serialises installs between processes.
pub fn ensure_tools(lock_dir: &Path) -> Result<Tools> {
    if missing().is_empty() {
        return found();
    }
    std::fs::create_dir_all(lock_dir).map_err(|e| CosimError::io(lock_dir, e))?;
    let path = lock_dir.join("hdl-tools.lock");
    let lock = File::create(&path).map_err(|e| CosimError::io(&path, e))?;
    lock.lock().map_err(|e| CosimError::io(&path, e))?;
    let packages = missing();
    if !packages.is_empty() {
        install(&packages)?;
    }
    found()
}

/// The tools as found now, or which one is absent or of another version.
fn found() -> Result<Tools> {
    let hint = |package: &str| format!("install it with `apt-get install {package}`");
    let verilator = first_line("verilator", "--version");
    let yosys = first_line("yosys", "-V");
    match (verilator, yosys) {
        (Some(v), Some(y)) if v.starts_with(VERILATOR_VERSION) && y.starts_with(YOSYS_VERSION) => {
            for tool in ["g++", "make"] {
                if first_line(tool, "--version").is_none() {
                    return Err(CosimError::ToolVersion {
                        tool,
                        found: None,
                        expected: "any version",
                        hint: hint(tool),
                    });
                }
            }
            Ok(Tools {
                verilator: v,
                yosys: y,
            })
        }
        (v, y) => {
            if !v
                .as_deref()
                .is_some_and(|v| v.starts_with(VERILATOR_VERSION))
            {
                Err(CosimError::ToolVersion {
                    tool: "verilator",
                    found: v,
                    expected: VERILATOR_VERSION,
                    hint: hint(VERILATOR_PACKAGE),
                })
            } else {
                Err(CosimError::ToolVersion {
                    tool: "yosys",
                    found: y,
                    expected: YOSYS_VERSION,
                    hint: hint(YOSYS_PACKAGE),
                })
            }
        }
    }
}
