//! The Python client (clients/python) against the real server: its pytest suite
//! starts this build's `granflow serve` on port 0 with a token and covers submit,
//! the stream to its end, a resume after the connection is cut, cancel, files and
//! download, a refused spec's fields, a sweep's table and the README's example.
//! `.ci/run` installs httpx, pandas, pyarrow and pytest from PyPI and sets
//! GRANFLOW_E2E=1, which makes their absence a failure; elsewhere the test skips.

use std::process::Command;

#[test]
fn the_python_client_passes_its_suite_against_the_server() {
    let probe = Command::new("python3").args(["-c", "import httpx, pandas, pyarrow, pytest"]).output();
    let missing = match probe {
        Ok(out) if out.status.success() => None,
        Ok(out) => Some(String::from_utf8_lossy(&out.stderr).trim().to_owned()),
        Err(e) => Some(format!("no python3: {e}")),
    };
    if let Some(why) = missing {
        assert!(std::env::var("GRANFLOW_E2E").is_err(), "GRANFLOW_E2E is set but {why}");
        eprintln!("SKIPPED Python client test: {why}");
        return;
    }
    let client = concat!(env!("CARGO_MANIFEST_DIR"), "/clients/python");
    // the sources of this checkout, not an installed copy
    let out = Command::new("python3")
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"])
        .current_dir(client)
        .env("PYTHONPATH", format!("{client}/src"))
        .env("GRANFLOW_BIN", env!("CARGO_BIN_EXE_granflow"))
        .output()
        .expect("pytest runs");
    let report = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "the Python client's tests failed:\n{report}");
    eprintln!("{}", report.lines().last().unwrap_or_default());
}
