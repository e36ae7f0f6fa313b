//! Hostile input to the CLI: a closed stdout, files that are missing, folders, devices or
//! truncated, and flash images with bad tables. Each ends with one clear message (each cause
//! once, no Rust `Debug` text) or, for a closed stdout, quietly.

mod common;

use std::io::Read;
use std::process::{Command, Stdio};

use common::{example, fails, s};

/// Run `inhand args` with a stdout whose reader is already gone; returns (exit code, stderr).
fn with_closed_stdout(args: &[&str]) -> (Option<i32>, String) {
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    let mut child = Command::new(env!("CARGO_BIN_EXE_inhand"))
        .args(args)
        .stdout(writer)
        .stderr(Stdio::piped())
        .spawn()
        .expect("running inhand");
    let mut err = String::new();
    child
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut err)
        .expect("stderr");
    (child.wait().expect("wait").code(), err)
}

#[test]
fn a_closed_stdout_ends_quietly_with_the_sigpipe_status() {
    let pkg = example().join("example.inhand");
    for args in [
        &["estimate"][..],
        &["package", "show", s(&pkg)],
        &["package", "show", s(&pkg), "--json"],
        &["flash", "--help"],
    ] {
        let (code, err) = with_closed_stdout(args);
        if args.contains(&"--help") {
            // clap prints help itself; it must not panic either.
            assert!(!err.contains("panicked"), "{args:?}: {err}");
            continue;
        }
        assert_eq!(code, Some(141), "{args:?}: {err}");
        assert_eq!(err, "", "{args:?}");
    }
}

#[test]
fn unreadable_files_give_one_message_each_cause_once() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("missing.inhand");
    let err = fails(&["package", "show", s(&missing)]);
    assert_eq!(
        err,
        format!(
            "error: {}: No such file or directory (os error 2)\n",
            missing.display()
        )
    );
    let err = fails(&["package", "show", s(tmp.path())]);
    assert_eq!(
        err,
        format!(
            "error: {}: Is a directory (os error 21)\n",
            tmp.path().display()
        )
    );
    let err = fails(&["package", "show", "/dev/zero"]);
    assert_eq!(
        err,
        "error: /dev/zero: larger than the 16777216-byte limit for inhand package\n"
    );
    for args in [
        &["estimate", "--hw", "/dev/zero"][..],
        &["simulate", "--hw", "/dev/zero"],
    ] {
        let err = fails(args);
        assert_eq!(
            err,
            "error: /dev/zero: larger than the 1048576-byte limit for hardware configuration\n",
            "{args:?}"
        );
    }
    let err = fails(&["flash", "show", "/dev/zero"]);
    assert_eq!(
        err,
        "error: /dev/zero: larger than the 2097152-byte limit for flash image\n"
    );
    let err = fails(&["estimate", "--hw", s(&missing)]);
    assert_eq!(
        err,
        format!(
            "error: {}: No such file or directory (os error 2)\n",
            missing.display()
        )
    );
}

#[test]
fn a_truncated_package_is_refused_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(example().join("example.inhand")).unwrap();
    let cut = tmp.path().join("cut.inhand");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    for args in [
        &["package", "show", s(&cut)][..],
        &["simulate", "--package", s(&cut)],
        &[
            "flash",
            "--package",
            s(&cut),
            "--out",
            s(&tmp.path().join("f.bin")),
        ],
    ] {
        let err = fails(args);
        let want = format!("error: {}: not a valid inhand package", cut.display());
        assert!(err.starts_with(&want), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.len() < 400, "{err}");
        assert!(
            !err.contains("{ ") && !err.contains("Error"),
            "Debug text: {err}"
        );
    }
    assert!(!tmp.path().join("f.bin").exists());
}

#[test]
fn flash_images_with_hostile_tables_are_refused_naming_entry_and_offset() {
    let tmp = tempfile::tempdir().unwrap();
    let pkg = example().join("example.inhand");
    let good = tmp.path().join("good.bin");
    common::ok(&["flash", "--package", s(&pkg), "--out", s(&good)]);
    let bytes = std::fs::read(&good).unwrap();
    // Entry 0 (offset 20): a non-zero reserved byte at 20 + 45, with the table CRC made good.
    let mut b = bytes.clone();
    b[20 + 46] = 1;
    let mut h = crc32fast::Hasher::new();
    h.update(&b[..16]);
    h.update(&b[20..20 + 48]);
    b[16..20].copy_from_slice(&h.finalize().to_le_bytes());
    let bad = tmp.path().join("reserved.bin");
    std::fs::write(&bad, &b).unwrap();
    let err = fails(&["flash", "show", s(&bad)]);
    assert_eq!(
        err,
        format!(
            "error: {}: not a valid flash image: object 0 (`example`): reserved bytes at offset 65 are [00, 01, 00], must be zero\n",
            bad.display()
        )
    );
}

#[test]
fn flags_an_experiment_does_not_use_are_refused_and_left_out_of_its_help() {
    for (which, flag, value) in [
        ("handover", "--margin", "10"),
        ("handover", "--fingers", "thumb"),
        ("pencil", "--margin", "10"),
        ("pencil", "--fingers", "thumb"),
        ("catch", "--periods", "2"),
    ] {
        let err = fails(&["scenario", which, flag, value, "--trials", "1"]);
        assert!(
            err.contains(&format!("unexpected argument '{flag}'")),
            "{which} {flag}: {err}"
        );
        let help = common::ok(&["scenario", which, "--help"]);
        assert!(!help.contains(flag), "{which} --help lists {flag}:\n{help}");
    }
    let help = common::ok(&["scenario", "catch", "--help"]);
    assert!(
        help.contains("--margin") && help.contains("--fingers"),
        "{help}"
    );
    for which in ["handover", "pencil"] {
        let help = common::ok(&["scenario", which, "--help"]);
        assert!(help.contains("--periods"), "{help}");
    }
    let err = fails(&["scenario", "catch", "--trials", "0"]);
    assert!(err.contains("--trials"), "{err}");
}
