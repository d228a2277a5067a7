//! A pickle reader for state dicts: builds values from the opcodes `torch.save` emits and
//! never executes anything. A global is only a name checked against [`ALLOWED`]; the
//! callables a state dict needs (an `OrderedDict`, rebuilding a tensor view of a storage) are
//! interpreted here; anything else is an error naming what was found.

use crate::error::{Error, Result};
use std::collections::HashMap;

mod reduce;
mod stack;
mod value;

pub use value::{Dtype, Storage, TensorRef, Value};

/// The globals a state dict is made of.
pub const ALLOWED: &[&str] = &[
    "collections.OrderedDict",
    "torch._utils._rebuild_tensor",
    "torch._utils._rebuild_tensor_v2",
    "torch._utils._rebuild_parameter",
    "torch._utils._rebuild_parameter_with_state",
];

fn allowed(module: &str, name: &str) -> bool {
    let full = format!("{module}.{name}");
    ALLOWED.contains(&full.as_str()) || (module == "torch" && Dtype::of_storage(name).is_some())
}

/// Turns a persistent id (the tuple `torch.save` wrote for a storage) into a value.
pub type PersistentLoad<'a> = dyn FnMut(Value) -> std::result::Result<Value, String> + 'a;

/// Reads one pickle from `bytes` starting at `*pos`, leaving `*pos` after its STOP.
pub fn load(bytes: &[u8], pos: &mut usize, persistent: &mut PersistentLoad<'_>) -> Result<Value> {
    Machine {
        b: bytes,
        at: *pos,
        stack: Vec::new(),
        marks: Vec::new(),
        memo: HashMap::new(),
        copied: 0,
        persistent,
    }
    .run()
    .inspect(|(_, end)| *pos = *end)
    .map(|(v, _)| v)
}

/// The storage class named by a persistent id's second field.
pub fn storage_dtype(v: &Value) -> std::result::Result<Dtype, String> {
    match v {
        Value::Global(g) => g
            .strip_prefix("torch.")
            .and_then(Dtype::of_storage)
            .ok_or_else(|| format!("`{g}` is not a storage type")),
        Value::Str(s) => Dtype::of_storage(s).ok_or_else(|| format!("{s:?} is not a storage type")),
        other => Err(format!("storage type is {}", other.kind())),
    }
}

struct Machine<'a, 'p> {
    b: &'a [u8],
    at: usize,
    stack: Vec<Value>,
    marks: Vec<usize>,
    memo: HashMap<u32, Value>,
    /// Values copied by DUP, PUT and GET so far (see [`Machine::copy_of_top`]).
    copied: usize,
    persistent: &'p mut PersistentLoad<'a>,
}

/// Most values on the stack (and marks) at once: a state dict needs a few thousand (pickle
/// batches SETITEMS by 1000); 300 000 nested lists would overflow the stack when dropped.
const MAX_STACK: usize = 10_000;
/// Values copies may make per byte of pickle: memo references copy their value, so a list
/// doubled 40 times through the memo would fill any memory; a state dict copies each key and
/// tensor reference a few times.
const COPIES_PER_BYTE: usize = 64;

/// Values in `v`, counting no further than `limit`.
fn weight(v: &Value, limit: usize) -> usize {
    let mut n = 1;
    let mut todo = vec![v];
    while let Some(v) = todo.pop() {
        match v {
            Value::Tuple(items) | Value::List(items) => todo.extend(items.iter()),
            Value::Dict(kv) => kv.iter().for_each(|(k, v)| todo.extend([k, v])),
            _ => {}
        }
        n += 1;
        if n > limit {
            break;
        }
    }
    n
}

impl Machine<'_, '_> {
    fn err(&self, msg: impl Into<String>) -> Error {
        Error::Pickle {
            at: self.at,
            msg: msg.into(),
        }
    }

