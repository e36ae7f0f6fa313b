//! The terms of Table 2 of the high-speed hand paper (Sec. 4.1.3; `docs/teleop/highspeed.md`
//! section 7.1), per fingertip, for the trained CNN and the oracle: why the fused output beats
//! the hold-last-CNN baseline by as much as it does.
//!
//! With `P_n` the CNN result on frame n, `R_i` the CNN on frame i (the paper's reference), `T_i`
//! the truth, `e_i = R_i - T_i` the CNN's error, `m = T_i - T_n` the finger's motion since the
//! CNN's input frame and `c = Q_i - P_n = C_i - C_n` the centroid's motion, the two errors
//! against the reference are
//!
//! - hold: `P_n - R_i = -(m + (e_i - e_n))`,
//! - fused: `Q_i - R_i = (c - m) - (e_i - e_n)`,
//!
//! so fusion gains on `m` only as far as the centroid follows the finger (`c - m` against `m`)
//! and both share the change of the CNN's own error between the two frames (`e_i - e_n`).
//! Printed per finger: the CNN's error `|e|`, its change per frame, the truth's speed, the mean
//! `|m|`, `|c - m|` and `|e_i - e_n|` over the scored frames, the centroid's gain along the
//! motion (`sum c.m / sum m.m`), and the two Table 2 errors.
//!
//! `cargo run --profile test -p inhand-teleop-highspeed --example table2_terms [-- SEED]`

use inhand_teleop_highspeed::cnn::{Cnn, CnnEngine, shipped_path};
use inhand_teleop_highspeed::oracle::{CnnOracle, OracleConfig};
use inhand_teleop_highspeed::points::{Px, Site};
use inhand_teleop_highspeed::track::CrefAt;
use inhand_teleop_highspeed::track::eval::{EvalConfig, Run, simulate};

fn sub(a: Px, b: Px) -> [f64; 2] {
    [f64::from(a.x - b.x), f64::from(a.y - b.y)]
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

fn report(name: &str, run: &Run) {
    println!("{name}");
    println!(
        "  finger  |e| px  d|e|/frame  speed px/frame  |m|   |c-m|  |e_i-e_n|  gain   fused  hold"
    );
    let mut sums = [0.0f64; 2];
    for site in &Site::ALL[..5] {
        let k = site.index();
        let n = run.truth.len();
        let e = |i: usize| sub(run.reference[i].0[k], run.truth[i].points.0[k]);
        let abs_e = (0..n).map(|i| norm(e(i))).sum::<f64>() / n as f64;
        let de = (1..n)
            .map(|i| {
                let (a, b) = (e(i), e(i - 1));
                norm([a[0] - b[0], a[1] - b[1]])
            })
            .sum::<f64>()
            / (n - 1) as f64;
        let speed = (1..n)
            .map(|i| norm(sub(run.truth[i].points.0[k], run.truth[i - 1].points.0[k])))
            .sum::<f64>()
            / (n - 1) as f64;
        let (mut sm, mut scm, mut sen, mut cm, mut mm) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut fused, mut hold) = (0.0, 0.0);
        let mut count = 0.0;
        for (i, out) in run.outputs.iter().enumerate() {
            if !out.has_cnn {
                continue;
            }
            let src = i - out.cnn_age_frames as usize;
            let m = sub(run.truth[i].points.0[k], run.truth[src].points.0[k]);
            let c = sub(out.points.0[k], out.cnn_points.0[k]);
            let (ei, en) = (e(i), e(src));
            sm += norm(m);
            scm += norm([c[0] - m[0], c[1] - m[1]]);
            sen += norm([ei[0] - en[0], ei[1] - en[1]]);
            cm += c[0] * m[0] + c[1] * m[1];
            mm += m[0] * m[0] + m[1] * m[1];
            fused += f64::from(out.points.0[k].dist(run.reference[i].0[k]));
            hold += f64::from(out.cnn_points.0[k].dist(run.reference[i].0[k]));
            count += 1.0;
        }
        sums[0] += fused / count;
        sums[1] += hold / count;
        println!(
            "  {:<7} {:>6.2}  {:>10.2}  {:>14.3}  {:>4.2}  {:>5.2}  {:>9.2}  {:>4.2}  {:>5.2}  {:>4.2}",
            site.name(),
            abs_e,
            de,
            speed,
            sm / count,
            scm / count,
            sen / count,
            cm / mm,
            fused / count,
            hold / count,
        );
    }
    println!(
        "  average fused {:.3} hold {:.3} ratio {:.3}",
        sums[0] / 5.0,
        sums[1] / 5.0,
        sums[1] / sums[0]
    );
}

fn main() {
    let seed = std::env::args()
        .nth(1)
        .map_or(1, |s| s.parse().expect("a seed"));
    let net = Cnn::load(&shipped_path()).expect("the shipped CNN");
    for cref in [CrefAt::Receive, CrefAt::CnnInput] {
        let mut cfg = EvalConfig::table2(seed);
        cfg.track.cref = cref;
        let mut trained = CnnEngine::trained(net.clone());
        let run = simulate(&cfg, &mut trained).expect("the run");
        report(&format!("trained CNN, C_n at {}", cref.name()), &run);
        let mut oracle = CnnEngine::Oracle(CnnOracle::new(OracleConfig::default(), seed));
        let run = simulate(&cfg, &mut oracle).expect("the run");
        report(&format!("oracle, C_n at {}", cref.name()), &run);
    }
}
