//! Mesh-free hand models for other simulators: MJCF (MuJoCo, closed loops and
//! couplings included) and URDF (the kinematic tree, with the loop closures in a JSON
//! sidecar). `docs/export.md` documents the names, masses and what is modelled.

mod inertia;
mod mechanism;
mod mjcf;
mod urdf;

pub use inertia::{Inertial, Shape, PLA_DENSITY, TPU_DENSITY};
pub use mechanism::{Mechanism, HOUSING_MASS, LINK_RADIUS};
pub use mjcf::MjcfNumerics;
pub use urdf::UrdfModel;

use nalgebra::{UnitQuaternion, Vector3};

use crate::error::{Error, Result};
use crate::hand::{Hand, HandSpec};

/// How the palm is held in the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Base {
    /// Welded to the world at the spec's mount pose (or to whatever the model is
    /// attached to, such as an arm's flange).
    #[default]
    Fixed,
    /// A free body starting at the mount pose.
    Free,
}

impl Base {
    pub const NAMES: [&'static str; 2] = ["fixed", "free"];

    pub fn from_name(name: &str) -> Result<Base> {
        match name {
            "fixed" => Ok(Base::Fixed),
            "free" => Ok(Base::Free),
            _ => Err(Error::argument(
                "base",
                format!("allowed: {}; got {name:?}", Base::NAMES.join(", ")),
            )),
        }
    }
}

/// The export formats, by the names the command line and Python take.
pub const FORMATS: [&str; 2] = ["mjcf", "urdf"];

impl Hand {
    /// The hand as an MJCF model (see `docs/export.md`).
    pub fn to_mjcf(&self, base: Base) -> String {
        mjcf::write(&Mechanism::of(self), base, &MjcfNumerics::default())
    }

    /// The hand as a URDF tree plus the JSON sidecar of its loop closures.
    pub fn to_urdf(&self, base: Base) -> UrdfModel {
        urdf::write(&Mechanism::of(self), base)
    }
}

impl HandSpec {
    /// Validates the spec, then [`Hand::to_mjcf`].
    pub fn to_mjcf(&self, base: Base) -> Result<String> {
        Ok(Hand::new(self.clone())?.to_mjcf(base))
    }

    /// Validates the spec, then [`Hand::to_urdf`].
    pub fn to_urdf(&self, base: Base) -> Result<UrdfModel> {
        Ok(Hand::new(self.clone())?.to_urdf(base))
    }
}

/// A number as XML text: shortest round-trip form, no negative zero, and rounding noise
/// below a femtometre printed as 0.
fn num(x: f64) -> String {
    let x = if x.abs() < 1e-15 { 0.0 } else { x };
    format!("{x:?}")
}

fn nums(xs: &[f64]) -> String {
    xs.iter().map(|&x| num(x)).collect::<Vec<_>>().join(" ")
}

fn vec3(v: &Vector3<f64>) -> String {
    nums(v.as_slice())
}

/// MuJoCo's quaternion order, w x y z.
fn quat(q: &UnitQuaternion<f64>) -> String {
    let q = q.quaternion();
    nums(&[q.w, q.i, q.j, q.k])
}

/// Text safe inside an XML attribute.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if c.is_control() => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_without_noise() {
        assert_eq!(num(-0.0), "0.0");
        assert_eq!(num(1e-17), "0.0");
        assert_eq!(num(0.02), "0.02");
        assert_eq!(num(1.5e-9), "1.5e-9");
    }

    #[test]
    fn names_are_escaped() {
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
