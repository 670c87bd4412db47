//! The hand design space: a palm with 1 to 6 Delta fingers, the actuator topology
//! (hardware synergies), and the coupled hand FK and IK.
//!
//! Hand frame: origin at the palm centre, z along the finger axes (away from the
//! palm). Finger k sits at `layout.radius * (cos phi_k, sin phi_k, 0)` and is turned
//! so that its leg 0 (the inner leg) points at the palm centre: its frame is the hand
//! frame rotated by `phi_k - 90 deg` about z.
//!
//! "Fingertip" in the kinematic API means the Delta end-effector, the platform centre,
//! as in the paper (`E_D = FK(A_D)`). The TPU contact tip sits at `tip.offset` from the
//! platform (finger frame) and is used by the physics and rendering.

use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::delta::{DeltaGeometry, IkSolution};
use crate::error::{Error, Problem, Result};

pub const MAX_FINGERS: usize = 6;
/// The largest hand TOML accepted, bytes (a six-finger hand with overrides is about 2 kB).
pub const MAX_TOML_BYTES: usize = 64 * 1024;
/// The range of every length of a hand spec, m: a finger's `base_radius`, `ee_radius`,
/// `link_length` and `stroke` ([`crate::delta::DeltaGeometry::problems`]), the tip's
/// radius and each offset component (in magnitude), `layout.radius` and
/// `layout.coupling_link_length`.
pub const LENGTH_RANGE: (f64, f64) = (1e-4, 0.5);
/// The mount's position components lie within this distance, m; its angles within 2 pi
/// times this many turns.
pub const MOUNT_RANGE: f64 = 10.0;
/// The largest `layout.radius`, m (the paper's hands: 0.035; the tasks' worlds end an
/// episode at a body 0.5 m from its place).
pub const LAYOUT_RADIUS_MAX: f64 = 0.15;

/// The field names of a hand TOML (an error may name these, never other text of the file).
const FIELD_NAMES: &[&str] = &[
    "name",
    "num_actuators",
    "geometry",
    "base_radius",
    "ee_radius",
    "link_length",
    "stroke",
    "tip",
    "radius",
    "offset",
    "layout",
    "coupling_link_length",
    "mount",
    "position",
    "rpy",
    "fingers",
    "angle",
    "actuators",
];

/// A TOML error as line, column and message, never the text it came from (a hand path
/// may name any file).
fn toml_error(e: &toml::de::Error, text: &str) -> Error {
    let at = e.span().map(|s| {
        let before = &text[..s.start.min(text.len())];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        // The key of that line, only if it is one of the spec's own field names.
        let key = text[before.len() - before.rsplit('\n').next().map_or(0, str::len)..]
            .split(['=', '\n'])
            .next()
            .map(str::trim)
            .filter(|k| FIELD_NAMES.contains(k));
        match key {
            Some(k) => format!("line {line}, column {col} (field `{k}`): "),
            None => format!("line {line}, column {col}: "),
        }
    });
    Error::Toml(format!("{}{}", at.unwrap_or_default(), e.message().trim()))
}

/// The TPU fingertip on the platform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TipSpec {
    /// Radius of the contact sphere, m (the TPU tip is about 6 mm).
    pub radius: f64,
    /// Centre of the contact sphere from the platform centre, finger frame, m. The
    /// pre-bent tip leans toward leg 0, the palm centre (-y), and out along +z.
    pub offset: [f64; 3],
}

impl Default for TipSpec {
    fn default() -> Self {
        Self {
            radius: 0.006,
            offset: [0.0, -0.003, 0.012],
        }
    }
}

/// Where the palm is mounted in the world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountSpec {
    /// Palm centre in the world, m.
    pub position: [f64; 3],
    /// Orientation of the hand frame in the world, roll-pitch-yaw (x, then y, then z,
    /// extrinsic), rad. The default `[pi, 0, 0]` is palm down: fingers along world -z.
    pub rpy: [f64; 3],
}

impl Default for MountSpec {
    fn default() -> Self {
        Self {
            position: [0.0, 0.0, 0.12],
            rpy: [std::f64::consts::PI, 0.0, 0.0],
        }
    }
}

