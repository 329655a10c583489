//! The integrator of eq. (2): fixed-step RK4 that lands exactly on every
//! breakpoint (timer expiries, sensor sample instants, scheduled CIV changes,
//! the horizon) and locates every interrupt instant inside the step by
//! bisection to [`LOCATE_TOL`], ending the atom at the first instant where a
//! condition has flipped.

use super::conditions::Rows;
use super::{AtomFrame, Cause, Frames, Ksm, Level, Stop};
use crate::geometry::Point;

/// Interrupt instants are located to this many seconds: a tenth of the 1e-9 s
/// the semantics promise (docs/semantics.md), so that the located instant is
/// within 1e-9 s of the true one with room for rounding.
pub const LOCATE_TOL: f64 = 1e-10;

/// Progress is reported to the observer every this many steps.
const PROGRESS_EVERY: u32 = 256;
/// Cancellation, live CIV changes and the deadline are polled every this many
/// steps (a live CIV change lands at most this many steps late).
const POLL_EVERY: u32 = 16;

/// RK4 scratch: the stages, the step's start, the stage state and the input.
pub(super) struct Rk4 {
    k: [Vec<f64>; 4],
    pub(super) x0: Vec<f64>,
    xs: Vec<f64>,
    u: Vec<f64>,
}

#[derive(Clone, Copy)]
enum Buf {
    X0,
    Xs,
}

impl Rk4 {
    pub(super) fn new(dim: usize, inputs: usize) -> Rk4 {
        Rk4 {
            k: std::array::from_fn(|_| vec![0.0; dim]),
            x0: vec![0.0; dim],
            xs: vec![0.0; dim],
            u: vec![0.0; inputs],
        }
    }
}

