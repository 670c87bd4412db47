//! The metric against cases with known answers and against an independent facet
//! enumeration.

use deltahands_grasp::metric::{
    facet_distance, primitive_wrenches, quality, Contact, MetricParams,
};
use nalgebra::{SMatrix, SVector, Vector3};

const R: f64 = 0.03;

/// A contact on a sphere of radius R about the origin at the unit direction `d`.
fn on_sphere(d: Vector3<f64>) -> Contact {
    let d = d.normalize();
    Contact {
        point: d * R,
        normal: -d,
    }
}

fn equator(deg: f64) -> Contact {
    let a = deg.to_radians();
    on_sphere(Vector3::new(a.cos(), a.sin(), 0.0))
}

fn params(cone_edges: usize) -> MetricParams {
    MetricParams {
        mu: 0.5,
        cone_edges,
    }
}

#[test]
fn antipodal_pair_is_not_force_closure() {
    // The two contacts cannot resist a torque about the line through them.
    let g = [equator(0.0), equator(180.0)];
    let q = quality(&g, &Vector3::zeros(), R, &params(8));
    assert!(!q.force_closure);
    assert_eq!(q.epsilon, 0.0);
}

#[test]
fn three_and_four_spread_contacts_are_force_closure() {
    let three = [equator(0.0), equator(120.0), equator(240.0)];
    let q3 = quality(&three, &Vector3::zeros(), R, &params(8));
    assert!(q3.force_closure && q3.epsilon > 0.01, "{q3:?}");
    // A box of half extents (20, 30, 40) mm squeezed on two opposite faces, two
    // contacts each, spread along y.
    let h = Vector3::new(0.02, 0.03, 0.04);
    let four: Vec<Contact> = [(1.0, 0.02), (1.0, -0.02), (-1.0, 0.02), (-1.0, -0.02)]
        .iter()
        .map(|&(s, y)| Contact {
            point: Vector3::new(s * h.x, y, 0.0),
            normal: Vector3::new(-s, 0.0, 0.0),
        })
        .collect();
    let q4 = quality(&four, &Vector3::zeros(), h.norm(), &params(8));
    assert!(q4.force_closure && q4.epsilon > 0.01, "{q4:?}");
}

#[test]
fn contacts_on_one_face_are_not_force_closure() {
    // Four contacts on the top face of a box all push down: nothing pulls it up.
    let g: Vec<Contact> = [(0.01, 0.01), (-0.01, 0.01), (0.01, -0.01), (-0.01, -0.01)]
        .iter()
        .map(|&(x, y)| Contact {
            point: Vector3::new(x, y, 0.02),
            normal: -Vector3::z(),
        })
        .collect();
    let q = quality(&g, &Vector3::zeros(), 0.03, &params(8));
    assert_eq!((q.force_closure, q.epsilon), (false, 0.0));
}

#[test]
fn degenerate_sets_give_no_closure_without_error() {
    let z = Vector3::zeros();
    assert!(!quality(&[], &z, R, &params(8)).force_closure);
    assert!(!quality(&[equator(0.0)], &z, R, &params(8)).force_closure);
    // Frictionless contacts: one wrench each, never 7 affinely independent ones.
    let frictionless = MetricParams {
        mu: 0.0,
        cone_edges: 8,
    };
    let four = [equator(0.0), equator(90.0), equator(180.0), equator(270.0)];
    assert!(!quality(&four, &z, R, &frictionless).force_closure);
    // Four contacts at one point: their wrenches lie in a plane of R^6.
    let same_point = [equator(0.0); 4];
    assert!(!quality(&same_point, &z, R, &params(8)).force_closure);
}

/// Epsilon by brute force: every 6 of the wrenches span a hyperplane `a . x = 1`; it is a
/// facet's when no wrench lies beyond it, and the origin's distance to it is `1 / |a|`.
fn brute_force_epsilon(w: &[[f64; 6]]) -> f64 {
    let n = w.len();
    let mut best = f64::INFINITY;
    let mut idx = [0usize; 6];
    fn next(idx: &mut [usize; 6], n: usize) -> bool {
        let mut i = 5;
        loop {
            if idx[i] < n - 6 + i {
                idx[i] += 1;
                for j in i + 1..6 {
                    idx[j] = idx[j - 1] + 1;
                }
                return true;
            }
            if i == 0 {
                return false;
            }
            i -= 1;
        }
    }
    for (i, v) in idx.iter_mut().enumerate() {
        *v = i;
    }
    loop {
        let m = SMatrix::<f64, 6, 6>::from_fn(|r, c| w[idx[r]][c]);
        if let Some(a) = m.lu().solve(&SVector::<f64, 6>::repeat(1.0)) {
            if a.iter().all(|v| v.is_finite())
                && w.iter()
                    .all(|p| a.dot(&SVector::<f64, 6>::from_column_slice(p)) <= 1.0 + 1e-9)
            {
                best = best.min(1.0 / a.norm());
            }
        }
        if !next(&mut idx, n) {
            break;
        }
    }
    best
}

