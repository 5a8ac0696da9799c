//! Planning vocabularies: `[k, 40, 3]` arrays of poses (x, y, heading) in the ego rear-axle
//! frame at 0.1 … 4.0 s, from `.npy` files (float32 or float64).

use std::path::Path;

use crate::PdmError;
use crate::scene::Proposal;
use crate::state::NUM_POSES;
use std::sync::{Arc, Mutex};

use rayon::prelude::*;

use crate::simulate::{ReferenceFit, SimulatorConfig};
use crate::trajectory::{RelativeCosSin, SamplingPlan, relative_headings_cos_sin};

/// Reads a vocabulary from `.npy` bytes.
pub fn from_npy_bytes(bytes: &[u8], path: &str) -> Result<Vec<Proposal>, PdmError> {
    let err = |message: String| PdmError::Npy { path: path.to_string(), message };
    let npy = npyz::NpyFile::new(bytes).map_err(|e| err(format!("not a .npy file: {e}")))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 3 || shape[1] as usize != NUM_POSES || shape[2] != 3 {
        return Err(err(format!("shape {shape:?}; a vocabulary is [k, {NUM_POSES}, 3]")));
    }
    let values: Vec<f64> = match npy.dtype() {
        npyz::DType::Plain(t) if t.type_char() == npyz::TypeChar::Float && t.size_field() == 4 => {
            npy.into_vec::<f32>().map_err(|e| err(e.to_string()))?.into_iter().map(f64::from).collect()
        }
        npyz::DType::Plain(t) if t.type_char() == npyz::TypeChar::Float && t.size_field() == 8 => {
            npy.into_vec::<f64>().map_err(|e| err(e.to_string()))?
        }
        other => return Err(err(format!("dtype {other:?}; expected float32 or float64"))),
    };
    if values.iter().any(|v| !v.is_finite()) {
        return Err(err("the vocabulary holds a non-finite value".into()));
    }
    Ok(values
        .chunks_exact(NUM_POSES * 3)
        .map(|c| std::array::from_fn(|t| [c[t * 3], c[t * 3 + 1], c[t * 3 + 2]]))
        .collect())
}

pub fn from_npy(path: &Path) -> Result<Vec<Proposal>, PdmError> {
    let bytes = std::fs::read(path).map_err(|source| PdmError::Io { path: path.display().to_string(), source })?;
    from_npy_bytes(&bytes, &path.display().to_string())
}

/// The repository's Hydra vocabulary (`data/vocab/hydra_8192.npy`), for the unit tests.
#[cfg(test)]
pub(crate) fn hydra_8192() -> Vec<Proposal> {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/vocab/hydra_8192.npy");
    from_npy(&path).expect("data/vocab/hydra_8192.npy is part of the repository")
}

/// A planning vocabulary prepared for scoring scene after scene. What no scene changes is
/// computed once here instead of in every scene's batch:
/// * the cos and sin of every relative heading, the part of the transform to a scene's frame
///   that depends on the proposal alone ([`crate::trajectory::RelativeCosSin`]);
/// * every proposal's reference fit in its own frame ([`ReferenceFit::of_proposal`], all
///   but the proposals that nearly stand still), once per sampling plan
///   and simulator configuration the vocabulary is scored with (a generated pool's scenes
///   share one), kept for the last [`FIT_SETS_KEPT`] of them.
///
/// Derefs to its proposals. Shared between threads, it computes each set of fits once.
#[derive(Debug, Default)]
pub struct Vocabulary {
    proposals: Vec<Proposal>,
    relative_cos_sin: Vec<RelativeCosSin>,
    fits: Mutex<Vec<FitSet>>,
}

/// How many sets of fits (one per sampling plan and simulator configuration) a
/// [`Vocabulary`] keeps: 5 MB each at k = 8192.
pub const FIT_SETS_KEPT: usize = 4;

