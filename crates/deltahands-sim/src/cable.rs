//! A small XPBD cable: a chain of particles with stretch and bending links that lies on
//! the table, collides with itself, the table and the fingertips with static and kinetic
//! friction, and is held by the fingertips' pinches. The solver, the contacts with the
//! table and the tips and the pinch model are [`crate::xpbd`]'s, shared with the cloth;
//! this module holds what is the cable's own.
//!
//! The model, and what it leaves out:
//! - **Particles and links.** `n` particles spaced `length / (n - 1)` apart along the
//!   cable, mass from the mass per length. Distance links between neighbours (stretch) and
//!   between particles two apart (bending: the distance-based bending of PBD ropes, which
//!   resists a bend with a force that grows with its curvature), each with its XPBD
//!   compliance (m/N). No torsion: a cable lying on a table twists freely, and its twist
//!   does not change its shape there. The rest shape is straight: no plastic memory of
//!   the coil it came from.
//! - **Collisions.** Particles are spheres of `radius`, overlapping along the cable (the
//!   spacing is below the diameter), so the chain is a continuous tube to the table, the
//!   tips and itself. Self-collision: every pair of particles at least two apart along
//!   the cable is kept `2 radius` apart, with position-based friction between the two
//!   strands; the pairs are found by a sort and sweep along x (the order of the last
//!   substep, nearly sorted already). A strand cannot pass through another: a loop pulled
//!   tight jams instead of slipping through itself.
//! - **One-way coupling.** The cable (a few grams) does not push on the fingertips or the
//!   table; the fingertips' contacts are rapier's. So two fingertips closing on the cable
//!   meet each other (a real cable would keep them its diameter apart) and hold the
//!   particles between them, and a tip pressed down onto the cable pushes it aside to the
//!   table.
//! - **Pinch** ([`crate::xpbd`]): a tip pressing on the table holds the particles it
//!   touches there (it drags the cable, it cannot lift it); two tips squeezing each other
//!   hold the particles within reach of both (they can lift it). Held particles do not
//!   move in the link solve, so the tension of a dragged cable reaches the pinch within
//!   the substep. The taut-pinch rule uses the length along the cable between two held
//!   particles; a follow-the-leader pass from the held particles to the free ends keeps a
//!   dragged tail from stretching. Nothing is caught from a distance: only particles
//!   within `pinch_reach` of a tip's surface attach.
//! - **Randomisation** ([`CableRanges`]): length, mass per length, stretch and bending
//!   compliance and friction drawn per episode; the particle count stays, so the
//!   spacing follows the length.

use nalgebra::Vector3;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::tasks::Drawable;
use crate::world::ExtraBody;
use crate::xpbd::{friction_correction, Link, Material, Particles, Surface, TAUT, TETHER_SLACK};
pub use crate::xpbd::{Attachment, TipMotion, V};

/// Particles fewer than this apart along the cable do not collide with each other (the
/// links keep them apart).
const SELF_SKIP: usize = 2;

/// The largest particle speed, m/s ([`crate::xpbd::Surface::max_speed`]): ten times the
/// wrist's top speed, and above a free fall from the palm's height.
pub const MAX_SPEED: f32 = 1.0;

/// A link between neighbours stretched by more than this (relative) means the solver
/// has failed: the world stops with a physics error. A dragged cable stretches by under
/// 5%; a fingertip pressed down across the cable can sit between two particles (the
/// collisions are the particles', not the links'), which stretches their link to at most
/// the tip's diameter plus the cable's, about 19 mm or 3.8 times the rest length, until
/// the tip leaves; beyond that the solve has failed.
pub const TORN_STRETCH: f64 = 4.0;

/// The cable's parameters; every field has its unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableSpec {
    /// Length, m.
    pub length: f64,
    /// Particles along it (at least 3).
    pub n: usize,
    /// Radius of the cable (a particle's collision radius), m.
    pub radius: f64,
    /// Mass per length, kg/m.
    pub linear_density: f64,
    /// XPBD compliance of the stretch and bending links, m/N.
    pub stretch_compliance: f64,
    pub bend_compliance: f64,
    /// Friction with the table, the fingertips and itself: static and kinetic.
    pub table_friction: [f64; 2],
    pub tip_friction: [f64; 2],
    pub self_friction: [f64; 2],
    /// Whether strands collide with each other (off only to show what it prevents).
    pub self_collision: bool,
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

