//! The MJCF and URDF exports: well-formed XML, named as documented, couplings and masses.
//! Their kinematics are checked elsewhere: the MJCF in MuJoCo (`tests/test_export_mujoco.py`),
//! the URDF tree plus its sidecar through PyBullet's URDF parser with the loops closed
//! numerically (`tests/test_export.py`).

use deltahands_core::{preset, preset_hand, Base, Error, Hand, HandSpec, PRESETS};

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
    let doc = roxmltree::Document::parse(&urdf).unwrap();
    assert_eq!(
        doc.root_element().attribute("name"),
        Some("<my & \"hand\">")
    );
}

#[test]
fn urdf_couplings_are_mimics_and_the_mount_is_the_fixed_joint() {
    let hand = preset_hand("paper-5").unwrap();
    let model = hand.to_urdf(Base::Fixed);
    let doc = roxmltree::Document::parse(&model.urdf).unwrap();
    let joints: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("joint"))
        .collect();
    let mimics = joints
        .iter()
        .filter(|j| j.children().any(|c| c.has_tag_name("mimic")))
        .count();
    assert_eq!(mimics, 12 - 5);
    let mount = joints
        .iter()
        .find(|j| j.attribute("name") == Some("mount"))
        .unwrap();
    let parent = mount.children().find(|c| c.has_tag_name("parent")).unwrap();
    assert_eq!(parent.attribute("link"), Some("world"));
    // Every link but the world has a positive mass.
    for l in doc.descendants().filter(|n| n.has_tag_name("link")) {
        if l.attribute("name") == Some("world") {
            continue;
        }
        let mass: f64 = l
            .descendants()
            .find(|n| n.has_tag_name("mass"))
            .and_then(|m| m.attribute("value"))
            .unwrap_or_else(|| panic!("{:?} has no mass", l.attribute("name")))
            .parse()
            .unwrap();
        assert!(mass > 0.0);
    }
    let free = hand.to_urdf(Base::Free).urdf;
    assert!(!free.contains("<link name=\"world\"/>"));
    let sidecar: serde_json::Value = serde_json::from_str(&model.loops_json).unwrap();
    assert_eq!(sidecar["loops"].as_array().unwrap().len(), 5 * 4);
    assert_eq!(sidecar["root_link"], "world");
}
