//! Pins the wire layout of every payload. A change here is a protocol change: every process of a
//! stack must be rebuilt together, and this test must be updated on purpose.

use core::mem::{align_of, offset_of, size_of};

use shm_types::*;

#[test]
fn ink_deltas_are_checked_against_their_canvas() {
    let mut d = InkDelta { width: 10, height: 10, count: 2, ..Default::default() };
    d.pixels[0] = 5;
    d.pixels[1] = 99;
    assert!(d.validate().is_ok());
    d.pixels[1] = 100;
    assert!(matches!(d.validate(), Err(ValidationError::OutOfRange { field: "pixels", index: 1, .. })));
    assert!(InkDelta { count: INK_DELTA_MAX as u32 + 1, ..d }.validate().is_err());
    assert!(InkDelta { more: 2, count: 0, ..d }.validate().is_err());
    let mut r = CameraReport { visible_ink_fraction: 0.5, ..Default::default() };
    r.t_w_cam = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    assert!(r.validate().is_ok());
    assert!(CameraReport { visible_ink_fraction: f64::NAN, ..r }.validate().is_err());
}

#[test]
fn sizes_and_alignment_are_pinned() {
    assert_eq!((size_of::<Header>(), align_of::<Header>()), (16, 8));
    assert_eq!((size_of::<ArmState>(), align_of::<ArmState>()), (376, 8));
    assert_eq!((size_of::<RobotState>(), align_of::<RobotState>()), (784, 8));
    assert_eq!((size_of::<TorqueCommand>(), align_of::<TorqueCommand>()), (144, 8));
    assert_eq!((size_of::<SimTruth>(), align_of::<SimTruth>()), (128, 8));
    // The console's messages (issue 11): header, the tablet sample (u64, five f64, two u32), seq,
    // page_event_ns, four u32; no implicit padding.
    assert_eq!((size_of::<ConsolePen>(), align_of::<ConsolePen>()), (16 + 56 + 8 + 8 + 4 * 4, 8));
    assert_eq!((size_of::<CameraKey>(), align_of::<CameraKey>()), (16 + 4 * 2 + 8, 8));
    assert_eq!((size_of::<KeyframeRequest>(), align_of::<KeyframeRequest>()), (16 + 8, 8));
}

#[test]
fn console_pen_samples_are_checked_as_tablet_samples() {
    let s = TabletSample { x: 0.5, y: 0.5, pressure: 0.3, altitude_rad: 1.0, azimuth_rad: 2.0, ..Default::default() };
    let p = ConsolePen { sample: s, seq: 7, ..Default::default() };
    assert!(p.validate().is_ok());
    let nan = ConsolePen { sample: TabletSample { x: f64::NAN, ..s }, ..p };
    assert!(
        matches!(nan.validate(), Err(ValidationError::NonFinite { field: "sample.x", .. })),
        "{:?}",
        nan.validate()
    );
    assert!(matches!(
        ConsolePen { finished: 2, ..p }.validate(),
        Err(ValidationError::UnknownEnum { field: "finished", value: 2 })
    ));
}

#[test]
fn field_offsets_are_pinned() {
    assert_eq!(offset_of!(ArmState, q), 0);
    assert_eq!(offset_of!(ArmState, o_f_ext_hat_k), 280);
    assert_eq!(offset_of!(ArmState, control_command_success_rate), 328);
    assert_eq!(offset_of!(ArmState, mode), 348);
    assert_eq!(offset_of!(ArmState, stop_joint), 356);
    assert_eq!(offset_of!(ArmState, stop_tick), 360);
    assert_eq!(offset_of!(ArmState, stop_value), 368);
    assert_eq!(offset_of!(RobotState, tick), 16);
    assert_eq!(offset_of!(RobotState, arms), 32);
    assert_eq!(offset_of!(TorqueCommand, tau_d), 24);
    assert_eq!(offset_of!(TorqueCommand, enabled), 136);
    assert_eq!(offset_of!(SimTruth, inked_pixels), 120);
}

#[test]
fn validation_names_the_field() {
    let mut s = RobotState::default();
    assert!(s.validate().is_ok());
    s.arms[1].dq[3] = f64::NAN;
    assert_eq!(s.validate(), Err(ValidationError::NonFinite { field: "arms[1].dq", index: 3 }));
    let mut s = RobotState::default();
    s.arms[0].q[6] = 9.0;
    assert!(matches!(s.validate(), Err(ValidationError::OutOfRange { field: "arms[0].q", index: 6, .. })));
    let mut s = RobotState::default();
    s.arms[0].mode = 7;
    assert_eq!(s.validate(), Err(ValidationError::UnknownEnum { field: "mode", value: 7 }));

    let mut c = TorqueCommand::default();
    assert!(c.validate().is_ok());
    c.tau_d[0][2] = f64::INFINITY;
    assert_eq!(c.validate(), Err(ValidationError::NonFinite { field: "tau_d[0]", index: 2 }));
    assert_eq!(ValidationError::NonFinite { field: "tau_d[0]", index: 2 }.to_string(), "tau_d[0][2] is not finite");
}

#[test]
fn enums_round_trip_and_unknown_values_fail_safe() {
    for m in [RobotMode::Idle, RobotMode::Move, RobotMode::Stopped] {
        assert_eq!(RobotMode::from_u32(m as u32), Some(m));
    }
    let a = ArmState { mode: 42, ..ArmState::default() };
    assert_eq!(a.robot_mode(), RobotMode::Stopped);
    for r in 0..7 {
        assert_eq!(StopReason::from_u32(r).map(|r| r as u32), Some(r));
    }
    assert_eq!(StopReason::from_u32(7), None);
}

