//! The robot: its kinetic state machine (eq. (1), `x' = f(x) + G(x) u`),
//! the radius of its disk and its limited-range sensors.

use super::scope::check_name;
use super::{Errors, MAX_COORD, MAX_RING_COUNT};
use crate::expr::{Expr, Scope};
use crate::model::{Dynamics, Model};
use crate::sensors::{Sensor, SensorKind};
use mdle_wire::doc::{ModelDoc, ModelName, RobotDoc, SensorDoc};

/// The robot's model and sensors. Without a model (`None`: unknown name or
/// invalid custom model) nothing else of a mission can be checked.
pub(super) fn robot(errs: &mut Errors, doc: &RobotDoc) -> (Option<Model>, Vec<Sensor>) {
    let model = build_model(errs, "robot.model", &doc.model);
    errs.range("robot.radius", doc.radius, 0.0, MAX_COORD, false);
    let sensors = build_sensors(errs, "robot", doc);
    (model, sensors)
}

/// The kinetic state machine a model document names (`unicycle`, `point2d`)
/// or defines (state names including `x` and `y`, drift f, one column of G per
/// input), its expressions compiled against the state.
pub(super) fn build_model(errs: &mut Errors, path: &str, doc: &ModelDoc) -> Option<Model> {
    match doc {
        ModelDoc::Named(n) => match ModelName::parse(n) {
            Some(name) => Some(Model::builtin(name)),
            None => {
                errs.push(
                    path,
                    format!(
                        "unknown model `{n}` (expected `unicycle`, `point2d` or a custom model object)"
                    ),
                );
                None
            }
        },
        ModelDoc::Custom(c) => {
            let before = errs.0.len();
            let mut scope = Scope::new();
            for (i, s) in c.state.iter().enumerate() {
                let p = format!("{path}.state[{i}]");
                if check_name(errs, &p, s, "state") && scope.slot(s).is_some() {
                    errs.push(p, format!("state `{s}` is named twice"));
                }
                scope.add(s);
            }
            let find = |n: &str| c.state.iter().position(|s| s == n);
            let (ix, iy, it) = (find("x"), find("y"), find("theta"));
            if ix.is_none() || iy.is_none() {
                errs.push(format!("{path}.state"), "a model must name `x` and `y`");
            }
            if c.inputs.is_empty() {
                errs.push(format!("{path}.inputs"), "a model needs at least one input");
            }
            for (i, s) in c.inputs.iter().enumerate() {
                check_name(errs, &format!("{path}.inputs[{i}]"), s, "input");
            }
            let n = c.state.len();
            let f = c.f.as_ref().map(|f| {
                if f.len() != n {
                    errs.push(
                        format!("{path}.f"),
                        format!("needs one expression per state ({n}), got {}", f.len()),
                    );
                }
                f.iter()
                    .enumerate()
                    .filter_map(|(k, e)| errs.compile(&format!("{path}.f[{k}]"), e, &scope))
                    .collect::<Vec<_>>()
            });
            if c.g.len() != c.inputs.len() {
                errs.push(
                    format!("{path}.g"),
                    format!(
                        "needs one vector field per input ({}), got {}",
                        c.inputs.len(),
                        c.g.len()
                    ),
                );
            }
            let g: Vec<Vec<Expr>> =
                c.g.iter()
                    .enumerate()
                    .map(|(i, gi)| {
                        if gi.len() != n {
                            errs.push(
                                format!("{path}.g[{i}]"),
                                format!("needs one expression per state ({n}), got {}", gi.len()),
                            );
                        }
                        gi.iter()
                            .enumerate()
                            .filter_map(|(k, e)| {
                                errs.compile(&format!("{path}.g[{i}][{k}]"), e, &scope)
                            })
                            .collect()
                    })
                    .collect();
            if errs.0.len() > before {
                return None;
            }
            let key = format!(
                "custom:{}",
                fnv_hex(&serde_json::to_string(c).unwrap_or_default())
            );
            Some(Model {
                key,
                state: c.state.clone(),
                inputs: c.inputs.clone(),
                pose: (ix?, iy?, it),
                dynamics: Dynamics::Custom { f, g },
            })
        }
    }
}

/// A short stable digest (FNV-1a, 64 bit) as hex.
pub fn fnv_hex(s: &str) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// The robot's limited-range sensors, each with a valid name, range and rate.
fn build_sensors(errs: &mut Errors, path: &str, robot: &RobotDoc) -> Vec<Sensor> {
    let mut out: Vec<Sensor> = Vec::new();
    for (i, s) in robot.sensors.iter().enumerate() {
        let p = format!("{path}.sensors[{i}]");
        let name = s.name();
        if !check_name(errs, &format!("{p}.name"), name, "sensor") {
            continue;
        }
        let (kind, max_range, rate) = match s {
            SensorDoc::Range {
                angle,
                max_range,
                rate,
                ..
            } => {
                errs.finite(&format!("{p}.angle"), *angle);
                (SensorKind::Range { angle: *angle }, *max_range, *rate)
            }
            SensorDoc::Ring {
                count,
                max_range,
                rate,
                ..
            } => {
                if *count == 0 || *count > MAX_RING_COUNT {
                    errs.push(
                        format!("{p}.count"),
                        format!("must be in [1, {MAX_RING_COUNT}], got {count}"),
                    );
                }
                (SensorKind::Ring { count: *count }, *max_range, *rate)
            }
            SensorDoc::Proximity {
                max_range, rate, ..
            } => (SensorKind::Proximity, *max_range, *rate),
        };
        errs.range(&format!("{p}.max_range"), max_range, 0.0, MAX_COORD, true);
        if let Some(r) = rate {
            errs.range(&format!("{p}.rate"), r, 0.0, 1000.0, true);
        }
        out.push(Sensor {
            name: name.to_string(),
            kind,
            max_range,
            rate,
        });
    }
    out
}
