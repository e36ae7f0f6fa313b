//! Design-space sweeps (`inhand explore`; design.md section 5.8, over the accelerator of Fast
//! Reactive Grasping section III-C): the event-level estimator
//! ([`crate::estimate`]) over every combination of a grid of hardware fields, with the points
//! that do not fit the device or the network dropped (and counted by reason), and two Pareto
//! fronts: latency against DSP48E1 slices and latency against energy per inference.
//!
//! A grid is TOML with the field paths of the `--hw` file ([`HwConfig`]), each holding a
//! non-empty list of values, and optionally `device`, a list of built-in Artix-7 parts
//! ([`PARTS`]) that set `device.name`, `device.dsp48` and `device.ramb36`:
//!
//! ```toml
//! device = ["XC7A35T", "XC7A75T"]
//! clock_mhz = [50.0, 100.0]
//! lanes = [12, 16]
//! [link]
//! byte_period_ns = [740.0, 100.0]
//! ```
//!
//! The points are every combination, the fields in the order of the `--hw` file (`device`
//! first) and the last of them varying fastest; that is also the order of the CSV's columns.
//! Fields left out keep the defaults of the `--hw` file. A value that no configuration could
//! hold (outside its field's bounds, a negative count, a float for an integer field) refuses
//! the grid with the field and the value; combinations that do not fit (DSPs or block RAM over
//! the device's budget, fewer lanes or planes than the network needs) are dropped.
//!
//! The module does no I/O: [`Grid::from_toml`] takes the text, [`Sweep::to_csv`] returns it;
//! it lives beside the estimator because it is the estimator run many times.

use std::fmt;

use serde::Serialize;

use crate::config::HwConfig;
use crate::error::SimError;
use crate::report::Report;

/// A built-in FPGA part: its resources from the Xilinx 7-series product table (DS180,
/// Artix-7 family: DSP48E1 slices, 36 Kb block RAMs, 6-input LUTs). A sweep checks the DSP and
/// block-RAM budgets; the LUTs are listed for the reader, as the model has no LUT estimate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Part {
    pub name: &'static str,
    pub dsp48: usize,
    pub ramb36: usize,
    pub luts: usize,
}

/// The Artix-7 parts a grid's `device` list may name.
pub const PARTS: [Part; 5] = [
    Part {
        name: "XC7A35T",
        dsp48: 90,
        ramb36: 50,
        luts: 20_800,
    },
    Part {
        name: "XC7A50T",
        dsp48: 120,
        ramb36: 75,
        luts: 32_600,
    },
    Part {
        name: "XC7A75T",
        dsp48: 180,
        ramb36: 105,
        luts: 47_200,
    },
    Part {
        name: "XC7A100T",
        dsp48: 240,
        ramb36: 135,
        luts: 63_400,
    },
    Part {
        name: "XC7A200T",
        dsp48: 740,
        ramb36: 365,
        luts: 133_800,
    },
];

/// The part named `name` (case-insensitive).
pub fn part(name: &str) -> Option<&'static Part> {
    PARTS.iter().find(|p| p.name.eq_ignore_ascii_case(name))
}

/// Most points a grid may expand to (the sweep keeps every point's results).
pub const MAX_POINTS: u64 = 2_000_000;

/// Why a grid was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GridError {
    #[error("cannot parse the grid at line {line}: {message}")]
    Toml { line: usize, message: String },
    #[error(
        "unknown field `{field}` (a grid lists the `--hw` fields, e.g. `clock_mhz` or `link.byte_period_ns`, or `device`)"
    )]
    UnknownField { field: String },
    #[error("field `{field}`: `{value}` is not a list of values (write `{field} = [{value}]`)")]
    NotAList { field: String, value: String },
    #[error("field `{field}`: the list is empty")]
    EmptyList { field: String },
    #[error("field `{field}`: value `{value}` is not {expected}")]
    WrongType {
        field: String,
        value: String,
        expected: &'static str,
    },
    #[error("field `{field}`: value `{value}` is refused: {reason}")]
    BadValue {
        field: String,
        value: String,
        reason: String,
    },
    #[error("field `device`: unknown part `{value}` (known: {known})")]
    UnknownPart { value: String, known: String },
    #[error("the grid has {points} points, at most {MAX_POINTS}")]
    TooManyPoints { points: u128 },
}

