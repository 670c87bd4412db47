//! What a task tells the outside besides observations: its state for scripted policies
//! (named values) and the bodies a renderer draws. The bindings turn both into Python
//! dicts.

use nalgebra::Isometry3;

/// A named value of a task's state, SI units.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Float(f64),
    Floats(Vec<f64>),
    /// Rows of equal length (e.g. points, (k, 3)).
    Rows(Vec<Vec<f64>>),
    Int(i64),
    Ints(Vec<i64>),
    Bool(bool),
    Text(String),
}

/// A drawable body in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Drawable {
    /// A box of half extents (m).
    Box {
        pose: Isometry3<f64>,
        half: [f64; 3],
        colour: [u8; 3],
        /// Outline only (a goal).
        wire: bool,
    },
    /// A cylinder along the body's z axis: radius and half height (m).
    Cylinder {
        pose: Isometry3<f64>,
        radius: f64,
        half_height: f64,
        colour: [u8; 3],
        wire: bool,
    },
    /// Points under `key` of the render state (the cloth's particle grid, shape
    /// (n, n, 3); a goal curve), m; with a radius (the cable's particles), m, that under
    /// `<key>_radius`.
    Points {
        key: &'static str,
        shape: Vec<usize>,
        points: Vec<f64>,
        radius: Option<f64>,
    },
}
