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
use crate::engine::carrier;
use crate::engine::control::{self, Controlled};
use crate::engine::dopri5::NonlinearRun;
use crate::engine::exact::{self, LinearLanes, LinearRun, SoilRun};
use crate::engine::expectation::{self, ControlExpectations, Reading};
use crate::engine::importance::{self as importance, Proposal};
use crate::engine::integrate::integrate;
use crate::engine::outputs::{Keep, Outputs, RunOutput, Sampling};
use crate::engine::rk4::{self, NonlinearLanes};
use crate::engine::scratch::{Lease, ProfileShape, Scratch, ScratchPool};
use crate::engine::settings::{Method, Model, Settings};
use crate::engine::stats::welch_segment;
use crate::engine::step::{self, ModeRates};
use crate::engine::track::{LaneHeights, Layout, StepReader, Track};
use crate::lanes::Real;
use crate::mechanism::{Implement, LinearModel};
use crate::profile::{Field, SoilVariability, Synthesizer};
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
///
/// A short campaign: one run alone is bit for bit the same run inside a batch, and
/// its statistics count the samples after the warm-up.
///
/// ```
/// use tillvib::engine::batch::Control;
/// use tillvib::engine::{Keep, Settings, Simulation};
/// use tillvib::mechanism::Implement;
/// use tillvib::profile::{DEFAULT_BAND, Field, IsoClass};
///
/// let implement = Implement::preset("row-unit")?;
/// let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND)?;
/// let mut settings = Settings::new(3.0, 4.0); // 3 m/s for 4 s, nonlinear RK4
/// settings.warmup = Some(1.0);
/// let sim = Simulation::new(&implement, &field, &settings)?;
///
/// let alone = sim.run(42, 2, Keep::default())?;
/// assert_eq!(alone.stats.count, sim.counted_samples() as u64);
/// assert!(alone.stats.rms_depth_deviation() > 0.0);
///
/// let batch = sim.runs(42, &[0, 1, 2, 3, 4], |_| Keep::default(), &Control::new())?;
/// assert_eq!(batch.len(), 5);
/// assert_eq!(batch[2].run, 2);
/// assert_eq!(batch[2].stats, alone.stats);
/// assert_ne!(batch[1].stats, alone.stats); // another run rolls over another profile
/// # Ok::<(), tillvib::Error>(())
/// ```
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
    /// What the runs integrate, chosen once here.
    plan: Plan,
    synth: Synthesizer,
    /// The field, for the expectations of the linear statistics.
    field: Field,
    /// The importance-sampling mixture, if asked: it changes the runs' surfaces and
    /// weighs them (docs/model.md §4.10), whatever the plan integrates.
    proposal: Option<Proposal>,
    /// The field's soil variability along the row (docs/model.md §3.8), if any: each
    /// run's factor streams, read by every plan (its linear input is the plan's).
    soil: Option<SoilVariability>,
    spare: ScratchPool,
}

/// What a simulation integrates, chosen once when it is built
/// ([`Simulation::new`]): the base the implement hangs on × the model and its
/// integrator, each variant holding what its runs need and nothing else, so a lane
/// group matches on it once.
// one per simulation, built once and only borrowed: its variants' sizes do not matter
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub(crate) enum Plan {
    /// A held fixed (docs/model.md §2.1–§2.10).
    Fixed(Solver),
    /// A moved by the carrying vehicle (§2.11), whose tyres read the surface where
    /// `tyres` says.
    Carried {
        /// Where the tyres read the profile (front, rear, rear again).
        tyres: Layout,
        /// The model of implement and vehicle together.
        solver: CarriedSolver,
    },
}

/// The model and integrator of an implement whose hitch point A is fixed.
// one per simulation, built once and only borrowed: its variants' sizes do not matter
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub(crate) enum Solver {
    /// The linear model stepped exactly (§4.3), with the soil variability's linear
    /// input (§3.8) if the field's soil varies.
    Exact { run: LinearRun, soil: Option<SoilRun> },
    /// The nonlinear model by RK4 in SIMD lanes, its step checked a posteriori against
    /// the stiffest contact a run reaches (§4.1) on the linear model `step_check`, with
    /// the linear model stepped beside it for the control statistics if they are kept.
    Rk4 { step_check: LinearModel, control: Option<ControlRun<LinearRun, SoilRun>> },
    /// The nonlinear model by Dormand–Prince, one run at a time, with the control run
    /// if the control statistics are kept.
    Dopri5 { control: Option<ControlRun<LinearRun, SoilRun>> },
}

/// The exact linear model stepped beside a nonlinear run for its control statistics
/// (docs/model.md §4.9): the same discretisation a linear run has, with the soil
/// factor's linear input g over varying soil, so that its statistics are a linear run's
/// bits.
#[derive(Debug, Clone)]
pub(crate) struct ControlRun<R, S> {
    run: R,
    soil: Option<S>,
}

