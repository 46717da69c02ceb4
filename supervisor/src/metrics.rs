//! The run's metrics (`metrics.json`): tracking, force, calibration, timing and the camera, all
//! computed from what the recorder kept of the log (by tick, so the same log gives the same
//! metrics however the recorder's polling interleaved the topics).

use std::path::Path;

use avatar_core::config::Config;
use avatar_core::summary::{CameraSummary, PlannerSummary, RtControlSummary, Summary, TabletIoSummary};
use nalgebra::{Isometry3, Point3, Vector3};
use serde_json::{Value, json};
use shm_types::{ArmState, CameraReport, DRAWING_ARM, RobotMode, RobotState, StopReason, ViewpointReport};

use crate::draw_cmd::{FollowedGoal, PEN_UP_GRACE_TICKS, TimedPoint, Track, Truth, pose};

/// Distance from each inked point to the commanded pen-down path (a polyline of the targets,
/// searched within a quarter second around the ink's time, both in the operator's time),
/// projected onto the paper plane. Consecutive targets more than `max_gap` ticks apart belong to
/// different strokes.
fn tracking_errors(
    commanded: &[TimedPoint],
    inked: &[TimedPoint],
    t_w_br: &Isometry3<f64>,
    t_br_paper: &Isometry3<f64>,
    max_gap: u64,
) -> Vec<f64> {
    let to_plane = |p_br: &Vector3<f64>| {
        let q = t_br_paper.inverse_transform_point(&Point3::from(*p_br));
        nalgebra::Vector2::new(q.x, q.y)
    };
    // The path's ticks and its points on the paper plane.
    let ticks: Vec<u64> = commanded.iter().map(|c| c.tick).collect();
    let path: Vec<nalgebra::Vector2<f64>> = commanded.iter().map(|c| to_plane(&c.p)).collect();
    let mut out = Vec::with_capacity(inked.len());
    let mut lo = 0usize;
    for &TimedPoint { tick: k, p: p_w } in inked {
        let p = to_plane(&t_w_br.inverse_transform_point(&Point3::from(p_w)).coords);
        while lo < path.len() && ticks[lo] + 250 < k {
            lo += 1;
        }
        let mut best = f64::INFINITY;
        let mut i = lo.saturating_sub(1);
        while i + 1 < path.len() && ticks[i] <= k + 250 {
            let (a, b) = (path[i], path[i + 1]);
            if ticks[i + 1].saturating_sub(ticks[i]) <= max_gap {
                let ab = b - a;
                let s =
                    if ab.norm_squared() > 0.0 { ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
                best = best.min((a + ab * s - p).norm());
            }
            i += 1;
        }
        if best.is_finite() {
            out.push(best);
        }
    }
    out
}

fn stats(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    (rms, v.iter().copied().fold(0.0, f64::max))
}

/// A process's summary in the run folder, `None` if it is missing or unreadable (a process that
/// did not get to write it: the metrics that need it are then `null`, and the run's outcome says
/// why).
fn summary<S: Summary>(out: &Path) -> Option<S> {
    S::read(out).ok()
}

/// The arms the robot stopped in `s` (a reflex, lost commands, a fault), with their index.
pub(crate) fn stopped_arms(s: &RobotState) -> impl Iterator<Item = (usize, &ArmState)> {
    s.arms.iter().enumerate().filter(|(_, a)| a.robot_mode() == RobotMode::Stopped)
}

/// `drawing` or `camera`.
pub(crate) fn arm_name(i: usize) -> &'static str {
    if i == DRAWING_ARM { "drawing" } else { "camera" }
}

/// The name of what stopped `a` (`StopReason::as_str`).
pub(crate) fn reason_name(a: &ArmState) -> &'static str {
    StopReason::from_u32(a.stop_reason).map_or("unknown", |r| r.as_str())
}

