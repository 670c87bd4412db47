//! The step path of an env allocates nothing of its own: a counting allocator records a
//! backtrace of every allocation made during a few batch steps of every task, and none of
//! those made under an env's step (`TaskEnv`) may come from anywhere but rapier and parry;
//! nor may any made while a cable or a cloth held by a tip steps.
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
/// The tests take turns: recording is global (the batch steps on its pool's threads), and
/// a backtrace being printed on one thread while another records would record itself.
static SERIAL: Mutex<()> = Mutex::new(());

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
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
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

/// Our allocations while `step` runs: the backtraces whose innermost project frame is ours.
fn our_allocations(mut step: impl FnMut()) -> Vec<String> {
    TRACES.lock().unwrap().clear();
    RECORD.store(true, Ordering::Relaxed);
    step();
    RECORD.store(false, Ordering::Relaxed);
    let traces = std::mem::take(&mut *TRACES.lock().unwrap());
    traces
        .into_iter()
        .map(|bt| bt.to_string())
        .filter(|t| matches!(owner(t), Owner::Ours))
        .collect()
}

/// The env steps above start with nothing pinched; the deformable bodies' step while a tip
/// holds them (attachments, tethers, the taut-pinch rule) allocates nothing either: a tip
/// pressing a cable and a cloth onto the table, then dragging them.
#[test]
fn a_held_cable_or_cloth_steps_without_allocating() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    use deltahands_sim::cable::{Cable, CableSpec};
    use deltahands_sim::cloth::{Cloth, ClothSpec, TipMotion};
    use nalgebra::Vector3;
    const R: f64 = 0.006;
    let press = |at: Vector3<f64>, to: Vector3<f64>| TipMotion {
        start: at,
        end: to,
        radius: R,
        table_force: 2.0,
        tip_force: None,
    };
    let spec = CableSpec::default();
    let mut cable = Cable::straight(spec, Vector3::new(0.0, 0.0, spec.radius), 0.0);
    let mut cloth = Cloth::new(ClothSpec::default(), Vector3::zeros(), 0.0);
    let on_cable = cable.positions()[20].cast::<f64>() + Vector3::new(0.0, 0.0, R);
    let on_cloth = cloth.positions()[0].cast::<f64>() + Vector3::new(0.0, 0.0, R);
    let drag = Vector3::new(0.0, 0.001, 0.0);
    for k in 0..30 {
        let (a, b) = (on_cable + drag * k as f64, on_cable + drag * (k + 1) as f64);
        let (c, d) = (on_cloth + drag * k as f64, on_cloth + drag * (k + 1) as f64);
        let mut step = || {
            cable.step(0.01, 9.81, &[press(a, b)]);
            cloth.step(0.01, 9.81, &[press(c, d)]);
        };
        // The first steps grow the bodies' scratch buffers and catch the pinches.
        if k < 5 {
            step();
            continue;
        }
        let ours = our_allocations(step);
        assert!(
            !cable.attachments().is_empty() && !cloth.attachments().is_empty(),
            "nothing held"
        );
        assert!(
            ours.is_empty(),
            "step {k}: {} allocations of ours, the first from\n{}",
            ours.len(),
            ours[0]
        );
    }
}
