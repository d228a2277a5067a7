//! Named f32 tensors: what the networks take their weights from. Files (safetensors,
//! PyTorch checkpoints) are read into these by vo-io and vo-torch; nothing here touches one.

use crate::{Error, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

impl Tensor {
    pub fn new(shape: Vec<usize>, data: Vec<f32>) -> Self {
        assert_eq!(shape.iter().product::<usize>(), data.len(), "tensor shape vs data");
        Self { shape, data }
    }
}

/// Errors about one tensor of a weights file.
#[derive(Debug, thiserror::Error)]
#[error("{}: tensor {name:?}: {msg}", path.display())]
pub struct TensorError {
    pub path: PathBuf,
    pub name: String,
    pub msg: String,
}

impl TensorError {
    pub fn new(path: &Path, name: &str, msg: impl Into<String>) -> Self {
        Self {
            path: path.to_owned(),
            name: name.to_owned(),
            msg: msg.into(),
        }
    }
}

/// What [`TensorMap::finish`] says of a tensor nobody took.
pub const UNEXPECTED: &str = "unexpected (not part of this model)";

/// Tensors by name, remembering where they came from (for errors) and which were taken.
#[derive(Clone, Debug, Default)]
pub struct TensorMap {
    pub source: PathBuf,
    tensors: BTreeMap<String, Tensor>,
}

impl TensorMap {
    pub fn new(source: impl Into<PathBuf>) -> Self {
        Self {
            source: source.into(),
            tensors: BTreeMap::new(),
        }
    }

    pub fn insert(&mut self, name: impl Into<String>, t: Tensor) {
        self.tensors.insert(name.into(), t);
    }

    /// Every tensor, by name in order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Tensor)> {
        self.tensors.iter().map(|(n, t)| (n.as_str(), t))
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }

    pub fn get(&self, name: &str) -> Option<&Tensor> {
        self.tensors.get(name)
    }

    pub fn remove(&mut self, name: &str) -> Option<Tensor> {
        self.tensors.remove(name)
    }

    pub fn len(&self) -> usize {
        self.tensors.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tensors.is_empty()
    }

    fn err(&self, name: &str, msg: impl Into<String>) -> Error {
        Error::Tensor(TensorError::new(&self.source, name, msg))
    }

    /// The tensors named `prefix.…`, by the rest of their names (candle's `vb.pp()`).
    pub fn pp(&mut self, prefix: &str) -> Prefixed<'_> {
        Prefixed {
            map: self,
            prefix: format!("{prefix}."),
        }
    }

    /// Removes `name`, checking its shape and that every value is finite.
    pub fn take(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let t = self.tensors.remove(name).ok_or_else(|| self.err(name, "missing"))?;
        if t.shape != shape {
            return Err(self.err(name, format!("wrong shape: expected {shape:?}, found {:?}", t.shape)));
        }
        if let Some(i) = t.data.iter().position(|v| !v.is_finite()) {
            return Err(self.err(name, format!("non-finite value {} at flat index {i}", t.data[i])));
        }
        Ok(t.data)
    }

    /// Errors on the first tensor nobody took.
    pub fn finish(self) -> Result<()> {
        match self.tensors.keys().next() {
            Some(n) => Err(self.err(n, UNEXPECTED)),
            None => Ok(()),
        }
    }
}

/// The tensors of a [`TensorMap`] under one prefix (see [`TensorMap::pp`]).
pub struct Prefixed<'a> {
    map: &'a mut TensorMap,
    prefix: String,
}

impl Prefixed<'_> {
    /// The full name of `name` under this prefix.
    pub fn name(&self, name: &str) -> String {
        format!("{}{name}", self.prefix)
    }

    /// A deeper prefix: `pp("rnn").pp("l0")` names `rnn.l0.…`.
    pub fn pp(&mut self, prefix: &str) -> Prefixed<'_> {
        Prefixed {
            prefix: format!("{}{prefix}.", self.prefix),
            map: self.map,
        }
    }

    /// [`TensorMap::take`] of `prefix.name`.
    pub fn take(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let full = self.name(name);
        self.map.take(&full, shape)
    }

    pub fn get(&self, name: &str) -> Option<&Tensor> {
        self.map.get(&self.name(name))
    }

    pub fn remove(&mut self, name: &str) -> Option<Tensor> {
        let full = self.name(name);
        self.map.remove(&full)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prefix_view_takes_full_names_and_errors_name_them() {
        let mut m = TensorMap::new("w.safetensors");
        m.insert("rnn.l0.weight", Tensor::new(vec![2], vec![1.0, 2.0]));
        m.insert("rnn.l0.bias", Tensor::new(vec![1], vec![f32::NAN]));
        let mut rnn = m.pp("rnn");
        let mut l0 = rnn.pp("l0");
        assert_eq!(l0.take("weight", &[2]).unwrap(), vec![1.0, 2.0]);
        let e = l0.take("bias", &[1]).unwrap_err().to_string();
        assert!(e.contains("rnn.l0.bias") && e.contains("non-finite"), "{e}");
        let e = l0.take("weight", &[2]).unwrap_err().to_string();
        assert!(e.contains("w.safetensors") && e.contains("missing"), "{e}");
        m.insert("extra", Tensor::new(vec![1], vec![0.0]));
        assert!(m.finish().unwrap_err().to_string().contains("unexpected"));
    }
}
