//! The allocation loop in flight, and the flight around it: take-off, the loop, the landing,
//! the report, whatever ends the mission.
//!
//! The mission's state lives in a live [`Sim`] (through [`LiveSim`], which the planner
//! thread replicates and the journal records): the same rules as planning, driven by the
//! world. Every tick (mission time) the loop
//! 1. reads telemetry: a travelling vehicle within the arrival radius of its slot and slower
//!    than the threshold has *arrived* ([`Sim::arrived`]); a silent one is *lost* ([`Sim::lose`]),
//!    and one quiet for a moment already has the others keep clear of where PX4 may fly it;
//! 2. moves the simulator's clock ([`Sim::advance`]): task ends and abandonments fire;
//! 3. lets every free vehicle decide, in the simulator's order, with the chosen policy on the
//!    live state (a budgeted planner first re-plans from that state on the planner thread);
//! 4. gives each travelling vehicle its leg as a [`Carrot`] that takes the simulator's travel
//!    time (distance / fleet speed, so PX4's own speed limits do not change the schedule),
//!    once the [`Airspace`] clears it against every other vehicle's reserved trajectory (at a
//!    level it picks, maybe after a hold), checked against the geofence; the setpoints carry
//!    the carrot's velocity and acceleration, so the vehicle keeps up with it. A vehicle sent
//!    home flies to its home, then parks below the levels until the landing.
//!
//! The loop ends when every vehicle is home or lost (or the simulator says nothing more can
//! happen; timers of tasks nobody waits for do not keep it alive), on a fatal error, or on
//! an interrupt. In every case the fleet then comes down the same way ([`Landing`]): home on
//! cleared flights, centred, then the descents through cleared columns. The report is
//! written in every case; a second interrupt hurries the landing, a third sends every vehicle
//! RTL ([`Fleet::return_all`]) and a fourth stops waiting for that.
//!
//! Mission time 0 is the moment every vehicle hovers at its take-off level above its spawn
//! point. The makespan is, as in the problem, the last arrival over home; landing is reported
//! separately.
//!
//! **Resume** (a journal's entries in [`JournalOptions::resume`]): instead of the plan and the
//! take-off, the journal's inputs are replayed into the live simulator, mission time goes on
//! from the journal's `airborne` wall-clock time, and every vehicle that is still flying is
//! taken back into OFFBOARD where it is ([`Fleet::take_back`]; nothing is armed). A vehicle
//! that is down or landing, or no longer at the task it was waiting or working at, is out of
//! the mission (its work is re-staffed, an interrupted task restarts). Then the loop goes on.
use super::airspace::{climbs_clear, Airspace, Holds, Mover, RETRY_S, SEPARATION};
use super::interrupt::Interrupts;
use super::journal::{Entry, Header, JournalError, JournalWriter, Record};
use super::landing::{column_is_clear, Landing};
use super::live::{LiveSim, ReplayError, TimelineEvent};
use super::monitor::Monitor;
use super::planner::{PlannerError, PlannerThread};
use super::safety::{slot, AboveCeiling, Geofence, Layers, OutsideFence};
use super::serve::LiveFeed;
use crate::view::live::{Frame as LiveFrame, LiveTask, LiveVehicle};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use swarm_fleet::{Carrot, Fleet, FleetError, FlightMode, VehicleStatus, QUIET_AFTER_S};
use swarm_geo::Enu;
use swarm_learned::onnx::{Model, Shapes};
use swarm_learned::{Plan, PlanOptions, Planner};
use swarm_mission::Mission;
use swarm_px4::param::{farther, LinkLoss, ReturnAltitude};
use swarm_rules::greedy::Greedy;
use swarm_rules::report::{Report, RunInfo};
use swarm_rules::routes::{FollowPlan, FollowRoutes, Routes};
use swarm_rules::Policy;
use swarm_rules::{AgentId, AgentState, Choice, Mode, Outcome, Problem, Seconds, Sim, SimEvent, TaskId};

#[derive(Debug, Clone)]
pub struct ExecOptions {
    /// Policy, mode, and the budget of the plan made before take-off.
    pub planner: PlanOptions,
    /// Budget of each re-plan from the live state (budgeted planners only).
    pub replan_budget: Duration,
    pub arrival_radius_m: f64,
    pub arrival_speed_mps: f64,
    pub layers: Layers,
    /// Distance between neighbouring slots of a coalition.
    pub slot_spacing_m: f64,
    pub fence_margin_m: f64,
    /// Control loop rate, per mission second.
    pub tick_hz: f64,
    /// Fly these fixed routes instead of deciding (the `evaluate` format).
    pub routes: Option<Routes>,
    pub journal: JournalOptions,
    /// The live view's feed (`--serve`): one frame per tick, and the landing's.
    pub live: Option<LiveFeed>,
}

/// The flight journal (`super::journal`): where it goes, and the flight it continues.
#[derive(Debug, Clone, Default)]
pub struct JournalOptions {
    /// Write the journal here (appending to it when resuming); `None`: no journal.
    pub path: Option<PathBuf>,
    /// Resume the flight these entries recorded (the journal at `path`, checked by
    /// [`super::journal::read_for`] and [`Header::resumable_by`]).
    pub resume: Option<Vec<Entry>>,
    /// Resuming: launch vehicles found on the ground and disarmed again, instead of leaving
    /// them out of the mission.
    pub relaunch: bool,
}

impl ExecOptions {
    /// The flight's defaults (those of the command line) around `planner`.
    pub fn new(planner: PlanOptions) -> ExecOptions {
        ExecOptions {
            planner,
            replan_budget: Duration::from_millis(100),
            arrival_radius_m: 1.0,
            arrival_speed_mps: 0.5,
            layers: Layers {
                base: super::safety::DEFAULT_ALTITUDE_M,
                spacing: 2.5,
                ceiling: super::safety::DEFAULT_CEILING_M,
            },
            slot_spacing_m: 3.0,
            fence_margin_m: 30.0,
            tick_hz: 10.0,
            routes: None,
            journal: JournalOptions::default(),
            live: None,
        }
    }

    /// The journal header of a flight of `mission` with these options at `speedup`.
    pub fn journal_header(&self, mission: &Mission, speedup: f64) -> Header {
        Header {
            journal_version: super::journal::FORMAT_VERSION,
            mission_hash: super::journal::mission_hash(mission),
            mission_name: mission.name.clone(),
            policy: self.policy_name(),
            mode: mode_name(self.planner.mode).into(),
            seed: self.planner.seed,
            speedup,
        }
    }

    fn policy_name(&self) -> String {
        if self.routes.is_some() {
            "routes".into()
        } else {
            self.planner.planner.to_string()
        }
    }
}

fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Independent => "ia",
        Mode::LeaderFollower => "lf",
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct ExecReport {
    /// The executed schedule, in the `plan` report's fields.
    #[serde(flatten)]
    pub executed: Report,
    /// Makespan the simulator predicted before take-off.
    pub predicted_makespan: Option<Seconds>,
    /// Makespan the simulator gives for the executed routes (the same decisions).
    pub replayed_makespan: Option<Seconds>,
    pub timeline: Vec<TimelineEvent>,
    /// Closest approach of two airborne vehicles seen in telemetry, over the whole flight
    /// (take-off to the last landing); in a dry run the stub's own record.
    pub min_separation_m: Option<f64>,
    /// Which two vehicles came closest in telemetry, when (mission s) and where (midway).
    pub closest_approach: Option<ClosestApproach>,
    /// Per vehicle, its track in telemetry: `[t, x, y, up]` (mission s, m), a point per 2 m
    /// moved (at most 1 s apart) and at least one per 30 s, from take-off to landing.
    pub tracks: Vec<Vec<[f64; 4]>>,
    /// Vehicles that left the mission (silent, or out of OFFBOARD), or went silent in the
    /// landing, and were not seen down afterwards: where they are is not known.
    pub lost_vehicles: Vec<usize>,
    /// Vehicles that left the mission (a PX4 failsafe such as a low battery, a pilot, a
    /// silence) and were then seen on the ground and disarmed: done, not lost. Their unfinished
    /// work was re-staffed like a lost vehicle's.
    pub landed_early: Vec<usize>,
    /// Tasks left undone because too few vehicles remained.
    pub unstaffed_tasks: Vec<String>,
    /// Mission time at which the last vehicle came down (on the ground and disarmed in
    /// telemetry); null unless every vehicle that is not lost did.
    pub all_landed_s: Option<Seconds>,
    /// Vehicles on the ground and disarmed at the end (lost ones included if they say so).
    pub vehicles_landed: usize,
    /// Achieved setpoint rate per vehicle (mission Hz), the mean of samples taken every 2 s
    /// while its stream was running.
    pub setpoint_rate_hz: Vec<Option<f64>>,
    /// Largest interval between two setpoints sent to one vehicle (mission ms), any vehicle:
    /// what PX4's 1 s offboard-loss time-out sees of the executor's scheduling.
    pub max_setpoint_gap_ms: f64,
    /// What separation cost the schedule: flights held before the airspace cleared them.
    pub holds: Holds,
    /// Per vehicle: frames claiming it that were not from it (another address; with signing, a
    /// bad or missing signature), dropped.
    pub spoofed_frames: Vec<u64>,
    /// An interrupt (SIGINT, SIGTERM, SIGHUP) ended the mission.
    pub interrupted: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    #[error(transparent)]
    Fleet(#[from] swarm_fleet::FleetError),
    #[error(transparent)]
    Fence(#[from] OutsideFence),
    #[error(transparent)]
    Ceiling(#[from] AboveCeiling),
    #[error("the policy chose what the rules forbid: {0}")]
    Rules(#[from] swarm_rules::SimError),
    #[error("SITL stub: {0}")]
    Sitl(String),
    #[error(transparent)]
    Planner(#[from] PlannerError),
    #[error("the learned policy: {0}")]
    Learned(String),
    #[error(transparent)]
    Journal(#[from] JournalError),
    #[error("cannot resume: {0}")]
    Replay(#[from] ReplayError),
    #[error("vehicle {vehicle}: no flight to {:.1}, {:.1} cleared for {waited_s:.0} s (the airspace is blocked)", to.east(), to.north())]
    NoClearance { vehicle: usize, to: Enu, waited_s: Seconds },
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct ClosestApproach {
    pub distance_m: f64,
    /// Mission time.
    pub t: Seconds,
    /// Vehicle indices, lower first.
    pub vehicles: [usize; 2],
    pub x: f64,
    pub y: f64,
    pub up: f64,
}

/// Why the flight loop stopped before the mission's end.
enum Stop {
    Interrupt(&'static str),
    Fatal(ExecError),
}

impl<E: Into<ExecError>> From<E> for Stop {
    fn from(e: E) -> Stop {
        Stop::Fatal(e.into())
    }
}

/// How long a leg may wait for its clearance before the flight ends: far longer than any
/// flight the airspace holds it for (mission s).
pub const STUCK_S: Seconds = 120.0;
/// Wall time a tick may spend on clearances.
const CLEARING_BUDGET: Duration = Duration::from_millis(10);
/// Mission seconds between two samples of every vehicle's setpoint rate (the report's mean).
const RATE_SAMPLE_S: Seconds = 2.0;

/// A leg: where a vehicle flies now, from where and since when.
#[derive(Debug, Clone, Copy)]
struct Leg {
    to: Enu,
    home: bool,
    /// Its flight once the airspace cleared it; until then the vehicle hovers where it is.
    flight: Option<Carrot>,
    /// Not cleared yet: when to ask the airspace again, and since when it has been asked
    /// (mission time).
    retry: Seconds,
    asked_since: Option<Seconds>,
    arrived: bool,
    /// Home, and parked below the levels (or on its way there).
    parked: bool,
}

impl Leg {
    /// A leg to `to`, still to be cleared.
    fn to(to: Enu, home: bool) -> Leg {
        Leg { to, home, flight: None, retry: f64::NEG_INFINITY, asked_since: None, arrived: false, parked: false }
    }

    /// Already there: hovering at `at`.
    fn there(at: Enu, home: bool) -> Leg {
        let to = at.horizontal();
        Leg { to, home, flight: Some(Carrot::fixed(at)), retry: 0.0, asked_since: None, arrived: true, parked: false }
    }
}

/// Whether the executor flies a vehicle. A vehicle out of the mission is lost in the simulator
/// too, unless it was home already (its work was done; it still has to come down).
#[derive(Debug)]
enum Control {
    Flown,
    /// Out of the mission: out of OFFBOARD, down while the executor was not running, silent
    /// and not taken back. It stays out.
    Out,
    /// Out in this flight through nobody's choice: silent, or held by its offboard-loss
    /// failsafe because the executor's setpoints lapsed. Taken back once heard, flying and ours
    /// to fly.
    Dropped,
    /// Heard again: being taken back into OFFBOARD.
    TakingBack(tokio::task::JoinHandle<Result<bool, FleetError>>),
}

impl Control {
    fn flown(&self) -> bool {
        matches!(self, Control::Flown)
    }

    /// Each vehicle's control when a journal is resumed: its last loss or rejoin says.
    fn from_journal(entries: &[Entry], vehicles: usize) -> Vec<Control> {
        let mut control: Vec<Control> = (0..vehicles).map(|_| Control::Flown).collect();
        for e in entries {
            match e.record {
                Record::Lost { vehicle, .. } => control[vehicle] = Control::Out,
                Record::Rejoined { vehicle, .. } => control[vehicle] = Control::Flown,
                _ => {}
            }
        }
        control
    }
}

struct Loop<'m> {
    mission: &'m Mission,
    problem: &'m Problem,
    options: &'m ExecOptions,
    fleet: &'m Fleet,
    fence: Geofence,
    airspace: Airspace,
    /// Where the next tick's clearances start.
    next_to_clear: usize,
    legs: Vec<Option<Leg>>,
    /// The simulator's events not yet acted on: its departures become legs.
    events: Vec<SimEvent>,
    /// Per vehicle: whether the executor flies it.
    control: Vec<Control>,
    /// Per vehicle out of the mission and in PX4's or a pilot's hands: the mode its
    /// reservation was made for ([`Loop::out_of_hands`], [`Loop::silent`]).
    out_of_hands: Vec<Option<FlightMode>>,
    /// Per vehicle, what PX4 does with it once its link is lost, read before take-off.
    link_losses: Vec<LinkLoss>,
    /// The mission's state, in mission time, and its record.
    sim: LiveSim<'m>,
    /// Where budgeted planners re-plan.
    planner: &'m PlannerThread,
    /// Per vehicle: sum and count of setpoint-rate samples (every [`RATE_SAMPLE_S`]).
    rates: Vec<(f64, u32)>,
    /// With fixed routes: the policy that follows them.
    follow: Option<FollowRoutes<'m>>,
    /// The latest plan of a budgeted planner and the mission time it was made for: the
    /// search's bias, or the routes that the learned policy with sampling follows.
    replan: Option<(Seconds, Arc<Plan>)>,
    /// The fleet clock's reading at mission time 0.
    t0: f64,
    /// Resuming a flight that was airborne at this wall-clock time (Unix ms).
    resume_airborne: Option<u64>,
}

/// The learned policy's own (greedy-decoded) choice for `agent` in `sim`.
fn learned_choice(model: &Model, sim: &Sim<'_>, agent: AgentId) -> Result<Choice, ExecError> {
    let mut sessions = model.sessions(1, Shapes::Fixed).map_err(|e| ExecError::Learned(format!("{e:#}")))?;
    sessions[0].choose(sim, agent).map_err(|e| ExecError::Learned(format!("{e:#}")))
}

/// Milliseconds since the Unix epoch: the journal's wall-clock times.
fn unix_ms() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

/// Flies `mission` with `fleet` (connected, not yet airborne, or resuming a journal's flight)
/// until every vehicle is home and landed. Interrupts and fatal errors in flight end the
/// mission early, after which every vehicle still returns and lands (see the module docs);
/// the report says why (`interrupted`, or `failure`). `Err` only for what stops the flight
/// before take-off (or before the take-back of a resumed flight).
pub async fn execute(
    mission: &Mission,
    fleet: &Fleet,
    options: &ExecOptions,
    interrupts: impl Into<Interrupts>,
) -> Result<ExecReport, ExecError> {
    let mut interrupts = interrupts.into();
    options.layers.check()?;
    // Separation and landings are watched from before the take-off to after the last landing.
    let monitor = Monitor::start(fleet);
    let base = Problem::from_mission(mission);
    let sampled_flight = matches!(options.planner.planner, Planner::Onnx(_)) && options.planner.samples > 0;
    // Vehicles that follow their own routes decide independently: in leader-follower mode a
    // leader would take its followers along its own route.
    let mode = if options.routes.is_some() || sampled_flight { Mode::Independent } else { options.planner.mode };
    let problem = match &options.routes {
        // Fixed routes: each task waits for every vehicle whose route holds it.
        Some(routes) => routes.problem(&base),
        None => base,
    };
    let planner = PlannerThread::start(&problem, mode)?;
    let ids: Vec<String> = mission.tasks.iter().map(|t| t.id.clone()).collect();
    let journal = |create: bool| -> Result<Option<JournalWriter>, JournalError> {
        let Some(path) = &options.journal.path else { return Ok(None) };
        let writer = match create {
            true => JournalWriter::create(path, &options.journal_header(mission, fleet.clock().speedup()))?,
            false => JournalWriter::append(path)?,
        };
        tracing::info!("journal: {}", path.display());
        Ok(Some(writer))
    };
    let (sim, predicted_makespan, plan_time_ms, first_plan, resume_airborne) = match &options.journal.resume {
        None => {
            let started = Instant::now();
            let prediction: Outcome = match &options.routes {
                Some(routes) => Sim::new(&problem, Mode::Independent).run(&mut routes.policy())?,
                None => planner.plan(&options.planner).await?,
            };
            let plan_time_ms = started.elapsed().as_secs_f64() * 1e3;
            tracing::info!(
                "plan before take-off: {} ({:.1} ms), predicted makespan {:.1} s",
                options.planner.planner,
                plan_time_ms,
                prediction.makespan
            );
            let predicted = prediction.success().then_some(prediction.makespan);
            let mut sim = LiveSim::new(&problem, mode, ids, journal(true)?);
            sim.record(0.0, Record::Plan { predicted_makespan: predicted, plan_time_ms });
            // The learned policy with sampling follows this plan until the first re-plan.
            let first_plan = (sampled_flight && options.routes.is_none()).then(|| {
                let plan_time = Duration::from_secs_f64(plan_time_ms / 1e3);
                (0.0, Arc::new(Plan { outcome: prediction, plan_time, bias: Vec::new() }))
            });
            (sim, predicted, plan_time_ms, first_plan, None)
        }
        Some(entries) => {
            let (predicted, plan_time_ms) = entries
                .iter()
                .find_map(|e| match e.record {
                    Record::Plan { predicted_makespan, plan_time_ms } => Some((predicted_makespan, plan_time_ms)),
                    _ => None,
                })
                .unwrap_or((None, 0.0));
            let airborne = entries.iter().find_map(|e| match e.record {
                Record::Airborne { unix_ms } => Some(unix_ms),
                _ => None,
            });
            if airborne.is_some() {
                monitor.flown(problem.agents);
            }
            let sim = LiveSim::resume(&problem, mode, ids, entries.clone(), journal(false)?)?;
            tracing::info!("resuming from the journal: {} entries replayed", entries.len());
            (sim, predicted, plan_time_ms, None, airborne)
        }
    };
    let returns = fleet.return_altitudes().await;
    warn_of_returns_through_the_fleet(&returns, &options.layers);
    let link_losses = fleet.link_losses().await;
    warn_of_failsafes_before_quiet(&link_losses);
    let altitudes: Vec<f64> = (0..problem.agents).map(|v| options.layers.take_off(v)).collect();
    let fence = Geofence::around(mission, options.fence_margin_m, &options.layers);
    let control = Control::from_journal(sim.entries(), problem.agents);
    let mut run = Loop {
        mission,
        problem: &problem,
        options,
        fleet,
        fence,
        airspace: Airspace::new(problem.agents, &options.layers).with_returns(returns),
        next_to_clear: 0,
        out_of_hands: vec![None; problem.agents],
        link_losses,
        legs: vec![None; problem.agents],
        events: Vec::new(),
        control,
        sim,
        planner: &planner,
        follow: options.routes.as_ref().map(|r| r.policy()),
        rates: vec![(0.0, 0); problem.agents],
        replan: first_plan,
        t0: fleet.clock().now_s(),
        resume_airborne,
    };
    let flown = tokio::select! {
        r = run.fly(&altitudes) => r,
        name = interrupts.next() => Err(Stop::Interrupt(name)),
    };
    let (mut interrupts_seen, mut failure) = (0, None);
    match flown {
        Ok(()) => {}
        Err(Stop::Interrupt(name)) => {
            tracing::warn!("{name}: mission aborted; every vehicle returns and lands");
            run.sim.record(run.now(), Record::Abort { why: name.into() });
            interrupts_seen = 1;
        }
        Err(Stop::Fatal(e)) => {
            tracing::error!("fatal: {e}; every vehicle returns and lands");
            run.sim.record(run.now(), Record::Abort { why: e.to_string() });
            failure = Some(e.to_string());
        }
    }
    // The landing on the live view: the mission's last state, the vehicles as they come down.
    let landing_view = options.live.clone().map(|feed| {
        let (fleet, mut frame) = (fleet.clone(), run.live_frame(&fleet.status(), run.now()));
        frame.over = true;
        tokio::spawn(async move {
            loop {
                for (live, s) in frame.vehicles.iter_mut().zip(fleet.status()) {
                    (live.x, live.y, live.up, live.mode) =
                        (s.position.east(), s.position.north(), s.position.up(), s.mode.to_string());
                    live.doing = if s.landed && !s.armed { "down" } else { "landing" }.into();
                }
                feed.publish(frame.clone());
                tokio::time::sleep(super::serve::PERIOD).await;
            }
        })
    });
    let landing = Landing::new(run.airspace.clone(), run.fence, problem.speed, run.link_losses.clone());
    interrupts_seen = bring_down(fleet, &landing, &mut interrupts, interrupts_seen).await;
    // The landing's flights and holds too.
    run.airspace = landing.airspace();
    if let Some(task) = landing_view {
        task.abort();
    }
    let landed = fleet.status().iter().filter(|s| s.landed && !s.armed).count();
    let report = run.report(predicted_makespan, plan_time_ms, interrupts_seen > 0, failure, landed, &monitor);
    let watch = monitor.watch(fleet);
    for v in 0..problem.agents {
        if let Some(t) = watch.down_at_s(v) {
            run.sim.record(t - run.t0, Record::Landed { vehicle: v });
        }
    }
    run.sim.record(run.now(), Record::End { success: report.executed.success });
    run.sim.close_journal();
    Ok(report)
}

/// Warns, before take-off, of the vehicles whose Return may fly home through the fleet's
/// levels ([`climbs_clear`]), and says which parameters would keep every Return above them.
fn warn_of_returns_through_the_fleet(returns: &[Option<ReturnAltitude>], layers: &Layers) {
    let through: Vec<String> = (returns.iter().enumerate())
        .filter(|(_, rtl)| !climbs_clear(**rtl, layers))
        .map(|(v, rtl)| match rtl {
            None => format!("{v}: no RTL_RETURN_ALT"),
            Some(rtl) if rtl.cone => format!("{v}: RTL_CONE_ANG not 0"),
            Some(rtl) => format!("{v}: RTL_RETURN_ALT {} m", rtl.above_home_m),
        })
        .collect();
    if through.is_empty() {
        return;
    }
    tracing::warn!(
        "PX4's Return may fly {} of {} vehicles home through the fleet's levels (vehicle {}): the others move out of its way once they see it leave. With RTL_RETURN_ALT at least {:.1} m and RTL_CONE_ANG 0, or a lower --ceiling-m, every Return climbs where it stops and flies home above the fleet",
        through.len(),
        returns.len(),
        swarm_fleet::some_of(&through),
        layers.top() + SEPARATION.vertical_m,
    );
}

/// Warns, before take-off, of the vehicles whose offboard-loss failsafe fires before the
/// executor takes them for quiet ([`QUIET_AFTER_S`]): should the link be lost, PX4 may fly
/// one off before the others keep clear of its way.
fn warn_of_failsafes_before_quiet(link_losses: &[LinkLoss]) {
    let early: Vec<String> = (link_losses.iter().enumerate())
        .filter(|(_, loss)| loss.offboard_loss_s <= QUIET_AFTER_S)
        .map(|(v, loss)| format!("{v}: COM_OF_LOSS_T {} s", loss.offboard_loss_s))
        .collect();
    if early.is_empty() {
        return;
    }
    tracing::warn!(
        "{} of {} vehicles fail safe within {QUIET_AFTER_S} s of a lost link (vehicle {}), before the executor knows: the others may not be clear of where PX4 flies them. COM_OF_LOSS_T above {QUIET_AFTER_S} s gives them time",
        early.len(),
        link_losses.len(),
        swarm_fleet::some_of(&early),
    );
}

/// The landing of the whole fleet ([`Landing`]) under further interrupts (`seen` so far):
/// the first only marks the mission interrupted, the second hurries the landing, the third
/// sends every vehicle RTL, the fourth stops waiting for them. Returns the interrupts seen.
async fn bring_down(fleet: &Fleet, landing: &Landing, interrupts: &mut Interrupts, mut seen: usize) -> usize {
    {
        // Dropped before the RTL below: that aborts the landing's own tasks.
        let down = landing.run(fleet);
        tokio::pin!(down);
        loop {
            tokio::select! {
                failed = &mut down => {
                    for (v, e) in failed {
                        tracing::warn!(vehicle = v, "not landed at home: {e}");
                    }
                    return seen;
                }
                name = interrupts.next() => {
                    seen += 1;
                    match seen {
                        1 => tracing::warn!("{name}: mission aborted; the landing goes on"),
                        2 => {
                            tracing::warn!("{name} again: landing hurried (vehicles still waiting for a flight home land where they are, through a clear column; a third interrupt sends all RTL)");
                            landing.hurry();
                        }
                        _ => break,
                    }
                }
            }
        }
    }
    tracing::warn!("third interrupt: RTL for every vehicle (a fourth stops waiting for them)");
    tokio::select! {
        _ = fleet.return_all() => {}
        name = interrupts.next() => tracing::warn!("{name}: not waiting for the RTL; exiting"),
    }
    seen
}

impl<'m> Loop<'m> {
    fn now(&self) -> Seconds {
        self.fleet.clock().now_s() - self.t0
    }

    /// Take-off (or, resuming, the take-back), then the loop until every vehicle is home or
    /// lost (or nothing more can happen); the landing follows.
    async fn fly(&mut self, altitudes: &[f64]) -> Result<(), Stop> {
        match self.resume_airborne {
            None => {
                self.fleet.take_off(altitudes).await?;
                self.t0 = self.fleet.clock().now_s();
                for (v, &up) in altitudes.iter().enumerate() {
                    let home = self.home_of(v);
                    self.airspace.hover(v, home.with_up(up), self.t0);
                }
                self.sim.record(0.0, Record::Airborne { unix_ms: unix_ms() });
            }
            Some(airborne_ms) => {
                let since_s = unix_ms().saturating_sub(airborne_ms) as f64 / 1e3;
                self.t0 = self.fleet.clock().now_s() - since_s * self.fleet.clock().speedup();
                self.take_back().await;
            }
        }
        let tick = 1.0 / self.options.tick_hz;
        let mut last_progress = Instant::now();
        let mut next_rate_sample = 0.0;
        let mut woken_for = 0.0;
        loop {
            // Not before the time slept to: the clock's `t0 + wake - t0` can round to just
            // under `wake`, and then the event due at `wake` would not fire, the sleep to it
            // would end at once, and so on (forever where the clock is paused, in lockstep).
            let now = self.now().max(woken_for);
            let status = self.fleet.status();
            // Out of the mission: silent, or no longer in OFFBOARD (a PX4 failsafe such as a
            // low battery, a pilot taking over, or the offboard-loss failsafe after a stall).
            for (v, s) in status.iter().enumerate() {
                if !self.control[v].flown() || !(s.lost || s.mode != FlightMode::Offboard) {
                    continue;
                }
                let held = s.held_after_lapse();
                let why = if s.lost {
                    "lost".to_string()
                } else if held {
                    "lost: held by its offboard-loss failsafe (the executor's setpoints lapsed)".to_string()
                } else {
                    format!("lost: left offboard ({})", s.mode)
                };
                self.control[v] = if s.lost || held { Control::Dropped } else { Control::Out };
                if held {
                    // It holds where it stopped, not on the flight it was cleared for.
                    self.hover_where_it_is(v, s.position, now, "held");
                } else if s.lost && !s.landed {
                    self.silent(v, s, now);
                }
                self.events.extend(self.sim.lose(AgentId(v), now, why));
            }
            for (v, s) in status.iter().enumerate() {
                if matches!(self.control[v], Control::Out) {
                    self.out_of_hands(v, s, now);
                }
            }
            self.keep_clear_of_quiet(&status, now);
            self.rejoin(&status, now).await;
            self.detect_arrivals(&status, now);
            // Each event that frees vehicles is followed by their decisions, as in planning.
            loop {
                self.events.extend(self.sim.advance(now));
                if self.sim.turns().is_empty() {
                    break;
                }
                self.decide(now).await?;
            }
            self.dispatch_new_legs();
            self.clear_flights(now)?;
            self.steer()?;
            if let Some(feed) = &self.options.live {
                feed.publish(self.live_frame(&status, now));
            }
            // Progress for whoever watches, in wall time; the rate samples in mission time, so
            // that a flight in lockstep, over in less than one wall second, has them too.
            if last_progress.elapsed() > Duration::from_secs(2) {
                last_progress = Instant::now();
                progress(&self.sim, now);
            }
            if now >= next_rate_sample {
                next_rate_sample = now + RATE_SAMPLE_S;
                for link in self.fleet.stats().vehicles {
                    if link.setpoint_rate_hz > 0.0 {
                        let (sum, n) = &mut self.rates[link.vehicle];
                        *sum += link.setpoint_rate_hz;
                        *n += 1;
                    }
                }
            }
            // Pending timers of tasks that nobody waits for cannot change anything once every
            // vehicle is home or lost; but one being taken back may fly on (its rejoin undoes
            // a failure its loss made), as after a stall that dropped the whole fleet.
            let all_back = self.sim.agents().iter().all(|a| matches!(a.state, AgentState::Home | AgentState::Lost));
            let taking_back = self.control.iter().any(|c| matches!(c, Control::TakingBack(_)));
            if (self.sim.is_over() || all_back) && !taking_back {
                return Ok(());
            }
            let wake = self.sim.next_event_time().map_or(now + tick, |t| t.min(now + tick));
            self.fleet.clock().sleep_until(self.t0 + wake).await;
            woken_for = wake;
        }
    }

    fn detect_arrivals(&mut self, status: &[VehicleStatus], now: Seconds) {
        for (v, s) in status.iter().enumerate() {
            let Some(Leg { flight: Some(flight), .. }) = self.legs[v] else { continue };
            let leg = self.legs[v].expect("matched");
            if leg.arrived
                || !self.control[v].flown()
                || !matches!(self.sim.agents()[v].state, AgentState::Travelling { .. })
            {
                continue;
            }
            let there = if leg.home {
                // Home: over its home point (the problem's arrival); landing follows.
                s.position.horizontal_distance(leg.to) <= self.options.arrival_radius_m
            } else {
                s.position.distance(flight.end()) <= self.options.arrival_radius_m
            };
            let slow = s.velocity.norm() <= self.options.arrival_speed_mps;
            // Only a vehicle flying our setpoints arrives (a position from the fleet is one its filters believed).
            if there && slow && s.mode == FlightMode::Offboard {
                self.legs[v] = Some(Leg { arrived: true, ..leg });
                self.events.extend(self.sim.arrived(AgentId(v), now));
            }
        }
    }

    /// Lets every free vehicle decide.
    async fn decide(&mut self, now: Seconds) -> Result<(), Stop> {
        while let Some(agent) = self.sim.next_turn() {
            let choice = match (&mut self.follow, &self.options.planner.planner) {
                (Some(follow), _) => follow.decide(&self.sim, agent),
                (None, Planner::Greedy) => Greedy::new().decide(&self.sim, agent),
                (None, Planner::Search) => {
                    let bias = self.replanned(now).await?.bias.clone();
                    Greedy::with_bias(bias).decide(&self.sim, agent)
                }
                // With sampling, vehicles follow the latest plan; where its next task is no
                // longer open, the greedy heuristic fills in (as the planner thread assumes when it
                // weighs that plan against a new one).
                (None, Planner::Onnx(_)) if self.options.planner.samples > 0 => {
                    let plan = self.replanned(now).await?;
                    FollowPlan::new(&plan.outcome.routes, Greedy::new()).decide(&self.sim, agent)
                }
                (None, Planner::Onnx(model)) => learned_choice(model, &self.sim, agent)?,
            };
            self.events.extend(self.sim.apply(agent, choice)?);
        }
        Ok(())
    }

    /// The plan made on the planner thread from the live state at `now`: the latest one if it was
    /// made for `now`, else a new one within the re-plan budget. A plan whose routes are followed
    /// (the learned policy's) stays unless the new one is better from here.
    async fn replanned(&mut self, now: Seconds) -> Result<Arc<Plan>, PlannerError> {
        match &self.replan {
            Some((t, plan)) if *t == now => return Ok(plan.clone()),
            _ => {}
        }
        // In flight, re-plans leave one core to the setpoint streams.
        let threads = self.options.planner.threads.saturating_sub(1).max(1);
        let options = PlanOptions { budget: self.options.replan_budget, threads, ..self.options.planner.clone() };
        let incumbent = match options.planner {
            Planner::Onnx(_) => self.replan.as_ref().map(|(_, plan)| plan.clone()),
            _ => None,
        };
        let plan = self.planner.replan(&mut self.sim, &options, incumbent).await?;
        self.replan = Some((now, plan.clone()));
        Ok(plan)
    }

    /// Gives every vehicle that set off since the last tick (a decision, a follower sent along,
    /// home with nothing open) its leg, to be cleared.
    fn dispatch_new_legs(&mut self) {
        for event in std::mem::take(&mut self.events) {
            let SimEvent::Dispatched { agent: AgentId(v), to, .. } = event else { continue };
            if !self.control[v].flown() {
                continue;
            }
            let leg = match to {
                Choice::Task(k) => Leg::to(self.slot_of(v, k), false),
                Choice::Depot => Leg::to(self.home_of(v), true),
            };
            self.legs[v] = Some(leg);
        }
    }

    /// Asks the airspace to clear every leg that is not yet (at most once per hold step
    /// each): from where its vehicle's last flight ends, in the simulator's travel time; and
    /// parks every vehicle that arrived home below the levels, out of everyone's way until the
    /// landing. A leg refused for [`STUCK_S`] ends the flight (the fleet lands). At most
    /// [`CLEARING_BUDGET`] of wall time per tick, starting where the last tick stopped, so
    /// that the loop (and, in a dry run, the stub beside it) keeps its pace.
    fn clear_flights(&mut self, now: Seconds) -> Result<(), ExecError> {
        let started = Instant::now();
        let n = self.problem.agents;
        for v in (0..n).map(|i| (self.next_to_clear + i) % n) {
            if started.elapsed() > CLEARING_BUDGET {
                self.next_to_clear = v;
                break;
            }
            let Some(leg) = self.legs[v] else { continue };
            let park = (leg.home && leg.arrived && !leg.parked).then_some(self.airspace.park()).flatten();
            if (leg.flight.is_some() && park.is_none()) || !self.control[v].flown() || leg.retry > now {
                continue;
            }
            // Departing one tick from the clock's now, not the tick's: clearing many flights
            // takes time, and a carrot that departed in the past is one the vehicle chases.
            let depart_s = self.fleet.clock().now_s() + 1.0 / self.options.tick_hz;
            let flight = match park {
                Some(up) => self.airspace.clear_vertical(v, up, depart_s),
                None => {
                    let Some(from) = self.airspace.reservation(v).map(|r| r.rest()) else { continue };
                    let duration = from.horizontal_distance(leg.to) / self.problem.speed;
                    self.airspace.clear(v, leg.to, depart_s, duration)
                }
            };
            if let Some(flight) = flight {
                self.send(v, flight)?;
            }
            let leg = match flight {
                Some(_) => Leg { flight, parked: park.is_some(), asked_since: None, ..leg },
                None => Leg { retry: now + RETRY_S, asked_since: leg.asked_since.or(Some(now)), ..leg },
            };
            // Parking is only tidiness: a vehicle home may hover there until the landing.
            if let Some(since) = leg.asked_since.filter(|since| now - since > STUCK_S && park.is_none()) {
                return Err(ExecError::NoClearance { vehicle: v, to: leg.to, waited_s: now - since });
            }
            self.legs[v] = Some(leg);
        }
        Ok(())
    }

    /// Resuming: takes every flying vehicle back into OFFBOARD and gives it a leg from where
    /// it is (see the module docs); the others are out of the mission.
    async fn take_back(&mut self) {
        let taken = self.fleet.take_back_all().await;
        let now = self.now();
        self.sim.record(now, Record::Resumed { unix_ms: unix_ms() });
        let status = self.fleet.status();
        let mut relaunch = Vec::new();
        for (v, taken) in taken.into_iter().enumerate() {
            let agent = &self.sim.agents()[v];
            let (state, task) = (agent.state, agent.task);
            if !self.control[v].flown() || state == AgentState::Lost {
                continue;
            }
            let here = status[v].position;
            let why = match taken {
                Err(e) => Some(format!("lost: not taken back into OFFBOARD ({e})")),
                // Done and down (or landing) at home: nothing lost.
                Ok(false) if state == AgentState::Home => continue,
                Ok(false) => {
                    if self.options.journal.relaunch && status[v].landed && !status[v].armed {
                        relaunch.push(v);
                    }
                    Some("lost: down or landing when the flight was resumed".to_string())
                }
                Ok(true) => {
                    self.hover_where_it_is(v, here, now, "taken back");
                    let leg = match (state, task) {
                        (AgentState::Home, _) => Some(Leg::there(here, true)),
                        (AgentState::Travelling { .. }, None) => Some(Leg::to(self.home_of(v), true)),
                        (AgentState::Travelling { .. }, Some(k)) => Some(Leg::to(self.slot_of(v, k), false)),
                        (AgentState::Waiting { .. } | AgentState::Working { .. }, Some(k)) => {
                            // Credited only while the coalition is really there: one that drifted
                            // off (a failsafe that moved it) left its task. Its level is not
                            // journaled, so only the horizontal distance tells.
                            (here.horizontal_distance(self.slot_of(v, k)) <= self.options.arrival_radius_m)
                                .then(|| Leg::there(here, false))
                        }
                        // Free, its decision still to come: it holds where it is.
                        _ => Some(Leg::there(here, false)),
                    };
                    self.legs[v] = leg;
                    leg.is_none().then(|| "lost: no longer at its task when the flight was resumed".to_string())
                }
            };
            if let Some(why) = why {
                self.control[v] = Control::Out;
                self.events.extend(self.sim.lose(AgentId(v), now, why));
            }
        }
        self.relaunch(relaunch).await;
    }

    /// `--relaunch`: launches `vehicles` (down and out of the mission) again, in parallel;
    /// each that is airborne at its layer rejoins from its home.
    /// Nobody moves meanwhile (the flight loop has not started), so a vehicle whose climb
    /// would pass one hovering over its home below its layer is not launched.
    async fn relaunch(&mut self, vehicles: Vec<usize>) {
        let mut all = tokio::task::JoinSet::new();
        let status = self.fleet.status();
        for v in vehicles {
            let (fleet, altitude) = (self.fleet.clone(), self.options.layers.take_off(v));
            let airborne = status.iter().filter(|s| s.vehicle != v && !s.lost && !s.landed).map(|s| s.position);
            if !column_is_clear(status[v].position, altitude, airborne) {
                tracing::warn!(vehicle = v, "not relaunched: a vehicle hovers over its home below its layer");
                continue;
            }
            all.spawn(async move { (v, fleet.relaunch(v, altitude).await) });
        }
        let mut launched_ok = Vec::new();
        while let Some(joined) = all.join_next().await {
            let Ok((v, launched)) = joined else { continue };
            if let Err(e) = launched {
                tracing::warn!(vehicle = v, "not relaunched: {e}");
                continue;
            }
            launched_ok.push(v);
        }
        // They rejoin now, not at the crash: the events due meanwhile come first (the loss of
        // those that went down, before, kept them from being credited).
        let now = self.now();
        self.events.extend(self.sim.advance(now));
        for v in launched_ok {
            let home = self.home_of(v);
            let at = home.with_up(self.options.layers.take_off(v));
            self.hover_where_it_is(v, at, now, "relaunched");
            self.control[v] = Control::Flown;
            self.legs[v] = Some(Leg::there(at, false));
            self.events.extend(self.sim.rejoin(AgentId(v), now, true));
        }
    }

    /// Vehicles dropped (silent, or held after a lapse of the executor's setpoints) that are
    /// heard, flying and still ours to fly (in OFFBOARD, or in the Hold of PX4's offboard-loss
    /// failsafe; not returning, landing or in a pilot's mode) are taken back into OFFBOARD in
    /// the background; once there they rejoin: free where they are, at their own layer,
    /// deciding next.
    async fn rejoin(&mut self, status: &[VehicleStatus], now: Seconds) {
        for (v, s) in status.iter().enumerate() {
            let ours = matches!(s.mode, FlightMode::Offboard | FlightMode::AutoLoiter);
            if matches!(self.control[v], Control::Dropped) && !s.lost && s.armed && !s.landed && ours {
                tracing::info!(vehicle = v, "heard again, flying: taking it back into OFFBOARD");
                let fleet = self.fleet.clone();
                self.control[v] = Control::TakingBack(tokio::spawn(async move { fleet.take_back(v).await }));
            }
            let Control::TakingBack(handle) = &mut self.control[v] else { continue };
            if !handle.is_finished() {
                continue;
            }
            let taken = handle.await;
            // One try: a vehicle that cannot be taken back stays out.
            self.control[v] = Control::Out;
            match taken {
                Ok(Ok(true)) if !self.fleet.status()[v].lost => {
                    self.control[v] = Control::Flown;
                    let here = self.fleet.status()[v].position;
                    self.hover_where_it_is(v, here, now, "rejoined");
                    self.legs[v] = Some(Leg::there(here, false));
                    self.events.extend(self.sim.rejoin(AgentId(v), now, false));
                }
                Ok(Ok(_)) => tracing::warn!(vehicle = v, "not rejoined: no longer flying or heard"),
                Ok(Err(e)) => tracing::warn!(vehicle = v, "not rejoined: {e}"),
                Err(e) => tracing::error!(vehicle = v, "not rejoined: its take-back task failed: {e}"),
            }
        }
    }

    /// The mission now, for the live view.
    fn live_frame(&self, status: &[VehicleStatus], now: Seconds) -> LiveFrame {
        let tasks = self.sim.tasks();
        let state = |k: usize| match (&tasks[k].start, &tasks[k].finish) {
            (_, Some(_)) => "done",
            (Some(_), None) => "working",
            _ if !tasks[k].committed.is_empty() => "committed",
            _ => "open",
        };
        LiveFrame {
            t: now,
            done: tasks.iter().filter(|t| t.finish.is_some()).count(),
            tasks: (0..tasks.len())
                .map(|k| LiveTask {
                    state: state(k),
                    committed: tasks[k].committed.len(),
                    arrived: tasks[k].arrived.len(),
                })
                .collect(),
            vehicles: status
                .iter()
                .zip(self.sim.agents())
                .map(|(s, a)| LiveVehicle {
                    network: s.network,
                    system_id: s.system_id,
                    x: s.position.east(),
                    y: s.position.north(),
                    up: s.position.up(),
                    mode: s.mode.to_string(),
                    doing: match a.state {
                        AgentState::Free => "deciding",
                        AgentState::Travelling { .. } => "travelling",
                        AgentState::Waiting { .. } => "waiting",
                        AgentState::Working { .. } => "working",
                        AgentState::Home => "home",
                        AgentState::Lost => "lost",
                    }
                    .into(),
                })
                .collect(),
            over: false,
        }
    }

    /// Vehicle `v`'s slot at task `k`: by its place in the commitment order.
    fn slot_of(&self, v: usize, k: TaskId) -> Enu {
        let index = self.sim.tasks()[k.0].committed.iter().position(|&a| a == AgentId(v)).unwrap_or(0);
        let spec = &self.problem.tasks[k.0];
        slot(spec.pos, index, spec.requirement, self.options.slot_spacing_m)
    }

    /// Vehicle `v`'s home (spawn point) in the mission frame; the depot until it reports one.
    fn home_of(&self, v: usize) -> Enu {
        self.fleet.status()[v].home.map_or(self.mission.depot, |h| h.horizontal())
    }

    /// Gives every vehicle its cleared flight (a vehicle home hovers there; waiting and
    /// working vehicles hold at their slot, the flight's end; one whose flight is not cleared
    /// yet keeps hovering where its last one ended), both ends checked against the geofence,
    /// which is a box: the straight flight between them stays inside.
    fn steer(&mut self) -> Result<(), OutsideFence> {
        for v in 0..self.problem.agents {
            let Some(Leg { flight: Some(flight), .. }) = self.legs[v] else { continue };
            if self.control[v].flown() {
                self.send(v, flight)?;
            }
        }
        Ok(())
    }

    /// Vehicle `v` is out of the mission, in PX4's or a pilot's hands: its reservation becomes
    /// where it will fly ([`Airspace::out_of_hands`]), made again when its mode changes and
    /// given up once it is down, and the vehicles in the way stop ([`Loop::stop_for`]). One
    /// that goes silent reserves where PX4 may fly it then ([`Loop::silent`]).
    fn out_of_hands(&mut self, v: usize, s: &VehicleStatus, now: Seconds) {
        if s.lost {
            if !s.landed && self.out_of_hands[v] != Some(farther(s.mode, self.link_losses[v].mode)) {
                self.silent(v, s, now);
            }
            return;
        }
        if s.landed {
            if self.out_of_hands[v].take().is_some() {
                self.airspace.leave(v);
            }
            return;
        }
        if self.out_of_hands[v] == Some(s.mode) {
            return;
        }
        self.out_of_hands[v] = Some(s.mode);
        let (from, stop, home) = (s.position, s.stop_after(0.0), self.home_of(v));
        let in_the_way = self.airspace.out_of_hands(v, s.mode, from, stop, home, self.t0 + now);
        tracing::warn!(
            vehicle = v,
            "out of the mission in {}: the others keep clear of where it flies ({} in the way)",
            s.mode,
            in_the_way.len()
        );
        self.stop_for(v, in_the_way, now);
    }

    /// A vehicle of the mission gone quiet in the air ([`VehicleStatus::quiet`]) may be flown by
    /// its offboard-loss failsafe before it counts as lost: the others keep clear of where PX4
    /// may fly it then besides where it flies now, until it is heard again or lost
    /// ([`Airspace::quiet`]); the vehicles in the way stop ([`Loop::stop_for`]).
    fn keep_clear_of_quiet(&mut self, status: &[VehicleStatus], now: Seconds) {
        for (v, s) in status.iter().enumerate() {
            let quiet = self.control[v].flown() && s.quiet && !s.landed;
            if quiet == self.airspace.has_contingency(v) {
                continue;
            }
            if !quiet {
                self.airspace.contingency(v, None, self.t0 + now);
                if self.control[v].flown() {
                    tracing::info!(vehicle = v, "heard again");
                }
                continue;
            }
            let (mode, in_the_way) = self.airspace.quiet(v, s, self.link_losses[v], self.home_of(v), self.t0 + now);
            tracing::warn!(
                vehicle = v,
                "quiet: until it is heard again, the others keep clear of where PX4 may fly it in {mode} should its link be lost ({} in the way)",
                in_the_way.len()
            );
            self.stop_for(v, in_the_way, now);
        }
    }

    /// Vehicle `v` went silent in the air (`s`: as last heard): it reserves where PX4 may fly
    /// it ([`Airspace::silent`]) until it is heard again or, in Return or Land, until it must
    /// be down, in the landing too; the vehicles in the way stop ([`Loop::stop_for`]).
    fn silent(&mut self, v: usize, s: &VehicleStatus, now: Seconds) {
        let (mode, in_the_way, lapses_in_s) =
            self.airspace.silent(v, s, self.link_losses[v], self.home_of(v), self.t0 + now);
        self.out_of_hands[v] = Some(mode);
        let until = lapses_in_s.map_or("it is heard again".into(), |d| format!("it is heard again or for {d:.0} s"));
        tracing::warn!(
            vehicle = v,
            "silent in the air: the others keep clear of where PX4 may fly it in {mode}, until {until} ({} in the way)",
            in_the_way.len()
        );
        self.stop_for(v, in_the_way, now);
    }

    /// Gets each of `in_the_way` (of vehicle `cause`'s claims) out of it
    /// ([`Airspace::make_way`]): a vehicle of the mission on a flight stops, one still in the
    /// way moves sideways out of it, and either one's leg is cleared again from there.
    fn stop_for(&mut self, cause: usize, in_the_way: Vec<usize>, now: Seconds) {
        let status = self.fleet.status();
        let (control, legs) = (&self.control, &self.legs);
        let mover = |u: usize| {
            control[u].flown().then(|| Mover {
                position: status[u].position,
                stopping_point: status[u].stopping_point(),
                on_a_flight: legs[u].is_some_and(|leg| leg.flight.is_some() && !leg.arrived && !leg.parked),
            })
        };
        for (u, flight) in self.airspace.make_way(cause, in_the_way, &self.fence, mover, self.t0 + now) {
            self.fleet.set_target(u, flight);
            if let Some(leg) = self.legs[u] {
                self.legs[u] = Some(Leg { flight: None, retry: now, ..leg });
            }
        }
    }

    /// Vehicle `v`, back in the mission (`how`), hovers at `at` in the airspace. It is there
    /// already, so a conflict with another reservation is only warned about.
    fn hover_where_it_is(&mut self, v: usize, at: Enu, now: Seconds, how: &str) {
        self.out_of_hands[v] = None;
        for u in self.airspace.hover(v, at, self.t0 + now) {
            tracing::warn!(vehicle = v, "{how} within the separation of vehicle {u}'s reservation");
        }
    }

    /// Gives vehicle `v` its flight, both ends checked against the geofence.
    fn send(&self, v: usize, flight: Carrot) -> Result<(), OutsideFence> {
        for p in [flight.start(), flight.end()] {
            self.fence.check(p)?;
        }
        self.fleet.set_target(v, flight);
        Ok(())
    }

    /// The report once the fleet is down; `failure`: the fatal error that ended the flight.
    fn report(
        &self,
        predicted_makespan: Option<Seconds>,
        plan_time_ms: f64,
        interrupted: bool,
        failure: Option<String>,
        vehicles_landed: usize,
        monitor: &Monitor,
    ) -> ExecReport {
        let ids: Vec<String> = self.mission.tasks.iter().map(|t| t.id.clone()).collect();
        let info = RunInfo {
            policy: self.options.policy_name(),
            mode: mode_name(self.options.planner.mode).into(),
            seed: self.options.planner.seed,
            plan_time_ms,
        };
        let outcome = self.sim.outcome();
        let executed = Report::new(&outcome, &ids, info);
        let ended_early = interrupted || failure.is_some();
        let replayed_makespan = (!ended_early).then_some(&outcome).and_then(|o| {
            let routes = Routes(o.routes.clone());
            let fixed = routes.problem(self.problem);
            let replay = Sim::new(&fixed, Mode::Independent).run(&mut routes.policy()).ok()?;
            replay.success().then_some(replay.makespan)
        });
        let unstaffed_tasks = (0..self.problem.tasks.len())
            .filter(|&k| !ended_early && self.sim.tasks()[k].finish.is_none())
            .map(|k| ids[k].clone())
            .collect();
        let watch = monitor.watch(self.fleet);
        // A vehicle out of the mission (silent, or out of OFFBOARD: a PX4 failsafe, a pilot)
        // that was seen on the ground and disarmed is done, not lost: it landed early.
        let (landed_early, mut lost_vehicles): (Vec<usize>, Vec<usize>) =
            (0..self.problem.agents).filter(|&v| !self.control[v].flown()).partition(|&v| watch.down_at_s(v).is_some());
        // ... and one that went silent in the landing and was not seen down is lost too.
        let status = self.fleet.status();
        lost_vehicles.extend(
            (0..self.problem.agents)
                .filter(|&v| self.control[v].flown() && status[v].lost && watch.down_at_s(v).is_none()),
        );
        lost_vehicles.sort_unstable();
        // The loop also ends with every vehicle home or lost while the simulator still runs
        // a task (its whole coalition lost): not done, so not a success.
        let undone: Vec<&str> =
            (0..ids.len()).filter(|&k| self.sim.tasks()[k].finish.is_none()).map(|k| ids[k].as_str()).collect();
        let unfinished = (!ended_early && !undone.is_empty()).then(|| format!("tasks not done: {}", undone.join(", ")));
        let failure = failure.or(executed.failure.clone()).or(unfinished).map(|mut f| {
            if !lost_vehicles.is_empty() {
                f += &format!(" (lost vehicles: {lost_vehicles:?})");
            }
            if !landed_early.is_empty() {
                f += &format!(" (landed early: {landed_early:?})");
            }
            f
        });
        // Every vehicle that is not lost came down; then the last of them did so at...
        let down: Option<Vec<Seconds>> =
            (0..self.problem.agents).filter(|v| !lost_vehicles.contains(v)).map(|v| watch.down_at_s(v)).collect();
        let all_landed_s = down.and_then(|d| d.into_iter().reduce(f64::max)).map(|t| t - self.t0);
        let max_gap_s = self.fleet.stats().vehicles.iter().map(|l| l.max_setpoint_gap_s).fold(0.0, f64::max);
        ExecReport {
            executed: Report {
                success: executed.success && !ended_early && undone.is_empty(),
                makespan: executed.makespan.filter(|_| !ended_early && undone.is_empty()),
                failure,
                ..executed
            },
            predicted_makespan,
            replayed_makespan,
            timeline: self.sim.timeline(),
            min_separation_m: watch.min_separation_m(),
            closest_approach: watch.closest().map(|c| ClosestApproach {
                distance_m: c.distance_m,
                t: c.at_s - self.t0,
                vehicles: c.vehicles,
                x: c.position.east(),
                y: c.position.north(),
                up: c.position.up(),
            }),
            tracks: (0..self.problem.agents)
                .map(|v| {
                    watch
                        .track(v)
                        .iter()
                        .map(|p| [p.at_s - self.t0, p.position.east(), p.position.north(), p.position.up()])
                        .collect()
                })
                .collect(),
            lost_vehicles,
            landed_early,
            unstaffed_tasks,
            all_landed_s,
            vehicles_landed,
            setpoint_rate_hz: self.rates.iter().map(|&(sum, n)| (n > 0).then(|| sum / n as f64)).collect(),
            max_setpoint_gap_ms: max_gap_s * 1e3,
            holds: self.airspace.holds(),
            spoofed_frames: self.fleet.stats().vehicles.iter().map(|l| l.spoofed).collect(),
            interrupted,
        }
    }
}

fn progress(sim: &Sim<'_>, now: Seconds) {
    let done = sim.tasks().iter().filter(|t| t.finish.is_some()).count();
    let count = |f: fn(&AgentState) -> bool| sim.agents().iter().filter(|a| f(&a.state)).count();
    eprintln!(
        "t={now:>7.1}s  tasks {done}/{}  travelling {}  waiting {}  working {}  home {}",
        sim.tasks().len(),
        count(|s| matches!(s, AgentState::Travelling { .. })),
        count(|s| matches!(s, AgentState::Waiting { .. })),
        count(|s| matches!(s, AgentState::Working { .. })),
        count(|s| matches!(s, AgentState::Home | AgentState::Lost)),
    );
}
