//! `--shard K/N` and SLURM array tasks: a stable share of a selection's cases.

use anyhow::{Context, Result};

/// Shard `index` (1-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

pub(super) fn parse_shard(s: &str) -> std::result::Result<Shard, String> {
    let bad = || format!("--shard wants K/N with 1 <= K <= N, got '{s}'");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let index: u64 = k.trim().parse().map_err(|_| bad())?;
    let count: u64 = n.trim().parse().map_err(|_| bad())?;
    if count == 0 || index == 0 || index > count {
        return Err(bad());
    }
    Ok(Shard { index, count })
}

impl Shard {
    /// Whether the case `id` belongs to this shard (stable across runs and machines).
    pub fn contains(&self, id: &str) -> bool {
        fnv1a(id) % self.count == self.index - 1
    }
}

/// 64-bit FNV-1a of the bytes of `s`.
pub fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// `--shard`, else the shard of a SLURM array task (1-based from the array's first index).
pub(super) fn shard_from(
    arg: Option<Shard>,
    env: impl Fn(&str) -> Option<String>,
) -> Result<Option<Shard>> {
    if arg.is_some() {
        return Ok(arg);
    }
    let Some(id) = env("SLURM_ARRAY_TASK_ID") else {
        return Ok(None);
    };
    let num = |name: &str| -> Result<Option<u64>> {
        env(name)
            .map(|v| {
                v.trim()
                    .parse::<u64>()
                    .map_err(|_| anyhow::anyhow!("{name} = '{v}' is not a whole number"))
            })
            .transpose()
    };
    let id: u64 = id
        .trim()
        .parse()
        .map_err(|_| anyhow::anyhow!("SLURM_ARRAY_TASK_ID = '{id}' is not a whole number"))?;
    let count = num("SLURM_ARRAY_TASK_COUNT")?
        .context("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not")?;
    let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
    let index = id
        .checked_sub(min)
        .map(|k| k + 1)
        .filter(|&k| k <= count)
        .with_context(|| {
            format!("SLURM array task {id} is outside {min} .. {min} + {count} - 1")
        })?;
    Ok(Some(Shard { index, count }))
}
