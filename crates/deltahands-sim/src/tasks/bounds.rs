//! The documented range of every numeric field of a task config, checked on the flat
//! view before anything is built or stepped (docs/reliability.md has the table). A field
//! not listed must still be finite and at most [`ANY`] in magnitude, so that no value
//! overflows a reward or a size to infinity. Ranges that bound a cost together are
//! checked together: physics steps per env step at most [`MAX_PHYSICS_STEPS`], deformable
//! substeps per env step at most [`MAX_DEFORMABLE_SUBSTEPS`].

use deltahands_core::Problem;
use serde_json::Value;

/// Largest magnitude of a number not listed in [`RANGES`].
pub const ANY: f64 = 1.0e6;
/// Physics steps per env step (`control_dt / physics.schedule.dt`), at most.
pub const MAX_PHYSICS_STEPS: f64 = 1000.0;
/// Cloth or cable substeps per env step (`control_dt / substep`), at most.
pub const MAX_DEFORMABLE_SUBSTEPS: f64 = 2000.0;

/// (dotted path, low, high): every number at the path (each element of an array) must be
/// finite and within [low, high]. A path ending in `.*` covers every field of an object.
pub const RANGES: &[(&str, f64, f64)] = &[
    ("control_dt", 1e-3, 1.0),
    ("action_penalty", 0.0, 1e3),
    ("physics.schedule.dt", 1e-4, 0.05),
    // cube
    ("size", 0.005, 0.1),
    ("mass", 1e-4, 10.0),
    ("goal_radius", 0.0, 0.05),
    ("goal_height", 0.0, 0.05),
    ("goal_yaw", 0.0, std::f64::consts::PI),
    ("goal_min_position", 0.0, 0.05),
    ("goal_min_yaw", 0.0, std::f64::consts::PI),
    ("success_position", 0.0, 0.05),
    ("success_yaw", 0.0, std::f64::consts::PI),
    ("hold_steps", 0.0, 1000.0),
    // cap
    ("cap.*", 1e-4, 0.2),
    ("cap.bottle_mass", 1e-3, 10.0),
    ("pitch", 1e-4, 0.05),
    ("free_turns", 0.01, 10.0),
    ("target_turns", 0.0, 10.0),
    ("static_torque", 0.0, 10.0),
    ("kinetic_ratio", 0.0, 1.0),
    ("viscous", 0.0, 10.0),
    ("friction", 0.0, 10.0),
    ("remove_height", 1e-4, 0.5),
    ("fall_tilt", 0.0, std::f64::consts::PI),
    ("reward.*", 0.0, 1e3),
    ("reward.clip", 1e-6, 10.0),
    ("reward.lift_clip", 1e-6, 1.0),
    // cloth and cable
    ("cloth.n", 2.0, 64.0),
    ("cloth.substep", 1e-5, 0.05),
    ("cloth.iterations", 1.0, 64.0),
    ("cloth.thickness", 1e-5, 0.01),
    ("cloth.damping", 0.0, 1e3),
    ("cloth.pinch_force", 0.0, 1e3),
    ("cloth.pinch_reach", 0.0, 0.05),
    ("cloth.shear_compliance", 0.0, 1.0),
    ("particle_grid", 0.0, 64.0),
    ("folds", 1.0, 2.0),
    ("yaw", 0.0, std::f64::consts::PI),
    ("offset", 0.0, 0.05),
    ("hover", 0.0, 0.05),
    ("success_threshold", 0.0, 1.0),
    ("cable.length", 0.01, 1.0),
    ("cable.n", 3.0, 400.0),
    ("cable.radius", 1e-4, 0.05),
    ("cable.linear_density", 1e-4, 10.0),
    ("cable.stretch_compliance", 0.0, 1.0),
    ("cable.bend_compliance", 0.0, 1e3),
    ("cable.table_friction", 0.0, 10.0),
    ("cable.tip_friction", 0.0, 10.0),
    ("cable.self_friction", 0.0, 10.0),
    ("cable.damping", 0.0, 1e3),
    ("cable.substep", 1e-5, 0.05),
    ("cable.iterations", 1.0, 64.0),
    ("cable.pinch_force", 0.0, 1e3),
    ("cable.pinch_reach", 0.0, 0.05),
    ("keypoints", 2.0, 400.0),
];

fn range_of(path: &str) -> Option<(f64, f64)> {
    if let Some(&(_, lo, hi)) = RANGES.iter().find(|(p, _, _)| *p == path) {
        return Some((lo, hi));
    }
    let parent = path.rsplit_once('.').map(|(a, _)| a)?;
    RANGES
        .iter()
        .find(|(p, _, _)| p.strip_suffix(".*") == Some(parent))
        .map(|&(_, lo, hi)| (lo, hi))
}

fn walk(v: &Value, path: &str, range: Option<(f64, f64)>, out: &mut Vec<Problem>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                walk(x, &p, range_of(&p), out);
            }
        }
        Value::Array(a) => {
            for x in a {
                walk(x, path, range, out);
            }
        }
        Value::Number(n) => {
            let x = n.as_f64().unwrap_or(f64::INFINITY);
            let (lo, hi) = range.unwrap_or((-ANY, ANY));
            let ok = x.is_finite() && x >= lo && x <= hi;
            if !(ok || out.iter().any(|q| q.field == path)) {
                out.push(Problem::new(
                    path,
                    format!("must be finite and in [{lo}, {hi}], got {x}"),
                ));
            }
        }
        _ => {}
    }
}

/// The problems of a flat config's numbers: each in its range, and the costs together.
pub fn problems(flat: &Value) -> Vec<Problem> {
    let mut out = Vec::new();
    walk(flat, "", None, &mut out);
    if !out.is_empty() {
        return out;
    }
    let num = |p: &str| {
        p.split('.')
            .try_fold(flat, |v, k| v.get(k))
            .and_then(Value::as_f64)
    };
    let control_dt = num("control_dt").unwrap_or(0.05);
    if let Some(dt) = num("physics.schedule.dt") {
        if control_dt / dt > MAX_PHYSICS_STEPS {
            out.push(Problem::new(
                "control_dt",
                format!(
                    "control_dt / physics.schedule.dt must be at most {MAX_PHYSICS_STEPS} physics steps per env step, got {control_dt} / {dt}"
                ),
            ));
        }
    }
    for body in ["cloth", "cable"] {
        if let Some(sub) = num(&format!("{body}.substep")) {
            if control_dt / sub > MAX_DEFORMABLE_SUBSTEPS {
                out.push(Problem::new(
                    format!("{body}.substep"),
                    format!(
                        "control_dt / {body}.substep must be at most {MAX_DEFORMABLE_SUBSTEPS} substeps per env step, got {control_dt} / {sub}"
                    ),
                ));
            }
        }
    }
    out
}
