//! Co-simulation of the Verilog reference design (design.md sections 3 and 5): for
//! the shipped packages and for random record streams, images and link rates, the RTL under
//! Verilator, `sim` and `quant`'s golden model agree bit for bit on every layer, and the RTL
//! takes the simulator's cycles, stall cycles and passes on every layer. A deliberately
//! corrupted RTL makes the comparison fail.
//!
//! The tools are installed when missing (`hdl_cosim::tools`); a missing tool fails the
//! tests. Each test process builds each Verilated model once (reused while the sources do not
//! change) under the cargo target directory.

use std::path::PathBuf;
use std::sync::OnceLock;

use hdl_cosim::CosimError;
use hdl_cosim::bench::Fault;
use hdl_cosim::cosim::{Cosim, cosimulate};
use hdl_cosim::model::{Model, Variant};
use hdl_cosim::tools::{Tools, ensure_tools};
use proptest::prelude::*;
use quant::image::{Resize, load_image};
use quant::package::Package;
use quant::record::RecordStream;
use quant::tensor::Tensor3;
use sim::HwConfig;

/// design.md section 5's per-layer cycles of the reference inference (default link rate).
const SPEC_CYCLES: [u64; 9] = [
    84_185, 80_004, 6_336, 1_584, 46_490, 1_584, 6_336, 40_002, 6_667,
];

fn work() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hdl_ref")
}

fn tools() -> &'static Tools {
    static TOOLS: OnceLock<Tools> = OnceLock::new();
    TOOLS.get_or_init(|| ensure_tools(&work()).unwrap_or_else(|e| panic!("{e}")))
}

fn model(variant: Variant) -> &'static Model {
    static REFERENCE: OnceLock<Model> = OnceLock::new();
    static FAULTY: OnceLock<Model> = OnceLock::new();
    let cell = match variant {
        Variant::Reference => &REFERENCE,
        Variant::Faulty => &FAULTY,
    };
    cell.get_or_init(|| {
        let m = Model::build(&work(), variant, &tools().verilator)
            .unwrap_or_else(|e| panic!("building the {variant:?} test bench: {e}"));
        if let Some(t) = m.build_time {
            eprintln!(
                "built the {variant:?} test bench in {:.1} s",
                t.as_secs_f64()
            );
        }
        m
    })
}

