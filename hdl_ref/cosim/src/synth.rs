//! Synthesis of the reference design: Yosys 0.23 `synth_xilinx -family xc7`
//! on `hdl_ref/rtl/*.v` with top `accelerator`, and its cell counts against the XC7A75T
//! (design.md section 1: 180 DSP48E1, 105 RAMB36; 47,200 LUTs, 94,400 flip-flops) and against the
//! paper (Fast Reactive Grasping section III-C: 108 DSP units) and design.md section 5 (78 RAMB36 for the 39
//! planes of 6,336 B). The paper gives no LUT or flip-flop figures.
//!
//! A run takes about half a minute; its `stat` output is cached in
//! `<work>/yosys-<hash>/` (hash of the sources, the script and the Yosys version) and a file
//! lock keeps parallel processes from synthesizing the same design twice.

use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

use crate::error::{CosimError, Result};
use crate::{rtl_sources, run_command};

/// A device's resources.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Device {
    pub name: &'static str,
    pub dsp48e1: u64,
    pub ramb36: u64,
    pub luts: u64,
    pub ffs: u64,
}

/// The paper's part (design.md section 1).
pub const XC7A75T: Device = Device {
    name: "XC7A75T-1CSG324C",
    dsp48e1: 180,
    ramb36: 105,
    luts: 47_200,
    ffs: 94_400,
};

/// DSP48E1 of the convolution unit (Fast Reactive Grasping: "108 DSP units", 12 lanes x 9 taps).
pub const PAPER_DSP: u64 = 108;
/// RAMB36 of the seven banks (design.md section 5: 39 planes x 2).
pub const SPEC_RAMB36: u64 = 78;

/// LUTs of a 7-series LUT-RAM or shift-register primitive.
fn memory_luts(cell: &str) -> Option<u64> {
    Some(match cell {
        "RAM32X1S" | "RAM64X1S" | "SRL16E" | "SRLC32E" => 1,
        "RAM32X1D" | "RAM64X1D" | "RAM128X1S" => 2,
        "RAM32M" | "RAM64M" | "RAM128X1D" | "RAM256X1S" => 4,
        _ => return None,
    })
}

/// Cell counts of the synthesized design.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthReport {
    pub cells: BTreeMap<String, u64>,
    /// Wall time of the Yosys run that produced the counts.
    pub seconds: f64,
    /// The counts came from the cache.
    pub cached: bool,
}

impl SynthReport {
    fn count(&self, cell: &str) -> u64 {
        self.cells.get(cell).copied().unwrap_or(0)
    }

    pub fn dsp48e1(&self) -> u64 {
        self.count("DSP48E1")
    }

    pub fn ramb36(&self) -> u64 {
        self.count("RAMB36E1")
    }

    pub fn ramb18(&self) -> u64 {
        self.count("RAMB18E1")
    }

    /// Block RAM in RAMB36 units (two RAMB18 share one RAMB36 site).
    pub fn ramb36_equivalent(&self) -> u64 {
        self.ramb36() + self.ramb18().div_ceil(2)
    }

    /// LUTs used as logic (LUT1..LUT6).
    pub fn logic_luts(&self) -> u64 {
        (1..=6).map(|i| self.count(&format!("LUT{i}"))).sum()
    }

    /// LUTs used as distributed RAM or shift registers.
    pub fn memory_luts(&self) -> u64 {
        self.cells
            .iter()
            .filter_map(|(c, n)| memory_luts(c).map(|l| l * n))
            .sum()
    }

    pub fn luts(&self) -> u64 {
        self.logic_luts() + self.memory_luts()
    }

    /// Flip-flops (FDRE, FDSE, FDCE, FDPE).
    pub fn ffs(&self) -> u64 {
        ["FDRE", "FDSE", "FDCE", "FDPE"]
            .iter()
            .map(|c| self.count(c))
            .sum()
    }

    /// The design fits `device` and has the paper's 108 DSP48E1.
    pub fn check(&self, device: &Device) -> Result<()> {
        let mut over = Vec::new();
        for (what, used, have) in [
            ("DSP48E1", self.dsp48e1(), device.dsp48e1),
            ("RAMB36", self.ramb36_equivalent(), device.ramb36),
            ("LUT", self.luts(), device.luts),
            ("FF", self.ffs(), device.ffs),
        ] {
            if used > have {
                over.push(format!("{what} {used} > {have}"));
            }
        }
        if !over.is_empty() {
            return Err(CosimError::Resources {
                detail: format!("does not fit the {}: {}", device.name, over.join(", ")),
            });
        }
        if self.dsp48e1() != PAPER_DSP {
            return Err(CosimError::Resources {
                detail: format!(
                    "{} DSP48E1, the convolution unit has {PAPER_DSP} (12 lanes x 9 taps)",
                    self.dsp48e1()
                ),
            });
        }
        Ok(())
    }

    /// The resource table (Markdown) against `device`.
    pub fn table(&self, device: &Device) -> String {
        let pct = |u: u64, h: u64| 100.0 * u as f64 / h as f64;
        let mut s = format!(
            "| resource | used | {} | use | paper / design |\n|---|---|---|---|---|\n",
            device.name
        );
        let rows = [
            (
                "DSP48E1",
                self.dsp48e1(),
                device.dsp48e1,
                PAPER_DSP.to_string(),
            ),
            (
                "RAMB36 (RAMB36E1 + RAMB18E1 / 2)",
                self.ramb36_equivalent(),
                device.ramb36,
                format!("{SPEC_RAMB36} (design.md section 5)"),
            ),
            ("LUT (logic + memory)", self.luts(), device.luts, "-".into()),
            ("FF", self.ffs(), device.ffs, "-".into()),
        ];
        for (name, used, have, paper) in rows {
            s.push_str(&format!(
                "| {name} | {used} | {have} | {:.1} % | {paper} |\n",
                pct(used, have)
            ));
        }
        s.push_str(&format!(
            "\nRAMB36E1 {}, RAMB18E1 {}; LUTs {} as logic, {} as distributed RAM / shift registers.\n",
            self.ramb36(),
            self.ramb18(),
            self.logic_luts(),
            self.memory_luts()
        ));
        s
    }
}

