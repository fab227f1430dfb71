//! Random and measured field profiles (docs/model.md §3): the soil surface ξ(X) a run rolls
//! over.
//!
//! A [`Field`] is either an ISO-form spectrum over a band ([`Field::iso8608`],
//! [`Field::psd`]) or a surveyed profile ([`Field::measured`]). [`Field::sample`] gives
//! the heights at x = i·dx for one run; a [`Synthesizer`] does the same into a
//! caller's buffer without allocating, for campaigns of many runs.
//! [`envelope`](fn@envelope) turns a profile into what a rigid roller rides on.
//!
//! - [`spectrum`]: the ISO 8608 classes, the power law, its integrals, Φ(Ω) conversion.
//! - [`rng`]: per-(seed, run, block) white noise, the root of reproducibility.
//! - [`synth`]: the synthesis filter on a coarse grid set by the band, its streamed
//!   overlap-save evaluation, the interpolation to any position, and the exact PSD of
//!   what a sampling reads ([`SampledPsd`]).
//! - [`measured`]: surveyed profiles and their resampling.
//! - [`envelope`](mod@envelope): the rigid-roller envelope.

pub mod envelope;
pub mod lateral;
pub mod measured;
pub mod rng;
pub mod soil;
pub mod spectrum;
pub mod synth;

pub use envelope::envelope;
pub use lateral::Coherence;
pub use measured::Measured;
pub use soil::SoilVariability;
pub use spectrum::{IsoClass, IsoSpectrum, N0, OMEGA0};

use crate::error::{Error, Result, finite, positive};
pub use synth::SampledPsd;
use synth::Surface;

/// Default band of [`Field::iso8608`], cycles/m: wavelengths from 20 m down to 0.1 m.
///
/// The upper end (0.1 m waves) is where seeder rollers and working bodies still respond
/// (ISO 8608's 2.83 cycles/m stops at 0.35 m). The lower end is raised from ISO's
/// 0.011 (91 m) to 0.05 (20 m): the model holds the hitch point at a fixed height,
/// while a real tractor follows waves many wheelbases long, so those waves would be
/// wrongly charged to the implement; at working speed they lie far below its modes
/// anyway, and the shortest admissible run drops from 91 m to 20 m. Pass ISO's own
/// (0.011, 2.83) to reproduce tabulated class RMS values.
pub const DEFAULT_BAND: (f64, f64) = (0.05, 10.0);

/// Most samples [`Field::sample`] returns at once (2 GB of heights); stream longer
/// profiles with a [`Synthesizer`].
pub const MAX_SAMPLES: usize = 1 << 28;

/// What a field is made of.
#[derive(Debug, Clone, PartialEq)]
enum Source {
    Spectral { spectrum: IsoSpectrum, class: Option<IsoClass> },
    Measured(Measured),
}

/// A field surface: a spectrum over a band, or a measured profile. Clone + Send + Sync.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    source: Source,
    /// Soil that varies along the row (docs/model.md §3.8); None: uniform soil.
    soil: Option<SoilVariability>,
    /// The one track across the row this field is read along ([`Field::on_track`]);
    /// None: the field's own track.
    track: Option<TrackAt>,
}

/// Where a field is read across the row (docs/model.md §3.9): the track at lateral
/// position `y` of the surface of (field, seed, run) under `coherence`, built from
/// `directions` random delays per run, as [`Field::sample_tracks`] reads it; its soil the
/// soil's track at `y` ([`SoilVariability::on_track`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackAt {
    /// The lateral position, m.
    pub y: f64,
    /// The coherence between tracks.
    pub coherence: Coherence,
    /// Random delays per run.
    pub directions: usize,
}

/// Number of samples x = 0, dx, … covering [0, length] (length itself included when it
/// is a multiple of dx, to a relative 1e-9).
pub fn sample_count(length: f64, dx: f64) -> Result<usize> {
    positive("dx", dx)?;
    finite("length", length)?;
    if length < 0.0 {
        return Err(Error::invalid("length", length, "must be zero or greater, m"));
    }
    let n = (length / dx * (1.0 + 1e-9)).floor() + 1.0;
    if n > MAX_SAMPLES as f64 {
        return Err(Error::invalid(
            "length",
            length,
            format!(
                "asks for {n:.3e} samples at dx = {dx} m, more than {MAX_SAMPLES}; \
                 shorten it, increase dx, or stream it with a Synthesizer"
            ),
        ));
    }
    // the heights and as much again for the synthesis' working buffers
    crate::budget::check("length", length, 16.0 * n, &format!("a profile of {n:.0} samples at dx = {dx} m"))?;
    Ok(n as usize)
}

/// Refuses `runs` profiles of `n` samples at once beyond [`MAX_SAMPLES`] or, with
/// `working` bytes of generators beside them, beyond the memory budget
/// ([`crate::budget`]).
fn check_runs_size(n: usize, runs: usize, working: f64) -> Result<()> {
    if n.checked_mul(runs).is_none_or(|total| total > MAX_SAMPLES) {
        return Err(Error::invalid(
            "runs",
            format!("{runs} runs of {n} samples"),
            format!("at most {MAX_SAMPLES} samples at once: ask for fewer runs per call"),
        ));
    }
    crate::budget::check(
        "runs",
        format!("{runs} runs"),
        8.0 * n as f64 * runs as f64 + working,
        &format!("{runs} profiles of {n} samples and the threads' synthesis streams"),
    )
}

impl Field {
    /// ISO 8608 class `class` at its geometric mean, waviness `w`, over `band`
    /// (cycles/m; [`DEFAULT_BAND`] is the usual choice).
    pub fn iso8608(class: IsoClass, w: f64, band: (f64, f64)) -> Result<Field> {
        Ok(Field {
            source: Source::Spectral {
                spectrum: IsoSpectrum::new(class.gd0(), w, band)?,
                class: Some(class),
            },
            soil: None,
            track: None,
        })
    }

    /// Any ISO-form spectrum: `G_d(n) = gd0 (n/n0)^(-w)` on `band`, n0 = 0.1 cycles/m.
    pub fn psd(gd0: f64, w: f64, band: (f64, f64)) -> Result<Field> {
        Ok(Field {
            source: Source::Spectral { spectrum: IsoSpectrum::new(gd0, w, band)?, class: None },
            soil: None,
            track: None,
        })
    }

    /// A surveyed profile: heights `z` at strictly increasing positions `x` (m).
    pub fn measured(x: &[f64], z: &[f64]) -> Result<Field> {
        Ok(Field { source: Source::Measured(Measured::new(x, z)?), soil: None, track: None })
    }

    /// A survey of parallel lines across the row ([`Measured::across`]): lines at
    /// lateral positions `y`, their heights `z` line after line on the common `x`. Read
    /// along one track it is the track at y = 0; [`Field::sample_tracks`] with
    /// [`Coherence::Surveyed`] reads any track between the lines.
    pub fn measured_across(x: &[f64], y: &[f64], z: &[f64]) -> Result<Field> {
        Ok(Field { source: Source::Measured(Measured::across(x, y, z)?), soil: None, track: None })
    }

