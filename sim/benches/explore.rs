//! Design-space sweep throughput on one core (target: 100,000 points per second): the example
//! grid's kind of sweep, 4,608 points of clock, link period, lanes, camera banks and devices,
//! some of them dropped for their budgets. Criterion reports points per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sim::explore::Grid;

const GRID: &str = r#"
device = ["XC7A35T", "XC7A50T", "XC7A75T", "XC7A100T"]
clock_mhz = [25.0, 50.0, 75.0, 100.0, 125.0, 150.0]
lanes = [12, 13, 14, 16]
[link]
byte_period_ns = [740.0, 500.0, 250.0, 100.0, 50.0, 20.0]
header_bytes = [0, 1]
[bram]
camera_banks = [1, 2, 5]
"#;

fn sweep(c: &mut Criterion) {
    let grid = Grid::from_toml(GRID).expect("the bench grid parses");
    let mut g = c.benchmark_group("explore");
    g.throughput(Throughput::Elements(grid.points()));
    g.sample_size(20);
    g.bench_function("sweep_points", |b| {
        b.iter(|| grid.sweep(&mut |_| {}).points.len())
    });
    g.finish();
}

criterion_group!(benches, sweep);
criterion_main!(benches);
