//! A route-recording builder around [`axum::Router`]: every route given to it
//! goes into the router and into its table of `(method, path)`, so the table
//! is what the router serves, not a list kept beside it. The test that keeps
//! `openapi.yaml` equal to the router reads that table.

use axum::handler::Handler;
use axum::http::Method;
use axum::routing::{on, MethodFilter};
use axum::Router;

/// A router and the `(method, path)` of every route it was given, in order;
/// methods are upper case (`GET`), paths are axum's, which are OpenAPI's
/// (`/v1/missions/{id}`).
#[derive(Debug)]
pub struct Routes<S = ()> {
    router: Router<S>,
    table: Vec<(&'static str, &'static str)>,
}

impl<S> Default for Routes<S>
where
    S: Clone + Send + Sync + 'static,
{
    fn default() -> Self {
        Routes {
            router: Router::new(),
            table: Vec::new(),
        }
    }
}

impl<S> Routes<S>
where
    S: Clone + Send + Sync + 'static,
{
    /// No route yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Routes `method path` to `handler` and records it.
    ///
    /// # Panics
    /// As [`Router::route`]: on an invalid path or a method routed twice on a
    /// path; also on a method that axum cannot filter on.
    pub fn route<H, T>(mut self, method: Method, path: &'static str, handler: H) -> Self
    where
        H: Handler<T, S>,
        T: 'static,
    {
        let filter = MethodFilter::try_from(method.clone())
            .unwrap_or_else(|e| panic!("{method} {path}: {e}"));
        self.router = self.router.route(path, on(filter, handler));
        let method = match method {
            Method::GET => "GET",
            Method::POST => "POST",
            Method::PUT => "PUT",
            Method::PATCH => "PATCH",
            Method::DELETE => "DELETE",
            Method::HEAD => "HEAD",
            Method::OPTIONS => "OPTIONS",
            Method::TRACE => "TRACE",
            Method::CONNECT => "CONNECT",
            other => panic!("{other} {path}: not a standard method"),
        };
        self.table.push((method, path));
        self
    }

    /// `GET path`.
    pub fn get<H, T>(self, path: &'static str, handler: H) -> Self
    where
        H: Handler<T, S>,
        T: 'static,
    {
        self.route(Method::GET, path, handler)
    }

    /// `POST path`.
    pub fn post<H, T>(self, path: &'static str, handler: H) -> Self
    where
        H: Handler<T, S>,
        T: 'static,
    {
        self.route(Method::POST, path, handler)
    }

    /// Every route given so far, as `(method, path)`, in order.
    pub fn table(&self) -> &[(&'static str, &'static str)] {
        &self.table
    }

    /// The router (add fallbacks and layers to it, not routes: a route added
    /// past this point would be missing from the table).
    pub fn into_router(self) -> Router<S> {
        self.router
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::body::Body;
    use axum::http::{Request, StatusCode};
    use tower::ServiceExt;

    async fn status(router: &Router, method: Method, path: &str) -> StatusCode {
        let req = Request::builder()
            .method(method)
            .uri(path)
            .body(Body::empty())
            .unwrap();
        router.clone().oneshot(req).await.unwrap().status()
    }

    /// The table lists exactly what the router serves: two methods on one
    /// path are merged, anything else is not routed.
    #[tokio::test]
    async fn the_table_is_what_the_router_serves() {
        let routes = Routes::new()
            .get("/a", || async { "get a" })
            .post("/a", || async { "post a" })
            .route(Method::DELETE, "/b/{id}", || async { "delete b" });
        assert_eq!(
            routes.table(),
            [("GET", "/a"), ("POST", "/a"), ("DELETE", "/b/{id}")]
        );
        let router = routes.into_router();
        assert_eq!(status(&router, Method::GET, "/a").await, StatusCode::OK);
        assert_eq!(status(&router, Method::POST, "/a").await, StatusCode::OK);
        assert_eq!(
            status(&router, Method::DELETE, "/b/1").await,
            StatusCode::OK
        );
        assert_eq!(
            status(&router, Method::PUT, "/a").await,
            StatusCode::METHOD_NOT_ALLOWED
        );
        assert_eq!(
            status(&router, Method::GET, "/b/1").await,
            StatusCode::METHOD_NOT_ALLOWED
        );
        assert_eq!(
            status(&router, Method::GET, "/c").await,
            StatusCode::NOT_FOUND
        );
    }
}
