//! The live view of a flight (`--serve ADDR`): the page and the frames it is updated with.
//!
//! A [`Frame`] is the mission at one instant: every vehicle (position, mode, what it does) and
//! every task (open, committed, working, done; committed and arrived members against its
//! requirement), with the progress. The flight loop makes one per tick; the server
//! (`crate::exec::serve`) sends the latest over server-sent events. The page ([`page`]) is the
//! map of the report (north up, metres, scale bar) with a marker per vehicle, the task and
//! vehicle tables, and a short inline script that applies each frame to them; it draws the
//! frame current when it was requested first, so it shows the flight even before the first
//! event. No external asset, as the report.
use super::map::{canvas, depot, scale_bar, task_marker, Frame as MapFrame, MARGIN};
use super::page::CSS;
use super::{task_colour, vehicle_colour};
use maud::{html, PreEscaped, DOCTYPE};
use serde::Serialize;
use svg::node::element::{Circle, Group, Title};
use svg::Node;
use swarm_geo::Enu;
use swarm_mission::Mission;
use swarm_px4::{Layout, NetworkId};

/// The mission at one instant.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Frame {
    /// Mission time, s.
    pub t: f64,
    pub done: usize,
    pub tasks: Vec<LiveTask>,
    pub vehicles: Vec<LiveVehicle>,
    /// The flight is over (the fleet is landing or down).
    pub over: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct LiveTask {
    /// `open`, `committed`, `working` or `done`.
    pub state: &'static str,
    pub committed: usize,
    pub arrived: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct LiveVehicle {
    /// Its MAVLink network and system id there.
    pub network: NetworkId,
    pub system_id: u8,
    /// Mission frame, m.
    pub x: f64,
    pub y: f64,
    pub up: f64,
    /// PX4's flight mode.
    pub mode: String,
    /// What the mission has it do: `travelling`, `waiting`, `working`, `home`, `lost`, ….
    pub doing: String,
}

const LIVE_CSS: &str = r#"
.vehicle circle { stroke: #fff; stroke-width: 1.5; } .vehicle.lost circle { fill: #b00020; }
.task.open circle { fill-opacity: .6; } .task.working circle { stroke: #1b7f3b; stroke-width: 3; }
.task.done circle { fill-opacity: .15; stroke: #999; }
"#;

/// Applies a frame to the page: vehicle markers and rows, task classes and counts, progress.
const SCRIPT: &str = r#"
function apply(f) {
  document.getElementById("progress").textContent =
    `t = ${f.t.toFixed(1)} s, ${f.done}/${f.tasks.length} tasks done` + (f.over ? ", landing" : "");
  f.vehicles.forEach((v, i) => {
    const [x, y] = px(v.x, v.y);
    const c = document.querySelector(`#vehicle-${i} circle`);
    c.setAttribute("cx", x.toFixed(1)); c.setAttribute("cy", y.toFixed(1));
    document.getElementById(`vehicle-${i}`).setAttribute("class", `vehicle ${v.doing}`);
    const row = document.getElementById(`vehicle-row-${i}`);
    row.cells[1].textContent = v.doing; row.cells[2].textContent = v.mode;
    row.cells[3].textContent = `${v.x.toFixed(1)}, ${v.y.toFixed(1)}, ${v.up.toFixed(1)}`;
  });
  f.tasks.forEach((t, k) => {
    document.getElementById(`task-${k}`).setAttribute("class", `task ${t.state}`);
    const row = document.getElementById(`task-row-${k}`);
    row.cells[1].textContent = t.state; row.cells[2].textContent = `${t.arrived}/${t.committed}`;
  });
}
apply(JSON.parse(document.getElementById("first-frame").textContent));
new EventSource("events").onmessage = (e) => apply(JSON.parse(e.data));
"#;

/// The live page of `mission`, its vehicles named by index and by (network, system id) of
/// `layout`, showing `first` until the first event arrives.
pub fn page(mission: &Mission, layout: Layout, first: &Frame) -> String {
    let frame = MapFrame::of(mission);
    let n = mission.fleet.size;
    let name = mission.name.as_deref().unwrap_or("mission");
    // The script's mission-frame → drawing conversion, the map's own.
    let projection = format!(
        "const px = (x, y) => [{MARGIN} + (x - {}) * {}, {MARGIN} + ({} - y) * {}];",
        frame.min.east(),
        frame.px_per_m,
        frame.max_y,
        frame.px_per_m
    );
    let first_json = serde_json::to_string(first).expect("frames serialise").replace("</", "<\\/");
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                title { "swarm-exec live: " (name) }
                style { (PreEscaped(CSS)) (PreEscaped(LIVE_CSS)) }
            }
            body {
                h1 { "Live: " (name) }
                div.sub id="progress" { "waiting for the first frame" }
                div.side {
                    (PreEscaped(map_svg(mission, layout, &frame, first)))
                    div.scroll {
                        table {
                            thead { tr { th.l { "task" } th.l { "state" } th { "arrived/committed" } th { "needs" } } }
                            tbody {
                                @for (k, task) in mission.tasks.iter().enumerate() {
                                    tr id={"task-row-" (k)} {
                                        td.l { span.swatch style={"background:" (task_colour(k))} {} " " (task.id) }
                                        td.l { "open" } td { "0/0" } td { (task.requirement) }
                                    }
                                }
                            }
                        }
                    }
                    div.scroll {
                        table {
                            thead { tr { th.l { "vehicle" } th.l { "doing" } th.l { "mode" } th { "x, y, up (m)" } } }
                            tbody {
                                @for v in 0..n {
                                    tr id={"vehicle-row-" (v)} {
                                        td.l { span.swatch style={"background:" (vehicle_colour(v, n))} {} " " (v) " (" (layout.addr(v)) ")" }
                                        td.l {} td.l {} td {}
                                    }
                                }
                            }
                        }
                    }
                }
                script type="application/json" id="first-frame" { (PreEscaped(first_json)) }
                script { (PreEscaped(projection)) (PreEscaped(SCRIPT)) }
            }
        }
    }
    .into_string()
}

/// The map with the depot, the tasks and a marker per vehicle (ids `task-K`, `vehicle-V`).
fn map_svg(mission: &Mission, layout: Layout, frame: &MapFrame, first: &Frame) -> String {
    let n = mission.fleet.size;
    let mut svg = canvas();
    svg.append(depot(frame, mission));
    let mut tasks = Group::new().set("class", "tasks");
    for (k, task) in mission.tasks.iter().enumerate() {
        let hover = format!("{}: needs {} for {:.1} s", task.id, task.requirement, task.duration_s);
        tasks.append(task_marker(frame, k, task, "task open", hover));
    }
    svg.append(tasks);
    let mut vehicles = Group::new().set("class", "vehicles");
    for v in 0..n {
        let (x, y) = first.vehicles.get(v).map_or(frame.px(mission.depot), |s| frame.px(Enu::ground(s.x, s.y)));
        vehicles.append(
            Group::new()
                .set("id", format!("vehicle-{v}"))
                .set("class", "vehicle")
                .add(Circle::new().set("cx", x).set("cy", y).set("r", 5).set("fill", vehicle_colour(v, n)))
                .add(Title::new(format!("vehicle {v} ({})", layout.addr(v)))),
        );
    }
    svg.append(vehicles);
    svg.append(scale_bar(frame));
    svg.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vehicles_are_named_by_network_and_system_id() {
        let mission = swarm_mission::parse(include_str!("../../mission/small.json")).unwrap();
        let html = page(&mission, Layout::new(3, 2).unwrap(), &Frame::default());
        for name in ["0 (network 0 sysid 1)", "1 (network 0 sysid 2)", "2 (network 1 sysid 1)"] {
            assert!(html.contains(name), "no {name:?}");
        }
        assert!(html.contains("vehicle 2 (network 1 sysid 1)"), "the map's hover text");
    }
}