    fn run(mut self) -> Result<(Value, usize)> {
        loop {
            if self.stack.len() + self.marks.len() > MAX_STACK {
                return Err(self.err(format!(
                    "more than {MAX_STACK} values open at once (nesting that deep is no state dict)"
                )));
            }
            let op = self.u8()?;
            match op {
                0x80 => {
                    let p = self.u8()?;
                    if p > 5 {
                        return Err(self.err(format!("pickle protocol {p} (at most 5 exists)")));
                    }
                }
                0x95 => {
                    self.u64()?; // FRAME: a length hint only
                }
                b'.' => {
                    let v = self.pop()?;
                    return Ok((v, self.at));
                }
                b'(' => self.marks.push(self.stack.len()),
                b'N' => self.stack.push(Value::None),
                0x88 => self.stack.push(Value::Bool(true)),
                0x89 => self.stack.push(Value::Bool(false)),
                b'J' => {
                    let v = self.u32()? as i32;
                    self.stack.push(Value::Int(v as i64));
                }
                b'K' => {
                    let v = self.u8()?;
                    self.stack.push(Value::Int(v as i64));
                }
                b'M' => {
                    let v = self.u16()?;
                    self.stack.push(Value::Int(v as i64));
                }
                0x8a | 0x8b => {
                    let n = if op == 0x8a {
                        self.u8()? as usize
                    } else {
                        self.u32()? as usize
                    };
                    let bytes = self.take(n)?.to_vec();
                    self.stack.push(long(bytes));
                }
                b'G' => {
                    let v = f64::from_be_bytes(self.take(8)?.try_into().expect("8"));
                    self.stack.push(Value::Float(v));
                }
                b'X' | 0x8c | 0x8d => {
                    let n = match op {
                        b'X' => self.u32()? as usize,
                        0x8c => self.u8()? as usize,
                        _ => self.u64()? as usize,
                    };
                    let s = self.string(n)?;
                    self.stack.push(Value::Str(s));
                }
                b'T' | b'U' | b'B' | b'C' | 0x8e => {
                    let n = match op {
                        b'U' | b'C' => self.u8()? as usize,
                        0x8e => self.u64()? as usize,
                        _ => self.u32()? as usize,
                    };
                    let s = self.take(n)?.to_vec();
                    // BINSTRING / SHORT_BINSTRING are Python 2 str: text in a state dict's keys.
                    self.stack.push(match op {
                        b'T' | b'U' => Value::Str(String::from_utf8_lossy(&s).into_owned()),
                        _ => Value::Bytes(s),
                    });
                }
                b')' => self.stack.push(Value::Tuple(Vec::new())),
                b't' => {
                    let items = self.pop_mark()?;
                    self.stack.push(Value::Tuple(items));
                }
                0x85..=0x87 => {
                    let n = (op - 0x84) as usize;
                    let mut items = Vec::with_capacity(n);
                    for _ in 0..n {
                        items.push(self.pop()?);
                    }
                    items.reverse();
                    self.stack.push(Value::Tuple(items));
                }
                b']' => self.stack.push(Value::List(Vec::new())),
                b'l' => {
                    let items = self.pop_mark()?;
                    self.stack.push(Value::List(items));
                }
                b'}' => self.stack.push(Value::Dict(Vec::new())),
                b'd' => {
                    let items = self.pop_mark()?;
                    let pairs = pairs(items).map_err(|m| self.err(m))?;
                    self.stack.push(Value::Dict(pairs));
                }
                b'a' => {
                    let v = self.pop()?;
                    self.top_list("APPEND")?.push(v);
                }
                b'e' => {
                    let items = self.pop_mark()?;
                    self.top_list("APPENDS")?.extend(items);
                }
                b's' => {
                    let v = self.pop()?;
                    let k = self.pop()?;
                    self.top_dict("SETITEM")?.push((k, v));
                }
                b'u' => {
                    let items = self.pop_mark()?;
                    let more = pairs(items).map_err(|m| self.err(m))?;
                    self.top_dict("SETITEMS")?.extend(more);
                }
                b'0' => {
                    self.pop()?;
                }
                b'1' => {
                    self.pop_mark()?;
                }
                b'2' => {
                    let v = self.copy_of_top()?;
                    self.stack.push(v);
                }
                b'p' => {
                    let line = self.line()?;
                    let i = line
                        .parse::<u32>()
                        .map_err(|_| self.err("a PUT index that is not a number"))?;
                    let v = self.copy_of_top()?;
                    self.memo.insert(i, v);
                }
                b'q' | b'r' => {
                    let i = if op == b'q' { self.u8()? as u32 } else { self.u32()? };
                    let v = self.copy_of_top()?;
                    self.memo.insert(i, v);
                }
                0x94 => {
                    let i = self.memo.len() as u32;
                    let v = self.copy_of_top()?;
                    self.memo.insert(i, v);
                }
                b'g' | b'h' | b'j' => {
                    let i = match op {
                        b'g' => {
                            let line = self.line()?;
                            line.parse::<u32>()
                                .map_err(|_| self.err("a GET index that is not a number"))?
                        }
                        b'h' => self.u8()? as u32,
                        _ => self.u32()?,
                    };
                    let v = self
                        .memo
                        .get(&i)
                        .cloned()
                        .ok_or_else(|| self.err(format!("memo {i} was never stored")))?;
                    self.charge(&v, COPIES_PER_BYTE * self.b.len() + 4096)?;
                    self.stack.push(v);
                }
                b'c' => {
                    let module = self.line()?;
                    let name = self.line()?;
                    let g = self.global(module, name)?;
                    self.stack.push(g);
                }
                0x93 => {
                    let name = self.pop()?;
                    let module = self.pop()?;
                    match (module, name) {
                        (Value::Str(m), Value::Str(n)) => {
                            let g = self.global(m, n)?;
                            self.stack.push(g);
                        }
                        _ => return Err(self.err("STACK_GLOBAL of values that are not strings")),
                    }
                }
                b'Q' => {
                    let pid = self.pop()?;
                    let v = (self.persistent)(pid).map_err(|m| self.err(format!("persistent id: {m}")))?;
                    self.stack.push(v);
                }
                b'R' => {
                    let args = self.pop()?;
                    let f = self.pop()?;
                    let v = self.reduce(f, args)?;
                    self.stack.push(v);
                }
                b'b' => {
                    // BUILD: attributes of a dict (a state dict's `_metadata`) or a tensor;
                    // they carry nothing the weights need.
                    let _state = self.pop()?;
                    let at = self.at;
                    match self.top()? {
                        Value::Dict(_) | Value::Tensor(_) => {}
                        other => {
                            return Err(Error::Pickle {
                                at,
                                msg: format!("BUILD on {}", other.kind()),
                            });
                        }
                    }
                }
                b'P' => return Err(self.err("a text persistent id (protocol 0), which torch.save does not write")),
                0x81 | 0x92 | b'i' | b'o' => {
                    return Err(
                        self.err("an object construction (NEWOBJ/INST/OBJ): a pickled object, not a state dict")
                    );
                }
                other => return Err(self.err(format!("unknown or unsupported opcode 0x{other:02x}"))),
            }
        }
    }
}

/// LONG1 / LONG4: little-endian two's complement.
fn long(bytes: Vec<u8>) -> Value {
    if bytes.len() <= 8 {
        let neg = bytes.last().is_some_and(|b| b & 0x80 != 0);
        let mut full = [if neg { 0xff } else { 0 }; 8];
        full[..bytes.len()].copy_from_slice(&bytes);
        Value::Int(i64::from_le_bytes(full))
    } else {
        Value::BigInt(bytes)
    }
}

fn pairs(items: Vec<Value>) -> std::result::Result<Vec<(Value, Value)>, String> {
    if !items.len().is_multiple_of(2) {
        return Err("an odd number of values for key/value pairs".into());
    }
    let mut it = items.into_iter();
    let mut out = Vec::new();
    while let (Some(k), Some(v)) = (it.next(), it.next()) {
        out.push((k, v));
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
