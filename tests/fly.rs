//! The executor end to end: dry runs against the SITL stub over loopback UDP (real MAVLink
//! bytes), with faults, in lockstep: the stub, the fleet and the flight loop on one paused
//! current-thread runtime (`Pace::Lockstep`), so the flights run in parallel, faster than real
//! time, and fly the same under any load. Wall-time flights of the executor process are in
//! tests/signals.rs, tests/resume.rs, tests/rejoin.rs and tests/security.rs.
use std::time::Duration;
use swarm_exec::exec::dry_run::{dry_run, DryRun};
use swarm_exec::exec::interrupt::Interrupts;
use swarm_exec::exec::run::{ExecOptions, ExecReport};
use swarm_fleet::Pace;
use swarm_learned::{PlanOptions, Planner};
use swarm_mission::Mission;
use swarm_sitl::{Fault, LandedState, SitlRecord};

fn site_a() -> Mission {
    swarm_mission::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("mission/site-a.json")).unwrap()
}

fn options(planner: Planner) -> ExecOptions {
    ExecOptions {
        replan_budget: Duration::from_millis(20),
        ..ExecOptions::new(PlanOptions {
            planner,
            mode: swarm_rules::Mode::LeaderFollower,
            budget: Duration::from_millis(300),
            seed: 0,
            threads: 1,
            samples: 0,
            with_search: false,
        })
    }
}

/// A dry run of `mission` in lockstep, its stub's packet-loss generators seeded with 7.
fn fly_with(mission: &Mission, options: &ExecOptions, faults: Vec<Fault>) -> (ExecReport, SitlRecord) {
    let dry = DryRun { pace: Pace::Lockstep, faults, seed: 7, ..DryRun::default() };
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().start_paused(true).build().unwrap();
    runtime.block_on(dry_run(mission, options, &dry, std::future::pending())).expect("the dry run flies")
}

fn fly(mission: &Mission, planner: Planner, faults: Vec<Fault>) -> (ExecReport, SitlRecord) {
    fly_with(mission, &options(planner), faults)
}

fn all_landed_and_disarmed(record: &SitlRecord, except: &[usize]) {
    for (i, v) in record.final_states.iter().enumerate() {
        if !except.contains(&i) {
            assert_eq!(v.landed_state, LandedState::OnGround, "vehicle {i}");
            assert!(!v.armed, "vehicle {i} still armed");
        }
    }
}

#[test]
fn full_dry_run_of_ten_vehicles_and_twenty_tasks() {
    let mission = site_a();
    let (report, record) = fly(&mission, Planner::Search, vec![]);
    let r = &report.executed;
    assert!(r.success, "{:?}", r.failure);
    for (t, spec) in r.tasks.iter().zip(&mission.tasks) {
        assert!(t.finish.is_some(), "task {} not done", t.id);
        assert_eq!(t.members.len(), spec.requirement, "task {} coalition", t.id);
    }
    all_landed_and_disarmed(&record, &[]);
    assert_eq!(report.vehicles_landed, 10);
    // Every vehicle's setpoint stream ran at PX4's required rate or better (10 Hz here).
    for (v, rate) in report.setpoint_rate_hz.iter().enumerate() {
        assert!(rate.unwrap() >= 10.0, "vehicle {v}: {rate:?} Hz");
    }
    let separation = report.min_separation_m.unwrap();
    assert!(separation >= 2.0, "min separation {separation} m");
    let (executed, replayed) = (r.makespan.unwrap(), report.replayed_makespan.unwrap());
    assert!((executed - replayed).abs() <= 0.1 * replayed, "executed {executed} s vs simulator {replayed} s");
}

#[test]
fn ten_vehicles_sharing_five_levels_keep_their_separation_and_finish() {
    let mission = site_a();
    let mut options = options(Planner::Greedy);
    // Five levels, 15 to 25 m: two vehicles to a level, every flight cleared.
    options.layers.ceiling = 25.0;
    let (report, record) = fly_with(&mission, &options, vec![]);
    let r = &report.executed;
    assert!(r.success, "{:?}", r.failure);
    for (t, spec) in r.tasks.iter().zip(&mission.tasks) {
        assert_eq!(t.members.len(), spec.requirement, "task {} coalition", t.id);
    }
    all_landed_and_disarmed(&record, &[]);
    let separation = report.min_separation_m.unwrap();
    assert!(separation >= 2.0, "min separation {separation} m");
    let highest = report.tracks.iter().flatten().map(|p| p[3]).fold(0.0, f64::max);
    assert!(highest <= 25.0 + 0.5, "flew at {highest} m, above the ceiling");
    let (executed, replayed) = (r.makespan.unwrap(), report.replayed_makespan.unwrap());
    eprintln!("holds {:?}, executed {executed:.1} s, simulated {replayed:.1} s", report.holds);
    assert!(executed <= replayed + report.holds.total_s + 0.05 * replayed, "{executed} s vs {replayed} s");
}

