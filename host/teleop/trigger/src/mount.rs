//! Fingertip cameras mounted on a teleoperated hand (`docs/teleop/trigger.md` section 2): the
//! in-hand system's cameras (Fast Reactive Grasping, Sec. III-A: one OV2640 per fingertip,
//! looking out of the open hand) ride on the robot hand of a teleoperation pipeline, so what they
//! see follows what the operator does.
//!
//! A [`Mount`] holds N cameras (five on the DLR/HIT hand and the uHand, three on the high-speed
//! hand, two on a gripper's jaws), each in one of the process data's five finger slots, with its
//! pose on the hand (`Isometry3`, metres, hand frame; the camera looks along its +z, image x
//! along its +x, image y along its +y). Unused slots are absent: no image, and the trigger's
//! finger set ([`Mount::fingers`]) never counts them.
//!
//! [`MountWorld`] is the in-hand system's [`World`]: the pipeline's loop sets the hand's and the
//! object's poses ([`MountWorld::set_poses`]) before the in-hand system ticks; an exposure then
//! renders, per camera, the dataset generator's scene of the object (the scenario worlds' scene
//! building, `inhand_scenario::scenes`) placed by a pinhole model: the object's depth in the
//! camera frame sets the scale (`FOCAL_PX / depth` px per mm), its bearing the image position;
//! an object behind the camera, nearer than [`MountConfig::min_depth_mm`] or whose centre
//! projects outside the image is not in the picture (the background, rim and noise remain).
//! Assumptions (section 2): the object's orientation relative to the camera is not drawn (the
//! scene keeps the pose the generator drew), and the poses hold over one pipeline step.
//!
//! The motors of the in-hand system are not the actuator here (the teleoperated hand closes):
//! the world has no obstacles for them and never ends the run, so they move in free air.

use nalgebra::{Isometry3, Point3};
use serde::Serialize;
use thiserror::Error;

use inhand_render::geometry::{FOCAL_PX, Pose, Rgb};
use inhand_render::objects::{ObjectKind, Occluder};
use inhand_render::scene::{HEIGHT, Instance, Params, Scene, WIDTH};
use inhand_rng::Rng;
use inhand_scenario::scenes::{self, CX, CY};
use inhand_scenario::system::{HandState, World};
use inhand_system::camera::ImageFault;
use inhand_system::ethercat::pdo::FINGERS;

/// One camera on the hand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraMount {
    /// The process data's finger slot (0 thumb .. 4 little).
    pub slot: usize,
    /// The camera in the hand frame, metres.
    pub pose: Isometry3<f64>,
}

/// The cameras on one hand and what they look at.
#[derive(Clone, Debug, PartialEq)]
pub struct MountConfig {
    pub cameras: Vec<CameraMount>,
    /// The object the cameras see.
    pub object: ObjectKind,
    /// Probability that the scene draws a person's hand around the object (the giver's hand of
    /// the handover).
    pub human_hand: f32,
    /// Nearer than this the object is not in focus range of the model: not in the picture, mm.
    pub min_depth_mm: f64,
}

/// A mount that cannot work.
#[derive(Debug, Error, PartialEq)]
pub enum MountError {
    #[error("mount: {count} cameras; a hand carries 1 to {FINGERS}")]
    Count { count: usize },
    #[error("mount camera {index}: slot {slot} is not a finger slot (0..{FINGERS})")]
    Slot { index: usize, slot: usize },
    #[error("mount camera {index}: slot {slot} is taken by another camera")]
    Taken { index: usize, slot: usize },
    #[error("mount min_depth_mm = {value}: must be positive and finite")]
    MinDepth { value: f64 },
    #[error("mount human_hand = {value}: must be a probability in 0..=1")]
    HumanHand { value: f32 },
}

/// A checked [`MountConfig`].
#[derive(Clone, Debug, PartialEq)]
pub struct Mount {
    config: MountConfig,
    /// The camera of each slot.
    slots: [Option<Isometry3<f64>>; FINGERS],
}

