//! Reading the soil profile at the points O, O₁, W (docs/model.md §2.5).
//!
//! Point P reads the profile at X_P(t) = V₀t + X_P,ref. The sampled profile starts at
//! the rearmost point at t = 0, so in profile coordinates P is at
//! s_P(t) = V₀t + (X_P,ref − X_rear) and the front points see the same heights earlier
//! than the rear ones (delay τ_P = (X_front − X_P,ref)/V₀). Between samples the
//! profile is linear.
//!
//! The heights are read at the step times t_n. Within step n the nonlinear integrators
//! (RK4, on a fixed hitch and on the carrier, and Dormand–Prince) see the cubic through
//! the heights at t_{n−1}, t_n, t_{n+1}, t_{n+2} ([`cubic_mid`], [`cubic_rates`],
//! [`cubic_at`]): each stage reads the height and the rate of the surface at its own
//! time to O(dt⁴) (the height at t_n exactly, the rates at the step times to O(dt³)),
//! instead of the first-order hold's O(dt²) mid heights and O(dt) rates
//! (docs/model.md §4.2). The exact linear discretisation (and a nonlinear run's linear
//! control) keeps the first-order hold: its map and its exact expectations are exact
//! for that input.

use crate::lanes::{MAX_LANES, Real};

/// Which soil point: index into the `[O, O₁, W]` arrays.
pub const POINTS: usize = 3;

/// A run's three profile tracks (the rollers may read an envelope, docs/model.md §3) and
/// where each point sits on them.
#[derive(Debug, Clone, Copy)]
pub struct Track<'a> {
    /// Heights under O, O₁, W at s = i·dx.
    pub heights: [&'a [f64]; POINTS],
    /// Offset of each point from the start of its track, in samples.
    pub offset: [f64; POINTS],
    /// Samples travelled per time step, V₀·dt/dx.
    pub per_step: f64,
    /// V₀/dx: converts a height difference between samples into a rate.
    pub rate_scale: f64,
}

/// Heights and rates of the soil under the three points.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Soil {
    /// ξ at O, O₁, W, m.
    pub height: [f64; POINTS],
    /// ξ̇ at O, O₁, W, m/s.
    pub rate: [f64; POINTS],
}

/// Geometry of the reading: offsets of the points from the rearmost, the track span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// X_P,ref − X_rear for O, O₁, W, m.
    pub offset: [f64; POINTS],
    /// X_front − X_rear, m.
    pub span: f64,
}

impl Layout {
    /// From the points' reference X (`Implement::track_offsets`).
    pub fn new(track_offsets: [f64; POINTS]) -> Self {
        let rear = track_offsets.iter().copied().fold(f64::INFINITY, f64::min);
        let front = track_offsets.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Layout { offset: track_offsets.map(|x| x - rear), span: front - rear }
    }

    /// Delays τ_P = (X_front − X_P,ref)/V₀ of O, O₁, W, s.
    pub fn delays(&self, speed: f64) -> [f64; POINTS] {
        self.offset.map(|o| (self.span - o) / speed)
    }

    /// Profile samples a run of `steps` steps needs: up to the front point's position
    /// one step beyond the end (the last sample's forward rate), plus the sample after.
    pub fn samples_needed(&self, steps: usize, speed: f64, dt: f64, dx: f64) -> usize {
        let end = (steps + 1) as f64 * speed * dt + self.span;
        (end / dx).ceil() as usize + 2
    }
}

