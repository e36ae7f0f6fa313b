//! One co-simulated inference (design.md section 3, check 2): the same record
//! stream and image through `quant`'s golden model, the cycle-accurate simulator and the RTL
//! under Verilator. Every layer's output must be equal bit for bit between all three, and
//! the RTL's per-layer cycles, stall cycles and passes equal to the simulator's.

use std::path::Path;
use std::time::{Duration, Instant};

use quant::golden::Fmap;
use quant::record::RecordStream;
use quant::tensor::Tensor3;
use sim::HwConfig;
use sim::config::{BramGeometry, ImageSize, PipelineStages};
use sim::program::StepKind;

use crate::bench::{BenchInput, BenchRun, Fault, LayerTiming, LinkRate, run_bench};
use crate::error::{CosimError, Result};
use crate::model::Model;

/// The three runs of one inference.
#[derive(Clone, Debug)]
pub struct Cosim {
    pub rtl: BenchRun,
    pub sim: sim::Simulation,
    /// Wall time of `sim::simulate`.
    pub sim_wall: Duration,
    pub golden: Vec<Fmap>,
}

/// The link rate of a configuration, refusing one the RTL does not implement (the RTL is
/// the default geometry: 88x72, 12 lanes of 9 taps, 5 camera banks, 12 working planes, the
/// 24-cycle pipeline; the link rate is free).
pub fn link_rate(config: &HwConfig) -> Result<LinkRate> {
    let hw = config.validate()?;
    let unsupported = |field, value: String, supported: String| CosimError::Unsupported {
        field,
        value,
        supported,
    };
    let c = hw.config();
    if c.image != ImageSize::default() {
        let d = ImageSize::default();
        return Err(unsupported(
            "image",
            format!("{}x{}", c.image.width, c.image.height),
            format!("{}x{}", d.width, d.height),
        ));
    }
    if c.lanes != 12 {
        return Err(unsupported("lanes", c.lanes.to_string(), "12".into()));
    }
    if c.pipeline != PipelineStages::default() {
        return Err(unsupported(
            "pipeline",
            format!("{:?}", c.pipeline),
            format!("{:?}", PipelineStages::default()),
        ));
    }
    let bram = BramGeometry::default();
    if (c.bram.camera_banks, c.bram.working_planes) != (bram.camera_banks, bram.working_planes) {
        return Err(unsupported(
            "bram",
            format!(
                "{} camera banks, {} working planes",
                c.bram.camera_banks, c.bram.working_planes
            ),
            format!(
                "{} camera banks, {} working planes",
                bram.camera_banks, bram.working_planes
            ),
        ));
    }
    if hw.timing().header_slots > 255 {
        return Err(unsupported(
            "link.header_bytes",
            hw.timing().header_slots.to_string(),
            "0..=255".into(),
        ));
    }
    Ok(LinkRate {
        byte_cycles: hw.timing().byte_cycles,
        header_slots: hw.timing().header_slots,
    })
}

/// Bytes of a layer output as the banks hold them (the logit's i8 as its two's complement).
fn bytes(map: &Fmap) -> Vec<u8> {
    match map {
        Fmap::U8(t) => t.data().to_vec(),
        Fmap::I8(t) => t.data().iter().map(|&v| v as u8).collect(),
    }
}

