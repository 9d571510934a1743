//! The map: the mission frame in metres, north up, with a scale bar; the depot, each task as a
//! circle sized by its requirement and labelled with its id (coalition and times on hover),
//! each vehicle's route in its own colour and, for flights, its track from telemetry (dashed)
//! and a ring where two vehicles came closest.
use super::input::ReportView;
use super::{nice_step, seconds, task_colour, vehicle_colour};
use svg::node::element::{Circle, Element, Group, Line, Polyline, Rectangle, Text, Title};
use svg::Node;
use swarm_geo::Enu;
use swarm_mission::{Mission, Task};

/// Drawing width and height of the map, px.
const SIZE: f64 = 640.0;
pub(super) const MARGIN: f64 = 30.0;
/// Room on the right for the labels of the easternmost tasks, px.
const LABELS: f64 = 80.0;

/// Mission frame to drawing: x east to the right, y north up.
pub(super) struct Frame {
    pub min: Enu,
    pub max_y: f64,
    pub px_per_m: f64,
}

impl Frame {
    /// The frame that fits the depot and every task of `mission`.
    pub fn of(mission: &Mission) -> Frame {
        let points: Vec<Enu> = std::iter::once(mission.depot).chain(mission.tasks.iter().map(|t| t.pos)).collect();
        Frame::around(&points)
    }

    fn around(points: &[Enu]) -> Frame {
        let fold = |f: fn(f64, f64) -> f64, init: f64, c: fn(&Enu) -> f64| points.iter().map(c).fold(init, f);
        let min =
            Enu::ground(fold(f64::min, f64::INFINITY, |p| p.east()), fold(f64::min, f64::INFINITY, |p| p.north()));
        let max = Enu::ground(
            fold(f64::max, f64::NEG_INFINITY, |p| p.east()),
            fold(f64::max, f64::NEG_INFINITY, |p| p.north()),
        );
        let extent = (max.east() - min.east()).max(max.north() - min.north());
        let px_per_m = if extent > 0.0 { (SIZE - MARGIN - LABELS) / extent } else { 1.0 };
        Frame { min, max_y: max.north(), px_per_m }
    }

    pub fn px(&self, p: Enu) -> (f64, f64) {
        (MARGIN + (p.east() - self.min.east()) * self.px_per_m, MARGIN + (self.max_y - p.north()) * self.px_per_m)
    }

    /// An SVG `points` list of the drawing positions of `points`.
    fn points(&self, points: impl Iterator<Item = Enu>) -> String {
        points.map(|p| self.px(p)).map(|(x, y)| format!("{x:.1},{y:.1}")).collect::<Vec<_>>().join(" ")
    }
}

/// The radius of a task needing `requirement` vehicles: the area grows with it.
fn radius(requirement: usize) -> f64 {
    4.0 + 3.0 * (requirement as f64).sqrt()
}