/// Mean, 10th percentile and minimum of `v` (`null` for an empty list).
fn mean_p10_min(v: Vec<f64>) -> Value {
    if v.is_empty() {
        return Value::Null;
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let min = v.iter().copied().fold(f64::INFINITY, f64::min);
    json!({"mean": mean, "p10": percentile(&v, 0.1), "min": min, "frames": v.len()})
}

/// What the drawing's frames showed a person (`camera::measure`, issue 25): the sheet's share of
/// the frame, the resolution on the paper at the pen tip and over the visible ink (px/mm), the
/// legible ink's share, and the planner's prediction of the ink's resolution against the frame
/// rendered a camera frame after its target (the arm's time to get there).
fn image_measures(frames: &[&CameraReport], viewpoints: &[&ViewpointReport], frame_ticks: u64) -> Value {
    let of = |f: fn(&CameraReport) -> f64, keep: fn(&CameraReport) -> bool| {
        mean_p10_min(frames.iter().filter(|r| keep(r)).map(|r| f(r)).collect())
    };
    let tip_in_view = frames.iter().filter(|r| r.px_per_mm_tip > 0.0).count();
    // The planner's prediction of the ink's resolution against the rendered frame's, where both
    // saw ink: for its target (frame k) in the frame after (the arm's time to get there), and for
    // the measured pose in the same frame (the view model alone, without the arm's tracking).
    let against = |at: u64, predicted: f64| {
        let r = frames.iter().find(|r| r.tick == at)?;
        (predicted > 0.0 && r.px_per_mm_ink > 0.0).then(|| predicted / r.px_per_mm_ink - 1.0)
    };
    let target = prediction_errors(
        viewpoints.iter().filter_map(|v| against(v.tick + frame_ticks, v.drawn_px_per_mm_target)).collect(),
    );
    let at_pose = prediction_errors(viewpoints.iter().filter_map(|v| against(v.tick, v.drawn_px_per_mm)).collect());
    json!({
        "sheet_share": of(|r| r.sheet_share, |_| true),
        "px_per_mm_tip": of(|r| r.px_per_mm_tip, |r| r.px_per_mm_tip > 0.0),
        "tip_in_view_fraction": if frames.is_empty() { 0.0 } else { tip_in_view as f64 / frames.len() as f64 },
        "px_per_mm_ink": of(|r| r.px_per_mm_ink, |r| r.px_per_mm_ink > 0.0),
        "px_per_mm_ink_least": of(|r| r.px_per_mm_ink_min, |r| r.px_per_mm_ink > 0.0),
        "legible_ink_fraction": of(|r| r.legible_ink_fraction, |_| true),
        "readable_quality_mean": if viewpoints.is_empty() {
            Value::Null
        } else {
            json!(viewpoints.iter().map(|v| v.readable_quality).sum::<f64>() / viewpoints.len() as f64)
        },
        "predicted_px_per_mm_error": target,
        "predicted_px_per_mm_error_at_pose": at_pose,
    })
}

/// The median relative error, the 90th percentile of its size and the share within 10 % (`null`s
/// for none).
fn prediction_errors(errors: Vec<f64>) -> Value {
    if errors.is_empty() {
        return json!({"median": null, "abs_p90": null, "within_10_percent": null});
    }
    let abs: Vec<f64> = errors.iter().map(|e| e.abs()).collect();
    let within = abs.iter().filter(|e| **e <= 0.1).count() as f64 / abs.len() as f64;
    json!({
        "median": percentile(&errors, 0.5),
        "abs_p90": percentile(&abs, 0.9),
        "within_10_percent": within,
    })
}

/// The `p` quantile (0..=1) of `v` (`avatar_core::quantile`, NumPy's default); 0 for an empty
/// list.
fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() { 0.0 } else { avatar_core::quantile::quantile(v, p) }
}