    /// The coherence [`Field::sample_tracks`] reads this field with when none is
    /// given: [`Coherence::Surveyed`] for a survey across the row, else
    /// [`Coherence::Isotropic`].
    pub fn default_coherence(&self) -> Coherence {
        match &self.source {
            Source::Measured(m) if m.lines_y().is_some() => Coherence::Surveyed,
            _ => Coherence::Isotropic,
        }
    }

    /// This field with soil variability `soil` along the row (None: uniform soil).
    pub fn with_soil(mut self, soil: Option<SoilVariability>) -> Field {
        self.soil = soil;
        self
    }

    /// The soil variability along the row, if any (docs/model.md §3.8).
    pub fn soil(&self) -> Option<&SoilVariability> {
        self.soil.as_ref()
    }

    /// The soil a run of this field reads: its soil variability, on this field's track
    /// if it is one ([`SoilVariability::on_track`]).
    pub fn run_soil(&self) -> Option<SoilVariability> {
        self.soil.map(|s| match self.track {
            Some(t) => s.on_track(t.y),
            None => s,
        })
    }

    /// This field read along its track at lateral position `y` (m, within
    /// ±[`lateral::MAX_LATERAL`]) across the row under `coherence` with `directions`
    /// delays per run (docs/model.md §3.9): every reader of one track — `sample`, a
    /// simulation, a campaign — then reads row y of [`Field::sample_tracks`] of the same
    /// (seed, run), bit for bit, and the soil's track at y. The law of the track is the
    /// field's, so its spectrum and every linear figure are the field's. A synthetic
    /// field only (a survey's track is `Field::measured` of a row of its
    /// `sample_tracks`), and not a track of a track.
    pub fn on_track(&self, y: f64, coherence: Coherence, directions: usize) -> Result<Field> {
        if let Some(t) = &self.track {
            return Err(Error::invalid(
                "track",
                format!("y = {}", t.y),
                "this field is already read along one track: take the track of the field itself",
            ));
        }
        if let Source::Measured(_) = self.source {
            return Err(Error::invalid(
                "field",
                "measured",
                "a measured field has no tracks of its own to read one along: read a survey's \
                 tracks with sample_tracks, and make a Field.measured of a row",
            ));
        }
        if !y.is_finite() || y.abs() > lateral::MAX_LATERAL {
            return Err(Error::invalid(
                "track.y",
                y,
                format!("must be a finite lateral position within +-{} m", lateral::MAX_LATERAL),
            ));
        }
        lateral::check_directions(directions)?;
        self.track_waviness(&coherence)?;
        Ok(Field { track: Some(TrackAt { y, coherence, directions }), ..self.clone() })
    }

    /// The track across the row this field is read along, if it is one.
    pub fn track(&self) -> Option<&TrackAt> {
        self.track.as_ref()
    }

    /// The spectrum of a synthetic field (None for a measured one).
    pub fn spectrum(&self) -> Option<&IsoSpectrum> {
        match &self.source {
            Source::Spectral { spectrum, .. } => Some(spectrum),
            Source::Measured(_) => None,
        }
    }

    /// The ISO class a field was built from with [`Field::iso8608`].
    pub fn iso_class(&self) -> Option<IsoClass> {
        match &self.source {
            Source::Spectral { class, .. } => *class,
            Source::Measured(_) => None,
        }
    }

    /// The survey of a measured field.
    pub fn survey(&self) -> Option<&Measured> {
        match &self.source {
            Source::Measured(m) => Some(m),
            Source::Spectral { .. } => None,
        }
    }

    /// One-sided `G_d(n)`, m³; 0 outside the band. For a measured field, its Welch
    /// estimate.
    pub fn psd_at(&self, n: f64) -> f64 {
        match &self.source {
            Source::Spectral { spectrum, .. } => spectrum.psd_at(n),
            Source::Measured(m) => m.psd_at(n),
        }
    }

    /// (n_min, n_max), cycles/m.
    pub fn band(&self) -> (f64, f64) {
        match &self.source {
            Source::Spectral { spectrum, .. } => spectrum.band(),
            Source::Measured(m) => m.band(),
        }
    }

    /// `∫ G_d dn` over the band, m² (a measured field: the variance of its heights).
    pub fn variance(&self) -> f64 {
        match &self.source {
            Source::Spectral { spectrum, .. } => spectrum.variance(),
            Source::Measured(m) => m.variance(),
        }
    }

    /// Checks that `dx` resolves n_max (dx ≤ 1/(2 n_max)) and that `length` holds the
    /// longest wave (length ≥ 1/n_min); for a measured field, that `length` fits in
    /// the survey. The error names what to change, and to what.
    pub fn check_sampling(&self, length: f64, dx: f64) -> Result<()> {
        positive("dx", dx)?;
        finite("length", length)?;
        match &self.source {
            Source::Spectral { spectrum, .. } => {
                let (n_min, n_max) = spectrum.band();
                let dx_max = 0.5 / n_max;
                if dx > dx_max * (1.0 + 1e-12) {
                    return Err(Error::invalid(
                        "dx",
                        dx,
                        format!(
                            "does not resolve the band's n_max = {n_max} cycles/m: use dx <= 1/(2 n_max) \
                             = {dx_max} m, or lower band n_max to <= {} cycles/m",
                            0.5 / dx
                        ),
                    ));
                }
                let longest = 1.0 / n_min;
                if length < longest * (1.0 - 1e-9) {
                    return Err(Error::invalid(
                        "length",
                        length,
                        format!(
                            "is shorter than the longest wave of the band, 1/n_min = {longest} m: use \
                             length >= {longest} m, or raise band n_min to >= {} cycles/m",
                            1.0 / length.max(f64::MIN_POSITIVE)
                        ),
                    ));
                }
                synth::synthesis_plan(spectrum)?;
                Ok(())
            }
            Source::Measured(m) => {
                if length < 0.0 {
                    return Err(Error::invalid("length", length, "must be zero or greater, m"));
                }
                if length > m.span() * (1.0 + 1e-12) {
                    return Err(Error::invalid(
                        "length",
                        length,
                        format!(
                            "is longer than the measured profile ({} m): use length <= {}",
                            m.span(),
                            m.span()
                        ),
                    ));
                }
                Ok(())
            }
        }
    }

    /// Heights at x = i·dx covering [0, length] ([`sample_count`] samples) for run `run`
    /// of campaign `seed`: reads of the run's one continuous surface y(x), which depends
    /// on (field, seed, run) alone — any dx (or speed and step of the engine) reads the
    /// same surface (see [`synth`]). The same numbers whatever else is computed, by whom,
    /// in which order; a longer length extends the same profile (to FFT rounding; bit for
    /// bit when both reach past the coarse kernel's span, [`Synthesizer::kernel_len`]
    /// coarse spacings). A measured field returns its survey resampled (seed and run do
    /// not change it).
    ///
    /// ```
    /// use tillvib::profile::{DEFAULT_BAND, Field, IsoClass, sample_count};
    ///
    /// let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND)?;
    /// let (length, dx) = (40.0, 0.05); // m; dx resolves n_max = 10 cycles/m
    /// let heights = field.sample(length, dx, 7, 3)?;
    /// assert_eq!(heights.len(), sample_count(length, dx)?);
    /// assert_eq!(heights.len(), 801); // x = 0, 0.05, …, 40 m
    ///
    /// // the same (seed, run) gives the same profile, bit for bit; another run another one
    /// assert_eq!(heights, field.sample(length, dx, 7, 3)?);
    /// assert_ne!(heights, field.sample(length, dx, 7, 4)?);
    /// // and so does the parallel sampling of several runs, row by row
    /// let rows = field.sample_runs(length, dx, 7, &[4, 3], Some(2))?;
    /// assert_eq!(&rows[heights.len()..], &heights[..]);
    /// # Ok::<(), tillvib::Error>(())
    /// ```
    pub fn sample(&self, length: f64, dx: f64, seed: u64, run: u64) -> Result<Vec<f64>> {
        self.check_sampling(length, dx)?;
        let n = sample_count(length, dx)?;
        let mut synth = self.synthesizer_unchecked(n, dx)?;
        let mut out = vec![0.0; n];
        synth.generate(seed, run, &mut out);
        Ok(out)
    }

