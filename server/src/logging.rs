//! Log output of `mdle-server` (docs/http.md, "Operations"): text or one JSON
//! object per line, no ANSI colour unless stderr is a terminal, every field
//! value cut to [`MAX_FIELD`] characters (sqlx's slow-statement warnings carry
//! the whole SQL text, which a batched insert makes megabytes long).

use std::fmt;
use std::io::IsTerminal;
use tracing::field::{Field, Visit};
use tracing::{Event, Subscriber};
use tracing_subscriber::field::RecordFields;
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::time::{FormatTime, SystemTime};
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields, FormattedFields};
use tracing_subscriber::registry::LookupSpan;

/// Longest field value written, characters; longer ones end with `…(N bytes)`.
pub const MAX_FIELD: usize = 512;

/// `--log-format`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// `2026-12-15T15:00:00.000Z  INFO request{request_id=… method=GET route=/healthz}: mdle::access: request status=200 …`
    Text,
    /// One JSON object per line: `timestamp`, `level`, `target`, the span fields, the event fields.
    Json,
}

/// Installs the global subscriber on stderr; `filter` is an `EnvFilter` directive.
pub fn init(format: LogFormat, filter: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(filter));
    let ansi = std::io::stderr().is_terminal();
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(ansi);
    let _ = match format {
        LogFormat::Text => builder.fmt_fields(CutFields { json: false }).try_init(),
        LogFormat::Json => builder
            .fmt_fields(CutFields { json: true })
            .event_format(JsonLines)
            .try_init(),
    };
}

/// Cuts `v` to [`MAX_FIELD`] characters.
pub fn cut(v: &str) -> std::borrow::Cow<'_, str> {
    match v.char_indices().nth(MAX_FIELD) {
        None => v.into(),
        Some((at, _)) => format!("{}…({} bytes)", &v[..at], v.len()).into(),
    }
}

/// Field formatting: `key=value` (text) or `"key":value` (JSON fragments,
/// comma-separated), every value cut by [`cut`].
#[derive(Clone, Copy, Debug)]
pub struct CutFields {
    json: bool,
}

impl<'w> FormatFields<'w> for CutFields {
    fn format_fields<R: RecordFields>(&self, writer: Writer<'w>, fields: R) -> fmt::Result {
        let mut v = FieldWriter {
            writer,
            json: self.json,
            first: true,
            result: Ok(()),
        };
        fields.record(&mut v);
        v.result
    }

    /// Fields recorded on a span after it began (the access log's `key`):
    /// appended after a `,` in JSON (the default appends after a space).
    fn add_fields(
        &self,
        current: &'w mut FormattedFields<Self>,
        fields: &tracing::span::Record<'_>,
    ) -> fmt::Result {
        if !current.fields.is_empty() {
            current.fields.push(if self.json { ',' } else { ' ' });
        }
        self.format_fields(current.as_writer(), fields)
    }
}

struct FieldWriter<'w> {
    writer: Writer<'w>,
    json: bool,
    first: bool,
    result: fmt::Result,
}

impl FieldWriter<'_> {
    fn write(&mut self, name: &str, value: &str, quoted: bool) {
        if self.result.is_err() {
            return;
        }
        let value = cut(value);
        let sep = if self.first {
            ""
        } else if self.json {
            ","
        } else {
            " "
        };
        self.first = false;
        self.result = if self.json {
            let v = if quoted {
                serde_json::to_string(&*value).unwrap_or_default()
            } else {
                value.into_owned()
            };
            write!(
                self.writer,
                "{sep}{}:{v}",
                serde_json::to_string(name).unwrap_or_default()
            )
        } else if name == "message" {
            write!(self.writer, "{sep}{value}")
        } else {
            write!(self.writer, "{sep}{name}={value}")
        };
    }
}

impl Visit for FieldWriter<'_> {
    fn record_str(&mut self, field: &Field, value: &str) {
        self.write(field.name(), value, true);
    }
    fn record_i64(&mut self, field: &Field, value: i64) {
        self.write(field.name(), &value.to_string(), false);
    }
    fn record_u64(&mut self, field: &Field, value: u64) {
        self.write(field.name(), &value.to_string(), false);
    }
    fn record_bool(&mut self, field: &Field, value: bool) {
        self.write(field.name(), &value.to_string(), false);
    }
    fn record_f64(&mut self, field: &Field, value: f64) {
        if value.is_finite() {
            self.write(field.name(), &value.to_string(), false);
        } else {
            self.write(field.name(), &value.to_string(), true);
        }
    }
    fn record_debug(&mut self, field: &Field, value: &dyn fmt::Debug) {
        self.write(field.name(), &format!("{value:?}"), true);
    }
}

/// One JSON object per event: `timestamp`, `level`, `target`, then the fields
/// of the enclosing spans (outermost first; `request_id`, `method`, `route`
/// of a request), then the event's (`message` among them).
#[derive(Clone, Copy, Debug)]
pub struct JsonLines;

impl<S, N> FormatEvent<S, N> for JsonLines
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut writer: Writer<'_>,
        event: &Event<'_>,
    ) -> fmt::Result {
        let mut ts = String::new();
        SystemTime.format_time(&mut Writer::new(&mut ts))?;
        let meta = event.metadata();
        write!(
            writer,
            "{{\"timestamp\":{},\"level\":\"{}\",\"target\":{}",
            serde_json::to_string(&ts).unwrap_or_default(),
            meta.level(),
            serde_json::to_string(meta.target()).unwrap_or_default()
        )?;
        if let Some(scope) = ctx.event_scope() {
            for span in scope.from_root() {
                let ext = span.extensions();
                if let Some(fields) = ext.get::<FormattedFields<N>>() {
                    if !fields.is_empty() {
                        write!(writer, ",{}", fields.fields)?;
                    }
                }
            }
        }
        let mut body = String::new();
        ctx.format_fields(Writer::new(&mut body), event)?;
        if !body.is_empty() {
            write!(writer, ",{body}")?;
        }
        writeln!(writer, "}}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_values_are_cut_with_their_size() {
        assert_eq!(cut("short"), "short");
        let sql = "INSERT INTO t VALUES (?, ?), ".repeat(1000);
        let c = cut(&sql);
        assert_eq!(
            c.chars().count(),
            MAX_FIELD + format!("…({} bytes)", sql.len()).chars().count()
        );
        assert!(c.ends_with(&format!("…({} bytes)", sql.len())));
    }
}
