//! What a run produces (docs/model.md §2.7): its statistics, histogram, spectrum and trace,
//! and the sampler that feeds them from the output samples of the time loop — the
//! counting after the warm-up, the trace decimation and the spectrum series, written
//! once for every integrator ([`crate::engine::integrate`]).

use crate::engine::integrate::{Integrator, Sample};
use crate::engine::stats::{
    Histogram, LaneControls, LaneHistograms, LaneStats, RunStats, Thresholds, welch, welch_segment,
};
use crate::lanes::Real;
use crate::mechanism::Domain;
use crate::{Error, Result};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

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
    /// The soil heights the run read under O, O₁, W at each sample's time (the
    /// rollers' envelope with `roller_envelope`), m: what [`Implement::pose`] takes.
    ///
    /// [`Implement::pose`]: crate::mechanism::Implement::pose
    pub soil: Vec<[f64; 3]>,
    /// The run's soil profile ξ (the working body's track), samples `surface_dx` apart.
    pub surface: Vec<f64>,
    /// Spacing of [`Trace::surface`], m.
    pub surface_dx: f64,
    /// X of the profile's first sample relative to A at t = 0, m: sample i lies at
    /// X = surface_origin + i·surface_dx − V₀ t (docs/model.md §4.2).
    pub surface_origin: f64,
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
    /// Its likelihood ratio's logarithm under importance sampling (0: the plain surface).
    pub log_weight: f64,
    /// Its importance-sampling level β (0: the plain surface).
    pub level: f64,
}

/// What to keep of a run beyond its statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Keep {
    /// Record a trace with every `decimate`-th sample (0: no trace).
    pub decimate: usize,
    /// Compute the spectrum.
    pub spectrum: bool,
}

/// What one lane keeps beyond its statistics and histogram.
#[derive(Debug)]
struct Extras {
    series: Option<Vec<f64>>,
    trace: Option<Trace>,
}

/// How the output samples of a run are counted: its step and warm-up.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sampling {
    /// Time step, s.
    pub dt: f64,
    /// Samples n < `warmup_steps` are not counted.
    pub warmup_steps: usize,
    /// Samples counted per run.
    pub counted: usize,
    /// Depth-deviation band, m.
    pub tolerance: f64,
    /// The model's domain (nonlinear runs only): a sample outside it ends the run
    /// ([`Error::LeftDomain`]).
    pub domain: Option<Domain>,
    /// Whether to keep each lane's deepest roller penetration: only for RK4 with a
    /// hardening contact, whose step is checked against it after the run.
    pub track_penetration: bool,
    /// Whether the runs keep control statistics (their linear model's samples, fed by
    /// [`Outputs::push_control`]).
    pub control: bool,
    /// The depth deviations whose crossings each run counts.
    pub thresholds: Thresholds,
    /// Whether the time fractions are located within the steps (nonlinear runs) or
    /// counted per sample (linear runs, docs/model.md §4.4).
    pub located: bool,
}

/// A lane group's outputs: the statistics accumulated in SIMD lanes, the histogram,
/// spectrum series and trace of each lane.
#[derive(Debug)]
pub(crate) struct Outputs<T> {
    stats: LaneStats<T>,
    controls: Option<LaneControls<T>>,
    histograms: LaneHistograms,
    lanes: Vec<Extras>,
    spectra: bool,
    tracing: bool,
    decimate: usize,
    warmup_steps: usize,
    dt: f64,
    cancel: Option<Arc<AtomicBool>>,
    domain: Option<Domain>,
    /// The deepest roller penetrations seen, lane-wise (for RK4's a-posteriori step
    /// check).
    max_penetration: [T; 2],
    track_penetration: bool,
    /// The first sample outside the domain: (step, lane, what).
    left: Option<(usize, usize, String)>,
}

impl<T: Real> Outputs<T> {
    /// Outputs for the lanes of `keep`, one per lane, of a batch whose cancel flag is
    /// `cancel`.
    pub(crate) fn new(sampling: Sampling, keep: &[Keep], cancel: Option<Arc<AtomicBool>>) -> Outputs<T> {
        let tol = sampling.tolerance;
        Outputs {
            stats: LaneStats::new(tol).with_thresholds(sampling.thresholds).with_located(sampling.located),
            controls: sampling.control.then(|| LaneControls::new(tol)),
            histograms: LaneHistograms::new(tol, keep.len()),
            lanes: keep
                .iter()
                .map(|k| Extras {
                    series: k.spectrum.then(|| Vec::with_capacity(sampling.counted)),
                    trace: (k.decimate > 0).then(Trace::default),
                })
                .collect(),
            spectra: keep.iter().any(|k| k.spectrum),
            tracing: keep.iter().any(|k| k.decimate > 0),
            // traces share one decimation per group (a batch records with one)
            decimate: keep.iter().map(|k| k.decimate).max().unwrap_or(1).max(1),
            warmup_steps: sampling.warmup_steps,
            dt: sampling.dt,
            cancel,
            domain: sampling.domain,
            max_penetration: [T::zero(); 2],
            track_penetration: sampling.track_penetration,
            left: None,
        }
    }