pub fn metrics(
    cfg: &Config,
    mode: &str,
    camera: &str,
    planner_restarts: u32,
    t: &Track,
    shape: &str,
    out: &Path,
) -> Result<Value, String> {
    let dt = cfg.run.period_us as f64 * 1e-6;
    let t_w_br = cfg.scene.drawing_arm.base.to_isometry();
    let t_w_paper_true = cfg.scene.paper.nominal.to_isometry() * cfg.sim.paper_error.to_isometry();
    let t_br_true = t_w_br.inverse() * t_w_paper_true;
    let cal = t.calibration.filter(|c| c.valid == 1).map(|c| pose(&c.t_br_paper));
    let t_br_paper = cal.unwrap_or(t_br_true);
    let (offset_mm, tilt_deg) = match cal {
        Some(c) => {
            let (n_fit, n_true) = (c.rotation * Vector3::z(), t_br_true.rotation * Vector3::z());
            let d = n_true.dot(&(c.translation.vector - t_br_true.translation.vector));
            (d.abs() * 1e3, n_fit.angle(&n_true).to_degrees())
        }
        None => (f64::NAN, f64::NAN),
    };
    // Everything by tick, within [teleoperation start, end of drawing): the same log gives the
    // same metrics, however the recorder's polling interleaved the topics.
    let (t0, t1) = (t.teleop_start_tick.unwrap_or(u64::MAX), t.done_tick.unwrap_or(u64::MAX));
    let window = t.truths.iter().filter(|s| s.tick >= t0 && s.tick < t1);
    let inked: Vec<TimedPoint> =
        window.clone().filter(|s| s.inking).map(|s| TimedPoint { tick: s.tick, p: s.tip_w }).collect();
    // The state of tick k follows the command of tick k - 1.
    let at = |v: &Vec<f64>, k: u64| v.get(k.saturating_sub(1) as usize).copied().unwrap_or(0.0);
    let rt: Option<RtControlSummary> = summary(out);
    let sim: Option<avatar_core::summary::SimSummary> = summary(out);
    // rt-control follows the operator's path on its own clock, at least `lookahead` ticks late
    // (so that the pen is down when a stroke starts) and later where the arm's limits slow it:
    // pen-up rules and the tracking are judged against the operator's time it followed.
    let lookahead = rt.as_ref().map_or(0, |r| r.lookahead_ticks);
    let followed = followed_ticks(t, t0, lookahead);
    let followed_at = |k: u64| {
        k.checked_sub(t0).and_then(|i| followed.get(i as usize).copied()).unwrap_or_else(|| k.saturating_sub(lookahead))
    };
    let down_at = |k: u64| t.target_down.get(followed_at(k) as usize).copied().unwrap_or(false);
    let in_operator_time = |v: &[TimedPoint]| -> Vec<TimedPoint> {
        v.iter().map(|x| TimedPoint { tick: followed_at(x.tick), p: x.p }).collect()
    };
    let (mut force_err2, mut force_n, mut contact_ticks) = (0.0, 0u64, 0u64);
    let (mut ink_while_up, mut lift_max, mut lifting_since, mut last_down_tick) = (0u64, 0u64, None::<u64>, 0u64);
    let mut prev_down = false;
    for &Truth { tick: k, in_contact: contact, inking, normal_force_n: force, .. } in window {
        let down = down_at(k);
        if down {
            last_down_tick = k;
            lifting_since = None;
        } else if prev_down {
            lifting_since = Some(k);
        }
        prev_down = down;
        if contact {
            contact_ticks += 1;
            let f_d = at(&t.force_d, k);
            if f_d > 0.0 {
                force_err2 += (force - f_d).powi(2);
                force_n += 1;
            }
        }
        if inking && !down && k > last_down_tick + PEN_UP_GRACE_TICKS {
            ink_while_up += 1;
        }
        if let (Some(since), false) = (lifting_since, contact) {
            lift_max = lift_max.max(k - since);
            lifting_since = None;
        }
    }
    // The commanded path: the operator's pen-down targets.
    let commanded: Vec<TimedPoint> =
        t.operator.iter().filter(|o| o.pen_down).map(|o| TimedPoint { tick: o.tick, p: o.tip_br }).collect();
    let inked_op = in_operator_time(&inked);
    // Targets come every 5 ms: 20 ms without one is a new stroke. A live pen's targets are at its
    // samples' times, which pause while the pen rests or its reports stall (a stroke ends there
    // with a pen-up target, after the page's stale time at the latest).
    let stroke_gap = if t.live_offset.is_some() { 250 } else { 20 };
    let errs = tracking_errors(&commanded, &inked_op, &t_w_br, &t_br_paper, stroke_gap);
    // The shaped goal while pressing, against the operator's path (what the limits did not let the
    // arm follow), and the ink against the shaped goal's path (the controller's own error).
    let pressing: Vec<TimedPoint> = t
        .goals
        .iter()
        .filter(|g| g.pressing && g.tick >= t0 && g.tick < t1)
        .map(|g| TimedPoint { tick: g.tick, p: g.tip_br })
        .collect();
    let pressing_w: Vec<TimedPoint> = pressing
        .iter()
        .map(|x| TimedPoint { tick: x.tick, p: t_w_br.transform_point(&Point3::from(x.p)).coords })
        .collect();
    let (shaped_rms, shaped_max) =
        stats(&tracking_errors(&commanded, &in_operator_time(&pressing_w), &t_w_br, &t_br_paper, stroke_gap));
    let (ctl_rms, ctl_max) = stats(&tracking_errors(&in_operator_time(&pressing), &inked_op, &t_w_br, &t_br_paper, 20));
    let coverage = ink_coverage(cfg, &commanded, &t_w_br, &t_w_paper_true, &out.join("ink.png"));
    // The drawing alone, the calibration touches left out (the study's shape distance): a missing
    // canvas leaves no strokes.png, and the metrics say so with `files.strokes` null.
    let strokes = write_strokes(cfg, &inked, &t_w_paper_true, &out.join("ink.png"), &out.join("strokes.png"));
    let lag = lag_behind_operator(t, t0, t1, &followed);
    let (rms, max) = stats(&errs);
    // tablet-io's samples left out (read from a recording, or rejected while streaming).
    let tablet: Option<TabletIoSummary> = summary(out);
    let rejected_samples = tablet.as_ref().map_or(0, |t| t.rejected);
    let lost = t.last_state.map_or(0, |s| s.arms.iter().map(|a| a.lost_commands).sum::<u64>());
    let completion = match (t.teleop_start_tick, t.done_tick) {
        (Some(a), Some(b)) => (b - a) as f64 * dt,
        _ => 0.0,
    };
    // The camera: frames within the drawing window; step times over every frame.
    let frames: Vec<&ViewpointReport> = t.viewpoints.iter().filter(|v| v.tick >= t0 && v.tick < t1).collect();
    let quality_mean =
        if frames.is_empty() { 0.0 } else { frames.iter().map(|v| v.quality).sum::<f64>() / frames.len() as f64 };
    let visible = if frames.is_empty() {
        0.0
    } else {
        frames.iter().filter(|v| v.pen_tip_visible == 1).count() as f64 / frames.len() as f64
    };
    // The rendered view: the share of the inked sheet each frame of the drawing showed.
    let drawing_frames: Vec<&CameraReport> = t.camera_frames.iter().filter(|r| r.tick >= t0 && r.tick < t1).collect();
    let view: Vec<f64> = drawing_frames.iter().map(|r| r.visible_ink_fraction).collect();
    let view_mean = (!view.is_empty()).then(|| view.iter().sum::<f64>() / view.len() as f64);
    let view_min = view.iter().copied().reduce(f64::min);
    let seen = image_measures(&drawing_frames, &frames, cfg.planner.frame_ticks);
    let camera_summary: Option<CameraSummary> = summary(out);
    let step_ms: Vec<f64> = t.viewpoints.iter().map(|v| v.step_ns as f64 * 1e-6).collect();
    let step_max = step_ms.iter().copied().fold(0.0, f64::max);
    let (step_p50, step_p99) = (percentile(&step_ms, 0.5), percentile(&step_ms, 0.99));
    let planner: Option<PlannerSummary> = summary(out);
    let last_vp = t.viewpoints.last();
    // An arm the robot stopped (a reflex, a fault) by the end of the run, with what stopped it.
    let period_ns = cfg.run.period_us * 1000;
    let arms_stopped: Vec<Value> = t
        .last_state
        .iter()
        .flat_map(stopped_arms)
        .map(|(i, a)| {
            json!({
                "arm": arm_name(i),
                "reason": reason_name(a),
                "time_s": a.stop_tick as f64 * period_ns as f64 * 1e-9,
                "joint": (a.stop_joint > 0).then_some(a.stop_joint),
                "value": a.stop_value,
            })
        })
        .collect();
    // The longest time the camera went without a frame (a planner restart, say), s.
    let hold_ticks = t.viewpoints.windows(2).map(|w| w[1].tick.saturating_sub(w[0].tick)).max().unwrap_or(0);
    Ok(json!({
        "shape": shape,
        "mode": mode,
        "camera": camera,
        "viewpoint_quality_mean": quality_mean,
        "viewpoint_frames": frames.len(),
        "pen_tip_visible_fraction": visible,
        "planner_step_ms": {"p50": step_p50, "p99": step_p99, "max": step_max},
        "planner_overruns": last_vp.map_or(0, |v| v.overruns),
        "planner_stale_frames": last_vp.map_or(0, |v| v.stale_frames),
        "planner_unreachable_frames": last_vp.map_or(0, |v| v.unreachable_frames),
        "planner_restarts": planner_restarts,
        "camera_hold_max_s": hold_ticks as f64 * dt,
        "camera_clearance_min_m": t.viewpoints.iter().map(|v| v.clearance_arm_m).fold(0.5, f64::min),
        "camera_clearance_violations": frames.iter().filter(|v| v.clearance_arm_m < cfg.planner.clearance_arm_m).count(),
        "planner_refused_keys": planner.as_ref().map(|p| p.refused_keys),
        "visible_ink_fraction_mean": view_mean,
        "visible_ink_fraction_min": view_min,
        "view": seen,
        "video_frames": t.video_frames,
        "video": camera_summary.as_ref().map(|c| json!({
            "frames": c.frames,
            "size": [c.width, c.height],
            "kbit_s": c.video_kbit_s,
            "keyframes": c.keyframes,
            "missing_frames": c.video_missing_frames,
            "skipped_frames": c.skipped_frames,
            "render_ms": c.render_ms,
            "encode_ms": c.encode_ms,
        })),
        "camera_frame_waits_timed_out": rt.as_ref().map(|r| r.view_waits_timed_out),
        "camera_targets": t.camera_targets,
        "arms_stopped": arms_stopped,
        "camera_waits_timed_out": rt.as_ref().map(|r| r.camera_waits_timed_out),
        "camera_held_s": rt.as_ref().map(|r| r.camera_held_ticks as f64 * dt),
        "completion_time_s": completion,
        "tracking_rms_mm": rms * 1e3,
        "tracking_max_mm": max * 1e3,
        "tracking_samples": errs.len(),
        "ink_coverage": coverage,
        "lag_ms": lag.behind_ticks.p50 * dt * 1e3,
        "lag_ms_p99": lag.behind_ticks.p99 * dt * 1e3,
        "lag_ms_max": lag.behind_ticks.max * dt * 1e3,
        "lookahead_ms": lookahead as f64 * dt * 1e3,
        "lag_distance_mm": {"p50": lag.distance_m.p50 * 1e3, "p99": lag.distance_m.p99 * 1e3, "max": lag.distance_m.max * 1e3},
        "shaped_path_deviation_mm": {"rms": shaped_rms * 1e3, "max": shaped_max * 1e3},
        "controller_tracking_mm": {"rms": ctl_rms * 1e3, "max": ctl_max * 1e3},
        "force_rms_n": if force_n > 0 { (force_err2 / force_n as f64).sqrt() } else { 0.0 },
        "contact_time_s": contact_ticks as f64 * dt,
        "calibration_offset_mm": offset_mm,
        "calibration_tilt_deg": tilt_deg,
        "lost_commands": lost,
        "rejected_inputs": t.last_feedback.map_or(0, |f| f.rejected_inputs) + rejected_samples,
        "rejected_samples": tablet.as_ref().map(|t| t.rejected),
        "log_gaps": t.gaps,
        "ink_while_pen_up_ticks": ink_while_up,
        "pen_lift_max_ms": lift_max as f64 * dt * 1e3,
        "cycle_compute_us": rt.as_ref().map(|r| r.cycle_compute_us),
        "wakeup_latency_us": rt.as_ref().map(|r| r.wakeup_latency_us),
        // The drawing arm's link: how it was commanded and the round trip the simulator measured
        // (a state's send to its answer's arrival).
        "drawing_transport": sim.as_ref().and_then(|s| s.arms.first()).map(|a| a.transport.clone()),
        "fci_round_trip_us": sim.as_ref().and_then(|s| s.arms.first()).filter(|a| a.transport == "fci").map(|a| a.round_trip_us),
        "robot_errors": rt.as_ref().map(|r| r.robot_errors.clone()),
        "operator": tablet.as_ref().and_then(|t| t.operator),
        "teleoperation_start_s": t.teleop_start_tick.map(|k| k as f64 * dt),
        "files": {"drawing": "drawing.png", "strokes": strokes.then_some("strokes.png"), "log": "log.mcap"},
    }))
}

