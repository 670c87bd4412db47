//! An env's saved state: everything of one env that changes as it steps (the world's
//! rapier sets, actuators, extra bodies (thread, cloth, cable), the driver's targets and wrist, the task's
//! goals and counters, the random generator and the steps taken in the episode), as
//! versioned bytes (postcard). Restoring it into an env of the same task, hand and config
//! continues bit for bit as the original would; restoring into another raises an error
//! that names what differs. The time limit is the restoring env's own.
//!
//! A state is untrusted input (a pickle, a checkpoint, `reset(options={"state": ...})`):
//! its bytes end with a checksum of all before it (FNV-1a, 64 bits: it catches corruption,
//! it authenticates nothing), nothing may follow the body, and the decoded values are
//! validated before anything of the env changes ([`decode`]: sizes and handles those of
//! the env's own world, every float finite and bounded, poses and speeds within physical
//! bounds, the broad phase's tree well formed).

use deltahands_core::{Error, Result};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use serde_json::Value as Json;

use super::driver::DriverState;
use super::scan::scan;
use super::{Task, TaskConfig};
use crate::world::Snapshot;

/// The format of the bytes; bumped whenever what they hold changes (3: the world's extra
/// bodies as one list, the thread's handles in it; 4: a checksum at the end).
pub const STATE_VERSION: u32 = 4;
/// The largest state accepted, bytes (a cloth's is about 0.3 MB).
pub const MAX_STATE_BYTES: usize = 16 << 20;
/// Bytes of the checksum at the end of a state.
const CHECKSUM_BYTES: usize = 8;
/// Every float of a decoded state is at most this in magnitude.
const FLOAT_LIMIT: f64 = 1.0e9;