/// A fresh run directory for one case.
fn run_dir(name: &str) -> PathBuf {
    let dir = work().join("runs").join(name);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

fn repo() -> PathBuf {
    hdl_cosim::hdl_dir()
        .parent()
        .expect("hdl_ref is in the repository")
        .to_path_buf()
}

/// Every shipped package, `weights/*/*.inhand`.
fn shipped_packages() -> Vec<PathBuf> {
    let mut found = Vec::new();
    let weights = repo().join("weights");
    for dir in std::fs::read_dir(&weights).expect("weights/") {
        let dir = dir.expect("weights/ entry").path();
        if !dir.is_dir() {
            continue;
        }
        for f in std::fs::read_dir(&dir).expect("package folder") {
            let f = f.expect("package folder entry").path();
            if f.extension().is_some_and(|x| x == "inhand") {
                found.push(f);
            }
        }
    }
    found.sort();
    found
}

fn run(
    variant: Variant,
    name: &str,
    config: &HwConfig,
    stream: &RecordStream,
    image: &Tensor3<u8>,
    fault: Option<Fault>,
) -> Result<Cosim, CosimError> {
    cosimulate(model(variant), &run_dir(name), config, stream, image, fault)
}

#[test]
fn shipped_packages_are_bit_and_cycle_exact() {
    let packages = shipped_packages();
    assert!(!packages.is_empty(), "no weights/*/*.inhand");
    let image_path = repo().join("weights/example/calib/000.png");
    let image = load_image(&image_path, Resize::Refuse).expect("calibration image");
    for path in packages {
        let package = Package::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let c = run(
            Variant::Reference,
            &format!("shipped-{name}"),
            &HwConfig::default(),
            package.stream(),
            &image,
            None,
        )
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let cycles: Vec<u64> = c.rtl.timing.iter().map(|t| t.cycles).collect();
        assert_eq!(cycles, SPEC_CYCLES, "{}", path.display());
        assert_eq!(c.rtl.cycles, 273_188, "{}", path.display());
        assert!(c.rtl.verdict.starts_with("PASS"), "{}", c.rtl.verdict);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    /// Random valid record streams (corner weights, biases and shifts) and images.
    #[test]
    fn random_streams_and_images_are_bit_and_cycle_exact(
        stream in inhand_tests::stream(),
        image in inhand_tests::image(),
    ) {
        let r = run(Variant::Reference, "random", &HwConfig::default(), &stream, &image, None);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4, ..ProptestConfig::default() })]

    /// The MCU side at other link rates, down to one cycle per slot without a header (the
    /// request cycle is then the first byte's strobe).
    #[test]
    fn other_link_rates_take_the_simulators_cycles(
        byte_cycles in prop_oneof![Just(1u32), 1u32..=80],
        header_bytes in prop_oneof![Just(0u32), 0u32..=4],
        seed in any::<u64>(),
    ) {
        let mut config = HwConfig::default();
        // 20 ns per cycle at 50 MHz.
        config.link.byte_period_ns = 20.0 * byte_cycles as f64;
        config.link.header_bytes = header_bytes;
        let package = Package::load(&repo().join("weights/example/example.inhand"))
            .unwrap_or_else(|e| panic!("{e}"));
        let image = inhand_tests::noise_map(quant::network::Network::inhand().input(), seed);
        let r = run(Variant::Reference, "link", &config, package.stream(), &image, None);
        prop_assert!(r.is_ok(), "byte_cycles {byte_cycles}, header {header_bytes}: {}", r.unwrap_err());
    }
}

/// The faulty build agrees while no fault is selected, and each fault is caught: wrong values
/// by the bit comparison, a longer pass by the cycle comparison.
#[test]
fn corrupted_rtl_fails_the_comparison() {
    let package = Package::load(&repo().join("weights/example/example.inhand"))
        .unwrap_or_else(|e| panic!("{e}"));
    let image = load_image(
        &repo().join("weights/example/calib/001.png"),
        Resize::Refuse,
    )
    .expect("calibration image");
    let config = HwConfig::default();
    let stream = package.stream();
    run(Variant::Faulty, "fault-none", &config, stream, &image, None)
        .unwrap_or_else(|e| panic!("faulty build without a fault: {e}"));
    match run(
        Variant::Faulty,
        "fault-round",
        &config,
        stream,
        &image,
        Some(Fault::Round),
    ) {
        Err(CosimError::Output { a: "rtl", .. }) => {}
        other => panic!("dropping the rounding constant was not caught: {other:?}"),
    }
    match run(
        Variant::Faulty,
        "fault-drain",
        &config,
        stream,
        &image,
        Some(Fault::Drain),
    ) {
        Err(CosimError::Timing {
            what: "cycles",
            layer: 0,
            rtl,
            sim,
            ..
        }) => assert_eq!(rtl, sim + 12, "one cycle more in each of conv1's 12 passes"),
        other => panic!("a longer pass was not caught: {other:?}"),
    }
}

/// A geometry the RTL does not implement is refused with the field named, before any run.
#[test]
fn other_geometries_are_refused() {
    let mut config = HwConfig::default();
    config.image.width = 96;
    match hdl_cosim::cosim::link_rate(&config) {
        Err(CosimError::Unsupported {
            field: "image",
            value,
            ..
        }) => assert_eq!(value, "96x72"),
        other => panic!("{other:?}"),
    }
    let mut config = HwConfig::default();
    config.pipeline.shift = 6;
    assert!(matches!(
        hdl_cosim::cosim::link_rate(&config),
        Err(CosimError::Unsupported {
            field: "pipeline",
            ..
        })
    ));
}
