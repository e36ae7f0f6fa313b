//! `inhand teleop highspeed tree`: leave-one-out accuracy of the CART grasp tree against depth
//! 1-10 on the synthetic feature set with the paper's class counts, the depth chosen, and the
//! fitted tree (`docs/teleop/highspeed.md` sections 5 and 7).

use std::path::PathBuf;

use anyhow::{Context, Result};
use inhand_teleop_highspeed::tree::dataset::{self, PAPER_COUNTS, SHIPPED_SEED};
use inhand_teleop_highspeed::tree::{Cart, DEPTH_TOLERANCE, DepthScore, choose_depth, depth_curve};
use serde::Serialize;

/// The paper's accuracy at depth 3.
pub const PAPER_DEPTH3: f64 = 0.94;

#[derive(clap::Args)]
pub struct Args {
    /// Write the feature set as CSV (header row, the ten features, the label number last).
    #[arg(long, value_name = "FILE.csv")]
    pub features_out: Option<PathBuf>,
    /// Write the fitted tree at the chosen depth as JSON, and as DOT beside it (same name,
    /// `.dot`).
    #[arg(long, value_name = "FILE.json")]
    pub tree_out: Option<PathBuf>,
    /// Seed of the synthetic feature set (the shipped tree's by default).
    #[arg(long, default_value_t = SHIPPED_SEED)]
    pub seed: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Report {
    depths: Vec<DepthScore>,
    chosen_depth: u8,
    seed: u64,
    class_counts: ClassCounts,
    train_accuracy: f64,
    leaves: usize,
    paper_depth3: f64,
}

#[derive(Serialize)]
struct ClassCounts {
    non_grasp: usize,
    power: usize,
    precision: usize,
}

fn write(path: &PathBuf, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

pub fn run(a: Args) -> Result<()> {
    let data = dataset::generate(PAPER_COUNTS, a.seed)?;
    let depths = depth_curve(&data)?;
    let chosen = choose_depth(&depths, DEPTH_TOLERANCE).context("an empty depth curve")?;
    let tree = Cart::fit(&data, chosen)?;
    if let Some(p) = &a.features_out {
        write(p, &data.to_csv())?;
    }
    if let Some(p) = &a.tree_out {
        write(p, &tree.to_json())?;
        write(&p.with_extension("dot"), &tree.to_dot())?;
    }
    let [non_grasp, power, precision] = data.class_counts();
    let r = Report {
        chosen_depth: chosen,
        seed: a.seed,
        class_counts: ClassCounts {
            non_grasp,
            power,
            precision,
        },
        train_accuracy: tree.accuracy(&data),
        leaves: tree.leaves(),
        paper_depth3: PAPER_DEPTH3,
        depths,
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!(
        "highspeed tree: {} samples ({power} power, {precision} precision, {non_grasp} non-grasp), seed {}",
        data.len(),
        a.seed
    );
    println!("  depth  LOO accuracy");
    for d in &r.depths {
        let mark = if d.depth == chosen { "  <- chosen" } else { "" };
        println!("  {:>5}  {:.4}{mark}", d.depth, d.loo_accuracy);
    }
    println!(
        "  chosen depth {chosen} (smallest within {DEPTH_TOLERANCE} of the best); paper: depth 3, about {PAPER_DEPTH3}"
    );
    println!(
        "  fitted tree: {} leaves, training accuracy {:.4}",
        r.leaves, r.train_accuracy
    );
    Ok(())
}
