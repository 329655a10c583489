//! A sensor log: the readings of some slots (a ring's rays) recorded along
//! the way while partial plans run, as a real robot logs its sonar. A planner
//! that builds a map from everything the robot read turns them into boundary
//! points between partial plans ([`super::Ksm::log_readings`],
//! [`super::Ksm::take_log`]); without a log nothing is recorded.

/// One logged reading: the pose it was taken at and the slots' values.
#[derive(Clone, Debug, PartialEq)]
pub struct LoggedReading {
    /// Pose (x, y, θ) of the robot when it read.
    pub pose: (f64, f64, f64),
    /// The values of the logged slots, in slot order.
    pub values: Vec<f64>,
}

/// Which slots are logged and how often.
#[derive(Clone, Debug)]
pub(super) struct ReadingLog {
    /// First slot and number of slots logged.
    first: usize,
    count: usize,
    /// A reading is logged once the centre moved `spacing` (m) or the heading
    /// turned `turn` (rad) since the last one.
    spacing: f64,
    turn: f64,
    /// Most readings held before the planner takes them (older ones are
    /// dropped first: bounded memory whatever the partial plan's length).
    cap: usize,
    last: Option<(f64, f64, f64)>,
    rows: std::collections::VecDeque<LoggedReading>,
}

impl ReadingLog {
    pub(super) fn new(first: usize, count: usize, spacing: f64, turn: f64, cap: usize) -> Self {
        ReadingLog {
            first,
            count,
            spacing,
            turn,
            cap: cap.max(1),
            last: None,
            rows: Default::default(),
        }
    }

    /// Records the slots of `env` at `pose` when it is far enough from the
    /// last logged pose.
    pub(super) fn offer(&mut self, pose: (f64, f64, f64), env: &[f64]) {
        if let Some(l) = self.last {
            let moved = (pose.0 - l.0).hypot(pose.1 - l.1);
            let turned = crate::angle::wrap(pose.2 - l.2).abs();
            if moved < self.spacing && turned < self.turn {
                return;
            }
        }
        let Some(values) = env.get(self.first..self.first + self.count) else {
            return;
        };
        if self.rows.len() >= self.cap {
            self.rows.pop_front();
        }
        self.rows.push_back(LoggedReading {
            pose,
            values: values.to_vec(),
        });
        self.last = Some(pose);
    }

    pub(super) fn take(&mut self) -> Vec<LoggedReading> {
        self.rows.drain(..).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reading_is_logged_per_spacing_moved_or_turn_turned() {
        let mut log = ReadingLog::new(1, 2, 0.25, 0.1, 100);
        let env = [9.0, 1.0, 2.0, 9.0];
        log.offer((0.0, 0.0, 0.0), &env);
        log.offer((0.1, 0.0, 0.0), &env); // too near
        log.offer((0.3, 0.0, 0.0), &env); // moved 0.3
        log.offer((0.3, 0.0, 0.05), &env); // turned too little
        log.offer((0.3, 0.0, 0.2), &env); // turned 0.2
        let rows = log.take();
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[1].pose, (0.3, 0.0, 0.0));
        assert_eq!(rows[2].values, vec![1.0, 2.0]);
        assert!(log.take().is_empty());
    }

    #[test]
    fn the_log_keeps_the_latest_readings_within_its_cap() {
        let mut log = ReadingLog::new(0, 1, 0.5, 1.0, 2);
        for k in 0..5 {
            log.offer((k as f64, 0.0, 0.0), &[k as f64]);
        }
        let v: Vec<f64> = log.take().iter().map(|r| r.values[0]).collect();
        assert_eq!(v, vec![3.0, 4.0]);
    }
}
