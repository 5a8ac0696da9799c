//! Multi-process runs on loopback: the same rows as one process, a killed process stops the
//! others and a re-run finishes, S3 output on a real S3-compatible server (moto), and the
//! SLURM and Kubernetes launch files: the sbatch script under a real SLURM on this host, the
//! manifests against Kubernetes' schema.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{current_tables, ok, root, run_with_env, small_run, small_spec};

/// The small test spec with its settings written into the file (for launchers that take a spec
/// and nothing else).
fn small_spec_file(dir: &Path) -> PathBuf {
    let mut spec: toml::Table =
        toml::from_str(&std::fs::read_to_string(root().join("jobs/specs/demo.toml")).unwrap()).unwrap();
    let set = |spec: &mut toml::Table, section: &str, key: &str, value: toml::Value| {
        spec.get_mut(section).unwrap().as_table_mut().unwrap().insert(key.into(), value);
    };
    set(&mut spec, "generator", "candidates", 240.into());
    set(&mut spec, "prompts", "per_set", 40.into());
    set(&mut spec, "vocabulary", "subset", 16.into());
    set(&mut spec, "regular", "max_samples", 24.into());
    set(&mut spec, "output", "parts", 4.into());
    for (section, key) in [("inputs", "data"), ("vocabulary", "path")] {
        let relative = spec[section][key].as_str().unwrap().to_string();
        set(&mut spec, section, key, root().join(relative).display().to_string().into());
    }
    let path = dir.join("small-file.toml");
    std::fs::write(&path, toml::to_string(&spec).unwrap()).unwrap();
    path
}

fn cluster_local(spec: &Path, out: &Path, processes: &str) -> std::process::Output {
    run_with_env(
        &[
            "cluster",
            "local",
            spec.to_str().unwrap(),
            "--processes",
            processes,
            "--workers",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    )
}

#[test]
fn processes_write_the_rows_of_one_process() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec_file(dir.path());
    let (two, one) = (dir.path().join("two"), dir.path().join("one"));
    let output = cluster_local(&spec, &two, "2");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    assert!(stdout.contains("run demo: 240 slots") && stdout.contains("2 processes × 1 workers"), "{stdout}");
    assert!(!stdout.contains("awaiting connections"), "timely's chatter is filtered");
    // Each process's worker reported its step-2 time to worker 0 through the dataflow.
    assert!(stdout.contains("step 2 busy s by worker: "), "{stdout}");
    ok(&["run", spec.to_str().unwrap(), "--out", one.to_str().unwrap(), "-w", "2"]);
    assert_eq!(current_tables(&two), current_tables(&one));
}

/// Pids of the processes whose command line holds all of `needles`.
fn pids_with(needles: &[&str]) -> Vec<u32> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        if needles.iter().all(|n| cmdline.contains(n)) {
            pids.push(pid);
        }
    }
    pids
}

#[test]
fn a_killed_process_stops_the_others_and_a_rerun_finishes_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let out = dir.path().join("out");
    let out_text = out.to_str().unwrap().to_string();
    // Enough step-2 work (1024 trajectories per scenario) to kill a process in the middle of it.
    let args = [
        "cluster",
        "local",
        spec.to_str().unwrap(),
        "--processes",
        "2",
        "--workers",
        "1",
        "--out",
        &out_text,
        "--set",
        "generator.candidates=240",
        "--set",
        "prompts.per_set=40",
        "--set",
        "vocabulary.subset=1024",
        "--set",
        "regular.max_samples=24",
        "--set",
        "output.parts=4",
    ];
    let launcher = Command::new(env!("CARGO_BIN_EXE_collisiongen"))
        .current_dir(root())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until step 1 has committed its parts, then kill process 1 outright. The wait is long
    // because a busy machine can take minutes to prepare the inputs; killing earlier would test
    // another stage.
    let started = Instant::now();
    while !out.join("step1_verdicts").exists() && started.elapsed() < Duration::from_secs(900) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(out.join("step1_verdicts").exists(), "step 1 committed nothing in 15 minutes");
    std::thread::sleep(Duration::from_millis(300));
    let victims = pids_with(&["run", &out_text, "--process 1"]);
    assert_eq!(victims.len(), 1, "one process 1: {victims:?}");
    Command::new("kill").args(["-9", &victims[0].to_string()]).status().unwrap();
    let killed_at = Instant::now();
    let output = launcher.wait_with_output().unwrap();
    let stopped_after = killed_at.elapsed();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "the run must fail");
    assert!(stopped_after < Duration::from_secs(10), "the others stopped after {stopped_after:?}");
    assert!(stderr.contains("process 1 failed"), "{stderr}");
    assert!(pids_with(&["run", &out_text]).is_empty(), "no process is left behind");
    // Nothing half-written is visible: every part lists and reads.
    common::duckdb(&out, "select count(*) from read_parquet('OUT/step1_verdicts/*/*.parquet')");

    let rerun = Command::new(env!("CARGO_BIN_EXE_collisiongen")).current_dir(root()).args(args).output().unwrap();
    assert!(rerun.status.success(), "{}", String::from_utf8_lossy(&rerun.stderr));
    let whole = dir.path().join("whole");
    small_run(&spec, &whole, "2", &["--set", "vocabulary.subset=1024"]);
    assert_eq!(current_tables(&out), current_tables(&whole), "the re-run ends with an uninterrupted run's parts");
}

