//! One page's WebRTC connection: the camera's H.264 access units over SRTP/UDP, with NACK and
//! RTX retransmission, FlexFEC-03 repair packets (`[console] fec`), and a keyframe from the camera
//! whenever the page's receiver asks (RTCP PLI or FIR).
//!
//! The console makes the offer: Chromium accepts `video/flexfec-03` when it is offered, but never
//! puts it in its own offers (REFERENCE.md section 12), so an answering console would have no FEC
//! to choose. ICE is not trickled: the offer goes out with its host candidate once gathering is
//! complete (one UDP socket on the page's address, so the candidate is one the browser can reach).
//!
//! The access units are the camera's own (`camera/video`, the encoder of the recorded video): the
//! console encodes nothing. A page starts on the next IDR (asked of the camera when it connects).
//! RTP time follows the wall clock of arrival, so in lockstep, where the stack runs faster or
//! slower than real time, the browser still plays each frame as it comes.

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use rtc::interceptor::{
    Attribute, FlexFec03SendBuilder, Interceptor, Packet, Registry, Slot, StreamInfo, TaggedPacket,
};
use rtc::media::Sample;
use rtc::media_stream::MediaStreamTrack;
use rtc::peer_connection::configuration::RTCConfigurationBuilder;
use rtc::peer_connection::configuration::interceptor_registry::register_default_interceptors;
use rtc::peer_connection::configuration::media_engine::{
    MIME_TYPE_FLEX_FEC03, MIME_TYPE_H264, MIME_TYPE_RTX, MediaEngine,
};
use rtc::peer_connection::sdp::RTCSessionDescription;
use rtc::rtcp::payload_feedbacks::full_intra_request::FullIntraRequest;
use rtc::rtcp::payload_feedbacks::picture_loss_indication::PictureLossIndication;
use rtc::rtp::extension::HeaderExtension;
use rtc::rtp::extension::playout_delay_extension::PlayoutDelayExtension;
use rtc::rtp_transceiver::rtp_sender::{
    RTCPFeedback, RTCRtpCodec, RTCRtpCodecParameters, RTCRtpCodingParameters, RTCRtpEncodingParameters,
    RTCRtpFecParameters, RTCRtpHeaderExtensionCapability, RTCRtpRtxParameters, RtpCodecKind,
};
use rtc::rtp_transceiver::{PayloadType, SSRC};
use rtc::sansio::Protocol;
use tokio::sync::mpsc;
use webrtc::media_stream::track_local::TrackLocal;
use webrtc::media_stream::track_local::static_sample::TrackLocalStaticSample;
use webrtc::peer_connection::{
    PeerConnection, PeerConnectionBuilder, PeerConnectionEventHandler, RTCIceGatheringState, RTCPeerConnectionState,
};

use crate::VideoFrame;

/// Payload types of the offer: H.264 constrained baseline, its RTX, and FlexFEC-03.
const H264_PT: PayloadType = 102;
const RTX_PT: PayloadType = 103;
const FLEXFEC_PT: PayloadType = 49;
/// The H.264 the camera encodes: constrained baseline (42e0), level 3.1 (1f), one NAL unit or a
/// fragmented one per packet.
const H264_FMTP: &str = "level-asymmetry-allowed=1;packetization-mode=1;profile-level-id=42e01f";
/// Keyframe requests from one page closer together than this are answered by the first.
const KEYFRAME_GAP: Duration = Duration::from_millis(300);

/// How the video goes out (`[console]`).
#[derive(Debug, Clone, Copy)]
pub struct VideoSettings {
    /// The UDP socket's address (the page's address, its port `[console] udp_port`).
    pub udp: SocketAddr,
    pub fec: bool,
    pub fec_media_packets: u32,
    pub fec_repair_packets: u32,
    /// The playout-delay extension's `(min, max)` in 10 ms units, if any.
    pub playout_delay: Option<(u16, u16)>,
}

