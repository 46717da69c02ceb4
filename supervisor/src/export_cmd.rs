//! `avatar export video RUN_DIR [--out FILE.mp4]`: the camera's H.264 from a run's log as an MP4
//! file that ordinary players and OpenCV open.
//!
//! The frames are copied, not re-encoded: each `/camera/video` message (Annex B, one access unit)
//! becomes one MP4 sample (its NAL units length-prefixed, the SPS and PPS moved into the track's
//! `avcC`), timed by the log (the robot's clock), the IDRs marked as sync samples. Through the
//! `mp4` crate.

use std::path::{Path, PathBuf};

use avatar_core::annex_b::nal_units;
use foxglove::Decode;
use foxglove::messages::CompressedVideo;

/// What to export.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    #[command(subcommand)]
    what: Export,
}

#[derive(Debug, clap::Subcommand)]
enum Export {
    /// The camera's video (the log's /camera/video) as an MP4 file.
    Video {
        /// The run folder (with log.mcap).
        #[arg(value_name = "RUN_DIR")]
        run: PathBuf,
        /// Where to write it (default: RUN_DIR/camera.mp4).
        #[arg(long, value_name = "FILE.mp4")]
        out: Option<PathBuf>,
    },
}

pub fn run(args: ExportArgs) -> Result<(), String> {
    match args.what {
        Export::Video { run, out } => {
            let out = out.unwrap_or_else(|| run.join("camera.mp4"));
            let (frames, seconds) = video(&run.join("log.mcap"), &out)?;
            println!("avatar: wrote {}: {frames} frames, {seconds:.2} s", out.display());
            Ok(())
        }
    }
}

/// Writes the log's `/camera/video` to `out`; (frames, seconds).
pub fn video(log: &Path, out: &Path) -> Result<(usize, f64), String> {
    let bytes = std::fs::read(log).map_err(|e| format!("{}: {e}", log.display()))?;
    let mut frames: Vec<(u64, Vec<u8>)> = Vec::new();
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| format!("{}: {e}", log.display()))?;
    for msg in stream {
        let msg = msg.map_err(|e| format!("{}: {e}", log.display()))?;
        if msg.channel.topic == "/camera/video" {
            let v = CompressedVideo::decode(&msg.data[..])
                .map_err(|e| format!("{}: a /camera/video message does not decode: {e}", log.display()))?;
            if v.format != "h264" {
                return Err(format!("{}: /camera/video is {}, not h264", log.display(), v.format));
            }
            frames.push((msg.log_time, v.data.to_vec()));
        }
    }
    if frames.is_empty() {
        return Err(format!("{}: no /camera/video messages (a run from before the camera process?)", log.display()));
    }
    // The parameter sets of the first IDR; the video starts there (a decoder needs them).
    let first_idr = frames
        .iter()
        .position(|(_, au)| nal_units(au).iter().any(|n| n.first().is_some_and(|b| b & 0x1f == 5)))
        .ok_or_else(|| format!("{}: the video has no IDR frame", log.display()))?;
    let units = nal_units(&frames[first_idr].1);
    let find = |t: u8| units.iter().find(|n| n.first().is_some_and(|b| b & 0x1f == t)).map(|n| n.to_vec());
    let (Some(sps), Some(pps)) = (find(7), find(8)) else {
        return Err(format!("{}: the first IDR carries no SPS and PPS", log.display()));
    };
    let (width, height) =
        sps_size(&sps).ok_or_else(|| format!("{}: an SPS this exporter cannot read", log.display()))?;
    let file = std::fs::File::create(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let named = |e: mp4::Error| format!("writing {}: {e}", out.display());
    let config = mp4::Mp4Config {
        major_brand: "isom".parse().unwrap(),
        minor_version: 512,
        compatible_brands: ["isom", "iso2", "avc1", "mp41"].iter().map(|b| b.parse().unwrap()).collect(),
        timescale: 1000,
    };
    let mut w = mp4::Mp4Writer::write_start(std::io::BufWriter::new(file), &config).map_err(named)?;
    w.add_track(&mp4::TrackConfig {
        track_type: mp4::TrackType::Video,
        timescale: 90_000,
        language: "und".into(),
        media_conf: mp4::MediaConfig::AvcConfig(mp4::AvcConfig {
            width,
            height,
            seq_param_set: sps,
            pic_param_set: pps,
        }),
    })
    .map_err(named)?;
    let frames = &frames[first_idr..];
    let t0 = frames[0].0;
    let to_90k = |ns: u64| (ns - t0) * 9 / 100_000;
    let mut sample = Vec::new();
    for (i, (ns, au)) in frames.iter().enumerate() {
        sample.clear();
        let mut sync = false;
        for n in nal_units(au) {
            match n.first().map(|b| b & 0x1f) {
                Some(7 | 8) | None => continue,
                Some(5) => sync = true,
                _ => {}
            }
            sample.extend_from_slice(&(n.len() as u32).to_be_bytes());
            sample.extend_from_slice(n);
        }
        let start = to_90k(*ns);
        let next = frames.get(i + 1).map_or(start + 2970, |(n, _)| to_90k(*n));
        w.write_sample(
            1,
            &mp4::Mp4Sample {
                start_time: start,
                duration: (next - start) as u32,
                rendering_offset: 0,
                is_sync: sync,
                bytes: mp4::Bytes::copy_from_slice(&sample),
            },
        )
        .map_err(named)?;
    }
    w.write_end().map_err(named)?;
    let seconds = (frames.last().unwrap().0 - t0) as f64 * 1e-9;
    Ok((frames.len(), seconds))
}

