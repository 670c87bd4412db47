//! The XPBD machinery the deformable bodies share ([`crate::cloth`], [`crate::cable`]):
//! particles joined by distance links, stepped in small substeps, colliding with the table
//! and with the fingertips (spheres sweeping linearly over a physics step) with static and
//! kinetic friction, and held by the fingertips through the pinch model.
//!
//! A body brings its particles, its links and a [`Material`]: when the material between
//! two pinches is taut (across the cloth's grid, along the cable), its long-range
//! constraints, and its contacts with itself (the cable's).
//!
//! - **Substeps.** One physics step is split into substeps of about `substep` s. Each
//!   predicts the particles under gravity and damping, solves the links (XPBD compliance
//!   in m/N, one Gauss-Seidel sweep per pass in the body's link order, passes alternating
//!   direction, solved 4 links at a time in colours that keep the sweep's numbers exact
//!   ([`Colours`]; the "small steps" form of XPBD, whose multipliers start at zero every
//!   substep), the
//!   attachments, the tethers, the body's own contacts, then the contacts with the tips
//!   and the table, and derives the velocities from the positions.
//! - **Contacts.** Particles are spheres of `radius`. The table is the plane z = 0 and a
//!   fingertip a sphere moving linearly over the step; a contact is projected out and
//!   gets position-based Coulomb friction relative to the surface's own motion: the
//!   tangential motion is undone while it is within `mu_s` times the normal correction,
//!   and reduced by `mu_k` times it beyond.
//! - **One-way coupling.** The body (grams) does not push on the fingertips or the table;
//!   the fingertips' own contacts are rapier's.
//! - **Pinch.** When a fingertip starts pressing on the table with a normal force above
//!   `pinch_force`, the particles under it (within `pinch_reach` of its surface and of
//!   the table) are attached to it: anchors fixed relative to the tip, stiff XPBD
//!   constraints. While two tips squeeze each other above `pinch_force`, the particles
//!   within reach of both surfaces are attached too. A tip's attachments share a friction
//!   limit `mu_s N`; beyond it they slip (the anchors move with the particles until the
//!   force is back at `mu_k N`). When the squeeze ends the tip lets go of everything.
//!   Two anchors of different tips farther apart than the material between them allows
//!   (plus 2%) are taut: the pinch with the smaller friction limit slips until the body
//!   is just taut (the material says when: the cloth by the straight distance across its
//!   grid, the cable by its length between the two, which a loop jammed between the
//!   pinches shortens). The material's long-range constraints keep a dragged or hanging
//!   body from stretching with few constraint passes: the cloth's tethers (Kim et al.
//!   2012: no particle farther from a tip's first held particle than the rest distance
//!   between them, plus 1%), the cable's follow-the-leader pass from the held particles
//!   out to its free ends.
//! - **Sliding through a pinch** ([`Surface::slide_through`], the cable's). A slip (the
//!   taut rule, the kinetic slip, the pull through the pinch) moves a held particle, and
//!   its anchor, along with the body; once an anchor is a particle diameter beyond the
//!   catching distance from its tip's centre the tip lets go of that particle and catches
//!   what has slid under it, as a new squeeze would. So the body slides under a slipping
//!   tip, which holds only what touches it. The taut rule also applies between two tips
//!   squeezing each other, which for the cloth hold one fold but for the cable can each
//!   hold a strand of their own. The table's friction on the free particles then comes
//!   after the pull through the pinch, whose threshold is 10% stretch ([`PULL_STRETCH`]):
//!   a dragged cable's friction (millinewtons) and the link solve's residual (2.5%) are no
//!   reason for a pinch to give.
//!   Nothing is caught from a distance: only particles within `pinch_reach` of a tip's
//!   surface can attach.

use deltahands_core::hand::MAX_FINGERS;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A particle position or velocity (m, m/s; f32: the solver's precision).
pub type V = Vector3<f32>;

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

/// The contact and pinch parameters of a body, from its spec.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// Collision radius of a particle, m.
    pub radius: f32,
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
    /// Held particles do not move in the link solve (their links correct the free end
    /// only), so tension reaches a pinch within the substep; the cloth keeps the form its
    /// scripted fold was tuned on, where both ends of every link move.
    pub pin_held: bool,
    /// Largest particle speed after a substep, m/s (None: no bound). The fingertip
    /// contacts are projections, one tip after another: a particle caught in a gap
    /// narrower than itself between two tips (and the table) is pushed back and forth
    /// within the substep, and the velocity update turns those pushes into speed that
    /// feeds on itself. The cable bounds it (the cloth's scripted folds were tuned
    /// without a bound, which none of them reaches; see docs/cable.md).
    pub max_speed: Option<f32>,
    /// The table bounds every particle, held ones too (an anchor below the table is
    /// lifted onto it), and a fingertip pushes a particle out to the nearest point that is
    /// outside the tip and above the table, across the body (sideways along the table
    /// when the tip presses it down), instead of along the tip's normal and then back up
    /// by the table. Without it a particle under a tip coming down onto the table is
    /// pushed down and lifted back each substep, stays inside the tip, and its links tear
    /// when it escapes; and a held particle that slips sinks through the table. The cable
    /// uses it; the cloth, whose scripted folds were tuned without it, does not
    /// (docs/cable.md).
    pub strict_table: bool,
    /// A slipping pinch lets the body slide under the tip instead of carrying its anchors
    /// along the body: an anchor that ends a substep more than [`SLIDE_HOLD`] particle
    /// diameters beyond the catching distance from its tip's centre is let go, and the tip
    /// catches what has slid under it as a new squeeze would; so a tip holds only what
    /// touches it. Two tips squeezing each other are under the taut rule too (each can
    /// hold a strand of its own), and the table's friction on the free particles comes
    /// after the pull through the pinch, at [`PULL_STRETCH`]. The cable uses it; the
    /// cloth, whose scripted folds were tuned on anchors that move with a slip, does not
    /// (docs/cable.md).
    pub slide_through: bool,
}

