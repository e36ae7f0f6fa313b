//! The Verilated test bench: `hdl_ref/rtl/*.v` and `hdl_ref/tb/` built into
//! one executable with Verilator 5.006 (`-O2`, `--x-assign fast`, `--x-initial 0`, `make -j 2`).
//!
//! A build lives in `<work>/verilator-<variant>-<hash>/`, where the hash covers the sources,
//! the flags and the Verilator version, and is reused while they do not change. A file lock
//! per variant keeps parallel test processes from building the same model twice; a new build
//! removes the variant's builds of earlier sources.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crate::error::{CosimError, Result};
use crate::{hdl_dir, rtl_sources, run_command, sources};

/// Which RTL to build.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// The reference design as synthesized.
    Reference,
    /// Test only: with `INHAND_FAULT` defined, so that `+fault_round` / `+fault_drain` corrupt
    /// the convolution unit's values or timing (see `hdl_ref/rtl/conv_unit.v`).
    Faulty,
}

impl Variant {
    fn name(self) -> &'static str {
        match self {
            Variant::Reference => "reference",
            Variant::Faulty => "faulty",
        }
    }
}

/// A built test bench.
#[derive(Clone, Debug)]
pub struct Model {
    pub variant: Variant,
    pub exe: PathBuf,
    /// Wall time of the build when this call built it, `None` when it was reused.
    pub build_time: Option<Duration>,
}

const FLAGS: &[&str] = &[
    "--cc",
    "--exe",
    "--build",
    "-j",
    "2",
    "-O2",
    "--x-assign",
    "fast",
    "--x-initial",
    "0",
    "-Wno-WIDTH",
    "--top-module",
    "tb_accelerator",
    "-MAKEFLAGS",
    "OPT_FAST=-O2",
];

impl Model {
    /// Build the test bench under `work` (or reuse the build for the same sources).
    pub fn build(work: &Path, variant: Variant, verilator_version: &str) -> Result<Model> {
        let mut files = rtl_sources()?;
        let tb = hdl_dir().join("tb");
        files.extend(sources(&tb, "sv")?);
        files.extend(sources(&tb, "cpp")?);
        let mut extra = FLAGS.to_vec();
        extra.push(variant.name());
        extra.push(verilator_version);
        let hash = crate::content_hash(&files, &extra)?;
        let dir = work.join(format!("verilator-{}-{}", variant.name(), &hash[..16]));
        let exe = dir.join("obj").join("Vtb_accelerator");
        let stamp = dir.join("built");
        if stamp.exists() && exe.exists() {
            return Ok(Model {
                variant,
                exe,
                build_time: None,
            });
        }
        std::fs::create_dir_all(work).map_err(|e| CosimError::io(work, e))?;
        let lock_path = work.join(format!("verilator-{}.lock", variant.name()));
        let lock = File::create(&lock_path).map_err(|e| CosimError::io(&lock_path, e))?;
        lock.lock().map_err(|e| CosimError::io(&lock_path, e))?;
        if stamp.exists() && exe.exists() {
            return Ok(Model {
                variant,
                exe,
                build_time: None,
            });
        }
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| CosimError::io(&dir, e))?;
        }
        std::fs::create_dir_all(&dir).map_err(|e| CosimError::io(&dir, e))?;
        let t0 = Instant::now();
        let mut cmd = Command::new("verilator");
        cmd.args(FLAGS).arg("-Mdir").arg(dir.join("obj"));
        if variant == Variant::Faulty {
            cmd.arg("+define+INHAND_FAULT");
        }
        cmd.args(&files);
        run_command(&mut cmd)?;
        let build_time = t0.elapsed();
        if !exe.exists() {
            return Err(CosimError::BenchOutput {
                path: exe,
                detail: "Verilator finished but did not produce the test bench".into(),
            });
        }
        std::fs::write(&stamp, format!("{:.1} s\n", build_time.as_secs_f64()))
            .map_err(|e| CosimError::io(&stamp, e))?;
        crate::prune(work, &format!("verilator-{}-", variant.name()), &dir)?;
        Ok(Model {
            variant,
            exe,
            build_time: Some(build_time),
        })
    }
}
