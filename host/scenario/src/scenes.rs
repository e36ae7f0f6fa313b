//! Scene geometry for the experiments: the dataset generator's scenes ([`inhand_render`])
//! re-posed frame by frame from the plants' state and rendered with the camera's exposure.
//!
//! A random scene of the object class gives everything that is not geometry (background,
//! object style, camera optics and noise, the giver's hand, the cup); [`place`] then moves the
//! object group (instances and the occluders that are not part of the camera's own hand) to
//! where the plant puts it: a pinhole similarity about the group's anchor, so relative layout
//! is kept and sizes follow `FOCAL_PX / distance`.

use inhand_render::geometry::{FOCAL_PX, Pose, Rgb};
use inhand_render::objects::Occluder;
use inhand_render::scene::{self, HEIGHT, Instance, Scene, WIDTH};
use inhand_system::camera;

/// Image centre, px.
pub const CX: f32 = WIDTH as f32 / 2.0;
pub const CY: f32 = HEIGHT as f32 / 2.0;

/// The renderer's picture of a camera's torn image.
pub fn tear(t: camera::Tear) -> scene::Tear {
    match t {
        camera::Tear::Shift { row, dx } => scene::Tear::Shift { row, dx },
        camera::Tear::Missing { row } => scene::Tear::Missing { row },
        camera::Tear::Repeat { row } => scene::Tear::Repeat { row },
    }
}

/// Pixels per mm at `distance_mm`.
pub fn scale(distance_mm: f64) -> f64 {
    FOCAL_PX as f64 / distance_mm
}

fn pose_mut(i: &mut Instance) -> &mut Pose {
    match i {
        Instance::Ruler { pose, .. }
        | Instance::Drill { pose, .. }
        | Instance::Pencil { pose, .. } => pose,
    }
}

/// Move the object group so that `anchor` (a pose of the group as drawn now) lands at image
/// position `(x, y)` and distance `distance_mm`; every other pose of the group follows.
pub fn place(scene: &mut Scene, anchor: Pose, x: f32, y: f32, distance_mm: f32) {
    let k = anchor.distance_mm / distance_mm;
    let map = |p: &mut Pose| {
        p.x = x + (p.x - anchor.x) * k;
        p.y = y + (p.y - anchor.y) * k;
        p.distance_mm *= distance_mm / anchor.distance_mm;
    };
    for i in &mut scene.instances {
        map(pose_mut(i));
    }
    for o in &mut scene.occluders {
        match o {
            Occluder::Hand { pose, .. } | Occluder::Cup { pose, .. } => map(pose),
            Occluder::FingerRim { .. } | Occluder::Finger { .. } => {}
        }
    }
}

/// The same scene seen from the opposite finger: mirrored left to right.
pub fn mirror(scene: &mut Scene) {
    let flip = |p: &mut Pose| {
        p.x = WIDTH as f32 - p.x;
        p.angle_deg = -p.angle_deg;
        p.mirror = !p.mirror;
    };
    for i in &mut scene.instances {
        flip(pose_mut(i));
    }
    for o in &mut scene.occluders {
        match o {
            Occluder::Hand { pose, .. }
            | Occluder::Cup { pose, .. }
            | Occluder::Finger { pose, .. } => flip(pose),
            Occluder::FingerRim { centre, .. } => centre[0] = WIDTH as f32 - centre[0],
        }
    }
}

/// Keep only the camera's own fingertip rim among the occluders (drop distractors that have
/// no place in the experiment's geometry).
pub fn keep_rim_only(scene: &mut Scene) {
    scene
        .occluders
        .retain(|o| matches!(o, Occluder::FingerRim { .. }));
}

/// Paint every target instance one colour (to run the experiments with the red-object
/// example package).
pub fn paint(scene: &mut Scene, colour: Rgb) {
    for i in &mut scene.instances {
        match i {
            Instance::Ruler { style, .. } => style.colour = colour,
            Instance::Drill { style, .. } => {
                style.housing = colour;
                style.dark = colour;
            }
            Instance::Pencil { style, .. } => style.body = colour,
        }
    }
}

/// The picture of a scene as `[3, 72, 88]` planes.
pub fn picture(scene: &Scene) -> quant::Tensor3<u8> {
    quant::image::rgb_to_planes(&inhand_render::render(scene).image)
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_render::objects::ObjectKind;
    use inhand_render::scene::Params;
    use inhand_rng::Rng;

    #[test]
    fn placing_keeps_the_group_layout_and_scales_with_distance() {
        let params = Params {
            human_hand: 1.0,
            object_absent: 0.0,
            ..Default::default()
        };
        let mut scene = Scene::random(ObjectKind::Drill, &params, &mut Rng::new(4));
        let anchor = scene.instances[0].pose();
        let hand = scene
            .occluders
            .iter()
            .find_map(|o| match o {
                Occluder::Hand { pose, .. } => Some(*pose),
                _ => None,
            })
            .unwrap();
        place(&mut scene, anchor, 40.0, 30.0, anchor.distance_mm * 2.0);
        let moved = scene.instances[0].pose();
        assert_eq!((moved.x, moved.y), (40.0, 30.0));
        assert!((moved.scale() - anchor.scale() / 2.0).abs() < 1e-6);
        let hand2 = scene
            .occluders
            .iter()
            .find_map(|o| match o {
                Occluder::Hand { pose, .. } => Some(*pose),
                _ => None,
            })
            .unwrap();
        assert!((hand2.x - (40.0 + (hand.x - anchor.x) / 2.0)).abs() < 1e-4);
        assert!((hand2.distance_mm - hand.distance_mm * 2.0).abs() < 1e-3);
        let mut m = scene.clone();
        mirror(&mut m);
        mirror(&mut m);
        assert_eq!(m, scene);
    }
}
