//! Pure Puma frame codec (`docs/reference/puma-can.md` §1).
//!
//! ID = (device_type 2 << 24) | (manufacturer 2 << 16) | (class << 10) | (index << 6) | device.
//! All multi-byte payloads are little-endian. A frame with DLC 0 is a *request* (read the
//! value) or an argument-less command (`SPD_EN`); the device replies with the same ID.
//!
//! Nothing here allocates or panics; every malformed input is a [`DecodeError`].
//!
//! Why over 600 lines: its unit tests (one per frame kind); the codec itself is about 510 lines.

use crate::can::CanFrame;

/// Device type of a motor controller.
pub const DEVICE_TYPE_MOTOR: u32 = 2;
/// Manufacturer code of Luminary Micro / TI.
pub const MANUFACTURER_TI: u32 = 2;
/// Largest device number (6 bits); 0 is broadcast.
pub const MAX_DEVICE: u8 = 63;

/// The 16 bits of class/index/device of a Puma message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PumaId {
    /// API class (6 bits).
    pub class: u8,
    /// API index within the class (4 bits).
    pub index: u8,
    /// Device number (6 bits).
    pub device: u8,
}

impl PumaId {
    /// The 29-bit identifier.
    pub fn to_raw(self) -> u32 {
        (DEVICE_TYPE_MOTOR << 24)
            | (MANUFACTURER_TI << 16)
            | ((u32::from(self.class) & 0x3F) << 10)
            | ((u32::from(self.index) & 0x0F) << 6)
            | (u32::from(self.device) & 0x3F)
    }
    /// Split a 29-bit identifier; fails unless it is a TI motor-controller identifier.
    pub fn from_raw(raw: u32) -> Result<Self, DecodeError> {
        let raw = raw & 0x1FFF_FFFF;
        let dtype = raw >> 24;
        let manuf = (raw >> 16) & 0xFF;
        if dtype != DEVICE_TYPE_MOTOR || manuf != MANUFACTURER_TI {
            return Err(DecodeError::ForeignId { id: raw });
        }
        Ok(PumaId {
            class: ((raw >> 10) & 0x3F) as u8,
            index: ((raw >> 6) & 0x0F) as u8,
            device: (raw & 0x3F) as u8,
        })
    }
}

/// The payload type of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PayloadKind {
    /// No payload (commands such as `SPD_EN`).
    None,
    /// One unsigned byte.
    U8,
    /// u16 LE.
    U16,
    /// i16 LE (raw, e.g. duty = raw / 32768).
    I16,
    /// 8.8 fixed point, i16 LE.
    Fx8,
    /// 16.16 fixed point, i32 LE.
    Fx16,
}

impl PayloadKind {
    /// Payload length in bytes.
    pub fn len(self) -> usize {
        match self {
            PayloadKind::None => 0,
            PayloadKind::U8 => 1,
            PayloadKind::U16 | PayloadKind::I16 | PayloadKind::Fx8 => 2,
            PayloadKind::Fx16 => 4,
        }
    }
    /// True for [`PayloadKind::None`].
    pub fn is_empty(self) -> bool {
        self == PayloadKind::None
    }
}

macro_rules! messages {
    ($( $name:ident = ($class:expr, $index:expr, $kind:ident), $doc:expr; )*) => {
        /// The Puma messages this codec knows (those the Clearpath driver uses, plus the
        /// status and disable messages).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Msg { $( #[doc = $doc] $name, )* }

        const TABLE: &[(Msg, u8, u8, PayloadKind)] = &[
            $( (Msg::$name, $class, $index, PayloadKind::$kind), )*
        ];
    };
}

