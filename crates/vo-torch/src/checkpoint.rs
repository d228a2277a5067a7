//! The two `torch.save` layouts and the state dict inside them.
//!
//! - zip (PyTorch ≥ 1.6): `<name>/data.pkl` is the pickle; a storage's persistent id is
//!   `('storage', type, key, location, numel)` and its bytes are the entry `<name>/data/<key>`.
//! - legacy (PyTorch 0.4-1.5): four pickles in a row (a magic number, the protocol version
//!   1001, system info, the object, whose storages' ids are `('storage', type, key, location,
//!   numel, view)`), then the list of storage keys, then per key its element count (i64) and
//!   its bytes.

use crate::error::{Error, Result};
use crate::pickle::{self, Dtype, Storage, TensorRef, Value};
use crate::zip;
use std::collections::HashMap;
use vo_io::tensors::{Tensor, TensorMap};

/// Which layout a checkpoint had.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Zip,
    Legacy,
}

/// The state dict of a checkpoint, as f32 tensors under their names (a DataParallel `module.`
/// prefix removed), and where it was found.
pub struct Checkpoint {
    pub format: Format,
    pub tensors: TensorMap,
    /// `None` for a bare state dict, else the key it was under (`state_dict`, ...).
    pub nested_in: Option<String>,
    pub stripped_prefix: bool,
}

/// The magic number a legacy checkpoint starts with, as pickle's LONG1 bytes.
const LEGACY_MAGIC: [u8; 10] = [0x6c, 0xfc, 0x9c, 0x46, 0xf9, 0x20, 0x6a, 0xa8, 0x50, 0x19];

/// Keys a training script nests its model's state dict under.
const NESTED: &[&str] = &["state_dict", "model_state_dict", "model"];

/// Parses a checkpoint's bytes; `source` names it in the tensor map.
pub fn parse(bytes: &[u8], source: &std::path::Path) -> Result<Checkpoint> {
    let (format, top, data) = if bytes.starts_with(b"PK\x03\x04") {
        let (top, data) = zip_layout(bytes)?;
        (Format::Zip, top, data)
    } else if bytes.first() == Some(&0x80) {
        let (top, data) = legacy_layout(bytes)?;
        (Format::Legacy, top, data)
    } else if bytes.len() > 262 && &bytes[257..262] == b"ustar" {
        return Err(Error::NotACheckpoint(
            "a tar archive: the format of PyTorch before 0.4, which this reader does not take; load and re-save it with a newer PyTorch".into(),
        ));
    } else {
        return Err(Error::NotACheckpoint(format!(
            "it starts with {:02x?}, neither a zip archive (PyTorch ≥ 1.6) nor a pickle (PyTorch 0.4-1.5)",
            &bytes[..bytes.len().min(4)]
        )));
    };
    let (dict, nested_in) = state_dict(top)?;
    let stripped_prefix = !dict.is_empty() && dict.iter().all(|(k, _)| k.starts_with("module."));
    let mut tensors = TensorMap::new(source);
    // Memory bounded by the file's content: views may share a storage (tied weights), but
    // all of them together may not hold more than twice the elements the storages have.
    let mut storages: HashMap<&str, usize> = HashMap::new();
    for (_, t) in &dict {
        storages.insert(t.storage.key.as_str(), t.storage.numel);
    }
    let allowed = 2 * storages.values().sum::<usize>() + (1 << 18);
    let mut taken = 0usize;
    for (_, t) in &dict {
        taken = taken.saturating_add(t.size.iter().product::<usize>());
    }
    if taken > allowed {
        return Err(Error::StateDict(format!(
            "its {} tensors view {taken} elements of storages holding {}: a state dict does not reuse its data that often",
            dict.len(),
            storages.values().sum::<usize>()
        )));
    }
    for (name, t) in dict {
        let name = if stripped_prefix {
            name["module.".len()..].to_owned()
        } else {
            name
        };
        let bytes = data.get(&t.storage.key).copied().ok_or_else(|| Error::Tensor {
            name: name.clone(),
            msg: format!("its storage {:?} has no data in the file", t.storage.key),
        })?;
        let values = materialize(&t, bytes).map_err(|msg| Error::Tensor {
            name: name.clone(),
            msg,
        })?;
        tensors.insert(name, Tensor::new(t.size.clone(), values));
    }
    Ok(Checkpoint {
        format,
        tensors,
        nested_in,
        stripped_prefix,
    })
}

