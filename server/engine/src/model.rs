//! Kinetic state machines, eq. (1): `x' = f(x) + Σ_i g_i(x) u_i`.
//!
//! The unicycle (eq. 4) and the planar point are built in and evaluated
//! natively; any other control-affine system is given as expressions for the
//! drift `f` and the input vector fields `g_i`.

use super::expr::Expr;
use mdle_wire::doc::ModelName;

/// Which dynamics a model uses.
#[derive(Clone, Debug)]
pub enum Dynamics {
    /// Eq. (4): `x' = v cos θ, y' = v sin θ, θ' = ω`; state `[x, y, theta]`, inputs `[v, omega]`.
    Unicycle,
    /// `x' = vx, y' = vy`; state `[x, y]`, inputs `[vx, vy]`.
    Point2d,
    /// A custom control-affine model; expressions read the state slots.
    Custom {
        /// Drift, one expression per state (None: zero drift).
        f: Option<Vec<Expr>>,
        /// `g[i][k]`: component k of the vector field of input i.
        g: Vec<Vec<Expr>>,
    },
}

/// A kinetic state machine's continuous part: state and input names and the
/// vector fields.
#[derive(Clone, Debug)]
pub struct Model {
    /// Canonical name: `unicycle`, `point2d` or `custom:<digest>`.
    pub key: String,
    /// State names, in slot order (slots 0..n of the evaluation vector).
    pub state: Vec<String>,
    /// Input names, one per control-law component.
    pub inputs: Vec<String>,
    /// Index of `x`, `y` and (if present) `theta` in the state.
    pub pose: (usize, usize, Option<usize>),
    /// The vector fields.
    pub dynamics: Dynamics,
}

impl Model {
    /// The built-in model of a name.
    pub fn builtin(name: ModelName) -> Model {
        match name {
            ModelName::Unicycle => Model::unicycle(),
            ModelName::Point2d => Model::point2d(),
        }
    }

    /// Whether it is the built-in model `name`.
    pub fn is(&self, name: ModelName) -> bool {
        self.key == name.as_str()
    }

    /// The unicycle of eq. (4).
    pub fn unicycle() -> Model {
        Model {
            key: ModelName::Unicycle.as_str().into(),
            state: vec!["x".into(), "y".into(), "theta".into()],
            inputs: vec!["v".into(), "omega".into()],
            pose: ModelName::Unicycle.pose(),
            dynamics: Dynamics::Unicycle,
        }
    }

    /// The planar point with velocity inputs.
    pub fn point2d() -> Model {
        Model {
            key: ModelName::Point2d.as_str().into(),
            state: vec!["x".into(), "y".into()],
            inputs: vec!["vx".into(), "vy".into()],
            pose: ModelName::Point2d.pose(),
            dynamics: Dynamics::Point2d,
        }
    }

    /// Number of states.
    pub fn dim(&self) -> usize {
        self.state.len()
    }

    /// Whether the model is drift-free (`f = 0`), as the PNMR retrace needs
    /// (Remark 6.5.2).
    pub fn drift_free(&self) -> bool {
        match &self.dynamics {
            Dynamics::Custom { f: Some(f), .. } => f.iter().all(|e| e.as_constant() == Some(0.0)),
            _ => true,
        }
    }

    /// The pose `(x, y, theta)` of a state (theta = 0 when the model has none).
    pub fn pose_of(&self, state: &[f64]) -> (f64, f64, f64) {
        let (ix, iy, it) = self.pose;
        (state[ix], state[iy], it.map_or(0.0, |i| state[i]))
    }

    /// Writes `x' = f(x) + G(x) u` into `dx`. `env` is the full evaluation
    /// vector whose first `dim()` slots hold the state (custom models read it).
    pub fn derivative(&self, env: &[f64], u: &[f64], dx: &mut [f64]) {
        match &self.dynamics {
            Dynamics::Unicycle => {
                let th = env[2];
                let (s, c) = th.sin_cos();
                dx[0] = u[0] * c;
                dx[1] = u[0] * s;
                dx[2] = u[1];
            }
            Dynamics::Point2d => {
                dx[0] = u[0];
                dx[1] = u[1];
            }
            Dynamics::Custom { f, g } => {
                let n = dx.len();
                for k in 0..n {
                    dx[k] = match f {
                        Some(f) => f[k].eval(env),
                        None => 0.0,
                    };
                }
                for (i, gi) in g.iter().enumerate() {
                    let ui = u[i];
                    if ui != 0.0 {
                        for k in 0..n {
                            dx[k] += gi[k].eval(env) * ui;
                        }
                    }
                }
            }
        }
    }
}
