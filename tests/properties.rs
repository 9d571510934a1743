//! Invariants of every schedule, for random missions and every planner.
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Duration;
use swarm_geo::Enu;
use swarm_learned::{plan, PlanOptions, Planner};
use swarm_rules::distribution::Generator;
use swarm_rules::observe::Observation;
use swarm_rules::routes::Routes;
use swarm_rules::Policy;
use swarm_rules::{AgentId, Choice, Failure, Mode, Outcome, Problem, Sim, SimEvent, TaskId, TaskSpec};

fn mission() -> impl Strategy<Value = Problem> {
    (1usize..8, 0usize..12, prop::option::of(1.0f64..20.0)).prop_flat_map(|(agents, tasks, max_wait)| {
        let task = (0.0f64..100.0, 0.0f64..100.0, 1usize..=agents, 0.0f64..30.0)
            .prop_map(|(x, y, requirement, duration)| TaskSpec { pos: Enu::ground(x, y), requirement, duration });
        (prop::collection::vec(task, tasks), 0.0f64..100.0, 0.0f64..100.0, 0.5f64..10.0)
            .prop_map(move |(tasks, x, y, speed)| Problem::new(Enu::ground(x, y), tasks, agents, speed, max_wait))
    })
}

/// Checks a successful outcome against the problem.
fn check(problem: &Problem, out: &Outcome) -> Result<(), TestCaseError> {
    prop_assert!(out.success(), "failed: {:?}", out.failure);
    for (k, (t, spec)) in out.tasks.iter().zip(&problem.tasks).enumerate() {
        let (start, finish) = (t.start.unwrap(), t.finish.unwrap());
        prop_assert_eq!(t.members.len(), spec.requirement, "task {} coalition size", k);
        prop_assert!((finish - start - spec.duration).abs() < 1e-9);
        for m in &t.members {
            prop_assert_eq!(out.routes[m.0].iter().filter(|r| r.0 == k).count(), 1, "member {} route", m.0);
        }
    }
    for (a, route) in out.routes.iter().enumerate() {
        // Routes agree with memberships, and an agent is in one place at a time: its tasks
        // follow each other with at least the travel time between them.
        let mut free = 0.0;
        let mut node = 0;
        for k in route {
            let t = &out.tasks[k.0];
            prop_assert!(t.members.contains(&AgentId(a)), "agent {} not a member of task {}", a, k.0);
            let arrive = free + problem.travel(node, k.0 + 1);
            prop_assert!(t.start.unwrap() >= arrive - 1e-9, "agent {} at task {} before it could arrive", a, k.0);
            free = t.finish.unwrap();
            node = k.0 + 1;
        }
        prop_assert!(out.makespan >= free + problem.travel(node, 0) - 1e-9);
    }
    prop_assert!(out.makespan >= problem.makespan_lower_bound() - 1e-9);
    Ok(())
}

fn options(planner: Planner, mode: Mode) -> PlanOptions {
    PlanOptions { planner, mode, budget: Duration::from_millis(5), seed: 1, threads: 2, samples: 0, with_search: false }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn every_planner_keeps_the_rules(problem in mission()) {
        for planner in [Planner::Greedy, Planner::Search] {
            for mode in [Mode::Independent, Mode::LeaderFollower] {
                let result = plan(&problem, &options(planner.clone(), mode)).unwrap();
                check(&problem, &result.outcome)?;
            }
        }
    }

    #[test]
    fn evaluating_a_plans_routes_reproduces_it(problem in mission()) {
        for mode in [Mode::Independent, Mode::LeaderFollower] {
            let out = plan(&problem, &options(Planner::Greedy, mode)).unwrap().outcome;
            let routes = Routes(out.routes.clone());
            let fixed = routes.problem(&problem);
            let replay = Sim::new(&fixed, Mode::Independent).run(&mut routes.policy()).unwrap();
            check(&problem, &replay)?;
            // Routes hold the tasks worked on; an abandoned visit (with τ) is not in them, so
            // only a plan without abandonments replays to the same times.
            if out.abandonments == 0 {
                prop_assert!((replay.makespan - out.makespan).abs() < 1e-9);
                prop_assert_eq!(&replay.tasks, &out.tasks);
            }
        }
    }

    #[test]
    fn search_is_never_worse_than_greedy(problem in mission()) {
        let greedy = plan(&problem, &options(Planner::Greedy, Mode::Independent)).unwrap().outcome;
        let search = plan(&problem, &options(Planner::Search, Mode::Independent)).unwrap().outcome;
        prop_assert!(search.cost() <= greedy.cost());
    }
}

