//! The layer program that the program control walks (Fast Reactive Grasping section III-C, Fig. 4; design.md
//! sections 2 and 5): the nine layers of `quant::Network::inhand()` with their spatial sizes
//! scaled to the configured image, the bank each layer reads and writes, and the records each
//! convolution consumes.
//!
//! Bank assignment: convolution 1 reads the camera bank; after that every layer reads the
//! working bank the previous layer wrote, and writes the other one, so the read and write
//! banks swap after every layer.

use quant::network::{LayerKind, Network, Shape};

/// Where a layer reads its input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// The selected camera bank (R, G, B planes).
    Camera,
    /// Working bank 0 or 1.
    Work(usize),
}

/// What a step computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepKind {
    Conv { relu: bool },
    Pool,
    Upsample,
}

/// One layer of the program.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Step {
    pub name: &'static str,
    pub kind: StepKind,
    pub input: Shape,
    pub output: Shape,
    pub source: Source,
    /// Working bank written (0 or 1).
    pub dest: usize,
    /// Index of the first weight record this layer consumes (convolutions only).
    pub first_record: usize,
}

impl Step {
    pub fn is_conv(&self) -> bool {
        matches!(self.kind, StepKind::Conv { .. })
    }

    /// Passes of this layer: one per output feature for a convolution, one otherwise.
    pub fn passes(&self) -> usize {
        if self.is_conv() { self.output.c } else { 1 }
    }

    /// Multiplications of this layer.
    pub fn multiplications(&self) -> u64 {
        if self.is_conv() {
            // Saturating: `Program::new` takes any size, so the product may not fit.
            let o = self.output;
            [o.h, o.w, self.input.c, quant::network::TAPS]
                .iter()
                .fold(o.c as u64, |acc, &x| acc.saturating_mul(x as u64))
        } else {
            0
        }
    }
}

/// The program for one image geometry.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Program {
    steps: Vec<Step>,
}

impl Program {
    /// The in-hand network at `width` x `height` (both multiples of 4).
    pub fn new(width: usize, height: usize) -> Self {
        let net = Network::inhand();
        let mut steps = Vec::with_capacity(net.layers().len());
        let mut shape = Shape::new(net.input().c, height, width);
        let mut record = 0;
        for (i, layer) in net.layers().iter().enumerate() {
            let (kind, output) = match layer.kind {
                LayerKind::Conv { relu, .. } => (
                    StepKind::Conv { relu },
                    Shape::new(layer.output.c, shape.h, shape.w),
                ),
                LayerKind::MaxPool => (
                    StepKind::Pool,
                    Shape::new(shape.c, shape.h / 2, shape.w / 2),
                ),
                LayerKind::Upsample => (
                    StepKind::Upsample,
                    Shape::new(shape.c, shape.h * 2, shape.w * 2),
                ),
            };
            let source = if i == 0 {
                Source::Camera
            } else {
                Source::Work((i - 1) % 2)
            };
            steps.push(Step {
                name: layer.name,
                kind,
                input: shape,
                output,
                source,
                dest: i % 2,
                first_record: record,
            });
            if matches!(kind, StepKind::Conv { .. }) {
                record += output.c;
            }
            shape = output;
        }
        Self { steps }
    }

    pub fn steps(&self) -> &[Step] {
        &self.steps
    }

    /// The widest feature map of the program.
    pub fn max_channels(&self) -> usize {
        self.steps
            .iter()
            .map(|s| s.input.c.max(s.output.c))
            .max()
            .unwrap_or(0)
    }

    /// Weight records one inference streams.
    pub fn records(&self) -> usize {
        self.steps
            .iter()
            .filter(|s| s.is_conv())
            .map(|s| s.output.c)
            .sum()
    }

    /// Multiplications of one inference.
    pub fn multiplications(&self) -> u64 {
        self.steps.iter().map(Step::multiplications).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_program_is_the_network() {
        let p = Program::new(88, 72);
        let net = Network::inhand();
        for (s, l) in p.steps().iter().zip(net.layers()) {
            assert_eq!((s.name, s.input, s.output), (l.name, l.input, l.output));
        }
        assert_eq!(p.records(), 43);
        assert_eq!(p.multiplications(), 15_225_408);
        assert_eq!(p.steps()[4].first_record, 24);
        assert_eq!(p.steps()[1].source, Source::Work(0));
        assert_eq!(p.steps()[1].dest, 1);
    }
}
