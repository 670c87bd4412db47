//! Rigid-link kinematics of one linear Delta finger, closed form.
//!
//! Finger frame: origin at the centre of the base circle, in the plane of the carriages
//! at zero actuation; z along the finger axis, pointing away from the palm (the
//! fingertip has z > 0); the axis of leg 0 sits at -90 deg (on -y), leg 1 at +30 deg
//! and leg 2 at +150 deg. Actuation `a_i` in `[0, stroke]` moves carriage i along +z.
//!
//! Leg i is a parallelogram of length `L` from the carriage at `D_b u_i + a_i z` to the
//! platform joint at `p + D_e u_i`, so with `r = D_b - D_e` the constraint is
//! `|p_xy - r u_i|^2 + (p_z - a_i)^2 = L^2`: p lies on three spheres of radius `L`
//! centred at `c_i = r u_i + a_i z`. FK is their intersection (the root away from the
//! palm), IK is one square root per leg.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::Problem;

/// Angles of the three leg axes in the finger frame, radians.
pub const LEG_ANGLES: [f64; 3] = [
    -std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_6,
    5.0 * std::f64::consts::FRAC_PI_6,
];

/// Unit vector of leg i's axis in the finger's base plane.
#[inline]
pub fn leg_dir(i: usize) -> Vector3<f64> {
    let t = LEG_ANGLES[i];
    Vector3::new(t.cos(), t.sin(), 0.0)
}

/// Tolerance on actuation limits and on the leg-closure radicand, metres.
pub const TOLERANCE: f64 = 1e-12;

/// Geometry of one linear Delta finger. All lengths in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeltaGeometry {
    /// `D_b`: finger centre to each actuator axis, m.
    pub base_radius: f64,
    /// `D_e`: platform centre to each link joint, m.
    pub ee_radius: f64,
    /// `D_l`: length of each parallelogram link, m.
    pub link_length: f64,
    /// Actuator stroke `s`: each `a_i` lies in `[0, s]`, m (PQ12-63: 0.020).
    pub stroke: f64,
}

impl Default for DeltaGeometry {
    /// The paper's finger: `D_b = 20 mm, D_e = 6 mm, D_l = 45 mm, s = 20 mm`.
    fn default() -> Self {
        Self::PAPER
    }
}

/// Result of the closed-form IK of one finger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Actuation per leg, m. Not clamped: compare with `[0, stroke]` or use `reachable`.
    pub actuation: Vector3<f64>,
    /// Every leg closes and every `a_i` lies in `[0, stroke]`.
    pub reachable: bool,
}

impl DeltaGeometry {
    pub const PAPER: DeltaGeometry = DeltaGeometry {
        base_radius: 0.020,
        ee_radius: 0.006,
        link_length: 0.045,
        stroke: 0.020,
    };

    /// Horizontal offset `r = D_b - D_e` between a leg's carriage axis and its
    /// platform joint when the platform is centred.
    #[inline]
    pub fn offset(&self) -> f64 {
        self.base_radius - self.ee_radius
    }

    /// Sphere centre of leg i for actuation `a`.
    #[inline]
    fn centre(&self, i: usize, a: f64) -> Vector3<f64> {
        let u = leg_dir(i);
        Vector3::new(self.offset() * u.x, self.offset() * u.y, a)
    }

