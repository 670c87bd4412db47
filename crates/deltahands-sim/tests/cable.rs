//! The XPBD cable: a straight cable at rest stays straight and keeps its length; a pinched
//! end dragged across the table drags the cable; a loop pulled tight does not pass through
//! itself (and does without self-collision), nor stretches; a cable pulled through a
//! slipping pinch slides under the tip, which holds only what touches it; nothing is
//! caught from a distance; a non-finite or torn cable stops the world with a physics
//! error; the per-episode draws stay in their ranges, repeat with the seed, and every
//! drawn cable lies still and straight.

use deltahands_sim::cable::{Cable, CableRanges, CableSpec, TipMotion};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_pcg::Pcg64;

const DT: f64 = 0.01;
const G: f64 = 9.81;
const R: f64 = 0.006;

fn tip(at: Vector3<f64>, to: Vector3<f64>) -> TipMotion {
    TipMotion {
        start: at,
        end: to,
        radius: R,
        table_force: 0.0,
        tip_force: None,
    }
}

fn on_table(spec: CableSpec) -> Cable {
    Cable::straight(spec, Vector3::new(0.0, 0.0, spec.radius), 0.0)
}

/// Largest distance of a particle from the line through the two ends, m.
fn bow(c: &Cable) -> f64 {
    let x = c.positions();
    let (a, b) = (x[0].cast::<f64>(), x[x.len() - 1].cast::<f64>());
    let u = (b - a).normalize();
    x.iter()
        .map(|p| {
            let d = p.cast::<f64>() - a;
            (d - u * d.dot(&u)).norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_straight_cable_at_rest_stays_straight_and_keeps_its_length() {
    settles_straight(CableSpec::default());
}

/// Dropped straight onto the table, the cable lies still and straight at its length.
fn settles_straight(spec: CableSpec) {
    // Dropped from 2 mm above the table, turned 0.4 rad.
    let mut c = Cable::straight(spec, Vector3::new(0.01, -0.02, spec.radius + 0.002), 0.4);
    for _ in 0..300 {
        c.step(DT, G, &[]);
        let (max, _) = c.stretch();
        assert!(max < 0.02, "stretched {max}");
        assert!(c
            .positions()
            .iter()
            .all(|p| p.z as f64 >= spec.radius - 1e-5));
    }
    assert!(c.is_finite());
    assert!(bow(&c) < 2e-4, "bowed {} m", bow(&c));
    let e = c.end_to_end() / spec.length;
    assert!((e - 1.0).abs() < 0.005, "end to end {e} of the length");
    let v = c
        .velocities()
        .iter()
        .map(|v| v.norm())
        .fold(0.0f32, f32::max);
    assert!(v < 1e-3, "still moving at {v} m/s");
    for p in c.positions() {
        assert!(
            (p.z as f64 - spec.radius).abs() < 2e-4,
            "not on the table: z = {}",
            p.z
        );
    }
}

/// Two tips either side of the cable at particle `i` (along y, the cable along x) closing
/// on it from `open` m gap to squeezing each other with `force` N; returns their centres.
fn close_pair(c: &mut Cable, i: usize, force: f64) -> [Vector3<f64>; 2] {
    let p = c.positions()[i].cast::<f64>();
    let r = c.spec.radius;
    let y = |s: f64| R + r + 0.004 - s * (r + 0.004 + 0.001);
    let at = |s: f64, side: f64| Vector3::new(p.x, p.y + side * y(s), R);
    for k in 1..=30 {
        let (s0, s1) = ((k - 1) as f64 / 30.0, k as f64 / 30.0);
        let mut a = tip(at(s0, -1.0), at(s1, -1.0));
        let mut b = tip(at(s0, 1.0), at(s1, 1.0));
        if y(s1) < R {
            a.tip_force = Some((1, force));
            b.tip_force = Some((0, force));
        }
        c.step(DT, G, &[a, b]);
    }
    [at(1.0, -1.0), at(1.0, 1.0)]
}

fn pair(at: [Vector3<f64>; 2], to: [Vector3<f64>; 2], force: f64) -> [TipMotion; 2] {
    let mut a = tip(at[0], to[0]);
    let mut b = tip(at[1], to[1]);
    a.tip_force = Some((1, force));
    b.tip_force = Some((0, force));
    [a, b]
}

#[test]
fn a_pinched_end_dragged_across_the_table_drags_the_cable() {
    let spec = CableSpec::default();
    let mut c = on_table(spec);
    for _ in 0..20 {
        c.step(DT, G, &[]);
    }
    let start: Vec<_> = c.positions().iter().map(|p| p.cast::<f64>()).collect();
    let mut at = close_pair(&mut c, 1, 1.0);
    assert!(c.pinched_by_pair(), "the pair caught nothing");
    let held: Vec<usize> = c
        .attachments()
        .iter()
        .map(|a| a.particle as usize)
        .collect();
    assert!(held.iter().all(|&i| i <= 3), "held {held:?}");
    // Drag 8 cm sideways (+y), 4 cm/s.
    let shift = Vector3::new(0.0, 0.08, 0.0);
    for _ in 0..200 {
        let to = [at[0] + shift / 200.0, at[1] + shift / 200.0];
        c.step(DT, G, &pair(at, to, 1.0));
        at = to;
        let (max, _) = c.stretch();
        assert!(max < 0.05, "stretched {max} while dragged");
    }
    let x: Vec<_> = c.positions().iter().map(|p| p.cast::<f64>()).collect();
    // The held end came along with the tips; the rest trails behind it on the table.
    assert!(
        (x[1] - start[1] - shift).norm() < 0.005,
        "the held end lagged"
    );
    let moved = |i: usize| (x[i] - start[i]).norm();
    assert!(moved(10) > 0.03, "particle 10 moved {} m", moved(10));
    assert!(moved(x.len() - 1) > 0.005, "the far end did not move");
    assert!(
        x.iter().all(|p| p.z < 0.02),
        "the cable left the table while dragged"
    );
    assert!(c.is_finite());
}

/// An alpha loop on the table: a prolate cycloid (one self-crossing) of the cable's
/// length, the strand that comes later lying over the earlier at the crossing.
fn alpha_loop(spec: CableSpec) -> Cable {
    let k = 2.0;
    let curve = |t: f64| Vector3::new(t - k * t.sin(), 1.0 - k * t.cos(), 0.0);
    // Dense samples, scaled to the length, resampled at the spacing.
    let m = 4000;
    let t_end = 6.0;
    let dense: Vec<Vector3<f64>> = (0..=m)
        .map(|i| curve(-t_end + 2.0 * t_end * i as f64 / m as f64))
        .collect();
    let mut along = vec![0.0];
    for w in dense.windows(2) {
        along.push(along.last().unwrap() + (w[1] - w[0]).norm());
    }
    let scale = spec.length / along[m];
    let n = spec.n;
    let mut pts = Vec::with_capacity(n);
    let mut j = 0;
    for i in 0..n {
        let s = spec.length * i as f64 / (n - 1) as f64 / scale;
        while j + 1 < m && along[j + 1] < s {
            j += 1;
        }
        let f = ((s - along[j]) / (along[j + 1] - along[j])).clamp(0.0, 1.0);
        pts.push((dense[j] + (dense[j + 1] - dense[j]) * f) * scale);
    }
    // The crossing is at x = 0 (the curve is odd in x): the later strand is over.
    let r = spec.radius;
    let over = pts
        .iter()
        .enumerate()
        .filter(|(i, p)| *i > n / 2 && p.x.abs() < 0.02 && p.y > 0.0)
        .min_by(|a, b| a.1.x.abs().total_cmp(&b.1.x.abs()))
        .map(|(i, _)| i)
        .expect("a crossing");
    for (i, p) in pts.iter_mut().enumerate() {
        let bump = (-(((i as f64 - over as f64) / 3.0).powi(2))).exp();
        p.z = r + 2.2 * r * bump;
    }
    Cable::new(spec, &pts)
}

/// Four tips, two pairs (0 and 1, 2 and 3), moving from `at` to `to`; squeezing each other
/// with `force[pair]` N when `squeeze`.
fn two_pairs(
    at: &[Vector3<f64>],
    to: &[Vector3<f64>],
    squeeze: bool,
    force: [f64; 2],
) -> Vec<TipMotion> {
    (0..4)
        .map(|k| {
            let mut t = tip(at[k], to[k]);
            if squeeze {
                t.tip_force = Some((k ^ 1, force[k / 2]));
            }
            t
        })
        .collect()
}

/// Close two pairs on the cable over 30 steps, `centre(k, s)` tip k's centre at the
/// fraction `s` of the closing; they squeeze once they are closer than two tip radii.
fn close_two_pairs(
    c: &mut Cable,
    centre: impl Fn(usize, f64) -> Vector3<f64>,
    gap: impl Fn(f64) -> f64,
    force: [f64; 2],
) {
    for n in 1..=30 {
        let (s0, s1) = ((n - 1) as f64 / 30.0, n as f64 / 30.0);
        let at: Vec<_> = (0..4).map(|k| centre(k, s0)).collect();
        let to: Vec<_> = (0..4).map(|k| centre(k, s1)).collect();
        c.step(DT, G, &two_pairs(&at, &to, gap(s1) < R, force));
    }
}

/// Particles held by each of two fingertip pairs (tips 0 and 1, 2 and 3).
fn held_by_pairs(c: &Cable) -> [usize; 2] {
    let h = c.held_per_tip(4);
    [h[0] + h[1], h[2] + h[3]]
}

/// Pull an alpha loop tight by its ends: a fingertip pair closes across the cable 3 cm
/// from each end and squeezes it (1 N), and the pairs are carried 3.5 cm outward along x;
/// the loop jams before the pull ends, and the cable then slides through the weaker
/// pinch. Returns the cable and the smallest self-distance on the way.
fn pull_loop(spec: CableSpec) -> (Cable, f64) {
    let mut c = alpha_loop(spec);
    assert_eq!(c.crossings(), 1, "the loop crosses itself once");
    for _ in 0..50 {
        c.step(DT, G, &[]);
    }
    assert_eq!(c.crossings(), 1, "the loop settled");
    let x = c.positions();
    let n = x.len();
    let r = spec.radius;
    let grip = [6, n - 7];
    // Per pair, the cable's point and its normal in the table's plane.
    let (mid, nrm): (Vec<_>, Vec<_>) = grip
        .iter()
        .map(|&i| {
            let t = (x[i + 1] - x[i - 1]).cast::<f64>();
            let p = x[i].cast::<f64>();
            (
                Vector3::new(p.x, p.y, R),
                Vector3::new(-t.y, t.x, 0.0).normalize(),
            )
        })
        .unzip();
    let y = |s: f64| R + r + 0.004 - s * (r + 0.004 + 0.001);
    let centre = |k: usize, s: f64| {
        let side = if k.is_multiple_of(2) { -1.0 } else { 1.0 };
        mid[k / 2] + nrm[k / 2] * (side * y(s))
    };
    close_two_pairs(&mut c, centre, y, [1.0, 1.0]);
    assert!(
        held_by_pairs(&c).iter().all(|&h| h > 0),
        "a pair caught nothing: {:?}",
        c.held_per_tip(4)
    );
    let mut at: Vec<_> = (0..4).map(|k| centre(k, 1.0)).collect();
    let mut least = f64::INFINITY;
    for _ in 0..250 {
        let to: Vec<_> = (0..4)
            .map(|k| at[k] + Vector3::new(if k < 2 { -1.0 } else { 1.0 } * 0.035 / 250.0, 0.0, 0.0))
            .collect();
        c.step(DT, G, &two_pairs(&at, &to, true, [1.0, 1.0]));
        at = to;
        least = least.min(c.min_self_distance());
    }
    assert!(
        held_by_pairs(&c).iter().all(|&h| h > 0),
        "a pair let go: {:?}",
        c.held_per_tip(4)
    );
    (c, least)
}

#[test]
fn a_loop_pulled_tight_does_not_pass_through_itself() {
    let spec = CableSpec::default();
    let (c, least) = pull_loop(spec);
    assert!(c.is_finite());
    // The strands stay apart all the way (overlapping by at most a tenth of the
    // diameter). Without torsion the loop may still come undone by rolling over itself,
    // as an unknotted loop can in 3-D, but never by passing through.
    assert!(
        least > 1.8 * spec.radius,
        "strands overlapped: {least} m apart"
    );
    // Without self-collision the same pull draws one strand through the other.
    let (_, least) = pull_loop(CableSpec {
        self_collision: false,
        ..spec
    });
    assert!(
        least < 1.5 * spec.radius,
        "with no self-collision the strands stayed {least} m apart"
    );
}

/// The pull on the loop is taken up by the weaker pinch slipping (the cable slides
/// through it), not by stretching the cable: no link is more than 10% longer than its rest
/// length when the pull ends (with anchors that moved with a slip and table presses, one
/// link was 135% longer).
#[test]
fn a_loop_pulled_tight_is_not_stretched() {
    let (c, _) = pull_loop(CableSpec::default());
    assert!(c.stretch().0 < 0.1, "stretched {}", c.stretch().0);
}

#[test]
fn nothing_is_caught_from_a_distance() {
    let spec = CableSpec::default();
    let mut c = on_table(spec);
    let x = c.positions()[20].cast::<f64>();
    let reach = spec.pinch_reach;
    // A tip pressing on the table beside the cable, its surface 2 mm beyond reach.
    let gap = R + spec.radius + reach + 0.002;
    let far = Vector3::new(x.x, x.y + gap, R);
    let mut t = tip(far, far);
    t.table_force = 5.0;
    // Two tips squeezing each other 2 mm beyond reach above the cable.
    let above = Vector3::new(x.x + 0.05, x.y, spec.radius + R + reach + 0.002 + R);
    let [a, b] = pair(
        [above - Vector3::x() * R, above + Vector3::x() * R],
        [above - Vector3::x() * R, above + Vector3::x() * R],
        5.0,
    );
    for _ in 0..20 {
        c.step(DT, G, &[t, a, b]);
    }
    assert!(c.attachments().is_empty(), "{:?}", c.attachments());
    // The same press within reach catches the particles it touches.
    let near = Vector3::new(x.x, x.y + R + spec.radius + 0.5 * reach, R);
    let mut t = tip(near, near);
    t.table_force = 5.0;
    let mut c = on_table(spec);
    c.step(DT, G, &[t]);
    assert!(!c.attachments().is_empty());
}

/// Two pairs pinching the cable near its ends pull it taut and on, 8 cm beyond its
/// length: the weaker pinch slips and lets the cable slide through it, holding nothing
/// farther from its surface than the reach it catches within plus a particle's diameter.
/// (With anchors that moved with a slip, the tip held a particle 25 mm from its centre
/// after two steps, and later centimetres away: the torn cables of the random-action
/// soak, docs/cable.md.)
#[test]
fn a_cable_pulled_through_a_slipping_pinch_is_held_only_at_the_tips() {
    let spec = CableSpec::default();
    let mut c = on_table(spec);
    for _ in 0..20 {
        c.step(DT, G, &[]);
    }
    let r = spec.radius;
    let ends = [3, c.positions().len() - 4];
    let force = [1.0, 0.3];
    let y = |s: f64| R + r + 0.004 - s * (r + 0.004 + 0.001);
    let pinched = ends.map(|i| c.positions()[i].cast::<f64>());
    let centre = |k: usize, s: f64| {
        let p = pinched[k / 2];
        let side = if k.is_multiple_of(2) { -1.0 } else { 1.0 };
        Vector3::new(p.x, p.y + side * y(s), R)
    };
    let start: Vec<Vector3<f64>> = (0..4).map(|k| centre(k, 1.0)).collect();
    // Close both pairs.
    close_two_pairs(&mut c, centre, y, force);
    assert!(c.attachments().iter().any(|a| a.tip < 2));
    assert!(c.attachments().iter().any(|a| a.tip >= 2));
    // Apart along the cable, 4 cm each way at 4 mm per step.
    let held_within = R + 3.0 * r + spec.pinch_reach + 1e-3;
    let mut at = start.clone();
    for n in 1..=10 {
        let dx = 0.004 * n as f64;
        let to: Vec<_> = (0..4)
            .map(|k| start[k] + Vector3::new(if k < 2 { -dx } else { dx }, 0.0, 0.0))
            .collect();
        c.step(DT, G, &two_pairs(&at, &to, true, force));
        at = to;
        for a in c.attachments() {
            let d = (c.positions()[a.particle as usize].cast::<f64>() - at[a.tip]).norm();
            assert!(
                d < held_within,
                "step {n}: tip {} holds particle {} {d} m from its centre",
                a.tip,
                a.particle
            );
        }
    }
    // The stronger pair kept its end; the cable is held and not torn.
    assert!(c.attachments().iter().any(|a| a.tip < 2));
    let (max, _) = c.stretch();
    assert!(max < 0.5, "stretched {max}");
    assert!(c.is_finite());
}

/// The paper-9 hand over an empty table, for a cable to be put in.
fn hand_over_table() -> deltahands_sim::World {
    let hand = deltahands_core::preset_hand("paper-9").unwrap();
    let scene = deltahands_sim::SceneSpec {
        table: Some(Default::default()),
        objects: Vec::new(),
        thread: None,
    };
    deltahands_sim::World::new(hand, &scene, Default::default()).unwrap()
}

#[test]
fn a_non_finite_cable_stops_the_world_with_a_physics_error() {
    let mut w = hand_over_table();
    let spec = CableSpec::default();
    let mut pts: Vec<Vector3<f64>> = (0..spec.n)
        .map(|i| Vector3::new(i as f64 * spec.spacing(), 0.0, spec.radius))
        .collect();
    w.set_cable(Some(Cable::new(spec, &pts)));
    w.steps(5);
    assert_eq!(w.physics_error(), None);
    pts[7].x = f64::NAN;
    w.set_cable(Some(Cable::new(spec, &pts)));
    w.steps(1);
    assert!(
        w.physics_error().is_some_and(|e| e.contains("cable")),
        "{:?}",
        w.physics_error()
    );
}

#[test]
fn a_torn_cable_stops_the_world_with_a_physics_error() {
    let mut w = hand_over_table();
    let spec = CableSpec::default();
    // Particles 20 onward 200 rest lengths (1 m) beyond where they belong, as a solver
    // gone wrong would leave them: one physics step's link passes spread the gap over a
    // few links only, each far past anything a fingertip stretches it to (about 3.8 rest
    // lengths).
    let pts: Vec<Vector3<f64>> = (0..spec.n)
        .map(|i| {
            let gap = if i >= 20 { 200.0 } else { 0.0 };
            Vector3::new((i as f64 + gap) * spec.spacing() - 0.1, 0.0, spec.radius)
        })
        .collect();
    w.set_cable(Some(Cable::new(spec, &pts)));
    w.steps(1);
    assert!(
        w.physics_error().is_some_and(|e| e.contains("cable torn")),
        "{:?}",
        w.physics_error()
    );
}

#[test]
fn drawn_cables_stay_in_their_ranges_repeat_with_the_seed_and_lie_straight() {
    let ranges = CableRanges::default();
    let base = CableSpec::default();
    let inside = |v: f64, r: [f64; 2]| v >= r[0] && v <= r[1];
    let mut lengths = Vec::new();
    for seed in 0..4 {
        let s = ranges.sample(base, &mut Pcg64::seed_from_u64(seed));
        assert_eq!(s, ranges.sample(base, &mut Pcg64::seed_from_u64(seed)));
        assert!(inside(s.length, ranges.length), "{s:?}");
        assert!(inside(s.linear_density, ranges.linear_density));
        assert!(inside(s.stretch_compliance, ranges.stretch_compliance));
        assert!(inside(s.bend_compliance, ranges.bend_compliance));
        assert!(inside(s.table_friction[0], ranges.table_friction));
        assert!(inside(s.tip_friction[0], ranges.tip_friction));
        assert!((s.table_friction[1] - ranges.kinetic_ratio * s.table_friction[0]).abs() < 1e-12);
        assert_eq!(
            (s.n, s.radius, s.substep),
            (base.n, base.radius, base.substep)
        );
        lengths.push(s.length);
        settles_straight(s);
    }
    lengths.dedup();
    assert_eq!(lengths.len(), 4, "the seeds drew the same length");
    // The ends of the ranges too: the longest, lightest, floppiest, most slippery cable
    // and the shortest, heaviest, stiffest one.
    let ends = |k: usize| CableRanges {
        length: [ranges.length[k]; 2],
        linear_density: [ranges.linear_density[1 - k]; 2],
        stretch_compliance: [ranges.stretch_compliance[k]; 2],
        bend_compliance: [ranges.bend_compliance[k]; 2],
        table_friction: [ranges.table_friction[1 - k]; 2],
        tip_friction: [ranges.tip_friction[1 - k]; 2],
        ..ranges
    };
    for k in 0..2 {
        settles_straight(ends(k).sample(base, &mut Pcg64::seed_from_u64(0)));
    }
}