/// What a page's connection reports to its WebSocket task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerEvent {
    /// ICE gathering is complete: the offer can go out.
    Gathered,
    /// Media flows.
    Connected,
    /// The connection failed or closed.
    Closed,
    /// The receiver lost the picture (PLI or FIR).
    KeyframeWanted,
}

/// Inbound RTCP stops at the end of the interceptor chain unless one marks it for the
/// application: this marks the keyframe requests (PLI, FIR) and lets every other packet end
/// there, after the NACK responder and the reports have read it. Application-most, so every
/// interceptor sees the whole of the RTCP first.
struct KeyframeRequests {
    read: VecDeque<TaggedPacket>,
    write: VecDeque<TaggedPacket>,
}

impl Protocol<TaggedPacket, TaggedPacket, ()> for KeyframeRequests {
    type Rout = TaggedPacket;
    type Wout = TaggedPacket;
    type Eout = ();
    type Error = rtc::shared::error::Error;
    type Time = Instant;

    fn handle_read(&mut self, mut msg: TaggedPacket) -> Result<(), Self::Error> {
        if let Packet::Rtcp(packets) = &msg.message.packet {
            let wanted = packets.iter().any(|p| {
                let any = p.as_any();
                any.is::<PictureLossIndication>() || any.is::<FullIntraRequest>()
            });
            if !wanted {
                return Ok(());
            }
            msg.message.add(Attribute::DeliverToApplication);
        }
        self.read.push_back(msg);
        Ok(())
    }

    fn poll_read(&mut self) -> Option<TaggedPacket> {
        self.read.pop_front()
    }

    fn handle_write(&mut self, msg: TaggedPacket) -> Result<(), Self::Error> {
        self.write.push_back(msg);
        Ok(())
    }

    fn poll_write(&mut self) -> Option<TaggedPacket> {
        self.write.pop_front()
    }
}

impl Interceptor for KeyframeRequests {
    fn bind_local_stream(&mut self, _: &StreamInfo) {}
    fn unbind_local_stream(&mut self, _: &StreamInfo) {}
    fn bind_remote_stream(&mut self, _: &StreamInfo) {}
    fn unbind_remote_stream(&mut self, _: &StreamInfo) {}
}

struct Events(mpsc::UnboundedSender<PeerEvent>);

#[async_trait::async_trait]
impl PeerConnectionEventHandler for Events {
    async fn on_ice_gathering_state_change(&self, state: RTCIceGatheringState) {
        if state == RTCIceGatheringState::Complete {
            let _ = self.0.send(PeerEvent::Gathered);
        }
    }

    async fn on_connection_state_change(&self, state: RTCPeerConnectionState) {
        match state {
            RTCPeerConnectionState::Connected => {
                let _ = self.0.send(PeerEvent::Connected);
            }
            RTCPeerConnectionState::Failed | RTCPeerConnectionState::Closed | RTCPeerConnectionState::Disconnected => {
                let _ = self.0.send(PeerEvent::Closed);
            }
            _ => {}
        }
    }
}

fn codec(mime: &str, fmtp: &str, feedback: Vec<RTCPFeedback>, payload_type: PayloadType) -> RTCRtpCodecParameters {
    RTCRtpCodecParameters {
        rtp_codec: RTCRtpCodec {
            mime_type: mime.to_owned(),
            clock_rate: 90_000,
            channels: 0,
            sdp_fmtp_line: fmtp.to_owned(),
            rtcp_feedback: feedback,
        },
        payload_type,
    }
}

/// A page's connection: the peer, its video track, what it sent.
pub struct Peer {
    pc: Box<dyn PeerConnection>,
    track: Arc<TrackLocalStaticSample>,
    ssrc: SSRC,
    payload_type: PayloadType,
    /// Waiting for an IDR to start (or restart) on.
    waiting_for_idr: bool,
    last_sent: Option<Instant>,
    last_keyframe_request: Option<Instant>,
    playout_delay: Option<(u16, u16)>,
}

