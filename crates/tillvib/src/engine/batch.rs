//! Many runs on all cores (docs/model.md §2.7 over a campaign): one call runs a whole run
//! list, spread over the engine's rayon pool in lane groups, statistics streamed per
//! run, the histogram merged by integer addition. Whoever waits on a batch reads its
//! progress and may cancel it through a [`Control`]. A run's outputs depend only on
//! (seed, run): never on the thread count or which runs share its SIMD lanes.
//!
//! The pools are the engine's own, never rayon's global pool: a pool remembers the
//! process that started its threads and is started again in a process forked after it
//! (threads do not survive `fork`; rayon's global pool would wait on them for ever).

use std::collections::HashSet;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use crate::engine::run::{Keep, Simulation, Trace};
use crate::engine::stats::{Histogram, RunStats};
use crate::profile::Field;
use crate::{Error, Result};

/// The threads of one process: a rayon pool and the process id that started it.
#[derive(Debug)]
struct Threads {
    pid: u32,
    pool: Arc<rayon::ThreadPool>,
}

/// A rayon pool of a chosen number of threads, or of all cores, started in this process.
#[derive(Debug)]
pub struct Pool {
    threads: Option<usize>,
    own: Mutex<Option<Threads>>,
}

/// The pool of `threads = None` calls, shared by every simulation of the process.
static ALL_CORES: Mutex<Option<Threads>> = Mutex::new(None);

fn locked<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // the guarded value is a plain handle, left consistent by every holder
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The pool in `slot` if this process started it, else a new one (a pool inherited
/// through `fork` has no threads: it is leaked, since dropping it would signal them).
fn current(slot: &Mutex<Option<Threads>>, threads: Option<usize>) -> Result<Arc<rayon::ThreadPool>> {
    let pid = std::process::id();
    let mut slot = locked(slot);
    if let Some(t) = slot.as_ref()
        && t.pid == pid
    {
        return Ok(Arc::clone(&t.pool));
    }
    if let Some(stale) = slot.take() {
        std::mem::forget(stale);
    }
    // 0 threads: rayon's default (RAYON_NUM_THREADS, else one per core)
    let n = threads.unwrap_or(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("tillvib-{i}"))
        .build()
        .map_err(|e| Error::invalid("threads", n, format!("could not start the threads: {e}")))?;
    let pool = Arc::new(pool);
    *slot = Some(Threads { pid, pool: Arc::clone(&pool) });
    Ok(pool)
}

impl Pool {
    /// `None`: one thread per core (or `RAYON_NUM_THREADS`), shared with every other
    /// `None` pool of the process.
    pub fn new(threads: Option<usize>) -> Result<Pool> {
        if threads == Some(0) {
            return Err(Error::invalid("threads", 0, "must be at least 1 (or None for all cores)"));
        }
        let pool = Pool { threads, own: Mutex::new(None) };
        pool.get()?;
        Ok(pool)
    }

    fn get(&self) -> Result<Arc<rayon::ThreadPool>> {
        match self.threads {
            None => current(&ALL_CORES, None),
            Some(_) => current(&self.own, self.threads),
        }
    }

    /// Number of threads `f` runs on in [`Pool::install`].
    pub fn threads(&self) -> Result<usize> {
        Ok(self.get()?.current_num_threads())
    }

    /// Runs `f` inside the pool (rayon's parallel iterators in `f` use its threads).
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> Result<R> {
        Ok(self.get()?.install(f))
    }
}

/// Progress and cancellation of a running batch, shared between its worker threads and
/// whoever waits on it: the workers add the runs they finish, and stop before their
/// next lane group, or within about a thousand steps of the current one, once
/// [`Control::cancel`] has been called.
#[derive(Debug, Default)]
pub struct Control {
    finished: AtomicUsize,
    cancelled: Arc<AtomicBool>,
}

impl Control {
    /// Nothing finished, not cancelled.
    pub fn new() -> Control {
        Control::default()
    }
    /// Asks the workers to stop; the batch then returns [`Error::Cancelled`].
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }
    /// Whether [`Control::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }
    /// Runs finished so far.
    pub fn finished(&self) -> usize {
        self.finished.load(Ordering::Relaxed)
    }
    pub(crate) fn add_finished(&self, runs: usize) {
        self.finished.fetch_add(runs, Ordering::Relaxed);
    }
    /// The flag the step loops poll.
    pub(crate) fn flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.cancelled)
    }
}

/// What a batch keeps beyond every run's statistics and the pooled histogram.
#[derive(Debug, Clone, Copy, Default)]
pub struct Recording<'a> {
    /// Runs whose trace is kept.
    pub record: &'a [u64],
    /// Every `decimate`-th sample goes into a trace (0 is taken as 1).
    pub decimate: usize,
    /// Runs whose spectrum is computed.
    pub spectrum_runs: &'a [u64],
}

