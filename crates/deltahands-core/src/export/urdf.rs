//! URDF writer: the kinematic tree of the mechanism (URDF has no closed chains) and a
//! JSON sidecar that lists the loop closures, the actuator couplings and the mount.
//!
//! The platform's ball joint becomes a chain of three revolute joints through small
//! "knuckle" links; a shared actuator's other carriages carry a `<mimic>` of its first
//! one.

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use super::inertia::Inertial;
use super::mechanism::{Body, Finger, Leg, Link, Mechanism, LINK_HINGE_RANGE};
use super::{escape, num, nums, vec3, Base, Shape};

/// Mass of a knuckle link, kg, and its moments, kg m^2: simulators want mass on every
/// moving link, and this is small next to a link's (about 0.4 g).
pub const KNUCKLE_MASS: f64 = 1e-5;
pub const KNUCKLE_INERTIA: f64 = 1e-11;
/// Effort limit URDF requires on every joint: N on the carriages, N m on the hinges.
/// An assumed bound, about twice the 20 N peak fingertip force the paper measured.
pub const CARRIAGE_EFFORT: f64 = 40.0;
pub const HINGE_EFFORT: f64 = 1.0;
/// Velocity limits: the actuators' no-load speed (15 mm/s) and a loose bound on the
/// hinges, rad/s.
pub const CARRIAGE_VELOCITY: f64 = 0.015;
pub const HINGE_VELOCITY: f64 = 10.0;

/// The URDF text and its sidecar (JSON), to be written side by side.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfModel {
    pub urdf: String,
    pub loops_json: String,
}

/// The sidecar's schema; `docs/export.md` describes every field.
#[derive(Serialize)]
struct Sidecar<'a> {
    format: &'static str,
    version: u32,
    hand: &'a str,
    base: &'static str,
    root_link: &'static str,
    palm_link: &'static str,
    mount: Mount,
    units: &'static str,
    loops: Vec<Loop>,
    actuators: Vec<Actuator<'a>>,
    fingers: Vec<FingerInfo>,
}

#[derive(Serialize)]
struct Mount {
    position: [f64; 3],
    rpy: [f64; 3],
}

#[derive(Serialize)]
struct Loop {
    name: String,
    kind: &'static str,
    parent_link: String,
    parent_point: [f64; 3],
    child_link: String,
    child_point: [f64; 3],
}

#[derive(Serialize)]
struct Actuator<'a> {
    name: &'a str,
    joints: &'a [String],
    range: [f64; 2],
}

#[derive(Serialize)]
struct FingerInfo {
    platform_link: String,
    tip_point: [f64; 3],
    tip_radius: f64,
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn origin(pos: &Vector3<f64>, rot: &UnitQuaternion<f64>) -> String {
    let (r, p, y) = rot.euler_angles();
    format!(
        "<origin xyz=\"{}\" rpy=\"{}\"/>",
        vec3(pos),
        nums(&[r, p, y])
    )
}

fn inertial_xml(i: &Inertial) -> String {
    let m = i.inertia;
    format!(
        "    <inertial>{}<mass value=\"{}\"/><inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/></inertial>\n",
        origin(&i.com, &UnitQuaternion::identity()),
        num(i.mass),
        num(m[(0, 0)]),
        num(m[(0, 1)]),
        num(m[(0, 2)]),
        num(m[(1, 1)]),
        num(m[(1, 2)]),
        num(m[(2, 2)])
    )
}

fn material_name(rgba: &[f64; 4]) -> String {
    use super::mechanism::{RGBA_CARRIAGE, RGBA_HOUSING, RGBA_PLA, RGBA_TIP, RGBA_TPU};
    let names = [
        (RGBA_PLA, "pla"),
        (RGBA_HOUSING, "housing"),
        (RGBA_CARRIAGE, "carriage"),
        (RGBA_TPU, "tpu"),
        (RGBA_TIP, "tip"),
    ];
    names
        .iter()
        .find(|(c, _)| c == rgba)
        .map_or("tpu", |(_, n)| n)
        .to_string()
}

fn link(s: &mut String, b: &Body) {
    s.push_str(&format!("  <link name=\"{}\">\n", b.name));
    if let Some(i) = b.inertial() {
        s.push_str(&inertial_xml(&i));
    }
    for p in &b.parts {
        // URDF has no capsule: a link is drawn as its cylinder.
        let geometry = match p.shape {
            Shape::Sphere { radius } => format!("<sphere radius=\"{}\"/>", num(radius)),
            Shape::Box { half } => format!("<box size=\"{}\"/>", vec3(&(2.0 * half))),
            Shape::Cylinder {
                radius,
                half_length,
            }
            | Shape::Capsule {
                radius,
                half_length,
            } => format!(
                "<cylinder radius=\"{}\" length=\"{}\"/>",
                num(radius),
                num(2.0 * half_length)
            ),
        };
        let o = origin(&p.pos, &p.rot);
        s.push_str(&format!(
            "    <visual name=\"{n}\">{o}<geometry>{geometry}</geometry><material name=\"{}\"/></visual>\n",
            material_name(&p.rgba),
            n = p.name
        ));
        s.push_str(&format!(
            "    <collision name=\"{n}\">{o}<geometry>{geometry}</geometry></collision>\n",
            n = p.name
        ));
    }
    s.push_str("  </link>\n");
}

fn knuckle(s: &mut String, name: &str) {
    let i = num(KNUCKLE_INERTIA);
    s.push_str(&format!(
        "  <link name=\"{name}\"><inertial><origin xyz=\"0 0 0\" rpy=\"0 0 0\"/><mass value=\"{}\"/><inertia ixx=\"{i}\" ixy=\"0\" ixz=\"0\" iyy=\"{i}\" iyz=\"0\" izz=\"{i}\"/></inertial></link>\n",
        num(KNUCKLE_MASS)
    ));
}

struct Joint<'a> {
    name: &'a str,
    kind: &'a str,
    parent: &'a str,
    child: &'a str,
    origin: String,
    axis: [f64; 3],
}