#[test]
fn a_vehicle_lost_mid_mission_releases_its_work() {
    let mission = site_a();
    let (report, record) = fly(&mission, Planner::Greedy, vec![Fault::Silent { vehicle: 3, at_s: 80.0 }]);
    assert_eq!(report.lost_vehicles, vec![3]);
    assert!(report.timeline.iter().any(|e| e.event.starts_with("lost") && e.vehicle == Some(3)));
    // Nine vehicles remain and every task needs at most five: everything still gets done.
    let r = &report.executed;
    assert!(r.success, "{:?}", r.failure);
    assert!(r.tasks.iter().all(|t| t.finish.is_some()));
    assert!(report.unstaffed_tasks.is_empty());
    all_landed_and_disarmed(&record, &[3]);
}

/// Vehicle 1 goes silent at 250 s, hovering at its task at 20 m with vehicle 2 3 m aside at
/// 30 m. The stub's offboard-loss failsafe (PX4's default, Return) climbs it to its return
/// altitude, 30 m, and flies it home, through vehicle 2's place. Silent, it reserves where
/// its link-loss parameters let PX4 fly it, and vehicle 2 moves out of the way (with its last
/// reservation kept instead, they came within 1.0 m). Vehicle 7, silent at 300 s at 37.5 m,
/// above its return altitude, sets off home at its level 1 s later (COM_OF_LOSS_T), past its
/// partner 3 m aside, a second before it counts as lost (`--lost-after-s` 2 s): quiet after
/// 0.5 s, it has the partner move aside already (acting only once it was lost, they came
/// within 1.70 m).
#[test]
fn a_silent_vehicle_is_kept_clear_of_wherever_px4_may_fly_it() {
    for (vehicle, at_s) in [(1, 250.0), (7, 300.0)] {
        let (report, record) = fly(&site_a(), Planner::Greedy, vec![Fault::Silent { vehicle, at_s }]);
        assert!(report.executed.success, "{vehicle}@{at_s}: {:?}", report.executed.failure);
        assert_eq!(report.lost_vehicles, vec![vehicle]);
        assert!(report.holds.in_the_way > 0, "{vehicle}@{at_s}: {:?}", report.holds);
        all_landed_and_disarmed(&record, &[]);
        let closest = record.closest_approach.unwrap();
        assert!(closest.distance_m >= 2.0, "{vehicle}@{at_s}: {closest:?}");
    }
}

/// Vehicle 7's link drops out for 0.8 s at 300 s, for less than PX4's COM_OF_LOSS_T (1 s)
/// and the executor's `--lost-after-s` (2 s). Quiet, it has its partner move out of the way
/// PX4 would have flown it home; heard again, it is still in the mission: nothing is lost,
/// interrupted or re-staffed.
#[test]
fn a_vehicle_quiet_for_a_moment_stays_in_the_mission() {
    let dropout = Fault::Dropout { vehicle: 7, at_s: 300.0, for_s: 0.8 };
    let (report, record) = fly(&site_a(), Planner::Greedy, vec![dropout]);
    assert!(report.executed.success, "{:?}", report.executed.failure);
    assert_eq!((report.lost_vehicles.as_slice(), report.landed_early.as_slice()), (&[][..], &[][..]));
    let lost_or_interrupted =
        report.timeline.iter().filter(|e| e.event.starts_with("lost") || e.event == "interrupted");
    assert_eq!(lost_or_interrupted.count(), 0);
    assert!(report.holds.in_the_way > 0, "{:?}", report.holds);
    all_landed_and_disarmed(&record, &[]);
    let closest = record.closest_approach.unwrap();
    assert!(closest.distance_m >= 2.0, "{closest:?}");
}

