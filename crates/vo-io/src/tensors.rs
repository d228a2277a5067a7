//! The safetensors file format (read: f32, f16, bf16; write: f32, f16) into and out of
//! vo-core's [`TensorMap`] (re-exported here with [`Tensor`] and [`TensorError`]).

use crate::{Error, Result};
use std::collections::BTreeMap;
use std::path::Path;
pub use vo_core::tensor::{Tensor, TensorError, TensorMap, UNEXPECTED};

/// BatchNorm's int64 step counter (`*.num_batches_tracked`): it plays no part at inference, and
/// PyTorch state dicts carry it; readers skip it.
pub fn is_batchnorm_counter(name: &str) -> bool {
    name.ends_with("num_batches_tracked")
}

/// Reads a `.safetensors` file; f16 and bf16 are converted to f32, other dtypes refused.
pub fn read_safetensors(path: &Path) -> Result<TensorMap> {
    read_safetensors_where(path, |_| true)
}

/// Reads only the tensors whose names `keep` accepts (a pipeline stage loads its own part of
/// a model); the header of every tensor is still checked.
pub fn read_safetensors_where(path: &Path, keep: impl Fn(&str) -> bool) -> Result<TensorMap> {
    use std::io::{Read, Seek, SeekFrom};
    let (mut f, data_start, index) = open_index(path)?;
    let mut map = TensorMap::new(path);
    // Decoded a chunk at a time, so a 0.5 GB tensor does not need a second 0.5 GB of bytes.
    let mut raw = vec![0u8; 1 << 22];
    for e in index.entries.iter().filter(|e| keep(&e.name)) {
        f.seek(SeekFrom::Start(data_start + e.start))
            .map_err(|err| Error::io(path, err))?;
        let mut left = (e.end - e.start) as usize;
        let mut values = crate::memory::huge_vec(left / e.dtype.width());
        while left > 0 {
            let n = left.min(raw.len());
            f.read_exact(&mut raw[..n]).map_err(|err| Error::io(path, err))?;
            values.extend(e.dtype.decode(&raw[..n]));
            left -= n;
        }
        map.insert(e.name.clone(), Tensor::new(e.shape.clone(), values));
    }
    Ok(map)
}

/// The tensor names of a `.safetensors` file (header only, every entry checked).
pub fn safetensors_names(path: &Path) -> Result<Vec<String>> {
    Ok(open_index(path)?.2.entries.into_iter().map(|e| e.name).collect())
}

/// The file, where its data section starts, and its checked header.
fn open_index(path: &Path) -> Result<(std::fs::File, u64, Index)> {
    use std::io::Read;
    let io = |e| Error::io(path, e);
    let mut f = std::fs::File::open(path).map_err(io)?;
    let file_len = f.metadata().map_err(io)?.len();
    if file_len < 8 {
        return Err(Error::dataset(
            path,
            format!("{file_len} bytes is too short for a safetensors file"),
        ));
    }
    let mut len = [0u8; 8];
    f.read_exact(&mut len).map_err(io)?;
    let n = u64::from_le_bytes(len);
    if n > file_len - 8 {
        return Err(header_too_long(path, n, file_len));
    }
    let mut header = vec![0u8; n as usize];
    f.read_exact(&mut header).map_err(io)?;
    let index = Index::parse(path, &header, file_len - 8 - n)?;
    Ok((f, 8 + n, index))
}

fn header_too_long(path: &Path, n: u64, file_len: u64) -> Error {
    Error::dataset(
        path,
        format!("safetensors header of {n} bytes is larger than the file ({file_len} bytes)"),
    )
}