/// Width and height from a baseline-profile SPS (profile 66: no chroma format fields), with the
/// frame cropping applied.
fn sps_size(sps: &[u8]) -> Option<(u16, u16)> {
    // Remove emulation prevention bytes (00 00 03 -> 00 00).
    let mut rbsp = Vec::with_capacity(sps.len());
    let mut zeros = 0;
    for &b in &sps[1..] {
        if zeros >= 2 && b == 3 {
            zeros = 0;
            continue;
        }
        zeros = if b == 0 { zeros + 1 } else { 0 };
        rbsp.push(b);
    }
    let mut r = Bits { data: &rbsp, pos: 0 };
    let profile = r.bits(8)?;
    r.bits(16)?; // constraint flags, level
    r.ue()?; // seq_parameter_set_id
    if [100, 110, 122, 244, 44, 83, 86, 118, 128, 138, 139, 134, 135].contains(&profile) {
        return None;
    }
    r.ue()?; // log2_max_frame_num_minus4
    match r.ue()? {
        0 => {
            r.ue()?;
        }
        1 => {
            r.bits(1)?;
            r.se()?;
            r.se()?;
            for _ in 0..r.ue()? {
                r.se()?;
            }
        }
        _ => {}
    }
    r.ue()?; // max_num_ref_frames
    r.bits(1)?; // gaps_in_frame_num_value_allowed_flag
    let w_mbs = r.ue()? + 1;
    let h_map = r.ue()? + 1;
    let frame_mbs_only = r.bits(1)?;
    if frame_mbs_only == 0 {
        r.bits(1)?;
    }
    r.bits(1)?; // direct_8x8_inference_flag
    let (mut cl, mut cr, mut ct, mut cb) = (0, 0, 0, 0);
    if r.bits(1)? == 1 {
        (cl, cr, ct, cb) = (r.ue()?, r.ue()?, r.ue()?, r.ue()?);
    }
    let h_mult = 2 - frame_mbs_only;
    let width = w_mbs * 16 - 2 * (cl + cr);
    let height = h_map * 16 * h_mult - 2 * h_mult * (ct + cb);
    Some((u16::try_from(width).ok()?, u16::try_from(height).ok()?))
}

/// An exp-Golomb bit reader.
struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
}

impl Bits<'_> {
    fn bits(&mut self, n: usize) -> Option<u32> {
        let mut v = 0u32;
        for _ in 0..n {
            let byte = *self.data.get(self.pos / 8)?;
            v = (v << 1) | ((byte >> (7 - self.pos % 8)) & 1) as u32;
            self.pos += 1;
        }
        Some(v)
    }

    fn ue(&mut self) -> Option<u32> {
        let mut zeros = 0;
        while self.bits(1)? == 0 {
            zeros += 1;
            if zeros > 31 {
                return None;
            }
        }
        Some((1u32 << zeros) - 1 + self.bits(zeros)?)
    }

    fn se(&mut self) -> Option<i32> {
        let k = self.ue()? as i64;
        Some(if k % 2 == 1 { ((k + 1) / 2) as i32 } else { -(k / 2) as i32 })
    }
}
