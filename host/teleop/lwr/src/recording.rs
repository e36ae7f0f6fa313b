//! A recording on disk: the folder a synthetic run writes and a user can bring from a real
//! camera (`docs/teleop/lwr.md` section 2.4). Layout:
//!
//! ```text
//! intrinsics.json          {"width", "height", "fx", "fy", "cx", "cy", "fps"}
//! frames/NNNN_rgb.png      8-bit RGB, frame NNNN (four digits or more, from 0000)
//! frames/NNNN_depth.png    16-bit grey, registered depth in millimetres, 0 = no reading
//! gt_markers_60hz.csv      t_s,id,name,x_m,y_m,z_m       (optional: the reference)
//! gt_labels.csv            frame,t_s,flex,phase,visible  (optional: the truth per frame)
//! meta.json                how a synthetic recording was made (optional)
//! ```
//!
//! Every file is written atomically (a temporary name, renamed when complete). Reading checks
//! each file and names the file, line and field of the first problem.

use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageFormat};
use serde::{Deserialize, Serialize};

use crate::camera::{Frame, Intrinsics, MARKER_NAMES, MARKERS};
use crate::code::FlexBits;
use crate::scene::Scene;

/// The largest file read (a 640x480 PNG is well under this).
pub const MAX_FILE_BYTES: u64 = 64 << 20;
/// The largest image side accepted.
pub const MAX_SIDE: u32 = 4096;

/// Errors of reading or writing a recording; each names its file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error(transparent)]
    File(#[from] inhand_fsio::FileError),
    #[error("{}: {field}: {why}", file.display())]
    Field {
        file: PathBuf,
        field: String,
        why: String,
    },
    #[error("{}: line {line}: {field}: {why}", file.display())]
    Line {
        file: PathBuf,
        line: usize,
        field: &'static str,
        why: String,
    },
    #[error("{}: no frames (expected frames/0000_rgb.png)", dir.display())]
    NoFrames { dir: PathBuf },
}

fn field(file: &Path, field: impl Into<String>, why: impl Into<String>) -> RecordingError {
    RecordingError::Field {
        file: file.to_path_buf(),
        field: field.into(),
        why: why.into(),
    }
}

/// `intrinsics.json`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IntrinsicsFile {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub fps: f64,
}

/// One row of `gt_labels.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Label {
    pub frame: u32,
    pub t_s: f64,
    pub flex: FlexBits,
    pub phase: String,
    pub visible: [bool; MARKERS],
}

/// The 60 Hz reference: marker centres over time.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Reference {
    samples: Vec<(f64, [[f64; 3]; MARKERS])>,
}

impl Reference {
    pub fn new(samples: Vec<(f64, [[f64; 3]; MARKERS])>) -> Reference {
        Reference { samples }
    }

    pub fn samples(&self) -> &[(f64, [[f64; 3]; MARKERS])] {
        &self.samples
    }

    /// The reference at `t`, interpolated linearly between its samples (`None` outside).
    pub fn at(&self, t: f64) -> Option<[[f64; 3]; MARKERS]> {
        let s = &self.samples;
        let (first, last) = (s.first()?.0, s.last()?.0);
        if !(first..=last).contains(&t) {
            return None;
        }
        let i = s.partition_point(|x| x.0 <= t);
        if i == s.len() {
            return Some(s[i - 1].1);
        }
        let (a, b) = (&self.samples[i - 1], &self.samples[i]);
        let x = if b.0 > a.0 {
            (t - a.0) / (b.0 - a.0)
        } else {
            0.0
        };
        Some(std::array::from_fn(|m| {
            std::array::from_fn(|c| a.1[m][c] + x * (b.1[m][c] - a.1[m][c]))
        }))
    }
}

/// An opened recording.
#[derive(Clone, Debug)]
pub struct Recording {
    dir: PathBuf,
    intrinsics: Intrinsics,
    fps: f64,
    frames: u32,
    labels: Option<Vec<Label>>,
    reference: Option<Reference>,
}

fn frame_path(dir: &Path, k: u32, what: &str) -> PathBuf {
    dir.join("frames").join(format!("{k:04}_{what}.png"))
}