/// The model and integrator of an implement on its carrying vehicle (§2.11).
// one per simulation, built once and only borrowed: its variants' sizes do not matter
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub(crate) enum CarriedSolver {
    /// The linear model of implement and vehicle stepped exactly, with the soil
    /// variability's linear input through the combined system if the soil varies.
    Exact { run: carrier::Run, soil: Option<carrier::SoilRun> },
    /// The moving-hitch equations by RK4 in SIMD lanes, the step checked as without a
    /// carrier, with the carrier's linear run beside it for the control statistics.
    Rk4 { step_check: LinearModel, control: Option<ControlRun<carrier::Run, carrier::SoilRun>> },
    /// The moving-hitch equations by Dormand–Prince, one run at a time, with the control
    /// run if the statistics are kept.
    Dopri5 { control: Option<ControlRun<carrier::Run, carrier::SoilRun>> },
}

impl Plan {
    /// Whether the runs step the linear model (and so read the soil's g, not its f).
    fn is_exact(&self) -> bool {
        matches!(
            self,
            Plan::Fixed(Solver::Exact { .. }) | Plan::Carried { solver: CarriedSolver::Exact { .. }, .. }
        )
    }
    /// The linear model RK4's step is checked on, if the plan steps by RK4.
    fn step_check(&self) -> Option<&LinearModel> {
        match self {
            Plan::Fixed(Solver::Rk4 { step_check, .. })
            | Plan::Carried { solver: CarriedSolver::Rk4 { step_check, .. }, .. } => Some(step_check),
            _ => None,
        }
    }
    /// Whether a linear run steps beside the nonlinear model for the control statistics.
    fn has_control(&self) -> bool {
        match self {
            Plan::Fixed(Solver::Rk4 { control, .. } | Solver::Dopri5 { control }) => control.is_some(),
            Plan::Carried {
                solver: CarriedSolver::Rk4 { control, .. } | CarriedSolver::Dopri5 { control },
                ..
            } => control.is_some(),
            _ => false,
        }
    }
}

/// A lane group's profiles and what it keeps, handed from [`Simulation::group_in`] to
/// the plan's integration.
struct GroupInputs<'g, 's> {
    tracks: &'g [Track<'s>],
    /// The soil factors' tracks (empty over uniform soil).
    factor_tracks: &'g [Track<'s>],
    readers: &'g [[StepReader<'s>; 3]],
    /// On a carrier, where its tyres read the surface (empty with A fixed).
    tyre_tracks: &'g [Track<'s>],
    tyre_readers: &'g [[StepReader<'s>; 3]],
    /// The soil factor's g under O, O₁, W for a nonlinear run's control (empty unless
    /// the soil varies and the runs keep control statistics).
    log_factor_tracks: &'g [Track<'g>],
    runs: &'g [u64],
    keep: &'g [Keep],
    cancel: Option<Arc<AtomicBool>>,
}

