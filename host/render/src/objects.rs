//! The target objects (Fast Reactive Grasping section III-B: ruler, power drill, pencil), the things that
//! cover them (the green silicone fingers of the hand, a human hand in handovers, the pencil
//! cup) and the lab background (Fig. 6: a typical lab, a white paper sheet on one side).
//!
//! Every style is plain data (serde), so a scene read back from `index.json` draws the same
//! parts. Dimensions are real-world millimetres in the object's frame: u along the object's
//! long axis, v across it (image y direction when the pose angle is 0).

use serde::{Deserialize, Serialize};

use super::geometry::{Item, Paint, Pattern, Pose, Rgb, Shade, Shape};
use inhand_rng::Rng;

/// Which object a dataset is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectKind {
    /// A long, thin ruler (wood, steel, aluminium or plastic) with a mm scale.
    Ruler,
    /// The YCB 035 power drill: body, chuck, handle and battery.
    Drill,
    /// Pencils, often several standing in a cup.
    Pencil,
    /// No object: backgrounds, fingers, hands and empty cups only.
    None,
}

impl ObjectKind {
    pub fn name(self) -> &'static str {
        match self {
            ObjectKind::Ruler => "ruler",
            ObjectKind::Drill => "drill",
            ObjectKind::Pencil => "pencil",
            ObjectKind::None => "none",
        }
    }
}

fn rect(u0: f32, v0: f32, u1: f32, v1: f32) -> Shape {
    Shape::Rect {
        min: [u0, v0],
        max: [u1, v1],
    }
}

fn poly(points: &[[f32; 2]]) -> Shape {
    Shape::Poly {
        points: points.to_vec(),
    }
}

// ---------------------------------------------------------------------------------------------
// Ruler

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RulerMaterial {
    Wood,
    Steel,
    Aluminium,
    Plastic,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RulerStyle {
    pub material: RulerMaterial,
    pub length_mm: f32,
    pub width_mm: f32,
    pub colour: Rgb,
    pub ink: Rgb,
    /// Scale on both long edges (steel rulers) or only on one.
    pub both_edges: bool,
    pub sheen_at: f32,
    pub grain_phase: f32,
}

impl RulerStyle {
    pub fn random(rng: &mut Rng) -> Self {
        let material = rng.pick(&[
            RulerMaterial::Wood,
            RulerMaterial::Wood,
            RulerMaterial::Steel,
            RulerMaterial::Aluminium,
            RulerMaterial::Plastic,
        ]);
        let (colour, ink, width) = match material {
            RulerMaterial::Wood => (
                [0.80, 0.62, 0.38],
                [0.08, 0.06, 0.05],
                rng.range(25.0, 35.0),
            ),
            RulerMaterial::Steel => (
                [0.70, 0.72, 0.74],
                [0.12, 0.12, 0.13],
                rng.range(18.0, 30.0),
            ),
            RulerMaterial::Aluminium => (
                [0.78, 0.79, 0.80],
                [0.10, 0.10, 0.12],
                rng.range(25.0, 35.0),
            ),
            RulerMaterial::Plastic => (
                [0.93, 0.92, 0.86],
                [0.05, 0.05, 0.08],
                rng.range(25.0, 35.0),
            ),
        };
        Self {
            material,
            length_mm: rng.pick(&[200.0, 300.0, 300.0, 500.0]),
            width_mm: width,
            colour: rng.tint(colour, 0.12),
            ink,
            both_edges: material != RulerMaterial::Wood && rng.chance(0.6),
            sheen_at: rng.range(-0.5, 0.5) * width,
            grain_phase: rng.f32(),
        }
    }

    /// Parts; the frame origin is the ruler's centre.
    pub fn items(&self, pose: Pose) -> Vec<Item> {
        let (hl, hw) = (self.length_mm / 2.0, self.width_mm / 2.0);
        let shade = match self.material {
            RulerMaterial::Wood => Shade::Ramp { du: 0.0, dv: 0.004 },
            RulerMaterial::Plastic => Shade::Sheen {
                at: self.sheen_at,
                width: hw * 0.5,
                strength: 0.08,
            },
            _ => Shade::Sheen {
                at: self.sheen_at,
                width: hw * 0.35,
                strength: 0.35,
            },
        };
        let body = Paint::flat(self.colour).with_shade(shade);
        let body = if self.material == RulerMaterial::Wood {
            body.with_pattern(Pattern::Grain {
                period: 1.7,
                phase: self.grain_phase,
                contrast: 0.07,
            })
        } else {
            body
        };
        let part = |shape, paint| Item {
            shape,
            paint,
            pose,
            label: true,
        };
        let mut items = vec![part(rect(-hl, -hw, hl, hw), body)];
        let strip = 11.0f32.min(hw);
        let ticks = |edge: f32, dir: f32| {
            body.with_pattern(Pattern::Ticks {
                edge,
                dir,
                ink: self.ink,
                origin: -hl + 5.0,
                numbers: true,
            })
        };
        items.push(part(
            rect(-hl + 2.0, -hw, hl - 2.0, -hw + strip),
            ticks(-hw, 1.0),
        ));
        if self.both_edges {
            items.push(part(
                rect(-hl + 2.0, hw - strip, hl - 2.0, hw),
                ticks(hw, -1.0),
            ));
        }
        items
    }
}

// ---------------------------------------------------------------------------------------------
// Power drill

/// The YCB 035 power drill, drawn DeWalt-style: yellow housing panels, black body, rubber grip,
/// black battery and a black chuck with a bright metal nose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DrillStyle {
    pub housing: Rgb,
    pub dark: Rgb,
    pub metal: Rgb,
    pub bit: bool,
    pub light: f32,
}