fn png_bytes(img: DynamicImage, path: &Path) -> Result<Vec<u8>, RecordingError> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, ImageFormat::Png)
        .map_err(|e| field(path, "png", e.to_string()))?;
    Ok(out.into_inner())
}

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), RecordingError> {
    inhand_fsio::write_atomic(path, |w| std::io::Write::write_all(w, bytes))?;
    Ok(())
}

/// Write frame `frame` into `dir/frames`.
pub fn write_frame(dir: &Path, frame: &Frame) -> Result<(), RecordingError> {
    let rgb_path = frame_path(dir, frame.index, "rgb");
    let depth_path = frame_path(dir, frame.index, "depth");
    let rgb = image::RgbImage::from_raw(frame.width, frame.height, frame.rgb.clone()).ok_or_else(
        || {
            field(
                &rgb_path,
                "size",
                "RGB buffer does not match the frame size",
            )
        },
    )?;
    write_bytes(
        &rgb_path,
        &png_bytes(DynamicImage::ImageRgb8(rgb), &rgb_path)?,
    )?;
    let depth = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(
        frame.width,
        frame.height,
        frame.depth_mm.clone(),
    )
    .ok_or_else(|| {
        field(
            &depth_path,
            "size",
            "depth buffer does not match the frame size",
        )
    })?;
    write_bytes(
        &depth_path,
        &png_bytes(DynamicImage::ImageLuma16(depth), &depth_path)?,
    )?;
    Ok(())
}

/// How a synthetic recording was made (`meta.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    pub scenario: String,
    pub clutter: u32,
    pub seed: u64,
    pub profile: String,
    pub frames: u32,
}

/// Write the first `frames` frames of `scene` (all with `None`) as a recording in `dir`.
pub fn write_scene(dir: &Path, scene: &Scene, frames: Option<u32>) -> Result<u32, RecordingError> {
    let n = frames.unwrap_or(scene.frames()).min(scene.frames());
    std::fs::create_dir_all(dir.join("frames"))
        .map_err(|e| field(dir, "frames/", e.to_string()))?;
    let k = scene.intrinsics();
    let intr = IntrinsicsFile {
        width: k.width,
        height: k.height,
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
        fps: crate::scene::FPS,
    };
    let json = |v: &dyn erased::Json, path: &Path| -> Result<(), RecordingError> {
        write_bytes(path, v.json().as_bytes())
    };
    json(&intr, &dir.join("intrinsics.json"))?;
    let cfg = scene.config();
    json(
        &Meta {
            scenario: cfg.scenario.name().into(),
            clutter: cfg.clutter,
            seed: cfg.seed,
            profile: cfg.profile.name().into(),
            frames: n,
        },
        &dir.join("meta.json"),
    )?;
    let mut labels = String::from("frame,t_s,flex,phase,visible\n");
    for i in 0..n {
        let (frame, visible) = scene.frame(i);
        write_frame(dir, &frame)?;
        let truth = scene.truth(frame.t_s);
        let vis: String = visible.iter().map(|&v| if v { '1' } else { '0' }).collect();
        labels.push_str(&format!(
            "{i},{:.6},{},{},{vis}\n",
            frame.t_s,
            truth.flex.code(),
            truth.phase.name()
        ));
    }
    write_bytes(&dir.join("gt_labels.csv"), labels.as_bytes())?;
    let mut gt = String::from("t_s,id,name,x_m,y_m,z_m\n");
    let samples = (f64::from(n) / crate::scene::FPS * crate::scene::GT_HZ).ceil() as u32;
    for i in 0..samples {
        let (t, m) = scene.reference(i);
        for (id, p) in m.iter().enumerate() {
            gt.push_str(&format!(
                "{t:.6},{id},{},{:.6},{:.6},{:.6}\n",
                MARKER_NAMES[id], p[0], p[1], p[2]
            ));
        }
    }
    write_bytes(&dir.join("gt_markers_60hz.csv"), gt.as_bytes())?;
    Ok(n)
}

/// JSON through one function for the two file types.
mod erased {
    pub trait Json {
        fn json(&self) -> String;
    }
    impl<T: serde::Serialize> Json for T {
        fn json(&self) -> String {
            serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
        }
    }
}