/// The outputs of a batch, in run order.
#[derive(Debug, Clone)]
pub struct Batch {
    /// Run indices.
    pub runs: Vec<u64>,
    /// Their statistics.
    pub stats: Vec<RunStats>,
    /// Pooled histogram of their counted Δh.
    pub histogram: Histogram,
    /// Spectra of the runs asked for, in run order.
    pub spectra: Vec<(u64, Vec<f64>)>,
    /// Traces of the runs asked for, in run order.
    pub traces: Vec<(u64, Trace)>,
    /// Each run's log likelihood ratio under importance sampling (0 without).
    pub log_weights: Vec<f64>,
    /// Each run's importance-sampling level β (0: the plain surface).
    pub levels: Vec<f64>,
}

impl Simulation {
    /// Refuses a batch whose buffers would exceed the memory budget
    /// ([`crate::budget`]): each thread's lane group of profiles (three tracks, their
    /// interleaved copies and the synthesis, about 4 × 8 bytes per sample and lane) and
    /// its generator's coarse streams for those lanes ([`crate::profile::Synthesizer::bytes`]),
    /// the recorded traces (t, q, q̇, Δh and the roller forces: 64 bytes per kept
    /// sample) and the per-run statistics.
    pub fn check_memory(&self, threads: usize, runs: usize, recorded: usize, decimate: usize) -> Result<()> {
        let lanes = crate::dispatch::Isa::current().lanes().max(1);
        let (samples, _) = self.profile_sampling();
        // only as many threads hold a lane group as there are groups of runs to run
        let groups = threads.max(1).min(runs.div_ceil(lanes).max(1));
        // and a group of fewer runs than lanes holds only its runs' profiles (one run
        // alone: one lane, not a whole lane group)
        let held = runs.max(1).min(groups * lanes);
        let profiles = held as f64 * samples as f64 * 32.0;
        let traces = recorded as f64 * (self.steps() / decimate.max(1) + 1) as f64 * 64.0;
        let stats = runs as f64 * 256.0;
        // each of those threads' generator: its lanes' coarse synthesis streams
        let streams = groups as f64 * self.synthesizer().bytes(held.div_ceil(groups));
        // what to change: the band's n_min if the streams are most of it (their length is
        // the synthesis kernel's), else the duration
        let (name, value) = match self.field().band() {
            (n_min, n_max) if streams > profiles + traces + stats => ("band", format!("({n_min}, {n_max})")),
            _ => ("duration", self.settings().duration.to_string()),
        };
        crate::budget::check(
            name,
            value,
            profiles + traces + stats + streams,
            &format!(
                "{held} lanes' profiles of {samples} samples and their synthesis streams on {groups} threads, \
                 {recorded} recorded traces of {} samples and {runs} runs' statistics",
                self.steps() / decimate.max(1) + 1
            ),
        )
    }

    /// Runs `runs` of campaign `seed` on `pool`, keeping what `recording` asks for.
    /// `control` counts the finished runs; once cancelled, the call returns
    /// [`Error::Cancelled`] within a lane group's start or a thousand steps.
    pub fn run_batch(
        &self,
        pool: &Pool,
        seed: u64,
        runs: &[u64],
        recording: &Recording<'_>,
        control: &Control,
    ) -> Result<Batch> {
        let record: HashSet<u64> = recording.record.iter().copied().collect();
        let spectrum: HashSet<u64> = recording.spectrum_runs.iter().copied().collect();
        let decimate = recording.decimate.max(1);
        self.check_memory(pool.threads()?, runs.len(), record.len(), decimate)?;
        let keep = |r: u64| Keep {
            decimate: if record.contains(&r) { decimate } else { 0 },
            spectrum: spectrum.contains(&r),
        };
        let outs = pool.install(|| self.runs(seed, runs, keep, control))?.map_err(|e| match e {
            Error::Cancelled { .. } => Error::Cancelled { finished: control.finished(), total: runs.len() },
            other => other,
        })?;
        let mut batch = Batch {
            runs: Vec::with_capacity(outs.len()),
            stats: Vec::with_capacity(outs.len()),
            histogram: Histogram::new(self.settings().tolerance),
            spectra: Vec::new(),
            traces: Vec::new(),
            log_weights: Vec::with_capacity(outs.len()),
            levels: Vec::with_capacity(outs.len()),
        };
        for o in outs {
            batch.runs.push(o.run);
            batch.stats.push(o.stats);
            batch.log_weights.push(o.log_weight);
            batch.levels.push(o.level);
            batch.histogram.merge(&o.histogram);
            if let Some(s) = o.spectrum {
                batch.spectra.push((o.run, s));
            }
            if let Some(t) = o.trace {
                batch.traces.push((o.run, t));
            }
        }
        Ok(batch)
    }
}

