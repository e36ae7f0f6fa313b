//! The activity-based energy model (design.md section 6) checked against what it claims to
//! be: energy recomputed here from the simulation's own activity counters and the
//! coefficients, linear in activity and coefficients, static energy inversely proportional to
//! the clock at equal cycles, a calibration that meets whatever targets it is given, and the
//! paper's energy per inference from the calibrated power at the model's own inference time.

mod common;

use proptest::prelude::*;
use sim::config::EnergyCoefficients;
use sim::energy::{CalibrationTargets, Energy, calibrate};
use sim::{Accelerator, HwConfig, Report};

fn close(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs().max(1e-300)
}

fn coefficients() -> impl Strategy<Value = EnergyCoefficients> {
    (
        0.01f64..2.0,
        1.0f64..500.0,
        1.0f64..500.0,
        10.0f64..5e3,
        10.0f64..5e3,
    )
        .prop_map(
            |(static_w, dsp_pj, bram_pj, clock_pj, link_pj)| EnergyCoefficients {
                static_w,
                dsp_pj,
                bram_pj,
                clock_pj,
                link_pj,
            },
        )
}

fn config() -> impl Strategy<Value = HwConfig> {
    (
        (2usize..=6, 2usize..=6),
        prop::sample::select(vec![25.0, 50.0, 80.0, 100.0]),
        20.0f64..1000.0,
        0u32..=3,
        coefficients(),
    )
        .prop_map(|((h4, w4), clock, period, header, energy)| {
            let mut c = HwConfig::default();
            c.image.height = 4 * h4;
            c.image.width = 4 * w4;
            c.clock_mhz = clock;
            c.link.byte_period_ns = period;
            c.link.header_bytes = header;
            c.energy = energy;
            c
        })
}

/// Simulate `cfg` on a random stream and image; the report of the simulated activity.
fn simulated(cfg: &HwConfig, seed: u64) -> (sim::Stats, Report) {
    let hw = cfg.validate().unwrap();
    let mut acc = Accelerator::from_validated(hw.clone());
    let image = common::image(seed, cfg.image.height, cfg.image.width);
    let run = acc.run(&common::stream(seed), &image).unwrap();
    let report = Report::new(&hw, &run.stats);
    (run.stats, report)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    /// Per layer and in total, the report's energy is `static_w x time + dsp_pj x DSP
    /// operations + bram_pj x BRAM bytes + clock_pj x cycles + link_pj x link slots`, with
    /// the counters of the simulation itself, and the power figures follow from it.
    #[test]
    fn energy_is_the_activity_times_the_coefficients(cfg in config(), seed in 0u64..1000) {
        let (stats, report) = simulated(&cfg, seed);
        let c = cfg.energy;
        let seconds = |cycles: u64| cycles as f64 / (cfg.clock_mhz * 1e6);
        let dynamic = |l: &sim::LayerStats| {
            1e-12
                * (c.dsp_pj * l.dsp_ops as f64
                    + c.bram_pj * (l.bram_reads + l.bram_writes) as f64
                    + c.clock_pj * l.cycles as f64
                    + c.link_pj * l.link_bytes as f64)
        };
        let mut sum_mj = 0.0;
        for (l, row) in stats.layers.iter().zip(&report.layers) {
            let want = (c.static_w * seconds(l.cycles) + dynamic(l)) * 1e3;
            prop_assert!(close(row.energy_mj, want, 1e-12), "{}: {} vs {want}", l.name, row.energy_mj);
            sum_mj += want;
        }
        let t = &report.total;
        prop_assert!(close(t.row.energy_mj, sum_mj, 1e-12));
        let time = seconds(stats.cycles);
        let all = stats.total();
        prop_assert!(close(t.power_w, sum_mj * 1e-3 / time, 1e-12));
        prop_assert!(close(t.static_w, c.static_w, 1e-12));
        prop_assert!(close(t.dynamic_w, dynamic(&all) / time, 1e-12));
        let bram = 1e-12 * c.bram_pj * (all.bram_reads + all.bram_writes) as f64;
        let dsp = 1e-12 * c.dsp_pj * all.dsp_ops as f64;
        prop_assert!(close(t.ram_share, bram / dynamic(&all), 1e-12));
        prop_assert!(close(t.dsp_share, dsp / dynamic(&all), 1e-12));
        prop_assert!(close(t.gop_per_j, t.mean_gops / t.power_w, 1e-12));
    }

    /// Energy is linear in the activity counters and in the coefficients.
    #[test]
    fn energy_is_linear_in_activity_and_coefficients(
        cfg in config(),
        seed in 0u64..1000,
        k in 1u64..5,
        s in 0.1f64..10.0,
    ) {
        let (stats, _) = simulated(&cfg, seed);
        let cycle_s = 1e-6 / cfg.clock_mhz;
        let l = stats.total();
        let mut scaled = l.clone();
        for counter in [
            &mut scaled.cycles,
            &mut scaled.dsp_ops,
            &mut scaled.bram_reads,
            &mut scaled.bram_writes,
            &mut scaled.link_bytes,
        ] {
            *counter *= k;
        }
        let e = Energy::of(&cfg.energy, &l, cycle_s);
        let ek = Energy::of(&cfg.energy, &scaled, cycle_s);
        prop_assert!(close(ek.total_j(), k as f64 * e.total_j(), 1e-12));
        let c = cfg.energy;
        let cs = EnergyCoefficients {
            static_w: s * c.static_w,
            dsp_pj: s * c.dsp_pj,
            bram_pj: s * c.bram_pj,
            clock_pj: s * c.clock_pj,
            link_pj: s * c.link_pj,
        };
        prop_assert!(close(Energy::of(&cs, &l, cycle_s).total_j(), s * e.total_j(), 1e-12));
    }

    /// The calibration meets any power split it is asked for, on any configuration's activity.
    #[test]
    fn calibration_meets_its_targets(
        cfg in config(),
        seed in 0u64..1000,
        total_w in 0.1f64..2.0,
        static_part in 0.1f64..0.9,
        shares in (0.05f64..0.4, 0.05f64..0.4, 0.001f64..0.1),
    ) {
        let (stats, _) = simulated(&cfg, seed);
        let targets = CalibrationTargets {
            total_w,
            static_w: static_part * total_w,
            ram_share: shares.0,
            dsp_share: shares.1,
            link_share: shares.2,
        };
        let mut calibrated = cfg.clone();
        calibrated.energy = calibrate(&stats, 1e-6 / cfg.clock_mhz, &targets);
        let hw = calibrated.validate().unwrap();
        let t = Report::new(&hw, &stats).total;
        prop_assert!(close(t.power_w, targets.total_w, 1e-9), "{} vs {}", t.power_w, targets.total_w);
        prop_assert!(close(t.static_w, targets.static_w, 1e-9));
        prop_assert!(close(t.ram_share, targets.ram_share, 1e-9));
        prop_assert!(close(t.dsp_share, targets.dsp_share, 1e-9));
    }
}