messages! {
    VoltEn = (0, 0, None), "VOLT_EN: enter voltage (duty) mode";
    VoltDis = (0, 1, None), "VOLT_DIS";
    VoltSet = (0, 2, I16), "VOLT_SET: duty set-point";
    SpdEn = (1, 0, None), "SPD_EN: enter closed-loop speed mode (the enable)";
    SpdDis = (1, 1, None), "SPD_DIS: leave speed mode";
    SpdSet = (1, 2, Fx16), "SPD_SET: speed set-point, 16.16 motor RPM";
    SpdPc = (1, 3, Fx16), "SPD_PC: speed P gain";
    SpdIc = (1, 4, Fx16), "SPD_IC: speed I gain";
    SpdDc = (1, 5, Fx16), "SPD_DC: speed D gain";
    SpdRef = (1, 6, U8), "SPD_REF: speed reference source (3 = quadrature encoder)";
    PosEn = (3, 0, None), "POS_EN";
    PosDis = (3, 1, None), "POS_DIS";
    PosSet = (3, 2, Fx16), "POS_SET: 16.16 motor revolutions";
    PosPc = (3, 3, Fx16), "POS_PC";
    PosIc = (3, 4, Fx16), "POS_IC";
    PosDc = (3, 5, Fx16), "POS_DC";
    PosRef = (3, 6, U8), "POS_REF: position reference source (0 = encoder)";
    IctrlEn = (4, 0, None), "ICTRL_EN";
    IctrlDis = (4, 1, None), "ICTRL_DIS";
    IctrlSet = (4, 2, Fx8), "ICTRL_SET: 8.8 A";
    IctrlPc = (4, 3, Fx16), "ICTRL_PC";
    IctrlIc = (4, 4, Fx16), "ICTRL_IC";
    IctrlDc = (4, 5, Fx16), "ICTRL_DC";
    StatusVoltOut = (5, 0, I16), "STATUS_VOLTOUT: duty = raw / 32768";
    StatusVoltBus = (5, 1, Fx8), "STATUS_VOLTBUS: bus voltage, 8.8 V";
    StatusCurrent = (5, 2, Fx8), "STATUS_CURRENT: motor current, 8.8 A";
    StatusTemp = (5, 3, Fx8), "STATUS_TEMP: driver temperature, 8.8 °C";
    StatusPos = (5, 4, Fx16), "STATUS_POS: 16.16 motor revolutions";
    StatusSpd = (5, 5, Fx16), "STATUS_SPD: 16.16 motor RPM";
    StatusLimit = (5, 6, U8), "STATUS_LIMIT: limit switch bits";
    StatusFault = (5, 7, U8), "STATUS_FAULT: fault bits";
    StatusPower = (5, 8, U8), "STATUS_POWER: power-on flag (write 1 to clear)";
    StatusCmode = (5, 9, U8), "STATUS_CMODE: active control mode";
    StatusVout = (5, 10, Fx8), "STATUS_VOUT: output voltage, 8.8 V";
    StatusAnalog = (5, 15, Fx8), "CPR_ANALOG: auxiliary ADC, 8.8 V";
    CfgEncLines = (7, 1, U16), "CFG_ENC_LINES: encoder lines per motor revolution";
}

impl Msg {
    /// (class, index, payload kind).
    pub fn spec(self) -> (u8, u8, PayloadKind) {
        let mut i = 0;
        while i < TABLE.len() {
            if TABLE[i].0 == self {
                return (TABLE[i].1, TABLE[i].2, TABLE[i].3);
            }
            i += 1;
        }
        // Every variant is in TABLE by construction of the macro.
        (0x3F, 0x0F, PayloadKind::None)
    }
    /// Look up a (class, index).
    pub fn from_class_index(class: u8, index: u8) -> Option<Msg> {
        TABLE
            .iter()
            .find(|e| e.1 == class && e.2 == index)
            .map(|e| e.0)
    }
    /// The payload kind.
    pub fn payload_kind(self) -> PayloadKind {
        self.spec().2
    }
    /// The identifier for device `device`.
    pub fn id(self, device: u8) -> u32 {
        let (class, index, _) = self.spec();
        PumaId {
            class,
            index,
            device,
        }
        .to_raw()
    }
    /// Every known message.
    pub fn all() -> impl Iterator<Item = Msg> {
        TABLE.iter().map(|e| e.0)
    }
}

/// A typed payload value (raw wire integers; convert with the fixed-point helpers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Value {
    /// u8
    U8(u8),
    /// u16
    U16(u16),
    /// raw i16
    I16(i16),
    /// 8.8 fixed point, raw
    Fx8(i16),
    /// 16.16 fixed point, raw
    Fx16(i32),
}