/// What kind of value a field takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Float,
    Int,
}

/// A grid value, converted once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Setting {
    Float(f64),
    Int(u64),
    Part(&'static Part),
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Setting::Float(v) => write!(f, "{v}"),
            Setting::Int(v) => write!(f, "{v}"),
            Setting::Part(p) => f.write_str(p.name),
        }
    }
}

/// One settable field of [`HwConfig`]: its path in the TOML file and where it goes.
struct FieldDef {
    path: &'static str,
    kind: Kind,
    set: fn(&mut HwConfig, Setting) -> Option<()>,
}

fn float(s: Setting) -> Option<f64> {
    match s {
        Setting::Float(v) => Some(v),
        _ => None,
    }
}

fn count<T: TryFrom<u64>>(s: Setting) -> Option<T> {
    match s {
        Setting::Int(v) => T::try_from(v).ok(),
        _ => None,
    }
}

macro_rules! fields {
    ($( $path:literal : $kind:ident => |$c:ident, $v:ident| $set:expr ),* $(,)?) => {
        &[$(FieldDef {
            path: $path,
            kind: Kind::$kind,
            set: |$c: &mut HwConfig, $v: Setting| { $set; Some(()) },
        }),*]
    };
}

/// Every numeric field of [`HwConfig`] (the test `every_hw_field_is_listed` holds this list
/// to the serialized configuration).
const FIELDS: &[FieldDef] = fields![
    "clock_mhz": Float => |c, v| c.clock_mhz = float(v)?,
    "lanes": Int => |c, v| c.lanes = count(v)?,
    "taps": Int => |c, v| c.taps = count(v)?,
    "image.width": Int => |c, v| c.image.width = count(v)?,
    "image.height": Int => |c, v| c.image.height = count(v)?,
    "link.byte_period_ns": Float => |c, v| c.link.byte_period_ns = float(v)?,
    "link.header_bytes": Int => |c, v| c.link.header_bytes = count(v)?,
    "pipeline.multiply": Int => |c, v| c.pipeline.multiply = count(v)?,
    "pipeline.tap_tree": Int => |c, v| c.pipeline.tap_tree = count(v)?,
    "pipeline.lane_tree": Int => |c, v| c.pipeline.lane_tree = count(v)?,
    "pipeline.bias": Int => |c, v| c.pipeline.bias = count(v)?,
    "pipeline.round": Int => |c, v| c.pipeline.round = count(v)?,
    "pipeline.shift": Int => |c, v| c.pipeline.shift = count(v)?,
    "pipeline.saturate": Int => |c, v| c.pipeline.saturate = count(v)?,
    "pipeline.write": Int => |c, v| c.pipeline.write = count(v)?,
    "bram.camera_banks": Int => |c, v| c.bram.camera_banks = count(v)?,
    "bram.working_planes": Int => |c, v| c.bram.working_planes = count(v)?,
    "bram.ramb36_bytes": Int => |c, v| c.bram.ramb36_bytes = count(v)?,
    "device.dsp48": Int => |c, v| c.device.dsp48 = count(v)?,
    "device.ramb36": Int => |c, v| c.device.ramb36 = count(v)?,
    "energy.static_w": Float => |c, v| c.energy.static_w = float(v)?,
    "energy.dsp_pj": Float => |c, v| c.energy.dsp_pj = float(v)?,
    "energy.bram_pj": Float => |c, v| c.energy.bram_pj = float(v)?,
    "energy.clock_pj": Float => |c, v| c.energy.clock_pj = float(v)?,
    "energy.link_pj": Float => |c, v| c.energy.link_pj = float(v)?,
    "mcu.clock_mhz": Float => |c, v| c.mcu.clock_mhz = float(v)?,
    "mcu.cycles_per_mult": Float => |c, v| c.mcu.cycles_per_mult = float(v)?,
    "mcu.cycles_per_conv_output": Float => |c, v| c.mcu.cycles_per_conv_output = float(v)?,
    "mcu.cycles_per_pool_input": Float => |c, v| c.mcu.cycles_per_pool_input = float(v)?,
    "mcu.cycles_per_upsample_output": Float => |c, v| c.mcu.cycles_per_upsample_output = float(v)?,
];

