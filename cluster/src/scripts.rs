//! Launch files for schedulers: an sbatch script for SLURM, a StatefulSet for Kubernetes. Each
//! process runs `collisiongen run SPEC --process I --processes N --hostfile FILE -w W`.

/// What a launch file starts.
pub struct Launch<'a> {
    pub name: &'a str,
    /// The job spec's path as the processes see it.
    pub spec: &'a str,
    /// Output location (s3://… for a cluster).
    pub out: &'a str,
    pub processes: usize,
    pub workers: usize,
    /// The port every process listens on (one process per node or pod).
    pub port: u16,
}

/// An sbatch script: one task per node; the hostfile from the allocation's node list
/// (`scontrol show hostnames`, each node at its `NodeAddr`), the process index from the task
/// rank (`SLURM_PROCID`). `scancel` stops every task with a line saying so (see the binary's
/// `interrupt` module); submitting the script again resumes from the committed parts.
pub fn slurm(launch: &Launch, time: &str, partition: Option<&str>) -> String {
    let partition = partition.map(|p| format!("#SBATCH --partition={p}\n")).unwrap_or_default();
    format!(
        r#"#!/bin/bash
# collisiongen run of {spec} on {n} nodes × {w} workers. Submit with: sbatch <this file> [--set KEY=VALUE ...]
#SBATCH --job-name=collisiongen-{name}
#SBATCH --nodes={n}
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task={w}
#SBATCH --time={time}
#SBATCH --output=collisiongen-{name}-%j.log
{partition}set -euo pipefail
COLLISIONGEN="${{COLLISIONGEN:-collisiongen}}"
HOSTFILE="${{SLURM_SUBMIT_DIR:-$PWD}}/collisiongen-hosts-${{SLURM_JOB_ID:-local}}.txt"
# Process i listens on the i-th node of the allocation, at the node's address (its NodeAddr;
# the node name where slurm.conf gives none).
for node in $(scontrol show hostnames "$SLURM_JOB_NODELIST"); do
  address=$(scontrol show node -o "$node" | sed -n 's/.*NodeAddr=\([^ ]*\).*/\1/p')
  echo "${{address:-$node}}:{port}"
done > "$HOSTFILE"
export COLLISIONGEN HOSTFILE
# Arguments after the script's name (sbatch FILE --set key=value ...) go to every process.
srun --ntasks={n} --ntasks-per-node=1 bash -c '
  exec "$COLLISIONGEN" run {spec} --out {out} -w {w} \
    --process "$SLURM_PROCID" --processes "$SLURM_NTASKS" --hostfile "$HOSTFILE" "$@"' collisiongen "$@"
"#,
        spec = launch.spec,
        name = launch.name,
        n = launch.processes,
        w = launch.workers,
        out = launch.out,
        port = launch.port,
    )
}

/// A headless Service, the spec as a ConfigMap, and a StatefulSet whose pod ordinal is the
/// process index; pods find each other by their stable DNS names.
pub fn kubernetes(launch: &Launch, image: &str, spec_text: &str) -> String {
    let service = format!("collisiongen-{}", launch.name);
    let hosts: Vec<String> =
        (0..launch.processes).map(|i| format!("{service}-{i}.{service}:{}", launch.port)).collect();
    let indented_spec: String = spec_text.lines().map(|l| format!("    {l}\n")).collect();
    format!(
        r#"# collisiongen run on {n} pods × {w} workers. Apply with: kubectl apply -f <this file>
apiVersion: v1
kind: Service
metadata:
  name: {service}
spec:
  clusterIP: None
  # Peers must resolve each other while they start, before any is ready.
  publishNotReadyAddresses: true
  selector:
    app: {service}
  ports:
    - name: timely
      port: {port}
---
apiVersion: v1
kind: ConfigMap
metadata:
  name: {service}-spec
data:
  spec.toml: |
{indented_spec}  hosts.txt: |
{hosts}
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: {service}
spec:
  serviceName: {service}
  replicas: {n}
  podManagementPolicy: Parallel
  selector:
    matchLabels:
      app: {service}
  template:
    metadata:
      labels:
        app: {service}
    spec:
      restartPolicy: Always
      containers:
        - name: collisiongen
          image: {image}
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec collisiongen run /etc/collisiongen/spec.toml --out {out} -w {w}
              --process "${{HOSTNAME##*-}}" --processes {n} --hostfile /etc/collisiongen/hosts.txt
          ports:
            - containerPort: {port}
          resources:
            requests:
              cpu: "{w}"
          env:
            - name: AWS_ACCESS_KEY_ID
              valueFrom: {{ secretKeyRef: {{ name: collisiongen-s3, key: access_key_id }} }}
            - name: AWS_SECRET_ACCESS_KEY
              valueFrom: {{ secretKeyRef: {{ name: collisiongen-s3, key: secret_access_key }} }}
          volumeMounts:
            - name: spec
              mountPath: /etc/collisiongen
      volumes:
        - name: spec
          configMap:
            name: {service}-spec
"#,
        n = launch.processes,
        w = launch.workers,
        port = launch.port,
        out = launch.out,
        hosts = hosts.iter().map(|h| format!("    {h}")).collect::<Vec<_>>().join("\n"),
    )
}
