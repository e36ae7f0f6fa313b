//! An installed `inhand` (`cargo install --path host/cli`) runs with no source tree around it:
//! the built binary, copied into an empty temporary folder and run from there with an empty
//! environment, finds its built-in packages and image.

use std::process::Command;

#[test]
fn the_binary_works_outside_the_source_tree() {
    let dir = tempfile::tempdir().unwrap();
    let exe = dir.path().join("inhand");
    std::fs::copy(env!("CARGO_BIN_EXE_inhand"), &exe).unwrap();
    let run = |args: &[&str]| {
        let out = Command::new(&exe)
            .args(args)
            .current_dir(dir.path())
            .env_clear()
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "inhand {args:?}:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let sim = run(&["simulate"]);
    assert!(
        sim.contains("weights/ruler/ruler.inhand (built in)") && sim.contains("conv5"),
        "{sim}"
    );
    let catch = run(&["scenario", "catch", "--trials", "1"]);
    assert!(
        catch.starts_with(
            "catch: weights weights/ruler/ruler.inhand (built in), weights/drill/drill.inhand (built in), weights/pencil/pencil.inhand (built in), object class `ruler`, seed 1\n"
        ),
        "{catch}"
    );
    assert!(catch.contains("caught "), "{catch}");
    // Nothing was written next to the binary.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("inhand")]);
}