/// The profiles of `runs` on `pool`, row after row (`runs.len() × sample_count`), each
/// exactly [`Field::sample`] of its run, as [`Field::sample_runs`] makes them; `control`
/// counts the rows, and a cancel stops the threads before their next row.
pub fn sample_runs(
    field: &Field,
    length: f64,
    dx: f64,
    seed: u64,
    runs: &[u64],
    pool: &Pool,
    control: &Control,
) -> Result<Vec<f64>> {
    let data = pool.install(|| {
        field.sample_runs_in(length, dx, seed, runs, &|| !control.is_cancelled(), &|| control.add_finished(1))
    })??;
    if control.is_cancelled() {
        return Err(Error::Cancelled { finished: control.finished(), total: runs.len() });
    }
    Ok(data)
}

/// One per-run statistic's value: a figure of the working body, or one per roller
/// (front, rear).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// A figure of the run, SI units.
    Real(f64),
    /// A figure per roller, SI units.
    PerRoller([f64; 2]),
    /// A count per roller.
    CountPerRoller([u64; 2]),
}

/// A per-run statistic (docs/model.md §2.7): its name, unit and how it is read.
#[derive(Debug, Clone, Copy)]
pub struct Statistic {
    /// The name users index by.
    pub name: &'static str,
    /// SI unit ("1" for fractions, "count" for counts).
    pub unit: &'static str,
    /// Two values per run (front, rear roller) rather than one.
    pub per_roller: bool,
    /// A whole number (a count) rather than a real.
    pub integer: bool,
    /// What it is.
    pub description: &'static str,
    /// Reads it from a run's statistics.
    pub value: fn(&RunStats) -> Value,
}

