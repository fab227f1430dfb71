//! Streaming per-run statistics of docs/model.md §2.7, the pooled depth-deviation histogram
//! and the Welch spectrum of a run's depth deviation.
//!
//! A run's statistics are accumulated sample by sample, in time order, by one
//! [`RunStats`]: the same code serves a single simulation and every run of a batch, so
//! a run's figures are bit-identical however the batch is split.

use realfft::RealFftPlanner;

use crate::lanes::{MAX_LANES, Real, each};
use crate::{Result, error};

/// Most depth-deviation thresholds a simulation counts crossings of.
pub const MAX_THRESHOLDS: usize = 16;

/// The depth deviations a (m) whose crossings every run counts: per threshold, the
/// counted samples with |Δh| > a (the comparison of the exceedance fraction, so a
/// threshold equal to the tolerance counts what the exceedance does). None by default,
/// which changes nothing else a run computes. Kept in a fixed array so that the
/// statistics stay plain values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    levels: [f64; MAX_THRESHOLDS],
    len: usize,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds { levels: [0.0; MAX_THRESHOLDS], len: 0 }
    }
}

impl Thresholds {
    /// The thresholds `levels`, m: each positive and finite, at most [`MAX_THRESHOLDS`].
    pub fn new(levels: &[f64]) -> Result<Thresholds> {
        if levels.len() > MAX_THRESHOLDS {
            return Err(error::Error::invalid(
                "thresholds",
                format!("{} thresholds", levels.len()),
                format!("give at most {MAX_THRESHOLDS} thresholds"),
            ));
        }
        let mut out = Thresholds { len: levels.len(), ..Thresholds::default() };
        for (slot, &a) in out.levels.iter_mut().zip(levels) {
            error::positive("thresholds", a)?;
            *slot = a;
        }
        Ok(out)
    }

    /// The thresholds, m, in the order given.
    pub fn levels(&self) -> &[f64] {
        &self.levels[..self.len]
    }

    /// How many.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// One output sample of a run: what the statistics and a trace are made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Depth deviation Δh = h_W − h_W*, m.
    pub depth_deviation: f64,
    /// Roller forces, front then rear, N (negative only in the linear model: lift-off).
    pub roller_force: [f64; 2],
}

impl Sample {
    /// A roller is in contact while it carries a positive force.
    #[inline(always)]
    pub fn in_contact(&self) -> [bool; 2] {
        [self.roller_force[0] > 0.0, self.roller_force[1] > 0.0]
    }
}

/// Per-run statistics after the warm-up (docs/model.md §2.7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunStats {
    /// Samples counted.
    pub count: u64,
    sum: f64,
    sum_sq: f64,
    /// Largest |Δh|, m.
    pub max_abs_depth_deviation: f64,
    exceed: u64,
    lifted: [u64; 2],
    /// The time outside the tolerance and each roller's time lifted, in steps, with the
    /// crossings located within the steps ([`LaneStats::push`]).
    exceed_time: f64,
    lifted_time: [f64; 2],
    /// Whether the fractions are the located times (nonlinear runs) rather than the
    /// sample counts (linear runs, whose exact expectations are of the counts).
    located: bool,
    previous_located: Option<(f64, [f64; 2])>,
    before_located: Option<(f64, [f64; 2])>,
    /// Δh, Δh², F₀², F₁² of the first and of the last counted sample: the trapezoid
    /// rule's end corrections of the located runs' time means.
    ends: [[f64; 4]; 2],
    /// Number of lift-offs (contact → no contact between consecutive samples), per roller.
    pub liftoff_count: [u64; 2],
    /// Smallest roller force, N.
    pub min_roller_force: [f64; 2],
    force_sq: [f64; 2],
    previous_contact: Option<[bool; 2]>,
    tolerance: f64,
    /// The control statistics of a nonlinear run (its linear model over the same
    /// heights), if it kept them.
    pub control: Option<ControlStats>,
    thresholds: Thresholds,
    crossings: [u64; MAX_THRESHOLDS],
}

/// The control statistics of a nonlinear run: the exact linear model stepped in the
/// same lanes over the same heights at the same step times, from the same start, its
/// samples counted after the same warm-up. Each is, bit for bit, the figure a linear
/// run of the same (seed, run) at the same dt gives: the mean square of Δh (that run's
/// `rms_depth_deviation` squared before the square root is taken), the fraction with
/// |Δh| > tolerance (its `exceedance_fraction`) and each roller's fraction with a
/// linear force F* + ΔF not positive (its `liftoff_fraction`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStats {
    /// Samples counted.
    pub count: u64,
    sum_sq: f64,
    exceed: u64,
    lifted: [u64; 2],
}

impl ControlStats {
    /// Mean square of the linear Δh, m².
    pub fn mean_square(&self) -> f64 {
        self.sum_sq / self.count as f64
    }
    /// Fraction of samples with |Δh_lin| > tolerance.
    pub fn exceedance_fraction(&self) -> f64 {
        self.exceed as f64 / self.count as f64
    }
    /// Fraction of samples each roller's linear force is not positive.
    pub fn liftoff_fraction(&self) -> [f64; 2] {
        [self.lifted[0] as f64 / self.count as f64, self.lifted[1] as f64 / self.count as f64]
    }
}

