//! The exported hand as a mechanism: bodies, their poses at zero actuation, their parts
//! and mass properties, and the loop closures. The MJCF and URDF writers only print it.
//!
//! Each leg of finger k is a parallelogram of two links, `a` and `b`, a link width `w`
//! apart along the leg's tangent `t_i = z x u_i`. Link `a` of leg i runs from the
//! carriage point `D_b u_i - (w/2) t_i` to the platform point `p + D_e u_i - (w/2) t_i`
//! (`b` with `+w/2`), so each link has length `D_l` exactly when the platform centre `p`
//! satisfies the leg constraint of [`crate::delta`]. As in the paper's public model,
//! the tree is carriage (slide), knee (a hinge along `t_i`: the whole parallelogram
//! swings about the carriage edge) and the two links (each a hinge across the
//! parallelogram's plane: the parallelogram shears). The platform hangs from link `a` of
//! leg 0 by a ball joint; the other five link ends are closed onto the platform by point
//! constraints. The knee keeps both links of a leg in one plane, so a leg cannot twist
//! into a skew quadrilateral, and the three parallelograms keep the platform parallel
//! to the palm. The closures are consistent but redundant (three of their 15 equations
//! per finger repeat others), which MuJoCo's soft constraints and PyBullet's solver take.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::inertia::{Inertial, Shape, PLA_DENSITY, TPU_DENSITY};
use crate::delta::leg_dir;
use crate::hand::{FingerFrame, Hand};

/// Radius of a link's capsule, m (a TPU strut about 3 mm thick).
pub const LINK_RADIUS: f64 = 0.0015;
/// Thickness of the palm plate, m (PLA).
pub const PALM_THICKNESS: f64 = 0.005;
/// Margin of the palm plate beyond the outermost actuator axis, m.
pub const PALM_MARGIN: f64 = 0.005;
/// Half extents of one actuator housing under the palm, m (x, y across, z down).
pub const HOUSING_HALF: [f64; 3] = [0.0075, 0.006, 0.015];
/// Mass of one actuator housing, kg: an assumed figure for a micro linear actuator of
/// the PQ12's size (motor, gearbox, lead screw), not a datasheet value.
pub const HOUSING_MASS: f64 = 0.015;
/// Half thickness of a platform disc, m (TPU).
pub const PLATFORM_HALF_THICKNESS: f64 = 0.0015;
/// Half extents of a carriage block across the leg (radial, z), m; along the tangent
/// it spans the link width plus `2 * CARRIAGE_RIM`.
pub const CARRIAGE_HALF: [f64; 2] = [0.003, 0.003];
pub const CARRIAGE_RIM: f64 = 0.002;
/// Range of every link hinge, rad: the links lean well under 60 deg over the workspace.
pub const LINK_HINGE_RANGE: f64 = std::f64::consts::FRAC_PI_2;

/// Printed material of a part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Material {
    Pla,
    Tpu,
    /// A bought-in part of a given mass, kg.
    Mass(f64),
}

/// One primitive of a body, in the body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    pub name: String,
    pub shape: Shape,
    pub pos: Vector3<f64>,
    pub rot: UnitQuaternion<f64>,
    pub material: Material,
    pub rgba: [f64; 4],
}

impl Part {
    pub fn mass(&self) -> f64 {
        match self.material {
            Material::Pla => PLA_DENSITY * self.shape.volume(),
            Material::Tpu => TPU_DENSITY * self.shape.volume(),
            Material::Mass(m) => m,
        }
    }
    fn inertial(&self) -> Inertial {
        Inertial::solid(&self.shape, self.mass(), self.pos, self.rot)
    }
}

pub const RGBA_PLA: [f64; 4] = [0.78, 0.78, 0.8, 1.0];
pub const RGBA_HOUSING: [f64; 4] = [0.22, 0.22, 0.25, 1.0];
pub const RGBA_CARRIAGE: [f64; 4] = [0.35, 0.35, 0.38, 1.0];
pub const RGBA_TPU: [f64; 4] = [0.15, 0.45, 0.85, 1.0];
pub const RGBA_TIP: [f64; 4] = [0.95, 0.55, 0.15, 1.0];

/// A rigid body: its name, pose in its parent's frame at zero actuation and its parts.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    pub name: String,
    pub pos: Vector3<f64>,
    pub rot: UnitQuaternion<f64>,
    pub parts: Vec<Part>,
}

impl Body {
    /// `None` for a body without parts.
    pub fn inertial(&self) -> Option<Inertial> {
        if self.parts.is_empty() {
            return None;
        }
        let parts: Vec<Inertial> = self.parts.iter().map(Part::inertial).collect();
        Some(Inertial::combine(&parts))
    }
}

