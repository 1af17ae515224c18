//! The live panel driven through its real widgets with egui_kittest (no window, no
//! display): the controls change the running session, pause, step and reset do what
//! they say, a click picks a particle (a fluid or a wall one), the comparison runs two simulations from one state,
//! a bad case file is an error in the window, and the 1D study follows its sliders.
//! The coarse dam break (Δx = 0.05 m, 200 particles) keeps every test to seconds.

use eframe::egui::{self, Key, Role};
use egui_kittest::{Harness, kittest::Queryable as _};
use sphlab::gui::{App, Start};
use sphlab::session::Status;
use sphlab::settings::Change;
use sphlab::study::consistency::{self, ConsistencyConfig, Distribution, Function, Region};
use sphlab::{Field, Kernel, Scheme};
use std::time::{Duration, Instant};

fn panel(paused: bool) -> Harness<'static, App> {
    panel_on("dam_break", vec![Change::Spacing(0.05)], paused)
}

/// The panel on a built-in case (or a case file) with these changes to its settings.
fn panel_on(case: &str, changes: Vec<Change>, paused: bool) -> Harness<'static, App> {
    let case = case.to_string();
    Harness::builder()
        .with_size(egui::vec2(1500.0, 950.0))
        .build_eframe(move |cc| {
            App::new(
                cc.egui_ctx.clone(),
                Start {
                    case: Some(case),
                    changes,
                    paused,
                    ..Default::default()
                },
            )
        })
}

/// Is every particle of the frame at a finite position?
fn finite_positions(frame: &sphlab::Frame) -> bool {
    frame
        .position
        .iter()
        .all(|x| x.x.is_finite() && x.y.is_finite())
}

/// The session's events so far, their texts.
fn event_texts(h: &Harness<'_, App>) -> Vec<String> {
    let shared = h.state().shared().unwrap();
    shared.events.iter().map(|e| e.text.clone()).collect()
}

/// A click of the primary button at `at` (pressed, then released, a frame each).
fn click(h: &mut Harness<'_, App>, at: egui::Pos2) {
    for pressed in [true, false] {
        h.event(egui::Event::PointerButton {
            pos: at,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: egui::Modifiers::NONE,
        });
        h.step();
    }
}