    /// Problems with this geometry, each naming `prefix.field`. A geometry is valid
    /// when all lengths are finite and positive, `D_e < D_b`, and the legs close over
    /// the whole actuation cube (so the workspace is the image of `[0, s]^3`).
    pub fn problems(&self, prefix: &str) -> Vec<Problem> {
        let mut out = Vec::new();
        let fields = [
            ("base_radius", self.base_radius),
            ("ee_radius", self.ee_radius),
            ("link_length", self.link_length),
            ("stroke", self.stroke),
        ];
        let (lo, hi) = crate::hand::LENGTH_RANGE;
        for (name, v) in fields {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                out.push(Problem::new(
                    format!("{prefix}.{name}"),
                    format!("must be a finite length in [{lo}, {hi}] m, got {v}"),
                ));
            }
        }
        if !out.is_empty() {
            return out;
        }
        if self.ee_radius >= self.base_radius {
            out.push(Problem::new(
                format!("{prefix}.ee_radius"),
                format!(
                    "must be smaller than base_radius ({} m), got {} m",
                    self.base_radius, self.ee_radius
                ),
            ));
            return out;
        }
        // The worst case for leg closure is one carriage at full stroke and the other
        // two at zero: the spheres must still meet. Check the corners of the cube.
        let s = self.stroke;
        for corner in 0..8 {
            let a = Vector3::new(
                s * (corner & 1) as f64,
                s * ((corner >> 1) & 1) as f64,
                s * ((corner >> 2) & 1) as f64,
            );
            if self.fk(&a).is_none() {
                out.push(Problem::new(
                    format!("{prefix}.link_length"),
                    format!(
                        "the legs cannot close at actuation {:?} m: link_length {} m is too \
                         short for base_radius - ee_radius = {} m and stroke {} m",
                        [a.x, a.y, a.z],
                        self.link_length,
                        self.offset(),
                        s
                    ),
                ));
                break;
            }
        }
        out
    }

    /// Forward kinematics: platform centre in the finger frame for actuation `a` (m),
    /// the intersection of the three leg spheres farther from the palm. `None` when
    /// the legs cannot close. Does not check the stroke.
    pub fn fk(&self, a: &Vector3<f64>) -> Option<Vector3<f64>> {
        // Subtracting sphere 0 from spheres 1 and 2 gives two planes
        // 2 (c_i - c_0) . p = |c_i|^2 - |c_0|^2, which fix x and y as affine
        // functions of z; sphere 0 then gives a quadratic in z.
        let c0 = self.centre(0, a.x);
        let c1 = self.centre(1, a.y);
        let c2 = self.centre(2, a.z);
        let d1 = c1 - c0;
        let d2 = c2 - c0;
        let k1 = 0.5 * (c1.norm_squared() - c0.norm_squared());
        let k2 = 0.5 * (c2.norm_squared() - c0.norm_squared());
        // [d1x d1y][x]   [k1 - d1z z]
        // [d2x d2y][y] = [k2 - d2z z]
        let det = d1.x * d2.y - d1.y * d2.x;
        let ex = (k1 * d2.y - k2 * d1.y) / det;
        let fx = (-d1.z * d2.y + d2.z * d1.y) / det;
        let ey = (d1.x * k2 - d2.x * k1) / det;
        let fy = (-d1.x * d2.z + d2.x * d1.z) / det;
        // (ex + fx z - c0x)^2 + (ey + fy z - c0y)^2 + (z - c0z)^2 = L^2
        let gx = ex - c0.x;
        let gy = ey - c0.y;
        let qa = fx * fx + fy * fy + 1.0;
        let qb = 2.0 * (fx * gx + fy * gy - c0.z);
        let qc = gx * gx + gy * gy + c0.z * c0.z - self.link_length * self.link_length;
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            return None;
        }
        // The larger root; written to avoid cancellation when qb > 0.
        let sq = disc.sqrt();
        let z = if qb <= 0.0 {
            (-qb + sq) / (2.0 * qa)
        } else {
            (2.0 * qc) / (-qb - sq)
        };
        Some(Vector3::new(ex + fx * z, ey + fy * z, z))
    }

    /// Inverse kinematics: the actuation that puts the platform centre at `p` (finger
    /// frame, m), with the root that keeps the platform away from the palm.
    pub fn ik(&self, p: &Vector3<f64>) -> IkSolution {
        let mut a = Vector3::zeros();
        let mut reachable = true;
        let l2 = self.link_length * self.link_length;
        for i in 0..3 {
            let c = self.centre(i, 0.0);
            let dx = p.x - c.x;
            let dy = p.y - c.y;
            let rad = l2 - dx * dx - dy * dy;
            if rad < -TOLERANCE {
                reachable = false;
            }
            a[i] = p.z - rad.max(0.0).sqrt();
            if a[i] < -TOLERANCE || a[i] > self.stroke + TOLERANCE {
                reachable = false;
            }
        }
        IkSolution {
            actuation: a,
            reachable,
        }
    }

    /// Jacobian `dp/da` of the FK at actuation `a` (3x3, m/m), from the implicit
    /// function theorem on the leg constraints: `(p - c_i) . dp = (p_z - a_i) da_i`.
    pub fn jacobian(&self, a: &Vector3<f64>) -> Option<Matrix3<f64>> {
        let p = self.fk(a)?;
        let mut m = Matrix3::zeros();
        let mut d = Matrix3::zeros();
        for i in 0..3 {
            let c = self.centre(i, a[i]);
            let row = p - c;
            m.set_row(i, &row.transpose());
            d[(i, i)] = p.z - a[i];
        }
        m.try_inverse().map(|mi| mi * d)
    }

    /// Platform positions over a regular `n x n x n` grid of the actuation cube
    /// `[0, s]^3` (n >= 2): the finger's workspace as a point cloud.
    pub fn workspace_samples(&self, n: usize) -> Vec<Vector3<f64>> {
        let n = n.max(2);
        let step = self.stroke / (n - 1) as f64;
        let mut out = Vec::with_capacity(n * n * n);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let a = Vector3::new(i as f64 * step, j as f64 * step, k as f64 * step);
                    if let Some(p) = self.fk(&a) {
                        out.push(p);
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn home_position_is_on_axis() {
        let g = DeltaGeometry::PAPER;
        let p = g.fk(&Vector3::zeros()).unwrap();
        assert!(p.x.abs() < 1e-15 && p.y.abs() < 1e-15);
        let expect = (0.045f64.powi(2) - 0.014f64.powi(2)).sqrt();
        assert!((p.z - expect).abs() < 1e-15);
    }

    #[test]
    fn leg0_extension_moves_tip_towards_minus_y() {
        // Pushing leg 0's carriage out pushes the platform away from leg 0's axis.
        let g = DeltaGeometry::PAPER;
        let p = g.fk(&Vector3::new(0.01, 0.0, 0.0)).unwrap();
        assert!(p.y > 0.0, "{p:?}");
    }
}
