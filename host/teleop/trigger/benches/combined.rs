//! The combined run's cost (`docs/teleop/trigger.md` section 6): the per-image cost of the two
//! accelerator engines, and the LWR pipeline's own run against the same run with the in-hand
//! system mounted (same seed, same length; the target is less than 2x).

use criterion::{Criterion, criterion_group, criterion_main};
use inhand_scenario::Setup;
use inhand_system::fpga::{EngineKind, Fpga, Job};
use inhand_system::mcu::flash::{FlashObject, STM32H753_FLASH_BYTES};
use inhand_system::mcu::{FlashImage, Loader, LoaderConfig};
use inhand_teleop::operator::Profile;
use inhand_teleop_lwr::pipeline::{MarkerSource, Pipeline, PipelineConfig};
use inhand_teleop_lwr::scene::{Scenario, SceneConfig};
use inhand_teleop_trigger::lwr::default_run;

fn flash() -> FlashImage {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../..");
    let package = quant::package::Package::load(&root.join("weights/drill/drill.inhand")).unwrap();
    FlashImage::build(
        vec![FlashObject::from_package(&package)],
        STM32H753_FLASH_BYTES,
    )
    .unwrap()
}

fn engines(c: &mut Criterion) {
    let flash = flash();
    let shape = quant::Shape::new(3, 72, 88);
    let image = quant::Tensor3::from_vec(
        shape,
        (0..shape.len()).map(|i| (i * 37 % 251) as u8).collect(),
    )
    .unwrap();
    let mut g = c.benchmark_group("engine_per_image");
    g.sample_size(10);
    for (name, kind) in [
        ("cycle", EngineKind::Cycle),
        ("estimate", EngineKind::Estimate),
    ] {
        let mut loader = Loader::new(flash.clone(), LoaderConfig::default(), 1);
        loader.select(0).unwrap();
        let mut fpga = Fpga::with_engine(kind.build(&sim::HwConfig::default()).unwrap(), 19_200.0);
        let mut t = 0.0;
        g.bench_function(name, |b| {
            b.iter(|| {
                let job = Job {
                    finger: 0,
                    seq: 0,
                    capture_us: t,
                    ready_us: t,
                    image: image.clone(),
                };
                fpga.tick(t, vec![job], &mut loader);
                t += 10_000.0;
                fpga.tick(t, Vec::new(), &mut loader).unwrap()
            })
        });
    }
    g.finish();
}

fn pipeline() -> PipelineConfig {
    let mut p = PipelineConfig::new(SceneConfig {
        scenario: Scenario::Power,
        clutter: 0,
        seed: 1,
        profile: Profile::builtin("adult_m").unwrap(),
    });
    p.markers = MarkerSource::Camera;
    p.camera.tracker.particles = 100;
    p.frames = Some(510);
    p
}

fn runs(c: &mut Criterion) {
    let mut g = c.benchmark_group("lwr_power_510_frames");
    g.sample_size(10);
    g.bench_function("pipeline", |b| {
        b.iter(|| Pipeline::new(pipeline()).unwrap().run().unwrap())
    });
    let mut setup = Setup::new(flash(), "drill").unwrap();
    setup.accelerator = EngineKind::Estimate;
    let run = default_run(pipeline(), setup);
    g.bench_function("with_trigger_estimate", |b| {
        b.iter(|| run.trial(1, 0).unwrap())
    });
    g.finish();
}

criterion_group!(benches, engines, runs);
criterion_main!(benches);
