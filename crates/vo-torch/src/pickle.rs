//! A pickle reader for state dicts: builds values from the opcodes `torch.save` emits and
//! never executes anything. A global is only a name checked against [`ALLOWED`]; the
//! callables a state dict needs (an `OrderedDict`, rebuilding a tensor view of a storage) are
//! interpreted here; anything else is an error naming what was found.

use crate::error::{Error, Result};
use std::collections::HashMap;

/// Element types of torch storages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    F32,
    F16,
    Bf16,
    F64,
    I64,
    I32,
    I16,
    I8,
    U8,
    Bool,
}

impl Dtype {
    /// From a storage class name (`FloatStorage`, ...).
    fn of_storage(name: &str) -> Option<Dtype> {
        Some(match name {
            "FloatStorage" => Dtype::F32,
            "HalfStorage" => Dtype::F16,
            "BFloat16Storage" => Dtype::Bf16,
            "DoubleStorage" => Dtype::F64,
            "LongStorage" => Dtype::I64,
            "IntStorage" => Dtype::I32,
            "ShortStorage" => Dtype::I16,
            "CharStorage" => Dtype::I8,
            "ByteStorage" => Dtype::U8,
            "BoolStorage" => Dtype::Bool,
            _ => return None,
        })
    }

    pub fn size(self) -> usize {
        match self {
            Dtype::F64 | Dtype::I64 => 8,
            Dtype::F32 | Dtype::I32 => 4,
            Dtype::F16 | Dtype::Bf16 | Dtype::I16 => 2,
            Dtype::I8 | Dtype::U8 | Dtype::Bool => 1,
        }
    }

    /// Element `i` of little-endian `bytes` as f32.
    pub fn get(self, bytes: &[u8], i: usize) -> f32 {
        let b = &bytes[i * self.size()..(i + 1) * self.size()];
        match self {
            Dtype::F32 => f32::from_le_bytes(b.try_into().expect("4")),
            Dtype::F16 => half::f16::from_le_bytes([b[0], b[1]]).to_f32(),
            Dtype::Bf16 => half::bf16::from_le_bytes([b[0], b[1]]).to_f32(),
            Dtype::F64 => f64::from_le_bytes(b.try_into().expect("8")) as f32,
            Dtype::I64 => i64::from_le_bytes(b.try_into().expect("8")) as f32,
            Dtype::I32 => i32::from_le_bytes(b.try_into().expect("4")) as f32,
            Dtype::I16 => i16::from_le_bytes([b[0], b[1]]) as f32,
            Dtype::I8 => b[0] as i8 as f32,
            Dtype::U8 | Dtype::Bool => b[0] as f32,
        }
    }
}

/// A storage a persistent id named: its element type, its key, its length in elements and,
/// for a legacy view, where the view starts in its root storage.
#[derive(Clone, Debug, PartialEq)]
pub struct Storage {
    pub dtype: Dtype,
    pub key: String,
    pub numel: usize,
    pub offset: usize,
}

/// A tensor view of a storage, as `_rebuild_tensor_v2` describes it.
#[derive(Clone, Debug, PartialEq)]
pub struct TensorRef {
    pub storage: Storage,
    pub offset: usize,
    pub size: Vec<usize>,
    pub stride: Vec<usize>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    None,
    Bool(bool),
    Int(i64),
    /// An integer wider than 64 bits (little-endian two's complement), e.g. the legacy magic.
    BigInt(Vec<u8>),
    Float(f64),
    Str(String),
    Bytes(Vec<u8>),
    Tuple(Vec<Value>),
    List(Vec<Value>),
    Dict(Vec<(Value, Value)>),
    /// `module.name` of an allowed global.
    Global(String),
    Storage(Storage),
    Tensor(TensorRef),
}

