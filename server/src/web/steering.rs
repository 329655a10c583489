//! The steering section of an alphabet's page (§6.4, Prop. 6.4.1;
//! docs/controllability.md): the rank of the model's control Lie algebra and
//! its brackets, beside the rank the alphabet's own atoms reach.

use crate::service::analyze::analyze;
use maud::{html, Markup};
use mdle_wire::analyze::AnalyzeRequest;
use mdle_wire::doc::AlphabetDoc;

/// The section, from `POST /v1/models/analyze`'s use-case over the sample states.
pub async fn section(doc: &AlphabetDoc) -> Markup {
    let req = AnalyzeRequest {
        model: doc.model.clone(),
        at: None,
        alphabet: Some(doc.clone()),
    };
    let body = match analyze(req).await {
        Ok(a) => {
            let model = match a.controllable {
                Some(true) => "controllable (Chow's theorem)",
                Some(false) => "not controllable",
                None => "accessibility rank (the model has drift)",
            };
            let atoms = match a.alphabet_steers {
                Some(true) => "they steer the model",
                Some(false) => "they cannot steer the model to every state",
                None => "not decided with drift",
            };
            html! {
                dl.facts {
                    dt { "Model" } dd { "rank " (a.rank) " of " (a.dimension) ", " (model) ": " code { (a.brackets.join(", ")) } }
                    @if let Some(r) = a.alphabet_rank {
                        dt { "Atoms" } dd { "rank " (r) " of " (a.dimension) ", " (atoms) ": " code { (a.alphabet_brackets.clone().unwrap_or_default().join(", ")) } }
                    }
                }
            }
        }
        Err(e) => html! { p { "Not analysed: " (e.to_string()) } },
    };
    html! {
        h2 { "Steering (§6.4)" }
        (body)
    }
}
