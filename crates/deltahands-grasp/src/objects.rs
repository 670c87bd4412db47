//! Twelve YCB objects (Calli et al. 2017) approximated by primitives, built at run time.
//!
//! Each object rests on a table whose top is the plane z = 0, centred on the z axis. Box
//! and cylinder sizes are the dataset's published dimensions, x by y by z with z up; the
//! shapes keep an object's size, proportions and the curvature class of its surface
//! (flat, cylindrical, spherical) and drop its detail: the cans have no rims, the mug is
//! a closed solid cylinder with a handle of five capsules, the banana a chain of six
//! capsules along an arc. The centre of mass is the solid shape's centroid (uniform
//! density); `rho` is the largest distance from it to the surface, computed exactly for
//! each part.

use deltahands_core::{Error, Result};
use nalgebra::Vector3;
use rapier3d::prelude::{Pose, Rotation, SharedShape, Vector};

/// One convex part of an object, in the object frame. Lengths in m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Part {
    Ball {
        center: Vector3<f64>,
        radius: f64,
    },
    /// Axis-aligned box.
    Cuboid {
        center: Vector3<f64>,
        half_extents: Vector3<f64>,
    },
    /// Axis along z.
    Cylinder {
        center: Vector3<f64>,
        radius: f64,
        half_height: f64,
    },
    /// The set of points within `radius` of the segment `a`-`b`.
    Capsule {
        a: Vector3<f64>,
        b: Vector3<f64>,
        radius: f64,
    },
}

fn v32(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

fn v64(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

impl Part {
    /// The parry shape and its pose in the object frame.
    fn parry(&self) -> (Pose, SharedShape) {
        match *self {
            Part::Ball { center, radius } => (
                Pose::from_translation(v32(&center)),
                SharedShape::ball(radius as f32),
            ),
            Part::Cuboid {
                center,
                half_extents: h,
            } => (
                Pose::from_translation(v32(&center)),
                SharedShape::cuboid(h.x as f32, h.y as f32, h.z as f32),
            ),
            // parry's cylinders stand on y.
            Part::Cylinder {
                center,
                radius,
                half_height,
            } => (
                Pose::from_parts(
                    v32(&center),
                    Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2),
                ),
                SharedShape::cylinder(half_height as f32, radius as f32),
            ),
            Part::Capsule { a, b, radius } => (
                Pose::IDENTITY,
                SharedShape::capsule(v32(&a), v32(&b), radius as f32),
            ),
        }
    }

    /// The largest distance from `c` to a point of the part, m.
    fn farthest(&self, c: &Vector3<f64>) -> f64 {
        match *self {
            Part::Ball { center, radius } => (center - c).norm() + radius,
            Part::Cuboid {
                center,
                half_extents: h,
            } => (0..8)
                .map(|i| {
                    let s = Vector3::new(
                        if i & 1 == 0 { -h.x } else { h.x },
                        if i & 2 == 0 { -h.y } else { h.y },
                        if i & 4 == 0 { -h.z } else { h.z },
                    );
                    (center + s - c).norm()
                })
                .fold(0.0, f64::max),
            // The farthest point lies on a rim, on the side away from c.
            Part::Cylinder {
                center,
                radius,
                half_height,
            } => {
                let d = c - center;
                let radial = d.xy().norm() + radius;
                (radial.hypot(d.z - half_height)).max(radial.hypot(d.z + half_height))
            }
            Part::Capsule { a, b, radius } => (a - c).norm().max((b - c).norm()) + radius,
        }
    }
}

/// An object of the evaluation: its parts and the quantities the metric needs.
#[derive(Clone)]
pub struct GraspObject {
    /// YCB id, e.g. `005_tomato_soup_can`.
    pub id: &'static str,
    /// The YCB mass, kg (documentation and physics; the metric does not use it).
    pub mass: f64,
    pub parts: Vec<Part>,
    shapes: Vec<(Pose, SharedShape)>,
    /// Centre of mass, object frame, m.
    pub center: Vector3<f64>,
    /// Largest distance from `center` to the surface, m.
    pub rho: f64,
    /// Height of the highest point, m.
    pub top: f64,
}

/// The nearest surface point of an object to a point outside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    /// Distance, m; negative when the point is inside (then the depth to the nearest
    /// surface of the part it is in).
    pub distance: f64,
    pub point: Vector3<f64>,
}

impl GraspObject {
    fn new(id: &'static str, mass: f64, parts: Vec<Part>) -> GraspObject {
        let shapes: Vec<(Pose, SharedShape)> = parts.iter().map(Part::parry).collect();
        let compound = SharedShape::compound(shapes.clone());
        let center = v64(compound.mass_properties(1.0).local_com);
        let rho = parts
            .iter()
            .map(|p| p.farthest(&center))
            .fold(0.0, f64::max);
        let top = compound.compute_local_aabb().maxs.z as f64;
        GraspObject {
            id,
            mass,
            parts,
            shapes,
            center,
            rho,
            top,
        }
    }

