//! The part of the zip format `torch.save` writes: stored (uncompressed) entries, found through
//! the central directory, with zip64 sizes and offsets where the archive needs them.

use crate::error::{Result, zip};

/// One stored entry: its name and where its bytes lie in the archive.
pub struct Entry {
    pub name: String,
    pub data: std::ops::Range<usize>,
}

/// The `N` bytes at `at`, or an error saying the archive ends first.
fn field<const N: usize>(b: &[u8], at: usize) -> Result<[u8; N]> {
    b.get(at..at.saturating_add(N))
        .map(|s| s.try_into().expect("N bytes"))
        .ok_or_else(|| {
            zip(format!(
                "truncated: a {N}-byte field at {at} is past the end ({} bytes)",
                b.len()
            ))
        })
}

fn u16_at(b: &[u8], at: usize) -> Result<u16> {
    field(b, at).map(u16::from_le_bytes)
}

fn u32_at(b: &[u8], at: usize) -> Result<u32> {
    field(b, at).map(u32::from_le_bytes)
}

fn u64_at(b: &[u8], at: usize) -> Result<u64> {
    field(b, at).map(u64::from_le_bytes)
}

const EOCD: u32 = 0x0605_4b50;
const EOCD64: u32 = 0x0606_4b50;
const EOCD64_LOCATOR: u32 = 0x0706_4b50;
const CENTRAL: u32 = 0x0201_4b50;
const LOCAL: u32 = 0x0403_4b50;

/// The entries of the archive `b`, in central-directory order.
pub fn entries(b: &[u8]) -> Result<Vec<Entry>> {
    // The end record is in the last 22 + 65535 bytes (its comment is at most 64 KB).
    let from = b.len().saturating_sub(22 + 0xffff);
    let eocd = (from..b.len().saturating_sub(21))
        .rev()
        .find(|&i| u32_at(b, i).ok() == Some(EOCD))
        .ok_or_else(|| zip("no end-of-central-directory record (truncated or not a zip archive)"))?;
    let mut count = u16_at(b, eocd + 10)? as u64;
    let mut dir = u32_at(b, eocd + 16)? as u64;
    if count == 0xffff || dir == 0xffff_ffff {
        // Zip64: the locator sits just before the end record.
        let loc = eocd.checked_sub(20).ok_or_else(|| zip("zip64 locator missing"))?;
        if u32_at(b, loc)? != EOCD64_LOCATOR {
            return Err(zip("zip64 end record announced but its locator is missing"));
        }
        let rec = u64_at(b, loc + 8)? as usize;
        if u32_at(b, rec)? != EOCD64 {
            return Err(zip(format!("no zip64 end record at {rec}")));
        }
        count = u64_at(b, rec + 32)?;
        dir = u64_at(b, rec + 48)?;
    }
    let mut at = dir as usize;
    let mut out = Vec::new();
    for i in 0..count {
        if u32_at(b, at)? != CENTRAL {
            return Err(zip(format!("central directory entry {i} at {at} has a bad signature")));
        }
        let method = u16_at(b, at + 10)?;
        let mut size = u32_at(b, at + 24)? as u64;
        let mut stored = u32_at(b, at + 20)? as u64;
        let mut local = u32_at(b, at + 42)? as u64;
        let (name_len, extra_len, comment_len) = (
            u16_at(b, at + 28)? as usize,
            u16_at(b, at + 30)? as usize,
            u16_at(b, at + 32)? as usize,
        );
        let name_bytes = b
            .get(at + 46..at + 46 + name_len)
            .ok_or_else(|| zip(format!("central directory entry {i}: name past the end")))?;
        let name = String::from_utf8_lossy(name_bytes).into_owned();
        let extra = b
            .get(at + 46 + name_len..at + 46 + name_len + extra_len)
            .ok_or_else(|| zip(format!("{name}: extra field past the end")))?;
        (size, stored, local) = zip64_fields(extra, size, stored, local)?;
        if method != 0 || stored != size {
            return Err(zip(format!(
                "{name}: compressed (method {method}); torch.save stores its entries uncompressed"
            )));
        }
        let local = local as usize;
        if u32_at(b, local)? != LOCAL {
            return Err(zip(format!("{name}: no local header at {local}")));
        }
        let start = local + 30 + u16_at(b, local + 26)? as usize + u16_at(b, local + 28)? as usize;
        let end = start
            .checked_add(size as usize)
            .filter(|&e| e <= b.len())
            .ok_or_else(|| {
                zip(format!(
                    "{name}: {size} bytes from {start} run past the end ({} bytes): truncated",
                    b.len()
                ))
            })?;
        out.push(Entry { name, data: start..end });
        at += 46 + name_len + extra_len + comment_len;
    }
    Ok(out)
}

/// The 64-bit sizes and local-header offset from a zip64 extra field where the 32-bit ones are
/// saturated: the field holds, in this order, those of (size, compressed size, offset) that are.
fn zip64_fields(extra: &[u8], size: u64, stored: u64, local: u64) -> Result<(u64, u64, u64)> {
    const FULL: u64 = 0xffff_ffff;
    let mut at = 0;
    while at + 4 <= extra.len() {
        let (id, len) = (u16_at(extra, at)?, u16_at(extra, at + 2)? as usize);
        if id == 1 {
            let field = &extra[at + 4..(at + 4 + len).min(extra.len())];
            let mut next = 0;
            let mut wide = |v: u64| -> Result<u64> {
                if v != FULL {
                    return Ok(v);
                }
                let w = u64_at(field, next).map_err(|_| zip("zip64 extra field too short"))?;
                next += 8;
                Ok(w)
            };
            return Ok((wide(size)?, wide(stored)?, wide(local)?));
        }
        at += 4 + len;
    }
    Ok((size, stored, local))
}