/// Placement of the fingers on the palm (paper section III-C).
///
/// The paper's hand parameters map here as follows. `A_d`, the angle between
/// neighbouring fingertips, is the spacing of `fingers[k].angle` (90 deg for the
/// four-finger hands, fingers at 45 + k*90 deg). `A_c`, the coupling link length, is
/// the bar joining a shared actuator to the legs it drives; it is recorded as
/// `coupling_link_length` for the hardware but does not enter the kinematics (a
/// shared actuator moves its legs rigidly together). `A_h`, the actuation distance of
/// the centre actuator, is not a design parameter here: it is the state of that
/// actuator, and sweeping it changes the hand's instantaneous workspace (paper Fig. 3c).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayoutSpec {
    /// Radius of the circle through the finger base centres, m (paper hands: 0.035,
    /// that is `D_b + 15 mm`, as in the public DeltaHands code).
    pub radius: f64,
    /// `A_c`, coupling link length, m (paper: 0.020). Informational, see above.
    pub coupling_link_length: f64,
}

/// One finger: where it sits and which actuator drives each of its legs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerSpec {
    /// Angle of the finger's base centre around the palm, rad.
    pub angle: f64,
    /// Actuator index driving legs 0 (inner), 1 and 2.
    pub actuators: [usize; 3],
    /// Per-finger geometry; the hand's `geometry` when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geometry: Option<DeltaGeometry>,
}

/// A DeltaHand design, as written in TOML. Validate it with [`Hand::new`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandSpec {
    /// Name of the design (preset name or the user's).
    pub name: String,
    /// Number of actuators `m`; actuator indices run over `0..m`.
    pub num_actuators: usize,
    /// Finger geometry shared by every finger without an override.
    pub geometry: DeltaGeometry,
    pub tip: TipSpec,
    pub layout: LayoutSpec,
    pub mount: MountSpec,
    /// 1 to 6 fingers.
    pub fingers: Vec<FingerSpec>,
}

impl HandSpec {
    /// Parse a hand TOML: at most [`MAX_TOML_BYTES`], every array of its exact length.
    pub fn from_toml(text: &str) -> Result<HandSpec> {
        if text.len() > MAX_TOML_BYTES {
            return Err(Error::Toml(format!(
                "the hand TOML is {} bytes, more than the largest accepted ({MAX_TOML_BYTES})",
                text.len()
            )));
        }
        let table: toml::Table = toml::from_str(text).map_err(|e| toml_error(&e, text))?;
        check_array_lengths(&toml::Value::Table(table.clone()), "")?;
        if let Some(toml::Value::Array(f)) = table.get("fingers") {
            if f.len() > MAX_FINGERS {
                return Err(Error::Config(vec![Problem::new(
                    "fingers",
                    format!("a hand has 1 to {MAX_FINGERS} fingers, got {}", f.len()),
                )]));
            }
        }
        toml::from_str(text).map_err(|e| toml_error(&e, text))
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a HandSpec always serialises")
    }

    /// Every problem with this spec, each naming its field: the counts, the default
    /// geometry, the tip, layout and mount, each finger, the fingers' overlap, and (when
    /// nothing else is wrong) the coupling's rank.
    pub fn problems(&self) -> Vec<Problem> {
        let mut out = Vec::new();
        self.count_problems(&mut out);
        if !out.is_empty() {
            // Nothing else is looked at (a huge count would allocate or repeat per pair).
            return out;
        }
        out.extend(self.geometry.problems("geometry"));
        self.tip_layout_mount_problems(&mut out);
        self.finger_problems(&mut out);
        self.overlap_problems(&mut out);
        if out.is_empty() {
            let c = self.coupling_matrix();
            let rank = c.clone().svd(false, false).rank(1e-9);
            if rank < self.num_actuators {
                out.push(Problem::new(
                    "fingers",
                    format!(
                        "the coupling matrix has rank {rank} < num_actuators {}",
                        self.num_actuators
                    ),
                ));
            }
        }
        out
    }

    /// The number of fingers and of actuators.
    fn count_problems(&self, out: &mut Vec<Problem>) {
        let n = self.fingers.len();
        if n == 0 || n > MAX_FINGERS {
            out.push(Problem::new(
                "fingers",
                format!("a hand has 1 to {MAX_FINGERS} fingers, got {n}"),
            ));
        }
        if self.num_actuators == 0 || self.num_actuators > 3 * n.max(1) {
            out.push(Problem::new(
                "num_actuators",
                format!(
                    "must be in 1..={} (3 per finger at most), got {}",
                    3 * n.max(1),
                    self.num_actuators
                ),
            ));
        }
    }

