//! Checks a receiver runs before it uses a message: every float finite, every enum known.

use crate::messages::{
    ArmState, CameraCondition, CameraReport, CameraTarget, ConsolePen, ControllerFeedback, FrameStatus, INK_DELTA_MAX,
    InkDelta, PaperCalibration, PenTarget, PenTipView, Phase, RobotMode, RobotState, SimTruth, StopReason,
    TabletSample, TorqueCommand, ViewpointReport,
};

/// Why a message was rejected. Carries no heap data, so it can be produced on the real-time path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ValidationError {
    /// A field held a NaN or an infinity.
    NonFinite {
        /// The field's name, e.g. `"arms[0].q"`.
        field: &'static str,
        /// The element within the field.
        index: usize,
    },
    /// A field is finite but outside the range the receiver accepts.
    OutOfRange {
        /// The field's name.
        field: &'static str,
        /// The element within the field.
        index: usize,
        /// The offending value.
        value: f64,
        /// The smallest accepted value.
        min: f64,
        /// The largest accepted value.
        max: f64,
    },
    /// A 4x4 pose is not a rigid transform (rotation not orthonormal with determinant 1, or the
    /// last row not (0 0 0 1)).
    NotRigid {
        /// The field's name.
        field: &'static str,
    },
    /// An enum field held a value with no meaning.
    UnknownEnum {
        /// The field's name.
        field: &'static str,
        /// The raw value.
        value: u32,
    },
}

impl core::fmt::Display for ValidationError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::NonFinite { field, index } => write!(f, "{field}[{index}] is not finite"),
            Self::OutOfRange { field, index, value, min, max } => {
                write!(f, "{field}[{index}] = {value} is outside [{min}, {max}]")
            }
            Self::NotRigid { field } => write!(f, "{field} is not a rigid transform"),
            Self::UnknownEnum { field, value } => write!(f, "{field} = {value} is not a known value"),
        }
    }
}

impl std::error::Error for ValidationError {}

/// A message that can check itself.
pub trait Validate {
    /// `Ok` when every field is usable.
    fn validate(&self) -> Result<(), ValidationError>;
}

pub(crate) fn finite(field: &'static str, values: &[f64]) -> Result<(), ValidationError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(ValidationError::NonFinite { field, index }),
        None => Ok(()),
    }
}

pub(crate) fn within(field: &'static str, values: &[f64], min: f64, max: f64) -> Result<(), ValidationError> {
    finite(field, values)?;
    match values.iter().position(|v| *v < min || *v > max) {
        Some(index) => Err(ValidationError::OutOfRange { field, index, value: values[index], min, max }),
        None => Ok(()),
    }
}

/// Bounds that no Panda state can exceed by physics: a value beyond them is corruption, not
/// motion. Tighter, per-joint checks belong to the receiver, which knows its robot.
const Q_ABS_MAX_RAD: f64 = 2.0 * core::f64::consts::PI;
const DQ_ABS_MAX_RAD_S: f64 = 20.0;
const TAU_ABS_MAX_NM: f64 = 1000.0;
const WRENCH_ABS_MAX: f64 = 1.0e4;

