//! The plain and the vector forms of the simulator's inner operations ([`sim::Kernel`]) give
//! the same outputs and the same activity on random record streams, images and
//! configurations, on every CPU that runs the tests (the plain form is the reference).

mod common;

use proptest::prelude::*;
use sim::bram::{merge, merge_plain};
use sim::{Accelerator, HwConfig, Kernel, SimError};

fn config() -> impl Strategy<Value = HwConfig> {
    (
        (2usize..=6, 2usize..=6),
        prop::sample::select(vec![25.0, 50.0, 100.0]),
        12usize..=16,
        20.0f64..1000.0,
        0u32..=3,
        1usize..=5,
    )
        .prop_map(|((h4, w4), clock, lanes, period, header, cams)| {
            let mut c = HwConfig::default();
            c.image.height = 4 * h4;
            c.image.width = 4 * w4;
            c.clock_mhz = clock;
            c.lanes = lanes;
            c.link.byte_period_ns = period;
            c.link.header_bytes = header;
            c.bram.camera_banks = cams;
            c
        })
}

fn kernels() -> Vec<Kernel> {
    Kernel::ALL.into_iter().filter(|k| k.available()).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    /// Whole inferences: every form equals the plain one, layer by layer and counter by counter.
    #[test]
    fn every_kernel_runs_the_plain_inference(cfg in config(), seed in 0u64..1000, camera in 0usize..5) {
        let hw = cfg.validate().unwrap();
        let camera = camera % cfg.bram.camera_banks;
        let stream = common::stream(seed);
        let image = common::image(seed, cfg.image.height, cfg.image.width);
        let mut plain = Accelerator::with_kernel(hw.clone(), Kernel::Plain).unwrap();
        let want = plain.run_observed(&stream, &image, camera, &mut ()).unwrap();
        for kernel in kernels() {
            let mut acc = Accelerator::with_kernel(hw.clone(), kernel).unwrap();
            prop_assert_eq!(acc.kernel(), kernel);
            let got = acc.run_observed(&stream, &image, camera, &mut ()).unwrap();
            prop_assert_eq!(&got.stats, &want.stats, "{} stats", kernel.name());
            prop_assert_eq!(&got.outputs, &want.outputs, "{} outputs", kernel.name());
        }
    }

    /// Bank merges: every form takes the bytes of the masked planes and keeps the others.
    #[test]
    fn every_kernel_merges_like_the_plain_form(
        cell in prop::array::uniform16(any::<u8>()),
        new in prop::array::uniform16(any::<u8>()),
        planes in any::<u16>(),
    ) {
        let mut want = cell;
        merge_plain(&mut want, &new, planes);
        for (p, &b) in want.iter().enumerate() {
            prop_assert_eq!(b, if planes >> p & 1 == 1 { new[p] } else { cell[p] });
        }
        for kernel in kernels() {
            let mut got = cell;
            merge(kernel, &mut got, &new, planes);
            prop_assert_eq!(got, want, "{}", kernel.name());
        }
    }
}

#[test]
fn the_default_kernel_is_the_fastest_the_cpu_has() {
    let acc = Accelerator::new(&HwConfig::default()).unwrap();
    assert_eq!(acc.kernel(), *kernels().last().unwrap());
    assert_eq!(Kernel::detect(), acc.kernel());
}

#[test]
fn a_kernel_the_cpu_lacks_is_refused() {
    let hw = HwConfig::default().validate().unwrap();
    for kernel in Kernel::ALL {
        match Accelerator::with_kernel(hw.clone(), kernel) {
            Ok(acc) => assert!(kernel.available() && acc.kernel() == kernel),
            Err(SimError::KernelUnavailable { kernel: k }) => {
                assert!(!kernel.available() && k == kernel)
            }
            Err(e) => panic!("{}: {e}", kernel.name()),
        }
    }
}