impl MountConfig {
    /// Five cameras on the DLR/HIT Hand II's fingertips, the hand open, looking along the
    /// hand frame's +z (the approach axis of the LWR's flange). Tips 0.12 m out from the flange,
    /// spread over the hand's width as the handover experiment's cameras (assumption, section 2).
    pub fn dlr_hit(object: ObjectKind) -> Self {
        const OFFSETS_MM: [[f64; 2]; FINGERS] = [
            [-45.0, 25.0],
            [-20.0, -10.0],
            [0.0, -15.0],
            [20.0, -10.0],
            [38.0, 0.0],
        ];
        Self {
            cameras: OFFSETS_MM
                .iter()
                .enumerate()
                .map(|(slot, [x, y])| CameraMount {
                    slot,
                    pose: Isometry3::translation(x / 1e3, y / 1e3, 0.12),
                })
                .collect(),
            object,
            human_hand: if object == ObjectKind::Drill {
                1.0
            } else {
                0.0
            },
            min_depth_mm: 30.0,
        }
    }

    pub fn validate(&self) -> Result<Mount, MountError> {
        let n = self.cameras.len();
        if n == 0 || n > FINGERS {
            return Err(MountError::Count { count: n });
        }
        let mut slots = [None; FINGERS];
        for (index, c) in self.cameras.iter().enumerate() {
            let Some(s) = slots.get_mut(c.slot) else {
                return Err(MountError::Slot {
                    index,
                    slot: c.slot,
                });
            };
            if s.is_some() {
                return Err(MountError::Taken {
                    index,
                    slot: c.slot,
                });
            }
            *s = Some(c.pose);
        }
        if !(self.min_depth_mm.is_finite() && self.min_depth_mm > 0.0) {
            return Err(MountError::MinDepth {
                value: self.min_depth_mm,
            });
        }
        if !(0.0..=1.0).contains(&self.human_hand) {
            return Err(MountError::HumanHand {
                value: self.human_hand,
            });
        }
        Ok(Mount {
            config: self.clone(),
            slots,
        })
    }
}

/// Where the object is in one camera's picture.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum View {
    /// Image position (px) and depth (mm).
    InPicture {
        x: f64,
        y: f64,
        depth_mm: f64,
    },
    OutOfView,
}

impl Mount {
    pub fn config(&self) -> &MountConfig {
        &self.config
    }

    /// The slots that carry a camera: the trigger's finger set.
    pub fn fingers(&self) -> [bool; FINGERS] {
        self.slots.map(|s| s.is_some())
    }

    /// Where the object at `object` (world frame, metres) appears in slot `slot`'s camera with
    /// the hand at `hand`; `None` for an empty slot.
    pub fn view(&self, slot: usize, hand: &Isometry3<f64>, object: &Point3<f64>) -> Option<View> {
        let cam = (*self.slots.get(slot)?)?;
        let p = (hand * cam).inverse_transform_point(object) * 1e3;
        if p.z < self.config.min_depth_mm {
            return Some(View::OutOfView);
        }
        let f = FOCAL_PX as f64;
        let x = CX as f64 + f * p.x / p.z;
        let y = CY as f64 + f * p.y / p.z;
        if !((0.0..WIDTH as f64).contains(&x) && (0.0..HEIGHT as f64).contains(&y)) {
            return Some(View::OutOfView);
        }
        Some(View::InPicture {
            x,
            y,
            depth_mm: p.z,
        })
    }
}

/// The cameras' world: the mount, one scene per camera and the current poses.
pub struct MountWorld {
    mount: Mount,
    /// Scene and the object group's anchor per slot (the object drawn), and the same scene
    /// without the object.
    scenes: [Option<(Scene, Pose, Scene)>; FINGERS],
    hand: Isometry3<f64>,
    object: Isometry3<f64>,
}

