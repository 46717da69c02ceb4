//! Closed-form (geometric) inverse kinematics of the Franka Emika Panda, with joint 7 as the
//! redundancy parameter.
//!
//! The method follows Yanhao He and Steven Liu, "Analytical Inverse Kinematics for Franka Emika
//! Panda – a Geometrical Solver for 7-DOF Manipulators with Unconventional Design" (ICCMA 2021).
//! The derivation was redone for this project's conventions:
//!
//! * the target is the **flange** frame (DH frame 7 moved `d_F = 0.107 m` along its z axis, no
//!   rotation), not the Franka hand frame of the published solver (no 0.1034 m hand offset and
//!   no -π/4 rotation about z); a fixed tool can be added with
//!   [`PandaIk::solve_tool_case_consistent`];
//! * there are up to **eight** solutions, not four (see "Cases" below);
//! * nothing is allocated on the heap: every intermediate value lives in fixed-size arrays or
//!   `nalgebra` stack types.
//!
//! # Kinematics
//!
//! Craig (modified DH) convention, link transform `Rx(alpha) Tx(a) Rz(q_i) Tz(d)`, joint `i`
//! rotates about its own z axis. Lengths in metres, angles in radians:
//!
//! | joint | a       | d     | alpha |
//! |-------|---------|-------|-------|
//! | 1     | 0       | 0.333 | 0     |
//! | 2     | 0       | 0     | -π/2  |
//! | 3     | 0       | 0.316 | π/2   |
//! | 4     | 0.0825  | 0     | π/2   |
//! | 5     | -0.0825 | 0.384 | -π/2  |
//! | 6     | 0       | 0     | π/2   |
//! | 7     | 0.088   | 0     | π/2   |
//! | flange| 0       | 0.107 | 0     |
//!
//! Frames: "base" is the robot base frame (DH frame 0, the `panda_link0` frame); "flange" is the
//! frame after the fixed flange row; "tool" is any frame rigidly attached to the flange.
//!
//! # Derivation (how the solver works)
//!
//! Notation: `O_i`, `x_i`, `y_i`, `z_i` are the origin and axes of DH frame `i` in the base frame.
//!
//! 1. **Frame 6 from the flange pose and q7.** `R_67 = Rx(π/2) Rz(q7)` and `O_7 = O_6 + a7 x_6`,
//!    so with the flange axes `x_F, y_F, z_F` and position `p_F`:
//!    `x_6 = cos(q7) x_F - sin(q7) y_F`, `y_6 = -z_F`, `z_6 = sin(q7) x_F + cos(q7) y_F`,
//!    `O_7 = p_F - d_F z_F` and the wrist centre `W = O_6 = O_7 - a7 x_6`. (Joint axes 5 and 6
//!    intersect at `O_5 = O_6`.)
//! 2. **q4 from the elbow triangle.** The shoulder `S = O_2 = (0, 0, d1)` is fixed. `S`, `O_4` and
//!    `W` lie in one plane normal to `z_4` (the elbow plane), with `|S O_4| = sqrt(a4² + d3²)` and
//!    `|O_4 W| = sqrt(a5² + d5²)`. In frame 4, `W - S = u = (u_x, u_y, 0)` with
//!    `u_x = a4 cos q4 + d3 sin q4 + a5` and `u_y = d3 cos q4 - a4 sin q4 + d5`, and the law of
//!    cosines gives `cos(q4 - q4_straight) = (|SW|² - |SO_4|² - |O_4W|²) / (2 |SO_4| |O_4W|)`,
//!    where `q4_straight = atan2(a5 d3 - a4 d5, a4 a5 + d3 d5) ≈ -0.4670 rad` is the angle at
//!    which `S`, `O_4`, `W` are collinear (arm fully stretched). Hence
//!    `q4 = q4_straight ∓ θ`, `θ = acos(...)`.
//! 3. **q6 and q5 from the shoulder seen from frame 6.** `v = R_06ᵀ (S - W)` is known from step 1
//!    and must equal `R_46(q5, q6)ᵀ (-u)`. Working through `R_46 = Rx(-π/2) Rz(q5) Rx(π/2) Rz(q6)`
//!    gives `Rz(q6) (v_x, v_y) = (p_x, -u_y)` with `p_x = -u_x cos q5`, and `v_z = -u_x sin q5`.
//!    So `p_x = ±sqrt(u_x² - v_z²)` (no solution for this q7 if `|v_z| > |u_x|`), `q6` is the
//!    planar angle from `(v_x, v_y)` to `(p_x, -u_y)` and `q5 = atan2(-u_x v_z, -u_x p_x)`. The
//!    two signs are the paper's two q6 solutions; they differ by `q5 ↦ π - q5`.
//! 4. **q1, q2, q3 from the shoulder rotation.** `R_03 = R_06 R_36(q4, q5, q6)ᵀ`, and
//!    `R_03 = Rz(q1) Rx(-π/2) Rz(q2) Rx(π/2) Rz(q3) = Rz(q1) Ry(q2) Rz(q3)` (ZYZ Euler angles).
//!    With `σ = ±1` the sign of q2: `q1 = atan2(σ r23, σ r13)`, `q2 = atan2(σ sqrt(r13² + r23²),
//!    r33)`, and q3 is read from the residual `Rz(q3) = Ry(q2)ᵀ Rz(q1)ᵀ R_03`, which keeps
//!    `q1 + q3` exact even close to the shoulder singularity. (The paper obtains q1, q2 from the
//!    direction of the upper arm `z_3 = R_03 e_z` and q3 from `x_3`: these are the same angles.)
//!
//! # Cases
//!
//! A configuration's *case* ([`IkCase`]) is the triple of sign-based branch choices:
//!
//! * **shoulder**: the sign of q2 (`q2 >= 0` is "positive"). This is the paper's q1 case
//!   (its "case 1" is `q2 < 0`); the two shoulder solutions differ by `q1 ± π`, `-q2`, `q3 ± π`.
//! * **wrist**: the sign of `cos q5` (`>= 0` is "positive"). This is the paper's q6 case: the
//!   paper's test `((O_H - O_6) × (O_2 - O_6)) · z_6 <= 0` (with `O_H = O_6 - d5 z_5`) equals
//!   `-d5 u_x cos q5 <= 0`, and `u_x < 0` over the whole q4 range of the Panda
//!   (`u_x = 0` only at q4 = 0 and q4 ≈ 2.63 rad), so it is `cos q5 <= 0`.
//! * **elbow**: whether `q4 > q4_straight` ("hyperextended", the elbow bent the other way past
//!   the straight arm). The paper keeps only the normal branch `q4 <= q4_straight`, but the
//!   Panda's q4 limit (-0.0698 rad) admits hyperextended configurations with
//!   `q4 ∈ (-0.4670, -0.0698]` (about 13 % of the q4 range), so this solver also returns them.
//!
//! Hence at most 2 × 2 × 2 = 8 solutions for one flange pose and q7.
//!
//! # Singularities and numerical bands
//!
//! * **Shoulder singularity**: `sin q2 ≈ 0`, i.e. the upper arm (joint 3 axis) is aligned with the
//!   joint 1 axis; only `q1 + q3` is determined. Branches with `|sin q2| <`
//!   [`SHOULDER_SINGULAR_SIN`] are dropped by [`PandaIk::solve_all`] (error
//!   [`IkError::ShoulderSingular`] if nothing else remains) and resolved by
//!   [`PandaIk::solve_case_consistent`] by keeping `q1` from `q_current`. Near (not at) the
//!   singularity the solution is exact but q1 and q3 move fast with the pose.
//! * **Elbow singularity**: arm fully stretched (`θ = 0`); both elbow branches coincide.
//! * **Wrist branch boundary**: `cos q5 = 0` (`|v_z| = |u_x|`); both wrist branches coincide and
//!   beyond it this q7 cannot reach the pose ([`IkError::Q7Infeasible`]).

