//! Fuzz bodies of the HAL, shared by the cargo-fuzz target (`hal/fuzz`) and the
//! deterministic run in `cargo test` (`rgf-system-tests`'s `fuzz` driver).

use crate::can::CanFrame;
use crate::puma::codec;

/// The Puma frame decoder. Input: 4 bytes id, 1 byte flags (bit0 extended, bit1 rtr), 1
/// byte len (any value, also > 8), up to 8 data bytes, repeated. Decoding never panics,
/// and every frame that decodes re-encodes to the same id and payload.
pub fn puma_decode(data: &[u8]) {
    for chunk in data.chunks(14) {
        if chunk.len() < 6 {
            break;
        }
        let id = u32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
        let mut d = [0u8; 8];
        let n = (chunk.len() - 6).min(8);
        d[..n].copy_from_slice(&chunk[6..6 + n]);
        let f = CanFrame {
            id,
            extended: chunk[4] & 1 != 0,
            rtr: chunk[4] & 2 != 0,
            len: chunk[5],
            data: d,
        };
        if let Ok(p) = codec::decode(&f) {
            let back = codec::encode(p.device, p.msg, p.value).expect("decoded frame re-encodes");
            assert_eq!(back.id, f.id & 0x1FFF_FFFF);
            assert_eq!(back.payload(), f.payload());
        }
    }
}
