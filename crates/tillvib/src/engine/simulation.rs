//! One run or many of an implement over a field profile (docs/model.md §2.5): the set-up
//! with every default resolved (step dx = V₀·dt, warm-up, profile length), and a lane
//! group of runs from its profiles to its outputs on the instruction set of
//! [`crate::dispatch`]: the nonlinear model by RK4 or Dormand–Prince, or the linear
//! model by its exact discretisation, each driven by the one time loop of
//! [`crate::engine::integrate`].
//!
//! Times are on the step grid t_n = n·dt, n = 0..=N with N = round(duration/dt); the
//! statistics count the samples n ≥ n_w = ceil(warmup/dt).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use crate::dispatch::{self, Kernel, Simd};
use crate::engine::batch::Control;
use crate::engine::control::Controlled;
use crate::engine::dopri5::NonlinearRun;
use crate::engine::exact::{self, LinearLanes, LinearRun};
use crate::engine::integrate::integrate;
use crate::engine::outputs::{Keep, Outputs, RunOutput, Sampling};
use crate::engine::rk4::{self, NonlinearLanes};
use crate::engine::scratch::{Lease, ProfileShape, Scratch, ScratchPool};
use crate::engine::settings::{Model, Settings};
use crate::engine::stats::welch_segment;
use crate::engine::step::{self, ModeRates};
use crate::engine::track::{LaneHeights, Layout, StepReader, Track};
use crate::lanes::Real;
use crate::mechanism::{Implement, LinearModel};
use crate::profile::{Field, IsoSpectrum, Synthesizer};
use crate::{Error, Result};

/// Most time steps one run may take (2^24, 4.7 h of simulated time at dt = 1 ms).
/// Every thread of a batch holds its lanes' profiles (up to 8 lanes × 3 tracks of
/// about as many samples as steps, 8 bytes each) and, while a lane group runs, one
/// lane-interleaved copy of each distinct track: up to 6.4 GB per thread at this limit
/// (a lone run: 0.8 GB). Longer stretches of field are simulated as several runs.
pub const MAX_STEPS: usize = 1 << 24;

/// Most profile samples one run may read (the steps plus the track span and, for a
/// synthetic field, at least its longest wave): [`MAX_STEPS`] plus as many again.
pub const MAX_RUN_SAMPLES: usize = 2 * MAX_STEPS;

/// A validated simulation set-up: implement, field and settings with every default
/// resolved. Shared by the threads of a batch; each thread borrows its buffers
/// (profile generator, tracks) from a pool kept here, so they are built once per
/// thread, not once per chunk.
#[derive(Debug, Clone)]
pub struct Simulation {
    implement: Implement,
    settings: Settings,
    dt: f64,
    dx: f64,
    steps: usize,
    warmup_steps: usize,
    samples: usize,
    layout: Layout,
    radius: [f64; 2],
    depth_star: f64,
    linear: Option<LinearRun>,
    /// The linear model stepped beside a nonlinear run for its control statistics
    /// (the same discretisation a linear run at this dt has), if it keeps them.
    control: Option<LinearRun>,
    /// The field's displacement spectrum (none for a measured profile), for the
    /// control statistics' expectations.
    pub(crate) spectrum: Option<IsoSpectrum>,
    /// The linear model, kept for nonlinear RK4 runs to check their step against the
    /// stiffest contact they reach.
    step_check: Option<LinearModel>,
    synth: Synthesizer,
    spare: ScratchPool,
}