impl Default for CableSpec {
    fn default() -> Self {
        Self {
            length: 0.2,
            n: 40,
            radius: 0.0035,
            linear_density: 0.02,
            stretch_compliance: 1e-7,
            bend_compliance: 1.0,
            table_friction: [0.5, 0.42],
            tip_friction: [0.9, 0.8],
            self_friction: [0.3, 0.25],
            self_collision: true,
            damping: 1.0,
            substep: 0.0025,
            iterations: 2,
            pinch_force: 0.1,
            pinch_reach: 0.0015,
        }
    }
}

impl CableSpec {
    /// Rest distance between neighbouring particles, m.
    pub fn spacing(&self) -> f64 {
        self.length / (self.n.max(2) - 1) as f64
    }

    /// The contact and pinch parameters the shared solver reads.
    pub fn surface(&self) -> Surface {
        Surface {
            radius: self.radius as f32,
            table_friction: self.table_friction,
            tip_friction: self.tip_friction,
            damping: self.damping,
            substep: self.substep,
            iterations: self.iterations,
            pinch_force: self.pinch_force,
            pinch_reach: self.pinch_reach,
            pin_held: true,
            max_speed: Some(MAX_SPEED),
            strict_table: true,
            slide_through: true,
        }
    }
}

/// Ranges the per-episode cable is drawn from (uniformly, each bound included); the
/// other fields of the spec stay as given. Every range is `[low, high]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableRanges {
    /// Length, m.
    pub length: [f64; 2],
    /// Mass per length, kg/m.
    pub linear_density: [f64; 2],
    /// XPBD compliance of the stretch links, m/N.
    pub stretch_compliance: [f64; 2],
    /// XPBD compliance of the bending links, m/N (larger: floppier).
    pub bend_compliance: [f64; 2],
    /// Static friction with the table (kinetic is `kinetic_ratio` of it).
    pub table_friction: [f64; 2],
    /// Static friction with the fingertips.
    pub tip_friction: [f64; 2],
    /// Kinetic over static friction (table, tips and the cable on itself).
    pub kinetic_ratio: f64,
}

impl Default for CableRanges {
    fn default() -> Self {
        Self {
            length: [0.18, 0.22],
            linear_density: [0.015, 0.03],
            stretch_compliance: [5e-8, 2e-7],
            bend_compliance: [0.3, 3.0],
            table_friction: [0.4, 0.6],
            tip_friction: [0.8, 1.0],
            kinetic_ratio: 0.85,
        }
    }
}

impl CableRanges {
    /// `base` with length, mass per length, stiffness and friction drawn from the ranges.
    /// The particle count stays `base.n`, so the spacing follows the length.
    pub fn sample(&self, base: CableSpec, rng: &mut impl Rng) -> CableSpec {
        let mut draw = |r: [f64; 2]| {
            if r[1] > r[0] {
                rng.random_range(r[0]..=r[1])
            } else {
                r[0]
            }
        };
        let k = self.kinetic_ratio;
        let length = draw(self.length);
        let linear_density = draw(self.linear_density);
        let stretch_compliance = draw(self.stretch_compliance);
        let bend_compliance = draw(self.bend_compliance);
        let mu_table = draw(self.table_friction);
        let mu_tip = draw(self.tip_friction);
        CableSpec {
            length,
            linear_density,
            stretch_compliance,
            bend_compliance,
            table_friction: [mu_table, k * mu_table],
            tip_friction: [mu_tip, k * mu_tip],
            self_friction: [base.self_friction[0], k * base.self_friction[0]],
            ..base
        }
    }
}

/// The cable's state (cloneable and serialisable: part of a world's snapshot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cable {
    pub spec: CableSpec,
    body: Particles,
    /// Particles in order of x for the self-collision sweep, kept from substep to substep
    /// (nearly sorted already). The sort is by (x, index), a total order, so the pairs and
    /// the order they are solved in do not depend on it.
    order: Vec<u32>,
    /// Scratch of the sweep (x of `order`'s particles) and of the taut-pinch rule.
    #[serde(skip)]
    keys: Vec<f32>,
    #[serde(skip)]
    along: Vec<f32>,
    /// Number of substeps taken.
    pub substeps: u64,
}

/// The cable as the solver sees it: lengths along the chain, and its self-collision.
struct Chain<'a> {
    /// Spacing, m.
    d: f32,
    radius: f32,
    friction: [f64; 2],
    enabled: bool,
    order: &'a mut Vec<u32>,
    keys: &'a mut Vec<f32>,
    /// Length along the cable from its first particle to each, m (taut pinches).
    along: &'a mut Vec<f32>,
}