    /// The exact autocovariance R(l), l = 0..=`max_lag`, of the heights this field is
    /// sampled as at spacing `dx` (averaged over the interpolation phase; see
    /// [`SampledPsd`]), m². Only a synthetic field has one: a measured field is an
    /// error naming the field.
    pub fn sampled_autocovariance(&self, dx: f64, max_lag: usize) -> Result<Vec<f64>> {
        let surface = self.sampled_spectrum(dx)?;
        Ok((0..=max_lag).map(|l| surface.autocovariance(l)).collect())
    }

    /// A reusable, allocation-free generator of `n_samples` heights at `dx` (one per
    /// thread); checks the sampling of length (n_samples − 1)·dx as [`Field::sample`]
    /// does.
    pub fn synthesizer(&self, n_samples: usize, dx: f64) -> Result<Synthesizer> {
        positive("dx", dx)?;
        self.check_sampling(n_samples.saturating_sub(1) as f64 * dx, dx)?;
        self.synthesizer_unchecked(n_samples, dx)
    }

    /// The profiles of several runs, row after row (`runs.len() × sample_count`), made in
    /// parallel on `threads` worker threads (None: rayon's global pool), a lane group of
    /// runs at a time ([`Synthesizer::generate_lanes`]). Each row is
    /// exactly [`Field::sample`] of its run, whatever the threads or the order of `runs`.
    pub fn sample_runs(
        &self,
        length: f64,
        dx: f64,
        seed: u64,
        runs: &[u64],
        threads: Option<usize>,
    ) -> Result<Vec<f64>> {
        let work = || self.sample_runs_in(length, dx, seed, runs, &|| true, &|| ());
        match threads {
            None => work(),
            Some(t) => rayon::ThreadPoolBuilder::new()
                .num_threads(t.max(1))
                .build()
                .map_err(|e| Error::invalid("threads", t, format!("could not start a thread pool: {e}")))?
                .install(work),
        }
    }

    /// [`Self::sample_runs`] on the current rayon pool; a lane group of runs is
    /// generated only while `go()` holds (the others stay zero), and `done()` is called
    /// once for each of its runs after it. The engine's cancellable sampling calls it
    /// with its own pool and control.
    pub fn sample_runs_in(
        &self,
        length: f64,
        dx: f64,
        seed: u64,
        runs: &[u64],
        go: &(dyn Fn() -> bool + Sync),
        done: &(dyn Fn() + Sync),
    ) -> Result<Vec<f64>> {
        use rayon::prelude::*;
        self.check_sampling(length, dx)?;
        let n = sample_count(length, dx)?;
        let proto = self.synthesizer_unchecked(n, dx)?;
        let lanes = proto.lanes_for_sampling();
        // each thread that gets a group clones the generator's streams
        let copies = rayon::current_num_threads().min(runs.len().div_ceil(lanes)).max(1);
        check_runs_size(n, runs.len(), copies as f64 * proto.bytes(lanes))?;
        let mut data = vec![0.0; n * runs.len()];
        // the runs side by side in lane groups ([`Synthesizer::generate_lanes`]: the bits
        // of one run at a time), each written straight into its row, unless a lane
        // group's coarse streams would hold too much memory; a few jobs per thread, not
        // one per group: each job clones the synthesizer's buffers (megabytes for long
        // kernels)
        let jobs = 4 * rayon::current_num_threads();
        data.par_chunks_mut((n * lanes).max(1))
            .zip(runs.par_chunks(lanes))
            .with_min_len(runs.len().div_ceil(lanes).div_ceil(jobs).max(1))
            .for_each_init(
                || proto.clone(),
                |synth, (rows, group)| {
                    if go() {
                        match group {
                            [run] => synth.generate(seed, *run, rows),
                            _ => {
                                let mut rows: Vec<&mut [f64]> = rows.chunks_mut(n.max(1)).collect();
                                synth.generate_lanes(seed, group, &mut rows);
                            }
                        }
                        group.iter().for_each(|_| done());
                    }
                },
            );
        Ok(data)
    }

    /// The heights of run `run` of `seed` along tracks at lateral positions `positions`
    /// (m, within ±[`lateral::MAX_LATERAL`]) of one surface across the row
    /// ([`lateral`]): row t (`positions.len()` rows of [`sample_count`]) is the track at
    /// `positions[t]`, the same bits whatever the other positions are. Each track has the
    /// field's spectrum; two tracks Δy apart have the coherence `coherence` at every n,
    /// over runs, built from `directions` random delays per run (1 ..=
    /// [`lateral::MAX_DIRECTIONS`]; [`lateral::DEFAULT_DIRECTIONS`] is the usual choice).
    /// [`Coherence::Identical`] gives every track [`Field::sample`]'s bits. A measured
    /// field is one surveyed track: only `Identical` reads it.
    #[allow(clippy::too_many_arguments)]
    pub fn sample_tracks(
        &self,
        length: f64,
        dx: f64,
        seed: u64,
        run: u64,
        positions: &[f64],
        coherence: &Coherence,
        directions: usize,
    ) -> Result<Vec<f64>> {
        if let Some(t) = &self.track {
            return Err(Error::invalid(
                "track",
                format!("y = {}", t.y),
                "this field is read along one track: read the tracks of the field itself",
            ));
        }
        lateral::check_positions(positions)?;
        lateral::check_directions(directions)?;
        self.check_sampling(length, dx)?;
        let n = sample_count(length, dx)?;
        let w = self.track_waviness(coherence)?;
        let mut synth = self.synthesizer_unchecked(n, dx)?;
        // the rows, and one direction's track at a time
        check_runs_size(n, positions.len() + 1, synth.bytes(1))?;
        let mut data = vec![0.0; n * positions.len()];
        match coherence {
            Coherence::Identical => {
                synth.generate(seed, run, &mut data[..n]);
                let (first, rest) = data.split_at_mut(n);
                rest.chunks_mut(n).for_each(|row| row.copy_from_slice(first));
            }
            Coherence::Surveyed => {
                // track_waviness has refused all but a survey across the row
                if let Some(m) = self.survey() {
                    m.tracks_into(positions, dx, &mut data)?;
                }
            }
            Coherence::Independent | Coherence::Isotropic | Coherence::Parametric { .. } => {
                let delays = match coherence {
                    Coherence::Independent => Vec::new(),
                    _ => lateral::delays(coherence, w, seed, run, directions),
                };
                let mut one = Vec::new();
                if let Inner::Spectral(s) = &mut synth.inner {
                    for (row, &y) in data.chunks_mut(n).zip(positions) {
                        read_track(s, seed, run, y, coherence, &delays, 0.0, dx, &mut one, row);
                    }
                }
            }
        }
        Ok(data)
    }