/// Step the panel until `done` holds of it (the worker runs on its own thread; a stuck
/// session fails here after two minutes, which no machine needs for these steps).
fn until(h: &mut Harness<'_, App>, what: &str, done: impl Fn(&App) -> bool) {
    let start = Instant::now();
    while !done(h.state()) {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the panel never showed {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
        h.step();
    }
}

fn report(app: &App) -> Option<&sphlab::session::Report> {
    app.latest.as_ref().map(|(_, r)| r)
}

/// Open a combo box by its label and choose an entry.
fn choose(h: &mut Harness<'_, App>, combo: &str, entry: &str) {
    h.get_by_role_and_label(Role::ComboBox, combo).click();
    h.step();
    h.step();
    h.get_by_label(entry).click();
    h.step();
    h.step();
}

#[test]
fn the_scheme_and_kernel_controls_switch_the_running_session() {
    let mut h = panel(false);
    until(&mut h, "a running session", |a| {
        report(a).is_some_and(|r| r.step > 5 && r.status == Status::Running)
    });
    assert_eq!(report(h.state()).unwrap().settings.scheme, Scheme::Fpm);
    choose(&mut h, "scheme", "kgf");
    choose(&mut h, "kernel", "quintic_spline");
    until(&mut h, "kgf with the quintic spline", |a| {
        report(a).is_some_and(|r| {
            r.settings.scheme == Scheme::Kgf && r.settings.kernel == Kernel::QuinticSpline
        })
    });
    let switched = report(h.state()).unwrap().step;
    // stepping continues with finite values
    until(&mut h, "twenty more steps", |a| {
        report(a).is_some_and(|r| r.step > switched + 20)
    });
    let (view, r) = h.state().latest.clone().unwrap();
    assert_eq!(
        (
            view.frame.approximation.scheme,
            view.frame.approximation.kernel
        ),
        (Scheme::Kgf, Kernel::QuinticSpline)
    );
    assert!(r.time.is_finite() && r.dt > 0.0);
    let p = view.frame.field(Field::Pressure).unwrap();
    assert!(p.iter().all(|v| v.is_finite()));
    assert!(finite_positions(&view.frame));
    // the switches are events of the session, marked on the plots
    let texts = event_texts(&h);
    let texts: Vec<&str> = texts.iter().map(String::as_str).collect();
    assert!(
        texts.contains(&"scheme = kgf") && texts.contains(&"kernel = quintic_spline"),
        "{texts:?}"
    );
}

#[test]
fn pause_single_step_and_reset_do_what_they_say() {
    let mut h = panel(true);
    until(&mut h, "the paused start", |a| {
        report(a).is_some_and(|r| r.status == Status::Paused && r.step == 0)
    });
    h.get_by_label("Step (Right)").click();
    until(&mut h, "one step", |a| {
        report(a).is_some_and(|r| r.step == 1)
    });
    h.key_press(Key::ArrowRight);
    until(&mut h, "a second step", |a| {
        report(a).is_some_and(|r| r.step == 2)
    });
    // paused, it stays at step 2
    for _ in 0..20 {
        std::thread::sleep(Duration::from_millis(10));
        h.step();
    }
    assert_eq!(report(h.state()).unwrap().step, 2);
    h.key_press(Key::Space);
    until(&mut h, "the run going on", |a| {
        report(a).is_some_and(|r| r.step > 10)
    });
    h.get_by_label("Pause (Space)").click();
    until(&mut h, "a pause", |a| {
        report(a).is_some_and(|r| r.status == Status::Paused)
    });
    let at = report(h.state()).unwrap().step;
    for _ in 0..20 {
        std::thread::sleep(Duration::from_millis(10));
        h.step();
    }
    assert_eq!(
        report(h.state()).unwrap().step,
        at,
        "a paused session stepped"
    );
    h.key_press(Key::R);
    until(&mut h, "the second run at t = 0", |a| {
        report(a).is_some_and(|r| r.run == 2 && r.step == 0 && r.time == 0.0)
    });
    assert_eq!(report(h.state()).unwrap().status, Status::Paused);
}

#[test]
fn a_click_picks_a_particle_and_shows_its_fields() {
    let mut h = panel(true);
    until(&mut h, "the first view", |a| {
        a.latest.is_some() && a.view.rect.is_some()
    });
    // let the layout settle (the panels size themselves over the first frames)
    for _ in 0..5 {
        h.step();
    }
    let (view, _) = h.state().latest.clone().unwrap();
    let id = 7;
    let at = h.state().screen_of(view.frame.position[id]).expect("drawn");
    h.event(egui::Event::PointerMoved(at));
    h.step();
    click(&mut h, at);
    assert_eq!(h.state().view.picked, Some(id as u32));
    // every field of the registry, and the neighbours within the support
    until(&mut h, "the picked particle's fields", |a| {
        a.latest.as_ref().is_some_and(|(v, _)| {
            v.neighbours.is_some()
                && v.frame.field(Field::FirstError).is_some()
                && v.frame.field(Field::Condition).is_some()
        })
    });
    h.step();
    assert!(h.query_by_label("first_error").is_some());
    assert!(h.query_by_label("condition").is_some());
    assert!(
        h.query_by_label_contains("fluid, ").is_some(),
        "the neighbour count"
    );
    let (view, _) = h.state().latest.clone().unwrap();
    let (fluid, _) = view.neighbours.clone().unwrap();
    assert!(fluid.len() >= 3, "{fluid:?}");
}

#[test]
fn a_click_picks_a_wall_particle_and_shows_what_its_wall_model_computed() {
    // the resting tank (Δx = 0.1 m, water 1 m deep), paused at its start: a click on the
    // floor's second layer, below the middle of the water, picks that wall particle; the
    // panel shows its wall model and the pressure Adami's walls extrapolated there
    let mut h = panel_on("hydrostatic_tank", vec![Change::Spacing(0.1)], true);
    until(&mut h, "the first view", |a| {
        a.latest.is_some() && a.view.rect.is_some()
    });
    for _ in 0..5 {
        h.step();
    }
    let (view, _) = h.state().latest.clone().unwrap();
    let f = &view.frame;
    let mut floor: Vec<f64> = f.walls.iter().map(|w| w.y).filter(|&y| y < 0.0).collect();
    floor.sort_by(|a, b| b.total_cmp(a));
    floor.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let second = floor[1];
    let k = (0..f.walls.len())
        .filter(|&k| (f.walls[k].y - second).abs() < 1e-9)
        .min_by(|&a, &b| {
            (f.walls[a].x - 1.0)
                .abs()
                .total_cmp(&(f.walls[b].x - 1.0).abs())
        })
        .expect("a floor particle below the middle");
    let at = h.state().screen_of(f.walls[k]).expect("drawn");
    h.event(egui::Event::PointerMoved(at));
    h.step();
    click(&mut h, at);
    assert_eq!(h.state().view.picked_wall, Some(k as u32));
    assert_eq!(h.state().view.picked, None);
    until(&mut h, "the wall particle's fields", |a| {
        a.latest
            .as_ref()
            .is_some_and(|(v, _)| v.frame.wall_field(Field::Density).is_some())
    });
    h.step();
    assert!(h.query_by_label("wall model").is_some());
    assert!(h.query_by_label("free_slip").is_some());
    assert!(
        h.query_all_by_label(&format!("{k}")).next().is_some(),
        "its number"
    );
    // what the panel shows is the wall model's value there: ρ0 g (H − y) extrapolated
    // from the water at rest, 1.5Δx below the floor (measured 1.1291e4 Pa, +0.081% off
    // the hydrostatic 1.1282e4 Pa; the bound is 1e-3)
    let (view, _) = h.state().latest.clone().unwrap();
    let p = view
        .frame
        .wall_field(Field::Pressure)
        .expect("the walls' pressure")[k];
    let exact = 1000.0 * 9.81 * (1.0 - second);
    assert!((p / exact - 1.0).abs() < 1e-3, "{p} against {exact}");
    // and a click off every particle unpicks it
    let off = h
        .state()
        .screen_of(nalgebra::Vector2::new(1.0, 1.4))
        .expect("drawn");
    click(&mut h, off);
    assert_eq!(h.state().view.picked_wall, None);
}

#[test]
fn compare_runs_two_simulations_from_one_state() {
    let mut h = panel(true);
    until(&mut h, "the paused start", |a| report(a).is_some());
    h.get_by_label("Step (Right)").click();
    until(&mut h, "one step", |a| {
        report(a).is_some_and(|r| r.step == 1)
    });
    // the second simulation: sph with the cubic spline (the case runs fpm)
    choose(&mut h, "with scheme", "sph");
    h.get_by_label("Fork and compare").click();
    until(&mut h, "a comparison", |a| {
        a.latest
            .as_ref()
            .is_some_and(|(v, r)| v.twin.is_some() && r.compare.is_some())
    });
    let (view, _) = h.state().latest.clone().unwrap();
    let twin = view.twin.as_ref().unwrap();
    // forked from one state: the same positions at the fork
    assert_eq!(twin.position, view.frame.position);
    assert_eq!(twin.approximation.scheme, Scheme::Sph);
    h.key_press(Key::Space);
    until(&mut h, "both stepping", |a| {
        report(a).is_some_and(|r| r.step > 20)
    });
    h.key_press(Key::Space);
    until(&mut h, "a pause", |a| {
        report(a).is_some_and(|r| r.status == Status::Paused)
    });
    let (view, _) = h.state().latest.clone().unwrap();
    let twin = view.twin.as_ref().unwrap();
    // in lockstep: the same step and time, and by now different states
    assert_eq!((twin.step, twin.time), (view.frame.step, view.frame.time));
    assert_ne!(twin.position, view.frame.position);
    assert!(h.query_by_label_contains("comparing with sph").is_some());
    // the difference pane: the colouring's field (pressure, linear) of the first
    // simulation less the second's, particle by particle
    h.step();
    let (view, _) = h.state().latest.clone().unwrap();
    let (a, b) = (
        view.frame.field(Field::Pressure).unwrap(),
        view.twin.as_ref().unwrap().field(Field::Pressure).unwrap(),
    );
    let want: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let drawn = h
        .state()
        .view
        .last_difference
        .clone()
        .expect("a difference pane");
    assert_eq!(drawn, want);
    assert!(
        drawn.iter().any(|d| d.abs() > 1.0),
        "the schemes' pressures differ by Pa"
    );
    // and on a logarithmic field, decades above round-off: a scheme's exact 0 floored at
    // 1e-16 (not 1e-300), the difference of the logarithms
    let d = sphlab::gui::view::difference(&[-300.0, -2.0, f64::NAN], &[-3.0, -16.5, -1.0], true);
    assert_eq!(d[..2], [-16.0 - -3.0, -2.0 - -16.0]);
    assert!(d[2].is_nan());
}

#[test]
fn a_bad_case_file_is_an_error_in_the_window() {
    let dir = std::env::temp_dir().join(format!("sphlab-gui-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    let good = include_str!("../cases/dam_break.toml");
    std::fs::write(&path, good.replace("spacing = 0.01", "spacing = -0.01")).unwrap();
    let mut h = panel(true);
    until(&mut h, "the first view", |a| report(a).is_some());
    h.get_by_role_and_label(Role::TextInput, "case file:")
        .focus();
    h.step();
    h.get_by_role_and_label(Role::TextInput, "case file:")
        .type_text(path.to_str().unwrap());
    h.step();
    h.get_by_label("Open").click();
    h.step();
    h.step();
    let e = h.state().error.clone().expect("an error is shown");
    assert!(
        e.contains("bad.toml") && e.contains("method.spacing"),
        "{e}"
    );
    assert!(h.query_by_label_contains("method.spacing").is_some());
    // the running case goes on
    assert_eq!(h.state().case, "dam_break");
    std::fs::remove_dir_all(dir).unwrap();
}

/// The 1D study the panel's page shows at its defaults with `particles`, run here from the
/// study's library with the settings written out (C1 on the paper's non-uniform particles,
/// the cubic spline, h = 1.2Δx, every scheme, the paper's split; the paper's first cell
/// width with its ten particles).
fn study_by_hand(particles: usize) -> consistency::ConsistencyReport {
    consistency::run(&ConsistencyConfig {
        particles,
        h_factors: vec![1.2],
        first_width: (particles == 10).then_some(consistency::PAPER_FIRST_WIDTH),
        functions: vec![Function::C1],
        distributions: vec![Distribution::Nonuniform],
        kernels: vec![Kernel::CubicSpline],
        schemes: Scheme::ALL.to_vec(),
        ..Default::default()
    })
    .unwrap()
}

/// The panel's curves (every scheme's f and f′ at every particle, bit for bit) are the
/// study's, and its table shows the study's largest errors per region.
fn shows_the_study(h: &Harness<'_, App>, want: &consistency::ConsistencyReport) {
    let got = h.state().study.report.clone().unwrap().unwrap();
    assert_eq!(got.cases.len(), want.cases.len());
    for (a, b) in got.cases.iter().zip(&want.cases) {
        assert_eq!((a.scheme, a.kernel, a.split), (b.scheme, b.kernel, b.split));
        assert_eq!(a.samples.len(), b.samples.len());
        for (p, q) in a.samples.iter().zip(&b.samples) {
            let bits = |s: &consistency::Sample| {
                [s.x, s.f_approx, s.df_approx, s.f_exact, s.df_exact].map(f64::to_bits)
            };
            assert_eq!(bits(p), bits(q), "{} at x = {}", a.label(), p.x);
        }
        // what the figures draw: f in the first, f′ in the second
        let (f, df) = (
            sphlab::gui::study::curve(a, false),
            sphlab::gui::study::curve(a, true),
        );
        let want_f: Vec<[f64; 2]> = b.samples.iter().map(|s| [s.x, s.f_approx]).collect();
        let want_df: Vec<[f64; 2]> = b.samples.iter().map(|s| [s.x, s.df_approx]).collect();
        assert_eq!((f, df), (want_f, want_df), "{}", a.label());
        for r in Region::ALL {
            if let Some((ef, ed)) = b.max_errors(Some(r)) {
                let text = format!("{ef:.2e}, {ed:.2e}");
                assert!(
                    h.query_all_by_label(&text).next().is_some(),
                    "{} {}: the table lacks {text}",
                    a.label(),
                    r.name()
                );
            }
        }
    }
}

#[test]
fn the_1d_study_follows_its_sliders() {
    let mut h = panel(true);
    h.get_by_label("1D study").click();
    h.step();
    h.step();
    shows_the_study(&h, &study_by_hand(10));
    h.get_by_role_and_label(Role::Slider, "particles")
        .set_value_accesskit(40.0);
    h.step();
    h.step();
    let after = study_by_hand(40);
    assert_eq!(after.cases[0].samples.len(), 40);
    shows_the_study(&h, &after);
    // and the 40 particles' study is not the 10's: the sums moved
    let ten = study_by_hand(10);
    assert_ne!(
        ten.cases[0].max_errors(None),
        after.cases[0].max_errors(None)
    );
}

#[test]
fn a_divergence_stops_the_run_shows_its_message_and_offers_a_reset() {
    // the dam break with a fixed step ~30x its acoustic limit (as the CLI's divergence test)
    let dir = std::env::temp_dir().join(format!("sphlab-gui-diverge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("diverge.toml");
    let good = include_str!("../cases/dam_break.toml");
    std::fs::write(&path, good.replace("[time]", "[time]\nfixed_dt = 1.0e-2")).unwrap();
    let mut h = panel_on(path.to_str().unwrap(), vec![Change::Spacing(0.05)], false);
    until(&mut h, "the divergence", |a| {
        report(a).is_some_and(|r| matches!(r.status, Status::Diverged(_)))
    });
    let at = report(h.state()).unwrap().step;
    h.step();
    assert!(h.query_by_label_contains("diverged at t = ").is_some());
    // stopped: no more steps
    for _ in 0..20 {
        std::thread::sleep(Duration::from_millis(10));
        h.step();
    }
    assert_eq!(report(h.state()).unwrap().step, at);
    h.get_by_label("Reset").click();
    until(&mut h, "the second run", |a| {
        report(a).is_some_and(|r| r.run == 2)
    });
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_trade_study_page_reads_a_study_and_shows_its_front_and_orders() {
    use sphlab::study::tradeoff::report::Report;
    use sphlab::study::tradeoff::{Family, Mode, plan, run_point};
    let dir = std::env::temp_dir().join(format!("sphlab-gui-tradeoff-{}", std::process::id()));
    let rows: Vec<_> = plan(Mode::Quick)
        .iter()
        .filter(|p| {
            p.family == Family::Smooth1d
                && p.kernel == sphlab::Kernel::CubicSpline
                && matches!(p.scheme, sphlab::Scheme::Sph | sphlab::Scheme::Fpm)
        })
        .map(|p| run_point(Mode::Quick, p, 1, false))
        .collect();
    let report = Report::new(rows);
    report.write(&dir).unwrap();
    let path = dir.join("tradeoff.json");
    let mut h = Harness::builder()
        .with_size(egui::vec2(1500.0, 950.0))
        .build_eframe(|cc| {
            App::new(
                cc.egui_ctx.clone(),
                Start {
                    changes: vec![Change::Spacing(0.05)],
                    paused: true,
                    tradeoff: true,
                    ..Default::default()
                },
            )
        });
    h.state_mut().tradeoff.path = path.to_str().unwrap().into();
    h.state_mut().tradeoff.report = None;
    h.run();
    assert!(
        h.query_by_label_contains("more accurate than every cheaper")
            .is_some()
    );
    assert!(
        h.query_by_label_contains("quick study, 24 points")
            .is_some()
    );
    // the page holds the study written: the same points, and the same front. JSON is read
    // back to within a unit in the last place (serde_json's default float parsing), so the
    // measured costs are compared to 1e-15 relative, and the labels expected below come
    // from the page's copy: a timing that lands on a half-way decimal (3.375e-6 s per pass
    // on a clock with microsecond ticks) can print as 3.37e-6 from one copy and 3.38e-6
    // from the other
    let Some(Ok(shown)) = &h.state().tradeoff.report else {
        panic!("the page did not read {}", path.display());
    };
    assert_eq!(shown.rows.len(), report.rows.len());
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * b.abs();
    for (a, b) in shown.rows.iter().zip(&report.rows) {
        assert_eq!(a.point, b.point);
        assert!(close(a.cost.seconds_per_step, b.cost.seconds_per_step));
        assert_eq!(
            a.errors.keys().collect::<Vec<_>>(),
            b.errors.keys().collect::<Vec<_>>()
        );
        for (k, e) in &a.errors {
            assert!(close(*e, b.errors[k]), "{k}: {e} against {}", b.errors[k]);
        }
    }
    let front = shown.fronts["smooth_1d/value"].clone();
    let orders = shown.orders.clone();
    // the cheapest point of the front is listed with its scheme, and fpm's order-2 value
    // convergence is in the orders table (1.95–1.98 measured, printed to two digits)
    let cost = format!("{:.2e}", front[0].cost);
    assert!(h.query_all_by_label(&cost).next().is_some(), "{cost}");
    let fpm_order = orders
        .iter()
        .find(|o| {
            o.scheme == sphlab::Scheme::Fpm
                && o.metric == "value_interior"
                && o.against == "spacing"
        })
        .unwrap()
        .order;
    assert!((fpm_order - 2.0).abs() < 0.1, "{fpm_order}");
    let shown = format!("{fpm_order:.2}");
    assert!(h.query_all_by_label(&shown).next().is_some(), "{shown}");
    // a file that is not a study is reported in the page, not a panic
    std::fs::write(&path, "{}").unwrap();
    h.state_mut().tradeoff.report = None;
    h.run();
    assert!(h.query_by_label_contains("not the tradeoff.json").is_some());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn every_fields_name_unit_and_description_has_the_panels_glyphs() {
    // The colour menu shows each field's name and, on hover, its unit and description:
    // a character the panel's fonts lack is drawn as a box (∇, ⟨⟩ and the subscript ᵢ
    // were, in egui's default fonts)
    let mut h = panel(true);
    h.run();
    let font = egui::FontId::proportional(14.0);
    let missing: Vec<(&str, String)> = h.ctx.fonts_mut(|f| {
        sphlab::fields::FIELDS
            .iter()
            .flat_map(|i| [i.name, i.unit, i.description])
            .flat_map(|s| s.chars().map(move |c| (s, c)))
            .filter(|&(_, c)| !f.has_glyph(&font, c))
            .map(|(s, c)| (s, c.to_string()))
            .collect()
    });
    assert!(missing.is_empty(), "{missing:?}");
}

#[test]
fn the_wall_model_and_shifting_switch_in_the_panel_mid_run() {
    // the Poiseuille channel with its no-slip walls, switched to free-slip, to dynamic
    // boundary particles and back from
    // the settings' "walls" menu while it runs: each switch is an event of the session
    // and the run steps on with finite values
    let mut h = panel_on("poiseuille", vec![], false);
    use sphlab::physics::walls::WallModel;
    until(&mut h, "a running channel", |a| {
        report(a).is_some_and(|r| r.step > 5 && r.status == Status::Running)
    });
    assert_eq!(report(h.state()).unwrap().settings.walls, WallModel::NoSlip);
    for (entry, model) in [
        ("free_slip", WallModel::FreeSlip),
        ("dynamic", WallModel::Dynamic),
        ("no_slip", WallModel::NoSlip),
    ] {
        choose(&mut h, "walls", entry);
        until(&mut h, entry, |a| {
            report(a).is_some_and(|r| r.settings.walls == model)
        });
        let switched = report(h.state()).unwrap().step;
        until(&mut h, "twenty more steps", |a| {
            report(a).is_some_and(|r| r.step > switched + 20)
        });
        let (view, r) = h.state().latest.clone().unwrap();
        assert!(r.time.is_finite() && r.dt > 0.0);
        assert!(
            view.frame
                .velocity
                .iter()
                .all(|v| v.x.is_finite() && v.y.is_finite())
        );
    }
    // and particle shifting on, from its toggle
    h.get_by_role_and_label(Role::CheckBox, "particle shifting")
        .click();
    until(&mut h, "shifting on", |a| {
        report(a).is_some_and(|r| r.settings.shifting)
    });
    let switched = report(h.state()).unwrap().step;
    until(&mut h, "twenty more steps", |a| {
        report(a).is_some_and(|r| r.step > switched + 20)
    });
    let (view, _) = h.state().latest.clone().unwrap();
    assert!(finite_positions(&view.frame));
    let texts = event_texts(&h);
    let texts: Vec<&str> = texts.iter().map(String::as_str).collect();
    assert!(
        [
            "walls = free_slip",
            "walls = dynamic",
            "walls = no_slip",
            "shifting = on",
        ]
        .iter()
        .all(|w| texts.contains(w)),
        "{texts:?}"
    );
}
