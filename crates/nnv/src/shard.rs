//! Deterministic sharding of a verification run (`dlguard verify --shard K/N`, `dlguard merge`,
//! `dlguard.ray`): the one definition of what a shard is and which work items it covers.
//!
//! The work items of a run are the engine's input groups in [`crate::query::groups`]' order: for
//! a polynomial property one per skeleton cube (tiles in the tiling's order, cubes in the
//! skeleton's), for a VNN-LIB property one per distinct input box of its DNF. The tiling and the
//! skeleton are sequential and deterministic, so the list is fixed by the network, the
//! specification and the settings, never by timing or the thread count. Shard `K/N` (0-based:
//! `0 <= K < N`) covers the items whose index is `K` modulo `N`: round robin spreads the
//! expensive neighbouring cubes of one tile over all shards.
//!
//! Every shard computes the whole tiling and skeleton (cheap next to the search) so that item
//! indices, cube and tile numbers in its regions, and the certificate's cover tree are those of
//! the whole run; only the engine search and the leaf decisions are split.
//!
//! [`crate::merge`] (beside this module, so that the certificate and polynomial modules can use
//! [`Shard`] without a circle) holds a part's fingerprint and metadata and combines the parts'
//! summaries, regions and certificates into what one process writes, refusing an incomplete or
//! inconsistent set of parts.
//!
//! Not for: scheduling. Running the shards is left to the caller's scheduler (Ray, Slurm
//! arrays, Kubernetes Indexed Jobs, background processes; `docs/cluster.md`).

use std::fmt;

/// One part of a run split `count` ways: it covers the work items `i` with
/// `i % count == index`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole run (one part).
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// A shard, checked: `count > 0` and `index < count`.
    pub fn new(index: usize, count: usize) -> Result<Shard, String> {
        if count == 0 {
            return Err(format!(
                "shard {index}/{count}: the number of parts must be at least 1"
            ));
        }
        if index >= count {
            return Err(format!(
                "shard {index}/{count}: the part index is 0-based and must be below {count} (parts 0/{count} to {}/{count})",
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }

    /// Reads `K/N` (decimal, 0-based `K`), e.g. `3/8`; the message says what is wrong.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let t = text.trim();
        let Some((k, n)) = t.split_once('/') else {
            return Err(format!(
                "shard `{text}`: expected K/N, the 0-based part K of N parts (e.g. 0/4)"
            ));
        };
        let num = |s: &str, what: &str| {
            let s = s.trim();
            if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
                return Err(format!(
                    "shard `{text}`: {what} `{s}` is not a non-negative integer"
                ));
            }
            s.parse::<usize>()
                .map_err(|_| format!("shard `{text}`: {what} `{s}` is too large"))
        };
        Shard::new(num(k, "the part index")?, num(n, "the number of parts")?)
    }

    /// An optional `--shard K/N` flag read ([`Shard::parse`]); the message starts with the
    /// flag's name (the command line and the Python package give it so).
    pub fn parse_flag(text: Option<&str>) -> Result<Option<Shard>, String> {
        text.map(Shard::parse)
            .transpose()
            .map_err(|e| format!("--shard: {e}"))
    }

    /// The parts of `0..count` that `have` lacks, as `K/N` (for the merge's message).
    pub fn missing(count: usize, have: impl IntoIterator<Item = usize>) -> Vec<String> {
        let have: std::collections::BTreeSet<usize> = have.into_iter().collect();
        (0..count)
            .filter(|k| !have.contains(k))
            .map(|k| format!("{k}/{count}"))
            .collect()
    }

    /// Whether the work item with this index belongs to the shard.
    pub fn covers(&self, item: usize) -> bool {
        item % self.count == self.index
    }

    /// How many of `items` work items the shard covers.
    pub fn covered(&self, items: usize) -> usize {
        (items + self.count - 1 - self.index) / self.count
    }

    pub fn is_whole(&self) -> bool {
        self.count == 1
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// A sharded run's part: which shard, of how many work items, and whether it finished.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PartInfo {
    #[serde(flatten)]
    pub shard: Shard,
    /// The run's work items (the engine's input groups), all parts together.
    pub items: usize,
    /// The items this part searched.
    pub covered: usize,
    /// The part's search and decisions finished (no timeout): its regions are all of its part's.
    pub complete: bool,
    /// The activation patterns with a certain region, as `fnv64` hashes of their JSON, sorted
    /// (the merge counts the distinct patterns of all parts).
    pub certain_patterns: Vec<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_accepts_k_of_n_and_rejects_the_rest() {
        assert_eq!(Shard::parse("0/1"), Ok(Shard::WHOLE));
        assert_eq!(Shard::parse(" 7/8 "), Ok(Shard { index: 7, count: 8 }));
        for bad in [
            "8/8",
            "1/0",
            "0/0",
            "3",
            "a/4",
            "-1/4",
            "1/+4",
            "",
            "/",
            "1/2/3",
            "99999999999999999999999/2",
        ] {
            let e = Shard::parse(bad).expect_err(bad);
            assert!(e.starts_with("shard "), "{bad}: {e}");
        }
        assert!(Shard::parse("8/8").unwrap_err().contains("below 8"));
    }

    #[test]
    fn the_parts_partition_the_items() {
        for n in 1..=9 {
            for items in 0..30 {
                let mut seen = vec![0; items];
                for k in 0..n {
                    let s = Shard::new(k, n).unwrap();
                    let mine: Vec<usize> = (0..items).filter(|&i| s.covers(i)).collect();
                    assert_eq!(mine.len(), s.covered(items), "{s} of {items}");
                    for i in mine {
                        seen[i] += 1;
                    }
                }
                assert!(seen.iter().all(|&c| c == 1), "n={n} items={items}");
            }
        }
    }
}
