//! Progress bars (indicatif) for long commands; hidden when stderr is not a terminal or the
//! output is JSON.

#[cfg(feature = "train")]
use std::io::IsTerminal as _;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar that follows the stages of [`quant::quantize::Progress`].
pub struct Bar {
    bar: ProgressBar,
}

impl Bar {
    pub fn new(hidden: bool) -> Self {
        let bar = ProgressBar::new(0);
        if hidden {
            bar.set_draw_target(ProgressDrawTarget::hidden());
        }
        bar.set_style(
            ProgressStyle::with_template("{msg:24} [{bar:40}] {pos}/{len} {elapsed_precise}")
                .expect("static template")
                .progress_chars("=> "),
        );
        Self { bar }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl quant::quantize::Progress for Bar {
    fn stage(&self, name: &str, total: u64) {
        self.bar.set_message(name.to_string());
        self.bar.set_length(total);
        self.bar.set_position(0);
    }

    fn step(&self) {
        self.bar.inc(1);
    }
}

#[cfg(feature = "train")]
/// The training progress bar: steps, the latest loss and test accuracy, one line per epoch.
pub struct TrainBar {
    bar: ProgressBar,
    last_test: String,
}

#[cfg(feature = "train")]
impl TrainBar {
    pub fn new(hidden: bool) -> Self {
        let bar = ProgressBar::new(0);
        if hidden || !std::io::stderr().is_terminal() {
            bar.set_draw_target(ProgressDrawTarget::hidden());
        }
        bar.set_style(
            ProgressStyle::with_template(
                "{msg:48} [{bar:30}] {pos}/{len} {elapsed_precise} eta {eta}",
            )
            .expect("static template")
            .progress_chars("=> "),
        );
        Self {
            bar,
            last_test: String::new(),
        }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(feature = "train")]
impl inhand_train::Progress for TrainBar {
    fn start(&mut self, total_steps: usize) {
        self.bar.set_length(total_steps as u64);
    }
    fn step(&mut self, epoch: usize, loss: f32) {
        self.bar
            .set_message(format!("epoch {epoch} loss {loss:.4}{}", self.last_test));
        self.bar.inc(1);
    }
    fn epoch(&mut self, s: &inhand_train::EpochSummary) {
        self.last_test = format!(" | test acc {:.2} %", s.test.pixel_accuracy);
        let line = format!(
            "epoch {:3}: loss {:.4}, test accuracy {:.2} %, IoU {:.4}, Dice {:.4} ({:.1} s)",
            s.epoch, s.mean_loss, s.test.pixel_accuracy, s.test.iou, s.test.dice, s.seconds
        );
        // A log (stderr not a terminal) still gets one line per epoch.
        if self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }
}