    /// The first sample outside the model's domain, as the error naming its run (of
    /// the lanes' runs `runs`), time and quantity.
    #[inline(always)]
    pub(crate) fn left_domain(&self, runs: &[u64]) -> Result<()> {
        match &self.left {
            None => Ok(()),
            Some((n, lane, why)) => Err(Error::LeftDomain {
                run: runs.get(*lane).or(runs.last()).copied().unwrap_or_default(),
                time: *n as f64 * self.dt,
                detail: why.clone(),
            }),
        }
    }

    /// The deepest penetration of each roller in each lane, m.
    pub(crate) fn max_penetration(&self) -> [[f64; crate::lanes::MAX_LANES]; 2] {
        self.max_penetration.map(T::unpack)
    }

    /// Whether the batch was cancelled; looked at every 1024 steps (about a millisecond).
    #[inline(always)]
    pub(crate) fn cancelled(&self, n: usize) -> Result<()> {
        match &self.cancel {
            Some(c) if n.is_multiple_of(1024) && c.load(Ordering::Relaxed) => {
                Err(Error::Cancelled { finished: 0, total: self.lanes.len() })
            }
            _ => Ok(()),
        }
    }

    /// The sample at step n of integrator `it`: Δh and roller forces per lane, and the
    /// state, turned into (q, q̇) by `it` only when a trace takes this sample.
    #[inline(always)]
    pub(crate) fn push<I: Integrator<T>>(&mut self, n: usize, sample: &Sample<T>, it: &I) {
        // a method of the integrator, not a closure: a closure LLVM leaves out of line is
        // compiled without the kernel's instruction set and pins the integrator's state
        // to memory
        let (dh, force) = (sample.depth_deviation, sample.roller_force);
        if let Some(domain) = &self.domain {
            let (q, delta) = (it.coordinates(&sample.state).0, sample.penetration);
            if self.track_penetration {
                self.max_penetration =
                    [self.max_penetration[0].max(delta[0]), self.max_penetration[1].max(delta[1])];
            }
            if self.left.is_none() && !domain.contains(q, delta) {
                self.left = self.first_exit(domain, n, q, delta);
            }
        }
        if n >= self.warmup_steps {
            self.stats.push(dh, force, sample.contact);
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
            let (q, qd) = it.coordinates(&sample.state);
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

    /// The linear model's sample at step n (Δh and roller forces per lane), counted
    /// after the warm-up exactly as [`Outputs::push`] counts a linear run's.
    #[inline(always)]
    pub(crate) fn push_control(&mut self, n: usize, dh: T, force: [T; 2]) {
        if n >= self.warmup_steps
            && let Some(c) = self.controls.as_mut()
        {
            c.push(dh, force);
        }
    }

    /// Which lane left the domain at step n, and how (the scalar check of each lane).
    #[inline(never)]
    fn first_exit(
        &self,
        domain: &Domain,
        n: usize,
        q: [T; 2],
        delta: [T; 2],
    ) -> Option<(usize, usize, String)> {
        let (q, delta) = (q.map(T::unpack), delta.map(T::unpack));
        (0..self.lanes.len())
            .find_map(|l| domain.exit([q[0][l], q[1][l]], [delta[0][l], delta[1][l]]).map(|why| (n, l, why)))
    }

    /// The outputs of the lanes' runs `runs`, in lane order.
    pub(crate) fn finish(self, runs: &[u64]) -> Vec<RunOutput> {
        let dt = self.dt;
        let (stats, controls, histograms) = (self.stats, self.controls, self.histograms);
        self.lanes
            .into_iter()
            .zip(runs)
            .enumerate()
            .map(|(l, (e, &run))| RunOutput {
                run,
                stats: stats.lane(l).with_control(controls.map(|c| c.lane(l))),
                histogram: histograms.lane(l),
                spectrum: e.series.map(|x| welch(&x, dt, welch_segment(x.len())).1),
                trace: e.trace,
                log_weight: 0.0,
                level: 0.0,
            })
            .collect()
    }
}