/// Paper-distribution instances (as `generate` draws them), including the high task-to-agent
/// ratios where coalitions compete for few agents: the heuristic never deadlocks.
#[test]
fn greedy_succeeds_on_paper_instances() {
    for (agents, tasks) in [(10, 50), (10, 100), (20, 100)] {
        for seed in 0..40 {
            let problem = Problem::from_mission(&Generator::PAPER.mission(agents, tasks, seed));
            for mode in [Mode::Independent, Mode::LeaderFollower] {
                let out = plan(&problem, &options(Planner::Greedy, mode)).unwrap().outcome;
                assert!(out.success(), "n{agents}-m{tasks} seed {seed} {mode:?}: {:?}", out.failure);
            }
        }
    }
}

/// Drives a live simulation with the arrival times the simulator itself predicts: it must
/// reproduce the offline run exactly, so the executor's loop and the planner share one set of
/// rules. Also returns every event the live calls returned, in order.
fn drive_live(problem: &Problem, mode: Mode) -> (swarm_rules::Outcome, Vec<SimEvent>) {
    drive_live_losing(problem, mode, None)
}

/// [`drive_live`], losing `loss.1` before the `loss.0`-th step of the clock.
fn drive_live_losing(
    problem: &Problem,
    mode: Mode,
    loss: Option<(usize, usize)>,
) -> (swarm_rules::Outcome, Vec<SimEvent>) {
    use swarm_rules::greedy::Greedy;
    use swarm_rules::AgentState;
    let mut sim = Sim::live(problem, mode);
    let mut greedy = Greedy::new();
    let mut events = Vec::new();
    for step in 0.. {
        if let Some((at, agent)) = loss {
            if at == step {
                events.extend(sim.lose(AgentId(agent)));
            }
        }
        let open = (0..problem.tasks.len()).filter(|&k| sim.is_open(TaskId(k))).count();
        assert_eq!(sim.open_count(), open, "open count at step {step}");
        while let Some(agent) = sim.next_turn() {
            let choice = greedy.decide(&sim, agent);
            events.extend(sim.apply(agent, choice).unwrap());
        }
        events.extend(sim.take_events());
        if sim.is_over() {
            return (sim.outcome(), events);
        }
        let arrival = sim
            .agents()
            .iter()
            .enumerate()
            .filter_map(|(a, s)| match s.state {
                AgentState::Travelling { arrive } => Some((arrive, a)),
                _ => None,
            })
            .min_by(|x, y| x.0.total_cmp(&y.0));
        match (arrival, sim.next_event_time()) {
            (Some((t, a)), None) => events.extend(sim.arrived(AgentId(a), t)),
            (Some((t, a)), Some(e)) if t <= e => events.extend(sim.arrived(AgentId(a), t)),
            (_, Some(e)) => events.extend(sim.advance(e)),
            (None, None) => {
                events.extend(sim.advance(sim.now()));
                return (sim.outcome(), events);
            }
        }
    }
    unreachable!("the loop above only ends by returning")
}

