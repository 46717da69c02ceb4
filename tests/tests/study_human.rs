//! `avatar study human` with a person played by headless Chromium: the session's page shows the
//! reference shape, the person draws it with a pen and finishes, the page asks the questionnaire,
//! the answers and the trial join the study's tables, and the report has the questionnaire's
//! figure. A second participant gets the other order of the two conditions.

use std::time::Duration;

use tests::cdp::Browser;
use tests::{Draw, config, scratch};

/// The page draws a short stroke across the pad's middle at a person's pace and finishes.
/// On `tab` (opened on the session's URL once; after the first drawing the page reloads itself
/// into the next run, whose id differs from `previous_run`): the drawing and the answers; the run's
/// id.
fn draw_and_answer(
    b: &mut Browser,
    tab: &tests::cdp::Tab,
    previous_run: &str,
    values: &str,
    shots: &std::path::Path,
) -> String {
    b.wait_for(
        tab,
        &format!(
            "window.avatar && avatar.role === 'driver' && !!avatar.config && avatar.config.run !== '{previous_run}'"
        ),
        Duration::from_secs(90),
        "the page drives this run (it followed the session into it by itself)",
    );
    b.wait_for(
        tab,
        "!!avatar.config && !!avatar.config.reference && !!avatar.config.questionnaire",
        Duration::from_secs(10),
        "the page has the reference shape and the questionnaire",
    );
    b.wait_for(tab, "avatar.phase === 'teleoperation'", Duration::from_secs(150), "the robot is ready to draw");
    let r = b.eval(tab, "(() => { const r = document.getElementById('pad').getBoundingClientRect(); return [r.left, r.top, r.width, r.height]; })()");
    let f = |i: usize| r[i].as_f64().unwrap();
    let (l, t, w, h) = (f(0), f(1), f(2), f(3));
    let y = t + 0.5 * h;
    let start = std::time::Instant::now();
    while start.elapsed() < Duration::from_millis(1200) {
        b.pen(tab, "mouseMoved", l + 0.3 * w, y, 0.0, (0.0, 0.0));
        std::thread::sleep(Duration::from_millis(10));
    }
    b.pen(tab, "mousePressed", l + 0.3 * w, y, 0.6, (0.0, 0.0));
    let start = std::time::Instant::now();
    loop {
        let u = (start.elapsed().as_secs_f64() / 2.0).min(1.0);
        b.pen(tab, "mouseMoved", l + (0.3 + 0.3 * u) * w, y, 0.6, (0.0, 0.0));
        if u >= 1.0 {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    b.pen(tab, "mouseReleased", l + 0.6 * w, y, 0.0, (0.0, 0.0));
    std::thread::sleep(Duration::from_millis(500));
    b.screenshot(tab, &shots.join("drawn.png"));
    b.eval(tab, "(avatar.finish(), avatar.finish())");
    b.wait_for(tab, "avatar.questionnaireShown", Duration::from_secs(10), "the questionnaire is shown");
    b.screenshot(tab, &shots.join("questionnaire.png"));
    // The person answers through the form: a choice per item, then the button.
    let answered = b.eval(
        tab,
        &format!(
            "(() => {{ const v = {values}; const items = avatar.config.questionnaire.items;
               items.forEach((it, i) => {{ const r = document.querySelector(`input[name='${{it.id}}'][value='${{v[i % v.length]}}']`);
                 r.click(); }});
               const b = document.getElementById('q-submit'); const ok = !b.disabled; b.click(); return ok; }})()"
        ),
    );
    assert_eq!(answered, serde_json::Value::Bool(true), "every item answered enables the button");
    b.wait_for(tab, "avatar.answersSaved", Duration::from_secs(10), "the console saved the answers");
    b.eval(tab, "avatar.config.run").as_str().unwrap().to_string()
}

#[test]
fn a_participant_draws_through_the_page_answers_and_joins_the_study() {
    let dir = scratch("study-human");
    let cfg = config(&dir, &[]);
    let study = dir.join("study");
    let mut b = Browser::launch(&dir);
    let mut orders = vec![];
    for (participant, values) in [("P01", "[7, 3, 9, 5]"), ("P02", "[4, 6, 8, 2]")] {
        let args = [
            "human",
            "--participant",
            participant,
            "--out",
            study.to_str().unwrap(),
            "--shapes",
            "line",
            "--conditions",
            "st,au",
            "--training",
            "none",
            "--listen",
            "127.0.0.1:0",
            "--config",
            cfg.to_str().unwrap(),
        ];
        let run = Draw::start_command("study", &args, &dir);
        let line = run.wait_for("the page for the whole session: ");
        let url = line.split("session: ").nth(1).unwrap().trim().to_string();
        orders.push(line.split("in the order ").nth(1).unwrap().split(';').next().unwrap().to_string());
        // Two conditions, one shape each: two drawings on one page, a questionnaire after each.
        run.wait_for("draw the line shown on the page");
        let tab = b.open(&url);
        let mut previous = String::new();
        for _ in 0..2 {
            previous = draw_and_answer(&mut b, &tab, &previous, values, &dir);
        }
        b.close(tab);
        let (status, stdout, stderr) = run.finish(Duration::from_secs(120));
        assert!(status.success(), "{stdout}\n{stderr}");
    }
    assert_eq!(orders, ["ST, AU", "AU, ST"], "counterbalanced");
    let trials = std::fs::read_to_string(study.join("trials.csv")).unwrap();
    let rows: Vec<&str> = trials.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "{trials}");
    for r in &rows {
        let f: Vec<&str> = r.split(',').collect();
        assert!(f[0] == "P01" || f[0] == "P02", "{r}");
        assert_eq!(f[5], "completed", "{r}");
        let i2: f64 = f[11].parse().unwrap_or_else(|_| panic!("no I2 in {r}"));
        assert!(i2.is_finite() && i2 > 0.0, "{r}");
    }
    let answers = std::fs::read_to_string(study.join("questionnaire.csv")).unwrap();
    assert_eq!(answers.lines().count(), 1 + 2 * 2 * 4, "{answers}");
    assert!(
        answers.contains("P01,st,mental_demand,7.0") && answers.contains("P02,au,physical_demand,6.0"),
        "{answers}"
    );
    let summary = std::fs::read_to_string(study.join("summary.md")).unwrap();
    assert!(summary.contains("## The questionnaire") && summary.contains("| visual_feedback |"), "{summary}");
    assert!(study.join("figures/questionnaire.png").is_file());
    // A participant id is used once.
    let again = std::process::Command::new(tests::bin("avatar"))
        .args([
            "study",
            "human",
            "--participant",
            "P01",
            "--out",
            study.to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("already has a session"));
}
