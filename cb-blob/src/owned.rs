//! A blob with owned tensors.

use cb_core::blob::{
    self, Architecture, Blob, Bytes, FORMAT_VERSION, MAGIC, MAX_RANK, Preprocess, TensorRef,
};

/// Failures of writing or reading a blob on the std side.
#[derive(Debug, thiserror::Error)]
pub enum BlobError {
    /// cb-core rejected the blob (on encode, decode or validation).
    #[error(transparent)]
    Core(#[from] cb_core::Error),
    /// The tensors do not fit the architecture's slots.
    #[error("tensor {index} ({name}): {reason}")]
    Tensor {
        /// Position in the tensor list.
        index: usize,
        /// Its name.
        name: String,
        /// What is wrong.
        reason: &'static str,
    },
}

/// One tensor with owned data (f32, row-major over `shape`).
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedTensor {
    /// The slot name, e.g. `layers.0.weight`.
    pub name: String,
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// Elements.
    pub data: Vec<f32>,
}

/// A model blob with owned storage.
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedBlob {
    /// The network's shape.
    pub architecture: Architecture,
    /// Observation preprocessing.
    pub preprocess: Preprocess,
    /// Tensors in slot order (see [`cb_core::tensor_slots`]).
    pub tensors: Vec<OwnedTensor>,
}

impl OwnedBlob {
    /// Build a blob for `architecture`, filling each slot from `fill(slot,
    /// shape)`, which must return `shape.iter().product()` elements.
    pub fn build(
        architecture: Architecture,
        preprocess: Preprocess,
        mut fill: impl FnMut(&cb_core::SlotSpec) -> Vec<f32>,
    ) -> Result<Self, BlobError> {
        let slots = cb_core::tensor_slots(&architecture)?;
        let tensors = slots
            .iter()
            .enumerate()
            .map(|(index, spec)| {
                let data = fill(spec);
                let n: usize = spec.shape.iter().product();
                if data.len() != n {
                    return Err(BlobError::Tensor {
                        index,
                        name: spec.slot.to_string(),
                        reason: "fill returned the wrong number of elements",
                    });
                }
                Ok(OwnedTensor {
                    name: spec.slot.to_string(),
                    shape: spec.shape.to_vec(),
                    data,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            architecture,
            preprocess,
            tensors,
        })
    }

    /// The tensor named `name`.
    pub fn tensor(&self, name: &str) -> Option<&OwnedTensor> {
        self.tensors.iter().find(|t| t.name == name)
    }

    /// The tensor named `name`, mutably.
    pub fn tensor_mut(&mut self, name: &str) -> Option<&mut OwnedTensor> {
        self.tensors.iter_mut().find(|t| t.name == name)
    }

    /// Encode without validating: for tests that write bad blobs on purpose.
    pub fn to_bytes_unchecked(&self) -> Result<Vec<u8>, BlobError> {
        let raw: Vec<Vec<u8>> = self
            .tensors
            .iter()
            .map(|t| t.data.iter().flat_map(|x| x.to_le_bytes()).collect())
            .collect();
        let shapes = self
            .tensors
            .iter()
            .enumerate()
            .map(|(index, t)| {
                let dims: Result<Vec<u32>, _> = t.shape.iter().map(|&d| u32::try_from(d)).collect();
                let too_big = || BlobError::Tensor {
                    index,
                    name: t.name.clone(),
                    reason: "shape has more than 4 dimensions or a dimension over u32",
                };
                let dims = dims.map_err(|_| too_big())?;
                heapless::Vec::<u32, MAX_RANK>::from_slice(&dims).map_err(|_| too_big())
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut tensors = heapless::Vec::new();
        for (index, ((t, data), shape)) in self.tensors.iter().zip(&raw).zip(shapes).enumerate() {
            tensors
                .push(TensorRef {
                    name: &t.name,
                    shape,
                    data: Bytes(data),
                })
                .map_err(|_| BlobError::Tensor {
                    index,
                    name: t.name.clone(),
                    reason: "more tensors than a blob can hold",
                })?;
        }
        let blob = Blob {
            magic: MAGIC,
            version: FORMAT_VERSION,
            architecture: self.architecture.clone(),
            preprocess: self.preprocess,
            precision: blob::Precision::F32,
            tensors,
        };
        let mut buf = vec![0u8; blob::encoded_len(&blob)?];
        let n = blob::encode_into(&blob, &mut buf)?;
        buf.truncate(n);
        Ok(buf)
    }

    /// Encode as a blob, then check that cb-core loads it.
    pub fn to_bytes(&self) -> Result<Vec<u8>, BlobError> {
        let bytes = self.to_bytes_unchecked()?;
        cb_core::Model::from_bytes(&bytes)?;
        Ok(bytes)
    }

    /// Decode and validate a blob, copying its tensors out.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, BlobError> {
        cb_core::Model::from_bytes(bytes)?;
        let blob = blob::decode(bytes)?;
        let tensors = blob
            .tensors
            .iter()
            .map(|t| OwnedTensor {
                name: t.name.to_string(),
                shape: t.shape.iter().map(|&d| d as usize).collect(),
                data: blob::F32Le::new(t.data.0).iter().collect(),
            })
            .collect();
        Ok(Self {
            architecture: blob.architecture,
            preprocess: blob.preprocess,
            tensors,
        })
    }
}