impl RunStats {
    /// Empty statistics; `tolerance` is the depth-deviation band for the exceedance.
    pub fn new(tolerance: f64) -> Self {
        RunStats {
            count: 0,
            sum: 0.0,
            sum_sq: 0.0,
            max_abs_depth_deviation: 0.0,
            exceed: 0,
            lifted: [0; 2],
            exceed_time: 0.0,
            lifted_time: [0.0; 2],
            located: false,
            previous_located: None,
            before_located: None,
            ends: [[0.0; 4]; 2],
            liftoff_count: [0; 2],
            min_roller_force: [f64::INFINITY; 2],
            force_sq: [0.0; 2],
            previous_contact: None,
            tolerance,
            control: None,
            thresholds: Thresholds::default(),
            crossings: [0; MAX_THRESHOLDS],
        }
    }

    /// These (empty) statistics also counting the crossings of `thresholds`.
    pub fn with_thresholds(self, thresholds: Thresholds) -> RunStats {
        RunStats { thresholds, ..self }
    }

    /// Per threshold (in the order of [`Thresholds::levels`]), the counted samples with
    /// |Δh| > a; a run's max |Δh| exceeds a exactly when its count is positive.
    pub fn threshold_crossings(&self) -> &[u64] {
        &self.crossings[..self.thresholds.len()]
    }

    /// Adds one sample (in time order).
    #[inline(always)]
    pub fn push(&mut self, s: &Sample) {
        let dh = s.depth_deviation;
        self.count += 1;
        self.sum += dh;
        self.sum_sq += dh * dh;
        self.max_abs_depth_deviation = self.max_abs_depth_deviation.max(dh.abs());
        self.exceed += u64::from(dh.abs() > self.tolerance);
        for (c, &a) in self.crossings.iter_mut().zip(self.thresholds.levels()) {
            *c += u64::from(dh.abs() > a);
        }
        // the located times (if `located`), with the forces as the contact measures (the
        // operations of LaneStats::push)
        if self.located {
            let excess = dh.abs() - self.tolerance;
            let (outside, force) = (f64::from(u8::from(dh.abs() > self.tolerance)), s.roller_force);
            let v = [dh, dh * dh, force[0] * force[0], force[1] * force[1]];
            match self.previous_located {
                Some((e, c)) => {
                    let (pe, pc) = self
                        .before_located
                        .unwrap_or((2.0 * e - excess, [2.0 * c[0] - force[0], 2.0 * c[1] - force[1]]));
                    self.exceed_time += share_above(pe, e, excess, f64::from(u8::from(e > 0.0)), outside);
                    for i in 0..2 {
                        let (was, now) =
                            (f64::from(u8::from(c[i] <= 0.0)), f64::from(u8::from(force[i] <= 0.0)));
                        self.lifted_time[i] += share_above(-pc[i], -c[i], -force[i], was, now);
                    }
                }
                None => self.ends[0] = v,
            }
            self.ends[1] = v;
            self.before_located = self.previous_located;
            self.previous_located = Some((excess, force));
        }
        let contact = s.in_contact();
        for i in 0..2 {
            let f = s.roller_force[i];
            self.lifted[i] += u64::from(!contact[i]);
            self.min_roller_force[i] = self.min_roller_force[i].min(f);
            self.force_sq[i] += f * f;
            if let Some(prev) = self.previous_contact {
                self.liftoff_count[i] += u64::from(prev[i] && !contact[i]);
            }
        }
        self.previous_contact = Some(contact);
    }

    /// These statistics with the control statistics `control`.
    pub fn with_control(self, control: Option<ControlStats>) -> RunStats {
        RunStats { control, ..self }
    }

    /// The time mean of the samples whose sum is `sum` and whose first and last are
    /// `ends[·][k]`: of a nonlinear run, by the trapezoid rule over the N_c − 1 steps
    /// between the first and the last counted sample (O(dt²), docs/model.md §4.4); of a
    /// linear run, the mean over the samples (whose two ends weigh a whole step each,
    /// an O(dt/T) difference per run, and whose exact expectations §4.9 gives).
    fn time_mean(&self, sum: f64, k: usize) -> f64 {
        match self.located {
            true => (sum - 0.5 * (self.ends[0][k] + self.ends[1][k])) / self.intervals(),
            false => sum / self.count as f64,
        }
    }
    /// Mean Δh, m (a time mean: the trapezoid rule for a nonlinear run, docs/model.md §4.4).
    pub fn mean_depth_deviation(&self) -> f64 {
        self.time_mean(self.sum, 0)
    }
    /// Mean square of Δh (about zero, the set depth), m².
    pub fn mean_square_depth_deviation(&self) -> f64 {
        self.time_mean(self.sum_sq, 1)
    }
    /// RMS of Δh (about zero, the set depth), m.
    pub fn rms_depth_deviation(&self) -> f64 {
        self.mean_square_depth_deviation().sqrt()
    }
    /// Fraction of the time with |Δh| > tolerance: of a nonlinear run, the time between
    /// the first and the last counted sample with each crossing located within its
    /// step (docs/model.md §4.4); of a linear run, the fraction of samples.
    pub fn exceedance_fraction(&self) -> f64 {
        match self.located {
            true => self.exceed_time / self.intervals(),
            false => self.exceed as f64 / self.count as f64,
        }
    }
    /// Fraction of the time each roller carries no positive force, counted as
    /// [`RunStats::exceedance_fraction`] is.
    pub fn liftoff_fraction(&self) -> [f64; 2] {
        match self.located {
            true => [self.lifted_time[0] / self.intervals(), self.lifted_time[1] / self.intervals()],
            false => [self.lifted[0] as f64 / self.count as f64, self.lifted[1] as f64 / self.count as f64],
        }
    }
    /// Steps between the first and the last counted sample.
    fn intervals(&self) -> f64 {
        self.count.saturating_sub(1) as f64
    }
    /// RMS roller force (about zero), N.
    pub fn rms_roller_force(&self) -> [f64; 2] {
        [self.time_mean(self.force_sq[0], 2).sqrt(), self.time_mean(self.force_sq[1], 3).sqrt()]
    }
}

