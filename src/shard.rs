//! Sharding a campaign over independent processes: which run_ids shard I of N owns, and
//! how I and N are found in the environment of a scheduler's array job.
//!
//! The partition is **interleaved**: shard I of N owns the run_ids r with r mod N = I.
//! Run ids are mixed-radix over the grid axes, first axis slowest, so contiguous blocks
//! would give one shard all the runs of one value of the first axis (often the slow
//! ones); interleaving spreads every axis over every shard. The partition depends on
//! nothing but (run_id, N), so shards never overlap and together cover every run.
//!
//! What it must not do: read files, run simulations or know about Parquet. The
//! environment comes in as a lookup function, so every scheduler's case is unit-tested.

use std::fmt;

/// One shard of a campaign: index `index` of `count` (0 ≤ index < count).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Shard {
    /// This shard's index, from 0.
    pub index: u32,
    /// Number of shards.
    pub count: u32,
}

/// Where a shard's index and count came from, for log lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardSource {
    /// The `--shard I/N` flag.
    Flag,
    /// A Slurm job array (`SLURM_ARRAY_TASK_*`).
    Slurm,
    /// A Kubernetes Indexed Job (`JOB_COMPLETION_INDEX` and `--shard-count`).
    Kubernetes,
    /// An AWS Batch array job (`AWS_BATCH_JOB_ARRAY_INDEX`, `_SIZE`).
    AwsBatch,
    /// No flag and no scheduler: the whole campaign.
    Whole,
}

/// Why no shard could be determined; each message says what to change.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    /// `--shard` is not `I/N` with integers 0 ≤ I < N.
    #[error("--shard '{given}' is not I/N with whole numbers 0 <= I < N (e.g. --shard 3/8)")]
    Malformed {
        /// The flag's text.
        given: String,
    },
    /// An environment variable is missing or not a number.
    #[error("{var} is {found}; expected a whole number ({scheduler} sets it for array jobs)")]
    BadVar {
        /// The variable.
        var: &'static str,
        /// What it holds, or "unset".
        found: String,
        /// The scheduler that should have set it.
        scheduler: &'static str,
    },
    /// A Slurm array whose task ids are not MIN, MIN+STEP, ..., MAX.
    #[error(
        "this Slurm array is sparse (task ids {min}..={max} step {step}, but {count} tasks): \
         shards need dense ids; submit --array=0-{last} (optionally :STEP or %LIMIT) instead of a list",
        last = count.saturating_sub(1)
    )]
    SparseSlurmArray {
        /// `SLURM_ARRAY_TASK_MIN`.
        min: u64,
        /// `SLURM_ARRAY_TASK_MAX`.
        max: u64,
        /// `SLURM_ARRAY_TASK_STEP`.
        step: u64,
        /// `SLURM_ARRAY_TASK_COUNT`.
        count: u64,
    },
    /// A Kubernetes Indexed Job without `--shard-count`.
    #[error(
        "JOB_COMPLETION_INDEX is set (Kubernetes Indexed Job) but Kubernetes does not say how many \
         shards there are: pass --shard-count equal to the Job's spec.completions"
    )]
    KubernetesWithoutCount,
    /// An index at or past the count.
    #[error(
        "{source_name} gives shard index {index} of {count}; the index must be below the count"
    )]
    OutOfRange {
        /// Which variables gave it.
        source_name: &'static str,
        /// The index.
        index: u64,
        /// The count.
        count: u64,
    },
}

impl Shard {
    /// The whole campaign as one shard.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// A shard, checked: `index < count` and `count ≥ 1`.
    pub fn new(index: u32, count: u32) -> Option<Shard> {
        (index < count).then_some(Shard { index, count })
    }

    /// Parses `I/N`, as given to `--shard`.
    pub fn parse(text: &str) -> Result<Shard, ShardError> {
        let bad = || ShardError::Malformed {
            given: text.to_string(),
        };
        let (i, n) = text.trim().split_once('/').ok_or_else(bad)?;
        let (i, n) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        Shard::new(i, n).ok_or_else(bad)
    }

    /// Whether this shard owns `run_id`.
    pub fn owns(&self, run_id: u64) -> bool {
        run_id % u64::from(self.count) == u64::from(self.index)
    }

    /// The run_ids of a campaign of `runs` runs that this shard owns, ascending.
    pub fn run_ids(&self, runs: u64) -> impl Iterator<Item = u64> + use<> {
        (u64::from(self.index)..runs).step_by(self.count as usize)
    }

