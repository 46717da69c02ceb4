//! The rendered frames as H.264, through the `openh264` crate (Cisco's encoder, built from its
//! bundled source; with Debian's `nasm` installed its assembly is built too, up to 3x faster).
//!
//! Constrained baseline (no B-frames, so every frame is sent as soon as it is encoded), one
//! access unit per camera frame (frame skipping off: the rate control never drops one), an IDR
//! with SPS and PPS in front every `idr_every` frames, Annex B byte stream (start codes), as
//! `foxglove.CompressedVideo` and WebRTC want it. The encoder is single-threaded and timed by the
//! frame's tick, not the wall clock, so the same frames give the same bytes.

use openh264::OpenH264API;
use openh264::encoder::{
    BitRate, Complexity, Encoder, EncoderConfig, FrameRate, FrameType, IntraFramePeriod, Profile, RateControlMode,
    SpsPpsStrategy, UsageType,
};
use openh264::formats::{RgbSliceU8, YUVBuffer};

/// The encoder's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VideoConfig {
    pub width: usize,
    pub height: usize,
    /// Frames per second (the camera rate).
    pub fps: f64,
    /// Target bit rate, bit/s.
    pub bitrate_bps: u32,
    /// An IDR (with SPS and PPS) every this many frames.
    pub idr_every: u32,
}

/// One encoded frame.
#[derive(Debug)]
pub struct EncodedFrame<'a> {
    /// The access unit, Annex B.
    pub annex_b: &'a [u8],
    /// It is an IDR (decodable on its own; SPS and PPS in front).
    pub keyframe: bool,
}

/// An H.264 encoder of RGB frames of one size. Its buffers are sized once.
pub struct Video {
    config: VideoConfig,
    encoder: Encoder,
    yuv: YUVBuffer,
    out: Vec<u8>,
    frames: u64,
}

impl std::fmt::Debug for Video {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Video").field("config", &self.config).field("frames", &self.frames).finish()
    }
}

impl Video {
    /// An encoder for `config`; the size must be even in both directions (4:2:0 chroma).
    pub fn new(config: VideoConfig) -> Result<Self, String> {
        if !config.width.is_multiple_of(2)
            || !config.height.is_multiple_of(2)
            || config.width == 0
            || config.height == 0
        {
            return Err(format!(
                "{} x {}: the video needs an even, non-zero width and height",
                config.width, config.height
            ));
        }
        let c = EncoderConfig::new()
            .bitrate(BitRate::from_bps(config.bitrate_bps))
            .max_frame_rate(FrameRate::from_hz(config.fps as f32))
            .usage_type(UsageType::CameraVideoRealTime)
            .rate_control_mode(RateControlMode::Bitrate)
            .profile(Profile::Baseline)
            .complexity(Complexity::Low)
            .sps_pps_strategy(SpsPpsStrategy::ConstantId)
            .intra_frame_period(IntraFramePeriod::from_num_frames(config.idr_every))
            .skip_frames(false)
            .num_threads(1);
        let encoder = Encoder::with_api_config(OpenH264API::from_source(), c)
            .map_err(|e| format!("the H.264 encoder refused its settings: {e}"))?;
        Ok(Self {
            config,
            encoder,
            yuv: YUVBuffer::new(config.width, config.height),
            out: Vec::with_capacity(1 << 20),
            frames: 0,
        })
    }

    pub fn config(&self) -> &VideoConfig {
        &self.config
    }

    /// Makes the next frame an IDR (with SPS and PPS), for a viewer that lost the picture.
    pub fn force_keyframe(&mut self) {
        self.encoder.force_intra_frame();
    }

    /// Frames encoded so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Encodes one RGB frame (row-major, 3 bytes a pixel, of the configured size) taken at
    /// `timestamp_ms` (the frame's tick).
    pub fn encode(&mut self, rgb: &[u8], timestamp_ms: u64) -> Result<EncodedFrame<'_>, String> {
        let (w, h) = (self.config.width, self.config.height);
        if rgb.len() != 3 * w * h {
            return Err(format!("a frame of {} bytes is not {w} x {h} RGB", rgb.len()));
        }
        self.yuv.read_rgb8(RgbSliceU8::new(rgb, (w, h)));
        let bits = self
            .encoder
            .encode_at(&self.yuv, openh264::Timestamp::from_millis(timestamp_ms))
            .map_err(|e| format!("H.264 encoding of frame {} failed: {e}", self.frames))?;
        let keyframe = matches!(bits.frame_type(), FrameType::IDR | FrameType::I);
        self.out.clear();
        bits.write_vec(&mut self.out);
        self.frames += 1;
        Ok(EncodedFrame { annex_b: &self.out, keyframe })
    }
}

/// The NAL unit types of an Annex B access unit, in order (7 SPS, 8 PPS, 5 IDR slice, 1 slice).
pub use avatar_core::annex_b::nal_types;
