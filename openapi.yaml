# The HTTP contract of the MDLe behavior bank (OpenAPI 3.0.3). Served at /openapi.yaml.
openapi: 3.0.3
info:
  title: MDLe behavior bank
  version: 0.1.0
  description: 'Runs MDLe programs (Manikonda, Krishnaprasad, Hendler) as simulated missions and keeps the behaviors that
    worked (docs/). Errors are `{"error": {"code", "message", "details"}}`; lists are `{"items", "next"}`. Request
    bodies are limited to 4 MiB; every number of an input document to ±1e9, strings to 4096 bytes, arrays to 10 000 items.
    With MDLE_TOKEN set, writes need `Authorization: Bearer <token>` (the scheme name in any case): that token,
    the bootstrap admin key, or an API key made at `/v1/keys` with the scope the route needs (`read`, `submit`,
    `admin`; 401 `unauthorized` for a missing, malformed, unknown or revoked one, 403 `forbidden` for a key without
    the scope or on another key''s mission, 429 `key_queue_full` over a key''s share of the queue). With `--private`
    every `/v1` GET and `/metrics` need a `read` key too; `/healthz`, `/readyz` and `/openapi.yaml` stay public. A stored mission
    result is at most 8 MiB of JSON; a result inlines the first 100 decisions of its bank log. Every answer carries
    `x-request-id` (the client''s, or a new one); answers are compressed (gzip, br) when `Accept-Encoding` asks;
    CORS is off unless origins are configured. Serving limits (defaults, each a flag and an environment variable):
    60 s until a response starts, 30 s for `?wait=true`, 30 s for a request body (408), 10 s for a request head,
    60 s idle, 1024 open connections (503 `too_many_connections`), 512 requests in flight. The same server also serves HTML pages for people
    at `/` (bank, missions, worlds, alphabets, submit); they are not part of this API.'
