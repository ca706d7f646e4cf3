//! The chunk scheduler of step 2: a whole take relaxed frame by frame,
//! phase 1 (the sensored skeleton) over fixed chunks of frames in parallel
//! (two chunks side by side in the SIMD lanes of [`super::lanes`]), phase 2
//! (the chains) in one pass in frame order, overlapped with phase 1 through a
//! table that hands each finished chunk on. The spring model itself (eqs.
//! 8-19) is in [`super`].

use super::*;

impl Model {
    /// Relaxes every frame of a take into segment poses (chains closed).
    pub fn relax_take(&self, take: &Take, progress: &(dyn Fn(usize) + Sync)) -> Relaxed {
        let nb = self.bones.len();
        let mut poses = vec![Pose::IDENTITY; take.frames * nb];
        let stats = self.relax_all(take, &mut poses, progress);
        poses
            .par_chunks_mut(nb.max(1))
            .for_each_init(|| vec![Pose::IDENTITY; nb], |closed, row| self.closed_segments(row, closed));
        Relaxed { poses, stats, segments: nb }
    }

    /// A frame's relaxed state (body frames, chains open, as
    /// [`Model::relax_all`] leaves it) to segment poses in place, the chains
    /// closed; `work` is scratch of one frame.
    pub fn closed_segments(&self, row: &mut [Pose], work: &mut [Pose]) {
        work.copy_from_slice(row);
        self.close_chains(work);
        self.segment_poses(work, row);
    }

    /// Frames per chunk of the sensored skeleton in [`Model::relax_all`]
    /// (each starts cold).
    pub fn chunk_frames(&self) -> usize {
        self.opts.chunk.max(1)
    }

