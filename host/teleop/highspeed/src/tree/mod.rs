//! The grasp-type classifier: a CART decision tree with the Gini impurity (high-speed hand
//! paper, Sec. 3.2.1 and 4.2; `docs/teleop/highspeed.md` section 5.2).
//!
//! Fitting follows scikit-learn's classifier, which the paper's Python code used: at each node
//! every feature is tried in order, the candidate thresholds are the midpoints between
//! consecutive distinct sorted values, `x <= t` goes left, and the split with the largest Gini
//! decrease wins (the first one on a tie). A node stops splitting when it is pure, holds fewer
//! than two samples or sits at the maximum depth; its label is the majority (the smallest label
//! number on a tie). The depth is chosen from 1-10 by leave-one-out accuracy, as the paper did
//! ([`depth_curve`], [`choose_depth`]).
//!
//! Inference ([`Cart::predict`]) walks a flat node array with no allocation; the fitted tree is
//! written as JSON ([`Cart::to_json`], read back and validated by [`Cart::from_json`]) and as
//! Graphviz DOT ([`Cart::to_dot`]).

pub mod dataset;
pub mod poses;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::features::{FEATURE_NAMES, FEATURES, Features};
use crate::points::GraspLabel;

/// The depths the paper searched.
pub const DEPTHS: std::ops::RangeInclusive<u8> = 1..=10;

#[derive(Debug, Error)]
pub enum TreeError {
    #[error("the training set is empty")]
    Empty,
    #[error("the training set has {features} feature rows but {labels} labels")]
    Length { features: usize, labels: usize },
    #[error("sample {sample}, feature {feature} ({name}) = {value} is not finite")]
    NotFinite {
        sample: usize,
        feature: usize,
        name: &'static str,
        value: f32,
    },
    #[error("depth {depth} is outside 1..=32")]
    Depth { depth: u8 },
    #[error("tree JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("tree JSON: format {found:?}, expected {TREE_FORMAT:?} version {TREE_VERSION}")]
    Format { found: String },
    #[error("tree JSON: node {node}: {reason}")]
    Node { node: usize, reason: String },
    #[error("leave-one-out needs at least two samples, got {n}")]
    TooFewForLoo { n: usize },
}

/// A validated training set: equal lengths, at least one sample, every value finite.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    x: Vec<Features>,
    y: Vec<GraspLabel>,
}

impl TrainingSet {
    pub fn new(x: Vec<Features>, y: Vec<GraspLabel>) -> Result<Self, TreeError> {
        if x.len() != y.len() {
            return Err(TreeError::Length {
                features: x.len(),
                labels: y.len(),
            });
        }
        if x.is_empty() {
            return Err(TreeError::Empty);
        }
        for (sample, row) in x.iter().enumerate() {
            if let Some(feature) = row.iter().position(|v| !v.is_finite()) {
                return Err(TreeError::NotFinite {
                    sample,
                    feature,
                    name: FEATURE_NAMES[feature],
                    value: row[feature],
                });
            }
        }
        Ok(TrainingSet { x, y })
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    pub fn features(&self) -> &[Features] {
        &self.x
    }

    pub fn labels(&self) -> &[GraspLabel] {
        &self.y
    }

    /// Samples per label, in label-number order.
    pub fn class_counts(&self) -> [usize; 3] {
        let mut c = [0; 3];
        for l in &self.y {
            c[usize::from(l.number())] += 1;
        }
        c
    }

    /// A CSV with a header row, the ten features in [`FEATURE_NAMES`] order and the label
    /// number last; floats written so that they read back bit for bit.
    pub fn to_csv(&self) -> String {
        let mut s = FEATURE_NAMES.join(",");
        s.push_str(",label\n");
        for (row, label) in self.x.iter().zip(&self.y) {
            for v in row {
                s.push_str(&format!("{v:?},"));
            }
            s.push_str(&format!("{}\n", label.number()));
        }
        s
    }
}

/// One node of a fitted tree.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Node {
    /// `x[feature] <= threshold` goes to `left`, else to `right` (indices into the node array,
    /// always after this node).
    Split {
        feature: u8,
        threshold: f32,
        left: u16,
        right: u16,
    },
    /// A leaf: its label and the training samples per label that reached it.
    Leaf { label: GraspLabel, counts: [u32; 3] },
}

/// The JSON format name and version of a saved tree.
pub const TREE_FORMAT: &str = "inhand-highspeed-tree";
pub const TREE_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TreeFile {
    format: String,
    version: u32,
    features: Vec<String>,
    labels: Vec<String>,
    max_depth: u8,
    nodes: Vec<Node>,
}

/// A fitted CART tree (flat node array, root at 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Cart {
    nodes: Vec<Node>,
    max_depth: u8,
}

