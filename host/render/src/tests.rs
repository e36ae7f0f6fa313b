//! Dataset generator tests: masks against geometry, determinism, the folder and its index, and
//! bad input.

use super::geometry::{FOCAL_PX, Paint, Pose, Shade};
use super::objects::{Background, Occluder, RulerMaterial, RulerStyle};
use super::scene::{Camera, Instance};
use super::*;

fn plain_camera() -> Camera {
    Camera {
        focus_mm: 500.0,
        defocus: 60.0,
        object_motion: [0.0, 0.0],
        camera_motion: [0.0, 0.0],
        exposure: 1.0,
        white_balance: [1.0, 1.0, 1.0],
        saturation: 1.0,
        gamma: 1.0,
        vignette: 0.1,
        read_noise: 2.0,
        shot_noise: 0.2,
        row_noise: 0.5,
        chroma_subsampling: true,
        jpeg_quality: Some(60),
        tear: None,
        noise_seed: 3,
    }
}

fn plain_background() -> Background {
    Background {
        roll_deg: 0.0,
        wall_top: [0.6, 0.6, 0.6],
        wall_bottom: [0.5, 0.5, 0.5],
        blocks: Vec::new(),
    }
}

/// An axis-aligned ruler: at distance FOCAL_PX mm one mm is one pixel, so a 300 x 25.3 mm
/// ruler centred at (44.2, 36.1) covers x in [-105.8, 194.2) (clipped to the image) and
/// y in [23.45, 48.75): the pixel centres 23.5 .. 48.5, rows 23..=48.
fn ruler_scene() -> Scene {
    Scene {
        object: ObjectKind::Ruler,
        background: plain_background(),
        instances: vec![Instance::Ruler {
            pose: Pose {
                x: 44.2,
                y: 36.1,
                angle_deg: 0.0,
                distance_mm: FOCAL_PX,
                mirror: false,
            },
            style: RulerStyle {
                material: RulerMaterial::Steel,
                length_mm: 300.0,
                width_mm: 25.3,
                colour: [0.7, 0.7, 0.7],
                ink: [0.1, 0.1, 0.1],
                both_edges: true,
                sheen_at: 0.0,
                grain_phase: 0.0,
            },
        }],
        occluders: Vec::new(),
        camera: plain_camera(),
    }
}

fn count_centres(lo: f32, hi: f32) -> u32 {
    // Pixel centres k + 0.5 with lo <= k + 0.5 < hi.
    let first = (lo - 0.5).ceil() as i32;
    let last = ((hi - 0.5).ceil() as i32) - 1;
    (last - first + 1).max(0) as u32
}

#[test]
fn axis_aligned_mask_equals_the_analytic_area() {
    let r = render(&ruler_scene());
    let rows = count_centres(36.1 - 12.65, 36.1 + 12.65);
    assert_eq!(rows, 26);
    assert_eq!(r.stats.positive_pixels, rows * WIDTH);
    assert_eq!(r.stats.occlusion, 0.0);
    // Exactly the rows 23..=48.
    for y in 0..HEIGHT as usize {
        let row_set = (0..WIDTH as usize).all(|x| r.mask[y * WIDTH as usize + x]);
        let row_clear = (0..WIDTH as usize).all(|x| !r.mask[y * WIDTH as usize + x]);
        assert!(
            if (23..=48).contains(&y) {
                row_set
            } else {
                row_clear
            },
            "row {y}"
        );
    }
    // Within rounding of the analytic area 88 * 25.3.
    assert!((r.stats.positive_pixels as f32 - 88.0 * 25.3).abs() <= 88.0);
}

#[test]
fn occluder_removes_its_area_from_the_mask() {
    let mut scene = ruler_scene();
    // A cup whose body is the rectangle-like trapezoid with equal top and bottom: 20 px wide
    // (x 10..30), from y 0 to 72, in front of the ruler.
    scene.occluders.push(Occluder::Cup {
        pose: Pose {
            x: 20.0,
            y: 0.0,
            angle_deg: 0.0,
            distance_mm: FOCAL_PX,
            mirror: false,
        },
        height_mm: 72.0,
        top_mm: 20.0,
        bottom_mm: 20.0,
        colour: [0.2, 0.2, 0.8],
        light: 0.0,
    });
    let r = render(&scene);
    assert_eq!(r.stats.unoccluded_pixels, 26 * 88);
    assert_eq!(r.stats.positive_pixels, 26 * (88 - 20));
    assert!((r.stats.occlusion - 20.0 / 88.0).abs() < 1e-6);
    assert!(!r.mask[30 * 88 + 15] && r.mask[30 * 88 + 35]);
}