impl Material for Chain<'_> {
    fn prepare_taut(&mut self, p: &[V]) {
        self.along.clear();
        self.along.push(0.0);
        let mut s = 0.0;
        for w in p.windows(2) {
            s += (w[1] - w[0]).norm();
            self.along.push(s);
        }
    }
    /// The cable the anchors ask for is the length from each anchor to its particle plus
    /// the length along the cable between the particles. Beyond the length between the
    /// particles (plus TAUT), the weaker pinch lets the excess through: its anchor moves
    /// that far along the cable toward the other pinch (first to its own particle, then
    /// along the particles beyond), so a loop jammed between the pinches limits the pull
    /// as a straight taut cable does.
    fn taut_slip(&self, a: usize, b: usize, ta: &V, tb: &V, p: &[V]) -> Option<V> {
        let taut = self.d * a.abs_diff(b) as f32 * (1.0 + TAUT);
        let needed =
            (ta - p[a]).norm() + (self.along[b] - self.along[a]).abs() + (p[b] - tb).norm();
        let mut left = needed - taut;
        if left <= 0.0 {
            return None;
        }
        let mut at = *ta;
        let mut k = a;
        loop {
            let next = p[k];
            let step = (next - at).norm();
            if step >= left {
                return Some(at + (next - at) * (left / step));
            }
            left -= step;
            at = next;
            if k == b {
                return Some(at);
            }
            k = if b > a { k + 1 } else { k - 1 };
        }
    }
    /// Follow the leader: from the held particles out to the free ends, each free link is
    /// shortened to its rest length (plus the slack) by moving its outer particle, which
    /// makes a dragged tail inextensible in one pass. Between two held particles the
    /// taut-pinch rule bounds the stretch instead.
    fn tethers(&self, p: &mut [V], _roots: &[usize], held: &[bool]) {
        let n = p.len();
        let rest = self.d * (1.0 + TETHER_SLACK);
        let pull = |p: &mut [V], from: usize, to: usize| {
            let g = p[to] - p[from];
            let len2 = g.norm_squared();
            if len2 > rest * rest && len2 > 1e-18 {
                p[to] = p[from] + g * (rest / len2.sqrt());
            }
        };
        let (Some(first), Some(last)) =
            (held.iter().position(|&h| h), held.iter().rposition(|&h| h))
        else {
            return;
        };
        for k in last + 1..n {
            pull(p, k - 1, k);
        }
        for k in (0..first).rev() {
            pull(p, k + 1, k);
        }
    }

    fn along(&self, p: &[V], i: usize) -> Option<V> {
        let n = p.len();
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        let t = p[b] - p[a];
        let t = V::new(t.x, t.y, 0.0);
        let l = t.norm();
        (l > 1e-9).then(|| t / l)
    }

    fn self_contacts(&mut self, p: &mut [V], x: &[V], held: &[bool]) {
        if !self.enabled {
            return;
        }
        let n = p.len();
        if self.order.len() != n {
            *self.order = (0..n as u32).collect();
        }
        // Insertion sort by (x, index): linear when little has moved.
        let key = |i: u32| (p[i as usize].x, i);
        for k in 1..n {
            let mut j = k;
            while j > 0 && key(self.order[j - 1]) > key(self.order[j]) {
                self.order.swap(j - 1, j);
                j -= 1;
            }
        }
        self.keys.clear();
        self.keys
            .extend(self.order.iter().map(|&i| p[i as usize].x));
        let reach = 2.0 * self.radius;
        for a in 0..n {
            let i = self.order[a] as usize;
            for b in a + 1..n {
                if self.keys[b] - self.keys[a] >= reach {
                    break;
                }
                let j = self.order[b] as usize;
                if i.abs_diff(j) < SELF_SKIP || (held[i] && held[j]) {
                    continue;
                }
                let d = p[i] - p[j];
                let dist2 = d.norm_squared();
                if dist2 >= reach * reach || dist2 < 1e-18 {
                    continue;
                }
                // Held particles follow their tips: the other one moves all the way.
                let (wi, wj) = match (held[i], held[j]) {
                    (true, _) => (0.0, 1.0),
                    (_, true) => (1.0, 0.0),
                    _ => (0.5, 0.5),
                };
                let dist = dist2.sqrt();
                let nrm = d / dist;
                let pen = reach - dist;
                p[i] += nrm * (pen * wi);
                p[j] -= nrm * (pen * wj);
                let rel = (p[i] - x[i]) - (p[j] - x[j]);
                let tan = rel - nrm * rel.dot(&nrm);
                let f = friction_correction(tan, pen, self.friction);
                p[i] -= f * wi;
                p[j] += f * wj;
            }
        }
    }
}

