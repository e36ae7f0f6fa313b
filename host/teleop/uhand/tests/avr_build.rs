//! Builds the real AVR firmware with its Makefile (avr-gcc -mmcu=atmega328p -Os) and checks
//! that it fits the Arduino Uno: 32 KB flash less the 0.5 KB bootloader, 2 KB RAM. The Debian
//! toolchain is installed when missing (docs/teleop/uhand.md, section 3).

use std::path::Path;
use std::process::Command;

use inhand_tests::apt;

/// Pinned Debian (bookworm) packages of the AVR toolchain.
const PACKAGES: [&str; 3] = [
    "gcc-avr=1:5.4.0+Atmel3.6.2-3",
    "avr-libc=1:2.0.0+Atmel3.6.2-3",
    "binutils-avr=2.26.20160125+Atmel3.6.2-4",
];
/// ATmega328P flash, less the Uno's 512-byte bootloader.
const FLASH_LIMIT: u64 = 32 * 1024 - 512;
const RAM_LIMIT: u64 = 2 * 1024;

fn installed_version(package: &str) -> Option<String> {
    let out = Command::new("dpkg-query")
        .args(["-W", "-f=${Version}", package])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// The pinned packages that are absent or of another version.
fn missing() -> Vec<&'static str> {
    PACKAGES
        .iter()
        .filter(|p| {
            let (name, version) = p.split_once('=').unwrap();
            installed_version(name).as_deref() != Some(version)
        })
        .copied()
        .collect()
}

/// Section sizes from `avr-size -A`.
fn sections(elf: &Path) -> Vec<(String, u64)> {
    let out = Command::new("avr-size")
        .arg("-A")
        .arg(elf)
        .output()
        .expect("avr-size runs");
    assert!(
        out.status.success(),
        "avr-size: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            let name = f.next()?;
            let size = f.next()?.parse().ok()?;
            name.starts_with('.').then(|| (name.to_string(), size))
        })
        .collect()
}

#[test]
fn the_avr_firmware_builds_and_fits_the_uno() {
    let lock = Path::new(env!("CARGO_TARGET_TMPDIR")).join("avr-tools.lock");
    apt::install_locked(&lock, missing)
        .unwrap_or_else(|e| panic!("installing the AVR toolchain: {e}"));
    assert!(
        missing().is_empty(),
        "still missing after the install: {:?}",
        missing()
    );
    let build = tempfile::tempdir().unwrap();
    let firmware = Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware");
    let out = Command::new("make")
        .arg("-C")
        .arg(&firmware)
        .arg(format!("BUILD={}", build.path().display()))
        .output()
        .expect("make runs");
    assert!(
        out.status.success(),
        "make failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let elf = build.path().join("uhand.elf");
    assert!(build.path().join("uhand.hex").is_file());
    let s = sections(&elf);
    let size = |name: &str| s.iter().find(|(n, _)| n == name).map_or(0, |(_, v)| *v);
    let flash = size(".text") + size(".data");
    let ram = size(".data") + size(".bss") + size(".noinit");
    println!("uhand.elf: flash {flash} B of {FLASH_LIMIT}, static RAM {ram} B of {RAM_LIMIT}");
    assert!(size(".text") > 1000, "no code? {s:?}");
    assert!(flash <= FLASH_LIMIT, "flash {flash} B > {FLASH_LIMIT} B");
    assert!(ram <= RAM_LIMIT, "RAM {ram} B > {RAM_LIMIT} B");
}