#[test]
fn epsilon_matches_an_independent_facet_enumeration() {
    let grasps = [
        vec![equator(0.0), equator(120.0), equator(240.0)],
        vec![
            on_sphere(Vector3::new(1.0, 0.2, 0.3)),
            on_sphere(Vector3::new(-0.4, 1.0, -0.2)),
            on_sphere(Vector3::new(-0.7, -0.8, 0.1)),
            on_sphere(Vector3::new(0.1, -0.2, -1.0)),
        ],
    ];
    for g in &grasps {
        let p = params(4);
        let w = primitive_wrenches(g, &Vector3::zeros(), R, &p);
        let q = quality(g, &Vector3::zeros(), R, &p);
        let e = brute_force_epsilon(&w);
        assert!(q.force_closure);
        assert!(
            (q.epsilon - e).abs() < 1e-9,
            "qhull {} brute force {e}",
            q.epsilon
        );
    }
}

#[test]
fn epsilon_does_not_depend_on_contact_order() {
    let g = vec![
        on_sphere(Vector3::new(1.0, 0.1, 0.2)),
        on_sphere(Vector3::new(-0.3, 1.0, 0.0)),
        on_sphere(Vector3::new(-0.8, -0.7, 0.3)),
        on_sphere(Vector3::new(0.2, -1.0, -0.4)),
    ];
    let c = Vector3::new(0.001, -0.002, 0.0);
    let base = quality(&g, &c, R, &params(8));
    assert!(base.force_closure);
    for perm in [[3, 2, 1, 0], [1, 3, 0, 2], [2, 0, 3, 1]] {
        let h: Vec<Contact> = perm.iter().map(|&i| g[i]).collect();
        let q = quality(&h, &c, R, &params(8));
        assert_eq!(q.force_closure, base.force_closure);
        assert!(
            (q.epsilon - base.epsilon).abs() < 1e-12,
            "{q:?} vs {base:?}"
        );
    }
}

#[test]
fn epsilon_grows_and_converges_as_the_cone_refines() {
    // Nested edge sets: the 8 edges are among the 16, the 16 among the 64, so each hull
    // contains the last and epsilon cannot fall.
    let g = [equator(10.0), equator(130.0), equator(250.0)];
    let e: Vec<f64> = [8, 16, 64]
        .iter()
        .map(|&m| quality(&g, &Vector3::zeros(), R, &params(m)).epsilon)
        .collect();
    assert!(
        e[0] > 0.0 && e[0] <= e[1] + 1e-12 && e[1] <= e[2] + 1e-12,
        "{e:?}"
    );
    // A polygon of m edges inscribed in the cone loses O(1/m^2): from 16 to 64 edges
    // epsilon moves far less than from 8 to 16, and by under 3%.
    assert!(e[2] - e[1] < 0.5 * (e[1] - e[0]), "{e:?}");
    assert!((e[2] - e[1]) / e[2] < 0.03, "{e:?}");
}

#[test]
fn qhull_with_and_without_premerging_agree() {
    // The metric runs qhull without pre-merging for speed; the distances must be those
    // of the default, merging run.
    let mut s: u64 = 0x1234_5678;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s as f64 / u64::MAX as f64 - 0.5
    };
    let symmetric = [equator(0.0), equator(90.0), equator(180.0), equator(270.0)];
    let mut checked = 0;
    for k in 0..12 {
        let g: Vec<Contact> = if k == 0 {
            symmetric.to_vec()
        } else {
            (0..4)
                .map(|i| {
                    let a = (45.0 + 90.0 * i as f64).to_radians() + 0.4 * rnd();
                    on_sphere(Vector3::new(a.cos(), a.sin(), 0.6 * rnd()))
                })
                .collect()
        };
        let w = primitive_wrenches(&g, &Vector3::zeros(), R, &params(8));
        let (a, b) = (facet_distance(&w, false), facet_distance(&w, true));
        if let (Some(a), Some(b)) = (a, b) {
            assert!((a - b).abs() < 1e-9, "grasp {k}: {a} vs {b}");
            checked += 1;
        }
    }
    assert_eq!(checked, 12);
}