    /// ρ(n, Δy) of this field's tracks under `coherence` (n in cycles/m, Δy in m), or
    /// the error that it has none to evaluate: what [`Field::track_waviness`] refuses,
    /// and a survey's own coherence, which is in its lines.
    pub fn coherence(&self, coherence: Coherence) -> Result<impl Fn(f64, f64) -> f64 + use<>> {
        let w = self.track_waviness(&coherence)?;
        if let Coherence::Surveyed = coherence {
            return Err(Error::invalid(
                "coherence",
                "surveyed",
                "has no model to evaluate: a survey's coherence is in its lines (estimate it from \
                 sample_tracks, e.g. with scipy.signal.coherence)",
            ));
        }
        Ok(move |n, dy| coherence.at(w, n, dy))
    }

    /// The waviness w a field's tracks are read across the row with under `coherence`
    /// (what [`Coherence::at`] and [`Coherence::delay`] take), or the error that this
    /// field cannot be read so: a measured field is one surveyed track (only
    /// [`Coherence::Identical`] reads it), and an isotropic surface needs w ≥
    /// [`lateral::MIN_ISOTROPIC_W`].
    pub fn track_waviness(&self, coherence: &Coherence) -> Result<f64> {
        match (&self.source, coherence) {
            (_, Coherence::Identical) => Ok(0.0),
            (Source::Measured(m), Coherence::Surveyed) if m.lines_y().is_some() => Ok(0.0),
            (Source::Measured(_), Coherence::Surveyed) => Err(Error::invalid(
                "coherence",
                "surveyed",
                "reads a survey of parallel lines: this measured field is one line (give y and \
                 one row of z per line), so only coherence identical reads it",
            )),
            (Source::Spectral { .. }, Coherence::Surveyed) => Err(Error::invalid(
                "coherence",
                "surveyed",
                "reads a survey of parallel lines (Field.measured with y): give a coherence \
                 model for a synthetic field",
            )),
            (Source::Spectral { spectrum, .. }, Coherence::Isotropic)
                if spectrum.w() < lateral::MIN_ISOTROPIC_W =>
            {
                Err(Error::invalid(
                    "coherence",
                    "isotropic",
                    format!(
                        "needs a field of waviness w >= {}: this one has w = {} (give a parametric \
                         coherence instead)",
                        lateral::MIN_ISOTROPIC_W,
                        spectrum.w()
                    ),
                ))
            }
            (Source::Spectral { spectrum, .. }, _) => Ok(spectrum.w()),
            (Source::Measured(m), _) => Err(Error::invalid(
                "coherence",
                format!("{coherence:?}"),
                if m.lines_y().is_some() {
                    "a survey across the row is its lines: read it with coherence surveyed (or identical)"
                } else {
                    "a measured field is one surveyed track: read it with coherence identical"
                },
            )),
        }
    }

    /// The exact one-sided PSD, m³ (the convention of [`Field::psd_at`]), of the height
    /// sequence y(i·dx) a synthesizer at `dx` gives, averaged over the interpolation
    /// phase, at 0 ≤ n ≤ 1/(2 dx): the synthesis kernel's own spectrum (with its leakage
    /// at the lower band edge), the interpolator's response and the aliasing of the
    /// images by the sampling (see [`SampledPsd`]; build one with
    /// [`Field::sampled_spectrum`] to evaluate many n). NaN for a measured field, for n
    /// outside [0, 1/(2 dx)] and for a dx that does not resolve the band.
    pub fn sampled_psd(&self, dx: f64, n: f64) -> f64 {
        self.sampled_spectrum(dx).map_or(f64::NAN, |s| s.at(n))
    }

    /// The exact second-order statistics of the heights sampled at `dx` (autocovariance
    /// at every lag, PSD, the variance's range over the phase); an error for a measured
    /// field or a dx that does not resolve the band.
    pub fn sampled_spectrum(&self, dx: f64) -> Result<SampledPsd> {
        match &self.source {
            Source::Spectral { spectrum, .. } => SampledPsd::new(spectrum, dx),
            Source::Measured(_) => Err(Error::invalid(
                "field",
                "measured",
                "a measured field has no synthesis spectrum: use its survey (psd_at is its Welch estimate)",
            )),
        }
    }

    fn synthesizer_unchecked(&self, n_samples: usize, dx: f64) -> Result<Synthesizer> {
        let inner = match &self.source {
            Source::Spectral { spectrum, .. } => {
                let reach = n_samples.saturating_sub(1) as f64 * dx;
                let surface = Box::new(Surface::new(spectrum, reach)?);
                match self.track {
                    // the identical coherence's every track is the field's own
                    None | Some(TrackAt { coherence: Coherence::Identical, .. }) => Inner::Spectral(surface),
                    Some(at) => {
                        Inner::Track(surface, Box::new(TrackRead { at, w: spectrum.w(), one: Vec::new() }))
                    }
                }
            }
            // its one track (a survey's lines stay with the field: a simulation's
            // threads each hold a synthesizer)
            Source::Measured(m) => Inner::Measured(m.one_track()),
        };
        Ok(Synthesizer { n_samples, dx, inner })
    }
}

#[derive(Debug, Clone)]
enum Inner {
    Spectral(Box<Surface>),
    Measured(Measured),
    /// A spectral field's surface read along one track across the row.
    Track(Box<Surface>, Box<TrackRead>),
}

/// What reading one track of a surface needs: where, the field's waviness (the delays'
/// law) and a buffer for one direction's heights.
#[derive(Debug, Clone)]
struct TrackRead {
    at: TrackAt,
    w: f64,
    one: Vec<f64>,
}

impl TrackRead {
    /// Run `run`'s track from x = `start` on into `out` ([`read_track`]).
    fn read(&mut self, s: &mut Surface, seed: u64, run: u64, start: f64, dx: f64, out: &mut [f64]) {
        let TrackAt { y, coherence, directions } = self.at;
        let delays = match coherence {
            Coherence::Independent => Vec::new(),
            _ => lateral::delays(&coherence, self.w, seed, run, directions),
        };
        read_track(s, seed, run, y, &coherence, &delays, start, dx, &mut self.one, out);
    }
}

/// The heights of run `run`'s track at lateral position `y` under `coherence`, at x =
/// `start` + i·dx, into `out` (docs/model.md §3.9): the independent coherence's own
/// stream at y, else R^(−1/2) Σ_r A_r(start + D + u_r y + i·dx) over the run's `delays`
/// u_r, summed in the order of r into `out` (zeroed first; `one` holds one direction's
/// heights). The one summation of [`Field::sample_tracks`] and of a [`Field::on_track`]
/// field's readers, so they share their bits.
#[allow(clippy::too_many_arguments)]
fn read_track(
    s: &mut Surface,
    seed: u64,
    run: u64,
    y: f64,
    coherence: &Coherence,
    delays: &[f64],
    start: f64,
    dx: f64,
    one: &mut Vec<f64>,
    out: &mut [f64],
) {
    if let Coherence::Independent = coherence {
        s.generate_keyed(seed, run, lateral::independent_key(y), start, dx, out);
        return;
    }
    out.fill(0.0);
    one.resize(out.len(), 0.0);
    let scale = 1.0 / (delays.len() as f64).sqrt();
    for (r, &u) in delays.iter().enumerate() {
        s.generate_keyed(seed, run, lateral::direction_key(r), lateral::OFFSET + u * y + start, dx, one);
        out.iter_mut().zip(one.iter()).for_each(|(z, a)| *z += scale * a);
    }
}

