//! One run of an implement over a field profile (MODEL.md §2.5): the profile sampled at
//! dx = V₀·dt, the start at rest in the static equilibrium on the heights under the
//! points at t = 0, the time integration (nonlinear RK4 or Dormand–Prince, or the
//! exact linear discretisation), and the output samples fed to the statistics and,
//! when asked, to a trace.
//!
//! Times are on the step grid t_n = n·dt, n = 0..=N with N = round(duration/dt); the
//! statistics count the samples n ≥ n_w = ceil(warmup/dt).

use crate::dispatch::Isa;
use crate::engine::batch::Control;
use crate::engine::dopri5::Dopri5;
use crate::engine::exact::{self, Discretisation};
use crate::engine::rk4::{self, Stage};
use crate::engine::stats::{Histogram, LaneHistograms, LaneStats, RunStats, welch, welch_segment};
use crate::engine::step::{self, ModeRates};
use crate::engine::track::{LaneHeights, Layout, Soil, StepReader, Track};
#[cfg(target_arch = "x86_64")]
use crate::lanes::{F64x4, F64x8};
use crate::lanes::{MAX_LANES, Pack, Real, each};
use crate::mechanism::{Implement, Posture, SoilInput};
use crate::profile::{Field, Synthesizer, envelope};
use crate::{Error, Result, error};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// Most time steps one run may take (2^24, 4.7 h of simulated time at dt = 1 ms).
/// Every thread of a batch holds its lanes' profiles (up to 8 lanes × 3 tracks of
/// about as many samples as steps, 8 bytes each) and, while a lane group runs, one
/// lane-interleaved copy of each distinct track: up to 6.4 GB per thread at this limit
/// (a lone run: 0.8 GB). Longer stretches of field are simulated as several runs.
pub const MAX_STEPS: usize = 1 << 24;

/// Most profile samples one run may read (the steps plus the track span and, for a
/// synthetic field, at least its longest wave): [`MAX_STEPS`] plus as many again.
pub const MAX_RUN_SAMPLES: usize = 2 * MAX_STEPS;

/// Which equations are integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// The nonlinear model of MODEL.md §2.3 (unilateral contact, exact kinematics).
    Nonlinear,
    /// The linear model of MODEL.md §2.4, discretised exactly.
    Linear,
}

/// Integrator of the nonlinear model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Classic fixed-step RK4, four or eight runs per SIMD lane group.
    Rk4,
    /// Adaptive Dormand–Prince 5(4), one run at a time (the accuracy reference).
    Dopri5,
}

/// What a simulation does; `None` fields take their documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Travel speed V₀, m/s.
    pub speed: f64,
    /// Simulated time including the warm-up, s.
    pub duration: f64,
    /// Time step, s (default: [`step::default_dt`]).
    pub dt: Option<f64>,
    /// Linear or nonlinear.
    pub model: Model,
    /// Integrator of the nonlinear model.
    pub method: Method,
    /// Time not counted in the statistics, s (default: 5 time constants of the slowest mode).
    pub warmup: Option<f64>,
    /// Depth-deviation band for the exceedance fraction and the histogram, m.
    pub tolerance: f64,
    /// Rollers read their rigid-roller envelope of the profile (MODEL.md §3).
    pub roller_envelope: bool,
    /// Relative tolerance of Dormand–Prince (absolute: 1e-3 of it, in m, rad, m/s, rad/s).
    pub rtol: f64,
}

impl Settings {
    /// Nonlinear RK4 at `speed` for `duration`, every other setting at its default.
    pub fn new(speed: f64, duration: f64) -> Settings {
        Settings {
            speed,
            duration,
            dt: None,
            model: Model::Nonlinear,
            method: Method::Rk4,
            warmup: None,
            tolerance: 0.02,
            roller_envelope: false,
            rtol: 1e-8,
        }
    }
}

/// The linear model prepared for stepping: discretisation and output maps.
#[derive(Debug, Clone)]
struct LinearRun {
    disc: Discretisation,
    dof: usize,
    /// Static deflection per unit soil height: Δq = K⁻¹B u (rest on constant soil).
    static_gain: [[f64; 3]; 2],
    depth_q: [f64; 2],
    roller_q: [[f64; 2]; 2],
    stiffness: [f64; 2],
    damping: [f64; 2],
    load: [f64; 2],
}

/// A validated simulation set-up: implement, field and settings with every default
/// resolved. Shared by the threads of a batch; each thread borrows its buffers
/// (profile generator, tracks) from a pool kept here, so they are built once per
/// thread, not once per chunk.
#[derive(Debug)]
pub struct Simulation {
    implement: Implement,
    field: Field,
    settings: Settings,
    dt: f64,
    dx: f64,
    steps: usize,
    warmup_steps: usize,
    samples: usize,
    layout: Layout,
    radius: [f64; 2],
    q_star: [f64; 2],
    depth_star: f64,
    linear: Option<LinearRun>,
    synth: Synthesizer,
    spare: Mutex<Vec<Scratch>>,
}

