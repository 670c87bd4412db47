//! The soft-finger compliance: how a TPU Delta fingertip gives way under load.
//!
//! # Model
//!
//! Each of the three soft legs carries load along its length with stiffness `k_axial`
//! and resists sideways deflection through the bending of its TPU flexures with
//! stiffness `k_bend` (much smaller). Seen from the platform, leg i with unit direction
//! `n_i` (carriage to platform) contributes `k_axial n n^T + k_bend (I - n n^T)`. Summed
//! over the legs this is the rigid-link stiffness `J^T k J` plus a bending term: it makes
//! the finger stiff along its axis and soft sideways, and it makes the force grow with
//! the base radius and shrink with the link length, as the paper measured across designs.
//!
//! Alone, that sum makes the lateral stiffness rise toward the workspace boundary (the
//! legs lean over and their axial stiffness turns sideways), the opposite of the paper.
//! What the real fingers show is that a leg bent away from its neutral lean carries that
//! bend as pre-strain in its flexures and supports less. So each leg is weighted by a
//! support factor `c_i = exp(-((theta_i - theta_0) / theta_c)^2)`, where `theta_i` is its
//! angle to the finger axis and `theta_0 = asin((D_b - D_e) / D_l)` its angle with the
//! platform centred. All legs are neutral on the finger axis, so force peaks there and
//! falls toward the boundary in every direction.
//!
//! Sideways the legs buckle: the lateral force saturates at `buckling_force * mean(c_i)`.
//! The platform tilts against an angular spring `tilt_stiffness * mean(c_i)`, and a hard
//! stop keeps it within `max_deflection` of its target sideways (x and y of the finger
//! frame; `World::hard_stop` says why not along the axis). The stop matters where the
//! support factors vanish: a tip dragged out of its workspace has almost no stiffness
//! left, and without the stop a contact could fling it away from the hand.
//!
//! The stiffness matrix is applied through its diagonal in the finger frame (x, y sideways,
//! z along the finger); the off-diagonal terms, up to a quarter of the diagonal near the
//! boundary, are dropped because rapier's joint motors act per axis. The stiffness and the
//! buckling limit are evaluated where the platform is, with the legs as they would stand
//! to hold it there: a fingertip blocked by a plate keeps the stiffness of the place it is
//! blocked at, so its force grows linearly with the extra actuation (paper Fig. 7f).
//!
//! # Constants
//!
//! Four constants shape the force profile (`k_axial`, `k_bend`, `theta_c`,
//! `buckling_force`); three more set the dynamics and limits (`tilt_stiffness`,
//! `damping_ratio`, `max_deflection`), not fitted to any measurement. All
//! are global and were fitted at the paper geometry (`D_b = 20`, `D_l = 45` mm) only,
//! against the paper's normal average (5.32 N), lateral averages (0.59 to 0.76 N) and
//! buckling forces (1.5 to 2.3 N); every other geometry is a prediction.

use deltahands_core::{delta::leg_dir, DeltaGeometry};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComplianceParams {
    /// Axial stiffness of one soft leg, N/m.
    pub k_axial: f64,
    /// Bending (sideways) stiffness of one soft leg, N/m.
    pub k_bend: f64,
    /// Width of the support factor in leg angle, rad.
    pub theta_c: f64,
    /// Lateral force at which a fully supported finger buckles, N.
    pub buckling_force: f64,
    /// Angular stiffness of the platform against tilt, N m/rad.
    pub tilt_stiffness: f64,
    /// Damping of every compliance axis as a fraction of critical damping.
    pub damping_ratio: f64,
    /// Largest sideways deflection (x or y of the finger frame) of the platform from its
    /// target, m: a buckled leg folds but still ties the tip to the palm. It lies beyond
    /// the deflection at which the legs buckle at the workspace centre (about 2 N at about
    /// 115 N/m, 17 mm), so that the lateral force keeps its linear rise up to buckling
    /// (the paper's Fig. 7f); at 12 mm it capped that rise at about 1.9 N.
    pub max_deflection: f64,
}

impl Default for ComplianceParams {
    fn default() -> Self {
        Self {
            k_axial: 850.0,
            k_bend: 10.0,
            theta_c: 0.3,
            buckling_force: 2.6,
            tilt_stiffness: 2.0,
            damping_ratio: 0.7,
            max_deflection: 0.020,
        }
    }
}

/// The compliance of one finger at one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerCompliance {
    /// Full stiffness matrix in the finger frame, N/m.
    pub matrix: Matrix3<f64>,
    /// Stiffness applied per finger-frame axis (the diagonal), N/m.
    pub axes: Vector3<f64>,
    /// Largest lateral force before buckling, N.
    pub lateral_limit: f64,
    /// Tilt stiffness, N m/rad.
    pub tilt: f64,
    /// Mean support factor of the three legs, in (0, 1].
    pub support: f64,
}

impl ComplianceParams {
    /// Compliance of an unloaded finger of geometry `g` with actuators at `a` (m).
    pub fn at(&self, g: &DeltaGeometry, a: &Vector3<f64>) -> FingerCompliance {
        let p = g
            .fk(a)
            .unwrap_or_else(|| Vector3::new(0.0, 0.0, g.link_length));
        self.at_position(g, &p)
    }

    /// Compliance of a finger whose platform centre is at `p` (finger frame, m): the
    /// legs as they would stand with the platform there.
    pub fn at_position(&self, g: &DeltaGeometry, p: &Vector3<f64>) -> FingerCompliance {
        let r = g.offset();
        let l2 = g.link_length * g.link_length;
        let theta0 = (r / g.link_length).asin();
        let mut k = Matrix3::zeros();
        let mut support = 0.0;
        for i in 0..3 {
            let u = leg_dir(i);
            let dxy = Vector3::new(p.x - r * u.x, p.y - r * u.y, 0.0);
            // A leg cannot lean past horizontal: outside the reachable set it lies flat.
            let h = (l2 - dxy.norm_squared()).max(0.0).sqrt();
            let n = (dxy + Vector3::new(0.0, 0.0, h)).normalize();
            let theta = n.z.clamp(-1.0, 1.0).acos();
            let s = (-((theta - theta0) / self.theta_c).powi(2)).exp();
            let nn = n * n.transpose();
            k += s * (self.k_axial * nn + self.k_bend * (Matrix3::identity() - nn));
            support += s / 3.0;
        }
        FingerCompliance {
            matrix: k,
            axes: k.diagonal(),
            lateral_limit: self.buckling_force * support,
            tilt: self.tilt_stiffness * support,
            support,
        }
    }
}
