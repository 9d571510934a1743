use swarm_exec::alloc::*;
use swarm_exec::policy::{greedy::Greedy, Policy};
fn main() {
    let m = swarm_exec::mission::load(std::path::Path::new("/tmp/g1.json")).unwrap();
    let p = Problem::from_mission(&m);
    let mut sim = Sim::new(&p, Mode::Independent);
    let mut g = Greedy::new();
    while let Some(a) = sim.next_decision() {
        let c = g.decide(&sim, a);
        let inc: Vec<String> = sim.tasks().iter().enumerate().filter(|(k,t)| t.start.is_none() && t.committed_count()>0).map(|(k,t)| format!("{}:{}/{}", k, t.committed_count(), p.tasks[k].requirement)).collect();
        println!("t={:.3} agent {} -> {:?}   incomplete {:?}", sim.now(), a.0, c, inc);
        sim.apply(a, c).unwrap();
    }
    let o = sim.outcome();
    println!("{:?}", o.failure);
    for (i, a) in sim.agents().iter().enumerate() { println!("agent {i}: {:?} {:?}", a.state, a.task); }
}
