//! Reading a job spec: the TOML file, `--set` overrides, the copy a run's manifest keeps, and
//! the checks that refuse a value no run can mean before any work starts.

use std::path::Path;

use anyhow::{Context, Result, bail};

use super::{DecoderKind, JobSpec, MAX_CANDIDATES, MAX_PROMPTS_PER_SET};

impl JobSpec {
    /// Reads a spec file and applies `key=value` overrides (TOML values; bare words are strings).
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading job spec {}", path.display()))?;
        let mut table: toml::Table = toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        for assignment in overrides {
            apply_override(&mut table, assignment)?;
        }
        let spec: JobSpec = toml::Value::Table(table)
            .try_into()
            .with_context(|| format!("{}: not a valid job spec", path.display()))?;
        spec.validate()?;
        Ok(spec)
    }

    /// This spec with `key=value` overrides applied.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self> {
        let mut table = toml::Table::try_from(self).context("the spec as TOML")?;
        for assignment in overrides {
            apply_override(&mut table, assignment)?;
        }
        let spec: JobSpec = toml::Value::Table(table).try_into().context("not a valid job spec")?;
        spec.validate()?;
        Ok(spec)
    }

    /// The spec a run recorded in its manifest (`config`, less what the run added).
    pub fn from_manifest(config: &serde_json::Value) -> Result<Self> {
        let mut config = config.clone();
        if let serde_json::Value::Object(map) = &mut config {
            map.remove("run");
            map.remove("rescore");
        }
        let spec: JobSpec = serde_json::from_value(config)
            .context("the output's manifest holds no job spec; is it the output of `collisiongen run`?")?;
        spec.validate()?;
        Ok(spec)
    }

    /// Refuses values a run cannot mean, naming the key and what it may be. NaN, infinite and
    /// negative numbers are refused here, before any work: a negative D_thres once ran and kept
    /// nothing, a NaN Θ_thres kept a few scenes at random.
    pub fn validate(&self) -> Result<()> {
        self.scorer.config()?;
        match (self.generator.decoder, &self.generator.checkpoint) {
            (DecoderKind::Learned, None) => bail!(
                "generator.decoder = \"learned\" needs generator.checkpoint = \"DIR\": a folder `safefusion generator train` wrote"
            ),
            (DecoderKind::Lane, Some(dir)) => bail!(
                "generator.checkpoint = {}: set generator.decoder = \"learned\" to decode with it (the lane decoder reads no checkpoint)",
                dir.display()
            ),
            _ => {}
        }
        if let Some(bad) = self.filter.thresholds().out_of_range() {
            bail!("filter.{} = {}: {}", bad.field.spec_key(), bad.value, bad.allowed);
        }
        let numbers = [
            ("generator.region_half_size_m", self.generator.region_half_size_m, Allowed::PositiveMetres),
            ("regular.min_travel_m", self.regular.min_travel_m, Allowed::NonNegativeMetres),
            ("feasibility.min_score", self.feasibility.min_score, Allowed::Score),
            ("split.collision_test_fraction", self.split.collision_test_fraction, Allowed::Share),
            ("split.regular_test_fraction", self.split.regular_test_fraction, Allowed::Share),
        ];
        for (key, value, allowed) in numbers {
            if !allowed.admits(value) {
                bail!("{key} = {value}: {}", allowed.words());
            }
        }
        if self.generator.candidates > MAX_CANDIDATES {
            bail!(
                "generator.candidates = {}: at most {MAX_CANDIDATES} slots in one run (the paper's pool is 53,510). \
                 Every slot's candidate is decoded, measured and held with its region shard until the shard \
                 commits; split a larger pool into runs with different `seed`s",
                self.generator.candidates
            );
        }
        if self.prompts.per_set > MAX_PROMPTS_PER_SET {
            bail!("prompts.per_set = {}: at most {MAX_PROMPTS_PER_SET} distinct prompts per set", self.prompts.per_set);
        }
        if self.prompts.per_set == 0 || self.prompts.sets.is_empty() {
            bail!("prompts: at least one set and prompts.per_set ≥ 1 are needed");
        }
        if self.generator.steps != operators::decode::STEPS || self.generator.fps != 10 {
            bail!(
                "generator.steps = {} and generator.fps = {}: the lane decoder writes {} steps at 10 Hz",
                self.generator.steps,
                self.generator.fps,
                operators::decode::STEPS
            );
        }
        if self.generator.regions_per_prompt == 0 || self.generator.max_vectors == 0 || self.generator.region_tries == 0
        {
            bail!("generator.regions_per_prompt, generator.region_tries and generator.max_vectors must be ≥ 1");
        }
        if self.output.parts == 0 {
            bail!("output.parts must be ≥ 1");
        }
        if self.regular.stride_steps == 0 {
            bail!("regular.stride_steps must be ≥ 1");
        }
        Ok(())
    }
}

/// The values a numeric spec key may take.
#[derive(Clone, Copy)]
enum Allowed {
    PositiveMetres,
    NonNegativeMetres,
    Score,
    Share,
}

impl Allowed {
    fn admits(self, value: f64) -> bool {
        match self {
            Allowed::PositiveMetres => value.is_finite() && value > 0.0,
            Allowed::NonNegativeMetres => value.is_finite() && value >= 0.0,
            Allowed::Score | Allowed::Share => (0.0..=1.0).contains(&value),
        }
    }

    fn words(self) -> &'static str {
        match self {
            Allowed::PositiveMetres => "a finite distance in metres, > 0",
            Allowed::NonNegativeMetres => "a finite distance in metres, ≥ 0",
            Allowed::Score => "a score between 0 and 1",
            Allowed::Share => "a share between 0 and 1",
        }
    }
}

/// `a.b.c=value`: sets key c of table a.b, creating tables on the way.
fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<()> {
    let (path, raw) = assignment
        .split_once('=')
        .with_context(|| format!("--set {assignment:?}: write KEY=VALUE, e.g. filter.lane_deviation_m=2"))?;
    let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let keys: Vec<&str> = path.trim().split('.').collect();
    let (last, parents) = keys.split_last().context("--set: empty key")?;
    let mut current = table;
    for key in parents {
        current = current
            .entry(key.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()))
            .as_table_mut()
            .with_context(|| format!("--set {path}: {key} is not a table"))?;
    }
    current.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::spec::FeasibilityRule;

    fn load(text: &str, overrides: &[&str]) -> Result<JobSpec> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("spec.toml");
        std::fs::write(&path, text).unwrap();
        JobSpec::load(&path, &overrides.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    #[test]
    fn defaults_are_the_papers() {
        let spec = load("", &[]).unwrap();
        assert_eq!(spec.generator.candidates, 53_510);
        assert_eq!((spec.filter.lane_deviation_m, spec.filter.heading_deviation_deg), (3.0, 10.0));
        assert_eq!(spec.feasibility.rule, FeasibilityRule::NcAndDac);
    }

    #[test]
    fn overrides_apply_and_typos_are_refused() {
        let spec = load("[filter]\nlane_deviation_m = 3.0\n", &["filter.lane_deviation_m=2", "name=trial"]).unwrap();
        assert_eq!(spec.filter.lane_deviation_m, 2.0);
        assert_eq!(spec.name, "trial");
        let error = load("[filter]\nlane_deviaton_m = 2.0\n", &[]).unwrap_err();
        assert!(format!("{error:#}").contains("lane_deviaton_m"), "{error:#}");
        let error = load("[scorer]\nformula = \"v2\"\n", &[]).unwrap_err();
        assert!(format!("{error:#}").contains("navsim_v1_1"), "{error:#}");
    }
}