/// The events tell the outcome's story: each task starts and finishes once, at its times, with
/// its members; each agent gets home once, the last at the makespan; every dispatch to a task
/// is one visit of the agent's route or one abandonment.
fn check_events(problem: &Problem, out: &Outcome, events: &[SimEvent]) -> Result<(), TestCaseError> {
    let mut started = vec![0; problem.tasks.len()];
    let mut finished = vec![0; problem.tasks.len()];
    let mut home = vec![0; problem.agents];
    let mut to_tasks = 0;
    let mut abandoned = 0;
    let mut last_t = 0.0;
    for e in events {
        let t = match e {
            SimEvent::Dispatched { to, t, .. } => {
                to_tasks += usize::from(*to != Choice::Depot);
                *t
            }
            SimEvent::Started { task, t, members } => {
                started[task.0] += 1;
                prop_assert_eq!(Some(*t), out.tasks[task.0].start);
                prop_assert_eq!(members, &out.tasks[task.0].members);
                *t
            }
            SimEvent::Finished { task, t } => {
                finished[task.0] += 1;
                prop_assert_eq!(Some(*t), out.tasks[task.0].finish);
                *t
            }
            SimEvent::Home { agent, t } => {
                home[agent.0] += 1;
                *t
            }
            SimEvent::Abandoned { t, .. } => {
                abandoned += 1;
                *t
            }
            SimEvent::Waiting { t, .. } | SimEvent::Reopened { t, .. } => *t,
            SimEvent::Interrupted { .. } | SimEvent::Lost { .. } | SimEvent::Rejoined { .. } => {
                return Err(TestCaseError::fail(format!("{e:?} without a loss")));
            }
        };
        prop_assert!(t >= last_t, "{:?} after t = {}", e, last_t);
        last_t = t;
    }
    if out.success() {
        prop_assert!(started.iter().chain(&finished).all(|&n| n == 1), "{:?} {:?}", started, finished);
        prop_assert!(home.iter().all(|&n| n == 1), "{:?}", home);
        prop_assert_eq!(last_t, out.makespan);
    }
    prop_assert_eq!(abandoned, out.abandonments);
    prop_assert_eq!(to_tasks, out.routes.iter().map(Vec::len).sum::<usize>() + out.abandonments);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// One agent lost at any moment of a live run: nothing it did not finish is credited to it,
    /// every finished task had its full coalition, and the open count stays true.
    #[test]
    fn a_loss_at_any_moment_keeps_the_accounting_honest(problem in mission(), step in 0usize..60, who in 0usize..8) {
        let agent = who % problem.agents;
        for mode in [Mode::Independent, Mode::LeaderFollower] {
            let (out, events) = drive_live_losing(&problem, mode, Some((step, agent)));
            let lost = events.iter().any(|e| matches!(e, SimEvent::Lost { agent: a, .. } if a.0 == agent));
            for (k, t) in out.tasks.iter().enumerate() {
                if lost {
                    prop_assert!(!t.members.contains(&AgentId(agent)) || t.finish.is_some(), "task {} credits the lost agent", k);
                }
                if t.finish.is_some() {
                    prop_assert_eq!(t.members.len(), problem.tasks[k].requirement);
                }
            }
            // Agents already home are done, so a loss may leave a task that nobody can fill
            // (a deadlock or an unfinished task), but never one that still counts the lost agent.
            if let Some(Failure::Timeout { .. }) = out.failure {
                prop_assert!(problem.max_wait.is_some(), "a time-out without τ");
            }
        }
    }

    #[test]
    fn live_mode_with_predicted_arrivals_reproduces_the_simulation(problem in mission()) {
        for mode in [Mode::Independent, Mode::LeaderFollower] {
            let offline = plan(&problem, &options(Planner::Greedy, mode)).unwrap().outcome;
            let (live, events) = drive_live(&problem, mode);
            prop_assert_eq!(live.success(), offline.success());
            prop_assert!((live.makespan - offline.makespan).abs() < 1e-9, "{} vs {}", live.makespan, offline.makespan);
            prop_assert_eq!(&live.routes, &offline.routes);
            check_events(&problem, &live, &events)?;
        }
    }
}

/// Picks at random among the tasks the learned policy's mask leaves selectable (never the depot
/// while one is, as the network does): what any learned policy might do.
struct MaskedRandom {
    obs: Observation,
    rng: ChaCha8Rng,
}

