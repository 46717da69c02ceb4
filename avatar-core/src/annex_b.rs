//! H.264 Annex B byte streams, as the camera writes them and the exporter and the tests read
//! them: NAL units behind `00 00 01` (or `00 00 00 01`) start codes.

/// The NAL units of an Annex B access unit, without their start codes (nor the zero byte of a
/// four-byte start code that follows them).
pub fn nal_units(annex_b: &[u8]) -> Vec<&[u8]> {
    let mut starts = Vec::new();
    let mut i = 0;
    while i + 3 <= annex_b.len() {
        if annex_b[i] == 0 && annex_b[i + 1] == 0 && annex_b[i + 2] == 1 {
            starts.push(i + 3);
            i += 3;
        } else {
            i += 1;
        }
    }
    let mut units = Vec::with_capacity(starts.len());
    for (k, &s) in starts.iter().enumerate() {
        let mut e = starts.get(k + 1).map_or(annex_b.len(), |n| n - 3);
        // A NAL unit ends in its trailing bits (a non-zero byte): zeros before the next start
        // code belong to it.
        while e > s && annex_b[e - 1] == 0 && k + 1 < starts.len() {
            e -= 1;
        }
        units.push(&annex_b[s..e]);
    }
    units
}

/// The NAL unit types of an access unit, in order (7 SPS, 8 PPS, 5 IDR slice, 1 slice).
pub fn nal_types(annex_b: &[u8]) -> Vec<u8> {
    nal_units(annex_b).iter().filter_map(|n| n.first().map(|b| b & 0x1f)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_split_at_three_and_four_byte_start_codes() {
        let au = [0, 0, 0, 1, 0x67, 1, 2, 0, 0, 1, 0x68, 3, 0, 0, 0, 1, 0x65, 4, 5];
        assert_eq!(nal_units(&au), vec![&[0x67, 1, 2][..], &[0x68, 3][..], &[0x65, 4, 5][..]]);
        assert_eq!(nal_types(&au), vec![7, 8, 5]);
        assert!(nal_units(&[1, 2, 3]).is_empty());
    }
}