/// One parallelogram link, a child of its knee: frame at its carriage end, axes those of
/// the knee (z along the link); it turns about its y axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    pub body: Body,
    pub length: f64,
    /// Name of the hinge about the link's y axis.
    pub pin: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Leg {
    /// Child of the palm; frame at the leg's axis in the palm plane, finger orientation,
    /// sliding along its z.
    pub carriage: Body,
    pub slide: String,
    pub stroke: f64,
    pub actuator: usize,
    /// Child of the carriage at its centre: x along the leg tangent `t_i` (its hinge),
    /// z along the links at zero actuation. Carries the parallelogram's lower bar.
    pub knee: Body,
    pub knee_hinge: String,
    pub links: [Link; 2],
}

/// The point constraint that closes link `link` of leg `leg` onto the platform.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopClosure {
    pub name: String,
    pub leg: usize,
    pub link: usize,
    /// The link's free end in the link frame, m.
    pub link_point: Vector3<f64>,
    /// The same point in the platform frame, m.
    pub platform_point: Vector3<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Finger {
    /// Frame of the finger (see [`crate::hand`]) in the hand frame.
    pub frame: FingerFrame,
    pub legs: [Leg; 3],
    /// Child of link `a` of leg 0; frame at the platform centre, finger orientation.
    pub platform: Body,
    pub ball: String,
    /// The ball joint's centre in the platform frame (link `a` of leg 0's free end), m.
    pub ball_pos: Vector3<f64>,
    pub loops: Vec<LoopClosure>,
    /// Name of the tip sphere and its centre in the platform frame, m.
    pub tip: String,
    pub tip_pos: Vector3<f64>,
    pub tip_radius: f64,
}

/// One hand actuator and the carriage joints it drives, the first one its own.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorMap {
    pub name: String,
    pub stroke: f64,
    pub joints: Vec<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Mechanism {
    pub name: String,
    /// The palm: frame at the hand frame, placed at the mount pose in the world.
    pub palm: Body,
    pub fingers: Vec<Finger>,
    pub actuators: Vec<ActuatorMap>,
}

pub const LINK_NAMES: [&str; 2] = ["a", "b"];

