//! The service's walk-through (docs/service.md), run as written: every `curl` line of
//! its job and sweep blocks against a real `granflow serve` that wants a token, in
//! order, with `GRANFLOW_TOKEN` set as a user would have it (only `localhost:8080`
//! is changed, to the port the system gave the server). Each line must succeed
//! (curl's `--fail-with-body`: no 4xx or 5xx), so a line that needs a guess fails.

use std::process::{Command, Stdio};

mod common;

/// The lines of the README's code block that starts with `first`, up to its end.
fn block(readme: &str, first: &str) -> Vec<String> {
    let start = readme.find(first).unwrap_or_else(|| panic!("no block starts with {first:?}"));
    readme[start..].lines().take_while(|l| !l.starts_with("```")).map(str::to_string).collect()
}

#[test]
fn the_readme_walkthrough_runs_as_written_with_a_token() {
    let root = env!("CARGO_MANIFEST_DIR");
    let readme = std::fs::read_to_string(format!("{root}/docs/service.md")).unwrap();
    let mut lines = block(&readme, "H=\"Authorization: Bearer ${GRANFLOW_TOKEN:-}\"");
    lines.extend(block(&readme, "S=$(curl -s -H \"$H\" -XPOST localhost:8080/v1/sweeps"));
    assert!(lines.len() >= 20, "{lines:?}");
    let dir = std::env::temp_dir().join(format!("granflow-readme-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("token"), "r3adme").unwrap();
    let served = common::process::serve("127.0.0.1", |c| {
        c.args(["--workers", "2", "--data"]).arg(dir.join("data")).arg("--token-file").arg(dir.join("token"));
    });
    let (mut server, address) = (served.child, served.http.trim_start_matches("http://").to_string());
    // each line's comment goes; a curl that fails stops the walk and says where
    let mut script =
        String::from("set -eo pipefail\ncurl() { command curl --fail-with-body --max-time 300 \"$@\"; }\n");
    for line in &lines {
        let command = line.replace("localhost:8080", &address);
        let head: String = line.replace('\'', "").chars().take(60).collect();
        script.push_str(&format!("echo '>>> {}' >&2\n{command}\n", head.trim()));
    }
    let out = Command::new("bash")
        .arg("-c")
        .arg(&script)
        .current_dir(root)
        .env("GRANFLOW_TOKEN", "r3adme")
        .stdout(Stdio::null())
        .output()
        .unwrap();
    let _ = server.kill();
    let _ = server.wait();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "a line of docs/service.md failed:\n{stderr}");
    assert_eq!(stderr.matches(">>>").count(), lines.len(), "{stderr}");
}