#[test]
fn mask_pngs_are_strictly_binary_and_none_is_empty() {
    let params = Params::default();
    for object in [
        ObjectKind::Ruler,
        ObjectKind::Drill,
        ObjectKind::Pencil,
        ObjectKind::None,
    ] {
        for id in 0..6 {
            let (scene, r) = sample(object, &params, 11, id);
            let decoded = image::load_from_memory(&mask_png(&r.mask))
                .unwrap()
                .to_luma8();
            assert!(decoded.pixels().all(|p| p[0] == 0 || p[0] == 255));
            let n = decoded.pixels().filter(|p| p[0] == 255).count() as u32;
            assert_eq!(n, r.stats.positive_pixels);
            if object == ObjectKind::None {
                assert!(scene.instances.is_empty());
                assert_eq!(n, 0, "none must give empty masks");
            }
        }
    }
}

#[test]
fn objects_are_mostly_visible_and_of_plausible_size() {
    let params = Params::default();
    for object in [ObjectKind::Ruler, ObjectKind::Drill, ObjectKind::Pencil] {
        let counts: Vec<u32> = (0..40)
            .map(|id| sample(object, &params, 5, id).1.stats.positive_pixels)
            .collect();
        let visible = counts.iter().filter(|&&c| c > 0).count();
        assert!(
            visible >= 30,
            "{object:?}: only {visible}/40 frames show the object"
        );
        let mean = counts.iter().sum::<u32>() as f32 / 40.0;
        assert!(
            (100.0..5000.0).contains(&mean),
            "{object:?}: mean positive pixels {mean}"
        );
    }
}

#[test]
fn same_seed_same_bytes_different_seed_different_bytes() {
    let params = Params::default();
    for object in [
        ObjectKind::Ruler,
        ObjectKind::Drill,
        ObjectKind::Pencil,
        ObjectKind::None,
    ] {
        let (s1, a) = sample(object, &params, 42, 3);
        let (s2, b) = sample(object, &params, 42, 3);
        assert_eq!(s1, s2);
        assert_eq!(png(&a.image), png(&b.image));
        assert_eq!(mask_png(&a.mask), mask_png(&b.mask));
        let (_, c) = sample(object, &params, 43, 3);
        assert_ne!(png(&a.image), png(&c.image));
        let (_, d) = sample(object, &params, 42, 4);
        assert_ne!(png(&a.image), png(&d.image));
    }
}

#[test]
fn scene_from_the_index_renders_the_same_frame() {
    let (scene, r) = sample(ObjectKind::Pencil, &Params::default(), 9, 1);
    let json = serde_json::to_string(&scene).unwrap();
    let back: Scene = serde_json::from_str(&json).unwrap();
    assert_eq!(back, scene);
    let r2 = render(&back);
    assert_eq!(r2.image, r.image);
    assert_eq!(r2.mask, r.mask);
}

#[test]
fn torn_frames_move_the_mask_with_the_image() {
    let mut scene = ruler_scene();
    scene.camera.tear = Some(scene::Tear::Missing { row: 30 });
    let r = render(&scene);
    assert_eq!(r.stats.positive_pixels, (30 - 23) * 88);
    assert!(r.image.rows().skip(30).flatten().all(|p| p.0 == [0, 0, 0]));
    // A shift keeps the count (full-width rows wrap) but moves a cut-off object.
    let mut scene = ruler_scene();
    if let Instance::Ruler { pose, .. } = &mut scene.instances[0] {
        pose.x = 44.0 + 150.0 - 20.0; // the ruler's left end at x = 24
    }
    scene.camera.tear = Some(scene::Tear::Shift { row: 0, dx: 10 });
    let r = render(&scene);
    assert!(!r.mask[30 * 88 + 30] && r.mask[30 * 88 + 35]);
}

#[test]
fn blur_and_noise_do_not_change_the_mask() {
    let sharp = render(&ruler_scene());
    let mut scene = ruler_scene();
    scene.camera.defocus = 400.0;
    scene.camera.object_motion = [0.0, 6.0];
    scene.camera.read_noise = 12.0;
    let blurred = render(&scene);
    assert_eq!(sharp.mask, blurred.mask);
    assert_ne!(sharp.image, blurred.image);
    assert!(blurred.stats.defocus_px > 0.5 && blurred.stats.motion_px == 6.0);
}

#[test]
fn paper_and_finger_look_right() {
    // A paper sheet is bright, the silicone rim green.
    let mut scene = ruler_scene();
    scene.instances.clear();
    scene.background.blocks.push(objects::Block {
        shape: geometry::Shape::Rect {
            min: [-200.0, -200.0],
            max: [0.0, 200.0],
        },
        paint: Paint::flat([0.93, 0.93, 0.91]).with_shade(Shade::Flat),
    });
    scene.occluders.push(Occluder::FingerRim {
        centre: [44.0, 72.0 + 90.0],
        radius_px: 100.0,
        colour: objects::SILICONE,
    });
    let r = render(&scene);
    let p = r.image.get_pixel(10, 20).0;
    assert!(p.iter().all(|&c| c > 190), "paper {p:?}");
    let g = r.image.get_pixel(44, 70).0;
    assert!(g[1] > g[0] + 20 && g[1] > g[2] + 20, "silicone {g:?}");
    assert_eq!(r.stats.positive_pixels, 0);
}