/// [`RunStats`] of `T::WIDTH` runs accumulated side by side in SIMD lanes: the same
/// operations in the same order per lane, so each lane's figures are bit-identical to
/// those [`RunStats::push`] gives for its samples (counts are kept as exact f64).
#[derive(Debug, Clone, Copy)]
pub struct LaneStats<T> {
    count: u64,
    sum: T,
    sum_sq: T,
    max_abs: T,
    exceed: T,
    lifted: [T; 2],
    liftoffs: [T; 2],
    min_force: [T; 2],
    force_sq: [T; 2],
    previous_contact: Option<[T; 2]>,
    /// The previous sample's |Δh| − tolerance and contact measures.
    previous_located: Option<(T, [T; 2])>,
    /// The same of the sample before the previous one (for the located crossings).
    before_located: Option<(T, [T; 2])>,
    /// Δh, Δh², F₀², F₁² of the first and the last sample ([`RunStats::time_mean`]).
    ends: [[T; 4]; 2],
    exceed_time: T,
    lifted_time: [T; 2],
    located: bool,
    tolerance: T,
    tol: f64,
    thresholds: Thresholds,
    crossings: [T; MAX_THRESHOLDS],
}

/// The share of the step from a sample where a quantity is `a` to the next, where it
/// is `b`, that the quantity spends above 0, given `ia`, `ib` = 1 where a, b count as
/// above (else 0) and `p` its value a step before `a`: where a and b have opposite
/// signs, the crossing located within the step on the quadratic through p, a, b — the
/// chord's root s₀ = a/(a − b) refined by one Newton step on that quadratic, kept in
/// [0, 1] (O(dt³) per crossing where the quantity is smooth; the chord alone is O(dt²))
/// — else the mean of the two (1 or 0 on a step without a crossing). The crossing's
/// arithmetic runs only when a lane crosses; each lane's result is its own.
#[inline(always)]
fn share_above<T: Real>(p: T, a: T, b: T, ia: T, ib: T) -> T {
    let (zero, one, half) = (T::zero(), T::one(), T::splat(0.5));
    let mean = half * (ia + ib);
    let ab = a * b;
    if (zero - ab).all_at_most(0.0) {
        return mean; // no lane crosses (a·b ≥ 0 in every lane)
    }
    // q(s) = a + (b − a) s + κ s (s − 1) through (−1, p), (0, a), (1, b)
    let slope = b - a;
    let kappa = half * ((p - a) + slope);
    // the chord's denominator is never zero where it is selected (opposite signs)
    let s0 = a / (zero - slope).abs().max(T::splat(f64::MIN_POSITIVE)).copysign(zero - slope);
    let q0 = kappa * s0 * (s0 - one);
    let dq = slope + kappa * (s0 + s0 - one);
    let s = (s0 - q0 / dq).max(zero).min(one);
    // above before the crossing (a > 0): the share up to it, else after it
    let share = a.select_gt(zero, s, one - s);
    zero.select_gt(ab, share, mean)
}

impl<T: Real> LaneStats<T> {
    /// Empty statistics for the band `tolerance`.
    pub fn new(tolerance: f64) -> Self {
        let z = T::zero();
        LaneStats {
            count: 0,
            sum: z,
            sum_sq: z,
            max_abs: z,
            exceed: z,
            lifted: [z; 2],
            liftoffs: [z; 2],
            min_force: [T::splat(f64::INFINITY); 2],
            force_sq: [z; 2],
            previous_contact: None,
            previous_located: None,
            before_located: None,
            ends: [[z; 4]; 2],
            exceed_time: z,
            lifted_time: [z; 2],
            located: false,
            tolerance: T::splat(tolerance),
            tol: tolerance,
            thresholds: Thresholds::default(),
            crossings: [z; MAX_THRESHOLDS],
        }
    }

    /// These (empty) statistics reporting the located fractions (`located`, nonlinear
    /// runs) or the sample counts ([`RunStats::exceedance_fraction`]).
    pub fn with_located(self, located: bool) -> Self {
        LaneStats { located, ..self }
    }

    /// These (empty) statistics also counting the crossings of `thresholds`.
    pub fn with_thresholds(self, thresholds: Thresholds) -> Self {
        LaneStats { thresholds, ..self }
    }