impl MountWorld {
    /// One random scene of the mount's object per camera, the same object style in every
    /// camera, from `rng`; `paint` colours the object.
    pub fn new(mount: Mount, rng: &mut Rng, paint: Option<Rgb>) -> Self {
        let params = Params {
            human_hand: mount.config.human_hand,
            object_absent: 0.0,
            ..Default::default()
        };
        let mut first: Option<Instance> = None;
        let scenes = std::array::from_fn(|slot| {
            mount.slots[slot]?;
            let mut s = Scene::random(mount.config.object, &params, rng);
            s.occluders.retain(|o| !matches!(o, Occluder::Cup { .. }));
            s.camera.object_motion = [0.0, 0.0];
            s.camera.camera_motion = [0.0, 0.0];
            // The same object in every camera: the first camera's style.
            match &first {
                None => first = s.instances.first().cloned(),
                Some(f) => {
                    for i in &mut s.instances {
                        restyle(i, f);
                    }
                }
            }
            if let Some(c) = paint {
                scenes::paint(&mut s, c);
            }
            let anchor = s.instances.first().map(Instance::pose)?;
            let mut empty = s.clone();
            empty.instances.clear();
            empty
                .occluders
                .retain(|o| !matches!(o, Occluder::Hand { .. } | Occluder::Cup { .. }));
            Some((s, anchor, empty))
        });
        Self {
            mount,
            scenes,
            hand: Isometry3::identity(),
            object: Isometry3::identity(),
        }
    }

    pub fn mount(&self) -> &Mount {
        &self.mount
    }

    /// The hand's and the object's poses (world frame, metres) for the next exposures.
    pub fn set_poses(&mut self, hand: Isometry3<f64>, object: Isometry3<f64>) {
        self.hand = hand;
        self.object = object;
    }

    /// Where the object is in each slot's picture now (`None`: no camera).
    pub fn views(&self) -> [Option<View>; FINGERS] {
        let o = Point3::from(self.object.translation.vector);
        std::array::from_fn(|slot| self.mount.view(slot, &self.hand, &o))
    }
}

/// Give instance `i` the style of `like` when both are the same kind of object.
fn restyle(i: &mut Instance, like: &Instance) {
    match (i, like) {
        (Instance::Drill { style, .. }, Instance::Drill { style: s, .. }) => *style = s.clone(),
        (Instance::Ruler { style, .. }, Instance::Ruler { style: s, .. }) => *style = s.clone(),
        (Instance::Pencil { style, .. }, Instance::Pencil { style: s, .. }) => *style = s.clone(),
        _ => {}
    }
}

impl World for MountWorld {
    fn capture(
        &mut self,
        seq: u32,
        _mid_us: f64,
        _exposure_us: f64,
        faults: &[ImageFault; FINGERS],
    ) -> [Option<quant::Tensor3<u8>>; FINGERS] {
        let views = self.views();
        std::array::from_fn(|slot| {
            let (scene, anchor, empty) = self.scenes[slot].as_ref()?;
            let tear = match faults[slot] {
                ImageFault::Dropped => return None,
                ImageFault::Torn(t) => Some(scenes::tear(t)),
                ImageFault::None => None,
            };
            let mut s = match views[slot]? {
                View::InPicture { x, y, depth_mm } => {
                    let mut s = scene.clone();
                    scenes::place(&mut s, *anchor, x as f32, y as f32, depth_mm as f32);
                    s
                }
                View::OutOfView => empty.clone(),
            };
            s.camera.tear = tear;
            s.camera.noise_seed = inhand_rng::mix(s.camera.noise_seed, seq as u64);
            Some(scenes::picture(&s))
        })
    }

    fn obstacles(&self) -> [Option<f64>; 3] {
        [None; 3]
    }

    fn step(&mut self, _now_us: f64, _hand: &HandState, _halt_us: Option<f64>) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn mount() -> Mount {
        MountConfig::dlr_hit(ObjectKind::Drill).validate().unwrap()
    }

