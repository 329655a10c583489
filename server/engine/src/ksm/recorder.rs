//! The records of a run: events (every stop of every node, with its reason),
//! the trajectory samples and the measures T, |Γ|, switches and distance.

use mdle_wire::doc::Event;

/// Events, trajectory and measures, within their caps.
pub(super) struct Recorder {
    pub(super) events: Vec<Event>,
    pub(super) dropped_events: usize,
    max_events: usize,
    pub(super) traj: Vec<[f64; 4]>,
    traj_event: Vec<bool>,
    sample_interval: f64,
    pub(super) next_traj: f64,
    max_samples: usize,
    /// |Γ|: the lengths of the partial plans that started.
    pub(super) length: usize,
    /// T(Γ): the durations of the behaviors that ran.
    pub(super) duration: f64,
    /// Atoms actually executed.
    pub(super) switches: usize,
    /// Path length of the robot's centre.
    pub(super) distance: f64,
}

impl Recorder {
    pub(super) fn new(
        start: f64,
        sample_interval: f64,
        max_samples: usize,
        max_events: usize,
    ) -> Self {
        Recorder {
            events: Vec::new(),
            dropped_events: 0,
            max_events,
            traj: Vec::new(),
            traj_event: Vec::new(),
            sample_interval,
            next_traj: start,
            max_samples,
            length: 0,
            duration: 0.0,
            switches: 0,
            distance: 0.0,
        }
    }

    /// Keeps `ev` unless the cap on events is reached (then counts it).
    pub(super) fn push_event(&mut self, ev: Event) {
        if self.events.len() < self.max_events {
            self.events.push(ev);
        } else {
            self.dropped_events += 1;
        }
    }

    /// A trajectory sample `[time, x, y, θ]`; `event` marks an event instant
    /// (kept through thinning), otherwise it is periodic.
    pub(super) fn sample(&mut self, row: [f64; 4], event: bool) {
        if let Some(last) = self.traj.last() {
            if last[0] == row[0] && last[1] == row[1] && last[2] == row[2] {
                if event {
                    if let Some(e) = self.traj_event.last_mut() {
                        *e = true;
                    }
                }
                return;
            }
        }
        self.traj.push(row);
        self.traj_event.push(event);
        if !event {
            self.next_traj = row[0] + self.sample_interval;
        }
        if self.traj.len() > self.max_samples {
            self.thin();
        }
    }

    /// Halves the periodic samples (event instants are kept) and doubles the interval.
    fn thin(&mut self) {
        let mut keep = true;
        let mut out = Vec::with_capacity(self.traj.len());
        let mut out_e = Vec::with_capacity(self.traj.len());
        let last = self.traj.len() - 1;
        for (i, (row, ev)) in self.traj.iter().zip(&self.traj_event).enumerate() {
            if *ev || i == 0 || i == last {
                out.push(*row);
                out_e.push(*ev);
            } else {
                if keep {
                    out.push(*row);
                    out_e.push(false);
                }
                keep = !keep;
            }
        }
        if out.len() > self.max_samples {
            // Too many event instants: keep every other one too.
            let n = out.len();
            let mut o2 = Vec::new();
            let mut e2 = Vec::new();
            for (i, (r, e)) in out.into_iter().zip(out_e).enumerate() {
                if i % 2 == 0 || i == n - 1 {
                    o2.push(r);
                    e2.push(e);
                }
            }
            out = o2;
            out_e = e2;
        }
        self.traj = out;
        self.traj_event = out_e;
        self.sample_interval *= 2.0;
    }

    /// The note on events beyond the cap, if any were dropped.
    pub(super) fn dropped_note(&self) -> Option<String> {
        (self.dropped_events > 0).then(|| {
            format!(
                "{} events beyond the cap of {} were not kept",
                self.dropped_events, self.max_events
            )
        })
    }
}
