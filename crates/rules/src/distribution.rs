//! The paper's instance distribution: random missions of the allocation problem, drawn
//! reproducibly from a seed. Benchmarks, training (`models/train/simenv`), `generate` and the
//! tests draw their instances here, so the same seed is the same mission everywhere.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarm_geo::Enu;
use swarm_mission::{Fleet, Mission, Task};

/// A distribution of missions: depot and tasks uniform in a square, requirements and durations
/// uniform in their ranges, one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct Generator {
    /// Lower and upper bound of both coordinates, metres.
    pub square: [f64; 2],
    /// c_k, inclusive range (capped at the fleet size).
    pub requirement: [usize; 2],
    /// w_k in seconds, half-open range.
    pub duration: [f64; 2],
    /// Fleet speed, m/s.
    pub speed: f64,
}

impl Generator {
    /// The paper's (Section V, Table II): the unit square, c_k in 1..=5, w_k in [0, 5), speed 0.2.
    pub const PAPER: Generator =
        Generator { square: [0.0, 1.0], requirement: [1, 5], duration: [0.0, 5.0], speed: 0.2 };

    /// A mission drawn from the distribution: depot and tasks uniform in the square, requirement
    /// uniform in its range (capped at the fleet size), duration uniform in its range.
    pub fn mission(&self, agents: usize, tasks: usize, seed: u64) -> Mission {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let [lo, hi] = self.square;
        let point = |rng: &mut ChaCha8Rng| Enu::ground(rng.gen_range(lo..hi), rng.gen_range(lo..hi));
        let name = format!("paper-n{agents}-m{tasks}-seed{seed}");
        let depot = point(&mut rng);
        let tasks = (0..tasks)
            .map(|k| Task {
                id: format!("t{}", k + 1),
                pos: point(&mut rng),
                requirement: rng.gen_range(self.requirement[0]..=self.requirement[1]).min(agents),
                duration_s: rng.gen_range(self.duration[0]..self.duration[1]),
            })
            .collect();
        Mission {
            name: Some(name),
            origin: None,
            fleet: Fleet { size: agents, speed_mps: self.speed, altitude_m: None },
            depot,
            max_wait_s: None,
            tasks,
        }
    }
}

/// Seed of instance `i` of the scenario with `agents` agents and `tasks` tasks: instances differ
/// across scenarios and seeds.
pub fn instance_seed(seed: u64, agents: usize, tasks: usize, i: usize) -> u64 {
    let tag = (agents as u64) << 32 | tasks as u64;
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ tag.wrapping_mul(0xBF58_476D_1CE4_E5B9) ^ i as u64
}