impl Ksm<'_> {
    /// `x' = f(x) + G(x)(α∘U)` at (`t`, `which`) into stage `out`.
    fn derivative(&mut self, a: &AtomFrame, t: f64, which: Buf, out: usize) {
        let m = self.m;
        let n = m.model.dim();
        {
            let src: &[f64] = match which {
                Buf::Xs => &self.rk.xs,
                Buf::X0 => &self.rk.x0,
            };
            self.env[..n].copy_from_slice(src);
        }
        let l = &m.layout;
        self.env[l.t] = t - a.start;
        self.env[l.time] = t;
        if a.needs_sensors || a.needs_signals {
            let (x, y, th) = m.model.pose_of(&self.env);
            if a.needs_sensors {
                for (i, s) in m.sensors.iter().enumerate() {
                    if s.rate.is_none() {
                        let b = l.sensor_base[i];
                        let c = s.value_count();
                        s.read(&m.world, x, y, th, &mut self.env[b..b + c]);
                    }
                }
            }
            self.goal_and_signals(x, y, th);
        }
        let atom = &a.sa.atom;
        match &atom.constant_u {
            Some(cu) => {
                for (i, (c, al)) in cu.iter().zip(&a.sa.alpha).enumerate() {
                    self.rk.u[i] = c * al;
                }
            }
            None => {
                for (i, (e, al)) in atom.u.iter().zip(&a.sa.alpha).enumerate() {
                    self.rk.u[i] = e.eval(&self.env) * al;
                }
            }
        }
        let (k, env, u) = (&mut self.rk.k[out], &self.env, &self.rk.u);
        m.model.derivative(env, u, k);
    }

    /// One RK4 step of size `h` from (`t0`, `x0`); the result is left in the
    /// state slots of the evaluation vector.
    fn rk4(&mut self, a: &AtomFrame, t0: f64, h: f64) {
        let n = self.m.model.dim();
        self.derivative(a, t0, Buf::X0, 0);
        for i in 0..n {
            self.rk.xs[i] = self.rk.x0[i] + 0.5 * h * self.rk.k[0][i];
        }
        self.derivative(a, t0 + 0.5 * h, Buf::Xs, 1);
        for i in 0..n {
            self.rk.xs[i] = self.rk.x0[i] + 0.5 * h * self.rk.k[1][i];
        }
        self.derivative(a, t0 + 0.5 * h, Buf::Xs, 2);
        for i in 0..n {
            self.rk.xs[i] = self.rk.x0[i] + h * self.rk.k[2][i];
        }
        self.derivative(a, t0 + h, Buf::Xs, 3);
        let Rk4 { k, x0, .. } = &self.rk;
        for (i, x) in self.env[..n].iter_mut().enumerate() {
            *x = x0[i] + h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
        }
    }

    /// The next instant the integrator must land on exactly.
    fn next_breakpoint(&self, f: &Frames) -> f64 {
        let mut bp = self.end_time;
        let mut take = |v: f64| {
            if v > self.time && v < bp {
                bp = v;
            }
        };
        if let Some(a) = &f.a {
            take(a.deadline);
        }
        if let Some(b) = &f.b {
            take(b.deadline);
        }
        if let Some(pp) = &f.pp {
            take(pp.deadline);
        }
        for h in &self.sensing.holds {
            take(h.next_sample());
        }
        if let Some(at) = self.civ.next_change(self.m) {
            take(at);
        }
        bp
    }

    /// Integrates the current atom until a condition fails; returns that stop.
    pub(super) fn integrate(&mut self, f: &Frames) -> Stop {
        let m = self.m;
        let n = m.model.dim();
        let dt = m.dt;
        let a = f.a.as_ref().expect("integrate runs inside an atom");
        let a_start = a.start;
        loop {
            self.steps += 1;
            if self.steps > self.caps.max_steps {
                self.pending = Some(Stop {
                    level: Level::Mission,
                    cause: Cause::Error(format!(
                        "the server's cap of {} integration steps was reached",
                        self.caps.max_steps
                    )),
                });
            }
            self.polls = self.polls.wrapping_add(1);
            if self.polls.is_multiple_of(POLL_EVERY) {
                self.poll();
            }
            if self.polls.is_multiple_of(PROGRESS_EVERY) {
                let (t, st) = (self.time, self.env[..n].to_vec());
                self.observer.on_progress(t, &st, &a.sa.atom.name);
            }
            if let Some(p) = &self.pending {
                return p.clone();
            }
            let bp = self.next_breakpoint(f);
            let remaining = bp - self.time;
            let (h, snap) = if remaining <= dt * (1.0 + 1e-6) {
                (remaining, true)
            } else {
                (dt, false)
            };
            let t0 = self.time;
            self.rk.x0.copy_from_slice(&self.env[..n]);
            let (x0p, y0p, _) = m.model.pose_of(&self.rk.x0);
            let chord_from = Point::new(x0p, y0p);
            self.rk4(a, t0, h);
            if !self.env[..n].iter().all(|v| v.is_finite()) {
                self.env[..n].copy_from_slice(&self.rk.x0);
                self.refresh(a_start, false);
                let stop = Stop {
                    level: Level::Mission,
                    cause: Cause::Error(format!(
                        "the state became non-finite in the step after t = {t0} (atom `{}`): the last finite state is kept",
                        a.sa.atom.name
                    )),
                };
                self.pending = Some(stop.clone());
                return stop;
            }
            let t_end = if snap { bp } else { t0 + h };
            self.time = t_end;
            // Sampled sensors due at t_end take their new reading there; the
            // continuous conditions are first judged with the held samples.
            let resample_due = self.sensing.due_by(t_end);
            self.refresh(a_start, !resample_due);
            let mut fails = self
                .first_failing(f, Some(chord_from), Rows::Located)
                .is_some();
            let mut located = false;
            if fails {
                located = self.locate(a, f, t0, h, chord_from);
                if !located {
                    self.rk4(a, t0, h);
                    self.time = t_end;
                }
            }
            if !located {
                self.time = t_end;
                let civ_due = self.civ.next_change(m).is_some_and(|at| at <= t_end);
                self.civ.apply_schedule(m, t_end);
                if resample_due || fails || civ_due {
                    self.refresh(a_start, true);
                    fails = fails
                        || self
                            .first_failing(f, Some(chord_from), Rows::Located)
                            .is_some();
                }
            }
            let (x, y, _) = self.pose();
            self.rec.distance += (x - x0p).hypot(y - y0p);
            self.log_step();
            if self.time >= self.rec.next_traj {
                self.sample(false);
            }
            let rows = if fails { Rows::All } else { Rows::Landed };
            if let Some(s) = self.first_failing(f, Some(chord_from), rows) {
                return s;
            }
        }
    }

    /// Bisects (t0, t0 + h] for the first instant where a located condition
    /// fails; leaves the state there and returns true when it lies inside
    /// the step, false when it is the step's end.
    fn locate(&mut self, a: &AtomFrame, f: &Frames, t0: f64, h: f64, chord_from: Point) -> bool {
        let a_start = a.start;
        let (mut lo, mut hi) = (0.0f64, h);
        while hi - lo > LOCATE_TOL {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            self.rk4(a, t0, mid);
            self.time = t0 + mid;
            self.refresh(a_start, false);
            if self
                .first_failing(f, Some(chord_from), Rows::Located)
                .is_some()
            {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        if hi < h {
            self.rk4(a, t0, hi);
            self.time = t0 + hi;
            self.refresh(a_start, false);
            return true;
        }
        false
    }
}
