//! Wireshark's dissectors for the tests that check our captures: `tshark` (Debian's package,
//! installed with [`crate::apt`] when missing, never skipped) run over a pcap file with
//! numeric addresses and the IP and UDP checksums checked.

use std::path::Path;
use std::process::Command;

/// The display filter of every packet Wireshark calls malformed or gives an expert error
/// (bad checksums included).
pub const FLAGGED: &str = "_ws.malformed || _ws.expert.severity >= 0x00800000";

/// Whether `tshark --version` runs.
pub fn installed() -> bool {
    Command::new("tshark")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Installs tshark when it is missing, under the lock file `tshark.lock` in `lock_dir`.
pub fn ensure(lock_dir: &Path) -> Result<(), crate::apt::AptError> {
    crate::apt::install_locked(&lock_dir.join("tshark.lock"), || {
        if installed() {
            Vec::new()
        } else {
            vec!["tshark"]
        }
    })
}

/// tshark's standard output for the capture `path` read with `args`. A test helper: panics
/// with tshark's error output when it fails.
pub fn run(path: &Path, args: &[&str]) -> String {
    let out = Command::new("tshark")
        .arg("-n")
        .arg("-r")
        .arg(path)
        .args([
            "-o",
            "ip.check_checksum:TRUE",
            "-o",
            "udp.check_checksum:TRUE",
        ])
        .args(args)
        .output()
        .expect("tshark runs");
    assert!(
        out.status.success(),
        "tshark {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("tshark prints UTF-8")
}

/// A field value as tshark prints it: decimal, or hexadecimal with `0x`.
pub fn number(s: &str) -> u64 {
    match s.strip_prefix("0x") {
        Some(h) => u64::from_str_radix(h, 16).unwrap_or_else(|_| panic!("not a number: {s:?}")),
        None => s.parse().unwrap_or_else(|_| panic!("not a number: {s:?}")),
    }
}
