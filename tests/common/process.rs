//! The `granflow serve` binary as a child process on ports the system picks: its
//! addresses read from the line it prints first (no port is guessed, so none is
//! raced for), the rest of its log drained so it never blocks on a full pipe.

use std::process::{Child, Command, Stdio};
use std::time::Duration;

pub struct Served {
    pub child: Child,
    /// the first line of its log: the addresses and whether it wants a token
    pub first_line: String,
    /// `http://127.0.0.1:<port>` of each door
    pub http: String,
    pub grpc: String,
}

/// Starts `granflow serve --http HOST:0 --grpc HOST:0` with what `configure` adds
/// (workers, data directory, token, environment).
pub fn serve(host: &str, configure: impl FnOnce(&mut Command)) -> Served {
    let mut command = Command::new(env!("CARGO_BIN_EXE_granflow"));
    let any_port = format!("{host}:0");
    command.args(["serve", "--http", &any_port, "--grpc", &any_port]);
    configure(&mut command);
    let mut child = command.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("server starts");
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let first_line = rx.recv_timeout(Duration::from_secs(20)).expect("the server prints its addresses");
    let words: Vec<&str> = first_line.split_whitespace().collect();
    let after = |word: &str| {
        let at = words.iter().position(|w| *w == word).unwrap_or_else(|| panic!("no {word} in {first_line}"));
        format!("http://{}", words[at + 2].trim_end_matches(',').trim_start_matches("http://"))
    };
    let (http, grpc) = (after("HTTP"), after("gRPC"));
    Served { child, first_line, http, grpc }
}
