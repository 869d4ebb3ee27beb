//! CAN frames and the transport trait, with a SocketCAN implementation.
//!
//! The in-memory implementation with simulated Puma devices is [`crate::puma::sim::MemBus`].

use crate::error::{Error, ErrorKind};
use crate::time::Time;

/// A classic CAN data frame (up to 8 bytes). `id` is the 29-bit identifier when `extended`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CanFrame {
    /// Identifier (11 or 29 bits).
    pub id: u32,
    /// Extended (29-bit) identifier.
    pub extended: bool,
    /// Remote-transmission-request frame (the Puma protocol never uses these).
    pub rtr: bool,
    /// Data length, 0..=8.
    pub len: u8,
    /// Payload; bytes past `len` are zero.
    pub data: [u8; 8],
}

impl CanFrame {
    /// Extended data frame; `None` if the payload is longer than 8 bytes or the id wider than
    /// 29 bits.
    pub fn new_extended(id: u32, payload: &[u8]) -> Option<Self> {
        if payload.len() > 8 || id > 0x1FFF_FFFF {
            return None;
        }
        let mut data = [0u8; 8];
        data[..payload.len()].copy_from_slice(payload);
        Some(CanFrame {
            id,
            extended: true,
            rtr: false,
            len: payload.len() as u8,
            data,
        })
    }
    /// The payload (clamped to 8 bytes even if `len` is corrupt).
    pub fn payload(&self) -> &[u8] {
        &self.data[..(self.len as usize).min(8)]
    }
}

impl core::fmt::Display for CanFrame {
    /// candump notation, `ID#DATA`.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.extended {
            write!(f, "{:08X}#", self.id)?;
        } else {
            write!(f, "{:03X}#", self.id)?;
        }
        if self.rtr {
            return f.write_str("R");
        }
        for b in self.payload() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

/// Transport failures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TransportError {
    /// The controller is bus-off (or the simulated bus was switched off).
    #[error("CAN bus off")]
    BusOff,
    /// The interface is down or does not exist.
    #[error("CAN interface down")]
    Down,
    /// The transmit queue is full; the frame was not sent.
    #[error("CAN transmit queue full")]
    TxFull,
    /// Another I/O error (raw OS error code, 0 if none).
    #[error("CAN I/O error (os error {0})")]
    Io(i32),
}

impl Error for TransportError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Bus
    }
}

/// A non-blocking CAN transport.
pub trait CanTransport {
    /// Queue one frame for sending; never blocks.
    fn send(&mut self, frame: &CanFrame) -> Result<(), TransportError>;
    /// The next received frame, or `None` when nothing is pending; never blocks.
    fn recv(&mut self) -> Result<Option<CanFrame>, TransportError>;
    /// Tell the transport the time. Real buses ignore it; simulated buses step their devices
    /// and release delayed frames. Drivers call it at the start of `read` and end of `write`.
    fn advance(&mut self, _now: Time) {}
}

impl<T: CanTransport + ?Sized> CanTransport for &mut T {
    fn send(&mut self, frame: &CanFrame) -> Result<(), TransportError> {
        (**self).send(frame)
    }
    fn recv(&mut self) -> Result<Option<CanFrame>, TransportError> {
        (**self).recv()
    }
    fn advance(&mut self, now: Time) {
        (**self).advance(now)
    }
}

/// SocketCAN transport on a raw, non-blocking `CAN_RAW` socket (`socketcan` 4).
pub struct SocketCanTransport {
    sock: socketcan::CanSocket,
    /// Frames received that were not classic data frames (remote, error frames).
    pub non_data_frames: u64,
}

impl core::fmt::Debug for SocketCanTransport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SocketCanTransport")
            .field("non_data_frames", &self.non_data_frames)
            .finish()
    }
}

impl SocketCanTransport {
    /// Open `ifname` (e.g. `vcan0`, `can0`) in non-blocking mode.
    pub fn open(ifname: &str) -> std::io::Result<Self> {
        use socketcan::Socket;
        let sock = socketcan::CanSocket::open(ifname)?;
        sock.set_nonblocking(true)?;
        Ok(SocketCanTransport {
            sock,
            non_data_frames: 0,
        })
    }
}

fn map_io(e: &std::io::Error) -> TransportError {
    match e.raw_os_error() {
        Some(105) => TransportError::TxFull, // ENOBUFS
        Some(11) => TransportError::TxFull,  // EAGAIN
        Some(100) | Some(19) | Some(6) => TransportError::Down, // ENETDOWN, ENODEV, ENXIO
        Some(code) => TransportError::Io(code),
        None => TransportError::Io(0),
    }
}

impl CanTransport for SocketCanTransport {
    fn send(&mut self, frame: &CanFrame) -> Result<(), TransportError> {
        use socketcan::{EmbeddedFrame, ExtendedId, Id, Socket, StandardId};
        let id: Id = if frame.extended {
            ExtendedId::new(frame.id)
                .map(Id::Extended)
                .ok_or(TransportError::Io(22))?
        } else {
            let sid = u16::try_from(frame.id).ok().and_then(StandardId::new);
            sid.map(Id::Standard).ok_or(TransportError::Io(22))?
        };
        let f = socketcan::CanFrame::new(id, frame.payload()).ok_or(TransportError::Io(22))?;
        self.sock.write_frame(&f).map_err(|e| map_io(&e))
    }

    fn recv(&mut self) -> Result<Option<CanFrame>, TransportError> {
        use socketcan::{EmbeddedFrame, Id, Socket};
        loop {
            match self.sock.read_frame() {
                Ok(socketcan::CanFrame::Data(d)) => {
                    let (id, extended) = match d.id() {
                        Id::Extended(e) => (e.as_raw(), true),
                        Id::Standard(s) => (u32::from(s.as_raw()), false),
                    };
                    let p = d.data();
                    let n = p.len().min(8);
                    let mut data = [0u8; 8];
                    data[..n].copy_from_slice(&p[..n]);
                    return Ok(Some(CanFrame {
                        id,
                        extended,
                        rtr: false,
                        len: n as u8,
                        data,
                    }));
                }
                Ok(_) => {
                    // Remote and error frames are not part of the Puma protocol: count, skip.
                    self.non_data_frames += 1;
                    continue;
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(map_io(&e)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_display_is_candump() {
        let f = CanFrame::new_extended(0x0202_0483, &[0x38, 0x2B, 0x0C, 0xF7]).unwrap();
        assert_eq!(f.to_string(), "02020483#382B0CF7");
        let r = CanFrame::new_extended(0x0202_1603, &[]).unwrap();
        assert_eq!(r.to_string(), "02021603#");
        assert!(CanFrame::new_extended(0x2000_0000, &[]).is_none());
        assert!(CanFrame::new_extended(1, &[0; 9]).is_none());
    }

    #[test]
    fn socketcan_open_fails_cleanly_without_device() {
        // This kernel has no CAN (EAFNOSUPPORT) or no such device: either way an error value.
        assert!(SocketCanTransport::open("rgf-no-such-can").is_err());
    }
}
