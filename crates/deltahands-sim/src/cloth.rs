//! A small XPBD cloth: a square grid of particles with stretch, shear and bending
//! constraints, colliding with the table and with spheres (the fingertips), with static
//! and kinetic friction, and pinch attachments that hold, slip and release. The solver,
//! the contacts and the pinch model are [`crate::xpbd`]'s, shared with the cable; this
//! module holds what is the cloth's own.
//!
//! The model, and what it leaves out:
//! - **Particles and constraints.** `n x n` particles on a square of side `side`, mass
//!   from the areal density. Distance constraints along the grid lines (stretch), the
//!   cell diagonals (shear) and between particles two apart along the grid lines
//!   (bending, the usual distance-based bending of PBD cloth), each with its XPBD
//!   compliance (m/N), solved in small substeps with one Gauss-Seidel pass each.
//! - **Collisions.** Particles are spheres of radius `thickness / 2`, meeting the table
//!   and the fingertips with friction ([`crate::xpbd`]). No self-collision: folded layers
//!   may interpenetrate, which the fold metric does not see.
//! - **One-way coupling.** The cloth (a couple of grams) does not push on the fingertips
//!   or the table; the fingertips' own contacts (with each other, the table, objects) are
//!   rapier's.
//! - **Pinch** ([`crate::xpbd`]). A tip pressing on the table holds the patch under it, so
//!   sliding the tip drags the cloth but cannot lift it; two tips gathering a fold and
//!   squeezing it can. With one constraint pass per substep the grid transmits tension
//!   poorly, so a cloth pulled between two pinches is treated as inextensible: once two
//!   anchors of different tips are farther apart than their rest distance across the grid
//!   (plus 2%), the pinch with the smaller friction limit slips until the cloth is just
//!   taut, and tethers keep every particle within its rest distance across the grid of a
//!   held particle. Nothing is grabbed from a distance: only particles within
//!   `pinch_reach` of the tip's surface can attach.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::tasks::Drawable;
use crate::world::ExtraBody;
pub use crate::xpbd::{Attachment, TipMotion};
use crate::xpbd::{Link, Material, Particles, Surface, TAUT, TETHER_SLACK, V};

/// The cloth's parameters; every field has its unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothSpec {
    /// Side of the square, m.
    pub side: f64,
    /// Particles per side.
    pub n: usize,
    /// Areal density, kg/m^2 (cotton about 0.15 to 0.3).
    pub areal_density: f64,
    /// XPBD compliance of the stretch, shear and bending constraints, m/N.
    pub stretch_compliance: f64,
    pub shear_compliance: f64,
    pub bend_compliance: f64,
    /// Thickness (twice a particle's collision radius), m.
    pub thickness: f64,
    /// Friction with the table and with the fingertips: static and kinetic.
    pub table_friction: [f64; 2],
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

/// The cloth's state (cloneable and serialisable: part of a world's snapshot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cloth {
    pub spec: ClothSpec,
    body: Particles,
    /// Rest distance across the grid between particles (di, dj) apart, with the tethers'
    /// slack, at index `di * n + dj`, m.
    grid_dist: Vec<f32>,
    /// Number of substeps taken.
    pub substeps: u64,
}

impl ClothSpec {
    /// The contact and pinch parameters the shared solver reads.
    pub fn surface(&self) -> Surface {
        Surface {
            radius: 0.5 * self.thickness as f32,
            table_friction: self.table_friction,
            tip_friction: self.tip_friction,
            damping: self.damping,
            substep: self.substep,
            iterations: self.iterations,
            pinch_force: self.pinch_force,
            pinch_reach: self.pinch_reach,
            pin_held: false,
            max_speed: None,
            strict_table: false,
            slide_through: false,
        }
    }
}

/// The cloth's grid as the solver sees it: rest distances across the grid.
struct Grid<'a> {
    n: usize,
    /// Grid spacing, m.
    d: f32,
    dist: &'a [f32],
}

impl Material for Grid<'_> {
    /// Slip until the anchors are the rest distance across the grid apart (plus TAUT).
    fn taut_slip(&self, pa: usize, pb: usize, ta: &V, tb: &V, _p: &[V]) -> Option<V> {
        let n = self.n;
        let di = (pa % n) as f32 - (pb % n) as f32;
        let dj = (pa / n) as f32 - (pb / n) as f32;
        let rest = self.d * (di * di + dj * dj).sqrt() * (1.0 + TAUT);
        let gap = ta - tb;
        if gap.norm() > rest && gap.norm() > 1e-9 {
            Some(tb + gap * (rest / gap.norm()))
        } else {
            None
        }
    }
    /// No particle farther from a held particle than their rest distance across the
    /// cloth: a unilateral constraint that keeps a hanging cloth from stretching with few
    /// constraint passes (Kim et al. 2012).
    fn tethers(&self, p: &mut [V], roots: &[usize], _held: &[bool]) {
        let n = self.n;
        for &root in roots {
            let pr = p[root];
            let (ri, rj) = (root % n, root / n);
            for (i, pi) in p.iter_mut().enumerate() {
                let rest = self.dist[(i % n).abs_diff(ri) * n + (i / n).abs_diff(rj)];
                let g = *pi - pr;
                let len2 = g.norm_squared();
                if len2 > rest * rest && len2 > 1e-18 {
                    *pi = pr + g * (rest / len2.sqrt());
                }
            }
        }
    }
}