impl<'a> Track<'a> {
    /// Reader of `heights` for a run at `speed` with steps `dt`, samples `dx` apart.
    pub fn new(heights: [&'a [f64]; POINTS], layout: &Layout, speed: f64, dt: f64, dx: f64) -> Self {
        Track {
            heights,
            offset: layout.offset.map(|o| o / dx),
            per_step: speed * dt / dx,
            rate_scale: speed / dx,
        }
    }

    /// Position of point `p` at step `n` plus `frac` of a step, in samples.
    #[inline(always)]
    fn position(&self, p: usize, n: usize, frac: f64) -> f64 {
        (n as f64 + frac) * self.per_step + self.offset[p]
    }

    /// The linear piece of track `p` at `pos`: index and fraction within it.
    #[inline(always)]
    fn piece(&self, p: usize, pos: f64) -> (usize, f64) {
        let last = self.heights[p].len().saturating_sub(2);
        // `as` saturates (negative and NaN to 0) and truncates, i.e. floors for pos ≥ 0,
        // without the libm call `floor` costs on baseline x86-64
        let i = (pos as usize).min(last);
        (i, pos - i as f64)
    }

    /// Heights under O, O₁, W at t_n (linear between profile samples).
    #[inline(always)]
    pub fn heights_at_step(&self, n: usize) -> [f64; POINTS] {
        std::array::from_fn(|p| {
            let (i, f) = self.piece(p, self.position(p, n, 0.0));
            let h = self.heights[p];
            match (h.get(i), h.get(i + 1)) {
                (Some(&a), Some(&b)) => a + f * (b - a),
                _ => 0.0,
            }
        })
    }

    /// Heights under O, O₁, W at t_n from the cubic through the four samples around
    /// each point ([`offset_weights`]; before the first sample the quadratic through
    /// the next three is extrapolated, after the last the last repeats), the nonlinear
    /// integrators' reading of the surface.
    #[inline(always)]
    pub fn surface_at_step(&self, n: usize) -> [f64; POINTS] {
        std::array::from_fn(|p| {
            let (i, f) = self.piece(p, self.position(p, n, 0.0));
            let h = self.heights[p];
            let last = h.len().saturating_sub(1);
            let at = |k: usize| h.get(k.min(last)).copied().unwrap_or(0.0);
            let w = offset_weights(f);
            let (b, c, d) = (at(i), at(i + 1), at(i + 2));
            // before the first sample, the quadratic through the next three extrapolated
            let a = if i == 0 { extrapolated_before(b, c, d) } else { at(i - 1) };
            (w[0] * a + w[1] * b) + (w[2] * c + w[3] * d)
        })
    }

    /// Soil at t_n + frac·dt of the first-order-hold input of step n (the linear
    /// models' input).
    pub fn held(&self, n: usize, frac: f64) -> Soil {
        let (u0, u1) = (self.heights_at_step(n), self.heights_at_step(n + 1));
        Soil {
            height: std::array::from_fn(|p| u0[p] + frac * (u1[p] - u0[p])),
            rate: std::array::from_fn(|p| (u1[p] - u0[p]) * self.rate_scale / self.per_step),
        }
    }

    /// Soil at t_n + frac·dt, 0 ≤ frac ≤ 1, of the nonlinear integrators' input of step n:
    /// the cubic through the heights at steps n − 1 … n + 2 ([`cubic_at`]; at n = 0 the
    /// height before the start is extrapolated, [`extrapolated_before`]).
    pub fn at(&self, n: usize, frac: f64) -> Soil {
        let (u0, u1, u2) =
            (self.surface_at_step(n), self.surface_at_step(n + 1), self.surface_at_step(n + 2));
        let um = match n.checked_sub(1) {
            Some(m) => self.surface_at_step(m),
            None => std::array::from_fn(|p| extrapolated_before(u0[p], u1[p], u2[p])),
        };
        let dt = self.per_step / self.rate_scale;
        let mut soil = Soil::default();
        for p in 0..POINTS {
            let (h, r) = cubic_at(frac, [um[p], u0[p], u1[p], u2[p]]);
            soil.height[p] = h;
            soil.rate[p] = r / dt;
        }
        soil
    }
}

/// The weights of the samples i − 1, i, i + 1, i + 2 in the height a fraction `f` of a
/// sample past sample i: the cubic through the four (Lagrange), O(dx⁴) on a smooth
/// surface, where the linear interpolation between two samples is O(dx²). At f = 0
/// they are exactly (0, 1, 0, 0): the sample itself.
pub fn offset_weights(f: f64) -> [f64; 4] {
    let (fm, f1, f2) = (f + 1.0, f - 1.0, f - 2.0);
    [-f * f1 * f2 / 6.0, fm * f1 * f2 / 2.0, -fm * f * f2 / 2.0, fm * f * f1 / 6.0]
}

/// The height before the first step time that the cubic input of step 0 reads: the
/// quadratic through u₀, u₁, u₂ extrapolated one step back, 3u₀ − 3u₁ + u₂ (so step 0
/// sees that quadratic, still O(dt³); the step lies in the warm-up).
#[inline(always)]
pub fn extrapolated_before<T: Real>(u0: T, u1: T, u2: T) -> T {
    T::splat(3.0) * (u0 - u1) + u2
}

/// The height at mid-step t_n + dt/2 of the cubic through the heights `um`, `u0`, `u1`,
/// `u2` at t_{n−1} … t_{n+2}: (9(u₀ + u₁) − (u₋₁ + u₂))/16, O(dt⁴).
#[inline(always)]
pub fn cubic_mid<T: Real>(um: T, u0: T, u1: T, u2: T) -> T {
    T::splat(0.0625) * (T::splat(9.0) * (u0 + u1) - (um + u2))
}

/// The rates at t_n, t_n + dt/2 and t_{n+1} of the cubic through the heights `um`, `u0`,
/// `u1`, `u2` at t_{n−1} … t_{n+2}, with `inv_6dt` = 1/(6 dt):
/// (6u₁ − 3u₀ − 2u₋₁ − u₂)/(6dt) (O(dt³)), (27(u₁ − u₀) + u₋₁ − u₂)/(24dt) (O(dt⁴)) and
/// (3u₁ − 6u₀ + u₋₁ + 2u₂)/(6dt) (O(dt³)).
#[inline(always)]
pub fn cubic_rates<T: Real>(um: T, u0: T, u1: T, u2: T, inv_6dt: T) -> [T; 3] {
    let (two, three, six) = (T::splat(2.0), T::splat(3.0), T::splat(6.0));
    let start = ((six * u1 - three * u0) - (two * um + u2)) * inv_6dt;
    let mid = (T::splat(27.0) * (u1 - u0) + (um - u2)) * (T::splat(0.25) * inv_6dt);
    let end = ((three * u1 - six * u0) + (um + two * u2)) * inv_6dt;
    [start, mid, end]
}

/// The heights of one [`LaneHeights`] at the steps n − 1, n, n + 1 of the current step
/// n: with the heights at n + 2 they are the four the cubic input of step n reads
/// (docs/model.md §4.2). The one reading of that input for the lane integrators (RK4 on
/// a fixed hitch and on the carrier), of the heights, the tyres and the soil factors.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cubic<T>([[T; POINTS]; 3]);

impl<T: Real> Cubic<T> {
    /// Step 0's window on `h`: the heights at step −1 (extrapolated,
    /// [`extrapolated_before`]), 0 and 1.
    #[inline(always)]
    pub(crate) fn opening(h: &LaneHeights<T>) -> Self {
        let (u0, u1, u2) = (h.surface_at(0), h.surface_at(1), h.surface_at(2));
        let um = [
            extrapolated_before(u0[0], u1[0], u2[0]),
            extrapolated_before(u0[1], u1[1], u2[1]),
            extrapolated_before(u0[2], u1[2], u2[2]),
        ];
        Cubic([um, u0, u1])
    }

