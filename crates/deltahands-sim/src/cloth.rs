//! A small XPBD cloth: a square grid of particles with stretch, shear and bending
//! constraints, colliding with the table and with spheres (the fingertips), with static
//! and kinetic friction, and pinch attachments that hold, slip and release.
//!
//! The model, and what it leaves out:
//! - **Particles and constraints.** `n x n` particles on a square of side `side`, mass
//!   from the areal density. Distance constraints along the grid lines (stretch), the
//!   cell diagonals (shear) and between particles two apart along the grid lines
//!   (bending, the usual distance-based bending of PBD cloth), each with its XPBD
//!   compliance (m/N), solved in small substeps with one Gauss-Seidel pass each (the
//!   "small steps" form of XPBD, whose multipliers start at zero every substep).
//! - **Collisions.** Particles are spheres of radius `thickness / 2`. The table is the
//!   plane z = 0 and a fingertip a sphere moving linearly over a substep; contacts are
//!   projected out and get position-based Coulomb friction relative to the surface's own
//!   motion (static below `mu_s` times the normal correction, kinetic above it). No
//!   self-collision: folded layers may interpenetrate, which the fold metric does not see.
//! - **One-way coupling.** The cloth (a couple of grams) does not push on the fingertips
//!   or the table; the fingertips' own contacts (with each other, the table, objects) are
//!   rapier's.
//! - **Pinch.** When a fingertip starts pressing on the table with a normal force `N`
//!   above `pinch_force`, the particles under it (within `pinch_reach` of its surface and
//!   of the table) are attached to it (anchors fixed relative to the tip, stiff XPBD
//!   constraints): the patch sticks to the tip, so sliding the tip drags the cloth. While
//!   two tips squeeze each other with `N` above `pinch_force`, the particles within reach of
//!   both surfaces (the fold pushed into the gap between them) are attached too. The
//!   attachments of a tip share a friction limit `mu_s N`: when the force they carry exceeds
//!   it they slip (the anchors move with the particles until the force is back at
//!   `mu_k N`). When the squeeze ends (`N` below `pinch_force`: the fingers opened or the tip
//!   lifted off the table) the tip lets go of everything it held. So a tip pressing on the
//!   table drags the cloth but cannot lift it; two tips gathering a fold and squeezing it can.
//!   With one constraint pass per substep the grid transmits tension poorly, so a cloth
//!   pulled between two pinches is treated as inextensible: once two anchors of different
//!   tips are farther apart than their rest distance (plus 2%), the pinch with the smaller
//!   friction limit slips until the cloth is just taut.
//!   Nothing is grabbed from a distance: only particles within `pinch_reach` of the tip's
//!   surface can attach.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

type V = Vector3<f32>;

/// The cloth's parameters; every field has its unit. In the cloth task's config the side,
/// stretch and bending compliances, density and frictions are drawn per episode from
/// their ranges, so those fields are not part of its serde form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClothSpec {
    /// Side of the square, m.
    #[serde(skip)]
    pub side: f64,
    /// Particles per side.
    pub n: usize,
    /// Areal density, kg/m^2 (cotton about 0.15 to 0.3).
    #[serde(skip)]
    pub areal_density: f64,
    /// XPBD compliance of the stretch, shear and bending constraints, m/N.
    #[serde(skip)]
    pub stretch_compliance: f64,
    pub shear_compliance: f64,
    #[serde(skip)]
    pub bend_compliance: f64,
    /// Thickness (twice a particle's collision radius), m.
    pub thickness: f64,
    /// Friction with the table and with the fingertips: static and kinetic.
    #[serde(skip)]
    pub table_friction: [f64; 2],
    #[serde(skip)]
    pub tip_friction: [f64; 2],
    /// Velocity damping, 1/s.
    pub damping: f64,
    /// Substep, s.
    pub substep: f64,
    /// Constraint passes per substep (forward and backward alternately).
    pub iterations: usize,
    /// Least squeeze force for a pinch, N.
    pub pinch_force: f64,
    /// A particle attaches only within this gap of the tip's surface, m.
    pub pinch_reach: f64,
}