use core::f64::consts::{PI, TAU};
use core::fmt;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Lower joint limits of the Panda in radians, joints 1..7 (Franka datasheet values).
pub const PANDA_Q_MIN: [f64; 7] = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973];

/// Upper joint limits of the Panda in radians, joints 1..7 (Franka datasheet values).
pub const PANDA_Q_MAX: [f64; 7] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];

/// The Panda's "ready" configuration (libfranka's and franka_ros' default start pose): elbow up,
/// flange pointing down, `[0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4]`.
pub const PANDA_Q_READY: [f64; 7] = {
    use core::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    [0.0, -FRAC_PI_4, 0.0, -3.0 * FRAC_PI_4, 0.0, FRAC_PI_2, FRAC_PI_4]
};

/// Maximum number of solutions for one flange pose and q7: shoulder × elbow × wrist case.
pub const MAX_SOLUTIONS: usize = 8;

/// Threshold on `|sin q2|` (dimensionless) below which a branch is treated as shoulder-singular
/// (joint axes 1 and 3 aligned, q1 undetermined).
///
/// Above it, the closed form is used as is: it stays exact (forward kinematics of the result
/// reproduces the pose) but q1 and q3 become ill-conditioned, roughly `1e-16 / |sin q2|` rad.
/// Below it, [`PandaIk::solve_case_consistent`] takes q1 from `q_current`, which costs a pose
/// error of at most about `SHOULDER_SINGULAR_SIN × 0.8 m`.
pub const SHOULDER_SINGULAR_SIN: f64 = 1e-9;

/// Half-width in radians of the band `|q2_current| < SHOULDER_CASE_BAND_RAD` in which
/// [`PandaIk::solve_case_consistent`] picks the shoulder branch nearest to `q_current` instead of
/// the one with the sign of `q2_current`.
///
/// The two shoulder branches do not merge at q2 = 0 (they differ by π in q1 and q3), so a purely
/// sign-based choice would flip q1 and q3 by π when a continuous motion crosses q2 = 0; the
/// nearest branch follows the motion instead.
pub const SHOULDER_CASE_BAND_RAD: f64 = 0.1;

/// Tolerance in metres on the reach tests: a wrist centre up to this much beyond the maximum
/// (or inside the minimum) shoulder–wrist distance is clamped onto it instead of being rejected,
/// so that poses produced by forward kinematics at a fully stretched elbow still solve.
pub const REACH_TOLERANCE_M: f64 = 1e-9;

/// Tolerance in radians on the joint-limit checks of computed angles: an angle up to this much
/// outside a limit is clamped onto the limit instead of being rejected, so that a configuration
/// sitting exactly on a limit solves back to itself. (Near the stretched elbow or the wrist
/// branch boundary, rounding in the pose is amplified to ~1e-10 rad in the joints.) Clamping moves
/// the flange by at most about this value times 1 m. q7 (an input) is checked without tolerance.
pub const LIMIT_TOLERANCE_RAD: f64 = 1e-9;

/// Tolerance in square metres on the wrist feasibility test `v_z² <= u_x²` (see the module docs,
/// step 3); within it `p_x` is clamped to zero (wrist branch boundary, `cos q5 = 0`).
const WRIST_TOLERANCE_M2: f64 = 1e-12;

// Panda DH lengths in metres (Craig convention, see the module docs).
const PANDA_D1: f64 = 0.333;
const PANDA_D3: f64 = 0.316;
const PANDA_A4: f64 = 0.0825;
const PANDA_A5: f64 = -0.0825;
const PANDA_D5: f64 = 0.384;
const PANDA_A7: f64 = 0.088;
const PANDA_D_FLANGE: f64 = 0.107;

/// `sin(alpha_i)` of the Panda's DH table; `cos(alpha_i)` is 1 for joint 1 and 0 for all others.
/// Kept exact (instead of `sin(±π/2)` in floating point) so the forward kinematics has no
/// spurious 6e-17 cross terms.
const ALPHA_SIN: [f64; 7] = [0.0, -1.0, 1.0, 1.0, -1.0, 1.0, 1.0];
const ALPHA_COS: [f64; 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];

/// Closed-form inverse kinematics solver for the Franka Emika Panda.
///
/// Holds the DH lengths (fixed to the Panda's, see the module docs) and the joint limits used to
/// filter solutions. Cheap to copy; all methods take `&self` and never allocate.
/// [`Default`] uses [`PANDA_Q_MIN`] / [`PANDA_Q_MAX`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PandaIk {
    /// d1: base to shoulder (`O_2`) height, metres.
    d1: f64,
    /// d3: upper arm length along `z_3`, metres.
    d3: f64,
    /// a4: elbow offset along `x_3`, metres.
    a4: f64,
    /// a5: elbow offset along `x_4`, metres (negative on the Panda).
    a5: f64,
    /// d5: forearm length along `z_5`, metres.
    d5: f64,
    /// a7: wrist offset along `x_6`, metres.
    a7: f64,
    /// Flange offset along `z_7`, metres.
    d_flange: f64,
    /// Lower joint limits, radians.
    q_min: [f64; 7],
    /// Upper joint limits, radians.
    q_max: [f64; 7],
    /// `|O_2 O_4|`, metres.
    l_upper: f64,
    /// `|O_4 O_6|`, metres.
    l_fore: f64,
    /// q4 at which `O_2`, `O_4`, `O_6` are collinear, radians.
    q4_straight: f64,
}

impl Default for PandaIk {
    fn default() -> Self {
        Self::new(PANDA_Q_MIN, PANDA_Q_MAX)
    }
}

/// Which of the up to eight inverse-kinematics branches a configuration belongs to.
///
/// See the module docs ("Cases") for the geometry. Obtain it for any joint vector with
/// [`PandaIk::case_of`]; [`IkSolutions::cases`] gives it for each returned solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct IkCase {
    /// Shoulder case: `true` if `q2 >= 0`. The paper's "case 1" is `false` here.
    pub shoulder_positive: bool,
    /// Elbow case: `true` if `q4 > q4_straight` (≈ -0.4670 rad), i.e. the elbow is bent past the
    /// straight arm. Not covered by the paper (which only returns `false`).
    pub elbow_hyperextended: bool,
    /// Wrist case: `true` if `cos q5 >= 0`. Equivalent to the paper's q6 case
    /// ("case 0" of the paper is `false` here).
    pub wrist_positive: bool,
}

impl IkCase {
    /// Index 0..8 of this case (`shoulder + 2·elbow + 4·wrist`, `true` = 1); the order in which
    /// [`PandaIk::solve_all`] returns solutions.
    #[must_use]
    pub const fn index(self) -> usize {
        (self.shoulder_positive as usize)
            | ((self.elbow_hyperextended as usize) << 1)
            | ((self.wrist_positive as usize) << 2)
    }

    /// Inverse of [`IkCase::index`]; only the low three bits of `index` are used.
    #[must_use]
    pub const fn from_index(index: usize) -> Self {
        Self { shoulder_positive: index & 1 != 0, elbow_hyperextended: index & 2 != 0, wrist_positive: index & 4 != 0 }
    }
}

/// The solutions for one flange pose and q7, stored inline (no heap).
///
/// Each solution is a joint vector `[q1, ..., q7]` in radians, within the solver's joint limits,
/// every angle normalised into (-π, π] except that q6 is shifted by 2π when only the shifted
/// value lies within its limits (its range reaches 3.7525 rad). q7 is the value passed in.
/// Solutions are sorted by [`IkCase::index`]; at most one per case; never empty when returned
/// by [`PandaIk::solve_all`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSolutions {
    q: [[f64; 7]; MAX_SOLUTIONS],
    cases: [IkCase; MAX_SOLUTIONS],
    len: usize,
}

impl IkSolutions {
    const EMPTY: Self = Self {
        q: [[0.0; 7]; MAX_SOLUTIONS],
        cases: [IkCase { shoulder_positive: false, elbow_hyperextended: false, wrist_positive: false }; MAX_SOLUTIONS],
        len: 0,
    };