/// With [`Surface::slide_through`], how far beyond the catching distance (tip radius +
/// particle radius + reach) an anchor may be before the tip lets go of its particle, in
/// particle diameters: a margin, so a particle at the edge of the patch does not chatter
/// between caught and let go.
pub const SLIDE_HOLD: f32 = 1.0;

/// A distance link between two particles: rest length (m) and XPBD compliance (m/N).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Link {
    pub a: u32,
    pub b: u32,
    pub rest: f32,
    pub compliance: f32,
}

/// A particle held by a fingertip: its anchor in the tip's frame (an offset from the tip
/// centre; tips are spheres, so their rotation is not needed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Attachment {
    pub particle: u32,
    pub tip: usize,
    pub offset: V,
}

/// What a body's shape adds to the shared solver.
pub(crate) trait Material {
    /// Called once per substep before [`Material::taut_gap`] when some tips hold
    /// particles, with the predicted positions `p`.
    fn prepare_taut(&mut self, _p: &[V]) {}
    /// Where the anchor `ta` (m, world) of particle `a`, held by the weaker of two tips,
    /// slips to for the body between it and particle `b` (anchor `tb`) to be no more than
    /// taut (stretched by [`TAUT`]), or `None` if it is not taut; `p` the predicted
    /// positions.
    fn taut_slip(&self, a: usize, b: usize, ta: &V, tb: &V, p: &[V]) -> Option<V>;
    /// Keep the particles `p` from stretching away from the held ones (`held`; `roots`
    /// holds each holding tip's first held particle): the body's long-range constraints,
    /// which few constraint passes need.
    fn tethers(&self, p: &mut [V], roots: &[usize], held: &[bool]);
    /// The body's contacts with itself, solved after the tethers and before the contacts
    /// with the tips and the table: `p` the predicted positions, `x` those at the start
    /// of the substep, `held` the particles the tips hold.
    fn self_contacts(&mut self, _p: &mut [V], _x: &[V], _held: &[bool]) {}
    /// The body's direction at particle `i` in the table's plane (unit), if it has one:
    /// a tip pressing it onto the table rolls it out across this direction
    /// ([`Surface::strict_table`]).
    fn along(&self, _p: &[V], _i: usize) -> Option<V> {
        None
    }
}

/// Compliance of an attachment, m/N: stiff, so a pinched particle follows its tip.
const ATTACH_COMPLIANCE: f32 = 1e-6;
/// Stretch at which the body between two pinches counts as taut.
pub(crate) const TAUT: f32 = 0.02;
/// With [`Surface::slide_through`], the stretch of a link out of a hold at which the hold
/// gives ([`Particles::pull_through`]): well above what the link solve leaves in a cable
/// dragged across the table (2.5% measured), so only a push (a tip, the cable on itself)
/// pulls the cable through a pinch.
pub const PULL_STRETCH: f32 = 0.1;
/// Slack of the tethers from held particles, as a fraction of the rest distance.
pub(crate) const TETHER_SLACK: f32 = 0.01;

/// The particles of a body and the state of its pinches (cloneable and serialisable: part
/// of a world's snapshot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    pub(crate) x: Vec<V>,
    v: Vec<V>,
    p: Vec<V>,
    inv_mass: f32,
    pub(crate) links: Vec<Link>,
    attachments: Vec<Attachment>,
    /// Force the attachments of each tip carried in the last substep, N.
    held_force: Vec<f64>,
    was_squeezed: Vec<bool>,
    /// Tips squeezing another tip at the last pinch update.
    pair_squeezed: Vec<bool>,
    /// Scratch of a substep: per particle whether it is held.
    held_mask: Vec<bool>,
    /// The links in colours for the SIMD solve: derived from `links`, so not part of a
    /// snapshot (rebuilt by the first step after a restore).
    #[serde(skip)]
    colours: Colours,
}

/// Whether every number of a deformable body's spec (decoded from a state) is finite, >= 0
/// and at most 1e6: an episode draws its own sizes and frictions, so they are checked by
/// range, while what sets the cost of a step (particles, substep, passes) must equal this
/// world's.
pub(crate) fn spec_in_range<S: Serialize>(spec: &S) -> bool {
    fn ok(v: &serde_json::Value) -> bool {
        match v {
            serde_json::Value::Null => false,
            serde_json::Value::Number(n) => n
                .as_f64()
                .is_some_and(|x| x.is_finite() && (0.0..=1e6).contains(&x)),
            serde_json::Value::Array(a) => a.iter().all(ok),
            serde_json::Value::Object(m) => m.values().all(ok),
            _ => true,
        }
    }
    serde_json::to_value(spec).is_ok_and(|v| ok(&v))
}

