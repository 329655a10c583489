//! `GET /v1/bank?situation=…&layout=…` (docs/bank.md, "Retrieval by
//! situation"): the skills nearest a situation, one page, nearest first.

use super::app::{page_limit, AppResult};
use super::error::ApiError;
use super::AppState;
use mdle_wire::api::{BankQuery, ErrorCode};
use mdle_wire::skill::parse_query;

/// Longest `situation=` value read: the contract's longest string (a ring
/// of a few hundred rays written with short numbers).
const MAX_SITUATION_LEN: usize = mdle_wire::limits::MAX_STRING;

/// The page of `GET /v1/bank` when `situation` or `layout` is given.
pub async fn situation_page(s: &AppState, q: &BankQuery) -> AppResult<Vec<u8>> {
    let bad = |m: String| ApiError::bad_request(ErrorCode::InvalidQuery, m);
    let (Some(value), Some(layout)) = (&q.situation, &q.layout) else {
        return Err(bad(
            "situation and layout are given together (layout=ring:<count>:<max_range>)".into(),
        ));
    };
    if value.len() > MAX_SITUATION_LEN || layout.len() > 200 {
        return Err(bad("situation or layout too long".into()));
    }
    if q.near.is_some() {
        return Err(bad("situation and near are not given together".into()));
    }
    if q.sort.is_some() || q.cursor.is_some() {
        return Err(bad(
            "situation orders by distance in one page: sort and cursor are not allowed with it"
                .into(),
        ));
    }
    let situation = parse_query(layout, value).map_err(bad)?;
    if let Some(t) = q.tolerance {
        if !(t.is_finite() && t > 0.0 && t <= 10.0) {
            return Err(bad(format!("tolerance must be in (0, 10], got {t}")));
        }
    }
    let limit = page_limit(q.limit)?;
    Ok(s.store
        .bank_situation_json(q, &situation, q.tolerance, limit)
        .await?)
}