impl Default for ClothSpec {
    fn default() -> Self {
        Self {
            side: 0.09,
            n: 20,
            areal_density: 0.2,
            stretch_compliance: 1e-7,
            shear_compliance: 1e-6,
            bend_compliance: 1e-3,
            thickness: 0.001,
            table_friction: [0.6, 0.5],
            tip_friction: [0.9, 0.8],
            damping: 1.0,
            substep: 0.0025,
            iterations: 2,
            pinch_force: 0.1,
            pinch_reach: 0.0015,
        }
    }
}

/// A fingertip sphere over one physics step: centre at the start and the end (m, world),
/// radius (m), and the normal force squeezing it against the table or another tip (N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipMotion {
    pub start: Vector3<f64>,
    pub end: Vector3<f64>,
    pub radius: f64,
    /// Squeeze against the table, N (0 when not pressing).
    pub table_force: f64,
    /// Squeeze against another tip: (its index, N).
    pub tip_force: Option<(usize, f64)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Link {
    a: u32,
    b: u32,
    rest: f32,
    compliance: f32,
}

/// A particle held by a fingertip: its anchor in the tip's frame (an offset from the tip
/// centre; tips are spheres, so their rotation is not needed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attachment {
    pub particle: u32,
    pub tip: usize,
    pub offset: V,
}

/// The cloth's state (cloneable: part of a world's snapshot).
#[derive(Debug, Clone, PartialEq)]
pub struct Cloth {
    pub spec: ClothSpec,
    x: Vec<V>,
    v: Vec<V>,
    p: Vec<V>,
    inv_mass: f32,
    links: Vec<Link>,
    attachments: Vec<Attachment>,
    /// Force the attachments of each tip carried in the last substep, N.
    held_force: Vec<f64>,
    was_squeezed: Vec<bool>,
    /// Tips squeezing another tip at the last pinch update.
    pair_squeezed: Vec<bool>,
    /// Scratch of a substep: per link the correction gain, per particle whether it is held.
    gain: Vec<f32>,
    held_mask: Vec<bool>,
    /// Rest distance across the grid between particles (di, dj) apart, with the tethers'
    /// slack, at index `di * n + dj`, m.
    grid_dist: Vec<f32>,
    /// Number of substeps taken.
    pub substeps: u64,
}

/// Compliance of an attachment, m/N: stiff, so a pinched particle follows its tip.
const ATTACH_COMPLIANCE: f32 = 1e-6;
/// Stretch at which the cloth between two pinches counts as taut.
const TAUT: f32 = 0.02;
/// Slack of the tethers from held particles, as a fraction of the rest distance.
const TETHER_SLACK: f32 = 0.01;

