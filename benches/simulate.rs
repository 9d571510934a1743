//! Simulator + greedy speed: one full greedy plan of paper-distribution missions.
use criterion::{criterion_group, criterion_main, Criterion};
use swarm_rules::distribution::Generator;
use swarm_rules::greedy::Greedy;
use swarm_rules::search::rollout;
use swarm_rules::{Mode, Problem, Sim};

fn greedy_plans(c: &mut Criterion) {
    for (agents, tasks) in [(20, 50), (40, 200), (300, 1000)] {
        let problem = Problem::from_mission(&Generator::PAPER.mission(agents, tasks, 1));
        let mut group = c.benchmark_group(format!("greedy-n{agents}-m{tasks}"));
        if agents >= 300 {
            group.sample_size(10);
        }
        for (name, mode) in [("ia", Mode::Independent), ("lf", Mode::LeaderFollower)] {
            group.bench_function(name, |b| {
                b.iter(|| {
                    let out = rollout(&Sim::new(&problem, mode), &mut Greedy::new());
                    assert!(out.success());
                    out.makespan
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, greedy_plans);
criterion_main!(benches);
