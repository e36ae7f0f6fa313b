//! The external tools of the co-simulation: Debian's Verilator 5.006 and Yosys 0.23, pinned
//! to the package versions `5.006-3` and `0.23-6`, plus the `g++` and `make` that Verilator's
//! C++ build needs; and GTKWave 3.3.118, whose `vcd2fst` and `fst2vcd` check that the
//! simulator's waveforms open in GTKWave.
//!
//! [`ensure_tools`] and [`ensure_gtkwave`] check what is installed and, when something is
//! missing, install it with
//! `apt-get install -y --no-install-recommends` under a file lock (parallel test processes do
//! not race; apt's own lock is waited for), running `apt-get update` first if the install
//! cannot find the packages. Whatever it cannot install or finds in another version is an
//! error: the tests that need the tools fail, they never skip.

use std::path::Path;
use std::process::Command;

use inhand_tests::apt;

use crate::error::{CosimError, Result};

/// Debian package version of Verilator.
pub const VERILATOR_PACKAGE: &str = "verilator=5.006-3";
/// Debian package version of Yosys.
pub const YOSYS_PACKAGE: &str = "yosys=0.23-6";
/// What `verilator --version` starts with.
pub const VERILATOR_VERSION: &str = "Verilator 5.006";
/// What `yosys -V` starts with.
pub const YOSYS_VERSION: &str = "Yosys 0.23 ";
/// Debian package version of GTKWave.
pub const GTKWAVE_PACKAGE: &str = "gtkwave=3.3.118-0.1~deb12u1";
/// The installed version `dpkg-query` must report for GTKWave.
pub const GTKWAVE_VERSION: &str = "3.3.118-0.1~deb12u1";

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

/// Install what `missing` lists with the shared installer ([`inhand_tests::apt`]), under the
/// lock file `hdl-tools.lock` in `lock_dir` that serialises installs between processes.
fn install_locked(lock_dir: &Path, missing: impl Fn() -> Vec<&'static str>) -> Result<()> {
    apt::install_locked(&lock_dir.join("hdl-tools.lock"), missing).map_err(|e| match e {
        apt::AptError::Install {
            command,
            status,
            output,
        } => CosimError::Install {
            command,
            status,
            output,
        },
        apt::AptError::Lock { path, source } => CosimError::io(path, source),
    })
}

/// Make sure the pinned Verilator and Yosys (and g++, make) are installed, installing them
/// when missing; `lock_dir` holds the lock file that serialises installs between processes.
pub fn ensure_tools(lock_dir: &Path) -> Result<Tools> {
    install_locked(lock_dir, missing)?;
    found()
}

/// The installed GTKWave package version, when its `vcd2fst` and `fst2vcd` run.
fn gtkwave_found() -> Option<String> {
    for tool in ["vcd2fst", "fst2vcd"] {
        let runs = Command::new(tool)
            .arg("--help")
            .output()
            .is_ok_and(|o| o.status.success());
        if !runs {
            return None;
        }
    }
    let out = Command::new("dpkg-query")
        .args(["-W", "-f=${Version}", "gtkwave"])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Make sure the pinned GTKWave (`vcd2fst`, `fst2vcd`) is installed, installing it when
/// missing or of another version; returns its package version.
pub fn ensure_gtkwave(lock_dir: &Path) -> Result<String> {
    let missing = || {
        if gtkwave_found().as_deref() == Some(GTKWAVE_VERSION) {
            Vec::new()
        } else {
            vec![GTKWAVE_PACKAGE]
        }
    };
    install_locked(lock_dir, missing)?;
    match gtkwave_found() {
        Some(v) if v == GTKWAVE_VERSION => Ok(v),
        found => Err(CosimError::ToolVersion {
            tool: "gtkwave",
            found,
            expected: GTKWAVE_VERSION,
            hint: format!("install it with `apt-get install {GTKWAVE_PACKAGE}`"),
        }),
    }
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
