//! Hostile hardware TOML (design.md section 5): every field is held to a stated bound with
//! checked arithmetic, a refusal names the field and its bound, and no text makes
//! `validate`, `estimate` or the accelerator's construction panic, overflow or allocate beyond
//! the bounds.

use proptest::prelude::*;
use sim::config::{MAX_PIPELINE, limits};
use sim::{Accelerator, HwConfig, SimError};

/// Parse and validate `toml`; the error's text.
fn refusal(toml: &str) -> String {
    let cfg = HwConfig::from_toml(toml).unwrap_or_else(|e| panic!("{toml}: {e}"));
    match cfg.validate() {
        Ok(_) => panic!("{toml}: accepted"),
        Err(e) => e.to_string(),
    }
}

/// `toml` is refused naming `field` and `bound`.
fn refused(toml: &str, field: &str, bound: &str) {
    let e = refusal(toml);
    assert!(
        e.contains(field) && e.contains(bound),
        "{toml}: `{e}` should name {field} and {bound}"
    );
}

#[test]
fn an_image_side_of_2_pow_62_is_refused_not_wrapped() {
    // Before: 2^62 x 72 wrapped the pixel count and the configuration "fit".
    refused(
        "[image]\nwidth = 4611686018427387904\n",
        "image.width = 4611686018427387904",
        "8..=512",
    );
    refused("[image]\nheight = 516\n", "image.height = 516", "8..=512");
    refused("[image]\nwidth = 4\n", "image.width = 4", "8..=512");
    refused("[image]\nwidth = 90\n", "image = 90x72", "multiples of 4");
}

#[test]
fn a_ramb36_of_4_gib_is_refused_before_any_bank_is_allocated() {
    // Before: every image passed the BRAM budget and the line buffers allocated terabytes.
    refused(
        "[bram]\nramb36_bytes = 4294967296\n",
        "bram.ramb36_bytes = 4294967296",
        "1..=4608",
    );
    refused(
        "[bram]\nramb36_bytes = 0\n",
        "bram.ramb36_bytes = 0",
        "1..=4608",
    );
    refused(
        "[bram]\ncamera_banks = 1000\n[device]\nramb36 = 100000\n",
        "bram.camera_banks = 1000",
        "1..=16",
    );
}

#[test]
fn a_pipeline_stage_of_2_pow_32_minus_1_is_refused_not_summed_into_19() {
    // Before: the u32 stage sum wrapped to 19 and a wrong table printed with exit 0.
    refused(
        "[pipeline]\nwrite = 4294967295\n",
        "write = 4294967295",
        &format!("1..={MAX_PIPELINE}"),
    );
    refused("[pipeline]\nshift = 0\n", "shift = 0", "1..=");
    refused(
        "[pipeline]\nmultiply = 40\ntap_tree = 40\n",
        "pipeline = 96",
        "63 cycles",
    );
}

#[test]
fn negative_zero_and_infinite_coefficients_are_refused() {
    // Before: such MCU coefficients printed `-inf` columns.
    for value in ["-1.0", "0.0", "inf", "-inf", "nan", "1e300"] {
        for field in [
            "cycles_per_mult",
            "cycles_per_conv_output",
            "cycles_per_pool_input",
            "cycles_per_upsample_output",
        ] {
            refused(
                &format!("[mcu]\n{field} = {value}\n"),
                &format!("mcu.{field} = "),
                "(0, 1000000]",
            );
        }
        for field in ["dsp_pj", "bram_pj", "clock_pj", "link_pj"] {
            refused(
                &format!("[energy]\n{field} = {value}\n"),
                &format!("energy.{field} = "),
                "(0, 1000000000] pJ",
            );
        }
        refused(
            &format!("[energy]\nstatic_w = {value}\n"),
            "energy.static_w = ",
            "(0, 1000] W",
        );
    }
    refused(
        "[mcu]\nclock_mhz = 0.5\n",
        "mcu.clock_mhz = 0.5",
        "[1, 10000] MHz",
    );
    // A huge value prints with an exponent, not 301 digits.
    refused(
        "[mcu]\ncycles_per_mult = 1e300\n",
        "mcu.cycles_per_mult = 1e300",
        "(0, 1000000]",
    );
}