/// Site-a aborted at 200 s (the stub's clock; mission time 182 s), with `fault` in the landing,
/// under a `ceiling_m` ceiling: interrupted, someone in the way of the faulty vehicle, everyone
/// down (but for `lost`), and every pair ≥ 2 m apart.
fn aborted_with(fault: Fault, ceiling_m: f64, lost: &[usize]) {
    let dry = DryRun { pace: Pace::Lockstep, faults: vec![fault.clone()], seed: 7, ..DryRun::default() };
    let mut options = options(Planner::Greedy);
    options.layers.ceiling = ceiling_m;
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().start_paused(true).build().unwrap();
    let (report, record) = runtime
        .block_on(async {
            let (abort, interrupts) = Interrupts::channel();
            tokio::spawn(async move {
                tokio::time::sleep(Duration::from_secs(200)).await;
                abort.send("the test").unwrap();
            });
            dry_run(&site_a(), &options, &dry, interrupts).await
        })
        .expect("the dry run flies");
    assert!(report.interrupted && !report.executed.success, "{fault:?}");
    assert_eq!(report.lost_vehicles, lost, "{fault:?}");
    assert!(report.holds.in_the_way > 0, "{fault:?}: {:?}", report.holds);
    all_landed_and_disarmed(&record, &[]);
    let closest = record.closest_approach.unwrap();
    assert!(closest.distance_m >= 2.0, "{fault:?}: {closest:?}");
}

/// Vehicle 1 goes silent at 215 s, flying home in the landing beside its coalition partner,
/// vehicle 2: PX4's Return flies it home on its own way (with the landing keeping nothing clear
/// of it, it came within 0.07 m of vehicle 2). Under a 25 m ceiling, vehicle 7's silence at
/// 206 s stops vehicle 3 on its way home, where vehicle 9 was to fly by: vehicle 9 stops too
/// (stopping only those in the way of vehicle 7, 3 and 9 came within 1.64 m).
#[test]
fn a_vehicle_silent_in_the_landing_after_an_abort_is_kept_clear_of() {
    aborted_with(Fault::Silent { vehicle: 1, at_s: 215.0 }, 120.0, &[1]);
    aborted_with(Fault::Silent { vehicle: 7, at_s: 206.0 }, 25.0, &[7]);
}

/// A pilot's (or a failsafe's) Return in the landing: vehicle 3's at 201 s, under a 120 m
/// ceiling, and vehicle 5's at 210 s under 25 m. The fleet's flight home gives way to it
/// (returning with RTL instead), and the landing keeps the others clear of its way home as the
/// mission does (with nobody keeping clear of it, it came within 0.28 m and 1.30 m of another).
#[test]
fn a_vehicle_sent_home_by_px4_in_the_landing_after_an_abort_is_kept_clear_of() {
    aborted_with(Fault::Return { vehicle: 3, at_s: 201.0 }, 120.0, &[]);
    aborted_with(Fault::Return { vehicle: 5, at_s: 210.0 }, 25.0, &[]);
}

/// Vehicle 7 works on brace-4 (3 vehicles, 59 s: 53-112 s in this flight) when its battery
/// fails at 85 s: the stub's PX4 failsafe lands it. The task is interrupted, not credited, and
/// done again in full by a coalition without vehicle 7, which landed early: done, not lost.
#[test]
fn a_vehicle_lost_while_working_interrupts_the_task_which_is_restaffed() {
    let mission = site_a();
    let (report, record) = fly(&mission, Planner::Greedy, vec![Fault::BatteryFailure { vehicle: 7, at_s: 85.0 }]);
    let r = &report.executed;
    assert!(r.success, "{:?}", r.failure);
    let brace = r.tasks.iter().find(|t| t.id == "brace-4").unwrap();
    assert!(
        report
            .timeline
            .iter()
            .any(|e| e.event == "interrupted" && e.task.as_deref() == Some("brace-4") && e.vehicle == Some(7)),
        "vehicle 7 was working on brace-4 when it failed: {:?}",
        report.timeline.iter().filter(|e| e.vehicle == Some(7)).collect::<Vec<_>>()
    );
    assert_eq!(brace.members.len(), 3);
    assert!(!brace.members.contains(&7), "{:?}", brace.members);
    let (start, finish) = (brace.start.unwrap(), brace.finish.unwrap());
    assert!(start > 85.0 && (finish - start - 59.0).abs() < 1e-6, "restarted and done in full: {start}..{finish}");
    assert_eq!((report.landed_early.as_slice(), report.lost_vehicles.as_slice()), (&[7][..], &[][..]));
    assert!(report.all_landed_s.is_some());
    all_landed_and_disarmed(&record, &[]);
}

