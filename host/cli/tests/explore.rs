//! `inhand explore`: a sweep over a grid of hardware fields, its CSV, fronts and plot, points
//! checked against `inhand simulate` cycle for cycle, and the refusals of bad grid files.

mod common;

use std::path::Path;

use common::{fails, ok, root};

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn csv_rows(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

#[test]
fn the_example_grid_sweeps_with_csv_fronts_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let grid = root().join("docs/explore_grid.toml");
    let (csv, svg) = (dir.path().join("sweep.csv"), dir.path().join("pareto.svg"));
    let out = ok(&[
        "explore",
        "--grid",
        grid.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(out.contains(": 256 points, "), "{out}");
    // The XC7A35T has 90 DSP48E1: 12 lanes of 9 taps (108) never fit it.
    assert!(out.contains("DSPs over the device's budget"), "{out}");
    // Five camera banks need more RAMB36 than the XC7A50T's 75.
    assert!(out.contains("RAMB36 over the device's budget"), "{out}");
    assert!(out.contains("Pareto front, latency against DSPs"), "{out}");
    let (header, rows) = csv_rows(&std::fs::read_to_string(&csv).unwrap());
    assert_eq!(
        header,
        [
            "device",
            "clock_mhz",
            "lanes",
            "link.byte_period_ns",
            "bram.camera_banks",
            "cycles",
            "ms",
            "gops",
            "mj",
            "dsps",
            "ramb36",
            "mcu_speedup",
            "on_front"
        ]
    );
    assert!(!rows.is_empty() && rows.len() < 256);
    assert!(
        rows.iter()
            .all(|r| r.len() == header.len() && r[0] != "XC7A35T")
    );
    assert!(rows.iter().any(|r| r[12] == "dsp" || r[12] == "both"));
    assert!(rows.iter().any(|r| r[12] == "energy" || r[12] == "both"));
    let svg = std::fs::read_to_string(&svg).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("Pareto front"));
    let json = ok(&["explore", "--grid", grid.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["points"], 256);
    assert_eq!(
        v["kept"].as_u64().unwrap() as usize,
        rows.len(),
        "JSON and CSV agree"
    );
    assert!(!v["front_latency_energy"].as_array().unwrap().is_empty());
}

/// A few points of a sweep give exactly the cycles of `inhand simulate` with the same fields.
#[test]
fn points_match_simulate_cycle_for_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let grid = write(
        dir.path(),
        "grid.toml",
        "device = [\"XC7A100T\"]\nclock_mhz = [50.0, 120.0]\nlanes = [12, 16]\n[link]\nbyte_period_ns = [740.0, 60.0]\nheader_bytes = [0, 3]\n",
    );
    let csv = dir.path().join("s.csv");
    ok(&["explore", "--grid", &grid, "--out", csv.to_str().unwrap()]);
    let (_, rows) = csv_rows(&std::fs::read_to_string(&csv).unwrap());
    assert_eq!(rows.len(), 16);
    for r in rows.iter().step_by(5) {
        let hw = write(
            dir.path(),
            "hw.toml",
            &format!(
                "clock_mhz = {}\nlanes = {}\n[link]\nbyte_period_ns = {}\nheader_bytes = {}\n[device]\nname = \"XC7A100T\"\ndsp48 = 240\nramb36 = 135\n",
                r[1], r[2], r[3], r[4]
            ),
        );
        let json = ok(&["simulate", "--hw", &hw, "--json"]);
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let cycles = v["total"]["cycles"]
            .as_u64()
            .expect("simulate reports its cycles");
        assert_eq!(cycles.to_string(), r[5], "row {r:?}");
    }
}

#[test]
fn bad_grids_name_the_file_field_and_value_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("never.csv");
    for (text, want) in [
        ("clock_mhz = [50.0]\nflux = [1]\n", "unknown field `flux`"),
        (
            "[link]\nbyte_period_ns = []\n",
            "field `link.byte_period_ns`: the list is empty",
        ),
        (
            "lanes = [12, \"many\"]\n",
            "field `lanes`: value `\"many\"` is not a non-negative integer",
        ),
        (
            "lanes = [12.5]\n",
            "field `lanes`: value `12.5` is not a non-negative integer",
        ),
        (
            "clock_mhz = 50.0\n",
            "field `clock_mhz`: `50.0` is not a list",
        ),
        (
            "clock_mhz = [50.0, 900.0]\n",
            "field `clock_mhz`: value `900.0` is refused",
        ),
        ("device = [\"XC7K325T\"]\n", "unknown part `XC7K325T`"),
        (
            "[device]\nname = [\"XC7A35T\"]\n",
            "unknown field `device.name`",
        ),
        (
            "device = [90]\n",
            "field `device`: value `90` is not a part name",
        ),
        ("clock_mhz = [50.0\n", "cannot parse the grid at line 1"),
    ] {
        let grid = write(dir.path(), "bad.toml", text);
        let err = fails(&["explore", "--grid", &grid, "--out", csv.to_str().unwrap()]);
        assert!(err.contains(&grid), "{text:?}: {err}");
        assert!(err.contains(want), "{text:?}: {err}");
        assert!(!csv.exists(), "{text:?} left a file");
    }
    let missing = dir.path().join("missing.toml");
    let err = fails(&["explore", "--grid", missing.to_str().unwrap()]);
    assert!(err.contains("missing.toml"), "{err}");
}
