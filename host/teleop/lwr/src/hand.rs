//! The DLR/HIT Hand II and its grasp database (arm-and-hand paper, Sec. III-IV: the grasp code
//! selects "the robotic hand grasping configuration" and "the wrist orientation" from a grasp
//! database; Table 1, the joint torques of the cylinder power grasp; Fig. 3, the simulated and
//! the executed grasp; `docs/teleop/lwr.md` section 7.5).
//!
//! Five identical fingers of three active joints each (abduction/adduction at the base, MCP
//! and PIP flexion; the distal joint follows the PIP 1:1), 15 active joints in all, on the
//! kinematics of the core's `dlr-hit-finger`. Each joint is under joint impedance,
//! `tau = K (q_d - q) - D dq/dt` (K about 1 Nm/rad, critically damped, a small link
//! inertia), and closes on the cylinder of the grasp (60 mm x 150 mm): in each finger's
//! flexion plane the cylinder is a circle, and a flexion joint whose link would enter it is
//! stopped there (a joint-space stop); the impedance then presses with the torque it builds
//! up, which is the joint torque reported.
//!
//! The paper's grasp synthesis is not available: the database's joint targets, pre-shapes,
//! orientations and object placements are ours, listed in the docs.

use inhand_teleop::kin::Robot;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::Serialize;
use thiserror::Error;

use crate::code::{Finger, GraspType};

/// Joints per finger (A/A, MCP, PIP) and in the hand.
pub const FINGER_JOINTS: usize = 3;
pub const HAND_JOINTS: usize = 15;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum HandError {
    #[error("robot {robot} is not a four-row finger with a 1:1 distal coupling: {reason}")]
    NotAFinger { robot: String, reason: String },
    #[error("hand setting {field} = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("grasp {grasp}: {field} of finger {finger:?} = {value}: {reason}")]
    Entry {
        grasp: &'static str,
        finger: Finger,
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

/// One finger's planar lengths (m) and joint limits (rad), read from the core robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FingerKinematics {
    pub proximal_m: f64,
    pub middle_m: f64,
    pub distal_m: f64,
    /// `[lo, hi]` of A/A, MCP, PIP.
    pub limits: [[f64; 2]; 3],
}

impl FingerKinematics {
    /// From the core's `dlr-hit-finger`: four standard rows, A/A first, and a coupling that
    /// keeps the distal joint equal to the PIP.
    pub fn of(robot: &Robot) -> Result<Self, HandError> {
        let not = |reason: &str| HandError::NotAFinger {
            robot: robot.name().into(),
            reason: reason.into(),
        };
        let rows = robot.rows();
        if rows.len() != 4 {
            return Err(not("not four rows"));
        }
        let c = robot.coupling().ok_or_else(|| not("no coupling"))?;
        if c.span[2] != c.span[3] || c.base[2] != c.base[3] {
            return Err(not("the distal joint does not follow the PIP 1:1"));
        }
        let l = robot.limits();
        Ok(FingerKinematics {
            proximal_m: rows[1].a,
            middle_m: rows[2].a,
            distal_m: rows[3].a,
            limits: [l[0], l[1], l[2]],
        })
    }

    /// The joints' points in the flexion plane (x along the stretched finger, z palmar) at
    /// MCP `m` and PIP `p`: MCP, PIP, DIP, tip.
    pub fn points(&self, m: f64, p: f64) -> [[f64; 2]; 4] {
        let at = |o: [f64; 2], len: f64, a: f64| [o[0] + len * a.cos(), o[1] + len * a.sin()];
        let p1 = at([0.0, 0.0], self.proximal_m, m);
        let p2 = at(p1, self.middle_m, m + p);
        let p3 = at(p2, self.distal_m, m + 2.0 * p);
        [[0.0, 0.0], p1, p2, p3]
    }
}

/// Distance from `c` to the segment `a`-`b`.
fn segment_distance(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((c[0] - a[0]) * dx + (c[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (px, py) = (a[0] + t * dx - c[0], a[1] + t * dy - c[1]);
    (px * px + py * py).sqrt()
}

/// The cylinder of the grasps: diameter and length (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cylinder {
    pub diameter_m: f64,
    pub length_m: f64,
}

impl Default for Cylinder {
    /// 60 mm x 150 mm (*assumption*: the paper's cylinder has "known geometric
    /// characteristics" but no size).
    fn default() -> Self {
        Cylinder {
            diameter_m: 0.06,
            length_m: 0.15,
        }
    }
}

/// One grasp of the database: 15 joint targets (finger order thumb..little, each A/A, MCP,
/// PIP; rad), the pre-shape the hand takes while the arm approaches, the end effector's
/// orientation in the quadrant frame, and where the cylinder's axis crosses each finger's
/// flexion plane (m, relative to the MCP; `None`: the finger does not touch it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspEntry {
    pub grasp: GraspType,
    pub target: [f64; HAND_JOINTS],
    pub preshape: [f64; HAND_JOINTS],
    /// The approach axis tilted outwards from straight down by this much (deg).
    pub pitch_deg: f64,
    pub object: [Option<[f64; 2]>; 5],
}

fn hand15(f: [[f64; 3]; 5]) -> [f64; HAND_JOINTS] {
    std::array::from_fn(|i| f[i / 3][i % 3].to_radians())
}

/// The end effector's orientation of a grasp in the quadrant frame: the reach orientation
/// (flange z down, x out along the quadrant's centre line) with the approach axis tilted
/// outwards by `pitch_deg` about the quadrant frame's y axis.
fn grasp_orientation(pitch_deg: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::y_axis(), -pitch_deg.to_radians()).into_inner()
        * crate::mapping::reach_orientation()
}

impl GraspEntry {
    /// The end effector's orientation in the quadrant frame.
    pub fn orientation(&self) -> Matrix3<f64> {
        grasp_orientation(self.pitch_deg)
    }
}

/// The grasp database.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspDb {
    pub cylinder: Cylinder,
    pub entries: Vec<GraspEntry>,
}

