//! A restart: missions accepted before a stop (queued, or running when the
//! server stopped) all end `succeeded` or `failed` after a start on the same file.

use crate::helpers::{long_mission, remove_db, small_mission, temp_db, test_config, TestApp};
use mdle_server::Config;
use mdle_wire::api::MissionStatus;
use std::time::Duration;

#[tokio::test]
async fn no_accepted_mission_is_lost_or_stays_running() {
    let (path, url) = temp_db("restart");
    // One worker: the long mission runs, the small ones wait in the queue.
    let app = TestApp::spawn_with(Config {
        database_url: url.clone(),
        workers: 1,
        ..test_config()
    })
    .await;
    let long = app
        .client
        .submit(&long_mission(400.0), false, None)
        .await
        .unwrap()
        .id();
    let mut ids = vec![long];
    for _ in 0..4 {
        ids.push(
            app.client
                .submit(&small_mission(), false, None)
                .await
                .unwrap()
                .id(),
        );
    }
    app.wait_running(long).await;
    // Stop mid-run.
    app.stop().await;

    let app = TestApp::spawn_with(Config {
        database_url: url.clone(),
        workers: 2,
        ..test_config()
    })
    .await;
    for id in &ids {
        let r = app.wait_final(*id, Duration::from_secs(120)).await;
        assert!(
            matches!(r.status, MissionStatus::Succeeded | MissionStatus::Failed),
            "mission {id} ended {:?}: {:?}",
            r.status,
            r.message
        );
    }
    let running = app
        .client
        .missions(Some(MissionStatus::Running), None, None)
        .await
        .unwrap();
    assert!(running.items.is_empty());
    let all = app.client.missions(None, Some(500), None).await.unwrap();
    assert_eq!(
        all.items.len(),
        ids.len(),
        "a mission was lost or duplicated"
    );
    app.stop().await;
    remove_db(&path);
}
