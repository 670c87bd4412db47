//! The XPBD cloth: settles on the table without stretching or passing through it or a
//! fingertip; a pinched corner lifts the cloth, opening releases it, and a pull beyond the
//! friction limit slips out.

use deltahands_sim::cloth::{Cloth, ClothSpec, TipMotion};
use nalgebra::Vector3;

const DT: f64 = 0.01;
const G: f64 = 9.81;
const R: f64 = 0.006;

fn dropped() -> Cloth {
    let mut c = Cloth::new(ClothSpec::default(), Vector3::new(0.0, 0.0, 0.005), 0.3);
    for _ in 0..200 {
        c.step(DT, G, &[]);
        assert!(
            c.positions().iter().all(|p| p.z >= 0.0),
            "a particle passed through the table"
        );
    }
    c
}

fn tip(at: Vector3<f64>, to: Vector3<f64>) -> TipMotion {
    TipMotion {
        start: at,
        end: to,
        radius: R,
        table_force: 0.0,
        tip_force: None,
    }
}

#[test]
fn dropped_cloth_settles_flat_without_stretching() {
    let c = dropped();
    assert!(c.is_finite());
    let (max, mean) = c.stretch();
    assert!(max < 0.05, "stretch {max}");
    assert!(mean < 0.01, "mean stretch {mean}");
    let r = 0.5 * c.spec.thickness as f32;
    for p in c.positions() {
        assert!((p.z - r).abs() < 2e-4, "not flat: z = {}", p.z);
    }
    let v = c
        .velocities()
        .iter()
        .map(|v| v.norm())
        .fold(0.0f32, f32::max);
    assert!(v < 1e-3, "still moving at {v} m/s");
}

#[test]
fn a_fingertip_pressing_and_sliding_does_not_pass_through() {
    let mut c = dropped();
    let r = 0.5 * c.spec.thickness;
    // Down onto the cloth to 1 mm above the table (not squeezing it), then sideways.
    let mut at = Vector3::new(0.02, 0.0, 0.03);
    let mut path = vec![];
    for k in 1..=50 {
        path.push(Vector3::new(
            0.02,
            0.0,
            0.03 + (R + 0.001 - 0.03) * k as f64 / 50.0,
        ));
    }
    for k in 1..=50 {
        path.push(Vector3::new(0.02 - 0.0005 * k as f64, 0.0, R + 0.001));
    }
    for to in path {
        c.step(DT, G, &[tip(at, to)]);
        at = to;
        let worst = c
            .positions()
            .iter()
            .map(|p| (R + r) - (p.cast::<f64>() - at).norm())
            .fold(f64::MIN, f64::max);
        assert!(worst < 0.001, "a particle {worst} m inside the tip");
        assert!(c.positions().iter().all(|p| p.z >= 0.0));
    }
    assert!(c.is_finite());
}

/// Two tips squeezing each other with `force` N, centred either side of `centre` along x.
fn pinch_pair(centre: Vector3<f64>, to: Vector3<f64>, force: f64) -> [TipMotion; 2] {
    let dx = Vector3::new(R, 0.0, 0.0);
    let mut a = tip(centre - dx, to - dx);
    let mut b = tip(centre + dx, to + dx);
    a.tip_force = Some((1, force));
    b.tip_force = Some((0, force));
    [a, b]
}

fn corner(c: &Cloth) -> Vector3<f64> {
    let n = c.spec.n;
    c.positions()[c.index(n - 1, n - 1)].cast::<f64>()
}

/// The pinch of a flat cloth as fingers make it: two tips press on the cloth 20 mm apart
/// near a corner, slide together (the cloth between them buckles up into the gap), and
/// squeeze each other. Returns the cloth and the pair's centre.
fn pinch_near_corner(force: f64) -> (Cloth, Vector3<f64>) {
    let mut c = dropped();
    let k = corner(&c);
    let mid = Vector3::new(k.x - 0.012, k.y - 0.012, R);
    let half = |s: f64| Vector3::new(R + 0.004 * (1.0 - s) + 0.006 * (1.0 - s), 0.0, 0.0);
    let mut prev = (mid - half(0.0), mid + half(0.0));
    for step in 1..=60 {
        let s = step as f64 / 60.0;
        let (a1, b1) = (mid - half(s), mid + half(s));
        let mut a = tip(prev.0, a1);
        let mut b = tip(prev.1, b1);
        a.table_force = force;
        b.table_force = force;
        if s > 0.95 {
            a.tip_force = Some((1, force));
            b.tip_force = Some((0, force));
        }
        c.step(DT, G, &[a, b]);
        prev = (a1, b1);
    }
    (c, mid)
}