fn arm(names: &[&'static str; 6], a: &ArmState) -> Result<(), ValidationError> {
    within(names[0], &a.q, -Q_ABS_MAX_RAD, Q_ABS_MAX_RAD)?;
    within(names[1], &a.dq, -DQ_ABS_MAX_RAD_S, DQ_ABS_MAX_RAD_S)?;
    within(names[2], &a.tau_j, -TAU_ABS_MAX_NM, TAU_ABS_MAX_NM)?;
    within(names[3], &a.tau_ext_hat, -TAU_ABS_MAX_NM, TAU_ABS_MAX_NM)?;
    within(names[4], &a.o_f_ext_hat_k, -WRENCH_ABS_MAX, WRENCH_ABS_MAX)?;
    within(names[5], &[a.control_command_success_rate], 0.0, 1.0)?;
    if RobotMode::from_u32(a.mode).is_none() {
        return Err(ValidationError::UnknownEnum { field: "mode", value: a.mode });
    }
    if StopReason::from_u32(a.stop_reason).is_none() {
        return Err(ValidationError::UnknownEnum { field: "stop_reason", value: a.stop_reason });
    }
    Ok(())
}

impl Validate for RobotState {
    fn validate(&self) -> Result<(), ValidationError> {
        arm(
            &[
                "arms[0].q",
                "arms[0].dq",
                "arms[0].tau_j",
                "arms[0].tau_ext_hat",
                "arms[0].o_f_ext_hat_k",
                "arms[0].success_rate",
            ],
            &self.arms[0],
        )?;
        arm(
            &[
                "arms[1].q",
                "arms[1].dq",
                "arms[1].tau_j",
                "arms[1].tau_ext_hat",
                "arms[1].o_f_ext_hat_k",
                "arms[1].success_rate",
            ],
            &self.arms[1],
        )
    }
}

impl Validate for TorqueCommand {
    /// Only finiteness: a finite but large torque is saturated by the robot, as the real one does.
    fn validate(&self) -> Result<(), ValidationError> {
        finite("tau_d[0]", &self.tau_d[0])?;
        finite("tau_d[1]", &self.tau_d[1])?;
        if let Some(e) = self.enabled.iter().find(|e| **e > 1) {
            return Err(ValidationError::UnknownEnum { field: "enabled", value: *e });
        }
        Ok(())
    }
}

impl Validate for SimTruth {
    fn validate(&self) -> Result<(), ValidationError> {
        finite("p_w_pen", &self.p_w_pen)?;
        finite("p_paper_pen", &self.p_paper_pen)?;
        finite("f_w_contact", &self.f_w_contact)?;
        within("pen_compression_m", &[self.pen_compression_m], 0.0, 1.0)?;
        within("normal_force_n", &[self.normal_force_n], 0.0, WRENCH_ABS_MAX)
    }
}

/// Orthonormality tolerance of a pose's rotation block.
pub const RIGID_TOL: f64 = 1e-6;

/// Why a row-major 4x4 matrix is not a usable pose: the one rule for every pose that crosses a
/// process boundary (tablet-io, rt-control's guard, the planner, the supervisor, [`Validate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PoseError {
    /// An element is NaN or infinite.
    NonFinite {
        /// Row-major index of the element.
        index: usize,
    },
    /// The last row is not exactly `0 0 0 1`.
    NotHomogeneous,
    /// The 3x3 block is not a rotation: a column's length, two columns' dot product or the
    /// third column against the cross product of the first two is off by more than
    /// [`RIGID_TOL`].
    NotARotation {
        /// The largest deviation.
        deviation: f64,
    },
}

impl core::fmt::Display for PoseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::NonFinite { index } => write!(f, "element {index} (row-major) is not finite"),
            Self::NotHomogeneous => f.write_str("the last row is not 0 0 0 1"),
            Self::NotARotation { deviation } => write!(f, "the 3x3 block is not a rotation (off by {deviation:.3e})"),
        }
    }
}

impl std::error::Error for PoseError {}

/// Checks that a row-major 4x4 matrix is a rigid transform (see [`PoseError`]).
pub fn check_rigid(m: &[f64; 16]) -> Result<(), PoseError> {
    if let Some(index) = m.iter().position(|v| !v.is_finite()) {
        return Err(PoseError::NonFinite { index });
    }
    if m[12] != 0.0 || m[13] != 0.0 || m[14] != 0.0 || m[15] != 1.0 {
        return Err(PoseError::NotHomogeneous);
    }
    let col = |c: usize| [m[c], m[4 + c], m[8 + c]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (x, y, z) = (col(0), col(1), col(2));
    let cross = [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]];
    let deviation = [(dot(x, x) - 1.0).abs(), (dot(y, y) - 1.0).abs(), dot(x, y).abs()]
        .into_iter()
        .chain((0..3).map(|i| (cross[i] - z[i]).abs()))
        .fold(0.0, f64::max);
    if deviation > RIGID_TOL { Err(PoseError::NotARotation { deviation }) } else { Ok(()) }
}

/// Checks a row-major 4x4 homogeneous transform field.
pub(crate) fn rigid(field: &'static str, m: &[f64; 16]) -> Result<(), ValidationError> {
    finite(field, m)?;
    check_rigid(m).map_err(|_| ValidationError::NotRigid { field })
}

fn flag(field: &'static str, v: u32, max: u32) -> Result<(), ValidationError> {
    if v <= max { Ok(()) } else { Err(ValidationError::UnknownEnum { field, value: v }) }
}

impl Validate for TabletSample {
    fn validate(&self) -> Result<(), ValidationError> {
        within("sample.x", &[self.x], 0.0, 1.0)?;
        within("sample.y", &[self.y], 0.0, 1.0)?;
        within("sample.pressure", &[self.pressure], 0.0, 1.0)?;
        within("sample.altitude_rad", &[self.altitude_rad], 0.0, core::f64::consts::FRAC_PI_2)?;
        within("sample.azimuth_rad", &[self.azimuth_rad], 0.0, core::f64::consts::TAU)?;
        flag("sample.buttons", self.buttons, crate::buttons::KNOWN)
    }
}