impl Policy for MaskedRandom {
    fn decide(&mut self, sim: &Sim<'_>, agent: AgentId) -> Choice {
        self.obs.build(sim, agent);
        let selectable: Vec<usize> = (1..self.obs.mask.len()).filter(|&i| self.obs.mask[i] < 0.5).collect();
        match selectable.len() {
            0 => Choice::Depot,
            len => Choice::Task(TaskId(selectable[self.rng.gen_range(0..len)] - 1)),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The fill guard in the mask: whatever a learned policy picks among the selectable tasks,
    /// the coalitions never wait on each other forever. Without abandonment every such run
    /// succeeds; with it (τ), random choices may keep abandoning and re-committing until the
    /// time-out, which is the policy's failure, not a deadlock.
    #[test]
    fn choices_the_mask_allows_never_deadlock(problem in mission(), seed in any::<u64>()) {
        for mode in [Mode::Independent, Mode::LeaderFollower] {
            let mut policy = MaskedRandom { obs: Observation::default(), rng: ChaCha8Rng::seed_from_u64(seed) };
            let out = Sim::new(&problem, mode).run(&mut policy).unwrap();
            prop_assert!(!matches!(out.failure, Some(Failure::Deadlock { .. })), "{:?}", out.failure);
            if problem.max_wait.is_none() {
                check(&problem, &out)?;
            }
        }
    }
}

/// Any JSON value, up to a few levels deep, with the mission's own keys among the random ones
/// so that the parser gets past the first field.
fn json_value() -> impl Strategy<Value = serde_json::Value> {
    use serde_json::{json, Value};
    let key = prop_oneof![
        Just("version".to_string()),
        Just("fleet".to_string()),
        Just("size".to_string()),
        Just("speed_mps".to_string()),
        Just("depot".to_string()),
        Just("tasks".to_string()),
        Just("x".to_string()),
        Just("y".to_string()),
        Just("lat".to_string()),
        Just("lon".to_string()),
        Just("requirement".to_string()),
        Just("duration_s".to_string()),
        Just("origin".to_string()),
        "\\PC{0,8}",
    ];
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(|n| json!(n)),
        any::<u64>().prop_map(|n| json!(n)),
        any::<f64>().prop_map(|f| json!(f)),
        "\\PC{0,12}".prop_map(Value::String),
        any::<String>().prop_map(Value::String),
    ];
    leaf.prop_recursive(4, 64, 8, move |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..8).prop_map(Value::Array),
            prop::collection::btree_map(key.clone(), inner, 0..8).prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// 2000 cases, or PROPTEST_CASES for a long fuzzing run.
fn parser_cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(2000)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(parser_cases()))]

    /// The mission parser never panics, whatever it is fed, and its messages never carry
    /// control characters to the terminal.
    #[test]
    fn the_mission_parser_never_panics_on_bytes(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let text = String::from_utf8_lossy(&bytes);
        if let Err(e) = swarm_mission::parse(&text) {
            prop_assert!(!e.to_string().chars().any(char::is_control), "{:?}", e.to_string());
        }
    }

    #[test]
    fn the_mission_parser_never_panics_on_json(value in json_value()) {
        if let Err(e) = swarm_mission::parse(&value.to_string()) {
            prop_assert!(!e.to_string().chars().any(char::is_control), "{:?}", e.to_string());
        }
    }

    /// A valid mission with one field set to an arbitrary value: each value reaches the checks.
    #[test]
    fn one_arbitrary_field_never_panics(field in 0usize..12, value in json_value()) {
        let mut m = serde_json::json!({
            "version": 1,
            "origin": {"lat": 47.4, "lon": 8.5, "alt_m": 488.0},
            "fleet": {"size": 3, "speed_mps": 5.0, "altitude_m": 15.0},
            "depot": {"x": 0.0, "y": 0.0},
            "max_wait_s": 60.0,
            "tasks": [{"id": "a", "x": 1.0, "y": 2.0, "requirement": 2, "duration_s": 3.0},
                      {"id": "b", "lat": 47.401, "lon": 8.5, "requirement": 1, "duration_s": 0.0}]
        });
        let slot = match field {
            0 => &mut m["version"],
            1 => &mut m["origin"]["alt_m"],
            2 => &mut m["fleet"]["size"],
            3 => &mut m["fleet"]["speed_mps"],
            4 => &mut m["fleet"]["altitude_m"],
            5 => &mut m["depot"]["x"],
            6 => &mut m["max_wait_s"],
            7 => &mut m["tasks"][0]["id"],
            8 => &mut m["tasks"][0]["requirement"],
            9 => &mut m["tasks"][0]["duration_s"],
            10 => &mut m["tasks"][1]["lat"],
            _ => &mut m["tasks"],
        };
        *slot = value;
        if let Ok(mission) = swarm_mission::parse(&m.to_string()) {
            // Whatever is accepted is within the bounds.
            prop_assert!(mission.fleet.speed_mps > 0.0 && mission.fleet.speed_mps <= 100.0);
            prop_assert!((1..=254 * 16).contains(&mission.fleet.size));
            prop_assert!(mission.tasks.iter().all(|t| t.duration_s.is_finite() && (0.0..=86_400.0).contains(&t.duration_s)));
        }
    }
}