    /// Adds one sample per lane: Δh, the roller forces and each roller's contact
    /// measure `contact`, positive exactly where the force is and continuous through
    /// lift-off and landing (the nonlinear model's min(k δ, k δ^p + c δ̇); the signed
    /// linear force), whose crossings of zero are located within the steps.
    #[inline(always)]
    pub fn push(&mut self, dh: T, force: [T; 2], contact: [T; 2]) {
        let (one, zero) = (T::splat(1.0), T::zero());
        self.count += 1;
        self.sum += dh;
        self.sum_sq += dh * dh;
        let a = dh.abs();
        self.max_abs = self.max_abs.max(a);
        let outside = a.select_gt(self.tolerance, one, zero);
        self.exceed += outside;
        for (c, &level) in self.crossings.iter_mut().zip(self.thresholds.levels()) {
            *c += a.select_gt(T::splat(level), one, zero);
        }
        // the located fractions and the trapezoid's ends: a nonlinear run's only (a
        // linear run reports the sample counts, and skips their three divisions a step)
        if self.located {
            let excess = a - self.tolerance;
            let lifted: [T; 2] = each(
                #[inline(always)]
                |i| one - contact[i].select_gt(zero, one, zero),
            );
            let v = [dh, dh * dh, force[0] * force[0], force[1] * force[1]];
            match self.previous_located {
                Some((e, c)) => {
                    // before the second sample, the point a step before the first is
                    // taken on the chord (κ = 0: the chord's root)
                    let two = T::splat(2.0);
                    let (pe, pc) = self.before_located.unwrap_or_else(
                        #[inline(always)]
                        || (two * e - excess, [two * c[0] - contact[0], two * c[1] - contact[1]]),
                    );
                    let was_outside = e.select_gt(zero, one, zero);
                    self.exceed_time += share_above(pe, e, excess, was_outside, outside);
                    for i in 0..2 {
                        let was_lifted = one - c[i].select_gt(zero, one, zero);
                        self.lifted_time[i] += share_above(-pc[i], -c[i], -contact[i], was_lifted, lifted[i]);
                    }
                }
                None => self.ends[0] = v,
            }
            self.ends[1] = v;
            self.before_located = self.previous_located;
            self.previous_located = Some((excess, contact));
        }
        let contact: [T; 2] = each(
            #[inline(always)]
            |i| force[i].select_gt(zero, one, zero),
        );
        for i in 0..2 {
            let f = force[i];
            self.lifted[i] += one - contact[i];
            self.min_force[i] = self.min_force[i].min(f);
            self.force_sq[i] += f * f;
            if let Some(prev) = self.previous_contact {
                self.liftoffs[i] += prev[i] * (one - contact[i]);
            }
        }
        self.previous_contact = Some(contact);
    }

    /// The statistics of lane `lane`.
    pub fn lane(&self, lane: usize) -> RunStats {
        let l = lane.min(MAX_LANES - 1);
        let pick = |v: T| v.unpack()[l];
        let pick2 = |v: [T; 2]| [pick(v[0]), pick(v[1])];
        let contact = self.previous_contact.map(|c| [pick(c[0]) > 0.5, pick(c[1]) > 0.5]);
        let counts = |v: [T; 2]| [pick(v[0]) as u64, pick(v[1]) as u64];
        RunStats {
            count: self.count,
            sum: pick(self.sum),
            sum_sq: pick(self.sum_sq),
            max_abs_depth_deviation: pick(self.max_abs),
            exceed: pick(self.exceed) as u64,
            lifted: counts(self.lifted),
            exceed_time: pick(self.exceed_time),
            lifted_time: pick2(self.lifted_time),
            located: self.located,
            previous_located: self.previous_located.map(|(e, c)| (pick(e), pick2(c))),
            before_located: self.before_located.map(|(e, c)| (pick(e), pick2(c))),
            ends: self.ends.map(|e| e.map(pick)),
            liftoff_count: counts(self.liftoffs),
            min_roller_force: pick2(self.min_force),
            force_sq: pick2(self.force_sq),
            previous_contact: contact,
            tolerance: self.tol,
            control: None,
            thresholds: self.thresholds,
            crossings: std::array::from_fn(|k| pick(self.crossings[k]) as u64),
        }
    }
}

/// The sums behind [`ControlStats`] for `T::WIDTH` runs in SIMD lanes: the operations
/// [`LaneStats::push`] does for Δh², the exceedance and the lift-off, in the same
/// order, so each lane's figures equal those of a linear run's [`LaneStats`] bit for
/// bit (and nothing else, to keep the control cheap beside a nonlinear step).
#[derive(Debug, Clone, Copy)]
pub struct LaneControls<T> {
    count: u64,
    sum_sq: T,
    exceed: T,
    lifted: [T; 2],
    tolerance: T,
}

impl<T: Real> LaneControls<T> {
    /// Empty sums for the band `tolerance`.
    pub fn new(tolerance: f64) -> Self {
        let z = T::zero();
        LaneControls { count: 0, sum_sq: z, exceed: z, lifted: [z; 2], tolerance: T::splat(tolerance) }
    }

    /// Adds one linear sample per lane.
    #[inline(always)]
    pub fn push(&mut self, dh: T, force: [T; 2]) {
        let (one, zero) = (T::splat(1.0), T::zero());
        self.count += 1;
        self.sum_sq += dh * dh;
        self.exceed += dh.abs().select_gt(self.tolerance, one, zero);
        for (lifted, f) in self.lifted.iter_mut().zip(force) {
            *lifted += one - f.select_gt(zero, one, zero);
        }
    }

