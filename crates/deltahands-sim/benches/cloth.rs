//! Cost of the XPBD cloth: one 10 ms physics step (4 substeps of 2.5 ms, 2 constraint
//! passes each) of the default 20 x 20 cloth resting on the table with four fingertips
//! near it, and with two of them pinching a gathered fold. Criterion reports time per
//! step; divide by 4 for a substep.

use criterion::{criterion_group, criterion_main, Criterion};
use deltahands_sim::cloth::{Cloth, ClothSpec, TipMotion};
use nalgebra::Vector3;

fn tips(pinch: bool) -> Vec<TipMotion> {
    let r = 0.006;
    let at = |x: f64, y: f64, z: f64| TipMotion {
        start: Vector3::new(x, y, z),
        end: Vector3::new(x, y, z),
        radius: r,
        table_force: 0.0,
        tip_force: None,
    };
    let mut v = vec![
        at(0.03, 0.03, 0.02),
        at(-0.03, 0.03, 0.02),
        at(-0.03, -0.03, 0.02),
        at(0.03, -0.03, 0.02),
    ];
    if pinch {
        v[0] = at(0.012, 0.03, r);
        v[1] = at(0.024, 0.03, r);
        v[0].table_force = 1.0;
        v[1].table_force = 1.0;
        v[0].tip_force = Some((1, 1.0));
        v[1].tip_force = Some((0, 1.0));
    }
    v
}

fn cloth(c: &mut Criterion) {
    let mut g = c.benchmark_group("cloth_20x20");
    for pinch in [false, true] {
        let mut cl = Cloth::new(ClothSpec::default(), Vector3::new(0.0, 0.0, 0.001), 0.0);
        for _ in 0..100 {
            cl.step(0.01, 9.81, &[]);
        }
        let t = tips(pinch);
        g.bench_function(
            if pinch {
                "10ms_step_pinched"
            } else {
                "10ms_step_resting"
            },
            |b| b.iter(|| cl.step(0.01, 9.81, std::hint::black_box(&t))),
        );
    }
    g.finish();
}

criterion_group!(benches, cloth);
criterion_main!(benches);
