//! The Zeno guard: endless chattering between atoms ends the mission.
//!
//! A chatter is a switching that the integrator resolves only because it
//! locates interrupt instants to a tolerance: with continuous sensors and
//! complementary interrupts (`r > 10` / `r <= 10`) each atom lasts as long as
//! the bisection takes to find its end (1e-7 s or 1e-10 s alike), so a rule
//! in absolute time would depend on that tolerance. The rule here is judged
//! against the resolution the user chose: more than [`ZENO_ATOMS`] atoms ended
//! by an interrupt (or skipped) within one step `dt` of mission time. Atoms
//! ended by their own timer do not count: a word of short timed atoms is
//! progress, not chattering. A sensor sampled at `rate` changes its reading
//! only at its sample instants, so it can end at most a few atoms per sample
//! and trips the guard only when sampled more than ~[`ZENO_ATOMS`] times per
//! step, which validation's bound on `dt` makes unusual.

use std::collections::VecDeque;

/// More than this many atoms ended by an interrupt within one step `dt` is a
/// Zeno execution. 100: a legitimate execution ends at most a few atoms per
/// step (one switch per sample of a sampled sensor, a handful of skipped
/// atoms of one word); a chatter ends tens of thousands. Small enough that a
/// chatter is caught within a few milliseconds of wall time and leaves a
/// small result.
pub const ZENO_ATOMS: usize = 100;

/// One atom end that counts.
#[derive(Clone, Debug)]
struct End {
    time: f64,
    pose: (f64, f64, f64),
    atom: String,
}

/// The sliding window of the last [`ZENO_ATOMS`] + 1 interrupt-ended atoms.
pub(super) struct ZenoGuard {
    window: f64,
    ends: VecDeque<End>,
}

/// What the guard saw when it tripped.
#[derive(Clone, Debug, PartialEq)]
pub struct Chatter {
    /// Mission time of the first atom end of the window.
    pub since: f64,
    /// Pose `(x, y, θ)` there.
    pub pose: (f64, f64, f64),
    /// The chattering atoms' names, in order of first appearance.
    pub atoms: Vec<String>,
    /// The window: one step `dt`.
    pub window: f64,
}

impl Chatter {
    /// The mission's message.
    pub fn message(&self) -> String {
        format!(
            "chattering (Zeno): more than {ZENO_ATOMS} atoms ended by interrupts within {} s (one step dt), \
             beginning at t = {:.6} at (x, y, θ) = ({:.4}, {:.4}, {:.4}); chattering atoms: {}",
            self.window,
            self.since,
            self.pose.0,
            self.pose.1,
            self.pose.2,
            self.atoms.join(", ")
        )
    }
}

impl ZenoGuard {
    pub(super) fn new(dt: f64) -> Self {
        ZenoGuard {
            window: dt,
            ends: VecDeque::with_capacity(ZENO_ATOMS + 2),
        }
    }

    /// Records an atom ended by an interrupt at `time`; returns the chatter
    /// when more than [`ZENO_ATOMS`] fell within one window.
    pub(super) fn record(
        &mut self,
        time: f64,
        pose: (f64, f64, f64),
        atom: &str,
    ) -> Option<Chatter> {
        self.ends.push_back(End {
            time,
            pose,
            atom: atom.to_string(),
        });
        if self.ends.len() <= ZENO_ATOMS {
            return None;
        }
        let first = self.ends.front()?.clone();
        if time - first.time <= self.window {
            let mut atoms: Vec<String> = Vec::new();
            for e in &self.ends {
                if !atoms.contains(&e.atom) {
                    atoms.push(e.atom.clone());
                }
            }
            return Some(Chatter {
                since: first.time,
                pose: first.pose,
                atoms,
                window: self.window,
            });
        }
        self.ends.pop_front();
        None
    }
}