/// A moto S3 server on a free loopback port, stopped on drop.
struct S3Server {
    child: std::process::Child,
    endpoint: String,
}

impl S3Server {
    fn start() -> Self {
        Self::spawn(&[], "http")
    }

    /// The server speaking HTTPS with `certificate` (whose key is `key`).
    fn start_tls(certificate: &Path, key: &Path) -> Self {
        Self::spawn(&["-c", certificate.to_str().unwrap(), "-k", key.to_str().unwrap()], "https")
    }

    fn spawn(tls_args: &[&str], scheme: &str) -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let child = Command::new("python3")
            .args(["-m", "moto.server", "-H", "127.0.0.1", "-p", &port.to_string()])
            .args(tls_args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("moto is installed (tests/requirements.txt)");
        let endpoint = format!("{scheme}://127.0.0.1:{port}");
        let started = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(started.elapsed() < Duration::from_secs(30), "moto did not start");
            std::thread::sleep(Duration::from_millis(100));
        }
        Self { child, endpoint }
    }

    fn env(&self) -> Vec<(&'static str, String)> {
        vec![
            ("AWS_ACCESS_KEY_ID", "test".into()),
            ("AWS_SECRET_ACCESS_KEY", "test".into()),
            ("AWS_REGION", "us-east-1".into()),
            ("AWS_ENDPOINT", self.endpoint.clone()),
        ]
    }

    /// Runs a Python snippet with `endpoint` and a pyarrow S3 filesystem `fs` defined.
    fn python(&self, body: &str) -> String {
        let script = format!(
            "import pyarrow.fs, pyarrow.parquet as pq, hashlib, urllib.request\nendpoint = '{}'\n\
             fs = pyarrow.fs.S3FileSystem(access_key='test', secret_key='test', region='us-east-1', \
             endpoint_override=endpoint.replace('http://', ''), scheme='http')\n{body}",
            self.endpoint
        );
        let output = Command::new("python3").arg("-c").arg(&script).output().unwrap();
        assert!(output.status.success(), "{script}\n{}", String::from_utf8_lossy(&output.stderr));
        String::from_utf8_lossy(&output.stdout).to_string()
    }
}

impl Drop for S3Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A self-signed certificate for 127.0.0.1 and its key, written into `dir` by openssl.
fn loopback_certificate(dir: &Path) -> (PathBuf, PathBuf) {
    let (certificate, key) = (dir.join("cert.pem"), dir.join("key.pem"));
    let made = Command::new("openssl")
        .args(["req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=127.0.0.1"])
        .args(["-addext", "subjectAltName=IP:127.0.0.1", "-addext", "basicConstraints=critical,CA:FALSE"])
        .args(["-addext", "extendedKeyUsage=serverAuth", "-keyout", key.to_str().unwrap()])
        .args(["-out", certificate.to_str().unwrap()])
        .output()
        .expect("openssl is installed");
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    (certificate, key)
}

