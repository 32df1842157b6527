//! The engine alone on one of the bench's flat skins, frame by frame: substeps, candidates,
//! contacts, iterations and displaced vertices per frame, a hash of every displacement's bits
//! (to check that a change gives the same output), and the median milliseconds per frame.
//!
//! ```text
//! cargo run --release --example engine_frames -- [three|fast|1m] [draft|balanced|reference] [runs] [frames]
//! ```
//!
//! `three`: the 100k skin with two pressing balls and a sliding one (`benches/scenes.rs`, as
//! `tradeoff.py`'s); `fast`: a ball crossing the 100k skin; `1m`: the three balls on a 1M skin,
//! four frames. `frames` 0 builds the scene and steps nothing (to subtract the set-up from an
//! instruction count: `RAYON_NUM_THREADS=1 valgrind --tool=callgrind`).

#[path = "../benches/scenes.rs"]
mod scenes;

use std::time::Instant;

use _engine::math::{Affine, Point};
use _engine::SolverSettings;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene_name = args.get(1).map_or("three", String::as_str);
    let preset = args.get(2).map_or("balanced", String::as_str);
    let runs: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(5).max(1);
    let (cells, balls, frames) = match scene_name {
        "three" => (316, scenes::three_balls(12.0), 12),
        "fast" => (316, scenes::fast_ball(8.0), 8),
        "1m" => (999, scenes::three_balls(12.0), 4),
        other => {
            eprintln!("unknown scene {other:?}: use three, fast or 1m");
            std::process::exit(2);
        }
    };
    if SolverSettings::preset(preset).is_none() {
        eprintln!("unknown preset {preset:?}: use draft, balanced or reference");
        std::process::exit(2);
    }
    let frames: u32 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(frames);
    let (topology, points) = scenes::plate(cells);
    let none: Vec<Option<Vec<Point>>> = vec![None; balls.len()];
    let mut per_frame_ms = Vec::with_capacity(runs);
    for run in 0..runs {
        let mut scene = scenes::scene(topology.clone(), &balls, scenes::preset(preset));
        let mut seconds = 0.0;
        // FNV-1a over every displaced vertex and its displacement's bits.
        let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
        for frame in 1..=frames {
            let poses: Vec<Affine> = balls.iter().map(|b| b.at(frame as f64)).collect();
            let started = Instant::now();
            let steps = scene.step(1.0 / 24.0, std::slice::from_ref(&points), &poses, &none).expect("step");
            let elapsed = started.elapsed().as_secs_f64();
            seconds += elapsed;
            let step = &steps[0];
            for (v, d) in step.displaced_vertices.iter().zip(&step.displacement_world) {
                for word in [u64::from(*v), d.x.to_bits().into(), d.y.to_bits().into(), d.z.to_bits().into()]
                {
                    hash = (hash ^ word).wrapping_mul(0x0100_0000_01b3);
                }
            }
            if run == 0 {
                println!(
                    "frame {frame:>2}: {:>8.2} ms  substeps {:>3}  candidates {:>6}  contacts {:>5}  iterations {:>5}  displaced {:>7}",
                    elapsed * 1e3,
                    step.substeps,
                    step.candidate_count,
                    step.contact_vertex_count,
                    step.iterations,
                    step.displaced_vertices.len()
                );
            }
        }
        if run == 0 {
            println!("output hash {hash:016x}");
        }
        per_frame_ms.push(seconds * 1e3 / frames.max(1) as f64);
    }
    let mut sorted = per_frame_ms.clone();
    sorted.sort_by(f64::total_cmp);
    let runs_ms: Vec<String> = per_frame_ms.iter().map(|ms| format!("{ms:.3}")).collect();
    println!("median {:.3} ms/frame over {runs} runs ({})", sorted[sorted.len() / 2], runs_ms.join(", "));
}