impl Particles {
    /// Whether `self` (decoded from a state) has the shape of `like` (this world's body):
    /// as many particles and links (its scratch empty or of that size, its per-tip
    /// entries at most one per tip; the SIMD solve's colours and gains are not in a state:
    /// they are rebuilt), a finite mass, the same links, held
    /// particles and tips that exist, positions within 10 m and speeds within 100 m/s.
    pub(crate) fn check_like(&self, like: &Particles, tips: usize) -> Result<(), String> {
        let n = like.x.len();
        if self.x.len() != n
            || self.v.len() != n
            || self.p.len() != n
            || ![0, n].contains(&self.held_mask.len())
            || self.held_force.len() > tips
            || self.was_squeezed.len() > tips
            || self.pair_squeezed.len() > tips
            || !(self.inv_mass.is_finite() && self.inv_mass > 0.0)
        {
            return Err(format!(
                "has another number of particles than this world's ({n})"
            ));
        }
        let same_links = self.links.len() == like.links.len()
            && self.links.iter().zip(&like.links).all(|(a, b)| {
                a.a == b.a
                    && a.b == b.b
                    && a.rest.is_finite()
                    && (0.0..=1.0).contains(&a.rest)
                    && a.compliance.is_finite()
                    && a.compliance >= 0.0
            });
        if !same_links {
            return Err("has other links than this world's".into());
        }
        if self.attachments.len() > n
            || !self.attachments.iter().all(|a| {
                (a.particle as usize) < n
                    && a.tip < tips
                    && a.offset.iter().all(|x| x.is_finite() && x.abs() <= 1.0)
            })
        {
            return Err("holds a particle or tip that does not exist".into());
        }
        let within = |v: &[V], bound: f32| {
            v.iter()
                .all(|q| q.iter().all(|x| x.is_finite()) && q.norm() <= bound)
        };
        if !within(&self.x, 10.0) || !within(&self.p, 10.0) || !within(&self.v, 100.0) {
            return Err("has a particle beyond 10 m or faster than 100 m/s".into());
        }
        Ok(())
    }