#[test]
fn wire_bytes_round_trip() {
    let mut s = RobotState { tick: 42, ..Default::default() };
    s.arms[1].q[2] = 0.5;
    let b = s.wire_bytes();
    assert_eq!(b.len(), 784);
    assert_eq!(RobotState::from_wire_bytes(b), Some(s));
    assert_eq!(RobotState::from_wire_bytes(&b[1..]), None);
}

#[test]
fn control_message_layouts_are_pinned() {
    assert_eq!((size_of::<TabletSample>(), align_of::<TabletSample>()), (56, 8));
    assert_eq!(size_of::<PenTarget>(), 16 + 8 + 128 + 8 + 4 * 4 + 56);
    assert_eq!(size_of::<PaperCalibration>(), 16 + 128 + 8 + 8);
    assert_eq!(size_of::<ControllerFeedback>(), 16 + 8 + 8 + 24 + 24 + 32 + 32 + 8 * 8);
    assert_eq!(size_of::<CameraTarget>(), 16 + 8 + 56 + 128 + 8 + 8);
    // header, tick, three f64 (quality, quality_target, clearance_arm_m), step_ns and five u64
    // counters, clearance_min_m, five f64 of the view (issue 25), six u32 (the last the explicit
    // padding): no implicit padding.
    assert_eq!(size_of::<ViewpointReport>(), 16 + 8 + 8 * 3 + 8 * 6 + 8 + 8 * 5 + 4 * 6);
    assert_eq!(std::mem::offset_of!(ViewpointReport, clearance_violations), 16 + 8 + 8 * 3 + 8 * 4);
    assert_eq!(std::mem::offset_of!(ViewpointReport, clearance_min_m), 16 + 8 + 8 * 3 + 8 * 6);
    assert_eq!(std::mem::offset_of!(ViewpointReport, condition), 16 + 8 + 8 * 3 + 8 * 6 + 8 + 8 * 5);
    // The camera's messages (issue 10): no implicit padding either.
    assert_eq!(size_of::<InkDelta>(), 16 + 8 + 8 + 4 * 4 + 4 * INK_DELTA_MAX);
    assert_eq!(size_of::<CameraReport>(), 16 + 8 + 128 + 8 * 7 + 8 * 5 + 8 * 4 + 4 * 2);
    assert_eq!(size_of::<VideoHeader>(), 16 + 8 + 8 + 4 * 4);
    assert_eq!(size_of::<ImageHeader>(), 16 + 8 + 128 + 4 * 2);
    assert_eq!(size_of::<CanvasHeader>(), 16 + 8 + 8 + 4 * 2);
    for p in 0..6 {
        assert_eq!(Phase::from_u32(p).map(|p| p as u32), Some(p));
    }
    assert_eq!(Phase::from_u32(6), None);
}

#[test]
fn control_messages_validate_poses_ranges_and_flags() {
    let identity = [1.0, 0.0, 0.0, 0.1, 0.0, 1.0, 0.0, 0.2, 0.0, 0.0, 1.0, 0.3, 0.0, 0.0, 0.0, 1.0];
    let sample =
        TabletSample { x: 0.5, y: 0.5, pressure: 0.3, altitude_rad: 1.2, azimuth_rad: 0.7, ..Default::default() };
    let mut t = PenTarget { t_br_pen: identity, force_n: 3.0, pen_down: 1, sample, ..Default::default() };
    assert!(t.validate().is_ok());
    t.t_br_pen[0] = 1.01;
    assert_eq!(t.validate(), Err(ValidationError::NotRigid { field: "t_br_pen" }));
    t.t_br_pen = identity;
    t.t_br_pen[15] = 2.0;
    assert_eq!(t.validate(), Err(ValidationError::NotRigid { field: "t_br_pen" }));
    t.t_br_pen = identity;
    // A mirror is orthonormal but not a rotation.
    t.t_br_pen[10] = -1.0;
    assert_eq!(t.validate(), Err(ValidationError::NotRigid { field: "t_br_pen" }));
    t.t_br_pen = identity;
    t.sample.x = f64::NAN;
    assert_eq!(t.validate(), Err(ValidationError::NonFinite { field: "sample.x", index: 0 }));
    t.sample.x = 1.5;
    assert!(matches!(t.validate(), Err(ValidationError::OutOfRange { field: "sample.x", .. })));
    t.sample.x = 0.5;
    t.pen_down = 2;
    assert_eq!(t.validate(), Err(ValidationError::UnknownEnum { field: "pen_down", value: 2 }));
    let cal = PaperCalibration { t_br_paper: identity, valid: 1, ..Default::default() };
    assert!(cal.validate().is_ok());
    assert!(PaperCalibration::default().validate().is_err(), "an all-zero pose is not rigid");
    let cam = CameraTarget { t_w_cam: identity, quality: 0.5, valid: 1, ..Default::default() };
    assert!(cam.validate().is_ok());
    let vp = ViewpointReport { quality: 0.4, quality_target: 0.5, condition: 2, ..Default::default() };
    assert!(vp.validate().is_ok());
    assert!(ViewpointReport { condition: 3, ..vp }.validate().is_err());
    assert!(ViewpointReport { quality: f64::NAN, ..vp }.validate().is_err());
    for c in ["st", "te", "au"] {
        assert_eq!(CameraCondition::parse(c).map(|c| c.as_str()), Some(c));
    }
    let fb = ControllerFeedback { phase: 9, ..Default::default() };
    assert_eq!(fb.validate(), Err(ValidationError::UnknownEnum { field: "phase", value: 9 }));
}
