//! The `llm` interpreter over real HTTP: a chat-completions server on loopback (started here),
//! the request it receives, the Parquet cache that answers once the server is gone.

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{root, run_with_env};

struct FakeLlm {
    child: std::process::Child,
    port: u16,
}

impl FakeLlm {
    fn start(log: &std::path::Path) -> Self {
        // The server binds a free port itself and prints it: a port picked here and released
        // before the server bound it could be taken meanwhile by another test's server.
        let mut child = Command::new("python3")
            .arg(root().join("jobs/tests/support/fake_llm.py"))
            .arg(log)
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut first_line = String::new();
        std::io::BufRead::read_line(&mut std::io::BufReader::new(child.stdout.take().unwrap()), &mut first_line)
            .unwrap();
        let port: u16 = first_line.trim().parse().unwrap_or_else(|_| panic!("the fake server printed {first_line:?}"));
        let started = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(started.elapsed() < Duration::from_secs(20), "the fake server did not start");
            std::thread::sleep(Duration::from_millis(50));
        }
        Self { child, port }
    }
}

impl Drop for FakeLlm {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn the_llm_interpreter_asks_the_endpoint_once_and_answers_from_its_cache_after() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("requests.jsonl");
    let cache = dir.path().join("cache");
    let server = FakeLlm::start(&log);
    let base_url = format!("http://127.0.0.1:{}/v1", server.port);
    let env = [
        ("COLLISIONGEN_LLM_BASE_URL", base_url.as_str()),
        ("COLLISIONGEN_LLM_MODEL", "test-model"),
        ("COLLISIONGEN_LLM_API_KEY", "secret"),
        ("COLLISIONGEN_LLM_CACHE", cache.to_str().unwrap()),
    ];
    let prompt = "The ego drives at 10 m/s. A car from the left strikes the ego's left side.";
    let ask = |text: &str| run_with_env(&["prompt", "--interpreter", "llm", text], &env);

    let first = ask(prompt);
    let stdout = String::from_utf8_lossy(&first.stdout).to_string();
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    assert!(
        stdout.contains("Actor Vector:") && stdout.contains("- 'V2': [") && stdout.contains("test-model"),
        "{stdout}"
    );
    let requests: Vec<serde_json::Value> =
        std::fs::read_to_string(&log).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(requests.len(), 1);
    let request = &requests[0];
    assert_eq!(request["path"], "/v1/chat/completions");
    assert_eq!(request["auth"], "Bearer secret");
    assert_eq!(request["body"]["model"], "test-model");
    let messages = request["body"]["messages"].as_array().unwrap();
    let roles: Vec<&str> = messages.iter().map(|m| m["role"].as_str().unwrap()).collect();
    // Six in-context examples: three from the prompt library, three in report, first-person
    // and free conventions.
    let mut expected = vec!["system"];
    expected.extend(std::iter::repeat_n(["user", "assistant"], 6).flatten());
    expected.push("user");
    assert_eq!(roles, expected);
    assert!(messages[0]["content"].as_str().unwrap().contains("Actor Vector"));
    assert!(messages[0]["content"].as_str().unwrap().contains("0 front-left, 1 back-left"), "legends from z's enums");
    assert_eq!(messages[13]["content"], prompt);

    // The cache is a Parquet table a user can read, and it answers once the server is gone.
    drop(server);
    let second = ask(prompt);
    assert!(second.status.success(), "{}", String::from_utf8_lossy(&second.stderr));
    assert_eq!(String::from_utf8_lossy(&second.stdout), stdout, "the cached answer is the same answer");
    let parts = std::fs::read_dir(cache.join("llm_answers")).unwrap().count();
    assert_eq!(parts, 1);
    let unknown = ask("A prompt the cache has never seen.");
    assert!(!unknown.status.success());
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("no cached answer"), "{unknown:?}");

    // A malformed answer is an error that names its line.
    let server = FakeLlm::start(&log);
    let base_url = format!("http://127.0.0.1:{}/v1", server.port);
    let env = [("COLLISIONGEN_LLM_BASE_URL", base_url.as_str()), ("COLLISIONGEN_LLM_CACHE", cache.to_str().unwrap())];
    let bad = run_with_env(&["prompt", "--interpreter", "llm", "MALFORMED please"], &env);
    assert!(!bad.status.success());
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(stderr.contains("line 4") && stderr.contains("8 integers"), "{stderr}");
}

#[test]
fn structured_z_comes_as_yaml_or_lctgen_text() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = dir.path().join("z.yaml");
    std::fs::write(
        &yaml,
        "summary: A car from the right strikes the ego.\nagents:\n  - [-1, 0, 0, 4, 4, 4, 4, 4]\n  - [0, 4, 3, 4, 4, 4, 4, 4]\nmap: [2, 2, 1, 1, 3, 1]\n",
    )
    .unwrap();
    let output = run_with_env(&["prompt", "--interpreter", "structured", "--file", yaml.to_str().unwrap()], &[]);
    let stdout = String::from_utf8_lossy(&output.stdout).to_string();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(
        stdout.contains("- 'V2': [0, 4, 3, 4, 4, 4, 4, 4]") && stdout.contains("- 'Map': [2, 2, 1, 1, 3, 1]"),
        "{stdout}"
    );
    // The printed LCTGen text is itself structured input and reads back the same.
    let text = dir.path().join("z.txt");
    std::fs::write(&text, stdout.split("\nused:").next().unwrap()).unwrap();
    let again = run_with_env(&["prompt", "--interpreter", "structured", "--file", text.to_str().unwrap()], &[]);
    assert_eq!(String::from_utf8_lossy(&again.stdout).split("\nused:").next(), stdout.split("\nused:").next());
}
