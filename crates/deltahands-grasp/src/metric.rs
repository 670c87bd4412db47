//! Force closure and the largest-minimum resisted wrench `Q_LRW` (the Ferrari-Canny
//! epsilon with the L1 bound on the normal forces, Roa and Suarez 2015).
//!
//! The definitions are exact so that any implementation can be checked against this one:
//! - a contact is a point `p` (m) and a unit normal `n` pointing into the object, the
//!   direction the fingertip pushes;
//! - its friction cone is discretised into `m` edges
//!   `f_j = n + mu (cos(2 pi j / m) t1 + sin(2 pi j / m) t2)` with the fixed tangents
//!   `t1 = normalize(n x a)`, `a = e_x` if `|n_x| < 0.9` else `e_y`, and `t2 = n x t1`
//!   (a discretised cone's epsilon depends on how it is turned, so the turn is fixed);
//! - the primitive wrenches are `w_j = [f_j ; (p - c) x f_j / rho]` with `c` the object's
//!   centre of mass and `rho` the largest distance from `c` to its surface;
//! - force closure: the origin lies strictly inside the convex hull of all `w_j` in R^6;
//! - `epsilon`: the distance from the origin to the nearest facet of that hull, 0 without
//!   closure. Its unit is that of a unit normal force: a grasp whose contacts push with
//!   normal forces summing to 1 resists every wrench of norm up to `epsilon`.
//!
//! The hull is qhull's (reentrant `libqhull_r`, so hulls can be computed on many threads).

use deltahands_core::{Error, Result};
use nalgebra::{SMatrix, SymmetricEigen, Vector3};
use qhull::Qh;

/// One frictional point contact on the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Contact point, m.
    pub point: Vector3<f64>,
    /// Unit normal pointing into the object (the direction the fingertip pushes).
    pub normal: Vector3<f64>,
}

/// Friction model of the metric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricParams {
    /// Coulomb friction coefficient, >= 0 (the paper's evaluation: 0.5).
    pub mu: f64,
    /// Edges of each discretised friction cone, >= 3 (default 8).
    pub cone_edges: usize,
}

impl Default for MetricParams {
    fn default() -> Self {
        Self {
            mu: 0.5,
            cone_edges: 8,
        }
    }
}

impl MetricParams {
    pub fn check(&self) -> Result<()> {
        if !self.mu.is_finite() || self.mu < 0.0 {
            return Err(Error::argument(
                "mu",
                format!(
                    "must be a finite friction coefficient >= 0, got {}",
                    self.mu
                ),
            ));
        }
        if self.cone_edges < 3 {
            return Err(Error::argument(
                "cone_edges",
                format!(
                    "a friction cone needs at least 3 edges, got {}",
                    self.cone_edges
                ),
            ));
        }
        Ok(())
    }
}

/// The result of the metric for one grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quality {
    pub force_closure: bool,
    /// `Q_LRW`, in units of unit normal force; 0 without force closure.
    pub epsilon: f64,
}

impl Quality {
    pub const NONE: Quality = Quality {
        force_closure: false,
        epsilon: 0.0,
    };
}

/// Distance below which the origin counts as on the hull's boundary, not inside it. The
/// wrenches are of order 1, so this is far above qhull's roundoff and far below any
/// grasp worth the name.
pub const INSIDE_TOLERANCE: f64 = 1e-9;

/// The fixed tangents `(t1, t2)` of a unit normal.
pub fn tangents(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&a).normalize();
    (t1, n.cross(&t1))
}

/// The `m` primitive wrenches of every contact, contact by contact.
pub fn primitive_wrenches(
    contacts: &[Contact],
    center: &Vector3<f64>,
    rho: f64,
    params: &MetricParams,
) -> Vec<[f64; 6]> {
    let m = params.cone_edges;
    let mut out = Vec::with_capacity(contacts.len() * m);
    for c in contacts {
        let (t1, t2) = tangents(&c.normal);
        let r = c.point - center;
        for j in 0..m {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / m as f64;
            let f = c.normal + params.mu * (phi.cos() * t1 + phi.sin() * t2);
            let tau = r.cross(&f) / rho;
            out.push([f.x, f.y, f.z, tau.x, tau.y, tau.z]);
        }
    }
    out
}

/// Whether the points span R^6 affinely, from the eigenvalues of their scatter matrix:
/// qhull reports a flat input as an error, and flat sets are common (one or two
/// contacts, frictionless contacts), so they are told apart before qhull is called.
fn full_dimensional(w: &[[f64; 6]]) -> bool {
    if w.len() < 7 {
        return false;
    }
    let mut mean = [0.0; 6];
    for p in w {
        for i in 0..6 {
            mean[i] += p[i] / w.len() as f64;
        }
    }
    let mut s = SMatrix::<f64, 6, 6>::zeros();
    for p in w {
        for i in 0..6 {
            for j in 0..6 {
                s[(i, j)] += (p[i] - mean[i]) * (p[j] - mean[j]);
            }
        }
    }
    let e = SymmetricEigen::new(s).eigenvalues;
    let max = e.max();
    max > 0.0 && e.min() > 1e-12 * max
}

