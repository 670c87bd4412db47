//! The paper's grasp sampling (section V-A.2) and the contacts of each sample.
//!
//! Poses: the palm faces down on the object's vertical axis at `heights` heights and at
//! the yaws 0, 45, 90 and 135 deg. A pose's height is that of the fingertip centres in
//! the pre-grasp; the heights run evenly from the lowest the palm allows (its face
//! `palm_clearance` above the object's top, tips above the table) to the object's top.
//!
//! Pre-grasp: the hand closes from fully open along its open/close motion, the radius of
//! the `circle` software synergy (twist 0, middle height); each fingertip stops at its own
//! first touch of the object. A pose's pre-grasp radius is drawn uniformly between the
//! first tip's touch and `squeeze` past the last tip's. A pose where the open hand already
//! cuts the object has no pre-grasp and its samples are failures. Every hand closes along
//! the same tip paths (the motion is exactly reachable by the 5-, 9- and 12-actuator
//! couplings alike).
//!
//! Samples: from the pre-grasp, every actuator is drawn on its own, uniformly within
//! `actuator_range` of its pre-grasp value and clamped to its stroke. With
//! [`SampleSpace::Synergy`] each latent dimension of a software synergy is drawn instead
//! (the same physical range: metres of radius or height, metres of arc for a twist).
//!
//! Contacts, a geometric model of closing onto the fixed object: each fingertip sphere
//! moves in a straight line from its fully open position to its commanded position and
//! stops where it first touches the object (the soft finger's compliance takes up the rest
//! of the actuators' travel) or the table (then it touches only the table). A tip that
//! ends within `contact_tolerance` of the object without reaching it touches it too. The
//! contact point is the object's surface point nearest the tip centre, the normal the
//! direction from the centre to it.

use deltahands_core::{Error, Hand, Result, Synergy};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;

use crate::metric::{quality, Contact, MetricParams, Quality};
use crate::objects::GraspObject;

/// How the samples around a pre-grasp are drawn.
#[derive(Debug, Clone)]
pub enum SampleSpace {
    /// Every actuator on its own (the paper's fine-tuning).
    Actuators,
    /// Every latent dimension of this software synergy on its own.
    Synergy(Synergy),
}

/// A hand as the evaluation uses it.
#[derive(Debug, Clone)]
pub struct GraspHand {
    /// `paper-9`, or `paper-9:synergy:circle` when sampled in a synergy's latent space.
    pub label: String,
    pub hand: Hand,
    pub space: SampleSpace,
    /// The open/close motion.
    circle: Synergy,
}

impl GraspHand {
    /// `space` is `actuators` or `synergy:<name>`.
    pub fn new(label: impl Into<String>, hand: Hand, space: &str) -> Result<GraspHand> {
        let circle = Synergy::by_name("circle", &hand)?;
        let space = match space.split_once(':') {
            None if space == "actuators" => SampleSpace::Actuators,
            Some(("synergy", name)) => SampleSpace::Synergy(Synergy::by_name(name, &hand)?),
            _ => {
                return Err(Error::argument(
                    "space",
                    format!("allowed `actuators` or `synergy:<name>`, got `{space}`"),
                ))
            }
        };
        Ok(GraspHand {
            label: label.into(),
            hand,
            space,
            circle,
        })
    }

    /// Actuators of the open/close motion at radius latent `r` in [-1, 1] (+1 open).
    fn closing(&self, r: f64) -> Vec<f64> {
        self.actuators_at(&self.circle, &[r, 0.0, 0.0])
    }

    fn actuators_at(&self, syn: &Synergy, z: &[f64]) -> Vec<f64> {
        self.hand
            .ik(&syn.targets_unchecked(z))
            .expect("synergy targets are finite and one per finger")
            .actuators
    }

    /// Fingertip centres in the hand frame for in-stroke actuators.
    fn tips(&self, actuators: &[f64]) -> Vec<Vector3<f64>> {
        (0..self.hand.num_fingers())
            .map(|k| {
                let p = self.hand.fk_finger_unchecked(k, actuators);
                self.hand.tip_from_platform(k, &p)
            })
            .collect()
    }
}

/// Parameters of the sampling and of the contact model.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplingParams {
    /// Palm heights per yaw (the paper: 20).
    pub heights: usize,
    /// Palm yaws about the vertical, rad (the paper: 0, 45, 90, 135 deg).
    pub yaws: Vec<f64>,
    /// How far past the last fingertip's touch the pre-grasp radius may close, m (of
    /// the circle synergy's radius).
    pub squeeze: f64,
    /// Half-width of each actuator's uniform draw around the pre-grasp, m.
    pub actuator_range: f64,
    /// A fingertip sphere this close to the object touches it, m.
    pub contact_tolerance: f64,
    /// Smallest gap between the palm face and the object's top, and between the
    /// fingertip spheres and the table at the lowest pose, m.
    pub palm_clearance: f64,
    pub metric: MetricParams,
}

