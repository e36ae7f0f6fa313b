//! Replays every file of `fuzz/corpus/<target>/` and `fuzz/regressions/<target>/` through the
//! contract of its target, on stable Rust: the fuzzers' corpora and every crash they found stay
//! tested in CI without nightly or libFuzzer.
//!
//! Every target must have a non-empty corpus folder, and every folder must belong to a target,
//! so a renamed target or a lost corpus fails here instead of replaying nothing.

use std::path::{Path, PathBuf};

use inhand_fuzz::CONTRACTS;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

/// The files of `dir`, sorted by name; none when `dir` does not exist.
fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .map(|e| e.expect("reading a corpus folder").path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
}

/// The names of the folders in `dir`.
fn folders(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("reading a folder").path())
        .filter(|p| p.is_dir())
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Run `check` on every file, naming the file that broke the contract.
fn replay(check: fn(&[u8]), files: &[PathBuf]) {
    for file in files {
        let data = std::fs::read(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        if std::panic::catch_unwind(|| check(&data)).is_err() {
            panic!("{} breaks its target's contract", file.display());
        }
    }
}

#[test]
fn every_folder_belongs_to_a_target() {
    for kind in ["corpus", "regressions"] {
        for name in folders(&root().join(kind)) {
            assert!(
                CONTRACTS.iter().any(|c| c.name == name),
                "fuzz/{kind}/{name} belongs to no target"
            );
        }
    }
}

#[test]
fn corpora_replay() {
    for c in CONTRACTS {
        let files = files(&root().join("corpus").join(c.name));
        assert!(
            !files.is_empty(),
            "fuzz/corpus/{} is missing or empty: every target keeps its corpus",
            c.name
        );
        replay(c.check, &files);
    }
}

#[test]
fn regressions_replay() {
    for name in folders(&root().join("regressions")) {
        let c = CONTRACTS.iter().find(|c| c.name == name);
        let files = files(&root().join("regressions").join(&name));
        assert!(!files.is_empty(), "fuzz/regressions/{name} is empty");
        if let Some(c) = c {
            replay(c.check, &files);
        }
    }
}