    /// The control statistics of lane `lane`.
    pub fn lane(&self, lane: usize) -> ControlStats {
        let l = lane.min(MAX_LANES - 1);
        let pick = |v: T| v.unpack()[l];
        ControlStats {
            count: self.count,
            sum_sq: pick(self.sum_sq),
            exceed: pick(self.exceed) as u64,
            lifted: [pick(self.lifted[0]) as u64, pick(self.lifted[1]) as u64],
        }
    }
}

/// Histogram of Δh with edges fixed by the tolerance alone, so histograms of any
/// shards merge exactly by integer addition: [`Histogram::BINS`] bins of width
/// tolerance/[`Histogram::PER_TOLERANCE`] over ±10·tolerance; samples beyond the range go
/// into the outer bins. A hundred bins per tolerance resolve a distribution whose RMS is a
/// tenth of the tolerance (the row unit's at the default 20 mm) with about ten bins per σ.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// Counts per bin.
    pub counts: Vec<u64>,
    lo: f64,
    inv_width: f64,
}

impl Histogram {
    /// Bins per tolerance.
    pub const PER_TOLERANCE: usize = 100;

    /// Number of bins: ±10 tolerances.
    pub const BINS: usize = 20 * Self::PER_TOLERANCE;

    /// An empty histogram for `tolerance` (> 0).
    pub fn new(tolerance: f64) -> Self {
        let width = tolerance / Self::PER_TOLERANCE as f64;
        Histogram { counts: vec![0; Self::BINS], lo: -10.0 * tolerance, inv_width: 1.0 / width }
    }

    /// The bin edges (BINS + 1 values); ±tolerance and 0 are edges exactly.
    pub fn edges(tolerance: f64) -> Vec<f64> {
        let per = Self::PER_TOLERANCE as f64;
        (0..=Self::BINS).map(|i| tolerance * (i as f64 / per - 10.0)).collect()
    }

    /// Counts one value.
    #[inline(always)]
    pub fn push(&mut self, value: f64) {
        if let Some(c) = self.counts.get_mut(bins(value, self.lo, self.inv_width)[0]) {
            *c += 1;
        }
    }

    /// Adds another histogram's counts.
    pub fn merge(&mut self, other: &Histogram) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
    }
}

/// The bin of each lane's value in a histogram starting at `lo` with bins of width
/// 1/`inv_width`: the position clamped to [0, BINS − 1] (NaN to 0, the tails into the
/// outer bins), then truncated. [`Histogram::push`] and [`LaneHistograms::push`] both
/// use it.
#[inline(always)]
fn bins<T: Real>(values: T, lo: f64, inv_width: f64) -> [usize; MAX_LANES] {
    let b = (values - T::splat(lo)) * T::splat(inv_width);
    // max takes 0 for NaN; truncation then floors
    b.max(T::zero()).min(T::splat((Histogram::BINS - 1) as f64)).indices()
}

/// The [`Histogram`]s of `lanes` runs in one table, filled a pack of values at a time
/// with the bins of [`Histogram::push`], so each lane's counts equal those its own
/// histogram would hold. Counts are kept bin by bin, lane by lane, for every lane of
/// the widest pack.
#[derive(Debug, Clone)]
pub struct LaneHistograms {
    counts: Vec<u64>,
    lanes: usize,
    lo: f64,
    inv_width: f64,
    tolerance: f64,
}

impl LaneHistograms {
    /// Empty histograms for `lanes` runs (at most the pack width) and band `tolerance`.
    pub fn new(tolerance: f64, lanes: usize) -> Self {
        let one = Histogram::new(tolerance);
        LaneHistograms {
            counts: vec![0; MAX_LANES * Histogram::BINS],
            lanes,
            lo: one.lo,
            inv_width: one.inv_width,
            tolerance,
        }
    }

    /// Counts one value per lane (lanes beyond `lanes` are ignored).
    #[inline(always)]
    pub fn push<T: Real>(&mut self, values: T) {
        let at = bins(values, self.lo, self.inv_width);
        for (l, &bin) in at.iter().enumerate().take(self.lanes.min(T::WIDTH)) {
            if let Some(c) = self.counts.get_mut(bin * MAX_LANES + l) {
                *c += 1;
            }
        }
    }

    /// The histogram of lane `lane`.
    pub fn lane(&self, lane: usize) -> Histogram {
        let mut h = Histogram::new(self.tolerance);
        let l = lane.min(self.lanes.saturating_sub(1));
        for (c, bin) in h.counts.iter_mut().zip(self.counts.chunks_exact(MAX_LANES)) {
            *c = bin[l];
        }
        h
    }
}

/// Segment length of the Welch spectrum of `samples` values: the largest power of two
/// not above samples/4 (so about seven half-overlapping segments are averaged), at
/// least 16, at most 2^14.
pub fn welch_segment(samples: usize) -> usize {
    let mut n = 16usize;
    while n * 2 <= samples / 4 && n < 1 << 14 {
        n *= 2;
    }
    n
}