/// The grid's `device` list.
const DEVICE: &str = "device";

/// One listed field and its values.
#[derive(Clone, Debug)]
struct Axis {
    path: &'static str,
    /// `None` for `device`.
    set: Option<fn(&mut HwConfig, Setting) -> Option<()>>,
    values: Vec<Setting>,
}

/// A parsed grid: its axes in the order of the `--hw` file's fields ([`Grid::fields`]; the
/// device first, the last axis varies fastest) over the default configuration.
#[derive(Clone, Debug)]
pub struct Grid {
    axes: Vec<Axis>,
    points: u64,
}

fn apply(cfg: &mut HwConfig, axis: &Axis, value: Setting) {
    match (axis.set, value) {
        (Some(set), v) => {
            set(cfg, v).expect("grid values are converted when the grid is parsed");
        }
        (None, Setting::Part(p)) => {
            cfg.device.name = p.name.to_string();
            cfg.device.dsp48 = p.dsp48;
            cfg.device.ramb36 = p.ramb36;
        }
        (None, v) => unreachable!("the device axis holds parts, not {v:?}"),
    }
}

/// Whether a refusal of a configuration with only `path` changed is about that field's own
/// bounds (the value can never be valid) rather than a combination.
fn own_bound(err: &SimError, path: &str) -> bool {
    match err {
        SimError::Invalid { field, .. } => {
            path == *field || path.split('.').next() == Some(*field) && field.len() < path.len()
        }
        SimError::WorkingPlanes { .. } => path == "bram.working_planes",
        _ => false,
    }
}

/// A value or name from the file, shortened for an error message.
fn clip(s: &str) -> String {
    quant::error::clip(s, quant::error::NAME_ECHO).into_owned()
}

fn shown(v: &toml::Value) -> String {
    clip(&v.to_string())
}