fn joint(s: &mut String, j: &Joint, extra: &str) {
    s.push_str(&format!(
        "  <joint name=\"{}\" type=\"{}\"><parent link=\"{}\"/><child link=\"{}\"/>{}",
        j.name, j.kind, j.parent, j.child, j.origin
    ));
    if j.kind != "fixed" {
        s.push_str(&format!("<axis xyz=\"{}\"/>", nums(&j.axis)));
    }
    s.push_str(extra);
    s.push_str("</joint>\n");
}

/// A body hung from `parent` by one joint at the body's pose, then the body as a link.
fn child(
    s: &mut String,
    name: &str,
    kind: &str,
    parent: &str,
    body: &Body,
    axis: [f64; 3],
    extra: &str,
) {
    joint(
        s,
        &Joint {
            name,
            kind,
            parent,
            child: &body.name,
            origin: origin(&body.pos, &body.rot),
            axis,
        },
        extra,
    );
    link(s, body);
}

fn hinge_limit() -> String {
    format!(
        "<limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"{}\"/>",
        num(-LINK_HINGE_RANGE),
        num(LINK_HINGE_RANGE),
        num(HINGE_EFFORT),
        num(HINGE_VELOCITY)
    )
}

/// The URDF tree of `m` and its JSON sidecar (the loop closures, couplings and mount).
pub fn write(m: &Mechanism, base: Base) -> UrdfModel {
    let mut s = String::new();
    header(&mut s, m);
    let root = root_joint(&mut s, m, base);
    link(&mut s, &m.palm);
    // Each actuator's first joint drives its others (their mimic master).
    let mut mimic = std::collections::HashMap::new();
    for a in &m.actuators {
        for j in &a.joints[1..] {
            mimic.insert(j.clone(), a.joints[0].clone());
        }
    }
    for f in &m.fingers {
        for (i, leg) in f.legs.iter().enumerate() {
            leg_tree(&mut s, f, i, leg, &mimic);
        }
    }
    s.push_str("</robot>\n");
    UrdfModel {
        urdf: s,
        loops_json: serde_json::to_string_pretty(&sidecar(m, base, root))
            .expect("the sidecar always serialises")
            + "\n",
    }
}

/// The XML declaration, the robot element's start, the comment and the materials.
fn header(s: &mut String, m: &Mechanism) {
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(&format!("<robot name=\"{}\">\n", escape(&m.name)));
    s.push_str("  <!-- Written by deltahands (HandSpec.to_urdf). A tree only: the loop closures, couplings and mount are in the JSON sidecar. Hand frame = link `palm`, finger k's platform = link `finger<k>_platform`. Lengths m, masses kg. -->\n");
    use super::mechanism::{RGBA_CARRIAGE, RGBA_HOUSING, RGBA_PLA, RGBA_TIP, RGBA_TPU};
    for c in [RGBA_PLA, RGBA_HOUSING, RGBA_CARRIAGE, RGBA_TPU, RGBA_TIP] {
        s.push_str(&format!(
            "  <material name=\"{}\"><color rgba=\"{}\"/></material>\n",
            material_name(&c),
            nums(&c)
        ));
    }
}