impl Cloth {
    /// Whether `self` (decoded from a state) is this world's cloth (`like`): the same
    /// spec and rest lengths, the same particle counts, every value finite and in bounds.
    pub(crate) fn check_like(&self, like: &Cloth, tips: usize) -> Result<(), String> {
        let (s, t) = (&self.spec, &like.spec);
        if s.n != t.n
            || s.substep.to_bits() != t.substep.to_bits()
            || s.iterations != t.iterations
            || !crate::xpbd::spec_in_range(s)
            || self.grid_dist.len() != like.grid_dist.len()
            || !self
                .grid_dist
                .iter()
                .all(|d| d.is_finite() && (0.0..=1.0).contains(d))
        {
            return Err("its cloth differs in spec from this world's".into());
        }
        self.body
            .check_like(&like.body, tips)
            .map_err(|e| format!("its cloth {e}"))
    }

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
        // The solver colours these links in this order (crate::xpbd's Colours): each grid
        // family comes out in a few colours, solved 8 links at a time.
        let grid_dist = (0..n * n)
            .map(|k| {
                let (di, dj) = ((k / n) as f64, (k % n) as f64);
                (d * (di * di + dj * dj).sqrt()) as f32 * (1.0 + TETHER_SLACK)
            })
            .collect();
        Cloth {
            spec,
            body: Particles::new(x, mass, links),
            grid_dist,
            substeps: 0,
        }
    }

    pub fn num_particles(&self) -> usize {
        self.body.len()
    }
    /// Particle positions, m (world).
    pub fn positions(&self) -> &[V] {
        self.body.positions()
    }
    pub fn velocities(&self) -> &[V] {
        self.body.velocities()
    }
    pub fn attachments(&self) -> &[Attachment] {
        self.body.attachments()
    }
    /// Index of grid particle (i, j), i along the cloth's x, j along its y.
    pub fn index(&self, i: usize, j: usize) -> usize {
        j * self.spec.n + i
    }
    /// Whether some particle is held between two fingertips squeezing each other (a pinch
    /// that can lift the cloth, unlike a tip pressing it on the table).
    pub fn pinched_by_pair(&self) -> bool {
        self.body.pinched_by_pair()
    }

    /// Force carried by tip k's attachments in the last substep, N.
    pub fn held_force(&self, k: usize) -> f64 {
        self.body.held_force(k)
    }

    /// Particles held by each of `tips` fingertips.
    pub fn held_per_tip(&self, tips: usize) -> Vec<usize> {
        self.body.held_per_tip()[..tips].to_vec()
    }
    /// The same for every fingertip a hand can have, without allocating (0 past the
    /// hand's fingers).
    pub fn held_counts(&self) -> [usize; deltahands_core::hand::MAX_FINGERS] {
        self.body.held_per_tip()
    }

    /// Largest and mean relative stretch of the stretch links, `max(0, l - rest) / rest`
    /// (extension only: a fold compresses links, which is not stretch).
    pub fn stretch(&self) -> (f64, f64) {
        let mut max: f64 = 0.0;
        let mut sum = 0.0;
        let mut count = 0;
        for l in &self.body.links {
            if l.compliance != self.spec.stretch_compliance as f32 {
                continue;
            }
            let len = (self.body.x[l.a as usize] - self.body.x[l.b as usize]).norm();
            let e = ((len - l.rest) / l.rest).max(0.0) as f64;
            max = max.max(e);
            sum += e;
            count += 1;
        }
        (max, sum / count.max(1) as f64)
    }

    /// Stretch links stretched beyond `limit`: (a, b, relative stretch).
    pub fn stretched_links(&self, limit: f64) -> Vec<(usize, usize, f64)> {
        self.body
            .links
            .iter()
            .filter(|l| l.compliance == self.spec.stretch_compliance as f32)
            .map(|l| {
                let len = (self.body.x[l.a as usize] - self.body.x[l.b as usize]).norm();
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
        for l in &self.body.links {
            if l.compliance != self.spec.stretch_compliance as f32 {
                continue;
            }
            let len = (self.body.x[l.a as usize] - self.body.x[l.b as usize]).norm();
            let e = ((len - l.rest) / l.rest).max(0.0) as f64;
            if e > best.2 {
                best = (l.a as usize, l.b as usize, e);
            }
        }
        best
    }

    /// Whether every position and velocity is finite.
    pub fn is_finite(&self) -> bool {
        self.body.is_finite()
    }

    /// Advance by `dt` s (a physics step) in substeps, the tips moving linearly from
    /// their start to their end, under gravity `g` (m/s^2, along -z).
    pub fn step(&mut self, dt: f64, g: f64, tips: &[TipMotion]) {
        let n = self.spec.n;
        let mut grid = Grid {
            n,
            d: (self.spec.side / (n - 1) as f64) as f32,
            dist: &self.grid_dist,
        };
        self.substeps += self.body.step(&self.spec.surface(), &mut grid, dt, g, tips);
    }
}

/// The cloth as an extra body of a world: stepped after rapier's step with the
/// fingertips' sweeps, drawn as its particle grid under `cloth`, (n, n, 3).
impl ExtraBody for Cloth {
    fn follows_tips(&self) -> bool {
        true
    }
    fn follow_tips(&mut self, dt: f64, g: f64, tips: &[TipMotion]) {
        self.step(dt, g, tips);
    }
    fn substeps(&self) -> u64 {
        self.substeps
    }
    fn error(&self) -> Option<String> {
        (!self.is_finite()).then(|| "non-finite cloth state".into())
    }
    fn draw(&self, out: &mut Vec<Drawable>) {
        let n = self.spec.n;
        out.push(Drawable::Points {
            key: "cloth",
            shape: vec![n, n, 3],
            points: self
                .positions()
                .iter()
                .flat_map(|p| [p.x as f64, p.y as f64, p.z as f64])
                .collect(),
            radius: None,
        });
    }
    fn describe(&self) -> String {
        let n = self.spec.n;
        format!("one {n} x {n} cloth")
    }
}
