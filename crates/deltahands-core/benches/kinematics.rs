use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use deltahands_core::preset_hand;
use nalgebra::Vector3;
use std::hint::black_box;

/// Batched hand FK and IK of the paper-12 hand: 1024 hands (4096 fingertips) per
/// iteration; criterion reports the time per fingertip through `Throughput`.
fn hand_kinematics(c: &mut Criterion) {
    let hand = preset_hand("paper-12").unwrap();
    let m = hand.num_actuators();
    let n = hand.num_fingers();
    let batch = 1024;
    let acts: Vec<f64> = (0..batch * m)
        .map(|i| 0.020 * ((i * 7919) % 1000) as f64 / 999.0)
        .collect();
    let mut tips = vec![Vector3::zeros(); batch * n];
    let mut g = c.benchmark_group("hand");
    g.throughput(Throughput::Elements((batch * n) as u64));
    g.bench_function("fk_per_fingertip", |b| {
        b.iter(|| {
            for (h, a) in acts.chunks_exact(m).enumerate() {
                for k in 0..n {
                    tips[h * n + k] = hand.fk_finger_unchecked(k, black_box(a));
                }
            }
            black_box(&tips);
        })
    });
    let targets: Vec<Vector3<f64>> = acts
        .chunks_exact(m)
        .flat_map(|a| {
            (0..n)
                .map(|k| hand.fk_finger_unchecked(k, a))
                .collect::<Vec<_>>()
        })
        .collect();
    let mut out = vec![0.0; m];
    g.bench_function("ik_per_fingertip", |b| {
        b.iter(|| {
            for t in targets.chunks_exact(n) {
                let (legs, _) = hand.finger_ik(black_box(t));
                hand.project_legs(&legs, &mut out);
                black_box(&out);
            }
        })
    });
    g.finish();
}

criterion_group!(benches, hand_kinematics);
criterion_main!(benches);
