//! A fast fingerprint of file contents: tells one model (or stream) from another at several
//! GB/s. Not cryptographic: it detects a mix-up, not a forgery.

use crate::{Error, Result};
use std::io::Read;
use std::path::Path;

const K: [u64; 4] = [
    0x9E37_79B9_7F4A_7C15,
    0xC2B2_AE3D_27D4_EB4F,
    0x1656_67B1_9E37_79F9,
    0x85EB_CA77_C2B2_AE63,
];

fn mix(h: u64, w: u64, k: u64) -> u64 {
    (h ^ w).wrapping_mul(k).rotate_left(29)
}

/// Four independent lanes over little-endian words, then the length and a final avalanche.
#[derive(Clone)]
struct Hasher {
    lanes: [u64; 4],
    len: u64,
    tail: Vec<u8>,
}

impl Hasher {
    fn new() -> Self {
        Self {
            lanes: K.map(|k| k.rotate_left(7)),
            len: 0,
            tail: Vec::new(),
        }
    }

    fn update(&mut self, mut data: &[u8]) {
        self.len += data.len() as u64;
        if !self.tail.is_empty() {
            let need = (32 - self.tail.len()).min(data.len());
            self.tail.extend_from_slice(&data[..need]);
            data = &data[need..];
            if self.tail.len() == 32 {
                let t = std::mem::take(&mut self.tail);
                self.block(&t);
            }
        }
        let mut chunks = data.chunks_exact(32);
        for c in &mut chunks {
            self.block(c);
        }
        self.tail.extend_from_slice(chunks.remainder());
    }

    fn block(&mut self, c: &[u8]) {
        for (i, h) in self.lanes.iter_mut().enumerate() {
            let w = u64::from_le_bytes(c[8 * i..8 * i + 8].try_into().expect("8 bytes"));
            *h = mix(*h, w, K[i]);
        }
    }

    fn finish(mut self) -> u64 {
        let tail = std::mem::take(&mut self.tail);
        let mut h = self.len.wrapping_mul(K[0]);
        for (i, b) in tail.iter().enumerate() {
            h = mix(h, *b as u64 ^ ((i as u64) << 8), K[i % 4]);
        }
        for (i, l) in self.lanes.iter().enumerate() {
            h = mix(h, *l, K[i]);
        }
        h ^= h >> 33;
        h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
        h ^ (h >> 33)
    }
}

/// Hex fingerprint of the concatenated contents of `paths` (each file's length mixed in too).
pub fn fingerprint(paths: &[&Path]) -> Result<String> {
    let mut all = Hasher::new();
    let mut buf = vec![0u8; 1 << 20];
    for p in paths {
        let mut f = std::fs::File::open(p).map_err(|e| Error::io(*p, e))?;
        let mut one = Hasher::new();
        loop {
            let n = f.read(&mut buf).map_err(|e| Error::io(*p, e))?;
            if n == 0 {
                break;
            }
            one.update(&buf[..n]);
        }
        all.update(&one.finish().to_le_bytes());
    }
    Ok(format!("{:016x}", all.finish()))
}

/// Hex fingerprint of a byte string (names of things, e.g. an output path).
pub fn fingerprint_bytes(bytes: &[u8]) -> String {
    let mut h = Hasher::new();
    h.update(bytes);
    format!("{:016x}", h.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn of(bytes: &[u8]) -> u64 {
        let mut h = Hasher::new();
        h.update(bytes);
        h.finish()
    }

    #[test]
    fn chunking_does_not_matter_and_every_byte_does() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 37 % 251) as u8).collect();
        let whole = of(&data);
        let mut h = Hasher::new();
        for c in data.chunks(7) {
            h.update(c);
        }
        assert_eq!(h.finish(), whole);
        for i in [0, 31, 32, 500, 999] {
            let mut d = data.clone();
            d[i] ^= 1;
            assert_ne!(of(&d), whole, "byte {i}");
        }
        assert_ne!(of(&data[..999]), whole);
        assert_ne!(of(b""), of(b"\0"));
    }
}
