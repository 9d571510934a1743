//! A vehicle whose link drops out for 5 s comes back and rejoins, end to end: `swarm-exec sim`
//! in a process of its own (its vehicles hold on offboard loss, PX4's COM_OBL_RC_ACT = 5),
//! the executor in another. The vehicle is lost while silent (its work re-staffed), taken back
//! into OFFBOARD once heard again, and flies on: new work or home, landed with the rest.
#![cfg(unix)]

mod common;

use common::{read_json, scratch, stderr, Sim};

#[test]
fn a_vehicle_silent_for_5_s_comes_back_and_rejoins() {
    let dir = scratch("rejoin");
    let record = dir.join("stub.json");
    let sim = Sim::holding(&record, &["--dropout", "4@40+5"]);
    let report = dir.join("report.json");
    let out = sim.flight("site-a.json", &report).output().unwrap();
    sim.stop();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let r = read_json(&report);
    let timeline = r["timeline"].as_array().unwrap();
    let at = |event: &str| {
        timeline
            .iter()
            .find(|e| e["vehicle"] == 4 && e["event"].as_str().unwrap().starts_with(event))
            .map(|e| e["t"].as_f64().unwrap())
    };
    let (lost, rejoined) = (at("lost").expect("lost while silent"), at("rejoined").expect("rejoined"));
    // The dropout lasts 5 s: lost after 2 s of it, back once heard and in OFFBOARD again.
    assert!(rejoined > lost + 3.0 && rejoined < lost + 15.0, "lost at {lost} s, rejoined at {rejoined} s");
    let after: Vec<&str> = timeline
        .iter()
        .filter(|e| e["vehicle"] == 4 && e["t"].as_f64().unwrap() >= rejoined)
        .map(|e| e["event"].as_str().unwrap())
        .collect();
    assert!(after.contains(&"home") && (after.contains(&"commit") || after.contains(&"go home")), "{after:?}");
    assert_eq!(r["success"], true, "{}", r["failure"]);
    assert_eq!(r["lost_vehicles"], serde_json::json!([]));
    assert_eq!(r["vehicles_landed"], 10);
    for t in r["tasks"].as_array().unwrap() {
        assert!(!t["finish"].is_null(), "{t}");
    }
    let stub = read_json(&record);
    let closest = stub["closest_approach"]["distance_m"].as_f64().unwrap();
    assert!(closest >= 2.0, "closest approach {closest} m");
}