/// Compare two models' outputs layer by layer.
fn compare(
    names: &[&'static str],
    a: (&'static str, &[Fmap]),
    b: (&'static str, &[Fmap]),
) -> Result<()> {
    for (layer, (x, y)) in a.1.iter().zip(b.1).enumerate() {
        if let Some((c, yy, xx, va, vb)) = x.first_difference(y)? {
            return Err(CosimError::Output {
                layer,
                name: names[layer],
                a: a.0,
                b: b.0,
                c,
                y: yy,
                x: xx,
                va,
                vb,
            });
        }
    }
    if a.1.len() != b.1.len() {
        return Err(CosimError::Timing {
            layer: a.1.len().min(b.1.len()),
            name: "-",
            what: "layers",
            rtl: a.1.len() as u64,
            sim: b.1.len() as u64,
        });
    }
    Ok(())
}

/// Run one inference under all three models in `dir` and compare them; `fault` corrupts the
/// RTL (faulty build only), to show that the comparison catches it.
pub fn cosimulate(
    model: &Model,
    dir: &Path,
    config: &HwConfig,
    stream: &RecordStream,
    image: &Tensor3<u8>,
    fault: Option<Fault>,
) -> Result<Cosim> {
    let link = link_rate(config)?;
    let golden = quant::golden::infer(stream, image)?.layers;
    let t0 = Instant::now();
    let (sim, _) = sim::simulate(config, stream, image)?;
    let sim_wall = t0.elapsed();
    let hw = config.validate()?;
    let steps = hw.program().steps();
    let names: Vec<&'static str> = steps.iter().map(|s| s.name).collect();
    compare(&names, ("sim", &sim.outputs), ("golden", &golden))?;

    let expected_outputs: Vec<Vec<u8>> = golden.iter().map(bytes).collect();
    let expected_timing: Vec<LayerTiming> = sim
        .stats
        .layers
        .iter()
        .map(|l| LayerTiming {
            cycles: l.cycles,
            stall_cycles: l.stall_cycles,
            passes: l.passes,
        })
        .collect();
    let rtl = run_bench(
        model,
        dir,
        &BenchInput {
            stream,
            image,
            expected_outputs: &expected_outputs,
            expected_timing: &expected_timing,
            expected_cycles: sim.stats.cycles,
            link,
        },
        fault,
    )?;
    let rtl_maps: Vec<Fmap> = rtl
        .outputs
        .iter()
        .zip(steps)
        .map(|(b, s)| match s.kind {
            StepKind::Conv { relu: false } => Ok(Fmap::I8(Tensor3::from_vec(
                s.output,
                b.iter().map(|&v| v as i8).collect(),
            )?)),
            _ => Ok(Fmap::U8(Tensor3::from_vec(s.output, b.clone())?)),
        })
        .collect::<Result<_>>()?;
    compare(&names, ("rtl", &rtl_maps), ("golden", &golden))?;
    compare(&names, ("rtl", &rtl_maps), ("sim", &sim.outputs))?;
    for (layer, (r, s)) in rtl.timing.iter().zip(&expected_timing).enumerate() {
        for (what, rv, sv) in [
            ("cycles", r.cycles, s.cycles),
            ("stall cycles", r.stall_cycles, s.stall_cycles),
            ("passes", r.passes, s.passes),
        ] {
            if rv != sv {
                return Err(CosimError::Timing {
                    layer,
                    name: names[layer],
                    what,
                    rtl: rv,
                    sim: sv,
                });
            }
        }
    }
    if rtl.cycles != sim.stats.cycles {
        return Err(CosimError::Timing {
            layer: steps.len(),
            name: "total",
            what: "cycles",
            rtl: rtl.cycles,
            sim: sim.stats.cycles,
        });
    }
    let logits = expected_outputs.last().map(Vec::as_slice).unwrap_or(&[]);
    if rtl.result != logits {
        let i = rtl
            .result
            .iter()
            .zip(logits)
            .position(|(a, b)| a != b)
            .unwrap_or(0);
        return Err(CosimError::BenchOutput {
            path: dir.join("out/result.hex"),
            detail: format!(
                "the result port read pixel {i} as {:#04x}, the logit is {:#04x}",
                rtl.result.get(i).copied().unwrap_or(0),
                logits.get(i).copied().unwrap_or(0)
            ),
        });
    }
    if !rtl.verdict.starts_with("PASS") {
        return Err(CosimError::Verdict {
            line: rtl.verdict.clone(),
        });
    }
    Ok(Cosim {
        rtl,
        sim,
        sim_wall,
        golden,
    })
}
