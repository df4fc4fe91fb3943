//! Checkpoint files: a JSON header (spec, code version, run progress, solver scalars) and the
//! solver's arrays as raw little-endian words, closed by a checksum over everything before it.
//!
//! Layout: `MAGIC`, header length (u64), header JSON, then per array: name length (u32), name,
//! kind (u8: 0 = f64, 1 = u32), element count (u64), elements; last the checksum (u64).
//! Written through a temporary file and a rename, so a checkpoint on disk is always whole.

use anyhow::{Context, Result, bail, ensure};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

use crate::record::{RunSpec, code_version, write_atomic};

const MAGIC: &[u8; 16] = b"sphbench-ckpt-1\n";

pub use crate::fnv::hash;

/// Where a run stood when the checkpoint was written (besides the solver state).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Progress {
    /// Index of the next output/series stop to reach.
    pub next_stop: usize,
    pub snapshots: Vec<String>,
    pub exact: Vec<String>,
    /// With `--paraview`: the `.vtu` files written (time, name in paraview/).
    #[serde(default)]
    pub paraview: Option<Vec<(f64, String)>>,
    pub series: BTreeMap<String, Vec<(f64, f64)>>,
    /// [`hash`] of every file written so far (snapshots, exact curves, ParaView files), by
    /// path in the run directory: a resume refuses a run whose files are not these. (Default:
    /// so that a checkpoint of an older version is refused for its version, not its header.)
    #[serde(default)]
    pub files: BTreeMap<String, u64>,
    /// Solver wall seconds so far.
    pub wall_seconds: f64,
    /// Where the run was made: one entry per process that ran part of it (the first run,
    /// then each resume), so a record continued on another machine says so.
    #[serde(default)]
    pub segments: Vec<Segment>,
}

/// One process's share of a run: the machine and threads it ran on, and the step it began at.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Segment {
    pub host: String,
    /// Logical cores the machine offered the process (`available_parallelism`).
    pub machine_cores: usize,
    pub threads: usize,
    pub from_step: u64,
}

