//! Per camera frame on the robot PC: the wrist mapped into quadrant 1 and the geometric IK of
//! the LWR 4+ inside the soft limits (`docs/teleop/lwr.md` section 8), on a wrist path that
//! sweeps the reach of the scripted experiment.

use criterion::{Criterion, criterion_group, criterion_main};
use inhand_teleop::kin::Robot;
use inhand_teleop_lwr::code::Quadrant;
use inhand_teleop_lwr::ik::{JointLimits, LwrIk};
use inhand_teleop_lwr::mapping::{MappingConfig, reach_orientation};
use nalgebra::Vector3;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let robot = Robot::by_name("kuka-lwr4").expect("built-in robot");
    let ik = LwrIk::for_robot(&robot)
        .expect("an LWR")
        .with_limits(JointLimits::lwr_soft());
    let map = MappingConfig::default()
        .validate()
        .expect("default mapping");
    let q = Quadrant::new(1).expect("quadrant 1");
    let rotation = map.orientation(q, &reach_orientation());
    let w0 = Vector3::new(-0.1, 0.05, 0.9);
    let path: Vec<Vector3<f64>> = (0..300)
        .map(|k| w0 + Vector3::new(0.2 * f64::from(k) / 300.0, 0.0, 0.0))
        .collect();
    let mut reference = [-2.356, 0.574, 0.0, -1.756, 0.0, 0.812, 0.0];
    let mut k = 0;
    c.bench_function("mapping + geometric IK, one camera frame", |b| {
        b.iter(|| {
            let p = map.position(q, &path[k % path.len()], &w0);
            k += 1;
            if let Ok(s) = ik.solve_projected(black_box(&p), &rotation, &reference) {
                reference = s.joints;
            }
            black_box(reference)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
