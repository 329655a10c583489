//! The notation's own tests: the paper's examples in both forms, positions of
//! errors, the Unicode spellings, and JSON → text → JSON over generated documents.

use super::*;
use crate::doc::*;
use proptest::prelude::*;

fn examples_dir() -> std::path::PathBuf {
    std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples"))
}

/// Every `examples/*.json` printed and read back is the same document, and
/// its `.mdle` twin reads into that document too.
#[test]
fn every_example_round_trips_and_equals_its_mdle_twin() {
    let mut seen = 0;
    for e in std::fs::read_dir(examples_dir()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "json") {
            continue;
        }
        let json: MissionDoc = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        let text = mission(&json);
        let back = parse_mission(&text).unwrap_or_else(|e| panic!("{}: {e}\n{text}", p.display()));
        assert_eq!(back, json, "{}", p.display());
        let twin = p.with_extension("mdle");
        let written = std::fs::read_to_string(&twin)
            .unwrap_or_else(|_| panic!("{} has no .mdle twin", p.display()));
        let parsed = parse_mission(&written).unwrap_or_else(|e| panic!("{}: {e}", twin.display()));
        assert_eq!(
            parsed,
            json,
            "{} differs from its JSON twin",
            twin.display()
        );
        seen += 1;
    }
    assert!(seen >= 6, "the paper's examples are in examples/");
}

#[test]
fn an_atom_reads_as_the_paper_writes_it() {
    let a = parse_alphabet(
        "alphabet wander over unicycle\n  forward = ((1, 0), range > 10, 1)\n  turn = ((0, 1), _, 90) \"quarter\"\n",
    )
    .unwrap();
    assert_eq!(
        a.atoms[0].u,
        vec![ExprSrc::Number(1.0), ExprSrc::Number(0.0)]
    );
    assert_eq!(a.atoms[0].xi, Some(ExprSrc::Text("range > 10".into())));
    assert_eq!(a.atoms[1].xi, None);
    assert_eq!(a.atoms[1].t, 90.0);
    assert_eq!(a.atoms[1].description.as_deref(), Some("quarter"));
}

#[test]
fn unicode_spellings_and_labels_read_like_ascii() {
    let ascii = "alphabet a over point2d\n  go = ((1, 0), xi: x < 3, 1)\n";
    let greek = "Σ a over point2d\n  go = (U: (1, 0), ξ: x < 3, T: 1)\n";
    assert_eq!(
        parse_alphabet(ascii).unwrap(),
        parse_alphabet(greek).unwrap()
    );
    let m = "mission m robot point2d start (0, 0) τ 2 Γ p = ((go, (1, 1), 2), _, _)";
    let m = parse_mission(m).unwrap();
    assert_eq!(m.tau, 2.0);
    assert_eq!(m.plan.as_ref().map(Vec::len), Some(1));
}

#[test]
fn a_repeated_word_and_named_behaviors() {
    let text = "mission m robot point2d start (0, 0)\nplan\n  p = ((pi (go, _, 2) bank#3)*, x < 9, 100) goal (1, 2) radius 0.5\n    pi = (((go, (0.5), _) (go, (-0.5), _))*, true, 60)\n";
    let m = parse_mission(text).unwrap();
    let Some(PartialPlanItem::PartialPlan(p)) = m.plan.as_ref().and_then(|p| p.first()) else {
        panic!("a partial plan")
    };
    assert!(p.repeat);
    assert_eq!(
        p.goal,
        Some(GoalDoc {
            x: 1.0,
            y: 2.0,
            radius: 0.5
        })
    );
    assert_eq!(p.behaviors.len(), 3);
    let BehaviorItem::Behavior(b) = &p.behaviors[0] else {
        panic!("a behavior")
    };
    assert!(b.repeat);
    assert_eq!(b.t, Some(60.0));
    assert_eq!(b.atoms[1].alpha, Some(vec![-0.5]));
    assert_eq!(p.behaviors[2], BehaviorItem::Bank(BankRef { bank: 3 }));
}

#[test]
fn errors_give_line_column_and_what_was_expected() {
    let e = parse_mission(
        "mission m\nrobot unicycle\nstart (0, 0, 0)\nplan\n  p = ((go, (1, 0) 5), _, _)\n",
    )
    .unwrap_err();
    assert_eq!((e.line, e.column), (5, 20), "{e}");
    assert!(e.expected.contains("`,`"), "{e}");
    let e = parse_mission("mission m\nrobot unicycle\n").unwrap_err();
    assert_eq!(e.path.as_deref(), Some("start"));
    let e = parse_mission("mission m\nrobot unicycle\nstart (0, 0, 0)\nwander 3\n").unwrap_err();
    assert_eq!((e.line, e.column), (4, 1));
    assert!(e.expected.contains("a section"), "{e}");
    let e = parse_mission(
        "mission m robot unicycle start (0,0,0) plan p = (pi, _, _)\n  q = ((go, _, _), _, _)",
    )
    .unwrap_err();
    assert!(e.expected.contains("definition of `pi`"), "{e}");
}

