//! Hand presets compiled into the library: the paper's three four-finger hands and
//! hands with 1, 2, 3 and 6 fingers.

use std::f64::consts::PI;

use crate::delta::DeltaGeometry;
use crate::error::{Error, Result};
use crate::hand::{FingerSpec, HandSpec, LayoutSpec, MountSpec, TipSpec};

pub const PRESETS: [&str; 7] = [
    "paper-12",
    "paper-9",
    "paper-5",
    "one-finger",
    "two-finger",
    "three-finger",
    "six-finger",
];

/// Base circle radius of the paper hands: `D_b + 15 mm`, the layout of the public DeltaHands
/// code, which reproduces the paper's 124 x 124 mm hand workspace along the finger diagonals.
pub const PAPER_LAYOUT_RADIUS: f64 = 0.035;
/// `A_c` of the paper hands.
pub const PAPER_COUPLING_LINK: f64 = 0.020;

fn deg(d: f64) -> f64 {
    d * PI / 180.0
}

fn hand(name: &str, radius: f64, fingers: Vec<(f64, [usize; 3])>) -> HandSpec {
    let num_actuators = fingers
        .iter()
        .flat_map(|(_, a)| a.iter().copied())
        .max()
        .map_or(0, |m| m + 1);
    HandSpec {
        name: name.to_string(),
        num_actuators,
        geometry: DeltaGeometry::PAPER,
        tip: TipSpec::default(),
        layout: LayoutSpec {
            radius,
            coupling_link_length: PAPER_COUPLING_LINK,
        },
        mount: MountSpec::default(),
        fingers: fingers
            .into_iter()
            .map(|(angle_deg, actuators)| FingerSpec {
                angle: deg(angle_deg),
                actuators,
                geometry: None,
            })
            .collect(),
    }
}

/// Independent actuators, finger by finger.
fn independent(name: &str, radius: f64, angles: &[f64]) -> HandSpec {
    let fingers = angles
        .iter()
        .enumerate()
        .map(|(k, &a)| (a, [3 * k, 3 * k + 1, 3 * k + 2]))
        .collect();
    hand(name, radius, fingers)
}

const SQUARE: [f64; 4] = [45.0, 135.0, 225.0, 315.0];

/// The spec of a preset by name.
pub fn preset(name: &str) -> Result<HandSpec> {
    Ok(match name {
        "paper-12" => independent(name, PAPER_LAYOUT_RADIUS, &SQUARE),
        // Actuator 0 is the centre actuator on the four inner legs (leg 0 of every
        // finger); actuators 1..8 drive the outer legs, finger by finger.
        "paper-9" => hand(
            name,
            PAPER_LAYOUT_RADIUS,
            (0..4)
                .map(|k| (SQUARE[k], [0, 1 + 2 * k, 2 + 2 * k]))
                .collect(),
        ),
        // The paper's D1: {A1, A5, A2} with A1 the centre actuator (0-based here:
        // [0, 4, 1]). Leg 2 of finger k and leg 1 of finger k+1 face each other and
        // share one actuator.
        "paper-5" => hand(
            name,
            PAPER_LAYOUT_RADIUS,
            (0..4)
                .map(|k| (SQUARE[k], [0, if k == 0 { 4 } else { k }, k + 1]))
                .collect(),
        ),
        "one-finger" => independent(name, 0.0, &[90.0]),
        "two-finger" => independent(name, PAPER_LAYOUT_RADIUS, &[0.0, 180.0]),
        "three-finger" => independent(name, PAPER_LAYOUT_RADIUS, &[90.0, 210.0, 330.0]),
        // Six bases of D_b = 20 mm need 40 mm between neighbours: radius 42 mm.
        "six-finger" => independent(name, 0.042, &[30.0, 90.0, 150.0, 210.0, 270.0, 330.0]),
        _ => {
            return Err(Error::UnknownName {
                kind: "hand preset",
                name: name.to_string(),
                allowed: PRESETS.iter().map(|s| s.to_string()).collect(),
            })
        }
    })
}