/// Writes `out_png`: the canvas `ink_png` with only the ink within the pen's width (and 2 pixels)
/// of where the tip inked during the drawing (`inked`: tick, tip in the world), so the
/// calibration's touches are left out. Whether it was written.
fn write_strokes(
    cfg: &Config,
    inked: &[TimedPoint],
    t_w_paper_true: &Isometry3<f64>,
    ink_png: &Path,
    out_png: &Path,
) -> bool {
    let Ok((mut buf, w, h)) = crate::gray_png::read(ink_png) else { return false };
    let px = cfg.sim.canvas_pixel_m;
    let r = (cfg.scene.pen.width_m / px).ceil() as i64 + 2;
    let mut keep = vec![false; buf.len()];
    let t_paper_w = t_w_paper_true.inverse();
    let mut last = (i64::MIN, i64::MIN);
    for &TimedPoint { p: p_w, .. } in inked {
        let p = t_paper_w.transform_point(&Point3::from(p_w));
        let (c, row) = ((p.x / px).floor() as i64, (p.y / px).floor() as i64);
        if (c, row) == last {
            continue;
        }
        last = (c, row);
        for dr in -r..=r {
            for dc in -r..=r {
                let (cc, rr) = (c + dc, row + dr);
                if dc * dc + dr * dr <= r * r && (0..w as i64).contains(&cc) && (0..h as i64).contains(&rr) {
                    keep[rr as usize * w + cc as usize] = true;
                }
            }
        }
    }
    for (v, k) in buf.iter_mut().zip(&keep) {
        if !k {
            *v = 255;
        }
    }
    let write = || -> Result<(), String> {
        let bytes = crate::gray_png::encode(&buf, w, h)?;
        avatar_core::whole_file::write(out_png, &bytes).map_err(|e| e.to_string())
    };
    match write() {
        Ok(()) => true,
        Err(e) => {
            eprintln!("avatar: writing {}: {e}", out_png.display());
            false
        }
    }
}