#[test]
fn a_pinched_corner_lifts_the_cloth_and_opening_releases_it() {
    let (mut c, mid) = pinch_near_corner(1.0);
    let mut at = mid;
    for k in 1..=60 {
        let to = mid + Vector3::new(0.0, 0.0, 0.05 * k as f64 / 60.0);
        c.step(DT, G, &pinch_pair(at, to, 1.0));
        at = to;
    }
    assert!(!c.attachments().is_empty(), "nothing pinched");
    let lifted = corner(&c);
    assert!(lifted.z > 0.02, "corner at {} m", lifted.z);
    // Lifted near a corner, the part near it hangs (a tenth or so of the cloth).
    let up = c.positions().iter().filter(|p| p.z > 0.01).count();
    assert!(
        up > c.num_particles() / 10,
        "only {up} particles off the table"
    );
    // Away from the grip (the pinch itself wedges particles between the tips) the
    // hanging cloth keeps its length.
    let (_, mean) = c.stretch();
    // The pinch wedges and wraps the cloth round the tips; away from them (18 mm) the
    // hanging cloth keeps its length within 10% (measured: mean 2.0%, worst 7%).
    assert!(mean < 0.03, "mean stretch {mean} while hanging");
    let tips = [
        at - Vector3::new(R, 0.0, 0.0),
        at + Vector3::new(R, 0.0, 0.0),
    ];
    let far = |i: usize| {
        tips.iter()
            .all(|t| (c.positions()[i].cast::<f64>() - t).norm() > 3.0 * R)
    };
    let worst = c
        .stretched_links(0.0)
        .into_iter()
        .filter(|(a, b, _)| far(*a) && far(*b))
        .map(|l| l.2)
        .fold(0.0, f64::max);
    assert!(
        worst < 0.10,
        "stretch {worst} away from the grip while hanging"
    );
    // Open the fingers (no squeeze, the tips 2 cm further apart): released, the cloth
    // falls back to the table.
    let (a, b) = (
        at - Vector3::new(0.016, 0.0, 0.0),
        at + Vector3::new(0.016, 0.0, 0.0),
    );
    for _ in 0..150 {
        c.step(DT, G, &[tip(a, a), tip(b, b)]);
    }
    assert!(c.attachments().is_empty());
    // It lies on the table again, keeping the wrinkle the gather made (the distance-based
    // bending links resist compression and tent it up: measured 14 mm).
    let top = c.positions().iter().map(|p| p.z).fold(0.0f32, f32::max);
    assert!(top < 0.02, "did not fall back: a particle at {top} m");
    assert!(
        corner(&c).z < 0.005,
        "the corner stayed up at {} m",
        corner(&c).z
    );
    assert!(c.is_finite());
}

#[test]
fn nothing_is_grabbed_from_a_distance() {
    let mut c = dropped();
    let above = corner(&c) + Vector3::new(0.0, 0.0, 0.01);
    for _ in 0..20 {
        c.step(DT, G, &pinch_pair(above, above, 5.0));
    }
    assert!(c.attachments().is_empty());
}

#[test]
fn a_pull_beyond_the_friction_limit_slips_out() {
    // The opposite corner is held to the table by a tip pressing with 20 N; the corner
    // pinched lightly (0.35 N) is pulled away: the light pinch slips, the cloth stays.
    let light = |c: &mut Cloth, force: f64| {
        let mut c2 = c.clone();
        let start = corner(&c2);
        let anchor = c2.positions()[0].cast::<f64>() + Vector3::new(0.0, 0.0, R);
        let mut held = tip(anchor, anchor);
        held.table_force = 20.0;
        let mut at = start;
        for k in 1..=100 {
            let to = start + Vector3::new(0.03, 0.03, 0.0) * (k as f64 / 100.0);
            let [a, b] = pinch_pair(at, to, force);
            c2.step(DT, G, &[a, b, held]);
            at = to;
        }
        (corner(&c2) - start).norm()
    };
    let mut c = dropped();
    let slipped = light(&mut c, 0.35);
    let held = light(&mut c, 50.0);
    let pull = (Vector3::new(0.03, 0.03, 0.0) as Vector3<f64>).norm();
    assert!(
        slipped < 0.5 * pull,
        "a light pinch dragged the corner {slipped} m"
    );
    assert!(
        held > 0.5 * pull,
        "a firm pinch moved the corner only {held} m"
    );
}