    /// The tip's radius and offset, the layout's lengths and the mount.
    fn tip_layout_mount_problems(&self, out: &mut Vec<Problem>) {
        let (lo, hi) = LENGTH_RANGE;
        let tip_fields = [("tip.radius", self.tip.radius)];
        for (f, v) in tip_fields {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                out.push(Problem::new(
                    f,
                    format!("must be a finite length in [{lo}, {hi}] m, got {v}"),
                ));
            }
        }
        if self
            .tip
            .offset
            .iter()
            .any(|v| !(v.is_finite() && v.abs() <= hi))
        {
            out.push(Problem::new(
                "tip.offset",
                format!("must be three finite lengths of at most {hi} m in magnitude"),
            ));
        }
        for (f, v, hi) in [
            ("layout.radius", self.layout.radius, LAYOUT_RADIUS_MAX),
            (
                "layout.coupling_link_length",
                self.layout.coupling_link_length,
                hi,
            ),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                out.push(Problem::new(
                    f,
                    format!("must be a finite length in [0, {hi}] m, got {v}"),
                ));
            }
        }
        let turns = MOUNT_RANGE * std::f64::consts::TAU;
        if self
            .mount
            .position
            .iter()
            .any(|v| !(v.is_finite() && v.abs() <= MOUNT_RANGE))
            || self
                .mount
                .rpy
                .iter()
                .any(|v| !(v.is_finite() && v.abs() <= turns))
        {
            out.push(Problem::new(
                "mount",
                format!(
                    "position must be finite within {MOUNT_RANGE} m and rpy finite within {turns:.1} rad"
                ),
            ));
        }
    }

    /// Each finger's angle, actuators and geometry, and actuators that drive no leg.
    fn finger_problems(&self, out: &mut Vec<Problem>) {
        let mut used = vec![false; self.num_actuators];
        for (k, f) in self.fingers.iter().enumerate() {
            if !(f.angle.is_finite() && f.angle.abs() <= 100.0) {
                out.push(Problem::new(
                    format!("fingers[{k}].angle"),
                    "must be finite and at most 100 rad in magnitude",
                ));
            }
            for (leg, &a) in f.actuators.iter().enumerate() {
                if a >= self.num_actuators {
                    out.push(Problem::new(
                        format!("fingers[{k}].actuators"),
                        format!(
                            "leg {leg} uses actuator {a}, allowed 0..={}",
                            self.num_actuators.saturating_sub(1)
                        ),
                    ));
                } else {
                    used[a] = true;
                }
            }
            let mut sorted = f.actuators;
            sorted.sort_unstable();
            if sorted[0] == sorted[1] || sorted[1] == sorted[2] {
                out.push(Problem::new(
                    format!("fingers[{k}].actuators"),
                    format!(
                        "the three legs of one finger need three different actuators, got {:?}",
                        f.actuators
                    ),
                ));
            }
            if let Some(g) = &f.geometry {
                out.extend(g.problems(&format!("fingers[{k}].geometry")));
            }
        }
        for (a, u) in used.iter().enumerate() {
            if !u {
                out.push(Problem::new(
                    "num_actuators",
                    format!("actuator {a} drives no leg"),
                ));
            }
        }
    }

    /// Fingers whose base circles overlap cannot be built side by side.
    fn overlap_problems(&self, out: &mut Vec<Problem>) {
        let n = self.fingers.len();
        if self.layout.radius.is_finite() && self.fingers.iter().all(|f| f.angle.is_finite()) {
            for i in 0..n {
                for j in (i + 1)..n {
                    let gap = (self.base_centre(i) - self.base_centre(j)).norm();
                    let min =
                        self.finger_geometry(i).base_radius + self.finger_geometry(j).base_radius;
                    if gap < min - 1e-9 {
                        out.push(Problem::new(
                            format!("fingers[{j}].angle"),
                            format!(
                                "finger {j}'s base is {:.1} mm from finger {i}'s; base circles \
                                 need {:.1} mm (raise layout.radius or spread the angles)",
                                gap * 1e3,
                                min * 1e3
                            ),
                        ));
                    }
                }
            }
        }
    }

    pub fn finger_geometry(&self, k: usize) -> DeltaGeometry {
        self.fingers[k].geometry.unwrap_or(self.geometry)
    }

    fn base_centre(&self, k: usize) -> Vector3<f64> {
        let t = self.fingers[k].angle;
        Vector3::new(
            self.layout.radius * t.cos(),
            self.layout.radius * t.sin(),
            0.0,
        )
    }

    /// `C` (3N x m, 0/1): leg `3k + i` is driven by actuator `fingers[k].actuators[i]`.
    pub fn coupling_matrix(&self) -> DMatrix<f64> {
        let mut c = DMatrix::zeros(3 * self.fingers.len(), self.num_actuators);
        for (k, f) in self.fingers.iter().enumerate() {
            for (i, &a) in f.actuators.iter().enumerate() {
                if a < self.num_actuators {
                    c[(3 * k + i, a)] = 1.0;
                }
            }
        }
        c
    }
}