/// The playout-delay extension (<http://www.webrtc.org/experiments/rtp-hdrext/playout-delay>):
/// negotiated in the offer, carried by every packet. Chromium with a maximum of 0 hands each
/// frame to the compositor as soon as it is decoded, bypassing its jitter buffer (on this
/// project's test machine, a 720p stream's glass to glass went from 47-69 ms to 24-45 ms at the
/// median, the jitter buffer from 14-28 ms to 1-9 ms a frame).
const PLAYOUT_DELAY_URI: &str = "http://www.webrtc.org/experiments/rtp-hdrext/playout-delay";

/// Randomness for the SSRCs, from the kernel.
fn random_u32() -> u32 {
    u32::from_ne_bytes(avatar_core::token::random_bytes().unwrap_or([0; 4])) | 1
}

impl Peer {
    /// A connection with its video track; `events` hears how it goes. The offer follows with
    /// [`Self::offer`].
    pub async fn new(settings: VideoSettings, events: mpsc::UnboundedSender<PeerEvent>) -> Result<Self, String> {
        let err = |what: &str, e: rtc::shared::error::Error| format!("WebRTC {what}: {e}");
        let mut media = MediaEngine::default();
        let ccm_fir = RTCPFeedback { typ: "ccm".into(), parameter: "fir".into() };
        let h264 = codec(MIME_TYPE_H264, H264_FMTP, vec![ccm_fir], H264_PT);
        media.register_codec(h264.clone(), RtpCodecKind::Video).map_err(|e| err("H.264 codec", e))?;
        media
            .register_codec(codec(MIME_TYPE_RTX, &format!("apt={H264_PT}"), vec![], RTX_PT), RtpCodecKind::Video)
            .map_err(|e| err("RTX codec", e))?;
        if settings.playout_delay.is_some() {
            media
                .register_header_extension(
                    RTCRtpHeaderExtensionCapability { uri: PLAYOUT_DELAY_URI.into() },
                    RtpCodecKind::Video,
                    None,
                )
                .map_err(|e| err("playout-delay extension", e))?;
        }
        let mut registry = Registry::new()
            .with(Slot::from(14_000), KeyframeRequests { read: VecDeque::new(), write: VecDeque::new() });
        if settings.fec {
            // The repair stream is a codec of its own; the encoder binds only when both it and
            // the repair SSRC are negotiated.
            media
                .register_codec(
                    codec(MIME_TYPE_FLEX_FEC03, "repair-window=10000000", vec![], FLEXFEC_PT),
                    RtpCodecKind::Video,
                )
                .map_err(|e| err("FlexFEC-03 codec", e))?;
            registry = registry.with(
                Slot::FecEncoder,
                FlexFec03SendBuilder::new()
                    .with_num_media_packets(settings.fec_media_packets)
                    .with_num_fec_packets(settings.fec_repair_packets)
                    .build(),
            );
        }
        // NACK (the responder retransmits over RTX), receiver and sender reports.
        let registry = register_default_interceptors(registry, &mut media).map_err(|e| err("interceptors", e))?;
        let runtime = webrtc::runtime::default_runtime().ok_or("no WebRTC runtime (the tokio feature is off)")?;
        let pc = PeerConnectionBuilder::new()
            .with_configuration(RTCConfigurationBuilder::new().build())
            .with_media_engine(media)
            .with_interceptor_registry(registry)
            .with_handler(Arc::new(Events(events)))
            .with_runtime(runtime)
            .with_udp_addrs(vec![settings.udp])
            .build()
            .await
            .map_err(|e| err(&format!("peer connection on UDP {}", settings.udp), e))?;
        let ssrc = random_u32();
        let encoding = RTCRtpEncodingParameters {
            rtp_coding_parameters: RTCRtpCodingParameters {
                ssrc: Some(ssrc),
                rtx: Some(RTCRtpRtxParameters { ssrc: random_u32() }),
                fec: settings.fec.then(|| RTCRtpFecParameters { ssrc: random_u32() }),
                ..Default::default()
            },
            codec: h264.rtp_codec.clone(),
            ..Default::default()
        };
        let track = Arc::new(
            TrackLocalStaticSample::new(
                Instant::now(),
                MediaStreamTrack::new(
                    "camera".to_owned(),
                    "camera-video".to_owned(),
                    "the camera on the camera arm".to_owned(),
                    RtpCodecKind::Video,
                    vec![encoding],
                ),
            )
            .map_err(|e| err("video track", e))?,
        );
        let sender = pc.add_track(Arc::clone(&track) as Arc<dyn TrackLocal>).await.map_err(|e| err("add track", e))?;
        let payload_type = sender
            .get_parameters()
            .await
            .map_err(|e| err("sender parameters", e))?
            .rtp_parameters
            .codecs
            .iter()
            .find(|c| c.rtp_codec.mime_type.eq_ignore_ascii_case(MIME_TYPE_H264))
            .map(|c| c.payload_type)
            .unwrap_or(H264_PT);
        Ok(Self {
            pc: Box::new(pc),
            track,
            ssrc,
            payload_type,
            waiting_for_idr: true,
            last_sent: None,
            last_keyframe_request: None,
            playout_delay: settings.playout_delay,
        })
    }