impl Grid {
    /// Parse a grid (see the module docs). Every value is converted and checked against its
    /// field's own bounds here, so that expanding the grid cannot fail.
    pub fn from_toml(text: &str) -> Result<Self, GridError> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            let at = e.span().map_or(0, |s| s.start.min(text.len()));
            GridError::Toml {
                line: text.as_bytes()[..at]
                    .iter()
                    .filter(|&&b| b == b'\n')
                    .count()
                    + 1,
                message: clip(e.message().trim_end()),
            }
        })?;
        let mut leaves = Vec::new();
        flatten("", &table, &mut leaves);
        let mut axes = Vec::with_capacity(leaves.len());
        for (path, value) in leaves {
            axes.push(axis(&path, value)?);
        }
        // TOML tables do not keep their order: the axes go in the order of the `--hw` file's
        // fields, the device first.
        axes.sort_by_key(|a| FIELDS.iter().position(|f| f.path == a.path));
        let points = axes
            .iter()
            .map(|a| a.values.len() as u128)
            .product::<u128>();
        if points > MAX_POINTS as u128 {
            return Err(GridError::TooManyPoints { points });
        }
        Ok(Self {
            axes,
            points: points as u64,
        })
    }

    /// Points of the whole grid (1 for a grid that lists no field: the default).
    pub fn points(&self) -> u64 {
        self.points
    }

    /// The listed field paths: `device` first, then in the order of the `--hw` file.
    pub fn fields(&self) -> Vec<&'static str> {
        self.axes.iter().map(|a| a.path).collect()
    }

    /// The values of point `index` (`< points()`), one per field.
    pub fn values(&self, index: u64) -> Vec<Setting> {
        let mut rest = index;
        let mut out = vec![Setting::Int(0); self.axes.len()];
        for (o, a) in out.iter_mut().zip(&self.axes).rev() {
            let n = a.values.len() as u64;
            *o = a.values[(rest % n) as usize];
            rest /= n;
        }
        out
    }

    /// The configuration of point `index` (`< points()`): the defaults with its values.
    pub fn config(&self, index: u64) -> HwConfig {
        let mut cfg = HwConfig::default();
        for (a, v) in self.axes.iter().zip(self.values(index)) {
            apply(&mut cfg, a, v);
        }
        cfg
    }

    /// Estimate every point, calling `progress` with the points done so far now and then
    /// (every [`PROGRESS_EVERY`] points and at the end).
    pub fn sweep(&self, progress: &mut dyn FnMut(u64)) -> Sweep {
        let mut cfg = HwConfig::default();
        let mut digits = vec![0usize; self.axes.len()];
        for a in &self.axes {
            apply(&mut cfg, a, a.values[0]);
        }
        let mut kept = Vec::new();
        let mut dropped: Vec<(Drop, u64)> = Vec::new();
        for index in 0..self.points {
            match cfg.validate() {
                Ok(hw) => kept.push(Point {
                    index,
                    metrics: Metrics::of(&hw),
                    front: Front::default(),
                }),
                Err(e) => {
                    let why = Drop::of(&e);
                    match dropped.iter_mut().find(|(d, _)| *d == why) {
                        Some((_, n)) => *n += 1,
                        None => dropped.push((why, 1)),
                    }
                }
            }
            if (index + 1) % PROGRESS_EVERY == 0 {
                progress(index + 1);
            }
            // The odometer: the last axis turns fastest; only changed fields are set again.
            for (d, a) in digits.iter_mut().zip(&self.axes).rev() {
                *d += 1;
                if *d < a.values.len() {
                    apply(&mut cfg, a, a.values[*d]);
                    break;
                }
                *d = 0;
                apply(&mut cfg, a, a.values[0]);
            }
        }
        progress(self.points);
        mark_front(&mut kept, |m| m.dsps as f64, |f| &mut f.dsp);
        mark_front(&mut kept, |m| m.mj, |f| &mut f.energy);
        dropped.sort_by_key(|d| std::cmp::Reverse(d.1));
        Sweep {
            grid: self.clone(),
            points: kept,
            dropped,
        }
    }
}

/// How often [`Grid::sweep`] reports progress, in points.
pub const PROGRESS_EVERY: u64 = 4096;

fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => flatten(&path, t, out),
            v => out.push((path, v.clone())),
        }
    }
}