fn gini(counts: &[u32; 3], n: u32) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let n = f64::from(n);
    1.0 - counts
        .iter()
        .map(|&c| {
            let p = f64::from(c) / n;
            p * p
        })
        .sum::<f64>()
}

fn counts_of(y: &[GraspLabel], idx: &[usize]) -> [u32; 3] {
    let mut c = [0u32; 3];
    for &i in idx {
        c[usize::from(y[i].number())] += 1;
    }
    c
}

fn majority(counts: &[u32; 3]) -> GraspLabel {
    let mut best = 0;
    for k in 1..3 {
        if counts[k] > counts[best] {
            best = k;
        }
    }
    GraspLabel::ALL[best]
}

/// The best split of the samples `idx`: (feature, threshold, weighted child impurity).
/// The fast path: one sort per feature and a running count sweep.
#[allow(clippy::needless_range_loop)] // `f` is a column index into every row
fn best_split(x: &[Features], y: &[GraspLabel], idx: &[usize]) -> Option<(u8, f32, f64)> {
    let n = idx.len() as u32;
    let total = counts_of(y, idx);
    let parent = gini(&total, n);
    let mut best: Option<(u8, f32, f64)> = None;
    let mut order: Vec<usize> = idx.to_vec();
    for f in 0..FEATURES {
        order.sort_by(|&a, &b| x[a][f].total_cmp(&x[b][f]));
        let mut left = [0u32; 3];
        for k in 0..order.len() - 1 {
            left[usize::from(y[order[k]].number())] += 1;
            let (v, next) = (x[order[k]][f], x[order[k + 1]][f]);
            if v == next {
                continue;
            }
            let nl = (k + 1) as u32;
            let nr = n - nl;
            let right = [total[0] - left[0], total[1] - left[1], total[2] - left[2]];
            let w =
                (f64::from(nl) * gini(&left, nl) + f64::from(nr) * gini(&right, nr)) / f64::from(n);
            if w < parent && best.is_none_or(|b| w < b.2) {
                best = Some((f as u8, midpoint(v, next), w));
            }
        }
    }
    best
}

/// The midpoint of two distinct values, kept strictly below the larger one (so `x <= t`
/// separates them even for neighbouring floats).
fn midpoint(a: f32, b: f32) -> f32 {
    let m = ((f64::from(a) + f64::from(b)) / 2.0) as f32;
    if m >= b { a } else { m }
}

/// The plain reference of [`best_split`]: every feature, every midpoint of distinct values,
/// counted from scratch.
#[allow(clippy::needless_range_loop)] // `f` is a column index into every row
pub fn best_split_reference(
    x: &[Features],
    y: &[GraspLabel],
    idx: &[usize],
) -> Option<(u8, f32, f64)> {
    let n = idx.len() as u32;
    let parent = gini(&counts_of(y, idx), n);
    let mut best: Option<(u8, f32, f64)> = None;
    for f in 0..FEATURES {
        let mut values: Vec<f32> = idx.iter().map(|&i| x[i][f]).collect();
        values.sort_by(f32::total_cmp);
        values.dedup();
        for w in values.windows(2) {
            let t = midpoint(w[0], w[1]);
            let (l, r): (Vec<usize>, Vec<usize>) = idx.iter().partition(|&&i| x[i][f] <= t);
            let (cl, cr) = (counts_of(y, &l), counts_of(y, &r));
            let (nl, nr) = (l.len() as u32, r.len() as u32);
            let wi = (f64::from(nl) * gini(&cl, nl) + f64::from(nr) * gini(&cr, nr)) / f64::from(n);
            if wi < parent && best.is_none_or(|b| wi < b.2) {
                best = Some((f as u8, t, wi));
            }
        }
    }
    best
}

impl Cart {
    /// Fits a tree of at most `max_depth` levels of splits (1..=32).
    pub fn fit(data: &TrainingSet, max_depth: u8) -> Result<Cart, TreeError> {
        Self::fit_indices(data, &(0..data.len()).collect::<Vec<_>>(), max_depth)
    }

    fn fit_indices(data: &TrainingSet, idx: &[usize], max_depth: u8) -> Result<Cart, TreeError> {
        if !(1..=32).contains(&max_depth) {
            return Err(TreeError::Depth { depth: max_depth });
        }
        if idx.is_empty() {
            return Err(TreeError::Empty);
        }
        let mut nodes = Vec::new();
        grow(&data.x, &data.y, idx.to_vec(), 0, max_depth, &mut nodes);
        Ok(Cart { nodes, max_depth })
    }

