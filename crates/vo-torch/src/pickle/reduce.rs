//! REDUCE: the few callables a state dict is built with, interpreted (never called).

use super::{Machine, TensorRef, Value};
use crate::error::{Error, Result};

impl Machine<'_, '_> {
    /// REDUCE: the few callables a state dict is built with.
    pub(super) fn reduce(&mut self, f: Value, args: Value) -> Result<Value> {
        let Value::Global(name) = f else {
            return Err(self.err(format!("REDUCE of {}", f.kind())));
        };
        let Value::Tuple(args) = args else {
            return Err(self.err(format!("{name} called with {} instead of a tuple", args.kind())));
        };
        let bad = |what: &str| Error::Pickle {
            at: self.at,
            msg: format!("{name}: {what}"),
        };
        match name.as_str() {
            "collections.OrderedDict" => match args.as_slice() {
                [] => Ok(Value::Dict(Vec::new())),
                [Value::List(items)] => {
                    let flat = items
                        .iter()
                        .map(|p| match p {
                            Value::Tuple(kv) | Value::List(kv) if kv.len() == 2 => Ok(kv.clone()),
                            _ => Err(bad("an item that is not a pair")),
                        })
                        .collect::<Result<Vec<_>>>()?;
                    Ok(Value::Dict(
                        flat.into_iter().map(|kv| (kv[0].clone(), kv[1].clone())).collect(),
                    ))
                }
                _ => Err(bad("unexpected arguments")),
            },
            "torch._utils._rebuild_tensor" | "torch._utils._rebuild_tensor_v2" => {
                let (storage, offset, size, stride) = match args.as_slice() {
                    [Value::Storage(s), Value::Int(o), size, stride, ..] => (s.clone(), *o, size, stride),
                    _ => return Err(bad("arguments are not (storage, offset, size, stride, ...)")),
                };
                let dims = |v: &Value| -> Option<Vec<usize>> {
                    match v {
                        Value::Tuple(d) | Value::List(d) => d
                            .iter()
                            .map(|x| match x {
                                Value::Int(i) if *i >= 0 => Some(*i as usize),
                                _ => None,
                            })
                            .collect(),
                        _ => None,
                    }
                };
                let (Some(size), Some(stride)) = (dims(size), dims(stride)) else {
                    return Err(bad("size or stride is not a tuple of non-negative ints"));
                };
                if size.len() != stride.len() || offset < 0 {
                    return Err(bad("size and stride of different lengths, or a negative offset"));
                }
                Ok(Value::Tensor(TensorRef {
                    storage,
                    offset: offset as usize,
                    size,
                    stride,
                }))
            }
            "torch._utils._rebuild_parameter" | "torch._utils._rebuild_parameter_with_state" => match args.first() {
                Some(t @ Value::Tensor(_)) => Ok(t.clone()),
                _ => Err(bad("its data is not a tensor")),
            },
            _ => Err(bad(
                "cannot be called (a storage type is only named by a persistent id)",
            )),
        }
    }
}