/// A ground station (or a failsafe) sends one vehicle home with PX4's Return in the middle of
/// the mission (`Fault::Return`, the stub's AUTO.RTL: climb to RTL_RETURN_ALT, 30 m here, or
/// stay higher, fly straight home, land). Its way home ran through vehicles of the fleet: a
/// coalition partner hovering 3 m away at the task (vehicle 9 of vehicle 7's, and vehicle 2
/// 10 m above vehicle 1), and others whose flights crossed it: without the executor's doing, 1.00 m and
/// 1.64 m apart. The fleet keeps clear of its way home: the flights that cross it stop, the
/// vehicles in it move sideways out of it, and every vehicle stays ≥ 2 m from every other.
#[test]
fn a_vehicle_sent_home_by_px4s_return_finds_its_way_clear() {
    for (vehicle, at_s) in [(1, 250.0), (7, 300.0)] {
        let report = fly_home_early(&options(Planner::Greedy), vehicle, at_s);
        assert!(report.holds.in_the_way > 0, "{vehicle}@{at_s}: {:?}", report.holds);
    }
}

/// The same Returns under a 25 m ceiling (two vehicles a level): the stub's RTL_RETURN_ALT,
/// 30 m, is more than the vertical separation above every level, and the stub's Return has no
/// cone, so each climbs where it stops and flies home above the fleet, in nobody's way.
/// Vehicle 8's, at 300 s, climbs at once from 17.5 m through the level of vehicle 9, flying
/// 2.5 m above it and 1.9 m aside, which is in its way and stops in time: the mode change is
/// seen from CURRENT_MODE within 50 ms (seen only at the 1 Hz HEARTBEAT, they came within
/// 1.78 m).
#[test]
fn returns_under_a_low_ceiling_climb_clear() {
    let mut options = options(Planner::Greedy);
    options.layers.ceiling = 25.0;
    for (vehicle, at_s) in [(1, 250.0), (7, 300.0)] {
        let report = fly_home_early(&options, vehicle, at_s);
        assert_eq!(report.holds.in_the_way, 0, "{vehicle}@{at_s}: {:?}", report.holds);
    }
    let report = fly_home_early(&options, 8, 300.0);
    assert!(report.holds.in_the_way > 0, "{:?}", report.holds);
}

/// Site-a with `vehicle` sent home by PX4's Return at `at_s`: the mission is done without it,
/// it lands early, everyone lands, and every pair stays ≥ 2 m apart (the stub's record).
fn fly_home_early(options: &ExecOptions, vehicle: usize, at_s: f64) -> ExecReport {
    let (report, record) = fly_with(&site_a(), options, vec![Fault::Return { vehicle, at_s }]);
    let r = &report.executed;
    assert!(r.success, "{vehicle}@{at_s}: {:?}", r.failure);
    assert!(r.tasks.iter().all(|t| t.finish.is_some()));
    assert_eq!((report.landed_early.as_slice(), report.lost_vehicles.as_slice()), (&[vehicle][..], &[][..]));
    all_landed_and_disarmed(&record, &[]);
    let closest = record.closest_approach.unwrap();
    assert!(closest.distance_m >= 2.0, "{vehicle}@{at_s}: {closest:?}");
    report
}

#[test]
fn twenty_percent_packet_loss() {
    let mission =
        swarm_mission::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("mission/small.json")).unwrap();
    let (report, record) = fly(&mission, Planner::Greedy, vec![Fault::PacketLoss { vehicle: None, probability: 0.2 }]);
    assert!(report.executed.success, "{:?}", report.executed.failure);
    assert!(report.lost_vehicles.is_empty());
    all_landed_and_disarmed(&record, &[]);
}

