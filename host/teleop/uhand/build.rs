//! Builds the uHand firmware's portable C sources (protocol parser, application logic, PCA9685
//! driver, receive ring) with the host shims (`*_host.c`) into a static library that the
//! crate links, so the Rust tests drive the firmware's own code.

const PORTABLE: [&str; 4] = ["protocol.c", "app.c", "pca9685.c", "ring.c"];
const HOST: [&str; 4] = [
    "firmware_host.c",
    "time_host.c",
    "uart_host.c",
    "twi_host.c",
];
const HEADERS: [&str; 6] = [
    "hal.h",
    "hal_host.h",
    "ring.h",
    "protocol.h",
    "pca9685.h",
    "app.h",
];

fn main() {
    let mut build = cc::Build::new();
    build
        .std("c99")
        .warnings(true)
        .extra_warnings(true)
        .warnings_into_errors(true)
        .include("firmware");
    for file in PORTABLE.iter().chain(HOST.iter()) {
        let path = format!("firmware/{file}");
        println!("cargo:rerun-if-changed={path}");
        build.file(path);
    }
    for header in HEADERS {
        println!("cargo:rerun-if-changed=firmware/{header}");
    }
    build.compile("uhand_firmware_host");
}
