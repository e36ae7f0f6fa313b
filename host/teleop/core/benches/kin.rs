//! Kinematics and filter costs of the teleoperation core (`docs/teleop/core.md` sections 3
//! and 4): FK, the geometric Jacobian, damped-least-squares IK from the middle of the ranges,
//! the closed-form finger IK, the coupled IK and one Kalman update, on the `uhand-index`
//! robot. Run with `cargo bench -p inhand-teleop --bench kin`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use inhand_teleop::filter::{Filter, FilterConfig, FilterKind, NOMINAL_DT_S};
use inhand_teleop::kin::Robot;
use inhand_teleop::kin::ik::{self, DlsConfig, Target};

fn kin(c: &mut Criterion) {
    let robot = Robot::by_name("uhand-index").expect("built-in robot");
    let q = [0.1, 0.3, 0.8, 0.9];
    let target = robot.fk(&q).expect("fk").position;
    let dls = DlsConfig::default()
        .validate()
        .expect("default DLS settings");
    c.bench_function("fk uhand-index", |b| b.iter(|| robot.fk(black_box(&q))));
    c.bench_function("jacobian uhand-index", |b| {
        b.iter(|| robot.jacobian(black_box(&q)))
    });
    let t = Target {
        position: target,
        rotation: None,
    };
    c.bench_function("dls ik uhand-index (position, from mid-range)", |b| {
        b.iter(|| ik::dls(&robot, black_box(&t), None, &dls))
    });
    c.bench_function("closed-form finger ik uhand-index", |b| {
        b.iter(|| ik::finger(&robot, black_box(target), black_box(q[1] + q[2] + q[3])))
    });
    let on_curve = robot.fk_coupled(0.4).expect("fk coupled").position;
    c.bench_function("coupled ik uhand-index", |b| {
        b.iter(|| ik::coupled(&robot, black_box(on_curve), 1e-9))
    });
}

fn filters(c: &mut Criterion) {
    for kind in [
        FilterKind::Kalman,
        FilterKind::KalmanCv,
        FilterKind::OneEuro,
    ] {
        let mut f = Filter::new(&FilterConfig {
            kind,
            ..FilterConfig::default()
        })
        .expect("default filter settings");
        let mut k = 0u64;
        c.bench_function(&format!("{} update", kind.name()), |b| {
            b.iter(|| {
                k += 1;
                let t = k as f64 * NOMINAL_DT_S;
                f.process(black_box(t), black_box(Some((k % 7) as f64)))
            })
        });
    }
}

criterion_group!(benches, kin, filters);
criterion_main!(benches);