impl Default for SamplingParams {
    fn default() -> Self {
        Self {
            heights: 20,
            yaws: [0.0f64, 45.0, 90.0, 135.0]
                .iter()
                .map(|d| d.to_radians())
                .collect(),
            squeeze: 0.005,
            actuator_range: 0.004,
            contact_tolerance: 0.001,
            palm_clearance: 0.002,
            metric: MetricParams::default(),
        }
    }
}

impl SamplingParams {
    /// Every field checked, each error naming it.
    pub fn check(&self) -> Result<()> {
        self.metric.check()?;
        if self.heights == 0 {
            return Err(Error::argument("heights", "need at least one height"));
        }
        if self.yaws.is_empty() || self.yaws.iter().any(|y| !y.is_finite()) {
            return Err(Error::argument(
                "yaws",
                "need at least one yaw, all finite (rad)",
            ));
        }
        let lengths = [
            ("squeeze", self.squeeze),
            ("actuator_range", self.actuator_range),
            ("contact_tolerance", self.contact_tolerance),
            ("palm_clearance", self.palm_clearance),
        ];
        for (name, v) in lengths {
            if !v.is_finite() || v < 0.0 {
                return Err(Error::argument(
                    name,
                    format!("must be a finite length >= 0 m, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// One palm pose with its pre-grasp.
#[derive(Debug, Clone)]
pub struct PalmPose {
    /// Hand frame to world (object frame: the table top is z = 0).
    pub palm: Isometry3<f64>,
    /// World height of the tip centres in the pre-grasp, m.
    pub height: f64,
    pub yaw: f64,
    /// Tip centres of the fully open hand, world, m.
    pub open_tips: Vec<Vector3<f64>>,
    /// Radius latents where the first and the last tip touch as the hand closes; `None`
    /// when the open hand cuts the object.
    pub pregrasp: Option<(f64, f64)>,
}

/// One sampled grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Index into the poses.
    pub pose: usize,
    /// The commanded actuators, m.
    pub actuators: Vec<f64>,
    /// Per finger, its contact with the object.
    pub contacts: Vec<Option<Contact>>,
    pub quality: Quality,
}

fn world(palm: &Isometry3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    (palm * Point3::from(*p)).coords
}

/// Gap between a tip sphere of `radius` at `x` and the object (negative: overlap).
fn gap(object: &GraspObject, x: &Vector3<f64>, radius: f64) -> f64 {
    object.nearest(x).distance - radius
}

/// A touch closer than this ends the sphere tracing, m.
const TOUCH: f64 = 1e-6;

/// The contact of a tip sphere of `radius` moving from `start` to `end` (world, m).
pub fn tip_contact(
    object: &GraspObject,
    start: &Vector3<f64>,
    end: &Vector3<f64>,
    radius: f64,
    tolerance: f64,
) -> Option<Contact> {
    let d = end - start;
    let len = d.norm();
    // The table stops the tip where the sphere reaches z = 0.
    let t_table = if end.z >= start.z || end.z > radius {
        f64::INFINITY
    } else {
        ((start.z - radius) / (start.z - end.z)).max(0.0)
    };
    let contact_at = |x: &Vector3<f64>| {
        let n = object.nearest(x);
        let normal = (n.point - x).try_normalize(1e-12)?;
        Some(Contact {
            point: n.point,
            normal,
        })
    };
    // Sphere tracing: the distance to the object bounds the free travel.
    let mut t = 0.0;
    for _ in 0..200 {
        let x = start + d * t;
        let g = gap(object, &x, radius);
        if g <= TOUCH {
            return if t <= t_table { contact_at(&x) } else { None };
        }
        if len < 1e-12 {
            break;
        }
        t += g / len;
        if t > 1.0 {
            break;
        }
    }
    if t_table <= 1.0 {
        return None;
    }
    (gap(object, end, radius) <= tolerance)
        .then(|| contact_at(end))
        .flatten()
}

/// The palm poses and pre-grasps of `hand` on `object`, height by height within yaw.
pub fn palm_poses(
    hand: &GraspHand,
    object: &GraspObject,
    params: &SamplingParams,
) -> Vec<PalmPose> {
    let r_tip = hand.hand.spec().tip.radius;
    let open = hand.tips(&hand.closing(1.0));
    // Tip depth below the palm face in the pre-grasp (the motion keeps it constant).
    let depth = open.iter().map(|t| t.z).fold(f64::INFINITY, f64::min);
    let lowest = (object.top + params.palm_clearance - depth).max(r_tip + params.palm_clearance);
    let highest = object.top;
    let mut out = Vec::with_capacity(params.yaws.len() * params.heights);
    for &yaw in &params.yaws {
        for i in 0..params.heights {
            let f = if params.heights > 1 {
                i as f64 / (params.heights - 1) as f64
            } else {
                0.5
            };
            let height = lowest + f * (highest - lowest).max(0.0);
            let palm = Isometry3::from_parts(
                Translation3::new(object.center.x, object.center.y, height + depth),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
                    * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            );
            let open_tips: Vec<Vector3<f64>> = open.iter().map(|t| world(&palm, t)).collect();
            let pregrasp = touches(hand, object, &palm, r_tip);
            out.push(PalmPose {
                palm,
                height,
                yaw,
                open_tips,
                pregrasp,
            });
        }
    }
    out
}

/// The radius latents at which the first and the last fingertip touch the object as the
/// hand closes (each tip stops at its own first touch): the last is -1 when some tip
/// closes fully without a touch. `None` when a tip touches already fully open.
fn touches(
    hand: &GraspHand,
    object: &GraspObject,
    palm: &Isometry3<f64>,
    r_tip: f64,
) -> Option<(f64, f64)> {
    let touching = |k: usize, r: f64| {
        let t = hand.tips(&hand.closing(r))[k];
        gap(object, &world(palm, &t), r_tip) <= 0.0
    };
    let steps = 100;
    let mut first = f64::NEG_INFINITY;
    let mut last = f64::INFINITY;
    for k in 0..hand.hand.num_fingers() {
        if touching(k, 1.0) {
            return None;
        }
        let mut rk = -1.0;
        let mut prev = 1.0;
        for i in 1..=steps {
            let r = 1.0 - 2.0 * i as f64 / steps as f64;
            if touching(k, r) {
                let (mut hi, mut lo) = (prev, r);
                for _ in 0..30 {
                    let mid = 0.5 * (hi + lo);
                    if touching(k, mid) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                rk = hi;
                break;
            }
            prev = r;
        }
        first = first.max(rk);
        last = last.min(rk);
    }
    Some((first, last))
}

/// A well-mixed 64-bit hash (splitmix64's finaliser).
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn name_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    })
}

/// Sample `i` of `hand` on `object`. Its random stream depends on the seed, the object
/// and `i` only, so every hand sees the same poses and pre-grasp radii (common random numbers)
/// and no thread schedule can change a sample.
pub fn sample(
    hand: &GraspHand,
    object: &GraspObject,
    poses: &[PalmPose],
    params: &SamplingParams,
    seed: u64,
    i: usize,
) -> Sample {
    let p = i % poses.len();
    let pose = &poses[p];
    let mut rng = Pcg64::seed_from_u64(mix(seed ^ mix(name_hash(object.id) ^ mix(i as u64))));
    let n = hand.hand.num_fingers();
    let Some((first, last)) = pose.pregrasp else {
        return Sample {
            pose: p,
            actuators: hand.closing(1.0),
            contacts: vec![None; n],
            quality: Quality::NONE,
        };
    };
    let radius = &hand.circle.dims[0];
    let half = 0.5 * (radius.high - radius.low);
    let deepest = (last - params.squeeze / half).max(-1.0);
    let r = rng.random_range(deepest..=first);
    let w = params.actuator_range;
    let actuators = match &hand.space {
        SampleSpace::Actuators => {
            let mut a = hand.closing(r);
            for (j, v) in a.iter_mut().enumerate() {
                let s = hand.hand.actuator_stroke()[j];
                *v = (*v + rng.random_range(-w..=w)).clamp(0.0, s);
            }
            a
        }
        SampleSpace::Synergy(syn) => {
            let z = synergy_latent(syn, &hand.circle, r, w, &mut rng);
            hand.actuators_at(syn, &z)
        }
    };
    let r_tip = hand.hand.spec().tip.radius;
    let contacts: Vec<Option<Contact>> = hand
        .tips(&actuators)
        .iter()
        .zip(&pose.open_tips)
        .map(|(t, start)| {
            tip_contact(
                object,
                start,
                &world(&pose.palm, t),
                r_tip,
                params.contact_tolerance,
            )
        })
        .collect();
    let touching: Vec<Contact> = contacts.iter().flatten().copied().collect();
    let quality = if touching.len() >= 2 {
        quality(&touching, &object.center, object.rho, &params.metric)
    } else {
        Quality::NONE
    };
    Sample {
        pose: p,
        actuators,
        contacts,
        quality,
    }
}

/// A latent vector of `syn` near the pre-grasp of radius latent `r` of the circle
/// synergy, each dimension drawn on its own within `w` m (m of arc for an angle): a
/// radius or spread starts at the pre-grasp's radius, every other dimension (height,
/// twist, centre) at its middle, as in the pre-grasp.
fn synergy_latent(syn: &Synergy, circle: &Synergy, r: f64, w: f64, rng: &mut Pcg64) -> Vec<f64> {
    let rc = &circle.dims[0];
    let radius_m = rc.low + 0.5 * (r + 1.0) * (rc.high - rc.low);
    syn.dims
        .iter()
        .map(|d| {
            let half = 0.5 * (d.high - d.low);
            let centre = match d.name {
                "radius" | "spread" => (radius_m - d.low) / half - 1.0,
                _ => 0.0,
            };
            let width = if d.unit == "rad" { w / radius_m } else { w };
            (centre + rng.random_range(-width..=width) / half).clamp(-1.0, 1.0)
        })
        .collect()
}

/// Samples `range` of `hand` on `object`, in order, computed on rayon's threads.
pub fn evaluate(
    hand: &GraspHand,
    object: &GraspObject,
    poses: &[PalmPose],
    params: &SamplingParams,
    seed: u64,
    range: std::ops::Range<usize>,
) -> Vec<Sample> {
    range
        .into_par_iter()
        .map(|i| sample(hand, object, poses, params, seed, i))
        .collect()
}
