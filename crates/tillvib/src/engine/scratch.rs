//! The per-thread buffers of a simulation (docs/model.md §3 profiles read as in §2.5): each
//! thread of a batch borrows a [`Scratch`] — its profile generator and one run's
//! profile (and roller envelopes) per lane — from the simulation's `ScratchPool`, so
//! they are built once per thread, not once per lane group, and fills it with the
//! profiles of the group's runs.

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use crate::Result;
use crate::engine::importance::Proposal;
use crate::engine::track::{Layout, Track};
use crate::profile::{SoilVariability, Synthesizer, envelope};

/// Per-thread buffers: the profile generator and one run's tracks per lane.
#[derive(Debug)]
pub struct Scratch {
    synth: Synthesizer,
    profile: Vec<Vec<f64>>,
    roller_track: Vec<[Vec<f64>; 2]>,
    /// Each lane's soil-variability track (docs/model.md §3.8), if the field has one.
    factor: Vec<Vec<f64>>,
    /// What a point the variability does not reach reads: 1 (a factor) or 0 (g).
    neutral: Vec<f64>,
    /// The cancel flag of the batch this thread works for.
    pub(crate) cancel: Option<Arc<AtomicBool>>,
}

/// How the profiles of a run are laid out: samples, spacing and what the rollers read.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ProfileShape<'a> {
    /// Samples per run.
    pub samples: usize,
    /// Their spacing, m.
    pub dx: f64,
    /// The roller radii, if the rollers read their rigid-roller envelopes.
    pub envelope_radius: Option<[f64; 2]>,
    /// Where the points O, O₁, W sit along the track.
    pub layout: &'a Layout,
    /// Travel speed, m/s.
    pub speed: f64,
    /// Time step, s.
    pub dt: f64,
    /// The importance-sampling mixture whose design-point shift each run's profile gets.
    pub proposal: Option<&'a Proposal>,
    /// The soil variability along the row, and whether the runs read the factor f
    /// (nonlinear) or its logarithm's deviation g (linear, docs/model.md §3.8).
    pub soil: Option<(&'a SoilVariability, bool)>,
}

impl Scratch {
    /// Empty buffers around a copy of the generator `synth`.
    pub(crate) fn new(synth: &Synthesizer) -> Scratch {
        Scratch {
            synth: synth.clone(),
            profile: Vec::new(),
            roller_track: Vec::new(),
            factor: Vec::new(),
            neutral: Vec::new(),
            cancel: None,
        }
    }

    /// The tracks of runs `runs` of campaign `seed`, one per lane: their profiles
    /// generated (a lane repeating an earlier lane's run copies it) and, if asked, the
    /// rollers' envelopes of them; with soil variability, each lane's soil track too
    /// (read at O, O₁, W like the heights; the neutral 1 or 0 at the rollers if the
    /// variability does not reach them), else no soil tracks.
    #[allow(clippy::type_complexity)]
    pub(crate) fn tracks<'s>(
        &'s mut self,
        shape: &ProfileShape<'_>,
        seed: u64,
        runs: &[u64],
    ) -> Result<(Vec<Track<'s>>, Vec<Track<'s>>)> {
        let lanes = runs.len();
        let n = shape.samples;
        // buffers for the lanes of this width (the first group of a thread makes them)
        self.profile.resize_with(self.profile.len().max(lanes), || vec![0.0; n]);
        if shape.envelope_radius.is_some() {
            self.roller_track
                .resize_with(self.roller_track.len().max(lanes), || [vec![0.0; n], vec![0.0; n]]);
        }
        // the lanes' runs side by side (a lane repeating an earlier lane's run gets the
        // same bits)
        self.synth.generate_lanes(seed, runs, &mut self.profile[..lanes]);
        for (l, &run) in runs.iter().enumerate().take(lanes) {
            let prof = &mut self.profile[l];
            if let Some(p) = shape.proposal {
                p.shift(seed, run, prof);
            }
            if let Some(radius) = shape.envelope_radius {
                for (r, track) in radius.iter().zip(self.roller_track[l].iter_mut()) {
                    envelope(prof, shape.dx, *r, track)?;
                }
            }
        }
        if let Some((soil, factor)) = shape.soil {
            self.factor.resize_with(self.factor.len().max(lanes), || vec![0.0; n]);
            for (buf, &run) in self.factor.iter_mut().zip(runs) {
                buf.resize(n, 0.0);
                soil.sample_into(seed, run, shape.dx, factor, buf)?;
            }
            self.neutral.clear();
            self.neutral.resize(n, if factor { 1.0 } else { 0.0 });
        }
        let factors: Vec<Track<'s>> = match shape.soil {
            Some((soil, _)) => (0..lanes)
                .map(|l| {
                    let f = self.factor[l].as_slice();
                    let at_rollers = if soil.rollers { f } else { self.neutral.as_slice() };
                    Track::new([at_rollers, at_rollers, f], shape.layout, shape.speed, shape.dt, shape.dx)
                })
                .collect(),
            None => Vec::new(),
        };
        let (profile, roller_track) = (&self.profile, &self.roller_track);
        let heights = (0..lanes)
            .map(|l| {
                let p = profile[l].as_slice();
                let heights = match shape.envelope_radius {
                    Some(_) => [roller_track[l][0].as_slice(), roller_track[l][1].as_slice(), p],
                    None => [p, p, p],
                };
                Track::new(heights, shape.layout, shape.speed, shape.dt, shape.dx)
            })
            .collect();
        Ok((heights, factors))
    }
}

/// Spare buffers kept by a simulation between lane groups and batches. A clone starts
/// empty (buffers are not shared between simulations).
#[derive(Debug, Default)]
pub(crate) struct ScratchPool {
    spare: Mutex<Vec<Scratch>>,
}

impl Clone for ScratchPool {
    fn clone(&self) -> Self {
        ScratchPool::default()
    }
}

impl ScratchPool {
    /// A spare set of buffers if there is one, else new ones around `synth`.
    pub(crate) fn take(&self, synth: &Synthesizer) -> Scratch {
        match self.spare.lock().ok().and_then(|mut v| v.pop()) {
            Some(s) => s,
            None => Scratch::new(synth),
        }
    }

    /// Returns buffers for the next lane group.
    pub(crate) fn give_back(&self, mut scratch: Scratch) {
        scratch.cancel = None;
        if let Ok(mut v) = self.spare.lock() {
            v.push(scratch);
        }
    }
}

/// Buffers borrowed by one rayon job, returned to the pool when it ends.
pub(crate) struct Lease<'a> {
    pool: &'a ScratchPool,
    /// The buffers while borrowed.
    pub scratch: Option<Scratch>,
}

impl<'a> Lease<'a> {
    /// Borrows buffers from `pool` (new ones around `synth` if it has none).
    pub(crate) fn new(pool: &'a ScratchPool, synth: &Synthesizer, cancel: Arc<AtomicBool>) -> Lease<'a> {
        let mut scratch = pool.take(synth);
        scratch.cancel = Some(cancel);
        Lease { pool, scratch: Some(scratch) }
    }
}

impl Drop for Lease<'_> {
    fn drop(&mut self) {
        if let Some(s) = self.scratch.take() {
            self.pool.give_back(s);
        }
    }
}