impl Value {
    /// The payload kind of this value.
    pub fn kind(self) -> PayloadKind {
        match self {
            Value::U8(_) => PayloadKind::U8,
            Value::U16(_) => PayloadKind::U16,
            Value::I16(_) => PayloadKind::I16,
            Value::Fx8(_) => PayloadKind::Fx8,
            Value::Fx16(_) => PayloadKind::Fx16,
        }
    }
    /// As a float in host units (8.8 → /256, 16.16 → /65536, ints as is).
    pub fn as_f64(self) -> f64 {
        match self {
            Value::U8(v) => f64::from(v),
            Value::U16(v) => f64::from(v),
            Value::I16(v) => f64::from(v),
            Value::Fx8(v) => fx8_to_f64(v),
            Value::Fx16(v) => fx16_to_f64(v),
        }
    }
    /// The raw wire value as i64 (for raw-byte comparisons).
    pub fn raw(self) -> i64 {
        match self {
            Value::U8(v) => i64::from(v),
            Value::U16(v) => i64::from(v),
            Value::I16(v) | Value::Fx8(v) => i64::from(v),
            Value::Fx16(v) => i64::from(v),
        }
    }
}

/// A decoded Puma frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PumaFrame {
    /// Device number (0 = broadcast).
    pub device: u8,
    /// Message.
    pub msg: Msg,
    /// `None`: DLC 0 (a read request, or an argument-less command); `Some`: the payload.
    pub value: Option<Value>,
}

/// Why a frame did not decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// 11-bit identifier: not part of the protocol.
    #[error("standard (11-bit) frame id {id:#x}")]
    NotExtended {
        /// identifier
        id: u32,
    },
    /// RTR frame: the protocol uses DLC-0 data frames instead.
    #[error("remote frame id {id:#010x}")]
    Remote {
        /// identifier
        id: u32,
    },
    /// Not a TI motor-controller identifier (system messages, other devices).
    #[error("foreign id {id:#010x}")]
    ForeignId {
        /// identifier
        id: u32,
    },
    /// A motor-controller id whose class/index this codec does not know.
    #[error("unknown message class {class} index {index}")]
    UnknownMessage {
        /// API class
        class: u8,
        /// API index
        index: u8,
    },
    /// DLC neither 0 nor the message's payload length.
    #[error("{msg:?}: bad length {len}")]
    BadLength {
        /// message
        msg: Msg,
        /// DLC received
        len: u8,
    },
}

/// Why a frame could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// Device number above 63.
    #[error("device {0} out of range 0..=63")]
    Device(u8),
    /// The value's kind does not match the message.
    #[error("{msg:?} takes {expected:?}, got {got:?}")]
    Kind {
        /// message
        msg: Msg,
        /// expected payload kind
        expected: PayloadKind,
        /// given payload kind
        got: PayloadKind,
    },
    /// The number does not fit the fixed-point format (or is not finite).
    #[error("value out of range for the fixed-point format")]
    Range,
}

/// Decode a frame. Never panics, whatever the input.
pub fn decode(frame: &CanFrame) -> Result<PumaFrame, DecodeError> {
    if !frame.extended {
        return Err(DecodeError::NotExtended { id: frame.id });
    }
    if frame.rtr {
        return Err(DecodeError::Remote { id: frame.id });
    }
    let id = PumaId::from_raw(frame.id)?;
    let msg = Msg::from_class_index(id.class, id.index).ok_or(DecodeError::UnknownMessage {
        class: id.class,
        index: id.index,
    })?;
    let kind = msg.payload_kind();
    let len = frame.len;
    if len == 0 {
        return Ok(PumaFrame {
            device: id.device,
            msg,
            value: None,
        });
    }
    if usize::from(len) != kind.len() {
        return Err(DecodeError::BadLength { msg, len });
    }
    let d = &frame.data;
    let value = match kind {
        PayloadKind::None => return Err(DecodeError::BadLength { msg, len }),
        PayloadKind::U8 => Value::U8(d[0]),
        PayloadKind::U16 => Value::U16(u16::from_le_bytes([d[0], d[1]])),
        PayloadKind::I16 => Value::I16(i16::from_le_bytes([d[0], d[1]])),
        PayloadKind::Fx8 => Value::Fx8(i16::from_le_bytes([d[0], d[1]])),
        PayloadKind::Fx16 => Value::Fx16(i32::from_le_bytes([d[0], d[1], d[2], d[3]])),
    };
    Ok(PumaFrame {
        device: id.device,
        msg,
        value: Some(value),
    })
}

