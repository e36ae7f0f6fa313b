//! `inhand dataset`: synthetic finger-camera images with exact masks (see [`inhand_render`]).
//!
//! An existing output folder that is not empty is refused unless `--force` is given; the new
//! dataset is written into a temporary folder beside it and renamed into place only when
//! complete, so a failed run leaves the old folder (or nothing) behind.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::ObjectArg;
use super::print_json;
use inhand_render::{ObjectKind, Options};

#[derive(clap::Args)]
pub struct Args {
    /// The object to render (`none`: object-free backgrounds, for false-positive tests).
    #[arg(long, value_enum)]
    object: ObjectArg,
    /// Number of images (split into train/ and test/).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    count: u32,
    /// Output folder (refused if it exists and is not empty, unless --force).
    #[arg(long)]
    out: PathBuf,
    /// Seed: the same seed gives the same files.
    #[arg(long)]
    seed: u64,
    /// Training share in (0, 1]; the rest goes to test/.
    #[arg(long, default_value_t = 0.9, value_parser = parse_split)]
    split: f64,
    /// Replace a non-empty output folder.
    #[arg(long)]
    force: bool,
    /// Also write a contact sheet PNG of the first 16 images (image | mask | overlay).
    #[arg(long)]
    sheet: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

fn parse_split(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("not a number: {e}"))?;
    inhand_render::check_split(v).map_err(|e| e.to_string())?;
    Ok(v)
}

pub fn run(a: Args) -> Result<()> {
    let bar = ProgressBar::new(a.count as u64);
    if a.json || !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{msg:24} [{bar:40}] {pos}/{len} {elapsed_precise}")
            .expect("static template")
            .progress_chars("=> "),
    );
    let object = ObjectKind::from(a.object);
    bar.set_message(format!("rendering {}", object.name()));
    let opts = Options {
        object,
        count: a.count,
        seed: a.seed,
        split: a.split,
        force: a.force,
        keep: if a.sheet.is_some() { 16 } else { 0 },
    };
    let report = inhand_render::generate(&opts, &a.out, &|n| bar.set_position(n))?;
    bar.finish_and_clear();
    if let Some(path) = &a.sheet {
        let masks: Vec<[&[bool]; 1]> = report.kept.iter().map(|(_, m)| [m.as_slice()]).collect();
        let samples: Vec<_> = report
            .kept
            .iter()
            .zip(&masks)
            .map(|((i, _), m)| (i, &m[..]))
            .collect();
        let sheet = inhand_render::sheet::contact_sheet(&samples, 4);
        quant::image::save_png(path, &image::DynamicImage::ImageRgb8(sheet))
            .with_context(|| format!("writing contact sheet {}", path.display()))?;
    }
    if a.json {
        return print_json(&report);
    }
    outln!(
        "wrote {} {} images to {} ({} train, {} test), seed {}",
        report.count,
        report.object.name(),
        report.out.display(),
        report.train,
        report.test,
        report.seed
    );
    outln!(
        "mean positive pixels {:.1} of {}, {} empty masks, {} torn frames",
        report.mean_positive_pixels,
        inhand_render::WIDTH * inhand_render::HEIGHT,
        report.empty_masks,
        report.torn_frames
    );
    outln!(
        "{:.2} s, {:.0} images/s",
        report.seconds,
        report.images_per_second
    );
    if let Some(path) = &a.sheet {
        outln!("contact sheet: {}", path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::Args;

    #[test]
    fn cli_rejects_unknown_objects_and_bad_numbers() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            a: Args,
        }
        let parse = |args: &[&str]| {
            let mut v = vec!["inhand"];
            v.extend_from_slice(args);
            Cli::try_parse_from(v)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        let base = ["--count", "3", "--out", "x", "--seed", "1"];
        let err = parse(&[&["--object", "hammer"][..], &base].concat()).unwrap_err();
        for name in ["ruler", "drill", "pencil", "none"] {
            assert!(err.contains(name), "{err}");
        }
        let err = parse(&[
            "--object", "ruler", "--count", "0", "--out", "x", "--seed", "1",
        ])
        .unwrap_err();
        assert!(err.contains("--count"), "{err}");
        for split in ["0", "1.01", "-0.5", "abc"] {
            let arg = format!("--split={split}");
            let err =
                parse(&[&["--object", "ruler", arg.as_str()][..], &base].concat()).unwrap_err();
            assert!(err.contains("--split"), "{split}: {err}");
        }
        assert!(parse(&[&["--object", "none", "--split", "1"][..], &base].concat()).is_ok());
    }
}