fn axis(path: &str, value: toml::Value) -> Result<Axis, GridError> {
    let def = FIELDS.iter().find(|f| f.path == path);
    if def.is_none() && path != DEVICE {
        return Err(GridError::UnknownField { field: clip(path) });
    }
    let toml::Value::Array(list) = value else {
        return Err(GridError::NotAList {
            field: path.to_string(),
            value: shown(&value),
        });
    };
    if list.is_empty() {
        return Err(GridError::EmptyList {
            field: path.to_string(),
        });
    }
    let Some(def) = def else {
        let values = list
            .iter()
            .map(|v| match v {
                toml::Value::String(s) => {
                    part(s)
                        .map(Setting::Part)
                        .ok_or_else(|| GridError::UnknownPart {
                            value: clip(s),
                            known: PARTS.map(|p| p.name).join(", "),
                        })
                }
                v => Err(GridError::WrongType {
                    field: DEVICE.into(),
                    value: shown(v),
                    expected: "a part name (a string)",
                }),
            })
            .collect::<Result<_, _>>()?;
        return Ok(Axis {
            path: DEVICE,
            set: None,
            values,
        });
    };
    let mut values = Vec::with_capacity(list.len());
    for v in &list {
        let setting = match (def.kind, v) {
            (Kind::Float, toml::Value::Float(x)) => Setting::Float(*x),
            (Kind::Float, toml::Value::Integer(i)) => Setting::Float(*i as f64),
            (Kind::Int, toml::Value::Integer(i)) if *i >= 0 => Setting::Int(*i as u64),
            (Kind::Int, _) => {
                return Err(GridError::WrongType {
                    field: path.into(),
                    value: shown(v),
                    expected: "a non-negative integer",
                });
            }
            (Kind::Float, _) => {
                return Err(GridError::WrongType {
                    field: path.into(),
                    value: shown(v),
                    expected: "a number",
                });
            }
        };
        let mut cfg = HwConfig::default();
        let refuse = |reason: String| GridError::BadValue {
            field: path.into(),
            value: shown(v),
            reason,
        };
        (def.set)(&mut cfg, setting).ok_or_else(|| refuse("too large for the field".into()))?;
        if let Err(e) = cfg.validate()
            && own_bound(&e, path)
        {
            return Err(refuse(e.to_string()));
        }
        values.push(setting);
    }
    Ok(Axis {
        path: def.path,
        set: Some(def.set),
        values,
    })
}

/// What one point costs and gives, from the estimator's report.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Metrics {
    pub cycles: u64,
    pub ms: f64,
    /// Mean GOPS of the convolution layers.
    pub gops: f64,
    /// Energy of one inference, mJ.
    pub mj: f64,
    pub dsps: usize,
    pub ramb36: usize,
    /// The microcontroller estimate's time over the FPGA's.
    pub mcu_speedup: f64,
}

impl Metrics {
    fn of(hw: &crate::config::Validated) -> Self {
        let r = Report::new(hw, &crate::estimate::estimate_stats(hw));
        Self {
            cycles: r.total.row.cycles,
            ms: r.total.row.ms,
            gops: r.total.mean_gops,
            mj: r.total.row.energy_mj,
            dsps: hw.geometry().dsps,
            ramb36: hw.geometry().ramb36_used,
            mcu_speedup: r.total.row.speedup,
        }
    }
}

/// On which Pareto front a point lies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Front {
    /// No other point is as fast with as few DSPs and better in one of them.
    pub dsp: bool,
    /// No other point is as fast with as little energy and better in one of them.
    pub energy: bool,
}

impl Front {
    /// The CSV's `on_front` value.
    pub fn label(&self) -> &'static str {
        match (self.dsp, self.energy) {
            (true, true) => "both",
            (true, false) => "dsp",
            (false, true) => "energy",
            (false, false) => "no",
        }
    }
}

/// Why a point was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Drop {
    /// More DSP48E1 than the device has.
    DspBudget,
    /// More RAMB36 than the device has.
    BramBudget,
    /// Fewer lanes than a layer's input channels.
    Lanes,
    /// Fewer working planes than the widest layer.
    WorkingPlanes,
    /// Another refusal of the combination, naming its field.
    Field(&'static str),
}

impl Drop {
    fn of(e: &SimError) -> Self {
        match e {
            SimError::DspOverBudget { .. } => Drop::DspBudget,
            SimError::BramOverBudget { .. } => Drop::BramBudget,
            SimError::CinAboveLanes { .. } => Drop::Lanes,
            SimError::WorkingPlanes { .. } => Drop::WorkingPlanes,
            SimError::Invalid { field, .. } => Drop::Field(field),
            _ => Drop::Field("configuration"),
        }
    }
}

impl fmt::Display for Drop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Drop::DspBudget => f.write_str("DSPs over the device's budget"),
            Drop::BramBudget => f.write_str("RAMB36 over the device's budget"),
            Drop::Lanes => f.write_str("fewer lanes than a layer's input channels"),
            Drop::WorkingPlanes => f.write_str("fewer working planes than the widest layer"),
            Drop::Field(field) => write!(f, "`{field}` refused in this combination"),
        }
    }
}