/// The share of the operator's pen-down path (during teleoperation, consecutive targets at most
/// 20 ms apart, sampled every 0.25 mm) that has ink within the pen's width of it on the canvas
/// (`ink.png`, pixel (col, row) at the true paper's (x, y)); `None` without a canvas or a path.
fn ink_coverage(
    cfg: &Config,
    commanded: &[TimedPoint],
    t_w_br: &Isometry3<f64>,
    t_w_paper_true: &Isometry3<f64>,
    ink_png: &Path,
) -> Option<f64> {
    let (buf, w, h) = crate::gray_png::read(ink_png).ok()?;
    let (w, h) = (w as i64, h as i64);
    let px = cfg.sim.canvas_pixel_m;
    let radius_px = (cfg.scene.pen.width_m / px).ceil() as i64;
    let inked = |x: f64, y: f64| {
        let (c, r) = ((x / px).floor() as i64, (y / px).floor() as i64);
        for dr in -radius_px..=radius_px {
            for dc in -radius_px..=radius_px {
                let (cc, rr) = (c + dc, r + dr);
                if dc * dc + dr * dr <= radius_px * radius_px
                    && (0..w).contains(&cc)
                    && (0..h).contains(&rr)
                    && buf[(rr * w + cc) as usize] < 128
                {
                    return true;
                }
            }
        }
        false
    };
    let t_paper_br = t_w_paper_true.inverse() * t_w_br;
    let on_paper = |p: &Vector3<f64>| t_paper_br.transform_point(&Point3::from(*p)).coords;
    let (mut covered, mut total) = (0u64, 0u64);
    for pair in commanded.windows(2) {
        let (TimedPoint { tick: k0, p: a }, TimedPoint { tick: k1, p: b }) = (pair[0], pair[1]);
        if k1 - k0 > 20 {
            continue;
        }
        let (a, b) = (on_paper(&a), on_paper(&b));
        let steps = ((b - a).xy().norm() / px).ceil().max(1.0) as usize;
        for i in 0..steps {
            let p = a + (b - a) * (i as f64 / steps as f64);
            total += 1;
            covered += inked(p.x, p.y) as u64;
        }
    }
    (total > 0).then(|| covered as f64 / total as f64)
}