/// Encode a frame. `value: None` gives DLC 0 (a request, or an argument-less command).
pub fn encode(device: u8, msg: Msg, value: Option<Value>) -> Result<CanFrame, EncodeError> {
    if device > MAX_DEVICE {
        return Err(EncodeError::Device(device));
    }
    let id = msg.id(device);
    let mut data = [0u8; 8];
    let len = match value {
        None => 0,
        Some(v) => {
            let expected = msg.payload_kind();
            if v.kind() != expected {
                return Err(EncodeError::Kind {
                    msg,
                    expected,
                    got: v.kind(),
                });
            }
            match v {
                Value::U8(x) => data[0] = x,
                Value::U16(x) => data[..2].copy_from_slice(&x.to_le_bytes()),
                Value::I16(x) | Value::Fx8(x) => data[..2].copy_from_slice(&x.to_le_bytes()),
                Value::Fx16(x) => data[..4].copy_from_slice(&x.to_le_bytes()),
            }
            expected.len() as u8
        }
    };
    Ok(CanFrame {
        id,
        extended: true,
        rtr: false,
        len,
        data,
    })
}

/// A read request (DLC 0) for `msg` on `device`.
pub fn request(device: u8, msg: Msg) -> Result<CanFrame, EncodeError> {
    encode(device, msg, None)
}

/// 16.16 encode as the Clearpath driver does: truncate(v × 65536) toward zero.
/// `None` if not finite or outside the i32 range.
pub fn fx16_from_f64(v: f64) -> Option<i32> {
    let s = (v * 65536.0).trunc();
    if s.is_finite() && s >= f64::from(i32::MIN) && s <= f64::from(i32::MAX) {
        Some(s as i32)
    } else {
        None
    }
}

/// 16.16 decode: raw / 65536.
pub fn fx16_to_f64(raw: i32) -> f64 {
    f64::from(raw) / 65536.0
}

/// 8.8 encode: truncate(v × 256) toward zero; `None` if not finite or out of i16 range.
pub fn fx8_from_f64(v: f64) -> Option<i16> {
    let s = (v * 256.0).trunc();
    if s.is_finite() && s >= f64::from(i16::MIN) && s <= f64::from(i16::MAX) {
        Some(s as i16)
    } else {
        None
    }
}

/// 8.8 decode: raw / 256.
pub fn fx8_to_f64(raw: i16) -> f64 {
    f64::from(raw) / 256.0
}

/// SPD_SET frame for `rpm` motor RPM.
pub fn speed_set(device: u8, rpm: f64) -> Result<CanFrame, EncodeError> {
    let raw = fx16_from_f64(rpm).ok_or(EncodeError::Range)?;
    encode(device, Msg::SpdSet, Some(Value::Fx16(raw)))
}

/// Fault bits of STATUS_FAULT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Faults(pub u8);

impl Faults {
    /// over-current
    pub const OVER_CURRENT: u8 = 0x01;
    /// over-temperature
    pub const OVER_TEMPERATURE: u8 = 0x02;
    /// bus voltage
    pub const BUS_VOLTAGE: u8 = 0x04;
    /// gate / bridge driver
    pub const GATE_DRIVER: u8 = 0x08;
    /// communication (TI header only)
    pub const COMMUNICATION: u8 = 0x10;

    /// No bit set.
    pub fn is_clear(self) -> bool {
        self.0 == 0
    }
}

impl core::fmt::Display for Faults {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.0 == 0 {
            return f.write_str("none");
        }
        let names = [
            (Self::OVER_CURRENT, "over-current"),
            (Self::OVER_TEMPERATURE, "over-temperature"),
            (Self::BUS_VOLTAGE, "bus voltage"),
            (Self::GATE_DRIVER, "gate driver"),
            (Self::COMMUNICATION, "communication"),
        ];
        let mut first = true;
        for (bit, name) in names {
            if self.0 & bit != 0 {
                if !first {
                    f.write_str("+")?;
                }
                f.write_str(name)?;
                first = false;
            }
        }
        let rest = self.0 & !0x1F;
        if rest != 0 {
            if !first {
                f.write_str("+")?;
            }
            write!(f, "unknown({rest:#04x})")?;
        }
        Ok(())
    }
}

/// Control-mode codes (STATUS_CMODE).
pub mod mode {
    /// voltage
    pub const VOLTAGE: u8 = 0;
    /// current
    pub const CURRENT: u8 = 1;
    /// speed
    pub const SPEED: u8 = 2;
    /// position
    pub const POSITION: u8 = 3;
    /// voltage compensation
    pub const VCOMP: u8 = 4;
}

