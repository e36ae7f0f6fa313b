//! Configuration, estimator, energy and microcontroller model (design.md sections 5-7).

mod common;

use proptest::prelude::*;
use sim::{Accelerator, HwConfig, SimError, estimate, estimate_stats};

#[test]
fn reference_report_matches_spec() {
    let hw = HwConfig::default().validate().unwrap();
    assert_eq!(hw.timing().record_cycles, 4_181);
    assert_eq!(hw.geometry().ramb36_used, 78);
    assert_eq!(hw.geometry().dsps, 108);
    let r = estimate(&hw);
    let ms = [
        1.6837, 1.6001, 0.1267, 0.0317, 0.9298, 0.0317, 0.1267, 0.8000, 0.1333,
    ];
    for (row, want) in r.layers.iter().zip(ms) {
        assert!((row.ms - want).abs() < 5e-5, "{} {}", row.name, row.ms);
    }
    let gops = [1.283, 5.132, 4.285, 5.132, 2.566];
    let convs: Vec<_> = r.layers.iter().filter(|l| l.gops > 0.0).collect();
    for (row, want) in convs.iter().zip(gops) {
        assert!((row.gops - want).abs() < 5e-4, "{} {}", row.name, row.gops);
    }
    let util: Vec<f64> = convs.iter().map(|l| l.dsp_utilisation).collect();
    assert_eq!(util, [0.25, 1.0, 1.0, 1.0, 0.5]);
    let t = &r.total;
    assert_eq!(t.row.cycles, 273_188);
    assert_eq!(t.row.stall_cycles, 44_683);
    assert!((t.conv_ms - 4.2533).abs() < 5e-5);
    assert!((t.mean_gops - 3.580).abs() < 5e-4);
    assert!((t.mop - 15.225408).abs() < 1e-9);
    // design.md section 7: x247 whole, about x318 conv only.
    assert!((t.row.speedup - 247.0).abs() < 1.0, "{}", t.row.speedup);
    assert!((t.conv_speedup - 318.0).abs() < 5.0, "{}", t.conv_speedup);
    assert!(
        (t.row.mcu_ms - 1358.0).abs() / 1358.0 < 0.01,
        "{}",
        t.row.mcu_ms
    );
}

#[test]
fn toml_round_trip_and_partial_files() {
    let cfg = HwConfig::default();
    assert_eq!(HwConfig::from_toml(&cfg.to_toml()).unwrap(), cfg);
    let fast = HwConfig::from_toml("clock_mhz = 100.0\n[link]\nbyte_period_ns = 370.0\n").unwrap();
    assert_eq!(fast.lanes, 12);
    let hw = fast.validate().unwrap();
    assert_eq!(hw.timing().byte_cycles, 37);
    let err = HwConfig::from_toml("lanes = 12\nwarp = 9\n").unwrap_err();
    assert!(err.to_string().contains("warp"), "{err}");
}

#[test]
fn what_if_configurations() {
    // 100 MHz with the same link: a record now takes 8,362 cycles, longer than a 6,667-cycle
    // pass, so the link paces every convolution (conv2: 12 records back to back).
    let c = HwConfig {
        clock_mhz: 100.0,
        ..Default::default()
    };
    let r = estimate(&c.validate().unwrap());
    assert_eq!(r.layers[0].stall_cycles, 8_362 + 11 * (8_362 - 6_667));
    assert_eq!(r.layers[0].cycles, 12 * 8_362 + 6_667);
    assert_eq!(r.layers[1].cycles, 12 * 8_362);
    assert_eq!(r.layers[2].cycles, 6_336);
    assert!(
        r.total.row.ms < 5.4638 && r.total.row.ms > 5.4638 / 2.0,
        "{}",
        r.total.row.ms
    );
    // A link four times faster hides conv3's records better.
    let mut f = HwConfig::default();
    f.link.byte_period_ns = 185.0;
    let hw = f.validate().unwrap();
    assert_eq!(hw.timing().record_cycles, 113 * 10);
    let r = estimate(&hw);
    assert_eq!(r.layers[4].cycles, 11 * 1_130 + 499);
    assert!(r.total.row.cycles < 273_188);
}

