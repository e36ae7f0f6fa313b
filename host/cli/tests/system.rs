//! End-to-end tests of the in-hand system commands (`inhand flash`, `inhand scenario`) on the
//! shipped red-object example package; scenario runs use small trial counts.

mod common;

use common::{example, fails, ok, s};

fn package() -> String {
    s(&example().join("example.inhand")).to_string()
}

#[test]
fn flash_images_are_built_checked_and_refused_when_bad() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("flash.bin");
    let pkg = package();
    let text = ok(&["flash", "--package", &pkg, "--out", s(&out)]);
    assert!(text.contains("1 object classes, 4884 bytes"), "{text}");
    assert!(text.contains("example"));
    let shown: serde_json::Value =
        serde_json::from_str(&ok(&["flash", "show", s(&out), "--json"])).unwrap();
    assert_eq!(shown["objects"][0]["name"], "example");
    assert_eq!(shown["objects"][0]["records"], 43);
    assert_eq!(shown["bytes"], 4884);

    // The same object twice, or an image over the flash size: refused, nothing written.
    let dup = tmp.path().join("dup.bin");
    let err = fails(&["flash", "--package", &pkg, &pkg, "--out", s(&dup)]);
    assert!(err.contains("`example` appears twice"), "{err}");
    let err = fails(&[
        "flash",
        "--package",
        &pkg,
        "--out",
        s(&dup),
        "--flash-bytes",
        "4000",
    ]);
    assert!(err.contains("over by 884"), "{err}");
    assert!(!dup.exists());

    // Truncated and corrupted images name what is wrong.
    let bytes = std::fs::read(&out).unwrap();
    let cut = tmp.path().join("cut.bin");
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    let err = fails(&["flash", "show", s(&cut)]);
    assert!(err.contains("truncated image"), "{err}");
    let bad = tmp.path().join("bad.bin");
    let mut b = bytes.clone();
    b[2_000] ^= 0x10;
    std::fs::write(&bad, &b).unwrap();
    let err = fails(&["flash", "show", s(&bad)]);
    assert!(err.contains("object `example`: stream CRC-32"), "{err}");
    let err = fails(&["scenario", "catch", "--flash", s(&bad), "--trials", "1"]);
    assert!(err.contains("not a valid flash image"), "{err}");

    // The loader streams the class to the simulated FPGA; the MCU reference agrees.
    let inferred: serde_json::Value =
        serde_json::from_str(&ok(&["flash", "infer", s(&out), "--json"])).unwrap();
    assert_eq!(inferred["fpga_cycles"], 273_188);
    assert_eq!(inferred["link_transfers"], 43);
    assert_eq!(inferred["masks_equal"], true);
    let mcu = inferred["mcu"]["total_ms"].as_f64().unwrap();
    assert!((mcu / 1358.0 - 1.0).abs() < 0.025, "{mcu}");
    let err = fails(&["flash", "infer", s(&out), "--object", "drill"]);
    assert!(err.contains("no object class `drill`"), "{err}");
}

