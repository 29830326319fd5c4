//! Runs past one machine: a benchmark cut into shards that run anywhere (a Slurm array task, a
//! Ray task, another terminal) and merge into exactly the report of the whole run.
//!
//! - [`Shard`] and [`shard_of`]: which shard a task belongs to. The assignment is a pure function
//!   of the task's key (`"{scenario seed}/{operator}/{condition}/{slot}"`, [`task_key`]) and the
//!   shard count: `SHA-256("microassist/shard/v1/" + key)` read as a little-endian u64, modulo N.
//!   It does not depend on the plan order or on which other tasks the scenario has, so adding an
//!   operator leaves every other task in its shard.
//! - [`shard::run_shard`]: one shard of `bench`: the shard's tasks against every model set, the
//!   sensitivity runs of those tasks, and (in the shard of the first traced task) the figures'
//!   extra episodes; written as `tasks.csv` and a [`part::Part`] (`part.json`).
//! - [`merge::merge`]: checks a set of parts (one scenario, one model set, one build, every task
//!   exactly once) and writes the report the unsharded run writes.
//!
//! Everything a task's result depends on (its seed, the models, the build) is in the part's
//! provenance, so a merge can refuse what would not add up to one experiment.

pub mod merge;
pub mod part;
pub mod shard;
pub mod sweep;

use std::fmt;
use std::io::Read;
use std::path::Path;
use std::str::FromStr;
use std::sync::OnceLock;

use sha2::{Digest, Sha256};

use crate::scenario::{PlannedTask, derive_seed};

/// Domain of the shard assignment hash.
pub const SHARD_DOMAIN: &str = "microassist/shard/v1/";

/// Largest shard count: a million shards of a ten-million-task plan is ten tasks a shard, past
/// which the per-shard start-up (loading or training models) dominates any cluster.
pub const MAX_SHARDS: u32 = 1_000_000;

/// Shard `index` of `count` (`--shard i/N`, 0-based).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct Shard {
    /// 0-based index, `< count`.
    pub index: u32,
    /// Number of shards, ≥ 1.
    pub count: u32,
}

impl Shard {
    /// The whole run as one shard.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Whether the task with `key` is in this shard.
    pub fn owns(&self, key: &str) -> bool {
        shard_of(key, self.count) == self.index
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    /// Parses `i/N` with `0 ≤ i < N ≤` [`MAX_SHARDS`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || format!("`{s}` is not a shard: expected i/N with 0 ≤ i < N, e.g. 0/4");
        let (i, n) = s.trim().split_once('/').ok_or_else(bad)?;
        let index: u32 = i.trim().parse().map_err(|_| bad())?;
        let count: u32 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        if count > MAX_SHARDS {
            return Err(format!(
                "`{s}`: {count} shards is more than {MAX_SHARDS}, taken for a typo"
            ));
        }
        Ok(Self { index, count })
    }
}

/// A task's key, unique within its scenario: `"{scenario seed}/{operator}/{condition}/{slot}"`
/// (the key of its seed with the condition always named, so paired conditions' tasks differ).
pub fn task_key(scenario_seed: u64, task: &PlannedTask) -> String {
    format!(
        "{scenario_seed}/{}/{}/{}",
        task.operator,
        task.condition.name(),
        task.slot
    )
}

/// The shard (of `count`) that a task key belongs to.
pub fn shard_of(key: &str, count: u32) -> u32 {
    (derive_seed(SHARD_DOMAIN, key) % u64::from(count.max(1))) as u32
}

/// SHA-256 of the running executable, hex: the build a part was made by (two builds of the
/// same version from different code differ here). Computed once per process; `"unknown"` when
/// the executable cannot be read.
pub fn build_sha256() -> &'static str {
    static BUILD: OnceLock<String> = OnceLock::new();
    BUILD.get_or_init(|| {
        std::env::current_exe()
            .ok()
            .and_then(|p| file_sha256(&p).ok())
            .unwrap_or_else(|| "unknown".to_string())
    })
}

/// SHA-256 of a text, hex (a sweep file's identity in its parts and outputs).
pub fn sha256_hex(text: &str) -> String {
    hex::encode(Sha256::digest(text.as_bytes()))
}

fn file_sha256(path: &Path) -> std::io::Result<String> {
    let mut f = std::fs::File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hex::encode(hasher.finalize()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_refuse_out_of_range() {
        assert_eq!("2/5".parse(), Ok(Shard { index: 2, count: 5 }));
        assert_eq!(" 0 / 1 ".parse(), Ok(Shard::WHOLE));
        for bad in ["5/5", "1/0", "x/2", "3", "-1/2", "0/2000000"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn a_key_has_one_shard_whatever_the_other_keys() {
        let keys: Vec<String> = (0..200).map(|s| format!("7/A/c/{s}")).collect();
        for n in [1, 2, 3, 7] {
            let owners: Vec<u32> = keys.iter().map(|k| shard_of(k, n)).collect();
            // The same key in a shorter list lands in the same shard.
            let again: Vec<u32> = keys[100..].iter().map(|k| shard_of(k, n)).collect();
            assert_eq!(owners[100..], again[..]);
            // Each shard gets some of 200 keys, and exactly one shard owns each key.
            for i in 0..n {
                let shard = Shard { index: i, count: n };
                let mine = keys.iter().filter(|k| shard.owns(k)).count();
                assert!(mine > 0, "shard {i}/{n} is empty");
            }
        }
        // Pinned (Python: int.from_bytes(sha256(b"microassist/shard/v1/7/A/c/0")[:8], "little")
        // % 10**6): a change of the hash or its domain moves every task to another shard.
        assert_eq!(shard_of("7/A/c/0", 1_000_000), 849_874);
    }
}
