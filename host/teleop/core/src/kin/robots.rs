//! The built-in robots (`docs/teleop/core.md` section 3.2). Each is one [`Entry`] of
//! [`TABLE`] in millimetres and degrees, converted once to metres and radians; adding a robot
//! is adding an entry.
//!
//! - `uhand-index`: the index finger of the Hiwonder uHand UNO as the MediaPipe-to-uHand
//!   paper models it (Table 1 robot lengths PP 30, MP 30, DP 20 mm; ranges MCP 30, PIP 90,
//!   DIP 100 deg; Table 2's standard DH table with link 1 alpha = 90 deg), with the coupling of
//!   its single servo: (q2, q3, q4) = u (30, 90, 100) deg, q1 = 0.
//! - `human-index`: the human index finger of Table 1 (PP 43, MP 26, DP 23 mm; MCP 78, PIP
//!   105, DIP 98 deg) on the same DH structure, without coupling.
//! - `mycobot280`: the Elephant Robotics myCobot 280 Pi, the arm of the quadruped-with-arm
//!   paper ("Human-Robot Interaction Using Dynamic Hand Gesture for Teleoperation of Quadruped
//!   Robots with a Robotic Arm", Sec. 3.2.2-3.2.3): the vendor's modified DH table of the 280 Pi
//!   and the joint limits of the paper's Table 3.
//! - `kuka-lwr4`: the KUKA LWR 4+ of the arm-and-hand paper ("A RGB-D Camera-Based Approach for
//!   Robot Arm-Hand Teleoperated Control", Sec. III): the standard DH table to the flange (no
//!   hand row; shoulder 310.5, elbow 400, wrist 390, flange 78 mm), the hard joint limits
//!   (+-170, +-120 deg alternating) and the maximum joint speeds of the public URDF.
//! - `dlr-hit-finger`: one finger of the DLR/HIT Hand II of the same paper (Table 1's
//!   DoFs: A/A MCP, F/E MCP, F/E PIP; the distal joint coupled 1:1 to the PIP) on the
//!   four-row finger structure of `uhand-index`.

use super::{Convention, Coupling, DhRow, Robot, RobotSpec};

/// One DH row in millimetres and degrees.
#[derive(Debug, Clone, Copy)]
pub struct RowMmDeg {
    pub a_mm: f64,
    pub alpha_deg: f64,
    pub d_mm: f64,
    pub offset_deg: f64,
}

/// A robot of the built-in table, in millimetres and degrees.
#[derive(Debug, Clone, Copy)]
pub struct Entry {
    pub name: &'static str,
    pub convention: Convention,
    pub rows: &'static [RowMmDeg],
    pub limits_deg: &'static [[f64; 2]],
    pub velocity_deg_s: &'static [f64],
    /// `(base, span)` per joint in degrees: `q = base + u span`.
    pub coupling_deg: Option<&'static [[f64; 2]]>,
}

const fn row(a_mm: f64, alpha_deg: f64) -> RowMmDeg {
    RowMmDeg {
        a_mm,
        alpha_deg,
        d_mm: 0.0,
        offset_deg: 0.0,
    }
}

/// *Assumption*: the paper gives no abduction range; +-20 deg is about an adult's active index
/// MCP abduction and adduction. The uHand has no abduction actuator: its coupling keeps q1 = 0.
const ABDUCTION_DEG: [f64; 2] = [-20.0, 20.0];

/// *Assumption*: the uHand's servo slews 60 deg in 0.12 s (500 deg/s, unloaded); through the
/// coupling a servo sweep of 180 deg moves each joint over its span, so joint j can move at
/// 500 span_j / 180 deg/s. q1, not actuated, gets the MCP value.
const UHAND_SERVO_DEG_S: f64 = 500.0;
const UHAND_SPAN_DEG: [f64; 3] = [30.0, 90.0, 100.0];

/// *Assumption*: the fastest gesture of the synthetic operator crosses a joint's whole range
/// in 0.5 s by a minimum-jerk profile, whose peak speed is 1.875 range / T.
const HUMAN_RANGE_DEG: [f64; 4] = [40.0, 78.0, 105.0, 98.0];
const MIN_JERK_PEAK: f64 = 1.875;
const HUMAN_FASTEST_S: f64 = 0.5;