/// The operator's tick that rt-control's clock followed at each tick from `t0` on (index `k -
/// t0`), from the feedback; `k - lookahead` where it reported none.
fn followed_ticks(t: &Track, t0: u64, lookahead: u64) -> Vec<u64> {
    let mut out: Vec<u64> = Vec::new();
    for g in t.goals.iter().filter(|g| g.tick >= t0) {
        let i = (g.tick - t0) as usize;
        let f = if g.operator_tick > 0 { g.operator_tick } else { g.tick.saturating_sub(lookahead) };
        let last = out.last().copied().unwrap_or(f);
        if out.len() < i {
            out.resize(i, last);
        }
        if out.len() == i {
            out.push(f);
        }
    }
    out
}

/// The median, 99th percentile and largest of some values.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Spread {
    p50: f64,
    p99: f64,
    max: f64,
}

impl Spread {
    /// Of `v` (all 0 for none).
    fn of(v: &[f64]) -> Self {
        Spread { p50: percentile(v, 0.5), p99: percentile(v, 0.99), max: v.iter().copied().fold(0.0, f64::max) }
    }
}

/// How far the shaped goal lagged behind the operator.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Lag {
    /// Behind the operator's clock, ticks.
    behind_ticks: Spread,
    /// Between the goal and the operator's latest target at the same tick, m.
    distance_m: Spread,
}