fn dot(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Iterations of the separation search; a set it cannot separate goes to qhull.
const SEPARATION_ITERATIONS: usize = 64;

/// True when a hyperplane through the origin is found with every wrench strictly on
/// one side: then the origin is outside the hull and there is no closure. Gilbert's
/// min-norm-point iteration (Frank-Wolfe with exact line search) gives the candidate
/// planes. Only a checked certificate returns true, so this never changes an answer; it
/// spares qhull, whose 6-d hulls of 32 points take milliseconds, the many grasps that
/// are plainly not closures.
fn separated(w: &[[f64; 6]]) -> bool {
    let mut x = [0.0; 6];
    for p in w {
        for i in 0..6 {
            x[i] += p[i] / w.len() as f64;
        }
    }
    for _ in 0..SEPARATION_ITERATIONS {
        let (j, low) = w
            .iter()
            .enumerate()
            .map(|(j, p)| (j, dot(&x, p)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("at least one wrench");
        if low > 0.0 {
            return true;
        }
        // Step toward the wrench that most opposes x, to the point nearest the origin.
        let mut d = [0.0; 6];
        for i in 0..6 {
            d[i] = w[j][i] - x[i];
        }
        let dd = dot(&d, &d);
        if dd < 1e-24 {
            return false;
        }
        let t = (-dot(&x, &d) / dd).clamp(0.0, 1.0);
        for i in 0..6 {
            x[i] += t * d[i];
        }
        if dot(&x, &x) < 1e-24 {
            return false;
        }
    }
    false
}

/// The distance from the origin to the nearest facet plane of the hull of `w`, negative
/// when the origin is outside; `None` when qhull cannot build the hull (a flat set).
/// `premerge` runs qhull with its default pre-merging of nearly coplanar facets; without
/// it (qhull's `Q0`) a 6-d hull of 32 points is about 2.5x faster.
pub fn facet_distance(w: &[[f64; 6]], premerge: bool) -> Option<f64> {
    let qh = Qh::builder()
        .no_premerge(!premerge)
        .compute(true)
        .build_from_iter(w.iter().map(|p| p.iter().copied()))
        .ok()?;
    // qhull orients every facet outward with a unit normal: `normal . x + offset <= 0`
    // inside, so the origin's distance to a facet's plane is `-offset`.
    qh.facets().map(|f| -f.offset()).reduce(f64::min)
}

/// Force closure and epsilon of a set of primitive wrenches.
pub fn wrench_quality(w: &[[f64; 6]]) -> Quality {
    if !full_dimensional(w) || separated(w) {
        return Quality::NONE;
    }
    // Without pre-merging; on a precision error qhull is run again with its default
    // merging, which handles any input. The tests check that both give the same epsilon.
    let d = facet_distance(w, false).or_else(|| facet_distance(w, true));
    match d {
        Some(epsilon) if epsilon > INSIDE_TOLERANCE => Quality {
            force_closure: true,
            epsilon,
        },
        // No hull: a set on the edge of flatness that the eigenvalue test let through.
        _ => Quality::NONE,
    }
}

/// Force closure and epsilon of a grasp (inputs assumed valid; see [`check_grasp`]).
pub fn quality(
    contacts: &[Contact],
    center: &Vector3<f64>,
    rho: f64,
    params: &MetricParams,
) -> Quality {
    wrench_quality(&primitive_wrenches(contacts, center, rho, params))
}

/// Validates one grasp's inputs, each error naming its argument.
pub fn check_grasp(contacts: &[Contact], center: &Vector3<f64>, rho: f64) -> Result<()> {
    if !rho.is_finite() || rho <= 0.0 {
        return Err(Error::argument(
            "rho",
            format!("must be a finite length > 0 m, got {rho}"),
        ));
    }
    if !center.iter().all(|v| v.is_finite()) {
        return Err(Error::argument("center", "values must be finite (m)"));
    }
    for (i, c) in contacts.iter().enumerate() {
        if !c.point.iter().all(|v| v.is_finite()) {
            return Err(Error::argument(
                "points",
                format!("contact {i}: values must be finite (m)"),
            ));
        }
        let n = c.normal.norm();
        if !n.is_finite() || (n - 1.0).abs() > 1e-6 {
            return Err(Error::argument(
                "normals",
                format!("contact {i}: must be a unit vector, got length {n}"),
            ));
        }
    }
    Ok(())
}
