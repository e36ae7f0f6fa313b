//! `hdl-cosim`: runs the Verilog reference design of `hdl_ref/` (design.md section 5)
//! under Verilator and checks it against `sim` and `quant`'s golden model, and synthesizes it
//! with Yosys for the XC7A75T.
//!
//! - [`tools::ensure_tools`]: the pinned Verilator 5.006 and Yosys 0.23, installed when missing.
//! - [`model::Model::build`]: the Verilated test bench, built once per source hash and reused.
//! - [`cosim::cosimulate`]: one inference under the RTL, the simulator and the golden model,
//!   compared bit for bit on every layer and cycle for cycle per layer.
//! - [`synth::synthesize`]: `synth_xilinx -family xc7`, cached per source hash, parsed into a
//!   [`synth::SynthReport`] against the device and the paper.

pub mod bench;
pub mod cosim;
pub mod error;
pub mod model;
pub mod synth;
pub mod tools;

pub use error::{CosimError, Result};

use std::path::PathBuf;

/// The `hdl_ref/` directory (RTL in `rtl/`, test bench in `tb/`).
pub fn hdl_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the harness crate lives in hdl_ref/cosim")
        .to_path_buf()
}

/// The RTL sources, sorted by name.
pub fn rtl_sources() -> Result<Vec<PathBuf>> {
    sources(&hdl_dir().join("rtl"), "v")
}

/// Files of `dir` ending in `.ext`, sorted.
fn sources(dir: &std::path::Path, ext: &str) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| CosimError::io(dir, e))?;
    let mut files = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| CosimError::io(dir, e))?.path();
        if path.extension().is_some_and(|x| x == ext) {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

/// SHA-256 (hex) of the given files' names and contents and of `extra` (flags, versions).
fn content_hash(files: &[PathBuf], extra: &[&str]) -> Result<String> {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for f in files {
        let bytes = std::fs::read(f).map_err(|e| CosimError::io(f, e))?;
        h.update(
            f.file_name()
                .map(|n| n.as_encoded_bytes())
                .unwrap_or_default(),
        );
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    for e in extra {
        h.update((e.len() as u64).to_le_bytes());
        h.update(e.as_bytes());
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// Remove the entries of `work` named `<prefix><anything>` other than `keep`: builds and
/// synthesis results of earlier sources.
fn prune(work: &std::path::Path, prefix: &str, keep: &std::path::Path) -> Result<()> {
    let entries = std::fs::read_dir(work).map_err(|e| CosimError::io(work, e))?;
    for entry in entries {
        let path = entry.map_err(|e| CosimError::io(work, e))?.path();
        let stale = path != keep
            && path.is_dir()
            && path
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(prefix));
        if stale {
            std::fs::remove_dir_all(&path).map_err(|e| CosimError::io(&path, e))?;
        }
    }
    Ok(())
}

/// Run a command, returning its combined output, or a [`CosimError::Command`] with the last
/// lines of it.
fn run_command(cmd: &mut std::process::Command) -> Result<String> {
    let command = format!("{cmd:?}");
    let out = cmd.output().map_err(|e| CosimError::Command {
        command: command.clone(),
        status: "not started".into(),
        output: e.to_string(),
    })?;
    let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.push_str(&String::from_utf8_lossy(&out.stderr));
    if out.status.success() {
        Ok(text)
    } else {
        let tail: Vec<&str> = text.lines().rev().take(30).collect();
        Err(CosimError::Command {
            command,
            status: out.status.to_string(),
            output: tail.into_iter().rev().collect::<Vec<_>>().join("\n"),
        })
    }
}