const fn mdh(alpha_deg: f64, a_mm: f64, d_mm: f64, offset_deg: f64) -> RowMmDeg {
    RowMmDeg {
        a_mm,
        alpha_deg,
        d_mm,
        offset_deg,
    }
}

/// The myCobot 280's joint limits, the quadruped-with-arm paper's Table 3 (+-2.932, +-2.356,
/// +-2.618, +-2.531, +-2.880, +-3.14 rad), which are the vendor's +-168, +-135, +-150, +-145,
/// +-165, +-180 deg.
const MYCOBOT_LIMITS_DEG: [[f64; 2]; 6] = [
    [-168.0, 168.0],
    [-135.0, 135.0],
    [-150.0, 150.0],
    [-145.0, 145.0],
    [-165.0, 165.0],
    [-180.0, 180.0],
];

/// *Assumption*: the myCobot 280's joints move at most 160 deg/s (the vendor states no joint
/// speed; its bus servos reach about 270 deg/s unloaded, and an arm under load is slower).
const MYCOBOT_DEG_S: f64 = 160.0;

const fn dh(a_mm: f64, alpha_deg: f64, d_mm: f64) -> RowMmDeg {
    RowMmDeg {
        a_mm,
        alpha_deg,
        d_mm,
        offset_deg: 0.0,
    }
}

/// The KUKA LWR 4+'s joint limits (the public URDF of the arm; soft limits +-160/+-110 deg lie
/// inside them and are the IK's business, `docs/teleop/lwr.md` section 7).
const LWR_LIMITS_DEG: [[f64; 2]; 7] = [
    [-170.0, 170.0],
    [-120.0, 120.0],
    [-170.0, 170.0],
    [-120.0, 120.0],
    [-170.0, 170.0],
    [-120.0, 120.0],
    [-170.0, 170.0],
];

/// The LWR 4+'s maximum joint speeds (the same URDF).
const LWR_DEG_S: [f64; 7] = [110.0, 110.0, 128.0, 128.0, 204.0, 184.0, 184.0];

/// *Assumption*: the DLR/HIT Hand II's link lengths are not public; proximal 55, middle 25,
/// distal 25 mm fit its fingers, about two thirds the size of the DLR Hand II's (75/40/40 mm).
const DLR_HIT_LINKS_MM: [f64; 3] = [55.0, 25.0, 25.0];
/// The base joint's abduction range (+-15 deg, the public finger description); *assumption*:
/// MCP and PIP flexion 0-90 deg, the DIP following the PIP 1:1.
const DLR_HIT_LIMITS_DEG: [[f64; 2]; 4] = [[-15.0, 15.0], [0.0, 90.0], [0.0, 90.0], [0.0, 90.0]];
/// *Assumption*: 360 deg/s per joint, the DLR Hand II data sheet's joint speed (its successor
/// uses the same motor and gear family).
const DLR_HIT_DEG_S: f64 = 360.0;

const fn uhand_speed(span: f64) -> f64 {
    UHAND_SERVO_DEG_S * span / 180.0
}

const fn human_speed(range: f64) -> f64 {
    MIN_JERK_PEAK * range / HUMAN_FASTEST_S
}

