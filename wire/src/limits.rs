//! Every limit of the contract, in one place. Validation, `mdle-server run`,
//! the service and `openapi.yaml` all state these numbers (a test reads the
//! OpenAPI file and compares); `docs/limits.md` explains them to users.

// ----- documents -----------------------------------------------------------

/// Largest magnitude of any number in a document.
pub const MAX_ABS_NUMBER: f64 = 1e9;
/// Longest string in a document (names, expressions, descriptions), bytes.
pub const MAX_STRING: usize = 4096;
/// Longest array in a document (obstacles, atoms, partial plans, ...).
pub const MAX_ITEMS: usize = 10_000;
/// Most components of a start state (and of a custom model's state).
pub const MAX_STATE: usize = 32;
/// Largest magnitude of a coordinate (obstacles, start, goal, waypoints).
pub const MAX_COORD: f64 = 1e7;
/// Most obstacles in one world.
pub const MAX_OBSTACLES: usize = 100_000;
/// Most rays of one ring sensor.
pub const MAX_RING_COUNT: usize = 360;
/// Longest expression source, bytes.
pub const MAX_EXPR_LEN: usize = 10_000;
/// Deepest nesting of an expression (each parenthesised group, call, unary
/// operator and exponent counts one level).
pub const MAX_EXPR_DEPTH: usize = 64;
/// Largest timer T (of an atom, behavior or partial plan), β, τ, sample
/// interval, start time or scheduled CIV instant, s.
pub const MAX_TIMER: f64 = 1e6;

// ----- one simulation ------------------------------------------------------

/// Smallest integration step `dt`, s.
pub const MIN_DT: f64 = 1e-6;
/// Largest integration step `dt`, s.
pub const MAX_DT: f64 = 1.0;
/// `max_time` when a mission does not give one, s.
pub const DEFAULT_MAX_TIME: f64 = 10_000.0;
/// Largest `max_time`, s of simulated time.
pub const MAX_TIME: f64 = 100_000.0;
/// Most integration steps of one mission: a horizon `min(max_time, Σ T^p)`
/// needing more steps of `dt` is refused at validation.
pub const MAX_STEPS: u64 = 20_000_000;
/// Most events kept in a result (further ones still count in the measures).
pub const MAX_EVENTS: usize = 50_000;
/// Most trajectory samples kept in a result (periodic ones are thinned).
pub const MAX_SAMPLES: usize = 20_000;
/// Wall-clock budget of one simulation by default, s (configurable).
pub const DEFAULT_MISSION_DEADLINE_S: u64 = 60;
/// Missions that may wait for a worker before submissions get 503 `queue_full`.
pub const DEFAULT_QUEUE_CAPACITY: usize = 64;

// ----- HTTP ----------------------------------------------------------------

/// Largest request body, bytes (413 beyond).
pub const BODY_LIMIT: usize = 4 * 1024 * 1024;
/// Items per page of a listing when `limit` is not given.
pub const DEFAULT_PAGE: u32 = 50;
/// Largest `limit` of a listing.
pub const MAX_PAGE: u32 = 500;

// ----- bank export and import (docs/bank.md) -------------------------------

/// Longest line of a bank import (one entry), bytes.
pub const MAX_IMPORT_LINE: usize = BODY_LIMIT;
/// Most lines of one bank import (the header included).
pub const MAX_IMPORT_LINES: usize = 1_000_000;
/// Most refused lines an import report lists (all are counted).
pub const MAX_IMPORT_ERRORS_LISTED: usize = 1000;
// ----- results and reads ---------------------------------------------------

/// Largest stored result of one mission (its execution as JSON, events
/// included), bytes: beyond, the latest events are dropped and then the
/// trajectory thinned, and the `message` says so.
pub const MAX_RESULT_BYTES: usize = 8 * 1024 * 1024;
/// Bank-log decisions (and the entries they name) inlined in a mission's
/// result; the rest are read by pages from `/v1/missions/{id}/bank_log`.
pub const BANK_LOG_IN_RESULT: u32 = 100;
/// Mission results (`GET /v1/missions/{id}`, its events, its SVG) assembled at
/// once; further reads wait for one to finish.
pub const CONCURRENT_RESULT_READS: usize = 4;
/// Node events a running mission keeps for late subscribers of its event stream.
pub const SSE_BACKLOG: usize = 4096;

// ----- serving (defaults; each has a flag and an environment variable) -----

/// Time until a response starts, s (503 `timeout` beyond).
pub const DEFAULT_REQUEST_TIMEOUT_S: u64 = 60;
/// Longest wait of `?wait=true`, s (then 202).
pub const DEFAULT_WAIT_TIMEOUT_S: u64 = 30;
/// Requests in flight before new ones are shed (503 `overloaded`).
pub const DEFAULT_MAX_IN_FLIGHT: usize = 512;
/// Open connections served at once (503 `too_many_connections` beyond).
pub const DEFAULT_MAX_CONNECTIONS: usize = 1024;
/// Time to receive a complete request head, s.
pub const DEFAULT_HEADER_TIMEOUT_S: u64 = 10;
/// A connection with nothing running and no byte moved this long is closed, s.
pub const DEFAULT_IDLE_TIMEOUT_S: u64 = 60;
/// Time to receive a complete request body, s (408 `body_timeout` beyond).
pub const DEFAULT_BODY_TIMEOUT_S: u64 = 30;
/// How long a mission's end is retried when it cannot be stored (a full
/// disk), s; then the mission is marked `failed` as soon as a write succeeds.
pub const DEFAULT_FINISH_RETRY_S: u64 = 60;

/// How long a replica's lease on a running mission lasts unless renewed
/// (every third of it), seconds: a killed replica's missions run again on
/// another this long after its last renewal.
pub const DEFAULT_LEASE_S: u64 = 10;

// ----- the behavior bank ---------------------------------------------------

/// Default `bank.min_displacement`: a promoted node moved its robot by at
/// least this much (net or along its path, length units), or turned it by
/// [`DEFAULT_MIN_TURN`]. One hundredth of the unit: a centimetre for a robot
/// measured in metres, below what any of its sensors or goals resolves.
pub const DEFAULT_MIN_DISPLACEMENT: f64 = 0.01;
/// Default `bank.min_turn`, rad (about 0.6°).
pub const DEFAULT_MIN_TURN: f64 = 0.01;
/// Default `bank.group_displacement`: entries of one structure whose effects'
/// `(dx, dy)` lie within this distance (and whose `dtheta` within
/// [`DEFAULT_GROUP_TURN`]) form one near-duplicate group. A tenth of a metre
/// for a 1 m robot: two such skills end where the same obstacle-free disk
/// serves them both.
pub const DEFAULT_GROUP_DISPLACEMENT: f64 = 0.1;
/// Default `bank.group_turn`, rad (about 3°).
pub const DEFAULT_GROUP_TURN: f64 = 0.05;

/// Largest bound of a skill library (bank option `library`, `--skill-library`).
pub const MAX_SKILL_LIBRARY: u32 = 100_000;
/// Default bound of a skill library per model and sensor layout
/// (docs/bank.md, "A bounded library").
pub const DEFAULT_SKILL_LIBRARY: u32 = 200;