pub fn map(mission: &Mission, report: &ReportView, routes: &[Vec<usize>]) -> String {
    let frame = Frame::of(mission);
    let n = mission.fleet.size;
    let mut svg = canvas();

    let mut lines = Group::new().set("class", "routes");
    for (v, route) in routes.iter().enumerate().filter(|(_, r)| !r.is_empty()) {
        let stops =
            std::iter::once(mission.depot).chain(route.iter().map(|&k| mission.tasks[k].pos)).chain([mission.depot]);
        let ids: Vec<&str> = route.iter().map(|&k| mission.tasks[k].id.as_str()).collect();
        lines.append(
            Polyline::new()
                .set("points", frame.points(stops))
                .set("id", format!("route-{v}"))
                .set("class", "route")
                .set("stroke", vehicle_colour(v, n))
                .add(Title::new(format!("vehicle {v}: depot → {} → depot", ids.join(" → ")))),
        );
    }
    svg.append(lines);

    // Flights: where each vehicle went (telemetry), and where two came closest.
    let mut tracks = Group::new().set("class", "tracks");
    for (v, track) in report.flight.tracks.iter().enumerate().filter(|(_, t)| t.len() > 1) {
        tracks.append(
            Polyline::new()
                .set("points", frame.points(track.iter().map(|&[_, x, y, _]| Enu::ground(x, y))))
                .set("id", format!("track-{v}"))
                .set("class", "track")
                .set("stroke", vehicle_colour(v, n))
                .add(Title::new(format!("vehicle {v}: flown ({} points from telemetry)", track.len()))),
        );
    }
    svg.append(tracks);
    if let Some(c) = report.flight.closest_approach {
        let (x, y) = frame.px(Enu::ground(c.x, c.y));
        svg.append(
            Group::new()
                .set("id", "closest-approach")
                .set("class", "closest")
                .add(Circle::new().set("cx", x).set("cy", y).set("r", 9))
                .add(Title::new(format!(
                    "closest approach: vehicles {} and {}, {:.2} m apart at {:.1} s",
                    c.vehicles[0], c.vehicles[1], c.distance_m, c.t
                ))),
        );
    }

    svg.append(depot(&frame, mission));

    let mut tasks = Group::new().set("class", "tasks");
    for (k, (task, row)) in mission.tasks.iter().zip(&report.tasks).enumerate() {
        let coalition: Vec<String> = row.members.iter().map(|m| m.to_string()).collect();
        let hover = format!(
            "{}: needs {} for {:.1} s at ({:.1}, {:.1}) m; coalition [{}]; start {}, finish {}",
            task.id,
            task.requirement,
            task.duration_s,
            task.pos.east(),
            task.pos.north(),
            coalition.join(", "),
            seconds(row.start),
            seconds(row.finish)
        );
        let class = if row.finish.is_some() { "task done" } else { "task undone" };
        tasks.append(task_marker(&frame, k, task, class, hover));
    }
    svg.append(tasks);
    svg.append(scale_bar(&frame));
    svg.append(
        Group::new()
            .set("class", "north")
            .add(Line::new().set("x1", SIZE - 20.0).set("y1", 40).set("x2", SIZE - 20.0).set("y2", 14))
            .add(Text::new("N").set("x", SIZE - 24.0).set("y", 54)),
    );
    svg.to_string()
}

/// The map's drawing: an empty square with its background.
pub(super) fn canvas() -> Element {
    let mut svg = Element::new("svg");
    svg.assign("viewBox", format!("0 0 {SIZE} {SIZE}"));
    svg.assign("width", SIZE);
    svg.assign("height", SIZE);
    svg.assign("class", "map");
    svg.assign("role", "img");
    svg.append(Rectangle::new().set("width", SIZE).set("height", SIZE).set("class", "map-bg"));
    svg
}

/// The depot: a black square, labelled (id `depot`).
pub(super) fn depot(frame: &Frame, mission: &Mission) -> Group {
    let (dx, dy) = frame.px(mission.depot);
    Group::new()
        .set("id", "depot")
        .set("class", "depot")
        .add(Rectangle::new().set("x", dx - 7.0).set("y", dy - 7.0).set("width", 14).set("height", 14))
        .add(Text::new("depot").set("x", dx + 10.0).set("y", dy + 4.0))
        .add(Title::new(format!("depot at ({:.1}, {:.1}) m", mission.depot.east(), mission.depot.north())))
}

/// Task `k`: a circle sized by its requirement, in the task's colour, labelled with its id
/// (id `task-K`), `hover` on hover.
pub(super) fn task_marker(frame: &Frame, k: usize, task: &Task, class: &str, hover: String) -> Group {
    let (x, y) = frame.px(task.pos);
    let r = radius(task.requirement);
    Group::new()
        .set("id", format!("task-{k}"))
        .set("class", class)
        .add(Circle::new().set("cx", x).set("cy", y).set("r", r).set("fill", task_colour(k)))
        .add(Text::new(task.id.clone()).set("x", x + r + 2.0).set("y", y + 4.0))
        .add(Title::new(hover))
}

/// A bar of a round length near a fifth of the drawing, bottom left.
pub(super) fn scale_bar(frame: &Frame) -> Group {
    let metres = nice_step((SIZE - MARGIN - LABELS) / frame.px_per_m / 5.0);
    let length = metres * frame.px_per_m;
    let (x, y) = (MARGIN, SIZE - 14.0);
    Group::new()
        .set("class", "scale-bar")
        .add(Line::new().set("x1", x).set("y1", y).set("x2", x + length).set("y2", y))
        .add(Line::new().set("x1", x).set("y1", y - 5.0).set("x2", x).set("y2", y))
        .add(Line::new().set("x1", x + length).set("y1", y - 5.0).set("x2", x + length).set("y2", y))
        .add(Text::new(format!("{} m", trim(metres))).set("x", x + length + 6.0).set("y", y + 4.0))
}

/// A round number without trailing zeros (0.2, 50, 1000).
fn trim(v: f64) -> String {
    let s = format!("{v:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}