impl Validate for PenTarget {
    /// Well-formed only; whether the pose is inside the workspace or a jump is the receiver's call.
    fn validate(&self) -> Result<(), ValidationError> {
        rigid("t_br_pen", &self.t_br_pen)?;
        within("force_n", &[self.force_n], 0.0, WRENCH_ABS_MAX)?;
        flag("pen_down", self.pen_down, 1)?;
        flag("source", self.source, 4)?;
        flag("hold", self.hold, 1)?;
        self.sample.validate()
    }
}

impl Validate for ConsolePen {
    fn validate(&self) -> Result<(), ValidationError> {
        flag("finished", self.finished, 1)?;
        flag("left", self.left, 1)?;
        self.sample.validate()
    }
}

impl Validate for PaperCalibration {
    fn validate(&self) -> Result<(), ValidationError> {
        rigid("t_br_paper", &self.t_br_paper)?;
        within("rms_residual_m", &[self.rms_residual_m], 0.0, 1.0)?;
        flag("valid", self.valid, 1)
    }
}

impl Validate for CameraTarget {
    fn validate(&self) -> Result<(), ValidationError> {
        within("q_d", &self.q_d, -Q_ABS_MAX_RAD, Q_ABS_MAX_RAD)?;
        rigid("t_w_cam", &self.t_w_cam)?;
        within("quality", &[self.quality], 0.0, 1.0)?;
        flag("valid", self.valid, 1)
    }
}

impl Validate for InkDelta {
    fn validate(&self) -> Result<(), ValidationError> {
        let n = self.width as u64 * self.height as u64;
        within("count", &[self.count as f64], 0.0, INK_DELTA_MAX as f64)?;
        flag("more", self.more, 1)?;
        for (index, &p) in self.pixels[..self.count as usize].iter().enumerate() {
            if p as u64 >= n {
                return Err(ValidationError::OutOfRange {
                    field: "pixels",
                    index,
                    value: p as f64,
                    min: 0.0,
                    max: n.saturating_sub(1) as f64,
                });
            }
        }
        Ok(())
    }
}

impl Validate for CameraReport {
    fn validate(&self) -> Result<(), ValidationError> {
        rigid("t_w_cam", &self.t_w_cam)?;
        within("visible_ink_fraction", &[self.visible_ink_fraction], 0.0, 1.0)?;
        within("sheet_share", &[self.sheet_share], 0.0, 1.0)?;
        within("legible_ink_fraction", &[self.legible_ink_fraction], 0.0, 1.0)?;
        within("px_per_mm", &[self.px_per_mm_tip, self.px_per_mm_ink, self.px_per_mm_ink_min], 0.0, 1e6)?;
        finite("pen_tip_px", &self.pen_tip_px)?;
        finite("arm_px", &self.arm_px)?;
        if PenTipView::from_u32(self.pen_tip).is_none() {
            return Err(ValidationError::UnknownEnum { field: "pen_tip", value: self.pen_tip });
        }
        flag("keyframe", self.keyframe, 1)
    }
}

impl Validate for ViewpointReport {
    fn validate(&self) -> Result<(), ValidationError> {
        within("quality", &[self.quality, self.quality_target], 0.0, 1.0)?;
        within("readable_quality", &[self.readable_quality, self.readable_quality_target], 0.0, 1.0)?;
        within("drawn_legible_share", &[self.drawn_legible_share], 0.0, 1.0)?;
        within("drawn_px_per_mm", &[self.drawn_px_per_mm, self.drawn_px_per_mm_target], 0.0, 1e6)?;
        finite("clearance_arm_m", &[self.clearance_arm_m])?;
        if CameraCondition::from_u32(self.condition).is_none() {
            return Err(ValidationError::UnknownEnum { field: "condition", value: self.condition });
        }
        if FrameStatus::from_u32(self.status).is_none() {
            return Err(ValidationError::UnknownEnum { field: "status", value: self.status });
        }
        flag("pen_tip_visible", self.pen_tip_visible, 1)
    }
}

impl Validate for ControllerFeedback {
    fn validate(&self) -> Result<(), ValidationError> {
        if Phase::from_u32(self.phase).is_none() {
            return Err(ValidationError::UnknownEnum { field: "phase", value: self.phase });
        }
        flag("contact", self.contact, 1)?;
        finite("p_br_pen", &self.p_br_pen)?;
        finite("p_br_pen_d", &self.p_br_pen_d)?;
        finite("q_br_pen", &self.q_br_pen)?;
        finite("q_br_pen_d", &self.q_br_pen_d)?;
        finite("force_n", &[self.force_n, self.force_d_n, self.tank_energy_j])
    }
}