impl DrillStyle {
    pub fn random(rng: &mut Rng) -> Self {
        Self {
            housing: {
                let g = rng.range(0.62, 0.74);
                rng.tint([0.92, g, 0.06], 0.12)
            },
            dark: rng.tint([0.09, 0.09, 0.10], 0.25),
            metal: rng.tint([0.72, 0.72, 0.70], 0.1),
            bit: rng.chance(0.5),
            light: rng.range(-0.8, 0.8),
        }
    }

    /// Parts; the frame origin is the middle of the motor housing, the chuck points to +u and
    /// the handle hangs to +v.
    pub fn items(&self, pose: Pose) -> Vec<Item> {
        let l = self.light;
        let dark = Paint::flat(self.dark).with_shade(Shade::Ramp {
            du: 0.0,
            dv: -0.004 * l,
        });
        let housing = Paint::flat(self.housing).with_shade(Shade::Ramp {
            du: 0.001,
            dv: -0.005 * l,
        });
        let grey = self.dark.map(|c| c * 1.8 + 0.05);
        let mut parts = vec![
            // Motor housing and gearbox (black shell).
            (
                poly(&[
                    [-100.0, -30.0],
                    [-92.0, -42.0],
                    [32.0, -42.0],
                    [46.0, -32.0],
                    [46.0, 14.0],
                    [-98.0, 14.0],
                    [-104.0, -6.0],
                ]),
                dark,
            ),
            // Rear vents.
            (
                rect(-96.0, -34.0, -66.0, -8.0),
                dark.with_pattern(Pattern::Rings {
                    period: 5.0,
                    duty: 0.45,
                    dark: 0.6,
                }),
            ),
            // Yellow side panel.
            (
                poly(&[
                    [-62.0, -34.0],
                    [26.0, -34.0],
                    [38.0, -24.0],
                    [38.0, 6.0],
                    [-20.0, 8.0],
                    [-58.0, 10.0],
                    [-64.0, -4.0],
                ]),
                housing,
            ),
            // Clutch collar with numbered ring.
            (
                rect(46.0, -30.0, 70.0, 10.0),
                Paint::flat(grey)
                    .with_shade(Shade::Cylinder {
                        axis: -10.0,
                        radius: 20.0,
                        light: l,
                    })
                    .with_pattern(Pattern::Rings {
                        period: 3.0,
                        duty: 0.4,
                        dark: 0.5,
                    }),
            ),
            // Keyless chuck, tapering.
            (
                poly(&[
                    [70.0, -27.0],
                    [104.0, -23.0],
                    [114.0, -17.0],
                    [114.0, -3.0],
                    [104.0, 3.0],
                    [70.0, 7.0],
                ]),
                Paint::flat(self.dark)
                    .with_shade(Shade::Cylinder {
                        axis: -10.0,
                        radius: 17.0,
                        light: l,
                    })
                    .with_pattern(Pattern::Rings {
                        period: 2.5,
                        duty: 0.5,
                        dark: 0.4,
                    }),
            ),
            // Chuck nose (metal).
            (
                rect(112.0, -15.0, 122.0, -5.0),
                Paint::flat(self.metal).with_shade(Shade::Cylinder {
                    axis: -10.0,
                    radius: 5.0,
                    light: l,
                }),
            ),
            // Handle: black rubber grip, yellow front.
            (
                poly(&[[-72.0, 12.0], [-22.0, 12.0], [-34.0, 112.0], [-84.0, 112.0]]),
                dark,
            ),
            (
                poly(&[[-40.0, 12.0], [-22.0, 12.0], [-32.0, 96.0], [-48.0, 96.0]]),
                housing,
            ),
            // Trigger.
            (rect(-22.0, 16.0, -10.0, 40.0), Paint::flat(grey)),
            // Battery pack with a yellow band.
            (
                poly(&[
                    [-112.0, 110.0],
                    [-4.0, 110.0],
                    [0.0, 118.0],
                    [0.0, 146.0],
                    [-116.0, 146.0],
                    [-116.0, 116.0],
                ]),
                dark,
            ),
            (rect(-114.0, 136.0, -2.0, 142.0), housing),
        ];
        if self.bit {
            parts.push((
                rect(122.0, -12.0, 172.0, -8.0),
                Paint::flat(self.metal).with_shade(Shade::Sheen {
                    at: -10.0 - l,
                    width: 1.0,
                    strength: 0.6,
                }),
            ));
        }
        parts
            .into_iter()
            .map(|(shape, paint)| Item {
                shape,
                paint,
                pose,
                label: true,
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Pencil

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PencilStyle {
    pub body: Rgb,
    pub length_mm: f32,
    pub diameter_mm: f32,
    /// Colour of the lead (graphite or the body colour for colour pencils).
    pub lead: Rgb,
    pub wood: Rgb,
    /// Eraser with a metal ferrule at the back end.
    pub eraser: bool,
    pub hex: bool,
    pub light: f32,
}

const PENCIL_COLOURS: [Rgb; 9] = [
    [0.95, 0.75, 0.10], // classic yellow
    [0.80, 0.12, 0.10], // red
    [0.12, 0.25, 0.70], // blue
    [0.15, 0.50, 0.20], // green
    [0.10, 0.10, 0.10], // black
    [0.85, 0.65, 0.45], // natural wood
    [0.60, 0.60, 0.62], // silver
    [0.55, 0.20, 0.60], // violet
    [0.95, 0.45, 0.10], // orange
];

impl PencilStyle {
    pub fn random(rng: &mut Rng) -> Self {
        let body = rng.pick_tint(&PENCIL_COLOURS, 0.1);
        let coloured = rng.chance(0.35);
        Self {
            body,
            length_mm: rng.range(110.0, 190.0),
            diameter_mm: rng.range(6.8, 8.0),
            lead: if coloured { body } else { [0.18, 0.18, 0.2] },
            wood: rng.tint([0.86, 0.68, 0.48], 0.08),
            eraser: rng.chance(0.5),
            hex: rng.chance(0.7),
            light: rng.range(-0.8, 0.8),
        }
    }

    /// Parts; the frame origin is the middle of the pencil, the tip points to +u.
    pub fn items(&self, pose: Pose) -> Vec<Item> {
        let r = self.diameter_mm / 2.0;
        let half = self.length_mm / 2.0;
        let cone = 3.0 * r;
        let body_end = half - cone;
        let shade = if self.hex {
            Shade::Hex {
                axis: 0.0,
                radius: r,
                light: self.light,
            }
        } else {
            Shade::Cylinder {
                axis: 0.0,
                radius: r,
                light: self.light,
            }
        };
        let round = Shade::Cylinder {
            axis: 0.0,
            radius: r,
            light: self.light,
        };
        let lead_start = half - cone * 0.3;
        let lead_r = r * 0.3;
        let mut parts = vec![
            (
                rect(-half, -r, body_end, r),
                Paint::flat(self.body).with_shade(shade),
            ),
            (
                poly(&[[body_end, -r], [half, 0.0], [body_end, r]]),
                Paint::flat(self.wood).with_shade(round),
            ),
            (
                poly(&[[lead_start, -lead_r], [half, 0.0], [lead_start, lead_r]]),
                Paint::flat(self.lead),
            ),
        ];
        if self.eraser {
            parts.push((
                rect(-half - 7.0, -r * 0.95, -half + 1.0, r * 0.95),
                Paint::flat([0.75, 0.75, 0.72])
                    .with_shade(round)
                    .with_pattern(Pattern::Rings {
                        period: 1.6,
                        duty: 0.4,
                        dark: 0.3,
                    }),
            ));
            parts.push((
                Shape::Capsule {
                    a: [-half - 9.0, 0.0],
                    b: [-half - 7.0, 0.0],
                    radius: r * 0.9,
                },
                Paint::flat([0.92, 0.55, 0.55]).with_shade(round),
            ));
        }
        parts
            .into_iter()
            .map(|(shape, paint)| Item {
                shape,
                paint,
                pose,
                label: true,
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Occluders (never the object)

/// Green RTV silicone of the soft fingers (Fast Reactive Grasping section III-A: Shore A45, green).
pub const SILICONE: Rgb = [0.30, 0.62, 0.32];

/// Something in front of the object that is not the object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Occluder {
    /// The camera's own fingertip silicone: a large, very close, blurred green disc whose
    /// rim enters the image at an edge or corner.
    FingerRim {
        centre: [f32; 2],
        radius_px: f32,
        colour: Rgb,
    },
    /// Another finger of the hand (e.g. the index seen from the thumb): a green rounded bar
    /// with its fingertip camera window.
    Finger {
        pose: Pose,
        length_mm: f32,
        width_mm: f32,
        colour: Rgb,
        window: bool,
    },
    /// A human hand (handover): palm, forearm and four fingers wrapped around something
    /// (the drill's handle) lying along the frame's u axis.
    Hand { pose: Pose, skin: Rgb, sleeve: Rgb },
    /// A pencil cup (pencils stand in it; the cup covers their lower ends).
    Cup {
        pose: Pose,
        height_mm: f32,
        top_mm: f32,
        bottom_mm: f32,
        colour: Rgb,
        light: f32,
    },
}

impl Occluder {
    /// Distance from the camera (mm) for defocus.
    pub fn distance_mm(&self) -> f32 {
        match self {
            Occluder::FingerRim { .. } => 8.0,
            Occluder::Finger { pose, .. }
            | Occluder::Hand { pose, .. }
            | Occluder::Cup { pose, .. } => pose.distance_mm,
        }
    }

    /// Whether it moves with the hand holding the camera (no camera motion blur on it).
    pub fn on_camera_hand(&self) -> bool {
        matches!(self, Occluder::FingerRim { .. } | Occluder::Finger { .. })
    }

    pub fn items(&self) -> Vec<Item> {
        let item = |shape, paint, pose| Item {
            shape,
            paint,
            pose,
            label: false,
        };
        match self {
            Occluder::FingerRim {
                centre,
                radius_px,
                colour,
            } => {
                let pose = Pose {
                    x: centre[0],
                    y: centre[1],
                    angle_deg: 0.0,
                    distance_mm: super::geometry::FOCAL_PX,
                    mirror: false,
                };
                vec![item(
                    Shape::Ellipse {
                        centre: [0.0, 0.0],
                        radius: [*radius_px, *radius_px],
                    },
                    Paint::flat(*colour).with_shade(Shade::Cylinder {
                        axis: 0.0,
                        radius: *radius_px,
                        light: 0.3,
                    }),
                    pose,
                )]
            }
            Occluder::Finger {
                pose,
                length_mm,
                width_mm,
                colour,
                window,
            } => {
                let r = width_mm / 2.0;
                let mut v = vec![item(
                    Shape::Capsule {
                        a: [0.0, 0.0],
                        b: [*length_mm, 0.0],
                        radius: r,
                    },
                    Paint::flat(*colour).with_shade(Shade::Cylinder {
                        axis: 0.0,
                        radius: r,
                        light: 0.4,
                    }),
                    *pose,
                )];
                if *window {
                    v.push(item(
                        Shape::Ellipse {
                            centre: [r * 0.6, 0.0],
                            radius: [r * 0.3, r * 0.3],
                        },
                        Paint::flat([0.04, 0.04, 0.05]),
                        *pose,
                    ));
                }
                v
            }
            Occluder::Hand { pose, skin, sleeve } => {
                let skin_paint = |axis: f32, radius: f32| {
                    Paint::flat(*skin).with_shade(Shade::Cylinder {
                        axis,
                        radius,
                        light: 0.3,
                    })
                };
                // Frame: u along the gripped handle, the palm beside it at v < 0, the
                // forearm going away along -v, four fingers wrapped across the handle.
                let mut v = vec![
                    item(
                        rect(-28.0, -160.0, 28.0, -50.0),
                        Paint::flat(*sleeve).with_shade(Shade::Cylinder {
                            axis: 0.0,
                            radius: 28.0,
                            light: 0.2,
                        }),
                        *pose,
                    ),
                    item(
                        Shape::Ellipse {
                            centre: [0.0, -40.0],
                            radius: [40.0, 20.0],
                        },
                        skin_paint(-40.0, 20.0),
                        *pose,
                    ),
                ];
                for i in 0..4 {
                    let u = -27.0 + i as f32 * 18.0;
                    v.push(item(
                        Shape::Capsule {
                            a: [u, -35.0],
                            b: [u + 3.0, 28.0],
                            radius: 8.0,
                        },
                        Paint::flat(*skin).with_shade(Shade::Ramp {
                            du: 0.0,
                            dv: -0.004,
                        }),
                        *pose,
                    ));
                }
                v
            }
            Occluder::Cup {
                pose,
                height_mm,
                top_mm,
                bottom_mm,
                colour,
                light,
            } => {
                let (t, b) = (top_mm / 2.0, bottom_mm / 2.0);
                let h = *height_mm;
                vec![
                    item(
                        poly(&[[-t, 0.0], [t, 0.0], [b, h], [-b, h]]),
                        Paint::flat(*colour).with_shade(Shade::Hex {
                            axis: 0.0,
                            radius: t,
                            light: *light,
                        }),
                        *pose,
                    ),
                    item(
                        rect(-t, -1.5, t, 2.5),
                        Paint::flat(colour.map(|c| c * 1.1 + 0.05)),
                        *pose,
                    ),
                ]
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Background

/// A lab behind the object, 1-3 m away: wall, furniture blocks, lamps, cables, a table edge and
/// (often) the white paper sheet of Fast Reactive Grasping Fig. 6 on one side. Drawn in image pixels
/// (rotated by the camera roll about the image centre).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Background {
    pub roll_deg: f32,
    pub wall_top: Rgb,
    pub wall_bottom: Rgb,
    /// Furniture, monitors, robot parts, windows, lamps, cables, the table and the paper sheet,
    /// in drawing order; coordinates are pixels about the image centre before the roll.
    pub blocks: Vec<Block>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Block {
    pub shape: Shape,
    pub paint: Paint,
}

const LAB: [Rgb; 12] = [
    [0.20, 0.21, 0.23], // dark grey (robot, monitors)
    [0.07, 0.07, 0.08], // black
    [0.45, 0.47, 0.50], // metal grey
    [0.62, 0.63, 0.62], // light grey cabinet
    [0.35, 0.42, 0.55], // blue-grey
    [0.50, 0.36, 0.24], // wood
    [0.82, 0.80, 0.75], // off-white boxes
    [0.70, 0.30, 0.15], // orange-red
    [0.25, 0.30, 0.45], // navy
    [0.55, 0.55, 0.42], // khaki
    [0.30, 0.25, 0.22], // brown
    [0.15, 0.28, 0.40], // dark blue
];

impl Background {
    pub fn random(rng: &mut Rng, paper_probability: f32) -> Self {
        let wall = rng.pick(&[
            [0.78, 0.76, 0.70],
            [0.70, 0.72, 0.74],
            [0.62, 0.64, 0.66],
            [0.82, 0.82, 0.80],
            [0.55, 0.52, 0.48],
        ]);
        let wall_top = rng.tint(wall, 0.1);
        let wall_bottom = rng.tint(wall.map(|c| c * 0.85), 0.1);
        let mut blocks = Vec::new();
        // Furniture and equipment.
        for _ in 0..rng.int(2, 7) {
            let (w, h) = (rng.range(8.0, 60.0), rng.range(8.0, 70.0));
            let (x, y) = (rng.range(-60.0, 60.0), rng.range(-50.0, 50.0));
            let colour = rng.pick_tint(&LAB, 0.15);
            let paint = Paint::flat(colour).with_shade(Shade::Ramp {
                du: rng.range(-0.006, 0.006),
                dv: rng.range(-0.006, 0.006),
            });
            let paint = if rng.chance(0.25) {
                paint.with_pattern(Pattern::Rings {
                    period: rng.range(4.0, 12.0),
                    duty: rng.range(0.08, 0.2),
                    dark: rng.range(0.3, 0.7),
                })
            } else {
                paint
            };
            blocks.push(Block {
                shape: rect(x - w / 2.0, y - h / 2.0, x + w / 2.0, y + h / 2.0),
                paint,
            });
        }
        // Ceiling lamps or windows: bright, partly over-exposed.
        if rng.chance(0.35) {
            let (x, y) = (rng.range(-50.0, 50.0), rng.range(-45.0, -10.0));
            let (w, h) = (rng.range(10.0, 40.0), rng.range(3.0, 12.0));
            blocks.push(Block {
                shape: Shape::Ellipse {
                    centre: [x, y],
                    radius: [w / 2.0, h / 2.0],
                },
                paint: Paint::flat(rng.tint([1.6, 1.6, 1.5], 0.1)),
            });
        }
        // Cables.
        for _ in 0..rng.int(0, 3) {
            let a = [rng.range(-50.0, 50.0), rng.range(-40.0, 40.0)];
            let b = [a[0] + rng.range(-40.0, 40.0), a[1] + rng.range(-40.0, 40.0)];
            blocks.push(Block {
                shape: Shape::Capsule {
                    a,
                    b,
                    radius: rng.range(0.4, 1.3),
                },
                paint: Paint::flat(rng.pick_tint(&[[0.05, 0.05, 0.05], [0.3, 0.3, 0.35]], 0.2)),
            });
        }
        // Table top or floor.
        if rng.chance(0.6) {
            let y = rng.range(5.0, 40.0);
            let colour = rng.pick_tint(&LAB, 0.1);
            blocks.push(Block {
                shape: rect(-120.0, y, 120.0, 120.0),
                paint: Paint::flat(colour).with_shade(Shade::Ramp { du: 0.0, dv: 0.006 }),
            });
        }
        // The white paper sheet behind the robot, on one side.
        if rng.chance(paper_probability) {
            let left = rng.chance(0.5);
            let edge = rng.range(-30.0, 25.0);
            let slant = rng.range(-12.0, 12.0);
            let (x_in, x_out) = if left { (edge, -150.0) } else { (-edge, 150.0) };
            let white = rng.tint([0.93, 0.93, 0.91], 0.04);
            blocks.push(Block {
                shape: poly(&[
                    [x_out, -120.0],
                    [x_in + slant, -120.0],
                    [x_in - slant, 120.0],
                    [x_out, 120.0],
                ]),
                paint: Paint::flat(white).with_shade(Shade::Ramp {
                    du: rng.range(-0.003, 0.003),
                    dv: rng.range(-0.004, 0.002),
                }),
            });
        }
        Self {
            roll_deg: rng.range(-25.0, 25.0),
            wall_top,
            wall_bottom,
            blocks,
        }
    }

    /// The wall (full frame, vertical gradient) and the blocks, as items in image pixels.
    pub fn items(&self, width: f32, height: f32) -> Vec<Item> {
        let pose = Pose {
            x: width / 2.0,
            y: height / 2.0,
            angle_deg: self.roll_deg,
            distance_mm: super::geometry::FOCAL_PX,
            mirror: false,
        };
        let mid = self.wall_top.map(|c| c * 0.5);
        let span = 130.0;
        let mut items = vec![Item {
            shape: rect(-span, -span, span, span),
            paint: Paint::flat([0, 1, 2].map(|i| mid[i] + self.wall_bottom[i] * 0.5)).with_shade(
                Shade::Ramp {
                    du: 0.0,
                    dv: (self.wall_bottom[1] - self.wall_top[1])
                        / (self.wall_top[1] + self.wall_bottom[1]).max(0.05)
                        / 40.0,
                },
            ),
            pose,
            label: false,
        }];
        items.extend(self.blocks.iter().map(|b| Item {
            shape: b.shape.clone(),
            paint: b.paint,
            pose,
            label: false,
        }));
        items
    }
}
