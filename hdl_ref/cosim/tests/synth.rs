//! Synthesis of the reference design: Yosys `synth_xilinx -family xc7` must
//! give a design that fits the XC7A75T with the paper's 108 DSP48E1 and design.md section 5's 78
//! RAMB36. The table is printed and written to `<target>/tmp/hdl_ref/synth_report.md`.

use std::path::PathBuf;

use hdl_cosim::synth::{SPEC_RAMB36, XC7A75T, synthesize};
use hdl_cosim::tools::ensure_tools;

#[test]
fn design_fits_the_xc7a75t_with_108_dsp48e1_and_78_ramb36() {
    let work = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hdl_ref");
    let tools = ensure_tools(&work).unwrap_or_else(|e| panic!("{e}"));
    let report = synthesize(&work, &tools.yosys).unwrap_or_else(|e| panic!("{e}"));
    println!("{report}");
    let path = work.join("synth_report.md");
    std::fs::write(&path, report.to_string()).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    report.check(&XC7A75T).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        report.ramb36_equivalent(),
        SPEC_RAMB36,
        "block RAM: {} RAMB36E1 + {} RAMB18E1",
        report.ramb36(),
        report.ramb18()
    );
}
