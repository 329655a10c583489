//! What the kinetic state machine reads (the output y = h(x) of eq. 1):
//! sensors, continuous or sampled at `rate` and held in between; the goal
//! identifiers and signals; the control interrupt vector with its schedule
//! and live changes (§6.3); and the polling of directed control and the
//! wall-clock deadline.

use super::{Cause, Ksm, Level, Stop};
use crate::angle::wrap;
use crate::document::Mission;
use std::collections::HashMap;
use std::time::Instant;

/// Per-sensor sampling state.
pub(super) struct SensorHold {
    pub(super) rate: Option<f64>,
    /// Index k of the next sample instant k / rate.
    next_k: f64,
    /// Held readings.
    pub(super) held: Vec<f64>,
}

impl SensorHold {
    /// The next instant the sensor samples (∞ when continuous).
    pub(super) fn next_sample(&self) -> f64 {
        match self.rate {
            Some(r) => self.next_k / r,
            None => f64::INFINITY,
        }
    }

    /// Moves the next sample instant past `time`.
    pub(super) fn advance_past(&mut self, time: f64) {
        if let Some(rate) = self.rate {
            self.next_k = (time * rate).floor() + 1.0;
            while self.next_k / rate <= time {
                self.next_k += 1.0;
            }
        }
    }
}

/// The sensors' holds and which slots of the evaluation vector depend on them.
pub(super) struct Sensing {
    pub(super) holds: Vec<SensorHold>,
    /// Slots whose value depends on a sensor (sensor readings and the signals reading them).
    pub(super) sensor_dep: Vec<bool>,
    /// Slots of signals and goal identifiers.
    pub(super) signal_slot: Vec<bool>,
    /// Number of held readings of sampled sensors.
    n_held: usize,
    /// Whether the holds were seeded from `start_readings` (a replay).
    pub(super) seeded: bool,
}

impl Sensing {
    pub(super) fn new(m: &Mission) -> Sensing {
        let mut sensor_dep = vec![false; m.layout.n_slots];
        let mut signal_slot = vec![false; m.layout.n_slots];
        for (i, s) in m.sensors.iter().enumerate() {
            let b = m.layout.sensor_base[i];
            for slot in sensor_dep.iter_mut().skip(b).take(s.value_count()) {
                *slot = true;
            }
        }
        if let Some(g) = m.layout.goal {
            for s in signal_slot.iter_mut().skip(g).take(4) {
                *s = true;
            }
        }
        for (slot, e) in &m.signals {
            signal_slot[*slot] = true;
            if e.reads().iter().any(|&r| sensor_dep[r]) {
                sensor_dep[*slot] = true;
            }
        }
        let mut holds: Vec<SensorHold> = m
            .sensors
            .iter()
            .map(|s| SensorHold {
                rate: s.rate,
                next_k: 0.0,
                held: vec![s.max_range; s.value_count()],
            })
            .collect();
        let n_held: usize = holds
            .iter()
            .filter(|h| h.rate.is_some())
            .map(|h| h.held.len())
            .sum();
        // A replay continues its source's samples: seed the held readings and
        // take the next sample at the next k / rate after the start.
        let mut seeded = false;
        if let Some(r) = m
            .doc
            .start_readings
            .as_ref()
            .filter(|r| r.len() == n_held && n_held > 0)
        {
            let mut it = r.iter();
            for h in holds.iter_mut().filter(|h| h.rate.is_some()) {
                for v in h.held.iter_mut() {
                    *v = *it.next().unwrap_or(v);
                }
                h.advance_past(m.start_time);
            }
            seeded = true;
        }
        Sensing {
            holds,
            sensor_dep,
            signal_slot,
            n_held,
            seeded,
        }
    }

    /// The held readings of the sampled sensors, concatenated (None without any).
    pub(super) fn held_readings(&self) -> Option<Vec<f64>> {
        (self.n_held > 0).then(|| {
            self.holds
                .iter()
                .filter(|h| h.rate.is_some())
                .flat_map(|h| h.held.iter().copied())
                .collect()
        })
    }

    /// Whether a sampled sensor is due at or before `t`.
    pub(super) fn due_by(&self, t: f64) -> bool {
        self.holds.iter().any(|h| h.next_sample() <= t)
    }
}