impl fmt::Display for SynthReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.table(&XC7A75T))?;
        writeln!(
            f,
            "Yosys run: {:.1} s{}",
            self.seconds,
            if self.cached { " (cached)" } else { "" }
        )
    }
}

/// Parse the cell counts of Yosys `stat`: the last "Number of cells" block (the whole
/// hierarchy's totals when the design is not flattened).
pub fn parse_stat(text: &str) -> Option<BTreeMap<String, u64>> {
    let start = text.rfind("Number of cells:")?;
    let mut cells = BTreeMap::new();
    for line in text[start..].lines().skip(1) {
        let mut f = line.split_whitespace();
        match (f.next(), f.next(), f.next()) {
            (Some(cell), Some(n), None) => match n.parse() {
                Ok(n) => {
                    cells.insert(cell.to_string(), n);
                }
                Err(_) => break,
            },
            _ => break,
        }
    }
    (!cells.is_empty()).then_some(cells)
}

/// Synthesize the design (or reuse the cached result) under `work`.
pub fn synthesize(work: &Path, yosys_version: &str) -> Result<SynthReport> {
    let files = rtl_sources()?;
    let mut script = String::new();
    for f in &files {
        script.push_str(&format!("read_verilog {}\n", f.display()));
    }
    script.push_str("synth_xilinx -family xc7 -top accelerator\n");
    let hash = crate::content_hash(&files, &[&script, yosys_version])?;
    let dir = work.join(format!("yosys-{}", &hash[..16]));
    let stat = dir.join("stat.txt");
    let seconds = dir.join("seconds.txt");
    let cached = || -> Option<SynthReport> {
        let cells = parse_stat(&std::fs::read_to_string(&stat).ok()?)?;
        let seconds = std::fs::read_to_string(&seconds)
            .ok()?
            .trim()
            .parse()
            .ok()?;
        Some(SynthReport {
            cells,
            seconds,
            cached: true,
        })
    };
    if let Some(r) = cached() {
        return Ok(r);
    }
    std::fs::create_dir_all(&dir).map_err(|e| CosimError::io(&dir, e))?;
    let lock_path = work.join("yosys.lock");
    let lock = File::create(&lock_path).map_err(|e| CosimError::io(&lock_path, e))?;
    lock.lock().map_err(|e| CosimError::io(&lock_path, e))?;
    if let Some(r) = cached() {
        return Ok(r);
    }
    let stat_tmp = dir.join("stat.txt.tmp");
    script.push_str(&format!("tee -q -o {} stat\n", stat_tmp.display()));
    let script_path = dir.join("synth.ys");
    std::fs::write(&script_path, &script).map_err(|e| CosimError::io(&script_path, e))?;
    let t0 = Instant::now();
    run_command(
        Command::new("yosys")
            .arg("-q")
            .arg("-l")
            .arg(dir.join("yosys.log"))
            .arg("-s")
            .arg(&script_path),
    )?;
    let secs = t0.elapsed().as_secs_f64();
    let text = std::fs::read_to_string(&stat_tmp).map_err(|e| CosimError::io(&stat_tmp, e))?;
    let cells = parse_stat(&text).ok_or_else(|| CosimError::BenchOutput {
        path: stat_tmp.clone(),
        detail: "no cell counts in Yosys' stat output".into(),
    })?;
    std::fs::write(&seconds, format!("{secs:.1}\n")).map_err(|e| CosimError::io(&seconds, e))?;
    std::fs::rename(&stat_tmp, &stat).map_err(|e| CosimError::io(&stat, e))?;
    crate::prune(work, "yosys-", &dir)?;
    Ok(SynthReport {
        cells,
        seconds: secs,
        cached: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const STAT: &str = "
=== accelerator ===
   Number of cells:                  3
     FDRE                            1
     LUT2                            2

=== design hierarchy ===

   accelerator                       1
     dsp_mul                       108
   Number of wires:               4906
   Number of cells:              12939
     DSP48E1                       108
     FDRE                         5420
     FDSE                            9
     LUT6                         1222
     RAM128X1S                     192
     RAM64M                         32
     RAMB18E1                        3
     RAMB36E1                       78
     SRL16E                        204

";

    #[test]
    fn stat_totals_are_the_last_cell_block() {
        let r = SynthReport {
            cells: parse_stat(STAT).expect("cell counts"),
            seconds: 0.0,
            cached: false,
        };
        assert_eq!(r.dsp48e1(), 108);
        assert_eq!(r.ramb36_equivalent(), 80);
        assert_eq!(r.ffs(), 5429);
        assert_eq!(r.memory_luts(), 192 * 2 + 32 * 4 + 204);
        assert_eq!(r.luts(), 1222 + 716);
        assert!(r.check(&XC7A75T).is_ok());
        let small = Device {
            ffs: 5000,
            ..XC7A75T
        };
        assert!(matches!(r.check(&small), Err(CosimError::Resources { .. })));
    }

    #[test]
    fn a_design_without_108_dsps_is_refused() {
        let mut cells = parse_stat(STAT).expect("cell counts");
        cells.insert("DSP48E1".into(), 109);
        let r = SynthReport {
            cells,
            seconds: 0.0,
            cached: false,
        };
        assert!(matches!(
            r.check(&XC7A75T),
            Err(CosimError::Resources { .. })
        ));
    }
}
