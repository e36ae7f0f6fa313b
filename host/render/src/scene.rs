//! A scene: what is in front of the fingertip camera and how the camera sees it. Everything
//! the renderer needs is in [`Scene`] (plain data, serde), so scenario code can build or edit
//! one (e.g. move the ruler between thumb and index frame by frame) and call
//! [`super::render::render`]; [`Scene::random`] draws the varied scenes of a dataset.

use serde::{Deserialize, Serialize};

use super::geometry::{Pose, Rgb};
use super::objects::{
    Background, DrillStyle, ObjectKind, Occluder, PencilStyle, RulerStyle, SILICONE,
};
use inhand_rng::Rng;

/// Image size of the OV2640 window (Fast Reactive Grasping section III-A).
pub const WIDTH: u32 = 88;
pub const HEIGHT: u32 = 72;

/// One instance of the target object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Instance {
    Ruler { pose: Pose, style: RulerStyle },
    Drill { pose: Pose, style: DrillStyle },
    Pencil { pose: Pose, style: PencilStyle },
}

impl Instance {
    pub fn pose(&self) -> Pose {
        match self {
            Instance::Ruler { pose, .. }
            | Instance::Drill { pose, .. }
            | Instance::Pencil { pose, .. } => *pose,
        }
    }
}

/// A torn or partly transferred frame (Fast Reactive Grasping Fig. 8: "not all images were transferred
/// correctly"). Applied to image and mask alike: it moves pixels, it does not blur them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Tear {
    /// Rows from `row` on are shifted right by `dx` pixels (wrapping): lost pixel sync.
    Shift { row: u32, dx: i32 },
    /// Rows from `row` on never arrived (black).
    Missing { row: u32 },
    /// Rows from `row` on repeat the last good row (stale line buffer).
    Repeat { row: u32 },
    /// A band of `rows` rows from `row` shifted by `dx`.
    Band { row: u32, rows: u32, dx: i32 },
}

/// The camera: optics, exposure, sensor and transfer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Distance in focus, mm (the fixed-focus module is sharp far away, blurry close up).
    pub focus_mm: f32,
    /// Blur gain: defocus sigma in px is `defocus * |1/d - 1/focus|` for a surface at `d` mm.
    pub defocus: f32,
    /// Object motion during the exposure, px (ruler falling, drill handed over).
    pub object_motion: [f32; 2],
    /// Camera (arm) motion during the exposure, px; the hand's own fingers do not move in it.
    pub camera_motion: [f32; 2],
    /// Exposure gain (auto exposure lagging behind a scene change).
    pub exposure: f32,
    /// Per-channel white-balance gains.
    pub white_balance: Rgb,
    /// Saturation factor of the sensor colour pipeline.
    pub saturation: f32,
    /// Tone-curve exponent.
    pub gamma: f32,
    /// Corner darkening (0 none .. 0.5 strong).
    pub vignette: f32,
    /// Read-noise sigma (in 0..255 units) and shot-noise factor.
    pub read_noise: f32,
    pub shot_noise: f32,
    /// Horizontal line noise sigma (0..255 units).
    pub row_noise: f32,
    /// YUV 4:2:2 chroma subsampling.
    pub chroma_subsampling: bool,
    /// JPEG-like 8x8 DCT quantisation at this quality (1..100), if any.
    pub jpeg_quality: Option<u8>,
    pub tear: Option<Tear>,
    /// Seed of the per-pixel noise.
    pub noise_seed: u64,
}

/// Everything in front of the camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub object: ObjectKind,
    pub background: Background,
    /// The labelled object instances, drawn in order (later ones in front).
    pub instances: Vec<Instance>,
    /// Things in front of the instances, drawn far to near.
    pub occluders: Vec<Occluder>,
    pub camera: Camera,
}