impl Cable {
    /// Whether `self` (decoded from a state) is this world's cable (`like`): the same
    /// spec and particle counts, its sweep order a permutation, every value finite and in
    /// bounds.
    pub(crate) fn check_like(&self, like: &Cable, tips: usize) -> Result<(), String> {
        let (s, t) = (&self.spec, &like.spec);
        if s.n != t.n
            || s.substep.to_bits() != t.substep.to_bits()
            || s.iterations != t.iterations
            || !crate::xpbd::spec_in_range(s)
        {
            return Err("its cable differs in spec from this world's".into());
        }
        let n = like.body.x.len();
        let mut seen = vec![false; n];
        if self.order.len() != n
            || !self
                .order
                .iter()
                .all(|&i| (i as usize) < n && !std::mem::replace(&mut seen[i as usize], true))
        {
            return Err("its cable's particle order is not a permutation".into());
        }
        self.body
            .check_like(&like.body, tips)
            .map_err(|e| format!("its cable {e}"))
    }

    /// A cable through `points` (m, world): its particles, which should be about
    /// [`CableSpec::spacing`] apart (the links' rest lengths come from the spec, so a
    /// cable laid shorter or longer than its length springs back); `spec.n` is set to
    /// their number.
    pub fn new(mut spec: CableSpec, points: &[Vector3<f64>]) -> Cable {
        spec.n = points.len();
        let n = spec.n;
        let d = spec.spacing();
        let x: Vec<V> = points.iter().map(|p| p.cast::<f32>()).collect();
        let mut links = Vec::with_capacity(2 * n);
        // Per particle its stretch link then its bending link: one sweep carries a
        // correction along the whole cable.
        for i in 0..n {
            if i + 1 < n {
                links.push(Link {
                    a: i as u32,
                    b: (i + 1) as u32,
                    rest: d as f32,
                    compliance: spec.stretch_compliance as f32,
                });
            }
            if i + 2 < n {
                links.push(Link {
                    a: i as u32,
                    b: (i + 2) as u32,
                    rest: (2.0 * d) as f32,
                    compliance: spec.bend_compliance as f32,
                });
            }
        }
        let mass = spec.linear_density * spec.length / n.max(1) as f64;
        Cable {
            spec,
            body: Particles::new(x, mass, links),
            order: (0..n as u32).collect(),
            keys: Vec::new(),
            along: Vec::new(),
            substeps: 0,
        }
    }

    /// A straight cable of `spec.n` particles lying on the table, its middle at `centre`
    /// (m, world; z is the axis height), along the direction `yaw` (rad) from x.
    pub fn straight(spec: CableSpec, centre: Vector3<f64>, yaw: f64) -> Cable {
        let n = spec.n.max(3);
        let d = spec.spacing();
        let u = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let points: Vec<Vector3<f64>> = (0..n)
            .map(|i| centre + u * ((i as f64 - 0.5 * (n - 1) as f64) * d))
            .collect();
        Cable::new(spec, &points)
    }