impl Clone for Simulation {
    fn clone(&self) -> Self {
        Simulation {
            implement: self.implement.clone(),
            field: self.field.clone(),
            settings: self.settings.clone(),
            linear: self.linear.clone(),
            synth: self.synth.clone(),
            spare: Mutex::new(Vec::new()),
            ..*self
        }
    }
}

/// The time series of one run, decimated.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// Times, s.
    pub t: Vec<f64>,
    /// Generalized coordinates (φ, γ), rad.
    pub q: Vec<[f64; 2]>,
    /// Their rates, rad/s.
    pub qd: Vec<[f64; 2]>,
    /// Depth deviation Δh, m.
    pub depth_deviation: Vec<f64>,
    /// Roller forces, N.
    pub roller_force: Vec<[f64; 2]>,
}

/// Everything one run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The run index.
    pub run: u64,
    /// Statistics after the warm-up.
    pub stats: RunStats,
    /// Histogram of its counted Δh samples.
    pub histogram: Histogram,
    /// Welch PSD of its counted Δh, if asked.
    pub spectrum: Option<Vec<f64>>,
    /// Its trace, if asked.
    pub trace: Option<Trace>,
}

/// What to keep of a run beyond its statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Keep {
    /// Record a trace with every `decimate`-th sample (0: no trace).
    pub decimate: usize,
    /// Compute the spectrum.
    pub spectrum: bool,
}

/// Per-thread buffers: the profile generator and one run's tracks per lane.
#[derive(Debug)]
pub struct Scratch {
    synth: Synthesizer,
    profile: Vec<Vec<f64>>,
    roller_track: Vec<[Vec<f64>; 2]>,
    /// The cancel flag of the batch this thread works for.
    cancel: Option<Arc<AtomicBool>>,
}

/// Buffers borrowed by one rayon job, returned to the pool when it ends.
struct Lease<'a> {
    sim: &'a Simulation,
    scratch: Option<Scratch>,
}

impl Drop for Lease<'_> {
    fn drop(&mut self) {
        if let Some(s) = self.scratch.take() {
            self.sim.give_back(s);
        }
    }
}

/// What one lane keeps beyond its statistics and histogram.
struct Extras {
    series: Option<Vec<f64>>,
    trace: Option<Trace>,
}

/// A lane group's outputs: the statistics accumulated in SIMD lanes, the histogram,
/// spectrum series and trace of each lane.
struct Outputs<T> {
    stats: LaneStats<T>,
    histograms: LaneHistograms,
    lanes: Vec<Extras>,
    spectra: bool,
    tracing: bool,
    decimate: usize,
    warmup_steps: usize,
    dt: f64,
    cancel: Option<Arc<AtomicBool>>,
}

impl<T: Real> Outputs<T> {
    fn new(sim: &Simulation, keep: &[Keep], cancel: Option<Arc<AtomicBool>>) -> Outputs<T> {
        let counted = sim.counted_samples();
        let tol = sim.settings.tolerance;
        Outputs {
            stats: LaneStats::new(tol),
            histograms: LaneHistograms::new(tol, keep.len()),
            lanes: keep
                .iter()
                .map(|k| Extras {
                    series: k.spectrum.then(|| Vec::with_capacity(counted)),
                    trace: (k.decimate > 0).then(Trace::default),
                })
                .collect(),
            spectra: keep.iter().any(|k| k.spectrum),
            tracing: keep.iter().any(|k| k.decimate > 0),
            // traces share one decimation per group (a batch records with one)
            decimate: keep.iter().map(|k| k.decimate).max().unwrap_or(1).max(1),
            warmup_steps: sim.warmup_steps,
            dt: sim.dt,
            cancel,
        }
    }

    /// Whether the batch was cancelled; looked at every 1024 steps (about a millisecond).
    #[inline(always)]
    fn cancelled(&self, n: usize) -> Result<()> {
        match &self.cancel {
            Some(c) if n.is_multiple_of(1024) && c.load(Ordering::Relaxed) => {
                Err(Error::Cancelled { finished: 0, total: self.lanes.len() })
            }
            _ => Ok(()),
        }
    }

    /// The sample at step n: Δh and roller forces per lane; `state` gives (q, q̇) per
    /// lane and is only called when a trace takes this sample.
    #[inline(always)]
    fn push(&mut self, n: usize, dh: T, force: [T; 2], state: impl FnOnce() -> ([T; 2], [T; 2])) {
        if n >= self.warmup_steps {
            self.stats.push(dh, force);
            self.histograms.push(dh);
            if self.spectra {
                let d = dh.unpack();
                for (l, e) in self.lanes.iter_mut().enumerate() {
                    if let Some(v) = e.series.as_mut() {
                        v.push(d[l]);
                    }
                }
            }
        }
        if self.tracing && n.is_multiple_of(self.decimate) {
            let (q, qd) = state();
            let (q, qd, d, f) = (q.map(T::unpack), qd.map(T::unpack), dh.unpack(), force.map(T::unpack));
            for (l, e) in self.lanes.iter_mut().enumerate() {
                if let Some(tr) = e.trace.as_mut() {
                    tr.t.push(n as f64 * self.dt);
                    tr.q.push([q[0][l], q[1][l]]);
                    tr.qd.push([qd[0][l], qd[1][l]]);
                    tr.depth_deviation.push(d[l]);
                    tr.roller_force.push([f[0][l], f[1][l]]);
                }
            }
        }
    }