    /// Creates the offer and sets it; the description to send is [`Self::local_description`]
    /// once [`PeerEvent::Gathered`] arrives.
    pub async fn offer(&self) -> Result<(), String> {
        let offer = self.pc.create_offer(None).await.map_err(|e| format!("WebRTC offer: {e}"))?;
        self.pc.set_local_description(offer).await.map_err(|e| format!("WebRTC offer: {e}"))
    }

    /// The offer with its candidates.
    pub async fn local_description(&self) -> Option<RTCSessionDescription> {
        self.pc.local_description().await
    }

    /// The page's answer; whether it took the playout-delay extension (if offered).
    pub async fn answer(&self, sdp: RTCSessionDescription) -> Result<bool, String> {
        let playout_delay = self.playout_delay.is_some()
            && sdp.sdp.lines().any(|l| l.starts_with("a=extmap:") && l.contains(PLAYOUT_DELAY_URI));
        self.pc.set_remote_description(sdp).await.map_err(|e| format!("the page's answer: {e}"))?;
        Ok(playout_delay)
    }

    /// The video track (its events, the keyframe requests the interceptor marked, are read on a
    /// task of their own).
    pub fn track(&self) -> Arc<TrackLocalStaticSample> {
        Arc::clone(&self.track)
    }

    /// Whether a keyframe request now would be the first for a while (and books it if so).
    pub fn keyframe_due(&mut self) -> bool {
        let due = self.last_keyframe_request.is_none_or(|t| t.elapsed() >= KEYFRAME_GAP);
        if due {
            self.last_keyframe_request = Some(Instant::now());
        }
        due
    }

    /// Starts over on the next IDR (after frames were lost on the way to this page).
    pub fn restart_on_idr(&mut self) {
        self.waiting_for_idr = true;
    }

    /// Sends one access unit; `false` if it was held back waiting for an IDR.
    pub async fn send(&mut self, frame: &VideoFrame) -> Result<bool, String> {
        if self.waiting_for_idr && !frame.keyframe {
            return Ok(false);
        }
        self.waiting_for_idr = false;
        let now = Instant::now();
        // RTP time advances by the wall time since the previous frame (a frame interval before
        // the first).
        let duration = self.last_sent.map_or(Duration::from_millis(33), |t| now - t);
        self.last_sent = Some(now);
        let mut writer = self.track.sample_writer(self.ssrc, self.payload_type);
        if let Some((min, max)) = self.playout_delay {
            writer = writer.with_extension(HeaderExtension::PlayoutDelay(PlayoutDelayExtension::new(min, max)));
        }
        writer
            .write_sample(&Sample { data: frame.data.clone(), duration, ..Sample::new(now) })
            .await
            .map_err(|e| format!("sending frame {}: {e}", frame.number))?;
        Ok(true)
    }

    /// Closes the connection.
    pub async fn close(&self) {
        let _ = self.pc.close().await;
    }
}