/// Reference-source codes (SPD_REF / POS_REF).
pub mod reference {
    /// encoder
    pub const ENCODER: u8 = 0;
    /// quadrature encoder
    pub const QUAD_ENCODER: u8 = 3;
}

/// Wheel ω (rad/s) → motor RPM with signed gear ratio `g` (gear ratio × direction):
/// rpm = ω · 60 · g / 2π.
pub fn wheel_rad_s_to_rpm(omega: f64, g: f64) -> f64 {
    omega * 60.0 * g / core::f64::consts::TAU
}

/// Motor RPM → wheel ω (rad/s): ω = rpm · 2π / (60 · g).
pub fn rpm_to_wheel_rad_s(rpm: f64, g: f64) -> f64 {
    rpm * core::f64::consts::TAU / (60.0 * g)
}

/// Motor revolutions → wheel angle (rad): θ = rev · 2π / g.
pub fn rev_to_wheel_rad(rev: f64, g: f64) -> f64 {
    rev * core::f64::consts::TAU / g
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(s: &str) -> CanFrame {
        // candump "ID#HEX"
        let (id, data) = s.split_once('#').unwrap();
        let id = u32::from_str_radix(id, 16).unwrap();
        let bytes: Vec<u8> = (0..data.len() / 2)
            .map(|i| u8::from_str_radix(&data[2 * i..2 * i + 2], 16).unwrap())
            .collect();
        CanFrame::new_extended(id, &bytes).unwrap()
    }

    #[test]
    fn id_layout_matches_spec_class_bases() {
        // §1.2 class base ids (device 0).
        let bases = [
            (Msg::VoltEn, 0x0202_0000),
            (Msg::SpdEn, 0x0202_0400),
            (Msg::PosEn, 0x0202_0C00),
            (Msg::IctrlEn, 0x0202_1000),
            (Msg::StatusVoltOut, 0x0202_1400),
        ];
        for (m, id) in bases {
            assert_eq!(m.id(0), id, "{m:?}");
        }
        // §1.3 / §1.6 individual base ids.
        let ids = [
            (Msg::SpdSet, 0x0202_0480),
            (Msg::SpdPc, 0x0202_04C0),
            (Msg::SpdRef, 0x0202_0580),
            (Msg::PosRef, 0x0202_0D80),
            (Msg::CfgEncLines, 0x0202_1C40),
            (Msg::StatusPos, 0x0202_1500),
            (Msg::StatusSpd, 0x0202_1540),
            (Msg::StatusFault, 0x0202_15C0),
            (Msg::StatusPower, 0x0202_1600),
            (Msg::StatusCmode, 0x0202_1640),
            (Msg::StatusVout, 0x0202_1680),
            (Msg::StatusAnalog, 0x0202_17C0),
            (Msg::VoltSet, 0x0202_0080),
            (Msg::IctrlSet, 0x0202_1080),
        ];
        for (m, id) in ids {
            assert_eq!(m.id(0), id, "{m:?}");
            assert_eq!(m.id(3), id | 3);
        }
        // Table has unique (class, index) pairs.
        for a in Msg::all() {
            assert_eq!(Msg::from_class_index(a.spec().0, a.spec().1), Some(a));
        }
    }

    #[test]
    fn spec_example_command_frames() {
        // §1.9: 10 rad/s wheel on device 3 with G = −24.
        let rpm = wheel_rad_s_to_rpm(10.0, -24.0);
        assert!((rpm + 2291.83).abs() < 0.01);
        assert_eq!(speed_set(3, rpm).unwrap(), frame("02020483#382B0CF7"));
        assert_eq!(fx16_from_f64(rpm), Some(-150_197_448));
        assert_eq!(speed_set(3, -rpm).unwrap(), frame("02020483#C8D4F308"));
        // MMP-S14: gear 25.01, direction +1.
        let rpm = wheel_rad_s_to_rpm(10.0, 25.01);
        assert_eq!(speed_set(3, rpm).unwrap(), frame("02020483#71475409"));
        assert_eq!(encode(3, Msg::SpdEn, None).unwrap(), frame("02020403#"));
        assert_eq!(encode(3, Msg::SpdDis, None).unwrap(), frame("02020443#"));
        assert_eq!(
            encode(3, Msg::StatusPower, Some(Value::U8(1))).unwrap(),
            frame("02021603#01")
        );
        assert_eq!(request(3, Msg::StatusPower).unwrap(), frame("02021603#"));
        assert_eq!(request(3, Msg::SpdSet).unwrap(), frame("02020483#"));
        // §1.5 configuration sequence frames for device 3.
        assert_eq!(
            encode(3, Msg::PosRef, Some(Value::U8(0))).unwrap(),
            frame("02020D83#00")
        );
        assert_eq!(
            encode(3, Msg::SpdRef, Some(Value::U8(3))).unwrap(),
            frame("02020583#03")
        );
        assert_eq!(
            encode(3, Msg::CfgEncLines, Some(Value::U16(10))).unwrap(),
            frame("02021C43#0A00")
        );
        assert_eq!(request(3, Msg::StatusCmode).unwrap(), frame("02021643#"));
        let p = Value::Fx16(fx16_from_f64(0.025).unwrap());
        assert_eq!(
            encode(3, Msg::SpdPc, Some(p)).unwrap(),
            frame("020204C3#66060000")
        );
        let i = Value::Fx16(fx16_from_f64(0.005).unwrap());
        assert_eq!(
            encode(3, Msg::SpdIc, Some(i)).unwrap(),
            frame("02020503#47010000")
        );
        let d = Value::Fx16(fx16_from_f64(0.0).unwrap());
        assert_eq!(
            encode(3, Msg::SpdDc, Some(d)).unwrap(),
            frame("02020543#00000000")
        );
    }

    #[test]
    fn spec_example_status_frames() {
        let g = -24.0;
        let f = decode(&frame("02021543#00002C01")).unwrap();
        assert_eq!((f.device, f.msg), (3, Msg::StatusSpd));
        let rpm = f.value.unwrap().as_f64();
        assert_eq!(rpm, 300.0);
        assert!((rpm_to_wheel_rad_s(rpm, g) + 1.309).abs() < 1e-3);
        let f = decode(&frame("02021503#00800A00")).unwrap();
        assert_eq!(f.msg, Msg::StatusPos);
        assert_eq!(f.value.unwrap().as_f64(), 10.5);
        assert!((rev_to_wheel_rad(10.5, g) + 2.749).abs() < 1e-3);
        let f = decode(&frame("02021443#8018")).unwrap();
        assert_eq!(
            (f.msg, f.value.unwrap().as_f64()),
            (Msg::StatusVoltBus, 24.5)
        );
        let f = decode(&frame("020214C3#0023")).unwrap();
        assert_eq!((f.msg, f.value.unwrap().as_f64()), (Msg::StatusTemp, 35.0));
        let f = decode(&frame("02021483#8001")).unwrap();
        assert_eq!(
            (f.msg, f.value.unwrap().as_f64()),
            (Msg::StatusCurrent, 1.5)
        );
        let f = decode(&frame("02021403#0040")).unwrap();
        assert_eq!(f.msg, Msg::StatusVoltOut);
        assert_eq!(f.value.unwrap().as_f64() / 32768.0, 0.5);
        let f = decode(&frame("020215C3#02")).unwrap();
        assert_eq!(f.value, Some(Value::U8(Faults::OVER_TEMPERATURE)));
        assert_eq!(Faults(2).to_string(), "over-temperature");
        assert_eq!(Faults(0x21).to_string(), "over-current+unknown(0x20)");
        let f = decode(&frame("02021643#02")).unwrap();
        assert_eq!(f.value, Some(Value::U8(mode::SPEED)));
        // A DLC-0 frame decodes as a request.
        let f = decode(&frame("02021603#")).unwrap();
        assert_eq!((f.device, f.msg, f.value), (3, Msg::StatusPower, None));
    }

    #[test]
    fn bad_frames_are_errors() {
        assert!(matches!(
            decode(&frame("02021543#0000")),
            Err(DecodeError::BadLength { .. })
        ));
        assert!(matches!(
            decode(&frame("02020403#01")),
            Err(DecodeError::BadLength { .. })
        ));
        assert!(matches!(
            decode(&frame("00000140#")),
            Err(DecodeError::ForeignId { .. })
        ));
        assert!(matches!(
            decode(&frame("03020403#")),
            Err(DecodeError::ForeignId { .. })
        ));
        assert!(matches!(
            decode(&frame("02022003#")),
            Err(DecodeError::UnknownMessage { class: 8, .. })
        ));
        let mut f = frame("02020403#");
        f.extended = false;
        assert!(matches!(decode(&f), Err(DecodeError::NotExtended { .. })));
        f.extended = true;
        f.rtr = true;
        assert!(matches!(decode(&f), Err(DecodeError::Remote { .. })));
        // Corrupt len > 8 never panics.
        let mut f = frame("02021543#00002C01");
        f.len = 200;
        assert!(decode(&f).is_err());
        assert_eq!(encode(64, Msg::SpdEn, None), Err(EncodeError::Device(64)));
        assert!(matches!(
            encode(1, Msg::SpdSet, Some(Value::U8(1))),
            Err(EncodeError::Kind { .. })
        ));
        assert_eq!(speed_set(1, f64::NAN), Err(EncodeError::Range));
        assert_eq!(speed_set(1, 40000.0), Err(EncodeError::Range));
    }

    #[test]
    fn fixed_point_truncates_toward_zero() {
        assert_eq!(fx16_from_f64(1.0 / 65536.0 * 1.9), Some(1));
        assert_eq!(fx16_from_f64(-1.0 / 65536.0 * 1.9), Some(-1));
        assert_eq!(fx8_from_f64(24.5), Some(6272));
        assert_eq!(fx8_from_f64(-0.001), Some(0));
        assert_eq!(fx8_from_f64(200.0), None);
        assert_eq!(fx16_to_f64(0x000A_8000), 10.5);
    }

    mod prop {
        use super::*;
        use proptest::prelude::*;

        fn any_value(kind: PayloadKind) -> BoxedStrategy<Option<Value>> {
            match kind {
                PayloadKind::None => Just(None).boxed(),
                PayloadKind::U8 => any::<u8>().prop_map(|v| Some(Value::U8(v))).boxed(),
                PayloadKind::U16 => any::<u16>().prop_map(|v| Some(Value::U16(v))).boxed(),
                PayloadKind::I16 => any::<i16>().prop_map(|v| Some(Value::I16(v))).boxed(),
                PayloadKind::Fx8 => any::<i16>().prop_map(|v| Some(Value::Fx8(v))).boxed(),
                PayloadKind::Fx16 => any::<i32>().prop_map(|v| Some(Value::Fx16(v))).boxed(),
            }
        }

        fn any_frame() -> impl Strategy<Value = (u8, Msg, Option<Value>)> {
            let msgs: Vec<Msg> = Msg::all().collect();
            (0u8..=63, proptest::sample::select(msgs)).prop_flat_map(|(d, m)| {
                prop_oneof![Just(None).boxed(), any_value(m.payload_kind())]
                    .prop_map(move |v| (d, m, v))
            })
        }

        proptest! {
            #[test]
            fn encode_decode_round_trip((d, m, v) in any_frame()) {
                let f = encode(d, m, v).unwrap();
                let back = decode(&f).unwrap();
                prop_assert_eq!(back, PumaFrame { device: d, msg: m, value: v });
                // Independent id computation from the spec's formula.
                let (c, i, k) = m.spec();
                let id = 0x0202_0000u32 | (u32::from(c) << 10) | (u32::from(i) << 6) | u32::from(d);
                prop_assert_eq!(f.id, id);
                prop_assert_eq!(usize::from(f.len), if v.is_some() { k.len() } else { 0 });
            }

            #[test]
            fn decode_never_panics(id in any::<u32>(), len in 0u8..=255, data in any::<[u8; 8]>(),
                                   ext in any::<bool>(), rtr in any::<bool>()) {
                let f = CanFrame { id, extended: ext, rtr, len, data };
                let _ = decode(&f);
            }

            #[test]
            fn fx16_round_trip_within_one_lsb(v in -32767.0f64..32767.0) {
                let raw = fx16_from_f64(v).unwrap();
                let back = fx16_to_f64(raw);
                prop_assert!((back - v).abs() < 1.0 / 65536.0);
                prop_assert!(back.abs() <= v.abs()); // truncation toward zero
            }

            #[test]
            fn rpm_conversion_inverts(w in -100.0f64..100.0, g in prop_oneof![Just(24.0), Just(-24.0), Just(25.01)]) {
                let back = rpm_to_wheel_rad_s(wheel_rad_s_to_rpm(w, g), g);
                prop_assert!((back - w).abs() < 1e-9);
            }
        }
    }
}