/// FNV-1a, 64 bits: a checksum of the bytes (against corruption, not forgery).
pub fn checksum(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Replace the checksum at the end of `bytes` by that of what precedes it (the fuzz tests'
/// crafted states, which must get past the checksum to reach the validation).
pub fn reseal(bytes: &mut [u8]) {
    if bytes.len() >= CHECKSUM_BYTES {
        let n = bytes.len() - CHECKSUM_BYTES;
        let c = checksum(&bytes[..n]).to_le_bytes();
        bytes[n..].copy_from_slice(&c);
    }
}
const MAGIC: [u8; 4] = *b"DHST";

/// What a state was taken from, checked before the rest is read.
#[derive(Serialize, Deserialize)]
struct Header {
    magic: [u8; 4],
    version: u32,
    task: String,
    hand_name: String,
    hand: String,
    /// The config (flat JSON) without its time limit.
    config: String,
}

#[derive(Serialize)]
struct Body<'a, T> {
    world: &'a Snapshot,
    driver: DriverState,
    task: &'a T,
    rng: &'a Pcg64,
    steps: usize,
}

/// The parts of a decoded state.
#[derive(Serialize, Deserialize)]
pub struct Parts<T> {
    pub world: Snapshot,
    pub driver: DriverState,
    pub task: T,
    pub rng: Pcg64,
    pub steps: usize,
}

fn config_key<T: Task>(cfg: &TaskConfig<T::Params>) -> String {
    let mut v = cfg.to_value();
    if let Json::Object(m) = &mut v {
        m.remove("max_episode_steps");
    }
    v.to_string()
}

fn header<T: Task>(cfg: &TaskConfig<T::Params>) -> Header {
    Header {
        magic: MAGIC,
        version: STATE_VERSION,
        task: T::NAME.to_string(),
        hand_name: cfg.hand.spec().name.clone(),
        hand: cfg.hand.spec().to_toml(),
        config: config_key::<T>(cfg),
    }
}

/// Encode the state of one env.
pub fn encode<T: Task>(
    cfg: &TaskConfig<T::Params>,
    world: &Snapshot,
    driver: DriverState,
    task: &T,
    rng: &Pcg64,
    steps: usize,
) -> Vec<u8> {
    let mut out = postcard::to_stdvec(&header::<T>(cfg)).expect("a state header serialises");
    let body = Body {
        world,
        driver,
        task,
        rng,
        steps,
    };
    out.extend(postcard::to_stdvec(&body).expect("an env state serialises"));
    let c = checksum(&out);
    out.extend(c.to_le_bytes());
    out
}

fn bad(message: impl Into<String>) -> Error {
    Error::argument("state", message)
}

/// The dotted paths where two JSON values differ (at most `limit`).
fn differences(a: &Json, b: &Json, path: &str, out: &mut Vec<String>, limit: usize) {
    if out.len() >= limit {
        return;
    }
    match (a, b) {
        (Json::Object(x), Json::Object(y)) => {
            for (k, va) in x {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match y.get(k) {
                    Some(vb) => differences(va, vb, &p, out, limit),
                    None => out.push(p),
                }
            }
        }
        _ if a != b => out.push(path.to_string()),
        _ => {}
    }
}

/// Decode a state for an env of `cfg`, refusing one of another task, hand, config or
/// format version with an error naming what differs.
pub fn decode<T: Task>(cfg: &TaskConfig<T::Params>, bytes: &[u8]) -> Result<Parts<T>> {
    if bytes.len() > MAX_STATE_BYTES {
        return Err(bad(format!(
            "{} bytes, more than the largest accepted ({MAX_STATE_BYTES})",
            bytes.len()
        )));
    }
    let (h, rest): (Header, &[u8]) =
        postcard::take_from_bytes(bytes).map_err(|_| bad("not a DeltaHands env state"))?;
    if h.magic != MAGIC {
        return Err(bad("not a DeltaHands env state"));
    }
    if h.version != STATE_VERSION {
        return Err(bad(format!(
            "format version {} differs from this build's {STATE_VERSION}",
            h.version
        )));
    }
    if h.task != T::NAME {
        return Err(bad(format!(
            "saved from task `{}`, this env runs task `{}`",
            h.task,
            T::NAME
        )));
    }
    let mine = header::<T>(cfg);
    if h.hand != mine.hand {
        return Err(bad(format!(
            "saved with hand `{}`, this env has hand `{}`{}",
            h.hand_name,
            mine.hand_name,
            if h.hand_name == mine.hand_name {
                " (same name, different spec)"
            } else {
                ""
            }
        )));
    }
    if h.config != mine.config {
        let a: Json = serde_json::from_str(&h.config).unwrap_or(Json::Null);
        let b: Json = serde_json::from_str(&mine.config).unwrap_or(Json::Null);
        let mut d = Vec::new();
        differences(&a, &b, "", &mut d, 8);
        return Err(bad(format!(
            "saved with another task config; fields that differ: {}",
            d.join(", ")
        )));
    }
    if rest.len() < CHECKSUM_BYTES {
        return Err(bad("corrupt env state (too short)"));
    }
    let n = bytes.len() - CHECKSUM_BYTES;
    let stored = u64::from_le_bytes(bytes[n..].try_into().expect("8 bytes"));
    if checksum(&bytes[..n]) != stored {
        return Err(bad(
            "corrupt env state (checksum mismatch: the bytes were changed or cut)",
        ));
    }
    let body = &rest[..rest.len() - CHECKSUM_BYTES];
    let (parts, junk): (Parts<T>, &[u8]) =
        postcard::take_from_bytes(body).map_err(|e| bad(format!("corrupt env state ({e})")))?;
    if !junk.is_empty() {
        return Err(bad(format!(
            "corrupt env state ({} bytes after its end)",
            junk.len()
        )));
    }
    let s = scan(&parts, FLOAT_LIMIT);
    if let Some(v) = s.bad {
        return Err(bad(format!(
            "invalid env state: holds the number {v} (every number must be finite and at most {FLOAT_LIMIT:e} in magnitude)"
        )));
    }
    Ok(parts)
}
