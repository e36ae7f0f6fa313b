//! The camera side over whole seeded runs (`docs/teleop/lwr.md` section 8): per run the 3-D
//! error summary and the identity switches, per marker where the error comes from, and the
//! per-frame time of `CameraSide::process` (detection + tracking + lifting + features) as
//! p50/p99 over the run, for a particle count.
//!
//! With `trace`, every stretch of frames in which a visible marker's error is 5 mm or more (or
//! it has no estimate) is printed with its worst frame: the tracker's state, the image error
//! and the depth error at that frame, and which true marker lies nearest the track (another
//! marker's name there is an association swap).
//!
//! With `switches`, every identity switch is printed with its frame, the true marker, the
//! tracks it was matched to before and after, and the states and image errors of both tracks.
//!
//! Several trackers run on the same rendered frames (the rendering is most of a run's time):
//! the particle counts of the first argument and of `particles=A,B,..`, and with `nn` the
//! nearest-neighbour baseline.
//!
//! `cargo run --release -p inhand-teleop-lwr --example camera_runs -- [particles]
//! [particles=A,B,..] [nn] [detail] [trace] [switches] [seeds=A-B] [clutter=N]
//! [power|pinch|tripod]...`

use std::time::Instant;

use inhand_teleop::operator::Profile;
use inhand_teleop_lwr::camera::{CameraConfig, CameraSide, Intrinsics, MARKER_NAMES, MARKERS};
use inhand_teleop_lwr::eval::{Evaluation, Scored, evaluate, mean_sd, quantile};
use inhand_teleop_lwr::recording::Reference;
use inhand_teleop_lwr::scene::{FPS, GT_HZ, Scenario, Scene, SceneConfig};
use inhand_teleop_lwr::track::TrackerKind;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let detail = args.iter().any(|a| a == "detail");
    let trace = args.iter().any(|a| a == "trace");
    let switches = args.iter().any(|a| a == "switches");
    let value = |key: &str| {
        args.iter()
            .find_map(|a| a.strip_prefix(key).map(str::to_string))
    };
    let seeds = value("seeds=")
        .and_then(|r| {
            let (a, b) = r.split_once('-')?;
            Some(a.parse::<u64>().ok()?..=b.parse::<u64>().ok()?)
        })
        .unwrap_or(1..=3);
    let clutter = value("clutter=")
        .and_then(|c| c.parse().ok())
        .unwrap_or(5u32);
    // The trackers to run on the same rendered frames: the particle counts (the first
    // argument, or `particles=A,B,..`) and, with `nn`, the nearest-neighbour baseline.
    let mut counts: Vec<usize> = value("particles=")
        .map(|v| v.split(',').filter_map(|n| n.parse().ok()).collect())
        .unwrap_or_default();
    if let Some(n) = args.first().and_then(|a| a.parse().ok()) {
        counts.insert(0, n);
    }
    let nn = args.iter().any(|a| a == "nn");
    if counts.is_empty() && !nn {
        counts.push(100);
    }
    let mut configs: Vec<(String, CameraConfig)> = counts
        .iter()
        .map(|&n| {
            let mut cfg = CameraConfig::default();
            cfg.tracker.particles = n;
            (format!("rbmcda particles={n}"), cfg)
        })
        .collect();
    if nn {
        let mut cfg = CameraConfig::default();
        cfg.tracker.kind = TrackerKind::NearestNeighbour;
        configs.push(("nearest_neighbour".into(), cfg));
    }
    let mut all_times: Vec<Vec<f64>> = vec![Vec::new(); configs.len()];
    let only: Vec<Scenario> = args.iter().filter_map(|a| Scenario::parse(a)).collect();
    for scenario in Scenario::ALL {
        if !only.is_empty() && !only.contains(&scenario) {
            continue;
        }
        let mut rows: Vec<Summary> = vec![Summary::default(); configs.len()];
        for seed in seeds.clone() {
            let scene = Scene::new(SceneConfig {
                scenario,
                clutter,
                seed,
                profile: Profile::builtin("adult_m").unwrap(),
            })
            .unwrap();
            let n = scene.frames();
            let samples = (f64::from(n) / FPS * GT_HZ).ceil() as u32 + 1;
            let reference = Reference::new((0..samples).map(|i| scene.reference(i)).collect());
            let mut cameras: Vec<CameraSide> = configs
                .iter()
                .map(|(_, c)| CameraSide::new(c.clone(), *scene.intrinsics()).unwrap())
                .collect();
            let mut scored = vec![Vec::with_capacity(n as usize); configs.len()];
            let mut times = vec![Vec::with_capacity(n as usize); configs.len()];
            for k in 0..n {
                let (frame, visible) = scene.frame(k);
                let truth_m = reference.at(frame.t_s).unwrap();
                for (c, camera) in cameras.iter_mut().enumerate() {
                    let t0 = Instant::now();
                    let out = camera.process(&frame).unwrap();
                    times[c].push(t0.elapsed().as_secs_f64() * 1e3);
                    scored[c].push(Scored {
                        out,
                        truth_m,
                        visible,
                    });
                }
            }
            for (c, (name, _)) in configs.iter().enumerate() {
                let scored = &scored[c];
                let e = evaluate(scored, scene.intrinsics());
                let m = &e.markers;
                let wrist_max = e.errors.iter().filter_map(|r| r[0]).fold(0.0f64, f64::max);
                let flex_end = scored.last().and_then(|s| s.out.flex).map(|f| f.code());
                let mut ts = times[c].clone();
                ts.sort_by(f64::total_cmp);
                println!(
                    "{name} {:6} seed {seed}: under_5mm {:.4} mean {:.2} p99 {:.2} max {:.2} tip {:.2} mcp {:.2} wrist_max {:.2} missing {}/{} switches {} mislabelled {} | ms p50 {:.2} p99 {:.2} | flex at end {:?}",
                    scenario.name(),
                    m.under_5mm,
                    m.mean_mm,
                    m.p99_mm,
                    m.max_mm,
                    m.tip_mean_mm,
                    m.mcp_mean_mm,
                    wrist_max,
                    m.missing,
                    m.visible,
                    m.id_switches,
                    e.mot.mislabelled,
                    quantile(&ts, 0.5),
                    quantile(&ts, 0.99),
                    flex_end
                );
                if switches {
                    print_switches(scored, &e, scene.intrinsics());
                }
                if trace {
                    trace_run(scored, &e.errors, scene.intrinsics());
                }
                if detail {
                    print_detail(scored, &e);
                }
                let r = &mut rows[c];
                r.under.push(m.under_5mm * 100.0);
                r.sw.push(m.id_switches as f64);
                r.p99s.push(m.p99_mm);
                r.maxs.push(m.max_mm);
                r.wmax.push(wrist_max);
                r.means.push(m.mean_mm);
                r.tipm.push(m.tip_mean_mm);
                r.mcpm.push(m.mcp_mean_mm);
                all_times[c].extend(ts);
            }
        }
        let f = |v: &[f64]| {
            let (m, s) = mean_sd(v);
            format!("{m:.2} +- {s:.2}")
        };
        for ((name, _), r) in configs.iter().zip(&rows) {
            println!(
                "{name} {:6} mean+-SD: under_5mm % {} | mean {} | p99 {} | max {} | tip {} | mcp {} | wrist max {} | switches {}",
                scenario.name(),
                f(&r.under),
                f(&r.means),
                f(&r.p99s),
                f(&r.maxs),
                f(&r.tipm),
                f(&r.mcpm),
                f(&r.wmax),
                f(&r.sw)
            );
        }
    }
    for ((name, _), times) in configs.iter().zip(&mut all_times) {
        times.sort_by(f64::total_cmp);
        println!(
            "{name} process() per frame over all runs: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            quantile(times, 0.5),
            quantile(times, 0.99),
            times.last().copied().unwrap_or(0.0)
        );
    }
}