    /// How many of `runs` run_ids this shard owns.
    pub fn len_of(&self, runs: u64) -> u64 {
        let (i, n) = (u64::from(self.index), u64::from(self.count));
        if runs <= i { 0 } else { (runs - i).div_ceil(n) }
    }

    /// The shard from the flag, else from a scheduler's environment, else the whole
    /// campaign. `env` looks a variable up (`|k| std::env::var(k).ok()` in the binary);
    /// `count_flag` is `--shard-count`, which Kubernetes needs.
    pub fn detect(
        flag: Option<&str>,
        count_flag: Option<u32>,
        env: &dyn Fn(&str) -> Option<String>,
    ) -> Result<(Shard, ShardSource), ShardError> {
        if let Some(text) = flag {
            return Ok((Shard::parse(text)?, ShardSource::Flag));
        }
        let num = |var: &'static str, scheduler: &'static str| -> Result<u64, ShardError> {
            let v = env(var);
            v.as_deref()
                .and_then(|s| s.trim().parse().ok())
                .ok_or(ShardError::BadVar {
                    var,
                    found: v.map_or("unset".into(), |s| format!("'{s}'")),
                    scheduler,
                })
        };
        let checked = |source_name, index: u64, count: u64| {
            u32::try_from(index)
                .ok()
                .zip(u32::try_from(count).ok())
                .and_then(|(i, n)| Shard::new(i, n))
                .ok_or(ShardError::OutOfRange {
                    source_name,
                    index,
                    count,
                })
        };
        if env("SLURM_ARRAY_TASK_ID").is_some() {
            let s = "Slurm";
            let id = num("SLURM_ARRAY_TASK_ID", s)?;
            let min = num("SLURM_ARRAY_TASK_MIN", s)?;
            let max = num("SLURM_ARRAY_TASK_MAX", s)?;
            let count = num("SLURM_ARRAY_TASK_COUNT", s)?;
            let step = match env("SLURM_ARRAY_TASK_STEP") {
                None => 1,
                Some(_) => num("SLURM_ARRAY_TASK_STEP", s)?.max(1),
            };
            let dense = max >= min && (max - min) % step == 0 && (max - min) / step + 1 == count;
            if !dense || id < min || (id - min) % step != 0 {
                return Err(ShardError::SparseSlurmArray {
                    min,
                    max,
                    step,
                    count,
                });
            }
            let shard = checked("SLURM_ARRAY_TASK_*", (id - min) / step, count)?;
            return Ok((shard, ShardSource::Slurm));
        }
        if env("JOB_COMPLETION_INDEX").is_some() {
            let index = num("JOB_COMPLETION_INDEX", "Kubernetes")?;
            let count = count_flag.ok_or(ShardError::KubernetesWithoutCount)?;
            let shard = checked(
                "JOB_COMPLETION_INDEX and --shard-count",
                index,
                u64::from(count),
            )?;
            return Ok((shard, ShardSource::Kubernetes));
        }
        if env("AWS_BATCH_JOB_ARRAY_INDEX").is_some() {
            let s = "AWS Batch";
            let index = num("AWS_BATCH_JOB_ARRAY_INDEX", s)?;
            let count = num("AWS_BATCH_JOB_ARRAY_SIZE", s)?;
            let shard = checked("AWS_BATCH_JOB_ARRAY_*", index, count)?;
            return Ok((shard, ShardSource::AwsBatch));
        }
        Ok((Shard::WHOLE, ShardSource::Whole))
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Worker threads from Slurm's `SLURM_CPUS_PER_TASK`, when it is set and positive, so a
/// task uses exactly the cores it was given.
pub fn slurm_threads(env: &dyn Fn(&str) -> Option<String>) -> Option<usize> {
    env("SLURM_CPUS_PER_TASK")
        .and_then(|s| s.trim().parse().ok())
        .filter(|&n: &usize| n > 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let map: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| map.get(k).cloned()
    }

    fn detect(
        pairs: &[(&str, &str)],
        count: Option<u32>,
    ) -> Result<(Shard, ShardSource), ShardError> {
        Shard::detect(None, count, &env(pairs))
    }

    #[test]
    fn parses_i_over_n_and_refuses_the_rest() {
        assert_eq!(Shard::parse("3/8"), Ok(Shard { index: 3, count: 8 }));
        assert_eq!(Shard::parse(" 0 / 1 "), Ok(Shard::WHOLE));
        for bad in ["8/8", "1/0", "3", "-1/4", "a/b", "1/2/3", ""] {
            assert!(
                matches!(Shard::parse(bad), Err(ShardError::Malformed { .. })),
                "{bad}"
            );
        }
    }

    #[test]
    fn partition_covers_every_run_once() {
        for runs in [0, 1, 7, 18, 100] {
            for n in 1..=5 {
                let mut seen = vec![0u32; runs as usize];
                for i in 0..n {
                    let s = Shard::new(i, n).unwrap();
                    let ids: Vec<u64> = s.run_ids(runs).collect();
                    assert_eq!(ids.len() as u64, s.len_of(runs));
                    assert!(ids.windows(2).all(|w| w[0] < w[1]));
                    for id in ids {
                        assert!(s.owns(id));
                        seen[id as usize] += 1;
                    }
                }
                assert!(seen.iter().all(|&c| c == 1), "runs {runs}, n {n}");
            }
        }
    }

    #[test]
    fn the_flag_wins_over_the_environment() {
        let e = env(&[("SLURM_ARRAY_TASK_ID", "1"), ("JOB_COMPLETION_INDEX", "2")]);
        assert_eq!(
            Shard::detect(Some("0/2"), None, &e),
            Ok((Shard { index: 0, count: 2 }, ShardSource::Flag))
        );
    }

    #[test]
    fn no_scheduler_means_the_whole_campaign() {
        assert_eq!(detect(&[], None), Ok((Shard::WHOLE, ShardSource::Whole)));
    }

    #[test]
    fn slurm_dense_array() {
        let vars = [
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "3"),
            ("SLURM_ARRAY_TASK_STEP", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(
            detect(&vars, None),
            Ok((Shard { index: 2, count: 4 }, ShardSource::Slurm))
        );
    }

    #[test]
    fn slurm_array_with_offset_and_step_maps_to_dense_indices() {
        // --array=1-7:2 gives ids {1,3,5,7}.
        let vars = [
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "7"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(
            detect(&vars, None),
            Ok((Shard { index: 2, count: 4 }, ShardSource::Slurm))
        );
    }

    #[test]
    fn slurm_sparse_list_is_refused() {
        // --array=1,3,10: COUNT=3, STEP=1.
        let vars = [
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "10"),
            ("SLURM_ARRAY_TASK_STEP", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ];
        let err = detect(&vars, None).unwrap_err();
        assert!(matches!(err, ShardError::SparseSlurmArray { count: 3, .. }));
        assert!(err.to_string().contains("--array=0-2"), "{err}");
    }

    #[test]
    fn slurm_missing_count_is_refused() {
        let vars = [
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "3"),
        ];
        assert!(matches!(
            detect(&vars, None),
            Err(ShardError::BadVar {
                var: "SLURM_ARRAY_TASK_COUNT",
                ..
            })
        ));
    }

    #[test]
    fn kubernetes_needs_the_count_flag() {
        let vars = [("JOB_COMPLETION_INDEX", "3")];
        assert_eq!(detect(&vars, None), Err(ShardError::KubernetesWithoutCount));
        assert_eq!(
            detect(&vars, Some(5)),
            Ok((Shard { index: 3, count: 5 }, ShardSource::Kubernetes))
        );
        assert!(matches!(
            detect(&vars, Some(3)),
            Err(ShardError::OutOfRange {
                index: 3,
                count: 3,
                ..
            })
        ));
        assert!(matches!(
            detect(&[("JOB_COMPLETION_INDEX", "x")], Some(3)),
            Err(ShardError::BadVar { .. })
        ));
    }

    #[test]
    fn aws_batch_index_and_size() {
        let vars = [
            ("AWS_BATCH_JOB_ARRAY_INDEX", "1"),
            ("AWS_BATCH_JOB_ARRAY_SIZE", "4"),
        ];
        assert_eq!(
            detect(&vars, None),
            Ok((Shard { index: 1, count: 4 }, ShardSource::AwsBatch))
        );
        assert!(matches!(
            detect(&[("AWS_BATCH_JOB_ARRAY_INDEX", "1")], None),
            Err(ShardError::BadVar {
                var: "AWS_BATCH_JOB_ARRAY_SIZE",
                ..
            })
        ));
    }

    #[test]
    fn slurm_cpus_per_task_sets_threads() {
        assert_eq!(
            slurm_threads(&env(&[("SLURM_CPUS_PER_TASK", "6")])),
            Some(6)
        );
        assert_eq!(slurm_threads(&env(&[("SLURM_CPUS_PER_TASK", "0")])), None);
        assert_eq!(slurm_threads(&env(&[])), None);
    }
}
