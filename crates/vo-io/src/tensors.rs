//! Named f32 tensors and the safetensors file format (read: f32, f16, bf16; write: f32, f16).
//!
//! [`TensorMap`] is an in-memory type the compute crates take their weights from; only the
//! `read_*`/`write_*` functions here touch files.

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

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }

    pub fn get(&self, name: &str) -> Option<&Tensor> {
        self.tensors.get(name)
    }

    pub fn len(&self) -> usize {
        self.tensors.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tensors.is_empty()
    }

    fn err(&self, name: &str, msg: impl Into<String>) -> Error {
        Error::Tensor(TensorError {
            path: self.source.clone(),
            name: name.to_owned(),
            msg: msg.into(),
        })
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
            Some(n) => Err(self.err(n, "unexpected (not part of this model)")),
            None => Ok(()),
        }
    }
}

/// Reads a `.safetensors` file; f16 and bf16 are converted to f32, other dtypes refused.
pub fn read_safetensors(path: &Path) -> Result<TensorMap> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_safetensors(path, &bytes)
}

pub fn parse_safetensors(path: &Path, bytes: &[u8]) -> Result<TensorMap> {
    let fail = |msg: String| Error::dataset(path, msg);
    if bytes.len() < 8 {
        return Err(fail(format!(
            "{} bytes is too short for a safetensors file",
            bytes.len()
        )));
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
    if n > (bytes.len() - 8) as u64 {
        return Err(fail(format!(
            "safetensors header of {n} bytes is larger than the file ({} bytes)",
            bytes.len()
        )));
    }
    let header_end = 8 + n as usize;
    let header: serde_json::Map<String, serde_json::Value> = serde_json::from_slice(&bytes[8..header_end])
        .map_err(|e| fail(format!("safetensors header is not valid JSON: {e}")))?;
    let data = &bytes[header_end..];
    let mut map = TensorMap::new(path);
    for (name, info) in &header {
        // BatchNorm's int64 step counter plays no part at inference; PyTorch exports carry it.
        if name == "__metadata__" || name.ends_with("num_batches_tracked") {
            continue;
        }
        let terr = |msg: String| map.err(name, msg);
        let dtype = info["dtype"].as_str().ok_or_else(|| terr("no dtype".into()))?;
        let shape: Vec<usize> = info["shape"]
            .as_array()
            .ok_or_else(|| terr("no shape".into()))?
            .iter()
            .map(|d| d.as_u64().map(|d| d as usize))
            .collect::<Option<_>>()
            .ok_or_else(|| terr("shape is not a list of sizes".into()))?;
        let offs: Vec<u64> = info["data_offsets"]
            .as_array()
            .and_then(|a| a.iter().map(|v| v.as_u64()).collect())
            .ok_or_else(|| terr("no data_offsets".into()))?;
        if offs.len() != 2 || offs[0] > offs[1] || offs[1] > data.len() as u64 {
            return Err(terr(format!(
                "data_offsets {offs:?} outside the {} data bytes of the file",
                data.len()
            )));
        }
        let raw = &data[offs[0] as usize..offs[1] as usize];
        let numel: usize = shape.iter().product();
        let width = match dtype {
            "F32" => 4,
            "F16" | "BF16" => 2,
            other => return Err(terr(format!("dtype {other} is not supported (F32, F16 or BF16)"))),
        };
        if raw.len() != numel * width {
            return Err(terr(format!(
                "{} data bytes for shape {shape:?} of {dtype} ({} expected)",
                raw.len(),
                numel * width
            )));
        }
        let values: Vec<f32> = match dtype {
            "F32" => raw
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4")))
                .collect(),
            "F16" => raw
                .chunks_exact(2)
                .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
            _ => raw
                .chunks_exact(2)
                .map(|c| half::bf16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
        };
        map.insert(name.clone(), Tensor::new(shape, values));
    }
    Ok(map)
}

/// Storage precision when writing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StoreAs {
    F32,
    F16,
}

/// Serialises tensors (sorted by name) with optional `__metadata__` strings.
pub fn safetensors_bytes(map: &TensorMap, store: StoreAs, metadata: &BTreeMap<String, String>) -> Vec<u8> {
    let mut header = serde_json::Map::new();
    if !metadata.is_empty() {
        header.insert("__metadata__".into(), serde_json::to_value(metadata).expect("strings"));
    }
    let mut data = Vec::new();
    for (name, t) in &map.tensors {
        let start = data.len();
        match store {
            StoreAs::F32 => t.data.iter().for_each(|v| data.extend_from_slice(&v.to_le_bytes())),
            StoreAs::F16 => t
                .data
                .iter()
                .for_each(|v| data.extend_from_slice(&half::f16::from_f32(*v).to_le_bytes())),
        }
        header.insert(
            name.clone(),
            serde_json::json!({
                "dtype": match store { StoreAs::F32 => "F32", StoreAs::F16 => "F16" },
                "shape": t.shape,
                "data_offsets": [start, data.len()],
            }),
        );
    }
    let mut h = serde_json::to_vec(&header).expect("json");
    while h.len() % 8 != 0 {
        h.push(b' ');
    }
    let mut out = Vec::with_capacity(8 + h.len() + data.len());
    out.extend_from_slice(&(h.len() as u64).to_le_bytes());
    out.extend_from_slice(&h);
    out.extend_from_slice(&data);
    out
}

pub fn write_safetensors(path: &Path, map: &TensorMap, store: StoreAs) -> Result<()> {
    std::fs::write(path, safetensors_bytes(map, store, &BTreeMap::new())).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> TensorMap {
        let mut m = TensorMap::new("m.safetensors");
        m.insert(
            "a.weight",
            Tensor::new(vec![2, 3], vec![1.0, -2.0, 3.5, 0.0, 1e-3, 7.0]),
        );
        m.insert("b", Tensor::new(vec![1], vec![0.25]));
        m
    }

    #[test]
    fn round_trip_f32_and_f16() {
        let m = sample();
        let p = Path::new("x.safetensors");
        let back = parse_safetensors(p, &safetensors_bytes(&m, StoreAs::F32, &BTreeMap::new())).unwrap();
        assert_eq!(back.get("a.weight"), m.get("a.weight"));
        let h = parse_safetensors(p, &safetensors_bytes(&m, StoreAs::F16, &BTreeMap::new())).unwrap();
        let a = &h.get("a.weight").unwrap().data;
        assert!((a[4] - 1e-3).abs() < 1e-6 && a[2] == 3.5);
    }

    #[test]
    fn validation_names_the_tensor() {
        let mut m = sample();
        let e = m.take("a.weight", &[3, 2]).unwrap_err().to_string();
        assert!(
            e.contains("\"a.weight\"") && e.contains("expected [3, 2], found [2, 3]"),
            "{e}"
        );
        let e = m.take("missing.bias", &[1]).unwrap_err().to_string();
        assert!(e.contains("\"missing.bias\": missing"), "{e}");
        let e = m.clone().finish().unwrap_err().to_string();
        assert!(e.contains("\"b\": unexpected"), "{e}");
        let mut nan = TensorMap::new("n");
        nan.insert("w", Tensor::new(vec![2], vec![1.0, f32::NAN]));
        assert!(nan.take("w", &[2]).unwrap_err().to_string().contains("non-finite"));
    }

    #[test]
    fn broken_files() {
        let p = Path::new("bad.safetensors");
        let mut b = safetensors_bytes(&sample(), StoreAs::F32, &BTreeMap::new());
        let e = parse_safetensors(p, &b[..b.len() - 4]).unwrap_err().to_string();
        assert!(e.contains("outside") || e.contains("data bytes"), "{e}");
        b[..8].copy_from_slice(&(1u64 << 40).to_le_bytes());
        let e = parse_safetensors(p, &b).unwrap_err().to_string();
        assert!(e.contains("larger than the file"), "{e}");
        let mut i64 =
            serde_json::to_vec(&serde_json::json!({"x": {"dtype": "I64", "shape": [1], "data_offsets": [0, 8]}}))
                .unwrap();
        let mut f = (i64.len() as u64).to_le_bytes().to_vec();
        f.append(&mut i64);
        f.extend_from_slice(&[0; 8]);
        let e = parse_safetensors(p, &f).unwrap_err().to_string();
        assert!(e.contains("\"x\"") && e.contains("I64"), "{e}");
    }
}
