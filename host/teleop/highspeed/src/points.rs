//! The values every stage of the high-speed pipeline passes on: the six image points (five
//! fingertips and the palm centre, in pixels of the 400x300 frame) and the grasp label
//! (high-speed hand paper, Sec. 3 and 4.2; `docs/teleop/highspeed.md` section 1).

use serde::{Deserialize, Serialize};

/// The frame the points live in: 400 x 300 pixels, x to the right, y down.
pub const FRAME_WIDTH: u32 = 400;
/// See [`FRAME_WIDTH`].
pub const FRAME_HEIGHT: u32 = 300;

/// The six points in their fixed order: the five fingertips, then the palm centre.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Site {
    Thumb,
    Index,
    Middle,
    Ring,
    Pinky,
    Palm,
}

impl Site {
    /// The six sites in order.
    pub const ALL: [Site; 6] = [
        Site::Thumb,
        Site::Index,
        Site::Middle,
        Site::Ring,
        Site::Pinky,
        Site::Palm,
    ];
    /// The five fingertips in order.
    pub const TIPS: [Site; 5] = [
        Site::Thumb,
        Site::Index,
        Site::Middle,
        Site::Ring,
        Site::Pinky,
    ];

    /// Position in [`Site::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Site::Thumb => "thumb",
            Site::Index => "index",
            Site::Middle => "middle",
            Site::Ring => "ring",
            Site::Pinky => "pinky",
            Site::Palm => "palm",
        }
    }
}

/// A point in pixels of the 400x300 frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Px {
    pub x: f32,
    pub y: f32,
}

impl Px {
    pub fn new(x: f32, y: f32) -> Self {
        Px { x, y }
    }

    /// Euclidean distance in pixels.
    pub fn dist(self, other: Px) -> f32 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    /// Both coordinates finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// The six points of one frame, in [`Site::ALL`] order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HandPoints(pub [Px; 6]);

impl HandPoints {
    /// The point of `site`.
    pub fn get(&self, site: Site) -> Px {
        self.0[site.index()]
    }

    /// Every coordinate finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|p| p.is_finite())
    }
}

/// The classifier's three labels, with the paper's numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspLabel {
    NonGrasp = 0,
    Power = 1,
    Precision = 2,
}

impl GraspLabel {
    /// The three labels in number order.
    pub const ALL: [GraspLabel; 3] = [
        GraspLabel::NonGrasp,
        GraspLabel::Power,
        GraspLabel::Precision,
    ];

    /// The paper's number (0, 1, 2).
    pub fn number(self) -> u8 {
        self as u8
    }

    /// From the paper's number; `None` for anything else.
    pub fn from_number(n: u8) -> Option<Self> {
        GraspLabel::ALL.get(usize::from(n)).copied()
    }

    /// Lower-case name (`non_grasp`, `power`, `precision`).
    pub fn name(self) -> &'static str {
        match self {
            GraspLabel::NonGrasp => "non_grasp",
            GraspLabel::Power => "power",
            GraspLabel::Precision => "precision",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_and_sites_keep_the_paper_order() {
        for label in GraspLabel::ALL {
            assert_eq!(GraspLabel::from_number(label.number()), Some(label));
        }
        assert_eq!(GraspLabel::from_number(3), None);
        assert_eq!(GraspLabel::Power.number(), 1);
        for (i, site) in Site::ALL.iter().enumerate() {
            assert_eq!(site.index(), i);
        }
        assert_eq!(Site::TIPS.len(), 5);
    }

    #[test]
    fn hand_points_report_non_finite_coordinates() {
        let mut points = HandPoints::default();
        assert!(points.is_finite());
        points.0[Site::Palm.index()].y = f32::NAN;
        assert!(!points.is_finite());
        assert_eq!(Px::new(0.0, 0.0).dist(Px::new(3.0, 4.0)), 5.0);
    }
}