/// Pose of one finger frame in the hand frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerFrame {
    pub origin: Vector3<f64>,
    pub rotation: Matrix3<f64>,
}

impl FingerFrame {
    #[inline]
    pub fn to_hand(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.origin + self.rotation * p
    }
    #[inline]
    pub fn to_finger(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.transpose() * (p - self.origin)
    }
}

/// Hand IK result.
#[derive(Debug, Clone, PartialEq)]
pub struct HandIk {
    /// Actuator commands, m, clamped to each actuator's stroke.
    pub actuators: Vec<f64>,
    /// Per finger: its own IK reached the target within its stroke.
    pub reachable: Vec<bool>,
}

/// A validated hand with its derived matrices. Built only through [`Hand::new`].
#[derive(Debug, Clone)]
pub struct Hand {
    spec: HandSpec,
    frames: Vec<FingerFrame>,
    geometries: Vec<DeltaGeometry>,
    coupling: DMatrix<f64>,
    projection: DMatrix<f64>,
    /// Upper limit of each actuator, m: the smallest stroke among the legs it drives.
    actuator_stroke: Vec<f64>,
}

impl PartialEq for Hand {
    fn eq(&self, other: &Self) -> bool {
        self.spec == other.spec
    }
}

impl Hand {
    pub fn new(spec: HandSpec) -> Result<Hand> {
        let problems = spec.problems();
        if !problems.is_empty() {
            return Err(Error::Config(problems));
        }
        let n = spec.fingers.len();
        let frames = (0..n)
            .map(|k| {
                let phi = spec.fingers[k].angle;
                FingerFrame {
                    origin: spec.base_centre(k),
                    rotation: *Rotation3::from_axis_angle(
                        &Vector3::z_axis(),
                        phi - std::f64::consts::FRAC_PI_2,
                    )
                    .matrix(),
                }
            })
            .collect();
        let geometries: Vec<_> = (0..n).map(|k| spec.finger_geometry(k)).collect();
        let coupling = spec.coupling_matrix();
        let ctc = coupling.transpose() * &coupling;
        let projection =
            ctc.try_inverse().expect("full column rank was validated") * coupling.transpose();
        let mut actuator_stroke = vec![f64::INFINITY; spec.num_actuators];
        for (k, f) in spec.fingers.iter().enumerate() {
            for &a in &f.actuators {
                actuator_stroke[a] = actuator_stroke[a].min(geometries[k].stroke);
            }
        }
        Ok(Hand {
            spec,
            frames,
            geometries,
            coupling,
            projection,
            actuator_stroke,
        })
    }

    pub fn from_toml(text: &str) -> Result<Hand> {
        Hand::new(HandSpec::from_toml(text)?)
    }

    pub fn spec(&self) -> &HandSpec {
        &self.spec
    }
    pub fn num_fingers(&self) -> usize {
        self.frames.len()
    }
    pub fn num_actuators(&self) -> usize {
        self.spec.num_actuators
    }
    pub fn frames(&self) -> &[FingerFrame] {
        &self.frames
    }
    pub fn geometry(&self, k: usize) -> &DeltaGeometry {
        &self.geometries[k]
    }
    /// `C`, 3N x m.
    pub fn coupling(&self) -> &DMatrix<f64> {
        &self.coupling
    }
    /// `P = (C^T C)^-1 C^T`, m x 3N.
    pub fn projection(&self) -> &DMatrix<f64> {
        &self.projection
    }
    pub fn actuator_stroke(&self) -> &[f64] {
        &self.actuator_stroke
    }

    /// Leg actuations of finger k from the hand's actuator vector.
    #[inline]
    pub fn finger_actuation(&self, k: usize, actuators: &[f64]) -> Vector3<f64> {
        let a = &self.spec.fingers[k].actuators;
        Vector3::new(actuators[a[0]], actuators[a[1]], actuators[a[2]])
    }

    /// Hand FK: platform centres of all fingers in the hand frame, for `m` actuator
    /// positions (m). `Err` names `actuators` when a value leaves its stroke.
    pub fn fk(&self, actuators: &[f64]) -> Result<Vec<Vector3<f64>>> {
        self.check_actuators(actuators)?;
        Ok((0..self.num_fingers())
            .map(|k| self.fk_finger_unchecked(k, actuators))
            .collect())
    }