    pub fn num_particles(&self) -> usize {
        self.body.len()
    }
    /// Particle positions, m (world), from one end to the other.
    pub fn positions(&self) -> &[V] {
        self.body.positions()
    }
    pub fn velocities(&self) -> &[V] {
        self.body.velocities()
    }
    pub fn attachments(&self) -> &[Attachment] {
        self.body.attachments()
    }
    /// Whether some particle is held between two fingertips squeezing each other.
    pub fn pinched_by_pair(&self) -> bool {
        self.body.pinched_by_pair()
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
    /// Force carried by tip k's attachments in the last substep, N.
    pub fn held_force(&self, k: usize) -> f64 {
        self.body.held_force(k)
    }
    /// Whether every position and velocity is finite.
    pub fn is_finite(&self) -> bool {
        self.body.is_finite()
    }

    /// Distance between the two ends, m.
    pub fn end_to_end(&self) -> f64 {
        let x = self.positions();
        (x[x.len() - 1] - x[0]).norm() as f64
    }

    /// Largest relative stretch of any link between neighbours, held ones included (an
    /// upper bound of [`Cable::stretch`]'s, without its allocation: the world checks it
    /// every physics step).
    pub fn max_link_stretch(&self) -> f64 {
        let rest = self.spec.spacing() as f32;
        self.positions()
            .windows(2)
            .map(|w| ((w[1] - w[0]).norm() - rest) / rest)
            .fold(0.0f32, f32::max) as f64
    }

    /// Largest and mean relative stretch of the links between neighbours,
    /// `max(0, l - rest) / rest`, leaving out those inside a pinch (both ends held: the
    /// pinch keeps them as it caught them, squashed between the tips).
    pub fn stretch(&self) -> (f64, f64) {
        let x = self.positions();
        // A scan of the few attachments rather than a mask: this runs every env step.
        let held = |i: usize| self.attachments().iter().any(|a| a.particle as usize == i);
        let rest = self.spec.spacing() as f32;
        let mut max: f64 = 0.0;
        let mut sum = 0.0;
        let mut count = 0;
        for (i, w) in x.windows(2).enumerate() {
            if held(i) && held(i + 1) {
                continue;
            }
            let e = (((w[1] - w[0]).norm() - rest) / rest).max(0.0) as f64;
            max = max.max(e);
            sum += e;
            count += 1;
        }
        (max, sum / count.max(1) as f64)
    }

    /// Smallest distance between the centres of two particles that collide with each other
    /// (at least two apart along the cable), m: below twice the radius they overlap.
    pub fn min_self_distance(&self) -> f64 {
        let x = self.positions();
        let mut best = f32::INFINITY;
        for i in 0..x.len() {
            for j in i + SELF_SKIP..x.len() {
                best = best.min((x[i] - x[j]).norm());
            }
        }
        best as f64
    }

    /// Places where the cable crosses itself seen from above: pairs of non-adjacent
    /// segments whose projections on the table intersect.
    pub fn crossings(&self) -> usize {
        crossings(self.positions())
    }

    /// Advance by `dt` s (a physics step) in substeps, the tips moving linearly from
    /// their start to their end, under gravity `g` (m/s^2, along -z).
    pub fn step(&mut self, dt: f64, g: f64, tips: &[TipMotion]) {
        let s = self.spec;
        let mut chain = Chain {
            d: s.spacing() as f32,
            radius: s.radius as f32,
            friction: s.self_friction,
            enabled: s.self_collision,
            order: &mut self.order,
            keys: &mut self.keys,
            along: &mut self.along,
        };
        self.substeps += self.body.step(&s.surface(), &mut chain, dt, g, tips);
    }
}

/// The cable as an extra body of a world: stepped after rapier's step (and after a
/// cloth) with the fingertips' sweeps, stopped when torn, drawn as its particles under
/// `cable`, (n, 3), with its radius under `cable_radius`.
impl ExtraBody for Cable {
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
        if !self.is_finite() {
            return Some("non-finite cable state".into());
        }
        // The allocation-free bound first (it counts pinched links too, which a pinch
        // only squashes); the exact figure only when it is exceeded.
        let torn = self.max_link_stretch() > TORN_STRETCH;
        let stretch = if torn { self.stretch().0 } else { 0.0 };
        (stretch > TORN_STRETCH).then(|| {
            format!(
                "cable torn: a link stretched by {:.0}% (the solver's limit is {:.0}%)",
                100.0 * stretch,
                100.0 * TORN_STRETCH
            )
        })
    }
    fn error_detail(&self) -> Option<String> {
        let x = self.positions();
        let rest = self.spec.spacing() as f32;
        let (i, e) = (0..x.len() - 1)
            .map(|i| (i, (x[i + 1] - x[i]).norm() / rest - 1.0))
            .fold((0, 0.0f32), |a, b| if b.1 > a.1 { b } else { a });
        let held: Vec<(u32, usize)> = self
            .attachments()
            .iter()
            .map(|a| (a.particle, a.tip))
            .collect();
        Some(format!(
            " (longest link {i}: +{:.0}%; held (particle, tip): {held:?}; particles {:?} {:?})",
            100.0 * e,
            x[i],
            x[i + 1]
        ))
    }
    fn draw(&self, out: &mut Vec<Drawable>) {
        out.push(Drawable::Points {
            key: "cable",
            shape: vec![self.num_particles(), 3],
            points: flat_points(self.positions()),
            radius: Some(self.spec.radius),
        });
    }
    fn describe(&self) -> String {
        format!("one {}-particle cable", self.num_particles())
    }
}

/// Points as a flat list of f64 coordinates (a drawable's).
pub fn flat_points(x: &[V]) -> Vec<f64> {
    x.iter()
        .flat_map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect()
}

/// Self-crossings of a polyline seen from above (see [`Cable::crossings`]).
pub fn crossings(x: &[V]) -> usize {
    let cross = |o: &V, a: &V, b: &V| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    let mut count = 0;
    for i in 0..x.len().saturating_sub(1) {
        for j in i + 2..x.len() - 1 {
            let (p, q, r, s) = (&x[i], &x[i + 1], &x[j], &x[j + 1]);
            let d1 = cross(r, s, p);
            let d2 = cross(r, s, q);
            let d3 = cross(p, q, r);
            let d4 = cross(p, q, s);
            if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
                count += 1;
            }
        }
    }
    count
}
