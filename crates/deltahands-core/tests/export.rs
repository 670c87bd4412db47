//! The MJCF and URDF exports: well-formed, named as documented, and the URDF tree plus
//! its sidecar reproduce the closed-form FK once the loops are closed numerically.
//! (The MJCF's kinematics are checked in MuJoCo by `tests/test_export_mujoco.py`.)

use std::collections::HashMap;

use deltahands_core::{preset, preset_hand, Base, Error, Hand, HandSpec, PRESETS};
use nalgebra::{DMatrix, DVector, Isometry3, Translation3, UnitQuaternion, Vector3};

/// A non-paper finger geometry on the paper-9 topology: `D_b = 15 mm, D_l = 55 mm`.
fn db15_dl55() -> Hand {
    let mut spec = preset("paper-9").unwrap();
    spec.name = "db15-dl55".into();
    spec.geometry.base_radius = 0.015;
    spec.geometry.link_length = 0.055;
    Hand::new(spec).unwrap()
}

fn hands() -> Vec<Hand> {
    let mut v: Vec<Hand> = PRESETS.iter().map(|n| preset_hand(n).unwrap()).collect();
    v.push(db15_dl55());
    v
}

#[test]
fn mjcf_is_well_formed_and_uses_the_documented_names() {
    for hand in hands() {
        for base in [Base::Fixed, Base::Free] {
            let xml = hand.to_mjcf(base);
            let doc = roxmltree::Document::parse(&xml)
                .unwrap_or_else(|e| panic!("{}: {e}", hand.spec().name));
            let named = |tag: &str| -> Vec<String> {
                doc.descendants()
                    .filter(|n| n.has_tag_name(tag))
                    .filter_map(|n| n.attribute("name").map(str::to_string))
                    .collect()
            };
            let bodies = named("body");
            let geoms = named("geom");
            assert!(bodies.contains(&"palm".to_string()));
            for k in 0..hand.num_fingers() {
                assert!(bodies.contains(&format!("finger{k}_platform")));
                assert!(geoms.contains(&format!("finger{k}_tip")));
            }
            let positions: Vec<_> = doc
                .descendants()
                .filter(|n| n.has_tag_name("position"))
                .collect();
            assert_eq!(positions.len(), hand.num_actuators());
            for (j, a) in positions.iter().enumerate() {
                assert_eq!(a.attribute("name"), Some(format!("actuator{j}").as_str()));
                let range: Vec<f64> = a
                    .attribute("ctrlrange")
                    .unwrap()
                    .split(' ')
                    .map(|x| x.parse().unwrap())
                    .collect();
                assert_eq!(range, vec![0.0, hand.actuator_stroke()[j]]);
            }
            let connects = doc
                .descendants()
                .filter(|n| n.has_tag_name("connect"))
                .count();
            assert_eq!(connects, 5 * hand.num_fingers());
            // One joint equality per carriage beyond the first of each actuator.
            let couplings = doc
                .descendants()
                .filter(|n| n.has_tag_name("joint") && n.attribute("joint1").is_some())
                .count();
            assert_eq!(couplings, 3 * hand.num_fingers() - hand.num_actuators());
            let free = doc.descendants().any(|n| n.has_tag_name("freejoint"));
            assert_eq!(free, base == Base::Free);
        }
    }
}

#[test]
fn the_spec_level_export_validates_first() {
    let mut spec = preset("paper-9").unwrap();
    spec.geometry.link_length = 0.01;
    assert!(matches!(spec.to_mjcf(Base::Fixed), Err(Error::Config(_))));
    assert!(matches!(spec.to_urdf(Base::Fixed), Err(Error::Config(_))));
    let err = Base::from_name("floating").unwrap_err().to_string();
    assert!(err.contains("base") && err.contains("fixed, free"), "{err}");
}

