//! Engine-only timings (criterion): milliseconds per frame on flat skins, per preset.
//! `cargo bench --bench engine`; `make bench` also runs `tradeoff.py` for the error table.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};

#[path = "scenes.rs"]
mod scenes;

fn bench(c: &mut Criterion) {
    let cases: Vec<(&str, usize, Vec<scenes::Ball>, u32)> = vec![
        ("100k_three_balls", 316, scenes::three_balls(12.0), 12),
        ("100k_fast_ball", 316, scenes::fast_ball(8.0), 8),
        ("1m_three_balls", 999, scenes::three_balls(12.0), 4),
    ];
    for (name, cells, balls, frames) in &cases {
        let (topology, points) = scenes::plate(*cells);
        let mut group = c.benchmark_group(format!("{name}_{frames}_frames"));
        group.sample_size(10);
        for preset in ["draft", "balanced"] {
            group.bench_function(preset, |b| {
                b.iter_batched(
                    || scenes::scene(topology.clone(), balls, scenes::preset(preset)),
                    |mut scene| scenes::run(&mut scene, &points, balls, *frames),
                    BatchSize::LargeInput,
                )
            });
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
