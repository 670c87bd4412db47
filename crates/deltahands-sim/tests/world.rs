use deltahands_core::{preset_hand, Error};
use deltahands_sim::scenes::{cube_world, pinch_and_lift, CubeSpec};
use deltahands_sim::{ObjectSpec, PhysicsParams, SceneSpec, Shape, TableSpec, World};

#[test]
fn tip_forces_carry_the_held_cube() {
    // Friction is part of the reported force: in a still grasp the tips' vertical forces
    // add up to the cube's weight (the cube pulls each tip down).
    let c = CubeSpec::default();
    let mut w = cube_world(preset_hand("paper-9").unwrap(), c, PhysicsParams::default()).unwrap();
    pinch_and_lift(&mut w, c, 0.01);
    w.steps(50);
    let down: f64 = (0..4).map(|k| -w.tip_force(k).z).sum();
    let weight = c.mass * 9.81;
    assert!(
        (down - weight).abs() < 0.15 * weight,
        "tips feel {down:.3} N down, cube weighs {weight:.3} N"
    );
    // And they squeeze: each tip is pushed outward, away from the cube centre.
    for k in 0..4 {
        let f = w.tip_force(k);
        let r = w.tip_position(k) - w.object_pose(0).translation.vector;
        assert!(f.xy().dot(&r.xy()) > 0.0, "tip {k}: {f:?}");
    }
    for k in 0..4 {
        assert!(
            w.deflection(k).norm() > 0.001,
            "the squeeze deflects tip {k}"
        );
    }
}

fn field_errors(scene: SceneSpec, params: PhysicsParams) -> Vec<String> {
    match World::new(preset_hand("paper-9").unwrap(), &scene, params) {
        Err(Error::Config(p)) => p.into_iter().map(|p| p.field).collect(),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("expected an error"),
    }
}

#[test]
fn bad_scene_input_names_the_field() {
    let obj = |shape, mass: f64, friction: f64| ObjectSpec {
        shape,
        mass,
        friction,
        position: [0.0, 0.0, 0.1],
        rpy: [0.0; 3],
        fixed: false,
        kinematic: false,
    };
    let scene = SceneSpec {
        table: Some(TableSpec {
            height: 0.0,
            friction: -1.0,
        }),
        objects: vec![
            obj(
                Shape::Box {
                    half_extents: [0.01, -0.01, 0.01],
                },
                0.03,
                0.5,
            ),
            obj(Shape::Sphere { radius: 0.01 }, 0.0, 0.5),
            obj(
                Shape::Cylinder {
                    radius: 0.01,
                    half_height: f64::NAN,
                },
                0.03,
                0.5,
            ),
            obj(
                Shape::Capsule {
                    radius: 0.01,
                    half_height: 0.01,
                },
                0.03,
                f64::INFINITY,
            ),
            obj(
                Shape::ConvexHull {
                    points: vec![[0.0; 3]; 2],
                },
                0.03,
                0.5,
            ),
        ],
        thread: None,
    };
    let fields = field_errors(scene, PhysicsParams::default());
    for f in [
        "table.friction",
        "objects[0].shape.half_extents[1]",
        "objects[1].mass",
        "objects[2].shape.half_height",
        "objects[3].friction",
        "objects[4].shape.points",
    ] {
        assert!(fields.iter().any(|x| x == f), "{f} missing from {fields:?}");
    }
    let mut p = PhysicsParams::default();
    p.schedule.dt = 0.0;
    p.compliance.k_axial = -1.0;
    p.schedule.solver_iterations = 0;
    let fields = field_errors(SceneSpec::default(), p);
    for f in [
        "schedule.dt",
        "compliance.k_axial",
        "schedule.solver_iterations",
    ] {
        assert!(fields.iter().any(|x| x == f), "{f} missing from {fields:?}");
    }
    // Coplanar hull points are caught when the shape is built.
    let flat = SceneSpec {
        table: None,
        objects: vec![obj(
            Shape::ConvexHull {
                points: vec![
                    [0.0, 0.0, 0.0],
                    [0.01, 0.0, 0.0],
                    [0.0, 0.01, 0.0],
                    [0.01, 0.01, 0.0],
                ],
            },
            0.03,
            0.5,
        )],
        thread: None,
    };
    assert!(World::new(
        preset_hand("paper-9").unwrap(),
        &flat,
        PhysicsParams::default()
    )
    .is_err());
}