/// The knobs of [`Scene::random`]: probabilities and ranges (recorded in `index.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    pub paper_sheet: f32,
    pub finger_rim: f32,
    pub other_finger: f32,
    pub human_hand: f32,
    pub pencil_cup: f32,
    pub object_motion: f32,
    pub camera_motion: f32,
    pub max_motion_px: f32,
    pub jpeg: f32,
    pub jpeg_quality: [u8; 2],
    pub tear: f32,
    pub ruler_distance_mm: [f32; 2],
    pub drill_distance_mm: [f32; 2],
    pub pencil_distance_mm: [f32; 2],
    pub exposure: [f32; 2],
    pub defocus: [f32; 2],
    pub focus_mm: [f32; 2],
    /// Share of scenes in which the object is out of view (negatives inside a class's set).
    pub object_absent: f32,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            paper_sheet: 0.55,
            finger_rim: 0.5,
            other_finger: 0.35,
            human_hand: 0.55,
            pencil_cup: 0.65,
            object_motion: 0.35,
            camera_motion: 0.25,
            max_motion_px: 9.0,
            jpeg: 0.5,
            jpeg_quality: [30, 85],
            tear: 0.05,
            ruler_distance_mm: [35.0, 220.0],
            drill_distance_mm: [90.0, 550.0],
            pencil_distance_mm: [35.0, 220.0],
            exposure: [0.6, 1.45],
            defocus: [40.0, 110.0],
            focus_mm: [150.0, 800.0],
            object_absent: 0.04,
        }
    }
}

fn motion(rng: &mut Rng, p: f32, max: f32, dir: Option<f32>) -> [f32; 2] {
    if !rng.chance(p) {
        return [0.0, 0.0];
    }
    let len = rng.range(1.0, max);
    let a = match dir {
        Some(d) => d + rng.range(-0.3, 0.3),
        None => rng.range(0.0, std::f32::consts::TAU),
    };
    [len * a.cos(), len * a.sin()]
}

/// A point inside the image, mostly away from the border.
fn spot(rng: &mut Rng) -> (f32, f32) {
    (
        rng.range(0.1, 0.9) * WIDTH as f32,
        rng.range(0.1, 0.9) * HEIGHT as f32,
    )
}

