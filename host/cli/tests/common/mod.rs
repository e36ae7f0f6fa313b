//! Helpers shared by the CLI tests: run the `inhand` binary and check its outcome.

#![allow(dead_code)] // each test file uses a different subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .expect("workspace root")
        .to_path_buf()
}

pub fn example() -> PathBuf {
    root().join("weights/example")
}

pub fn inhand(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_inhand"))
        .args(args)
        .output()
        .expect("running inhand")
}

pub fn ok(args: &[&str]) -> String {
    let out = inhand(args);
    assert!(
        out.status.success(),
        "inhand {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

pub fn fails(args: &[&str]) -> String {
    let out = inhand(args);
    assert!(!out.status.success(), "inhand {args:?} should fail");
    String::from_utf8(out.stderr).expect("utf-8 output")
}

pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A Python with the `mcap` package (1.6.0) and `jsonschema` (4.26.0), installed into a
/// virtual environment under the test target's temporary folder when missing.
pub fn mcap_python() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("mcap-venv");
    inhand_tests::pip::venv(
        &dir,
        &["mcap==1.6.0", "jsonschema==4.26.0"],
        &["mcap", "jsonschema"],
    )
    .unwrap_or_else(|e| panic!("the Python environment: {e}"))
}
