//! The agent step and the plant step allocate nothing on the heap once running.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use dstc_core::control::Broadcast;
use dstc_core::model::Controls;
use dstc_core::scenario::Scenario;
use dstc_core::sim::{AgentSlot, Plant};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Only the test's own thread counts: the harness's main thread allocates now and then
    /// while a test runs (seen once under load, in CI), and those are not the steps'.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn agent_and_plant_steps_do_not_allocate() {
    let r = Scenario::default().resolve().unwrap();
    let s = &r.scenario;
    let mut plant = Plant::new(&r);
    let mut agents: Vec<AgentSlot> = (1..=3).map(|id| AgentSlot::new(&r, id)).collect();
    let mut controls = [Controls::default(); 3];
    let mut out = [Broadcast::default(); 3];
    let mut during = 0;
    COUNTING.with(|c| c.set(true));
    for k in 0..2000u64 {
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let t = k as f64 * s.dt;
        let cmd = s.commands.at(t);
        for (i, a) in agents.iter_mut().enumerate() {
            a.inbox.release(k, &mut a.neighbours);
            out[i] = a
                .controller
                .sense(k, t, &plant.states()[i], &cmd, &a.neighbours)
                .unwrap();
            let (u, _) = a.controller.act(&a.neighbours);
            controls[i] = u;
        }
        for b in out.iter().filter(|b| !b.is_empty()) {
            for j in r.graph.neighbours[b.uav as usize - 1].iter().map(|n| n.0) {
                agents[j as usize - 1].inbox.push(*b);
            }
        }
        plant.step(k, &controls);
        if k >= 10 {
            during += ALLOCATIONS.load(Ordering::Relaxed) - before;
        }
    }
    COUNTING.with(|c| c.set(false));
    assert_eq!(during, 0, "heap allocations in 1990 steps");
}