/// Every proposal's fit for one sampling plan and simulator configuration.
#[derive(Debug, Clone)]
struct FitSet {
    plan: SamplingPlan,
    config: SimulatorConfig,
    fits: Arc<[Option<ReferenceFit>]>,
}

impl Clone for Vocabulary {
    fn clone(&self) -> Self {
        let fits = self.fits.lock().unwrap_or_else(|poisoned| poisoned.into_inner()).clone();
        Self {
            proposals: self.proposals.clone(),
            relative_cos_sin: self.relative_cos_sin.clone(),
            fits: Mutex::new(fits),
        }
    }
}

impl Vocabulary {
    pub fn new(proposals: Vec<Proposal>) -> Self {
        let relative_cos_sin = proposals.iter().map(|p| relative_headings_cos_sin(p)).collect();
        Self { proposals, relative_cos_sin, fits: Mutex::default() }
    }

    pub fn proposals(&self) -> &[Proposal] {
        &self.proposals
    }

    /// The relative headings' cos and sin, one entry per proposal.
    pub fn relative_cos_sin(&self) -> &[RelativeCosSin] {
        &self.relative_cos_sin
    }

    /// Every proposal's [`ReferenceFit::of_proposal`] for scenes whose start time has `plan`:
    /// computed (in parallel) the first time a plan and configuration are asked for.
    pub fn reference_fits(&self, plan: &SamplingPlan, config: &SimulatorConfig) -> Arc<[Option<ReferenceFit>]> {
        // A set's lock is not held while it is computed; two threads asking for a new plan at
        // once both compute it, with the same result, and one copy is kept.
        let lock = || self.fits.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(set) = lock().iter().find(|set| set.plan == *plan && set.config == *config) {
            return Arc::clone(&set.fits);
        }
        let fits: Arc<[Option<ReferenceFit>]> =
            self.proposals.par_iter().map(|p| ReferenceFit::of_proposal(plan, p, config)).collect::<Vec<_>>().into();
        let mut sets = lock();
        if let Some(set) = sets.iter().find(|set| set.plan == *plan && set.config == *config) {
            return Arc::clone(&set.fits);
        }
        if sets.len() == FIT_SETS_KEPT {
            sets.remove(0);
        }
        sets.push(FitSet { plan: *plan, config: *config, fits: Arc::clone(&fits) });
        fits
    }
}

impl std::ops::Deref for Vocabulary {
    type Target = [Proposal];

    fn deref(&self) -> &[Proposal] {
        &self.proposals
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vocabulary's fits are each proposal's own, computed once per plan and configuration
    /// and shared by later scenes; the oldest set goes when a fifth is asked for.
    #[test]
    fn fits_are_kept_per_plan_and_configuration() {
        let vocabulary = Vocabulary::new(hydra_8192().into_iter().step_by(64).collect());
        let config = SimulatorConfig::default();
        let plan = SamplingPlan::at(0);
        let fits = vocabulary.reference_fits(&plan, &config);
        assert_eq!(fits.len(), vocabulary.len());
        for (fit, proposal) in fits.iter().zip(vocabulary.iter()) {
            assert_eq!(*fit, ReferenceFit::of_proposal(&plan, proposal, &config));
        }
        assert!(fits.iter().any(Option::is_none) && fits.iter().any(Option::is_some));
        assert!(Arc::ptr_eq(&fits, &vocabulary.reference_fits(&SamplingPlan::at(10_000_000), &config)));
        let other = SimulatorConfig { jerk_penalty: 1e-3, ..config };
        assert!(!Arc::ptr_eq(&fits, &vocabulary.reference_fits(&plan, &other)));
        for t in [3_000_000, 4_000_000, 12_345_678] {
            vocabulary.reference_fits(&SamplingPlan::at(t), &config);
        }
        assert!(!Arc::ptr_eq(&fits, &vocabulary.reference_fits(&plan, &config)), "the first set was dropped");
        assert_eq!(vocabulary.clone().reference_fits(&plan, &config).len(), vocabulary.len());
    }
}
