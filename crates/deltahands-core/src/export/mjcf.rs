//! MJCF writer. Plain MuJoCo 3.x syntax: bodies, hinge, slide, ball and free joints,
//! `connect` and `joint` equalities and `position` actuators, nothing newer.

use std::fmt::Write;

use super::mechanism::{Body, Finger, Mechanism, LINK_HINGE_RANGE};
use super::{escape, num, nums, quat, vec3, Base, Shape};

/// Servo and solver settings of the exported model. They are numerical choices, not
/// measurements: see `docs/export.md`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MjcfNumerics {
    /// Simulation step, s.
    pub timestep: f64,
    /// Position gain of a servo per carriage it drives, N/m.
    pub kp: f64,
    /// Damping of each carriage slide, N s/m.
    pub slide_damping: f64,
    /// Armature of each carriage slide, kg: stands in for the lead screw's reflected
    /// inertia (the real one is far larger; the actuators are not back-drivable).
    pub slide_armature: f64,
    /// Damping of each link hinge and of the platform's ball joint, N m s/rad.
    pub hinge_damping: f64,
    /// Armature of each link hinge and of the ball joint, kg m^2.
    pub hinge_armature: f64,
}

impl Default for MjcfNumerics {
    fn default() -> Self {
        Self {
            timestep: 0.002,
            kp: 1000.0,
            slide_damping: 100.0,
            slide_armature: 0.1,
            hinge_damping: 1e-5,
            hinge_armature: 1e-6,
        }
    }
}

struct Out {
    s: String,
    depth: usize,
}

impl Out {
    fn line(&mut self, text: &str) {
        for _ in 0..self.depth {
            self.s.push_str("  ");
        }
        self.s.push_str(text);
        self.s.push('\n');
    }
    fn open(&mut self, text: &str) {
        self.line(text);
        self.depth += 1;
    }
    fn close(&mut self, tag: &str) {
        self.depth -= 1;
        self.line(&format!("</{tag}>"));
    }
}

fn body_open(o: &mut Out, b: &Body) {
    o.open(&format!(
        "<body name=\"{}\" pos=\"{}\" quat=\"{}\">",
        b.name,
        vec3(&b.pos),
        quat(&b.rot)
    ));
}

/// The body's inertial and its parts as geoms.
fn body_contents(o: &mut Out, b: &Body) {
    if let Some(i) = b.inertial() {
        let m = i.inertia;
        o.line(&format!(
            "<inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{}\"/>",
            vec3(&i.com),
            num(i.mass),
            nums(&[
                m[(0, 0)],
                m[(1, 1)],
                m[(2, 2)],
                m[(0, 1)],
                m[(0, 2)],
                m[(1, 2)]
            ])
        ));
    }
    for p in &b.parts {
        let (kind, size) = match p.shape {
            Shape::Sphere { radius } => ("sphere", num(radius)),
            Shape::Box { half } => ("box", vec3(&half)),
            Shape::Cylinder {
                radius,
                half_length,
            } => ("cylinder", nums(&[radius, half_length])),
            Shape::Capsule {
                radius,
                half_length,
            } => ("capsule", nums(&[radius, half_length])),
        };
        o.line(&format!(
            "<geom name=\"{}\" type=\"{kind}\" size=\"{size}\" pos=\"{}\" quat=\"{}\" rgba=\"{}\"/>",
            p.name,
            vec3(&p.pos),
            quat(&p.rot),
            nums(&p.rgba)
        ));
    }
}

fn finger(o: &mut Out, f: &Finger) {
    for (i, leg) in f.legs.iter().enumerate() {
        body_open(o, &leg.carriage);
        o.line(&format!(
            "<joint name=\"{}\" class=\"deltahands_slide\" range=\"0 {}\"/>",
            leg.slide,
            num(leg.stroke)
        ));
        body_contents(o, &leg.carriage);
        body_open(o, &leg.knee);
        o.line(&format!(
            "<joint name=\"{}\" class=\"deltahands_hinge\" axis=\"1 0 0\"/>",
            leg.knee_hinge
        ));
        body_contents(o, &leg.knee);
        for (r, link) in leg.links.iter().enumerate() {
            body_open(o, &link.body);
            o.line(&format!(
                "<joint name=\"{}\" class=\"deltahands_hinge\" axis=\"0 1 0\"/>",
                link.pin
            ));
            body_contents(o, &link.body);
            if i == 0 && r == 0 {
                body_open(o, &f.platform);
                o.line(&format!(
                    "<joint name=\"{}\" class=\"deltahands_ball\" pos=\"{}\"/>",
                    f.ball,
                    vec3(&f.ball_pos)
                ));
                body_contents(o, &f.platform);
                o.close("body");
            }
            o.close("body");
        }
        o.close("body");
        o.close("body");
    }
}

