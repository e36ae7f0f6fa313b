//! Waveform, trace and report outputs.

mod common;

use sim::observe::{Event, EventLog};
use sim::{Accelerator, HwConfig, Report, TraceObserver, VcdObserver};

fn small() -> HwConfig {
    let mut cfg = HwConfig::default();
    cfg.image.height = 8;
    cfg.image.width = 12;
    cfg
}

#[test]
fn vcd_has_header_and_signals() {
    let cfg = small();
    let hw = cfg.validate().unwrap();
    let stream = common::stream(2);
    let image = common::image(2, 8, 12);
    let mut buf = Vec::new();
    let mut vcd = VcdObserver::new(&mut buf, &hw).unwrap();
    let mut acc = Accelerator::from_validated(hw);
    let sim = acc.run_observed(&stream, &image, 0, &mut vcd).unwrap();
    vcd.finish(sim.stats.cycles).unwrap();
    let text = String::from_utf8(buf).unwrap();
    assert!(text.contains("$timescale 1 ps $end"), "{}", &text[..300]);
    assert!(text.contains("$scope module inhand $end"));
    for (name, width) in sim::vcd_out::SIGNALS {
        let line = text
            .lines()
            .find(|l| l.starts_with("$var wire") && l.contains(&format!(" {name} $end")))
            .unwrap_or_else(|| panic!("signal {name} missing"));
        if width > 0 {
            assert!(line.starts_with(&format!("$var wire {width} ")), "{line}");
        }
    }
    assert!(text.contains("$enddefinitions $end"));
    // Time advances in 20 ns cycles up to the end of the inference.
    let last = format!("#{}", sim.stats.cycles * 20_000);
    assert!(text.lines().any(|l| l == last), "no {last}");
}

#[test]
fn trace_has_layers_passes_records_and_stalls() {
    let cfg = small();
    let hw = cfg.validate().unwrap();
    let mut trace = TraceObserver::new(&hw);
    let mut acc = Accelerator::from_validated(hw.clone());
    let stream = common::stream(4);
    let sim = acc
        .run_observed(&stream, &common::image(4, 8, 12), 0, &mut trace)
        .unwrap();
    let mut out = Vec::new();
    trace.write(&mut out).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
    let events = v["traceEvents"].as_array().unwrap();
    let count = |cat: &str| events.iter().filter(|e| e["cat"] == cat).count();
    assert_eq!(count("layer"), 9);
    assert_eq!(count("pass"), 43);
    assert_eq!(count("link"), 43);
    assert!(count("stall") >= 1);
    // Layer spans tile the inference in simulated microseconds.
    let total: f64 = events
        .iter()
        .filter(|e| e["cat"] == "layer")
        .map(|e| e["dur"].as_f64().unwrap())
        .sum();
    assert!((total - sim.stats.cycles as f64 / 50.0).abs() < 1e-6);
}

#[test]
fn events_are_consistent_with_stats() {
    let hw = small().validate().unwrap();
    let mut log = EventLog::default();
    let mut acc = Accelerator::from_validated(hw);
    let sim = acc
        .run_observed(&common::stream(9), &common::image(9, 8, 12), 0, &mut log)
        .unwrap();
    let stall_start: Vec<u64> = log
        .events
        .iter()
        .filter_map(|(c, e)| matches!(e, Event::StallStart { .. }).then_some(*c))
        .collect();
    let stall_end: Vec<u64> = log
        .events
        .iter()
        .filter_map(|(c, e)| matches!(e, Event::StallEnd { .. }).then_some(*c))
        .collect();
    let stalled: u64 = stall_start.iter().zip(&stall_end).map(|(a, b)| b - a).sum();
    assert_eq!(stalled, sim.stats.total().stall_cycles);
    // The first record is never hidden: the inference starts with a stall of one record.
    assert_eq!(stall_start[0], 0);
    assert_eq!(stall_end[0], acc.hw().timing().record_cycles);
}

#[test]
fn vcd_and_trace_together() {
    let hw = small().validate().unwrap();
    let mut buf = Vec::new();
    let mut both = (
        Some(VcdObserver::new(&mut buf, &hw).unwrap()),
        Some(TraceObserver::new(&hw)),
    );
    let mut acc = Accelerator::from_validated(hw);
    let sim = acc
        .run_observed(&common::stream(3), &common::image(3, 8, 12), 0, &mut both)
        .unwrap();
    let (vcd, trace) = both;
    vcd.unwrap().finish(sim.stats.cycles).unwrap();
    assert!(
        trace.unwrap().to_json()["traceEvents"]
            .as_array()
            .unwrap()
            .len()
            > 100
    );
    assert!(buf.len() > 1000);
}

#[test]
fn report_json_shape() {
    let hw = HwConfig::default().validate().unwrap();
    let report = sim::estimate(&hw);
    let v: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
    let fields = [
        "name",
        "cycles",
        "compute_cycles",
        "stall_cycles",
        "ms",
        "dsp_utilisation",
        "gops",
        "bram_reads",
        "bram_writes",
        "energy_mj",
        "mcu_ms",
        "speedup",
    ];
    assert_eq!(v["layers"].as_array().unwrap().len(), 9);
    for f in fields {
        assert!(v["layers"][0].get(f).is_some(), "layer field {f}");
        assert!(v["total"].get(f).is_some(), "total field {f}");
    }
    for f in ["mop", "mean_gops", "power_w", "gop_per_j"] {
        assert!(v["total"][f].is_number(), "total field {f}");
    }
    assert!(v["mcu_model"].as_str().unwrap().contains("estimate"));
    let csv = report.to_csv();
    assert_eq!(csv.lines().count(), 11);
    assert!(csv.lines().last().unwrap().starts_with("total,273188,"));
    let text = report.to_string();
    assert!(text.contains("conv3") && text.contains("estimate"));
    let _: &Report = &report;
}