    /// Relaxes every frame of `take` into `states` (`frames * bones` body
    /// poses, the chains not yet closed) and returns each frame's outcome;
    /// `progress(n)` as frames are done.
    ///
    /// Phase 1, the sensored skeleton, runs over fixed chunks of frames in
    /// parallel, each chunk cold at its first frame and warm after (3.2.2):
    /// its minimum is unique, so a cold start lands where a warm one would.
    /// Phase 2, the chains, runs in one pass in frame order, each frame warm
    /// from the one before across the chunks, overlapped with the chunks of
    /// phase 1 still running. Same input, same states for any thread count.
    ///
    /// NOTE: a bent chain (`calibration::chain_fold_warning`) has more than
    /// one minimum. Started cold at every chunk's first frame, the neck of the
    /// bench take fell into another one at 40 of its 96 chunk starts, a jump
    /// of 30-180 degrees in its BVH angles each time; in one pass, none.
    pub fn relax_all(&self, take: &Take, states: &mut [Pose], progress: &(dyn Fn(usize) + Sync)) -> Vec<FrameStats> {
        let nb = self.bones.len().max(1);
        let chunk = self.chunk_frames();
        let n_chunks = take.frames.div_ceil(chunk);
        let mut stats = vec![FrameStats::default(); take.frames];
        let mut chains = ChainPass::new(self);
        // The chunks of phase 1 are claimed in order by whoever is free: the
        // workers, and the chain pass itself while its next chunk is not
        // done (so no core waits while a chunk is left). Each chunk is the
        // same whoever relaxes it; phase 2 takes them in order.
        type Rows<'a> = (&'a mut [Pose], &'a mut [FrameStats]);
        struct Shared<'a> {
            todo: Vec<Option<Rows<'a>>>,
            done: Vec<Option<Rows<'a>>>,
            claimed: usize,
            /// A chunk's relaxation panicked (the chain pass must not wait for it).
            failed: bool,
        }
        let shared = std::sync::Mutex::new(Shared {
            todo: states.chunks_mut(chunk * nb).zip(stats.chunks_mut(chunk)).map(Some).collect(),
            done: (0..n_chunks).map(|_| None).collect(),
            claimed: 0,
            failed: false,
        });
        let ready = std::sync::Condvar::new();
        let lock = || shared.lock().expect("no relaxation panicked");
        // claims the next two chunks (relaxed side by side, one in each
        // SIMD lane), relaxes them and files them; false when none is left
        let produce = || -> bool {
            let (c, first, mut second) = {
                let mut sh = lock();
                let c = sh.claimed;
                if c == n_chunks {
                    return false;
                }
                let n = (n_chunks - c).min(2);
                sh.claimed += n;
                let first = sh.todo[c].take().expect("each chunk is claimed once");
                let second = if n == 2 { sh.todo[c + 1].take() } else { None };
                (c, first, second)
            };
            let relaxed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                crate::cancel::check();
                let b = second.as_mut().map(|(rows, st)| ((c + 1) * chunk, &mut **rows, &mut **st));
                self.relax_sensored_chunks(take, (c * chunk, &mut *first.0, &mut *first.1), b)
            }));
            if let Err(e) = relaxed {
                lock().failed = true;
                ready.notify_all();
                std::panic::resume_unwind(e);
            }
            {
                let mut sh = lock();
                sh.done[c] = Some(first);
                if let Some(r) = second {
                    sh.done[c + 1] = Some(r);
                }
            }
            ready.notify_all();
            true
        };
        rayon::scope(|scope| {
            for _ in 1..rayon::current_num_threads() {
                scope.spawn(|_| while produce() {});
            }
            for next in 0..n_chunks {
                let (rows, st) = loop {
                    let mut sh = lock();
                    if let Some(r) = sh.done[next].take() {
                        break r;
                    }
                    if sh.claimed < n_chunks {
                        drop(sh);
                        produce();
                    } else {
                        // every chunk is claimed: wait for this one
                        let sh = ready.wait_while(sh, |sh| sh.done[next].is_none() && !sh.failed);
                        // an interrupted chunk: unwind as it did, without a message
                        crate::cancel::check();
                        assert!(!sh.expect("no relaxation panicked").failed, "a chunk of the relaxation panicked");
                    }
                };
                crate::cancel::check();
                chains.run(self, take, next * chunk, rows, st, progress);
            }
        });
        stats
    }

    /// Phase 1 of [`Model::relax_all`] on the frames of one chunk from
    /// `start`, or of two side by side: the sensored skeleton into `rows`,
    /// its steps and energy into `stats` (the chains' bones are left for
    /// phase 2). Each chunk's frames come out as they would alone: the two
    /// lanes of [`Model::newton_pair`] do the scalar solver's operations, and
    /// a frame that leaves its common course is solved again by the scalar
    /// solver.
    pub(super) fn relax_sensored_chunks(
        &self,
        take: &Take,
        a: (usize, &mut [Pose], &mut [FrameStats]),
        b: Option<(usize, &mut [Pose], &mut [FrameStats])>,
    ) {
        let nb = self.bones.len().max(1);
        let mut scratch = self.scratch();
        let mut la = ChunkLane::new(nb, a);
        let mut lb = b.map(|b| ChunkLane::new(nb, b));
        let mut k = 0;
        if let Some(lb) = lb.as_mut().filter(|_| self.lanes_apply()) {
            let mut ls = lanes::LaneScratch::new(self);
            while k < la.n.min(lb.n) {
                for l in [&mut la, &mut *lb] {
                    self.begin_frame(take, l, k);
                    l.begin.copy_from_slice(&l.state);
                }
                let r =
                    self.newton_pair([&la.fixed, &lb.fixed], [&mut la.state, &mut lb.state], &mut ls, &scratch.points);
                for (l, r) in [&mut la, &mut *lb].into_iter().zip(r) {
                    let steps = r.unwrap_or_else(|| {
                        l.state.copy_from_slice(&l.begin);
                        self.solve_set(&self.sensored, &self.plans.0, &l.fixed, &mut l.state, &mut scratch)
                    });
                    self.end_frame(l, k, steps);
                }
                k += 1;
            }
        }
        for l in std::iter::once(&mut la).chain(lb.as_mut()) {
            for k in k..l.n {
                self.begin_frame(take, l, k);
                let steps = self.solve_set(&self.sensored, &self.plans.0, &l.fixed, &mut l.state, &mut scratch);
                self.end_frame(l, k, steps);
            }
        }
    }

    /// Frame `k` of a chunk: its fixed poses, and the start (cold at the
    /// chunk's first frame, else warm).
    pub(super) fn begin_frame(&self, take: &Take, l: &mut ChunkLane, k: usize) {
        self.sensored_state(take, l.start + k, &mut l.fixed);
        if k == 0 || !self.opts.warm_start {
            l.state.copy_from_slice(&l.fixed);
        } else {
            self.warm_start_sensored(&l.prev_fixed, &l.fixed, &mut l.state);
        }
    }

    /// Files frame `k` of a chunk, relaxed in `steps`.
    pub(super) fn end_frame(&self, l: &mut ChunkLane, k: usize, steps: u32) {
        let nb = self.bones.len().max(1);
        l.stats[k].steps = steps;
        l.stats[k].energy = self.energy(&l.fixed, &l.state);
        l.rows[k * nb..(k + 1) * nb].copy_from_slice(&l.state);
        std::mem::swap(&mut l.fixed, &mut l.prev_fixed);
    }
}