fn parse<T: std::str::FromStr>(
    file: &Path,
    line: usize,
    name: &'static str,
    s: Option<&str>,
) -> Result<T, RecordingError> {
    let s = s.ok_or_else(|| RecordingError::Line {
        file: file.to_path_buf(),
        line,
        field: name,
        why: "missing".into(),
    })?;
    s.trim().parse().map_err(|_| RecordingError::Line {
        file: file.to_path_buf(),
        line,
        field: name,
        why: format!("{s:?} is not a valid value"),
    })
}

fn bits(
    file: &Path,
    line: usize,
    name: &'static str,
    s: &str,
    n: usize,
) -> Result<Vec<bool>, RecordingError> {
    if s.len() != n || !s.chars().all(|c| c == '0' || c == '1') {
        return Err(RecordingError::Line {
            file: file.to_path_buf(),
            line,
            field: name,
            why: format!("{s:?} is not {n} characters of 0 and 1"),
        });
    }
    Ok(s.chars().map(|c| c == '1').collect())
}

fn read_text(path: &Path, what: &'static str) -> Result<String, RecordingError> {
    Ok(inhand_fsio::read_limited_text(path, MAX_FILE_BYTES, what)?)
}

impl Recording {
    /// Open a recording folder: the intrinsics, the frame count, and the ground truth files
    /// when present.
    pub fn open(dir: &Path) -> Result<Recording, RecordingError> {
        let ipath = dir.join("intrinsics.json");
        let text = read_text(&ipath, "intrinsics")?;
        let i: IntrinsicsFile =
            serde_json::from_str(&text).map_err(|e| field(&ipath, "json", e.to_string()))?;
        if !(16..=MAX_SIDE).contains(&i.width) || !(16..=MAX_SIDE).contains(&i.height) {
            return Err(field(
                &ipath,
                "width/height",
                format!("{}x{} is outside 16..={MAX_SIDE}", i.width, i.height),
            ));
        }
        for (name, v) in [("fx", i.fx), ("fy", i.fy)] {
            if !(v.is_finite() && v > 1.0) {
                return Err(field(
                    &ipath,
                    name,
                    format!("{v} must be a finite focal length over 1 px"),
                ));
            }
        }
        for (name, v, hi) in [("cx", i.cx, i.width), ("cy", i.cy, i.height)] {
            if !(v.is_finite() && (0.0..=f64::from(hi)).contains(&v)) {
                return Err(field(
                    &ipath,
                    name,
                    format!("{v} must lie inside the image"),
                ));
            }
        }
        if !(i.fps.is_finite() && (1.0..=1000.0).contains(&i.fps)) {
            return Err(field(
                &ipath,
                "fps",
                format!("{} must be in 1..=1000", i.fps),
            ));
        }
        let mut frames = 0;
        while frame_path(dir, frames, "rgb").is_file() {
            frames += 1;
        }
        if frames == 0 {
            return Err(RecordingError::NoFrames {
                dir: dir.to_path_buf(),
            });
        }
        let lpath = dir.join("gt_labels.csv");
        let labels = if lpath.is_file() {
            Some(read_labels(&lpath)?)
        } else {
            None
        };
        let gpath = dir.join("gt_markers_60hz.csv");
        let reference = if gpath.is_file() {
            Some(read_reference(&gpath)?)
        } else {
            None
        };
        Ok(Recording {
            dir: dir.to_path_buf(),
            intrinsics: Intrinsics {
                width: i.width,
                height: i.height,
                fx: i.fx,
                fy: i.fy,
                cx: i.cx,
                cy: i.cy,
            },
            fps: i.fps,
            frames,
            labels,
            reference,
        })
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    pub fn frames(&self) -> u32 {
        self.frames
    }

    pub fn labels(&self) -> Option<&[Label]> {
        self.labels.as_deref()
    }

    pub fn reference(&self) -> Option<&Reference> {
        self.reference.as_ref()
    }

    /// Frame `k`'s capture time: from the labels when present, else `k / fps`.
    pub fn frame_time(&self, k: u32) -> f64 {
        self.labels
            .as_ref()
            .and_then(|l| l.get(k as usize))
            .filter(|l| l.frame == k)
            .map_or(f64::from(k) / self.fps, |l| l.t_s)
    }

    /// Read frame `k`, checking both images' types and sizes.
    pub fn frame(&self, k: u32) -> Result<Frame, RecordingError> {
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let load = |path: &Path| -> Result<DynamicImage, RecordingError> {
            let bytes = inhand_fsio::read_limited(path, MAX_FILE_BYTES, "frame images")?;
            let img = image::load_from_memory_with_format(&bytes, ImageFormat::Png)
                .map_err(|e| field(path, "png", e.to_string()))?;
            if img.width() != w || img.height() != h {
                return Err(field(
                    path,
                    "size",
                    format!(
                        "{}x{}, intrinsics.json says {w}x{h}",
                        img.width(),
                        img.height()
                    ),
                ));
            }
            Ok(img)
        };
        let rgb_path = frame_path(&self.dir, k, "rgb");
        let rgb = match load(&rgb_path)? {
            DynamicImage::ImageRgb8(i) => i.into_raw(),
            other => {
                return Err(field(
                    &rgb_path,
                    "colour type",
                    format!("{:?}, expected 8-bit RGB", other.color()),
                ));
            }
        };
        let depth_path = frame_path(&self.dir, k, "depth");
        let depth = match load(&depth_path)? {
            DynamicImage::ImageLuma16(i) => i.into_raw(),
            other => {
                return Err(field(
                    &depth_path,
                    "colour type",
                    format!("{:?}, expected 16-bit grey millimetres", other.color()),
                ));
            }
        };
        Ok(Frame {
            index: k,
            t_s: self.frame_time(k),
            width: w,
            height: h,
            rgb,
            depth_mm: depth,
        })
    }
}

fn read_labels(path: &Path) -> Result<Vec<Label>, RecordingError> {
    let text = read_text(path, "label files")?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let ln = n + 1;
        let mut f = line.split(',');
        let frame: u32 = parse(path, ln, "frame", f.next())?;
        let t_s: f64 = parse(path, ln, "t_s", f.next())?;
        if !t_s.is_finite() {
            return Err(RecordingError::Line {
                file: path.to_path_buf(),
                line: ln,
                field: "t_s",
                why: "not finite".into(),
            });
        }
        let flex_s: String = parse(path, ln, "flex", f.next())?;
        let flex = bits(path, ln, "flex", &flex_s, 5)?;
        let phase: String = parse(path, ln, "phase", f.next())?;
        let vis_s: String = parse(path, ln, "visible", f.next())?;
        let vis = bits(path, ln, "visible", &vis_s, MARKERS)?;
        out.push(Label {
            frame,
            t_s,
            flex: FlexBits::from_flags(std::array::from_fn(|i| flex[i])),
            phase,
            visible: std::array::from_fn(|i| vis[i]),
        });
    }
    Ok(out)
}