    /// Particles at `x` (m, world) at rest, each of mass `mass` (kg), joined by `links`.
    pub(crate) fn new(x: Vec<V>, mass: f64, links: Vec<Link>) -> Particles {
        Particles {
            v: vec![V::zeros(); x.len()],
            p: x.clone(),
            x,
            inv_mass: (1.0 / mass) as f32,
            attachments: Vec::new(),
            held_force: Vec::new(),
            was_squeezed: Vec::new(),
            pair_squeezed: Vec::new(),
            held_mask: Vec::new(),
            colours: Colours::new(&links),
            links,
        }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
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

    /// Whether some particle is held between two fingertips squeezing each other (a pinch
    /// that can lift, unlike a tip pressing on the table).
    pub fn pinched_by_pair(&self) -> bool {
        self.attachments
            .iter()
            .any(|a| self.pair_squeezed.get(a.tip).copied().unwrap_or(false))
    }

    /// Force carried by tip k's attachments in the last substep, N.
    pub fn held_force(&self, k: usize) -> f64 {
        self.held_force.get(k).copied().unwrap_or(0.0)
    }

    /// Particles held by each fingertip (entries past the hand's fingers are 0).
    pub fn held_per_tip(&self) -> [usize; MAX_FINGERS] {
        let mut held = [0usize; MAX_FINGERS];
        for a in &self.attachments {
            held[a.tip] += 1;
        }
        held
    }

    /// Whether every position and velocity is finite.
    pub fn is_finite(&self) -> bool {
        self.x
            .iter()
            .chain(&self.v)
            .all(|p| p.iter().all(|c| c.is_finite()))
    }

    /// Advance by `dt` s (a physics step) in substeps, the tips moving linearly from
    /// their start to their end, under gravity `g` (m/s^2, along -z). Returns the
    /// substeps taken.
    pub(crate) fn step<M: Material>(
        &mut self,
        s: &Surface,
        m: &mut M,
        dt: f64,
        g: f64,
        tips: &[TipMotion],
    ) -> u64 {
        if self.held_force.len() != tips.len() {
            self.held_force = vec![0.0; tips.len()];
        }
        if self.colours.len() != self.links.len() {
            self.colours = Colours::new(&self.links);
        }
        self.update_pinches(s, tips);
        let k = (dt / s.substep).round().max(1.0) as usize;
        let h = (dt / k as f64) as f32;
        for i in 0..k {
            let t0 = i as f64 / k as f64;
            let t1 = (i + 1) as f64 / k as f64;
            self.substep(s, m, h, g as f32, tips, t0, t1);
        }
        k as u64
    }

    /// Attach the particles a squeeze catches; release them when it ends.
    fn update_pinches(&mut self, s: &Surface, tips: &[TipMotion]) {
        let min = s.pinch_force;
        let squeezed =
            |t: &TipMotion| t.table_force > min || t.tip_force.is_some_and(|(_, f)| f > min);
        // Release when the squeeze ends: the held patch and fold go with it.
        self.attachments.retain(|a| squeezed(&tips[a.tip]));
        if self.was_squeezed.len() != tips.len() {
            self.was_squeezed = vec![false; tips.len()];
        }
        self.pair_squeezed.clear();
        self.pair_squeezed.extend(
            tips.iter()
                .map(|t| t.tip_force.is_some_and(|(_, f)| f > min)),
        );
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
                let caught = catches(s, tips, k, &xi, 0.0, started);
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

    /// One substep of `h` s: predict under gravity and damping, solve the links, hold the
    /// attachments, pull the tethers, collide (itself, the fingertips, the table), then the
    /// pinch's pull and slide, and the new velocities. The tips move from `t0` to `t1` (as
    /// fractions of the physics step).
    #[allow(clippy::too_many_arguments)]
    fn substep<M: Material>(
        &mut self,
        s: &Surface,
        m: &mut M,
        h: f32,
        g: f32,
        tips: &[TipMotion],
        t0: f64,
        t1: f64,
    ) {
        self.predict(s, h, g);
        self.prepare_gains(s, h);
        self.solve_links(s);
        self.hold_attachments(s, m, h, tips, t1);
        self.pull_tethers(m);
        m.self_contacts(&mut self.p, &self.x, &self.held_mask);
        self.collide(s, m, tips, t0, t1);
        self.pull_and_slide(s, tips, t1);
        self.finish(s, h);
    }

    /// Gravity, damping and the predicted positions.
    fn predict(&mut self, s: &Surface, h: f32, g: f32) {
        let damp = (1.0 - s.damping as f32 * h).max(0.0);
        for ((x, v), p) in self.x.iter().zip(self.v.iter_mut()).zip(self.p.iter_mut()) {
            v.z -= g * h;
            *v *= damp;
            *p = x + *v * h;
        }
    }

    /// Each link's XPBD gains for this substep, one per end: with `pin_held` a held
    /// particle has no inverse mass in the link solve.
    fn prepare_gains(&mut self, s: &Surface, h: f32) {
        let pinned = s.pin_held && !self.attachments.is_empty();
        if pinned {
            self.held_mask.clear();
            self.held_mask.resize(self.p.len(), false);
            for a in &self.attachments {
                self.held_mask[a.particle as usize] = true;
            }
        }
        let held = if pinned { &self.held_mask[..] } else { &[] };
        self.colours.prepare(self.inv_mass, h * h, held);
    }

    /// The link constraints: `s.iterations` passes over the colours, alternately forward
    /// and backward, each colour solved 4 links at a time.
    fn solve_links(&mut self, s: &Surface) {
        self.colours.solve(&mut self.p, s.iterations.max(1));
    }

    /// Attachments: stiff constraints to anchors on the moving tips, sharing each tip's
    /// friction limit, after the taut-pinch rule; sums each tip's held force.
    fn hold_attachments<M: Material>(
        &mut self,
        s: &Surface,
        m: &mut M,
        h: f32,
        tips: &[TipMotion],
        t1: f64,
    ) {
        for f in &mut self.held_force {
            *f = 0.0;
        }
        // Per tip, on the stack: the substep allocates nothing.
        let mut count = [0usize; MAX_FINGERS];
        for a in &self.attachments {
            count[a.tip] += 1;
        }
        let slipped = self.taut_slips(s, m, tips, t1);
        for (k, sl) in slipped[..tips.len()].iter().enumerate() {
            if *sl {
                self.held_force[k] = s.tip_friction[1]
                    * tips[k]
                        .table_force
                        .max(tips[k].tip_force.map_or(0.0, |(_, f)| f));
            }
        }
        let w = self.inv_mass;
        let h2 = h * h;
        for a in &mut self.attachments {
            let t = &tips[a.tip];
            let n = t.table_force.max(t.tip_force.map_or(0.0, |(_, f)| f));
            let limit_s = (s.tip_friction[0] * n / count[a.tip] as f64) as f32;
            let limit_k = (s.tip_friction[1] * n / count[a.tip] as f64) as f32;
            let i = a.particle as usize;
            let mut target = centre(t, t1) + a.offset;
            if s.strict_table && target.z < s.radius {
                target.z = s.radius;
                a.offset = target - centre(t, t1);
            }
            let d = self.p[i] - target;
            let dl = 1.0 / (w + ATTACH_COMPLIANCE / h2);
            // The force the full correction needs (lambda / h^2).
            let force = d.norm() * dl / h2;
            if force > limit_s {
                // Slip: correct only as far as the kinetic limit, and move the anchor
                // with the particle.
                let frac = limit_k / force;
                self.p[i] -= d * frac;
                if s.strict_table {
                    self.p[i].z = self.p[i].z.max(s.radius);
                }
                a.offset = self.p[i] - centre(t, t1);
                self.held_force[a.tip] += limit_k as f64;
            } else {
                self.p[i] = target;
                self.held_force[a.tip] += force as f64;
            }
        }
    }

    /// A taut body between two tips: it is nearly inextensible, so two anchors farther
    /// apart than the material between them allows need more force than any pinch holds;
    /// the pinch with the smaller friction limit slips until it is just taut. Returns the
    /// tips that slipped.
    fn taut_slips<M: Material>(
        &mut self,
        s: &Surface,
        m: &mut M,
        tips: &[TipMotion],
        t1: f64,
    ) -> [bool; MAX_FINGERS] {
        let limit = |t: &TipMotion| {
            s.tip_friction[0] * t.table_force.max(t.tip_force.map_or(0.0, |(_, f)| f))
        };
        let mut slipped = [false; MAX_FINGERS];
        if self.attachments.len() > 1 {
            m.prepare_taut(&self.p);
        }
        for ia in 0..self.attachments.len() {
            for ib in 0..self.attachments.len() {
                let (a, b) = (self.attachments[ia], self.attachments[ib]);
                // Tips squeezing each other hold the same fold of a cloth; a cable can lie
                // in several strands between them, each tip holding its own.
                let partners = !s.slide_through
                    && (tips[a.tip].tip_force.is_some_and(|(j, _)| j == b.tip)
                        || tips[b.tip].tip_force.is_some_and(|(j, _)| j == a.tip));
                if a.tip == b.tip
                    || partners
                    || limit(&tips[a.tip]) > limit(&tips[b.tip])
                    || (limit(&tips[a.tip]) == limit(&tips[b.tip]) && a.tip > b.tip)
                {
                    continue;
                }
                // a is on the weaker (or equal, lower-index) tip.
                let ta = centre(&tips[a.tip], t1) + a.offset;
                let tb = centre(&tips[b.tip], t1) + b.offset;
                let (pa, pb) = (a.particle as usize, b.particle as usize);
                if let Some(moved) = m.taut_slip(pa, pb, &ta, &tb, &self.p) {
                    self.attachments[ia].offset = moved - centre(&tips[a.tip], t1);
                    slipped[a.tip] = true;
                }
            }
        }
        slipped
    }

    /// Tethers: one root per tip, its first held particle, in the order the tips first
    /// appear among the attachments (on the stack). Leaves the held particles in
    /// `held_mask`.
    fn pull_tethers<M: Material>(&mut self, m: &mut M) {
        let (mut root_tip, mut roots, mut n_roots) = ([0; MAX_FINGERS], [0; MAX_FINGERS], 0);
        for a in &self.attachments {
            if !root_tip[..n_roots].contains(&a.tip) {
                root_tip[n_roots] = a.tip;
                roots[n_roots] = a.particle as usize;
                n_roots += 1;
            }
        }
        self.held_mask.clear();
        self.held_mask.resize(self.p.len(), false);
        for a in &self.attachments {
            self.held_mask[a.particle as usize] = true;
        }
        if n_roots > 0 {
            m.tethers(&mut self.p, &roots[..n_roots], &self.held_mask);
        }
    }

    /// The free particles against the fingertips (pushed out of each tip's sphere,
    /// friction relative to its motion) and, unless `slide_through`, the table.
    fn collide<M: Material>(&mut self, s: &Surface, m: &M, tips: &[TipMotion], t0: f64, t1: f64) {
        let r = s.radius;
        let mut spheres = [(V::zeros(), V::zeros(), 0.0f32); MAX_FINGERS];
        for (o, t) in spheres.iter_mut().zip(tips) {
            *o = (centre(t, t0), centre(t, t1), t.radius as f32 + r);
        }
        let spheres = &spheres[..tips.len()];
        for i in 0..self.p.len() {
            if self.held_mask[i] {
                continue;
            }
            // Fingertips: push out of the sphere, friction relative to its motion.
            for &(c0, c1, rad) in spheres {
                self.tip_contact(s, m, i, c0, c1, rad);
            }
            // Table (with `slide_through`, after the pull through the pinch).
            if !s.slide_through {
                self.table(i, r, s.table_friction);
            }
        }
    }

    /// Particle `i` against a fingertip sphere of radius `rad` (grown by the particle's)
    /// moving from `c0` to `c1` over the substep.
    fn tip_contact<M: Material>(&mut self, s: &Surface, m: &M, i: usize, c0: V, c1: V, rad: f32) {
        let r = s.radius;
        let d = self.p[i] - c1;
        let dist2 = d.norm_squared();
        if dist2 < rad * rad && dist2 > 1e-18 {
            let dist = dist2.sqrt();
            let mut nrm = d / dist;
            let mut pen = rad - dist;
            let out = self.p[i] + nrm * pen;
            if s.strict_table && out.z < r {
                let Some((n, p)) = self.exit_above_table(m, i, d, c0, c1, rad, r) else {
                    return;
                };
                (nrm, pen) = (n, p);
            }
            self.p[i] += nrm * pen;
            let surf = c1 - c0;
            let rel = (self.p[i] - self.x[i]) - surf;
            let tan = rel - nrm * rel.dot(&nrm);
            friction(&mut self.p[i], tan, pen, s.tip_friction);
        }
    }

    /// With `strict_table`, the way out of a fingertip for particle `i` (at `d` from the
    /// tip's centre `c1`) that stays on the table: the direction and length of the move, or
    /// `None` when it need not move. The nearest allowed point is on the circle where the
    /// tip (grown by the particle's radius `r` to `rad`) cuts the plane z = r.
    #[allow(clippy::too_many_arguments)]
    fn exit_above_table<M: Material>(
        &self,
        m: &M,
        i: usize,
        d: V,
        c0: V,
        c1: V,
        rad: f32,
        r: f32,
    ) -> Option<(V, f32)> {
        let dz = r - c1.z;
        let rho = (rad * rad - dz * dz).max(0.0).sqrt();
        // Across the body (a cable rolls out from under a tip sideways, all its particles
        // there to the same side), on the side the particle was at the substep's start (a
        // tip moving across the body pushes it ahead instead of letting it through) unless
        // that is more than a diameter away (then the side it is on now), else straight
        // out.
        let along = m.along(&self.p, i);
        let q = V::new(d.x, d.y, 0.0);
        let across = |v: V| {
            let mut flat = V::new(v.x, v.y, 0.0);
            if let Some(t) = along {
                flat -= t * t.dot(&flat);
            }
            let fl = flat.norm();
            if fl > 1e-6 {
                flat / fl
            } else if let Some(t) = along {
                V::new(-t.y, t.x, 0.0)
            } else {
                V::x()
            }
        };
        // From the particle's place on the table along `dir` to the circle of radius rho
        // about the tip's foot.
        let exit = |dir: V| {
            let b = q.dot(&dir);
            -b + (b * b - q.norm_squared() + rho * rho).max(0.0).sqrt()
        };
        let mut dir = across(self.x[i] - c0);
        let mut s_out = exit(dir);
        if s_out > 2.0 * r {
            dir = across(d);
            s_out = exit(dir);
        }
        let to = V::new(self.p[i].x, self.p[i].y, r) + dir * s_out;
        let step = to - self.p[i];
        let pen = step.norm();
        if pen < 1e-12 {
            return None;
        }
        Some((step / pen, pen))
    }

    /// With `strict_table`, the pull through a pinch; with `slide_through`, the table's
    /// friction on the free particles after it, and the pinch's slide.
    fn pull_and_slide(&mut self, s: &Surface, tips: &[TipMotion], t1: f64) {
        let r = s.radius;
        if s.strict_table && !self.attachments.is_empty() {
            self.pull_through(tips, t1, if s.slide_through { PULL_STRETCH } else { TAUT });
        }
        if s.slide_through {
            // The table's friction on the free particles comes after the pull through the
            // pinch: the few millinewtons it holds a dragged cable back by are no reason for
            // a pinch to give, which a link it stretches beyond taut would say.
            for i in 0..self.p.len() {
                if !self.held_mask[i] {
                    self.table(i, r, s.table_friction);
                }
            }
            if !self.attachments.is_empty() {
                self.slide(s, tips, t1);
            }
        }
    }

    /// The new velocities from the moves (capped at `max_speed`), and the new positions.
    fn finish(&mut self, s: &Surface, h: f32) {
        let inv_h = 1.0 / h;
        for ((x, v), p) in self.x.iter_mut().zip(self.v.iter_mut()).zip(&self.p) {
            *v = (p - *x) * inv_h;
            *x = *p;
        }
        if let Some(max) = s.max_speed {
            for v in &mut self.v {
                let s2 = v.norm_squared();
                if s2 > max * max {
                    *v *= max / s2.sqrt();
                }
            }
        }
    }
}

/// The centre of tip `t` at fraction `s` of the physics step.
fn centre(t: &TipMotion, s: f64) -> V {
    (t.start + (t.end - t.start) * s).cast::<f32>()
}

impl Particles {
    /// Particle `i` (radius `r`, m) against the table z = 0, with friction `mu`.
    fn table(&mut self, i: usize, r: f32, mu: [f64; 2]) {
        if self.p[i].z < r {
            let pen = r - self.p[i].z;
            self.p[i].z = r;
            let rel = self.p[i] - self.x[i];
            let tan = V::new(rel.x, rel.y, 0.0);
            friction(&mut self.p[i], tan, pen, mu);
        }
    }

    /// With [`Surface::slide_through`]: let go of the particles whose anchors a slip (the
    /// taut-pinch rule, the kinetic slip, the pull through the pinch) has carried beyond
    /// the tip's patch, and catch, as a new squeeze would, what has slid under the tip in
    /// their place. The particle positions are the substep's end (`p`), the tips at `t1`.
    fn slide(&mut self, s: &Surface, tips: &[TipMotion], t1: f64) {
        let r = s.radius;
        let reach = s.pinch_reach as f32;
        let mut lost = [false; MAX_FINGERS];
        self.attachments.retain(|a| {
            let hold = tips[a.tip].radius as f32 + r + reach + SLIDE_HOLD * 2.0 * r;
            let keep = a.offset.norm_squared() <= hold * hold;
            if !keep {
                lost[a.tip] = true;
            }
            keep
        });
        if !lost.iter().any(|&l| l) {
            return;
        }
        let centre = |t: &TipMotion| (t.start + (t.end - t.start) * t1).cast::<f32>();
        for (k, tip) in tips.iter().enumerate() {
            if !lost[k] {
                continue;
            }
            let c = centre(tip);
            for i in 0..self.p.len() {
                let xi = self.p[i];
                if !catches(s, tips, k, &xi, t1, true)
                    || self.attachments.iter().any(|a| a.particle == i as u32)
                {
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

    /// A fingertip pushing the free part of a body away from a hold (the contacts come
    /// after the link solve, and a held particle does not move in it) would stretch the
    /// link out of the hold without bound; with [`Surface::strict_table`] the hold gives
    /// instead: a held particle whose link to a free one is longer than taut moves toward
    /// it by the excess, and its anchor with it (the body is pulled through the pinch).
    fn pull_through(&mut self, tips: &[TipMotion], t1: f64, taut: f32) {
        let held = &self.held_mask;
        let mut moved = false;
        for pass in 0..2 {
            for k in 0..self.links.len() {
                let l = self.links[if pass == 0 {
                    k
                } else {
                    self.links.len() - 1 - k
                }];
                let (a, b) = (l.a as usize, l.b as usize);
                if held[a] == held[b] {
                    continue;
                }
                let (h, f) = if held[a] { (a, b) } else { (b, a) };
                let d = self.p[f] - self.p[h];
                let len = d.norm();
                let max = l.rest * (1.0 + taut);
                if len > max {
                    self.p[h] += d * ((len - max) / len);
                    moved = true;
                }
            }
        }
        if moved {
            for a in &mut self.attachments {
                let t = &tips[a.tip];
                let c = (t.start + (t.end - t.start) * t1).cast::<f32>();
                a.offset = self.p[a.particle as usize] - c;
            }
        }
    }
}

/// Whether tip `k` catches a particle at `xi` (m, world), the tips' centres taken at the
/// fraction `at` of the step: under a tip pressing on the table when its squeeze is new
/// (`new_squeeze`), or between two tips squeezing each other; in both cases within
/// `pinch_reach` of the tip's surface (nothing is caught from a distance).
fn catches(s: &Surface, tips: &[TipMotion], k: usize, xi: &V, at: f64, new_squeeze: bool) -> bool {
    let r = s.radius;
    let reach = s.pinch_reach as f32;
    let min = s.pinch_force;
    let near = |k: usize| {
        let t = &tips[k];
        let c = if at == 0.0 {
            t.start
        } else {
            t.start + (t.end - t.start) * at
        };
        (xi - c.cast::<f32>()).norm() < t.radius as f32 + r + reach
    };
    let on_table = || tips[k].table_force > min && xi.z < 2.0 * r + reach && near(k);
    let between = || {
        near(k)
            && tips[k]
                .tip_force
                .is_some_and(|(j, f)| f > min && j < tips.len() && near(j))
    };
    (new_squeeze && on_table()) || between()
}

/// The part of a tangential motion `tan` that position-based Coulomb friction undoes: all
/// of it if it is within `mu_s` times the normal correction `pen`, else `mu_k` times that.
pub(crate) fn friction_correction(tan: V, pen: f32, mu: [f64; 2]) -> V {
    let t = tan.norm();
    if t < 1e-12 {
        V::zeros()
    } else if t <= mu[0] as f32 * pen {
        tan
    } else {
        tan * ((mu[1] as f32 * pen) / t).min(1.0)
    }
}

fn friction(p: &mut V, tan: V, pen: f32, mu: [f64; 2]) {
    *p -= friction_correction(tan, pen, mu);
}

/// SIMD lanes of the link solve.
const LANES: usize = 4;
/// The lanes' type: 4 wide, as the portable x86-64 build (SSE2) runs 8-wide vectors in two
/// halves anyway, and 4 wide pads the colours' last chunks less (the cloth's 2,202 links
/// fill 2,548 lanes instead of 3,184).
type Lanes = wide::f32x4;

/// The links in colours for a SIMD solve that is the row-by-row Gauss-Seidel sweep, exactly.
///
/// Two links that share no particle commute: solving one does not change what the other
/// reads. So a sweep gives the same numbers, to the last bit, in any order that keeps the
/// order of every two links sharing a particle. A link's colour is its level in that order
/// (one more than the highest colour of the earlier links it shares a particle with): no
/// two links of a colour share a particle, a forward pass solves the colours in turn and a
/// backward pass in reverse, and within a colour the links are solved 4 SIMD lanes at a
/// time with the scalar sweep's arithmetic. The sweep order stays the body's (the cloth's
/// fold was tuned on its row order, and orders that converge differently cost the fold;
/// docs/performance.md). The 20 x 20 cloth's 2,202 links make 223 colours of up to 19
/// links; a cable's links each follow the one before, so its colours are single links,
/// solved without lanes.
///
/// In chunks of 4 (a colour's last chunk padded with links of a spare particle to itself,
/// which never move anything), the positions gathered from a struct-of-arrays copy: built
/// from registers, the lanes do not wait on narrow stores as a gather through memory does.
#[derive(Debug, Clone, Default)]
struct Colours {
    /// Colour `c` is the chunks `start[c]..start[c + 1]`.
    start: Vec<usize>,
    /// Per chunk, its links (the rest of its lanes padding).
    count: Vec<u8>,
    a: Vec<[u32; LANES]>,
    b: Vec<[u32; LANES]>,
    rest: Vec<[f32; LANES]>,
    compliance: Vec<[f32; LANES]>,
    /// Per lane, this substep's XPBD gain of each end: the correction of `a` is
    /// `gain_a * (rest / len - 1) * d`, with `gain_a = w_a / (w_a + w_b + compliance / h^2)`.
    gain_a: Vec<[f32; LANES]>,
    gain_b: Vec<[f32; LANES]>,
    /// The (inverse mass, h^2) the gains hold with nothing pinned: they change only with
    /// the substep and the pins, so a body that pins nothing computes them once.
    gains_for: Option<(f32, f32)>,
    /// Links coloured (the padding not counted).
    links: usize,
    /// The positions in struct-of-arrays form during the solve, with the spare particle
    /// last.
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
}

/// The colours are the links' (which the body compares) and scratch: two bodies equal in
/// everything else are equal, whether or not a restore has rebuilt their colours yet.
impl PartialEq for Colours {
    fn eq(&self, _: &Colours) -> bool {
        true
    }
}

impl Colours {
    fn new(links: &[Link]) -> Colours {
        let n = links
            .iter()
            .map(|l| l.a.max(l.b) as usize + 1)
            .max()
            .unwrap_or(0);
        // Per particle, one more than the colour of its latest link so far (0: none yet).
        let mut after = vec![0usize; n];
        let mut members: Vec<Vec<&Link>> = Vec::new();
        for l in links {
            let (a, b) = (l.a as usize, l.b as usize);
            let c = after[a].max(after[b]);
            after[a] = c + 1;
            after[b] = c + 1;
            if c == members.len() {
                members.push(Vec::new());
            }
            members[c].push(l);
        }
        let spare = n as u32;
        let mut out = Colours {
            start: vec![0],
            links: links.len(),
            x: vec![0.0; n + 1],
            y: vec![0.0; n + 1],
            z: vec![0.0; n + 1],
            ..Colours::default()
        };
        for colour in &members {
            for chunk in colour.chunks(LANES) {
                let (mut a, mut b) = ([spare; LANES], [spare; LANES]);
                let (mut rest, mut compliance) = ([0.0; LANES], [0.0; LANES]);
                for (j, l) in chunk.iter().enumerate() {
                    (a[j], b[j], rest[j], compliance[j]) = (l.a, l.b, l.rest, l.compliance);
                }
                out.count.push(chunk.len() as u8);
                out.a.push(a);
                out.b.push(b);
                out.rest.push(rest);
                out.compliance.push(compliance);
            }
            out.start.push(out.a.len());
        }
        out.gain_a = vec![[0.0; LANES]; out.a.len()];
        out.gain_b = vec![[0.0; LANES]; out.a.len()];
        out
    }

    fn len(&self) -> usize {
        self.links
    }

    /// The gains for a substep of `h2` s^2, particles of inverse mass `w`; `held` (empty:
    /// none) marks the particles pinned in the solve. The spare particle has no mass.
    fn prepare(&mut self, w: f32, h2: f32, held: &[bool]) {
        if held.is_empty() && self.gains_for == Some((w, h2)) {
            return;
        }
        self.gains_for = held.is_empty().then_some((w, h2));
        let spare = self.x.len() - 1;
        let inv = |i: u32| {
            let i = i as usize;
            if i == spare || held.get(i).copied().unwrap_or(false) {
                0.0
            } else {
                w
            }
        };
        // The padding keeps its zero gains.
        for k in 0..self.a.len() {
            for j in 0..self.count[k] as usize {
                let (wa, wb) = (inv(self.a[k][j]), inv(self.b[k][j]));
                let den = wa + wb + self.compliance[k][j] / h2;
                (self.gain_a[k][j], self.gain_b[k][j]) = if den > 0.0 {
                    (wa / den, wb / den)
                } else {
                    (0.0, 0.0)
                };
            }
        }
    }

    /// `passes` passes over the colours, alternately forward and backward.
    fn solve(&mut self, p: &mut [V], passes: usize) {
        for (i, q) in p.iter().enumerate() {
            (self.x[i], self.y[i], self.z[i]) = (q.x, q.y, q.z);
        }
        let nc = self.start.len() - 1;
        for it in 0..passes {
            for i in 0..nc {
                let c = if it % 2 == 1 { nc - 1 - i } else { i };
                for k in self.start[c]..self.start[c + 1] {
                    if self.count[k] == 1 {
                        self.solve_one(k);
                    } else {
                        self.solve_chunk(k);
                    }
                }
            }
        }
        for (i, q) in p.iter_mut().enumerate() {
            *q = V::new(self.x[i], self.y[i], self.z[i]);
        }
    }

    /// Chunk `k`'s links at once (no particle shared).
    #[inline(always)]
    fn solve_chunk(&mut self, k: usize) {
        let (ia, ib) = (&self.a[k], &self.b[k]);
        let gather =
            |v: &[f32], i: &[u32; LANES]| Lanes::new(std::array::from_fn(|j| v[i[j] as usize]));
        let (ax, ay, az) = (
            gather(&self.x, ia),
            gather(&self.y, ia),
            gather(&self.z, ia),
        );
        let (bx, by, bz) = (
            gather(&self.x, ib),
            gather(&self.y, ib),
            gather(&self.z, ib),
        );
        let (dx, dy, dz) = (ax - bx, ay - by, az - bz);
        let len2 = dx * dx + dy * dy + dz * dz;
        // Coincident ends (and the padding, a particle linked to itself) get no correction.
        let degenerate = len2.simd_lt(Lanes::splat(1e-18));
        let len = degenerate.select(Lanes::ONE, len2.sqrt());
        let e = degenerate.select(Lanes::ZERO, Lanes::new(self.rest[k]) / len - Lanes::ONE);
        let (sa, sb) = (
            Lanes::new(self.gain_a[k]) * e,
            Lanes::new(self.gain_b[k]) * e,
        );
        // A degenerate link leaves its ends as they are, as the scalar sweep does (adding
        // a zero could turn a -0 into a +0).
        let keep = |old: Lanes, new: Lanes| degenerate.select(old, new);
        // The a ends first, then the b ends: the padding's b is its a.
        let scatter = |v: &mut [f32], i: &[u32; LANES], val: Lanes| {
            for (j, x) in val.to_array().into_iter().enumerate() {
                v[i[j] as usize] = x;
            }
        };
        scatter(&mut self.x, ia, keep(ax, ax + dx * sa));
        scatter(&mut self.y, ia, keep(ay, ay + dy * sa));
        scatter(&mut self.z, ia, keep(az, az + dz * sa));
        scatter(&mut self.x, ib, keep(bx, bx - dx * sb));
        scatter(&mut self.y, ib, keep(by, by - dy * sb));
        scatter(&mut self.z, ib, keep(bz, bz - dz * sb));
    }

    /// Chunk `k`'s one link, without lanes (the same arithmetic).
    #[inline(always)]
    fn solve_one(&mut self, k: usize) {
        let (a, b) = (self.a[k][0] as usize, self.b[k][0] as usize);
        let (dx, dy, dz) = (
            self.x[a] - self.x[b],
            self.y[a] - self.y[b],
            self.z[a] - self.z[b],
        );
        let len2 = dx * dx + dy * dy + dz * dz;
        if len2 < 1e-18 {
            return;
        }
        let e = self.rest[k][0] / len2.sqrt() - 1.0;
        let (sa, sb) = (self.gain_a[k][0] * e, self.gain_b[k][0] * e);
        (self.x[a], self.y[a], self.z[a]) = (
            self.x[a] + dx * sa,
            self.y[a] + dy * sa,
            self.z[a] + dz * sa,
        );
        (self.x[b], self.y[b], self.z[b]) = (
            self.x[b] - dx * sb,
            self.y[b] - dy * sb,
            self.z[b] - dz * sb,
        );
    }
}