/// One-sided PSD of `x` sampled every `dt` (m²/Hz for Δh in m), Welch's method with a
/// Hann window, half-overlapping segments of `nperseg`, each segment's mean removed;
/// the same conventions as `scipy.signal.welch` defaults. Returns (frequencies, psd).
pub fn welch(x: &[f64], dt: f64, nperseg: usize) -> (Vec<f64>, Vec<f64>) {
    let nfreq = nperseg / 2 + 1;
    let freq: Vec<f64> = (0..nfreq).map(|k| k as f64 / (nperseg as f64 * dt)).collect();
    let mut psd = vec![0.0; nfreq];
    if x.len() < nperseg || nperseg < 2 {
        return (freq, psd);
    }
    // periodic Hann window, as scipy's get_window("hann", n) for spectral analysis
    let window: Vec<f64> = (0..nperseg)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / nperseg as f64).cos())
        .collect();
    let wss: f64 = window.iter().map(|w| w * w).sum();
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(nperseg);
    let mut input = fft.make_input_vec();
    let mut spectrum = fft.make_output_vec();
    let step = nperseg / 2;
    let segments = (x.len() - nperseg) / step + 1;
    for s in 0..segments {
        let seg = &x[s * step..s * step + nperseg];
        let mean = seg.iter().sum::<f64>() / nperseg as f64;
        for ((inp, v), w) in input.iter_mut().zip(seg).zip(&window) {
            *inp = (v - mean) * w;
        }
        if fft.process(&mut input, &mut spectrum).is_err() {
            return (freq, vec![f64::NAN; nfreq]);
        }
        for (p, c) in psd.iter_mut().zip(&spectrum) {
            *p += c.norm_sqr();
        }
    }
    let scale = dt / (wss * segments as f64);
    for (k, p) in psd.iter_mut().enumerate() {
        // one-sided: double all but DC and (even length) Nyquist
        let double = k != 0 && !(nperseg.is_multiple_of(2) && k == nfreq - 1);
        *p *= scale * if double { 2.0 } else { 1.0 };
    }
    (freq, psd)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The largest error, in time, of the crossing located in one step of `dt` by
    /// `located` (p, a, b) → share above, over crossings of g(t) = sin t + 0.3 (one up,
    /// one down) at ten positions within the step, against the exact root.
    fn worst_crossing(dt: f64, located: &dyn Fn(f64, f64, f64) -> f64) -> f64 {
        let g = |t: f64| t.sin() + 0.3;
        let alpha = 0.3f64.asin();
        let pi = std::f64::consts::PI;
        let mut worst = 0.0f64;
        for (root, up) in [(2.0 * pi - alpha, true), (pi + alpha, false)] {
            for i in 0..10 {
                let theta = 0.05 + 0.1 * i as f64;
                let t0 = root - theta * dt;
                let share = located(g(t0 - dt), g(t0), g(t0 + dt));
                let exact = if up { 1.0 - theta } else { theta };
                worst = worst.max((share - exact).abs() * dt);
            }
        }
        worst
    }

    #[test]
    fn crossings_located_on_the_quadratic_converge_at_third_order() {
        let ind = |v: f64| f64::from(u8::from(v > 0.0));
        let quadratic = |p: f64, a: f64, b: f64| share_above(p, a, b, ind(a), ind(b));
        // the chord alone: the point before taken on it (κ = 0)
        let chord = |_: f64, a: f64, b: f64| share_above(2.0 * a - b, a, b, ind(a), ind(b));
        let order =
            |f: &dyn Fn(f64, f64, f64) -> f64| (worst_crossing(0.1, f) / worst_crossing(0.05, f)).log2();
        // measured (the same arithmetic in Python): 3.01 and 2.01 per halving
        let (q, c) = (order(&quadratic), order(&chord));
        assert!((2.9..3.1).contains(&q), "quadratic order {q}");
        assert!((1.9..2.1).contains(&c), "chord order {c}");
        // and on a step without a crossing, the indicators' mean
        assert_eq!(share_above(1.0, 2.0, 3.0, 1.0, 1.0), 1.0);
        assert_eq!(share_above(-1.0, -2.0, -3.0, 0.0, 0.0), 0.0);
        assert_eq!(share_above(1.0, 0.0, 3.0, 0.0, 1.0), 0.5);
    }

    #[test]
    fn statistics_of_a_known_sequence() {
        let mut st = RunStats::new(0.02);
        let dh = [0.01, -0.03, 0.025, 0.0];
        let f = [[10.0, 5.0], [0.0, 5.0], [3.0, -1.0], [4.0, 2.0]];
        for (d, f) in dh.iter().zip(&f) {
            st.push(&Sample { depth_deviation: *d, roller_force: *f });
        }
        assert_eq!(st.count, 4);
        assert!((st.mean_depth_deviation() - 0.005 / 4.0).abs() < 1e-17);
        let rms = ((0.01f64.powi(2) + 0.03f64.powi(2) + 0.025f64.powi(2)) / 4.0).sqrt();
        assert!((st.rms_depth_deviation() - rms).abs() < 1e-16);
        assert_eq!(st.max_abs_depth_deviation, 0.03);
        assert_eq!(st.exceedance_fraction(), 0.5);
        assert_eq!(st.liftoff_fraction(), [0.25, 0.25]);
        assert_eq!(st.liftoff_count, [1, 1]);
        assert_eq!(st.min_roller_force, [0.0, -1.0]);
    }

    #[test]
    fn histogram_edges_and_tails() {
        let mut h = Histogram::new(0.02);
        for v in [-1.0, -0.2, -0.199_999, 0.0, 0.000_199, 0.019_1, 0.191_05, 5.0] {
            h.push(v);
        }
        let e = Histogram::edges(0.02);
        assert_eq!(e.len(), Histogram::BINS + 1);
        assert!((e[0] + 0.2).abs() < 1e-15 && (e[2000] - 0.2).abs() < 1e-15);
        // 0 and ±tolerance are edges exactly: the time outside the band reads off them
        assert_eq!((e[900], e[1000], e[1100]), (-0.02, 0.0, 0.02));
        assert_eq!(h.counts[0], 3); // -1 (clamped), -0.2, -0.199999
        assert_eq!(h.counts[1000], 2); // 0 and 0.000199 in [0, 0.0002)
        assert_eq!(h.counts[1095], 1); // 0.0191 in [0.019, 0.0192)
        assert_eq!(h.counts[1955], 1); // 0.19105 in [0.191, 0.1912)
        assert_eq!(h.counts[1999], 1); // 5 (clamped)
        assert_eq!(h.counts.iter().sum::<u64>(), 8);
    }

    fn lane_histograms_agree<T: Real>() {
        let tol = 0.02;
        let edges = Histogram::edges(tol);
        // every edge and its neighbours, the tails, NaN and the infinities
        let mut v: Vec<f64> = edges.iter().flat_map(|&e| [e, e.next_down(), e.next_up()]).collect();
        v.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1e300, 1e300, -0.0, 5.0, -5.0]);
        for lanes in 1..=T::WIDTH {
            let mut table = LaneHistograms::new(tol, lanes);
            let mut one: Vec<Histogram> = (0..lanes).map(|_| Histogram::new(tol)).collect();
            for s in 0..v.len() {
                let x: [f64; MAX_LANES] = std::array::from_fn(|l| v[(s + 37 * l) % v.len()]);
                table.push(T::pack(x));
                for (l, h) in one.iter_mut().enumerate() {
                    h.push(x[l]);
                }
            }
            for (l, h) in one.iter().enumerate() {
                assert_eq!(&table.lane(l), h, "lane {l} of {lanes}");
            }
        }
    }

    #[test]
    fn lane_histograms_count_as_one_histogram_per_run() {
        lane_histograms_agree::<f64>();
        lane_histograms_agree::<crate::lanes::Pack<4>>();
        lane_histograms_agree::<crate::lanes::Pack<8>>();
    }

    #[test]
    fn welch_of_a_sine_integrates_to_its_variance() {
        let (dt, f0, a) = (1e-3, 12.5, 0.3);
        let x: Vec<f64> =
            (0..40_000).map(|i| a * (2.0 * std::f64::consts::PI * f0 * i as f64 * dt).sin()).collect();
        let n = welch_segment(x.len());
        assert_eq!(n, 8192);
        let (f, p) = welch(&x, dt, n);
        let df = f[1] - f[0];
        let power: f64 = p.iter().sum::<f64>() * df;
        // Parseval with a Hann window: the total power is the variance a²/2 to within
        // the leakage of the window's side lobes (tiny) and edge segments
        assert!((power / (a * a / 2.0) - 1.0).abs() < 1e-3, "power {power}");
        let peak = p.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1)).map(|(k, _)| f[k]).unwrap();
        assert!((peak - f0).abs() <= df);
    }

    #[test]
    fn lane_statistics_equal_the_scalar_ones_bit_for_bit() {
        use crate::lanes::Pack;
        // located, so that the located times and the trapezoid's ends are compared too
        let mut lanes = LaneStats::<Pack<4>>::new(0.02).with_located(true);
        let mut scalar = [RunStats { located: true, ..RunStats::new(0.02) }; 4];
        for n in 0..1500 {
            let t = n as f64 * 0.013;
            let dh: [f64; 4] = std::array::from_fn(|l| 0.03 * (t * (1.0 + l as f64)).sin());
            let f0: [f64; 4] = std::array::from_fn(|l| (100.0 * (t * 0.7 + l as f64).cos()).max(0.0));
            let f1: [f64; 4] = std::array::from_fn(|l| 50.0 * (t * 1.3 - l as f64).sin());
            lanes.push(Pack(dh), [Pack(f0), Pack(f1)], [Pack(f0), Pack(f1)]);
            for l in 0..4 {
                scalar[l].push(&Sample { depth_deviation: dh[l], roller_force: [f0[l], f1[l]] });
            }
        }
        for (l, s) in scalar.iter().enumerate() {
            assert_eq!(&lanes.lane(l), s);
            assert!(s.liftoff_count[0] > 0 && s.exceed > 0);
        }
    }

    #[test]
    fn located_fractions_converge_at_second_order_and_sample_counts_do_not() {
        // Δh = 0.03 sin(2π t/T) over whole periods with tolerance 0.02: outside the band
        // a time fraction 1 − (2/π) asin(2/3) exactly; a force 50 + 80 sin(ω t + 0.3),
        // lifted (≤ 0) a fraction (1/2 − asin(5/8)/π) of whole periods. The located
        // fractions converge at second order (observed 1.84 and 1.81–2.12 per halving from
        // 1400 steps); the sample counts' errors do not fall steadily.
        use crate::lanes::Pack;
        let (period, span) = (1.0, 7.0);
        let exact_outside = 1.0 - 2.0 / std::f64::consts::PI * (2.0f64 / 3.0).asin();
        let exact_lifted = 0.5 - (5.0f64 / 8.0).asin() / std::f64::consts::PI;
        let errors = |steps: usize| {
            let dt = span / steps as f64;
            let mut located = LaneStats::<Pack<4>>::new(0.02).with_located(true);
            for n in 0..=steps {
                // each lane a different phase of the grid against the signal
                let t: [f64; 4] = std::array::from_fn(|l| n as f64 * dt + 0.013 * l as f64 * period);
                let w = 2.0 * std::f64::consts::PI / period;
                let dh = Pack(t.map(|t| 0.03 * (w * t).sin()));
                let f = Pack(t.map(|t| 50.0 + 80.0 * (w * t + 0.3).sin()));
                located.push(dh, [f, f], [f, f]);
            }
            let s = located.lane(1);
            let counted = RunStats { located: false, ..s };
            (
                [
                    (s.exceedance_fraction() - exact_outside).abs(),
                    (s.liftoff_fraction()[0] - exact_lifted).abs(),
                ],
                [
                    (counted.exceedance_fraction() - exact_outside).abs(),
                    (counted.liftoff_fraction()[0] - exact_lifted).abs(),
                ],
            )
        };
        let runs: Vec<_> = [1400, 2800, 5600].iter().map(|&n| errors(n)).collect();
        for w in runs.windows(2) {
            for k in 0..2 {
                let order = (w[0].0[k] / w[1].0[k]).log2();
                assert!(order >= 1.7, "located {k}: order {order}, {runs:?}");
            }
        }
        // the counts: their error is at least 10 times the located one at the finest step
        let last = runs.last().unwrap();
        assert!(last.1[0] > 10.0 * last.0[0] || last.1[1] > 10.0 * last.0[1], "{runs:?}");
    }

    #[test]
    fn threshold_crossings_count_the_samples_above_each_level() {
        use crate::lanes::Pack;
        let levels = [0.005, 0.02, 0.029, 1.0];
        let t = Thresholds::new(&levels).unwrap();
        let mut lanes = LaneStats::<Pack<4>>::new(0.02).with_thresholds(t);
        let mut scalar = [RunStats::new(0.02).with_thresholds(t); 4];
        let mut expected = [[0u64; 4]; 4];
        for n in 0..1500 {
            let tt = n as f64 * 0.011;
            let dh: [f64; 4] = std::array::from_fn(|l| 0.03 * (tt * (1.0 + l as f64)).sin());
            let f = [Pack([1.0; 4]), Pack([1.0; 4])];
            lanes.push(Pack(dh), f, f);
            for l in 0..4 {
                scalar[l].push(&Sample { depth_deviation: dh[l], roller_force: [1.0, 1.0] });
                for (k, a) in levels.iter().enumerate() {
                    expected[l][k] += u64::from(dh[l].abs() > *a);
                }
            }
        }
        for l in 0..4 {
            assert_eq!(lanes.lane(l).threshold_crossings(), &expected[l][..]);
            assert_eq!(scalar[l].threshold_crossings(), &expected[l][..]);
            assert_eq!(lanes.lane(l), scalar[l]);
            // the band's own threshold counts what the exceedance fraction does
            assert_eq!(expected[l][1] as f64 / 1500.0, scalar[l].exceedance_fraction());
            assert_eq!(expected[l][3], 0);
            assert!(expected[l][0] > expected[l][2] && expected[l][2] > 0);
        }
        // none by default: nothing counted, nothing reported
        assert!(RunStats::new(0.02).threshold_crossings().is_empty());
        assert!(Thresholds::new(&[0.01, f64::NAN]).is_err());
        assert!(Thresholds::new(&[-1.0]).is_err());
        assert!(Thresholds::new(&[0.01; MAX_THRESHOLDS + 1]).is_err());
    }

    #[test]
    fn lane_controls_equal_the_lane_statistics_bit_for_bit() {
        use crate::lanes::Pack;
        let mut stats = LaneStats::<Pack<4>>::new(0.02);
        let mut controls = LaneControls::<Pack<4>>::new(0.02);
        for n in 0..1500 {
            let t = n as f64 * 0.017;
            let dh = Pack(std::array::from_fn(|l| 0.03 * (t * (1.0 + l as f64)).sin()));
            let f0 = Pack(std::array::from_fn(|l| 80.0 * (t * 0.9 + l as f64).cos()));
            let f1 = Pack(std::array::from_fn(|l| if l == 2 { 0.0 } else { 40.0 * (t * 1.3).sin() }));
            stats.push(dh, [f0, f1], [f0, f1]);
            controls.push(dh, [f0, f1]);
        }
        for l in 0..4 {
            let (s, c) = (stats.lane(l), controls.lane(l));
            assert_eq!(c.count, s.count);
            assert_eq!(c.mean_square().to_bits(), s.mean_square_depth_deviation().to_bits());
            assert_eq!(c.exceedance_fraction().to_bits(), s.exceedance_fraction().to_bits());
            assert_eq!(c.liftoff_fraction().map(f64::to_bits), s.liftoff_fraction().map(f64::to_bits));
            assert!(c.exceed > 0 && c.lifted[0] > 0 && c.count > c.exceed);
        }
        // a force of exactly zero counts as lifted, as in the statistics
        assert_eq!(controls.lane(2).liftoff_fraction()[1], 1.0);
    }
}