#[test]
fn literals_keep_their_json_kind() {
    let m = MissionDoc {
        signals: Some(Signals(vec![
            ("a".into(), ExprSrc::Text("40".into())),
            ("b".into(), ExprSrc::Number(40.0)),
            ("c".into(), ExprSrc::Bool(true)),
            ("d".into(), ExprSrc::Text("true".into())),
            ("e".into(), ExprSrc::Text("max(x, y)".into())),
            ("f".into(), ExprSrc::Text("x, y".into())),
            ("g".into(), ExprSrc::Text("_".into())),
        ])),
        ..minimal()
    };
    let text = mission(&m);
    assert!(text.contains("a = \"40\""), "{text}");
    assert!(text.contains("c = @true"), "{text}");
    assert!(text.contains("e = max(x, y)"), "{text}");
    assert_eq!(parse_mission(&text).unwrap(), m);
}

#[test]
fn numbers_print_exactly() {
    for v in [
        0.1,
        -0.017453292519943295,
        1e-9,
        1e300,
        100.0,
        38.00000000000101,
        -0.0,
    ] {
        assert_eq!(super::parse::number_literal(&number(v)), Some(v), "{v}");
    }
    assert_eq!(number(100.0), "100");
    assert_eq!(number(0.5), "0.5");
}