/// Every per-run statistic, in the order they are reported: the one list the bindings
/// and the Python package take the names, units and shapes from.
pub const STATISTICS: [Statistic; 11] = [
    Statistic {
        name: "mean_depth_deviation",
        unit: "m",
        per_roller: false,
        integer: false,
        description: "mean of the depth deviation Δh after the warm-up",
        value: |s| Value::Real(s.mean_depth_deviation()),
    },
    Statistic {
        name: "rms_depth_deviation",
        unit: "m",
        per_roller: false,
        integer: false,
        description: "root mean square of Δh after the warm-up",
        value: |s| Value::Real(s.rms_depth_deviation()),
    },
    Statistic {
        name: "max_abs_depth_deviation",
        unit: "m",
        per_roller: false,
        integer: false,
        description: "largest |Δh| after the warm-up",
        value: |s| Value::Real(s.max_abs_depth_deviation),
    },
    Statistic {
        name: "exceedance_fraction",
        unit: "1",
        per_roller: false,
        integer: false,
        description: "fraction of the counted samples with |Δh| > tolerance",
        value: |s| Value::Real(s.exceedance_fraction()),
    },
    Statistic {
        name: "liftoff_fraction",
        unit: "1",
        per_roller: true,
        integer: false,
        description: "fraction of the counted samples with the roller off the ground",
        value: |s| Value::PerRoller(s.liftoff_fraction()),
    },
    Statistic {
        name: "liftoff_count",
        unit: "count",
        per_roller: true,
        integer: true,
        description: "lift-offs (contact, then none at the next sample) after the warm-up",
        value: |s| Value::CountPerRoller(s.liftoff_count),
    },
    Statistic {
        name: "min_roller_force",
        unit: "N",
        per_roller: true,
        integer: false,
        description: "smallest roller force after the warm-up",
        value: |s| Value::PerRoller(s.min_roller_force),
    },
    Statistic {
        name: "rms_roller_force",
        unit: "N",
        per_roller: true,
        integer: false,
        description: "root mean square of the roller force after the warm-up",
        value: |s| Value::PerRoller(s.rms_roller_force()),
    },
    Statistic {
        name: "control_mean_square",
        unit: "m^2",
        per_roller: false,
        integer: false,
        description: "control variate: mean square of the linear model's Δh over the same heights \
                      after the warm-up (NaN without controls: a linear run, or control off)",
        value: |s| Value::Real(s.control.map_or(f64::NAN, |c| c.mean_square())),
    },
    Statistic {
        name: "control_exceedance_fraction",
        unit: "1",
        per_roller: false,
        integer: false,
        description: "control variate: fraction of the counted samples with the linear model's \
                      |Δh| > tolerance (NaN without controls)",
        value: |s| Value::Real(s.control.map_or(f64::NAN, |c| c.exceedance_fraction())),
    },
    Statistic {
        name: "control_liftoff_fraction",
        unit: "1",
        per_roller: true,
        integer: false,
        description: "control variate: fraction of the counted samples with the roller's linear \
                      force F* + ΔF not positive (NaN without controls)",
        value: |s| Value::PerRoller(s.control.map_or([f64::NAN; 2], |c| c.liftoff_fraction())),
    },
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::run::Settings;
    use crate::mechanism::Implement;
    use crate::profile::{DEFAULT_BAND, IsoClass};

    fn simulation(duration: f64) -> Simulation {
        let imp = Implement::preset("row-unit").unwrap();
        let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap();
        let mut s = Settings::new(3.0, duration);
        s.dt = Some(1e-3);
        Simulation::new(&imp, &field, &s).unwrap()
    }

    #[test]
    fn progress_counts_every_run_once() {
        let sim = simulation(1.5);
        let control = Control::new();
        let runs: Vec<u64> = (0..13).collect();
        let b =
            sim.run_batch(&Pool::new(Some(2)).unwrap(), 1, &runs, &Recording::default(), &control).unwrap();
        assert_eq!(control.finished(), 13);
        assert_eq!(b.runs, runs);
    }

    #[test]
    fn a_cancelled_batch_stops_promptly_and_says_so() {
        // 2000 runs of 60 s at dt = 1 ms: seconds on two threads
        let sim = simulation(60.0);
        let control = Control::new();
        let runs: Vec<u64> = (0..2000).collect();
        let pool = Pool::new(Some(2)).unwrap();
        let (result, latency) = std::thread::scope(|s| {
            let worker = s.spawn(|| sim.run_batch(&pool, 1, &runs, &Recording::default(), &control));
            while control.finished() == 0 {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            let cancelled_at = std::time::Instant::now();
            control.cancel();
            let result = worker.join().unwrap();
            (result, cancelled_at.elapsed().as_secs_f64())
        });
        match result {
            Err(Error::Cancelled { finished, total }) => {
                assert_eq!(total, 2000);
                assert!((1..2000).contains(&finished), "{finished}");
            }
            other => panic!("{other:?}"),
        }
        // the step loops look at the flag every 1024 steps: about a millisecond
        assert!(latency < 0.1, "took {latency} s to stop");
    }

    #[test]
    fn a_pool_inherited_through_fork_is_started_again() {
        let pool = Pool::new(Some(2)).unwrap();
        let first = pool.get().unwrap();
        assert!(Arc::ptr_eq(&first, &pool.get().unwrap()));
        // what a forked child sees: the same slot, another process id
        locked(&pool.own).as_mut().unwrap().pid ^= 1;
        let again = pool.get().unwrap();
        assert!(!Arc::ptr_eq(&first, &again));
        assert_eq!(again.current_num_threads(), 2);
        assert_eq!(pool.install(rayon::current_num_threads).unwrap(), 2);
    }

    #[test]
    fn profiles_on_the_pool_are_the_core_s_profiles() {
        let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap();
        let runs = [4, 0, 9, 3, 5];
        let control = Control::new();
        let ours = sample_runs(&field, 25.0, 0.01, 6, &runs, &Pool::new(Some(2)).unwrap(), &control).unwrap();
        assert_eq!(ours, field.sample_runs(25.0, 0.01, 6, &runs, Some(1)).unwrap());
        assert_eq!(control.finished(), 5);
        let stopped = Control::new();
        stopped.cancel();
        let got = sample_runs(&field, 25.0, 0.01, 6, &runs, &Pool::new(None).unwrap(), &stopped);
        assert_eq!(got, Err(Error::Cancelled { finished: 0, total: 5 }));
    }

    #[test]
    fn the_statistics_table_reads_every_field_once() {
        let sim = simulation(1.5);
        let out = sim.run(1, 0, Keep::default()).unwrap();
        let names: HashSet<&str> = STATISTICS.iter().map(|s| s.name).collect();
        assert_eq!(names.len(), STATISTICS.len());
        for s in &STATISTICS {
            match (s.value)(&out.stats) {
                Value::Real(_) => assert!(!s.per_roller && !s.integer, "{}", s.name),
                Value::PerRoller(_) => assert!(s.per_roller && !s.integer, "{}", s.name),
                Value::CountPerRoller(_) => assert!(s.per_roller && s.integer, "{}", s.name),
            }
        }
        assert_eq!((STATISTICS[1].value)(&out.stats), Value::Real(out.stats.rms_depth_deviation()));
    }
}
