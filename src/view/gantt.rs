//! The Gantt chart: one row per vehicle, bars for travel (thin), waiting (pale) and work (full),
//! coloured by task, the makespan marked, lost vehicles crossed out at the time they were lost.
use super::schedule::{Activity, Schedule};
use super::{nice_step, task_colour};
use svg::node::element::{Element, Group, Line, Rectangle, Text, Title};
use svg::Node;

const LABEL: f64 = 90.0;
const WIDTH: f64 = 1000.0;
const ROW: f64 = 18.0;
const AXIS: f64 = 22.0;
/// The colour of the flight home, which has no task.
const HOME: &str = "#8c8c8c";

/// A chart of `schedule` on a time axis from 0 to `horizon`; element ids start with `prefix`.
pub fn gantt(schedule: &Schedule, ids: &[String], horizon: f64, prefix: &str) -> String {
    let rows = schedule.vehicles.len();
    let height = AXIS + ROW * rows as f64 + 8.0;
    let span = WIDTH - LABEL - 16.0;
    let horizon = if horizon > 0.0 { horizon } else { 1.0 };
    let x = |t: f64| LABEL + t / horizon * span;
    let mut svg = Element::new("svg");
    svg.assign("viewBox", format!("0 0 {WIDTH} {height}"));
    svg.assign("width", WIDTH);
    svg.assign("height", height);
    svg.assign("class", "gantt");
    svg.assign("id", format!("{prefix}-gantt"));

    let step = nice_step(horizon / 10.0);
    let mut axis = Group::new().set("class", "axis");
    for i in 0..=((horizon / step).floor() as usize) {
        let t = i as f64 * step;
        axis.append(Line::new().set("x1", x(t)).set("x2", x(t)).set("y1", AXIS - 4.0).set("y2", height - 8.0));
        axis.append(Text::new(format!("{t} s")).set("x", x(t)).set("y", AXIS - 8.0));
    }
    svg.append(axis);

    for (v, intervals) in schedule.vehicles.iter().enumerate() {
        let top = AXIS + ROW * v as f64;
        let lost = schedule.lost.get(v).copied().flatten();
        let label = if lost.is_some() { format!("vehicle {v} (lost)") } else { format!("vehicle {v}") };
        let mut row = Group::new()
            .set("class", if lost.is_some() { "gantt-row lost" } else { "gantt-row" })
            .set("id", format!("{prefix}-vehicle-{v}"))
            .add(Text::new(label).set("x", 4).set("y", top + ROW * 0.7));
        for i in intervals {
            let (inset, class) = match i.activity {
                Activity::Travel => (6.0, "bar travel"),
                Activity::Wait => (2.0, "bar wait"),
                Activity::Work => (2.0, "bar work"),
            };
            let what = match (i.activity, i.task) {
                (Activity::Travel, None) => "travel home".to_string(),
                (Activity::Travel, Some(k)) => format!("travel to {}", ids[k]),
                (a, Some(k)) => format!("{} at {}", a.name(), ids[k]),
                (a, None) => a.name().to_string(),
            };
            row.append(
                Rectangle::new()
                    .set("class", class)
                    .set("x", x(i.from))
                    .set("y", top + inset)
                    .set("width", (x(i.to) - x(i.from)).max(0.5))
                    .set("height", ROW - 2.0 * inset)
                    .set("fill", i.task.map_or(HOME.to_string(), task_colour))
                    .add(Title::new(format!("vehicle {v}: {what}, {:.1}–{:.1} s", i.from, i.to))),
            );
        }
        if let Some(t) = lost {
            row.append(
                Text::new("✕")
                    .set("class", "lost-mark")
                    .set("x", x(t) - 5.0)
                    .set("y", top + ROW * 0.75)
                    .add(Title::new(format!("vehicle {v} lost at {t:.1} s"))),
            );
        }
        svg.append(row);
    }

    if let Some(m) = schedule.makespan {
        svg.append(
            Group::new()
                .set("class", "makespan")
                .add(Line::new().set("x1", x(m)).set("x2", x(m)).set("y1", AXIS - 4.0).set("y2", height - 4.0))
                .add(Text::new(format!("makespan {m:.1} s")).set("x", x(m) - 4.0).set("y", height - 10.0))
                .add(Title::new(format!("makespan {m:.3} s"))),
        );
    }
    svg.to_string()
}