    fn finish(self, runs: &[u64]) -> Vec<RunOutput> {
        let dt = self.dt;
        let (stats, histograms) = (self.stats, self.histograms);
        self.lanes
            .into_iter()
            .zip(runs)
            .enumerate()
            .map(|(l, (e, &run))| RunOutput {
                run,
                stats: stats.lane(l),
                histogram: histograms.lane(l),
                spectrum: e.series.map(|x| welch(&x, dt, welch_segment(x.len())).1),
                trace: e.trace,
            })
            .collect()
    }
}

impl Simulation {
    /// Validates the inputs and resolves the defaults (step, warm-up, profile length).
    pub fn new(implement: &Implement, field: &Field, settings: &Settings) -> Result<Simulation> {
        let s = settings.clone();
        let speed = error::positive("speed", s.speed)?;
        error::positive("duration", s.duration)?;
        error::positive("tolerance", s.tolerance)?;
        if let Some(w) = s.warmup {
            error::non_negative("warmup", w)?;
        }
        if s.method == Method::Dopri5 && s.model == Model::Nonlinear {
            error::positive("rtol", s.rtol)?;
        }
        let lin = implement.linearize()?;
        let (a, e, f) = exact::first_order(&lin.m, &lin.c, &lin.k, &lin.b, &lin.bd)?;
        let rates = ModeRates::of(&a)?;
        let n_max = field.band().1;
        let dt = match s.dt {
            Some(dt) => {
                let dt = error::positive("dt", dt)?;
                let rk4 = s.model == Model::Nonlinear && s.method == Method::Rk4;
                step::check_dt(dt, &rates, speed, n_max, rk4)?;
                dt
            }
            None => step::default_dt(&rates, speed, n_max),
        };
        let steps_f = (s.duration / dt).round();
        if steps_f > MAX_STEPS as f64 {
            return Err(Error::invalid(
                "duration",
                s.duration,
                format!(
                    "asks for {steps_f:.3e} steps of dt = {dt} s, more than the limit of {MAX_STEPS}; \
                     the longest run at this dt is {:.6e} s: give at most that, or split the time \
                     into several runs",
                    MAX_STEPS as f64 * dt
                ),
            ));
        }
        let steps = steps_f as usize;
        let warmup = s.warmup.unwrap_or_else(|| rates.default_warmup());
        let warmup_steps = (warmup / dt - 1e-9).ceil().max(0.0) as usize;
        if warmup_steps.saturating_add(16) > steps {
            return Err(Error::invalid(
                "duration",
                s.duration,
                format!(
                    "must exceed the warm-up ({warmup:.3} s) by at least 16 steps of {dt} s; \
                     give a longer duration or a shorter `warmup`"
                ),
            ));
        }
        let dx = speed * dt;
        let layout = Layout::new(implement.track_offsets());
        let n_min = field.band().0;
        let needed = layout.samples_needed(steps, speed, dt, dx);
        // a synthetic profile holds at least its longest wave; a measured one is read as is
        let shortest = match field.spectrum() {
            Some(_) if n_min > 0.0 => (1.0 / (n_min * dx)).ceil() as usize + 1,
            _ => 0,
        };
        let samples = needed.max(shortest);
        if samples > MAX_RUN_SAMPLES {
            return Err(Error::invalid(
                "duration",
                s.duration,
                format!(
                    "needs {samples} profile samples of dx = {dx:.3e} m per run (speed {speed} m/s, \
                     dt = {dt} s), more than the limit of {MAX_RUN_SAMPLES}; give a shorter \
                     duration, a larger dt or a higher band minimum n_min, or split the time \
                     into several runs"
                ),
            ));
        }
        let synth = field.synthesizer(samples, dx)?;
        let flat = implement.equilibrium()?;
        let radius = [implement.params().rollers[0].r, implement.params().rollers[1].r];
        let linear = match s.model {
            Model::Linear => Some(LinearRun::new(&lin, &a, &e, &f, dt)?),
            Model::Nonlinear => None,
        };
        Ok(Simulation {
            implement: implement.clone(),
            field: field.clone(),
            settings: s,
            dt,
            dx,
            steps,
            warmup_steps,
            samples,
            layout,
            radius,
            q_star: flat.q,
            depth_star: flat.working_depth,
            linear,
            synth,
            spare: Mutex::new(Vec::new()),
        })
    }

    /// Time step used, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Warm-up used (rounded up to the step grid), s.
    pub fn warmup(&self) -> f64 {
        self.warmup_steps as f64 * self.dt
    }
    /// Number of steps N.
    pub fn steps(&self) -> usize {
        self.steps
    }
    /// Samples counted by the statistics per run.
    pub fn counted_samples(&self) -> usize {
        self.steps + 1 - self.warmup_steps
    }
    /// Profile samples per run and their spacing, m.
    pub fn profile_sampling(&self) -> (usize, f64) {
        (self.samples, self.dx)
    }
    /// The settings with defaults resolved (dt and warm-up filled in).
    pub fn settings(&self) -> Settings {
        Settings { dt: Some(self.dt), warmup: Some(self.warmup()), ..self.settings.clone() }
    }
    /// Frequencies of the run spectra, Hz.
    pub fn spectrum_frequencies(&self) -> Vec<f64> {
        let n = welch_segment(self.counted_samples());
        (0..n / 2 + 1).map(|k| k as f64 / (n as f64 * self.dt)).collect()
    }

