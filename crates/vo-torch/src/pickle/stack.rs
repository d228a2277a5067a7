//! The machine's reads of the pickle's bytes and its stack, with the budgets that bound them.

use super::{COPIES_PER_BYTE, Machine, Value, allowed, weight};
use crate::error::{Error, Result};

impl Machine<'_, '_> {
    pub(super) fn take(&mut self, n: usize) -> Result<&[u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        let Some(end) = end else {
            return Err(self.err(format!("truncated: {n} bytes wanted, {} left", self.b.len() - self.at)));
        };
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }

    pub(super) fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }

    pub(super) fn u16(&mut self) -> Result<u16> {
        let s = self.take(2)?;
        Ok(u16::from_le_bytes([s[0], s[1]]))
    }

    pub(super) fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4")))
    }

    pub(super) fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8")))
    }

    pub(super) fn string(&mut self, n: usize) -> Result<String> {
        let s = self.take(n)?.to_vec();
        String::from_utf8(s).map_err(|_| self.err("a string that is not UTF-8"))
    }

    /// A text line (GLOBAL's module and name), without its newline.
    pub(super) fn line(&mut self) -> Result<String> {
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
    pub(super) fn copy_of_top(&mut self) -> Result<Value> {
        let budget = COPIES_PER_BYTE * self.b.len() + 4096;
        let v = self.top()?.clone();
        self.charge(&v, budget)?;
        Ok(v)
    }

    pub(super) fn charge(&mut self, v: &Value, budget: usize) -> Result<()> {
        self.copied += weight(v, budget);
        if self.copied > budget {
            return Err(self.err(format!(
                "the pickle copies more than {budget} values through its memo ({} bytes): refused, a state dict never does",
                self.b.len()
            )));
        }
        Ok(())
    }

    pub(super) fn pop(&mut self) -> Result<Value> {
        if self.marks.last().is_some_and(|&m| m >= self.stack.len()) {
            return Err(self.err("stack underflow (below a mark)"));
        }
        self.stack.pop().ok_or_else(|| self.err("stack underflow"))
    }

    pub(super) fn top(&mut self) -> Result<&mut Value> {
        let at = self.at;
        self.stack.last_mut().ok_or(Error::Pickle {
            at,
            msg: "stack underflow".into(),
        })
    }

    /// The list on top of the stack, for `op` to add to.
    pub(super) fn top_list(&mut self, op: &str) -> Result<&mut Vec<Value>> {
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
    pub(super) fn top_dict(&mut self, op: &str) -> Result<&mut Vec<(Value, Value)>> {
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
    pub(super) fn pop_mark(&mut self) -> Result<Vec<Value>> {
        let m = self.marks.pop().ok_or_else(|| self.err("no mark to pop to"))?;
        Ok(self.stack.split_off(m))
    }

    pub(super) fn global(&mut self, module: String, name: String) -> Result<Value> {
        if !allowed(&module, &name) {
            return Err(Error::Global {
                at: self.at,
                name: format!("{module}.{name}"),
            });
        }
        Ok(Value::Global(format!("{module}.{name}")))
    }
}