impl Cloth {
    /// A flat cloth centred at `centre` (m, world), turned by `yaw` (rad) about z.
    pub fn new(spec: ClothSpec, centre: Vector3<f64>, yaw: f64) -> Cloth {
        let n = spec.n.max(2);
        let d = spec.side / (n - 1) as f64;
        let (c, s) = (yaw.cos(), yaw.sin());
        let mut x = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                let u = i as f64 * d - 0.5 * spec.side;
                let w = j as f64 * d - 0.5 * spec.side;
                x.push((centre + Vector3::new(c * u - s * w, s * u + c * w, 0.0)).cast::<f32>());
            }
        }
        let mass = spec.areal_density * spec.side * spec.side / (n * n) as f64;
        let mut links: Vec<Link> = Vec::new();
        let id = |i: usize, j: usize| (j * n + i) as u32;
        let mut add = |a: u32, b: u32, rest: f64, compliance: f64| {
            links.push(Link {
                a,
                b,
                rest: rest as f32,
                compliance: compliance as f32,
            })
        };
        for j in 0..n {
            for i in 0..n {
                if i + 1 < n {
                    add(id(i, j), id(i + 1, j), d, spec.stretch_compliance);
                }
                if j + 1 < n {
                    add(id(i, j), id(i, j + 1), d, spec.stretch_compliance);
                }
                if i + 1 < n && j + 1 < n {
                    let dd = d * std::f64::consts::SQRT_2;
                    add(id(i, j), id(i + 1, j + 1), dd, spec.shear_compliance);
                    add(id(i + 1, j), id(i, j + 1), dd, spec.shear_compliance);
                }
                if i + 2 < n {
                    add(id(i, j), id(i + 2, j), 2.0 * d, spec.bend_compliance);
                }
                if j + 2 < n {
                    add(id(i, j), id(i, j + 2), 2.0 * d, spec.bend_compliance);
                }
            }
        }
        // The sweep runs row by row, which carries a correction across the whole cloth in one
        // pass; other orders (colours, interleaved bands of rows) are up to 2.5 times faster
        // but let a hanging cloth stretch by a third between its links (measured).
        Cloth {
            spec,
            v: vec![V::zeros(); x.len()],
            p: x.clone(),
            x,
            inv_mass: (1.0 / mass) as f32,
            links,
            attachments: Vec::new(),
            held_force: Vec::new(),
            was_squeezed: Vec::new(),
            pair_squeezed: Vec::new(),
            gain: Vec::new(),
            held_mask: Vec::new(),
            grid_dist: (0..n * n)
                .map(|k| {
                    let (di, dj) = ((k / n) as f64, (k % n) as f64);
                    (d * (di * di + dj * dj).sqrt()) as f32 * (1.0 + TETHER_SLACK)
                })
                .collect(),
            substeps: 0,
        }
    }

    pub fn num_particles(&self) -> usize {
        self.x.len()
    }
    /// Particle positions, m (world).
    pub fn positions(&self) -> &[V] {
        &self.x
    }
    pub fn velocities(&self) -> &[V] {
        &self.v
    }
    pub fn attachments(&self) -> &[Attachment] {
        &self.attachments
    }
    /// Index of grid particle (i, j), i along the cloth's x, j along its y.
    pub fn index(&self, i: usize, j: usize) -> usize {
        j * self.spec.n + i
    }
    /// Whether some particle is held between two fingertips squeezing each other (a pinch
    /// that can lift the cloth, unlike a tip pressing it on the table).
    pub fn pinched_by_pair(&self) -> bool {
        self.attachments
            .iter()
            .any(|a| self.pair_squeezed.get(a.tip).copied().unwrap_or(false))
    }

    /// Force carried by tip k's attachments in the last substep, N.
    pub fn held_force(&self, k: usize) -> f64 {
        self.held_force.get(k).copied().unwrap_or(0.0)
    }

    /// Largest and mean relative stretch of the stretch links, `max(0, l - rest) / rest`
    /// (extension only: a fold compresses links, which is not stretch).
    pub fn stretch(&self) -> (f64, f64) {
        let mut max: f64 = 0.0;
        let mut sum = 0.0;
        let mut count = 0;
        for l in &self.links {
            if l.compliance != self.spec.stretch_compliance as f32 {
                continue;
            }
            let len = (self.x[l.a as usize] - self.x[l.b as usize]).norm();
            let e = ((len - l.rest) / l.rest).max(0.0) as f64;
            max = max.max(e);
            sum += e;
            count += 1;
        }
        (max, sum / count.max(1) as f64)
    }

    /// Stretch links stretched beyond `limit`: (a, b, relative stretch).
    pub fn stretched_links(&self, limit: f64) -> Vec<(usize, usize, f64)> {
        self.links
            .iter()
            .filter(|l| l.compliance == self.spec.stretch_compliance as f32)
            .map(|l| {
                let len = (self.x[l.a as usize] - self.x[l.b as usize]).norm();
                (
                    l.a as usize,
                    l.b as usize,
                    ((len - l.rest) / l.rest).abs() as f64,
                )
            })
            .filter(|t| t.2 > limit)
            .collect()
    }

    /// The most stretched stretch link: (particle a, particle b, relative stretch).
    pub fn worst_link(&self) -> (usize, usize, f64) {
        let mut best = (0, 0, 0.0);
        for l in &self.links {
            if l.compliance != self.spec.stretch_compliance as f32 {
                continue;
            }
            let len = (self.x[l.a as usize] - self.x[l.b as usize]).norm();
            let e = ((len - l.rest) / l.rest).max(0.0) as f64;
            if e > best.2 {
                best = (l.a as usize, l.b as usize, e);
            }
        }
        best
    }

    /// Whether every position and velocity is finite.
    pub fn is_finite(&self) -> bool {
        self.x
            .iter()
            .chain(&self.v)
            .all(|p| p.iter().all(|c| c.is_finite()))
    }

    /// Advance by `dt` s (a physics step) in substeps, the tips moving linearly from
    /// their start to their end, under gravity `g` (m/s^2, along -z).
    pub fn step(&mut self, dt: f64, g: f64, tips: &[TipMotion]) {
        if self.held_force.len() != tips.len() {
            self.held_force = vec![0.0; tips.len()];
        }
        self.update_pinches(tips);
        let k = (dt / self.spec.substep).round().max(1.0) as usize;
        let h = (dt / k as f64) as f32;
        for s in 0..k {
            let t0 = s as f64 / k as f64;
            let t1 = (s + 1) as f64 / k as f64;
            self.substep(h, g as f32, tips, t0, t1);
        }
    }

    /// Attach the particles a squeeze catches; release them when it ends.
    fn update_pinches(&mut self, tips: &[TipMotion]) {
        let r = 0.5 * self.spec.thickness as f32;
        let reach = self.spec.pinch_reach as f32;
        let min = self.spec.pinch_force;
        let squeezed =
            |t: &TipMotion| t.table_force > min || t.tip_force.is_some_and(|(_, f)| f > min);
        let near = |k: usize, xi: &V| {
            let t = &tips[k];
            (xi - t.start.cast::<f32>()).norm() < t.radius as f32 + r + reach
        };
        // Under a tip pressing on the table, or between two tips squeezing each other.
        let on_table =
            |k: usize, xi: &V| tips[k].table_force > min && xi.z < 2.0 * r + reach && near(k, xi);
        let between = |k: usize, xi: &V| {
            near(k, xi)
                && tips[k]
                    .tip_force
                    .is_some_and(|(j, f)| f > min && j < tips.len() && near(j, xi))
        };
        // Release when the squeeze ends: the held patch and fold go with it.
        self.attachments.retain(|a| squeezed(&tips[a.tip]));
        if self.was_squeezed.len() != tips.len() {
            self.was_squeezed = vec![false; tips.len()];
        }
        self.pair_squeezed = tips
            .iter()
            .map(|t| t.tip_force.is_some_and(|(_, f)| f > min))
            .collect();
        for (k, tip) in tips.iter().enumerate() {
            let now = squeezed(tip);
            let started = now && !self.was_squeezed[k];
            self.was_squeezed[k] = now;
            if !now {
                continue;
            }
            let c = tip.start.cast::<f32>();
            for i in 0..self.x.len() {
                let xi = self.x[i];
                // A new squeeze catches the patch under the tip; a squeeze between tips
                // keeps catching what is pushed into the gap (the fold), not what slides
                // under a tip already pressing (its patch sticks).
                let caught = (started && on_table(k, &xi)) || between(k, &xi);
                if !caught || self.attachments.iter().any(|a| a.particle == i as u32) {
                    continue;
                }
                self.attachments.push(Attachment {
                    particle: i as u32,
                    tip: k,
                    offset: xi - c,
                });
            }
        }
    }

    fn substep(&mut self, h: f32, g: f32, tips: &[TipMotion], t0: f64, t1: f64) {
        let spec = self.spec;
        let damp = (1.0 - spec.damping as f32 * h).max(0.0);
        for ((x, v), p) in self.x.iter().zip(self.v.iter_mut()).zip(self.p.iter_mut()) {
            v.z -= g * h;
            *v *= damp;
            *p = x + *v * h;
        }
        let w = self.inv_mass;
        let h2 = h * h;
        // Per link, the XPBD correction of each end is `gain * (rest / len - 1) * d`, with
        // `gain = w / (2 w + compliance / h^2)` (computed once per substep).
        self.gain.clear();
        self.gain
            .extend(self.links.iter().map(|l| w / (2.0 * w + l.compliance / h2)));
        for it in 0..spec.iterations.max(1) {
            // Alternate the sweep direction so corrections travel both ways.
            let p = &mut self.p;
            let mut solve = |(l, g): (&Link, &f32)| {
                let (a, b) = (l.a as usize, l.b as usize);
                let d = p[a] - p[b];
                let len2 = d.norm_squared();
                if len2 < 1e-18 {
                    return;
                }
                let corr = d * (g * (l.rest / len2.sqrt() - 1.0));
                p[a] += corr;
                p[b] -= corr;
            };
            if it % 2 == 0 {
                self.links.iter().zip(&self.gain).for_each(&mut solve);
            } else {
                self.links.iter().zip(&self.gain).rev().for_each(&mut solve);
            }
        }
        // Attachments: stiff constraints to anchors on the moving tips, sharing each
        // tip's friction limit.
        let centre = |t: &TipMotion, s: f64| (t.start + (t.end - t.start) * s).cast::<f32>();
        for f in &mut self.held_force {
            *f = 0.0;
        }
        let mut count = vec![0usize; tips.len()];
        for a in &self.attachments {
            count[a.tip] += 1;
        }
        // A taut cloth between two tips: the cloth is nearly inextensible, so two anchors
        // farther apart than their rest distance need more force than any pinch holds;
        // the pinch with the smaller friction limit slips until the cloth is just taut.
        let limit = |t: &TipMotion| {
            spec.tip_friction[0] * t.table_force.max(t.tip_force.map_or(0.0, |(_, f)| f))
        };
        let n = spec.n;
        let d = (spec.side / (n - 1) as f64) as f32;
        let mut slipped = vec![false; tips.len()];
        for ia in 0..self.attachments.len() {
            for ib in 0..self.attachments.len() {
                let (a, b) = (self.attachments[ia], self.attachments[ib]);
                // Tips squeezing each other hold the same fold of cloth.
                let partners = tips[a.tip].tip_force.is_some_and(|(j, _)| j == b.tip)
                    || tips[b.tip].tip_force.is_some_and(|(j, _)| j == a.tip);
                if a.tip == b.tip
                    || partners
                    || limit(&tips[a.tip]) > limit(&tips[b.tip])
                    || (limit(&tips[a.tip]) == limit(&tips[b.tip]) && a.tip > b.tip)
                {
                    continue;
                }
                // a is on the weaker (or equal, lower-index) tip.
                let (pa, pb) = (a.particle as usize, b.particle as usize);
                let di = (pa % n) as f32 - (pb % n) as f32;
                let dj = (pa / n) as f32 - (pb / n) as f32;
                let rest = d * (di * di + dj * dj).sqrt() * (1.0 + TAUT);
                let ta = centre(&tips[a.tip], t1) + a.offset;
                let tb = centre(&tips[b.tip], t1) + b.offset;
                let gap = ta - tb;
                if gap.norm() > rest && gap.norm() > 1e-9 {
                    let moved = tb + gap * (rest / gap.norm());
                    self.attachments[ia].offset = moved - centre(&tips[a.tip], t1);
                    slipped[a.tip] = true;
                }
            }
        }
        for (k, s) in slipped.iter().enumerate() {
            if *s {
                self.held_force[k] = spec.tip_friction[1]
                    * tips[k]
                        .table_force
                        .max(tips[k].tip_force.map_or(0.0, |(_, f)| f));
            }
        }
        for a in &mut self.attachments {
            let t = &tips[a.tip];
            let n = t.table_force.max(t.tip_force.map_or(0.0, |(_, f)| f));
            let limit_s = (spec.tip_friction[0] * n / count[a.tip] as f64) as f32;
            let limit_k = (spec.tip_friction[1] * n / count[a.tip] as f64) as f32;
            let i = a.particle as usize;
            let target = centre(t, t1) + a.offset;
            let d = self.p[i] - target;
            let dl = 1.0 / (w + ATTACH_COMPLIANCE / h2);
            // The force the full correction needs (lambda / h^2).
            let force = d.norm() * dl / h2;
            if force > limit_s {
                // Slip: correct only as far as the kinetic limit, and move the anchor
                // with the particle.
                let frac = limit_k / force;
                self.p[i] -= d * frac;
                a.offset = self.p[i] - centre(t, t1);
                self.held_force[a.tip] += limit_k as f64;
            } else {
                self.p[i] = target;
                self.held_force[a.tip] += force as f64;
            }
        }
        // Long-range attachments (tethers): no particle may be farther from a held particle
        // than their rest distance across the cloth, a unilateral constraint that keeps a
        // hanging cloth from stretching with few constraint passes (Kim et al. 2012). One
        // root per tip, its first held particle.
        let mut roots: Vec<(usize, usize)> = Vec::new();
        for a in &self.attachments {
            if !roots.iter().any(|&(tip, _)| tip == a.tip) {
                roots.push((a.tip, a.particle as usize));
            }
        }
        for &(_, root) in &roots {
            let pr = self.p[root];
            let (ri, rj) = (root % n, root / n);
            for (i, pi) in self.p.iter_mut().enumerate() {
                let rest = self.grid_dist[(i % n).abs_diff(ri) * n + (i / n).abs_diff(rj)];
                let g = *pi - pr;
                let len2 = g.norm_squared();
                if len2 > rest * rest && len2 > 1e-18 {
                    *pi = pr + g * (rest / len2.sqrt());
                }
            }
        }
        let r = 0.5 * spec.thickness as f32;
        self.held_mask.clear();
        self.held_mask.resize(self.p.len(), false);
        for a in &self.attachments {
            self.held_mask[a.particle as usize] = true;
        }
        let spheres: Vec<(V, V, f32)> = tips
            .iter()
            .map(|t| (centre(t, t0), centre(t, t1), t.radius as f32 + r))
            .collect();
        for i in 0..self.p.len() {
            if self.held_mask[i] {
                continue;
            }
            // Fingertips: push out of the sphere, friction relative to its motion.
            for &(c0, c1, rad) in &spheres {
                let d = self.p[i] - c1;
                let dist2 = d.norm_squared();
                if dist2 < rad * rad && dist2 > 1e-18 {
                    let dist = dist2.sqrt();
                    let nrm = d / dist;
                    let pen = rad - dist;
                    self.p[i] += nrm * pen;
                    let surf = c1 - c0;
                    let rel = (self.p[i] - self.x[i]) - surf;
                    let tan = rel - nrm * rel.dot(&nrm);
                    friction(&mut self.p[i], tan, pen, spec.tip_friction);
                }
            }
            // Table.
            if self.p[i].z < r {
                let pen = r - self.p[i].z;
                self.p[i].z = r;
                let rel = self.p[i] - self.x[i];
                let tan = V::new(rel.x, rel.y, 0.0);
                friction(&mut self.p[i], tan, pen, spec.table_friction);
            }
        }
        let inv_h = 1.0 / h;
        for ((x, v), p) in self.x.iter_mut().zip(self.v.iter_mut()).zip(&self.p) {
            *v = (p - *x) * inv_h;
            *x = *p;
        }
        self.substeps += 1;
    }
}

/// Position-based Coulomb friction: undo the tangential motion `tan` if it is within
/// `mu_s` times the normal correction, else reduce it by `mu_k` times that.
fn friction(p: &mut V, tan: V, pen: f32, mu: [f64; 2]) {
    let t = tan.norm();
    if t < 1e-12 {
        return;
    }
    if t <= mu[0] as f32 * pen {
        *p -= tan;
    } else {
        *p -= tan * ((mu[1] as f32 * pen) / t).min(1.0);
    }
}
