//! Client method of `DELETE /v1/missions/{id}` (docs/limits.md, "Storage").

use super::{Client, Result};
use reqwest::Method;

impl Client {
    /// `DELETE /v1/missions/{id}`: deletes an ended mission's result (its
    /// bank entries stay). A 404 for an unknown id, 410 `gone` when it was
    /// deleted before, 409 `still_running` while it is queued or running.
    pub async fn delete_mission(&self, id: i64) -> Result<()> {
        self.send(self.request(Method::DELETE, &format!("/v1/missions/{id}")))
            .await?;
        Ok(())
    }
}
