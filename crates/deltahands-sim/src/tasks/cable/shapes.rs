//! The cable's start and goal shapes: seeded curves on the table, built from a curvature
//! profile along the cable (so every shape has the cable's own length and spacing), with a
//! few random low-frequency bends on top ("loose"), placed at a random yaw and offset.
//!
//! - `u`: two straight arms joined by a half circle of 22 to 35 mm radius;
//! - `hook`: a straight part and, at one end, an arc of 0.8 pi to 1.2 pi rad of 18 to 30 mm
//!   radius;
//! - `s`: two opposite arcs of 1.1 pi to 1.4 pi rad each, the whole length;
//! - `loop`: an alpha loop (a prolate cycloid with one self-crossing), the later strand
//!   laid over the earlier one at the crossing.
//!
//! A drawn shape whose strands (particles at least two apart) come closer than 2.2 radii is
//! drawn again (the loop's crossing excepted), so a start never begins inside itself; so is
//! one whose ends are more than [`MAX_END_TO_END`] of its length apart, so every start has
//! something to straighten (the normalised performance divides by `L - e0`, which a nearly
//! straight start makes small).

use nalgebra::Vector3;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::xpbd::V;

/// Which shapes an episode starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Start {
    /// An S, a hook or a U, one third each (default).
    Loose,
    S,
    Hook,
    U,
    /// A self-crossing loop: a harder level (straightening it needs a lift).
    Loop,
}

/// Tries before a shape is accepted as drawn (a rejected draw is rare).
const TRIES: usize = 50;

/// The largest end-to-end distance of a start, as a fraction of the length.
pub const MAX_END_TO_END: f64 = 0.6;

/// One shape of `n` particles `d` apart (m) with the kind `start`, at the table height `z`
/// (m), yawed and offset as drawn: `offset` is the half-range of the centroid's x and y, m.
pub fn draw(
    start: Start,
    n: usize,
    d: f64,
    radius: f64,
    offset: f64,
    rng: &mut impl Rng,
) -> Vec<Vector3<f64>> {
    let kind = match start {
        Start::Loose => [Start::S, Start::Hook, Start::U][rng.random_range(0..3usize)],
        k => k,
    };
    let mut pts = Vec::new();
    for _ in 0..TRIES {
        pts = match kind {
            Start::Loop => alpha_loop(n, d, rng),
            k => from_curvature(&profile(k, n, d, rng), d),
        };
        let len = d * (n - 1) as f64;
        let e = (pts[n - 1] - pts[0]).norm();
        if kind == Start::Loop
            || (min_strand_gap(&pts) >= 2.2 * radius && e <= MAX_END_TO_END * len)
        {
            break;
        }
    }
    if rng.random_bool(0.5) {
        pts.reverse();
    }
    let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let shift = [
        rng.random_range(-offset..=offset),
        rng.random_range(-offset..=offset),
    ];
    place(&mut pts, yaw, shift, radius);
    if kind == Start::Loop {
        lift_crossing(&mut pts, radius);
    }
    pts
}

/// Curvature (1/m) of each of the `n - 1` segments of a shape.
fn profile(kind: Start, n: usize, d: f64, rng: &mut impl Rng) -> Vec<f64> {
    let pi = std::f64::consts::PI;
    let len = d * (n - 1) as f64;
    let segs = n - 1;
    let mut k = vec![0.0; segs];
    // Arc of curvature c over arc length [s0, s1).
    let arc = |k: &mut Vec<f64>, s0: f64, s1: f64, c: f64| {
        for (i, ki) in k.iter_mut().enumerate() {
            let s = (i as f64 + 0.5) * d;
            if s >= s0 && s < s1 {
                *ki += c;
            }
        }
    };
    match kind {
        Start::U => {
            let r = rng.random_range(0.022..=0.035f64).min(len / (pi + 0.5));
            let rest = len - pi * r;
            let a = rng.random_range(0.3..=0.7) * rest;
            arc(&mut k, a, a + pi * r, 1.0 / r);
        }
        Start::Hook => {
            let r = rng.random_range(0.018..=0.030f64);
            let phi = rng.random_range(0.8 * pi..=1.2 * pi);
            let s = (phi * r).min(0.6 * len);
            arc(&mut k, len - s, len, phi / s);
        }
        _ => {
            let (p1, p2) = (
                rng.random_range(1.1 * pi..=1.4 * pi),
                rng.random_range(1.1 * pi..=1.4 * pi),
            );
            arc(&mut k, 0.0, 0.5 * len, p1 / (0.5 * len));
            arc(&mut k, 0.5 * len, len + d, -p2 / (0.5 * len));
        }
    }
    // Loose: three low-frequency bends of up to 4 1/m.
    for m in 1..=3 {
        let a = rng.random_range(-4.0..=4.0);
        let ph = rng.random_range(0.0..2.0 * pi);
        for (i, ki) in k.iter_mut().enumerate() {
            let s = (i as f64 + 0.5) * d;
            *ki += a * (2.0 * pi * m as f64 * s / len + ph).sin();
        }
    }
    k
}