impl Scene {
    /// A random scene of `object`.
    pub fn random(object: ObjectKind, params: &Params, rng: &mut Rng) -> Self {
        let background = Background::random(rng, params.paper_sheet);
        let mut instances = Vec::new();
        let mut occluders = Vec::new();
        let mut object_dir = None;
        let present = object != ObjectKind::None && !rng.chance(params.object_absent);
        let cup_wanted = rng.chance(params.pencil_cup);
        match object {
            ObjectKind::Ruler if present => {
                let (x, y) = spot(rng);
                // Falling or held near vertical most of the time, any angle sometimes.
                let angle = if rng.chance(0.7) {
                    90.0 + rng.range(-30.0, 30.0)
                } else {
                    rng.range(0.0, 180.0)
                };
                object_dir = Some(angle.to_radians());
                instances.push(Instance::Ruler {
                    pose: Pose {
                        x,
                        y,
                        angle_deg: angle,
                        distance_mm: rng.span(params.ruler_distance_mm),
                        mirror: rng.chance(0.5),
                    },
                    style: RulerStyle::random(rng),
                });
            }
            ObjectKind::Drill if present => {
                let (x, y) = spot(rng);
                let pose = Pose {
                    x,
                    y,
                    angle_deg: rng.range(-45.0, 45.0) + if rng.chance(0.15) { 90.0 } else { 0.0 },
                    distance_mm: rng.span(params.drill_distance_mm),
                    mirror: rng.chance(0.5),
                };
                instances.push(Instance::Drill {
                    pose,
                    style: DrillStyle::random(rng),
                });
                if rng.chance(params.human_hand) {
                    // The giver's hand around the handle (drill frame: handle axis from
                    // (-47, 12) down to (-59, 112)), at the drill's distance.
                    // Palm at the back of the grip: the hand frame's -v is the drill's -u.
                    let turn = if pose.mirror { -90.0 } else { 90.0 };
                    let grip = pose_offset(pose, [-53.0, rng.range(40.0, 80.0)], 0.0, turn);
                    occluders.push(Occluder::Hand {
                        pose: grip,
                        skin: rng.tint([0.86, 0.64, 0.52], 0.15),
                        sleeve: rng.pick_tint(
                            &[
                                [0.2, 0.25, 0.4],
                                [0.7, 0.7, 0.7],
                                [0.15, 0.15, 0.15],
                                [0.5, 0.2, 0.2],
                            ],
                            0.15,
                        ),
                    });
                }
            }
            ObjectKind::Pencil if present => {
                let distance = rng.span(params.pencil_distance_mm);
                if cup_wanted {
                    // Several pencils standing in a cup (Fast Reactive Grasping Fig. 6 c: four types).
                    let (x, _) = spot(rng);
                    let lean = rng.range(-20.0, 20.0);
                    let rim_y = rng.range(0.35, 1.1) * HEIGHT as f32;
                    let cup_pose = Pose {
                        x,
                        y: rim_y,
                        angle_deg: lean,
                        distance_mm: distance,
                        mirror: false,
                    };
                    let n = rng.int(2, 5);
                    let top = rng.range(65.0, 85.0);
                    for _ in 0..n {
                        let style = PencilStyle::random(rng);
                        // Lower end near the cup bottom, the rest sticking out above the rim.
                        let centre = [
                            rng.range(-0.35, 0.35) * top,
                            rng.range(80.0, 95.0) - style.length_mm / 2.0,
                        ];
                        let p = pose_offset(cup_pose, centre, 0.0, 0.0);
                        let tilt = rng.range(-15.0, 15.0);
                        let tip_up = rng.chance(0.7);
                        instances.push(Instance::Pencil {
                            pose: Pose {
                                angle_deg: lean + tilt + if tip_up { -90.0 } else { 90.0 },
                                distance_mm: distance * rng.range(0.95, 1.05),
                                ..p
                            },
                            style,
                        });
                    }
                    occluders.push(cup(rng, cup_pose, top));
                } else {
                    let (x, y) = spot(rng);
                    instances.push(Instance::Pencil {
                        pose: Pose {
                            x,
                            y,
                            angle_deg: rng.range(0.0, 360.0),
                            distance_mm: distance,
                            mirror: false,
                        },
                        style: PencilStyle::random(rng),
                    });
                }
            }
            ObjectKind::None | ObjectKind::Ruler | ObjectKind::Drill | ObjectKind::Pencil => {
                // Distractors of the object-free set: an empty cup or a hand now and then.
                if rng.chance(0.25) {
                    let (x, y) = spot(rng);
                    let pose = Pose {
                        x,
                        y,
                        angle_deg: rng.range(-20.0, 20.0),
                        distance_mm: rng.range(60.0, 250.0),
                        mirror: false,
                    };
                    let top = rng.range(65.0, 85.0);
                    occluders.push(cup(rng, pose, top));
                }
                if rng.chance(0.2) {
                    let (x, y) = spot(rng);
                    occluders.push(Occluder::Hand {
                        pose: Pose {
                            x,
                            y,
                            angle_deg: rng.range(0.0, 360.0),
                            distance_mm: rng.range(100.0, 400.0),
                            mirror: false,
                        },
                        skin: rng.tint([0.86, 0.64, 0.52], 0.15),
                        sleeve: rng.tint([0.3, 0.3, 0.4], 0.3),
                    });
                }
            }
        }
        if rng.chance(params.other_finger) {
            // The opposing finger enters from an edge, 25-90 mm away.
            let edge = rng.below(4);
            let t = rng.range(0.15, 0.85);
            let (w, h) = (WIDTH as f32, HEIGHT as f32);
            let (x, y, a) = match edge {
                0 => (t * w, -8.0, 90.0),
                1 => (w + 8.0, t * h, 180.0),
                2 => (t * w, h + 8.0, 270.0),
                _ => (-8.0, t * h, 0.0),
            };
            let distance = rng.range(25.0, 90.0);
            occluders.push(Occluder::Finger {
                pose: Pose {
                    x,
                    y,
                    angle_deg: a + rng.range(-35.0, 35.0),
                    distance_mm: distance,
                    mirror: false,
                },
                length_mm: rng.range(15.0, 45.0),
                width_mm: rng.range(16.0, 22.0),
                colour: rng.tint(SILICONE, 0.15),
                window: rng.chance(0.5),
            });
        }
        if rng.chance(params.finger_rim) {
            let a = rng.range(0.0, std::f32::consts::TAU);
            let r = rng.range(60.0, 140.0);
            let reach = rng.range(3.0, 16.0);
            let (cx, cy) = (WIDTH as f32 / 2.0, HEIGHT as f32 / 2.0);
            // Put the disc centre so that its rim reaches `reach` px into the image.
            let d = (cx * a.cos()).abs() + (cy * a.sin()).abs() + r - reach;
            occluders.push(Occluder::FingerRim {
                centre: [cx + d * a.cos(), cy + d * a.sin()],
                radius_px: r,
                colour: {
                    let k = rng.range(0.4, 1.1);
                    rng.tint(SILICONE.map(|c| c * k), 0.12)
                },
            });
        }
        occluders.sort_by(|a, b| b.distance_mm().total_cmp(&a.distance_mm()));
        let max = params.max_motion_px;
        let camera = Camera {
            focus_mm: rng.span(params.focus_mm),
            defocus: rng.span(params.defocus),
            object_motion: motion(rng, params.object_motion, max, object_dir),
            camera_motion: motion(rng, params.camera_motion, max * 0.5, None),
            exposure: rng.span(params.exposure),
            white_balance: [1.0 + 0.08 * rng.normal(), 1.0, 1.0 + 0.1 * rng.normal()],
            saturation: rng.range(0.7, 1.15),
            gamma: rng.range(0.85, 1.2),
            vignette: rng.range(0.05, 0.4),
            read_noise: rng.range(1.0, 6.0),
            shot_noise: rng.range(0.1, 0.6),
            row_noise: rng.range(0.0, 2.5),
            chroma_subsampling: rng.chance(0.85),
            jpeg_quality: if rng.chance(params.jpeg) {
                Some(rng.int(params.jpeg_quality[0] as i32, params.jpeg_quality[1] as i32) as u8)
            } else {
                None
            },
            tear: if rng.chance(params.tear) {
                let row = rng.int(8, HEIGHT as i32 - 4) as u32;
                Some(match rng.below(4) {
                    0 => Tear::Shift {
                        row,
                        dx: rng.int(4, 60),
                    },
                    1 => Tear::Missing { row },
                    2 => Tear::Repeat { row },
                    _ => Tear::Band {
                        row,
                        rows: rng.int(2, 12) as u32,
                        dx: rng.int(-30, 30),
                    },
                })
            } else {
                None
            },
            noise_seed: rng.u64(),
        };
        Scene {
            object,
            background,
            instances,
            occluders,
            camera,
        }
    }
}

/// A pose at frame point `p` of `base`, at `distance_mm` (0: the same) and rotated by `angle`.
fn pose_offset(base: Pose, p: [f32; 2], distance_mm: f32, angle: f32) -> Pose {
    let q = base.to_image(p);
    Pose {
        x: q[0],
        y: q[1],
        angle_deg: base.angle_deg + angle,
        distance_mm: if distance_mm > 0.0 {
            (base.distance_mm - distance_mm).max(base.distance_mm * 0.6)
        } else {
            base.distance_mm
        },
        mirror: false,
    }
}

fn cup(rng: &mut Rng, pose: Pose, top: f32) -> Occluder {
    Occluder::Cup {
        pose,
        height_mm: rng.range(90.0, 110.0),
        top_mm: top,
        bottom_mm: top * rng.range(0.75, 0.95),
        colour: rng.pick_tint(
            &[
                [0.9, 0.9, 0.88],
                [0.2, 0.2, 0.22],
                [0.2, 0.35, 0.7],
                [0.6, 0.6, 0.62],
                [0.75, 0.2, 0.15],
            ],
            0.1,
        ),
        light: rng.range(-0.8, 0.8),
    }
}