#[test]
fn a_hand_name_with_markup_is_escaped() {
    let mut spec: HandSpec = preset("one-finger").unwrap();
    spec.name = "<my & \"hand\">".into();
    let xml = spec.to_mjcf(Base::Fixed).unwrap();
    roxmltree::Document::parse(&xml).unwrap();
    let urdf = spec.to_urdf(Base::Fixed).unwrap().urdf;
    assert_eq!(
        urdf_rs::read_from_string(&urdf).unwrap().name,
        "<my & \"hand\">"
    );
}

/// The URDF tree as parsed by urdf-rs, with forward kinematics over named joint values.
struct Tree {
    robot: urdf_rs::Robot,
    /// Joint index by child link.
    parent_joint: HashMap<String, usize>,
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

impl Tree {
    fn parse(urdf: &str) -> Tree {
        let robot = urdf_rs::read_from_string(urdf).expect("urdf-rs parses the export");
        let parent_joint = robot
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.child.link.clone(), i))
            .collect();
        Tree {
            robot,
            parent_joint,
        }
    }

    /// Pose of `link` relative to `palm`; joints missing from `q` are at 0, and a mimic
    /// joint follows its master.
    fn in_palm(&self, link: &str, q: &HashMap<String, f64>) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        let mut at = link.to_string();
        while at != "palm" {
            let j = &self.robot.joints[self.parent_joint[&at]];
            let value = match &j.mimic {
                Some(m) => {
                    q.get(&m.joint).copied().unwrap_or(0.0) * m.multiplier.unwrap_or(1.0)
                        + m.offset.unwrap_or(0.0)
                }
                None => q.get(&j.name).copied().unwrap_or(0.0),
            };
            let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
            let motion = match j.joint_type {
                urdf_rs::JointType::Revolute => Isometry3::rotation(axis * value),
                urdf_rs::JointType::Prismatic => {
                    Isometry3::translation(axis.x * value, axis.y * value, axis.z * value)
                }
                urdf_rs::JointType::Fixed => Isometry3::identity(),
                ref other => panic!("unexpected joint type {other:?}"),
            };
            t = pose(&j.origin) * motion * t;
            at = j.parent.link.clone();
        }
        t
    }
}

fn point(v: &serde_json::Value) -> Vector3<f64> {
    let a: Vec<f64> = serde_json::from_value(v.clone()).unwrap();
    Vector3::new(a[0], a[1], a[2])
}

/// Close finger k's loops for the carriages in `q` by Gauss-Newton over the finger's
/// passive revolute joints; returns the largest closure residual, m.
fn close_loops(
    tree: &Tree,
    sidecar: &serde_json::Value,
    k: usize,
    q: &mut HashMap<String, f64>,
) -> f64 {
    let prefix = format!("finger{k}_");
    let passive: Vec<String> = tree
        .robot
        .joints
        .iter()
        .filter(|j| {
            j.name.starts_with(&prefix) && matches!(j.joint_type, urdf_rs::JointType::Revolute)
        })
        .map(|j| j.name.clone())
        .collect();
    let loops: Vec<&serde_json::Value> = sidecar["loops"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["child_link"].as_str().unwrap().starts_with(&prefix))
        .collect();
    assert_eq!(loops.len(), 5);
    let residual = |q: &HashMap<String, f64>| -> DVector<f64> {
        let mut r = DVector::zeros(3 * loops.len());
        for (i, c) in loops.iter().enumerate() {
            let a = tree.in_palm(c["parent_link"].as_str().unwrap(), q)
                * nalgebra::Point3::from(point(&c["parent_point"]));
            let b = tree.in_palm(c["child_link"].as_str().unwrap(), q)
                * nalgebra::Point3::from(point(&c["child_point"]));
            r.fixed_rows_mut::<3>(3 * i).copy_from(&(a - b));
        }
        r
    };
    for _ in 0..30 {
        let r0 = residual(q);
        if r0.amax() < 1e-13 {
            break;
        }
        let mut jac = DMatrix::zeros(r0.len(), passive.len());
        for (c, name) in passive.iter().enumerate() {
            let h = 1e-7;
            let base = q.get(name).copied().unwrap_or(0.0);
            q.insert(name.clone(), base + h);
            jac.set_column(c, &((residual(q) - &r0) / h));
            q.insert(name.clone(), base);
        }
        // The closures are redundant (rank 12 of 15 rows): least squares by SVD.
        let step = jac.svd(true, true).solve(&(-&r0), 1e-9).unwrap();
        for (c, name) in passive.iter().enumerate() {
            *q.entry(name.clone()).or_insert(0.0) += step[c];
        }
    }
    residual(q).amax()
}

