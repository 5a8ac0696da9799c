//! Process topology: how many processes, which one this is, how many worker threads each, and
//! where they listen (a hostfile: one `host:port` per line, process i on line i).

use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum TopologyError {
    #[error("reading hostfile {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("hostfile {path} lists {found} processes, but --processes is {expected}")]
    Count { path: String, found: usize, expected: usize },
    #[error("--process {process} is out of range for {processes} processes (0 … {})", processes - 1)]
    Index { process: usize, processes: usize },
    #[error("{0} must be at least 1")]
    Zero(&'static str),
    #[error("several processes need a hostfile (--hostfile FILE, one host:port per line)")]
    NoHostfile,
}

/// Where this process sits in a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topology {
    /// Worker threads in each process.
    pub workers: usize,
    /// This process's index, 0-based.
    pub process: usize,
    pub processes: usize,
    /// `host:port` of every process (empty for a single process).
    pub addresses: Vec<String>,
}

impl Topology {
    /// One process with `workers` threads.
    pub fn single(workers: usize) -> Result<Self, TopologyError> {
        if workers == 0 {
            return Err(TopologyError::Zero("--workers"));
        }
        Ok(Self { workers, process: 0, processes: 1, addresses: Vec::new() })
    }

    /// Process `process` of `processes`, addresses from a hostfile.
    pub fn cluster(
        workers: usize,
        process: usize,
        processes: usize,
        hostfile: Option<&Path>,
    ) -> Result<Self, TopologyError> {
        if processes <= 1 {
            return Self::single(workers);
        }
        if workers == 0 {
            return Err(TopologyError::Zero("--workers"));
        }
        if process >= processes {
            return Err(TopologyError::Index { process, processes });
        }
        let path = hostfile.ok_or(TopologyError::NoHostfile)?;
        let text = std::fs::read_to_string(path)
            .map_err(|source| TopologyError::Read { path: path.display().to_string(), source })?;
        let addresses: Vec<String> =
            text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')).map(str::to_string).collect();
        if addresses.len() != processes {
            return Err(TopologyError::Count {
                path: path.display().to_string(),
                found: addresses.len(),
                expected: processes,
            });
        }
        Ok(Self { workers, process, processes, addresses })
    }

    /// Workers over all processes.
    pub fn peers(&self) -> usize {
        self.workers * self.processes
    }

    /// The process holding worker 0 writes what needs one writer (inputs, errors, manifest).
    pub fn is_leader(&self) -> bool {
        self.process == 0
    }

    pub fn timely_config(&self) -> timely::Config {
        let communication = if self.processes > 1 {
            timely::CommunicationConfig::Cluster {
                threads: self.workers,
                process: self.process,
                addresses: self.addresses.clone(),
                report: false,
                zerocopy: false,
            }
        } else if self.workers > 1 {
            timely::CommunicationConfig::Process(self.workers)
        } else {
            timely::CommunicationConfig::Thread
        };
        timely::Config { communication, worker: timely::WorkerConfig::default() }
    }
}

/// `processes` loopback addresses on ports that are free now (for `cluster local`).
pub fn loopback_addresses(processes: usize) -> std::io::Result<Vec<String>> {
    // Hold every listener until all ports are chosen, so that no two are the same.
    let listeners: Vec<std::net::TcpListener> =
        (0..processes).map(|_| std::net::TcpListener::bind("127.0.0.1:0")).collect::<Result<_, _>>()?;
    listeners.iter().map(|l| l.local_addr().map(|a| a.to_string())).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hostfiles_are_checked_against_the_process_count() {
        let dir = tempfile::tempdir().unwrap();
        let hostfile = dir.path().join("hosts");
        std::fs::write(&hostfile, "127.0.0.1:2101\n# comment\n127.0.0.1:2102\n").unwrap();
        let t = Topology::cluster(2, 1, 2, Some(&hostfile)).unwrap();
        assert_eq!((t.peers(), t.is_leader(), t.addresses.len()), (4, false, 2));
        assert!(matches!(Topology::cluster(1, 0, 3, Some(&hostfile)), Err(TopologyError::Count { .. })));
        assert!(matches!(Topology::cluster(1, 2, 2, Some(&hostfile)), Err(TopologyError::Index { .. })));
        assert!(matches!(Topology::cluster(1, 0, 2, None), Err(TopologyError::NoHostfile)));
        assert_eq!(Topology::cluster(3, 0, 1, None).unwrap(), Topology::single(3).unwrap());
        let ports = loopback_addresses(3).unwrap();
        assert_eq!(ports.iter().collect::<std::collections::BTreeSet<_>>().len(), 3);
    }
}
