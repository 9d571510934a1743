use swarm_exec::alloc::*;
use swarm_exec::bench::*;
use swarm_exec::policy::{greedy::{Greedy, Weights}, search::rollout};
fn main() {
    let v: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let w = Weights { travel: v[0], wait: v[1], work: v[2], need: v[3], incomplete_penalty: v[4] };
    let mode = if v.get(5) == Some(&1.0) { Mode::LeaderFollower } else { Mode::Independent };
    let t = paper_table();
    let mut line = String::new();
    let mut tot = 0.0;
    for sc in &t.scenarios {
        let mut ms = vec![]; let mut fail = 0;
        for i in 0..30 {
            let m = t.generator.mission(sc.agents, sc.tasks, instance_seed(7, sc, i));
            let p = Problem::from_mission(&m);
            let mut g = Greedy::new(); g.weights = w;
            let o = rollout(&p, mode, &mut g);
            if o.success() { ms.push(o.makespan) } else { fail += 1 }
        }
        let (mean, _) = mean_std(&ms);
        let best = paper_best(sc).unwrap().1;
        tot += mean / best;
        line += &format!("{} {:.1}({:+.0}%){} ", sc.name, mean, (mean/best-1.0)*100.0, if fail>0 {format!("F{fail}")} else {"".into()});
    }
    println!("{:?} avg {:.3} | {}", v, tot / 8.0, line);
}