#[test]
fn split_counts() {
    assert_eq!(train_count(100, 0.9), 90);
    assert_eq!(train_count(5, 0.9), 4);
    assert_eq!(train_count(1, 0.9), 1);
    assert_eq!(train_count(10, 1.0), 10);
    assert_eq!(train_count(10, 0.01), 1);
    assert!(
        check_split(0.0).is_err() && check_split(1.5).is_err() && check_split(f64::NAN).is_err()
    );
    assert!(check_split(1.0).is_ok());
}

fn opts(count: u32) -> Options {
    Options {
        object: ObjectKind::Drill,
        count,
        seed: 7,
        split: 0.9,
        force: false,
        keep: 0,
    }
}

fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".inhand-"))
        .collect()
}

#[test]
fn folder_and_index_match_and_are_reproducible() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let report = generate(&opts(12), &out, &|_| {}).unwrap();
    assert_eq!((report.train, report.test), (11, 1));
    let index: Index =
        serde_json::from_slice(&std::fs::read(out.join("index.json")).unwrap()).unwrap();
    assert_eq!(index.seed, 7);
    assert_eq!(index.generator_version, GENERATOR_VERSION);
    assert_eq!(index.images.len(), 12);
    assert_eq!(index.params, Params::default());
    for (i, e) in index.images.iter().enumerate() {
        assert_eq!(e.id, i as u64);
        assert!(e.image.starts_with(&format!("{}/", e.split)));
        assert_eq!(e.split, if i < 11 { "train" } else { "test" });
        let mask = quant::image::load_mask(&out.join(&e.mask), WIDTH, HEIGHT).unwrap();
        assert_eq!(
            mask.iter().filter(|&&m| m).count() as u32,
            e.positive_pixels
        );
        let (_, r) = sample(ObjectKind::Drill, &Params::default(), 7, e.id);
        assert_eq!(std::fs::read(out.join(&e.image)).unwrap(), png(&r.image));
    }
    // The calibration reader of `inhand quantize` takes the folders as they are.
    let samples =
        quant::image::load_folder(&out.join("train"), quant::image::Resize::Refuse).unwrap();
    assert_eq!(samples.len(), 11);
    assert!(samples.iter().all(|s| s.mask.is_some()));
    // A second run into another folder gives identical bytes (image i depends on (seed, i)).
    let out2 = tmp.path().join("ds2");
    generate(&opts(12), &out2, &|_| {}).unwrap();
    for name in [
        "index.json",
        "train/0003.png",
        "train/0003_mask.png",
        "test/0011.png",
    ] {
        assert_eq!(
            std::fs::read(out.join(name)).unwrap(),
            std::fs::read(out2.join(name)).unwrap(),
            "{name}"
        );
    }
    assert!(leftovers(tmp.path()).is_empty());
}

#[test]
fn existing_folder_is_refused_unless_forced() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    let err = generate(&opts(3), &out, &|_| {}).unwrap_err().to_string();
    assert!(
        err.contains("not empty") && err.contains("--force"),
        "{err}"
    );
    assert!(out.join("keep.txt").exists());
    let forced = Options {
        force: true,
        ..opts(3)
    };
    generate(&forced, &out, &|_| {}).unwrap();
    assert!(!out.join("keep.txt").exists());
    assert!(out.join("index.json").exists());
    assert!(leftovers(tmp.path()).is_empty());
    // An empty folder is fine without --force.
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    generate(&opts(2), &empty, &|_| {}).unwrap();
}

#[test]
fn bad_targets_and_counts_give_clear_errors_and_no_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let err = format!("{:#}", generate(&opts(2), &file, &|_| {}).unwrap_err());
    assert!(err.contains("not a folder"), "{err}");
    // Parent is a file: nothing can be created there.
    let err = format!(
        "{:#}",
        generate(&opts(2), &file.join("ds"), &|_| {}).unwrap_err()
    );
    assert!(
        err.contains("output folder") && err.contains("Not a directory"),
        "{err}"
    );
    let err = generate(&opts(0), &tmp.path().join("zero"), &|_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("--count"), "{err}");
    let bad_split = Options {
        split: 1.2,
        ..opts(2)
    };
    let err = generate(&bad_split, &tmp.path().join("s"), &|_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("--split"), "{err}");
    let names: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("file")]);
}