    /// Every height 1 (the factors of uniform soil: x·1 = x, the unscaled bits).
    #[inline(always)]
    pub(crate) fn ones() -> Self {
        Cubic([[T::one(); POINTS]; 3])
    }

    /// The heights at t_n.
    #[inline(always)]
    pub(crate) fn now(&self) -> [T; POINTS] {
        self.0[1]
    }

    /// The heights at t_n, t_n + dt/2 and t_{n+1}, `next` the heights at step n + 2.
    #[inline(always)]
    pub(crate) fn heights(&self, next: &[T; POINTS]) -> [[T; POINTS]; 3] {
        let [um, u0, u1] = self.0;
        let mid = [
            cubic_mid(um[0], u0[0], u1[0], next[0]),
            cubic_mid(um[1], u0[1], u1[1], next[1]),
            cubic_mid(um[2], u0[2], u1[2], next[2]),
        ];
        [u0, mid, u1]
    }

    /// [`Cubic::heights`] and the rates then ([`cubic_rates`], `inv_6dt` = 1/(6 dt)),
    /// per stage time.
    #[inline(always)]
    pub(crate) fn stages(&self, next: &[T; POINTS], inv_6dt: T) -> ([[T; POINTS]; 3], [[T; POINTS]; 3]) {
        let [um, u0, u1] = self.0;
        let r = [
            cubic_rates(um[0], u0[0], u1[0], next[0], inv_6dt),
            cubic_rates(um[1], u0[1], u1[1], next[1], inv_6dt),
            cubic_rates(um[2], u0[2], u1[2], next[2], inv_6dt),
        ];
        let rates = [[r[0][0], r[1][0], r[2][0]], [r[0][1], r[1][1], r[2][1]], [r[0][2], r[1][2], r[2][2]]];
        (self.heights(next), rates)
    }

    /// The heights and rates (per second, `inv_dt` = 1/dt) at the fraction `s` of the
    /// step (0 ≤ s ≤ 1), `next` the heights at step n + 2: the weights of
    /// [`cubic_weights`], for a landing's sub-steps.
    #[inline(always)]
    pub(crate) fn at(&self, next: &[T; POINTS], s: f64, inv_dt: T) -> ([T; POINTS], [T; POINTS]) {
        let (w, d) = cubic_weights(s);
        let [um, u0, u1] = self.0;
        let u =
            [[um[0], u0[0], u1[0], next[0]], [um[1], u0[1], u1[1], next[1]], [um[2], u0[2], u1[2], next[2]]];
        let heights = [lagrange(w, u[0]), lagrange(w, u[1]), lagrange(w, u[2])];
        let rates = [lagrange(d, u[0]) * inv_dt, lagrange(d, u[1]) * inv_dt, lagrange(d, u[2]) * inv_dt];
        (heights, rates)
    }

    /// [`Cubic::at`] at the three fractions `s` of the step, in the shape of
    /// [`Cubic::stages`] (heights, rates per stage).
    #[inline(always)]
    pub(crate) fn stages_at_fractions(
        &self,
        next: &[T; POINTS],
        s: [f64; 3],
        inv_dt: T,
    ) -> ([[T; POINTS]; 3], [[T; POINTS]; 3]) {
        let (a, b, c) =
            (self.at(next, s[0], inv_dt), self.at(next, s[1], inv_dt), self.at(next, s[2], inv_dt));
        ([a.0, b.0, c.0], [a.1, b.1, c.1])
    }

    /// The window of step n + 1, `next` the heights at step n + 2.
    #[inline(always)]
    pub(crate) fn advance(&mut self, next: [T; POINTS]) {
        self.0 = [self.0[1], self.0[2], next];
    }