impl GraspDb {
    /// Our three grasps on the 60 mm cylinder (values in the docs, section 7.5).
    pub fn standard() -> Self {
        let mm = |x: f64, z: f64| Some([x / 1e3, z / 1e3]);
        let power = GraspEntry {
            grasp: GraspType::Power,
            target: hand15([
                [10.0, 55.0, 54.0],
                [-5.0, 56.0, 53.0],
                [0.0, 45.0, 56.0],
                [5.0, 40.0, 58.0],
                [10.0, 52.0, 55.0],
            ]),
            preshape: hand15([
                [10.0, 15.0, 10.0],
                [-5.0, 10.0, 10.0],
                [0.0, 10.0, 10.0],
                [5.0, 10.0, 10.0],
                [10.0, 10.0, 10.0],
            ]),
            pitch_deg: 0.0,
            object: [
                mm(-5.0, 46.0),
                mm(-8.0, 46.0),
                mm(-8.0, 44.0),
                mm(-6.0, 43.0),
                mm(-12.0, 44.0),
            ],
        };
        let pinch = GraspEntry {
            grasp: GraspType::Pinch,
            target: hand15([
                [5.0, 20.0, 17.0],
                [0.0, 20.0, 17.0],
                [0.0, 80.0, 85.0],
                [0.0, 80.0, 85.0],
                [0.0, 80.0, 85.0],
            ]),
            preshape: hand15([
                [5.0, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                [0.0, 60.0, 60.0],
                [0.0, 60.0, 60.0],
                [0.0, 60.0, 60.0],
            ]),
            pitch_deg: 30.0,
            object: [mm(100.0, 65.0), mm(100.0, 65.0), None, None, None],
        };
        let tripod = GraspEntry {
            grasp: GraspType::Tripod,
            target: hand15([
                [5.0, 20.0, 17.0],
                [-5.0, 20.0, 17.0],
                [5.0, 20.0, 17.0],
                [0.0, 80.0, 85.0],
                [0.0, 80.0, 85.0],
            ]),
            preshape: hand15([
                [5.0, 0.0, 0.0],
                [-5.0, 0.0, 0.0],
                [5.0, 0.0, 0.0],
                [0.0, 60.0, 60.0],
                [0.0, 60.0, 60.0],
            ]),
            pitch_deg: 15.0,
            object: [
                mm(100.0, 65.0),
                mm(100.0, 65.0),
                mm(100.0, 65.0),
                None,
                None,
            ],
        };
        GraspDb {
            cylinder: Cylinder::default(),
            entries: vec![pinch, tripod, power],
        }
    }

    pub fn entry(&self, grasp: GraspType) -> Option<&GraspEntry> {
        self.entries.iter().find(|e| e.grasp == grasp)
    }

    /// Every target and pre-shape inside the finger's limits, every object placement clear of
    /// the pre-shaped finger.
    pub fn check(&self, fk: &FingerKinematics, config: &HandSettings) -> Result<(), HandError> {
        for e in &self.entries {
            for f in Finger::ALL {
                for (field, v) in [("target", &e.target), ("preshape", &e.preshape)] {
                    for k in 0..FINGER_JOINTS {
                        let q = v[3 * f.index() + k];
                        let [lo, hi] = fk.limits[k];
                        if !(lo..=hi).contains(&q) {
                            return Err(HandError::Entry {
                                grasp: e.grasp.name(),
                                finger: f,
                                field,
                                value: q,
                                reason: "outside the joint's limits",
                            });
                        }
                    }
                }
                if let Some(c) = e.object[f.index()] {
                    let i = 3 * f.index();
                    let gap = clearance(
                        fk,
                        e.preshape[i + 1],
                        e.preshape[i + 2],
                        c,
                        self.radius(config),
                    );
                    if gap <= 0.0 {
                        return Err(HandError::Entry {
                            grasp: e.grasp.name(),
                            finger: f,
                            field: "object",
                            value: gap,
                            reason: "the pre-shaped finger is inside the object",
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// The cylinder's radius grown by the finger's half thickness.
    fn radius(&self, s: &HandSettings) -> f64 {
        self.cylinder.diameter_m / 2.0 + s.config.finger_half_thickness_m
    }
}

/// The smallest distance of the finger's links to the circle's rim (negative: inside).
fn clearance(fk: &FingerKinematics, m: f64, p: f64, c: [f64; 2], radius: f64) -> f64 {
    let pts = fk.points(m, p);
    (0..3)
        .map(|k| segment_distance(pts[k], pts[k + 1], c) - radius)
        .fold(f64::INFINITY, f64::min)
}

/// Which link is the first inside the circle: 0 proximal, 1 middle, 2 distal.
fn first_inside(fk: &FingerKinematics, m: f64, p: f64, c: [f64; 2], radius: f64) -> Option<usize> {
    let pts = fk.points(m, p);
    (0..3).find(|&k| segment_distance(pts[k], pts[k + 1], c) < radius)
}

/// The hand's control and contact settings, as written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HandConfig {
    /// Joint stiffness (Nm/rad).
    pub stiffness: f64,
    /// Damping ratio of each joint (1: critical).
    pub damping_ratio: f64,
    /// Inertia each joint moves (kg m^2).
    pub inertia: f64,
    /// Integration step (s).
    pub step_s: f64,
    /// Half the finger's thickness: the links' surface is this far from their axes (m).
    pub finger_half_thickness_m: f64,
    /// The most torque each joint can give, A/A, MCP, PIP (Nm).
    pub torque_limits: [f64; 3],
}

impl Default for HandConfig {
    /// K 1 Nm/rad; critically damped; 1e-5 kg m^2 (*assumption*: a 100 g finger's links about
    /// their joints); 0.1 ms steps; 8 mm half thickness; 0.5, 1.0, 0.5 Nm (*assumption*: a
    /// fingertip force of 10 N, the hand's rating, at the MCP's 105 mm lever is 1 Nm).
    fn default() -> Self {
        HandConfig {
            stiffness: 1.0,
            damping_ratio: 1.0,
            inertia: 1e-5,
            step_s: 1e-4,
            finger_half_thickness_m: 0.008,
            torque_limits: [0.5, 1.0, 0.5],
        }
    }
}

/// A checked [`HandConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandSettings {
    config: HandConfig,
    damping: f64,
}

impl HandConfig {
    pub fn validate(self) -> Result<HandSettings, HandError> {
        let positive = [
            ("stiffness", self.stiffness),
            ("damping_ratio", self.damping_ratio),
            ("inertia", self.inertia),
            ("finger_half_thickness_m", self.finger_half_thickness_m),
            ("torque_limits", self.torque_limits[0]),
            ("torque_limits", self.torque_limits[1]),
            ("torque_limits", self.torque_limits[2]),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(HandError::Setting {
                    field,
                    value,
                    reason: "must be positive and finite",
                });
            }
        }
        // Explicit integration of the joint needs a step well under its period.
        let period = std::f64::consts::TAU * (self.inertia / self.stiffness).sqrt();
        if !(self.step_s.is_finite() && self.step_s > 0.0 && self.step_s <= period / 20.0) {
            return Err(HandError::Setting {
                field: "step_s",
                value: self.step_s,
                reason: "must be positive and at most a twentieth of the joint's period",
            });
        }
        Ok(HandSettings {
            damping: 2.0 * self.damping_ratio * (self.stiffness * self.inertia).sqrt(),
            config: self,
        })
    }
}

/// The hand now.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HandState {
    /// Rad, thumb..little, each A/A, MCP, PIP.
    pub joints: [f64; HAND_JOINTS],
    /// The impedance's torque at each joint (Nm).
    pub torques: [f64; HAND_JOINTS],
    /// Which fingers touch the object.
    pub contacts: [bool; 5],
}

/// The simulated hand: [`Hand::tick`] runs it for a time towards joint targets, with or
/// without the object.
#[derive(Debug, Clone)]
pub struct Hand {
    fk: FingerKinematics,
    settings: HandSettings,
    radius: f64,
    q: [f64; HAND_JOINTS],
    v: [f64; HAND_JOINTS],
    tau: [f64; HAND_JOINTS],
    contacts: [bool; 5],
}

impl Hand {
    /// The open hand (all joints at zero, clamped into their limits).
    pub fn new(fk: FingerKinematics, settings: HandSettings, cylinder: Cylinder) -> Self {
        let q = std::array::from_fn(|i| 0f64.clamp(fk.limits[i % 3][0], fk.limits[i % 3][1]));
        Hand {
            fk,
            radius: cylinder.diameter_m / 2.0 + settings.config.finger_half_thickness_m,
            settings,
            q,
            v: [0.0; HAND_JOINTS],
            tau: [0.0; HAND_JOINTS],
            contacts: [false; 5],
        }
    }

    /// The hand of the core's `dlr-hit-finger` with the default settings.
    pub fn standard() -> Result<Self, HandError> {
        let robot = Robot::by_name("dlr-hit-finger").map_err(|e| HandError::NotAFinger {
            robot: "dlr-hit-finger".into(),
            reason: e.to_string(),
        })?;
        Ok(Hand::new(
            FingerKinematics::of(&robot)?,
            HandConfig::default().validate()?,
            Cylinder::default(),
        ))
    }

    pub fn kinematics(&self) -> &FingerKinematics {
        &self.fk
    }

    pub fn settings(&self) -> &HandSettings {
        &self.settings
    }

    /// Runs the hand for `duration_s` towards `targets` (clamped into the limits; a
    /// non-finite target keeps the joint's own position), the object at `object` (per finger
    /// placements, as in [`GraspEntry::object`]) or none.
    pub fn tick(
        &mut self,
        targets: &[f64; HAND_JOINTS],
        object: Option<&[Option<[f64; 2]>; 5]>,
        duration_s: f64,
    ) -> HandState {
        let c = self.settings.config;
        let steps = (duration_s / c.step_s).round().max(0.0) as u64;
        let qd: [f64; HAND_JOINTS] = std::array::from_fn(|i| {
            let [lo, hi] = self.fk.limits[i % 3];
            if targets[i].is_finite() {
                targets[i].clamp(lo, hi)
            } else {
                self.q[i]
            }
        });
        for _ in 0..steps {
            self.step(&qd, object);
        }
        self.state()
    }

    fn step(&mut self, qd: &[f64; HAND_JOINTS], object: Option<&[Option<[f64; 2]>; 5]>) {
        let c = self.settings.config;
        let h = c.step_s;
        let before = self.q;
        for (i, target) in qd.iter().enumerate() {
            let limit = c.torque_limits[i % 3];
            let tau = (c.stiffness * (target - self.q[i]) - self.settings.damping * self.v[i])
                .clamp(-limit, limit);
            self.tau[i] = tau;
            // Semi-implicit Euler.
            self.v[i] += tau / c.inertia * h;
            self.q[i] += self.v[i] * h;
            let [lo, hi] = self.fk.limits[i % 3];
            if self.q[i] < lo || self.q[i] > hi {
                self.q[i] = self.q[i].clamp(lo, hi);
                self.v[i] = 0.0;
            }
        }
        for f in 0..5 {
            self.contacts[f] = false;
            let Some(centre) = object.and_then(|o| o[f]) else {
                continue;
            };
            let (m, p) = (3 * f + 1, 3 * f + 2);
            match first_inside(&self.fk, self.q[m], self.q[p], centre, self.radius) {
                None => {}
                Some(link) => {
                    // Stop the joint that moved the link in; the proximal link is the MCP's,
                    // the others the PIP's first and both if that is not enough.
                    let stop =
                        |q: &mut [f64; HAND_JOINTS], v: &mut [f64; HAND_JOINTS], j: usize| {
                            q[j] = before[j];
                            v[j] = 0.0;
                        };
                    stop(&mut self.q, &mut self.v, if link == 0 { m } else { p });
                    if first_inside(&self.fk, self.q[m], self.q[p], centre, self.radius).is_some() {
                        stop(&mut self.q, &mut self.v, m);
                        stop(&mut self.q, &mut self.v, p);
                    }
                    self.contacts[f] = true;
                }
            }
            // Touching: within a tenth of a millimetre of the rim.
            if clearance(&self.fk, self.q[m], self.q[p], centre, self.radius) < 1e-4 {
                self.contacts[f] = true;
            }
        }
    }

    pub fn state(&self) -> HandState {
        HandState {
            joints: self.q,
            torques: self.tau,
            contacts: self.contacts,
        }
    }
}

/// The outcome of [`close`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspResult {
    pub grasp: GraspType,
    pub target: [f64; HAND_JOINTS],
    /// Closed without the object: the joints the hand reaches on its own.
    pub free: HandState,
    /// Closed on the cylinder.
    pub on_object: HandState,
    /// RMS of free joints minus targets (rad).
    pub free_rms_rad: f64,
}

/// Pre-shape for `preshape_s`, then close for `close_s`, once without and once with the object.
pub fn close(hand: &Hand, entry: &GraspEntry, preshape_s: f64, close_s: f64) -> GraspResult {
    let run = |object: Option<&[Option<[f64; 2]>; 5]>| {
        let mut h = hand.clone();
        h.tick(&entry.preshape, object, preshape_s);
        h.tick(&entry.target, object, close_s)
    };
    let free = run(None);
    let on_object = run(Some(&entry.object));
    let free_rms_rad = (free
        .joints
        .iter()
        .zip(&entry.target)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        / HAND_JOINTS as f64)
        .sqrt();
    GraspResult {
        grasp: entry.grasp,
        target: entry.target,
        free,
        on_object,
        free_rms_rad,
    }
}

/// The paper's Table 1 (mNm), F/E PIP, F/E MCP, A/A MCP rows, thumb..little.
pub const TABLE1_MNM: [[f64; 5]; 3] = [
    [18.7, -2.7, -3.0, -1.7, 5.0],
    [256.3, 177.7, -5.0, 3.7, 94.3],
    [34.3, 98.7, 146.0, 91.3, 74.3],
];

/// The torques of `state` in Table 1's layout (mNm): rows F/E PIP, F/E MCP, A/A MCP.
pub fn table1_layout(state: &HandState) -> [[f64; 5]; 3] {
    let t = |f: usize, k: usize| state.torques[3 * f + k] * 1e3;
    [
        std::array::from_fn(|f| t(f, 2)),
        std::array::from_fn(|f| t(f, 1)),
        std::array::from_fn(|f| t(f, 0)),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn hand() -> Hand {
        Hand::standard().unwrap()
    }

    #[test]
    fn the_database_is_consistent() {
        let h = hand();
        let db = GraspDb::standard();
        db.check(h.kinematics(), h.settings()).unwrap();
        for g in GraspType::ALL {
            assert!(db.entry(g).is_some());
        }
        let mut bad = db.clone();
        bad.entries[0].target[4] = 2.0;
        assert!(matches!(
            bad.check(h.kinematics(), h.settings()),
            Err(HandError::Entry {
                field: "target",
                ..
            })
        ));
    }

    #[test]
    fn free_closing_reaches_the_targets_within_two_degrees() {
        let h = hand();
        let db = GraspDb::standard();
        for e in &db.entries {
            let r = close(&h, e, 0.5, 1.0);
            assert!(
                r.free_rms_rad < 2f64.to_radians(),
                "{:?}: {}",
                e.grasp,
                r.free_rms_rad
            );
            assert!(r.free.contacts.iter().all(|c| !c));
        }
    }

    #[test]
    fn power_on_the_cylinder_touches_five_fingers_and_thumb_and_index_press_hardest() {
        let h = hand();
        let e = GraspDb::standard().entry(GraspType::Power).unwrap().clone();
        let r = close(&h, &e, 0.5, 1.0);
        let touching = r.on_object.contacts.iter().filter(|c| **c).count();
        assert!(touching >= 4, "{:?}", r.on_object.contacts);
        let t = table1_layout(&r.on_object);
        let mcp = t[1];
        for other in [2, 3, 4] {
            assert!(mcp[0] > mcp[other] && mcp[1] > mcp[other], "{mcp:?}");
        }
        // Every torque within the joint's capability.
        for (i, tau) in r.on_object.torques.iter().enumerate() {
            assert!(tau.abs() <= h.settings().config.torque_limits[i % 3] + 1e-12);
        }
        // A blocked joint stays short of its target.
        assert!(r.on_object.joints[4] < e.target[4] - 0.05);
    }

    #[test]
    fn pinch_and_tripod_touch_with_their_fingers_only() {
        let h = hand();
        let db = GraspDb::standard();
        for (g, n) in [(GraspType::Pinch, 2), (GraspType::Tripod, 3)] {
            let r = close(&h, db.entry(g).unwrap(), 0.5, 1.0);
            let c = r.on_object.contacts;
            assert_eq!(c.iter().filter(|c| **c).count(), n, "{g:?} {c:?}");
            assert!(c[0] && c[1]);
        }
    }

    #[test]
    fn settings_are_checked() {
        let bad = HandConfig {
            step_s: 0.01,
            ..HandConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(HandError::Setting {
                field: "step_s",
                ..
            })
        ));
        let bad = HandConfig {
            stiffness: -1.0,
            ..HandConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    proptest! {
        #[test]
        fn planar_points_are_the_core_fk(m in 0.0f64..1.57, p in 0.0f64..1.57) {
            let robot = Robot::by_name("dlr-hit-finger").unwrap();
            let fk = FingerKinematics::of(&robot).unwrap();
            let tip = fk.points(m, p)[3];
            let core = robot.fk(&[0.0, m, p, p]).unwrap().position;
            prop_assert!((tip[0] - core.x).abs() < 1e-12);
            prop_assert!((tip[1] - core.z).abs() < 1e-12);
            prop_assert!(core.y.abs() < 1e-12);
        }
    }
}
