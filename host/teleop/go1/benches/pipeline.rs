//! Criterion bench of one whole frame of the pipeline (`docs/teleop/go1.md` section 8): the
//! synthetic operator's frame, the depth windows, the lifting, the GRU window, the state
//! machine, the joystick or the IK, the `HighCmd`, and the 2 ms link ticks to the simulated
//! Go1 on loopback, the arm's relay and the LIMO's driver until the next frame. It bounds the PC side from above (the camera's
//! rendering and the simulated robot run in it too); `inhand teleop go1 latency` times the PC
//! stages alone.

use criterion::{Criterion, criterion_group, criterion_main};
use inhand_teleop::operator::Profile;
use inhand_teleop_go1::pipeline::{Pipeline, PipelineConfig, default_script};

fn pipeline() -> Pipeline {
    Pipeline::new(PipelineConfig::simulated(
        Profile::builtin("adult_m").expect("built-in profile"),
        default_script(1).expect("the default script"),
        1,
    ))
    .expect("the pipeline starts")
}

fn frame(c: &mut Criterion) {
    let mut p = pipeline();
    c.bench_function("pipeline_frame", |b| {
        b.iter(|| {
            if p.step().expect("a frame").is_none() {
                p = pipeline();
            }
        })
    });
}

criterion_group!(benches, frame);
criterion_main!(benches);
