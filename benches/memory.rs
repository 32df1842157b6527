//! Engine memory per vertex: `cargo bench --bench memory`. Counts every heap byte the engine
//! allocates (a counting global allocator) while a skin is built and stepped, and prints the
//! peak, per vertex, with and without the caller's own input points.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

#[path = "scenes.rs"]
mod scenes;

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(live, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        unsafe { System.dealloc(p, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn main() {
    // `cargo bench` passes `--bench`; nothing to parse.
    println!(
        "{:<22} {:>10} {:>14} {:>16} {:>17}",
        "scene", "vertices", "engine B/vert", "of it topology", "with input B/vert"
    );
    for (name, cells, frames) in [("100k, 3 balls", 316, 12u32), ("1M, 3 balls", 999, 4)] {
        // The same motion as `tradeoff.py`: keys to frame 12, the 1M run stops at frame 4.
        let balls = scenes::three_balls(12.0);
        let (topology, points) = scenes::plate(cells);
        let n = points.len();
        let input_bytes = n * std::mem::size_of_val(&points[0]);
        let before = LIVE.load(Ordering::Relaxed);
        PEAK.store(before, Ordering::Relaxed);
        let mut scene = scenes::scene(topology, &balls, scenes::preset("balanced"));
        scenes::run(&mut scene, &points, &balls, frames);
        // The topology was built before the count started: add what it holds.
        let topology_bytes = scene.meshes()[0].topology().heap_bytes();
        let engine = PEAK.load(Ordering::Relaxed) - before + topology_bytes;
        println!(
            "{name:<22} {n:>10} {:>14.1} {:>16.1} {:>17.1}",
            engine as f64 / n as f64,
            topology_bytes as f64 / n as f64,
            (engine + input_bytes) as f64 / n as f64
        );
        drop(scene);
    }
}
