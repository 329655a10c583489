//! Client method of `GET /v1/bank?situation=` (docs/bank.md, "Retrieval by situation").

use super::{Client, Result};
use mdle_wire::api::{BankEntry, BankQuery};
use mdle_wire::skill::{query_value, Situation};

impl Client {
    /// `GET /v1/bank?situation=…&layout=…` (with `model`, a `tolerance`, a
    /// `limit`): the retrievable skills whose situation is nearest, nearest
    /// first (one page).
    pub async fn bank_situation(
        &self,
        model: Option<&str>,
        situation: &Situation,
        tolerance: Option<f64>,
        limit: Option<u32>,
    ) -> Result<Vec<BankEntry>> {
        let q = BankQuery {
            model: model.map(str::to_string),
            situation: Some(query_value(situation)),
            layout: Some(situation.layout.clone()),
            tolerance,
            limit,
            ..Default::default()
        };
        Ok(self.bank(&q).await?.items)
    }
}