/// Rotation whose columns are the given orthonormal axes.
fn frame(x: Vector3<f64>, y: Vector3<f64>, z: Vector3<f64>) -> UnitQuaternion<f64> {
    let m = Matrix3::from_columns(&[x, y, z]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

fn part(name: String, shape: Shape, pos: Vector3<f64>, material: Material, rgba: [f64; 4]) -> Part {
    Part {
        name,
        shape,
        pos,
        rot: UnitQuaternion::identity(),
        material,
        rgba,
    }
}

impl Mechanism {
    pub fn of(hand: &Hand) -> Mechanism {
        let spec = hand.spec();
        let mut joints: Vec<Vec<String>> = vec![Vec::new(); hand.num_actuators()];
        let fingers: Vec<Finger> = (0..hand.num_fingers())
            .map(|k| {
                let f = finger(hand, k);
                for leg in &f.legs {
                    joints[leg.actuator].push(leg.slide.clone());
                }
                f
            })
            .collect();
        let actuators = joints
            .into_iter()
            .enumerate()
            .map(|(j, joints)| ActuatorMap {
                name: format!("actuator{j}"),
                stroke: hand.actuator_stroke()[j],
                joints,
            })
            .collect();
        let m = spec.mount;
        Mechanism {
            name: spec.name.clone(),
            palm: Body {
                name: "palm".into(),
                pos: Vector3::from(m.position),
                rot: UnitQuaternion::from_euler_angles(m.rpy[0], m.rpy[1], m.rpy[2]),
                parts: palm_parts(hand),
            },
            fingers,
            actuators,
        }
    }
}

/// The palm plate and one housing per actuator, centred under the legs it drives.
fn palm_parts(hand: &Hand) -> Vec<Part> {
    let mut axes: Vec<Vec<Vector3<f64>>> = vec![Vec::new(); hand.num_actuators()];
    let mut reach: f64 = 0.0;
    for (k, fr) in hand.frames().iter().enumerate() {
        let g = hand.geometry(k);
        reach = reach.max(fr.origin.norm() + g.base_radius);
        for (i, &a) in hand.spec().fingers[k].actuators.iter().enumerate() {
            axes[a].push(fr.to_hand(&(leg_dir(i) * g.base_radius)));
        }
    }
    let mut parts = vec![part(
        "palm".into(),
        Shape::Cylinder {
            radius: reach + PALM_MARGIN,
            half_length: 0.5 * PALM_THICKNESS,
        },
        Vector3::new(0.0, 0.0, -0.5 * PALM_THICKNESS),
        Material::Pla,
        RGBA_PLA,
    )];
    let half = Vector3::from(HOUSING_HALF);
    for (j, pts) in axes.iter().enumerate() {
        let mut c = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
        c.z = -PALM_THICKNESS - half.z;
        parts.push(part(
            format!("actuator{j}_housing"),
            Shape::Box { half },
            c,
            Material::Mass(HOUSING_MASS),
            RGBA_HOUSING,
        ));
    }
    parts
}

/// Finger k's three legs, its platform hung from link a of leg 0, its tip and the loop
/// closures of the other five links.
fn finger(hand: &Hand, k: usize) -> Finger {
    let g = hand.geometry(k);
    let fr = hand.frames()[k];
    let tip = hand.spec().tip;
    let width = g.ee_radius;
    let p0 = g
        .fk(&Vector3::zeros())
        .expect("legs close over the validated stroke");
    let z = Vector3::z();
    let side = [-0.5 * width, 0.5 * width];
    let legs: Vec<Leg> = (0..3).map(|i| leg(hand, k, i, &p0)).collect();
    let legs: [Leg; 3] = legs.try_into().expect("three legs");

    // The platform hangs from link a of leg 0: its pose in that link's frame, whose axes
    // are the knee's.
    let knee_rot = legs[0].knee.rot;
    let l0_origin = g.base_radius * leg_dir(0) + knee_rot * legs[0].links[0].body.pos;
    let platform_pos = knee_rot.inverse() * (p0 - l0_origin);
    let attach = |i: usize, r: usize| {
        let u = leg_dir(i);
        g.ee_radius * u + side[r] * z.cross(&u)
    };
    let disc_radius = attach(0, 0).norm() + 0.001;
    let tip_pos = Vector3::from(tip.offset);
    let loops = (0..3)
        .flat_map(|i| [0, 1].map(move |r| (i, r)))
        .filter(|&(i, r)| (i, r) != (0, 0))
        .map(|(i, r)| LoopClosure {
            name: format!("finger{k}_loop{i}{}", LINK_NAMES[r]),
            leg: i,
            link: r,
            link_point: Vector3::new(0.0, 0.0, g.link_length),
            platform_point: attach(i, r),
        })
        .collect();
    Finger {
        frame: fr,
        platform: Body {
            name: format!("finger{k}_platform"),
            pos: platform_pos,
            rot: knee_rot.inverse(),
            parts: platform_parts(k, disc_radius, tip.radius, tip_pos),
        },
        ball: format!("finger{k}_platform_ball"),
        ball_pos: attach(0, 0),
        legs,
        loops,
        tip: format!("finger{k}_tip"),
        tip_pos,
        tip_radius: tip.radius,
    }
}

/// Leg i of finger k at zero actuation (platform centre `p0`, finger frame): its carriage
/// on the slide, the knee bar across the leg's direction and its two links.
fn leg(hand: &Hand, k: usize, i: usize, p0: &Vector3<f64>) -> Leg {
    let g = hand.geometry(k);
    let fr = hand.frames()[k];
    let width = g.ee_radius;
    let z = Vector3::z();
    let side = [-0.5 * width, 0.5 * width];
    let finger_rot =
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(fr.rotation));
    let u = leg_dir(i);
    let t = z.cross(&u);
    let dir = (p0 + g.ee_radius * u - g.base_radius * u) / g.link_length;
    let rot = frame(t, dir.cross(&t), dir);
    let links = [0, 1].map(|r| {
        leg_link(
            format!("finger{k}_link{i}{}", LINK_NAMES[r]),
            side[r],
            g.link_length,
        )
    });
    let knee_name = format!("finger{k}_knee{i}");
    let mut bar = part(
        knee_name.clone(),
        Shape::Capsule {
            radius: LINK_RADIUS,
            half_length: 0.5 * width,
        },
        Vector3::zeros(),
        Material::Tpu,
        RGBA_TPU,
    );
    bar.rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
    let knee = Body {
        name: knee_name.clone(),
        pos: Vector3::zeros(),
        rot,
        parts: vec![bar],
    };
    // The carriage block is laid out in a frame turned so its x is radial.
    let block = Shape::Box {
        half: Vector3::new(
            CARRIAGE_HALF[0],
            0.5 * width + CARRIAGE_RIM,
            CARRIAGE_HALF[1],
        ),
    };
    let mut carriage_part = part(
        format!("finger{k}_carriage{i}"),
        block,
        Vector3::zeros(),
        Material::Pla,
        RGBA_CARRIAGE,
    );
    carriage_part.rot = frame(u, t, z);
    Leg {
        carriage: Body {
            name: format!("finger{k}_carriage{i}"),
            pos: fr.to_hand(&(g.base_radius * u)),
            rot: finger_rot,
            parts: vec![carriage_part],
        },
        slide: format!("finger{k}_slide{i}"),
        stroke: g.stroke,
        actuator: hand.spec().fingers[k].actuators[i],
        knee,
        knee_hinge: knee_name,
        links,
    }
}

/// One link of a leg: a TPU capsule `length` long from its pin, `x` off the knee's centre.
fn leg_link(name: String, x: f64, length: f64) -> Link {
    Link {
        body: Body {
            name: name.clone(),
            pos: Vector3::new(x, 0.0, 0.0),
            rot: UnitQuaternion::identity(),
            parts: vec![part(
                name.clone(),
                Shape::Capsule {
                    radius: LINK_RADIUS,
                    half_length: 0.5 * length,
                },
                Vector3::new(0.0, 0.0, 0.5 * length),
                Material::Tpu,
                RGBA_TPU,
            )],
        },
        length,
        pin: format!("{name}_pin"),
    }
}

/// The platform of finger k: its disc, the pre-bent tip's stem from the platform centre
/// to the contact sphere (unless the sphere sits at the centre), and the sphere.
fn platform_parts(k: usize, disc_radius: f64, tip_radius: f64, tip_pos: Vector3<f64>) -> Vec<Part> {
    let z = Vector3::z();
    let mut parts = vec![part(
        format!("finger{k}_platform"),
        Shape::Cylinder {
            radius: disc_radius,
            half_length: PLATFORM_HALF_THICKNESS,
        },
        Vector3::zeros(),
        Material::Tpu,
        RGBA_TPU,
    )];
    let reach = tip_pos.norm();
    if reach > 1e-6 {
        let along = UnitQuaternion::rotation_between(&z, &tip_pos).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let mut stem = part(
            format!("finger{k}_tip_stem"),
            Shape::Capsule {
                radius: 0.5 * tip_radius,
                half_length: 0.5 * reach,
            },
            0.5 * tip_pos,
            Material::Tpu,
            RGBA_TPU,
        );
        stem.rot = along;
        parts.push(stem);
    }
    parts.push(part(
        format!("finger{k}_tip"),
        Shape::Sphere { radius: tip_radius },
        tip_pos,
        Material::Tpu,
        RGBA_TIP,
    ));
    parts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preset_hand;

    /// Position of a point given in a link frame, in the hand frame, at zero actuation.
    fn link_point(leg: &Leg, r: usize, p: &Vector3<f64>) -> Vector3<f64> {
        let l = &leg.links[r].body;
        let k = &leg.knee;
        leg.carriage.pos + leg.carriage.rot * (k.pos + k.rot * (l.pos + l.rot * p))
    }

    #[test]
    fn every_loop_is_closed_at_zero_actuation() {
        for name in ["paper-9", "three-finger"] {
            let hand = preset_hand(name).unwrap();
            let m = Mechanism::of(&hand);
            for f in &m.fingers {
                let l0 = &f.legs[0];
                let to_hand =
                    |p: &Vector3<f64>| link_point(l0, 0, &(f.platform.pos + f.platform.rot * p));
                // The ball joint sits at link a's free end.
                let end = link_point(l0, 0, &Vector3::new(0.0, 0.0, l0.links[0].length));
                assert!((to_hand(&f.ball_pos) - end).norm() < 1e-12);
                // The platform is parallel to the palm and at the FK of zero actuation.
                let rot = l0.knee.rot * l0.links[0].body.rot * f.platform.rot;
                assert!(rot.angle() < 1e-12);
                let p0 = hand.geometry(0).fk(&Vector3::zeros()).unwrap();
                assert!((to_hand(&Vector3::zeros()) - f.frame.to_hand(&p0)).norm() < 1e-12);
                for c in &f.loops {
                    let a = link_point(&f.legs[c.leg], c.link, &c.link_point);
                    assert!(
                        (a - to_hand(&c.platform_point)).norm() < 1e-12,
                        "{}",
                        c.name
                    );
                }
            }
        }
    }

    #[test]
    fn paper9_actuator0_drives_the_four_inner_legs() {
        let m = Mechanism::of(&preset_hand("paper-9").unwrap());
        assert_eq!(m.actuators.len(), 9);
        let inner: Vec<String> = (0..4).map(|k| format!("finger{k}_slide0")).collect();
        assert_eq!(m.actuators[0].joints, inner);
        assert!(m.actuators[1..].iter().all(|a| a.joints.len() == 1));
    }

    #[test]
    fn the_paper_hands_weigh_a_plausible_amount() {
        let m = Mechanism::of(&preset_hand("paper-12").unwrap());
        let mut total = m.palm.inertial().unwrap().mass;
        for f in &m.fingers {
            total += f.platform.inertial().unwrap().mass;
            for l in &f.legs {
                total += l.carriage.inertial().unwrap().mass;
                total += l.knee.inertial().unwrap().mass;
                total += l
                    .links
                    .iter()
                    .map(|k| k.body.inertial().unwrap().mass)
                    .sum::<f64>();
            }
        }
        // The built paper hands weigh 360 to 430 g with brackets and wiring.
        assert!((0.2..0.43).contains(&total), "{total} kg");
    }
}
