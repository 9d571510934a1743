//! The allocation problem as the simulator sees it: homogeneous agents, a depot, tasks with a
//! requirement and a duration, straight-line travel at one speed.
//!
//! Node indices follow the paper: node 0 is the depot, node `k + 1` is task `k`.
use swarm_geo::Enu;
use swarm_mission::Mission;

/// Seconds of mission time.
pub type Seconds = f64;
/// Metres in the mission's local ENU frame.
pub type Metres = f64;

/// Index of a task in [`Problem::tasks`] (and in the mission file's task list).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TaskId(pub usize);

/// Index of an agent (vehicle) in the fleet, 0-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct AgentId(pub usize);

/// Where a free agent goes next.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Choice {
    /// Fly home and land; the agent is done.
    Depot,
    Task(TaskId),
}

impl Choice {
    /// The node index (0 = depot, k + 1 = task k).
    pub fn node(self) -> usize {
        match self {
            Choice::Depot => 0,
            Choice::Task(TaskId(k)) => k + 1,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    pub pos: Enu,
    /// Agents needed at the task before it can start (c_k ≥ 1).
    pub requirement: usize,
    /// How long the coalition works once assembled (w_k ≥ 0).
    pub duration: Seconds,
}

/// Default time-out factor: a run ends as a failure once mission time passes
/// `TIMEOUT_FACTOR × serial_bound` (see [`Problem::serial_bound`]).
pub const TIMEOUT_FACTOR: f64 = 2.0;

/// Events a run may handle per event that a run without abandonments needs (see
/// [`Problem::max_events`]).
pub const EVENTS_FACTOR: usize = 100;

#[derive(Debug, Clone)]
pub struct Problem {
    pub depot: Enu,
    pub tasks: Vec<TaskSpec>,
    pub agents: usize,
    /// Travel speed in m/s (> 0).
    pub speed: f64,
    /// τ: an agent waiting this long at a task that has not started leaves it.
    pub max_wait: Option<Seconds>,
    /// Mission time after which an unfinished run is a failure.
    pub timeout: Seconds,
    /// Events after which an unfinished run is a failure (a time-out): without abandonments a
    /// run handles at most one arrival per task visit (Σ c_k) and per agent going home, and one
    /// finish per task; [`EVENTS_FACTOR`] times that (plus a margin for tiny missions) leaves
    /// room for abandon-and-retry, while a τ far below the travel times (or a crawling speed)
    /// cannot loop for long.
    pub max_events: usize,
    /// Travel times between nodes, `(m + 1)²`, row-major.
    travel: Vec<Seconds>,
    scale: Scale,
}

impl Problem {
    pub fn new(depot: Enu, tasks: Vec<TaskSpec>, agents: usize, speed: f64, max_wait: Option<Seconds>) -> Problem {
        let nodes: Vec<Enu> = std::iter::once(depot).chain(tasks.iter().map(|t| t.pos)).collect();
        let travel = nodes.iter().flat_map(|a| nodes.iter().map(move |b| a.horizontal_distance(*b) / speed)).collect();
        let scale = Scale::of(depot, &tasks, speed);
        let visits = tasks.iter().fold(0usize, |n, t| n.saturating_add(t.requirement));
        let max_events = EVENTS_FACTOR
            .saturating_mul(visits.saturating_add(agents).saturating_add(tasks.len()))
            .saturating_add(10_000);
        let mut problem = Problem { depot, tasks, agents, speed, max_wait, timeout: 0.0, max_events, travel, scale };
        problem.timeout = TIMEOUT_FACTOR * problem.serial_bound();
        problem
    }

    pub fn from_mission(mission: &Mission) -> Problem {
        let tasks = mission
            .tasks
            .iter()
            .map(|t| TaskSpec { pos: t.pos, requirement: t.requirement, duration: t.duration_s })
            .collect();
        Problem::new(mission.depot, tasks, mission.fleet.size, mission.fleet.speed_mps, mission.max_wait_s)
    }

    pub fn with_timeout(mut self, timeout: Seconds) -> Problem {
        self.timeout = timeout;
        self
    }

    /// The mission's length and time scales (see [`Scale`]).
    pub fn scale(&self) -> Scale {
        self.scale
    }

    pub fn nodes(&self) -> usize {
        self.tasks.len() + 1
    }

    pub fn node_pos(&self, node: usize) -> Enu {
        if node == 0 {
            self.depot
        } else {
            self.tasks[node - 1].pos
        }
    }

    /// Travel time between two nodes.
    #[inline]
    pub fn travel(&self, from: usize, to: usize) -> Seconds {
        self.travel[from * self.nodes() + to]
    }

    /// The time the whole fleet would need doing the tasks one after another, each as a
    /// round trip from the depot: every sensible schedule is shorter, so it scales the time-out.
    pub fn serial_bound(&self) -> Seconds {
        1.0 + self.tasks.iter().enumerate().map(|(k, t)| 2.0 * self.travel(0, k + 1) + t.duration).sum::<f64>()
    }

    /// Lower bounds on any schedule's makespan: the farthest round trip plus its work, and the
    /// total agent-time of work shared by the whole fleet.
    pub fn makespan_lower_bound(&self) -> Seconds {
        let trip =
            self.tasks.iter().enumerate().map(|(k, t)| 2.0 * self.travel(0, k + 1) + t.duration).fold(0.0, f64::max);
        let work: f64 = self.tasks.iter().map(|t| t.requirement as f64 * t.duration).sum::<f64>() / self.agents as f64;
        trip.max(work)
    }
}

/// The mission's length and time scales: its extent and the time to cross it. The greedy
/// heuristic and the search express their penalties in crossing times, and the learned policy's
/// observation ([`crate::observe`]) divides lengths and times by them, so a paper instance (unit
/// square, 0.2 m/s) and a 500 m site at 5 m/s look alike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    pub length: Metres,
    pub time: Seconds,
}

impl Scale {
    /// Extent: the larger side of the bounding box of depot and tasks (1 m if they coincide).
    pub fn of(depot: Enu, tasks: &[TaskSpec], speed: f64) -> Scale {
        let points = std::iter::once(depot).chain(tasks.iter().map(|t| t.pos));
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in points {
            x0 = x0.min(p.east());
            x1 = x1.max(p.east());
            y0 = y0.min(p.north());
            y1 = y1.max(p.north());
        }
        let extent = (x1 - x0).max(y1 - y0);
        let length = if extent > 0.0 { extent } else { 1.0 };
        Scale { length, time: length / speed }
    }
}