/// The MJCF model of `m`: the defaults, the body tree, the loop closures and couplings as
/// equalities, and a position actuator per hand actuator.
pub fn write(m: &Mechanism, base: Base, n: &MjcfNumerics) -> String {
    let mut o = Out {
        s: String::new(),
        depth: 0,
    };
    o.open(&format!("<mujoco model=\"{}\">", escape(&m.name)));
    o.line("<!-- Written by deltahands (HandSpec.to_mjcf). Hand frame = body `palm`; finger k's platform = body `finger<k>_platform`, its tip = geom `finger<k>_tip`; hand actuator j = position actuator `actuator<j>`, ctrl in m (0 to the stroke). Lengths m, masses kg. -->");
    o.line("<compiler angle=\"radian\" autolimits=\"true\"/>");
    o.line(&format!(
        "<option timestep=\"{}\" integrator=\"implicitfast\"/>",
        num(n.timestep)
    ));
    defaults(&mut o, n);
    worldbody(&mut o, m, base);
    equalities(&mut o, m);
    actuators(&mut o, m, n);
    o.close("mujoco");
    o.s
}

/// The hand's default classes: its geoms, slides, hinges and balls.
fn defaults(o: &mut Out, n: &MjcfNumerics) {
    o.open("<default>");
    // Hand geoms touch the world (contype 1) but never each other: the fingertips of
    // neighbouring fingers overlap when the hand closes.
    o.open("<default class=\"deltahands\">");
    o.line("<geom contype=\"2\" conaffinity=\"1\" condim=\"3\"/>");
    o.open("<default class=\"deltahands_slide\">");
    o.line(&format!(
        "<joint type=\"slide\" axis=\"0 0 1\" damping=\"{}\" armature=\"{}\"/>",
        num(n.slide_damping),
        num(n.slide_armature)
    ));
    o.close("default");
    o.open("<default class=\"deltahands_hinge\">");
    o.line(&format!(
        "<joint type=\"hinge\" range=\"{}\" damping=\"{}\" armature=\"{}\"/>",
        nums(&[-LINK_HINGE_RANGE, LINK_HINGE_RANGE]),
        num(n.hinge_damping),
        num(n.hinge_armature)
    ));
    o.close("default");
    o.open("<default class=\"deltahands_ball\">");
    o.line(&format!(
        "<joint type=\"ball\" damping=\"{}\" armature=\"{}\"/>",
        num(n.hinge_damping),
        num(n.hinge_armature)
    ));
    o.close("default");
    o.close("default");
    o.close("default");
}

/// The palm (free or fixed) and every finger's tree under it.
fn worldbody(o: &mut Out, m: &Mechanism, base: Base) {
    o.open("<worldbody>");
    o.open(&format!(
        "<body name=\"palm\" pos=\"{}\" quat=\"{}\" childclass=\"deltahands\">",
        vec3(&m.palm.pos),
        quat(&m.palm.rot)
    ));
    if base == Base::Free {
        o.line("<freejoint name=\"palm_free\"/>");
    }
    body_contents(o, &m.palm);
    for f in &m.fingers {
        finger(o, f);
    }
    o.close("body");
    o.close("worldbody");
}

/// The loop closures as connects, and the shared actuators' carriages coupled to the first.
fn equalities(o: &mut Out, m: &Mechanism) {
    o.open("<equality>");
    for f in &m.fingers {
        for c in &f.loops {
            o.line(&format!(
                "<connect name=\"{}\" body1=\"{}\" body2=\"{}\" anchor=\"{}\"/>",
                c.name,
                f.legs[c.leg].links[c.link].body.name,
                f.platform.name,
                vec3(&c.link_point)
            ));
        }
    }
    // A shared actuator drives its first carriage; the others follow it exactly.
    for a in &m.actuators {
        for j in &a.joints[1..] {
            o.line(&format!(
                "<joint name=\"{}_{j}\" joint1=\"{j}\" joint2=\"{}\" polycoef=\"0 1 0 0 0\"/>",
                a.name, a.joints[0]
            ));
        }
    }
    o.close("equality");
}

/// A position actuator per hand actuator on its first carriage.
fn actuators(o: &mut Out, m: &Mechanism, n: &MjcfNumerics) {
    o.open("<actuator>");
    for a in &m.actuators {
        let mut line = String::new();
        write!(
            line,
            "<position name=\"{}\" joint=\"{}\" kp=\"{}\" ctrlrange=\"0 {}\"/>",
            a.name,
            a.joints[0],
            // Scaled by the carriages driven, so every servo has the same time constant.
            num(n.kp * a.joints.len() as f64),
            num(a.stroke)
        )
        .expect("writing to a String");
        o.line(&line);
    }
    o.close("actuator");
}