/// The polyline of segments `d` long turning by `k[i] d` at each, from the origin along x.
fn from_curvature(k: &[f64], d: f64) -> Vec<Vector3<f64>> {
    let mut pts = vec![Vector3::zeros()];
    let mut heading = 0.0;
    for &ki in k {
        // Midpoint rule: half the turn before the segment, half after.
        heading += 0.5 * ki * d;
        let last = *pts.last().expect("one point");
        pts.push(last + Vector3::new(heading.cos(), heading.sin(), 0.0) * d);
        heading += 0.5 * ki * d;
    }
    pts
}

/// An alpha loop (prolate cycloid `(t - 2 sin t, 1 - 2 cos t)`, `t` in +-`t_end`) resampled
/// at the spacing, scaled to the cable's length.
fn alpha_loop(n: usize, d: f64, rng: &mut impl Rng) -> Vec<Vector3<f64>> {
    let kk = rng.random_range(1.8..=2.2);
    let t_end = rng.random_range(5.0..=6.5);
    let curve = |t: f64| Vector3::new(t - kk * t.sin(), 1.0 - kk * t.cos(), 0.0);
    let m = 4000;
    let dense: Vec<Vector3<f64>> = (0..=m)
        .map(|i| curve(-t_end + 2.0 * t_end * i as f64 / m as f64))
        .collect();
    let mut along = vec![0.0];
    for w in dense.windows(2) {
        along.push(along[along.len() - 1] + (w[1] - w[0]).norm());
    }
    let len = d * (n - 1) as f64;
    let scale = len / along[m];
    let mut j = 0;
    (0..n)
        .map(|i| {
            let s = len * i as f64 / (n - 1) as f64 / scale;
            while j + 1 < m && along[j + 1] < s {
                j += 1;
            }
            let f = ((s - along[j]) / (along[j + 1] - along[j])).clamp(0.0, 1.0);
            (dense[j] + (dense[j + 1] - dense[j]) * f) * scale
        })
        .collect()
}

/// Rotate by `yaw` about the centroid, move the centroid to `shift` and lay it on the table.
fn place(pts: &mut [Vector3<f64>], yaw: f64, shift: [f64; 2], radius: f64) {
    let c = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let (s, co) = yaw.sin_cos();
    for p in pts.iter_mut() {
        let q = *p - c;
        *p = Vector3::new(
            co * q.x - s * q.y + shift[0],
            s * q.x + co * q.y + shift[1],
            radius,
        );
    }
}

/// At each crossing seen from above, raise the later strand over the earlier one (a bump
/// of 2.2 radii over three particles either side).
fn lift_crossing(pts: &mut [Vector3<f64>], radius: f64) {
    let x: Vec<V> = pts.iter().map(|p| p.cast::<f32>()).collect();
    let n = pts.len();
    let mut over = Vec::new();
    for i in 0..n.saturating_sub(1) {
        for j in i + 2..n - 1 {
            if segments_cross(&x[i..i + 2], &x[j..j + 2]) {
                over.push(j);
            }
        }
    }
    for (i, p) in pts.iter_mut().enumerate() {
        let bump: f64 = over
            .iter()
            .map(|&o| (-((i as f64 - o as f64 - 0.5) / 3.0).powi(2)).exp())
            .fold(0.0, f64::max);
        p.z = radius + 2.2 * radius * bump;
    }
}

fn segments_cross(a: &[V], b: &[V]) -> bool {
    let cross = |o: &V, p: &V, q: &V| (p.x - o.x) * (q.y - o.y) - (p.y - o.y) * (q.x - o.x);
    let (p, q, r, s) = (&a[0], &a[1], &b[0], &b[1]);
    cross(r, s, p) * cross(r, s, q) < 0.0 && cross(p, q, r) * cross(p, q, s) < 0.0
}

/// Smallest distance between particles at least two apart, m.
pub fn min_strand_gap(pts: &[Vector3<f64>]) -> f64 {
    let mut best = f64::INFINITY;
    for i in 0..pts.len() {
        for j in i + 2..pts.len() {
            best = best.min((pts[i] - pts[j]).norm());
        }
    }
    best
}