/// How far the shaped goal lags behind the operator over teleoperation ticks `[t0, t1)`: the
/// time behind the operator's clock (`followed`, from [`followed_ticks`]), and the distance
/// between the goal and the operator's latest target at the same tick.
fn lag_behind_operator(t: &Track, t0: u64, t1: u64, followed: &[u64]) -> Lag {
    let goals: Vec<&FollowedGoal> = t.goals.iter().filter(|g| g.tick >= t0 && g.tick < t1).collect();
    if goals.is_empty() || t.operator.is_empty() {
        return Lag::default();
    }
    // The operator's target held at each tick from the first one on.
    let k_first = t.operator[0].tick;
    let k_last = goals.last().map_or(k_first, |g| g.tick);
    let mut held = Vec::with_capacity((k_last.saturating_sub(k_first) + 1) as usize);
    let mut j = 0;
    for k in k_first..=k_last {
        while j + 1 < t.operator.len() && t.operator[j + 1].tick <= k {
            j += 1;
        }
        held.push(t.operator[j].tip_br);
    }
    let at = |k: u64| held.get(k.checked_sub(k_first)? as usize).copied();
    let dist: Vec<f64> = goals.iter().filter_map(|g| at(g.tick).map(|p| (p - g.tip_br).norm())).collect();
    let behind: Vec<f64> = goals
        .iter()
        .filter_map(|g| followed.get((g.tick - t0) as usize).map(|f| g.tick.saturating_sub(*f) as f64))
        .collect();
    Lag { behind_ticks: Spread::of(&behind), distance_m: Spread::of(&dist) }
}
