//! The learned policy's greedy decoding on tract: one whole plan of paper-distribution missions,
//! in sessions of both kinds (`Shapes::Fixed`, what `plan` and the executor decode with, and
//! `Shapes::Varying`, the sampler's one plan for every size), so the two compare in one run.
//! Per decision: divide by the plan's decisions (printed once per mission).
use criterion::{criterion_group, criterion_main, Criterion};
use swarm_learned::onnx::{Backend, Runtime, Shapes, Source};
use swarm_rules::distribution::Generator;
use swarm_rules::{Mode, Problem, Sim};

fn greedy_decoding(c: &mut Criterion) {
    let runtime = Runtime::new(&Backend::Tract).expect("tract");
    let model = runtime.load(&Source::BuiltIn).expect("the built-in model");
    for (agents, tasks) in [(20, 50), (40, 200)] {
        let problem = Problem::from_mission(&Generator::PAPER.mission(agents, tasks, 1));
        let mut group = c.benchmark_group(format!("learned-n{agents}-m{tasks}"));
        if agents >= 40 {
            group.sample_size(10);
        }
        for (name, mode) in [("ia", Mode::Independent), ("lf", Mode::LeaderFollower)] {
            let start = Sim::new(&problem, mode);
            for shapes in [Shapes::Fixed, Shapes::Varying] {
                let mut sessions = model.sessions(1, shapes).expect("a session");
                let out = sessions[0].decode(&start).expect("a plan");
                if shapes == Shapes::Fixed {
                    println!("n{agents}-m{tasks} {name}: {} decisions, makespan {:.4}", out.decisions, out.makespan);
                }
                group.bench_function(format!("{name}-{shapes:?}").to_lowercase(), |b| {
                    b.iter(|| sessions[0].decode(&start).expect("a plan").makespan)
                });
            }
        }
        group.finish();
    }
}

criterion_group!(benches, greedy_decoding);
criterion_main!(benches);