    /// FK of finger k without range checks (the actuators are assumed in stroke,
    /// where the legs are known to close).
    #[inline]
    pub fn fk_finger_unchecked(&self, k: usize, actuators: &[f64]) -> Vector3<f64> {
        let a = self.finger_actuation(k, actuators);
        let p = self.geometries[k]
            .fk(&a)
            .expect("legs close over the validated stroke");
        self.frames[k].to_hand(&p)
    }

    /// Contact-tip centre of finger k in the hand frame (platform + tip offset).
    pub fn tip_from_platform(&self, k: usize, platform_hand: &Vector3<f64>) -> Vector3<f64> {
        let o = self.spec.tip.offset;
        platform_hand + self.frames[k].rotation * Vector3::new(o[0], o[1], o[2])
    }

    fn check_actuators(&self, actuators: &[f64]) -> Result<()> {
        if actuators.len() != self.num_actuators() {
            return Err(Error::argument(
                "actuators",
                format!(
                    "expected {} values (one per actuator), got {}",
                    self.num_actuators(),
                    actuators.len()
                ),
            ));
        }
        for (j, &v) in actuators.iter().enumerate() {
            let s = self.actuator_stroke[j];
            if !v.is_finite() || v < -crate::delta::TOLERANCE || v > s + crate::delta::TOLERANCE {
                return Err(Error::argument(
                    "actuators",
                    format!("actuator {j} = {v} m is outside its stroke [0, {s}] m"),
                ));
            }
        }
        Ok(())
    }

    /// Per-finger IK of platform targets in the hand frame: unclamped leg actuations
    /// (3N, finger by finger) and per-finger reachability.
    pub fn finger_ik(&self, targets: &[Vector3<f64>]) -> (Vec<f64>, Vec<bool>) {
        let mut legs = Vec::with_capacity(3 * targets.len());
        let mut ok = Vec::with_capacity(targets.len());
        for (k, t) in targets.iter().enumerate() {
            let IkSolution {
                actuation,
                reachable,
            } = self.geometries[k].ik(&self.frames[k].to_finger(t));
            legs.extend_from_slice(actuation.as_slice());
            ok.push(reachable);
        }
        (legs, ok)
    }

    /// Hand IK: per-finger IK, projection `P` onto the actuators, clamp to the stroke.
    /// The clamp is part of the documented contract of hand IK (the paper's
    /// `A = P * IK(E)` followed by the actuators' travel limits).
    pub fn ik(&self, targets: &[Vector3<f64>]) -> Result<HandIk> {
        if targets.len() != self.num_fingers() {
            return Err(Error::argument(
                "tips",
                format!(
                    "expected {} fingertip targets, got {}",
                    self.num_fingers(),
                    targets.len()
                ),
            ));
        }
        if targets.iter().any(|t| !t.iter().all(|v| v.is_finite())) {
            return Err(Error::argument("tips", "values must be finite"));
        }
        let (legs, reachable) = self.finger_ik(targets);
        let mut actuators = vec![0.0; self.num_actuators()];
        self.project_legs(&legs, &mut actuators);
        Ok(HandIk {
            actuators,
            reachable,
        })
    }

    /// `out = clamp(P legs)`; P is sparse in practice, but m x 3N is at most 18 x 18.
    pub fn project_legs(&self, legs: &[f64], out: &mut [f64]) {
        let p = &self.projection;
        for (j, o) in out.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (l, &v) in legs.iter().enumerate() {
                acc += p[(j, l)] * v;
            }
            *o = acc.clamp(0.0, self.actuator_stroke[j]);
        }
    }
}

/// Every array of a hand TOML has its exact length (3: `tip.offset`, `mount.position`,
/// `mount.rpy`, `fingers[k].actuators`): a longer or shorter one is an error naming it,
/// never cut.
fn check_array_lengths(v: &toml::Value, path: &str) -> Result<()> {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                check_array_lengths(x, &p)?;
            }
        }
        toml::Value::Array(a) if path == "fingers" => {
            for (i, x) in a.iter().enumerate() {
                check_array_lengths(x, &format!("fingers[{i}]"))?;
            }
        }
        toml::Value::Array(a) if a.len() != 3 => {
            return Err(Error::Config(vec![Problem::new(
                path,
                format!("must have exactly 3 elements, got {}", a.len()),
            )]));
        }
        _ => {}
    }
    Ok(())
}
