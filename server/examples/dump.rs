use mdle_server::engine::{document, executor};
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let doc: mdle_client::wire::MissionDoc =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let m = document::prepare(&doc, &Default::default()).unwrap();
    let ex = executor::run(
        &m,
        &Default::default(),
        &executor::Control::new(),
        &mut executor::NoObserver,
    );
    println!(
        "{:?} {:?} t={} state={:?} perf={:?}",
        ex.outcome, ex.message, ex.final_time, ex.final_state, ex.performance
    );
    for e in ex.events.iter().take(40) {
        println!(
            "{:?} {} {:?} pp{} [{:.9}, {:.9}] {:?} {:?}",
            e.kind, e.name, e.path, e.pp_pass, e.start, e.end, e.reason, e.level
        );
    }
    println!("events {} traj {}", ex.events.len(), ex.trajectory.len());
    let d = mdle_server::engine::bank::decide(&m, &ex);
    for x in &d {
        println!(
            "{:?} {} {:?} {:?} {}",
            x.kind,
            x.name,
            x.path,
            x.reason,
            x.candidate
                .as_ref()
                .map(|c| c.key.clone())
                .unwrap_or_default()
        );
    }
}