/// A reusable, allocation-free generator for one (field, n_samples, dx): FFT plans and
/// buffers owned, one per thread. Clone it to give each thread its own.
#[derive(Debug, Clone)]
pub struct Synthesizer {
    n_samples: usize,
    dx: f64,
    inner: Inner,
}

/// Longest synthesis kernel (taps) whose field [`Field::sample_runs`] samples a lane
/// group at a time: each lane holds its own coarse stream, about 50–150 bytes a tap (the
/// noise, the block transforms and their bins; [`Synthesizer::bytes`]), so eight lanes
/// of 2^16 taps hold up to about 75 MB per thread; a longer kernel (a band reaching below
/// about 0.005 cycles/m at the default n_max) is sampled one run at a time, in a ninth
/// of the memory.
pub const LANE_SAMPLING_MAX_TAPS: usize = 1 << 16;

impl Synthesizer {
    /// How many runs [`Field::sample_runs`] makes side by side with this synthesizer:
    /// [`crate::lanes::MAX_LANES`], or 1 for a spectral kernel longer than
    /// [`LANE_SAMPLING_MAX_TAPS`] (a measured field: every run is the same resampling).
    fn lanes_for_sampling(&self) -> usize {
        match &self.inner {
            Inner::Spectral(s) if s.kernel_taps() > LANE_SAMPLING_MAX_TAPS => 1,
            _ => crate::lanes::MAX_LANES,
        }
    }

    /// Bytes of working buffers a copy of this synthesizer holds when it makes `lanes`
    /// runs side by side (1: [`Synthesizer::generate`]; more: [`Synthesizer::generate_lanes`]),
    /// the coarse streams growing with the kernel's length (a measured field's
    /// resampling holds none). Each thread's copy holds as much; the kernel's tables are
    /// shared by the copies.
    pub fn bytes(&self, lanes: usize) -> f64 {
        match &self.inner {
            Inner::Spectral(s) => s.bytes(lanes),
            Inner::Measured(_) => 0.0,
            // one run at a time, and one direction's heights
            Inner::Track(s, _) => s.bytes(1) + 8.0 * self.n_samples as f64,
        }
    }

    /// The number of samples it was made for.
    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    /// The spacing, m.
    pub fn dx(&self) -> f64 {
        self.dx
    }

    /// Length of the FIR synthesis kernel (None for a measured field), in coarse
    /// samples ([`Synthesizer::coarse_spacing`] apart): the memory of the filter; it
    /// sets the block size of streamed generation.
    pub fn kernel_len(&self) -> Option<usize> {
        match &self.inner {
            Inner::Spectral(s) | Inner::Track(s, _) => Some(s.kernel_taps()),
            Inner::Measured(_) => None,
        }
    }

    /// The spacing the surface is synthesised at, d_c = 1/(4 n_max), m, whatever dx
    /// (None for a measured field): the heights at dx are interpolated from it.
    pub fn coarse_spacing(&self) -> Option<f64> {
        match &self.inner {
            Inner::Spectral(s) | Inner::Track(s, _) => Some(s.coarse_spacing()),
            Inner::Measured(_) => None,
        }
    }

    /// Fills `out` with the heights of run `run` of `seed`, bit-identical to
    /// [`Field::sample`] with the same arguments. `out.len()` is normally `n_samples`;
    /// a spectral field fills any length (the profile does not depend on it), a measured
    /// one holds its last height beyond the survey.
    pub fn generate(&mut self, seed: u64, run: u64, out: &mut [f64]) {
        match &mut self.inner {
            Inner::Spectral(s) => s.generate(seed, run, 0.0, self.dx, out),
            Inner::Measured(m) => m.resample_into(self.dx, out),
            Inner::Track(s, t) => t.read(s, seed, run, 0.0, self.dx, out),
        }
    }

    /// [`Synthesizer::generate`] of runs `runs` of `seed` into `outs` (one buffer per run,
    /// all of one length; runs beyond `outs` are not generated): the same bits, with a
    /// spectral field's runs interpolated side by side, [`crate::lanes::MAX_LANES`] at a
    /// time.
    pub fn generate_lanes<O: AsRef<[f64]> + AsMut<[f64]>>(
        &mut self,
        seed: u64,
        runs: &[u64],
        outs: &mut [O],
    ) {
        match &mut self.inner {
            Inner::Spectral(s) => {
                let lanes = crate::lanes::MAX_LANES;
                for (group, out) in runs.chunks(lanes).zip(outs.chunks_mut(lanes)) {
                    s.generate_lanes(seed, group, 0.0, self.dx, out);
                }
            }
            Inner::Measured(m) => {
                outs.iter_mut().take(runs.len()).for_each(|out| m.resample_into(self.dx, out.as_mut()))
            }
            // R directions per run, one run at a time
            Inner::Track(s, t) => {
                for (&run, out) in runs.iter().zip(outs.iter_mut()) {
                    t.read(s, seed, run, 0.0, self.dx, out.as_mut());
                }
            }
        }
    }

    /// The heights of the same surface at x = `start` + i·dx, i < `out.len()` (a
    /// spectral field; `start` ≥ 0): for a reader sitting at its own offset. A measured
    /// field is refused (its survey is resampled from x = 0 only).
    pub fn generate_from(&mut self, seed: u64, run: u64, start: f64, out: &mut [f64]) -> Result<()> {
        crate::error::non_negative("start", start)?;
        match &mut self.inner {
            Inner::Spectral(s) => {
                s.generate(seed, run, start, self.dx, out);
                Ok(())
            }
            Inner::Track(s, t) => {
                t.read(s, seed, run, start, self.dx, out);
                Ok(())
            }
            Inner::Measured(_) => Err(Error::invalid(
                "start",
                start,
                "a measured field is resampled from x = 0 only: use generate",
            )),
        }
    }
}

