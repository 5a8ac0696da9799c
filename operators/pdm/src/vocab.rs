//! Planning vocabularies: `[k, 40, 3]` arrays of poses (x, y, heading) in the ego rear-axle
//! frame at 0.1 … 4.0 s, from `.npy` files (float32 or float64).

use std::path::Path;

use crate::PdmError;
use crate::scene::Proposal;
use crate::state::NUM_POSES;
use crate::trajectory::{RelativeCosSin, relative_headings_cos_sin};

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

/// A planning vocabulary prepared for scoring scene after scene: its proposals, and the cos and
/// sin of every relative heading, the part of the transform to a scene's frame that no scene
/// changes ([`crate::trajectory::RelativeCosSin`]), computed once here instead of in every
/// scene's batch. Derefs to its proposals.
#[derive(Debug, Clone, Default)]
pub struct Vocabulary {
    proposals: Vec<Proposal>,
    relative_cos_sin: Vec<RelativeCosSin>,
}

impl Vocabulary {
    pub fn new(proposals: Vec<Proposal>) -> Self {
        let relative_cos_sin = proposals.iter().map(|p| relative_headings_cos_sin(p)).collect();
        Self { proposals, relative_cos_sin }
    }

    pub fn proposals(&self) -> &[Proposal] {
        &self.proposals
    }

    /// The relative headings' cos and sin, one entry per proposal.
    pub fn relative_cos_sin(&self) -> &[RelativeCosSin] {
        &self.relative_cos_sin
    }
}

impl std::ops::Deref for Vocabulary {
    type Target = [Proposal];

    fn deref(&self) -> &[Proposal] {
        &self.proposals
    }
}
