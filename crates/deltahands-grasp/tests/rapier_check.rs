//! The geometric contact model against the simulator: the same sampled grasps closed
//! onto the fixed object in a rapier world, their fingertips left to settle, and the
//! contacts read from where the tips came to rest.

use deltahands_core::preset_hand;
use deltahands_grasp::metric::quality;
use deltahands_grasp::sampling::{sample, Sample};
use deltahands_grasp::{palm_poses, ycb, Contact, GraspHand, GraspObject, SamplingParams};
use deltahands_sim::{ObjectSpec, PhysicsParams, SceneSpec, Shape, TableSpec, World};

/// The scene shape of an object made of one primitive, centred on its centre of mass.
fn scene_shape(id: &str) -> Shape {
    match id {
        "013_apple" => Shape::Sphere { radius: 0.0375 },
        "005_tomato_soup_can" => Shape::Cylinder {
            radius: 0.033,
            half_height: 0.0505,
        },
        "077_rubiks_cube" => Shape::Box {
            half_extents: [0.0285; 3],
        },
        _ => unreachable!("only single primitives here"),
    }
}

/// Settled contacts: each tip whose sphere rests within `tol` of the object.
fn settle(
    hand: &GraspHand,
    obj: &GraspObject,
    palm: nalgebra::Isometry3<f64>,
    open: &[f64],
    s: &Sample,
    tol: f64,
) -> Vec<Option<Contact>> {
    let scene = SceneSpec {
        table: Some(TableSpec::default()),
        objects: vec![ObjectSpec {
            shape: scene_shape(obj.id),
            mass: obj.mass,
            friction: 0.5,
            position: obj.center.into(),
            rpy: [0.0; 3],
            fixed: true,
            kinematic: false,
        }],
        thread: None,
    };
    let mut w = World::new(hand.hand.clone(), &scene, PhysicsParams::default()).unwrap();
    w.place_palm(palm);
    w.place_actuators(open);
    w.set_actuator_targets(&s.actuators);
    // The actuators travel at most 20 mm at 15 mm/s; 2 s closes and settles them.
    w.steps(200);
    assert!(w.physics_error().is_none());
    let r = hand.hand.spec().tip.radius;
    (0..hand.hand.num_fingers())
        .map(|k| {
            let x = w.tip_position(k);
            let n = obj.nearest(&x);
            (n.distance - r <= tol).then(|| Contact {
                point: n.point,
                normal: (n.point - x).normalize(),
            })
        })
        .collect()
}

#[test]
fn geometric_contacts_match_settled_simulated_grasps() {
    let params = SamplingParams::default();
    let (mut tips, mut same_set, mut only_geometric, mut only_sim) = (0, 0, 0, 0);
    let (mut point_err, mut angle_err) = (Vec::new(), Vec::new());
    let (mut grasps, mut same_fc, mut eps_err) = (0, 0, Vec::new());
    for id in ["013_apple", "005_tomato_soup_can", "077_rubiks_cube"] {
        let obj = ycb(id).unwrap();
        for name in ["paper-5", "paper-9"] {
            let hand = GraspHand::new(name, preset_hand(name).unwrap(), "actuators").unwrap();
            let poses = palm_poses(&hand, &obj, &params);
            let open = hand
                .hand
                .ik(&deltahands_core::Synergy::by_name("circle", &hand.hand)
                    .unwrap()
                    .targets_unchecked(&[1.0, 0.0, 0.0]))
                .unwrap()
                .actuators;
            for i in (0..400).step_by(37) {
                let s = sample(&hand, &obj, &poses, &params, 0, i);
                let sim = settle(
                    &hand,
                    &obj,
                    poses[s.pose].palm,
                    &open,
                    &s,
                    params.contact_tolerance,
                );
                for (g, m) in s.contacts.iter().zip(&sim) {
                    tips += 1;
                    match (g, m) {
                        (Some(g), Some(m)) => {
                            same_set += 1;
                            point_err.push((g.point - m.point).norm() * 1e3);
                            angle_err.push(g.normal.angle(&m.normal).to_degrees());
                        }
                        (None, None) => same_set += 1,
                        (Some(_), None) => only_geometric += 1,
                        (None, Some(_)) => only_sim += 1,
                    }
                }
                let touching: Vec<Contact> = sim.iter().flatten().copied().collect();
                let q = quality(&touching, &obj.center, obj.rho, &params.metric);
                grasps += 1;
                same_fc += usize::from(q.force_closure == s.quality.force_closure);
                if q.force_closure && s.quality.force_closure {
                    eps_err.push(100.0 * (q.epsilon / s.quality.epsilon - 1.0).abs());
                }
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() - 1])
    };
    let (pm, pw) = median(&mut point_err);
    let (am, aw) = median(&mut angle_err);
    let (em, ew) = median(&mut eps_err);
    println!(
        "{same_set} of {tips} tips agree on contact ({only_geometric} touch only in the \
         geometric model, {only_sim} only in the simulation); contact points {pm:.2} mm apart \
         (median, worst {pw:.1}), normals {am:.1} deg (median, worst {aw:.1}); {same_fc} of \
         {grasps} grasps agree on force closure, their epsilons {em:.1}% apart (median, worst \
         {ew:.0}%)"
    );
    assert!(same_set as f64 >= 0.95 * tips as f64);
    assert!(same_fc as f64 >= 0.95 * grasps as f64);
    assert!(pm < 2.0 && am < 5.0 && em < 10.0);
}