pub fn parse_safetensors(path: &Path, bytes: &[u8]) -> Result<TensorMap> {
    if bytes.len() < 8 {
        return Err(Error::dataset(
            path,
            format!("{} bytes is too short for a safetensors file", bytes.len()),
        ));
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
    if n > (bytes.len() - 8) as u64 {
        return Err(header_too_long(path, n, bytes.len() as u64));
    }
    let header_end = 8 + n as usize;
    let data = &bytes[header_end..];
    let index = Index::parse(path, &bytes[8..header_end], data.len() as u64)?;
    let mut map = TensorMap::new(path);
    for e in index.entries {
        let values = e.dtype.decode(&data[e.start as usize..e.end as usize]);
        map.insert(e.name, Tensor::new(e.shape, values));
    }
    Ok(map)
}

#[derive(Clone, Copy)]
enum Dtype {
    F32,
    F16,
    Bf16,
}

impl Dtype {
    fn width(self) -> usize {
        match self {
            Dtype::F32 => 4,
            Dtype::F16 | Dtype::Bf16 => 2,
        }
    }

    fn decode(self, raw: &[u8]) -> Vec<f32> {
        match self {
            Dtype::F32 => raw
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4")))
                .collect(),
            Dtype::F16 => raw
                .chunks_exact(2)
                .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
            Dtype::Bf16 => raw
                .chunks_exact(2)
                .map(|c| half::bf16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
        }
    }
}

struct Entry {
    name: String,
    dtype: Dtype,
    shape: Vec<usize>,
    /// Byte range in the data section.
    start: u64,
    end: u64,
}

/// The checked header of a safetensors file.
struct Index {
    entries: Vec<Entry>,
}

impl Index {
    fn parse(path: &Path, header: &[u8], data_len: u64) -> Result<Self> {
        let header: serde_json::Map<String, serde_json::Value> = serde_json::from_slice(header)
            .map_err(|e| Error::dataset(path, format!("safetensors header is not valid JSON: {e}")))?;
        let mut entries = Vec::with_capacity(header.len());
        for (name, info) in &header {
            if name == "__metadata__" || is_batchnorm_counter(name) {
                continue;
            }
            entries.push(Self::entry(path, name, info, data_len)?);
        }
        Ok(Self { entries })
    }

    fn entry(path: &Path, name: &str, info: &serde_json::Value, data_len: u64) -> Result<Entry> {
        let terr = |msg: String| Error::Tensor(TensorError::new(path, name, msg));
        let dtype = match info["dtype"].as_str().ok_or_else(|| terr("no dtype".into()))? {
            "F32" => Dtype::F32,
            "F16" => Dtype::F16,
            "BF16" => Dtype::Bf16,
            other => return Err(terr(format!("dtype {other} is not supported (F32, F16 or BF16)"))),
        };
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
        if offs.len() != 2 || offs[0] > offs[1] || offs[1] > data_len {
            return Err(terr(format!(
                "data_offsets {offs:?} outside the {data_len} data bytes of the file"
            )));
        }
        let numel = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
        let want = numel.and_then(|n| n.checked_mul(dtype.width()));
        let found = offs[1] - offs[0];
        if want != Some(found as usize) {
            return Err(terr(format!(
                "{found} data bytes for shape {shape:?} ({} expected)",
                want.map_or("too many".to_string(), |w| w.to_string())
            )));
        }
        Ok(Entry {
            name: name.to_owned(),
            dtype,
            shape,
            start: offs[0],
            end: offs[1],
        })
    }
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
    for (name, t) in map.iter() {
        let start = data.len();
        match store {
            StoreAs::F32 => t.data.iter().for_each(|v| data.extend_from_slice(&v.to_le_bytes())),
            StoreAs::F16 => t
                .data
                .iter()
                .for_each(|v| data.extend_from_slice(&half::f16::from_f32(*v).to_le_bytes())),
        }
        header.insert(
            name.to_owned(),
            serde_json::json!({
                "dtype": match store { StoreAs::F32 => "F32", StoreAs::F16 => "F16" },
                "shape": t.shape,
                "data_offsets": [start, data.len()],
            }),
        );
    }
    let mut h = serde_json::to_vec(&header).expect("json");
    while !h.len().is_multiple_of(8) {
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