    /// Per-thread buffers: a spare one if there is, else new ones.
    pub fn scratch(&self) -> Scratch {
        if let Some(s) = self.spare.lock().ok().and_then(|mut v| v.pop()) {
            return s;
        }
        Scratch { synth: self.synth.clone(), profile: Vec::new(), roller_track: Vec::new(), cancel: None }
    }

    /// Returns buffers to the pool for the next chunk.
    fn give_back(&self, mut scratch: Scratch) {
        scratch.cancel = None;
        if let Ok(mut v) = self.spare.lock() {
            v.push(scratch);
        }
    }

    /// One run, alone. Bit-identical to the same run inside [`Simulation::runs`].
    pub fn run(&self, seed: u64, run: u64, keep: Keep) -> Result<RunOutput> {
        let mut scratch = self.scratch();
        let out = self.group(&mut scratch, seed, &[run], &[keep]);
        self.give_back(scratch);
        out?.pop().ok_or_else(|| Error::invalid("run", run, "produced no output"))
    }

    /// Runs `runs` (in lane groups of four, each group on one thread), keeping for each
    /// what `keep(run)` says. Outputs in the order of `runs`. `control` counts the
    /// finished runs; once it is cancelled the groups stop ([`Error::Cancelled`]).
    pub fn runs<K>(&self, seed: u64, runs: &[u64], keep: K, control: &Control) -> Result<Vec<RunOutput>>
    where
        K: Fn(u64) -> Keep + Sync,
    {
        use rayon::prelude::*;
        let lanes = self.lanes_per_group();
        let groups: Vec<Result<Vec<RunOutput>>> = runs
            .par_chunks(lanes)
            .map_init(
                || {
                    let mut scratch = self.scratch();
                    scratch.cancel = Some(control.flag());
                    Lease { sim: self, scratch: Some(scratch) }
                },
                |lease, chunk| {
                    if control.is_cancelled() {
                        return Err(Error::Cancelled { finished: 0, total: runs.len() });
                    }
                    let keeps: Vec<Keep> = chunk.iter().map(|&r| keep(r)).collect();
                    let out = match lease.scratch.as_mut() {
                        Some(s) => self.group(s, seed, chunk, &keeps),
                        None => Err(Error::invalid("runs", chunk.len(), "lost its buffers")),
                    };
                    if out.is_ok() {
                        control.add_finished(chunk.len());
                    }
                    out
                },
            )
            .collect();
        let mut out = Vec::with_capacity(runs.len());
        for g in groups {
            out.extend(g?);
        }
        Ok(out)
    }

    fn lanes_per_group(&self) -> usize {
        match (self.settings.model, self.settings.method) {
            (Model::Nonlinear, Method::Dopri5) => 1,
            _ => Isa::current().lanes(),
        }
    }

    /// Up to [`Isa::lanes`] runs side by side, on the instruction set of
    /// [`Isa::current`].
    fn group(&self, scratch: &mut Scratch, seed: u64, runs: &[u64], keep: &[Keep]) -> Result<Vec<RunOutput>> {
        self.group_on(Isa::current(), scratch, seed, runs, keep)
    }