#[test]
fn every_shape_builds_and_falls_onto_the_table() {
    let shapes = [
        Shape::Box {
            half_extents: [0.01, 0.015, 0.01],
        },
        Shape::Sphere { radius: 0.01 },
        Shape::Cylinder {
            radius: 0.01,
            half_height: 0.01,
        },
        Shape::Capsule {
            radius: 0.008,
            half_height: 0.01,
        },
        Shape::ConvexHull {
            points: vec![
                [0.0, 0.0, 0.0],
                [0.02, 0.0, 0.0],
                [0.0, 0.02, 0.0],
                [0.0, 0.0, 0.02],
            ],
        },
    ];
    for shape in shapes {
        let scene = SceneSpec {
            table: Some(TableSpec::default()),
            objects: vec![ObjectSpec {
                shape: shape.clone(),
                mass: 0.02,
                friction: 0.6,
                position: [0.08, 0.0, 0.05],
                rpy: [0.0; 3],
                fixed: false,
                kinematic: false,
            }],
            thread: None,
        };
        let mut w = World::new(
            preset_hand("paper-9").unwrap(),
            &scene,
            PhysicsParams::default(),
        )
        .unwrap();
        w.steps(200);
        let z = w.object_pose(0).translation.z;
        assert!(z > -0.001 && z < 0.03, "{shape:?} ended at z = {z}");
        assert!(w.physics_error().is_none());
    }
}

#[test]
fn an_injected_fault_is_reported_not_propagated() {
    let mut w = cube_world(
        preset_hand("paper-9").unwrap(),
        CubeSpec::default(),
        PhysicsParams::default(),
    )
    .unwrap();
    w.inject_fault();
    w.steps(5);
    assert!(w.physics_error().is_some());
}

#[test]
fn actuators_respect_their_speed_limit() {
    let mut w = cube_world(
        preset_hand("paper-9").unwrap(),
        CubeSpec::default(),
        PhysicsParams::default(),
    )
    .unwrap();
    let start = w.actuator_positions();
    w.set_actuator_targets(&[0.02; 9]);
    w.steps(10); // 0.1 s at 15 mm/s: at most 1.5 mm
    for (a, b) in w.actuator_positions().iter().zip(&start) {
        assert!(a - b <= 0.0015 + 1e-12);
    }
    w.steps(200);
    assert!(w
        .actuator_positions()
        .iter()
        .all(|a| (a - 0.02).abs() < 1e-12));
}

#[test]
fn a_fingertip_dragged_sideways_stops_at_max_deflection_and_springs_back() {
    // 10 N sideways is four times the buckling force: the legs give way and, without the
    // hard stop, nothing would keep the tip near its finger.
    let mut w = cube_world(
        preset_hand("paper-9").unwrap(),
        CubeSpec::default(),
        PhysicsParams::default(),
    )
    .unwrap();
    let up = nalgebra::Translation3::new(0.0, 0.0, 0.1) * w.palm_pose();
    w.place_palm(up);
    w.steps(20);
    let max = w.params().compliance.max_deflection;
    let mut widest: f64 = 0.0;
    for _ in 0..100 {
        w.push_tip(0, nalgebra::Vector3::new(10.0, 0.0, 0.0));
        w.step();
        let d = w.deflection(0);
        widest = widest.max(d.x.abs()).max(d.y.abs());
        // rapier keeps positions in f32: a micrometre of slack.
        assert!(d.x.abs() <= max + 1e-6 && d.y.abs() <= max + 1e-6, "{d:?}");
    }
    assert!(
        widest > 0.9 * max,
        "the push reached {:.1} mm",
        widest * 1e3
    );
    assert!(w.hard_stops() > 0);
    w.steps(100);
    assert!(w.deflection(0).norm() < 0.002, "{:?}", w.deflection(0));
    assert!(w.physics_error().is_none());
}
