//! What the benchmarks share.

#[allow(dead_code)]
#[path = "../../server/tests/common/fixtures.rs"]
pub mod fixtures;

/// Builds (if needed) the release `mdle-server` next to this bench binary and returns its path.
pub fn server_binary() -> std::path::PathBuf {
    let status = std::process::Command::new(env!("CARGO"))
        .args([
            "build",
            "--release",
            "--quiet",
            "-p",
            "mdle-server",
            "--bin",
            "mdle-server",
        ])
        .arg("--manifest-path")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .status()
        .expect("run cargo build");
    assert!(status.success(), "cargo build of mdle-server failed");
    let exe = std::env::current_exe().expect("current exe");
    // target/release/deps/<bench>-… → target/release/mdle-server
    let dir = exe.parent().and_then(|d| d.parent()).expect("target dir");
    dir.join(format!("mdle-server{}", std::env::consts::EXE_SUFFIX))
}