/// The same cycles at twice the clock (the link's byte period halved so its slots keep their
/// cycles): the activity and the dynamic energy are unchanged, static energy halves and every
/// power doubles in its dynamic part.
#[test]
fn at_equal_cycles_static_energy_goes_with_time_and_dynamic_energy_with_activity() {
    let base = HwConfig::default();
    let mut fast = base.clone();
    fast.clock_mhz = 2.0 * base.clock_mhz;
    fast.link.byte_period_ns = base.link.byte_period_ns / 2.0;
    let (s1, r1) = simulated(&base, 7);
    let (s2, r2) = simulated(&fast, 7);
    assert_eq!(s1, s2);
    let cs1 = 1e-6 / base.clock_mhz;
    let e1 = Energy::of(&base.energy, &s1.total(), cs1);
    let e2 = Energy::of(&fast.energy, &s2.total(), cs1 / 2.0);
    assert!(close(e2.dynamic_j(), e1.dynamic_j(), 1e-12));
    assert!(close(e2.static_j, e1.static_j / 2.0, 1e-12));
    assert!(close(r2.total.dynamic_w, 2.0 * r1.total.dynamic_w, 1e-12));
    assert!(close(r2.total.static_w, r1.total.static_w, 1e-12));
    assert!(close(r2.total.row.ms, r1.total.row.ms / 2.0, 1e-12));
}

/// Fast Reactive Grasping Sec. IV-A gives 1.33 mJ per inference and 14.7 GOP/J. The default
/// coefficients are calibrated to the paper's power (0.244 W), not to these, so they check
/// the model's own inference time (273,188 cycles) and conv compute time (mean GOPS): within
/// 0.5 % of the paper's rounded figures.
#[test]
fn the_default_configuration_gives_the_papers_energy_per_inference() {
    let (_, r) = simulated(&HwConfig::default(), 1);
    let t = &r.total;
    assert!(close(t.row.energy_mj, 1.33, 5e-3), "{} mJ", t.row.energy_mj);
    assert!(close(t.gop_per_j, 14.7, 5e-3), "{} GOP/J", t.gop_per_j);
}
