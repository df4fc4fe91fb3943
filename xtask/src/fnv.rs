//! One hash for checkpoints, the files a run wrote, and the code version (also compiled into
//! `build.rs`, which hashes the sources the binary is built from).

/// 64-bit FNV-1a over 8-byte little-endian words (the tail zero-padded), then the length:
/// fast enough for checkpoints of millions of particles, and any flipped bit changes it.
pub fn hash(bytes: &[u8]) -> u64 {
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut chunks = bytes.chunks_exact(8);
    for c in &mut chunks {
        h = (h ^ u64::from_le_bytes(c.try_into().expect("8 bytes"))).wrapping_mul(PRIME);
    }
    let mut tail = [0u8; 8];
    tail[..chunks.remainder().len()].copy_from_slice(chunks.remainder());
    h = (h ^ u64::from_le_bytes(tail)).wrapping_mul(PRIME);
    (h ^ bytes.len() as u64).wrapping_mul(PRIME)
}