impl Simulation {
    /// Validates the inputs and resolves the defaults (step, warm-up, profile length).
    pub fn new(implement: &Implement, field: &Field, settings: &Settings) -> Result<Simulation> {
        let s = settings.clone();
        s.validate()?;
        let speed = s.speed;
        let lin = implement.linearize()?;
        let (a, e, f) = exact::first_order(&lin.m, &lin.c, &lin.k, &lin.b, &lin.bd)?;
        let rates = ModeRates::of(&a)?;
        let n_max = field.band().1;
        let dt = match s.dt {
            Some(dt) => {
                step::check_dt(dt, &rates, speed, n_max, s.is_rk4())?;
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
        if flat.working_depth.is_nan() || flat.working_depth <= 0.0 {
            return Err(Error::invalid(
                "h_a",
                implement.params().h_a,
                format!(
                    "puts the working body out of the soil at equilibrium (working depth {:.4} m): \
                     the model's soil force would act in the air; lower the hitch (h_a) or the \
                     working body (w.z)",
                    flat.working_depth
                ),
            ));
        }
        let radius = [implement.params().rollers[0].r, implement.params().rollers[1].r];
        let linear = match s.model {
            Model::Linear => Some(LinearRun::new(&lin, &a, &e, &f, dt, flat.q)?),
            Model::Nonlinear => None,
        };
        let control = match s.has_control() {
            true => Some(LinearRun::new(&lin, &a, &e, &f, dt, flat.q)?),
            false => None,
        };
        let step_check = (s.model == Model::Nonlinear && s.is_rk4()).then_some(lin);
        Ok(Simulation {
            implement: implement.clone(),
            settings: s,
            dt,
            dx,
            steps,
            warmup_steps,
            samples,
            layout,
            radius,
            depth_star: flat.working_depth,
            linear,
            control,
            spectrum: field.spectrum().copied(),
            step_check,
            synth,
            spare: ScratchPool::default(),
        })
    }

    /// The implement simulated.
    pub fn implement(&self) -> &Implement {
        &self.implement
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
        self.spare.take(&self.synth)
    }

    /// One run, alone. Bit-identical to the same run inside [`Simulation::runs`].
    pub fn run(&self, seed: u64, run: u64, keep: Keep) -> Result<RunOutput> {
        let mut scratch = self.scratch();
        let out = self.group(Simd::current(), &mut scratch, seed, &[run], &[keep]);
        self.spare.give_back(scratch);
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
        let simd = Simd::current();
        let lanes = if self.settings.is_dopri5() { 1 } else { simd.isa().lanes() };
        let groups: Vec<Result<Vec<RunOutput>>> = runs
            .par_chunks(lanes)
            .map_init(
                || Lease::new(&self.spare, &self.synth, control.flag()),
                |lease, chunk| {
                    if control.is_cancelled() {
                        return Err(Error::Cancelled { finished: 0, total: runs.len() });
                    }
                    let keeps: Vec<Keep> = chunk.iter().map(|&r| keep(r)).collect();
                    let out = match lease.scratch.as_mut() {
                        Some(s) => self.group(simd, s, seed, chunk, &keeps),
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

    /// Up to [`crate::dispatch::Isa::lanes`] runs side by side on level `simd`.
    fn group(
        &self,
        simd: Simd,
        scratch: &mut Scratch,
        seed: u64,
        runs: &[u64],
        keep: &[Keep],
    ) -> Result<Vec<RunOutput>> {
        dispatch::run(simd, Group { sim: self, scratch, seed, runs, keep })
    }

    fn sampling(&self) -> Sampling {
        Sampling {
            dt: self.dt,
            warmup_steps: self.warmup_steps,
            counted: self.counted_samples(),
            tolerance: self.settings.tolerance,
            domain: (self.settings.model == Model::Nonlinear).then(|| self.implement.domain()),
            // a linear contact (p = 1) never stiffens: the check has nothing to find
            track_penetration: self.step_check.is_some()
                && self.implement.params().rollers.iter().any(|r| r.p > 1.0),
            control: self.control.is_some(),
        }
    }

    /// RK4's step checked a posteriori (docs/model.md §4.1): the step was chosen or
    /// checked on the modes at the equilibrium, which a hardening contact (p > 1)
    /// outgrows as it is pressed in. With each roller's tangent stiffness at the largest
    /// penetration a lane's run reached, the fastest mode must still allow the step.
    fn check_rk4_step(
        &self,
        runs: &[u64],
        max_penetration: [[f64; crate::lanes::MAX_LANES]; 2],
    ) -> Result<()> {
        let Some(lin) = &self.step_check else { return Ok(()) };
        for (l, &run) in runs.iter().enumerate() {
            let k_t = [0, 1].map(|i| self.implement.contact_stiffness_at(i, max_penetration[i][l]));
            if (0..2).all(|i| k_t[i] <= lin.roller_stiffness[i] * (1.0 + 1e-9)) {
                continue;
            }
            let stiff = lin.with_contact_stiffness([0, 1].map(|i| k_t[i].max(lin.roller_stiffness[i])));
            let rates = ModeRates::of(&stiff.state_matrix())?;
            let stable = rk4::stable_step(rates.fastest);
            if self.dt > stable {
                return Err(Error::StepOutgrown {
                    run,
                    dt: self.dt,
                    safe_dt: step::round_down_125(stable),
                    reason: format!(
                        "its rollers were pressed in to a contact stiffness of [{:.3e}, {:.3e}] N/m \
                         (at equilibrium [{:.3e}, {:.3e}]), where the fastest mode has |lambda| = {:.1} 1/s \
                         and RK4 is unstable or grossly inaccurate",
                        k_t[0], k_t[1], lin.roller_stiffness[0], lin.roller_stiffness[1], rates.fastest
                    ),
                });
            }
        }
        Ok(())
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
        let shape = ProfileShape {
            samples: self.samples,
            dx: self.dx,
            envelope_radius: self.settings.roller_envelope.then_some(self.radius),
            layout: &self.layout,
            speed: self.settings.speed,
            dt: self.dt,
        };
        let (runs, keep) = (&runs[..lanes], &keep[..lanes]);
        let cancel = scratch.cancel.clone();
        let tracks = scratch.tracks(&shape, seed, runs)?;
        let (steps, dt) = (self.steps, self.dt);
        if self.settings.is_dopri5() {
            return self.dopri5_runs(&tracks, runs, keep, cancel);
        }
        let readers = self.readers(&tracks)?;
        let heights = LaneHeights::<T>::new(&readers, steps + 1);
        let mut out = Outputs::<T>::new(self.sampling(), keep, cancel);
        match &self.linear {
            Some(lin) => integrate(LinearLanes::<T>::new(lin, &heights, dt), steps, dt, runs, &mut out)?,
            None => {
                let x = NonlinearLanes::<T>::start(&self.implement, &readers)?;
                let it = NonlinearLanes::<T>::new(&self.implement, x, &heights, dt, self.depth_star);
                let result = match &self.control {
                    Some(lin) => {
                        let it = Controlled::new(it, LinearLanes::<T>::new(lin, &heights, dt));
                        integrate(it, steps, dt, runs, &mut out)
                    }
                    None => integrate(it, steps, dt, runs, &mut out),
                };
                // an outgrown step is the cause of a divergence or a domain exit it led to
                self.check_rk4_step(runs, out.max_penetration())?;
                result?
            }
        }
        Ok(out.finish(runs))
    }

    /// Dormand–Prince over each run of `tracks` in turn. Kept out of the lane kernels:
    /// it is scalar, so a copy per instruction set would only add code to them.
    #[inline(never)]
    fn dopri5_runs(
        &self,
        tracks: &[Track<'_>],
        runs: &[u64],
        keep: &[Keep],
        cancel: Option<Arc<AtomicBool>>,
    ) -> Result<Vec<RunOutput>> {
        let (steps, dt) = (self.steps, self.dt);
        let mut all = Vec::with_capacity(tracks.len());
        for (l, track) in tracks.iter().enumerate() {
            let (run, keep) = (&runs[l..=l], &keep[l..=l]);
            let mut out = Outputs::<f64>::new(self.sampling(), keep, cancel.clone());
            let it =
                NonlinearRun::new(&self.implement, track, dt, self.settings.rtol, self.depth_star, run[0])?;
            match &self.control {
                Some(lin) => {
                    // the heights at the step times, as the lane kernels read them: the
                    // linear model's samples are the bits of a linear run's
                    let readers = self.readers(std::slice::from_ref(track))?;
                    let heights = LaneHeights::<f64>::new(&readers, steps + 1);
                    integrate(
                        Controlled::new(it, LinearLanes::new(lin, &heights, dt)),
                        steps,
                        dt,
                        run,
                        &mut out,
                    )?
                }
                None => integrate(it, steps, dt, run, &mut out)?,
            }
            all.extend(out.finish(run));
        }
        Ok(all)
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
}

/// A lane group of a simulation as a [`Kernel`], compiled once per instruction set.
struct Group<'a> {
    sim: &'a Simulation,
    scratch: &'a mut Scratch,
    seed: u64,
    runs: &'a [u64],
    keep: &'a [Keep],
}

impl Kernel for Group<'_> {
    type Output = Result<Vec<RunOutput>>;
    #[inline(always)]
    fn run<T: Real>(self) -> Self::Output {
        self.sim.group_in::<T>(self.scratch, self.seed, self.runs, self.keep)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dispatch::{Avx2Token, Avx512Token};
    use crate::engine::settings::Method;
    use crate::lanes::Pack;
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

    /// Level `simd` gives, for `lanes` runs at once, the bits of the baseline level.
    fn gives_the_baseline_bits(simd: Simd, lanes: usize) {
        for name in ["row-unit", "cultivator"] {
            let imp = Implement::preset(name).unwrap();
            for (model, method) in [(Model::Nonlinear, Method::Rk4), (Model::Linear, Method::Rk4)] {
                let mut set = Settings::new(3.0, 3.0);
                (set.model, set.method) = (model, method);
                let sim = Simulation::new(&imp, &class_c(), &set).unwrap();
                let runs: Vec<u64> = (20..28).collect();
                let keep = [Keep { decimate: 7, spectrum: true }; 8];
                let mut sc = sim.scratch();
                let reference = [
                    sim.group(Simd::Baseline, &mut sc, 5, &runs[..4], &keep).unwrap(),
                    sim.group(Simd::Baseline, &mut sc, 5, &runs[4..], &keep).unwrap(),
                ]
                .concat();
                let got = sim.group(simd, &mut sc, 5, &runs[..lanes], &keep).unwrap();
                assert_eq!(got.len(), lanes);
                for (a, b) in got.iter().zip(&reference) {
                    assert_eq!(a.run, b.run);
                    assert_eq!(a.stats, b.stats, "{name} {model:?} {simd:?}");
                    assert_eq!(a.histogram, b.histogram);
                    assert_eq!(a.spectrum, b.spectrum);
                    assert_eq!(a.trace, b.trace);
                }
            }
        }
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx2), ignore = "this CPU has no AVX2")]
    fn avx2_gives_the_baseline_bits() {
        let token = Avx2Token::detect().expect("the build script found AVX2 and FMA on this CPU");
        gives_the_baseline_bits(Simd::Avx2(token), 4);
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx512), ignore = "this CPU has no AVX-512")]
    fn avx512_gives_the_baseline_bits() {
        let token = Avx512Token::detect().expect("the build script found AVX-512 on this CPU");
        gives_the_baseline_bits(Simd::Avx512(token), 8);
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
        for (model, method) in [
            (Model::Nonlinear, Method::Rk4),
            (Model::Linear, Method::Rk4),
            (Model::Nonlinear, Method::Dopri5),
        ] {
            (set.model, set.method) = (model, method);
            let sim = Simulation::new(&imp, &class_c(), &set).unwrap();
            let (n, dx) = sim.profile_sampling();
            let good = vec![0.0; n];
            let mut bad = vec![0.0; n];
            bad[1000] = f64::NAN; // 3 m into the profile
            let tracks: Vec<Track<'_>> =
                [&good, &bad].iter().map(|p| Track::new([p, p, p], &sim.layout, 3.0, sim.dt, dx)).collect();
            let readers = sim.readers(&tracks).unwrap();
            let heights = LaneHeights::<Pack<4>>::new(&readers, sim.steps + 1);
            let (steps, dt, runs) = (sim.steps, sim.dt, [7, 8]);
            let err = match (model, method) {
                (Model::Linear, _) => {
                    let mut out = Outputs::<Pack<4>>::new(sim.sampling(), &[Keep::default(); 2], None);
                    let lin = sim.linear.as_ref().unwrap();
                    integrate(LinearLanes::new(lin, &heights, dt), steps, dt, &runs, &mut out)
                }
                (_, Method::Rk4) => {
                    let mut out = Outputs::<Pack<4>>::new(sim.sampling(), &[Keep::default(); 2], None);
                    let x = NonlinearLanes::start(&imp, &readers).unwrap();
                    integrate(
                        NonlinearLanes::new(&imp, x, &heights, dt, sim.depth_star),
                        steps,
                        dt,
                        &runs,
                        &mut out,
                    )
                }
                (_, Method::Dopri5) => {
                    let mut out = Outputs::<f64>::new(sim.sampling(), &[Keep::default()], None);
                    let it = NonlinearRun::new(&imp, &tracks[1], dt, set.rtol, sim.depth_star, 8).unwrap();
                    integrate(it, steps, dt, &runs[1..], &mut out)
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
                        "{model:?} {method:?}: t = {time} vs {t_front}"
                    );
                }
                other => panic!("{model:?} {method:?}: {other}"),
            }
        }
    }
}