#[test]
fn work_setting_fields_are_bounded() {
    // Before: each of these made one inference take billions of cycles.
    refused(
        "[link]\nheader_bytes = 3037000500\n",
        "link.header_bytes = 3037000500",
        "0..=255",
    );
    refused(
        "clock_mhz = 1e9\n",
        "clock_mhz = 1000000000",
        "[1, 500] MHz",
    );
    refused("clock_mhz = 0.0\n", "clock_mhz = 0", "[1, 500] MHz");
    refused(
        "[link]\nbyte_period_ns = 1e7\n",
        "link.byte_period_ns = 10000000",
        "(0, 10000] ns",
    );
    refused(
        "[link]\nbyte_period_ns = -740.0\n",
        "link.byte_period_ns = -740",
        "(0, 10000] ns",
    );
    // 2^62 lanes overflowed lanes x taps.
    refused(
        "lanes = 4611686018427387904\n[device]\ndsp48 = 100000\n",
        "lanes = 4611686018427387904",
        "1..=16",
    );
    refused(
        "[device]\ndsp48 = 18446744073709551615\n",
        "device.dsp48 = 18446744073709551615",
        "0..=100000",
    );
}

#[test]
fn the_largest_accepted_configuration_builds_and_estimates() {
    // Every work-setting field at its bound, the device large enough to hold it.
    let toml = format!(
        "clock_mhz = {}\nlanes = {}\n[image]\nwidth = {side}\nheight = {side}\n\
         [link]\nbyte_period_ns = {}\nheader_bytes = {}\n\
         [bram]\ncamera_banks = {}\nworking_planes = 16\nramb36_bytes = 1\n\
         [device]\ndsp48 = {blocks}\nramb36 = {blocks}\n",
        limits::MAX_CLOCK_MHZ,
        limits::MAX_LANES,
        limits::MAX_BYTE_PERIOD_NS,
        limits::MAX_HEADER_BYTES,
        limits::MAX_CAMERA_BANKS,
        side = limits::MAX_IMAGE_SIDE,
        blocks = limits::MAX_DEVICE_BLOCKS,
    );
    // One-byte RAMB36 blocks make the banks need more blocks than any device has.
    let e = refusal(&toml);
    assert!(e.contains("over by"), "{e}");
    let toml = toml.replace("ramb36_bytes = 1\n", "ramb36_bytes = 4608\n");
    let hw = HwConfig::from_toml(&toml).unwrap().validate().unwrap();
    assert_eq!(hw.timing().byte_cycles, 5_000);
    assert_eq!(hw.timing().record_cycles, (255 + 112) * 5_000);
    let stats = sim::estimate_stats(&hw);
    // The link paces every pass: 43 records back to back plus the last pass.
    assert!(
        stats.cycles >= 43 * hw.timing().record_cycles,
        "{}",
        stats.cycles
    );
    assert!(
        stats.cycles <= 44 * hw.timing().record_cycles,
        "{}",
        stats.cycles
    );
    let report = sim::estimate(&hw);
    assert!(report.total.power_w.is_finite() && report.total.row.mcu_ms.is_finite());
    Accelerator::from_validated(hw);
}

#[test]
fn toml_errors_do_not_echo_long_input() {
    let key = "k".repeat(10_000);
    let e = HwConfig::from_toml(&format!("{key} = 1\n")).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, SimError::Toml { line: 1, .. }), "{text}");
    assert!(text.len() < 300, "{} bytes: {}", text.len(), &text[..300]);
    let e = HwConfig::from_toml("lanes = 12\n\n[image]\nwidth = \"wide\"\n").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("cannot parse hardware configuration at line 4, column 9"),
        "{e}"
    );
}

