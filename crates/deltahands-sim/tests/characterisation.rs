//! The paper's force characterisation (section IV-B) at the paper geometry, on the full
//! 5 x 5 x 5 grid (it takes well under a second with optimisation).

use deltahands_sim::experiments::{r_squared, Push, Rig, DIRECTIONS};

const PAPER_NORMAL: f64 = 5.32;
const PAPER_LATERAL: [f64; 4] = [0.61, 0.59, 0.76, 0.67];

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

fn inner(p: &Push) -> bool {
    p.actuation.iter().all(|&a| a > 0.002 && a < 0.014)
}

#[test]
fn force_profile_matches_the_paper() {
    let rig = Rig::paper();
    let prof = rig.force_profile(5).unwrap();
    assert_eq!(prof.len(), 125 * 5);
    let avg = |d: usize| mean(prof.iter().filter(|p| p.direction == d).map(|p| p.force));
    let normal = avg(0);
    assert!(
        (normal - PAPER_NORMAL).abs() / PAPER_NORMAL < 0.25,
        "normal average {normal:.2} N"
    );
    for (i, paper) in PAPER_LATERAL.iter().enumerate() {
        let lat = avg(i + 1);
        assert!(
            (lat - paper).abs() / paper < 0.25,
            "{} average {lat:.2} N vs {paper}",
            DIRECTIONS[i + 1].0
        );
    }
}

#[test]
fn centre_is_stronger_than_boundary_normal_and_lateral() {
    let prof = Rig::paper().force_profile(5).unwrap();
    let split = |d: usize| {
        let c = mean(
            prof.iter()
                .filter(|p| p.direction == d && inner(p))
                .map(|p| p.force),
        );
        let b = mean(
            prof.iter()
                .filter(|p| p.direction == d && !inner(p))
                .map(|p| p.force),
        );
        (c, b)
    };
    let (c, b) = split(0);
    assert!(c > 1.2 * b, "normal: centre {c:.2} N, boundary {b:.2} N");
    for (d, (name, _)) in DIRECTIONS.iter().enumerate().skip(1) {
        let (c, b) = split(d);
        assert!(c > 1.2 * b, "{name}: centre {c:.2} N, boundary {b:.2} N");
    }
}

#[test]
fn buckling_forces_lie_between_1_and_3_newtons() {
    let rig = Rig::paper();
    for p in rig.buckling_points() {
        let f = rig.max_lateral_force(&p).unwrap();
        assert!(
            (1.0..=3.0).contains(&f),
            "at y = {:.1} mm: {f:.2} N",
            p.y * 1e3
        );
    }
}

#[test]
fn lateral_force_is_linear_in_actuation_distance_below_buckling() {
    let rig = Rig::paper();
    let d = [0.0025, 0.005, 0.0075, 0.010, 0.0125, 0.015];
    let f = rig.lateral_vs_distance(&d).unwrap();
    let limit = rig.params.compliance.buckling_force;
    let (x, y): (Vec<f64>, Vec<f64>) = d
        .iter()
        .zip(&f)
        .filter(|(_, f)| **f < 0.9 * limit)
        .map(|(a, b)| (*a, *b))
        .unzip();
    assert!(x.len() >= 4, "too few points below buckling: {f:?}");
    let (slope, r2) = r_squared(&x, &y);
    assert!(
        slope > 0.0 && r2 > 0.95,
        "slope {slope}, R^2 {r2}, forces {f:?}"
    );
}

#[test]
fn other_geometries_follow_the_papers_trends() {
    use deltahands_core::DeltaGeometry;
    use deltahands_sim::experiments::workspace_size;
    // Larger base radius: stiffer sideways; longer links: softer sideways, larger workspace.
    let slope = |db: f64, dl: f64| {
        let g = DeltaGeometry {
            base_radius: db,
            link_length: dl,
            ..DeltaGeometry::PAPER
        };
        let rig = Rig::new(g, Default::default()).unwrap();
        let f = rig.lateral_vs_distance(&[0.0025, 0.005]).unwrap();
        (f[1] - f[0]) / 0.0025
    };
    let s15 = slope(0.015, 0.045);
    let s20 = slope(0.020, 0.045);
    let s25 = slope(0.025, 0.045);
    assert!(s15 < s20 && s20 < s25, "slopes {s15} {s20} {s25}");
    let s55 = slope(0.020, 0.055);
    assert!(s55 < s20);
    let w = |db: f64, dl: f64| {
        let s = workspace_size(
            &DeltaGeometry {
                base_radius: db,
                link_length: dl,
                ..DeltaGeometry::PAPER
            },
            21,
        );
        s.x * s.y * s.z
    };
    assert!(w(0.015, 0.045) > w(0.020, 0.045) && w(0.020, 0.055) > w(0.020, 0.045));
}
