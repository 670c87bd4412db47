//! Software synergies in fingertip space (paper section V-B): a small latent vector in
//! `[-1, 1]^k` mapped to N platform targets in the hand frame; the actuators then
//! follow from hand IK, `A = P * IK(S(z))`.
//!
//! Each latent dimension maps affinely from `[-1, 1]` to a physical range. The ranges
//! are derived from the hand's own workspace when the synergy is built, so the same
//! synergy name means the same motion on any hand design.

use nalgebra::{DMatrix, DVector, Vector3};

use crate::error::{Error, Result};
use crate::hand::Hand;

pub const SYNERGIES: [&str; 3] = ["square", "circle", "circle_xy"];

/// One latent dimension: `[-1, 1]` maps to `[low, high]` in `unit`.
#[derive(Debug, Clone, PartialEq)]
pub struct LatentDim {
    pub name: &'static str,
    pub low: f64,
    pub high: f64,
    pub unit: &'static str,
}

impl LatentDim {
    #[inline]
    fn map(&self, z: f64) -> f64 {
        self.low + 0.5 * (z + 1.0) * (self.high - self.low)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum SynergyKind {
    /// Paper's folding / cable synergy: fingertips at the corners of a regular polygon
    /// (a square for four fingers) set by the layout angles, all at one height.
    /// Latent: centre x, centre y, spread (distance of each tip from the centre),
    /// height.
    Square,
    /// Paper's opening synergy: fingertips on a circle in polar coordinates, each at
    /// its layout angle plus a common twist. Latent: radius, twist, height, and with
    /// `offset` the centre's x and y.
    Circle { offset: bool },
    /// A general linear synergy `targets = b + S z` (S is 3N x k, finger by finger,
    /// metres per latent unit), the paper's `S X`.
    Linear { s: DMatrix<f64>, b: DVector<f64> },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Synergy {
    pub name: String,
    pub kind: SynergyKind,
    pub dims: Vec<LatentDim>,
    angles: Vec<f64>,
}

/// Radial interval (distance from the palm centre along each finger's layout
/// direction) that every finger reaches at height `h`, m.
fn radial_interval(hand: &Hand, h: f64) -> (f64, f64) {
    let n = hand.num_fingers();
    let mut lo = f64::NEG_INFINITY;
    let mut hi = f64::INFINITY;
    for k in 0..n {
        let phi = hand.spec().fingers[k].angle;
        let d = Vector3::new(phi.cos(), phi.sin(), 0.0);
        let mut klo = f64::INFINITY;
        let mut khi = f64::NEG_INFINITY;
        for i in 0..=400 {
            let rho = -0.1 + 0.2 * i as f64 / 400.0;
            let p = d * rho + Vector3::new(0.0, 0.0, h);
            let sol = hand.geometry(k).ik(&hand.frames()[k].to_finger(&p));
            if sol.reachable {
                klo = klo.min(rho);
                khi = khi.max(rho);
            }
        }
        lo = lo.max(klo);
        hi = hi.min(khi);
    }
    (lo, hi)
}

/// Height range reachable with every finger at its base centre's radius.
fn height_range(hand: &Hand) -> (f64, f64) {
    let mut lo = f64::NEG_INFINITY;
    let mut hi = f64::INFINITY;
    for k in 0..hand.num_fingers() {
        let g = hand.geometry(k);
        let z0 = (g.link_length.powi(2) - g.offset().powi(2)).sqrt();
        lo = lo.max(z0);
        hi = hi.min(z0 + g.stroke);
    }
    (lo, hi)
}

fn all_reachable(hand: &Hand, targets: &[Vector3<f64>]) -> bool {
    hand.finger_ik(targets).1.iter().all(|&r| r)
}

/// The latents `centre_x` and `centre_y`, each within `centre` of the palm's axis, m.
fn centre_dims(centre: f64) -> [LatentDim; 2] {
    ["centre_x", "centre_y"].map(|name| LatentDim {
        name,
        low: -centre,
        high: centre,
        unit: "m",
    })
}

/// Largest twist (rad, in steps of 1.5 / 200 up to 1.5) at which every finger, at its
/// `angles` turned both ways, still reaches radius `rmid` at height `zmid`.
fn max_twist(hand: &Hand, angles: &[f64], rmid: f64, zmid: f64) -> f64 {
    let mut twist = 0.0;
    for i in 1..=200 {
        let t = 1.5 * i as f64 / 200.0;
        let tg: Vec<Vector3<f64>> = angles
            .iter()
            .map(|a| Vector3::new(rmid * (a + t).cos(), rmid * (a + t).sin(), zmid))
            .collect();
        let tg2: Vec<Vector3<f64>> = angles
            .iter()
            .map(|a| Vector3::new(rmid * (a - t).cos(), rmid * (a - t).sin(), zmid))
            .collect();
        if all_reachable(hand, &tg) && all_reachable(hand, &tg2) {
            twist = t;
        } else {
            break;
        }
    }
    twist
}

impl Synergy {
    pub fn names() -> &'static [&'static str] {
        &SYNERGIES
    }

    /// A named synergy with ranges fitted to `hand`.
    pub fn by_name(name: &str, hand: &Hand) -> Result<Synergy> {
        let angles: Vec<f64> = hand.spec().fingers.iter().map(|f| f.angle).collect();
        let (zlo, zhi) = height_range(hand);
        // Keep 1 mm inside the stroke ends so that the mid-range is comfortably reachable.
        let (zlo, zhi) = (zlo + 0.001, zhi - 0.001);
        let zmid = 0.5 * (zlo + zhi);
        let (rlo, rhi) = radial_interval(hand, zmid);
        if rlo.is_infinite() || rhi.is_infinite() || rlo > rhi {
            return Err(Error::argument(
                "hand",
                format!("`{name}` needs a radius every finger reaches at one height; this hand has none"),
            ));
        }
        let (rlo, rhi) = (rlo.max(0.0) + 0.001, rhi - 0.001);
        let rmid = 0.5 * (rlo + rhi);
        let centre = 0.25 * (rhi - rlo);
        let mut syn = Synergy {
            name: name.to_string(),
            kind: SynergyKind::Square,
            dims: Vec::new(),
            angles,
        };
        let height = LatentDim {
            name: "height",
            low: zlo,
            high: zhi,
            unit: "m",
        };
        match name {
            "square" => {
                let [cx, cy] = centre_dims(centre);
                syn.dims = vec![
                    cx,
                    cy,
                    LatentDim {
                        name: "spread",
                        low: rlo,
                        high: rhi,
                        unit: "m",
                    },
                    height,
                ];
            }
            "circle" | "circle_xy" => {
                let offset = name == "circle_xy";
                let twist = max_twist(hand, &syn.angles, rmid, zmid);
                syn.kind = SynergyKind::Circle { offset };
                syn.dims = vec![
                    LatentDim {
                        name: "radius",
                        low: rlo,
                        high: rhi,
                        unit: "m",
                    },
                    LatentDim {
                        name: "twist",
                        low: -twist,
                        high: twist,
                        unit: "rad",
                    },
                    height,
                ];
                if offset {
                    syn.dims.extend(centre_dims(centre));
                }
            }
            _ => {
                return Err(Error::UnknownName {
                    kind: "synergy",
                    name: name.to_string(),
                    allowed: SYNERGIES.iter().map(|s| s.to_string()).collect(),
                })
            }
        }
        Ok(syn)
    }

    /// A linear synergy `targets = b + S z` on `hand` (S: 3N x k, b: 3N, metres).
    pub fn linear(hand: &Hand, s: DMatrix<f64>, b: DVector<f64>) -> Result<Synergy> {
        let n3 = 3 * hand.num_fingers();
        if s.nrows() != n3 || s.ncols() == 0 {
            return Err(Error::argument(
                "S",
                format!(
                    "expected shape ({n3}, k) with k >= 1, got ({}, {})",
                    s.nrows(),
                    s.ncols()
                ),
            ));
        }
        if b.len() != n3 {
            return Err(Error::argument(
                "offset",
                format!("expected {n3} values, got {}", b.len()),
            ));
        }
        if !s.iter().chain(b.iter()).all(|v| v.is_finite()) {
            return Err(Error::argument("S", "S and offset must be finite"));
        }
        let dims = (0..s.ncols())
            .map(|_| LatentDim {
                name: "z",
                low: -1.0,
                high: 1.0,
                unit: "1",
            })
            .collect();
        Ok(Synergy {
            name: "linear".into(),
            kind: SynergyKind::Linear { s, b },
            dims,
            angles: hand.spec().fingers.iter().map(|f| f.angle).collect(),
        })
    }

    pub fn latent_dim(&self) -> usize {
        self.dims.len()
    }

    /// Platform targets in the hand frame for latent `z` (each in `[-1, 1]`).
    pub fn targets(&self, z: &[f64]) -> Result<Vec<Vector3<f64>>> {
        if z.len() != self.latent_dim() {
            return Err(Error::argument(
                "latent",
                format!(
                    "`{}` takes {} values, got {}",
                    self.name,
                    self.latent_dim(),
                    z.len()
                ),
            ));
        }
        if let Some((i, v)) = z
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite() || v.abs() > 1.0)
        {
            return Err(Error::argument(
                "latent",
                format!("value {i} = {v} is outside [-1, 1]"),
            ));
        }
        Ok(self.targets_unchecked(z))
    }

    /// As [`Synergy::targets`] without checks; `z` must have `latent_dim` finite values.
    pub fn targets_unchecked(&self, z: &[f64]) -> Vec<Vector3<f64>> {
        let v: Vec<f64> = z.iter().zip(&self.dims).map(|(z, d)| d.map(*z)).collect();
        match &self.kind {
            SynergyKind::Square => self
                .angles
                .iter()
                .map(|a| Vector3::new(v[0] + v[2] * a.cos(), v[1] + v[2] * a.sin(), v[3]))
                .collect(),
            SynergyKind::Circle { offset } => {
                let (cx, cy) = if *offset { (v[3], v[4]) } else { (0.0, 0.0) };
                self.angles
                    .iter()
                    .map(|a| {
                        let t = a + v[1];
                        Vector3::new(cx + v[0] * t.cos(), cy + v[0] * t.sin(), v[2])
                    })
                    .collect()
            }
            SynergyKind::Linear { s, b } => {
                let x = b + s * DVector::from_column_slice(z);
                (0..self.angles.len())
                    .map(|k| Vector3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]))
                    .collect()
            }
        }
    }
}