/// A point that fits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Its index in the grid ([`Grid::values`]).
    pub index: u64,
    pub metrics: Metrics,
    pub front: Front,
}

/// A finished sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub grid: Grid,
    /// The points that fit, in grid order.
    pub points: Vec<Point>,
    /// Dropped points by reason, most frequent first.
    pub dropped: Vec<(Drop, u64)>,
}

/// Mark the points on the front of latency (ms) against `cost`: those no other point beats in
/// one and matches or beats in the other. Sorting by latency, then cost, one sweep finds them.
fn mark_front(
    points: &mut [Point],
    cost: impl Fn(&Metrics) -> f64,
    flag: impl Fn(&mut Front) -> &mut bool,
) {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| {
        let (ma, mb) = (&points[a].metrics, &points[b].metrics);
        ma.ms.total_cmp(&mb.ms).then(cost(ma).total_cmp(&cost(mb)))
    });
    // Lowest cost among strictly faster points.
    let mut best = f64::INFINITY;
    let mut i = 0;
    while i < order.len() {
        let ms = points[order[i]].metrics.ms;
        let group_end = order[i..]
            .iter()
            .position(|&p| points[p].metrics.ms != ms)
            .map_or(order.len(), |n| i + n);
        let least = cost(&points[order[i]].metrics);
        for &p in &order[i..group_end] {
            *flag(&mut points[p].front) = cost(&points[p].metrics) == least && least < best;
        }
        best = best.min(least);
        i = group_end;
    }
}

/// The plain reference of [`mark_front`]: a point is on the front when no other point
/// dominates it (compares every pair).
pub fn on_front_plain(all: &[(f64, f64)], i: usize) -> bool {
    let (t, c) = all[i];
    !all.iter()
        .any(|&(u, d)| u <= t && d <= c && (u < t || d < c))
}

impl Sweep {
    /// Points of the grid.
    pub fn total(&self) -> u64 {
        self.grid.points()
    }

    /// Dropped points.
    pub fn dropped_total(&self) -> u64 {
        self.dropped.iter().map(|d| d.1).sum()
    }

    /// The CSV header.
    pub fn csv_header(&self) -> String {
        let mut h: Vec<&str> = self.grid.fields();
        h.extend([
            "cycles",
            "ms",
            "gops",
            "mj",
            "dsps",
            "ramb36",
            "mcu_speedup",
            "on_front",
        ]);
        h.join(",")
    }

    /// One CSV row of a point.
    pub fn csv_row(&self, p: &Point) -> String {
        let m = &p.metrics;
        let mut row: Vec<String> = self
            .grid
            .values(p.index)
            .iter()
            .map(|v| v.to_string())
            .collect();
        row.extend([
            m.cycles.to_string(),
            format!("{:.6}", m.ms),
            format!("{:.4}", m.gops),
            format!("{:.6}", m.mj),
            m.dsps.to_string(),
            m.ramb36.to_string(),
            format!("{:.3}", m.mcu_speedup),
            p.front.label().to_string(),
        ]);
        row.join(",")
    }

    /// The whole CSV: the header and one row per kept point, in grid order.
    pub fn to_csv(&self) -> String {
        let mut s = self.csv_header();
        s.push('\n');
        for p in &self.points {
            s.push_str(&self.csv_row(p));
            s.push('\n');
        }
        s
    }

    /// A summary for `--json`: counts, drops by reason and both fronts with their values.
    pub fn summary(&self) -> Summary {
        let fields = self.grid.fields();
        let row = |p: &Point| FrontPoint {
            values: fields
                .iter()
                .zip(self.grid.values(p.index))
                .map(|(f, v)| (f.to_string(), v.to_string()))
                .collect(),
            metrics: p.metrics,
        };
        let front = |pick: fn(&Front) -> bool| {
            let mut f: Vec<&Point> = self.points.iter().filter(|p| pick(&p.front)).collect();
            f.sort_by(|a, b| a.metrics.ms.total_cmp(&b.metrics.ms));
            f.into_iter().map(row).collect()
        };
        Summary {
            points: self.total(),
            kept: self.points.len() as u64,
            dropped: self
                .dropped
                .iter()
                .map(|(d, n)| (d.to_string(), *n))
                .collect(),
            front_latency_dsps: front(|f| f.dsp),
            front_latency_energy: front(|f| f.energy),
        }
    }
}

