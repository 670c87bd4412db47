//! The paper's characterisation experiments (section IV), run in simulation on one
//! finger with the same schedule as everything else.
//!
//! The finger stands palm-down-side up (finger axis along world +z, palm at the origin),
//! with the contact on the finger axis: the paper fixed a cube end-effector to the
//! platform for these measurements, so the pre-bent tip's lean is left out (offset 0).
//! A flat plate, a kinematic box, approaches the tip along the test direction until the
//! tip feels 0.2 N, then the finger moves its target `min(5 mm, remaining stroke)`
//! further toward the plate (the "actuation toward the plate" is measured in fingertip
//! space: 5 mm of platform travel as the rigid FK would make it), holds, and the contact
//! force is averaged over the last 0.1 s.

use deltahands_core::{preset, DeltaGeometry, Error, Hand, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::scene::{ObjectSpec, SceneSpec, Shape};
use crate::world::{PhysicsParams, World};

/// Test directions of the force profile in the finger frame: normal (-Z in the paper's
/// sensor frame, the finger pushing out along its axis) and the four lateral ones.
pub const DIRECTIONS: [(&str, [f64; 3]); 5] = [
    ("normal", [0.0, 0.0, 1.0]),
    ("+X", [1.0, 0.0, 0.0]),
    ("-X", [-1.0, 0.0, 0.0]),
    ("+Y", [0.0, 1.0, 0.0]),
    ("-Y", [0.0, -1.0, 0.0]),
];

const TOUCH: f64 = 0.2;
const PUSH: f64 = 0.005;
const PLATE_HALF: f64 = 0.005;

/// A one-finger rig of geometry `g`.
pub struct Rig {
    pub geometry: DeltaGeometry,
    pub params: PhysicsParams,
    hand: Hand,
}

/// One force measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Grid actuation, m.
    pub actuation: Vector3<f64>,
    /// Direction index into [`DIRECTIONS`].
    pub direction: usize,
    /// Commanded travel toward the plate after touch, m.
    pub distance: f64,
    /// The stroke cut the travel below 5 mm.
    pub stroke_limited: bool,
    /// Force the tip applies to the plate along the direction, N.
    pub force: f64,
}

impl Rig {
    pub fn new(geometry: DeltaGeometry, params: PhysicsParams) -> Result<Rig> {
        let mut spec = preset("one-finger")?;
        spec.geometry = geometry;
        spec.mount.position = [0.0, 0.0, 0.0];
        spec.mount.rpy = [0.0, 0.0, 0.0];
        spec.tip.offset = [0.0, 0.0, 0.0];
        let hand = Hand::new(spec)?;
        Ok(Rig {
            geometry,
            params,
            hand,
        })
    }

    pub fn paper() -> Rig {
        Rig::new(DeltaGeometry::PAPER, PhysicsParams::default()).expect("paper rig")
    }

    fn tip_radius(&self) -> f64 {
        self.hand.spec().tip.radius
    }

    /// The finger frame is the world frame of this rig (one finger at the palm centre,
    /// mount at the origin, unrotated).
    fn world_with_plate(&self, a: &Vector3<f64>, dir: &Vector3<f64>, gap: f64) -> Result<World> {
        let p = self
            .geometry
            .fk(a)
            .ok_or_else(|| Error::argument("actuation", "legs cannot close"))?;
        let centre = p + dir * (self.tip_radius() + gap + PLATE_HALF);
        let rot = UnitQuaternion::rotation_between(&Vector3::z(), dir).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let (roll, pitch, yaw) = rot.euler_angles();
        let scene = SceneSpec {
            table: None,
            objects: vec![ObjectSpec {
                shape: Shape::Box {
                    half_extents: [0.03, 0.03, PLATE_HALF],
                },
                mass: 1.0,
                friction: 0.5,
                position: centre.into(),
                rpy: [roll, pitch, yaw],
                fixed: false,
                kinematic: true,
            }],
            thread: None,
        };
        let mut w = World::new(self.hand.clone(), &scene, self.params)?;
        w.place_actuators(a.as_slice());
        Ok(w)
    }

    fn force_along(w: &World, dir: &Vector3<f64>) -> f64 {
        // The plate pushes the tip back along -dir; the tip's force on the plate is +dir.
        -w.tip_force(0).dot(dir)
    }