/// The built-in robots.
pub const TABLE: &[Entry] = &[
    Entry {
        name: "uhand-index",
        convention: Convention::Standard,
        rows: &[
            row(0.0, 90.0),
            row(30.0, 0.0),
            row(30.0, 0.0),
            row(20.0, 0.0),
        ],
        limits_deg: &[ABDUCTION_DEG, [0.0, 30.0], [0.0, 90.0], [0.0, 100.0]],
        velocity_deg_s: &[
            uhand_speed(UHAND_SPAN_DEG[0]),
            uhand_speed(UHAND_SPAN_DEG[0]),
            uhand_speed(UHAND_SPAN_DEG[1]),
            uhand_speed(UHAND_SPAN_DEG[2]),
        ],
        coupling_deg: Some(&[
            [0.0, 0.0],
            [0.0, UHAND_SPAN_DEG[0]],
            [0.0, UHAND_SPAN_DEG[1]],
            [0.0, UHAND_SPAN_DEG[2]],
        ]),
    },
    Entry {
        name: "human-index",
        convention: Convention::Standard,
        rows: &[
            row(0.0, 90.0),
            row(43.0, 0.0),
            row(26.0, 0.0),
            row(23.0, 0.0),
        ],
        limits_deg: &[ABDUCTION_DEG, [0.0, 78.0], [0.0, 105.0], [0.0, 98.0]],
        velocity_deg_s: &[
            human_speed(HUMAN_RANGE_DEG[0]),
            human_speed(HUMAN_RANGE_DEG[1]),
            human_speed(HUMAN_RANGE_DEG[2]),
            human_speed(HUMAN_RANGE_DEG[3]),
        ],
        coupling_deg: None,
    },
    Entry {
        name: "mycobot280",
        convention: Convention::Modified,
        // (alpha_{i-1}, a_{i-1}, d_i, offset_i) in deg and mm.
        rows: &[
            mdh(0.0, 0.0, 131.22, 0.0),
            mdh(90.0, 0.0, 0.0, -90.0),
            mdh(0.0, -110.4, 0.0, 0.0),
            mdh(0.0, -96.0, 63.4, -90.0),
            mdh(90.0, 0.0, 75.05, 90.0),
            mdh(-90.0, 0.0, 45.6, 0.0),
        ],
        limits_deg: &MYCOBOT_LIMITS_DEG,
        velocity_deg_s: &[MYCOBOT_DEG_S; 6],
        coupling_deg: None,
    },
    Entry {
        name: "kuka-lwr4",
        convention: Convention::Standard,
        // (a, alpha, d) in mm and deg, no offsets: shoulder, elbow, wrist, flange.
        rows: &[
            dh(0.0, 90.0, 310.5),
            dh(0.0, -90.0, 0.0),
            dh(0.0, -90.0, 400.0),
            dh(0.0, 90.0, 0.0),
            dh(0.0, 90.0, 390.0),
            dh(0.0, -90.0, 0.0),
            dh(0.0, 0.0, 78.0),
        ],
        limits_deg: &LWR_LIMITS_DEG,
        velocity_deg_s: &LWR_DEG_S,
        coupling_deg: None,
    },
    Entry {
        name: "dlr-hit-finger",
        convention: Convention::Standard,
        rows: &[
            row(0.0, 90.0),
            row(DLR_HIT_LINKS_MM[0], 0.0),
            row(DLR_HIT_LINKS_MM[1], 0.0),
            row(DLR_HIT_LINKS_MM[2], 0.0),
        ],
        limits_deg: &DLR_HIT_LIMITS_DEG,
        velocity_deg_s: &[DLR_HIT_DEG_S; 4],
        // The closing curl `--coupled` drives: no abduction, MCP and PIP together, the DIP
        // equal to the PIP (the hand's 1:1 steel coupling).
        coupling_deg: Some(&[[0.0, 0.0], [0.0, 90.0], [0.0, 90.0], [0.0, 90.0]]),
    },
];

impl Entry {
    /// The entry in metres and radians, not yet validated.
    pub fn spec(&self) -> RobotSpec {
        let rad = f64::to_radians;
        RobotSpec {
            name: self.name.into(),
            convention: self.convention,
            rows: self
                .rows
                .iter()
                .map(|r| DhRow {
                    a: r.a_mm / 1e3,
                    alpha: rad(r.alpha_deg),
                    d: r.d_mm / 1e3,
                    offset: rad(r.offset_deg),
                })
                .collect(),
            limits: self
                .limits_deg
                .iter()
                .map(|&[lo, hi]| [rad(lo), rad(hi)])
                .collect(),
            velocity_limits: self.velocity_deg_s.iter().map(|&v| rad(v)).collect(),
            coupling: self.coupling_deg.map(|c| Coupling {
                base: c.iter().map(|&[b, _]| rad(b)).collect(),
                span: c.iter().map(|&[_, s]| rad(s)).collect(),
            }),
        }
    }
}

/// Every built-in robot, validated, in table order.
pub fn builtin() -> Vec<Robot> {
    TABLE
        .iter()
        .map(|e| {
            // The table is checked by the test `every_builtin_entry_validates`; a bad entry is
            // a programming error.
            Robot::new(e.spec()).unwrap_or_else(|err| panic!("built-in robot {}: {err}", e.name))
        })
        .collect()
}
