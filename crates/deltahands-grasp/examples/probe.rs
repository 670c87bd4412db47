use deltahands_core::preset_hand;
use deltahands_grasp::*;
fn main() {
    let mut params = SamplingParams::default();
    if let Some(w) = std::env::args().nth(2) { params.actuator_range = w.parse::<f64>().unwrap() * 1e-3; }
    if let Some(w) = std::env::args().nth(3) { params.squeeze = w.parse::<f64>().unwrap() * 1e-3; }
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(2000);
    for id in OBJECTS {
        let obj = ycb(id).unwrap();
        let mut line = format!("{:12}", &id[..id.len().min(12)]);
        for h in ["paper-5", "paper-9", "paper-12"] {
            let hand = GraspHand::new(h, preset_hand(h).unwrap(), "actuators").unwrap();
            let poses = palm_poses(&hand, &obj, &params);
            let t = std::time::Instant::now();
            let s = evaluate(&hand, &obj, &poses, &params, 0, 0..n);
            let fc: Vec<f64> = s.iter().filter(|s| s.quality.force_closure).map(|s| s.quality.epsilon).collect();
            let touch = s.iter().filter(|s| s.contacts.iter().flatten().count() >= 3).count();
            let blocked = poses.iter().filter(|p| p.pregrasp.is_none()).count();
            line += &format!(" | {}: {:4} {:.3} c3 {:4} b{} {:.1}s", &h[6..], fc.len(), fc.iter().sum::<f64>()/fc.len().max(1) as f64, touch, blocked, t.elapsed().as_secs_f64());
        }
        println!("{line}");
    }
}