servers:
- url: http://127.0.0.1:8080
paths:
  /healthz:
    get:
      operationId: health
      summary: Liveness and queue state
      responses:
        '200':
          description: OK
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
              example:
                status: ok
                version: 0.1.0
                queued: 0
                queue_capacity: 64
                workers: 2
                database: ok
                database_kind: sqlite
                replica: 5f0c1a9e3b7d2c41
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
  /readyz:
    get:
      operationId: ready
      summary: Readiness (the database answers, not shutting down, the queue has room)
      responses:
        '200':
          description: Ready.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Readiness'
              example:
                status: ready
                reasons: []
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          description: Not ready; `reasons` says why.
          headers:
            Retry-After:
              description: Seconds to wait.
              schema:
                type: integer
          content:
            application/json:
              schema:
                oneOf:
                - $ref: '#/components/schemas/Readiness'
                - $ref: '#/components/schemas/Error'
  /metrics:
    get:
      operationId: metrics
      summary: Counters in the Prometheus text format (requests by route and status with latency histograms, missions
        by status and outcome, queue, workers, simulated steps, bank entries by kind, decisions by reason)
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: Prometheus text format 0.0.4.
          content:
            text/plain:
              schema:
                type: string
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /openapi.yaml:
    get:
      operationId: openapi
      summary: This document
      description: "Always this YAML text (`Content-Type: application/yaml`), whatever `Accept` asks."
      responses:
        '200':
          description: OpenAPI 3.0.3, as YAML text.
          content:
            application/yaml:
              schema:
                type: string
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/alphabets:
    post:
      operationId: createAlphabet
      summary: Store an alphabet
      responses:
        '403':
          $ref: '#/components/responses/Forbidden'
        '201':
          description: Stored.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StoredAlphabet'
              example:
                id: 1
                name: wander
                document:
                  name: wander
                  model: unicycle
                  atoms:
                  - name: forward
                    u:
                    - 1
                    - 0
                    xi: range > 10
                    t: 1
                  - name: turn
                    u:
                    - 0
                    - 1
                    xi: 'true'
                    t: 1
                created_at: '2026-01-01T00:00:00.000Z'
          headers:
            Location:
              schema:
                type: string
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '408':
          $ref: '#/components/responses/BodyTimeout'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '500':
          $ref: '#/components/responses/Internal'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
        '503':
          $ref: '#/components/responses/Unavailable'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/Alphabet'
          text/x-mdle:
            schema:
              type: string
              description: The alphabet in the paper's notation (docs/notation.md).
      security:
      - bearer: []
      - {}
    get:
      operationId: listAlphabets
      summary: List alphabets (id order)
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: OK
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StoredAlphabetPage'
              example:
                items:
                - id: 1
                  name: wander
                  document:
                    name: wander
                    model: unicycle
                    atoms:
                    - name: forward
                      u:
                      - 1
                      - 0
                      xi: range > 10
                      t: 1
                    - name: turn
                      u:
                      - 0
                      - 1
                      xi: 'true'
                      t: 1
                  created_at: '2026-01-01T00:00:00.000Z'
                next: null
        '400':
          $ref: '#/components/responses/BadRequest'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: limit
        in: query
        required: false
        description: Page size (default 50).
        schema:
          type: integer
          minimum: 1
          maximum: 500
          default: 50
      - name: cursor
        in: query
        required: false
        description: The `next` of the previous page (opaque).
        schema:
          type: string
          maxLength: 200
          pattern: ^(i-?[0-9]+|t[-+.eE0-9]+:-?[0-9]+)$
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/alphabets/{id}:
    get:
      operationId: getAlphabet
      summary: One alphabet
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: OK
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StoredAlphabet'
              example:
                id: 1
                name: wander
                document:
                  name: wander
                  model: unicycle
                  atoms:
                  - name: forward
                    u:
                    - 1
                    - 0
                    xi: range > 10
                    t: 1
                  - name: turn
                    u:
                    - 0
                    - 1
                    xi: 'true'
                    t: 1
                created_at: '2026-01-01T00:00:00.000Z'
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/worlds:
    post:
      operationId: createWorld
      summary: Store a world
      responses:
        '403':
          $ref: '#/components/responses/Forbidden'
        '201':
          description: Stored.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StoredWorld'
              example:
                id: 1
                name: two-walls
                document:
                  name: two-walls
                  obstacles:
                  - type: segment
                    from:
                    - 200
                    - -400
                    to:
                    - 200
                    - 400
                  - type: circle
                    center:
                    - 50
                    - 60
                    radius: 8
                created_at: '2026-01-01T00:00:00.000Z'
          headers:
            Location:
              schema:
                type: string
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '408':
          $ref: '#/components/responses/BodyTimeout'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '500':
          $ref: '#/components/responses/Internal'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
        '503':
          $ref: '#/components/responses/Unavailable'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/World'
      security:
      - bearer: []
      - {}
    get:
      operationId: listWorlds
      summary: List worlds (id order)
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: OK
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StoredWorldPage'
              example:
                items:
                - id: 1
                  name: two-walls
                  document:
                    name: two-walls
                    obstacles:
                    - type: segment
                      from:
                      - 200
                      - -400
                      to:
                      - 200
                      - 400
                    - type: circle
                      center:
                      - 50
                      - 60
                      radius: 8
                  created_at: '2026-01-01T00:00:00.000Z'
                next: i1
        '400':
          $ref: '#/components/responses/BadRequest'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: limit
        in: query
        required: false
        description: Page size (default 50).
        schema:
          type: integer
          minimum: 1
          maximum: 500
          default: 50
      - name: cursor
        in: query
        required: false
        description: The `next` of the previous page (opaque).
        schema:
          type: string
          maxLength: 200
          pattern: ^(i-?[0-9]+|t[-+.eE0-9]+:-?[0-9]+)$
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/worlds/{id}:
    get:
      operationId: getWorld
      summary: One world
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: OK
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StoredWorld'
              example:
                id: 1
                name: two-walls
                document:
                  name: two-walls
                  obstacles:
                  - type: segment
                    from:
                    - 200
                    - -400
                    to:
                    - 200
                    - 400
                  - type: circle
                    center:
                    - 50
                    - 60
                    radius: 8
                created_at: '2026-01-01T00:00:00.000Z'
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/models/analyze:
    post:
      operationId: analyzeModel
      summary: Which alphabets can steer a model (§6.4, Prop. 6.4.1)
      description: 'The rank of the span of the model''s vector fields and their iterated Lie brackets (up to depth n, computed exactly), at `at` or the least over eight sample states; whether the model is controllable (Chow''s theorem; null with drift); Prop. 6.4.1''s simple alphabet; and with `alphabet`, the rank its atoms reach. See docs/controllability.md. Nothing is stored.'
      responses:
        '403':
          $ref: '#/components/responses/Forbidden'
        '200':
          description: The analysis.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Analysis'
              example:
                dimension: 3
                drift_free: true
                rank: 3
                controllable: true
                brackets:
                - b1
                - b2
                - '[b1,b2]'
                at:
                - 0
                - 0
                - 0
                alphabet:
                  name: simple
                  description: 'Prop. 6.4.1: one atom (U_i, 1, 1) per input, U_i the unit vector'
                  model: unicycle
                  atoms:
                  - name: v
                    u:
                    - 1
                    - 0
                    xi: 'true'
                    t: 1
                  - name: omega
                    u:
                    - 0
                    - 1
                    xi: 'true'
                    t: 1
                message: 'the alphabet''s atoms reach rank 1 of 3 (by forward): they cannot steer the model to every state; the simple alphabet of Prop. 6.4.1 can'
                alphabet_rank: 1
                alphabet_steers: false
                alphabet_brackets:
                - forward
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '408':
          $ref: '#/components/responses/BodyTimeout'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/AnalyzeRequest'
            example:
              model: unicycle
              at:
              - 0
              - 0
              - 0
              alphabet:
                name: forward-only
                model: unicycle
                atoms:
                - name: forward
                  u:
                  - 1
                  - 0
                  t: 1
      security:
      - bearer: []
      - {}
  /v1/missions:
    post:
      operationId: submitMission
      summary: Submit a mission
      responses:
        '403':
          $ref: '#/components/responses/Forbidden'
        '429':
          $ref: '#/components/responses/KeyQueueFull'
        '200':
          description: 'With `wait=true`: the mission ended; its result.'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MissionResult'
              example:
                id: 1
                name: example-6.2.2-gamma1
                status: succeeded
                outcome: completed
                message: null
                performance:
                  duration: 1.0
                  length: 1
                  tau: 1.0
                  theta: 2.0
                  switches: 1
                  distance: 1.0
                world_id: null
                alphabet_id: null
                created_at: '2026-01-01T00:00:00.000Z'
                started_at: '2026-01-01T00:00:00.100Z'
                finished_at: '2026-01-01T00:00:00.200Z'
                final_state:
                - 1
                - 0
                - 0
                final_time: 1.0
                events:
                - kind: atom
                  name: forward
                  path:
                  - 0
                  - 0
                  - 0
                  - 0
                  pp_pass: 0
                  start: 0.0
                  end: 1.0
                  reason: timer
                  level: null
                  alpha:
                  - 1
                  - 1
                  beta: 1
                trajectory:
                - - 0
                  - 0
                  - 0
                  - 0
                - - 1
                  - 1
                  - 0
                  - 0
                planner: null
                promoted: []
                bank_log:
                - id: 1
                  mission_id: 1
                  kind: behavior
                  name: forward
                  path:
                  - 0
                  - 0
                  - 0
                  reason: promoted
                  message: ran to its end with only level-0 interrupts
                  entry_id: 1
                  created_at: '2026-01-01T00:00:01.000Z'
                bank_log_next: null
                bank_summary:
                  promoted: 1
                document:
                  name: small
                  world:
                    name: empty
                    obstacles: []
                  robot:
                    model: unicycle
                    radius: 0
                    sensors: []
                  start:
                  - 0
                  - 0
                  - 0
                  alphabet:
                    name: a
                    model: unicycle
                    atoms:
                    - name: forward
                      u:
                      - 1
                      - 0
                      xi: 'true'
                      t: 1
                  plan:
                  - name: p
                    behaviors:
                    - atom: forward
                  tau: 1
                  dt: 0.01
                  max_time: 10
                  bank: append
        '202':
          description: Validated, stored and queued.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MissionRecord'
              example:
                id: 1
                name: example-6.2.2-gamma1
                status: queued
                outcome: null
                message: null
                performance: null
                world_id: null
                alphabet_id: null
                created_at: '2026-01-01T00:00:00.000Z'
                started_at: null
                finished_at: null
          headers:
            Location:
              schema:
                type: string
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          $ref: '#/components/responses/Conflict'
        '408':
          $ref: '#/components/responses/BodyTimeout'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '500':
          $ref: '#/components/responses/Internal'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
        '503':
          $ref: '#/components/responses/Unavailable'
      description: 'Validates the document (422 with field paths), resolves `world_id`, `alphabet_id` and `{"bank": id}` (422
        naming the field if unknown), stores it and only then answers. A full queue answers 503 with Retry-After and stores
        nothing.'
      parameters:
      - name: wait
        in: query
        required: false
        description: Answer 200 with the result once the mission ended (up to 30 s; then 202).
        schema:
          type: boolean
          default: false
      - name: Idempotency-Key
        in: header
        required: false
        description: A retry with the same key returns the first submission (409 if the document differs).
        schema:
          type: string
          minLength: 1
          maxLength: 200
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/Mission'
          text/x-mdle:
            schema:
              type: string
              description: The mission in the paper's notation (docs/notation.md); a syntax error is a 400 `malformed_mdle` with its line and column, validation errors are 422 with the field path as for JSON.
      security:
      - bearer: []
      - {}
    get:
      operationId: listMissions
      summary: List missions, newest first
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: OK
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MissionRecordPage'
              example:
                items:
                - id: 1
                  name: example-6.2.2-gamma1
                  status: queued
                  outcome: null
                  message: null
                  performance: null
                  world_id: null
                  alphabet_id: null
                  created_at: '2026-01-01T00:00:00.000Z'
                  started_at: null
                  finished_at: null
                next: null
        '400':
          $ref: '#/components/responses/BadRequest'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: status
        in: query
        required: false
        schema:
          $ref: '#/components/schemas/MissionStatus'
      - name: limit
        in: query
        required: false
        description: Page size (default 50).
        schema:
          type: integer
          minimum: 1
          maximum: 500
          default: 50
      - name: cursor
        in: query
        required: false
        description: The `next` of the previous page (opaque).
        schema:
          type: string
          maxLength: 200
          pattern: ^(i-?[0-9]+|t[-+.eE0-9]+:-?[0-9]+)$
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/missions/{id}:
    get:
      operationId: getMission
      summary: One mission with its result
      description: A finished mission has an `ETag`; `If-None-Match` with it answers 304. `Cache-Control` is
        `no-cache` for a finished mission (its promoted entries' counters may still change) and `no-store` for one
        that has not ended.
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: OK
          headers:
            ETag:
              description: Entity tag of a finished mission's answer.
              schema:
                type: string
            Cache-Control:
              description: '`no-cache` (finished) or `no-store`.'
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MissionResult'
              example:
                id: 1
                name: example-6.2.2-gamma1
                status: succeeded
                outcome: completed
                message: null
                performance:
                  duration: 1.0
                  length: 1
                  tau: 1.0
                  theta: 2.0
                  switches: 1
                  distance: 1.0
                world_id: null
                alphabet_id: null
                created_at: '2026-01-01T00:00:00.000Z'
                started_at: '2026-01-01T00:00:00.100Z'
                finished_at: '2026-01-01T00:00:00.200Z'
                final_state:
                - 1
                - 0
                - 0
                final_time: 1.0
                events:
                - kind: atom
                  name: forward
                  path:
                  - 0
                  - 0
                  - 0
                  - 0
                  pp_pass: 0
                  start: 0.0
                  end: 1.0
                  reason: timer
                  level: null
                  alpha:
                  - 1
                  - 1
                  beta: 1
                trajectory:
                - - 0
                  - 0
                  - 0
                  - 0
                - - 1
                  - 1
                  - 0
                  - 0
                planner: null
                promoted: []
                bank_log:
                - id: 1
                  mission_id: 1
                  kind: behavior
                  name: forward
                  path:
                  - 0
                  - 0
                  - 0
                  reason: promoted
                  message: ran to its end with only level-0 interrupts
                  entry_id: 1
                  created_at: '2026-01-01T00:00:01.000Z'
                bank_log_next: null
                bank_summary:
                  promoted: 1
                document:
                  name: small
                  world:
                    name: empty
                    obstacles: []
                  robot:
                    model: unicycle
                    radius: 0
                    sensors: []
                  start:
                  - 0
                  - 0
                  - 0
                  alphabet:
                    name: a
                    model: unicycle
                    atoms:
                    - name: forward
                      u:
                      - 1
                      - 0
                      xi: 'true'
                      t: 1
                  plan:
                  - name: p
                    behaviors:
                    - atom: forward
                  tau: 1
                  dt: 0.01
                  max_time: 10
                  bank: append
        '304':
          description: Not modified (`If-None-Match` named the current `ETag`).
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '410':
          $ref: '#/components/responses/Gone'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      - name: include
        in: query
        required: false
        description: 'Comma-separated parts to send among `events`, `trajectory`, `planner`, `promoted`, `bank_log`
          (default: all; `include=` alone sends none of them).'
        schema:
          type: string
          maxLength: 64
          pattern: '^((events|trajectory|planner|promoted|bank_log)(,(events|trajectory|planner|promoted|bank_log))*)?$'
      - name: If-None-Match
        in: header
        required: false
        schema:
          type: string
      security:
      - bearer: []
      - pageCookie: []
      - {}
    delete:
      operationId: deleteMission
      summary: Delete an ended mission
      description: Removes the mission's result, its events, trajectory and planner report (docs/limits.md, "Storage").
        The bank entries it promoted, their bank log lines and replays stay, and their `source_mission` still names
        it; reading the mission (its result, events or picture) answers 410 `gone` from then on. A queued or running
        mission is not deleted (409 `still_running`; cancel it first). Needs an `admin` key (or the bootstrap
        token) when a token is configured.
      responses:
        '204':
          description: Deleted.
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          description: The mission is queued or running.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
              example:
                error:
                  code: still_running
                  message: 'mission 3 has not ended: cancel it first, then delete it'
                  details: null
        '410':
          $ref: '#/components/responses/Gone'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      security:
      - bearer: []
      - {}
  /v1/missions/{id}/bank_log:
    get:
      operationId: missionBankLog
      summary: The bank log of a mission, by pages, in decision order
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: OK
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BankLogPage'
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      - name: limit
        in: query
        required: false
        description: Page size, default 50.
        schema:
          type: integer
          minimum: 1
          maximum: 500
      - name: cursor
        in: query
        required: false
        schema:
          type: string
          maxLength: 200
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/missions/{id}/events:
    get:
      operationId: missionEvents
      summary: Server-Sent Events of a mission
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: '`status`, `progress` ({time, state, max_time, atom: the atom running now, machine: the machine it is of in a mission with `machines`}) and `node` (an Event) events while it runs, then `result`
            (a MissionResult) and `end`; an ended mission replays its stored events. Every event has an `id:`, the
            number of the last node event sent (nodes are numbered from 1 in the order they ended): a late subscriber
            first gets the nodes already ended (the last 4096), `Last-Event-ID: k` resumes after node k, `gap`
            ({from, to}) names nodes no longer kept. When the server shuts down a running mission''s stream ends
            with `shutdown` ({message}); the mission runs again after a restart.'
          content:
            text/event-stream:
              schema:
                type: object
                description: One Server-Sent Event; `data` is JSON.
                required:
                - event
                - data
                properties:
                  event:
                    type: string
                    enum:
                    - status
                    - progress
                    - node
                    - result
                    - end
                    - error
                    - gap
                    - shutdown
                  data:
                    type: string
                  id:
                    type: string
                  retry:
                    type: integer
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '410':
          $ref: '#/components/responses/Gone'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      - name: Last-Event-ID
        in: header
        required: false
        description: Resume after this node number (anything else is read as 0).
        schema:
          type: string
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/missions/{id}/civ:
    post:
      operationId: missionCiv
      summary: Set a control interrupt vector entry of a running mission
      responses:
        '403':
          $ref: '#/components/responses/Forbidden'
        '202':
          description: Applied at the current simulated time. A behavior the mission does not have is a 422 on
            `behavior` (planner missions, whose behaviors are generated, take any name).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MissionRecord'
              example:
                id: 1
                name: example-6.2.2-gamma1
                status: running
                outcome: null
                message: null
                performance: null
                world_id: null
                alphabet_id: null
                created_at: '2026-01-01T00:00:00.000Z'
                started_at: null
                finished_at: null
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
        '408':
          $ref: '#/components/responses/BodyTimeout'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '500':
          $ref: '#/components/responses/Internal'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CivRequest'
      security:
      - bearer: []
      - {}
  /v1/missions/{id}/cancel:
    post:
      operationId: cancelMission
      summary: Cancel a queued or running mission
      responses:
        '403':
          $ref: '#/components/responses/Forbidden'
        '202':
          description: '`cancelled` (it was queued) or `cancelling` (its worker stops it and it ends `cancelled`).'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CancelAnswer'
              example:
                id: 1
                status: cancelling
                message: its worker stops it at the next step; it ends `cancelled`
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
        '500':
          $ref: '#/components/responses/Internal'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      security:
      - bearer: []
      - {}
  /v1/missions/{id}/trajectory.svg:
    get:
      operationId: missionSvg
      summary: Picture of a mission
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: 'An SVG picture (800 px wide): axes with ticks in world units, a legend, start, end and goal labelled,
            heading ticks along the path, interrupt points coloured by level, obstacles and PNMR disks; a path with no
            extent in the plane in an empty world is plotted as state against time.'
          content:
            image/svg+xml:
              schema:
                type: string
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '410':
          $ref: '#/components/responses/Gone'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/bank:
    get:
      operationId: listBank
      summary: Browse the behavior bank
      description: Newest first (default) or lowest Θ first, with a cursor; or, with `near=dx,dy,dtheta`, the entries
        whose effect is nearest, read from an R*Tree of the effects (docs/bank.md); or, with `situation` and
        `layout`, the skills whose situation is nearest, read from an index of situation features.
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: OK
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BankEntryPage'
              example:
                items:
                - id: 1
                  kind: behavior
                  name: forward
                  key: behavior|forward|5,0|38
                  model: unicycle
                  alphabet_id: null
                  world_id: null
                  body:
                    atoms:
                    - name: forward
                      u:
                      - 1
                      - 0
                      xi: range > 10
                      t: 1
                    behavior:
                      name: forward
                      atoms:
                      - atom: forward
                        alpha:
                        - 5
                        - 0
                        beta: 38
                      xi: range > 10
                      t: 38
                  performance:
                    duration: 38.0
                    length: 1
                    tau: 1.0
                    theta: 39.0
                    switches: 1
                    distance: 190.0
                  effect:
                    dx: 190.0
                    dy: 0.0
                    dtheta: 0.0
                  interrupts:
                    level0: 1
                    level1: 0
                  source_mission: 1
                  start_state:
                  - 0
                  - 0
                  - 0
                  start_time: 0.0
                  end_state:
                  - 190
                  - 0
                  - 0
                  times_seen: 1
                  times_used: 0
                  created_at: '2026-01-01T00:00:01.000Z'
                next: null
        '400':
          $ref: '#/components/responses/BadRequest'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: kind
        in: query
        required: false
        schema:
          type: string
          enum:
          - behavior
          - partial_plan
      - name: model
        in: query
        required: false
        schema:
          type: string
          maxLength: 200
      - name: alphabet_id
        in: query
        required: false
        schema:
          type: integer
          format: int64
      - name: world_id
        in: query
        required: false
        schema:
          type: integer
          format: int64
      - name: sort
        in: query
        required: false
        description: '`created_at`: newest first (default); `theta`: lowest Θ first.'
        schema:
          type: string
          enum:
          - created_at
          - theta
      - name: limit
        in: query
        required: false
        description: Page size (default 50).
        schema:
          type: integer
          minimum: 1
          maximum: 500
          default: 50
      - name: cursor
        in: query
        required: false
        description: The `next` of the previous page (opaque). Not with `near`.
        schema:
          type: string
          maxLength: 200
          pattern: ^(i-?[0-9]+|t[-+.eE0-9]+:-?[0-9]+)$
      - name: near
        in: query
        required: false
        description: '`dx,dy,dtheta`: the entries whose effect is nearest this one, nearest first, in one page (`next`
          is null; not with `sort` or `cursor`). The distance is sqrt(Δdx² + Δdy² + Δθ²), Δθ wrapped to [0, π] and
          counted one length unit per radian.'
        schema:
          type: string
          maxLength: 200
          pattern: ^ *[-+.eE0-9]+ *, *[-+.eE0-9]+ *, *[-+.eE0-9]+ *$
        example: 2.5,0,0.3
      - name: situation
        in: query
        required: false
        description: '`goal_bearing,goal_distance,r0,…,r{n-1}` (with `layout`): the skills whose situation is nearest
          this one, nearest first, in one page, retired skills left out (`next` is null; not with `near`, `sort` or
          `cursor`). The distance is rms_k((a_k − b_k)/R) + |Δbearing|/π + 0.25·min(1, |Δgoal_distance|/R),
          readings capped at the range R (docs/bank.md, Retrieval by situation).'
        schema:
          type: string
          maxLength: 4096
        example: 0,12,2.1,2.3,3.0,6,6,6,6,6,6,6,6,6,6,6,3.0,2.3
      - name: layout
        in: query
        required: false
        description: With `situation`, the ring's layout `ring:<count>:<max_range>` (count readings follow the bearing
          and the distance).
        schema:
          type: string
          maxLength: 200
          pattern: ^ring:[0-9]+:[-+.eE0-9]+$
        example: ring:16:6
      - name: tolerance
        in: query
        required: false
        description: 'With `near` or `situation` only: keep the entries whose effect (situation) lies within this distance.'
        schema:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000000000.0
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/bank/export:
    get:
      operationId: exportBank
      summary: Export the bank as JSON Lines
      description: "Streams the bank (the filters of `GET /v1/bank`) in id order, page by page: line 1 is `{\"format\": \"mdle-bank\", \"version\": 1, \"origin\": ID}` (`origin` is this store's identity), every further line one entry (`ExportEntry`) with what a replay needs elsewhere: its replay document (source world, robot, start, its atoms as the alphabet), the stored world and alphabet it refers to. See docs/bank.md, Export and import."
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: JSON Lines, one JSON object a line.
          content:
            application/x-ndjson:
              schema:
                type: string
        '400':
          $ref: '#/components/responses/BadRequest'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: kind
        in: query
        required: false
        schema:
          type: string
          enum:
          - behavior
          - partial_plan
      - name: model
        in: query
        required: false
        schema:
          type: string
          maxLength: 200
      - name: alphabet_id
        in: query
        required: false
        schema:
          type: integer
          format: int64
      - name: world_id
        in: query
        required: false
        schema:
          type: integer
          format: int64
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/bank/import:
    post:
      operationId: importBank
      summary: Import an export of the bank
      description: "Reads a stream written by `GET /v1/bank/export` line by line (lines of at most 4 MiB, at most 1 000 000 lines; the request body limit does not apply). A missing or unknown header line is a 400 and nothing is stored. Every entry line is checked like any document (its shape, its stored world and alphabet, its replay document) and merged by canonical key: a new key is stored with its counts; a known key gains the `times_seen` not yet counted from that origin and takes the imported execution when its Θ is lower; stored worlds and alphabets are matched by content. The import is per line, not all-or-nothing: a refused line is reported with its number (at most 1000 listed, all counted) and changes nothing, the other lines are stored. Importing the same export twice changes nothing the second time. The answer starts once the header is read; its body, the report, comes when every line is applied (so the request timeout does not cut a long import)."
      responses:
        '403':
          $ref: '#/components/responses/Forbidden'
        '200':
          description: What the import did.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ImportReport'
              example:
                version: 1
                lines: 3
                inserted: 1
                merged: 1
                unchanged: 0
                failed: 1
                errors:
                - line: 4
                  path: replay.dt
                  message: must be within [1e-6, 1] s
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      requestBody:
        required: true
        description: The lines of an export; the content type is not checked (`application/x-ndjson` or `text/plain`).
        content:
          application/x-ndjson:
            schema:
              type: string
          text/plain:
            schema:
              type: string
      security:
      - bearer: []
      - {}
  /v1/bank/{id}:
    get:
      operationId: getBankEntry
      summary: One bank entry
      description: "With an `ETag`; `If-None-Match` with it answers 304 (`Cache-Control` is `no-cache`). The entry in the paper's notation is its own operation, `GET /v1/bank/{id}/notation` (this one also answers it to `Accept: text/x-mdle`), so that generated clients read this one as JSON."
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: OK
          headers:
            ETag:
              description: Entity tag of the entry's answer.
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BankEntry'
              example:
                id: 1
                kind: behavior
                name: forward
                key: behavior|forward|5,0|38
                model: unicycle
                alphabet_id: null
                world_id: null
                body:
                  atoms:
                  - name: forward
                    u:
                    - 1
                    - 0
                    xi: range > 10
                    t: 1
                  behavior:
                    name: forward
                    atoms:
                    - atom: forward
                      alpha:
                      - 5
                      - 0
                      beta: 38
                    xi: range > 10
                    t: 38
                performance:
                  duration: 38.0
                  length: 1
                  tau: 1.0
                  theta: 39.0
                  switches: 1
                  distance: 190.0
                effect:
                  dx: 190.0
                  dy: 0.0
                  dtheta: 0.0
                interrupts:
                  level0: 1
                  level1: 0
                source_mission: 1
                start_state:
                - 0
                - 0
                - 0
                start_time: 0.0
                end_state:
                - 190
                - 0
                - 0
                times_seen: 1
                times_used: 0
                created_at: '2026-01-01T00:00:01.000Z'
        '304':
          description: Not modified.
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      - name: If-None-Match
        in: header
        required: false
        schema:
          type: string
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/bank/{id}/notation:
    get:
      operationId: getBankEntryNotation
      summary: One bank entry in the notation
      description: "The entry's body (its atoms, then its behavior or partial plan) in the paper's notation (docs/notation.md), headed by comment lines."
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: OK
          content:
            text/x-mdle:
              schema:
                type: string
              example: |
                # bank entry 1: behavior forward, model unicycle
                atoms
                  forward = ((1, 0), range > 10, 1)
                behavior
                  forward = ((forward, (5, 0), 38), _, 38)
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/bank/{id}/replay:
    post:
      operationId: replayBankEntry
      summary: Replay a bank entry
      responses:
        '403':
          $ref: '#/components/responses/Forbidden'
        '429':
          $ref: '#/components/responses/KeyQueueFull'
        '200':
          description: 'With `wait=true`: the replay ended.'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MissionResult'
              example:
                id: 1
                name: example-6.2.2-gamma1
                status: succeeded
                outcome: completed
                message: null
                performance:
                  duration: 1.0
                  length: 1
                  tau: 1.0
                  theta: 2.0
                  switches: 1
                  distance: 1.0
                world_id: null
                alphabet_id: null
                created_at: '2026-01-01T00:00:00.000Z'
                started_at: '2026-01-01T00:00:00.100Z'
                finished_at: '2026-01-01T00:00:00.200Z'
                final_state:
                - 1
                - 0
                - 0
                final_time: 1.0
                events:
                - kind: atom
                  name: forward
                  path:
                  - 0
                  - 0
                  - 0
                  - 0
                  pp_pass: 0
                  start: 0.0
                  end: 1.0
                  reason: timer
                  level: null
                  alpha:
                  - 1
                  - 1
                  beta: 1
                trajectory:
                - - 0
                  - 0
                  - 0
                  - 0
                - - 1
                  - 1
                  - 0
                  - 0
                planner: null
                promoted: []
                bank_log:
                - id: 1
                  mission_id: 1
                  kind: behavior
                  name: forward
                  path:
                  - 0
                  - 0
                  - 0
                  reason: promoted
                  message: ran to its end with only level-0 interrupts
                  entry_id: 1
                  created_at: '2026-01-01T00:00:01.000Z'
                bank_log_next: null
                bank_summary:
                  promoted: 1
                document:
                  name: small
                  world:
                    name: empty
                    obstacles: []
                  robot:
                    model: unicycle
                    radius: 0
                    sensors: []
                  start:
                  - 0
                  - 0
                  - 0
                  alphabet:
                    name: a
                    model: unicycle
                    atoms:
                    - name: forward
                      u:
                      - 1
                      - 0
                      xi: 'true'
                      t: 1
                  plan:
                  - name: p
                    behaviors:
                    - atom: forward
                  tau: 1
                  dt: 0.01
                  max_time: 10
                  bank: append
        '202':
          description: The replay mission is queued.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MissionRecord'
              example:
                id: 1
                name: example-6.2.2-gamma1
                status: queued
                outcome: null
                message: null
                performance: null
                world_id: null
                alphabet_id: null
                created_at: '2026-01-01T00:00:00.000Z'
                started_at: null
                finished_at: null
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
        '408':
          $ref: '#/components/responses/BodyTimeout'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '500':
          $ref: '#/components/responses/Internal'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
        '503':
          $ref: '#/components/responses/Unavailable'
      description: Submits a mission (bank mode off) that runs the entry from its source start in its source world, or from
        the given start and world.
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      - name: wait
        in: query
        required: false
        description: Answer 200 with the result once the mission ended (up to 30 s; then 202).
        schema:
          type: boolean
          default: false
      requestBody:
        required: false
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ReplayRequest'
        description: 'Optional; default: the entry''s source start state, start time and world.'
      security:
      - bearer: []
      - {}
  /v1/bank/{id}/trajectory.svg:
    get:
      operationId: bankSvg
      summary: Picture of a bank entry's source execution
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '200':
          description: 'An SVG picture of the source execution between the entry''s start and end, framed on it (same
            drawing as the mission picture).'
          content:
            image/svg+xml:
              schema:
                type: string
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      security:
      - bearer: []
      - pageCookie: []
      - {}
  /v1/keys:
    post:
      operationId: createKey
      summary: Make an API key (admin)
      description: The answer holds the key's secret, this once (`Cache-Control` is `no-store`); the server keeps only
        its SHA-256. The name is 1 to 100 characters of text, not unique; at least one scope. Like every write, it
        needs no key on a server run without `--token` (docs/http.md, "Keys and scopes").
      responses:
        '201':
          description: Made.
          headers:
            Location:
              description: /v1/keys/{id}
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CreatedKey'
              example:
                id: 3
                name: ci
                scopes:
                - submit
                created_at: '2026-01-01T00:00:00.000Z'
                secret: mdle_3_0f1e2d3c4b5a69788796a5b4c3d2e1f00f1e2d3c4b5a69788796a5b4c3d2e1f0
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/NewKey'
      security:
      - bearer: []
      - {}
    get:
      operationId: listKeys
      summary: The keys not revoked, in id order (admin; never a secret)
      responses:
        '200':
          description: OK
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ApiKeyPage'
              example:
                items:
                - id: 3
                  name: ci
                  scopes:
                  - submit
                  created_at: '2026-01-01T00:00:00.000Z'
                  last_used_at: '2026-01-01T00:05:00.000Z'
                next: null
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: limit
        in: query
        required: false
        description: Page size (default 50).
        schema:
          type: integer
          minimum: 1
          maximum: 500
          default: 50
      - name: cursor
        in: query
        required: false
        description: The `next` of the previous page.
        schema:
          type: string
          maxLength: 200
      security:
      - bearer: []
      - {}
  /v1/keys/{id}:
    delete:
      operationId: revokeKey
      summary: Revoke an API key at once (admin); the next request with it is 401 on every replica
      responses:
        '204':
          description: Revoked.
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          $ref: '#/components/responses/Unavailable'
      parameters:
      - name: id
        in: path
        required: true
        schema:
          type: integer
          format: int64
          minimum: 1
      security:
      - bearer: []
      - {}
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: The server's token (the bootstrap admin key) or an API key `mdle_<id>_<64 hex digits>`.
    pageCookie:
      type: apiKey
      in: cookie
      name: mdle_key
      description: The key the web pages' sign-in keeps (HttpOnly, SameSite=Strict); read on GETs only.
  schemas:
    Scope:
      type: string
      enum:
      - read
      - submit
      - admin
      description: '`read`: every GET; `submit`: read, plus POST of missions, worlds, alphabets, replays and analyses,
        and cancel and CIV of its own missions; `admin`: everything (the bank import, others'' missions, keys).'
    NewKey:
      type: object
      additionalProperties: false
      required:
      - name
      - scopes
      properties:
        name:
          type: string
          minLength: 1
          maxLength: 100
        scopes:
          type: array
          minItems: 1
          items:
            $ref: '#/components/schemas/Scope'
    ApiKey:
      type: object
      additionalProperties: false
      required:
      - id
      - name
      - scopes
      - created_at
      - last_used_at
      properties:
        id:
          type: integer
          format: int64
        name:
          type: string
        scopes:
          type: array
          items:
            $ref: '#/components/schemas/Scope'
        created_at:
          type: string
          description: RFC 3339
        last_used_at:
          type: string
          nullable: true
          description: RFC 3339, to the minute (written at most once a minute per replica)
    ApiKeyPage:
      type: object
      additionalProperties: false
      required:
      - items
      - next
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/ApiKey'
        next:
          type: string
          nullable: true
    CreatedKey:
      type: object
      additionalProperties: false
      required:
      - id
      - name
      - scopes
      - created_at
      - secret
      properties:
        id:
          type: integer
          format: int64
        name:
          type: string
        scopes:
          type: array
          items:
            $ref: '#/components/schemas/Scope'
        created_at:
          type: string
          description: RFC 3339
        secret:
          type: string
          pattern: ^mdle_[0-9]+_[0-9a-f]{64}$
          description: The bearer secret, shown this once.
    Submitter:
      type: object
      additionalProperties: false
      required:
      - id
      - name
      properties:
        id:
          type: integer
          format: int64
        name:
          type: string
    ImportReport:
      type: object
      required: [version, lines, inserted, merged, unchanged, failed, errors]
      properties:
        version:
          type: integer
        lines:
          type: integer
          description: Entry lines read (the header and blank lines not counted).
        inserted:
          type: integer
        merged:
          type: integer
        unchanged:
          type: integer
        failed:
          type: integer
        errors:
          type: array
          items:
            $ref: '#/components/schemas/ImportError'
        aborted:
          type: string
          description: Set when the import stopped before the end of the stream (an unreadable body, a store failure); the lines counted are applied, importing the file again completes it.
    ImportError:
      type: object
      required: [line, message]
      properties:
        line:
          type: integer
          description: 1-based line number (the header is line 1).
        path:
          type: string
        message:
          type: string
    Num:
      type: number
      minimum: -1000000000.0
      maximum: 1000000000.0
      description: Every number of an input document lies within ±1e9.
    Name:
      type: string
      minLength: 1
      maxLength: 4096
    Text:
      type: string
      maxLength: 4096
    Expr:
      description: 'An expression (docs/expressions.md): a string such as `range > 10`, or a number or boolean literal.'
      oneOf:
      - $ref: '#/components/schemas/Num'
      - type: boolean
      - type: string
        maxLength: 4096
    Point:
      type: array
      items:
        $ref: '#/components/schemas/Num'
      minItems: 2
      maxItems: 2
    Error:
      type: object
      additionalProperties: false
      required:
      - error
      properties:
        error:
          type: object
          additionalProperties: false
          required:
          - code
          - message
          - details
          properties:
            code:
              type: string
              description: 'Machine-readable: malformed_json, invalid_document, unsupported_media_type, payload_too_large,
                not_found, no_route, method_not_allowed, invalid_query, invalid_path, invalid_cursor, invalid_header, unauthorized,
                conflict, not_running, already_finished, still_running, gone, idempotency_mismatch, queue_full, overloaded, timeout, internal,
                forbidden, key_queue_full,
                ...'
            message:
              type: string
            details:
              nullable: true
              description: 'For invalid_document: the list of problems with their field paths; otherwise null.'
              type: array
              items:
                $ref: '#/components/schemas/FieldError'
    FieldError:
      type: object
      additionalProperties: false
      required:
      - path
      - message
      properties:
        path:
          type: string
          description: e.g. `plan[0].behaviors[1].atoms[0].alpha`
        message:
          type: string
    Health:
      type: object
      additionalProperties: false
      required:
      - status
      - version
      - queued
      - queue_capacity
      - workers
      - database
      - database_kind
      - replica
      properties:
        status:
          type: string
          enum:
          - ok
        version:
          type: string
        queued:
          type: integer
          minimum: 0
        queue_capacity:
          type: integer
          minimum: 0
        workers:
          type: integer
          minimum: 0
        database:
          type: string
          enum:
          - ok
        database_kind:
          type: string
          description: The database this replica uses.
          enum:
          - sqlite
          - postgres
        replica:
          type: string
          description: This process's replica id, the owner of its leases on a shared database.
        storage:
          $ref: '#/components/schemas/StorageHealth'
    StorageHealth:
      type: object
      additionalProperties: false
      description: The database's size and what it holds (docs/limits.md, "Storage"); left out when the database does
        not say.
      required:
      - database_bytes
      - free_bytes
      - missions
      - deleted_missions
      - bytes_per_mission
      - retain_days
      - retain_missions
      properties:
        database_bytes:
          type: integer
          minimum: 0
          description: "Size of the database, bytes (SQLite: the file without its WAL; PostgreSQL's pg_database_size)."
        free_bytes:
          type: integer
          minimum: 0
          nullable: true
          description: Free pages inside the SQLite file, bytes (null on PostgreSQL).
        missions:
          type: integer
          minimum: 0
          description: Missions stored (not deleted).
        deleted_missions:
          type: integer
          minimum: 0
          description: Missions deleted; their rows stay for the bank's `source_mission`.
        bytes_per_mission:
          type: integer
          minimum: 0
          description: Used bytes of the database per stored mission, the bank included (0 with none).
        retain_days:
          type: number
          nullable: true
          description: '`--retain-days`, null when off.'
        retain_missions:
          type: integer
          nullable: true
          description: '`--retain-missions`, null when off.'
    Readiness:
      type: object
      additionalProperties: false
      required:
      - status
      - reasons
      properties:
        status:
          type: string
          enum:
          - ready
          - not_ready
        reasons:
          type: array
          maxItems: 3
          items:
            type: string
            enum:
            - database_unavailable
            - shutting_down
            - queue_full
    CancelAnswer:
      type: object
      additionalProperties: false
      required:
      - id
      - status
      - message
      properties:
        id:
          type: integer
          format: int64
        status:
          type: string
          enum:
          - cancelled
          - cancelling
          description: '`cancelled`: it was queued (or had no worker) and is cancelled now; `cancelling`: its worker
            stops it at its next step and it ends `cancelled`.'
        message:
          type: string
    Obstacle:
      oneOf:
      - type: object
        additionalProperties: false
        required:
        - type
        - from
        - to
        properties:
          type:
            type: string
            enum:
            - segment
          from:
            $ref: '#/components/schemas/Point'
          to:
            $ref: '#/components/schemas/Point'
      - type: object
        additionalProperties: false
        required:
        - type
        - center
        - radius
        properties:
          type:
            type: string
            enum:
            - circle
          center:
            $ref: '#/components/schemas/Point'
          radius:
            type: number
            exclusiveMinimum: true
            minimum: 0
            maximum: 1000000000.0
      - type: object
        additionalProperties: false
        required:
        - type
        - points
        properties:
          type:
            type: string
            enum:
            - polygon
          points:
            type: array
            minItems: 3
            maxItems: 10000
            items:
              $ref: '#/components/schemas/Point'
    World:
      type: object
      additionalProperties: false
      required:
      - name
      properties:
        name:
          $ref: '#/components/schemas/Name'
        description:
          $ref: '#/components/schemas/Text'
        obstacles:
          type: array
          maxItems: 10000
          items:
            $ref: '#/components/schemas/Obstacle'
    CustomModel:
      type: object
      additionalProperties: false
      required:
      - state
      - inputs
      - g
      description: x' = f(x) + sum_i g_i(x) u_i; must name x and y.
      properties:
        state:
          type: array
          minItems: 2
          maxItems: 32
          items:
            $ref: '#/components/schemas/Name'
        inputs:
          type: array
          minItems: 1
          maxItems: 32
          items:
            $ref: '#/components/schemas/Name'
        f:
          type: array
          maxItems: 32
          items:
            $ref: '#/components/schemas/Expr'
        g:
          type: array
          maxItems: 32
          items:
            type: array
            maxItems: 32
            items:
              $ref: '#/components/schemas/Expr'
    Model:
      oneOf:
      - type: string
        enum:
        - unicycle
        - point2d
      - $ref: '#/components/schemas/CustomModel'
    Sensor:
      oneOf:
      - type: object
        additionalProperties: false
        required:
        - name
        - type
        - max_range
        properties:
          name:
            $ref: '#/components/schemas/Name'
          type:
            type: string
            enum:
            - range
          angle:
            $ref: '#/components/schemas/Num'
          max_range:
            type: number
            minimum: 0
            maximum: 1000000000.0
          rate:
            type: number
            exclusiveMinimum: true
            minimum: 0
            maximum: 1000000000.0
            description: Sampling rate, Hz (held between samples).
      - type: object
        additionalProperties: false
        required:
        - name
        - type
        - count
        - max_range
        properties:
          name:
            $ref: '#/components/schemas/Name'
          type:
            type: string
            enum:
            - ring
          count:
            type: integer
            minimum: 1
            maximum: 360
          max_range:
            type: number
            minimum: 0
            maximum: 1000000000.0
          rate:
            type: number
            exclusiveMinimum: true
            minimum: 0
            maximum: 1000000000.0
            description: Sampling rate, Hz (held between samples).
      - type: object
        additionalProperties: false
        required:
        - name
        - type
        - max_range
        properties:
          name:
            $ref: '#/components/schemas/Name'
          type:
            type: string
            enum:
            - proximity
          max_range:
            type: number
            minimum: 0
            maximum: 1000000000.0
          rate:
            type: number
            exclusiveMinimum: true
            minimum: 0
            maximum: 1000000000.0
            description: Sampling rate, Hz (held between samples).
    Robot:
      type: object
      additionalProperties: false
      required:
      - model
      properties:
        model:
          $ref: '#/components/schemas/Model'
        radius:
          type: number
          minimum: 0
          maximum: 1000000000.0
          default: 0
        sensors:
          type: array
          maxItems: 64
          items:
            $ref: '#/components/schemas/Sensor'
    Atom:
      type: object
      additionalProperties: false
      required:
      - name
      - u
      - t
      description: σ = (U, ξ^a, T^a) (§6.2).
      properties:
        name:
          $ref: '#/components/schemas/Name'
        description:
          $ref: '#/components/schemas/Text'
        u:
          type: array
          maxItems: 32
          items:
            $ref: '#/components/schemas/Expr'
        xi:
          $ref: '#/components/schemas/Expr'
        t:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000000000.0
    AnalyzeRequest:
      type: object
      additionalProperties: false
      required:
      - model
      properties:
        model:
          $ref: '#/components/schemas/Model'
        at:
          type: array
          maxItems: 32
          description: The state where the rank is computed, one value per state (422 naming `at` otherwise). Without it, the least rank over eight sample states in (-1, 1)^n.
          items:
            $ref: '#/components/schemas/Num'
        alphabet:
          $ref: '#/components/schemas/Alphabet'
    Analysis:
      type: object
      required:
      - dimension
      - drift_free
      - rank
      - controllable
      - brackets
      - at
      - alphabet
      properties:
        dimension:
          type: integer
          description: n, the number of states.
        drift_free:
          type: boolean
          description: Whether the drift f is zero (eq. 9).
        rank:
          type: integer
          description: Rank of the span of the fields and their brackets up to depth n (with drift, of the accessibility algebra, f included).
        controllable:
          type: boolean
          nullable: true
          description: rank == dimension for a drift-free model (Chow's theorem); null with drift.
        brackets:
          type: array
          description: The fields and brackets that reach `rank` at `at`, in the order chosen (`b1`, `b2`, `[b1,b2]`, `[b1,[b1,b2]]`; the drift is `f`).
          items:
            type: string
        at:
          type: array
          description: The state where `rank` was found (the one given, or the sample state of least rank).
          items:
            type: number
        alphabet:
          $ref: '#/components/schemas/Alphabet'
        message:
          type: string
          description: Drift, a rank short of n, a search cut short, an alphabet that cannot steer.
        alphabet_rank:
          type: integer
          description: With `alphabet`, the rank reached by its atoms' directions G(x)·u(x) (u as written) and their brackets.
        alphabet_steers:
          type: boolean
          description: With `alphabet`, alphabet_rank == dimension; absent with drift.
        alphabet_brackets:
          type: array
          description: With `alphabet`, the atoms and brackets of atoms that reach alphabet_rank.
          items:
            type: string
    Alphabet:
      type: object
      additionalProperties: false
      required:
      - name
      - model
      - atoms
      description: Def. 6.2.2; an atom that is a scaled copy of another is rejected (422).
      properties:
        name:
          $ref: '#/components/schemas/Name'
        description:
          $ref: '#/components/schemas/Text'
        model:
          $ref: '#/components/schemas/Model'
        atoms:
          type: array
          maxItems: 10000
          items:
            $ref: '#/components/schemas/Atom'
        alpha_range:
          type: array
          items:
            $ref: '#/components/schemas/Num'
          minItems: 2
          maxItems: 2
    ScaledAtom:
      type: object
      additionalProperties: false
      required:
      - atom
      description: (α, β)σ (Def. 6.2.1).
      properties:
        atom:
          $ref: '#/components/schemas/Name'
        alpha:
          type: array
          maxItems: 32
          items:
            $ref: '#/components/schemas/Num'
        beta:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000000000.0
    Behavior:
      type: object
      additionalProperties: false
      required:
      - name
      - atoms
      description: π (Def. 6.2.5); `t` is required when `repeat`.
      properties:
        name:
          $ref: '#/components/schemas/Name'
        description:
          $ref: '#/components/schemas/Text'
        atoms:
          type: array
          maxItems: 10000
          items:
            $ref: '#/components/schemas/ScaledAtom'
        xi:
          $ref: '#/components/schemas/Expr'
        t:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000000000.0
        repeat:
          type: boolean
          default: false
    BankRef:
      type: object
      additionalProperties: false
      required:
      - bank
      properties:
        bank:
          type: integer
          format: int64
    BehaviorItem:
      anyOf:
      - $ref: '#/components/schemas/Behavior'
      - $ref: '#/components/schemas/ScaledAtom'
      - $ref: '#/components/schemas/BankRef'
    Goal:
      type: object
      additionalProperties: false
      required:
      - x
      - y
      - radius
      properties:
        x:
          $ref: '#/components/schemas/Num'
        y:
          $ref: '#/components/schemas/Num'
        radius:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000000000.0
    PartialPlan:
      type: object
      additionalProperties: false
      required:
      - name
      - behaviors
      description: Γ^p (§6.2.1); `t` is required when `repeat`.
      properties:
        name:
          $ref: '#/components/schemas/Name'
        description:
          $ref: '#/components/schemas/Text'
        behaviors:
          type: array
          maxItems: 10000
          items:
            $ref: '#/components/schemas/BehaviorItem'
        xi:
          $ref: '#/components/schemas/Expr'
        t:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000000000.0
        repeat:
          type: boolean
          default: false
        goal:
          $ref: '#/components/schemas/Goal'
    PartialPlanItem:
      anyOf:
      - $ref: '#/components/schemas/PartialPlan'
      - $ref: '#/components/schemas/BankRef'
    Civ:
      type: object
      additionalProperties: false
      required:
      - behavior
      - value
      properties:
        at:
          type: number
          minimum: 0
          maximum: 1000000000.0
        behavior:
          $ref: '#/components/schemas/Name'
        value:
          type: boolean
    Planner:
      oneOf:
      - type: object
        additionalProperties: false
        required:
        - kind
        - waypoints
        properties:
          kind:
            type: string
            enum:
            - waypoints
          waypoints:
            type: array
            maxItems: 10000
            items:
              type: array
              items:
                $ref: '#/components/schemas/Num'
              minItems: 3
              maxItems: 3
          speed:
            type: number
            exclusiveMinimum: true
            minimum: 0
            maximum: 1000000000.0
            default: 1
          move:
            $ref: '#/components/schemas/Name'
          turn:
            $ref: '#/components/schemas/Name'
      - type: object
        additionalProperties: false
        required:
        - kind
        properties:
          kind:
            type: string
            enum:
            - pnmr
          sensor:
            $ref: '#/components/schemas/Name'
          v_max:
            $ref: '#/components/schemas/Num'
          k:
            $ref: '#/components/schemas/Num'
          critical_radius:
            $ref: '#/components/schemas/Num'
          epsilon:
            $ref: '#/components/schemas/Num'
          trace_distance:
            $ref: '#/components/schemas/Num'
          trace_growth:
            $ref: '#/components/schemas/Num'
          max_partial_plans:
            type: integer
            minimum: 0
            maximum: 1000000
          learn:
            type: boolean
          use_bank:
            type: boolean
          guide:
            type: string
            enum:
            - map
            - potential
            description: How a free step picks its control point (docs/planners.md); default `map`.
    Mission:
      type: object
      additionalProperties: false
      required:
      - name
      description: A mission (docs/mission.md). Give `world` or `world_id`, `alphabet` or `alphabet_id`, `plan` or `planner`. Unknown
        fields are rejected (422). `robot` and `start` are required unless the mission gives `machines` (then it gives
        none of robot, start, alphabet, alphabet_id, signals, plan, goal, planner and civ at the top level).
      properties:
        name:
          $ref: '#/components/schemas/Name'
        description:
          $ref: '#/components/schemas/Text'
        world:
          $ref: '#/components/schemas/World'
        world_id:
          type: integer
          format: int64
        robot:
          $ref: '#/components/schemas/Robot'
        start:
          type: array
          minItems: 1
          maxItems: 32
          items:
            $ref: '#/components/schemas/Num'
        start_time:
          type: number
          minimum: 0
          maximum: 1000000000.0
        start_readings:
          description: Held readings of the sampled sensors at the start, concatenated in sensor order (a bank replay continues its source's samples).
          type: array
          maxItems: 10000
          items:
            $ref: '#/components/schemas/Num'
        alphabet:
          $ref: '#/components/schemas/Alphabet'
        alphabet_id:
          type: integer
          format: int64
        signals:
          type: object
          maxProperties: 10000
          additionalProperties:
            $ref: '#/components/schemas/Expr'
          description: Named signals, evaluated in order.
        plan:
          type: array
          maxItems: 10000
          items:
            $ref: '#/components/schemas/PartialPlanItem'
        goal:
          $ref: '#/components/schemas/Goal'
        planner:
          $ref: '#/components/schemas/Planner'
        tau:
          type: number
          minimum: 0
          maximum: 1000000000.0
          default: 1
        dt:
          type: number
          minimum: 1.0e-06
          maximum: 1
          default: 0.01
          description: Integration step, s.
        max_time:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 100000
          default: 10000
          description: Cap on mission time, s (the server caps it at 100 000 s, 20 000 000 steps, 20 000 trajectory samples,
            50 000 events and 60 s of wall-clock time).
        civ:
          type: array
          maxItems: 10000
          items:
            $ref: '#/components/schemas/Civ'
        bank:
          description: The bank mode (`append`, the default, or `off`), or an object with the mode and the thresholds
            of the bank rule (docs/bank.md).
          oneOf:
          - type: string
            enum:
            - append
            - 'off'
          - $ref: '#/components/schemas/BankOptions'
          default: append
        sample_interval:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000000000.0
        machines:
          description: Several kinetic state machines on one clock (§6.3, docs/mission.md); each reads the others'
            names as `a.x`, `a.pp`, `a.done`.
          type: array
          minItems: 1
          maxItems: 64
          items:
            $ref: '#/components/schemas/Machine'
      example:
        name: small
        world:
          name: empty
          obstacles: []
        robot:
          model: unicycle
          radius: 0
          sensors: []
        start:
        - 0
        - 0
        - 0
        alphabet:
          name: a
          model: unicycle
          atoms:
          - name: forward
            u:
            - 1
            - 0
            xi: 'true'
            t: 1
        plan:
        - name: p
          behaviors:
          - atom: forward
        tau: 1
        dt: 0.01
        max_time: 10
        bank: append
    Machine:
      type: object
      additionalProperties: false
      description: One kinetic state machine of a mission with `machines` (docs/mission.md); the world, dt, tau, max_time
        and bank are the mission's.
      required:
      - name
      - robot
      - start
      properties:
        name:
          $ref: '#/components/schemas/Name'
        description:
          $ref: '#/components/schemas/Text'
        robot:
          $ref: '#/components/schemas/Robot'
        start:
          type: array
          minItems: 1
          maxItems: 32
          items:
            $ref: '#/components/schemas/Num'
        alphabet:
          $ref: '#/components/schemas/Alphabet'
        alphabet_id:
          type: integer
          format: int64
        signals:
          type: object
          maxProperties: 10000
          additionalProperties:
            $ref: '#/components/schemas/Expr'
        plan:
          type: array
          maxItems: 10000
          items:
            $ref: '#/components/schemas/PartialPlanItem'
        goal:
          $ref: '#/components/schemas/Goal'
        planner:
          $ref: '#/components/schemas/Planner'
        civ:
          type: array
          maxItems: 10000
          items:
            $ref: '#/components/schemas/Civ'
    MachineExecution:
      type: object
      additionalProperties: false
      description: What one machine of a mission with `machines` did.
      required:
      - name
      - outcome
      - performance
      - final_state
      - final_time
      - events
      - trajectory
      properties:
        name:
          type: string
        outcome:
          allOf:
          - $ref: '#/components/schemas/Outcome'
          nullable: true
        message:
          type: string
        performance:
          $ref: '#/components/schemas/Performance'
        final_state:
          type: array
          items:
            type: number
        final_time:
          type: number
        events:
          type: array
          items:
            $ref: '#/components/schemas/Event'
        trajectory:
          type: array
          description: '[time, x, y, theta] samples'
          items:
            type: array
            items:
              type: number
            minItems: 4
            maxItems: 4
        planner:
          type: object
          nullable: true
          description: A PNMR machine's planner report, as a planner mission's `planner` (docs/planners.md).
    MissionStatus:
      type: string
      enum:
      - queued
      - running
      - succeeded
      - failed
      - cancelled
    Outcome:
      type: string
      enum:
      - completed
      - goal_reached
      - collision
      - max_time
      - zeno
      - cancelled
      - error
    Performance:
      type: object
      additionalProperties: false
      required:
      - duration
      - length
      - tau
      - theta
      properties:
        duration:
          type: number
          description: T, s
        length:
          type: integer
          minimum: 0
          description: '|Γ|'
        tau:
          type: number
        theta:
          type: number
          description: Θ = T + τ|Γ| (eq. 5)
        switches:
          type: integer
          minimum: 0
        distance:
          type: number
          minimum: 0
    Effect:
      type: object
      additionalProperties: false
      required:
      - dx
      - dy
      - dtheta
      properties:
        dx:
          type: number
        dy:
          type: number
        dtheta:
          type: number
    InterruptCounts:
      type: object
      additionalProperties: false
      required:
      - level0
      - level1
      properties:
        level0:
          type: integer
          minimum: 0
        level1:
          type: integer
          minimum: 0
    Event:
      type: object
      additionalProperties: false
      required:
      - kind
      - name
      - path
      - start
      - end
      - reason
      - level
      properties:
        kind:
          type: string
          enum:
          - atom
          - behavior
          - partial_plan
        name:
          type: string
        path:
          type: array
          items:
            type: integer
            minimum: 0
        pp_pass:
          type: integer
          minimum: 0
        start:
          type: number
        end:
          type: number
        reason:
          type: string
          enum:
          - timer
          - interrupt
          - skipped
          - inhibited
          - parent
          - stalled
          - completed
          - goal
          - collision
          - max_time
        level:
          type: integer
          minimum: 0
          maximum: 2
          nullable: true
        alpha:
          type: array
          items:
            type: number
        beta:
          type: number
        start_state:
          type: array
          items:
            type: number
        end_state:
          type: array
          items:
            type: number
        start_readings:
          type: array
          items:
            type: number
        distance:
          type: number
          description: For behaviors and partial plans, the path length the robot's centre travelled while it ran.
        machine:
          type: string
          description: The machine whose node it is (live events of a mission with `machines`).
    MissionRecord:
      type: object
      additionalProperties: false
      required:
      - id
      - name
      - status
      - outcome
      - message
      - performance
      - world_id
      - alphabet_id
      - created_at
      - started_at
      - finished_at
      properties:
        id:
          type: integer
          format: int64
        name:
          type: string
        status:
          $ref: '#/components/schemas/MissionStatus'
        outcome:
          allOf:
          - $ref: '#/components/schemas/Outcome'
          nullable: true
        message:
          type: string
          nullable: true
        performance:
          allOf:
          - $ref: '#/components/schemas/Performance'
          nullable: true
        world_id:
          type: integer
          format: int64
          nullable: true
        alphabet_id:
          type: integer
          format: int64
          nullable: true
        created_at:
          type: string
          description: RFC 3339
        started_at:
          type: string
          nullable: true
          description: RFC 3339
        finished_at:
          type: string
          nullable: true
          description: RFC 3339
        submitted_by:
          allOf:
          - $ref: '#/components/schemas/Submitter'
          nullable: true
          description: The API key that submitted it; null for the bootstrap token or no token.
      example:
        id: 1
        name: example-6.2.2-gamma1
        status: queued
        outcome: null
        message: null
        performance: null
        world_id: null
        alphabet_id: null
        created_at: '2026-01-01T00:00:00.000Z'
        started_at: null
        finished_at: null
    MissionResult:
      type: object
      additionalProperties: false
      required:
      - id
      - name
      - status
      - outcome
      - message
      - performance
      - world_id
      - alphabet_id
      - created_at
      - started_at
      - finished_at
      - final_state
      - final_time
      - document
      - bank_summary
      properties:
        id:
          type: integer
          format: int64
        name:
          type: string
        status:
          $ref: '#/components/schemas/MissionStatus'
        outcome:
          allOf:
          - $ref: '#/components/schemas/Outcome'
          nullable: true
        message:
          type: string
          nullable: true
        performance:
          allOf:
          - $ref: '#/components/schemas/Performance'
          nullable: true
        world_id:
          type: integer
          format: int64
          nullable: true
        alphabet_id:
          type: integer
          format: int64
          nullable: true
        created_at:
          type: string
          description: RFC 3339
        started_at:
          type: string
          nullable: true
          description: RFC 3339
        finished_at:
          type: string
          nullable: true
          description: RFC 3339
        submitted_by:
          allOf:
          - $ref: '#/components/schemas/Submitter'
          nullable: true
          description: The API key that submitted it; null for the bootstrap token or no token.
        final_state:
          type: array
          items:
            type: number
        final_time:
          type: number
        events:
          type: array
          items:
            $ref: '#/components/schemas/Event'
        trajectory:
          type: array
          description: '[time, x, y, theta] samples'
          items:
            type: array
            items:
              type: number
            minItems: 4
            maxItems: 4
        planner:
          type: object
          nullable: true
          description: 'Planner missions: generated partial plans, obstacle-free disks, reuse.'
        machines:
          type: array
          description: A mission with `machines`, what each machine did (docs/mission.md).
          items:
            $ref: '#/components/schemas/MachineExecution'
        promoted:
          type: array
          items:
            $ref: '#/components/schemas/BankEntry'
        bank_log:
          type: array
          description: The first 100 decisions of the bank rule; the rest from `/v1/missions/{id}/bank_log`.
          items:
            $ref: '#/components/schemas/BankLogRow'
        bank_log_next:
          type: string
          nullable: true
          description: Cursor of the rest of the bank log (`null` when `bank_log` is all of it).
        bank_summary:
          type: object
          description: Number of decisions by reason over the whole bank log.
          additionalProperties:
            type: integer
            minimum: 0
        document:
          $ref: '#/components/schemas/Mission'
      description: '`events`, `trajectory`, `planner`, `promoted` and `bank_log` are left out unless `include=` names
        them (all are sent without `include=`).'
      example:
        id: 1
        name: example-6.2.2-gamma1
        status: succeeded
        outcome: completed
        message: null
        performance:
          duration: 1.0
          length: 1
          tau: 1.0
          theta: 2.0
          switches: 1
          distance: 1.0
        world_id: null
        alphabet_id: null
        created_at: '2026-01-01T00:00:00.000Z'
        started_at: '2026-01-01T00:00:00.100Z'
        finished_at: '2026-01-01T00:00:00.200Z'
        final_state:
        - 1
        - 0
        - 0
        final_time: 1.0
        events:
        - kind: atom
          name: forward
          path:
          - 0
          - 0
          - 0
          - 0
          pp_pass: 0
          start: 0.0
          end: 1.0
          reason: timer
          level: null
          alpha:
          - 1
          - 1
          beta: 1
        trajectory:
        - - 0
          - 0
          - 0
          - 0
        - - 1
          - 1
          - 0
          - 0
        planner: null
        promoted: []
        bank_log:
        - id: 1
          mission_id: 1
          kind: behavior
          name: forward
          path:
          - 0
          - 0
          - 0
          reason: promoted
          message: ran to its end with only level-0 interrupts
          entry_id: 1
          created_at: '2026-01-01T00:00:01.000Z'
        bank_log_next: null
        bank_summary:
          promoted: 1
        document:
          name: small
          world:
            name: empty
            obstacles: []
          robot:
            model: unicycle
            radius: 0
            sensors: []
          start:
          - 0
          - 0
          - 0
          alphabet:
            name: a
            model: unicycle
            atoms:
            - name: forward
              u:
              - 1
              - 0
              xi: 'true'
              t: 1
          plan:
          - name: p
            behaviors:
            - atom: forward
          tau: 1
          dt: 0.01
          max_time: 10
          bank: append
    BankOptions:
      type: object
      additionalProperties: false
      description: 'The bank rule''s thresholds (docs/bank.md). A node that ran to its end is refused `too_small` when it
        executed for less than `min_duration`, or moved (net and along its path) less than `min_displacement`, turned
        less than `min_turn` and changed no other state variable by `min_displacement`. A promoted execution of the same
        structure as an entry (the same atoms in the same order) whose effect lies within `group_displacement` (in dx,
        dy) and `group_turn` (in dtheta) of it is a `near_duplicate` of it.'
      properties:
        mode:
          type: string
          enum:
          - append
          - 'off'
          default: append
        min_duration:
          type: number
          minimum: 0
          maximum: 1000000.0
          description: Least executed duration, s (default the mission's `dt`).
        min_displacement:
          type: number
          minimum: 0
          maximum: 1000000000.0
          default: 0.01
        min_turn:
          type: number
          minimum: 0
          maximum: 3.141592653589793
          default: 0.01
        group_displacement:
          type: number
          minimum: 0
          maximum: 1000000000.0
          default: 0.1
        group_turn:
          type: number
          minimum: 0
          maximum: 3.141592653589793
          default: 0.05
        library:
          type: integer
          minimum: 1
          maximum: 100000
          description: Most skills the library keeps per model and sensor layout after this mission (default the
            server's `--skill-library`, 200); the others are retired (docs/bank.md, A bounded library).
        steps:
          type: boolean
          default: true
          description: Whether a planner mission's single partial plans and behaviors are promoted besides its skills
            (refused `step` otherwise).
    Situation:
      type: object
      additionalProperties: false
      description: What the ring read where a skill began (relative to the heading) and where the goal lay
        (docs/bank.md, Skills).
      required:
      - layout
      - readings
      - goal_bearing
      - goal_distance
      properties:
        layout:
          type: string
          description: '`ring:<count>:<max_range>`: ray k points 2πk/count from the heading, counter-clockwise.'
          example: ring:16:6
        readings:
          type: array
          items:
            type: number
            minimum: 0
          description: The ring's readings, ray 0 (the heading) first.
        goal_bearing:
          type: number
          description: Bearing of the goal from the heading, rad in (-π, π], left positive.
        goal_distance:
          type: number
          minimum: 0
    BankBody:
      type: object
      additionalProperties: false
      required:
      - atoms
      properties:
        atoms:
          type: array
          items:
            $ref: '#/components/schemas/Atom'
        behavior:
          $ref: '#/components/schemas/Behavior'
        partial_plan:
          $ref: '#/components/schemas/PartialPlan'
        start_readings:
          type: array
          items:
            type: number
    BankEntry:
      type: object
      additionalProperties: false
      required:
      - id
      - kind
      - name
      - key
      - model
      - alphabet_id
      - world_id
      - body
      - performance
      - effect
      - interrupts
      - source_mission
      - start_state
      - start_time
      - end_state
      - times_seen
      - times_used
      - created_at
      properties:
        id:
          type: integer
          format: int64
        kind:
          type: string
          enum:
          - behavior
          - partial_plan
        name:
          type: string
        key:
          type: string
        model:
          type: string
        alphabet_id:
          type: integer
          format: int64
          nullable: true
        world_id:
          type: integer
          format: int64
          nullable: true
        body:
          $ref: '#/components/schemas/BankBody'
        performance:
          $ref: '#/components/schemas/Performance'
        effect:
          $ref: '#/components/schemas/Effect'
        interrupts:
          $ref: '#/components/schemas/InterruptCounts'
        source_mission:
          type: integer
          format: int64
        start_state:
          type: array
          items:
            type: number
        start_time:
          type: number
        end_state:
          type: array
          items:
            type: number
        times_seen:
          type: integer
          minimum: 1
        times_used:
          type: integer
          minimum: 0
        created_at:
          type: string
          description: RFC 3339
        situation:
          allOf:
          - $ref: '#/components/schemas/Situation'
          nullable: true
          description: For a skill, the situation it solved; null for any other entry.
        gain:
          type: number
          nullable: true
          description: For a skill, the mean gain in Θ measured over its uses by a planner (docs/bank.md, Gain); null
            before its first measured use.
        retired:
          type: boolean
          description: A skill that fell out of its bounded library (kept, browsable, replayable, never retrieved).
      example:
        id: 1
        kind: behavior
        name: forward
        key: behavior|forward|5,0|38
        model: unicycle
        alphabet_id: null
        world_id: null
        body:
          atoms:
          - name: forward
            u:
            - 1
            - 0
            xi: range > 10
            t: 1
          behavior:
            name: forward
            atoms:
            - atom: forward
              alpha:
              - 5
              - 0
              beta: 38
            xi: range > 10
            t: 38
        performance:
          duration: 38.0
          length: 1
          tau: 1.0
          theta: 39.0
          switches: 1
          distance: 190.0
        effect:
          dx: 190.0
          dy: 0.0
          dtheta: 0.0
        interrupts:
          level0: 1
          level1: 0
        source_mission: 1
        start_state:
        - 0
        - 0
        - 0
        start_time: 0.0
        end_state:
        - 190
        - 0
        - 0
        times_seen: 1
        times_used: 0
        created_at: '2026-01-01T00:00:01.000Z'
    BankLogRow:
      type: object
      additionalProperties: false
      required:
      - id
      - mission_id
      - kind
      - name
      - path
      - reason
      - message
      - entry_id
      - created_at
      properties:
        id:
          type: integer
          format: int64
        mission_id:
          type: integer
          format: int64
        kind:
          type: string
          enum:
          - behavior
          - partial_plan
        name:
          type: string
        path:
          type: array
          items:
            type: integer
            minimum: 0
        reason:
          type: string
          enum:
          - promoted
          - duplicate
          - level1_interrupt
          - level2_interrupt
          - inhibited
          - collision
          - zeno
          - error
          - not_finished
          - goal_missed
          - empty
          - too_small
          - near_duplicate
          - bank_off
          - coupled
          - step
          - retired
        message:
          type: string
        entry_id:
          type: integer
          format: int64
          nullable: true
        created_at:
          type: string
          description: RFC 3339
    StoredAlphabet:
      type: object
      additionalProperties: false
      required:
      - id
      - name
      - document
      - created_at
      properties:
        id:
          type: integer
          format: int64
        name:
          type: string
        document:
          $ref: '#/components/schemas/Alphabet'
        created_at:
          type: string
          description: RFC 3339
        warning:
          type: string
          description: 'In the 201 of POST /v1/alphabets only: the atoms cannot steer the model to every state, with the rank they reach (docs/controllability.md). The alphabet is stored all the same (an alphabet for a sub-task is legitimate).'
    StoredWorld:
      type: object
      additionalProperties: false
      required:
      - id
      - name
      - document
      - created_at
      properties:
        id:
          type: integer
          format: int64
        name:
          type: string
        document:
          $ref: '#/components/schemas/World'
        created_at:
          type: string
          description: RFC 3339
    StoredAlphabetPage:
      type: object
      additionalProperties: false
      required:
      - items
      - next
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/StoredAlphabet'
        next:
          type: string
          nullable: true
          description: Cursor of the next page, null on the last one.
    StoredWorldPage:
      type: object
      additionalProperties: false
      required:
      - items
      - next
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/StoredWorld'
        next:
          type: string
          nullable: true
          description: Cursor of the next page, null on the last one.
    MissionRecordPage:
      type: object
      additionalProperties: false
      required:
      - items
      - next
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/MissionRecord'
        next:
          type: string
          nullable: true
          description: Cursor of the next page, null on the last one.
    BankEntryPage:
      type: object
      additionalProperties: false
      required:
      - items
      - next
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/BankEntry'
        next:
          type: string
          nullable: true
          description: Cursor of the next page, null on the last one.
    BankLogPage:
      type: object
      additionalProperties: false
      required:
      - items
      - next
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/BankLogRow'
        next:
          type: string
          nullable: true
    CivRequest:
      type: object
      additionalProperties: false
      required:
      - behavior
      - value
      properties:
        behavior:
          $ref: '#/components/schemas/Name'
        value:
          type: boolean
          description: false inhibits the behavior
    ReplayRequest:
      type: object
      additionalProperties: false
      description: Every field optional; give `world` or `world_id`, not both.
      properties:
        start:
          type: array
          minItems: 1
          maxItems: 32
          items:
            $ref: '#/components/schemas/Num'
        world:
          $ref: '#/components/schemas/World'
        world_id:
          type: integer
          format: int64
  responses:
    BadRequest:
      description: Malformed JSON, or a bad query string, path or header.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: malformed_json
              message: 'malformed JSON: EOF while parsing an object at line 1 column 14'
              details: null
    Forbidden:
      description: A valid API key without the scope the route needs, or another key's mission.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: forbidden
              message: key 3 (ci) lacks the `admin` scope
              details: null
    KeyQueueFull:
      description: The key already holds its share of the mission queue (`--key-queue-share`, a quarter by default),
        waiting or running; other keys still submit.
      headers:
        Retry-After:
          description: Seconds to wait.
          schema:
            type: integer
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: key_queue_full
              message: key 3 already holds 16 missions in the queue, its share (16 of 64); retry when one ends
              details: null
    Unauthorized:
      description: A write without the configured bearer token, a missing read key on a private server, or a bearer that
        is malformed, unknown or revoked.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: unauthorized
              message: missing or wrong bearer token
              details: null
    NotFound:
      description: Unknown id.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: not_found
              message: mission not found
              details: null
    Conflict:
      description: The resource's state does not allow the request.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: not_running
              message: mission 3 is succeeded, not running
              details: null
    Gone:
      description: The mission was deleted (`DELETE /v1/missions/{id}` or the retention policy); the bank entries it
        promoted stay.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: gone
              message: 'mission deleted: its result is gone (the bank entries it promoted stay)'
              details: null
    PayloadTooLarge:
      description: Body over 4 MiB.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: payload_too_large
              message: request body larger than 4194304 bytes
              details: null
    UnsupportedMediaType:
      description: The body is not application/json.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: unsupported_media_type
              message: expected a body with content type application/json
              details: null
    Invalid:
      description: An invalid document; `details` names every offending field.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: invalid_document
              message: 'plan[0].behaviors[0].alpah: unknown field `alpah`, expected one of `atom`, `alpha`, `beta`'
              details:
              - path: plan[0].behaviors[0].alpah
                message: unknown field `alpah`, expected one of `atom`, `alpha`, `beta`
    BodyTimeout:
      description: The request body did not arrive within the body timeout (30 s by default).
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: body_timeout
              message: the request body did not arrive within the body timeout
              details: null
    InsufficientStorage:
      description: The disk holding the database is full; nothing was stored (reads keep working).
      headers:
        Retry-After:
          description: Seconds to wait.
          schema:
            type: integer
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: storage_full
              message: the database's disk is full; nothing was stored, retry later
              details: null
    Internal:
      description: A bug; details are logged, never sent.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: internal
              message: internal server error
              details: null
    Unavailable:
      description: Mission queue full, server overloaded or shutting down, the request timed out, or the database does not answer (`database_unavailable`).
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: queue_full
              message: the mission queue is full (64 waiting); retry later
              details: null
      headers:
        Retry-After:
          description: Seconds to wait.
          schema:
            type: integer
