//! The page: summary figures, the map beside the task table, the vehicles, the Gantt chart(s)
//! and, for flights, what went wrong and the timeline; styles inline, no script, no external
//! asset (hover text is SVG `<title>`).
use super::input::ReportView;
use super::schedule::Schedule;
use super::{gantt::gantt, map::map, seconds, vehicle_colour};
use maud::{html, Markup, PreEscaped, DOCTYPE};
use swarm_geo::{Enu, LocalFrame};
use swarm_mission::Mission;

/// Everything the page shows.
pub struct View<'a> {
    pub mission: &'a Mission,
    pub report: &'a ReportView,
    /// Per vehicle, the task indices of its route.
    pub routes: Vec<Vec<usize>>,
    /// The simulator's schedule for the report's routes.
    pub simulated: Schedule,
    /// The simulator gives the report's task times (false where the report's run had
    /// abandonments or was flown).
    pub simulated_matches: bool,
    /// Per vehicle, the distance of its route in the simulator, m.
    pub travelled: Vec<f64>,
    /// For flights: the schedule the timeline records.
    pub executed: Option<Schedule>,
}

pub(super) const CSS: &str = r#"
body { font: 14px/1.4 system-ui, sans-serif; margin: 16px 24px; color: #222; background: #fff; }
h1 { font-size: 22px; margin: 0 0 4px; } h2 { font-size: 17px; margin: 22px 0 8px; }
.sub { color: #666; margin-bottom: 12px; }
.summary { display: flex; flex-wrap: wrap; gap: 8px; }
.figure { border: 1px solid #ddd; border-radius: 6px; padding: 6px 12px; min-width: 120px; }
.figure b { display: block; font-size: 18px; } .figure span { color: #666; font-size: 12px; }
.fail { color: #b00020; } .ok { color: #1b7f3b; }
.side { display: flex; gap: 20px; align-items: flex-start; flex-wrap: wrap; }
.scroll { max-height: 640px; overflow: auto; }
table { border-collapse: collapse; font-size: 12px; }
th, td { border-bottom: 1px solid #eee; padding: 2px 6px; text-align: right; white-space: nowrap; }
th { background: #f4f4f4; position: sticky; top: 0; } td.l, th.l { text-align: left; }
.swatch { display: inline-block; width: 12px; height: 12px; border-radius: 2px; vertical-align: middle; }
svg text { font: 11px system-ui, sans-serif; fill: #222; }
.map-bg { fill: #fbfbf8; stroke: #ccc; }
.route { fill: none; stroke-width: 2; stroke-opacity: .75; stroke-linejoin: round; }
.track { fill: none; stroke-width: 1.2; stroke-dasharray: 4 3; stroke-opacity: .9; }
.closest circle { fill: none; stroke: #b00020; stroke-width: 2.5; }
.task circle { stroke: #333; stroke-width: 1; } .task.undone circle { stroke: #b00020; stroke-width: 2.5; stroke-dasharray: 3 2; }
.depot rect { fill: #222; } .depot text { font-weight: bold; }
.scale-bar line, .north line { stroke: #222; stroke-width: 2; } .north text { font-weight: bold; }
.axis line { stroke: #e4e4e4; } .axis text { fill: #777; text-anchor: middle; }
.bar.wait { fill-opacity: .35; stroke: #555; stroke-width: .5; } .bar.travel { fill-opacity: .8; }
.bar.work { stroke: #333; stroke-width: .5; }
.makespan line { stroke: #b00020; stroke-width: 1.5; stroke-dasharray: 5 3; } .makespan text { fill: #b00020; text-anchor: end; }
.gantt-row.lost > text { fill: #b00020; } .lost-mark { fill: #b00020; font-size: 14px; font-weight: bold; }
.legend span { margin-right: 14px; }
details { margin-top: 8px; }
"#;

pub fn page(view: &View<'_>) -> String {
    let mission = view.mission;
    let report = view.report;
    let name = mission.name.clone().unwrap_or_else(|| "(unnamed mission)".into());
    let kind = if report.is_flight() { "flight report" } else { "plan report" };
    let markup = html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { "swarm-exec: " (name) }
                style { (PreEscaped(CSS)) }
            }
            body {
                h1 { "Mission " (name) }
                div.sub {
                    (kind) ": " (mission.fleet.size) " vehicles, " (mission.tasks.len()) " tasks, policy "
                    (report.policy) " (" (report.mode) ")"
                }
                (summary(view))
                h2 { "Map" }
                div.side {
                    div { (PreEscaped(map(mission, report, &view.routes))) }
                    div.scroll { (task_table(view)) }
                }
                h2 { "Vehicles" }
                (vehicle_table(view))
                (schedules(view))
                @if report.is_flight() { (flight(view)) }
            }
        }
    };
    markup.into_string()
}

fn figure(label: &str, value: String) -> Markup {
    html! { div.figure { b { (value) } span { (label) } } }
}

fn summary(view: &View<'_>) -> Markup {
    let r = view.report;
    let f = &r.flight;
    html! {
        div.summary {
            div.figure {
                @if r.success { b.ok { "success" } } @else { b.fail { "failed" } }
                span { (r.failure.as_deref().unwrap_or("outcome")) }
            }
            (figure("makespan", seconds(r.makespan)))
            (figure("average wait", format!("{:.1} s", r.average_waiting_time)))
            (figure("travel distance", format!("{:.0} m", r.total_travel_distance)))
            (figure("plan time", format!("{:.1} ms", r.plan_time_ms)))
            (figure("policy and mode", format!("{} / {}", r.policy, r.mode)))
            @if r.is_flight() {
                (figure("predicted makespan", seconds(f.predicted_makespan)))
                (figure("simulator on the flown routes", seconds(f.replayed_makespan)))
                (figure("all landed", seconds(f.all_landed_s)))
                (figure("minimum separation", f.min_separation_m.map_or("–".into(), |d| format!("{d:.2} m"))))
                @if let Some(c) = f.closest_approach {
                    (figure("closest pair (telemetry)", format!("{} & {} at {:.1} s", c.vehicles[0], c.vehicles[1], c.t)))
                }
                (figure("lost vehicles", f.lost_vehicles.len().to_string()))
                (figure("landed early", f.landed_early.len().to_string()))
                (figure("unstaffed tasks", f.unstaffed_tasks.len().to_string()))
                @if f.interrupted { div.figure { b.fail { "interrupted" } span { "the flight was stopped" } } }
            }
        }
    }
}

fn lat_lon(mission: &Mission, p: Enu) -> Option<(f64, f64)> {
    mission.origin.map(|o| {
        let g = LocalFrame::new(o).to_geodetic(p.horizontal());
        (g.lat_deg, g.lon_deg)
    })
}

fn task_table(view: &View<'_>) -> Markup {
    let mission = view.mission;
    let geo = mission.origin.is_some();
    let depot = lat_lon(mission, mission.depot);
    html! {
        table.tasks {
            thead { tr {
                th.l { "task" } th { "needs" } th { "work s" } th { "x m" } th { "y m" }
                @if geo { th { "lat" } th { "lon" } }
                th.l { "coalition" } th { "start" } th { "finish" }
            } }
            tbody {
                tr.depot-row {
                    td.l { b { "depot" } } td {} td {}
                    td { (format!("{:.1}", mission.depot.east())) } td { (format!("{:.1}", mission.depot.north())) }
                    @if let Some((lat, lon)) = depot { td { (format!("{lat:.6}")) } td { (format!("{lon:.6}")) } }
                    td {} td {} td {}
                }
                @for (k, (task, row)) in mission.tasks.iter().zip(&view.report.tasks).enumerate() {
                    tr.task-row id=(format!("task-row-{k}")) {
                        td.l { span.swatch style=(format!("background:{}", super::task_colour(k))) {} " " (task.id) }
                        td { (task.requirement) } td { (format!("{:.1}", task.duration_s)) }
                        td { (format!("{:.1}", task.pos.east())) } td { (format!("{:.1}", task.pos.north())) }
                        @if let Some((lat, lon)) = lat_lon(mission, task.pos) { td { (format!("{lat:.6}")) } td { (format!("{lon:.6}")) } }
                        td.l { (row.members.iter().map(|m| m.to_string()).collect::<Vec<_>>().join(", ")) }
                        td { (seconds(row.start)) } td { (seconds(row.finish)) }
                    }
                }
            }
        }
    }
}

fn vehicle_table(view: &View<'_>) -> Markup {
    let n = view.mission.fleet.size;
    let lost = &view.report.flight.lost_vehicles;
    html! {
        table.vehicles {
            thead { tr { th.l { "vehicle" } th { "tasks" } th { "distance m" } th.l { "route" } } }
            tbody {
                @for (v, route) in view.routes.iter().enumerate() {
                    tr.vehicle id=(format!("vehicle-{v}")) {
                        td.l {
                            span.swatch style=(format!("background:{}", vehicle_colour(v, n))) {} " " (v)
                            @if lost.contains(&v) { " " span.fail { "lost" } }
                        }
                        td { (route.len()) }
                        td { (format!("{:.0}", view.travelled.get(v).copied().unwrap_or(0.0))) }
                        td.l { (route.iter().map(|&k| view.mission.tasks[k].id.as_str()).collect::<Vec<_>>().join(" → ")) }
                    }
                }
            }
        }
    }
}

fn schedules(view: &View<'_>) -> Markup {
    let ids: Vec<String> = view.mission.tasks.iter().map(|t| t.id.clone()).collect();
    let horizon = view.executed.as_ref().map_or(0.0, Schedule::end).max(view.simulated.end());
    html! {
        h2 { "Schedule" }
        div.legend {
            span { "thin bar: travel (grey: home)" } span { "pale bar: waiting for the coalition" }
            span { "full bar: work" } span { "colour: the task" } span.fail { "dashed line: makespan" }
        }
        @if let Some(executed) = &view.executed {
            h2 { "Executed (from the flight's timeline)" }
            (PreEscaped(gantt(executed, &ids, horizon, "flight")))
            h2 { "Simulated on the flown routes" }
        } @else if !view.simulated_matches {
            p.fail { "The simulator on these routes differs from the report's task times (the planned run had abandonments): shown is the simulator's schedule for the routes." }
        }
        (PreEscaped(gantt(&view.simulated, &ids, horizon, "plan")))
    }
}

fn flight(view: &View<'_>) -> Markup {
    let f = &view.report.flight;
    let list = |v: &[String]| if v.is_empty() { "none".to_string() } else { v.join(", ") };
    let names = |v: &[usize]| v.iter().map(|v| v.to_string()).collect::<Vec<_>>();
    let (lost, early) = (names(&f.lost_vehicles), names(&f.landed_early));
    html! {
        h2 { "Faults" }
        p {
            "Lost vehicles: " (list(&lost)) ". Landed early (out of the mission, down and disarmed): " (list(&early))
            ". Unstaffed tasks: " (list(&f.unstaffed_tasks)) "."
        }
        h2 { "Timeline" }
        details open {
            summary { (f.timeline.as_ref().map_or(0, Vec::len)) " events" }
            table.timeline {
                thead { tr { th { "t s" } th { "vehicle" } th.l { "event" } th.l { "task" } } }
                tbody {
                    @for e in f.timeline.iter().flatten() {
                        tr {
                            td { (format!("{:.1}", e.t)) }
                            td { (e.vehicle.map_or(String::new(), |v| v.to_string())) }
                            td.l { (e.event) }
                            td.l { (e.task.as_deref().unwrap_or("")) }
                        }
                    }
                }
            }
        }
    }
}
