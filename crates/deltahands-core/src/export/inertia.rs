//! Mass properties of the primitive parts of an exported hand.
//!
//! Every part is a solid primitive of one material; a body's inertial is the sum of its
//! parts, about the body's centre of mass, in the body frame.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Density of printed PLA (palm, carriages), kg/m^3: solid part, 100% infill.
pub const PLA_DENSITY: f64 = 1240.0;
/// Density of printed TPU 95A (links, platforms, tips), kg/m^3: solid part.
pub const TPU_DENSITY: f64 = 1220.0;

/// A primitive solid; cylinders and capsules run along their local z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Sphere {
        radius: f64,
    },
    Box {
        half: Vector3<f64>,
    },
    Cylinder {
        radius: f64,
        half_length: f64,
    },
    /// A cylinder of `half_length` capped by two hemispheres of `radius`.
    Capsule {
        radius: f64,
        half_length: f64,
    },
}

impl Shape {
    pub fn volume(&self) -> f64 {
        use std::f64::consts::PI;
        match *self {
            Shape::Sphere { radius } => 4.0 / 3.0 * PI * radius.powi(3),
            Shape::Box { half } => 8.0 * half.x * half.y * half.z,
            Shape::Cylinder {
                radius,
                half_length,
            } => PI * radius * radius * 2.0 * half_length,
            Shape::Capsule {
                radius,
                half_length,
            } => PI * radius * radius * 2.0 * half_length + 4.0 / 3.0 * PI * radius.powi(3),
        }
    }

    /// Principal moments of a solid of `mass` about its centre (local axes), kg m^2.
    pub fn moments(&self, mass: f64) -> Vector3<f64> {
        match *self {
            Shape::Sphere { radius } => Vector3::repeat(0.4 * mass * radius * radius),
            Shape::Box { half } => {
                let (x, y, z) = (
                    4.0 * half.x * half.x,
                    4.0 * half.y * half.y,
                    4.0 * half.z * half.z,
                );
                Vector3::new(y + z, x + z, x + y) * (mass / 12.0)
            }
            Shape::Cylinder {
                radius,
                half_length,
            } => {
                let h = 2.0 * half_length;
                let side = mass * (3.0 * radius * radius + h * h) / 12.0;
                Vector3::new(side, side, 0.5 * mass * radius * radius)
            }
            Shape::Capsule {
                radius,
                half_length,
            } => {
                // Split the mass by volume between the cylinder and the two hemispheres;
                // a hemisphere's centroid sits 3r/8 from its flat face.
                let r = radius;
                let h = 2.0 * half_length;
                let vc = h;
                let vs = 4.0 / 3.0 * r;
                let mc = mass * vc / (vc + vs);
                let mh = 0.5 * (mass - mc);
                let axial = 0.5 * mc * r * r + 2.0 * 0.4 * mh * r * r;
                let side = mc * (h * h / 12.0 + r * r / 4.0)
                    + 2.0 * mh * (0.4 * r * r + h * h / 4.0 + 3.0 * h * r / 8.0);
                Vector3::new(side, side, axial)
            }
        }
    }
}

/// Mass, centre of mass and inertia tensor (about the centre of mass) in a body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// kg.
    pub mass: f64,
    /// m, body frame.
    pub com: Vector3<f64>,
    /// kg m^2, about `com`, body axes.
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// The inertial of one solid of `mass` placed at `pos` with orientation `rot`.
    pub fn solid(shape: &Shape, mass: f64, pos: Vector3<f64>, rot: UnitQuaternion<f64>) -> Self {
        let r = rot.to_rotation_matrix();
        let inertia =
            r.matrix() * Matrix3::from_diagonal(&shape.moments(mass)) * r.matrix().transpose();
        Inertial {
            mass,
            com: pos,
            inertia,
        }
    }

    /// Several parts as one body (parallel-axis theorem).
    pub fn combine(parts: &[Inertial]) -> Inertial {
        let mass: f64 = parts.iter().map(|p| p.mass).sum();
        let com = parts.iter().map(|p| p.com * p.mass).sum::<Vector3<f64>>() / mass;
        let mut inertia = Matrix3::zeros();
        for p in parts {
            let d = p.com - com;
            inertia +=
                p.inertia + p.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose());
        }
        Inertial { mass, com, inertia }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capsule_of_zero_length_is_a_sphere() {
        let m = Shape::Capsule {
            radius: 0.01,
            half_length: 0.0,
        }
        .moments(2.0);
        let s = Shape::Sphere { radius: 0.01 }.moments(2.0);
        assert!((m - s).amax() < 1e-15, "{m} {s}");
    }

    #[test]
    fn two_point_masses_combine_by_the_parallel_axis_theorem() {
        let tiny = Shape::Sphere { radius: 0.0 };
        let q = UnitQuaternion::identity();
        let a = Inertial::solid(&tiny, 1.0, Vector3::new(-1.0, 0.0, 0.0), q);
        let b = Inertial::solid(&tiny, 1.0, Vector3::new(1.0, 0.0, 0.0), q);
        let c = Inertial::combine(&[a, b]);
        assert_eq!(c.mass, 2.0);
        assert!(c.com.norm() < 1e-15);
        assert!((c.inertia - Matrix3::from_diagonal(&Vector3::new(0.0, 2.0, 2.0))).amax() < 1e-15);
    }

    #[test]
    fn a_rotated_cylinder_swaps_its_moments() {
        let s = Shape::Cylinder {
            radius: 0.01,
            half_length: 0.05,
        };
        let along_x =
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
        let i = Inertial::solid(&s, 1.0, Vector3::zeros(), along_x).inertia;
        let m = s.moments(1.0);
        assert!((i[(0, 0)] - m.z).abs() < 1e-15 && (i[(2, 2)] - m.x).abs() < 1e-15);
    }
}