    /// Bring the plate to a `TOUCH` contact; returns the world ready to push.
    fn touch(&self, a: &Vector3<f64>, dir: &Vector3<f64>) -> Result<World> {
        let gap = 0.001;
        let mut w = self.world_with_plate(a, dir, gap)?;
        w.steps(5);
        let mut plate = w.object_pose(0);
        let step = 0.00005;
        // Stop at the touch force, or 3 mm past the first contact: a finger near the
        // edge of a weak design softens as it is pushed and may never reach 0.2 N.
        let mut contact_at = None;
        for i in 0..400 {
            let f = Self::force_along(&w, dir);
            if f >= TOUCH {
                break;
            }
            if f > 0.0 && contact_at.is_none() {
                contact_at = Some(i);
            }
            if contact_at.is_some_and(|c| (i - c) as f64 * step > 0.003) {
                break;
            }
            plate = Translation3::from(-dir * step) * plate;
            w.move_kinematic_object(0, plate);
            w.steps(1);
        }
        w.move_kinematic_object(0, plate);
        Ok(w)
    }

    /// Largest travel `<= max` along `dir` from the unloaded platform at `a` that the
    /// stroke allows (bisection on the IK).
    pub fn reachable_travel(&self, a: &Vector3<f64>, dir: &Vector3<f64>, max: f64) -> f64 {
        let p = self.geometry.fk(a).expect("in stroke");
        if self.geometry.ik(&(p + dir * max)).reachable {
            return max;
        }
        let (mut lo, mut hi) = (0.0, max);
        for _ in 0..30 {
            let mid = 0.5 * (lo + hi);
            if self.geometry.ik(&(p + dir * mid)).reachable {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// Touch, then move the target `distance` toward the plate, hold and measure.
    pub fn push(&self, a: &Vector3<f64>, direction: usize, distance: f64) -> Result<Push> {
        let dir = Vector3::from(DIRECTIONS[direction].1);
        let d = self.reachable_travel(a, &dir, distance);
        let mut w = self.touch(a, &dir)?;
        let p = self.geometry.fk(a).expect("in stroke");
        let target = self.geometry.ik(&(p + dir * d)).actuation;
        w.set_actuator_targets(target.as_slice());
        let travel = (target - a).amax();
        let steps =
            (travel / (self.params.actuator.max_speed * self.params.schedule.dt)).ceil() as usize;
        w.steps(steps + 20);
        let hold = (0.1 / self.params.schedule.dt).round().max(1.0) as usize;
        w.steps(hold);
        if let Some(e) = w.physics_error() {
            return Err(Error::argument("experiment", e.to_string()));
        }
        Ok(Push {
            actuation: *a,
            direction,
            distance: d,
            stroke_limited: d < distance - 1e-9,
            force: Self::force_along(&w, &dir),
        })
    }

    /// The force profile over an `n^3` actuation grid (the paper: n = 5, spacing 4 mm,
    /// {0, 4, 8, 12, 16} mm), every direction.
    pub fn force_profile(&self, n: usize) -> Result<Vec<Push>> {
        let spacing = 0.004 * 4.0 / (n.max(2) - 1) as f64;
        let mut out = Vec::with_capacity(n * n * n * 5);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let a = Vector3::new(i as f64, j as f64, k as f64) * spacing;
                    for d in 0..DIRECTIONS.len() {
                        out.push(self.push(&a, d, PUSH)?);
                    }
                }
            }
        }
        Ok(out)
    }

    /// Largest force toward -Y (the closing direction of a finger on a hand, toward the
    /// palm centre) at platform position `p`, ramping the target until the force stops
    /// growing (buckling) or the stroke ends.
    pub fn max_lateral_force(&self, p: &Vector3<f64>) -> Result<f64> {
        let sol = self.geometry.ik(p);
        if !sol.reachable {
            return Err(Error::argument("p", "the test point is out of reach"));
        }
        let a = sol.actuation;
        let dir = Vector3::new(0.0, -1.0, 0.0);
        let mut w = self.touch(&a, &dir)?;
        let max_travel = self.reachable_travel(&a, &dir, 0.030);
        let mut best: f64 = 0.0;
        let mut d = 0.0;
        while d < max_travel {
            d = (d + 0.001).min(max_travel);
            let target = self.geometry.ik(&(p + dir * d)).actuation;
            w.set_actuator_targets(target.as_slice());
            w.steps(10);
            best = best.max(Self::force_along(&w, &dir));
        }
        Ok(best)
    }