impl Segment {
    /// This process, running with `threads` pool threads from step `from_step`.
    pub fn here(threads: usize, from_step: u64) -> Self {
        Segment {
            host: crate::lock::host(),
            machine_cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            threads,
            from_step,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Header {
    pub code_version: String,
    pub crate_version: String,
    /// "sph" or "fvm" ([`crate::solver::Solver::kind`]).
    pub solver: String,
    pub spec: RunSpec,
    pub progress: Progress,
    /// The solver's scalars.
    pub scalars: serde_json::Value,
}

enum Array {
    F64(Vec<f64>),
    U32(Vec<u32>),
}

/// A checkpoint in memory: header plus named arrays.
pub struct Checkpoint {
    pub header: Header,
    arrays: BTreeMap<String, Array>,
}

impl Checkpoint {
    pub fn new(header: Header) -> Self {
        Self {
            header,
            arrays: BTreeMap::new(),
        }
    }

    pub fn put_f64(&mut self, name: &str, v: Vec<f64>) {
        self.arrays.insert(name.into(), Array::F64(v));
    }

    pub fn put_u32(&mut self, name: &str, v: Vec<u32>) {
        self.arrays.insert(name.into(), Array::U32(v));
    }

    pub fn take_f64(&mut self, name: &str) -> Result<Vec<f64>> {
        match self.arrays.remove(name) {
            Some(Array::F64(v)) => Ok(v),
            _ => bail!("checkpoint has no f64 array '{name}'"),
        }
    }

    pub fn take_u32(&mut self, name: &str) -> Result<Vec<u32>> {
        match self.arrays.remove(name) {
            Some(Array::U32(v)) => Ok(v),
            _ => bail!("checkpoint has no u32 array '{name}'"),
        }
    }

    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let header = serde_json::to_vec(&self.header)?;
        let size: usize = self
            .arrays
            .values()
            .map(|a| match a {
                Array::F64(v) => 8 * v.len(),
                Array::U32(v) => 4 * v.len(),
            })
            .sum();
        let mut b = Vec::with_capacity(MAGIC.len() + header.len() + size + 64 * 16);
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&(header.len() as u64).to_le_bytes());
        b.extend_from_slice(&header);
        for (name, a) in &self.arrays {
            b.extend_from_slice(&(name.len() as u32).to_le_bytes());
            b.extend_from_slice(name.as_bytes());
            match a {
                Array::F64(v) => {
                    b.push(0);
                    b.extend_from_slice(&(v.len() as u64).to_le_bytes());
                    v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
                }
                Array::U32(v) => {
                    b.push(1);
                    b.extend_from_slice(&(v.len() as u64).to_le_bytes());
                    v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
                }
            }
        }
        let h = hash(&b);
        b.extend_from_slice(&h.to_le_bytes());
        Ok(b)
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self> {
        ensure!(
            b.len() >= MAGIC.len() + 16 && &b[..MAGIC.len()] == MAGIC,
            "not a sphbench checkpoint (or a format this version does not read)"
        );
        let (body, sum) = b.split_at(b.len() - 8);
        ensure!(
            hash(body) == u64::from_le_bytes(sum.try_into().expect("8 bytes")),
            "checksum mismatch: the checkpoint is corrupt or truncated"
        );
        let mut r = Cursor {
            b: body,
            at: MAGIC.len(),
        };
        let len = r.u64()? as usize;
        let header: Header =
            serde_json::from_slice(r.take(len)?).context("checkpoint header is not valid")?;
        let mut arrays = BTreeMap::new();
        while r.at < body.len() {
            let nlen = r.u32()? as usize;
            let name = String::from_utf8(r.take(nlen)?.to_vec())?;
            let kind = r.take(1)?[0];
            let count = r.u64()? as usize;
            let a = match kind {
                0 => Array::F64(
                    r.take(count.checked_mul(8).context("array too long")?)?
                        .chunks_exact(8)
                        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                        .collect(),
                ),
                1 => Array::U32(
                    r.take(count.checked_mul(4).context("array too long")?)?
                        .chunks_exact(4)
                        .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
                        .collect(),
                ),
                k => bail!("array '{name}' has unknown kind {k}"),
            };
            arrays.insert(name, a);
        }
        Ok(Self { header, arrays })
    }

    pub fn write(&self, path: &Path) -> Result<usize> {
        let bytes = self.to_bytes()?;
        write_atomic(path, &bytes)?;
        Ok(bytes.len())
    }

    /// Read and check a checkpoint: whole, and written by this code version.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        let c = Self::from_bytes(&bytes)
            .with_context(|| format!("{} is not a usable checkpoint", path.display()))?;
        let now = code_version();
        ensure!(
            c.header.code_version == now,
            "{} was written by code version {}, this is {now}: a resumed run would not match \
             an uninterrupted one (rerun with --force to start again)",
            path.display(),
            c.header.code_version
        );
        Ok(c)
    }
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        let end = end.context("checkpoint ends early")?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into()?))
    }
    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> Header {
        Header {
            code_version: "v".into(),
            crate_version: "0".into(),
            solver: "sph".into(),
            spec: serde_json::from_value(serde_json::json!({
                "problem": "sod", "scheme": "ssph", "gradient": "std", "limiter": null,
                "kernel": "quintic", "neighbours": 7.0, "n": 100, "t_end": 0.2,
                "dimension": 1
            }))
            .unwrap(),
            progress: Progress::default(),
            scalars: serde_json::json!({"t": 0.1}),
        }
    }

    #[test]
    fn round_trip_and_corruption() {
        let mut c = Checkpoint::new(header());
        c.put_f64("a", vec![1.0, -0.0, f64::MIN_POSITIVE, 1e300]);
        c.put_u32("b", vec![7, u32::MAX]);
        let bytes = c.to_bytes().unwrap();
        let mut back = Checkpoint::from_bytes(&bytes).unwrap();
        assert_eq!(back.header, header());
        let a = back.take_f64("a").unwrap();
        assert_eq!(
            a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            [1.0, -0.0, f64::MIN_POSITIVE, 1e300].map(f64::to_bits)
        );
        assert_eq!(back.take_u32("b").unwrap(), [7, u32::MAX]);
        assert!(back.take_f64("b").is_err());
        // every flipped byte and every truncation is refused
        for k in [0, 20, bytes.len() / 2, bytes.len() - 9, bytes.len() - 1] {
            let mut bad = bytes.clone();
            bad[k] ^= 0x10;
            assert!(Checkpoint::from_bytes(&bad).is_err(), "flip at {k}");
        }
        for len in [0, 10, bytes.len() / 2, bytes.len() - 1] {
            assert!(
                Checkpoint::from_bytes(&bytes[..len]).is_err(),
                "cut at {len}"
            );
        }
    }

    #[test]
    fn hash_sees_every_byte_and_the_length() {
        let a = hash(b"0123456789");
        assert_ne!(a, hash(b"0123456788"));
        assert_ne!(hash(b"abc"), hash(b"abc\0"));
        assert_eq!(a, hash(b"0123456789"));
    }
}
