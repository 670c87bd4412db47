//! Cost of the XPBD cable: one 10 ms physics step (4 substeps of 2.5 ms, 2 constraint
//! passes each) of the default 40-particle cable lying straight on the table with four
//! fingertips above it, and folded back on itself in a hairpin (its two strands touching
//! along half its length, so the self-collision sweep has pairs to solve) with two tips
//! pinching one end. Criterion reports time per step; divide by 4 for a substep.

use criterion::{criterion_group, criterion_main, Criterion};
use deltahands_sim::cable::{Cable, CableSpec, TipMotion};
use nalgebra::Vector3;

fn at(x: f64, y: f64, z: f64) -> TipMotion {
    TipMotion {
        start: Vector3::new(x, y, z),
        end: Vector3::new(x, y, z),
        radius: 0.006,
        table_force: 0.0,
        tip_force: None,
    }
}

/// The cable bent 180 degrees at its middle round a half circle of its diameter, the two
/// strands along -x side by side.
fn hairpin(spec: CableSpec) -> Cable {
    let n = spec.n;
    let d = spec.spacing();
    let r = spec.radius;
    // Radius of the bend's centre line: the strands 2 r apart, touching.
    let bend = r;
    let pts: Vec<Vector3<f64>> = (0..n)
        .map(|i| {
            let s = (i as f64 - 0.5 * (n - 1) as f64) * d;
            let arc = std::f64::consts::PI * bend;
            if s.abs() <= 0.5 * arc {
                let a = s / bend;
                Vector3::new(bend * a.cos(), bend * a.sin(), r)
            } else {
                let side = s.signum();
                Vector3::new(-(s.abs() - 0.5 * arc), side * bend, r)
            }
        })
        .collect();
    Cable::new(spec, &pts)
}

fn cable(c: &mut Criterion) {
    let mut g = c.benchmark_group("cable_40");
    let spec = CableSpec::default();
    let above = vec![
        at(0.03, 0.03, 0.02),
        at(-0.03, 0.03, 0.02),
        at(-0.03, -0.03, 0.02),
        at(0.03, -0.03, 0.02),
    ];
    let mut straight = Cable::straight(spec, Vector3::new(0.0, 0.0, spec.radius), 0.0);
    for _ in 0..100 {
        straight.step(0.01, 9.81, &[]);
    }
    g.bench_function("10ms_step_resting", |b| {
        b.iter(|| straight.step(0.01, 9.81, std::hint::black_box(&above)))
    });
    let mut pin = hairpin(spec);
    for _ in 0..100 {
        pin.step(0.01, 9.81, &[]);
    }
    let end = pin.positions()[0].cast::<f64>();
    let r = 0.006;
    let mut tips = above.clone();
    tips[0] = at(end.x, end.y - r, r);
    tips[1] = at(end.x, end.y + r, r);
    tips[0].tip_force = Some((1, 1.0));
    tips[1].tip_force = Some((0, 1.0));
    g.bench_function("10ms_step_hairpin_pinched", |b| {
        b.iter(|| pin.step(0.01, 9.81, std::hint::black_box(&tips)))
    });
    g.finish();
}

criterion_group!(benches, cable);
criterion_main!(benches);