impl Value {
    /// What a value is, for errors.
    pub fn kind(&self) -> &'static str {
        match self {
            Value::None => "None",
            Value::Bool(_) => "a bool",
            Value::Int(_) | Value::BigInt(_) => "an int",
            Value::Float(_) => "a float",
            Value::Str(_) => "a str",
            Value::Bytes(_) => "bytes",
            Value::Tuple(_) => "a tuple",
            Value::List(_) => "a list",
            Value::Dict(_) => "a dict",
            Value::Global(_) => "a class or function",
            Value::Storage(_) => "a storage",
            Value::Tensor(_) => "a tensor",
        }
    }
}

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

    fn take(&mut self, n: usize) -> Result<&[u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        let Some(end) = end else {
            return Err(self.err(format!("truncated: {n} bytes wanted, {} left", self.b.len() - self.at)));
        };
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }

    fn u16(&mut self) -> Result<u16> {
        let s = self.take(2)?;
        Ok(u16::from_le_bytes([s[0], s[1]]))
    }

    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4")))
    }

    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8")))
    }

    fn string(&mut self, n: usize) -> Result<String> {
        let s = self.take(n)?.to_vec();
        String::from_utf8(s).map_err(|_| self.err("a string that is not UTF-8"))
    }

    /// A text line (GLOBAL's module and name), without its newline.
    fn line(&mut self) -> Result<String> {
        let rest = &self.b[self.at..];
        let n = rest
            .iter()
            .position(|&c| c == b'\n')
            .ok_or_else(|| self.err("truncated: a line without its end"))?;
        let s = self.string(n)?;
        self.at += 1;
        Ok(s)
    }

    /// A copy of the top value, charged against the copy budget.
    fn copy_of_top(&mut self) -> Result<Value> {
        let budget = COPIES_PER_BYTE * self.b.len() + 4096;
        let v = self.top()?.clone();
        self.charge(&v, budget)?;
        Ok(v)
    }

    fn charge(&mut self, v: &Value, budget: usize) -> Result<()> {
        self.copied += weight(v, budget);
        if self.copied > budget {
            return Err(self.err(format!(
                "the pickle copies more than {budget} values through its memo ({} bytes): refused, a state dict never does",
                self.b.len()
            )));
        }
        Ok(())
    }

    fn pop(&mut self) -> Result<Value> {
        if self.marks.last().is_some_and(|&m| m >= self.stack.len()) {
            return Err(self.err("stack underflow (below a mark)"));
        }
        self.stack.pop().ok_or_else(|| self.err("stack underflow"))
    }

    fn top(&mut self) -> Result<&mut Value> {
        let at = self.at;
        self.stack.last_mut().ok_or(Error::Pickle {
            at,
            msg: "stack underflow".into(),
        })
    }

    /// The list on top of the stack, for `op` to add to.
    fn top_list(&mut self, op: &str) -> Result<&mut Vec<Value>> {
        let at = self.at;
        match self.top()? {
            Value::List(l) => Ok(l),
            other => Err(Error::Pickle {
                at,
                msg: format!("{op} to {}", other.kind()),
            }),
        }
    }

    /// The dict on top of the stack, for `op` to add to.
    fn top_dict(&mut self, op: &str) -> Result<&mut Vec<(Value, Value)>> {
        let at = self.at;
        match self.top()? {
            Value::Dict(d) => Ok(d),
            other => Err(Error::Pickle {
                at,
                msg: format!("{op} on {}", other.kind()),
            }),
        }
    }

    /// The values above the last mark, the mark removed.
    fn pop_mark(&mut self) -> Result<Vec<Value>> {
        let m = self.marks.pop().ok_or_else(|| self.err("no mark to pop to"))?;
        Ok(self.stack.split_off(m))
    }

    fn global(&mut self, module: String, name: String) -> Result<Value> {
        if !allowed(&module, &name) {
            return Err(Error::Global {
                at: self.at,
                name: format!("{module}.{name}"),
            });
        }
        Ok(Value::Global(format!("{module}.{name}")))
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

    /// REDUCE: the few callables a state dict is built with.
    fn reduce(&mut self, f: Value, args: Value) -> Result<Value> {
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
mod tests {
    use super::*;

    fn read(bytes: &[u8]) -> Result<Value> {
        let mut none = |_: Value| -> std::result::Result<Value, String> { Err("none here".into()) };
        load(bytes, &mut 0, &mut none)
    }

    fn s(v: &str) -> Value {
        Value::Str(v.into())
    }

    /// Bytes from CPython's `pickle.dumps(..., protocol=2)`.
    #[test]
    fn reads_what_cpython_writes() {
        assert_eq!(
            read(b"\x80\x02}q\x00X\x01\x00\x00\x00aq\x01K\x01s.").unwrap(),
            Value::Dict(vec![(s("a"), Value::Int(1))])
        );
        let od = b"\x80\x02ccollections\nOrderedDict\nq\x00)Rq\x01X\x01\x00\x00\x00wq\x02]q\x03(K\x01G@\x04\x00\x00\x00\x00\x00\x00N\x88es.";
        assert_eq!(
            read(od).unwrap(),
            Value::Dict(vec![(
                s("w"),
                Value::List(vec![Value::Int(1), Value::Float(2.5), Value::None, Value::Bool(true)])
            )])
        );
        let mixed = b"\x80\x02}q\x00(X\x03\x00\x00\x00bigq\x01\x8a\t\x00\x00\x00\x00\x00\x00\x00\x00@X\x03\x00\x00\x00negq\x02J\xfb\xff\xff\xffX\x01\x00\x00\x00tq\x03K\x01K\x02K\x03\x87q\x04u.";
        let Value::Dict(d) = read(mixed).unwrap() else {
            panic!("a dict")
        };
        assert_eq!(d[0].1, Value::BigInt(vec![0, 0, 0, 0, 0, 0, 0, 0, 0x40]));
        assert_eq!(d[1].1, Value::Int(-5));
        assert_eq!(d[2].1, Value::Tuple(vec![Value::Int(1), Value::Int(2), Value::Int(3)]));
    }

    /// The memory attacks: a list doubled 40 times through the memo (a 340-byte file), and
    /// 300 000 nested lists. Both refused with a clear error, memory and stack bounded.
    #[test]
    fn refuses_pickles_that_expand_past_their_size() {
        let mut p = b"\x80\x02]q\x000".to_vec();
        for _ in 0..40 {
            p.extend_from_slice(b"(h\x00h\x00lq\x000");
        }
        p.extend_from_slice(b"h\x00.");
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("copies more than"), "{e}");
        let mut deep = b"\x80\x02".to_vec();
        deep.extend(std::iter::repeat_n(b']', 300_000));
        deep.extend(std::iter::repeat_n(b'a', 299_999));
        deep.push(b'.');
        let e = read(&deep).unwrap_err().to_string();
        assert!(e.contains("values open at once"), "{e}");
        // What a real state dict does with its memo stays well inside the budget.
        let mut fine = b"\x80\x02]q\x00".to_vec();
        for _ in 0..1000 {
            fine.extend_from_slice(b"h\x00K\x01a0");
        }
        fine.push(b'.');
        assert!(read(&fine).is_ok());
    }

    #[test]
    fn refuses_what_a_state_dict_never_holds() {
        let e = read(b"\x80\x02cos\nsystem\nq\x00X\x02\x00\x00\x00lsq\x01\x85q\x02Rq\x03.").unwrap_err();
        assert!(matches!(&e, Error::Global { name, .. } if name == "os.system"), "{e}");
        let e = read(b"\x80\x02cbuiltins\neval\n.").unwrap_err();
        assert!(e.to_string().contains("builtins.eval"), "{e}");
        assert!(
            read(b"\x80\x02}q\x00X\x01\x00\x00\x00")
                .unwrap_err()
                .to_string()
                .contains("truncated")
        );
        assert!(read(b"\x80\x02s.").unwrap_err().to_string().contains("underflow"));
        assert!(read(b"\x80\x02h\x07.").unwrap_err().to_string().contains("memo 7"));
        assert!(read(b"\x80\x02\xff.").unwrap_err().to_string().contains("opcode 0xff"));
        assert!(
            read(b"\x80\x02(K\x01K\x02\x81.")
                .unwrap_err()
                .to_string()
                .contains("object construction")
        );
    }
}