#[test]
fn refusals_say_what_is_over() {
    let six = HwConfig {
        lanes: 6,
        ..Default::default()
    };
    match six.validate() {
        Err(SimError::CinAboveLanes {
            layer,
            cin,
            lanes,
            over,
        }) => {
            assert_eq!((layer, cin, lanes, over), ("conv2", 12, 6, 6));
        }
        other => panic!("{other:?}"),
    }
    let mut wide = HwConfig {
        lanes: 16,
        ..Default::default()
    };
    wide.device.dsp48 = 108;
    let e = wide.validate().unwrap_err();
    assert!(matches!(
        e,
        SimError::DspOverBudget {
            needed: 144,
            available: 108,
            over: 36,
            ..
        }
    ));
    assert!(e.to_string().contains("over by 36"), "{e}");
    let mut big = HwConfig::default();
    big.image.width = 176;
    big.image.height = 144;
    let e = big.validate().unwrap_err();
    assert!(
        matches!(
            e,
            SimError::BramOverBudget {
                needed: 273,
                available: 105,
                over: 168,
                ..
            }
        ),
        "{e}"
    );
    let mut odd = HwConfig::default();
    odd.image.width = 90;
    assert!(matches!(
        odd.validate(),
        Err(SimError::Invalid { field: "image", .. })
    ));
    let mut planes = HwConfig::default();
    planes.bram.working_planes = 8;
    assert!(matches!(
        planes.validate(),
        Err(SimError::WorkingPlanes { planes: 8, .. })
    ));
}

#[test]
fn wrong_image_and_camera_are_refused() {
    let mut cfg = HwConfig::default();
    cfg.image.height = 8;
    cfg.image.width = 8;
    let mut acc = Accelerator::new(&cfg).unwrap();
    let stream = common::stream(1);
    let e = acc.run(&stream, &common::image(1, 8, 12)).unwrap_err();
    assert!(matches!(e, SimError::ImageShape { .. }), "{e}");
    let e = acc
        .run_observed(&stream, &common::image(1, 8, 8), 5, &mut ())
        .unwrap_err();
    assert!(
        matches!(
            e,
            SimError::Camera {
                camera: 5,
                banks: 5
            }
        ),
        "{e}"
    );
    // Any camera bank works and gives the same result.
    let a = acc
        .run_observed(&stream, &common::image(1, 8, 8), 3, &mut ())
        .unwrap();
    let b = acc.run(&stream, &common::image(1, 8, 8)).unwrap();
    assert_eq!(a.outputs, b.outputs);
    assert_eq!(a.stats, b.stats);
}

fn config() -> impl Strategy<Value = HwConfig> {
    (
        (2usize..=8, 2usize..=8),
        prop::sample::select(vec![25.0, 50.0, 80.0, 100.0]),
        12usize..=16,
        20.0f64..1000.0,
        prop_oneof![0u32..=3, 200u32..=255],
        prop::array::uniform8(1u32..=5),
        1usize..=5,
    )
        .prop_map(|((h4, w4), clock, lanes, period, header, st, cams)| {
            let mut c = HwConfig::default();
            c.image.height = 4 * h4;
            c.image.width = 4 * w4;
            c.clock_mhz = clock;
            c.lanes = lanes;
            c.link.byte_period_ns = period;
            c.link.header_bytes = header;
            c.pipeline = sim::config::PipelineStages {
                multiply: st[0],
                tap_tree: st[1],
                lane_tree: st[2],
                bias: st[3],
                round: st[4],
                shift: st[5],
                saturate: st[6],
                write: st[7],
            };
            c.bram.camera_banks = cams;
            c
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// The event-level estimator equals the cycle-by-cycle simulation exactly, and the
    /// simulation stays bit-exact, on random valid configurations.
    #[test]
    fn estimator_equals_simulation(cfg in config(), seed in 0u64..1000) {
        let hw = cfg.validate().unwrap();
        let (h, w) = (cfg.image.height, cfg.image.width);
        let stream = common::stream(seed);
        let image = common::image(seed, h, w);
        let mut acc = Accelerator::from_validated(hw.clone());
        let sim = acc.run(&stream, &image).unwrap();
        prop_assert_eq!(&sim.stats, &estimate_stats(&hw));
        prop_assert_eq!(sim.outputs, common::golden_any(&stream, &image));
    }
}
