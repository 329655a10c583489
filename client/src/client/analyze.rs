//! Client method of `POST /v1/models/analyze` (docs/controllability.md).

use super::{Client, Result};
use mdle_wire::analyze::{Analysis, AnalyzeRequest};
use reqwest::Method;

impl Client {
    /// `POST /v1/models/analyze`: the rank of a model's control Lie algebra, its
    /// simple alphabet (Prop. 6.4.1) and, with an alphabet, the rank its atoms reach.
    pub async fn analyze_model(&self, req: &AnalyzeRequest) -> Result<Analysis> {
        self.json(self.request(Method::POST, "/v1/models/analyze").json(req))
            .await
    }
}