fn read_reference(path: &Path) -> Result<Reference, RecordingError> {
    let text = read_text(path, "reference files")?;
    let mut samples: Vec<(f64, [[f64; 3]; MARKERS], [bool; MARKERS])> = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let ln = n + 1;
        let mut f = line.split(',');
        let t: f64 = parse(path, ln, "t_s", f.next())?;
        let id: usize = parse(path, ln, "id", f.next())?;
        let _name: String = parse(path, ln, "name", f.next())?;
        let x: f64 = parse(path, ln, "x_m", f.next())?;
        let y: f64 = parse(path, ln, "y_m", f.next())?;
        let z: f64 = parse(path, ln, "z_m", f.next())?;
        if id >= MARKERS {
            return Err(RecordingError::Line {
                file: path.to_path_buf(),
                line: ln,
                field: "id",
                why: format!("{id} is not a marker (0..=10)"),
            });
        }
        if ![t, x, y, z].iter().all(|v| v.is_finite()) {
            return Err(RecordingError::Line {
                file: path.to_path_buf(),
                line: ln,
                field: "t_s/x_m/y_m/z_m",
                why: "not finite".into(),
            });
        }
        match samples.last_mut() {
            Some(s) if s.0 == t => {
                s.1[id] = [x, y, z];
                s.2[id] = true;
            }
            Some(s) if s.0 > t => {
                return Err(RecordingError::Line {
                    file: path.to_path_buf(),
                    line: ln,
                    field: "t_s",
                    why: format!("{t} goes back in time"),
                });
            }
            _ => {
                let mut m = [[0.0; 3]; MARKERS];
                let mut seen = [false; MARKERS];
                m[id] = [x, y, z];
                seen[id] = true;
                samples.push((t, m, seen));
            }
        }
    }
    if let Some(s) = samples.iter().find(|s| !s.2.iter().all(|&v| v)) {
        return Err(field(
            path,
            "id",
            format!("the sample at t = {} lacks some of the 11 markers", s.0),
        ));
    }
    Ok(Reference::new(
        samples.into_iter().map(|s| (s.0, s.1)).collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> Frame {
        Frame {
            index: 0,
            t_s: 0.0,
            width: 32,
            height: 24,
            rgb: (0..32 * 24 * 3).map(|i| (i % 251) as u8).collect(),
            depth_mm: (0..32 * 24).map(|i| (i * 7) as u16).collect(),
        }
    }

    fn write_intrinsics(dir: &Path, text: &str) {
        std::fs::write(dir.join("intrinsics.json"), text).unwrap();
    }

    const GOOD: &str =
        r#"{"width":32,"height":24,"fx":30.0,"fy":30.0,"cx":15.5,"cy":11.5,"fps":30.0}"#;

    #[test]
    fn a_users_recording_round_trips_and_bad_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("frames")).unwrap();
        write_intrinsics(dir.path(), GOOD);
        write_frame(dir.path(), &frame()).unwrap();
        let rec = Recording::open(dir.path()).unwrap();
        assert_eq!(rec.frames(), 1);
        assert!(rec.labels().is_none() && rec.reference().is_none());
        assert_eq!(rec.frame(0).unwrap(), frame());
        // No partial files are left.
        let names: Vec<String> = std::fs::read_dir(dir.path().join("frames"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| n.ends_with(".png")), "{names:?}");

        write_intrinsics(dir.path(), &GOOD.replace("\"fx\":30.0", "\"fx\":-3.0"));
        let e = Recording::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("intrinsics.json") && e.contains("fx"), "{e}");
        write_intrinsics(dir.path(), &GOOD.replace("\"width\":32", "\"width\":40"));
        let e = Recording::open(dir.path())
            .unwrap()
            .frame(0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("0000_rgb.png") && e.contains("size"), "{e}");
        write_intrinsics(dir.path(), GOOD);
        // An 8-bit depth image is refused.
        let grey = image::GrayImage::new(32, 24);
        grey.save(frame_path(dir.path(), 0, "depth")).unwrap();
        let e = Recording::open(dir.path())
            .unwrap()
            .frame(0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("0000_depth.png") && e.contains("16-bit"), "{e}");

        std::fs::write(
            dir.path().join("gt_labels.csv"),
            "frame,t_s,flex,phase,visible\n0,0.0,1102,hold,11111111111\n",
        )
        .unwrap();
        let e = Recording::open(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("gt_labels.csv") && e.contains("line 2") && e.contains("flex"),
            "{e}"
        );
        std::fs::remove_file(dir.path().join("gt_labels.csv")).unwrap();
        std::fs::write(
            dir.path().join("gt_markers_60hz.csv"),
            "t_s,id,name,x_m,y_m,z_m\n0.0,12,wrist,0,0,1\n",
        )
        .unwrap();
        let e = Recording::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("gt_markers_60hz.csv") && e.contains("id"), "{e}");
        let empty = tempfile::tempdir().unwrap();
        write_intrinsics(empty.path(), GOOD);
        assert!(matches!(
            Recording::open(empty.path()),
            Err(RecordingError::NoFrames { .. })
        ));
    }

    #[test]
    fn the_reference_interpolates_between_samples() {
        let a = [[0.0, 0.0, 1.0]; MARKERS];
        let b = [[0.1, 0.0, 1.0]; MARKERS];
        let r = Reference::new(vec![(0.0, a), (1.0 / 60.0, b)]);
        let m = r.at(0.5 / 60.0).unwrap();
        assert!((m[3][0] - 0.05).abs() < 1e-12);
        assert_eq!(r.at(0.0), Some(a));
        assert_eq!(r.at(1.0 / 60.0), Some(b));
        assert_eq!(r.at(-1.0), None);
        assert_eq!(r.at(1.0), None);
    }
}