/// With a fixed base, the world link and the mount joint to the palm. Returns the root
/// link's name.
fn root_joint(s: &mut String, m: &Mechanism, base: Base) -> &'static str {
    match base {
        Base::Fixed => {
            s.push_str("  <link name=\"world\"/>\n");
            joint(
                s,
                &Joint {
                    name: "mount",
                    kind: "fixed",
                    parent: "world",
                    child: "palm",
                    origin: origin(&m.palm.pos, &m.palm.rot),
                    axis: [0.0; 3],
                },
                "",
            );
            "world"
        }
        Base::Free => "palm",
    }
}

/// Leg `i` of finger `f`: its carriage on the prismatic slide (a mimic of its actuator's
/// first joint where it shares one), the knee, its links and, under the first link of the
/// first leg, the ball joint and the platform.
fn leg_tree(
    s: &mut String,
    f: &Finger,
    i: usize,
    leg: &Leg,
    mimic: &std::collections::HashMap<String, String>,
) {
    let mut extra = format!(
        "<limit lower=\"0\" upper=\"{}\" effort=\"{}\" velocity=\"{}\"/>",
        num(leg.stroke),
        num(CARRIAGE_EFFORT),
        num(CARRIAGE_VELOCITY)
    );
    if let Some(master) = mimic.get(&leg.slide) {
        extra.push_str(&format!(
            "<mimic joint=\"{master}\" multiplier=\"1\" offset=\"0\"/>"
        ));
    }
    child(
        s,
        &leg.slide,
        "prismatic",
        "palm",
        &leg.carriage,
        [0.0, 0.0, 1.0],
        &extra,
    );
    let hinge = hinge_limit();
    let knee = &leg.knee;
    child(
        s,
        &leg.knee_hinge,
        "revolute",
        &leg.carriage.name,
        knee,
        [1.0, 0.0, 0.0],
        &hinge,
    );
    for (r, l) in leg.links.iter().enumerate() {
        child(
            s,
            &l.pin,
            "revolute",
            &knee.name,
            &l.body,
            [0.0, 1.0, 0.0],
            &hinge,
        );
        if i == 0 && r == 0 {
            ball_and_platform(s, f, l);
        }
    }
}

/// The ball joint as three hinges at the free end of link `l`, in the platform's
/// orientation, then the platform centre.
fn ball_and_platform(s: &mut String, f: &Finger, l: &Link) {
    let zero = UnitQuaternion::identity();
    let end = Vector3::new(0.0, 0.0, l.length);
    let mut parent = l.body.name.clone();
    for (axis, v) in ["x", "y", "z"]
        .iter()
        .zip([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    {
        let name = format!("{}_{axis}", f.ball);
        let child = format!("{name}_knuckle");
        let first = *axis == "x";
        joint(
            s,
            &Joint {
                name: &name,
                kind: "revolute",
                parent: &parent,
                child: &child,
                origin: if first {
                    origin(&end, &f.platform.rot)
                } else {
                    origin(&Vector3::zeros(), &zero)
                },
                axis: v,
            },
            &hinge_limit(),
        );
        knuckle(s, &child);
        parent = child;
    }
    joint(
        s,
        &Joint {
            name: &format!("{}_mount", f.platform.name),
            kind: "fixed",
            parent: &parent,
            child: &f.platform.name,
            origin: origin(&(-f.ball_pos), &zero),
            axis: [0.0; 3],
        },
        "",
    );
    link(s, &f.platform);
}

/// The JSON sidecar: the loop closures, the actuators' joints and ranges, the fingertips
/// and the mount.
fn sidecar<'a>(m: &'a Mechanism, base: Base, root: &'static str) -> Sidecar<'a> {
    Sidecar {
        format: "deltahands-urdf-loops",
        version: 1,
        hand: &m.name,
        base: match base {
            Base::Fixed => "fixed",
            Base::Free => "free",
        },
        root_link: root,
        palm_link: "palm",
        mount: Mount {
            position: arr(&m.palm.pos),
            rpy: {
                let (r, p, y) = m.palm.rot.euler_angles();
                [r, p, y]
            },
        },
        units: "m, kg, rad",
        loops: m
            .fingers
            .iter()
            .flat_map(|f| {
                f.loops.iter().map(move |c| Loop {
                    name: c.name.clone(),
                    kind: "point",
                    parent_link: f.legs[c.leg].links[c.link].body.name.clone(),
                    parent_point: arr(&c.link_point),
                    child_link: f.platform.name.clone(),
                    child_point: arr(&c.platform_point),
                })
            })
            .collect(),
        actuators: m
            .actuators
            .iter()
            .map(|a| Actuator {
                name: &a.name,
                joints: &a.joints,
                range: [0.0, a.stroke],
            })
            .collect(),
        fingers: m
            .fingers
            .iter()
            .map(|f| FingerInfo {
                platform_link: f.platform.name.clone(),
                tip_point: arr(&f.tip_pos),
                tip_radius: f.tip_radius,
            })
            .collect(),
    }
}