/// One tracker's figures over the seeds of a scenario.
#[derive(Clone, Default)]
struct Summary {
    under: Vec<f64>,
    sw: Vec<f64>,
    p99s: Vec<f64>,
    maxs: Vec<f64>,
    wmax: Vec<f64>,
    means: Vec<f64>,
    tipm: Vec<f64>,
    mcpm: Vec<f64>,
}

/// Per marker: the visible frames, the bad and missing ones and where they start.
fn print_detail(scored: &[Scored], e: &Evaluation) {
    for j in 0..MARKERS {
        let errs: Vec<(usize, f64)> = e
            .errors
            .iter()
            .enumerate()
            .filter_map(|(k, r)| r[j].map(|x| (k, x)))
            .collect();
        let vis = scored.iter().filter(|s| s.visible[j]).count();
        let bad: Vec<usize> = errs.iter().filter(|x| x.1 >= 5.0).map(|x| x.0).collect();
        let miss: Vec<usize> = scored
            .iter()
            .enumerate()
            .filter(|(_, s)| s.visible[j] && s.out.markers[j].position_m.is_none())
            .map(|(k, _)| k)
            .collect();
        println!(
            "  {:11} visible {vis:4} bad {:4} missing {:4} first bad {:?} first missing {:?}",
            MARKER_NAMES[j],
            bad.len(),
            miss.len(),
            &bad[..bad.len().min(12)],
            &miss[..miss.len().min(12)]
        );
    }
}