    #[test]
    fn the_bearing_sets_the_position_and_the_depth_the_scale() {
        let m = mount();
        let hand = Isometry3::identity();
        // 0.3 m ahead of the middle finger's camera: the image centre.
        let o = Point3::new(0.0, -0.015, 0.42);
        assert_eq!(
            m.view(2, &hand, &o),
            Some(View::InPicture {
                x: CX as f64,
                y: CY as f64,
                depth_mm: 300.0
            })
        );
        // The thumb sits 45 mm to the left: the object appears right of the centre.
        let Some(View::InPicture { x, .. }) = m.view(0, &hand, &o) else {
            panic!()
        };
        assert!((x - (CX as f64 + 76.0 * 45.0 / 300.0)).abs() < 1e-9);
        // Behind the hand, or far off to the side: out of view.
        assert_eq!(
            m.view(2, &hand, &Point3::new(0.0, 0.0, -0.2)),
            Some(View::OutOfView)
        );
        assert_eq!(
            m.view(2, &hand, &Point3::new(1.0, 0.0, 0.3)),
            Some(View::OutOfView)
        );
        // The hand turned about its y axis by 90 degrees looks along world x.
        let turned = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
        );
        let Some(View::InPicture { depth_mm, .. }) =
            m.view(2, &turned, &Point3::new(0.42, -0.015, 0.0))
        else {
            panic!()
        };
        assert!((depth_mm - 300.0).abs() < 1e-6);
    }

    #[test]
    fn unused_slots_are_absent_and_bad_mounts_refused() {
        let mut c = MountConfig::dlr_hit(ObjectKind::Drill);
        c.cameras.truncate(2);
        let m = c.validate().unwrap();
        assert_eq!(m.fingers(), [true, true, false, false, false]);
        let mut w = MountWorld::new(m.clone(), &mut Rng::new(3), None);
        w.set_poses(Isometry3::identity(), Isometry3::translation(0.0, 0.0, 0.4));
        let imgs = w.capture(0, 0.0, 1e3, &[ImageFault::None; FINGERS]);
        assert!(imgs[0].is_some() && imgs[1].is_some());
        assert!(imgs[2..].iter().all(Option::is_none));
        assert_eq!(m.view(3, &Isometry3::identity(), &Point3::origin()), None);
        c.cameras[1].slot = 0;
        assert_eq!(
            c.validate().unwrap_err(),
            MountError::Taken { index: 1, slot: 0 }
        );
        c.cameras[1].slot = 5;
        assert_eq!(
            c.validate().unwrap_err(),
            MountError::Slot { index: 1, slot: 5 }
        );
        c.cameras.clear();
        assert_eq!(c.validate().unwrap_err(), MountError::Count { count: 0 });
    }

    #[test]
    fn the_object_in_view_changes_the_picture_and_out_of_view_it_is_gone() {
        let m = mount();
        let mut w = MountWorld::new(m, &mut Rng::new(5), Some([0.85, 0.1, 0.1]));
        let none = [ImageFault::None; FINGERS];
        w.set_poses(
            Isometry3::identity(),
            Isometry3::translation(0.0, -0.015, 0.35),
        );
        let near = w.capture(1, 0.0, 1e3, &none);
        w.set_poses(
            Isometry3::identity(),
            Isometry3::translation(0.0, 0.0, -1.0),
        );
        let gone = w.capture(1, 0.0, 1e3, &none);
        w.set_poses(
            Isometry3::identity(),
            Isometry3::translation(0.0, 0.0, -2.0),
        );
        let gone2 = w.capture(1, 0.0, 1e3, &none);
        // Out of view the picture does not depend on where the object is.
        assert_eq!(gone, gone2);
        let red = |t: &quant::Tensor3<u8>| {
            let p = t.shape().plane();
            (0..p)
                .filter(|&i| t.data()[i] > 150 && t.data()[p + i] < 80 && t.data()[2 * p + i] < 80)
                .count()
        };
        let (n, g) = (
            red(near[2].as_ref().unwrap()),
            red(gone[2].as_ref().unwrap()),
        );
        assert!(n > 200 && n > 10 * g.max(1), "near {n}, gone {g}");
    }
}
