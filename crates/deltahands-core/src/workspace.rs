//! Fingertip workspaces of a hand, sampled over each finger's actuation cube.

use nalgebra::Vector3;

use crate::hand::Hand;

/// Axis-aligned extents of a point set, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extents {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
}

impl Extents {
    pub fn of(points: &[Vector3<f64>]) -> Extents {
        let mut min = Vector3::repeat(f64::INFINITY);
        let mut max = Vector3::repeat(f64::NEG_INFINITY);
        for p in points {
            min = min.inf(p);
            max = max.sup(p);
        }
        Extents { min, max }
    }
    pub fn size(&self) -> Vector3<f64> {
        self.max - self.min
    }
}

/// Sampled workspace of a hand in the hand frame.
#[derive(Debug, Clone)]
pub struct Workspace {
    /// Platform positions of each finger over its `n^3` actuation grid, hand frame.
    pub points: Vec<Vec<Vector3<f64>>>,
    /// Per-finger axis-aligned extents, hand frame.
    pub finger_extents: Vec<Extents>,
    /// Whole-hand axis-aligned extents, hand frame.
    pub hand_extents: Extents,
    /// Whole-hand extent along each finger's layout direction `(cos phi, sin phi)`, m
    /// (for the paper hands these are the two finger diagonals, each twice).
    pub direction_extents: Vec<f64>,
}

impl Workspace {
    /// Sample every finger at `resolution` points per actuator (at least 2). Each finger
    /// is sampled over its own full actuation cube: sharing actuators couples fingers
    /// but does not shrink what one finger can reach.
    pub fn sample(hand: &Hand, resolution: usize) -> Workspace {
        let points: Vec<Vec<Vector3<f64>>> = (0..hand.num_fingers())
            .map(|k| {
                let f = &hand.frames()[k];
                hand.geometry(k)
                    .workspace_samples(resolution)
                    .iter()
                    .map(|p| f.to_hand(p))
                    .collect()
            })
            .collect();
        let finger_extents = points.iter().map(|p| Extents::of(p)).collect();
        let all: Vec<Vector3<f64>> = points.iter().flatten().copied().collect();
        let hand_extents = Extents::of(&all);
        let direction_extents = hand
            .spec()
            .fingers
            .iter()
            .map(|f| {
                let d = Vector3::new(f.angle.cos(), f.angle.sin(), 0.0);
                let (lo, hi) = all
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |acc, p| {
                        let s = p.dot(&d);
                        (acc.0.min(s), acc.1.max(s))
                    });
                hi - lo
            })
            .collect();
        Workspace {
            points,
            finger_extents,
            hand_extents,
            direction_extents,
        }
    }
}
