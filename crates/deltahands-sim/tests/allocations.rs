//! The step path of an env allocates nothing of its own: a counting allocator records a
//! backtrace of every allocation made during a few batch steps of every task, and none of
//! those made under an env's step (`TaskEnv`) may come from anywhere but rapier and parry.
//! What rapier allocates itself (its island events for the finger joints whose motors
//! change every physics step, its solver's stage cursors, contact manifolds as contacts
//! appear, the modified-body list when a kinematic body moves) is counted and printed,
//! not failed. So are the batch's own per-step buffers, the output columns handed to
//! Python (which are never written again). Steps in which an episode ends are left out: a
//! reset restores a snapshot and allocates, by design.

use std::alloc::{GlobalAlloc, Layout, System};
use std::backtrace::Backtrace;
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use deltahands_core::preset_hand;
use deltahands_sim::tasks::registry::TASKS;
use rand::{Rng, SeedableRng};
use serde_json::json;

struct Recording;
static RECORD: AtomicBool = AtomicBool::new(false);
static TRACES: Mutex<Vec<Backtrace>> = Mutex::new(Vec::new());
thread_local!(static INSIDE: Cell<bool> = const { Cell::new(false) });

fn record() {
    if RECORD.load(Ordering::Relaxed) {
        INSIDE.with(|inside| {
            // The backtrace and the list allocate too: not recorded.
            if !inside.get() {
                inside.set(true);
                let bt = Backtrace::force_capture();
                TRACES.lock().unwrap().push(bt);
                inside.set(false);
            }
        });
    }
}

unsafe impl GlobalAlloc for Recording {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        record();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        record();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Recording = Recording;

#[derive(Default, Debug)]
struct Counts {
    /// Under an env's step, outside rapier and parry: must stay 0.
    ours: Vec<String>,
    engine: usize,
    batch: usize,
    steps: usize,
}

/// Policy-like steps (small random deltas) of `n` envs of `task` on one thread, the
/// allocations of those in which no episode ended sorted by where they came from.
fn allocations(task: &str, n: usize, steps: usize) -> Counts {
    let t = TASKS.iter().find(|t| t.name == task).unwrap();
    let mut b = (t.build)(
        preset_hand("paper-9").unwrap(),
        n,
        1,
        &json!({"action_mode": "delta"}),
        &json!({"max_episode_steps": 100_000}),
    )
    .unwrap();
    b.reset(Some(3));
    let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
    let d = b.act_dim();
    let mut c = Counts::default();
    for i in 0..steps + 3 {
        let act: Vec<f32> = (0..n * d).map(|_| rng.random_range(-0.4..0.4)).collect();
        TRACES.lock().unwrap().clear();
        RECORD.store(i >= 3, Ordering::Relaxed);
        let s = b.step(&act);
        RECORD.store(false, Ordering::Relaxed);
        let ended = s.terminated.iter().chain(&s.truncated).any(|&x| x);
        drop(s);
        let traces = std::mem::take(&mut *TRACES.lock().unwrap());
        if i < 3 || ended {
            continue;
        }
        c.steps += 1;
        for bt in traces {
            let text = bt.to_string();
            match owner(&text) {
                Owner::Engine => c.engine += 1,
                Owner::Ours if text.contains("TaskEnv") => c.ours.push(text),
                _ => c.batch += 1,
            }
        }
    }
    c
}

enum Owner {
    Engine,
    Ours,
    Other,
}

/// Whose code asked for an allocation: the innermost frame of rapier, parry or this
/// project below the allocator's own.
fn owner(backtrace: &str) -> Owner {
    let frames = backtrace.lines().filter_map(|l| {
        let (n, name) = l.trim_start().split_once(": ")?;
        n.parse::<usize>().ok()?;
        Some(name.trim_start_matches('<'))
    });
    for name in frames.skip_while(|f| !f.contains("__rust_alloc") && !f.contains("__rust_realloc"))
    {
        if name.starts_with("rapier3d::") || name.starts_with("parry3d::") {
            return Owner::Engine;
        }
        if name.starts_with("deltahands_") {
            return Owner::Ours;
        }
    }
    Owner::Other
}

#[test]
fn an_env_step_allocates_only_inside_rapier() {
    for t in TASKS {
        let (n, steps) = (4, 6);
        let c = allocations(t.name, n, steps);
        assert!(c.steps > 0, "{}: every step ended an episode", t.name);
        eprintln!(
            "{}: per env step, {:.1} allocations inside rapier and parry; {:.1} per batch step for its outputs; {} of our own",
            t.name,
            c.engine as f64 / (c.steps * n) as f64,
            c.batch as f64 / c.steps as f64,
            c.ours.len()
        );
        assert!(
            c.ours.is_empty(),
            "{}: {} allocations in the env step path, the first from\n{}",
            t.name,
            c.ours.len(),
            c.ours[0]
        );
    }
}