    /// The rates at t_n of the cubic through the steps n − 2 … n + 1 (the last sample's,
    /// which has no step after it), `before` the heights at step n − 2.
    #[inline(always)]
    pub(crate) fn end_rates(&self, before: &[T; POINTS], inv_6dt: T) -> [T; POINTS] {
        let [um, u0, u1] = self.0;
        [
            cubic_rates(before[0], um[0], u0[0], u1[0], inv_6dt)[2],
            cubic_rates(before[1], um[1], u0[1], u1[1], inv_6dt)[2],
            cubic_rates(before[2], um[2], u0[2], u1[2], inv_6dt)[2],
        ]
    }

    /// The soil factors of step n (this its window) at the fractions `s` of the step,
    /// read from `source` (None: uniform soil, every factor 1): a landing's sub-step.
    #[inline(always)]
    pub(crate) fn stages_at(
        &self,
        source: Option<&LaneHeights<T>>,
        n: usize,
        s: [f64; 3],
    ) -> [[T; POINTS]; 3] {
        match source {
            Some(f) => {
                let (next, one) = (f.surface_at(n + 2), T::one());
                [self.at(&next, s[0], one).0, self.at(&next, s[1], one).0, self.at(&next, s[2], one).0]
            }
            None => [self.now(); 3],
        }
    }

    /// The soil factors of step n (this its window) at its three stage times, read from
    /// `source` (None: uniform soil, every factor 1), and the factors at step n + 2 to
    /// move the window on by ([`Cubic::advance_to`]) once the step is done: a landing's
    /// sub-steps read the window of step n after its stages.
    #[inline(always)]
    pub(crate) fn factor_stages(
        &self,
        source: Option<&LaneHeights<T>>,
        n: usize,
    ) -> ([[T; POINTS]; 3], Option<[T; POINTS]>) {
        match source {
            Some(f) => {
                let next = f.surface_at(n + 2);
                (self.heights(&next), Some(next))
            }
            None => ([self.now(); 3], None),
        }
    }

    /// The window moved on by the factors `next` of [`Cubic::factor_stages`] (none:
    /// uniform soil, whose window stays all ones).
    #[inline(always)]
    pub(crate) fn advance_to(&mut self, next: Option<[T; POINTS]>) {
        if let Some(next) = next {
            self.advance(next);
        }
    }
}

/// The cubic through the heights `u` = [u₋₁, u₀, u₁, u₂] at s = −1, 0, 1, 2 (in steps):
/// its value and its slope per step at s (Lagrange weights), for Dormand–Prince's
/// stages anywhere in the step. At s = 1/2 and s = 0, 1 these are the numbers of
/// [`cubic_mid`] and [`cubic_rates`] (to rounding: a different order of operations).
pub fn cubic_at(s: f64, u: [f64; 4]) -> (f64, f64) {
    let (w, d) = cubic_weights(s);
    (lagrange(w, u), lagrange(d, u))
}

/// The soil inputs of a step's three stages from their heights and rates under O, O₁, W
/// ([`Cubic::stages`], or [`Cubic::at`] at three fractions).
#[inline(always)]
pub(crate) fn soil_inputs<T: Real>(
    h: [[T; POINTS]; 3],
    r: [[T; POINTS]; 3],
) -> [crate::mechanism::SoilInput<T>; 3] {
    use crate::mechanism::SoilInput;
    [
        SoilInput { height: h[0], rate: r[0] },
        SoilInput { height: h[1], rate: r[1] },
        SoilInput { height: h[2], rate: r[2] },
    ]
}

/// The weighted sum (c₀u₀ + c₁u₁) + (c₂u₂ + c₃u₃) of four lane values.
#[inline(always)]
fn lagrange<T: Real>(c: [f64; 4], u: [T; 4]) -> T {
    (T::splat(c[0]) * u[0] + T::splat(c[1]) * u[1]) + (T::splat(c[2]) * u[2] + T::splat(c[3]) * u[3])
}

/// The Lagrange weights of the cubic through s = −1, 0, 1, 2 at s: of its value, and of
/// its slope per step.
#[inline(always)]
pub fn cubic_weights(s: f64) -> ([f64; 4], [f64; 4]) {
    let (sm, s1, s2) = (s + 1.0, s - 1.0, s - 2.0);
    let w = [-s * s1 * s2 / 6.0, sm * s1 * s2 / 2.0, -sm * s * s2 / 2.0, sm * s * s1 / 6.0];
    let q = 3.0 * s * s;
    let d =
        [-(q - 6.0 * s + 2.0) / 6.0, (q - 4.0 * s - 1.0) / 2.0, -(q - 2.0 * s - 2.0) / 2.0, (q - 1.0) / 6.0];
    (w, d)
}

/// The heights under one point at the step times, for the engine's sampling of one
/// profile sample per step (dx = V₀·dt): the point sits a fixed `frac` past sample
/// `n + i₀` at step n, so u_n = h[i₀+n] + frac·(h[i₀+n+1] − h[i₀+n]) with the same i₀
/// and frac at every step — the linear profile between samples, read without a
/// division or rounding per step.
#[derive(Debug, Clone, Copy)]
pub struct StepReader<'a> {
    /// The track from the sample before the point's step-0 sample, where the track has
    /// one (the cubic of [`Track::surface_at_step`] reads it), else from that sample.
    heights: &'a [f64],
    /// 1 if `heights` starts at the sample before, else 0.
    lead: usize,
    frac: f64,
}