/// A front point in the summary.
#[derive(Clone, Debug, Serialize)]
pub struct FrontPoint {
    /// (field, value) in grid order.
    pub values: Vec<(String, String)>,
    pub metrics: Metrics,
}

/// What `inhand explore --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub points: u64,
    pub kept: u64,
    pub dropped: Vec<(String, u64)>,
    pub front_latency_dsps: Vec<FrontPoint>,
    pub front_latency_energy: Vec<FrontPoint>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The field list covers every field of the `--hw` file but the device's name (set by
    /// `device`), and nothing else.
    #[test]
    fn every_hw_field_is_listed() {
        let value = toml::Value::try_from(HwConfig::default()).unwrap();
        let mut leaves = Vec::new();
        flatten("", value.as_table().unwrap(), &mut leaves);
        let mut want: Vec<String> = leaves
            .into_iter()
            .map(|l| l.0)
            .filter(|p| p != "device.name")
            .collect();
        let mut got: Vec<String> = FIELDS.iter().map(|f| f.path.to_string()).collect();
        want.sort();
        got.sort();
        assert_eq!(got, want);
        // Each setter writes its own field: a grid of one value equals the TOML of that field.
        for f in FIELDS {
            let (v, text) = match f.kind {
                Kind::Float => (Setting::Float(3.5), "3.5".to_string()),
                Kind::Int => (Setting::Int(3), "3".to_string()),
            };
            let mut cfg = HwConfig::default();
            (f.set)(&mut cfg, v).unwrap();
            let (table, key) = f.path.rsplit_once('.').map_or(("", f.path), |x| x);
            let toml_text = if table.is_empty() {
                format!("{key} = {text}")
            } else {
                format!("[{table}]\n{key} = {text}")
            };
            assert_eq!(cfg, HwConfig::from_toml(&toml_text).unwrap(), "{}", f.path);
        }
    }

    #[test]
    fn expansion_orders_points_like_an_odometer() {
        let g = Grid::from_toml("clock_mhz = [50.0, 100.0]\nlanes = [12, 14, 16]").unwrap();
        assert_eq!(g.points(), 6);
        assert_eq!(g.values(4), vec![Setting::Float(100.0), Setting::Int(14)]);
        let sweep = g.sweep(&mut |_| {});
        assert_eq!(sweep.points.len(), 6);
        for p in &sweep.points {
            let hw = g.config(p.index).validate().unwrap();
            assert_eq!(p.metrics, Metrics::of(&hw));
        }
    }

    proptest! {
        /// The sorted sweep marks exactly the points no other point dominates.
        #[test]
        fn front_equals_the_pairwise_definition(
            pts in prop::collection::vec((0u8..20, 0u8..20), 1..60),
        ) {
            let metrics = |ms: f64, c: f64| Metrics {
                cycles: 0, ms, gops: 0.0, mj: c, dsps: c as usize, ramb36: 0, mcu_speedup: 0.0,
            };
            let mut points: Vec<Point> = pts
                .iter()
                .enumerate()
                .map(|(i, &(t, c))| Point {
                    index: i as u64,
                    metrics: metrics(t as f64, c as f64),
                    front: Front::default(),
                })
                .collect();
            mark_front(&mut points, |m| m.mj, |f| &mut f.energy);
            let all: Vec<(f64, f64)> = pts.iter().map(|&(t, c)| (t as f64, c as f64)).collect();
            for (i, p) in points.iter().enumerate() {
                prop_assert_eq!(p.front.energy, on_front_plain(&all, i), "point {}", i);
            }
        }
    }
}
