//! The simulator's VCD waveforms (`inhand simulate --vcd`) open in GTKWave: GTKWave's own
//! converter `vcd2fst` reads them without a word on its output, and the FST it writes, read
//! back by GTKWave's `fst2vcd`, holds exactly the signals, widths and value changes of the
//! VCD. GTKWave is installed when missing (`hdl_cosim::tools::ensure_gtkwave`); a missing
//! tool fails the test.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use hdl_cosim::tools::ensure_gtkwave;
use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::TestRunner;
use sim::{Accelerator, HwConfig, VcdObserver};

fn work() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("gtkwave")
}

/// Signals (name -> width) and value changes (time, name, value) of a VCD text.
struct Wave {
    signals: BTreeMap<String, u32>,
    changes: Vec<(u64, String, u64)>,
    last_time: u64,
}

fn parse(text: &[u8], what: &str) -> Wave {
    use vcd::{Command as C, Value};
    let mut names = BTreeMap::new();
    let mut signals = BTreeMap::new();
    let mut changes = Vec::new();
    let mut time = 0;
    let bits = |v: &mut dyn Iterator<Item = Value>| {
        v.fold(0u64, |acc, b| {
            let bit = match b {
                Value::V0 => 0,
                Value::V1 => 1,
                other => panic!("{what}: value {other}"),
            };
            acc << 1 | bit
        })
    };
    for command in vcd::Parser::new(text) {
        match command.unwrap_or_else(|e| panic!("{what}: {e}")) {
            C::VarDef(_, width, id, name, _) => {
                names.insert(id, name.clone());
                signals.insert(name, width);
            }
            C::Timestamp(t) => time = t,
            C::ChangeScalar(id, v) => {
                changes.push((time, names[&id].clone(), bits(&mut std::iter::once(v))))
            }
            C::ChangeVector(id, v) => changes.push((time, names[&id].clone(), bits(&mut v.iter()))),
            _ => {}
        }
    }
    changes.sort();
    Wave {
        signals,
        changes,
        last_time: time,
    }
}

fn run(tool: &str, args: &[&Path]) -> Vec<u8> {
    let out = Command::new(tool)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{tool}: {e}"));
    assert!(
        out.status.success(),
        "{tool} {args:?}: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// Simulate `cfg`, write its VCD into `dir`, convert it with GTKWave and compare.
fn check(name: &str, cfg: &HwConfig) {
    ensure_gtkwave(&work()).unwrap_or_else(|e| panic!("{e}"));
    let dir = work().join(name);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let hw = cfg.validate().unwrap();
    let mut vcd = Vec::new();
    let mut obs = VcdObserver::new(&mut vcd, &hw).unwrap();
    let mut acc = Accelerator::from_validated(hw);
    let mut runner = TestRunner::deterministic();
    let stream = inhand_tests::stream()
        .new_tree(&mut runner)
        .expect("a random stream")
        .current();
    let shape = quant::Shape::new(3, cfg.image.height, cfg.image.width);
    let image = inhand_tests::noise_map(shape, 7);
    let sim = acc.run_observed(&stream, &image, 0, &mut obs).unwrap();
    obs.finish(sim.stats.cycles).unwrap();
    let vcd_path = dir.join("run.vcd");
    let fst_path = dir.join("run.fst");
    std::fs::write(&vcd_path, &vcd).unwrap();
    let _ = std::fs::remove_file(&fst_path);

    let out = Command::new("vcd2fst")
        .arg(&vcd_path)
        .arg(&fst_path)
        .output()
        .expect("vcd2fst runs");
    assert!(out.status.success(), "vcd2fst: {}", out.status);
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(said.trim().is_empty(), "vcd2fst printed: {said}");

    let ours = parse(&vcd, "the simulator's VCD");
    let back = parse(&run("fst2vcd", &[&fst_path]), "fst2vcd's VCD");
    assert_eq!(back.signals, ours.signals);
    assert_eq!(ours.signals.len(), sim::vcd_out::SIGNALS.len());
    assert_eq!(back.changes.len(), ours.changes.len());
    if let Some(i) = (0..ours.changes.len()).find(|&i| back.changes[i] != ours.changes[i]) {
        panic!(
            "change {i}: GTKWave has {:?}, the VCD {:?}",
            back.changes[i], ours.changes[i]
        );
    }
    // The waveform spans the whole inference at the configured clock.
    let period_ps = (1e6 / cfg.clock_mhz).round() as u64;
    assert_eq!(ours.last_time, sim.stats.cycles * period_ps);
    assert!(back.last_time >= ours.changes.last().unwrap().0);
}

#[test]
fn a_small_inference_opens_in_gtkwave() {
    let mut cfg = HwConfig::default();
    cfg.image.height = 8;
    cfg.image.width = 12;
    check("small", &cfg);
}

#[test]
fn a_full_size_inference_at_another_clock_opens_in_gtkwave() {
    let cfg = HwConfig {
        clock_mhz: 80.0,
        ..Default::default()
    };
    check("full", &cfg);
}