impl<'a> StepReader<'a> {
    /// Reader of point `p` of `track` for steps 0..=`last_step`; None unless the track
    /// advances one sample per step and holds every sample those steps read.
    pub fn new(track: &Track<'a>, p: usize, last_step: usize) -> Option<StepReader<'a>> {
        if track.per_step != 1.0 || track.offset[p].is_nan() || track.offset[p] < 0.0 {
            return None;
        }
        // `as` floors the non-negative offset
        let first = track.offset[p] as usize;
        let lead = usize::from(first > 0);
        let heights = track.heights[p].get(first - lead..)?;
        (heights.len() >= last_step + 2 + lead).then_some(StepReader {
            heights,
            lead,
            frac: track.offset[p] - first as f64,
        })
    }

    /// The height at step `n` (0 beyond the track, which `new` rules out).
    #[inline(always)]
    pub fn at(&self, n: usize) -> f64 {
        let i = n + self.lead;
        match (self.heights.get(i), self.heights.get(i + 1)) {
            (Some(&a), Some(&b)) => a + self.frac * (b - a),
            _ => 0.0,
        }
    }
}

/// Rows interleaved at a time by [`LaneHeights::new`]: 256 rows of 8 lanes, 16 KiB.
const BLOCK_ROWS: usize = 256;

/// The heights under O, O₁, W of up to [`crate::lanes::MAX_LANES`] runs at the step
/// times, read from lane-interleaved copies of the runs' profiles: sample i of lane l
/// at `i·T::WIDTH + l`, so a point's height at a step is two packed loads and
/// u = a + frac·(b − a) on all lanes at once — the arithmetic of [`StepReader::at`],
/// lane by lane, bit for bit.
///
/// Points that read the same profile (all three, unless the rollers read their
/// envelopes) share one copy: the profile is interleaved once per lane group, about
/// one store per run and sample. Only the runs given are copied (a lone run costs one
/// copy of its profile, not one per lane); the lanes beyond them repeat the last run.
#[derive(Debug)]
pub struct LaneHeights<T> {
    /// Runs interleaved (≤ `T::WIDTH`).
    stride: usize,
    /// Interleaved profiles.
    sources: Vec<Vec<f64>>,
    /// Per point: its source and the row of its step 0.
    rows: [(usize, usize); POINTS],
    /// Per point: each lane's fraction past the sample (lanes beyond the runs repeat
    /// the last).
    frac: [T; POINTS],
    /// Per point: each lane's [`offset_weights`] of its fraction.
    weights: [[T; 4]; POINTS],
    /// Per point: the last row its source holds.
    last_row: [usize; POINTS],
}

impl<T: Real> LaneHeights<T> {
    /// For steps 0..=`last_step`; lanes beyond `readers.len()` repeat the last run. The
    /// readers must hold steps 0..=`last_step` (as [`StepReader::new`] checks).
    pub fn new(readers: &[[StepReader<'_>; POINTS]], last_step: usize) -> Self {
        let stride = readers.len().clamp(1, T::WIDTH);
        let lane = |l: usize| &readers[l.min(readers.len().saturating_sub(1))];
        let end = |r: &StepReader<'_>| r.heights.as_ptr_range().end;
        // point p reads the source of point q when, in every lane, both are suffixes of
        // one array (the same end) at the same distance
        let shares = |p: usize, q: usize| {
            let d = |l: usize| lane(l)[q].heights.len() as isize - lane(l)[p].heights.len() as isize;
            (0..stride).all(|l| end(&lane(l)[p]) == end(&lane(l)[q]) && d(l) == d(0))
        };
        let len = |p: usize| lane(0)[p].heights.len();
        // the rows a point's reader holds before its step 0 (the sample before, if any)
        let lead = |p: usize| lane(0)[p].lead;
        // groups of points on one source, each named by its first member
        let mut group = [0usize; POINTS];
        for p in 0..POINTS {
            group[p] = (0..p).find(|&q| group[q] == q && shares(p, q)).unwrap_or(p);
        }
        let mut sources = Vec::new();
        let mut rows = [(0, 0); POINTS];
        for g in (0..POINTS).filter(|&g| group[g] == g) {
            let members = || (0..POINTS).filter(move |&m| group[m] == g);
            // the longest suffix holds every member's step 0; each member's rows up to
            // step `last_step` + 2 where the profile has them: the sample after the last
            // step's pair, which the cubic of `surface_at` reads at `last_step` (a point
            // whose offset is a whole number of samples gives it weight 0, and only then
            // may the profile end before it)
            let leader = members().max_by_key(|&m| len(m)).unwrap_or(g);
            let needed = members().map(|m| len(leader) - len(m) + lead(m) + last_step + 3).max().unwrap_or(0);
            let rows_held = needed.min(len(leader));
            let src: [&[f64]; MAX_LANES] =
                std::array::from_fn(|l| lane(l)[leader].heights.get(..rows_held).unwrap_or(&[]));
            // interleaved in blocks of rows that stay in the L1 cache, one lane's
            // contiguous run of samples at a time (a plain strided copy)
            let mut buf = vec![0.0; rows_held * stride];
            for (b, rows) in buf.chunks_mut(BLOCK_ROWS * stride).enumerate() {
                for (l, s) in src[..stride].iter().enumerate() {
                    let part = s.get(b * BLOCK_ROWS..).unwrap_or(&[]);
                    for (row, &v) in rows.chunks_exact_mut(stride).zip(part) {
                        row[l] = v;
                    }
                }
            }
            for m in members() {
                rows[m] = (sources.len(), len(leader) - len(m) + lead(m));
            }
            sources.push(buf);
        }
        let frac = std::array::from_fn(|p| T::pack(std::array::from_fn(|l| lane(l)[p].frac)));
        let weights = std::array::from_fn(|p| {
            let w: [[f64; 4]; MAX_LANES] = std::array::from_fn(|l| offset_weights(lane(l)[p].frac));
            std::array::from_fn(|k| T::pack(std::array::from_fn(|l| w[l][k])))
        });
        let last_row = std::array::from_fn(|p| {
            let (s, _) = rows[p];
            sources.get(s).map_or(0, |v: &Vec<f64>| (v.len() / stride).saturating_sub(1))
        });
        LaneHeights { stride, sources, rows, frac, weights, last_row }
    }

    /// The three heights at step `n` from the cubic through the four samples around
    /// each point ([`offset_weights`]): the nonlinear integrators' reading of the
    /// surface at the points' own positions, O(dx⁴) where [`LaneHeights::at`]'s linear
    /// interpolation between two samples is O(dx²). Each point's rows start at the sample
    /// before its step-0 sample where its track has one ([`StepReader`]); only before a
    /// track's first sample (step 0 of a point that reads it), the quadratic through the
    /// next three is extrapolated ([`extrapolated_before`]), as [`Track::surface_at_step`]
    /// does before a profile's first sample.
    #[inline(always)]
    pub fn surface_at(&self, n: usize) -> [T; POINTS] {
        [self.surface_point(0, n), self.surface_point(1, n), self.surface_point(2, n)]
    }

    #[inline(always)]
    fn surface_point(&self, p: usize, n: usize) -> T {
        let (s, r) = self.rows[p];
        let (i, last) = (r + n, self.last_row[p]);
        let w = &self.weights[p];
        let (a, b) = (self.row(s, i.saturating_sub(1).min(last)), self.row(s, i.min(last)));
        let (c, d) = (self.row(s, (i + 1).min(last)), self.row(s, (i + 2).min(last)));
        // before the first row held, the quadratic through the next three extrapolated
        // (blended in without a branch: a + 0·(…) is a, bit for bit)
        let before = T::splat(f64::from(u8::from(i == 0)));
        let a = a + before * (extrapolated_before(b, c, d) - a);
        (w[0] * a + w[1] * b) + (w[2] * c + w[3] * d)
    }

    /// The three heights at step `n` as packs of the lanes' width (0 beyond the steps
    /// the readers hold).
    #[inline(always)]
    pub fn at(&self, n: usize) -> [T; POINTS] {
        // spelled out, not a closure: a closure LLVM leaves out of line would lose the
        // caller's instruction set
        [self.point(0, n), self.point(1, n), self.point(2, n)]
    }

    #[inline(always)]
    fn point(&self, p: usize, n: usize) -> T {
        let (s, r) = self.rows[p];
        let (a, b) = (self.row(s, r + n), self.row(s, r + n + 1));
        a + self.frac[p] * (b - a)
    }

    /// Row `i` of source `s` as a pack (zeros beyond the rows held).
    #[inline(always)]
    fn row(&self, s: usize, i: usize) -> T {
        let w = self.stride;
        let held = self.sources.get(s).and_then(|v| v.get(i * w..)).unwrap_or(&[]);
        if w == T::WIDTH {
            return T::load(held);
        }
        // fewer runs than lanes: the missing lanes repeat the last run
        let mut a = [0.0; MAX_LANES];
        for (l, v) in a.iter_mut().enumerate() {
            *v = held.get(l.min(w - 1)).copied().unwrap_or(0.0);
        }
        T::pack(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rear_points_see_the_front_profile_later() {
        // a ramp ξ = 0.5 s: every point reads 0.5·(its position), rate 0.5 V0
        let prof: Vec<f64> = (0..100).map(|i| 0.5 * i as f64 * 0.01).collect();
        let layout = Layout::new([0.3, -0.4, 0.1]); // O front, O1 rear, W between
        assert_eq!(layout.offset, [0.7, 0.0, 0.5]);
        assert!((layout.span - 0.7).abs() < 1e-15);
        let speed = 2.0;
        let d = layout.delays(speed);
        assert!(d[0].abs() < 1e-15 && (d[1] - 0.35).abs() < 1e-15 && (d[2] - 0.1).abs() < 1e-15);
        let tr = Track::new([&prof, &prof, &prof], &layout, speed, 0.005, 0.01);
        let s = tr.at(3, 0.5); // t = 0.0175 s, V0 t = 0.035 m
        for p in 0..3 {
            let x = 0.035 + layout.offset[p];
            assert!((s.height[p] - 0.5 * x).abs() < 1e-14);
            assert!((s.rate[p] - 0.5 * speed).abs() < 1e-12);
        }
        // O1 reads at t + τ what O read at t
        let front_now = tr.heights_at_step(0)[0];
        let rear_later = tr.heights_at_step(70)[1]; // 70 steps = 0.35 s = τ
        assert!((front_now - rear_later).abs() < 1e-14);
    }

    #[test]
    fn the_step_reader_reads_what_the_track_reads() {
        let prof: Vec<f64> = (0..300).map(|i| (0.37 * i as f64).sin()).collect();
        let layout = Layout::new([0.4123, -0.3, 0.0771]);
        let (speed, dt) = (3.0, 1e-3);
        let tr = Track::new([&prof, &prof, &prof], &layout, speed, dt, speed * dt);
        // the track rounds the position n + offset before taking its fraction, the
        // reader does not: the fractions differ by up to half an ulp of the largest
        // position, the heights by that times the largest step between samples (plus
        // the round-off of the interpolation itself)
        let largest_position = 40.0 + layout.span / (speed * dt);
        let ulp = f64::EPSILON * 2f64.powi(largest_position.log2().floor() as i32);
        let slope = prof.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
        let bound = 0.5 * ulp * slope + 4.0 * f64::EPSILON;
        for p in 0..POINTS {
            let r = StepReader::new(&tr, p, 40).unwrap();
            for n in 0..=40 {
                let (a, b) = (r.at(n), tr.heights_at_step(n)[p]);
                assert!((a - b).abs() <= bound, "point {p} step {n}: {a} vs {b} (bound {bound:e})");
            }
        }
        // too few samples, or not one sample per step: no reader
        assert!(StepReader::new(&tr, 0, 290).is_none());
        let coarse = Track::new([&prof, &prof, &prof], &layout, speed, dt, 2.0 * speed * dt);
        assert!(StepReader::new(&coarse, 0, 10).is_none());
    }

    fn lane_heights_agree<T: Real>() {
        let layout = Layout::new([0.4123, -0.3, 0.0771]);
        let (speed, dt) = (3.0, 1e-3);
        let last = 250;
        let profile =
            |k: usize, f: f64| -> Vec<f64> { (0..600).map(|i| (f * i as f64 + k as f64).sin()).collect() };
        let profiles: Vec<Vec<f64>> = (0..T::WIDTH).map(|k| profile(k, 0.37)).collect();
        let rollers: Vec<[Vec<f64>; 2]> =
            (0..T::WIDTH).map(|k| [profile(k, 0.11), profile(k, 0.23)]).collect();
        for envelope in [false, true] {
            let tracks: Vec<Track<'_>> = (0..T::WIDTH)
                .map(|k| {
                    let p = profiles[k].as_slice();
                    let h = if envelope {
                        [rollers[k][0].as_slice(), rollers[k][1].as_slice(), p]
                    } else {
                        [p; 3]
                    };
                    Track::new(h, &layout, speed, dt, speed * dt)
                })
                .collect();
            // fewer runs than lanes (the rest repeat the last run) and a full pack
            for lanes in 1..=T::WIDTH {
                let readers: Vec<[StepReader<'_>; POINTS]> = tracks[..lanes]
                    .iter()
                    .map(|tr| std::array::from_fn(|p| StepReader::new(tr, p, last).unwrap()))
                    .collect();
                let heights = LaneHeights::<T>::new(&readers, last);
                assert_eq!(heights.sources.len(), if envelope { 3 } else { 1 });
                for n in 0..=last {
                    let u = heights.at(n);
                    for (p, up) in u.iter().enumerate() {
                        let got = up.unpack();
                        for l in 0..T::WIDTH {
                            // lanes beyond the runs repeat the last run
                            let want = readers[l.min(lanes - 1)][p].at(n);
                            assert_eq!(got[l].to_bits(), want.to_bits(), "step {n} point {p} lane {l}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn the_surface_at_a_point_s_own_position_is_the_cubic_through_four_samples() {
        // a cubic profile: read at fractional offsets, the four-sample cubic is exact
        // (to rounding) where the two-sample line is not; the lanes read what the track
        // reads
        let c = |x: f64| 0.02 + 0.3 * x - 0.8 * x * x + 0.5 * x * x * x;
        let (speed, dt) = (3.0, 1e-3);
        let dx = speed * dt;
        let prof: Vec<f64> = (0..600).map(|i| c(i as f64 * dx)).collect();
        let layout = Layout::new([0.4123, -0.3, 0.0771]);
        let tr = Track::new([&prof, &prof, &prof], &layout, speed, dt, dx);
        let readers = [std::array::from_fn(|p| StepReader::new(&tr, p, 200).unwrap())];
        let lanes = LaneHeights::<crate::lanes::Pack<4>>::new(&readers, 200);
        let mut linear_error = 0.0f64;
        for n in 1..=200 {
            let (cubic, line, lane) = (tr.surface_at_step(n), tr.heights_at_step(n), lanes.surface_at(n));
            for p in 0..POINTS {
                let want = c(n as f64 * dx + layout.offset[p]);
                assert!((cubic[p] - want).abs() < 1e-13, "step {n} point {p}: {} vs {want}", cubic[p]);
                assert!((lane[p].unpack()[0] - want).abs() < 1e-13, "lanes, step {n} point {p}");
                linear_error = linear_error.max((line[p] - want).abs());
            }
        }
        assert!(linear_error > 1e-7, "{linear_error}");
        // a point on a sample reads the sample itself
        assert_eq!(offset_weights(0.0), [0.0, 1.0, 0.0, 0.0]);
    }

    #[test]
    fn lane_heights_read_what_each_run_s_readers_read() {
        lane_heights_agree::<crate::lanes::Pack<4>>();
        lane_heights_agree::<crate::lanes::Pack<8>>();
    }

    #[test]
    fn first_order_hold_between_step_times() {
        // a tent profile: the point half a sample ahead sees the peak cut to a linear
        // piece between its step-time values
        let prof = vec![0.0, 1.0, 0.0, 0.0, 0.0];
        let layout = Layout::new([0.005, 0.0, 0.0]);
        let tr = Track::new([&prof, &prof, &prof], &layout, 1.0, 0.01, 0.01);
        assert_eq!(tr.heights_at_step(0), [0.5, 0.0, 0.0]);
        assert_eq!(tr.heights_at_step(1), [0.5, 1.0, 1.0]);
        let s = tr.held(0, 0.5);
        assert_eq!(s.height, [0.5, 0.5, 0.5]);
        assert_eq!(s.rate, [0.0, 100.0, 100.0]);
    }

    #[test]
    fn the_stage_inputs_are_the_cubic_through_four_step_heights() {
        // a cubic is reproduced exactly (to rounding) at every stage, by both spellings
        let c = |s: f64| 0.3 - 1.7 * s + 0.9 * s * s - 0.45 * s * s * s;
        let dc = |s: f64| -1.7 + 1.8 * s - 1.35 * s * s;
        let u = [c(-1.0), c(0.0), c(1.0), c(2.0)];
        let dt = 0.004;
        let mid = cubic_mid(u[0], u[1], u[2], u[3]);
        let rates = cubic_rates(u[0], u[1], u[2], u[3], 1.0 / (6.0 * dt));
        assert!((mid - c(0.5)).abs() < 1e-15, "{mid}");
        for (r, s) in rates.iter().zip([0.0, 0.5, 1.0]) {
            assert!((r * dt - dc(s)).abs() < 1e-14, "rate at {s}: {} vs {}", r * dt, dc(s));
        }
        for s in [0.0, 0.2, 0.3, 0.5, 0.8, 8.0 / 9.0, 1.0] {
            let (h, r) = cubic_at(s, u);
            assert!((h - c(s)).abs() < 1e-14 && (r - dc(s)).abs() < 1e-14, "s = {s}");
        }
        // the quadratic extrapolated before the start: exact for a quadratic
        let q = |s: f64| 0.7 + 0.2 * s - 1.1 * s * s;
        assert!((extrapolated_before(q(0.0), q(1.0), q(2.0)) - q(-1.0)).abs() < 1e-15);
        // on a smooth input, the mid height's error falls by 16 per halving (fourth
        // order), the step-time rates' by 8 (third order), the mid rate's by 16
        let f = |x: f64| (3.0 * x).sin() + 0.4 * (7.0 * x).cos();
        let df = |x: f64| 3.0 * (3.0 * x).cos() - 2.8 * (7.0 * x).sin();
        let errors = |h: f64| {
            let x0 = 0.37;
            let u = [-1.0, 0.0, 1.0, 2.0].map(|k| f(x0 + k * h));
            let r = cubic_rates(u[0], u[1], u[2], u[3], 1.0 / (6.0 * h));
            [
                (cubic_mid(u[0], u[1], u[2], u[3]) - f(x0 + 0.5 * h)).abs(),
                (r[0] - df(x0)).abs(),
                (r[1] - df(x0 + 0.5 * h)).abs(),
                (r[2] - df(x0 + h)).abs(),
            ]
        };
        let (e1, e2) = (errors(0.02), errors(0.01));
        for (k, want) in [4.0, 3.0, 4.0, 3.0].iter().enumerate() {
            let order = (e1[k] / e2[k]).log2();
            assert!((order - want).abs() < 0.15, "stage value {k}: order {order}, errors {e1:?} {e2:?}");
        }
    }
}