#[test]
fn flies_a_fixed_plan() {
    let mission =
        swarm_mission::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("mission/small.json")).unwrap();
    let problem = swarm_rules::Problem::from_mission(&mission);
    let planned = swarm_learned::plan(&problem, &options(Planner::Greedy).planner).unwrap().outcome;
    let routes = swarm_rules::routes::Routes(planned.routes.clone());
    let opts = ExecOptions { routes: Some(routes), ..options(Planner::Greedy) };
    let (report, record) = fly_with(&mission, &opts, vec![]);
    assert!(report.executed.success, "{:?}", report.executed.failure);
    assert_eq!(report.executed.policy, "routes");
    let ids = |r: &Vec<swarm_rules::TaskId>| r.iter().map(|k| mission.tasks[k.0].id.clone()).collect::<Vec<_>>();
    assert_eq!(report.executed.routes, planned.routes.iter().map(ids).collect::<Vec<_>>());
    all_landed_and_disarmed(&record, &[]);
}

#[test]
fn a_task_that_can_no_longer_be_staffed_is_reported_not_waited_on() {
    // Two drones; "pair" needs both. Drone 1 goes silent early, so "pair" can never start.
    let mission = swarm_mission::parse(
        r#"{"version": 1, "name": "unstaffable", "fleet": {"size": 2, "speed_mps": 5.0, "altitude_m": 10.0},
            "depot": {"x": 0, "y": 0},
            "tasks": [{"id": "solo", "x": 60, "y": 0, "requirement": 1, "duration_s": 30},
                      {"id": "pair", "x": 0, "y": 150, "requirement": 2, "duration_s": 10}]}"#,
    )
    .unwrap();
    let (report, record) = fly(&mission, Planner::Greedy, vec![Fault::Silent { vehicle: 1, at_s: 25.0 }]);
    assert_eq!(report.lost_vehicles, vec![1]);
    assert!(!report.executed.success);
    assert_eq!(report.unstaffed_tasks, vec!["pair".to_string()]);
    assert!(report.executed.tasks[0].finish.is_some(), "solo was still done");
    all_landed_and_disarmed(&record, &[1]);
}

#[test]
fn the_learned_policy_with_sampling_flies_its_plan_and_replans_from_the_live_state() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mission = swarm_mission::load(&root.join("mission/small.json")).unwrap();
    let problem = swarm_rules::Problem::from_mission(&mission);
    let runtime = swarm_learned::onnx::Runtime::new(&swarm_learned::onnx::Backend::Tract).unwrap();
    let model = runtime.load(&swarm_learned::onnx::Source::BuiltIn).unwrap();
    let mut opts = options(Planner::Onnx(std::sync::Arc::new(model)));
    // The sample count, not the clock, ends the plan before take-off: the executor's is this one.
    opts.planner.samples = 8;
    opts.planner.budget = Duration::from_secs(120);
    let planned = swarm_learned::plan(&problem, &opts.planner).unwrap().outcome;
    let (report, record) = fly_with(&mission, &opts, vec![]);
    assert!(report.executed.success, "{:?}", report.executed.failure);
    assert_eq!(report.executed.policy, "onnx");
    // The first tasks are the plan's (decided at take-off); later decisions follow re-plans
    // from the live state, which may differ.
    let first = |routes: &[Vec<String>]| routes.iter().map(|r| r.first().cloned()).collect::<Vec<_>>();
    let ids = |r: &Vec<swarm_rules::TaskId>| r.iter().map(|k| mission.tasks[k.0].id.clone()).collect::<Vec<_>>();
    assert_eq!(first(&report.executed.routes), first(&planned.routes.iter().map(ids).collect::<Vec<_>>()));
    all_landed_and_disarmed(&record, &[]);
}

/// In lockstep a flight depends on its inputs alone: flown twice (here while other flights
/// share the machine), it is the same to the bit, down to every vehicle's track.
#[test]
fn a_flight_in_lockstep_is_the_same_every_time() {
    let mission = site_a();
    let faults = || vec![Fault::PacketLoss { vehicle: None, probability: 0.1 }];
    let (a, a_stub) = fly(&mission, Planner::Greedy, faults());
    let (mut b, b_stub) = fly(&mission, Planner::Greedy, faults());
    assert!(a.executed.success, "{:?}", a.executed.failure);
    b.executed.plan_time_ms = a.executed.plan_time_ms; // the planner's wall time
    assert_eq!(format!("{:?}", a.executed), format!("{:?}", b.executed));
    assert_eq!(format!("{:?}", a.timeline), format!("{:?}", b.timeline));
    assert_eq!(a.tracks, b.tracks);
    assert_eq!(format!("{:?}", a_stub.tracks), format!("{:?}", b_stub.tracks));
    assert_eq!(a.all_landed_s, b.all_landed_s);
}