/// The control interrupt vector (§6.3): one entry per behavior name, with the
/// mission's schedule of changes.
pub(super) struct Civ {
    index: HashMap<String, usize>,
    values: Vec<bool>,
    /// Next entry of the mission's schedule to apply.
    cursor: usize,
}

impl Civ {
    pub(super) fn new(m: &Mission) -> Civ {
        let mut civ = Civ {
            index: HashMap::new(),
            values: Vec::new(),
            cursor: 0,
        };
        for name in m
            .plan
            .iter()
            .flat_map(|p| p.behaviors.iter().map(|b| b.name.as_str()))
            .chain(m.civ.iter().map(|c| c.behavior.as_str()))
        {
            civ.slot(name);
        }
        civ
    }

    /// The entry of behavior `name` (created enabled when new).
    pub(super) fn slot(&mut self, name: &str) -> usize {
        if let Some(&i) = self.index.get(name) {
            return i;
        }
        self.values.push(true);
        self.index.insert(name.to_string(), self.values.len() - 1);
        self.values.len() - 1
    }

    /// The value of entry `i`.
    pub(super) fn value(&self, i: usize) -> bool {
        self.values[i]
    }

    /// Sets behavior `name`'s entry.
    pub(super) fn set(&mut self, name: &str, value: bool) {
        let i = self.slot(name);
        self.values[i] = value;
    }

    /// The instant of the next scheduled change, if any.
    pub(super) fn next_change(&self, m: &Mission) -> Option<f64> {
        m.civ.get(self.cursor).map(|c| c.at)
    }

    /// Applies the scheduled changes due by `time`.
    pub(super) fn apply_schedule(&mut self, m: &Mission, time: f64) {
        while let Some(c) = m.civ.get(self.cursor) {
            if c.at > time {
                break;
            }
            self.set(&c.behavior, c.value);
            self.cursor += 1;
        }
    }
}

impl Ksm<'_> {
    /// Recomputes sensors (resampling those due when `resample`), goal slots
    /// and signals at the current state and time; `atom_start` gives `t`.
    pub(super) fn refresh(&mut self, atom_start: f64, resample: bool) {
        let m = self.m;
        let l = &m.layout;
        self.env[l.t] = self.time - atom_start;
        self.env[l.time] = self.time;
        let (x, y, th) = m.model.pose_of(&self.env);
        for (i, s) in m.sensors.iter().enumerate() {
            let b = l.sensor_base[i];
            let n = s.value_count();
            let h = &mut self.sensing.holds[i];
            match h.rate {
                None => s.read(&m.world, x, y, th, &mut self.env[b..b + n]),
                Some(rate) => {
                    if resample && self.time >= h.next_k / rate {
                        s.read(&m.world, x, y, th, &mut h.held);
                        h.advance_past(self.time);
                    }
                    self.env[b..b + n].copy_from_slice(&h.held);
                }
            }
        }
        self.goal_and_signals(x, y, th);
    }

    /// The goal identifiers and the signals, in the order given.
    pub(super) fn goal_and_signals(&mut self, x: f64, y: f64, th: f64) {
        let m = self.m;
        if let (Some(g), Some(b)) = (m.goal, m.layout.goal) {
            self.env[b] = g.x;
            self.env[b + 1] = g.y;
            self.env[b + 2] = (g.x - x).hypot(g.y - y);
            self.env[b + 3] = wrap((g.y - y).atan2(g.x - x) - th);
        }
        for (slot, e) in &m.signals {
            self.env[*slot] = e.eval(&self.env);
        }
    }

    /// Polls cancellation, live CIV changes and the wall-clock deadline.
    pub(super) fn poll(&mut self) {
        if self.pending.is_some() {
            return;
        }
        if self.control.is_cancelled() {
            self.pending = Some(Stop {
                level: Level::Mission,
                cause: Cause::Cancelled,
            });
            return;
        }
        for (name, v) in self.control.take_civ() {
            self.civ.set(&name, v);
        }
        if let Some(d) = self.caps.deadline {
            if Instant::now() >= d {
                self.pending = Some(Stop {
                    level: Level::Mission,
                    cause: Cause::Error(
                        "the wall-clock limit of the simulation was reached".into(),
                    ),
                });
            }
        }
    }
}
