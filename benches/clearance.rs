//! The airspace's clearance (`src/exec/airspace.rs`): one vehicle asking for a flight across a
//! field of 10, 40 or 100 others, each on a flight of its own or hovering where it ended, at
//! the default levels (15 m up, 2.5 m apart, under 120 m): the work of one leg in the flight
//! loop, which the loop caps per tick.
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use swarm_exec::exec::airspace::Airspace;
use swarm_exec::exec::safety::Layers;
use swarm_geo::Enu;

/// Vehicle `v`'s point `k` in a 200 m × 200 m field, spread by the golden ratio.
fn point(v: usize, k: usize) -> Enu {
    let i = (v * 7 + k * 13) as f64;
    Enu::ground(200.0 * (i * 0.618_034).fract(), 200.0 * (i * 0.754_878).fract())
}

fn clearance(c: &mut Criterion) {
    let layers = Layers { base: 15.0, spacing: 2.5, ceiling: 120.0 };
    let mut group = c.benchmark_group("clear");
    for n in [10, 40, 100] {
        let mut air = Airspace::new(n + 1, &layers);
        for v in 0..=n {
            air.hover(v, point(v, 0).with_up(layers.take_off(v)), 0.0);
        }
        // Every other vehicle flies at 5 m/s to a point of its own; half of them are still on the way.
        for v in 1..=n {
            let from = air.reservation(v).expect("hovering").rest();
            let to = point(v, 1);
            let departs = if v % 2 == 0 { 0.0 } else { 40.0 };
            air.clear(v, to, departs, from.horizontal_distance(to) / 5.0);
        }
        let (from, to) = (Enu::ground(0.0, 0.0), Enu::ground(200.0, 200.0));
        air.hover(0, from.with_up(layers.base), 20.0);
        group.bench_function(format!("across-{n}"), |b| {
            b.iter_batched(
                || air.clone(),
                |mut air| air.clear(0, to, 20.0, from.horizontal_distance(to) / 5.0),
                BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, clearance);
criterion_main!(benches);
