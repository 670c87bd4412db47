//! Scene description: the table and the objects, validated before a world is built.

use deltahands_core::Problem;
use serde::{Deserialize, Serialize};

/// Collision shape of an object, in its body frame. Lengths in m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    Box {
        half_extents: [f64; 3],
    },
    Sphere {
        radius: f64,
    },
    /// Axis along body z.
    Cylinder {
        radius: f64,
        half_height: f64,
    },
    /// Axis along body z; `half_height` excludes the caps.
    Capsule {
        radius: f64,
        half_height: f64,
    },
    /// Convex hull of at least 4 points that are not coplanar.
    ConvexHull {
        points: Vec<[f64; 3]>,
    },
    /// Several shapes rigidly joined (a bottle: body and neck), each at a position in the
    /// body frame. Parts are not compounds themselves.
    Compound {
        parts: Vec<Part>,
    },
}

/// One shape of a compound, centred at `position` (m, body frame), unrotated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part {
    pub shape: Shape,
    pub position: [f64; 3],
}

/// A rigid object in the scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    pub shape: Shape,
    /// kg, > 0.
    pub mass: f64,
    /// Coulomb friction coefficient, >= 0 (a contact uses the smaller of its two sides').
    pub friction: f64,
    /// Initial centre in the world, m.
    pub position: [f64; 3],
    /// Initial orientation, roll-pitch-yaw, rad.
    #[serde(default)]
    pub rpy: [f64; 3],
    /// A fixed object (a bottle, a fixture) does not move.
    #[serde(default)]
    pub fixed: bool,
    /// A kinematic object moves only where it is commanded (a test fixture, a plate).
    #[serde(default)]
    pub kinematic: bool,
}

/// The table: a box whose top face is at `height`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// World z of the table top, m.
    pub height: f64,
    /// Friction coefficient, >= 0.
    pub friction: f64,
}

impl Default for TableSpec {
    fn default() -> Self {
        Self {
            height: 0.0,
            friction: 0.5,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    #[serde(default)]
    pub table: Option<TableSpec>,
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    /// A screw thread joining two of the objects (a cap on a bottle).
    #[serde(default)]
    pub thread: Option<crate::thread::ThreadSpec>,
}

fn positive(out: &mut Vec<Problem>, field: String, v: f64, unit: &str) {
    if !v.is_finite() || v <= 0.0 {
        out.push(Problem::new(
            field,
            format!("must be finite and > 0 {unit}, got {v}"),
        ));
    }
}

/// Largest distance of a point from the plane through three well-spread points, m.
fn hull_thickness(points: &[[f64; 3]]) -> f64 {
    use nalgebra::Vector3;
    let p: Vec<Vector3<f64>> = points.iter().map(|q| Vector3::from(*q)).collect();
    let far = |from: &Vector3<f64>| {
        p.iter()
            .copied()
            .max_by(|a, b| (a - from).norm().total_cmp(&(b - from).norm()))
            .unwrap()
    };
    let a = p[0];
    let b = far(&a);
    let ab = (b - a).normalize();
    let c = p
        .iter()
        .copied()
        .max_by(|x, y| {
            let dx = (x - a) - ab * ab.dot(&(x - a));
            let dy = (y - a) - ab * ab.dot(&(y - a));
            dx.norm().total_cmp(&dy.norm())
        })
        .unwrap();
    let n = ab.cross(&(c - a));
    if n.norm() < 1e-12 {
        return 0.0;
    }
    let n = n.normalize();
    p.iter().map(|x| n.dot(&(x - a)).abs()).fold(0.0, f64::max)
}

impl Shape {
    fn problems(&self, prefix: &str, out: &mut Vec<Problem>) {
        match self {
            Shape::Box { half_extents } => {
                for (i, h) in half_extents.iter().enumerate() {
                    positive(out, format!("{prefix}.half_extents[{i}]"), *h, "m");
                }
            }
            Shape::Sphere { radius } => positive(out, format!("{prefix}.radius"), *radius, "m"),
            Shape::Cylinder {
                radius,
                half_height,
            }
            | Shape::Capsule {
                radius,
                half_height,
            } => {
                positive(out, format!("{prefix}.radius"), *radius, "m");
                positive(out, format!("{prefix}.half_height"), *half_height, "m");
            }
            Shape::Compound { parts } => {
                if parts.is_empty() {
                    out.push(Problem::new(
                        format!("{prefix}.parts"),
                        "a compound needs at least one part",
                    ));
                }
                for (i, part) in parts.iter().enumerate() {
                    let pp = format!("{prefix}.parts[{i}]");
                    if matches!(part.shape, Shape::Compound { .. }) {
                        out.push(Problem::new(
                            format!("{pp}.shape"),
                            "a compound's parts cannot be compounds",
                        ));
                    } else {
                        part.shape.problems(&format!("{pp}.shape"), out);
                    }
                    if part.position.iter().any(|v| !v.is_finite()) {
                        out.push(Problem::new(format!("{pp}.position"), "must be finite (m)"));
                    }
                }
            }
            Shape::ConvexHull { points } => {
                if points.len() < 4 || points.iter().flatten().any(|v| !v.is_finite()) {
                    out.push(Problem::new(
                        format!("{prefix}.points"),
                        format!("need at least 4 finite points, got {}", points.len()),
                    ));
                } else if hull_thickness(points) < 1e-6 {
                    out.push(Problem::new(
                        format!("{prefix}.points"),
                        "the points are coplanar: the hull has no volume",
                    ));
                }
            }
        }
    }
}

impl SceneSpec {
    /// Every problem with the scene, each naming its field.
    pub fn problems(&self) -> Vec<Problem> {
        let mut out = Vec::new();
        if let Some(t) = &self.table {
            if !t.height.is_finite() {
                out.push(Problem::new("table.height", "must be finite (m)"));
            }
            if !t.friction.is_finite() || t.friction < 0.0 {
                out.push(Problem::new(
                    "table.friction",
                    format!("must be finite and >= 0, got {}", t.friction),
                ));
            }
        }
        for (i, o) in self.objects.iter().enumerate() {
            let p = format!("objects[{i}]");
            o.shape.problems(&format!("{p}.shape"), &mut out);
            positive(&mut out, format!("{p}.mass"), o.mass, "kg");
            if !o.friction.is_finite() || o.friction < 0.0 {
                out.push(Problem::new(
                    format!("{p}.friction"),
                    format!("must be finite and >= 0, got {}", o.friction),
                ));
            }
            if o.fixed && o.kinematic {
                out.push(Problem::new(
                    format!("{p}.kinematic"),
                    "an object cannot be both fixed and kinematic",
                ));
            }
            if o.position
                .iter()
                .chain(o.rpy.iter())
                .any(|v| !v.is_finite())
            {
                out.push(Problem::new(
                    format!("{p}.position"),
                    "position and rpy must be finite",
                ));
            }
        }
        if let Some(t) = &self.thread {
            out.extend(t.problems(self.objects.len()));
        }
        out
    }
}