impl Simulation {
    /// Validates the inputs and resolves the defaults (step, warm-up, profile length).
    pub fn new(implement: &Implement, field: &Field, settings: &Settings) -> Result<Simulation> {
        let s = settings.clone();
        s.validate()?;
        let speed = s.speed;
        // the soil force (if any) at the run's speed; nothing else depends on it
        let bound = implement.at_speed(speed)?;
        let implement = &bound;
        let lin = implement.linearize()?;
        let (a, e, f) = exact::first_order(&lin.m, &lin.c, &lin.k, &lin.b, &lin.bd)?;
        let rates = ModeRates::of(&a)?;
        // with a carrier (docs/model.md §2.11) its modes set the step and warm-up too
        let carrier_system = match implement.carrier() {
            Some(_) => Some(carrier::System::new(&lin)?),
            None => None,
        };
        let rates = match &carrier_system {
            Some(system) => ModeRates::of(&system.a)?,
            None => rates,
        };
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
        let warmup = s.warmup.unwrap_or_else(|| match s.importance {
            // the run's linear response must have forgotten its start (docs/model.md §4.10)
            Some(_) => importance::WARMUP_TIME_CONSTANTS / rates.slowest_decay,
            None => rates.default_warmup(),
        });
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
        let tyre_layout = carrier_system.as_ref().map(|_| carrier::System::tyre_layout(&lin));
        let needed = match &tyre_layout {
            Some(tyres) => {
                layout.samples_needed(steps, speed, dt, dx).max(tyres.samples_needed(steps, speed, dt, dx))
            }
            None => layout.samples_needed(steps, speed, dt, dx),
        };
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
        // the carrier's linear run, for importance sampling's design points (the proposal
        // below) and as the control of a nonlinear run on it
        let carrier_run = match &carrier_system {
            Some(system) => Some(carrier::Run::new(system, &lin, dt, flat.q)?),
            None => None,
        };
        // the mixture's design points and weights are those of the whole linear system's
        // response to the surface: the fixed hitch's, or the carrier's with its five
        // reading points; over varying soil the factor is drawn unshifted from its own law
        // (docs/model.md §4.10)
        let proposal = match &s.importance {
            Some(imp) => {
                if field.spectrum().is_none() {
                    return Err(Error::invalid(
                        "field",
                        "a measured profile",
                        "cannot be importance-sampled: it is one surface, not a random process; \
                         use a synthetic (ISO 8608 or PSD) field",
                    ));
                }
                let run = LinearRun::new(&lin, &a, &e, &f, dt, flat.q)?;
                let on = carrier_run.as_ref().zip(tyre_layout.as_ref());
                let view = expectation::surface_view(&run, on, &layout, dt, dx);
                let model = match &carrier_run {
                    Some(r) => importance::Linear::Carrier(r.clone()),
                    None => importance::Linear::Fixed(run),
                };
                Some(Proposal::new(imp, model, &view, field, dt, dx, steps, warmup_steps, samples)?)
            }
            None => None,
        };
        let soil = field.run_soil();
        // the soil variability's linear input (docs/model.md §3.8), for a linear run and for
        // a nonlinear run's control
        let soil_gains = match soil {
            Some(sv) if s.model == Model::Linear || s.has_control() => {
                Some(implement.soil_gains()?.reaching(sv.rollers))
            }
            _ => None,
        };
        let fixed_exact = |gains: &Option<_>| -> Result<ControlRun<LinearRun, SoilRun>> {
            Ok(ControlRun {
                run: LinearRun::new(&lin, &a, &e, &f, dt, flat.q)?,
                soil: match gains {
                    Some(g) => Some(SoilRun::new(&lin, g, dt)?),
                    None => None,
                },
            })
        };
        let plan = match (carrier_system, tyre_layout) {
            (Some(system), Some(tyres)) => Plan::Carried {
                tyres,
                solver: {
                    let exact = ControlRun {
                        run: match carrier_run {
                            Some(run) => run,
                            None => carrier::Run::new(&system, &lin, dt, flat.q)?,
                        },
                        soil: match &soil_gains {
                            Some(gains) => Some(carrier::SoilRun::new(&system, gains, dt)?),
                            None => None,
                        },
                    };
                    let control = s.has_control().then_some(exact.clone());
                    match (s.model, s.method) {
                        (Model::Linear, _) => CarriedSolver::Exact { run: exact.run, soil: exact.soil },
                        (Model::Nonlinear, Method::Rk4) => CarriedSolver::Rk4 { step_check: lin, control },
                        (Model::Nonlinear, Method::Dopri5) => CarriedSolver::Dopri5 { control },
                    }
                },
            },
            _ => {
                let control = match s.has_control() {
                    true => Some(fixed_exact(&soil_gains)?),
                    false => None,
                };
                Plan::Fixed(match (s.model, s.method) {
                    (Model::Linear, _) => {
                        let exact = fixed_exact(&soil_gains)?;
                        Solver::Exact { run: exact.run, soil: exact.soil }
                    }
                    (Model::Nonlinear, Method::Rk4) => Solver::Rk4 { step_check: lin, control },
                    (Model::Nonlinear, Method::Dopri5) => Solver::Dopri5 { control },
                })
            }
        };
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
            plan,
            synth,
            field: field.clone(),
            proposal,
            soil,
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
    /// The field's profile generator this simulation's threads copy.
    pub(crate) fn synthesizer(&self) -> &Synthesizer {
        &self.synth
    }
    /// The field the runs roll over.
    pub(crate) fn field(&self) -> &Field {
        &self.field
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

    /// σ of the stationary linear Δh the importance-sampling levels are measured in, m
    /// (None without importance sampling).
    pub fn importance_sigma(&self) -> Option<f64> {
        self.proposal.as_ref().map(Proposal::sigma)
    }

    /// The exact expectations of the linear model's run statistics under the field's
    /// own profile process, at this simulation's step, start, warm-up and tolerance
    /// ([`crate::engine::expectation`]): the known means of the control statistics of a
    /// nonlinear campaign, and what a linear campaign's statistics average to. Needs a
    /// synthetic field and rollers reading the surface itself (no envelope).
    pub fn control_expectations(&self) -> Result<ControlExpectations> {
        if self.settings.roller_envelope {
            return Err(Error::invalid(
                "roller_envelope",
                true,
                "makes the rollers' input a nonlinear function of the surface, whose statistics are \
                 not Gaussian; the expectations need roller_envelope = false",
            ));
        }
        let lin = self.implement.linearize()?;
        let (a, e, f) = exact::first_order(&lin.m, &lin.c, &lin.k, &lin.b, &lin.bd)?;
        let flat = self.implement.equilibrium()?;
        let run = LinearRun::new(&lin, &a, &e, &f, self.dt, flat.q)?;
        let coarse = self.synth.coarse_spacing().unwrap_or(self.dx);
        // the system's independent inputs: the surface at every point it is read (on a
        // carrier the tyres' too), and the soil factor's g (docs/model.md §4.9)
        let surface = self.field.sampled_spectrum(self.dx)?;
        let carried = match &self.plan {
            Plan::Carried { tyres, .. } => {
                let system = carrier::System::new(&lin)?;
                Some((carrier::Run::new(&system, &lin, self.dt, flat.q)?, tyres))
            }
            Plan::Fixed(_) => None,
        };
        let on = carried.as_ref().map(|(r, t)| (r, *t));
        let view = expectation::surface_view(&run, on, &self.layout, self.dt, self.dx);
        let mut sources = vec![expectation::Source::surface(view, &surface, coarse)];
        if let Some(sv) = &self.soil {
            // with one-way coupling the soil acts on the implement alone: its response is
            // the fixed hitch's on a carrier too
            let gains = self.implement.soil_gains()?.reaching(sv.rollers);
            let soil_run = SoilRun::new(&lin, &gains, self.dt)?;
            let offsets = self.layout.offset.map(|o| o / self.dx);
            let view = expectation::View::soil(&run, &soil_run, self.dt, offsets);
            sources.push(expectation::Source::soil(view, sv, self.dx));
        }
        let load = carried.as_ref().map_or(run.load, |(r, _)| r.load());
        expectation::control_expectations(&sources, load, &self.reading())
    }

    /// How a run reads its heights and is counted, for [`expectation`].
    fn reading(&self) -> Reading {
        Reading {
            steps: self.steps,
            warmup_steps: self.warmup_steps,
            tolerance: self.settings.tolerance,
            dt: self.dt,
            dx: self.dx,
        }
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
        // one kernel per base, so that each instruction set's copy of a lane group holds
        // only the integrators of its plan (one kernel with every path inlined optimised
        // the fixed hitch's RK4 loop worse: measured 40 % slower)
        match self.plan {
            Plan::Fixed(_) => dispatch::run(simd, Group::<FIXED> { sim: self, scratch, seed, runs, keep }),
            Plan::Carried { .. } => {
                dispatch::run(simd, Group::<CARRIED> { sim: self, scratch, seed, runs, keep })
            }
        }
    }

    fn sampling(&self) -> Sampling {
        Sampling {
            dt: self.dt,
            warmup_steps: self.warmup_steps,
            counted: self.counted_samples(),
            tolerance: self.settings.tolerance,
            domain: (self.settings.model == Model::Nonlinear).then(|| self.implement.domain()),
            // a linear contact (p = 1) never stiffens: the check has nothing to find
            track_penetration: self.plan.step_check().is_some()
                && self.implement.params().rollers.iter().any(|r| r.p > 1.0),
            control: self.plan.has_control(),
            thresholds: self.settings.thresholds,
            located: self.settings.model == Model::Nonlinear,
        }
    }

    /// RK4's step checked a posteriori (docs/model.md §4.1): the step was chosen or
    /// checked on the modes at the equilibrium, which a hardening contact (p > 1)
    /// outgrows as it is pressed in. With each roller's tangent stiffness at the largest
    /// penetration a lane's run reached, the fastest mode must still allow the step.
    fn check_rk4_step(
        &self,
        lin: &LinearModel,
        runs: &[u64],
        max_penetration: [[f64; crate::lanes::MAX_LANES]; 2],
    ) -> Result<()> {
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

    /// Up to `T::WIDTH` runs side by side in the lanes of `T` (a test's way in, on the
    /// build's own instruction set), by the kernel of the plan's base as
    /// [`Simulation::group`] picks it. Not inlined, and one function per base: the two
    /// tests that inlined one kernel with both bases' integrators made the engine's
    /// test build take 41 minutes at opt-level 1 on two cores (18 without them).
    #[cfg(test)]
    #[inline(never)]
    fn group_in<T: Real>(
        &self,
        scratch: &mut Scratch,
        seed: u64,
        runs: &[u64],
        keep: &[Keep],
    ) -> Result<Vec<RunOutput>> {
        match self.plan {
            Plan::Fixed(_) => self.group_on_base::<T, FIXED>(scratch, seed, runs, keep),
            Plan::Carried { .. } => self.group_on_base::<T, CARRIED>(scratch, seed, runs, keep),
        }
    }

    /// [`Simulation::group_of`] compiled once per lane type and base, for
    /// [`Simulation::group_in`].
    #[cfg(test)]
    #[inline(never)]
    fn group_on_base<T: Real, const BASE: u8>(
        &self,
        scratch: &mut Scratch,
        seed: u64,
        runs: &[u64],
        keep: &[Keep],
    ) -> Result<Vec<RunOutput>> {
        self.group_of::<T, BASE>(scratch, seed, runs, keep)
    }

    /// Up to `T::WIDTH` runs side by side, compiled for the plans of `BASE` only
    /// ([`FIXED`] or [`CARRIED`]).
    #[inline(always)]
    fn group_of<T: Real, const BASE: u8>(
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
            proposal: self.proposal.as_ref(),
            soil: self.soil.as_ref().map(|sv| (sv, !self.plan.is_exact())),
        };
        let (runs, keep) = (&runs[..lanes], &keep[..lanes]);
        let cancel = scratch.cancel.clone();
        let (tracks, factor_tracks) = scratch.tracks(&shape, seed, runs)?;
        let readers = self.readers(&tracks)?;
        let (speed, dt) = (self.settings.speed, self.dt);
        // on a carrier the tyres read the surface itself, ahead of the implement
        // (docs/model.md §2.11)
        let tyre_tracks: Vec<Track<'_>> = match &self.plan {
            Plan::Carried { tyres, .. } => {
                tracks.iter().map(|tr| Track::new([tr.heights[2]; 3], tyres, speed, dt, self.dx)).collect()
            }
            Plan::Fixed(_) => Vec::new(),
        };
        let tyre_readers = self.readers(&tyre_tracks)?;
        // each run's likelihood ratio from its own heights (docs/model.md §4.10)
        let weights: Vec<(f64, f64)> = match &self.proposal {
            Some(p) => readers
                .iter()
                .zip(runs)
                .enumerate()
                .map(|(l, (r, &run))| {
                    Ok((p.log_weight(r, tyre_readers.get(l))?, p.component(seed, run).level))
                })
                .collect::<Result<_>>()?,
            None => vec![(0.0, 0.0); runs.len()],
        };
        // a nonlinear run's control over varying soil reads g, as a linear run does
        let log_factors = match &self.soil {
            Some(sv) if self.plan.has_control() => {
                Some(control::log_factors(sv, seed, runs, self.samples, self.dx)?)
            }
            _ => None,
        };
        let log_factor_tracks = match (&self.soil, &log_factors) {
            (Some(sv), Some((g, neutral))) => {
                control::log_factor_tracks(sv, g, neutral, &self.layout, speed, dt, self.dx)
            }
            _ => Vec::new(),
        };
        let group = GroupInputs {
            tracks: &tracks,
            factor_tracks: &factor_tracks,
            readers: &readers,
            tyre_tracks: &tyre_tracks,
            tyre_readers: &tyre_readers,
            log_factor_tracks: &log_factor_tracks,
            runs,
            keep,
            cancel,
        };
        let mut outputs = match &self.plan {
            Plan::Fixed(solver) if BASE != CARRIED => self.fixed::<T>(solver, group)?,
            Plan::Carried { tyres, solver } if BASE != FIXED => self.carried::<T>(tyres, solver, group)?,
            _ => {
                return Err(Error::invalid(
                    "plan",
                    BASE,
                    "a lane group was compiled for another base (an engine bug: please report it)",
                ));
            }
        };
        for (o, &(lw, level)) in outputs.iter_mut().zip(&weights) {
            (o.log_weight, o.level) = (lw, level);
        }
        Ok(self.with_soil(outputs, &tracks))
    }

    /// The soil factors' tracks read at the step times, as the heights are (None over
    /// uniform soil).
    #[inline(always)]
    fn factor_heights<T: Real>(&self, factor_tracks: &[Track<'_>]) -> Result<Option<LaneHeights<T>>> {
        match factor_tracks.is_empty() {
            true => Ok(None),
            false => Ok(Some(LaneHeights::<T>::new(&self.readers(factor_tracks)?, self.steps + 1))),
        }
    }

    /// A lane group with A fixed, by the plan's `solver`.
    #[inline(always)]
    fn fixed<T: Real>(&self, solver: &Solver, g: GroupInputs<'_, '_>) -> Result<Vec<RunOutput>> {
        let (steps, dt, runs) = (self.steps, self.dt, g.runs);
        if let Solver::Dopri5 { control } = solver {
            return self.dopri5_runs(&g, control.as_ref());
        }
        let heights = LaneHeights::<T>::new(g.readers, steps + 1);
        let factors = self.factor_heights::<T>(g.factor_tracks)?;
        let log_factors = self.factor_heights::<T>(g.log_factor_tracks)?;
        let mut out = Outputs::<T>::new(self.sampling(), g.keep, g.cancel);
        match solver {
            Solver::Exact { run, soil } => {
                let soil = soil.as_ref().zip(factors.as_ref());
                integrate(
                    LinearLanes::<T>::new(run, &heights, dt).with_soil(soil),
                    steps,
                    dt,
                    runs,
                    &mut out,
                )?
            }
            Solver::Rk4 { step_check, control } => {
                let x = NonlinearLanes::<T>::start(&self.implement, g.readers)?;
                let it = NonlinearLanes::<T>::new(&self.implement, x, &heights, dt, self.depth_star)
                    .with_soil(factors.as_ref());
                let result = match control {
                    Some(c) => {
                        let soil = c.soil.as_ref().zip(log_factors.as_ref());
                        let linear = LinearLanes::<T>::new(&c.run, &heights, dt).with_soil(soil);
                        integrate(Controlled::new(it, linear), steps, dt, runs, &mut out)
                    }
                    None => integrate(it, steps, dt, runs, &mut out),
                };
                // an outgrown step is the cause of a divergence or a domain exit it led to
                self.check_rk4_step(step_check, runs, out.max_penetration())?;
                result?
            }
            Solver::Dopri5 { .. } => {} // integrated above, one run at a time
        }
        Ok(out.finish(runs))
    }

    /// A lane group on the carrying vehicle (docs/model.md §2.11), by the plan's
    /// `solver`; the tyres read the surface itself, ahead of the implement, at `tyres`.
    #[inline(always)]
    fn carried<T: Real>(
        &self,
        tyres: &Layout,
        solver: &CarriedSolver,
        g: GroupInputs<'_, '_>,
    ) -> Result<Vec<RunOutput>> {
        let (steps, dt, runs) = (self.steps, self.dt, g.runs);
        debug_assert_eq!(g.tyre_tracks.len(), g.tracks.len(), "the tyres' tracks follow {tyres:?}");
        if let CarriedSolver::Dopri5 { control } = solver {
            return self.carried_dopri5_runs(&g, control.as_ref());
        }
        let heights = LaneHeights::<T>::new(g.readers, steps + 1);
        let tyre_heights = LaneHeights::<T>::new(g.tyre_readers, steps + 1);
        let factors = self.factor_heights::<T>(g.factor_tracks)?;
        let log_factors = self.factor_heights::<T>(g.log_factor_tracks)?;
        let mut out = Outputs::<T>::new(self.sampling(), g.keep, g.cancel);
        match solver {
            CarriedSolver::Exact { run, soil } => {
                let soil = soil.as_ref().zip(factors.as_ref());
                let it = carrier::Lanes::<T>::new(run, &heights, &tyre_heights, dt).with_soil(soil);
                integrate(it, steps, dt, runs, &mut out)?
            }
            CarriedSolver::Rk4 { step_check, control } => {
                let it = carrier::MovingLanes::<T>::start(
                    &self.implement,
                    &heights,
                    &tyre_heights,
                    g.readers,
                    g.tyre_readers,
                    dt,
                    self.depth_star,
                )?
                .with_soil(factors.as_ref());
                let result = match control {
                    Some(c) => {
                        let soil = c.soil.as_ref().zip(log_factors.as_ref());
                        let linear =
                            carrier::Lanes::<T>::new(&c.run, &heights, &tyre_heights, dt).with_soil(soil);
                        integrate(Controlled::new(it, linear), steps, dt, runs, &mut out)
                    }
                    None => integrate(it, steps, dt, runs, &mut out),
                };
                self.check_rk4_step(step_check, runs, out.max_penetration())?;
                result?
            }
            CarriedSolver::Dopri5 { .. } => {} // integrated above, one run at a time
        }
        Ok(out.finish(runs))
    }

    /// The outputs with each trace's soil (the heights under O, O₁, W at its samples'
    /// step times, as the integrators read them) and its run's profile, for drawing
    /// the run ([`crate::mechanism::Implement::pose`]).
    fn with_soil(&self, mut outputs: Vec<RunOutput>, tracks: &[Track<'_>]) -> Vec<RunOutput> {
        let origin = self.layout_origin();
        let nonlinear = self.settings.model == Model::Nonlinear;
        for (o, track) in outputs.iter_mut().zip(tracks) {
            if let Some(trace) = o.trace.as_mut() {
                // t = n·dt exactly, so the step index comes back exactly; a nonlinear run
                // reads the cubic through four samples at each point (docs/model.md §4.2)
                let at = |t: f64| {
                    let n = (t / self.dt).round() as usize;
                    if nonlinear { track.surface_at_step(n) } else { track.heights_at_step(n) }
                };
                trace.soil = trace.t.iter().map(|&t| at(t)).collect();
                trace.surface = track.heights[2].to_vec();
                trace.surface_dx = self.dx;
                trace.surface_origin = origin;
            }
        }
        outputs
    }

    /// X of the rearmost soil-reading point relative to A, where each run's profile
    /// starts (docs/model.md §4.2), m.
    fn layout_origin(&self) -> f64 {
        self.implement.track_offsets().iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Dormand–Prince over each run of `tracks` in turn. Kept out of the lane kernels:
    /// it is scalar, so a copy per instruction set would only add code to them.
    #[inline(never)]
    fn dopri5_runs(
        &self,
        g: &GroupInputs<'_, '_>,
        control: Option<&ControlRun<LinearRun, SoilRun>>,
    ) -> Result<Vec<RunOutput>> {
        let (steps, dt) = (self.steps, self.dt);
        let mut all = Vec::with_capacity(g.tracks.len());
        for (l, track) in g.tracks.iter().enumerate() {
            let (run, keep) = (&g.runs[l..=l], &g.keep[l..=l]);
            let mut out = Outputs::<f64>::new(self.sampling(), keep, g.cancel.clone());
            let it =
                NonlinearRun::new(&self.implement, track, dt, self.settings.rtol, self.depth_star, run[0])?
                    .with_soil(g.factor_tracks.get(l));
            match control {
                Some(c) => {
                    // the heights at the step times, as the lane kernels read them: the
                    // linear model's samples are the bits of a linear run's
                    let heights = LaneHeights::<f64>::new(&g.readers[l..=l], steps + 1);
                    let log_factors =
                        self.factor_heights::<f64>(g.log_factor_tracks.get(l..=l).unwrap_or(&[]))?;
                    let soil = c.soil.as_ref().zip(log_factors.as_ref());
                    let linear = LinearLanes::new(&c.run, &heights, dt).with_soil(soil);
                    integrate(Controlled::new(it, linear), steps, dt, run, &mut out)?
                }
                None => integrate(it, steps, dt, run, &mut out)?,
            }
            all.extend(out.finish(run));
        }
        Ok(all)
    }

    /// Dormand–Prince on the carrying vehicle over each run in turn, its tyres reading
    /// their own tracks (kept out of the lane kernels, as [`Simulation::dopri5_runs`]).
    #[inline(never)]
    fn carried_dopri5_runs(
        &self,
        g: &GroupInputs<'_, '_>,
        control: Option<&ControlRun<carrier::Run, carrier::SoilRun>>,
    ) -> Result<Vec<RunOutput>> {
        let (steps, dt, rtol) = (self.steps, self.dt, self.settings.rtol);
        let mut all = Vec::with_capacity(g.tracks.len());
        for (l, (track, tyres)) in g.tracks.iter().zip(g.tyre_tracks).enumerate() {
            let (run, keep) = (&g.runs[l..=l], &g.keep[l..=l]);
            let mut out = Outputs::<f64>::new(self.sampling(), keep, g.cancel.clone());
            let it =
                carrier::MovingRun::new(&self.implement, track, tyres, dt, rtol, self.depth_star, run[0])?
                    .with_soil(g.factor_tracks.get(l));
            match control {
                Some(c) => {
                    // the carrier's linear run beside it, on the heights as the lanes read them
                    let heights = LaneHeights::<f64>::new(&g.readers[l..=l], steps + 1);
                    let tyre_heights = LaneHeights::<f64>::new(&g.tyre_readers[l..=l], steps + 1);
                    let log_factors =
                        self.factor_heights::<f64>(g.log_factor_tracks.get(l..=l).unwrap_or(&[]))?;
                    let soil = c.soil.as_ref().zip(log_factors.as_ref());
                    let linear = carrier::Lanes::new(&c.run, &heights, &tyre_heights, dt).with_soil(soil);
                    integrate(Controlled::new(it, linear), steps, dt, run, &mut out)?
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
/// for the plans of one base (`BASE`: [`FIXED`] or [`CARRIED`]).
struct Group<'a, const BASE: u8> {
    sim: &'a Simulation,
    scratch: &'a mut Scratch,
    seed: u64,
    runs: &'a [u64],
    keep: &'a [Keep],
}

/// Lane-group kernels for A fixed, for A carried, or for either.
const FIXED: u8 = 1;
const CARRIED: u8 = 2;

impl<const BASE: u8> Kernel for Group<'_, BASE> {
    type Output = Result<Vec<RunOutput>>;
    #[inline(always)]
    fn run<T: Real>(self) -> Self::Output {
        self.sim.group_of::<T, BASE>(self.scratch, self.seed, self.runs, self.keep)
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

    /// Over soil that varies along the row (docs/model.md §3.8), level `simd` gives the
    /// baseline level's bits, in both models and both integrators of the lanes, with A
    /// fixed and on the carrying vehicle (§2.11).
    fn gives_the_baseline_bits_over_varying_soil(simd: Simd, lanes: usize) {
        use crate::mechanism::CarrierParams;
        use crate::profile::SoilVariability;
        let bare = Implement::preset("row-unit").unwrap();
        let on = bare.clone().with_carrier(CarrierParams::preset("row-crop-tractor").unwrap()).unwrap();
        for (imp, rollers) in [(&bare, false), (&bare, true), (&on, false), (&on, true)] {
            let soil = SoilVariability::new(0.3, 2.0, rollers).unwrap();
            let field = class_c().with_soil(Some(soil));
            for model in [Model::Nonlinear, Model::Linear] {
                let mut set = Settings::new(3.0, 3.0);
                set.model = model;
                // the vehicle's modes ask for a 6.5 s warm-up by default
                set.warmup = imp.carrier().map(|_| 1.0);
                let sim = Simulation::new(imp, &field, &set).unwrap();
                let runs: Vec<u64> = (20..28).collect();
                let keep = [Keep { decimate: 7, spectrum: true }; 8];
                let mut sc = sim.scratch();
                let reference = [
                    sim.group(Simd::Baseline, &mut sc, 5, &runs[..4], &keep).unwrap(),
                    sim.group(Simd::Baseline, &mut sc, 5, &runs[4..], &keep).unwrap(),
                ]
                .concat();
                let got = sim.group(simd, &mut sc, 5, &runs[..lanes], &keep).unwrap();
                for (a, b) in got.iter().zip(&reference) {
                    assert_eq!(
                        a.stats,
                        b.stats,
                        "{model:?} rollers {rollers} carrier {} {simd:?}",
                        imp.carrier().is_some()
                    );
                    assert_eq!(a.trace, b.trace);
                }
            }
        }
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx2), ignore = "this CPU has no AVX2")]
    fn avx2_gives_the_baseline_bits_over_varying_soil() {
        let token = Avx2Token::detect().expect("the build script found AVX2 and FMA on this CPU");
        gives_the_baseline_bits_over_varying_soil(Simd::Avx2(token), 4);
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

    /// E[o_n²] by brute force: each output sample of the engine's own linear stepping
    /// is linear in the heights, o_n = Σ_i W(n, i) y_i, with W read off runs over unit
    /// impulses y = e_i; then E[o_n²] = Σ_ii' W(n,i) R(i − i') W(n,i').
    #[test]
    fn per_step_variances_equal_the_quadratic_form_of_the_engine_weights() {
        let tractor = crate::mechanism::CarrierParams::preset("row-crop-tractor").unwrap();
        for (preset, speed, dt, on_carrier) in [
            ("row-unit", 3.33, 2e-3, false),
            ("cultivator", 2.0, 4e-3, false),
            ("row-unit", 3.33, 2e-3, true),
            ("cultivator", 2.0, 4e-3, true),
        ] {
            let mut imp = Implement::preset(preset).unwrap();
            if on_carrier {
                imp = imp.with_carrier(tractor).unwrap();
            }
            let field = class_c();
            let mut set = Settings::new(speed, 1.2);
            set.dt = Some(dt);
            set.model = Model::Linear;
            set.warmup = Some(0.1);
            let sim = Simulation::new(&imp, &field, &set).unwrap();
            let (n, dx) = sim.profile_sampling();
            // the fixed hitch's linear run, which the surface's view builds on
            let lm = sim.implement.linearize().unwrap();
            let (a, e, f) = exact::first_order(&lm.m, &lm.c, &lm.k, &lm.b, &lm.bd).unwrap();
            let flat = sim.implement.equilibrium().unwrap();
            let lin = LinearRun::new(&lm, &a, &e, &f, dt, flat.q).unwrap();
            let carried = match &sim.plan {
                Plan::Carried { tyres, solver: CarriedSolver::Exact { run, .. } } => Some((run, tyres)),
                Plan::Fixed(Solver::Exact { .. }) => None,
                _ => panic!("not a linear plan"),
            };
            let steps = sim.steps;
            // weights: W[i] = the trace (Δh, F₀, F₁ per sample) of the unit impulse at i
            let mut weights: Vec<[Vec<f64>; 3]> = Vec::with_capacity(n);
            let keep = [Keep { decimate: 1, spectrum: false }; 4];
            for base in (0..n).step_by(4) {
                let units: Vec<Vec<f64>> = (base..(base + 4).min(n))
                    .map(|i| {
                        let mut y = vec![0.0; n];
                        y[i] = 1.0;
                        y
                    })
                    .collect();
                let tracks: Vec<Track<'_>> =
                    units.iter().map(|p| Track::new([p, p, p], &sim.layout, speed, sim.dt, dx)).collect();
                let readers = sim.readers(&tracks).unwrap();
                let heights = LaneHeights::<Pack<4>>::new(&readers, steps + 1);
                let runs: Vec<u64> = (0..units.len() as u64).collect();
                let mut out = Outputs::<Pack<4>>::new(sim.sampling(), &keep[..units.len()], None);
                match carried {
                    Some((run, tyre_layout)) => {
                        let tyre_tracks: Vec<Track<'_>> = units
                            .iter()
                            .map(|p| Track::new([p, p, p], tyre_layout, speed, sim.dt, dx))
                            .collect();
                        let tyre_readers = sim.readers(&tyre_tracks).unwrap();
                        let tyres = LaneHeights::<Pack<4>>::new(&tyre_readers, steps + 1);
                        let it = carrier::Lanes::new(run, &heights, &tyres, sim.dt);
                        integrate(it, steps, sim.dt, &runs, &mut out).unwrap();
                    }
                    None => {
                        integrate(LinearLanes::new(&lin, &heights, sim.dt), steps, sim.dt, &runs, &mut out)
                            .unwrap()
                    }
                }
                let load = carried.map_or(lin.load, |(r, _)| r.load());
                for r in out.finish(&runs) {
                    let tr = r.trace.unwrap();
                    assert_eq!(tr.depth_deviation.len(), steps + 1);
                    weights.push([
                        tr.depth_deviation.clone(),
                        tr.roller_force.iter().map(|f| f[0] - load[0]).collect(),
                        tr.roller_force.iter().map(|f| f[1] - load[1]).collect(),
                    ]);
                }
            }
            let r = field.sampled_autocovariance(dx, n).unwrap();
            let surface = field.sampled_spectrum(dx).unwrap();
            let view = expectation::surface_view(&lin, carried, &sim.layout, sim.dt, dx);
            assert_eq!(view.m, if on_carrier { 5 } else { 3 });
            let per_step =
                expectation::per_step_variances(&view, &|l| surface.autocovariance(l), sim.dt, steps)
                    .unwrap();
            for nn in [0, 1, 2, 3, 10, 50, 151, steps / 2, steps - 1, steps] {
                for o in 0..3 {
                    let w: Vec<f64> = (0..n).map(|i| weights[i][o][nn]).collect();
                    let support: Vec<usize> = (0..n).filter(|&i| w[i] != 0.0).collect();
                    let mut brute = 0.0;
                    for &i in &support {
                        for &j in &support {
                            brute += w[i] * w[j] * r[i.abs_diff(j)];
                        }
                    }
                    let fast = per_step[o].get(nn).copied().unwrap_or(*per_step[o].last().unwrap());
                    assert!(
                        (fast - brute).abs() <= 1e-9 * brute.abs().max(1e-30),
                        "{preset} carrier {on_carrier} output {o} step {nn}: {fast} vs brute force {brute}"
                    );
                }
            }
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
                    let Plan::Fixed(Solver::Exact { run: lin, .. }) = &sim.plan else {
                        panic!("not a linear plan")
                    };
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
                    // the nonlinear stages read two steps ahead (the cubic through the
                    // heights at t_{n−1} … t_{n+2}), and each height up to two samples
                    // past its position (the cubic through samples i − 1 … i + 2, i the
                    // one at or before it): with one sample per step, up to four steps
                    // before it
                    assert!(
                        (time - t_front).abs() <= 4.0 * sim.dt + 1e-12,
                        "{model:?} {method:?}: t = {time} vs {t_front}"
                    );
                }
                other => panic!("{model:?} {method:?}: {other}"),
            }
        }
    }
}
