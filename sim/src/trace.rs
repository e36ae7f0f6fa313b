//! Chrome trace JSON output (`--trace`; opens in Perfetto and
//! chrome://tracing): layers, convolution passes, record loads over the link and IO stalls as
//! complete ("X") events on four tracks, with timestamps in simulated microseconds (cycle /
//! clock MHz), not wall-clock time.

use std::io::{self, Write};

use serde_json::{Value, json};

use crate::config::Validated;
use crate::observe::{Event, Observer};

const TRACKS: [(u32, &str); 4] = [(1, "layers"), (2, "passes"), (3, "link"), (4, "stalls")];

/// Collects events during a simulation and writes them as a Chrome trace.
#[derive(Clone, Debug)]
pub struct TraceObserver {
    names: Vec<&'static str>,
    clock_mhz: f64,
    open: [Option<u64>; 4],
    events: Vec<Value>,
}

impl TraceObserver {
    pub fn new(hw: &Validated) -> Self {
        Self {
            names: hw.program().steps().iter().map(|s| s.name).collect(),
            clock_mhz: hw.config().clock_mhz,
            open: [None; 4],
            events: Vec::new(),
        }
    }

    fn us(&self, cycle: u64) -> f64 {
        cycle as f64 / self.clock_mhz
    }

    /// Close the span open on `track` at `end` (exclusive) as an event named `name`.
    fn close(&mut self, track: usize, end: u64, name: String, cat: &str, args: Value) {
        if let Some(start) = self.open[track].take() {
            self.events.push(json!({
                "name": name,
                "cat": cat,
                "ph": "X",
                "pid": 1,
                "tid": TRACKS[track].0,
                "ts": self.us(start),
                "dur": self.us(end - start),
                "args": args,
            }));
        }
    }

    /// The trace as a JSON value.
    pub fn to_json(&self) -> Value {
        let mut events = vec![json!({
            "name": "process_name", "ph": "M", "pid": 1, "tid": 0,
            "args": {"name": "in-hand accelerator (simulated time)"}
        })];
        for (tid, name) in TRACKS {
            events.push(json!({
                "name": "thread_name", "ph": "M", "pid": 1, "tid": tid,
                "args": {"name": name}
            }));
            events.push(json!({
                "name": "thread_sort_index", "ph": "M", "pid": 1, "tid": tid,
                "args": {"sort_index": tid}
            }));
        }
        events.extend(self.events.iter().cloned());
        json!({ "traceEvents": events, "displayTimeUnit": "ns" })
    }

    /// Write the trace JSON.
    pub fn write(&self, mut out: impl Write) -> io::Result<()> {
        serde_json::to_writer(&mut out, &self.to_json())?;
        out.flush()
    }
}

impl Observer for TraceObserver {
    fn event(&mut self, cycle: u64, event: Event) {
        match event {
            Event::LayerStart { .. } => self.open[0] = Some(cycle),
            Event::LayerEnd { layer } => {
                let name = self.names[layer].to_string();
                self.close(0, cycle + 1, name, "layer", json!({ "layer": layer }));
            }
            Event::PassStart { .. } => self.open[1] = Some(cycle),
            Event::PassEnd { layer, pass } => {
                let name = format!("{} f{pass}", self.names[layer]);
                self.close(1, cycle + 1, name, "pass", json!({ "feature": pass }));
            }
            Event::RecordStart { .. } => self.open[2] = Some(cycle),
            Event::RecordEnd { record } => {
                let name = format!("record {record}");
                self.close(2, cycle + 1, name, "link", json!({ "record": record }));
            }
            Event::StallStart { .. } => self.open[3] = Some(cycle),
            Event::StallEnd { layer } => {
                let name = format!("stall {}", self.names[layer]);
                self.close(3, cycle, name, "stall", json!({ "layer": layer }));
            }
        }
    }
}