#[test]
fn the_urdf_tree_and_sidecar_reproduce_the_fk_with_the_loops_closed() {
    for hand in [
        preset_hand("paper-9").unwrap(),
        preset_hand("three-finger").unwrap(),
        db15_dl55(),
    ] {
        let model = hand.to_urdf(Base::Fixed);
        let tree = Tree::parse(&model.urdf);
        let sidecar: serde_json::Value = serde_json::from_str(&model.loops_json).unwrap();
        assert_eq!(sidecar["format"], "deltahands-urdf-loops");
        let m = hand.num_actuators();
        let s = hand.actuator_stroke();
        let poses: Vec<Vec<f64>> = vec![
            vec![0.0; m],
            (0..m).map(|j| s[j]).collect(),
            (0..m)
                .map(|j| s[j] * ((j * 7 + 3) % 11) as f64 / 10.0)
                .collect(),
            (0..m)
                .map(|j| s[j] * ((j * 5 + 1) % 9) as f64 / 8.0)
                .collect(),
        ];
        for a in poses {
            // Each actuator's own carriage only: the others follow through <mimic>.
            let mut q: HashMap<String, f64> = HashMap::new();
            for (j, act) in sidecar["actuators"].as_array().unwrap().iter().enumerate() {
                q.insert(act["joints"][0].as_str().unwrap().to_string(), a[j]);
            }
            let fk = hand.fk(&a).unwrap();
            for (k, expected) in fk.iter().enumerate() {
                let res = close_loops(&tree, &sidecar, k, &mut q);
                assert!(
                    res < 1e-10,
                    "{} finger {k}: loops left open by {res} m",
                    hand.spec().name
                );
                let p = tree.in_palm(&format!("finger{k}_platform"), &q);
                let err = (p.translation.vector - expected).norm();
                assert!(
                    err < 1e-9,
                    "{} finger {k} at {a:?}: {err} m from the FK",
                    hand.spec().name
                );
                // The parallelograms keep the platform parallel to the palm.
                let finger = UnitQuaternion::from_matrix(&hand.frames()[k].rotation);
                assert!(p.rotation.angle_to(&finger) < 1e-8);
            }
        }
    }
}

#[test]
fn urdf_couplings_are_mimics_and_the_mount_is_the_fixed_joint() {
    let hand = preset_hand("paper-5").unwrap();
    let model = hand.to_urdf(Base::Fixed);
    let robot = urdf_rs::read_from_string(&model.urdf).unwrap();
    let mimics = robot.joints.iter().filter(|j| j.mimic.is_some()).count();
    assert_eq!(mimics, 12 - 5);
    let mount = robot.joints.iter().find(|j| j.name == "mount").unwrap();
    assert_eq!(mount.parent.link, "world");
    assert!((mount.origin.xyz[2] - hand.spec().mount.position[2]).abs() < 1e-12);
    let free = urdf_rs::read_from_string(&hand.to_urdf(Base::Free).urdf).unwrap();
    assert!(free.links.iter().all(|l| l.name != "world"));
    for l in &robot.links {
        if l.name != "world" {
            assert!(l.inertial.mass.value > 0.0, "{} has no mass", l.name);
        }
    }
}