    /// [`Simulation::group`] on instruction set `isa`, capped at what the CPU supports
    /// ([`Isa::supported`]).
    #[allow(unsafe_code)]
    fn group_on(
        &self,
        isa: Isa,
        scratch: &mut Scratch,
        seed: u64,
        runs: &[u64],
        keep: &[Keep],
    ) -> Result<Vec<RunOutput>> {
        #[cfg(target_arch = "x86_64")]
        {
            let isa = isa.min(Isa::supported());
            if isa == Isa::Avx512 {
                // SAFETY: the CPU has AVX-512 F/DQ/VL, AVX2 and FMA (`Isa::supported`).
                return unsafe { self.group_avx512(scratch, seed, runs, keep) };
            }
            if isa == Isa::Avx2 {
                // SAFETY: the CPU has AVX2 and FMA (`Isa::supported`).
                return unsafe { self.group_avx2(scratch, seed, runs, keep) };
            }
        }
        let _ = isa;
        self.group_in::<Pack<4>>(scratch, seed, runs, keep)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    fn group_avx512(
        &self,
        scratch: &mut Scratch,
        seed: u64,
        runs: &[u64],
        keep: &[Keep],
    ) -> Result<Vec<RunOutput>> {
        self.group_in::<F64x8>(scratch, seed, runs, keep)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn group_avx2(
        &self,
        scratch: &mut Scratch,
        seed: u64,
        runs: &[u64],
        keep: &[Keep],
    ) -> Result<Vec<RunOutput>> {
        self.group_in::<F64x4>(scratch, seed, runs, keep)
    }

    /// Up to `T::WIDTH` runs side by side in the lanes of `T`. Inlined into each
    /// instruction-set entry point, with everything it calls in the step loops.
    #[inline(always)]
    fn group_in<T: Real>(
        &self,
        scratch: &mut Scratch,
        seed: u64,
        runs: &[u64],
        keep: &[Keep],
    ) -> Result<Vec<RunOutput>> {
        let lanes = runs.len().min(T::WIDTH);
        // buffers for the lanes of this width (the first group of a thread makes them)
        scratch.profile.resize_with(scratch.profile.len().max(lanes), || vec![0.0; self.samples]);
        if self.settings.roller_envelope {
            let n = self.samples;
            scratch
                .roller_track
                .resize_with(scratch.roller_track.len().max(lanes), || [vec![0.0; n], vec![0.0; n]]);
        }
        // profiles: lanes repeating a run copy it instead of generating it again
        for l in 0..lanes {
            let (done, rest) = scratch.profile.split_at_mut(l);
            let prof = &mut rest[0];
            match (0..l).find(|&k| runs[k] == runs[l]) {
                Some(k) => prof.copy_from_slice(&done[k]),
                None => scratch.synth.generate(seed, runs[l], prof),
            }
            if self.settings.roller_envelope {
                for i in 0..2 {
                    envelope(prof, self.dx, self.radius[i], &mut scratch.roller_track[l][i])?;
                }
            }
        }
        let tracks: Vec<Track<'_>> = (0..lanes)
            .map(|l| {
                let p = scratch.profile[l].as_slice();
                let heights = if self.settings.roller_envelope {
                    [scratch.roller_track[l][0].as_slice(), scratch.roller_track[l][1].as_slice(), p]
                } else {
                    [p, p, p]
                };
                Track::new(heights, &self.layout, self.settings.speed, self.dt, self.dx)
            })
            .collect();
        let runs = &runs[..lanes];
        let keep = &keep[..lanes];
        let cancel = scratch.cancel.clone();
        Ok(match (self.settings.model, self.settings.method, &self.linear) {
            (Model::Linear, _, Some(lin)) => {
                let mut out = Outputs::<T>::new(self, keep, cancel);
                self.linear_lanes::<T>(lin, &tracks, runs, &mut out)?;
                out.finish(runs)
            }
            (Model::Nonlinear, Method::Rk4, _) => {
                let mut out = Outputs::<T>::new(self, keep, cancel);
                self.rk4_lanes::<T>(&tracks, runs, &mut out)?;
                out.finish(runs)
            }
            _ => {
                let mut all = Vec::with_capacity(lanes);
                for l in 0..lanes {
                    let mut out = Outputs::<f64>::new(self, &keep[l..=l], cancel.clone());
                    self.dopri5_run(&tracks[l], runs[l], &mut out)?;
                    all.extend(out.finish(&runs[l..=l]));
                }
                all
            }
        })
    }

    /// Each lane's readers of the heights under O, O₁, W at the step times.
    fn readers<'a>(&self, tracks: &[Track<'a>]) -> Result<Vec<[StepReader<'a>; 3]>> {
        tracks
            .iter()
            .map(|tr| {
                let r: [Option<StepReader<'a>>; 3] =
                    std::array::from_fn(|p| StepReader::new(tr, p, self.steps + 1));
                match r {
                    [Some(a), Some(b), Some(c)] => Ok([a, b, c]),
                    _ => Err(Error::invalid(
                        "duration",
                        self.settings.duration,
                        "needs more profile samples than the run was given (an engine bug: please report it)",
                    )),
                }
            })
            .collect()
    }

    /// Start state of each lane: rest in the equilibrium on the heights at t = 0.
    fn start_lanes<T: Real>(&self, readers: &[[StepReader<'_>; 3]]) -> Result<[T; 4]> {
        let mut x = [[0.0; MAX_LANES]; 4];
        for l in 0..T::WIDTH {
            let r = &readers[l.min(readers.len() - 1)];
            let eq = self.implement.equilibrium_on([r[0].at(0), r[1].at(0), r[2].at(0)])?;
            x[0][l] = eq.q[0];
            x[1][l] = eq.q[1];
        }
        Ok(x.map(T::pack))
    }

    fn diverged(&self, runs: &[u64], lane: usize, time: f64) -> Error {
        Error::Diverged {
            run: runs[lane.min(runs.len() - 1)],
            time,
            detail: "the state became NaN or infinite; reduce dt or check the implement's parameters".into(),
        }
    }

    #[inline(always)]
    fn rk4_lanes<T: Real>(&self, tracks: &[Track<'_>], runs: &[u64], out: &mut Outputs<T>) -> Result<()> {
        let lanes = runs.len();
        let readers = self.readers(tracks)?;
        let mut x: [T; 4] = self.start_lanes(&readers)?;
        let inv_dt = T::splat(1.0 / self.dt);
        let half = T::splat(0.5);
        let depth_star = T::splat(self.depth_star);
        let heights = LaneHeights::<T>::new(&readers, self.steps + 1);
        let mut u0: [T; 3] = heights.at(0);
        let flat = SoilInput::flat();
        let base = self.implement.posture([x[0], x[1]]);
        let mut rhs = Nonlinear { imp: &self.implement, soil: [flat; 3], first: None, base };
        for n in 0..self.steps {
            out.cancelled(n)?;
            // first-order hold over the step: linear heights, constant rates
            let u1: [T; 3] = heights.at(n + 1);
            let rate = each(|p| (u1[p] - u0[p]) * inv_dt);
            rhs.soil = [
                SoilInput { height: u0, rate },
                SoilInput { height: each(|p| half * (u0[p] + u1[p])), rate },
                SoilInput { height: u1, rate },
            ];
            rhs.first = None;
            let next = rk4::step(&x, self.dt, &mut rhs);
            if let Some(ev) = rhs.first {
                out.push(n, ev.depth - depth_star, ev.roller_force, || ([x[0], x[1]], [x[2], x[3]]));
            }
            let sum = next[0] + next[1] + next[2] + next[3];
            if !sum.all_finite() {
                let l = (0..lanes).find(|&l| !sum.unpack()[l].is_finite()).unwrap_or(0);
                return Err(self.diverged(runs, l, (n + 1) as f64 * self.dt));
            }
            x = next;
            u0 = u1;
        }
        // the last sample keeps the last step's rate
        let soil = SoilInput { height: u0, rate: rhs.soil[2].rate };
        let ev = self.implement.evaluate([x[0], x[1]], [x[2], x[3]], &soil);
        out.push(self.steps, ev.depth - depth_star, ev.roller_force, || ([x[0], x[1]], [x[2], x[3]]));
        Ok(())
    }

    #[allow(clippy::needless_range_loop)] // matrix indices read clearer than zipped iterators
    #[inline(always)]
    fn linear_lanes<T: Real>(
        &self,
        lin: &LinearRun,
        tracks: &[Track<'_>],
        runs: &[u64],
        out: &mut Outputs<T>,
    ) -> Result<()> {
        let lanes = runs.len();
        let readers = self.readers(tracks)?;
        let heights = LaneHeights::<T>::new(&readers, self.steps + 1);
        let mut u0: [T; 3] = heights.at(0);
        // rest on the constant soil under the points at t = 0: K Δq = B u
        let mut x = [T::zero(); 4];
        for i in 0..lin.dof {
            for j in 0..3 {
                x[i] += T::splat(lin.static_gain[i][j]) * u0[j];
            }
        }
        let inv_dt = T::splat(1.0 / self.dt);
        let q_star = self.q_star.map(T::splat);
        let dof = lin.dof;
        for n in 0..=self.steps {
            out.cancelled(n)?;
            let u1: [T; 3] = heights.at(n + 1);
            // outputs at t_n; the rates are those of the input's linear piece [t_n, t_n+1]
            let mut dz_w = T::zero();
            let mut dz = [T::zero(); 2];
            let mut dzd = [T::zero(); 2];
            for i in 0..dof {
                dz_w += T::splat(lin.depth_q[i]) * x[i];
                for r in 0..2 {
                    dz[r] += T::splat(lin.roller_q[r][i]) * x[i];
                    dzd[r] += T::splat(lin.roller_q[r][i]) * x[dof + i];
                }
            }
            let dh = u0[2] - dz_w;
            let force: [T; 2] = each(|r| {
                let rate = (u1[r] - u0[r]) * inv_dt;
                T::splat(lin.load[r])
                    + T::splat(lin.stiffness[r]) * (u0[r] - dz[r])
                    + T::splat(lin.damping[r]) * (rate - dzd[r])
            });
            out.push(n, dh, force, || {
                if dof == 2 {
                    ([q_star[0] + x[0], q_star[1] + x[1]], [x[2], x[3]])
                } else {
                    ([q_star[0] + x[0], T::zero()], [x[1], T::zero()])
                }
            });
            if n == self.steps {
                break;
            }
            let next = lin.disc.step(&x, &u0, &u1);
            let sum = next[0] + next[1] + next[2] + next[3];
            if !sum.all_finite() {
                let l = (0..lanes).find(|&l| !sum.unpack()[l].is_finite()).unwrap_or(0);
                return Err(self.diverged(runs, l, (n + 1) as f64 * self.dt));
            }
            x = next;
            u0 = u1;
        }
        Ok(())
    }

    /// Dormand–Prince over one run, restarted at every step time (where the
    /// first-order-hold input has its kinks), so it only sees a smooth right-hand side.
    fn dopri5_run(&self, track: &Track<'_>, run: u64, out: &mut Outputs<f64>) -> Result<()> {
        let imp = &self.implement;
        let eq = imp.equilibrium_on(track.heights_at_step(0))?;
        let dt = self.dt;
        let rtol = self.settings.rtol;
        let mut solver = Dopri5::new(0.0, [eq.q[0], eq.q[1], 0.0, 0.0], rtol, 1e-3 * rtol, dt, dt);
        let sample = |out: &mut Outputs<f64>, n: usize, x: &[f64; 4], soil: Soil| {
            let ev =
                imp.evaluate([x[0], x[1]], [x[2], x[3]], &SoilInput { height: soil.height, rate: soil.rate });
            out.push(n, ev.depth - self.depth_star, ev.roller_force, || ([x[0], x[1]], [x[2], x[3]]));
        };
        for n in 0..self.steps {
            out.cancelled(n)?;
            let x = solver.x;
            sample(out, n, &x, track.at(n, 0.0));
            solver.input_changed();
            let t0 = n as f64 * dt;
            solver
                .advance((n + 1) as f64 * dt, |t, y| {
                    let s = track.at(n, (t - t0) / dt);
                    let ev = imp.evaluate(
                        [y[0], y[1]],
                        [y[2], y[3]],
                        &SoilInput { height: s.height, rate: s.rate },
                    );
                    [y[2], y[3], ev.qdd[0], ev.qdd[1]]
                })
                .map_err(|e| match e {
                    Error::Diverged { time, detail, .. } => Error::Diverged { run, time, detail },
                    other => other,
                })?;
            if solver.x.iter().any(|v| !v.is_finite()) {
                return Err(Error::Diverged {
                    run,
                    time: (n + 1) as f64 * dt,
                    detail: "the state became NaN or infinite".into(),
                });
            }
        }
        let x = solver.x;
        // the last sample keeps the last step's rate, as the other integrators do
        sample(out, self.steps, &x, track.at(self.steps - 1, 1.0));
        Ok(())
    }
}

/// The nonlinear model as RK4's right-hand side over one step: the soil at the
/// step's start, midpoint and end, and the evaluation at the start (the step's output
/// sample) kept. The start stage computes the posture's sines and cosines; the inner
/// stages, whose angles differ from it by about q̇·dt, take theirs from it by series
/// ([`Implement::evaluate_near`]).
struct Nonlinear<'a, T> {
    imp: &'a Implement,
    soil: [SoilInput<T>; 3],
    first: Option<crate::mechanism::Evaluation<T>>,
    base: Posture<T>,
}

impl<T: Real> rk4::Rhs<T, 4> for &mut Nonlinear<'_, T> {
    #[inline(always)]
    fn eval(&mut self, stage: Stage, y: &[T; 4]) -> [T; 4] {
        let soil = match stage {
            Stage::Start => &self.soil[0],
            Stage::Mid => &self.soil[1],
            Stage::End => &self.soil[2],
        };
        let ev = if stage == Stage::Start {
            self.base = self.imp.posture([y[0], y[1]]);
            let ev = self.imp.evaluate_at(&self.base, [y[2], y[3]], soil);
            if self.first.is_none() {
                self.first = Some(ev);
            }
            ev
        } else {
            self.imp.evaluate_near(&self.base, [y[0], y[1]], [y[2], y[3]], soil)
        };
        [y[2], y[3], ev.qdd[0], ev.qdd[1]]
    }
}

impl LinearRun {
    #[allow(clippy::needless_range_loop)]
    fn new(
        lin: &crate::mechanism::LinearModel,
        a: &nalgebra::DMatrix<f64>,
        e: &nalgebra::DMatrix<f64>,
        f: &nalgebra::DMatrix<f64>,
        dt: f64,
    ) -> Result<LinearRun> {
        let dof = lin.dof;
        let disc = Discretisation::new(a, e, f, dt)?;
        let kinv = lin.k.clone().try_inverse().ok_or_else(|| Error::StaticallyUnstable {
            detail: "the linear model's stiffness matrix is singular".into(),
        })?;
        let g = kinv * &lin.b;
        let mut static_gain = [[0.0; 3]; 2];
        let mut depth_q = [0.0; 2];
        let mut roller_q = [[0.0; 2]; 2];
        for i in 0..dof {
            for j in 0..3 {
                static_gain[i][j] = g[(i, j)];
            }
            depth_q[i] = lin.depth_q[i];
            roller_q[0][i] = lin.roller_q[0][i];
            roller_q[1][i] = lin.roller_q[1][i];
        }
        Ok(LinearRun {
            disc,
            dof,
            static_gain,
            depth_q,
            roller_q,
            stiffness: lin.roller_stiffness,
            damping: lin.roller_damping,
            load: lin.equilibrium.roller_load,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::{DEFAULT_BAND, IsoClass};

    fn class_c() -> Field {
        Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap()
    }

    #[test]
    fn defaults_of_the_presets() {
        for name in ["row-unit", "cultivator"] {
            let imp = Implement::preset(name).unwrap();
            let sim = Simulation::new(&imp, &class_c(), &Settings::new(3.0, 10.0)).unwrap();
            eprintln!("{name}: dt {} warmup {} samples {:?}", sim.dt(), sim.warmup(), sim.profile_sampling());
        }
    }

    #[test]
    fn wide_lanes_agree_with_the_scalar_path() {
        for name in ["row-unit", "cultivator"] {
            let imp = Implement::preset(name).unwrap();
            for model in [Model::Nonlinear, Model::Linear] {
                let mut set = Settings::new(3.0, 4.0);
                set.model = model;
                set.dt = Some(1e-3);
                let sim = Simulation::new(&imp, &class_c(), &set).unwrap();
                let runs = [3, 4, 5];
                let keep = [Keep { decimate: 1, spectrum: false }; 3];
                let mut sc = sim.scratch();
                let wide = sim.group_in::<Pack<4>>(&mut sc, 9, &runs, &keep).unwrap();
                for (i, &r) in runs.iter().enumerate() {
                    let one = sim.group_in::<f64>(&mut sc, 9, &[r], &keep[..1]).unwrap();
                    let (a, b) = (wide[i].trace.as_ref().unwrap(), one[0].trace.as_ref().unwrap());
                    let scale = a.depth_deviation.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    let worst = a
                        .depth_deviation
                        .iter()
                        .zip(&b.depth_deviation)
                        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                    // the wide sin/cos polynomials differ from libm by an ulp or so; over
                    // 4000 steps of a damped system that stays at round-off (measured
                    // ≤ 2e-14 of the amplitude; the bound leaves a factor 50)
                    assert!(worst <= 1e-12 * scale, "{name} {model:?}: {worst} vs {scale}");
                    if model == Model::Linear {
                        assert_eq!(worst, 0.0, "the linear path uses only + and *");
                    }
                }
            }
        }
    }

    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        for name in ["row-unit", "cultivator"] {
            let imp = Implement::preset(name).unwrap();
            for model in [Model::Nonlinear, Model::Linear] {
                let mut set = Settings::new(3.0, 3.0);
                set.model = model;
                let sim = Simulation::new(&imp, &class_c(), &set).unwrap();
                let runs: Vec<u64> = (20..28).collect();
                let keep = [Keep { decimate: 7, spectrum: true }; 8];
                let mut sc = sim.scratch();
                let reference = sim.group_on(Isa::Baseline, &mut sc, 5, &runs[..4], &keep).unwrap();
                for isa in [Isa::Avx2, Isa::Avx512] {
                    let lanes = isa.min(Isa::supported()).lanes();
                    let got = sim.group_on(isa, &mut sc, 5, &runs[..lanes], &keep).unwrap();
                    assert_eq!(got.len(), lanes);
                    for (a, b) in got.iter().zip(&reference) {
                        assert_eq!(a.run, b.run);
                        assert_eq!(a.stats, b.stats, "{name} {model:?} {isa:?}");
                        assert_eq!(a.histogram, b.histogram);
                        assert_eq!(a.spectrum, b.spectrum);
                        assert_eq!(a.trace, b.trace);
                    }
                }
            }
        }
    }

    #[test]
    fn a_run_longer_than_the_step_limit_is_refused() {
        let imp = Implement::preset("row-unit").unwrap();
        let mut set = Settings::new(3.0, 1.0);
        set.dt = Some(1e-3);
        // just over the limit, far over it, and where `steps + 1` used to overflow
        let at_limit = MAX_STEPS as f64 * 1e-3;
        for duration in [1e7, 1e30, f64::MAX, 1.01 * at_limit] {
            set.duration = duration;
            match Simulation::new(&imp, &class_c(), &set) {
                Err(Error::InvalidParameter { name, value, expected }) => {
                    assert_eq!(name, "duration");
                    assert_eq!(value, duration.to_string());
                    assert!(expected.contains("split"), "{expected}");
                }
                other => panic!("duration {duration}: {other:?}"),
            }
        }
        // a huge warm-up no longer overflows `warmup_steps + 16`: it is the too-short
        // duration that is reported
        set.duration = 1.0;
        set.warmup = Some(1e300);
        match Simulation::new(&imp, &class_c(), &set) {
            Err(Error::InvalidParameter { name, .. }) => assert_eq!(name, "duration"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_diverging_lane_names_its_run_and_the_time() {
        let imp = Implement::preset("cultivator").unwrap();
        let mut set = Settings::new(3.0, 2.0);
        set.dt = Some(1e-3);
        for model in [Model::Nonlinear, Model::Linear] {
            set.model = model;
            let sim = Simulation::new(&imp, &class_c(), &set).unwrap();
            let (n, dx) = sim.profile_sampling();
            let good = vec![0.0; n];
            let mut bad = vec![0.0; n];
            bad[1000] = f64::NAN; // 3 m into the profile
            let tracks: Vec<Track<'_>> =
                [&good, &bad].iter().map(|p| Track::new([p, p, p], &sim.layout, 3.0, sim.dt, dx)).collect();
            let mut out = Outputs::<Pack<4>>::new(&sim, &[Keep::default(); 2], None);
            let err = match model {
                Model::Nonlinear => sim.rk4_lanes(&tracks, &[7, 8], &mut out),
                Model::Linear => {
                    let lin = sim.linear.as_ref().unwrap();
                    sim.linear_lanes(lin, &tracks, &[7, 8], &mut out)
                }
            }
            .unwrap_err();
            // the first point to carry the NaN into the state reads sample 1000 at
            // t = (1000 dx − offset)/V0: in the linear model the front roller; in the
            // nonlinear one the working body, always engaged, whereas a roller's
            // contact test `δ > 0` is false for NaN
            let first = if model == Model::Linear { sim.layout.span } else { sim.layout.offset[2] };
            let t_front = (1000.0 * dx - first) / 3.0;
            match err {
                Error::Diverged { run, time, .. } => {
                    assert_eq!(run, 8);
                    assert!(
                        (time - t_front).abs() <= 2.0 * sim.dt + 1e-12,
                        "{model:?}: t = {time} vs {t_front}"
                    );
                }
                other => panic!("{other}"),
            }
        }
    }
}