    /// The label of one feature vector: a walk down the flat array, no allocation.
    #[inline]
    pub fn predict(&self, x: &Features) -> GraspLabel {
        let mut i = 0usize;
        loop {
            match self.nodes[i] {
                Node::Leaf { label, .. } => return label,
                Node::Split {
                    feature,
                    threshold,
                    left,
                    right,
                } => {
                    i = usize::from(if x[usize::from(feature)] <= threshold {
                        left
                    } else {
                        right
                    });
                }
            }
        }
    }

    /// The plain reference of [`Cart::predict`]: recursion from the root.
    pub fn predict_reference(&self, x: &Features) -> GraspLabel {
        fn at(nodes: &[Node], i: usize, x: &Features) -> GraspLabel {
            match nodes[i] {
                Node::Leaf { label, .. } => label,
                Node::Split {
                    feature,
                    threshold,
                    left,
                    right,
                } => {
                    let next = if x[usize::from(feature)] <= threshold {
                        left
                    } else {
                        right
                    };
                    at(nodes, usize::from(next), x)
                }
            }
        }
        at(&self.nodes, 0, x)
    }

    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The depth limit the tree was fitted with.
    pub fn max_depth(&self) -> u8 {
        self.max_depth
    }

    /// The depth actually reached (levels of splits on the longest path).
    pub fn depth(&self) -> u8 {
        fn d(nodes: &[Node], i: usize) -> u8 {
            match nodes[i] {
                Node::Leaf { .. } => 0,
                Node::Split { left, right, .. } => {
                    1 + d(nodes, usize::from(left)).max(d(nodes, usize::from(right)))
                }
            }
        }
        d(&self.nodes, 0)
    }

    pub fn leaves(&self) -> usize {
        self.nodes
            .iter()
            .filter(|n| matches!(n, Node::Leaf { .. }))
            .count()
    }

    /// Fraction of `data` labelled correctly.
    pub fn accuracy(&self, data: &TrainingSet) -> f64 {
        let ok = data
            .x
            .iter()
            .zip(&data.y)
            .filter(|(x, y)| self.predict(x) == **y)
            .count();
        ok as f64 / data.len() as f64
    }

    /// The tree as JSON (format [`TREE_FORMAT`], version [`TREE_VERSION`]).
    pub fn to_json(&self) -> String {
        let file = TreeFile {
            format: TREE_FORMAT.into(),
            version: TREE_VERSION,
            features: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
            labels: GraspLabel::ALL
                .iter()
                .map(|l| l.name().to_string())
                .collect(),
            max_depth: self.max_depth,
            nodes: self.nodes.clone(),
        };
        let mut s = serde_json::to_string_pretty(&file).expect("a tree serialises");
        s.push('\n');
        s
    }

    /// Reads a tree written by [`Cart::to_json`], refusing another format or version, another
    /// feature or label list, a feature index out of range, a non-finite threshold, a child
    /// index that is not after its parent or out of range, and a node no path reaches.
    pub fn from_json(text: &str) -> Result<Cart, TreeError> {
        let file: TreeFile = serde_json::from_str(text)?;
        if file.format != TREE_FORMAT || file.version != TREE_VERSION {
            return Err(TreeError::Format {
                found: format!("{} version {}", file.format, file.version),
            });
        }
        if file.features != FEATURE_NAMES {
            return Err(TreeError::Node {
                node: 0,
                reason: format!("features {:?}, expected {:?}", file.features, FEATURE_NAMES),
            });
        }
        let labels: Vec<&str> = GraspLabel::ALL.iter().map(|l| l.name()).collect();
        if file.labels != labels {
            return Err(TreeError::Node {
                node: 0,
                reason: format!("labels {:?}, expected {labels:?}", file.labels),
            });
        }
        if file.nodes.is_empty() || file.nodes.len() > usize::from(u16::MAX) {
            return Err(TreeError::Node {
                node: 0,
                reason: format!("{} nodes, expected 1..=65535", file.nodes.len()),
            });
        }
        let mut parents = vec![0u32; file.nodes.len()];
        for (i, n) in file.nodes.iter().enumerate() {
            if let Node::Split {
                feature,
                threshold,
                left,
                right,
            } = *n
            {
                let bad = |reason: String| TreeError::Node { node: i, reason };
                if usize::from(feature) >= FEATURES {
                    return Err(bad(format!("feature {feature} is not below {FEATURES}")));
                }
                if !threshold.is_finite() {
                    return Err(bad(format!("threshold {threshold} is not finite")));
                }
                for c in [left, right] {
                    let c = usize::from(c);
                    if c <= i || c >= file.nodes.len() {
                        return Err(bad(format!(
                            "child {c} is not in {}..{}",
                            i + 1,
                            file.nodes.len()
                        )));
                    }
                    parents[c] += 1;
                }
            }
        }
        if let Some(node) = (1..parents.len()).find(|&i| parents[i] != 1) {
            return Err(TreeError::Node {
                node,
                reason: format!("has {} parents, expected 1", parents[node]),
            });
        }
        let cart = Cart {
            nodes: file.nodes,
            max_depth: file.max_depth,
        };
        if cart.depth() > file.max_depth {
            return Err(TreeError::Node {
                node: 0,
                reason: format!(
                    "depth {} is over max_depth {}",
                    cart.depth(),
                    file.max_depth
                ),
            });
        }
        Ok(cart)
    }

