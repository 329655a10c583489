//! The language of §6.2: atoms, alphabets, scaled atoms, behaviors, partial
//! plans and plans, as validated domain types (built by [`super::document`]).

use super::expr::Expr;
use mdle_wire::doc::{AtomDoc, BehaviorDoc, ExprSrc, GoalDoc, PartialPlanDoc, ScaledAtomDoc};
use std::sync::Arc;

/// An atom σ = (U, ξ^a, T^a) (§6.2), compiled against the mission's scope.
#[derive(Clone, Debug)]
pub struct Atom {
    /// Unique name within its alphabet.
    pub name: String,
    /// The control law U, one expression per model input.
    pub u: Vec<Expr>,
    /// The run-while condition ξ^a (active low: the atom is inhibited when false).
    pub xi: Expr,
    /// The nominal timer T^a > 0.
    pub t: f64,
    /// The definition as written, kept for bank bodies.
    pub doc: AtomDoc,
    /// Whether U or ξ^a reads `t` (then consecutive executions must not be merged).
    pub uses_t: bool,
    /// U with every component constant (open loop), evaluated once.
    pub constant_u: Option<Vec<f64>>,
}

/// A scaled atom (α, β)σ (Def. 6.2.1): runs α∘U for at most β T^a.
#[derive(Clone, Debug)]
pub struct ScaledAtom {
    /// The atom.
    pub atom: Arc<Atom>,
    /// Componentwise input scaling.
    pub alpha: Vec<f64>,
    /// Timer scaling.
    pub beta: f64,
}

impl ScaledAtom {
    /// The scaled timer β T^a.
    pub fn timer(&self) -> f64 {
        self.beta * self.atom.t
    }

    /// Back to the document form.
    pub fn to_doc(&self) -> ScaledAtomDoc {
        ScaledAtomDoc {
            atom: self.atom.name.clone(),
            alpha: Some(self.alpha.clone()),
            beta: Some(self.beta),
        }
    }
}

/// A behavior π (Def. 6.2.5): a word of scaled atoms with ξ^b and T^b.
#[derive(Clone, Debug)]
pub struct Behavior {
    /// Name; also its key in the control interrupt vector.
    pub name: String,
    /// The word, as written.
    pub word: Vec<ScaledAtom>,
    /// ξ^b (ANDed with the CIV entry at run time).
    pub xi: Expr,
    /// T^b.
    pub timer: f64,
    /// Whether T^b was written (a defaulted T^b, the sum of the atoms' timers,
    /// can never expire before the word runs out, so it is not armed).
    pub timer_armed: bool,
    /// `(σ1 σ2)*`.
    pub repeat: bool,
    /// A scaled atom standing for a behavior: ξ^b = ξ^a, T^b = β T^a, and its
    /// interrupts count as level 0.
    pub atomic: bool,
    /// The bank entry it came from, if any.
    pub bank: Option<i64>,
}

impl Behavior {
    /// |π|: the number of scaled atoms in the word as written (Def. 6.2.6).
    pub fn length(&self) -> usize {
        self.word.len()
    }

    /// Back to the document form.
    pub fn to_doc(&self) -> BehaviorDoc {
        BehaviorDoc {
            name: self.name.clone(),
            description: None,
            atoms: self.word.iter().map(ScaledAtom::to_doc).collect(),
            xi: expr_doc(&self.xi),
            t: Some(self.timer),
            repeat: self.repeat,
        }
    }
}

/// A goal disk: reached when the robot's centre enters it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Radius.
    pub radius: f64,
}

impl Goal {
    /// Whether the point is inside the disk.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (x - self.x).hypot(y - self.y) <= self.radius
    }

    /// The document form.
    pub fn to_doc(&self) -> GoalDoc {
        GoalDoc {
            x: self.x,
            y: self.y,
            radius: self.radius,
        }
    }
}

/// A partial plan Γ^p (§6.2.1): behaviors with ξ^p, T^p and an optional goal.
#[derive(Clone, Debug)]
pub struct PartialPlan {
    /// Name.
    pub name: String,
    /// Its behaviors in order.
    pub behaviors: Vec<Behavior>,
    /// ξ^p.
    pub xi: Expr,
    /// T^p.
    pub timer: f64,
    /// Whether T^p was written (see [`Behavior::timer_armed`]).
    pub timer_armed: bool,
    /// Whether the behaviors repeat.
    pub repeat: bool,
    /// Ends the partial plan, reason `goal`, when entered.
    pub goal: Option<Goal>,
    /// The bank entry it came from, if any.
    pub bank: Option<i64>,
}

impl PartialPlan {
    /// |Γ^p| = Σ |π| over its behaviors as written.
    pub fn length(&self) -> usize {
        self.behaviors.iter().map(Behavior::length).sum()
    }

    /// Back to the document form (atomic behaviors written out as behaviors).
    pub fn to_doc(&self) -> PartialPlanDoc {
        use mdle_wire::doc::BehaviorItem;
        PartialPlanDoc {
            name: self.name.clone(),
            description: None,
            behaviors: self
                .behaviors
                .iter()
                .map(|b| {
                    if b.atomic {
                        BehaviorItem::Atomic(b.word[0].to_doc())
                    } else {
                        BehaviorItem::Behavior(b.to_doc())
                    }
                })
                .collect(),
            xi: expr_doc(&self.xi),
            t: Some(self.timer),
            repeat: self.repeat,
            goal: self.goal.map(|g| g.to_doc()),
        }
    }
}

/// An alphabet Σ (Def. 6.2.2): independent atoms over one model.
#[derive(Clone, Debug)]
pub struct Alphabet {
    /// Name.
    pub name: String,
    /// The atoms.
    pub atoms: Vec<Arc<Atom>>,
    /// Allowed range of every α component.
    pub alpha_range: Option<(f64, f64)>,
}

impl Alphabet {
    /// The atom of that name.
    pub fn atom(&self, name: &str) -> Option<&Arc<Atom>> {
        self.atoms.iter().find(|a| a.name == name)
    }
}

/// `None` for the default `true`, otherwise the source text.
fn expr_doc(e: &Expr) -> Option<ExprSrc> {
    match e.as_constant() {
        Some(v) if v != 0.0 && !v.is_nan() => None,
        _ => Some(ExprSrc::Text(e.source().to_string())),
    }
}