    /// The signed distance from `x` (object frame, m) to the surface and the nearest
    /// surface point.
    pub fn nearest(&self, x: &Vector3<f64>) -> Nearest {
        let p = v32(x);
        let mut best = Nearest {
            distance: f64::INFINITY,
            point: *x,
        };
        for (pose, shape) in &self.shapes {
            let proj = shape.project_point(pose, p, false);
            let q = v64(proj.point);
            let d = (q - x).norm();
            let d = if proj.is_inside { -d } else { d };
            if d < best.distance {
                best = Nearest {
                    distance: d,
                    point: q,
                };
            }
        }
        best
    }
}

/// The YCB ids, in the dataset's order.
pub const OBJECTS: [&str; 12] = [
    "005_tomato_soup_can",
    "007_tuna_fish_can",
    "008_pudding_box",
    "009_gelatin_box",
    "010_potted_meat_can",
    "011_banana",
    "013_apple",
    "017_orange",
    "025_mug",
    "056_tennis_ball",
    "061_foam_brick",
    "077_rubiks_cube",
];

fn standing_box(x: f64, y: f64, z: f64) -> Vec<Part> {
    vec![Part::Cuboid {
        center: Vector3::new(0.0, 0.0, z / 2.0),
        half_extents: Vector3::new(x / 2.0, y / 2.0, z / 2.0),
    }]
}

fn can(diameter: f64, height: f64) -> Part {
    Part::Cylinder {
        center: Vector3::new(0.0, 0.0, height / 2.0),
        radius: diameter / 2.0,
        half_height: height / 2.0,
    }
}

fn ball(diameter: f64) -> Vec<Part> {
    vec![Part::Ball {
        center: Vector3::new(0.0, 0.0, diameter / 2.0),
        radius: diameter / 2.0,
    }]
}

/// Capsules of `radius` joining consecutive points.
fn chain(points: &[Vector3<f64>], radius: f64) -> Vec<Part> {
    points
        .windows(2)
        .map(|w| Part::Capsule {
            a: w[0],
            b: w[1],
            radius,
        })
        .collect()
}

/// The banana: 36 mm thick, 190 mm from tip to tip, its centre line an arc in the table
/// plane that bows 25 mm over its length.
fn banana() -> Vec<Part> {
    let (radius, length, bow): (f64, f64, f64) = (0.018, 0.190, 0.025);
    let chord = length - 2.0 * radius;
    let r = (chord * chord / 4.0 + bow * bow) / (2.0 * bow);
    let half_angle = (chord / 2.0 / r).asin();
    let points: Vec<Vector3<f64>> = (0..=6)
        .map(|i| {
            let t = -half_angle + 2.0 * half_angle * i as f64 / 6.0;
            Vector3::new(r * t.sin(), r * t.cos() - r + bow / 2.0, radius)
        })
        .collect();
    chain(&points, radius)
}

/// The mug: 80 mm across, 82 mm high, with a D-shaped handle on +x whose 6 mm thick bar
/// stands 25 mm off the wall.
fn mug() -> Vec<Part> {
    let (d, h) = (0.080, 0.082);
    let (reach, bar) = (0.025, 0.006);
    let c = Vector3::new(d / 2.0, 0.0, h / 2.0);
    let points: Vec<Vector3<f64>> = (0..=5)
        .map(|i| {
            let t = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / 5.0;
            c + Vector3::new(reach * t.cos(), 0.0, reach * t.sin())
        })
        .collect();
    let mut parts = vec![can(d, h)];
    parts.extend(chain(&points, bar));
    parts
}

/// An object by YCB id (`005_tomato_soup_can`) or by its number alone (`005`).
pub fn ycb(name: &str) -> Result<GraspObject> {
    let id = OBJECTS
        .iter()
        .copied()
        .find(|id| *id == name || id.split('_').next() == Some(name))
        .ok_or_else(|| Error::UnknownName {
            kind: "object",
            name: name.to_string(),
            allowed: OBJECTS.iter().map(|s| s.to_string()).collect(),
        })?;
    let (mass, parts) = match id {
        "005_tomato_soup_can" => (0.349, vec![can(0.066, 0.101)]),
        "007_tuna_fish_can" => (0.171, vec![can(0.085, 0.033)]),
        "008_pudding_box" => (0.187, standing_box(0.035, 0.110, 0.089)),
        "009_gelatin_box" => (0.097, standing_box(0.028, 0.085, 0.073)),
        "010_potted_meat_can" => (0.370, standing_box(0.050, 0.097, 0.082)),
        "011_banana" => (0.066, banana()),
        "013_apple" => (0.068, ball(0.075)),
        "017_orange" => (0.047, ball(0.073)),
        "025_mug" => (0.118, mug()),
        "056_tennis_ball" => (0.058, ball(0.065)),
        "061_foam_brick" => (0.028, standing_box(0.050, 0.075, 0.050)),
        "077_rubiks_cube" => (0.252, standing_box(0.057, 0.057, 0.057)),
        _ => unreachable!("every id in OBJECTS has a shape"),
    };
    Ok(GraspObject::new(id, mass, parts))
}