/// A default configuration with a few fields (each with probability 1/20) set to any value,
/// the extremes included, so that both refusals and accepted configurations occur.
fn wild() -> impl Strategy<Value = HwConfig> {
    let size = || {
        prop::option::weighted(
            0.05,
            prop_oneof![
                0usize..=1_100,
                Just(usize::MAX),
                Just(1usize << 62),
                any::<usize>()
            ],
        )
    };
    let float = || {
        prop::option::weighted(
            0.05,
            prop_oneof![
                -10.0f64..1e4,
                Just(f64::INFINITY),
                Just(f64::NEG_INFINITY),
                Just(f64::NAN),
                Just(0.0),
                Just(f64::MAX),
                Just(f64::MIN_POSITIVE),
            ],
        )
    };
    let word = || prop::option::weighted(0.05, prop_oneof![0u32..=70, any::<u32>()]);
    (
        (float(), size(), size(), size()),
        (float(), word()),
        prop::array::uniform8(word()),
        (size(), size(), size(), size(), size()),
        prop::array::uniform5(float()),
        prop::array::uniform5(float()),
    )
        .prop_map(|((clock, lanes, w, h), (period, header), st, b, e, m)| {
            fn set<T>(field: &mut T, v: Option<T>) {
                if let Some(v) = v {
                    *field = v;
                }
            }
            let mut c = HwConfig::default();
            set(&mut c.clock_mhz, clock);
            set(&mut c.lanes, lanes);
            set(&mut c.image.width, w);
            set(&mut c.image.height, h);
            set(&mut c.link.byte_period_ns, period);
            set(&mut c.link.header_bytes, header);
            let p = &mut c.pipeline;
            for (field, v) in [
                &mut p.multiply,
                &mut p.tap_tree,
                &mut p.lane_tree,
                &mut p.bias,
                &mut p.round,
                &mut p.shift,
                &mut p.saturate,
                &mut p.write,
            ]
            .into_iter()
            .zip(st)
            {
                set(field, v);
            }
            set(&mut c.bram.camera_banks, b.0);
            set(&mut c.bram.working_planes, b.1);
            set(&mut c.bram.ramb36_bytes, b.2);
            set(&mut c.device.dsp48, b.3);
            set(&mut c.device.ramb36, b.4);
            let en = &mut c.energy;
            for (field, v) in [
                &mut en.static_w,
                &mut en.dsp_pj,
                &mut en.bram_pj,
                &mut en.clock_pj,
                &mut en.link_pj,
            ]
            .into_iter()
            .zip(e)
            {
                set(field, v);
            }
            let mc = &mut c.mcu;
            for (field, v) in [
                &mut mc.clock_mhz,
                &mut mc.cycles_per_mult,
                &mut mc.cycles_per_conv_output,
                &mut mc.cycles_per_pool_input,
                &mut mc.cycles_per_upsample_output,
            ]
            .into_iter()
            .zip(m)
            {
                set(field, v);
            }
            c
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2_000, ..ProptestConfig::default() })]

    /// No configuration panics `validate`; an accepted one stays inside every bound, builds,
    /// and its estimate is finite.
    #[test]
    fn no_configuration_panics(cfg in wild()) {
        let Ok(hw) = cfg.validate() else {
            return Ok(());
        };
        let c = hw.config();
        prop_assert!(c.image.width <= limits::MAX_IMAGE_SIDE);
        prop_assert!(c.image.height <= limits::MAX_IMAGE_SIDE);
        prop_assert!(hw.timing().byte_cycles <= 5_000);
        prop_assert!(hw.timing().pipeline_latency <= MAX_PIPELINE);
        let report = sim::estimate(&hw);
        for r in report.layers.iter().chain([&report.total.row]) {
            for v in [r.ms, r.gops, r.energy_mj, r.mcu_ms, r.speedup, r.dsp_utilisation] {
                prop_assert!(v.is_finite() && v >= 0.0, "{}: {}", r.name, v);
            }
        }
        prop_assert!(report.total.power_w.is_finite() && report.total.power_w > 0.0);
        prop_assert!(report.total.gop_per_j.is_finite());
    }
}