    /// The tree as a Graphviz DOT digraph (splits as `feature <= threshold`, leaves with their
    /// label and training counts; left edges labelled "yes").
    pub fn to_dot(&self) -> String {
        let mut s =
            String::from("digraph grasp_tree {\n  node [shape=box, fontname=\"Helvetica\"];\n");
        for (i, n) in self.nodes.iter().enumerate() {
            match *n {
                Node::Split {
                    feature,
                    threshold,
                    left,
                    right,
                } => {
                    s.push_str(&format!(
                        "  n{i} [label=\"{} <= {threshold:.4}\"];\n  n{i} -> n{left} [label=\"yes\"];\n  n{i} -> n{right} [label=\"no\"];\n",
                        FEATURE_NAMES[usize::from(feature)]
                    ));
                }
                Node::Leaf { label, counts } => {
                    s.push_str(&format!(
                        "  n{i} [label=\"{}\\n[{}, {}, {}]\", style=rounded];\n",
                        label.name(),
                        counts[0],
                        counts[1],
                        counts[2]
                    ));
                }
            }
        }
        s.push_str("}\n");
        s
    }
}

fn grow(
    x: &[Features],
    y: &[GraspLabel],
    idx: Vec<usize>,
    depth: u8,
    max_depth: u8,
    nodes: &mut Vec<Node>,
) -> u16 {
    let me = nodes.len();
    let counts = counts_of(y, &idx);
    nodes.push(Node::Leaf {
        label: majority(&counts),
        counts,
    });
    let pure = counts.iter().filter(|&&c| c > 0).count() <= 1;
    if depth >= max_depth || pure || idx.len() < 2 {
        return me as u16;
    }
    let Some((feature, threshold, _)) = best_split(x, y, &idx) else {
        return me as u16;
    };
    let (l, r): (Vec<usize>, Vec<usize>) = idx
        .iter()
        .partition(|&&i| x[i][usize::from(feature)] <= threshold);
    let left = grow(x, y, l, depth + 1, max_depth, nodes);
    let right = grow(x, y, r, depth + 1, max_depth, nodes);
    nodes[me] = Node::Split {
        feature,
        threshold,
        left,
        right,
    };
    me as u16
}

/// Leave-one-out accuracy at one depth: each sample is predicted by a tree fitted on all the
/// others.
pub fn loo_accuracy(data: &TrainingSet, depth: u8) -> Result<f64, TreeError> {
    let n = data.len();
    if n < 2 {
        return Err(TreeError::TooFewForLoo { n });
    }
    let mut correct = 0usize;
    let mut idx: Vec<usize> = Vec::with_capacity(n - 1);
    for held in 0..n {
        idx.clear();
        idx.extend((0..n).filter(|&i| i != held));
        let tree = Cart::fit_indices(data, &idx, depth)?;
        if tree.predict(&data.x[held]) == data.y[held] {
            correct += 1;
        }
    }
    Ok(correct as f64 / n as f64)
}

/// The LOO accuracy at one depth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepthScore {
    pub depth: u8,
    pub loo_accuracy: f64,
}

/// LOO accuracy for every depth of [`DEPTHS`].
pub fn depth_curve(data: &TrainingSet) -> Result<Vec<DepthScore>, TreeError> {
    DEPTHS
        .map(|depth| {
            Ok(DepthScore {
                depth,
                loo_accuracy: loo_accuracy(data, depth)?,
            })
        })
        .collect()
}

/// How far below the best LOO accuracy the chosen depth may be (*assumption*: the paper kept
/// depth 3 as "sufficient" without a rule; 0.02 is about three of 164 samples).
pub const DEPTH_TOLERANCE: f64 = 0.02;

/// The smallest depth whose LOO accuracy is within `tolerance` of the best; `None` for an
/// empty curve.
pub fn choose_depth(curve: &[DepthScore], tolerance: f64) -> Option<u8> {
    let best = curve
        .iter()
        .map(|d| d.loo_accuracy)
        .fold(f64::NAN, f64::max);
    curve
        .iter()
        .find(|d| d.loo_accuracy >= best - tolerance)
        .map(|d| d.depth)
}

#[cfg(test)]
mod tests;