/// Every identity switch with both tracks' states and image errors.
fn print_switches(scored: &[Scored], e: &Evaluation, intr: &Intrinsics) {
    for s in &e.switches {
        let f = &scored[s.frame];
        let truth_px = intr.project(f.truth_m[s.truth]);
        let describe = |h: usize| {
            let m = &f.out.markers[h];
            let own = intr.project(f.truth_m[h]);
            format!(
                "{} {:?} at {:.1} px from {} ({:.1} px from its own, visible {})",
                MARKER_NAMES[h],
                m.state,
                (m.pixel[0] - truth_px[0]).hypot(m.pixel[1] - truth_px[1]),
                MARKER_NAMES[s.truth],
                (m.pixel[0] - own[0]).hypot(m.pixel[1] - own[1]),
                f.visible[h]
            )
        };
        println!(
            "    switch frame {}: {} from track {} to track {}; now {}; before {}",
            s.frame,
            MARKER_NAMES[s.truth],
            MARKER_NAMES[s.from],
            MARKER_NAMES[s.to],
            describe(s.to),
            describe(s.from)
        );
    }
}

/// Every stretch of bad frames per marker, with its worst frame taken apart.
fn trace_run(scored: &[Scored], errors: &[[Option<f64>; MARKERS]], intr: &Intrinsics) {
    for j in 0..MARKERS {
        let bad = |k: usize| scored[k].visible[j] && errors[k][j].is_none_or(|e| e >= 5.0);
        let mut k = 0;
        while k < scored.len() {
            if !bad(k) {
                k += 1;
                continue;
            }
            let start = k;
            while k < scored.len() && bad(k) {
                k += 1;
            }
            let worst = (start..k)
                .max_by(|&a, &b| {
                    let e = |i: usize| errors[i][j].unwrap_or(-1.0);
                    e(a).total_cmp(&e(b))
                })
                .unwrap_or(start);
            let s = &scored[worst];
            let m = &s.out.markers[j];
            let truth_px: Vec<[f64; 2]> = s.truth_m.iter().map(|p| intr.project(*p)).collect();
            let (near, near_px) = (0..MARKERS)
                .map(|g| {
                    let d = (truth_px[g][0] - m.pixel[0]).hypot(truth_px[g][1] - m.pixel[1]);
                    (g, d)
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((j, 0.0));
            let own_px = (truth_px[j][0] - m.pixel[0]).hypot(truth_px[j][1] - m.pixel[1]);
            let dz = m
                .position_m
                .map(|p| format!("{:+.1}", (p[2] - s.truth_m[j][2]) * 1000.0))
                .unwrap_or_else(|| "-".into());
            println!(
                "    {:11} frames {start}-{} ({} bad) worst {worst}: err {} state {:?} image err {own_px:.1} px dz {dz} mm nearest truth {} at {near_px:.1} px",
                MARKER_NAMES[j],
                k - 1,
                k - start,
                errors[worst][j].map_or("none".to_string(), |e| format!("{e:.1} mm")),
                m.state,
                MARKER_NAMES[near],
            );
        }
    }
}