/// The pickle of a zip checkpoint and its storages' bytes by key.
fn zip_layout(bytes: &[u8]) -> Result<(Value, HashMap<String, &[u8]>)> {
    let entries = zip::entries(bytes)?;
    let pkl = entries
        .iter()
        .find(|e| e.name == "data.pkl" || e.name.ends_with("/data.pkl"))
        .ok_or_else(|| Error::NotACheckpoint("a zip archive without a data.pkl entry".into()))?;
    let prefix = &pkl.name[..pkl.name.len() - "data.pkl".len()];
    if let Some(order) = entries.iter().find(|e| e.name == format!("{prefix}byteorder")) {
        let order = String::from_utf8_lossy(&bytes[order.data.clone()]);
        if order.trim() != "little" {
            return Err(Error::NotACheckpoint(format!(
                "saved {} endian; only little endian is read",
                order.trim()
            )));
        }
    }
    let mut persistent = |pid: Value| -> std::result::Result<Value, String> {
        match pid {
            Value::Tuple(f) if f.len() == 5 && f[0] == Value::Str("storage".into()) => {
                let (Value::Str(key), Value::Int(numel)) = (&f[2], &f[4]) else {
                    return Err("key or size of the wrong type".into());
                };
                Ok(Value::Storage(Storage {
                    dtype: pickle::storage_dtype(&f[1])?,
                    key: key.clone(),
                    numel: usize::try_from(*numel).map_err(|_| "negative size")?,
                    offset: 0,
                }))
            }
            other => Err(format!(
                "{} that is not ('storage', type, key, location, size)",
                other.kind()
            )),
        }
    };
    let mut pos = pkl.data.start;
    let top = pickle::load(&bytes[..pkl.data.end], &mut pos, &mut persistent)?;
    let data_dir = format!("{prefix}data/");
    let data = entries
        .iter()
        .filter_map(|e| {
            e.name
                .strip_prefix(&data_dir)
                .map(|k| (k.to_owned(), &bytes[e.data.clone()]))
        })
        .collect();
    Ok((top, data))
}

/// The object of a legacy checkpoint and its storages' bytes by key.
fn legacy_layout(bytes: &[u8]) -> Result<(Value, HashMap<String, &[u8]>)> {
    let mut none = |_: Value| -> std::result::Result<Value, String> { Err("not expected here".into()) };
    let mut pos = 0;
    let magic = pickle::load(bytes, &mut pos, &mut none)?;
    if magic != Value::BigInt(LEGACY_MAGIC.to_vec()) {
        return Err(Error::NotACheckpoint(format!(
            "a pickle, but not a torch.save one (it starts with {}, not torch's magic number)",
            magic.kind()
        )));
    }
    match pickle::load(bytes, &mut pos, &mut none)? {
        Value::Int(1001) => {}
        v => {
            return Err(Error::NotACheckpoint(format!(
                "legacy protocol version {v:?}, not 1001"
            )));
        }
    }
    if let Value::Dict(info) = pickle::load(bytes, &mut pos, &mut none)? {
        let little = info.iter().find(|(k, _)| *k == Value::Str("little_endian".into()));
        if let Some((_, Value::Bool(false))) = little {
            return Err(Error::NotACheckpoint(
                "saved big endian; only little endian is read".into(),
            ));
        }
    }
    let mut dtypes: HashMap<String, Dtype> = HashMap::new();
    let mut persistent = |pid: Value| -> std::result::Result<Value, String> {
        let Value::Tuple(f) = pid else {
            return Err(format!("{} instead of a tuple", pid.kind()));
        };
        if f.len() != 6 || f[0] != Value::Str("storage".into()) {
            return Err("not ('storage', type, key, location, size, view)".into());
        }
        let (Value::Str(key), Value::Int(numel)) = (&f[2], &f[4]) else {
            return Err("key or size of the wrong type".into());
        };
        let dtype = pickle::storage_dtype(&f[1])?;
        dtypes.insert(key.clone(), dtype);
        let (numel, offset) = match &f[5] {
            Value::None => (*numel, 0),
            Value::Tuple(v) => match v.as_slice() {
                [_, Value::Int(off), Value::Int(size)] => (*size, *off),
                _ => return Err("a view that is not (key, offset, size)".into()),
            },
            other => return Err(format!("a view that is {}", other.kind())),
        };
        Ok(Value::Storage(Storage {
            dtype,
            key: key.clone(),
            numel: usize::try_from(numel).map_err(|_| "negative size")?,
            offset: usize::try_from(offset).map_err(|_| "negative view offset")?,
        }))
    };
    let top = pickle::load(bytes, &mut pos, &mut persistent)?;
    let Value::List(keys) = pickle::load(bytes, &mut pos, &mut none)? else {
        return Err(Error::NotACheckpoint(
            "legacy checkpoint without its list of storage keys".into(),
        ));
    };
    let mut data = HashMap::new();
    for key in keys {
        let Value::Str(key) = key else {
            return Err(Error::NotACheckpoint("a storage key that is not a string".into()));
        };
        let dtype = *dtypes
            .get(&key)
            .ok_or_else(|| Error::NotACheckpoint(format!("storage {key:?} listed but never used")))?;
        let truncated =
            |what: &str| Error::NotACheckpoint(format!("truncated: storage {key:?}'s {what} runs past the end"));
        let n = bytes.get(pos..pos + 8).ok_or_else(|| truncated("size"))?;
        let n = u64::from_le_bytes(n.try_into().expect("8")) as usize;
        let len = n.checked_mul(dtype.size()).ok_or_else(|| truncated("size"))?;
        let end = pos + 8 + len;
        data.insert(key.clone(), bytes.get(pos + 8..end).ok_or_else(|| truncated("data"))?);
        pos = end;
    }
    Ok((top, data))
}