/// A run over HTTPS writes its tables where the server's certificate is trusted (`SSL_CERT_FILE`,
/// which the platform's verifier reads), and a server it cannot verify is refused with an error
/// that says why and what to do.
#[test]
fn runs_write_to_s3_over_https_and_an_unknown_certificate_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (certificate, key) = loopback_certificate(dir.path());
    let server = S3Server::start_tls(&certificate, &key);
    let made_bucket = Command::new("python3")
        .args([
            "-c",
            "import ssl, sys, urllib.request\nurllib.request.urlopen(urllib.request.Request(sys.argv[1] + '/runs', \
                method='PUT'), context=ssl.create_default_context(cafile=sys.argv[2]))",
        ])
        .args([&server.endpoint, certificate.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(made_bucket.status.success(), "{}", String::from_utf8_lossy(&made_bucket.stderr));
    let spec = small_spec_file(dir.path());
    let mut env = server.env();
    env.push(("SSL_CERT_FILE", certificate.to_str().unwrap().to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let wrote = run_with_env(&["run", spec.to_str().unwrap(), "--out", "s3://runs/tls", "-w", "2"], &env);
    assert!(wrote.status.success(), "{}", String::from_utf8_lossy(&wrote.stderr));
    let inspected = run_with_env(&["inspect", "s3://runs/tls"], &env);
    assert!(inspected.status.success(), "{}", String::from_utf8_lossy(&inspected.stderr));
    assert!(String::from_utf8_lossy(&inspected.stdout).contains("pdm_scores"));

    let untrusted: Vec<(&str, &str)> = env.iter().copied().filter(|(k, _)| *k != "SSL_CERT_FILE").collect();
    let refused = run_with_env(&["inspect", "s3://runs/tls"], &untrusted);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    // The error names the cause object_store's message leaves out, and what to do.
    assert!(!refused.status.success(), "{stderr}");
    let error =
        stderr.lines().find(|line| line.starts_with("error: s3://runs/tls")).unwrap_or_else(|| panic!("{stderr}"));
    assert!(error.contains("UnknownIssuer") && error.contains("SSL_CERT_FILE"), "{error}");
}

#[test]
fn runs_write_to_s3_and_others_read_them_back() {
    let server = S3Server::start();
    server.python("urllib.request.urlopen(urllib.request.Request(endpoint + '/runs', method='PUT'))");
    let env = server.env();
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec_file(dir.path());
    let run = |out: &str, extra: &[&str]| {
        let mut args = vec!["run", spec.to_str().unwrap(), "--out", out, "-w", "2"];
        args.extend_from_slice(extra);
        let output = run_with_env(&args, &env);
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    };
    run("s3://runs/demo", &[]);
    let inspected = run_with_env(&["inspect", "s3://runs/demo"], &env);
    let inspected = String::from_utf8_lossy(&inspected.stdout).to_string();
    assert!(inspected.contains("pdm_scores") && inspected.contains("step 2 (collision)"), "{inspected}");
    // A client no one here wrote: pyarrow's S3 filesystem reads the score tensors.
    let manifest: serde_json::Value =
        serde_json::from_str(&server.python("print(fs.open_input_stream('runs/demo/manifest.json').read().decode())"))
            .unwrap();
    let rows = server.python(
        "t = pq.read_table('runs/demo/pdm_scores', filesystem=fs)\nprint(t.num_rows, t.schema.field('progress_raw_m').type)",
    );
    assert_eq!(
        rows.split_whitespace().next().unwrap().parse::<u64>().unwrap(),
        manifest["tables"]["pdm_scores"]["rows"].as_u64().unwrap()
    );
    assert!(rows.contains("fixed_size_list<item: double not null>[16]"), "{rows}");

    // Resuming on S3 writes nothing; the objects equal a local run's files byte for byte.
    run("s3://runs/demo", &[]);
    let again: serde_json::Value =
        serde_json::from_str(&server.python("print(fs.open_input_stream('runs/demo/manifest.json').read().decode())"))
            .unwrap();
    assert_eq!(again["config"]["run"]["parts_written"], 0);
    let local = dir.path().join("local");
    ok(&["run", spec.to_str().unwrap(), "--out", local.to_str().unwrap()]);
    let listing = server.python(
        "for info in fs.get_file_info(pyarrow.fs.FileSelector('runs/demo', recursive=True)):\n    \
         if info.path.endswith('.parquet'):\n        \
         print(info.path[len('runs/demo/'):], hashlib.blake2b(fs.open_input_stream(info.path).read()).hexdigest())",
    );
    let remote: std::collections::BTreeMap<String, String> =
        listing.lines().map(|l| l.split_once(' ').map(|(k, v)| (k.to_string(), v.to_string())).unwrap()).collect();
    let mut local_files = std::collections::BTreeMap::new();
    for key in current_tables(&local).keys() {
        let bytes = std::fs::read(local.join(key)).unwrap();
        let digest = Command::new("python3")
            .args(["-c", "import hashlib, sys; print(hashlib.blake2b(open(sys.argv[1], 'rb').read()).hexdigest())"])
            .arg(local.join(key))
            .output()
            .unwrap();
        assert!(!bytes.is_empty());
        local_files.insert(key.clone(), String::from_utf8_lossy(&digest.stdout).trim().to_string());
    }
    assert_eq!(remote, local_files);

    // An interrupted S3 run (parts that never got written) finishes with the same objects.
    server.python(
        "parts = [i.path for i in fs.get_file_info(pyarrow.fs.FileSelector('runs/demo/pdm_scores', recursive=True)) \
         if i.path.endswith('.parquet')]\nfor path in parts[:2]:\n    fs.delete_file(path)",
    );
    run("s3://runs/demo", &[]);
    let resumed: serde_json::Value =
        serde_json::from_str(&server.python("print(fs.open_input_stream('runs/demo/manifest.json').read().decode())"))
            .unwrap();
    assert_eq!(resumed["config"]["run"]["parts_written"], 2, "only the two lost parts are written again");
    let relisted = server.python(
        "for info in fs.get_file_info(pyarrow.fs.FileSelector('runs/demo', recursive=True)):\n    \
         if info.path.endswith('.parquet'):\n        \
         print(info.path[len('runs/demo/'):], hashlib.blake2b(fs.open_input_stream(info.path).read()).hexdigest())",
    );
    assert_eq!(relisted, listing);

    // Two processes writing to S3 produce the same objects.
    let output = run_with_env(
        &["cluster", "local", spec.to_str().unwrap(), "--processes", "2", "--workers", "1", "--out", "s3://runs/two"],
        &env,
    );
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let two = server.python(
        "for info in fs.get_file_info(pyarrow.fs.FileSelector('runs/two', recursive=True)):\n    \
         if info.path.endswith('.parquet'):\n        \
         print(info.path[len('runs/two/'):], hashlib.blake2b(fs.open_input_stream(info.path).read()).hexdigest())",
    );
    assert_eq!(two, listing);
}

/// A private SLURM cluster of two nodes on this host (tests/slurm/local-cluster.sh), stopped on
/// drop.
struct LocalSlurm {
    dir: tempfile::TempDir,
    conf: PathBuf,
}

impl LocalSlurm {
    fn start() -> Self {
        let script = root().join("tests/slurm/local-cluster.sh");
        assert!(
            Command::new("sh")
                .args(["-c", "command -v sbatch slurmd slurmctld munged"])
                .output()
                .unwrap()
                .status
                .success(),
            "SLURM is not installed: apt-get install slurmctld slurmd munge slurm-client (.ci/run does)"
        );
        let dir = tempfile::tempdir().unwrap();
        let output = Command::new(&script).arg("start").arg(dir.path().join("slurm")).arg("2").output().unwrap();
        assert!(
            output.status.success(),
            "the local SLURM did not start:\n{}{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
        let conf = PathBuf::from(String::from_utf8_lossy(&output.stdout).trim());
        Self { dir, conf }
    }

    fn command(&self, program: &str) -> Command {
        let mut command = Command::new(program);
        command.env("SLURM_CONF", &self.conf);
        command
    }

    /// Submits `script` (with arguments for collisiongen run) from `cwd`; returns the job id.
    fn submit(&self, script: &Path, cwd: &Path, args: &[&str]) -> String {
        let output = self
            .command("sbatch")
            .args(["--parsable", "--output"])
            .arg(cwd.join("job-%j.log"))
            .arg(script)
            .args(args)
            .current_dir(cwd)
            .env("COLLISIONGEN", env!("CARGO_BIN_EXE_collisiongen"))
            .env("COLLISIONGEN_PROGRESS_SECONDS", "1")
            .output()
            .unwrap();
        assert!(output.status.success(), "sbatch: {}", String::from_utf8_lossy(&output.stderr));
        String::from_utf8_lossy(&output.stdout).trim().split(';').next().unwrap().to_string()
    }

    /// The job's state as scontrol reports it (PENDING, RUNNING, COMPLETED, CANCELLED, ...).
    fn state(&self, job: &str) -> String {
        let output = self.command("scontrol").args(["show", "job", "-o", job]).output().unwrap();
        let text = String::from_utf8_lossy(&output.stdout);
        text.split_whitespace().find_map(|f| f.strip_prefix("JobState=")).unwrap_or("UNKNOWN").to_string()
    }

    /// Waits for the job to end; returns its final state.
    fn wait(&self, job: &str) -> String {
        let started = Instant::now();
        loop {
            let state = self.state(job);
            if !matches!(state.as_str(), "PENDING" | "CONFIGURING" | "RUNNING" | "COMPLETING" | "UNKNOWN") {
                return state;
            }
            assert!(started.elapsed() < Duration::from_secs(600), "job {job} still {state}");
            std::thread::sleep(Duration::from_millis(300));
        }
    }
}

impl Drop for LocalSlurm {
    fn drop(&mut self) {
        let _ = Command::new(root().join("tests/slurm/local-cluster.sh"))
            .arg("stop")
            .arg(self.dir.path().join("slurm"))
            .status();
    }
}

fn job_log(dir: &Path, job: &str) -> String {
    std::fs::read_to_string(dir.join(format!("job-{job}.log"))).unwrap_or_default()
}

#[test]
fn a_real_slurm_runs_the_script_scancel_stops_it_and_a_resubmission_resumes() {
    let slurm = LocalSlurm::start();
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec_file(dir.path());
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port().to_string();
    let script_for = |out: &Path, name: &str| {
        let script = dir.path().join(name);
        ok(&["cluster", "slurm", spec.to_str().unwrap(), "--nodes", "2", "--workers", "1", "--out"]
            .into_iter()
            .chain([out.to_str().unwrap(), "--port", &port, "--time", "00:15:00", "--to", script.to_str().unwrap()])
            .collect::<Vec<_>>());
        script
    };

    // Submitted as a user would (two nodes, one process each; enough step-2 work to cancel in
    // the middle of it), then scancel: every task says it was stopped, the job is CANCELLED.
    let longer = ["--set", "vocabulary.subset=1024"];
    let resumed = dir.path().join("resumed");
    let script = script_for(&resumed, "resumed.sbatch");
    let job = slurm.submit(&script, dir.path(), &longer);
    let started = Instant::now();
    while !(job_log(dir.path(), &job).contains("[process 0 of 2] step 2:")
        && job_log(dir.path(), &job).contains("[process 1 of 2] step 2:"))
    {
        assert!(started.elapsed() < Duration::from_secs(300), "{}", job_log(dir.path(), &job));
        let state = slurm.state(&job);
        assert!(
            matches!(state.as_str(), "PENDING" | "CONFIGURING" | "RUNNING"),
            "{state}: {}",
            job_log(dir.path(), &job)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    assert!(slurm.command("scancel").arg(&job).status().unwrap().success());
    assert_eq!(slurm.wait(&job), "CANCELLED");
    let said: Vec<String> = ["[process 0 of 2]", "[process 1 of 2]"]
        .iter()
        .map(|process| format!("collisiongen run {process}: stopped by SIGTERM"))
        .collect();
    // The job is CANCELLED at once; its tasks end within SLURM's KillWait.
    let cancelled = Instant::now();
    while !(said.iter().all(|s| job_log(dir.path(), &job).contains(s.as_str()))
        && pids_with(&["run", resumed.to_str().unwrap()]).is_empty())
    {
        assert!(
            cancelled.elapsed() < Duration::from_secs(30),
            "{said:?}, no task left, in {}",
            job_log(dir.path(), &job)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    assert!(!job_log(dir.path(), &job).contains("panicked"), "{}", job_log(dir.path(), &job));

    // Submitted again: it resumes from the committed parts and ends with the bytes of an
    // uninterrupted single-process run.
    let job = slurm.submit(&script, dir.path(), &longer);
    let state = slurm.wait(&job);
    let log = job_log(dir.path(), &job);
    assert_eq!(state, "COMPLETED", "{log}");
    for process in ["[process 0 of 2] step 2:", "[process 1 of 2] step 2: done"] {
        assert!(log.contains(process), "progress lines of every process in the job's log: {log}");
    }
    let reused = log.split(" reused;").next().and_then(|l| l.rsplit(' ').next()).and_then(|n| n.parse::<u64>().ok());
    assert!(reused.is_some_and(|n| n > 0), "the resubmission reuses committed parts: {log}");
    let whole = dir.path().join("whole");
    ok(&["run", spec.to_str().unwrap(), "--out", whole.to_str().unwrap(), "-w", "2", longer[0], longer[1]]);
    assert_eq!(
        current_tables(&resumed),
        current_tables(&whole),
        "the resumed run has the rows of an uninterrupted one"
    );
}

#[test]
fn the_kubernetes_manifests_describe_one_pod_per_process() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec_file(dir.path());
    let yaml = dir.path().join("run.yaml");
    ok(&[
        "cluster",
        "k8s",
        spec.to_str().unwrap(),
        "--replicas",
        "3",
        "--workers",
        "4",
        "--image",
        "registry.example/collisiongen:0.1",
        "--out",
        "s3://runs/k8s",
        "--to",
        yaml.to_str().unwrap(),
    ]);
    let script = "import yaml, sys, json\ndocs = list(yaml.safe_load_all(open(sys.argv[1])))\n\
                  print(json.dumps(docs))";
    let output = Command::new("python3").args(["-c", script]).arg(&yaml).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let docs: Vec<serde_json::Value> = serde_json::from_slice(&output.stdout).unwrap();
    let kinds: Vec<&str> = docs.iter().map(|d| d["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["Service", "ConfigMap", "StatefulSet"]);
    assert_eq!(docs[0]["spec"]["clusterIP"], "None");
    let hosts = docs[1]["data"]["hosts.txt"].as_str().unwrap();
    assert_eq!(hosts.lines().count(), 3);
    let spec_text = docs[1]["data"]["spec.toml"].as_str().unwrap();
    assert!(toml::from_str::<toml::Table>(spec_text).is_ok(), "the ConfigMap holds the spec as TOML");
    let set = &docs[2]["spec"];
    assert_eq!(set["replicas"], 3);
    let args = set["template"]["spec"]["containers"][0]["args"][0].as_str().unwrap();
    assert!(args.contains("--processes 3") && args.contains("-w 4") && args.contains("${HOSTNAME##*-}"), "{args}");

    // Kubernetes' own schema, strictly (no unknown fields), for an old and a new release; the
    // validator is real: a misspelt field and a string count fail it.
    let validate = |file: &Path, version: &str| {
        Command::new("kubernetes-validate")
            .args(["--strict", "--quiet", "-k", version])
            .arg(file)
            .output()
            .expect("kubernetes-validate is installed (tests/requirements.txt)")
    };
    for version in ["1.29.0", "1.37.0"] {
        let checked = validate(&yaml, version);
        assert!(checked.status.success(), "{version}: {}", String::from_utf8_lossy(&checked.stdout));
    }
    let text = std::fs::read_to_string(&yaml).unwrap();
    for (from, to, complaint) in [
        ("podManagementPolicy", "podManagmentPolicy", "'podManagmentPolicy' was unexpected"),
        ("replicas: 3", "replicas: three", "'three' is not of type 'integer'"),
    ] {
        let broken = dir.path().join("broken.yaml");
        std::fs::write(&broken, text.replace(from, to)).unwrap();
        let checked = validate(&broken, "1.37.0");
        let said = String::from_utf8_lossy(&checked.stdout).to_string() + &String::from_utf8_lossy(&checked.stderr);
        assert!(!checked.status.success() && said.contains(complaint), "{said}");
    }
}
