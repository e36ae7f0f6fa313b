//! `inhand explore --grid GRID.toml`: the event-level estimate of every combination of the
//! grid's hardware fields (the library part is `sim::explore`), dropped points counted by
//! reason, one CSV row per point that fits and the two Pareto fronts (latency against DSPs,
//! latency against energy) as a table, JSON or a figure. Every output file is written whole
//! or not at all.

use std::io::IsTerminal as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use inhand_plot::beside::Beside;
use inhand_plot::series::{Mark, Scatter, ScatterSeries, colour};
use sim::explore::{Grid, Point, Sweep};

use super::print_json;

#[derive(clap::Args)]
pub struct Args {
    /// The grid: `--hw` field paths with a list of values each, and optionally
    /// `device = ["XC7A35T", ...]` (built-in Artix-7 parts).
    #[arg(long)]
    grid: PathBuf,
    /// Write one CSV row per point that fits.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Draw both Pareto fronts over all points (.svg or .png).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Print the summary and the fronts as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<()> {
    let name = a.grid.display().to_string();
    let text = inhand_fsio::read_limited_text(&a.grid, quant::io::limits::CONFIG, "sweep grid")?;
    let grid = Grid::from_toml(&text).with_context(|| format!("grid file {name}"))?;
    let bar = ProgressBar::new(grid.points());
    if a.json || !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("estimating [{bar:40}] {pos}/{len} points {per_sec}")
            .expect("static template")
            .progress_chars("=> "),
    );
    let sweep = grid.sweep(&mut |done| bar.set_position(done));
    bar.finish_and_clear();
    if let Some(path) = &a.out {
        let csv = sweep.to_csv();
        inhand_fsio::write_atomic(path, |w| w.write_all(csv.as_bytes()))?;
    }
    if let Some(path) = &a.plot {
        plot(&sweep, path)?;
    }
    if a.json {
        return print_json(&sweep.summary());
    }
    outln!(
        "{name}: {} points, {} fit, {} dropped",
        sweep.total(),
        sweep.points.len(),
        sweep.dropped_total()
    );
    for (why, n) in &sweep.dropped {
        outln!("  dropped {n:>8}: {why}");
    }
    let summary = sweep.summary();
    for (title, front) in [
        ("latency against DSPs", &summary.front_latency_dsps),
        ("latency against energy", &summary.front_latency_energy),
    ] {
        outln!("Pareto front, {title} ({} points):", front.len());
        for p in front {
            let values: Vec<String> = p.values.iter().map(|(f, v)| format!("{f}={v}")).collect();
            let m = &p.metrics;
            outln!(
                "  {:>9.3} ms {:>4} DSPs {:>8.4} mJ {:>7.2} GOPS  {}",
                m.ms,
                m.dsps,
                m.mj,
                m.gops,
                values.join(" ")
            );
        }
    }
    Ok(())
}

/// All points and each front, latency on x: DSPs on the left, energy on the right.
fn plot(sweep: &Sweep, path: &std::path::Path) -> Result<()> {
    let panel = |y: &str, cost: fn(&Point) -> f64, front: fn(&Point) -> bool| {
        let all: Vec<(f64, f64)> = sweep
            .points
            .iter()
            .map(|p| (p.metrics.ms, cost(p)))
            .collect();
        let mut on: Vec<(f64, f64)> = sweep
            .points
            .iter()
            .filter(|p| front(p))
            .map(|p| (p.metrics.ms, cost(p)))
            .collect();
        on.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.total_cmp(&a.1)));
        Scatter::new(
            &format!("Latency against {y}: {} points", all.len()),
            "latency per inference (ms)",
            y,
            vec![
                ScatterSeries {
                    name: "configurations".into(),
                    points: all,
                    mark: Mark::Dots,
                    colour: colour(0),
                },
                ScatterSeries {
                    name: "Pareto front".into(),
                    points: on,
                    mark: Mark::Dots,
                    colour: colour(1),
                },
            ],
            false,
        )
    };
    let figure = Beside {
        left: panel("DSP48E1", |p| p.metrics.dsps as f64, |p| p.front.dsp)
            .context("the plot has no points that fit")?,
        right: panel("energy (mJ)", |p| p.metrics.mj, |p| p.front.energy)
            .context("the plot has no points that fit")?,
    };
    inhand_plot::save(&figure, path)?;
    Ok(())
}