/// Phase 2 of [`Model::relax_all`]: the chains, frame after frame.
#[derive(Clone)]
pub(super) struct ChainPass {
    scratch: Scratch,
    fixed: Vec<Pose>,
    prev_fixed: Vec<Pose>,
    /// The frame before's state (its chains relaxed), once `started`.
    prev: Vec<Pose>,
    started: bool,
}

impl ChainPass {
    pub(super) fn new(m: &Model) -> ChainPass {
        let nb = m.bones.len().max(1);
        ChainPass {
            scratch: m.scratch(),
            fixed: vec![Pose::IDENTITY; nb],
            prev_fixed: vec![Pose::IDENTITY; nb],
            prev: vec![Pose::IDENTITY; nb],
            started: false,
        }
    }

    /// The chains of the frames from `start` in `rows` (their sensored bones
    /// relaxed by phase 1): the first frame of the take (or, without warm
    /// start, every frame) cold from the chains placed between the ends'
    /// fixed-joint-vector poses, the others warm from the frame before.
    pub(super) fn run(
        &mut self,
        m: &Model,
        take: &Take,
        start: usize,
        rows: &mut [Pose],
        stats: &mut [FrameStats],
        progress: &(dyn Fn(usize) + Sync),
    ) {
        let nb = m.bones.len().max(1);
        for (k, (row, st)) in rows.chunks_mut(nb).zip(stats.iter_mut()).enumerate() {
            let f = start + k;
            // the chains' springs pull on no sensor: only the warm start
            // reads the fixed poses, of the chain tops
            for ch in &m.chains {
                if let Some(p) = m.sensored_pose(take, f, ch.top) {
                    self.fixed[ch.top] = p;
                }
            }
            if self.started && m.opts.warm_start {
                m.warm_start_chains(&self.prev_fixed, &self.fixed, &mut self.prev);
            } else {
                m.fixed_state(take, f, &mut self.prev);
            }
            for b in m.chains.iter().flat_map(|ch| ch.segs.iter().copied()) {
                row[b] = self.prev[b];
            }
            st.chain_steps = m.solve_set(&m.chain, &m.plans.1, &self.fixed, row, &mut self.scratch);
            self.prev.copy_from_slice(row);
            self.started = true;
            std::mem::swap(&mut self.fixed, &mut self.prev_fixed);
            progress(1);
        }
    }
}

/// One chunk's frames in [`Model::relax_sensored_chunks`].
pub(super) struct ChunkLane<'a> {
    start: usize,
    rows: &'a mut [Pose],
    stats: &'a mut [FrameStats],
    n: usize,
    fixed: Vec<Pose>,
    prev_fixed: Vec<Pose>,
    state: Vec<Pose>,
    /// The frame's start, for the scalar solver.
    begin: Vec<Pose>,
}

impl<'a> ChunkLane<'a> {
    pub(super) fn new(nb: usize, (start, rows, stats): (usize, &'a mut [Pose], &'a mut [FrameStats])) -> Self {
        let n = stats.len();
        let p = || vec![Pose::IDENTITY; nb];
        ChunkLane { start, rows, stats, n, fixed: p(), prev_fixed: p(), state: p(), begin: p() }
    }
}
