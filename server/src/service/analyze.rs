//! `POST /v1/models/analyze` (docs/controllability.md): which alphabets can
//! steer a model (§6.4, Prop. 6.4.1). The use-case ([`analyze`], for the routes
//! and the pages alike) and its route; the mathematics is the engine's
//! (`mdle_engine::lie`, `mdle_engine::document::analyze`).

use super::app::AppResult;
use super::error::ApiError;
use super::extract::AppJson;
use crate::engine::{bounds, document};
use axum::Json;
use mdle_wire::analyze::{Analysis, AnalyzeRequest};
use mdle_wire::doc::AlphabetDoc;

/// The rank of a model's control Lie algebra, its simple alphabet and, with an
/// alphabet, the rank its atoms reach; computed on the blocking pool.
pub async fn analyze(req: AnalyzeRequest) -> AppResult<Analysis> {
    let problems = bounds::check_analyze(&req);
    if !problems.is_empty() {
        return Err(ApiError::invalid_all(problems));
    }
    tokio::task::spawn_blocking(move || document::analyze(&req))
        .await
        .map_err(|e| ApiError::Internal(format!("analysis task: {e}")))?
        .map_err(ApiError::from)
}

/// Why an alphabet being stored cannot steer its model (`warning` of the 201),
/// computed on the blocking pool; None when it can or cannot be analysed.
pub async fn steering_warning(doc: &AlphabetDoc) -> Option<String> {
    let doc = doc.clone();
    tokio::task::spawn_blocking(move || document::steering_warning(&doc))
        .await
        .ok()
        .flatten()
}

/// `POST /v1/models/analyze`: 200 with the analysis, 422 naming the field.
pub async fn analyze_model(AppJson(req): AppJson<AnalyzeRequest>) -> AppResult<Json<Analysis>> {
    Ok(Json(analyze(req).await?))
}
