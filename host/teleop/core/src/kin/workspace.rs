//! Workspace sampling (`docs/teleop/core.md` section 3.4): the fingertip positions over an
//! even grid of the joint limits (the MediaPipe-to-uHand paper's Fig. 12), and their reach.

use nalgebra::Vector3;

use super::{KinError, Result, Robot};

/// The most grid points [`grid`] computes.
pub const MAX_POINTS: usize = 4_000_000;

/// Sampled positions of the last frame's origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Workspace {
    /// Metres, base frame.
    pub points: Vec<Vector3<f64>>,
    /// The largest distance of a point from the base origin, metres.
    pub reach_m: f64,
}

impl Workspace {
    fn of(points: Vec<Vector3<f64>>) -> Self {
        let reach_m = points.iter().map(|p| p.norm()).fold(0.0, f64::max);
        Self { points, reach_m }
    }
}

/// `steps` evenly spaced values from `lo` to `hi`, both included.
fn ticks(lo: f64, hi: f64, steps: usize) -> impl Iterator<Item = f64> {
    let last = (steps - 1) as f64;
    (0..steps).map(move |k| lo + (hi - lo) * k as f64 / last)
}

/// FK at every point of the grid of `steps` values per joint (limits included), joint 1
/// varying slowest. Refuses fewer than 2 steps and grids over [`MAX_POINTS`].
pub fn grid(robot: &Robot, steps: usize) -> Result<Workspace> {
    if steps < 2 {
        return Err(KinError::TooFewSteps { steps });
    }
    let n = robot.joints();
    let total = u32::try_from(n)
        .ok()
        .and_then(|e| steps.checked_pow(e))
        .filter(|&t| t <= MAX_POINTS)
        .ok_or(KinError::TooManyPoints {
            steps,
            joints: n,
            limit: MAX_POINTS,
        })?;
    let axes: Vec<Vec<f64>> = robot
        .limits()
        .iter()
        .map(|&[lo, hi]| ticks(lo, hi, steps).collect())
        .collect();
    let mut points = Vec::with_capacity(total);
    let mut q = vec![0.0; n];
    for index in 0..total {
        let mut rest = index;
        for j in (0..n).rev() {
            q[j] = axes[j][rest % steps];
            rest /= steps;
        }
        points.push(super::pose_of(&robot.fk_matrix(&q)).position);
    }
    Ok(Workspace::of(points))
}

/// The fingertip curve of a coupled robot: FK at `steps` evenly spaced u in [0, 1].
pub fn coupled(robot: &Robot, steps: usize) -> Result<Workspace> {
    if steps < 2 {
        return Err(KinError::TooFewSteps { steps });
    }
    if steps > MAX_POINTS {
        return Err(KinError::TooManyPoints {
            steps,
            joints: 1,
            limit: MAX_POINTS,
        });
    }
    let points = ticks(0.0, 1.0, steps)
        .map(|u| robot.fk_coupled(u).map(|p| p.position))
        .collect::<Result<Vec<_>>>()?;
    Ok(Workspace::of(points))
}
