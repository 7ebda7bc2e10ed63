//! TDMS data types: the numeric raw data types `wip` reads, decoded to `f64`, and the names of
//! every type code for messages.

/// The raw data types `wip` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataType {
    I8,
    I16,
    I32,
    I64,
    U8,
    U16,
    U32,
    U64,
    F32,
    F64,
}

impl DataType {
    pub(super) fn of_code(code: u32) -> Option<Self> {
        use DataType::*;
        Some(match code {
            1 => I8,
            2 => I16,
            3 => I32,
            4 => I64,
            5 => U8,
            6 => U16,
            7 => U32,
            8 => U64,
            9 | 0x19 => F32,
            10 | 0x1A => F64,
            _ => return None,
        })
    }

    pub fn size(self) -> usize {
        use DataType::*;
        match self {
            I8 | U8 => 1,
            I16 | U16 => 2,
            I32 | U32 | F32 => 4,
            I64 | U64 | F64 => 8,
        }
    }

    pub fn name(self) -> &'static str {
        use DataType::*;
        match self {
            I8 => "i8",
            I16 => "i16",
            I32 => "i32",
            I64 => "i64",
            U8 => "u8",
            U16 => "u16",
            U32 => "u32",
            U64 => "u64",
            F32 => "f32",
            F64 => "f64",
        }
    }

    /// Decode `count` values spaced `stride` bytes apart from `bytes`, appending to `out`.
    pub(super) fn decode(
        self,
        bytes: &[u8],
        stride: usize,
        count: usize,
        be: bool,
        out: &mut Vec<f64>,
    ) {
        macro_rules! run {
            ($t:ty, $n:expr) => {{
                let get = |i: usize| {
                    let mut b = [0u8; $n];
                    b.copy_from_slice(&bytes[i * stride..i * stride + $n]);
                    if be {
                        <$t>::from_be_bytes(b)
                    } else {
                        <$t>::from_le_bytes(b)
                    }
                };
                out.extend((0..count).map(|i| get(i) as f64));
            }};
        }
        use DataType::*;
        match self {
            I8 => run!(i8, 1),
            I16 => run!(i16, 2),
            I32 => run!(i32, 4),
            I64 => run!(i64, 8),
            U8 => run!(u8, 1),
            U16 => run!(u16, 2),
            U32 => run!(u32, 4),
            U64 => run!(u64, 8),
            F32 => run!(f32, 4),
            F64 => run!(f64, 8),
        }
    }
}

/// A TDMS data type code's name, for messages.
pub(super) fn type_name(code: u32) -> String {
    if let Some(t) = DataType::of_code(code) {
        return t.name().to_string();
    }
    match code {
        0 => "void",
        11 => "extended float",
        0x1B => "extended float with unit",
        0x20 => "string",
        0x21 => "boolean",
        0x44 => "timestamp",
        0x4F => "fixed point",
        0x08_000C => "complex single float",
        0x10_000D => "complex double float",
        0xFFFF_FFFF => "DAQmx raw data",
        _ => return format!("type code 0x{code:X}"),
    }
    .to_string()
}