/// Tensors under their state-dict names, in file order.
type Named = Vec<(String, TensorRef)>;

/// The tensors of the state dict in `top` (possibly under one of [`NESTED`]).
fn state_dict(top: Value) -> Result<(Named, Option<String>)> {
    let Value::Dict(items) = top else {
        return Err(Error::StateDict(format!(
            "the checkpoint holds {}, not a state dict",
            top.kind()
        )));
    };
    let key = |k: &Value| match k {
        Value::Str(s) => Some(s.clone()),
        _ => None,
    };
    let keys: Vec<String> = items.iter().filter_map(|(k, _)| key(k)).collect();
    if keys.iter().any(|k| k == "param_groups") && keys.iter().any(|k| k == "state") {
        return Err(Error::StateDict(
            "an optimizer's state (keys `state`, `param_groups`), not a model's: import the model file instead".into(),
        ));
    }
    let nested = items.iter().find_map(|(k, v)| match (key(k), v) {
        (Some(k), Value::Dict(inner)) if NESTED.contains(&k.as_str()) => Some((k, inner.clone())),
        _ => None,
    });
    if let Some((name, inner)) = nested {
        return Ok((tensors_of(inner, Some(&name))?, Some(name)));
    }
    Ok((tensors_of(items, None)?, None))
}

fn tensors_of(items: Vec<(Value, Value)>, under: Option<&str>) -> Result<Named> {
    let place = under.map_or(String::new(), |u| format!(" (under `{u}`)"));
    let mut out = Vec::with_capacity(items.len());
    for (k, v) in items {
        let Value::Str(name) = k else {
            return Err(Error::StateDict(format!(
                "a key that is {}{place}, not a tensor name",
                k.kind()
            )));
        };
        match v {
            Value::Tensor(t) => out.push((name, t)),
            other => {
                let keys = if under.is_none() {
                    format!("; keys nested models are looked for: {NESTED:?}")
                } else {
                    String::new()
                };
                return Err(Error::StateDict(format!(
                    "`{name}`{place} holds {}, not a tensor: not a model's state dict{keys}",
                    other.kind()
                )));
            }
        }
    }
    if out.is_empty() {
        return Err(Error::StateDict(format!("an empty dict{place}: no tensors")));
    }
    Ok(out)
}

/// The elements of a view, row-major, as f32.
fn materialize(t: &TensorRef, bytes: &[u8]) -> std::result::Result<Vec<f32>, String> {
    let s = &t.storage;
    // A state dict's tensors do not overlap themselves: more elements than the storage holds
    // (zero strides, or sizes that overflow) is a file not to trust with an allocation.
    let n = t
        .size
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .filter(|&n| n <= s.numel)
        .ok_or_else(|| {
            format!(
                "a view of size {:?} has more elements than its {}-element storage",
                t.size, s.numel
            )
        })?;
    let need = s
        .offset
        .checked_add(s.numel)
        .filter(|n| n.checked_mul(s.dtype.size()).is_some());
    let Some(need) = need else {
        return Err(format!(
            "a storage view of {} elements at {} overflows",
            s.numel, s.offset
        ));
    };
    if bytes.len() < need * s.dtype.size() {
        return Err(format!(
            "its storage has {} bytes, {} elements of {:?} need {}",
            bytes.len(),
            need,
            s.dtype,
            need * s.dtype.size()
        ));
    }
    if n == 0 {
        return Ok(Vec::new());
    }
    let last = t.size.iter().zip(&t.stride).try_fold(t.offset, |a, (d, st)| {
        (d - 1).checked_mul(*st).and_then(|x| a.checked_add(x))
    });
    if last.is_none_or(|l| l >= s.numel) {
        return Err(format!(
            "the view (offset {}, size {:?}, stride {:?}) reaches past its {}-element storage",
            t.offset, t.size, t.stride, s.numel
        ));
    }
    let mut out = Vec::with_capacity(n);
    let mut index = vec![0usize; t.size.len()];
    for _ in 0..n {
        let at = s.offset + t.offset + index.iter().zip(&t.stride).map(|(i, st)| i * st).sum::<usize>();
        out.push(s.dtype.get(bytes, at));
        for d in (0..index.len()).rev() {
            index[d] += 1;
            if index[d] < t.size[d] {
                break;
            }
            index[d] = 0;
        }
    }
    Ok(out)
}