#[test]
fn catch_scenario_json_plot_and_bad_arguments() {
    let tmp = tempfile::tempdir().unwrap();
    let pkg = package();
    let plot = tmp.path().join("catch.svg");
    let args = [
        "scenario",
        "catch",
        "--package",
        &pkg,
        "--paint",
        "0.85,0.1,0.1",
        "--trials",
        "2",
        "--seed",
        "4",
        "--json",
        "--plot",
        s(&plot),
    ];
    let j: serde_json::Value = serde_json::from_str(&ok(&args)).unwrap();
    assert_eq!(j["experiment"], "catch");
    assert_eq!(j["object"], "example");
    let trials = j["report"]["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 2);
    for t in trials {
        if t["caught"] == true {
            let b = &t["breakdown"];
            let sum: f64 = [
                "wait_for_frame",
                "exposure_and_readout",
                "five_camera_processing",
                "ethercat_to_pc",
                "controller",
                "ethercat_to_hand",
                "finger_motion",
            ]
            .iter()
            .map(|k| b[k].as_f64().unwrap())
            .sum();
            assert!((sum - t["response_ms"].as_f64().unwrap()).abs() < 0.05);
        }
    }
    assert_eq!(j["report"]["summary"]["system"]["frame_bytes"], 118);
    let load = j["bus_load"].as_array().unwrap();
    assert_eq!(load[0]["wire_bytes_per_cycle"], 138);
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("Ruler catch"));
    // The same seed gives the same trials.
    let again: serde_json::Value = serde_json::from_str(&ok(&args)).unwrap();
    assert_eq!(again["report"]["trials"], j["report"]["trials"]);

    let bad_plot = tmp.path().join("catch.jpg");
    let err = fails(&[
        "scenario",
        "catch",
        "--package",
        &pkg,
        "--trials",
        "1",
        "--plot",
        s(&bad_plot),
    ]);
    assert!(err.contains("must end in .svg or .png"), "{err}");
    assert!(!bad_plot.exists());
    let err = fails(&["scenario", "catch", "--package", &pkg, "--object", "ruler"]);
    assert!(
        err.contains("object `ruler` is not in the flash image (it holds: example)"),
        "{err}"
    );
    let err = fails(&[
        "scenario",
        "catch",
        "--package",
        &pkg,
        "--link-errors",
        "1.5",
    ]);
    assert!(
        err.contains("link errors = 1.5: must be a probability"),
        "{err}"
    );
    let err = fails(&["scenario", "catch", "--package", &pkg, "--paint", "red"]);
    assert!(err.contains("R,G,B"), "{err}");
}

#[test]
fn pencil_scenario_reports_the_count_over_time() {
    let tmp = tempfile::tempdir().unwrap();
    let pkg = package();
    let plot = tmp.path().join("pencil.png");
    let j: serde_json::Value = serde_json::from_str(&ok(&[
        "scenario",
        "pencil",
        "--package",
        &pkg,
        "--paint",
        "0.85,0.1,0.1",
        "--seed",
        "3",
        "--json",
        "--plot",
        s(&plot),
    ]))
    .unwrap();
    let t = &j["report"]["trials"][0];
    let trace = t["trace"].as_array().unwrap();
    // One point per camera period (96 ms) until the halt or the end of the 5 s sweep.
    assert!(trace.len() >= 10, "{}", trace.len());
    let halt = t["halt_ms"].as_f64();
    if let Some(h) = halt {
        let last = trace.last().unwrap()[1].as_u64().unwrap();
        assert!(last >= t["threshold"].as_u64().unwrap());
        assert!(trace.iter().all(|p| p[0].as_f64().unwrap() <= h));
    }
    let png = std::fs::read(&plot).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn the_scenarios_default_to_the_shipped_weights() {
    let tmp = tempfile::tempdir().unwrap();
    let w = |o: &str| s(&common::root().join(format!("weights/{o}/{o}.inhand"))).to_string();
    let out = tmp.path().join("flash.bin");
    let text = ok(&[
        "flash",
        "--package",
        &w("ruler"),
        &w("drill"),
        &w("pencil"),
        "--out",
        s(&out),
    ]);
    // 20-byte header, three 48-byte table entries, three 4,816-byte streams.
    assert!(text.contains("3 object classes, 14612 bytes"), "{text}");
    let shown = ok(&["flash", "show", s(&out)]);
    for o in ["ruler", "drill", "pencil"] {
        assert!(shown.contains(o), "{shown}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&ok(&["scenario", "catch", "--trials", "2", "--json"])).unwrap();
    assert_eq!(j["object"], "ruler");
    assert!(
        j["weights"]
            .as_str()
            .unwrap()
            .contains("weights/ruler/ruler.inhand")
    );
    let j: serde_json::Value = serde_json::from_str(&ok(&[
        "scenario",
        "handover",
        "--flash",
        s(&out),
        "--trials",
        "1",
        "--json",
    ]))
    .unwrap();
    assert_eq!(j["object"], "drill");
    assert_eq!(j["report"]["trials"].as_array().unwrap().len(), 1);
}