    /// Number of solutions (0..=[`MAX_SOLUTIONS`]).
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` if there is no solution.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The solutions as a slice of joint vectors (radians).
    #[must_use]
    pub fn as_slice(&self) -> &[[f64; 7]] {
        &self.q[..self.len]
    }

    /// The case of each solution, parallel to [`IkSolutions::as_slice`].
    #[must_use]
    pub fn cases(&self) -> &[IkCase] {
        &self.cases[..self.len]
    }

    /// Solution `i` (radians), or `None` if `i >= len()`.
    #[must_use]
    pub fn get(&self, i: usize) -> Option<&[f64; 7]> {
        self.as_slice().get(i)
    }

    /// The solution of the given case, if it exists and is within limits.
    #[must_use]
    pub fn find_case(&self, case: IkCase) -> Option<&[f64; 7]> {
        self.cases().iter().position(|c| *c == case).map(|i| &self.q[i])
    }

    /// Iterates over the solutions (joint vectors in radians).
    pub fn iter(&self) -> core::slice::Iter<'_, [f64; 7]> {
        self.as_slice().iter()
    }

    /// Iterates over `(case, solution)` pairs.
    pub fn iter_with_cases(&self) -> impl Iterator<Item = (IkCase, &[f64; 7])> + '_ {
        self.cases().iter().copied().zip(self.as_slice())
    }

    fn push(&mut self, case: IkCase, q: [f64; 7]) {
        // Branches are enumerated once each, so there is always room.
        self.q[self.len] = q;
        self.cases[self.len] = case;
        self.len += 1;
    }
}

impl<'a> IntoIterator for &'a IkSolutions {
    type Item = &'a [f64; 7];
    type IntoIter = core::slice::Iter<'a, [f64; 7]>;

    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

/// Why the inverse kinematics found no (acceptable) solution.
///
/// `Copy`, no heap data; implements [`fmt::Display`] and [`std::error::Error`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IkError {
    /// The target pose (or the tool transform) contains a NaN or infinite number, or its
    /// quaternion is zero.
    NonFinitePose,
    /// `q_current` contains a NaN or infinite angle (case-consistent solvers only).
    NonFiniteJoints,
    /// The redundancy parameter `q7` (radians, as given: it is not wrapped) is NaN or outside
    /// the joint 7 limits.
    Q7OutOfLimits {
        /// The rejected q7, radians.
        q7: f64,
    },
    /// The wrist centre `O_6` (computed from the pose and q7) is farther from the shoulder `O_2`
    /// than the stretched arm reaches (`|O_2 O_4| + |O_4 O_6|` ≈ 0.7194 m). Another q7 moves the
    /// wrist centre by up to 2 × 0.088 m, so it may still help if `distance_m - max_m` is small.
    OutOfReach {
        /// Shoulder to wrist-centre distance, metres.
        distance_m: f64,
        /// Maximum shoulder to wrist-centre distance, metres.
        max_m: f64,
    },
    /// The wrist centre is closer to the shoulder than the folded arm allows
    /// (`| |O_2 O_4| - |O_4 O_6| |` ≈ 0.0662 m). (The q4 limit rejects such poses long before.)
    TooCloseToShoulder {
        /// Shoulder to wrist-centre distance, metres.
        distance_m: f64,
        /// Minimum shoulder to wrist-centre distance, metres.
        min_m: f64,
    },
    /// The wrist centre is within reach, but no (q5, q6) aligns frame 6 with this q7 in any elbow
    /// branch whose q4 is within limits (`|v_z| > |u_x|`, module docs step 3). Another q7 may
    /// work.
    Q7Infeasible,
    /// Every remaining branch is at the shoulder singularity (`|sin q2| <`
    /// [`SHOULDER_SINGULAR_SIN`]: joint axes 1 and 3 aligned, the upper arm on the joint 1
    /// axis), where q1 is undetermined. Only [`PandaIk::solve_all`] returns this;
    /// the case-consistent solvers take q1 from `q_current` instead.
    ShoulderSingular,
    /// Geometric solutions exist, but every one (for the case-consistent solvers: the one of the
    /// requested case) has an angle outside the joint limits.
    NoSolutionWithinLimits,
}

impl fmt::Display for IkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NonFinitePose => write!(f, "target pose is not finite"),
            Self::NonFiniteJoints => write!(f, "current joint configuration is not finite"),
            Self::Q7OutOfLimits { q7 } => write!(f, "q7 = {q7} rad is outside the joint 7 limits"),
            Self::OutOfReach { distance_m, max_m } => {
                write!(f, "wrist centre out of reach: {distance_m:.4} m from the shoulder, max {max_m:.4} m")
            }
            Self::TooCloseToShoulder { distance_m, min_m } => {
                write!(f, "wrist centre too close to the shoulder: {distance_m:.4} m, min {min_m:.4} m")
            }
            Self::Q7Infeasible => write!(f, "flange orientation not reachable with this q7"),
            Self::ShoulderSingular => {
                write!(f, "shoulder singularity (joint axes 1 and 3 aligned): q1 undetermined")
            }
            Self::NoSolutionWithinLimits => write!(f, "no inverse kinematics solution within joint limits"),
        }
    }
}

impl std::error::Error for IkError {}

/// Internal reason for dropping one branch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Fail {
    Limits,
    Infeasible,
    Singular,
}

impl Fail {
    fn error(self) -> IkError {
        match self {
            Fail::Limits => IkError::NoSolutionWithinLimits,
            Fail::Infeasible => IkError::Q7Infeasible,
            Fail::Singular => IkError::ShoulderSingular,
        }
    }
}

/// Quantities shared by all branches for one (pose, q7).
struct Prepared {
    /// `R_06`, columns `x_6, y_6, z_6`.
    r06: Matrix3<f64>,
    /// `S - W` in frame 6, metres.
    v: Vector3<f64>,
    /// Elbow bend `|q4 - q4_straight|` in [0, π], radians.
    theta: f64,
    q7: f64,
}

/// One elbow branch.
struct Elbow {
    q4: f64,
    c4: f64,
    s4: f64,
    ux: f64,
    uy: f64,
}

/// One (elbow, wrist) branch: q4, q5, q6 and the resulting shoulder rotation `R_03`.
struct Arm {
    q4: f64,
    q5: f64,
    q6: f64,
    r03: Matrix3<f64>,
}

/// Wraps an angle into (-π, π].
fn wrap_pi(a: f64) -> f64 {
    let mut r = a % TAU;
    if r > PI {
        r -= TAU;
    } else if r <= -PI {
        r += TAU;
    }
    r
}

/// Normalises `a` into (-π, π] and checks it against `[lo, hi]` widened by
/// [`LIMIT_TOLERANCE_RAD`] (a value inside the tolerance is clamped onto the limit); if that
/// fails, tries the values shifted by ±2π (needed for q6, whose range extends beyond π).
fn fit_limits(a: f64, lo: f64, hi: f64) -> Option<f64> {
    let w = wrap_pi(a);
    for c in [w, w + TAU, w - TAU] {
        if c >= lo - LIMIT_TOLERANCE_RAD && c <= hi + LIMIT_TOLERANCE_RAD {
            return Some(c.clamp(lo, hi));
        }
    }
    None
}

/// `Rx(alpha) Rz(q)` from `cos(alpha)`, `sin(alpha)`, `cos(q)`, `sin(q)`.
fn rx_rz(ca: f64, sa: f64, c: f64, s: f64) -> Matrix3<f64> {
    Matrix3::new(c, -s, 0.0, ca * s, ca * c, -sa, sa * s, sa * c, ca)
}

/// Rotation matrix of a (possibly slightly non-unit) quaternion, or `None` if it is not finite or
/// zero. Normalising by `2 / |q|²` makes the matrix orthonormal for any non-zero quaternion.
fn rotation_matrix(rot: &UnitQuaternion<f64>) -> Option<Matrix3<f64>> {
    let q = rot.quaternion();
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let n2 = w * w + x * x + y * y + z * z;
    if !(n2.is_finite() && n2 > 0.0) {
        return None;
    }
    let s = 2.0 / n2;
    Some(Matrix3::new(
        1.0 - s * (y * y + z * z),
        s * (x * y - w * z),
        s * (x * z + w * y),
        s * (x * y + w * z),
        1.0 - s * (x * x + z * z),
        s * (y * z - w * x),
        s * (x * z - w * y),
        s * (y * z + w * x),
        1.0 - s * (x * x + y * y),
    ))
}

fn pose_is_finite(t: &Isometry3<f64>) -> bool {
    t.translation.vector.iter().all(|v| v.is_finite()) && t.rotation.coords.iter().all(|v| v.is_finite())
}

impl PandaIk {
    /// Solver with the Panda's DH lengths and the given joint limits (radians, joints 1..7),
    /// e.g. read from a loaded robot model.
    ///
    /// The limits only filter solutions; the geometry is always the Panda's. The wrist-case
    /// equivalence documented on [`IkCase::wrist_positive`] assumes the q4 range excludes 0.
    ///
    /// # Panics
    ///
    /// If any limit is not finite or `q_min[i] > q_max[i]`.
    #[must_use]
    pub fn new(q_min: [f64; 7], q_max: [f64; 7]) -> Self {
        for i in 0..7 {
            assert!(
                q_min[i].is_finite() && q_max[i].is_finite() && q_min[i] <= q_max[i],
                "PandaIk::new: invalid limits for joint {}: [{}, {}]",
                i + 1,
                q_min[i],
                q_max[i]
            );
        }
        let (d1, d3, a4, a5, d5) = (PANDA_D1, PANDA_D3, PANDA_A4, PANDA_A5, PANDA_D5);
        Self {
            d1,
            d3,
            a4,
            a5,
            d5,
            a7: PANDA_A7,
            d_flange: PANDA_D_FLANGE,
            q_min,
            q_max,
            l_upper: a4.hypot(d3),
            l_fore: a5.hypot(d5),
            q4_straight: (a5 * d3 - a4 * d5).atan2(a4 * a5 + d3 * d5),
        }
    }

    /// The Panda's geometry with the joint limits of `model` (the URDF's, the stack's one source
    /// of them): `None` unless it has 7 degrees of freedom with finite limits.
    pub fn from_model(model: &crate::Model) -> Option<Self> {
        let limits = model.position_limits();
        if limits.len() != 7 || limits.iter().any(|(lo, hi)| !(lo.is_finite() && hi.is_finite() && lo <= hi)) {
            return None;
        }
        Some(Self::new(core::array::from_fn(|i| limits[i].0), core::array::from_fn(|i| limits[i].1)))
    }

    /// Lower joint limits, radians.
    #[must_use]
    pub fn q_min(&self) -> &[f64; 7] {
        &self.q_min
    }

    /// Upper joint limits, radians.
    #[must_use]
    pub fn q_max(&self) -> &[f64; 7] {
        &self.q_max
    }

    /// q4 (radians) at which shoulder `O_2`, elbow `O_4` and wrist centre `O_6` are collinear
    /// (arm fully stretched, ≈ -0.4670 rad): the boundary between the two elbow cases.
    #[must_use]
    pub fn q4_straight(&self) -> f64 {
        self.q4_straight
    }

    /// Maximum shoulder (`O_2`) to wrist-centre (`O_6`) distance, metres (≈ 0.7194 m).
    #[must_use]
    pub fn max_reach_m(&self) -> f64 {
        self.l_upper + self.l_fore
    }

    /// The [`IkCase`] of a joint configuration (radians), defined by signs of `q2`, `cos q5` and
    /// `q4 - q4_straight` (see the module docs). Works for any finite input; NaN entries count
    /// as the `false` branches.
    #[must_use]
    pub fn case_of(&self, q: &[f64; 7]) -> IkCase {
        IkCase {
            shoulder_positive: q[1] >= 0.0,
            elbow_hyperextended: wrap_pi(q[3]) > self.q4_straight,
            wrist_positive: q[4].cos() >= 0.0,
        }
    }

    /// Forward kinematics: `t_base_flange` for joint angles `q` (radians), in closed form from the
    /// DH table. Joint limits are not checked. Never allocates.
    #[must_use]
    pub fn fk_flange(&self, q: &[f64; 7]) -> Isometry3<f64> {
        let (r, p) = self.fk_flange_rp(q);
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
        Isometry3::from_parts(Translation3::from(p), rot)
    }

    /// Forward kinematics as rotation matrix and position (metres) of the flange in the base frame.
    fn fk_flange_rp(&self, q: &[f64; 7]) -> (Matrix3<f64>, Vector3<f64>) {
        let a = [0.0, 0.0, 0.0, self.a4, self.a5, 0.0, self.a7];
        let d = [self.d1, 0.0, self.d3, 0.0, self.d5, 0.0, 0.0];
        let mut r = Matrix3::identity();
        let mut p = Vector3::zeros();
        for i in 0..7 {
            // Rx(alpha) Tx(a): translate along the previous x axis (Rx does not move it).
            p += r.column(0) * a[i];
            let (s, c) = q[i].sin_cos();
            r *= rx_rz(ALPHA_COS[i], ALPHA_SIN[i], c, s);
            // Rz(q) Tz(d): translate along the new z axis.
            p += r.column(2) * d[i];
        }
        p += r.column(2) * self.d_flange;
        (r, p)
    }

    /// Frame 6, wrist centre and elbow bend for one flange pose and q7 (module docs steps 1-2).
    fn prepare(&self, t_base_flange: &Isometry3<f64>, q7: f64) -> Result<Prepared, IkError> {
        if !pose_is_finite(t_base_flange) {
            return Err(IkError::NonFinitePose);
        }
        let r = rotation_matrix(&t_base_flange.rotation).ok_or(IkError::NonFinitePose)?;
        if !(q7 >= self.q_min[6] && q7 <= self.q_max[6]) {
            return Err(IkError::Q7OutOfLimits { q7 });
        }
        let p = t_base_flange.translation.vector;
        let x_f = r.column(0).into_owned();
        let y_f = r.column(1).into_owned();
        let z_f = r.column(2).into_owned();
        let (s7, c7) = q7.sin_cos();
        let x6 = x_f * c7 - y_f * s7;
        let z6 = x_f * s7 + y_f * c7;
        let y6 = -z_f;
        let o7 = p - z_f * self.d_flange;
        let w = o7 - x6 * self.a7;
        // S - W, S = O_2 = (0, 0, d1).
        let sw = Vector3::new(-w.x, -w.y, self.d1 - w.z);
        let dist2 = sw.norm_squared();
        let (l1, l2) = (self.l_upper, self.l_fore);
        let mut k = (dist2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if k > 1.0 {
            let distance_m = dist2.sqrt();
            let max_m = l1 + l2;
            if distance_m - max_m > REACH_TOLERANCE_M {
                return Err(IkError::OutOfReach { distance_m, max_m });
            }
            k = 1.0;
        } else if k < -1.0 {
            let distance_m = dist2.sqrt();
            let min_m = (l1 - l2).abs();
            if min_m - distance_m > REACH_TOLERANCE_M {
                return Err(IkError::TooCloseToShoulder { distance_m, min_m });
            }
            k = -1.0;
        }
        let r06 = Matrix3::from_columns(&[x6, y6, z6]);
        Ok(Prepared { r06, v: r06.tr_mul(&sw), theta: k.acos(), q7 })
    }

    /// q4 of one elbow branch (module docs step 2).
    fn elbow(&self, prep: &Prepared, hyperextended: bool) -> Result<Elbow, Fail> {
        let raw = if hyperextended { self.q4_straight + prep.theta } else { self.q4_straight - prep.theta };
        let q4 = fit_limits(raw, self.q_min[3], self.q_max[3]).ok_or(Fail::Limits)?;
        let (s4, c4) = q4.sin_cos();
        Ok(Elbow { q4, c4, s4, ux: self.a4 * c4 + self.d3 * s4 + self.a5, uy: self.d3 * c4 - self.a4 * s4 + self.d5 })
    }

    /// `|p_x|` of module docs step 3 for one elbow branch, or `Infeasible` if this q7 cannot
    /// orient frame 6.
    fn wrist_px_abs(prep: &Prepared, e: &Elbow) -> Result<f64, Fail> {
        let disc = e.ux * e.ux - prep.v.z * prep.v.z;
        if disc < -WRIST_TOLERANCE_M2 {
            return Err(Fail::Infeasible);
        }
        Ok(disc.max(0.0).sqrt())
    }

    /// q5, q6 and `R_03` of one (elbow, wrist) branch (module docs steps 3-4).
    fn arm(&self, prep: &Prepared, e: &Elbow, px_abs: f64, wrist_positive: bool) -> Result<Arm, Fail> {
        let v = &prep.v;
        // cos q5 = -p_x / u_x must have the requested sign.
        let px = if wrist_positive == (e.ux < 0.0) { px_abs } else { -px_abs };
        let py = -e.uy;
        let q6 = (v.x * py - v.y * px).atan2(v.x * px + v.y * py);
        let q5 = (-e.ux * v.z).atan2(-e.ux * px);
        let q5 = fit_limits(q5, self.q_min[4], self.q_max[4]).ok_or(Fail::Limits)?;
        let q6 = fit_limits(q6, self.q_min[5], self.q_max[5]).ok_or(Fail::Limits)?;
        let (s5, c5) = q5.sin_cos();
        let (s6, c6) = q6.sin_cos();
        let r36 = rx_rz(0.0, 1.0, e.c4, e.s4) * rx_rz(0.0, -1.0, c5, s5) * rx_rz(0.0, 1.0, c6, s6);
        Ok(Arm { q4: e.q4, q5, q6, r03: prep.r06 * r36.transpose() })
    }

    /// Completes a solution from `R_03` and a chosen q1 (module docs step 4). `q1` must already
    /// be within limits.
    fn shoulder_from_q1(&self, prep: &Prepared, arm: &Arm, q1: f64) -> Result<[f64; 7], Fail> {
        let r = &arm.r03;
        let (s1, c1) = q1.sin_cos();
        let q2 = (c1 * r[(0, 2)] + s1 * r[(1, 2)]).atan2(r[(2, 2)]);
        let (s2, c2) = q2.sin_cos();
        let q3 = (c1 * r[(1, 0)] - s1 * r[(0, 0)]).atan2(c2 * (c1 * r[(0, 0)] + s1 * r[(1, 0)]) - s2 * r[(2, 0)]);
        let q2 = fit_limits(q2, self.q_min[1], self.q_max[1]).ok_or(Fail::Limits)?;
        let q3 = fit_limits(q3, self.q_min[2], self.q_max[2]).ok_or(Fail::Limits)?;
        Ok([q1, q2, q3, arm.q4, arm.q5, arm.q6, prep.q7])
    }

    /// `|sin q2|` of a branch.
    fn sin_q2_abs(arm: &Arm) -> f64 {
        arm.r03[(0, 2)].hypot(arm.r03[(1, 2)])
    }

    /// One shoulder branch of a non-singular arm branch.
    fn shoulder(&self, prep: &Prepared, arm: &Arm, positive: bool) -> Result<[f64; 7], Fail> {
        let sigma = if positive { 1.0 } else { -1.0 };
        let q1 = (sigma * arm.r03[(1, 2)]).atan2(sigma * arm.r03[(0, 2)]);
        let q1 = fit_limits(q1, self.q_min[0], self.q_max[0]).ok_or(Fail::Limits)?;
        self.shoulder_from_q1(prep, arm, q1)
    }

    /// All inverse-kinematics solutions for the flange pose `t_base_flange` (flange frame in the
    /// base frame, metres) with joint 7 fixed at `q7` (radians).
    ///
    /// Returns up to [`MAX_SOLUTIONS`] joint vectors (one per [`IkCase`], shoulder × elbow ×
    /// wrist), each within the joint limits and reproducing the pose; see [`IkSolutions`] for the
    /// angle normalisation. Branches at the shoulder singularity are left out (q1 is undetermined
    /// there; use [`PandaIk::solve_case_consistent`]), as are duplicates where two branches
    /// coincide exactly (stretched elbow, wrist branch boundary).
    ///
    /// # Errors
    ///
    /// [`IkError::NonFinitePose`], [`IkError::Q7OutOfLimits`], [`IkError::OutOfReach`],
    /// [`IkError::TooCloseToShoulder`] for bad input; if no branch survives, the most specific
    /// reason: [`IkError::ShoulderSingular`] if a singular branch was dropped, else
    /// [`IkError::NoSolutionWithinLimits`] if a limit rejected one, else [`IkError::Q7Infeasible`].
    pub fn solve_all(&self, t_base_flange: &Isometry3<f64>, q7: f64) -> Result<IkSolutions, IkError> {
        let prep = self.prepare(t_base_flange, q7)?;
        let mut out = IkSolutions::EMPTY;
        let (mut limits, mut singular) = (false, false);
        let mut record = |f: Fail| match f {
            Fail::Limits => limits = true,
            Fail::Singular => singular = true,
            Fail::Infeasible => {}
        };
        // Enumerate in IkCase::index order: wrist (bit 2), elbow (bit 1), shoulder (bit 0).
        let mut elbows = [None, None];
        for (i, slot) in elbows.iter_mut().enumerate() {
            let hyper = i == 1;
            if hyper && prep.theta == 0.0 {
                continue; // identical to the normal branch
            }
            match self.elbow(&prep, hyper) {
                Ok(e) => match Self::wrist_px_abs(&prep, &e) {
                    Ok(px_abs) => *slot = Some((e, px_abs)),
                    Err(f) => record(f),
                },
                Err(f) => record(f),
            }
        }
        for wrist_positive in [false, true] {
            for (i, slot) in elbows.iter().enumerate() {
                let Some((e, px_abs)) = slot else { continue };
                if !wrist_positive && *px_abs == 0.0 {
                    continue; // identical to the other wrist branch
                }
                let arm = match self.arm(&prep, e, *px_abs, wrist_positive) {
                    Ok(a) => a,
                    Err(f) => {
                        record(f);
                        continue;
                    }
                };
                if Self::sin_q2_abs(&arm) < SHOULDER_SINGULAR_SIN {
                    record(Fail::Singular);
                    continue;
                }
                for shoulder_positive in [false, true] {
                    match self.shoulder(&prep, &arm, shoulder_positive) {
                        Ok(q) => out.push(IkCase { shoulder_positive, elbow_hyperextended: i == 1, wrist_positive }, q),
                        Err(f) => record(f),
                    }
                }
            }
        }
        if !out.is_empty() {
            Ok(out)
        } else if singular {
            Err(IkError::ShoulderSingular)
        } else if limits {
            Err(IkError::NoSolutionWithinLimits)
        } else {
            Err(IkError::Q7Infeasible)
        }
    }

    /// The solution for the flange pose `t_base_flange` (flange in base frame, metres) with joint 7
    /// at `q7` (radians) that lies in the same [`IkCase`] as `q_current` (radians), so that
    /// successive calls along a motion do not flip between branches.
    ///
    /// The elbow and wrist cases are taken from `q_current` by sign ([`PandaIk::case_of`]). The
    /// shoulder case is too, except inside the band `|q_current[1]| <`
    /// [`SHOULDER_CASE_BAND_RAD`], where the shoulder branch closest to `q_current` (sum of
    /// |Δq1|, |Δq2|, |Δq3|, wrapped) is taken so that a motion through q2 = 0 is followed without
    /// a π flip. At the shoulder singularity (`|sin q2| <` [`SHOULDER_SINGULAR_SIN`]) q1 is
    /// kept from `q_current` (if within limits) and q2, q3 are fitted to it.
    ///
    /// The result is normalised as described on [`IkSolutions`]. Costs a bit less than half of
    /// [`PandaIk::solve_all`] (it evaluates one elbow/wrist branch instead of up to four).
    ///
    /// # Errors
    ///
    /// [`IkError::NonFiniteJoints`] if `q_current` is not finite; the input errors of
    /// [`PandaIk::solve_all`]; [`IkError::Q7Infeasible`] if this q7 cannot orient the wrist in
    /// the current elbow branch; [`IkError::NoSolutionWithinLimits`] if the solution of the
    /// current case violates a joint limit (another case may still be within limits). Never
    /// returns [`IkError::ShoulderSingular`].
    pub fn solve_case_consistent(
        &self,
        t_base_flange: &Isometry3<f64>,
        q7: f64,
        q_current: &[f64; 7],
    ) -> Result<[f64; 7], IkError> {
        if !q_current.iter().all(|v| v.is_finite()) {
            return Err(IkError::NonFiniteJoints);
        }
        let case = self.case_of(q_current);
        let prep = self.prepare(t_base_flange, q7)?;
        let e = self.elbow(&prep, case.elbow_hyperextended).map_err(Fail::error)?;
        let px_abs = Self::wrist_px_abs(&prep, &e).map_err(Fail::error)?;
        let arm = self.arm(&prep, &e, px_abs, case.wrist_positive).map_err(Fail::error)?;

        if Self::sin_q2_abs(&arm) < SHOULDER_SINGULAR_SIN {
            let q1 = fit_limits(q_current[0], self.q_min[0], self.q_max[0]).ok_or(IkError::NoSolutionWithinLimits)?;
            return self.shoulder_from_q1(&prep, &arm, q1).map_err(Fail::error);
        }
        if q_current[1].abs() >= SHOULDER_CASE_BAND_RAD {
            return self.shoulder(&prep, &arm, case.shoulder_positive).map_err(Fail::error);
        }
        let distance = |q: &[f64; 7]| {
            wrap_pi(q[0] - q_current[0]).abs() + (q[1] - q_current[1]).abs() + wrap_pi(q[2] - q_current[2]).abs()
        };
        match (self.shoulder(&prep, &arm, false), self.shoulder(&prep, &arm, true)) {
            (Ok(a), Ok(b)) => Ok(if distance(&b) < distance(&a) { b } else { a }),
            (Ok(a), Err(_)) => Ok(a),
            (Err(_), Ok(b)) => Ok(b),
            (Err(f), Err(_)) => Err(f.error()),
        }
    }

    /// Joints that hold a pen of `pen_length_m` along the flange's z upright (the flange's z
    /// along the base's -z) with its tip at `tip_base` (base frame, m): case-consistent with
    /// `q_current`, q7 (the redundancy) tried from pi/4 outwards in 0.05 rad steps, 40 of them, as
    /// a person turns the wrist; the first that solves. `None` if none does.
    pub fn solve_pen_upright(
        &self,
        tip_base: &Vector3<f64>,
        pen_length_m: f64,
        q_current: &[f64; 7],
    ) -> Option<[f64; 7]> {
        let t = Isometry3::from_parts(
            Translation3::from(tip_base + Vector3::z() * pen_length_m),
            UnitQuaternion::from_euler_angles(PI, 0.0, 0.0),
        );
        (0..40)
            .map(|i| core::f64::consts::FRAC_PI_4 + if i % 2 == 0 { 1.0 } else { -1.0 } * (i / 2) as f64 * 0.05)
            .find_map(|q7| self.solve_case_consistent(&t, q7, q_current).ok())
    }

    /// Case-consistent solution for a tool frame: `t_base_tool` is the desired tool pose in the
    /// base frame and `t_flange_tool` the fixed tool pose in the flange frame (metres); the flange
    /// target is `t_base_tool · t_flange_tool⁻¹`. Otherwise identical to
    /// [`PandaIk::solve_case_consistent`] (same `q7` and `q_current`; the result is the joint
    /// vector in radians).
    ///
    /// # Errors
    ///
    /// Those of [`PandaIk::solve_case_consistent`]; [`IkError::NonFinitePose`] also covers a
    /// non-finite `t_flange_tool`.
    pub fn solve_tool_case_consistent(
        &self,
        t_base_tool: &Isometry3<f64>,
        t_flange_tool: &Isometry3<f64>,
        q7: f64,
        q_current: &[f64; 7],
    ) -> Result<[f64; 7], IkError> {
        if !pose_is_finite(t_flange_tool) {
            return Err(IkError::NonFinitePose);
        }
        let t_base_flange = t_base_tool * t_flange_tool.inverse();
        self.solve_case_consistent(&t_base_flange, q7, q_current)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use avatar_core::rng::SplitMix64;

    /// A configuration uniform within the joint limits.
    fn random_config(rng: &mut SplitMix64, ik: &PandaIk) -> [f64; 7] {
        core::array::from_fn(|i| rng.uniform(ik.q_min()[i], ik.q_max()[i]))
    }

    const Q_READY: [f64; 7] = PANDA_Q_READY;

    /// (max position error in metres, max rotation-matrix entry error).
    fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
        let dp = (a.translation.vector - b.translation.vector).amax();
        let dr = (a.rotation.to_rotation_matrix().matrix() - b.rotation.to_rotation_matrix().matrix()).amax();
        (dp, dr)
    }

    fn joint_error(a: &[f64; 7], b: &[f64; 7]) -> f64 {
        (0..7).map(|i| wrap_pi(a[i] - b[i]).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn ready_pose_sanity() {
        let ik = PandaIk::default();
        let t = ik.fk_flange(&Q_READY);
        let p = t.translation.vector;
        assert!((p - Vector3::new(0.307, 0.0, 0.590)).amax() < 1e-3, "flange at {p:?}");
        // Flange z points down in the ready pose.
        let z = t.rotation * Vector3::z();
        assert!((z - Vector3::new(0.0, 0.0, -1.0)).amax() < 1e-12);
        let case = ik.case_of(&Q_READY);
        assert_eq!(case, IkCase { shoulder_positive: false, elbow_hyperextended: false, wrist_positive: true });
        let q = ik.solve_case_consistent(&t, Q_READY[6], &Q_READY).unwrap();
        assert!(joint_error(&q, &Q_READY) < 1e-12, "{q:?}");
        let all = ik.solve_all(&t, Q_READY[6]).unwrap();
        assert_eq!(all.find_case(case).map(|s| joint_error(s, &Q_READY) < 1e-12), Some(true));
        for s in &all {
            let (dp, dr) = pose_error(&ik.fk_flange(s), &t);
            assert!(dp < 1e-12 && dr < 1e-12);
        }
    }

    #[test]
    fn the_pen_upright_puts_its_tip_on_the_point_with_the_flange_down() {
        let ik = PandaIk::default();
        let tip = Vector3::new(0.45, 0.1, 0.02);
        let q = ik.solve_pen_upright(&tip, 0.2, &Q_READY).unwrap();
        let t = ik.fk_flange(&q);
        assert!((t.translation.vector - (tip + Vector3::z() * 0.2)).amax() < 1e-9, "{t:?}");
        assert!((t.rotation * Vector3::z() - Vector3::new(0.0, 0.0, -1.0)).amax() < 1e-9);
        assert!(ik.solve_pen_upright(&Vector3::new(3.0, 0.0, 0.0), 0.2, &Q_READY).is_none(), "out of reach");
    }

    #[test]
    fn case_index_round_trip() {
        for i in 0..MAX_SOLUTIONS {
            assert_eq!(IkCase::from_index(i).index(), i);
        }
    }

    /// Exclusion band of the main random sweep: |q2| < 0.1 rad (the shoulder singularity band,
    /// where q1 and q3 are ill-conditioned and the case-consistent solver switches to
    /// nearest-branch selection). Nothing else is excluded: the stretched elbow and the wrist
    /// branch boundary (cos q5 = 0) need no band. The band itself is covered by
    /// `random_round_trip_shoulder_band`.
    fn near_singular(q: &[f64; 7]) -> bool {
        q[1].abs() < 0.1
    }

    /// Checks one configuration: every solution of `solve_all` reproduces `fk_flange(q)`, is
    /// within limits and has the reported case; the own case is among them; the case-consistent
    /// solution seeded with `q` equals `q`. Returns (position error m, rotation entry error,
    /// joint error rad, number of solutions).
    fn check_round_trip(ik: &PandaIk, q: &[f64; 7]) -> (f64, f64, f64, usize) {
        let t = ik.fk_flange(q);
        let all = ik.solve_all(&t, q[6]).unwrap_or_else(|e| panic!("{q:?}: {e}"));
        let (mut worst_dp, mut worst_dr) = (0.0f64, 0.0f64);
        for (case, s) in all.iter_with_cases() {
            let (dp, dr) = pose_error(&ik.fk_flange(s), &t);
            worst_dp = worst_dp.max(dp);
            worst_dr = worst_dr.max(dr);
            assert!(dp < 1e-9 && dr < 1e-9, "q {q:?} sol {s:?}: dp {dp:e} dr {dr:e}");
            assert_eq!(ik.case_of(s), case, "q {q:?} sol {s:?}");
            for i in 0..7 {
                assert!(s[i] >= ik.q_min()[i] && s[i] <= ik.q_max()[i], "{s:?}");
            }
        }
        let own = all
            .find_case(ik.case_of(q))
            .unwrap_or_else(|| panic!("own case missing: {q:?} {:?} {all:?}", ik.case_of(q)));
        let mut worst_dq = joint_error(own, q);
        let cc = ik.solve_case_consistent(&t, q[6], q).unwrap_or_else(|e| panic!("{q:?}: {e}"));
        let dq = (0..7).map(|i| (cc[i] - q[i]).abs()).fold(0.0, f64::max);
        worst_dq = worst_dq.max(dq);
        assert!(dq < 1e-7, "q {q:?} cc {cc:?}: dq {dq:e}");
        (worst_dp, worst_dr, worst_dq, all.len())
    }

    #[test]
    fn random_round_trip_100k() {
        let ik = PandaIk::default();
        let mut rng = SplitMix64(0x5EED_1CE5_0FFA_1100);
        let n = 100_000;
        let (mut skipped, mut checked, mut solutions) = (0usize, 0usize, 0usize);
        let (mut worst_dp, mut worst_dr, mut worst_dq) = (0.0f64, 0.0f64, 0.0f64);
        let mut count_hist = [0usize; MAX_SOLUTIONS + 1];
        for _ in 0..n {
            let q = random_config(&mut rng, &ik);
            if near_singular(&q) {
                skipped += 1;
                continue;
            }
            checked += 1;
            let (dp, dr, dq, len) = check_round_trip(&ik, &q);
            worst_dp = worst_dp.max(dp);
            worst_dr = worst_dr.max(dr);
            worst_dq = worst_dq.max(dq);
            solutions += len;
            count_hist[len] += 1;
        }
        eprintln!(
            "random sweep: {n} drawn, {skipped} skipped ({:.2} %), {checked} checked, {solutions} solutions, \
             poses by number of solutions {count_hist:?}, worst position error {worst_dp:.3e} m, worst \
             rotation entry error {worst_dr:.3e}, worst joint error {worst_dq:.3e} rad",
            100.0 * skipped as f64 / n as f64
        );
        assert!(skipped < n / 10, "too many skipped: {skipped}");
    }

    /// The configurations the main sweep skips (|q2| < 0.1 rad) pass the same checks.
    #[test]
    fn random_round_trip_shoulder_band() {
        let ik = PandaIk::default();
        let mut rng = SplitMix64(0x0BAD_5EED);
        let (mut worst_dp, mut worst_dr, mut worst_dq) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..10_000 {
            let mut q = random_config(&mut rng, &ik);
            q[1] = rng.uniform(-0.1, 0.1);
            let (dp, dr, dq, _) = check_round_trip(&ik, &q);
            worst_dp = worst_dp.max(dp);
            worst_dr = worst_dr.max(dr);
            worst_dq = worst_dq.max(dq);
        }
        eprintln!(
            "shoulder band sweep: 10000 checked, worst position error {worst_dp:.3e} m, worst rotation \
             entry error {worst_dr:.3e}, worst joint error {worst_dq:.3e} rad"
        );
    }

    /// Configurations with one joint exactly on a limit still solve (limit tolerance).
    #[test]
    fn joints_on_limits() {
        let ik = PandaIk::default();
        let mut rng = SplitMix64(3);
        let mut checked = 0;
        while checked < 60_000 {
            let mut q = random_config(&mut rng, &ik);
            let j = checked % 6;
            q[j] = if checked % 12 < 6 { ik.q_min()[j] } else { ik.q_max()[j] };
            if near_singular(&q) {
                continue;
            }
            checked += 1;
            check_round_trip(&ik, &q);
        }
    }

    /// DH frames 0..=7 (rotation, origin) in the base frame, for checks against the paper's
    /// geometric definitions.
    fn frames(ik: &PandaIk, q: &[f64; 7]) -> [(Matrix3<f64>, Vector3<f64>); 8] {
        let a = [0.0, 0.0, 0.0, ik.a4, ik.a5, 0.0, ik.a7];
        let d = [ik.d1, 0.0, ik.d3, 0.0, ik.d5, 0.0, 0.0];
        let mut out = [(Matrix3::identity(), Vector3::zeros()); 8];
        for i in 0..7 {
            let (r, p) = out[i];
            let p = p + r.column(0) * a[i];
            let r = r * rx_rz(ALPHA_COS[i], ALPHA_SIN[i], q[i].cos(), q[i].sin());
            out[i + 1] = (r, p + r.column(2) * d[i]);
        }
        out
    }

    /// The case definitions agree with the paper's: shoulder case is the sign of q2 by
    /// definition; wrist case `cos q5 >= 0` equals the paper's
    /// `((O_H - O_6) × (O_2 - O_6)) · z_6 > 0` with `O_H = O_4 - a4 x_4`; the shoulder singularity
    /// is the upper arm `z_3` parallel to `z_1`; `q4_straight` makes `O_2, O_4, O_6` collinear.
    #[test]
    fn cases_match_paper_geometry() {
        let ik = PandaIk::default();
        let mut rng = SplitMix64(11);
        for _ in 0..20_000 {
            let q = random_config(&mut rng, &ik);
            let f = frames(&ik, &q);
            let (o2, o4, o6) = (f[2].1, f[4].1, f[6].1);
            let o_h = o4 - f[4].0.column(0) * ik.a4;
            assert!((o_h - (o6 - f[5].0.column(2) * ik.d5)).amax() < 1e-12);
            let paper = (o_h - o6).cross(&(o2 - o6)).dot(&f[6].0.column(2));
            if q[4].cos().abs() > 1e-9 {
                assert_eq!(paper > 0.0, ik.case_of(&q).wrist_positive, "{q:?}");
            }
            // z_3 · z_1 = cos q2.
            assert!((f[3].0.column(2).dot(&Vector3::z()) - q[1].cos()).abs() < 1e-12);
            // Joints 5 and 6 intersect at the wrist centre; the flange is 0.107 m along z_7.
            assert!((f[5].1 - o6).amax() < 1e-15);
            let t = ik.fk_flange(&q);
            assert!((t.translation.vector - (f[7].1 + f[7].0.column(2) * ik.d_flange)).amax() < 1e-15);
        }
        let mut q = Q_READY;
        q[3] = ik.q4_straight();
        let f = frames(&ik, &q);
        let (a, b) = (f[4].1 - f[2].1, f[6].1 - f[4].1);
        assert!(a.cross(&b).norm() < 1e-15 && a.dot(&b) > 0.0);
        assert!(((f[6].1 - f[2].1).norm() - ik.max_reach_m()).abs() < 1e-15);
    }

    /// Random poses solved with a q7 different from the generating one: any returned solution must
    /// reproduce the pose with the requested q7, and the failures must be of the expected kinds.
    #[test]
    fn random_other_q7() {
        let ik = PandaIk::default();
        let mut rng = SplitMix64(42);
        let mut infeasible = 0;
        let mut ok = 0;
        for _ in 0..20_000 {
            let q = random_config(&mut rng, &ik);
            let t = ik.fk_flange(&q);
            let q7 = rng.uniform(ik.q_min()[6], ik.q_max()[6]);
            match ik.solve_all(&t, q7) {
                Ok(all) => {
                    ok += 1;
                    for s in &all {
                        assert_eq!(s[6], q7);
                        let (dp, dr) = pose_error(&ik.fk_flange(s), &t);
                        assert!(dp < 1e-9 && dr < 1e-9, "dp {dp:e} dr {dr:e}");
                    }
                }
                Err(IkError::Q7Infeasible) => infeasible += 1,
                Err(
                    IkError::NoSolutionWithinLimits | IkError::OutOfReach { .. } | IkError::TooCloseToShoulder { .. },
                ) => {}
                Err(e) => panic!("unexpected {e:?}"),
            }
        }
        assert!(ok > 5_000 && infeasible > 0, "ok {ok} infeasible {infeasible}");
    }

    #[test]
    fn errors() {
        let ik = PandaIk::default();
        let far = Isometry3::translation(2.0, 0.0, 0.333);
        match ik.solve_all(&far, 0.0) {
            Err(IkError::OutOfReach { distance_m, max_m }) => {
                assert!(distance_m > 1.8 && (max_m - 0.7194).abs() < 1e-4, "{distance_m} {max_m}");
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(ik.solve_case_consistent(&far, 0.0, &Q_READY), Err(IkError::OutOfReach { .. })));

        let nan = Isometry3::translation(f64::NAN, 0.0, 0.5);
        assert_eq!(ik.solve_all(&nan, 0.0), Err(IkError::NonFinitePose));
        assert_eq!(ik.solve_case_consistent(&nan, 0.0, &Q_READY), Err(IkError::NonFinitePose));
        let t = ik.fk_flange(&Q_READY);
        let bad_tool = Isometry3::translation(0.0, 0.0, f64::INFINITY);
        assert_eq!(ik.solve_tool_case_consistent(&t, &bad_tool, 0.0, &Q_READY), Err(IkError::NonFinitePose));

        assert_eq!(ik.solve_all(&t, 3.0), Err(IkError::Q7OutOfLimits { q7: 3.0 }));
        assert_eq!(ik.solve_case_consistent(&t, -2.9, &Q_READY), Err(IkError::Q7OutOfLimits { q7: -2.9 }));
        assert!(matches!(ik.solve_all(&t, f64::NAN), Err(IkError::Q7OutOfLimits { .. })));

        let mut q_nan = Q_READY;
        q_nan[2] = f64::NAN;
        assert_eq!(ik.solve_case_consistent(&t, 0.5, &q_nan), Err(IkError::NonFiniteJoints));

        // Wrist centre exactly at the shoulder: q7 = 0, identity orientation, so x_6 = x_F.
        let close = Isometry3::translation(0.088, 0.0, 0.333 + 0.107);
        assert!(matches!(ik.solve_all(&close, 0.0), Err(IkError::TooCloseToShoulder { .. })));

        // Display and Error work without allocation-specific types.
        let e: &dyn std::error::Error = &IkError::ShoulderSingular;
        assert!(e.to_string().contains("shoulder"));
    }

    #[test]
    fn tool_pen() {
        let ik = PandaIk::default();
        let t_flange_tool = Isometry3::translation(0.0, 0.0, 0.2);
        let mut rng = SplitMix64(7);
        let mut checked = 0;
        while checked < 2_000 {
            let q = random_config(&mut rng, &ik);
            if near_singular(&q) {
                continue;
            }
            checked += 1;
            let t_base_tool = ik.fk_flange(&q) * t_flange_tool;
            let s = ik.solve_tool_case_consistent(&t_base_tool, &t_flange_tool, q[6], &q).unwrap();
            assert!(joint_error(&s, &q) < 1e-7, "{q:?} {s:?}");
            let (dp, dr) = pose_error(&(ik.fk_flange(&s) * t_flange_tool), &t_base_tool);
            assert!(dp < 1e-9 && dr < 1e-9);
        }
        // The pen tip of the ready pose is 0.2 m below the flange.
        let tip = ik.fk_flange(&Q_READY) * t_flange_tool;
        assert!((tip.translation.vector - Vector3::new(0.307, 0.0, 0.390)).amax() < 1e-3);
    }

    /// At q2 = 0 exactly, `solve_all` drops the singular pair and the case-consistent solver keeps
    /// q1 from `q_current`.
    #[test]
    fn shoulder_singularity() {
        let ik = PandaIk::default();
        let q = [0.3, 0.0, -0.2, -1.5, 0.4, 1.8, 0.1];
        let t = ik.fk_flange(&q);
        let all = ik.solve_all(&t, q[6]).unwrap();
        let case = ik.case_of(&q);
        assert!(all.find_case(case).is_none());
        assert!(all.find_case(IkCase { shoulder_positive: !case.shoulder_positive, ..case }).is_none());
        for seed_q1 in [0.3, 1.0, -2.0] {
            let mut seed = q;
            seed[0] = seed_q1;
            let s = ik.solve_case_consistent(&t, q[6], &seed).unwrap();
            assert!((s[0] - seed_q1).abs() < 1e-15);
            assert!((wrap_pi(s[0] + s[2]) - wrap_pi(q[0] + q[2])).abs() < 1e-9);
            let (dp, dr) = pose_error(&ik.fk_flange(&s), &t);
            assert!(dp < 1e-9 && dr < 1e-9, "{dp:e} {dr:e}");
        }
    }

    /// A joint-space motion with q2 passing through zero is followed by successive
    /// case-consistent calls (each seeded with the previous result) without a flip.
    #[test]
    fn track_through_q2_zero() {
        let ik = PandaIk::default();
        let start = [0.2, -0.08, 0.3, -1.2, 0.5, 1.5, -0.4];
        let mut prev = start;
        for k in 0..=160 {
            let mut q = start;
            q[1] = -0.08 + 0.001 * k as f64;
            q[0] += 0.002 * k as f64;
            let t = ik.fk_flange(&q);
            let s = ik.solve_case_consistent(&t, q[6], &prev).unwrap();
            let (dp, dr) = pose_error(&ik.fk_flange(&s), &t);
            assert!(dp < 1e-9 && dr < 1e-9);
            if q[1].abs() > 1e-6 {
                assert!(joint_error(&s, &q) < 1e-6, "step {k}: {q:?} -> {s:?}");
            }
            assert!(joint_error(&s, &prev) < 0.01, "jump at step {k}: {prev:?} -> {s:?}");
            prev = s;
        }
    }

    /// All solutions of `solve_all` are distinct cases, sorted by case index.
    #[test]
    fn solutions_sorted_and_distinct() {
        let ik = PandaIk::default();
        let mut rng = SplitMix64(99);
        let mut max_len = 0;
        for _ in 0..5_000 {
            let q = random_config(&mut rng, &ik);
            if let Ok(all) = ik.solve_all(&ik.fk_flange(&q), q[6]) {
                max_len = max_len.max(all.len());
                for w in all.cases().windows(2) {
                    assert!(w[0].index() < w[1].index());
                }
            }
        }
        assert!(max_len > 4, "hyperextended elbow branch never seen");
    }
}