/// Whether two sequences hold the same values bit for bit (so -0.0 is not 0.0 and a NaN
/// equals only its own bits): the tests' bit-identity check.
#[cfg(test)]
pub(crate) fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    fn class_c() -> Field {
        Field::iso8608(IsoClass::C, 2.0, (0.5, 5.0)).unwrap()
    }

    #[test]
    fn runs_side_by_side_are_each_run_s_bits_in_groups_of_any_size() {
        // eleven runs: a full group of MAX_LANES and a partial one
        let f = class_c();
        let runs: Vec<u64> = (0..11).map(|r| 3 * r + 1).collect();
        let mut s = f.synthesizer(500, 0.01).unwrap();
        let mut got = vec![vec![f64::NAN; 500]; runs.len()];
        s.generate_lanes(9, &runs, &mut got);
        for (&run, g) in runs.iter().zip(&got) {
            let mut one = vec![0.0; 500];
            s.generate(9, run, &mut one);
            assert!(same_bits(g, &one), "run {run}");
        }
    }

    #[test]
    fn sample_is_synthesizer_and_prefix_consistent() {
        let f = class_c();
        let a = f.sample(20.0, 0.1, 42, 7).unwrap();
        assert_eq!(a.len(), 201);
        let mut s = f.synthesizer(201, 0.1).unwrap();
        let mut b = vec![0.0; 201];
        s.generate(42, 7, &mut b);
        assert_eq!(a, b);
        // reuse after another run gives the same again (no state leaks between runs)
        s.generate(42, 8, &mut b);
        assert_ne!(a, b);
        s.generate(42, 7, &mut b);
        assert_eq!(a, b);
        // a longer profile extends the same one: bit for bit with the same block layout
        // (both longer than the 256-tap kernel), to rounding across layouts
        let long = f.sample(100.0, 0.1, 42, 7).unwrap();
        let longer = f.sample(150.0, 0.1, 42, 7).unwrap();
        assert_eq!(long[..], longer[..1001]);
        for (x, y) in a.iter().zip(&long) {
            assert!((x - y).abs() < 1e-14, "{x} vs {y}");
        }
    }

    #[test]
    fn same_runs_whatever_the_threads_and_batches() {
        let f = class_c();
        let (n, dx) = (300, 0.1);
        let runs: Vec<u64> = (0..24).collect();
        let serial: Vec<Vec<f64>> =
            runs.iter().map(|&r| f.sample((n - 1) as f64 * dx, dx, 5, r).unwrap()).collect();
        for (threads, batch) in [(1, 24), (2, 5), (2, 1)] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let got: Vec<Vec<f64>> = pool.install(|| {
                runs.par_chunks(batch)
                    .rev() // a different order of generation too
                    .flat_map_iter(|chunk| {
                        let mut s = f.synthesizer(n, dx).unwrap();
                        chunk
                            .iter()
                            .map(|&r| {
                                let mut out = vec![0.0; n];
                                s.generate(5, r, &mut out);
                                (r, out)
                            })
                            .collect::<Vec<_>>()
                    })
                    .collect::<Vec<_>>()
                    .into_iter()
                    .fold(vec![Vec::new(); runs.len()], |mut acc, (r, v)| {
                        acc[r as usize] = v;
                        acc
                    })
            });
            assert_eq!(got, serial, "threads = {threads}, batch = {batch}");
        }
    }

    #[test]
    fn fine_spacing_extends_the_same_profile_whatever_the_threads() {
        // dx = 3 mm reads the surface synthesised at d_c = 25 mm (8192-tap kernel)
        let f = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap();
        let dx = 0.003;
        let s = f.synthesizer(8000, dx).unwrap();
        assert_eq!((s.coarse_spacing(), s.kernel_len()), (Some(0.025), Some(8192)));
        // lengths on different coarse layouts agree to rounding; two reaching past the
        // kernel's K·d_c = 205 m share a layout and agree bit for bit
        let short = f.sample(24.0, dx, 42, 7).unwrap();
        let mid = f.sample(100.0, dx, 42, 7).unwrap();
        let long = f.sample(250.0, dx, 42, 7).unwrap();
        let longer = f.sample(300.0, dx, 42, 7).unwrap();
        assert_eq!(long[..], longer[..long.len()]);
        let scale = long.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for (x, y) in short.iter().chain(&mid).zip(long.iter().take(short.len()).chain(&long)) {
            assert!((x - y).abs() < 1e-13 * scale, "{x} vs {y}");
        }
        // a synthesizer fills any length, past what it was made for, the same profile
        let mut s = f.synthesizer(short.len(), dx).unwrap();
        let mut buf = vec![0.0; mid.len()];
        s.generate(42, 7, &mut buf);
        for (x, y) in buf.iter().zip(&mid) {
            assert!((x - y).abs() < 1e-13 * scale, "{x} vs {y}");
        }
        // from an offset: the same surface, shifted
        let mut off = vec![0.0; 1000];
        s.generate_from(42, 7, 0.3, &mut off).unwrap();
        for (i, y) in off.iter().enumerate().step_by(10) {
            assert!((y - mid[100 + i]).abs() < 1e-12 * scale, "i {i}: {y} vs {}", mid[100 + i]);
        }
        assert!(s.generate_from(42, 7, -1.0, &mut off).is_err());
        // rows are the single runs, whatever the threads and the order
        let runs = [5, 0, 3, 9, 1];
        let serial: Vec<f64> = runs.iter().flat_map(|&r| f.sample(24.0, dx, 11, r).unwrap()).collect();
        for threads in [Some(1), Some(2), None] {
            assert_eq!(f.sample_runs(24.0, dx, 11, &runs, threads).unwrap(), serial, "{threads:?}");
        }
    }

    #[test]
    fn sampled_psd_is_nan_where_it_has_no_meaning() {
        let f = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap();
        assert!(f.sampled_psd(0.003, 1.0) > 0.0);
        assert!(f.sampled_psd(0.003, 200.0).is_nan()); // beyond 1/(2 dx)
        assert!(f.sampled_psd(0.06, 1.0).is_nan()); // dx does not resolve n_max = 10
        let m = Field::measured(&[0.0, 0.5, 2.0], &[0.0, 0.01, 0.04]).unwrap();
        assert!(m.sampled_psd(0.1, 1.0).is_nan());
        assert!(m.sampled_spectrum(0.1).unwrap_err().to_string().contains("measured"));
    }

    #[test]
    fn a_long_kernel_is_sampled_one_run_at_a_time_with_the_same_rows() {
        // a band down to 0.002 cycles/m: 2^18 taps at d_c = 25 mm, past the lane limit
        let f = Field::iso8608(IsoClass::C, 2.0, (0.002, 10.0)).unwrap();
        let s = f.synthesizer(10_001, 0.05).unwrap();
        assert!(matches!(&s.inner, Inner::Spectral(sp) if sp.kernel_taps() > LANE_SAMPLING_MAX_TAPS));
        assert_eq!(s.lanes_for_sampling(), 1);
        assert_eq!(class_c().synthesizer(101, 0.1).unwrap().lanes_for_sampling(), crate::lanes::MAX_LANES);
        let runs = [3, 1, 2];
        let data = f.sample_runs(500.0, 0.05, 4, &runs, Some(2)).unwrap();
        for (row, &r) in data.chunks(10_001).zip(&runs) {
            let one = f.sample(500.0, 0.05, 4, r).unwrap();
            assert!(same_bits(row, &one), "run {r}");
        }
    }

    #[test]
    fn sample_runs_rows_are_samples() {
        // a full lane group and a partial one (the rows are made a group at a time), on
        // a spectral and on a measured field, compared bit for bit (so -0.0 is not 0.0)
        let measured = Field::measured(&[0.0, 0.5, 2.0, 12.0], &[0.0, 0.01, -0.03, 0.02]).unwrap();
        let runs = [9, 2, 5, 0, 13, 7, 1, 4, 8, 3, 11];
        for f in [class_c(), measured] {
            for threads in [Some(1), Some(2), None] {
                let data = f.sample_runs(10.0, 0.1, 4, &runs, threads).unwrap();
                assert_eq!(data.len(), 101 * runs.len());
                for (row, &r) in data.chunks(101).zip(&runs) {
                    let one = f.sample(10.0, 0.1, 4, r).unwrap();
                    assert!(same_bits(row, &one), "run {r}");
                }
            }
        }
    }

    #[test]
    fn a_stopped_sampling_counts_the_rows_it_made_and_leaves_the_rest_zero() {
        // go() is asked once per lane group, before it is made; done() once per row made:
        // stopped after the first group, the first group's rows are the samples, the
        // count is that group's size, and the rows not made stay zero
        use std::sync::atomic::{AtomicUsize, Ordering};
        let f = class_c();
        let runs = [9, 2, 5, 0, 13, 7, 1, 4, 8, 3, 11];
        let lanes = crate::lanes::MAX_LANES;
        let (asked, made) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let data = pool
            .install(|| {
                f.sample_runs_in(10.0, 0.1, 4, &runs, &|| asked.fetch_add(1, Ordering::SeqCst) == 0, &|| {
                    made.fetch_add(1, Ordering::SeqCst);
                })
            })
            .unwrap();
        assert_eq!(asked.load(Ordering::SeqCst), runs.len().div_ceil(lanes));
        assert_eq!(made.load(Ordering::SeqCst), lanes.min(runs.len()));
        for (i, (row, &r)) in data.chunks(101).zip(&runs).enumerate() {
            if i < lanes {
                let one = f.sample(10.0, 0.1, 4, r).unwrap();
                assert!(same_bits(row, &one), "run {r}");
            } else {
                assert!(row.iter().all(|v| v.to_bits() == 0), "run {r} was not to be made");
            }
        }
    }

    #[test]
    fn a_far_start_reads_the_blocks_it_needs_with_the_bits_of_a_near_one() {
        // positions 100 + i/16 and i/16 are exact, so the two reads interpolate the same
        // coarse samples: made from block 0 on, or from the block the read starts in
        let f = class_c();
        let dx = 0.0625;
        let mut s = f.synthesizer(3201, dx).unwrap();
        let mut all = vec![0.0; 3201];
        s.generate(5, 2, &mut all);
        let mut far = vec![0.0; 1601];
        s.generate_from(5, 2, 100.0, &mut far).unwrap();
        assert!(same_bits(&far, &all[1600..]));
    }

    #[test]
    fn a_survey_across_the_row_is_read_surveyed_by_default_and_as_its_middle_track_alone() {
        let x: Vec<f64> = (0..401).map(|i| i as f64 * 0.05).collect();
        let y = [-0.76, 0.0, 0.5];
        let z: Vec<f64> =
            (0..3).flat_map(|j| x.iter().map(move |x| (x * (j + 2) as f64).cos() / 50.0)).collect();
        let f = Field::measured_across(&x, &y, &z).unwrap();
        assert_eq!(f.default_coherence(), Coherence::Surveyed);
        assert_eq!(class_c().default_coherence(), Coherence::Isotropic);
        assert_eq!(Field::measured(&x, &z[..401]).unwrap().default_coherence(), Coherence::Isotropic);
        let rows = f.sample_tracks(20.0, 0.1, 0, 0, &[-0.76, 0.0, 0.25], &Coherence::Surveyed, 16).unwrap();
        let one = f.sample(20.0, 0.1, 0, 0).unwrap();
        let n = one.len();
        let mut want = vec![0.0; 3 * n];
        f.survey().unwrap().tracks_into(&[-0.76, 0.0, 0.25], 0.1, &mut want).unwrap();
        assert!(same_bits(&rows, &want));
        // the field's one track (sample, a simulation) is the line at y = 0
        assert!(same_bits(&rows[n..2 * n], &one));
        let same = f.sample_tracks(20.0, 0.1, 0, 0, &[-0.76, 0.5], &Coherence::Identical, 16).unwrap();
        assert!(same_bits(&same[..n], &one) && same_bits(&same[n..], &one));
        let name = |e: Error| match e {
            Error::InvalidParameter { name, .. } => name,
            other => panic!("{other:?}"),
        };
        let refused = f.sample_tracks(20.0, 0.1, 0, 0, &[0.0], &Coherence::Isotropic, 16).unwrap_err();
        assert!(refused.to_string().contains("surveyed"), "{refused}");
        assert_eq!(
            name(class_c().sample_tracks(30.0, 0.1, 0, 0, &[0.0], &Coherence::Surveyed, 16).unwrap_err()),
            "coherence"
        );
        assert_eq!(
            name(f.sample_tracks(20.0, 0.1, 0, 0, &[0.6], &Coherence::Surveyed, 16).unwrap_err()),
            "positions[0]"
        );
    }

    #[test]
    fn a_field_on_a_track_is_that_row_of_its_tracks_for_every_reader() {
        let f = class_c();
        let (dx, positions) = (0.05, [-1.52, 0.76]);
        for c in [Coherence::Isotropic, Coherence::chrono(IsoClass::C).unwrap(), Coherence::Independent] {
            let rows = f.sample_tracks(30.0, dx, 3, 4, &positions, &c, 8).unwrap();
            let n = rows.len() / 2;
            for (k, &y) in positions.iter().enumerate() {
                let row = &rows[k * n..(k + 1) * n];
                let t = f.on_track(y, c, 8).unwrap();
                assert!(same_bits(&t.sample(30.0, dx, 3, 4).unwrap(), row), "{c:?} at {y}");
                // the engine's path, a lane group of runs
                let mut s = t.synthesizer(n, dx).unwrap();
                let mut outs = vec![vec![0.0; n]; 3];
                s.generate_lanes(3, &[2, 4, 9], &mut outs);
                assert!(same_bits(&outs[1], row), "{c:?} at {y}");
                assert!(!same_bits(&outs[0], row));
                // from an offset, the same surface
                let scale = row.iter().map(|v| v.abs()).fold(0.0, f64::max);
                let mut off = vec![0.0; n - 100];
                s.generate_from(3, 4, 100.0 * dx, &mut off).unwrap();
                for (a, b) in off.iter().zip(&row[100..]) {
                    assert!((a - b).abs() < 1e-12 * scale, "{a} vs {b}");
                }
                // the track's law is the field's
                assert_eq!(t.psd_at(1.0), f.psd_at(1.0));
                assert_eq!(t.track(), Some(&TrackAt { y, coherence: c, directions: 8 }));
            }
        }
        // the identical coherence's track is the field's own
        let same = f.on_track(0.76, Coherence::Identical, 16).unwrap();
        assert!(same_bits(&same.sample(30.0, dx, 3, 4).unwrap(), &f.sample(30.0, dx, 3, 4).unwrap()));
    }

    #[test]
    fn a_field_on_a_track_reads_the_soils_track_there() {
        let soil =
            SoilVariability::new(0.3, 5.0, false).unwrap().with_lateral_correlation_length(2.0).unwrap();
        let f = class_c().with_soil(Some(soil));
        let t = f.on_track(0.76, Coherence::Isotropic, 16).unwrap();
        assert_eq!(t.soil(), Some(&soil));
        let mut got = vec![0.0; 500];
        t.run_soil().unwrap().sample_into(3, 4, 0.1, true, &mut got).unwrap();
        let want = soil.sample_tracks(3, 4, 0.1, 500, &[0.76], lateral::DEFAULT_DIRECTIONS, true).unwrap();
        assert!(same_bits(&got, &want));
        assert_eq!(f.run_soil(), Some(soil));
    }

    #[test]
    fn what_cannot_be_read_along_a_track_is_refused_naming_it() {
        let name = |e: Error| match e {
            Error::InvalidParameter { name, .. } => name,
            other => panic!("{other:?}"),
        };
        let f = class_c();
        let c = Coherence::Isotropic;
        for y in [f64::NAN, 50.5, f64::INFINITY] {
            assert_eq!(name(f.on_track(y, c, 16).unwrap_err()), "track.y");
        }
        assert_eq!(name(f.on_track(0.0, c, 0).unwrap_err()), "directions");
        assert_eq!(name(f.on_track(0.0, Coherence::Surveyed, 16).unwrap_err()), "coherence");
        let t = f.on_track(0.76, c, 16).unwrap();
        assert_eq!(name(t.on_track(0.0, c, 16).unwrap_err()), "track");
        assert_eq!(name(t.sample_tracks(30.0, 0.05, 0, 0, &[0.0], &c, 16).unwrap_err()), "track");
        let x: Vec<f64> = (0..100).map(|i| i as f64).collect();
        let m = Field::measured(&x, &vec![0.0; 100]).unwrap();
        assert_eq!(name(m.on_track(0.0, Coherence::Identical, 16).unwrap_err()), "field");
    }

    #[test]
    fn a_track_is_the_same_whatever_the_other_tracks() {
        let f = class_c();
        for c in [Coherence::Isotropic, Coherence::chrono(IsoClass::C).unwrap(), Coherence::Independent] {
            let alone = f.sample_tracks(30.0, 0.05, 3, 4, &[0.76], &c, 8).unwrap();
            let many = f.sample_tracks(30.0, 0.05, 3, 4, &[-1.52, 0.0, 0.76, 3.0], &c, 8).unwrap();
            let n = alone.len();
            assert!(same_bits(&alone, &many[2 * n..3 * n]), "{c:?}");
            // and the others differ from it
            assert!(!same_bits(&alone, &many[n..2 * n]), "{c:?}");
        }
    }

    #[test]
    fn identical_tracks_are_the_sample() {
        let f = class_c();
        let rows = f.sample_tracks(30.0, 0.05, 3, 4, &[0.0, 5.0], &Coherence::Identical, 8).unwrap();
        let one = f.sample(30.0, 0.05, 3, 4).unwrap();
        assert!(same_bits(&rows[..one.len()], &one) && same_bits(&rows[one.len()..], &one));
    }

    #[test]
    fn mean_square_matches_band_variance() {
        // Each run's mean square has expectation ∫ G_d dn exactly; across R runs the
        // mean is within 3 standard errors (estimated from the runs' spread).
        let f = Field::psd(1e-4, 2.0, (0.5, 5.0)).unwrap();
        let r = 400;
        let mut s = f.synthesizer(400, 0.1).unwrap();
        let mut buf = vec![0.0; 400];
        let ms: Vec<f64> = (0..r)
            .map(|run| {
                s.generate(3, run, &mut buf);
                buf.iter().map(|v| v * v).sum::<f64>() / buf.len() as f64
            })
            .collect();
        let mean = ms.iter().sum::<f64>() / r as f64;
        let sd = (ms.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (r - 1) as f64).sqrt();
        let se = sd / (r as f64).sqrt();
        assert!((mean - f.variance()).abs() < 3.0 * se, "{mean} vs {} (se {se})", f.variance());
    }

    #[test]
    fn different_runs_are_uncorrelated() {
        // heights at one position of runs 2i and 2i+1, i < N: independent pairs, so the
        // sample correlation is ~N(0, 1/N).
        let f = class_c();
        let pairs = 1000;
        let mut s = f.synthesizer(21, 0.1).unwrap();
        let mut buf = vec![0.0; 21];
        let mut xy = Vec::with_capacity(pairs);
        for i in 0..pairs as u64 {
            s.generate(11, 2 * i, &mut buf);
            let a = buf[10];
            s.generate(11, 2 * i + 1, &mut buf);
            xy.push((a, buf[10]));
        }
        let n = pairs as f64;
        let (mx, my) = (xy.iter().map(|p| p.0).sum::<f64>() / n, xy.iter().map(|p| p.1).sum::<f64>() / n);
        let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let syy: f64 = xy.iter().map(|p| (p.1 - my).powi(2)).sum();
        let rho = sxy / (sxx * syy).sqrt();
        assert!(rho.abs() < 3.0 / n.sqrt(), "{rho}");
    }

    #[test]
    fn sampling_errors_say_what_to_change() {
        let f = class_c();
        let e = f.sample(20.0, 0.2, 0, 0).unwrap_err().to_string();
        assert!(e.contains("`dx`") && e.contains("0.1"), "{e}");
        let e = f.sample(1.0, 0.1, 0, 0).unwrap_err().to_string();
        assert!(e.contains("`length`") && e.contains(">= 2"), "{e}");
        assert!(f.sample(20.0, -0.1, 0, 0).unwrap_err().to_string().contains("dx"));
        assert!(f.sample(f64::NAN, 0.1, 0, 0).unwrap_err().to_string().contains("length"));
        assert!(f.synthesizer(5, 0.1).is_err());
        assert!(f.sample(1e9, 1e-3, 0, 0).unwrap_err().to_string().contains("Synthesizer"));
        // exactly at the limits is fine
        assert!(f.check_sampling(2.0, 0.1).is_ok());
    }

    #[test]
    fn measured_field_ignores_seed_and_checks_length() {
        let f = Field::measured(&[0.0, 0.5, 2.0], &[0.0, 0.01, 0.04]).unwrap();
        let a = f.sample(2.0, 0.25, 0, 0).unwrap();
        let b = f.sample(2.0, 0.25, 9, 3).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.len(), 9);
        assert!((a[1] - 0.005).abs() < 1e-15 && (a[8] - 0.04).abs() < 1e-15);
        let e = f.sample(2.5, 0.25, 0, 0).unwrap_err().to_string();
        assert!(e.contains("longer than the measured"), "{e}");
        let mut s = f.synthesizer(9, 0.25).unwrap();
        let mut c = vec![0.0; 9];
        s.generate(1, 1, &mut c);
        assert_eq!(a, c);
    }

    #[test]
    fn field_accessors() {
        let f = Field::iso8608(IsoClass::D, 2.0, DEFAULT_BAND).unwrap();
        assert_eq!(f.iso_class(), Some(IsoClass::D));
        assert_eq!(f.band(), (0.05, 10.0));
        assert!((f.psd_at(0.1) - 1024e-6).abs() < 1e-15);
        assert_eq!(f.psd_at(20.0), 0.0);
        let want = 1024e-6 * 0.01 * (1.0 / 0.05 - 1.0 / 10.0);
        assert!((f.variance() - want).abs() < 1e-14 * want);
        fn assert_send_sync<T: Send + Sync + Clone>() {}
        assert_send_sync::<Field>();
        assert_send_sync::<Synthesizer>();
    }
}