    /// The four test points of the buckling experiment: at mid stroke height, on the
    /// finger's y axis (the closing direction, toward the palm centre at -y), at 35, 45,
    /// 55 and 65 % of the reachable y range from the outer end: the middle of the range,
    /// where a grasp closes (the paper does not give its points).
    pub fn buckling_points(&self) -> Vec<Vector3<f64>> {
        let z = self
            .geometry
            .fk(&Vector3::repeat(0.5 * self.geometry.stroke))
            .expect("in stroke")
            .z;
        let reach = |y: f64| self.geometry.ik(&Vector3::new(0.0, y, z)).reachable;
        let ys: Vec<f64> = (0..=2000)
            .map(|i| 0.05 - 0.1 * i as f64 / 2000.0)
            .filter(|&y| reach(y))
            .collect();
        let (hi, lo) = (ys[0], ys[ys.len() - 1]);
        [0.35, 0.45, 0.55, 0.65]
            .iter()
            .map(|f| Vector3::new(0.0, hi - f * (hi - lo), z))
            .collect()
    }

    /// Mean lateral force over the four lateral directions from the home position (mid
    /// stroke) for each travel in `distances` (m). Each push is limited by the stroke.
    pub fn lateral_vs_distance(&self, distances: &[f64]) -> Result<Vec<f64>> {
        let home = Vector3::repeat(0.5 * self.geometry.stroke);
        distances
            .iter()
            .map(|&d| {
                let mut sum = 0.0;
                for dir in 1..5 {
                    sum += self.push(&home, dir, d)?.force;
                }
                Ok(sum / 4.0)
            })
            .collect()
    }

    /// Unloaded and loaded pose error of the platform against the rigid FK over an
    /// `n^3` grid: (position MAE per axis in m, orientation MAE per axis in rad), and
    /// the same with `load` (N, finger frame) pushing the tip.
    pub fn kinematic_error(&self, n: usize, load: Vector3<f64>) -> Result<[[Vector3<f64>; 2]; 2]> {
        let spacing = self.geometry.stroke * 0.8 / (n.max(2) - 1) as f64;
        let mut sums = [[Vector3::zeros(); 2]; 2];
        let mut count = 0.0;
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let a = Vector3::new(i as f64, j as f64, k as f64) * spacing;
                    let fk = self.geometry.fk(&a).expect("in stroke");
                    for (case, f) in [Vector3::zeros(), load].iter().enumerate() {
                        let mut w =
                            World::new(self.hand.clone(), &SceneSpec::default(), self.params)?;
                        w.place_actuators(a.as_slice());
                        for _ in 0..30 {
                            w.push_tip(0, *f);
                            w.steps(1);
                        }
                        let pose = w.tip_body_pose(0);
                        let err = pose.translation.vector - fk;
                        let (r, p, y) = pose.rotation.euler_angles();
                        sums[case][0] += err.abs();
                        sums[case][1] += Vector3::new(r.abs(), p.abs(), y.abs());
                    }
                    count += 1.0;
                }
            }
        }
        for s in sums.iter_mut().flatten() {
            *s /= count;
        }
        Ok(sums)
    }
}

/// Fingertip workspace size of one finger (x, y, z extents, m) from an `n^3` grid.
pub fn workspace_size(g: &DeltaGeometry, n: usize) -> Vector3<f64> {
    deltahands_core::Extents::of(&g.workspace_samples(n)).size()
}

/// A world with `hand` unrotated at the origin, for experiments on a full hand.
pub fn identity_mount() -> Isometry3<f64> {
    Isometry3::identity()
}

/// Coefficient of determination of the least-squares line through `(x, y)`.
pub fn r_squared(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let slope = sxy / sxx;
    let ss_res: f64 = x
        .iter()
        .zip(y)
        .map(|(a, b)| (b - (my + slope * (a - mx))).powi(2))
        .sum();
    let ss_tot: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    (slope, 1.0 - ss_res / ss_tot)
}