fn minimal() -> MissionDoc {
    serde_json::from_str(r#"{"name": "m", "robot": {"model": "point2d"}, "start": [0, 0]}"#)
        .unwrap()
}

// ---------------------------------------------------------------------------
// Generated documents
// ---------------------------------------------------------------------------

fn num() -> BoxedStrategy<f64> {
    prop_oneof![
        (-1000i32..1000).prop_map(f64::from),
        -1e6f64..1e6,
        Just(1e-9),
        Just(-0.017453292519943295),
    ]
    .boxed()
}

fn ident() -> impl Strategy<Value = String> {
    "[a-z][a-z0-9_]{0,6}".prop_map(String::from)
}

/// Names for humans: plain, with spaces, quotes or Greek.
fn label() -> BoxedStrategy<String> {
    prop_oneof![
        ident(),
        "[a-z]{1,4}-[a-z]{1,4}".prop_map(String::from),
        "[ a-zA-Z0-9,\"#ξ()]{1,12}".prop_map(String::from),
    ]
    .boxed()
}

fn expr_src() -> BoxedStrategy<ExprSrc> {
    prop_oneof![
        num().prop_map(ExprSrc::Number),
        any::<bool>().prop_map(ExprSrc::Bool),
        "[a-z]{1,5} [<>+*] [0-9]{1,3}".prop_map(ExprSrc::Text),
        "max\\([a-z], [0-9]\\) - \\(x\\)".prop_map(ExprSrc::Text),
        "[ -~]{0,10}".prop_map(ExprSrc::Text),
        Just(ExprSrc::Text("true".into())),
        Just(ExprSrc::Text("40".into())),
    ]
    .boxed()
}

fn opt<T: std::fmt::Debug + Clone>(
    s: impl Strategy<Value = T>,
) -> impl Strategy<Value = Option<T>> {
    prop::option::of(s)
}

fn atom_doc() -> BoxedStrategy<AtomDoc> {
    (
        ident(),
        opt(label()),
        prop::collection::vec(expr_src(), 0..3),
        opt(expr_src()),
        num(),
    )
        .prop_map(|(name, description, u, xi, t)| AtomDoc {
            name,
            description,
            u,
            xi,
            t,
        })
        .boxed()
}

fn scaled() -> BoxedStrategy<ScaledAtomDoc> {
    (ident(), opt(prop::collection::vec(num(), 0..3)), opt(num()))
        .prop_map(|(atom, alpha, beta)| ScaledAtomDoc { atom, alpha, beta })
        .boxed()
}

fn behavior_doc() -> BoxedStrategy<BehaviorDoc> {
    (
        label(),
        opt(label()),
        prop::collection::vec(scaled(), 0..4),
        opt(expr_src()),
        opt(num()),
        any::<bool>(),
    )
        .prop_map(|(name, description, atoms, xi, t, repeat)| BehaviorDoc {
            name,
            description,
            atoms,
            xi,
            t,
            repeat,
        })
        .boxed()
}

fn goal_doc() -> BoxedStrategy<GoalDoc> {
    (num(), num(), num())
        .prop_map(|(x, y, radius)| GoalDoc { x, y, radius })
        .boxed()
}

fn behavior_item_doc() -> BoxedStrategy<BehaviorItem> {
    prop_oneof![
        (0i64..1000).prop_map(|bank| BehaviorItem::Bank(BankRef { bank })),
        scaled().prop_map(BehaviorItem::Atomic),
        behavior_doc().prop_map(BehaviorItem::Behavior),
    ]
    .boxed()
}

fn partial_plan_doc() -> BoxedStrategy<PartialPlanDoc> {
    (
        label(),
        opt(label()),
        prop::collection::vec(behavior_item_doc(), 0..4),
        opt(expr_src()),
        opt(num()),
        any::<bool>(),
        opt(goal_doc()),
    )
        .prop_map(
            |(name, description, behaviors, xi, t, repeat, goal)| PartialPlanDoc {
                name,
                description,
                behaviors,
                xi,
                t,
                repeat,
                goal,
            },
        )
        .boxed()
}

fn model_doc() -> BoxedStrategy<ModelDoc> {
    prop_oneof![
        Just(ModelDoc::Named("unicycle".into())),
        Just(ModelDoc::Named("point2d".into())),
        label().prop_map(ModelDoc::Named),
        (
            prop::collection::vec(ident(), 0..4),
            prop::collection::vec(ident(), 0..3),
            opt(prop::collection::vec(expr_src(), 0..3)),
            prop::collection::vec(prop::collection::vec(expr_src(), 0..3), 0..3),
        )
            .prop_map(|(state, inputs, f, g)| ModelDoc::Custom(CustomModelDoc {
                state,
                inputs,
                f,
                g
            })),
    ]
    .boxed()
}

fn sensor_doc() -> BoxedStrategy<SensorDoc> {
    prop_oneof![
        (ident(), num(), num(), opt(num())).prop_map(|(name, angle, max_range, rate)| {
            SensorDoc::Range {
                name,
                angle,
                max_range,
                rate,
            }
        }),
        (ident(), 0usize..400, num(), opt(num())).prop_map(|(name, count, max_range, rate)| {
            SensorDoc::Ring {
                name,
                count,
                max_range,
                rate,
            }
        }),
        (ident(), num(), opt(num())).prop_map(|(name, max_range, rate)| SensorDoc::Proximity {
            name,
            max_range,
            rate
        }),
    ]
    .boxed()
}

fn obstacle_doc() -> BoxedStrategy<ObstacleDoc> {
    let pt = || (num(), num()).prop_map(|(a, b)| [a, b]);
    prop_oneof![
        (pt(), pt()).prop_map(|(from, to)| ObstacleDoc::Segment { from, to }),
        (pt(), num()).prop_map(|(center, radius)| ObstacleDoc::Circle { center, radius }),
        prop::collection::vec(pt(), 0..5).prop_map(|points| ObstacleDoc::Polygon { points }),
    ]
    .boxed()
}

fn world_doc() -> BoxedStrategy<WorldDoc> {
    (
        label(),
        opt(label()),
        prop::collection::vec(obstacle_doc(), 0..4),
    )
        .prop_map(|(name, description, obstacles)| WorldDoc {
            name,
            description,
            obstacles,
        })
        .boxed()
}

fn alphabet_doc() -> BoxedStrategy<AlphabetDoc> {
    (
        label(),
        opt(label()),
        model_doc(),
        prop::collection::vec(atom_doc(), 0..4),
        opt((num(), num()).prop_map(|(a, b)| [a, b])),
    )
        .prop_map(
            |(name, description, model, atoms, alpha_range)| AlphabetDoc {
                name,
                description,
                model,
                atoms,
                alpha_range,
            },
        )
        .boxed()
}

fn planner_doc() -> BoxedStrategy<PlannerDoc> {
    prop_oneof![
        (
            prop::collection::vec((num(), num(), num()).prop_map(|(a, b, c)| [a, b, c]), 0..3),
            num(),
            ident(),
            ident()
        )
            .prop_map(
                |(waypoints, speed, move_atom, turn_atom)| PlannerDoc::Waypoints {
                    waypoints,
                    speed,
                    move_atom,
                    turn_atom
                }
            ),
        (
            opt(ident()),
            opt(num()),
            opt(num()),
            opt(num()),
            opt(0usize..5000),
            opt(any::<bool>()),
            opt(any::<bool>()),
            opt(prop_oneof![Just(Guide::Map), Just(Guide::Potential)]),
        )
            .prop_map(
                |(sensor, v_max, k, epsilon, max_partial_plans, learn, use_bank, guide)| {
                    PlannerDoc::Pnmr(PnmrDoc {
                        sensor,
                        v_max,
                        k,
                        critical_radius: epsilon.map(|e| e * 2.0),
                        epsilon,
                        trace_distance: v_max,
                        trace_growth: k,
                        max_partial_plans,
                        learn,
                        use_bank,
                        guide,
                    })
                }
            ),
    ]
    .boxed()
}

fn mission_doc() -> BoxedStrategy<MissionDoc> {
    let head = (
        label(),
        opt(label()),
        opt(world_doc()),
        opt(0i64..100),
        (
            model_doc(),
            num(),
            prop::collection::vec(sensor_doc(), 0..3),
        ),
        prop::collection::vec(num(), 0..4),
        opt(num()),
        opt(prop::collection::vec(num(), 0..3)),
    );
    let tail = (
        opt(alphabet_doc()),
        opt(0i64..100),
        opt(prop::collection::vec((ident(), expr_src()), 0..3)),
        opt(prop::collection::vec(
            prop_oneof![
                (0i64..100).prop_map(|bank| PartialPlanItem::Bank(BankRef { bank })),
                partial_plan_doc().prop_map(PartialPlanItem::PartialPlan),
            ],
            0..3,
        )),
        opt(goal_doc()),
        opt(planner_doc()),
        (num(), num(), num(), opt(num()), any::<bool>()),
        prop::collection::vec(
            (opt(num()), ident(), any::<bool>()).prop_map(|(at, behavior, value)| CivDoc {
                at,
                behavior,
                value,
            }),
            0..3,
        ),
    );
    (head, tail)
        .prop_map(
            |(
                (
                    name,
                    description,
                    world,
                    world_id,
                    (model, radius, sensors),
                    start,
                    start_time,
                    start_readings,
                ),
                (
                    alphabet,
                    alphabet_id,
                    signals,
                    plan,
                    goal,
                    planner,
                    (tau, dt, max_time, sample_interval, off),
                    civ,
                ),
            )| MissionDoc {
                name,
                description,
                world,
                world_id,
                robot: Some(RobotDoc {
                    model,
                    radius,
                    sensors,
                }),
                start: Some(start),
                machines: None,
                start_time,
                start_readings,
                alphabet,
                alphabet_id,
                signals: signals.map(|mut s| {
                    s.sort_by(|a, b| a.0.cmp(&b.0));
                    s.dedup_by(|a, b| a.0 == b.0);
                    Signals(s)
                }),
                plan,
                goal,
                planner,
                tau,
                dt,
                max_time,
                civ,
                bank: {
                    let mut b = crate::doc::BankOptions::from(if off {
                        BankMode::Off
                    } else {
                        BankMode::Append
                    });
                    // Thresholds from the values drawn (so both forms are generated).
                    if !off && tau > 0.5 {
                        b.min_duration = Some(dt);
                        b.group_turn = Some(tau);
                    }
                    b
                },
                sample_interval,
            },
        )
        .boxed()
}

fn body_doc() -> BoxedStrategy<BankBody> {
    (
        prop::collection::vec(atom_doc(), 0..3),
        prop_oneof![
            behavior_doc().prop_map(|b| (Some(b), None)),
            partial_plan_doc().prop_map(|p| (None, Some(p))),
            Just((None, None)),
        ],
        opt(prop::collection::vec(num(), 0..3)),
    )
        .prop_map(
            |(atoms, (behavior, partial_plan), start_readings)| BankBody {
                atoms,
                behavior,
                partial_plan,
                start_readings,
            },
        )
        .boxed()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// JSON → text → JSON: the document printed in the notation reads back as
    /// the same document, and so does its JSON.
    #[test]
    fn generated_missions_round_trip(m in mission_doc()) {
        let json = serde_json::to_string(&m).unwrap();
        let from_json: MissionDoc = serde_json::from_str(&json).unwrap();
        let text = mission(&from_json);
        let back = parse_mission(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        prop_assert_eq!(back, from_json, "{}", text);
    }

    #[test]
    fn generated_alphabets_worlds_and_bodies_round_trip(
        a in alphabet_doc(), w in world_doc(), b in body_doc()
    ) {
        let text = alphabet(&a);
        prop_assert_eq!(parse_alphabet(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?, a);
        let text = world(&w);
        prop_assert_eq!(parse_world(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?, w);
        let text = bank_body(&b);
        prop_assert_eq!(parse_bank_body(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?, b);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Any text parses or is refused with a place inside it: no panic, no hang.
    #[test]
    fn any_text_is_read_or_refused_at_a_place_inside_it(s in "\\PC{0,300}") {
        if let Err(e) = parse_any(&s) {
            prop_assert!(e.line >= 1 && e.line <= s.lines().count().max(1) + 1, "{}", e);
        }
    }

    /// A printed mission with one character removed parses or is refused.
    #[test]
    fn a_damaged_mission_is_read_or_refused(m in mission_doc(), cut in any::<prop::sample::Index>()) {
        let text = mission(&m);
        let chars: Vec<char> = text.chars().collect();
        let i = cut.index(chars.len());
        let damaged: String = chars[..i].iter().chain(&chars[i + 1..]).collect();
        let _ = parse_mission(&damaged);
    }
}
