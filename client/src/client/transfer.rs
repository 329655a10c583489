//! Client methods for the paper's notation and for moving a bank between
//! servers (docs/notation.md, docs/bank.md "Export and import").

use super::{Client, Result, Submitted};
use mdle_wire::notation::MEDIA_TYPE;
use reqwest::Method;

impl Client {
    /// `GET /v1/bank/{id}` with `Accept: text/x-mdle`: the entry's program in the notation.
    pub async fn bank_entry_notation(&self, id: i64) -> Result<String> {
        self.text(
            self.request(Method::GET, &format!("/v1/bank/{id}/notation"))
                .header(reqwest::header::ACCEPT, MEDIA_TYPE),
        )
        .await
    }

    /// `POST /v1/missions` with a body in the notation (`Content-Type: text/x-mdle`).
    pub async fn submit_text(&self, text: &str, wait: bool) -> Result<Submitted> {
        let mut r = self
            .request(Method::POST, "/v1/missions")
            .header(reqwest::header::CONTENT_TYPE, MEDIA_TYPE)
            .body(text.to_string());
        if wait {
            r = r.query(&[("wait", "true")]);
        }
        self.submitted(r).await
    }

    /// `POST /v1/alphabets` with a body in the notation.
    pub async fn create_alphabet_text(&self, text: &str) -> Result<mdle_wire::api::StoredAlphabet> {
        self.json(
            self.request(Method::POST, "/v1/alphabets")
                .header(reqwest::header::CONTENT_TYPE, MEDIA_TYPE)
                .body(text.to_string()),
        )
        .await
    }
}

impl Client {
    /// `GET /v1/bank/export`: the bank as JSON Lines, chunk by chunk as the
    /// server streams it (never the whole bank in memory).
    pub async fn bank_export(
        &self,
        query: &mdle_wire::transfer::ExportQuery,
    ) -> Result<futures::stream::BoxStream<'static, Result<Vec<u8>>>> {
        use futures::StreamExt;
        let resp = self
            .send(self.request(Method::GET, "/v1/bank/export").query(query))
            .await?;
        Ok(resp
            .bytes_stream()
            .map(|c| c.map(|b| b.to_vec()).map_err(super::Error::from))
            .boxed())
    }

    /// `POST /v1/bank/import` of a JSON Lines stream (as `bank_export` writes
    /// it), sent as it is read; the server answers once every line is applied.
    pub async fn bank_import<S>(&self, body: S) -> Result<mdle_wire::transfer::ImportReport>
    where
        S: futures::Stream<Item = std::io::Result<Vec<u8>>> + Send + Sync + 'static,
    {
        self.json(
            self.request(Method::POST, "/v1/bank/import")
                .header(
                    reqwest::header::CONTENT_TYPE,
                    mdle_wire::transfer::MEDIA_TYPE,
                )
                .body(reqwest::Body::wrap_stream(body)),
        )
        .await
    }
}
