use deltahands_core::{preset_hand, DeltaGeometry, Workspace, PRESETS};
use nalgebra::Vector3;
use proptest::prelude::*;

fn geometries() -> Vec<DeltaGeometry> {
    let mut out = Vec::new();
    for db in [0.015, 0.020, 0.025] {
        for dl in [0.035, 0.045, 0.055] {
            out.push(DeltaGeometry {
                base_radius: db,
                ee_radius: 0.006,
                link_length: dl,
                stroke: 0.020,
            });
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn ik_of_fk_is_identity(g in 0usize..9, a0 in 0.0..0.020f64, a1 in 0.0..0.020f64, a2 in 0.0..0.020f64) {
        let geo = geometries()[g];
        let a = Vector3::new(a0, a1, a2);
        let p = geo.fk(&a).expect("legs close in stroke");
        let sol = geo.ik(&p);
        prop_assert!(sol.reachable);
        prop_assert!((sol.actuation - a).amax() < 1e-9, "{:?} vs {:?}", sol.actuation, a);
        let back = geo.fk(&sol.actuation).unwrap();
        prop_assert!((back - p).amax() < 1e-9);
    }

    #[test]
    fn fk_of_ik_is_identity_on_random_workspace_points(g in 0usize..9, a0 in 0.0..0.020f64, a1 in 0.0..0.020f64, a2 in 0.0..0.020f64, dx in -1e-3..1e-3f64) {
        // A point of the workspace, moved a little: IK says whether it is in reach, and
        // if it is, FK brings it back.
        let geo = geometries()[g];
        let p = geo.fk(&Vector3::new(a0, a1, a2)).unwrap() + Vector3::new(dx, 0.0, 0.0);
        let sol = geo.ik(&p);
        if sol.reachable {
            let q = geo.fk(&sol.actuation).unwrap();
            prop_assert!((q - p).amax() < 1e-9);
        } else {
            prop_assert!(sol.actuation.iter().any(|&v| !(-1e-12..=0.020 + 1e-12).contains(&v)));
        }
    }

    #[test]
    fn jacobian_matches_finite_differences(g in 0usize..9, a0 in 0.001..0.019f64, a1 in 0.001..0.019f64, a2 in 0.001..0.019f64) {
        let geo = geometries()[g];
        let a = Vector3::new(a0, a1, a2);
        let j = geo.jacobian(&a).unwrap();
        let h = 1e-7;
        for i in 0..3 {
            let mut ap = a; ap[i] += h;
            let mut am = a; am[i] -= h;
            let col = (geo.fk(&ap).unwrap() - geo.fk(&am).unwrap()) / (2.0 * h);
            prop_assert!((col - j.column(i)).amax() < 1e-6, "column {i}: {col:?} vs {:?}", j.column(i));
        }
    }
}

#[test]
fn unreachable_points_are_flagged() {
    let g = DeltaGeometry::PAPER;
    // Too close to the palm, too far, too far sideways.
    for p in [
        Vector3::new(0.0, 0.0, 0.030),
        Vector3::new(0.0, 0.0, 0.070),
        Vector3::new(0.050, 0.0, 0.05),
    ] {
        assert!(!g.ik(&p).reachable, "{p:?}");
    }
}

#[test]
fn paper_finger_workspace_matches_design_reference() {
    let ws = DeltaGeometry::PAPER.workspace_samples(41);
    let e = deltahands_core::Extents::of(&ws).size() * 1e3;
    // The closed-form workspace of D_b = 20, D_e = 6, D_l = 45, s = 20 mm spans about
    // 54 x 57 x 24 mm; the paper reports 25 mm in z.
    assert!((e.x - 54.0).abs() < 1.5, "x extent {} mm", e.x);
    assert!((e.y - 57.0).abs() < 1.5, "y extent {} mm", e.y);
    assert!(e.z >= 24.0 && e.z <= 25.0, "z extent {} mm", e.z);
}

#[test]
fn link_length_sweep_matches_design_reference() {
    for (dl, ex, ey, ez) in [(0.035, 40.0, 42.0, 22.0), (0.055, 67.0, 72.0, 27.0)] {
        let g = DeltaGeometry {
            link_length: dl,
            ..DeltaGeometry::PAPER
        };
        let e = deltahands_core::Extents::of(&g.workspace_samples(41)).size() * 1e3;
        assert!(
            (e.x - ex).abs() < 1.5 && (e.y - ey).abs() < 1.5 && (e.z - ez).abs() < 1.5,
            "D_l = {dl}: {e:?} mm, expected about {ex} x {ey} x {ez}"
        );
    }
}

#[test]
fn paper_hands_span_124_mm_along_the_diagonals() {
    for name in ["paper-12", "paper-9", "paper-5"] {
        let ws = Workspace::sample(&preset_hand(name).unwrap(), 41);
        for d in &ws.direction_extents {
            assert!((d * 1e3 - 124.0).abs() < 1.0, "{name}: {} mm", d * 1e3);
        }
        let z = ws.hand_extents.size().z * 1e3;
        assert!((24.0..=25.0).contains(&z), "{name}: z {z} mm");
    }
}

#[test]
fn hand_fk_ik_round_trip_for_every_preset() {
    for name in PRESETS {
        let hand = preset_hand(name).unwrap();
        let m = hand.num_actuators();
        for s in 0..50 {
            let a: Vec<f64> = (0..m)
                .map(|j| 0.020 * (((s * 31 + j * 17) % 97) as f64 / 96.0))
                .collect();
            let tips = hand.fk(&a).unwrap();
            let ik = hand.ik(&tips).unwrap();
            assert!(ik.reachable.iter().all(|&r| r), "{name}");
            for (x, y) in ik.actuators.iter().zip(&a) {
                assert!((x - y).abs() < 1e-9, "{name}: {x} vs {y}");
            }
        }
    }
}

#[test]
fn inner_leg_faces_the_palm_centre() {
    // Extending only the inner leg pushes each fingertip outward, away from the centre.
    let hand = preset_hand("paper-12").unwrap();
    let zero = vec![0.0; 12];
    let home = hand.fk(&zero).unwrap();
    for k in 0..4 {
        let mut a = zero.clone();
        a[3 * k] = 0.010;
        let p = hand.fk(&a).unwrap()[k];
        let r0 = home[k].xy().norm();
        assert!(
            p.xy().norm() > r0 + 0.002,
            "finger {k}: {} vs {}",
            p.xy().norm(),
            r0
        );
    }
}
